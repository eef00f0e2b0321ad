//! Issue 21, "would mislead on site": the manual capture refuses bad passes and asks before a
//! new frame replaces the one in use, every commissioning is recorded, a RE-MOUNT verdict
//! blocks the runs that measure in the frame, nothing replaces a running run's session, and
//! verdicts are judged against the TCF the robot holds. The model with its worker, on the
//! virtual cell.

use crate::NOW;
use std::time::Duration;

use nalgebra::Vector3;
use tcfcal::app::*;
use tcfcal::geometry::{JogPoint, PerpendicularityVerdict};
use tcfcal::history::{EntryKind, Verdict};

use super::{
    act, carry_out, commissioned_with_reference, connected_nominal, jog_by, jog_to, paced_cell,
    settle, turn_pin,
};

/// The nominal cell at fast-forward: 500 Hz, so a commissioning is quick to simulate.
fn nominal_cell() -> CellChoice {
    CellChoice::Virtual {
        scenario: "ur10e-nominal".into(),
        seed: 3,
        speed_factor: None,
    }
}

/// The history rows among `effects`.
fn records(effects: &[Effect]) -> Vec<&Record> {
    effects
        .iter()
        .filter_map(|e| match e {
            Effect::Record(r) => Some(r.as_ref()),
            _ => None,
        })
        .collect()
}

/// Like `act`, and returns the history rows the run's end asked for.
fn act_recording(
    model: &mut Model,
    worker: &Worker,
    intent: Intent,
    limit: Duration,
) -> Vec<Record> {
    let effects = model.on_intent(intent, NOW);
    carry_out(model, worker, effects);
    let limit = crate::hang_guard(limit);
    let start = std::time::Instant::now();
    let mut recorded = Vec::new();
    while model.is_running() {
        assert!(
            start.elapsed() < limit,
            "the run did not end: {:?}",
            model.messages.log
        );
        if let Some(event) = worker.wait(Duration::from_millis(50)) {
            let effects = model.on_event(event, NOW);
            recorded.extend(records(&effects).into_iter().cloned());
        }
    }
    for event in worker.drain() {
        let effects = model.on_event(event, NOW);
        recorded.extend(records(&effects).into_iter().cloned());
    }
    recorded
}

