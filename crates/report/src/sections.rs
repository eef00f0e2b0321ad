//! The report's text sections: the summary, the sensor commissioning, the reference TCF, the
//! latest calibrations and the sign-off; each says what is missing when its data is.

use super::pdf::{Align, BLACK, BODY_WIDTH, Column, Document, Font, GREY, MARGIN_LEFT};
use super::{ReportCalibration, ReportInput};
use crate::files::results::num;
use crate::geometry::PerpendicularityVerdict;
use crate::procedure::CalibrationKind;

pub(super) fn summary(doc: &mut Document, input: &ReportInput) {
    doc.heading("Summary", 40.0);
    let sensor = match &input.commissioning {
        Some(c) => format!(
            "{} (beam angle ε = {}°)",
            c.perpendicularity.verdict.label(),
            num(c.perpendicularity.epsilon_deg, 0, 4)
        ),
        None => "not commissioned".into(),
    };
    let reference = match &input.reference {
        Some(r) => format!("calibrated, TCF {}", r.tcf.urscript),
        None => "not calibrated".into(),
    };
    let latest = match input.calibrations.last() {
        Some(c) => format!(
            "{}: {}{}",
            kind_name(c.kind),
            verdict(c),
            match (c.kind, c.within_tolerance) {
                (CalibrationKind::Reference, _) => "",
                (_, true) => " (the robot's TCF is still good)",
                (_, false) => " (the robot's TCF was off: the new TCF must be applied)",
            }
        ),
        None => "none".into(),
    };
    let t = &input.tcf;
    let accepted = t
        .accepted
        .clone()
        .unwrap_or_else(|| "none accepted in this session".into());
    let on_robot = match &t.published {
        Some((sequence, pose, true)) => {
            format!("{pose} (publication {sequence}, read back from the robot's registers)")
        }
        Some((sequence, pose, false)) => {
            format!("{pose} (publication {sequence}, written to the robot's registers)")
        }
        None => "nothing published: the robot's program uses its taught TCF".into(),
    };
    doc.key_values(
        &[
            ("Sensor", sensor),
            ("Reference tool", reference),
            ("Latest calibration", latest),
            ("TCF accepted", accepted),
            ("TCF on the robot", on_robot),
        ],
        110.0,
        9.5,
    );
    if t.not_applied {
        doc.paragraph(
            "NOT APPLIED: the TCF accepted in this session is not the one published to the \
             robot; its program still uses the TCF above. Apply it (Apply to robot, or set it \
             on the pendant), check it with a quick check, then make the report again.",
            Font::Bold,
            9.5,
            super::pdf::WARNING,
            0.0,
        );
    }
}

fn kind_name(kind: CalibrationKind) -> &'static str {
    match kind {
        CalibrationKind::Reference => "reference",
        CalibrationKind::Full => "recalibration",
        CalibrationKind::Check => "quick check",
    }
}

/// The verdict of a calibration in words.
fn verdict(c: &ReportCalibration) -> &'static str {
    match (c.kind, c.within_tolerance) {
        (CalibrationKind::Reference, _) => "reference measured",
        (_, true) => "within tolerance",
        (_, false) => "OUT OF TOLERANCE",
    }
}

fn xyz(v: &[f64; 3], decimals: usize) -> String {
    format!(
        "{}, {}, {}",
        num(v[0], 0, decimals),
        num(v[1], 0, decimals),
        num(v[2], 0, decimals)
    )
}

/// Degrees as "88° 12.34′" (arc-minutes to two decimals).
fn degrees_and_minutes(deg: f64) -> String {
    let sign = if deg < 0.0 { "-" } else { "" };
    let total_minutes = (deg.abs() * 60.0 * 100.0).round() / 100.0;
    let whole = (total_minutes / 60.0).floor();
    let minutes = total_minutes - whole * 60.0;
    format!("{sign}{whole:.0}° {minutes:05.2}'")
}

