//! Screen 2: commissioning the sensor, by the automatic sweep A to D or by jogging the pin
//! through the beams by hand.

use egui::{RichText, Ui};
use egui_plot::{Legend, Line, PlotPoints, Points};

use super::widgets::*;
use super::{plots, schematic};
use crate::app::sensor_view::{PinOnSensor, SensorEstimate};
use crate::app::{Intent, Model, RunKind, Screen};

pub fn view(ui: &mut Ui, model: &Model, intents: &mut Vec<Intent>) {
    heading(
        ui,
        "2 Sensor commissioning",
        "Mount the calibration pin. The robot sweeps the pin across each beam at A and B (X beam) and C and D (Y beam); from the four edges tcfcal finds where the beams are.",
    );
    let epsilon = model
        .commissioning
        .sensor
        .as_ref()
        .map_or(std::f64::consts::FRAC_PI_2, |c| c.frame.epsilon_rad);
    let is_running = running(model, RunKind::Commissioning);
    // The point measured now: the latest step's (the steps after D find the pin's height).
    let current = if is_running {
        model.live.steps.last().and_then(|s| s.point)
    } else {
        None
    };
    let done = if model.commissioning.sensor.is_some()
        || (is_running && current.is_none() && !model.live.steps.is_empty())
    {
        4
    } else {
        current.map_or(0, crate::geometry::JogPoint::index)
    };
    let estimate = model.sensor_estimate();
    let pin = estimate.as_ref().and_then(|e| model.pin_on_sensor(e));
    schematic::sensor(
        ui,
        &schematic::SensorDrawing {
            epsilon_rad: epsilon,
            // By hand: the point being captured, while the pin is on the flange.
            current: current.or_else(|| {
                (!is_running && model.commissioning.pin_on_flange)
                    .then_some(model.commissioning.manual.point)
            }),
            done,
            estimate: estimate.as_ref(),
            pin: pin.as_ref(),
        },
    );
    if model.training {
        training_note(
            ui,
            "How it works: at each point the pin is swept across the beam sideways and then up and down. The instant the beam is cut locates the beam's line at that point; two points per beam give each beam's direction, and the four together the crossing M, the beam angle ε and the plane the beams lie in.",
        );
    }
    ui.horizontal(|ui| {
        if start_button(
            ui,
            model.cell.connected.is_some() && !model.is_running(),
            "Start automatic sweep A to D",
        )
        .clicked()
        {
            intents.push(Intent::StartCommissioning);
        }
        if model.cell.connected.is_none() {
            ui.label("Connect to a cell first (screen 1).");
        } else if !model.is_running()
            && let Some(turned) = model.pin_turned_from_vertical_deg()
        {
            // Said before Start, not only when Start refuses, and beside it: a line of its
            // own would move everything under it as the pin turns.
            ui.colored_label(
                egui::Color32::from_rgb(200, 120, 20),
                format!("Before the sweep: the pin is turned {turned:.0}° from vertical; press Pin vertical (manual jog) first."),
            );
        }
    });
    // On a robot: the first move as it will run, or why the stations are refused.
    match model.commissioning_first_move() {
        Some(Ok(first)) => {
            ui.label(first.describe());
        }
        Some(Err(why)) => {
            ui.colored_label(egui::Color32::from_rgb(200, 60, 40), why);
        }
        None => {}
    }
    beam_leds(ui, model);
    egui::CollapsingHeader::new("Manual: jog the pin and capture the beam edges")
        .default_open(false)
        .show(ui, |ui| {
            jog_panel(ui, model, estimate.as_ref(), pin.as_ref(), intents)
        });
    progress_list(ui, model);
    if is_running || model.commissioning.sensor.is_none() {
        plots::beam_signals(
            ui,
            ("commissioning_signals", model.live.run_number),
            &model.live.samples,
            &model.live.steps,
            160.0,
            model.training,
        );
    }
    if let Some(c) = &model.commissioning.sensor {
        ui.separator();
        ui.heading("Captured points and the sensor frame");
        measured_for(
            ui,
            "Sensor frame",
            &c.measured_for.describe_sensor(),
            &c.measured_for.sensor_changes(&model.measured_now()),
        );
        egui::Grid::new("points").striped(true).show(ui, |ui| {
            ui.label("point");
            ui.label("x (mm)");
            ui.label("y (mm)");
            ui.label("z (mm)");
            ui.end_row();
            for (point, p) in crate::geometry::JogPoint::ALL.iter().zip(c.points.iter()) {
                ui.label(point.letter());
                ui.label(format!("{:.3}", p.x));
                ui.label(format!("{:.3}", p.y));
                ui.label(format!("{:.3}", p.z));
                ui.end_row();
            }
        });
        let o = c.frame.origin();
        let x = c.frame.x_axis();
        let z = c.frame.z_axis();
        ui.label(format!(
            "origin M = ({:.3}, {:.3}, {:.3}) mm",
            o.x, o.y, o.z
        ));
        ui.label(format!(
            "x axis = ({:.4}, {:.4}, {:.4}), normal = ({:.4}, {:.4}, {:.4})",
            x.x, x.y, x.z, z.x, z.y, z.z
        ));
        ui.label(format!(
            "ε = {:.3}°, skew |PQ| = {:.3} mm, plane tilt {:.3}°",
            c.frame.epsilon_rad.to_degrees(),
            c.frame.skew_mm,
            c.frame.plane_tilt_rad().to_degrees()
        ));
        truth_note(ui, model, |t| {
            format!(
                "ε = {:.3}°, skew {:.3} mm",
                t.epsilon_rad.to_degrees(),
                t.skew_mm
            )
        });
        // Top view of the points in the sensor frame.
        let sensor_from_base = c.frame.base_from_sensor.inverse();
        let pts: Vec<[f64; 2]> = c
            .points
            .iter()
            .map(|p| {
                let q = sensor_from_base * p;
                [q.x, q.y]
            })
            .collect();
        let [xl, yl] = plots::beam_lines(c.frame.epsilon_rad, 35.0);
        plots::show_fitted(
            ui,
            ("commissioning_top", model.live.run_number),
            |plot| {
                plot.height(220.0)
                    .data_aspect(1.0)
                    .legend(Legend::default())
            },
            |plot| {
                plot.line(Line::new("X beam", PlotPoints::from(xl)).color(plots::X_BEAM_COLOR));
                plot.line(Line::new("Y beam", PlotPoints::from(yl)).color(plots::Y_BEAM_COLOR));
                plot.points(Points::new("A B C D", PlotPoints::from(pts)).radius(5.0));
            },
        );
        if ui.button("Next: check the perpendicularity").clicked() {
            intents.push(Intent::Navigate(Screen::Perpendicularity));
        }
    }
}

