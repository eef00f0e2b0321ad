//! The worker thread: owns the robot link, runs one procedure at a time and reports back.
//!
//! The app talks to it with [`Command`]s and hears from it through [`Event`]s, both over
//! channels; Stop is an `AtomicBool` the running procedure polls between samples. While idle
//! the worker keeps reading the link so the beam indicators stay live and a lost link shows.
//! The link is the virtual cell or a UR robot ([`CellLink`]); every procedure, the jog, Stop
//! and a lost link work the same on both.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender};
use std::time::{Duration, Instant};

use nalgebra::Isometry3;

use super::{CellChoice, CellInfo, InjectedFaults, RobotInfo, RunKind, UrConnection};
use crate::files::results::CalibrationReport;
use crate::files::trace::{ProcedureTrace, TraceFile};
use crate::geometry::Beam;
use crate::procedure::Recording;
use crate::procedure::jog::{JogMove, jog_motion};
use crate::procedure::sensor_body::{HousingGuard, SensorBody};
use crate::procedure::{
    CalibrationPlan, CalibrationResult, CommissioningPlan, CommissioningResult,
    CommissioningSettings, JogStation, PinGeometry, Plan, Runner, drive,
};
use crate::robot::{
    LinkError, LinkState, Motion, MotionId, RobotLink, RobotMode, SafetyStatus, Sample,
};
use crate::series::{LiveSample, StepProgress};
use crate::signal::SensorWiring;
use crate::sim::technician::{self, Technician};
use crate::sim::{Mounted, Pacing, Scenario, SimLink, ToolFault};
use crate::ur::UrLink;

/// What the app asks the worker to do.
#[derive(Debug, Clone, PartialEq)]
pub enum Command {
    /// Build the virtual cell.
    Connect {
        choice: CellChoice,
        faults: InjectedFaults,
    },
    /// Connect to a UR robot (RTDE, dashboard, control script).
    ConnectUr(Box<UrConnection>),
    /// Apply the receiver faults of the virtual cell.
    SetFaults(InjectedFaults),
    /// Commission the sensor with the pin by automatic sweeps at A, B, C, D: on a robot from
    /// the technician's jog stations, on the virtual cell (`None`) from its simulated
    /// technician's; every move checked against the sensor's `housing`.
    Commission {
        robot: Option<Box<RobotCommissioning>>,
        housing: SensorBody,
    },
    /// The virtual cell's technician mounts the calibration pin (manual commissioning; on a
    /// robot the technician does it by hand, and this does nothing).
    MountPin,
    /// Publish an accepted TCF to the robot's program (UR: the `IN_TCF_*` registers).
    PublishTcf(Isometry3<f64>),
    /// Move the flange by `delta_mm` (base frame) slowly, watching the beams.
    Jog { delta_mm: [f64; 3] },
    /// Turn the pin about the flange until it points along `pin_direction` (base frame),
    /// slowly, the flange staying where it is.
    TurnPin { pin_direction: [f64; 3] },
    /// Run a calibration; on the virtual cell the tool first gets `tool_fault`.
    Calibrate {
        plan: Box<CalibrationPlan>,
        tool_fault: Option<ToolFault>,
    },
}

/// What commissioning on a robot needs from the technician.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotCommissioning {
    pub stations: [JogStation; 4],
    pub pin: PinGeometry,
    /// The first move as the screen showed it before Start (its speed is the plan's).
    pub first_move: crate::procedure::stations_check::FirstMove,
}

/// The robot's state as the idle worker reads it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotStatus {
    pub robot_mode: RobotMode,
    pub safety: SafetyStatus,
    pub base_from_flange: Isometry3<f64>,
    /// Samples per second of robot time over the last half second or more.
    pub rate_hz: Option<f64>,
}

impl RobotStatus {
    /// The state a sample reports, with the rate counted so far.
    fn of(sample: &Sample, rate_hz: Option<f64>) -> Self {
        RobotStatus {
            robot_mode: sample.robot_mode,
            safety: sample.safety,
            base_from_flange: sample.base_from_flange,
            rate_hz,
        }
    }
}

/// A beam edge seen while jogging: where the flange was when the beam changed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JogEdge {
    pub beam: Beam,
    pub became_blocked: bool,
    pub flange_mm: [f64; 3],
}

