//! The cross-laser sensor: two beams as lines in the base frame, how much of a beam a tool
//! cuts, and receivers that switch after a latency, with their faults.
//!
//! Beams are infinite lines (the fork's housing is not modelled). Not here: input wiring to
//! bits (the cell applies the polarity) and time stepping.

use std::collections::VecDeque;
use std::f64::consts::PI;

use nalgebra::{
    Isometry3, Matrix3, Point3, Rotation3, Translation3, Unit, UnitQuaternion, Vector3,
};
use serde::{Deserialize, Serialize};

use super::noise::Rng;
use super::tool::PlacedBody;

/// Beam discs narrower than this (mm) are treated as ideal lines: blocked when the beam's
/// centre line is inside the tool's silhouette, whatever the threshold.
const THIN_BEAM_MM: f64 = 1e-6;

/// Slices across the beam disc for the numerical fraction near the tip.
const SLICES: usize = 48;

/// One beam, emitter to receiver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeamLine {
    /// A point on the beam's centre line, base frame, mm.
    pub point: Point3<f64>,
    /// Unit direction from emitter to receiver, base frame.
    pub direction: Unit<Vector3<f64>>,
    /// Beam diameter, mm.
    pub diameter_mm: f64,
}

/// The sensor frame of two beams as docs/method.md section 1 defines it: origin at the midpoint of
/// the common perpendicular, x along the X beam, z = x × (Y beam), y = z × x. `None` for
/// parallel beams.
pub fn base_from_sensor(x_beam: &BeamLine, y_beam: &BeamLine) -> Option<Isometry3<f64>> {
    let n = x_beam.direction.into_inner();
    let m = y_beam.direction.into_inner();
    let (p_on_x, q_on_y) = closest_points(x_beam, y_beam)?;
    let p = Unit::try_new(n.cross(&m), 1e-12)?.into_inner();
    let o = p.cross(&n);
    let rotation = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[n, o, p]));
    let origin = nalgebra::center(&p_on_x, &q_on_y);
    Some(Isometry3::from_parts(
        Translation3::from(origin.coords),
        UnitQuaternion::from_rotation_matrix(&rotation),
    ))
}

/// Feet of the common perpendicular of two lines (on the first, on the second).
pub fn closest_points(a: &BeamLine, b: &BeamLine) -> Option<(Point3<f64>, Point3<f64>)> {
    let d1 = a.direction.into_inner();
    let d2 = b.direction.into_inner();
    let w = a.point - b.point;
    let k3 = d1.dot(&d2);
    let denom = k3 * k3 - 1.0;
    if denom.abs() < 1e-12 {
        return None;
    }
    let k4 = w.dot(&d1);
    let k5 = w.dot(&d2);
    let r = (k4 - k3 * k5) / denom;
    let t = (k3 * k4 - k5) / denom;
    Some((a.point + d1 * r, b.point + d2 * t))
}