#[test]
fn a_lateral_pass_with_the_pin_not_vertical_is_refused_with_the_limit_the_method_needs() {
    // Issue 21 point 2: a lateral pass with the pin still turned was taken, and A came out
    // 4.7 mm off its beam. Here the pin lies horizontal along the X beam while it is jogged
    // across it at A: the method reads the pin axis's x, y from the flange only with the pin
    // vertical.
    let (mut model, worker, truth) = connected_nominal(6);
    let pin = model.cell.connected.as_ref().expect("connected").pin;
    let effects = model.on_intent(Intent::StartManualCapture, NOW);
    carry_out(&mut model, &worker, effects);
    jog_by(&mut model, &worker, [0.0, 0.0, 0.0]);
    let beam = &truth.x_beam;
    let a = beam.point + beam.direction.into_inner() * -tcfcal::sim::technician::POINT_DISTANCE_MM;
    // High above the sensor, turn the pin along +x; the flange 50 mm before A, so the pin
    // (120 mm) lies over A and clear of the heads 80 mm from the crossing.
    let flange_x = a.x - 50.0;
    let lift = Vector3::z() * (a.z + pin.length_mm + 80.0 - super::flange_now(&model).z);
    jog_by(&mut model, &worker, lift.into());
    turn_pin(&mut model, &worker, PinAttitude::Vertical);
    jog_to(
        &mut model,
        &worker,
        Vector3::new(flange_x, a.y - 8.0, a.z + 200.0),
    );
    turn_pin(&mut model, &worker, PinAttitude::AlongX);
    assert!(model.messages.error.is_none(), "{:?}", model.messages.error);
    // Down to the beam's height beside it, then across and back.
    jog_to(&mut model, &worker, Vector3::new(flange_x, a.y - 8.0, a.z));
    model.on_intent(
        Intent::SelectManualPass {
            point: JogPoint::A,
            pass: ManualPass::Lateral,
        },
        NOW,
    );
    jog_by(&mut model, &worker, [0.0, 16.0, 0.0]);
    jog_by(&mut model, &worker, [0.0, -16.0, 0.0]);
    let crossed = model
        .commissioning
        .jog_edges
        .iter()
        .filter(|e| e.beam == tcfcal::geometry::Beam::X)
        .count();
    assert!(
        crossed >= 4,
        "the pin did not cross the X beam: {crossed} edges"
    );
    let effects = model.on_intent(Intent::CaptureManualPass, NOW);
    assert!(effects.is_empty(), "{effects:?}");
    let why = model.messages.error.clone().expect("the pass is refused");
    // The cause, the figures and the limit derived from the method's budget: 0.015 mm at
    // the pin's 120 mm is 0.0072°.
    let limit_deg = (0.015_f64 / pin.length_mm).asin().to_degrees();
    assert!(why.contains("turned 90.000° from vertical"), "{why}");
    assert!(why.contains(&format!("{limit_deg:.4}°")), "{why}");
    assert!(why.contains("press Pin vertical"), "{why}");
    assert!(model.commissioning.manual.passes(JogPoint::A)[0].is_none());
    model.messages.error = None;

    // With the pin vertical, the same pass is taken and lies on the true beam line.
    jog_by(&mut model, &worker, [0.0, 0.0, pin.length_mm + 40.0]);
    turn_pin(&mut model, &worker, PinAttitude::Vertical);
    let start = Vector3::new(a.x, a.y - 5.0, a.z + pin.length_mm - 3.0);
    jog_to(&mut model, &worker, start + Vector3::z() * 30.0);
    jog_to(&mut model, &worker, start);
    model.on_intent(
        Intent::SelectManualPass {
            point: JogPoint::A,
            pass: ManualPass::Lateral,
        },
        NOW,
    );
    jog_by(&mut model, &worker, [0.0, 10.0, 0.0]);
    jog_by(&mut model, &worker, [0.0, -10.0, 0.0]);
    model.on_intent(Intent::CaptureManualPass, NOW);
    assert!(model.messages.error.is_none(), "{:?}", model.messages.error);
    let lateral = model.commissioning.manual.passes(JogPoint::A)[0].expect("taken");
    let mid = nalgebra::center(&lateral.blocked, &lateral.clear);
    // Seen from above, the pin axis crossed the beam's centre line there.
    let d = beam.direction.into_inner();
    let off = mid - beam.point;
    let across = (off.x * d.y - off.y * d.x).abs() / d.xy().norm();
    assert!(across < 0.05, "{mid:?} is {across:.3} mm off the beam");
}

