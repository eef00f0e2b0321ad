//! What the shell reports back once it has carried out an effect (a file read or written, the
//! history recorded or read, the autosave), and how the model takes it in: the shell never
//! writes the model's fields itself.

use std::path::PathBuf;

use super::{CellChoice, Effect, HistoryRow, Model};
use crate::files::FileError;
use crate::procedure::JogStation;
use tcfcal_job::session::SessionFile;

/// A file the shell writes for the technician.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WrittenFile {
    Session,
    /// The last result as a JSON report.
    Result,
    Trace,
    /// The commissioning report (PDF).
    Report,
}

impl WrittenFile {
    fn done(self) -> &'static str {
        match self {
            WrittenFile::Session => "session saved to",
            WrittenFile::Result => "result exported to",
            WrittenFile::Trace => "trace saved to",
            WrittenFile::Report => "commissioning report written to",
        }
    }

    fn failed(self) -> &'static str {
        match self {
            WrittenFile::Session => "the session was not saved",
            WrittenFile::Result => "the result was not exported",
            WrittenFile::Trace => "the trace was not saved",
            WrittenFile::Report => "the report was not written",
        }
    }
}

/// What the shell did for the model, as the model takes it in through
/// [`Model::on_shell_event`].
#[derive(Debug)]
pub enum ShellEvent {
    /// A session file was read; `autosave`: the one restored at start.
    SessionRead {
        file: Box<SessionFile>,
        source: String,
        autosave: bool,
    },
    /// A session file could not be read (why, in words).
    SessionNotRead {
        why: String,
        autosave: bool,
    },
    Written {
        file: WrittenFile,
        path: PathBuf,
    },
    NotWritten {
        file: WrittenFile,
        why: String,
    },
    /// A trace was read and analysed: where it came from, the analysis as text and its
    /// samples as the live plots draw them.
    TraceAnalysed {
        source: String,
        text: String,
        samples: Vec<crate::series::LiveSample>,
    },
    /// A trace could not be read or analysed (why, in words).
    TraceNotAnalysed(String),
    /// A jog-stations file was read (the answer to [`Effect::OpenStationsDialog`]).
    StationsRead {
        source: String,
        stations: Box<Result<[JogStation; 4], FileError>>,
    },
    /// A finished run was recorded in the history under `tool`.
    Recorded {
        kind: &'static str,
        tool: String,
    },
    NotRecorded {
        kind: &'static str,
        why: String,
    },
    /// The history's rows and where they came from (or why there are none).
    HistoryLoaded {
        source: String,
        rows: Vec<HistoryRow>,
    },
    /// The history opened but its rows could not be read.
    HistoryNotRead(String),
    /// The history could not be opened at all.
    HistoryNotOpened(String),
    AutosaveFailed(String),
    /// A file dialog could not be shown.
    DialogFailed(String),
}

impl Model {
    /// Takes in what the shell did at `at_unix_s` (its clock); the answer may ask for more (a
    /// history shown is read again after a run was recorded).
    #[must_use = "the effects are what the shell must carry out"]
    pub fn on_shell_event(&mut self, event: ShellEvent, at_unix_s: i64) -> Vec<Effect> {
        self.messages.set_time(at_unix_s);
        match event {
            ShellEvent::SessionRead {
                file,
                source,
                autosave: true,
            } => match self.apply_session(&file, &source) {
                Ok(()) => self.log_line(format!("restored the last session from {source}")),
                Err(e) => {
                    self.messages.error =
                        Some(format!("the autosaved session was not restored: {e}"))
                }
            },
            ShellEvent::SessionRead {
                file: _,
                source,
                autosave: false,
            } if self.is_running() => {
                // The dialog was answered after a run started: the run keeps its session.
                if let Some(why) = self.run_in_the_way("opening a session") {
                    let why = format!("the session {source} was not opened: {why}");
                    self.refuse(&why);
                }
            }
            ShellEvent::SessionRead {
                file,
                source,
                autosave: false,
            } => {
                let mut model = self.clone();
                match model.apply_session(&file, &source) {
                    Ok(()) => {
                        *self = model;
                        self.messages.error = None;
                        self.log_line(format!(
                            "session opened from {source}; connect to the cell to go on"
                        ));
                        self.cell.connected = None;
                    }
                    Err(e) => {
                        self.messages.error = Some(format!("the session was not opened: {e}"))
                    }
                }
            }
            ShellEvent::SessionNotRead { why, autosave } => {
                self.messages.error = Some(if autosave {
                    format!("the autosaved session was not restored: {why}")
                } else {
                    format!("the session was not opened: {why}")
                });
            }
            ShellEvent::Written { file, path } => {
                if file == WrittenFile::Session {
                    self.unsaved = false;
                }
                let line = format!("{} {}", file.done(), path.display());
                self.messages.notice = Some(line.clone());
                self.log_line(line);
            }
            ShellEvent::NotWritten { file, why } => {
                self.messages.error = Some(format!("{}: {why}", file.failed()));
            }
            ShellEvent::TraceAnalysed {
                source,
                text,
                samples,
            } => {
                self.troubleshoot.opened(source, text, samples);
            }
            ShellEvent::TraceNotAnalysed(why) => {
                self.messages.error = Some(format!("the trace cannot be analysed: {why}"));
            }
            ShellEvent::StationsRead { source, .. } if self.is_running() => {
                if let Some(why) = self.run_in_the_way("loading the jog stations") {
                    let why = format!("the jog stations of {source} were not loaded: {why}");
                    self.refuse(&why);
                }
            }
            ShellEvent::StationsRead { source, stations } => self.stations_read(&source, *stations),
            ShellEvent::Recorded { kind, tool } => {
                let tool = if tool.trim().is_empty() {
                    "(unnamed tool)"
                } else {
                    tool.as_str()
                };
                self.log_line(format!("recorded the {kind} of {tool} in the history"));
                if self.history.rows.is_some() {
                    return vec![Effect::LoadHistory];
                }
            }
            ShellEvent::NotRecorded { kind, why } => {
                self.messages.error =
                    Some(format!("the {kind} was not recorded in the history: {why}"));
            }
            ShellEvent::HistoryLoaded { source, rows } => self.history.loaded(source, rows),
            ShellEvent::HistoryNotRead(why) => {
                self.messages.error = Some(format!("the history cannot be read: {why}"));
            }
            ShellEvent::HistoryNotOpened(why) => {
                self.history
                    .loaded(format!("not readable: {why}"), Vec::new());
                self.messages.error = Some(format!("the history cannot be opened: {why}"));
            }
            ShellEvent::AutosaveFailed(why) => self.log_line(format!("autosave failed: {why}")),
            ShellEvent::DialogFailed(why) => self.messages.error = Some(why),
        }
        Vec::new()
    }

    /// The jog stations read from a file go into the UR form.
    fn stations_read(&mut self, source: &str, stations: Result<[JogStation; 4], FileError>) {
        match (stations, &mut self.cell.choice) {
            (Ok(stations), CellChoice::Ur(setup)) => {
                for (slot, station) in setup.stations.iter_mut().zip(&stations) {
                    *slot = Some(crate::ur::pendant::values_of_pose(
                        &station.base_from_flange,
                    ));
                }
                self.unsaved = true;
                self.log_line(format!("jog stations A to D loaded from {source}"));
            }
            (Ok(_), CellChoice::Virtual { .. }) => {
                self.messages.error =
                    Some("jog stations are for a UR robot (choose UR robot on screen 1)".into());
            }
            (Err(why), _) => {
                self.messages.error = Some(format!("the jog stations were not loaded: {why}"));
            }
        }
    }
}
