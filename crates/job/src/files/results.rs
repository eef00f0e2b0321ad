//! Results as tcfcal prints and stores them: a calibration (with the TCF as a URScript pose)
//! and a commissioned sensor frame, as JSON with units in the key names (documented in
//! `docs/formats.md`) and as a table for people.

use nalgebra::{Isometry3, Point3, Unit, Vector3};
use serde::{Deserialize, Serialize};

use crate::geometry::{
    BeamPoints, Direction, PerpendicularityCheck, PerpendicularityVerdict, SensorFrame,
    TcfDeviation,
};
use crate::procedure::{CalibrationResult, EstimateSummary, Estimator, role_name};

/// A tool frame in the units technicians read, and as UR wants it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TcfReport {
    /// The tool tip in the flange frame, mm.
    pub position_mm: [f64; 3],
    /// The tool z axis in the flange frame (unit vector).
    pub z_axis: [f64; 3],
    /// The rotation flange → tool as a rotation vector, degrees.
    pub rotation_vector_deg: [f64; 3],
    /// The same frame as a URScript pose for `set_tcp` (metres, rotation vector in radians).
    pub urscript: String,
}

impl TcfReport {
    pub fn new(flange_from_tool: &Isometry3<f64>) -> Self {
        let t = flange_from_tool.translation.vector;
        let z = flange_from_tool.rotation * Vector3::z();
        let r = flange_from_tool.rotation.scaled_axis();
        TcfReport {
            position_mm: [t.x, t.y, t.z],
            z_axis: [z.x, z.y, z.z],
            rotation_vector_deg: [r.x.to_degrees(), r.y.to_degrees(), r.z.to_degrees()],
            urscript: urscript_pose(flange_from_tool),
        }
    }
}

