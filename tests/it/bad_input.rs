//! Bad input over every reader and command, as a table: each case runs the real binary on
//! files of its own and asserts the exit status, a message naming the field or the check,
//! that every file in its folder is byte-identical afterwards and that nothing was left
//! beside them (no partial output, no temporary file), and that nothing panicked. Good cases
//! of the same readers (a byte-order mark, a read-only listing) are in the table too.
//! Then the tests that need more than one run: concurrent runs keep their own traces, and
//! atomic writes that fail at the rename keep the old bytes.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

pub(crate) fn tcfcal(dir: &Path, args: &[String]) -> std::process::Output {
    crate::isolated_data_folder(&mut Command::new(env!("CARGO_BIN_EXE_tcfcal")))
        .args(args)
        .current_dir(dir)
        .stdin(std::process::Stdio::null())
        .output()
        .expect("the tcfcal binary runs")
}

pub(crate) fn fresh_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tcfcal-bad-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Every file under `dir` with its bytes.
pub(crate) fn snapshot(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_owned()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else if path.is_file() {
                out.insert(path.clone(), std::fs::read(&path).unwrap());
            } else {
                // A named pipe: reading it would block; that it is still there is what counts.
                out.insert(path.clone(), b"(not a regular file)".to_vec());
            }
        }
    }
    out
}

/// A good run's files, made once: a history with its traces, the recalibration's trace, an
/// empty session and the scenario's TOML.
pub(crate) struct Good {
    pub(crate) dir: PathBuf,
}

pub(crate) fn good() -> &'static Good {
    static GOOD: OnceLock<Good> = OnceLock::new();
    GOOD.get_or_init(|| {
        let dir = fresh_dir("good");
        let args: Vec<String> = [
            "calibrate",
            "--seed",
            "2",
            "--fault",
            "none",
            "--trace",
            "trace.json",
            "--db",
            "h.sqlite",
            "--json",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        let out = tcfcal(&dir, &args);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        tcfcal::app::Model::new()
            .session_file()
            .write(&dir.join("session.json"))
            .unwrap();
        std::fs::copy(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenarios/ideal.toml"),
            dir.join("scenario.toml"),
        )
        .unwrap();
        Good { dir }
    })
}

impl Good {
    pub(crate) fn copy(&self, name: &str, to: &Path) {
        std::fs::copy(self.dir.join(name), to.join(name)).unwrap();
    }
    pub(crate) fn text(&self, name: &str) -> String {
        std::fs::read_to_string(self.dir.join(name)).unwrap()
    }
    pub(crate) fn json(&self, name: &str) -> serde_json::Value {
        serde_json::from_str(&self.text(name)).unwrap()
    }
    /// The good history, its traces folder beside it.
    pub(crate) fn history(&self, to: &Path) {
        self.copy("h.sqlite", to);
        let traces = self.dir.join("traces");
        std::fs::create_dir_all(to.join("traces")).unwrap();
        for entry in std::fs::read_dir(traces).unwrap() {
            let path = entry.unwrap().path();
            std::fs::copy(&path, to.join("traces").join(path.file_name().unwrap())).unwrap();
        }
    }
}

pub(crate) fn write(dir: &Path, name: &str, text: &str) {
    std::fs::write(dir.join(name), text).unwrap();
}

pub(crate) fn write_json(dir: &Path, name: &str, value: &serde_json::Value) {
    write(dir, name, &serde_json::to_string_pretty(value).unwrap());
}

/// The good trace with one change.
pub(crate) fn trace_with(dir: &Path, change: impl FnOnce(&mut serde_json::Value)) {
    let mut trace = good().json("trace.json");
    change(&mut trace);
    write_json(dir, "trace.json", &trace);
}

/// The empty session with one change.
pub(crate) fn session_with(dir: &Path, change: impl FnOnce(&mut serde_json::Value)) {
    let mut session = good().json("session.json");
    change(&mut session);
    write_json(dir, "session.json", &session);
}

pub(crate) const STATIONS_MM: &str = r#"{"units": "mm, rotation vector in rad",
    "A": [500, 0, 300, 3.14159, 0, 0], "B": [500, 50, 300, 3.14159, 0, 0],
    "C": [550, 25, 300, 3.14159, 0, 0], "D": [450, 25, 300, 3.14159, 0, 0]}"#;

