//! The virtual controller's protocols, seen by tcfcal's own clients: RTDE versions, fields,
//! rates and refusals, the standard inputs, dashboard replies, the secondary interface
//! running URScript and refusing what a real controller refuses (the line in its robot
//! message) and streaming the robot state (and nothing else), and the primary interface,
//! where the robot messages go.

use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};

use tcfcal::ur::dashboard::{DashboardClient, RobotMode, SafetyStatus};
use tcfcal::ur::link::robot_message_texts;
use tcfcal::ur::rtde::client::{RtdeClient, RtdeError};
use tcfcal::ur::rtde::codec::{ProtocolVersion, Value};
use tcfcal::ur::rtde::recipe::RecipeError;
use tcfcal::virtual_controller::{ControllerOptions, VirtualController};

const TIMEOUT: Duration = Duration::from_secs(5);

fn start(scenario: &str) -> VirtualController {
    VirtualController::start(&ControllerOptions::for_tests(scenario, 1)).expect("start")
}

/// The output variables SDU's ur_rtde 1.6 `RTDEReceiveInterface` asks for by default.
const UR_RTDE_DEFAULTS: &str = "timestamp,target_q,target_qd,target_qdd,target_current,\
target_moment,actual_q,actual_qd,actual_current,joint_control_output,actual_TCP_pose,\
actual_TCP_speed,actual_TCP_force,target_TCP_pose,target_TCP_speed,actual_digital_input_bits,\
joint_temperatures,actual_execution_time,robot_mode,joint_mode,safety_mode,\
actual_tool_accelerometer,speed_scaling,target_speed_fraction,actual_momentum,\
actual_main_voltage,actual_robot_voltage,actual_robot_current,actual_joint_voltage,\
actual_digital_output_bits,runtime_state,standard_analog_input0,standard_analog_input1,\
standard_analog_output0,standard_analog_output1,robot_status_bits,safety_status_bits,\
ft_raw_wrench,payload,payload_cog,payload_inertia,output_int_register_2,\
output_int_register_12,output_int_register_13,output_int_register_14,output_int_register_15,\
output_int_register_16,output_int_register_17,output_int_register_18,output_int_register_19,\
output_double_register_12,output_double_register_13,output_double_register_14,\
output_double_register_15,output_double_register_16,output_double_register_17,\
output_double_register_18,output_double_register_19";

#[test]
fn e_series_rtde_serves_ur_rtde_defaults_at_500_hz() {
    let c = start("ur10e-nominal");
    let mut client = RtdeClient::connect(c.addrs().rtde, TIMEOUT).expect("connect");
    assert_eq!(client.protocol_version(), ProtocolVersion::V2);
    let v = client.controller_version().expect("version");
    assert_eq!(v.major, 5);
    let names: Vec<String> = UR_RTDE_DEFAULTS.split(',').map(str::to_owned).collect();
    let recipe = client
        .setup_outputs(500.0, &names)
        .expect("every field known")
        .clone();
    client.start().expect("start");
    let mut times = Vec::new();
    for _ in 0..50 {
        let s = client.receive().expect("package");
        times.push(s.timestamp_s.expect("timestamp"));
        let pose = recipe
            .get(&s.values, "actual_TCP_pose")
            .and_then(Value::as_vector6d)
            .expect("pose");
        // Metres: the scenario starts the flange at (0.5, -0.2, 0.35).
        assert!(
            (pose[0] - 0.5).abs() < 0.01 && (pose[2] - 0.35).abs() < 0.01,
            "{pose:?}"
        );
        let mode = recipe.get(&s.values, "robot_mode").and_then(Value::as_i32);
        assert_eq!(mode, Some(7), "RUNNING");
    }
    for w in times.windows(2) {
        assert!((w[1] - w[0] - 0.002).abs() < 1e-9, "{times:?}");
    }
    assert_eq!(client.dropped_packages(), 0);
}

#[test]
fn cb3_reports_version_3_and_125_hz() {
    let c = start("ur10-cb3");
    let mut client = RtdeClient::connect(c.addrs().rtde, TIMEOUT).expect("connect");
    let v = client.controller_version().expect("version");
    assert!(v.is_cb3(), "{v}");
    assert_eq!(v.full_rate_hz(), 125.0);
    client
        .setup_outputs(125.0, &["timestamp".to_owned(), "safety_mode".to_owned()])
        .expect("setup");
    client.start().expect("start");
    let a = client.receive().expect("package").timestamp_s.expect("t");
    let b = client.receive().expect("package").timestamp_s.expect("t");
    assert!((b - a - 0.008).abs() < 1e-9);
}

#[test]
fn lower_frequencies_are_served_as_a_fraction_of_the_rate() {
    let c = start("ur10e-nominal");
    let mut client = RtdeClient::connect(c.addrs().rtde, TIMEOUT).expect("connect");
    client
        .setup_outputs(125.0, &["timestamp".to_owned()])
        .expect("setup");
    client.start().expect("start");
    let a = client.receive().expect("package").timestamp_s.expect("t");
    let b = client.receive().expect("package").timestamp_s.expect("t");
    assert!((b - a - 0.008).abs() < 1e-9, "{a} {b}");
}

