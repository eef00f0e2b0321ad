//! `UrLink`: the [`RobotLink`] to a Universal Robots controller (or `tcfcal sim-controller`),
//! built from RTDE, the tcfcal control script and the dashboard.
//!
//! - [`UrLink::connect`] sets up RTDE (every state field at the controller's full rate, the
//!   script's output registers, the app's input registers), checks the robot on the dashboard,
//!   uploads the control script over the secondary interface (port 30002) and waits until it
//!   runs, reading the controller's robot messages on the primary interface (port 30001: the
//!   only one a real controller sends them on), so a refused or failed script says why. A
//!   closed primary port does not stop the link: [`UrLink::robot_messages`] says then that
//!   script errors cannot be reported.
//! - A background thread owns the RTDE connection: it converts each data package into a
//!   [`Sample`] (metres → mm, axis-angle → quaternion; the flange pose is `actual_TCP_pose`
//!   with the active TCP offset `tcp_offset` taken off: the script sets the TCP to zero while
//!   idle and to the pivot during a motion; without `tcp_offset`, the pivot of the motion the
//!   script reports executing is taken off), writes the input registers every cycle (the
//!   heartbeat the script's RTDE watchdog watches) and feeds the script one command at a
//!   time: the next queued motion goes into the registers as soon as the script has taken the
//!   previous one (`OUT_ACK_ID`).
//! - Loss of the link (connection closed, no package within the timeout, undecodable data,
//!   the control program no longer running) makes [`RobotLink::link_state`] `Lost` with the
//!   reason; samples that arrived before are still delivered by `poll`. The link then closes
//!   its RTDE connection, so the heartbeat stops and the script's RTDE watchdog stops the
//!   robot within 1 / `watchdog_min_hz` even when tcfcal can no longer reach the controller.
//!   A protective stop is no loss: the program is paused, the samples say why and `send`
//!   refuses with [`LinkError::SafetyStop`].
//!
//! Units inside: mm, rad, s. The conversion to UR's metres and rotation vectors is here only.

use std::collections::VecDeque;
use std::io::Write;
use std::sync::mpsc::{
    Receiver, Sender, SyncSender, TryRecvError, TrySendError, channel, sync_channel,
};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use nalgebra::{Isometry3, Translation3, Vector3};
use thiserror::Error;

use crate::dashboard::{self, DashboardClient, DashboardError};
use crate::identity::{self, ControllerIdentity, Port, PortIdentity, SoftwareVersion};
use crate::registers::{self as reg, Register};
use crate::robot::ur_pose;
use crate::robot::{
    DigitalInputs, Limits, LinkError, LinkState, Motion, MotionError, MotionId, MotionStatus,
    RobotLink, RobotMode, SafetyStatus, Sample,
};
use crate::rtde::client::{OutputSample, RtdeClient, RtdeError, state_outputs};
use crate::rtde::codec::{ControllerVersion, Value};
use crate::rtde::recipe::{Recipe, RecipeError};
use crate::script::{self, ScriptError, ScriptOptions};
use crate::secondary::{MessageReader, RobotMessage};

/// How to connect.
#[derive(Debug, Clone, PartialEq)]
pub struct UrOptions {
    pub rtde_port: u16,
    pub dashboard_port: u16,
    pub secondary_port: u16,
    /// Where the controller's robot messages are read (UR's primary interface, 30001).
    pub primary_port: u16,
    /// Bounds connecting, every reply, and the longest silence of the data stream before the
    /// link counts as lost.
    pub timeout: Duration,
    /// How long the script may leave a command untaken while it is idle.
    pub ack_timeout: Duration,
    /// How long to wait for the uploaded script to start.
    pub script_start_timeout: Duration,
    /// Upload the control script at connect (otherwise it must already run, e.g. started
    /// from a PolyScope program).
    pub upload_script: bool,
    /// Check the robot on the dashboard at connect and keep the connection for queries.
    pub use_dashboard: bool,
    /// Parameters of the uploaded script.
    pub script: ScriptOptions,
    /// Limits motions are checked against before they are sent.
    pub limits: Limits,
}

impl Default for UrOptions {
    fn default() -> Self {
        UrOptions {
            rtde_port: crate::rtde::RTDE_PORT,
            dashboard_port: dashboard::DASHBOARD_PORT,
            secondary_port: crate::SECONDARY_PORT,
            primary_port: crate::PRIMARY_PORT,
            timeout: Duration::from_secs(1),
            ack_timeout: Duration::from_secs(2),
            script_start_timeout: Duration::from_secs(5),
            upload_script: true,
            use_dashboard: true,
            script: ScriptOptions::default(),
            limits: Limits::ur_default(),
        }
    }
}

impl UrOptions {
    /// The defaults with other ports (a virtual controller's in tests).
    pub fn with_ports(rtde: u16, dashboard: u16, secondary: u16, primary: u16) -> Self {
        UrOptions {
            rtde_port: rtde,
            dashboard_port: dashboard,
            secondary_port: secondary,
            primary_port: primary,
            ..UrOptions::default()
        }
    }
}

/// Why a link could not be made.
#[derive(Debug, Error)]
pub enum UrError {
    #[error("RTDE: {0}")]
    Rtde(#[from] RtdeError),
    #[error("dashboard: {0}")]
    Dashboard(#[from] DashboardError),
    #[error(transparent)]
    Script(#[from] ScriptError),
    #[error("cannot send the control script to the secondary interface at {addr}: {source}")]
    Secondary {
        addr: String,
        source: std::io::Error,
    },
    #[error("{}", script_did_not_start(timeout, message.as_deref(), *unheard))]
    ScriptDidNotStart {
        timeout: Duration,
        message: Option<String>,
        /// The primary port, when it did not answer (the controller's words were not heard).
        unheard: Option<u16>,
    },
    #[error("the robot is {mode}; power it on and release the brakes, then connect again")]
    NotReady { mode: String },
    #[error(
        "the robot is not in remote control; switch to remote control on the teach pendant \
         (e-Series) so tcfcal may run its script"
    )]
    NotRemote,
    #[error(
        "the controller did not take tcfcal's input registers within {timeout:?}; is another \
         client writing them?"
    )]
    InputsIgnored { timeout: Duration },
    #[error("the controller sent a data package without a usable `{0}` field")]
    MissingField(&'static str),
    #[error(
        "controller software {version} is too old: tcfcal needs 3.9 (CB3) or 5.3 (e-Series), \
         where the registers 24-47 for external RTDE clients exist; update the controller \
         software"
    )]
    TooOld { version: String },
    #[error(
        "a program is {state} on the controller and must stop before tcfcal sends its script, \
         but {why}; stop it on the teach pendant, then try again"
    )]
    ProgramNotStopped { state: &'static str, why: String },
    /// The ports do not all answer for one controller ([`identity::same_controller`]), or
    /// one is not the interface it was given as.
    #[error("{why}")]
    WrongPorts { why: String },
}

/// The text of [`UrError::ScriptDidNotStart`]: the controller's own words first when it gave
/// any.
fn script_did_not_start(timeout: &Duration, message: Option<&str>, unheard: Option<u16>) -> String {
    match (message, unheard) {
        (Some(m), _) => format!(
            "the controller did not start the control script; it said: {m}. The script may not \
             suit this controller software (docs/ur-setup.md, \"When the script is refused\")"
        ),
        (None, None) => format!(
            "the control script did not start within {timeout:?}; is the robot in remote \
             control and no other program running?"
        ),
        (None, Some(port)) => format!(
            "the control script did not start within {timeout:?}; is the robot in remote \
             control and no other program running? What the controller said about it is \
             unknown: its primary interface (port {port}) did not answer; open it to see the \
             controller's reason (docs/ur-setup.md)"
        ),
    }
}

/// Seconds of samples the link buffers for `poll`.
const SAMPLE_BUFFER_S: f64 = 120.0;

/// What the RTDE thread shares with the link.
#[derive(Debug)]
struct Shared {
    link: LinkState,
    latest: Option<Sample>,
    /// The TCF registers as the controller reports them back (`IN_TCF_X` .. `_RZ`,
    /// `IN_TCF_SEQ`), if its output recipe has them.
    tcf_echo: Option<[i32; 7]>,
    /// How often the program paused: each time the position after the sent motions is unknown.
    interruptions: u64,
}

