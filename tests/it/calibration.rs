//! Commissioning and tool calibration end to end on the virtual cell, against its ground
//! truth, and every failure mode the procedures must stop on with a clear reason.
//!
//! Tolerances are a few times the benchmark's targets so that fixed seeds never flake.

use std::sync::OnceLock;

use nalgebra::{Isometry3, Point3, Translation3, Vector3};
use tcfcal::files::results::CalibrationReport;
use tcfcal::files::trace::{ProcedureTrace, TraceFile};
use tcfcal::geometry::{Beam, TcfDeviation};
use tcfcal::procedure::{
    CalibrationKind, CalibrationSettings, MotionGuard, Plan, PlanNext, ProcedureError, Runner,
    drive, run_plan,
};
use tcfcal::robot::{LinkError, LinkState, Motion, MotionId, RobotLink, Sample};
use tcfcal::sim::{Chatter, Scenario, SimLink, ToolFault};
use tcfcal::workflow::job::repeat_study;
use tcfcal::workflow::virtual_cell::{VirtualCell, tool_guard};

/// Commissioned cells, made once per scenario and cloned by each test.
fn cell(scenario: &str) -> VirtualCell {
    static IDEAL: OnceLock<VirtualCell> = OnceLock::new();
    static NOMINAL: OnceLock<VirtualCell> = OnceLock::new();
    let slot = match scenario {
        "ideal" => &IDEAL,
        "ur10e-nominal" => &NOMINAL,
        other => panic!("no shared cell for {other}"),
    };
    slot.get_or_init(|| {
        VirtualCell::commission(
            Scenario::load(scenario).unwrap(),
            11,
            CalibrationSettings::default(),
        )
        .expect("commissioning and reference succeed")
    })
    .clone()
}

const BENT: ToolFault = ToolFault {
    lateral_offset_mm: [2.5, -3.0],
    tilt_deg: 7.0,
    tilt_azimuth_deg: 130.0,
    length_change_mm: -3.5,
};

#[test]
fn commissioning_finds_the_true_sensor_frame() {
    for (scenario, origin_mm, angle_deg) in [("ideal", 0.01, 0.01), ("ur10e-nominal", 0.03, 0.1)] {
        let cell = cell(scenario);
        let truth = cell.link.ground_truth_for_tests_and_training();
        let frame = &cell.commissioning.frame;
        let origin_error =
            (frame.origin() - Point3::from(truth.base_from_sensor.translation.vector)).norm();
        assert!(
            origin_error < origin_mm,
            "{scenario}: origin off by {origin_error} mm"
        );
        let rotation_error = frame
            .base_from_sensor
            .rotation
            .angle_to(&truth.base_from_sensor.rotation)
            .to_degrees();
        assert!(
            rotation_error < angle_deg,
            "{scenario}: axes off by {rotation_error}°"
        );
        assert!((frame.epsilon_rad - truth.epsilon_rad).to_degrees().abs() < angle_deg);
        assert!((frame.skew_mm - truth.skew_mm).abs() < origin_mm);
    }
    // ε = 88° in the nominal cell: square enough only with the oblique correction.
    let nominal = cell("ur10e-nominal");
    assert_eq!(
        nominal.commissioning.perpendicularity.verdict,
        tcfcal::geometry::PerpendicularityVerdict::PassWithCorrection
    );
}

#[test]
fn the_reference_finds_the_true_tool_not_its_taught_tcf() {
    for (scenario, mm, deg) in [("ideal", 0.005, 0.01), ("ur10e-nominal", 0.06, 0.15)] {
        let cell = cell(scenario);
        let truth = cell.link.ground_truth_for_tests_and_training();
        // The technician's taught TCF is off the good tool (0.1 to 0.3 mm across its axis
        // and 0.1 to 0.3° in tilt): a reference that returned its start would fail below.
        let taught = cell.reference_run.0.guess.flange_from_tool;
        let taught_off = TcfDeviation::between(&taught, &truth.flange_from_tool_good);
        assert!(
            taught_off.position_mm >= 0.1 && taught_off.axis_deg >= 0.1,
            "{scenario}: {taught_off:?}"
        );
        let error = TcfDeviation::between(
            &cell.reference.flange_from_tool,
            &truth.flange_from_tool_good,
        );
        assert!(
            error.position_mm < mm && error.axis_deg < deg,
            "{scenario}: reference off by {error:?}"
        );
    }
}

#[test]
fn a_bent_tool_is_recalibrated_to_the_truth_by_both_estimators() {
    // ideal: 3 times the bench's worst (docs/benchmarks.md: pose 0.0009 mm, timing 0.0012 mm
    // over 200 runs); ur10e-nominal: about twice its worst (0.043 mm).
    for (scenario, mm, deg) in [("ideal", 0.003, 0.01), ("ur10e-nominal", 0.08, 0.2)] {
        let mut cell = cell(scenario);
        let reference = cell.reference.flange_from_tool;
        let run = cell.recalibrate(Some(BENT), CalibrationKind::Full, reference);
        let result = run.result.as_ref().expect("the recalibration succeeds");
        for (name, estimate) in [("pose", result.pose_lsq), ("timing", result.timing)] {
            let estimate = estimate.unwrap_or_else(|| panic!("{scenario}: {name} gave no result"));
            let error = TcfDeviation::between(&estimate.flange_from_tool, &run.truth);
            assert!(
                error.position_mm < 2.0 * mm && error.axis_deg < 2.0 * deg,
                "{scenario} {name}: {error:?}"
            );
        }
        let error = run.error().unwrap();
        assert!(
            error.position_mm < mm && error.axis_deg < deg,
            "{scenario}: applied result off by {error:?}"
        );
        // The fault is large: far out of tolerance of the TCF the robot had.
        assert!(!result.within_tolerance);
        assert!(result.deviation.position_mm > 3.0);
        // The fit found the input latency the scenario has (0 ms ideal, 4 ms nominal).
        let latency_ms = result.pose_lsq.unwrap().latency_ms.unwrap();
        let true_ms = cell.link.ground_truth_for_tests_and_training().latency_s * 1e3;
        assert!(
            (latency_ms - true_ms).abs() < 1.0,
            "{scenario}: latency {latency_ms} ms vs {true_ms} ms"
        );
        assert!(result.cycle_time_s > 2.0 && result.cycle_time_s < 12.0);
    }
}

