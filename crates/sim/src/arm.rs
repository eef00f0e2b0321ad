//! What a real arm does that its joint encoders do not report: lost motion on reversals,
//! warm-up drift, a kinematic error that varies over the workspace and with orientation, and
//! vibration after accelerations (docs/scenarios.md, "The errors of a real arm").
//!
//! Each moves the true flange away from the pose the controller reports, so the beams see the
//! tool where the reported pose does not put it. All are computed from the commanded path at
//! the controller ticks (never from noise), so a scenario without them gives the same samples
//! bit for bit as before they existed.

use nalgebra::{Isometry3, Matrix3, Point3, UnitQuaternion, Vector3};
use serde::Deserialize;

/// The arm's hidden errors in a scenario file (`[arm.*]`); every part is optional.
#[derive(Debug, Clone, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmSpec {
    pub lost_motion: Option<LostMotionSpec>,
    pub drift: Option<DriftSpec>,
    pub kinematic_error: Option<KinematicErrorSpec>,
    pub vibration: Option<VibrationSpec>,
}

/// Lost motion on a reversal of direction (gear backlash, servo hysteresis), per base axis.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LostMotionSpec {
    /// Travel of the commanded flange, per base axis x, y, z, that is lost after the motion
    /// along that axis reverses, mm: the true flange lags the reported one by half of it,
    /// against the direction of travel.
    pub play_mm: [f64; 3],
}

/// Warm-up drift: the flange moves away from where the kinematic model puts it as the arm's
/// joints and links warm, approaching `amplitude_mm` exponentially.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DriftSpec {
    /// Drift from a cold arm to a warm one, base x, y, z, mm.
    pub amplitude_mm: [f64; 3],
    /// Time constant of the warm-up, s.
    pub time_constant_s: f64,
    /// How long the arm has been running when the cell's clock starts, s (0: cold).
    #[serde(default)]
    pub warm_for_s: f64,
}

/// The kinematic model's error (joint offsets, link lengths): a rigid part, which cancels
/// because the same arm measures the sensor and the tool, and its first-order variation over
/// the workspace and with the flange's orientation, which does not.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KinematicErrorSpec {
    /// Position error at the robot's start pose, base x, y, z, mm.
    pub offset_mm: [f64; 3],
    /// Orientation error at the start pose, a rotation vector about base x, y, z, degrees,
    /// acting on the whole workspace as a rigid turn about the start position.
    #[serde(default)]
    pub rotation_deg: [f64; 3],
    /// Change of the position error per metre of flange travel: row i is the error along
    /// base axis i per metre along base x, y, z, mm/m.
    #[serde(default)]
    pub gradient_mm_per_m: [[f64; 3]; 3],
    /// Change of the position error per degree the flange is turned from its start
    /// orientation: row i is the error along base axis i per degree about base x, y, z, mm/°.
    #[serde(default)]
    pub turn_mm_per_deg: [[f64; 3]; 3],
    /// Change of the orientation error per degree of turn: row i is the error about base
    /// axis i per degree about base x, y, z, °/°.
    #[serde(default)]
    pub turn_deg_per_deg: [[f64; 3]; 3],
}

/// The arm's and the tool's lowest structural modes, excited by the commanded acceleration.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VibrationSpec {
    /// Natural frequency of the mode along base x, y, z, Hz.
    pub frequency_hz: [f64; 3],
    /// Damping ratio of the modes (fraction of critical damping).
    pub damping_ratio: f64,
    /// Deflection of the flange under a steady acceleration of 1 m/s² along base x, y, z, mm;
    /// a sudden change of acceleration by that much starts an oscillation of this amplitude.
    pub deflection_mm_per_m_s2: [f64; 3],
}

impl ArmSpec {
    /// Whether no error is modelled.
    pub fn is_empty(&self) -> bool {
        self.lost_motion.is_none()
            && self.drift.is_none()
            && self.kinematic_error.is_none()
            && self.vibration.is_none()
    }

