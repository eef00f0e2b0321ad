//! The URScript built-in functions the virtual controller knows, with their parameters as
//! the UR script manual names them (so keyword arguments such as `a=`, `v=`, `r=`, `mode=`
//! are checked at compile time), and what each does on the virtual cell.
//!
//! The list is what real clients' scripts call: tcfcal's control script, SDU ur_rtde 1.6.5's
//! `rtde_control.script` as `RTDEControlInterface` uploads it, URCL's
//! `external_control.urscript` as URCL fills it, python-urx's one-line programs and UR's
//! RTDE examples. The motion built-ins that need the arm's joints and kinematics (`movej`,
//! `speedj`, `servoj`, `get_inverse_kin`, ...) are in [`super::arm`].
//!
//! Units are the robot's: m, m/s, m/s², rad, poses as `p[x, y, z, rx, ry, rz]` with an
//! axis-angle rotation. A built-in called with a value of the wrong type is a runtime error,
//! as on a controller. What the virtual cell has no model of (force mode, freedrive, payload,
//! tool voltage, an external force sensor) is taken and remembered where a later call reads
//! it back (`get_target_payload`), and otherwise has no effect: docs/ur-setup.md lists them.

use nalgebra::Isometry3;

use super::arm::{self, ArmBuiltin};
use super::call::{
    Ctx, MAX_MESSAGES, Outcome, Param, ParamDefault, RobotState, Wait, boolean, finite, float, int,
    number, opt, pose, positive, register, req, rounded, string, type_error, vector,
};
use super::motion::{iso_m, iso_mm, pose_m, pose_of};
use super::value::{self, Value};
use super::{Fault, Watchdog, WatchdogAction};