#[test]
fn a_new_frame_that_differs_asks_keep_or_replace_and_every_commissioning_is_recorded() {
    // Issue 21 point 2: a new frame (ε 97.5° for 88.0°) replaced the one in use and dropped
    // the reference without a question, and the commissioning was not in the history.
    let (mut model, worker) = commissioned_with_reference(nominal_cell());
    let in_use = model.commissioning.sensor.clone().expect("commissioned");

    // The same sensor again, untouched: the frame agrees within its uncertainty; the
    // reference measured in it stays, and the commissioning is recorded.
    let rows = act_recording(
        &mut model,
        &worker,
        Intent::StartCommissioning,
        Duration::from_secs(60),
    );
    assert!(model.frame_change.is_none(), "asked for the same sensor");
    assert!(
        model.calibrate.reference.is_some(),
        "the reference was dropped"
    );
    let [row] = rows.as_slice() else {
        panic!("{} rows", rows.len())
    };
    assert_eq!(row.entry.kind, EntryKind::Commissioning);
    assert!(
        row.entry.note.contains("automatic sweep"),
        "{}",
        row.entry.note
    );

    // The Y beam turned by 1.5°: the new frame asks before it replaces the one in use.
    let effects = model.on_intent(Intent::SetBeamTurn(1.5), NOW);
    carry_out(&mut model, &worker, effects);
    let rows = act_recording(
        &mut model,
        &worker,
        Intent::StartCommissioning,
        Duration::from_secs(60),
    );
    assert!(rows.is_empty(), "recorded before the answer: {rows:?}");
    let change = model.frame_change.clone().unwrap_or_else(|| {
        panic!(
            "asks keep or replace; error {:?}, log {:?}",
            model.messages.error,
            model.messages.log.iter().rev().take(6).collect::<Vec<_>>()
        )
    });
    assert!(change.difference.beyond_uncertainty());
    assert!(
        (change.difference.epsilon_deg - 1.5).abs() < 0.2,
        "{:?}",
        change.difference
    );
    // The frame in use is still the one in use.
    assert!(
        (model
            .commissioning
            .sensor
            .as_ref()
            .expect("kept")
            .frame
            .epsilon_rad
            - in_use.frame.epsilon_rad)
            .abs()
            < 1e-3
    );
    assert!(
        model.calibrate.reference.is_some(),
        "dropped before the answer"
    );
    // Nothing starts while the question stands.
    assert!(model.on_intent(Intent::StartCalibration, NOW).is_empty());
    assert!(
        model
            .messages
            .error
            .as_deref()
            .unwrap_or("")
            .contains("keep the sensor frame in use or replace it")
    );

    // Keep: the frame in use and its reference stay; the new commissioning is recorded as
    // not used.
    let effects = model.on_intent(Intent::AnswerFrameChange(FrameChoice::KeepInUse), NOW);
    let [row] = records(&effects)[..] else {
        panic!("{effects:?}")
    };
    assert!(row.entry.note.contains("not used"), "{}", row.entry.note);
    assert!(model.frame_change.is_none());
    assert!(model.calibrate.reference.is_some());
    assert!(
        (model
            .commissioning
            .sensor
            .as_ref()
            .expect("kept")
            .frame
            .epsilon_rad
            - in_use.frame.epsilon_rad)
            .abs()
            < 1e-3
    );

    // Replace: the new frame is used, the reference measured in the old one dropped.
    act(
        &mut model,
        &worker,
        Intent::StartCommissioning,
        Duration::from_secs(60),
    );
    let new = model.frame_change.clone().expect("asks again").new;
    let effects = model.on_intent(Intent::AnswerFrameChange(FrameChoice::Replace), NOW);
    let [row] = records(&effects)[..] else {
        panic!("{effects:?}")
    };
    assert!(
        row.entry.note.contains("replaced the frame in use"),
        "{}",
        row.entry.note
    );
    assert_eq!(
        model.commissioning.sensor.as_ref().map(|c| c.frame),
        Some(new.frame)
    );
    assert!(model.calibrate.reference.is_none());
}

