//! From a recording to tool frames: the cuts of each circle, the timing estimator (edge arcs
//! per circle, the axis from two heights), the pose least squares over all edges, and the tip
//! from the height search. Pure: the same recording gives the same numbers, live or offline.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

use crate::geometry::{
    Beam, BeamDistances, BeamEdge, CircleAtHeight, CircleCuts, CircleReading, Cut, PhaseReference,
    PoseFit, PoseFitSettings, PoseFitStart, SensorFrame, ToolAxis, cut_midpoint_reading,
    edge_arc_distance_sigma, edge_arc_reading, fit_pose_edges, tool_axis_from_two_circles,
    tool_tip,
};
use crate::procedure::{ProcedureError, RecordedStep, Recording, StepKind, StopWhen};
use crate::robot::{CircleMotion, Motion};
use crate::signal::{self, Edge, EdgeKind, SensorWiring};

/// Edges closer than this are one bouncing switch or a glitch, s: longer than a chattering
/// receiver's bursts and than one CB3 sample period, far shorter than any real cut.
pub const DEBOUNCE_S: f64 = 0.0085;

/// The error of a reported flange position assumed in the weights, mm (UR's repeatability
/// is ±0.03 to ±0.05 mm; the path noise seen over a cut is smaller).
pub const POSE_NOISE_FLOOR_MM: f64 = 0.015;

/// The scatter of an input's latency assumed in the weights, s (receivers and input filters
/// vary by a fraction of a millisecond from edge to edge).
pub const EDGE_JITTER_S: f64 = 0.0005;

/// A circle whose expected distance error is more than this many times that of the best
/// circle at its height drops out of the timing estimator (too fast, or too few cuts): its
/// weight would be under a ninth anyway, and a fast circle's path errs in ways the weight
/// does not model.
pub const MAX_SIGMA_RATIO: f64 = 3.0;

/// The expected error of one edge's touching condition, mm: the edge instant known to a
/// sample period (uniform) and the input's latency scatter, times the speed, with the
/// reported pose's noise. The weights of both estimators.
pub fn edge_sigma_mm(speed_mm_s: f64, sample_period_s: f64) -> f64 {
    let timing_mm = speed_mm_s * (sample_period_s / 12f64.sqrt()).hypot(EDGE_JITTER_S);
    timing_mm.hypot(POSE_NOISE_FLOOR_MM)
}

/// The expected error of a tip height from `passes` slow down-and-up passes of the height search
/// at `speed_mm_s`, mm (one σ). Each beam's detection is the middle of its blocked edge going
/// down and its clear edge going up; each edge errs by the timing ([`edge_sigma_mm`]'s terms at
/// the search speed) and by the reported pose's noise along the tool. The two beams switch a
/// few milliseconds apart, well within the noise's correlation time, so they share its pose
/// part and average only their timing; the down and up edges, some 20 ms and more apart, and
/// the passes bring noise of their own.
pub fn height_search_sigma_mm(speed_mm_s: f64, sample_period_s: f64, passes: u16) -> f64 {
    let timing_mm = speed_mm_s * (sample_period_s / 12f64.sqrt()).hypot(EDGE_JITTER_S);
    let per_pass = POSE_NOISE_FLOOR_MM.powi(2) / 2.0 + timing_mm.powi(2) / 4.0;
    (per_pass / f64::from(passes.max(1))).sqrt()
}

/// What one recorded circle gave.
#[derive(Debug, Clone)]
pub struct CircleData {
    pub role: u16,
    pub motion: CircleMotion,
    pub base_from_flange_at_centre: Isometry3<f64>,
    /// Height of the flange centre above the beam plane, sensor z, mm.
    pub flange_height_mm: f64,
    /// The motion's time window, s.
    pub window_s: (f64, f64),
    /// Debounced edges of both beams over the whole motion.
    pub edges: [Vec<Edge>; 2],
    /// Cuts at constant speed, per beam.
    pub cuts: [Vec<Cut>; 2],
    /// Bursts of chatter seen, per beam.
    pub chatter_bursts: [usize; 2],
    /// The timing estimator's reading, or why there is none.
    pub reading: Result<CircleReading, crate::geometry::GeometryError>,
    /// The expected error of the reading's distance to each beam (X, Y), mm: its weight.
    pub distance_sigma_mm: [f64; 2],
    /// The paper's cut-midpoint reading of the same cuts (the benchmark's baseline).
    pub midpoint_reading: Result<CircleReading, crate::geometry::GeometryError>,
}

