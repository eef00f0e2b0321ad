//! The one interface to a history, whichever store holds it: the laptop's SQLite file or the
//! plant's PostgreSQL database. The job, the command line and the app read through
//! [`HistoryStore`] and never ask which one they have; [`Location`] is what `--db` names.

use std::ffi::OsStr;
use std::path::{Path, PathBuf};

use super::plant::{PlantHistory, PlantTarget};
use super::{Entry, EntryKind, Filter, HistoryDb, HistoryError, RunId, Verdict};

/// What `--db` (or the app's history setting) names.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Location {
    /// A laptop history: an SQLite file.
    Laptop(PathBuf),
    /// A plant history: runs are recorded on this laptop's own history first, then sent.
    Plant(PlantTarget),
}

impl Location {
    /// Reads `--db`'s value: a `postgresql://` URI names a plant history, anything else a
    /// file (any bytes a path may hold).
    pub fn parse(value: &OsStr) -> Result<Location, String> {
        match value.to_str() {
            Some(text) if super::plant::target::is_uri(text) => {
                PlantTarget::parse(text).map(Location::Plant)
            }
            _ => Ok(Location::Laptop(PathBuf::from(value))),
        }
    }

    /// As it may be shown and saved (a plant's address never with its password).
    pub fn shown(&self) -> String {
        match self {
            Location::Laptop(path) => path.display().to_string(),
            Location::Plant(target) => target.shown(),
        }
    }
}

/// A tool's newest run that judged it (a calibration, a check, a reference, a repeat study).
#[derive(Debug, Clone, PartialEq)]
pub struct Judged {
    pub time_unix_s: i64,
    pub kind: EntryKind,
    pub verdict: Verdict,
    /// Its deviation from the reference: the tool's drift.
    pub deviation_position_mm: Option<f64>,
    pub deviation_axis_deg: Option<f64>,
    /// Its change from the TCF in use then, which the verdict judged.
    pub change_position_mm: Option<f64>,
}

/// One line of the plant overview: a cell's tool and where it stands.
#[derive(Debug, Clone, PartialEq)]
pub struct OverviewRow {
    pub cell: String,
    pub tool: String,
    /// The sensor of the newest judged run (or of the newest run).
    pub sensor: String,
    /// The newest calibration that gave a TCF (reference, calibration, repeat study).
    pub last_calibration_unix_s: Option<i64>,
    pub last_judged: Option<Judged>,
}

impl OverviewRow {
    /// How urgent a look at this tool is, most urgent first: its newest judged run failed or
    /// was outside the tolerance; it was never judged; then the longest since it was.
    fn urgency(&self) -> (u8, i64) {
        match &self.last_judged {
            Some(j) if j.verdict == Verdict::Failed => (0, j.time_unix_s),
            Some(j) if j.verdict == Verdict::Outside => (1, j.time_unix_s),
            None => (2, 0),
            Some(j) => (3, j.time_unix_s),
        }
    }

    /// Sorts rows most urgent first, then by cell and tool.
    pub fn rank(rows: &mut [OverviewRow]) {
        rows.sort_by(|a, b| {
            a.urgency()
                .cmp(&b.urgency())
                .then_with(|| a.cell.cmp(&b.cell))
                .then_with(|| a.tool.cmp(&b.tool))
        });
    }

    /// What needs doing, in a few words, as of `now`.
    pub fn attention(&self, now_unix_s: i64) -> String {
        match &self.last_judged {
            Some(j) if j.verdict == Verdict::Failed => format!("the last {} failed", j.kind.name()),
            Some(j) if j.verdict == Verdict::Outside => {
                format!("the last {} was outside the tolerance", j.kind.name())
            }
            None => "never calibrated or checked".into(),
            Some(j) => {
                let days = (now_unix_s - j.time_unix_s).max(0) / 86_400;
                format!("checked {days} d ago")
            }
        }
    }

