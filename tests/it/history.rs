//! The laptop history keeps every run and reads back what it wrote (issue 22, points 3, 4, 5,
//! 10 and 11): a busy history, runs killed while writing their traces, paths that are not
//! UTF-8 or start with `//`, read-only media, a file cut short.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use tcfcal::history::recording::{Kept, Recording};
use tcfcal::history::{Filter, HistoryDb};

fn folder(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tcfcal-it-laptop-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn tcfcal(args: &[&std::ffi::OsStr]) -> std::process::Output {
    crate::isolated_data_folder(&mut Command::new(env!("CARGO_BIN_EXE_tcfcal")))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap()
}

fn args<'a>(list: &'a [&'a str]) -> Vec<&'a std::ffi::OsStr> {
    list.iter().map(std::ffi::OsStr::new).collect()
}

fn stderr(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn entry(tool: &str) -> tcfcal::history::Entry {
    tcfcal::history::Entry::failed(
        tcfcal::history::EntryKind::Check,
        "no cut on the Y beam",
        &tcfcal::workflow::Identifiers {
            cell: "line 3".into(),
            sensor: "XL-1".into(),
            tool: tool.into(),
        },
        1_781_352_300,
    )
}

fn rows(db: &Path) -> usize {
    HistoryDb::open_read_only(db)
        .unwrap()
        .entries(&Filter::default())
        .unwrap()
        .len()
}

/// Holds the history's write lock (as another process or a backup would) for `hold`, from
/// the moment this returns.
fn hold_write_lock(db: &Path, hold: Duration) -> std::thread::JoinHandle<()> {
    let db = db.to_owned();
    let (ready, wait) = std::sync::mpsc::channel();
    let handle = std::thread::spawn(move || {
        let connection = rusqlite::Connection::open(&db).unwrap();
        connection.execute_batch("BEGIN IMMEDIATE").unwrap();
        ready.send(()).unwrap();
        std::thread::sleep(hold);
        drop(connection);
    });
    wait.recv().unwrap();
    handle
}

/// Point 3: another process takes the history's write lock before calibrate starts and
/// keeps it until 14 s after calibrate has printed its result (when it records): the run
/// waits, saying so, and is recorded whole.
#[test]
fn a_busy_history_makes_the_run_wait_not_vanish() {
    use std::io::Read;
    let dir = folder("busy");
    let db = dir.join("h.sqlite");
    HistoryDb::open(&db).unwrap();
    let lock = rusqlite::Connection::open(&db).unwrap();
    lock.execute_batch("BEGIN IMMEDIATE").unwrap();
    let mut child = crate::isolated_data_folder(&mut Command::new(env!("CARGO_BIN_EXE_tcfcal")))
        .args([
            "calibrate",
            "--scenario",
            "ideal",
            "--db",
            db.to_str().unwrap(),
        ])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // stderr read as it comes: the lock is held until calibrate says it waits (or fails),
    // then 14 s more, longer than an SQLite busy timeout of 10 s.
    let mut stderr_pipe = child.stderr.take().unwrap();
    let (tx, said) = std::sync::mpsc::channel::<String>();
    let reader = std::thread::spawn(move || {
        let mut all = String::new();
        let mut buffer = [0u8; 4096];
        while let Ok(n) = stderr_pipe.read(&mut buffer) {
            if n == 0 {
                break;
            }
            all += &String::from_utf8_lossy(&buffer[..n]);
            let _ = tx.send(all.clone());
        }
        all
    });
    let deadline = Instant::now() + crate::hang_guard(Duration::from_secs(600));
    loop {
        match said.recv_timeout(Duration::from_millis(200)) {
            Ok(text) if text.contains("is busy") || text.contains("not recorded") => break,
            Ok(_) => {}
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break,
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
                assert!(Instant::now() < deadline, "calibrate never came to record");
            }
        }
    }
    std::thread::sleep(Duration::from_secs(14));
    drop(lock);
    let status = child.wait().unwrap();
    let stderr = reader.join().unwrap();
    assert!(status.success(), "{stderr}");
    assert!(
        stderr.contains("is busy") && stderr.contains("waiting"),
        "{stderr}"
    );
    assert_eq!(rows(&db), 3);
}

/// Point 3: a history that stays busy: the run waits in the queue, said with where; the next
/// `tcfcal history` records it, once.
#[test]
fn a_history_that_stays_busy_keeps_the_run_for_the_next_command() {
    let dir = folder("stays-busy");
    let db = dir.join("h.sqlite");
    let mut recording = Recording::open_laptop(&db, None).unwrap();
    recording.set_patience(Duration::from_millis(300));
    let lock = hold_write_lock(&db, Duration::from_secs(2));
    let entry = tcfcal::history::Entry::failed(
        tcfcal::history::EntryKind::Check,
        "no cut on the Y beam",
        &tcfcal::workflow::Identifiers {
            cell: "line 3".into(),
            sensor: "XL-1".into(),
            tool: "nozzle".into(),
        },
        1_781_352_300,
    );
    let recorded = recording.record(&entry, None, &|_| {}).unwrap();
    let Kept::Waiting { file, why } = &recorded.laptop else {
        panic!("{recorded:?}");
    };
    assert!(
        file.starts_with(dir.join("waiting")) && why.contains("busy"),
        "{file:?} {why}"
    );
    let message = recorded.message(&db, None).unwrap();
    assert!(
        message.contains(&file.display().to_string()) && message.contains("tcfcal history"),
        "{message}"
    );
    lock.join().unwrap();
    drop(recording);
    for _ in 0..2 {
        let out = tcfcal(&args(&["history", "--json", "--db", db.to_str().unwrap()]));
        assert!(out.status.success(), "{}", stderr(&out));
        let listed: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(listed.as_array().unwrap().len(), 1, "{listed}");
    }
    assert!(!file.exists());
}

/// Point 4: what killed runs of older builds left (an empty file under a trace's name, a
/// half-written temporary file) is removed when the history next opens to record, and said.
#[test]
fn leftovers_of_killed_runs_are_removed_at_the_next_run() {
    let dir = folder("leftovers");
    let db = dir.join("h.sqlite");
    HistoryDb::open(&db).unwrap();
    let traces = dir.join("traces");
    std::fs::create_dir_all(&traces).unwrap();
    let empty = traces.join("20261213T120500Z-commissioning-virtual-tool-3.json");
    std::fs::write(&empty, b"").unwrap();
    let temporary = traces.join(".20261213T120500Z-calibration-virtual-tool.json.tmp-4242-0");
    std::fs::write(&temporary, vec![b'{'; 4096]).unwrap();
    let old = std::time::SystemTime::now() - Duration::from_secs(3600);
    std::fs::File::options()
        .write(true)
        .open(&temporary)
        .unwrap()
        .set_modified(old)
        .unwrap();
    // Listed by a read, which writes nothing.
    let listed = tcfcal(&args(&["history", "--db", db.to_str().unwrap()]));
    assert!(
        String::from_utf8_lossy(&listed.stdout).contains("left by killed runs"),
        "{}",
        String::from_utf8_lossy(&listed.stdout)
    );
    assert!(empty.exists() && temporary.exists());
    let out = tcfcal(&args(&[
        "calibrate",
        "--scenario",
        "ideal",
        "--db",
        db.to_str().unwrap(),
    ]));
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("killed runs left"),
        "{}",
        stderr(&out)
    );
    assert!(!empty.exists() && !temporary.exists());
    // Every trace left is complete and belongs to a row.
    let recorded = HistoryDb::open_read_only(&db)
        .unwrap()
        .entries(&Filter::default())
        .unwrap();
    let mut named: Vec<PathBuf> = recorded.iter().filter_map(|e| e.trace.clone()).collect();
    named.sort();
    let mut present: Vec<PathBuf> = std::fs::read_dir(&traces)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    present.sort();
    assert_eq!(present, named);
}

/// Point 5: a history in a folder named with a Latin-1 byte, and one under a path that
/// starts with `//`, is read back by every command that reads one.
#[cfg(unix)]
#[test]
fn a_history_at_any_path_reads_back() {
    use std::os::unix::ffi::OsStrExt;
    let base = folder("paths");
    let latin1 = base.join(std::ffi::OsStr::from_bytes(b"caf\xe9"));
    let double_slash = PathBuf::from(format!("/{}", base.join("slashes").display()));
    for dir in [latin1, double_slash] {
        std::fs::create_dir_all(&dir).unwrap();
        let db = dir.join("history.sqlite");
        // Written as calibrate writes (that always worked), read by another command.
        let mut history = HistoryDb::open(&db).unwrap();
        for tool in ["a", "b", "c"] {
            history.record(&entry(tool), None).unwrap();
        }
        drop(history);
        let listed = tcfcal(&[
            "history".as_ref(),
            "--json".as_ref(),
            "--db".as_ref(),
            db.as_os_str(),
        ]);
        assert!(listed.status.success(), "{:?}: {}", db, stderr(&listed));
        let rows: serde_json::Value = serde_json::from_slice(&listed.stdout).unwrap();
        assert_eq!(rows.as_array().unwrap().len(), 3, "{db:?}");
    }
}

/// Point 10: a history on a read-only file system is called read-only, not damaged, and
/// nothing runs before that is said.
#[cfg(unix)]
#[test]
fn a_history_on_read_only_media_is_called_read_only() {
    let dir = folder("read-only");
    let db = dir.join("h.sqlite");
    HistoryDb::open(&db).unwrap();
    let root = Command::new("id").arg("-u").output().unwrap().stdout == b"0\n";
    let out = if root {
        // A read-only mount of its own, in a mount namespace that ends with the command.
        let media = dir.join("media");
        std::fs::create_dir_all(&media).unwrap();
        let script = format!(
            "mount -t tmpfs tmpfs {m} && cp {db} {m}/h.sqlite && mount -o remount,ro {m} && exec {bin} calibrate --scenario ideal --db {m}/h.sqlite",
            m = media.display(),
            db = db.display(),
            bin = env!("CARGO_BIN_EXE_tcfcal")
        );
        crate::isolated_data_folder(&mut Command::new("unshare"))
            .args(["--mount", "sh", "-c", &script])
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .output()
            .unwrap()
    } else {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&db, std::fs::Permissions::from_mode(0o444)).unwrap();
        std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o555)).unwrap();
        let out = tcfcal(&args(&[
            "calibrate",
            "--scenario",
            "ideal",
            "--db",
            db.to_str().unwrap(),
        ]));
        std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o755)).unwrap();
        out
    };
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    let said = stderr(&out);
    assert!(
        said.contains("read-only") && !said.contains("damaged"),
        "{said}"
    );
    assert!(
        String::from_utf8_lossy(&out.stdout).is_empty(),
        "the job ran"
    );
}