#[test]
fn a_quick_check_confirms_a_good_tcf_and_recalibrates_a_wrong_one() {
    let mut cell = cell("ur10e-nominal");
    let reference = cell.reference.flange_from_tool;
    let good = cell.recalibrate(None, CalibrationKind::Check, reference);
    let good_result = good.result.as_ref().unwrap();
    assert!(
        good_result.within_tolerance,
        "{:?}",
        good_result.change_from_current
    );
    assert!(!good_result.recalibrated_in_check && !good_result.fell_back_to_full);
    // A small fault the check circles still see: recalibrated from the check's data and more.
    let small = ToolFault {
        lateral_offset_mm: [0.4, 0.0],
        ..ToolFault::default()
    };
    let off = cell.recalibrate(Some(small), CalibrationKind::Check, reference);
    let off_result = off.result.as_ref().unwrap();
    assert!(!off_result.within_tolerance);
    assert!(off_result.recalibrated_in_check);
    assert!(off.error().unwrap().position_mm < 0.08);
    // A fault so large the check circles miss the beams: a full recalibration.
    let far = cell.recalibrate(Some(BENT), CalibrationKind::Check, reference);
    let far_result = far.result.as_ref().unwrap();
    assert!(far_result.fell_back_to_full);
    assert!(far.error().unwrap().position_mm < 0.08);
    assert!(good_result.cycle_time_s < far_result.cycle_time_s);
}

#[test]
fn a_repeat_study_reports_the_sample_rms_spread() {
    let mut cell = cell("ur10e-nominal");
    cell.link.set_tool_fault(Some(BENT));
    let plan = cell.plan(CalibrationKind::Full, cell.reference.flange_from_tool);
    let study = repeat_study(&mut cell.link, &plan, 4);
    assert_eq!(study.results.iter().filter(|r| r.is_ok()).count(), 4);
    let tcps: Vec<Vector3<f64>> = study
        .results
        .iter()
        .map(|r| r.as_ref().unwrap().flange_from_tool.translation.vector)
        .collect();
    let mean = tcps.iter().sum::<Vector3<f64>>() / 4.0;
    let independent = (tcps.iter().map(|t| (t - mean).norm_squared()).sum::<f64>() / 3.0).sqrt();
    let repeatability = study.repeatability_mm.unwrap();
    assert!((repeatability - independent).abs() < 1e-12);
    assert!(
        repeatability > 0.0 && repeatability < 0.08,
        "{repeatability}"
    );
}

