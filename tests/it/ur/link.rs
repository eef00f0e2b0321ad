//! End to end over loopback: `UrLink` against an in-process virtual controller, compared with
//! `SimLink` driven directly at the same scenario and seed; stop, link loss and faults.

use std::f64::consts::FRAC_PI_2;
use std::thread;
use std::time::{Duration, Instant};

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use tcfcal::robot::{
    CircleMotion, Direction, LinkError, LinkState, Motion, MotionId, MotionOutcome, RobotLink,
    SafetyStatus, Sample,
};
use tcfcal::sim::{Scenario, SimLink};
use tcfcal::ur::dashboard::{DashboardClient, DashboardError};
use tcfcal::ur::link::RobotMessages;
use tcfcal::ur::{UrLink, UrOptions};
use tcfcal::virtual_controller::{ControllerOptions, Fault, VirtualController};

const SCENARIO: &str = "ur10e-nominal";

/// A controller on free loopback ports and a link to it.
fn connect(seed: u64) -> (VirtualController, UrLink) {
    let controller =
        VirtualController::start(&ControllerOptions::for_tests(SCENARIO, seed)).expect("start");
    let link = UrLink::connect("127.0.0.1", &options(&controller)).expect("connect");
    (controller, link)
}

fn options(controller: &VirtualController) -> UrOptions {
    let a = controller.addrs();
    let mut o = UrOptions::with_ports(
        a.rtde.port(),
        a.dashboard.port(),
        a.secondary.port(),
        a.primary.port(),
    );
    // Generous for a loaded 2-core CI machine, where the link's thread may not run for a
    // while: a 500 ms watchdog instead of 100 ms.
    o.timeout = Duration::from_secs(3);
    o.script_start_timeout = Duration::from_secs(10);
    o.script.watchdog_min_hz = 2.0;
    o
}

fn down() -> UnitQuaternion<f64> {
    UnitQuaternion::from_scaled_axis(Vector3::new(std::f64::consts::PI, 0.0, 0.0))
}

fn pose(x: f64, y: f64, z: f64) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::new(x, y, z), down())
}

fn linear(to: Isometry3<f64>, speed: f64) -> Motion {
    Motion::Linear {
        to,
        pivot_in_flange: Vector3::zeros(),
        speed_mm_s: speed,
        accel_mm_s2: 1000.0,
    }
}

/// The test's motions: down to the beam plane beside the sensor origin, one circle around it.
fn motions() -> Vec<Motion> {
    let circle = CircleMotion {
        centre: Point3::new(500.0, -200.0, 325.0),
        normal: Vector3::z_axis(),
        zero_direction: Vector3::x_axis(),
        radius_mm: 5.0,
        start_angle_rad: -FRAC_PI_2,
        turns: 1.0,
        direction: Direction::Ccw,
        speed_mm_s: 25.0,
        accel_mm_s2: 500.0,
        pivot_in_flange: Vector3::zeros(),
    };
    vec![
        linear(pose(500.0, -205.0, 325.0), 100.0),
        Motion::Circle(circle),
    ]
}

/// Polls until `id` is over or the deadline passes; returns every sample seen.
fn run_until_over(link: &mut dyn RobotLink, id: MotionId, wall: Duration) -> Vec<Sample> {
    let deadline = Instant::now() + wall;
    let mut all = Vec::new();
    loop {
        let mut batch = Vec::new();
        link.poll(&mut batch).expect("poll");
        let done = batch.iter().any(|s| s.motion.is_over(id));
        all.extend(batch);
        if done {
            return all;
        }
        assert!(
            Instant::now() < deadline,
            "motion {id:?} not over in {wall:?}"
        );
        thread::sleep(Duration::from_millis(5));
    }
}

/// Input edges: (bit, time, flange position) per change of an input bit.
fn edges(samples: &[Sample]) -> Vec<(u8, f64, Vector3<f64>)> {
    let mut out = Vec::new();
    for w in samples.windows(2) {
        for bit in 0..2u8 {
            if w[0].inputs.is_high(bit) != w[1].inputs.is_high(bit) {
                out.push((bit, w[1].time_s, w[1].base_from_flange.translation.vector));
            }
        }
    }
    out
}

