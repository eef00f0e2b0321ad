//! Poses as the teach pendant shows them: x, y, z in mm and a rotation vector rx, ry, rz in
//! radians (the TCP in the installation, the flange pose in the Move tab). Only the text form;
//! the six numbers and the RTDE form (metres) are [`tcfcal_core::robot::ur_pose`]'s.

use nalgebra::Isometry3;

/// Parses `x,y,z,rx,ry,rz` (mm and radians) into a pose.
pub fn parse_pose(text: &str) -> Result<Isometry3<f64>, String> {
    let numbers: Result<Vec<f64>, _> = text.split(',').map(|v| v.trim().parse::<f64>()).collect();
    match numbers {
        Ok(v) if v.len() == 6 && v.iter().all(|x| x.is_finite()) => {
            Ok(pose_from_values(&[v[0], v[1], v[2], v[3], v[4], v[5]]))
        }
        _ => Err(format!(
            "`{text}` is not six numbers x,y,z (mm),rx,ry,rz (rad) as the pendant shows a pose"
        )),
    }
}

/// The pose of six pendant values (mm, rotation vector in rad).
pub use crate::robot::ur_pose::from_values as pose_from_values;
/// The six pendant values of a pose (mm, rotation vector in rad).
pub use crate::robot::ur_pose::values_of as values_of_pose;

/// The text form `x,y,z,rx,ry,rz` of a pose, to 4 decimals (0.1 µm, 0.1 mrad is finer than
/// any TCF).
pub fn format_pose(pose: &Isometry3<f64>) -> String {
    let v = values_of_pose(pose);
    format!(
        "{:.4},{:.4},{:.4},{:.6},{:.6},{:.6}",
        v[0], v[1], v[2], v[3], v[4], v[5]
    )
}
