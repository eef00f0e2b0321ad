//! The question a new sensor frame asks when it differs from the one in use: keep the frame in
//! use or replace it, with both frames' ε and origins side by side.

use egui::{Color32, RichText};

use crate::app::{FrameChoice, Intent, Model};
use crate::workflow::Commissioned;

/// One figure of a frame, as the table shows it.
type Describe = fn(&Commissioned) -> String;

/// The keep-or-replace dialog, while the model waits for the answer.
pub fn dialog(ctx: &egui::Context, model: &Model, intents: &mut Vec<Intent>) {
    let (Some(change), Some(in_use)) = (&model.frame_change, &model.commissioning.sensor) else {
        return;
    };
    egui::Modal::new(egui::Id::unique("frame_change")).show(ctx, |ui| {
        ui.set_max_width(620.0);
        ui.heading("The new sensor frame differs from the one in use");
        ui.label(format!(
            "The {} gave a frame that is not the one in use: {}.",
            change.how,
            change.difference.describe()
        ));
        egui::Grid::new("frame_change_table")
            .striped(true)
            .show(ui, |ui| {
                ui.label("");
                ui.label(RichText::new("in use").strong());
                ui.label(RichText::new(format!("new ({})", change.how)).strong());
                ui.end_row();
                let rows: [(&str, Describe); 3] = [
                    ("beam angle ε", |c| format!("{:.3}°", c.perpendicularity.epsilon_deg)),
                    ("origin M (mm, base)", |c| {
                        let o = c.frame.origin();
                        format!("{:.3}, {:.3}, {:.3}", o.x, o.y, o.z)
                    }),
                    ("perpendicularity", |c| {
                        c.perpendicularity.verdict.label().to_string()
                    }),
                ];
                for (name, value) in rows {
                    ui.label(name);
                    ui.label(value(in_use));
                    ui.label(value(&change.new));
                    ui.end_row();
                }
            });
        ui.label(
            "Replace it only if the sensor was moved or re-aligned since: the reference and the results measured in the frame in use are then dropped. If nothing was moved, the new capture is probably wrong (a pass with the pin tilted, a point on the wrong beam): keep the frame in use and capture again.",
        );
        if model.calibrate.reference.is_some() {
            ui.label(
                RichText::new("Replacing it drops the reference tool (screen 4).")
                    .color(Color32::from_rgb(200, 120, 20)),
            );
        }
        ui.horizontal(|ui| {
            if ui.button("Keep the frame in use").clicked() {
                intents.push(Intent::AnswerFrameChange(FrameChoice::KeepInUse));
            }
            if ui.button("Replace it by the new frame").clicked() {
                intents.push(Intent::AnswerFrameChange(FrameChoice::Replace));
            }
        });
    });
}