enum Cmd {
    Motion(i32, Motion),
    Stop(i32),
    /// The TCF register values and their publication number.
    PublishTcf([i32; 6], i32),
}

/// The robot link to a UR controller.
pub struct UrLink {
    shared: Arc<Mutex<Shared>>,
    commands: Sender<Cmd>,
    samples: Receiver<Sample>,
    thread: Option<JoinHandle<()>>,
    next_id: u64,
    /// The flange pose at the end of everything sent, when known exactly.
    planned_end: Option<Isometry3<f64>>,
    /// `Shared::interruptions` when `planned_end` was last valid.
    interruptions_seen: u64,
    limits: Limits,
    dashboard: Option<DashboardClient>,
    controller: ControllerVersion,
    frequency_hz: f64,
    /// The session's id base, from which TCF publications are numbered.
    base: i32,
    tcf_publications: i32,
    /// Whether the controller reports the TCF registers back (its output recipe has them).
    tcf_read_back: bool,
    /// Whether the controller's robot messages can be read, in the technician's words.
    robot_messages: RobotMessages,
    identity: ControllerIdentity,
}

/// Whether a link reads the controller's robot messages (primary interface).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RobotMessages {
    /// Read on the primary interface at this address.
    Read { addr: String },
    /// The primary interface did not answer at connect: a refused or failed script is
    /// reported without the controller's words (its line and text).
    Unavailable { addr: String, why: String },
    /// tcfcal did not send the script (it runs already), so it does not listen.
    NotListened,
}

impl RobotMessages {
    /// A warning for the technician when script errors cannot be reported.
    pub fn warning(&self) -> Option<String> {
        match self {
            RobotMessages::Unavailable { addr, why } => Some(format!(
                "the primary interface at {addr} did not answer ({why}): tcfcal still works, \
                 but cannot report why the controller refuses or stops its script (a runtime \
                 error's line and text); allow the Primary Client Interface (e-Series: \
                 Settings > Security > Services) and open port {port} between this computer \
                 and the robot (docs/ur-setup.md)",
                port = addr.rsplit(':').next().unwrap_or("30001"),
            )),
            _ => None,
        }
    }
}

impl std::fmt::Display for RobotMessages {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RobotMessages::Read { addr } => {
                write!(f, "read on the primary interface ({addr})")
            }
            RobotMessages::Unavailable { addr, .. } => write!(
                f,
                "not available: the primary interface ({addr}) did not answer, script errors \
                 cannot be reported"
            ),
            RobotMessages::NotListened => f.write_str("not read (the script was not sent)"),
        }
    }
}

impl std::fmt::Debug for UrLink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("UrLink")
            .field("controller", &self.controller)
            .field("next_id", &self.next_id)
            .finish_non_exhaustive()
    }
}

/// Index map of the output fields in the recipe.
#[derive(Debug, Clone)]
struct Fields {
    timestamp: usize,
    tcp_pose: usize,
    tcp_offset: Option<usize>,
    inputs: usize,
    robot_mode: usize,
    safety: usize,
    runtime_state: usize,
    out: [usize; 9],
    cmd_echo: Option<usize>,
    tcf_echo: Option<[usize; 7]>,
}

/// The TCF input registers in their read-back order: x, y, z, rx, ry, rz, publication.
const TCF_ECHO: [Register; 7] = [
    reg::IN_TCF_X,
    reg::IN_TCF_Y,
    reg::IN_TCF_Z,
    reg::IN_TCF_RX,
    reg::IN_TCF_RY,
    reg::IN_TCF_RZ,
    reg::IN_TCF_SEQ,
];

/// How long a publication waits for the controller to report the TCF registers back: many
/// RTDE periods (8 ms on a CB3), short beside a technician's reaction.
const TCF_READ_BACK_LIMIT: Duration = Duration::from_millis(1000);

/// What a publication of the TCF did: its number, and the TCF as the controller reports its
/// registers back (`None`: this controller does not report input registers, so the value
/// was written but not read back).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TcfPublication {
    pub sequence: i32,
    pub read_back: Option<Isometry3<f64>>,
}

const OUT_REGISTERS: [Register; 9] = [
    reg::OUT_ACK_ID,
    reg::OUT_EXEC_ID,
    reg::OUT_LAST_OVER_ID,
    reg::OUT_ABORT_FIRST,
    reg::OUT_ABORT_LAST,
    reg::OUT_STATUS,
    reg::OUT_REFUSED_ID,
    reg::OUT_SCRIPT_VERSION,
    reg::OUT_SESSION,
];

/// One decoded package, in tcfcal's terms.
#[derive(Debug, Clone, Copy)]
struct Decoded {
    time_s: f64,
    base_from_flange: Isometry3<f64>,
    inputs: DigitalInputs,
    robot_mode: RobotMode,
    safety: SafetyStatus,
    playing: bool,
    runtime_state: u32,
    /// Output registers in the order of `OUT_REGISTERS`.
    out: [i32; 9],
    /// The command id input register as the controller holds it (if it reports inputs).
    cmd_echo: Option<i32>,
    /// The TCF input registers as the controller holds them (if it reports them).
    tcf_echo: Option<[i32; 7]>,
    /// Whether `base_from_flange` had the TCP offset taken off (the controller reports
    /// `tcp_offset`); otherwise it is the TCP pose, and the pivot of the executing motion is
    /// taken off by the RTDE thread.
    tcp_offset_known: bool,
}

impl Decoded {
    fn ack(&self) -> i32 {
        self.out[0]
    }
    fn script_version(&self) -> i32 {
        self.out[7]
    }
    fn status(&self) -> i32 {
        self.out[5]
    }
    fn session(&self) -> i32 {
        self.out[8]
    }
}

/// The robot mode for RTDE's `robot_mode` number.
pub fn robot_mode_from_rtde(mode: i32) -> RobotMode {
    match mode {
        7 => RobotMode::Running,
        4..=6 => RobotMode::Idle,
        _ => RobotMode::PowerOff,
    }
}

/// The safety status for RTDE's `safety_status` / `safety_mode` number (UR's Client
/// Library, `SafetyMode` / `SafetyStatus`: 1 NORMAL, 2 REDUCED, 3 PROTECTIVE_STOP, 4 RECOVERY,
/// 5 SAFEGUARD_STOP, 6 SYSTEM_EMERGENCY_STOP, 7 ROBOT_EMERGENCY_STOP, 8 VIOLATION, 9 FAULT,
/// 10 VALIDATE_JOINT_ID, 11 UNDEFINED_SAFETY_MODE, 12 AUTOMATIC_MODE_SAFEGUARD_STOP, 13
/// SYSTEM_THREE_POSITION_ENABLING_STOP). A number it does not know reads as a fault: the
/// robot is held by something tcfcal cannot name.
pub fn safety_from_rtde(mode: i32) -> SafetyStatus {
    match mode {
        1 => SafetyStatus::Normal,
        2 => SafetyStatus::Reduced,
        3 => SafetyStatus::ProtectiveStop,
        4 => SafetyStatus::Recovery,
        5 | 12 | 13 => SafetyStatus::SafeguardStop,
        6 => SafetyStatus::SystemEmergencyStop,
        7 => SafetyStatus::EmergencyStop,
        8 => SafetyStatus::Violation,
        _ => SafetyStatus::Fault,
    }
}

