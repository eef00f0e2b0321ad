//! The worker thread: owns the robot link, runs one procedure at a time and reports back.
//!
//! The app talks to it with [`Command`]s and hears from it through [`Event`]s (the app's
//! vocabulary, beside the model), both over channels. Stop is a latch ([`StopLatch`]): a
//! command that moves the robot is a Start and takes the latch as it is then; any STOP after
//! it stops that run, running or still queued, and no later command lowers it. One run at a
//! time: a Start handed over while another run is still going is refused without moving.
//! While idle the worker keeps reading the link so the beam indicators stay live and a lost
//! link shows. The link is any robot link (`Box<dyn CellLink>`: the virtual cell or a UR
//! robot); what only the virtual cell can do (mount the pin, bend the tool, its truth, pull
//! the cable) is its [`Training`]; every procedure, the jog, Stop and a lost link work the
//! same on both.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender};
use std::time::{Duration, Instant};

use nalgebra::{Isometry3, Unit, Vector3};

use super::vocabulary::{Command, Event, RobotCommissioning, RobotStatus};
use super::{CellChoice, CellInfo, Identifiers, InjectedFaults, RobotInfo, RunKind, UrConnection};
use crate::files::trace::TraceFile;
use crate::geometry::Beam;
use crate::procedure::jog::JogEdge;
use crate::procedure::jog::{JogMove, jog_motion};
use crate::procedure::sensor_body::SensorBody;
use crate::procedure::{CalibrationPlan, RunStop, RunView, StopLatch};
use crate::robot::{
    LinkError, LinkState, Motion, MotionId, RobotLink, RobotMode, SafetyStatus, Sample,
};
use crate::series::{LiveSample, StepProgress};
use crate::signal::SensorWiring;
use crate::sim::technician::{self, Technician};
use crate::sim::training::{Training, TrainingCell};
use crate::sim::{Mounted, Pacing, Scenario, SimLink, ToolFault};
use crate::ur::{TcfPublication, UrLink};
use crate::workflow::job::{Commissioning, FirstMoveCheck, Job, Watch};
use crate::workflow::{NotRecorded, RunRecord, RunRecorder};

/// The worker thread is no longer there to take commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("the worker thread has stopped; restart the app")]
pub struct WorkerGone;

/// The app's handle on the worker thread.
pub struct Worker {
    commands: Sender<Queued>,
    events: Receiver<Event>,
    stop: StopLatch,
    /// A Start was handed over and its run has not ended yet.
    run_going: Arc<AtomicBool>,
    cut_link: Arc<AtomicBool>,
}

/// A command on its way to the worker thread; a Start carries how it was started.
struct Queued {
    command: Command,
    start: Option<Start>,
}

/// How a command that moves the robot was started.
struct Start {
    /// The Stop as this run sees it: raised by any STOP after the Start.
    stop: RunStop,
    /// Another run was still going when this Start was handed over: it is no Start of a new
    /// run and is refused.
    behind_a_run: bool,
}

impl Worker {
    /// Starts the worker thread; `repaint` is called whenever there is news to show.
    pub fn spawn(repaint: impl Fn() + Send + 'static) -> Self {
        let (commands, command_rx) = mpsc::channel();
        let (event_tx, events) = mpsc::channel();
        let stop = StopLatch::new();
        let run_going = Arc::new(AtomicBool::new(false));
        let cut_link = Arc::new(AtomicBool::new(false));
        let thread = WorkerThread {
            commands: command_rx,
            events: event_tx,
            stop: stop.clone(),
            run_going: run_going.clone(),
            in_run: false,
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
            run_going,
            cut_link,
        }
    }

    /// Hands a command to the worker. A command that moves the robot is a Start: a STOP
    /// raised after this call stops it, and it is refused if another run is still going.
    /// No command lowers a STOP. A worker that has died shows as a lost link.
    pub fn send(&self, command: Command) -> Result<(), WorkerGone> {
        let start = command.moves_the_robot().then(|| Start {
            stop: self.stop.start_run(),
            behind_a_run: self.run_going.swap(true, Ordering::SeqCst),
        });
        self.commands
            .send(Queued { command, start })
            .map_err(|_| WorkerGone)
    }

