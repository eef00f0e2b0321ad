//! What every `tcfcal calibrate` run takes, on the virtual cell and on a robot alike: a check
//! or a full recalibration, the estimator applied, the trace, JSON output and the history,
//! and the check of the trace path before anything runs.

use std::path::PathBuf;

use super::Failure;
use crate::procedure::Estimator;

#[derive(Debug, clap::Args)]
pub struct JobOptions {
    /// Run a quick check instead of a full recalibration
    #[arg(long)]
    pub check: bool,
    /// Which estimator's result is applied
    #[arg(long, value_enum, default_value = "pose-lsq")]
    pub estimator: EstimatorArg,
    /// Write the recalibration's trace here (see docs/trace-format.md)
    #[arg(long)]
    pub trace: Option<PathBuf>,
    /// Print JSON instead of tables
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub history: super::history::RecordArgs,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum EstimatorArg {
    PoseLsq,
    Timing,
}

impl From<EstimatorArg> for Estimator {
    fn from(e: EstimatorArg) -> Self {
        match e {
            EstimatorArg::PoseLsq => Estimator::PoseLsq,
            EstimatorArg::Timing => Estimator::Timing,
        }
    }
}

/// Refuses a `--trace` path that cannot be written (`files::check_output`), that is one of
/// the command's inputs (the history, the scenario or stations file) or in the history's
/// trace folder, before anything runs.
pub fn check_trace_path(
    args: &JobOptions,
    other_inputs: &[(&str, &std::path::Path)],
) -> Result<(), Failure> {
    let Some(trace) = &args.trace else {
        return Ok(());
    };
    // Checked now, not after the whole job: a name too long, a missing folder.
    crate::files::check_output("--trace", trace).map_err(Failure::BadInput)?;
    let db = args.history.db_path();
    let mut inputs: Vec<(&str, &std::path::Path)> = other_inputs.to_vec();
    if let Some(db) = &db {
        inputs.push(("the history (--db)", db));
    }
    crate::files::refuse_output_over_input("--trace", trace, &inputs).map_err(Failure::BadInput)?;
    if let (Some(db), Some(folder)) = (&db, trace.parent()) {
        let traces = db
            .parent()
            .unwrap_or(std::path::Path::new("."))
            .join(crate::history::TRACE_FOLDER);
        let folder = if folder.as_os_str().is_empty() {
            std::path::Path::new(".")
        } else {
            folder
        };
        if trace.exists() && crate::files::same_file(folder, &traces) {
            return Err(Failure::BadInput(format!(
                "--trace {} is in the history's trace folder {}, where it would replace a recorded run's trace; write it elsewhere",
                trace.display(),
                traces.display()
            )));
        }
    }
    Ok(())
}
