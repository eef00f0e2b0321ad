//! What the robot carries: a cylindrical tool with a flat or conical tip, possibly tapered and
//! bowed (a nozzle that widens, a curved wire), or the calibration pin, and the faults a tool
//! can suffer (bent, shortened, offset).
//!
//! Geometry only; whether a beam is cut is the sensor's business.

use nalgebra::{Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// Shape of the tool's end.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TipShape {
    /// A flat end face.
    Flat,
    /// A cone from the apex (the tool point) up to the full diameter.
    Conical {
        /// Axial length of the cone, mm.
        length_mm: f64,
    },
}

/// The physical body: a cylinder on the tool axis from the tip up toward the flange, whose
/// diameter may grow toward the flange (a taper) and whose centre line may bow away from the
/// tip's tangent (a curved wire or nozzle) along a circular arc.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ToolBody {
    /// Diameter of the cylinder at the tip end, mm.
    pub diameter_mm: f64,
    /// Axial length from the tip toward the flange, mm.
    pub length_mm: f64,
    /// End shape.
    pub tip: TipShape,
    /// How much the diameter grows from the tip end to `length_mm` up, mm (0: a cylinder).
    pub taper_mm: f64,
    /// Where the centre line is at `length_mm` up, off the tip's tangent (the tool z axis),
    /// along tool x and y, mm (zero: straight).
    pub bow_mm: [f64; 2],
}

/// A fault of the tool, relative to its good state, in the tool's own frame.
///
/// The faulted tool frame is `good * Translation(dx, dy, length_change) * R`, where `R` tilts
/// the tool z axis by `tilt_deg` toward azimuth `tilt_azimuth_deg` (ZXZ Euler (ψ, θ, -ψ) as in
/// docs/method.md 3.3) about the displaced tip: a bent nozzle whose tip moved.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ToolFault {
    /// Lateral tip displacement along tool x and y, mm.
    pub lateral_offset_mm: [f64; 2],
    /// Tilt of the tool axis, degrees.
    pub tilt_deg: f64,
    /// Azimuth ψ of the tilt, degrees.
    pub tilt_azimuth_deg: f64,
    /// Change of length along the tool z axis (negative: shortened), mm.
    pub length_change_mm: f64,
}

impl ToolFault {
    /// `good_from_faulted`: where the faulted tool frame sits in the good tool frame.
    pub fn transform(&self) -> Isometry3<f64> {
        let psi = self.tilt_azimuth_deg.to_radians();
        let theta = self.tilt_deg.to_radians();
        let rotation = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), psi)
            * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), theta)
            * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -psi);
        Isometry3::from_parts(
            Translation3::new(
                self.lateral_offset_mm[0],
                self.lateral_offset_mm[1],
                self.length_change_mm,
            ),
            rotation,
        )
    }
}

/// Which of the two things is on the flange.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mounted {
    /// The tool being calibrated.
    Tool,
    /// The calibration pin (axis on the flange z axis), for commissioning.
    Pin,
}

/// A body at an instant, in the base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlacedBody {
    /// The tool point (apex or centre of the end face), base, mm.
    pub tip: Point3<f64>,
    /// Unit axis from the tip toward the flange, base.
    pub axis: Unit<Vector3<f64>>,
    /// Cylinder radius, mm.
    pub radius_mm: f64,
    /// Axial length, mm.
    pub length_mm: f64,
    /// Axial length of the conical part (zero for a flat end), mm.
    pub cone_length_mm: f64,
    /// Growth of the radius per mm along the axis from the tip (a taper).
    pub radius_growth: f64,
    /// Curvature of the centre line, base frame, 1/mm, across the axis: the centre line at `u`
    /// mm up the axis is `tip + u·axis + u²/2·curvature` (zero: straight).
    pub curvature: Vector3<f64>,
}

impl PlacedBody {
    /// Places `body` whose tool frame is `base_from_tool` (z axis out of the tip direction).
    pub fn new(body: &ToolBody, base_from_tool: &Isometry3<f64>) -> Self {
        let cone_length_mm = match body.tip {
            TipShape::Flat => 0.0,
            TipShape::Conical { length_mm } => length_mm.min(body.length_mm),
        };
        let bow = Vector3::new(body.bow_mm[0], body.bow_mm[1], 0.0);
        let length = body.length_mm.max(1e-9);
        Self {
            tip: Point3::from(base_from_tool.translation.vector),
            axis: Unit::new_unchecked(-(base_from_tool.rotation * Vector3::z())),
            radius_mm: 0.5 * body.diameter_mm,
            length_mm: body.length_mm,
            cone_length_mm,
            radius_growth: 0.5 * body.taper_mm / length,
            // An arc through the tip, tangent to the axis there, `bow` off it at the top.
            curvature: base_from_tool.rotation * bow * (2.0 / (length * length)),
        }
    }

