//! Trace files: everything a procedure run saw and did, to re-analyse offline or send to
//! support. Plain-text JSON, versioned; samples and motions in the robot's own units (UR:
//! metres, rotation vectors in radians, seconds, input bit masks). See `docs/trace-format.md`.

use std::path::Path;

use nalgebra::{Isometry3, Point3, Quaternion, Translation3, Unit, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use super::FileError;
use crate::geometry::{Direction, SensorFrame};
use crate::procedure::plausible;
use crate::procedure::{
    CalibrationKind, CalibrationPlan, CalibrationSettings, CommissioningPlan,
    CommissioningSettings, JogStation, PinGeometry, RecordedStep, Recording, Step, StepKind,
    StepTag, StopWhen, ToolGuess,
};
use crate::robot::{
    CircleMotion, DigitalInputs, Motion, MotionId, MotionStatus, RobotMode, SafetyStatus, Sample,
};
use crate::signal::SensorWiring;

/// No frame of a robot cell is farther than this from the robot's base, mm.
pub const MAX_CELL_MM: f64 = 10_000.0;

/// The format's name, in every trace's first field.
pub const FORMAT: &str = "tcfcal-trace";
/// The version this program writes and reads.
pub const VERSION: u32 = 1;

/// The columns of a sample row.
pub const SAMPLE_COLUMNS: [&str; 15] = [
    "time_s",
    "x_m",
    "y_m",
    "z_m",
    "rx_rad",
    "ry_rad",
    "rz_rad",
    "digital_inputs",
    "robot_mode",
    "safety",
    "executing_id",
    "last_over_id",
    "aborted_first_id",
    "aborted_last_id",
    "moving",
];

pub use crate::robot::ur_pose::UrPose;
use crate::robot::ur_pose::{from_metres as from_ur, to_metres as to_ur};

/// A frame of the plan (internal units): translation in mm and a unit quaternion [w, x, y, z],
/// stored exactly.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FrameMm {
    pub translation_mm: [f64; 3],
    pub quaternion_wxyz: [f64; 4],
}

/// How far from 1 a stored quaternion's norm may be: what rounding to 15 digits leaves.
const UNIT_TOLERANCE: f64 = 1e-9;

/// A stored quaternion [w, x, y, z], checked to be finite and of unit length, kept exactly:
/// a zero or scaled quaternion is refused rather than turned into a rotation and a scale.
pub fn checked_unit_quaternion(wxyz: [f64; 4]) -> Result<UnitQuaternion<f64>, String> {
    let [w, i, j, k] = wxyz;
    let q = Quaternion::new(w, i, j, k);
    if !wxyz.iter().all(|v| v.is_finite()) {
        return Err("holds a number that is not finite".into());
    }
    let norm = q.norm();
    if (norm - 1.0).abs() > UNIT_TOLERANCE {
        return Err(format!(
            "is not a unit quaternion (its norm is {norm}, not 1): the file was edited by hand or damaged"
        ));
    }
    Ok(UnitQuaternion::new_unchecked(q))
}

impl FrameMm {
    pub fn new(pose: &Isometry3<f64>) -> Self {
        let t = pose.translation.vector;
        let q = pose.rotation.quaternion();
        FrameMm {
            translation_mm: [t.x, t.y, t.z],
            quaternion_wxyz: [q.w, q.i, q.j, q.k],
        }
    }

    pub fn pose(&self) -> Isometry3<f64> {
        let [w, i, j, k] = self.quaternion_wxyz;
        Isometry3::from_parts(
            Translation3::from(Vector3::from(self.translation_mm)),
            UnitQuaternion::new_unchecked(Quaternion::new(w, i, j, k)),
        )
    }

