//! `tcfcal history`: the recorded runs as a table or JSON (of this laptop or of the plant),
//! the plant overview, `history init` and `history sync` for a plant history, and the options
//! every recording command shares (`--db`, `--no-history`, `--cell`, `--sensor`, `--tool`).

use std::ffi::OsString;
use std::path::PathBuf;

use serde::Serialize;

use super::Failure;
use crate::app::Identifiers;
use crate::files::results::{DeviationReport, TcfReport, num};
use crate::history::plant::PlantHistory;
use crate::history::recording::{Recording, Synced};
use crate::history::{Entry, EntryKind, Filter, HistoryDb, Location, OverviewRow, TraceState};
use crate::workflow::{NotRecorded, RunRecord, RunRecorder};

#[derive(Debug, clap::Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct Args {
    #[command(subcommand)]
    action: Option<Action>,
    #[command(flatten)]
    list: ListArgs,
}

#[derive(Debug, clap::Subcommand)]
enum Action {
    /// Create or migrate a plant history's schema and its roles (tcfcal_technician,
    /// tcfcal_viewer); run once by the database's owner (docs/plant-history.md)
    Init {
        /// The plant history: postgresql://OWNER@HOST:PORT/DATABASE?sslmode=verify-full
        #[arg(long, value_name = "URI")]
        db: OsString,
    },
    /// Send the runs waiting on this laptop to the plant history (each arrives once)
    Sync {
        /// The plant history: postgresql://USER@HOST:PORT/DATABASE?sslmode=verify-full
        #[arg(long, value_name = "URI")]
        db: OsString,
    },
}

#[derive(Debug, clap::Args)]
struct ListArgs {
    /// Only the runs of this tool
    #[arg(long, value_name = "ID")]
    tool: Option<String>,
    /// Only runs of this kind: commissioning, reference, calibration, check, repeat
    #[arg(long, value_name = "K")]
    kind: Option<String>,
    /// Only the runs of this cell
    #[arg(long, value_name = "ID")]
    cell: Option<String>,
    /// Only the runs with this sensor
    #[arg(long, value_name = "ID")]
    sensor: Option<String>,
    /// Only runs at or after this instant (UTC): 2026-12-13 or 2026-12-13T12:05Z
    #[arg(long, value_name = "DATE")]
    since: Option<String>,
    /// Only runs before this instant (UTC)
    #[arg(long, value_name = "DATE")]
    until: Option<String>,
    /// Only the newest N of the matching runs
    #[arg(long, value_name = "N")]
    last: Option<usize>,
    /// Every cell and tool with its last calibration, last check and verdict, drift and
    /// days since checked, most urgent first (instead of the runs)
    #[arg(long)]
    overview: bool,
    /// Print JSON instead of a table
    #[arg(long)]
    json: bool,
    /// The history: a file (default: history.sqlite in the platform's data folder) or a plant
    /// history's postgresql:// URI
    #[arg(long, value_name = "PATH|URI")]
    db: Option<OsString>,
}

/// Where a recording command keeps its runs and under which names.
#[derive(Debug, clap::Args)]
#[command(next_help_heading = "History")]
pub struct RecordArgs {
    /// The history: a file (default: history.sqlite in the platform's data folder), or a
    /// plant history's postgresql:// URI (runs are kept in this laptop's history first, then
    /// sent; password from PGPASSWORD or ~/.pgpass)
    #[arg(long, value_name = "PATH|URI", conflicts_with = "no_history")]
    db: Option<OsString>,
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
    recording: Option<Recording>,
    pub ids: Identifiers,
    /// The first run the history did not keep.
    not_recorded: Option<NotRecorded>,
}

/// `--db`'s value as a location (a plant URI is checked here, before anything runs).
pub fn location(db: &Option<OsString>) -> Result<Option<Location>, Failure> {
    db.as_ref()
        .map(|value| Location::parse(value).map_err(Failure::BadInput))
        .transpose()
}

