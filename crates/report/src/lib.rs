//! The commissioning report: a PDF a technician prints and signs, with the cell, sensor and
//! tool names, the sensor commissioning (A to D, frame, beam angle, verdict), the reference
//! TCF, the latest calibrations, the plots of the last run and of the drift, and a sign-off.
//!
//! [`ReportInput`] is plain data so that any source can fill it: a session file and a trace
//! ([`ReportInput::from_session`]), then the calibration history of the session's tool
//! ([`ReportInput::add_history`]: the dated calibrations, the drift, the latest trace). A
//! section whose data is missing says what is missing and how to get it.
#![forbid(unsafe_code)]

use tcfcal_core::{geometry, procedure, software_version};
use tcfcal_history as history;
use tcfcal_job::{files, series, session, workflow};

mod chart;
mod figures;
pub mod pdf;
mod sections;

use std::path::Path;

use crate::files::results::CalibrationReport;
use crate::files::trace::TraceFile;
use crate::history::{Entry, EntryKind, TraceState, Verdict};
use crate::procedure::{CalibrationKind, Estimator};
use crate::session::SessionFile;
use crate::workflow::{CellChoice, Commissioned, Identifiers};
use pdf::{ACCENT, BODY_WIDTH, Document, Font, GREY, MARGIN_LEFT};

/// Why a report cannot be made.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error(transparent)]
    Session(#[from] crate::session::SessionError),
    #[error("{0}")]
    Trace(String),
    #[error(transparent)]
    Write(#[from] crate::files::FileError),
}

/// One calibration or check in the report's table.
#[derive(Debug, Clone, PartialEq)]
pub struct ReportCalibration {
    /// When it ran (UTC, as printed), if known; a session keeps no time.
    pub time_utc: Option<String>,
    pub kind: CalibrationKind,
    pub estimator: Estimator,
    /// The measured tool point in the flange frame, mm.
    pub tcp_mm: [f64; 3],
    /// Deviation of the measured TCF from the reference: position mm, axis degrees.
    pub deviation_mm: f64,
    pub deviation_deg: f64,
    /// Whether the robot's TCF was within tolerance of the measured one.
    pub within_tolerance: bool,
    /// The whole result, where it is known (the session's, or the recorded run's trace).
    pub full: Option<CalibrationReport>,
}

impl ReportCalibration {
    pub fn of_report(time_utc: Option<String>, report: &CalibrationReport) -> Self {
        ReportCalibration {
            time_utc,
            kind: report.kind,
            estimator: report.applied_estimator,
            tcp_mm: report.tcf.position_mm,
            deviation_mm: report.deviation_from_reference.position_mm,
            deviation_deg: report.deviation_from_reference.axis_deg,
            within_tolerance: report.within_tolerance,
            full: Some(report.clone()),
        }
    }

    /// A reference, calibration or check recorded in the history (`None` for other kinds);
    /// the whole result comes from its trace when the trace is still there.
    pub fn of_entry(entry: &Entry) -> Option<Self> {
        let kind = match entry.kind {
            EntryKind::Reference => CalibrationKind::Reference,
            EntryKind::Calibration => CalibrationKind::Full,
            EntryKind::Check => CalibrationKind::Check,
            EntryKind::Commissioning | EntryKind::Repeat => return None,
        };
        let tcp = entry.flange_from_tool?.translation.vector;
        let full = match entry.trace_state() {
            TraceState::Present(path) => TraceFile::read(&path)
                .ok()
                .and_then(|t| t.result)
                .and_then(|v| serde_json::from_value(v).ok()),
            _ => None,
        };
        Some(ReportCalibration {
            time_utc: Some(utc_text(entry.time_unix_s as f64)),
            kind,
            estimator: entry.estimator?,
            tcp_mm: [tcp.x, tcp.y, tcp.z],
            deviation_mm: entry.deviation_position_mm?,
            deviation_deg: entry.deviation_axis_deg?,
            within_tolerance: entry.verdict == Verdict::Within,
            full,
        })
    }
}

/// One point of the drift plot: a calibration's deviation from the reference (the tool's
/// drift) and its change from the TCF in use then (what its verdict judged against the
/// tolerance; none in history rows of older builds).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriftPoint {
    /// Seconds since 1970-01-01 UTC.
    pub unix_time_s: f64,
    pub position_mm: f64,
    pub axis_deg: f64,
    pub change_position_mm: Option<f64>,
    pub change_axis_deg: Option<f64>,
}

impl DriftPoint {
    /// The drift point of a calibration that ran at `unix_time_s` (e.g. from the history).
    pub fn of(unix_time_s: f64, report: &CalibrationReport) -> Self {
        DriftPoint {
            unix_time_s,
            position_mm: report.deviation_from_reference.position_mm,
            axis_deg: report.deviation_from_reference.axis_deg,
            change_position_mm: Some(report.change_from_current.position_mm),
            change_axis_deg: Some(report.change_from_current.axis_deg),
        }
    }
}