/// Edge instant estimate: the switch happened between the last sample in the old state and
/// the first in the new one; the middle is unbiased (latency is fitted or cancels).
pub fn edge_time_s(edge: &Edge) -> f64 {
    0.5 * (edge.last_before_s + edge.time_s)
}

/// Blocked-then-clear pairs of alternating edges, timed by [`edge_time_s`]; a leading clear
/// and a trailing blocked edge are no cuts.
pub fn cuts_of(edges: &[Edge]) -> Vec<Cut> {
    let mut out = Vec::new();
    let mut blocked_at = None;
    for edge in edges {
        match edge.kind {
            EdgeKind::Blocked => blocked_at = Some(edge_time_s(edge)),
            EdgeKind::Clear => {
                if let Some(blocked_s) = blocked_at.take() {
                    out.push(Cut {
                        blocked_s,
                        clear_s: edge_time_s(edge),
                    });
                }
            }
        }
    }
    out
}

/// Collects and reads one finished circle step.
pub fn circle_data(
    recording: &Recording,
    step: &RecordedStep,
    wiring: SensorWiring,
    frame: &SensorFrame,
    rotation: &UnitQuaternion<f64>,
) -> Option<CircleData> {
    let Motion::Circle(motion) = step.step.motion else {
        return None;
    };
    let window_s = step.window()?;
    let ramp_s = motion.speed_mm_s / motion.accel_mm_s2;
    // A sample period of margin against the edge quantisation.
    let constant_s = (window_s.0 + ramp_s + 0.004, window_s.1 - ramp_s - 0.004);
    let base_from_flange_at_centre =
        Isometry3::from_parts(Translation3::from(motion.centre.coords), *rotation);
    let flange_height_mm = (frame.base_from_sensor.inverse() * motion.centre).z;
    let mut edges: [Vec<Edge>; 2] = Default::default();
    let mut cuts: [Vec<Cut>; 2] = Default::default();
    let mut chatter_bursts = [0; 2];
    for beam in Beam::BOTH {
        let raw = recording.edges(wiring, beam, window_s.0, window_s.1);
        let debounced = signal::debounce(&raw, DEBOUNCE_S);
        chatter_bursts[beam.index()] = debounced.chatter.len();
        cuts[beam.index()] = match (step.stopped_on_condition, step.step.stop_when) {
            // Stopped once it had its cuts: those are the first after the ramp, all before
            // the stop was asked for, at constant speed whatever the robot's braking.
            (true, Some(StopWhen::CutsEach { cuts, .. })) => cuts_of(&debounced.edges)
                .into_iter()
                .filter(|cut| cut.blocked_s >= constant_s.0)
                .take(cuts.into())
                .collect(),
            _ => cuts_of(&debounced.edges)
                .into_iter()
                .filter(|cut| cut.blocked_s >= constant_s.0 && cut.clear_s <= constant_s.1)
                .collect(),
        };
        edges[beam.index()] = debounced.edges;
    }
    let ramp_rad = motion.speed_mm_s.powi(2) / (2.0 * motion.accel_mm_s2) / motion.radius_mm;
    let phase = PhaseReference {
        time_s: window_s.0 + ramp_s,
        angle_rad: motion.start_angle_rad + motion.direction.sign() * ramp_rad,
    };
    let circle_cuts = CircleCuts {
        radius_mm: motion.radius_mm,
        direction: motion.direction,
        phase,
        x_beam: cuts[0].clone(),
        y_beam: cuts[1].clone(),
    };
    let reading = edge_arc_reading(&circle_cuts, frame.epsilon_rad);
    let midpoint_reading = cut_midpoint_reading(&circle_cuts, frame.epsilon_rad);
    let period = recording.sample_period_s().unwrap_or(0.002);
    let distance_sigma_mm = match &reading {
        Ok(reading) => edge_arc_distance_sigma(
            reading,
            &circle_cuts,
            edge_sigma_mm(motion.speed_mm_s, period),
        ),
        Err(_) => [f64::INFINITY; 2],
    };
    Some(CircleData {
        role: step.step.tag.index,
        motion,
        base_from_flange_at_centre,
        flange_height_mm,
        window_s,
        edges,
        cuts,
        chatter_bursts,
        reading,
        distance_sigma_mm,
        midpoint_reading,
    })
}

