//! The commissioning app through its window (egui_kittest, no GPU): the whole job on the
//! virtual cell at fast-forward, the session saved and reopened, the error paths as the user
//! sees them. kittest checks every interactive widget for an accessible name on each run.

use std::collections::VecDeque;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use egui_kittest::Harness;
use egui_kittest::kittest::{NodeT, Queryable};
use tcfcal::app::{CellChoice, Intent, Screen};
use tcfcal::ui::{DEFAULT_SIZE, Dialogs, StartOptions, TcfcalApp};

mod misleads;
mod plots;

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tcfcal-ui-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

fn harness(dialogs: VecDeque<PathBuf>) -> Harness<'static, TcfcalApp> {
    harness_with_history(dialogs, None)
}

/// The app recording into `history` (`None`: nothing recorded, so no test touches the real
/// data folder).
pub(crate) fn harness_with_history(
    dialogs: VecDeque<PathBuf>,
    history: Option<PathBuf>,
) -> Harness<'static, TcfcalApp> {
    let options = StartOptions {
        cell: CellChoice::Virtual {
            scenario: "ideal".into(),
            seed: 5,
            speed_factor: Some(4.0),
        },
        autosave: None,
        dialogs: Dialogs::Scripted(dialogs),
        history,
    };
    harness_with(options)
}

/// The app as `options` start it, in a window of the default size.
pub(crate) fn harness_with(options: StartOptions) -> Harness<'static, TcfcalApp> {
    let app = TcfcalApp::with_repaint(|| {}, options);
    Harness::builder()
        .with_size(egui::vec2(DEFAULT_SIZE[0], DEFAULT_SIZE[1]))
        .build_ui_state(|ui, app: &mut TcfcalApp| app.frame(ui), app)
}

