//! `tcfcal calibrate --robot HOST`: the same job as on the virtual cell, over the UR bridge:
//! commission the sensor with the pin, calibrate the reference tool with its taught TCF, then
//! recalibrate (or check) the tool as it is. The technician changes pin and tool by hand when
//! asked; there is no ground truth to print.

use std::io::BufRead;
use std::path::PathBuf;

use serde::Serialize;

use super::Failure;
use super::job_options::{JobOptions, check_trace_path};
use crate::files::results::CalibrationReport;
use crate::files::results::SensorFrameReport;
use crate::procedure::sensor_body::SensorBody;
use crate::procedure::{CalibrationKind, CalibrationSettings};
use crate::ur::UrLink;
use crate::workflow::job::{self, Commissioning, FirstMoveCheck, Job, JobError, Watch};
use crate::workflow::ur_setup::{UrConnection, UrSetup};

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
    /// The sensor housing (from its drawing), as the app's "Sensor housing" fields: from the
    /// beams' crossing to the inner face of each emitter and receiver head, along its beam, mm.
    /// The automatic sweep is refused before it moves if it would bring the pin within 5 mm of
    /// a head or the base plate (2 mm plus the stations' 3 mm uncertainty)
    #[arg(long, value_name = "MM", default_value_t = SensorBody::default().heads_from_crossing_mm)]
    housing_heads_from_crossing_mm: f64,
    /// The sensor housing: each head's width across its beam and depth along it, mm
    #[arg(long, value_name = "MM", default_value_t = SensorBody::default().head_size_mm)]
    housing_head_size_mm: f64,
    /// The sensor housing: how far the heads rise above the beams, mm
    #[arg(long, value_name = "MM", default_value_t = SensorBody::default().heads_above_beams_mm)]
    housing_heads_above_beams_mm: f64,
    /// The sensor housing: the free depth under the beams, down to the base plate, mm
    #[arg(long, value_name = "MM", default_value_t = SensorBody::default().free_depth_mm)]
    housing_free_depth_mm: f64,
    /// Do not wait for Enter at the tool changes (pin and tool are changed otherwise)
    #[arg(long)]
    yes: bool,
}

impl RobotArgs {
    /// The sensor housing as typed.
    fn housing(&self) -> SensorBody {
        SensorBody {
            heads_from_crossing_mm: self.housing_heads_from_crossing_mm,
            head_size_mm: self.housing_head_size_mm,
            heads_above_beams_mm: self.housing_heads_above_beams_mm,
            free_depth_mm: self.housing_free_depth_mm,
        }
    }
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

/// The command line following a run: the first move as it will run, said on stderr.
struct Notes;

impl Watch for Notes {
    fn note(&mut self, line: &str) {
        eprintln!("tcfcal: {line}");
    }
}

pub fn run(host: &str, args: &JobOptions, r: &RobotArgs) -> Result<(), Failure> {
    let stations_path = r.stations.as_ref().ok_or_else(|| {
        Failure::BadInput(
            "--robot needs --stations FILE: where the pin was jogged near A, B, C, D".into(),
        )
    })?;
    check_trace_path(args, &[("--stations", stations_path)])?;
    let stations = crate::files::stations::read(stations_path)
        .map_err(|e| Failure::BadInput(e.to_string()))?;
    crate::procedure::stations_check::check_stations(&stations)
        .map_err(|why| Failure::BadInput(format!("{}: {why}", stations_path.display())))?;
    // The numbers typed on the command line, named by their options (the form names its
    // fields the same way through `UrSetup::validate`, which checks them again).
    {
        use crate::procedure::plausible as p;
        for (option, value, range) in [
            ("--pin-diameter-mm", r.pin_diameter_mm, p::PIN_DIAMETER_MM),
            ("--pin-length-mm", r.pin_length_mm, p::PIN_LENGTH_MM),
            (
                "--tool-diameter-mm",
                r.tool_diameter_mm,
                p::TOOL_DIAMETER_MM,
            ),
            ("--watchdog-ms", r.watchdog_ms, p::WATCHDOG_MS),
        ] {
            range
                .check_named(option, value)
                .map_err(Failure::BadInput)?;
        }
    }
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
        // The same housing the app's form holds: the sweep must clear it.
        sensor_body: r.housing(),
    };
    let UrConnection {
        options,
        wiring,
        taught_tcf: taught,
        half_width_mm,
        pin,
        sensor_body,
        ..
    } = setup.validate().map_err(Failure::BadInput)?;
    // The sweeps the stations give, against the guard and the housing, before connecting:
    // a commissioning that would run into the sensor is refused before anything moves.
    let mut request = Commissioning {
        stations,
        pin,
        wiring,
        housing: sensor_body,
        first_move: None,
    };
    job::check_commissioning(&request)
        .map_err(|why| Failure::BadInput(format!("{}: {why}", stations_path.display())))?;
    let mut recorder = args
        .history
        .recorder([&format!("robot {host}"), "sensor", "tool"])?;
    let ids = recorder.ids.clone();
    let mut link = UrLink::connect(host, &options).map_err(|e| match e {
        // Ports of two controllers: the options are wrong, nothing ran.
        e @ crate::ur::UrError::WrongPorts { .. } => Failure::BadInput(e.to_string()),
        e => Failure::Procedure(e.to_string()),
    })?;
    let controller_version = link.identity().version.to_string();
    // Which robot this is, before anything moves: every port agreed on it.
    eprintln!("tcfcal: controller: {}", link.identity());
    if let Some(warning) = link.robot_messages().warning() {
        eprintln!("tcfcal: warning: {warning}");
    }
    // Which arm it is: the stations are checked against its reach before the first motion,
    // and the first move from where the flange is (a long one runs slowly).
    request.first_move = Some(FirstMoveCheck {
        model: link.dashboard().and_then(|d| d.robot_model().ok()),
        shown: None,
    });
    let source = format!("robot {host}");
    let mut job = Job {
        link: &mut link,
        stop: None,
        watch: &mut Notes,
        recorder: &mut recorder,
        ids: &ids,
        source: &source,
    };

    ask(
        r.yes,
        &format!(
            "mount the calibration pin (Ø {} mm, {} mm long) on the flange",
            pin.diameter_mm, pin.length_mm
        ),
    )?;
    let commissioning = match job.commission(&request).result {
        Ok(c) => c,
        Err(JobError::Refused(why)) => {
            return Err(Failure::BadInput(format!(
                "{}: {why}",
                stations_path.display()
            )));
        }
        Err(e) => return Err(Failure::Procedure(format!("commissioning failed: {e}"))),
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
    let reference = job
        .calibrate(plan)
        .result
        .map_err(|e| Failure::Procedure(format!("the reference calibration failed: {e}")))?;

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
    let run = job.calibrate(plan);
    let result = run.result;
    let report = result.as_ref().ok().map(CalibrationReport::new);
    if let (Some(path), Some(trace)) = (&args.trace, &run.trace) {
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
            "Robot {host} (software {})\n\n== Sensor commissioning\n",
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
    recorder.send_waiting();
    recorder.finish()?;
    result
        .map(|_| ())
        .map_err(|e| Failure::Procedure(format!("the recalibration failed: {e}")))
}
