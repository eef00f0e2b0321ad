//! The calibration history: every commissioning, reference calibration, calibration, check
//! and repeat study, one row each in an SQLite database in the platform's data folder, with
//! the run's trace kept beside it (`docs/formats.md`, "History database").
//!
//! [`HistoryDb::open`] creates or migrates the file and refuses, untouched, a file of a newer
//! build or of another program; [`HistoryDb::record`] adds an [`Entry`] (and writes its trace
//! atomically); [`HistoryDb::entries`] reads them back through a [`Filter`]. The database
//! runs in WAL mode with a busy timeout, so a second instance (the app and a `tcfcal
//! calibrate` at once) or a crash loses nothing. This module knows no window and no robot.
#![forbid(unsafe_code)]

use tcfcal_core::{geometry, procedure, software_version};
use tcfcal_job::{files, workflow};

pub mod outbox;
pub mod plant;
pub mod recording;
mod row;
mod run_id;
mod schema;
pub mod store;
pub mod time;
mod traces;

use std::path::{Path, PathBuf};
use std::time::Duration;

use nalgebra::Isometry3;
use rusqlite::{Connection, OpenFlags, params};

use crate::files::trace::TraceFile;
use crate::procedure::{CalibrationKind, CalibrationResult, CommissioningResult, Estimator};
use crate::workflow::Identifiers;
use crate::workflow::record::{RunKind, RunOutcome, RunRecord, Tolerance};

pub use row::Row;
pub use run_id::RunId;
pub use schema::{APPLICATION_ID, latest_version};
pub use store::{HistoryStore, Location, OverviewRow};
pub use time::{now_unix_s, rfc3339};

/// The database's file name in the data folder.
pub const FILE_NAME: &str = "history.sqlite";
/// The folder beside the database that keeps the recorded runs' traces.
pub const TRACE_FOLDER: &str = "traces";
/// How long opening waits for another instance's write to end.
const BUSY_TIMEOUT: Duration = Duration::from_secs(10);
/// One wait inside SQLite while recording into a busy history.
const BUSY_STEP: Duration = Duration::from_millis(250);
/// How long recording a run waits, in all, for a busy history before the run is kept in the
/// queue of waiting runs instead ([`outbox`]).
pub const RECORD_PATIENCE: Duration = Duration::from_secs(30);

/// An SQLite `file:` URI for a path: every byte but letters, digits and `/._~-` escaped, so
/// a folder named with a Latin-1 byte (`caf\xe9`) or a path that starts with `//` (which a
/// URI would read as a host) opens the file the path names.
fn file_uri(path: &Path) -> String {
    #[cfg(unix)]
    let bytes = {
        use std::os::unix::ffi::OsStrExt;
        path.as_os_str().as_bytes().to_vec()
    };
    // Windows: SQLite wants forward slashes, and `file:///C:/...` for a drive.
    #[cfg(not(unix))]
    let bytes = path.to_string_lossy().replace('\\', "/").into_bytes();
    let mut out = String::from("file:");
    if bytes.starts_with(b"/") {
        // An empty authority, then the absolute path as it is (`//tmp` stays a path).
        out.push_str("//");
    } else if cfg!(windows) && bytes.get(1) == Some(&b':') {
        out.push_str("///");
    }
    for b in bytes {
        let plain = b.is_ascii_alphanumeric() || b"/._~-".contains(&b);
        if plain || (cfg!(windows) && b == b':') {
            out.push(char::from(b));
        } else {
            out += &format!("%{b:02X}");
        }
    }
    out
}

/// Where the history lives by default: `history.sqlite` in the platform's data folder.
pub fn default_path() -> Option<PathBuf> {
    Some(crate::files::data_folder()?.join(FILE_NAME))
}

