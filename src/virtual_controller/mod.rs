//! The virtual controller: the virtual cell behind UR's own protocols, paced to the wall
//! clock, so `UrLink` (or any RTDE client, such as SDU's ur_rtde) can be tested without a robot.
//!
//! - RTDE (default port 30004): protocol versions 1 and 2, the controller version (5.x for an
//!   e-Series scenario, 3.x for a CB3 one), output recipes of every field in
//!   [`known_field_type`](crate::ur::rtde::recipe::known_field_type) with UR's types and
//!   `NOT_FOUND` for any other name, input recipes of the general-purpose registers and of
//!   the standard inputs (digital outputs, speed slider, analog outputs; `IN_USE` when
//!   another client writes them), data at the scenario's rate (500 Hz e-Series, 125 Hz CB3)
//!   or an integer fraction of it.
//! - Dashboard (29999): UR's reply texts ([`crate::ur::dashboard::reply_to_line`]) and their
//!   effects on power, brakes, protective stop and the running program.
//! - Secondary interface (30002): takes a URScript program and runs it with the URScript
//!   interpreter ([`urscript`]), one controller tick at a time, its motions on the cell; a
//!   text that does not compile is refused with a runtime-exception robot message (on the
//!   primary interface) naming its line and column, and a runtime error stops the program
//!   with one. It streams only what a real controller streams there (UR's guide: "only robot
//!   state and the Version messages"): the version message on connect, then the robot state
//!   at 10 Hz in the layout of the software version it claims ([`secondary_stream`]).
//! - Primary interface ([`crate::ur::PRIMARY_PORT`], 30001, always served): the same stream,
//!   scripts taken as on the secondary, and every robot message (text, error code, key,
//!   runtime exception), as UR's guide has it ("Robot state and messages").
//!
//! Not modelled: joint kinematics (joint fields are plausible constants, not a solution of the
//! arm's kinematics), forces, currents and temperatures (constants), the read-only
//! interfaces (30011, 30012), the real-time interface (30003). The cell itself is reached only through [`cell::VirtualCell`].

pub mod cell;
pub mod registers;
pub mod secondary_stream;
mod servers;
pub mod urscript;

use std::collections::HashMap;
use std::io;
use std::net::{IpAddr, SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{SyncSender, TrySendError};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::{self, JoinHandle};
use std::time::{Duration, Instant};

use nalgebra::{Isometry3, Translation3, Vector3};
use thiserror::Error;

use crate::robot::{Motion, MotionId, RobotMode, SafetyStatus, Sample};
use crate::sim::{GroundTruth, Mounted};
use crate::ur::dashboard::{self, DashboardState};
use crate::ur::rtde::codec::{ControllerVersion, DataType, ProtocolVersion, Value};
use crate::ur::secondary::RobotMessage;

use cell::VirtualCell;
use registers::RegisterFile;
use urscript::{Runtime, TickOutcome, WatchdogAction};

/// How to run the virtual controller.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerOptions {
    /// Built-in scenario name or path of a scenario file.
    pub scenario: String,
    /// Seed of the cell's noise.
    pub seed: u64,
    /// Address to listen on (127.0.0.1 unless asked otherwise).
    pub bind: IpAddr,
    /// Ports; 0 picks a free one (tests).
    pub rtde_port: u16,
    pub dashboard_port: u16,
    pub secondary_port: u16,
    /// The primary interface (UR's is [`crate::ur::PRIMARY_PORT`]): the secondary's stream
    /// and every robot message.
    pub primary_port: u16,
    /// Move the robot to and fro across the beams while no program runs (for demos and the
    /// interoperability check).
    pub demo_motion: bool,
    /// What is on the flange at start.
    pub mounted: Mounted,
    /// Controller seconds per wall-clock second: 1 is a real controller; more lets a long
    /// procedure run in a short test (timestamps and motions run faster, timeouts do not).
    pub speed_factor: f64,
    /// Output fields to answer `NOT_FOUND` for, as older controller software does (tests of
    /// clients against such controllers).
    pub missing_outputs: Vec<String>,
    /// The controller software version it claims, e.g. `3.8` or `5.3.1` (its major must
    /// suit the scenario: 3 for a CB3 one, 5 for e-Series); `None` for 3.15.7 / 5.11.1.
    /// It decides which registers, output fields and dashboard commands exist.
    pub software_version: Option<String>,
}

impl Default for ControllerOptions {
    fn default() -> Self {
        ControllerOptions {
            scenario: "ur10e-nominal".into(),
            seed: 1,
            bind: IpAddr::from([127, 0, 0, 1]),
            rtde_port: crate::ur::rtde::RTDE_PORT,
            dashboard_port: dashboard::DASHBOARD_PORT,
            secondary_port: crate::ur::SECONDARY_PORT,
            primary_port: crate::ur::PRIMARY_PORT,
            demo_motion: false,
            mounted: Mounted::Tool,
            speed_factor: 1.0,
            missing_outputs: Vec::new(),
            software_version: None,
        }
    }
}

