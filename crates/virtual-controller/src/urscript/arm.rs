//! The motion built-ins that need the arm's joints and kinematics (`movej`, `movep`, `speedj`,
//! `speedl`, `servoj`, `servoc`, `stopj`, `get_inverse_kin`, `get_forward_kin`, the joint
//! positions and speeds, `is_within_safety_limits`), declared with their parameters as the
//! UR script manual names them, so that programs that use them compile.
//!
//! They work on the arm's kinematics ([`crate::kinematics`]: UR's DH
//! table of the claimed model). The cell moves the flange along lines and circles, so a
//! joint move (`movej`, `servoj`, `speedj`) is the straight line to its end pose, timed as the
//! joint move, and refused when that line would not end in the same joint configuration (a
//! flip of shoulder, elbow or wrist is not modelled); `speedl` keeps its speed for `t` (or
//! half a second, renewed by each call) and has no rotation. The interface the language
//! side calls: [`lookup`], [`params`], [`call`].

use nalgebra::{Isometry3, Vector3};

use super::Fault;
use super::call::{
    Ctx, Outcome, Param, ParamDefault, Wait, finite, int, opt, pose, positive, req, type_error,
};
use super::motion::{iso_mm, pose_m};
use super::value::Value;
use crate::kinematics::{self, Joints, within_limits};
use crate::robot::{LinearPath, MotionId};

/// A motion built-in that needs the arm's kinematics.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ArmBuiltin(&'static str);

use ParamDefault::{Float as F, None as N, Pose as P};

const MOVEJ: &[Param] = &[
    req("q"),
    opt("a", F(1.4)),
    opt("v", F(1.05)),
    opt("t", F(0.0)),
    opt("r", F(0.0)),
];
const MOVEP: &[Param] = &[
    req("pose"),
    opt("a", F(1.2)),
    opt("v", F(0.25)),
    opt("r", F(0.0)),
];
const SPEEDJ: &[Param] = &[req("qd"), req("a"), opt("t", N)];
const SPEEDL: &[Param] = &[req("xd"), req("a"), opt("t", N), opt("aRot", N)];
const SERVOJ: &[Param] = &[
    req("q"),
    opt("a", F(0.0)),
    opt("v", F(0.0)),
    opt("t", F(0.002)),
    opt("lookahead_time", F(0.1)),
    opt("gain", F(300.0)),
];
const SERVOC: &[Param] = &[
    req("pose"),
    opt("a", F(1.2)),
    opt("v", F(0.25)),
    opt("r", F(0.0)),
];
const STOPJ: &[Param] = &[req("a")];
const IK: &[Param] = &[
    req("x"),
    opt("qnear", N),
    opt("maxPositionError", F(1e-10)),
    opt("maxOrientationError", F(1e-10)),
    opt("tcp", N),
];
const FK: &[Param] = &[opt("q", N), opt("tcp", N)];
const NONE: &[Param] = &[];
const HISTORY: &[Param] = &[opt("steps", ParamDefault::Int(0))];
const SAFETY: &[Param] = &[req("pose"), opt("tcp", P([0.0; 6]))];

/// The built-in called `name`, and its parameters.
pub fn lookup(name: &str) -> Option<(ArmBuiltin, &'static [Param])> {
    let params = match name {
        "movej" => MOVEJ,
        "movep" => MOVEP,
        "speedj" => SPEEDJ,
        "speedl" => SPEEDL,
        "servoj" => SERVOJ,
        "servoc" => SERVOC,
        "stopj" => STOPJ,
        "get_inverse_kin" | "get_inverse_kin_has_solution" => IK,
        "get_forward_kin" => FK,
        "get_actual_joint_positions"
        | "get_target_joint_positions"
        | "get_joint_positions"
        | "get_actual_joint_speeds"
        | "get_target_joint_speeds" => NONE,
        "get_actual_joint_positions_history" => HISTORY,
        "is_within_safety_limits" => SAFETY,
        _ => return None,
    };
    let name = lookup_name(name)?;
    Some((ArmBuiltin(name), params))
}

fn lookup_name(name: &str) -> Option<&'static str> {
    const NAMES: &[&str] = &[
        "movej",
        "movep",
        "speedj",
        "speedl",
        "servoj",
        "servoc",
        "stopj",
        "get_inverse_kin",
        "get_inverse_kin_has_solution",
        "get_forward_kin",
        "get_actual_joint_positions",
        "get_target_joint_positions",
        "get_joint_positions",
        "get_actual_joint_speeds",
        "get_target_joint_speeds",
        "get_actual_joint_positions_history",
        "is_within_safety_limits",
    ];
    NAMES.iter().copied().find(|n| *n == name)
}

