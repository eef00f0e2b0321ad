//! Scenarios of the virtual cell: TOML files naming every parameter with its unit, loaded by
//! built-in name or by path, validated with errors that name the field and what to do.
//!
//! The built-ins live in `assets/scenarios/` and are compiled in, so a name works anywhere.

use std::path::Path;

use serde::Deserialize;
use thiserror::Error;

use super::arm::ArmSpec;
use super::sensor::{BeamFaults, LatencyJumps};
use super::tool::ToolFault;

/// Built-in scenarios: (name, TOML text).
const BUILTINS: &[(&str, &str)] = &[
    (
        "ideal",
        include_str!("../../../assets/scenarios/ideal.toml"),
    ),
    (
        "ur10e-nominal",
        include_str!("../../../assets/scenarios/ur10e-nominal.toml"),
    ),
    (
        "ur10-cb3",
        include_str!("../../../assets/scenarios/ur10-cb3.toml"),
    ),
    (
        "stress",
        include_str!("../../../assets/scenarios/stress.toml"),
    ),
];

/// Why a scenario cannot be used.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ScenarioError {
    /// Neither a built-in name nor an existing file.
    #[error("no scenario `{name}`: not a built-in (one of: {known}) and no such file")]
    Unknown { name: String, known: String },
    /// The file exists but cannot be read.
    #[error("cannot read scenario file {path}: {message}")]
    Io { path: String, message: String },
    /// Not TOML, or not the shape of a scenario.
    #[error("scenario {source_name}: {message}")]
    Parse {
        source_name: String,
        message: String,
    },
    /// A value is out of range.
    #[error("scenario {source_name}: `{field}` {problem}")]
    Invalid {
        source_name: String,
        field: &'static str,
        problem: String,
    },
}

/// A complete description of one virtual cell.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name.
    pub name: String,
    /// What the scenario is for.
    pub description: String,
    /// Robot and controller.
    pub robot: RobotSpec,
    /// Noise of the robot.
    pub noise: NoiseSpec,
    /// What the arm does that its encoders do not report (none: a perfect arm).
    #[serde(default)]
    pub arm: ArmSpec,
    /// The cross-laser sensor.
    pub sensor: SensorSpec,
    /// The tool being calibrated.
    pub tool: ToolSpec,
    /// The calibration pin.
    pub pin: PinSpec,
    /// Faults present from the start.
    #[serde(default)]
    pub faults: FaultSpec,
}

/// Robot and controller parameters.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSpec {
    /// Controller sample rate, Hz (500 e-Series, 125 CB3).
    pub rate_hz: f64,
    /// Maximum tool speed, mm/s.
    pub max_speed_mm_s: f64,
    /// Maximum tool acceleration, mm/s².
    pub max_accel_mm_s2: f64,
    /// Maximum rotational speed, deg/s.
    pub max_angular_speed_deg_s: f64,
    /// Maximum rotational acceleration, deg/s².
    pub max_angular_accel_deg_s2: f64,
    /// Deceleration of a stop, mm/s².
    pub stop_decel_mm_s2: f64,
    /// Flange position at start, base frame, mm.
    pub start_position_mm: [f64; 3],
    /// Flange orientation at start as a rotation vector (UR rx, ry, rz), degrees.
    pub start_rotvec_deg: [f64; 3],
}

/// Noise of the robot.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoiseSpec {
    /// Reported pose minus true pose, standard deviation per axis, mm.
    pub report_sigma_mm: f64,
    /// Correlation time of the report noise, ms (0: white).
    pub report_corr_time_ms: f64,
    /// True flange minus commanded path, standard deviation per axis, mm.
    pub path_sigma_mm: f64,
    /// Correlation time of the path noise, ms (0: white).
    pub path_corr_time_ms: f64,
    /// Probability that a sample is lost, 0..0.5.
    pub drop_probability: f64,
}