impl ControllerOptions {
    /// Loopback, free ports: for tests that run side by side.
    pub fn for_tests(scenario: &str, seed: u64) -> Self {
        ControllerOptions {
            scenario: scenario.into(),
            seed,
            rtde_port: 0,
            dashboard_port: 0,
            secondary_port: 0,
            primary_port: 0,
            ..ControllerOptions::default()
        }
    }
}

/// Where the controller listens.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Addrs {
    pub rtde: SocketAddr,
    pub dashboard: SocketAddr,
    pub secondary: SocketAddr,
    pub primary: SocketAddr,
}

/// Why the virtual controller cannot start.
#[derive(Debug, Error)]
pub enum ControllerError {
    #[error("{0}")]
    Scenario(String),
    #[error("cannot listen on {addr} for {what}: {source}")]
    Bind {
        what: &'static str,
        addr: SocketAddr,
        source: io::Error,
    },
}

/// Faults a test can inject.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fault {
    /// Stops answering: no data packages, no replies, connections stay open.
    Freeze,
    /// Sends bytes that are no RTDE package on every RTDE connection.
    Garbage,
    /// The safety system raises a protective stop: the program pauses, and stays paused
    /// after the unlock.
    ProtectiveStop,
    /// The running control script is handed a circle it cannot make: a command of radius 0
    /// appears in its command registers (as from a faulty writer of them), and its own
    /// `movec` fails on the arc's coinciding points. The runtime error, its line (the
    /// script's `movec` line) and its text come from the interpreter, as a real controller's
    /// come from the program it runs; the robot message goes to the primary interface. A
    /// program that does not read tcfcal's command registers is not affected.
    ScriptRuntimeError,
    /// The controller dies: every connection closes, nothing listens any more.
    Die,
}

/// The arm's power state as the dashboard changes it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Power {
    Off,
    Idle,
    Running,
}

/// The program the controller runs.
#[derive(Debug)]
enum Program {
    None,
    Running {
        runtime: Box<Runtime>,
        /// Paused by a protective stop: nothing runs until it is stopped and sent again (a
        /// real controller leaves a program paused after `unlock protective stop`; URCL
        /// issue #123, ROS driver issue #130).
        paused: bool,
    },
    Stopped {
        reason: String,
    },
}

/// An RTDE client connection's data sink.
#[derive(Debug)]
struct Session {
    id: u64,
    tx: SyncSender<Vec<u8>>,
    version: ProtocolVersion,
    output: Option<OutputRecipe>,
    started: bool,
    counter: u64,
    stream: TcpStream,
}

#[derive(Debug, Clone)]
struct OutputRecipe {
    id: Option<u8>,
    fields: Vec<(String, DataType)>,
    every: u64,
}

/// Everything the controller's threads share, behind one lock.
struct State {
    cell: VirtualCell,
    regs: RegisterFile,
    /// The control box's digital outputs as RTDE clients set them: bits 0-7 standard, 8-15
    /// configurable, 16-17 tool (the bit order of `actual_digital_output_bits`).
    digital_outputs: u32,
    input_owners: HashMap<String, u64>,
    heartbeat_at: Option<Instant>,
    program: Program,
    power: Power,
    protective_stop_at: Option<Instant>,
    /// [`Fault::ScriptRuntimeError`] is armed: the circle is written into the command
    /// registers before each tick until the program stops.
    impossible_circle: bool,
    sessions: Vec<Session>,
    /// Dashboard, secondary and primary connections by id, removed when they close.
    other_streams: HashMap<u64, TcpStream>,
    /// The primary connections' outboxes, which get the robot messages (each connection's
    /// thread writes them, between its robot-state packages); the secondary ones get none.
    primary_clients: HashMap<u64, SyncSender<Vec<u8>>>,
    /// Input registers owned by a connection: its id, and since when it is closed.
    released_at: HashMap<u64, Instant>,
    frozen: bool,
    dead: bool,
    latest: Option<Sample>,
    previous: Option<Sample>,
    demo: bool,
    demo_next: usize,
    demo_last: Option<MotionId>,
    log: Vec<String>,
}

