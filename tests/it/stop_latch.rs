//! STOP is latched: raised in the middle of a commissioning, then every command the window
//! can send while a run goes (the fault toggles, the pin, a jog, a turn, publishing a TCF,
//! another run) handed to the worker right after it. The robot is at rest within 0.2 s of
//! robot time and nothing is sent after the STOP, on the virtual cell and over the UR bridge
//! (`UrLink` against the in-process virtual controller). Connecting again is the one thing
//! the window refuses while a run goes, so it is not among them.

use std::time::{Duration, Instant};

use nalgebra::{Isometry3, Translation3};
use tcfcal::app::{CellChoice, Command, Event, InjectedFaults, RobotCommissioning, Worker};
use tcfcal::geometry::{BeamPoints, SensorFrame};
use tcfcal::procedure::sensor_body::SensorBody;
use tcfcal::procedure::{
    CalibrationKind, CalibrationPlan, CalibrationSettings, PinGeometry, ToolGuess,
};
use tcfcal::signal::SensorWiring;
use tcfcal::sim::GroundTruth;
use tcfcal::sim::technician::{self, Technician};

/// The cells run at a quarter of real time: a moment of a busy test machine's (the test
/// thread waiting to run while the cell goes on) is then a short moment of robot time.
const PACE: f64 = 0.25;
/// How far the test's view of robot time may trail the cell's when it raises STOP: the worker
/// hands samples over every 15 ms of wall time, 4 ms of robot time at this pace; the rest is
/// the test thread's wait for the processor.
const VIEW_LAG_S: f64 = 0.05;
/// How long the robot is watched standing still after the stopped run's end, s of robot time.
const REST_WATCHED_S: f64 = 0.6;
/// Two reported positions this close are the robot standing still, mm: the slowest motion
/// here (a sweep at 5 mm/s) moves ten times this between two samples at 500 Hz.
const SAME_MM: f64 = 1e-3;

/// One position the worker reported: robot time and the flange, base frame, mm.
#[derive(Debug, Clone, Copy)]
struct Seen {
    time_s: f64,
    at: [f64; 3],
}

/// What the worker said from STOP on.
#[derive(Debug, Default)]
struct AfterStop {
    positions: Vec<Seen>,
    /// The robot time each motion of the run was sent at (the last progress report).
    sent_s: Vec<(String, f64)>,
    failed: Vec<String>,
    jogged: usize,
    results: usize,
    records: usize,
    log: Vec<String>,
}

impl AfterStop {
    fn take(&mut self, event: Event) {
        match event {
            Event::Samples(samples) => self.positions.extend(samples.iter().map(|s| Seen {
                time_s: s.time_s,
                at: s.point_mm,
            })),
            Event::Beams { time_s, status, .. } => {
                let p = status.base_from_flange.translation.vector;
                self.positions.push(Seen {
                    time_s,
                    at: [p.x, p.y, p.z],
                });
            }
            Event::Progress(steps) => {
                self.sent_s = steps
                    .iter()
                    .map(|s| (s.purpose.clone(), s.sent_s))
                    .collect();
            }
            Event::Failed { message, .. } => self.failed.push(message),
            Event::Jogged { .. } => self.jogged += 1,
            Event::Commissioned(_) | Event::Calibrated { .. } => self.results += 1,
            Event::Record(_) => self.records += 1,
            Event::LinkLost(why) => panic!("the link was lost: {why}"),
            Event::Log(line) => self.log.push(line),
            _ => {}
        }
    }
}

/// Waits for the worker's `Connected`, passing other news by.
fn wait_connected(worker: &Worker) -> tcfcal::app::CellInfo {
    let limit = crate::hang_guard(Duration::from_secs(20));
    let start = Instant::now();
    while start.elapsed() < limit {
        match worker.wait(Duration::from_millis(50)) {
            Some(Event::Connected(info)) => return *info,
            Some(Event::ConnectFailed(why)) => panic!("not connected: {why}"),
            _ => {}
        }
    }
    panic!("not connected within {limit:?}");
}