impl Fields {
    fn new(recipe: &Recipe, safety_name: &str) -> Result<Self, UrError> {
        let at = |name: &'static str| recipe.index_of(name).ok_or(UrError::MissingField(name));
        let mut out = [0; 9];
        for (slot, r) in out.iter_mut().zip(OUT_REGISTERS) {
            *slot = recipe
                .index_of(&r.rtde_name())
                .ok_or(UrError::MissingField(r.key))?;
        }
        Ok(Fields {
            timestamp: at("timestamp")?,
            tcp_pose: at("actual_TCP_pose")?,
            tcp_offset: recipe.index_of("tcp_offset"),
            inputs: at("actual_digital_input_bits")?,
            robot_mode: at("robot_mode")?,
            safety: recipe
                .index_of(safety_name)
                .ok_or(UrError::MissingField("safety_status"))?,
            runtime_state: at("runtime_state")?,
            out,
            cmd_echo: recipe.index_of(&reg::IN_CMD_ID.rtde_name()),
            tcf_echo: {
                let at: Vec<usize> = TCF_ECHO
                    .iter()
                    .filter_map(|r| recipe.index_of(&r.rtde_name()))
                    .collect();
                <[usize; 7]>::try_from(at).ok()
            },
        })
    }

    fn decode(&self, sample: &OutputSample) -> Result<Decoded, &'static str> {
        let v = &sample.values;
        let get = |i: usize| v.get(i);
        let time_s = get(self.timestamp)
            .and_then(Value::as_f64)
            .ok_or("timestamp")?;
        let tcp = get(self.tcp_pose)
            .and_then(Value::as_vector6d)
            .ok_or("actual_TCP_pose")?;
        let offset = match self.tcp_offset {
            Some(i) => Some(get(i).and_then(Value::as_vector6d).ok_or("tcp_offset")?),
            None => None,
        };
        let inputs = get(self.inputs)
            .and_then(Value::as_u64)
            .ok_or("actual_digital_input_bits")?;
        let mode = get(self.robot_mode)
            .and_then(Value::as_i32)
            .ok_or("robot_mode")?;
        let safety = get(self.safety)
            .and_then(Value::as_i32)
            .ok_or("safety_status")?;
        let runtime_state = get(self.runtime_state)
            .and_then(Value::as_u64)
            .ok_or("runtime_state")?;
        let mut out = [0i32; 9];
        for (slot, i) in out.iter_mut().zip(self.out) {
            *slot = get(i)
                .and_then(Value::as_i32)
                .ok_or("output_int_register")?;
        }
        let cmd_echo = match self.cmd_echo {
            Some(i) => Some(get(i).and_then(Value::as_i32).ok_or("input_int_register")?),
            None => None,
        };
        let tcf_echo = match self.tcf_echo {
            Some(at) => {
                let mut values = [0i32; 7];
                for (slot, i) in values.iter_mut().zip(at) {
                    *slot = get(i)
                        .and_then(Value::as_i32)
                        .ok_or("input_int_register (TCF)")?;
                }
                Some(values)
            }
            None => None,
        };
        let finite = tcp
            .iter()
            .chain(offset.iter().flatten())
            .all(|x| x.is_finite());
        if !(time_s.is_finite() && finite) {
            return Err("actual_TCP_pose (not finite)");
        }
        Ok(Decoded {
            time_s,
            base_from_flange: match offset {
                Some(offset) => {
                    ur_pose::from_metres(&tcp) * ur_pose::from_metres(&offset).inverse()
                }
                None => ur_pose::from_metres(&tcp),
            },
            tcp_offset_known: offset.is_some(),
            inputs: DigitalInputs(inputs as u32),
            robot_mode: robot_mode_from_rtde(mode),
            safety: safety_from_rtde(safety),
            playing: runtime_state == 2,
            runtime_state: runtime_state as u32,
            out,
            cmd_echo,
            tcf_echo,
        })
    }
}

/// The app's input registers, in the order of the input recipe.
#[derive(Debug, Clone)]
struct Inputs {
    recipe: Recipe,
    values: Vec<Value>,
}

impl Inputs {
    fn new(recipe: Recipe) -> Self {
        let values = recipe
            .fields
            .iter()
            .map(|f| match f.data_type {
                crate::rtde::codec::DataType::Int32 => Value::Int32(0),
                _ => Value::Double(0.0),
            })
            .collect();
        Inputs { recipe, values }
    }

    fn set_int(&mut self, r: Register, v: i32) {
        if let Some(i) = self.recipe.index_of(&r.rtde_name()) {
            self.values[i] = Value::Int32(v);
        }
    }

    fn set_double(&mut self, r: Register, v: f64) {
        if let Some(i) = self.recipe.index_of(&r.rtde_name()) {
            self.values[i] = Value::Double(v);
        }
    }

    fn set_vec3(&mut self, rs: [Register; 3], v: Vector3<f64>) {
        for (r, x) in rs.into_iter().zip(v.iter()) {
            self.set_double(r, *x);
        }
    }

    /// Writes one motion's parameters (mm → m) and, last, its command id.
    fn write_motion(&mut self, cmd: i32, motion: &Motion) {
        let pivot_regs = [reg::IN_PIVOT_X, reg::IN_PIVOT_Y, reg::IN_PIVOT_Z];
        match motion {
            Motion::Linear {
                to,
                pivot_in_flange,
                speed_mm_s,
                accel_mm_s2,
            } => {
                let p = ur_pose::to_metres(to);
                for (r, x) in [
                    reg::IN_TARGET_X,
                    reg::IN_TARGET_Y,
                    reg::IN_TARGET_Z,
                    reg::IN_TARGET_RX,
                    reg::IN_TARGET_RY,
                    reg::IN_TARGET_RZ,
                ]
                .into_iter()
                .zip(p)
                {
                    self.set_double(r, x);
                }
                self.set_vec3(pivot_regs, pivot_in_flange / 1000.0);
                self.set_double(reg::IN_SPEED, speed_mm_s / 1000.0);
                self.set_double(reg::IN_ACCEL, accel_mm_s2 / 1000.0);
                self.set_int(reg::IN_CMD_TYPE, reg::CMD_LINEAR);
            }
            Motion::Circle(c) => {
                // `check` refused a degenerate plane before this point.
                let (u, v) = c
                    .plane_axes()
                    .unwrap_or((Vector3::x_axis(), Vector3::y_axis()));
                self.set_vec3(
                    [reg::IN_CENTRE_X, reg::IN_CENTRE_Y, reg::IN_CENTRE_Z],
                    c.centre.coords / 1000.0,
                );
                self.set_vec3(
                    [reg::IN_AXIS_U_X, reg::IN_AXIS_U_Y, reg::IN_AXIS_U_Z],
                    u.into_inner(),
                );
                self.set_vec3(
                    [reg::IN_AXIS_V_X, reg::IN_AXIS_V_Y, reg::IN_AXIS_V_Z],
                    v.into_inner(),
                );
                self.set_double(reg::IN_RADIUS, c.radius_mm / 1000.0);
                self.set_double(reg::IN_START_ANGLE, c.start_angle_rad);
                self.set_double(reg::IN_SWEEP, c.sweep_rad());
                self.set_vec3(pivot_regs, c.pivot_in_flange / 1000.0);
                self.set_double(reg::IN_SPEED, c.speed_mm_s / 1000.0);
                self.set_double(reg::IN_ACCEL, c.accel_mm_s2 / 1000.0);
                self.set_int(reg::IN_CMD_TYPE, reg::CMD_CIRCLE);
            }
        }
        self.set_int(reg::IN_CMD_ID, cmd);
    }
}

/// Texts of robot messages in bytes from UR's primary/secondary interface (whole packages;
/// text, error-code, key and runtime-exception messages).
pub fn robot_message_texts(bytes: &[u8]) -> Vec<String> {
    crate::secondary::robot_message_texts(bytes)
}

/// A command id base unlikely to collide with a previous session's ids (a negative number;
/// the script only compares ids for "greater than").
fn fresh_base() -> i32 {
    let nanos = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    -1_000_000_000 + (nanos % 500_000_000) as i32
}

/// RTDE's `runtime_state` numbers (UR's Client Library, `RUNTIME_STATE`).
const RUNTIME_STOPPED: u32 = 1;
const RUNTIME_PLAYING: u32 = 2;

/// The name of a `runtime_state` number.
fn runtime_state_name(state: u32) -> &'static str {
    match state {
        0 => "STOPPING",
        1 => "STOPPED",
        2 => "PLAYING",
        3 => "PAUSING",
        4 => "PAUSED",
        5 => "RESUMING",
        _ => "unknown",
    }
}