    /// The pose, once its numbers are checked: finite, the quaternion of unit length, the
    /// translation within a robot cell. The error names the part that is wrong.
    pub fn checked_pose(&self) -> Result<Isometry3<f64>, String> {
        let rotation = checked_unit_quaternion(self.quaternion_wxyz)
            .map_err(|why| format!("quaternion_wxyz {why}"))?;
        let t = Vector3::from(self.translation_mm);
        if !t.iter().all(|v| v.is_finite()) {
            return Err("translation_mm holds a number that is not finite".into());
        }
        if t.norm() > MAX_CELL_MM {
            return Err(format!(
                "translation_mm is {:.0} mm away, farther than any robot cell ({} m): the numbers are not mm",
                t.norm(),
                MAX_CELL_MM / 1000.0
            ));
        }
        Ok(Isometry3::from_parts(Translation3::from(t), rotation))
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SensorFrameTrace {
    pub base_from_sensor: FrameMm,
    pub y_beam_direction: [f64; 3],
    pub epsilon_rad: f64,
    pub skew_mm: f64,
    pub x_beam_height_mm: f64,
    pub y_beam_height_mm: f64,
}

impl SensorFrameTrace {
    pub fn new(f: &SensorFrame) -> Self {
        let m = f.y_beam_direction;
        SensorFrameTrace {
            base_from_sensor: FrameMm::new(&f.base_from_sensor),
            y_beam_direction: [m.x, m.y, m.z],
            epsilon_rad: f.epsilon_rad,
            skew_mm: f.skew_mm,
            x_beam_height_mm: f.x_beam_height_mm,
            y_beam_height_mm: f.y_beam_height_mm,
        }
    }

    pub fn frame(&self) -> SensorFrame {
        SensorFrame {
            base_from_sensor: self.base_from_sensor.pose(),
            y_beam_direction: Unit::new_unchecked(Vector3::from(self.y_beam_direction)),
            epsilon_rad: self.epsilon_rad,
            skew_mm: self.skew_mm,
            x_beam_height_mm: self.x_beam_height_mm,
            y_beam_height_mm: self.y_beam_height_mm,
        }
    }
}

/// The inputs of a calibration plan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CalibrationPlanTrace {
    pub kind: CalibrationKind,
    pub sensor_frame: SensorFrameTrace,
    pub wiring: SensorWiring,
    pub guess_flange_from_tool: FrameMm,
    pub guess_half_width_mm: f64,
    pub reference_flange_from_tool: Option<FrameMm>,
    pub tip_detection_height_mm: [f64; 2],
    pub settings: CalibrationSettings,
}

/// The inputs of a commissioning plan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CommissioningPlanTrace {
    pub stations_base_from_flange: [FrameMm; 4],
    pub pin: PinGeometry,
    pub wiring: SensorWiring,
    pub settings: CommissioningSettings,
}

/// Which procedure the trace is of, with its inputs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "procedure", rename_all = "snake_case")]
pub enum ProcedureTrace {
    Calibration(Box<CalibrationPlanTrace>),
    Commissioning(Box<CommissioningPlanTrace>),
}

impl ProcedureTrace {
    pub fn calibration(plan: &CalibrationPlan) -> Self {
        ProcedureTrace::Calibration(Box::new(CalibrationPlanTrace {
            kind: plan.kind,
            sensor_frame: SensorFrameTrace::new(&plan.frame),
            wiring: plan.wiring,
            guess_flange_from_tool: FrameMm::new(&plan.guess.flange_from_tool),
            guess_half_width_mm: plan.guess.half_width_mm,
            reference_flange_from_tool: plan.reference.as_ref().map(FrameMm::new),
            tip_detection_height_mm: plan.tip_detection_height_mm,
            settings: plan.settings,
        }))
    }

    pub fn commissioning(plan: &CommissioningPlan) -> Self {
        let s = |i: usize| FrameMm::new(&plan.stations[i].base_from_flange);
        ProcedureTrace::Commissioning(Box::new(CommissioningPlanTrace {
            stations_base_from_flange: [s(0), s(1), s(2), s(3)],
            pin: plan.pin,
            wiring: plan.wiring,
            settings: plan.settings,
        }))
    }
}

