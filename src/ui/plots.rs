//! The plots the screens share: beam signals against time, the tool point's path in the beam
//! plane, the planned path (the data behind them: `crate::series`, shared with the report),
//! and the one way every plot is shown: fitted to its data unless the technician pinned it.
//! Long traces are reduced before drawing: a beam signal is drawn from its edges only (exact,
//! whatever the length), a path keeps at most a few thousand points.

use egui::{Align, Color32, Id, Layout, Rect, Ui, UiBuilder, vec2};
use egui_plot::{
    GridMark, Legend, Line, Plot, PlotMemory, PlotPoint, PlotPoints, PlotResponse, PlotUi, Points,
    Span, Text,
};

use crate::app::Model;
use crate::robot::Motion;
use crate::series::{self, LiveSample, StepProgress};
pub use crate::series::{
    MAX_PATH_POINTS, beam_lines, blocked_intervals, circle_paths, edge_points, signal_steps,
    thinned_path,
};

pub const X_BEAM_COLOR: Color32 = Color32::from_rgb(220, 60, 60);
pub const Y_BEAM_COLOR: Color32 = Color32::from_rgb(60, 110, 230);

/// What the control over a pinned plot says; clicking it fits the plot to its data again.
pub const FIT_TO_DATA: &str = "Pinned — Fit to data";

