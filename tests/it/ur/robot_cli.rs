//! `tcfcal calibrate --robot` against `tcfcal sim-controller` over loopback, as two processes:
//! the trainer's console of the controller changes pin and tool and bends the nozzle when
//! the calibration asks for it; the result matches the virtual cell's truth.

use std::io::{BufRead, BufReader, Write};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

use tcfcal::geometry::TcfDeviation;
use tcfcal::sim::{SimLink, ToolFault};

fn tcfcal() -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_tcfcal"));
    command.current_dir(env!("CARGO_MANIFEST_DIR"));
    crate::isolated_data_folder(&mut command);
    command
}

/// Lines of a child's stream, delivered through a channel.
fn lines(stream: impl std::io::Read + Send + 'static) -> mpsc::Receiver<String> {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stream).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    rx
}

/// The next line containing `needle`; a failure shows what the process said instead.
fn wait_for(rx: &mpsc::Receiver<String>, needle: &str) -> String {
    let mut before = Vec::new();
    loop {
        match rx.recv_timeout(Duration::from_secs(120)) {
            Ok(line) if line.contains(needle) => return line,
            Ok(line) => before.push(line),
            Err(e) => panic!("no line with {needle:?} ({e}); the lines before: {before:#?}"),
        }
    }
}

/// A child process that is killed when the test ends, passed or failed: a failed test must
/// not leave a controller running on the machine.
struct KillOnDrop(Child);

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn port_of(line: &str) -> u16 {
    line.rsplit(':')
        .next()
        .and_then(|p| p.trim().parse().ok())
        .expect("a port")
}