/// Why the history cannot be opened, read or written.
#[derive(Debug, thiserror::Error)]
pub enum HistoryError {
    #[error(
        "{path} is a history of schema version {version}, written by {written_by}; this build \
         (tcfcal {}) reads up to version {}: open it with {written_by} or newer, or choose \
         another file with --db",
        env!("CARGO_PKG_VERSION"),
        schema::latest_version()
    )]
    Newer {
        path: String,
        version: i64,
        /// The build that made the file, e.g. "tcfcal 0.3.0".
        written_by: String,
    },
    #[error(
        "{path} is not a tcfcal history ({why}); it was left as it is: move it away or choose \
         another file with --db"
    )]
    Foreign { path: String, why: String },
    #[error(
        "no history at {path}: nothing was recorded there; check the path (calibrate --db PATH \
         records one)"
    )]
    Missing { path: String },
    #[error(
        "{path} is a damaged history ({why}); it was left as it is: restore it from a backup, \
         or move it away and choose another file with --db"
    )]
    Damaged { path: String, why: String },
    #[error("the history {path}: {source}")]
    Sql {
        path: String,
        source: rusqlite::Error,
    },
    #[error("the history {path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("the trace of this run was not kept: {0}")]
    Trace(#[from] crate::files::FileError),
    #[error("the history {path}, row {id}: {problem}")]
    Row {
        path: String,
        id: i64,
        problem: String,
    },
    #[error(
        "{path} is on a read-only file system (or this user may not write there): nothing can \
         be recorded in it; choose a history on a writable disk with --db (reading it works: \
         tcfcal history --db {path})"
    )]
    ReadOnly { path: String },
    #[error("the history {path} stayed busy for {seconds} s (another tcfcal or a backup holds it)")]
    Busy { path: String, seconds: u64 },
    /// The plant history cannot be reached now: runs wait on the laptop.
    #[error("{why}")]
    PlantUnreachable { target: String, why: String },
    /// The plant history refused this user, this database or this certificate: waiting will
    /// not help.
    #[error("the plant history {target}: {why}")]
    PlantRefused { target: String, why: String },
    #[error(
        "{target} is not a tcfcal plant history ({why}); it was left as it is: the database's \
         owner creates one with `tcfcal history init --db {target}` (docs/plant-history.md)"
    )]
    PlantForeign { target: String, why: String },
    #[error(
        "the plant history {target} has schema version {version}, written by {written_by}; \
         this build (tcfcal {}) reads up to version {}: it was left as it is; install tcfcal \
         {written_by} or newer on this laptop",
        env!("CARGO_PKG_VERSION"),
        plant::schema::latest_version()
    )]
    PlantNewer {
        target: String,
        version: i64,
        written_by: String,
    },
    #[error(
        "the plant history {target} has schema version {version}, older than this build's {}: \
         the database's owner migrates it with `tcfcal history init --db {target}`",
        plant::schema::latest_version()
    )]
    PlantOlder { target: String, version: i64 },
    #[error("the plant history {target}: {why}")]
    Plant { target: String, why: String },
}

impl HistoryError {
    /// Whether trying again later may succeed (the server or the file will be back), so a run
    /// waits on the laptop instead of failing.
    pub fn is_transient(&self) -> bool {
        matches!(
            self,
            HistoryError::PlantUnreachable { .. } | HistoryError::Busy { .. }
        )
    }
}

/// What kind of run a row records.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EntryKind {
    /// The sensor commissioned with the pin (points A to D).
    Commissioning,
    /// The reference (known-good) tool calibrated.
    Reference,
    /// A full recalibration of the tool.
    Calibration,
    /// A quick check of the tool's TCF.
    Check,
    /// A repeat study: the same tool state calibrated several times.
    Repeat,
}

impl EntryKind {
    pub const ALL: [EntryKind; 5] = [
        EntryKind::Commissioning,
        EntryKind::Reference,
        EntryKind::Calibration,
        EntryKind::Check,
        EntryKind::Repeat,
    ];

    /// The name in the database, in JSON and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            EntryKind::Commissioning => "commissioning",
            EntryKind::Reference => "reference",
            EntryKind::Calibration => "calibration",
            EntryKind::Check => "check",
            EntryKind::Repeat => "repeat",
        }
    }

    pub fn from_name(name: &str) -> Option<Self> {
        EntryKind::ALL.into_iter().find(|k| k.name() == name)
    }

    /// The kind of a run of the job.
    pub fn of_run(kind: RunKind) -> Self {
        match kind {
            RunKind::Commissioning => EntryKind::Commissioning,
            RunKind::Calibration(kind) => EntryKind::of_calibration(kind),
            RunKind::Repeat => EntryKind::Repeat,
        }
    }

    /// The kind of a calibration run.
    pub fn of_calibration(kind: CalibrationKind) -> Self {
        match kind {
            CalibrationKind::Reference => EntryKind::Reference,
            CalibrationKind::Full => EntryKind::Calibration,
            CalibrationKind::Check => EntryKind::Check,
        }
    }
}

/// The run's outcome in one word.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// Calibration or check: the robot's TCF was within the tolerance of the measured one.
    /// Commissioning: the beams are square enough (with or without the oblique correction).
    /// Repeat study: the repeatability is within the position tolerance.
    Within,
    /// The opposite: apply the new TCF, re-mount the sensor, or look for the cause.
    Outside,
    /// The run gave no result (no cut, a dirty lens, a lost link...): `error` says why.
    Failed,
}

impl Verdict {
    pub fn name(self) -> &'static str {
        match self {
            Verdict::Within => "within",
            Verdict::Outside => "outside",
            Verdict::Failed => "failed",
        }
    }

    pub fn from_name(name: &str) -> Option<Self> {
        [Verdict::Within, Verdict::Outside, Verdict::Failed]
            .into_iter()
            .find(|v| v.name() == name)
    }

    fn of(within: bool) -> Self {
        if within {
            Verdict::Within
        } else {
            Verdict::Outside
        }
    }
}

