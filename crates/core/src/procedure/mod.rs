//! Procedures: step machines that turn robot samples into the next motion, and finally into
//! a sensor frame or a tool frame. No I/O: they see observations and return actions, so the
//! same code runs on the virtual cell at many times real time and on a robot.
//!
//! A procedure is a [`Plan`] (what to do next, decided from everything recorded so far, and
//! the analysis at the end) run by the [`Runner`] (sends the motions one at a time through the
//! [`MotionGuard`], watches for stops, faults, lost links and gaps, and records everything).
//! Plans are stateless: given the same recording they decide the same, which is what makes
//! `tcfcal analyze TRACE` print exactly what the live run printed.

mod calibration;
mod commissioning;
mod drive;
mod guard;
pub mod jog;
mod pin;
pub mod plausible;
mod recording;
mod runner;
pub mod sensor_body;
pub mod stations_check;
mod stop;

pub use calibration::analysis::POSE_NOISE_FLOOR_MM;
pub use calibration::{
    CalibrationKind, CalibrationPlan, CalibrationResult, CalibrationSettings, CircleSummary,
    EstimateSummary, Estimator, TcpUncertainty, ToolGuess, preview_circles, role_name,
};
pub use commissioning::{
    CommissioningPlan, CommissioningResult, CommissioningSettings, EdgeCapture, pin_pointing,
};
pub use drive::{RunView, drive, run_plan};
pub use guard::{GUARD_MAX_ACCEL_MM_S2, GuardRefusal, MotionGuard};
pub use pin::{JogStation, PinGeometry};
pub use recording::{RecordedStep, Recording};
pub use runner::{Action, Observation, Runner, START_LIMIT_S};
pub use stop::{RunStop, StopLatch};

use thiserror::Error;

use crate::geometry::GeometryError;
use crate::robot::{Motion, MotionId};

/// One motion of a plan, with what it is for.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    pub motion: Motion,
    /// Stop the motion early once the beams reach this state.
    pub stop_when: Option<StopWhen>,
    /// Refuse to start if a beam is blocked at rest before this motion.
    pub require_beams_clear: bool,
    /// What the step is for, in words a technician reads in the progress list.
    pub purpose: String,
    /// Which step of its plan this is, for the plan's own bookkeeping.
    pub tag: StepTag,
}

/// Conditions on the beams that end a searching motion.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopWhen {
    /// Both beams read clear.
    BothClear,
    /// Both beams read blocked.
    BothBlocked,
    /// The given beam was blocked during this motion and is clear again.
    PassedThrough(crate::geometry::Beam),
    /// Each beam has been cut (steadily blocked, then steadily clear) this many times by cuts
    /// that began at least `after_ms` after the motion started: a locating circle ends once
    /// it has the cuts it needs instead of running the turns its worst case would need.
    CutsEach { cuts: u16, after_ms: u16 },
}

/// Identifies a step within its plan: a kind and an index.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct StepTag {
    pub kind: StepKind,
    pub index: u16,
}

/// What a step does, for plans to find their own steps in a recording.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StepKind {
    Approach,
    Circle,
    LateralSweep,
    VerticalSweep,
    Reorient,
    HeightSearchFast,
    HeightSearchDown,
    HeightSearchUp,
    Retreat,
}

/// What a plan wants next.
#[derive(Debug, Clone, PartialEq)]
pub enum PlanNext<T> {
    /// Execute these steps in order, then ask again.
    Steps(Vec<Step>),
    /// The procedure is over with this result.
    Done(T),
}

/// A procedure's decisions, made from the recording alone.
pub trait Plan {
    type Output;
    /// What to do next, given all that is recorded (an empty recording at the start).
    fn next(&self, recording: &Recording) -> Result<PlanNext<Self::Output>, ProcedureError>;

    /// The commissioning point A to D a step measures at, for the sensor drawing (`None`
    /// for steps that belong to no point, and for every step of other plans).
    fn point_of(&self, _tag: StepTag) -> Option<crate::geometry::JogPoint> {
        None
    }
}

