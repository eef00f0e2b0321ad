//! The plausible range of every number a technician, an option or a file gives the job: each
//! dimension of pin, tool and sensor housing, each tolerance, speed, acceleration, radius,
//! count, retry and time. One table, read by the command line, by every file reader
//! (stations, jog points, sessions, traces' settings, scenario files) and by the app's robot
//! form, so a value is refused the same way wherever it comes from, before the first motion.
//!
//! The ranges are wide: they refuse what cannot be meant (a pin 0.12 mm long, a tolerance of
//! 10^300 mm, 65535 retries), not what an unusual cell may need. A length that is too small
//! but would fit the range a thousand times larger was typed in metres: the message says so
//! (`docs/formats.md`, "Plausible ranges", lists the table).

use std::fmt;

/// The unit a range is in, as the message prints it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unit {
    Mm,
    MmPerS,
    MmPerS2,
    Degrees,
    Ms,
    /// Turns of a circle.
    Turns,
    /// A count (passes, retries, runs): whole numbers only.
    Count,
    /// A ratio without unit (a residual in units of the expected error).
    Ratio,
}

impl Unit {
    /// The unit after a number ("3 mm", "20 ms"); empty for counts and ratios.
    pub fn suffix(self) -> &'static str {
        match self {
            Unit::Mm => " mm",
            Unit::MmPerS => " mm/s",
            Unit::MmPerS2 => " mm/s²",
            Unit::Degrees => "°",
            Unit::Ms => " ms",
            Unit::Turns => " turns",
            Unit::Count | Unit::Ratio => "",
        }
    }

    /// Whether a value too small by a factor 1000 is probably metres typed for mm (or m/s for
    /// mm/s).
    fn has_metres(self) -> bool {
        matches!(self, Unit::Mm | Unit::MmPerS | Unit::MmPerS2)
    }
}

/// The plausible range of one number: `min ..= max` in `unit`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plausible {
    /// What the number is, in the technician's words ("the pin's length").
    pub what: &'static str,
    pub unit: Unit,
    pub min: f64,
    pub max: f64,
}

/// Why a value is refused; printed after the name of the option, field or form entry.
#[derive(Debug, Clone, PartialEq)]
pub struct Implausible {
    pub value: f64,
    pub range: Plausible,
}

/// A number as a message shows it: plainly where it is of a usual size, in exponent form
/// where it is not (`1e-320`, not three hundred zeros).
pub fn shown(v: f64) -> String {
    if v == 0.0 || !v.is_finite() || (1e-3..1e7).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

impl fmt::Display for Implausible {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let Plausible {
            what,
            unit,
            min,
            max,
        } = self.range;
        let u = unit.suffix();
        let v = shown(self.value);
        if !self.value.is_finite() {
            return write!(f, "{v} is not a number; {what} is {min} to {max}{u}");
        }
        if unit == Unit::Count && self.value.fract() != 0.0 {
            return write!(f, "{v} is not a whole number; {what} is {min} to {max}");
        }
        write!(
            f,
            "{v}{u} is not a plausible value for {what} ({min} to {max}{u})"
        )?;
        if self.looks_like_metres() {
            let thousand = shown(self.value * 1000.0);
            write!(
                f,
                "; the value is in mm, not m: {v} m is {thousand}{u}, type {thousand}"
            )?;
        }
        Ok(())
    }
}

impl Implausible {
    /// A positive value below the range that a thousand times larger would fit.
    pub fn looks_like_metres(&self) -> bool {
        let r = self.range;
        r.unit.has_metres()
            && self.value > 0.0
            && self.value < r.min
            && (r.min..=r.max).contains(&(self.value * 1000.0))
    }
}

impl Plausible {
    /// The value, or why it is not plausible (not finite, outside the range, a fraction of a
    /// count).
    pub fn check(&self, value: f64) -> Result<f64, Implausible> {
        let whole = self.unit != Unit::Count || value.fract() == 0.0;
        if value.is_finite() && whole && (self.min..=self.max).contains(&value) {
            Ok(value)
        } else {
            Err(Implausible {
                value,
                range: *self,
            })
        }
    }