impl CalibrationPlanTrace {
    pub fn plan(&self) -> CalibrationPlan {
        CalibrationPlan {
            kind: self.kind,
            frame: self.sensor_frame.frame(),
            wiring: self.wiring,
            guess: ToolGuess {
                flange_from_tool: self.guess_flange_from_tool.pose(),
                half_width_mm: self.guess_half_width_mm,
            },
            reference: self.reference_flange_from_tool.map(|f| f.pose()),
            tip_detection_height_mm: self.tip_detection_height_mm,
            settings: self.settings,
        }
    }
}

impl CommissioningPlanTrace {
    pub fn plan(&self) -> CommissioningPlan {
        let station = |i: usize| JogStation {
            base_from_flange: self.stations_base_from_flange[i].pose(),
        };
        CommissioningPlan {
            stations: [station(0), station(1), station(2), station(3)],
            pin: self.pin,
            wiring: self.wiring,
            settings: self.settings,
        }
    }
}

/// A commanded motion in robot units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum MotionTrace {
    Linear {
        to: UrPose,
        pivot_in_flange_m: [f64; 3],
        speed_m_s: f64,
        accel_m_s2: f64,
    },
    Circle {
        centre_m: [f64; 3],
        normal: [f64; 3],
        zero_direction: [f64; 3],
        radius_m: f64,
        start_angle_rad: f64,
        turns: f64,
        direction: Direction,
        speed_m_s: f64,
        accel_m_s2: f64,
        pivot_in_flange_m: [f64; 3],
    },
}

fn m(v: &Vector3<f64>) -> [f64; 3] {
    [v.x / 1000.0, v.y / 1000.0, v.z / 1000.0]
}

fn mm(v: &[f64; 3]) -> Vector3<f64> {
    Vector3::new(v[0] * 1000.0, v[1] * 1000.0, v[2] * 1000.0)
}

impl MotionTrace {
    pub fn new(motion: &Motion) -> Self {
        match motion {
            Motion::Linear {
                to,
                pivot_in_flange,
                speed_mm_s,
                accel_mm_s2,
            } => MotionTrace::Linear {
                to: to_ur(to),
                pivot_in_flange_m: m(pivot_in_flange),
                speed_m_s: speed_mm_s / 1000.0,
                accel_m_s2: accel_mm_s2 / 1000.0,
            },
            Motion::Circle(c) => MotionTrace::Circle {
                centre_m: m(&c.centre.coords),
                normal: [c.normal.x, c.normal.y, c.normal.z],
                zero_direction: [c.zero_direction.x, c.zero_direction.y, c.zero_direction.z],
                radius_m: c.radius_mm / 1000.0,
                start_angle_rad: c.start_angle_rad,
                turns: c.turns,
                direction: c.direction,
                speed_m_s: c.speed_mm_s / 1000.0,
                accel_m_s2: c.accel_mm_s2 / 1000.0,
                pivot_in_flange_m: m(&c.pivot_in_flange),
            },
        }
    }

    pub fn motion(&self) -> Motion {
        match self {
            MotionTrace::Linear {
                to,
                pivot_in_flange_m,
                speed_m_s,
                accel_m_s2,
            } => Motion::Linear {
                to: from_ur(to),
                pivot_in_flange: mm(pivot_in_flange_m),
                speed_mm_s: speed_m_s * 1000.0,
                accel_mm_s2: accel_m_s2 * 1000.0,
            },
            MotionTrace::Circle {
                centre_m,
                normal,
                zero_direction,
                radius_m,
                start_angle_rad,
                turns,
                direction,
                speed_m_s,
                accel_m_s2,
                pivot_in_flange_m,
            } => Motion::Circle(CircleMotion {
                centre: Point3::from(mm(centre_m)),
                normal: Unit::new_normalize(Vector3::from(*normal)),
                zero_direction: Unit::new_normalize(Vector3::from(*zero_direction)),
                radius_mm: radius_m * 1000.0,
                start_angle_rad: *start_angle_rad,
                turns: *turns,
                direction: *direction,
                speed_mm_s: speed_m_s * 1000.0,
                accel_mm_s2: accel_m_s2 * 1000.0,
                pivot_in_flange: mm(pivot_in_flange_m),
            }),
        }
    }
}