/// Reads the worker's samples until two of them show the robot moving; the latest robot time
/// told of then.
fn wait_moving(worker: &Worker) -> f64 {
    let limit = crate::hang_guard(Duration::from_secs(20));
    let start = Instant::now();
    let mut last: Option<Seen> = None;
    while start.elapsed() < limit {
        match worker.wait(Duration::from_millis(20)) {
            Some(Event::Samples(samples)) => {
                for s in samples {
                    let seen = Seen {
                        time_s: s.time_s,
                        at: s.point_mm,
                    };
                    if let Some(before) = last
                        && (0..3).any(|i| (before.at[i] - seen.at[i]).abs() > SAME_MM)
                    {
                        // The latest robot time the worker has told of: the news queued
                        // behind this sample is newer.
                        return worker
                            .drain()
                            .iter()
                            .filter_map(|event| match event {
                                Event::Samples(samples) => samples.last().map(|s| s.time_s),
                                Event::Beams { time_s, .. } => Some(*time_s),
                                _ => None,
                            })
                            .fold(seen.time_s, f64::max);
                    }
                    last = Some(seen);
                }
            }
            Some(Event::Failed { message, .. }) => panic!("the run failed: {message}"),
            _ => {}
        }
    }
    panic!("the robot did not move within {limit:?}");
}

/// Every command the window can send while a run goes, the run's own Start among them.
fn commands_mid_run(start: &Command, calibration: CalibrationPlan) -> Vec<Command> {
    vec![
        Command::SetFaults(InjectedFaults {
            dirty_lens: [true, false],
            ..InjectedFaults::default()
        }),
        Command::SetFaults(InjectedFaults {
            y_beam_turned_deg: 2.0,
            ..InjectedFaults::default()
        }),
        Command::SetFaults(InjectedFaults::default()),
        Command::MountPin,
        Command::PublishTcf(Isometry3::from_parts(
            Translation3::new(0.0, 0.0, 150.0),
            nalgebra::UnitQuaternion::identity(),
        )),
        Command::Jog {
            delta_mm: [0.0, 0.0, 5.0],
        },
        Command::TurnPin {
            pin_direction: [1.0, 0.0, 0.0],
        },
        start.clone(),
        Command::Calibrate {
            plan: Box::new(calibration),
            tool_fault: None,
            ids: Default::default(),
        },
    ]
}

/// A calibration at the sensor where the technician meant to jog the points.
fn calibration_plan(truth: &GroundTruth, wiring: SensorWiring) -> CalibrationPlan {
    let [a, b, c, d] = Technician::intended_points(truth);
    let frame = SensorFrame::from_points(&BeamPoints { a, b, c, d }).expect("a sensor frame");
    CalibrationPlan {
        kind: CalibrationKind::Full,
        frame,
        wiring,
        guess: ToolGuess {
            flange_from_tool: truth.flange_from_tool,
            half_width_mm: 2.0,
        },
        reference: Some(truth.flange_from_tool),
        tip_detection_height_mm: [0.5, 0.5],
        settings: CalibrationSettings::default(),
    }
}

/// Raises STOP while `start` moves the robot, sends every command after it, and checks that
/// the robot came to rest within 0.2 s of robot time and that nothing was sent after STOP.
fn stop_then_everything(worker: &Worker, start: Command, calibration: CalibrationPlan) {
    worker.send(start.clone()).expect("worker alive");
    let stop_at = wait_moving(worker);
    worker.raise_stop();
    for command in commands_mid_run(&start, calibration) {
        worker.send(command).expect("worker alive");
    }
    // Everything the worker says until the stopped run has ended and then for more than half
    // a second of robot time, while it works through the commands queued behind the run (it
    // takes them all before it idles) and then idles.
    let mut after = AfterStop::default();
    let limit = crate::hang_guard(Duration::from_secs(30));
    let started = Instant::now();
    let mut ended_at_s: Option<f64> = None;
    loop {
        assert!(started.elapsed() < limit, "the run did not end: {after:?}");
        if let Some(event) = worker.wait(Duration::from_millis(20)) {
            after.take(event);
        }
        let now_s = after.positions.last().map_or(stop_at, |p| p.time_s);
        if ended_at_s.is_none() && !after.failed.is_empty() {
            ended_at_s = Some(now_s);
        }
        if ended_at_s.is_some_and(|end| now_s > end + REST_WATCHED_S) {
            break;
        }
    }
    assert_eq!(
        after.failed.first().map(String::as_str),
        Some("stopped by the operator"),
        "{after:?}"
    );
    assert_eq!(
        after.results, 0,
        "a run gave a result after STOP: {after:?}"
    );
    assert_eq!(after.jogged, 0, "a jog ran after STOP: {after:?}");
    // A stopped run says nothing about the tool: the history keeps nothing of it.
    assert_eq!(after.records, 0, "a record after STOP: {after:?}");
    for (purpose, sent_s) in &after.sent_s {
        assert!(
            *sent_s <= stop_at + VIEW_LAG_S,
            "{purpose} was sent at {sent_s:.3} s, after STOP at {stop_at:.3} s"
        );
    }
    // Idle news came after the run: the robot stood where it had stopped.
    let last = *after.positions.last().expect("positions after STOP");
    let same = |s: &Seen| (0..3).all(|i| (s.at[i] - last.at[i]).abs() <= SAME_MM);
    let at_rest_from = after
        .positions
        .iter()
        .rev()
        .take_while(|s| same(s))
        .last()
        .map(|s| s.time_s)
        .expect("a last position");
    assert!(
        last.time_s - at_rest_from > REST_WATCHED_S,
        "the robot was still for only {:.3} s at the end: {:?}; {:?}",
        last.time_s - at_rest_from,
        after.log,
        after.positions.iter().rev().take(40).collect::<Vec<_>>()
    );
    assert!(
        at_rest_from - stop_at <= 0.2 + VIEW_LAG_S,
        "at rest {:.3} s of robot time after STOP at {stop_at:.3} s; log {:?}; {:?}",
        at_rest_from - stop_at,
        after.log,
        after.positions.iter().step_by(20).collect::<Vec<_>>()
    );
}

