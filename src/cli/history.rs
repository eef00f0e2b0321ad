//! `tcfcal history`: the recorded runs as a table or JSON, and the options every recording
//! command shares (`--db`, `--no-history`, `--cell`, `--sensor`, `--tool`).

use std::path::PathBuf;

use serde::Serialize;

use super::Failure;
use crate::app::Identifiers;
use crate::files::results::{DeviationReport, TcfReport, num};
use crate::history::{Entry, EntryKind, Filter, HistoryDb, TraceState};
use crate::workflow::{NotRecorded, RunRecord, RunRecorder};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Only the runs of this tool
    #[arg(long, value_name = "ID")]
    tool: Option<String>,
    /// Only runs of this kind: commissioning, reference, calibration, check, repeat
    #[arg(long, value_name = "K")]
    kind: Option<String>,
    /// Only the runs of this cell
    #[arg(long, value_name = "ID")]
    cell: Option<String>,
    /// Print JSON instead of a table
    #[arg(long)]
    json: bool,
    /// The history database (default: history.sqlite in the platform's data folder)
    #[arg(long, value_name = "PATH")]
    db: Option<PathBuf>,
}

/// Where a recording command keeps its runs and under which names.
#[derive(Debug, clap::Args)]
#[command(next_help_heading = "History")]
pub struct RecordArgs {
    /// The history database (default: history.sqlite in the platform's data folder)
    #[arg(long, value_name = "PATH", conflicts_with = "no_history")]
    db: Option<PathBuf>,
    /// Do not record this run in the history (demos, experiments)
    #[arg(long)]
    no_history: bool,
    /// The robot cell's name in the history [default: "virtual cell <scenario>", or the
    /// robot's address]
    #[arg(long, value_name = "ID")]
    cell: Option<String>,
    /// The sensor's name in the history [default: "virtual sensor", or "sensor"]
    #[arg(long, value_name = "ID")]
    sensor: Option<String>,
    /// The tool's name in the history [default: "virtual tool", or "tool"]
    #[arg(long, value_name = "ID")]
    tool: Option<String>,
}

/// The history a command records into, opened before the run so a refused file stops the
/// command before the robot moves.
pub struct Recorder {
    db: Option<HistoryDb>,
    pub ids: Identifiers,
    /// The first run the history did not keep.
    not_recorded: Option<NotRecorded>,
}

fn open(db: &Option<PathBuf>) -> Result<HistoryDb, Failure> {
    match db {
        Some(path) => HistoryDb::open(path),
        None => HistoryDb::open_default(),
    }
    .map_err(|e| Failure::BadInput(e.to_string()))
}

impl RecordArgs {
    /// The history file this command records into (`None` with `--no-history`).
    pub fn db_path(&self) -> Option<PathBuf> {
        if self.no_history {
            return None;
        }
        self.db.clone().or_else(crate::history::default_path)
    }

    /// Opens the history (unless `--no-history`) with the names given or these defaults.
    pub fn recorder(&self, defaults: [&str; 3]) -> Result<Recorder, Failure> {
        let pick = |given: &Option<String>, default: &str| {
            given
                .clone()
                .filter(|v| !v.trim().is_empty())
                .unwrap_or_else(|| default.to_owned())
        };
        let ids = Identifiers {
            cell: pick(&self.cell, defaults[0]),
            sensor: pick(&self.sensor, defaults[1]),
            tool: pick(&self.tool, defaults[2]),
        };
        let db = if self.no_history {
            None
        } else {
            Some(open(&self.db)?)
        };
        Ok(Recorder {
            db,
            ids,
            not_recorded: None,
        })
    }
}

impl Recorder {
    /// Ends the command's recording: a run the history did not keep ends the command with
    /// status 1 after its result was printed.
    pub fn finish(&self) -> Result<(), Failure> {
        match &self.not_recorded {
            Some(why) => Err(Failure::Procedure(why.to_string())),
            None => Ok(()),
        }
    }
}

impl RunRecorder for Recorder {
    /// Records a run (stamped now) with its trace; the first failure is kept for
    /// [`Recorder::finish`] and the job goes on.
    fn record(
        &mut self,
        run: &RunRecord,
        trace: Option<&crate::files::trace::TraceFile>,
    ) -> Result<(), NotRecorded> {
        let Some(db) = &mut self.db else {
            return Ok(());
        };
        let Some(entry) = Entry::of_run(run, crate::history::now_unix_s()) else {
            return Ok(());
        };
        let outcome = db
            .record(&entry, trace)
            .map(|_| ())
            .map_err(|e| NotRecorded(e.to_string()));
        if let Err(why) = &outcome {
            self.not_recorded.get_or_insert_with(|| why.clone());
        }
        outcome
    }
}

/// One row as `--json` prints it.
#[derive(Debug, Serialize)]
struct EntryJson {
    kind: EntryKind,
    /// RFC 3339, UTC.
    time: String,
    time_unix_s: i64,
    cell: String,
    sensor: String,
    tool: String,
    estimator: Option<&'static str>,
    tcf: Option<TcfReport>,
    deviation_from_reference: Option<DeviationReport>,
    /// The change from the TCF in use then, which the verdict judged (none in older rows).
    change_from_current: Option<DeviationReport>,
    tolerance: Option<DeviationReport>,
    verdict: crate::history::Verdict,
    #[serde(skip_serializing_if = "Option::is_none")]
    repeat_runs: Option<u32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    repeatability_mm: Option<f64>,
    note: String,
    /// Why the run failed (verdict "failed").
    #[serde(skip_serializing_if = "Option::is_none")]
    error: Option<String>,
    trace: Option<PathBuf>,
    /// The trace file was moved or deleted since the run.
    trace_missing: bool,
    software: String,
}