/// What the worker reports.
#[derive(Debug, Clone)]
pub enum Event {
    Connected(Box<CellInfo>),
    ConnectFailed(String),
    /// Beam states and the robot's state read while idle.
    Beams {
        time_s: f64,
        blocked: [bool; 2],
        status: RobotStatus,
    },
    /// The robot holds the accepted TCF for its program.
    TcfPublished {
        sequence: i32,
        tcf: Isometry3<f64>,
    },
    PublishFailed(String),
    Samples(Vec<LiveSample>),
    Progress(Vec<StepProgress>),
    Commissioned(Box<CommissioningResult>),
    Calibrated {
        result: Box<CalibrationResult>,
        /// The true tool frame during the run (virtual cell only).
        truth: Option<Isometry3<f64>>,
    },
    Failed {
        kind: RunKind,
        message: String,
    },
    LinkLost(String),
    /// A jog step ended (also after Stop or a failure: the flange is where it stopped).
    Jogged {
        flange_mm: [f64; 3],
        edges: Vec<JogEdge>,
    },
    /// The trace of the run that just ended (samples, steps, result or error).
    Trace(Box<TraceFile>),
    Log(String),
}

/// The worker thread is no longer there to take commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("the worker thread has stopped; restart the app")]
pub struct WorkerGone;

/// The app's handle on the worker thread.
pub struct Worker {
    commands: Sender<Command>,
    events: Receiver<Event>,
    stop: Arc<AtomicBool>,
    cut_link: Arc<AtomicBool>,
}

impl Worker {
    /// Starts the worker thread; `repaint` is called whenever there is news to show.
    pub fn spawn(repaint: impl Fn() + Send + 'static) -> Self {
        let (commands, command_rx) = mpsc::channel();
        let (event_tx, events) = mpsc::channel();
        let stop = Arc::new(AtomicBool::new(false));
        let cut_link = Arc::new(AtomicBool::new(false));
        let thread = WorkerThread {
            commands: command_rx,
            events: event_tx,
            stop: stop.clone(),
            cut_link: cut_link.clone(),
            repaint: Box::new(repaint),
            last_repaint: Instant::now(),
            cell: None,
            rate: RateMeter::default(),
            idle_shown: None,
        };
        // If the thread cannot start the app cannot work; the channels then report it as a
        // lost link on the first command.
        let _ = std::thread::Builder::new()
            .name("tcfcal-worker".into())
            .spawn(move || thread.run());
        Worker {
            commands,
            events,
            stop,
            cut_link,
        }
    }

    /// Hands a command to the worker. A worker that has died shows as a lost link.
    pub fn send(&self, command: Command) -> Result<(), WorkerGone> {
        self.stop.store(false, Ordering::SeqCst);
        self.commands.send(command).map_err(|_| WorkerGone)
    }

    /// The operator's Stop: the running procedure stops the robot at once.
    pub fn raise_stop(&self) {
        self.stop.store(true, Ordering::SeqCst);
    }

    /// For training and tests: the virtual cell's cable is pulled.
    pub fn cut_link(&self) {
        self.cut_link.store(true, Ordering::SeqCst);
    }

    /// The events that arrived since the last call.
    pub fn drain(&self) -> Vec<Event> {
        self.events.try_iter().collect()
    }

    /// Waits up to `timeout` for the next event (tests).
    pub fn wait(&self, timeout: Duration) -> Option<Event> {
        self.events.recv_timeout(timeout).ok()
    }
}

/// The virtual cell as the worker holds it.
struct VirtualCellLink {
    link: SimLink,
    technician: Technician,
    scenario: Scenario,
}

/// A UR robot as the worker holds it.
struct UrCell {
    link: UrLink,
    host: String,
    wiring: SensorWiring,
}

/// The link the worker owns: the virtual cell or a UR robot.
enum CellLink {
    Virtual(Box<VirtualCellLink>),
    Ur(Box<UrCell>),
}

impl CellLink {
    fn robot(&mut self) -> &mut dyn RobotLink {
        match self {
            CellLink::Virtual(cell) => &mut cell.link,
            CellLink::Ur(cell) => &mut cell.link,
        }
    }

    fn wiring(&self) -> SensorWiring {
        match self {
            CellLink::Virtual(cell) => cell.link.wiring(),
            CellLink::Ur(cell) => cell.wiring,
        }
    }

    fn link_state(&self) -> LinkState {
        match self {
            CellLink::Virtual(cell) => cell.link.link_state(),
            CellLink::Ur(cell) => cell.link.link_state(),
        }
    }

    fn virtual_cell(&mut self) -> Option<&mut VirtualCellLink> {
        match self {
            CellLink::Virtual(cell) => Some(cell),
            CellLink::Ur(_) => None,
        }
    }

