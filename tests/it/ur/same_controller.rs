//! Every port answers for one controller before anything moves: two virtual controllers of
//! different software (a UR10e on 5.11.1, a CB3 UR10 on 3.15.7) on free loopback ports, and
//! `calibrate --robot` given RTDE, primary and secondary of one and the dashboard (or the
//! primary) of the other: refused with the port that disagrees, and neither controller ran
//! a program. With all four ports of one controller the identity is shown before the first
//! motion.

use std::process::{Command, Stdio};

use tcfcal::ur::{UrError, UrLink, UrOptions};
use tcfcal::virtual_controller::{Addrs, ControllerOptions, VirtualController};

fn start(scenario: &str) -> VirtualController {
    VirtualController::start(&ControllerOptions::for_tests(scenario, 1)).expect("starts")
}

/// `calibrate --robot` with these ports; its exit status and what it said.
fn calibrate(ports: [u16; 4]) -> (Option<i32>, String) {
    let dir = std::env::temp_dir().join(format!(
        "tcfcal-same-controller-{}-{}",
        std::process::id(),
        ports[0]
    ));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("s.json"), crate::bad_input::STATIONS_MM).unwrap();
    let [rtde, dashboard, secondary, primary] = ports.map(|p| p.to_string());
    let out = crate::isolated_data_folder(&mut Command::new(env!("CARGO_BIN_EXE_tcfcal")))
        .args(["calibrate", "--robot", "127.0.0.1", "--yes", "--no-history"])
        .args(["--rtde-port", &rtde, "--dashboard-port", &dashboard])
        .args(["--secondary-port", &secondary, "--primary-port", &primary])
        .args(["--stations", "s.json", "--taught-tcf", "0,0,150,0,0,0"])
        .current_dir(&dir)
        .stdin(Stdio::null())
        .output()
        .unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn ports(a: &Addrs) -> [u16; 4] {
    [
        a.rtde.port(),
        a.dashboard.port(),
        a.secondary.port(),
        a.primary.port(),
    ]
}

fn ran_a_program(controller: &VirtualController) -> bool {
    controller.log().iter().any(|l| l.contains("started"))
}

#[test]
fn a_dashboard_or_primary_of_another_controller_is_refused_before_anything_moves() {
    let e_series = start("ur10e-nominal");
    let cb3 = start("ur10-cb3");
    let (a, b) = (ports(&e_series.addrs()), ports(&cb3.addrs()));
    let before = e_series.latest_sample().map(|s| s.base_from_flange);

    // RTDE, primary and secondary of the UR10e, the dashboard of the CB3.
    let (code, said) = calibrate([a[0], b[1], a[2], a[3]]);
    assert_eq!(code, Some(2), "{said}");
    assert!(
        said.contains(&format!(
            "the dashboard (--dashboard-port) at port {} says 3.15.7",
            b[1]
        )),
        "{said}"
    );
    assert!(said.contains("software 5.11.1"), "{said}");
    assert_eq!(said.trim_end().lines().count(), 1, "{said}");

    // The primary interface of the CB3.
    let (code, said) = calibrate([a[0], a[1], a[2], b[3]]);
    assert_eq!(code, Some(2), "{said}");
    assert!(
        said.contains(&format!(
            "the primary interface (--primary-port) at port {} says 3.15.7",
            b[3]
        )),
        "{said}"
    );

    assert!(!ran_a_program(&e_series), "{:?}", e_series.log());
    assert!(!ran_a_program(&cb3), "{:?}", cb3.log());
    let after = e_series.latest_sample().map(|s| s.base_from_flange);
    let moved = match (before, after) {
        (Some(b), Some(a)) => (a.translation.vector - b.translation.vector).norm(),
        _ => 0.0,
    };
    assert!(moved < 1e-6, "the UR10e moved {moved} mm");
}