pub(crate) const JOG_POINTS_MM: &str = r#"{"units": "mm",
    "A": [596.8115, -152.7999, 211.98], "B": [630.5865, -133.2999, 211.98],
    "C": [621.3199, -160.5759, 211.9371], "D": [603.0107, -126.1413, 212.1072]}"#;

/// `calibrate --robot` on a port where nothing listens (so reaching the connection fails
/// with status 1): every check before it must refuse first.
pub(crate) fn robot(stations: &str, taught: &str, extra: &[&str]) -> Vec<String> {
    let mut args = vec![
        "calibrate",
        "--robot",
        "127.0.0.1",
        "--rtde-port",
        "9",
        "--stations",
        stations,
        "--taught-tcf",
        taught,
        "--yes",
        "--no-history",
    ];
    args.extend_from_slice(extra);
    args.into_iter().map(String::from).collect()
}

pub(crate) struct Case {
    pub(crate) name: &'static str,
    pub(crate) setup: fn(&Path),
    pub(crate) args: fn() -> Vec<String>,
    pub(crate) code: i32,
    /// What the message must contain (each).
    pub(crate) says: &'static [&'static str],
    /// Files the command may create (a good case's output).
    pub(crate) creates: &'static [&'static str],
}

pub(crate) fn args(list: &[&str]) -> Vec<String> {
    list.iter().map(|s| s.to_string()).collect()
}

