//! The History screen: a table per tool; over time, the tool's deviation from the reference
//! and the change from the TCF in use that each verdict judged, against the tolerance band; a
//! row's trace one click away (the database itself is `app::executor`'s).

use egui::{Color32, RichText, Ui};
use egui_plot::{Axis, GridMark, Line, PlotPoints, Points, Span};

use crate::app::history::{shows_drift, trace_name};
use crate::app::{HistoryRow, Intent, Model};
use crate::files::results::num;
use crate::history::{Entry, TraceState, Verdict};

fn shown_tool(tool: &str) -> &str {
    if tool.trim().is_empty() {
        "(unnamed tool)"
    } else {
        tool
    }
}

/// The change the verdict judged, and the deviation from the reference (the drift).
const JUDGED_COLOR: Color32 = Color32::from_rgb(30, 110, 200);
const DRIFT_COLOR: Color32 = Color32::from_rgb(200, 110, 20);
const BAND_COLOR: Color32 = Color32::from_rgba_premultiplied(10, 38, 15, 40);

/// The History screen.
pub fn view(ui: &mut Ui, model: &Model, intents: &mut Vec<Intent>) {
    ui.heading("History");
    ui.label(
        "Every commissioning, reference calibration, calibration and check, per tool: watch a \
         tool drift over weeks; open a run's trace to troubleshoot it.",
    );
    ui.horizontal(|ui| {
        ui.label(RichText::new(&model.history.source).weak());
        if ui.button("Refresh").clicked() {
            intents.push(Intent::RefreshHistory);
        }
    });
    ui.add_space(6.0);
    let Some(rows) = &model.history.rows else {
        ui.label("Reading the history...");
        return;
    };
    if rows.is_empty() {
        ui.label("No runs recorded yet: commission the sensor and calibrate a tool.");
        return;
    }
    ui.horizontal_wrapped(|ui| {
        ui.label(RichText::new("Tool:").strong());
        for tool in model.history.tools() {
            let picked = model.history.tool.as_ref() == Some(&tool);
            if ui.selectable_label(picked, shown_tool(&tool)).clicked() {
                intents.push(Intent::PickHistoryTool(tool.clone()));
            }
        }
    });
    let of_tool = model.history.rows_of_tool();
    ui.add_space(4.0);
    drift_plots(ui, &of_tool);
    ui.add_space(8.0);
    table(ui, &of_tool, intents);
}

/// Days since 1970 on the plots' time axis (a float of seconds would lose the axis labels'
/// precision to nothing, but days read better).
fn days(entry: &Entry) -> f64 {
    entry.time_unix_s as f64 / 86_400.0
}

fn time_label(mark: GridMark, range: &std::ops::RangeInclusive<f64>) -> String {
    let text = crate::history::rfc3339((mark.value * 86_400.0).round() as i64);
    // Within a day the hour matters; over weeks the date.
    if range.end() - range.start() < 1.0 {
        text.get(11..19).unwrap_or(&text).to_owned()
    } else {
        text.get(5..16).unwrap_or(&text).replace('T', " ")
    }
}

fn drift_plots(ui: &mut Ui, rows: &[(usize, &HistoryRow)]) {
    let drift: Vec<&Entry> = rows
        .iter()
        .map(|(_, r)| &r.entry)
        .filter(|e| shows_drift(e.kind))
        .collect();
    if drift.is_empty() {
        ui.label("No calibration or check of this tool yet: nothing to plot.");
        return;
    }
    // The band of the newest run's tolerance (the one the tool is judged by now).
    let newest = drift.last().copied();
    let width = (ui.available_width() / 2.0 - 8.0).max(200.0);
    type Value = fn(&Entry) -> Option<f64>;
    ui.horizontal(|ui| {
        for (title, unit, deviation, change, tolerance) in [
            (
                "position",
                "mm",
                (|e: &Entry| e.deviation_position_mm) as Value,
                (|e: &Entry| e.change_position_mm) as Value,
                newest.and_then(|e| e.tolerance_mm),
            ),
            (
                "axis",
                "°",
                |e: &Entry| e.deviation_axis_deg,
                |e: &Entry| e.change_axis_deg,
                newest.and_then(|e| e.tolerance_deg),
            ),
        ] {
            let series = |value: Value| -> Vec<[f64; 2]> {
                drift
                    .iter()
                    .filter_map(|e| Some([days(e), value(e)?]))
                    .collect()
            };
            let (deviation, change) = (series(deviation), series(change));
            ui.vertical(|ui| {
                ui.label(RichText::new(format!("{title}, {unit}")).strong());
                super::plots::show_fitted(
                    ui,
                    ("history drift", unit),
                    |plot| {
                        plot.width(width)
                            .height(220.0)
                            // Two meanings, one entry each, in the corner away from the newest runs.
                            .legend(
                                egui_plot::Legend::default().position(egui_plot::Corner::LeftTop),
                            )
                            .x_axis_formatter(time_label)
                            .x_axis_label("time (UTC)")
                            .y_axis_label(unit)
                            .include_y(0.0)
                            .include_y(tolerance.unwrap_or(0.0) * 1.2)
                    },
                    |plot| {
                        if let Some(t) = tolerance {
                            plot.span(
                                Span::new(format!("tolerance of the verdict, {t} {unit}"), 0.0..=t)
                                    .axis(Axis::Y)
                                    .fill(BAND_COLOR),
                            );
                        }
                        // The verdict judges the change from the TCF in use, against the band.
                        plot.points(
                            Points::new(JUDGED, PlotPoints::from(change))
                                .radius(4.0)
                                .color(JUDGED_COLOR),
                        );
                        // The deviation from the reference is the tool's drift: no band.
                        plot.line(
                            Line::new(DRIFT, PlotPoints::from(deviation))
                                .color(DRIFT_COLOR)
                                .allow_band(false),
                        );
                    },
                );
            });
        }
    });
}

