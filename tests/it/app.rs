//! The app model's transitions, and the worker on the virtual cell and on the virtual UR
//! controller (over TCP ports).

// These tests look at the model after each step; the effects that matter are asserted where
// they matter, the others (history records, empty lists) are left.
#![allow(unused_must_use)]

use crate::NOW;
use std::time::{Duration, Instant};

use nalgebra::{Isometry3, Point3};
use tcfcal::app::*;
use tcfcal::procedure::CalibrationKind;
use tcfcal::sim::ToolFault;

mod misleads;

fn fast_cell() -> CellChoice {
    CellChoice::Virtual {
        scenario: "ideal".into(),
        seed: 3,
        speed_factor: None,
    }
}

/// A cell paced at 20x real time, so a run lasts long enough to be interrupted.
fn paced_cell() -> CellChoice {
    CellChoice::Virtual {
        scenario: "ideal".into(),
        seed: 3,
        speed_factor: Some(20.0),
    }
}

/// Feeds the worker's events to the model until the run ends (or `limit` passes).
fn settle(model: &mut Model, worker: &Worker, limit: Duration) {
    let limit = crate::hang_guard(limit);
    let start = Instant::now();
    while start.elapsed() < limit {
        if let Some(event) = worker.wait(Duration::from_millis(50)) {
            model.on_event(event, NOW);
            for event in worker.drain() {
                model.on_event(event, NOW);
            }
        }
        if !model.is_running() {
            return;
        }
    }
    panic!(
        "the run did not end within {limit:?}: {:?} {:?}",
        model.messages.log,
        model.live.steps.last()
    );
}

/// Asks for `intent`, carries out what it asks of the worker, and waits for the run to end.
fn act(model: &mut Model, worker: &Worker, intent: Intent, limit: Duration) {
    let effects = model.on_intent(intent, NOW);
    carry_out(model, worker, effects);
    settle(model, worker, limit);
}

fn carry_out(model: &mut Model, worker: &Worker, effects: Vec<Effect>) {
    for effect in effects {
        match effect {
            Effect::Worker(command) => worker.send(command).expect("worker alive"),
            Effect::RaiseStop => worker.raise_stop(),
            Effect::PullCable => worker.cut_link(),
            other => panic!("unexpected effect {other:?}"),
        }
    }
    let _ = model;
}

#[test]
fn navigation_changes_only_the_screen() {
    let mut model = Model::new();
    let effects = model.on_intent(Intent::Navigate(Screen::Troubleshoot), NOW);
    assert!(effects.is_empty());
    assert_eq!(model.screen, Screen::Troubleshoot);
    assert!(!model.unsaved);
}

#[test]
fn connect_asks_the_worker_and_waits() {
    let mut model = Model::new();
    model.on_intent(Intent::ChooseCell(fast_cell()), NOW);
    let effects = model.on_intent(Intent::Connect, NOW);
    assert!(matches!(
        effects.as_slice(),
        [Effect::Worker(Command::Connect { .. })]
    ));
    assert_eq!(model.run, RunState::Connecting);
    assert!(model.is_running());
}

#[test]
fn nothing_starts_before_its_prerequisites() {
    let mut model = Model::new();
    assert!(model.on_intent(Intent::StartCommissioning, NOW).is_empty());
    assert!(
        model
            .messages
            .error
            .as_deref()
            .unwrap_or("")
            .contains("connect")
    );
    assert!(model.on_intent(Intent::StartReference, NOW).is_empty());
    assert!(model.on_intent(Intent::StartCalibration, NOW).is_empty());
    assert!(!model.is_running());
}

#[test]
fn stop_raises_the_flag_even_when_idle() {
    let mut model = Model::new();
    assert_eq!(model.on_intent(Intent::Stop, NOW), vec![Effect::RaiseStop]);
}

/// A UR form for a virtual controller on this machine.
fn ur_setup_for(controller: &tcfcal::virtual_controller::VirtualController) -> UrSetup {
    let a = controller.addrs();
    UrSetup {
        address: "127.0.0.1".into(),
        rtde_port: a.rtde.port(),
        dashboard_port: a.dashboard.port(),
        secondary_port: a.secondary.port(),
        primary_port: a.primary.port(),
        // The test machine is shared: a generous watchdog keeps a slow moment from stopping
        // the script.
        watchdog_ms: 500.0,
        ..UrSetup::default()
    }
}

fn start_controller(seed: u64) -> tcfcal::virtual_controller::VirtualController {
    let mut options = tcfcal::virtual_controller::ControllerOptions::for_tests("ideal", seed);
    options.speed_factor = 4.0;
    tcfcal::virtual_controller::VirtualController::start(&options).expect("controller")
}

/// Chooses the UR robot `setup` and connects; the controller's answer, or a panic naming why
/// it did not connect.
fn connect_ur(model: &mut Model, worker: &Worker, setup: UrSetup) -> RobotInfo {
    model.on_intent(Intent::ChooseCell(CellChoice::Ur(Box::new(setup))), NOW);
    act(model, worker, Intent::Connect, Duration::from_secs(20));
    model
        .cell
        .connected
        .as_ref()
        .and_then(|c| c.robot.clone())
        .unwrap_or_else(|| panic!("not connected: {:?}", model.messages.error))
}

/// Feeds the idle worker's news to the model until the robot's live state arrives.
fn wait_for_robot_status(model: &mut Model, worker: &Worker) -> RobotStatus {
    let start = Instant::now();
    while model.cell.status.is_none() && start.elapsed() < Duration::from_secs(5) {
        if let Some(event) = worker.wait(Duration::from_millis(50)) {
            model.on_event(event, NOW);
        }
    }
    model.cell.status.expect("live robot state")
}

#[test]
fn ur_form_fields_are_checked_with_what_to_fix() {
    let cases: Vec<(UrSetup, &str)> = vec![
        (
            UrSetup {
                address: "  ".into(),
                ..UrSetup::default()
            },
            "Robot address: type",
        ),
        (
            UrSetup {
                address: "192.168.0.10:30004".into(),
                ..UrSetup::default()
            },
            "the ports have their own fields",
        ),
        (
            UrSetup {
                rtde_port: 0,
                ..UrSetup::default()
            },
            "RTDE port: 0 is no port",
        ),
        (
            UrSetup {
                dashboard_port: 30004,
                ..UrSetup::default()
            },
            "four different ports",
        ),
        (
            UrSetup {
                y_beam_input: 0,
                ..UrSetup::default()
            },
            "each receiver needs its own input",
        ),
        (
            UrSetup {
                x_beam_input: 40,
                ..UrSetup::default()
            },
            "X beam input: 40 is no digital input",
        ),
        (
            UrSetup {
                taught_tcf: "0,0,150".into(),
                ..UrSetup::default()
            },
            "Taught TCF:",
        ),
        (
            UrSetup {
                taught_tcf: "0,0,150000,0,0,0".into(),
                ..UrSetup::default()
            },
            "more than 2 m from the flange",
        ),
        (
            UrSetup {
                pin_diameter_mm: -6.0,
                ..UrSetup::default()
            },
            "Pin diameter: -6 mm",
        ),
        (
            UrSetup {
                watchdog_ms: 5.0,
                ..UrSetup::default()
            },
            "Watchdog: 5 ms",
        ),
    ];
    for (setup, expected) in cases {
        let mut model = Model::new();
        model.on_intent(
            Intent::ChooseCell(CellChoice::Ur(Box::new(setup.clone()))),
            NOW,
        );
        let effects = model.on_intent(Intent::Connect, NOW);
        assert!(effects.is_empty(), "{setup:?} was not refused");
        assert_eq!(model.run, RunState::Idle);
        let error = model.messages.error.clone().unwrap_or_default();
        assert!(error.contains(expected), "{error:?} lacks {expected:?}");
    }
    // The defaults are a valid form; 1 mm = 1000 µm is where the TCF's position is.
    let valid = UrSetup::default()
        .validate()
        .expect("the default form is valid");
    assert_eq!(valid.taught_tcf.translation.vector.z, 150.0);
    assert_eq!(valid.options.rtde_port, 30004);
    assert!(valid.wiring.active_low);
}

#[test]
fn a_refused_ur_connection_says_where_it_tried() {
    // A port on which nothing listens: bound, then released.
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free port")
        .port();
    let mut model = Model::new();
    let worker = Worker::spawn(|| {});
    model.on_intent(
        Intent::ChooseCell(CellChoice::Ur(Box::new(UrSetup {
            address: "127.0.0.1".into(),
            rtde_port: port,
            ..UrSetup::default()
        }))),
        NOW,
    );
    let effects = model.on_intent(Intent::Connect, NOW);
    assert!(matches!(
        effects.as_slice(),
        [Effect::Worker(Command::ConnectUr(_))]
    ));
    carry_out(&mut model, &worker, effects);
    settle(&mut model, &worker, Duration::from_secs(10));
    assert!(model.cell.connected.is_none());
    let error = model.messages.error.clone().unwrap_or_default();
    assert!(
        error.contains("cannot connect to the robot at 127.0.0.1"),
        "{error}"
    );
}

/// A UR form saved before the primary port existed loads with UR's 30001.
#[test]
fn a_ur_form_saved_without_the_primary_port_loads_with_30001() {
    let old = r#"{"address": "10.0.0.5", "rtde_port": 30004, "dashboard_port": 29999,
        "secondary_port": 30002, "watchdog_ms": 100}"#;
    let setup: UrSetup = serde_json::from_str(old).expect("an old form loads");
    assert_eq!(setup.primary_port, 30001);
    assert_eq!(setup.address, "10.0.0.5");
    let connection = setup.validate().expect("valid");
    assert_eq!(connection.options.primary_port, 30001);
}

