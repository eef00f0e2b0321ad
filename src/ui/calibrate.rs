//! Screen 5: calibrating or checking the tool against the reference, and the result.

use egui::{Color32, RichText, Ui};

use super::plots;
use super::widgets::*;
use crate::app::{Intent, Model, RunKind, RunState};
use crate::procedure::CalibrationKind;

pub fn view(ui: &mut Ui, model: &Model, intents: &mut Vec<Intent>) {
    heading(
        ui,
        "5 Calibrate / Check",
        "The dashed path below is what the robot will do. Nothing moves until you press Start.",
    );
    ui.horizontal(|ui| {
        let mut kind = model.calibrate.kind;
        ui.radio_value(&mut kind, CalibrationKind::Full, "Full calibration");
        ui.radio_value(&mut kind, CalibrationKind::Check, "Check (fewest motions)");
        if kind != model.calibrate.kind {
            intents.push(Intent::SetCalibrationKind(kind));
        }
    });
    let ready = model.calibrate.reference.is_some() && !model.is_running();
    ui.horizontal(|ui| {
        if start_button(ui, ready, "Start").clicked() {
            intents.push(Intent::StartCalibration);
        }
        if model.calibrate.reference.is_none() {
            ui.label("Calibrate the reference tool first (screen 4).");
        }
        if let Some(f) = model.cell.faults.tool {
            ui.label(format!(
                "virtual cell: the tool is bent ({:.1}, {:.1}) mm, {:.1}°, length {:+.1} mm",
                f.lateral_offset_mm[0], f.lateral_offset_mm[1], f.tilt_deg, f.length_change_mm
            ));
        }
    });
    if let Some(r) = &model.calibrate.reference {
        ui.label(format!(
            "Against the reference of {}.",
            r.measured_for.describe_tool()
        ));
    }
    robot_tcf_lines(ui, model);
    if model.training {
        training_note(
            ui,
            "How it works: the robot moves the tool tip in circles around the beam crossing, at two heights. Each beam is cut twice per turn; the middle of each cut (dots on the right) is where the tool axis crossed the beam. From the angles on the circle between the cuts the timing estimator finds where the circle's centre is relative to the crossing (cross on the left); two heights give the axis tilt. Pose least squares fits all the beam edges at once.",
        );
    }
    let is_running = matches!(model.run, RunState::Running { kind: RunKind::Calibration(k), .. } if k != CalibrationKind::Reference);
    // The signals of the last calibration or check, running, finished or failed; not those
    // of a commissioning sweep or a jog.
    let show_live =
        matches!(model.live.run, Some(RunKind::Calibration(k)) if k != CalibrationKind::Reference);
    ui.columns(2, |cols| {
        cols[0].label(RichText::new("Beam plane (from above)").strong());
        plots::beam_plane(&mut cols[0], "calibrate_plane", model, 300.0, show_live);
        cols[1].label(RichText::new("Beam signals").strong());
        plots::beam_signals(
            &mut cols[1],
            ("calibrate_signals", model.live.run_number),
            if show_live { &model.live.samples } else { &[] },
            &model.live.steps,
            300.0,
            model.training,
        );
    });
    if is_running {
        progress_list(ui, model);
    }
    if let Some(last) = &model.calibrate.last {
        ui.separator();
        result_panel(ui, model, last, intents);
    } else if let Some(opened) = &model.calibrate.opened_result {
        ui.separator();
        opened_result_panel(ui, model, opened);
    }
}

const RED: Color32 = Color32::from_rgb(210, 50, 40);
const GREEN: Color32 = Color32::from_rgb(40, 160, 70);

/// The TCF the robot's program uses (what the verdicts judge), and, loudly, an accepted TCF
/// it does not use.
fn robot_tcf_lines(ui: &mut Ui, model: &Model) {
    if let Some(robot) = model.robot_tcf() {
        ui.label(format!(
            "The robot's program uses {}: {} (the verdicts judge this TCF).",
            robot.describe(),
            crate::ur::pendant::format_pose(&robot.pose)
        ));
    }
    // With a result shown, its panel says it beside the verdict.
    if model.calibrate.last.is_none() && model.calibrate.opened_result.is_none() {
        not_applied_line(ui, model);
    }
}

