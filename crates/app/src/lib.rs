//! The commissioning app below its window: the [`Model`] (screens, session data, live
//! buffers) and the [`Worker`] thread that owns the robot link.
//!
//! Views read the model and hand it [`Intent`]s; the model answers with [`Effect`]s for the
//! shell to carry out (send a command to the worker, set the Stop flag, open a dialog). The
//! worker's [`Event`]s come back through [`Model::on_event`], what the shell did (a file
//! written, a trace read, the history loaded) as [`ShellEvent`]s through
//! [`Model::on_shell_event`]; each comes with the time it happened, read by the shell, so the
//! model reads no clock. The model is one sub-state per screen, each in its file with its
//! reducers (`cell`, `commissioning` for screens 2 and 3, `calibrate` for 4 and 5,
//! `troubleshoot`, `history`), beside the messages (`messages`) and what spans screens (the
//! run, its live buffers, the questions waiting for an answer), kept here. The model knows no
//! egui, no threads and opens no files, so every transition is a plain test; the worker
//! (`worker`) is the one part here with a thread, the executor (`executor`) the one that reads
//! and writes files.
#![forbid(unsafe_code)]

use tcfcal_core::{geometry, procedure, robot, signal};
use tcfcal_job::{files, series, workflow};
use tcfcal_sim as sim;
use tcfcal_ur as ur;

pub mod calibrate;
pub mod cell;
pub mod commissioning;
pub mod executor;
pub mod history;
mod intents;
pub mod messages;
mod outcomes;
mod screen;
pub mod sensor_view;
pub mod session;
pub mod troubleshoot;
mod vocabulary;
pub mod worker;

use nalgebra::Isometry3;

use crate::geometry::{JogPoint, TcfDeviation};
use crate::procedure::{CalibrationKind, CalibrationPlan, ToolGuess};
use crate::robot::Motion;
use crate::signal::SensorWiring;
use crate::sim::{GroundTruth, ToolFault};

pub use crate::procedure::jog::{JogEdge, ManualCapture, ManualPass};
pub use crate::series::{LiveSample, StepProgress};
pub use crate::workflow::ur_setup::{UrConnection, UrSetup};
pub use crate::workflow::{
    CellChoice, Commissioned, CommissionedError, FrameDifference, Identifiers, InjectedFaults,
    MeasuredFor, ReferenceTool,
};
pub use calibrate::{CalibrateScreen, Finished};
pub use cell::CellScreen;
pub use commissioning::CommissioningScreen;
pub use history::{HistoryRow, HistoryScreen, Record};
pub use messages::Messages;
pub use outcomes::{ShellEvent, WrittenFile};
pub use screen::Screen;
pub use troubleshoot::{OpenedTrace, TroubleshootScreen};
pub use vocabulary::{Command, Event, RobotCommissioning, RobotStatus};
pub use worker::{Worker, WorkerGone};

/// What is known about the connected cell.
#[derive(Debug, Clone, PartialEq)]
pub struct CellInfo {
    /// What the worker connected to, in words.
    pub description: String,
    pub wiring: SensorWiring,
    /// The TCF the robot program was taught with (the starting guess).
    pub taught_tcf: Isometry3<f64>,
    /// The tool's half-width from its drawing plus half the beam, mm.
    pub half_width_mm: f64,
    /// The truth about a virtual cell, for the training view.
    pub truth: Option<GroundTruth>,
    /// What the UR controller said about itself (`None`: the virtual cell).
    pub robot: Option<RobotInfo>,
    /// The pin the commissioning and the manual jog use.
    pub pin: crate::procedure::PinGeometry,
    /// The sensor's housing, which the pin must clear (turned by hand, or in the sweep).
    pub sensor_body: crate::procedure::sensor_body::SensorBody,
    /// Where the points A to D are meant to be before commissioning measures them, base
    /// frame (the virtual cell's technician knows; on a robot the jog stations tell).
    pub targets: Option<[nalgebra::Point3<f64>; 4]>,
}

/// What a UR controller reports at connect.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotInfo {
    pub host: String,
    /// The dashboard's `get robot model` (UR10, UR5e, ...).
    pub model: String,
    /// PolyScope's version (dashboard), e.g. `URSoftware 5.11.1.108318`.
    pub polyscope_version: String,
    /// The controller's version over RTDE, e.g. `5.11.1.108318`.
    pub controller_version: String,
    /// The RTDE data rate, Hz.
    pub frequency_hz: f64,
    /// The dashboard's robot mode and safety status at connect, as UR words them.
    pub robot_mode: String,
    pub safety_mode: String,
    /// Whether the controller's robot messages (why a script is refused or stops) are read,
    /// in words (`UrLink::robot_messages`).
    pub robot_messages: String,
    /// What the technician should know about the connection (a closed primary port: script
    /// errors cannot be reported, and what to open), logged at connect.
    pub warning: Option<String>,
}