/// The laptop history a location records into: the file, or for a plant history this
/// laptop's default history.
fn laptop_path(location: &Option<Location>) -> Option<PathBuf> {
    match location {
        Some(Location::Laptop(path)) => Some(path.clone()),
        Some(Location::Plant(_)) | None => crate::history::default_path(),
    }
}

impl RecordArgs {
    /// The laptop history file this command records into (`None` with `--no-history`).
    pub fn db_path(&self) -> Option<PathBuf> {
        if self.no_history {
            return None;
        }
        laptop_path(&location(&self.db).ok().flatten())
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
        if self.no_history {
            return Ok(Recorder {
                recording: None,
                ids,
                not_recorded: None,
            });
        }
        let location = match location(&self.db)? {
            Some(location) => location,
            None => Location::Laptop(
                crate::history::default_path().ok_or_else(|| Failure::BadInput(no_home()))?,
            ),
        };
        let recording = Recording::open(&location).map_err(|e| Failure::BadInput(e.to_string()))?;
        say_leftovers(&recording);
        if let Some(why) = recording.plant_unreachable() {
            eprintln!(
                "tcfcal: the plant history cannot be reached now, so this run will wait on this laptop and be sent later: {why}"
            );
        }
        Ok(Recorder {
            recording: Some(recording),
            ids,
            not_recorded: None,
        })
    }
}

fn no_home() -> String {
    "no home folder is set (HOME, XDG_DATA_HOME or APPDATA): choose the history with --db".into()
}

/// Tells what a killed run left in the trace folder.
fn say_leftovers(recording: &Recording) {
    let Ok(found) = recording.leftovers() else {
        return;
    };
    if !found.removed.is_empty() {
        eprintln!(
            "tcfcal: removed {} file(s) that killed runs left in the trace folder (empty or half written): {}",
            found.removed.len(),
            names(&found.removed)
        );
    }
    if !found.unrecorded.is_empty() {
        eprintln!(
            "tcfcal: {} trace(s) in the trace folder belong to no recorded run (a run killed before it was recorded); kept: {}",
            found.unrecorded.len(),
            names(&found.unrecorded)
        );
    }
}

fn names(paths: &[PathBuf]) -> String {
    let shown: Vec<String> = paths
        .iter()
        .take(5)
        .map(|p| p.display().to_string())
        .collect();
    let more = paths.len().saturating_sub(5);
    if more > 0 {
        format!("{} and {more} more", shown.join(", "))
    } else {
        shown.join(", ")
    }
}

impl Recorder {
    /// Ends the command's recording: a run that could not be kept at all ends the command
    /// with status 1 after its result was printed.
    pub fn finish(&self) -> Result<(), Failure> {
        match &self.not_recorded {
            Some(why) => Err(Failure::Procedure(why.to_string())),
            None => Ok(()),
        }
    }

    /// After the job's own runs: records and sends what waited from earlier runs.
    pub fn send_waiting(&mut self) {
        let Some(recording) = &mut self.recording else {
            return;
        };
        let say = |text: &str| eprintln!("tcfcal: {text}");
        let synced = recording.send_waiting(&say);
        if synced.recorded + synced.sent > 0 {
            eprintln!("tcfcal: {}", synced_text(&synced, recording));
        }
    }
}

impl RunRecorder for Recorder {
    /// Records a run (stamped now) with its trace. A run that must wait (the history busy,
    /// the plant unreachable) is kept on this laptop and said; a run that could not be kept
    /// at all is kept for [`Recorder::finish`] and the job goes on.
    fn record(
        &mut self,
        run: &RunRecord,
        trace: Option<&crate::files::trace::TraceFile>,
    ) -> Result<(), NotRecorded> {
        let Some(recording) = &mut self.recording else {
            return Ok(());
        };
        let Some(entry) = Entry::of_run(run, crate::history::now_unix_s()) else {
            return Ok(());
        };
        let say = |text: &str| eprintln!("tcfcal: {text}");
        match recording.record(&entry, trace, &say) {
            Ok(recorded) => {
                if let Some(text) =
                    recorded.message(recording.laptop_path(), recording.plant_shown().as_deref())
                {
                    eprintln!("tcfcal: {text}");
                }
                Ok(())
            }
            Err(e) => {
                let why = NotRecorded(e.to_string());
                self.not_recorded.get_or_insert_with(|| why.clone());
                Err(why)
            }
        }
    }
}

