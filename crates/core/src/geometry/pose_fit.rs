//! The pose-based least-squares estimator (docs/method.md section 3.5): every beam edge says "the
//! tool's surface, carried by the flange pose at that instant, touches this beam's centre
//! line"; all edges together fit the tool axis (4 DOF), the effective half-width per beam
//! and the input latency, with residuals and parameter uncertainties.
//!
//! Needs neither constant speed nor a known radius nor motions parallel to the sensor.

use nalgebra::{DMatrix, DVector, Point3, SMatrix, Unit, Vector3};
use serde::{Deserialize, Serialize};

use super::pose_track::PoseTrack;
use super::sensor_frame::SensorFrame;
use super::tool_axis::ToolAxis;
use super::{Beam, GeometryError};

/// One input edge: which beam changed state, the controller time at which it was seen, and
/// the expected error of the touching condition it gives (its weight in the fit), mm.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BeamEdge {
    pub beam: Beam,
    pub time_s: f64,
    pub sigma_mm: f64,
}

/// The starting point of the fit (from the timing estimator or the reference tool).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseFitStart {
    pub axis: ToolAxis,
    pub half_width_mm: f64,
    pub latency_s: f64,
}

/// Parameters of the fit and of what it accepts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseFitSettings {
    /// Longest gap between two samples across which a pose is interpolated, s.
    pub max_sample_gap_s: f64,
    /// Iteration limit of the Levenberg–Marquardt solver.
    pub max_iterations: usize,
}

impl Default for PoseFitSettings {
    fn default() -> Self {
        PoseFitSettings {
            max_sample_gap_s: 0.03,
            max_iterations: 60,
        }
    }
}

/// One standard deviation of the fitted quantities.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseFitUncertainty {
    /// Of the axis position across the axis at the reference height, mm.
    pub axis_position_mm: f64,
    /// Of the axis direction, degrees.
    pub axis_direction_deg: f64,
    pub half_width_mm: [f64; 2],
    pub latency_ms: f64,
}

/// The result of the fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseFit {
    pub axis: ToolAxis,
    /// Effective half-width of the tool across the X and Y beams, mm.
    pub half_width_mm: [f64; 2],
    pub latency_s: f64,
    /// Root mean square of the edge residuals (distance from touching), mm.
    pub residual_rms_mm: f64,
    /// Root mean square of the residuals in units of their expected errors: about 1 when
    /// the edges agree as well as their timing allows, much more when something is wrong.
    pub normalized_rms: f64,
    /// Largest absolute edge residual, mm.
    pub residual_max_mm: f64,
    pub uncertainty: PoseFitUncertainty,
    /// Covariance of the parameters (x0, y0, g_x, g_y, w_X, w_Y, τ) (docs/method.md 3.5): the
    /// axis point at the reference height in mm, its slopes, the half-widths in mm, the
    /// latency in s.
    pub covariance: SMatrix<f64, 7, 7>,
    pub edges_used: usize,
    /// Edges set aside as outliers before the final fit.
    pub edges_rejected: usize,
    pub iterations: usize,
}

const PARAMETERS: usize = 7;

/// The model: parameters → tool axis in the flange frame, half-widths, latency.
struct Model<'a> {
    track: &'a PoseTrack,
    edges: &'a [BeamEdge],
    /// Height along flange z at which the axis point is parametrised (the gauge choice).
    reference_z: f64,
    max_gap_s: f64,
    beam_lines: [(Point3<f64>, Unit<Vector3<f64>>); 2],
}

impl Model<'_> {
    fn axis(&self, theta: &DVector<f64>) -> ToolAxis {
        ToolAxis {
            point_in_flange: Point3::new(theta[0], theta[1], self.reference_z),
            direction_in_flange: Unit::new_normalize(Vector3::new(theta[2], theta[3], 1.0)),
        }
    }

    fn residuals(&self, theta: &DVector<f64>) -> Option<DVector<f64>> {
        let axis = self.axis(theta);
        let latency = theta[6];
        let mut out = DVector::zeros(self.edges.len());
        for (slot, edge) in out.iter_mut().zip(self.edges) {
            let base_from_flange = self.track.at(edge.time_s - latency, self.max_gap_s)?;
            let point = base_from_flange * axis.point_in_flange;
            let direction = base_from_flange.rotation * axis.direction_in_flange.into_inner();
            let index = match edge.beam {
                Beam::X => 0,
                Beam::Y => 1,
            };
            let (beam_point, beam_direction) = &self.beam_lines[index];
            let normal = direction.cross(beam_direction);
            let norm = normal.norm();
            if norm < 1e-6 {
                return None;
            }
            let distance = (point - beam_point).dot(&normal) / norm;
            *slot = (distance.abs() - theta[4 + index]) / edge.sigma_mm;
        }
        Some(out)
    }

    fn jacobian(&self, theta: &DVector<f64>) -> Option<DMatrix<f64>> {
        // Central differences; steps sized to each parameter's scale (mm, slope, s).
        let steps = [1e-6, 1e-6, 1e-8, 1e-8, 1e-6, 1e-6, 1e-7];
        let mut jacobian = DMatrix::zeros(self.edges.len(), PARAMETERS);
        for (k, step) in steps.iter().enumerate() {
            let mut plus = theta.clone();
            plus[k] += step;
            let mut minus = theta.clone();
            minus[k] -= step;
            let column = (self.residuals(&plus)? - self.residuals(&minus)?) / (2.0 * step);
            jacobian.set_column(k, &column);
        }
        Some(jacobian)
    }
}

