//! What a calibration gives: both estimators' tool frames, the verdict, what each circle
//! measured; and the final analysis that turns a finished recording into it.

use nalgebra::{Isometry3, Matrix3, Point3, SMatrix, Unit, Vector3};

use super::analysis::{self, CircleData, detection_poses};
use super::{CalibrationKind, CalibrationPlan, Estimator, role_name};
use crate::geometry::{
    Direction, PlanePoint, PoseFit, PoseFitUncertainty, SensorFrame, TcfDeviation, ToolAxis,
    flange_from_tool,
};
use crate::procedure::{ProcedureError, Recording};

/// One estimator's answer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimateSummary {
    pub flange_from_tool: Isometry3<f64>,
    /// Tool z axis, flange frame.
    pub axis_in_flange: Unit<Vector3<f64>>,
    /// Deviation from the reference (or the guess when there is no reference).
    pub deviation: TcfDeviation,
    /// Pose fit only: residual RMS, uncertainties, latency, half-widths.
    pub residual_rms_mm: Option<f64>,
    pub uncertainty: Option<PoseFitUncertainty>,
    pub latency_ms: Option<f64>,
    pub half_width_mm: [f64; 2],
    /// Pose fit only: how far the tool frame may be from the truth, one σ.
    pub tcp_uncertainty: Option<TcpUncertainty>,
}

/// One standard deviation of a calibrated tool frame: the tool point's covariance from the
/// pose fit's (its axis) and the height search's expected error (the tip along the axis),
/// with the reference's learned detection height (docs/method.md 3.5).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TcpUncertainty {
    /// Covariance of the tool point, flange frame, mm².
    pub covariance_mm2: Matrix3<f64>,
    /// σ of the tool point along flange x, y and z, mm.
    pub sigma_mm: [f64; 3],
    /// √(trace): the RMS distance from the truth the covariance expects, mm.
    pub position_mm: f64,
    /// σ of the tool point along the tool axis, mm.
    pub along_axis_mm: f64,
    /// σ of the axis direction, degrees.
    pub axis_deg: f64,
}

impl TcpUncertainty {
    fn from_covariance(covariance_mm2: Matrix3<f64>, axis: &Vector3<f64>, axis_deg: f64) -> Self {
        let sd = |k: usize| covariance_mm2[(k, k)].max(0.0).sqrt();
        TcpUncertainty {
            covariance_mm2,
            sigma_mm: [sd(0), sd(1), sd(2)],
            position_mm: covariance_mm2.trace().max(0.0).sqrt(),
            along_axis_mm: (axis.transpose() * covariance_mm2 * axis)[(0, 0)]
                .max(0.0)
                .sqrt(),
            axis_deg,
        }
    }
}

/// What one circle measured, for the result screen and the plots.
#[derive(Debug, Clone, PartialEq)]
pub struct CircleSummary {
    pub role: u16,
    pub radius_mm: f64,
    pub direction: Direction,
    pub flange_height_mm: f64,
    pub cuts: [usize; 2],
    pub chatter_bursts: [usize; 2],
    /// The timing reading's crossing relative to the circle centre, or why there is none.
    pub crossing: Result<PlanePoint, String>,
    pub half_width_mm: Option<[f64; 2]>,
    pub duration_s: f64,
}

/// The result of a calibration run.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationResult {
    pub kind: CalibrationKind,
    pub applied: Estimator,
    /// The applied estimator's tool frame.
    pub flange_from_tool: Isometry3<f64>,
    pub pose_lsq: Option<EstimateSummary>,
    pub timing: Option<EstimateSummary>,
    /// Why an estimator gave no answer.
    pub pose_lsq_error: Option<String>,
    pub timing_error: Option<String>,
    /// Deviation of the applied result from the reference (or from the guess).
    pub deviation: TcfDeviation,
    /// Change of the applied result from the TCF the robot had (the guess).
    pub change_from_current: TcfDeviation,
    /// Whether the robot's TCF was right within the tolerance (the check's verdict).
    pub within_tolerance: bool,
    /// The tolerance of that verdict: the largest change from the robot's TCF, position mm
    /// and axis degrees, that is within it.
    pub tolerance: TcfDeviation,
    /// The tip detection heights used (or learned, for a reference), per beam, mm.
    pub tip_detection_height_mm: [f64; 2],
    pub circles: Vec<CircleSummary>,
    /// Robot time from the start of the first motion to the end of the last, s.
    pub cycle_time_s: f64,
    /// A check that did not confirm the TCF and recalibrated from its data and more circles.
    pub recalibrated_in_check: bool,
    /// A check that could not find the tool where its TCF says and fell back to `Full`.
    pub fell_back_to_full: bool,
    pub warnings: Vec<String>,
}