/// One recorded run.
#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    /// The run's id, unique across the plant (none in a file of an older build read without
    /// migrating it).
    pub run_id: Option<RunId>,
    pub kind: EntryKind,
    /// When the run finished, seconds since 1970-01-01 UTC ([`rfc3339`] prints it).
    pub time_unix_s: i64,
    pub cell: String,
    pub sensor: String,
    pub tool: String,
    /// The estimator whose result was applied (none for a commissioning).
    pub estimator: Option<Estimator>,
    /// The measured TCF (none for a commissioning).
    pub flange_from_tool: Option<Isometry3<f64>>,
    /// Deviation of the measured TCF from the reference tool's (a reference: from the taught
    /// TCF), mm.
    pub deviation_position_mm: Option<f64>,
    /// The same for the tool axis, degrees.
    pub deviation_axis_deg: Option<f64>,
    /// The change of the measured TCF from the TCF in use then, which the verdict judges
    /// against the tolerance, mm and degrees (none in rows of older builds).
    pub change_position_mm: Option<f64>,
    pub change_axis_deg: Option<f64>,
    /// The tolerance the run was judged against, mm and degrees.
    pub tolerance_mm: Option<f64>,
    pub tolerance_deg: Option<f64>,
    pub verdict: Verdict,
    /// Repeat study: how many calibrations, and their repeatability (mm).
    pub repeat_runs: Option<u32>,
    pub repeatability_mm: Option<f64>,
    /// A line for people: the beam angle of a commissioning, what a check did.
    pub note: String,
    /// The run's trace on this computer, if one was kept (it may have been deleted since:
    /// [`Entry::trace_state`]).
    pub trace: Option<PathBuf>,
    /// The plant history holds this run's trace ([`HistoryStore::trace`] fetches it).
    pub trace_in_plant: bool,
    /// Why the run failed (verdict [`Verdict::Failed`]).
    pub error: Option<String>,
    /// The build that recorded the run, e.g. "tcfcal 0.1.0".
    pub software: String,
}

/// Whether a row's trace can be opened.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum TraceState {
    /// No trace was kept for this run.
    None,
    Present(PathBuf),
    /// The file was moved or deleted since.
    Missing(PathBuf),
    /// Kept in the plant history, fetched when opened.
    InPlant,
}

impl Entry {
    fn blank(kind: EntryKind, ids: &Identifiers, time_unix_s: i64) -> Self {
        Entry {
            run_id: None,
            kind,
            time_unix_s,
            cell: ids.cell.clone(),
            sensor: ids.sensor.clone(),
            tool: ids.tool.clone(),
            estimator: None,
            flange_from_tool: None,
            deviation_position_mm: None,
            deviation_axis_deg: None,
            change_position_mm: None,
            change_axis_deg: None,
            tolerance_mm: None,
            tolerance_deg: None,
            verdict: Verdict::Within,
            repeat_runs: None,
            repeatability_mm: None,
            note: String::new(),
            trace: None,
            trace_in_plant: false,
            error: None,
            software: crate::software_version(),
        }
    }

    /// A run that gave no result, and why: kept so that a failing check shows in the history
    /// with its trace, not only in the log.
    pub fn failed(kind: EntryKind, error: &str, ids: &Identifiers, time_unix_s: i64) -> Self {
        let mut entry = Entry::blank(kind, ids, time_unix_s);
        entry.verdict = Verdict::Failed;
        entry.error = Some(error.to_owned());
        entry
    }

    /// A commissioning: its verdict is the perpendicularity check's.
    pub fn commissioning(
        result: &CommissioningResult,
        ids: &Identifiers,
        time_unix_s: i64,
    ) -> Self {
        use crate::geometry::PerpendicularityVerdict;
        let check = &result.perpendicularity;
        let mut entry = Entry::blank(EntryKind::Commissioning, ids, time_unix_s);
        entry.verdict = Verdict::of(check.verdict != PerpendicularityVerdict::Remount);
        entry.note = format!(
            "beam angle ε {:.3}°, skew {:.3} mm: {}",
            check.epsilon_deg, check.skew_mm, check.advice
        );
        entry
    }

    /// A reference calibration, calibration or check (the kind is the result's).
    pub fn calibration(
        result: &CalibrationResult,
        tolerance: (f64, f64),
        ids: &Identifiers,
        time_unix_s: i64,
    ) -> Self {
        let mut entry = Entry::blank(EntryKind::of_calibration(result.kind), ids, time_unix_s);
        entry.estimator = Some(result.applied);
        entry.flange_from_tool = Some(result.flange_from_tool);
        entry.deviation_position_mm = Some(result.deviation.position_mm);
        entry.deviation_axis_deg = Some(result.deviation.axis_deg);
        entry.change_position_mm = Some(result.change_from_current.position_mm);
        entry.change_axis_deg = Some(result.change_from_current.axis_deg);
        (entry.tolerance_mm, entry.tolerance_deg) = (Some(tolerance.0), Some(tolerance.1));
        entry.verdict = Verdict::of(result.within_tolerance);
        entry.note = if result.recalibrated_in_check {
            "the check found the tool out of tolerance and recalibrated it".into()
        } else if result.fell_back_to_full {
            "the check did not find the tool: full recalibration".into()
        } else {
            String::new()
        };
        entry
    }