/// The sensor's two beam lines in the base frame: a point and the direction of each.
pub fn beam_lines(frame: &SensorFrame) -> [(Point3<f64>, Unit<Vector3<f64>>); 2] {
    let to_base = &frame.base_from_sensor;
    [
        (
            to_base * Point3::new(0.0, 0.0, frame.x_beam_height_mm),
            frame.x_axis(),
        ),
        (
            to_base * Point3::new(0.0, 0.0, frame.y_beam_height_mm),
            frame.y_beam_direction,
        ),
    ]
}

/// Largest share of edges the fit may set aside as outliers.
pub const MAX_OUTLIER_SHARE: f64 = 0.1;
/// An edge whose residual exceeds this many robust standard deviations is an outlier (a
/// glitch merged into a switch, a sample lost at the edge).
pub const OUTLIER_SIGMAS: f64 = 5.0;

/// Fits the tool axis, half-widths and latency to the edges, robustly: edges that disagree
/// with the first fit by more than [`OUTLIER_SIGMAS`] are set aside (at most
/// [`MAX_OUTLIER_SHARE`] of them) and the fit is repeated without them.
pub fn fit_pose_edges(
    frame: &SensorFrame,
    track: &PoseTrack,
    edges: &[BeamEdge],
    start: &PoseFitStart,
    settings: &PoseFitSettings,
) -> Result<PoseFit, GeometryError> {
    let (first, residuals) = fit_once(frame, track, edges, start, settings)?;
    // A robust scale: the median absolute residual, in units of the expected errors.
    let mut magnitudes: Vec<f64> = residuals.iter().map(|r| r.abs()).collect();
    magnitudes.sort_by(f64::total_cmp);
    let scale = (1.4826 * magnitudes[magnitudes.len() / 2]).max(1.0);
    let inliers: Vec<BeamEdge> = edges
        .iter()
        .zip(&residuals)
        .filter(|(_, r)| r.abs() <= OUTLIER_SIGMAS * scale)
        .map(|(e, _)| *e)
        .collect();
    let rejected = edges.len() - inliers.len();
    if rejected == 0 {
        return Ok(first);
    }
    if rejected as f64 > MAX_OUTLIER_SHARE * edges.len() as f64 {
        return Err(GeometryError::OutOfRange {
            what: "the share of edges that disagree with the others",
            value: rejected as f64 / edges.len() as f64,
            requirement: "at most 10 %: the beam signals are too disturbed to trust",
        });
    }
    let restart = PoseFitStart {
        axis: first.axis,
        half_width_mm: 0.5 * (first.half_width_mm[0] + first.half_width_mm[1]),
        latency_s: first.latency_s,
    };
    let (mut fit, _) = fit_once(frame, track, &inliers, &restart, settings)?;
    fit.edges_rejected = rejected;
    Ok(fit)
}