/// When a motion stops early on the beams.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StopWhenTrace {
    BothClear,
    BothBlocked,
    PassedThroughX,
    PassedThroughY,
    /// `{"cuts_each": {"cuts": 3, "after_ms": 58}}`.
    CutsEach {
        cuts: u16,
        after_ms: u16,
    },
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepTrace {
    pub purpose: String,
    pub kind: StepKind,
    pub index: u16,
    pub motion: MotionTrace,
    pub stop_when: Option<StopWhenTrace>,
    pub require_beams_clear: bool,
    pub motion_id: Option<u64>,
    pub sent_s: f64,
    pub started_s: Option<f64>,
    pub over_s: Option<f64>,
    pub stopped_on_condition: bool,
}

impl StepTrace {
    fn new(r: &RecordedStep) -> Self {
        StepTrace {
            purpose: r.step.purpose.clone(),
            kind: r.step.tag.kind,
            index: r.step.tag.index,
            motion: MotionTrace::new(&r.step.motion),
            stop_when: r.step.stop_when.map(|s| match s {
                StopWhen::BothClear => StopWhenTrace::BothClear,
                StopWhen::BothBlocked => StopWhenTrace::BothBlocked,
                StopWhen::PassedThrough(crate::geometry::Beam::X) => StopWhenTrace::PassedThroughX,
                StopWhen::PassedThrough(crate::geometry::Beam::Y) => StopWhenTrace::PassedThroughY,
                StopWhen::CutsEach { cuts, after_ms } => StopWhenTrace::CutsEach { cuts, after_ms },
            }),
            require_beams_clear: r.step.require_beams_clear,
            motion_id: r.id.map(|id| id.0),
            sent_s: r.sent_s,
            started_s: r.started_s,
            over_s: r.over_s,
            stopped_on_condition: r.stopped_on_condition,
        }
    }

    fn recorded(&self) -> RecordedStep {
        RecordedStep {
            step: Step {
                motion: self.motion.motion(),
                stop_when: self.stop_when.map(|s| match s {
                    StopWhenTrace::BothClear => StopWhen::BothClear,
                    StopWhenTrace::BothBlocked => StopWhen::BothBlocked,
                    StopWhenTrace::PassedThroughX => {
                        StopWhen::PassedThrough(crate::geometry::Beam::X)
                    }
                    StopWhenTrace::PassedThroughY => {
                        StopWhen::PassedThrough(crate::geometry::Beam::Y)
                    }
                    StopWhenTrace::CutsEach { cuts, after_ms } => {
                        StopWhen::CutsEach { cuts, after_ms }
                    }
                }),
                require_beams_clear: self.require_beams_clear,
                purpose: self.purpose.clone(),
                tag: StepTag {
                    kind: self.kind,
                    index: self.index,
                },
            },
            id: self.motion_id.map(MotionId),
            sent_s: self.sent_s,
            started_s: self.started_s,
            over_s: self.over_s,
            stopped_on_condition: self.stopped_on_condition,
        }
    }
}

/// The whole trace file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TraceFile {
    pub format: String,
    pub version: u32,
    pub software: String,
    /// Free text: where the run happened (a scenario and seed, or a robot's address).
    pub source: String,
    #[serde(flatten)]
    pub procedure: ProcedureTrace,
    pub steps: Vec<StepTrace>,
    pub sample_columns: Vec<String>,
    pub samples: Vec<[f64; 15]>,
    /// The result as the run printed it (JSON), or the error that ended the run.
    pub result: Option<serde_json::Value>,
    pub error: Option<String>,
}