    /// Whether the body is a straight cylinder (no taper, no bow).
    pub fn is_straight(&self) -> bool {
        self.radius_growth == 0.0 && self.curvature == Vector3::zeros()
    }

    /// The straight cylinder that matches this body where its axis passes closest to the line
    /// through `point` along `direction`: the tangent of the bowed centre line there, the
    /// radius there, extended back to a tip as far down as the real one. A beam sees at most a
    /// millimetre or two of the tool, over which the arc and the taper differ from this by
    /// far less than a micrometre.
    pub fn local_cylinder(&self, point: &Point3<f64>, direction: &Vector3<f64>) -> PlacedBody {
        if self.is_straight() {
            return *self;
        }
        let mut local = *self;
        // Twice: the second pass finds the closest point on the first tangent, near enough
        // the arc's own.
        for _ in 0..2 {
            let u = closest_along(&local, point, direction).clamp(0.0, self.length_mm);
            let centre = self.tip + self.axis.into_inner() * u + self.curvature * (0.5 * u * u);
            let tangent = Unit::new_normalize(self.axis.into_inner() + self.curvature * u);
            local = PlacedBody {
                tip: centre - tangent.into_inner() * u,
                axis: tangent,
                radius_mm: self.radius_mm + self.radius_growth * u,
                length_mm: self.length_mm,
                cone_length_mm: self.cone_length_mm,
                radius_growth: 0.0,
                curvature: Vector3::zeros(),
            };
        }
        local
    }
}

/// How far up a body's (straight) axis from its tip the closest point to a line is, mm.
fn closest_along(body: &PlacedBody, point: &Point3<f64>, direction: &Vector3<f64>) -> f64 {
    let a = body.axis.into_inner();
    let b = direction.normalize();
    let w = body.tip - point;
    let ab = a.dot(&b);
    let denom = 1.0 - ab * ab;
    if denom < 1e-12 {
        return 0.0; // along the line: any point will do
    }
    (ab * w.dot(&b) - w.dot(&a)) / denom
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tilt_follows_method_3_3() {
        let fault = ToolFault {
            tilt_deg: 10.0,
            tilt_azimuth_deg: 30.0,
            ..ToolFault::default()
        };
        let z = fault.transform().rotation * Vector3::z();
        let (psi, theta) = (30f64.to_radians(), 10f64.to_radians());
        let expected = Vector3::new(
            psi.sin() * theta.sin(),
            -psi.cos() * theta.sin(),
            theta.cos(),
        );
        assert!((z - expected).norm() < 1e-12);
    }

    #[test]
    fn placed_axis_points_to_flange() {
        let body = ToolBody {
            diameter_mm: 3.0,
            length_mm: 100.0,
            tip: TipShape::Conical { length_mm: 2.0 },
            taper_mm: 0.0,
            bow_mm: [0.0, 0.0],
        };
        let base_from_tool = Isometry3::translation(1.0, 2.0, 3.0);
        let placed = PlacedBody::new(&body, &base_from_tool);
        assert!((placed.axis.into_inner() + Vector3::z()).norm() < 1e-12);
        assert_eq!(placed.tip, Point3::new(1.0, 2.0, 3.0));
        assert_eq!(placed.cone_length_mm, 2.0);
        assert!(placed.is_straight());
    }

    #[test]
    fn the_local_cylinder_of_a_bowed_tapered_tool_follows_its_arc() {
        let body = ToolBody {
            diameter_mm: 3.0,
            length_mm: 40.0,
            tip: TipShape::Flat,
            taper_mm: 0.4,
            bow_mm: [0.2, 0.0],
        };
        // Tool z down the base z: the body runs up from the tip at the origin.
        let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
        let placed = PlacedBody::new(
            &body,
            &Isometry3::from_parts(Translation3::identity(), down),
        );
        // A beam along base y through the axis 20 mm up: the arc is 0.05 mm off there (a
        // quarter of the bow at half the length), its slope 0.005, its radius 1.6 mm.
        let local = placed.local_cylinder(&Point3::new(0.0, 0.0, 20.0), &Vector3::y());
        let centre = local.tip + local.axis.into_inner() * 20.0;
        // Tool x is base x here (a turn about x keeps it).
        assert!(
            (centre - Point3::new(0.05, 0.0, 20.0)).norm() < 1e-6,
            "{centre}"
        );
        assert!(
            (local.axis.x - 0.005).abs() < 1e-6,
            "{}",
            local.axis.into_inner()
        );
        assert!((local.radius_mm - 1.6).abs() < 1e-5, "{}", local.radius_mm);
        assert!(local.is_straight());
    }
}
