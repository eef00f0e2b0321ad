//! Screen 1: the cell (virtual or a UR robot), the names of the job, connecting, and the
//! virtual cell's fault injection.

use egui::{Color32, RichText, Ui};

use super::widgets::*;
use crate::app::{CellChoice, Intent, Model, RunState};
use crate::procedure::plausible;
use crate::sim::{Scenario, ToolFault};

pub fn view(ui: &mut Ui, model: &Model, intents: &mut Vec<Intent>) {
    heading(
        ui,
        "1 Cell",
        "Choose the robot to work with. The virtual cell needs no hardware: use it to learn the job.",
    );
    identifiers(ui, model, intents);
    let mut choice = model.cell.choice.clone();
    let mut virtual_cell = matches!(choice, CellChoice::Virtual { .. });
    ui.horizontal(|ui| {
        if ui
            .radio_value(&mut virtual_cell, true, "Virtual cell")
            .clicked()
            && !matches!(choice, CellChoice::Virtual { .. })
        {
            choice = CellChoice::default();
        }
        if ui
            .radio_value(&mut virtual_cell, false, "UR robot")
            .clicked()
            && !matches!(choice, CellChoice::Ur { .. })
        {
            choice = CellChoice::Ur(Box::default());
        }
    });
    match &mut choice {
        CellChoice::Virtual {
            scenario,
            seed,
            speed_factor,
        } => {
            egui::ComboBox::from_label("Scenario")
                .selected_text(scenario.clone())
                .show_ui(ui, |ui| {
                    for name in Scenario::builtin_names() {
                        ui.selectable_value(scenario, name.to_string(), name);
                    }
                });
            ui.horizontal(|ui| {
                let label = ui.label("Seed");
                ui.add(egui::DragValue::new(seed)).labelled_by(label.id);
            });
            let mut real_time = speed_factor.is_some();
            ui.checkbox(
                &mut real_time,
                "Move in (scaled) real time (off: as fast as possible)",
            );
            match (real_time, speed_factor.as_mut()) {
                (true, Some(f)) => {
                    labelled_drag(ui, "Speed factor", f, 0.1, " x");
                    *f = f.clamp(0.1, 50.0);
                }
                (true, None) => *speed_factor = Some(4.0),
                (false, _) => *speed_factor = None,
            }
        }
        CellChoice::Ur(setup) => ur_form(ui, model, setup, intents),
    }
    if choice != model.cell.choice {
        intents.push(Intent::ChooseCell(choice));
    }
    ui.add_space(6.0);
    let connecting = model.run == RunState::Connecting;
    if start_button(ui, !model.is_running(), "Connect / test connection").clicked() {
        intents.push(Intent::Connect);
    }
    if connecting {
        ui.spinner();
    }
    let awaiting = model.settings_awaiting_connect();
    if !awaiting.is_empty() {
        ui.label(
            RichText::new(format!(
                "Changed since connecting: {}. Press Connect to apply.",
                awaiting.join(", ")
            ))
            .color(Color32::from_rgb(170, 100, 0)),
        );
    }
    if let Some(cell) = &model.cell.connected {
        ui.label(RichText::new(format!("Connected: {}", cell.description)).strong());
        ui.label(format!(
            "Beams on inputs {} (X) and {} (Y), {}",
            cell.wiring.x_beam_input,
            cell.wiring.y_beam_input,
            if cell.wiring.active_low {
                "blocked pulls the input low"
            } else {
                "blocked drives the input high"
            }
        ));
        if let Some(robot) = &cell.robot {
            egui::Grid::new("robot_info").striped(true).show(ui, |ui| {
                for (what, value) in [
                    ("Robot model", robot.model.clone()),
                    ("PolyScope", robot.polyscope_version.clone()),
                    ("Controller (RTDE)", robot.controller_version.clone()),
                    ("RTDE rate", format!("{:.0} Hz", robot.frequency_hz)),
                    ("Robot mode at connect", robot.robot_mode.clone()),
                    ("Safety at connect", robot.safety_mode.clone()),
                    ("Robot messages", robot.robot_messages.clone()),
                ] {
                    ui.label(what);
                    ui.label(value);
                    ui.end_row();
                }
            });
        }
        if let Some(status) = &model.cell.status {
            ui.label(format!(
                "Now: robot {}, safety {}{}",
                status.robot_mode,
                status.safety,
                status
                    .rate_hz
                    .map(|r| format!(", {r:.0} samples/s"))
                    .unwrap_or_default()
            ));
        }
        beam_leds(ui, model);
    }
    if matches!(model.cell.choice, CellChoice::Ur(_)) {
        return;
    }

    ui.separator();
    ui.heading("Fault injection (virtual cell)");
    ui.label("Bend the nozzle or dirty a lens to see what the calibration and the checks find.");
    let mut fault = model.cell.faults.tool.unwrap_or_default();
    let mut faulty = model.cell.faults.tool.is_some();
    let mut changed = ui
        .checkbox(&mut faulty, "The tool is bent or worn")
        .changed();
    if faulty {
        changed |= labelled_drag(
            ui,
            "Tip offset x",
            &mut fault.lateral_offset_mm[0],
            0.1,
            " mm",
        );
        changed |= labelled_drag(
            ui,
            "Tip offset y",
            &mut fault.lateral_offset_mm[1],
            0.1,
            " mm",
        );
        changed |= labelled_drag(ui, "Tilt", &mut fault.tilt_deg, 0.1, "°");
        changed |= labelled_drag(ui, "Tilt direction", &mut fault.tilt_azimuth_deg, 1.0, "°");
        changed |= labelled_drag(ui, "Length change", &mut fault.length_change_mm, 0.1, " mm");
        if ui.button("Typical bent nozzle").clicked() {
            fault = ToolFault {
                lateral_offset_mm: [1.5, -1.0],
                tilt_deg: 2.0,
                tilt_azimuth_deg: 30.0,
                length_change_mm: -1.0,
            };
            changed = true;
        }
    }
    if changed {
        intents.push(Intent::SetToolFault(faulty.then_some(fault)));
    }
    let mut dirty = model.cell.faults.dirty_lens;
    ui.horizontal(|ui| {
        let a = ui.checkbox(&mut dirty[0], "Dirty lens on X").changed();
        let b = ui.checkbox(&mut dirty[1], "Dirty lens on Y").changed();
        if a || b {
            intents.push(Intent::SetDirtyLens(dirty));
        }
    });
    let mut turn = model.cell.faults.y_beam_turned_deg;
    if labelled_drag(ui, "Sensor knocked: Y beam turned by", &mut turn, 0.05, "°") {
        intents.push(Intent::SetBeamTurn(turn.clamp(-10.0, 10.0)));
    }
    if model.cell.faults.y_beam_turned_deg != 0.0 {
        ui.label("A turned beam moves the crossing: commission the sensor again to see ε change.");
    }
    let mut safety = model.cell.faults.safety;
    ui.horizontal(|ui| {
        let label = ui.label("Safety system");
        egui::ComboBox::from_id_salt("trainer-safety")
            .selected_text(safety.to_string())
            .show_ui(ui, |ui| {
                for s in crate::robot::SafetyStatus::ALL {
                    ui.selectable_value(&mut safety, s, s.to_string());
                }
            })
            .response
            .labelled_by(label.id);
    });
    if safety != model.cell.faults.safety {
        intents.push(Intent::SetSafety(safety));
    }
    if !model.cell.faults.safety.allows_motion() {
        ui.label(format!(
            "The robot is held: {}. Set the safety system to normal to clear it.",
            model.cell.faults.safety.remedy()
        ));
    }
    if ui
        .add_enabled(model.cell.connected.is_some(), egui::Button::new("Pull the cable"))
        .on_hover_text("The link to the virtual cell is lost, as when a robot's network cable is pulled: a run stops at once and says why; connect again afterwards")
        .clicked()
    {
        intents.push(Intent::PullCable);
    }
}

