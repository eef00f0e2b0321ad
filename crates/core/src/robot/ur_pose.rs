//! UR's form of a pose, written once for every place that reads or writes it: six numbers
//! `[x, y, z, rx, ry, rz]`, the rotation a rotation vector in radians and the position in
//! metres (RTDE, URScript, the trace file) or, on the teach pendant, in mm. Inside tcfcal a
//! pose is an `Isometry3` in mm; the robot's own units appear only at these edges.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

/// A pose as UR writes it: metres and a rotation vector in radians.
pub type UrPose = [f64; 6];

/// The isometry of six values in their own length unit (the pendant's mm, or URScript's
/// metres for its pose arithmetic) and a rotation vector in radians.
pub fn from_values(v: &[f64; 6]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(v[0], v[1], v[2]),
        UnitQuaternion::from_scaled_axis(Vector3::new(v[3], v[4], v[5])),
    )
}

/// The six values of an isometry, in its own length unit and a rotation vector in radians.
pub fn values_of(pose: &Isometry3<f64>) -> [f64; 6] {
    let t = pose.translation.vector;
    let r = pose.rotation.scaled_axis();
    [t.x, t.y, t.z, r.x, r.y, r.z]
}

/// A UR pose (metres, rotation vector) as an isometry in mm.
pub fn from_metres(p: &UrPose) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(p[0] * 1000.0, p[1] * 1000.0, p[2] * 1000.0),
        UnitQuaternion::from_scaled_axis(Vector3::new(p[3], p[4], p[5])),
    )
}

/// An isometry in mm as a UR pose (metres, rotation vector).
pub fn to_metres(pose: &Isometry3<f64>) -> UrPose {
    let t = pose.translation.vector / 1000.0;
    let r = pose.rotation.scaled_axis();
    [t.x, t.y, t.z, r.x, r.y, r.z]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metres_and_mm_round_trip_and_the_rotation_vector_is_radians() {
        // A quarter turn about z, 0.5 m along x.
        let p: UrPose = [0.5, -0.25, 0.125, 0.0, 0.0, std::f64::consts::FRAC_PI_2];
        let pose = from_metres(&p);
        assert!((pose.translation.vector - Vector3::new(500.0, -250.0, 125.0)).norm() < 1e-12);
        assert!((pose.rotation * Vector3::x() - Vector3::y()).norm() < 1e-12);
        let back = to_metres(&pose);
        assert!(back.iter().zip(&p).all(|(a, b)| (a - b).abs() < 1e-12));
        let mm = values_of(&pose);
        assert!((mm[0] - 500.0).abs() < 1e-12 && (mm[5] - p[5]).abs() < 1e-12);
        assert_eq!(from_values(&mm).translation, pose.translation);
    }
}