#[test]
fn a_remount_verdict_blocks_the_runs_until_commissioned_again_or_overridden() {
    // Issue 21 point 3: after RE-MOUNT the reference calibration ran, was refused as "the
    // sensor was probably knocked or moved", and screen 3 was marked done.
    let mut model = Model::new();
    let worker = Worker::spawn(|| {});
    model.on_intent(Intent::ChooseCell(nominal_cell()), NOW);
    act(
        &mut model,
        &worker,
        Intent::Connect,
        Duration::from_secs(10),
    );
    // The Y beam turned 6° (88° → 94°): |ε − 90°| beyond the 3° the correction allows.
    let effects = model.on_intent(Intent::SetBeamTurn(6.0), NOW);
    carry_out(&mut model, &worker, effects);
    act(
        &mut model,
        &worker,
        Intent::StartCommissioning,
        Duration::from_secs(60),
    );
    let verdict = model
        .commissioning
        .sensor
        .as_ref()
        .map(|c| c.perpendicularity.verdict);
    assert_eq!(verdict, Some(PerpendicularityVerdict::Remount));
    assert!(!model.screen_done(Screen::Perpendicularity));
    assert!(
        model.next_step().contains("Re-mount"),
        "{}",
        model.next_step()
    );

    // The reference waits, and says the real cause.
    assert!(model.on_intent(Intent::StartReference, NOW).is_empty());
    let why = model.messages.error.clone().expect("refused");
    assert!(why.contains("RE-MOUNT"), "{why}");
    assert!(why.contains("more than 3.0° from square"), "{why}");
    assert!(!why.contains("knocked"), "{why}");
    assert!(!model.is_running());

    // An explicit override lets the runs go, and is recorded with what it overrides.
    let effects = model.on_intent(Intent::OverrideRemount, NOW);
    let [row] = records(&effects)[..] else {
        panic!("{effects:?}")
    };
    assert_eq!(row.entry.kind, EntryKind::Commissioning);
    assert_eq!(row.entry.verdict, Verdict::Outside);
    assert!(row.entry.note.contains("overridden"), "{}", row.entry.note);
    assert!(model.screen_done(Screen::Perpendicularity));
    let rows = act_recording(
        &mut model,
        &worker,
        Intent::StartReference,
        Duration::from_secs(60),
    );
    assert!(
        model.calibrate.reference.is_some(),
        "{:?}",
        model.messages.error
    );
    assert!(
        rows.iter().any(|r| r.entry.kind == EntryKind::Reference
            && r.entry.note.contains("RE-MOUNT verdict was overridden")),
        "{rows:?}"
    );

    // The session keeps the override.
    let file = model.session_file();
    let mut reopened = Model::new();
    reopened.apply_session(&file, "test").expect("opens");
    assert!(reopened.remount_blocks().is_none());
}

#[test]
fn nothing_replaces_what_a_running_run_belongs_to() {
    // Issue 21 point 4: a session opened during a run left the robot moving under screens
    // that said "Connect to a cell first".
    let mut model = Model::new();
    let worker = Worker::spawn(|| {});
    model.on_intent(Intent::ChooseCell(paced_cell()), NOW);
    act(
        &mut model,
        &worker,
        Intent::Connect,
        Duration::from_secs(10),
    );
    let effects = model.on_intent(Intent::StartCommissioning, NOW);
    carry_out(&mut model, &worker, effects);
    assert!(model.is_running());

    let effects = model.on_intent(Intent::OpenSession, NOW);
    assert!(effects.is_empty(), "a dialog was asked for: {effects:?}");
    let why = model.messages.error.clone().expect("refused");
    assert!(
        why.contains("sensor commissioning is running") && why.contains("STOP"),
        "{why}"
    );
    // A dialog answered after the run started opens nothing either.
    let other = Model::new().session_file();
    let effects = model.on_shell_event(
        ShellEvent::SessionRead {
            file: Box::new(other),
            source: "other.tcfcal.json".into(),
            autosave: false,
        },
        NOW,
    );
    assert!(effects.is_empty());
    assert!(
        model.cell.connected.is_some(),
        "the cell the run moves was forgotten"
    );
    assert!(model.is_running());
    assert!(
        model
            .messages
            .error
            .as_deref()
            .unwrap_or("")
            .contains("other.tcfcal.json was not opened"),
        "{:?}",
        model.messages.error
    );
    // The names the run is recorded under stay.
    let mut renamed = model.cell.identifiers.clone();
    renamed.tool = "another tool".into();
    model.on_intent(Intent::SetIdentifiers(renamed), NOW);
    assert_eq!(model.cell.identifiers.tool, "");

    let effects = model.on_intent(Intent::Stop, NOW);
    carry_out(&mut model, &worker, effects);
    settle(&mut model, &worker, Duration::from_secs(30));
    // Once stopped, a session opens.
    assert_eq!(
        model.on_intent(Intent::OpenSession, NOW),
        vec![Effect::OpenSessionDialog]
    );
}