/// The parameters of `b`.
pub fn params(b: ArmBuiltin) -> &'static [Param] {
    lookup(b.0).map_or(NONE, |(_, p)| p)
}

/// The joints a `q` argument names: a list of six numbers, or a pose (then, as the UR
/// script manual says for `movej`, the inverse kinematics near the current joints).
fn joints_of(name: &str, param: &str, v: &Value, cx: &Ctx<'_>) -> Result<Joints, Fault> {
    if let Value::Pose(p) = v {
        let flange = iso_mm(p) * cx.robot.tcp.inverse();
        let near = cx.cell.joints().target;
        return cx.cell.arm().inverse_near(&flange, &near).ok_or_else(|| {
            format!("runtime error: `{name}`: {param}: inverse kinematics failed (out of reach)")
        });
    }
    let q = v
        .as_numbers()
        .and_then(|n| <[f64; 6]>::try_from(n).ok())
        .ok_or_else(|| type_error(name, param, "a list of 6 joint positions", v))?;
    if !within_limits(&q) {
        return Err(format!(
            "runtime error: `{name}`: {param} = {q:?} is beyond the joints' ±360° range"
        ));
    }
    Ok(q)
}

/// An optional TCP argument (`None`: the active TCP), flange frame, mm.
fn tcp_of(name: &str, v: &Value, cx: &Ctx<'_>) -> Result<Isometry3<f64>, Fault> {
    match v {
        Value::None => Ok(cx.robot.tcp),
        other => Ok(iso_mm(&pose(name, "tcp", other)?)),
    }
}

fn joint_list(q: &Joints, cx: &Ctx<'_>) -> Result<Outcome, Fault> {
    Ok(Outcome::Value(Value::numbers(q, cx.meter)?))
}

/// How long a joint move of `dq` rad takes at joint speed `v` and acceleration `a`
/// (trapezoidal, the largest joint leading), s.
fn joint_move_s(dq: f64, v: f64, a: f64) -> f64 {
    if v * v / a >= dq {
        2.0 * (dq / a).sqrt()
    } else {
        dq / v + v / a
    }
}

/// Sends the flange straight to `q`'s pose in `duration_s` (the cell moves the flange in
/// lines and circles, so a joint move is the line to its end, timed as the joint move), after
/// checking that the joints end at `q` along it (the same configuration).
fn move_to_joints(
    name: &str,
    q: &Joints,
    duration_s: f64,
    cx: &mut Ctx<'_>,
) -> Result<MotionId, Fault> {
    let arm = *cx.cell.arm();
    let start = cx.cell.planned_end_pose();
    let q0 = arm
        .inverse_near(&start, &cx.cell.joints().target)
        .ok_or_else(|| format!("runtime error: `{name}`: the arm's start pose has no joints"))?;
    let end = arm.forward(q);
    let path = LinearPath::new(&start, &end, &Vector3::zeros());
    let steps =
        ((path.length_mm() / 5.0 + path.turn_rad() / 0.035).ceil() as usize).clamp(1, 20_000);
    let reached = kinematics::follow(&arm, &q0, steps, |s| path.base_from_flange(s))
        .map_err(|e| format!("runtime error: `{name}`: {e}"))?;
    if kinematics::distance(&reached, q) > 1e-6 {
        return Err(format!(
            "runtime error: `{name}` to {q:?} changes the arm's configuration (it would end at \
             {reached:?}): the virtual controller moves the flange along a line, so it \
             does not model joint moves that flip the shoulder, elbow or wrist"
        ));
    }
    let d = path.length_mm().max(1e-3);
    let t = duration_s.max(1e-3);
    let limits = cx.cell.limits();
    // A line covered in exactly t: accelerate for half of it, brake for the other half (a
    // slower one if the cell's tool limits need it).
    let speed = (2.0 * d / t).min(limits.max_speed_mm_s);
    let accel = (4.0 * d / (t * t)).min(limits.max_accel_mm_s2);
    let tcp = Isometry3::identity();
    cx.robot
        .planner
        .movel(cx.thread, &end, &tcp, speed, accel, cx.cell)
        .map_err(|e| format!("runtime error: `{name}`: {e}"))
}

