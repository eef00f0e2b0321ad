//! How well a sensor frame is known from its points: the spread of the origin M and of the
//! beam angle ε that points known to σ per coordinate give, propagated to first order through
//! [`SensorFrame::from_points`] (docs/method.md 1.2), so that two commissionings of one sensor
//! can be told apart from two sensors.

use super::{BeamPoints, GeometryError, SensorFrame};

/// One standard deviation of a commissioned frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameSigma {
    /// Of the origin M: the root of the expected squared distance from the true M, mm.
    pub origin_mm: f64,
    /// Of the beam angle ε, radians.
    pub epsilon_rad: f64,
}

/// The step of the numerical derivatives, mm: far above rounding, far below any point's
/// uncertainty (the frame is smooth at this scale).
const STEP_MM: f64 = 1e-4;

/// The spread of the frame of `points` when each coordinate of each point is off by an
/// independent error of `point_sigma_mm` (1σ): `σ² = Σ (∂q/∂pᵢ)² σ_p²` over the twelve
/// coordinates, the derivatives by central differences of the frame's own construction.
pub fn frame_sigma(points: &BeamPoints, point_sigma_mm: f64) -> Result<FrameSigma, GeometryError> {
    SensorFrame::from_points(points)?;
    let mut origin_sq = 0.0;
    let mut epsilon_sq = 0.0;
    for point in 0..4 {
        for axis in 0..3 {
            let moved = |by: f64| {
                let mut p = points.to_array();
                p[point][axis] += by;
                SensorFrame::from_points(&BeamPoints::from_array(p))
            };
            let (plus, minus) = (moved(STEP_MM)?, moved(-STEP_MM)?);
            let d_origin = (plus.origin() - minus.origin()) / (2.0 * STEP_MM);
            let d_epsilon = (plus.epsilon_rad - minus.epsilon_rad) / (2.0 * STEP_MM);
            origin_sq += d_origin.norm_squared();
            epsilon_sq += d_epsilon * d_epsilon;
        }
    }
    Ok(FrameSigma {
        origin_mm: origin_sq.sqrt() * point_sigma_mm,
        epsilon_rad: epsilon_sq.sqrt() * point_sigma_mm,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Point3;

    /// A square sensor: A, B on the X beam 25 mm either side of M, C, D on the Y beam.
    fn square() -> BeamPoints {
        BeamPoints::from_array([
            Point3::new(-25.0, 0.0, 0.0),
            Point3::new(25.0, 0.0, 0.0),
            Point3::new(0.0, -25.0, 0.0),
            Point3::new(0.0, 25.0, 0.0),
        ])
    }

    #[test]
    fn a_square_sensor_by_hand() {
        // Each beam's direction turns with its two points' across-beam errors over the 50 mm
        // between them, √2 σ / 50; ε is the difference of the two directions: 2σ / 50.
        let s = frame_sigma(&square(), 0.01).expect("frame");
        assert!((s.epsilon_rad - 2.0 * 0.01 / 50.0).abs() < 1e-9, "{s:?}");
        // M: in the plane, each coordinate is where the other beam lies, the mean of that
        // beam's two points' across errors (σ/√2); its height is the mean of the four z
        // (σ/2). √(σ²/2 + σ²/2 + σ²/4) = √1.25 σ.
        assert!((s.origin_mm - 1.25_f64.sqrt() * 0.01).abs() < 1e-9, "{s:?}");
    }

    #[test]
    fn the_spread_scales_with_the_points() {
        let a = frame_sigma(&square(), 0.01).expect("frame");
        let b = frame_sigma(&square(), 0.02).expect("frame");
        assert!((b.origin_mm - 2.0 * a.origin_mm).abs() < 1e-12);
        assert!((b.epsilon_rad - 2.0 * a.epsilon_rad).abs() < 1e-12);
    }
}