/// Why one RTDE cycle failed.
#[derive(Debug)]
enum CycleError {
    Rtde(RtdeError),
    Field(&'static str),
}

impl From<CycleError> for UrError {
    fn from(e: CycleError) -> Self {
        match e {
            CycleError::Rtde(e) => UrError::Rtde(e),
            CycleError::Field(f) => UrError::MissingField(f),
        }
    }
}

impl CycleError {
    /// The reason for a lost link, in the technician's words.
    fn describe(&self) -> String {
        match self {
            CycleError::Rtde(e) => describe(e),
            CycleError::Field(field) => {
                format!("the controller sent a data package with an unusable `{field}`")
            }
        }
    }
}

/// The RTDE side of a link: the connection, the output fields and the app's input registers,
/// written back once per received package with the heartbeat.
struct Rtde {
    client: RtdeClient,
    fields: Fields,
    inputs: Inputs,
    heartbeat: i32,
}

impl Rtde {
    /// Receives and decodes the next package.
    fn receive(&mut self) -> Result<Decoded, CycleError> {
        let sample = self.client.receive().map_err(CycleError::Rtde)?;
        self.fields.decode(&sample).map_err(CycleError::Field)
    }

    /// Writes the input registers, with the next heartbeat.
    fn send(&mut self) -> Result<(), CycleError> {
        self.heartbeat = self.heartbeat.wrapping_add(1);
        self.inputs.set_int(reg::IN_HEARTBEAT, self.heartbeat);
        self.client
            .send_inputs(&self.inputs.recipe, &self.inputs.values)
            .map_err(CycleError::Rtde)
    }

    /// One cycle: receive, then write the inputs back.
    fn cycle(&mut self) -> Result<Decoded, CycleError> {
        let d = self.receive()?;
        self.send()?;
        Ok(d)
    }
}

/// What (re)starting the control script needs besides the RTDE connection.
#[derive(Debug, Clone)]
struct Starter {
    host: String,
    options: UrOptions,
}

impl Starter {
    /// Stops a program that runs or is paused on the controller, as UR's Client Library
    /// (`ur_driver.cpp`, "stop program" before the script, PR #128) and SDU's ur_rtde
    /// (`rtde_control_interface.cpp`: "A script was running on the controller, killing it!")
    /// do: re-sending a script over a paused program only stops it (URCL issue #123).
    fn stop_program(
        &self,
        rtde: &mut Rtde,
        dashboard: Option<&mut DashboardClient>,
        each: &mut dyn FnMut(&Decoded),
    ) -> Result<(), UrError> {
        let d = rtde.cycle()?;
        each(&d);
        if d.runtime_state == RUNTIME_STOPPED {
            return Ok(());
        }
        let state = runtime_state_name(d.runtime_state);
        let Some(dashboard) = dashboard else {
            // A running script is replaced by the new one (the session echo tells them
            // apart); a paused one would only be stopped by it.
            if d.runtime_state == RUNTIME_PLAYING {
                return Ok(());
            }
            return Err(UrError::ProgramNotStopped {
                state,
                why: "tcfcal may not use the dashboard to stop it".into(),
            });
        };
        match dashboard.stop() {
            Ok(()) => {}
            // Stopped meanwhile: the state below says whether it is.
            Err(DashboardError::Refused { .. }) => {}
            Err(e) => return Err(e.into()),
        }
        let timeout = self.options.script_start_timeout;
        let deadline = Instant::now() + timeout;
        loop {
            let d = rtde.cycle()?;
            each(&d);
            if d.runtime_state == RUNTIME_STOPPED {
                return Ok(());
            }
            if Instant::now() > deadline {
                return Err(UrError::ProgramNotStopped {
                    state,
                    why: format!(
                        "it was still {} {timeout:?} after the dashboard's `stop`",
                        runtime_state_name(d.runtime_state)
                    ),
                });
            }
        }
    }

    /// Writes the command id `cmd_id` and the session nonce `session`, waits until the
    /// controller holds them, connects to the primary interface (robot messages), sends the
    /// control script to the secondary one and waits until it runs and echoes the session.
    /// Returns the connections, whose messages say why a program stops, and whether the
    /// messages are read.
    fn start(
        &self,
        rtde: &mut Rtde,
        cmd_id: i32,
        session: i32,
        each: &mut dyn FnMut(&Decoded),
    ) -> Result<(ScriptConnections, RobotMessages), UrError> {
        let options = &self.options;
        let timeout = options.timeout;
        rtde.inputs.set_int(reg::IN_CMD_ID, cmd_id);
        rtde.inputs.set_int(reg::IN_SESSION, session);
        let deadline = Instant::now() + timeout;
        let mut packages = 0;
        loop {
            let d = rtde.cycle()?;
            each(&d);
            packages += 1;
            // Without the echo, a few cycles after the write are taken as enough.
            if d.cmd_echo == Some(cmd_id) || (d.cmd_echo.is_none() && packages > 25) {
                break;
            }
            if Instant::now() > deadline {
                return Err(UrError::InputsIgnored { timeout });
            }
        }
        let text = script::control_script(&options.script)?;
        // Before the script, so the controller's words about it are heard: a controller
        // sends a robot message only to the primary clients connected when it happens.
        let primary_addr = format!("{}:{}", self.host, options.primary_port);
        let (primary, messages) = match super::connect::connect_tcp(primary_addr.as_str(), timeout)
        {
            Ok(stream) => {
                let mut reader = MessageReader::new(stream);
                // Connected is not yet listened to: the version message says the controller
                // has taken the connection in (a virtual one, at least, registers it a moment
                // after the connect).
                reader.wait_until_heard(Instant::now() + timeout);
                (Some(reader), RobotMessages::Read { addr: primary_addr })
            }
            Err(f) => (
                None,
                RobotMessages::Unavailable {
                    addr: primary_addr,
                    why: f.source.to_string(),
                },
            ),
        };
        let addr = format!("{}:{}", self.host, options.secondary_port);
        let secondary = super::connect::connect_tcp(addr.as_str(), timeout)
            .map_err(|f| f.source)
            .and_then(|mut s| s.write_all(text.as_bytes()).map(|()| s))
            .map_err(|source| UrError::Secondary {
                addr: addr.clone(),
                source,
            })?;
        let mut connections = ScriptConnections {
            secondary: MessageReader::new(secondary),
            primary,
            primary_port: options.primary_port,
        };
        let deadline = Instant::now() + options.script_start_timeout;
        let mut said: Vec<RobotMessage> = Vec::new();
        loop {
            let d = rtde.cycle()?;
            each(&d);
            // The session echo, not the ack: an older script still running acknowledges
            // the new id base too, but only the script just sent echoes the session.
            let ours = d.session() == session && d.ack() == cmd_id;
            if d.playing && ours && d.script_version() == script::SCRIPT_VERSION {
                return Ok((connections, messages));
            }
            said.extend(connections.poll());
            // A script the controller refuses says so at once: no need to wait for the end.
            let refused = said.iter().any(RobotMessage::is_error);
            if refused || Instant::now() > deadline {
                return Err(UrError::ScriptDidNotStart {
                    timeout: options.script_start_timeout,
                    message: (!said.is_empty()).then(|| join_messages(&said)),
                    unheard: messages.warning().map(|_| options.primary_port),
                });
            }
        }
    }
}

/// The connections of a script tcfcal sent: the secondary one it went out on (kept open, as
/// UR's Client Library keeps its `secondary_stream_` (`crates/ur/src/ur_driver.cpp`, `sendScript`),
/// and drained: it carries only the robot state and the version message) and the primary
/// one, where the controller's robot messages come (`None`: it did not answer).
struct ScriptConnections {
    secondary: MessageReader,
    primary: Option<MessageReader>,
    primary_port: u16,
}

impl ScriptConnections {
    /// The robot messages that arrived on the primary connection since the last call.
    fn poll(&mut self) -> Vec<RobotMessage> {
        // Read so the controller never waits on a full socket; nothing in it is a message.
        self.secondary.poll();
        self.primary
            .as_mut()
            .map(MessageReader::poll)
            .unwrap_or_default()
    }