/// A run that waits for the technician to change the tool by hand (a real robot only; the
/// virtual cell's simulated technician does it itself).
#[derive(Debug, Clone, PartialEq)]
pub struct ToolChange {
    /// What to do, in the technician's words.
    pub ask: String,
    pub kind: RunKind,
    pub command: Command,
}

/// The technician's answer when the sensor frame or the reference belongs to another cell,
/// sensor or tool than screen 1 says now.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KeepOrDrop {
    /// The same sensor and tool, renamed (or the same cell reached another way): keep them
    /// for the names and cell of now.
    Keep,
    /// Another cell, sensor or tool: forget what does not belong here.
    Drop,
    /// Decide later: nothing changes, nothing starts.
    Cancel,
}

/// The question asked before a run that would use a frame or reference measured for
/// another cell, sensor or tool (or at connecting to another cell).
#[derive(Debug, Clone, PartialEq)]
pub struct MeasuredElsewhere {
    /// What was measured for what, and what differs now.
    pub question: String,
    /// The calibration that asked, started once the answer is Keep.
    pub then: Option<CalibrationKind>,
}

/// A new sensor frame that differs from the one in use beyond what one sensor commissioned
/// twice would, waiting for the technician's keep or replace.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameChange {
    pub new: Commissioned,
    /// How it was measured: "automatic sweep", "captured by hand".
    pub how: &'static str,
    pub difference: FrameDifference,
    /// The new commissioning's history row, recorded with the answer.
    pub record: Box<Record>,
}

/// The technician's answer to a new sensor frame that differs from the one in use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameChoice {
    /// Keep the frame in use (and the reference measured in it); the new one is not used.
    KeepInUse,
    /// Use the new frame: the sensor was moved or re-aligned; the reference and the results
    /// measured in the old one are dropped.
    Replace,
}

/// Where the technician turns the pin for a manual pass.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PinAttitude {
    /// Tip down.
    Vertical,
    /// Horizontal along base +x (across a beam that runs along y).
    AlongX,
    /// Horizontal along base +y (across a beam that runs along x).
    AlongY,
}

impl PinAttitude {
    pub fn direction(self) -> [f64; 3] {
        match self {
            PinAttitude::Vertical => [0.0, 0.0, -1.0],
            PinAttitude::AlongX => [1.0, 0.0, 0.0],
            PinAttitude::AlongY => [0.0, 1.0, 0.0],
        }
    }
}

/// A TCF published to the robot's program (Apply), as the robot reported it back.
#[derive(Debug, Clone, PartialEq)]
pub struct Publication {
    pub tcf: Isometry3<f64>,
    /// The publication number (`IN_TCF_SEQ` on a UR robot).
    pub sequence: i32,
    /// Whether `tcf` is what the controller reported back from its registers (else what was
    /// written: the controller does not report its input registers).
    pub read_back: bool,
    /// The cell it went to ([`Model::site`]).
    pub site: String,
}

/// Where the TCF the robot's program uses comes from, as far as tcfcal knows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TcfSource {
    /// The taught TCF tcfcal was given (screen 1; the virtual cell's own).
    Taught,
    /// The last TCF tcfcal published (Apply).
    Published { sequence: i32 },
}

/// The TCF the robot's program uses, as far as tcfcal knows: what every verdict judges
/// against. While tcfcal's own script runs, the robot reports tcfcal's TCP, not the
/// program's; so this is the taught TCF, or the last one published (Apply) and read back.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotTcf {
    pub pose: Isometry3<f64>,
    pub source: TcfSource,
}

impl RobotTcf {
    /// "the taught TCF" / "publication 3 (read back from the robot's registers)".
    pub fn describe(&self) -> String {
        match self.source {
            TcfSource::Taught => "the taught TCF".to_string(),
            TcfSource::Published { sequence } => {
                format!("the TCF published to it (publication {sequence})")
            }
        }
    }
}

/// Whether two TCFs are the same to the registers' resolution (1 µm, 1 µrad).
pub fn same_tcf(a: &Isometry3<f64>, b: &Isometry3<f64>) -> bool {
    let d = TcfDeviation::between(a, b);
    d.position_mm <= 0.002 && d.axis_deg <= 1e-4
}

/// What a run does.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RunKind {
    /// A jog step by hand (commissioning screen, manual mode).
    Jog,
    Commissioning,
    Calibration(CalibrationKind),
}

impl RunKind {
    pub fn describe(self) -> &'static str {
        match self {
            RunKind::Jog => "jog",
            RunKind::Commissioning => "sensor commissioning",
            RunKind::Calibration(CalibrationKind::Reference) => "reference calibration",
            RunKind::Calibration(CalibrationKind::Full) => "calibration",
            RunKind::Calibration(CalibrationKind::Check) => "check",
        }
    }
}

