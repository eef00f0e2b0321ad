//! The sensor's housing as the pin must clear it: the four emitter and receiver heads at the
//! beams' ends and the base plate under the beams, as boxes in the sensor frame, and how
//! close a pin (held still or swept by a motion) comes to them.

use nalgebra::{Isometry3, Point3, Vector3};

use crate::geometry::{Beam, BeamPoints, SensorFrame};
use crate::robot::{LinearPath, Motion};

use super::{JogStation, PinGeometry};

/// The stations are taught with the pin tip 2 to 6 mm under the beam: taken as this, mm.
pub const STATION_TIP_BELOW_BEAM_MM: f64 = 4.0;
/// How far a frame estimated from the stations may be off: the tip's 2 to 6 mm under the
/// beam, and a station's ±1.5 mm across it, mm.
pub const STATIONS_UNCERTAINTY_MM: f64 = 3.0;
/// The least gap a motion keeps between the pin and the housing (an automatic one, or a turn
/// by hand), beyond the uncertainty of where the sensor is, mm.
pub const MOTION_CLEARANCE_MM: f64 = 2.0;

/// The beam points A to D and the sensor frame the jog stations give before commissioning
/// measures them (the pin's tip [`STATION_TIP_BELOW_BEAM_MM`] under the beam at each);
/// `None` when they give no upright frame ([`upright_frame`]).
pub fn estimate_from_stations(
    stations: &[JogStation; 4],
    pin: &PinGeometry,
) -> Option<(SensorFrame, [Point3<f64>; 4])> {
    let points = stations.map(|s| {
        s.base_from_flange * Point3::new(0.0, 0.0, pin.length_mm - STATION_TIP_BELOW_BEAM_MM)
    });
    Some((upright_frame(&points)?, points))
}

/// The sensor frame of four beam points when its z points up, the side the tool comes from
/// and the housing's heads rise to; `None` for parallel beams or a frame whose z points down
/// (the points' order swapped), on which the housing would be placed mirrored.
pub fn upright_frame(points: &[Point3<f64>; 4]) -> Option<SensorFrame> {
    let frame = SensorFrame::from_points(&BeamPoints::from_array(*points)).ok()?;
    (!frame.z_axis_points_down()).then_some(frame)
}

/// The housing's sizes, mm, as the technician reads them off the sensor's drawing. The
/// defaults are the virtual cell's sensor (and a common size of cross-laser sensor): the
/// heads stand well outside the points A to D, which are 25 mm from the crossing.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SensorBody {
    /// From the beams' crossing to the inner face of each emitter and receiver head, along
    /// its beam, mm.
    pub heads_from_crossing_mm: f64,
    /// Each head's width across its beam and its depth along it, mm.
    pub head_size_mm: f64,
    /// How far the heads rise above the beam plane, mm.
    pub heads_above_beams_mm: f64,
    /// The free depth under the beams, down to the base plate the heads stand on, mm.
    pub free_depth_mm: f64,
}

impl Default for SensorBody {
    fn default() -> Self {
        SensorBody {
            heads_from_crossing_mm: 80.0,
            head_size_mm: 30.0,
            heads_above_beams_mm: 25.0,
            free_depth_mm: 100.0,
        }
    }
}

/// A part of the housing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BodyPart {
    Emitter(Beam),
    Receiver(Beam),
    BasePlate,
}

impl std::fmt::Display for BodyPart {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            BodyPart::Emitter(beam) => write!(f, "the {beam} beam's emitter head"),
            BodyPart::Receiver(beam) => write!(f, "the {beam} beam's receiver head"),
            BodyPart::BasePlate => write!(f, "the sensor's base plate"),
        }
    }
}

/// A box of the housing in the sensor frame: its centre, its long axis in the beam plane
/// (the other two are across it in the plane, and the sensor z), and its half sizes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyBox {
    pub part: BodyPart,
    pub centre: Point3<f64>,
    /// Unit, in the beam plane.
    pub along: Vector3<f64>,
    /// Half sizes along, across (in the plane) and along sensor z, mm.
    pub half: Vector3<f64>,
}

impl BodyBox {
    /// The distance from a point (sensor frame) to the box, mm; 0 inside.
    pub fn distance_mm(&self, p: &Point3<f64>) -> f64 {
        let d = p - self.centre;
        let across = Vector3::z().cross(&self.along);
        let local = Vector3::new(d.dot(&self.along), d.dot(&across), d.z);
        local
            .abs()
            .zip_map(&self.half, |q, h| (q - h).max(0.0))
            .norm()
    }

