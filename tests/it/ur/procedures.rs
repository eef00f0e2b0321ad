//! Commissioning and the reference calibration through `UrLink` against the virtual
//! controller reach the accuracy they reach through `SimLink` at the same scenario and seed.
//! The controller runs faster than the wall clock so the procedures fit in a test.
//! Also here: the faults of issue 5 at procedure level (the controller dies, stops answering,
//! sends garbage; a protective stop): the procedure fails with a message saying what
//! happened and the recording keeps the samples so far.

use std::time::Duration;

use tcfcal::geometry::TcfDeviation;
use tcfcal::procedure::{CalibrationSettings, JogStation, PinGeometry};
use tcfcal::signal::SensorWiring;
use tcfcal::sim::technician::{self, Technician};
use tcfcal::sim::{Mounted, Scenario};
use tcfcal::ur::{UrLink, UrOptions};
use tcfcal::virtual_controller::{ControllerOptions, Fault, VirtualController};
use tcfcal::workflow::job;
use tcfcal::workflow::virtual_cell::VirtualCell;

const SCENARIO: &str = "ur10e-nominal";

/// A virtual controller at 4x real time with the pin mounted, the link to it, and what the
/// technician knows of the cell: the wiring, the pin, and where to jog it.
struct Bench {
    controller: VirtualController,
    link: UrLink,
    scenario: Scenario,
    wiring: SensorWiring,
    pin: PinGeometry,
    stations: [JogStation; 4],
}

fn bench(seed: u64, timeout: Duration) -> Bench {
    let scenario = Scenario::load(SCENARIO).expect("scenario");
    let mut options = ControllerOptions::for_tests(SCENARIO, seed);
    options.speed_factor = 4.0;
    options.mounted = Mounted::Pin;
    let controller = VirtualController::start(&options).expect("controller");
    let a = controller.addrs();
    let mut o = UrOptions::with_ports(
        a.rtde.port(),
        a.dashboard.port(),
        a.secondary.port(),
        a.primary.port(),
    );
    o.timeout = timeout;
    o.script_start_timeout = Duration::from_secs(10);
    o.script.watchdog_min_hz = 2.0;
    let link = UrLink::connect("127.0.0.1", &o).expect("connect");
    // What the technician wired: the scenario's wiring (not ground truth).
    let wiring = SensorWiring {
        x_beam_input: scenario.sensor.x_beam_input,
        y_beam_input: scenario.sensor.y_beam_input,
        active_low: scenario.sensor.active_low,
    };
    let pin = technician::pin_geometry(&scenario);
    let stations =
        Technician::new(seed).jog_stations(&controller.ground_truth_for_tests_and_training(), &pin);
    Bench {
        controller,
        link,
        scenario,
        wiring,
        pin,
        stations,
    }
}

#[test]
fn commissioning_and_calibration_over_the_bridge_match_the_simlink() {
    const SEED: u64 = 21;
    let scenario = Scenario::load(SCENARIO).expect("scenario");
    let direct = VirtualCell::commission(scenario, SEED, CalibrationSettings::default())
        .expect("over SimLink");
    let truth_direct = direct.link.ground_truth_for_tests_and_training();
    let err_direct = TcfDeviation::between(
        &direct.reference.flange_from_tool,
        &truth_direct.flange_from_tool_good,
    );

    let mut b = bench(SEED, Duration::from_secs(3));
    let request = job::Commissioning::at_stations(b.stations, b.pin, b.wiring);
    let commissioning = job::unrecorded(&mut b.link, "", |job| job.commission(&request))
        .result
        .expect("commissioning over UrLink");
    b.controller.mount(Mounted::Tool);
    let taught = b
        .controller
        .ground_truth_for_tests_and_training()
        .flange_from_tool_good;
    let plan = job::reference_plan(
        &commissioning,
        b.wiring,
        taught,
        technician::half_width_guess(&b.scenario),
        CalibrationSettings::default(),
    );
    let reference = job::unrecorded(&mut b.link, "", |job| job.calibrate(plan))
        .result
        .expect("reference calibration over UrLink");
    let err_bridge = TcfDeviation::between(&reference.flange_from_tool, &taught);
    eprintln!("direct {err_direct:?}, bridge {err_bridge:?}");
    assert!(
        err_bridge.position_mm < 0.05 && err_bridge.axis_deg < 0.1,
        "{err_bridge:?}"
    );
    assert!(
        err_bridge.position_mm < err_direct.position_mm + 0.03,
        "{err_bridge:?} vs {err_direct:?}"
    );
}

/// Commissioning over UrLink with `fault` injected `after` into the run; returns the error
/// text and how many samples the recording kept.
fn commissioning_with_fault(fault: Fault, after: Duration, seed: u64) -> (String, usize) {
    let mut b = bench(seed, Duration::from_secs(2));
    let controller = &b.controller;
    let request = job::Commissioning::at_stations(b.stations, b.pin, b.wiring);
    let run = std::thread::scope(|s| {
        s.spawn(|| {
            std::thread::sleep(after);
            controller.inject(fault);
        });
        job::unrecorded(&mut b.link, "", |job| job.commission(&request))
    });
    let error = run.result.expect_err("the fault ends the procedure");
    (error.to_string(), run.recording.samples.len())
}

#[test]
fn a_controller_that_dies_mid_run_fails_the_procedure_cleanly() {
    let (message, kept) = commissioning_with_fault(Fault::Die, Duration::from_millis(700), 31);
    assert!(message.contains("closed the RTDE connection"), "{message}");
    assert!(kept > 100, "the trace so far is kept ({kept} samples)");
}

#[test]
fn a_controller_that_stops_answering_fails_the_procedure_cleanly() {
    let (message, kept) = commissioning_with_fault(Fault::Freeze, Duration::from_millis(700), 32);
    assert!(message.contains("stopped sending RTDE data"), "{message}");
    assert!(kept > 100, "{kept}");
}

#[test]
fn garbage_from_the_controller_fails_the_procedure_cleanly() {
    let (message, kept) = commissioning_with_fault(Fault::Garbage, Duration::from_millis(700), 33);
    assert!(message.contains("not valid RTDE"), "{message}");
    assert!(kept > 100, "{kept}");
}

#[test]
fn a_protective_stop_fails_the_procedure_cleanly() {
    let (message, kept) =
        commissioning_with_fault(Fault::ProtectiveStop, Duration::from_millis(700), 34);
    assert!(message.to_lowercase().contains("protective"), "{message}");
    assert!(kept > 100, "{kept}");
}
