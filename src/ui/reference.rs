//! Screen 4: calibrating the reference (the good tool's frame).

use egui::{RichText, Ui};

use super::plots;
use super::widgets::*;
use crate::app::{Intent, Model, RunKind, Screen};
use crate::procedure::CalibrationKind;

pub fn view(ui: &mut Ui, model: &Model, intents: &mut Vec<Intent>) {
    heading(
        ui,
        "4 Reference tool",
        "Mount the tool in its known-good state (a new nozzle). Its measured frame becomes the reference every later check compares with.",
    );
    let can = model.commissioning.sensor.is_some() && !model.is_running();
    if start_button(ui, can, "Start reference calibration").clicked() {
        intents.push(Intent::StartReference);
    }
    if model.commissioning.sensor.is_none() {
        ui.label("Commission the sensor first (screen 2).");
    }
    let is_running = running(model, RunKind::Calibration(CalibrationKind::Reference));
    if is_running {
        progress_list(ui, model);
        plots::beam_signals(
            ui,
            ("reference_signals", model.live.run_number),
            &model.live.samples,
            &model.live.steps,
            160.0,
            model.training,
        );
    }
    if let Some(r) = &model.calibrate.reference {
        ui.separator();
        ui.label(RichText::new("Reference stored").strong());
        measured_for(
            ui,
            "Reference",
            &r.measured_for.describe_tool(),
            &r.measured_for.tool_changes(&model.measured_now()),
        );
        tcf_lines(ui, "TCP =", &r.report.tcf, "Copy reference pose");
        ui.label(format!(
            "Tip detected {:.3} mm (X) and {:.3} mm (Y) above the beam plane; deviation from the taught TCF {:.3} mm, {:.3}°",
            r.tip_detection_height_mm[0],
            r.tip_detection_height_mm[1],
            r.report.deviation_from_reference.position_mm,
            r.report.deviation_from_reference.axis_deg
        ));
        if ui.button("Next: calibrate or check").clicked() {
            intents.push(Intent::Navigate(Screen::Calibrate));
        }
    }
}