/// The built-in functions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Builtin {
    Movel,
    Movec,
    Stopl,
    SetTcp,
    GetTcpOffset,
    PoseTrans,
    PoseInv,
    PoseAdd,
    PoseSub,
    PoseDist,
    GetTargetTcpPose,
    GetActualTcpPose,
    GetActualToolFlangePose,
    GetTcpSpeed,
    Norm,
    Ceil,
    Floor,
    D2r,
    R2d,
    Sin,
    Cos,
    Tan,
    Asin,
    Acos,
    Atan,
    Atan2,
    Sqrt,
    Fabs,
    Pow,
    Log,
    GetListLength,
    StrCat,
    ToStr,
    StrLen,
    StrEmpty,
    StrFind,
    StrSub,
    ReadInputInt,
    ReadInputFloat,
    ReadInputBool,
    ReadOutputInt,
    ReadOutputFloat,
    ReadOutputBool,
    WriteOutputInt,
    WriteOutputFloat,
    WriteOutputBool,
    RtdeSetWatchdog,
    Textmsg,
    Popup,
    Sync,
    Sleep,
    GetSteptime,
    Time,
    ProtectiveStop,
    IsSteady,
    SetPayload,
    SetTargetPayload,
    GetTargetPayload,
    GetTargetPayloadCog,
    GetTargetPayloadInertia,
    /// Taken and without effect on the cell (no model of it); the name says which.
    NoEffect(&'static str),
    /// A built-in that gives a fixed value the cell has no model of (torques, forces).
    Zeros(&'static str, usize),
    ToolContact,
    GetFreedriveStatus,
    GetTargetWaypoint,
    SocketOpen,
    SocketClose,
    SocketSend,
    SocketReadNumbers,
    SocketReadString,
    /// A motion built-in that needs the arm's joints (vcarm's [`super::arm`]).
    Arm(ArmBuiltin),
}

use ParamDefault::{
    Bool as B_, Float as F, Int as I, None as N, Numbers as L, Pose as P, Str as S,
};

const ZERO_POSE: [f64; 6] = [0.0; 6];

// Parameters and defaults as in the UR script manual (e-Series 5.x).
const MOVEL: &[Param] = &[
    req("pose"),
    opt("a", F(1.2)),
    opt("v", F(0.25)),
    opt("t", F(0.0)),
    opt("r", F(0.0)),
];
const MOVEC: &[Param] = &[
    req("pose_via"),
    req("pose_to"),
    opt("a", F(1.2)),
    opt("v", F(0.25)),
    opt("r", F(0.0)),
    opt("mode", I(0)),
];
const STOPL: &[Param] = &[req("a"), opt("aRot", F(0.0))];
const ONE_POSE: &[Param] = &[req("pose")];
const TWO_POSES: &[Param] = &[req("p_from"), req("p_to")];
const POSE_TRANS: &[Param] = &[req("p_from"), req("p_from_to")];
const POSE_INV: &[Param] = &[req("p_from")];
const NONE: &[Param] = &[];
const NORM: &[Param] = &[req("a")];
const ONE_F: &[Param] = &[req("f")];
const ATAN2: &[Param] = &[req("x"), req("y")];
const POW: &[Param] = &[req("base"), req("exponent")];
const LOG: &[Param] = &[req("b"), req("f")];
const LIST: &[Param] = &[req("list")];
const D2R: &[Param] = &[req("d")];
const R2D: &[Param] = &[req("r")];
const STR_CAT: &[Param] = &[req("op1"), req("op2")];
const TO_STR: &[Param] = &[req("val")];
const STR: &[Param] = &[req("str")];
const STR_FIND: &[Param] = &[req("s1"), req("s2"), opt("start_from", I(0))];
const STR_SUB: &[Param] = &[req("src"), req("index"), opt("len", I(-1))];
const ADDRESS: &[Param] = &[req("address")];
const WRITE: &[Param] = &[req("address"), req("value")];
const WATCHDOG: &[Param] = &[
    req("variable_name"),
    req("min_frequency"),
    opt("action", S("pause")),
];
const TEXTMSG: &[Param] = &[req("s1"), opt("s2", S(""))];
const POPUP: &[Param] = &[
    req("s"),
    opt("title", S("Popup")),
    opt("warning", B_(false)),
    opt("error", B_(false)),
    opt("blocking", B_(false)),
];
const SLEEP: &[Param] = &[req("t")];
const SET_PAYLOAD: &[Param] = &[req("m"), opt("cog", N)];
const SET_TARGET_PAYLOAD: &[Param] = &[
    req("m"),
    req("cog"),
    opt("inertia", L(&[0.0; 6])),
    opt("transition_time", F(0.0)),
];
const ONE_VALUE: &[Param] = &[req("value")];
const FORCE_MODE: &[Param] = &[
    req("task_frame"),
    req("selection_vector"),
    req("wrench"),
    req("type"),
    req("limits"),
];
const FREEDRIVE: &[Param] = &[opt("freeAxes", L(&[1.0; 6])), opt("feature", P(ZERO_POSE))];
const TOOL_CONTACT: &[Param] = &[req("direction")];
const FT_INPUT: &[Param] = &[
    req("enable"),
    opt("sensor_mass", F(0.0)),
    opt("sensor_measuring_offset", L(&[0.0; 3])),
    opt("sensor_cog", L(&[0.0; 3])),
];
const TOOL_COMMUNICATION: &[Param] = &[
    req("enabled"),
    req("baud_rate"),
    req("parity"),
    req("stop_bits"),
    req("rx_idle_chars"),
    req("tx_idle_chars"),
];
const DIGITAL_OUT: &[Param] = &[req("n"), req("b")];
const SOCKET_OPEN: &[Param] = &[
    req("address"),
    req("port"),
    opt("socket_name", S("socket_0")),
];
const SOCKET_NAME: &[Param] = &[opt("socket_name", S("socket_0"))];
const SOCKET_SEND: &[Param] = &[req("value"), opt("socket_name", S("socket_0"))];
const SOCKET_READ: &[Param] = &[
    req("number"),
    opt("socket_name", S("socket_0")),
    opt("timeout", F(2.0)),
];
const SOCKET_READ_STRING: &[Param] = &[
    opt("socket_name", S("socket_0")),
    opt("prefix", S("")),
    opt("suffix", S("")),
    opt("interpret_escape", B_(false)),
    opt("timeout", F(2.0)),
];

/// The built-in called `name`, and its parameters.
pub fn lookup(name: &str) -> Option<(Builtin, &'static [Param])> {
    use Builtin as B;
    let b = match name {
        "movel" => B::Movel,
        "movec" => B::Movec,
        "stopl" => B::Stopl,
        "set_tcp" => B::SetTcp,
        "get_tcp_offset" => B::GetTcpOffset,
        "pose_trans" => B::PoseTrans,
        "pose_inv" => B::PoseInv,
        "pose_add" => B::PoseAdd,
        "pose_sub" => B::PoseSub,
        "pose_dist" => B::PoseDist,
        "get_target_tcp_pose" => B::GetTargetTcpPose,
        "get_actual_tcp_pose" => B::GetActualTcpPose,
        "get_actual_tool_flange_pose" => B::GetActualToolFlangePose,
        "get_actual_tcp_speed" | "get_target_tcp_speed" => B::GetTcpSpeed,
        "norm" => B::Norm,
        "ceil" => B::Ceil,
        "floor" => B::Floor,
        "d2r" => B::D2r,
        "r2d" => B::R2d,
        "sin" => B::Sin,
        "cos" => B::Cos,
        "tan" => B::Tan,
        "asin" => B::Asin,
        "acos" => B::Acos,
        "atan" => B::Atan,
        "atan2" => B::Atan2,
        "sqrt" => B::Sqrt,
        "fabs" => B::Fabs,
        "pow" => B::Pow,
        "log" => B::Log,
        "get_list_length" => B::GetListLength,
        "str_cat" => B::StrCat,
        "to_str" => B::ToStr,
        "str_len" => B::StrLen,
        "str_empty" => B::StrEmpty,
        "str_find" => B::StrFind,
        "str_sub" => B::StrSub,
        "read_input_integer_register" => B::ReadInputInt,
        "read_input_float_register" => B::ReadInputFloat,
        "read_input_boolean_register" => B::ReadInputBool,
        "read_output_integer_register" => B::ReadOutputInt,
        "read_output_float_register" => B::ReadOutputFloat,
        "read_output_boolean_register" => B::ReadOutputBool,
        "write_output_integer_register" => B::WriteOutputInt,
        "write_output_float_register" => B::WriteOutputFloat,
        "write_output_boolean_register" => B::WriteOutputBool,
        "rtde_set_watchdog" => B::RtdeSetWatchdog,
        "textmsg" => B::Textmsg,
        "popup" => B::Popup,
        "sync" => B::Sync,
        "sleep" => B::Sleep,
        "get_steptime" => B::GetSteptime,
        "time" => B::Time,
        "protective_stop" => B::ProtectiveStop,
        "is_steady" => B::IsSteady,
        "set_payload" => B::SetPayload,
        "set_target_payload" => B::SetTargetPayload,
        "get_target_payload" => B::GetTargetPayload,
        "get_target_payload_cog" => B::GetTargetPayloadCog,
        "get_target_payload_inertia" => B::GetTargetPayloadInertia,
        "set_gravity" => B::NoEffect("set_gravity"),
        "set_tool_voltage" => B::NoEffect("set_tool_voltage"),
        "set_tool_communication" => B::NoEffect("set_tool_communication"),
        "zero_ftsensor" => B::NoEffect("zero_ftsensor"),
        "force_mode" => B::NoEffect("force_mode"),
        "end_force_mode" => B::NoEffect("end_force_mode"),
        "force_mode_set_damping" => B::NoEffect("force_mode_set_damping"),
        "force_mode_set_gain_scaling" => B::NoEffect("force_mode_set_gain_scaling"),
        "freedrive_mode" => B::NoEffect("freedrive_mode"),
        "end_freedrive_mode" => B::NoEffect("end_freedrive_mode"),
        "teach_mode" => B::NoEffect("teach_mode"),
        "end_teach_mode" => B::NoEffect("end_teach_mode"),
        "ft_rtde_input_enable" => B::NoEffect("ft_rtde_input_enable"),
        "enable_external_ft_sensor" => B::NoEffect("enable_external_ft_sensor"),
        "set_standard_digital_out" => B::NoEffect("set_standard_digital_out"),
        "set_configurable_digital_out" => B::NoEffect("set_configurable_digital_out"),
        "set_tool_digital_out" => B::NoEffect("set_tool_digital_out"),
        "get_joint_torques" => B::Zeros("get_joint_torques", 6),
        "get_tcp_force" => B::Zeros("get_tcp_force", 6),
        "tool_contact" => B::ToolContact,
        "get_freedrive_status" => B::GetFreedriveStatus,
        "get_target_waypoint" => B::GetTargetWaypoint,
        "socket_open" => B::SocketOpen,
        "socket_close" => B::SocketClose,
        "socket_send_int" | "socket_send_string" | "socket_send_line" | "socket_send_byte" => {
            B::SocketSend
        }
        "socket_read_binary_integer" | "socket_read_ascii_float" => B::SocketReadNumbers,
        "socket_read_string" => B::SocketReadString,
        _ => {
            let (a, params) = arm::lookup(name)?;
            return Some((B::Arm(a), params));
        }
    };
    Some((b, params(b)))
}

/// The parameters of `b`.
pub fn params(b: Builtin) -> &'static [Param] {
    use Builtin as B;
    match b {
        B::Movel => MOVEL,
        B::Movec => MOVEC,
        B::Stopl => STOPL,
        B::SetTcp => ONE_POSE,
        B::PoseTrans => POSE_TRANS,
        B::PoseInv => POSE_INV,
        B::PoseAdd | B::PoseSub | B::PoseDist => TWO_POSES,
        B::GetTargetTcpPose
        | B::GetActualTcpPose
        | B::GetActualToolFlangePose
        | B::GetTcpSpeed
        | B::GetTcpOffset
        | B::Sync
        | B::GetSteptime
        | B::Time
        | B::ProtectiveStop
        | B::IsSteady
        | B::GetTargetPayload
        | B::GetTargetPayloadCog
        | B::GetTargetPayloadInertia
        | B::Zeros(..)
        | B::GetFreedriveStatus
        | B::GetTargetWaypoint => NONE,
        B::Norm => NORM,
        B::Ceil
        | B::Floor
        | B::Sin
        | B::Cos
        | B::Tan
        | B::Asin
        | B::Acos
        | B::Atan
        | B::Sqrt
        | B::Fabs => ONE_F,
        B::Atan2 => ATAN2,
        B::Pow => POW,
        B::Log => LOG,
        B::GetListLength => LIST,
        B::D2r => D2R,
        B::R2d => R2D,
        B::StrCat => STR_CAT,
        B::ToStr => TO_STR,
        B::StrLen | B::StrEmpty => STR,
        B::StrFind => STR_FIND,
        B::StrSub => STR_SUB,
        B::ReadInputInt
        | B::ReadInputFloat
        | B::ReadInputBool
        | B::ReadOutputInt
        | B::ReadOutputFloat
        | B::ReadOutputBool => ADDRESS,
        B::WriteOutputInt | B::WriteOutputFloat | B::WriteOutputBool => WRITE,
        B::RtdeSetWatchdog => WATCHDOG,
        B::Textmsg => TEXTMSG,
        B::Popup => POPUP,
        B::Sleep => SLEEP,
        B::SetPayload => SET_PAYLOAD,
        B::SetTargetPayload => SET_TARGET_PAYLOAD,
        B::NoEffect(name) => match name {
            "force_mode" => FORCE_MODE,
            "freedrive_mode" => FREEDRIVE,
            "ft_rtde_input_enable" | "enable_external_ft_sensor" => FT_INPUT,
            "set_tool_communication" => TOOL_COMMUNICATION,
            "set_standard_digital_out"
            | "set_configurable_digital_out"
            | "set_tool_digital_out" => DIGITAL_OUT,
            "set_gravity"
            | "set_tool_voltage"
            | "force_mode_set_damping"
            | "force_mode_set_gain_scaling" => ONE_VALUE,
            _ => NONE,
        },
        B::ToolContact => TOOL_CONTACT,
        B::SocketOpen => SOCKET_OPEN,
        B::SocketClose => SOCKET_NAME,
        B::SocketSend => SOCKET_SEND,
        B::SocketReadNumbers => SOCKET_READ,
        B::SocketReadString => SOCKET_READ_STRING,
        B::Arm(a) => arm::params(a),
    }
}

