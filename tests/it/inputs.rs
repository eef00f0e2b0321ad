//! Issue 22's inputs: numbers out of every plausible range (a pin length in metres, a
//! tolerance of 10^300 mm, 65535 retries), outputs whose names are long but legal or cannot
//! be written, inputs that are not regular files (named pipes), `--db` with `--no-history`,
//! and messages that must name the right cause. The one-run cases join the table of
//! `bad_input` (exit status, the message, every file byte-identical, nothing left behind);
//! the rest are tests of their own below.

use crate::NOW;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::bad_input::{
    Case, JOG_POINTS_MM, STATIONS_MM, args, fresh_dir, good, robot, session_with, snapshot, tcfcal,
    trace_with, write,
};

/// The scenario `ideal` with one line replaced.
fn scenario_with(dir: &Path, from: &str, to: &str) {
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenarios/ideal.toml"),
    )
    .unwrap();
    assert!(text.contains(from), "ideal.toml has `{from}`");
    write(dir, "s.toml", &text.replacen(from, to, 1));
}

/// A file name of `n` bytes ending in `.json`.
fn long_name(n: usize, extension: &str) -> String {
    format!("{}{extension}", "t".repeat(n - extension.len()))
}

fn leak(name: String) -> &'static [&'static str] {
    Box::leak(Box::new([&*Box::leak(name.into_boxed_str())]))
}