/// Calls `b` with its arguments in parameter order.
pub fn call(b: ArmBuiltin, args: &[Value], cx: &mut Ctx<'_>) -> Result<Outcome, Fault> {
    let name = b.0;
    let joints_now = cx.cell.joints_at(cx.sample.time_s);
    match name {
        "movej" => {
            let q = joints_of(name, "q", &args[0], cx)?;
            let a = positive(name, "a", &args[1])?;
            let v = positive(name, "v", &args[2])?;
            let t = finite(name, "t", &args[3])?;
            let r = finite(name, "r", &args[4])?;
            if t < 0.0 || r < 0.0 {
                return Err(format!(
                    "runtime error: `movej`: t = {t} or r = {r} is negative"
                ));
            }
            if cx.robot.planner.moved_by_other(cx.thread) {
                return Err("runtime error: `movej` while another thread moves the robot".into());
            }
            let from = cx
                .cell
                .arm()
                .inverse_near(&cx.cell.planned_end_pose(), &cx.cell.joints().target)
                .unwrap_or(joints_now.target);
            let dq = kinematics::distance(&q, &from);
            let duration = if t > 0.0 { t } else { joint_move_s(dq, v, a) };
            let id = move_to_joints(name, &q, duration, cx)?;
            Ok(Outcome::Block(Value::None, Wait::Motion(id)))
        }
        "servoj" => {
            // servoj(q, a, v, t, lookahead_time, gain): to q in t; blocks for t.
            let q = joints_of(name, "q", &args[0], cx)?;
            let t = positive(name, "t", &args[3])?;
            finite(name, "lookahead_time", &args[4])?;
            finite(name, "gain", &args[5])?;
            cx.robot
                .planner
                .stop(cx.cell.limits().max_accel_mm_s2, cx.cell);
            move_to_joints(name, &q, t, cx)?;
            Ok(Outcome::Block(
                Value::None,
                Wait::Until(cx.sample.time_s + t),
            ))
        }
        "movep" | "servoc" => {
            // Process moves at constant tool speed: the cell's straight move.
            let target = pose(name, "pose", &args[0])?;
            let a = positive(name, "a", &args[1])?;
            let v = positive(name, "v", &args[2])?;
            finite(name, "r", &args[3])?;
            if cx.robot.planner.moved_by_other(cx.thread) {
                return Err(format!(
                    "runtime error: `{name}` while another thread moves the robot"
                ));
            }
            let tcp = cx.robot.tcp;
            let id = cx.robot.planner.movel(
                cx.thread,
                &iso_mm(&target),
                &tcp,
                v * 1000.0,
                a * 1000.0,
                cx.cell,
            )?;
            Ok(Outcome::Block(Value::None, Wait::Motion(id)))
        }
        "speedl" => {
            // speedl(xd, a, t): the tool at xd (m/s) until t has passed, then braking at a.
            let xd = pose_or_vector(name, "xd", &args[0])?;
            let a = positive(name, "a", &args[1])?;
            let t = match &args[2] {
                Value::None => None,
                v => Some(finite(name, "t", v)?),
            };
            if xd[3..].iter().any(|w| w.abs() > 1e-9) {
                return Err(
                    "runtime error: `speedl` with a rotational speed is not modelled by the \
                     virtual controller (the cell turns the tool only along a move)"
                        .into(),
                );
            }
            let v = Vector3::new(xd[0], xd[1], xd[2]) * 1000.0;
            // The same speed again while its line runs (a client's control loop calls
            // speedl every step): the robot keeps going.
            let same = cx
                .robot
                .speed
                .is_some_and(|(x, id)| x == xd && !cx.sample.motion.is_over(id));
            let run_s = t.filter(|t| *t > 0.0).unwrap_or(SPEED_WITHOUT_TIME_S);
            let speed = v.norm();
            if !same {
                cx.robot.speed = None;
                cx.robot.planner.stop(a * 1000.0, cx.cell);
            }
            if !same && speed > 1e-9 {
                // From where the stop just planned brings the flange to rest.
                let from = cx.cell.planned_end_pose();
                let travel = speed * run_s + speed * speed / (2.0 * a * 1000.0);
                let to = Isometry3::from_parts(
                    (from.translation.vector + v.normalize() * travel).into(),
                    from.rotation,
                );
                let tcp = Isometry3::identity();
                let id = cx
                    .robot
                    .planner
                    .movel(cx.thread, &to, &tcp, speed, a * 1000.0, cx.cell)
                    .map_err(|e| format!("runtime error: `speedl`: {e}"))?;
                cx.robot.speed = Some((xd, id));
            }
            match t {
                Some(t) if t > 0.0 => Ok(Outcome::Block(
                    Value::None,
                    Wait::Until(cx.sample.time_s + t),
                )),
                _ => Ok(Outcome::Block(Value::None, Wait::Tick)),
            }
        }
        "speedj" => {
            let qd = pose_or_vector(name, "qd", &args[0])?;
            positive(name, "a", &args[1])?;
            let t = match &args[2] {
                Value::None => {
                    return Err(
                        "runtime error: `speedj` without a time t is not modelled by \
                                the virtual controller"
                            .into(),
                    );
                }
                v => positive(name, "t", v)?,
            };
            let q: Joints = std::array::from_fn(|i| joints_now.target[i] + qd[i] * t);
            move_to_joints(name, &q, t, cx)?;
            Ok(Outcome::Block(
                Value::None,
                Wait::Until(cx.sample.time_s + t),
            ))
        }
        "stopj" => {
            // Joint deceleration at about a metre from the base: the tool's, in mm/s².
            let a = positive(name, "a", &args[0])?;
            cx.robot.planner.stop(a * 1000.0, cx.cell);
            cx.robot.speed = None;
            Ok(Outcome::Block(Value::None, Wait::Still))
        }
        "get_inverse_kin" | "get_inverse_kin_has_solution" => {
            let x = pose(name, "x", &args[0])?;
            let near = match &args[1] {
                Value::None => joints_now.actual,
                v => joints_of(name, "qnear", v, cx)?,
            };
            let tcp = tcp_of(name, &args[4], cx)?;
            let flange = iso_mm(&x) * tcp.inverse();
            let q = cx.cell.arm().inverse_near(&flange, &near);
            if name == "get_inverse_kin_has_solution" {
                return Ok(Outcome::Value(Value::Bool(q.is_some())));
            }
            let q = q.ok_or_else(|| {
                format!(
                    "runtime error: `get_inverse_kin`: no joint solution for {} (out of the \
                     {}'s reach)",
                    super::value::text(&Value::Pose(x)),
                    cx.cell.model()
                )
            })?;
            joint_list(&q, cx)
        }
        "get_forward_kin" => {
            let q = match &args[0] {
                Value::None => joints_now.actual,
                v => joints_of(name, "q", v, cx)?,
            };
            let tcp = tcp_of(name, &args[1], cx)?;
            Ok(Outcome::Value(Value::Pose(pose_m(
                &(cx.cell.arm().forward(&q) * tcp),
            ))))
        }
        "get_actual_joint_positions" | "get_joint_positions" => joint_list(&joints_now.actual, cx),
        "get_target_joint_positions" => joint_list(&joints_now.target, cx),
        "get_actual_joint_speeds" => joint_list(&joints_now.speed, cx),
        "get_target_joint_speeds" => joint_list(&joints_now.target_speed, cx),
        "get_actual_joint_positions_history" => {
            let steps = int(name, "steps", &args[0])?;
            match steps {
                0 => joint_list(&joints_now.actual, cx),
                _ => Err(format!(
                    "runtime error: `{name}` of {steps} steps back is not modelled by the \
                     virtual controller (only the current joints)"
                )),
            }
        }
        "is_within_safety_limits" => {
            let p = pose(name, "pose", &args[0])?;
            let tcp = iso_mm(&pose(name, "tcp", &args[1])?);
            let flange = iso_mm(&p) * tcp.inverse();
            let ok = cx
                .cell
                .arm()
                .inverse_near(&flange, &joints_now.target)
                .is_some();
            Ok(Outcome::Value(Value::Bool(ok)))
        }
        other => Err(format!("runtime error: `{other}` is not an arm built-in")),
    }
}

/// How long a `speedl` without a time keeps its speed, s, unless a stop comes first (ur_rtde
/// calls `speedl` every step and ends with `stopl`; the same speed again keeps the line).
const SPEED_WITHOUT_TIME_S: f64 = 5.0;

/// Six numbers given as a pose or a list (`speedl`'s `xd`, `speedj`'s `qd`).
fn pose_or_vector(name: &str, param: &str, v: &Value) -> Result<[f64; 6], Fault> {
    let x = v
        .pose6()
        .ok_or_else(|| type_error(name, param, "six numbers", v))?;
    if x.iter().all(|x| x.is_finite()) {
        Ok(x)
    } else {
        Err(format!("runtime error: `{name}`: {param} is not finite"))
    }
}