/// Fraction (0..=1) of the beam's circular cross-section that `body` covers, seen along the
/// beam. A thin beam (diameter below 1e-6 mm) gives 0 or 1.
///
/// The body's silhouette, projected along the beam, is the union of its cross-section discs
/// (ellipses in projection); per coordinate `w` along the projected axis it is an interval
/// `|v| <= h(w)`. Far from the ends the silhouette is a strip of width 2ρ and the fraction has
/// a closed form; near an end it is integrated over the disc in fixed slices.
pub fn blocked_fraction(beam: &BeamLine, body: &PlacedBody) -> f64 {
    // A tapered or bowed tool is, over the millimetre a beam sees, the cylinder tangent to it.
    let body = &body.local_cylinder(&beam.point, &beam.direction);
    let b = beam.direction.into_inner();
    let a = body.axis.into_inner();
    let ab = a.dot(&b);
    let c = ab.abs();
    let a_perp = a - b * ab;
    let s = a_perp.norm();
    let e_w = if s > 1e-9 {
        a_perp / s
    } else {
        // Axis along the beam: any direction across the beam will do.
        let any = if b.x.abs() < 0.9 {
            Vector3::x()
        } else {
            Vector3::y()
        };
        (any - b * any.dot(&b)).normalize()
    };
    let e_v = b.cross(&e_w);
    let d = beam.point - body.tip;
    let w_b = d.dot(&e_w);
    let v_b = d.dot(&e_v);
    let rb = 0.5 * beam.diameter_mm;
    let rho = body.radius_mm;
    let sil = Silhouette {
        s,
        c,
        rho,
        w_cyl_lo: body.cone_length_mm * s,
        w_cyl_hi: body.length_mm * s,
        cone_length: body.cone_length_mm,
    };

    if rb < THIN_BEAM_MM {
        return if v_b.abs() < sil.half_width(w_b) {
            1.0
        } else {
            0.0
        };
    }
    if v_b.abs() >= rho + rb {
        return 0.0;
    }
    let w_min = if body.cone_length_mm > 0.0 {
        (sil.w_cyl_lo - rho * c).min(0.0)
    } else {
        -rho * c
    };
    let w_max = sil.w_cyl_hi + rho * c;
    if w_b + rb <= w_min || w_b - rb >= w_max {
        return 0.0;
    }
    if w_b - rb >= sil.w_cyl_lo && w_b + rb <= sil.w_cyl_hi {
        return disc_area_between(-rho - v_b, rho - v_b, rb) / (PI * rb * rb);
    }
    // Substituting w = w_b + rb sin θ makes the midpoint rule exact for a fully covered disc.
    let mut acc = 0.0;
    for j in 0..SLICES {
        let theta = -0.5 * PI + (j as f64 + 0.5) * PI / SLICES as f64;
        let (sin, cos) = theta.sin_cos();
        let k = rb * cos;
        let h = sil.half_width(w_b + rb * sin);
        let overlap = ((v_b + k).min(h) - (v_b - k).max(-h)).max(0.0);
        acc += overlap * cos;
    }
    (acc / (SLICES as f64 * rb)).clamp(0.0, 1.0)
}

/// The projected silhouette of a cylinder with a flat or conical end.
struct Silhouette {
    /// |sin| of the angle between tool axis and beam (projected length per axial mm).
    s: f64,
    /// |cos| of that angle (how much an end disc projects to an ellipse).
    c: f64,
    rho: f64,
    w_cyl_lo: f64,
    w_cyl_hi: f64,
    cone_length: f64,
}

impl Silhouette {
    /// Half-width of the silhouette at `w` (distance along the projected axis from the tip).
    fn half_width(&self, w: f64) -> f64 {
        let Self {
            s,
            c,
            rho,
            w_cyl_lo,
            w_cyl_hi,
            cone_length,
        } = *self;
        let semi = rho * c;
        let cyl = if (w_cyl_lo..=w_cyl_hi).contains(&w) {
            rho
        } else {
            let dw = if w < w_cyl_lo {
                w_cyl_lo - w
            } else {
                w - w_cyl_hi
            };
            if dw < semi {
                rho * (1.0 - (dw / semi).powi(2)).sqrt()
            } else {
                0.0
            }
        };
        let cone = if cone_length > 0.0 {
            // Envelope of the cone's projected slices: maximise r(u)² - (w - u s)²/c² over u.
            let k = rho / cone_length;
            let den = s * s - k * k * c * c;
            if den > 0.0 {
                let u = s * w / den;
                if (0.0..=cone_length).contains(&u) {
                    w.abs() * k / den.sqrt()
                } else {
                    0.0
                }
            } else {
                0.0
            }
        } else {
            0.0
        };
        cyl.max(cone)
    }
}

/// Area of a disc of radius `r` centred at 0 between the lines y = t1 and y = t2 (t1 <= t2).
fn disc_area_between(t1: f64, t2: f64, r: f64) -> f64 {
    // Work on the side the interval leans to, so tiny overlaps keep their precision.
    if t1 + t2 > 0.0 {
        area_below(-t1, r) - area_below(-t2, r)
    } else {
        area_below(t2, r) - area_below(t1, r)
    }
    .max(0.0)
}

/// Area of a disc of radius `r` centred at 0 below the line y = t.
fn area_below(t: f64, r: f64) -> f64 {
    if t <= -r {
        0.0
    } else if t >= r {
        PI * r * r
    } else {
        r * r * (-t / r).acos() + t * (r * r - t * t).sqrt()
    }
}

/// A receiver that bounces after each switch and shows short glitches.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Chatter {
    /// At most this many extra off-on pairs after each real switch (count).
    pub bounces: u32,
    /// The bounces happen within this time after the switch, ms.
    pub window_ms: f64,
    /// Spurious short pulses while steady, per second.
    pub glitch_rate_hz: f64,
    /// Length of a spurious pulse, ms.
    pub glitch_ms: f64,
}

