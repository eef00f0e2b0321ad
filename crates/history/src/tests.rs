//! Tests of the history database: migrations, the round trip of every field, refusals that
//! leave the file as it was, and two writers at once.

use super::*;
use nalgebra::{Translation3, UnitQuaternion};

/// A fresh folder for one test (removed first, so a rerun starts clean).
fn temp_folder(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tcfcal-history-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

fn ids(tool: &str) -> Identifiers {
    Identifiers {
        cell: "line 3, station 120".into(),
        sensor: "XL-0042".into(),
        tool: tool.into(),
    }
}

/// An entry with every field set to a value of its own.
fn full_entry(trace: PathBuf) -> Entry {
    let rotation = UnitQuaternion::from_scaled_axis(nalgebra::Vector3::new(0.01, -0.02, 0.3));
    Entry {
        run_id: Some(RunId::new().unwrap()),
        kind: EntryKind::Check,
        time_unix_s: 1_781_352_300,
        cell: "line 3, station 120".into(),
        sensor: "XL-0042".into(),
        tool: "glue nozzle G2 (ø 1.2)".into(),
        estimator: Some(Estimator::Timing),
        flange_from_tool: Some(Isometry3::from_parts(
            Translation3::new(1.25, -0.375, 182.0625),
            rotation,
        )),
        deviation_position_mm: Some(0.0625),
        deviation_axis_deg: Some(0.125),
        change_position_mm: Some(0.03125),
        change_axis_deg: Some(0.5),
        tolerance_mm: Some(0.1),
        tolerance_deg: Some(0.25),
        verdict: Verdict::Outside,
        repeat_runs: Some(7),
        repeatability_mm: Some(0.0123),
        note: "the check found the tool out of tolerance".into(),
        trace: Some(trace),
        trace_in_plant: false,
        error: Some("no cut on the Y beam".into()),
        software: "tcfcal 9.9.9".into(),
    }
}

#[test]
fn a_new_file_gets_every_migration() {
    let dir = temp_folder("migrations");
    let path = dir.join("sub").join("h.sqlite");
    let db = HistoryDb::open(&path).expect("opens");
    let version: i64 = db
        .connection
        .query_row("PRAGMA user_version", [], |r| r.get(0))
        .unwrap();
    assert_eq!(version, MIGRATIONS_LEN);
    let id: i32 = db
        .connection
        .query_row("PRAGMA application_id", [], |r| r.get(0))
        .unwrap();
    assert_eq!(id, APPLICATION_ID);
    let written_by: String = db
        .connection
        .query_row(
            "SELECT value FROM meta WHERE key = 'schema_written_by'",
            [],
            |r| r.get(0),
        )
        .unwrap();
    assert_eq!(written_by, crate::software_version());
    let mode: String = db
        .connection
        .query_row("PRAGMA journal_mode", [], |r| r.get(0))
        .unwrap();
    assert_eq!(mode, "wal");
    assert!(db.entries(&Filter::default()).unwrap().is_empty());
    drop(db);
    // Opening again migrates nothing and keeps the rows.
    let mut db = HistoryDb::open(&path).expect("opens again");
    db.record(&full_entry(dir.join("t.json")), None).unwrap();
    drop(db);
    let db = HistoryDb::open(&path).expect("opens a third time");
    assert_eq!(db.entries(&Filter::default()).unwrap().len(), 1);
}

/// The number of migrations, written out: a new one must come with a test of its own.
const MIGRATIONS_LEN: i64 = 4;

/// A history an earlier build wrote: the version-1 SQL as it shipped (a frozen fixture, not
/// today's schema code) opens in this build, migrated to the latest version in place, every
/// column of every row kept, with no error and no judged change of its own (the columns of
/// versions 2 and 3); read only (a backup), it reads the same unmigrated.
#[test]
fn a_version_1_history_is_migrated_and_keeps_its_rows() {
    let dir = temp_folder("v1");
    let path = dir.join("h.sqlite");
    {
        let old = Connection::open(&path).expect("creates");
        old.execute_batch(include_str!("../../../tests/fixtures/history-v1.sql"))
            .expect("the v1 fixture loads");
    }
    let check = |rows: Vec<Entry>| {
        assert_eq!(rows.len(), 3);
        let ids = |tool: &str| {
            (
                String::from("line 3"),
                String::from("XL-0042"),
                tool.to_owned(),
            )
        };
        let c = &rows[0];
        assert_eq!(c.kind, EntryKind::Commissioning);
        assert_eq!(c.time_unix_s, 1_781_352_300);
        assert_eq!(
            (c.cell.clone(), c.sensor.clone(), c.tool.clone()),
            ids("pin")
        );
        assert_eq!(c.estimator, None);
        assert_eq!(c.flange_from_tool, None);
        assert_eq!(
            (c.deviation_position_mm, c.deviation_axis_deg),
            (None, None)
        );
        assert_eq!((c.tolerance_mm, c.tolerance_deg), (None, None));
        assert_eq!(c.verdict, Verdict::Within);
        assert_eq!((c.repeat_runs, c.repeatability_mm), (None, None));
        assert_eq!(c.note, "beam angle ε 90.010°, skew 0.020 mm: square");
        assert_eq!(c.trace, None);
        assert_eq!(c.error, None);
        assert_eq!(c.software, "tcfcal 0.0.9");

        let k = &rows[1];
        assert_eq!(k.kind, EntryKind::Calibration);
        assert_eq!(k.time_unix_s, 1_781_352_900);
        assert_eq!(
            (k.cell.clone(), k.sensor.clone(), k.tool.clone()),
            ids("glue nozzle G2")
        );
        assert_eq!(k.estimator, Some(Estimator::Timing));
        let tcf = k.flange_from_tool.expect("a TCF");
        assert_eq!(
            tcf.translation.vector,
            nalgebra::Vector3::new(1.25, -0.375, 182.0625)
        );
        let q = tcf.rotation.quaternion();
        assert_eq!([q.w, q.i, q.j, q.k], [0.6, 0.0, 0.8, 0.0]);
        assert_eq!(
            (k.deviation_position_mm, k.deviation_axis_deg),
            (Some(0.0625), Some(0.125))
        );
        assert_eq!((k.tolerance_mm, k.tolerance_deg), (Some(0.1), Some(0.25)));
        assert_eq!((k.change_position_mm, k.change_axis_deg), (None, None));
        assert_eq!(k.verdict, Verdict::Outside);
        assert_eq!((k.repeat_runs, k.repeatability_mm), (None, None));
        assert_eq!(k.note, "");
        assert_eq!(
            k.trace,
            Some(dir.join("traces/20260612T120500Z-calibration-glue-nozzle-G2.json"))
        );
        assert_eq!(k.error, None);
        assert_eq!(k.software, "tcfcal 0.0.9");

        let r = &rows[2];
        assert_eq!(r.kind, EntryKind::Repeat);
        assert_eq!(r.estimator, Some(Estimator::PoseLsq));
        let tcf = r.flange_from_tool.expect("a TCF");
        assert_eq!(
            tcf.translation.vector,
            nalgebra::Vector3::new(1.5, 0.5, 181.0)
        );
        assert_eq!(tcf.rotation, UnitQuaternion::identity());
        assert_eq!(
            (r.deviation_position_mm, r.deviation_axis_deg),
            (Some(0.03125), Some(0.0625))
        );
        assert_eq!(r.verdict, Verdict::Within);
        assert_eq!((r.repeat_runs, r.repeatability_mm), (Some(7), Some(0.0123)));
        assert_eq!(r.note, "7 of 7 calibrations of one tool state succeeded");
        assert_eq!(r.trace, None);
        assert_eq!(r.error, None);
    };
    let before = std::fs::read(&path).unwrap();
    let read_only = HistoryDb::open_read_only(&path).expect("a v1 history reads as it is");
    check(read_only.entries(&Filter::default()).expect("rows read"));
    drop(read_only);
    assert_eq!(
        std::fs::read(&path).unwrap(),
        before,
        "reading did not migrate"
    );

    let db = HistoryDb::open(&path).expect("an older history opens");
    let version: i64 = db
        .connection
        .query_row("PRAGMA user_version", [], |r| r.get(0))
        .unwrap();
    assert_eq!(version, MIGRATIONS_LEN);
    let rows = db.entries(&Filter::default()).expect("rows read");
    // Version 4 gave every old row a run id of its own.
    let ids: std::collections::BTreeSet<_> = rows
        .iter()
        .map(|e| e.run_id.clone().expect("an id"))
        .collect();
    assert_eq!(ids.len(), 3);
    check(rows);
}

/// A failed run keeps its kind, its error and its trace; it has no TCF.
/// A run offered twice (a resend) is kept once.
#[test]
fn a_run_id_is_recorded_once() {
    let dir = temp_folder("once");
    let mut db = HistoryDb::open(&dir.join("h.sqlite")).unwrap();
    let entry = full_entry(dir.join("t.json"));
    db.record(&entry, None).unwrap();
    db.record(&entry, None).unwrap();
    db.insert(&entry, &|_| {}).unwrap();
    assert_eq!(db.entries(&Filter::default()).unwrap(), vec![entry.clone()]);
    assert!(db.contains(entry.run_id.as_ref().unwrap()).unwrap());
}

/// While a trace is written, no file under a trace's name is ever empty or partial: it
/// appears whole (point 4 of issue 22).
#[test]
fn a_trace_appears_whole_or_not_at_all() {
    let dir = temp_folder("whole");
    let path = dir.join("h.sqlite");
    let mut db = HistoryDb::open(&path).unwrap();
    let mut trace = minimal_trace();
    // A few MB, so that writing it takes a while.
    trace.source = "x".repeat(4 << 20);
    let folder = dir.join("traces");
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let watcher = {
        let (folder, stop) = (folder.clone(), stop.clone());
        std::thread::spawn(move || {
            let mut looked = 0;
            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                for e in std::fs::read_dir(&folder).into_iter().flatten().flatten() {
                    let name = e.file_name().to_string_lossy().into_owned();
                    if name.ends_with(".json") && !name.starts_with('.') {
                        let len = e.metadata().map(|m| m.len()).unwrap_or(0);
                        assert!(len > 4 << 20, "{name} seen with {len} bytes");
                        looked += 1;
                    }
                }
            }
            looked
        })
    };
    for _ in 0..5 {
        db.record(
            &Entry::blank(EntryKind::Commissioning, &ids("t"), 1),
            Some(&trace),
        )
        .unwrap();
    }
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    assert!(watcher.join().unwrap() > 0);
}

