//! The history in the model: which finished runs the shell must record (as [`Effect::Record`]),
//! and the History screen's rows as the shell loaded them. Pure: the database is the shell's.

use super::{Effect, Event, Model};
use crate::files::trace::TraceFile;
use crate::procedure::CommissioningResult;
use crate::workflow::record::RunOutcome;
use tcfcal_history::{Entry, EntryKind, TraceState};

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
    /// The record a finished run asks for: the job decided what it keeps (not a run the
    /// operator stopped, nor a refusal before anything moved) and sends it after the run's
    /// trace, so `last_trace` is this run's.
    pub(super) fn record_effects(&self, event: &Event) -> Vec<Effect> {
        let Event::Record(run) = event else {
            return Vec::new();
        };
        // A commissioning is recorded with the frame it offers and what the technician
        // decided (`Model::offer_commissioned`).
        if matches!(run.outcome, RunOutcome::Commissioned(_)) {
            return Vec::new();
        }
        let Some(mut entry) = Entry::of_run(run, 0) else {
            return Vec::new();
        };
        if let RunOutcome::Calibrated { result, .. } = &run.outcome
            && result.kind != crate::procedure::CalibrationKind::Reference
        {
            entry.note = join_note(&entry.note, &self.verdict_note());
        }
        if self.on_overridden_frame() {
            entry.note = join_note(
                &entry.note,
                "measured in a sensor frame whose RE-MOUNT verdict was overridden",
            );
        }
        vec![Effect::Record(Box::new(Record {
            entry,
            trace: self.troubleshoot.last_trace.clone(),
        }))]
    }

    /// What a verdict recorded now was judged against, and, loudly, an accepted TCF the
    /// robot does not use.
    pub(super) fn verdict_note(&self) -> String {
        let judged = self
            .robot_tcf()
            .map(|t| format!("judged against {}", t.describe()))
            .unwrap_or_default();
        match self.accepted_not_applied() {
            Some(accepted) => join_note(
                &judged,
                &format!(
                    "NOT APPLIED: the accepted TCF {} is not on the robot",
                    crate::ur::pendant::format_pose(&accepted)
                ),
            ),
            None => judged,
        }
    }

    /// The history row of a commissioning measured `how` (the shell stamps the time).
    pub(super) fn commissioning_record(
        &self,
        result: &CommissioningResult,
        how: &str,
        trace: Option<Box<TraceFile>>,
    ) -> Record {
        let mut entry = Entry::commissioning(result, &self.cell.identifiers, 0);
        entry.note = format!("{how}: {}", entry.note);
        Record { entry, trace }
    }

    /// The history row of an overridden RE-MOUNT verdict: no measurement, the decision.
    pub(super) fn override_record(&self, advice: &str) -> Record {
        let mut entry = Entry::failed(EntryKind::Commissioning, "", &self.cell.identifiers, 0);
        entry.error = None;
        entry.verdict = tcfcal_history::Verdict::Outside;
        entry.note = format!(
            "RE-MOUNT verdict overridden by the technician ({advice}); the runs after this measure in that sensor frame anyway"
        );
        Record { entry, trace: None }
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

/// A row's note with one more thing said.
fn join_note(note: &str, more: &str) -> String {
    if note.is_empty() {
        more.to_owned()
    } else {
        format!("{note}; {more}")
    }
}

/// The trace path a row would open, for the view's label.
pub fn trace_name(path: &std::path::Path) -> String {
    path.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| path.display().to_string())
}