fn drive(link: &mut dyn RobotLink) -> Vec<Sample> {
    let mut ids = Vec::new();
    for m in motions() {
        ids.push(link.send(m).expect("send"));
    }
    let last = *ids.last().expect("motions");
    let samples = run_until_over(link, last, Duration::from_secs(20));
    let final_sample = samples.last().expect("samples");
    for id in ids {
        assert_eq!(final_sample.motion.outcome(id), MotionOutcome::Completed);
    }
    samples
}

#[test]
fn urlink_gives_the_samples_simlink_gives() {
    let (_controller, link) = connect(11);
    compare_with_simlink(link, 11);
}

#[test]
fn a_controller_running_faster_than_the_wall_clock_gives_the_same_samples() {
    let mut options = ControllerOptions::for_tests(SCENARIO, 16);
    options.speed_factor = 8.0;
    let controller = VirtualController::start(&options).expect("start");
    let link = UrLink::connect("127.0.0.1", &self::options(&controller)).expect("connect");
    compare_with_simlink(link, 16);
}

fn compare_with_simlink(mut link: UrLink, seed: u64) {
    let over_ur = drive(&mut link);

    let scenario = Scenario::load(SCENARIO).expect("scenario");
    let mut sim = SimLink::new(&scenario, seed).expect("sim");
    let direct = drive(&mut sim);

    // Poses in mm, the flange pointing down as the scenario starts it.
    let first = over_ur[0];
    assert!(
        (first.base_from_flange.translation.vector - Vector3::new(500.0, -200.0, 350.0)).norm()
            < 1.0,
        "first pose {:?}",
        first.base_from_flange.translation
    );
    assert!(first.base_from_flange.rotation.angle_to(&down()) < 1e-6);
    // 500 Hz, every package.
    let dt = over_ur[1].time_s - over_ur[0].time_s;
    assert!((dt - 0.002).abs() < 1e-9, "period {dt}");

    let end_ur = over_ur
        .last()
        .expect("samples")
        .base_from_flange
        .translation
        .vector;
    let end_sim = direct
        .last()
        .expect("samples")
        .base_from_flange
        .translation
        .vector;
    assert!(
        (end_ur - end_sim).norm() < 0.1,
        "end {end_ur:?} vs {end_sim:?}"
    );

    let (e_ur, e_sim) = (edges(&over_ur), edges(&direct));
    assert_eq!(
        e_ur.iter().map(|e| e.0).collect::<Vec<_>>(),
        e_sim.iter().map(|e| e.0).collect::<Vec<_>>(),
        "the same beams switch in the same order"
    );
    assert!(e_ur.len() >= 4, "both beams are cut: {} edges", e_ur.len());
    for (a, b) in e_ur.iter().zip(&e_sim) {
        // Motions start at another sample phase over the bridge, so an edge may fall one
        // sample earlier or later: 2 ms is 0.2 mm on the descent at 100 mm/s and 0.05 mm on
        // the circle at 25 mm/s; plus noise.
        let on_circle = (a.2.z - 325.0).abs() < 0.2;
        let tolerance = if on_circle { 0.12 } else { 0.3 };
        assert!(
            (a.2 - b.2).norm() < tolerance,
            "edge at {:?} vs {:?}",
            a.2,
            b.2
        );
    }
    assert_eq!(link.link_state(), LinkState::Connected);
}

#[test]
fn stop_aborts_the_motion_and_the_queue() {
    let (_controller, mut link) = connect(3);
    let long = link
        .send(linear(pose(500.0, -100.0, 350.0), 50.0))
        .expect("send");
    let queued = link
        .send(linear(pose(500.0, -200.0, 350.0), 50.0))
        .expect("send");
    // Let it move for a while, then stop.
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut seen = Vec::new();
    while !seen
        .iter()
        .any(|s: &Sample| s.motion.executing == Some(long) && s.time_s > 0.0)
    {
        link.poll(&mut seen).expect("poll");
        assert!(Instant::now() < deadline, "motion never started");
        thread::sleep(Duration::from_millis(5));
    }
    thread::sleep(Duration::from_millis(300));
    link.stop().expect("stop");
    let samples = run_until_over(&mut link, queued, Duration::from_secs(10));
    let last = samples.last().expect("samples");
    assert_eq!(last.motion.outcome(long), MotionOutcome::Aborted);
    assert_eq!(last.motion.outcome(queued), MotionOutcome::Aborted);
    let y = last.base_from_flange.translation.y;
    assert!(y > -199.0 && y < -110.0, "stopped part-way, y = {y}");
    // At rest afterwards, and new motions work.
    let back = link
        .send(linear(pose(500.0, -200.0, 350.0), 100.0))
        .expect("send after stop");
    let samples = run_until_over(&mut link, back, Duration::from_secs(10));
    let last = samples.last().expect("samples");
    assert_eq!(last.motion.outcome(back), MotionOutcome::Completed);
    assert!((last.base_from_flange.translation.y + 200.0).abs() < 0.1);
}

