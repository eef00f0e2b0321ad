//! `tcfcal calibrate --robot HOST`: the same job as on the virtual cell, over the UR bridge:
//! commission the sensor with the pin, calibrate the reference tool with its taught TCF, then
//! recalibrate (or check) the tool as it is. The technician changes pin and tool by hand when
//! asked; there is no ground truth to print.

use std::io::BufRead;
use std::path::PathBuf;

use serde::Serialize;

use super::Failure;
use crate::files::results::CalibrationReport;
use crate::files::results::SensorFrameReport;
use crate::files::trace::{ProcedureTrace, TraceFile};
use crate::history::{Entry, EntryKind};
use crate::procedure::{CalibrationKind, CalibrationSettings};
use crate::ur::UrLink;
use crate::ur::setup::{UrConnection, UrSetup};
use crate::workflow::job;

/// The options of a job on a robot.
#[derive(Debug, clap::Args)]
#[command(next_help_heading = "On a Universal Robots arm (with --robot)")]
pub struct RobotArgs {
    /// RTDE port of the controller
    #[arg(long, default_value_t = crate::ur::rtde::RTDE_PORT)]
    rtde_port: u16,
    /// Dashboard server port of the controller
    #[arg(long, default_value_t = crate::ur::dashboard::DASHBOARD_PORT)]
    dashboard_port: u16,
    /// Secondary interface port of the controller (the control script goes there)
    #[arg(long, default_value_t = crate::ur::SECONDARY_PORT)]
    secondary_port: u16,
    /// Primary interface port of the controller: its robot messages (why a script is refused
    /// or stops, with the line) are read there; closed, tcfcal still runs but cannot say why
    #[arg(long, default_value_t = crate::ur::PRIMARY_PORT)]
    primary_port: u16,
    /// With --robot: the jog stations of the pin near A, B, C, D (docs/formats.md)
    #[arg(long)]
    stations: Option<PathBuf>,
    /// With --robot: the TCF the robot program was taught with for the good tool, as on the
    /// pendant: x,y,z in mm and rx,ry,rz as a rotation vector in radians
    #[arg(long, allow_hyphen_values = true)]
    taught_tcf: Option<String>,
    /// The calibration pin's diameter, mm
    #[arg(long, default_value_t = 6.0)]
    pin_diameter_mm: f64,
    /// The calibration pin's length from the flange to its flat end, mm
    #[arg(long, default_value_t = 120.0)]
    pin_length_mm: f64,
    /// The tool's diameter where the beams cut it, mm
    #[arg(long, default_value_t = 3.0)]
    tool_diameter_mm: f64,
    /// Digital input of the X beam's receiver
    #[arg(long, default_value_t = 0)]
    x_beam_input: u8,
    /// Digital input of the Y beam's receiver
    #[arg(long, default_value_t = 1)]
    y_beam_input: u8,
    /// The receivers drive their inputs high when blocked (the default is low, fail-safe)
    #[arg(long)]
    active_high: bool,
    /// The robot stops when tcfcal has been silent this long (the control script's RTDE
    /// watchdog), ms: 100 suits a direct cable, more a busy network or laptop
    #[arg(long, default_value_t = 100.0)]
    watchdog_ms: f64,
    /// Do not wait for Enter at the tool changes (pin and tool are changed otherwise)
    #[arg(long)]
    yes: bool,
}

#[derive(Debug, Serialize)]
struct RobotJobReport {
    robot: String,
    controller_version: String,
    commissioning: SensorFrameReport,
    pin_detection_height_mm: [f64; 2],
    reference: CalibrationReport,
    recalibration: Option<CalibrationReport>,
    recalibration_error: Option<String>,
}

/// Asks the technician for a manual step and waits for Enter.
fn ask(yes: bool, what: &str) -> Result<(), Failure> {
    eprintln!("tcfcal: {what}, then press Enter");
    if yes {
        return Ok(());
    }
    let mut line = String::new();
    match std::io::stdin().lock().read_line(&mut line) {
        Ok(0) | Err(_) => Err(Failure::BadInput(format!(
            "no answer on standard input to \"{what}\": do it and run again, or pass --yes"
        ))),
        Ok(_) => Ok(()),
    }
}

