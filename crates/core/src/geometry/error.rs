//! The one error type of the geometry core: every degenerate input ends here.

use nalgebra::{Point3, Vector3};
use thiserror::Error;

use super::Beam;

/// Why a geometric computation cannot give a trustworthy answer.
///
/// Messages are written for the technician: they say what is wrong and what to do.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum GeometryError {
    /// A point farther from the robot's base than any robot cell.
    #[error(
        "{what} is {distance_mm:.0} mm from the robot's base, farther than any robot cell \
         ({} m): the numbers are probably in other units than the file says (\"m\" on values in mm?)",
        MAX_CELL_MM / 1000.0
    )]
    FarFromBase {
        what: &'static str,
        distance_mm: f64,
    },

    /// Every point within a few mm of the robot's base, where no sensor can be: metres in a
    /// file that says mm.
    #[error(
        "the points look like metres: all four are within {farthest_mm:.3} mm of the robot's \
         base, where no sensor can be; the file says \"mm\" but holds metres: write \
         \"units\": \"m\" or give the values in mm as the pendant shows them"
    )]
    LooksLikeMetres { farthest_mm: f64 },

    /// An input number is NaN or infinite.
    #[error("{what} is not a finite number")]
    NonFinite { what: &'static str },

    /// A parameter is outside the range where the computation means anything.
    #[error("{what} is {value} but must be {requirement}")]
    OutOfRange {
        what: &'static str,
        value: f64,
        requirement: &'static str,
    },

    /// Two points that must be well apart are (nearly) the same.
    #[error("{what} are only {distance_mm:.3} mm apart (at least {min_mm} mm needed): {advice}")]
    PointsTooClose {
        what: &'static str,
        distance_mm: f64,
        min_mm: f64,
        advice: &'static str,
    },

    /// The two beams are parallel or nearly so: they do not define a crossing.
    #[error(
        "the beams are only {angle_deg:.2}° apart (at least {min_deg}° needed): check that A, B \
         were captured on the X beam and C, D on the Y beam"
    )]
    BeamsNearlyParallel { angle_deg: f64, min_deg: f64 },

    /// A circle did not cut a beam often enough to measure a revolution.
    #[error(
        "the {beam} beam was cut {cuts} times on the circle, at least 3 are needed (two cuts \
         per revolution and the first again): {advice}"
    )]
    TooFewCuts {
        beam: Beam,
        cuts: usize,
        advice: &'static str,
    },

    /// The tool never cleared a beam on one of its sides during the circle.
    #[error(
        "the tool never passed the {beam} beam on its {side} side: the circle is too small for \
         the tool's offset; increase the radius or centre the circle nearer the beam crossing"
    )]
    NoClearArc { beam: Beam, side: BeamSide },

    /// Edge times that cannot come from a tool moving on a circle.
    #[error("the {beam} beam's cuts are inconsistent with a circle: {reason}")]
    InconsistentCuts { beam: Beam, reason: String },

    /// The revolution period measured on the cuts varies too much.
    #[error(
        "the speed along the circle was not constant: the revolution period varied by \
         {spread_percent:.1} % (at most {max_percent} %); measure on a revolution after the \
         acceleration ramp and keep the speed override fixed"
    )]
    SpeedNotConstant {
        spread_percent: f64,
        max_percent: f64,
    },

    /// The tool axis is (nearly) parallel to the beam plane.
    #[error(
        "the tool axis is only {angle_deg:.1}° from the beam plane: it must cross the plane \
         steeply (at least {min_deg}°)"
    )]
    AxisAlongPlane { angle_deg: f64, min_deg: f64 },

    /// A rotation between opposite directions is not unique.
    #[error("the {what} point in opposite directions: the tool axis is flipped")]
    OppositeDirections { what: &'static str },

    /// Too few results to compute a statistic.
    #[error("{what} needs at least {min} values, got {got}")]
    TooFewValues {
        what: &'static str,
        min: usize,
        got: usize,
    },
}

/// Which side of a beam, seen in the beam plane: positive is the sensor's +y side for the X
/// beam and the +x side for the Y beam.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BeamSide {
    Positive,
    Negative,
}

impl std::fmt::Display for BeamSide {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            BeamSide::Positive => "positive",
            BeamSide::Negative => "negative",
        })
    }
}

/// No point of a robot cell is farther than this from the robot's base, mm.
pub const MAX_CELL_MM: f64 = 10_000.0;

/// Returns `Ok(value)` if it is finite, the `NonFinite` error naming it otherwise.
pub(crate) fn finite(value: f64, what: &'static str) -> Result<f64, GeometryError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(GeometryError::NonFinite { what })
    }
}

pub(crate) fn finite_point(
    point: &Point3<f64>,
    what: &'static str,
) -> Result<Point3<f64>, GeometryError> {
    if point.iter().all(|c| c.is_finite()) {
        Ok(*point)
    } else {
        Err(GeometryError::NonFinite { what })
    }
}

pub(crate) fn finite_vector(
    vector: &Vector3<f64>,
    what: &'static str,
) -> Result<Vector3<f64>, GeometryError> {
    if vector.iter().all(|c| c.is_finite()) {
        Ok(*vector)
    } else {
        Err(GeometryError::NonFinite { what })
    }
}