fn cases() -> Vec<Case> {
    vec![
        // --- files: encoding, duplicate keys, version as text
        Case {
            name: "jog points with a byte-order mark are read",
            setup: |d| write(d, "p.json", &format!("\u{feff}{JOG_POINTS_MM}")),
            args: || args(&["sensor-frame", "p.json"]),
            code: 0,
            says: &["beam angle ε"],
            creates: &[],
        },
        Case {
            name: "jog points giving A twice",
            setup: |d| {
                write(
                    d,
                    "p.json",
                    &JOG_POINTS_MM.replace("\"B\":", "\"A\": [1, 2, 3], \"B\":"),
                )
            },
            args: || args(&["sensor-frame", "p.json"]),
            code: 2,
            says: &["`A` is given twice"],
            creates: &[],
        },
        Case {
            name: "jog points in m on values in mm (612 m from the base)",
            setup: |d| write(d, "p.json", &JOG_POINTS_MM.replace("\"mm\"", "\"m\"")),
            args: || args(&["sensor-frame", "p.json"]),
            code: 2,
            says: &["point A", "farther than any robot cell", "units"],
            creates: &[],
        },
        Case {
            name: "jog points at 1e308 (differences overflow)",
            setup: |d| {
                write(
                    d,
                    "p.json",
                    r#"{"units": "mm", "A": [1e308, 0, 0], "B": [-1e308, 1, 0],
                        "C": [0, 1e308, 0], "D": [1, -1e308, 0]}"#,
                )
            },
            args: || args(&["sensor-frame", "p.json", "--json"]),
            code: 2,
            says: &["point A", "farther than any robot cell"],
            creates: &[],
        },
        Case {
            name: "a trace with a byte-order mark is analysed",
            setup: |d| {
                write(
                    d,
                    "trace.json",
                    &format!("\u{feff}{}", good().text("trace.json")),
                )
            },
            args: || args(&["analyze", "trace.json"]),
            code: 0,
            says: &[],
            creates: &[],
        },
        Case {
            name: "a trace whose version is the string \"1\"",
            setup: |d| trace_with(d, |t| t["version"] = "1".into()),
            args: || args(&["analyze", "trace.json"]),
            code: 2,
            says: &["version", "string"],
            creates: &[],
        },
        Case {
            name: "a trace giving `source` twice",
            setup: |d| {
                let text = good().text("trace.json");
                write(
                    d,
                    "trace.json",
                    &text.replacen("\"source\":", "\"source\":\"x\",\"source\":", 1),
                )
            },
            args: || args(&["analyze", "trace.json"]),
            code: 2,
            says: &["`source` is given twice"],
            creates: &[],
        },
        // --- traces: frames, wiring, settings, samples
        Case {
            name: "a trace with a zero quaternion",
            setup: |d| {
                trace_with(d, |t| {
                    t["guess_flange_from_tool"]["quaternion_wxyz"] = serde_json::json!([0, 0, 0, 0])
                })
            },
            args: || args(&["analyze", "trace.json"]),
            code: 2,
            says: &["guess_flange_from_tool", "not a unit quaternion"],
            creates: &[],
        },
        Case {
            name: "a trace with a quaternion ×1000",
            setup: |d| {
                trace_with(d, |t| {
                    t["sensor_frame"]["base_from_sensor"]["quaternion_wxyz"] =
                        serde_json::json!([1000, 0, 0, 0])
                })
            },
            args: || args(&["analyze", "trace.json"]),
            code: 2,
            says: &["sensor_frame.base_from_sensor", "norm is 1000"],
            creates: &[],
        },
        Case {
            name: "a trace wiring both beams to one input",
            setup: |d| trace_with(d, |t| t["wiring"]["y_beam_input"] = 0.into()),
            args: || args(&["analyze", "trace.json"]),
            code: 2,
            says: &["wiring", "its own input"],
            creates: &[],
        },
        Case {
            name: "a trace wiring a beam to input 16",
            setup: |d| trace_with(d, |t| t["wiring"]["x_beam_input"] = 16.into()),
            args: || args(&["analyze", "trace.json"]),
            code: 2,
            says: &["wiring", "16 is no digital input"],
            creates: &[],
        },
        Case {
            name: "a trace with a zero tolerance",
            setup: |d| trace_with(d, |t| t["settings"]["tolerance_mm"] = 0.0.into()),
            args: || args(&["analyze", "trace.json"]),
            code: 2,
            says: &["settings.tolerance_mm", "plausible"],
            creates: &[],
        },
        Case {
            name: "a trace with a negative circle radius",
            setup: |d| trace_with(d, |t| t["settings"]["fine_radius_mm"] = (-3.0).into()),
            args: || args(&["analyze", "trace.json"]),
            code: 2,
            says: &["settings.fine_radius_mm", "plausible"],
            creates: &[],
        },
        Case {
            name: "a trace with a fractional bit mask",
            setup: |d| trace_with(d, |t| t["samples"][5][7] = 3.5.into()),
            args: || args(&["analyze", "trace.json"]),
            code: 2,
            says: &["samples[5]", "digital_inputs is 3.5", "whole number"],
            creates: &[],
        },
        Case {
            name: "a trace cut short but still JSON",
            setup: |d| {
                trace_with(d, |t| {
                    let samples = t["samples"].as_array_mut().unwrap();
                    samples.truncate(samples.len() / 3);
                })
            },
            args: || args(&["analyze", "trace.json"]),
            code: 2,
            says: &["samples", "cut short"],
            creates: &[],
        },
        Case {
            name: "a trace with a zero motion speed",
            setup: |d| trace_with(d, |t| t["steps"][0]["motion"]["speed_m_s"] = 0.0.into()),
            args: || args(&["analyze", "trace.json"]),
            code: 2,
            says: &["steps[0].motion", "speed_m_s"],
            creates: &[],
        },
        // --- sessions (the report reads them)
        Case {
            name: "a session with a byte-order mark makes a report",
            setup: |d| {
                write(
                    d,
                    "session.json",
                    &format!("\u{feff}{}", good().text("session.json")),
                )
            },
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
            code: 0,
            says: &[],
            creates: &["r.pdf"],
        },
        Case {
            name: "a session whose version is the string \"1\"",
            setup: |d| session_with(d, |s| s["version"] = "1".into()),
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
            says: &["version", "string"],
            creates: &[],
        },
        Case {
            name: "a session giving `version` twice",
            setup: |d| {
                let text = good().text("session.json");
                write(
                    d,
                    "session.json",
                    &text.replacen("\"version\": 2", "\"version\": 2, \"version\": 2", 1),
                )
            },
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
            says: &["`version` is given twice"],
            creates: &[],
        },
        Case {
            name: "a session whose current TCF has a quaternion ×1000",
            setup: |d| {
                session_with(d, |s| {
                    s["current_tcf"] = serde_json::json!({
                        "translation_mm": [0, 0, 150], "quaternion_wxyz": [1000, 0, 0, 0]})
                })
            },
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
            says: &["current_tcf", "not a unit quaternion"],
            creates: &[],
        },
        Case {
            name: "a session whose sensor points are 1,000 km from the base",
            setup: |d| {
                session_with(d, |s| {
                    s["commissioning"] = serde_json::json!({
                        "points_mm": [[6e8, 0, 0], [6e8, 40, 0], [6.00000002e8, 20, 0], [5.99999998e8, 20, 0]],
                        "pin_detection_height_mm": [0.5, 0.5]})
                })
            },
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
            says: &["point A", "farther than any robot cell"],
            creates: &[],
        },
        // --- an output that is an input
        Case {
            name: "report --out is the session under another name",
            setup: |d| {
                good().copy("session.json", d);
                std::fs::hard_link(d.join("session.json"), d.join("other-name.pdf")).unwrap();
            },
            args: || {
                args(&[
                    "report",
                    "--session",
                    "session.json",
                    "--out",
                    "other-name.pdf",
                    "--no-history",
                ])
            },
            code: 2,
            says: &["--out other-name.pdf", "same file as --session"],
            creates: &[],
        },
        Case {
            name: "report --out is the trace",
            setup: |d| {
                good().copy("session.json", d);
                good().copy("trace.json", d);
            },
            args: || {
                args(&[
                    "report",
                    "--session",
                    "session.json",
                    "--trace",
                    "trace.json",
                    "--out",
                    "./trace.json",
                    "--no-history",
                ])
            },
            code: 2,
            says: &["same file as --trace"],
            creates: &[],
        },
        Case {
            name: "report --out is the history",
            setup: |d| {
                good().copy("session.json", d);
                good().history(d);
            },
            args: || {
                args(&[
                    "report",
                    "--session",
                    "session.json",
                    "--db",
                    "h.sqlite",
                    "--out",
                    "h.sqlite",
                ])
            },
            code: 2,
            says: &["same file as --db"],
            creates: &[],
        },
        Case {
            name: "calibrate --trace is the history",
            setup: |d| good().history(d),
            args: || args(&["calibrate", "--db", "h.sqlite", "--trace", "./h.sqlite"]),
            code: 2,
            says: &["--trace ./h.sqlite", "same file as the history"],
            creates: &[],
        },
        Case {
            name: "calibrate --trace is the scenario file",
            setup: |d| good().copy("scenario.toml", d),
            args: || {
                args(&[
                    "calibrate",
                    "--scenario",
                    "scenario.toml",
                    "--trace",
                    "scenario.toml",
                    "--no-history",
                ])
            },
            code: 2,
            says: &["same file as --scenario"],
            creates: &[],
        },
        Case {
            name: "calibrate --trace is a recorded run's trace",
            setup: |d| {
                good().history(d);
                let first = std::fs::read_dir(d.join("traces"))
                    .unwrap()
                    .next()
                    .unwrap()
                    .unwrap();
                std::fs::rename(first.path(), d.join("traces/recorded.json")).unwrap();
            },
            args: || {
                args(&[
                    "calibrate",
                    "--db",
                    "h.sqlite",
                    "--trace",
                    "traces/recorded.json",
                ])
            },
            code: 2,
            says: &["history's trace folder"],
            creates: &[],
        },
        Case {
            name: "--screenshot over the scenario file",
            setup: |d| good().copy("scenario.toml", d),
            args: || {
                args(&[
                    "--screenshot",
                    "scenario.toml",
                    "--scenario",
                    "scenario.toml",
                ])
            },
            code: 2,
            says: &["--screenshot scenario.toml", "same file as --scenario"],
            creates: &[],
        },
        // --- histories: reading never writes
        Case {
            name: "history --db with a mistyped path",
            setup: |d| good().history(d),
            args: || args(&["history", "--db", "histroy/h.sqlite"]),
            code: 2,
            says: &["no history at histroy/h.sqlite"],
            creates: &[],
        },
        Case {
            name: "a good history lists without writing",
            setup: |d| good().history(d),
            args: || args(&["history", "--db", "h.sqlite"]),
            code: 0,
            says: &[],
            creates: &[],
        },
        Case {
            name: "history of a truncated file",
            setup: |d| {
                good().history(d);
                let path = d.join("h.sqlite");
                let bytes = std::fs::read(&path).unwrap();
                std::fs::write(&path, &bytes[..bytes.len() - 4096]).unwrap();
            },
            args: || args(&["history", "--db", "h.sqlite"]),
            code: 2,
            says: &["damaged history"],
            creates: &[],
        },
        Case {
            name: "calibrate into a history with a flipped page",
            setup: |d| {
                good().history(d);
                let path = d.join("h.sqlite");
                let mut bytes = std::fs::read(&path).unwrap();
                let page = (bytes.len() / 4096 - 1) * 4096;
                for b in &mut bytes[page..page + 4096] {
                    *b ^= 0x5a;
                }
                std::fs::write(&path, &bytes).unwrap();
            },
            args: || args(&["calibrate", "--db", "h.sqlite"]),
            code: 2,
            says: &["damaged history"],
            creates: &[],
        },
        Case {
            name: "the report with a truncated history",
            setup: |d| {
                good().copy("session.json", d);
                good().history(d);
                let path = d.join("h.sqlite");
                let bytes = std::fs::read(&path).unwrap();
                std::fs::write(&path, &bytes[..bytes.len() - 4096]).unwrap();
            },
            args: || {
                args(&[
                    "report",
                    "--session",
                    "session.json",
                    "--db",
                    "h.sqlite",
                    "--out",
                    "r.pdf",
                ])
            },
            code: 2,
            says: &["damaged history"],
            creates: &[],
        },
        // --- options
        Case {
            name: "--repeat with --robot",
            setup: |d| write(d, "s.json", STATIONS_MM),
            args: || robot("s.json", "0,0,150,0,0,0", &["--repeat", "3"]),
            code: 2,
            says: &["--repeat", "--robot"],
            creates: &[],
        },
        Case {
            name: "--fault with --robot",
            setup: |d| write(d, "s.json", STATIONS_MM),
            args: || robot("s.json", "0,0,150,0,0,0", &["--fault", "tilt=3"]),
            code: 2,
            says: &["--fault", "--robot"],
            creates: &[],
        },
        Case {
            name: "--scenario with --robot",
            setup: |d| write(d, "s.json", STATIONS_MM),
            args: || robot("s.json", "0,0,150,0,0,0", &["--scenario", "stress"]),
            code: 2,
            says: &["--scenario", "--robot"],
            creates: &[],
        },
        Case {
            name: "--repeat 2^64 − 1",
            setup: |_| {},
            args: || {
                args(&[
                    "calibrate",
                    "--repeat",
                    "18446744073709551615",
                    "--no-history",
                ])
            },
            code: 2,
            says: &["--repeat 18446744073709551615", "1 to 1000"],
            creates: &[],
        },
        Case {
            name: "--repeat 100000000",
            setup: |_| {},
            args: || args(&["calibrate", "--repeat", "100000000", "--no-history"]),
            code: 2,
            says: &["1 to 1000"],
            creates: &[],
        },
        Case {
            name: "bench --runs 0",
            setup: |_| {},
            args: || args(&["bench", "--runs", "0"]),
            code: 2,
            says: &["--runs 0"],
            creates: &[],
        },
        Case {
            name: "sim-controller --duration-s 1e20",
            setup: |_| {},
            args: || args(&["sim-controller", "--duration-s", "1e20", "--rtde-port", "0"]),
            code: 2,
            says: &["--duration-s must be"],
            creates: &[],
        },
        // --- the robot: stations and the taught TCF, refused before connecting
        Case {
            name: "stations in metres under a mm line",
            setup: |d| {
                write(
                    d,
                    "s.json",
                    r#"{"units": "mm, rotation vector in rad",
                        "A": [0.5, 0, 0.3, 3.14159, 0, 0], "B": [0.5, 0.05, 0.3, 3.14159, 0, 0],
                        "C": [0.55, 0.025, 0.3, 3.14159, 0, 0], "D": [0.45, 0.025, 0.3, 3.14159, 0, 0]}"#,
                )
            },
            args: || robot("s.json", "0,0,150,0,0,0", &[]),
            code: 2,
            says: &["s.json", "the positions look like metres"],
            creates: &[],
        },
        Case {
            name: "a station of another cell 1.7 m away",
            setup: |d| {
                write(
                    d,
                    "s.json",
                    &STATIONS_MM.replace("[450, 25, 300", "[2150, 25, 300"),
                )
            },
            args: || robot("s.json", "0,0,150,0,0,0", &[]),
            code: 2,
            says: &["stations A and D", "one sensor's size", "two cells"],
            creates: &[],
        },
        Case {
            name: "stations giving A twice",
            setup: |d| {
                write(
                    d,
                    "s.json",
                    &STATIONS_MM.replace("\"B\":", "\"A\": [1,2,3,0,0,0], \"B\":"),
                )
            },
            args: || robot("s.json", "0,0,150,0,0,0", &[]),
            code: 2,
            says: &["`A` is given twice"],
            creates: &[],
        },
        Case {
            name: "a taught TCF typed in metres",
            setup: |d| write(d, "s.json", STATIONS_MM),
            args: || robot("s.json", "0,0,0.18,0,0,0", &[]),
            code: 2,
            says: &["Taught TCF", "in mm, not m"],
            creates: &[],
        },
        Case {
            name: "calibrate --trace over --stations",
            setup: |d| write(d, "s.json", STATIONS_MM),
            args: || robot("s.json", "0,0,150,0,0,0", &["--trace", "s.json"]),
            code: 2,
            says: &["same file as --stations"],
            creates: &[],
        },
    ]
}

