//! The session file: what the app keeps between runs (the cell, the commissioned sensor, the
//! reference tool, the robot's current TCF, the settings, the last result), as documented JSON
//! (`docs/formats.md`). Written atomically; a corrupt or foreign file is refused whole. The
//! mapping to and from the app's model is the app's (`app::session`).

use std::path::{Path, PathBuf};

use nalgebra::Point3;
use serde::{Deserialize, Serialize};

use crate::files::results::CalibrationReport;
use crate::files::trace::FrameMm;
use crate::procedure::{CalibrationKind, CalibrationSettings};
use crate::workflow::{CellChoice, Commissioned, Identifiers, InjectedFaults, MeasuredFor};

/// The `format` field every session file carries.
pub const FORMAT: &str = "tcfcal-session";
/// The version this build writes; it reads [`VERSION_1`] files too.
pub const VERSION: u32 = 2;
/// The version before: the oblique-correction switch stood beside the settings, as a
/// top-level `oblique_correction`, and was the one that counted.
pub const VERSION_1: u32 = 1;

/// Why a session file cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    #[error("cannot read {path}: {source}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error("{path} is not a tcfcal session: {message}")]
    Foreign { path: String, message: String },
    #[error(
        "{path} is a tcfcal session of version {version}; this build reads versions {VERSION_1} and {VERSION}"
    )]
    Version { path: String, version: u32 },
    #[error("{path}: {message}")]
    Content { path: String, message: String },
    #[error(transparent)]
    Write(#[from] crate::files::FileError),
    /// Not a regular file (a named pipe, a folder) or far too large to be a session.
    #[error(transparent)]
    Input(crate::files::FileError),
}

/// The commissioned sensor as stored: the four points and the pin's detection heights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StoredCommissioning {
    /// A, B, C, D in the robot base frame, mm.
    pub points_mm: [[f64; 3]; 4],
    pub pin_detection_height_mm: [f64; 2],
    /// The cell and sensor it was measured for (absent in files of older builds: the
    /// session's own names and cell).
    #[serde(default)]
    pub measured_for: Option<MeasuredFor>,
    /// The technician overrode its RE-MOUNT verdict (written only when so).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub remount_overridden: bool,
}

/// The reference tool as stored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StoredReference {
    pub flange_from_tool: FrameMm,
    pub tip_detection_height_mm: [f64; 2],
    pub report: CalibrationReport,
    /// The tool, cell and sensor it was measured for (absent in files of older builds: the
    /// session's own names and cell).
    #[serde(default)]
    pub measured_for: Option<MeasuredFor>,
}

/// A TCF published to the robot's program, as stored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StoredPublication {
    pub tcf: FrameMm,
    /// The publication number (`IN_TCF_SEQ`).
    pub sequence: i32,
    /// Whether `tcf` was read back from the controller (else as written).
    pub read_back: bool,
    /// The cell it went to (`CellChoice::site`).
    pub site: String,
}

/// A whole session file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SessionFile {
    pub format: String,
    pub version: u32,
    pub cell: CellChoice,
    /// The cell, sensor and tool names (absent in files of older builds: empty).
    #[serde(default)]
    pub identifiers: Identifiers,
    #[serde(default)]
    pub faults: InjectedFaults,
    pub commissioning: Option<StoredCommissioning>,
    pub reference: Option<StoredReference>,
    /// The TCF accepted last (Accept or Apply); the robot uses it only once published.
    pub current_tcf: Option<FrameMm>,
    /// The last TCF published to the robot's program (Apply), as reported back (absent in
    /// files of older builds and before any publication).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub published_tcf: Option<StoredPublication>,
    pub calibration_kind: CalibrationKind,
    /// What the calibrations run with; `settings.oblique_correction` is screen 3's switch.
    pub settings: CalibrationSettings,
    /// The last calibration or check (for display; not applied on open).
    pub last_result: Option<CalibrationReport>,
}

impl SessionFile {
    /// The commissioned sensor rebuilt from the stored points (frame and check recomputed);
    /// points that give no frame are an error naming `source`.
    pub fn commissioned(&self, source: &str) -> Result<Option<Commissioned>, SessionError> {
        let Some(c) = &self.commissioning else {
            return Ok(None);
        };
        Commissioned::from_points(
            c.points_mm.map(|p| Point3::new(p[0], p[1], p[2])),
            c.pin_detection_height_mm,
            c.measured_for
                .clone()
                .unwrap_or_else(|| self.measured_for_of_old_files()),
        )
        .map(Some)
        .map_err(|e| SessionError::Content {
            path: source.into(),
            message: e.to_string(),
        })
    }