/// All finished circles of a recording.
pub fn all_circles(
    recording: &Recording,
    wiring: SensorWiring,
    frame: &SensorFrame,
    rotation: &UnitQuaternion<f64>,
) -> Vec<CircleData> {
    recording
        .steps_of(StepKind::Circle)
        .filter_map(|step| circle_data(recording, step, wiring, frame, rotation))
        .collect()
}

/// The in-plane positive normal of a beam, sensor coordinates.
fn beam_normal(beam: Beam, epsilon_rad: f64) -> Vector3<f64> {
    match beam {
        Beam::X => Vector3::new(0.0, 1.0, 0.0),
        Beam::Y => Vector3::new(epsilon_rad.sin(), -epsilon_rad.cos(), 0.0),
    }
}

/// The distances a circle measured, moved to another flange centre at the same height.
fn distances_for_centre(
    frame: &SensorFrame,
    circle: &CircleData,
    reading: &CircleReading,
    centre: &Point3<f64>,
) -> BeamDistances {
    let shift = frame.base_from_sensor.inverse() * (centre - circle.motion.centre);
    BeamDistances {
        to_x_beam_mm: reading.x_beam.distance_mm
            + shift.dot(&beam_normal(Beam::X, frame.epsilon_rad)),
        to_y_beam_mm: reading.y_beam.distance_mm
            + shift.dot(&beam_normal(Beam::Y, frame.epsilon_rad)),
    }
}

/// Where the tool crossed the beam plane with the flange at the circle's centre, sensor
/// coordinates (oblique correction applied; the beams' small height difference is ignored
/// here, only the two-height solution uses it).
pub fn measured_crossing(
    frame: &SensorFrame,
    reading: &CircleReading,
) -> Option<crate::geometry::PlanePoint> {
    reading
        .beam_distances()
        .to_plane_point(frame.epsilon_rad)
        .ok()
}

/// The timing estimator's tool axis: circles grouped by height, each beam's distances
/// averaged within a height weighted by their expected errors (a circle far worse than the
/// best at its height left out), the two heights furthest apart solved in closed form.
pub fn timing_axis(
    frame: &SensorFrame,
    circles: &[CircleData],
) -> Result<ToolAxis, ProcedureError> {
    let readings: Vec<_> = circles
        .iter()
        .filter_map(|c| {
            let reading = c.reading.as_ref().ok()?;
            let weight = c.distance_sigma_mm.map(|s| s.powi(-2));
            Some((c, reading, weight))
        })
        .collect();
    axis_from_heights(
        frame,
        &readings,
        Some(MAX_SIGMA_RATIO),
        "the timing estimator's tool axis",
    )
}

/// The paper's timing method as the paper writes it (docs/method.md 3.1, 3.2): the cut-midpoint
/// reading of every circle, the circles of a height averaged with equal weight. Kept as the
/// benchmark's baseline; biased on circles by the tool's width.
pub fn paper_midpoint_axis(
    frame: &SensorFrame,
    circles: &[CircleData],
) -> Result<ToolAxis, ProcedureError> {
    let readings: Vec<_> = circles
        .iter()
        .filter_map(|c| Some((c, c.midpoint_reading.as_ref().ok()?, [1.0; 2])))
        .collect();
    axis_from_heights(
        frame,
        &readings,
        None,
        "the paper's midpoint estimator's tool axis",
    )
}