#[test]
fn every_reader_and_command_refuses_bad_input_and_keeps_its_files() {
    let mut failures = Vec::new();
    for case in cases().into_iter().chain(crate::inputs::cases()) {
        let dir = fresh_dir(&format!(
            "case-{}",
            case.name
                .chars()
                .map(|c| if c.is_ascii_alphanumeric() { c } else { '-' })
                .collect::<String>()
        ));
        (case.setup)(&dir);
        let before = snapshot(&dir);
        let out = tcfcal(&dir, &(case.args)());
        let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
        let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
        let mut after = snapshot(&dir);
        let mut problems = Vec::new();
        if out.status.code() != Some(case.code) {
            problems.push(format!("exit {:?}, want {}", out.status.code(), case.code));
        }
        if stderr.contains("panicked") || stderr.contains("RUST_BACKTRACE") {
            problems.push("it panicked".into());
        }
        if stdout.contains("NaN") || stderr.contains("NaN") {
            problems.push("a NaN was printed".into());
        }
        for needle in case.says {
            if !stderr.contains(needle) && !stdout.contains(needle) {
                problems.push(format!("the message lacks `{needle}`"));
            }
        }
        if case.code == 2 && stderr.trim_end().lines().count() != 1 {
            problems.push("the refusal is not one line".into());
        }
        for created in case.creates {
            if after.remove(&dir.join(created)).is_none() {
                problems.push(format!("{created} was not written"));
            }
        }
        if after != before {
            let changed: Vec<_> = after
                .keys()
                .chain(before.keys())
                .filter(|k| after.get(*k) != before.get(*k))
                .map(|k| k.strip_prefix(&dir).unwrap_or(k).display().to_string())
                .collect();
            problems.push(format!("files changed, appeared or vanished: {changed:?}"));
        }
        if !problems.is_empty() {
            failures.push(format!(
                "{}: {}\n    stderr: {}",
                case.name,
                problems.join("; "),
                stderr.trim_end()
            ));
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}

/// Eight `calibrate --db same.db` at once, each with its own seed: every row's trace holds
/// that row's own result (the TCF the row records), and no two rows share a trace.
#[test]
fn concurrent_runs_keep_their_own_traces() {
    let dir = fresh_dir("concurrent");
    let children: Vec<_> = (0..8)
        .map(|seed| {
            crate::isolated_data_folder(&mut Command::new(env!("CARGO_BIN_EXE_tcfcal")))
                .args([
                    "calibrate",
                    "--seed",
                    &(seed + 10).to_string(),
                    "--db",
                    "same.db",
                    "--tool",
                    "nozzle",
                    "--json",
                ])
                .current_dir(&dir)
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::piped())
                .spawn()
                .expect("starts")
        })
        .collect();
    for child in children {
        let out = child.wait_with_output().unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let db = tcfcal::history::HistoryDb::open_read_only(&dir.join("same.db")).unwrap();
    let rows = db.entries(&tcfcal::history::Filter::default()).unwrap();
    assert_eq!(
        rows.len(),
        8 * 3,
        "a commissioning, a reference, a calibration each"
    );
    let mut traces = std::collections::HashSet::new();
    let mut checked = 0;
    for row in &rows {
        let path = row.trace.clone().expect("every row has a trace");
        assert!(traces.insert(path.clone()), "{} is shared", path.display());
        let trace = tcfcal::files::trace::TraceFile::read(&path).unwrap();
        let Some(tcf) = row.flange_from_tool else {
            continue;
        };
        let result = trace
            .result
            .expect("the trace of a calibration holds its result");
        let position: Vec<f64> =
            serde_json::from_value(result["tcf"]["position_mm"].clone()).expect("the result's TCP");
        let t = tcf.translation.vector;
        for (got, want) in position.iter().zip([t.x, t.y, t.z]) {
            assert!(
                (got - want).abs() < 1e-9,
                "{}: the trace's TCP {position:?} is not the row's {t:?}",
                path.display()
            );
        }
        checked += 1;
    }
    assert_eq!(checked, 16, "the references and calibrations were compared");
}

/// An atomic write that fails at the rename (after the temporary file was written) leaves
/// the old bytes and no temporary file, for sessions, traces, stations and the report.
#[test]
fn a_write_failing_at_the_rename_keeps_the_old_bytes() {
    use tcfcal::files::testing::fail_next_rename;
    let dir = fresh_dir("rename");
    let session = tcfcal::app::Model::new().session_file();
    let trace = tcfcal::files::trace::TraceFile::read(&good().dir.join("trace.json")).unwrap();
    let stations = tcfcal::files::stations::parse(STATIONS_MM, "s.json").unwrap();
    let report = tcfcal::report::ReportInput::from_session(&session, None, "session.json").unwrap();
    type Write<'a> = Box<dyn Fn(&Path) -> bool + 'a>;
    let writes: Vec<(&str, Write)> = vec![
        ("session.json", Box::new(|p| session.write(p).is_ok())),
        ("trace.json", Box::new(|p| trace.write(p).is_ok())),
        (
            "stations.json",
            Box::new(|p| tcfcal::files::stations::write(p, &stations, "test").is_ok()),
        ),
        (
            "report.pdf",
            Box::new(|p| tcfcal::report::write(&report, p).is_ok()),
        ),
    ];
    for (name, write) in &writes {
        let path = dir.join(name);
        std::fs::write(&path, b"old bytes").unwrap();
        fail_next_rename();
        assert!(!write(&path), "{name}: the failed rename is reported");
        assert_eq!(std::fs::read(&path).unwrap(), b"old bytes", "{name}");
        let left: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.contains(".tmp"))
            .collect();
        assert!(left.is_empty(), "{name}: temporary files left: {left:?}");
        // And without the failure the same write replaces the old bytes.
        assert!(write(&path), "{name}: writes");
        assert_ne!(std::fs::read(&path).unwrap(), b"old bytes", "{name}");
    }
}

/// A session with NaN in a pose (JSON cannot carry one; a build's own bug or memory could)
/// is refused by the model and leaves it as it was.
#[test]
fn a_session_with_nan_in_a_pose_leaves_the_model_unchanged() {
    let mut model = tcfcal::app::Model::new();
    model.cell.identifiers.tool = "kept".into();
    let before = model.session_file();
    let mut bad = before.clone();
    bad.identifiers.tool = "replaced".into();
    bad.current_tcf = Some(tcfcal::files::trace::FrameMm {
        translation_mm: [0.0, f64::NAN, 150.0],
        quaternion_wxyz: [1.0, 0.0, 0.0, 0.0],
    });
    let err = model
        .apply_session(&bad, "bad.json")
        .unwrap_err()
        .to_string();
    assert!(err.contains("current_tcf"), "{err}");
    assert!(err.contains("not finite"), "{err}");
    assert_eq!(model.session_file(), before);
}

/// Runs `tcfcal history --db media/<file>` with `files` copied onto a file system mounted
/// read-only (a tmpfs in a private mount namespace, through `unshare`, as an unprivileged
/// user may); returns the listing and the folder's names seen from inside, after the listing.
fn list_on_read_only_media(dir: &Path, files: &[PathBuf], db_name: &str) -> (String, String) {
    let media = dir.join("media");
    let temporary = dir.join("tmp");
    std::fs::create_dir_all(&media).unwrap();
    std::fs::create_dir_all(&temporary).unwrap();
    let copies: Vec<String> = files
        .iter()
        .map(|f| format!("cp '{}' '{}'/", f.display(), media.display()))
        .collect();
    let script = format!(
        "set -e; mount -t tmpfs -o size=16m tmpfs '{m}'; {copies}; mount -o remount,ro '{m}'; \
         if touch '{m}/probe' 2>/dev/null; then echo 'the media is writable' >&2; exit 3; fi; \
         '{bin}' history --db '{m}/{db_name}'; echo '--- left on the media:'; ls -A '{m}'",
        m = media.display(),
        copies = copies.join("; "),
        bin = env!("CARGO_BIN_EXE_tcfcal"),
    );
    let out = crate::isolated_data_folder(&mut Command::new("unshare"))
        .args(["--user", "--map-root-user", "--mount", "sh", "-c", &script])
        .env("TMPDIR", &temporary)
        .output()
        .expect("this test mounts a read-only file system with `unshare` (util-linux): install it");
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "the listing on read-only media failed (status {:?}; a machine without unprivileged \
         user namespaces cannot run this test)\nstdout: {stdout}\nstderr: {}",
        out.status.code(),
        String::from_utf8_lossy(&out.stderr)
    );
    let (listing, left) = stdout
        .split_once("--- left on the media:")
        .expect("the script's two parts");
    // The private copy made to read a log is gone again.
    let temporaries: Vec<_> = std::fs::read_dir(&temporary).unwrap().collect();
    assert!(temporaries.is_empty(), "left in TMPDIR: {temporaries:?}");
    (listing.to_owned(), left.trim().to_owned())
}