/// Point 11: a history missing only its last byte is refused, byte-identical, by the
/// commands that write and those that read.
#[test]
fn a_history_cut_short_is_refused_and_kept() {
    let dir = folder("cut-short");
    let db = dir.join("h.sqlite");
    let mut history = HistoryDb::open(&db).unwrap();
    for n in 0..200 {
        history.record(&entry(&format!("tool {n}")), None).unwrap();
    }
    drop(history);
    let whole = std::fs::read(&db).unwrap();
    let short = dir.join("short.sqlite");
    std::fs::write(&short, &whole[..whole.len() - 1]).unwrap();
    let before = std::fs::read(&short).unwrap();
    for command in [
        vec![
            "calibrate",
            "--scenario",
            "ideal",
            "--db",
            short.to_str().unwrap(),
        ],
        vec!["history", "--db", short.to_str().unwrap()],
    ] {
        let out = tcfcal(&args(&command));
        assert_eq!(out.status.code(), Some(2), "{command:?}: {}", stderr(&out));
        assert!(stderr(&out).contains("cut short"), "{}", stderr(&out));
        assert_eq!(std::fs::read(&short).unwrap(), before);
    }
    assert!(!dir.join("short.sqlite-wal").exists());
}

/// The wait for a busy history is bounded: a history held far longer than the patience makes
/// the command end (the run waiting), not hang.
#[test]
fn waiting_for_a_busy_history_is_bounded() {
    let dir = folder("bounded");
    let db = dir.join("h.sqlite");
    let mut recording = Recording::open_laptop(&db, None).unwrap();
    recording.set_patience(Duration::from_millis(200));
    let lock = hold_write_lock(&db, Duration::from_secs(3));
    let started = Instant::now();
    let entry = tcfcal::history::Entry::failed(
        tcfcal::history::EntryKind::Check,
        "x",
        &tcfcal::workflow::Identifiers::default(),
        0,
    );
    let recorded = recording.record(&entry, None, &|_| {}).unwrap();
    assert!(started.elapsed() < crate::hang_guard(Duration::from_secs(1)));
    assert!(matches!(recorded.laptop, Kept::Waiting { .. }));
    lock.join().unwrap();
}