/// A robot whose primary port is closed (a firewall, an older setup) connects; the log says
/// that script errors cannot be reported and which port to open.
#[test]
fn a_ur_robot_without_its_primary_port_connects_and_the_log_says_what_to_open() {
    let controller = start_controller(12);
    let mut model = Model::new();
    let worker = Worker::spawn(|| {});
    let mut setup = ur_setup_for(&controller);
    setup.primary_port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free port")
        .port();
    let port = setup.primary_port;
    let robot = connect_ur(&mut model, &worker, setup);
    assert!(robot.robot_messages.contains("not available"), "{robot:?}");
    let warning = model
        .messages
        .log
        .iter()
        .find(|l| l.contains("warning:"))
        .unwrap_or_else(|| panic!("no warning in {:?}", model.messages.log));
    assert!(warning.contains("cannot report"), "{warning}");
    assert!(warning.contains(&format!("open port {port}")), "{warning}");
}

#[test]
fn on_a_ur_robot_runs_wait_for_the_tool_change_and_a_lost_link_stops_everything() {
    let controller = start_controller(11);
    let mut model = Model::new();
    let worker = Worker::spawn(|| {});
    let robot = connect_ur(&mut model, &worker, ur_setup_for(&controller));
    assert!(robot.controller_version.starts_with("5.11"), "{robot:?}");
    assert_eq!(robot.robot_mode, "RUNNING");
    assert!(
        robot.robot_messages.contains("primary interface"),
        "{robot:?}"
    );
    assert_eq!(robot.warning, None);
    assert!(
        model
            .cell
            .connected
            .as_ref()
            .is_some_and(|c| c.truth.is_none())
    );
    // The live state arrives while idle.
    let status = wait_for_robot_status(&mut model, &worker);
    assert_eq!(status.robot_mode, tcfcal::robot::RobotMode::Running);

    // Without jog stations commissioning is refused, saying which are missing.
    assert!(model.on_intent(Intent::StartCommissioning, NOW).is_empty());
    let error = model.messages.error.clone().unwrap_or_default();
    assert!(error.contains("A, B, C, D missing"), "{error}");
    // Teach all four at the flange as it is: then the run waits for the pin.
    for i in 0..4 {
        assert!(model.on_intent(Intent::TeachStation(i), NOW).is_empty());
    }
    let CellChoice::Ur(setup) = &model.cell.choice else {
        panic!("the cell changed")
    };
    let taught = setup.stations[3].expect("station D");
    let flange = status.base_from_flange.translation.vector;
    assert!((taught[0] - flange.x).abs() < 1e-9 && (taught[2] - flange.z).abs() < 1e-9);
    // Before Start the screen shows the first move: from the flange (at A) up by the
    // clearance, 40 mm, longer than 20 mm, so at the reduced speed.
    let first = model
        .commissioning_first_move()
        .expect("on a robot")
        .expect("plausible stations");
    let clearance = tcfcal::procedure::CommissioningSettings::default().clearance_mm;
    assert!((first.distance_mm - clearance).abs() < 1e-6, "{first:?}");
    assert!(first.reduced);
    assert_eq!(
        first.speed_mm_s,
        tcfcal::procedure::stations_check::REDUCED_APPROACH_SPEED_MM_S
    );
    // The same stations in metres are refused before anything moves, saying so.
    let mut in_metres = model.clone();
    if let CellChoice::Ur(setup) = &mut in_metres.cell.choice {
        for station in setup.stations.iter_mut().flatten() {
            for v in &mut station[..3] {
                *v /= 1000.0;
            }
        }
    }
    assert!(
        in_metres
            .on_intent(Intent::StartCommissioning, NOW)
            .is_empty()
    );
    let error = in_metres.messages.error.clone().unwrap_or_default();
    assert!(error.contains("look like metres"), "{error}");
    assert!(in_metres.tool_change.is_none());
    assert!(model.on_intent(Intent::StartCommissioning, NOW).is_empty());
    assert!(!model.is_running());
    let ask = model.tool_change.as_ref().map(|c| c.ask.clone());
    assert!(
        ask.as_deref()
            .unwrap_or("")
            .contains("Mount the calibration pin"),
        "{ask:?}"
    );
    // Stop cancels a waiting run; nothing was sent.
    assert_eq!(model.on_intent(Intent::Stop, NOW), vec![Effect::RaiseStop]);
    assert!(model.tool_change.is_none());
    assert!(model.on_intent(Intent::ConfirmToolChange, NOW).is_empty());
    assert!(
        model
            .messages
            .error
            .as_deref()
            .unwrap_or("")
            .contains("nothing is waiting")
    );

    // The controller dies: the idle worker reports the lost link at once.
    controller.inject(tcfcal::virtual_controller::Fault::Die);
    let start = Instant::now();
    while model.cell.connected.is_some() && start.elapsed() < Duration::from_secs(10) {
        if let Some(event) = worker.wait(Duration::from_millis(50)) {
            model.on_event(event, NOW);
        }
    }
    assert!(model.cell.connected.is_none(), "the lost link did not show");
    assert!(model.cell.status.is_none());
    let error = model.messages.error.clone().unwrap_or_default();
    assert!(error.contains("link to the robot was lost"), "{error}");
    assert!(model.on_intent(Intent::StartCommissioning, NOW).is_empty());
}

/// The first move is shown before Start; a robot jogged after Start (while the technician
/// mounts the pin) would make another move than the one shown, so the run refuses to move
/// and asks for a new Start, which shows the move from where the flange is now.
#[test]
fn a_robot_moved_after_start_does_not_make_the_first_move_shown() {
    let controller = start_controller(12);
    let mut model = Model::new();
    let worker = Worker::spawn(|| {});
    connect_ur(&mut model, &worker, ur_setup_for(&controller));
    wait_for_robot_status(&mut model, &worker);
    for i in 0..4 {
        assert!(model.on_intent(Intent::TeachStation(i), NOW).is_empty());
    }
    let shown = model
        .commissioning_first_move()
        .expect("on a robot")
        .expect("plausible stations");
    assert!(model.on_intent(Intent::StartCommissioning, NOW).is_empty());
    assert!(model.tool_change.is_some(), "{:?}", model.messages.error);

    // While the pin is mounted, the flange is jogged 60 mm sideways: the first move from
    // here is longer than the one shown.
    let before = controller
        .latest_sample()
        .expect("a sample")
        .base_from_flange;
    jog_by(&mut model, &worker, [60.0, 0.0, 0.0]);
    let jogged = controller
        .latest_sample()
        .expect("a sample")
        .base_from_flange;
    let moved = (jogged.translation.vector - before.translation.vector).norm();
    assert!((moved - 60.0).abs() < 0.5, "the jog moved {moved} mm");
    // The samples the shown move was judged on reach the model too.
    let start = Instant::now();
    while start.elapsed() < Duration::from_millis(300) {
        if let Some(event) = worker.wait(Duration::from_millis(50)) {
            model.on_event(event, NOW);
        }
    }
    let now = model
        .commissioning_first_move()
        .expect("on a robot")
        .expect("plausible stations");
    assert!(
        now.distance_mm > shown.distance_mm + 10.0,
        "shown {shown:?}, now {now:?}"
    );

    act(
        &mut model,
        &worker,
        Intent::ConfirmToolChange,
        Duration::from_secs(20),
    );
    let error = model.messages.error.clone().unwrap_or_default();
    assert!(
        error.contains("the robot moved since Start was pressed"),
        "{error}"
    );
    // Nothing moved: the flange is where the jog left it.
    let after = controller
        .latest_sample()
        .expect("a sample")
        .base_from_flange;
    let drift = (after.translation.vector - jogged.translation.vector).norm();
    assert!(drift < 0.01, "the robot moved {drift} mm after the refusal");
    assert!(model.commissioning.sensor.is_none());
    // A new Start asks again, for the move from here.
    assert!(model.on_intent(Intent::StartCommissioning, NOW).is_empty());
    assert!(model.tool_change.is_some(), "{:?}", model.messages.error);
    assert_eq!(model.on_intent(Intent::Stop, NOW), vec![Effect::RaiseStop]);
    drop(worker);
    controller.shutdown();
}

#[test]
fn apply_and_the_jog_stations_are_refused_without_what_they_need() {
    let mut model = Model::new();
    assert!(model.on_intent(Intent::ApplyToRobot, NOW).is_empty());
    assert!(
        model
            .messages
            .error
            .as_deref()
            .unwrap_or("")
            .contains("no result")
    );
    assert!(model.on_intent(Intent::TeachStation(0), NOW).is_empty());
    assert!(
        model
            .messages
            .error
            .as_deref()
            .unwrap_or("")
            .contains("UR robot")
    );
    assert!(model.on_intent(Intent::LoadStations, NOW).is_empty());
}

#[test]
fn unknown_scenario_is_refused_with_its_name() {
    let mut model = Model::new();
    let worker = Worker::spawn(|| {});
    model.on_intent(
        Intent::ChooseCell(CellChoice::Virtual {
            scenario: "no-such-scenario".into(),
            seed: 1,
            speed_factor: None,
        }),
        NOW,
    );
    act(&mut model, &worker, Intent::Connect, Duration::from_secs(5));
    assert!(model.cell.connected.is_none());
    assert!(
        model
            .messages
            .error
            .as_deref()
            .unwrap_or("")
            .contains("no-such-scenario")
    );
}