    /// A repeat study: the TCF and deviation of its first run, its repeatability, and the
    /// verdict "within" when the repeatability is within the position tolerance.
    pub fn repeat(
        study: &crate::workflow::repeat::RepeatStudy,
        tolerance: (f64, f64),
        ids: &Identifiers,
        time_unix_s: i64,
    ) -> Option<Self> {
        let first = study.results.iter().find_map(|r| r.as_ref().ok())?;
        let mut entry = Entry::calibration(first, tolerance, ids, time_unix_s);
        entry.kind = EntryKind::Repeat;
        entry.repeat_runs = Some(u32::try_from(study.results.len()).unwrap_or(u32::MAX));
        entry.repeatability_mm = study.repeatability_mm;
        let succeeded = study.results.iter().filter(|r| r.is_ok()).count();
        entry.verdict = Verdict::of(
            succeeded == study.results.len()
                && study.repeatability_mm.is_some_and(|r| r <= tolerance.0),
        );
        entry.note = format!(
            "{succeeded} of {} calibrations of one tool state succeeded",
            study.results.len()
        );
        Some(entry)
    }

    /// The entry of a run the job finished ([`crate::workflow::record`]); `None` for a
    /// repeat study without a single result, which is not recorded.
    pub fn of_run(run: &RunRecord, time_unix_s: i64) -> Option<Self> {
        let ids = &run.ids;
        let tolerance = |t: &Tolerance| (t.mm, t.deg);
        match &run.outcome {
            RunOutcome::Commissioned(result) => {
                Some(Entry::commissioning(result, ids, time_unix_s))
            }
            RunOutcome::Calibrated {
                result,
                tolerance: t,
            } => Some(Entry::calibration(result, tolerance(t), ids, time_unix_s)),
            RunOutcome::Repeated {
                study,
                tolerance: t,
            } => Entry::repeat(study, tolerance(t), ids, time_unix_s),
            RunOutcome::Failed { kind, error } => Some(Entry::failed(
                EntryKind::of_run(*kind),
                error,
                ids,
                time_unix_s,
            )),
        }
    }

    /// The time as RFC 3339 text (UTC).
    pub fn time_rfc3339(&self) -> String {
        rfc3339(self.time_unix_s)
    }

    /// Whether the trace is there to open (looks at the disk).
    pub fn trace_state(&self) -> TraceState {
        match &self.trace {
            None if self.trace_in_plant => TraceState::InPlant,
            None => TraceState::None,
            Some(path) if path.is_file() => TraceState::Present(path.clone()),
            Some(path) => TraceState::Missing(path.clone()),
        }
    }
}

/// Which rows [`HistoryStore::entries`] returns; empty fields match everything.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Filter {
    pub tool: Option<String>,
    pub cell: Option<String>,
    pub sensor: Option<String>,
    pub kind: Option<EntryKind>,
    /// Runs at or after this instant (unix seconds).
    pub since_unix_s: Option<i64>,
    /// Runs before this instant (unix seconds).
    pub until_unix_s: Option<i64>,
    /// Only the newest this many of the matching runs (still oldest first).
    pub newest: Option<usize>,
}

impl Filter {
    pub fn tool(tool: impl Into<String>) -> Self {
        Filter {
            tool: Some(tool.into()),
            ..Filter::default()
        }
    }
}

/// An open laptop history: the SQLite database and its trace folder.
pub struct HistoryDb {
    connection: Connection,
    path: PathBuf,
    /// Whether it was opened to write (it may then record, and cleaned its trace folder).
    writable: bool,
    /// How long recording waits for a busy file ([`RECORD_PATIENCE`]).
    patience: Duration,
    /// The schema version of the file: a file opened only to read is not migrated, so an
    /// older one lacks the later columns.
    version: i64,
    /// The private copy read in place of a history whose log cannot be read where it is
    /// (read-only media); removed with the connection.
    _snapshot: Option<Snapshot>,
}

/// A private copy of a history and its log (`-wal` or `-journal`) in the temporary folder,
/// for reading a history that sits on read-only media with its log beside it. The copy is
/// removed when dropped; the original is never written.
struct Snapshot {
    folder: PathBuf,
    database: PathBuf,
}

impl Snapshot {
    fn of(path: &Path) -> Result<Snapshot, HistoryError> {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0);
        let folder = std::env::temp_dir().join(format!(
            "tcfcal-history-copy-{}-{nanos}",
            std::process::id()
        ));
        let failed = |source: std::io::Error| HistoryError::Io {
            path: path.display().to_string(),
            source: std::io::Error::other(format!(
                "its log (-wal) cannot be read on read-only media and no copy could be made in {}: {source}; copy the history's folder to a writable disk and open it there",
                std::env::temp_dir().display()
            )),
        };
        std::fs::create_dir(&folder).map_err(failed)?;
        let snapshot = Snapshot {
            database: folder.join("history.sqlite"),
            folder,
        };
        std::fs::copy(path, &snapshot.database).map_err(failed)?;
        for suffix in ["-wal", "-journal"] {
            let mut from = path.as_os_str().to_owned();
            from.push(suffix);
            let from = PathBuf::from(from);
            if from.exists() {
                let mut to = snapshot.database.as_os_str().to_owned();
                to.push(suffix);
                std::fs::copy(&from, PathBuf::from(to)).map_err(failed)?;
            }
        }
        Ok(snapshot)
    }
}