pub(crate) fn cases() -> Vec<Case> {
    vec![
        // --- point 2: every dimension of pin, tool and sensor has a plausible range
        Case {
            name: "a pin length typed in metres",
            setup: |d| write(d, "s.json", STATIONS_MM),
            args: || robot("s.json", "0,0,150,0,0,0", &["--pin-length-mm", "0.12"]),
            code: 2,
            says: &["--pin-length-mm", "in mm, not m", "type 120"],
            creates: &[],
        },
        Case {
            name: "a pin diameter of 1e-320 mm",
            setup: |d| write(d, "s.json", STATIONS_MM),
            args: || robot("s.json", "0,0,150,0,0,0", &["--pin-diameter-mm", "1e-320"]),
            code: 2,
            says: &["--pin-diameter-mm", "1e-320 mm is not a plausible value"],
            creates: &[],
        },
        Case {
            name: "a tool diameter of 1e-320 mm",
            setup: |d| write(d, "s.json", STATIONS_MM),
            args: || robot("s.json", "0,0,150,0,0,0", &["--tool-diameter-mm", "1e-320"]),
            code: 2,
            says: &["--tool-diameter-mm", "not a plausible value"],
            creates: &[],
        },
        Case {
            name: "a scenario file whose pin length is in metres",
            setup: |d| scenario_with(d, "length_mm = 120.0", "length_mm = 0.12"),
            args: || args(&["calibrate", "--scenario", "s.toml", "--no-history"]),
            code: 2,
            says: &["pin.length_mm", "in mm, not m"],
            creates: &[],
        },
        Case {
            name: "a scenario file whose tool is 1e-320 mm thick",
            setup: |d| scenario_with(d, "diameter_mm = 3.0", "diameter_mm = 1e-320"),
            args: || args(&["calibrate", "--scenario", "s.toml", "--no-history"]),
            code: 2,
            says: &["tool.diameter_mm", "not a plausible value"],
            creates: &[],
        },
        // --- point 8: every tolerance, speed, radius, count has a plausible range
        Case {
            name: "sensor-frame --tolerance-mm 1e300",
            setup: |d| write(d, "p.json", JOG_POINTS_MM),
            args: || args(&["sensor-frame", "p.json", "--tolerance-mm", "1e300"]),
            code: 2,
            says: &["--tolerance-mm", "1e300 mm is not a plausible value"],
            creates: &[],
        },
        Case {
            name: "sensor-frame --offset-range-mm 0",
            setup: |d| write(d, "p.json", JOG_POINTS_MM),
            args: || args(&["sensor-frame", "p.json", "--offset-range-mm", "0"]),
            code: 2,
            says: &["--offset-range-mm", "not a plausible value"],
            creates: &[],
        },
        Case {
            name: "a trace whose settings are all 1e308 and search_retries 65535",
            setup: |d| {
                trace_with(d, |t| {
                    for (key, value) in t["settings"].as_object_mut().unwrap() {
                        if value.is_f64() {
                            *value = 1e308.into();
                        } else if key == "search_retries" {
                            *value = 65535.into();
                        }
                    }
                })
            },
            args: || args(&["analyze", "trace.json"]),
            code: 2,
            says: &["settings.", "1e308", "not a plausible value"],
            creates: &[],
        },
        Case {
            name: "a trace asking for 65535 search retries",
            setup: |d| trace_with(d, |t| t["settings"]["search_retries"] = 65535.into()),
            args: || args(&["analyze", "trace.json"]),
            code: 2,
            says: &["settings.search_retries", "65535", "0 to 10"],
            creates: &[],
        },
        Case {
            name: "a trace with a tolerance of 1e300 mm",
            setup: |d| trace_with(d, |t| t["settings"]["tolerance_mm"] = 1e300.into()),
            args: || args(&["analyze", "trace.json"]),
            code: 2,
            says: &["settings.tolerance_mm", "1e300 mm"],
            creates: &[],
        },
        Case {
            name: "a session with a tolerance of 1e300 mm",
            setup: |d| session_with(d, |s| s["settings"]["tolerance_mm"] = 1e300.into()),
            args: || {
                args(&[
                    "report",
                    "--session",
                    "session.json",
                    "--out",
                    "r.pdf",
                    "--no-history",
                ])
            },
            code: 2,
            says: &["settings.tolerance_mm", "not a plausible value"],
            creates: &[],
        },
        Case {
            name: "--fault tilt=1e300",
            setup: |_| {},
            args: || args(&["calibrate", "--fault", "tilt=1e300", "--no-history"]),
            code: 2,
            says: &["--fault", "a fault's tilt"],
            creates: &[],
        },
        // --- point 9: --db with --no-history
        Case {
            name: "calibrate --db X --no-history",
            setup: |_| {},
            args: || args(&["calibrate", "--db", "x.sqlite", "--no-history"]),
            code: 2,
            says: &["--db cannot be used with --no-history"],
            creates: &[],
        },
        // --- point 6: outputs checked before the run, short temporary names
        Case {
            name: "calibrate --trace with a 250-byte name writes it",
            setup: |_| {},
            args: || {
                let name = long_name(250, ".json");
                args(&[
                    "calibrate",
                    "--fault",
                    "none",
                    "--no-history",
                    "--trace",
                    &name,
                ])
            },
            code: 0,
            says: &[],
            creates: leak_long(250, ".json"),
        },
        Case {
            name: "calibrate --trace with a 256-byte name is refused before the run",
            setup: |_| {},
            args: || {
                let name = long_name(256, ".json");
                args(&["calibrate", "--db", "h.sqlite", "--trace", &name])
            },
            code: 2,
            says: &["--trace", "256 bytes long", "255"],
            creates: &[],
        },
        Case {
            name: "calibrate --trace into a folder that does not exist",
            setup: |_| {},
            args: || {
                args(&[
                    "calibrate",
                    "--no-history",
                    "--trace",
                    "no-such-folder/t.json",
                ])
            },
            code: 2,
            says: &["--trace", "no-such-folder", "does not exist"],
            creates: &[],
        },
        Case {
            name: "report --out with a 245-byte name writes it",
            setup: |d| good().copy("session.json", d),
            args: || {
                let name = long_name(245, ".pdf");
                args(&[
                    "report",
                    "--session",
                    "session.json",
                    "--out",
                    &name,
                    "--no-history",
                ])
            },
            code: 0,
            says: &[],
            creates: leak_long(245, ".pdf"),
        },
        // --- point 10: messages that name the right cause
        Case {
            name: "jog points in metres under a mm line",
            setup: |d| {
                write(
                    d,
                    "p.json",
                    r#"{"units": "mm",
                        "A": [0.5968115, -0.1527999, 0.21198], "B": [0.6305865, -0.1332999, 0.21198],
                        "C": [0.6213199, -0.1605759, 0.2119371], "D": [0.6030107, -0.1261413, 0.2121072]}"#,
                )
            },
            args: || args(&["sensor-frame", "p.json"]),
            code: 2,
            says: &["p.json", "look like metres"],
            creates: &[],
        },
        Case {
            name: "a trace whose positions overflow to infinity in mm",
            setup: |d| trace_with(d, |t| t["samples"][5][1] = 1e306.into()),
            args: || args(&["analyze", "trace.json"]),
            code: 2,
            says: &[
                "samples[5]",
                "x_m is 1e306",
                "farther from the robot's base",
            ],
            creates: &[],
        },
        Case {
            name: "a trace whose time stamps overflow",
            setup: |d| trace_with(d, |t| t["samples"][5][0] = 1e300.into()),
            args: || args(&["analyze", "trace.json"]),
            code: 2,
            says: &["samples[5]", "time_s"],
            creates: &[],
        },
        Case {
            name: "--robot with two virtual-cell options names both",
            setup: |_| {},
            args: || {
                args(&[
                    "calibrate",
                    "--robot",
                    "127.0.0.1",
                    "--scenario",
                    "stress",
                    "--seed",
                    "3",
                    "--no-history",
                ])
            },
            code: 2,
            says: &["--robot cannot be used with --scenario, --seed"],
            creates: &[],
        },
    ]
}

