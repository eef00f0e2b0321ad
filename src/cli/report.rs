//! `tcfcal report --session FILE --out REPORT.pdf [--trace FILE] [--db PATH]`: the
//! commissioning report of a saved session, with its tool's calibrations from the history, as
//! a PDF to print and sign. Exit status 2 for an unusable session or
//! trace, 1 when the PDF cannot be written; either way no file is left at `--out`.

use std::path::PathBuf;

use super::Failure;
use crate::files::trace::TraceFile;
use crate::history::{Filter, Location};
use crate::report::{self, ReportError, ReportInput};
use crate::session::SessionFile;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The session file the app saved ("Save session..." in its top bar); sections without data
    /// say in the report what is missing
    #[arg(long, value_name = "FILE")]
    session: PathBuf,
    /// Where to write the PDF (replaced whole; a failed write leaves no half file)
    #[arg(long, value_name = "REPORT.pdf")]
    out: PathBuf,
    /// A run trace (saved on screen 6 or with `calibrate --trace`) for the beam-signal and
    /// beam-plane plots
    #[arg(long, value_name = "FILE")]
    trace: Option<PathBuf>,
    /// The history to take the session's tool's dated calibrations and drift from: a file
    /// (default: history.sqlite in the platform's data folder, when there is one) or a plant
    /// history's postgresql:// URI (the session's cell and tool, recorded on any laptop);
    /// without --trace, the latest recorded calibration's trace gives the plots
    #[arg(long, value_name = "PATH|URI", conflicts_with = "no_history")]
    db: Option<std::ffi::OsString>,
    /// Only what the session holds: no history
    #[arg(long)]
    no_history: bool,
}

pub fn run(args: &Args) -> Result<(), Failure> {
    // The PDF never replaces an input, whatever name it is given under.
    let mut inputs: Vec<(&str, &std::path::Path)> = vec![("--session", &args.session)];
    if let Some(trace) = &args.trace {
        inputs.push(("--trace", trace));
    }
    let location = super::history::location(&args.db)?;
    if let Some(Location::Laptop(db)) = &location {
        inputs.push(("--db", db));
    }
    crate::files::refuse_output_over_input("--out", &args.out, &inputs)
        .map_err(Failure::BadInput)?;
    crate::files::check_output("--out", &args.out).map_err(Failure::BadInput)?;
    let session = SessionFile::read(&args.session).map_err(|e| Failure::BadInput(e.to_string()))?;
    let trace = match &args.trace {
        Some(path) => Some(TraceFile::read(path).map_err(|e| Failure::BadInput(e.to_string()))?),
        None => None,
    };
    let mut input = ReportInput::from_session(&session, trace, &args.session.display().to_string())
        .map_err(|e| Failure::BadInput(e.to_string()))?;
    let history = match (location, args.no_history) {
        (_, true) => None,
        (Some(Location::Laptop(path)), false) if !path.exists() => {
            return Err(Failure::BadInput(format!(
                "no history at {}: give the history file the runs were recorded in, or --no-history",
                path.display()
            )));
        }
        (Some(location), false) => Some(location),
        // The platform's history, if this machine has recorded anything.
        (None, false) => crate::history::default_path()
            .filter(|p| p.is_file())
            .map(Location::Laptop),
    };
    if let Some(location) = history {
        // Read only: the report never creates, migrates or writes the history.
        let mut store = crate::history::store::open_to_read(&location)
            .map_err(|e| Failure::BadInput(e.to_string()))?;
        let mut filter = Filter::tool(session.identifiers.tool.clone());
        if store.is_plant() {
            // In the plant, tools of the same name stand in many cells.
            filter.cell = Some(session.identifiers.cell.clone());
        }
        let mut entries = store
            .entries(&filter)
            .map_err(|e| Failure::BadInput(e.to_string()))?;
        if let Location::Laptop(path) = &location {
            crate::files::refuse_output_over_input("--out", &args.out, &[("the history", path)])
                .map_err(Failure::BadInput)?;
        }
        // The newest calibration's trace from the plant, fetched for the plots.
        if store.is_plant()
            && input.last_trace.is_none()
            && let Some(cache) = crate::files::data_folder().map(|d| d.join("plant-traces"))
            && let Some(newest) = entries.iter_mut().rev().find(|e| {
                e.trace_in_plant && crate::report::ReportCalibration::of_entry(e).is_some()
            })
        {
            match store.trace_file(newest, &cache) {
                Ok(path) => newest.trace = Some(path),
                Err(e) => eprintln!("tcfcal: the report has no run plots: {e}"),
            }
        }
        for entry in &entries {
            if let Some(trace) = &entry.trace {
                crate::files::refuse_output_over_input(
                    "--out",
                    &args.out,
                    &[("a recorded run's trace", trace)],
                )
                .map_err(Failure::BadInput)?;
            }
        }
        input.add_history(&entries, &store.shown());
    }
    report::write(&input, &args.out).map_err(|e| match e {
        ReportError::Write(e) => Failure::Procedure(e.to_string()),
        other => Failure::BadInput(other.to_string()),
    })?;
    let missing = missing_parts(&input);
    let mut text = format!("wrote {}\n", args.out.display());
    if !missing.is_empty() {
        text += &format!("the report says what is missing: {}\n", missing.join(", "));
    }
    super::print_out(&text);
    Ok(())
}

/// What the report could not fill, in words (also printed by the command).
fn missing_parts(input: &ReportInput) -> Vec<String> {
    let mut missing: Vec<String> = input
        .identifiers
        .missing()
        .into_iter()
        .map(String::from)
        .collect();
    if input.commissioning.is_none() {
        missing.push("sensor commissioning".into());
    }
    if input.reference.is_none() {
        missing.push("reference tool".into());
    }
    if input.calibrations.is_empty() {
        missing.push("calibrations".into());
    }
    if input.last_trace.is_none() {
        missing.push("run trace (plots)".into());
    }
    missing
}