/// The cross-laser sensor.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorSpec {
    /// Sensor origin M (midpoint of the beams' common perpendicular), base frame, mm.
    pub origin_mm: [f64; 3],
    /// Direction of the X beam (emitter to receiver) in the beam plane, about base z, degrees.
    pub x_beam_yaw_deg: f64,
    /// Angle ε from the X beam to the Y beam, counter-clockwise about the plane normal, degrees.
    pub epsilon_deg: f64,
    /// Length of the common perpendicular, mm: the X beam runs skew/2 below M, the Y beam
    /// skew/2 above (along the plane normal).
    pub skew_mm: f64,
    /// Tilt of the beam plane's normal from base z, degrees.
    pub plane_tilt_deg: f64,
    /// Direction (about base z, from base x) toward which the normal tilts, degrees.
    pub plane_tilt_azimuth_deg: f64,
    /// X beam diameter, mm (0: an ideal line).
    pub x_beam_diameter_mm: f64,
    /// Y beam diameter, mm (0: an ideal line).
    pub y_beam_diameter_mm: f64,
    /// Fraction of the beam cross-section that must be cut to read blocked, 0..1.
    pub threshold: f64,
    /// Mean input latency (receiver plus controller input), ms.
    pub latency_ms: f64,
    /// The latency varies uniformly within ± this per edge, ms (at most latency_ms).
    pub jitter_ms: f64,
    /// True when a blocked beam pulls its input low.
    pub active_low: bool,
    /// Digital input bit of the X receiver, 0..31.
    pub x_beam_input: u8,
    /// Digital input bit of the Y receiver, 0..31.
    pub y_beam_input: u8,
    /// Latency the controller's load adds, jumping between levels (none: a steady latency).
    #[serde(default)]
    pub latency_jumps: Option<LatencyJumps>,
}

/// Shape of the tool's end in a scenario file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TipKind {
    /// Flat end face.
    Flat,
    /// Cone of `cone_length_mm`.
    Conical,
}

/// The tool being calibrated, in its good state.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ToolSpec {
    /// Diameter of the straight part, mm.
    pub diameter_mm: f64,
    /// Length from the tip up toward the flange, mm.
    pub length_mm: f64,
    /// `"flat"` or `"conical"`.
    pub tip: TipKind,
    /// Axial length of the cone, mm (conical tips only).
    #[serde(default)]
    pub cone_length_mm: f64,
    /// True tool point in the flange frame, mm.
    pub tcp_mm: [f64; 3],
    /// Tilt of the tool z axis from the flange z axis, degrees.
    pub tilt_deg: f64,
    /// Azimuth of that tilt, degrees (ZXZ (ψ, θ, -ψ), docs/method.md 3.3).
    pub tilt_azimuth_deg: f64,
    /// How much the diameter grows from the tip to `length_mm` up, mm (0: a cylinder).
    #[serde(default)]
    pub taper_mm: f64,
    /// Where the centre line is at `length_mm` up, off the tip's tangent, along tool x and y,
    /// mm (a curved wire or nozzle; zero: straight).
    #[serde(default)]
    pub bow_mm: [f64; 2],
}

/// The calibration pin: flat-ended, its axis on the flange z axis.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PinSpec {
    /// Diameter, mm.
    pub diameter_mm: f64,
    /// Length from flange to the pin's end face, mm.
    pub length_mm: f64,
}

/// Faults present from the start.
#[derive(Debug, Clone, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultSpec {
    /// A bent, shifted or shortened tool.
    pub tool: Option<ToolFault>,
    /// Faults of the X beam.
    #[serde(default)]
    pub x_beam: BeamFaults,
    /// Faults of the Y beam.
    #[serde(default)]
    pub y_beam: BeamFaults,
}

/// The largest scenario file read, bytes (the built-ins are some 4 KB).
const MAX_SCENARIO_BYTES: u64 = 16 << 20;

/// The most characters of a scenario's text a TOML error quotes, each side of where it is.
const EXCERPT_CHARS: usize = 40;

