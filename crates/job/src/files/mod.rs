//! The file formats tcfcal reads and writes, each documented in `docs/formats.md`: parsing
//! with errors that name the field, and conversion to the internal units (mm, rad) at once.

pub mod jog_points;
pub mod json;
pub mod results;
pub mod stations;
pub mod trace;

use thiserror::Error;

/// A file that cannot be used, with the field and what is wrong, in one line.
#[derive(Debug, Error)]
pub enum FileError {
    #[error("cannot read {path}: {source}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error("cannot write {path}: {source}; check the folder exists and is writable")]
    Write {
        path: String,
        source: std::io::Error,
    },
    #[error("{path} is not valid JSON: {message}")]
    Syntax { path: String, message: String },
    #[error("{path}: field `{field}`: {problem}")]
    Field {
        path: String,
        field: String,
        problem: String,
    },
    #[error(
        "{path} is {kind}, not a regular file: tcfcal reads its inputs from files (save the \
         data to a file and give that)"
    )]
    NotAFile { path: String, kind: &'static str },
    #[error(
        "{path} is {size_mib} MiB, more than any {what} ({max_mib} MiB): it is not one, or \
         the wrong file was given"
    )]
    TooLarge {
        path: String,
        what: &'static str,
        size_mib: u64,
        max_mib: u64,
    },
}

/// What a path that is not a regular file is, in words ("a named pipe").
fn kind_of(file_type: &std::fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if file_type.is_fifo() {
            return "a named pipe";
        }
        if file_type.is_socket() {
            return "a socket";
        }
        if file_type.is_char_device() {
            return "a character device";
        }
        if file_type.is_block_device() {
            return "a block device";
        }
    }
    if file_type.is_dir() {
        "a folder"
    } else {
        "something other than a file"
    }
}

/// Opens an input for reading and refuses at once what is not a regular file: a named pipe
/// would block the open (or the read) until some other program writes to it, a device could
/// stream for ever. On Unix the open does not wait for a pipe's writer (`O_NONBLOCK`), and the
/// opened file is checked, not only the path, so a file swapped in between changes nothing.
pub fn open_input(path: &std::path::Path) -> Result<std::fs::File, FileError> {
    let shown = || path.display().to_string();
    let read_error = |source| FileError::Read {
        path: shown(),
        source,
    };
    let metadata = std::fs::metadata(path).map_err(read_error)?;
    if !metadata.is_file() {
        return Err(FileError::NotAFile {
            path: shown(),
            kind: kind_of(&metadata.file_type()),
        });
    }
    let mut options = std::fs::OpenOptions::new();
    options.read(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        options.custom_flags(libc::O_NONBLOCK);
    }
    let file = options.open(path).map_err(read_error)?;
    let opened = file.metadata().map_err(read_error)?;
    if !opened.is_file() {
        return Err(FileError::NotAFile {
            path: shown(),
            kind: kind_of(&opened.file_type()),
        });
    }
    Ok(file)
}

/// The bytes of an input file (see [`open_input`]), at most `max_bytes`: a larger file is
/// refused before it is read, naming `what` it should have been.
pub fn read_input(
    path: &std::path::Path,
    what: &'static str,
    max_bytes: u64,
) -> Result<Vec<u8>, FileError> {
    use std::io::Read;
    const MIB: u64 = 1 << 20;
    let file = open_input(path)?;
    let too_large = |size: u64| FileError::TooLarge {
        path: path.display().to_string(),
        what,
        size_mib: size.div_ceil(MIB),
        max_mib: max_bytes / MIB,
    };
    let size = file.metadata().map(|m| m.len()).unwrap_or(0);
    if size > max_bytes {
        return Err(too_large(size));
    }
    let mut bytes = Vec::with_capacity(usize::try_from(size).unwrap_or(0));
    // Bounded even if the file grows while it is read.
    file.take(max_bytes + 1)
        .read_to_end(&mut bytes)
        .map_err(|source| FileError::Read {
            path: path.display().to_string(),
            source,
        })?;
    if bytes.len() as u64 > max_bytes {
        return Err(too_large(bytes.len() as u64));
    }
    Ok(bytes)
}

/// The platform's data folder for tcfcal (`tcfcal` under `%APPDATA%` on Windows,
/// `~/Library/Application Support` on macOS, `$XDG_DATA_HOME` or `~/.local/share` elsewhere):
/// where the autosaved session and the history live. `None` when the environment names no
/// home at all.
pub fn data_folder() -> Option<std::path::PathBuf> {
    use std::path::PathBuf;
    let env = |name: &str| {
        std::env::var_os(name)
            .filter(|v| !v.is_empty())
            .map(PathBuf::from)
    };
    let base = if cfg!(target_os = "windows") {
        env("APPDATA")
    } else if cfg!(target_os = "macos") {
        env("HOME").map(|h| h.join("Library/Application Support"))
    } else {
        env("XDG_DATA_HOME").or_else(|| env("HOME").map(|h| h.join(".local/share")))
    }?;
    Some(base.join("tcfcal"))
}

/// The temporary files of [`write_atomically`] are named `.tcfcal-<pid>-<n>.tmp`: short, so
/// any name a file system allows for the target leaves room for them, and recognisable, so
/// leftovers of a killed process can be found ([`is_temporary_name`]).
const TEMPORARY_PREFIX: &str = ".tcfcal-";
const TEMPORARY_SUFFIX: &str = ".tmp";

/// Whether a file name is one of [`write_atomically`]'s temporary files (a killed process
/// leaves them behind).
pub fn is_temporary_name(name: &str) -> bool {
    name.strip_prefix(TEMPORARY_PREFIX)
        .and_then(|rest| rest.strip_suffix(TEMPORARY_SUFFIX))
        .and_then(|rest| rest.split_once('-'))
        .is_some_and(|(pid, call)| {
            !pid.is_empty()
                && !call.is_empty()
                && pid.bytes().all(|b| b.is_ascii_digit())
                && call.bytes().all(|b| b.is_ascii_digit())
        })
}

