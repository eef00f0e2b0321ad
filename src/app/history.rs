//! The history in the model: which finished runs the shell must record (as [`Effect::Record`]),
//! and the History screen's rows as the shell loaded them. Pure: the database is the shell's.

use super::{Effect, Event, Model};
use crate::files::trace::TraceFile;
use crate::history::{Entry, EntryKind, TraceState};

/// A run for the shell to record: the entry (the shell stamps the time) and its trace.
#[derive(Debug, Clone, PartialEq)]
pub struct Record {
    pub entry: Entry,
    pub trace: Option<Box<TraceFile>>,
}

/// One row of the History screen: the entry and whether its trace can be opened.
#[derive(Debug, Clone, PartialEq)]
pub struct HistoryRow {
    pub entry: Entry,
    pub trace: TraceState,
}

/// What the History screen shows.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct HistoryScreen {
    /// The rows, oldest first; `None` until the shell has loaded them.
    pub rows: Option<Vec<HistoryRow>>,
    /// Where they come from (the database's path), or why there are none.
    pub source: String,
    /// The tool whose table and drift plot are shown.
    pub tool: Option<String>,
}

impl HistoryScreen {
    /// The tools in the history, in alphabetical order.
    pub fn tools(&self) -> Vec<String> {
        let mut tools: Vec<String> = self
            .rows
            .iter()
            .flatten()
            .map(|r| r.entry.tool.clone())
            .collect();
        tools.sort();
        tools.dedup();
        tools
    }

    /// The picked tool's rows with their index in [`HistoryScreen::rows`].
    pub fn rows_of_tool(&self) -> Vec<(usize, &HistoryRow)> {
        self.rows
            .iter()
            .flatten()
            .enumerate()
            .filter(|(_, r)| Some(&r.entry.tool) == self.tool.as_ref())
            .collect()
    }

    /// Takes in freshly loaded rows; keeps the picked tool if it is still there, else picks
    /// the tool of the newest run.
    pub fn loaded(&mut self, source: String, rows: Vec<HistoryRow>) {
        let keep = self
            .tool
            .as_ref()
            .is_some_and(|t| rows.iter().any(|r| &r.entry.tool == t));
        if !keep {
            self.tool = rows.last().map(|r| r.entry.tool.clone());
        }
        self.rows = Some(rows);
        self.source = source;
    }
}

/// The kinds of runs whose deviation from the reference shows a tool's drift.
pub fn shows_drift(kind: EntryKind) -> bool {
    matches!(
        kind,
        EntryKind::Calibration | EntryKind::Check | EntryKind::Repeat
    )
}

impl Model {
    /// The record a finished run asks for. The worker sends a run's trace before its result,
    /// so `last_trace` is this run's.
    pub(super) fn record_effects(&self, event: &Event) -> Vec<Effect> {
        let entry = match event {
            Event::Commissioned(result) => Entry::commissioning(result, &self.identifiers, 0),
            Event::Calibrated { result, .. } => Entry::calibration(
                result,
                (self.settings.tolerance_mm, self.settings.tolerance_deg),
                &self.identifiers,
                0,
            ),
            // A run that failed is kept with why (a failing check matters to maintenance);
            // one the operator stopped is not a result of the tool and is not, nor a refusal
            // before anything moved (its trace, just received, carries the same error).
            Event::Failed { kind, message } => {
                let stopped = matches!(
                    self.run,
                    super::RunState::Running {
                        stop_requested: true,
                        ..
                    }
                );
                let ran = self
                    .last_trace
                    .as_ref()
                    .is_some_and(|t| t.error.as_deref() == Some(message.as_str()));
                let kind = match kind {
                    _ if stopped || !ran => return Vec::new(),
                    super::RunKind::Commissioning => EntryKind::Commissioning,
                    super::RunKind::Calibration(k) => EntryKind::of_calibration(*k),
                    super::RunKind::Jog => return Vec::new(),
                };
                Entry::failed(kind, message, &self.identifiers, 0)
            }
            _ => return Vec::new(),
        };
        vec![Effect::Record(Box::new(Record {
            entry,
            trace: self.last_trace.clone(),
        }))]
    }

    /// The History screen's row `index` asked to open its trace.
    pub(super) fn open_history_trace(&mut self, index: usize) -> Vec<Effect> {
        let state = self
            .history
            .rows
            .as_ref()
            .and_then(|rows| rows.get(index))
            .map(|r| r.trace.clone());
        match state {
            Some(TraceState::Present(path)) => {
                self.screen = super::Screen::Troubleshoot;
                vec![Effect::OpenTraceFile(path)]
            }
            Some(TraceState::Missing(path)) => self.refuse(&format!(
                "the trace {} is missing (moved or deleted); the row stays in the history",
                path.display()
            )),
            Some(TraceState::None) => self.refuse("no trace was kept for this run"),
            Some(TraceState::InPlant) => self.refuse(
                "this run's trace is in the plant history: open the plant view of the History screen",
            ),
            None => self.refuse("that row is no longer in the history; press Refresh"),
        }
    }
}

/// The trace path a row would open, for the view's label.
pub fn trace_name(path: &std::path::Path) -> String {
    path.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| path.display().to_string())
}
