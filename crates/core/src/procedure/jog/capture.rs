//! The manual capture of A, B, C, D: the beam edges seen while the technician jogs the pin,
//! turned into the two sweeps of each point (docs/method.md 1.1), with every pass checked
//! first: that it went through the beam, the right way, with the pin where the method needs
//! it; a pass that fails says why and what to do.

use nalgebra::{Point3, Unit, Vector3};

use crate::geometry::{Beam, BeamPointCaptures, GeometryError, JogPoint, SweepCapture};
use crate::procedure::PinGeometry;

/// A beam edge seen while jogging: where the flange was when the beam changed, which way the
/// jog was moving it and where the pin pointed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JogEdge {
    pub beam: Beam,
    pub became_blocked: bool,
    /// The flange position halfway between the two samples around the edge, base frame, mm.
    pub flange: Point3<f64>,
    /// The direction of the jog that moved the flange (base frame); `None` for an edge seen
    /// while the pin turned about the flange (no pass of the method).
    pub moving: Option<Unit<Vector3<f64>>>,
    /// Where the pin pointed: the flange z axis in the base frame.
    pub pin: Unit<Vector3<f64>>,
}

/// How far a tilted pin may move the place where a pass reads the pin axis, mm: the reported
/// pose's noise floor, the least error the method counts per edge (docs/method.md 1.1 and
/// 3.5, `POSE_NOISE_FLOOR_MM`), so that the pin's attitude adds no more than the capture's
/// own noise to a point.
pub const PIN_ATTITUDE_SHIFT_MM: f64 = crate::procedure::POSE_NOISE_FLOOR_MM;

/// The largest tilt of the pin from the attitude a pass needs (vertical for a lateral pass,
/// horizontal for a vertical one), radians. The beam cuts the pin at most its length from the
/// flange, so a tilt θ moves the pin axis there by at most `length · sin θ` from where the
/// flange's coordinates put it; [`PIN_ATTITUDE_SHIFT_MM`] bounds that. For the 120 mm pin of
/// the virtual cell: 0.0072°.
pub fn max_pin_tilt_rad(pin: &PinGeometry) -> f64 {
    let length = pin.length_mm.abs().max(PIN_ATTITUDE_SHIFT_MM);
    (PIN_ATTITUDE_SHIFT_MM / length).asin()
}

/// The two sweeps that locate a point (docs/method.md section 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ManualPass {
    /// Pin vertical, jogged sideways across the beam: the point's x and y.
    #[default]
    Lateral,
    /// Pin horizontal across the beam, jogged down (or up) through it: the point's z.
    Vertical,
}

impl ManualPass {
    pub fn describe(self) -> &'static str {
        match self {
            ManualPass::Lateral => "lateral pass (pin vertical, sideways across the beam)",
            ManualPass::Vertical => "vertical pass (pin horizontal, down through the beam)",
        }
    }

    /// "lateral" or "vertical", as the buttons name the pass.
    pub fn name(self) -> &'static str {
        match self {
            ManualPass::Lateral => "lateral",
            ManualPass::Vertical => "vertical",
        }
    }

    fn slot(self) -> usize {
        match self {
            ManualPass::Lateral => 0,
            ManualPass::Vertical => 1,
        }
    }

    /// How far the pin points away from what this pass needs, radians: from straight down
    /// for a lateral pass, from the horizontal for a vertical one.
    fn pin_tilt_rad(self, pin: &Unit<Vector3<f64>>) -> f64 {
        match self {
            ManualPass::Lateral => pin.angle(&-Vector3::z()),
            ManualPass::Vertical => pin.z.clamp(-1.0, 1.0).asin().abs(),
        }
    }
}

