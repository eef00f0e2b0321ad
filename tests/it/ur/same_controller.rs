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
        Err(UrError::NotOneController { why }) => {
            assert!(why.contains(&format!("port {} says 5.11.1", a[1])), "{why}");
        }
        other => panic!("mixed ports were taken: {other:?}"),
    }
    // The secondary of the other controller: no script may go there.
    match UrLink::connect("127.0.0.1", &options([a[0], a[1], b[2], a[3]])) {
        Err(UrError::NotOneController { why }) => {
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