fn leak_long(n: usize, extension: &str) -> &'static [&'static str] {
    leak(long_name(n, extension))
}

/// Runs the binary in `dir`, killed if it has not ended within the hang guard.
fn run_bounded(dir: &Path, args: &[&str]) -> (Option<i32>, String) {
    let mut child = crate::isolated_data_folder(&mut Command::new(env!("CARGO_BIN_EXE_tcfcal")))
        .args(args)
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + crate::hang_guard(Duration::from_secs(5));
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            let mut stderr = String::new();
            use std::io::Read;
            child
                .stderr
                .take()
                .unwrap()
                .read_to_string(&mut stderr)
                .unwrap();
            return (status.code(), stderr);
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            return (None, "it hung (killed)".into());
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// A named pipe as any input is refused at once, named as one, and is left where it was;
/// nothing is created beside it.
#[test]
fn a_named_pipe_as_input_is_refused_at_once() {
    let dir = fresh_dir("named-pipe");
    let made = Command::new("mkfifo")
        .arg(dir.join("pipe"))
        .status()
        .expect("mkfifo (coreutils) makes the named pipe");
    assert!(made.success());
    write(&dir, "s.json", STATIONS_MM);
    let commands: [&[&str]; 6] = [
        &["sensor-frame", "pipe"],
        &["analyze", "pipe"],
        &[
            "report",
            "--session",
            "pipe",
            "--out",
            "r.pdf",
            "--no-history",
        ],
        &["calibrate", "--db", "pipe"],
        &["history", "--db", "pipe"],
        &[
            "calibrate",
            "--robot",
            "127.0.0.1",
            "--rtde-port",
            "9",
            "--stations",
            "pipe",
            "--taught-tcf",
            "0,0,150,0,0,0",
            "--yes",
            "--no-history",
        ],
    ];
    let before = snapshot(&dir);
    let mut failures = Vec::new();
    for command in commands {
        let (code, stderr) = run_bounded(&dir, command);
        if code != Some(2) || !stderr.contains("named pipe") {
            failures.push(format!("{command:?}: exit {code:?}: {}", stderr.trim_end()));
        }
    }
    assert_eq!(snapshot(&dir), before, "the folder changed");
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// A TOML error in a scenario of one 600 KB line quotes a bounded excerpt, with where it is.
#[test]
fn a_toml_error_quotes_a_bounded_excerpt() {
    let dir = fresh_dir("toml-excerpt");
    write(
        &dir,
        "s.toml",
        &format!("name = \"{}\n", "x".repeat(600_000)),
    );
    let out = tcfcal(
        &dir,
        &args(&["calibrate", "--scenario", "s.toml", "--no-history"]),
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        out.status.code(),
        Some(2),
        "{}",
        &stderr[..stderr.len().min(300)]
    );
    assert!(
        stderr.len() < 400,
        "{} bytes: {}…",
        stderr.len(),
        &stderr[..300]
    );
    assert!(stderr.contains("s.toml: line 1, column"), "{stderr}");
    assert!(stderr.contains("xxxx"), "the excerpt is quoted: {stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The app's robot form and a session file that carries it: a pin length in metres is
/// named with "in mm, not m" and Connect is refused, so nothing moves.
#[test]
fn a_session_with_a_pin_length_in_metres_is_refused_at_connect() {
    use tcfcal::app::{Intent, Model};
    let mut model = Model::new();
    let setup = tcfcal::workflow::ur_setup::UrSetup {
        pin_length_mm: 0.12,
        ..Default::default()
    };
    let mut session = model.session_file();
    session.cell = tcfcal::workflow::CellChoice::Ur(Box::new(setup));
    let text = session.to_json();
    let opened = tcfcal::session::SessionFile::parse(&text, "s.json").unwrap();
    model.apply_session(&opened, "s.json").unwrap();
    let why = match &model.cell.choice {
        tcfcal::workflow::CellChoice::Ur(setup) => setup.validate().unwrap_err(),
        other => panic!("the session's cell is {other:?}"),
    };
    assert!(why.starts_with("Pin length:"), "{why}");
    assert!(why.contains("in mm, not m"), "{why}");
    let effects = model.on_intent(Intent::Connect, NOW);
    assert!(
        !effects
            .iter()
            .any(|e| matches!(e, tcfcal::app::Effect::Worker(_))),
        "connect must not reach the worker: {effects:?}"
    );
    assert!(
        model
            .messages
            .error
            .as_deref()
            .is_some_and(|e| e.contains("in mm, not m")),
        "{:?}",
        model.messages.error
    );
}

/// Active-high receivers set up as active low (the reading the wrong way round) are named as
/// the polarity, not as "no cut ... jog the pin nearer": the same commissioning as the
/// unwired-input case, with only the polarity flipped.
#[test]
fn receivers_of_the_other_polarity_are_named_as_the_polarity() {
    use tcfcal::procedure::ProcedureError;
    use tcfcal::sim::{Mounted, Scenario, SimLink, technician};
    use tcfcal::workflow::job;
    let scenario = Scenario::load("ideal").expect("scenario");
    let mut link = SimLink::new(&scenario, 5).expect("link");
    let mut wiring = link.wiring();
    wiring.active_low = !wiring.active_low;
    link.mount(Mounted::Pin);
    let pin = technician::pin_geometry(&scenario);
    let stations = technician::Technician::new(5)
        .jog_stations(&link.ground_truth_for_tests_and_training(), &pin);
    let request = job::Commissioning::at_stations(stations, pin, wiring);
    let run = job::unrecorded(&mut link, "", |job| job.commission(&request));
    let error = match run.result.expect_err("the reading is inverted") {
        job::JobError::Procedure(error) => error,
        other => panic!("not the procedure's finding: {other}"),
    };
    let text = error.to_string();
    assert!(
        matches!(error, ProcedureError::PolarityInverted { active_low, .. } if active_low == wiring.active_low),
        "{text}"
    );
    let asked = if wiring.active_low {
        "set active high"
    } else {
        "set active low"
    };
    assert!(text.contains("polarity") && text.contains(asked), "{text}");
    assert!(!text.contains("jog the pin nearer"), "{text}");
}

/// The table of plausible ranges in docs/formats.md is the code's: every row, no other.
#[test]
fn the_docs_list_every_plausible_range() {
    use tcfcal::procedure::plausible::TABLE;
    let docs =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/formats.md"))
            .unwrap();
    let section = docs
        .split("## Plausible ranges")
        .nth(1)
        .and_then(|rest| rest.split("\n## ").next())
        .expect("docs/formats.md has a section \"Plausible ranges\"");
    for (name, range) in TABLE {
        let row = format!("| {name} | {} |", range.describe());
        assert!(
            section.contains(&row),
            "docs/formats.md lacks the row {row}"
        );
    }
    let rows = section
        .lines()
        .filter(|l| l.starts_with("| ") && !l.starts_with("| what"))
        .count();
    assert_eq!(
        rows,
        TABLE.len(),
        "the docs' table has rows the code does not"
    );
}