    fn source(&self) -> String {
        match self {
            CellLink::Virtual(cell) => format!("virtual cell, scenario {}", cell.scenario.name),
            CellLink::Ur(cell) => format!("robot {}", cell.host),
        }
    }
}

/// The sample rate in robot time: samples counted over at least half a second.
#[derive(Debug, Default)]
struct RateMeter {
    since_s: Option<f64>,
    count: usize,
    rate_hz: Option<f64>,
}

impl RateMeter {
    /// Starts a new count, keeping the last rate: around a jog or a run, whose first sample
    /// is taken by dropping the ones queued before it, a count across would under-read.
    fn restart(&mut self) {
        self.since_s = None;
    }

    fn add(&mut self, samples: &[Sample]) -> Option<f64> {
        for sample in samples {
            match self.since_s {
                None => {
                    self.since_s = Some(sample.time_s);
                    self.count = 0;
                }
                Some(since) => {
                    self.count += 1;
                    let span = sample.time_s - since;
                    if span >= 0.5 {
                        self.rate_hz = Some(self.count as f64 / span);
                        self.since_s = Some(sample.time_s);
                        self.count = 0;
                    }
                }
            }
        }
        self.rate_hz
    }
}

struct WorkerThread {
    commands: Receiver<Command>,
    events: Sender<Event>,
    stop: Arc<AtomicBool>,
    cut_link: Arc<AtomicBool>,
    repaint: Box<dyn Fn() + Send>,
    last_repaint: Instant,
    cell: Option<CellLink>,
    rate: RateMeter,
    /// The idle status the window was last woken for: a robot standing still is shown at
    /// a modest rate, not at the idle poll's.
    idle_shown: Option<IdleShown>,
}

/// How often live samples wake the window during a run or a jog.
const LIVE_REFRESH: Duration = Duration::from_millis(15);
/// How often an idle robot that stays as it was wakes the window (its clock and sample
/// rate): connected and idle, the window must not burn a core (issue 13: ≤ 15 %).
const IDLE_REFRESH: Duration = Duration::from_millis(500);
/// How long a look at where the robot is now waits for its next sample: many RTDE periods
/// (8 ms on a CB3), short beside a technician's reaction.
const FRESH_SAMPLE_LIMIT: Duration = Duration::from_millis(500);

/// The robot's latest sample, or what to do about a silent link.
fn fresh_sample(link: &mut dyn RobotLink) -> Result<Sample, String> {
    link.next_sample(FRESH_SAMPLE_LIMIT)
        .map_err(|e| e.to_string())?
        .ok_or_else(|| {
            format!(
                "the robot sent no sample within {} ms: the link is silent; check the robot and connect again (screen 1)",
                FRESH_SAMPLE_LIMIT.as_millis()
            )
        })
}

/// What the idle status shows that is worth a repaint at once when it changes.
#[derive(Debug, Clone, Copy)]
struct IdleShown {
    blocked: [bool; 2],
    robot_mode: RobotMode,
    safety: SafetyStatus,
    base_from_flange: Isometry3<f64>,
}

impl IdleShown {
    /// Whether the screen would show something else: a beam, the mode, the safety status,
    /// or the flange moved by 0.1 mm or turned by 0.01° (the first move's preview shows
    /// tenths; a UR's reported pose jitters by some µm, the virtual cell's by 0.015 mm σ).
    fn differs_from(&self, other: &IdleShown) -> bool {
        let moved_mm = (self.base_from_flange.translation.vector
            - other.base_from_flange.translation.vector)
            .norm();
        let turned_rad = self
            .base_from_flange
            .rotation
            .angle_to(&other.base_from_flange.rotation);
        self.blocked != other.blocked
            || self.robot_mode != other.robot_mode
            || self.safety != other.safety
            || moved_mm.is_nan()
            || moved_mm >= 0.1
            || turned_rad.is_nan()
            || turned_rad >= 0.01_f64.to_radians()
    }
}

/// A link the trainer can unplug: once `cut` is raised every call of the virtual cell fails
/// as a lost link (a real robot's cable is pulled by hand).
struct Unpluggable<'a> {
    cell: &'a mut CellLink,
    cut: &'a AtomicBool,
}

impl Unpluggable<'_> {
    fn check(&mut self) {
        if self.cut.swap(false, Ordering::SeqCst)
            && let Some(cell) = self.cell.virtual_cell()
        {
            cell.link.cut_link("the cable was pulled (training)");
        }
    }
}