/// Why a pass was not taken.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PassRefusal {
    #[error(
        "no whole pass through the {beam} beam for {point} {} yet: jog the pin through the beam until its receiver shows blocked and then clear",
        pass.describe()
    )]
    NoWholePass {
        point: JogPoint,
        pass: ManualPass,
        beam: Beam,
    },
    #[error(
        "the {beam} beam changed while the pin was turning, not while it was jogged through it: turn the pin first, then jog the {} pass of {point} again",
        pass.name()
    )]
    DuringTurn {
        point: JogPoint,
        pass: ManualPass,
        beam: Beam,
    },
    #[error(
        "the pin went into the {beam} beam and came back out on the side it entered (blocked, then clear again {apart_mm:.3} mm from there): that is not a pass through the beam; jog on through the beam until its light is green on the far side, then back, and capture {point} {} again",
        pass.name()
    )]
    NotThrough {
        point: JogPoint,
        pass: ManualPass,
        beam: Beam,
        apart_mm: f64,
    },
    #[error(
        "the lateral pass of {point} moved the pin up or down; jog it sideways (x or y) across the beam with the pin vertical"
    )]
    LateralMovedVertically { point: JogPoint },
    #[error(
        "the vertical pass of {point} moved the pin sideways; turn the pin horizontal across the beam and jog it down (z) through the beam"
    )]
    VerticalMovedSideways { point: JogPoint },
    #[error(
        "the pin was turned {tilt_deg:.3}° from {} during the {} pass of {point}: the flange's {} is then up to {shift_mm:.3} mm from the pin axis where the beam cuts it (at most {limit_mm} mm, so at most {limit_deg:.4}° for this {length_mm} mm pin); press {} and jog the pass again",
        if *pass == ManualPass::Lateral { "vertical" } else { "horizontal" },
        pass.name(),
        if *pass == ManualPass::Lateral { "x, y" } else { "z" },
        if *pass == ManualPass::Lateral { "Pin vertical" } else { "Pin horizontal along x or y (across the beam)" },
    )]
    PinTilted {
        point: JogPoint,
        pass: ManualPass,
        tilt_deg: f64,
        shift_mm: f64,
        limit_deg: f64,
        limit_mm: f64,
        length_mm: f64,
    },
    #[error("{point} {}: {source}", pass.describe())]
    Geometry {
        point: JogPoint,
        pass: ManualPass,
        #[source]
        source: GeometryError,
    },
}

/// A direction in the base frame.
type Direction = Unit<Vector3<f64>>;

/// One blocked-to-clear pair of edges of a beam, oldest first.
#[derive(Debug, Clone, Copy)]
struct Sweep {
    blocked: JogEdge,
    clear: JogEdge,
}

impl Sweep {
    fn capture(&self) -> SweepCapture {
        SweepCapture {
            blocked: self.blocked.flange,
            clear: self.clear.flange,
        }
    }

    /// The jog's direction at both edges, if both were seen while jogging.
    fn directions(&self) -> Option<(Direction, Direction)> {
        Some((self.blocked.moving?, self.clear.moving?))
    }

    /// Through the beam: the jog moved the same way at both edges and the beam cleared
    /// farther along it than it was blocked (the pin left on the far side). In and back out
    /// on one side, the jog turned between the edges.
    fn crossed(&self) -> bool {
        let Some((at_blocked, at_clear)) = self.directions() else {
            return false;
        };
        let travelled = self.clear.flange - self.blocked.flange;
        at_blocked.dot(&at_clear) > 0.0
            && travelled.dot(&at_blocked) > 0.0
            && travelled.dot(&at_clear) > 0.0
    }

    fn direction(&self) -> Option<Unit<Vector3<f64>>> {
        self.blocked.moving
    }
}

/// The blocked-to-clear pairs of `beam` in `edges` (oldest first). A clear edge without a
/// blocked one before it is where the series began mid-pass.
fn sweeps(edges: &[JogEdge], beam: Beam) -> Vec<Sweep> {
    let mut out = Vec::new();
    let mut blocked: Option<JogEdge> = None;
    for edge in edges.iter().filter(|e| e.beam == beam) {
        match (edge.became_blocked, blocked) {
            (true, None) => blocked = Some(*edge),
            (false, Some(start)) => {
                out.push(Sweep {
                    blocked: start,
                    clear: *edge,
                });
                blocked = None;
            }
            _ => {}
        }
    }
    out
}

/// The sweep of `pass` at `point` in the jog `edges` (oldest first): the last time through
/// the point's beam, combined with the one before when that went through the other way
/// (there and back: the input latency cancels, `SweepCapture::both_ways`). Refused when the
/// last time was no pass through the beam, went the wrong way for the pass, or the pin was
/// tilted beyond [`max_pin_tilt_rad`] at one of its edges.
pub fn pass_capture(
    edges: &[JogEdge],
    point: JogPoint,
    pass: ManualPass,
    pin: &PinGeometry,
) -> Result<SweepCapture, PassRefusal> {
    let beam = point.beam();
    let all = sweeps(edges, beam);
    let Some(last) = all.last() else {
        return Err(PassRefusal::NoWholePass { point, pass, beam });
    };
    let Some(direction) = last.direction().filter(|_| last.clear.moving.is_some()) else {
        return Err(PassRefusal::DuringTurn { point, pass, beam });
    };
    if !last.crossed() {
        return Err(PassRefusal::NotThrough {
            point,
            pass,
            beam,
            apart_mm: (last.clear.flange - last.blocked.flange).norm(),
        });
    }
    let vertical_share = direction.z.abs();
    match pass {
        ManualPass::Lateral if vertical_share > 0.5 => {
            return Err(PassRefusal::LateralMovedVertically { point });
        }
        ManualPass::Vertical if vertical_share < 0.5 => {
            return Err(PassRefusal::VerticalMovedSideways { point });
        }
        _ => {}
    }
    // The pass back the other way, when the one before went through in the opposite sense.
    let back = all
        .len()
        .checked_sub(2)
        .and_then(|i| all.get(i))
        .filter(|before| {
            before.crossed() && before.direction().is_some_and(|d| d.dot(&direction) < 0.0)
        });
    let used: Vec<&Sweep> = back.into_iter().chain([last]).collect();
    let limit_rad = max_pin_tilt_rad(pin);
    let tilt_rad = used
        .iter()
        .flat_map(|s| [s.blocked.pin, s.clear.pin])
        .map(|p| pass.pin_tilt_rad(&p))
        .fold(0.0, f64::max);
    if tilt_rad.is_nan() || tilt_rad > limit_rad {
        return Err(PassRefusal::PinTilted {
            point,
            pass,
            tilt_deg: tilt_rad.to_degrees(),
            shift_mm: pin.length_mm * tilt_rad.sin(),
            limit_deg: limit_rad.to_degrees(),
            limit_mm: PIN_ATTITUDE_SHIFT_MM,
            length_mm: pin.length_mm,
        });
    }
    let capture = match back {
        Some(before) => SweepCapture::both_ways(&before.capture(), &last.capture()),
        None => last.capture(),
    };
    capture
        .midpoint("the pass")
        .map_err(|source| PassRefusal::Geometry {
            point,
            pass,
            source,
        })?;
    Ok(capture)
}