    /// The operator's Stop: the running procedure stops the robot at once, and every run
    /// started before it (one still queued too) stays stopped.
    pub fn raise_stop(&self) {
        self.stop.raise();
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

/// A link the worker can hold: any robot link, with what only its kind of cell can do.
trait CellLink: RobotLink + Send {
    /// The virtual cell's training controls; `None` on a robot.
    fn training(&mut self) -> Option<&mut dyn Training> {
        None
    }

    /// Publishes an accepted TCF to the robot's program: its publication number and the TCF
    /// as the robot reports it back.
    fn publish_tcf(&mut self, tcf: &Isometry3<f64>) -> Result<TcfPublication, String>;
}

impl CellLink for TrainingCell {
    fn training(&mut self) -> Option<&mut dyn Training> {
        Some(self)
    }

    fn publish_tcf(&mut self, tcf: &Isometry3<f64>) -> Result<TcfPublication, String> {
        let sequence = TrainingCell::publish_tcf(self, tcf);
        Ok(TcfPublication {
            sequence,
            read_back: Some(self.program_tcf),
        })
    }
}

impl CellLink for UrLink {
    fn publish_tcf(&mut self, tcf: &Isometry3<f64>) -> Result<TcfPublication, String> {
        UrLink::publish_tcf(self, tcf)
    }
}

/// The cell the worker owns: its link, and what the worker knows of it.
struct Cell {
    link: Box<dyn CellLink>,
    wiring: SensorWiring,
    /// The cell in words, for the traces ("robot 10.0.0.5", "virtual cell, scenario ...").
    source: String,
    /// The arm's model as the dashboard tells it, for the reach check (`None`: unknown, or
    /// the virtual cell).
    model: Option<String>,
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
    commands: Receiver<Queued>,
    events: Sender<Event>,
    stop: StopLatch,
    run_going: Arc<AtomicBool>,
    /// A run is being carried out and has not yet reported its end.
    in_run: bool,
    cut_link: Arc<AtomicBool>,
    repaint: Box<dyn Fn() + Send>,
    last_repaint: Instant,
    cell: Option<Cell>,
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
    cell: &'a mut Cell,
    cut: &'a AtomicBool,
}

impl Unpluggable<'_> {
    fn check(&mut self) {
        if self.cut.swap(false, Ordering::SeqCst)
            && let Some(training) = self.cell.link.training()
        {
            training.pull_cable();
        }
    }
}

impl RobotLink for Unpluggable<'_> {
    fn send(&mut self, motion: Motion) -> Result<MotionId, LinkError> {
        self.check();
        self.cell.link.send(motion)
    }
    fn stop(&mut self) -> Result<(), LinkError> {
        self.cell.link.stop()
    }
    fn poll(&mut self, out: &mut Vec<Sample>) -> Result<(), LinkError> {
        self.check();
        self.cell.link.poll(out)
    }
    fn link_state(&self) -> LinkState {
        self.cell.link.link_state()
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
        // A run's end frees the way for the next Start before the window hears of it.
        if self.in_run && event.ends_a_run() {
            self.end_run();
            // Where the run left the robot, before its end: the model judges the next Start
            // (a pin left turned, the first move) from that, never from a pose seen mid-run.
            self.idle_poll();
        }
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
        let wiring = cell.wiring;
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
                self.stop.raise();
                self.emit(Event::LinkLost(error.to_string()));
            }
        }
    }

    fn end_run(&mut self) {
        self.in_run = false;
        self.run_going.store(false, Ordering::SeqCst);
    }

    fn handle(&mut self, queued: Queued) {
        let Queued { command, start } = queued;
        let (Some(start), Some(kind)) = (start, command.run_kind()) else {
            return self.carry_out(command, None);
        };
        if start.behind_a_run {
            // The window starts nothing while a run goes: whatever sent this, it moves nothing,
            // and the run that is going keeps its own end.
            self.emit(Event::Log(format!(
                "refused: a {} was asked for while another run was still going; nothing moved",
                kind.describe()
            )));
            return;
        }
        self.in_run = true;
        if start.stop.is_raised() {
            self.emit(Event::Failed {
                kind,
                message: "stopped by the operator before it started; nothing moved".into(),
            });
        } else {
            self.carry_out(command, Some(start.stop));
        }
        if self.in_run {
            self.end_run();
        }
    }

    /// Carries out a command. `stop` is its Start's view of the Stop: a command that moves
    /// always has one ([`Worker::send`]); the others do not look at it.
    fn carry_out(&mut self, command: Command, stop: Option<RunStop>) {
        let stop = stop.unwrap_or_else(|| self.stop.start_run());
        match command {
            Command::Connect { choice, faults } => self.connect(choice, faults),
            Command::ConnectUr(connection) => self.connect_ur(*connection),
            Command::SetFaults(faults) => {
                if let Some(training) = self.training() {
                    training.set_cell_faults(
                        faults.dirty_lens,
                        faults.y_beam_turned_deg,
                        faults.safety,
                    );
                }
            }
            Command::Commission {
                robot,
                housing,
                ids,
            } => self.commission(robot.map(|r| *r), &housing, &ids, &stop),
            Command::PublishTcf(tcf) => self.publish_tcf(tcf),
            Command::MountPin => {
                if let Some(training) = self.training() {
                    training.mount(Mounted::Pin);
                }
            }
            Command::Jog { delta_mm } => self.jog(JogMove::By(delta_mm.into()), &stop),
            Command::TurnPin { pin_direction } => {
                self.jog(JogMove::PinAlong(pin_direction.into()), &stop)
            }
            Command::Calibrate {
                plan,
                tool_fault,
                ids,
            } => self.calibrate(*plan, tool_fault, &ids, &stop),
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
        let (arm, model, polyscope_version, robot_mode, safety_mode) = match link.dashboard() {
            Some(d) => {
                let ask = |r: Result<String, crate::ur::dashboard::DashboardError>| {
                    r.unwrap_or_else(|e| format!("unknown ({e})"))
                };
                // Each query as this PolyScope version has it (`get robot model` from 3.12 /
                // 5.6, `safetystatus` from 5.4, `safetymode` before).
                use crate::ur::dashboard::Command;
                match d.polyscope_version() {
                    Ok(software) => {
                        let asked = Command::GetRobotModel
                            .available_in(&software)
                            .then(|| d.robot_model());
                        let arm = asked.as_ref().and_then(|r| r.as_ref().ok().cloned());
                        let model = match asked {
                            Some(answer) => ask(answer),
                            None => {
                                "unknown (PolyScope before 3.12 / 5.6 does not tell)".to_owned()
                            }
                        };
                        let mode = ask(d.robot_mode().map(|m| m.to_string()));
                        let safety = ask(d.safety_for(&software).map(|s| s.to_string()));
                        (arm, model, software.text, mode, safety)
                    }
                    Err(e) => {
                        let version = format!("unknown ({e})");
                        let mode = ask(d.robot_mode().map(|m| m.to_string()));
                        let safety = ask(d.safety_mode().map(|s| s.to_string()));
                        (None, version.clone(), version, mode, safety)
                    }
                }
            }
            None => {
                let none = || "unknown (no dashboard)".to_string();
                (None, none(), none(), none(), none())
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
        self.cell = Some(Cell {
            link: Box::new(link),
            wiring: connection.wiring,
            source: format!("robot {host}"),
            model: arm,
        });
        self.emit(Event::Connected(Box::new(info)));
    }

    fn publish_tcf(&mut self, tcf: Isometry3<f64>) {
        let outcome = match &mut self.cell {
            Some(cell) => cell.link.publish_tcf(&tcf).map(|p| Event::TcfPublished {
                sequence: p.sequence,
                tcf: p.read_back.unwrap_or(tcf),
                read_back: p.read_back.is_some(),
            }),
            None => Err("no robot is connected; connect first (screen 1)".into()),
        };
        match outcome {
            Ok(event) => self.emit(event),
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
                        taught_tcf: cell.program_tcf,
                        half_width_mm: technician::half_width_guess(&cell.scenario),
                        robot: None,
                        pin: technician::pin_geometry(&cell.scenario),
                        sensor_body: Default::default(),
                        targets: Some(Technician::intended_points(&truth)),
                        truth: Some(truth),
                    };
                    self.cell = Some(Cell {
                        wiring: cell.link.wiring(),
                        source: format!("virtual cell, scenario {}", cell.scenario.name),
                        model: None,
                        link: Box::new(cell),
                    });
                    self.emit(Event::Connected(Box::new(info)));
                }
                Err(why) => self.emit(Event::ConnectFailed(why)),
            },
        }
    }

    fn jog(&mut self, motion: JogMove, stop: &RunStop) {
        let mut edges = Vec::new();
        let mut flange = [0.0; 3];
        self.rate.restart();
        let outcome = self.jog_inner(motion, stop, &mut edges, &mut flange);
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
        stop: &RunStop,
        edges: &mut Vec<JogEdge>,
        flange: &mut [f64; 3],
    ) -> Result<(), String> {
        let Some(cell) = self.cell.as_mut() else {
            return Err("no cell is connected; connect first (screen 1)".into());
        };
        let wiring = cell.wiring;
        let mut link = Unpluggable {
            cell,
            cut: &self.cut_link,
        };
        let last = fresh_sample(&mut link)?;
        let mut samples = Vec::new();
        let id = link
            .send(jog_motion(&last.base_from_flange, motion))
            .map_err(|e| e.to_string())?;
        // The way a step moves the flange, for telling a pass through a beam from one that
        // went in and came back out (a turn moves no pass).
        let moving = match motion {
            JogMove::By(delta) => Unit::try_new(delta, 1e-9),
            JogMove::PinAlong(_) => None,
        };
        let mut previous = blocked(wiring, &last);
        let mut previous_at = last.base_from_flange.translation.vector;
        let mut stop_sent = false;
        // The jog ends once two samples show the motion over and the flange still: the last
        // live sample then shows the robot at rest, not the first sample of its rest.
        let mut samples_at_rest = 0usize;
        let started = Instant::now();
        loop {
            if stop.is_raised() && !stop_sent {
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
                            flange: edge_at.into(),
                            moving,
                            pin: Unit::new_normalize(
                                sample.base_from_flange.rotation * Vector3::z(),
                            ),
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

    fn commission(
        &mut self,
        robot: Option<RobotCommissioning>,
        housing: &SensorBody,
        ids: &Identifiers,
        stop: &RunStop,
    ) {
        let kind = RunKind::Commissioning;
        let Some(cell) = &mut self.cell else {
            self.emit(Event::Failed {
                kind,
                message: "no cell is connected; connect first (screen 1)".into(),
            });
            return;
        };
        let wiring = cell.wiring;
        let model = cell.model.clone();
        let request = match (cell.link.training(), robot) {
            (Some(training), None) => {
                // The simulated technician mounts the pin and jogs it near A, B, C, D.
                training.mount(Mounted::Pin);
                let (stations, pin) = training.jog_stations();
                Commissioning {
                    stations,
                    pin,
                    wiring,
                    housing: *housing,
                    first_move: None,
                }
            }
            (None, Some(robot)) => Commissioning {
                stations: robot.stations,
                pin: robot.pin,
                wiring,
                housing: *housing,
                first_move: Some(FirstMoveCheck {
                    model,
                    shown: Some(robot.first_move),
                }),
            },
            _ => {
                self.fail(
                    kind,
                    "the cell changed since the run was asked for; connect again (screen 1)".into(),
                );
                return;
            }
        };
        let mut watch = self.live_watch(wiring, Isometry3::identity(), None);
        let Some((run, records)) =
            self.run_job(stop, ids, &mut watch, |job| job.commission(&request))
        else {
            return self.fail(
                kind,
                "no cell is connected; connect first (screen 1)".into(),
            );
        };
        if let Some(training) = self.training() {
            training.mount(Mounted::Tool);
        }
        self.report_run(run.trace, records);
        match run.result {
            Ok(result) => self.emit(Event::Commissioned(Box::new(result))),
            Err(error) => self.fail(kind, error.to_string()),
        }
    }

    fn calibrate(
        &mut self,
        plan: CalibrationPlan,
        tool_fault: Option<ToolFault>,
        ids: &Identifiers,
        stop: &RunStop,
    ) {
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
        let truth = cell.link.training().map(|training| {
            training.mount(Mounted::Tool);
            training.set_tool_fault(tool_fault);
            training.ground_truth().flange_from_tool
        });
        let sensor_from_base = plan.frame.base_from_sensor.inverse();
        let mut watch = self.live_watch(
            plan.wiring,
            plan.guess.flange_from_tool,
            Some(sensor_from_base),
        );
        let Some((run, records)) = self.run_job(stop, ids, &mut watch, |job| job.calibrate(plan))
        else {
            return self.fail(
                kind,
                "no cell is connected; connect first (screen 1)".into(),
            );
        };
        self.report_run(run.trace, records);
        match run.result {
            Ok(result) => self.emit(Event::Calibrated {
                result: Box::new(result),
                truth,
            }),
            Err(error) => self.fail(kind, error.to_string()),
        }
    }

    /// The live plots and progress of a run, fed to the window as it goes.
    fn live_watch(
        &mut self,
        wiring: SensorWiring,
        flange_from_tool: Isometry3<f64>,
        sensor_from_base: Option<Isometry3<f64>>,
    ) -> LiveWatch {
        self.rate.restart();
        LiveWatch {
            events: self.events.clone(),
            wiring,
            flange_from_tool,
            sensor_from_base,
            rate: std::mem::take(&mut self.rate),
            buffer: Vec::new(),
            last_progress: (usize::MAX, usize::MAX),
            last_flush: Instant::now(),
            last_status: None,
        }
    }

    /// Runs one run of the job on the link, `watch` showing it; its outcome and the records
    /// it made for the history.
    fn run_job<T>(
        &mut self,
        stop: &RunStop,
        ids: &Identifiers,
        watch: &mut LiveWatch,
        run: impl FnOnce(&mut Job<'_>) -> T,
    ) -> Option<(T, Vec<RunRecord>)> {
        let source = self.source();
        let cell = self.cell.as_mut()?;
        let mut link = Unpluggable {
            cell,
            cut: &self.cut_link,
        };
        let mut records = Kept::default();
        let mut shown = Shown {
            watch: &mut *watch,
            repaint: &self.repaint,
        };
        let outcome = run(&mut Job {
            link: &mut link,
            stop: Some(stop),
            watch: &mut shown,
            recorder: &mut records,
            ids,
            source: &source,
        });
        self.rate = std::mem::take(&mut watch.rate);
        Some((outcome, records.0))
    }

    /// The run's trace, then what it asks the history to keep (the model pairs each record
    /// with the trace it just received).
    fn report_run(&mut self, trace: Option<TraceFile>, records: Vec<RunRecord>) {
        if let Some(trace) = trace {
            self.emit(Event::Trace(Box::new(trace)));
        }
        for record in records {
            self.emit(Event::Record(Box::new(record)));
        }
    }

    fn fail(&mut self, kind: RunKind, message: String) {
        // A lost link is reported first, so the run's failure is the last word.
        let lost = self
            .cell
            .as_ref()
            .and_then(|cell| match cell.link.link_state() {
                LinkState::Lost { reason } => Some(reason),
                LinkState::Connected => None,
            });
        if let Some(reason) = lost {
            self.cell = None;
            self.stop.raise();
            self.emit(Event::LinkLost(reason));
        }
        self.emit(Event::Failed { kind, message });
    }

    /// The virtual cell's training controls, when that is the cell.
    fn training(&mut self) -> Option<&mut dyn Training> {
        self.cell.as_mut()?.link.training()
    }

    fn source(&self) -> String {
        self.cell
            .as_ref()
            .map_or_else(String::new, |cell| cell.source.clone())
    }
}

fn progress_of(run: &dyn RunView) -> Vec<StepProgress> {
    run.recording()
        .steps
        .iter()
        .map(|s| StepProgress {
            purpose: s.step.purpose.clone(),
            sent_s: s.sent_s,
            over_s: s.over_s,
            circle: matches!(s.step.motion, Motion::Circle(_)),
            point: run.point_of(s.step.tag),
        })
        .collect()
}

/// What the window is shown of a run as it goes: the live samples, the progress list, the
/// robot's pose and rate, handed over every 15 ms and at each new step.
struct LiveWatch {
    events: Sender<Event>,
    wiring: SensorWiring,
    flange_from_tool: Isometry3<f64>,
    sensor_from_base: Option<Isometry3<f64>>,
    rate: RateMeter,
    buffer: Vec<LiveSample>,
    last_progress: (usize, usize),
    last_flush: Instant,
    last_status: Option<(f64, RobotStatus)>,
}

impl LiveWatch {
    /// Takes in a batch of samples; true when the window should be woken.
    fn samples(&mut self, run: &dyn RunView, samples: &[Sample]) -> bool {
        let rate_hz = self.rate.add(samples);
        if let Some(last) = samples.last() {
            self.last_status = Some((last.time_s, RobotStatus::of(last, rate_hz)));
        }
        for sample in samples {
            self.buffer.push(LiveSample::from_robot(
                sample,
                self.wiring,
                &self.flange_from_tool,
                self.sensor_from_base.as_ref(),
            ));
        }
        let recording = run.recording();
        let progress = (recording.steps.len(), recording.finished_steps());
        if progress != self.last_progress {
            self.last_progress = progress;
            let _ = self
                .events
                .send(Event::Samples(std::mem::take(&mut self.buffer)));
            let _ = self.events.send(Event::Progress(progress_of(run)));
        }
        if self.buffer.len() >= 2000 || self.last_flush.elapsed() > LIVE_REFRESH {
            self.last_flush = Instant::now();
            let blocked = self.buffer.last().map(|s| s.blocked);
            let _ = self
                .events
                .send(Event::Samples(std::mem::take(&mut self.buffer)));
            // The pose too (the samples carry only a point): the sensor drawing's pin.
            if let (Some((time_s, status)), Some(blocked)) = (self.last_status, blocked) {
                let _ = self.events.send(Event::Beams {
                    time_s,
                    blocked,
                    status,
                });
            }
            return true;
        }
        false
    }

    /// The run's last samples and its final progress.
    fn finished(&mut self, run: &dyn RunView) {
        let _ = self
            .events
            .send(Event::Samples(std::mem::take(&mut self.buffer)));
        let _ = self.events.send(Event::Progress(progress_of(run)));
    }
}

/// The live watch with the window's wake-up call.
struct Shown<'a> {
    watch: &'a mut LiveWatch,
    repaint: &'a (dyn Fn() + Send),
}

impl Watch for Shown<'_> {
    fn samples(&mut self, run: &dyn RunView, samples: &[Sample]) {
        if self.watch.samples(run, samples) {
            (self.repaint)();
        }
    }

    fn finished(&mut self, run: &dyn RunView) {
        self.watch.finished(run);
    }

    fn note(&mut self, line: &str) {
        let _ = self.watch.events.send(Event::Log(line.to_owned()));
    }
}

/// The records a run asks the history to keep, handed to the window after its trace.
#[derive(Default)]
struct Kept(Vec<RunRecord>);

impl RunRecorder for Kept {
    fn record(&mut self, run: &RunRecord, _trace: Option<&TraceFile>) -> Result<(), NotRecorded> {
        self.0.push(run.clone());
        Ok(())
    }
}

fn blocked(wiring: SensorWiring, sample: &Sample) -> [bool; 2] {
    [
        wiring.is_blocked(sample.inputs, Beam::X),
        wiring.is_blocked(sample.inputs, Beam::Y),
    ]
}

fn build_virtual_cell(
    scenario: &str,
    seed: u64,
    speed_factor: Option<f64>,
    faults: InjectedFaults,
) -> Result<TrainingCell, String> {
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
    let mut cell = TrainingCell {
        program_tcf: technician::taught_tcf(&link),
        publications: 0,
        link,
        technician: Technician::new(seed),
        scenario,
    };
    cell.set_cell_faults(faults.dirty_lens, faults.y_beam_turned_deg, faults.safety);
    Ok(cell)
}