/// The samples of the current (or last) run, for the live plots.
#[derive(Debug, Clone, Default)]
pub struct LiveBuffers {
    /// The run the samples belong to (`None`: no run yet), so that a screen shows only its
    /// own runs' signals.
    pub run: Option<RunKind>,
    pub samples: Vec<LiveSample>,
    pub steps: Vec<StepProgress>,
    /// Counts the runs: the plots' views (zoomed or panned by the technician) last one run,
    /// and the next run's plots fit their data again.
    pub run_number: u64,
}

impl LiveBuffers {
    /// Samples per second over the buffer, if there are enough.
    pub fn sample_rate_hz(&self) -> Option<f64> {
        let (first, last) = (self.samples.first()?, self.samples.last()?);
        let span = last.time_s - first.time_s;
        (span > 0.0).then(|| (self.samples.len() - 1) as f64 / span)
    }
}

/// The state of the run in progress, if any.
#[derive(Debug, Clone, PartialEq)]
pub enum RunState {
    Idle,
    Connecting,
    Running { kind: RunKind, stop_requested: bool },
}

/// What the user asks for.
#[derive(Debug, Clone, PartialEq)]
pub enum Intent {
    Navigate(Screen),
    ChooseCell(CellChoice),
    /// The technician renamed the cell, sensor or tool.
    SetIdentifiers(Identifiers),
    Connect,
    StartCommissioning,
    StartReference,
    SetCalibrationKind(CalibrationKind),
    SetToolFault(Option<ToolFault>),
    SetDirtyLens([bool; 2]),
    /// Manual mode: move the flange by one step along a base axis (0 x, 1 y, 2 z), sign ±1.
    Jog {
        axis: usize,
        positive: bool,
    },
    SetJogStep(f64),
    ClearJogEdges,
    /// Manual commissioning from the start: forget the captured passes; the virtual cell's
    /// technician mounts the pin (on a robot the technician does).
    StartManualCapture,
    /// Manual commissioning: capture this pass of this point next.
    SelectManualPass {
        point: JogPoint,
        pass: ManualPass,
    },
    /// Take the jog edges since the pass was chosen as its sweep.
    CaptureManualPass,
    /// Forget a point's passes to capture them again.
    RedoManualPoint(JogPoint),
    /// Turn the pin about the flange (for the vertical passes and back).
    TurnPin(PinAttitude),
    /// Turn the virtual cell's Y beam in the beam plane by this many degrees.
    SetBeamTurn(f64),
    /// Put the virtual cell's safety system in this state (the trainer's fault panel).
    SetSafety(crate::robot::SafetyStatus),
    /// Training: pull the virtual cell's cable; the link is lost at its next use.
    PullCable,
    StartCalibration,
    Stop,
    AcceptResult,
    /// Accept the result and publish it to the robot's program (UR: `docs/ur-setup.md`).
    ApplyToRobot,
    /// UR form: the robot's current flange pose becomes jog station 0..3 (A..D).
    TeachStation(usize),
    /// UR form: read the jog stations from a file.
    LoadStations,
    /// The technician has changed the tool as asked: start the waiting run.
    ConfirmToolChange,
    CancelToolChange,
    /// The answer to "the sensor frame or the reference was measured for another cell,
    /// sensor or tool".
    AnswerMeasuredElsewhere(KeepOrDrop),
    /// The answer to "the new sensor frame differs from the one in use".
    AnswerFrameChange(FrameChoice),
    /// Run on a sensor frame whose perpendicularity check said RE-MOUNT (recorded).
    OverrideRemount,
    SetTraining(bool),
    SetObliqueCorrection(bool),
    DismissError,
    SaveSession,
    OpenSession,
    OpenTrace,
    /// Troubleshoot: back from an opened trace to the last run.
    CloseOpenedTrace,
    ExportResult,
    /// Re-run both estimators on the last run's trace.
    AnalyseLastRun,
    SaveLastTrace,
    /// Read the history again (History screen).
    RefreshHistory,
    /// Show this tool's table and drift plot.
    PickHistoryTool(String),
    /// Open the trace of the History screen's row with this index in the troubleshoot screen.
    OpenHistoryTrace(usize),
    /// Write the commissioning report (PDF) of the current session and the last run.
    MakeReport,
}

