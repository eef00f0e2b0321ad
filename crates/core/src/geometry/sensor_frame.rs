//! The sensor frame from the four beam points A, B (X beam) and C, D (Y beam): common
//! perpendicular, origin M, axes, beam angle ε, skew and plane tilt (docs/method.md section 1).

use nalgebra::{Isometry3, Point3, Rotation3, Translation3, Unit, UnitQuaternion, Vector3};

use super::GeometryError;
use super::error::finite_point;

/// Two points of one beam closer than this give its direction too poorly to be of use.
pub const MIN_POINT_SPACING_MM: f64 = 5.0;
/// Points all within this distance of the base origin are metres read as mm, mm.
pub const METRES_LIKE_MM: f64 = 3.0;
/// Beams closer to parallel than this do not define a crossing point worth the name.
pub const MIN_BEAM_ANGLE_DEG: f64 = 30.0;

/// One of the four commissioning points: A and B on the X beam (A nearer the emitter), C and D
/// on the Y beam (C nearer the emitter).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum JogPoint {
    A,
    B,
    C,
    D,
}

impl JogPoint {
    /// A to D, in the order they are measured and stored.
    pub const ALL: [JogPoint; 4] = [JogPoint::A, JogPoint::B, JogPoint::C, JogPoint::D];

    /// 0 for A to 3 for D: for arrays kept in A-to-D order (files, the session).
    pub fn index(self) -> usize {
        match self {
            JogPoint::A => 0,
            JogPoint::B => 1,
            JogPoint::C => 2,
            JogPoint::D => 3,
        }
    }

    /// The point stored at `index` in A-to-D order.
    pub fn from_index(index: usize) -> Option<JogPoint> {
        JogPoint::ALL.get(index).copied()
    }

    /// The beam the point lies on.
    pub fn beam(self) -> super::Beam {
        match self {
            JogPoint::A | JogPoint::B => super::Beam::X,
            JogPoint::C | JogPoint::D => super::Beam::Y,
        }
    }

    /// The letter, as files and screens name the point.
    pub fn letter(self) -> &'static str {
        match self {
            JogPoint::A => "A",
            JogPoint::B => "B",
            JogPoint::C => "C",
            JogPoint::D => "D",
        }
    }
}

impl std::fmt::Display for JogPoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.letter())
    }
}

/// The four commissioning points in the base frame (mm): A and B on the X beam (A nearer the
/// emitter), C and D on the Y beam (C nearer the emitter).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeamPoints {
    pub a: Point3<f64>,
    pub b: Point3<f64>,
    pub c: Point3<f64>,
    pub d: Point3<f64>,
}

impl BeamPoints {
    /// The points in A-to-D order.
    pub fn from_array(points: [Point3<f64>; 4]) -> Self {
        let [a, b, c, d] = points;
        BeamPoints { a, b, c, d }
    }

    /// The points in A-to-D order.
    pub fn to_array(&self) -> [Point3<f64>; 4] {
        [self.a, self.b, self.c, self.d]
    }

    /// One point.
    pub fn get(&self, point: JogPoint) -> Point3<f64> {
        match point {
            JogPoint::A => self.a,
            JogPoint::B => self.b,
            JogPoint::C => self.c,
            JogPoint::D => self.d,
        }
    }
}

/// The commissioned sensor: where the beams are and how they cross.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorFrame {
    /// Sensor coordinates to base coordinates: origin M, x along the X beam (n), z = n × m
    /// normal to the beam plane (p), y = p × n.
    pub base_from_sensor: Isometry3<f64>,
    /// Direction of the Y beam (emitter to receiver), base frame.
    pub y_beam_direction: Unit<Vector3<f64>>,
    /// Angle between the X and Y beam directions, radians (π/2 for a perfect sensor).
    pub epsilon_rad: f64,
    /// Length of the beams' common perpendicular |PQ|, mm: how far the beams miss each other.
    pub skew_mm: f64,
    /// Height of the X beam's line above the beam plane z = 0 (sensor z), mm; −skew/2 or +skew/2.
    pub x_beam_height_mm: f64,
    /// Height of the Y beam's line above the beam plane z = 0 (sensor z), mm.
    pub y_beam_height_mm: f64,
}