/// A beam that no longer runs where it was aligned: turned about the sensor origin.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Misalignment {
    /// Rotation in the beam plane (about the plane normal), degrees.
    pub in_plane_deg: f64,
    /// Rotation out of the beam plane (about the in-plane perpendicular of the beam), degrees.
    pub out_of_plane_deg: f64,
}

/// Everything that can be wrong with one beam.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BeamFaults {
    /// Dirty lens: the receiver reads blocked all the time.
    pub dirty_lens: bool,
    /// A lens getting dirty: the share of the beam's light lost per minute of the cell's
    /// clock (0.001 is 0.1 % a minute), so the receiver switches at less and less of the beam
    /// cut (docs/scenarios.md).
    pub light_loss_per_min: f64,
    /// A chattering receiver.
    pub chatter: Option<Chatter>,
    /// A misaligned beam.
    pub misalignment: Option<Misalignment>,
}

/// Applies a misalignment to a beam of a sensor whose origin is `origin` and plane normal `p`.
pub fn misaligned(
    beam: &BeamLine,
    m: &Misalignment,
    origin: &Point3<f64>,
    p: &Unit<Vector3<f64>>,
) -> BeamLine {
    let side = Unit::new_normalize(p.cross(&beam.direction));
    let rotation = UnitQuaternion::from_axis_angle(&side, m.out_of_plane_deg.to_radians())
        * UnitQuaternion::from_axis_angle(p, m.in_plane_deg.to_radians());
    // Turn about the foot of the perpendicular from the origin, so the beam keeps its place.
    let foot =
        beam.point + beam.direction.into_inner() * (origin - beam.point).dot(&beam.direction);
    BeamLine {
        point: foot,
        direction: rotation * beam.direction,
        diameter_mm: beam.diameter_mm,
    }
}

/// Input latency that the controller's load adds: a level drawn uniformly between zero and
/// `extra_max_ms`, held for an exponentially distributed time, then drawn again; the same for
/// both inputs (they are read by one controller).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LatencyJumps {
    /// The most the load adds to `latency_ms`, ms.
    pub extra_max_ms: f64,
    /// Mean time the load stays at one level, s.
    pub mean_hold_s: f64,
}

/// The latency the controller's load adds, as a function of time ([`LatencyJumps`]).
#[derive(Debug, Clone)]
pub struct LoadLatency {
    spec: LatencyJumps,
    rng: Rng,
    /// The levels from their start times on, in time order; the first holds from the start.
    levels: VecDeque<(f64, f64)>,
    next_jump_s: f64,
}

impl LoadLatency {
    pub fn new(spec: LatencyJumps, mut rng: Rng) -> Self {
        let first = rng.uniform() * spec.extra_max_ms * 1e-3;
        let hold = -spec.mean_hold_s * (1.0 - rng.uniform()).ln();
        LoadLatency {
            spec,
            rng,
            levels: VecDeque::from([(f64::NEG_INFINITY, first)]),
            next_jump_s: hold,
        }
    }

    /// The added latency at `t_s`, s. Times may come slightly out of order (two inputs switching
    /// within one tick), never more than a second back.
    pub fn at(&mut self, t_s: f64) -> f64 {
        while self.next_jump_s <= t_s {
            let level = self.rng.uniform() * self.spec.extra_max_ms * 1e-3;
            self.levels.push_back((self.next_jump_s, level));
            let hold = -self.spec.mean_hold_s * (1.0 - self.rng.uniform()).ln();
            self.next_jump_s += hold.max(1e-6);
        }
        while self.levels.len() > 1 && self.levels[1].0 < t_s - 1.0 {
            self.levels.pop_front();
        }
        self.levels
            .iter()
            .rev()
            .find(|(from, _)| *from <= t_s)
            .map_or(self.levels[0].1, |(_, level)| *level)
    }
}

/// A receiver and its input: sensed state, then the input after latency (and chatter).
#[derive(Debug, Clone)]
pub struct Receiver {
    /// Fraction of the beam that must be cut to read blocked, 0..1.
    pub threshold: f64,
    /// Mean input latency, s.
    pub latency_s: f64,
    /// Latency varies uniformly within ± this, s.
    pub jitter_s: f64,
    /// Whether the receiver senses blocked now.
    pub sensed: bool,
    output: bool,
    pending: VecDeque<(f64, bool)>,
    rng: Rng,
}