    /// [`Plausible::check`] with the name of the option, field or form entry in front, as
    /// every caller words its refusal: `--pin-length-mm: 0.12 mm is not ...`.
    pub fn check_named(&self, name: &str, value: f64) -> Result<f64, String> {
        self.check(value).map_err(|why| format!("{name}: {why}"))
    }

    /// The same check for a count held in an integer type.
    pub fn check_count(&self, name: &str, value: u64) -> Result<u64, String> {
        self.check_named(name, value as f64).map(|_| value)
    }

    /// The range as the docs table and `--help` print it: `20 to 500 mm`.
    pub fn describe(&self) -> String {
        format!("{} to {}{}", self.min, self.max, self.unit.suffix())
    }
}

const fn range(what: &'static str, unit: Unit, min: f64, max: f64) -> Plausible {
    Plausible {
        what,
        unit,
        min,
        max,
    }
}

// --- the pin, the tool, the sensor's housing (from the drawing or a caliper)

/// A calibration pin is a ground rod of a few mm, thick enough to stay straight.
pub const PIN_DIAMETER_MM: Plausible = range("the pin's diameter", Unit::Mm, 1.0, 30.0);
/// From the flange to the pin's flat end: long enough to reach the beams past the sensor's
/// heads, short enough to stay stiff.
pub const PIN_LENGTH_MM: Plausible = range("the pin's length", Unit::Mm, 20.0, 500.0);
/// Where the beams cut the tool: a glue needle of 0.2 mm up to a torch's shroud.
pub const TOOL_DIAMETER_MM: Plausible =
    range("the tool's diameter at the beams", Unit::Mm, 0.2, 50.0);
/// How far the taught TCP lies from the flange: a tool whose tip the beams cut sticks out
/// at least a few mm, and no UR arm carries a tool longer than its own reach.
pub const TCP_FROM_FLANGE_MM: Plausible =
    range("the TCP's distance from the flange", Unit::Mm, 5.0, 2000.0);
/// The sensor housing: the heads' distance from the beams' crossing.
pub const HEADS_FROM_CROSSING_MM: Plausible = range(
    "the heads' distance from the crossing",
    Unit::Mm,
    5.0,
    500.0,
);
/// The sensor housing: a head's width and depth.
pub const HEAD_SIZE_MM: Plausible = range("a head's width and depth", Unit::Mm, 2.0, 200.0);
/// The sensor housing: how far the heads stand above the beams.
pub const HEADS_ABOVE_BEAMS_MM: Plausible =
    range("the heads' height above the beams", Unit::Mm, 0.5, 300.0);
/// The sensor housing: the free depth under the beams down to the base plate.
pub const FREE_DEPTH_MM: Plausible = range("the free depth under the beams", Unit::Mm, 1.0, 500.0);

// --- the robot link

/// The control script's RTDE watchdog: the robot stops when tcfcal is silent this long.
pub const WATCHDOG_MS: Plausible = range("the watchdog", Unit::Ms, 20.0, 1000.0);

// --- tolerances and quality gates

/// The verdict's tolerance on the TCP's position: below the cell's repeatability no run
/// passes, above a few mm nothing is checked.
pub const TOLERANCE_MM: Plausible = range("a position tolerance", Unit::Mm, 0.005, 5.0);
/// The verdict's tolerance on the tool axis.
pub const TOLERANCE_DEG: Plausible = range("an angle tolerance", Unit::Degrees, 0.01, 10.0);
/// An uncertainty limit of a fit, mm.
pub const SIGMA_MM: Plausible = range("an uncertainty limit", Unit::Mm, 0.0005, 1.0);
/// The pose fit's residual limit in units of the edges' expected errors.
pub const NORMALIZED_RESIDUAL: Plausible =
    range("the largest normalised residual", Unit::Ratio, 0.5, 100.0);
/// The largest beam-angle deviation the oblique correction may take.
pub const CORRECTABLE_DEG: Plausible = range(
    "the correctable beam-angle deviation",
    Unit::Degrees,
    0.01,
    20.0,
);
/// The largest skew of the beams (how far they miss each other) a sensor may have.
pub const SKEW_MM: Plausible = range("the skew tolerance", Unit::Mm, 0.01, 10.0);
/// The perpendicularity check's |ΔE| tolerance, mm.
pub const DELTA_E_MM: Plausible = range("the ΔE tolerance", Unit::Mm, 0.001, 5.0);
/// The working offset range around the sensor origin, mm (half-width).
pub const OFFSET_RANGE_MM: Plausible = range("the offset range", Unit::Mm, 0.1, 100.0);