/// Manual commissioning: the passes captured by jogging, per point A, B, C, D.
#[derive(Debug, Clone, PartialEq)]
pub struct ManualCapture {
    /// The point and the pass being captured now.
    pub point: JogPoint,
    pub pass: ManualPass,
    /// The jog edges from this index on belong to the pass being captured.
    pub from_edge: usize,
    /// Per point, A to D: the lateral and the vertical sweep.
    pub captured: [[Option<SweepCapture>; 2]; 4],
}

impl Default for ManualCapture {
    fn default() -> Self {
        ManualCapture {
            point: JogPoint::A,
            pass: ManualPass::default(),
            from_edge: 0,
            captured: Default::default(),
        }
    }
}

impl ManualCapture {
    /// The lateral and the vertical sweep of a point, as far as captured.
    pub fn passes(&self, point: JogPoint) -> &[Option<SweepCapture>; 2] {
        &self.captured[point.index()]
    }

    /// The point's captures once both passes exist.
    pub fn captures(&self, point: JogPoint) -> Option<BeamPointCaptures> {
        let [lateral, vertical] = self.passes(point);
        Some(BeamPointCaptures {
            lateral: (*lateral)?,
            vertical: (*vertical)?,
        })
    }

    /// The point in the base frame once both passes exist (the automatic sweep's formula).
    pub fn point(&self, point: JogPoint) -> Option<Point3<f64>> {
        self.captures(point)?.beam_point().ok()
    }

    /// The captures of A to D once every pass exists.
    pub fn all_captures(&self) -> Option<[BeamPointCaptures; 4]> {
        Some([
            self.captures(JogPoint::A)?,
            self.captures(JogPoint::B)?,
            self.captures(JogPoint::C)?,
            self.captures(JogPoint::D)?,
        ])
    }

    /// Takes the pass being captured from the jog `edges` seen since it was chosen (all the
    /// jog's edges, oldest first; those before `from_edge` are ignored), then moves on to the
    /// next pass still missing. The edges after it start the next pass.
    pub fn capture(
        &mut self,
        edges: &[JogEdge],
        pin: &PinGeometry,
    ) -> Result<SweepCapture, PassRefusal> {
        let (point, pass) = (self.point, self.pass);
        let capture = pass_capture(
            edges.get(self.from_edge..).unwrap_or_default(),
            point,
            pass,
            pin,
        )?;
        self.captured[point.index()][pass.slot()] = Some(capture);
        if let Some((next_point, next_pass)) = JogPoint::ALL
            .into_iter()
            .flat_map(|p| [(p, ManualPass::Lateral), (p, ManualPass::Vertical)])
            .find(|&(p, s)| self.passes(p)[s.slot()].is_none())
        {
            self.point = next_point;
            self.pass = next_pass;
        }
        self.from_edge = edges.len();
        Ok(capture)
    }

    /// Capture `pass` of `point` next, from the edges after `edges_seen`.
    pub fn select(&mut self, point: JogPoint, pass: ManualPass, edges_seen: usize) {
        self.point = point;
        self.pass = pass;
        self.from_edge = edges_seen;
    }