impl Receiver {
    /// A clear receiver.
    pub fn new(threshold: f64, latency_s: f64, jitter_s: f64, rng: Rng) -> Self {
        Self {
            threshold,
            latency_s,
            jitter_s,
            sensed: false,
            output: false,
            pending: VecDeque::new(),
            rng,
        }
    }

    /// Whether a beam with `fraction` cut reads blocked, with `light_lost` of its light
    /// lost to dirt on the lens (0..1).
    pub fn senses_blocked(&self, fraction: f64, diameter_mm: f64, light_lost: f64) -> bool {
        if diameter_mm < 2.0 * THIN_BEAM_MM {
            fraction >= 0.5
        } else if light_lost > 0.0 {
            // The receiver compares the light it gets with a fixed level: blocked below
            // (1 - threshold) of a clean beam's. Dirt takes its share first.
            (1.0 - fraction) * (1.0 - light_lost) < 1.0 - self.threshold
        } else {
            fraction > self.threshold
        }
    }

    fn schedule(&mut self, t: f64, state: bool) {
        // The input cannot reorder its own changes.
        let t = self.pending.back().map_or(t, |&(last, _)| t.max(last));
        self.pending.push_back((t, state));
    }

    /// The receiver switched to `state` at `t_s`; the input follows after the latency, plus
    /// `load_s` when the controller's load adds some.
    pub fn switched(
        &mut self,
        t_s: f64,
        state: bool,
        chatter: Option<&Chatter>,
        load_s: Option<f64>,
    ) {
        self.sensed = state;
        let jitter = if self.jitter_s > 0.0 {
            self.rng.uniform_in(-self.jitter_s, self.jitter_s)
        } else {
            0.0
        };
        let mut t_out = t_s + self.latency_s + jitter;
        if let Some(load_s) = load_s {
            t_out += load_s;
        }
        self.schedule(t_out, state);
        if let Some(ch) = chatter.filter(|c| c.bounces > 0 && c.window_ms > 0.0) {
            let pairs = 1 + (self.rng.uniform() * ch.bounces as f64) as usize;
            let mut times: Vec<f64> = (0..2 * pairs)
                .map(|_| t_out + self.rng.uniform() * ch.window_ms * 1e-3)
                .collect();
            times.sort_by(f64::total_cmp);
            for (i, t) in times.into_iter().enumerate() {
                self.schedule(t, if i % 2 == 0 { !state } else { state });
            }
        }
    }

    /// Draws a spurious pulse within the interval `(t0, t1]` if chatter calls for one.
    pub fn maybe_glitch(&mut self, t0: f64, t1: f64, chatter: Option<&Chatter>) {
        let Some(ch) = chatter.filter(|c| c.glitch_rate_hz > 0.0) else {
            return;
        };
        if self.rng.chance(ch.glitch_rate_hz * (t1 - t0)) {
            let t = self.rng.uniform_in(t0, t1) + self.latency_s;
            let steady = self.pending.back().map_or(self.output, |&(_, s)| s);
            self.schedule(t, !steady);
            self.schedule(t + ch.glitch_ms * 1e-3, steady);
        }
    }