    /// Checks every value's range; the error names the field.
    pub fn check(&self) -> Result<(), (&'static str, String)> {
        let within = |field: &'static str, v: f64, lo: f64, hi: f64| {
            if v.is_finite() && v >= lo && v <= hi {
                Ok(())
            } else {
                Err((field, format!("is {v}; it must be between {lo} and {hi}")))
            }
        };
        if let Some(l) = &self.lost_motion {
            for v in l.play_mm {
                within("arm.lost_motion.play_mm", v, 0.0, 5.0)?;
            }
        }
        if let Some(d) = &self.drift {
            for v in d.amplitude_mm {
                within("arm.drift.amplitude_mm", v, -5.0, 5.0)?;
            }
            within("arm.drift.time_constant_s", d.time_constant_s, 1.0, 1e6)?;
            within("arm.drift.warm_for_s", d.warm_for_s, 0.0, 1e7)?;
        }
        if let Some(k) = &self.kinematic_error {
            for v in k.offset_mm {
                within("arm.kinematic_error.offset_mm", v, -20.0, 20.0)?;
            }
            for v in k.rotation_deg {
                within("arm.kinematic_error.rotation_deg", v, -2.0, 2.0)?;
            }
            for row in k.gradient_mm_per_m {
                for v in row {
                    within("arm.kinematic_error.gradient_mm_per_m", v, -20.0, 20.0)?;
                }
            }
            for row in k.turn_mm_per_deg {
                for v in row {
                    within("arm.kinematic_error.turn_mm_per_deg", v, -0.5, 0.5)?;
                }
            }
            for row in k.turn_deg_per_deg {
                for v in row {
                    within("arm.kinematic_error.turn_deg_per_deg", v, -0.05, 0.05)?;
                }
            }
        }
        if let Some(v) = &self.vibration {
            for f in v.frequency_hz {
                within("arm.vibration.frequency_hz", f, 0.5, 500.0)?;
            }
            within("arm.vibration.damping_ratio", v.damping_ratio, 0.001, 0.9)?;
            for d in v.deflection_mm_per_m_s2 {
                within("arm.vibration.deflection_mm_per_m_s2", d, 0.0, 1.0)?;
            }
        }
        Ok(())
    }
}

/// How far the true flange is from the pose the controller reports: a translation (base, mm)
/// and a small turn (rotation vector, base, rad) applied to the reported orientation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HiddenError {
    pub translation_mm: Vector3<f64>,
    pub rotation: Vector3<f64>,
}

impl HiddenError {
    /// `seen` (the pose the encoders report, noise-free) moved to where the flange truly is.
    pub fn apply(&self, seen: &Isometry3<f64>) -> Isometry3<f64> {
        let mut pose = *seen;
        pose.translation.vector += self.translation_mm;
        if self.rotation != Vector3::zeros() {
            pose.rotation = UnitQuaternion::from_scaled_axis(self.rotation) * pose.rotation;
        }
        pose
    }

    /// The error a fraction `a` of the way from `self` to `next` (within one tick).
    pub fn lerp(&self, next: &HiddenError, a: f64) -> HiddenError {
        HiddenError {
            translation_mm: self.translation_mm + (next.translation_mm - self.translation_mm) * a,
            rotation: self.rotation + (next.rotation - self.rotation) * a,
        }
    }
}

/// A damped mode per axis, stepped exactly for an acceleration held over each tick.
#[derive(Debug, Clone)]
struct Modes {
    /// Per axis: the 2×2 state transition and the input vector for one tick.
    phi: [[[f64; 2]; 2]; 3],
    gamma: [[f64; 2]; 3],
    state: [[f64; 2]; 3],
}

impl Modes {
    fn new(spec: &VibrationSpec, period_s: f64) -> Self {
        let mut phi = [[[0.0; 2]; 2]; 3];
        let mut gamma = [[0.0; 2]; 3];
        for k in 0..3 {
            let w = std::f64::consts::TAU * spec.frequency_hz[k];
            let z = spec.damping_ratio;
            let sigma = z * w;
            let wd = w * (1.0 - z * z).sqrt();
            let e = (-sigma * period_s).exp();
            let (s, c) = (wd * period_s).sin_cos();
            // x'' + 2ζω x' + ω² x = -ω² c a: the exact transition of (x, x') over one tick.
            let p = [
                [e * (c + sigma / wd * s), e * s / wd],
                [-e * w * w / wd * s, e * (c - sigma / wd * s)],
            ];
            // Input b = (0, -ω² c) held over the tick: Γ = A⁻¹ (Φ - I) b, with the deflection
            // factor c applied at the step (so Γ is per mm/s² of acceleration and mm/(mm/s²)).
            let inv = [[-2.0 * z / w, -1.0 / (w * w)], [1.0, 0.0]];
            let m = [[p[0][0] - 1.0, p[0][1]], [p[1][0], p[1][1] - 1.0]];
            let b = [0.0, -w * w * spec.deflection_mm_per_m_s2[k] * 1e-3];
            let mb = [
                m[0][0] * b[0] + m[0][1] * b[1],
                m[1][0] * b[0] + m[1][1] * b[1],
            ];
            gamma[k] = [
                inv[0][0] * mb[0] + inv[0][1] * mb[1],
                inv[1][0] * mb[0] + inv[1][1] * mb[1],
            ];
            phi[k] = p;
        }
        Modes {
            phi,
            gamma,
            state: [[0.0; 2]; 3],
        }
    }