/// An output frequency above the real-time rate (500 Hz e-Series, 125 Hz CB3) or not
/// above zero is refused (recipe id 0); the rate itself is taken. What a real controller
/// does there is unverified (docs/ur-setup.md): the virtual one takes the stricter side.
#[test]
fn output_frequencies_outside_the_real_time_rate_are_refused() {
    for (scenario, full_hz) in [("ur10e-nominal", 500.0), ("ur10-cb3", 125.0)] {
        let c = start(scenario);
        for f in [full_hz + 1.0, 0.0, -125.0, f64::NAN] {
            let mut client = RtdeClient::connect(c.addrs().rtde, TIMEOUT).expect("connect");
            match client.setup_outputs(f, &["timestamp".to_owned()]) {
                Err(RtdeError::Recipe(RecipeError::Refused)) => {}
                other => panic!("{scenario} at {f} Hz: expected a refusal, got {other:?}"),
            }
            assert!(client.start().is_err(), "{scenario} at {f} Hz: started");
        }
        let mut client = RtdeClient::connect(c.addrs().rtde, TIMEOUT).expect("connect");
        client
            .setup_outputs(full_hz, &["timestamp".to_owned()])
            .expect("the full rate itself is allowed");
    }
}

#[test]
fn unknown_names_are_not_found_and_inputs_have_one_writer() {
    let c = start("ideal");
    let mut client = RtdeClient::connect(c.addrs().rtde, TIMEOUT).expect("connect");
    match client.setup_outputs(500.0, &["timestamp".to_owned(), "no_such_field".to_owned()]) {
        Err(RtdeError::Recipe(RecipeError::NotFound { name })) => assert_eq!(name, "no_such_field"),
        other => panic!("expected NOT_FOUND, got {other:?}"),
    }
    let names = vec!["input_int_register_30".to_owned()];
    client.setup_inputs(&names).expect("first writer");
    let mut other = RtdeClient::connect(c.addrs().rtde, TIMEOUT).expect("connect");
    match other.setup_inputs(&names) {
        Err(RtdeError::Recipe(RecipeError::InUse { name })) => assert_eq!(name, names[0]),
        other => panic!("expected IN_USE, got {other:?}"),
    }
    // An output is no input.
    assert!(other.setup_inputs(&["timestamp".to_owned()]).is_err());
}