/// Why a procedure stopped without a result; every message says what to do.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ProcedureError {
    #[error("the motion guard refused a motion: {0}")]
    Guard(#[from] GuardRefusal),
    #[error("the robot refused motion {purpose:?}: {reason}")]
    Refused { purpose: String, reason: String },
    #[error("the link to the robot was lost: {0}; the robot stopped; reconnect and start again")]
    LinkLost(String),
    #[error("the robot went into {0}; clear it on the teach pendant, then start again")]
    SafetyStop(String),
    #[error("the robot is {0}, not running; power it on, release the brakes, then start again")]
    NotRunning(String),
    #[error(
        "motion {purpose:?} ended before its target and nobody asked it to: the robot stopped on its own; check the pendant for a message"
    )]
    MotionAborted { purpose: String },
    #[error(
        "the robot did not come to rest within {limit_s:.1} s of the stop: stop it with the emergency stop or on the teach pendant, then check the program and the link"
    )]
    NotAtRest { limit_s: f64 },
    #[error(
        "the tool is still turned {turn_deg:.0}° from the attitude the run starts in, most likely left so by a manual pin turn: press Pin vertical (screen 2) or turn it upright on the teach pendant, then start again (at most {limit_deg:.0}° is turned automatically)"
    )]
    TurnedAtStart { turn_deg: f64, limit_deg: f64 },
    #[error(
        "motion {purpose:?} did not start within {limit_s:.1} s of being sent: the controller does not take motions (program paused on the pendant? control script not running?)"
    )]
    MotionNotStarted { purpose: String, limit_s: f64 },
    #[error(
        "motion {purpose:?} did not finish within {limit_s:.1} s of starting: the robot does not move as commanded (speed slider at 0 %? program paused?)"
    )]
    MotionTimeout { purpose: String, limit_s: f64 },
    #[error(
        "the {beam} beam reads blocked with the tool at rest away from it: clean the lenses, check the beam's alignment and that nothing is in the beam; if it reads blocked whenever the beam is free, the polarity (active low or high) in the robot setup is the wrong way round"
    )]
    BeamBlockedAtRest { beam: crate::geometry::Beam },
    #[error(
        "no cut on the {beam} beam during {purpose:?}: the tool is not where expected or the beam is misaligned; check that the right tool is mounted and jog it near the beam crossing"
    )]
    NoCut {
        beam: crate::geometry::Beam,
        purpose: String,
    },
    /// The beam read blocked with the pin beside it and clear while the pin crossed it: the
    /// reading is the wrong way round, most likely receivers that drive their input high when
    /// blocked set up as active low (or the reverse).
    #[error(
        "the {beam} beam's input {input} read blocked with the pin beside the beam and clear as \
         it crossed, during {purpose:?}: the polarity is the wrong way round; the receivers \
         probably drive their inputs {} when blocked: set active {} in the robot setup{}; if \
         the polarity is right, the pin stood in the beam where the sweep began: teach the \
         station again",
        if *active_low { "high" } else { "low" },
        if *active_low { "high" } else { "low" },
        if *active_low { " (--active-high)" } else { " (without --active-high)" }
    )]
    PolarityInverted {
        beam: crate::geometry::Beam,
        input: u8,
        active_low: bool,
        purpose: String,
    },
    /// The beam's input did not change once during a sweep meant to cross it: most likely
    /// the receiver is on another input or the polarity is the other way round.
    #[error(
        "the {beam} beam's input {input} read {} during all of {purpose:?} and never changed: check \
         the wiring (is the {beam} receiver on input {input}?) and the polarity (active {}) in the \
         robot setup; if both are right, jog the pin nearer the beam",
        if *reads_blocked { "blocked" } else { "clear" },
        if *active_low { "low, as set" } else { "high, as set" }
    )]
    BeamNeverChanged {
        beam: crate::geometry::Beam,
        input: u8,
        active_low: bool,
        reads_blocked: bool,
        purpose: String,
    },
    #[error(
        "the {beam} beam's receiver chatters ({bursts} bursts of bouncing or glitches during {purpose:?}): check its cable and connector, and the receiver's alignment"
    )]
    Chatter {
        beam: crate::geometry::Beam,
        bursts: usize,
        purpose: String,
    },
    #[error(
        "samples are missing: a gap of {gap_ms:.0} ms at t = {at_s:.3} s; check the network cable and that nothing else loads the controller"
    )]
    SampleGap { gap_ms: f64, at_s: f64 },
    #[error("{what}: {source}")]
    Geometry {
        what: String,
        #[source]
        source: GeometryError,
    },
    #[error("the result is not trustworthy: {0}")]
    Untrustworthy(String),
    #[error(
        "the reference tool is {position_mm:.3} mm and {axis_deg:.3}° from the TCF the program \
         was taught with (at most {max_mm} mm and {max_deg}°): the wrong tool is mounted, it is \
         not in its known-good state, or the taught TCF is wrong; check the tool and the TCF \
         typed in"
    )]
    ReferenceMismatch {
        position_mm: f64,
        axis_deg: f64,
        max_mm: f64,
        max_deg: f64,
    },
    #[error("stopped by the operator")]
    StoppedByOperator,
    #[error("{0}")]
    Setup(String),
}

impl ProcedureError {
    pub(crate) fn geometry(what: impl Into<String>) -> impl FnOnce(GeometryError) -> Self {
        let what = what.into();
        move |source| ProcedureError::Geometry { what, source }
    }
}

/// The id and purpose of a motion sent, for messages.
#[derive(Debug, Clone, PartialEq)]
pub struct SentMotion {
    pub id: MotionId,
    pub purpose: String,
}