impl RobotLink for Unpluggable<'_> {
    fn send(&mut self, motion: Motion) -> Result<MotionId, LinkError> {
        self.check();
        self.cell.robot().send(motion)
    }
    fn stop(&mut self) -> Result<(), LinkError> {
        self.cell.robot().stop()
    }
    fn poll(&mut self, out: &mut Vec<Sample>) -> Result<(), LinkError> {
        self.check();
        self.cell.robot().poll(out)
    }
    fn link_state(&self) -> LinkState {
        self.cell.link_state()
    }
}

impl WorkerThread {
    fn run(mut self) {
        loop {
            match self.commands.recv_timeout(Duration::from_millis(50)) {
                Ok(command) => self.handle(command),
                Err(RecvTimeoutError::Timeout) => self.idle_poll(),
                Err(RecvTimeoutError::Disconnected) => return,
            }
        }
    }

    fn emit(&mut self, event: Event) {
        let urgent = !matches!(event, Event::Samples(_) | Event::Beams { .. });
        let repaint_after = if urgent { Duration::ZERO } else { LIVE_REFRESH };
        self.send(event, repaint_after);
    }

    /// Sends `event` and wakes the window unless it was woken less than `repaint_after` ago
    /// (the model keeps the latest news either way); true if the window was woken.
    fn send(&mut self, event: Event, repaint_after: Duration) -> bool {
        if self.events.send(event).is_err() {
            return false;
        }
        if self.last_repaint.elapsed() >= repaint_after {
            self.last_repaint = Instant::now();
            (self.repaint)();
            return true;
        }
        false
    }

    fn idle_poll(&mut self) {
        let Some(cell) = &mut self.cell else { return };
        let wiring = cell.wiring();
        let mut link = Unpluggable {
            cell,
            cut: &self.cut_link,
        };
        let mut samples = Vec::new();
        match link.poll(&mut samples) {
            Ok(()) => {
                let rate_hz = self.rate.add(&samples);
                if let Some(last) = samples.last() {
                    let shown = IdleShown {
                        blocked: blocked(wiring, last),
                        robot_mode: last.robot_mode,
                        safety: last.safety,
                        base_from_flange: last.base_from_flange,
                    };
                    let changed = self
                        .idle_shown
                        .is_none_or(|before| before.differs_from(&shown));
                    let event = Event::Beams {
                        time_s: last.time_s,
                        blocked: shown.blocked,
                        status: RobotStatus::of(last, rate_hz),
                    };
                    let repaint_after = if changed { LIVE_REFRESH } else { IDLE_REFRESH };
                    if self.send(event, repaint_after) {
                        self.idle_shown = Some(shown);
                    }
                }
            }
            Err(error) => {
                self.cell = None;
                self.emit(Event::LinkLost(error.to_string()));
            }
        }
    }

    fn handle(&mut self, command: Command) {
        match command {
            Command::Connect { choice, faults } => self.connect(choice, faults),
            Command::ConnectUr(connection) => self.connect_ur(*connection),
            Command::SetFaults(faults) => {
                if let Some(cell) = self.cell.as_mut().and_then(CellLink::virtual_cell) {
                    apply_receiver_faults(&mut cell.link, faults);
                }
            }
            Command::Commission { robot, housing } => self.commission(robot.map(|r| *r), &housing),
            Command::PublishTcf(tcf) => self.publish_tcf(tcf),
            Command::MountPin => {
                if let Some(cell) = self.cell.as_mut().and_then(CellLink::virtual_cell) {
                    cell.link.mount(Mounted::Pin);
                }
            }
            Command::Jog { delta_mm } => self.jog(JogMove::By(delta_mm.into())),
            Command::TurnPin { pin_direction } => self.jog(JogMove::PinAlong(pin_direction.into())),
            Command::Calibrate { plan, tool_fault } => self.calibrate(*plan, tool_fault),
        }
    }