    fn step(&mut self, accel_mm_s2: &Vector3<f64>) -> Vector3<f64> {
        for k in 0..3 {
            let [x, v] = self.state[k];
            let p = &self.phi[k];
            self.state[k] = [
                p[0][0] * x + p[0][1] * v + self.gamma[k][0] * accel_mm_s2[k],
                p[1][0] * x + p[1][1] * v + self.gamma[k][1] * accel_mm_s2[k],
            ];
        }
        Vector3::new(self.state[0][0], self.state[1][0], self.state[2][0])
    }
}

/// The arm's hidden errors as the cell steps: fed the commanded flange pose at every tick.
#[derive(Debug, Clone)]
pub struct ArmErrors {
    spec: ArmSpec,
    start: Isometry3<f64>,
    /// Lost motion: where the gear output is, per base axis (None before the first tick).
    output_mm: Option<Vector3<f64>>,
    modes: Option<Modes>,
    /// The last two commanded positions, for the acceleration.
    history: Vec<Vector3<f64>>,
    period_s: f64,
}

impl ArmErrors {
    /// `None` when the scenario models none of these errors.
    pub fn new(spec: &ArmSpec, start: Isometry3<f64>, period_s: f64) -> Option<Self> {
        if spec.is_empty() {
            return None;
        }
        Some(ArmErrors {
            spec: spec.clone(),
            start,
            output_mm: None,
            modes: spec.vibration.as_ref().map(|v| Modes::new(v, period_s)),
            history: Vec::with_capacity(2),
            period_s,
        })
    }

    /// The hidden error at tick time `t_s`, for the commanded flange pose then. Called once per
    /// tick, in time order.
    pub fn step(&mut self, t_s: f64, commanded: &Isometry3<f64>) -> HiddenError {
        let p = commanded.translation.vector;
        let mut error = HiddenError::default();
        if let Some(l) = &self.spec.lost_motion {
            let out = self.output_mm.get_or_insert(p);
            for k in 0..3 {
                let half = 0.5 * l.play_mm[k];
                out[k] = out[k].clamp(p[k] - half, p[k] + half);
            }
            error.translation_mm += *out - p;
        }
        if let Some(d) = &self.spec.drift {
            let warmed = 1.0 - (-(t_s + d.warm_for_s) / d.time_constant_s).exp();
            error.translation_mm += Vector3::from(d.amplitude_mm) * warmed;
        }
        if let Some(k) = &self.spec.kinematic_error {
            let moved_m = (p - self.start.translation.vector) * 1e-3;
            let turn_deg = (commanded.rotation * self.start.rotation.inverse())
                .scaled_axis()
                .map(f64::to_degrees);
            let rigid = UnitQuaternion::from_scaled_axis(
                Vector3::from(k.rotation_deg).map(f64::to_radians),
            );
            // The rigid part turns the whole workspace about the start position.
            let from_start = Point3::from(p - self.start.translation.vector);
            error.translation_mm += Vector3::from(k.offset_mm) + (rigid * from_start).coords
                - from_start.coords
                + matrix(&k.gradient_mm_per_m) * moved_m
                + matrix(&k.turn_mm_per_deg) * turn_deg;
            error.rotation +=
                rigid.scaled_axis() + (matrix(&k.turn_deg_per_deg) * turn_deg).map(f64::to_radians);
        }
        if let Some(modes) = &mut self.modes {
            let accel = match self.history.as_slice() {
                [a, b] => (p - 2.0 * b + a) / (self.period_s * self.period_s),
                _ => Vector3::zeros(),
            };
            error.translation_mm += modes.step(&accel);
            if self.history.len() == 2 {
                self.history.remove(0);
            }
            self.history.push(p);
        }
        error
    }
}