impl Drop for Snapshot {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.folder);
    }
}

impl std::fmt::Debug for HistoryDb {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("HistoryDb")
            .field("path", &self.path)
            .finish()
    }
}

/// What the trace folder held that no run accounts for: what a killed run leaves.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Leftovers {
    /// Removed when the history was opened to write: half-written temporary files and
    /// empty files under a trace's name, which hold nothing.
    pub removed: Vec<PathBuf>,
    /// Complete traces that no row and no waiting run points to (a run killed between its
    /// trace and its row): kept, and listed.
    pub unrecorded: Vec<PathBuf>,
    /// Leftovers a read-only open could not remove (the next recording run removes them).
    pub to_remove: Vec<PathBuf>,
}

/// Whether an SQLite error says another connection holds the database.
fn is_busy(e: &rusqlite::Error) -> bool {
    matches!(
        e.sqlite_error_code(),
        Some(rusqlite::ErrorCode::DatabaseBusy | rusqlite::ErrorCode::DatabaseLocked)
    )
}

/// Whether this process may write `path` (or create it in its folder): false on read-only
/// media and for a file or folder this user may not write.
fn writable(path: &Path) -> bool {
    if path.is_file() {
        return std::fs::OpenOptions::new().append(true).open(path).is_ok();
    }
    let folder = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    // The nearest folder that exists decides (the history may create the rest).
    let existing = folder.ancestors().find(|d| d.is_dir());
    let Some(existing) = existing else {
        return true;
    };
    let probe = existing.join(format!(".tcfcal-write-probe-{}", std::process::id()));
    match std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe)
    {
        Ok(_) => {
            let _ = std::fs::remove_file(&probe);
            true
        }
        Err(e) => e.kind() == std::io::ErrorKind::AlreadyExists,
    }
}