/// "NOT ON THE ROBOT" for a TCF accepted but not published, wherever a verdict is shown.
fn not_applied_line(ui: &mut Ui, model: &Model) {
    if let Some(accepted) = model.accepted_not_applied() {
        let uses = model
            .robot_tcf()
            .map_or_else(|| "another TCF".to_string(), |r| r.describe());
        ui.label(
            RichText::new(format!(
                "NOT ON THE ROBOT: the accepted TCF {} is not what the robot's program uses ({uses}). Press Apply to robot, or set it on the pendant (Installation > TCP) and apply it.",
                crate::ur::pendant::format_pose(&accepted)
            ))
            .color(RED)
            .strong(),
        );
    }
}

/// The headline of a calibration's verdict, in its colour.
fn verdict(r: &crate::files::results::CalibrationReport) -> (&'static str, Color32) {
    if r.within_tolerance {
        ("Within tolerance: the robot's TCF is good", GREEN)
    } else {
        ("Outside tolerance: accept the new TCF", RED)
    }
}

/// The verdict's figures under its headline, in its colour (nothing for an older result).
fn figures_line(ui: &mut Ui, r: &crate::files::results::CalibrationReport, color: Color32) {
    let figures = verdict_figures(r);
    if !figures.is_empty() {
        ui.label(RichText::new(figures).color(color).strong());
    }
}

/// A result's warnings, one line each.
fn warning_lines(ui: &mut Ui, r: &crate::files::results::CalibrationReport) {
    for warning in &r.warnings {
        ui.label(
            RichText::new(format!("warning: {warning}")).color(Color32::from_rgb(220, 150, 0)),
        );
    }
}

/// The figures the verdict rests on: the change from the robot's TCF against the tolerance
/// ("2.040 mm > 0.100 mm, 0.012° ≤ 0.100°"); empty for a result of an older build that did
/// not keep its tolerance.
fn verdict_figures(r: &crate::files::results::CalibrationReport) -> String {
    let Some(t) = r.tolerance else {
        return String::new();
    };
    let c = &r.change_from_current;
    let compare = |value: f64, limit: f64| if value <= limit { "≤" } else { ">" };
    format!(
        "change from the robot's TCF {:.3} mm {} {:.3} mm, {:.3}° {} {:.3}°",
        c.position_mm,
        compare(c.position_mm, t.position_mm),
        t.position_mm,
        c.axis_deg,
        compare(c.axis_deg, t.axis_deg),
        t.axis_deg
    )
}

/// The last result of an opened session: what it found, marked as not measured now.
fn opened_result_panel(ui: &mut Ui, model: &Model, r: &crate::files::results::CalibrationReport) {
    let (headline, color) = if r.within_tolerance {
        verdict(r)
    } else {
        ("Outside tolerance", verdict(r).1)
    };
    ui.label(
        RichText::new(format!("Last result of the opened session: {headline}"))
            .color(color)
            .size(16.0)
            .strong(),
    );
    figures_line(ui, r, color);
    ui.label(
        "Measured before the session was saved; shown, not applied. Start a check to measure the tool as it is now.",
    );
    not_applied_line(ui, model);
    tcf_lines(ui, "Its TCF:", &r.tcf, "Copy URScript pose");
    ui.label(format!(
        "Deviation from the reference: {:.3} mm, {:.3}°; change from the TCF then: {:.3} mm, {:.3}°; cycle time {:.1} s",
        r.deviation_from_reference.position_mm,
        r.deviation_from_reference.axis_deg,
        r.change_from_current.position_mm,
        r.change_from_current.axis_deg,
        r.cycle_time_s
    ));
    warning_lines(ui, r);
}

