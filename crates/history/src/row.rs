//! A run as plain values, the one shape in which every store keeps it: the laptop's SQLite
//! rows, the plant's PostgreSQL rows and the waiting runs' files all go through [`Row`], so a
//! field is converted and checked in one place.

use std::path::Path;

use nalgebra::{Isometry3, Translation3};

use super::{Entry, EntryKind, RunId, Verdict};
use crate::procedure::Estimator;

/// A run before its texts and numbers are checked.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Row {
    pub run_id: Option<String>,
    pub kind: String,
    pub time_unix_s: i64,
    pub cell: String,
    pub sensor: String,
    pub tool: String,
    pub estimator: Option<String>,
    /// x, y, z (mm), then the quaternion w, i, j, k.
    pub pose: [Option<f64>; 7],
    pub deviation: [Option<f64>; 2],
    pub change: [Option<f64>; 2],
    pub tolerance: [Option<f64>; 2],
    pub verdict: String,
    pub repeat_runs: Option<u32>,
    pub repeatability_mm: Option<f64>,
    pub note: String,
    /// The trace's path relative to the laptop history's folder (or as it was given).
    pub trace_path: Option<String>,
    pub software: String,
    pub error: Option<String>,
}

impl Row {
    /// The row of an entry; `trace_path` is where its trace is kept, as the store writes it.
    pub fn of(entry: &Entry, trace_path: Option<String>) -> Row {
        let pose = entry.flange_from_tool.map(|p| {
            let t = p.translation.vector;
            let q = p.rotation.quaternion();
            [t.x, t.y, t.z, q.w, q.i, q.j, q.k]
        });
        let at = |i: usize| pose.map(|p| p[i]);
        Row {
            run_id: entry.run_id.as_ref().map(|r| r.as_str().to_owned()),
            kind: entry.kind.name().to_owned(),
            time_unix_s: entry.time_unix_s,
            cell: entry.cell.clone(),
            sensor: entry.sensor.clone(),
            tool: entry.tool.clone(),
            estimator: entry.estimator.map(|e| e.key().to_owned()),
            pose: [at(0), at(1), at(2), at(3), at(4), at(5), at(6)],
            deviation: [entry.deviation_position_mm, entry.deviation_axis_deg],
            change: [entry.change_position_mm, entry.change_axis_deg],
            tolerance: [entry.tolerance_mm, entry.tolerance_deg],
            verdict: entry.verdict.name().to_owned(),
            repeat_runs: entry.repeat_runs,
            repeatability_mm: entry.repeatability_mm,
            note: entry.note.clone(),
            trace_path,
            software: entry.software.clone(),
            error: entry.error.clone(),
        }
    }

    /// The checked entry; a relative trace path is taken from `base`.
    pub fn entry(self, base: &Path) -> Result<Entry, String> {
        let run_id = match &self.run_id {
            None => None,
            Some(text) => Some(
                RunId::parse(text).ok_or_else(|| format!("the run id `{text}` is malformed"))?,
            ),
        };
        let kind = EntryKind::from_name(&self.kind)
            .ok_or_else(|| format!("unknown kind `{}`", self.kind))?;
        let estimator = match &self.estimator {
            None => None,
            Some(key) => {
                Some(Estimator::from_key(key).ok_or_else(|| format!("unknown estimator `{key}`"))?)
            }
        };
        let verdict = Verdict::from_name(&self.verdict)
            .ok_or_else(|| format!("unknown verdict `{}`", self.verdict))?;
        let flange_from_tool = match self.pose {
            [
                Some(x),
                Some(y),
                Some(z),
                Some(w),
                Some(i),
                Some(j),
                Some(k),
            ] => Some(Isometry3::from_parts(
                Translation3::new(x, y, z),
                // Stored from a unit quaternion: kept exactly, not renormalised, once checked.
                crate::files::trace::checked_unit_quaternion([w, i, j, k])
                    .map_err(|why| format!("the TCF's quaternion (tcf_qw..tcf_qz) {why}"))?,
            )),
            [None, None, None, None, None, None, None] => None,
            _ => return Err("the TCF is incomplete".into()),
        };
        if let Some(p) = &flange_from_tool
            && !p.translation.vector.iter().all(|v| v.is_finite())
        {
            return Err("the TCF's position is not a finite number".into());
        }
        for (name, value) in [
            ("deviation_position_mm", self.deviation[0]),
            ("deviation_axis_deg", self.deviation[1]),
            ("change_position_mm", self.change[0]),
            ("change_axis_deg", self.change[1]),
            ("tolerance_mm", self.tolerance[0]),
            ("tolerance_deg", self.tolerance[1]),
            ("repeatability_mm", self.repeatability_mm),
        ] {
            if value.is_some_and(|v| !v.is_finite()) {
                return Err(format!("{name} is not a finite number"));
            }
        }
        Ok(Entry {
            run_id,
            kind,
            time_unix_s: self.time_unix_s,
            cell: self.cell,
            sensor: self.sensor,
            tool: self.tool,
            estimator,
            flange_from_tool,
            deviation_position_mm: self.deviation[0],
            deviation_axis_deg: self.deviation[1],
            change_position_mm: self.change[0],
            change_axis_deg: self.change[1],
            tolerance_mm: self.tolerance[0],
            tolerance_deg: self.tolerance[1],
            verdict,
            repeat_runs: self.repeat_runs,
            repeatability_mm: self.repeatability_mm,
            note: self.note,
            trace: self.trace_path.map(|p| base.join(p)),
            trace_in_plant: false,
            error: self.error,
            software: self.software,
        })
    }
}
