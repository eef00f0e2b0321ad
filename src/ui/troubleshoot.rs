//! Screen 6: the live beam signals and a trace's offline analysis.

use egui::{RichText, Ui};

use super::plots;
use super::widgets::*;
use crate::app::{Intent, Model};

pub fn view(ui: &mut Ui, model: &Model, intents: &mut Vec<Intent>) {
    heading(
        ui,
        "6 Troubleshoot",
        "Live beam states, the raw signals of the last run, saved traces and the log: what support needs to see why a check failed.",
    );
    beam_leds(ui, model);
    // One run at a time, named: an opened trace's signals with its analysis, else the last
    // run's.
    if let Some(opened) = &model.troubleshoot.opened_trace {
        ui.horizontal(|ui| {
            ui.label(
                RichText::new(format!(
                    "Opened trace {} ({} samples)",
                    opened.source,
                    opened.samples.len()
                ))
                .strong(),
            );
            if ui.button("Back to the last run").clicked() {
                intents.push(Intent::CloseOpenedTrace);
            }
        });
        plots::beam_signals(
            ui,
            ("opened_trace_signals", &opened.source),
            &opened.samples,
            &[],
            200.0,
            model.training,
        );
    } else {
        let run = model.live.run.map_or("no run yet", |kind| kind.describe());
        ui.label(
            RichText::new(format!(
                "Last run: {run} ({} samples)",
                model.live.samples.len()
            ))
            .strong(),
        );
        plots::beam_signals(
            ui,
            ("troubleshoot_signals", model.live.run_number),
            &model.live.samples,
            &model.live.steps,
            200.0,
            model.training,
        );
    }
    ui.horizontal(|ui| {
        let has_trace = model.troubleshoot.last_trace.is_some();
        if ui
            .add_enabled(has_trace, egui::Button::new("Analyse the last run again"))
            .clicked()
        {
            intents.push(Intent::AnalyseLastRun);
        }
        if ui
            .add_enabled(has_trace, egui::Button::new("Save the last run's trace"))
            .clicked()
        {
            intents.push(Intent::SaveLastTrace);
        }
        if ui.button("Open a saved trace and analyse it").clicked() {
            intents.push(Intent::OpenTrace);
        }
    });
    if let Some(analysis) = &model.troubleshoot.analysis {
        ui.monospace(analysis);
    }
    ui.separator();
    ui.label(RichText::new("Log").strong());
    egui::ScrollArea::vertical()
        .id_salt("log")
        .max_height(220.0)
        .stick_to_bottom(true)
        .show(ui, |ui| {
            for line in &model.messages.log {
                ui.monospace(line);
            }
        });
}
