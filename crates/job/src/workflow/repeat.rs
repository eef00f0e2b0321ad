//! The repeat study (docs/method.md section 4): N calibrations of one tool state on any link, and
//! their repeatability: the sample RMS distance of each TCP from their mean, N − 1 in the
//! denominator, per estimator.

use nalgebra::Point3;

use crate::geometry::repeatability_mm;
use crate::procedure::{CalibrationResult, ProcedureError};

/// What a repeat study found.
#[derive(Debug, Clone, PartialEq)]
pub struct RepeatStudy {
    pub results: Vec<Result<CalibrationResult, ProcedureError>>,
    /// Of the applied results; `None` with fewer than two.
    pub repeatability_mm: Option<f64>,
    pub pose_lsq_repeatability_mm: Option<f64>,
    pub timing_repeatability_mm: Option<f64>,
}

/// The most calibrations one repeat study runs: enough for any statistic of one tool state
/// (a thousand take about an hour on a robot), few enough to keep every result in memory.
pub const MAX_RUNS: usize = 1000;

impl RepeatStudy {
    /// The repeatability of calibrations of one tool state, from their results.
    pub fn from_results(results: Vec<Result<CalibrationResult, ProcedureError>>) -> Self {
        let tcps = |pick: &dyn Fn(&CalibrationResult) -> Option<nalgebra::Isometry3<f64>>| {
            let points: Vec<Point3<f64>> = results
                .iter()
                .filter_map(|r| r.as_ref().ok())
                .filter_map(pick)
                .map(|f| Point3::from(f.translation.vector))
                .collect();
            repeatability_mm(&points).ok()
        };
        RepeatStudy {
            repeatability_mm: tcps(&|r| Some(r.flange_from_tool)),
            pose_lsq_repeatability_mm: tcps(&|r| r.pose_lsq.map(|e| e.flange_from_tool)),
            timing_repeatability_mm: tcps(&|r| r.timing.map(|e| e.flange_from_tool)),
            results,
        }
    }
}