/// Everything the report prints.
#[derive(Debug, Clone)]
pub struct ReportInput {
    pub identifiers: Identifiers,
    /// The commissioned sensor (points, frame, perpendicularity check).
    pub commissioning: Option<Commissioned>,
    /// The reference tool's calibration.
    pub reference: Option<CalibrationReport>,
    /// The latest calibrations and checks, oldest first.
    pub calibrations: Vec<ReportCalibration>,
    /// The tolerance of the verdicts, mm and degrees.
    pub tolerance_mm: f64,
    pub tolerance_deg: f64,
    /// The last run's trace, for the beam-signal and beam-plane plots.
    pub last_trace: Option<TraceFile>,
    /// Deviations from the reference over time, oldest first.
    pub drift: Vec<DriftPoint>,
    /// "tcfcal 0.1.0".
    pub software_version: String,
    /// When the report was made, UTC, as printed.
    pub report_date_utc: String,
    /// Where the data came from (file names), as printed.
    pub sources: Vec<(String, String)>,
    /// Set when the data comes from the virtual cell: what it was. Every page then says
    /// that this is a training report, so that it is never signed as a commissioning.
    pub training: Option<String>,
    /// The TCF accepted and the one published to the robot, as the session kept them.
    pub tcf: TcfOnRobot,
}

/// What the session says of the TCF: the one accepted last and the one published to the
/// robot's program (Apply); an accepted TCF that was not published is printed loudly.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TcfOnRobot {
    /// The accepted TCF as a URScript pose.
    pub accepted: Option<String>,
    /// The last publication: its number, the TCF as a URScript pose, whether it was read back.
    pub published: Option<(i32, String, bool)>,
    /// An accepted TCF that is not the one published.
    pub not_applied: bool,
}

impl TcfOnRobot {
    /// From a session's accepted and published TCF.
    pub fn of_session(session: &SessionFile) -> Self {
        let accepted = session.current_tcf.as_ref().map(|f| f.pose());
        let published = session.published_tcf.as_ref();
        let urscript = |pose| crate::files::results::TcfReport::new(&pose).urscript;
        TcfOnRobot {
            accepted: accepted.map(urscript),
            published: published.map(|p| (p.sequence, urscript(p.tcf.pose()), p.read_back)),
            not_applied: match (accepted, published) {
                (Some(a), Some(p)) => {
                    let d = crate::geometry::TcfDeviation::between(&a, &p.tcf.pose());
                    d.position_mm > 0.002 || d.axis_deg > 1e-4
                }
                (Some(_), None) => true,
                (None, _) => false,
            },
        }
    }
}

/// What a report made from the virtual cell's data says on every page.
pub fn training_stamp(what: &str) -> String {
    format!("TRAINING: {what}. Not a commissioning of a real cell: do not sign.")
}

/// The training source of a trace, if it was recorded on the virtual cell (the worker and
/// the CLI name the source "virtual cell ...").
fn virtual_source(trace: &TraceFile) -> Option<String> {
    trace
        .source
        .starts_with("virtual cell")
        .then(|| trace.source.clone())
}

/// `YYYY-MM-DD HH:MM UTC` of a Unix time.
pub fn utc_text(unix_time_s: f64) -> String {
    crate::history::time::minutes_utc(unix_time_s.floor() as i64)
}

impl ReportInput {
    /// The report of a session (and the trace of its last run, if there is one), dated now.
    pub fn from_session(
        session: &SessionFile,
        trace: Option<TraceFile>,
        session_source: &str,
    ) -> Result<Self, ReportError> {
        let commissioning = session.commissioned(session_source)?;
        let reference = session.reference.as_ref().map(|r| r.report.clone());
        let calibrations = reference
            .iter()
            .chain(session.last_result.iter())
            .map(|report| ReportCalibration::of_report(None, report))
            .collect();
        let mut sources = vec![("Session file".to_owned(), session_source.to_owned())];
        let training = match &session.cell {
            CellChoice::Virtual { scenario, seed, .. } => {
                Some(format!("virtual cell, scenario {scenario}, seed {seed}"))
            }
            CellChoice::Ur(_) => trace.as_ref().and_then(virtual_source),
        };
        if let Some(t) = &trace {
            sources.push((
                "Run trace".to_owned(),
                format!("{} ({})", t.source, t.software),
            ));
        }
        Ok(ReportInput {
            identifiers: session.identifiers.clone(),
            commissioning,
            reference,
            calibrations,
            tolerance_mm: session.settings.tolerance_mm,
            tolerance_deg: session.settings.tolerance_deg,
            last_trace: trace,
            drift: Vec::new(),
            software_version: crate::software_version(),
            report_date_utc: utc_text(crate::history::now_unix_s() as f64),
            sources,
            training,
            tcf: TcfOnRobot::of_session(session),
        })
    }
}

/// How many of the tool's latest calibrations the report lists.
pub const LATEST_CALIBRATIONS: usize = 12;