    fn connect_ur(&mut self, connection: UrConnection) {
        // The old link closes first: its heartbeat stops and the old script's watchdog ends it.
        self.cell = None;
        self.rate = RateMeter::default();
        let host = connection.host.clone();
        let mut link = match UrLink::connect(&host, &connection.options) {
            Ok(link) => link,
            Err(e) => {
                self.emit(Event::ConnectFailed(format!(
                    "cannot connect to the robot at {host}: {e}"
                )));
                return;
            }
        };
        let controller = link.controller_version();
        let frequency_hz = link.frequency_hz();
        let (model, polyscope_version, robot_mode, safety_mode) = match link.dashboard() {
            Some(d) => {
                let ask = |r: Result<String, crate::ur::dashboard::DashboardError>| {
                    r.unwrap_or_else(|e| format!("unknown ({e})"))
                };
                // Each query as this PolyScope version has it (`get robot model` from 3.12 /
                // 5.6, `safetystatus` from 5.4, `safetymode` before).
                use crate::ur::dashboard::Command;
                match d.polyscope_version() {
                    Ok(software) => {
                        let model = if Command::GetRobotModel.available_in(&software) {
                            ask(d.robot_model())
                        } else {
                            "unknown (PolyScope before 3.12 / 5.6 does not tell)".to_owned()
                        };
                        let mode = ask(d.robot_mode().map(|m| m.to_string()));
                        let safety = ask(d.safety_for(&software).map(|s| s.to_string()));
                        (model, software.text, mode, safety)
                    }
                    Err(e) => {
                        let version = format!("unknown ({e})");
                        let mode = ask(d.robot_mode().map(|m| m.to_string()));
                        let safety = ask(d.safety_mode().map(|s| s.to_string()));
                        (version.clone(), version, mode, safety)
                    }
                }
            }
            None => {
                let none = || "unknown (no dashboard)".to_string();
                (none(), none(), none(), none())
            }
        };
        let info = CellInfo {
            description: format!("UR robot at {host}: {}", link.identity()),
            wiring: connection.wiring,
            taught_tcf: connection.taught_tcf,
            half_width_mm: connection.half_width_mm,
            truth: None,
            robot: Some(RobotInfo {
                host: host.clone(),
                model,
                polyscope_version,
                controller_version: format!(
                    "{}.{}.{}.{}",
                    controller.major, controller.minor, controller.bugfix, controller.build
                ),
                frequency_hz,
                robot_mode,
                safety_mode,
                robot_messages: link.robot_messages().to_string(),
                warning: link.robot_messages().warning(),
            }),
            pin: connection.pin,
            sensor_body: connection.sensor_body,
            targets: None,
        };
        self.cell = Some(CellLink::Ur(Box::new(UrCell {
            link,
            host,
            wiring: connection.wiring,
        })));
        self.emit(Event::Connected(Box::new(info)));
    }

    fn publish_tcf(&mut self, tcf: Isometry3<f64>) {
        let outcome = match &mut self.cell {
            Some(CellLink::Ur(cell)) => cell.link.publish_tcf(&tcf),
            Some(CellLink::Virtual(_)) => {
                Err("the virtual cell has no robot program to apply a TCF to".into())
            }
            None => Err("no robot is connected; connect first (screen 1)".into()),
        };
        match outcome {
            Ok(sequence) => self.emit(Event::TcfPublished { sequence, tcf }),
            Err(why) => self.emit(Event::PublishFailed(why)),
        }
    }

    fn connect(&mut self, choice: CellChoice, faults: InjectedFaults) {
        self.cell = None;
        self.rate = RateMeter::default();
        match choice {
            CellChoice::Ur(_) => {
                self.emit(Event::ConnectFailed(
                    "internal: a UR robot is connected with its checked form (Command::ConnectUr)"
                        .into(),
                ));
            }
            CellChoice::Virtual {
                scenario,
                seed,
                speed_factor,
            } => match build_virtual_cell(&scenario, seed, speed_factor, faults) {
                Ok(cell) => {
                    let truth = cell.link.ground_truth_for_tests_and_training();
                    let info = CellInfo {
                        description: format!(
                            "virtual cell, scenario {}, seed {seed}{}",
                            cell.scenario.name,
                            match speed_factor {
                                Some(f) => format!(", {f}x real time"),
                                None => ", fast-forward".into(),
                            }
                        ),
                        wiring: cell.link.wiring(),
                        taught_tcf: technician::taught_tcf(&cell.link),
                        half_width_mm: technician::half_width_guess(&cell.scenario),
                        robot: None,
                        pin: technician::pin_geometry(&cell.scenario),
                        sensor_body: Default::default(),
                        targets: Some(Technician::intended_points(&truth)),
                        truth: Some(truth),
                    };
                    self.cell = Some(CellLink::Virtual(Box::new(cell)));
                    self.emit(Event::Connected(Box::new(info)));
                }
                Err(why) => self.emit(Event::ConnectFailed(why)),
            },
        }
    }