    /// The box's corners in the beam plane, for drawing: (x, y) in the sensor frame.
    pub fn outline(&self) -> [[f64; 2]; 4] {
        let across = Vector3::z().cross(&self.along);
        let a = self.along * self.half.x;
        let b = across * self.half.y;
        let c = self.centre.coords;
        [c - a - b, c + a - b, c + a + b, c - a + b].map(|v| [v.x, v.y])
    }
}

impl SensorBody {
    /// Checks the sizes against their plausible ranges (`procedure::plausible`).
    pub fn check(&self) -> Result<(), String> {
        use crate::procedure::plausible as p;
        for (name, v, range) in [
            (
                "heads from the crossing",
                self.heads_from_crossing_mm,
                p::HEADS_FROM_CROSSING_MM,
            ),
            ("head size", self.head_size_mm, p::HEAD_SIZE_MM),
            (
                "heads above the beams",
                self.heads_above_beams_mm,
                p::HEADS_ABOVE_BEAMS_MM,
            ),
            (
                "free depth under the beams",
                self.free_depth_mm,
                p::FREE_DEPTH_MM,
            ),
        ] {
            range.check(v).map_err(|why| {
                format!("sensor housing: {name}: {why} (from the sensor's drawing)")
            })?;
        }
        Ok(())
    }

    /// The housing's boxes in the sensor frame of a sensor whose Y beam is at `epsilon_rad`
    /// from its X beam.
    pub fn boxes(&self, epsilon_rad: f64) -> Vec<BodyBox> {
        let z_low = -self.free_depth_mm;
        let z_high = self.heads_above_beams_mm;
        let head_half = Vector3::new(
            self.head_size_mm / 2.0,
            self.head_size_mm / 2.0,
            (z_high - z_low) / 2.0,
        );
        let from_centre = self.heads_from_crossing_mm + self.head_size_mm / 2.0;
        let mut boxes = Vec::with_capacity(5);
        for (beam, along) in [
            (Beam::X, Vector3::x()),
            (
                Beam::Y,
                Vector3::new(epsilon_rad.cos(), epsilon_rad.sin(), 0.0),
            ),
        ] {
            for (part, sign) in [
                (BodyPart::Emitter(beam), -1.0),
                (BodyPart::Receiver(beam), 1.0),
            ] {
                let c = along * (sign * from_centre);
                boxes.push(BodyBox {
                    part,
                    centre: Point3::new(c.x, c.y, (z_high + z_low) / 2.0),
                    along,
                    half: head_half,
                });
            }
        }
        let plate_half = self.heads_from_crossing_mm + self.head_size_mm;
        boxes.push(BodyBox {
            part: BodyPart::BasePlate,
            centre: Point3::new(0.0, 0.0, z_low - 10.0),
            along: Vector3::x(),
            half: Vector3::new(plate_half, plate_half, 10.0),
        });
        boxes
    }
}

/// How close the pin comes to the housing: the gap between the pin's surface and the nearest
/// part (negative: into it) and, for a motion, at which fraction of its path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Clearance {
    pub gap_mm: f64,
    pub part: BodyPart,
    pub at_fraction: f64,
}

/// The pin's axis points checked, flange to tip, at most this far apart, mm.
const PIN_STEP_MM: f64 = 2.0;

/// The housing as seen from the base frame: its boxes and where the sensor is.
#[derive(Debug, Clone, PartialEq)]
pub struct PlacedBody {
    pub boxes: Vec<BodyBox>,
    pub sensor_from_base: Isometry3<f64>,
}

impl PlacedBody {
    pub fn new(body: &SensorBody, base_from_sensor: &Isometry3<f64>, epsilon_rad: f64) -> Self {
        PlacedBody {
            boxes: body.boxes(epsilon_rad),
            sensor_from_base: base_from_sensor.inverse(),
        }
    }

