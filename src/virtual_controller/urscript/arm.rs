//! The motion built-ins that need the arm's joints and kinematics (`movej`, `movep`, `speedj`,
//! `speedl`, `servoj`, `servoc`, `stopj`, `get_inverse_kin`, `get_forward_kin`, the joint
//! positions and speeds, `is_within_safety_limits`), declared with their parameters as the
//! UR script manual names them, so that programs that use them compile.
//!
//! PLACEHOLDER of the language side (vclang): the arm side (vcarm) replaces this file with the
//! kinematics per robot model; until then each of these calls is a runtime error that says
//! so. The interface the language side calls: [`lookup`], [`params`], [`call`].

use super::Fault;
use super::builtins::{Ctx, Outcome, Param, ParamDefault, opt, req};
use super::value::Value;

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

/// Calls `b` with its arguments in parameter order.
pub fn call(b: ArmBuiltin, _args: &[Value], _cx: &mut Ctx<'_>) -> Result<Outcome, Fault> {
    Err(format!(
        "runtime error: `{}` needs the arm's kinematics, which this build of the virtual \
         controller does not have",
        b.0
    ))
}
