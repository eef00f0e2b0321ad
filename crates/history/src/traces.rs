//! The laptop history's trace folder: a run's trace appears under its name complete or not
//! at all, and what a killed run left (a temporary file, an empty file under a trace's name
//! from an older build) is found and removed the next time the history opens to write.

use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use super::{Entry, HistoryError, Leftovers, time};

/// How many traces of one second, kind and tool get their own name.
const MAX_TRACE_NAMES: u32 = 10_000;
/// A temporary file untouched this long belongs to no running process any more: a trace of
/// 60 s at 500 Hz is written in well under a second.
const STALE_AFTER: Duration = Duration::from_secs(10 * 60);
/// What every temporary file in the folder is named with (ours: `.tmp-<pid>-<n>`; older
/// builds' atomic writes: `.<name>.tmp-<pid>-<n>`).
const TEMPORARY_MARK: &str = ".tmp-";

/// `<time>-<kind>-<tool>`: the name of a run's trace without its number and extension.
pub fn stem(entry: &Entry) -> String {
    let tool: String = entry
        .tool
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '-'
            }
        })
        .take(40)
        .collect();
    let tool = if tool.trim_matches('-').is_empty() {
        "unnamed".into()
    } else {
        tool
    };
    format!(
        "{}-{}-{tool}",
        time::compact(entry.time_unix_s),
        entry.kind.name()
    )
}

fn io(path: &Path, source: std::io::Error) -> HistoryError {
    HistoryError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// Writes `bytes` as `<stem>.json` (or `<stem>-<n>.json` when taken) in `folder`: first to a
/// short temporary name, flushed, then linked under the first free name (a hard link is
/// created only if the name is free, so two processes never share one, and the name shows
/// the whole file from its first instant). Where the file system has no hard links (FAT),
/// the temporary file is renamed onto a free name instead.
pub fn keep(folder: &Path, stem: &str, bytes: &[u8]) -> Result<PathBuf, HistoryError> {
    use std::io::Write;
    static CALLS: AtomicU64 = AtomicU64::new(0);
    std::fs::create_dir_all(folder).map_err(|e| io(folder, e))?;
    let call = CALLS.fetch_add(1, Ordering::Relaxed);
    let temporary = folder.join(format!("{TEMPORARY_MARK}{}-{call}", std::process::id()));
    let written = (|| {
        let mut file = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&temporary)?;
        file.write_all(bytes)?;
        file.sync_all()
    })();
    if let Err(e) = written {
        let _ = std::fs::remove_file(&temporary);
        return Err(io(&temporary, e));
    }
    let outcome = claim(folder, stem, &temporary);
    let _ = std::fs::remove_file(&temporary);
    outcome
}

fn claim(folder: &Path, stem: &str, temporary: &Path) -> Result<PathBuf, HistoryError> {
    for n in 1..=MAX_TRACE_NAMES {
        let path = match n {
            1 => folder.join(format!("{stem}.json")),
            n => folder.join(format!("{stem}-{n}.json")),
        };
        match std::fs::hard_link(temporary, &path) {
            Ok(()) => return Ok(path),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::Unsupported | std::io::ErrorKind::PermissionDenied
                ) =>
            {
                // No hard links here: a rename onto a name that is free now (another writer
                // taking it in between is as unlikely as two runs of the same second).
                if path.exists() {
                    continue;
                }
                std::fs::rename(temporary, &path).map_err(|e| io(&path, e))?;
                return Ok(path);
            }
            Err(e) => return Err(io(&path, e)),
        }
    }
    Err(io(
        folder,
        std::io::Error::other(format!(
            "{MAX_TRACE_NAMES} traces named {stem} already; move old traces away"
        )),
    ))
}

/// What a killed run left in `folder`: temporary files not touched for [`STALE_AFTER`] and
/// empty `.json` files that no row names are removed when `remove` (else listed in
/// `to_remove`); complete traces that `known` lacks are listed as unrecorded.
pub fn leftovers(folder: &Path, known: &HashSet<PathBuf>, remove: bool) -> Leftovers {
    let mut found = Leftovers::default();
    let Ok(entries) = std::fs::read_dir(folder) else {
        return found;
    };
    let now = std::time::SystemTime::now();
    for entry in entries.flatten() {
        let path = entry.path();
        let Ok(meta) = entry.metadata() else {
            continue;
        };
        if !meta.is_file() {
            continue;
        }
        let name = entry.file_name().to_string_lossy().into_owned();
        let stale = meta
            .modified()
            .ok()
            .and_then(|m| now.duration_since(m).ok())
            .is_some_and(|age| age >= STALE_AFTER);
        let temporary = name.starts_with('.') && name.contains(TEMPORARY_MARK);
        let is_trace = name.ends_with(".json") && !name.starts_with('.');
        let garbage =
            (temporary && stale) || (is_trace && meta.len() == 0 && !known.contains(&path));
        if garbage {
            if remove && std::fs::remove_file(&path).is_ok() {
                found.removed.push(path);
            } else if !remove {
                found.to_remove.push(path);
            }
        } else if is_trace && !known.contains(&path) {
            found.unrecorded.push(path);
        }
    }
    found.removed.sort();
    found.to_remove.sort();
    found.unrecorded.sort();
    found
}
