//! The plant history against a real PostgreSQL 15 (started by the tests themselves,
//! `server.rs`): init and its refusals, the technician's and the viewer's rights as the server
//! enforces them, eight calibrate processes at once, runs kept on the laptop while the server
//! is away or the network stalls and sent exactly once later, and the same answers from both
//! stores.

mod proxy;
mod server;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use tcfcal::history::plant::{PlantHistory, PlantTarget};
use tcfcal::history::recording::{Kept, Recording, Sent};
use tcfcal::history::{Entry, EntryKind, Filter, HistoryDb, HistoryStore, Verdict};
use tcfcal::procedure::Estimator;

use proxy::Proxy;
use server::{ADMIN, ADMIN_PASSWORD, Server};

const PASSWORD: &str = "tech-pw";

fn folder(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tcfcal-it-plant-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A plant database, initialised by its owner, and a technician for it.
struct Plant {
    server: &'static Server,
    db: String,
    technician: String,
}

impl Plant {
    fn new(name: &str) -> Plant {
        let server = Server::shared();
        let db = server.database(name);
        let target = PlantTarget::parse(&admin_uri(server, &db)).unwrap();
        PlantHistory::init(&target).unwrap();
        let technician = server.user("tech", PASSWORD, Some("tcfcal_technician"));
        Plant {
            server,
            db,
            technician,
        }
    }

    fn uri(&self) -> String {
        self.server.uri(&self.technician, &self.db)
    }

    fn target(&self) -> PlantTarget {
        with_password(&self.uri(), PASSWORD)
    }

    fn count(&self, sql_from: &str) -> i64 {
        self.server
            .admin_sql(&self.db, &format!("SELECT count(*) FROM {sql_from}"))
            .parse()
            .unwrap()
    }
}

fn admin_uri(server: &Server, db: &str) -> String {
    format!(
        "postgresql://{ADMIN}:{ADMIN_PASSWORD}@127.0.0.1:{}/{db}?sslmode=disable&connect_timeout=2",
        server.port
    )
}

fn with_password(uri: &str, password: &str) -> PlantTarget {
    let uri = uri.replacen("@", &format!(":{password}@"), 1);
    PlantTarget::parse(&uri).unwrap()
}

/// `tcfcal ARGS` with its own laptop (data folder) and the technician's password.
fn tcfcal(laptop: &Path, args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_tcfcal"))
        .args(args)
        .env("XDG_DATA_HOME", laptop)
        .env("HOME", laptop)
        .env("APPDATA", laptop)
        .env("PGPASSWORD", PASSWORD)
        .env_remove("PGPASSFILE")
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap()
}

fn stderr(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn entry(tool: &str, time: i64, n: u32) -> Entry {
    let rotation =
        UnitQuaternion::from_scaled_axis(Vector3::new(0.01, -0.02, 0.3 + f64::from(n) * 0.01));
    Entry {
        run_id: None,
        kind: if n.is_multiple_of(3) {
            EntryKind::Check
        } else {
            EntryKind::Calibration
        },
        time_unix_s: time,
        cell: format!("line {}", n % 2 + 3),
        sensor: "XL-0042".into(),
        tool: tool.into(),
        estimator: Some(Estimator::Timing),
        flange_from_tool: Some(Isometry3::from_parts(
            Translation3::new(1.25, -0.375 + f64::from(n), 182.0625),
            rotation,
        )),
        deviation_position_mm: Some(0.0625 * f64::from(n)),
        deviation_axis_deg: Some(0.125),
        change_position_mm: Some(0.03125),
        change_axis_deg: Some(0.5),
        tolerance_mm: Some(0.1),
        tolerance_deg: Some(0.25),
        verdict: if n % 4 == 1 {
            Verdict::Outside
        } else {
            Verdict::Within
        },
        repeat_runs: None,
        repeatability_mm: None,
        note: format!("run {n}"),
        trace: None,
        trace_in_plant: false,
        error: (n % 5 == 4).then(|| "no cut on the Y beam".to_owned()),
        software: "tcfcal 9.9.9".into(),
    }
}

#[test]
fn init_creates_migrates_once_and_refuses_what_is_not_its_own() {
    let server = Server::shared();
    let db = server.database("init");
    let target = PlantTarget::parse(&admin_uri(server, &db)).unwrap();
    let first = PlantHistory::init(&target).unwrap();
    assert_eq!((first.from_version, first.to_version), (0, 1));
    let again = PlantHistory::init(&target).unwrap();
    assert_eq!((again.from_version, again.to_version), (1, 1));
    // The same tables and roles, once.
    assert_eq!(
        server.admin_sql(&db, "SELECT string_agg(tablename, ',' ORDER BY tablename) FROM pg_tables WHERE schemaname = 'tcfcal'"),
        "meta,runs,traces"
    );
    assert_eq!(
        server.admin_sql(
            &db,
            "SELECT count(*) FROM pg_roles WHERE rolname IN ('tcfcal_technician', 'tcfcal_viewer')"
        ),
        "2"
    );
    // A newer schema: refused by init and by a technician's connection, left as it is.
    server.admin_sql(
        &db,
        "UPDATE tcfcal.meta SET value = '99' WHERE key = 'schema_version'",
    );
    server.admin_sql(
        &db,
        "UPDATE tcfcal.meta SET value = 'tcfcal 7.0.0' WHERE key = 'schema_written_by'",
    );
    let before = server.admin_sql(
        &db,
        "SELECT string_agg(key || '=' || value, ',' ORDER BY key) FROM tcfcal.meta",
    );
    let refused = PlantHistory::init(&target).unwrap_err().to_string();
    assert!(
        refused.contains("schema version 99") && refused.contains("tcfcal 7.0.0"),
        "{refused}"
    );
    assert!(refused.contains("left as it is"), "{refused}");
    let refused = PlantHistory::connect(&target).unwrap_err().to_string();
    assert!(refused.contains("schema version 99"), "{refused}");
    assert_eq!(
        server.admin_sql(
            &db,
            "SELECT string_agg(key || '=' || value, ',' ORDER BY key) FROM tcfcal.meta"
        ),
        before
    );
    // A schema named tcfcal that another program made: refused, untouched.
    let other = server.database("foreign");
    server.admin_sql(
        &other,
        "CREATE SCHEMA tcfcal; CREATE TABLE tcfcal.runs (x int)",
    );
    let target = PlantTarget::parse(&admin_uri(server, &other)).unwrap();
    let refused = PlantHistory::init(&target).unwrap_err().to_string();
    assert!(refused.contains("not a tcfcal plant history"), "{refused}");
    assert_eq!(
        server.admin_sql(
            &other,
            "SELECT count(*) FROM pg_tables WHERE schemaname = 'tcfcal'"
        ),
        "1"
    );
}

#[test]
fn every_failure_to_connect_says_what_it_is() {
    let plant = Plant::new("connect");
    let server = plant.server;
    let say = |uri: &str, password: &str| -> String {
        let started = Instant::now();
        let e = PlantHistory::connect(&with_password(uri, password)).unwrap_err();
        // Connecting is bounded: connect_timeout=2 in the address.
        assert!(
            started.elapsed() < tcfcal_it_bound(Duration::from_secs(4)),
            "{e}"
        );
        e.to_string()
    };
    let wrong_password = say(&plant.uri(), "not-the-password");
    assert!(wrong_password.contains("refused user"), "{wrong_password}");
    assert!(
        !wrong_password.contains("not-the-password"),
        "{wrong_password}"
    );
    let no_database = say(&server.uri(&plant.technician, "no_such_plant"), PASSWORD);
    assert!(
        no_database.contains("has no database no_such_plant"),
        "{no_database}"
    );
    let bare = server.database("bare");
    let not_tcfcal = say(&server.uri(ADMIN, &bare), ADMIN_PASSWORD);
    assert!(
        not_tcfcal.contains("not a tcfcal plant history") && not_tcfcal.contains("history init"),
        "{not_tcfcal}"
    );
    // Nothing listens there.
    let closed = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let nobody = say(
        &format!(
            "postgresql://{}@127.0.0.1:{closed}/{}?sslmode=disable&connect_timeout=2",
            plant.technician, plant.db
        ),
        PASSWORD,
    );
    assert!(nobody.contains("no plant history answers"), "{nobody}");
    // A server that takes the connection and never answers (a stalled proxy).
    let proxy = Proxy::to(server.port);
    proxy.stall();
    let stalled = say(
        &format!(
            "postgresql://{}@127.0.0.1:{}/{}?sslmode=disable&connect_timeout=2",
            plant.technician, proxy.port, plant.db
        ),
        PASSWORD,
    );
    assert!(stalled.contains("did not answer"), "{stalled}");
    // sslmode=require against a server without TLS.
    let tls = say(
        &plant.uri().replace("sslmode=disable", "sslmode=require"),
        PASSWORD,
    );
    assert!(
        tls.to_lowercase().contains("tls") || tls.contains("SSL"),
        "{tls}"
    );
}

fn tcfcal_it_bound(nominal: Duration) -> Duration {
    crate::hang_guard(nominal)
}

#[test]
fn a_technician_adds_and_reads_but_the_server_refuses_every_change() {
    let plant = Plant::new("rights");
    let server = plant.server;
    let laptop = folder("rights");
    let mut recording =
        Recording::open_laptop(&laptop.join("h.sqlite"), Some(plant.target())).unwrap();
    let recorded = recording
        .record(&entry("nozzle", 1_781_352_300, 1), None, &|_| {})
        .unwrap();
    assert_eq!(recorded.plant, Some(Sent::Sent));
    assert_eq!(plant.count("tcfcal.runs"), 1);
    // Who sent it is the server's word, not the client's.
    assert_eq!(
        server.admin_sql(&plant.db, "SELECT recorded_by FROM tcfcal.runs"),
        plant.technician
    );
    let tech = |sql: &str| server.psql(&plant.technician, PASSWORD, &plant.db, sql);
    assert!(tech("SELECT count(*) FROM tcfcal.runs").status.success());
    for (table, column) in [
        ("tcfcal.runs", "note"),
        ("tcfcal.traces", "gzip_json"),
        ("tcfcal.meta", "value"),
    ] {
        for sql in [
            format!("UPDATE {table} SET {column} = {column}"),
            format!("DELETE FROM {table}"),
            format!("TRUNCATE {table} CASCADE"),
        ] {
            let out = tech(&sql);
            assert!(!out.status.success(), "the technician could: {sql}");
            assert!(
                stderr(&out).contains("permission denied"),
                "{sql}: {}",
                stderr(&out)
            );
        }
    }
    for sql in [
        "INSERT INTO tcfcal.meta (key, value) VALUES ('schema_version', '1')",
        "INSERT INTO tcfcal.runs (run_id, kind, time_unix_s, cell, sensor, tool, verdict, note, software, recorded_by) VALUES (gen_random_uuid(), 'check', 0, 'c', 's', 't', 'within', '', 'x', 'someone else')",
        "CREATE TABLE tcfcal.mine (x int)",
        "DROP TABLE tcfcal.runs",
    ] {
        let out = tech(sql);
        assert!(!out.status.success(), "the technician could: {sql}");
    }
    assert_eq!(plant.count("tcfcal.runs"), 1);
    // A viewer reads and adds nothing.
    let viewer = server.user("viewer", PASSWORD, Some("tcfcal_viewer"));
    let mut read =
        PlantHistory::connect(&with_password(&server.uri(&viewer, &plant.db), PASSWORD)).unwrap();
    assert_eq!(read.entries(&Filter::default()).unwrap().len(), 1);
    let mut e = entry("nozzle", 1_781_352_400, 2);
    e.run_id = Some(tcfcal::history::RunId::new().unwrap());
    let refused = read.insert(&e, None).unwrap_err().to_string();
    assert!(
        refused.contains("permission denied") && refused.contains("tcfcal_technician"),
        "{refused}"
    );
    let out = server.psql(&viewer, PASSWORD, &plant.db, "DELETE FROM tcfcal.runs");
    assert!(
        stderr(&out).contains("permission denied"),
        "{}",
        stderr(&out)
    );
}

/// A trace of a run that never moved, built the way the program builds one.
fn small_trace(source: &str) -> tcfcal::files::trace::TraceFile {
    use tcfcal::procedure::{CommissioningPlan, CommissioningSettings, PinGeometry};
    let plan = CommissioningPlan {
        stations: std::array::from_fn(|_| tcfcal::procedure::JogStation {
            base_from_flange: Isometry3::identity(),
        }),
        pin: PinGeometry {
            diameter_mm: 6.0,
            length_mm: 120.0,
        },
        wiring: tcfcal::signal::SensorWiring {
            x_beam_input: 0,
            y_beam_input: 1,
            active_low: true,
        },
        settings: CommissioningSettings::default(),
    };
    tcfcal::files::trace::TraceFile::new(
        source.into(),
        tcfcal::files::trace::ProcedureTrace::commissioning(&plan),
        &tcfcal::procedure::Recording::default(),
    )
}

/// Eight laptops send at once, each as its own `tcfcal` process: 24 runs, each once. (Eight
/// processes that send, not eight whole calibrations: a debug build's calibrate costs tens of
/// seconds of CPU; the send is the same code, `Recording`, that calibrate ends with.)
#[test]
fn eight_processes_sending_at_once_lose_and_duplicate_nothing() {
    let plant = Plant::new("eight");
    let closed = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let away = with_password(
        &format!(
            "postgresql://{}@127.0.0.1:{closed}/{}?sslmode=disable&connect_timeout=1",
            plant.technician, plant.db
        ),
        PASSWORD,
    );
    let laptops: Vec<PathBuf> = (0..8).map(|i| folder(&format!("eight-{i}"))).collect();
    for (i, laptop) in laptops.iter().enumerate() {
        let db = laptop.join("tcfcal").join("history.sqlite");
        let mut recording = Recording::open_laptop(&db, Some(away.clone())).unwrap();
        for n in 0..3u32 {
            let e = entry(&format!("tool {i}"), 1_781_352_300 + i64::from(n), n);
            let r = recording
                .record(
                    &e,
                    Some(&small_trace(&format!("laptop {i} run {n}"))),
                    &|_| {},
                )
                .unwrap();
            assert!(matches!(r.plant, Some(Sent::Waiting { .. })), "{r:?}");
        }
    }
    let uri = plant.uri();
    let children: Vec<_> = laptops
        .iter()
        .map(|laptop| {
            Command::new(env!("CARGO_BIN_EXE_tcfcal"))
                .args(["history", "sync", "--db", &uri])
                .env("XDG_DATA_HOME", laptop)
                .env("HOME", laptop)
                .env("PGPASSWORD", PASSWORD)
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::piped())
                .spawn()
                .unwrap()
        })
        .collect();
    for child in children {
        let out = child.wait_with_output().unwrap();
        assert!(out.status.success(), "{}", stderr(&out));
    }
    assert_eq!(plant.count("tcfcal.runs"), 24);
    assert_eq!(
        plant.count("(SELECT DISTINCT run_id FROM tcfcal.runs) ids"),
        24
    );
    assert_eq!(plant.count("tcfcal.traces"), 24);
    let mut remote = PlantHistory::connect(&plant.target()).unwrap();
    for (i, laptop) in laptops.iter().enumerate() {
        let db = laptop.join("tcfcal").join("history.sqlite");
        let local = HistoryDb::open_read_only(&db)
            .unwrap()
            .entries(&Filter::default())
            .unwrap();
        assert_eq!(local.len(), 3);
        let there = remote.entries(&Filter::tool(format!("tool {i}"))).unwrap();
        let ids = |v: &[Entry]| {
            v.iter()
                .map(|e| e.run_id.clone())
                .collect::<std::collections::BTreeSet<_>>()
        };
        assert_eq!(ids(&there), ids(&local));
        // The traces arrived whole: the plant's copy is the laptop's file.
        for e in &local {
            let fetched = remote
                .trace_file(
                    &there.iter().find(|t| t.run_id == e.run_id).unwrap().clone(),
                    &laptop.join("cache"),
                )
                .unwrap();
            assert_eq!(
                std::fs::read(fetched).unwrap(),
                std::fs::read(e.trace.as_ref().unwrap()).unwrap()
            );
        }
        assert!(
            !laptop
                .join("tcfcal")
                .join("waiting")
                .read_dir()
                .is_ok_and(|mut d| d.next().is_some())
        );
    }
}

#[test]
fn an_offline_run_waits_on_the_laptop_and_is_synced_once() {
    let plant = Plant::new("offline");
    let laptop = folder("offline");
    let closed = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let away = format!(
        "postgresql://{}@127.0.0.1:{closed}/{}?sslmode=disable&connect_timeout=1",
        plant.technician, plant.db
    );
    let out = tcfcal(
        &laptop,
        &["calibrate", "--scenario", "ideal", "--db", &away],
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let said = stderr(&out);
    assert!(
        said.contains("kept on this laptop") && said.contains("will be sent"),
        "{said}"
    );
    assert!(!said.contains(PASSWORD));
    let listed = tcfcal(&laptop, &["history"]);
    assert!(
        String::from_utf8_lossy(&listed.stdout).contains("3 run(s) waiting for the plant history"),
        "{}",
        String::from_utf8_lossy(&listed.stdout)
    );
    assert_eq!(plant.count("tcfcal.runs"), 0);
    // Sent by sync, once however often it runs.
    for round in 0..3 {
        let out = tcfcal(&laptop, &["history", "sync", "--db", &plant.uri()]);
        assert!(
            out.status.success(),
            "round {round}: {}{}",
            String::from_utf8_lossy(&out.stdout),
            stderr(&out)
        );
        let text = String::from_utf8_lossy(&out.stdout).into_owned();
        let sent = if round == 0 {
            "3 run(s) sent"
        } else {
            "0 run(s) sent"
        };
        assert!(text.contains(sent), "round {round}: {text}");
    }
    assert_eq!(plant.count("tcfcal.runs"), 3);
    assert_eq!(plant.count("tcfcal.traces"), 3);
    // The laptop's ids are the plant's.
    let local = HistoryDb::open_read_only(&laptop.join("tcfcal/history.sqlite"))
        .unwrap()
        .entries(&Filter::default())
        .unwrap();
    let mut remote = PlantHistory::connect(&plant.target())
        .unwrap()
        .entries(&Filter::default())
        .unwrap();
    remote.sort_by(|a, b| a.run_id.cmp(&b.run_id));
    let mut ids: Vec<_> = local.iter().map(|e| e.run_id.clone()).collect();
    ids.sort();
    assert_eq!(
        remote.iter().map(|e| e.run_id.clone()).collect::<Vec<_>>(),
        ids
    );
}

#[test]
fn a_stalled_network_keeps_the_run_waiting_and_a_resend_does_not_double_it() {
    let plant = Plant::new("stall");
    let laptop = folder("stall");
    let proxy = Proxy::to(plant.server.port);
    let through_proxy = with_password(
        &format!(
            "postgresql://{}@127.0.0.1:{}/{}?sslmode=disable&connect_timeout=1",
            plant.technician, proxy.port, plant.db
        ),
        PASSWORD,
    );
    let path = laptop.join("h.sqlite");
    let mut recording = Recording::open_laptop(&path, Some(through_proxy)).unwrap();
    let first = recording
        .record(&entry("torch", 1_781_352_300, 1), None, &|_| {})
        .unwrap();
    assert_eq!(first.plant, Some(Sent::Sent));
    // The run reaches the server, its answer never comes back.
    proxy
        .down
        .store(false, std::sync::atomic::Ordering::Relaxed);
    let started = Instant::now();
    let second = recording
        .record(&entry("torch", 1_781_352_400, 2), None, &|_| {})
        .unwrap();
    assert!(
        started.elapsed() < crate::hang_guard(Duration::from_secs(3)),
        "{:?}",
        started.elapsed()
    );
    assert_eq!(second.laptop, Kept::Recorded);
    let Some(Sent::Waiting { why }) = &second.plant else {
        panic!("{second:?}");
    };
    assert!(why.contains("stopped answering"), "{why}");
    assert_eq!(recording.waiting_for_plant(), 1);
    // The server has it already; sent again directly, it is not doubled.
    drop(recording);
    let mut direct = Recording::open_laptop(&path, Some(plant.target())).unwrap();
    let synced = direct.send_waiting(&|_| {});
    assert_eq!(
        (synced.sent + synced.already_there, synced.still_waiting),
        (1, 0),
        "{synced:?}"
    );
    assert_eq!(plant.count("tcfcal.runs"), 2);
    assert_eq!(direct.waiting_for_plant(), 0);
}

#[test]
fn the_server_killed_while_runs_are_sent_loses_and_doubles_none() {
    let server = Server::start("killed");
    let db = server.database("killed");
    PlantHistory::init(&PlantTarget::parse(&admin_uri(&server, &db)).unwrap()).unwrap();
    let tech = server.user("tech", PASSWORD, Some("tcfcal_technician"));
    let target = with_password(&server.uri(&tech, &db), PASSWORD);
    let laptop = folder("killed");
    let path = laptop.join("h.sqlite");
    let mut recording = Recording::open_laptop(&path, Some(target.clone())).unwrap();
    // Runs are recorded one after another while the server is killed under them; the loop
    // goes on until a few have had to wait.
    let mut recorded = 0i64;
    std::thread::scope(|scope| {
        let s = &server;
        let killer = scope.spawn(move || {
            std::thread::sleep(Duration::from_millis(300));
            s.kill();
        });
        let started = Instant::now();
        let mut n = 0u32;
        while recording.waiting_for_plant() < 3 {
            assert!(started.elapsed() < crate::hang_guard(Duration::from_secs(15)));
            let r = recording
                .record(
                    &entry("gripper", 1_781_352_300 + i64::from(n), n),
                    None,
                    &|_| {},
                )
                .unwrap();
            assert_eq!(r.laptop, Kept::Recorded);
            recorded += 1;
            n += 1;
        }
        killer.join().unwrap();
    });
    server.restart();
    let synced = recording.send_waiting(&|_| {});
    assert_eq!(synced.still_waiting, 0, "{synced:?}");
    let count: i64 = server
        .admin_sql(&db, "SELECT count(*) FROM tcfcal.runs")
        .parse()
        .unwrap();
    let distinct: i64 = server
        .admin_sql(&db, "SELECT count(DISTINCT run_id) FROM tcfcal.runs")
        .parse()
        .unwrap();
    assert_eq!((count, distinct), (recorded, recorded));
    server.kill();
}

/// The same runs in both stores give the same rows, filters and overview.
#[test]
fn both_stores_answer_the_same() {
    let plant = Plant::new("same");
    let dir = folder("same");
    let mut laptop_only = HistoryDb::open(&dir.join("laptop.sqlite")).unwrap();
    let mut recording =
        Recording::open_laptop(&dir.join("h.sqlite"), Some(plant.target())).unwrap();
    for n in 0..24u32 {
        let tool = ["nozzle", "torch", "gripper"][n as usize % 3];
        let mut e = entry(tool, 1_781_352_300 + i64::from(n) * 3600, n);
        e.run_id = Some(tcfcal::history::RunId::new().unwrap());
        laptop_only.record(&e, None).unwrap();
        recording.record(&e, None, &|_| {}).unwrap();
    }
    let mut plant_store = PlantHistory::connect(&plant.target()).unwrap();
    let filters = [
        Filter::default(),
        Filter::tool("torch"),
        Filter {
            cell: Some("line 3".into()),
            ..Filter::default()
        },
        Filter {
            kind: Some(EntryKind::Check),
            sensor: Some("XL-0042".into()),
            ..Filter::default()
        },
        Filter {
            since_unix_s: Some(1_781_352_300 + 5 * 3600),
            until_unix_s: Some(1_781_352_300 + 9 * 3600),
            ..Filter::default()
        },
        Filter {
            tool: Some("nozzle".into()),
            newest: Some(3),
            ..Filter::default()
        },
    ];
    for filter in &filters {
        let a = HistoryStore::entries(&mut laptop_only, filter).unwrap();
        let b = HistoryStore::entries(&mut plant_store, filter).unwrap();
        assert!(!a.is_empty(), "{filter:?}");
        assert_eq!(a, b, "{filter:?}");
    }
    let a = HistoryStore::overview(&mut laptop_only).unwrap();
    let b = HistoryStore::overview(&mut plant_store).unwrap();
    assert_eq!(a.len(), 6);
    assert_eq!(a, b);
}