/// The trace a run that failed with `message` sends before its failure.
fn trace_with_error(message: &str) -> Box<tcfcal::files::trace::TraceFile> {
    let station = tcfcal::procedure::JogStation {
        base_from_flange: Isometry3::identity(),
    };
    let plan = tcfcal::workflow::job::commissioning_plan(
        [station; 4],
        tcfcal::procedure::PinGeometry {
            diameter_mm: 6.0,
            length_mm: 120.0,
        },
        tcfcal::signal::SensorWiring {
            x_beam_input: 0,
            y_beam_input: 1,
            active_low: true,
        },
    );
    let mut trace = tcfcal::files::trace::TraceFile::new(
        "test".into(),
        tcfcal::files::trace::ProcedureTrace::commissioning(&plan),
        &tcfcal::procedure::Recording::default(),
    );
    trace.error = Some(message.into());
    Box::new(trace)
}

#[test]
fn failed_run_shows_the_procedure_message() {
    let mut model = Model::new();
    model.run = RunState::Running {
        kind: RunKind::Calibration(CalibrationKind::Full),
        stop_requested: false,
    };
    let message = "no cut on the X beam during \"circle\": check the tool";
    // The run's trace comes first and carries the same error, then what the job keeps of
    // the run, then the failure.
    model.on_event(Event::Trace(trace_with_error(message)), NOW);
    let effects = model.on_event(
        Event::Record(Box::new(tcfcal::workflow::RunRecord {
            ids: model.cell.identifiers.clone(),
            outcome: tcfcal::workflow::record::RunOutcome::Failed {
                kind: tcfcal::workflow::record::RunKind::Calibration(CalibrationKind::Full),
                error: message.into(),
            },
        })),
        NOW,
    );
    let failed = model.on_event(
        Event::Failed {
            kind: RunKind::Calibration(CalibrationKind::Full),
            message: message.into(),
        },
        NOW,
    );
    assert!(failed.is_empty(), "{failed:?}");
    // It is recorded with why, with its trace.
    let [Effect::Record(record)] = effects.as_slice() else {
        panic!("one record: {effects:?}");
    };
    assert_eq!(record.entry.verdict, tcfcal::history::Verdict::Failed);
    assert_eq!(record.entry.kind, tcfcal::history::EntryKind::Calibration);
    assert_eq!(record.entry.error.as_deref(), Some(message));
    assert_eq!(
        record.trace.as_ref().and_then(|t| t.error.as_deref()),
        Some(message)
    );
    assert!(!model.is_running());
    let error = model.messages.error.clone().unwrap_or_default();
    assert!(error.contains("no cut on the X beam"), "{error}");
    assert!(model.messages.log.iter().any(|l| l.contains("no cut")));
}

/// A refusal before anything moved (no trace of its own) and a run the operator stopped are
/// not recorded: neither says anything about the tool. The job sends no record for them
/// (tests/it/stop_latch.rs: none after a STOP), and a failure alone records nothing.
#[test]
fn refusals_and_stopped_runs_are_not_recorded() {
    let mut model = Model::new();
    let effects = model.on_event(
        Event::Failed {
            kind: RunKind::Commissioning,
            message: "no cell is connected; connect first (screen 1)".into(),
        },
        NOW,
    );
    assert!(effects.is_empty(), "{effects:?}");
    model.run = RunState::Running {
        kind: RunKind::Calibration(CalibrationKind::Check),
        stop_requested: true,
    };
    model.on_event(
        Event::Trace(trace_with_error("stopped by the operator")),
        NOW,
    );
    let effects = model.on_event(
        Event::Failed {
            kind: RunKind::Calibration(CalibrationKind::Check),
            message: "stopped by the operator".into(),
        },
        NOW,
    );
    assert!(effects.is_empty(), "{effects:?}");
}

#[test]
fn lost_link_ends_the_run_and_forgets_the_cell() {
    let mut model = Model::new();
    model.run = RunState::Running {
        kind: RunKind::Commissioning,
        stop_requested: false,
    };
    model.on_event(Event::LinkLost("cable pulled".into()), NOW);
    assert!(!model.is_running());
    assert!(model.cell.connected.is_none());
    assert!(
        model
            .messages
            .error
            .as_deref()
            .unwrap_or("")
            .contains("lost")
    );
    assert_eq!(model.next_step(), "Choose the cell and press Connect.");
}