impl ReportInput {
    /// Takes the calibrations of this report's tool from the history (`entries`, any order,
    /// any tools): the latest [`LATEST_CALIBRATIONS`] dated rows instead of the session's
    /// undated ones, the drift of every calibration and check, and, without a trace given,
    /// the latest recorded calibration's trace for the plots. Without rows for the tool the
    /// session's data stays as it is.
    pub fn add_history(&mut self, entries: &[Entry], history_source: &str) {
        let mut mine: Vec<&Entry> = entries
            .iter()
            .filter(|e| e.tool == self.identifiers.tool)
            .collect();
        mine.sort_by_key(|e| e.time_unix_s);
        let rows: Vec<(&Entry, ReportCalibration)> = mine
            .iter()
            .filter_map(|e| ReportCalibration::of_entry(e).map(|c| (*e, c)))
            .collect();
        self.sources.push((
            "History".to_owned(),
            format!(
                "{history_source} ({} recorded calibrations of this tool)",
                rows.len()
            ),
        ));
        if rows.is_empty() {
            return;
        }
        self.drift = rows
            .iter()
            .filter(|(_, c)| c.kind != CalibrationKind::Reference)
            .map(|(e, c)| DriftPoint {
                unix_time_s: e.time_unix_s as f64,
                position_mm: c.deviation_mm,
                axis_deg: c.deviation_deg,
                change_position_mm: e.change_position_mm,
                change_axis_deg: e.change_axis_deg,
            })
            .collect();
        if self.last_trace.is_none()
            && let Some(TraceState::Present(path)) = rows.last().map(|(e, _)| e.trace_state())
            && let Ok(trace) = TraceFile::read(&path)
        {
            self.sources.push((
                "Run trace".to_owned(),
                format!("{} ({})", path.display(), trace.software),
            ));
            if self.training.is_none() {
                self.training = virtual_source(&trace);
            }
            self.last_trace = Some(trace);
        }
        let skip = rows.len().saturating_sub(LATEST_CALIBRATIONS);
        self.calibrations = rows.into_iter().skip(skip).map(|(_, c)| c).collect();
    }
}

/// Writes the report atomically: a failed write leaves no file (or the old one) at `path`.
pub fn write(input: &ReportInput, path: &Path) -> Result<(), ReportError> {
    let bytes = render(input)?;
    crate::files::write_atomically(path, &bytes)?;
    Ok(())
}

/// The report as PDF bytes.
pub fn render(input: &ReportInput) -> Result<Vec<u8>, ReportError> {
    let samples = match &input.last_trace {
        Some(trace) => Some(
            series::trace_samples(trace)
                .map_err(|e| ReportError::Trace(format!("the run trace cannot be plotted: {e}")))?,
        ),
        None => None,
    };
    let ids = &input.identifiers;
    let named = |v: &str, what: &str| {
        if v.trim().is_empty() {
            format!("not named (enter the {what} name on screen 1)")
        } else {
            v.trim().to_owned()
        }
    };
    let header = format!(
        "{} | {} | {}",
        if ids.cell.trim().is_empty() {
            "cell not named"
        } else {
            ids.cell.trim()
        },
        if ids.sensor.trim().is_empty() {
            "sensor not named"
        } else {
            ids.sensor.trim()
        },
        input.report_date_utc
    );
    let mut doc = Document::new("tcfcal commissioning report", &header);
    if let Some(what) = &input.training {
        doc.stamp_every_page(&training_stamp(what));
    }

    // Title block.
    doc.y -= 20.0;
    let y = doc.y;
    doc.text_at(
        MARGIN_LEFT,
        y,
        Font::Bold,
        20.0,
        ACCENT,
        "Commissioning report",
    );
    doc.y -= 16.0;
    let y = doc.y;
    doc.text_at(
        MARGIN_LEFT,
        y,
        Font::Regular,
        10.5,
        GREY,
        "Cross-laser sensor and tool centre frame (TCF) of a robot tool",
    );
    doc.y -= 8.0;
    let block_top = doc.y;
    let mut rows: Vec<(&str, String)> = vec![
        ("Cell", named(&ids.cell, "cell")),
        ("Sensor", named(&ids.sensor, "sensor")),
        ("Tool", named(&ids.tool, "tool")),
        ("Report date", input.report_date_utc.clone()),
        ("Software", input.software_version.clone()),
    ];
    for (label, value) in &input.sources {
        rows.push((label.as_str(), value.clone()));
    }
    doc.key_values(&rows, 90.0, 9.5);
    doc.y -= 6.0;
    let block_bottom = doc.y;
    {
        let page = doc.page();
        page.set_stroke_rgb(ACCENT.0, ACCENT.1, ACCENT.2);
        page.set_line_width(0.8);
        page.rect(
            MARGIN_LEFT,
            block_bottom,
            BODY_WIDTH,
            block_top - block_bottom,
        );
        page.stroke();
    }
    sections::summary(&mut doc, input);
    sections::commissioning(&mut doc, input);
    sections::reference(&mut doc, input);
    sections::calibrations(&mut doc, input);
    figures::plots(&mut doc, input, samples.as_deref());
    sections::sign_off(&mut doc, input.training.is_some());
    let footer = format!(
        "{} | made {} | the figures come from the sources named on page 1",
        input.software_version, input.report_date_utc
    );
    Ok(doc.finish("tcfcal commissioning report", &footer))
}
