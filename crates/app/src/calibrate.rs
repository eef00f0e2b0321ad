//! Screens 4 and 5, the reference tool and calibrate / check: what Start runs, the settings
//! the calibrations run with (the oblique correction among them: its one place), the
//! reference, the TCF accepted and the one published to the robot, and the last result.

use nalgebra::Isometry3;

use super::messages::Messages;
use super::{MeasuredFor, Publication, ReferenceTool, RobotTcf, RunKind};
use crate::files::results::CalibrationReport;
use crate::geometry::TcfDeviation;
use crate::procedure::{CalibrationKind, CalibrationResult, CalibrationSettings};

/// A finished calibration or check, with the truth beside it on the virtual cell.
#[derive(Debug, Clone)]
pub struct Finished {
    pub result: CalibrationResult,
    pub report: CalibrationReport,
    /// The true tool frame during the run (virtual cell only).
    pub truth: Option<Isometry3<f64>>,
    /// Whether the technician accepted it as the robot's new TCF.
    pub accepted: bool,
    /// The robot's TCF its verdict judged against (`None`: measured before connecting, as
    /// never happens, or a result of an older build).
    pub judged_against: Option<RobotTcf>,
}

impl Finished {
    /// The applied result's error against the truth (virtual cell only).
    pub fn error_against_truth(&self) -> Option<TcfDeviation> {
        self.truth
            .map(|t| TcfDeviation::between(&self.result.flange_from_tool, &t))
    }
}

/// Screens 4 and 5's state.
#[derive(Debug, Clone)]
pub struct CalibrateScreen {
    /// What Start on screen 5 runs.
    pub kind: CalibrationKind,
    /// What the calibrations run with; `settings.oblique_correction` is screen 3's switch
    /// (the one place it is kept).
    pub settings: CalibrationSettings,
    pub reference: Option<ReferenceTool>,
    /// The TCF the technician accepted last (Accept, or Apply). The robot's program uses it
    /// only once it is published ([`super::Model::robot_tcf`]).
    pub accepted_tcf: Option<Isometry3<f64>>,
    /// The last TCF published to the robot's program (Apply), as reported back.
    pub published: Option<Publication>,
    pub last: Option<Finished>,
    /// The last result of an opened session: shown (never applied) and saved again until
    /// this app measures a result of its own.
    pub opened_result: Option<CalibrationReport>,
}

impl Default for CalibrateScreen {
    fn default() -> Self {
        CalibrateScreen {
            kind: CalibrationKind::Full,
            settings: CalibrationSettings::default(),
            reference: None,
            accepted_tcf: None,
            published: None,
            last: None,
            opened_result: None,
        }
    }
}

impl CalibrateScreen {
    /// The results go: a new frame or reference makes them stale, and a new run shows only
    /// its own.
    pub(super) fn forget_results(&mut self) {
        self.last = None;
        self.opened_result = None;
    }

    /// A new sensor frame: the reference and the results measured in the old one go.
    pub(super) fn forget_frame(&mut self) {
        self.reference = None;
        self.forget_results();
    }

    /// A run of `kind` starts: a calibration or check shows only its own result, so should
    /// it fail, no older green panel stays under its error.
    pub(super) fn run_starts(&mut self, kind: RunKind) {
        if matches!(kind, RunKind::Calibration(k) if k != CalibrationKind::Reference) {
            self.forget_results();
        }
    }

    /// A calibration finished: a reference becomes the reference, a calibration or check the
    /// last result (judged against `judged_against`).
    pub(super) fn calibrated(
        &mut self,
        result: CalibrationResult,
        truth: Option<Isometry3<f64>>,
        measured_for: MeasuredFor,
        judged_against: Option<RobotTcf>,
        messages: &mut Messages,
    ) {
        let report = CalibrationReport::new(&result);
        messages.log(format!(
            "{} finished: TCF {}, {} tolerance, {:.1} s",
            RunKind::Calibration(result.kind).describe(),
            report.tcf.urscript,
            if result.within_tolerance {
                "within"
            } else {
                "outside"
            },
            result.cycle_time_s
        ));
        if result.kind == CalibrationKind::Reference {
            self.reference = Some(ReferenceTool {
                flange_from_tool: result.flange_from_tool,
                tip_detection_height_mm: result.tip_detection_height_mm,
                report,
                measured_for,
            });
            self.forget_results();
        } else {
            self.opened_result = None;
            self.last = Some(Finished {
                result,
                report,
                truth,
                accepted: false,
                judged_against,
            });
        }
    }
}
