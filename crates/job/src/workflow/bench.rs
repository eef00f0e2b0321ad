//! The accuracy and cycle-time benchmark on the virtual cell: Monte Carlo over random tool
//! faults per scenario, both estimators and the paper's own midpoint form against the ground
//! truth, repeatability as docs/method.md section 4 defines it, and the robot time of full
//! recalibrations and quick checks.

use std::time::Instant;

use nalgebra::{Isometry3, Point3, Vector3};
use serde::Serialize;

use super::virtual_cell::{JobError, VirtualCell};
use crate::geometry::{TcfDeviation, repeatability_mm};
use crate::procedure::{
    CalibrationKind, CalibrationSettings, Recording, StepKind, TcpUncertainty, role_name,
};
use crate::sim::Scenario;

/// What one estimator achieved over the runs.
#[derive(Debug, Clone, Serialize)]
pub struct EstimatorStats {
    pub tcp_error_mm: ErrorStats,
    pub axis_error_deg: AxisStats,
    pub repeatability_mm: f64,
    pub solve_us: Median,
    /// Runs in which this estimator gave no result.
    pub no_result: usize,
    /// The mean error of the tool point over the runs, flange x, y, z, mm: what is common to
    /// the cell (its commissioning, its reference, a drift), the rest being each run's own.
    pub mean_error_mm: [f64; 3],
    /// RMS of the tool point's error across the tool axis and along it, mm.
    pub across_axis_rms_mm: f64,
    pub along_axis_rms_mm: f64,
    /// How well the uncertainty each run reports covers its error (the pose fit only).
    pub coverage: Option<Coverage>,
}

/// How the σ each run reports compares with its error against the truth: per flange axis x,
/// y, z, for the position (the distance over √(trace) of the covariance) and for the axis
/// direction, the median of |error| / σ and the share of runs beyond 2.5 σ. A σ that tells
/// the truth gives medians near 0.67 (x, y, z), 0.85-0.9 (position) and 0.83 (direction) and
/// about 1 % beyond 2.5 σ per axis.
#[derive(Debug, Clone, Serialize)]
pub struct Coverage {
    pub runs: usize,
    pub median_ratio: CoverageFigures,
    pub beyond_2_5_sigma: CoverageFigures,
    /// The median σ reported: x, y, z, position (mm) and direction (degrees).
    pub median_sigma: CoverageFigures,
}

#[derive(Debug, Clone, Serialize)]
pub struct CoverageFigures {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub position: f64,
    pub direction: f64,
}

impl Coverage {
    fn of(samples: &[CoverageSample]) -> Option<Coverage> {
        if samples.is_empty() {
            return None;
        }
        let ratios = |f: &dyn Fn(&CoverageSample) -> f64| -> Vec<f64> {
            sorted(samples.iter().map(f).collect())
        };
        let per: [Vec<f64>; 5] = [
            ratios(&|s| s.error_mm.x.abs() / s.sigma.sigma_mm[0]),
            ratios(&|s| s.error_mm.y.abs() / s.sigma.sigma_mm[1]),
            ratios(&|s| s.error_mm.z.abs() / s.sigma.sigma_mm[2]),
            ratios(&|s| s.error_mm.norm() / s.sigma.position_mm),
            ratios(&|s| s.axis_error_deg / s.sigma.axis_deg),
        ];
        let sigmas: [Vec<f64>; 5] = [
            ratios(&|s| s.sigma.sigma_mm[0]),
            ratios(&|s| s.sigma.sigma_mm[1]),
            ratios(&|s| s.sigma.sigma_mm[2]),
            ratios(&|s| s.sigma.position_mm),
            ratios(&|s| s.sigma.axis_deg),
        ];
        let figures = |f: &dyn Fn(&[f64]) -> f64, of: &[Vec<f64>; 5]| CoverageFigures {
            x: f(&of[0]),
            y: f(&of[1]),
            z: f(&of[2]),
            position: f(&of[3]),
            direction: f(&of[4]),
        };
        let median = |v: &[f64]| percentile(v, 0.5);
        let beyond = |v: &[f64]| v.iter().filter(|r| **r > 2.5).count() as f64 / v.len() as f64;
        Some(Coverage {
            runs: samples.len(),
            median_ratio: figures(&median, &per),
            beyond_2_5_sigma: figures(&beyond, &per),
            median_sigma: figures(&median, &sigmas),
        })
    }
}