/// A history missing its last byte is refused before SQLite reads it, and left as it is.
#[test]
fn a_history_cut_short_is_damaged() {
    let dir = temp_folder("short");
    let path = history_of_many_pages(&dir);
    let whole = std::fs::read(&path).unwrap();
    std::fs::write(&path, &whole[..whole.len() - 1]).unwrap();
    let before = std::fs::read(&path).unwrap();
    for error in [
        HistoryDb::open(&path).unwrap_err(),
        HistoryDb::open_read_only(&path).unwrap_err(),
    ] {
        let text = error.to_string();
        assert!(
            matches!(error, HistoryError::Damaged { .. }) && text.contains("cut short"),
            "{text}"
        );
    }
    assert_eq!(std::fs::read(&path).unwrap(), before);
}

#[test]
fn a_failed_run_is_kept_with_why() {
    let dir = temp_folder("failed");
    let mut db = HistoryDb::open(&dir.join("h.sqlite")).expect("opens");
    let entry = Entry::failed(
        EntryKind::Check,
        "no cut on the Y beam",
        &ids("nozzle"),
        1_000,
    );
    db.record(&entry, None).expect("recorded");
    let rows = db.entries(&Filter::tool("nozzle")).expect("read");
    assert_eq!(rows.len(), 1);
    assert_eq!(rows[0].verdict, Verdict::Failed);
    assert_eq!(rows[0].error.as_deref(), Some("no cut on the Y beam"));
    assert_eq!(rows[0].flange_from_tool, None);
}