/// Polls until the link is lost; returns the reason and how many samples came before.
fn wait_lost(link: &mut UrLink, wall: Duration) -> (String, usize) {
    let deadline = Instant::now() + wall;
    let mut kept = 0;
    loop {
        let mut batch = Vec::new();
        match link.poll(&mut batch) {
            Ok(()) => kept += batch.len(),
            Err(LinkError::Lost { reason }) => {
                assert_eq!(
                    link.link_state(),
                    LinkState::Lost {
                        reason: reason.clone()
                    }
                );
                return (reason, kept);
            }
            Err(e) => panic!("unexpected {e}"),
        }
        assert!(Instant::now() < deadline, "link not lost within {wall:?}");
        thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn a_controller_that_dies_is_a_lost_link() {
    let (controller, mut link) = connect(4);
    thread::sleep(Duration::from_millis(200));
    controller.inject(Fault::Die);
    let (reason, kept) = wait_lost(&mut link, Duration::from_secs(10));
    assert!(reason.contains("closed the RTDE connection"), "{reason}");
    assert!(kept > 10, "samples before the loss are kept ({kept})");
    assert!(matches!(
        link.send(linear(pose(500.0, -200.0, 340.0), 10.0)),
        Err(LinkError::Lost { .. })
    ));
}

#[test]
fn a_controller_that_stops_answering_is_a_lost_link() {
    let controller =
        VirtualController::start(&ControllerOptions::for_tests(SCENARIO, 5)).expect("start");
    let mut o = options(&controller);
    o.timeout = Duration::from_millis(800);
    let mut link = UrLink::connect("127.0.0.1", &o).expect("connect");
    controller.inject(Fault::Freeze);
    let (reason, _) = wait_lost(&mut link, Duration::from_secs(10));
    assert!(reason.contains("stopped sending RTDE data"), "{reason}");
}

#[test]
fn garbage_from_the_controller_is_a_lost_link() {
    let (controller, mut link) = connect(6);
    controller.inject(Fault::Garbage);
    let (reason, _) = wait_lost(&mut link, Duration::from_secs(10));
    assert!(reason.contains("not valid RTDE"), "{reason}");
}

#[test]
fn a_protective_stop_stops_the_robot_and_refuses_motions() {
    let (controller, mut link) = connect(7);
    let id = link
        .send(linear(pose(500.0, -100.0, 350.0), 50.0))
        .expect("send");
    thread::sleep(Duration::from_millis(300));
    controller.inject(Fault::ProtectiveStop);
    let samples = run_until_over(&mut link, id, Duration::from_secs(10));
    let last = samples.last().expect("samples");
    assert_eq!(last.safety, SafetyStatus::ProtectiveStop);
    assert!(!last.motion.moving);
    match link.send(linear(pose(500.0, -200.0, 350.0), 50.0)) {
        Err(LinkError::SafetyStop { status }) => assert_eq!(status, SafetyStatus::ProtectiveStop),
        other => panic!("expected a safety stop, got {other:?}"),
    }
    // The program is paused, not gone: the link stays.
    assert_eq!(link.link_state(), LinkState::Connected);
    // UR allows an unlock only 5 s after the stop: the robot's words come back.
    let err = link.unlock_protective_stop().expect_err("too early");
    assert!(
        err.to_string().contains("Cannot unlock protective stop"),
        "{err}"
    );
}

#[test]
fn the_watchdog_stops_the_robot_when_the_app_falls_silent() {
    let (controller, mut link) = connect(8);
    let id = link
        .send(linear(pose(500.0, -100.0, 350.0), 50.0))
        .expect("send");
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut seen = Vec::new();
    while !seen.iter().any(|s: &Sample| s.motion.executing == Some(id)) {
        link.poll(&mut seen).expect("poll");
        assert!(Instant::now() < deadline, "motion never started");
        thread::sleep(Duration::from_millis(5));
    }
    // The app goes away without a stop: no more heartbeats.
    drop(link);
    let deadline = Instant::now() + Duration::from_secs(10);
    while controller.program_running() {
        assert!(
            Instant::now() < deadline,
            "the watchdog did not stop the program"
        );
        thread::sleep(Duration::from_millis(10));
    }
    let reason = controller.program_stop_reason().unwrap_or_default();
    assert!(reason.contains("RTDE watchdog"), "{reason}");
    // The robot comes to rest.
    thread::sleep(Duration::from_millis(800));
    let a = controller.latest_sample().expect("sample");
    thread::sleep(Duration::from_millis(200));
    let b = controller.latest_sample().expect("sample");
    let moved =
        (a.base_from_flange.translation.vector - b.base_from_flange.translation.vector).norm();
    assert!(moved < 0.2, "still moving: {moved} mm in 0.2 s");
    assert!(b.base_from_flange.translation.y < -110.0, "stopped early");
}

#[test]
fn a_cb3_controller_streams_at_125_hz() {
    let controller =
        VirtualController::start(&ControllerOptions::for_tests("ur10-cb3", 2)).expect("start");
    let mut link = UrLink::connect("127.0.0.1", &options(&controller)).expect("connect");
    assert!(link.controller_version().is_cb3());
    assert_eq!(link.frequency_hz(), 125.0);
    let id = link
        .send(linear(pose(500.0, -190.0, 350.0), 100.0))
        .expect("send");
    let samples = run_until_over(&mut link, id, Duration::from_secs(10));
    for w in samples.windows(2) {
        assert!((w[1].time_s - w[0].time_s - 0.008).abs() < 1e-9);
    }
    let last = samples.last().expect("samples");
    assert_eq!(last.motion.outcome(id), MotionOutcome::Completed);
    assert!((last.base_from_flange.translation.y + 190.0).abs() < 0.2);
}

#[test]
fn motions_are_checked_before_they_are_sent() {
    let (_controller, mut link) = connect(9);
    let too_fast = linear(pose(500.0, -190.0, 350.0), 1.0e6);
    assert!(matches!(link.send(too_fast), Err(LinkError::Motion(_))));
    let first = link
        .send(linear(pose(500.0, -190.0, 350.0), 100.0))
        .expect("send");
    assert_eq!(
        first,
        MotionId(1),
        "ids start at 1, refused motions take none"
    );
    let elsewhere = CircleMotion {
        centre: Point3::new(400.0, -200.0, 350.0),
        normal: Vector3::z_axis(),
        zero_direction: Vector3::x_axis(),
        radius_mm: 5.0,
        start_angle_rad: 0.0,
        turns: 1.0,
        direction: Direction::Cw,
        speed_mm_s: 10.0,
        accel_mm_s2: 100.0,
        pivot_in_flange: Vector3::zeros(),
    };
    match link.send(Motion::Circle(elsewhere)) {
        Err(LinkError::Motion(e)) => assert!(e.to_string().contains("circle start point")),
        other => panic!("expected NotAtCircleStart, got {other:?}"),
    }
}

#[test]
fn connecting_to_a_powered_off_robot_says_what_to_do() {
    let controller =
        VirtualController::start(&ControllerOptions::for_tests(SCENARIO, 10)).expect("start");
    let mut d = tcfcal::ur::dashboard::DashboardClient::connect(
        controller.addrs().dashboard,
        Duration::from_secs(3),
    )
    .expect("dashboard");
    d.power_off().expect("power off");
    let err = UrLink::connect("127.0.0.1", &options(&controller)).expect_err("powered off");
    assert!(err.to_string().contains("power it on"), "{err}");
}

#[test]
fn connecting_to_nothing_names_the_address() {
    let controller =
        VirtualController::start(&ControllerOptions::for_tests(SCENARIO, 12)).expect("start");
    let mut o = options(&controller);
    controller.shutdown();
    o.timeout = Duration::from_millis(500);
    let err = UrLink::connect("127.0.0.1", &o).expect_err("nothing listens");
    assert!(err.to_string().contains("127.0.0.1"), "{err}");
}

#[test]
fn a_rotation_about_a_pivot_keeps_the_pivot_and_reports_the_flange() {
    let (_controller, link) = connect(13);
    rotate_about_pivot(link);
}

#[test]
fn without_tcp_offset_and_input_echo_the_link_still_reports_the_flange() {
    let mut options = ControllerOptions::for_tests(SCENARIO, 17);
    options.missing_outputs = vec!["tcp_offset".into(), "input_int_register_24".into()];
    let controller = VirtualController::start(&options).expect("start");
    let link = UrLink::connect("127.0.0.1", &self::options(&controller)).expect("connect");
    rotate_about_pivot(link);
}

fn rotate_about_pivot(mut link: UrLink) {
    let start = pose(500.0, -200.0, 350.0);
    let pivot = Vector3::new(0.0, 0.0, 180.0);
    let pivot_in_base = start * Point3::from(pivot);
    // 8° about base y through the pivot point.
    let turn = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 8f64.to_radians());
    let rotation = turn * start.rotation;
    let to = Isometry3::from_parts(
        Translation3::from(pivot_in_base.coords - rotation * pivot),
        rotation,
    );
    let id = link
        .send(Motion::Linear {
            to,
            pivot_in_flange: pivot,
            speed_mm_s: 20.0,
            accel_mm_s2: 500.0,
        })
        .expect("send");
    let samples = run_until_over(&mut link, id, Duration::from_secs(10));
    for s in &samples {
        let p = s.base_from_flange * Point3::from(pivot);
        assert!((p - pivot_in_base).norm() < 0.2, "pivot moved to {p:?}");
    }
    let last = samples.last().expect("samples").base_from_flange;
    assert!((last.translation.vector - to.translation.vector).norm() < 0.2);
    assert!(last.rotation.angle_to(&to.rotation) < 1e-3);
}

#[test]
fn a_new_link_takes_over_after_the_old_one_went() {
    let controller =
        VirtualController::start(&ControllerOptions::for_tests(SCENARIO, 14)).expect("start");
    for y in [-195.0, -190.0] {
        let mut link = UrLink::connect("127.0.0.1", &options(&controller)).expect("connect");
        let id = link
            .send(linear(pose(500.0, y, 350.0), 100.0))
            .expect("send");
        assert_eq!(id, MotionId(1));
        let samples = run_until_over(&mut link, id, Duration::from_secs(10));
        let last = samples.last().expect("samples");
        assert_eq!(last.motion.outcome(id), MotionOutcome::Completed);
        assert!(
            (last.base_from_flange.translation.y - y).abs() < 0.2,
            "y {} for {y}, at {} s, {:?}",
            last.base_from_flange.translation.y,
            last.time_s,
            last.motion
        );
    }
}

#[test]
fn a_program_stopped_on_the_controller_is_a_lost_link() {
    let (controller, mut link) = connect(15);
    let mut d = tcfcal::ur::dashboard::DashboardClient::connect(
        controller.addrs().dashboard,
        Duration::from_secs(3),
    )
    .expect("dashboard");
    d.stop().expect("stop the program");
    let (reason, _) = wait_lost(&mut link, Duration::from_secs(10));
    assert!(reason.contains("control program stopped"), "{reason}");
}

/// A controller claiming software `version` on free loopback ports.
fn controller_with_version(scenario: &str, version: &str, seed: u64) -> VirtualController {
    let mut o = ControllerOptions::for_tests(scenario, seed);
    o.software_version = Some(version.into());
    VirtualController::start(&o).expect("start")
}

/// A real controller leaves the program paused after `unlock protective stop`: the run ends
/// at once, and the next run stops the paused program and starts the script again.
#[test]
fn a_protective_stop_during_a_circle_ends_the_run_and_the_next_run_works() {
    let (controller, mut link) = connect(21);
    let ms = motions();
    let approach = link.send(ms[0]).expect("send");
    run_until_over(&mut link, approach, Duration::from_secs(10));
    let circle = link.send(ms[1]).expect("send the circle");
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut seen = Vec::new();
    while !seen
        .iter()
        .any(|s: &Sample| s.motion.executing == Some(circle))
    {
        link.poll(&mut seen).expect("poll");
        assert!(Instant::now() < deadline, "the circle never started");
        thread::sleep(Duration::from_millis(5));
    }
    controller.inject(Fault::ProtectiveStop);
    let stopped_at = Instant::now();
    let samples = run_until_over(&mut link, circle, Duration::from_secs(2));
    let last = samples.last().expect("samples");
    assert!(stopped_at.elapsed() < Duration::from_secs(2));
    assert_eq!(last.safety, SafetyStatus::ProtectiveStop);
    assert_eq!(last.motion.outcome(circle), MotionOutcome::Aborted);
    assert!(!last.motion.moving);
    let err = link
        .send(linear(pose(500.0, -200.0, 340.0), 50.0))
        .expect_err("no motion during the stop");
    assert!(err.to_string().contains("protective stop"), "{err}");
    // UR allows the unlock 5 s after the stop.
    thread::sleep(Duration::from_millis(5200).saturating_sub(stopped_at.elapsed()));
    let deadline = Instant::now() + Duration::from_secs(5);
    while let Err(e) = link.unlock_protective_stop() {
        assert!(Instant::now() < deadline, "unlock refused: {e}");
        thread::sleep(Duration::from_millis(100));
    }
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        let mut batch = Vec::new();
        link.poll(&mut batch).expect("poll");
        if batch
            .last()
            .is_some_and(|s| s.safety == SafetyStatus::Normal)
        {
            break;
        }
        assert!(Instant::now() < deadline, "the stop did not clear");
        thread::sleep(Duration::from_millis(10));
    }
    // The controller keeps the program paused after the unlock, as a real one does.
    assert!(controller.program_paused());
    // Dashboard `play` starts a program loaded on the pendant, not a script sent over a
    // socket (ROS driver issue #380; its `robot_state_helper` re-sends such a script): it is
    // refused as with no program loaded, and the script stays paused.
    let mut dashboard =
        DashboardClient::connect(controller.addrs().dashboard, Duration::from_secs(5))
            .expect("dashboard");
    match dashboard.play() {
        Err(DashboardError::Refused { reply, .. }) => {
            assert_eq!(reply, "Failed to execute: play")
        }
        other => panic!("expected a refused play, got {other:?}"),
    }
    drop(dashboard);
    assert!(controller.program_paused());
    // The next run: the link stops the paused program, sends the script and waits for it.
    let to = pose(500.0, -195.0, 340.0);
    let next = link
        .send(linear(to, 50.0))
        .expect("the next run's first motion");
    let samples = run_until_over(&mut link, next, Duration::from_secs(15));
    let last = samples.last().expect("samples");
    assert_eq!(last.motion.outcome(next), MotionOutcome::Completed);
    assert!((last.base_from_flange.translation.vector - to.translation.vector).norm() < 0.2);
    assert_eq!(link.link_state(), LinkState::Connected);
    let log = controller.log();
    let starts = log
        .iter()
        .filter(|l| *l == "program tcfcal_control started")
        .count();
    assert_eq!(starts, 2, "{log:?}");
    assert!(
        log.iter().any(|l| l == "stopped from the dashboard"),
        "{log:?}"
    );
}