    /// What a commissioning or reference of a file that does not say was measured for: the
    /// session's own names and cell.
    pub fn measured_for_of_old_files(&self) -> MeasuredFor {
        MeasuredFor::new(&self.identifiers, &self.cell.site())
    }

    /// Checks what the JSON types cannot say: every frame finite, with a unit quaternion,
    /// within a robot cell; the settings as the form checks them; the sizes positive.
    pub fn check(&self, source: &str) -> Result<(), SessionError> {
        let content = |field: &str, problem: String| SessionError::Content {
            path: source.into(),
            message: format!("field `{field}`: {problem}"),
        };
        if let Some(r) = &self.reference {
            r.flange_from_tool
                .checked_pose()
                .map_err(|p| content("reference.flange_from_tool", p))?;
            if !r.tip_detection_height_mm.iter().all(|v| v.is_finite()) {
                return Err(content(
                    "reference.tip_detection_height_mm",
                    "holds a number that is not finite".into(),
                ));
            }
        }
        if let Some(p) = &self.published_tcf {
            p.tcf
                .checked_pose()
                .map_err(|why| content("published_tcf.tcf", why))?;
        }
        if let Some(tcf) = &self.current_tcf {
            tcf.checked_pose().map_err(|p| content("current_tcf", p))?;
        }
        if let Some(c) = &self.commissioning
            && !c.pin_detection_height_mm.iter().all(|v| v.is_finite())
        {
            return Err(content(
                "commissioning.pin_detection_height_mm",
                "holds a number that is not finite".into(),
            ));
        }
        self.settings.check().map_err(|p| content("settings", p))?;
        Ok(())
    }