fn synced_text(synced: &Synced, recording: &Recording) -> String {
    let mut parts = Vec::new();
    if synced.recorded > 0 {
        parts.push(format!(
            "{} waiting run(s) recorded in {}",
            synced.recorded,
            recording.laptop_path().display()
        ));
    }
    if let Some(plant) = recording.plant_shown() {
        parts.push(format!(
            "{} run(s) sent to the plant history {plant}{}",
            synced.sent,
            if synced.already_there > 0 {
                format!(" ({} it had already)", synced.already_there)
            } else {
                String::new()
            }
        ));
    }
    if synced.still_waiting > 0 {
        parts.push(format!(
            "{} still waiting on this laptop: {}",
            synced.still_waiting,
            synced.why.as_deref().unwrap_or("")
        ));
    }
    for (file, why) in &synced.unreadable {
        parts.push(format!(
            "{} cannot be read ({why}); left where it is",
            file.display()
        ));
    }
    parts.join("; ")
}

/// One row as `--json` prints it.
#[derive(Debug, Serialize)]
struct EntryJson {
    run_id: Option<String>,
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
    /// The plant history holds the run's trace.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    trace_in_plant: bool,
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
            run_id: e.run_id.as_ref().map(|r| r.to_string()),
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
            trace_in_plant: e.trace_in_plant,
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
            TraceState::InPlant => "in the plant history".to_owned(),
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
    match &args.action {
        Some(Action::Init { db }) => init(db),
        Some(Action::Sync { db }) => sync(db),
        None => list(&args.list),
    }
}

fn plant_location(
    db: &OsString,
    what: &str,
) -> Result<crate::history::plant::PlantTarget, Failure> {
    match Location::parse(db).map_err(Failure::BadInput)? {
        Location::Plant(target) => Ok(target),
        Location::Laptop(path) => Err(Failure::BadInput(format!(
            "history {what} --db {}: give a plant history's postgresql:// URI (a laptop history file needs no {what})",
            path.display()
        ))),
    }
}

fn init(db: &OsString) -> Result<(), Failure> {
    let target = plant_location(db, "init")?;
    let done = PlantHistory::init(&target).map_err(|e| Failure::BadInput(e.to_string()))?;
    let what = if done.from_version == done.to_version {
        format!(
            "already at schema version {}: nothing to migrate",
            done.to_version
        )
    } else if done.from_version == 0 {
        format!("created, schema version {}", done.to_version)
    } else {
        format!(
            "migrated from schema version {} to {}",
            done.from_version, done.to_version
        )
    };
    super::print_out(&format!(
        "Plant history {}: {what}; the roles tcfcal_technician (adds runs, reads) and tcfcal_viewer (reads) are granted their rights.\nAdd people with: CREATE ROLE alice LOGIN PASSWORD '...' IN ROLE tcfcal_technician; (docs/plant-history.md)\n",
        target.shown()
    ));
    Ok(())
}

fn sync(db: &OsString) -> Result<(), Failure> {
    let target = plant_location(db, "sync")?;
    let shown = target.shown();
    let mut recording =
        Recording::open(&Location::Plant(target)).map_err(|e| Failure::BadInput(e.to_string()))?;
    say_leftovers(&recording);
    let say = |text: &str| eprintln!("tcfcal: {text}");
    let synced = recording.send_waiting(&say);
    super::print_out(&format!("{}\n", synced_text(&synced, &recording)));
    if synced.still_waiting > 0 {
        return Err(Failure::Procedure(format!(
            "{} run(s) still wait on this laptop for the plant history {shown}; run `tcfcal history sync` again once it can be reached",
            synced.still_waiting
        )));
    }
    Ok(())
}