/// Why a calibration cannot be planned yet, with the screen that fixes it.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PlanError {
    #[error("connect to a cell first (screen 1)")]
    NotConnected,
    #[error("commission the sensor first (screen 2)")]
    NotCommissioned,
    /// The perpendicularity check said RE-MOUNT (its advice): the frame is not fit to measure
    /// in.
    #[error(
        "the sensor failed the perpendicularity check (RE-MOUNT): {0}. Runs that measure in its frame wait until the sensor is commissioned again (screen 2), or until you override the verdict on screen 3 (recorded in the history)"
    )]
    Remount(String),
    #[error("calibrate the reference tool first (screen 4)")]
    NoReference,
}

/// What the shell must do for the model.
#[derive(Debug, Clone, PartialEq)]
#[must_use = "an effect is what the shell must carry out"]
pub enum Effect {
    /// Hand a command to the worker thread.
    Worker(Command),
    /// Raise the Stop flag the running procedure watches.
    RaiseStop,
    /// Training: cut the virtual cell's link, as a pulled cable would.
    PullCable,
    /// Ask where to save the session, then save it.
    SaveSessionDialog,
    /// Ask which session to open, then open it.
    OpenSessionDialog,
    /// Ask which trace to analyse.
    OpenTraceDialog,
    /// Ask where to write the last result (JSON report).
    ExportResultDialog,
    /// Ask where to write the last run's trace.
    SaveTraceDialog,
    /// Ask which jog-stations file to load into the UR form.
    OpenStationsDialog,
    /// Record a finished run in the history (the shell reports a failed write as an error).
    Record(Box<Record>),
    /// Read the history for the History screen.
    LoadHistory,
    /// Open this trace and analyse it (troubleshoot screen).
    OpenTraceFile(std::path::PathBuf),
    /// Ask where to write the commissioning report (PDF), then write it.
    ReportDialog,
}

/// The app's whole state.
#[derive(Debug, Clone)]
pub struct Model {
    /// The screen shown.
    pub screen: Screen,
    /// Screen 1: the cell chosen, the names, the faults, the connected cell.
    pub cell: CellScreen,
    /// The samples and steps of the current (or last) run, for the live plots.
    pub live: LiveBuffers,
    /// The run in progress, if any.
    pub run: RunState,
    /// Training mode: the virtual cell's ground truth is shown.
    pub training: bool,
    /// The error, the notice of the last file written, the log.
    pub messages: Messages,
    /// Whether something changed since the session was last saved or opened.
    pub unsaved: bool,
    /// A run waiting for the technician's tool change ("Continue").
    pub tool_change: Option<ToolChange>,
    /// Waiting for keep-or-drop: the frame or reference belongs to another cell, sensor or tool.
    pub measured_elsewhere: Option<MeasuredElsewhere>,
    /// Waiting for keep-or-replace: a new commissioning differs from the frame in use.
    pub frame_change: Option<FrameChange>,
    /// The History screen: the recorded runs per tool.
    pub history: HistoryScreen,
    /// Screens 2 and 3: the sensor frame, the manual jog and capture.
    pub commissioning: CommissioningScreen,
    /// Screens 4 and 5: the reference, the settings, the TCFs, the last result.
    pub calibrate: CalibrateScreen,
    /// Screen 6: the last run's trace, an opened one, their analysis.
    pub troubleshoot: TroubleshootScreen,
}

impl Default for Model {
    fn default() -> Self {
        Model::new()
    }
}

impl Model {
    pub fn new() -> Self {
        Model {
            screen: Screen::Cell,
            cell: CellScreen::default(),
            live: LiveBuffers::default(),
            run: RunState::Idle,
            training: false,
            messages: Messages::default(),
            unsaved: false,
            tool_change: None,
            measured_elsewhere: None,
            frame_change: None,
            history: HistoryScreen::default(),
            commissioning: CommissioningScreen::default(),
            calibrate: CalibrateScreen::default(),
            troubleshoot: TroubleshootScreen::default(),
        }
    }

    /// A new commissioning, with its history row (recorded now, or with the answer when it
    /// asks). Without a frame of this sensor in use it becomes the frame; one that agrees with
    /// the frame in use within their uncertainty replaces it and keeps the reference measured
    /// in it; one that differs more asks keep or replace first.
    fn offer_commissioned(
        &mut self,
        new: Commissioned,
        how: &'static str,
        record: Record,
    ) -> Vec<Effect> {
        let now = self.measured_now();
        let in_use = self
            .commissioning
            .sensor
            .as_ref()
            .filter(|old| old.measured_for.sensor_changes(&now).is_empty());
        let Some(old) = in_use else {
            self.set_commissioned(new, how);
            return vec![Effect::Record(Box::new(record))];
        };
        let difference = new.difference_from(old);
        if difference.beyond_uncertainty() {
            self.log_line(format!(
                "the new sensor frame ({how}) differs from the one in use: {}; asking whether to replace it",
                difference.describe()
            ));
            self.frame_change = Some(FrameChange {
                new,
                how,
                difference,
                record: Box::new(record),
            });
            return Vec::new();
        }
        self.log_line(format!(
            "the new sensor frame ({how}) agrees with the one in use: {}; the reference measured in it stays",
            difference.describe()
        ));
        self.log_commissioned(&new, how);
        self.commissioning.sensor = Some(new);
        self.commissioning.remount_overridden = false;
        self.unsaved = true;
        vec![Effect::Record(Box::new(record))]
    }