#[test]
fn calibrate_over_the_bridge_with_the_trainer_changing_tools() {
    let scenario = "ur10e-nominal";
    let dir = std::env::temp_dir().join(format!("tcfcal-robot-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let stations = dir.join("stations.json");
    let controller = tcfcal()
        .args([
            "sim-controller",
            "--scenario",
            scenario,
            "--seed",
            "3",
            "--rtde-port",
            "0",
            "--dashboard-port",
            "0",
            "--secondary-port",
            "0",
            "--primary-port",
            "0",
            "--realtime-port",
            "0",
            // 2x the wall clock: the motion time limits leave the controller 2 s of robot time
            // to start a motion, which at 4x was only half a second of a busy machine's time.
            "--speed-factor",
            "2",
            "--duration-s",
            "300",
        ])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut controller = KillOnDrop(controller);
    let out = lines(controller.0.stdout.take().unwrap());
    let rtde = port_of(&wait_for(&out, "RTDE"));
    let dashboard = port_of(&wait_for(&out, "dashboard"));
    let secondary = port_of(&wait_for(&out, "secondary"));
    let primary = port_of(&wait_for(&out, "primary"));
    let mut console = controller.0.stdin.take().unwrap();
    writeln!(console, "mount pin").unwrap();
    wait_for(&out, "pin is mounted");
    writeln!(console, "stations {}", stations.display()).unwrap();
    wait_for(&out, "stations written");

    // The TCF the program was taught with: the good tool's (as the technician would type it).
    let mut cell = SimLink::from_scenario(scenario, 3).unwrap();
    let good = cell
        .ground_truth_for_tests_and_training()
        .flange_from_tool_good;
    let r = good.rotation.scaled_axis();
    let t = good.translation.vector;
    let taught = format!("{},{},{},{},{},{}", t.x, t.y, t.z, r.x, r.y, r.z);
    let fault = ToolFault {
        lateral_offset_mm: [2.0, -1.0],
        tilt_deg: 3.0,
        tilt_azimuth_deg: 40.0,
        length_change_mm: -2.0,
    };
    cell.set_tool_fault(Some(fault));
    let truth = cell.ground_truth_for_tests_and_training().flange_from_tool;

    let history = std::env::temp_dir().join(format!("tcfcal-it-robot-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&history);
    let db = history.join("h.sqlite");
    let mut calibrate = tcfcal()
        // A shared test machine: a slow moment must not trip the watchdog.
        .args([
            "calibrate",
            "--robot",
            "127.0.0.1",
            "--json",
            "--watchdog-ms",
            "500",
        ])
        .args(["--db", db.to_str().unwrap(), "--tool", "nozzle R1"])
        .args([
            "--rtde-port",
            &rtde.to_string(),
            "--dashboard-port",
            &dashboard.to_string(),
            "--secondary-port",
            &secondary.to_string(),
            "--primary-port",
            &primary.to_string(),
        ])
        .args([
            "--stations",
            stations.to_str().unwrap(),
            "--taught-tcf",
            &taught,
        ])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let prompts = lines(calibrate.stderr.take().unwrap());
    let mut answer = calibrate.stdin.take().unwrap();
    wait_for(&prompts, "mount the calibration pin");
    writeln!(answer).unwrap();
    wait_for(&prompts, "mount the tool");
    writeln!(console, "mount tool").unwrap();
    wait_for(&out, "tool is mounted");
    writeln!(answer).unwrap();
    wait_for(&prompts, "leave the tool as it is");
    writeln!(console, "fault offset=2:-1,tilt=3,azimuth=40,length=-2").unwrap();
    wait_for(&out, "tool fault");
    writeln!(answer).unwrap();
    let output = calibrate.wait_with_output().unwrap();
    drop(controller);
    assert!(output.status.success(), "calibrate --robot failed");
    let job: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    assert!(
        job.get("ground_truth").is_none(),
        "a robot has no ground truth to print"
    );
    let p = &job["recalibration"]["tcf"]["position_mm"];
    let measured = nalgebra::Vector3::new(
        p[0].as_f64().unwrap(),
        p[1].as_f64().unwrap(),
        p[2].as_f64().unwrap(),
    );
    let error = (measured - truth.translation.vector).norm();
    assert!(
        error < 0.1,
        "the bridge's result is {error} mm from the truth"
    );
    let deviation = job["recalibration"]["deviation_from_reference"]["position_mm"]
        .as_f64()
        .unwrap();
    let true_deviation = TcfDeviation::between(&truth, &good).position_mm;
    assert!(
        (deviation - true_deviation).abs() < 0.1,
        "{deviation} vs {true_deviation}"
    );
    // The history has the job's three runs under the robot's address, with the printed figures.
    let rows = tcfcal::history::HistoryDb::open(&db)
        .unwrap()
        .entries(&tcfcal::history::Filter::default())
        .unwrap();
    let kinds: Vec<_> = rows.iter().map(|r| r.kind.name()).collect();
    assert_eq!(kinds, ["commissioning", "reference", "calibration"]);
    assert!(
        rows.iter()
            .all(|r| r.cell == "robot 127.0.0.1" && r.tool == "nozzle R1")
    );
    assert_eq!(rows[2].deviation_position_mm, Some(deviation));
    let trace = tcfcal::files::trace::TraceFile::read(rows[2].trace.as_ref().unwrap()).unwrap();
    assert_eq!(trace.result.as_ref(), Some(&job["recalibration"]));
    assert!(
        rows.iter()
            .all(|r| r.trace.as_ref().is_some_and(|t| t.is_file()))
    );
}

/// `calibrate --robot` takes the sensor's housing as the app's form does and refuses, before
/// anything moves, stations whose automatic sweep would bring the pin into it: here heads
/// 15 mm from the crossing, nearer than the points A to D (25 mm). The same stations with
/// the default housing (the virtual cell's sensor) pass the same check.
#[test]
fn calibrate_robot_refuses_a_sweep_into_the_housing_before_it_moves() {
    use tcfcal::procedure::sensor_body::SensorBody;
    use tcfcal::sim::technician::{self, Technician};
    use tcfcal::workflow::job::{self, Commissioning};

    let mut options = tcfcal::virtual_controller::ControllerOptions::for_tests("ideal", 3);
    options.mounted = tcfcal::sim::Mounted::Pin;
    let controller =
        tcfcal::virtual_controller::VirtualController::start(&options).expect("controller");
    let truth = controller.ground_truth_for_tests_and_training();
    let scenario = tcfcal::sim::Scenario::load("ideal").expect("scenario");
    let pin = technician::pin_geometry(&scenario);
    let stations = Technician::new(3).jog_stations(&truth, &pin);
    let dir = std::env::temp_dir().join(format!("tcfcal-housing-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("stations.json");
    tcfcal::files::stations::write(&file, &stations, "jogged by the test's technician").unwrap();

    let near = SensorBody {
        heads_from_crossing_mm: 15.0,
        ..SensorBody::default()
    };
    let wiring = tcfcal::signal::SensorWiring {
        x_beam_input: 0,
        y_beam_input: 1,
        active_low: true,
    };
    let request = |housing| Commissioning {
        housing,
        ..Commissioning::at_stations(stations, pin, wiring)
    };
    job::check_commissioning(&request(SensorBody::default()))
        .expect("the virtual cell's housing is clear of its sweeps");
    let why = job::check_commissioning(&request(near)).expect_err("heads inside the sweeps");
    assert!(why.contains("head"), "{why}");

    let flange_before = controller
        .latest_sample()
        .expect("a sample")
        .base_from_flange;
    let a = controller.addrs();
    let good = truth.flange_from_tool_good;
    let (t, r) = (good.translation.vector, good.rotation.scaled_axis());
    let output = tcfcal()
        .args(["calibrate", "--robot", "127.0.0.1", "--yes", "--no-history"])
        .args(["--rtde-port", &a.rtde.port().to_string()])
        .args(["--dashboard-port", &a.dashboard.port().to_string()])
        .args(["--secondary-port", &a.secondary.port().to_string()])
        .args(["--primary-port", &a.primary.port().to_string()])
        .args(["--stations", file.to_str().unwrap()])
        .args([
            "--taught-tcf",
            &format!("{},{},{},{},{},{}", t.x, t.y, t.z, r.x, r.y, r.z),
        ])
        .args(["--housing-heads-from-crossing-mm", "15"])
        .stdin(Stdio::null())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success(), "not refused: {stderr}");
    assert!(
        stderr.contains("refused before it moved") && stderr.contains("head"),
        "{stderr}"
    );
    assert!(
        stderr.contains("stations.json"),
        "names the stations: {stderr}"
    );
    // Nothing reached the controller: no program, no motion.
    std::thread::sleep(Duration::from_millis(200));
    assert!(!controller.program_running(), "{:?}", controller.log());
    assert!(
        controller.log().iter().all(|l| !l.contains("started")),
        "{:?}",
        controller.log()
    );
    let flange_after = controller
        .latest_sample()
        .expect("a sample")
        .base_from_flange;
    assert_eq!(flange_before, flange_after, "the robot moved");
    controller.shutdown();
    let _ = std::fs::remove_dir_all(&dir);
}