fn labelled_drag(ui: &mut Ui, label: &str, value: &mut f64, speed: f64, suffix: &str) -> bool {
    ui.horizontal(|ui| {
        let label = ui.label(label);
        ui.add(egui::DragValue::new(value).speed(speed).suffix(suffix))
            .labelled_by(label.id)
            .changed()
    })
    .inner
}

/// A measured size or time with its label, its plausible range on hover and, outside the
/// range, the checker's words beside it (the same check as Connect's: `procedure::plausible`).
fn labelled_plausible(
    ui: &mut Ui,
    label: &str,
    value: &mut f64,
    speed: f64,
    range: crate::procedure::plausible::Plausible,
) {
    ui.horizontal(|ui| {
        let label = ui.label(label);
        ui.add(
            egui::DragValue::new(value)
                .speed(speed)
                .suffix(range.unit.suffix()),
        )
        .labelled_by(label.id)
        .on_hover_text(format!("plausible: {}", range.describe()));
        if let Err(why) = range.check(*value) {
            ui.label(RichText::new(why.to_string()).color(Color32::from_rgb(220, 120, 0)));
        }
    });
}

/// A text field with its label; `true` when changed.
fn labelled_text(ui: &mut Ui, label: &str, text: &mut String, hint: &str) -> bool {
    ui.horizontal(|ui| {
        let label = ui.label(label);
        ui.add(egui::TextEdit::singleline(text).hint_text(hint))
            .labelled_by(label.id)
            .changed()
    })
    .inner
}