/// A TOML error in one line: where (line and column), what, and a bounded excerpt of the
/// text there. The parser's own message quotes the whole line, however long (a file of one
/// 600 KB line would print all of it).
fn toml_error(text: &str, e: &toml::de::Error) -> String {
    let message = e.message().trim_end().replace('\n', "; ");
    let Some(span) = e.span() else {
        return message;
    };
    let at = span.start.min(text.len());
    let at = (0..=at)
        .rev()
        .find(|i| text.is_char_boundary(*i))
        .unwrap_or(0);
    let line_start = text[..at].rfind('\n').map_or(0, |i| i + 1);
    let line_end = text[at..].find('\n').map_or(text.len(), |i| at + i);
    let (head, tail) = (
        &text[line_start..at],
        text[at..line_end].trim_end_matches('\r'),
    );
    let line = text[..at].matches('\n').count() + 1;
    let column = head.chars().count() + 1;
    let skip = head.chars().count().saturating_sub(EXCERPT_CHARS);
    let excerpt = format!(
        "{}{}{}{}",
        if skip > 0 { "…" } else { "" },
        head.chars().skip(skip).collect::<String>(),
        tail.chars().take(EXCERPT_CHARS).collect::<String>(),
        if tail.chars().nth(EXCERPT_CHARS).is_some() {
            "…"
        } else {
            ""
        },
    );
    format!("line {line}, column {column}: {message} (at `{excerpt}`)")
}