    fn jog(&mut self, motion: JogMove) {
        let mut edges = Vec::new();
        let mut flange = [0.0; 3];
        self.rate.restart();
        let outcome = self.jog_inner(motion, &mut edges, &mut flange);
        self.rate.restart();
        if let Err(message) = outcome {
            self.fail(RunKind::Jog, message);
        }
        self.emit(Event::Jogged {
            flange_mm: flange,
            edges,
        });
    }

    fn jog_inner(
        &mut self,
        motion: JogMove,
        edges: &mut Vec<JogEdge>,
        flange: &mut [f64; 3],
    ) -> Result<(), String> {
        let Some(cell) = self.cell.as_mut() else {
            return Err("no cell is connected; connect first (screen 1)".into());
        };
        let wiring = cell.wiring();
        let mut link = Unpluggable {
            cell,
            cut: &self.cut_link,
        };
        let last = fresh_sample(&mut link)?;
        let mut samples = Vec::new();
        let id = link
            .send(jog_motion(&last.base_from_flange, motion))
            .map_err(|e| e.to_string())?;
        let mut previous = blocked(wiring, &last);
        let mut previous_at = last.base_from_flange.translation.vector;
        let mut stop_sent = false;
        // The jog ends once two samples show the motion over and the flange still: the last
        // live sample then shows the robot at rest, not the first sample of its rest.
        let mut samples_at_rest = 0usize;
        let started = Instant::now();
        loop {
            if self.stop.load(Ordering::SeqCst) && !stop_sent {
                stop_sent = true;
                link.stop().map_err(|e| e.to_string())?;
            }
            samples.clear();
            link.poll(&mut samples).map_err(|e| e.to_string())?;
            let mut live = Vec::with_capacity(samples.len());
            for sample in &samples {
                let now = blocked(wiring, sample);
                let p = sample.base_from_flange.translation.vector;
                *flange = [p.x, p.y, p.z];
                // The edge happened between the two samples: halfway, as the automatic
                // capture takes it.
                let edge_at = previous_at.lerp(&p, 0.5);
                for beam in Beam::BOTH {
                    let i = beam.index();
                    if now[i] != previous[i] {
                        edges.push(JogEdge {
                            beam,
                            became_blocked: now[i],
                            flange_mm: [edge_at.x, edge_at.y, edge_at.z],
                        });
                    }
                }
                previous = now;
                previous_at = p;
                live.push(LiveSample {
                    time_s: sample.time_s,
                    blocked: now,
                    point_mm: *flange,
                });
                if sample.motion.is_over(id) && !sample.motion.moving {
                    samples_at_rest += 1;
                }
            }
            if !live.is_empty() {
                let _ = self.events.send(Event::Samples(live));
            }
            // The robot's pose as it jogs, for the pin's place on the sensor drawing.
            let rate_hz = self.rate.add(&samples);
            if let Some(last) = samples.last() {
                let _ = self.events.send(Event::Beams {
                    time_s: last.time_s,
                    blocked: previous,
                    status: RobotStatus::of(last, rate_hz),
                });
            }
            if samples_at_rest >= 2 {
                return if stop_sent {
                    Err("stopped by the operator".into())
                } else {
                    Ok(())
                };
            }
            if samples.is_empty() {
                std::thread::sleep(Duration::from_millis(1));
            }
            if started.elapsed() > Duration::from_secs(60) {
                let _ = link.stop();
                return Err("the jog did not end within 60 s; check the robot".into());
            }
        }
    }