/// The axis from readings grouped by height, each beam's distance a weighted mean within its
/// height; with `max_sigma_ratio`, a reading whose error (`weight^-1/2`) exceeds that many
/// times the best one's at its height is left out.
fn axis_from_heights(
    frame: &SensorFrame,
    readings: &[(&CircleData, &CircleReading, [f64; 2])],
    max_sigma_ratio: Option<f64>,
    what: &'static str,
) -> Result<ToolAxis, ProcedureError> {
    let Some(low) = readings
        .iter()
        .map(|(c, _, _)| c.flange_height_mm)
        .reduce(f64::max)
    else {
        return Err(ProcedureError::Untrustworthy(
            "no circle could be read".into(),
        ));
    };
    let high = readings
        .iter()
        .map(|(c, _, _)| c.flange_height_mm)
        .fold(f64::INFINITY, f64::min);
    let group = |height: f64| -> Option<CircleAtHeight> {
        let members: Vec<_> = readings
            .iter()
            .filter(|(c, _, w)| {
                (c.flange_height_mm - height).abs() < 0.5 && w.iter().all(|w| *w > 0.0)
            })
            .collect();
        let (first, _, _) = members.first()?;
        let centre = first.motion.centre;
        let mut distances = [0.0; 2];
        for beam in Beam::BOTH {
            let k = beam.index();
            let best = members.iter().map(|(_, _, w)| w[k]).fold(0.0, f64::max);
            let floor = max_sigma_ratio.map_or(0.0, |ratio| best / (ratio * ratio));
            let (mut sum, mut total) = (0.0, 0.0);
            for (circle, reading, weight) in members.iter().filter(|(_, _, w)| w[k] >= floor) {
                let d = distances_for_centre(frame, circle, reading, &centre);
                let value = match beam {
                    Beam::X => d.to_x_beam_mm,
                    Beam::Y => d.to_y_beam_mm,
                };
                sum += weight[k] * value;
                total += weight[k];
            }
            distances[k] = sum / total;
        }
        Some(CircleAtHeight {
            base_from_flange_at_centre: first.base_from_flange_at_centre,
            distances: BeamDistances {
                to_x_beam_mm: distances[0],
                to_y_beam_mm: distances[1],
            },
        })
    };
    let (Some(first), Some(second)) = (group(low), group(high)) else {
        return Err(ProcedureError::Untrustworthy(
            "circles at two heights are needed".into(),
        ));
    };
    tool_axis_from_two_circles(frame, &first, &second).map_err(ProcedureError::geometry(what))
}

/// The pose least squares over every edge of every circle.
pub fn pose_axis(
    frame: &SensorFrame,
    recording: &Recording,
    circles: &[CircleData],
    start: &PoseFitStart,
) -> Result<PoseFit, ProcedureError> {
    let mut edges = Vec::new();
    let mut from = f64::INFINITY;
    let mut to = f64::NEG_INFINITY;
    let period = recording.sample_period_s().unwrap_or(0.002);
    for circle in circles {
        from = from.min(circle.window_s.0);
        to = to.max(circle.window_s.1);
        let sigma_mm = edge_sigma_mm(circle.motion.speed_mm_s, period);
        for beam in Beam::BOTH {
            for edge in &circle.edges[beam.index()] {
                edges.push(BeamEdge {
                    beam,
                    time_s: edge_time_s(edge),
                    sigma_mm,
                });
            }
        }
    }
    let track = recording.pose_track(from - 0.1, to + 0.1);
    fit_pose_edges(frame, &track, &edges, start, &PoseFitSettings::default())
        .map_err(ProcedureError::geometry("the pose least-squares fit"))
}