impl Scenario {
    /// Names of the built-in scenarios.
    pub fn builtin_names() -> Vec<&'static str> {
        BUILTINS.iter().map(|(n, _)| *n).collect()
    }

    /// A built-in by name, or a file by path.
    pub fn load(name_or_path: &str) -> Result<Self, ScenarioError> {
        if let Some((name, text)) = BUILTINS.iter().find(|(n, _)| *n == name_or_path) {
            return Self::from_toml_str(text, name);
        }
        let path = Path::new(name_or_path);
        let io = |message: String| ScenarioError::Io {
            path: path.display().to_string(),
            message,
        };
        match std::fs::metadata(path) {
            Err(_) => {
                return Err(ScenarioError::Unknown {
                    name: name_or_path.to_owned(),
                    known: Self::builtin_names().join(", "),
                });
            }
            // A named pipe would block the read until another program writes to it.
            Ok(m) if !m.is_file() => {
                return Err(io(
                    "it is not a regular file (a folder, a named pipe or a device); give a scenario file".into(),
                ));
            }
            Ok(m) if m.len() > MAX_SCENARIO_BYTES => {
                return Err(io(format!(
                    "it is {} bytes, more than any scenario ({MAX_SCENARIO_BYTES}): it is not one",
                    m.len()
                )));
            }
            Ok(_) => {}
        }
        let text = std::fs::read_to_string(path).map_err(|e| io(e.to_string()))?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// Parses and validates TOML text; `source_name` names it in errors.
    pub fn from_toml_str(text: &str, source_name: &str) -> Result<Self, ScenarioError> {
        // A byte-order mark (Windows Notepad) is no TOML; skip it as every JSON reader does.
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let scenario: Scenario = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            source_name: source_name.to_owned(),
            message: toml_error(text, &e),
        })?;
        scenario.validate(source_name)?;
        Ok(scenario)
    }

    /// Checks every value's range.
    pub fn validate(&self, source_name: &str) -> Result<(), ScenarioError> {
        let bad = |field: &'static str, problem: String| ScenarioError::Invalid {
            source_name: source_name.to_owned(),
            field,
            problem,
        };
        let range = |field: &'static str, v: f64, lo: f64, hi: f64| {
            if v.is_finite() && v >= lo && v <= hi {
                Ok(())
            } else {
                Err(bad(
                    field,
                    format!("is {v}; it must be between {lo} and {hi}"),
                ))
            }
        };
        let positive = |field: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(bad(field, format!("is {v}; it must be a positive number")))
            }
        };
        let finite3 = |field: &'static str, v: &[f64]| {
            if v.iter().all(|x| x.is_finite()) {
                Ok(())
            } else {
                Err(bad(field, "must hold finite numbers".to_owned()))
            }
        };
        let r = &self.robot;
        range("robot.rate_hz", r.rate_hz, 1.0, 10_000.0)?;
        positive("robot.max_speed_mm_s", r.max_speed_mm_s)?;
        positive("robot.max_accel_mm_s2", r.max_accel_mm_s2)?;
        positive("robot.max_angular_speed_deg_s", r.max_angular_speed_deg_s)?;
        positive("robot.max_angular_accel_deg_s2", r.max_angular_accel_deg_s2)?;
        positive("robot.stop_decel_mm_s2", r.stop_decel_mm_s2)?;
        finite3("robot.start_position_mm", &r.start_position_mm)?;
        finite3("robot.start_rotvec_deg", &r.start_rotvec_deg)?;

        let n = &self.noise;
        range("noise.report_sigma_mm", n.report_sigma_mm, 0.0, 1.0)?;
        range(
            "noise.report_corr_time_ms",
            n.report_corr_time_ms,
            0.0,
            10_000.0,
        )?;
        range("noise.path_sigma_mm", n.path_sigma_mm, 0.0, 1.0)?;
        range(
            "noise.path_corr_time_ms",
            n.path_corr_time_ms,
            0.0,
            10_000.0,
        )?;
        range("noise.drop_probability", n.drop_probability, 0.0, 0.5)?;

        let s = &self.sensor;
        finite3("sensor.origin_mm", &s.origin_mm)?;
        range("sensor.x_beam_yaw_deg", s.x_beam_yaw_deg, -360.0, 360.0)?;
        range("sensor.epsilon_deg", s.epsilon_deg, 10.0, 170.0)?;
        range("sensor.skew_mm", s.skew_mm, 0.0, 10.0)?;
        range("sensor.plane_tilt_deg", s.plane_tilt_deg, 0.0, 45.0)?;
        range(
            "sensor.plane_tilt_azimuth_deg",
            s.plane_tilt_azimuth_deg,
            -360.0,
            360.0,
        )?;
        range("sensor.x_beam_diameter_mm", s.x_beam_diameter_mm, 0.0, 10.0)?;
        range("sensor.y_beam_diameter_mm", s.y_beam_diameter_mm, 0.0, 10.0)?;
        if !(s.threshold.is_finite() && (0.0..1.0).contains(&s.threshold)) {
            return Err(bad(
                "sensor.threshold",
                format!(
                    "is {}; it is a fraction, at least 0 and below 1",
                    s.threshold
                ),
            ));
        }
        range("sensor.latency_ms", s.latency_ms, 0.0, 1000.0)?;
        range("sensor.jitter_ms", s.jitter_ms, 0.0, s.latency_ms.max(0.0))?;
        for (field, bit) in [
            ("sensor.x_beam_input", s.x_beam_input),
            ("sensor.y_beam_input", s.y_beam_input),
        ] {
            if bit > 31 {
                return Err(bad(field, format!("is {bit}; input bits are 0 to 31")));
            }
        }
        if let Some(j) = &s.latency_jumps {
            range(
                "sensor.latency_jumps.extra_max_ms",
                j.extra_max_ms,
                0.0,
                1000.0,
            )?;
            range(
                "sensor.latency_jumps.mean_hold_s",
                j.mean_hold_s,
                0.001,
                1e6,
            )?;
        }
        if s.x_beam_input == s.y_beam_input {
            return Err(bad(
                "sensor.y_beam_input",
                "is the same input as x_beam_input; wire each receiver to its own input".to_owned(),
            ));
        }

        // The sizes a technician measures: the same plausible ranges as the robot form's.
        let plausible =
            |field: &'static str, v: f64, range: crate::procedure::plausible::Plausible| {
                range
                    .check(v)
                    .map(|_| ())
                    .map_err(|why| bad(field, format!(": {why}")))
            };
        use crate::procedure::plausible as p;
        let t = &self.tool;
        plausible("tool.diameter_mm", t.diameter_mm, p::TOOL_DIAMETER_MM)?;
        positive("tool.length_mm", t.length_mm)?;
        match t.tip {
            TipKind::Conical => {
                if !(t.cone_length_mm.is_finite()
                    && t.cone_length_mm > 0.0
                    && t.cone_length_mm <= t.length_mm)
                {
                    return Err(bad(
                        "tool.cone_length_mm",
                        format!(
                            "is {}; a conical tip needs a cone length above 0 and at most \
                             tool.length_mm",
                            t.cone_length_mm
                        ),
                    ));
                }
            }
            TipKind::Flat => {
                if t.cone_length_mm != 0.0 {
                    return Err(bad(
                        "tool.cone_length_mm",
                        "is set for a flat tip; remove it or set tip = \"conical\"".to_owned(),
                    ));
                }
            }
        }
        finite3("tool.tcp_mm", &t.tcp_mm)?;
        range("tool.tilt_deg", t.tilt_deg, 0.0, 60.0)?;
        range("tool.tilt_azimuth_deg", t.tilt_azimuth_deg, -360.0, 360.0)?;
        range("tool.taper_mm", t.taper_mm, -t.diameter_mm, 10.0)?;
        for v in t.bow_mm {
            // A bow beyond a tenth of the length is no longer a slightly curved tool.
            range("tool.bow_mm", v, -0.1 * t.length_mm, 0.1 * t.length_mm)?;
        }
        self.arm
            .check()
            .map_err(|(field, problem)| bad(field, problem))?;
        plausible("pin.diameter_mm", self.pin.diameter_mm, p::PIN_DIAMETER_MM)?;
        plausible("pin.length_mm", self.pin.length_mm, p::PIN_LENGTH_MM)?;

        if let Some(f) = &self.faults.tool {
            finite3("faults.tool.lateral_offset_mm", &f.lateral_offset_mm)?;
            range("faults.tool.tilt_deg", f.tilt_deg, 0.0, 60.0)?;
            range(
                "faults.tool.tilt_azimuth_deg",
                f.tilt_azimuth_deg,
                -360.0,
                360.0,
            )?;
            range(
                "faults.tool.length_change_mm",
                f.length_change_mm,
                -t.length_mm,
                100.0,
            )?;
        }
        for (prefix, b) in [("x", &self.faults.x_beam), ("y", &self.faults.y_beam)] {
            if let Some(c) = &b.chatter {
                let (bounces, window, rate, glitch) = if prefix == "x" {
                    (
                        "faults.x_beam.chatter.bounces",
                        "faults.x_beam.chatter.window_ms",
                        "faults.x_beam.chatter.glitch_rate_hz",
                        "faults.x_beam.chatter.glitch_ms",
                    )
                } else {
                    (
                        "faults.y_beam.chatter.bounces",
                        "faults.y_beam.chatter.window_ms",
                        "faults.y_beam.chatter.glitch_rate_hz",
                        "faults.y_beam.chatter.glitch_ms",
                    )
                };
                range(bounces, f64::from(c.bounces), 0.0, 100.0)?;
                range(window, c.window_ms, 0.0, 1000.0)?;
                range(rate, c.glitch_rate_hz, 0.0, 1000.0)?;
                range(glitch, c.glitch_ms, 0.0, 1000.0)?;
            }
            let loss = if prefix == "x" {
                "faults.x_beam.light_loss_per_min"
            } else {
                "faults.y_beam.light_loss_per_min"
            };
            range(loss, b.light_loss_per_min, 0.0, 0.5)?;
            if let Some(m) = &b.misalignment {
                let field = if prefix == "x" {
                    "faults.x_beam.misalignment"
                } else {
                    "faults.y_beam.misalignment"
                };
                if !(m.in_plane_deg.abs() <= 30.0 && m.out_of_plane_deg.abs() <= 30.0) {
                    return Err(bad(field, "angles must be within ±30 degrees".to_owned()));
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_builtin_loads() {
        for name in Scenario::builtin_names() {
            let s = Scenario::load(name).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(s.name, name);
        }
    }
}
