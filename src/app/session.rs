//! The app's model kept in and restored from a session file (`crate::session`): what is
//! saved, and what opening a session puts back.

use super::Model;
use crate::files::trace::FrameMm;
use crate::session::{
    SessionError, SessionFile, StoredCommissioning, StoredPublication, StoredReference,
};
use crate::workflow::ReferenceTool;

impl SessionFile {
    /// What the model keeps.
    pub fn from_model(model: &Model) -> Self {
        SessionFile {
            format: crate::session::FORMAT.into(),
            version: crate::session::VERSION,
            cell: model.cell_choice.clone(),
            identifiers: model.identifiers.clone(),
            faults: model.faults,
            commissioning: model.commissioned.as_ref().map(|c| StoredCommissioning {
                points_mm: c.points.map(|p| [p.x, p.y, p.z]),
                pin_detection_height_mm: c.pin_detection_height_mm,
                measured_for: Some(c.measured_for.clone()),
                remount_overridden: model.remount_overridden,
            }),
            reference: model.reference.as_ref().map(|r| StoredReference {
                flange_from_tool: FrameMm::new(&r.flange_from_tool),
                tip_detection_height_mm: r.tip_detection_height_mm,
                report: r.report.clone(),
                measured_for: Some(r.measured_for.clone()),
            }),
            current_tcf: model.accepted_tcf.as_ref().map(FrameMm::new),
            published_tcf: model.published.as_ref().map(|p| StoredPublication {
                tcf: FrameMm::new(&p.tcf),
                sequence: p.sequence,
                read_back: p.read_back,
                site: p.site.clone(),
            }),
            calibration_kind: model.calibration_kind,
            oblique_correction: model.oblique_correction,
            settings: model.settings,
            // An opened session's result is kept until a run replaces it: opening and saving
            // again loses nothing.
            last_result: model
                .last
                .as_ref()
                .map(|l| l.report.clone())
                .or_else(|| model.opened_result.clone()),
        }
    }

    /// Puts the stored session into the model (the cell must be connected again); a session
    /// that does not pass [`SessionFile::check`] leaves the model as it was.
    pub fn apply_to(&self, model: &mut Model, source: &str) -> Result<(), SessionError> {
        self.check(source)?;
        let commissioned = self.commissioned(source)?;
        let reference = self.reference.as_ref().map(|r| ReferenceTool {
            flange_from_tool: r.flange_from_tool.pose(),
            tip_detection_height_mm: r.tip_detection_height_mm,
            report: r.report.clone(),
            measured_for: r
                .measured_for
                .clone()
                .unwrap_or_else(|| self.measured_for_of_old_files()),
        });
        model.cell_choice = self.cell.clone();
        model.identifiers = self.identifiers.clone();
        model.faults = self.faults;
        model.commissioned = commissioned;
        model.remount_overridden = self
            .commissioning
            .as_ref()
            .is_some_and(|c| c.remount_overridden);
        model.reference = reference;
        model.accepted_tcf = self.current_tcf.as_ref().map(FrameMm::pose);
        model.published = self.published_tcf.as_ref().map(|p| super::Publication {
            tcf: p.tcf.pose(),
            sequence: p.sequence,
            read_back: p.read_back,
            site: p.site.clone(),
        });
        model.calibration_kind = self.calibration_kind;
        model.oblique_correction = self.oblique_correction;
        model.settings = self.settings;
        model.last = None;
        model.opened_result = self.last_result.clone();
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
    use crate::session::SessionFile;

    #[test]
    fn an_empty_session_round_trips() {
        let mut model = Model::new();
        model.identifiers.tool = "glue nozzle G2".into();
        let file = SessionFile::from_model(&model);
        let text = file.to_json();
        let back = SessionFile::parse(&text, "test").expect("parses");
        assert_eq!(back, file);
        let mut restored = Model::new();
        back.apply_to(&mut restored, "test").expect("applies");
        assert_eq!(restored.cell_choice, model.cell_choice);
        assert_eq!(restored.identifiers, model.identifiers);
    }

    #[test]
    fn a_failed_save_leaves_the_old_file() {
        let dir = std::env::temp_dir().join(format!("tcfcal-session-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let path = dir.join("s.json");
        std::fs::write(&path, "old").expect("write");
        // At the temporary file: its folder is missing.
        let result = SessionFile::from_model(&Model::new()).write(&dir.join("no/such/s.json"));
        assert!(result.is_err());
        // At the rename, once the temporary file is written.
        crate::files::testing::fail_next_rename();
        let result = SessionFile::from_model(&Model::new()).write(&path);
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
