//! The shell's hands for files, without a window: carries out the model's effects that read or
//! write a file (the session and its autosave, the exported result, the trace and its offline
//! analysis, the jog stations, the commissioning report as PDF, the history) and says what came
//! of each as a [`ShellEvent`] for the model. The window (`ui`) asks the file dialogs and hands
//! their paths here; the model itself opens no file.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use tcfcal_history::{Entry, Filter, HistoryDb, HistoryError};
use tcfcal_job::session::{SessionError, SessionFile};

use super::{Effect, HistoryRow, Identifiers, Model, Record, ShellEvent, WrittenFile};

/// The autosave is written at most this often while idle (and at exit).
const AUTOSAVE_EVERY: Duration = Duration::from_secs(1);

/// Why a file could not be written, from whichever layer failed.
#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    #[error(transparent)]
    File(#[from] crate::files::FileError),
    #[error(transparent)]
    Json(#[from] serde_json::Error),
    #[error(transparent)]
    Session(#[from] SessionError),
    #[error(transparent)]
    Report(#[from] tcfcal_report::ReportError),
    #[error("the history cannot be read: {0}")]
    History(#[from] HistoryError),
}

/// Carries out the file effects; holds the history database and the autosave's state.
pub struct Executor {
    history: RunHistory,
    autosave: Option<PathBuf>,
    /// When the autosave was last written (or tried) and what it held.
    last_autosave: Option<(Instant, String)>,
}

impl Executor {
    /// Records into the history at `history` and autosaves to `autosave` (`None`: neither).
    pub fn new(history: Option<PathBuf>, autosave: Option<PathBuf>) -> Self {
        Executor {
            history: RunHistory::new(history),
            autosave,
            last_autosave: None,
        }
    }

    /// The autosaved session to restore at start, if there is one.
    pub fn restore(&self) -> Option<ShellEvent> {
        let path = self.autosave.as_ref().filter(|path| path.exists())?;
        Some(read_session(path, true))
    }

    /// Carries out an effect that needs neither a window nor the worker (record a run, read
    /// the history, open a trace); what came of it for the model. Any other effect is handed
    /// back.
    pub fn carry_out(&mut self, effect: Effect) -> Result<Option<ShellEvent>, Box<Effect>> {
        match effect {
            Effect::Record(record) => Ok(self.history.record(*record)),
            Effect::LoadHistory => Ok(Some(self.history.load())),
            Effect::OpenTraceFile(path) => Ok(Some(open_trace(&path))),
            other => Err(Box::new(other)),
        }
    }

    /// Writes `file` of `model` to `path`; how it went, for the model (`None`: there was
    /// nothing to write, as a result or a trace the model no longer has).
    pub fn write(&mut self, file: WrittenFile, path: PathBuf, model: &Model) -> Option<ShellEvent> {
        let written = match file {
            WrittenFile::Session => model.session_file().write(&path).map_err(WriteError::from),
            WrittenFile::Result => {
                let last = model.calibrate.last.as_ref()?;
                serde_json::to_string_pretty(&last.report)
                    .map_err(WriteError::from)
                    .and_then(|text| {
                        crate::files::write_atomically(&path, (text + "\n").as_bytes())
                            .map_err(WriteError::from)
                    })
            }
            WrittenFile::Trace => {
                let trace = model.troubleshoot.last_trace.as_ref()?;
                trace.write(&path).map_err(WriteError::from)
            }
            WrittenFile::Report => self.write_report(&path, model),
        };
        Some(match written {
            Ok(()) => ShellEvent::Written { file, path },
            Err(e) => ShellEvent::NotWritten {
                file,
                why: e.to_string(),
            },
        })
    }

    /// The commissioning report of the model's session, its last run and the tool's history.
    fn write_report(&mut self, path: &Path, model: &Model) -> Result<(), WriteError> {
        let session = model.session_file();
        let trace = model.report_trace();
        let history = self.history.entries_of_tool(&session.identifiers.tool);
        let mut input =
            tcfcal_report::ReportInput::from_session(&session, trace, "the app's current session")?;
        if let Some((entries, source)) = history? {
            input.add_history(&entries, &source);
        }
        tcfcal_report::write(&input, path)?;
        Ok(())
    }

    /// Writes the autosave if the session changed, at most every second and never during a
    /// run (`force`: now, whatever; at exit); a failure for the model's log.
    pub fn autosave(&mut self, model: &Model, force: bool) -> Option<ShellEvent> {
        let path = self.autosave.as_ref()?;
        if model.is_running() && !force {
            return None;
        }
        if let Some((at, _)) = &self.last_autosave
            && at.elapsed() < AUTOSAVE_EVERY
            && !force
        {
            return None;
        }
        let file = model.session_file();
        let text = file.to_json();
        let unchanged = self.last_autosave.as_ref().is_some_and(|(_, t)| *t == text);
        let written = if unchanged {
            Ok(())
        } else {
            file.write_autosave(path)
        };
        self.last_autosave = Some((Instant::now(), text));
        written
            .err()
            .map(|e| ShellEvent::AutosaveFailed(e.to_string()))
    }
}

/// A session file read for the model (`autosave`: the one restored at start).
pub fn read_session(path: &Path, autosave: bool) -> ShellEvent {
    match SessionFile::read(path) {
        Ok(file) => ShellEvent::SessionRead {
            file: Box::new(file),
            source: path.display().to_string(),
            autosave,
        },
        Err(e) => ShellEvent::SessionNotRead {
            why: e.to_string(),
            autosave,
        },
    }
}

/// A jog-stations file read for the UR form.
pub fn read_stations(path: &Path) -> ShellEvent {
    ShellEvent::StationsRead {
        source: path.display().to_string(),
        stations: Box::new(crate::files::stations::read(path)),
    }
}

/// A trace read and analysed for the troubleshoot screen.
pub fn open_trace(path: &Path) -> ShellEvent {
    let analysed = crate::files::trace::TraceFile::read(path)
        .map_err(|e| e.to_string())
        .and_then(|trace| {
            let text = crate::workflow::trace_analysis::analyze_trace(
                &trace,
                crate::workflow::trace_analysis::AnalysisOutput::Table,
            )
            .map_err(|e| e.to_string())?;
            Ok((text, crate::series::trace_samples(&trace)?))
        });
    match analysed {
        Ok((text, samples)) => ShellEvent::TraceAnalysed {
            source: path.display().to_string(),
            text,
            samples,
        },
        Err(why) => ShellEvent::TraceNotAnalysed(why),
    }
}

/// Where a save goes when no file dialog can be shown: a file in `folder` named by the cell,
/// the tool and the time, e.g. `cell_7-G2-20261213T120500Z-session.tcfcal.json`.
pub fn fallback_path(
    folder: &Path,
    what: &str,
    extension: &str,
    identifiers: &Identifiers,
    at_unix_s: i64,
) -> PathBuf {
    let name = |v: &str, none: &str| {
        let v: String = v
            .trim()
            .chars()
            .map(|c| {
                if c.is_alphanumeric() || c == '-' {
                    c
                } else {
                    '_'
                }
            })
            .collect();
        if v.is_empty() { none.to_owned() } else { v }
    };
    folder.join(format!(
        "{}-{}-{}-{what}.{extension}",
        name(&identifiers.cell, "cell"),
        name(&identifiers.tool, "tool"),
        tcfcal_history::time::compact(at_unix_s)
    ))
}

/// The history database as the shell holds it: opened at first use, and again after a
/// failure, so a refused file is reported at every run and nothing is written into it.
struct RunHistory {
    path: Option<PathBuf>,
    db: Option<HistoryDb>,
}

impl RunHistory {
    fn new(path: Option<PathBuf>) -> Self {
        RunHistory { path, db: None }
    }

    /// The database's path as shown to the technician.
    fn shown_path(&self) -> String {
        self.path
            .as_ref()
            .map(|p| p.display().to_string())
            .unwrap_or_default()
    }

    fn db(&mut self) -> Result<Option<&mut HistoryDb>, HistoryError> {
        let Some(path) = &self.path else {
            return Ok(None);
        };
        if self.db.is_none() {
            self.db = Some(HistoryDb::open(path)?);
        }
        Ok(self.db.as_mut())
    }

    /// Records a finished run, stamped now; what came of it, for the model (`None`: no
    /// history is kept).
    fn record(&mut self, record: Record) -> Option<ShellEvent> {
        let mut entry = record.entry;
        entry.time_unix_s = tcfcal_history::now_unix_s();
        let kind = entry.kind.name();
        let outcome = self.db().and_then(|db| match db {
            Some(db) => db.record(&entry, record.trace.as_deref()).map(Some),
            None => Ok(None),
        });
        match outcome {
            Ok(Some(stored)) => Some(ShellEvent::Recorded {
                kind,
                tool: stored.tool,
            }),
            Ok(None) => None,
            Err(why) => {
                self.db = None;
                Some(ShellEvent::NotRecorded {
                    kind,
                    why: why.to_string(),
                })
            }
        }
    }

    /// The rows of one tool and where they came from, for the report (`None`: no history).
    fn entries_of_tool(
        &mut self,
        tool: &str,
    ) -> Result<Option<(Vec<Entry>, String)>, HistoryError> {
        let shown = self.shown_path();
        match self.db() {
            Ok(Some(db)) => db
                .entries(&Filter::tool(tool))
                .map(|rows| Some((rows, shown))),
            Ok(None) => Ok(None),
            Err(why) => {
                self.db = None;
                Err(why)
            }
        }
    }

    /// Reads every row for the History screen.
    fn load(&mut self) -> ShellEvent {
        let shown = self.shown_path();
        match self.db() {
            Ok(Some(db)) => match db.entries(&Filter::default()) {
                Ok(entries) => ShellEvent::HistoryLoaded {
                    source: shown,
                    rows: entries
                        .into_iter()
                        .map(|entry| HistoryRow {
                            trace: entry.trace_state(),
                            entry,
                        })
                        .collect(),
                },
                Err(e) => ShellEvent::HistoryNotRead(e.to_string()),
            },
            Ok(None) => ShellEvent::HistoryLoaded {
                source: "this window was started without a history (nothing is recorded)".into(),
                rows: Vec::new(),
            },
            Err(why) => {
                self.db = None;
                ShellEvent::HistoryNotOpened(why.to_string())
            }
        }
    }
}