    /// Whether the controller's messages can arrive.
    fn hears_messages(&self) -> bool {
        self.primary.is_some()
    }
}

/// Messages as one text, the errors first.
fn join_messages(messages: &[RobotMessage]) -> String {
    let mut sorted: Vec<&RobotMessage> = messages.iter().filter(|m| m.is_error()).collect();
    sorted.extend(messages.iter().filter(|m| !m.is_error()));
    sorted
        .iter()
        .map(ToString::to_string)
        .collect::<Vec<_>>()
        .join("; ")
}

/// What the dashboard tells of its controller: the software version, and the serial number
/// and robot model where the software answers them (3.12 / 5.6 and later).
fn dashboard_identity(
    d: &mut DashboardClient,
    software: &dashboard::PolyscopeVersion,
    port: u16,
) -> Result<PortIdentity, UrError> {
    use dashboard::Command;
    let serial = if Command::GetSerialNumber.available_in(software) {
        Some(d.serial_number()?)
    } else {
        None
    };
    let model = if Command::GetRobotModel.available_in(software) {
        Some(d.robot_model()?)
    } else {
        None
    };
    Ok(PortIdentity {
        port: Port::Dashboard,
        number: port,
        version: Some(SoftwareVersion {
            major: software.major,
            minor: software.minor,
            bugfix: software.bugfix,
        }),
        model,
        serial,
    })
}

/// What the primary or secondary interface at `port` tells of its controller: the version
/// message it sends first, and the robot type of its robot state. A closed primary port tells
/// nothing (tcfcal runs without it, `RobotMessages::Unavailable`); a closed secondary port
/// cannot take the script; a port that answers without a version message is not one of these
/// interfaces (another port's number typed in).
fn stream_identity(
    host: &str,
    port: Port,
    number: u16,
    timeout: Duration,
) -> Result<PortIdentity, UrError> {
    let addr = format!("{host}:{number}");
    let stream = match super::connect::connect_tcp(addr.as_str(), timeout) {
        Ok(stream) => stream,
        Err(_) if port == Port::Primary => return Ok(PortIdentity::version(port, number, None)),
        Err(f) => {
            return Err(UrError::Secondary {
                addr,
                source: f.source,
            });
        }
    };
    let mut reader = MessageReader::new(stream);
    reader.wait_for_identity(Instant::now() + timeout);
    let Some((major, minor, bugfix, _build)) = reader.version() else {
        let (which, standard) = match port {
            Port::Primary => ("primary", crate::PRIMARY_PORT),
            _ => ("secondary", crate::SECONDARY_PORT),
        };
        return Err(UrError::WrongPorts {
            why: format!(
                "port {number} at {host}, given as the {which} interface, sent no version \
                 message within {timeout:?}: it is not a UR controller's {which} interface; \
                 check --{which}-port (UR's is {standard})"
            ),
        });
    };
    Ok(PortIdentity {
        port,
        number,
        version: Some(SoftwareVersion {
            major: u32::from(major),
            minor: u32::from(minor),
            bugfix: u32::try_from(bugfix).unwrap_or(0),
        }),
        model: reader.robot_model().map(str::to_owned),
        serial: None,
    })
}

/// Refuses controller software without the registers 24–47 the control script uses.
fn check_version(controller: &ControllerVersion) -> Result<(), UrError> {
    if controller.has_external_registers() {
        Ok(())
    } else {
        Err(UrError::TooOld {
            version: format!("{}.{}", controller.major, controller.minor),
        })
    }
}

/// Sets up the outputs of `names` at `frequency_hz`. An optional field the controller does
/// not know is left out and the setup made again on a new connection, as UR's Client Library
/// does (`rtde_client.cpp`, `resetOutputRecipe`: "disconnect to start on a clean slate"):
/// whether a second output setup on one connection is accepted is not documented.
fn setup_outputs(
    host: &str,
    options: &UrOptions,
    mut client: RtdeClient,
    frequency_hz: f64,
    names: &mut Vec<String>,
    optional: &[String],
) -> Result<(RtdeClient, Recipe), UrError> {
    loop {
        match client.setup_outputs(frequency_hz, names) {
            Ok(recipe) => {
                let recipe = recipe.clone();
                return Ok((client, recipe));
            }
            Err(RtdeError::Recipe(RecipeError::NotFound { name })) if optional.contains(&name) => {
                // A controller without one TCF register read-back has none: all go at once.
                let tcf: Vec<String> = TCF_ECHO.iter().map(Register::rtde_name).collect();
                if tcf.contains(&name) {
                    names.retain(|n| !tcf.contains(n));
                } else {
                    names.retain(|n| *n != name);
                }
                // `safety_status` gives way to `safety_mode`, which every controller has.
                if name == "safety_status" {
                    names.push("safety_mode".into());
                }
                drop(client);
                client = RtdeClient::connect((host, options.rtde_port), options.timeout)?;
            }
            Err(e) => return Err(e.into()),
        }
    }
}

/// Sets up the app's input registers; registers a connection that has just closed still holds
/// (`IN_USE`) are asked for again until `timeout` (UR's Client Library, `rtde_client.cpp`:
/// "the robot might still have some old RTDE connections open").
fn setup_inputs(client: &mut RtdeClient, timeout: Duration) -> Result<Recipe, UrError> {
    let names: Vec<String> = reg::inputs().map(Register::rtde_name).collect();
    let deadline = Instant::now() + timeout;
    loop {
        match client.setup_inputs(&names) {
            Err(RtdeError::Recipe(RecipeError::InUse { .. })) if Instant::now() < deadline => {
                std::thread::sleep(Duration::from_millis(50));
            }
            other => return Ok(other?),
        }
    }
}

impl UrLink {
    /// Connects to the controller at `host` (name or address, no port).
    pub fn connect(host: &str, options: &UrOptions) -> Result<UrLink, UrError> {
        let timeout = options.timeout;
        let mut client = RtdeClient::connect((host, options.rtde_port), timeout)?;
        let controller = client.controller_version()?;
        check_version(&controller)?;
        let frequency_hz = controller.full_rate_hz();
        let mut names = state_outputs(&controller);
        names.push("tcp_offset".into());
        names.extend(OUT_REGISTERS.iter().map(Register::rtde_name));
        // Read back, so the script is started only once the controller holds the id base.
        let echo = reg::IN_CMD_ID.rtde_name();
        names.push(echo.clone());
        // The TCF registers read back, so that Apply says what the controller holds.
        names.extend(TCF_ECHO.iter().map(Register::rtde_name));
        // Fields tcfcal can do without, on a controller that lacks them: the echo (a fixed
        // wait instead), `tcp_offset` (the pivot of the executing motion instead) and
        // `safety_status` (`safety_mode` instead; when RTDE got `safety_status` is not
        // documented, the dashboard's `safetystatus` came with 5.4).
        let mut optional = vec![echo, "tcp_offset".to_owned(), "safety_status".to_owned()];
        optional.extend(TCF_ECHO.iter().map(Register::rtde_name));
        let (mut client, recipe) =
            setup_outputs(host, options, client, frequency_hz, &mut names, &optional)?;
        let safety_name = names
            .iter()
            .find(|n| n.starts_with("safety_") && !n.ends_with("_bits"))
            .cloned()
            .unwrap_or_else(|| "safety_mode".into());
        let fields = Fields::new(&recipe, &safety_name)?;
        let tcf_read_back = fields.tcf_echo.is_some();
        let mut inputs = Inputs::new(setup_inputs(&mut client, timeout)?);
        inputs.set_double(reg::IN_STOP_DECEL, options.limits.stop_decel_mm_s2 / 1000.0);
        client.start()?;

        let mut dashboard = None;
        let mut ports = Vec::new();
        let mut dashboard_software = None;
        if options.use_dashboard {
            let mut d = DashboardClient::connect((host, options.dashboard_port), timeout)?;
            let software = d.polyscope_version()?;
            ports.push(dashboard_identity(
                &mut d,
                &software,
                options.dashboard_port,
            )?);
            dashboard_software = Some(software);
            dashboard = Some(d);
        }
        ports.push(stream_identity(
            host,
            Port::Primary,
            options.primary_port,
            timeout,
        )?);
        if options.upload_script {
            ports.push(stream_identity(
                host,
                Port::Secondary,
                options.secondary_port,
                timeout,
            )?);
        }
        // Before anything is sent that acts (a dashboard `stop`, the script): every port must
        // be this controller's.
        let identity = identity::same_controller(
            SoftwareVersion {
                major: controller.major,
                minor: controller.minor,
                bugfix: controller.bugfix,
            },
            options.rtde_port,
            &ports,
        )
        .map_err(|why| UrError::WrongPorts { why })?;
        if let (Some(d), Some(software)) = (dashboard.as_mut(), dashboard_software) {
            let mode = d.robot_mode()?;
            if mode != dashboard::RobotMode::Running {
                return Err(UrError::NotReady {
                    mode: mode.to_string(),
                });
            }
            // `is in remote control` exists from 5.6 only (UR's Client Library's command
            // table; SDU's ur_rtde asks only on 5.6 and later).
            if options.upload_script
                && dashboard::Command::IsInRemoteControl.available_in(&software)
                && !d.is_in_remote_control()?
            {
                return Err(UrError::NotRemote);
            }
        }

        let mut rtde = Rtde {
            client,
            fields,
            inputs,
            heartbeat: 0,
        };
        let first = rtde.cycle()?;
        let starter = Starter {
            host: host.to_owned(),
            options: options.clone(),
        };
        let (base, script, robot_messages) = if options.upload_script {
            starter.stop_program(&mut rtde, dashboard.as_mut(), &mut |_| {})?;
            let base = fresh_base();
            rtde.inputs.set_int(reg::IN_STOP_SEQ, 0);
            let (connections, messages) = starter.start(&mut rtde, base, base, &mut |_| {})?;
            (base, Some(connections), messages)
        } else {
            // The script runs already: continue after the ids it has seen.
            let base = first.ack().max(first.out[2]);
            rtde.inputs.set_int(reg::IN_CMD_ID, base);
            (base, None, RobotMessages::NotListened)
        };

        let shared = Arc::new(Mutex::new(Shared {
            link: LinkState::Connected,
            latest: None,
            tcf_echo: None,
            interruptions: 0,
        }));
        let (cmd_tx, cmd_rx) = channel();
        // Two minutes of samples: a caller that stops polling cannot exhaust the memory.
        let capacity = (frequency_hz * SAMPLE_BUFFER_S) as usize;
        let (sample_tx, sample_rx) = sync_channel(capacity);
        let worker = Worker {
            rtde,
            base,
            out: Publisher {
                shared: Arc::clone(&shared),
                samples: sample_tx,
                base,
            },
            commands: cmd_rx,
            ack_timeout: options.ack_timeout,
            expect_program: true,
            starter: options.upload_script.then_some(starter),
            script,
            said: VecDeque::new(),
        };
        let thread = std::thread::Builder::new()
            .name("ur-rtde".into())
            .spawn(move || worker.run())
            .map_err(|e| UrError::Rtde(RtdeError::Io(e)))?;
        Ok(UrLink {
            shared,
            commands: cmd_tx,
            samples: sample_rx,
            thread: Some(thread),
            next_id: 1,
            planned_end: None,
            interruptions_seen: 0,
            limits: options.limits,
            dashboard,
            controller,
            frequency_hz,
            base,
            tcf_publications: 0,
            tcf_read_back,
            robot_messages,
            identity,
        })
    }

