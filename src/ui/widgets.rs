//! The pieces the screens share: headings, notes, the beam indicators, the run's step list,
//! a TCF's lines, the names of the job.

use egui::{Color32, RichText, Ui};

use crate::app::{Intent, Model, RunKind, RunState};

pub(super) fn training_note(ui: &mut Ui, text: &str) {
    egui::Frame::new()
        .fill(Color32::from_rgba_unmultiplied(150, 90, 200, 40))
        .inner_margin(6.0)
        .show(ui, |ui| {
            ui.label(RichText::new(text).color(Color32::from_rgb(190, 150, 230)));
        });
}

pub(super) fn heading(ui: &mut Ui, title: &str, why: &str) {
    ui.heading(title);
    ui.label(why);
    ui.add_space(6.0);
}

/// A TCF in mm and degrees, then its URScript pose with a button that copies it.
pub(super) fn tcf_lines(
    ui: &mut Ui,
    title: &str,
    t: &crate::files::results::TcfReport,
    copy: &str,
) {
    ui.label(format!(
        "{title} ({:.3}, {:.3}, {:.3}) mm, rotation vector ({:.3}, {:.3}, {:.3})°",
        t.position_mm[0],
        t.position_mm[1],
        t.position_mm[2],
        t.rotation_vector_deg[0],
        t.rotation_vector_deg[1],
        t.rotation_vector_deg[2]
    ));
    ui.horizontal(|ui| {
        ui.monospace(&t.urscript);
        if ui.button(copy).clicked() {
            ui.ctx().copy_text(t.urscript.clone());
        }
    });
}

pub(super) fn beam_leds(ui: &mut Ui, model: &Model) {
    ui.horizontal(|ui| {
        let blocked = model.cell.beams.map(|(_, b)| b);
        for (i, name) in ["X beam", "Y beam"].into_iter().enumerate() {
            let (color, state) = match blocked {
                Some(b) if b[i] => (Color32::from_rgb(230, 60, 40), "blocked"),
                Some(_) => (Color32::from_rgb(40, 180, 70), "clear"),
                None => (Color32::GRAY, "no signal"),
            };
            let (rect, _) = ui.allocate_exact_size(egui::vec2(16.0, 16.0), egui::Sense::hover());
            ui.painter().circle_filled(rect.center(), 7.0, color);
            ui.label(format!("{name}: {state}"));
            ui.add_space(12.0);
        }
        // The robot's rate as the worker counts it over every sample; the live buffer's
        // only when there is none yet (a run's buffer spans the gaps between jogs).
        let rate = model
            .cell
            .status
            .and_then(|s| s.rate_hz)
            .or_else(|| model.live.sample_rate_hz());
        if let Some(rate) = rate {
            ui.label(format!("sample rate {rate:.0} Hz"));
        }
    });
}

pub(super) fn truth_note(
    ui: &mut Ui,
    model: &Model,
    text: impl FnOnce(&crate::sim::GroundTruth) -> String,
) {
    if model.training
        && let Some(truth) = model.cell.connected.as_ref().and_then(|c| c.truth.as_ref())
    {
        ui.label(
            RichText::new(format!("ground truth: {}", text(truth)))
                .color(Color32::from_rgb(150, 90, 200)),
        );
    }
}

/// The names of cell, sensor and tool: history and reports are kept under them.
pub(super) fn identifiers(ui: &mut Ui, model: &Model, intents: &mut Vec<Intent>) {
    let mut ids = model.cell.identifiers.clone();
    egui::Grid::new("identifiers")
        .num_columns(2)
        .show(ui, |ui| {
            for (label, value, hint) in [
                ("Cell name", &mut ids.cell, "e.g. line 3, station 120"),
                (
                    "Sensor name",
                    &mut ids.sensor,
                    "e.g. the sensor's serial number",
                ),
                ("Tool name", &mut ids.tool, "e.g. glue nozzle G2"),
            ] {
                let label = ui.label(label);
                // A run is recorded under the names it started with.
                ui.add_enabled(
                    !model.is_running(),
                    egui::TextEdit::singleline(value).hint_text(hint),
                )
                .on_disabled_hover_text(
                    "The run in progress is recorded under these names: rename after it",
                )
                .labelled_by(label.id);
                ui.end_row();
            }
        });
    if ids != model.cell.identifiers {
        intents.push(Intent::SetIdentifiers(ids));
    }
    ui.add_space(6.0);
}

pub(super) fn progress_list(ui: &mut Ui, model: &Model) {
    if model.live.steps.is_empty() {
        return;
    }
    ui.label(RichText::new("Steps").strong());
    egui::Grid::new("steps").striped(true).show(ui, |ui| {
        let shown = model.live.steps.len().saturating_sub(12);
        for step in &model.live.steps[shown..] {
            ui.label(&step.purpose);
            match step.over_s {
                Some(over) => ui.label(format!("done in {:.2} s", over - step.sent_s)),
                None => ui.label(RichText::new("running").color(Color32::from_rgb(240, 170, 0))),
            };
            ui.end_row();
        }
    });
}

pub(super) fn running(model: &Model, kind: RunKind) -> bool {
    matches!(model.run, RunState::Running { kind: k, .. } if k == kind)
}

/// What a frame or reference was measured for, and in amber what differs from screen 1 now
/// (the next run asks whether to keep or drop it).
pub(super) fn measured_for(ui: &mut Ui, what: &str, described: &str, changes: &[String]) {
    ui.label(format!("{what} measured for {described}."));
    if !changes.is_empty() {
        ui.label(
            RichText::new(format!(
                "Now: {}. The next run asks whether to keep or drop it.",
                changes.join("; ")
            ))
            .color(Color32::from_rgb(170, 100, 0)),
        );
    }
}

/// A button that starts something (a run, the connection): the accent colour and a size a
/// gloved finger hits, so it reads as the screen's one action and is not missed.
pub(super) fn start_button(ui: &mut Ui, enabled: bool, text: &str) -> egui::Response {
    let label = RichText::new(text).size(16.0).strong();
    let button = if enabled {
        egui::Button::new(label.color(Color32::WHITE)).fill(START_FILL)
    } else {
        egui::Button::new(label)
    };
    ui.add_enabled(enabled, button.min_size(egui::vec2(220.0, START_HEIGHT)))
}

/// The start buttons' fill (a calm blue: red is for STOP) and height, points (about 9 mm on
/// a laptop screen at 100 %, above the 7–10 mm touch targets of HMI guidelines).
const START_FILL: Color32 = Color32::from_rgb(25, 100, 190);
const START_HEIGHT: f32 = 36.0;
