//! The commissioned sensor: the points A to D, the sensor frame they give and its
//! perpendicularity check, as the rest of the job uses them.

use nalgebra::Point3;

use crate::geometry::{
    BeamPoints, FrameSigma, GeometryError, PerpendicularityCheck, PerpendicularityTolerance,
    SensorFrame, check_perpendicularity, frame_sigma,
};
use crate::procedure::CommissioningResult;

use super::MeasuredFor;

/// How well each coordinate of a commissioned point is known, 1σ, mm: the reported pose's
/// noise floor (docs/method.md 3.5), which a single edge carries; every point is the mean of
/// two edges or more, so this bounds it from above.
pub const POINT_SIGMA_MM: f64 = crate::procedure::POSE_NOISE_FLOOR_MM;

/// How far apart two sensor frames are, and how far two commissionings of one sensor that
/// has not moved may be: three standard deviations of their difference.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameDifference {
    /// Between the origins M, mm.
    pub origin_mm: f64,
    /// Between the beam angles ε, degrees.
    pub epsilon_deg: f64,
    pub origin_limit_mm: f64,
    pub epsilon_limit_deg: f64,
}

impl FrameDifference {
    /// More apart than one sensor commissioned twice would be (a NaN counts as apart).
    pub fn beyond_uncertainty(&self) -> bool {
        !(self.origin_mm <= self.origin_limit_mm && self.epsilon_deg <= self.epsilon_limit_deg)
    }

    /// "origin 9.512 mm apart (at most 0.064 mm), ε 9.511° (at most 0.146°)".
    pub fn describe(&self) -> String {
        format!(
            "origins {:.3} mm apart (one sensor commissioned twice: at most {:.3} mm), ε {:.3}° apart (at most {:.3}°)",
            self.origin_mm, self.origin_limit_mm, self.epsilon_deg, self.epsilon_limit_deg
        )
    }
}

/// Why stored points A to D give no commissioned sensor.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CommissionedError {
    #[error("the stored points A to D give no sensor frame: {0}")]
    NoFrame(GeometryError),
    #[error("the perpendicularity check failed: {0}")]
    Perpendicularity(GeometryError),
}

/// The commissioned sensor.
#[derive(Debug, Clone, PartialEq)]
pub struct Commissioned {
    /// A, B, C, D in the base frame, mm.
    pub points: [Point3<f64>; 4],
    pub frame: SensorFrame,
    pub perpendicularity: PerpendicularityCheck,
    pub pin_detection_height_mm: [f64; 2],
    /// The cell and sensor it was measured for.
    pub measured_for: MeasuredFor,
}

impl Commissioned {
    pub fn from_result(result: &CommissioningResult, measured_for: MeasuredFor) -> Self {
        Commissioned {
            points: result.points.to_array(),
            frame: result.frame,
            perpendicularity: result.perpendicularity.clone(),
            pin_detection_height_mm: result.pin_detection_height_mm,
            measured_for,
        }
    }

    /// The frame's spread from its points ([`POINT_SIGMA_MM`] each); none for points that
    /// give no frame.
    pub fn sigma(&self) -> FrameSigma {
        frame_sigma(&BeamPoints::from_array(self.points), POINT_SIGMA_MM).unwrap_or(FrameSigma {
            origin_mm: 0.0,
            epsilon_rad: 0.0,
        })
    }

    /// How far this frame is from `other`, against what the two frames' spreads allow.
    pub fn difference_from(&self, other: &Commissioned) -> FrameDifference {
        let (a, b) = (self.sigma(), other.sigma());
        FrameDifference {
            origin_mm: (self.frame.origin() - other.frame.origin()).norm(),
            epsilon_deg: (self.frame.epsilon_rad - other.frame.epsilon_rad)
                .abs()
                .to_degrees(),
            origin_limit_mm: 3.0 * a.origin_mm.hypot(b.origin_mm),
            epsilon_limit_deg: 3.0 * a.epsilon_rad.hypot(b.epsilon_rad).to_degrees(),
        }
    }

    /// Rebuilds the frame and the check from stored points (a reopened session).
    pub fn from_points(
        points: [Point3<f64>; 4],
        pin_detection_height_mm: [f64; 2],
        measured_for: MeasuredFor,
    ) -> Result<Self, CommissionedError> {
        let beam_points = crate::geometry::BeamPoints::from_array(points);
        let frame = SensorFrame::from_points(&beam_points).map_err(CommissionedError::NoFrame)?;
        let perpendicularity =
            check_perpendicularity(&frame, &PerpendicularityTolerance::default())
                .map_err(CommissionedError::Perpendicularity)?;
        Ok(Commissioned {
            points,
            frame,
            perpendicularity,
            pin_detection_height_mm,
            measured_for,
        })
    }
}
