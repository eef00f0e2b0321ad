//! `tcfcal calibrate --scenario NAME`: the whole job on the virtual cell (commission the
//! sensor, calibrate the reference tool, apply a fault, recalibrate or check) with the
//! result, the deviation from the reference and the error against the ground truth.

use serde::Serialize;

use super::Failure;
use super::job_options::{JobOptions, check_trace_path};
use crate::files::results::SensorFrameReport;
use crate::files::results::{CalibrationReport, DeviationReport, TcfReport};
use crate::geometry::TcfDeviation;
use crate::procedure::{CalibrationKind, CalibrationSettings};
use crate::sim::{Scenario, ToolFault};
use crate::workflow::virtual_cell::VirtualCell;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Calibrate on the Universal Robots controller at this address instead of the virtual
    /// cell (with --stations and --taught-tcf; see docs/ur-setup.md)
    #[arg(long)]
    robot: Option<String>,
    #[command(flatten)]
    robot_options: super::calibrate_robot::RobotArgs,
    /// Virtual cell scenario: a built-in name (ideal, ur10e-nominal, ur10-cb3, stress) or a
    /// path to a scenario file
    #[arg(
        long,
        default_value = "ur10e-nominal",
        help_heading = "On the virtual cell",
        conflicts_with = "robot"
    )]
    scenario: String,
    /// Seed of the virtual cell's noise and of the random fault
    #[arg(
        long,
        default_value_t = 1,
        help_heading = "On the virtual cell",
        conflicts_with = "robot"
    )]
    seed: u64,
    /// Tool fault to apply before recalibrating: `random` (from the seed), `none`, or a list
    /// such as `offset=3:-2,tilt=6,azimuth=70,length=-3` (mm, degrees)
    #[arg(
        long,
        default_value = "random",
        help_heading = "On the virtual cell",
        conflicts_with = "robot"
    )]
    fault: String,
    /// Repeat study: calibrate the same tool state this many times in all and report the
    /// repeatability (sample RMS distance of the TCPs from their mean, N − 1); at most 1000
    #[arg(
        long,
        default_value_t = 1,
        help_heading = "On the virtual cell",
        conflicts_with = "robot"
    )]
    repeat: usize,
    #[command(flatten)]
    pub(super) job: JobOptions,
}

/// What `--fault` asks for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FaultChoice {
    /// A random fault from the seed, within the benchmark's ranges.
    Random,
    /// The tool as it is.
    None,
    Given(ToolFault),
}

/// Parses `--fault`: `random`, `none`, or `key=value` pairs.
pub fn parse_fault(text: &str) -> Result<FaultChoice, String> {
    match text {
        "random" => return Ok(FaultChoice::Random),
        "none" => return Ok(FaultChoice::None),
        _ => {}
    }
    let mut fault = ToolFault::default();
    for part in text.split(',') {
        let (key, value) = part.split_once('=').ok_or_else(|| {
            format!("--fault: `{part}` is not key=value (keys: offset, tilt, azimuth, length)")
        })?;
        let number = |v: &str| {
            v.trim()
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| format!("--fault: `{v}` in `{part}` is not a number"))
        };
        use crate::procedure::plausible as p;
        let plausible = |range: p::Plausible, v: f64| range.check_named("--fault", v);
        match key.trim() {
            "offset" => {
                let (x, y) = value
                    .split_once(':')
                    .ok_or_else(|| format!("--fault: offset takes x:y in mm, got `{value}`"))?;
                fault.lateral_offset_mm = [
                    plausible(p::FAULT_OFFSET_MM, number(x)?)?,
                    plausible(p::FAULT_OFFSET_MM, number(y)?)?,
                ];
            }
            "tilt" => fault.tilt_deg = plausible(p::FAULT_TILT_DEG, number(value)?)?,
            "azimuth" => {
                fault.tilt_azimuth_deg = plausible(p::FAULT_AZIMUTH_DEG, number(value)?)?;
            }
            "length" => {
                fault.length_change_mm = plausible(p::FAULT_LENGTH_MM, number(value)?)?;
            }
            other => {
                return Err(format!(
                    "--fault: unknown key `{other}` (keys: offset, tilt, azimuth, length)"
                ));
            }
        }
    }
    Ok(FaultChoice::Given(fault))
}

#[derive(Debug, Serialize)]
struct GroundTruthReport {
    true_tcf: TcfReport,
    applied_error: Option<DeviationReport>,
    pose_lsq_error: Option<DeviationReport>,
    timing_error: Option<DeviationReport>,
}