    /// The pin's clearance held at one flange pose.
    pub fn pin_clearance(&self, pin: &PinGeometry, base_from_flange: &Isometry3<f64>) -> Clearance {
        let steps = (pin.length_mm / PIN_STEP_MM).ceil().max(1.0) as usize;
        let sensor_from_flange = self.sensor_from_base * base_from_flange;
        let mut nearest = Clearance {
            gap_mm: f64::INFINITY,
            part: BodyPart::BasePlate,
            at_fraction: 0.0,
        };
        for i in 0..=steps {
            let along_pin = pin.length_mm * i as f64 / steps as f64;
            let p = sensor_from_flange * Point3::new(0.0, 0.0, along_pin);
            for b in &self.boxes {
                let gap = b.distance_mm(&p) - pin.diameter_mm / 2.0;
                if gap < nearest.gap_mm {
                    nearest = Clearance {
                        gap_mm: gap,
                        part: b.part,
                        at_fraction: 0.0,
                    };
                }
            }
        }
        nearest
    }

    /// The pin's least clearance along a linear motion, sampled finely enough that no point
    /// of the pin moves more than 1 mm between two looks.
    pub fn swept_clearance(&self, pin: &PinGeometry, path: &LinearPath) -> Clearance {
        let reach_mm =
            path.length_mm() + path.turn_rad() * (pin.length_mm + path.pivot_in_flange.norm());
        let steps = reach_mm.ceil().clamp(1.0, 2000.0) as usize;
        let mut nearest = self.pin_clearance(pin, &path.base_from_flange(0.0));
        for i in 1..=steps {
            let s = i as f64 / steps as f64;
            let mut here = self.pin_clearance(pin, &path.base_from_flange(s));
            if here.gap_mm < nearest.gap_mm {
                here.at_fraction = s;
                nearest = here;
            }
        }
        nearest
    }
}

/// The housing check of the motion guard: every linear motion sweeps the pin clear of the
/// housing by [`MOTION_CLEARANCE_MM`] plus the uncertainty of where the sensor is.
#[derive(Debug, Clone, PartialEq)]
pub struct HousingGuard {
    pub body: PlacedBody,
    pub pin: PinGeometry,
    pub min_gap_mm: f64,
}

impl HousingGuard {
    /// The guard for a commissioning from these stations.
    pub fn from_stations(
        body: &SensorBody,
        stations: &[JogStation; 4],
        pin: &PinGeometry,
    ) -> Option<Self> {
        let (frame, _) = estimate_from_stations(stations, pin)?;
        Some(HousingGuard {
            body: PlacedBody::new(body, &frame.base_from_sensor, frame.epsilon_rad),
            pin: *pin,
            min_gap_mm: MOTION_CLEARANCE_MM + STATIONS_UNCERTAINTY_MM,
        })
    }

    /// Where a motion from `from` would bring the pin too near the housing, if it would.
    pub fn too_near(&self, from: &Isometry3<f64>, motion: &Motion) -> Option<Clearance> {
        let Motion::Linear {
            to,
            pivot_in_flange,
            ..
        } = motion
        else {
            // A circle keeps its orientation on one circle; commissioning runs none.
            return None;
        };
        let clearance = self
            .body
            .swept_clearance(&self.pin, &LinearPath::new(from, to, pivot_in_flange));
        (clearance.gap_mm < self.min_gap_mm).then_some(clearance)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_point_inside_a_head_is_at_zero_and_one_beside_it_at_its_distance() {
        let body = SensorBody {
            heads_from_crossing_mm: 70.0,
            head_size_mm: 30.0,
            heads_above_beams_mm: 25.0,
            free_depth_mm: 80.0,
        };
        let boxes = body.boxes(std::f64::consts::FRAC_PI_2);
        let x_receiver = boxes
            .iter()
            .find(|b| b.part == BodyPart::Receiver(Beam::X))
            .unwrap();
        // The X receiver head spans x 70..100, y -15..15, z -80..25.
        assert_eq!(x_receiver.distance_mm(&Point3::new(85.0, 0.0, 0.0)), 0.0);
        assert!((x_receiver.distance_mm(&Point3::new(60.0, 0.0, 0.0)) - 10.0).abs() < 1e-12);
        assert!((x_receiver.distance_mm(&Point3::new(85.0, 0.0, 30.0)) - 5.0).abs() < 1e-12);
        let y_emitter = boxes
            .iter()
            .find(|b| b.part == BodyPart::Emitter(Beam::Y))
            .unwrap();
        // The Y beam along sensor y: its emitter at y -100..-70.
        assert!((y_emitter.distance_mm(&Point3::new(0.0, -60.0, 0.0)) - 10.0).abs() < 1e-9);
        assert!((y_emitter.distance_mm(&Point3::new(20.0, -85.0, 0.0)) - 5.0).abs() < 1e-9);
    }
}