fn result_panel(
    ui: &mut Ui,
    model: &Model,
    last: &crate::app::Finished,
    intents: &mut Vec<Intent>,
) {
    let r = &last.report;
    let published = model
        .calibrate
        .published
        .as_ref()
        .filter(|p| crate::app::same_tcf(&p.tcf, &last.result.flange_from_tool));
    let (verdict, color) = if last.accepted {
        // After Accept the headline says so, not "accept the new TCF" any more.
        ("Accepted as the new TCF", GREEN)
    } else {
        verdict(r)
    };
    ui.label(RichText::new(verdict).color(color).size(18.0).strong());
    figures_line(ui, r, color);
    if let Some(judged) = &last.judged_against {
        ui.label(format!(
            "Judged against the TCF the robot used: {} ({}).",
            judged.describe(),
            crate::ur::pendant::format_pose(&judged.pose)
        ));
    }
    // What Apply did, as the robot reported it back; or, loudly, that it is not applied.
    match published {
        Some(p) if model.on_robot() => {
            ui.label(
                RichText::new(if p.read_back {
                    format!(
                        "Applied: the robot's TCF registers hold it (publication {}, read back: {}); the robot's program applies it with set_tcp when it reads them.",
                        p.sequence,
                        crate::ur::pendant::format_pose(&p.tcf)
                    )
                } else {
                    format!(
                        "Applied: written to the robot's TCF registers (publication {}); this controller does not report them back. The robot's program applies it with set_tcp when it reads them.",
                        p.sequence
                    )
                })
                .color(GREEN),
            );
        }
        Some(p) => {
            ui.label(
                RichText::new(format!(
                    "Applied: the virtual cell holds it (publication {}).",
                    p.sequence
                ))
                .color(GREEN),
            );
        }
        None => not_applied_line(ui, model),
    }
    tcf_lines(ui, "New TCF:", &r.tcf, "Copy URScript pose");
    ui.label(format!(
        "Deviation from the reference: {:.3} mm, {:.3}°; change from the current TCF: {:.3} mm, {:.3}°; cycle time {:.1} s",
        r.deviation_from_reference.position_mm,
        r.deviation_from_reference.axis_deg,
        r.change_from_current.position_mm,
        r.change_from_current.axis_deg,
        r.cycle_time_s
    ));
    if let (Some(truth), true) = (last.truth, model.training) {
        let t = crate::files::results::TcfReport::new(&truth);
        ui.label(
            RichText::new(format!(
                "ground truth TCF: ({:.3}, {:.3}, {:.3}) mm, {}",
                t.position_mm[0], t.position_mm[1], t.position_mm[2], t.urscript
            ))
            .color(Color32::from_rgb(150, 90, 200)),
        );
    }
    if let Some(error) = last.error_against_truth()
        && model.training
    {
        ui.label(
            RichText::new(format!(
                "ground truth: this result is {:.4} mm and {:.4}° from the true tool frame",
                error.position_mm, error.axis_deg
            ))
            .color(Color32::from_rgb(150, 90, 200)),
        );
    }
    egui::Grid::new("estimators").striped(true).show(ui, |ui| {
        ui.label("estimator");
        ui.label("TCP (mm)");
        ui.label("residual RMS (mm)");
        ui.label("σ axis position (mm)");
        ui.end_row();
        for (name, estimate, error) in [
            (
                "pose least squares",
                &last.result.pose_lsq,
                &last.result.pose_lsq_error,
            ),
            ("timing", &last.result.timing, &last.result.timing_error),
        ] {
            let applied = match (name, last.result.applied) {
                ("pose least squares", crate::procedure::Estimator::PoseLsq)
                | ("timing", crate::procedure::Estimator::Timing) => " (applied)",
                _ => "",
            };
            ui.label(format!("{name}{applied}"));
            match estimate {
                Some(e) => {
                    let p = e.flange_from_tool.translation.vector;
                    ui.label(format!("{:.3}, {:.3}, {:.3}", p.x, p.y, p.z));
                    ui.label(e.residual_rms_mm.map_or("-".into(), |v| format!("{v:.4}")));
                    ui.label(
                        e.uncertainty
                            .as_ref()
                            .map_or("-".into(), |u| format!("{:.4}", u.axis_position_mm)),
                    );
                }
                None => {
                    ui.label(error.clone().unwrap_or_else(|| "not run".into()));
                    ui.label("-");
                    ui.label("-");
                }
            }
            ui.end_row();
        }
    });
    warning_lines(ui, r);
    ui.horizontal(|ui| {
        if ui
            .add_enabled(!last.accepted, egui::Button::new("Accept as new TCF"))
            .clicked()
        {
            intents.push(Intent::AcceptResult);
        }
        let hover = if model.on_robot() {
            "Accepts the result and publishes it in the robot's TCF registers, read back; the robot program applies it with set_tcp (docs/ur-setup.md)"
        } else {
            "Accepts the result and makes the virtual cell hold it, as a robot's program would after Apply"
        };
        if ui
            .add_enabled(
                model.cell.connected.is_some() && !model.is_running() && published.is_none(),
                egui::Button::new("Apply to robot"),
            )
            .on_hover_text(hover)
            .clicked()
        {
            intents.push(Intent::ApplyToRobot);
        }
        if ui.button("Export result (JSON)").clicked() {
            intents.push(Intent::ExportResult);
        }
        if ui.button("Save session").clicked() {
            intents.push(Intent::SaveSession);
        }
    });
}