/// Calls `b` with its arguments in parameter order.
#[allow(clippy::too_many_lines)]
pub fn call(b: Builtin, args: &[Value], cx: &mut Ctx<'_>) -> Result<Outcome, Fault> {
    use Builtin as B;
    let done = |v| Ok(Outcome::Value(v));
    let none = Ok(Outcome::Value(Value::None));
    let meter = cx.meter;
    match b {
        B::Movel => {
            let target = pose("movel", "pose", &args[0])?;
            let a = positive("movel", "a", &args[1])?;
            let v = positive("movel", "v", &args[2])?;
            let t = finite("movel", "t", &args[3])?;
            let r = finite("movel", "r", &args[4])?;
            if t < 0.0 {
                return Err(format!("runtime error: `movel`: time t = {t} is negative"));
            }
            if r < 0.0 {
                return Err(format!(
                    "runtime error: `movel`: blend radius r = {r} is negative"
                ));
            }
            if cx.robot.planner.moved_by_other(cx.thread) {
                return Err("runtime error: `movel` while another thread moves the robot".into());
            }
            let tcp = cx.robot.tcp;
            let target = iso_mm(&target);
            // With a time, the motion takes that time and a and v are not used (UR script
            // manual, movel: "t: time [S]"; URCL: "velocity and acceleration parameters will
            // be ignored if there is a time > 0 given"): a profile that accelerates for half
            // of t and brakes for the other half covers the distance in exactly t.
            let (speed, accel) = if t > 0.0 {
                let from = cx.cell.planned_end_pose() * tcp;
                let d = (target.translation.vector - from.translation.vector).norm();
                let d = d.max(1e-3);
                (2.0 * d / t, 4.0 * d / (t * t))
            } else {
                (v * 1000.0, a * 1000.0)
            };
            let id = cx
                .robot
                .planner
                .movel(cx.thread, &target, &tcp, speed, accel, cx.cell)?;
            Ok(Outcome::Block(Value::None, Wait::Motion(id)))
        }
        B::Movec => {
            let via = pose("movec", "pose_via", &args[0])?;
            let to = pose("movec", "pose_to", &args[1])?;
            let a = positive("movec", "a", &args[2])?;
            let v = positive("movec", "v", &args[3])?;
            let r = finite("movec", "r", &args[4])?;
            let mode = int("movec", "mode", &args[5])?;
            // Mode 0: the orientation is interpolated from the current pose to pose_to's;
            // mode 1: kept relative to the arc's tangent (UR script manual, movec).
            match mode {
                0 => {}
                1 => {
                    return Err("runtime error: `movec` mode 1 (the tool turning with the arc's tangent) is not modelled by the virtual controller".into());
                }
                other => {
                    return Err(format!(
                        "runtime error: `movec`: mode {other} is not 0 or 1"
                    ));
                }
            }
            if r < 0.0 {
                return Err(format!(
                    "runtime error: `movec`: blend radius r = {r} is negative"
                ));
            }
            if cx.robot.planner.moved_by_other(cx.thread) {
                return Err("runtime error: `movec` while another thread moves the robot".into());
            }
            let tcp = cx.robot.tcp;
            let sent = cx.robot.planner.movec(
                cx.thread,
                &iso_mm(&via),
                &iso_mm(&to),
                &tcp,
                v * 1000.0,
                a * 1000.0,
                r * 1000.0,
                cx.cell,
            )?;
            match (sent, cx.robot.planner.take_backlog()) {
                (Some(id), _) => Ok(Outcome::Block(Value::None, Wait::Motion(id))),
                (None, Some(earlier)) => Ok(Outcome::Block(Value::None, Wait::Motion(earlier))),
                (None, None) => none,
            }
        }
        B::Stopl => {
            // stopl(a, aRot): decelerate the tool to rest at a (m/s²) along the path (UR
            // script manual); a stop under way (a killed motion's) is re-planned at a.
            let a = positive("stopl", "a", &args[0])?;
            number("stopl", "aRot", &args[1])?;
            cx.robot.planner.stop(a * 1000.0, cx.cell);
            cx.robot.speed = None;
            Ok(Outcome::Block(Value::None, Wait::Still))
        }
        B::SetTcp => {
            let p = pose("set_tcp", "pose", &args[0])?;
            cx.robot.tcp = iso_mm(&p);
            none
        }
        B::GetTcpOffset => done(Value::Pose(pose_m(&cx.robot.tcp))),
        // pose_trans(p_from, p_from_to): p_from_to, given in the frame p_from, in the frame
        // p_from is given in (UR script manual): the composition p_from * p_from_to.
        B::PoseTrans => {
            let from = pose("pose_trans", "p_from", &args[0])?;
            let from_to = pose("pose_trans", "p_from_to", &args[1])?;
            done(Value::Pose(pose_of(&(iso_m(&from) * iso_m(&from_to)))))
        }
        B::PoseInv => {
            let p = pose("pose_inv", "p_from", &args[0])?;
            done(Value::Pose(pose_of(&iso_m(&p).inverse())))
        }
        // pose_add: "The translation part of the pose is added and the rotation part is
        // the composition" (UR script manual); pose_sub the inverse of it.
        B::PoseAdd | B::PoseSub => {
            let name = if b == B::PoseAdd {
                "pose_add"
            } else {
                "pose_sub"
            };
            let p1 = iso_m(&pose(name, "p_1", &args[0])?);
            let p2 = iso_m(&pose(name, "p_2", &args[1])?);
            let (t, r) = if b == B::PoseAdd {
                (
                    p1.translation.vector + p2.translation.vector,
                    p2.rotation * p1.rotation,
                )
            } else {
                (
                    p1.translation.vector - p2.translation.vector,
                    p2.rotation.inverse() * p1.rotation,
                )
            };
            done(Value::Pose(pose_of(&Isometry3::from_parts(t.into(), r))))
        }
        B::PoseDist => {
            let p1 = pose("pose_dist", "p_from", &args[0])?;
            let p2 = pose("pose_dist", "p_to", &args[1])?;
            float(
                "pose_dist",
                ((p1[0] - p2[0]).powi(2) + (p1[1] - p2[1]).powi(2) + (p1[2] - p2[2]).powi(2))
                    .sqrt(),
            )
        }
        B::GetTargetTcpPose => done(Value::Pose(pose_m(&(cx.cell.target_pose() * cx.robot.tcp)))),
        B::GetActualTcpPose => done(Value::Pose(pose_m(
            &(cx.sample.base_from_flange * cx.robot.tcp),
        ))),
        B::GetActualToolFlangePose => done(Value::Pose(pose_m(&cx.sample.base_from_flange))),
        B::GetTcpSpeed => {
            // The cell reports poses, not speeds, tick by tick: the speed of the commanded
            // motion is not at hand here; the TCP's translation speed is 0 at rest.
            let moving = cx.sample.motion.executing.is_some();
            if moving {
                Err("runtime error: the TCP speed of a moving robot is not modelled by the virtual controller".into())
            } else {
                done(Value::numbers(&[0.0; 6], meter)?)
            }
        }
        // The script manual (e-Series Script Directory, urmath `norm(a)`): "Float: In this
        // case fabs(a) is returned. Int: In this case abs(a) is returned", a list or pose
        // its euclidean norm (`norm(-8)` returns 8, `norm(-5.3)` 5.3).
        B::Norm => match &args[0] {
            Value::Int(i) => match i.checked_abs() {
                Some(a) => done(Value::Int(a)),
                None => Err(format!("runtime error: `norm` of {i} is out of range")),
            },
            Value::Float(x) => float("norm", x.abs()),
            Value::Pose(p) => float("norm", p.iter().map(|x| x * x).sum::<f64>().sqrt()),
            other => match other.as_numbers() {
                Some(v) => float("norm", v.iter().map(|x| x * x).sum::<f64>().sqrt()),
                None => Err(type_error("norm", "a", "a number, list or pose", other)),
            },
        },
        // ceil and floor give an int: the script manual (e-Series Script Directory, urmath
        // `ceil(f)` and `floor(f)`) says "Return Value: rounded integer", with `ceil(1.43)`
        // "Returns 2" and `floor(1.53)` "Returns 1", where float results are written as
        // floats (`cos(1.57)` "Returns 0.0", `pow(5.,3)` "Returns 125."). A value no int
        // register (INT32) could hold, or not finite, is a runtime error here: what a real
        // controller makes of it is not documented, and an error is the stricter side.
        B::Ceil => rounded("ceil", number("ceil", "f", &args[0])?.ceil()),
        B::Floor => rounded("floor", number("floor", "f", &args[0])?.floor()),
        // "Returns the radian value of 'd' degrees. Actually: (d/180)*MATH_PI": a float,
        // whether d is an int or a float.
        B::D2r => float("d2r", number("d2r", "d", &args[0])?.to_radians()),
        B::R2d => float("r2d", number("r2d", "r", &args[0])?.to_degrees()),
        B::Sin => float("sin", number("sin", "f", &args[0])?.sin()),
        B::Cos => float("cos", number("cos", "f", &args[0])?.cos()),
        B::Tan => float("tan", number("tan", "f", &args[0])?.tan()),
        B::Asin => float("asin", number("asin", "f", &args[0])?.asin()),
        B::Acos => float("acos", number("acos", "f", &args[0])?.acos()),
        B::Atan => float("atan", number("atan", "f", &args[0])?.atan()),
        // atan2(x, y): "Returns the arc tangent of x/y" (UR script manual).
        B::Atan2 => {
            let x = number("atan2", "x", &args[0])?;
            let y = number("atan2", "y", &args[1])?;
            float("atan2", x.atan2(y))
        }
        B::Sqrt => {
            let x = number("sqrt", "f", &args[0])?;
            if x < 0.0 {
                return Err(format!("runtime error: `sqrt` of {x}"));
            }
            float("sqrt", x.sqrt())
        }
        B::Fabs => float("fabs", number("fabs", "f", &args[0])?.abs()),
        // pow(base, exponent): a float ("pow(5.,3)" returns "125."); a negative base with a
        // fractional exponent has no real value, an error here.
        B::Pow => {
            let base = number("pow", "base", &args[0])?;
            let exponent = number("pow", "exponent", &args[1])?;
            float("pow", base.powf(exponent))
        }
        B::Log => {
            let base = number("log", "b", &args[0])?;
            let x = number("log", "f", &args[1])?;
            if base <= 0.0 || base == 1.0 || x <= 0.0 {
                return Err(format!("runtime error: `log` of {x} to the base {base}"));
            }
            float("log", x.log(base))
        }
        B::GetListLength => match &args[0] {
            Value::List(l) => done(Value::Int(l.items.len() as i64)),
            other => Err(type_error("get_list_length", "list", "a list", other)),
        },
        B::StrCat => {
            let mut s = value::text(&args[0]);
            s.push_str(&value::text(&args[1]));
            done(Value::string(s, meter)?)
        }
        B::ToStr => done(Value::string(value::text(&args[0]), meter)?),
        B::StrLen => done(Value::Int(
            string("str_len", "str", &args[0])?.chars().count() as i64,
        )),
        B::StrEmpty => done(Value::Bool(
            string("str_empty", "str", &args[0])?.is_empty(),
        )),
        B::StrFind => {
            let s1: Vec<char> = string("str_find", "s1", &args[0])?.chars().collect();
            let s2: Vec<char> = string("str_find", "s2", &args[1])?.chars().collect();
            let from = int("str_find", "start_from", &args[2])?;
            let from = usize::try_from(from).unwrap_or(0);
            let found = (from..=s1.len().saturating_sub(s2.len()))
                .find(|i| s1.get(*i..*i + s2.len()) == Some(&s2[..]));
            done(Value::Int(found.map_or(-1, |i| i as i64)))
        }
        B::StrSub => {
            let src: Vec<char> = string("str_sub", "src", &args[0])?.chars().collect();
            let index = int("str_sub", "index", &args[1])?;
            let len = int("str_sub", "len", &args[2])?;
            let start = usize::try_from(index).ok().filter(|i| *i <= src.len());
            let Some(start) = start else {
                return Err(format!(
                    "runtime error: `str_sub`: index {index} outside the string of {}",
                    src.len()
                ));
            };
            let end = if len < 0 {
                src.len()
            } else {
                start
                    .saturating_add(usize::try_from(len).unwrap_or(0))
                    .min(src.len())
            };
            done(Value::string(src[start..end].iter().collect(), meter)?)
        }
        B::ReadInputInt => {
            let i = register("read_input_integer_register", &args[0], 48)?;
            done(Value::Int(i64::from(cx.regs.input_int[i])))
        }
        B::ReadInputFloat => {
            let i = register("read_input_float_register", &args[0], 48)?;
            float("read_input_float_register", cx.regs.input_double[i])
        }
        B::ReadInputBool => {
            let i = register("read_input_boolean_register", &args[0], 128)?;
            done(Value::Bool(cx.regs.input_bit[i]))
        }
        B::ReadOutputInt => {
            let i = register("read_output_integer_register", &args[0], 48)?;
            done(Value::Int(i64::from(cx.regs.output_int[i])))
        }
        B::ReadOutputFloat => {
            let i = register("read_output_float_register", &args[0], 48)?;
            float("read_output_float_register", cx.regs.output_double[i])
        }
        B::ReadOutputBool => {
            let i = register("read_output_boolean_register", &args[0], 128)?;
            done(Value::Bool(cx.regs.output_bit[i]))
        }
        B::WriteOutputInt => {
            let name = "write_output_integer_register";
            let i = register(name, &args[0], 48)?;
            let v = int(name, "value", &args[1])?;
            cx.regs.output_int[i] = i32::try_from(v)
                .map_err(|_| format!("runtime error: `{name}`: {v} is not a 32-bit int"))?;
            none
        }
        B::WriteOutputFloat => {
            let name = "write_output_float_register";
            let i = register(name, &args[0], 48)?;
            cx.regs.output_double[i] = finite(name, "value", &args[1])?;
            none
        }
        B::WriteOutputBool => {
            let name = "write_output_boolean_register";
            let i = register(name, &args[0], 128)?;
            cx.regs.output_bit[i] = boolean(name, "value", &args[1])?;
            none
        }
        B::RtdeSetWatchdog => {
            // rtde_set_watchdog(variable_name, min_frequency, action="pause"): the program
            // is paused, stopped or left alone when the RTDE input `variable_name` is not
            // updated at least `min_frequency` times a second (UR script manual, which
            // writes the actions "IGNORE", "PAUSE", "STOP"; ur_rtde and tcfcal send them in
            // lower case: the case is not significant).
            let name = "rtde_set_watchdog";
            let variable = string(name, "variable_name", &args[0])?.to_owned();
            let min_hz = positive(name, "min_frequency", &args[1])?;
            let action = match string(name, "action", &args[2])?
                .to_ascii_lowercase()
                .as_str()
            {
                "ignore" => WatchdogAction::Ignore,
                "pause" => WatchdogAction::Pause,
                "stop" => WatchdogAction::Stop,
                other => {
                    return Err(format!(
                        "runtime error: `{name}`: action {other:?} is not \"ignore\", \"pause\" or \"stop\""
                    ));
                }
            };
            if !is_input_variable(&variable) {
                return Err(format!(
                    "runtime error: `{name}`: {variable:?} is not an RTDE input variable"
                ));
            }
            cx.robot.watchdog = Some(Watchdog {
                variable,
                min_hz,
                action,
            });
            cx.robot.watchdog_set = true;
            none
        }
        B::Textmsg => {
            // textmsg(s1, s2=""): "Send text message to log": the two, one after the other,
            // as one text message on the primary interface (URCL's test_primary_client.cpp:
            // `textmsg("still running")` arrives as a text message "still running").
            let mut message = value::text(&args[0]);
            message.push_str(&value::text(&args[1]));
            post(cx.robot, message);
            none
        }
        B::Popup => {
            let s = value::text(&args[0]);
            let title = value::text(&args[1]);
            for (k, p) in [(2, "warning"), (3, "error"), (4, "blocking")] {
                boolean("popup", p, &args[k])?;
            }
            post(cx.robot, format!("popup {title}: {s}"));
            none
        }
        B::Sync => {
            // The rest of this controller period is the other threads'.
            cx.robot.planner.flush(cx.cell)?;
            Ok(Outcome::Block(Value::None, Wait::Tick))
        }
        B::Sleep => {
            let t = finite("sleep", "t", &args[0])?;
            if t < 0.0 {
                return Err(format!("runtime error: `sleep`: t = {t} is negative"));
            }
            cx.robot.planner.flush(cx.cell)?;
            Ok(Outcome::Block(
                Value::None,
                Wait::Until(cx.sample.time_s + t),
            ))
        }
        B::GetSteptime => done(Value::Float(1.0 / cx.cell.rate_hz())),
        B::Time => done(Value::Float(cx.sample.time_s)),
        B::ProtectiveStop => {
            cx.robot.protective_stop = true;
            Ok(Outcome::Block(Value::None, Wait::Tick))
        }
        B::IsSteady => done(Value::Bool(cx.sample.motion.executing.is_none())),
        B::SetPayload => {
            let m = finite("set_payload", "m", &args[0])?;
            if m < 0.0 {
                return Err(format!(
                    "runtime error: `set_payload`: mass {m} is negative"
                ));
            }
            cx.robot.payload_kg = m;
            if args[1] != Value::None {
                cx.robot.payload_cog = vector::<3>("set_payload", "cog", &args[1])?;
            }
            none
        }
        B::SetTargetPayload => {
            let m = finite("set_target_payload", "m", &args[0])?;
            if m < 0.0 {
                return Err(format!(
                    "runtime error: `set_target_payload`: mass {m} is negative"
                ));
            }
            cx.robot.payload_kg = m;
            cx.robot.payload_cog = vector::<3>("set_target_payload", "cog", &args[1])?;
            cx.robot.payload_inertia = vector::<6>("set_target_payload", "inertia", &args[2])?;
            finite("set_target_payload", "transition_time", &args[3])?;
            none
        }
        B::GetTargetPayload => done(Value::Float(cx.robot.payload_kg)),
        B::GetTargetPayloadCog => done(Value::numbers(&cx.robot.payload_cog, meter)?),
        B::GetTargetPayloadInertia => done(Value::numbers(&cx.robot.payload_inertia, meter)?),
        B::NoEffect(_) => none,
        B::Zeros(_, n) => done(Value::numbers(&vec![0.0; n], meter)?),
        // No contact is ever detected: the cell has no force model.
        B::ToolContact => {
            args[0]
                .pose6()
                .ok_or_else(|| type_error("tool_contact", "direction", "a pose", &args[0]))?;
            done(Value::Int(0))
        }
        B::GetFreedriveStatus => done(Value::Int(0)),
        B::GetTargetWaypoint => done(Value::Pose(pose_m(
            &(cx.cell.planned_end_pose() * cx.robot.tcp),
        ))),
        // Sockets to other hosts are not modelled: `socket_open` fails (False) as it does on
        // a controller when nothing listens, and reads on a socket that is not open give
        // nothing: `[0]` (no numbers read) or "" at once.
        B::SocketOpen => {
            string("socket_open", "address", &args[0])?;
            int("socket_open", "port", &args[1])?;
            string("socket_open", "socket_name", &args[2])?;
            done(Value::Bool(false))
        }
        B::SocketClose => {
            string("socket_close", "socket_name", &args[0])?;
            none
        }
        B::SocketSend => {
            string("socket_send", "socket_name", &args[1])?;
            done(Value::Bool(false))
        }
        B::SocketReadNumbers => {
            int("socket_read", "number", &args[0])?;
            string("socket_read", "socket_name", &args[1])?;
            finite("socket_read", "timeout", &args[2])?;
            done(Value::list(vec![Value::Int(0)], meter)?)
        }
        B::SocketReadString => {
            string("socket_read_string", "socket_name", &args[0])?;
            done(Value::string(String::new(), meter)?)
        }
        B::Arm(a) => arm::call(a, args, cx),
    }
}

/// Queues a text for the primary interface; beyond [`MAX_MESSAGES`] unsent ones it is counted
/// and dropped.
fn post(robot: &mut RobotState, message: String) {
    if robot.messages.len() < MAX_MESSAGES {
        // A robot message is one package: a text is bounded (1023 characters here).
        let message: String = message.chars().take(1023).collect();
        robot.messages.push(message);
    } else {
        robot.messages_dropped += 1;
    }
}

/// Whether `name` is an RTDE input the watchdog can watch (a general-purpose input register).
fn is_input_variable(name: &str) -> bool {
    let Some(rest) = name.strip_prefix("input_") else {
        return false;
    };
    let Some((kind, number)) = rest.split_once("_register_") else {
        return false;
    };
    let limit = match kind {
        "int" | "double" => 48,
        "bit" => 128,
        _ => return false,
    };
    number.parse::<usize>().is_ok_and(|n| n < limit)
}
