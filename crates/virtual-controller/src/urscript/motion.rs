//! The interpreter's motion planner: `movel`, `movec` and `stopl` as the virtual cell's
//! motions.
//!
//! The cell executes whole lines and circles (`robot::Motion`), not arcs with blends. So
//! consecutive `movec` arcs blended into each other (`r` > 0) that lie on one circle (same
//! centre, radius and plane within 1e-9 m, same speed and acceleration) are joined into one
//! circular motion, sent when the arc with `r` = 0 arrives: the motion a real controller
//! makes of a run of tangent arcs of equal curvature. A blended arc returns at once (on a
//! robot it would return when its blend begins); an arc that does not continue the pending
//! circle, a `movel`, a `sync()` or the end of the thread first sends the pending circle as
//! it is. A blended `movel` runs to its end (the cell does not blend lines).

use std::f64::consts::TAU;

use nalgebra::{Isometry3, Point3, Unit, UnitQuaternion, Vector3};

use crate::cell::VirtualCell;
use crate::robot::{CircleMotion, Direction, Motion, MotionId};

/// Circles closer than this are one, mm (1e-9 m).
const SAME_CIRCLE_MM: f64 = 1e-6;

/// Blended arcs not sent yet, joined into one circle.
#[derive(Debug, Clone)]
struct Arcs {
    owner: usize,
    centre: Point3<f64>,
    normal: Unit<Vector3<f64>>,
    zero: Unit<Vector3<f64>>,
    radius_mm: f64,
    sweep_rad: f64,
    speed_mm_s: f64,
    accel_mm_s2: f64,
    pivot: Vector3<f64>,
    end: Point3<f64>,
    /// The TCP's orientation, held along the arcs.
    rotation: UnitQuaternion<f64>,
}

/// The motions a program has commanded.
#[derive(Debug, Default)]
pub struct Planner {
    pending: Option<Arcs>,
    /// The thread whose motion the cell executes, and its id.
    active: Option<(usize, MotionId)>,
    /// A motion sent while an earlier one still ran: the earlier one, which the sending
    /// thread waits for before it may queue more (a loop of blended arcs cannot fill the
    /// cell's queue; on a robot a blended motion returns when its blend begins).
    backlog: Option<MotionId>,
}

/// A circle's centre, normal (the arc turns counter-clockwise about it), radius (mm) and an
/// arc's angle on it (rad).
type ArcGeometry = (Point3<f64>, Unit<Vector3<f64>>, f64, f64);

/// The circle through `p0`, `p1`, `p2` in this order, and the angle from `p0` to `p2`.
fn circle_through(p0: Point3<f64>, p1: Point3<f64>, p2: Point3<f64>) -> Option<ArcGeometry> {
    let a = p1 - p0;
    let b = p2 - p0;
    let n = a.cross(&b);
    let nn = n.norm_squared();
    if nn.sqrt() <= 1e-9 * a.norm() * b.norm() || a.norm() < 1e-9 || b.norm() < 1e-9 {
        return None;
    }
    let centre =
        p0 + (b.cross(&n) * a.norm_squared() + n.cross(&a) * b.norm_squared()) / (2.0 * nn);
    let normal = Unit::new_normalize(n);
    let r0 = p0 - centre;
    let r2 = p2 - centre;
    let mut sweep = normal.dot(&r0.cross(&r2)).atan2(r0.dot(&r2));
    if sweep <= 0.0 {
        sweep += TAU;
    }
    Some((centre, normal, r0.norm(), sweep))
}

impl Planner {
    /// Whether another thread than `me` commands a motion now.
    pub fn moved_by_other(&self, me: usize) -> bool {
        self.active.is_some_and(|(o, _)| o != me)
            || self.pending.as_ref().is_some_and(|p| p.owner != me)
    }

    /// `movel`: the TCP straight to `target` (base frame, mm); the TCP is `tcp` (flange frame).
    pub fn movel(
        &mut self,
        me: usize,
        target: &Isometry3<f64>,
        tcp: &Isometry3<f64>,
        speed_mm_s: f64,
        accel_mm_s2: f64,
        cell: &mut VirtualCell,
    ) -> Result<MotionId, String> {
        self.flush(cell).map_err(|e| format!("movel: {e}"))?;
        let motion = Motion::Linear {
            to: target * tcp.inverse(),
            pivot_in_flange: tcp.translation.vector,
            speed_mm_s,
            accel_mm_s2,
        };
        let id = cell.send(motion).map_err(|e| format!("movel: {e}"))?;
        self.active = Some((me, id));
        Ok(id)
    }

