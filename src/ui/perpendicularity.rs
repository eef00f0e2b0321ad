//! Screen 3: the angle between the beams and their skew, with what to do about them.

use egui::{Color32, RichText, Ui};
use egui_plot::{Legend, Line, PlotPoints};

use super::widgets::*;
use crate::app::{Intent, Model, Screen};
use crate::geometry::{PerpendicularityVerdict, PlanePoint, delta_e_mm};

pub fn view(ui: &mut Ui, model: &Model, intents: &mut Vec<Intent>) {
    heading(
        ui,
        "3 Perpendicularity",
        "The beams should cross at 90°. If they do not, reading beam distances as coordinates errs by ΔE; the oblique correction removes it, within limits.",
    );
    let Some(c) = &model.commissioning.sensor else {
        ui.label("Commission the sensor first (screen 2).");
        return;
    };
    let p = &c.perpendicularity;
    let dev = p.deviation_deg;
    ui.label(
        RichText::new(format!("ε = {:.3}°", p.epsilon_deg))
            .size(22.0)
            .strong(),
    );
    ui.label(format!(
        "|ε − 90°| = {:.3}° = {:.1} arc-minutes",
        dev,
        dev * 60.0
    ));
    ui.label(format!(
        "|PQ| (how far the beams miss each other) = {:.3} mm",
        p.skew_mm
    ));
    ui.label(format!(
        "worst ΔE over ±{:.1} mm = {:.4} mm (tolerance {:.3} mm)",
        p.tolerance.offset_range_mm, p.worst_delta_e_mm, p.tolerance.delta_e_mm
    ));
    truth_note(ui, model, |t| {
        format!("ε = {:.3}°", t.epsilon_rad.to_degrees())
    });
    let t = &p.tolerance;
    // The verdict with the figure that decided it (the rule is geometry::check_perpendicularity).
    let (text, color) = match p.verdict {
        PerpendicularityVerdict::Pass => (
            format!(
                "Pass: worst ΔE {:.3} mm ≤ {:.3} mm",
                p.worst_delta_e_mm, t.delta_e_mm
            ),
            Color32::from_rgb(40, 160, 70),
        ),
        PerpendicularityVerdict::PassWithCorrection => (
            format!(
                "Pass with the oblique correction: worst ΔE {:.3} mm > {:.3} mm",
                p.worst_delta_e_mm, t.delta_e_mm
            ),
            Color32::from_rgb(220, 150, 0),
        ),
        PerpendicularityVerdict::Remount => (
            if p.deviation_deg > t.max_correctable_deg {
                format!(
                    "Re-mount the sensor: |ε − 90°| {:.2}° > {:.1}°",
                    p.deviation_deg, t.max_correctable_deg
                )
            } else {
                format!(
                    "Re-mount the sensor: |PQ| {:.3} mm > {:.3} mm",
                    p.skew_mm, t.max_skew_mm
                )
            },
            Color32::from_rgb(210, 50, 40),
        ),
    };
    ui.label(RichText::new(text).color(color).size(18.0).strong());
    ui.label(&p.advice);
    egui::CollapsingHeader::new("The limits of the verdict")
        .default_open(true)
        .show(ui, |ui| {
            ui.label(format!(
                "Pass: the beam angle costs at most {:.3} mm (worst ΔE over ±{:.1} mm) even uncorrected",
                t.delta_e_mm, t.offset_range_mm
            ));
            ui.label(format!(
                "Pass with the oblique correction: worst ΔE above {:.3} mm, |ε − 90°| up to {:.1}° and |PQ| up to {:.3} mm",
                t.delta_e_mm, t.max_correctable_deg, t.max_skew_mm
            ));
            ui.label(format!(
                "Re-mount the sensor: |ε − 90°| above {:.1}° or |PQ| above {:.3} mm",
                t.max_correctable_deg, t.max_skew_mm
            ));
        });
    let mut oblique = model.calibrate.settings.oblique_correction;
    if ui
        .checkbox(
            &mut oblique,
            "Oblique correction: read beam distances with the measured ε (off: as if the beams were square)",
        )
        .changed()
    {
        intents.push(Intent::SetObliqueCorrection(oblique));
    }
    if !model.calibrate.settings.oblique_correction {
        ui.label(
            RichText::new("Off: the next calibrations read distances as coordinates and err by ΔE (for training; keep it on for real work).")
                .color(Color32::from_rgb(220, 150, 0)),
        );
    }
    // |ΔE| along the diagonal of the offset range, for this sensor's ε and for a few others.
    let range = p.tolerance.offset_range_mm;
    let curve = |eps_rad: f64| -> Vec<[f64; 2]> {
        (0..=60)
            .map(|i| {
                let off = -range + 2.0 * range * f64::from(i) / 60.0;
                [
                    off,
                    delta_e_mm(
                        PlanePoint {
                            x_mm: off,
                            y_mm: off,
                        },
                        eps_rad,
                    )
                    .abs(),
                ]
            })
            .collect()
    };
    let eps = c.frame.epsilon_rad;
    super::plots::show_fitted(
        ui,
        "delta_e",
        |plot| {
            plot.height(240.0)
                .legend(Legend::default())
                .x_axis_label("tool offset from the crossing, x = y (mm)")
                .y_axis_label("|ΔE| (mm)")
        },
        |plot| {
            for d in [0.5_f64, 1.0, 2.0] {
                plot.line(
                    Line::new(
                        format!("ε = 90° − {d}°"),
                        PlotPoints::from(curve((90.0 - d).to_radians())),
                    )
                    .color(Color32::GRAY),
                );
            }
            plot.line(
                Line::new("this sensor", PlotPoints::from(curve(eps)))
                    .color(Color32::from_rgb(240, 120, 0))
                    .width(2.5),
            );
            plot.hline(
                egui_plot::HLine::new("tolerance", p.tolerance.delta_e_mm).color(Color32::RED),
            );
        },
    );
    if p.verdict == PerpendicularityVerdict::Remount {
        remount_actions(ui, model, intents);
    } else if ui.button("Next: the reference tool").clicked() {
        intents.push(Intent::Navigate(Screen::Reference));
    }
}