    pub fn to_json(&self) -> String {
        // Plain data: serialising it cannot fail.
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// Parses a session, refusing foreign files and other versions with a message.
    pub fn parse(text: &str, source: &str) -> Result<Self, SessionError> {
        let value: serde_json::Value =
            crate::files::json::parse_value(text).map_err(|e| SessionError::Foreign {
                path: source.into(),
                message: format!("not JSON ({e})"),
            })?;
        match value.get("format").and_then(|f| f.as_str()) {
            Some(FORMAT) => {}
            _ => {
                return Err(SessionError::Foreign {
                    path: source.into(),
                    message: format!("the field `format` is not \"{FORMAT}\""),
                });
            }
        }
        let mut value = value;
        match crate::files::json::check_version(&value, VERSION) {
            Ok(()) => {}
            Err(crate::files::json::VersionProblem::Other(v)) if v == u64::from(VERSION_1) => {
                upgrade_from_version_1(&mut value).map_err(|message| SessionError::Content {
                    path: source.into(),
                    message,
                })?;
            }
            Err(crate::files::json::VersionProblem::Other(v)) => {
                return Err(SessionError::Version {
                    path: source.into(),
                    version: u32::try_from(v).unwrap_or(u32::MAX),
                });
            }
            Err(problem) => {
                return Err(SessionError::Foreign {
                    path: source.into(),
                    message: format!("the field `version` {}", problem.describe(VERSION)),
                });
            }
        }
        let file: SessionFile =
            serde_json::from_value(value).map_err(|e| SessionError::Content {
                path: source.into(),
                message: e.to_string(),
            })?;
        file.check(source)?;
        // The points must give a sensor frame (finite, within a cell), as on open.
        file.commissioned(source)?;
        Ok(file)
    }

    pub fn read(path: &Path) -> Result<Self, SessionError> {
        let text = crate::files::json::read_text(path).map_err(|e| match e {
            crate::files::FileError::Read { path, source } => SessionError::Read { path, source },
            e @ (crate::files::FileError::NotAFile { .. }
            | crate::files::FileError::TooLarge { .. }) => SessionError::Input(e),
            other => SessionError::Foreign {
                path: path.display().to_string(),
                message: other.to_string(),
            },
        })?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Writes the session atomically: a failed save leaves the old file as it was.
    pub fn write(&self, path: &Path) -> Result<(), SessionError> {
        crate::files::write_atomically(path, self.to_json().as_bytes())?;
        Ok(())
    }

    /// Writes the session as the autosave at `path`, creating its folder.
    pub fn write_autosave(&self, path: &Path) -> Result<(), SessionError> {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(|source| {
                SessionError::Write(crate::files::FileError::Write {
                    path: dir.display().to_string(),
                    source,
                })
            })?;
        }
        self.write(path)
    }
}

/// A version 1 session as version 2: its top-level `oblique_correction`, the switch that
/// counted, goes into `settings` (where version 1 files hold the default, never read).
fn upgrade_from_version_1(value: &mut serde_json::Value) -> Result<(), String> {
    let Some(file) = value.as_object_mut() else {
        return Err("not a JSON object".into());
    };
    let oblique = match file.remove("oblique_correction") {
        Some(serde_json::Value::Bool(on)) => on,
        Some(other) => {
            return Err(format!(
                "field `oblique_correction`: {other} is not true or false"
            ));
        }
        None => return Err("missing field `oblique_correction`".into()),
    };
    if let Some(settings) = file.get_mut("settings").and_then(|s| s.as_object_mut()) {
        settings.insert("oblique_correction".into(), oblique.into());
    }
    file.insert("version".into(), VERSION.into());
    Ok(())
}

/// Where the autosave lives: the platform's data folder, `tcfcal/autosave-session.json`.
pub fn autosave_path() -> Option<PathBuf> {
    Some(crate::files::data_folder()?.join("autosave-session.json"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn foreign_and_corrupt_files_are_refused() {
        let err = SessionFile::parse("{ not json", "x.json").unwrap_err();
        assert!(err.to_string().contains("not a tcfcal session"), "{err}");
        let err = SessionFile::parse(r#"{"format": "other"}"#, "x.json").unwrap_err();
        assert!(err.to_string().contains("format"), "{err}");
        let err = SessionFile::parse(r#"{"format": "tcfcal-session", "version": 99}"#, "x.json")
            .unwrap_err();
        assert!(err.to_string().contains("version 99"), "{err}");
        let err = SessionFile::parse(r#"{"format": "tcfcal-session", "version": 2}"#, "x.json")
            .unwrap_err();
        assert!(err.to_string().contains("x.json"), "{err}");
    }

    /// A session as a build of version 1 wrote it: the switch at the top, and the settings'
    /// own field at its default (it was never read).
    fn version_1_text(top_level_oblique: &str) -> String {
        let mut value = serde_json::to_value(SessionFile {
            format: FORMAT.into(),
            version: VERSION_1,
            cell: CellChoice::default(),
            identifiers: Identifiers::default(),
            faults: InjectedFaults::default(),
            commissioning: None,
            reference: None,
            current_tcf: None,
            published_tcf: None,
            calibration_kind: CalibrationKind::Full,
            settings: CalibrationSettings::default(),
            last_result: None,
        })
        .unwrap();
        assert_eq!(value["settings"]["oblique_correction"], true);
        value["oblique_correction"] = serde_json::from_str(top_level_oblique).unwrap();
        value.to_string()
    }

    #[test]
    fn a_version_1_session_keeps_its_oblique_switch_and_is_written_as_version_2() {
        // Issue 20: the model and the settings both held the switch, and the file stored
        // both; version 1's top-level one was the one that counted.
        let file = SessionFile::parse(&version_1_text("false"), "old.json").unwrap();
        assert!(!file.settings.oblique_correction);
        assert_eq!(file.version, VERSION);
        let written: serde_json::Value = serde_json::from_str(&file.to_json()).unwrap();
        assert_eq!(written["version"], 2);
        assert_eq!(written["settings"]["oblique_correction"], false);
        assert!(written.get("oblique_correction").is_none(), "{written}");
        assert_eq!(
            SessionFile::parse(&file.to_json(), "new.json").unwrap(),
            file
        );
        // The switch on is read as on.
        let on = SessionFile::parse(&version_1_text("true"), "old.json").unwrap();
        assert!(on.settings.oblique_correction);
        // A version 1 file without its switch, or with a non-boolean one, is refused naming it.
        let err = SessionFile::parse(&version_1_text("\"off\""), "old.json").unwrap_err();
        assert!(err.to_string().contains("`oblique_correction`"), "{err}");
        assert!(err.to_string().contains("old.json"), "{err}");
        let mut missing: serde_json::Value = serde_json::from_str(&version_1_text("true")).unwrap();
        missing
            .as_object_mut()
            .unwrap()
            .remove("oblique_correction");
        let err = SessionFile::parse(&missing.to_string(), "old.json").unwrap_err();
        assert!(err.to_string().contains("oblique_correction"), "{err}");
        // In version 2 the top-level field is unknown, as any other.
        let mut doubled = written.clone();
        doubled["oblique_correction"] = true.into();
        assert!(SessionFile::parse(&doubled.to_string(), "new.json").is_err());
    }
}