    /// The controller every port answers for: model, serial number, software version.
    pub fn identity(&self) -> &ControllerIdentity {
        &self.identity
    }

    /// Whether the controller's robot messages (why a script is refused or stops) are read;
    /// [`RobotMessages::warning`] says what to open when they cannot be.
    pub fn robot_messages(&self) -> &RobotMessages {
        &self.robot_messages
    }

    /// Publishes `flange_from_tool` in the TCF registers (`IN_TCF_*`, µm and µrad) for the
    /// technician's program, which applies it with `set_tcp` (`docs/ur-setup.md`), and waits
    /// (up to [`TCF_READ_BACK_LIMIT`]) until the controller reports the registers back with
    /// it. Returns the publication number written to `IN_TCF_SEQ` (never 0, new each time:
    /// numbered from the session's fresh id base, so a later session does not repeat it) and
    /// the TCF read back; a controller that does not report its input registers gives none.
    pub fn publish_tcf(
        &mut self,
        flange_from_tool: &Isometry3<f64>,
    ) -> Result<TcfPublication, String> {
        if let Some(reason) = self.lost() {
            return Err(LinkError::Lost { reason }.to_string());
        }
        let values = reg::tcf_register_values(&crate::pendant::values_of_pose(flange_from_tool))
            .ok_or("the TCF does not fit the registers (a value beyond ±2 km or ±2000 rad)")?;
        self.tcf_publications += 1;
        // The base is negative and fresh per session; the sum is never 0.
        let sequence = self.base.wrapping_sub(self.tcf_publications);
        self.commands
            .send(Cmd::PublishTcf(values, sequence))
            .map_err(|_| self.lost_error().to_string())?;
        let deadline = Instant::now() + TCF_READ_BACK_LIMIT;
        loop {
            if let Some(reason) = self.lost() {
                return Err(LinkError::Lost { reason }.to_string());
            }
            if !self.tcf_read_back {
                return Ok(TcfPublication {
                    sequence,
                    read_back: None,
                });
            }
            let echo = self.lock().tcf_echo;
            match echo {
                Some(echo) if echo[6] == sequence => {
                    let mut v = [0.0; 6];
                    for (i, (slot, raw)) in v.iter_mut().zip(echo).enumerate() {
                        // µm → mm, µrad → rad, as `tcf_register_values` wrote them.
                        *slot = f64::from(raw) / if i < 3 { 1000.0 } else { 1e6 };
                    }
                    return Ok(TcfPublication {
                        sequence,
                        read_back: Some(crate::pendant::pose_from_values(&v)),
                    });
                }
                _ if Instant::now() >= deadline => {
                    return Err(format!(
                        "the controller did not report publication {sequence} back in its TCF registers within {} ms (it reports {}): check the link and apply again",
                        TCF_READ_BACK_LIMIT.as_millis(),
                        echo.map_or_else(
                            || "nothing yet".to_string(),
                            |e| format!("publication {}", e[6])
                        )
                    ));
                }
                _ => std::thread::sleep(Duration::from_millis(2)),
            }
        }
    }

    /// The controller's software version.
    pub fn controller_version(&self) -> ControllerVersion {
        self.controller
    }

    /// The sample rate, Hz (500 e-Series, 125 CB3).
    pub fn frequency_hz(&self) -> f64 {
        self.frequency_hz
    }

    /// The dashboard connection, if one was made (robot mode, safety queries, ...).
    pub fn dashboard(&mut self) -> Option<&mut DashboardClient> {
        self.dashboard.as_mut()
    }

    /// Closes the safety popup and unlocks a protective stop over the dashboard. UR allows
    /// this only 5 s after the stop; the error quotes the robot's reply.
    pub fn unlock_protective_stop(&mut self) -> Result<(), DashboardError> {
        let d = self.dashboard.as_mut().ok_or(DashboardError::Closed)?;
        d.close_safety_popup()?;
        d.unlock_protective_stop()
    }