#[test]
fn analyzing_the_trace_gives_what_the_live_run_gave() {
    let mut cell = cell("ur10e-nominal");
    let run = cell.recalibrate(
        Some(BENT),
        CalibrationKind::Full,
        cell.reference.flange_from_tool,
    );
    let live = CalibrationReport::new(run.result.as_ref().unwrap());
    let dir = std::env::temp_dir().join(format!("tcfcal-trace-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("run.trace.json");
    TraceFile::new(
        "test".into(),
        ProcedureTrace::calibration(&run.plan),
        &run.recording,
    )
    .write(&path)
    .unwrap();
    let trace = TraceFile::read(&path).unwrap();
    let ProcedureTrace::Calibration(inputs) = &trace.procedure else {
        panic!("a calibration trace")
    };
    let recording = trace.recording().unwrap();
    assert_eq!(recording.samples.len(), run.recording.samples.len());
    let PlanNext::Done(offline) = inputs.plan().next(&recording).unwrap() else {
        panic!("the trace holds a finished run")
    };
    let offline = CalibrationReport::new(&offline);
    // The printed figures are the same (metres and rotation vectors round-trip to 1e-13 mm).
    assert_eq!(offline.table(), live.table());
    let a = offline.tcf.position_mm;
    let b = live.tcf.position_mm;
    for k in 0..3 {
        assert!((a[k] - b[k]).abs() < 1e-6, "{} vs {}", a[k], b[k]);
    }
    // A foreign or newer file is refused with a message.
    std::fs::write(
        dir.join("foreign.json"),
        r#"{"format":"something-else","version":1}"#,
    )
    .unwrap();
    let error = TraceFile::read(&dir.join("foreign.json"))
        .unwrap_err()
        .to_string();
    assert!(error.contains("not a tcfcal trace"), "{error}");
    std::fs::write(
        dir.join("newer.json"),
        r#"{"format":"tcfcal-trace","version":99}"#,
    )
    .unwrap();
    let error = TraceFile::read(&dir.join("newer.json"))
        .unwrap_err()
        .to_string();
    assert!(error.contains("version"), "{error}");
}

// ---------------------------------------------------------------- failure modes

/// A link that passes to a virtual cell but misbehaves from a given controller time.
struct Misbehaving {
    inner: SimLink,
    from_s: f64,
    what: Fault,
    done: bool,
}

enum Fault {
    /// No samples for this long, then normal again.
    Gap(f64),
    /// The connection drops.
    Lost,
    /// The robot goes into a protective stop.
    ProtectiveStop,
    /// The robot stops its motion on its own (a program paused on the pendant).
    StopsOnItsOwn,
    /// The controller acknowledges motions and never starts them.
    IgnoresMotions,
    /// The pendant's speed slider at this fraction: motions start and run that much slower.
    SpeedSlider(f64),
    /// As `SpeedSlider`, and the stop request is acknowledged but not carried out.
    DeafToStop(f64),
}

impl RobotLink for Misbehaving {
    fn send(&mut self, motion: Motion) -> Result<MotionId, LinkError> {
        if self.inner.time_s() < self.from_s {
            return self.inner.send(motion);
        }
        match self.what {
            Fault::IgnoresMotions => Ok(MotionId(1_000_000)),
            // The slider scales time: speeds by f, accelerations by f².
            Fault::SpeedSlider(f) | Fault::DeafToStop(f) => self.inner.send(match motion {
                Motion::Linear {
                    to,
                    pivot_in_flange,
                    speed_mm_s,
                    accel_mm_s2,
                } => Motion::Linear {
                    to,
                    pivot_in_flange,
                    speed_mm_s: speed_mm_s * f,
                    accel_mm_s2: accel_mm_s2 * f * f,
                },
                Motion::Circle(mut circle) => {
                    circle.speed_mm_s *= f;
                    circle.accel_mm_s2 *= f * f;
                    Motion::Circle(circle)
                }
            }),
            _ => self.inner.send(motion),
        }
    }
    fn stop(&mut self) -> Result<(), LinkError> {
        if matches!(self.what, Fault::DeafToStop(_)) {
            return Ok(());
        }
        self.inner.stop()
    }
    fn poll(&mut self, out: &mut Vec<Sample>) -> Result<(), LinkError> {
        let start = out.len();
        self.inner.poll(out)?;
        let now = self.inner.time_s();
        if now >= self.from_s && !self.done {
            match self.what {
                Fault::Gap(length) => {
                    let (from, to) = (self.from_s, self.from_s + length);
                    let mut kept = out.split_off(start);
                    kept.retain(|s| s.time_s < from || s.time_s > to);
                    out.extend(kept);
                    if now > to {
                        self.done = true;
                    }
                }
                Fault::Lost => {
                    self.inner.cut_link("the controller stopped answering");
                    self.done = true;
                }
                Fault::ProtectiveStop => {
                    self.inner.trigger_protective_stop();
                    self.done = true;
                }
                Fault::StopsOnItsOwn => {
                    self.inner.stop()?;
                    self.done = true;
                }
                Fault::IgnoresMotions | Fault::SpeedSlider(_) | Fault::DeafToStop(_) => {}
            }
        }
        Ok(())
    }
    fn link_state(&self) -> LinkState {
        self.inner.link_state()
    }
}

fn run_misbehaving(
    what: Fault,
    after_s: f64,
) -> (
    Result<tcfcal::procedure::CalibrationResult, ProcedureError>,
    SimLink,
) {
    let cell = cell("ideal");
    let plan = cell.plan(CalibrationKind::Full, cell.reference.flange_from_tool);
    let from_s = cell.link.time_s() + after_s;
    let mut link = Misbehaving {
        inner: cell.link.clone(),
        from_s,
        what,
        done: false,
    };
    let (result, _) = run_plan(
        plan,
        tool_guard(&cell.commissioning),
        cell.link.wiring(),
        &mut link,
        None,
    );
    (result, link.inner)
}

#[test]
fn gaps_in_the_samples_stop_the_run() {
    let (result, link) = run_misbehaving(Fault::Gap(0.08), 1.5);
    let error = result.unwrap_err();
    assert!(matches!(error, ProcedureError::SampleGap { .. }), "{error}");
    assert!(error.to_string().contains("network cable"));
    // The runner stopped the robot: it is at rest.
    let mut samples = Vec::new();
    let mut link = link;
    link.poll(&mut samples).unwrap();
    assert!(samples.iter().all(|s| !s.motion.moving));
}

#[test]
fn a_lost_link_ends_the_run_with_the_reason() {
    let (result, _) = run_misbehaving(Fault::Lost, 2.0);
    let error = result.unwrap_err();
    assert!(matches!(error, ProcedureError::LinkLost(_)), "{error}");
    assert!(error.to_string().contains("stopped answering"));
}

#[test]
fn a_protective_stop_ends_the_run() {
    let (result, _) = run_misbehaving(Fault::ProtectiveStop, 2.0);
    let error = result.unwrap_err();
    assert!(matches!(error, ProcedureError::SafetyStop(_)), "{error}");
    assert!(error.to_string().contains("teach pendant"));
}

#[test]
fn a_protective_stop_before_the_first_motion_ends_the_run_too() {
    // Whether the runner sees the stop in the samples or the link refuses the first motion,
    // the run ends at once and says so.
    let (result, _) = run_misbehaving(Fault::ProtectiveStop, 0.0);
    let error = result.unwrap_err();
    assert!(
        matches!(
            error,
            ProcedureError::SafetyStop(_) | ProcedureError::Refused { .. }
        ),
        "{error}"
    );
    assert!(error.to_string().contains("teach pendant"), "{error}");
}

#[test]
fn a_robot_that_stops_on_its_own_ends_the_run() {
    let (result, _) = run_misbehaving(Fault::StopsOnItsOwn, 2.0);
    let error = result.unwrap_err();
    assert!(
        matches!(error, ProcedureError::MotionAborted { .. }),
        "{error}"
    );
    assert!(error.to_string().contains("pendant"));
}

#[test]
fn a_controller_that_never_starts_the_motion_ends_the_run_after_the_start_limit() {
    let (result, link) = run_misbehaving(Fault::IgnoresMotions, 1.0);
    let error = result.unwrap_err();
    assert!(
        matches!(error, ProcedureError::MotionNotStarted { .. }),
        "{error}"
    );
    assert!(
        error.to_string().contains("paused on the pendant"),
        "{error}"
    );
    // It waited the start limit and not much longer (samples come every 2 ms).
    let waited = link.time_s() - (cell("ideal").link.time_s() + 1.0);
    let limit = tcfcal::procedure::START_LIMIT_S;
    assert!(
        waited > limit && waited < limit + 1.0,
        "waited {waited:.3} s"
    );
}

#[test]
fn a_robot_at_a_tenth_of_its_speed_ends_the_run_as_not_moving_as_commanded() {
    let (result, link) = run_misbehaving(Fault::SpeedSlider(0.1), 1.0);
    let error = result.unwrap_err();
    assert!(
        matches!(error, ProcedureError::MotionTimeout { .. }),
        "{error}"
    );
    assert!(error.to_string().contains("speed slider"), "{error}");
    // The runner stopped the robot: it is at rest.
    let mut samples = Vec::new();
    let mut link = link;
    link.poll(&mut samples).unwrap();
    assert!(samples.iter().all(|s| !s.motion.moving));
}

#[test]
fn a_robot_that_does_not_stop_when_asked_is_reported_as_not_at_rest() {
    // At 2 % of its speed a motion runs 50 times its plan: still moving well past the 3 s the
    // runner gives the ignored stop (at 10 % a short move ends by itself inside them, and
    // the run then ends, rightly, on the timeout with the robot at rest).
    let (result, _) = run_misbehaving(Fault::DeafToStop(0.02), 1.0);
    let error = result.unwrap_err();
    assert!(matches!(error, ProcedureError::NotAtRest { .. }), "{error}");
    assert!(error.to_string().contains("emergency stop"), "{error}");
}

#[test]
fn a_robot_at_nine_tenths_of_its_speed_still_finishes() {
    // The limits leave room for a slider turned down a little: 90 % is no fault.
    let (result, _) = run_misbehaving(Fault::SpeedSlider(0.9), 0.0);
    assert!(result.is_ok(), "{:?}", result.err());
}

#[test]
fn a_dirty_lens_is_found_before_the_circles() {
    let mut cell = cell("ideal");
    cell.link.set_dirty_lens(Beam::Y, true);
    let run = cell.recalibrate(None, CalibrationKind::Full, cell.reference.flange_from_tool);
    let error = run.result.unwrap_err();
    assert_eq!(error, ProcedureError::BeamBlockedAtRest { beam: Beam::Y });
    assert!(error.to_string().contains("clean the lenses"));
    // Nothing but the approach moved: no circle ran.
    assert!(
        run.recording.steps.iter().all(
            |s| s.step.tag.kind != tcfcal::procedure::StepKind::Circle || s.started_s.is_none()
        )
    );
}

#[test]
fn no_cut_at_all_says_the_tool_is_not_in_the_sensor() {
    let mut cell = cell("ideal");
    // The robot's TCF says the tool is 30 mm longer than it is: the circles pass under it.
    let mut wrong = cell.reference.flange_from_tool;
    wrong.translation.vector.z += 30.0;
    let run = cell.recalibrate(None, CalibrationKind::Full, wrong);
    let error = run.result.unwrap_err();
    assert!(matches!(error, ProcedureError::NoCut { .. }), "{error}");
    assert!(error.to_string().contains("not where expected"));
}

#[test]
fn a_badly_chattering_receiver_never_gives_a_wrong_answer() {
    let mut cell = cell("ideal");
    let chatter = Chatter {
        bounces: 6,
        window_ms: 30.0,
        glitch_rate_hz: 20.0,
        glitch_ms: 12.0,
    };
    cell.link.set_chatter(Beam::X, Some(chatter));
    let run = cell.recalibrate(None, CalibrationKind::Full, cell.reference.flange_from_tool);
    match &run.result {
        Err(error) => {
            let text = error.to_string();
            assert!(
                text.contains("chatter")
                    || text.contains("do not agree")
                    || text.contains("inconsistent")
                    || text.contains("not trustworthy"),
                "{text}"
            );
        }
        Ok(_) => {
            // The clean ideal cell's worst is 0.0009 mm: debounced chatter may cost a little,
            // never a result near the 0.1 mm tolerance.
            let error = run.error().unwrap();
            eprintln!("chattering receiver: {error:?}");
            assert!(
                error.position_mm < 0.02,
                "a result was returned but it is {error:?} off"
            );
        }
    }
}

#[test]
fn a_result_outside_the_uncertainty_bound_is_refused() {
    let mut cell = cell("ur10e-nominal");
    cell.settings.max_position_sigma_mm = 0.0001;
    cell.settings.refine_above_sigma_mm = 1.0;
    let run = cell.recalibrate(
        Some(BENT),
        CalibrationKind::Full,
        cell.reference.flange_from_tool,
    );
    let error = run.result.unwrap_err();
    assert!(matches!(error, ProcedureError::Untrustworthy(_)), "{error}");
    assert!(error.to_string().contains("uncertainty"));
}

#[test]
fn stop_stops_the_robot_at_once() {
    let cell = cell("ideal");
    let plan = cell.plan(CalibrationKind::Full, cell.reference.flange_from_tool);
    let mut link = cell.link.clone();
    let stop = tcfcal::procedure::StopLatch::new();
    let run_stop = stop.start_run();
    let mut runner = Runner::new(plan, tool_guard(&cell.commissioning), link.wiring());
    let started = link.time_s();
    let press_at = started + 1.2;
    let mut pressed_at = None;
    let result = drive(
        &mut runner,
        &mut link,
        Some(&run_stop),
        |runner, samples| {
            if let Some(last) = samples.last()
                && last.time_s >= press_at
                && pressed_at.is_none()
            {
                stop.raise();
                pressed_at = Some(last.time_s);
            }
            let _ = runner;
        },
    );
    assert_eq!(result.unwrap_err(), ProcedureError::StoppedByOperator);
    let recording = runner.recording();
    let pressed = pressed_at.unwrap();
    // The robot is at rest within a braking distance's time, and nothing was sent after.
    let at_rest = recording
        .samples
        .iter()
        .find(|s| s.time_s > pressed && !s.motion.moving)
        .unwrap();
    assert!(
        at_rest.time_s - pressed < 0.2,
        "stopped {} s after Stop",
        at_rest.time_s - pressed
    );
    assert!(recording.steps.iter().all(|s| s.sent_s <= pressed));
}

#[test]
fn the_guard_refuses_motions_outside_the_envelope_before_anything_moves() {
    let cell = cell("ideal");
    let plan = cell.plan(CalibrationKind::Full, cell.reference.flange_from_tool);
    let mut guard = tool_guard(&cell.commissioning);
    guard.radius_mm = 5.0; // the search circle alone is wider
    let mut link = cell.link.clone();
    let (result, recording) = run_plan(plan, guard, link.wiring(), &mut link, None);
    let error = result.unwrap_err();
    assert!(matches!(error, ProcedureError::Guard(_)), "{error}");
    assert!(recording.steps.is_empty(), "nothing was sent");

    // Limits, one by one.
    let guard = MotionGuard::around(
        cell.commissioning.frame.origin(),
        cell.commissioning.frame.z_axis(),
    );
    let here = Isometry3::from_parts(
        Translation3::from(cell.commissioning.frame.origin().coords + Vector3::z() * 200.0),
        cell.reference.flange_from_tool.rotation,
    );
    let fast = Motion::Linear {
        to: here,
        pivot_in_flange: Vector3::zeros(),
        speed_mm_s: 2000.0,
        accel_mm_s2: 100.0,
    };
    assert!(
        guard
            .check(&here, &fast)
            .unwrap_err()
            .to_string()
            .contains("speed")
    );
    let turned = Isometry3::from_parts(
        here.translation,
        nalgebra::UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.8) * here.rotation,
    );
    let turn = Motion::Linear {
        to: turned,
        pivot_in_flange: Vector3::zeros(),
        speed_mm_s: 50.0,
        accel_mm_s2: 100.0,
    };
    assert!(
        guard
            .check(&here, &turn)
            .unwrap_err()
            .to_string()
            .contains("re-orientation")
    );
    let mut below = here;
    below.translation.vector.z -= 190.0;
    let dive = Motion::Linear {
        to: below,
        pivot_in_flange: Vector3::zeros(),
        speed_mm_s: 50.0,
        accel_mm_s2: 100.0,
    };
    assert!(
        guard
            .check(&here, &dive)
            .unwrap_err()
            .to_string()
            .contains("above the sensor")
    );
    let nan = Motion::Linear {
        to: here,
        pivot_in_flange: Vector3::zeros(),
        speed_mm_s: f64::NAN,
        accel_mm_s2: 100.0,
    };
    assert!(guard.check(&here, &nan).is_err());
}

#[test]
fn capture_on_the_edge_while_jogging_across_a_beam() {
    use tcfcal::procedure::EdgeCapture;
    use tcfcal::sim::Mounted;
    // The technician jogs the vertical pin across the X beam by hand (a slow straight move).
    let mut link = SimLink::from_scenario("ur10e-nominal", 2).unwrap();
    link.mount(Mounted::Pin);
    let truth = link.ground_truth_for_tests_and_training();
    let on_beam = truth.x_beam.point + truth.x_beam.direction.into_inner() * 20.0;
    let across = Vector3::z().cross(&truth.x_beam.direction).normalize();
    let down = nalgebra::UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    let flange = |offset: f64| {
        Isometry3::from_parts(
            Translation3::from(on_beam.coords + across * offset + Vector3::z() * (120.0 - 4.0)),
            down,
        )
    };
    let jog = |to| Motion::Linear {
        to,
        pivot_in_flange: Vector3::zeros(),
        speed_mm_s: 3.0,
        accel_mm_s2: 200.0,
    };
    let mut capture = EdgeCapture::new(Beam::X, link.wiring());
    let fast = Motion::Linear {
        to: flange(-8.0),
        pivot_in_flange: Vector3::zeros(),
        speed_mm_s: 150.0,
        accel_mm_s2: 1000.0,
    };
    link.send(fast).unwrap();
    let mut samples = Vec::new();
    for _ in 0..400 {
        link.poll(&mut samples).unwrap();
    }
    samples.clear();
    link.send(jog(flange(8.0))).unwrap();
    for _ in 0..700 {
        link.poll(&mut samples).unwrap();
    }
    for sample in &samples {
        capture.push(sample);
    }
    let sweep = capture.capture().expect("both edges captured");
    let middle = nalgebra::center(&sweep.blocked, &sweep.clear);
    // The midpoint is over the beam (latency at 3 mm/s shifts it by about 0.012 mm); the
    // captures are a pin and beam diameter apart.
    let across_error = (middle - flange(0.0).translation.vector)
        .coords
        .dot(&across);
    assert!(across_error.abs() < 0.05, "{across_error}");
    let width = (sweep.clear - sweep.blocked).norm();
    assert!(width > 5.0 && width < 8.0, "{width}");
}

#[test]
fn large_sample_batches_lose_nothing() {
    // A loaded machine or a fast link delivers many samples per poll; the runner must
    // process every one of them, whatever it decides in the middle of a batch.
    let mut cell = cell("ur10e-nominal");
    cell.link = cell
        .link
        .clone()
        .with_pacing(tcfcal::sim::Pacing::FastForward { chunk_s: 0.1 })
        .unwrap();
    let run = cell.recalibrate(
        Some(BENT),
        CalibrationKind::Full,
        cell.reference.flange_from_tool,
    );
    let error = run.error().expect("the recalibration succeeds");
    assert!(error.position_mm < 0.08, "{error:?}");
    let times: Vec<f64> = run.recording.samples.iter().map(|s| s.time_s).collect();
    assert!(
        times.windows(2).all(|w| w[1] - w[0] < 0.0021),
        "no sample is missing"
    );
}

/// On a skewed sensor (the beams at 84°, not 90°) the oblique correction is what places the
/// tool right where it crosses the plane away from the origin: the search circle's crossing
/// (a bent tool, about 3 mm out) matches the truth with the correction and is off by the ΔE
/// that docs/method.md section 2 predicts for that point without it (about 0.25 mm). The final
/// result hardly depends on it: the measuring circles are re-centred on the crossing, where
/// ΔE is second order (ΔE of a 0.25 mm offset is 0.03 mm), and the weighted timing estimator
/// leaves the fast search circle out; both runs must give a result near the truth.
#[test]
fn the_oblique_correction_switch_matters_on_a_skewed_sensor() {
    use tcfcal::geometry::{PlanePoint, delta_e_mm};
    let mut scenario = Scenario::load("ur10e-nominal").expect("scenario");
    scenario.sensor.epsilon_deg = 84.0;
    let fault = ToolFault {
        lateral_offset_mm: [3.0, -2.5],
        tilt_deg: 3.0,
        tilt_azimuth_deg: 120.0,
        length_change_mm: -1.5,
    };
    for correction in [true, false] {
        let settings = CalibrationSettings {
            oblique_correction: correction,
            estimator: tcfcal::procedure::Estimator::Timing,
            ..CalibrationSettings::default()
        };
        let mut cell = VirtualCell::commission(scenario.clone(), 7, settings).expect("cell");
        let start = cell.reference.flange_from_tool;
        let run = cell.recalibrate(Some(fault), CalibrationKind::Full, start);
        assert_eq!(run.plan.settings.oblique_correction, correction);
        let result = run.result.as_ref().expect("a result, not a refusal");
        let error = run.error().unwrap();
        assert!(
            error.position_mm < 0.06,
            "correction {correction}: {error:?}"
        );
        // The true crossing of the tool axis with the beam plane, the flange at the search
        // circle's centre, in the true sensor frame's coordinates.
        let truth = cell.link.ground_truth_for_tests_and_training();
        let search = run
            .recording
            .steps
            .iter()
            .find(|s| s.step.tag.kind == tcfcal::procedure::StepKind::Circle)
            .expect("a search circle");
        let Motion::Circle(motion) = search.step.motion else {
            panic!("a circle")
        };
        let flange = Isometry3::from_parts(
            Translation3::from(motion.centre.coords),
            run.plan.circle_orientation(),
        );
        let sensor_from_tool = truth.base_from_sensor.inverse() * flange * run.truth;
        let tip = sensor_from_tool * Point3::origin();
        let axis = sensor_from_tool * Vector3::z();
        let along = -tip.z / axis.z;
        let true_crossing = PlanePoint {
            x_mm: tip.x + along * axis.x,
            y_mm: tip.y + along * axis.y,
        };
        let measured = result.circles[0]
            .crossing
            .clone()
            .expect("the search circle read");
        let predicted = if correction {
            0.0
        } else {
            delta_e_mm(true_crossing, truth.epsilon_rad)
        };
        eprintln!(
            "correction {correction}: x off by {:.4}, y by {:.4}, ΔE {predicted:.4}",
            measured.x_mm - true_crossing.x_mm,
            measured.y_mm - true_crossing.y_mm
        );
        // The search circle runs at 120 mm/s: its reading is good to a few hundredths.
        assert!(
            (measured.x_mm - true_crossing.x_mm - predicted).abs() < 0.1
                && (measured.y_mm - true_crossing.y_mm).abs() < 0.1,
            "correction {correction}: measured {measured:?}, truth {true_crossing:?}, ΔE \
             {predicted:.3} mm"
        );
        if !correction {
            // Twice the reading's allowance: the two cases cannot be mistaken for each other.
            assert!(predicted.abs() > 0.2, "the case must show ΔE: {predicted}");
        }
    }
}

/// Every limit of the motion guard, probed just inside and just outside: inside passes,
/// outside is refused with that limit (the variant and its figures, not the message).
#[test]
fn each_guard_limit_holds_on_both_sides_of_its_threshold() {
    use tcfcal::geometry::Direction;
    use tcfcal::procedure::GuardRefusal;
    use tcfcal::robot::CircleMotion;
    let centre = Point3::new(500.0, -200.0, 150.0);
    let guard = MotionGuard::around(centre, Vector3::z_axis());
    let down = nalgebra::UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    let at = |x: f64, z: f64| {
        Isometry3::from_parts(
            Translation3::from(centre.coords + Vector3::new(x, 0.0, z)),
            down,
        )
    };
    let here = at(0.0, 100.0);
    let linear = |to: Isometry3<f64>, speed: f64, accel: f64| Motion::Linear {
        to,
        pivot_in_flange: Vector3::zeros(),
        speed_mm_s: speed,
        accel_mm_s2: accel,
    };
    let limit_of = |result: Result<(), GuardRefusal>| match result {
        Err(GuardRefusal::Limit { limit, .. }) => Some(limit),
        _ => None,
    };
    let is_envelope =
        |result: Result<(), GuardRefusal>| matches!(result, Err(GuardRefusal::Envelope { .. }));
    let (below, above) = (0.99, 1.01);
    // Speed and acceleration of a straight move.
    let speed = guard.max_speed_mm_s;
    assert_eq!(
        guard.check(&here, &linear(here, below * speed, 100.0)),
        Ok(())
    );
    assert_eq!(
        limit_of(guard.check(&here, &linear(here, above * speed, 100.0))),
        Some(speed)
    );
    let accel = guard.max_accel_mm_s2;
    assert_eq!(
        guard.check(&here, &linear(here, 50.0, below * accel)),
        Ok(())
    );
    assert_eq!(
        limit_of(guard.check(&here, &linear(here, 50.0, above * accel))),
        Some(accel)
    );
    // Re-orientation in one step.
    let max_turn = guard.max_reorientation_deg.to_radians();
    let turned = |angle: f64| {
        Isometry3::from_parts(
            here.translation,
            nalgebra::UnitQuaternion::from_axis_angle(&Vector3::y_axis(), angle) * here.rotation,
        )
    };
    assert_eq!(
        guard.check(&here, &linear(turned(below * max_turn), 50.0, 100.0)),
        Ok(())
    );
    assert_eq!(
        limit_of(guard.check(&here, &linear(turned(above * max_turn), 50.0, 100.0))),
        Some(guard.max_reorientation_deg)
    );
    // The envelope: radius, lowest and highest flange height.
    let r = guard.radius_mm;
    assert_eq!(
        guard.check(&here, &linear(at(r - 0.5, 100.0), 50.0, 100.0)),
        Ok(())
    );
    assert!(is_envelope(
        guard.check(&here, &linear(at(r + 0.5, 100.0), 50.0, 100.0))
    ));
    let (low, high) = (guard.min_height_mm, guard.max_height_mm);
    assert_eq!(
        guard.check(&here, &linear(at(0.0, low + 0.5), 50.0, 100.0)),
        Ok(())
    );
    assert!(is_envelope(
        guard.check(&here, &linear(at(0.0, low - 0.5), 50.0, 100.0))
    ));
    assert_eq!(
        guard.check(&here, &linear(at(0.0, high - 0.5), 50.0, 100.0)),
        Ok(())
    );
    assert!(is_envelope(
        guard.check(&here, &linear(at(0.0, high + 0.5), 50.0, 100.0))
    ));
    // Circles: radius, turns, speed, tangential and centripetal acceleration.
    let circle = |radius: f64, turns: f64, speed: f64, accel: f64| {
        Motion::Circle(CircleMotion {
            centre: here * Point3::origin(),
            normal: Vector3::z_axis(),
            zero_direction: Vector3::x_axis(),
            radius_mm: radius,
            start_angle_rad: 0.0,
            turns,
            direction: Direction::Ccw,
            speed_mm_s: speed,
            accel_mm_s2: accel,
            pivot_in_flange: Vector3::zeros(),
        })
    };
    let start = at(guard.max_circle_radius_mm, 100.0);
    let big = guard.max_circle_radius_mm;
    assert_eq!(
        guard.check(&start, &circle(below * big, 2.0, 30.0, 1000.0)),
        Ok(())
    );
    assert_eq!(
        limit_of(guard.check(&start, &circle(above * big, 2.0, 30.0, 1000.0))),
        Some(big)
    );
    let turns = guard.max_circle_turns;
    assert_eq!(
        guard.check(&start, &circle(3.0, below * turns, 30.0, 1000.0)),
        Ok(())
    );
    assert_eq!(
        limit_of(guard.check(&start, &circle(3.0, above * turns, 30.0, 1000.0))),
        Some(turns)
    );
    assert_eq!(
        guard.check(&start, &circle(24.0, 2.0, below * speed, 1000.0)),
        Ok(())
    );
    assert_eq!(
        limit_of(guard.check(&start, &circle(24.0, 2.0, above * speed, 1000.0))),
        Some(speed)
    );
    assert_eq!(
        guard.check(&start, &circle(20.0, 2.0, 30.0, below * accel)),
        Ok(())
    );
    assert_eq!(
        limit_of(guard.check(&start, &circle(20.0, 2.0, 30.0, above * accel))),
        Some(accel)
    );
    // v²/R against the acceleration limit: the radius at which 120 mm/s reaches it.
    let tight = 120.0f64.powi(2) / accel;
    assert_eq!(
        guard.check(&start, &circle(above * tight, 2.0, 120.0, 1000.0)),
        Ok(())
    );
    match guard.check(&start, &circle(below * tight, 2.0, 120.0, 1000.0)) {
        Err(GuardRefusal::Limit { value, limit, .. }) => {
            assert_eq!(limit, accel);
            assert!((value - 120.0f64.powi(2) / (below * tight)).abs() < 1e-9);
        }
        other => panic!("a too tight circle passed: {other:?}"),
    }
}

/// A sweep across a beam whose input never changes points to the wiring or the polarity: the
/// technician's wiring names an input nothing is wired to.
#[test]
fn a_beam_that_never_changes_points_to_the_wiring_or_the_polarity() {
    use tcfcal::procedure::ProcedureError;
    use tcfcal::sim::{Mounted, technician};
    use tcfcal::workflow::job;
    let scenario = Scenario::load("ideal").expect("scenario");
    let mut link = SimLink::new(&scenario, 5).expect("link");
    let truth_wiring = link.wiring();
    let mut wiring = truth_wiring;
    wiring.y_beam_input = (0..16)
        .find(|i| *i != truth_wiring.x_beam_input && *i != truth_wiring.y_beam_input)
        .expect("a free input");
    link.mount(Mounted::Pin);
    let pin = technician::pin_geometry(&scenario);
    let stations = technician::Technician::new(5)
        .jog_stations(&link.ground_truth_for_tests_and_training(), &pin);
    let request = job::Commissioning::at_stations(stations, pin, wiring);
    let run = job::unrecorded(&mut link, "", |job| job.commission(&request));
    let error = run.result.expect_err("nothing on that input");
    let text = error.to_string();
    match &error {
        job::JobError::Procedure(ProcedureError::BeamNeverChanged { beam, input, .. }) => {
            assert_eq!(*beam, Beam::Y, "{text}");
            assert_eq!(*input, wiring.y_beam_input, "{text}");
        }
        other => panic!("{other}"),
    }
    assert!(
        text.contains("wiring") && text.contains("polarity"),
        "{text}"
    );
    assert!(!text.starts_with("no cut"), "{text}");
}

#[test]
fn a_tool_left_turned_is_named_before_anything_moves() {
    // Issue 13: a pin left horizontal by the manual jog was reported as "re-orientation
    // 88.5 exceeds the limit 20.0"; the likely cause and the fix come first now.
    let cell = cell("ideal");
    let plan = cell.plan(CalibrationKind::Full, cell.reference.flange_from_tool);
    let mut link = cell.link.clone();
    let mut samples = Vec::new();
    link.poll(&mut samples).unwrap();
    let here = samples.last().expect("a sample").base_from_flange;
    // Turned 88° about the base x axis where it stands, as a manual pin turn leaves it.
    let turn = nalgebra::UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 88f64.to_radians());
    let turned = Isometry3::from_parts(here.translation, turn * here.rotation);
    link.send(Motion::Linear {
        to: turned,
        pivot_in_flange: Vector3::zeros(),
        speed_mm_s: 50.0,
        accel_mm_s2: 500.0,
    })
    .unwrap();
    let mut at_rest = 0;
    for _ in 0..100_000 {
        samples.clear();
        link.poll(&mut samples).unwrap();
        if samples.last().is_some_and(|s| !s.motion.moving) {
            at_rest += 1;
            if at_rest > 10 {
                break;
            }
        } else {
            at_rest = 0;
        }
    }
    let now = samples.last().expect("a sample").base_from_flange;
    assert!((now.rotation.angle_to(&turned.rotation)).to_degrees() < 0.1);

    let (result, recording) = run_plan(
        plan,
        tool_guard(&cell.commissioning),
        cell.link.wiring(),
        &mut link,
        None,
    );
    let error = result.unwrap_err();
    let ProcedureError::TurnedAtStart {
        turn_deg,
        limit_deg,
    } = error
    else {
        panic!("{error}");
    };
    // The run would turn the tool back by about the 88° it was turned (the run's attitude
    // differs from where it stood by the reference's small tilt).
    assert!((turn_deg - 88.0).abs() < 3.0, "{turn_deg}");
    assert!(limit_deg < turn_deg);
    assert!(
        error.to_string().starts_with("the tool is still turned"),
        "{error}"
    );
    assert!(error.to_string().contains("press Pin vertical"), "{error}");
    assert!(recording.steps.is_empty(), "nothing was sent");
}