    /// Forgets a point's passes; its lateral pass is next.
    pub fn redo(&mut self, point: JogPoint, edges_seen: usize) {
        self.captured[point.index()] = [None, None];
        self.select(point, ManualPass::Lateral, edges_seen);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PIN: PinGeometry = PinGeometry {
        diameter_mm: 6.0,
        length_mm: 120.0,
    };

    fn down() -> Unit<Vector3<f64>> {
        -Vector3::z_axis()
    }

    fn edge(blocked: bool, y: f64, moving_y: f64, pin: Unit<Vector3<f64>>) -> JogEdge {
        JogEdge {
            beam: Beam::X,
            became_blocked: blocked,
            flange: Point3::new(0.0, y, 300.0),
            moving: Some(Unit::new_normalize(Vector3::new(0.0, moving_y, 0.0))),
            pin,
        }
    }

    /// There and back across the X beam at y = 0, the pin 6 mm wide, 0.02 mm of latency.
    fn there_and_back(pin: Unit<Vector3<f64>>) -> Vec<JogEdge> {
        vec![
            edge(true, -3.48, 1.0, pin),
            edge(false, 3.52, 1.0, pin),
            edge(true, 3.48, -1.0, pin),
            edge(false, -3.52, -1.0, pin),
        ]
    }

    #[test]
    fn there_and_back_cancels_the_latency() {
        let capture = pass_capture(
            &there_and_back(down()),
            JogPoint::A,
            ManualPass::Lateral,
            &PIN,
        )
        .expect("a good pass");
        let mid = capture.midpoint("test").expect("midpoint");
        assert!(mid.y.abs() < 1e-12, "{mid:?}");
    }

    #[test]
    fn in_and_back_out_on_one_side_is_refused() {
        // Through and back, then into the beam from -y and back out on the same side, 17 µm
        // apart: combined with the pass before, it would have moved A by a quarter pin.
        let mut edges = there_and_back(down());
        edges.push(edge(true, -3.48, 1.0, down()));
        edges.push(edge(false, -3.497, -1.0, down()));
        let why = pass_capture(&edges, JogPoint::A, ManualPass::Lateral, &PIN)
            .expect_err("not a pass through the beam");
        assert!(matches!(why, PassRefusal::NotThrough { .. }), "{why}");
        assert!(
            why.to_string()
                .contains("came back out on the side it entered")
        );
    }

    #[test]
    fn a_tilted_pin_is_refused_with_the_limit() {
        // 0.5° from vertical: 1.05 mm across the beam at the tip of a 120 mm pin.
        let (sin, cos) = 0.5_f64.to_radians().sin_cos();
        let tilted = Unit::new_normalize(Vector3::new(0.0, sin, -cos));
        let why = pass_capture(
            &there_and_back(tilted),
            JogPoint::A,
            ManualPass::Lateral,
            &PIN,
        )
        .expect_err("tilted");
        let PassRefusal::PinTilted {
            tilt_deg,
            shift_mm,
            limit_deg,
            ..
        } = why
        else {
            panic!("{why}");
        };
        assert!((tilt_deg - 0.5).abs() < 1e-3, "{tilt_deg}");
        assert!((shift_mm - 120.0 * 0.5_f64.to_radians().sin()).abs() < 1e-6);
        // 0.015 mm at 120 mm.
        assert!((limit_deg - (0.015_f64 / 120.0).asin().to_degrees()).abs() < 1e-12);
        // Just inside the limit it is taken.
        let inside = max_pin_tilt_rad(&PIN) * 0.9;
        let nearly = Unit::new_normalize(Vector3::new(0.0, inside.tan(), -1.0));
        assert!(
            pass_capture(
                &there_and_back(nearly),
                JogPoint::A,
                ManualPass::Lateral,
                &PIN
            )
            .is_ok()
        );
    }

    #[test]
    fn a_vertical_pass_needs_the_pin_horizontal() {
        let vertical_edges = |pin: Unit<Vector3<f64>>| {
            [(true, 2.0, -1.0), (false, -4.0, -1.0)]
                .map(|(blocked, z, dz)| JogEdge {
                    beam: Beam::X,
                    became_blocked: blocked,
                    flange: Point3::new(0.0, -60.0, 150.0 + z),
                    moving: Some(Unit::new_normalize(Vector3::new(0.0, 0.0, dz))),
                    pin,
                })
                .to_vec()
        };
        let across = Vector3::y_axis();
        assert!(
            pass_capture(
                &vertical_edges(across),
                JogPoint::A,
                ManualPass::Vertical,
                &PIN
            )
            .is_ok()
        );
        let why = pass_capture(
            &vertical_edges(down()),
            JogPoint::A,
            ManualPass::Vertical,
            &PIN,
        )
        .expect_err("the pin still vertical");
        assert!(why.to_string().contains("from horizontal"), "{why}");
    }

    #[test]
    fn an_edge_while_the_pin_turns_is_no_pass() {
        let mut edges = there_and_back(down());
        edges[3].moving = None;
        let why = pass_capture(&edges, JogPoint::A, ManualPass::Lateral, &PIN).expect_err("turn");
        assert!(matches!(why, PassRefusal::DuringTurn { .. }), "{why}");
    }
}