#[derive(Debug, Serialize)]
struct JobReport {
    scenario: String,
    seed: u64,
    commissioning: SensorFrameReport,
    pin_detection_height_mm: [f64; 2],
    reference: CalibrationReport,
    fault: Option<ToolFault>,
    recalibration: Option<CalibrationReport>,
    recalibration_error: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    repeat_study: Option<RepeatReport>,
    ground_truth: GroundTruthReport,
}

/// The repeat study's figures, mm.
#[derive(Debug, Serialize)]
struct RepeatReport {
    runs: usize,
    succeeded: usize,
    repeatability_mm: Option<f64>,
    pose_lsq_repeatability_mm: Option<f64>,
    timing_repeatability_mm: Option<f64>,
    /// The largest error against the ground truth among the runs.
    max_error_mm: Option<f64>,
}

pub fn run(args: &Args) -> Result<(), Failure> {
    if let Some(host) = &args.robot {
        return super::calibrate_robot::run(host, &args.job, &args.robot_options);
    }
    check_trace_path(
        &args.job,
        &[("--scenario", std::path::Path::new(&args.scenario))],
    )?;
    let scenario = Scenario::load(&args.scenario).map_err(|e| Failure::BadInput(e.to_string()))?;
    let fault_arg = parse_fault(&args.fault).map_err(Failure::BadInput)?;
    let settings = CalibrationSettings {
        estimator: args.job.estimator.into(),
        ..CalibrationSettings::default()
    };
    let name = scenario.name.clone();
    let max_runs = crate::workflow::repeat::MAX_RUNS;
    if !(1..=max_runs).contains(&args.repeat) {
        return Err(Failure::BadInput(format!(
            "--repeat {}: a repeat study runs 1 to {max_runs} calibrations; for more, run several studies",
            args.repeat
        )));
    }
    let mut recorder = args.job.history.recorder([
        &format!("virtual cell {name}"),
        "virtual sensor",
        "virtual tool",
    ])?;
    let ids = recorder.ids.clone();
    let mut cell =
        VirtualCell::commission_recorded(scenario, args.seed, settings, &mut recorder, &ids)
            .map_err(|e| Failure::Procedure(e.to_string()))?;
    let fault = match fault_arg {
        FaultChoice::Given(fault) => Some(fault),
        FaultChoice::None => None,
        FaultChoice::Random => Some(cell.technician.random_fault()),
    };
    let kind = if args.job.check {
        CalibrationKind::Check
    } else {
        CalibrationKind::Full
    };
    let reference_tcf = cell.reference.flange_from_tool;
    // One calibration, or a repeat study whose first calibration is the one printed.
    let (result, trace, truth, study) =
        if args.repeat > 1 {
            let total = args.repeat;
            let show = !args.job.json && total >= 20;
            let repeat = cell.repeat_study(
                fault,
                kind,
                reference_tcf,
                total,
                |done| {
                    // Long studies say how far they are (stderr: stdout stays the result).
                    if show && (done % 10 == 0 || done == total) {
                        eprint!("\rrepeat study: {done}/{total} calibrations");
                        if done == total {
                            eprintln!();
                        }
                    }
                },
                &mut recorder,
                &ids,
            );
            let study = repeat.run.study;
            let first = study.results.first().cloned().unwrap_or(Err(
                crate::procedure::ProcedureError::Setup("the study ran no calibration".into()),
            ));
            (first, repeat.run.trace, repeat.truth, Some(study))
        } else {
            let run = cell.recalibrate_recorded(fault, kind, reference_tcf, &mut recorder, &ids);
            (run.result, run.trace, run.truth, None)
        };
    let report = result.as_ref().ok().map(CalibrationReport::new);
    let repeat_study = study.as_ref().map(|study| {
        let results = &study.results;
        RepeatReport {
            runs: results.len(),
            succeeded: results.iter().filter(|r| r.is_ok()).count(),
            repeatability_mm: study.repeatability_mm,
            pose_lsq_repeatability_mm: study.pose_lsq_repeatability_mm,
            timing_repeatability_mm: study.timing_repeatability_mm,
            max_error_mm: results
                .iter()
                .filter_map(|r| r.as_ref().ok())
                .map(|r| TcfDeviation::between(&r.flange_from_tool, &truth).position_mm)
                .reduce(f64::max),
        }
    });
    if let (Some(path), Some(trace)) = (&args.job.trace, &trace) {
        trace
            .write(path)
            .map_err(|e| Failure::Procedure(e.to_string()))?;
    }
    let error_of =
        |f: Option<&nalgebra::Isometry3<f64>>| f.map(|f| TcfDeviation::between(f, &truth).into());
    let applied = result.as_ref().ok();
    let job = JobReport {
        scenario: name,
        seed: args.seed,
        commissioning: SensorFrameReport::new(
            &cell.commissioning.points,
            &cell.commissioning.frame,
            &cell.commissioning.perpendicularity,
        ),
        pin_detection_height_mm: cell.commissioning.pin_detection_height_mm,
        reference: CalibrationReport::new(&cell.reference),
        fault,
        recalibration: report,
        recalibration_error: result.as_ref().err().map(|e| e.to_string()),
        repeat_study,
        ground_truth: GroundTruthReport {
            true_tcf: TcfReport::new(&truth),
            applied_error: error_of(applied.map(|r| &r.flange_from_tool)),
            pose_lsq_error: error_of(
                applied
                    .and_then(|r| r.pose_lsq.as_ref())
                    .map(|e| &e.flange_from_tool),
            ),
            timing_error: error_of(
                applied
                    .and_then(|r| r.timing.as_ref())
                    .map(|e| &e.flange_from_tool),
            ),
        },
    };
    if args.job.json {
        let text =
            serde_json::to_string_pretty(&job).map_err(|e| Failure::Procedure(e.to_string()))?;
        super::print_out(&format!("{text}\n"));
    } else {
        super::print_out(&job_table(&job));
    }
    recorder.send_waiting();
    recorder.finish()?;
    match &result {
        Ok(_) => Ok(()),
        Err(error) => Err(Failure::Procedure(format!(
            "the recalibration failed: {error}"
        ))),
    }
}