struct Shared {
    state: Mutex<State>,
    stop: AtomicBool,
    next_session: AtomicU64,
    software: ControllerVersion,
    rate_hz: f64,
    missing_outputs: Vec<String>,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, State> {
        // A panicking thread must not take the controller down with it.
        self.state
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    fn stopping(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }
}

/// A running virtual controller; dropping it shuts it down.
pub struct VirtualController {
    shared: Arc<Shared>,
    addrs: Addrs,
    threads: Vec<JoinHandle<()>>,
}

impl VirtualController {
    /// Builds the cell, binds the three ports and starts serving.
    pub fn start(options: &ControllerOptions) -> Result<Self, ControllerError> {
        let mut cell = VirtualCell::new(&options.scenario, options.seed, options.speed_factor)
            .map_err(ControllerError::Scenario)?;
        cell.mount(options.mounted);
        let bind = |what, port| {
            let addr = SocketAddr::new(options.bind, port);
            TcpListener::bind(addr)
                .and_then(|l| l.set_nonblocking(true).map(|()| l))
                .map_err(|source| ControllerError::Bind { what, addr, source })
        };
        let rtde = bind("RTDE", options.rtde_port)?;
        let dash = bind("the dashboard", options.dashboard_port)?;
        let secondary = bind("the secondary interface", options.secondary_port)?;
        let primary = bind("the primary interface", options.primary_port)?;
        let local = |l: &TcpListener, what| {
            l.local_addr().map_err(|source| ControllerError::Bind {
                what,
                addr: SocketAddr::new(options.bind, 0),
                source,
            })
        };
        let addrs = Addrs {
            rtde: local(&rtde, "RTDE")?,
            dashboard: local(&dash, "the dashboard")?,
            secondary: local(&secondary, "the secondary interface")?,
            primary: local(&primary, "the primary interface")?,
        };
        let software = software_version(cell.is_cb3(), options.software_version.as_deref())
            .map_err(ControllerError::Scenario)?;
        let shared = Arc::new(Shared {
            software,
            rate_hz: cell.rate_hz(),
            missing_outputs: options.missing_outputs.clone(),
            state: Mutex::new(State {
                cell,
                regs: RegisterFile::default(),
                digital_outputs: 0,
                input_owners: HashMap::new(),
                heartbeat_at: None,
                program: Program::None,
                power: Power::Running,
                protective_stop_at: None,
                impossible_circle: false,
                sessions: Vec::new(),
                other_streams: HashMap::new(),
                primary_clients: HashMap::new(),
                released_at: HashMap::new(),
                frozen: false,
                dead: false,
                latest: None,
                previous: None,
                demo: options.demo_motion,
                demo_next: 0,
                demo_last: None,
                log: Vec::new(),
            }),
            stop: AtomicBool::new(false),
            next_session: AtomicU64::new(1),
        });
        let mut threads = Vec::new();
        let s = Arc::clone(&shared);
        threads.push(thread::spawn(move || run_cell(&s)));
        for (listener, kind) in [
            (rtde, servers::Kind::Rtde),
            (dash, servers::Kind::Dashboard),
            (secondary, servers::Kind::Secondary),
            (primary, servers::Kind::Primary),
        ] {
            let s = Arc::clone(&shared);
            threads.push(thread::spawn(move || {
                servers::accept_loop(&listener, kind, &s)
            }));
        }
        Ok(VirtualController {
            shared,
            addrs,
            threads,
        })
    }

    /// Where the controller listens.
    pub fn addrs(&self) -> Addrs {
        self.addrs
    }

    /// The controller version the RTDE server reports.
    pub fn controller_version(&self) -> ControllerVersion {
        self.shared.software
    }

    /// Injects a fault.
    pub fn inject(&self, fault: Fault) {
        let mut st = self.shared.lock();
        match fault {
            Fault::Freeze => st.frozen = true,
            Fault::Garbage => {
                for s in &st.sessions {
                    let _ = s.tx.try_send(b"\x00\x01garbage, not RTDE".to_vec());
                }
            }
            Fault::ProtectiveStop => {
                st.cell.trigger_protective_stop();
                st.protective_stop_at = Some(Instant::now());
                st.log.push("protective stop".into());
                if let Program::Running { paused, .. } = &mut st.program {
                    *paused = true;
                    st.log.push("program paused".into());
                }
            }
            Fault::ScriptRuntimeError => {
                if matches!(st.program, Program::Running { .. }) {
                    st.impossible_circle = true;
                    st.log
                        .push("a circle of radius 0 in the command registers".into());
                }
            }
            Fault::Die => {
                st.dead = true;
                kill_connections(&mut st);
                drop(st);
                self.shared.stop.store(true, Ordering::Relaxed);
            }
        }
    }

    /// Whether a program is running (playing or paused).
    pub fn program_running(&self) -> bool {
        matches!(self.shared.lock().program, Program::Running { .. })
    }

    /// Whether the program is paused (after a protective stop, until it is stopped).
    pub fn program_paused(&self) -> bool {
        matches!(
            self.shared.lock().program,
            Program::Running { paused: true, .. }
        )
    }

    /// How many dashboard and secondary connections are open (closed ones are released at
    /// once).
    pub fn open_connections(&self) -> usize {
        self.shared.lock().other_streams.len()
    }

    /// Why the program stopped, if it did.
    pub fn program_stop_reason(&self) -> Option<String> {
        match &self.shared.lock().program {
            Program::Stopped { reason } => Some(reason.clone()),
            _ => None,
        }
    }

    /// Mounts the tool or the calibration pin, as the technician does by hand.
    pub fn mount(&self, what: Mounted) {
        self.shared.lock().cell.mount(what);
    }