    fn commission(&mut self, robot: Option<RobotCommissioning>, housing: &SensorBody) {
        let kind = RunKind::Commissioning;
        let Some(cell) = &mut self.cell else {
            self.emit(Event::Failed {
                kind,
                message: "no cell is connected; connect first (screen 1)".into(),
            });
            return;
        };
        let wiring = cell.wiring();
        let first_move = robot.as_ref().map(|r| r.first_move);
        let (stations, pin) = match (cell, robot) {
            (CellLink::Virtual(cell), None) => {
                // The simulated technician mounts the pin and jogs it near A, B, C, D.
                cell.link.mount(Mounted::Pin);
                let pin = technician::pin_geometry(&cell.scenario);
                let truth = cell.link.ground_truth_for_tests_and_training();
                (cell.technician.jog_stations(&truth, &pin), pin)
            }
            (CellLink::Ur(cell), Some(robot)) => {
                // The flange may have been jogged since the screen showed the first move:
                // it runs as shown or not at all.
                let plan =
                    crate::workflow::job::commissioning_plan(robot.stations, robot.pin, wiring);
                let now = match fresh_sample(&mut cell.link) {
                    Ok(sample) => crate::procedure::stations_check::first_move(
                        &plan,
                        &sample.base_from_flange,
                    ),
                    Err(why) => Err(why),
                };
                match now {
                    Ok(now)
                        if now.speed_mm_s <= robot.first_move.speed_mm_s
                            && now.distance_mm <= robot.first_move.distance_mm + 10.0 => {}
                    Ok(_) => {
                        self.fail(
                            kind,
                            "the robot moved since Start was pressed: check where it is and press Start again".into(),
                        );
                        return;
                    }
                    Err(why) => {
                        self.fail(kind, why);
                        return;
                    }
                }
                (robot.stations, robot.pin)
            }
            _ => {
                self.fail(
                    kind,
                    "the cell changed since the run was asked for; connect again (screen 1)".into(),
                );
                return;
            }
        };
        let mut plan = CommissioningPlan {
            stations,
            pin,
            wiring,
            settings: CommissioningSettings::default(),
        };
        if let Some(first) = &first_move {
            plan.settings.approach_speed_mm_s = first.speed_mm_s;
        }
        let mut guard = plan.guard();
        // The housing as the stations place it: a move that would bring the pin into a head
        // or the base plate ends the run before it is sent.
        guard.housing = HousingGuard::from_stations(housing, &plan.stations, &plan.pin);
        let procedure = ProcedureTrace::commissioning(&plan);
        let runner = Runner::new(plan, guard, wiring);
        let (outcome, recording) = self.run_procedure(runner, wiring, Isometry3::identity(), None);
        if let Some(cell) = self.cell.as_mut().and_then(CellLink::virtual_cell) {
            cell.link.mount(Mounted::Tool);
        }
        let mut trace = TraceFile::new(self.source(), procedure, &recording);
        trace.error = outcome.as_ref().err().cloned();
        self.emit(Event::Trace(Box::new(trace)));
        match outcome {
            Ok(result) => self.emit(Event::Commissioned(Box::new(result))),
            Err(message) => self.fail(kind, message),
        }
    }

    fn calibrate(&mut self, plan: CalibrationPlan, tool_fault: Option<ToolFault>) {
        let kind = RunKind::Calibration(plan.kind);
        let Some(cell) = &mut self.cell else {
            self.emit(Event::Failed {
                kind,
                message: "no cell is connected; connect first (screen 1)".into(),
            });
            return;
        };
        // The virtual cell's technician mounts the tool and the trainer's fault comes with it;
        // on a robot the technician did it before pressing Continue, and there is no truth.
        let truth = cell.virtual_cell().map(|cell| {
            cell.link.mount(Mounted::Tool);
            cell.link.set_tool_fault(tool_fault);
            cell.link
                .ground_truth_for_tests_and_training()
                .flange_from_tool
        });
        let wiring = plan.wiring;
        let guard = crate::procedure::MotionGuard::around(plan.frame.origin(), plan.frame.z_axis());
        let sensor_from_base = plan.frame.base_from_sensor.inverse();
        let tool = plan.guess.flange_from_tool;
        let procedure = ProcedureTrace::calibration(&plan);
        let runner = Runner::new(plan, guard, wiring);
        let (outcome, recording) = self.run_procedure(runner, wiring, tool, Some(sensor_from_base));
        let mut trace = TraceFile::new(self.source(), procedure, &recording);
        match &outcome {
            Ok(result) => {
                trace.result = serde_json::to_value(CalibrationReport::new(result)).ok();
            }
            Err(message) => trace.error = Some(message.clone()),
        }
        self.emit(Event::Trace(Box::new(trace)));
        match outcome {
            Ok(result) => self.emit(Event::Calibrated {
                result: Box::new(result),
                truth,
            }),
            Err(message) => self.fail(kind, message),
        }
    }

    fn fail(&mut self, kind: RunKind, message: String) {
        // A lost link is reported first, so the run's failure is the last word.
        let lost = self.cell.as_ref().and_then(|cell| match cell.link_state() {
            LinkState::Lost { reason } => Some(reason),
            LinkState::Connected => None,
        });
        if let Some(reason) = lost {
            self.cell = None;
            self.emit(Event::LinkLost(reason));
        }
        self.emit(Event::Failed { kind, message });
    }