fn job_table(job: &JobReport) -> String {
    let mut out = format!(
        "Virtual cell: scenario {}, seed {}\n\n",
        job.scenario, job.seed
    );
    out += "== Sensor commissioning\n";
    out += &job.commissioning.table();
    out += &format!(
        "  {:<28}X {:.4} mm, Y {:.4} mm\n\n",
        "pin detection height", job.pin_detection_height_mm[0], job.pin_detection_height_mm[1]
    );
    out += "== Reference tool\n";
    out += &job.reference.table();
    out += "\n== Fault applied to the tool\n";
    match &job.fault {
        Some(f) => {
            out += &format!(
                "  lateral offset {:.3}, {:.3} mm, tilt {:.3}° toward {:.1}°, length change {:.3} mm\n\n",
                f.lateral_offset_mm[0],
                f.lateral_offset_mm[1],
                f.tilt_deg,
                f.tilt_azimuth_deg,
                f.length_change_mm
            );
        }
        None => out += "  none\n\n",
    }
    out += "== Recalibration\n";
    match (&job.recalibration, &job.recalibration_error) {
        (Some(report), _) => out += &report.table(),
        (None, Some(error)) => out += &format!("  failed: {error}\n"),
        _ => {}
    }
    if let Some(study) = &job.repeat_study {
        out += &format!(
            "\n== Repeat study: {} calibrations of the same tool state, {} succeeded\n",
            study.runs, study.succeeded
        );
        for (name, value) in [
            ("repeatability (applied)", study.repeatability_mm),
            ("repeatability, pose LSQ", study.pose_lsq_repeatability_mm),
            ("repeatability, timing", study.timing_repeatability_mm),
            ("largest error vs truth", study.max_error_mm),
        ] {
            match value {
                Some(v) => out += &format!("  {name:<30}{v:.4} mm\n"),
                None => out += &format!("  {name:<30}needs two results\n"),
            }
        }
    }
    out += "\n== Against the ground truth (simulation only)\n";
    let g = &job.ground_truth;
    out += &format!(
        "  {:<30}{:>10.4} {:>10.4} {:>10.4}\n",
        "true TCP (mm)",
        g.true_tcf.position_mm[0],
        g.true_tcf.position_mm[1],
        g.true_tcf.position_mm[2]
    );
    for (name, error) in [
        ("error of the applied result", &g.applied_error),
        ("error, pose least squares", &g.pose_lsq_error),
        ("error, timing", &g.timing_error),
    ] {
        match error {
            Some(e) => out += &format!("  {name:<30}{:.4} mm, {:.4}°\n", e.position_mm, e.axis_deg),
            None => out += &format!("  {name:<30}no result\n"),
        }
    }
    out
}