#[test]
fn every_field_round_trips() {
    let dir = temp_folder("round-trip");
    let path = dir.join("h.sqlite");
    let mut db = HistoryDb::open(&path).unwrap();
    let entry = full_entry(PathBuf::from("/elsewhere/run.trace.json"));
    let stored = db.record(&entry, None).unwrap();
    assert_eq!(stored, entry);
    let mut commissioning = Entry::blank(EntryKind::Commissioning, &ids(""), -5);
    commissioning.note = "ε 90.010°".into();
    // Given no run id, the history gives it one.
    let commissioning = db.record(&commissioning, None).unwrap();
    assert!(commissioning.run_id.is_some());
    drop(db);
    let db = HistoryDb::open(&path).unwrap();
    let back = db.entries(&Filter::default()).unwrap();
    // Oldest first: the commissioning has the earlier time.
    assert_eq!(back, vec![commissioning, entry]);
}

#[test]
fn filters_pick_tool_kind_and_cell() {
    let dir = temp_folder("filters");
    let mut db = HistoryDb::open(&dir.join("h.sqlite")).unwrap();
    let mut a = full_entry(dir.join("a.json"));
    a.tool = "torch T1".into();
    a.kind = EntryKind::Calibration;
    let mut b = a.clone();
    b.run_id = Some(RunId::new().unwrap());
    b.tool = "nozzle N4".into();
    b.time_unix_s += 10;
    let mut c = b.clone();
    c.run_id = Some(RunId::new().unwrap());
    c.kind = EntryKind::Check;
    c.cell = "cell 9".into();
    for e in [&a, &b, &c] {
        db.record(e, None).unwrap();
    }
    assert_eq!(
        db.entries(&Filter::tool("torch T1")).unwrap(),
        vec![a.clone()]
    );
    assert_eq!(
        db.entries(&Filter::tool("nozzle N4")).unwrap(),
        vec![b.clone(), c.clone()]
    );
    let checks = Filter {
        kind: Some(EntryKind::Check),
        ..Filter::default()
    };
    assert_eq!(db.entries(&checks).unwrap(), vec![c.clone()]);
    let cell = Filter {
        cell: Some("cell 9".into()),
        ..Filter::default()
    };
    assert_eq!(db.entries(&cell).unwrap(), vec![c]);
    assert_eq!(db.tools().unwrap(), vec!["nozzle N4", "torch T1"]);
}