/// Registers 24-47 exist from CB3 3.9 and e-Series 5.3 (RTDE guide): older software is
/// refused by version, before any setup, with what to do.
#[test]
fn a_cb3_with_software_3_8_is_refused_by_version() {
    let controller = controller_with_version("ur10-cb3", "3.8", 22);
    let err = UrLink::connect("127.0.0.1", &options(&controller)).expect_err("3.8 is too old");
    let text = err.to_string();
    assert!(
        text.contains(
            "controller software 3.8 is too old: tcfcal needs 3.9 (CB3) or 5.3 (e-Series)"
        ),
        "{text}"
    );
    // The controller itself refuses the registers, as 3.8 does.
    let controller = controller_with_version("ur10-cb3", "3.9", 22);
    let link = UrLink::connect("127.0.0.1", &options(&controller)).expect("3.9 is enough");
    assert!(link.controller_version().is_cb3());
}

/// `is in remote control` exists from 5.6, `safetystatus` from 5.4: a 5.3 controller answers
/// them "could not understand", and the link connects without them.
#[test]
fn a_5_3_controller_connects_without_is_in_remote_control() {
    let controller = controller_with_version(SCENARIO, "5.3", 23);
    let mut link = UrLink::connect("127.0.0.1", &options(&controller)).expect("connect");
    let d = link.dashboard().expect("dashboard");
    let reply = d.send_raw("is in remote control").expect("reply");
    assert_eq!(reply, "could not understand: 'is in remote control'");
    let id = link
        .send(linear(pose(500.0, -195.0, 350.0), 100.0))
        .expect("send");
    let samples = run_until_over(&mut link, id, Duration::from_secs(10));
    let last = samples.last().expect("samples");
    assert_eq!(last.motion.outcome(id), MotionOutcome::Completed);
    assert_eq!(last.safety, SafetyStatus::Normal);
}