impl CalibrationPlan {
    /// The final analysis: both estimators, the tips, the verdict.
    pub(super) fn result(
        &self,
        recording: &Recording,
        circles: &[CircleData],
        recalibrated: bool,
        fell_back: bool,
    ) -> Result<CalibrationResult, ProcedureError> {
        let estimates = self.estimates(recording, circles);
        let poses = detection_poses(recording, self.wiring)?;
        let heights = self.detection_heights_for(&poses);
        let reference = self.reference_frame();
        let summarise =
            |axis: &ToolAxis| -> Result<(Isometry3<f64>, TcfDeviation), ProcedureError> {
                let frame = self.tool_frame_on(axis, &poses, heights)?;
                Ok((frame, TcfDeviation::between(&frame, &reference)))
            };
        let widths = mean_half_width(circles).unwrap_or(self.guess.half_width_mm);
        let mut warnings = Vec::new();
        let timing = estimates
            .timing
            .as_ref()
            .map_err(|e| e.to_string())
            .and_then(|axis| {
                let (frame, deviation) = summarise(axis).map_err(|e| e.to_string())?;
                Ok(EstimateSummary {
                    flange_from_tool: frame,
                    axis_in_flange: axis.direction_in_flange,
                    deviation,
                    residual_rms_mm: None,
                    uncertainty: None,
                    latency_ms: None,
                    half_width_mm: circle_half_widths(circles).unwrap_or([widths; 2]),
                    tcp_uncertainty: None,
                })
            });
        let pose_lsq = estimates
            .pose
            .as_ref()
            .map_err(|e| e.to_string())
            .and_then(|fit| {
                let (frame, deviation) = summarise(&fit.axis).map_err(|e| e.to_string())?;
                Ok(EstimateSummary {
                    flange_from_tool: frame,
                    axis_in_flange: fit.axis.direction_in_flange,
                    deviation,
                    residual_rms_mm: Some(fit.residual_rms_mm),
                    uncertainty: Some(fit.uncertainty),
                    latency_ms: Some(fit.latency_s * 1e3),
                    half_width_mm: fit.half_width_mm,
                    tcp_uncertainty: self.tcp_uncertainty(recording, fit, &poses, heights),
                })
            });
        let applied_estimate = match self.settings.estimator {
            Estimator::PoseLsq => pose_lsq.as_ref().ok().or(timing.as_ref().ok()),
            Estimator::Timing => timing.as_ref().ok().or(pose_lsq.as_ref().ok()),
        };
        let Some(applied_estimate) = applied_estimate.copied() else {
            return Err(ProcedureError::Untrustworthy(format!(
                "neither estimator gave a tool frame: pose fit: {}; timing: {}",
                pose_lsq.as_ref().err().map_or("", |e| e.as_str()),
                timing.as_ref().err().map_or("", |e| e.as_str())
            )));
        };
        let applied = if pose_lsq.as_ref().is_ok_and(|p| *p == applied_estimate) {
            Estimator::PoseLsq
        } else {
            Estimator::Timing
        };
        if applied != self.settings.estimator {
            warnings.push(format!(
                "the chosen estimator failed; the {applied} result is applied"
            ));
        }
        if let (Ok(fit), Ok(summary)) = (&estimates.pose, &pose_lsq) {
            let chi = fit.normalized_rms;
            let sigma = fit.uncertainty.axis_position_mm;
            // A NaN residual or uncertainty is no agreement: it fails the gate too.
            let residual_fails = chi.is_nan() || chi > self.settings.max_normalized_residual;
            let sigma_fails = sigma.is_nan() || sigma > self.settings.max_position_sigma_mm;
            if applied == Estimator::PoseLsq && (residual_fails || sigma_fails) {
                // Only the criteria that failed, after the likely cause.
                let mut failed = Vec::new();
                if residual_fails {
                    failed.push(format!(
                        "the pose fit's residuals are {chi:.1} times what the sampling explains \
                         (RMS {:.4} mm; at most {:.1} times)",
                        summary.residual_rms_mm.unwrap_or(f64::NAN),
                        self.settings.max_normalized_residual
                    ));
                }
                if sigma_fails {
                    failed.push(format!(
                        "its position uncertainty is {sigma:.4} mm (at most {:.3} mm)",
                        self.settings.max_position_sigma_mm
                    ));
                }
                let chatter: usize = circles
                    .iter()
                    .map(|c| c.chatter_bursts.iter().sum::<usize>())
                    .sum();
                let cause = if chatter > 0 {
                    format!(
                        "the beam signals chatter ({chatter} bursts on the circles): check the \
                         receivers' cables and connectors, and the tool for dirt, then run again"
                    )
                } else {
                    // Clean signals that disagree with each other: the geometry they are read
                    // in is wrong.
                    "the beam edges are clean but do not agree with the commissioned sensor \
                     frame: the sensor was probably knocked or moved since it was commissioned \
                     (or the frame is another cell's); run the perpendicularity check (screen 3) \
                     and commission the sensor again"
                        .to_owned()
                };
                return Err(ProcedureError::Untrustworthy(format!(
                    "{cause} ({})",
                    failed.join("; ")
                )));
            }
        }
        if let (Ok(a), Ok(b)) = (&pose_lsq, &timing) {
            let apart = TcfDeviation::between(&a.flange_from_tool, &b.flange_from_tool);
            if apart.position_mm > 3.0 * self.settings.tolerance_mm {
                warnings.push(format!(
                    "the two estimators differ by {:.3} mm",
                    apart.position_mm
                ));
            }
        }
        for circle in circles {
            if circle.chatter_bursts.iter().any(|&n| n > 0) {
                warnings.push(format!(
                    "chatter on circle {}: {} bursts on X, {} on Y (debounced)",
                    role_name(circle.role),
                    circle.chatter_bursts[0],
                    circle.chatter_bursts[1]
                ));
            }
        }
        let first = recording
            .steps
            .iter()
            .find_map(|s| s.started_s)
            .unwrap_or(0.0);
        let last = recording
            .steps
            .iter()
            .filter_map(|s| s.over_s)
            .fold(first, f64::max);
        let deviation = applied_estimate.deviation;
        // A reference learns the tip's detection from the taught TCF: only if it is that tool.
        let (max_mm, max_deg) = (
            self.settings.reference_match_mm,
            self.settings.reference_match_deg,
        );
        if self.kind == CalibrationKind::Reference && !deviation.within(max_mm, max_deg) {
            return Err(ProcedureError::ReferenceMismatch {
                position_mm: deviation.position_mm,
                axis_deg: deviation.axis_deg,
                max_mm,
                max_deg,
            });
        }
        let change_from_current = TcfDeviation::between(
            &applied_estimate.flange_from_tool,
            &self.guess.flange_from_tool,
        );
        let tcf = &applied_estimate.flange_from_tool;
        let finite = tcf.translation.vector.iter().all(|v| v.is_finite())
            && tcf
                .rotation
                .quaternion()
                .coords
                .iter()
                .all(|v| v.is_finite())
            && [
                deviation.position_mm,
                deviation.axis_deg,
                change_from_current.position_mm,
                change_from_current.axis_deg,
            ]
            .iter()
            .all(|v| v.is_finite());
        if !finite {
            return Err(ProcedureError::Untrustworthy(
                "the computed TCF or its deviation is not a finite number: the plan's inputs \
                 (sensor frame, taught TCF) are out of range; commission again"
                    .into(),
            ));
        }
        Ok(CalibrationResult {
            kind: self.kind,
            applied,
            flange_from_tool: applied_estimate.flange_from_tool,
            pose_lsq_error: pose_lsq.as_ref().err().cloned(),
            timing_error: timing.as_ref().err().cloned(),
            pose_lsq: pose_lsq.ok(),
            timing: timing.ok(),
            deviation,
            change_from_current,
            within_tolerance: change_from_current
                .within(self.settings.tolerance_mm, self.settings.tolerance_deg),
            tolerance: TcfDeviation {
                position_mm: self.settings.tolerance_mm,
                axis_deg: self.settings.tolerance_deg,
            },
            tip_detection_height_mm: heights,
            circles: circles
                .iter()
                .map(|c| summary(&self.analysis_frame(), c))
                .collect(),
            cycle_time_s: last - first,
            recalibrated_in_check: recalibrated,
            fell_back_to_full: fell_back,
            warnings,
        })
    }
}