    /// The overview of a set of runs, as the plant's query computes it in the database.
    pub fn of_entries(entries: &[Entry]) -> Vec<OverviewRow> {
        use std::collections::BTreeMap;
        let mut by_pair: BTreeMap<(&str, &str), Vec<&Entry>> = BTreeMap::new();
        for e in entries {
            by_pair
                .entry((e.cell.as_str(), e.tool.as_str()))
                .or_default()
                .push(e);
        }
        let mut rows: Vec<OverviewRow> = by_pair
            .into_iter()
            .map(|((cell, tool), runs)| {
                // `entries` are oldest first, so the last match is the newest.
                let calibration = runs.iter().rev().find(|e| {
                    matches!(
                        e.kind,
                        EntryKind::Reference | EntryKind::Calibration | EntryKind::Repeat
                    ) && e.verdict != Verdict::Failed
                });
                let judged = runs
                    .iter()
                    .rev()
                    .find(|e| e.kind != EntryKind::Commissioning);
                let newest = runs.last();
                OverviewRow {
                    cell: cell.to_owned(),
                    tool: tool.to_owned(),
                    sensor: judged
                        .or(newest)
                        .map(|e| e.sensor.clone())
                        .unwrap_or_default(),
                    last_calibration_unix_s: calibration.map(|e| e.time_unix_s),
                    last_judged: judged.map(|e| Judged {
                        time_unix_s: e.time_unix_s,
                        kind: e.kind,
                        verdict: e.verdict,
                        deviation_position_mm: e.deviation_position_mm,
                        deviation_axis_deg: e.deviation_axis_deg,
                        change_position_mm: e.change_position_mm,
                    }),
                }
            })
            .collect();
        OverviewRow::rank(&mut rows);
        rows
    }
}

/// A history to read: the same questions of either store.
pub trait HistoryStore {
    /// Where it is, as it may be shown (never with a password).
    fn shown(&self) -> String;
    /// Whether this is the plant history (for the words on screen, not for the logic).
    fn is_plant(&self) -> bool;
    /// The runs that match, oldest first.
    fn entries(&mut self, filter: &Filter) -> Result<Vec<Entry>, HistoryError>;
    /// Every cell and tool, most urgent first.
    fn overview(&mut self) -> Result<Vec<OverviewRow>, HistoryError>;
    /// A run's trace as a file on this computer: the laptop's own file, or the plant's copy
    /// fetched into `cache` (a folder of the caller's).
    fn trace_file(&mut self, entry: &Entry, cache: &Path) -> Result<PathBuf, HistoryError>;
}

impl HistoryStore for HistoryDb {
    fn shown(&self) -> String {
        self.path().display().to_string()
    }

    fn is_plant(&self) -> bool {
        false
    }

    fn entries(&mut self, filter: &Filter) -> Result<Vec<Entry>, HistoryError> {
        let mut entries = HistoryDb::entries(self, filter)?;
        if let Some(n) = filter.newest {
            entries.drain(..entries.len().saturating_sub(n));
        }
        Ok(entries)
    }

    fn overview(&mut self) -> Result<Vec<OverviewRow>, HistoryError> {
        Ok(OverviewRow::of_entries(&HistoryDb::entries(
            self,
            &Filter::default(),
        )?))
    }

    fn trace_file(&mut self, entry: &Entry, _cache: &Path) -> Result<PathBuf, HistoryError> {
        match entry.trace_state() {
            super::TraceState::Present(path) => Ok(path),
            _ => Err(HistoryError::Io {
                path: entry
                    .trace
                    .as_ref()
                    .map(|p| p.display().to_string())
                    .unwrap_or_else(|| self.shown()),
                source: std::io::Error::other(
                    "this run's trace is not there (moved, deleted or never kept)",
                ),
            }),
        }
    }
}

impl HistoryStore for PlantHistory {
    fn shown(&self) -> String {
        PlantHistory::shown(self).to_owned()
    }

    fn is_plant(&self) -> bool {
        true
    }

    fn entries(&mut self, filter: &Filter) -> Result<Vec<Entry>, HistoryError> {
        PlantHistory::entries(self, filter)
    }

    fn overview(&mut self) -> Result<Vec<OverviewRow>, HistoryError> {
        PlantHistory::overview(self)
    }

    fn trace_file(&mut self, entry: &Entry, cache: &Path) -> Result<PathBuf, HistoryError> {
        let target = PlantHistory::shown(self).to_owned();
        let missing = || HistoryError::Plant {
            target: target.clone(),
            why: "the plant history holds no trace of this run".into(),
        };
        let run_id: RunId = entry.run_id.clone().ok_or_else(missing)?;
        let path = cache.join(format!("{run_id}.json"));
        if path.is_file() {
            // Traces never change once recorded: a copy fetched before is the same.
            return Ok(path);
        }
        let bytes = self.trace(&run_id)?.ok_or_else(missing)?;
        std::fs::create_dir_all(cache).map_err(|source| HistoryError::Io {
            path: cache.display().to_string(),
            source,
        })?;
        crate::files::write_atomically(&path, &bytes)?;
        Ok(path)
    }
}

/// Opens a history to read: a laptop file read only (never created or migrated), or the
/// plant history (connected, bounded).
pub fn open_to_read(location: &Location) -> Result<Box<dyn HistoryStore>, HistoryError> {
    match location {
        Location::Laptop(path) => Ok(Box::new(HistoryDb::open_read_only(path)?)),
        Location::Plant(target) => Ok(Box::new(PlantHistory::connect(target)?)),
    }
}
