//! Whether a set of jog stations is plausible before the robot moves to them: stations in
//! metres under a "mm" file, from another cell, beyond the arm's reach or far from where the
//! flange is now are refused with the check that failed and what the file probably holds;
//! a first move that is not short runs at a reduced speed, shown before Start.

use crate::geometry::JogPoint;
use nalgebra::{Isometry3, Point3};

use super::{CommissioningPlan, JogStation};

/// All four stations of one sensor lie within this distance of each other, mm: a cross-laser
/// sensor's beams are well under this long between their emitters and receivers.
pub const MAX_STATION_SPREAD_MM: f64 = 200.0;
/// Stations all within this distance of the base origin are metres read as mm: no flange
/// can be 3 mm from the robot's own base (the same limit as the jog points').
const METRES_LIKE_MM: f64 = crate::geometry::METRES_LIKE_MM;
/// The first move goes at the transfer speed only when this short, mm.
pub const NEAR_FLANGE_MM: f64 = 20.0;
/// The reduced speed of a longer first move, mm/s: slow enough to stop at once by hand.
pub const REDUCED_APPROACH_SPEED_MM_S: f64 = 50.0;
/// A first move longer than this is refused, mm: the technician has just jogged the pin
/// to the stations, so the flange is near them (the last one taught is within one sensor).
pub const MAX_FIRST_MOVE_MM: f64 = MAX_STATION_SPREAD_MM + 50.0;

/// The published reach of a UR arm from its base joint, mm, by the dashboard's
/// `get robot model` (e.g. `UR10`, `UR5e`, `UR16`). Figures: UR's e-Series and UR Series
/// data sheets (UR3e 500, UR5e/UR7e 850, UR10e/UR12e 1300, UR16e 900, UR15 1300, UR18 950,
/// UR20 1750, UR30 1300; tabled in github.com/api-evangelist/universal-robots, and "the
/// workspace of 1300mm" in UR's UR10e user manual, SW 10.6, "Maximum Payload").
pub fn reach_mm(model: &str) -> Option<f64> {
    let digits: String = model
        .trim()
        .strip_prefix("UR")?
        .chars()
        .take_while(char::is_ascii_digit)
        .collect();
    Some(match digits.parse::<u32>().ok()? {
        3 => 500.0,
        5 | 7 => 850.0,
        10 | 12 | 15 | 30 => 1300.0,
        16 => 900.0,
        18 => 950.0,
        20 => 1750.0,
        _ => return None,
    })
}

/// The reach check allows this much beyond the published figure, which is measured from the
/// base joint's axis at the shoulder's height, not from the base frame's origin.
const REACH_MARGIN: f64 = 1.15;

fn position(s: &JogStation) -> Point3<f64> {
    Point3::from(s.base_from_flange.translation.vector)
}

/// The checks that need only the file: finite, not metres, one sensor's size.
pub fn check_stations(stations: &[JogStation; 4]) -> Result<(), String> {
    for (name, s) in JogPoint::ALL.iter().zip(stations) {
        let p = position(s);
        let q = s.base_from_flange.rotation.quaternion();
        if !(p.coords.iter().all(|v| v.is_finite()) && q.coords.iter().all(|v| v.is_finite())) {
            return Err(format!("station {name} holds a number that is not finite"));
        }
    }
    let farthest = stations
        .iter()
        .map(|s| position(s).coords.norm())
        .fold(0.0, f64::max);
    if farthest < METRES_LIKE_MM {
        return Err(format!(
            "the positions look like metres: every station is within {farthest:.3} of the robot's base, \
             where no flange can be; the file must hold mm as the pendant shows them (multiply by 1000)"
        ));
    }
    let mut widest = (0.0, 0, 0);
    for i in 0..4 {
        for j in i + 1..4 {
            let d = (position(&stations[i]) - position(&stations[j])).norm();
            if d > widest.0 {
                widest = (d, i, j);
            }
        }
    }
    let (d, i, j) = widest;
    if d > MAX_STATION_SPREAD_MM {
        return Err(format!(
            "stations {} and {} are {d:.0} mm apart, more than one sensor's size ({MAX_STATION_SPREAD_MM:.0} mm): \
             the file mixes stations of two cells or one was mistyped; teach them again at the sensor",
            JogPoint::ALL[i],
            JogPoint::ALL[j]
        ));
    }
    Ok(())
}

/// The check that needs the robot's model: every station within the arm's reach.
pub fn check_reach(stations: &[JogStation; 4], model: &str) -> Result<(), String> {
    let Some(reach) = reach_mm(model) else {
        return Ok(());
    };
    for (name, s) in JogPoint::ALL.iter().zip(stations) {
        let d = position(s).coords.norm();
        if d > reach * REACH_MARGIN {
            return Err(format!(
                "station {name} is {d:.0} mm from the robot's base, beyond the {model}'s reach of {reach:.0} mm: \
                 the file is from another cell or robot, or its positions are not in mm"
            ));
        }
    }
    Ok(())
}

/// The first move of a commissioning, from where the flange is now, as it will run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FirstMove {
    /// From the flange now to the first target (above station A), mm.
    pub distance_mm: f64,
    pub speed_mm_s: f64,
    /// Slower than the transfer speed because the move is long.
    pub reduced: bool,
}

impl FirstMove {
    /// The move in words, for the screen and the command line.
    pub fn describe(&self) -> String {
        format!(
            "first move: {:.0} mm to above station A at {:.0} mm/s{}",
            self.distance_mm,
            self.speed_mm_s,
            if self.reduced {
                " (reduced: the flange is not at the stations)"
            } else {
                ""
            }
        )
    }
}

