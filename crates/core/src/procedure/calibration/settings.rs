//! What a calibration is asked to do: its kind, the estimator applied, what is known of the
//! tool beforehand, and every number of the motions and of the quality gates.

use nalgebra::Isometry3;
use serde::{Deserialize, Serialize};

use crate::robot::UR_MAX_ACCEL_MM_S2;

/// Which calibration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CalibrationKind {
    /// The tool in its known-good state: measure it and learn how its tip is detected.
    Reference,
    /// A full recalibration (after a crash, a nozzle change).
    Full,
    /// Confirm the current TCF with the fewest motions; recalibrate if it is off.
    Check,
}

/// Which estimator's result is applied (the other is recorded beside it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Estimator {
    /// Pose least squares over all edges (docs/method.md 3.5).
    PoseLsq,
    /// The timing estimator (docs/method.md 3.1 to 3.4, edge-arc form).
    Timing,
}

impl Estimator {
    /// Both, in the order tables list them.
    pub const ALL: [Estimator; 2] = [Estimator::PoseLsq, Estimator::Timing];

    /// The name in JSON and in the history database (the serde name).
    pub fn key(self) -> &'static str {
        match self {
            Estimator::PoseLsq => "pose_lsq",
            Estimator::Timing => "timing",
        }
    }

    /// The estimator of a stored key.
    pub fn from_key(key: &str) -> Option<Estimator> {
        Estimator::ALL.into_iter().find(|e| e.key() == key)
    }

    /// The short name for narrow table columns.
    pub fn short_name(self) -> &'static str {
        match self {
            Estimator::PoseLsq => "pose LSQ",
            Estimator::Timing => "timing",
        }
    }
}

/// The name a technician reads: "pose least squares", "timing".
impl std::fmt::Display for Estimator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Estimator::PoseLsq => "pose least squares",
            Estimator::Timing => "timing",
        })
    }
}

/// What is known about the tool before the calibration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ToolGuess {
    /// The current TCF (the robot's, or the last calibration's), flange frame, mm.
    pub flange_from_tool: Isometry3<f64>,
    /// Effective half-width across a beam (tool radius plus what beam and threshold add), mm.
    pub half_width_mm: f64,
}

/// The numbers of a calibration run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CalibrationSettings {
    pub estimator: Estimator,
    /// Tool speed on the circles that locate the tool (search, first at a new height), mm/s.
    pub locate_speed_mm_s: f64,
    /// Tool speed on the re-centred measuring circles, mm/s: slower is more precise (edge
    /// timing errors scale with speed), faster is quicker.
    pub fine_speed_mm_s: f64,
    /// Tool speed of the quick check's circles, mm/s.
    pub check_speed_mm_s: f64,
    /// Fewest turns of a re-centred measuring circle (more edges, better averaging).
    pub fine_min_turns: f64,
    /// Tangential acceleration of the circles' ramps, mm/s².
    pub circle_accel_mm_s2: f64,
    /// Radius of the first, searching circle, mm.
    pub search_radius_mm: f64,
    /// Radius of circles whose centre is not yet measured at their height, mm.
    pub predicted_radius_mm: f64,
    /// Radius of re-centred circles, mm.
    pub fine_radius_mm: f64,
    /// Height of the beam plane above the guessed tip for the first circles, mm.
    pub first_height_mm: f64,
    /// How much higher up the tool the second height is, mm (a longer step: a better angle).
    pub height_step_mm: f64,
    /// Speed and acceleration of moves between circles, mm/s and mm/s².
    pub transfer_speed_mm_s: f64,
    pub transfer_accel_mm_s2: f64,
    /// The height search: fast approach, then slow passes both ways, mm/s.
    pub search_fast_mm_s: f64,
    pub search_slow_mm_s: f64,
    /// How far below the plane the guessed tip starts the height search, mm.
    pub search_start_below_mm: f64,
    /// Tolerance of the check (and the verdict of every calibration), mm and degrees.
    pub tolerance_mm: f64,
    pub tolerance_deg: f64,
    /// A reference tool must match the TCF it was taught with within this, mm and degrees:
    /// its tip detection is learned from that TCF.
    pub reference_match_mm: f64,
    pub reference_match_deg: f64,
    /// Above this position uncertainty after the four base circles (mm), two more fine
    /// circles are measured.
    pub refine_above_sigma_mm: f64,
    /// How many wider search circles to try when the first finds nothing usable.
    pub search_retries: u16,
    /// Largest acceptable pose-fit residual RMS in units of the edges' expected errors, and
    /// largest acceptable position uncertainty, mm.
    pub max_normalized_residual: f64,
    pub max_position_sigma_mm: f64,
    /// Convert beam distances to sensor coordinates with the measured beam angle ε (docs/method.md
    /// section 2); off: take the beams as square (ε = 90°), the uncorrected reading that errs
    /// by ΔE. Off exists to show what the correction is worth.
    #[serde(default = "oblique_correction_default")]
    pub oblique_correction: bool,
    /// Slow down-and-up passes of a reference calibration's height search, averaged: the
    /// tip's detection height learned there enters every later result, so its noise is a
    /// bias of the cell. (Traces from before: one.)
    #[serde(default = "one_pass")]
    pub reference_height_passes: u16,
    /// Slow down-and-up passes of a full recalibration's or a check's height search,
    /// averaged. The reported pose's noise is correlated over some 20 ms, so the edges of one
    /// pass (the beams' a few ms apart, down and up some 20 ms apart) share much of it; a
    /// second pass brings noise of its own. (Traces from before: one.)
    #[serde(default = "one_pass")]
    pub height_passes: u16,
}

