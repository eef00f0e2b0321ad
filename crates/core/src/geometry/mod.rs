//! Pure calibration maths of the cross-laser method (docs/method.md sections 1 to 4).
//!
//! No I/O, no clocks, no threads. Lengths are millimetres, angles radians, times seconds.
//! Frames are named in the variable names: `base_from_sensor` maps sensor coordinates to
//! base coordinates. Every degenerate input is a [`GeometryError`], never a NaN or a panic.

mod beam_point;
mod circle;
mod deviation;
mod error;
mod frame_uncertainty;
mod oblique;
mod orientation;
mod pose_fit;
mod pose_track;
mod sensor_frame;
mod tcp;
mod tool_axis;

pub use beam_point::{BeamPointCaptures, MIN_SWEEP_MM, SweepCapture};
pub use circle::{
    BeamReading, CircleCuts, CircleReading, Cut, Direction, MAX_PERIOD_SPREAD_PERCENT,
    PhaseReference, cut_midpoint_reading, edge_arc_distance_sigma, edge_arc_reading,
    positive_normal_angle, wrap_angle,
};
pub use deviation::{TcfDeviation, repeatability_mm};
pub use error::{BeamSide, GeometryError, MAX_CELL_MM};
pub use frame_uncertainty::{FrameSigma, frame_sigma};
pub use oblique::{
    BeamDistances, PerpendicularityCheck, PerpendicularityTolerance, PerpendicularityVerdict,
    PlanePoint, check_perpendicularity, delta_e_mm, worst_delta_e_mm,
};
pub use orientation::{AxisTilt, keep_twist, least_turn};
pub use pose_fit::{
    BeamEdge, PoseFit, PoseFitSettings, PoseFitStart, PoseFitUncertainty, beam_lines,
    fit_pose_edges,
};
pub use pose_track::PoseTrack;
pub use sensor_frame::{
    BeamPoints, JogPoint, METRES_LIKE_MM, MIN_BEAM_ANGLE_DEG, MIN_POINT_SPACING_MM, SensorFrame,
};
pub use tcp::{Twist, flange_from_tool, tip_height, tool_tip};
pub use tool_axis::{
    CircleAtHeight, MAX_ORIENTATION_CHANGE_DEG, MIN_AXIS_ANGLE_TO_PLANE_DEG, MIN_HEIGHT_STEP_MM,
    ToolAxis, tool_axis_from_two_circles,
};

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// The angle between two directions, radians in [0, π]; precise near 0 and π, unlike
/// `acos` of the dot product, which loses half the digits there.
pub fn angle_between(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    a.cross(b).norm().atan2(a.dot(b))
}

/// One of the sensor's two beams.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Beam {
    X,
    Y,
}

impl Beam {
    /// Both beams, X first.
    pub const BOTH: [Beam; 2] = [Beam::X, Beam::Y];

    /// 0 for X, 1 for Y: for arrays indexed by beam.
    pub fn index(self) -> usize {
        match self {
            Beam::X => 0,
            Beam::Y => 1,
        }
    }
}

impl std::fmt::Display for Beam {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Beam::X => "X",
            Beam::Y => "Y",
        })
    }
}
