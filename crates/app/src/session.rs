//! The app's model kept in and restored from a session file (`tcfcal_job::session`): what is
//! saved, and what opening a session puts back.

use super::Model;
use crate::files::trace::FrameMm;
use crate::workflow::ReferenceTool;
use tcfcal_job::session::{
    SessionError, SessionFile, StoredCommissioning, StoredPublication, StoredReference,
};

impl Model {
    /// What the model keeps, as a session file.
    pub fn session_file(&self) -> SessionFile {
        let model = self;
        SessionFile {
            format: tcfcal_job::session::FORMAT.into(),
            version: tcfcal_job::session::VERSION,
            cell: model.cell.choice.clone(),
            identifiers: model.cell.identifiers.clone(),
            faults: model.cell.faults,
            commissioning: model
                .commissioning
                .sensor
                .as_ref()
                .map(|c| StoredCommissioning {
                    points_mm: c.points.map(|p| [p.x, p.y, p.z]),
                    pin_detection_height_mm: c.pin_detection_height_mm,
                    measured_for: Some(c.measured_for.clone()),
                    remount_overridden: model.commissioning.remount_overridden,
                }),
            reference: model.calibrate.reference.as_ref().map(|r| StoredReference {
                flange_from_tool: FrameMm::new(&r.flange_from_tool),
                tip_detection_height_mm: r.tip_detection_height_mm,
                report: r.report.clone(),
                measured_for: Some(r.measured_for.clone()),
            }),
            current_tcf: model.calibrate.accepted_tcf.as_ref().map(FrameMm::new),
            published_tcf: model
                .calibrate
                .published
                .as_ref()
                .map(|p| StoredPublication {
                    tcf: FrameMm::new(&p.tcf),
                    sequence: p.sequence,
                    read_back: p.read_back,
                    site: p.site.clone(),
                }),
            calibration_kind: model.calibrate.kind,
            settings: model.calibrate.settings,
            // An opened session's result is kept until a run replaces it: opening and saving
            // again loses nothing.
            last_result: model
                .calibrate
                .last
                .as_ref()
                .map(|l| l.report.clone())
                .or_else(|| model.calibrate.opened_result.clone()),
        }
    }

    /// Puts a stored session into the model (the cell must be connected again); a session
    /// that does not pass [`SessionFile::check`] leaves the model as it was.
    pub fn apply_session(&mut self, file: &SessionFile, source: &str) -> Result<(), SessionError> {
        let model = self;
        let this = file;
        this.check(source)?;
        let commissioned = this.commissioned(source)?;
        let reference = this.reference.as_ref().map(|r| ReferenceTool {
            flange_from_tool: r.flange_from_tool.pose(),
            tip_detection_height_mm: r.tip_detection_height_mm,
            report: r.report.clone(),
            measured_for: r
                .measured_for
                .clone()
                .unwrap_or_else(|| this.measured_for_of_old_files()),
        });
        model.cell.choice = this.cell.clone();
        model.cell.identifiers = this.identifiers.clone();
        model.cell.faults = this.faults;
        model.commissioning.sensor = commissioned;
        model.commissioning.remount_overridden = this
            .commissioning
            .as_ref()
            .is_some_and(|c| c.remount_overridden);
        model.calibrate.reference = reference;
        model.calibrate.accepted_tcf = this.current_tcf.as_ref().map(FrameMm::pose);
        model.calibrate.published = this.published_tcf.as_ref().map(|p| super::Publication {
            tcf: p.tcf.pose(),
            sequence: p.sequence,
            read_back: p.read_back,
            site: p.site.clone(),
        });
        model.calibrate.kind = this.calibration_kind;
        model.calibrate.settings = this.settings;
        model.calibrate.last = None;
        model.calibrate.opened_result = this.last_result.clone();
        // A keep-or-drop, keep-or-replace or tool-change question was about what the model
        // held before.
        model.measured_elsewhere = None;
        model.frame_change = None;
        model.tool_change = None;
        model.unsaved = false;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tcfcal_job::session::SessionFile;

    #[test]
    fn an_empty_session_round_trips() {
        let mut model = Model::new();
        model.cell.identifiers.tool = "glue nozzle G2".into();
        let file = model.session_file();
        let text = file.to_json();
        let back = SessionFile::parse(&text, "test").expect("parses");
        assert_eq!(back, file);
        let mut restored = Model::new();
        restored.apply_session(&back, "test").expect("applies");
        assert_eq!(restored.cell.choice, model.cell.choice);
        assert_eq!(restored.cell.identifiers, model.cell.identifiers);
    }

    #[test]
    fn a_failed_save_leaves_the_old_file() {
        let dir = std::env::temp_dir().join(format!("tcfcal-session-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let path = dir.join("s.json");
        std::fs::write(&path, "old").expect("write");
        // At the temporary file: its folder is missing.
        let result = Model::new()
            .session_file()
            .write(&dir.join("no/such/s.json"));
        assert!(result.is_err());
        // At the rename, once the temporary file is written.
        crate::files::testing::fail_next_rename();
        let result = Model::new().session_file().write(&path);
        assert!(result.is_err());
        assert_eq!(std::fs::read_to_string(&path).expect("read"), "old");
        let left: Vec<_> = std::fs::read_dir(&dir)
            .expect("list")
            .map(|e| e.expect("entry").file_name())
            .collect();
        assert_eq!(
            left,
            vec![std::ffi::OsString::from("s.json")],
            "no temporary file left"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