fn fit_once(
    frame: &SensorFrame,
    track: &PoseTrack,
    edges: &[BeamEdge],
    start: &PoseFitStart,
    settings: &PoseFitSettings,
) -> Result<(PoseFit, Vec<f64>), GeometryError> {
    if edges.len() < 4 * PARAMETERS {
        return Err(GeometryError::TooFewValues {
            what: "the pose fit",
            min: 4 * PARAMETERS,
            got: edges.len(),
        });
    }
    if edges
        .iter()
        .any(|e| !(e.sigma_mm > 0.0 && e.sigma_mm.is_finite() && e.time_s.is_finite()))
    {
        return Err(GeometryError::OutOfRange {
            what: "an edge's time or expected error",
            value: f64::NAN,
            requirement: "finite, and the error positive",
        });
    }
    for beam in [Beam::X, Beam::Y] {
        let count = edges.iter().filter(|e| e.beam == beam).count();
        if count < 4 {
            return Err(GeometryError::TooFewCuts {
                beam,
                cuts: count / 2,
                advice: "the pose fit needs both beams cut on every circle",
            });
        }
    }
    let direction = start.axis.direction_in_flange;
    if direction.z < 0.5 {
        return Err(GeometryError::OutOfRange {
            what: "the starting tool axis' z component in the flange frame",
            value: direction.z,
            requirement: "above 0.5 (a tool pointing away from the flange)",
        });
    }
    // Put the starting axis point at the reference height, on the same line.
    let reference_z = start.axis.point_in_flange.z;
    let model = Model {
        track,
        edges,
        reference_z,
        max_gap_s: settings.max_sample_gap_s,
        beam_lines: beam_lines(frame),
    };
    let mut theta = DVector::from_vec(vec![
        start.axis.point_in_flange.x,
        start.axis.point_in_flange.y,
        direction.x / direction.z,
        direction.y / direction.z,
        start.half_width_mm,
        start.half_width_mm,
        start.latency_s,
    ]);
    let outside = || GeometryError::OutOfRange {
        what: "an edge time",
        value: f64::NAN,
        requirement: "inside the recorded samples with no gap: record the whole motion",
    };
    let mut residuals = model.residuals(&theta).ok_or_else(outside)?;
    let mut cost = residuals.norm_squared();
    let mut lambda = 1e-3;
    let mut iterations = 0;
    for _ in 0..settings.max_iterations {
        iterations += 1;
        let jacobian = model.jacobian(&theta).ok_or_else(outside)?;
        let jtj = jacobian.transpose() * &jacobian;
        let jtr = jacobian.transpose() * &residuals;
        let mut improved = false;
        let mut converged = false;
        for _ in 0..12 {
            let mut damped = jtj.clone();
            for k in 0..PARAMETERS {
                damped[(k, k)] += lambda * jtj[(k, k)].max(1e-12);
            }
            let Some(step) = damped.lu().solve(&(-&jtr)) else {
                lambda *= 10.0;
                continue;
            };
            let candidate = &theta + &step;
            if let Some(candidate_residuals) = model.residuals(&candidate) {
                let candidate_cost = candidate_residuals.norm_squared();
                if candidate_cost <= cost {
                    converged = step.norm() < 1e-11 || cost - candidate_cost < 1e-20;
                    theta = candidate;
                    residuals = candidate_residuals;
                    cost = candidate_cost;
                    lambda = (lambda * 0.3).max(1e-12);
                    improved = true;
                    break;
                }
            }
            lambda *= 10.0;
        }
        if converged || !improved || cost < 1e-26 {
            break;
        }
    }
    for (k, what) in [
        (4, "the X beam's half-width (mm)"),
        (5, "the Y beam's half-width (mm)"),
    ] {
        if theta[k] <= 0.0 {
            return Err(GeometryError::OutOfRange {
                what,
                value: theta[k],
                requirement: "positive: the edges do not fit a tool of any width",
            });
        }
    }
    let m = edges.len();
    let jacobian = model.jacobian(&theta).ok_or_else(outside)?;
    let dof = (m - PARAMETERS) as f64;
    let variance = cost / dof;
    let covariance =
        (jacobian.transpose() * &jacobian)
            .try_inverse()
            .ok_or(GeometryError::OutOfRange {
                what: "the pose fit's information matrix",
                value: 0.0,
                requirement: "invertible: circles in both directions at two heights are needed",
            })?
            * variance;
    let sd = |k: usize| covariance[(k, k)].max(0.0).sqrt();
    let axis = model.axis(&theta);
    let in_mm: Vec<f64> = residuals
        .iter()
        .zip(edges)
        .map(|(r, e)| r * e.sigma_mm)
        .collect();
    let fit = PoseFit {
        axis,
        half_width_mm: [theta[4], theta[5]],
        latency_s: theta[6],
        residual_rms_mm: (in_mm.iter().map(|r| r * r).sum::<f64>() / m as f64).sqrt(),
        normalized_rms: (cost / m as f64).sqrt(),
        residual_max_mm: in_mm.iter().fold(0.0, |a, r| a.max(r.abs())),
        uncertainty: PoseFitUncertainty {
            axis_position_mm: sd(0).hypot(sd(1)),
            axis_direction_deg: sd(2).hypot(sd(3)).atan().to_degrees(),
            half_width_mm: [sd(4), sd(5)],
            latency_ms: sd(6) * 1e3,
        },
        covariance: SMatrix::<f64, 7, 7>::from_fn(|i, j| covariance[(i, j)]),
        edges_used: m,
        edges_rejected: 0,
        iterations,
    };
    Ok((fit, residuals.iter().copied().collect()))
}
