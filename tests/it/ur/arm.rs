//! The virtual controller's arm: joints that follow the flange by the robot model's
//! kinematics, motions out of reach refused, the model in the state stream's kinematics info
//! and configuration data, and the dashboard's per-version command table.

use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};

use tcfcal::ur::link::robot_message_texts;
use tcfcal::ur::rtde::client::RtdeClient;
use tcfcal::ur::rtde::codec::Value;
use tcfcal::virtual_controller::kinematics::{Arm, RobotModel};
use tcfcal::virtual_controller::{ControllerOptions, VirtualController};

const TIMEOUT: Duration = Duration::from_secs(5);

fn options(scenario: &str) -> ControllerOptions {
    ControllerOptions::for_tests(scenario, 1)
}

/// While the demo moves the arm, `actual_q` is the joints that put the flange where
/// `actual_TCP_pose` says (no program: the TCP is the flange), and they move with it.
#[test]
fn the_joints_follow_the_flange() {
    let mut o = options("ur10e-nominal");
    o.demo_motion = true;
    let c = VirtualController::start(&o).expect("start");
    let mut client = RtdeClient::connect(c.addrs().rtde, TIMEOUT).expect("connect");
    let names: Vec<String> = ["actual_q", "actual_TCP_pose", "target_q", "actual_qd"]
        .map(String::from)
        .to_vec();
    let recipe = client.setup_outputs(50.0, &names).expect("setup").clone();
    client.start().expect("start");
    let arm = Arm::new(RobotModel::Ur10e);
    let mut first: Option<[f64; 6]> = None;
    let mut moved = 0.0_f64;
    let mut n = 0;
    let deadline = Instant::now() + Duration::from_secs(3);
    while Instant::now() < deadline {
        let s = client.receive().expect("package");
        let get = |n: &str| {
            recipe
                .get(&s.values, n)
                .and_then(Value::as_vector6d)
                .expect(n)
        };
        let q = get("actual_q");
        let pose = get("actual_TCP_pose");
        let fk = arm.forward(&q);
        let p = fk.translation.vector / 1000.0;
        let d =
            ((p.x - pose[0]).powi(2) + (p.y - pose[1]).powi(2) + (p.z - pose[2]).powi(2)).sqrt();
        n += 1;
        // Known limit: the first package after the setup may still carry the joints of the
        // controller's 10 Hz idle update (the arm at rest: the report noise, ~0.03 mm);
        // every later one must match.
        if n == 1 {
            assert!(
                d < 1e-3,
                "package 1: FK(actual_q) is {d} m from actual_TCP_pose"
            );
            continue;
        }
        assert!(
            d < 1e-6,
            "package {n} at {:?} s: FK(actual_q) is {d} m from actual_TCP_pose",
            s.timestamp_s
        );
        // Shoulder lifted, elbow up, wrist down: the table pose's branch.
        assert!(q[1] < 0.0 && q[2] > 0.0, "{q:?}");
        let q0 = *first.get_or_insert(q);
        moved = moved.max(
            q.iter()
                .zip(q0)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max),
        );
    }
    assert!(moved > 0.01, "the joints moved {moved} rad");
}

