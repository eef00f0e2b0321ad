//! What the app and its worker thread say to each other: the [`Command`]s the model hands
//! the worker and the [`Event`]s the worker reports, with the robot's state and the beam
//! edges they carry. The job's vocabulary (runs, records) lives in `workflow`.

use nalgebra::Isometry3;

use super::{CellChoice, CellInfo, Identifiers, InjectedFaults, RunKind, UrConnection};
use crate::files::trace::TraceFile;
use crate::procedure::jog::JogEdge;
use crate::procedure::sensor_body::SensorBody;
use crate::procedure::{
    CalibrationPlan, CalibrationResult, CommissioningResult, JogStation, PinGeometry,
};
use crate::robot::{RobotMode, SafetyStatus, Sample};
use crate::series::{LiveSample, StepProgress};
use crate::sim::ToolFault;
use crate::workflow::RunRecord;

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
        /// The names the run is recorded under.
        ids: Identifiers,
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
        /// The names the run is recorded under.
        ids: Identifiers,
    },
}

impl Command {
    /// The run a command starts: one that moves the robot is a Start (of a run or a jog),
    /// the only thing that gets past a STOP raised before it; `None` for the others.
    pub fn run_kind(&self) -> Option<RunKind> {
        match self {
            Command::Commission { .. } => Some(RunKind::Commissioning),
            Command::Calibrate { plan, .. } => Some(RunKind::Calibration(plan.kind)),
            Command::Jog { .. } | Command::TurnPin { .. } => Some(RunKind::Jog),
            Command::Connect { .. }
            | Command::ConnectUr(_)
            | Command::SetFaults(_)
            | Command::MountPin
            | Command::PublishTcf(_) => None,
        }
    }

    /// Whether the command moves the robot (it starts a run).
    pub fn moves_the_robot(&self) -> bool {
        self.run_kind().is_some()
    }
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
    pub(super) fn of(sample: &Sample, rate_hz: Option<f64>) -> Self {
        RobotStatus {
            robot_mode: sample.robot_mode,
            safety: sample.safety,
            base_from_flange: sample.base_from_flange,
            rate_hz,
        }
    }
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
    /// The accepted TCF was published for the robot's program: its number and the TCF as the
    /// robot's registers report it back (`read_back`; else as written, on a controller that
    /// does not report its input registers), or as the virtual cell now holds it.
    TcfPublished {
        sequence: i32,
        tcf: Isometry3<f64>,
        read_back: bool,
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
    /// What the history is to keep of the run that just ended (after its trace).
    Record(Box<RunRecord>),
    Log(String),
}

impl Event {
    /// Whether the event is a run's last word (its result, its failure, a jog's end, or the
    /// lost link that ended it).
    pub(super) fn ends_a_run(&self) -> bool {
        match self {
            Event::Commissioned(_)
            | Event::Calibrated { .. }
            | Event::Failed { .. }
            | Event::Jogged { .. }
            | Event::LinkLost(_) => true,
            Event::Connected(_)
            | Event::ConnectFailed(_)
            | Event::Beams { .. }
            | Event::TcfPublished { .. }
            | Event::PublishFailed(_)
            | Event::Samples(_)
            | Event::Progress(_)
            | Event::Trace(_)
            | Event::Record(_)
            | Event::Log(_) => false,
        }
    }
}