/// `p[x, y, z, rx, ry, rz]` in metres and radians, to the micrometre.
pub fn urscript_pose(pose: &Isometry3<f64>) -> String {
    let [x, y, z, rx, ry, rz] = crate::robot::ur_pose::to_metres(pose);
    format!("p[{x:.6}, {y:.6}, {z:.6}, {rx:.6}, {ry:.6}, {rz:.6}]")
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DeviationReport {
    pub position_mm: f64,
    pub axis_deg: f64,
}

impl From<TcfDeviation> for DeviationReport {
    fn from(d: TcfDeviation) -> Self {
        DeviationReport {
            position_mm: d.position_mm,
            axis_deg: d.axis_deg,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EstimateReport {
    pub tcf: TcfReport,
    pub deviation_from_reference: DeviationReport,
    /// Pose least squares only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub residual_rms_mm: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sigma_position_mm: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sigma_axis_deg: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub latency_ms: Option<f64>,
    /// Effective half-width of the tool across the X and Y beams, mm.
    pub half_width_mm: [f64; 2],
}

impl EstimateReport {
    fn new(e: &EstimateSummary) -> Self {
        EstimateReport {
            tcf: TcfReport::new(&e.flange_from_tool),
            deviation_from_reference: e.deviation.into(),
            residual_rms_mm: e.residual_rms_mm,
            sigma_position_mm: e.uncertainty.map(|u| u.axis_position_mm),
            sigma_axis_deg: e.uncertainty.map(|u| u.axis_direction_deg),
            latency_ms: e.latency_ms,
            half_width_mm: e.half_width_mm,
        }
    }
}

/// One estimator's answer, or why it has none.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum EstimatorOutcome {
    Estimate(Box<EstimateReport>),
    Failed { error: String },
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EstimatorsReport {
    pub pose_lsq: EstimatorOutcome,
    pub timing: EstimatorOutcome,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CircleReport {
    pub name: String,
    pub radius_mm: f64,
    pub direction: Direction,
    /// Flange height above the beam plane at the circle's centre, mm.
    pub flange_height_mm: f64,
    /// Cuts at constant speed on the X and Y beams.
    pub cuts: [usize; 2],
    pub chatter_bursts: [usize; 2],
    /// Where the tool crossed the beam plane (sensor x, y), mm; absent when unreadable.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub crossing_mm: Option<[f64; 2]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    pub duration_s: f64,
}

/// A calibration result as printed (`--json`) and stored in traces and sessions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CalibrationReport {
    pub kind: crate::procedure::CalibrationKind,
    pub applied_estimator: Estimator,
    pub tcf: TcfReport,
    pub deviation_from_reference: DeviationReport,
    /// Change from the TCF the robot had before the run.
    pub change_from_current: DeviationReport,
    /// Whether the robot's TCF was within the tolerance of the measured one.
    pub within_tolerance: bool,
    /// The tolerance of that verdict, on `change_from_current` (absent in files of older
    /// builds).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tolerance: Option<DeviationReport>,
    pub estimators: EstimatorsReport,
    /// Height above the beam plane at which each beam detects this tool's tip, mm.
    pub tip_detection_height_mm: [f64; 2],
    pub circles: Vec<CircleReport>,
    /// Robot time from the start of the first motion to the end of the last, s.
    pub cycle_time_s: f64,
    pub recalibrated_in_check: bool,
    pub fell_back_to_full: bool,
    pub warnings: Vec<String>,
}

impl CalibrationReport {
    pub fn new(r: &CalibrationResult) -> Self {
        let outcome = |e: &Option<EstimateSummary>, error: &Option<String>| match e {
            Some(e) => EstimatorOutcome::Estimate(Box::new(EstimateReport::new(e))),
            None => EstimatorOutcome::Failed {
                error: error.clone().unwrap_or_else(|| "not computed".into()),
            },
        };
        CalibrationReport {
            kind: r.kind,
            applied_estimator: r.applied,
            tcf: TcfReport::new(&r.flange_from_tool),
            deviation_from_reference: r.deviation.into(),
            change_from_current: r.change_from_current.into(),
            within_tolerance: r.within_tolerance,
            tolerance: Some(r.tolerance.into()),
            estimators: EstimatorsReport {
                pose_lsq: outcome(&r.pose_lsq, &r.pose_lsq_error),
                timing: outcome(&r.timing, &r.timing_error),
            },
            tip_detection_height_mm: r.tip_detection_height_mm,
            circles: r
                .circles
                .iter()
                .map(|c| CircleReport {
                    name: role_name(c.role),
                    radius_mm: c.radius_mm,
                    direction: c.direction,
                    flange_height_mm: c.flange_height_mm,
                    cuts: c.cuts,
                    chatter_bursts: c.chatter_bursts,
                    crossing_mm: c.crossing.as_ref().ok().map(|p| [p.x_mm, p.y_mm]),
                    error: c.crossing.as_ref().err().cloned(),
                    duration_s: c.duration_s,
                })
                .collect(),
            cycle_time_s: r.cycle_time_s,
            recalibrated_in_check: r.recalibrated_in_check,
            fell_back_to_full: r.fell_back_to_full,
            warnings: r.warnings.clone(),
        }
    }

    /// The readable table.
    pub fn table(&self) -> String {
        let v3 = |a: &[f64; 3]| {
            format!(
                "{} {} {}",
                num(a[0], 10, 4),
                num(a[1], 10, 4),
                num(a[2], 10, 4)
            )
        };
        let mut out = String::new();
        let kind = match self.kind {
            crate::procedure::CalibrationKind::Reference => "Reference tool calibration",
            crate::procedure::CalibrationKind::Full => "Tool recalibration",
            crate::procedure::CalibrationKind::Check => "Quick check",
        };
        out += &format!("{kind} ({} applied)\n", self.applied_estimator);
        out += &format!(
            "  {:<30}{}\n",
            "TCP in flange (mm)",
            v3(&self.tcf.position_mm)
        );
        out += &format!(
            "  {:<30}{}\n",
            "tool z axis in flange",
            v3(&self.tcf.z_axis)
        );
        out += &format!(
            "  {:<30}{}\n",
            "rotation vector (°)",
            v3(&self.tcf.rotation_vector_deg)
        );
        out += &format!("  {:<30}{}\n", "URScript", self.tcf.urscript);
        out += &format!(
            "  {:<30}{:.4} mm, {:.4}°\n",
            "deviation from reference",
            self.deviation_from_reference.position_mm,
            self.deviation_from_reference.axis_deg,
        );
        out += &format!(
            "  {:<30}{:.4} mm, {:.4}°  ({})\n",
            "change from current TCF",
            self.change_from_current.position_mm,
            self.change_from_current.axis_deg,
            if self.within_tolerance {
                "current TCF within tolerance"
            } else {
                "current TCF OUT OF TOLERANCE: apply the new one"
            }
        );
        if let Some(t) = &self.tolerance {
            out += &format!(
                "  {:<30}{:.4} mm, {:.4}°\n",
                "tolerance", t.position_mm, t.axis_deg
            );
        }
        out += &format!("  {:<30}{:.2} s\n", "cycle time", self.cycle_time_s);
        if self.recalibrated_in_check {
            out += "  the check found the tool out of tolerance and recalibrated it\n";
        }
        if self.fell_back_to_full {
            out += "  the check did not find the tool where its TCF says: full recalibration\n";
        }
        out += "\nBoth estimators                       TCP x      TCP y      TCP z   Δpos mm   Δaxis °\n";
        for (name, outcome) in [
            ("pose least squares", &self.estimators.pose_lsq),
            ("timing (edge arcs)", &self.estimators.timing),
        ] {
            match outcome {
                EstimatorOutcome::Estimate(e) => {
                    out += &format!(
                        "  {:<30}{} {:>9.4} {:>9.4}\n",
                        name,
                        v3(&e.tcf.position_mm),
                        e.deviation_from_reference.position_mm,
                        e.deviation_from_reference.axis_deg
                    );
                    if let (Some(rms), Some(sp), Some(sa), Some(l)) = (
                        e.residual_rms_mm,
                        e.sigma_position_mm,
                        e.sigma_axis_deg,
                        e.latency_ms,
                    ) {
                        out += &format!(
                            "  {:<30}residual RMS {rms:.4} mm, σ position {sp:.4} mm, σ axis {sa:.4}°, latency {l:.2} ms\n",
                            ""
                        );
                    }
                }
                EstimatorOutcome::Failed { error } => {
                    out += &format!("  {name:<30}no result: {error}\n")
                }
            }
        }
        out += "\nCircles                          R mm   dir  height mm  cuts X/Y   crossing x, y mm\n";
        for c in &self.circles {
            let crossing = match (&c.crossing_mm, &c.error) {
                (Some(p), _) => format!("{} {}", num(p[0], 8, 4), num(p[1], 8, 4)),
                (None, Some(e)) => format!("unreadable: {e}"),
                (None, None) => String::new(),
            };
            out += &format!(
                "  {:<30}{:>5.1}  {:>4} {:>9.2}   {:>3}/{:<3}   {}\n",
                c.name,
                c.radius_mm,
                match c.direction {
                    Direction::Ccw => "ccw",
                    Direction::Cw => "cw",
                },
                c.flange_height_mm,
                c.cuts[0],
                c.cuts[1],
                crossing
            );
        }
        for warning in &self.warnings {
            out += &format!("warning: {warning}\n");
        }
        out
    }
}

/// A number right-aligned in `width` with `decimals`, never "-0.0000": a value that rounds to
/// zero prints without a sign, so tables from the same data print the same.
pub fn num(value: f64, width: usize, decimals: usize) -> String {
    let text = format!("{value:.decimals$}");
    let text = match text.strip_prefix('-') {
        Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_owned(),
        _ => text,
    };
    format!("{text:>width$}")
}

/// A commissioned sensor frame and its perpendicularity check, as `tcfcal sensor-frame` and
/// `tcfcal analyze` print it (JSON keys documented in docs/formats.md).
#[derive(Debug, Serialize)]
pub struct SensorFrameReport {
    pub points_mm: PointsReport,
    pub origin_mm: [f64; 3],
    pub x_axis: [f64; 3],
    pub y_axis: [f64; 3],
    pub z_axis: [f64; 3],
    pub y_beam_direction: [f64; 3],
    pub epsilon_deg: f64,
    pub skew_mm: f64,
    pub plane_tilt_deg: f64,
    pub base_from_sensor: [[f64; 4]; 4],
    pub perpendicularity: PerpendicularityReport,
}

#[derive(Debug, Serialize)]
pub struct PointsReport {
    #[serde(rename = "A")]
    pub a: [f64; 3],
    #[serde(rename = "B")]
    pub b: [f64; 3],
    #[serde(rename = "C")]
    pub c: [f64; 3],
    #[serde(rename = "D")]
    pub d: [f64; 3],
}

#[derive(Debug, Serialize)]
pub struct PerpendicularityReport {
    pub verdict: PerpendicularityVerdict,
    pub epsilon_deviation_deg: f64,
    pub worst_delta_e_mm: f64,
    pub tolerance_mm: f64,
    pub offset_range_mm: f64,
    pub advice: String,
}

fn xyz(p: &Point3<f64>) -> [f64; 3] {
    [p.x, p.y, p.z]
}

fn unit(v: &Unit<Vector3<f64>>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

impl SensorFrameReport {
    pub fn new(points: &BeamPoints, frame: &SensorFrame, check: &PerpendicularityCheck) -> Self {
        let matrix = frame.base_from_sensor.to_homogeneous();
        let mut rows = [[0.0; 4]; 4];
        for (r, row) in rows.iter_mut().enumerate() {
            for (c, cell) in row.iter_mut().enumerate() {
                *cell = matrix[(r, c)];
            }
        }
        SensorFrameReport {
            points_mm: PointsReport {
                a: xyz(&points.a),
                b: xyz(&points.b),
                c: xyz(&points.c),
                d: xyz(&points.d),
            },
            origin_mm: xyz(&frame.origin()),
            x_axis: unit(&frame.x_axis()),
            y_axis: unit(&frame.y_axis()),
            z_axis: unit(&frame.z_axis()),
            y_beam_direction: unit(&frame.y_beam_direction),
            epsilon_deg: frame.epsilon_rad.to_degrees(),
            skew_mm: frame.skew_mm,
            plane_tilt_deg: frame.plane_tilt_rad().to_degrees(),
            base_from_sensor: rows,
            perpendicularity: PerpendicularityReport {
                verdict: check.verdict,
                epsilon_deviation_deg: check.deviation_deg,
                worst_delta_e_mm: check.worst_delta_e_mm,
                tolerance_mm: check.tolerance.delta_e_mm,
                offset_range_mm: check.tolerance.offset_range_mm,
                advice: check.advice.clone(),
            },
        }
    }

    /// The readable table for a technician.
    pub fn table(&self) -> String {
        let v = |a: &[f64; 3]| format!("{:>10.4} {:>10.4} {:>10.4}", a[0], a[1], a[2]);
        let p = &self.perpendicularity;
        let verdict = p.verdict.label();
        let mut out = String::new();
        out += "Beam points (base, mm)            x          y          z\n";
        for (name, point) in [
            ("A (X beam)", &self.points_mm.a),
            ("B (X beam)", &self.points_mm.b),
            ("C (Y beam)", &self.points_mm.c),
            ("D (Y beam)", &self.points_mm.d),
        ] {
            out += &format!("  {name:<28}{}\n", v(point));
        }
        out += "\nSensor frame (base)\n";
        out += &format!("  {:<28}{}\n", "origin M (mm)", v(&self.origin_mm));
        out += &format!("  {:<28}{}\n", "x axis n (X beam)", v(&self.x_axis));
        out += &format!("  {:<28}{}\n", "y axis o", v(&self.y_axis));
        out += &format!("  {:<28}{}\n", "z axis p (plane normal)", v(&self.z_axis));
        out += &format!(
            "  {:<28}{}\n",
            "Y beam direction m",
            v(&self.y_beam_direction)
        );
        out += &format!(
            "  {:<28}{:>10.4} °  ({:.2}′ from square)\n",
            "beam angle ε",
            self.epsilon_deg,
            p.epsilon_deviation_deg * 60.0
        );
        out += &format!("  {:<28}{:>10.4} mm\n", "skew |PQ|", self.skew_mm);
        out += &format!("  {:<28}{:>10.4} °\n", "plane tilt", self.plane_tilt_deg);
        out += "\nPerpendicularity check\n";
        out += &format!(
            "  {:<28}{:>10.4} mm  (tolerance {} mm over ±{} mm)\n",
            "worst |ΔE| uncorrected", p.worst_delta_e_mm, p.tolerance_mm, p.offset_range_mm
        );
        out += &format!("  {:<28}{verdict}\n", "verdict");
        out += &format!("  {:<28}{}\n", "what to do", p.advice);
        out
    }
}