// --- motions

/// A tool speed on a measuring or searching motion near the sensor.
pub const MEASURING_SPEED_MM_S: Plausible = range("a measuring speed", Unit::MmPerS, 0.5, 500.0);
/// The speed of moves between circles.
pub const TRANSFER_SPEED_MM_S: Plausible = range("the transfer speed", Unit::MmPerS, 1.0, 1000.0);
/// A tangential or transfer acceleration: at most what the motion guard allows.
pub const ACCEL_MM_S2: Plausible = range(
    "an acceleration",
    Unit::MmPerS2,
    10.0,
    crate::robot::UR_MAX_ACCEL_MM_S2,
);
/// A circle's radius around the tool.
pub const CIRCLE_RADIUS_MM: Plausible = range("a circle's radius", Unit::Mm, 0.3, 50.0);
/// The fewest turns of a measuring circle.
pub const TURNS: Plausible = range("the turns of a circle", Unit::Turns, 0.5, 20.0);
/// A height on the tool above its guessed tip (the first circles, the step between heights).
pub const HEIGHT_ON_TOOL_MM: Plausible = range("a height on the tool", Unit::Mm, 0.5, 200.0);
/// How far a commissioning sweep runs beyond the pin's and the beam's widths.
pub const SWEEP_MARGIN_MM: Plausible = range("a sweep's margin", Unit::Mm, 0.0, 50.0);
/// The clearance above the beams for turning the pin.
pub const CLEARANCE_MM: Plausible = range("the clearance above the beams", Unit::Mm, 1.0, 300.0);
/// How far below the beams the height search starts.
pub const SEARCH_BELOW_MM: Plausible = range("the search's start", Unit::Mm, 0.0, 50.0);

// --- counts and times

/// Wider search circles tried when the first finds nothing.
pub const SEARCH_RETRIES: Plausible = range("the search retries", Unit::Count, 0.0, 10.0);
/// Forward-and-back pairs of commissioning sweeps at each point, averaged.
pub const SWEEP_PASSES: Plausible = range("the sweeps' passes", Unit::Count, 1.0, 50.0);
/// Down-and-up passes of a height search, averaged.
pub const HEIGHT_PASSES: Plausible = range("the height search's passes", Unit::Count, 1.0, 100.0);

// --- the virtual cell's injected tool fault (`--fault`)

/// A fault's lateral offset of the tip, each axis.
pub const FAULT_OFFSET_MM: Plausible = range("a fault's offset", Unit::Mm, -50.0, 50.0);
/// A fault's tilt of the tool axis (the scenario files' own limit).
pub const FAULT_TILT_DEG: Plausible = range("a fault's tilt", Unit::Degrees, 0.0, 60.0);
/// A fault's azimuth.
pub const FAULT_AZIMUTH_DEG: Plausible = range("a fault's azimuth", Unit::Degrees, -360.0, 360.0);
/// A fault's change of the tool's length.
pub const FAULT_LENGTH_MM: Plausible = range("a fault's length change", Unit::Mm, -100.0, 100.0);