/// A locating circle (search, first high) ends once each beam has its three cuts after the
/// ramp, read from the recorded inputs here: it stops on its condition, within its stopping
/// time of the later beam's third cut, before the turns it was planned for; the result stays
/// on the truth.
#[test]
fn a_locating_circle_ends_at_the_third_cut_of_each_beam() {
    use tcfcal::procedure::StopWhen;
    let mut cell = cell("ideal");
    let wiring = cell.link.wiring();
    let period_s = cell.link.period_s();
    let run = cell.recalibrate(
        Some(BENT),
        CalibrationKind::Full,
        cell.reference.flange_from_tool,
    );
    let error = run.error().expect("a result");
    assert!(error.position_mm < 0.005, "{error:?}");
    let mut locating = 0;
    for step in &run.recording.steps {
        let Some(StopWhen::CutsEach { cuts, after_ms }) = step.step.stop_when else {
            continue;
        };
        locating += 1;
        assert!(step.stopped_on_condition, "{}", step.step.purpose);
        let (start, over) = step.window().expect("ran");
        let from = start + f64::from(after_ms) / 1e3;
        // Completed cuts (blocked, then clear) that began after the ramp, per beam: the
        // instant of each beam's `cuts`-th cut end.
        let mut third_end = [None; 2];
        for beam in Beam::BOTH {
            let mut count = 0;
            let mut began: Option<f64> = None;
            let mut was = None;
            for s in run
                .recording
                .samples
                .iter()
                .filter(|s| s.time_s >= start && s.time_s <= over)
            {
                let blocked = wiring.is_blocked(s.inputs, beam);
                match (was, blocked) {
                    (Some(false), true) => began = Some(s.time_s),
                    (Some(true), false) => {
                        if began.is_some_and(|b| b >= from) {
                            count += 1;
                            if count == cuts {
                                third_end[beam.index()] = Some(s.time_s);
                            }
                        }
                        began = None;
                    }
                    _ => {}
                }
                was = Some(blocked);
            }
        }
        let last_cut = third_end
            .iter()
            .map(|t| t.unwrap_or_else(|| panic!("{}: fewer than {cuts} cuts", step.step.purpose)))
            .fold(f64::NEG_INFINITY, f64::max);
        let Motion::Circle(circle) = &step.step.motion else {
            panic!("a locating step that is no circle");
        };
        // The trapezoid the circle was planned as: its whole length at speed, plus one ramp.
        let length_mm = circle.turns * std::f64::consts::TAU * circle.radius_mm;
        let planned_s = length_mm / circle.speed_mm_s + circle.speed_mm_s / circle.accel_mm_s2;
        // The stop decelerates from the circle's speed (135 mm/s at 2500 mm/s²: 0.05 s), so
        // the motion is over shortly after the cut, before the planned turns were done.
        assert!(
            over - last_cut < 0.1 && over - start < planned_s,
            "{}: third cut at {last_cut:.3} s, over at {over:.3} s, planned {planned_s:.2} s from {start:.3} s (period {period_s})",
            step.step.purpose
        );
    }
    assert!(locating >= 2, "the search and the first high circle");
}