#[test]
fn dashboard_answers_like_ur() {
    let c = start("ur10e-nominal");
    let mut d = DashboardClient::connect(c.addrs().dashboard, TIMEOUT).expect("connect");
    assert_eq!(d.robot_mode().expect("mode"), RobotMode::Running);
    assert_eq!(d.safety_status().expect("safety"), SafetyStatus::Normal);
    assert!(d.polyscope_version().expect("version").is_e_series());
    assert!(d.is_in_remote_control().expect("remote"));
    assert_eq!(
        d.send_raw("make coffee").expect("reply"),
        "could not understand: 'make coffee'"
    );
    d.power_off().expect("power off");
    assert_eq!(d.robot_mode().expect("mode"), RobotMode::PowerOff);
    d.power_on().expect("power on");
    d.brake_release().expect("brakes");
    // Powering on and releasing the brakes take their time (tests/it/ur/safety.rs).
    assert_ne!(d.robot_mode().expect("mode"), RobotMode::Running);
    let deadline = Instant::now() + Duration::from_secs(10);
    while d.robot_mode().expect("mode") != RobotMode::Running {
        assert!(Instant::now() < deadline, "never RUNNING");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Sends `text` to the secondary interface; returns the robot messages that come back on the
/// primary interface (a real controller sends none on the secondary).
fn send_script(c: &VirtualController, text: &str) -> Vec<String> {
    let mut primary = TcpStream::connect(c.addrs().primary).expect("connect");
    primary
        .set_read_timeout(Some(Duration::from_millis(100)))
        .expect("timeout");
    let mut s = TcpStream::connect(c.addrs().secondary).expect("connect");
    // The primary connection is registered before the script arrives: its version message
    // is its first package.
    let mut got = Vec::new();
    let mut chunk = [0u8; 4096];
    let deadline = Instant::now() + TIMEOUT;
    while primary_packages(&got).is_empty() {
        assert!(
            Instant::now() < deadline,
            "no version message on the primary"
        );
        if let Ok(n) = primary.read(&mut chunk) {
            got.extend_from_slice(&chunk[..n]);
        }
    }
    s.write_all(text.as_bytes()).expect("write");
    let deadline = Instant::now() + TIMEOUT;
    while Instant::now() < deadline {
        if let Ok(n) = primary.read(&mut chunk) {
            got.extend_from_slice(&chunk[..n]);
            let texts = robot_message_texts(&got);
            if texts.iter().any(|t| t.starts_with("script error")) {
                return texts
                    .into_iter()
                    .filter(|t| t.starts_with("script error"))
                    .collect();
            }
        }
    }
    Vec::new()
}

/// Sends `text`, which must be refused before it runs: one runtime-exception message naming
/// `line` and saying `what` in URControl's words.
fn assert_refused(c: &VirtualController, text: &str, line: u32, what: &str) {
    let texts = send_script(c, text);
    assert_eq!(texts.len(), 1, "{texts:?}");
    assert!(texts[0].contains(&format!("line {line},")), "{}", texts[0]);
    assert!(texts[0].contains(what), "{}", texts[0]);
    assert!(!c.program_running());
}

#[test]
fn a_program_with_unbalanced_blocks_does_not_start() {
    let c = start("ideal");
    assert_refused(
        &c,
        "def f():\n  while True:\n    sync()\nend\n",
        1,
        "syntax_error_on_line:1:def f():",
    );
    assert_refused(
        &c,
        "def f():\n  sync()\n  end\nend\n",
        4,
        "syntax_error_on_line:4:end:",
    );
}

#[test]
fn a_program_calling_an_unknown_function_does_not_start() {
    let c = start("ideal");
    assert_refused(
        &c,
        "def f():\n  sync()\n  movejj([0, 0, 0, 0, 0, 0])\nend\n",
        3,
        "compile_error_name_not_found:movejj:",
    );
}

#[test]
fn a_call_with_a_wrong_number_of_arguments_does_not_start() {
    let c = start("ideal");
    assert_refused(
        &c,
        "def f():\n  x = cos(1, 2)\nend\n",
        2,
        "Type error: cos takes exactly 1 arguments (2 given)",
    );
}

#[test]
fn a_program_reading_an_undefined_variable_does_not_start() {
    let c = start("ideal");
    assert_refused(
        &c,
        "def f():\n  x = 1\n  y = x + z\nend\n",
        3,
        "compile_error_name_not_found:z:",
    );
}

/// A type error while running stops the program; the runtime exception names its line.
#[test]
fn a_type_error_at_run_time_stops_the_program() {
    let c = start("ideal");
    let texts = send_script(
        &c,
        "def f():\n  i = 0\n  while i < 10:\n    i = i + 1\n    sync()\n  end\n  x = i + p[0, 0, 0, 0, 0, 0]\nend\n",
    );
    assert_eq!(texts.len(), 1, "{texts:?}");
    assert!(texts[0].contains("line 7,"), "{}", texts[0]);
    assert!(texts[0].contains("type error: int + pose"), "{}", texts[0]);
    assert!(!c.program_running());
    let reason = c.program_stop_reason().unwrap_or_default();
    assert!(reason.contains("runtime error in line 7"), "{reason}");
}

/// The control script cut short or edited is refused for what it then says, as a real
/// controller would: no hash, no header, the text itself.
#[test]
fn a_truncated_or_edited_control_script_is_refused() {
    use tcfcal::ur::script::{ScriptOptions, control_script};
    let c = start("ideal");
    let text = control_script(&ScriptOptions::default()).expect("script");
    let edited = text.replace("stopl(", "stopx(");
    let line = edited
        .lines()
        .position(|l| l.contains("stopx("))
        .expect("the stop line") as u32
        + 1;
    assert_refused(&c, &edited, line, "compile_error_name_not_found:stopx:");
    let cut = text
        .lines()
        .take_while(|l| !l.contains("while True:"))
        .chain(["  while True:", "    sync()", "end"])
        .collect::<Vec<_>>()
        .join("\n");
    assert_refused(&c, &format!("{cut}\n"), 1, "syntax_error_on_line:1:def ");
}

#[test]
fn the_secondary_interface_refuses_other_scripts() {
    let c = start("ideal");
    let texts = send_script(&c, "def other():\n  movejj([0, 0, 0, 0, 0, 0])\nend\n");
    assert_eq!(texts.len(), 1, "{texts:?}");
    assert!(
        texts[0].contains("compile_error_name_not_found:movejj:"),
        "{}",
        texts[0]
    );
    // A single line is a program of that line (CB3's `set_digital_out` is no e-Series
    // function).
    let texts = send_script(&c, "set_digital_out(0, True)\n");
    assert!(
        texts[0].contains("compile_error_name_not_found:set_digital_out:"),
        "{texts:?}"
    );
    assert!(!c.program_running());
}

#[test]
fn the_technician_can_swap_tool_and_pin() {
    use tcfcal::sim::Mounted;
    let mut options = ControllerOptions::for_tests("ideal", 1);
    options.mounted = Mounted::Pin;
    let c = VirtualController::start(&options).expect("start");
    assert_eq!(
        c.ground_truth_for_tests_and_training().mounted,
        Mounted::Pin
    );
    c.mount(Mounted::Tool);
    assert_eq!(
        c.ground_truth_for_tests_and_training().mounted,
        Mounted::Tool
    );
}

#[test]
fn protocol_version_1_clients_are_served_too() {
    use tcfcal::ur::rtde::client::FrameReader;
    use tcfcal::ur::rtde::codec::{ClientPackage, ControllerPackage, FieldType};
    let c = start("ur10e-nominal");
    let mut s = TcpStream::connect(c.addrs().rtde).expect("connect");
    let mut frames = FrameReader::new();
    let v1 = ProtocolVersion::V1;
    let mut ask = |s: &mut TcpStream, p: ClientPackage| {
        s.write_all(&p.encode(v1).expect("encode")).expect("write");
        let bytes = frames
            .read_package(s, Instant::now() + TIMEOUT, "reply", TIMEOUT)
            .expect("reply");
        ControllerPackage::decode(&bytes, v1).expect("decode").0
    };
    assert_eq!(
        ask(&mut s, ClientPackage::RequestProtocolVersion { version: 3 }),
        ControllerPackage::ProtocolVersionAccepted(false)
    );
    assert_eq!(
        ask(&mut s, ClientPackage::RequestProtocolVersion { version: 1 }),
        ControllerPackage::ProtocolVersionAccepted(true)
    );
    let setup = ask(
        &mut s,
        ClientPackage::SetupOutputs {
            frequency_hz: None,
            variables: vec!["timestamp".into(), "actual_digital_input_bits".into()],
        },
    );
    assert_eq!(
        setup,
        ControllerPackage::SetupOutputs {
            recipe_id: None,
            types: vec![
                FieldType::Type(tcfcal::ur::rtde::codec::DataType::Double),
                FieldType::Type(tcfcal::ur::rtde::codec::DataType::Uint64),
            ],
        }
    );
    assert_eq!(
        ask(&mut s, ClientPackage::Start),
        ControllerPackage::StartAccepted(true)
    );
    let bytes = frames
        .read_package(&mut s, Instant::now() + TIMEOUT, "data", TIMEOUT)
        .expect("data");
    match ControllerPackage::decode(&bytes, v1).expect("decode").0 {
        ControllerPackage::DataPackage { recipe_id, payload } => {
            assert_eq!(recipe_id, None);
            assert_eq!(payload.len(), 16);
        }
        other => panic!("expected data, got {other:?}"),
    }
}

/// A line before `def` is a line of its own ("URScript programs or commands are sent in
/// clear text", UR script manual, "Connecting to URControl"): a statement there runs as a
/// program of its own before the program (here one that does not compile, refused with
/// URControl's words for its line), and the program after it is taken.
#[test]
fn a_line_before_def_is_taken_on_its_own() {
    use tcfcal::ur::script::{ScriptOptions, control_script};
    let c = start("ideal");
    let text = control_script(&ScriptOptions::default()).expect("script");
    let texts = send_script(&c, "x = undefined_before_def\n");
    assert_eq!(texts.len(), 1, "{texts:?}");
    assert!(
        texts[0].contains("compile_error_name_not_found:undefined_before_def:"),
        "{}",
        texts[0]
    );
    assert!(!c.program_running());
    // The script as sent now starts.
    let mut s = TcpStream::connect(c.addrs().secondary).expect("connect");
    s.write_all(text.as_bytes()).expect("write");
    let deadline = Instant::now() + TIMEOUT;
    while !c.program_running() {
        assert!(Instant::now() < deadline, "the script did not start");
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Each closed dashboard or secondary connection gives its socket back at once: 80 of them
/// leave nothing open.
#[test]
fn closed_connections_release_their_sockets() {
    let c = start("ideal");
    for i in 0..80 {
        let addr = if i % 2 == 0 {
            c.addrs().dashboard
        } else {
            c.addrs().secondary
        };
        drop(TcpStream::connect(addr).expect("connect"));
    }
    let deadline = Instant::now() + TIMEOUT;
    while c.open_connections() > 0 {
        assert!(
            Instant::now() < deadline,
            "{} connections still held",
            c.open_connections()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Input registers held by a connection that has just closed stay `IN_USE` for a moment, as
/// a real controller's may.
#[test]
fn input_registers_of_a_closed_connection_are_in_use_for_a_moment() {
    let c = start("ideal");
    let names = vec!["input_int_register_30".to_owned()];
    let mut first = RtdeClient::connect(c.addrs().rtde, TIMEOUT).expect("connect");
    first.setup_inputs(&names).expect("first setup");
    // Connected before the first goes, so one round trip follows the close.
    let mut second = RtdeClient::connect(c.addrs().rtde, TIMEOUT).expect("connect");
    drop(first);
    let mut refused_once = false;
    let deadline = Instant::now() + TIMEOUT;
    loop {
        match second.setup_inputs(&names) {
            Ok(_) => break,
            Err(RtdeError::Recipe(RecipeError::InUse { .. })) => refused_once = true,
            Err(e) => panic!("{e}"),
        }
        assert!(Instant::now() < deadline, "still in use");
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(
        refused_once,
        "released at once: kinder than a real controller"
    );
}

/// The packages of UR's primary/secondary protocol in `bytes` (whole ones only): type and
/// bytes, read from the documented frame (`int32 size` of the whole package, `u8 type`).
fn primary_packages(bytes: &[u8]) -> Vec<(u8, Vec<u8>)> {
    let mut out = Vec::new();
    let mut at = 0;
    while bytes.len() - at >= 5 {
        let size = i32::from_be_bytes(bytes[at..at + 4].try_into().unwrap()) as usize;
        assert!(size >= 5, "a package of {size} bytes");
        if bytes.len() - at < size {
            break;
        }
        out.push((bytes[at + 4], bytes[at..at + size].to_vec()));
        at += size;
    }
    out
}

/// The sub-packages of a robot-state package by type: (type, whole sub-package).
fn state_sub_packages(package: &[u8]) -> Vec<(u8, Vec<u8>)> {
    let mut subs = Vec::new();
    let mut at = 5;
    while at < package.len() {
        let size = i32::from_be_bytes(package[at..at + 4].try_into().unwrap()) as usize;
        assert!(
            size >= 5 && at + size <= package.len(),
            "sub-package {size}"
        );
        subs.push((package[at + 4], package[at..at + size].to_vec()));
        at += size;
    }
    subs
}

/// As a CB3 3.15 does on port 30002: the version message first, then robot-state packages at
/// 10 Hz in 3.15's layout, with the TCP pose moving and the beams' inputs switching under the
/// demo motion.
#[test]
fn the_secondary_interface_streams_the_robot_state_at_10_hz() {
    let mut options = ControllerOptions::for_tests("ur10-cb3", 1);
    options.demo_motion = true;
    let c = VirtualController::start(&options).expect("start");
    let mut s = TcpStream::connect(c.addrs().secondary).expect("connect");
    s.set_read_timeout(Some(Duration::from_millis(50)))
        .expect("timeout");
    let mut got = Vec::new();
    let mut chunk = [0u8; 8192];
    let mut arrivals = Vec::new();
    let begin = Instant::now();
    while begin.elapsed() < Duration::from_secs(6) {
        if let Ok(n) = s.read(&mut chunk) {
            got.extend_from_slice(&chunk[..n]);
            let whole = primary_packages(&got).len();
            arrivals.resize(whole, begin.elapsed());
        }
    }
    let packages = primary_packages(&got);
    // The version message: robot message (20) of type 3, "URControl", 3.15.
    let (kind, version) = &packages[0];
    assert_eq!(*kind, 20);
    assert_eq!(version[14], 3, "ROBOT_MESSAGE_VERSION");
    assert_eq!(&version[16..25], b"URControl");
    assert_eq!((version[25], version[26]), (3, 15));
    // Robot state at 10 Hz: about 60 in 6 s (a busy machine may delay some).
    let states: Vec<&Vec<u8>> = packages[1..]
        .iter()
        .filter(|(k, _)| *k == 16)
        .map(|(_, p)| p)
        .collect();
    assert!(
        (45..=62).contains(&states.len()),
        "{} packages",
        states.len()
    );
    let span = arrivals[arrivals.len() - 1] - arrivals[1];
    let rate = (states.len() - 1) as f64 / span.as_secs_f64();
    assert!((8.0..=11.0).contains(&rate), "{rate:.1} Hz");
    let mut xs = Vec::new();
    let mut bits = Vec::new();
    for p in &states {
        let subs = state_sub_packages(p);
        let sizes: Vec<(u8, usize)> = subs.iter().map(|(t, b)| (*t, b.len())).collect();
        // 3.10 and later: robot mode 47, joint 251, cartesian 101, masterboard 75, tool 37.
        assert_eq!(
            sizes,
            vec![
                (0, 47),
                (1, 251),
                (4, 101),
                (3, 75),
                (2, 37),
                (5, 225),
                (6, 449),
                (7, 61),
                (8, 9)
            ]
        );
        let mode = &subs[0].1;
        assert_eq!(mode[5 + 8 + 7], 7, "ROBOT_MODE_RUNNING");
        // isRealRobotConnected, isRealRobotEnabled, isRobotPowerOn: 1, 1, 1, as in the URSim
        // 5.8 robot state UR's Client Library keeps (tests/test_primary_parser.cpp).
        assert_eq!(mode[5 + 8..5 + 8 + 3], [1, 1, 1]);
        let cartesian = &subs[2].1;
        xs.push(f64::from_be_bytes(cartesian[5..13].try_into().unwrap()));
        let masterboard = &subs[3].1;
        bits.push(u32::from_be_bytes(masterboard[5..9].try_into().unwrap()));
    }
    let travel =
        xs.iter().cloned().fold(f64::MIN, f64::max) - xs.iter().cloned().fold(f64::MAX, f64::min);
    assert!(travel > 0.01, "TCP x moved {travel} m");
    for bit in [0, 1] {
        let seen: std::collections::BTreeSet<u32> = bits.iter().map(|b| b >> bit & 1).collect();
        assert_eq!(seen.len(), 2, "input {bit} never switched: {bits:?}");
    }
}

/// SDU's ur_rtde sets up the standard RTDE inputs (digital outputs, speed slider, analog
/// outputs) and numbers its recipes as if each setup succeeds: the controller takes them, and
/// the digital outputs set so read back as `actual_digital_output_bits`.
#[test]
fn the_standard_rtde_inputs_are_taken_and_the_digital_outputs_read_back() {
    let c = start("ur10e-nominal");
    let mut writer = RtdeClient::connect(c.addrs().rtde, TIMEOUT).expect("connect");
    let names: Vec<String> = [
        "input_int_register_23",
        "standard_digital_output_mask",
        "standard_digital_output",
        "configurable_digital_output_mask",
        "configurable_digital_output",
    ]
    .map(str::to_owned)
    .to_vec();
    let recipe = writer.setup_inputs(&names).expect("taken");
    for other in [
        vec!["tool_digital_output_mask", "tool_digital_output"],
        vec!["speed_slider_mask", "speed_slider_fraction"],
        vec![
            "standard_analog_output_mask",
            "standard_analog_output_type",
            "standard_analog_output_0",
            "standard_analog_output_1",
        ],
    ] {
        let other: Vec<String> = other.into_iter().map(str::to_owned).collect();
        writer.setup_inputs(&other).expect("taken");
    }
    // Standard output 2 high; configurable output 1 high; then standard 2 low, the rest kept.
    let values = |std_mask, std, conf_mask, conf| {
        vec![
            Value::Int32(0),
            Value::Uint8(std_mask),
            Value::Uint8(std),
            Value::Uint8(conf_mask),
            Value::Uint8(conf),
        ]
    };
    let mut reader = RtdeClient::connect(c.addrs().rtde, TIMEOUT).expect("connect");
    reader
        .setup_outputs(125.0, &["actual_digital_output_bits".to_owned()])
        .expect("known");
    reader.start().expect("start");
    let mut read_until = |want: u64| {
        let deadline = Instant::now() + TIMEOUT;
        loop {
            let s = reader.receive().expect("package");
            if s.values[0].as_u64() == Some(want) {
                return;
            }
            assert!(
                Instant::now() < deadline,
                "outputs {:?}, not {want}",
                s.values
            );
        }
    };
    writer
        .send_inputs(&recipe, &values(0b100, 0b100, 0b10, 0b10))
        .expect("send");
    read_until(1 << 2 | 1 << 9);
    writer
        .send_inputs(&recipe, &values(0b100, 0, 0, 0))
        .expect("send");
    read_until(1 << 9);
}

/// The primary interface streams as the secondary does, and it is where a real controller
/// sends its robot messages: a runtime error of the running program arrives there as a
/// runtime-exception message (robot message type 10) with its line.
#[test]
fn the_primary_interface_streams_the_state_and_the_robot_messages() {
    use tcfcal::ur::script::{ScriptOptions, control_script};
    use tcfcal::virtual_controller::Fault;
    let c = start("ur10e-nominal");
    // The heartbeat the script's RTDE watchdog watches, fed below while the test runs.
    let mut rtde = RtdeClient::connect(c.addrs().rtde, TIMEOUT).expect("connect");
    let heartbeat = rtde
        .setup_inputs(&[tcfcal::ur::registers::IN_HEARTBEAT.rtde_name()])
        .expect("heartbeat");
    let mut beat = 0;
    let mut feed = || {
        beat += 1;
        rtde.send_inputs(&heartbeat, &[Value::Int32(beat)])
            .expect("heartbeat");
    };
    feed();
    let text = control_script(&ScriptOptions::default()).expect("script");
    let mut script = TcpStream::connect(c.addrs().secondary).expect("connect");
    script.write_all(text.as_bytes()).expect("write");
    let deadline = Instant::now() + TIMEOUT;
    while !c.program_running() {
        assert!(Instant::now() < deadline, "the script did not start");
        feed();
        std::thread::sleep(Duration::from_millis(10));
    }
    let mut s = TcpStream::connect(c.addrs().primary).expect("connect");
    s.set_read_timeout(Some(Duration::from_millis(50)))
        .expect("timeout");
    let mut got = Vec::new();
    let mut chunk = [0u8; 8192];
    let mut injected = false;
    let deadline = Instant::now() + TIMEOUT;
    loop {
        assert!(
            Instant::now() < deadline,
            "no runtime exception on the primary"
        );
        feed();
        if let Ok(n) = s.read(&mut chunk) {
            got.extend_from_slice(&chunk[..n]);
        }
        let packages = primary_packages(&got);
        if !injected && packages.iter().filter(|(k, _)| *k == 16).count() >= 2 {
            assert!(c.program_running(), "{:?}", c.program_stop_reason());
            c.inject(Fault::ScriptRuntimeError);
            injected = true;
        }
        let exception = packages.iter().find(|(k, p)| *k == 20 && p[14] == 10);
        if let Some((_, p)) = exception {
            // The script's own movec line, found in the text sent.
            let movec = text
                .lines()
                .position(|l| l.trim_start().starts_with("movec("))
                .expect("a movec line")
                + 1;
            assert_eq!(
                i32::from_be_bytes(p[15..19].try_into().unwrap()),
                i32::try_from(movec).unwrap()
            );
            assert_eq!((packages[0].0, packages[0].1[14]), (20, 3), "version first");
            let state = &packages.iter().find(|(k, _)| *k == 16).expect("state").1;
            let subs = state_sub_packages(state);
            assert_eq!(subs[0].1.len(), 47, "5.x robot mode data");
            break;
        }
    }
}

/// UR's guide: "Secondary client: port 30002 (Only robot state and the Version messages)".
/// Around a refused script and a runtime error of the running one, the secondary stream
/// carries robot-state packages (16) and the version message (20, robot message type 3)
/// only, while the primary gets both robot messages.
#[test]
fn the_secondary_interface_carries_no_robot_message() {
    use tcfcal::ur::script::{ScriptOptions, control_script};
    use tcfcal::virtual_controller::Fault;
    let c = start("ur10e-nominal");
    let mut rtde = RtdeClient::connect(c.addrs().rtde, TIMEOUT).expect("connect");
    let heartbeat = rtde
        .setup_inputs(&[tcfcal::ur::registers::IN_HEARTBEAT.rtde_name()])
        .expect("heartbeat");
    let mut beat = 0;
    let mut feed = || {
        beat += 1;
        rtde.send_inputs(&heartbeat, &[Value::Int32(beat)])
            .expect("heartbeat");
    };
    feed();
    let connect = |addr| {
        let s = TcpStream::connect(addr).expect("connect");
        s.set_read_timeout(Some(Duration::from_millis(20)))
            .expect("timeout");
        s
    };
    let mut secondary = connect(c.addrs().secondary);
    let mut primary = connect(c.addrs().primary);
    let (mut on_secondary, mut on_primary) = (Vec::new(), Vec::new());
    let mut chunk = [0u8; 8192];
    let mut read = |s: &mut TcpStream, into: &mut Vec<u8>| {
        if let Ok(n) = s.read(&mut chunk) {
            into.extend_from_slice(&chunk[..n]);
        }
    };
    // The primary connection is taken in once its version message comes.
    let deadline = Instant::now() + TIMEOUT;
    while primary_packages(&on_primary).is_empty() {
        assert!(
            Instant::now() < deadline,
            "no version message on the primary"
        );
        read(&mut primary, &mut on_primary);
    }
    // Refused: not a program.
    secondary
        .write_all(b"def other():\n  movejj([0, 0, 0, 0, 0, 0])\nend\n")
        .expect("write");
    let text = control_script(&ScriptOptions::default()).expect("script");
    // Read for a second after the script starts, then inject the error and read two more
    // (a loaded machine may take a while to start the script: up to 20 s in all).
    let begin = Instant::now();
    let (mut sent, mut injected) = (false, false);
    let mut running_since: Option<Instant> = None;
    let mut until = begin + Duration::from_secs(20);
    while Instant::now() < until {
        feed();
        read(&mut secondary, &mut on_secondary);
        read(&mut primary, &mut on_primary);
        // The control script once the refusal is out (a text is one script until its `end`).
        if !sent && !robot_message_texts(&on_primary).is_empty() {
            secondary.write_all(text.as_bytes()).expect("write");
            sent = true;
        }
        if c.program_running() {
            running_since.get_or_insert_with(Instant::now);
        }
        if !injected && running_since.is_some_and(|t| t.elapsed() > Duration::from_secs(1)) {
            c.inject(Fault::ScriptRuntimeError);
            injected = true;
            until = Instant::now() + Duration::from_secs(2);
        }
    }
    assert!(injected, "the control script did not start: {:?}", c.log());
    let secondary_packages = primary_packages(&on_secondary);
    assert!(
        secondary_packages.len() > 20,
        "{}",
        secondary_packages.len()
    );
    for (kind, p) in &secondary_packages {
        assert!(
            *kind == 16 || (*kind == 20 && p[14] == 3),
            "a package of type {kind} ({}) on the secondary",
            if *kind == 20 { p[14] } else { 0 }
        );
    }
    assert_eq!(
        secondary_packages.iter().filter(|(k, _)| *k == 20).count(),
        1,
        "one version message"
    );
    let texts = robot_message_texts(&on_primary);
    assert!(
        texts
            .iter()
            .any(|t| t.contains("compile_error_name_not_found:movejj:")),
        "{texts:?}"
    );
    // The runtime error of the script's own movec line (found in the text sent).
    let movec = text
        .lines()
        .position(|l| l.trim_start().starts_with("movec("))
        .expect("a movec line")
        + 1;
    assert!(
        texts
            .iter()
            .any(|t| t.contains(&format!("script error in line {movec}")) && t.contains("movec")),
        "{texts:?}"
    );
}

/// Starts `text` on `c` and waits until it runs.
fn start_program(c: &VirtualController, text: &str) -> TcpStream {
    let mut s = TcpStream::connect(c.addrs().secondary).expect("connect");
    s.write_all(text.as_bytes()).expect("write");
    let deadline = Instant::now() + TIMEOUT;
    while !c.program_running() {
        assert!(Instant::now() < deadline, "the program did not start");
        std::thread::sleep(Duration::from_millis(5));
    }
    s
}

/// The RTDE watchdog is the one the program's own `rtde_set_watchdog` call sets: its
/// register, its rate and its action. The program stops within 1/min_frequency (plus the
/// controller's period and this machine's scheduling) after the last update of that
/// register, and an update of another register does not feed it.
#[test]
fn the_watchdog_is_the_one_the_program_sets() {
    let c = start("ur10e-nominal");
    let _s = start_program(
        &c,
        "def wd():\n  rtde_set_watchdog(\"input_int_register_31\", 20, \"stop\")\n  while True:\n    sync()\n  end\nend\n",
    );
    let mut client = RtdeClient::connect(c.addrs().rtde, TIMEOUT).expect("connect");
    let watched = client
        .setup_inputs(&["input_int_register_31".to_owned()])
        .expect("inputs");
    let other = client
        .setup_inputs(&["input_int_register_32".to_owned()])
        .expect("inputs");
    // Fed every 10 ms for half a second: it keeps running.
    let mut last = Instant::now();
    for i in 0..50 {
        client
            .send_inputs(&watched, &[Value::Int32(i)])
            .expect("heartbeat");
        last = Instant::now();
        std::thread::sleep(Duration::from_millis(10));
        assert!(c.program_running(), "stopped while fed");
    }
    // Then only the other register: the program stops 50 ms after the last heartbeat.
    while c.program_running() {
        let _ = client.send_inputs(&other, &[Value::Int32(1)]);
        assert!(
            last.elapsed() < Duration::from_secs(2),
            "the watchdog did not fire"
        );
        std::thread::sleep(Duration::from_millis(1));
    }
    let after = last.elapsed();
    assert!(after >= Duration::from_millis(50), "{after:?}");
    // 50 ms + one 2 ms period, and 40 ms for a busy test machine.
    assert!(after <= Duration::from_millis(92), "{after:?}");
    let reason = c.program_stop_reason().unwrap_or_default();
    assert!(
        reason.contains("RTDE watchdog: input_int_register_31 was not updated for more than 50 ms"),
        "{reason}"
    );
}

/// `rtde_set_watchdog`'s default action is "pause" (UR script manual): the program pauses.
#[test]
fn the_watchdog_pauses_by_default() {
    let c = start("ideal");
    let _s = start_program(
        &c,
        "def wd():\n  rtde_set_watchdog(\"input_double_register_30\", 10)\n  while True:\n    sync()\n  end\nend\n",
    );
    let deadline = Instant::now() + TIMEOUT;
    while !c.program_paused() {
        assert!(
            Instant::now() < deadline,
            "the watchdog did not pause the program"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    assert!(c.program_running());
    assert!(
        c.log()
            .iter()
            .any(|l| l.contains("input_double_register_30") && l.contains("paused")),
        "{:?}",
        c.log()
    );
}

/// The watchdog counts from the `rtde_set_watchdog` call, not from the program's start.
#[test]
fn the_watchdog_counts_from_its_call() {
    let c = start("ur10e-nominal");
    let _s = start_program(
        &c,
        "def wd():\n  i = 0\n  while i < 150:\n    i = i + 1\n    sync()\n  end\n  rtde_set_watchdog(\"input_int_register_33\", 20, \"stop\")\n  textmsg(\"watchdog set\")\n  while True:\n    sync()\n  end\nend\n",
    );
    let deadline = Instant::now() + TIMEOUT;
    while !c.log().iter().any(|l| l == "textmsg: watchdog set") {
        assert!(c.program_running(), "stopped before the watchdog was set");
        assert!(Instant::now() < deadline, "the watchdog was never set");
        std::thread::sleep(Duration::from_millis(1));
    }
    let set = Instant::now();
    while c.program_running() {
        assert!(set.elapsed() < TIMEOUT, "the watchdog did not fire");
        std::thread::sleep(Duration::from_millis(1));
    }
    // 50 ms after the call, less what it took to see the message.
    assert!(
        set.elapsed() >= Duration::from_millis(40),
        "{:?}",
        set.elapsed()
    );
}

/// The robot messages on the primary interface until `done` holds for them (bounded wait).
fn primary_messages_until(
    c: &VirtualController,
    send: &[u8],
    done: impl Fn(&[String]) -> bool,
) -> Vec<String> {
    let mut primary = TcpStream::connect(c.addrs().primary).expect("connect");
    primary
        .set_read_timeout(Some(Duration::from_millis(50)))
        .expect("timeout");
    let mut got = Vec::new();
    let mut chunk = [0u8; 8192];
    let deadline = Instant::now() + TIMEOUT;
    while primary_packages(&got).is_empty() {
        assert!(Instant::now() < deadline, "no version message");
        if let Ok(n) = primary.read(&mut chunk) {
            got.extend_from_slice(&chunk[..n]);
        }
    }
    let mut s = TcpStream::connect(c.addrs().secondary).expect("connect");
    s.write_all(send).expect("write");
    let deadline = Instant::now() + TIMEOUT;
    loop {
        let texts = robot_message_texts(&got);
        if done(&texts) || Instant::now() > deadline {
            return texts;
        }
        if let Ok(n) = primary.read(&mut chunk) {
            got.extend_from_slice(&chunk[..n]);
        }
    }
}

/// As on a real controller (URCL's `test_primary_client.cpp`, test_program_execution): a
/// key message PROGRAM_XXX_STARTED with the program's name, its `textmsg` as a text message,
/// then PROGRAM_XXX_STOPPED.
#[test]
fn a_program_says_it_started_its_textmsg_and_that_it_stopped() {
    let c = start("ideal");
    let texts = primary_messages_until(
        &c,
        b"def test_fun():\n  textmsg(\"still running\")\n  sleep(0.1)\n  sync()\nend\n",
        |t| t.iter().any(|m| m.starts_with("PROGRAM_XXX_STOPPED")),
    );
    let at = |what: &str| texts.iter().position(|m| m == what);
    let started = at("PROGRAM_XXX_STARTED: test_fun").expect("started");
    let text = at("still running").expect("textmsg");
    let stopped = at("PROGRAM_XXX_STOPPED: test_fun").expect("stopped");
    assert!(started < text && text < stopped, "{texts:?}");
}

/// URCL sends `stop program` on the line before its `def externalControl():`; python-urx
/// sends one-line programs such as `movel(p[...], a, v)`: both are taken as a real
/// controller takes them, and the one-line movel moves the robot.
#[test]
fn urcl_stop_program_and_urx_one_line_programs_are_taken() {
    let c = start("ideal");
    let texts = primary_messages_until(
        &c,
        b"stop program\ndef externalControl():\n\ttextmsg(\"ExternalControl: External control active\")\nend\n",
        |t| t.iter().any(|m| m.starts_with("PROGRAM_XXX_STOPPED")),
    );
    assert!(
        texts
            .iter()
            .any(|m| m == "ExternalControl: External control active"),
        "{texts:?}"
    );
    let before = c.latest_sample().expect("sample").base_from_flange;
    let t = before.translation.vector / 1000.0;
    let r = before.rotation.scaled_axis();
    let line = format!(
        "movel(p[{}, {}, {}, {}, {}, {}], a=0.5, v=0.05)\n",
        t.x + 0.005,
        t.y,
        t.z,
        r.x,
        r.y,
        r.z
    );
    let texts = primary_messages_until(&c, line.as_bytes(), |t| {
        t.iter().any(|m| m.starts_with("PROGRAM_XXX_STOPPED"))
    });
    assert!(
        texts
            .iter()
            .any(|m| m == "PROGRAM_XXX_STOPPED: line_program"),
        "{texts:?}"
    );
    let after = c.latest_sample().expect("sample").base_from_flange;
    let moved = after.translation.vector - before.translation.vector;
    assert!(
        (moved.x - 5.0).abs() < 0.05 && moved.yz().norm() < 0.05,
        "{moved:?}"
    );
}

/// A `sec` program runs beside the main program, which goes on.
#[test]
fn a_secondary_program_runs_beside_the_main_program() {
    let c = start("ideal");
    let _s = start_program(
        &c,
        "def main_prog():\n  while True:\n    sync()\n  end\nend\n",
    );
    let texts = primary_messages_until(&c, b"sec setup():\n  textmsg(\"beside\")\nend\n", |t| {
        t.iter().any(|m| m == "beside")
    });
    assert!(texts.iter().any(|m| m == "beside"), "{texts:?}");
    assert!(c.program_running(), "{:?}", c.program_stop_reason());
}

/// A watchdog frequency of 1e-20 Hz (a period no clock holds) and a 0.9 MB script do not stop
/// the controller: it goes on ticking (the script is compiled outside its real-time loop's
/// lock) and refuses the script with URControl's words.
#[test]
fn hostile_scripts_do_not_stop_the_controller() {
    let c = start("ur10e-nominal");
    let _s = start_program(
        &c,
        "def w():\n  rtde_set_watchdog(\"input_int_register_0\", 1e-20, \"PAUSE\")\n  while True:\n    sync()\n  end\nend\n",
    );
    let mut big = String::from("def big():\n");
    while big.len() < 900_000 {
        big.push_str("  x = 1 + 2 * 3 - 4 / 5 + 6 * 7 - 8 / 9\n");
    }
    big.push_str("  y = undefined_name\nend\n");
    let deadline = Instant::now() + TIMEOUT;
    let t0 = loop {
        if let Some(s) = c.latest_sample() {
            break s.time_s;
        }
        assert!(Instant::now() < deadline, "no sample");
        std::thread::sleep(Duration::from_millis(5));
    };
    let texts = send_script(&c, &big);
    assert!(
        texts
            .iter()
            .any(|t| t.contains("compile_error_name_not_found:undefined_name:")),
        "{texts:?}"
    );
    let t1 = c.latest_sample().expect("sample").time_s;
    assert!(t1 > t0, "the controller stopped ticking");
    assert!(c.program_running(), "{:?}", c.program_stop_reason());
}