fn labelled_number<N: egui::emath::Numeric>(ui: &mut Ui, label: &str, value: &mut N) {
    ui.horizontal(|ui| {
        let label = ui.label(label);
        ui.add(egui::DragValue::new(value)).labelled_by(label.id);
    });
}

/// The UR robot form: connection, wiring, tool and pin, jog stations.
fn ur_form(ui: &mut Ui, model: &Model, setup: &mut crate::app::UrSetup, intents: &mut Vec<Intent>) {
    labelled_text(ui, "Robot address", &mut setup.address, "192.168.0.10");
    egui::CollapsingHeader::new("Ports and watchdog")
        .default_open(false)
        .show(ui, |ui| {
            labelled_number(ui, "RTDE port", &mut setup.rtde_port);
            labelled_number(ui, "Dashboard port", &mut setup.dashboard_port);
            labelled_number(ui, "Secondary port", &mut setup.secondary_port);
            labelled_number(ui, "Primary port", &mut setup.primary_port);
            labelled_plausible(
                ui,
                "Stop the robot when tcfcal is silent for",
                &mut setup.watchdog_ms,
                1.0,
                plausible::WATCHDOG_MS,
            );
        });
    ui.label(RichText::new("Beam wiring").strong());
    labelled_number(ui, "X beam input (DI number)", &mut setup.x_beam_input);
    labelled_number(ui, "Y beam input (DI number)", &mut setup.y_beam_input);
    ui.checkbox(
        &mut setup.active_low,
        "Active low: a blocked beam pulls the input low (fail-safe)",
    );
    ui.label(RichText::new("Tool and pin").strong());
    labelled_text(
        ui,
        "Taught TCF (x,y,z mm, rx,ry,rz rad)",
        &mut setup.taught_tcf,
        "0,0,150,0,0,0",
    );
    labelled_plausible(
        ui,
        "Tool diameter at the beams",
        &mut setup.tool_diameter_mm,
        0.1,
        plausible::TOOL_DIAMETER_MM,
    );
    labelled_plausible(
        ui,
        "Pin diameter",
        &mut setup.pin_diameter_mm,
        0.1,
        plausible::PIN_DIAMETER_MM,
    );
    labelled_plausible(
        ui,
        "Pin length from the flange",
        &mut setup.pin_length_mm,
        0.5,
        plausible::PIN_LENGTH_MM,
    );
    egui::CollapsingHeader::new("Sensor housing (from its drawing)")
        .default_open(false)
        .show(ui, |ui| {
            ui.label("The pin must clear these, turned by hand or in the automatic sweep: the emitter and receiver heads at the beams' ends, and the base plate under the beams.");
            let body = &mut setup.sensor_body;
            for (name, value, range) in [
                (
                    "Heads from the beams' crossing",
                    &mut body.heads_from_crossing_mm,
                    plausible::HEADS_FROM_CROSSING_MM,
                ),
                (
                    "Head width and depth",
                    &mut body.head_size_mm,
                    plausible::HEAD_SIZE_MM,
                ),
                (
                    "Heads above the beams",
                    &mut body.heads_above_beams_mm,
                    plausible::HEADS_ABOVE_BEAMS_MM,
                ),
                (
                    "Free depth under the beams",
                    &mut body.free_depth_mm,
                    plausible::FREE_DEPTH_MM,
                ),
            ] {
                labelled_plausible(ui, name, value, 0.5, range);
            }
        });
    ui.label(
        RichText::new("Jog stations (pin vertical, cutting the beam near each point)").strong(),
    );
    let connected = model.on_robot() && model.cell.status.is_some();
    egui::Grid::new("stations").striped(true).show(ui, |ui| {
        for (i, name) in crate::workflow::ur_setup::STATION_NAMES.iter().enumerate() {
            ui.label(*name);
            match &setup.stations[i] {
                Some(v) => ui.label(format!(
                    "{:.1}, {:.1}, {:.1} mm  {:.3}, {:.3}, {:.3} rad",
                    v[0], v[1], v[2], v[3], v[4], v[5]
                )),
                None => ui.label("not taught"),
            };
            if ui
                .add_enabled(connected, egui::Button::new(format!("Teach {name} here")))
                .on_hover_text("The robot's flange pose now becomes this station")
                .clicked()
            {
                intents.push(Intent::TeachStation(i));
            }
            ui.end_row();
        }
    });
    if ui.button("Load stations file...").clicked() {
        intents.push(Intent::LoadStations);
    }
    if let Err(why) = setup.validate() {
        ui.label(RichText::new(format!("To fix: {why}")).color(Color32::from_rgb(220, 120, 0)));
    }
}