/// How long after the last sample a recorded step may still end, s: a step's end is the
/// time of a sample, so anything beyond one gap means samples are missing.
const SAMPLE_COVER_S: f64 = 0.5;

fn check_sensor_frame(f: &SensorFrameTrace) -> Result<(), (String, String)> {
    f.base_from_sensor
        .checked_pose()
        .map_err(|p| ("base_from_sensor".to_owned(), p))?;
    let m = Vector3::from(f.y_beam_direction);
    if !(m.iter().all(|v| v.is_finite()) && (m.norm() - 1.0).abs() < 1e-6) {
        return Err((
            "y_beam_direction".into(),
            format!("must be a unit vector (its length is {})", m.norm()),
        ));
    }
    if !(f.epsilon_rad.is_finite() && f.epsilon_rad > 0.0 && f.epsilon_rad < std::f64::consts::PI) {
        return Err((
            "epsilon_rad".into(),
            format!("is {}; a beam angle lies between 0 and π", f.epsilon_rad),
        ));
    }
    for (name, v) in [
        ("skew_mm", f.skew_mm),
        ("x_beam_height_mm", f.x_beam_height_mm),
        ("y_beam_height_mm", f.y_beam_height_mm),
    ] {
        if !v.is_finite() {
            return Err((name.into(), "is not a finite number".into()));
        }
    }
    Ok(())
}

fn check_motion(m: &MotionTrace) -> Result<(), String> {
    let finite = |values: &[f64]| values.iter().all(|v| v.is_finite());
    let (speed, accel) = match m {
        MotionTrace::Linear {
            to,
            pivot_in_flange_m,
            speed_m_s,
            accel_m_s2,
        } => {
            if !(finite(to) && finite(pivot_in_flange_m)) {
                return Err("holds a number that is not finite".into());
            }
            (*speed_m_s, *accel_m_s2)
        }
        MotionTrace::Circle {
            centre_m,
            normal,
            zero_direction,
            radius_m,
            start_angle_rad,
            turns,
            speed_m_s,
            accel_m_s2,
            pivot_in_flange_m,
            ..
        } => {
            if !(finite(centre_m)
                && finite(normal)
                && finite(zero_direction)
                && finite(pivot_in_flange_m)
                && start_angle_rad.is_finite())
            {
                return Err("holds a number that is not finite".into());
            }
            for (name, v) in [("normal", normal), ("zero_direction", zero_direction)] {
                if Vector3::from(*v).norm() < 1e-9 {
                    return Err(format!("{name} is a zero vector; it must give a direction"));
                }
            }
            for (name, v) in [("radius_m", *radius_m), ("turns", *turns)] {
                if !(v.is_finite() && v > 0.0) {
                    return Err(format!("{name} is {v}; it must be a positive number"));
                }
            }
            (*speed_m_s, *accel_m_s2)
        }
    };
    for (name, v) in [("speed_m_s", speed), ("accel_m_s2", accel)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(format!("{name} is {v}; it must be a positive number"));
        }
    }
    Ok(())
}

/// The largest time stamp a sample may carry, s (a controller's clock runs from its boot).
const MAX_TIME_S: f64 = 1e9;