/// The drift plots' two meanings.
const JUDGED: &str = "change from the TCF in use (the verdict)";
const DRIFT: &str = "deviation from the reference";

fn table(ui: &mut Ui, rows: &[(usize, &HistoryRow)], intents: &mut Vec<Intent>) {
    egui::Grid::new("history table")
        .striped(true)
        .spacing([14.0, 4.0])
        .show(ui, |ui| {
            for head in [
                "time (UTC)",
                "kind",
                "estimator",
                "TCP x, y, z (mm)",
                "Δ reference",
                "Δ TCF in use",
                "verdict",
                "trace",
                "note",
            ] {
                ui.label(RichText::new(head).strong());
            }
            ui.end_row();
            // Newest first: the run the technician just did is on top.
            for (index, row) in rows.iter().rev() {
                let e = &row.entry;
                ui.label(e.time_rfc3339());
                ui.label(e.kind.name());
                ui.label(e.estimator.map_or("-".to_owned(), |e| e.to_string()));
                ui.label(
                    e.flange_from_tool
                        .map(|p| {
                            let t = p.translation.vector;
                            format!("{} {} {}", num(t.x, 0, 3), num(t.y, 0, 3), num(t.z, 0, 3))
                        })
                        .unwrap_or_else(|| "-".into()),
                );
                // Two columns, not four: the table must leave its trace links on the screen.
                for (mm, deg) in [
                    (e.deviation_position_mm, e.deviation_axis_deg),
                    (e.change_position_mm, e.change_axis_deg),
                ] {
                    ui.label(match (mm, deg) {
                        (Some(mm), Some(deg)) => {
                            format!("{} mm, {}°", num(mm, 0, 4), num(deg, 0, 4))
                        }
                        _ => "-".into(),
                    });
                }
                let (verdict, color) = match e.verdict {
                    Verdict::Within => ("within", Color32::from_rgb(30, 140, 60)),
                    Verdict::Outside => ("OUTSIDE", Color32::from_rgb(190, 40, 30)),
                    Verdict::Failed => ("FAILED", Color32::from_rgb(200, 120, 20)),
                };
                ui.label(RichText::new(verdict).color(color).strong());
                match &row.trace {
                    TraceState::None => {
                        ui.label("-");
                    }
                    TraceState::Present(path) => {
                        if ui
                            .link(trace_name(path))
                            .on_hover_text("Open this run's trace in the troubleshoot screen")
                            .clicked()
                        {
                            intents.push(Intent::OpenHistoryTrace(*index));
                        }
                    }
                    TraceState::Missing(path) => {
                        ui.label(RichText::new(format!("missing: {}", trace_name(path))).weak())
                            .on_hover_text(path.display().to_string());
                    }
                    TraceState::InPlant => {
                        if ui
                            .link("in the plant history")
                            .on_hover_text(
                                "Fetch this run's trace from the plant history and open it",
                            )
                            .clicked()
                        {
                            intents.push(Intent::OpenHistoryTrace(*index));
                        }
                    }
                }
                let note = match (&e.error, e.repeatability_mm) {
                    (Some(error), _) => error.clone(),
                    (None, Some(r)) => format!("repeatability {r:.4} mm; {}", e.note),
                    (None, None) => e.note.clone(),
                };
                ui.label(note.chars().take(60).collect::<String>())
                    .on_hover_text(note);
                ui.end_row();
            }
        });
}