#[test]
fn stop_then_any_command_stops_the_virtual_cell() {
    let worker = Worker::spawn(|| {});
    worker
        .send(Command::Connect {
            choice: CellChoice::Virtual {
                scenario: "ideal".into(),
                seed: 5,
                speed_factor: Some(PACE),
            },
            faults: InjectedFaults::default(),
        })
        .expect("worker alive");
    let cell = wait_connected(&worker);
    let truth = cell.truth.expect("the virtual cell's truth");
    let start = Command::Commission {
        robot: None,
        housing: SensorBody::default(),
        ids: Default::default(),
    };
    stop_then_everything(&worker, start, calibration_plan(&truth, cell.wiring));
}

#[test]
fn stop_then_any_command_stops_the_robot_over_the_ur_bridge() {
    let mut options = tcfcal::virtual_controller::ControllerOptions::for_tests("ideal", 5);
    options.mounted = tcfcal::sim::Mounted::Pin;
    options.speed_factor = PACE;
    let controller =
        tcfcal::virtual_controller::VirtualController::start(&options).expect("controller");
    let a = controller.addrs();
    let setup = tcfcal::workflow::ur_setup::UrSetup {
        address: "127.0.0.1".into(),
        rtde_port: a.rtde.port(),
        dashboard_port: a.dashboard.port(),
        secondary_port: a.secondary.port(),
        primary_port: a.primary.port(),
        // The test machine is shared: a generous watchdog keeps a slow moment from stopping
        // the script.
        watchdog_ms: 500.0,
        ..tcfcal::workflow::ur_setup::UrSetup::default()
    };
    let connection = setup.validate().expect("a valid form");
    let worker = Worker::spawn(|| {});
    worker
        .send(Command::ConnectUr(Box::new(connection.clone())))
        .expect("worker alive");
    wait_connected(&worker);

    // The pin jogged near A, B, C, D as the virtual cell's technician does; the first move
    // from where the flange is now, as the screen shows it before Start.
    let truth = controller.ground_truth_for_tests_and_training();
    let scenario = tcfcal::sim::Scenario::load("ideal").expect("scenario");
    let pin: PinGeometry = technician::pin_geometry(&scenario);
    let stations = Technician::new(5).jog_stations(&truth, &pin);
    let plan = tcfcal::workflow::job::commissioning_plan(stations, pin, connection.wiring);
    let flange = controller
        .latest_sample()
        .expect("a sample")
        .base_from_flange;
    let first_move =
        tcfcal::procedure::stations_check::first_move(&plan, &flange).expect("a first move");
    let start = Command::Commission {
        robot: Some(Box::new(RobotCommissioning {
            stations,
            pin,
            first_move,
        })),
        housing: SensorBody::default(),
        ids: Default::default(),
    };
    stop_then_everything(&worker, start, calibration_plan(&truth, connection.wiring));
    drop(worker);
    controller.shutdown();
}