/// The jog buttons and keys, where the pin is (`estimate` and `pin` as the drawing has them),
/// and the manual capture.
fn jog_panel(
    ui: &mut Ui,
    model: &Model,
    estimate: Option<&SensorEstimate>,
    pin: Option<&PinOnSensor>,
    intents: &mut Vec<Intent>,
) {
    ui.label("Jog the pin across a beam slowly; every edge is captured with the flange position. Keys: arrows move x and y, Page Up / Page Down move z.");
    ui.horizontal(|ui| {
        ui.label("Step:");
        for step in [0.1, 1.0, 5.0] {
            if ui
                .selectable_label(
                    model.commissioning.jog_step_mm == step,
                    format!("{step} mm"),
                )
                .clicked()
            {
                intents.push(Intent::SetJogStep(step));
            }
        }
    });
    let can = model.cell.connected.is_some() && !model.is_running();
    ui.horizontal(|ui| {
        for (axis, name) in ["x", "y", "z"].iter().enumerate() {
            for (positive, sign) in [(false, "-"), (true, "+")] {
                if ui
                    .add_enabled(can, egui::Button::new(format!("{name}{sign}")))
                    .clicked()
                {
                    intents.push(Intent::Jog { axis, positive });
                }
            }
            ui.add_space(8.0);
        }
    });
    if can && !ui.ctx().egui_wants_keyboard_input() {
        let keys = [
            (egui::Key::ArrowRight, 0, true),
            (egui::Key::ArrowLeft, 0, false),
            (egui::Key::ArrowUp, 1, true),
            (egui::Key::ArrowDown, 1, false),
            (egui::Key::PageUp, 2, true),
            (egui::Key::PageDown, 2, false),
        ];
        for (key, axis, positive) in keys {
            if ui.input(|i| i.key_pressed(key)) {
                intents.push(Intent::Jog { axis, positive });
            }
        }
    }
    pin_readout(ui, model, estimate, pin);
    manual_points(ui, model, can, intents);
    if !model.commissioning.jog_edges.is_empty() {
        egui::Grid::new("jog_edges").striped(true).show(ui, |ui| {
            ui.label("beam");
            ui.label("edge");
            ui.label("flange x, y, z (mm)");
            ui.end_row();
            for edge in model.commissioning.jog_edges.iter().rev().take(12) {
                ui.label(edge.beam.to_string());
                ui.label(if edge.became_blocked {
                    "blocked"
                } else {
                    "clear"
                });
                ui.label(format!(
                    "{:.3}, {:.3}, {:.3}",
                    edge.flange.x, edge.flange.y, edge.flange.z
                ));
                ui.end_row();
            }
        });
        if ui.button("Clear the captured edges").clicked() {
            intents.push(Intent::ClearJogEdges);
        }
    }
}