    /// Drives one procedure to its end, streaming samples and progress.
    fn run_procedure<P: Plan>(
        &mut self,
        mut runner: Runner<P>,
        wiring: SensorWiring,
        flange_from_tool: Isometry3<f64>,
        sensor_from_base: Option<Isometry3<f64>>,
    ) -> (Result<P::Output, String>, Recording) {
        let Some(cell) = self.cell.as_mut() else {
            return (Err("no cell is connected".into()), Recording::default());
        };
        let mut link = Unpluggable {
            cell,
            cut: &self.cut_link,
        };
        let stop = self.stop.clone();
        let mut last_progress = (usize::MAX, usize::MAX);
        let mut buffer = Vec::new();
        let mut last_flush = Instant::now();
        let events = self.events.clone();
        let repaint = &self.repaint;
        self.rate.restart();
        let rate = &mut self.rate;
        let mut last_status = None;
        let result = drive(&mut runner, &mut link, Some(&stop), |runner, samples| {
            let rate_hz = rate.add(samples);
            if let Some(last) = samples.last() {
                last_status = Some((last.time_s, RobotStatus::of(last, rate_hz)));
            }
            for sample in samples {
                buffer.push(LiveSample::from_robot(
                    sample,
                    wiring,
                    &flange_from_tool,
                    sensor_from_base.as_ref(),
                ));
            }
            let recording = runner.recording();
            let progress = (recording.steps.len(), recording.finished_steps());
            if progress != last_progress {
                last_progress = progress;
                let steps = progress_of(runner.plan(), recording);
                let _ = events.send(Event::Samples(std::mem::take(&mut buffer)));
                let _ = events.send(Event::Progress(steps));
            }
            if buffer.len() >= 2000 || last_flush.elapsed() > Duration::from_millis(15) {
                last_flush = Instant::now();
                let blocked = buffer.last().map(|s| s.blocked);
                let _ = events.send(Event::Samples(std::mem::take(&mut buffer)));
                // The pose too (the samples carry only a point): the sensor drawing's pin.
                if let (Some((time_s, status)), Some(blocked)) = (last_status, blocked) {
                    let _ = events.send(Event::Beams {
                        time_s,
                        blocked,
                        status,
                    });
                }
                repaint();
            }
        });
        let _ = events.send(Event::Samples(buffer));
        let _ = events.send(Event::Progress(progress_of(
            runner.plan(),
            runner.recording(),
        )));
        (result.map_err(|e| e.to_string()), runner.into_recording())
    }

    fn source(&self) -> String {
        self.cell
            .as_ref()
            .map_or_else(String::new, CellLink::source)
    }
}

fn progress_of<P: Plan>(plan: &P, recording: &crate::procedure::Recording) -> Vec<StepProgress> {
    recording
        .steps
        .iter()
        .map(|s| StepProgress {
            purpose: s.step.purpose.clone(),
            sent_s: s.sent_s,
            over_s: s.over_s,
            circle: matches!(s.step.motion, Motion::Circle(_)),
            point: plan.point_of(s.step.tag),
        })
        .collect()
}

fn blocked(wiring: SensorWiring, sample: &Sample) -> [bool; 2] {
    [
        wiring.is_blocked(sample.inputs, Beam::X),
        wiring.is_blocked(sample.inputs, Beam::Y),
    ]
}

fn apply_receiver_faults(link: &mut SimLink, faults: InjectedFaults) {
    link.set_dirty_lens(Beam::X, faults.dirty_lens[0]);
    link.set_dirty_lens(Beam::Y, faults.dirty_lens[1]);
    let turn = faults.y_beam_turned_deg;
    link.set_misalignment(
        Beam::Y,
        (turn != 0.0).then_some(crate::sim::Misalignment {
            in_plane_deg: turn,
            out_of_plane_deg: 0.0,
        }),
    );
}

fn build_virtual_cell(
    scenario: &str,
    seed: u64,
    speed_factor: Option<f64>,
    faults: InjectedFaults,
) -> Result<VirtualCellLink, String> {
    let scenario = Scenario::load(scenario).map_err(|e| e.to_string())?;
    let pacing = match speed_factor {
        Some(speed_factor) => Pacing::RealTime { speed_factor },
        None => Pacing::FastForward { chunk_s: 0.01 },
    };
    let mut link = SimLink::new(&scenario, seed)
        .and_then(|link| link.with_pacing(pacing))
        .map_err(|e| e.to_string())?;
    // The reference is measured with a good tool; the fault comes with the calibration.
    link.set_tool_fault(None);
    link.mount(Mounted::Tool);
    apply_receiver_faults(&mut link, faults);
    Ok(VirtualCellLink {
        link,
        technician: Technician::new(seed),
        scenario,
    })
}