/// A temporary name in `dir` unique to the process and the call, so two writers never share
/// one.
fn temporary_in(dir: &std::path::Path) -> std::path::PathBuf {
    use std::sync::atomic::{AtomicU64, Ordering};
    static CALLS: AtomicU64 = AtomicU64::new(0);
    let call = CALLS.fetch_add(1, Ordering::Relaxed);
    dir.join(format!(
        "{TEMPORARY_PREFIX}{}-{call}{TEMPORARY_SUFFIX}",
        std::process::id()
    ))
}

/// The folder a file is written in (`.` for a bare name).
fn folder_of(path: &std::path::Path) -> &std::path::Path {
    path.parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(std::path::Path::new("."))
}

/// The longest file name (bytes) tcfcal writes: the limit of every common file system (ext4,
/// XFS, Btrfs, tmpfs, APFS; NTFS counts 255 UTF-16 units).
pub const MAX_FILE_NAME_BYTES: usize = 255;

/// Checks an output path before a command runs, so a long job never ends in "cannot write":
/// a file name a file system takes, a folder that exists and takes a new file, and no folder,
/// named pipe or device under the name (an output replaces a regular file whole). `what`
/// names the option (`--trace`). Nothing is left behind: the folder is probed with a
/// temporary file that is removed at once.
pub fn check_output(what: &str, path: &std::path::Path) -> Result<(), String> {
    let shown = path.display();
    let Some(name) = path.file_name() else {
        return Err(format!("{what} {shown}: give a file name, not a folder"));
    };
    let name_bytes = name.as_encoded_bytes().len();
    if name_bytes > MAX_FILE_NAME_BYTES {
        return Err(format!(
            "{what}: the file name is {name_bytes} bytes long, more than file systems allow \
             ({MAX_FILE_NAME_BYTES}); shorten it"
        ));
    }
    match std::fs::metadata(path) {
        Ok(m) if m.is_file() => {}
        Ok(m) => {
            return Err(format!(
                "{what} {shown} is {}: give the path of a file to write",
                kind_of(&m.file_type())
            ));
        }
        Err(_) => {}
    }
    let folder = folder_of(path);
    if !folder.is_dir() {
        return Err(format!(
            "{what} {shown}: the folder {} does not exist; create it or write elsewhere",
            folder.display()
        ));
    }
    let probe = temporary_in(folder);
    match std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe)
    {
        Ok(file) => {
            drop(file);
            let _ = std::fs::remove_file(&probe);
            Ok(())
        }
        Err(e) => Err(format!(
            "{what} {shown}: cannot write in the folder {} ({e}); choose a folder you may write in",
            folder.display()
        )),
    }
}

/// Writes a file atomically: to a temporary file in the same folder, flushed, then renamed
/// over the target, so the target is either the old or the new content, never half.
pub fn write_atomically(path: &std::path::Path, bytes: &[u8]) -> Result<(), FileError> {
    use std::io::Write;
    let shown = path.display().to_string();
    let write_error = |source: std::io::Error| FileError::Write {
        path: shown.clone(),
        source,
    };
    let temporary = temporary_in(folder_of(path));
    let result = (|| {
        let mut file = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&temporary)?;
        file.write_all(bytes)?;
        file.sync_all()?;
        drop(file);
        if testing::take_rename_failure() {
            return Err(std::io::Error::other(
                "rename refused (a test's injected failure)",
            ));
        }
        std::fs::rename(&temporary, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&temporary);
    }
    result.map_err(write_error)
}

/// Whether two paths name the same file (device and inode on Unix, the canonical path
/// elsewhere), so that an output never replaces an input given under another name. A path
/// that does not exist yet is no existing file.
pub fn same_file(a: &std::path::Path, b: &std::path::Path) -> bool {
    let (Ok(ma), Ok(mb)) = (std::fs::metadata(a), std::fs::metadata(b)) else {
        return false;
    };
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        let _ = (&ma, &mb);
        ma.dev() == mb.dev() && ma.ino() == mb.ino()
    }
    #[cfg(not(unix))]
    {
        let _ = (ma, mb);
        match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
            (Ok(ca), Ok(cb)) => ca == cb,
            _ => false,
        }
    }
}

/// Refuses to write `output` (named `what`, e.g. `--out`) over any of `inputs` (each with
/// its option's name): the message names both, so the user sees which path to change.
pub fn refuse_output_over_input(
    what: &str,
    output: &std::path::Path,
    inputs: &[(&str, &std::path::Path)],
) -> Result<(), String> {
    for (name, input) in inputs {
        if same_file(output, input) {
            return Err(format!(
                "{what} {} is the same file as {name} {}: writing it would destroy that input; choose another output path",
                output.display(),
                input.display()
            ));
        }
    }
    Ok(())
}

/// Fault injection for the tests of atomic writes: the next rename in this thread fails, as
/// a full disk or a locked target would fail it, after the temporary file was written.
#[doc(hidden)]
pub mod testing {
    use std::cell::Cell;

    thread_local! {
        static FAIL_NEXT_RENAME: Cell<bool> = const { Cell::new(false) };
    }

    /// Makes the next [`super::write_atomically`] in this thread fail at its rename.
    pub fn fail_next_rename() {
        FAIL_NEXT_RENAME.with(|f| f.set(true));
    }

    pub(super) fn take_rename_failure() -> bool {
        FAIL_NEXT_RENAME.with(|f| f.replace(false))
    }
}