fn matrix(rows: &[[f64; 3]; 3]) -> Matrix3<f64> {
    Matrix3::from_row_slice(&[
        rows[0][0], rows[0][1], rows[0][2], rows[1][0], rows[1][1], rows[1][2], rows[2][0],
        rows[2][1], rows[2][2],
    ])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec_with(f: impl FnOnce(&mut ArmSpec)) -> ArmSpec {
        let mut spec = ArmSpec::default();
        f(&mut spec);
        spec
    }

    #[test]
    fn lost_motion_lags_by_half_the_play_against_the_travel() {
        let spec = spec_with(|s| {
            s.lost_motion = Some(LostMotionSpec {
                play_mm: [0.04, 0.0, 0.0],
            })
        });
        let mut arm = ArmErrors::new(&spec, Isometry3::identity(), 0.002).unwrap();
        let at = |x: f64| Isometry3::translation(x, 0.0, 0.0);
        assert_eq!(arm.step(0.0, &at(0.0)).translation_mm.x, 0.0);
        // Travel +x: once past the play, the output trails by 0.02 mm.
        let e = arm.step(0.002, &at(1.0)).translation_mm.x;
        assert!((e + 0.02).abs() < 1e-12, "{e}");
        // Reverse by less than the play: the output stays where it was.
        let e = arm.step(0.004, &at(0.97)).translation_mm.x;
        assert!((e - 0.01).abs() < 1e-12, "{e}");
        // Past the play the other way: it leads by 0.02 mm, i.e. trails the new direction.
        let e = arm.step(0.006, &at(0.5)).translation_mm.x;
        assert!((e - 0.02).abs() < 1e-12, "{e}");
    }

    #[test]
    fn a_step_of_acceleration_rings_at_the_mode_and_settles_at_the_deflection() {
        let spec = spec_with(|s| {
            s.vibration = Some(VibrationSpec {
                frequency_hz: [15.0, 15.0, 15.0],
                damping_ratio: 0.05,
                deflection_mm_per_m_s2: [0.012, 0.0, 0.0],
            })
        });
        let period = 0.002;
        let mut arm = ArmErrors::new(&spec, Isometry3::identity(), period).unwrap();
        // Constant acceleration of 2500 mm/s² along x from t = 0.
        let a = 2500.0;
        let mut xs = Vec::new();
        for k in 0..2000 {
            let t = k as f64 * period;
            let x = 0.5 * a * t * t;
            xs.push(
                arm.step(t, &Isometry3::translation(x, 0.0, 0.0))
                    .translation_mm
                    .x,
            );
        }
        // The first swing overshoots the static deflection of 0.03 mm by the damped ratio
        // exp(-πζ/√(1-ζ²)) (0.85 at ζ = 0.05)...
        let peak = xs.iter().take(60).fold(0.0f64, |m, &x| m.min(x));
        let overshoot = (-std::f64::consts::PI * 0.05 / (1.0f64 - 0.05 * 0.05).sqrt()).exp();
        assert!((peak + 0.03 * (1.0 + overshoot)).abs() < 0.001, "{peak}");
        // ... at half a period of 15 Hz (33 ms) ...
        let at = xs.iter().take(60).position(|&x| x == peak).unwrap() as f64 * period;
        assert!((at - 1.0 / 30.0).abs() < 0.004, "{at}");
        // ... and settles at the static deflection, against the acceleration.
        let last = *xs.last().unwrap();
        assert!((last + 0.03).abs() < 1e-4, "{last}");
    }

    #[test]
    fn a_rigid_kinematic_error_moves_and_turns_every_pose_alike() {
        let spec = spec_with(|s| {
            s.kinematic_error = Some(KinematicErrorSpec {
                offset_mm: [0.3, -0.2, 0.5],
                rotation_deg: [0.0, 0.0, 0.05],
                gradient_mm_per_m: [[0.0; 3]; 3],
                turn_mm_per_deg: [[0.0; 3]; 3],
                turn_deg_per_deg: [[0.0; 3]; 3],
            })
        });
        let start = Isometry3::translation(500.0, -200.0, 350.0);
        let mut arm = ArmErrors::new(&spec, start, 0.002).unwrap();
        // Two poses; the true poses must be one rigid transform of the reported ones.
        let a = Isometry3::translation(520.0, -180.0, 340.0);
        let b = Isometry3::from_parts(
            nalgebra::Translation3::new(480.0, -230.0, 330.0),
            UnitQuaternion::from_euler_angles(0.1, -0.05, 0.3),
        );
        let ta = arm.step(0.0, &a).apply(&a);
        let tb = arm.step(0.002, &b).apply(&b);
        let relative_true = ta.inverse() * tb;
        let relative_seen = a.inverse() * b;
        let d = relative_true.inverse() * relative_seen;
        assert!(d.translation.vector.norm() < 1e-9, "{d}");
        assert!(d.rotation.angle() < 1e-12);
    }
}