/// Every range with the name it has in files and options, for the docs' table and its test.
pub const TABLE: &[(&str, Plausible)] = &[
    (
        "pin diameter (`--pin-diameter-mm`, `pin.diameter_mm`)",
        PIN_DIAMETER_MM,
    ),
    (
        "pin length (`--pin-length-mm`, `pin.length_mm`)",
        PIN_LENGTH_MM,
    ),
    (
        "tool diameter (`--tool-diameter-mm`, `tool.diameter_mm`)",
        TOOL_DIAMETER_MM,
    ),
    (
        "taught TCP from the flange (`--taught-tcf`)",
        TCP_FROM_FLANGE_MM,
    ),
    ("housing: heads from the crossing", HEADS_FROM_CROSSING_MM),
    ("housing: head width and depth", HEAD_SIZE_MM),
    ("housing: heads above the beams", HEADS_ABOVE_BEAMS_MM),
    ("housing: free depth under the beams", FREE_DEPTH_MM),
    ("watchdog (`--watchdog-ms`)", WATCHDOG_MS),
    ("`tolerance_mm`, `reference_match_mm`", TOLERANCE_MM),
    ("`tolerance_deg`, `reference_match_deg`", TOLERANCE_DEG),
    ("`refine_above_sigma_mm`, `max_position_sigma_mm`", SIGMA_MM),
    ("`max_normalized_residual`", NORMALIZED_RESIDUAL),
    (
        "ΔE tolerance (`sensor-frame --tolerance-mm`, `tolerance.delta_e_mm`)",
        DELTA_E_MM,
    ),
    (
        "offset range (`sensor-frame --offset-range-mm`, `tolerance.offset_range_mm`)",
        OFFSET_RANGE_MM,
    ),
    ("`tolerance.max_correctable_deg`", CORRECTABLE_DEG),
    ("`tolerance.max_skew_mm`", SKEW_MM),
    (
        "`locate_speed_mm_s`, `fine_speed_mm_s`, `check_speed_mm_s`, `search_fast_mm_s`, `search_slow_mm_s`, `sweep_speed_mm_s`",
        MEASURING_SPEED_MM_S,
    ),
    (
        "`transfer_speed_mm_s`, `approach_speed_mm_s`",
        TRANSFER_SPEED_MM_S,
    ),
    (
        "`circle_accel_mm_s2`, `transfer_accel_mm_s2`, `sweep_accel_mm_s2`",
        ACCEL_MM_S2,
    ),
    (
        "`search_radius_mm`, `predicted_radius_mm`, `fine_radius_mm`",
        CIRCLE_RADIUS_MM,
    ),
    ("`fine_min_turns`", TURNS),
    (
        "`first_height_mm`, `height_step_mm`, `max_beam_above_tip_mm`",
        HEIGHT_ON_TOOL_MM,
    ),
    ("`search_start_below_mm`", SEARCH_BELOW_MM),
    ("`lateral_margin_mm`", SWEEP_MARGIN_MM),
    ("`clearance_mm`", CLEARANCE_MM),
    ("`search_retries`", SEARCH_RETRIES),
    ("`reference_height_passes`, `height_passes`", HEIGHT_PASSES),
    ("`lateral_passes`", SWEEP_PASSES),
    ("`--fault offset=x:y` (each)", FAULT_OFFSET_MM),
    ("`--fault tilt=`", FAULT_TILT_DEG),
    ("`--fault azimuth=`", FAULT_AZIMUTH_DEG),
    ("`--fault length=`", FAULT_LENGTH_MM),
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pin_length_in_metres_says_so() {
        let why = PIN_LENGTH_MM.check(0.12).unwrap_err();
        assert!(why.looks_like_metres());
        let text = why.to_string();
        assert!(text.contains("in mm, not m"), "{text}");
        assert!(text.contains("type 120"), "{text}");
        assert_eq!(PIN_LENGTH_MM.check(120.0), Ok(120.0));
    }

    #[test]
    fn tiny_huge_and_non_finite_values_are_refused_without_the_metres_hint() {
        for v in [1e-320, 1e300, f64::NAN, f64::INFINITY, -120.0, 0.0] {
            let why = PIN_LENGTH_MM.check(v).unwrap_err();
            assert!(!why.looks_like_metres(), "{v}: {why}");
        }
        // A thousand times larger still too small: no hint either.
        assert!(!PIN_LENGTH_MM.check(0.001).unwrap_err().looks_like_metres());
    }

    #[test]
    fn counts_are_whole() {
        assert!(SEARCH_RETRIES.check(1.5).is_err());
        assert!(SEARCH_RETRIES.check_count("search_retries", 65535).is_err());
        assert_eq!(SEARCH_RETRIES.check_count("search_retries", 2), Ok(2));
    }

    #[test]
    fn the_defaults_are_plausible() {
        let s = crate::procedure::CalibrationSettings::default();
        assert_eq!(s.check(), Ok(()));
        assert_eq!(
            crate::procedure::CommissioningSettings::default().check(),
            Ok(())
        );
        assert_eq!(
            crate::procedure::sensor_body::SensorBody::default().check(),
            Ok(())
        );
        for (_, r) in TABLE {
            assert!(r.min <= r.max, "{}", r.what);
        }
    }
}
