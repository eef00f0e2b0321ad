//! Limits of the virtual controller's protocols: no connection, recipe or option can stop it
//! from serving its other clients.

use std::io::{BufRead, BufReader, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};

use tcfcal::ur::dashboard::DashboardClient;
use tcfcal::ur::rtde::client::RtdeClient;
use tcfcal::virtual_controller::{ControllerOptions, VirtualController};

const TIMEOUT: Duration = Duration::from_secs(5);

/// 400 connections that never send a byte: the interface holds at most its bound, and a
/// client that comes later is still served (an idle one makes room), as are the other
/// interfaces.
#[test]
fn four_hundred_idle_connections_lock_nobody_out() {
    let c =
        VirtualController::start(&ControllerOptions::for_tests("ur10e-nominal", 1)).expect("start");
    let idle: Vec<TcpStream> = (0..400)
        .filter_map(|_| TcpStream::connect(c.addrs().dashboard).ok())
        .collect();
    assert!(idle.len() >= 100, "only {} connections made", idle.len());
    // Idle for longer than the eviction age: room for whoever comes next.
    std::thread::sleep(Duration::from_millis(2500));
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut d = loop {
        match DashboardClient::connect(c.addrs().dashboard, TIMEOUT) {
            Ok(d) => break d,
            Err(e) => assert!(Instant::now() < deadline, "locked out: {e}"),
        }
    };
    assert_eq!(
        d.robot_mode().expect("mode"),
        tcfcal::ur::dashboard::RobotMode::Running
    );
    assert!(
        c.connections_of_dashboard() <= 32,
        "{} dashboard connections held",
        c.connections_of_dashboard()
    );
    let mut rtde = RtdeClient::connect(c.addrs().rtde, TIMEOUT).expect("RTDE still served");
    rtde.setup_outputs(500.0, &["timestamp".to_owned()])
        .expect("setup");
    rtde.start().expect("start");
    rtde.receive().expect("data");
    drop(idle);
}

/// An output recipe of 2000 fields (its data package ~96 KB, over RTDE's 65,535-byte
/// package; its names over the 2048 bytes RTDE allows) is refused at setup, not accepted and
/// then never delivered; the connection and the others go on.
#[test]
fn an_output_recipe_over_rtdes_limits_is_refused() {
    let c =
        VirtualController::start(&ControllerOptions::for_tests("ur10e-nominal", 1)).expect("start");
    let mut client = RtdeClient::connect(c.addrs().rtde, TIMEOUT).expect("connect");
    let names: Vec<String> = (0..2000).map(|_| "actual_TCP_pose".to_owned()).collect();
    let err = client.setup_outputs(500.0, &names).expect_err("refused");
    assert!(err.to_string().contains("refused"), "{err}");
    let mut other = RtdeClient::connect(c.addrs().rtde, TIMEOUT).expect("connect");
    other
        .setup_outputs(500.0, &["timestamp".to_owned(), "actual_q".to_owned()])
        .expect("a recipe within the limits");
    other.start().expect("start");
    other.receive().expect("data");
}

/// A speed factor of 1e-320 once said "running" and sent nothing: out of range now, with
/// what the range is.
#[test]
fn a_speed_factor_out_of_range_is_refused() {
    for f in [1e-320, 0.0, -1.0, 1e9, f64::NAN] {
        let mut o = ControllerOptions::for_tests("ur10e-nominal", 1);
        o.speed_factor = f;
        let err = VirtualController::start(&o).err().expect("refused");
        assert!(
            err.to_string().contains("speed factor must be"),
            "{f}: {err}"
        );
    }
}

/// The real-time interface (30003) takes a program, as ur_rtde sends its control script
/// there.
#[test]
fn the_real_time_interface_takes_programs() {
    let c =
        VirtualController::start(&ControllerOptions::for_tests("ur10e-nominal", 1)).expect("start");
    let mut s = TcpStream::connect(c.addrs().realtime).expect("30003");
    s.write_all(b"def on_30003():\n  while True:\n    sync()\n  end\nend\n")
        .expect("write");
    let deadline = Instant::now() + TIMEOUT;
    while !c.program_running() {
        assert!(Instant::now() < deadline, "{:?}", c.log());
        std::thread::sleep(Duration::from_millis(20));
    }
    // And the dashboard sees it.
    let mut d = TcpStream::connect(c.addrs().dashboard).expect("dashboard");
    d.set_read_timeout(Some(TIMEOUT)).expect("timeout");
    let mut r = BufReader::new(d.try_clone().expect("clone"));
    let mut line = String::new();
    r.read_line(&mut line).expect("greeting");
    d.write_all(b"programState\n").expect("write");
    line.clear();
    r.read_line(&mut line).expect("reply");
    assert_eq!(line.trim_end(), "PLAYING on_30003");
}

/// The fields of UR's table that clients' stock recipes ask for (URCL's default output recipe
/// has eight `tool_*` fields; UR's record.py configuration `joint_position_deviation_ratio` and
/// more) set up with UR's types and stream.
#[test]
fn clients_stock_recipes_set_up() {
    use tcfcal::ur::rtde::codec::DataType;
    let c =
        VirtualController::start(&ControllerOptions::for_tests("ur10e-nominal", 1)).expect("start");
    let mut client = RtdeClient::connect(c.addrs().rtde, TIMEOUT).expect("connect");
    let names: Vec<String> = [
        "timestamp",
        "tool_mode",
        "tool_analog_input_types",
        "tool_analog_input0",
        "tool_analog_input1",
        "tool_output_voltage",
        "tool_output_current",
        "tool_temperature",
        "tool_output_mode",
        "joint_position_deviation_ratio",
        "collision_detection_ratio",
        "actual_current_as_torque",
        "target_TCP_acceleration",
        "control_step",
        "output_bit_registers0_to_31",
    ]
    .map(String::from)
    .to_vec();
    let recipe = client
        .setup_outputs(125.0, &names)
        .expect("all found")
        .clone();
    let ty = |n: &str| {
        recipe
            .fields
            .iter()
            .find(|f| f.name == n)
            .map(|f| f.data_type)
    };
    // UR's RTDE guide's types.
    assert_eq!(ty("tool_output_voltage"), Some(DataType::Int32));
    assert_eq!(ty("tool_output_mode"), Some(DataType::Uint8));
    assert_eq!(ty("control_step"), Some(DataType::Uint64));
    assert_eq!(ty("output_bit_registers0_to_31"), Some(DataType::Uint32));
    client.start().expect("start");
    client.receive().expect("a data package of that recipe");
}