/// A runtime error stops the program; the controller's runtime-exception message (type 10)
/// reaches the technician with its line. It comes on the primary interface only (the virtual
/// controller, as a real one, sends no robot message on the secondary one).
#[test]
fn a_runtime_error_in_the_script_reaches_the_technician_with_its_line() {
    let (controller, mut link) = connect(24);
    assert_eq!(
        *link.robot_messages(),
        RobotMessages::Read {
            addr: format!("127.0.0.1:{}", controller.addrs().primary.port())
        }
    );
    assert_eq!(link.robot_messages().warning(), None);
    thread::sleep(Duration::from_millis(200));
    controller.inject(Fault::ScriptRuntimeError);
    let (reason, _) = wait_lost(&mut link, Duration::from_secs(10));
    assert!(reason.contains("control program stopped"), "{reason}");
    assert!(
        reason.contains(&format!("line {}", movec_line())),
        "{reason}"
    );
    assert!(reason.contains("movec"), "{reason}");
    assert!(reason.contains("the arc cannot be made"), "{reason}");
}

/// The line of the control script, as tcfcal sends it, that calls `movec` (found in its text).
fn movec_line() -> usize {
    let text = tcfcal::ur::script::control_script(&Default::default()).expect("script");
    let found: Vec<usize> = text
        .lines()
        .enumerate()
        .filter(|(_, l)| l.trim_start().starts_with("movec("))
        .map(|(i, _)| i + 1)
        .collect();
    assert_eq!(found.len(), 1, "one movec line: {found:?}");
    found[0]
}