fn filter_of(args: &ListArgs) -> Result<Filter, Failure> {
    let kind = match &args.kind {
        None => None,
        Some(name) => Some(EntryKind::from_name(name).ok_or_else(|| {
            Failure::BadInput(format!(
                "--kind {name}: use commissioning, reference, calibration, check or repeat"
            ))
        })?),
    };
    let instant = |option: &str, value: &Option<String>| -> Result<Option<i64>, Failure> {
        value
            .as_ref()
            .map(|text| {
                crate::history::time::parse_utc(text).ok_or_else(|| {
                    Failure::BadInput(format!(
                        "{option} {text}: write a UTC date as 2026-12-13 or 2026-12-13T12:05Z"
                    ))
                })
            })
            .transpose()
    };
    Ok(Filter {
        tool: args.tool.clone(),
        cell: args.cell.clone(),
        sensor: args.sensor.clone(),
        kind,
        since_unix_s: instant("--since", &args.since)?,
        until_unix_s: instant("--until", &args.until)?,
        newest: args.last,
    })
}

fn list(args: &ListArgs) -> Result<(), Failure> {
    let filter = filter_of(args)?;
    let location = match location(&args.db)? {
        Some(location) => location,
        None => match crate::history::default_path() {
            Some(path) if !path.exists() => {
                super::print_out(&format!(
                    "History {}\n\n(no runs recorded: nothing has been recorded on this machine yet)\n",
                    path.display()
                ));
                return Ok(());
            }
            Some(path) => Location::Laptop(path),
            None => return Err(Failure::BadInput(no_home())),
        },
    };
    // Runs that waited for a busy laptop history are recorded now, if it can be written.
    if let Location::Laptop(path) = &location {
        record_waiting(path);
    }
    let mut store = crate::history::store::open_to_read(&location)
        .map_err(|e| Failure::BadInput(e.to_string()))?;
    let mut notes = String::new();
    if let Location::Laptop(path) = &location {
        if let Ok(db) = HistoryDb::open_read_only(path)
            && let Ok(found) = db.leftovers()
        {
            if !found.to_remove.is_empty() {
                notes += &format!(
                    "\n{} file(s) left by killed runs in the trace folder (the next recording run removes them): {}\n",
                    found.to_remove.len(),
                    names(&found.to_remove)
                );
            }
            if !found.unrecorded.is_empty() {
                notes += &format!(
                    "\n{} trace(s) in the trace folder belong to no recorded run: {}\n",
                    found.unrecorded.len(),
                    names(&found.unrecorded)
                );
            }
        }
        let outbox = crate::history::outbox::Outbox::beside(path);
        let (waiting, _) = outbox.waiting();
        let laptop = waiting.iter().filter(|w| w.for_laptop).count();
        let plant = waiting.iter().filter(|w| w.for_plant).count();
        if laptop > 0 {
            notes += &format!(
                "\n{laptop} run(s) wait in {} to be recorded here (the history was busy or cannot be written)\n",
                outbox.folder().display()
            );
        }
        if plant > 0 {
            notes += &format!(
                "\n{plant} run(s) waiting for the plant history (tcfcal history sync --db URI sends them)\n"
            );
        }
    }
    if args.overview {
        let rows = store
            .overview()
            .map_err(|e| Failure::Procedure(e.to_string()))?;
        if args.json {
            let rows: Vec<OverviewJson> = rows.iter().map(OverviewJson::new).collect();
            let text = serde_json::to_string_pretty(&rows)
                .map_err(|e| Failure::Procedure(e.to_string()))?;
            super::print_out(&format!("{text}\n"));
        } else {
            super::print_out(&format!(
                "Overview of {}\n\n{}{notes}",
                store.shown(),
                overview_table(&rows, crate::history::now_unix_s())
            ));
        }
        return Ok(());
    }
    let entries = store
        .entries(&filter)
        .map_err(|e| Failure::Procedure(e.to_string()))?;
    if args.json {
        let rows: Vec<EntryJson> = entries.iter().map(EntryJson::new).collect();
        let text =
            serde_json::to_string_pretty(&rows).map_err(|e| Failure::Procedure(e.to_string()))?;
        super::print_out(&format!("{text}\n"));
    } else {
        super::print_out(&format!(
            "History {}\n\n{}{notes}",
            store.shown(),
            table(&entries)
        ));
    }
    Ok(())
}

