//! The runs waiting on this laptop: one small file per run in `waiting/` beside the laptop
//! history, written (atomically) before the run is recorded anywhere, removed once it is in
//! every history it was meant for. A run waits when the laptop history stayed busy (another
//! process held it) or the plant history could not be reached; the next run, `tcfcal
//! history`, `tcfcal history sync` and the app pick it up. Both histories keep a run once
//! however often it is offered (its run id), so a send repeated or broken off never doubles
//! one, and a process killed at any point loses none.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::{Entry, HistoryError, Row};

/// The folder's name beside the laptop history.
pub const FOLDER: &str = "waiting";
const FORMAT: &str = "tcfcal waiting run";

/// The file of one waiting run.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct WaitingFile {
    format: String,
    version: u32,
    row: Row,
    /// Still to be recorded in the laptop history.
    laptop: bool,
    /// Still to be sent to the plant history.
    plant: bool,
}

/// A run that waits, and where.
#[derive(Debug, Clone, PartialEq)]
pub struct Waiting {
    pub file: PathBuf,
    pub entry: Entry,
    pub for_laptop: bool,
    pub for_plant: bool,
}

/// The waiting runs of one laptop history.
#[derive(Debug, Clone)]
pub struct Outbox {
    folder: PathBuf,
    /// The laptop history's folder: trace paths are stored relative to it.
    base: PathBuf,
}

impl Outbox {
    /// The queue beside the laptop history at `history`.
    pub fn beside(history: &Path) -> Outbox {
        let base = history.parent().unwrap_or(Path::new("")).to_owned();
        Outbox {
            folder: base.join(FOLDER),
            base,
        }
    }

    pub fn folder(&self) -> &Path {
        &self.folder
    }

    fn file_of(&self, entry: &Entry) -> Result<PathBuf, HistoryError> {
        let id = entry.run_id.as_ref().ok_or_else(|| HistoryError::Io {
            path: self.folder.display().to_string(),
            source: std::io::Error::other("a run without a run id cannot wait"),
        })?;
        Ok(self.folder.join(format!("{id}.json")))
    }

    /// Keeps a run (with a run id, its trace already in place) until it is in the histories
    /// named; both false removes its file.
    pub fn put(
        &self,
        entry: &Entry,
        for_laptop: bool,
        for_plant: bool,
    ) -> Result<PathBuf, HistoryError> {
        let file = self.file_of(entry)?;
        if !for_laptop && !for_plant {
            return match std::fs::remove_file(&file) {
                Ok(()) => Ok(file),
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(file),
                Err(source) => Err(HistoryError::Io {
                    path: file.display().to_string(),
                    source,
                }),
            };
        }
        std::fs::create_dir_all(&self.folder).map_err(|source| HistoryError::Io {
            path: self.folder.display().to_string(),
            source,
        })?;
        let trace = entry.trace.as_ref().map(|p| {
            p.strip_prefix(&self.base)
                .unwrap_or(p)
                .to_string_lossy()
                .into_owned()
        });
        let content = WaitingFile {
            format: FORMAT.into(),
            version: 1,
            row: Row::of(entry, trace),
            laptop: for_laptop,
            plant: for_plant,
        };
        let text = serde_json::to_vec_pretty(&content).map_err(|e| HistoryError::Io {
            path: file.display().to_string(),
            source: std::io::Error::other(e.to_string()),
        })?;
        crate::files::write_atomically(&file, &text)?;
        Ok(file)
    }

    /// The waiting runs, oldest first. A file that cannot be read is named in `unreadable`
    /// and left where it is.
    pub fn waiting(&self) -> (Vec<Waiting>, Vec<(PathBuf, String)>) {
        let mut found = Vec::new();
        let mut unreadable = Vec::new();
        let Ok(entries) = std::fs::read_dir(&self.folder) else {
            return (found, unreadable);
        };
        for dir_entry in entries.flatten() {
            let file = dir_entry.path();
            let name = dir_entry.file_name().to_string_lossy().into_owned();
            // Temporary files of a write in progress (or killed) are not runs.
            if name.starts_with('.') || !name.ends_with(".json") {
                continue;
            }
            let read = std::fs::read(&file)
                .map_err(|e| e.to_string())
                .and_then(|bytes| {
                    serde_json::from_slice::<WaitingFile>(&bytes).map_err(|e| e.to_string())
                })
                .and_then(|w| {
                    if w.format != FORMAT || w.version != 1 {
                        return Err(format!(
                            "not a waiting run of this build ({} {})",
                            w.format, w.version
                        ));
                    }
                    let entry = w.row.entry(&self.base)?;
                    Ok(Waiting {
                        file: file.clone(),
                        entry,
                        for_laptop: w.laptop,
                        for_plant: w.plant,
                    })
                });
            match read {
                Ok(w) => found.push(w),
                Err(why) => unreadable.push((file, why)),
            }
        }
        found.sort_by(|a, b| {
            (a.entry.time_unix_s, &a.entry.run_id).cmp(&(b.entry.time_unix_s, &b.entry.run_id))
        });
        (found, unreadable)
    }

    /// How many runs wait for the plant history.
    pub fn waiting_for_plant(&self) -> usize {
        self.waiting().0.iter().filter(|w| w.for_plant).count()
    }

    /// The traces the waiting runs point to (they have no row yet, and are no leftovers).
    pub fn trace_paths(&self) -> Vec<PathBuf> {
        self.waiting()
            .0
            .into_iter()
            .filter_map(|w| w.entry.trace)
            .collect()
    }
}