    /// `movec` from where the TCP will be through `via` to `to` (base frame, mm); `Some` with
    /// the motion to wait for when the arc ends without a blend.
    #[allow(clippy::too_many_arguments)]
    pub fn movec(
        &mut self,
        me: usize,
        via: &Isometry3<f64>,
        to: &Isometry3<f64>,
        tcp: &Isometry3<f64>,
        speed_mm_s: f64,
        accel_mm_s2: f64,
        blend_mm: f64,
        cell: &mut VirtualCell,
    ) -> Result<Option<MotionId>, String> {
        let pivot = tcp.translation.vector;
        if self.pending.as_ref().is_some_and(|p| p.pivot != pivot) {
            self.flush(cell)?;
        }
        let (start, rotation) = match &self.pending {
            Some(p) => (p.end, p.rotation),
            None => {
                let tcp_end = cell.planned_end_pose() * tcp;
                (Point3::from(tcp_end.translation.vector), tcp_end.rotation)
            }
        };
        // Mode 0 interpolates the orientation from the start's to pose_to's; the cell's
        // circles keep the orientation, so the two must agree.
        let turn = (rotation.inverse() * to.rotation).angle();
        if turn > 1e-6 {
            return Err(format!(
                "movec: pose_to turns the tool by {turn:.6} rad; the virtual controller's arcs \
                 keep the orientation"
            ));
        }
        let via_p = Point3::from(via.translation.vector);
        let to_p = Point3::from(to.translation.vector);
        let (centre, normal, radius_mm, sweep) = circle_through(start, via_p, to_p)
            .ok_or("movec: the arc cannot be made (the three points are collinear or coincide)")?;
        let joins = self.pending.as_ref().is_some_and(|p| {
            (p.centre - centre).norm() <= SAME_CIRCLE_MM
                && (p.radius_mm - radius_mm).abs() <= SAME_CIRCLE_MM
                && (p.normal.into_inner() - normal.into_inner()).norm() * radius_mm
                    <= SAME_CIRCLE_MM
                && (p.speed_mm_s - speed_mm_s).abs() <= 1e-9
                && (p.accel_mm_s2 - accel_mm_s2).abs() <= 1e-9
        });
        if joins {
            if let Some(p) = &mut self.pending {
                p.sweep_rad += sweep;
                p.end = to_p;
            }
        } else {
            self.flush(cell)?;
            self.pending = Some(Arcs {
                owner: me,
                centre,
                normal,
                zero: Unit::new_normalize(start - centre),
                radius_mm,
                sweep_rad: sweep,
                speed_mm_s,
                accel_mm_s2,
                pivot,
                end: to_p,
                rotation,
            });
        }
        if blend_mm > 0.0 {
            return Ok(None);
        }
        self.flush(cell)
    }

    /// Sends the pending circle, if any.
    pub fn flush(&mut self, cell: &mut VirtualCell) -> Result<Option<MotionId>, String> {
        let Some(p) = self.pending.take() else {
            return Ok(None);
        };
        let circle = CircleMotion {
            centre: p.centre,
            normal: p.normal,
            zero_direction: p.zero,
            radius_mm: p.radius_mm,
            start_angle_rad: 0.0,
            turns: p.sweep_rad / TAU,
            direction: Direction::Ccw,
            speed_mm_s: p.speed_mm_s,
            accel_mm_s2: p.accel_mm_s2,
            pivot_in_flange: p.pivot,
        };
        let id = cell
            .send(Motion::Circle(circle))
            .map_err(|e| format!("movec: {e}"))?;
        if let Some((_, earlier)) = self.active.replace((p.owner, id)) {
            self.backlog = Some(earlier);
        }
        Ok(Some(id))
    }

    /// The earlier motion to wait for, if a motion was sent while it still ran.
    pub fn take_backlog(&mut self) -> Option<MotionId> {
        self.backlog.take()
    }

    /// `stopl(a)`: the robot decelerates to rest along its path at `decel_mm_s2`; pending
    /// arcs are dropped.
    pub fn stop(&mut self, decel_mm_s2: f64, cell: &mut VirtualCell) {
        self.pending = None;
        self.active = None;
        self.backlog = None;
        cell.stop_at(decel_mm_s2);
    }

    /// Motion `id` is over.
    pub fn motion_over(&mut self, id: MotionId) {
        if self.active.is_some_and(|(_, a)| a == id) {
            self.active = None;
        }
    }

    /// Thread `slot` ended: killed, its motion stops and its pending arcs are dropped;
    /// returned, its pending arcs run.
    pub fn thread_ended(&mut self, slot: usize, killed: bool, cell: &mut VirtualCell) {
        if self.pending.as_ref().is_some_and(|p| p.owner == slot) {
            if killed {
                self.pending = None;
            } else {
                let _ = self.flush(cell);
            }
        }
        if killed && self.active.is_some_and(|(o, _)| o == slot) {
            self.active = None;
            cell.stop();
        }
    }

    /// The program stops: so does its motion.
    pub fn halt(&mut self, cell: &mut VirtualCell) {
        self.pending = None;
        self.backlog = None;
        if self.active.take().is_some() {
            cell.stop();
        }
    }
}

// The UR pose form (metres, rotation vector), written once for tcfcal and this interpreter:
// `iso_mm`/`pose_m` convert to and from mm, `iso_m`/`pose_of` keep URScript's metres.
pub use crate::robot::ur_pose::{
    from_metres as iso_mm, from_values as iso_m, to_metres as pose_m, values_of as pose_of,
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_quarter_arc_has_its_circle() {
        let c = Point3::new(1.0, 2.0, 3.0);
        let r = 5.0;
        let at = |th: f64| c + Vector3::new(th.cos(), th.sin(), 0.0) * r;
        let (centre, normal, radius, sweep) =
            circle_through(at(0.1), at(0.1 + 0.25 * TAU / 2.0), at(0.1 + 0.25 * TAU))
                .expect("circle");
        assert!((centre - c).norm() < 1e-12);
        assert!((radius - r).abs() < 1e-12);
        assert!((normal.z - 1.0).abs() < 1e-12);
        assert!((sweep - 0.25 * TAU).abs() < 1e-12);
        // Clockwise: the normal flips, the sweep stays positive.
        let (_, normal, _, sweep) = circle_through(at(0.0), at(-1.0), at(-2.0)).expect("circle");
        assert!((normal.z + 1.0).abs() < 1e-12);
        assert!((sweep - 2.0).abs() < 1e-12);
        assert!(circle_through(at(0.0), at(0.0), at(1.0)).is_none());
    }
}