/// Records the runs that wait for the laptop history at `path`, quietly if there are none
/// or it cannot be written now (they are listed then).
fn record_waiting(path: &std::path::Path) {
    let outbox = crate::history::outbox::Outbox::beside(path);
    if !outbox.waiting().0.iter().any(|w| w.for_laptop) {
        return;
    }
    let Ok(mut recording) = Recording::open_laptop(path, None) else {
        return;
    };
    let say = |text: &str| eprintln!("tcfcal: {text}");
    let synced = recording.send_waiting(&say);
    if synced.recorded > 0 {
        eprintln!(
            "tcfcal: {} waiting run(s) recorded in {}",
            synced.recorded,
            path.display()
        );
    }
}

/// One overview line as `--overview --json` prints it.
#[derive(Debug, Serialize)]
struct OverviewJson {
    cell: String,
    tool: String,
    sensor: String,
    last_calibration: Option<String>,
    last_judged: Option<String>,
    last_judged_kind: Option<EntryKind>,
    verdict: Option<crate::history::Verdict>,
    drift_position_mm: Option<f64>,
    drift_axis_deg: Option<f64>,
    days_since_judged: Option<i64>,
    attention: String,
}

impl OverviewJson {
    fn new(row: &OverviewRow) -> Self {
        let now = crate::history::now_unix_s();
        let judged = row.last_judged.as_ref();
        OverviewJson {
            cell: row.cell.clone(),
            tool: row.tool.clone(),
            sensor: row.sensor.clone(),
            last_calibration: row.last_calibration_unix_s.map(crate::history::rfc3339),
            last_judged: judged.map(|j| crate::history::rfc3339(j.time_unix_s)),
            last_judged_kind: judged.map(|j| j.kind),
            verdict: judged.map(|j| j.verdict),
            drift_position_mm: judged.and_then(|j| j.deviation_position_mm),
            drift_axis_deg: judged.and_then(|j| j.deviation_axis_deg),
            days_since_judged: judged.map(|j| (now - j.time_unix_s).max(0) / 86_400),
            attention: row.attention(now),
        }
    }
}

/// The overview as a table, most urgent first.
pub fn overview_table(rows: &[OverviewRow], now_unix_s: i64) -> String {
    let mut out = format!(
        "{:<24} {:<20} {:<17} {:<17} {:<8} {:>14}  attention\n",
        "cell", "tool", "last calibration", "last check", "verdict", "drift mm, °"
    );
    let day = |t: Option<i64>| {
        t.map(|t| {
            crate::history::rfc3339(t)
                .chars()
                .take(16)
                .collect::<String>()
                .replace('T', " ")
        })
        .unwrap_or_else(|| "-".into())
    };
    for r in rows {
        let judged = r.last_judged.as_ref();
        let drift = match judged.map(|j| (j.deviation_position_mm, j.deviation_axis_deg)) {
            Some((Some(p), Some(a))) => format!("{} {}", num(p, 6, 3), num(a, 6, 3)),
            _ => "-".into(),
        };
        out += &format!(
            "{:<24} {:<20} {:<17} {:<17} {:<8} {:>14}  {}\n",
            r.cell.chars().take(24).collect::<String>(),
            r.tool.chars().take(20).collect::<String>(),
            day(r.last_calibration_unix_s),
            day(judged.map(|j| j.time_unix_s)),
            judged.map_or("-", |j| j.verdict.name()),
            drift,
            r.attention(now_unix_s)
        );
    }
    if rows.is_empty() {
        out += "(no runs recorded)\n";
    }
    out
}
