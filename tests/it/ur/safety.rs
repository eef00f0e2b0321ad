//! The bridge against every safety state the virtual controller can reach: each reads as
//! itself (not as "protective stop"), refuses motions with what the technician must do, and
//! the ones that stop the program end the link with their cause; power on and brake release
//! take their time; local control refuses what it refuses.

use crate::NOW;
use std::thread;
use std::time::{Duration, Instant};

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use tcfcal::robot::{LinkError, Motion, RobotLink, SafetyStatus, Sample};
use tcfcal::ur::dashboard::{DashboardClient, DashboardError, RobotMode};
use tcfcal::ur::{UrLink, UrOptions};
use tcfcal::virtual_controller::{ControllerOptions, SafetyEvent, VirtualController};

const TIMEOUT: Duration = Duration::from_secs(5);

fn connect(seed: u64) -> (VirtualController, UrLink) {
    let c = VirtualController::start(&ControllerOptions::for_tests("ur10e-nominal", seed))
        .expect("start");
    let a = c.addrs();
    let mut o = UrOptions::with_ports(
        a.rtde.port(),
        a.dashboard.port(),
        a.secondary.port(),
        a.primary.port(),
    );
    o.timeout = Duration::from_secs(3);
    o.script_start_timeout = Duration::from_secs(10);
    o.script.watchdog_min_hz = 2.0;
    let link = UrLink::connect("127.0.0.1", &o).expect("connect");
    (c, link)
}

fn step() -> Motion {
    Motion::Linear {
        to: Isometry3::from_parts(
            Translation3::new(500.0, -195.0, 340.0),
            UnitQuaternion::from_scaled_axis(Vector3::new(std::f64::consts::PI, 0.0, 0.0)),
        ),
        pivot_in_flange: Vector3::zeros(),
        speed_mm_s: 50.0,
        accel_mm_s2: 1000.0,
    }
}

/// Polls until a sample satisfies `done`; the link's error if it is lost first.
fn poll_until(link: &mut UrLink, done: impl Fn(&Sample) -> bool) -> Result<Sample, LinkError> {
    let deadline = Instant::now() + TIMEOUT;
    loop {
        let mut batch = Vec::new();
        link.poll(&mut batch)?;
        if let Some(s) = batch.iter().rev().find(|s| done(s)) {
            return Ok(*s);
        }
        assert!(Instant::now() < deadline, "the state never came");
        thread::sleep(Duration::from_millis(5));
    }
}

/// Stops that pause the program: the link reads each as itself, refuses motions with the
/// remedy, and the dashboard names it as UR does.
#[test]
fn safeguard_and_protective_stops_read_as_themselves_and_refuse_motions() {
    for (seed, event, status, dashboard_name, clear) in [
        (
            41,
            SafetyEvent::SafeguardStop,
            SafetyStatus::SafeguardStop,
            "SAFEGUARD_STOP",
            Some(SafetyEvent::SafeguardReset),
        ),
        (
            42,
            SafetyEvent::ProtectiveStop,
            SafetyStatus::ProtectiveStop,
            "PROTECTIVE_STOP",
            None,
        ),
    ] {
        let (c, mut link) = connect(seed);
        c.safety_event(event);
        let s = poll_until(&mut link, |s| s.safety != SafetyStatus::Normal).expect("poll");
        assert_eq!(s.safety, status);
        let err = link.send(step()).expect_err("refused");
        let text = err.to_string();
        assert!(text.contains(&status.to_string()), "{text}");
        assert!(text.contains(status.remedy()), "{text}");
        let mut d = DashboardClient::connect(c.addrs().dashboard, TIMEOUT).expect("dashboard");
        let reply = d.send_raw("safetystatus").expect("reply");
        assert_eq!(reply, format!("Safetystatus: {dashboard_name}"));
        assert!(c.program_paused(), "the program pauses");
        if let Some(clear) = clear {
            c.safety_event(clear);
            let s = poll_until(&mut link, |s| s.safety == SafetyStatus::Normal).expect("poll");
            assert_eq!(s.safety, SafetyStatus::Normal);
            // The paused script is stopped and sent again by the next run, as after a
            // protective stop.
            let id = link.send(step()).expect("the next run");
            poll_until(&mut link, |s| s.motion.is_over(id)).expect("the step runs");
        }
    }
}

/// An emergency stop, a violation and a safety fault stop the program and cut the power:
/// the link ends, naming the state and what to do, not a watchdog or runtime error.
#[test]
fn emergency_stops_violations_and_faults_end_the_link_with_their_cause() {
    for (seed, event, status) in [
        (43, SafetyEvent::EmergencyStop, SafetyStatus::EmergencyStop),
        (
            44,
            SafetyEvent::SystemEmergencyStop,
            SafetyStatus::SystemEmergencyStop,
        ),
        (45, SafetyEvent::Violation, SafetyStatus::Violation),
        (46, SafetyEvent::Fault, SafetyStatus::Fault),
    ] {
        let (c, mut link) = connect(seed);
        c.safety_event(event);
        let err = poll_until(&mut link, |_| false).expect_err("the link ends");
        let text = err.to_string();
        assert!(text.contains(&format!("({status})")), "{text}");
        assert!(text.contains(status.remedy()), "{text}");
        let mut d = DashboardClient::connect(c.addrs().dashboard, TIMEOUT).expect("dashboard");
        assert_eq!(d.robot_mode().expect("mode"), RobotMode::PowerOff);
        // Powering on is refused while the stop holds.
        match d.power_on() {
            Err(DashboardError::Refused { reply, .. }) => {
                assert!(reply.starts_with("Failed to execute: power on"), "{reply}")
            }
            other => panic!("power on during {status}: {other:?}"),
        }
    }
}