    fn lost(&self) -> Option<String> {
        match &self.lock().link {
            LinkState::Connected => None,
            LinkState::Lost { reason } => Some(reason.clone()),
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Shared> {
        self.shared.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// The pivot's position at the planned end, if known.
    fn check_circle_start(&self, motion: &Motion) -> Result<(), MotionError> {
        if let (Motion::Circle(c), Some(end)) = (motion, self.planned_end)
            && let Some(start) = c.start_point()
        {
            let pivot = end * nalgebra::Point3::from(c.pivot_in_flange);
            let distance_mm = (pivot - start).norm();
            if distance_mm > 0.01 {
                return Err(MotionError::NotAtCircleStart { distance_mm });
            }
        }
        Ok(())
    }
}

/// Where the flange is when `motion` is over, started from `from`.
fn end_pose(motion: &Motion, from: &Isometry3<f64>) -> Option<Isometry3<f64>> {
    match motion {
        Motion::Linear { to, .. } => Some(*to),
        Motion::Circle(c) => {
            let pivot_end = c.point_at(c.start_angle_rad + c.sweep_rad())?;
            let rotation = from.rotation;
            let t = pivot_end.coords - rotation * c.pivot_in_flange;
            Some(Isometry3::from_parts(Translation3::from(t), rotation))
        }
    }
}

impl RobotLink for UrLink {
    fn send(&mut self, motion: Motion) -> Result<MotionId, LinkError> {
        if let Some(reason) = self.lost() {
            return Err(LinkError::Lost { reason });
        }
        let (latest, interruptions) = {
            let s = self.lock();
            (s.latest, s.interruptions)
        };
        // A pause stopped the robot somewhere along what was sent.
        if interruptions != self.interruptions_seen {
            self.interruptions_seen = interruptions;
            self.planned_end = None;
        }
        if let Some(latest) = latest {
            if !latest.safety.allows_motion() {
                return Err(LinkError::SafetyStop {
                    status: latest.safety,
                });
            }
            if latest.robot_mode != RobotMode::Running {
                return Err(LinkError::NotRunning {
                    mode: latest.robot_mode,
                });
            }
        }
        motion.check(&self.limits)?;
        self.check_circle_start(&motion)?;
        let id = self.next_id;
        let cmd = i32::try_from(id).map_err(|_| LinkError::Lost {
            reason: "more than 2^31 motions on one link".into(),
        })?;
        // A straight move ends at its target; a circle where it started plus its sweep, which
        // is known only when its start is.
        self.planned_end = match &motion {
            Motion::Linear { to, .. } => Some(*to),
            Motion::Circle(_) => self.planned_end.and_then(|f| end_pose(&motion, &f)),
        };
        self.commands
            .send(Cmd::Motion(cmd, motion))
            .map_err(|_| self.lost_error())?;
        self.next_id += 1;
        Ok(MotionId(id))
    }

    fn stop(&mut self) -> Result<(), LinkError> {
        if let Some(reason) = self.lost() {
            return Err(LinkError::Lost { reason });
        }
        let upto = i32::try_from(self.next_id - 1).unwrap_or(i32::MAX);
        self.planned_end = None;
        self.commands
            .send(Cmd::Stop(upto))
            .map_err(|_| self.lost_error())
    }

    fn poll(&mut self, out: &mut Vec<Sample>) -> Result<(), LinkError> {
        let before = out.len();
        out.extend(self.samples.try_iter());
        if out.len() == before
            && let Some(reason) = self.lost()
        {
            return Err(LinkError::Lost { reason });
        }
        Ok(())
    }

    fn link_state(&self) -> LinkState {
        self.lock().link.clone()
    }
}

impl UrLink {
    fn lost_error(&self) -> LinkError {
        LinkError::Lost {
            reason: self
                .lost()
                .unwrap_or_else(|| "the RTDE thread ended".to_owned()),
        }
    }
}

impl Drop for UrLink {
    fn drop(&mut self) {
        // Closing the command channel ends the RTDE thread; the connection closes with it
        // and the script's watchdog stops the robot.
        let (tx, _) = channel();
        drop(std::mem::replace(&mut self.commands, tx));
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The RTDE thread.
struct Worker {
    rtde: Rtde,
    base: i32,
    out: Publisher,
    commands: Receiver<Cmd>,
    ack_timeout: Duration,
    expect_program: bool,
    /// How to start the script again after a pause (`None`: tcfcal did not upload it).
    starter: Option<Starter>,
    /// The connections of the script tcfcal sent: its messages say why a program stops.
    script: Option<ScriptConnections>,
    /// The latest messages from the primary interface, since the script (re)started.
    said: VecDeque<RobotMessage>,
}

/// Where the RTDE thread delivers samples.
struct Publisher {
    shared: Arc<Mutex<Shared>>,
    samples: SyncSender<Sample>,
    base: i32,
}

/// The RTDE thread's account of the commands.
#[derive(Debug)]
struct Progress {
    queue: VecDeque<(i32, Motion)>,
    /// The last command id written to the registers.
    written: i32,
    /// Pivots of the commands written lately, for a controller without `tcp_offset`.
    pivots: VecDeque<(i32, Vector3<f64>)>,
    /// Since when the script has been idle while a written command waits untaken.
    idle_with_pending: Option<Instant>,
    stop_seq: i32,
    /// The highest command id received from the app.
    received: i32,
    /// Whether the program is paused (until it plays again or is started again).
    paused: bool,
    /// The commands a pause aborted (first, last), register values.
    paused_abort: Option<(i32, i32)>,
    /// The highest command id received when the program paused: over, with all before it.
    paused_upto: i32,
}

impl Publisher {
    fn lose(&self, reason: String) {
        let mut s = self.shared.lock().unwrap_or_else(|p| p.into_inner());
        if s.link == LinkState::Connected {
            s.link = LinkState::Lost { reason };
        }
    }

    /// App id of a register value (`None` for 0 / before this session).
    fn id(&self, value: i32) -> Option<MotionId> {
        (value > self.base).then(|| MotionId((value - self.base) as u64))
    }

    /// Turns a package into a sample for the app. While the program is paused, nothing
    /// executes and everything sent is over, aborted by the pause. `false` when the app has
    /// gone or stopped reading.
    fn publish(&self, d: &Decoded, p: &Progress) -> bool {
        let script_abort = match (self.id(d.out[3]), self.id(d.out[4])) {
            (Some(a), Some(b)) => Some((a, b)),
            _ => None,
        };
        let pause_abort = p
            .paused_abort
            .and_then(|(a, b)| Some((self.id(a)?, self.id(b)?)));
        let mut base_from_flange = d.base_from_flange;
        if !d.tcp_offset_known
            && let Some((_, pivot)) = p.pivots.iter().find(|(id, _)| *id == d.out[1])
        {
            base_from_flange *= Translation3::from(-pivot);
        }
        let motion = if p.paused {
            MotionStatus {
                executing: None,
                last_over: self.id(d.out[2].max(p.paused_upto)),
                last_aborted: pause_abort,
                moving: false,
            }
        } else {
            MotionStatus {
                executing: self.id(d.out[1]),
                last_over: self.id(d.out[2]),
                last_aborted: script_abort.or(pause_abort),
                moving: d.out[1] > self.base && d.out[1] != 0,
            }
        };
        let sample = Sample {
            time_s: d.time_s,
            base_from_flange,
            inputs: d.inputs,
            robot_mode: d.robot_mode,
            safety: d.safety,
            motion,
        };
        {
            let mut shared = self.shared.lock().unwrap_or_else(|p| p.into_inner());
            shared.latest = Some(sample);
            shared.tcf_echo = d.tcf_echo;
        }
        match self.samples.try_send(sample) {
            Ok(()) => true,
            Err(TrySendError::Full(_)) => {
                self.lose(format!(
                    "samples were not read for {SAMPLE_BUFFER_S} s; the link gave up to keep \
                     the trace whole"
                ));
                false
            }
            // The app has gone; the heartbeat must not outlive it.
            Err(TrySendError::Disconnected(_)) => false,
        }
    }
}

impl Worker {
    fn lose(&self, reason: String) {
        self.out.lose(reason);
    }

    /// Reads what the controller said on the primary connection (kept to the latest 16).
    fn listen(&mut self) {
        if let Some(script) = &mut self.script {
            for m in script.poll() {
                if self.said.len() == 16 {
                    self.said.pop_front();
                }
                self.said.push_back(m);
            }
        }
    }

    /// Why the program stopped, with what the controller said about it (its message may come
    /// a little after the state, the primary stream runs at 10 Hz: waited for up to 0.3 s).
    fn program_stopped(&mut self, state: u32, safety: SafetyStatus) -> String {
        // An emergency stop, a violation or a fault stops the program: that is the cause.
        if !safety.allows_motion() {
            return format!(
                "the control program stopped on the controller: the robot's safety system \
                 stopped it ({safety}): {}",
                safety.remedy()
            );
        }
        let deadline = Instant::now() + Duration::from_millis(300);
        while self
            .script
            .as_ref()
            .is_some_and(ScriptConnections::hears_messages)
            && !self.said.iter().any(RobotMessage::is_error)
            && Instant::now() < deadline
        {
            std::thread::sleep(Duration::from_millis(10));
            self.listen();
        }
        let said: Vec<RobotMessage> = self.said.iter().cloned().collect();
        let state = runtime_state_name(state);
        let deaf = self
            .script
            .as_ref()
            .filter(|s| !s.hears_messages())
            .map(|s| s.primary_port);
        if said.is_empty() {
            format!(
                "the control program stopped on the controller (runtime state {state}): the RTDE \
                 watchdog, a stop from the pendant or dashboard, or a runtime error{}",
                match deaf {
                    Some(port) => format!(
                        " (which, tcfcal cannot tell: the primary interface, where the \
                         controller says why, did not answer; open port {port}, \
                         docs/ur-setup.md)"
                    ),
                    None => String::new(),
                }
            )
        } else {
            format!(
                "the control program stopped on the controller (runtime state {state}); the \
                 controller said: {}",
                join_messages(&said)
            )
        }
    }

    /// Takes the app's commands; `false` when the app has gone.
    fn take_commands(&mut self, p: &mut Progress) -> bool {
        loop {
            match self.commands.try_recv() {
                Ok(Cmd::Motion(id, motion)) => {
                    let cmd = self.base + id;
                    p.received = p.received.max(cmd);
                    p.queue.push_back((cmd, motion));
                }
                Ok(Cmd::Stop(upto)) => {
                    p.queue.clear();
                    self.request_stop(p, self.base.saturating_add(upto));
                }
                Ok(Cmd::PublishTcf(values, sequence)) => {
                    for (r, v) in reg::TCF.into_iter().zip(values) {
                        self.rtde.inputs.set_int(r, v);
                    }
                    self.rtde.inputs.set_int(reg::IN_TCF_SEQ, sequence);
                }
                Err(TryRecvError::Empty) => return true,
                Err(TryRecvError::Disconnected) => return false,
            }
        }
    }

    /// Asks the script to abort everything up to command `upto`.
    fn request_stop(&mut self, p: &mut Progress, upto: i32) {
        p.stop_seq = p.stop_seq.wrapping_add(1);
        self.rtde.inputs.set_int(reg::IN_STOP_UPTO, upto);
        self.rtde.inputs.set_int(reg::IN_STOP_SEQ, p.stop_seq);
        // Commands aborted before they were written never will be.
        p.written = p.written.max(upto);
    }

    /// Feeds the playing script the next command once it has taken the previous one.
    fn feed(&mut self, d: &Decoded, p: &mut Progress) -> Result<(), String> {
        if d.ack() >= p.written {
            p.idle_with_pending = None;
            if let Some((cmd, motion)) = p.queue.pop_front() {
                self.rtde.inputs.write_motion(cmd, &motion);
                p.written = cmd;
                let pivot = match &motion {
                    Motion::Linear {
                        pivot_in_flange, ..
                    } => *pivot_in_flange,
                    Motion::Circle(c) => c.pivot_in_flange,
                };
                p.pivots.push_back((cmd, pivot));
                if p.pivots.len() > 16 {
                    p.pivots.pop_front();
                }
            }
        } else if d.status() == reg::STATUS_IDLE {
            let since = *p.idle_with_pending.get_or_insert_with(Instant::now);
            if since.elapsed() > self.ack_timeout {
                return Err(format!(
                    "the control script did not take command {} within {:?}",
                    p.written - self.base,
                    self.ack_timeout
                ));
            }
        } else {
            p.idle_with_pending = None;
        }
        Ok(())
    }

    /// The program paused (a protective stop, the pendant): what was sent is aborted, and a
    /// stop request makes sure a resumed script does not carry on with it.
    fn pause(&mut self, d: &Decoded, p: &mut Progress) {
        p.paused = true;
        p.queue.clear();
        let first = d.out[2].saturating_add(1);
        p.paused_abort = (p.received >= first).then_some((first, p.received));
        p.paused_upto = p.received;
        self.request_stop(p, p.received);
        p.idle_with_pending = None;
        let mut s = self.out.shared.lock().unwrap_or_else(|p| p.into_inner());
        s.interruptions += 1;
    }

    /// Starts the script again after a pause, for the motions queued since: stops the paused
    /// program, uploads the script and waits for it, each step bounded in time.
    fn restart(&mut self, p: &mut Progress) -> Result<(), UrError> {
        let Some(starter) = self.starter.clone() else {
            return Err(UrError::ProgramNotStopped {
                state: "PAUSED",
                why: "tcfcal did not start it; resume it on the teach pendant".into(),
            });
        };
        let mut dashboard = match starter.options.use_dashboard {
            true => Some(DashboardClient::connect(
                (starter.host.as_str(), starter.options.dashboard_port),
                starter.options.timeout,
            )?),
            false => None,
        };
        let out = &self.out;
        let snapshot = Progress {
            queue: VecDeque::new(),
            pivots: p.pivots.clone(),
            ..*p
        };
        let mut each = |d: &Decoded| {
            out.publish(d, &snapshot);
        };
        starter.stop_program(&mut self.rtde, dashboard.as_mut(), &mut each)?;
        self.said.clear();
        let session = fresh_base();
        let (connections, _) = starter.start(&mut self.rtde, p.written, session, &mut each)?;
        self.script = Some(connections);
        p.paused = false;
        Ok(())
    }

    fn run(mut self) {
        let mut p = Progress {
            queue: VecDeque::new(),
            written: self.base,
            pivots: VecDeque::new(),
            idle_with_pending: None,
            stop_seq: 0,
            received: self.base,
            paused: false,
            paused_abort: None,
            paused_upto: self.base,
        };
        loop {
            let d = match self.rtde.receive() {
                Ok(d) => d,
                Err(e) => {
                    self.lose(e.describe());
                    return;
                }
            };
            self.listen();
            // STOPPING and STOPPED mean the script is gone.
            if self.expect_program && d.runtime_state <= RUNTIME_STOPPED {
                let reason = self.program_stopped(d.runtime_state, d.safety);
                self.lose(reason);
                return;
            }
            if !self.out.publish(&d, &p) || !self.take_commands(&mut p) {
                return;
            }
            let playing = d.runtime_state == RUNTIME_PLAYING;
            if playing && p.paused && self.starter.is_none() {
                // Resumed on the pendant: the script aborts what the pause left.
                p.paused = false;
            }
            if !playing && !p.paused {
                self.pause(&d, &mut p);
            }
            if p.paused {
                // Motions sent since the pause, with the stop cleared: the next run.
                let ready = d.safety.allows_motion() && d.robot_mode == RobotMode::Running;
                if !p.queue.is_empty() && ready {
                    if let Err(e) = self.restart(&mut p) {
                        self.lose(format!(
                            "the control program was paused (a protective stop or the pendant) \
                             and could not be started again: {e}"
                        ));
                        return;
                    }
                    continue;
                }
            } else if let Err(reason) = self.feed(&d, &mut p) {
                self.lose(reason);
                return;
            }
            if let Err(e) = self.rtde.send() {
                self.lose(e.describe());
                return;
            }
        }
    }
}

/// The reason for a lost link, in the technician's words.
fn describe(e: &RtdeError) -> String {
    match e {
        RtdeError::Closed { .. } => {
            "the controller closed the RTDE connection (controller restarted or network down)"
                .into()
        }
        RtdeError::Timeout { timeout, .. } => format!(
            "the controller stopped sending RTDE data (nothing for {timeout:?}); check the \
             network and the controller"
        ),
        RtdeError::Decode(_) | RtdeError::Recipe(_) | RtdeError::NotRtde { .. } => {
            format!("the controller sent data that is not valid RTDE ({e})")
        }
        other => format!("RTDE: {other}"),
    }
}