pub(super) fn commissioning(doc: &mut Document, input: &ReportInput) {
    doc.heading("1  Sensor commissioning", 60.0);
    let Some(c) = &input.commissioning else {
        doc.paragraph(
            "No sensor commissioning in this session: commission the sensor on screen 2 (mount \
             the pin, capture points A to D), save the session and make the report again.",
            Font::Bold,
            9.5,
            BLACK,
            0.0,
        );
        return;
    };
    doc.subheading("Beam points, robot base frame (mm)", 80.0);
    let columns = [
        Column {
            title: "Point",
            width: 60.0,
            align: Align::Left,
        },
        Column {
            title: "Beam",
            width: 70.0,
            align: Align::Left,
        },
        Column {
            title: "x (mm)",
            width: 90.0,
            align: Align::Right,
        },
        Column {
            title: "y (mm)",
            width: 90.0,
            align: Align::Right,
        },
        Column {
            title: "z (mm)",
            width: 90.0,
            align: Align::Right,
        },
    ];
    let rows: Vec<Vec<String>> = crate::geometry::JogPoint::ALL
        .iter()
        .zip(&c.points)
        .map(|(point, p)| {
            vec![
                point.to_string(),
                format!("{} beam", point.beam()),
                num(p.x, 0, 4),
                num(p.y, 0, 4),
                num(p.z, 0, 4),
            ]
        })
        .collect();
    doc.table(&columns, &rows, 9.0);
    let f = &c.frame;
    let axis = |v: nalgebra::Unit<nalgebra::Vector3<f64>>| xyz(&[v.x, v.y, v.z], 6);
    doc.subheading("Sensor frame, robot base frame", 80.0);
    let o = f.origin();
    doc.key_values(
        &[
            ("origin M (mm)", xyz(&[o.x, o.y, o.z], 4)),
            ("x axis n (X beam)", axis(f.x_axis())),
            ("y axis o", axis(f.y_axis())),
            ("z axis p (plane normal)", axis(f.z_axis())),
            ("Y beam direction m", axis(f.y_beam_direction)),
            ("skew |PQ|", format!("{} mm", num(f.skew_mm, 0, 4))),
            (
                "plane tilt",
                format!("{}°", num(f.plane_tilt_rad().to_degrees(), 0, 4)),
            ),
        ],
        130.0,
        9.0,
    );
    let p = &c.perpendicularity;
    doc.subheading("Perpendicularity of the beams", 90.0);
    doc.key_values(
        &[
            (
                "beam angle ε",
                format!(
                    "{}° = {}",
                    num(p.epsilon_deg, 0, 4),
                    degrees_and_minutes(p.epsilon_deg)
                ),
            ),
            (
                "|ε − 90°|",
                format!(
                    "{}° = {} arc-minutes",
                    num(p.deviation_deg, 0, 4),
                    num(p.deviation_deg * 60.0, 0, 2)
                ),
            ),
            (
                "worst |ΔE| uncorrected",
                format!(
                    "{} mm (tolerance {} mm over ±{} mm)",
                    num(p.worst_delta_e_mm, 0, 4),
                    p.tolerance.delta_e_mm,
                    p.tolerance.offset_range_mm
                ),
            ),
            ("verdict", p.verdict.label().to_owned()),
            ("what it means", verdict_meaning(p.verdict).to_owned()),
            ("what to do", p.advice.clone()),
        ],
        130.0,
        9.0,
    );
}

fn verdict_meaning(v: PerpendicularityVerdict) -> &'static str {
    match v {
        PerpendicularityVerdict::Pass => {
            "the beams are square enough: results do not depend on the oblique correction"
        }
        PerpendicularityVerdict::PassWithCorrection => {
            "the sensor is usable: the beams are not quite square and tcfcal corrects for the \
             measured angle; the oblique correction must stay switched on"
        }
        PerpendicularityVerdict::Remount => {
            "the sensor is not usable as mounted: re-mount or re-align it and commission it \
             again before calibrating tools"
        }
    }
}

pub(super) fn reference(doc: &mut Document, input: &ReportInput) {
    doc.heading("2  Reference tool centre frame", 60.0);
    let Some(r) = &input.reference else {
        doc.paragraph(
            "No reference tool in this session: mount the good tool and calibrate the reference \
             on screen 4 (after commissioning the sensor), save the session and make the report \
             again.",
            Font::Bold,
            9.5,
            BLACK,
            0.0,
        );
        return;
    };
    doc.key_values(
        &[
            ("TCP in flange (mm)", xyz(&r.tcf.position_mm, 4)),
            ("tool z axis in flange", xyz(&r.tcf.z_axis, 6)),
            ("rotation vector (°)", xyz(&r.tcf.rotation_vector_deg, 4)),
            ("URScript pose (m, rad)", r.tcf.urscript.clone()),
            ("estimator applied", r.applied_estimator.to_string()),
            (
                "tip detection height",
                format!(
                    "X beam {} mm, Y beam {} mm",
                    num(r.tip_detection_height_mm[0], 0, 3),
                    num(r.tip_detection_height_mm[1], 0, 3)
                ),
            ),
            ("cycle time", format!("{} s", num(r.cycle_time_s, 0, 1))),
        ],
        130.0,
        9.0,
    );
}