/// The flange poses at which each beam switched during the slow height search: the middle of
/// the blocked edge going down and the clear edge going up (their latencies cancel), averaged
/// over the passes (a reference makes several).
pub fn detection_poses(
    recording: &Recording,
    wiring: SensorWiring,
) -> Result<[Isometry3<f64>; 2], ProcedureError> {
    let downs: Vec<_> = recording
        .steps_of(StepKind::HeightSearchDown)
        .filter_map(RecordedStep::window)
        .collect();
    let ups: Vec<_> = recording
        .steps_of(StepKind::HeightSearchUp)
        .filter_map(RecordedStep::window)
        .collect();
    if downs.is_empty() || ups.is_empty() {
        return Err(ProcedureError::Untrustworthy(
            "the height search did not run".into(),
        ));
    }
    let mut poses = [Isometry3::identity(); 2];
    for beam in Beam::BOTH {
        let pose_at =
            |window: (f64, f64), kind: EdgeKind| -> Result<Isometry3<f64>, ProcedureError> {
                let edges = signal::debounce(
                    &recording.edges(wiring, beam, window.0, window.1),
                    DEBOUNCE_S,
                )
                .edges;
                let edge =
                    edges
                        .iter()
                        .find(|e| e.kind == kind)
                        .ok_or_else(|| ProcedureError::NoCut {
                            beam,
                            purpose: "the height search".into(),
                        })?;
                let t = edge_time_s(edge);
                recording.pose_track(t - 0.05, t + 0.05).at(t, 0.05).ok_or(
                    ProcedureError::SampleGap {
                        gap_ms: 50.0,
                        at_s: t,
                    },
                )
            };
        let mut sum = Vector3::zeros();
        let mut rotation = None;
        let mut count = 0.0;
        for (down, up) in downs.iter().zip(&ups) {
            let blocked = pose_at(*down, EdgeKind::Blocked)?;
            let clear = pose_at(*up, EdgeKind::Clear)?;
            sum += blocked.translation.vector + clear.translation.vector;
            count += 2.0;
            rotation.get_or_insert(blocked.rotation.slerp(&clear.rotation, 0.5));
        }
        poses[beam.index()] = Isometry3::from_parts(
            Translation3::from(sum / count),
            rotation.unwrap_or_default(),
        );
    }
    Ok(poses)
}

/// The tip on `axis` from the detection poses and each beam's detection height, averaged.
pub fn tip_from_detection(
    frame: &SensorFrame,
    axis: &ToolAxis,
    poses: &[Isometry3<f64>; 2],
    detection_height_mm: [f64; 2],
) -> Result<Point3<f64>, ProcedureError> {
    let mut sum = Vector3::zeros();
    for beam in Beam::BOTH {
        let tip = tool_tip(
            axis,
            frame,
            &poses[beam.index()],
            detection_height_mm[beam.index()],
        )
        .map_err(ProcedureError::geometry("the tool tip"))?;
        sum += tip.coords;
    }
    Ok(Point3::from(sum / 2.0))
}

/// Each beam's detection height for a tip known in the flange frame (reference pin or tool).
pub fn detection_heights(
    frame: &SensorFrame,
    poses: &[Isometry3<f64>; 2],
    tip_in_flange: &Point3<f64>,
) -> [f64; 2] {
    [
        crate::geometry::tip_height(frame, &poses[0], tip_in_flange),
        crate::geometry::tip_height(frame, &poses[1], tip_in_flange),
    ]
}

#[cfg(test)]
mod tests {
    use std::f64::consts::PI;

    use nalgebra::{Point3, Unit, Vector3};

    use super::*;
    use crate::geometry::{BeamPoints, BeamReading, Direction};

    /// A square sensor at the base origin (sensor frame = base frame).
    fn square_frame() -> SensorFrame {
        SensorFrame::from_points(&BeamPoints {
            a: Point3::new(-20.0, 0.0, 0.0),
            b: Point3::new(20.0, 0.0, 0.0),
            c: Point3::new(0.0, -20.0, 0.0),
            d: Point3::new(0.0, 20.0, 0.0),
        })
        .unwrap()
    }

