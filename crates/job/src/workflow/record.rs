//! What the job hands the history when a run ends: the run as a [`RunRecord`] (what kind, under
//! which names, what it gave) with its trace, through the small [`RunRecorder`] interface the
//! history implements. The job decides which runs are kept (not one the operator stopped, nor a
//! refusal before anything moved); the history decides how.

use crate::files::trace::TraceFile;
use crate::procedure::{CalibrationKind, CalibrationResult, CommissioningResult};

use super::Identifiers;
use super::repeat::RepeatStudy;

/// Which kind of run a record is of.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RunKind {
    /// The sensor commissioned with the pin.
    Commissioning,
    /// A reference calibration, calibration or check.
    Calibration(CalibrationKind),
    /// A repeat study of one tool state.
    Repeat,
}

/// The tolerance a calibration was judged against.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerance {
    pub mm: f64,
    pub deg: f64,
}

/// What a finished run gave.
#[derive(Debug, Clone, PartialEq)]
pub enum RunOutcome {
    Commissioned(Box<CommissioningResult>),
    /// A reference calibration, calibration or check (the kind is the result's).
    Calibrated {
        result: Box<CalibrationResult>,
        tolerance: Tolerance,
    },
    Repeated {
        study: Box<RepeatStudy>,
        tolerance: Tolerance,
    },
    /// The run gave no result, and why (a failing check matters to maintenance).
    Failed {
        kind: RunKind,
        error: String,
    },
}

/// One finished run as the history keeps it.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRecord {
    /// The cell, sensor and tool it was run for.
    pub ids: Identifiers,
    pub outcome: RunOutcome,
}

impl RunRecord {
    /// The kind of run.
    pub fn kind(&self) -> RunKind {
        match &self.outcome {
            RunOutcome::Commissioned(_) => RunKind::Commissioning,
            RunOutcome::Calibrated { result, .. } => RunKind::Calibration(result.kind),
            RunOutcome::Repeated { .. } => RunKind::Repeat,
            RunOutcome::Failed { kind, .. } => *kind,
        }
    }
}

/// A run that was not kept, and why.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("the run was not recorded: {0}")]
pub struct NotRecorded(pub String);

/// Where the job keeps its finished runs (the history), stamped when they are recorded.
pub trait RunRecorder {
    /// Keeps `run` with its trace (`None`: none was made).
    fn record(&mut self, run: &RunRecord, trace: Option<&TraceFile>) -> Result<(), NotRecorded>;
}

/// Keeps nothing: the benchmark, the tests, `--no-history`.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoRecord;

impl RunRecorder for NoRecord {
    fn record(&mut self, _: &RunRecord, _: Option<&TraceFile>) -> Result<(), NotRecorded> {
        Ok(())
    }
}