pub(super) fn calibrations(doc: &mut Document, input: &ReportInput) {
    doc.heading("3  Latest calibrations", 60.0);
    if input.calibrations.is_empty() {
        doc.paragraph(
            "No calibration or check in this session: calibrate the reference on screen 4, then \
             calibrate or check the tool on screen 5, save the session and make the report again.",
            Font::Bold,
            9.5,
            BLACK,
            0.0,
        );
        return;
    }
    let column = |title, width, align| Column {
        title,
        width,
        align,
    };
    let columns = [
        column("Time (UTC)", 72.0, Align::Left),
        column("Kind", 54.0, Align::Left),
        column("Estimator", 66.0, Align::Left),
        column("TCP x mm", 42.0, Align::Right),
        column("y mm", 38.0, Align::Right),
        column("z mm", 44.0, Align::Right),
        column("Dev. mm", 44.0, Align::Right),
        column("Dev. °", 44.0, Align::Right),
        column("", 4.0, Align::Left),
        column("Verdict", 87.0, Align::Left),
    ];
    let rows: Vec<Vec<String>> = input
        .calibrations
        .iter()
        .map(|c| {
            vec![
                c.time_utc
                    .as_deref()
                    .map_or("in session", |t| t.trim_end_matches(" UTC"))
                    .to_owned(),
                kind_name(c.kind).into(),
                c.estimator.to_string(),
                num(c.tcp_mm[0], 0, 3),
                num(c.tcp_mm[1], 0, 3),
                num(c.tcp_mm[2], 0, 3),
                num(c.deviation_mm, 0, 4),
                num(c.deviation_deg, 0, 4),
                String::new(),
                verdict(c).into(),
            ]
        })
        .collect();
    doc.table(&columns, &rows, 7.5);
    doc.space(3.0);
    doc.paragraph(
        &format!(
            "Dev.: deviation of the measured TCF from the reference (tool point position, tool \
             axis direction). Verdict: whether the TCF the robot had before the run was within \
             {} mm and {}° of the measured one; out of tolerance, the new TCF must be applied.",
            input.tolerance_mm, input.tolerance_deg
        ),
        Font::Regular,
        8.0,
        GREY,
        0.0,
    );
    if let Some(latest) = input.calibrations.last() {
        doc.subheading("The latest calibration in full", 60.0);
        match &latest.full {
            Some(full) => doc.preformatted(&full.table(), 6.6),
            None => doc.paragraph(
                "The whole result of the latest calibration was in its run trace, which is no \
                 longer beside the history: the table above has its figures.",
                Font::Regular,
                8.0,
                GREY,
                0.0,
            ),
        }
    }
}

pub(super) fn sign_off(doc: &mut Document, training: bool) {
    doc.heading("5  Sign-off", 190.0);
    if training {
        doc.paragraph(
            "This report was made on the virtual cell, for training: it commissions no real \
             sensor and calibrates no real tool. Do not sign it.",
            Font::Bold,
            9.5,
            super::pdf::WARNING,
            0.0,
        );
        doc.y -= 4.0;
    }
    doc.paragraph(
        "Before signing, check: the cell, sensor and tool names match the labels in the cell; \
         the perpendicularity verdict is not RE-MOUNT; the URScript pose of the TCF in use is the \
         one set on the robot (Installation, TCP); the latest calibration is within tolerance, \
         or its new TCF was applied and checked.",
        Font::Regular,
        9.0,
        BLACK,
        0.0,
    );
    doc.y -= 10.0;
    let column = (BODY_WIDTH - 20.0) / 2.0;
    for (i, role) in ["Commissioned by (technician)", "Checked by"]
        .iter()
        .enumerate()
    {
        let x = MARGIN_LEFT + i as f32 * (column + 20.0);
        let mut y = doc.y - 14.0;
        doc.text_at(x, y, Font::Bold, 9.5, BLACK, role);
        for label in ["Name", "Date", "Signature"] {
            y -= 34.0;
            doc.text_at(x, y, Font::Regular, 9.0, GREY, label);
            doc.rule(x + 52.0, x + column, y - 1.0, 0.6, BLACK);
        }
    }
    doc.y -= 14.0 + 3.0 * 34.0 + 10.0;
}