fn check_sample(row: &[f64; 15]) -> Result<(), String> {
    if let Some(c) = row.iter().position(|v| !v.is_finite()) {
        return Err(format!("{} is not a finite number", SAMPLE_COLUMNS[c]));
    }
    // Finite but absurd values overflow later (metres to mm, differences of times) and would
    // end in a message about missing samples or a lost link: refuse them here, by name.
    let max_m = crate::geometry::MAX_CELL_MM / 1000.0;
    for c in 1..4 {
        if row[c].abs() > max_m {
            return Err(format!(
                "{} is {}, farther from the robot's base than any robot cell ({max_m} m): the \
                 trace is damaged or was not written by tcfcal",
                SAMPLE_COLUMNS[c],
                crate::procedure::plausible::shown(row[c])
            ));
        }
    }
    let rotation = (row[4] * row[4] + row[5] * row[5] + row[6] * row[6]).sqrt();
    // Finite: every number of the row was checked above.
    if rotation > 4.0 * std::f64::consts::PI {
        return Err(format!(
            "the rotation vector (rx_rad, ry_rad, rz_rad) turns {} rad, more than any pose \
             (UR's are at most π): the trace is damaged or was not written by tcfcal",
            crate::procedure::plausible::shown(rotation)
        ));
    }
    if row[0].abs() > MAX_TIME_S {
        return Err(format!(
            "time_s is {} s, beyond any controller's clock ({MAX_TIME_S:e} s is 31 years): the \
             trace is damaged",
            crate::procedure::plausible::shown(row[0])
        ));
    }
    let whole = |c: usize, low: f64, high: f64| -> Result<(), String> {
        let v = row[c];
        if v.fract() != 0.0 || !(low..=high).contains(&v) {
            return Err(format!(
                "{} is {v}; it must be a whole number from {low} to {high}",
                SAMPLE_COLUMNS[c]
            ));
        }
        Ok(())
    };
    // A bit mask is whole: 3.5 is no set of inputs.
    whole(7, 0.0, u32::MAX as f64)?;
    whole(8, 0.0, 2.0)?;
    whole(9, 0.0, 2.0)?;
    for c in 10..14 {
        whole(c, -1.0, 2f64.powi(53))?;
    }
    whole(14, 0.0, 1.0)?;
    Ok(())
}

fn mode_code(m: RobotMode) -> f64 {
    match m {
        RobotMode::PowerOff => 0.0,
        RobotMode::Idle => 1.0,
        RobotMode::Running => 2.0,
    }
}

fn safety_code(s: SafetyStatus) -> f64 {
    match s {
        SafetyStatus::Normal => 0.0,
        SafetyStatus::ProtectiveStop => 1.0,
        SafetyStatus::EmergencyStop => 2.0,
        SafetyStatus::Reduced => 3.0,
        SafetyStatus::SafeguardStop => 4.0,
        SafetyStatus::SystemEmergencyStop => 5.0,
        SafetyStatus::Recovery => 6.0,
        SafetyStatus::Violation => 7.0,
        SafetyStatus::Fault => 8.0,
    }
}

fn id_code(id: Option<MotionId>) -> f64 {
    id.map_or(-1.0, |i| i.0 as f64)
}

fn id_of(x: f64) -> Option<MotionId> {
    (x >= 0.0).then_some(MotionId(x as u64))
}

impl TraceFile {
    pub fn new(source: String, procedure: ProcedureTrace, recording: &Recording) -> Self {
        let samples = recording
            .samples
            .iter()
            .map(|s| {
                let p = to_ur(&s.base_from_flange);
                let (first, last) = s
                    .motion
                    .last_aborted
                    .map_or((None, None), |(a, b)| (Some(a), Some(b)));
                [
                    s.time_s,
                    p[0],
                    p[1],
                    p[2],
                    p[3],
                    p[4],
                    p[5],
                    s.inputs.0 as f64,
                    mode_code(s.robot_mode),
                    safety_code(s.safety),
                    id_code(s.motion.executing),
                    id_code(s.motion.last_over),
                    id_code(first),
                    id_code(last),
                    if s.motion.moving { 1.0 } else { 0.0 },
                ]
            })
            .collect();
        TraceFile {
            format: FORMAT.into(),
            version: VERSION,
            software: crate::software_version(),
            source,
            procedure,
            steps: recording.steps.iter().map(StepTrace::new).collect(),
            sample_columns: SAMPLE_COLUMNS.iter().map(|c| c.to_string()).collect(),
            samples,
            result: None,
            error: None,
        }
    }