impl CalibrationPlan {
    /// How far the pose fit's tool frame may be from the truth: the fit's covariance of the
    /// axis carried to the tip through the height search (by central differences of the
    /// tip's construction), and the tip's error along the axis from the height search's own
    /// passes and, but for a reference (whose tip is the taught one by definition), from the
    /// reference's learned detection heights.
    fn tcp_uncertainty(
        &self,
        recording: &Recording,
        fit: &PoseFit,
        poses: &[Isometry3<f64>; 2],
        heights: [f64; 2],
    ) -> Option<TcpUncertainty> {
        let frame = self.analysis_frame();
        let point = fit.axis.point_in_flange;
        let direction = fit.axis.direction_in_flange.into_inner();
        let theta = [
            point.x,
            point.y,
            direction.x / direction.z,
            direction.y / direction.z,
        ];
        let tip_of = |theta: &[f64; 4]| -> Option<Point3<f64>> {
            let axis = ToolAxis {
                point_in_flange: Point3::new(theta[0], theta[1], point.z),
                direction_in_flange: Unit::new_normalize(Vector3::new(theta[2], theta[3], 1.0)),
            };
            analysis::tip_from_detection(&frame, &axis, poses, heights).ok()
        };
        let steps = [1e-4, 1e-4, 1e-6, 1e-6];
        let mut jacobian = SMatrix::<f64, 3, 4>::zeros();
        for (k, step) in steps.iter().enumerate() {
            let (mut plus, mut minus) = (theta, theta);
            plus[k] += step;
            minus[k] -= step;
            let column = (tip_of(&plus)? - tip_of(&minus)?) / (2.0 * step);
            jacobian.set_column(k, &column);
        }
        let axis_covariance = fit.covariance.fixed_view::<4, 4>(0, 0).into_owned();
        let mut covariance = jacobian * axis_covariance * jacobian.transpose();
        let period = recording.sample_period_s().unwrap_or(0.002);
        let s = &self.settings;
        let mut along = match self.kind {
            CalibrationKind::Reference => 0.0,
            _ => analysis::height_search_sigma_mm(s.search_slow_mm_s, period, s.height_passes)
                .powi(2),
        };
        if self.kind != CalibrationKind::Reference {
            along += analysis::height_search_sigma_mm(
                s.search_slow_mm_s,
                period,
                s.reference_height_passes,
            )
            .powi(2);
        }
        let u = fit.axis.direction_in_flange.into_inner();
        covariance += u * u.transpose() * along;
        let finite = covariance.iter().all(|v| v.is_finite());
        finite.then(|| {
            TcpUncertainty::from_covariance(covariance, &u, fit.uncertainty.axis_direction_deg)
        })
    }