/// Reduced mode is no stop: motions run (the pendant shows it; the link reads it).
#[test]
fn reduced_mode_reads_as_reduced_and_motions_run() {
    let (c, mut link) = connect(47);
    c.safety_event(SafetyEvent::Reduced(true));
    poll_until(&mut link, |s| s.safety == SafetyStatus::Reduced).expect("poll");
    let id = link.send(step()).expect("accepted in reduced mode");
    let s = poll_until(&mut link, |s| s.motion.is_over(id)).expect("runs");
    assert_eq!(s.safety, SafetyStatus::Reduced);
}

/// Power on and brake release take their time, as on the arm: POWER_ON, then IDLE, then
/// RUNNING after the brakes opened.
#[test]
fn power_on_and_brake_release_take_their_time() {
    let c = VirtualController::start(&ControllerOptions::for_tests("ur10e-nominal", 48))
        .expect("start");
    let mut d = DashboardClient::connect(c.addrs().dashboard, TIMEOUT).expect("dashboard");
    d.power_off().expect("power off");
    d.power_on().expect("power on");
    let t0 = Instant::now();
    let wait_for = |d: &mut DashboardClient, mode: RobotMode| {
        let deadline = Instant::now() + Duration::from_secs(10);
        while d.robot_mode().expect("mode") != mode {
            assert!(Instant::now() < deadline, "never {mode}");
            thread::sleep(Duration::from_millis(20));
        }
    };
    assert_eq!(d.robot_mode().expect("mode"), RobotMode::PowerOn);
    wait_for(&mut d, RobotMode::Idle);
    // 2 s to power on and 1.5 s for the brakes, of controller time (a loaded machine's cell
    // may lag the wall clock, never lead it).
    assert!(
        t0.elapsed() >= Duration::from_millis(1950),
        "{:?}",
        t0.elapsed()
    );
    d.brake_release().expect("brake release");
    let t1 = Instant::now();
    assert_eq!(d.robot_mode().expect("mode"), RobotMode::Idle);
    wait_for(&mut d, RobotMode::Running);
    assert!(
        t1.elapsed() >= Duration::from_millis(1450),
        "{:?}",
        t1.elapsed()
    );
}

/// In local control (the pendant's switch) the dashboard says so and refuses what moves or
/// powers the arm, and tcfcal's connect names it.
#[test]
fn local_control_refuses_remote_commands_and_the_link_says_so() {
    let c = VirtualController::start(&ControllerOptions::for_tests("ur10e-nominal", 49))
        .expect("start");
    c.safety_event(SafetyEvent::RemoteControl(false));
    let mut d = DashboardClient::connect(c.addrs().dashboard, TIMEOUT).expect("dashboard");
    assert!(!d.is_in_remote_control().expect("remote"));
    match d.power_off() {
        Err(DashboardError::Refused { reply, .. }) => {
            assert!(reply.contains("local control"), "{reply}")
        }
        other => panic!("power off in local control: {other:?}"),
    }
    let a = c.addrs();
    let o = UrOptions::with_ports(
        a.rtde.port(),
        a.dashboard.port(),
        a.secondary.port(),
        a.primary.port(),
    );
    let Err(err) = UrLink::connect("127.0.0.1", &o) else {
        panic!("refused")
    };
    assert!(err.to_string().contains("not in remote control"), "{err}");
}

/// The trainer's fault panel in the app puts the virtual cell's safety system in any state:
/// the model hands it to the worker with the other faults, and the cell then holds the robot
/// (motions refused with the state's remedy) until it is normal again; reduced mode moves.
#[test]
fn the_trainers_fault_panel_reaches_every_safety_state_of_the_virtual_cell() {
    use tcfcal::app::{Command, Effect, Intent, Model};
    let mut model = Model::new();
    let effects = model.on_intent(Intent::SetSafety(SafetyStatus::SafeguardStop), NOW);
    match effects.as_slice() {
        [Effect::Worker(Command::SetFaults(f))] => {
            assert_eq!(f.safety, SafetyStatus::SafeguardStop)
        }
        other => panic!("{other:?}"),
    }
    for status in SafetyStatus::ALL {
        let mut cell = tcfcal::sim::SimLink::from_scenario("ur10e-nominal", 1).expect("cell");
        cell.set_safety(status);
        let mut samples = Vec::new();
        cell.poll(&mut samples).expect("poll");
        assert_eq!(samples.last().expect("sample").safety, status);
        match cell.send(step()) {
            Ok(_) => assert!(status.allows_motion(), "{status} moved"),
            Err(e) => {
                assert!(!status.allows_motion(), "{status}: {e}");
                assert!(e.to_string().contains(status.remedy()), "{e}");
            }
        }
        cell.set_safety(SafetyStatus::Normal);
        cell.send(step()).expect("normal again: motions run");
    }
}