#[test]
fn the_link_refuses_mixed_ports_and_names_one_controller_when_they_agree() {
    let e_series = start("ur10e-nominal");
    let cb3 = start("ur10-cb3");
    let (a, b) = (ports(&e_series.addrs()), ports(&cb3.addrs()));
    let options = |p: [u16; 4]| {
        let mut o = UrOptions::with_ports(p[0], p[1], p[2], p[3]);
        o.timeout = std::time::Duration::from_secs(3);
        o.script_start_timeout = std::time::Duration::from_secs(10);
        o
    };
    match UrLink::connect("127.0.0.1", &options([b[0], a[1], b[2], b[3]])) {
        Err(UrError::WrongPorts { why }) => {
            assert!(why.contains(&format!("port {} says 5.11.1", a[1])), "{why}");
        }
        other => panic!("mixed ports were taken: {other:?}"),
    }
    // The secondary of the other controller: no script may go there.
    match UrLink::connect("127.0.0.1", &options([a[0], a[1], b[2], a[3]])) {
        Err(UrError::WrongPorts { why }) => {
            assert!(
                why.contains("the secondary interface (--secondary-port)"),
                "{why}"
            );
        }
        other => panic!("mixed ports were taken: {other:?}"),
    }
    assert!(!ran_a_program(&cb3), "{:?}", cb3.log());
    let link = UrLink::connect("127.0.0.1", &options(a)).expect("one controller's ports");
    let identity = link.identity();
    assert_eq!(identity.version.to_string(), "5.11.1");
    assert_eq!(identity.agreeing.len(), 4, "{identity}");
    assert!(
        identity
            .serial
            .as_deref()
            .is_some_and(|s| s.starts_with("20")),
        "the dashboard of 5.11 tells the serial number: {identity}"
    );
    assert!(identity.model.is_some(), "{identity}");
}

/// The reader takes the version and the robot type from packages laid out as UR documents
/// them (built here by hand from the layouts in `crates/ur/src/secondary.rs`'s sources, not by the
/// virtual controller's encoder): a version message of 5.24.0 and a robot state whose
/// configuration data says robot type 2 (URCL's `RobotType::UR10`).
#[test]
fn the_version_message_and_the_robot_type_are_read_as_laid_out() {
    use std::io::Write;
    use tcfcal::ur::secondary::MessageReader;
    fn framed(kind: u8, body: &[u8]) -> Vec<u8> {
        let mut out = ((body.len() + 5) as i32).to_be_bytes().to_vec();
        out.push(kind);
        out.extend_from_slice(body);
        out
    }
    let mut version = Vec::new();
    version.extend_from_slice(&0u64.to_be_bytes()); // timestamp
    version.push(0xfe); // source: the controller
    version.push(3); // robot message type: version
    version.push(9);
    version.extend_from_slice(b"URControl");
    version.extend_from_slice(&[5, 24]);
    version.extend_from_slice(&0i32.to_be_bytes()); // svn revision (bugfix)
    version.extend_from_slice(&0i32.to_be_bytes()); // build
    version.extend_from_slice(b"04-10-2025, 00:25:33");
    let mut configuration = vec![0u8; 53 * 8]; // limits, defaults, DH parameters
    for v in [4i32, 6, 2, 3] {
        // masterboard version, controller box type, robot type, robot sub type
        configuration.extend_from_slice(&v.to_be_bytes());
    }
    let mut state = framed(0, &[0u8; 42]); // robot mode data, skipped by its size
    state.extend(framed(6, &configuration));
    let mut bytes = framed(20, &version);
    bytes.extend(framed(16, &state));

    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let mut server = std::net::TcpStream::connect(listener.local_addr().unwrap()).unwrap();
    let (client, _) = listener.accept().unwrap();
    server.write_all(&bytes).unwrap();
    let mut reader = MessageReader::new(client);
    reader.wait_for_identity(
        std::time::Instant::now() + crate::hang_guard(std::time::Duration::from_secs(1)),
    );
    assert_eq!(reader.version(), Some((5, 24, 0, 0)));
    assert_eq!(reader.robot_model(), Some("UR10"));
}