/// Shows a plot (`configure` sets it up, `build` draws its items) fitted to its data, frame
/// after frame as samples arrive, until the technician zooms (Ctrl + wheel, pinch, a box drawn
/// with the right button) or drags it: that pins the view where they put it, and a
/// "Pinned — Fit to data" button over the plot (or a double-click on it) fits it again. A
/// new run's plot is a new plot (its `id_salt` carries the run number) and starts fitted.
///
/// The mouse wheel alone scrolls the page, not the plot: a technician scrolling down the
/// screen would otherwise pan whatever plot passed under the pointer off its data.
///
/// Whether a plot is pinned is egui_plot's own view state (`PlotMemory::auto_bounds`, which
/// the plot clears itself on a zoom or drag) kept in egui's memory: it is how the window
/// looks, not part of the calibration or the session, and a copy in the model would have to
/// follow the plot's every frame.
pub fn show_fitted<'a, R>(
    ui: &mut Ui,
    id_salt: impl std::hash::Hash + std::fmt::Debug,
    configure: impl FnOnce(Plot<'a>) -> Plot<'a>,
    build: impl FnOnce(&mut PlotUi<'a>) -> R + 'a,
) -> PlotResponse<R> {
    let id = ui.make_persistent_id(&id_salt);
    let plot = configure(Plot::new(id_salt).id(id)).allow_scroll(false);
    let response = plot.show(ui, build);
    if is_pinned(ui.ctx(), id) {
        fit_to_data_button(ui, id, response.response.rect);
    }
    response
}

/// Whether the technician has zoomed or moved the plot `id`, so that it no longer follows its
/// data.
pub fn is_pinned(ctx: &egui::Context, id: Id) -> bool {
    PlotMemory::load(ctx, id).is_some_and(|memory| !memory.auto_bounds.all())
}

/// The "Pinned — Fit to data" button, at the top middle of the pinned plot's area (over the
/// plot, so the layout does not move when a plot is pinned).
fn fit_to_data_button(ui: &mut Ui, id: Id, plot_area: Rect) {
    let area = Rect::from_center_size(
        plot_area.center_top() + vec2(0.0, 16.0),
        vec2(plot_area.width().min(220.0), 24.0),
    );
    let mut over = ui.new_child(
        UiBuilder::new()
            .max_rect(area)
            .layout(Layout::top_down(Align::Center)),
    );
    // Outlined in the screens' warning colour: a view that has stopped following the data
    // must not pass for one that follows it.
    let pinned_color = Color32::from_rgb(220, 150, 0);
    let clicked = over
        .add(egui::Button::new(FIT_TO_DATA).stroke(egui::Stroke::new(1.5, pinned_color)))
        .on_hover_text(
            "You zoomed or moved this plot, so it stays where you put it while samples arrive. \
             Click (or double-click the plot) to fit it to its data again.",
        )
        .clicked();
    if clicked && let Some(mut memory) = PlotMemory::load(ui.ctx(), id) {
        memory.auto_bounds = true.into();
        memory.store(ui.ctx(), id);
        ui.ctx().request_repaint();
    }
}

/// Where the beam-signal plot draws each beam's lane: clear at this level, blocked one above.
const Y_LANE: f64 = 0.0;
const X_LANE: f64 = 1.5;

/// About the width of an angle label ("187°") on a plot, px.
const LABEL_WIDTH_PX: f64 = 34.0;

/// The labels of `items` (newest first) that keep at least `gap` between their times, so
/// that none prints over another.
fn thinned<T>(
    items: impl Iterator<Item = T>,
    gap: f64,
    time: impl Fn(&T) -> f64,
) -> impl Iterator<Item = T> {
    let mut last: Option<f64> = None;
    items.filter(move |item| {
        let t = time(item);
        let keep = last.is_none_or(|l| (l - t).abs() >= gap);
        if keep {
            last = Some(t);
        }
        keep
    })
}

/// The beam-signal plot's levels and their names, for its axis.
const SIGNAL_LANES: [(f64, &str); 4] = [
    (Y_LANE, "Y clear"),
    (Y_LANE + 1.0, "Y blocked"),
    (X_LANE, "X clear"),
    (X_LANE + 1.0, "X blocked"),
];

/// Beam signals against time: both receivers, blocked spans shaded, cut midpoints marked, and
/// on each circle of `steps` the angle the tool turned between successive cuts.
///
/// `id` names the plot and its run (e.g. `("calibrate_signals", run_number)`): a new run's
/// plot fits its data, whatever the last one's view was zoomed or panned to.
pub fn beam_signals(
    ui: &mut Ui,
    id: impl std::hash::Hash + std::fmt::Debug,
    samples: &[LiveSample],
    steps: &[StepProgress],
    height: f32,
    training: bool,
) -> PlotResponse<()> {
    let angles = [
        series::cut_angles(samples, 0, steps),
        series::cut_angles(samples, 1, steps),
    ];
    let x_steps = signal_steps(samples, 0, X_LANE);
    let y_steps = signal_steps(samples, 1, Y_LANE);
    let x_cuts = blocked_intervals(samples, 0);
    let y_cuts = blocked_intervals(samples, 1);
    // Labels closer than a label's width would print over each other: the plot spans the
    // samples' time over about the width it is given.
    let span_s = match (samples.first(), samples.last()) {
        (Some(a), Some(b)) => (b.time_s - a.time_s).max(1e-3),
        _ => 1.0,
    };
    let label_gap_s = LABEL_WIDTH_PX * span_s / f64::from(ui.available_width().max(100.0));
    show_fitted(
        ui,
        id,
        |plot| {
            plot.height(height)
                // The newest samples are on the right: the legend stays out of their way.
                .legend(Legend::default().position(egui_plot::Corner::LeftTop))
                .x_axis_label("time (s)")
                .y_axis_label("beam")
                .show_y(false)
                // Both lanes always in view, with or without samples: an empty plot's own range
                // would put the lane labels outside it, over the screen's heading.
                .include_y(Y_LANE - 0.25)
                .include_y(X_LANE + 1.25)
                // Two lanes, X above Y, each clear or blocked: the levels are states, not numbers.
                .y_grid_spacer(|_| {
                    SIGNAL_LANES
                        .iter()
                        .map(|(value, _)| GridMark {
                            value: *value,
                            step_size: 1.0,
                        })
                        .collect()
                })
                .y_axis_formatter(|mark, _| {
                    SIGNAL_LANES
                        .iter()
                        .find(|(value, _)| (value - mark.value).abs() < 1e-9)
                        .map_or_else(String::new, |(_, name)| (*name).to_owned())
                })
        },
        move |plot| {
            // Shading every cut of a long run would cost more than it shows: the last 200.
            for (cuts, color) in [(&x_cuts, X_BEAM_COLOR), (&y_cuts, Y_BEAM_COLOR)] {
                for (t0, t1) in cuts.iter().rev().take(200) {
                    plot.span(Span::new("cut", *t0..=*t1).fill(color.gamma_multiply(0.12)));
                }
            }
            plot.line(
                Line::new("X beam", PlotPoints::from(x_steps))
                    .color(X_BEAM_COLOR)
                    .allow_band(false),
            );
            plot.line(
                Line::new("Y beam", PlotPoints::from(y_steps))
                    .color(Y_BEAM_COLOR)
                    .allow_band(false),
            );
            let mids = |cuts: &[(f64, f64)], y: f64| -> Vec<[f64; 2]> {
                cuts.iter().map(|(a, b)| [(a + b) / 2.0, y]).collect()
            };
            plot.points(
                Points::new("cut midpoints", PlotPoints::from(mids(&x_cuts, 2.6)))
                    .radius(3.0)
                    .color(X_BEAM_COLOR),
            );
            plot.points(
                Points::new("cut midpoints", PlotPoints::from(mids(&y_cuts, 1.1)))
                    .radius(3.0)
                    .color(Y_BEAM_COLOR),
            );
            // The angles between cuts are what the method reads: the last ones of each beam
            // (a whole run's labels would cover each other).
            for (angles, y, color) in [
                (&angles[0], 2.85, X_BEAM_COLOR),
                (&angles[1], 1.35, Y_BEAM_COLOR),
            ] {
                for a in thinned(angles.iter().rev().take(24), label_gap_s, |a| a.time_s) {
                    plot.text(
                        Text::new(
                            "angle",
                            PlotPoint::new(a.time_s, y),
                            format!("{:.0}°", a.degrees),
                        )
                        .color(color),
                    );
                }
            }
            if training {
                // The time between successive cut midpoints is what the timing estimator
                // turns into angles on the circle.
                let gaps = x_cuts.windows(2).rev().take(12).map(|pair| {
                    let (a, b) = ((pair[0].0 + pair[0].1) / 2.0, (pair[1].0 + pair[1].1) / 2.0);
                    ((a + b) / 2.0, b - a)
                });
                // "0.25 s" is wider than an angle.
                for (at, dt) in thinned(gaps, 1.6 * label_gap_s, |g| g.0) {
                    plot.text(Text::new(
                        "Δt",
                        PlotPoint::new(at, 2.8),
                        format!("{dt:.2} s"),
                    ));
                }
            }
        },
    )
}

/// The planned circles as (x, y) points in the sensor frame.
pub fn preview_paths(model: &Model, motions: &[Motion]) -> Vec<Vec<[f64; 2]>> {
    let Some(commissioned) = &model.commissioning.sensor else {
        return Vec::new();
    };
    let sensor_from_base = commissioned.frame.base_from_sensor.inverse();
    motions
        .iter()
        .filter_map(|m| match m {
            Motion::Circle(c) => Some(c),
            Motion::Linear { .. } => None,
        })
        .map(|c| {
            (0..=120)
                .filter_map(|i| c.point_at(f64::from(i) / 120.0 * std::f64::consts::TAU))
                .map(|p| {
                    let q = sensor_from_base * p;
                    [q.x, q.y]
                })
                .collect()
        })
        .collect()
}

/// The beam plane from above: beams, the planned path, the tool point's path on the measuring
/// circles (not the approach: see `circle_paths`), the cut points and the fitted circle
/// centres.
pub fn beam_plane(
    ui: &mut Ui,
    id: &str,
    model: &Model,
    height: f32,
    show_live: bool,
) -> PlotResponse<()> {
    let epsilon = model
        .commissioning
        .sensor
        .as_ref()
        .map_or(std::f64::consts::FRAC_PI_2, |c| c.frame.epsilon_rad);
    let [x_line, y_line] = beam_lines(epsilon, 12.0);
    let preview = preview_paths(model, &model.preview());
    let samples = &model.live.samples;
    let paths = if show_live {
        circle_paths(samples, &model.live.steps, MAX_PATH_POINTS)
    } else {
        Vec::new()
    };
    let cuts = if show_live {
        [edge_points(samples, 0), edge_points(samples, 1)]
    } else {
        [Vec::new(), Vec::new()]
    };
    // Strong text colour: white on the dark theme, black on the light one.
    let centre_color = ui.visuals().strong_text_color();
    let centres = model
        .calibrate
        .last
        .as_ref()
        .map(|f| series::fitted_centres(&f.report))
        .unwrap_or_default();
    show_fitted(
        ui,
        (id, model.live.run_number),
        |plot| {
            plot.height(height)
                .data_aspect(1.0)
                .legend(Legend::default())
                .x_axis_label("sensor x (mm)")
                .y_axis_label("sensor y (mm)")
        },
        move |plot| {
            plot.line(Line::new("X beam", PlotPoints::from(x_line)).color(X_BEAM_COLOR));
            plot.line(Line::new("Y beam", PlotPoints::from(y_line)).color(Y_BEAM_COLOR));
            for circle in preview {
                plot.line(
                    Line::new("planned path", PlotPoints::from(circle))
                        .color(Color32::GRAY)
                        .style(egui_plot::LineStyle::dashed_loose()),
                );
            }
            for path in paths {
                plot.line(
                    Line::new("tool point", PlotPoints::from(path)).color(Color32::DARK_GREEN),
                );
            }
            let [x_cuts, y_cuts] = cuts;
            plot.points(
                Points::new("X cuts", PlotPoints::from(x_cuts))
                    .radius(2.5)
                    .color(X_BEAM_COLOR),
            );
            plot.points(
                Points::new("Y cuts", PlotPoints::from(y_cuts))
                    .radius(2.5)
                    .color(Y_BEAM_COLOR),
            );
            if !centres.is_empty() {
                plot.points(
                    Points::new("fitted centre", PlotPoints::from(centres))
                        .radius(5.0)
                        .shape(egui_plot::MarkerShape::Cross)
                        .color(centre_color),
                );
            }
        },
    )
}

#[cfg(test)]
mod tests {
    use super::thinned;

    /// Labels closer than the gap are dropped, newest first kept, so no two kept labels are
    /// closer than the gap.
    #[test]
    fn thinned_labels_keep_a_gap_between_them() {
        let times = [10.0, 9.99, 9.9, 9.79, 9.5, 9.45, 9.0];
        let kept: Vec<f64> = thinned(times.into_iter(), 0.2, |t| *t).collect();
        assert_eq!(kept, [10.0, 9.79, 9.5, 9.0]);
        for pair in kept.windows(2) {
            assert!(pair[0] - pair[1] >= 0.2);
        }
    }
}
