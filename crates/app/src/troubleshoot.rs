//! Screen 6, troubleshoot: the last run's trace, a saved trace opened to look at instead, and
//! the offline analysis of either.

use crate::files::trace::TraceFile;
use crate::series::LiveSample;
use crate::workflow::trace_analysis::{AnalysisOutput, analyze_trace};

/// A saved trace opened for troubleshooting: where it came from and its samples.
#[derive(Debug, Clone, PartialEq)]
pub struct OpenedTrace {
    pub source: String,
    pub samples: Vec<LiveSample>,
}

/// Screen 6's state.
#[derive(Debug, Clone, Default)]
pub struct TroubleshootScreen {
    /// The trace of the last run (samples, steps, result or error).
    pub last_trace: Option<Box<TraceFile>>,
    /// The trace opened on the screen, drawn there instead of the last run.
    pub opened_trace: Option<OpenedTrace>,
    /// The opened trace's analysis (or the last run's, analysed again), as text.
    pub analysis: Option<String>,
}

impl TroubleshootScreen {
    /// Back from an opened trace (and its analysis) to the last run.
    pub(super) fn close_opened(&mut self) {
        self.opened_trace = None;
        self.analysis = None;
    }

    /// A trace was opened and analysed.
    pub(super) fn opened(&mut self, source: String, text: String, samples: Vec<LiveSample>) {
        self.analysis = Some(format!("{source}\n{text}"));
        self.opened_trace = Some(OpenedTrace { source, samples });
    }

    /// Re-runs both estimators on the last run's trace, whose live plot the screen then shows.
    pub(super) fn analyse_last_run(&mut self) -> Result<(), String> {
        let Some(trace) = &self.last_trace else {
            return Err("there is no run to analyse yet".into());
        };
        self.opened_trace = None;
        self.analysis = Some(match analyze_trace(trace, AnalysisOutput::Table) {
            Ok(text) => format!("the last run, analysed again offline:\n{text}"),
            Err(why) => format!("the last run, analysed again offline: {why}"),
        });
        Ok(())
    }
}