#[test]
fn a_newer_database_is_refused_and_left_byte_identical() {
    let dir = temp_folder("newer");
    let path = dir.join("h.sqlite");
    let mut db = HistoryDb::open(&path).unwrap();
    db.record(&full_entry(dir.join("t.json")), None).unwrap();
    drop(db);
    {
        // What a future build would leave: a higher version, its own name.
        let c = Connection::open(&path).unwrap();
        c.pragma_update(None, "user_version", 7).unwrap();
        c.execute(
            "UPDATE meta SET value = 'tcfcal 9.4.0' WHERE key = 'schema_written_by'",
            [],
        )
        .unwrap();
    }
    let before = std::fs::read(&path).unwrap();
    let error = HistoryDb::open(&path).unwrap_err();
    let text = error.to_string();
    assert!(
        matches!(error, HistoryError::Newer { version: 7, .. }),
        "{text}"
    );
    assert!(text.contains("schema version 7"), "{text}");
    assert!(text.contains("written by tcfcal 9.4.0"), "{text}");
    assert!(
        text.contains("open it with tcfcal 9.4.0 or newer"),
        "{text}"
    );
    assert!(
        text.contains(&format!("up to version {MIGRATIONS_LEN}")),
        "{text}"
    );
    assert_eq!(std::fs::read(&path).unwrap(), before);
}

#[test]
fn foreign_files_are_refused_and_left_as_they_are() {
    let dir = temp_folder("foreign");
    let text_file = dir.join("notes.txt");
    std::fs::write(&text_file, "shopping list: nozzles, gloves\n").unwrap();
    let error = HistoryDb::open(&text_file).unwrap_err();
    assert!(matches!(error, HistoryError::Foreign { .. }), "{error}");
    assert!(
        error.to_string().contains("not a tcfcal history"),
        "{error}"
    );
    assert_eq!(
        std::fs::read_to_string(&text_file).unwrap(),
        "shopping list: nozzles, gloves\n"
    );
    // Another program's SQLite database.
    let other = dir.join("other.sqlite");
    {
        let c = Connection::open(&other).unwrap();
        c.execute_batch("CREATE TABLE t (x); INSERT INTO t VALUES (1);")
            .unwrap();
    }
    let before = std::fs::read(&other).unwrap();
    let error = HistoryDb::open(&other).unwrap_err();
    assert!(error.to_string().contains("another program"), "{error}");
    assert_eq!(std::fs::read(&other).unwrap(), before);
}