/// After a RE-MOUNT verdict: back to commissioning, or the explicit override (asked again in
/// a dialog, recorded in the history).
fn remount_actions(ui: &mut Ui, model: &Model, intents: &mut Vec<Intent>) {
    if model.on_overridden_frame() {
        ui.label(
            RichText::new(
                "Overridden: the runs measure in this frame although it failed the check (recorded in the history). Re-mount the sensor and commission it again as soon as you can.",
            )
            .color(Color32::from_rgb(210, 50, 40))
            .strong(),
        );
        return;
    }
    ui.label(
        RichText::new(
            "The reference and the calibrations wait until the sensor is re-mounted and commissioned again.",
        )
        .strong(),
    );
    let asking = egui::Id::unique("confirm_remount_override");
    ui.horizontal(|ui| {
        if ui.button("Back to commissioning (screen 2)").clicked() {
            intents.push(Intent::Navigate(Screen::Commissioning));
        }
        if ui
            .add_enabled(
                !model.is_running(),
                egui::Button::new("Override the verdict..."),
            )
            .on_hover_text("Run on this frame anyway; asks again and is recorded in the history")
            .clicked()
        {
            ui.data_mut(|d| d.insert_temp(asking, true));
        }
    });
    if !ui.data(|d| d.get_temp::<bool>(asking).unwrap_or(false)) {
        return;
    }
    let mut answer = None;
    egui::Modal::new(egui::Id::unique("remount_override_dialog")).show(ui.ctx(), |ui| {
        ui.set_max_width(520.0);
        ui.heading("Run on a sensor that failed the check?");
        if let Some(advice) = model.remount_blocks() {
            ui.label(format!("The perpendicularity check says: {advice}."));
        }
        ui.label(
            "Calibrations measured in this frame can be wrong by more than the tolerance. The override is recorded in the history with the verdict it overrides, and every run after it says so.",
        );
        ui.horizontal(|ui| {
            if ui.button("Override and allow the runs").clicked() {
                answer = Some(true);
            }
            if ui.button("Cancel").clicked() {
                answer = Some(false);
            }
        });
    });
    if let Some(overridden) = answer {
        ui.data_mut(|d| d.remove::<bool>(asking));
        if overridden {
            intents.push(Intent::OverrideRemount);
        }
    }
}