/// One run's error beside the uncertainty it reported.
struct CoverageSample {
    /// Estimate minus truth, flange frame, mm.
    error_mm: Vector3<f64>,
    axis_error_deg: f64,
    sigma: TcpUncertainty,
}

#[derive(Debug, Clone, Serialize)]
pub struct ErrorStats {
    pub rms: f64,
    pub p95: f64,
    pub max: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct AxisStats {
    pub rms: f64,
    pub max: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct Median {
    pub median: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct MedianMax {
    pub median: f64,
    pub max: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct Estimators {
    pub pose_lsq: EstimatorStats,
    pub timing: EstimatorStats,
    /// The paper's own timing equations (cut midpoints, equal weights) on the same circles:
    /// the baseline the other two are compared with.
    pub paper_midpoint: EstimatorStats,
}

#[derive(Debug, Clone, Serialize)]
pub struct CycleTimes {
    pub full: MedianMax,
    pub check: MedianMax,
}

/// Where the robot time of a kind of run goes: the mean seconds per run of each part (a kind
/// of step and, for circles and the moves to them, the circle's role), in the order the parts
/// first ran, and the time between one step's end and the next one's start.
#[derive(Debug, Clone, Serialize)]
pub struct TimeBreakdown {
    pub full: Vec<(String, f64)>,
    pub check: Vec<(String, f64)>,
}

/// Sums the robot time of a recording's steps per part, into `parts` (name, total s).
fn add_time_parts(parts: &mut Vec<(String, f64)>, recording: &Recording) {
    let mut add = |name: String, s: f64| match parts.iter_mut().find(|(n, _)| *n == name) {
        Some((_, total)) => *total += s,
        None => parts.push((name, s)),
    };
    let mut previous_end: Option<f64> = None;
    for step in &recording.steps {
        let Some((start, end)) = step.window() else {
            continue;
        };
        let tag = step.step.tag;
        let name = match tag.kind {
            StepKind::Circle => format!("circle {}", role_name(tag.index)),
            StepKind::Approach => format!("move to circle {}", role_name(tag.index)),
            kind => format!("{kind:?}"),
        };
        add(name, end - start);
        if let Some(previous) = previous_end {
            add("between steps".into(), (start - previous).max(0.0));
        }
        previous_end = Some(end);
    }
}

fn mean_parts(parts: Vec<(String, f64)>, runs: usize) -> Vec<(String, f64)> {
    parts
        .into_iter()
        .map(|(name, total)| (name, total / runs.max(1) as f64))
        .collect()
}

/// How the runs ended, for judging a scenario with hard faults.
#[derive(Debug, Clone, Serialize)]
pub struct Outcomes {
    /// Results within 0.1 mm of the truth.
    pub within_0_1_mm: usize,
    /// Runs that ended with a clear reason instead of a result.
    pub failed: usize,
    /// Results more than 0.1 mm off that were returned as if right.
    pub wrong: usize,
    /// The distinct failure messages and how often each came.
    pub failure_reasons: Vec<(String, usize)>,
}

/// The benchmark of one scenario, as `tcfcal bench --json` prints it.
#[derive(Debug, Clone, Serialize)]
pub struct ScenarioBench {
    pub scenario: String,
    pub runs: usize,
    pub seed: u64,
    pub estimators: Estimators,
    pub cycle_time_s: CycleTimes,
    pub time_breakdown_s: TimeBreakdown,
    pub outcomes: Outcomes,
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let rank = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted[rank.min(sorted.len() - 1)]
}

fn sorted(mut v: Vec<f64>) -> Vec<f64> {
    v.sort_by(f64::total_cmp);
    v
}

fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt()
}

#[derive(Default)]
struct Collected {
    position: Vec<f64>,
    axis: Vec<f64>,
    /// Estimate minus truth of the tool point, flange frame, and its part along the true axis.
    errors: Vec<(Vector3<f64>, f64)>,
    coverage: Vec<CoverageSample>,
    solve_us: Vec<f64>,
    no_result: usize,
    repeat_tcps: Vec<Point3<f64>>,
}

impl Collected {
    /// Adds one run's estimate against the truth.
    fn add(
        &mut self,
        estimate: &Isometry3<f64>,
        truth: &Isometry3<f64>,
        sigma: Option<TcpUncertainty>,
    ) {
        let d = TcfDeviation::between(estimate, truth);
        self.position.push(d.position_mm);
        self.axis.push(d.axis_deg);
        let error = estimate.translation.vector - truth.translation.vector;
        let along = error.dot(&(truth.rotation * Vector3::z()));
        self.errors.push((error, along));
        if let Some(sigma) = sigma {
            self.coverage.push(CoverageSample {
                error_mm: error,
                axis_error_deg: d.axis_deg,
                sigma,
            });
        }
    }

    fn stats(self) -> EstimatorStats {
        let n = self.errors.len().max(1) as f64;
        let mean = self.errors.iter().map(|(e, _)| e).sum::<Vector3<f64>>() / n;
        let along: Vec<f64> = self.errors.iter().map(|(_, a)| *a).collect();
        let across: Vec<f64> = self
            .errors
            .iter()
            .map(|(e, a)| (e.norm_squared() - a * a).max(0.0).sqrt())
            .collect();
        let coverage = Coverage::of(&self.coverage);
        let position = sorted(self.position);
        let axis = sorted(self.axis);
        EstimatorStats {
            tcp_error_mm: ErrorStats {
                rms: rms(&position),
                p95: percentile(&position, 0.95),
                max: position.last().copied().unwrap_or(f64::NAN),
            },
            axis_error_deg: AxisStats {
                rms: rms(&axis),
                max: axis.last().copied().unwrap_or(f64::NAN),
            },
            repeatability_mm: repeatability_mm(&self.repeat_tcps).unwrap_or(f64::NAN),
            solve_us: Median {
                median: percentile(&sorted(self.solve_us), 0.5),
            },
            no_result: self.no_result,
            mean_error_mm: [mean.x, mean.y, mean.z],
            across_axis_rms_mm: rms(&across),
            along_axis_rms_mm: rms(&along),
            coverage,
        }
    }
}

/// Repeated calibrations of one tool state for the repeatability figure.
pub const REPEATS: usize = 10;

/// Runs the benchmark of one scenario. `progress` hears about each finished run.
pub fn bench_scenario(
    scenario: Scenario,
    runs: usize,
    seed: u64,
    mut progress: impl FnMut(usize),
) -> Result<ScenarioBench, JobError> {
    let name = scenario.name.clone();
    let mut cell = VirtualCell::commission(scenario, seed, CalibrationSettings::default())?;
    let reference = cell.reference.flange_from_tool;
    // Pose least squares, timing, the paper's midpoint form.
    let mut collected: [Collected; 3] = Default::default();
    let mut full_times = Vec::new();
    let mut check_times = Vec::new();
    let (mut full_parts, mut check_parts) = (Vec::new(), Vec::new());
    let mut outcomes = Outcomes {
        within_0_1_mm: 0,
        failed: 0,
        wrong: 0,
        failure_reasons: Vec::new(),
    };
    let mut first_fault = None;
    let note_failure = |outcomes: &mut Outcomes, message: String| {
        outcomes.failed += 1;
        match outcomes
            .failure_reasons
            .iter_mut()
            .find(|(m, _)| *m == message)
        {
            Some((_, n)) => *n += 1,
            None => outcomes.failure_reasons.push((message, 1)),
        }
    };
    for run in 0..runs {
        let fault = cell.technician.random_fault();
        first_fault.get_or_insert(fault);
        let full = cell.recalibrate(Some(fault), CalibrationKind::Full, reference);
        match &full.result {
            Ok(result) => {
                full_times.push(result.cycle_time_s);
                add_time_parts(&mut full_parts, &full.recording);
                let error = TcfDeviation::between(&result.flange_from_tool, &full.truth);
                if error.position_mm <= 0.1 {
                    outcomes.within_0_1_mm += 1;
                } else {
                    outcomes.wrong += 1;
                }
                for (slot, estimate) in [(0, &result.pose_lsq), (1, &result.timing)] {
                    match estimate {
                        Some(e) => {
                            collected[slot].add(&e.flange_from_tool, &full.truth, e.tcp_uncertainty)
                        }
                        None => collected[slot].no_result += 1,
                    }
                }
                let started = Instant::now();
                let _ = full.plan.timing_estimate(&full.recording);
                collected[1]
                    .solve_us
                    .push(started.elapsed().as_secs_f64() * 1e6);
                let started = Instant::now();
                let _ = full.plan.pose_estimate(&full.recording);
                collected[0]
                    .solve_us
                    .push(started.elapsed().as_secs_f64() * 1e6);
                let started = Instant::now();
                let paper = full.plan.paper_midpoint_estimate(&full.recording);
                collected[2]
                    .solve_us
                    .push(started.elapsed().as_secs_f64() * 1e6);
                match paper {
                    Ok(frame) => collected[2].add(&frame, &full.truth, None),
                    Err(_) => collected[2].no_result += 1,
                }
                // A quick check of the freshly calibrated TCF.
                let check =
                    cell.recalibrate(Some(fault), CalibrationKind::Check, result.flange_from_tool);
                if let Ok(result) = &check.result {
                    check_times.push(result.cycle_time_s);
                    add_time_parts(&mut check_parts, &check.recording);
                }
            }
            Err(error) => note_failure(&mut outcomes, error.to_string()),
        }
        progress(run + 1);
    }
    // Repeatability: the same tool state calibrated again and again.
    if let Some(fault) = first_fault {
        for _ in 0..REPEATS {
            let repeat = cell.recalibrate(Some(fault), CalibrationKind::Full, reference);
            if let Ok(result) = &repeat.result {
                for (slot, estimate) in [(0, &result.pose_lsq), (1, &result.timing)] {
                    if let Some(e) = estimate {
                        collected[slot]
                            .repeat_tcps
                            .push(Point3::from(e.flange_from_tool.translation.vector));
                    }
                }
                if let Ok(frame) = repeat.plan.paper_midpoint_estimate(&repeat.recording) {
                    collected[2]
                        .repeat_tcps
                        .push(Point3::from(frame.translation.vector));
                }
            }
        }
    }
    let [pose, timing, paper] = collected;
    let time_breakdown_s = TimeBreakdown {
        full: mean_parts(full_parts, full_times.len()),
        check: mean_parts(check_parts, check_times.len()),
    };
    let times = |v: Vec<f64>| {
        let v = sorted(v);
        MedianMax {
            median: percentile(&v, 0.5),
            max: v.last().copied().unwrap_or(f64::NAN),
        }
    };
    Ok(ScenarioBench {
        scenario: name,
        runs,
        seed,
        estimators: Estimators {
            pose_lsq: pose.stats(),
            timing: timing.stats(),
            paper_midpoint: paper.stats(),
        },
        cycle_time_s: CycleTimes {
            full: times(full_times),
            check: times(check_times),
        },
        time_breakdown_s,
        outcomes,
    })
}