#[test]
fn two_writers_at_once_lose_nothing() {
    let dir = temp_folder("concurrent");
    let path = dir.join("h.sqlite");
    // Both open the fresh file at the same moment: one migrates, the other waits.
    let writers: Vec<_> = (0..2)
        .map(|writer| {
            let path = path.clone();
            let dir = dir.clone();
            std::thread::spawn(move || {
                let mut db = HistoryDb::open(&path).expect("opens");
                for i in 0..40 {
                    let mut entry = full_entry(dir.join("t.json"));
                    entry.tool = format!("tool {writer}");
                    entry.time_unix_s = i;
                    db.record(&entry, None).expect("records");
                }
            })
        })
        .collect();
    for w in writers {
        w.join().expect("writer ends");
    }
    let db = HistoryDb::open(&path).unwrap();
    for writer in 0..2 {
        let rows = db.entries(&Filter::tool(format!("tool {writer}"))).unwrap();
        let times: Vec<i64> = rows.iter().map(|e| e.time_unix_s).collect();
        assert_eq!(times, (0..40).collect::<Vec<_>>());
    }
}

#[test]
fn a_trace_is_kept_beside_the_database_and_a_missing_one_is_told() {
    let dir = temp_folder("traces");
    let path = dir.join("h.sqlite");
    let mut db = HistoryDb::open(&path).unwrap();
    let trace = minimal_trace();
    let entry = Entry::blank(EntryKind::Commissioning, &ids("pin/12 mm"), 1_781_352_300);
    let first = db.record(&entry, Some(&trace)).unwrap();
    let second = db.record(&entry, Some(&trace)).unwrap();
    let first_path = first.trace.clone().unwrap();
    assert_eq!(
        first_path,
        dir.join("traces/20260613T120500Z-commissioning-pin-12-mm.json")
    );
    assert_eq!(
        second.trace.clone().unwrap(),
        dir.join("traces/20260613T120500Z-commissioning-pin-12-mm-2.json")
    );
    assert_eq!(TraceFile::read(&first_path).unwrap(), trace);
    // Stored relative to the database: the row points at the file where it is.
    let stored: String = db
        .connection
        .query_row("SELECT trace_path FROM runs ORDER BY id LIMIT 1", [], |r| {
            r.get(0)
        })
        .unwrap();
    assert_eq!(
        Path::new(&stored),
        Path::new("traces/20260613T120500Z-commissioning-pin-12-mm.json")
    );
    let rows = db.entries(&Filter::default()).unwrap();
    assert_eq!(
        rows[0].trace_state(),
        TraceState::Present(first_path.clone())
    );
    std::fs::remove_file(&first_path).unwrap();
    assert_eq!(rows[0].trace_state(), TraceState::Missing(first_path));
    assert_eq!(
        Entry::blank(EntryKind::Reference, &ids("x"), 0).trace_state(),
        TraceState::None
    );
}

/// A trace of a run that never moved, built the way the program builds one.
fn minimal_trace() -> TraceFile {
    use crate::procedure::{CommissioningPlan, CommissioningSettings, PinGeometry, Recording};
    let plan = CommissioningPlan {
        stations: std::array::from_fn(|_| crate::procedure::JogStation {
            base_from_flange: Isometry3::identity(),
        }),
        pin: PinGeometry {
            diameter_mm: 6.0,
            length_mm: 120.0,
        },
        wiring: tcfcal_core::signal::SensorWiring {
            x_beam_input: 0,
            y_beam_input: 1,
            active_low: true,
        },
        settings: CommissioningSettings::default(),
    };
    TraceFile::new(
        "by hand".into(),
        crate::files::trace::ProcedureTrace::commissioning(&plan),
        &Recording::default(),
    )
}

/// A history with enough rows to fill several pages, closed (checkpointed into the file).
fn history_of_many_pages(dir: &Path) -> PathBuf {
    let path = dir.join("h.sqlite");
    let mut db = HistoryDb::open(&path).expect("opens");
    for i in 0..200 {
        let mut entry = full_entry(dir.join("t.json"));
        entry.time_unix_s += i;
        entry.note = format!("row {i}: {}", "a note long enough to take room ".repeat(4));
        db.record(&entry, None).unwrap();
    }
    drop(db);
    assert!(std::fs::metadata(&path).unwrap().len() > 8 * 4096);
    path
}