/// A quick check trusts the tip it checks: the height search starts just above where the
/// beams detect it and goes down slowly, with no fast raise. A tool longer than its TCF says
/// (1.5 mm) has the beams blocked there: the search raises the tip out first, and the check
/// still ends on the truth.
#[test]
fn a_check_starts_its_height_search_above_the_tip_and_raises_a_longer_tool_first() {
    use tcfcal::procedure::StepKind;
    let mut cell = cell("ideal");
    let reference = cell.reference.flange_from_tool;
    let good = cell.recalibrate(None, CalibrationKind::Check, reference);
    let error = good.error().expect("a result");
    assert!(error.position_mm < 0.005, "{error:?}");
    assert_eq!(
        good.recording.steps_of(StepKind::HeightSearchFast).count(),
        0,
        "the good tool's check raised its tip"
    );
    assert!(good.recording.steps_of(StepKind::HeightSearchDown).count() > 0);

    let longer = ToolFault {
        lateral_offset_mm: [0.0, 0.0],
        tilt_deg: 0.0,
        tilt_azimuth_deg: 0.0,
        length_change_mm: 1.5,
    };
    let run = cell.recalibrate(Some(longer), CalibrationKind::Check, reference);
    let error = run.error().expect("a result");
    assert!(error.position_mm < 0.005, "{error:?}");
    assert!(
        run.recording.steps_of(StepKind::HeightSearchFast).count() > 0,
        "the longer tool was not raised out of the beams first"
    );
}