fn pair(a: Option<f64>, b: Option<f64>) -> Option<DeviationReport> {
    Some(DeviationReport {
        position_mm: a?,
        axis_deg: b?,
    })
}

impl EntryJson {
    fn new(e: &Entry) -> Self {
        EntryJson {
            kind: e.kind,
            time: e.time_rfc3339(),
            time_unix_s: e.time_unix_s,
            cell: e.cell.clone(),
            sensor: e.sensor.clone(),
            tool: e.tool.clone(),
            estimator: e.estimator.map(crate::procedure::Estimator::key),
            tcf: e.flange_from_tool.as_ref().map(TcfReport::new),
            deviation_from_reference: pair(e.deviation_position_mm, e.deviation_axis_deg),
            change_from_current: pair(e.change_position_mm, e.change_axis_deg),
            tolerance: pair(e.tolerance_mm, e.tolerance_deg),
            verdict: e.verdict,
            repeat_runs: e.repeat_runs,
            repeatability_mm: e.repeatability_mm,
            note: e.note.clone(),
            error: e.error.clone(),
            trace: e.trace.clone(),
            trace_missing: matches!(e.trace_state(), TraceState::Missing(_)),
            software: e.software.clone(),
        }
    }
}

/// The readable table of rows.
pub fn table(entries: &[Entry]) -> String {
    // Δref: from the reference (the tool's drift); Δuse: from the TCF in use then, which the
    // verdict judged against the tolerance.
    let mut out = format!(
        "{:<21} {:<20} {:<13} {:<9} {:>28}  {:>16}  {:>16}  {:<8} trace\n",
        "time (UTC)",
        "tool",
        "kind",
        "estimator",
        "TCP x, y, z (mm)",
        "Δref mm  Δref °",
        "Δuse mm  Δuse °",
        "verdict"
    );
    for e in entries {
        let tcp = e
            .flange_from_tool
            .map(|p| {
                let t = p.translation.vector;
                format!("{} {} {}", num(t.x, 9, 3), num(t.y, 9, 3), num(t.z, 9, 3))
            })
            .unwrap_or_else(|| "-".into());
        let pair = |p: Option<f64>, a: Option<f64>| match (p, a) {
            (Some(p), Some(a)) => format!("{} {}", num(p, 7, 4), num(a, 8, 4)),
            _ => "-".into(),
        };
        let deviation = pair(e.deviation_position_mm, e.deviation_axis_deg);
        let change = pair(e.change_position_mm, e.change_axis_deg);
        let trace = match e.trace_state() {
            TraceState::None => "-".to_owned(),
            TraceState::Present(p) => p.display().to_string(),
            TraceState::Missing(p) => format!("missing: {}", p.display()),
        };
        let mut tool: String = e.tool.chars().take(20).collect();
        if tool.is_empty() {
            tool = "(unnamed)".into();
        }
        out += &format!(
            "{:<21} {:<20} {:<13} {:<9} {:>28}  {:>16}  {:>16}  {:<8} {}\n",
            e.time_rfc3339(),
            tool,
            e.kind.name(),
            e.estimator.map_or("-", |x| x.short_name()),
            tcp,
            deviation,
            change,
            e.verdict.name(),
            trace
        );
        if let Some(error) = &e.error {
            out += &format!("{:<21} failed: {error}\n", "");
        }
        if let Some(r) = e.repeatability_mm {
            out += &format!(
                "{:<21} repeatability {r:.4} mm over {} runs\n",
                "",
                e.repeat_runs.unwrap_or(0)
            );
        }
    }
    if entries.is_empty() {
        out += "(no runs recorded)\n";
    }
    out
}

pub fn run(args: &Args) -> Result<(), Failure> {
    let kind = match &args.kind {
        None => None,
        Some(name) => Some(EntryKind::from_name(name).ok_or_else(|| {
            Failure::BadInput(format!(
                "--kind {name}: use commissioning, reference, calibration, check or repeat"
            ))
        })?),
    };
    // Reading a history never creates one: a mistyped --db is said, not made.
    let db = match &args.db {
        Some(path) => HistoryDb::open_read_only(path),
        None => match crate::history::default_path() {
            Some(path) if !path.exists() => {
                super::print_out(&format!(
                    "History {}\n\n(no runs recorded: nothing has been recorded on this machine yet)\n",
                    path.display()
                ));
                return Ok(());
            }
            Some(path) => HistoryDb::open_read_only(&path),
            None => HistoryDb::open_default(),
        },
    }
    .map_err(|e| Failure::BadInput(e.to_string()))?;
    let filter = Filter {
        tool: args.tool.clone(),
        cell: args.cell.clone(),
        kind,
    };
    let entries = db
        .entries(&filter)
        .map_err(|e| Failure::Procedure(e.to_string()))?;
    if args.json {
        let rows: Vec<EntryJson> = entries.iter().map(EntryJson::new).collect();
        let text =
            serde_json::to_string_pretty(&rows).map_err(|e| Failure::Procedure(e.to_string()))?;
        super::print_out(&format!("{text}\n"));
    } else {
        super::print_out(&format!(
            "History {}\n\n{}",
            db.path().display(),
            table(&entries)
        ));
    }
    Ok(())
}