    fn log_commissioned(&mut self, commissioned: &Commissioned, how: &str) {
        self.log_line(format!(
            "commissioned ({how}): ε = {:.3}°, skew {:.3} mm, {}",
            commissioned.perpendicularity.epsilon_deg,
            commissioned.perpendicularity.skew_mm,
            commissioned.perpendicularity.advice
        ));
    }

    /// A new sensor frame; it invalidates the reference and the results measured in the old
    /// one.
    fn set_commissioned(&mut self, commissioned: Commissioned, how: &str) {
        self.log_commissioned(&commissioned, how);
        self.commissioning.sensor = Some(commissioned);
        self.commissioning.remount_overridden = false;
        self.calibrate.forget_frame();
        self.unsaved = true;
    }

    /// The cell a measurement made now is for: the connected one (else the chosen one).
    pub fn site(&self) -> String {
        match (&self.cell.connected, &self.cell.connected_with) {
            (Some(_), Some(choice)) => choice.site(),
            _ => self.cell.choice.site(),
        }
    }

    /// What a measurement made now belongs to: screen 1's names and the connected cell.
    pub fn measured_now(&self) -> MeasuredFor {
        MeasuredFor::new(&self.cell.identifiers, &self.site())
    }

    /// The connection settings on screen 1 that differ from the connected cell's and wait
    /// for a Connect ("scenario", "speed", "address", ...); empty when not connected.
    pub fn settings_awaiting_connect(&self) -> Vec<&'static str> {
        match (&self.cell.connected, &self.cell.connected_with) {
            (Some(_), Some(connected)) => self.cell.choice.differs_from_connected(connected),
            _ => Vec::new(),
        }
    }

    /// What the commissioned frame and the reference a calibration of `kind` uses were
    /// measured for, where it differs from now, as the question to ask; `None` when they
    /// belong here.
    pub fn measured_elsewhere(&self, kind: CalibrationKind) -> Option<String> {
        let now = self.measured_now();
        let mut lines = Vec::new();
        if let Some(c) = &self.commissioning.sensor {
            let changes = c.measured_for.sensor_changes(&now);
            if !changes.is_empty() {
                lines.push(format!(
                    "The sensor frame was commissioned for {}: {}.",
                    c.measured_for.describe_sensor(),
                    changes.join("; ")
                ));
            }
        }
        if kind != CalibrationKind::Reference
            && let Some(r) = &self.calibrate.reference
        {
            let changes = r.measured_for.tool_changes(&now);
            if !changes.is_empty() {
                lines.push(format!(
                    "The reference was measured for {}: {}.",
                    r.measured_for.describe_tool(),
                    changes.join("; ")
                ));
            }
        }
        (!lines.is_empty()).then(|| lines.join(" "))
    }

    /// The TCF the connected robot's program uses, as far as tcfcal knows: the last one
    /// published to this cell, else the taught one. `None` while not connected.
    pub fn robot_tcf(&self) -> Option<RobotTcf> {
        let cell = self.cell.connected.as_ref()?;
        let site = self.site();
        Some(match &self.calibrate.published {
            Some(p) if p.site == site => RobotTcf {
                pose: p.tcf,
                source: TcfSource::Published {
                    sequence: p.sequence,
                },
            },
            _ => RobotTcf {
                pose: cell.taught_tcf,
                source: TcfSource::Taught,
            },
        })
    }

    /// The accepted TCF when the robot's program does not use it (accepted, not published):
    /// the screens, the history and the report say so wherever a verdict is.
    pub fn accepted_not_applied(&self) -> Option<Isometry3<f64>> {
        let accepted = self.calibrate.accepted_tcf?;
        let on_robot = match (self.robot_tcf(), &self.calibrate.published) {
            (Some(robot), _) => robot.pose,
            // Not connected: what was last published; nothing published, not applied.
            (None, Some(published)) => published.tcf,
            (None, None) => return Some(accepted),
        };
        (!same_tcf(&accepted, &on_robot)).then_some(accepted)
    }

    /// Whether the connected cell is a real (or virtual-controller) UR robot.
    pub fn on_robot(&self) -> bool {
        self.cell
            .connected
            .as_ref()
            .is_some_and(|c| c.robot.is_some())
    }

    /// Starts `command` at once on the virtual cell, or asks for the tool change first on a
    /// robot.
    fn start_or_ask(&mut self, kind: RunKind, ask: String, command: Command) -> Vec<Effect> {
        if self.on_robot() {
            self.messages.error = None;
            self.log_line(format!("waiting for the technician: {ask}"));
            self.tool_change = Some(ToolChange { ask, kind, command });
            Vec::new()
        } else {
            self.start_run(kind, command)
        }
    }

    /// On a robot: the commissioning's first move from where the flange is now (shown before
    /// Start), or which plausibility check of the stations failed. `None` off a robot or
    /// before the robot's position is known.
    pub fn commissioning_first_move(
        &self,
    ) -> Option<Result<crate::procedure::stations_check::FirstMove, String>> {
        let cell = self.cell.connected.as_ref()?;
        let robot = cell.robot.as_ref()?;
        let CellChoice::Ur(setup) = &self.cell.choice else {
            return None;
        };
        let flange = self.cell.status.as_ref()?.base_from_flange;
        let stations = match setup.jog_stations() {
            Ok(stations) => stations,
            Err(why) => return Some(Err(why)),
        };
        let mut plan = crate::workflow::job::commissioning_plan(stations, cell.pin, cell.wiring);
        Some(crate::procedure::stations_check::plan_first_move(
            &mut plan,
            &flange,
            Some(&robot.model),
        ))
    }

    pub fn is_running(&self) -> bool {
        !matches!(self.run, RunState::Idle)
    }

    /// Why `what` (opening a session, renaming, loading stations: anything that replaces what
    /// the run in progress belongs to) must wait for the run; `None` when nothing runs.
    pub fn run_in_the_way(&self, what: &str) -> Option<String> {
        let doing = match &self.run {
            RunState::Idle => return None,
            RunState::Connecting => "the connection to the cell is being made".to_string(),
            RunState::Running { kind, .. } => {
                format!("the {} is running and the robot moves", kind.describe())
            }
        };
        Some(format!(
            "not now: {doing}; {what} would replace the cell, names, sensor frame or reference it belongs to. Wait for it to end, or press STOP, then try again"
        ))
    }

    /// The RE-MOUNT verdict's advice while it stands (not overridden): the runs that measure
    /// in the sensor frame wait for a new commissioning.
    pub fn remount_blocks(&self) -> Option<String> {
        self.commissioning.remount_blocks()
    }

    /// Whether the sensor frame in use failed the perpendicularity check and the technician
    /// overrode it.
    pub fn on_overridden_frame(&self) -> bool {
        self.commissioning.on_overridden_frame()
    }

    /// What the technician should do next, in one sentence.
    pub fn next_step(&self) -> &'static str {
        if self.is_running() {
            "Wait for the run to finish, or press Stop."
        } else if self.cell.connected.is_none() {
            "Choose the cell and press Connect."
        } else if self.commissioning.sensor.is_none() {
            "Mount the pin and commission the sensor (points A to D)."
        } else if self.remount_blocks().is_some() {
            "Re-mount the sensor as screen 3 says, then commission it again (screen 2)."
        } else if self.calibrate.reference.is_none() {
            "Check the perpendicularity, then mount the good tool and calibrate the reference."
        } else if self.calibrate.last.is_none() {
            "Calibrate or check the tool."
        } else {
            "Review the result; accept it as the new TCF or export it."
        }
    }

    /// Whether a screen has what it needs to be useful (for the navigation marks).
    pub fn screen_done(&self, screen: Screen) -> bool {
        match screen {
            Screen::Cell => self.cell.connected.is_some(),
            Screen::Commissioning => self.commissioning.sensor.is_some(),
            // A RE-MOUNT verdict is not done: the sensor must be re-aligned first.
            Screen::Perpendicularity => {
                self.commissioning.sensor.is_some() && self.remount_blocks().is_none()
            }
            Screen::Reference => self.calibrate.reference.is_some(),
            Screen::Calibrate => self.calibrate.last.is_some(),
            Screen::Troubleshoot | Screen::History => false,
        }
    }

    /// The trace whose signals the report prints: the last run's, only when it is the run of
    /// the newest calibration the report shows (a later aborted sweep or an unrelated run is
    /// not); `None` lets the report take the latest recorded calibration's own trace.
    pub fn report_trace(&self) -> Option<crate::files::trace::TraceFile> {
        let shown = self
            .calibrate
            .last
            .as_ref()
            .map(|l| &l.report)
            .or(self.calibrate.opened_result.as_ref())
            .or(self.calibrate.reference.as_ref().map(|r| &r.report))?;
        let trace = self.troubleshoot.last_trace.as_deref()?;
        let shown = serde_json::to_value(shown).ok()?;
        (trace.result.as_ref() == Some(&shown)).then(|| trace.clone())
    }

    /// Whether a done screen's frame or reference belongs to another cell, sensor or tool
    /// than screen 1 says now.
    pub fn screen_measured_elsewhere(&self, screen: Screen) -> bool {
        let now = self.measured_now();
        match screen {
            Screen::Commissioning | Screen::Perpendicularity => self
                .commissioning
                .sensor
                .as_ref()
                .is_some_and(|c| !c.measured_for.sensor_changes(&now).is_empty()),
            Screen::Reference => self
                .calibrate
                .reference
                .as_ref()
                .is_some_and(|r| !r.measured_for.tool_changes(&now).is_empty()),
            _ => false,
        }
    }

    /// Adds a line to the log, stamped with the time of the intent or event being taken in.
    fn log_line(&mut self, line: impl Into<String>) {
        self.messages.log(line);
    }

    /// Shows and logs why something asked for is refused; nothing for the shell to do.
    fn refuse(&mut self, why: &str) -> Vec<Effect> {
        self.messages.refuse(why);
        Vec::new()
    }

    /// The plan the next calibration of `kind` would run, if the cell is ready for it.
    pub fn plan(&self, kind: CalibrationKind) -> Result<CalibrationPlan, PlanError> {
        let cell = self
            .cell
            .connected
            .as_ref()
            .ok_or(PlanError::NotConnected)?;
        let commissioned = self
            .commissioning
            .sensor
            .as_ref()
            .ok_or(PlanError::NotCommissioned)?;
        if let Some(advice) = self.remount_blocks() {
            return Err(PlanError::Remount(advice));
        }
        let settings = self.calibrate.settings;
        match kind {
            CalibrationKind::Reference => Ok(CalibrationPlan {
                kind,
                frame: commissioned.frame,
                wiring: cell.wiring,
                guess: ToolGuess {
                    flange_from_tool: cell.taught_tcf,
                    half_width_mm: cell.half_width_mm,
                },
                reference: Some(cell.taught_tcf),
                tip_detection_height_mm: commissioned.pin_detection_height_mm,
                settings,
            }),
            CalibrationKind::Full | CalibrationKind::Check => {
                let reference = self
                    .calibrate
                    .reference
                    .as_ref()
                    .ok_or(PlanError::NoReference)?;
                Ok(CalibrationPlan {
                    kind,
                    frame: commissioned.frame,
                    wiring: cell.wiring,
                    guess: ToolGuess {
                        // The TCF the robot uses: the check judges it, and the circles are
                        // planned where it puts the tool.
                        flange_from_tool: self
                            .robot_tcf()
                            .map_or(reference.flange_from_tool, |t| t.pose),
                        half_width_mm: cell.half_width_mm,
                    },
                    reference: Some(reference.flange_from_tool),
                    tip_detection_height_mm: reference.tip_detection_height_mm,
                    settings,
                })
            }
        }
    }

    /// The motions the next calibration would make, for the preview plot.
    pub fn preview(&self) -> Vec<Motion> {
        self.plan(self.calibrate.kind)
            .map(|plan| crate::procedure::preview_circles(&plan))
            .unwrap_or_default()
    }

    fn start_run(&mut self, kind: RunKind, command: Command) -> Vec<Effect> {
        self.live = LiveBuffers {
            run: Some(kind),
            run_number: self.live.run_number + 1,
            ..LiveBuffers::default()
        };
        self.messages.error = None;
        // Troubleshoot shows the new run, not an older trace's signals and analysis beside it.
        self.troubleshoot.close_opened();
        self.calibrate.run_starts(kind);
        // What the flange carries during the run: the pin for commissioning, the tool for
        // the calibrations (the virtual cell's technician mounts it; on a robot the
        // tool-change prompt asked for it).
        self.commissioning.pin_on_flange = kind == RunKind::Commissioning;
        self.run = RunState::Running {
            kind,
            stop_requested: false,
        };
        self.log_line(format!("start: {}", kind.describe()));
        vec![Effect::Worker(command)]
    }

    /// Handles what the worker reports at `at_unix_s` (the shell's clock); a finished
    /// commissioning or calibration asks to be recorded in the history.
    #[must_use = "the effects are what the shell must carry out"]
    pub fn on_event(&mut self, event: Event, at_unix_s: i64) -> Vec<Effect> {
        self.messages.set_time(at_unix_s);
        let mut effects = self.record_effects(&event);
        effects.extend(self.take_in(event));
        effects
    }

    /// The automatic sweep's commissioning, offered as the new frame.
    fn commissioned_by_sweep(
        &mut self,
        result: &crate::procedure::CommissioningResult,
    ) -> Vec<Effect> {
        self.run = RunState::Idle;
        // The virtual cell's technician puts the tool back; on a robot the pin stays until
        // the reference's tool-change prompt.
        self.commissioning.pin_on_flange = self.on_robot();
        let record = self.commissioning_record(
            result,
            "automatic sweep",
            self.troubleshoot.last_trace.clone(),
        );
        let commissioned = Commissioned::from_result(result, self.measured_now());
        self.offer_commissioned(commissioned, "automatic sweep", record)
    }

    fn take_in(&mut self, event: Event) -> Vec<Effect> {
        match event {
            Event::Connected(info) => {
                self.log_line(format!("connected: {}", info.description));
                if let Some(warning) = info.robot.as_ref().and_then(|r| r.warning.clone()) {
                    self.log_line(format!("warning: {warning}"));
                }
                // A new virtual cell holds its taught TCF; a robot's program keeps what was
                // published to it (the app remembers it per robot).
                if info.robot.is_none() {
                    self.calibrate.published = None;
                }
                self.cell.connected = Some(*info);
                self.cell.connected_with = Some(self.cell.choice.clone());
                self.run = RunState::Idle;
                self.unsaved = true;
                // A frame commissioned on another cell is wrong here: ask at once.
                if let Some(question) = self.measured_elsewhere(CalibrationKind::Full) {
                    self.measured_elsewhere = Some(MeasuredElsewhere {
                        question,
                        then: None,
                    });
                }
            }
            Event::ConnectFailed(why) => {
                self.run = RunState::Idle;
                self.messages.error = Some(why.clone());
                self.log_line(format!("connection failed: {why}"));
            }
            Event::Beams {
                time_s,
                blocked,
                status,
            } => {
                self.cell.beams_read(time_s, blocked, status);
            }
            Event::PublishFailed(why) => {
                let line = format!(
                    "the TCF was accepted here but not applied to the robot: {why}; set it on the pendant by hand or try again"
                );
                self.log_line(line.clone());
                self.messages.error = Some(line);
            }
            Event::TcfPublished {
                sequence,
                tcf,
                read_back,
            } => {
                let line = if !self.on_robot() {
                    format!(
                        "the virtual cell now holds TCF {} (publication {sequence})",
                        crate::ur::pendant::format_pose(&tcf)
                    )
                } else if read_back {
                    format!(
                        "the robot's TCF registers hold TCF {} (publication {sequence}, read back); the technician's program applies it with set_tcp when it reads them (docs/ur-setup.md)",
                        crate::ur::pendant::format_pose(&tcf)
                    )
                } else {
                    format!(
                        "TCF {} was written to the robot's TCF registers (publication {sequence}); this controller does not report its input registers, so it was not read back; the technician's program applies it with set_tcp when it reads them",
                        crate::ur::pendant::format_pose(&tcf)
                    )
                };
                self.log_line(line);
                self.calibrate.published = Some(Publication {
                    tcf,
                    sequence,
                    read_back,
                    site: self.site(),
                });
                self.unsaved = true;
            }
            Event::Samples(samples) => {
                if let Some(last) = samples.last() {
                    self.cell.beams = Some((last.time_s, last.blocked));
                }
                self.live.samples.extend(samples);
            }
            Event::Progress(steps) => self.live.steps = steps,
            Event::Commissioned(result) => return self.commissioned_by_sweep(&result),
            Event::Calibrated { result, truth } => {
                self.run = RunState::Idle;
                let measured_for = self.measured_now();
                let judged_against = self.robot_tcf();
                self.calibrate.calibrated(
                    *result,
                    truth,
                    measured_for,
                    judged_against,
                    &mut self.messages,
                );
                self.unsaved = true;
            }
            Event::Failed { kind, message } => {
                self.run = RunState::Idle;
                if kind == RunKind::Commissioning {
                    // As after a finished one: the virtual cell's technician puts the tool back.
                    self.commissioning.pin_on_flange = self.on_robot();
                }
                let line = format!("the {} stopped: {message}", kind.describe());
                self.log_line(line.clone());
                self.messages.error = Some(line);
            }
            Event::LinkLost(reason) => {
                let line =
                    format!("the link to the robot was lost: {reason}; reconnect (screen 1)");
                self.log_line(line.clone());
                self.messages.error = Some(line);
                self.cell.link_lost();
                self.run = RunState::Idle;
                self.tool_change = None;
            }
            Event::Jogged { flange_mm, edges } => {
                if matches!(
                    self.run,
                    RunState::Running {
                        kind: RunKind::Jog,
                        ..
                    }
                ) {
                    self.run = RunState::Idle;
                }
                self.commissioning
                    .jogged(flange_mm, edges, &mut self.messages);
            }
            Event::Trace(trace) => self.troubleshoot.last_trace = Some(trace),
            // Kept by the shell (`record_effects`).
            Event::Record(_) => {}
            Event::Log(line) => self.log_line(line),
        }
        Vec::new()
    }
}