    /// The recording back in internal units.
    pub fn recording(&self) -> Result<Recording, String> {
        let mut samples = Vec::with_capacity(self.samples.len());
        for (i, row) in self.samples.iter().enumerate() {
            if row.iter().any(|v| !v.is_finite()) {
                return Err(format!("sample {i} holds a number that is not finite"));
            }
            let mode = match row[8] as i64 {
                0 => RobotMode::PowerOff,
                1 => RobotMode::Idle,
                2 => RobotMode::Running,
                other => return Err(format!("sample {i}: unknown robot_mode {other}")),
            };
            let safety = match row[9] as i64 {
                0 => SafetyStatus::Normal,
                1 => SafetyStatus::ProtectiveStop,
                2 => SafetyStatus::EmergencyStop,
                3 => SafetyStatus::Reduced,
                4 => SafetyStatus::SafeguardStop,
                5 => SafetyStatus::SystemEmergencyStop,
                6 => SafetyStatus::Recovery,
                7 => SafetyStatus::Violation,
                8 => SafetyStatus::Fault,
                other => return Err(format!("sample {i}: unknown safety {other}")),
            };
            if !(0.0..=u32::MAX as f64).contains(&row[7]) {
                return Err(format!("sample {i}: digital_inputs out of range"));
            }
            let pose: UrPose = [row[1], row[2], row[3], row[4], row[5], row[6]];
            samples.push(Sample {
                time_s: row[0],
                base_from_flange: from_ur(&pose),
                inputs: DigitalInputs(row[7] as u32),
                robot_mode: mode,
                safety,
                motion: MotionStatus {
                    executing: id_of(row[10]),
                    last_over: id_of(row[11]),
                    last_aborted: id_of(row[12]).zip(id_of(row[13])),
                    moving: row[14] != 0.0,
                },
            });
        }
        if samples.windows(2).any(|w| w[1].time_s <= w[0].time_s) {
            return Err("the samples are not in time order".into());
        }
        Ok(Recording {
            samples,
            steps: self.steps.iter().map(StepTrace::recorded).collect(),
        })
    }

    /// Writes the trace atomically (a temporary file beside it, then a rename), so a failed
    /// write never leaves half a trace under the name.
    pub fn write(&self, path: &Path) -> Result<(), FileError> {
        let text = serde_json::to_string(self).map_err(|e| FileError::Field {
            path: path.display().to_string(),
            field: "(trace)".into(),
            problem: e.to_string(),
        })?;
        super::write_atomically(path, text.as_bytes())
    }

    /// Reads and checks a trace file.
    pub fn read(path: &Path) -> Result<Self, FileError> {
        let shown = path.display().to_string();
        let text = super::json::read_text(path)?;
        let probe: serde_json::Value =
            super::json::parse_value(&text).map_err(|message| FileError::Syntax {
                path: shown.clone(),
                message,
            })?;
        let field = |field: &str, problem: String| FileError::Field {
            path: shown.clone(),
            field: field.into(),
            problem,
        };
        if probe.get("format").and_then(|f| f.as_str()) != Some(FORMAT) {
            return Err(field(
                "format",
                format!("is not \"{FORMAT}\": this is not a tcfcal trace"),
            ));
        }
        match super::json::check_version(&probe, VERSION) {
            Ok(()) => {}
            Err(super::json::VersionProblem::Other(v)) => {
                return Err(field(
                    "version",
                    format!(
                        "is {v}; this tcfcal reads version {VERSION}: use the tcfcal version that wrote it"
                    ),
                ));
            }
            Err(problem) => return Err(field("version", problem.describe(VERSION))),
        }
        let trace: TraceFile =
            serde_json::from_value(probe).map_err(|e| field("(trace)", e.to_string()))?;
        trace
            .check()
            .map_err(|(name, problem)| field(&name, problem))?;
        Ok(trace)
    }