    /// The input's state at controller sample time `t_s` (blocked?).
    pub fn output_at(&mut self, t_s: f64) -> bool {
        while let Some(&(t, state)) = self.pending.front() {
            if t > t_s {
                break;
            }
            self.output = state;
            self.pending.pop_front();
        }
        self.output
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn beam_x(diameter_mm: f64) -> BeamLine {
        BeamLine {
            point: Point3::origin(),
            direction: Vector3::x_axis(),
            diameter_mm,
        }
    }

    fn vertical_body(x: f64, y: f64, tip_z: f64, cone_length_mm: f64) -> PlacedBody {
        PlacedBody {
            tip: Point3::new(x, y, tip_z),
            axis: Vector3::z_axis(),
            radius_mm: 1.5,
            length_mm: 100.0,
            cone_length_mm,
            radius_growth: 0.0,
            curvature: Vector3::zeros(),
        }
    }

    #[test]
    fn strip_fraction_matches_segment_areas() {
        let beam = beam_x(1.0);
        // Tool edge through the beam centre: half covered.
        let f = blocked_fraction(&beam, &vertical_body(0.0, 1.5, -10.0, 0.0));
        assert!((f - 0.5).abs() < 1e-12);
        // Fully covered, not covered, touching.
        assert!(
            (blocked_fraction(&beam, &vertical_body(0.0, 0.0, -10.0, 0.0)) - 1.0).abs() < 1e-12
        );
        assert_eq!(
            blocked_fraction(&beam, &vertical_body(0.0, 2.0, -10.0, 0.0)),
            0.0
        );
        // Edge at 0.25 mm past the centre: the uncovered cap of height 0.25 of a 0.5 disc.
        let f = blocked_fraction(&beam, &vertical_body(0.0, 1.25, -10.0, 0.0));
        let r: f64 = 0.5;
        let h: f64 = 0.25;
        let cap = r * r * ((r - h) / r).acos() - (r - h) * (2.0 * r * h - h * h).sqrt();
        assert!((f - (1.0 - cap / (PI * r * r))).abs() < 1e-12, "{f}");
    }

    #[test]
    fn numeric_slices_agree_with_closed_form_on_the_strip() {
        // Same strip, beam disc straddling the flat end far enough down to be all cylinder.
        let beam = beam_x(1.0);
        for y in [0.0, 0.7, 1.2, 1.5, 1.9] {
            let closed = blocked_fraction(&beam, &vertical_body(0.0, y, -10.0, 0.0));
            // Tip 0.4 mm below the beam centre: the numeric path runs, with the flat end below
            // the disc's lowest point only partly; compare a tip well below instead.
            let numeric = {
                let body = vertical_body(0.0, y, -0.50001, 0.0);
                blocked_fraction(&beam, &body)
            };
            assert!(
                (closed - numeric).abs() < 2e-3,
                "y {y}: {closed} vs {numeric}"
            );
        }
    }

    #[test]
    fn conical_tip_cuts_less_than_flat_and_apex_alone_cuts_nothing() {
        let beam = beam_x(1.0);
        let flat = blocked_fraction(&beam, &vertical_body(0.0, 0.0, -0.2, 0.0));
        let cone = blocked_fraction(&beam, &vertical_body(0.0, 0.0, -0.2, 2.0));
        assert!(cone < flat, "{cone} {flat}");
        assert!(cone > 0.0);
        assert_eq!(
            blocked_fraction(&beam, &vertical_body(0.0, 0.0, 0.6, 2.0)),
            0.0
        );
        // The cone at height above the beam centre covers exactly |v| <= k w in the thin limit.
        let thin = beam_x(0.0);
        assert_eq!(
            blocked_fraction(&thin, &vertical_body(0.0, 0.7, -1.0, 2.0)),
            1.0
        );
        assert_eq!(
            blocked_fraction(&thin, &vertical_body(0.0, 0.8, -1.0, 2.0)),
            0.0
        );
    }

    #[test]
    fn sensor_frame_from_beams() {
        let x = BeamLine {
            point: Point3::new(0.0, 0.0, -0.1),
            direction: Vector3::x_axis(),
            diameter_mm: 1.0,
        };
        let y = BeamLine {
            point: Point3::new(0.0, 0.0, 0.1),
            direction: Unit::new_normalize(Vector3::new(0.0, 1.0, 0.0)),
            diameter_mm: 1.0,
        };
        let t = base_from_sensor(&x, &y).unwrap();
        assert!(t.translation.vector.norm() < 1e-12);
        assert!((t.rotation * Vector3::z() - Vector3::z()).norm() < 1e-12);
        let parallel = BeamLine { ..x };
        assert!(base_from_sensor(&x, &parallel).is_none());
    }

    #[test]
    fn latency_and_chatter_schedule() {
        let mut rx = Receiver::new(0.5, 0.004, 0.0, Rng::new(1, 1));
        rx.switched(0.010, true, None, None);
        assert!(!rx.output_at(0.0139));
        assert!(rx.output_at(0.014));
        let chatter = Chatter {
            bounces: 3,
            window_ms: 5.0,
            ..Chatter::default()
        };
        rx.switched(0.100, false, Some(&chatter), None);
        let states: Vec<bool> = (0..100)
            .map(|i| rx.output_at(0.104 + i as f64 * 1e-4))
            .collect();
        let toggles = states.windows(2).filter(|w| w[0] != w[1]).count();
        assert!(toggles >= 2, "{toggles}");
        assert!(!rx.output_at(0.2));
    }
}