    /// A circle with its flange centre at `(0, 0, height)`, flange z pointing down, whose
    /// reading says the tool crosses the plane at `crossing`, with expected error `sigma`.
    fn circle(height: f64, crossing: (f64, f64), sigma: f64) -> CircleData {
        let rotation = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI);
        let centre = Point3::new(0.0, 0.0, height);
        let reading = CircleReading {
            // Square beams: the distance to the X beam is y, to the Y beam x.
            x_beam: BeamReading {
                distance_mm: crossing.1,
                half_width_mm: Some(1.5),
            },
            y_beam: BeamReading {
                distance_mm: crossing.0,
                half_width_mm: Some(1.5),
            },
            angular_speed_rad_s: 10.0,
            period_spread_percent: 0.0,
        };
        CircleData {
            role: 0,
            motion: CircleMotion {
                centre,
                normal: Vector3::z_axis(),
                zero_direction: Unit::new_normalize(Vector3::x()),
                radius_mm: 3.0,
                start_angle_rad: 0.0,
                turns: 2.0,
                direction: Direction::Ccw,
                speed_mm_s: 30.0,
                accel_mm_s2: 2000.0,
                pivot_in_flange: Vector3::zeros(),
            },
            base_from_flange_at_centre: Isometry3::from_parts(
                Translation3::from(centre.coords),
                rotation,
            ),
            flange_height_mm: height,
            window_s: (0.0, 1.0),
            edges: Default::default(),
            cuts: Default::default(),
            chatter_bursts: [0; 2],
            reading: Ok(reading),
            distance_sigma_mm: [sigma; 2],
            midpoint_reading: Ok(reading),
        }
    }

    /// Where the axis crosses the plane with the flange at `(0, 0, height)`.
    fn crossing_at(axis: &ToolAxis, height: f64) -> (f64, f64) {
        let rotation = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI);
        let flange = Isometry3::from_parts(Translation3::new(0.0, 0.0, height), rotation);
        let point = flange * axis.point_in_flange;
        let direction = flange * axis.direction_in_flange.into_inner();
        let along = -point.z / direction.z;
        (point.x + along * direction.x, point.y + along * direction.y)
    }

    #[test]
    fn the_weighting_prefers_the_slow_circle() {
        let frame = square_frame();
        let (low, high) = (188.0, 163.0);
        let slow = circle(low, (1.0, -0.5), 0.01);
        let far = circle(high, (1.2, -0.4), 0.01);
        let alone = timing_axis(&frame, &[slow.clone(), far.clone()]).unwrap();
        let at_low = crossing_at(&alone, low);
        assert!((at_low.0 - 1.0).abs() < 1e-9 && (at_low.1 + 0.5).abs() < 1e-9);

        // A fast circle at the same height, 0.05 mm off in x, six times as uncertain: it
        // drops out (more than MAX_SIGMA_RATIO worse), where equal weights move x by 0.025.
        let fast = circle(low, (1.05, -0.5), 0.06);
        let circles = [fast.clone(), slow.clone(), far.clone()];
        let weighted = crossing_at(&timing_axis(&frame, &circles).unwrap(), low);
        assert!((weighted.0 - 1.0).abs() < 1e-9, "{weighted:?}");
        let equal = crossing_at(&paper_midpoint_axis(&frame, &circles).unwrap(), low);
        assert!((equal.0 - 1.025).abs() < 1e-9, "{equal:?}");

        // Twice as uncertain: kept, with a quarter of the slow circle's weight, so x moves by
        // 0.05 × (1/4) / (1 + 1/4) = 0.01 mm.
        let fast = circle(low, (1.05, -0.5), 0.02);
        let weighted = crossing_at(&timing_axis(&frame, &[fast, slow, far]).unwrap(), low);
        assert!((weighted.0 - 1.01).abs() < 1e-9, "{weighted:?}");
        assert!((weighted.1 + 0.5).abs() < 1e-9, "{weighted:?}");
    }
}