    /// Bends or shortens the tool, or repairs it with `None` (the trainer's fault injection).
    pub fn set_tool_fault(&self, fault: Option<crate::sim::ToolFault>) {
        self.shared.lock().cell.set_tool_fault(fault);
    }

    /// The truth about the cell, for tests and training only (never for estimators).
    pub fn ground_truth_for_tests_and_training(&self) -> GroundTruth {
        self.shared
            .lock()
            .cell
            .ground_truth_for_tests_and_training()
    }

    /// The latest sample of the cell (true time, reported pose), if any.
    pub fn latest_sample(&self) -> Option<Sample> {
        self.shared.lock().latest
    }

    /// The value of input integer register `index` (0..=47) as the controller holds it, as a
    /// program on the robot reads it with `read_input_integer_register`.
    pub fn input_int_register(&self, index: usize) -> Option<i32> {
        self.shared.lock().regs.input_int.get(index).copied()
    }

    /// What happened (program starts and stops, refused scripts, faults), oldest first.
    pub fn log(&self) -> Vec<String> {
        self.shared.lock().log.clone()
    }

    /// Stops serving and closes every connection.
    pub fn shutdown(mut self) {
        self.stop_threads();
    }

    fn stop_threads(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        kill_connections(&mut self.shared.lock());
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

impl Drop for VirtualController {
    fn drop(&mut self) {
        self.stop_threads();
    }
}

fn kill_connections(st: &mut State) {
    for s in st.sessions.drain(..) {
        let _ = s.stream.shutdown(std::net::Shutdown::Both);
    }
    for (_, s) in st.other_streams.drain() {
        let _ = s.shutdown(std::net::Shutdown::Both);
    }
    st.primary_clients.clear();
}

/// Sends a robot message to every primary connection, where a real controller sends them (a
/// full outbox loses it: that client has not read for a long while).
fn broadcast(st: &mut State, message: &RobotMessage) {
    let bytes = message.encode();
    st.primary_clients.retain(|_, tx| {
        !matches!(
            tx.try_send(bytes.clone()),
            Err(TrySendError::Disconnected(_))
        )
    });
}

/// The robot state the secondary interface streams, from the latest sample; `None` before the
/// first one.
fn secondary_state(st: &State) -> Option<secondary_stream::RobotState> {
    use secondary_stream::{RobotMode as M, SafetyMode as S};
    let sample = st.latest?;
    let ctx = FieldContext::new(st, &sample);
    Some(secondary_stream::RobotState {
        timestamp_us: (sample.time_s.max(0.0) * 1e6) as u64,
        powered: st.power != Power::Off,
        emergency_stopped: sample.safety == SafetyStatus::EmergencyStop,
        protective_stopped: sample.safety == SafetyStatus::ProtectiveStop,
        program_running: ctx.runtime_state == 2,
        program_paused: ctx.runtime_state == 4,
        robot_mode: match ctx.robot_mode {
            3 => M::PowerOff,
            5 => M::Idle,
            _ => M::Running,
        },
        safety_mode: match sample.safety {
            SafetyStatus::Normal => S::Normal,
            SafetyStatus::ProtectiveStop => S::ProtectiveStop,
            SafetyStatus::EmergencyStop => S::RobotEmergencyStop,
        },
        joints_rad: JOINTS_RAD,
        tcp_pose: ctx.tcp_pose,
        tcp_offset: ctx.tcp_offset,
        digital_inputs: sample.inputs.0,
        digital_outputs: st.digital_outputs,
    })
}

/// The software version for a scenario (CB3 or not) and an optional `major.minor[.bugfix]`.
fn software_version(cb3: bool, asked: Option<&str>) -> Result<ControllerVersion, String> {
    let Some(asked) = asked else {
        return Ok(controller_version(cb3));
    };
    let bad = || {
        format!(
            "controller software version {asked:?} is not major.minor[.bugfix] (e.g. 3.8 or 5.3)"
        )
    };
    let mut parts = asked.trim().split('.').map(|p| p.parse::<u32>());
    let major = parts.next().and_then(Result::ok).ok_or_else(bad)?;
    let minor = parts.next().and_then(Result::ok).ok_or_else(bad)?;
    let bugfix = match parts.next() {
        Some(b) => b.map_err(|_| bad())?,
        None => 0,
    };
    if parts.next().is_some() {
        return Err(bad());
    }
    let fits = if cb3 { major == 3 } else { major == 5 };
    if !fits {
        return Err(format!(
            "controller software {asked} does not suit a {} scenario (it needs {}.x)",
            if cb3 { "CB3" } else { "e-Series" },
            if cb3 { 3 } else { 5 }
        ));
    }
    Ok(ControllerVersion {
        major,
        minor,
        bugfix,
        build: 100_000,
    })
}

/// Whether the controller software `v` has output field `name` (RTDE guide field table).
fn has_output(v: &ControllerVersion, name: &str) -> bool {
    if let Some((_, _, n)) = register(name)
        && (24..48).contains(&n)
        && !name.contains("_bit_")
    {
        return v.has_external_registers();
    }
    match name {
        // Not documented when RTDE got it: a CB3 has only `safety_mode`; on e-Series it is
        // taken to come with the dashboard's `safetystatus` (5.4). Stricter than knowing.
        "safety_status" => v.major >= 5 && (v.major > 5 || v.minor >= 4),
        _ => true,
    }
}

/// The version the RTDE `v` request is answered with.
fn controller_version(cb3: bool) -> ControllerVersion {
    if cb3 {
        ControllerVersion {
            major: 3,
            minor: 15,
            bugfix: 7,
            build: 106331,
        }
    } else {
        ControllerVersion {
            major: 5,
            minor: 11,
            bugfix: 1,
            build: 108318,
        }
    }
}

/// The demo motion: to and fro diagonally across both beams, with the tool 5 mm through the
/// beam plane (the built-in scenarios put the sensor 200 mm below the start pose and the tip
/// 180 mm from the flange).
fn demo_motion(st: &State) -> Motion {
    let start = st.cell.start_pose();
    let targets = [
        Vector3::new(-20.0, -20.0, -25.0),
        Vector3::new(20.0, 20.0, -25.0),
    ];
    let offset = targets[st.demo_next % targets.len()];
    let to = Isometry3::from_parts(
        Translation3::from(start.translation.vector + offset),
        start.rotation,
    );
    Motion::Linear {
        to,
        pivot_in_flange: Vector3::zeros(),
        speed_mm_s: 50.0,
        accel_mm_s2: 500.0,
    }
}

/// The controller's real-time loop: steps the cell at the wall clock, runs the program one
/// tick at a time and streams the data packages.
fn run_cell(shared: &Shared) {
    /// Ticks run under one hold of the lock: the servers must get it between them.
    const TICKS_PER_HOLD: usize = 8;
    let mut samples = Vec::new();
    let mut behind = false;
    while !shared.stopping() {
        if behind {
            thread::yield_now();
        } else {
            thread::sleep(Duration::from_millis(1));
        }
        let mut st = shared.lock();
        if st.dead {
            break;
        }
        let st = &mut *st;
        watchdog(st);
        // Every due tick in turn, the program stepped after each (see `VirtualCell::tick`).
        behind = true;
        for _ in 0..TICKS_PER_HOLD {
            samples.clear();
            match st.cell.tick(&mut samples) {
                Ok(true) => {}
                Ok(false) | Err(_) => {
                    behind = false;
                    break;
                }
            }
            for sample in &samples {
                run_tick(st, sample);
            }
        }
    }
}

/// One controller tick: the program's threads run on the sample (a runtime error or its end
/// stops it), then the sample and the registers the program wrote are streamed; with no
/// program, the demo moves the robot.
fn run_tick(st: &mut State, sample: &Sample) {
    st.previous = st.latest.replace(*sample);
    if st.impossible_circle {
        write_impossible_circle(&mut st.regs);
    }
    let mut outcome = TickOutcome::Running;
    if let Program::Running {
        runtime,
        paused: false,
    } = &mut st.program
        && st.power == Power::Running
    {
        outcome = runtime.tick(sample, &mut st.regs, &mut st.cell);
        for text in runtime.take_messages() {
            st.log.push(format!("textmsg: {text}"));
        }
        if runtime.take_watchdog_set() {
            st.heartbeat_at = Some(Instant::now());
        }
    }
    match outcome {
        TickOutcome::Running => {}
        TickOutcome::Finished => stop_program(st, "the program finished".into()),
        TickOutcome::Failed(e) => {
            stop_program(st, format!("runtime error in line {}: {}", e.line, e.text));
            broadcast(
                st,
                &RobotMessage::RuntimeException {
                    line: i32::try_from(e.line).unwrap_or(i32::MAX),
                    column: i32::try_from(e.column).unwrap_or(i32::MAX),
                    text: e.text,
                },
            );
        }
    }
    if !st.frozen {
        stream_sample(st, sample);
    }
    // The demo moves the robot only while no program owns it.
    if !matches!(st.program, Program::Running { .. }) && st.demo && st.power == Power::Running {
        let idle = st.latest.is_some_and(|s| {
            s.motion.executing.is_none() && st.demo_last.is_none_or(|id| s.motion.is_over(id))
        });
        if idle {
            let motion = demo_motion(st);
            st.demo_next += 1;
            if let Ok(id) = st.cell.send(motion) {
                st.demo_last = Some(id);
            }
        }
    }
}

/// The RTDE watchdog a running program set (`rtde_set_watchdog`): pauses or stops the
/// program, as it asked, when the watched input goes silent.
fn watchdog(st: &mut State) {
    let Program::Running {
        runtime,
        paused: false,
    } = &st.program
    else {
        return;
    };
    let Some(w) = runtime.watchdog() else { return };
    let allowed = Duration::from_secs_f64(1.0 / w.min_hz);
    let Some(at) = st.heartbeat_at else { return };
    if at.elapsed() <= allowed {
        return;
    }
    let text = format!(
        "RTDE watchdog: {} was not updated for more than {:.0} ms",
        w.variable,
        allowed.as_secs_f64() * 1000.0
    );
    match w.action {
        WatchdogAction::Ignore => {}
        WatchdogAction::Stop => stop_program(st, format!("{text}; program stopped")),
        WatchdogAction::Pause => {
            if let Program::Running { runtime, paused } = &mut st.program {
                runtime.halt_motion(&mut st.cell);
                *paused = true;
            }
            st.log.push(format!("{text}; program paused"));
        }
    }
}

/// An RTDE client updated input `name`: the watchdog that watches it is fed.
fn input_updated(st: &mut State, name: &str) {
    if let Program::Running { runtime, .. } = &st.program
        && runtime.watchdog().is_some_and(|w| w.variable == name)
    {
        st.heartbeat_at = Some(Instant::now());
    }
}

/// Writes a circle command of radius 0 into the control script's command registers (the
/// ids and layout of `crate::ur::registers`), newer than the one there: rewritten before
/// every tick, as RTDE clients write the registers in between. Its via and end points both
/// fall on the centre, so the script's `movec` gets coinciding points.
fn write_impossible_circle(regs: &mut RegisterFile) {
    use crate::ur::registers as reg;
    let int = |r: reg::Register| usize::from(r.index);
    let id = regs.input_int[int(reg::IN_CMD_ID)].saturating_add(1);
    regs.input_int[int(reg::IN_CMD_ID)] = id;
    regs.input_int[int(reg::IN_CMD_TYPE)] = reg::CMD_CIRCLE;
    for (r, v) in [
        (reg::IN_SPEED, 0.01),
        (reg::IN_ACCEL, 0.1),
        (reg::IN_CENTRE_X, 0.0),
        (reg::IN_CENTRE_Y, 0.0),
        (reg::IN_CENTRE_Z, 0.0),
        (reg::IN_AXIS_U_X, 1.0),
        (reg::IN_AXIS_U_Y, 0.0),
        (reg::IN_AXIS_U_Z, 0.0),
        (reg::IN_AXIS_V_X, 0.0),
        (reg::IN_AXIS_V_Y, 1.0),
        (reg::IN_AXIS_V_Z, 0.0),
        (reg::IN_RADIUS, 0.0),
        (reg::IN_START_ANGLE, 0.0),
        (reg::IN_SWEEP, 1.0),
    ] {
        regs.input_double[int(r)] = v;
    }
}

fn stop_program(st: &mut State, reason: String) {
    st.impossible_circle = false;
    if let Program::Running { runtime, .. } = &mut st.program {
        runtime.halt(&mut st.cell);
    }
    st.log.push(reason.clone());
    st.program = Program::Stopped { reason };
}

fn start_program(st: &mut State, program: Arc<urscript::Compiled>) {
    st.impossible_circle = false;
    if let Program::Running { runtime, .. } = &mut st.program {
        runtime.halt(&mut st.cell);
    }
    // Motions of the demo (if any) end here: the program owns the robot now.
    if st.demo_last.take().is_some() {
        st.cell.stop();
    }
    st.heartbeat_at = Some(Instant::now());
    st.log.push(format!("program {} started", program.name()));
    st.program = Program::Running {
        runtime: Box::new(Runtime::start(program)),
        paused: false,
    };
}

/// Sends the sample to every started RTDE session whose rate it falls on.
fn stream_sample(st: &mut State, sample: &Sample) {
    let ctx = FieldContext::new(st, sample);
    let mut gone = Vec::new();
    for s in &mut st.sessions {
        let Some(recipe) = &s.output else { continue };
        if !s.started {
            continue;
        }
        s.counter += 1;
        if (s.counter - 1) % recipe.every != 0 {
            continue;
        }
        let mut payload = Vec::new();
        for (name, data_type) in &recipe.fields {
            ctx.value(name, *data_type).write(&mut payload);
        }
        let package = crate::ur::rtde::codec::ControllerPackage::DataPackage {
            recipe_id: recipe.id,
            payload,
        };
        let Ok(bytes) = package.encode(s.version) else {
            continue;
        };
        match s.tx.try_send(bytes) {
            Ok(()) => {}
            Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => gone.push(s.id),
        }
    }
    if !gone.is_empty() {
        st.sessions.retain(|s| {
            let keep = !gone.contains(&s.id);
            if !keep {
                let _ = s.stream.shutdown(std::net::Shutdown::Both);
            }
            keep
        });
    }
}

/// Plausible joint positions (rad): no joint kinematics is modelled.
const JOINTS_RAD: [f64; 6] = [0.0, -1.571, 1.571, -1.571, -1.571, 0.0];

/// What the output fields of one data package are computed from.
struct FieldContext {
    sample: Sample,
    tcp_pose: [f64; 6],
    tcp_offset: [f64; 6],
    tcp_speed: [f64; 6],
    digital_outputs: u32,
    robot_mode: i32,
    safety: i32,
    runtime_state: u32,
    robot_status_bits: u32,
    safety_status_bits: u32,
    output_int: [i32; 48],
    output_double: [f64; 48],
    output_bit: [bool; 128],
    input_int: [i32; 48],
    input_double: [f64; 48],
    input_bit: [bool; 128],
}

impl FieldContext {
    fn new(st: &State, sample: &Sample) -> Self {
        let flange_from_tcp = match &st.program {
            Program::Running { runtime, .. } => runtime.tcp(),
            _ => Isometry3::identity(),
        };
        let tcp = sample.base_from_flange * flange_from_tcp;
        let tcp_speed = match st.previous {
            Some(prev) if sample.time_s > prev.time_s => {
                let v = (sample.base_from_flange.translation.vector
                    - prev.base_from_flange.translation.vector)
                    / (sample.time_s - prev.time_s)
                    / 1000.0;
                [v.x, v.y, v.z, 0.0, 0.0, 0.0]
            }
            _ => [0.0; 6],
        };
        let robot_mode = match (st.power, sample.robot_mode) {
            (Power::Off, _) | (_, RobotMode::PowerOff) => 3,
            (Power::Idle, _) | (_, RobotMode::Idle) => 5,
            (Power::Running, RobotMode::Running) => 7,
        };
        let (safety, safety_bits) = match sample.safety {
            SafetyStatus::Normal => (1, 1u32),
            SafetyStatus::ProtectiveStop => (3, 1 << 2 | 1 << 10),
            SafetyStatus::EmergencyStop => (7, 1 << 6 | 1 << 7 | 1 << 10),
        };
        let running = matches!(st.program, Program::Running { .. });
        let paused = matches!(st.program, Program::Running { paused: true, .. });
        FieldContext {
            sample: *sample,
            tcp_pose: crate::ur::link::pose_to_ur(&tcp),
            tcp_offset: crate::ur::link::pose_to_ur(&flange_from_tcp),
            tcp_speed,
            digital_outputs: st.digital_outputs,
            robot_mode,
            safety,
            // RUNTIME_STATE: PLAYING, PAUSED (after a protective stop, until stopped), STOPPED.
            runtime_state: match (running, paused) {
                (true, false) => 2,
                (true, true) => 4,
                (false, _) => 1,
            },
            robot_status_bits: u32::from(st.power != Power::Off) | u32::from(running) << 1,
            safety_status_bits: safety_bits,
            output_int: st.regs.output_int,
            output_double: st.regs.output_double,
            output_bit: st.regs.output_bit,
            input_int: st.regs.input_int,
            input_double: st.regs.input_double,
            input_bit: st.regs.input_bit,
        }
    }

    /// The value of output field `name` of type `data_type` (from `known_field_type`).
    fn value(&self, name: &str, data_type: DataType) -> Value {
        let v = match name {
            "timestamp" => Value::Double(self.sample.time_s),
            "actual_TCP_pose" | "target_TCP_pose" => Value::Vector6d(self.tcp_pose),
            "actual_TCP_speed" | "target_TCP_speed" => Value::Vector6d(self.tcp_speed),
            "tcp_offset" => Value::Vector6d(self.tcp_offset),
            "actual_q" | "target_q" => Value::Vector6d(JOINTS_RAD),
            "actual_digital_input_bits" => Value::Uint64(u64::from(self.sample.inputs.0)),
            "actual_digital_output_bits" => Value::Uint64(u64::from(self.digital_outputs)),
            "robot_mode" => Value::Int32(self.robot_mode),
            "safety_mode" | "safety_status" => Value::Int32(self.safety),
            "runtime_state" => Value::Uint32(self.runtime_state),
            "robot_status_bits" => Value::Uint32(self.robot_status_bits),
            "safety_status_bits" => Value::Uint32(self.safety_status_bits),
            "joint_mode" => Value::Vector6Int32([253; 6]), // JOINT_RUNNING_MODE
            "speed_scaling" | "target_speed_fraction" => Value::Double(1.0),
            "actual_main_voltage" | "actual_robot_voltage" => Value::Double(48.0),
            "actual_robot_current" => Value::Double(1.0),
            "joint_temperatures" => Value::Vector6d([30.0; 6]),
            "actual_joint_voltage" => Value::Vector6d([48.0; 6]),
            "actual_tool_accelerometer" => Value::Vector3d([0.0, 0.0, 9.81]),
            "actual_execution_time" => Value::Double(0.4),
            _ => match register(name) {
                Some((true, 'i', n)) => Value::Int32(self.input_int[n]),
                Some((true, 'd', n)) => Value::Double(self.input_double[n]),
                Some((true, _, n)) => Value::Bool(self.input_bit[n]),
                Some((false, 'i', n)) => Value::Int32(self.output_int[n]),
                Some((false, 'd', n)) => Value::Double(self.output_double[n]),
                Some((false, _, n)) => Value::Bool(self.output_bit[n]),
                None => zero(data_type),
            },
        };
        if v.data_type() == data_type {
            v
        } else {
            zero(data_type)
        }
    }
}

/// A register's side (true = input), kind letter (`i`, `d`, `b`) and number.
fn register(name: &str) -> Option<(bool, char, usize)> {
    let (input, rest) = match name.strip_prefix("input_") {
        Some(rest) => (true, rest),
        None => (false, name.strip_prefix("output_")?),
    };
    let (kind, number) = rest.split_once("_register_")?;
    let n: usize = number.parse().ok()?;
    let letter = match kind {
        "int" if n < 48 => 'i',
        "double" if n < 48 => 'd',
        "bit" if n < 128 => 'b',
        _ => return None,
    };
    Some((input, letter, n))
}

fn zero(data_type: DataType) -> Value {
    match data_type {
        DataType::Bool => Value::Bool(false),
        DataType::Uint8 => Value::Uint8(0),
        DataType::Uint32 => Value::Uint32(0),
        DataType::Uint64 => Value::Uint64(0),
        DataType::Int32 => Value::Int32(0),
        DataType::Double => Value::Double(0.0),
        DataType::Vector3d => Value::Vector3d([0.0; 3]),
        DataType::Vector6d => Value::Vector6d([0.0; 6]),
        DataType::Vector6Int32 => Value::Vector6Int32([0; 6]),
        DataType::Vector6Uint32 => Value::Vector6Uint32([0; 6]),
    }
}

/// The dashboard's view of the controller.
fn dashboard_state(st: &State, software: &ControllerVersion) -> DashboardState {
    use dashboard::{RobotMode as DRobotMode, SafetyStatus as DSafety};
    let safety = st.latest.map_or(SafetyStatus::Normal, |s| s.safety);
    DashboardState {
        robot_mode: match st.power {
            Power::Off => DRobotMode::PowerOff,
            Power::Idle => DRobotMode::Idle,
            Power::Running => DRobotMode::Running,
        },
        safety_status: match safety {
            SafetyStatus::Normal => DSafety::Normal,
            SafetyStatus::ProtectiveStop => DSafety::ProtectiveStop,
            SafetyStatus::EmergencyStop => DSafety::RobotEmergencyStop,
        },
        polyscope_version: format!(
            "{}.{}.{}.{} (Mar 22 2022)",
            software.major, software.minor, software.bugfix, software.build
        ),
        robot_model: "UR10".into(),
        // UR's serial numbers begin with the year (URCL's pattern `(?:20).*`).
        serial_number: "20215300001".into(),
        remote_control: true,
        programs: Vec::new(),
        // No PolyScope program is ever loaded here, and a script received on the primary
        // or secondary port is none: so `play` is answered "Failed to execute: play" and
        // changes nothing, even while such a script is paused after a protective stop.
        // Dashboard `play` "starts the polyscope program currently loaded on the teach
        // panel", while a socket-sent script has to be sent again (URCL maintainer in
        // UniversalRobots/Universal_Robots_ROS_Driver issue #380; ROS driver issue #130,
        // answered by the `resend_robot_program` service). The ROS 2 driver's
        // `robot_state_helper.cpp` resumes a headless (socket-sent) program by re-sending
        // it, and uses `play` only for a program loaded on the pendant. Whether `play` could
        // resume a paused socket script on a real controller is not documented: refusing
        // it is the stricter side (docs/ur-setup.md).
        loaded_program: None,
        program_running: matches!(st.program, Program::Running { .. }),
        protective_stop_age_s: st
            .protective_stop_at
            .map_or(f64::INFINITY, |t| t.elapsed().as_secs_f64()),
    }
}

/// Applies the effect of a dashboard command (the reply is computed before).
fn dashboard_effect(st: &mut State, command: &dashboard::Command, age_s: f64) {
    use dashboard::Command as C;
    match command {
        C::PowerOff => {
            stop_program(st, "powered off from the dashboard".into());
            st.cell.stop();
            st.power = Power::Off;
        }
        C::PowerOn if st.power == Power::Off => st.power = Power::Idle,
        C::BrakeRelease if st.power != Power::Off => st.power = Power::Running,
        C::Stop => {
            if matches!(st.program, Program::Running { .. }) {
                stop_program(st, "stopped from the dashboard".into());
            }
        }
        // The program stays paused: unlocking does not resume it.
        C::UnlockProtectiveStop if age_s >= dashboard::PROTECTIVE_STOP_UNLOCK_DELAY_S => {
            st.cell.unlock_protective_stop();
            st.protective_stop_at = None;
        }
        _ => {}
    }
}