impl HistoryDb {
    /// Opens the history at `path`, creating it (and its folder) if needed and migrating an
    /// older one. A file of a newer build or of another program is refused and left as it
    /// is, and so is a history on read-only media. Leftovers of killed runs in its trace
    /// folder are removed ([`HistoryDb::leftovers`] says which).
    pub fn open(path: &Path) -> Result<Self, HistoryError> {
        let shown = path.display().to_string();
        schema::check_header(path)?;
        let existed = path.is_file();
        if !writable(path) {
            return Err(HistoryError::ReadOnly { path: shown });
        }
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|source| HistoryError::Io {
                path: dir.display().to_string(),
                source,
            })?;
        }
        let sql = |e: rusqlite::Error| HistoryError::Sql {
            path: shown.clone(),
            source: e,
        };
        let flags = OpenFlags::SQLITE_OPEN_READ_WRITE
            | OpenFlags::SQLITE_OPEN_CREATE
            | OpenFlags::SQLITE_OPEN_NO_MUTEX;
        let mut connection = Connection::open_with_flags(path, flags).map_err(sql)?;
        connection.busy_timeout(BUSY_TIMEOUT).map_err(sql)?;
        if existed {
            schema::check_integrity(&connection, &shown)?;
        }
        schema::migrate(&mut connection, &shown)?;
        // WAL: a reader never blocks the writer, and a crash mid-write loses only that write.
        let mode: String = connection
            .query_row("PRAGMA journal_mode = WAL", [], |r| r.get(0))
            .map_err(sql)?;
        if !mode.eq_ignore_ascii_case("wal") {
            return Err(HistoryError::Io {
                path: shown,
                source: std::io::Error::other(format!(
                    "the database cannot run in WAL mode here (journal mode {mode}); keep it on a local disk"
                )),
            });
        }
        connection
            .pragma_update(None, "synchronous", "NORMAL")
            .map_err(sql)?;
        let db = HistoryDb {
            connection,
            path: path.to_owned(),
            writable: true,
            patience: RECORD_PATIENCE,
            version: schema::latest_version(),
            _snapshot: None,
        };
        Ok(db)
    }

    /// Opens an existing history only to read it (listing, the report): never creates a file
    /// or a folder, never migrates or writes, and reads a history on read-only media (a
    /// backup). A missing path, a damaged file, a foreign or newer one are refused.
    pub fn open_read_only(path: &Path) -> Result<Self, HistoryError> {
        let shown = path.display().to_string();
        // Something that is there but no file (a named pipe, a folder) is named by the header
        // check, not called missing.
        if !path.exists() {
            return Err(HistoryError::Missing { path: shown });
        }
        schema::check_header(path)?;
        let sql = |e: rusqlite::Error| HistoryError::Sql {
            path: shown.clone(),
            source: e,
        };
        let flags = OpenFlags::SQLITE_OPEN_READ_ONLY
            | OpenFlags::SQLITE_OPEN_NO_MUTEX
            | OpenFlags::SQLITE_OPEN_URI;
        let open_with = |uri: String, flags: OpenFlags| -> Result<Connection, rusqlite::Error> {
            let connection = Connection::open_with_flags(uri, flags)?;
            connection.busy_timeout(BUSY_TIMEOUT)?;
            // The first read opens the WAL index: where it cannot be made (read-only media)
            // this fails, and the file is read as immutable instead.
            connection.query_row("SELECT count(*) FROM sqlite_master", [], |r| {
                r.get::<_, i64>(0)
            })?;
            Ok(connection)
        };
        let open = |uri: String| open_with(uri, flags);
        let uri = file_uri(path);
        // A WAL file with no `-wal` beside it has everything in the file itself and no
        // writer at work: read it as immutable, which creates no `-wal`/`-shm` (a read-only
        // connection could not remove them again). With a `-wal` (a writer is at work, or
        // crashed), read it through SQLite's read-only WAL path, which must see that log.
        let sidecar = |suffix: &str| {
            let mut name = path.as_os_str().to_owned();
            name.push(suffix);
            PathBuf::from(name).exists()
        };
        let uri = if sidecar("-wal") || sidecar("-journal") {
            uri
        } else {
            format!("{uri}?immutable=1")
        };
        let mut snapshot = None;
        let connection = match open(uri.clone()) {
            Ok(connection) => connection,
            // A log beside the file on read-only media: SQLite cannot make the index it needs
            // to read the log in place, and reading the file as immutable would silently
            // leave out the runs still in the log. Read a private copy of both instead.
            Err(e)
                if matches!(
                    e.sqlite_error_code(),
                    Some(rusqlite::ErrorCode::CannotOpen | rusqlite::ErrorCode::ReadOnly)
                ) && (sidecar("-wal") || sidecar("-journal")) =>
            {
                let copy = Snapshot::of(path)?;
                let connection = open_with(
                    file_uri(&copy.database),
                    OpenFlags::SQLITE_OPEN_READ_WRITE
                        | OpenFlags::SQLITE_OPEN_NO_MUTEX
                        | OpenFlags::SQLITE_OPEN_URI,
                )
                .map_err(sql)?;
                snapshot = Some(copy);
                connection
            }
            Err(e)
                if matches!(
                    e.sqlite_error_code(),
                    Some(rusqlite::ErrorCode::CannotOpen | rusqlite::ErrorCode::ReadOnly)
                ) =>
            {
                open(format!(
                    "{}?immutable=1",
                    uri.trim_end_matches("?immutable=1")
                ))
                .map_err(sql)?
            }
            Err(e) if e.sqlite_error_code() == Some(rusqlite::ErrorCode::NotADatabase) => {
                return Err(HistoryError::Foreign {
                    path: shown.clone(),
                    why: "it is not an SQLite database".into(),
                });
            }
            Err(e) if e.sqlite_error_code() == Some(rusqlite::ErrorCode::DatabaseCorrupt) => {
                return Err(HistoryError::Damaged {
                    path: shown.clone(),
                    why: e.to_string(),
                });
            }
            Err(e) => return Err(sql(e)),
        };
        schema::check_integrity(&connection, &shown)?;
        let inspected = schema::inspect(&connection, &shown)?;
        if inspected.fresh {
            return Err(HistoryError::Missing { path: shown });
        }
        Ok(HistoryDb {
            connection,
            path: path.to_owned(),
            writable: false,
            patience: RECORD_PATIENCE,
            version: inspected.version,
            _snapshot: snapshot,
        })
    }

    /// Opens the history in the platform's data folder.
    pub fn open_default() -> Result<Self, HistoryError> {
        let path = default_path().ok_or_else(no_data_folder)?;
        Self::open(&path)
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The folder where recorded runs' traces are kept: `traces` beside the database.
    pub fn trace_folder(&self) -> PathBuf {
        trace_folder_of(&self.path)
    }

    fn sql_error(&self, e: rusqlite::Error) -> HistoryError {
        HistoryError::Sql {
            path: self.path.display().to_string(),
            source: e,
        }
    }

    /// What killed runs left in the trace folder. Opened to write, the history removes the
    /// temporary and empty files here (`removed`); read only, it lists them (`to_remove`).
    /// Complete traces without a row are listed, never removed.
    pub fn leftovers(&self) -> Result<Leftovers, HistoryError> {
        let mut known: std::collections::HashSet<PathBuf> = std::collections::HashSet::new();
        let base = self.path.parent().unwrap_or(Path::new("")).to_owned();
        let mut statement = self
            .connection
            .prepare("SELECT trace_path FROM runs WHERE trace_path IS NOT NULL")
            .map_err(|e| self.sql_error(e))?;
        let rows = statement
            .query_map([], |r| r.get::<_, String>(0))
            .map_err(|e| self.sql_error(e))?;
        for row in rows {
            known.insert(base.join(row.map_err(|e| self.sql_error(e))?));
        }
        known.extend(outbox::Outbox::beside(&self.path).trace_paths());
        Ok(traces::leftovers(
            &self.trace_folder(),
            &known,
            self.writable,
        ))
    }

    /// Records a run: its trace first (complete under its name, or not at all) as
    /// `traces/<time>-<kind>-<tool>.json` beside the database, then its row. A run whose id
    /// is already here is not recorded twice. Returns the entry as stored.
    pub fn record(
        &mut self,
        entry: &Entry,
        trace: Option<&TraceFile>,
    ) -> Result<Entry, HistoryError> {
        let mut entry = entry.clone();
        if entry.run_id.is_none() {
            entry.run_id = Some(RunId::new().map_err(|source| HistoryError::Io {
                path: self.path.display().to_string(),
                source,
            })?);
        }
        if let Some(trace) = trace {
            entry.trace = Some(self.keep_trace(&entry, trace)?);
        }
        self.insert(&entry, &|_| {})?;
        Ok(entry)
    }

    /// Writes a run's trace into the trace folder under a name of its own.
    pub fn keep_trace(&self, entry: &Entry, trace: &TraceFile) -> Result<PathBuf, HistoryError> {
        let text = serde_json::to_vec(trace).map_err(|e| {
            HistoryError::Trace(crate::files::FileError::Field {
                path: self.trace_folder().display().to_string(),
                field: "(trace)".into(),
                problem: e.to_string(),
            })
        })?;
        traces::keep(&self.trace_folder(), &traces::stem(entry), &text)
    }

    /// Inserts the row of an entry whose trace (if any) is already in place, waiting while
    /// another process writes (saying so through `waiting`), up to its patience
    /// ([`RECORD_PATIENCE`] unless set); then
    /// [`HistoryError::Busy`]. An entry whose run id is already here is left alone.
    pub fn insert(&mut self, entry: &Entry, waiting: &dyn Fn(&str)) -> Result<(), HistoryError> {
        let base = self.path.parent().unwrap_or(Path::new("")).to_owned();
        // Traces in the trace folder are stored relative to the database, so the folder can
        // be moved or backed up whole.
        let trace_path = entry.trace.as_ref().map(|p| {
            p.strip_prefix(&base)
                .unwrap_or(p)
                .to_string_lossy()
                .into_owned()
        });
        let row = Row::of(entry, trace_path);
        let started = std::time::Instant::now();
        let mut said = false;
        // Short waits inside SQLite, so the wait is said at once and its length is ours.
        self.connection
            .busy_timeout(BUSY_STEP)
            .map_err(|e| self.sql_error(e))?;
        let outcome = loop {
            let outcome = self.connection.execute(
                "INSERT OR IGNORE INTO runs (run_id, kind, time_unix_s, cell, sensor, tool,
                    estimator, tcf_x_mm, tcf_y_mm, tcf_z_mm, tcf_qw, tcf_qx, tcf_qy, tcf_qz,
                    deviation_position_mm, deviation_axis_deg, tolerance_mm, tolerance_deg,
                    verdict, repeat_runs, repeatability_mm, note, trace_path, software, error,
                    change_position_mm, change_axis_deg)
                 VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15, ?16,
                    ?17, ?18, ?19, ?20, ?21, ?22, ?23, ?24, ?25, ?26, ?27)",
                params![
                    row.run_id,
                    row.kind,
                    row.time_unix_s,
                    row.cell,
                    row.sensor,
                    row.tool,
                    row.estimator,
                    row.pose[0],
                    row.pose[1],
                    row.pose[2],
                    row.pose[3],
                    row.pose[4],
                    row.pose[5],
                    row.pose[6],
                    row.deviation[0],
                    row.deviation[1],
                    row.tolerance[0],
                    row.tolerance[1],
                    row.verdict,
                    row.repeat_runs,
                    row.repeatability_mm,
                    row.note,
                    row.trace_path,
                    row.software,
                    row.error,
                    row.change[0],
                    row.change[1],
                ],
            );
            match outcome {
                Ok(_) => break Ok(()),
                Err(e) if is_busy(&e) && started.elapsed() < self.patience => {
                    if !said {
                        waiting(&format!(
                            "the history {} is busy (another tcfcal or a backup is writing to it): waiting up to {} s to record the run",
                            self.path.display(),
                            self.patience.as_secs()
                        ));
                        said = true;
                    }
                }
                Err(e) if is_busy(&e) => {
                    break Err(HistoryError::Busy {
                        path: self.path.display().to_string(),
                        seconds: started.elapsed().as_secs(),
                    });
                }
                Err(e) => break Err(self.sql_error(e)),
            }
        };
        let _ = self.connection.busy_timeout(BUSY_TIMEOUT);
        outcome
    }

    /// How long [`HistoryDb::insert`] waits for a busy file.
    pub fn set_patience(&mut self, patience: Duration) {
        self.patience = patience;
    }

    /// Whether a run of this id is recorded here.
    pub fn contains(&self, run_id: &RunId) -> Result<bool, HistoryError> {
        self.connection
            .query_row(
                "SELECT count(*) FROM runs WHERE run_id = ?1",
                [run_id.as_str()],
                |r| r.get::<_, i64>(0),
            )
            .map(|n| n > 0)
            .map_err(|e| self.sql_error(e))
    }

    /// The rows that match `filter`, oldest first.
    pub fn entries(&self, filter: &Filter) -> Result<Vec<Entry>, HistoryError> {
        // A file read without migrating lacks the columns of later versions.
        let error = if self.version >= 2 { "error" } else { "NULL" };
        let change = if self.version >= 3 {
            "change_position_mm, change_axis_deg"
        } else {
            "NULL, NULL"
        };
        let run_id = if self.version >= 4 { "run_id" } else { "NULL" };
        let mut statement = self
            .connection
            .prepare(&format!(
                "SELECT id, kind, time_unix_s, cell, sensor, tool, estimator,
                    tcf_x_mm, tcf_y_mm, tcf_z_mm, tcf_qw, tcf_qx, tcf_qy, tcf_qz,
                    deviation_position_mm, deviation_axis_deg, tolerance_mm, tolerance_deg,
                    verdict, repeat_runs, repeatability_mm, note, trace_path, software, {error},
                    {change}, {run_id}
                 FROM runs
                 WHERE (?1 IS NULL OR tool = ?1) AND (?2 IS NULL OR cell = ?2)
                    AND (?3 IS NULL OR kind = ?3) AND (?4 IS NULL OR sensor = ?4)
                    AND (?5 IS NULL OR time_unix_s >= ?5) AND (?6 IS NULL OR time_unix_s < ?6)
                 ORDER BY time_unix_s, id"
            ))
            .map_err(|e| self.sql_error(e))?;
        let base = self.path.parent().unwrap_or(Path::new("")).to_owned();
        let rows = statement
            .query_map(
                params![
                    filter.tool,
                    filter.cell,
                    filter.kind.map(EntryKind::name),
                    filter.sensor,
                    filter.since_unix_s,
                    filter.until_unix_s
                ],
                |r| Ok((r.get::<_, i64>(0)?, read_row(r)?)),
            )
            .map_err(|e| self.sql_error(e))?;
        let mut entries = Vec::new();
        for row in rows {
            let (id, raw) = row.map_err(|e| self.sql_error(e))?;
            entries.push(raw.entry(&base).map_err(|problem| HistoryError::Row {
                path: self.path.display().to_string(),
                id,
                problem,
            })?);
        }
        Ok(entries)
    }

    /// The tools named in the history, in alphabetical order.
    pub fn tools(&self) -> Result<Vec<String>, HistoryError> {
        let mut statement = self
            .connection
            .prepare("SELECT DISTINCT tool FROM runs ORDER BY tool")
            .map_err(|e| self.sql_error(e))?;
        let rows = statement
            .query_map([], |r| r.get::<_, String>(0))
            .map_err(|e| self.sql_error(e))?;
        rows.collect::<Result<_, _>>()
            .map_err(|e| self.sql_error(e))
    }
}