/// The controller's first sample (its cell starts ticking at once).
fn first_sample(c: &VirtualController) -> tcfcal::robot::Sample {
    let deadline = Instant::now() + TIMEOUT;
    loop {
        if let Some(s) = c.latest_sample() {
            return s;
        }
        assert!(Instant::now() < deadline, "no sample");
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Starts a program on the secondary interface and returns the robot messages the primary
/// one carried within `wait`.
fn run_script(c: &VirtualController, text: &str, wait: Duration) -> Vec<String> {
    let mut primary = TcpStream::connect(c.addrs().primary).expect("primary");
    primary
        .set_read_timeout(Some(Duration::from_millis(50)))
        .expect("timeout");
    let mut got = Vec::new();
    let mut chunk = [0u8; 8192];
    // The version message first: the connection is registered for messages.
    let deadline = Instant::now() + TIMEOUT;
    while got.is_empty() {
        assert!(Instant::now() < deadline, "no version message");
        if let Ok(n) = primary.read(&mut chunk) {
            got.extend_from_slice(&chunk[..n]);
        }
    }
    let mut s = TcpStream::connect(c.addrs().secondary).expect("secondary");
    s.write_all(text.as_bytes()).expect("write");
    let deadline = Instant::now() + wait;
    while Instant::now() < deadline {
        if let Ok(n) = primary.read(&mut chunk) {
            got.extend_from_slice(&chunk[..n]);
        }
    }
    robot_message_texts(&got)
}

/// `movel(p[50.0, 0, 0.35, …])` once ran the TCP 3.6 m from the base of a UR10e. Now the
/// motion is refused before it starts: the program stops with a runtime error that says why,
/// and the flange never left its place.
#[test]
fn a_motion_out_of_reach_stops_the_program_and_nothing_moves() {
    let c = VirtualController::start(&options("ur10e-nominal")).expect("start");
    let start = first_sample(&c);
    let texts = run_script(
        &c,
        "def far():\n  movel(p[50.0, 0, 0.35, 3.14159, 0, 0], a=1.2, v=0.25)\nend\n",
        Duration::from_millis(1500),
    );
    let reason = c.program_stop_reason().expect("the program stopped");
    assert!(reason.contains("cannot reach"), "{reason}");
    assert!(
        texts.iter().any(|t| t.contains("cannot reach")),
        "{texts:?}"
    );
    let now = c.latest_sample().expect("sample");
    let moved = (now.base_from_flange.translation.vector
        - start.base_from_flange.translation.vector)
        .norm();
    assert!(moved < 0.5, "the flange moved {moved} mm");
}

/// The arm's model decides its reach: a UR3e cannot hold the scenarios' start pose 540 mm
/// from its base axis (its reach is about 500 mm), and a CB3 model does not go with an
/// e-Series cell.
#[test]
fn the_robot_model_must_suit_the_cell() {
    let mut o = options("ur10e-nominal");
    o.robot_model = Some(RobotModel::Ur3e);
    let err = VirtualController::start(&o).err().expect("refused");
    assert!(err.to_string().contains("reach"), "{err}");
    o.robot_model = Some(RobotModel::Ur5);
    let err = VirtualController::start(&o).err().expect("refused");
    assert!(err.to_string().contains("CB3"), "{err}");
    o.robot_model = Some(RobotModel::Ur16e);
    let c = VirtualController::start(&o).expect("a UR16e reaches it");
    let mut d = tcfcal::ur::dashboard::DashboardClient::connect(c.addrs().dashboard, TIMEOUT)
        .expect("dashboard");
    assert_eq!(d.robot_model().expect("model"), "UR16");
}

fn f64_at(b: &[u8], at: usize) -> f64 {
    f64::from_be_bytes(b[at..at + 8].try_into().unwrap())
}

fn i32_at(b: &[u8], at: usize) -> i32 {
    i32::from_be_bytes(b[at..at + 4].try_into().unwrap())
}

/// The state stream carries the kinematics info (5) and the configuration data (6) URCL's
/// driver waits for, laid out as URCL parses them (`kinematics_info.cpp`,
/// `configuration_data.cpp`), with UR's published DH table of the arm.
#[test]
fn the_state_stream_carries_the_arms_kinematics_and_configuration() {
    let c = VirtualController::start(&options("ur10e-nominal")).expect("start");
    let mut s = TcpStream::connect(c.addrs().primary).expect("primary");
    s.set_read_timeout(Some(Duration::from_millis(100)))
        .expect("timeout");
    let mut got = Vec::new();
    let mut chunk = [0u8; 8192];
    let deadline = Instant::now() + TIMEOUT;
    let state = loop {
        assert!(Instant::now() < deadline, "no robot state");
        if let Ok(n) = s.read(&mut chunk) {
            got.extend_from_slice(&chunk[..n]);
        }
        // Packages: int32 size, u8 type; robot state is type 16.
        let mut at = 0;
        let mut found = None;
        while got.len() >= at + 5 {
            let size = i32_at(&got, at) as usize;
            if got.len() < at + size {
                break;
            }
            if got[at + 4] == 16 {
                found = Some(got[at..at + size].to_vec());
            }
            at += size;
        }
        if let Some(p) = found {
            break p;
        }
    };
    let mut subs = Vec::new();
    let mut at = 5;
    while at < state.len() {
        let size = i32_at(&state, at) as usize;
        subs.push((state[at + 4], state[at..at + size].to_vec()));
        at += size;
    }
    let types: Vec<u8> = subs.iter().map(|(t, _)| *t).collect();
    assert_eq!(types, vec![0, 1, 4, 3, 2, 5, 6, 7, 8]);
    let sub = |t: u8| subs.iter().find(|(x, _)| *x == t).unwrap().1.clone();
    // Kinematics info: checksum u32[6], then theta, a, d, alpha (double[6] each), u32.
    let k = sub(5);
    assert_eq!(k.len(), 5 + 24 + 4 * 48 + 4);
    let a_at = 5 + 24 + 48;
    let d_at = a_at + 48;
    // UR's DH table of the UR10e: a2 = -0.6127 m, d1 = 0.1807 m, d6 = 0.11655 m.
    assert_eq!(f64_at(&k, a_at + 8), -0.6127);
    assert!((f64_at(&k, d_at) - 0.1807).abs() < 1e-12);
    assert!((f64_at(&k, d_at + 40) - 0.11655).abs() < 1e-12);
    // Configuration data: 6 × (min, max), 6 × (speed, acceleration), 5 doubles, a, d,
    // alpha, theta, then masterboard version, controller box type, robot type, sub type.
    let cfg = sub(6);
    assert_eq!(cfg.len(), 5 + 96 + 96 + 40 + 192 + 16 + 4);
    assert!(
        (f64_at(&cfg, 5) + std::f64::consts::TAU).abs() < 1e-12,
        "−360°"
    );
    // The base joint's speed limit: 120°/s on a UR10e.
    assert!((f64_at(&cfg, 5 + 96) - 120f64.to_radians()).abs() < 1e-12);
    let dh_a = 5 + 96 + 96 + 40;
    assert_eq!(f64_at(&cfg, dh_a + 16), -0.57155, "a3");
    assert!((f64_at(&cfg, dh_a + 48) - 0.1807).abs() < 1e-12, "d1");
    // URCL's RobotType (include/ur_client_library/ur/datatypes.h): UR10 = 2.
    assert_eq!(i32_at(&cfg, dh_a + 192 + 8), 2);
}

/// Connects to the dashboard and answers each line.
fn dashboard_replies(c: &VirtualController, lines: &[&str]) -> Vec<String> {
    let mut s = TcpStream::connect(c.addrs().dashboard).expect("dashboard");
    s.set_read_timeout(Some(TIMEOUT)).expect("timeout");
    let mut reader = std::io::BufReader::new(s.try_clone().expect("clone"));
    let mut line = String::new();
    std::io::BufRead::read_line(&mut reader, &mut line).expect("greeting");
    lines
        .iter()
        .map(|l| {
            s.write_all(format!("{l}\n").as_bytes()).expect("write");
            let mut reply = String::new();
            std::io::BufRead::read_line(&mut reader, &mut reply).expect("reply");
            reply.trim_end().to_owned()
        })
        .collect()
}

/// The 15 commands of 5.11 the issue found "could not understand", answered with the replies
/// UR's Client Library expects; and a CB3 3.15 that does not know the e-Series ones.
#[test]
fn the_dashboard_knows_each_versions_commands() {
    let c = VirtualController::start(&options("ur10e-nominal")).expect("start");
    let replies = dashboard_replies(
        &c,
        &[
            "programState",
            "running",
            "get loaded program",
            "isProgramSaved",
            "get serial number",
            "get operational mode",
            "version",
            "pause",
            "popup Check the nozzle",
            "close popup",
            "addToLog calibration started",
            "load installation default.installation",
            "saveLog",
            "restart safety",
            "quit",
        ],
    );
    let expect_start = [
        "STOPPED ",
        "Program running: false",
        "No program loaded",
        "true ",
        "20",
        "NONE",
        "5.11.1.",
        "Failed to execute: pause",
        "showing popup",
        "closing popup",
        "Added log message",
        "Loading installation: ",
        "Log saved to disk",
        "Restarting safety",
        "Disconnected",
    ];
    for (reply, want) in replies.iter().zip(expect_start) {
        assert!(reply.starts_with(want), "{reply:?} does not start {want:?}");
        assert!(!reply.starts_with("could not understand"), "{reply}");
    }
    assert!(c.log().iter().any(|l| l.contains("calibration started")));
    // `restart safety` leaves the arm off: power on takes its time before IDLE.
    let modes = dashboard_replies(&c, &["robotmode"]);
    assert_eq!(modes, vec!["Robotmode: POWER_OFF"]);

    let cb3 = VirtualController::start(&options("ur10-cb3")).expect("start");
    let replies = dashboard_replies(
        &cb3,
        &[
            "safetystatus",
            "version",
            "is in remote control",
            "safetymode",
            "setUserRole programmer",
        ],
    );
    assert_eq!(
        replies,
        vec![
            "could not understand: 'safetystatus'",
            "could not understand: 'version'",
            "could not understand: 'is in remote control'",
            "Safetymode: NORMAL",
            "Setting user role: programmer",
        ]
    );
}