fn one_pass() -> u16 {
    1
}

fn oblique_correction_default() -> bool {
    true
}

impl Default for CalibrationSettings {
    fn default() -> Self {
        CalibrationSettings {
            estimator: Estimator::PoseLsq,
            locate_speed_mm_s: 135.0,
            fine_speed_mm_s: 30.0,
            check_speed_mm_s: 80.0,
            fine_min_turns: 1.85,
            circle_accel_mm_s2: UR_MAX_ACCEL_MM_S2,
            search_radius_mm: 9.5,
            predicted_radius_mm: 7.5,
            fine_radius_mm: 2.6,
            first_height_mm: 8.0,
            height_step_mm: 25.0,
            transfer_speed_mm_s: 250.0,
            transfer_accel_mm_s2: UR_MAX_ACCEL_MM_S2,
            search_fast_mm_s: 50.0,
            search_slow_mm_s: 10.0,
            search_start_below_mm: 6.0,
            tolerance_mm: 0.1,
            tolerance_deg: 0.25,
            search_retries: 1,
            refine_above_sigma_mm: 0.02,
            reference_match_mm: 0.5,
            reference_match_deg: 0.5,
            max_normalized_residual: 3.0,
            max_position_sigma_mm: 0.033,
            oblique_correction: true,
            reference_height_passes: 32,
            height_passes: 2,
        }
    }
}

impl CalibrationSettings {
    /// Checks every number against its plausible range (`procedure::plausible`), as every
    /// file and form is checked; the error names the field (`settings.tolerance_mm: ...`).
    pub fn check(&self) -> Result<(), String> {
        use crate::procedure::plausible as p;
        for (name, value, range) in [
            (
                "locate_speed_mm_s",
                self.locate_speed_mm_s,
                p::MEASURING_SPEED_MM_S,
            ),
            (
                "fine_speed_mm_s",
                self.fine_speed_mm_s,
                p::MEASURING_SPEED_MM_S,
            ),
            (
                "check_speed_mm_s",
                self.check_speed_mm_s,
                p::MEASURING_SPEED_MM_S,
            ),
            ("fine_min_turns", self.fine_min_turns, p::TURNS),
            (
                "circle_accel_mm_s2",
                self.circle_accel_mm_s2,
                p::ACCEL_MM_S2,
            ),
            (
                "search_radius_mm",
                self.search_radius_mm,
                p::CIRCLE_RADIUS_MM,
            ),
            (
                "predicted_radius_mm",
                self.predicted_radius_mm,
                p::CIRCLE_RADIUS_MM,
            ),
            ("fine_radius_mm", self.fine_radius_mm, p::CIRCLE_RADIUS_MM),
            (
                "first_height_mm",
                self.first_height_mm,
                p::HEIGHT_ON_TOOL_MM,
            ),
            ("height_step_mm", self.height_step_mm, p::HEIGHT_ON_TOOL_MM),
            (
                "transfer_speed_mm_s",
                self.transfer_speed_mm_s,
                p::TRANSFER_SPEED_MM_S,
            ),
            (
                "transfer_accel_mm_s2",
                self.transfer_accel_mm_s2,
                p::ACCEL_MM_S2,
            ),
            (
                "search_fast_mm_s",
                self.search_fast_mm_s,
                p::MEASURING_SPEED_MM_S,
            ),
            (
                "search_slow_mm_s",
                self.search_slow_mm_s,
                p::MEASURING_SPEED_MM_S,
            ),
            (
                "search_start_below_mm",
                self.search_start_below_mm,
                p::SEARCH_BELOW_MM,
            ),
            ("tolerance_mm", self.tolerance_mm, p::TOLERANCE_MM),
            ("tolerance_deg", self.tolerance_deg, p::TOLERANCE_DEG),
            (
                "reference_match_mm",
                self.reference_match_mm,
                p::TOLERANCE_MM,
            ),
            (
                "reference_match_deg",
                self.reference_match_deg,
                p::TOLERANCE_DEG,
            ),
            (
                "refine_above_sigma_mm",
                self.refine_above_sigma_mm,
                p::SIGMA_MM,
            ),
            (
                "max_normalized_residual",
                self.max_normalized_residual,
                p::NORMALIZED_RESIDUAL,
            ),
            (
                "max_position_sigma_mm",
                self.max_position_sigma_mm,
                p::SIGMA_MM,
            ),
        ] {
            range.check_named(&format!("settings.{name}"), value)?;
        }
        for (name, value, range) in [
            ("search_retries", self.search_retries, p::SEARCH_RETRIES),
            (
                "reference_height_passes",
                self.reference_height_passes,
                p::HEIGHT_PASSES,
            ),
            ("height_passes", self.height_passes, p::HEIGHT_PASSES),
        ] {
            range.check_count(&format!("settings.{name}"), u64::from(value))?;
        }
        Ok(())
    }
}