/// The first move from `flange_now`, or why it is refused (the flange far from the stations).
pub fn first_move(
    plan: &CommissioningPlan,
    flange_now: &Isometry3<f64>,
) -> Result<FirstMove, String> {
    let target = plan.first_target();
    let distance_mm = (target.translation.vector - flange_now.translation.vector).norm();
    if !distance_mm.is_finite() {
        return Err("the flange's position or a station is not a finite number".into());
    }
    if distance_mm > MAX_FIRST_MOVE_MM {
        return Err(format!(
            "the robot's flange is {distance_mm:.0} mm from station A (at most {MAX_FIRST_MOVE_MM:.0} mm): \
             the stations are from another cell, or the robot was moved away; jog the pin back to the sensor \
             or teach the stations again"
        ));
    }
    let transfer = plan.settings.transfer_speed_mm_s;
    let reduced = distance_mm > NEAR_FLANGE_MM && transfer > REDUCED_APPROACH_SPEED_MM_S;
    Ok(FirstMove {
        distance_mm,
        speed_mm_s: if reduced {
            REDUCED_APPROACH_SPEED_MM_S
        } else {
            transfer
        },
        reduced,
    })
}

/// Every check, and the plan with its first move's speed set: what both the app and the
/// command line run before the first motion.
pub fn plan_first_move(
    plan: &mut CommissioningPlan,
    flange_now: &Isometry3<f64>,
    model: Option<&str>,
) -> Result<FirstMove, String> {
    check_stations(&plan.stations)?;
    if let Some(model) = model {
        check_reach(&plan.stations, model)?;
    }
    let first = first_move(plan, flange_now)?;
    plan.settings.approach_speed_mm_s = first.speed_mm_s;
    Ok(first)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::procedure::PinGeometry;
    use crate::signal::SensorWiring;
    use nalgebra::{Translation3, UnitQuaternion};

    fn station(x: f64, y: f64, z: f64) -> JogStation {
        JogStation {
            base_from_flange: Isometry3::from_parts(
                Translation3::new(x, y, z),
                UnitQuaternion::from_scaled_axis(nalgebra::Vector3::new(
                    std::f64::consts::PI,
                    0.0,
                    0.0,
                )),
            ),
        }
    }

    fn stations(scale: f64, shift: f64) -> [JogStation; 4] {
        [
            station(500.0 * scale + shift, 0.0, 300.0 * scale),
            station(500.0 * scale + shift, 50.0 * scale, 300.0 * scale),
            station(550.0 * scale + shift, 25.0 * scale, 300.0 * scale),
            station(450.0 * scale + shift, 25.0 * scale, 300.0 * scale),
        ]
    }

    fn plan(stations: [JogStation; 4]) -> CommissioningPlan {
        CommissioningPlan {
            stations,
            pin: PinGeometry {
                diameter_mm: 6.0,
                length_mm: 120.0,
            },
            wiring: SensorWiring {
                x_beam_input: 0,
                y_beam_input: 1,
                active_low: true,
            },
            settings: crate::procedure::CommissioningSettings::default(),
        }
    }

    #[test]
    fn metres_under_a_mm_line_are_named() {
        let err = check_stations(&stations(0.001, 0.0)).unwrap_err();
        assert!(err.contains("look like metres"), "{err}");
        assert!(check_stations(&stations(1.0, 0.0)).is_ok());
    }

    #[test]
    fn a_station_of_another_cell_is_named() {
        let mut s = stations(1.0, 0.0);
        s[3] = station(450.0 + 1700.0, 25.0, 300.0);
        let err = check_stations(&s).unwrap_err();
        assert!(
            err.contains("stations A and D") || err.contains("and D are"),
            "{err}"
        );
        assert!(err.contains("one sensor's size"), "{err}");
    }

    #[test]
    fn reach_is_the_models() {
        let s = stations(1.0, 1000.0);
        // 1500..1550 mm from the base: within a UR20's 1750 mm, beyond a UR10's 1300 mm.
        assert!(check_reach(&s, "UR20").is_ok());
        let err = check_reach(&s, "UR10").unwrap_err();
        assert!(err.contains("UR10's reach of 1300 mm"), "{err}");
        assert_eq!(reach_mm("UR5e"), Some(850.0));
        assert_eq!(reach_mm("UR3"), Some(500.0));
        assert_eq!(reach_mm("UR16"), Some(900.0));
        assert_eq!(reach_mm("UR30"), Some(1300.0));
        assert_eq!(reach_mm("KUKA"), None);
    }

    #[test]
    fn the_first_move_is_slow_when_long_and_refused_when_far() {
        let mut p = plan(stations(1.0, 0.0));
        let above_a = p.first_target();
        let near = first_move(&p, &above_a).unwrap();
        assert!(!near.reduced);
        assert_eq!(near.speed_mm_s, p.settings.transfer_speed_mm_s);
        let mut at_d = p.stations[3].base_from_flange;
        let far = plan_first_move(&mut p, &at_d, Some("UR10")).unwrap();
        let want = (above_a.translation.vector - at_d.translation.vector).norm();
        assert!((far.distance_mm - want).abs() < 1e-9);
        assert!(far.reduced);
        assert_eq!(p.settings.approach_speed_mm_s, REDUCED_APPROACH_SPEED_MM_S);
        at_d.translation.vector.x += 1700.0;
        let err = first_move(&p, &at_d).unwrap_err();
        assert!(err.contains("from station A"), "{err}");
    }
}