#[test]
fn verdicts_judge_the_tcf_the_robot_holds_not_one_only_accepted() {
    // Issue 21 point 1: after Apply, the tool bent further; only Accept was pressed; the next
    // check said "Within tolerance: the robot's TCF is good" though the robot still held a
    // TCF 1.5 mm off.
    use tcfcal::geometry::TcfDeviation;
    use tcfcal::sim::ToolFault;
    let (mut model, worker) = commissioned_with_reference(nominal_cell());
    let bent = ToolFault {
        lateral_offset_mm: [1.0, -0.5],
        tilt_deg: 1.0,
        tilt_azimuth_deg: 20.0,
        length_change_mm: -0.5,
    };
    model.on_intent(Intent::SetToolFault(Some(bent)), NOW);
    act(
        &mut model,
        &worker,
        Intent::StartCalibration,
        Duration::from_secs(60),
    );
    let first = model.calibrate.last.clone().expect("a result");
    assert!(
        !first.result.within_tolerance,
        "judged against the taught TCF"
    );
    assert_eq!(
        first.judged_against.map(|t| t.source),
        Some(TcfSource::Taught)
    );
    // Apply: the virtual cell holds it, as a robot's registers would.
    let effects = model.on_intent(Intent::ApplyToRobot, NOW);
    assert!(
        effects.contains(&Effect::Worker(Command::PublishTcf(
            first.result.flange_from_tool
        ))),
        "{effects:?}"
    );
    carry_out(&mut model, &worker, effects);
    let start = std::time::Instant::now();
    while model.calibrate.published.is_none() {
        assert!(
            start.elapsed() < crate::hang_guard(Duration::from_secs(5)),
            "not applied"
        );
        if let Some(event) = worker.wait(Duration::from_millis(50)) {
            model.on_event(event, NOW);
        }
    }
    let applied = model.robot_tcf().expect("connected");
    assert!(matches!(applied.source, TcfSource::Published { .. }));
    assert!(same_tcf(&applied.pose, &first.result.flange_from_tool));
    assert!(model.accepted_not_applied().is_none());

    // Bent 1.5 mm further; a calibration finds it and only Accept is pressed.
    let further = ToolFault {
        lateral_offset_mm: [2.0, -1.6],
        ..bent
    };
    model.on_intent(Intent::SetToolFault(Some(further)), NOW);
    act(
        &mut model,
        &worker,
        Intent::StartCalibration,
        Duration::from_secs(60),
    );
    let second = model.calibrate.last.clone().expect("a result");
    assert!(!second.result.within_tolerance);
    model.on_intent(Intent::AcceptResult, NOW);
    assert!(
        model.accepted_not_applied().is_some(),
        "accepted, not applied"
    );
    assert!(
        model.messages.log.iter().any(|l| l.contains("still uses")),
        "{:?}",
        model.messages.log
    );

    // The next check of the same tool judges the TCF the robot holds (the applied one,
    // about 1.5 mm off the tool), not the accepted one, and the history row says so.
    model.on_intent(
        Intent::SetCalibrationKind(tcfcal::procedure::CalibrationKind::Check),
        NOW,
    );
    let rows = act_recording(
        &mut model,
        &worker,
        Intent::StartCalibration,
        Duration::from_secs(60),
    );
    let check = model.calibrate.last.clone().expect("a result");
    let truth = check.truth.expect("the virtual cell's truth");
    let off = TcfDeviation::between(&applied.pose, &truth);
    assert!(off.position_mm > 1.0, "{off:?}");
    assert!(
        !check.result.within_tolerance,
        "the check called the robot's TCF good"
    );
    assert!(
        (check.result.change_from_current.position_mm - off.position_mm).abs() < 0.1,
        "{:?} vs {off:?}",
        check.result.change_from_current
    );
    assert_eq!(check.judged_against.map(|t| t.source), Some(applied.source));
    let row = rows
        .iter()
        .find(|r| r.entry.kind == EntryKind::Check)
        .expect("the check is recorded");
    assert!(
        row.entry.note.contains("judged against the TCF published"),
        "{}",
        row.entry.note
    );
    assert!(row.entry.note.contains("NOT APPLIED"), "{}", row.entry.note);
    // The session and its report say it too.
    let session = model.session_file();
    let report = tcfcal::report::ReportInput::from_session(&session, None, "test").expect("report");
    assert!(report.tcf.not_applied);
}