    /// Each beam's tip detection height: a reference learns it from the taught TCF, the
    /// other kinds use the reference's.
    pub(super) fn detection_heights_for(&self, poses: &[Isometry3<f64>; 2]) -> [f64; 2] {
        match self.kind {
            CalibrationKind::Reference => {
                analysis::detection_heights(&self.analysis_frame(), poses, &self.tip_guess())
            }
            _ => self.tip_detection_height_mm,
        }
    }

    /// The tool frame on a measured axis: the tip where the height search found it, the
    /// reference's twist.
    pub(super) fn tool_frame_on(
        &self,
        axis: &ToolAxis,
        poses: &[Isometry3<f64>; 2],
        heights: [f64; 2],
    ) -> Result<Isometry3<f64>, ProcedureError> {
        let tip = analysis::tip_from_detection(&self.analysis_frame(), axis, poses, heights)?;
        flange_from_tool(&tip, &axis.direction_in_flange, self.twist())
            .map_err(ProcedureError::geometry("the tool frame"))
    }
}

pub(super) fn mean_half_width(circles: &[CircleData]) -> Option<f64> {
    circle_half_widths(circles).map(|w| 0.5 * (w[0] + w[1]))
}

pub(super) fn circle_half_widths(circles: &[CircleData]) -> Option<[f64; 2]> {
    let readings: Vec<_> = circles
        .iter()
        .filter_map(|c| c.reading.as_ref().ok())
        .collect();
    if readings.is_empty() {
        return None;
    }
    let n = readings.len() as f64;
    let x = readings
        .iter()
        .filter_map(|r| r.x_beam.half_width_mm)
        .sum::<f64>()
        / n;
    let y = readings
        .iter()
        .filter_map(|r| r.y_beam.half_width_mm)
        .sum::<f64>()
        / n;
    Some([x, y])
}

fn summary(frame: &SensorFrame, circle: &CircleData) -> CircleSummary {
    CircleSummary {
        role: circle.role,
        radius_mm: circle.motion.radius_mm,
        direction: circle.motion.direction,
        flange_height_mm: circle.flange_height_mm,
        cuts: [circle.cuts[0].len(), circle.cuts[1].len()],
        chatter_bursts: circle.chatter_bursts,
        crossing: match &circle.reading {
            Ok(reading) => {
                analysis::measured_crossing(frame, reading).ok_or_else(|| "no crossing".into())
            }
            Err(e) => Err(e.to_string()),
        },
        half_width_mm: circle.reading.as_ref().ok().map(|r| {
            [
                r.x_beam.half_width_mm.unwrap_or(f64::NAN),
                r.y_beam.half_width_mm.unwrap_or(f64::NAN),
            ]
        }),
        duration_s: circle.window_s.1 - circle.window_s.0,
    }
}
