//! Manual jog moves, as the robot will run them: a step of the flange along a base axis, or
//! a turn of the pin about the flange; whether a turn's swept pin clears the sensor's
//! housing, with how far to lift it first when not; and the manual capture of A to D from
//! the beam edges the jog sees (`capture`).

pub mod capture;

pub use capture::{
    JogEdge, ManualCapture, ManualPass, PIN_ATTITUDE_SHIFT_MM, PassRefusal, max_pin_tilt_rad,
    pass_capture,
};

use nalgebra::{Isometry3, Vector3};

use crate::robot::{LinearPath, Motion};

use super::sensor_body::{Clearance, MOTION_CLEARANCE_MM, PlacedBody};
use super::{PinGeometry, pin_pointing};

/// Jog speed and acceleration, mm/s and mm/s²: slow enough to stop by eye.
pub const JOG_SPEED_MM_S: f64 = 5.0;
pub const JOG_ACCEL_MM_S2: f64 = 100.0;
/// Speed of the point 50 mm down the pin during a turn, mm/s.
pub const TURN_SPEED_MM_S: f64 = 10.0;
/// The point that moves straight during a turn, flange frame, mm: a turn about the flange
/// alone has no length for movel's speed to apply to, so a point down the pin carries it.
pub const TURN_PIVOT_MM: f64 = 50.0;
/// How far a lift is searched for before a turn is refused outright, mm.
const MAX_LIFT_MM: f64 = 300.0;
/// The lifts suggested are whole multiples of this, mm (the jog's largest step).
const LIFT_STEP_MM: f64 = 5.0;

/// A manual move.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum JogMove {
    /// The flange straight by this much, base frame, mm.
    By(Vector3<f64>),
    /// The pin turned about the flange to point along this direction, base frame.
    PinAlong(Vector3<f64>),
}

/// Where a jog goes from the flange pose `from`, which point moves straight, and how fast.
fn target(from: &Isometry3<f64>, jog: JogMove) -> (Isometry3<f64>, Vector3<f64>, f64) {
    let mut to = *from;
    match jog {
        JogMove::By(delta) => {
            to.translation.vector += delta;
            (to, Vector3::zeros(), JOG_SPEED_MM_S)
        }
        JogMove::PinAlong(direction) => {
            // The flange ends where it was.
            to.rotation = pin_pointing(&from.rotation, &direction);
            (to, Vector3::new(0.0, 0.0, TURN_PIVOT_MM), TURN_SPEED_MM_S)
        }
    }
}

/// The motion a jog sends from the flange pose `from`.
pub fn jog_motion(from: &Isometry3<f64>, jog: JogMove) -> Motion {
    let (to, pivot_in_flange, speed_mm_s) = target(from, jog);
    Motion::Linear {
        to,
        pivot_in_flange,
        speed_mm_s,
        accel_mm_s2: JOG_ACCEL_MM_S2,
    }
}

/// The path that motion takes.
fn jog_path(from: &Isometry3<f64>, jog: JogMove) -> LinearPath {
    let (to, pivot_in_flange, _) = target(from, jog);
    LinearPath::new(from, &to, &pivot_in_flange)
}

/// Why a turn of the pin is refused.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TurnRefusal {
    /// Where the pin would come nearest the housing.
    pub clearance: Clearance,
    /// The gap it must keep, mm.
    pub needed_mm: f64,
    /// How far up the flange must go first for the same turn to clear (`None`: no lift up to
    /// 300 mm does; move the pin out of the sensor).
    pub lift_mm: Option<f64>,
}

impl std::fmt::Display for TurnRefusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let c = &self.clearance;
        let how_near = if c.gap_mm < 0.0 {
            format!("{:.0} mm into it", -c.gap_mm)
        } else {
            format!(
                "{:.1} mm from it, less than the {:.1} mm kept",
                c.gap_mm, self.needed_mm
            )
        };
        write!(
            f,
            "turning the pin here would swing it into {} ({how_near}, {:.0}% through the turn)",
            c.part,
            c.at_fraction * 100.0
        )?;
        match self.lift_mm {
            Some(lift) => write!(
                f,
                ": jog the pin up at least {lift:.0} mm first (z+ or Page Up), then turn it"
            ),
            None => write!(
                f,
                ": jog the pin out of the sensor sideways first, then turn it"
            ),
        }
    }
}

/// Whether a turn of the pin from `from` keeps `uncertainty_mm` plus [`MOTION_CLEARANCE_MM`]
/// from the housing all the way, and if not, the least lift (in [`LIFT_STEP_MM`] steps) that
/// makes the same turn clear.
pub fn check_turn(
    body: &PlacedBody,
    pin: &PinGeometry,
    from: &Isometry3<f64>,
    direction: Vector3<f64>,
    uncertainty_mm: f64,
) -> Result<(), TurnRefusal> {
    let needed_mm = MOTION_CLEARANCE_MM + uncertainty_mm.max(0.0);
    let turn = JogMove::PinAlong(direction);
    let clearance = body.swept_clearance(pin, &jog_path(from, turn));
    if clearance.gap_mm >= needed_mm {
        return Ok(());
    }
    let lift_mm = (1..=(MAX_LIFT_MM / LIFT_STEP_MM) as usize)
        .map(|i| i as f64 * LIFT_STEP_MM)
        .find(|lift| {
            let mut lifted = *from;
            lifted.translation.vector.z += lift;
            body.pin_clearance(pin, &lifted).gap_mm >= needed_mm
                && body.swept_clearance(pin, &jog_path(&lifted, turn)).gap_mm >= needed_mm
        });
    Err(TurnRefusal {
        clearance,
        needed_mm,
        lift_mm,
    })
}
