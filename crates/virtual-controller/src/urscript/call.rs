//! What a built-in call sees and gives back: its parameters with their defaults, the
//! controller state it works on, its outcome (a value now or after a wait), and the checks
//! that turn an argument into the number, pose or text a built-in needs. The interpreter, the
//! built-ins and the arm's motion built-ins all stand on this module and on nothing of each
//! other's.

use nalgebra::Isometry3;

use super::motion::Planner;
use super::value::{self, Meter, Value};
use super::{Fault, Watchdog};
use crate::cell::VirtualCell;
use crate::registers::RegisterFile;
use crate::robot::Sample;

/// How many `textmsg` texts a program may have waiting to be sent; more are dropped (and
/// counted) until the controller has sent them, so a loop of `textmsg` cannot grow memory.
pub const MAX_MESSAGES: usize = 64;

/// A parameter's default value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ParamDefault {
    Int(i64),
    Float(f64),
    Bool(bool),
    Str(&'static str),
    Pose([f64; 6]),
    Numbers(&'static [f64]),
    /// Optional, with no value: the built-in sees `None`.
    None,
}

/// A parameter: its name (for keyword arguments) and default (`None`: required).
#[derive(Debug, Clone, Copy)]
pub struct Param {
    pub name: &'static str,
    pub default: Option<ParamDefault>,
}

pub const fn req(name: &'static str) -> Param {
    Param {
        name,
        default: None,
    }
}

pub const fn opt(name: &'static str, default: ParamDefault) -> Param {
    Param {
        name,
        default: Some(default),
    }
}

/// What a thread waits for.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Wait {
    /// Runs at the next chance.
    #[default]
    Ready,
    /// The next tick (`sync()`).
    Tick,
    /// The controller's clock at or past this time, s (`sleep`).
    Until(f64),
    /// The end of a motion.
    Motion(crate::robot::MotionId),
    /// The robot at rest (`stopl`).
    Still,
    /// The end of another thread.
    Join { slot: u32, generation: u32 },
    /// Ended (returned or killed).
    Done,
}

/// What the program has set on the robot.
#[derive(Debug)]
pub struct RobotState {
    /// The TCP (`set_tcp`), flange frame, mm.
    pub tcp: Isometry3<f64>,
    pub watchdog: Option<Watchdog>,
    /// `rtde_set_watchdog` ran since the controller last looked: its clock starts now.
    pub watchdog_set: bool,
    /// `textmsg` texts not yet sent (at most [`MAX_MESSAGES`]), and how many were dropped.
    pub messages: Vec<String>,
    pub messages_dropped: usize,
    /// `protective_stop()` ran since the controller last looked.
    pub protective_stop: bool,
    /// The payload (`set_payload`, `set_target_payload`): kg, centre of gravity (m), inertia.
    pub payload_kg: f64,
    pub payload_cog: [f64; 3],
    pub payload_inertia: [f64; 6],
    pub planner: Planner,
    /// The `speedl` in effect (arm.rs): its tool speed (m/s) and the line the cell runs for it.
    pub speed: Option<([f64; 6], crate::robot::MotionId)>,
}

impl Default for RobotState {
    fn default() -> Self {
        RobotState {
            tcp: Isometry3::identity(),
            watchdog: None,
            watchdog_set: false,
            messages: Vec::new(),
            messages_dropped: 0,
            protective_stop: false,
            payload_kg: 0.0,
            payload_cog: [0.0; 3],
            payload_inertia: [0.0; 6],
            planner: Planner::default(),
            speed: None,
        }
    }
}

/// What a built-in works on.
pub struct Ctx<'a> {
    pub regs: &'a mut RegisterFile,
    pub cell: &'a mut VirtualCell,
    pub sample: &'a Sample,
    pub robot: &'a mut RobotState,
    /// The calling thread.
    pub thread: usize,
    /// The program's heap, where the values a built-in makes are charged.
    pub meter: &'a Meter,
}

/// A built-in's result: a value now, or a value once the thread has waited.
pub enum Outcome {
    Value(Value),
    Block(Value, Wait),
}

pub fn type_error(name: &str, param: &str, want: &str, got: &Value) -> Fault {
    format!(
        "type error: argument `{param}` of `{name}` is a {}, not {want}",
        got.type_name()
    )
}

pub fn number(name: &str, param: &str, v: &Value) -> Result<f64, Fault> {
    v.number()
        .ok_or_else(|| type_error(name, param, "a number", v))
}

/// A finite number.
pub fn finite(name: &str, param: &str, v: &Value) -> Result<f64, Fault> {
    let x = number(name, param, v)?;
    if x.is_finite() {
        Ok(x)
    } else {
        Err(format!(
            "runtime error: `{name}`: {param} = {x} is not a finite number"
        ))
    }
}

pub fn pose(name: &str, param: &str, v: &Value) -> Result<[f64; 6], Fault> {
    match v {
        Value::Pose(p) if p.iter().all(|x| x.is_finite()) => Ok(*p),
        Value::Pose(p) => Err(format!(
            "runtime error: `{name}`: {param} = {} is not a finite pose",
            value::text(&Value::Pose(*p))
        )),
        other => Err(type_error(name, param, "a pose", other)),
    }
}

pub fn vector<const N: usize>(name: &str, param: &str, v: &Value) -> Result<[f64; N], Fault> {
    v.as_numbers()
        .and_then(|n| <[f64; N]>::try_from(n).ok())
        .ok_or_else(|| type_error(name, param, &format!("a list of {N} numbers"), v))
}

/// The int `ceil` or `floor` gives for the rounded value `x`.
pub fn rounded(name: &str, x: f64) -> Result<Outcome, Fault> {
    if x.is_finite() && x >= f64::from(i32::MIN) && x <= f64::from(i32::MAX) {
        // Exact: x is integral and within the i32 range.
        Ok(Outcome::Value(Value::Int(x as i64)))
    } else {
        Err(format!("runtime error: `{name}` of {x} is no int"))
    }
}

pub fn int(name: &str, param: &str, v: &Value) -> Result<i64, Fault> {
    match v {
        Value::Int(i) => Ok(*i),
        other => Err(type_error(name, param, "an int", other)),
    }
}

pub fn boolean(name: &str, param: &str, v: &Value) -> Result<bool, Fault> {
    match v {
        Value::Bool(b) => Ok(*b),
        other => Err(type_error(name, param, "a bool", other)),
    }
}

pub fn string<'v>(name: &str, param: &str, v: &'v Value) -> Result<&'v str, Fault> {
    v.as_str()
        .ok_or_else(|| type_error(name, param, "a string", v))
}

pub fn register(name: &str, v: &Value, count: usize) -> Result<usize, Fault> {
    let i = int(name, "address", v)?;
    usize::try_from(i)
        .ok()
        .filter(|i| *i < count)
        .ok_or_else(|| {
            format!(
                "runtime error: `{name}`: no register {i} (0 to {})",
                count - 1
            )
        })
}

/// A speed or acceleration argument: a positive number.
pub fn positive(name: &str, param: &str, v: &Value) -> Result<f64, Fault> {
    let x = number(name, param, v)?;
    if x.is_finite() && x > 0.0 {
        Ok(x)
    } else {
        Err(format!(
            "runtime error: `{name}`: {param} = {x} is not a positive number"
        ))
    }
}

/// A float result, unless it is not finite (a real controller has no NaN to give).
pub fn float(name: &str, x: f64) -> Result<Outcome, Fault> {
    if x.is_finite() {
        Ok(Outcome::Value(Value::Float(x)))
    } else {
        Err(format!("runtime error: `{name}` gives {x}"))
    }
}