/// Steps the UI until `done` holds, failing with the app's error after `limit`.
fn wait_until(
    harness: &mut Harness<'_, TcfcalApp>,
    limit: Duration,
    done: impl Fn(&TcfcalApp) -> bool,
) {
    let limit = crate::hang_guard(limit);
    let start = Instant::now();
    loop {
        harness.step();
        if done(harness.state()) {
            harness.run();
            return;
        }
        if let Some(error) = &harness.state().model.messages.error {
            panic!("the app shows an error: {error}");
        }
        assert!(
            start.elapsed() < limit,
            "timed out; log: {:?}",
            harness.state().model.messages.log
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn go_to(harness: &mut Harness<'_, TcfcalApp>, title: &str) {
    // The navigation is drawn before the screen (whose heading has the same words).
    harness
        .get_all_by_label_contains(title)
        .next()
        .expect("a navigation entry")
        .click();
    harness.run();
}

#[test]
fn the_whole_job_through_the_window() {
    let dir = temp_dir("job");
    let session = dir.join("job.tcfcal.json");
    let export = dir.join("result.json");
    let trace = dir.join("run.trace.json");
    let cut = dir.join("cut.trace.json");
    let mut harness = harness(VecDeque::from([
        export.clone(),
        trace.clone(),
        trace.clone(),
        cut.clone(),
        session.clone(),
    ]));
    harness.run();

    // 1 Cell: fast-forward, connect.
    harness
        .get_by_label("Move in (scaled) real time (off: as fast as possible)")
        .click();
    harness.run();
    harness.get_by_label("Connect / test connection").click();
    wait_until(&mut harness, Duration::from_secs(10), |app| {
        app.model.cell.connected.is_some()
    });
    assert!(
        harness
            .query_by_label_contains("Connected: virtual cell")
            .is_some()
    );

    // 2 Commissioning by automatic sweep.
    go_to(&mut harness, "2 Sensor commissioning");
    harness.get_by_label("Start automatic sweep A to D").click();
    wait_until(&mut harness, Duration::from_secs(60), |app| {
        app.model.commissioning.sensor.is_some()
    });
    assert!(harness.query_by_label_contains("origin M").is_some());

    // 3 Perpendicularity: read ε.
    go_to(&mut harness, "3 Perpendicularity");
    let epsilon = harness
        .state()
        .model
        .commissioning
        .sensor
        .as_ref()
        .map(|c| c.perpendicularity.epsilon_deg);
    let shown = format!("ε = {:.3}°", epsilon.unwrap_or_default());
    assert!(harness.query_by_label(&shown).is_some(), "{shown}");
    assert!(harness.query_by_label_contains("arc-minutes").is_some());
    // The verdict carries the figure that decided it, and the limits are shown.
    let check = harness
        .state()
        .model
        .commissioning
        .sensor
        .as_ref()
        .map(|c| c.perpendicularity.clone())
        .expect("commissioned");
    let worst = format!("worst ΔE {:.3} mm", check.worst_delta_e_mm);
    assert!(harness.query_by_label_contains(&worst).is_some(), "{worst}");
    assert!(
        harness
            .query_by_label_contains(&format!(
                "Re-mount the sensor: |ε − 90°| above {:.1}°",
                check.tolerance.max_correctable_deg
            ))
            .is_some()
    );

    // 4 Reference.
    go_to(&mut harness, "4 Reference tool");
    harness.get_by_label("Start reference calibration").click();
    wait_until(&mut harness, Duration::from_secs(60), |app| {
        app.model.calibrate.reference.is_some()
    });
    assert!(harness.query_by_label("Reference stored").is_some());

    // Fault injection on the cell screen.
    go_to(&mut harness, "1 Cell");
    harness.get_by_label("The tool is bent or worn").click();
    harness.run();
    harness.get_by_label("Typical bent nozzle").click();
    harness.run();
    assert!(harness.state().model.cell.faults.tool.is_some());

    // 5 Calibrate: the preview is there before anything moves, then the result.
    go_to(&mut harness, "5 Calibrate / Check");
    assert!(!harness.state().model.preview().is_empty());
    harness.get_by_label("Start").click();
    wait_until(&mut harness, Duration::from_secs(60), |app| {
        app.model.calibrate.last.is_some()
    });
    let last = harness
        .state()
        .model
        .calibrate
        .last
        .clone()
        .expect("a result");
    let error = last
        .error_against_truth()
        .expect("the truth of the virtual cell");
    assert!(error.position_mm < 0.1, "{error:?}");
    assert!(error.axis_deg < 0.2, "{error:?}");
    assert!(harness.query_by_label_contains("p[").is_some());
    assert!(
        harness
            .query_by_label_contains("pose least squares")
            .is_some()
    );
    // Training mode shows the ground truth beside the estimate.
    harness
        .get_by_label("Training mode (show ground truth)")
        .click();
    harness.run();
    assert!(
        harness
            .query_by_label_contains("ground truth TCF")
            .is_some()
    );
    assert!(harness.query_by_label_contains("How it works").is_some());
    let before = if last.report.within_tolerance {
        "Within tolerance"
    } else {
        "Outside tolerance: accept the new TCF"
    };
    assert!(harness.query_by_label_contains(before).is_some());
    // The verdict carries its figures: the change from the robot's TCF and the tolerance.
    let change = last.result.change_from_current;
    let tolerance_mm = harness.state().model.calibrate.settings.tolerance_mm;
    let figures = format!(
        "change from the robot's TCF {:.3} mm {} {:.3} mm",
        change.position_mm,
        if change.position_mm <= tolerance_mm {
            "≤"
        } else {
            ">"
        },
        tolerance_mm
    );
    assert!(
        harness.query_by_label_contains(&figures).is_some(),
        "{figures}"
    );
    harness.get_by_label("Accept as new TCF").click();
    harness.run();
    assert_eq!(
        harness.state().model.calibrate.accepted_tcf,
        Some(last.result.flange_from_tool)
    );
    // The headline says it was accepted, no longer what to do.
    assert!(harness.query_by_label("Accepted as the new TCF").is_some());
    assert!(harness.query_by_label_contains(before).is_none());

    // Export the result as JSON.
    // Below the verdict's notes at 1024 x 700: scrolled to, as the technician does.
    harness.get_by_label("Export result (JSON)").scroll_to_me();
    harness.run();
    harness.get_by_label("Export result (JSON)").click();
    harness.run();
    let text = std::fs::read_to_string(&export).expect("the exported result");
    let report: tcfcal::files::results::CalibrationReport =
        serde_json::from_str(&text).expect("a calibration report");
    assert_eq!(report.tcf.urscript, last.report.tcf.urscript);

    // Troubleshoot: save the run's trace, open it again and analyse it.
    go_to(&mut harness, "6 Troubleshoot");
    harness.get_by_label("Save the last run's trace").click();
    harness.run();
    assert!(trace.exists(), "{:?}", harness.state().model.messages.error);
    harness
        .get_by_label("Open a saved trace and analyse it")
        .click();
    harness.run();
    let analysis = harness
        .state()
        .model
        .troubleshoot
        .analysis
        .clone()
        .unwrap_or_default();
    assert!(analysis.contains("run.trace.json"), "{analysis}");
    assert!(
        harness.state().model.messages.error.is_none(),
        "{:?}",
        harness.state().model.messages.error
    );
    // The opened trace's signals are drawn, named, instead of the last run's.
    let recorded = tcfcal::files::trace::TraceFile::read(&trace)
        .unwrap()
        .recording()
        .unwrap()
        .samples
        .len();
    assert!(
        harness
            .query_by_label(&format!(
                "Opened trace {} ({recorded} samples)",
                trace.display()
            ))
            .is_some()
    );
    assert!(harness.query_by_label_contains("Last run:").is_none());
    harness.get_by_label("Back to the last run").click();
    harness.run();
    assert!(harness.state().model.troubleshoot.opened_trace.is_none());
    assert!(harness.state().model.troubleshoot.analysis.is_none());
    assert!(
        harness
            .query_by_label_contains("Last run: calibration")
            .is_some()
    );
    harness.get_by_label("Analyse the last run again").click();
    harness.run();

    // A trace cut short (a copy interrupted) is refused, naming the file, and the model
    // keeps what it showed: the analysis, the last run and its trace.
    let bytes = std::fs::read(&trace).expect("the saved trace");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).expect("the cut copy");
    let (analysis_before, last_before, trace_before) = {
        let m = &harness.state().model;
        (
            m.troubleshoot.analysis.clone(),
            m.calibrate.last.as_ref().map(|l| l.report.clone()),
            m.troubleshoot.last_trace.clone(),
        )
    };
    harness
        .get_by_label("Open a saved trace and analyse it")
        .click();
    harness.run();
    {
        let m = &harness.state().model;
        let error = m.messages.error.clone().unwrap_or_default();
        assert!(error.contains("cannot be analysed"), "{error}");
        assert!(error.contains("cut.trace.json"), "{error}");
        assert_eq!(m.troubleshoot.analysis, analysis_before);
        assert_eq!(
            m.calibrate.last.as_ref().map(|l| l.report.clone()),
            last_before
        );
        assert_eq!(m.troubleshoot.last_trace, trace_before);
    }
    assert_eq!(
        std::fs::read(&cut).expect("still there").len(),
        bytes.len() / 2
    );

    // Save the session, then open it in a new window.
    harness.get_by_label("Save session...").click();
    harness.run();
    assert!(
        session.exists(),
        "{:?}",
        harness.state().model.messages.error
    );
    assert!(!harness.state().model.unsaved);

    let resaved = dir.join("resaved.tcfcal.json");
    let mut reopened = self::harness(VecDeque::from([session.clone(), resaved.clone()]));
    reopened.run();
    reopened.get_by_label("Open session...").click();
    reopened.run();
    let model = &reopened.state().model;
    assert!(model.messages.error.is_none(), "{:?}", model.messages.error);
    assert!(model.commissioning.sensor.is_some());
    assert!(model.calibrate.reference.is_some());
    let reopened_tcf = model.calibrate.accepted_tcf.expect("the accepted TCF");
    let change =
        tcfcal::geometry::TcfDeviation::between(&reopened_tcf, &last.result.flange_from_tool);
    assert!(
        change.position_mm < 1e-9 && change.axis_deg < 1e-9,
        "{change:?}"
    );
    // The opened session shows its last result (as the user guide says), marked as not
    // measured now, and saving it again keeps it (it was dropped on open).
    assert_eq!(model.calibrate.opened_result.as_ref(), Some(&last.report));
    go_to(&mut reopened, "5 Calibrate / Check");
    assert!(
        reopened
            .query_by_label_contains("Last result of the opened session")
            .is_some()
    );
    assert!(
        reopened
            .query_by_label_contains(&last.report.tcf.urscript)
            .is_some()
    );
    reopened.get_by_label("Save session...").click();
    reopened.run();
    let text = std::fs::read_to_string(&resaved).expect("saved again");
    let again = tcfcal::session::SessionFile::parse(&text, "resaved").expect("parses");
    assert_eq!(again.last_result.as_ref(), Some(&last.report));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_corrupt_session_file_is_refused_with_a_message() {
    let dir = temp_dir("corrupt");
    let path = dir.join("broken.json");
    std::fs::write(&path, "{ this is not a session").expect("write");
    let mut harness = harness(VecDeque::from([path]));
    harness.run();
    harness.get_by_label("Open session...").click();
    harness.run();
    let error = harness
        .state()
        .model
        .messages
        .error
        .clone()
        .unwrap_or_default();
    assert!(error.contains("not a tcfcal session"), "{error}");
    assert!(
        harness
            .query_by_label_contains("not a tcfcal session")
            .is_some()
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn every_screen_renders_and_names_its_widgets() {
    let mut harness = harness(VecDeque::new());
    for screen in Screen::ALL {
        go_to(&mut harness, screen.title());
        assert_eq!(harness.state().model.screen, screen);
        // The Stop button is on every screen.
        assert!(harness.query_by_label("STOP").is_some());
    }
    // The manual capture's widgets (folded away at first) have names too.
    go_to(&mut harness, "2 Sensor commissioning");
    harness
        .get_by_label("Manual: jog the pin and capture the beam edges")
        .click();
    harness.run();
    assert!(harness.query_by_label("Capture A lateral").is_some());
    assert!(harness.query_by_label("Pin horizontal along y").is_some());
    // The UR form too.
    go_to(&mut harness, "1 Cell");
    harness.get_by_label("UR robot").click();
    harness.run();
    assert!(harness.query_by_label("Teach A here").is_some());
    assert!(harness.query_by_label("Load stations file...").is_some());
}

/// Clicks the "Continue" of the tool-change question once it shows, after `change` (the
/// trainer doing by hand what the app asked).
fn continue_after(harness: &mut Harness<'_, TcfcalApp>, asked: &str, change: impl FnOnce()) {
    let start = Instant::now();
    while harness.state().model.tool_change.is_none() {
        harness.step();
        assert!(
            start.elapsed() < Duration::from_secs(5),
            "no tool-change question; error {:?}",
            harness.state().model.messages.error
        );
    }
    harness.run();
    assert!(
        harness.query_all_by_label_contains(asked).next().is_some(),
        "{asked}"
    );
    // Nothing moves while the question waits.
    assert!(!harness.state().model.is_running());
    change();
    harness.get_by_label("Continue").click();
    harness.run();
}

#[test]
fn the_job_on_a_ur_robot_through_the_window() {
    use tcfcal::geometry::TcfDeviation;
    use tcfcal::sim::technician::{self, Technician};
    use tcfcal::sim::{Mounted, Scenario, ToolFault};
    use tcfcal::virtual_controller::{ControllerOptions, VirtualController};

    const SCENARIO: &str = "ur10e-nominal";
    const SEED: u64 = 21;
    let scenario = Scenario::load(SCENARIO).expect("scenario");
    let mut options = ControllerOptions::for_tests(SCENARIO, SEED);
    // Twice real time: at 4x a half-second stall of this debug build on a busy machine is two
    // seconds of robot time, the limit a sent motion has to start.
    options.speed_factor = 2.0;
    let controller = VirtualController::start(&options).expect("controller");
    let truth = controller.ground_truth_for_tests_and_training();
    // What the technician knows: the wiring, the pin, the taught TCF, the jog stations.
    let pin = technician::pin_geometry(&scenario);
    let dir = temp_dir("ur");
    let stations_path = dir.join("stations.json");
    let stations = Technician::new(SEED).jog_stations(&truth, &pin);
    tcfcal::files::stations::write(&stations_path, &stations, "jogged in the test")
        .expect("stations file");
    let a = controller.addrs();
    let setup = tcfcal::app::UrSetup {
        address: String::new(),
        rtde_port: a.rtde.port(),
        dashboard_port: a.dashboard.port(),
        secondary_port: a.secondary.port(),
        primary_port: a.primary.port(),
        x_beam_input: scenario.sensor.x_beam_input,
        y_beam_input: scenario.sensor.y_beam_input,
        active_low: scenario.sensor.active_low,
        taught_tcf: tcfcal::ur::pendant::format_pose(&truth.flange_from_tool_good),
        tool_diameter_mm: 2.0 * (technician::half_width_guess(&scenario) - 0.5),
        pin_diameter_mm: pin.diameter_mm,
        pin_length_mm: pin.length_mm,
        stations: [None; 4],
        // A shared test machine: a slow moment must not trip the watchdog.
        watchdog_ms: 500.0,
        sensor_body: Default::default(),
    };
    let mut harness = harness_with(StartOptions {
        cell: CellChoice::Ur(Box::new(setup)),
        autosave: None,
        dialogs: Dialogs::Scripted(VecDeque::from([stations_path])),
        history: None,
    });
    harness.run();

    // 1 Cell: the form says what is missing; type the address, load the stations, connect.
    assert!(
        harness
            .query_by_label_contains("To fix: Robot address")
            .is_some()
    );
    harness.get_by_label("Robot address").click();
    harness.run();
    harness.get_by_label("Robot address").type_text("127.0.0.1");
    harness.run();
    assert!(harness.query_by_label_contains("To fix:").is_none());
    harness.get_by_label("Load stations file...").click();
    harness.run();
    assert!(harness.query_by_label_contains("not taught").is_none());
    harness.get_by_label("Connect / test connection").click();
    wait_until(&mut harness, Duration::from_secs(20), |app| {
        app.model.cell.connected.is_some()
            && app.model.cell.status.is_some_and(|s| s.rate_hz.is_some())
    });
    // The RTDE rate of an e-Series controller, measured in robot time.
    let rate = harness.state().model.cell.status.and_then(|s| s.rate_hz);
    assert!(rate.is_some_and(|r| (r - 500.0).abs() < 25.0), "{rate:?}");
    for shown in [
        "UR10",
        "5.11.1.108318",
        "RUNNING",
        "NORMAL",
        "Now: robot running",
    ] {
        assert!(
            harness.query_all_by_label_contains(shown).next().is_some(),
            "{shown} is not shown"
        );
    }
    assert!(
        harness
            .query_by_label_contains("X beam: no signal")
            .is_none()
    );
    assert!(harness.query_by_label_contains("samples/s").is_some());

    // 2 Commissioning over RTDE, after the pin is mounted by hand.
    go_to(&mut harness, "2 Sensor commissioning");
    harness.get_by_label("Start automatic sweep A to D").click();
    harness.run();
    continue_after(&mut harness, "Mount the calibration pin", || {
        controller.mount(Mounted::Pin)
    });
    wait_until(&mut harness, Duration::from_secs(120), |app| {
        app.model.commissioning.sensor.is_some()
    });
    let commissioned = harness
        .state()
        .model
        .commissioning
        .sensor
        .clone()
        .expect("frame");
    let origin_error =
        (commissioned.frame.origin() - truth.base_from_sensor * nalgebra::Point3::origin()).norm();
    let epsilon_error_deg = (commissioned.frame.epsilon_rad - truth.epsilon_rad)
        .to_degrees()
        .abs();
    eprintln!("over UR: origin off by {origin_error:.4} mm, ε off by {epsilon_error_deg:.4}°");
    assert!(origin_error < 0.05, "origin off by {origin_error} mm");
    assert!(epsilon_error_deg < 0.05, "ε off by {epsilon_error_deg}°");

    // 4 Reference calibration with the good tool.
    go_to(&mut harness, "4 Reference tool");
    harness.get_by_label("Start reference calibration").click();
    harness.run();
    continue_after(&mut harness, "known-good state", || {
        controller.mount(Mounted::Tool)
    });
    wait_until(&mut harness, Duration::from_secs(180), |app| {
        app.model.calibrate.reference.is_some()
    });
    let reference = harness
        .state()
        .model
        .calibrate
        .reference
        .clone()
        .expect("reference");
    let error = TcfDeviation::between(&reference.flange_from_tool, &truth.flange_from_tool_good);
    eprintln!("reference over UR: {error:?}");
    assert!(
        error.position_mm < 0.05 && error.axis_deg < 0.1,
        "{error:?}"
    );

    // 5 Calibrate the bent tool, then apply the result to the robot's program.
    go_to(&mut harness, "5 Calibrate / Check");
    harness.get_by_label("Start").click();
    harness.run();
    continue_after(&mut harness, "Mount the tool as it is now", || {
        controller.set_tool_fault(Some(ToolFault {
            lateral_offset_mm: [1.0, -0.5],
            tilt_deg: 1.5,
            tilt_azimuth_deg: 60.0,
            length_change_mm: -0.8,
        }))
    });
    wait_until(&mut harness, Duration::from_secs(180), |app| {
        app.model.calibrate.last.is_some()
    });
    let bent = controller
        .ground_truth_for_tests_and_training()
        .flange_from_tool;
    let last = harness
        .state()
        .model
        .calibrate
        .last
        .clone()
        .expect("a result");
    assert!(last.truth.is_none(), "a robot has no ground truth");
    let error = TcfDeviation::between(&last.result.flange_from_tool, &bent);
    eprintln!("bent tool over UR: {error:?}");
    assert!(error.position_mm < 0.1 && error.axis_deg < 0.2, "{error:?}");
    harness.get_by_label("Apply to robot").click();
    let start = Instant::now();
    while !harness
        .state()
        .model
        .messages
        .log
        .iter()
        .any(|l| l.contains("the robot's TCF registers hold TCF"))
    {
        harness.step();
        assert!(start.elapsed() < Duration::from_secs(5), "not published");
        std::thread::sleep(Duration::from_millis(5));
    }
    assert_eq!(
        harness.state().model.calibrate.accepted_tcf,
        Some(last.result.flange_from_tool)
    );
    // The screen says what Apply did, as the controller reported it back (issue 21).
    harness.run();
    assert!(
        harness
            .query_all_by_label_contains("Applied: the robot's TCF registers hold it (publication")
            .next()
            .is_some()
    );
    assert!(harness.state().model.accepted_not_applied().is_none());
    // What the robot program reads: the registers, µm and µrad (give the RTDE cycle time).
    std::thread::sleep(Duration::from_millis(100));
    let read = |r: tcfcal::ur::registers::Register| {
        controller
            .input_int_register(usize::from(r.index))
            .expect("register")
    };
    let want = tcfcal::ur::pendant::values_of_pose(&last.result.flange_from_tool);
    for (i, r) in tcfcal::ur::registers::TCF.into_iter().enumerate() {
        let value = f64::from(read(r)) / if i < 3 { 1000.0 } else { 1e6 };
        let resolution = if i < 3 { 0.0005 } else { 5e-7 };
        assert!(
            (value - want[i]).abs() <= resolution,
            "{}: {value} vs {}",
            r.key,
            want[i]
        );
    }
    assert_ne!(read(tcfcal::ur::registers::IN_TCF_SEQ), 0);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn runs_are_recorded_and_the_history_opens_a_trace() {
    let dir = temp_dir("history");
    let _ = std::fs::remove_dir_all(&dir);
    let db = dir.join("history.sqlite");
    let mut harness = harness_with_history(VecDeque::new(), Some(db.clone()));
    harness.run();
    let ctx = harness.ctx.clone();
    let ids = tcfcal::app::Identifiers {
        cell: "cell 7".into(),
        sensor: "XL-9".into(),
        tool: "torch T3".into(),
    };
    let script = [
        Intent::SetIdentifiers(ids),
        // As fast as the computer can.
        Intent::ChooseCell(CellChoice::Virtual {
            scenario: "ideal".into(),
            seed: 5,
            speed_factor: None,
        }),
        Intent::Connect,
        Intent::StartCommissioning,
        Intent::StartReference,
        Intent::SetToolFault(Some(tcfcal::sim::ToolFault {
            lateral_offset_mm: [1.0, 0.5],
            tilt_deg: 1.5,
            tilt_azimuth_deg: 60.0,
            length_change_mm: -0.5,
        })),
        Intent::StartCalibration,
    ];
    for intent in script {
        harness.state_mut().apply(&ctx, intent);
        wait_until(&mut harness, Duration::from_secs(60), |app| {
            !app.model.is_running()
        });
    }
    let last = harness
        .state()
        .model
        .calibrate
        .last
        .clone()
        .expect("a calibration");

    // Read independently of the app: three runs of the tool, the figures the app showed.
    let rows = tcfcal::history::HistoryDb::open(&db)
        .unwrap()
        .entries(&tcfcal::history::Filter::tool("torch T3"))
        .unwrap();
    let kinds: Vec<_> = rows.iter().map(|r| r.kind.name()).collect();
    assert_eq!(kinds, ["commissioning", "reference", "calibration"]);
    assert!(
        rows.iter()
            .all(|r| r.cell == "cell 7" && r.sensor == "XL-9")
    );
    assert_eq!(
        rows[2].deviation_position_mm,
        Some(last.report.deviation_from_reference.position_mm)
    );
    assert_eq!(rows[2].flange_from_tool, Some(last.result.flange_from_tool));
    let reference = harness
        .state()
        .model
        .calibrate
        .reference
        .clone()
        .expect("reference");
    assert_eq!(rows[1].flange_from_tool, Some(reference.flange_from_tool));
    assert!(
        rows.iter()
            .all(|r| r.trace.as_ref().is_some_and(|t| t.is_file()))
    );

    // The History screen shows the rows; the calibration's trace opens in troubleshoot.
    go_to(&mut harness, "History");
    assert_eq!(harness.state().model.screen, Screen::History);
    assert!(harness.query_by_label("torch T3").is_some());
    assert!(harness.query_by_label("commissioning").is_some());
    assert!(harness.query_by_label("reference").is_some());
    assert!(harness.query_by_label("calibration").is_some());
    // The deviation from the reference and the change from the TCF in use (what the verdict
    // judged) each have their column; here they may show the same figure.
    for figure in [
        &last.report.deviation_from_reference,
        &last.report.change_from_current,
    ] {
        let shown = format!(
            "{} mm, {}°",
            tcfcal::files::results::num(figure.position_mm, 0, 4),
            tcfcal::files::results::num(figure.axis_deg, 0, 4)
        );
        assert!(
            harness.query_all_by_label(&shown).next().is_some(),
            "{shown}"
        );
    }
    let trace = rows[2].trace.clone().unwrap();
    let name = trace.file_name().unwrap().to_string_lossy().into_owned();
    harness.get_by_label(&name).click();
    harness.run();
    let model = &harness.state().model;
    assert!(model.messages.error.is_none(), "{:?}", model.messages.error);
    assert_eq!(model.screen, Screen::Troubleshoot);
    let analysis = model.troubleshoot.analysis.clone().unwrap_or_default();
    assert!(analysis.contains(&name), "{analysis}");
    assert!(
        analysis.contains(&last.report.tcf.urscript),
        "the analysis of the trace gives the run's TCF: {analysis}"
    );

    // A trace deleted since is shown as missing, and picking it is a message, not a failure.
    std::fs::remove_file(&trace).unwrap();
    go_to(&mut harness, "History");
    assert!(
        harness
            .query_by_label(&format!("missing: {name}"))
            .is_some()
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_history_that_cannot_be_written_is_an_error_on_screen() {
    let dir = temp_dir("history-refused");
    let notes = dir.join("notes.txt");
    std::fs::write(&notes, "not a database").unwrap();
    let mut harness = harness_with_history(VecDeque::new(), Some(notes.clone()));
    harness.run();
    let ctx = harness.ctx.clone();
    harness.state_mut().apply(
        &ctx,
        Intent::ChooseCell(CellChoice::Virtual {
            scenario: "ideal".into(),
            seed: 5,
            speed_factor: None,
        }),
    );
    harness.state_mut().apply(&ctx, Intent::Connect);
    wait_until(&mut harness, Duration::from_secs(10), |app| {
        app.model.cell.connected.is_some()
    });
    harness.state_mut().apply(&ctx, Intent::StartCommissioning);
    // The same allowance as `wait_until`'s: on a loaded machine the commissioning alone took
    // over a minute.
    let (start, limit) = (Instant::now(), crate::hang_guard(Duration::from_secs(60)));
    while harness.state().model.commissioning.sensor.is_none() {
        assert!(start.elapsed() < limit, "not commissioned");
        harness.step();
        std::thread::sleep(Duration::from_millis(5));
    }
    harness.run();
    let error = harness
        .state()
        .model
        .messages
        .error
        .clone()
        .unwrap_or_default();
    assert!(
        error.contains("the commissioning was not recorded in the history"),
        "{error}"
    );
    assert!(error.contains("not a tcfcal history"), "{error}");
    assert!(
        harness
            .query_by_label_contains("was not recorded in the history")
            .is_some()
    );
    assert_eq!(std::fs::read_to_string(&notes).unwrap(), "not a database");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_truncated_history_is_refused_on_screen_and_left_as_it_is() {
    // Issue 15: a history cut short (a copy interrupted) is refused at open, the History
    // screen says so, nothing is written into it and the model shows no rows from it.
    let dir = temp_dir("history-cut");
    let path = dir.join("history.sqlite");
    let _ = std::fs::remove_file(&path);
    {
        let mut history = tcfcal::history::HistoryDb::open(&path).expect("a new history");
        let ids = tcfcal::app::Identifiers {
            tool: "glue nozzle G2".into(),
            ..Default::default()
        };
        for i in 0..200 {
            let entry = tcfcal::history::Entry::failed(
                tcfcal::history::EntryKind::Check,
                &format!("run {i}: no cut on the X beam"),
                &ids,
                1_800_000_000 + i,
            );
            history.record(&entry, None).expect("recorded");
        }
    }
    let whole = std::fs::read(&path).expect("the history");
    assert!(whole.len() > 3 * 4096, "{} bytes", whole.len());
    let cut = &whole[..whole.len() / 2];
    std::fs::write(&path, cut).expect("cut");
    let mut harness = harness_with_history(VecDeque::new(), Some(path.clone()));
    harness.run();
    go_to(&mut harness, "History");
    harness.run();
    let model = &harness.state().model;
    let error = model.messages.error.clone().unwrap_or_default();
    assert!(error.contains("is a damaged history"), "{error}");
    assert!(error.contains("restore it from a backup"), "{error}");
    assert!(
        model
            .history
            .rows
            .as_ref()
            .is_none_or(|rows| rows.is_empty()),
        "rows from a damaged file"
    );
    assert_eq!(
        std::fs::read(&path).expect("still there"),
        cut,
        "the file was changed"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn without_file_dialogs_saves_go_to_a_named_file_and_say_where() {
    // Issue 13: without an xdg portal (or zenity) Save session, Save trace, Export and the
    // report did nothing at all. Now a save goes to the fallback folder under a name of its
    // cell and tool, the error says what to install and where the file is, and the top bar
    // says where it was saved; an open says what to install.
    let dir = temp_dir("no-dialogs");
    let fallback = dir.join("Documents/tcfcal");
    let _ = std::fs::remove_dir_all(&fallback);
    let options = StartOptions {
        cell: CellChoice::default(),
        autosave: None,
        dialogs: Dialogs::Unavailable {
            fallback: fallback.clone(),
        },
        history: None,
    };
    let mut harness = harness_with(options);
    harness.run();
    harness.state_mut().model.cell.identifiers.cell = "Line 3 / st 120".into();
    harness.state_mut().model.cell.identifiers.tool = "glue nozzle G2".into();
    harness.get_by_label("Save session...").click();
    harness.run();
    let saved: Vec<PathBuf> = std::fs::read_dir(&fallback)
        .expect("the fallback folder")
        .map(|e| e.expect("entry").path())
        .collect();
    assert_eq!(saved.len(), 1, "{saved:?}");
    let name = saved[0].file_name().unwrap().to_string_lossy().to_string();
    assert!(
        name.starts_with("Line_3___st_120-glue_nozzle_G2-")
            && name.ends_with("-session.tcfcal.json"),
        "{name}"
    );
    let text = std::fs::read_to_string(&saved[0]).expect("saved");
    let session = tcfcal::session::SessionFile::parse(&text, "fallback").expect("a session");
    assert_eq!(session.identifiers.tool, "glue nozzle G2");
    let model = &harness.state().model;
    let error = model.messages.error.clone().unwrap_or_default();
    assert!(error.contains("xdg-desktop-portal"), "{error}");
    assert!(error.contains(&saved[0].display().to_string()), "{error}");
    let notice = model.messages.notice.clone().unwrap_or_default();
    assert!(notice.contains(&saved[0].display().to_string()), "{notice}");
    assert!(
        harness.query_by_label(&notice).is_some(),
        "the top bar shows {notice}"
    );
    assert!(!model.unsaved);

    // An open asks for the path in a field of its own, starting in the fallback folder
    // (the name changed behind the model's back, so no "discard unsaved changes?" first).
    harness.state_mut().model.cell.identifiers.tool = "changed since".into();
    harness.get_by_label("Open session...").click();
    harness.run();
    assert!(harness.query_by_label("Open a session").is_some());
    assert!(
        harness
            .query_by_label_contains("or zenity): type the path of the session to open.")
            .is_some()
    );
    let field = harness.get_by_label("Path of the file");
    assert_eq!(
        field.value().unwrap_or_default(),
        format!("{}/", fallback.display())
    );
    // Focused, the cursor after the folder: the name is typed straight in.
    harness.get_by_label("Path of the file").type_text(&name);
    harness.run();
    harness.get_by_label("Open").click();
    harness.run();
    let model = &harness.state().model;
    assert_eq!(
        model.cell.identifiers.tool, "glue nozzle G2",
        "{:?}",
        model.messages.error
    );
    assert!(harness.query_by_label("Open a session").is_none());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_virtual_cells_faults_come_back_with_the_autosave_and_act_on_connect() {
    // Issue 13: the injected faults were not restored from the autosave the next day.
    let dir = temp_dir("autosave-faults");
    let autosave = dir.join("autosave.tcfcal.json");
    let mut model = tcfcal::app::Model::new();
    model.cell.choice = CellChoice::Virtual {
        scenario: "ideal".into(),
        seed: 5,
        speed_factor: None,
    };
    model.cell.faults = tcfcal::app::InjectedFaults {
        tool: Some(tcfcal::sim::ToolFault {
            lateral_offset_mm: [1.0, -0.5],
            tilt_deg: 1.5,
            tilt_azimuth_deg: 40.0,
            length_change_mm: -0.5,
        }),
        dirty_lens: [true, false],
        y_beam_turned_deg: 0.0,
        safety: tcfcal::robot::SafetyStatus::Normal,
    };
    model
        .session_file()
        .write(&autosave)
        .expect("autosave written");
    let options = StartOptions {
        cell: CellChoice::default(),
        autosave: Some(autosave.clone()),
        dialogs: Dialogs::Scripted(VecDeque::new()),
        history: None,
    };
    let mut harness = harness_with(options);
    harness.run();
    assert_eq!(harness.state().model.cell.faults, model.cell.faults);
    assert_eq!(harness.state().model.cell.choice, model.cell.choice);
    // The screens show them, and connecting puts them in the cell: the X lens reads blocked.
    go_to(&mut harness, "5 Calibrate / Check");
    assert!(
        harness
            .query_by_label("virtual cell: the tool is bent (1.0, -0.5) mm, 1.5°, length -0.5 mm")
            .is_some()
    );
    go_to(&mut harness, "1 Cell");
    harness.get_by_label("Connect / test connection").click();
    wait_until(&mut harness, Duration::from_secs(10), |app| {
        app.model
            .cell
            .beams
            .is_some_and(|(_, blocked)| blocked == [true, false])
    });
    let _ = std::fs::remove_dir_all(&dir);
}

/// Issue 13 point 7 through the window: a renamed tool marks its reference as measured
/// elsewhere, the next Start asks keep or drop in a dialog, and Drop
/// forgets the reference; a changed speed says it waits for Connect.
#[test]
fn a_renamed_tool_asks_keep_or_drop_before_the_next_run() {
    let mut harness = harness(VecDeque::new());
    harness
        .get_by_label("Move in (scaled) real time (off: as fast as possible)")
        .click();
    harness.run();
    harness.get_by_label("Connect / test connection").click();
    wait_until(&mut harness, Duration::from_secs(10), |app| {
        app.model.cell.connected.is_some()
    });
    // Changed after connecting: the screen says a Connect applies it.
    harness
        .get_by_label("Move in (scaled) real time (off: as fast as possible)")
        .click();
    harness.run();
    assert!(
        harness
            .query_by_label("Changed since connecting: speed. Press Connect to apply.")
            .is_some()
    );
    harness
        .get_by_label("Move in (scaled) real time (off: as fast as possible)")
        .click();
    harness.run();
    assert!(
        harness
            .query_by_label_contains("Changed since connecting")
            .is_none()
    );
    go_to(&mut harness, "2 Sensor commissioning");
    harness.get_by_label("Start automatic sweep A to D").click();
    wait_until(&mut harness, Duration::from_secs(60), |app| {
        app.model.commissioning.sensor.is_some()
    });
    go_to(&mut harness, "4 Reference tool");
    harness.get_by_label("Start reference calibration").click();
    wait_until(&mut harness, Duration::from_secs(60), |app| {
        app.model.calibrate.reference.is_some()
    });
    assert!(harness.query_by_label("4 Reference tool  (done)").is_some());

    go_to(&mut harness, "1 Cell");
    let calibrate_at = harness.get_by_label("5 Calibrate / Check").rect();
    harness.get_by_label("Tool name").click();
    harness.run();
    harness.get_by_label("Tool name").type_text(" (new)");
    harness.run();
    // The longer mark of screen 4 moves none of the screens below it (it wrapped onto a
    // second line in a real window, and a click aimed at screen 5 opened screen 4).
    assert_eq!(
        harness.get_by_label("5 Calibrate / Check").rect(),
        calibrate_at
    );
    assert!(
        harness
            .query_by_label("4 Reference tool  (done, elsewhere)")
            .is_some()
    );
    assert!(
        harness
            .query_by_label("2 Sensor commissioning  (done)")
            .is_some()
    );
    go_to(&mut harness, "4 Reference tool");
    assert!(
        harness
            .query_by_label_contains("The next run asks whether to keep or drop it")
            .is_some()
    );
    go_to(&mut harness, "5 Calibrate / Check");
    harness.get_by_label("Start").click();
    harness.run();
    assert!(
        harness
            .query_by_label("Measured for another cell, sensor or tool")
            .is_some()
    );
    assert!(!harness.state().model.is_running());
    harness.get_by_label("Drop them").click();
    harness.run();
    let model = &harness.state().model;
    assert!(model.calibrate.reference.is_none() && model.commissioning.sensor.is_some());
    assert!(model.measured_elsewhere.is_none() && !model.is_running());
    assert!(
        harness
            .query_by_label("Measured for another cell, sensor or tool")
            .is_none()
    );
    assert!(harness.query_by_label("4 Reference tool").is_some());
}

/// Issue 13 point 4: the buttons that start something look like it and are big enough for a
/// gloved finger (at least 220 × 36 points), on every screen that has one.
#[test]
fn start_buttons_are_primary_and_big_enough_to_hit() {
    let mut harness = harness(VecDeque::new());
    harness.run();
    for (screen, label) in [
        (None, "Connect / test connection"),
        (
            Some("2 Sensor commissioning"),
            "Start automatic sweep A to D",
        ),
        (Some("4 Reference tool"), "Start reference calibration"),
        (Some("5 Calibrate / Check"), "Start"),
    ] {
        if let Some(screen) = screen {
            go_to(&mut harness, screen);
        }
        let rect = harness.get_by_label(label).rect();
        assert!(
            rect.width() >= 220.0 && rect.height() >= 36.0,
            "{label}: {rect:?}"
        );
    }
}

/// The text of the label that contains `part`.
fn label_text(harness: &Harness<'_, TcfcalApp>, part: &str) -> String {
    let node = harness.get_by_label_contains(part);
    let access = node.accesskit_node();
    access
        .label()
        .or_else(|| access.value())
        .unwrap_or_default()
}

/// The sensor-frame height the pin readout shows ("... z -3.00 mm ...").
fn shown_height(harness: &Harness<'_, TcfcalApp>, what: &str) -> f64 {
    let text = label_text(harness, what);
    text.split(", z ")
        .nth(1)
        .and_then(|rest| rest.split(' ').next())
        .and_then(|z| z.parse().ok())
        .unwrap_or_else(|| panic!("no height in {text:?}"))
}

#[test]
fn the_jog_view_follows_the_pin_and_warns_before_a_sweep_with_it_turned() {
    let mut harness = harness(VecDeque::new());
    harness.get_by_label("Connect / test connection").click();
    wait_until(&mut harness, Duration::from_secs(30), |app| {
        app.model.cell.connected.is_some()
    });
    go_to(&mut harness, "2 Sensor commissioning");
    harness
        .get_by_label("Manual: jog the pin and capture the beam edges")
        .click();
    harness.run();
    let pin_buttons_at = harness.get_by_label("Pin vertical").rect();
    harness.get_by_label("Start manual capture").click();
    wait_until(&mut harness, Duration::from_secs(10), |app| {
        app.model.cell.status.is_some()
    });
    // The readout appearing moves nothing under the pointer.
    assert_eq!(harness.get_by_label("Pin vertical").rect(), pin_buttons_at);
    // The tip, in the sensor frame, as the robot reports it: a 5 mm jog up shows 5 mm higher.
    let before = shown_height(&harness, "pin tip at x");
    let truth = harness
        .state()
        .model
        .cell
        .connected
        .as_ref()
        .and_then(|c| c.truth.clone())
        .expect("truth");
    let flange = harness
        .state()
        .model
        .cell
        .status
        .expect("live")
        .base_from_flange;
    let pin = harness
        .state()
        .model
        .cell
        .connected
        .as_ref()
        .expect("connected")
        .pin;
    let tip = truth.base_from_sensor.inverse()
        * (flange * nalgebra::Point3::new(0.0, 0.0, pin.length_mm));
    assert!(
        (before - tip.z).abs() < 0.05,
        "shown {before}, truly {}",
        tip.z
    );
    harness.get_by_label("5 mm").click();
    harness.run();
    harness.get_by_label("z+").click();
    harness.run();
    wait_until(&mut harness, Duration::from_secs(30), |app| {
        !app.model.is_running()
    });
    let after = shown_height(&harness, "pin tip at x");
    assert!((after - before - 5.0).abs() < 0.05, "{before} then {after}");

    // Turned horizontal (high above the sensor, clear of it), the screen says so before
    // Start, and Start refuses with what to press.
    harness.get_by_label("Pin horizontal along x").click();
    harness.run();
    wait_until(&mut harness, Duration::from_secs(60), |app| {
        !app.model.is_running()
    });
    assert!(label_text(&harness, "pin middle at x").contains("sensor frame"));
    let warning = label_text(&harness, "Before the sweep: the pin is turned 90°");
    assert!(warning.contains("press Pin vertical"), "{warning}");
    // Nor does the warning.
    assert_eq!(harness.get_by_label("Pin vertical").rect(), pin_buttons_at);
    // The sample rate beside the beam lights is the cell's, not the jogs' samples spread
    // over the pauses between them.
    let rate = tcfcal::sim::Scenario::load("ideal")
        .expect("scenario")
        .robot
        .rate_hz;
    let shown = label_text(&harness, "sample rate");
    assert_eq!(shown, format!("sample rate {rate:.0} Hz"));
    harness.get_by_label("Start automatic sweep A to D").click();
    harness.run();
    assert!(!harness.state().model.is_running());
    let error = harness
        .state()
        .model
        .messages
        .error
        .clone()
        .expect("a refusal on screen");
    assert!(error.contains("Pin vertical"), "{error}");
}