/// The flange pose of the robot's latest sample (waits up to a second for one).
fn current_flange(link: &mut UrLink) -> Result<nalgebra::Isometry3<f64>, Failure> {
    use crate::robot::RobotLink;
    link.next_sample(std::time::Duration::from_secs(1))
        .map_err(|e| Failure::Procedure(format!("reading where the robot is: {e}")))?
        .map(|sample| sample.base_from_flange)
        .ok_or_else(|| {
            Failure::Procedure(
                "the robot sent no position within 1 s of connecting; check the network".into(),
            )
        })
}

pub fn run(host: &str, args: &super::calibrate::Args, r: &RobotArgs) -> Result<(), Failure> {
    let stations_path = r.stations.as_ref().ok_or_else(|| {
        Failure::BadInput(
            "--robot needs --stations FILE: where the pin was jogged near A, B, C, D".into(),
        )
    })?;
    super::calibrate::check_trace_path(args, &[("--stations", stations_path)])?;
    let stations = crate::files::stations::read(stations_path)
        .map_err(|e| Failure::BadInput(e.to_string()))?;
    crate::procedure::stations_check::check_stations(&stations)
        .map_err(|why| Failure::BadInput(format!("{}: {why}", stations_path.display())))?;
    let taught_tcf = r.taught_tcf.clone().ok_or_else(|| {
        Failure::BadInput(
            "--robot needs --taught-tcf x,y,z,rx,ry,rz: the TCF the program was taught with".into(),
        )
    })?;
    // The same settings, checked the same way, as the app's robot form.
    let setup = UrSetup {
        address: host.to_owned(),
        rtde_port: r.rtde_port,
        dashboard_port: r.dashboard_port,
        secondary_port: r.secondary_port,
        primary_port: r.primary_port,
        x_beam_input: r.x_beam_input,
        y_beam_input: r.y_beam_input,
        active_low: !r.active_high,
        taught_tcf,
        tool_diameter_mm: r.tool_diameter_mm,
        pin_diameter_mm: r.pin_diameter_mm,
        pin_length_mm: r.pin_length_mm,
        stations: [None; 4],
        watchdog_ms: r.watchdog_ms,
        // No manual jog from the command line: the housing is not needed.
        sensor_body: Default::default(),
    };
    let UrConnection {
        options,
        wiring,
        taught_tcf: taught,
        half_width_mm,
        pin,
        ..
    } = setup.validate().map_err(Failure::BadInput)?;
    let mut recorder = args
        .history
        .recorder([&format!("robot {host}"), "sensor", "tool"])?;
    let ids = recorder.ids.clone();
    let mut link =
        UrLink::connect(host, &options).map_err(|e| Failure::Procedure(e.to_string()))?;
    let controller_version = format!("{:?}", link.controller_version());
    if let Some(warning) = link.robot_messages().warning() {
        eprintln!("tcfcal: warning: {warning}");
    }

    ask(
        r.yes,
        &format!(
            "mount the calibration pin (Ø {} mm, {} mm long) on the flange",
            pin.diameter_mm, pin.length_mm
        ),
    )?;
    let mut plan = job::commissioning_plan(stations, pin, wiring);
    // Where the flange is now and which arm it is: the stations are checked against both
    // before the first motion, and a long first move runs slowly.
    let model = link.dashboard().and_then(|d| d.robot_model().ok());
    let flange_now = current_flange(&mut link)?;
    let first =
        crate::procedure::stations_check::plan_first_move(&mut plan, &flange_now, model.as_deref())
            .map_err(|why| Failure::BadInput(format!("{}: {why}", stations_path.display())))?;
    eprintln!("tcfcal: {}", first.describe());
    let (commissioning, recording) = job::commission(&mut link, plan.clone());
    let mut trace = TraceFile::new(
        format!("robot {host}"),
        ProcedureTrace::commissioning(&plan),
        &recording,
    );
    let commissioning = match commissioning {
        Ok(c) => {
            recorder.record(Entry::commissioning(&c, &ids, 0), Some(&trace))?;
            c
        }
        Err(e) => {
            trace.error = Some(e.to_string());
            let entry = Entry::failed(EntryKind::Commissioning, &e.to_string(), &ids, 0);
            recorder.record(entry, Some(&trace))?;
            return Err(Failure::Procedure(format!("commissioning failed: {e}")));
        }
    };

    ask(
        r.yes,
        "mount the tool in its known-good state (the one the program was taught with)",
    )?;
    let settings = CalibrationSettings {
        estimator: args.estimator.into(),
        ..CalibrationSettings::default()
    };
    let plan = job::reference_plan(&commissioning, wiring, taught, half_width_mm, settings);
    let (reference, recording) = job::calibrate(&mut link, &commissioning, plan.clone());
    let tolerance = (settings.tolerance_mm, settings.tolerance_deg);
    let mut trace = TraceFile::new(
        format!("robot {host}"),
        ProcedureTrace::calibration(&plan),
        &recording,
    );
    let reference = match reference {
        Ok(reference) => {
            trace.result = serde_json::to_value(CalibrationReport::new(&reference)).ok();
            recorder.record(
                Entry::calibration(&reference, tolerance, &ids, 0),
                Some(&trace),
            )?;
            reference
        }
        Err(e) => {
            trace.error = Some(e.to_string());
            let entry = Entry::failed(EntryKind::Reference, &e.to_string(), &ids, 0);
            recorder.record(entry, Some(&trace))?;
            return Err(Failure::Procedure(format!(
                "the reference calibration failed: {e}"
            )));
        }
    };

    ask(
        r.yes,
        "leave the tool as it is to be calibrated (bent, worn or new)",
    )?;
    let kind = if args.check {
        CalibrationKind::Check
    } else {
        CalibrationKind::Full
    };
    let plan = job::calibration_plan(
        kind,
        &commissioning,
        &reference,
        wiring,
        reference.flange_from_tool,
        half_width_mm,
        settings,
    );
    let (result, recording) = job::calibrate(&mut link, &commissioning, plan.clone());
    let report = result.as_ref().ok().map(CalibrationReport::new);
    let mut trace = TraceFile::new(
        format!("robot {host}"),
        ProcedureTrace::calibration(&plan),
        &recording,
    );
    trace.result = report.as_ref().and_then(|r| serde_json::to_value(r).ok());
    trace.error = result.as_ref().err().map(|e| e.to_string());
    if let Some(path) = &args.trace {
        trace
            .write(path)
            .map_err(|e| Failure::Procedure(e.to_string()))?;
    }
    let job = RobotJobReport {
        robot: host.to_owned(),
        controller_version,
        commissioning: SensorFrameReport::new(
            &commissioning.points,
            &commissioning.frame,
            &commissioning.perpendicularity,
        ),
        pin_detection_height_mm: commissioning.pin_detection_height_mm,
        reference: CalibrationReport::new(&reference),
        recalibration: report,
        recalibration_error: result.as_ref().err().map(|e| e.to_string()),
    };
    if args.json {
        let text =
            serde_json::to_string_pretty(&job).map_err(|e| Failure::Procedure(e.to_string()))?;
        super::print_out(&format!("{text}\n"));
    } else {
        let mut out = format!(
            "Robot {host} ({})\n\n== Sensor commissioning\n",
            job.controller_version
        );
        out += &job.commissioning.table();
        out += "\n== Reference tool\n";
        out += &job.reference.table();
        out += "\n== Recalibration\n";
        match (&job.recalibration, &job.recalibration_error) {
            (Some(report), _) => out += &report.table(),
            (None, Some(error)) => out += &format!("  failed: {error}\n"),
            _ => {}
        }
        super::print_out(&out);
    }
    let entry = match &result {
        Ok(result) => Entry::calibration(result, tolerance, &ids, 0),
        Err(e) => Entry::failed(EntryKind::of_calibration(kind), &e.to_string(), &ids, 0),
    };
    recorder.record(entry, Some(&trace))?;
    recorder.send_waiting();
    result
        .map(|_| ())
        .map_err(|e| Failure::Procedure(format!("the recalibration failed: {e}")))
}
