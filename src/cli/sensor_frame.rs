//! `tcfcal sensor-frame FILE [--json]`: the sensor frame and the perpendicularity check from
//! a jog-points file.

use std::path::PathBuf;

use super::Failure;
use crate::files::jog_points::JogPoints;
use crate::files::results::SensorFrameReport;
use crate::geometry::{PerpendicularityTolerance, SensorFrame, check_perpendicularity};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Jog-points file (JSON, see docs/formats.md)
    file: PathBuf,
    /// Print JSON instead of a table
    #[arg(long)]
    json: bool,
    /// Largest acceptable |ΔE| without the oblique correction, mm
    #[arg(long, default_value_t = PerpendicularityTolerance::default().delta_e_mm)]
    tolerance_mm: f64,
    /// Half-width of the working offset range around the sensor origin, mm
    #[arg(long, default_value_t = PerpendicularityTolerance::default().offset_range_mm)]
    offset_range_mm: f64,
}

pub fn run(args: &Args) -> Result<(), Failure> {
    use crate::procedure::plausible as p;
    p::DELTA_E_MM
        .check_named("--tolerance-mm", args.tolerance_mm)
        .map_err(Failure::BadInput)?;
    p::OFFSET_RANGE_MM
        .check_named("--offset-range-mm", args.offset_range_mm)
        .map_err(Failure::BadInput)?;
    let jog_points = JogPoints::read(&args.file).map_err(|e| Failure::BadInput(e.to_string()))?;
    let file = args.file.display();
    let points = jog_points
        .beam_points()
        .map_err(|(name, e)| Failure::BadInput(format!("{file}: field `{name}`: {e}")))?;
    let frame =
        SensorFrame::from_points(&points).map_err(|e| Failure::BadInput(format!("{file}: {e}")))?;
    let tolerance = PerpendicularityTolerance {
        delta_e_mm: args.tolerance_mm,
        offset_range_mm: args.offset_range_mm,
        ..PerpendicularityTolerance::default()
    };
    let check = check_perpendicularity(&frame, &tolerance)
        .map_err(|e| Failure::BadInput(format!("option: {e}")))?;
    let report = SensorFrameReport::new(&points, &frame, &check);
    if args.json {
        let text = serde_json::to_string_pretty(&report)
            .map_err(|e| Failure::BadInput(format!("cannot format the report: {e}")))?;
        super::print_out(&format!("{text}\n"));
    } else {
        super::print_out(&report.table());
    }
    Ok(())
}