/// A closed primary port (an older setup, a firewall) does not stop the link; it says at
/// connect that script errors cannot be reported and what to open, and a runtime error then
/// says the controller's reason is unknown.
#[test]
fn without_the_primary_interface_the_link_connects_and_says_what_it_cannot_report() {
    let controller =
        VirtualController::start(&ControllerOptions::for_tests(SCENARIO, 25)).expect("start");
    let mut o = options(&controller);
    // A port nothing listens on.
    o.primary_port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free port")
        .port();
    let mut link = UrLink::connect("127.0.0.1", &o).expect("connect");
    let warning = link.robot_messages().warning().expect("a warning");
    assert!(warning.contains("cannot report"), "{warning}");
    assert!(
        warning.contains(&format!("port {}", o.primary_port)),
        "{warning}"
    );
    assert!(
        link.robot_messages().to_string().contains("not available"),
        "{}",
        link.robot_messages()
    );
    controller.inject(Fault::ScriptRuntimeError);
    let (reason, _) = wait_lost(&mut link, Duration::from_secs(10));
    assert!(reason.contains("control program stopped"), "{reason}");
    assert!(
        !reason.contains(&format!("line {}", movec_line())),
        "{reason}"
    );
    assert!(
        reason.contains(&format!("open port {}", o.primary_port)),
        "{reason}"
    );
}

#[test]
fn a_published_tcf_is_read_back_from_the_controllers_registers() {
    // Issue 21 point 1: Apply says what the robot holds, as read back, not what was sent.
    let (controller, mut link) = connect(8);
    let tcf = Isometry3::from_parts(
        Translation3::new(1.841, -0.507, 181.234),
        UnitQuaternion::from_euler_angles(0.012, -0.021, 0.3),
    );
    let published = link.publish_tcf(&tcf).expect("published");
    let read_back = published
        .read_back
        .expect("the controller reports its input registers");
    let d = tcfcal::geometry::TcfDeviation::between(&read_back, &tcf);
    // The registers hold µm and µrad.
    assert!(d.position_mm < 0.001 && d.axis_deg < 1e-4, "{d:?}");
    assert_eq!(
        controller.input_int_register(usize::from(tcfcal::ur::registers::IN_TCF_SEQ.index)),
        Some(published.sequence)
    );
    // A second publication is a new number, and read back too.
    let again = link.publish_tcf(&Isometry3::identity()).expect("published");
    assert_ne!(again.sequence, published.sequence);
    assert!(again.read_back.is_some());
}