fn listed_rows(listing: &str) -> usize {
    listing
        .lines()
        .filter(|line| line.starts_with("20") && line.contains("T"))
        .count()
}

/// A history on read-only media (a backup, a write-protected stick) is listed for real:
/// a file system mounted read-only, not a file mode root would ignore. Without a log it is
/// read as it is; with the log of a write that was never checkpointed (copied while another
/// program held the history open), the runs still in the log are listed too, and nothing is
/// written on the media.
#[test]
fn a_history_on_read_only_media_is_listed_whole() {
    let dir = fresh_dir("read-only-media");
    let db = dir.join("h.db");
    let calibrate = |seed: &str| {
        let out = tcfcal(
            &dir,
            &[
                "calibrate".into(),
                "--scenario".into(),
                "ur10e-nominal".into(),
                "--seed".into(),
                seed.into(),
                "--db".into(),
                db.display().to_string(),
            ],
        );
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    };
    calibrate("1");
    let clean = tcfcal::history::HistoryDb::open_read_only(&db)
        .unwrap()
        .entries(&tcfcal::history::Filter::default())
        .unwrap()
        .len();
    assert_eq!(clean, 3, "a commissioning, a reference, a calibration");
    let (listing, left) = list_on_read_only_media(&dir, std::slice::from_ref(&db), "h.db");
    assert_eq!(listed_rows(&listing), clean, "{listing}");
    assert_eq!(left, "h.db");

    // A reader holds a snapshot while a second run writes: the log keeps the new rows.
    let reader = rusqlite::Connection::open(&db).unwrap();
    reader.execute_batch("BEGIN").unwrap();
    let _: i64 = reader
        .query_row("SELECT count(*) FROM sqlite_master", [], |r| r.get(0))
        .unwrap();
    calibrate("2");
    let held = dir.join("held");
    std::fs::create_dir_all(&held).unwrap();
    let wal = dir.join("h.db-wal");
    assert!(
        std::fs::metadata(&wal).is_ok_and(|m| m.len() > 0),
        "the second run's rows are in the log"
    );
    for name in ["h.db", "h.db-wal"] {
        std::fs::copy(dir.join(name), held.join(name)).unwrap();
    }
    drop(reader);
    let whole = tcfcal::history::HistoryDb::open_read_only(&db)
        .unwrap()
        .entries(&tcfcal::history::Filter::default())
        .unwrap();
    assert_eq!(whole.len(), 2 * clean);
    let (listing, left) =
        list_on_read_only_media(&dir, &[held.join("h.db"), held.join("h.db-wal")], "h.db");
    assert_eq!(
        listed_rows(&listing),
        whole.len(),
        "the runs in the log are listed too:\n{listing}"
    );
    let newest = tcfcal::history::time::rfc3339(whole.iter().map(|e| e.time_unix_s).max().unwrap());
    assert!(listing.contains(&newest), "{newest} missing:\n{listing}");
    assert_eq!(left, "h.db\nh.db-wal");
    let _ = std::fs::remove_dir_all(&dir);
}