/// The trace folder of the history at `path`: `traces` beside it.
pub fn trace_folder_of(path: &Path) -> PathBuf {
    path.parent().unwrap_or(Path::new(".")).join(TRACE_FOLDER)
}

fn no_data_folder() -> HistoryError {
    HistoryError::Io {
        path: "the data folder".into(),
        source: std::io::Error::other(
            "no home folder is set (HOME, XDG_DATA_HOME or APPDATA); choose a file with --db",
        ),
    }
}

/// A row as SQLite returns it (the columns in the order [`HistoryDb::entries`] selects).
fn read_row(r: &rusqlite::Row<'_>) -> rusqlite::Result<Row> {
    Ok(Row {
        run_id: r.get(27)?,
        kind: r.get(1)?,
        time_unix_s: r.get(2)?,
        cell: r.get(3)?,
        sensor: r.get(4)?,
        tool: r.get(5)?,
        estimator: r.get(6)?,
        pose: [
            r.get(7)?,
            r.get(8)?,
            r.get(9)?,
            r.get(10)?,
            r.get(11)?,
            r.get(12)?,
            r.get(13)?,
        ],
        deviation: [r.get(14)?, r.get(15)?],
        tolerance: [r.get(16)?, r.get(17)?],
        verdict: r.get(18)?,
        repeat_runs: r.get(19)?,
        repeatability_mm: r.get(20)?,
        note: r.get(21)?,
        trace_path: r.get(22)?,
        software: r.get(23)?,
        error: r.get(24)?,
        change: [r.get(25)?, r.get(26)?],
    })
}

#[cfg(test)]
mod tests;