/// A file with a page cut off the end, or a page overwritten, is refused at open, read-write
/// or read-only, and left byte-identical.
#[test]
fn a_damaged_history_is_refused_and_left_as_it_is() {
    for damage in ["truncated", "flipped"] {
        let dir = temp_folder(&format!("damaged-{damage}"));
        let path = history_of_many_pages(&dir);
        let mut bytes = std::fs::read(&path).unwrap();
        match damage {
            "truncated" => bytes.truncate(bytes.len() - 4096),
            _ => {
                for b in &mut bytes[3 * 4096..4 * 4096] {
                    *b ^= 0x5a;
                }
            }
        }
        std::fs::write(&path, &bytes).unwrap();
        for read_only in [false, true] {
            let err = if read_only {
                HistoryDb::open_read_only(&path).unwrap_err()
            } else {
                HistoryDb::open(&path).unwrap_err()
            };
            assert!(
                matches!(err, HistoryError::Damaged { .. }),
                "{damage}, read only {read_only}: {err}"
            );
            assert!(err.to_string().contains("damaged"), "{err}");
            assert_eq!(
                std::fs::read(&path).unwrap(),
                bytes,
                "{damage}: left as it was"
            );
        }
    }
}

/// Reading never creates: a missing path (or one in a missing folder) is said, and nothing
/// appears on the disk.
#[test]
fn reading_a_missing_history_creates_nothing() {
    let dir = temp_folder("missing");
    let path = dir.join("no-such-folder").join("h.sqlite");
    let err = HistoryDb::open_read_only(&path).unwrap_err();
    assert!(matches!(err, HistoryError::Missing { .. }), "{err}");
    assert!(err.to_string().contains("no history at"), "{err}");
    assert!(!dir.join("no-such-folder").exists());
    // An empty file is no history either, and stays empty.
    let empty = dir.join("empty.sqlite");
    std::fs::write(&empty, b"").unwrap();
    assert!(matches!(
        HistoryDb::open_read_only(&empty).unwrap_err(),
        HistoryError::Missing { .. }
    ));
    assert_eq!(std::fs::read(&empty).unwrap(), b"");
}

/// A row whose quaternion is not unit (zero, or scaled ×1000 by a hand edit) is refused with
/// the row and the column, not turned into a TCF thousands of km away.
#[test]
fn a_row_with_a_scaled_quaternion_is_refused() {
    for (qw, says) in [(1000.0, "norm is 1000"), (0.0, "norm is 0")] {
        let dir = temp_folder(&format!("quaternion-{qw}"));
        let path = dir.join("h.sqlite");
        let mut db = HistoryDb::open(&path).unwrap();
        db.record(&full_entry(dir.join("t.json")), None).unwrap();
        db.connection
            .execute(
                "UPDATE runs SET tcf_qw = ?1, tcf_qx = 0, tcf_qy = 0, tcf_qz = 0",
                [qw],
            )
            .unwrap();
        let err = db.entries(&Filter::default()).unwrap_err().to_string();
        assert!(err.contains("row 1"), "{err}");
        assert!(err.contains("tcf_qw"), "{err}");
        assert!(err.contains(says), "{err}");
    }
}

/// Two runs of one second, kind and tool never share a trace: the name is taken exclusively.
#[test]
fn traces_of_the_same_second_get_their_own_files() {
    let dir = temp_folder("same-second");
    let path = dir.join("h.sqlite");
    let mut db = HistoryDb::open(&path).unwrap();
    let mut kept = Vec::new();
    for n in 0..3 {
        let mut trace = minimal_trace();
        trace.source = format!("run {n}");
        let entry = Entry::failed(EntryKind::Calibration, "x", &ids("tool"), 1_781_352_300);
        kept.push(db.record(&entry, Some(&trace)).unwrap().trace.unwrap());
    }
    for (n, path) in kept.iter().enumerate() {
        let trace = TraceFile::read(path).unwrap();
        assert_eq!(trace.source, format!("run {n}"), "{}", path.display());
    }
}