    /// Checks what the JSON types cannot say: frames finite with unit quaternions and within
    /// a cell, wiring and settings as the robot form checks them, motions with positive
    /// speeds and radii, samples with whole bit masks and codes, in time order, covering
    /// every step (a trace cut short is refused). The error is (field, problem).
    pub fn check(&self) -> Result<(), (String, String)> {
        let at = |name: &str| {
            let name = name.to_owned();
            move |problem: String| (name, problem)
        };
        let positive = |name: &str, value: f64| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err((
                    name.to_owned(),
                    format!("is {value}; it must be a positive number"),
                ))
            }
        };
        match &self.procedure {
            ProcedureTrace::Calibration(c) => {
                check_sensor_frame(&c.sensor_frame)
                    .map_err(|(f, p)| (format!("sensor_frame.{f}"), p))?;
                c.wiring.check().map_err(at("wiring"))?;
                c.guess_flange_from_tool
                    .checked_pose()
                    .map_err(at("guess_flange_from_tool"))?;
                if let Some(r) = &c.reference_flange_from_tool {
                    r.checked_pose().map_err(at("reference_flange_from_tool"))?;
                }
                positive("guess_half_width_mm", c.guess_half_width_mm)?;
                if !c.tip_detection_height_mm.iter().all(|v| v.is_finite()) {
                    return Err((
                        "tip_detection_height_mm".into(),
                        "holds a number that is not finite".into(),
                    ));
                }
                c.settings.check().map_err(at("settings"))?;
            }
            ProcedureTrace::Commissioning(c) => {
                for (i, frame) in c.stations_base_from_flange.iter().enumerate() {
                    frame
                        .checked_pose()
                        .map_err(at(&format!("stations_base_from_flange[{i}]")))?;
                }
                for (name, value, range) in [
                    (
                        "pin.diameter_mm",
                        c.pin.diameter_mm,
                        plausible::PIN_DIAMETER_MM,
                    ),
                    ("pin.length_mm", c.pin.length_mm, plausible::PIN_LENGTH_MM),
                ] {
                    range
                        .check(value)
                        .map_err(|why| (name.to_owned(), why.to_string()))?;
                }
                c.wiring.check().map_err(at("wiring"))?;
                c.settings.check().map_err(at("settings"))?;
            }
        }
        for (i, step) in self.steps.iter().enumerate() {
            check_motion(&step.motion).map_err(at(&format!("steps[{i}].motion")))?;
            for (name, t) in [
                ("sent_s", Some(step.sent_s)),
                ("started_s", step.started_s),
                ("over_s", step.over_s),
            ] {
                if t.is_some_and(|t| !t.is_finite()) {
                    return Err((
                        format!("steps[{i}].{name}"),
                        "is not a finite number".into(),
                    ));
                }
            }
        }
        if self.sample_columns != SAMPLE_COLUMNS {
            return Err((
                "sample_columns".into(),
                format!("must be {SAMPLE_COLUMNS:?} (this build's columns)"),
            ));
        }
        for (i, row) in self.samples.iter().enumerate() {
            check_sample(row).map_err(at(&format!("samples[{i}]")))?;
        }
        if self.samples.windows(2).any(|w| w[1][0] <= w[0][0]) {
            return Err(("samples".into(), "are not in time order".into()));
        }
        // A trace cut short (a full disk, a copy interrupted) can still be valid JSON once
        // closed: its samples end before its steps do.
        let last_sample_s = self.samples.last().map(|r| r[0]);
        for (i, step) in self.steps.iter().enumerate() {
            // Start and end are times of samples: the samples must reach them.
            let Some(end) = step.over_s.or(step.started_s) else {
                continue;
            };
            if last_sample_s.is_none_or(|last| end > last + SAMPLE_COVER_S) {
                return Err((
                    "samples".into(),
                    format!(
                        "end at {} but step {i} ran until {end:.3} s: the trace was cut short",
                        last_sample_s.map_or("the start".into(), |t| format!("{t:.3} s"))
                    ),
                ));
            }
        }
        Ok(())
    }
}