impl SensorFrame {
    /// Builds the sensor frame from the four beam points.
    pub fn from_points(points: &BeamPoints) -> Result<Self, GeometryError> {
        let a = finite_point(&points.a, "point A")?;
        let b = finite_point(&points.b, "point B")?;
        let c = finite_point(&points.c, "point C")?;
        let d = finite_point(&points.d, "point D")?;
        for (what, p) in [
            ("point A", a),
            ("point B", b),
            ("point C", c),
            ("point D", d),
        ] {
            let distance_mm = p.coords.norm();
            if distance_mm > super::error::MAX_CELL_MM {
                return Err(GeometryError::FarFromBase { what, distance_mm });
            }
        }
        // No sensor sits within a few mm of the robot's base origin (inside the base): such
        // points are metres under a "mm" line, and would otherwise be called too close.
        let farthest_mm = [a, b, c, d]
            .iter()
            .map(|p| p.coords.norm())
            .fold(0.0, f64::max);
        if farthest_mm < METRES_LIKE_MM {
            return Err(GeometryError::LooksLikeMetres { farthest_mm });
        }
        let d1 = b - a;
        let d2 = d - c;
        for (what, length) in [("A and B", d1.norm()), ("C and D", d2.norm())] {
            if length < MIN_POINT_SPACING_MM {
                return Err(GeometryError::PointsTooClose {
                    what,
                    distance_mm: length,
                    min_mm: MIN_POINT_SPACING_MM,
                    advice: "capture the two points of a beam as far apart as the sensor allows",
                });
            }
        }
        let n = Unit::new_normalize(d1);
        let m = Unit::new_normalize(d2);
        let angle = super::angle_between(&n, &m);
        let line_angle_deg = angle.min(std::f64::consts::PI - angle).to_degrees();
        if line_angle_deg < MIN_BEAM_ANGLE_DEG {
            return Err(GeometryError::BeamsNearlyParallel {
                angle_deg: line_angle_deg,
                min_deg: MIN_BEAM_ANGLE_DEG,
            });
        }

        // Common perpendicular of the skew lines A + r d1 and C + t d2 (docs/method.md section 1).
        let k1 = d1.dot(&d1);
        let k2 = d2.dot(&d2);
        let k3 = d1.dot(&d2);
        let k4 = (a - c).dot(&d1);
        let k5 = (a - c).dot(&d2);
        let denominator = k3 * k3 - k1 * k2; // < 0 since the beams are not parallel
        let r_p = (k2 * k4 - k3 * k5) / denominator;
        let t_q = (k3 * k4 - k1 * k5) / denominator;
        let p_point = a + d1 * r_p;
        let q_point = c + d2 * t_q;
        let origin = nalgebra::center(&p_point, &q_point);

        let z_axis = Unit::new_normalize(n.cross(&m));
        let y_axis = Unit::new_normalize(z_axis.cross(&n));
        let rotation = Rotation3::from_basis_unchecked(&[*n, *y_axis, *z_axis]);
        let base_from_sensor = Isometry3::from_parts(
            Translation3::from(origin.coords),
            UnitQuaternion::from_rotation_matrix(&rotation),
        );
        let frame = SensorFrame {
            base_from_sensor,
            y_beam_direction: m,
            epsilon_rad: super::angle_between(&n, &m),
            skew_mm: (q_point - p_point).norm(),
            x_beam_height_mm: (p_point - origin).dot(&z_axis),
            y_beam_height_mm: (q_point - origin).dot(&z_axis),
        };
        // Finite inputs can still overflow on the way (differences of 1e308): nothing
        // that is not finite leaves here.
        let q = frame.base_from_sensor.rotation.quaternion();
        let all_finite = frame
            .base_from_sensor
            .translation
            .vector
            .iter()
            .all(|v| v.is_finite())
            && q.coords.iter().all(|v| v.is_finite())
            && frame.y_beam_direction.iter().all(|v| v.is_finite())
            && [
                frame.epsilon_rad,
                frame.skew_mm,
                frame.x_beam_height_mm,
                frame.y_beam_height_mm,
            ]
            .iter()
            .all(|v| v.is_finite());
        if !all_finite {
            return Err(GeometryError::NonFinite {
                what: "the sensor frame computed from the points",
            });
        }
        Ok(frame)
    }

    /// The frame as a reading without the oblique correction takes it: the beams square
    /// (ε = 90°, the Y beam along y), everything else as measured. Beam distances are then
    /// read as coordinates and err by ΔE (docs/method.md section 2).
    pub fn taken_as_square(&self) -> SensorFrame {
        SensorFrame {
            epsilon_rad: std::f64::consts::FRAC_PI_2,
            y_beam_direction: self.y_axis(),
            ..*self
        }
    }

    /// Origin M, base frame.
    pub fn origin(&self) -> Point3<f64> {
        Point3::from(self.base_from_sensor.translation.vector)
    }

    /// Unit x axis n (along the X beam), base frame.
    pub fn x_axis(&self) -> Unit<Vector3<f64>> {
        self.base_from_sensor.rotation * Vector3::x_axis()
    }

    /// Unit y axis o, in the beam plane orthogonal to n, base frame.
    pub fn y_axis(&self) -> Unit<Vector3<f64>> {
        self.base_from_sensor.rotation * Vector3::y_axis()
    }

    /// Unit z axis p, normal to the beam plane, base frame.
    pub fn z_axis(&self) -> Unit<Vector3<f64>> {
        self.base_from_sensor.rotation * Vector3::z_axis()
    }

    /// Tilt of the beam plane against the base xy plane, radians in [0, π/2].
    pub fn plane_tilt_rad(&self) -> f64 {
        let z = self.z_axis();
        z.x.hypot(z.y).atan2(z.z.abs())
    }

    /// True if the sensor z axis points down in the base frame: the tool then comes from
    /// below, or the beams' emitter and receiver ends were swapped in the captures.
    pub fn z_axis_points_down(&self) -> bool {
        self.z_axis().z < 0.0
    }
}