#[test]
fn the_job_on_the_virtual_cell_through_the_model() {
    let mut model = Model::new();
    let worker = Worker::spawn(|| {});
    model.on_intent(Intent::ChooseCell(fast_cell()), NOW);
    act(
        &mut model,
        &worker,
        Intent::Connect,
        Duration::from_secs(10),
    );
    assert!(model.cell.connected.is_some(), "{:?}", model.messages.error);

    act(
        &mut model,
        &worker,
        Intent::StartCommissioning,
        Duration::from_secs(60),
    );
    let commissioned = model.commissioning.sensor.clone().unwrap_or_else(|| {
        panic!(
            "not commissioned: {:?} {:?}",
            model.messages.error, model.messages.log
        )
    });
    assert!((commissioned.perpendicularity.epsilon_deg - 90.0).abs() < 1.0);
    assert!(!model.live.samples.is_empty());
    assert!(!model.live.steps.is_empty());
    assert_eq!(model.live.run, Some(RunKind::Commissioning));

    act(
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
    assert!(!model.preview().is_empty());

    let fault = ToolFault {
        lateral_offset_mm: [1.5, -1.0],
        tilt_deg: 2.0,
        tilt_azimuth_deg: 30.0,
        length_change_mm: -1.0,
    };
    model.on_intent(Intent::SetToolFault(Some(fault)), NOW);
    act(
        &mut model,
        &worker,
        Intent::StartCalibration,
        Duration::from_secs(60),
    );
    let last = model.calibrate.last.clone().expect("a result");
    let error = last.error_against_truth().expect("truth");
    assert!(error.position_mm < 0.1, "{error:?}");
    assert!(error.axis_deg < 0.2, "{error:?}");

    model.on_intent(Intent::AcceptResult, NOW);
    assert_eq!(
        model.calibrate.accepted_tcf,
        Some(last.result.flange_from_tool)
    );
    // The report prints this calibration's own trace.
    let printed = model.report_trace().expect("the calibration's trace");
    assert_eq!(
        printed.result,
        Some(serde_json::to_value(&last.report).unwrap())
    );

    // Issue 13: a check that fails shows its error alone, not under the previous green result.
    let effects = model.on_intent(Intent::SetDirtyLens([true, false]), NOW);
    carry_out(&mut model, &worker, effects);
    let effects = model.on_intent(Intent::StartCalibration, NOW);
    assert!(
        model.calibrate.last.is_none(),
        "the old result is still shown"
    );
    carry_out(&mut model, &worker, effects);
    settle(&mut model, &worker, Duration::from_secs(60));
    let error = model.messages.error.clone().unwrap_or_default();
    assert!(error.contains("clean the lenses"), "{error}");
    assert!(model.calibrate.last.is_none());
    // The failed check left its trace for troubleshooting, but the report does not print its
    // signals beside the reference it does not belong to.
    assert!(model.troubleshoot.last_trace.is_some());
    assert!(model.report_trace().is_none());
    // Its signals stay, marked as the check's (the Calibrate screen shows only those).
    assert_eq!(
        model.live.run,
        Some(RunKind::Calibration(CalibrationKind::Full))
    );
    assert!(!model.live.samples.is_empty());
}

#[test]
fn pulling_the_cable_mid_run_stops_it_and_says_so() {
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
    // Wait for the first samples, then pull the cable.
    let start = Instant::now();
    while model.live.samples.is_empty() && start.elapsed() < Duration::from_secs(10) {
        if let Some(event) = worker.wait(Duration::from_millis(20)) {
            model.on_event(event, NOW);
        }
    }
    worker.cut_link();
    settle(&mut model, &worker, Duration::from_secs(20));
    assert!(model.commissioning.sensor.is_none());
    assert!(model.cell.connected.is_none());
    assert!(
        model
            .messages
            .error
            .as_deref()
            .unwrap_or("")
            .contains("lost")
    );
}

#[test]
fn stop_mid_run_is_reported_as_the_operators() {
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
    let start = Instant::now();
    while model.live.samples.is_empty() && start.elapsed() < Duration::from_secs(10) {
        if let Some(event) = worker.wait(Duration::from_millis(20)) {
            model.on_event(event, NOW);
        }
    }
    act(&mut model, &worker, Intent::Stop, Duration::from_secs(20));
    assert!(model.commissioning.sensor.is_none());
    assert!(
        model
            .messages
            .error
            .as_deref()
            .unwrap_or("")
            .contains("stopped by the operator")
    );
    assert!(model.cell.connected.is_some(), "a stop keeps the link");
}

#[test]
fn actions_on_a_result_are_refused_before_there_is_one() {
    let mut model = Model::new();
    for intent in [
        Intent::AcceptResult,
        Intent::ExportResult,
        Intent::AnalyseLastRun,
        Intent::SaveLastTrace,
    ] {
        model.messages.error = None;
        assert!(
            model.on_intent(intent.clone(), NOW).is_empty(),
            "{intent:?}"
        );
        assert!(model.messages.error.is_some(), "{intent:?} says why");
    }
    model.on_intent(Intent::DismissError, NOW);
    assert!(model.messages.error.is_none());
}

#[test]
fn the_report_is_offered_even_before_there_is_a_result() {
    // An incomplete session gives a report that says what is missing.
    let mut model = Model::new();
    assert_eq!(
        model.on_intent(Intent::MakeReport, NOW),
        vec![Effect::ReportDialog]
    );
    assert!(model.messages.error.is_none());
}

#[test]
fn settings_change_the_model_without_effects() {
    let mut model = Model::new();
    assert!(
        model
            .on_intent(Intent::SetCalibrationKind(CalibrationKind::Check), NOW)
            .is_empty()
    );
    assert_eq!(model.calibrate.kind, CalibrationKind::Check);
    assert!(model.on_intent(Intent::SetTraining(true), NOW).is_empty());
    assert!(model.training);
    let fault = ToolFault {
        tilt_deg: 3.0,
        ..ToolFault::default()
    };
    assert!(
        model
            .on_intent(Intent::SetToolFault(Some(fault)), NOW)
            .is_empty()
    );
    assert_eq!(model.cell.faults.tool, Some(fault));
    assert!(model.unsaved);
    // Receiver faults go to the cell at once.
    assert!(matches!(
        model
            .on_intent(Intent::SetDirtyLens([true, false]), NOW)
            .as_slice(),
        [Effect::Worker(Command::SetFaults(_))]
    ));
}

#[test]
fn dialogs_are_effects_for_the_shell() {
    let mut model = Model::new();
    assert_eq!(
        model.on_intent(Intent::SaveSession, NOW),
        vec![Effect::SaveSessionDialog]
    );
    assert_eq!(
        model.on_intent(Intent::OpenSession, NOW),
        vec![Effect::OpenSessionDialog]
    );
    assert_eq!(
        model.on_intent(Intent::OpenTrace, NOW),
        vec![Effect::OpenTraceDialog]
    );
}

#[test]
fn a_second_run_is_refused_while_one_runs() {
    let mut model = Model::new();
    model.run = RunState::Running {
        kind: RunKind::Commissioning,
        stop_requested: false,
    };
    assert!(model.on_intent(Intent::StartCommissioning, NOW).is_empty());
    assert!(model.on_intent(Intent::Connect, NOW).is_empty());
    assert!(
        model
            .on_intent(Intent::ChooseCell(CellChoice::default()), NOW)
            .is_empty()
    );
    assert!(
        model
            .messages
            .error
            .as_deref()
            .unwrap_or("")
            .contains("run")
    );
    // Stop still works.
    assert_eq!(model.on_intent(Intent::Stop, NOW), vec![Effect::RaiseStop]);
    assert_eq!(
        model.run,
        RunState::Running {
            kind: RunKind::Commissioning,
            stop_requested: true
        }
    );
}

#[test]
fn a_knocked_sensor_shows_in_the_beam_angle() {
    let mut model = Model::new();
    let worker = Worker::spawn(|| {});
    model.on_intent(Intent::ChooseCell(fast_cell()), NOW);
    act(
        &mut model,
        &worker,
        Intent::Connect,
        Duration::from_secs(10),
    );
    let effects = model.on_intent(Intent::SetBeamTurn(1.5), NOW);
    carry_out(&mut model, &worker, effects);
    act(
        &mut model,
        &worker,
        Intent::StartCommissioning,
        Duration::from_secs(60),
    );
    let commissioned = model.commissioning.sensor.clone().expect("commissioned");
    let truth = model
        .cell
        .connected
        .as_ref()
        .and_then(|c| c.truth.as_ref())
        .map(|t| t.epsilon_rad.to_degrees())
        .expect("truth");
    let measured = commissioned.perpendicularity.epsilon_deg;
    // The beam turned by 1.5° from where the scenario has it.
    assert!((measured - truth).abs() > 1.0, "{measured} vs {truth}");
}

#[test]
fn a_jog_step_moves_the_flange_by_the_step() {
    let mut model = Model::new();
    let worker = Worker::spawn(|| {});
    model.on_intent(Intent::ChooseCell(fast_cell()), NOW);
    act(
        &mut model,
        &worker,
        Intent::Connect,
        Duration::from_secs(10),
    );
    model.on_intent(Intent::SetJogStep(5.0), NOW);
    act(
        &mut model,
        &worker,
        Intent::Jog {
            axis: 0,
            positive: true,
        },
        Duration::from_secs(20),
    );
    let first = model.commissioning.jog_flange_mm.expect("a position");
    act(
        &mut model,
        &worker,
        Intent::Jog {
            axis: 0,
            positive: false,
        },
        Duration::from_secs(20),
    );
    let second = model.commissioning.jog_flange_mm.expect("a position");
    assert!(
        (first[0] - second[0] - 5.0).abs() < 0.01,
        "{first:?} {second:?}"
    );
    assert!((first[1] - second[1]).abs() < 0.01);
    assert!(model.messages.error.is_none(), "{:?}", model.messages.error);
}

#[test]
fn renaming_the_tool_marks_the_session_unsaved_and_missing_names_are_listed() {
    let mut model = Model::new();
    assert_eq!(
        model.cell.identifiers.missing(),
        vec!["cell name", "sensor name", "tool name"]
    );
    let ids = Identifiers {
        cell: "line 3, station 120".into(),
        sensor: String::new(),
        tool: "glue nozzle G2".into(),
    };
    assert!(
        model
            .on_intent(Intent::SetIdentifiers(ids.clone()), NOW)
            .is_empty()
    );
    assert!(model.unsaved);
    assert_eq!(model.cell.identifiers, ids);
    assert_eq!(model.cell.identifiers.missing(), vec!["sensor name"]);
    // The same names again change nothing.
    model.unsaved = false;
    model.on_intent(Intent::SetIdentifiers(ids), NOW);
    assert!(!model.unsaved);
}

/// Jogs by `delta_mm` through the worker (larger than a jog step: the test technician's
/// positioning moves) and feeds the events to the model until the jog ends.
fn jog_by(model: &mut Model, worker: &Worker, delta_mm: [f64; 3]) {
    worker
        .send(Command::Jog { delta_mm })
        .expect("worker alive");
    wait_for_jog(model, worker);
}

fn wait_for_jog(model: &mut Model, worker: &Worker) {
    let start = Instant::now();
    while start.elapsed() < crate::hang_guard(Duration::from_secs(60)) {
        if let Some(event) = worker.wait(Duration::from_millis(50)) {
            let jogged = matches!(event, Event::Jogged { .. });
            model.on_event(event, NOW);
            if jogged {
                assert!(model.messages.error.is_none(), "{:?}", model.messages.error);
                return;
            }
        }
    }
    panic!("the jog did not end");
}

fn flange_now(model: &Model) -> nalgebra::Vector3<f64> {
    nalgebra::Vector3::from(
        model
            .commissioning
            .jog_flange_mm
            .expect("the flange position"),
    )
}

fn turn_pin(model: &mut Model, worker: &Worker, attitude: PinAttitude) {
    let effects = model.on_intent(Intent::TurnPin(attitude), NOW);
    assert!(!effects.is_empty(), "{:?}", model.messages.error);
    carry_out(model, worker, effects);
    wait_for_jog(model, worker);
}

fn jog_to(model: &mut Model, worker: &Worker, flange: nalgebra::Vector3<f64>) {
    let delta = flange - flange_now(model);
    jog_by(model, worker, delta.into());
}

/// The model connected to the nominal virtual cell at `seed`, fast-forward (the scenario's
/// latency, skew and tilted plane, as fast as the computer goes), and the cell's truth.
fn connected_nominal(seed: u64) -> (Model, Worker, tcfcal::sim::GroundTruth) {
    let mut model = Model::new();
    let worker = Worker::spawn(|| {});
    model.on_intent(
        Intent::ChooseCell(CellChoice::Virtual {
            scenario: "ur10e-nominal".into(),
            seed,
            speed_factor: None,
        }),
        NOW,
    );
    act(
        &mut model,
        &worker,
        Intent::Connect,
        Duration::from_secs(10),
    );
    let truth = model
        .cell
        .connected
        .as_ref()
        .and_then(|c| c.truth.clone())
        .expect("the virtual cell's truth");
    (model, worker, truth)
}

/// Waits for the jog to end like [`wait_for_jog`], and returns the flange poses the robot
/// reported while it moved.
fn jog_poses(model: &mut Model, worker: &Worker) -> Vec<Isometry3<f64>> {
    let mut poses = Vec::new();
    let start = Instant::now();
    while start.elapsed() < crate::hang_guard(Duration::from_secs(60)) {
        if let Some(event) = worker.wait(Duration::from_millis(50)) {
            if let Event::Beams { status, .. } = &event {
                poses.push(status.base_from_flange);
            }
            let jogged = matches!(event, Event::Jogged { .. });
            model.on_event(event, NOW);
            if jogged {
                return poses;
            }
        }
    }
    panic!("the jog did not end");
}

/// The least gap between the pin's surface and the virtual cell's sensor housing (the
/// housing's default sizes: heads 80 mm from the crossing along each beam, 30 mm square,
/// 25 mm above the beams, standing on a base plate 100 mm under them), over the poses, in the
/// true sensor frame, and the pose's index. Written here from the sizes, apart from the
/// app's own check.
fn least_gap_to_housing(
    truth: &tcfcal::sim::GroundTruth,
    poses: &[Isometry3<f64>],
    pin: &tcfcal::procedure::PinGeometry,
) -> (f64, usize) {
    least_gap_to(truth, poses, pin, [80.0, 30.0, 25.0, 100.0])
}

/// The same for a housing of other sizes: heads from the crossing, head size, heads above
/// the beams, free depth, mm.
fn least_gap_to(
    truth: &tcfcal::sim::GroundTruth,
    poses: &[Isometry3<f64>],
    pin: &tcfcal::procedure::PinGeometry,
    [from_crossing, size, above, depth]: [f64; 4],
) -> (f64, usize) {
    let outer = from_crossing + size;
    let half = size / 2.0;
    let sensor_from_base = truth.base_from_sensor.inverse();
    let (c, s) = (truth.epsilon_rad.cos(), truth.epsilon_rad.sin());
    // Distance from a value to an interval.
    let out = |v: f64, lo: f64, hi: f64| (lo - v).max(v - hi).max(0.0);
    let mut least = (f64::INFINITY, 0);
    for (index, pose) in poses.iter().enumerate() {
        for i in 0..=(pin.length_mm as usize) {
            let p = sensor_from_base * (pose * Point3::new(0.0, 0.0, i as f64));
            let dz = out(p.z, -depth, above);
            // Along and across the X beam, then the Y beam.
            for (along, across) in [(p.x, p.y), (p.x * c + p.y * s, -p.x * s + p.y * c)] {
                let d = (out(along.abs(), from_crossing, outer).powi(2)
                    + out(across, -half, half).powi(2)
                    + dz * dz)
                    .sqrt();
                if d - pin.diameter_mm / 2.0 < least.0 {
                    least = (d - pin.diameter_mm / 2.0, index);
                }
            }
            let plate = (out(p.x, -outer, outer).powi(2)
                + out(p.y, -outer, outer).powi(2)
                + out(p.z, -depth - 20.0, -depth).powi(2))
            .sqrt();
            if plate - pin.diameter_mm / 2.0 < least.0 {
                least = (plate - pin.diameter_mm / 2.0, index);
            }
        }
    }
    least
}

#[test]
fn the_automatic_sweep_keeps_the_pin_clear_of_the_housing_on_every_scenario() {
    // What the drawing and the turn check assume of the virtual cell's sensor must hold for
    // the automatic sweep too: its turns and moves keep the pin off the heads and the plate.
    use tcfcal::sim::{Mounted, SimLink, technician};
    for name in ["ideal", "ur10e-nominal", "ur10-cb3", "stress"] {
        let scenario = tcfcal::sim::Scenario::load(name).expect("scenario");
        let mut link = SimLink::new(&scenario, 1).expect("cell");
        link.mount(Mounted::Pin);
        let truth = link.ground_truth_for_tests_and_training();
        let pin = technician::pin_geometry(&scenario);
        let stations = technician::Technician::new(1).jog_stations(&truth, &pin);
        let request =
            tcfcal::workflow::job::Commissioning::at_stations(stations, pin, link.wiring());
        let run = tcfcal::workflow::job::unrecorded(&mut link, "", |job| job.commission(&request));
        run.result.expect("commissioned");
        let recording = run.recording;
        // The poses 0.5 mm (or 0.25°) apart, which is fine enough for the 2 mm asked.
        let mut poses: Vec<Isometry3<f64>> = Vec::new();
        for sample in &recording.samples {
            let pose = sample.base_from_flange;
            if poses.last().is_none_or(|last: &Isometry3<f64>| {
                (last.translation.vector - pose.translation.vector).norm() > 0.5
                    || last.rotation.angle_to(&pose.rotation).to_degrees() > 0.25
            }) {
                poses.push(pose);
            }
        }
        let (gap, at) = least_gap_to_housing(&truth, &poses, &pin);
        let scenario = name;
        eprintln!(
            "{scenario}: the pin kept {gap:.1} mm from the housing, nearest at {:?}",
            (truth.base_from_sensor.inverse() * poses[at])
                .translation
                .vector
        );
        assert!(
            gap > 2.0,
            "{scenario}: the pin came within {gap:.2} mm of the housing"
        );
    }
}

#[test]
fn an_automatic_sweep_that_would_hit_a_smaller_housing_ends_before_the_move() {
    let (mut model, worker, truth) = connected_nominal(2);
    // A sensor whose heads stand 60 mm from the crossing: the sweep's moves beside the
    // points and its turns bring the pin nearer them than the 5 mm kept.
    let small = tcfcal::procedure::sensor_body::SensorBody {
        heads_from_crossing_mm: 60.0,
        ..Default::default()
    };
    let cell = model.cell.connected.as_mut().expect("connected");
    cell.sensor_body = small;
    let pin = cell.pin;
    act(
        &mut model,
        &worker,
        Intent::StartCommissioning,
        Duration::from_secs(120),
    );
    let why = model
        .messages
        .error
        .clone()
        .expect("the run ended with an error");
    assert!(
        why.contains("refused before it moved")
            && why.contains("the pin would")
            && why.contains("head"),
        "{why}"
    );
    assert!(model.commissioning.sensor.is_none());
    // Nothing moved: the planned sweep was checked against the housing before the first
    // motion, so the run has no trace and nothing was recorded.
    assert!(model.troubleshoot.last_trace.is_none(), "a run went ahead");
    let _ = (truth, pin);
}

#[test]
fn a_pin_turn_that_would_hit_the_housing_is_refused_with_the_lift_that_clears_it() {
    let (mut model, worker, truth) = connected_nominal(4);
    let pin = model.cell.connected.as_ref().expect("connected").pin;
    let effects = model.on_intent(Intent::StartManualCapture, NOW);
    carry_out(&mut model, &worker, effects);
    jog_by(&mut model, &worker, [0.0, 0.0, 0.0]);
    // The pin vertical over A, high, then down until its tip is 60 mm under the beams, in
    // the opening between the heads.
    let a = truth.x_beam.point - truth.x_beam.direction.into_inner() * 25.0;
    let over_a = a.coords + nalgebra::Vector3::z() * (pin.length_mm + 100.0);
    jog_to(&mut model, &worker, over_a);
    turn_pin(&mut model, &worker, PinAttitude::Vertical);
    let low = a.coords + nalgebra::Vector3::z() * (pin.length_mm - 60.0);
    jog_to(&mut model, &worker, low);
    let held = model.cell.status.expect("live").base_from_flange;

    // The jog view follows the tip, in the sensor frame.
    let estimate = model.sensor_estimate().expect("the virtual cell's targets");
    let shown = model
        .pin_on_sensor(&estimate)
        .expect("the pin is on the flange");
    let tip_truth =
        truth.base_from_sensor.inverse() * (held * Point3::new(0.0, 0.0, pin.length_mm));
    assert!(
        (shown.marked - tip_truth).norm() < estimate.uncertainty_mm,
        "tip shown at {:?}, truly at {tip_truth:?}",
        shown.marked
    );
    assert!((shown.marked.z + 60.0).abs() < 1.0, "{:?}", shown.marked);

    // Turned toward +x here, the pin's tip would swing up through the X receiver's head.
    let effects = model.on_intent(Intent::TurnPin(PinAttitude::AlongX), NOW);
    assert!(effects.is_empty(), "the turn was sent: {effects:?}");
    assert!(!model.is_running());
    let why = model.messages.error.clone().expect("a refusal");
    assert!(why.contains("the X beam's receiver head"), "{why}");
    let lift: f64 = why
        .split("jog the pin up at least ")
        .nth(1)
        .and_then(|rest| rest.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no lift in {why:?}"));
    model.messages.error = None;
    // Proof that it would have: the same turn sent past the model's check, on the virtual
    // cell (which has no housing to hit), swept the pin into the head.
    worker
        .send(Command::TurnPin {
            pin_direction: [1.0, 0.0, 0.0],
        })
        .expect("worker alive");
    let swept = jog_poses(&mut model, &worker);
    assert!(swept.len() > 10, "{} poses", swept.len());
    let (gap, _) = least_gap_to_housing(&truth, &swept, &pin);
    assert!(
        gap < 0.0,
        "the refused turn would have cleared by {gap:.1} mm"
    );
    worker
        .send(Command::TurnPin {
            pin_direction: [0.0, 0.0, -1.0],
        })
        .expect("worker alive");
    jog_poses(&mut model, &worker);
    let back = model.cell.status.expect("live").base_from_flange;
    let moved = (back.translation.vector - held.translation.vector).norm();
    // A turn keeps the flange where it was, to the cell's reported-pose errors.
    assert!(moved < 0.5, "the turns moved the flange by {moved} mm");

    // Lifted by what the message says, the same turn clears the housing all the way.
    jog_by(&mut model, &worker, [0.0, 0.0, lift]);
    model.messages.error = None;
    let effects = model.on_intent(Intent::TurnPin(PinAttitude::AlongX), NOW);
    assert!(!effects.is_empty(), "{:?}", model.messages.error);
    carry_out(&mut model, &worker, effects);
    let swept = jog_poses(&mut model, &worker);
    let (gap, _) = least_gap_to_housing(&truth, &swept, &pin);
    assert!(
        gap > 1.0,
        "the allowed turn came within {gap:.2} mm of the housing"
    );

    // Left horizontal, the pin keeps the automatic sweep from starting, and says so.
    jog_by(&mut model, &worker, [0.0, 0.0, 40.0]);
    let effects = model.on_intent(Intent::StartCommissioning, NOW);
    assert!(effects.is_empty(), "{effects:?}");
    let why = model.messages.error.clone().expect("a refusal");
    assert!(
        why.contains("turned 90° from vertical") && why.contains("Pin vertical"),
        "{why}"
    );
    model.messages.error = None;
    turn_pin(&mut model, &worker, PinAttitude::Vertical);
    let effects = model.on_intent(Intent::StartCommissioning, NOW);
    assert!(!effects.is_empty(), "{:?}", model.messages.error);
    carry_out(&mut model, &worker, effects);
    worker.raise_stop();
    settle(&mut model, &worker, Duration::from_secs(30));
}

#[test]
fn manual_commissioning_gives_the_frame_of_the_automatic_sweep() {
    let (mut model, worker, truth) = connected_nominal(4);
    let scenario = tcfcal::sim::Scenario::load("ur10e-nominal").expect("scenario");
    let pin_length = scenario.pin.length_mm;
    let effects = model.on_intent(Intent::StartManualCapture, NOW);
    assert_eq!(effects, vec![Effect::Worker(Command::MountPin)]);
    carry_out(&mut model, &worker, effects);
    model.messages.error = None;
    jog_by(&mut model, &worker, [0.0, 0.0, 0.0]);
    model.on_intent(Intent::ClearJogEdges, NOW);

    const AROUND_MM: f64 = 5.0;
    for point in 0..4 {
        let beam = if point < 2 {
            &truth.x_beam
        } else {
            &truth.y_beam
        };
        let along = if point % 2 == 0 {
            -tcfcal::sim::technician::POINT_DISTANCE_MM
        } else {
            tcfcal::sim::technician::POINT_DISTANCE_MM
        };
        let target = beam.point + beam.direction.into_inner() * along;
        // The X beam runs along base x, the Y beam nearly along y: the technician jogs y
        // across X and x across Y.
        let across_axis = if point < 2 { 1 } else { 0 };
        let mut across = nalgebra::Vector3::zeros();
        across[across_axis] = 1.0;
        // Lateral pass: pin vertical, tip 3 mm below the beam, from one side to the other
        // and back.
        let lift = nalgebra::Vector3::z() * (target.z + pin_length + 30.0 - flange_now(&model).z);
        jog_by(&mut model, &worker, lift.into());
        turn_pin(&mut model, &worker, PinAttitude::Vertical);
        let start =
            target.coords - across * AROUND_MM + nalgebra::Vector3::z() * (pin_length - 3.0);
        let start_above = start + nalgebra::Vector3::z() * 33.0;
        jog_to(&mut model, &worker, start_above);
        jog_to(&mut model, &worker, start);
        model.on_intent(
            Intent::SelectManualPass {
                point: tcfcal::geometry::JogPoint::ALL[point],
                pass: ManualPass::Lateral,
            },
            NOW,
        );
        jog_by(&mut model, &worker, (across * 2.0 * AROUND_MM).into());
        jog_by(&mut model, &worker, (-across * 2.0 * AROUND_MM).into());
        assert!(model.on_intent(Intent::CaptureManualPass, NOW).is_empty());
        assert!(model.messages.error.is_none(), "{:?}", model.messages.error);
        assert_eq!(model.commissioning.manual.pass, ManualPass::Vertical);
        // Vertical pass: up, turn the pin horizontal across the beam, its middle over the
        // point, and down through the beam and back up.
        jog_by(&mut model, &worker, [0.0, 0.0, 40.0]);
        let attitude = if point < 2 {
            PinAttitude::AlongY
        } else {
            PinAttitude::AlongX
        };
        turn_pin(&mut model, &worker, attitude);
        let above =
            target.coords - across * (pin_length / 2.0) + nalgebra::Vector3::z() * AROUND_MM;
        jog_to(&mut model, &worker, above);
        jog_by(&mut model, &worker, [0.0, 0.0, -2.0 * AROUND_MM]);
        jog_by(&mut model, &worker, [0.0, 0.0, 2.0 * AROUND_MM]);
        let effects = model.on_intent(Intent::CaptureManualPass, NOW);
        assert!(model.messages.error.is_none(), "{:?}", model.messages.error);
        if point == 3 {
            // The commissioning by hand is recorded like the automatic sweep's (issue 21).
            let [Effect::Record(record)] = effects.as_slice() else {
                panic!("the manual commissioning is not recorded: {effects:?}");
            };
            assert_eq!(record.entry.kind, tcfcal::history::EntryKind::Commissioning);
            assert!(
                record.entry.note.starts_with("captured by hand"),
                "{}",
                record.entry.note
            );
        } else {
            assert!(effects.is_empty(), "{effects:?}");
        }
        // The captured point lies on the true beam line.
        let p = model
            .commissioning
            .manual
            .point(tcfcal::geometry::JogPoint::ALL[point])
            .expect("both passes");
        let off =
            (p - beam.point) - beam.direction.into_inner() * (p - beam.point).dot(&beam.direction);
        assert!(
            off.norm() < 0.03,
            "point {point} is {:.4} mm off its beam",
            off.norm()
        );
    }
    let manual = model
        .commissioning
        .sensor
        .clone()
        .expect("the frame from the manual points");
    let origin_truth = truth.base_from_sensor * Point3::origin();
    let origin_error = (manual.frame.origin() - origin_truth).norm();
    let epsilon_error = (manual.frame.epsilon_rad - truth.epsilon_rad)
        .to_degrees()
        .abs();
    // The edges are captured in motion, between samples 0.01 mm apart at the jog speed of
    // 5 mm/s and 500 Hz, whatever the jog step; the latency cancels there and back. What is
    // left is the scenario's path noise (σ 0.01 mm): a point to about 0.01 mm, ε from points
    // 50 mm apart to about 0.02° (1σ). The tolerances are some 3σ.
    eprintln!("manual: origin off by {origin_error:.4} mm, ε off by {epsilon_error:.4}°");
    assert!(origin_error < 0.05, "origin off by {origin_error} mm");
    assert!(epsilon_error < 0.05, "ε off by {epsilon_error}°");

    // The automatic sweep on the same cell gives nearly the same frame; it starts with the
    // pin vertical, as a technician is told to leave it.
    jog_by(&mut model, &worker, [0.0, 0.0, 60.0]);
    turn_pin(&mut model, &worker, PinAttitude::Vertical);
    act(
        &mut model,
        &worker,
        Intent::StartCommissioning,
        Duration::from_secs(120),
    );
    // One sensor commissioned twice: the frames agree within their uncertainty, so the new
    // one is taken without a question.
    assert!(model.frame_change.is_none(), "{:?}", model.frame_change);
    let automatic = model
        .commissioning
        .sensor
        .clone()
        .expect("the automatic frame");
    let between = (automatic.frame.origin() - manual.frame.origin()).norm();
    let epsilon_between = (automatic.frame.epsilon_rad - manual.frame.epsilon_rad)
        .to_degrees()
        .abs();
    eprintln!("manual vs automatic: origin {between:.4} mm, ε {epsilon_between:.4}°");
    assert!(between < 0.05, "{between}");
    assert!(epsilon_between < 0.05, "{epsilon_between}");

    // Redo forgets one point's passes only.
    use tcfcal::geometry::JogPoint;
    model.on_intent(Intent::RedoManualPoint(JogPoint::C), NOW);
    assert!(model.commissioning.manual.point(JogPoint::C).is_none());
    assert!(model.commissioning.manual.point(JogPoint::B).is_some());
    assert_eq!(
        (
            model.commissioning.manual.point,
            model.commissioning.manual.pass
        ),
        (JogPoint::C, ManualPass::Lateral)
    );
    // Capturing with no pass through the beam says what to do.
    assert!(model.on_intent(Intent::CaptureManualPass, NOW).is_empty());
    assert!(
        model
            .messages
            .error
            .as_deref()
            .unwrap_or("")
            .contains("no whole pass through the Y beam for C")
    );
}

#[test]
fn the_oblique_correction_switch_reaches_the_plan() {
    let mut model = Model::new();
    let worker = Worker::spawn(|| {});
    model.on_intent(Intent::ChooseCell(fast_cell()), NOW);
    act(
        &mut model,
        &worker,
        Intent::Connect,
        Duration::from_secs(10),
    );
    act(
        &mut model,
        &worker,
        Intent::StartCommissioning,
        Duration::from_secs(60),
    );
    let on = model.plan(CalibrationKind::Reference).expect("plan");
    assert!(on.settings.oblique_correction);
    assert_eq!(on.analysis_frame(), on.frame);
    model.on_intent(Intent::SetObliqueCorrection(false), NOW);
    assert!(model.unsaved);
    let off = model.plan(CalibrationKind::Reference).expect("plan");
    assert!(!off.settings.oblique_correction);
    // Off: the measurements are read with square beams, the motions planned as before.
    let square = off.analysis_frame();
    assert_eq!(square.epsilon_rad, std::f64::consts::FRAC_PI_2);
    assert!((square.y_beam_direction.dot(&on.frame.y_axis()) - 1.0).abs() < 1e-12);
    assert_eq!(off.frame, on.frame);
    assert_eq!(
        tcfcal::procedure::preview_circles(&off),
        tcfcal::procedure::preview_circles(&on)
    );
}

fn history_row(tool: &str, trace: tcfcal::history::TraceState) -> HistoryRow {
    use tcfcal::history::{Entry, EntryKind, TraceState, Verdict};
    let entry = Entry {
        run_id: None,
        kind: EntryKind::Check,
        time_unix_s: 1_000,
        cell: String::new(),
        sensor: String::new(),
        tool: tool.into(),
        estimator: None,
        flange_from_tool: None,
        deviation_position_mm: Some(0.05),
        deviation_axis_deg: Some(0.1),
        change_position_mm: Some(0.02),
        change_axis_deg: Some(0.03),
        tolerance_mm: Some(0.1),
        tolerance_deg: Some(0.25),
        verdict: Verdict::Within,
        repeat_runs: None,
        repeatability_mm: None,
        note: String::new(),
        trace: match &trace {
            TraceState::Present(p) | TraceState::Missing(p) => Some(p.clone()),
            TraceState::None | TraceState::InPlant => None,
        },
        trace_in_plant: false,
        error: None,
        software: "test".into(),
    };
    HistoryRow { entry, trace }
}

#[test]
fn the_history_screen_loads_and_opens_traces_through_effects() {
    use std::path::PathBuf;
    use tcfcal::history::TraceState;
    let mut model = Model::new();
    assert_eq!(
        model.on_intent(Intent::Navigate(Screen::History), NOW),
        vec![Effect::LoadHistory]
    );
    let present = PathBuf::from("/data/traces/a.json");
    let missing = PathBuf::from("/data/traces/b.json");
    model.history.loaded(
        "h.sqlite".into(),
        vec![
            history_row("torch", TraceState::Present(present.clone())),
            history_row("nozzle", TraceState::Missing(missing.clone())),
            history_row("nozzle", TraceState::None),
        ],
    );
    // The newest run's tool is picked first.
    assert_eq!(model.history.tool.as_deref(), Some("nozzle"));
    assert_eq!(model.history.tools(), vec!["nozzle", "torch"]);
    let of_nozzle: Vec<usize> = model
        .history
        .rows_of_tool()
        .iter()
        .map(|(i, _)| *i)
        .collect();
    assert_eq!(of_nozzle, vec![1, 2]);
    model.on_intent(Intent::PickHistoryTool("torch".into()), NOW);
    assert_eq!(model.history.rows_of_tool().len(), 1);

    // A missing trace or none is a message; nothing is opened and the screen stays.
    assert!(model.on_intent(Intent::OpenHistoryTrace(1), NOW).is_empty());
    assert!(
        model
            .messages
            .error
            .as_deref()
            .unwrap_or("")
            .contains("missing")
    );
    assert!(model.on_intent(Intent::OpenHistoryTrace(2), NOW).is_empty());
    assert!(model.on_intent(Intent::OpenHistoryTrace(9), NOW).is_empty());
    assert_eq!(model.screen, Screen::History);
    assert_eq!(
        model.on_intent(Intent::OpenHistoryTrace(0), NOW),
        vec![Effect::OpenTraceFile(present)]
    );
    assert_eq!(model.screen, Screen::Troubleshoot);
}

#[test]
fn a_connected_idle_robot_wakes_the_window_at_a_modest_rate_and_a_beam_change_shows() {
    // Issue 13: connected and idle, the worker woke the window at its idle poll's 20 Hz and
    // the window drew 60 frames in 3 s for a robot standing still (about 70 % of a core
    // under software OpenGL). A still robot is shown at 2 Hz; a change still gets through.
    use std::sync::Arc;
    use std::sync::atomic::{AtomicUsize, Ordering};
    let wakes = Arc::new(AtomicUsize::new(0));
    let counter = wakes.clone();
    let worker = Worker::spawn(move || {
        counter.fetch_add(1, Ordering::SeqCst);
    });
    let mut model = Model::new();
    // The app's own default cell at real time: its reported pose jitters by 0.015 mm, which
    // must not count as a change. (The 10 kHz `ideal` cell at 20x is 200,000 samples a
    // second to simulate: on a busy machine the idle worker fell seconds behind.)
    model.on_intent(
        Intent::ChooseCell(CellChoice::Virtual {
            scenario: "ur10e-nominal".into(),
            seed: 3,
            speed_factor: Some(1.0),
        }),
        NOW,
    );
    act(
        &mut model,
        &worker,
        Intent::Connect,
        Duration::from_secs(30),
    );
    assert!(model.cell.connected.is_some(), "{:?}", model.messages.error);

    let watch = |model: &mut Model, for_s: f64| {
        let start = Instant::now();
        while start.elapsed().as_secs_f64() < for_s {
            for event in worker.drain() {
                model.on_event(event, NOW);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    };
    let before = wakes.load(Ordering::SeqCst);
    watch(&mut model, 3.0);
    let woken = wakes.load(Ordering::SeqCst) - before;
    // 2 Hz for 3 s is 6; a busy machine only polls less often.
    assert!(
        woken <= 8,
        "woken {woken} times in 3 s for a robot standing still"
    );
    // The model still has the latest status, not one 0.5 s old.
    assert!(model.cell.status.is_some());

    // A dirty lens blocks the X beam at rest: the window is told, and shows it blocked.
    worker
        .send(Command::SetFaults(InjectedFaults {
            dirty_lens: [true, false],
            ..InjectedFaults::default()
        }))
        .expect("worker alive");
    let before = wakes.load(Ordering::SeqCst);
    let start = Instant::now();
    while wakes.load(Ordering::SeqCst) == before || !model.cell.beams.is_some_and(|(_, b)| b[0]) {
        assert!(
            start.elapsed() < crate::hang_guard(Duration::from_secs(2)),
            "the blocked beam was not shown: {:?}",
            model.cell.beams
        );
        for event in worker.drain() {
            model.on_event(event, NOW);
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn every_log_line_carries_the_time_of_day() {
    // Issue 13: the log had no times, so a troubleshooter could not match it with the robot's
    // own log or the history.
    // Issue 20: the time is the one the intent or event came with (the model reads no
    // clock), here 2026-01-01 01:02:03 UTC and a second later.
    let at = 1_767_229_323;
    let mut model = Model::new();
    let _ = model.on_intent(Intent::StartCommissioning, at);
    let _ = model.on_event(Event::Log("from the worker".into()), at + 1);
    assert!(
        model.messages.log[0].starts_with("01:02:03 UTC  refused: "),
        "{:?}",
        model.messages.log
    );
    assert_eq!(model.messages.log[1], "01:02:04 UTC  from the worker");
}

#[test]
fn the_preview_is_the_path_the_robot_then_takes_for_a_tilted_and_an_offset_tcf() {
    // Issue 13: after accepting a TCF tilted 2°, the dashed circle was drawn about 6 mm from
    // where the robot then circled (the flange's circle, not the tool point's). The drawn
    // preview is compared with the tool point's path the run records, the path the live
    // plot draws.
    let mut model = Model::new();
    let worker = Worker::spawn(|| {});
    model.on_intent(Intent::ChooseCell(fast_cell()), NOW);
    act(
        &mut model,
        &worker,
        Intent::Connect,
        Duration::from_secs(10),
    );
    for intent in [Intent::StartCommissioning, Intent::StartReference] {
        act(&mut model, &worker, intent, Duration::from_secs(60));
    }
    let reference = model
        .calibrate
        .reference
        .as_ref()
        .unwrap_or_else(|| panic!("no reference: {:?}", model.messages.error))
        .flange_from_tool;
    let tilted = reference * Isometry3::rotation(nalgebra::Vector3::x() * 2f64.to_radians());
    let offset = Isometry3::translation(2.0, -1.5, 0.0) * reference;
    for (what, tcf) in [("tilted 2°", tilted), ("offset 2.5 mm", offset)] {
        // The robot's program holds it (as after Apply): the circles are planned for it.
        model.calibrate.published = Some(Publication {
            tcf,
            sequence: 1,
            read_back: true,
            site: model.site(),
        });
        let drawn = tcfcal::ui::plots::preview_paths(&model, &model.preview());
        assert_eq!(
            drawn.len(),
            1,
            "{what}: a full calibration previews its search circle"
        );
        let drawn = &drawn[0];
        act(
            &mut model,
            &worker,
            Intent::StartCalibration,
            Duration::from_secs(60),
        );
        let circle = model
            .live
            .steps
            .iter()
            .find(|s| s.circle)
            .unwrap_or_else(|| panic!("{what}: no circle ran: {:?}", model.messages.error));
        let over_s = circle.over_s.expect("the circle ended");
        let path: Vec<[f64; 2]> = model
            .live
            .samples
            .iter()
            .filter(|s| s.time_s > circle.sent_s && s.time_s <= over_s)
            .map(|s| [s.point_mm[0], s.point_mm[1]])
            .collect();
        assert!(
            path.len() > 100,
            "{what}: {} samples on the circle",
            path.len()
        );
        // Each recorded point's distance to the drawn polyline (120 chords of a circle of
        // about 10 mm: 0.003 mm from the arc).
        let to_drawn = |p: &[f64; 2]| {
            drawn
                .windows(2)
                .map(|w| {
                    let (a, b) = (w[0], w[1]);
                    let ab = [b[0] - a[0], b[1] - a[1]];
                    let ap = [p[0] - a[0], p[1] - a[1]];
                    let t = ((ap[0] * ab[0] + ap[1] * ab[1]) / (ab[0] * ab[0] + ab[1] * ab[1]))
                        .clamp(0.0, 1.0);
                    ((ap[0] - t * ab[0]).powi(2) + (ap[1] - t * ab[1]).powi(2)).sqrt()
                })
                .fold(f64::INFINITY, f64::min)
        };
        let worst = path.iter().map(to_drawn).fold(0.0, f64::max);
        println!("{what}: the recorded path is at most {worst:.4} mm from the preview");
        assert!(
            worst < 0.02,
            "{what}: the robot's path is up to {worst:.3} mm from the drawn preview"
        );
    }
}

/// Commissions and calibrates the reference on `choice`, fast-forward.
fn commissioned_with_reference(choice: CellChoice) -> (Model, Worker) {
    let mut model = Model::new();
    let worker = Worker::spawn(|| {});
    model.on_intent(
        Intent::SetIdentifiers(Identifiers {
            cell: "line 3".into(),
            sensor: "S-17".into(),
            tool: "nozzle G2".into(),
        }),
        NOW,
    );
    model.on_intent(Intent::ChooseCell(choice), NOW);
    act(
        &mut model,
        &worker,
        Intent::Connect,
        Duration::from_secs(10),
    );
    act(
        &mut model,
        &worker,
        Intent::StartCommissioning,
        Duration::from_secs(60),
    );
    act(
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
    (model, worker)
}

/// Issue 13 point 7: a renamed tool does not run against the old tool's reference unasked.
/// Drop forgets the reference (the frame stays: the sensor is the same); Keep carries both
/// to the new name and the check runs and is recorded under it.
#[test]
fn a_renamed_tool_asks_whether_to_keep_or_drop_its_reference() {
    let (mut model, worker) = commissioned_with_reference(fast_cell());
    let reference_for = model
        .calibrate
        .reference
        .as_ref()
        .unwrap()
        .measured_for
        .clone();
    assert_eq!(reference_for.tool, "nozzle G2");
    assert_eq!(reference_for.site, "the virtual cell ideal, seed 3");
    assert!(!model.screen_measured_elsewhere(Screen::Reference));
    let mut renamed = model.cell.identifiers.clone();
    renamed.tool = "nozzle G3".into();
    model.on_intent(Intent::SetIdentifiers(renamed), NOW);
    assert!(model.screen_measured_elsewhere(Screen::Reference));
    assert!(!model.screen_measured_elsewhere(Screen::Commissioning));

    // Start asks first; nothing is sent.
    let mut dropping = model.clone();
    assert!(dropping.on_intent(Intent::StartCalibration, NOW).is_empty());
    assert!(!dropping.is_running());
    let asked = dropping.measured_elsewhere.clone().expect("asked");
    assert!(
        asked
            .question
            .contains("\u{201c}nozzle G2\u{201d} renamed \u{201c}nozzle G3\u{201d}"),
        "{}",
        asked.question
    );
    assert!(
        !asked.question.contains("sensor frame"),
        "{}",
        asked.question
    );
    assert!(
        dropping
            .on_intent(Intent::AnswerMeasuredElsewhere(KeepOrDrop::Drop), NOW)
            .is_empty()
    );
    assert!(dropping.calibrate.reference.is_none());
    assert!(
        dropping.commissioning.sensor.is_some(),
        "the sensor frame stays"
    );
    assert!(dropping.on_intent(Intent::StartCalibration, NOW).is_empty());
    assert!(dropping.measured_elsewhere.is_none());
    assert!(
        dropping
            .messages
            .error
            .as_deref()
            .unwrap_or("")
            .contains("reference"),
        "{:?}",
        dropping.messages.error
    );

    // Cancel changes nothing; Keep rebinds and starts the calibration asked for.
    assert!(model.on_intent(Intent::StartCalibration, NOW).is_empty());
    assert!(
        model
            .on_intent(Intent::AnswerMeasuredElsewhere(KeepOrDrop::Cancel), NOW)
            .is_empty()
    );
    assert!(model.calibrate.reference.is_some() && model.measured_elsewhere.is_none());
    assert!(model.on_intent(Intent::StartCalibration, NOW).is_empty());
    let effects = model.on_intent(Intent::AnswerMeasuredElsewhere(KeepOrDrop::Keep), NOW);
    assert!(
        matches!(
            effects.as_slice(),
            [Effect::Worker(Command::Calibrate { .. })]
        ),
        "{effects:?}"
    );
    assert_eq!(
        model
            .calibrate
            .reference
            .as_ref()
            .unwrap()
            .measured_for
            .tool,
        "nozzle G3"
    );
    carry_out(&mut model, &worker, effects);
    settle(&mut model, &worker, Duration::from_secs(60));
    assert!(model.calibrate.last.is_some(), "{:?}", model.messages.error);
    assert!(!model.screen_measured_elsewhere(Screen::Reference));
}

/// Issue 13 point 7: connecting to another cell asks at once about the frame commissioned on
/// the first one; Drop forgets the frame and the reference measured in it. The cell screen's
/// settings that differ from the connected cell wait for Connect, and say so.
#[test]
fn connecting_to_another_cell_asks_about_the_sensor_frame() {
    let (mut model, worker) = commissioned_with_reference(fast_cell());
    assert!(model.settings_awaiting_connect().is_empty());
    model.on_intent(
        Intent::ChooseCell(CellChoice::Virtual {
            scenario: "ideal".into(),
            seed: 4,
            speed_factor: Some(8.0),
        }),
        NOW,
    );
    assert_eq!(model.settings_awaiting_connect(), ["seed", "speed"]);
    // Until then, what is measured is still for the connected cell.
    assert!(!model.screen_measured_elsewhere(Screen::Commissioning));
    act(
        &mut model,
        &worker,
        Intent::Connect,
        Duration::from_secs(10),
    );
    assert!(model.cell.connected.is_some(), "{:?}", model.messages.error);
    assert!(model.settings_awaiting_connect().is_empty());
    let asked = model.measured_elsewhere.clone().expect("asked at connect");
    assert!(
        asked.question.contains(
            "measured on the virtual cell ideal, seed 3, now the virtual cell ideal, seed 4"
        ),
        "{}",
        asked.question
    );
    assert!(asked.then.is_none());
    assert!(model.screen_measured_elsewhere(Screen::Commissioning));
    model.on_intent(Intent::AnswerMeasuredElsewhere(KeepOrDrop::Drop), NOW);
    assert!(model.commissioning.sensor.is_none());
    assert!(model.calibrate.reference.is_none());
    assert_eq!(
        model.next_step(),
        "Mount the pin and commission the sensor (points A to D)."
    );
}

/// A session keeps what its frame and reference were measured for; a file of an older build
/// that does not say binds them to its own names and cell.
#[test]
fn a_session_keeps_what_its_frame_and_reference_were_measured_for() {
    let (mut model, _worker) = commissioned_with_reference(fast_cell());
    let mut renamed = model.cell.identifiers.clone();
    renamed.sensor = "S-18".into();
    model.on_intent(Intent::SetIdentifiers(renamed), NOW);
    let file = model.session_file();
    let mut opened = Model::new();
    opened.apply_session(&file, "s.json").expect("opens");
    assert_eq!(
        opened
            .commissioning
            .sensor
            .as_ref()
            .unwrap()
            .measured_for
            .sensor,
        "S-17"
    );
    assert!(opened.measured_elsewhere(CalibrationKind::Full).is_some());

    let mut old = file.clone();
    old.commissioning.as_mut().unwrap().measured_for = None;
    old.reference.as_mut().unwrap().measured_for = None;
    let mut opened = Model::new();
    opened.apply_session(&old, "old.json").expect("opens");
    let bound = &opened.calibrate.reference.as_ref().unwrap().measured_for;
    assert_eq!(
        (
            bound.sensor.as_str(),
            bound.tool.as_str(),
            bound.site.as_str()
        ),
        ("S-18", "nozzle G2", "the virtual cell ideal, seed 3")
    );
    assert!(opened.measured_elsewhere(CalibrationKind::Full).is_none());
}

/// Issue 13 point 9: a sensor knocked after its commissioning (the Y beam turned 3° in the
/// beam plane) makes clean edges disagree with the commissioned frame. The message names that
/// cause first and only the criterion that failed: here the residuals (3.7 times what the
/// sampling explains), not the position uncertainty (0.030 mm, within its 0.033 mm).
#[test]
fn a_sensor_knocked_after_commissioning_is_named_as_the_likely_cause() {
    let (mut model, worker) = commissioned_with_reference(fast_cell());
    let effects = model.on_intent(Intent::SetBeamTurn(3.0), NOW);
    carry_out(&mut model, &worker, effects);
    act(
        &mut model,
        &worker,
        Intent::StartCalibration,
        Duration::from_secs(60),
    );
    assert!(model.calibrate.last.is_none(), "a result was given");
    let error = model.messages.error.clone().unwrap_or_default();
    let at = |what: &str| {
        error
            .find(what)
            .unwrap_or_else(|| panic!("no {what:?}: {error}"))
    };
    // The cause and what to do come first, then the failed criterion.
    assert!(
        at("the sensor was probably knocked or moved since it was commissioned")
            < at("commission the sensor again")
    );
    assert!(
        at("commission the sensor again") < at("residuals"),
        "{error}"
    );
    assert!(
        !error.contains("uncertainty"),
        "a criterion that passed: {error}"
    );
    assert!(!error.contains("chatter"), "{error}");
}