/// Manual commissioning: the passes of A to D captured from the jog edges, redo per point.
fn manual_points(ui: &mut Ui, model: &Model, can: bool, intents: &mut Vec<Intent>) {
    use crate::app::{ManualPass, PinAttitude};
    ui.separator();
    ui.label(RichText::new("Capture A, B, C, D by hand").strong());
    ui.label("For each point: with the pin vertical, jog sideways across the beam and back (lateral pass), then Capture; lift the pin, turn it horizontal across the beam, jog down through the beam and back up (vertical pass), then Capture. The edges are taken while the robot moves, so the step size does not limit the accuracy.");
    ui.horizontal(|ui| {
        if ui
            .add_enabled(can, egui::Button::new("Start manual capture"))
            .on_hover_text("Forgets the captured passes; mount the calibration pin first")
            .clicked()
        {
            intents.push(Intent::StartManualCapture);
        }
        for (attitude, name) in [
            (PinAttitude::Vertical, "Pin vertical"),
            (PinAttitude::AlongX, "Pin horizontal along x"),
            (PinAttitude::AlongY, "Pin horizontal along y"),
        ] {
            if ui
                .add_enabled(can, egui::Button::new(name))
                .on_hover_text("Turns the pin about the flange: lift it clear of the sensor first")
                .clicked()
            {
                intents.push(Intent::TurnPin(attitude));
            }
        }
    });
    let m = &model.commissioning.manual;
    ui.label(format!("Now: point {} {}", m.point, m.pass.describe()));
    egui::Grid::new("manual_points")
        .striped(true)
        .show(ui, |ui| {
            ui.label("point");
            ui.label("lateral: x, y (mm)");
            ui.label("vertical: z (mm)");
            ui.label("");
            ui.end_row();
            for point in crate::geometry::JogPoint::ALL {
                let name = point.letter();
                ui.label(name);
                let [lateral, vertical] = m.passes(point);
                let mid =
                    |s: &crate::geometry::SweepCapture| nalgebra::center(&s.blocked, &s.clear);
                for (slot, pass) in [
                    (lateral, ManualPass::Lateral),
                    (vertical, ManualPass::Vertical),
                ] {
                    ui.horizontal(|ui| {
                        match slot {
                            Some(s) if pass == ManualPass::Lateral => {
                                let p = mid(s);
                                ui.label(format!("{:.3}, {:.3}", p.x, p.y));
                            }
                            Some(s) => {
                                ui.label(format!("{:.3}", mid(s).z));
                            }
                            None => {
                                ui.label("-");
                            }
                        }
                        let here = m.point == point && m.pass == pass;
                        let label = if here {
                            format!(
                                "Capture {name} {}",
                                if pass == ManualPass::Lateral {
                                    "lateral"
                                } else {
                                    "vertical"
                                }
                            )
                        } else {
                            format!(
                                "Next: {name} {}",
                                if pass == ManualPass::Lateral {
                                    "lateral"
                                } else {
                                    "vertical"
                                }
                            )
                        };
                        if here {
                            if ui.add_enabled(can, egui::Button::new(label)).clicked() {
                                intents.push(Intent::CaptureManualPass);
                            }
                        } else if ui.small_button(label).clicked() {
                            intents.push(Intent::SelectManualPass { point, pass });
                        }
                    });
                }
                if ui
                    .add_enabled(
                        m.passes(point).iter().any(Option::is_some),
                        egui::Button::new(format!("Redo {name}")),
                    )
                    .clicked()
                {
                    intents.push(Intent::RedoManualPoint(point));
                }
                ui.end_row();
            }
        });
}

/// Where the pin is, live: the tip (pin vertical) or the middle (pin horizontal) in the
/// sensor frame, and how far it is from the point being captured; the flange in the base
/// frame as the pendant shows it.
fn pin_readout(
    ui: &mut Ui,
    model: &Model,
    estimate: Option<&SensorEstimate>,
    pin: Option<&PinOnSensor>,
) {
    use crate::app::sensor_view::PinMark;
    // Always two lines, so that nothing below moves when the pin is mounted or turned.
    let flange = match &model.cell.status {
        Some(status) => {
            let f = status.base_from_flange.translation.vector;
            format!(
                "flange at ({:.3}, {:.3}, {:.3}) mm, base frame",
                f.x, f.y, f.z
            )
        }
        None => "flange: waiting for the robot's position".to_string(),
    };
    let Some(estimate) = estimate else {
        ui.label("Load the jog stations (screen 1) to see the pin on the sensor.");
        ui.label(flange);
        return;
    };
    let Some(pin) = pin else {
        ui.label(
            "Press Start manual capture with the pin mounted to follow the pin on the sensor.",
        );
        ui.label(flange);
        return;
    };
    let (point, target) = model.manual_target(estimate);
    let p = pin.marked;
    let what = match pin.mark {
        PinMark::Tip => "pin tip",
        PinMark::Middle => "pin middle",
    };
    let d = p - target;
    ui.label(
        RichText::new(format!(
            "{what} at x {:.2}, y {:.2}, z {:.2} mm (sensor frame, {}); from point {}: {:.2} mm in the plane, {:+.2} mm in height",
            p.x,
            p.y,
            p.z,
            estimate.source.describe(),
            point.letter(),
            (d.x * d.x + d.y * d.y).sqrt(),
            d.z,
        ))
        .strong(),
    );
    ui.label(flange);
}
