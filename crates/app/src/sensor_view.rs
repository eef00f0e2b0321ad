//! Where the sensor and the pin are as the app knows them: the sensor frame (measured, or
//! estimated from where A to D should be), its housing, and the live pin on it; what the jog
//! views draw and what a turn of the pin is checked against.

use nalgebra::{Isometry3, Point3, Vector3};

use crate::geometry::{JogPoint, SensorFrame};
use crate::procedure::sensor_body::{
    PlacedBody, STATIONS_UNCERTAINTY_MM, estimate_from_stations, upright_frame,
};

use super::{CellChoice, Model};

/// The virtual cell's technician jogs within ±3 mm along the beam of where a point should be.
const INTENDED_UNCERTAINTY_MM: f64 = 3.0;
/// A commissioned frame is good to a small fraction of this, mm.
const COMMISSIONED_UNCERTAINTY_MM: f64 = 0.5;
/// The pin counts as vertical within this of straight down, degrees.
pub const PIN_VERTICAL_DEG: f64 = 10.0;

/// What the sensor's position is known from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EstimateSource {
    Commissioned,
    JogStations,
    VirtualCellTargets,
}

impl EstimateSource {
    /// In a few words, for a drawing's caption.
    pub fn short(self) -> &'static str {
        match self {
            EstimateSource::Commissioned => "as commissioned",
            EstimateSource::JogStations => "from the jog stations",
            EstimateSource::VirtualCellTargets => "from the planned points",
        }
    }

    pub fn describe(self) -> &'static str {
        match self {
            EstimateSource::Commissioned => "as commissioned",
            EstimateSource::JogStations => "estimated from the jog stations",
            EstimateSource::VirtualCellTargets => {
                "taken from where the virtual cell's points are meant to be"
            }
        }
    }
}

/// Where the sensor is, as far as the app knows.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorEstimate {
    pub frame: SensorFrame,
    /// A, B, C, D, base frame: measured once commissioned, the targets before.
    pub points: [Point3<f64>; 4],
    pub source: EstimateSource,
    /// How far the frame may be off, mm.
    pub uncertainty_mm: f64,
    /// The housing placed on the frame.
    pub body: PlacedBody,
}

/// Which point of the pin the jog views follow: the tip while the pin is vertical (the
/// lateral pass cuts the beam just above it), the middle while it is horizontal (the
/// vertical pass cuts the beam there).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PinMark {
    Tip,
    Middle,
}

/// The pin on the sensor drawing, refreshed from the robot.
#[derive(Debug, Clone, PartialEq)]
pub struct PinOnSensor {
    /// Flange, followed point and tip, sensor frame, mm.
    pub flange: Point3<f64>,
    pub mark: PinMark,
    pub marked: Point3<f64>,
    pub tip: Point3<f64>,
    /// How far the pin is turned from vertical, degrees.
    pub from_vertical_deg: f64,
}

impl Model {
    /// The sensor frame and housing: measured if commissioned, else estimated from the jog
    /// stations (robot) or from where the virtual cell's points are meant to be. `None`
    /// before connecting, on a robot without jog stations, or for a frame that is not
    /// upright ([`upright_frame`]).
    pub fn sensor_estimate(&self) -> Option<SensorEstimate> {
        let cell = self.cell.connected.as_ref()?;
        let (frame, points, source, uncertainty_mm) = if let Some(c) = &self.commissioning.sensor {
            (
                (!c.frame.z_axis_points_down()).then_some(c.frame)?,
                c.points,
                EstimateSource::Commissioned,
                COMMISSIONED_UNCERTAINTY_MM,
            )
        } else if let (Some(_), CellChoice::Ur(setup)) = (&cell.robot, &self.cell.choice) {
            let stations = setup.jog_stations().ok()?;
            let (frame, points) = estimate_from_stations(&stations, &cell.pin)?;
            (
                frame,
                points,
                EstimateSource::JogStations,
                STATIONS_UNCERTAINTY_MM,
            )
        } else {
            let points = cell.targets?;
            (
                upright_frame(&points)?,
                points,
                EstimateSource::VirtualCellTargets,
                INTENDED_UNCERTAINTY_MM,
            )
        };
        Some(SensorEstimate {
            body: PlacedBody::new(
                &cell.sensor_body,
                &frame.base_from_sensor,
                frame.epsilon_rad,
            ),
            frame,
            points,
            source,
            uncertainty_mm,
        })
    }

    /// The pin where the robot says the flange is now, in the sensor frame of `estimate`
    /// (`None` while a tool, not the pin, is on the flange).
    pub fn pin_on_sensor(&self, estimate: &SensorEstimate) -> Option<PinOnSensor> {
        if !self.commissioning.pin_on_flange {
            return None;
        }
        let cell = self.cell.connected.as_ref()?;
        let flange = self.cell.status.as_ref()?.base_from_flange;
        Some(pin_on_sensor(
            &estimate.frame.base_from_sensor.inverse(),
            &flange,
            cell.pin.length_mm,
        ))
    }

    /// How far the pin (flange z) is turned from straight down, degrees, when more than
    /// [`PIN_VERTICAL_DEG`]; `None` when it is vertical or the robot's pose is not known yet.
    pub fn pin_turned_from_vertical_deg(&self) -> Option<f64> {
        let deg = from_vertical_deg(&self.cell.status.as_ref()?.base_from_flange);
        (deg > PIN_VERTICAL_DEG).then_some(deg)
    }

    /// Why an automatic sweep must not start from where the robot is: the pin left turned
    /// (by a manual jog) would turn back while the robot moves to A, sweeping through the
    /// sensor. `None` when the pin is vertical or the robot's pose is not known yet.
    pub fn pin_left_turned(&self) -> Option<String> {
        self.pin_turned_from_vertical_deg().map(|from_vertical_deg| {
            format!(
                "the pin is turned {from_vertical_deg:.0}° from vertical (left so by the manual jog?): lift it clear of the sensor and press Pin vertical in the manual jog panel, then start the sweep; it would otherwise turn back while the robot moves to A"
            )
        })
    }

    /// The point the manual capture is at now, as a target in the sensor frame.
    pub fn manual_target(&self, estimate: &SensorEstimate) -> (JogPoint, Point3<f64>) {
        let point = self.commissioning.manual.point;
        let sensor_from_base = estimate.frame.base_from_sensor.inverse();
        (point, sensor_from_base * estimate.points[point.index()])
    }
}

/// How far the pin, on the flange z axis, is turned from pointing straight down, degrees.
fn from_vertical_deg(base_from_flange: &Isometry3<f64>) -> f64 {
    (base_from_flange.rotation * Vector3::z())
        .angle(&-Vector3::z())
        .to_degrees()
}

/// The pin on the flange `base_from_flange` in the sensor frame.
pub fn pin_on_sensor(
    sensor_from_base: &Isometry3<f64>,
    base_from_flange: &Isometry3<f64>,
    pin_length_mm: f64,
) -> PinOnSensor {
    let from_vertical_deg = from_vertical_deg(base_from_flange);
    let mark = if from_vertical_deg <= 45.0 {
        PinMark::Tip
    } else {
        PinMark::Middle
    };
    let at = |along: f64| sensor_from_base * (base_from_flange * Point3::new(0.0, 0.0, along));
    PinOnSensor {
        flange: at(0.0),
        mark,
        marked: match mark {
            PinMark::Tip => at(pin_length_mm),
            PinMark::Middle => at(pin_length_mm / 2.0),
        },
        tip: at(pin_length_mm),
        from_vertical_deg,
    }
}
