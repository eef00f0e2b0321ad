//! The command line as a user runs it: the real binary, real files, exit statuses.

use std::process::Command;

fn tcfcal(args: &[&str]) -> std::process::Output {
    crate::isolated_data_folder(&mut Command::new(env!("CARGO_BIN_EXE_tcfcal")))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("the tcfcal binary runs")
}

fn temp_file(name: &str, text: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("tcfcal-it-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn sensor_frame_of_the_example_as_json() {
    let out = tcfcal(&["sensor-frame", "assets/examples/jog_points.json", "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    // The example was made from a sensor at (612.4, −143.8, 212.0) mm with ε = 88°, skew
    // 0.04 mm and a 0.25° plane tilt, written with four decimals.
    let origin = json["origin_mm"].as_array().unwrap();
    for (got, want) in origin.iter().zip([612.4, -143.8, 212.0]) {
        assert!((got.as_f64().unwrap() - want).abs() < 1e-3);
    }
    assert!((json["epsilon_deg"].as_f64().unwrap() - 88.0).abs() < 1e-3);
    assert!((json["skew_mm"].as_f64().unwrap() - 0.04).abs() < 1e-3);
    assert!((json["plane_tilt_deg"].as_f64().unwrap() - 0.25).abs() < 1e-3);
    for key in ["x_axis", "y_axis", "z_axis", "y_beam_direction"] {
        let v: Vec<f64> = json[key]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| c.as_f64().unwrap())
            .collect();
        assert!(
            (v.iter().map(|c| c * c).sum::<f64>() - 1.0).abs() < 1e-12,
            "{key} is a unit vector"
        );
    }
    let rows = json["base_from_sensor"].as_array().unwrap();
    assert_eq!(rows.len(), 4);
    assert_eq!(rows[3], serde_json::json!([0.0, 0.0, 0.0, 1.0]));
    assert!((rows[0][3].as_f64().unwrap() - 612.4).abs() < 1e-3);
    let check = &json["perpendicularity"];
    assert_eq!(check["verdict"], "pass_with_correction");
    assert_eq!(check["tolerance_mm"], 0.03);
    assert_eq!(check["offset_range_mm"], 5.0);
    // 5 mm · ((1 − sin 88°) + cos 88°), written out.
    let worst = 5.0 * ((1.0 - 88f64.to_radians().sin()) + 88f64.to_radians().cos());
    assert!((check["worst_delta_e_mm"].as_f64().unwrap() - worst).abs() < 1e-4);
}

#[test]
fn sensor_frame_table_is_readable() {
    let out = tcfcal(&["sensor-frame", "assets/examples/jog_points.json"]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    for needle in [
        "origin M (mm)",
        "beam angle ε",
        "88.0000",
        "PASS with oblique correction",
    ] {
        assert!(text.contains(needle), "table lacks {needle}:\n{text}");
    }
}

#[test]
fn bad_input_exits_2_with_one_line_naming_the_field() {
    let cases = [
        (
            "missing-d.json",
            r#"{"units":"mm","A":[0,0,0],"B":[30,0,0],"C":[0,-20,0]}"#,
            "`D`",
        ),
        ("not-json.json", "{ units: mm", "not valid JSON"),
        (
            "parallel.json",
            r#"{"units":"mm","A":[0,0,0],"B":[30,0,0],"C":[0,5,0],"D":[30,5.5,0]}"#,
            "beams",
        ),
        (
            "same-capture.json",
            r#"{"units":"mm","A":[0,0,0],"B":[30,0,0],"C":{"lateral":[[0,1,0],[0,1,0]],"vertical":[[0,0,1],[0,0,-1]]},"D":[0,30,0]}"#,
            "`C`",
        ),
    ];
    for (name, text, needle) in cases {
        let path = temp_file(name, text);
        let out = tcfcal(&["sensor-frame", path.to_str().unwrap()]);
        assert_eq!(out.status.code(), Some(2), "{name}");
        let stderr = String::from_utf8(out.stderr).unwrap();
        assert_eq!(stderr.trim_end().lines().count(), 1, "{name}: {stderr}");
        assert!(stderr.contains(needle), "{name}: {stderr}");
    }
    let out = tcfcal(&["sensor-frame", "/nonexistent/points.json"]);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn calibrate_then_analyze_prints_the_same_result() {
    let dir = std::env::temp_dir().join(format!("tcfcal-it-cal-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let trace = dir.join("run.json");
    let out = tcfcal(&[
        "calibrate",
        "--scenario",
        "ur10e-nominal",
        "--seed",
        "4",
        "--fault",
        "offset=2:-1.5,tilt=4,azimuth=30,length=-2",
        "--trace",
        trace.to_str().unwrap(),
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let job: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    // The fault as given, and the ground truth error of the result small.
    assert_eq!(job["fault"]["tilt_deg"], 4.0);
    // The error worked out here from the simulator's true TCF and the printed result, not
    // taken from the binary's own error figure (which must agree with it).
    let vector = |v: &serde_json::Value| {
        let c: Vec<f64> = v
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        nalgebra::Vector3::new(c[0], c[1], c[2])
    };
    let truth = &job["ground_truth"]["true_tcf"];
    let result = &job["recalibration"]["tcf"];
    let error = (vector(&result["position_mm"]) - vector(&truth["position_mm"])).norm();
    let axis_deg = vector(&result["z_axis"])
        .angle(&vector(&truth["z_axis"]))
        .to_degrees();
    // docs/benchmarks.md: ur10e-nominal's pose fit errs by at most about 0.05 mm, 0.1°.
    assert!(error < 0.06 && axis_deg < 0.12, "{error} mm, {axis_deg}°");
    let reported = job["ground_truth"]["applied_error"]["position_mm"]
        .as_f64()
        .unwrap();
    assert!((reported - error).abs() < 1e-6, "{reported} vs {error}");
    let analyzed = tcfcal(&["analyze", trace.to_str().unwrap(), "--json"]);
    assert!(
        analyzed.status.success(),
        "{}",
        String::from_utf8_lossy(&analyzed.stderr)
    );
    let offline: serde_json::Value = serde_json::from_slice(&analyzed.stdout).unwrap();
    let live = &job["recalibration"];
    for key in ["kind", "applied_estimator", "within_tolerance", "warnings"] {
        assert_eq!(offline[key], live[key], "{key}");
    }
    // Poses round-trip through metres and rotation vectors: equal to far below printing.
    let (a, b) = (
        offline["circles"].as_array().unwrap(),
        live["circles"].as_array().unwrap(),
    );
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(b) {
        assert_eq!(x["name"], y["name"]);
        assert_eq!(x["cuts"], y["cuts"]);
        assert_eq!(x["duration_s"], y["duration_s"]);
        for k in 0..2 {
            let (p, q) = (
                x["crossing_mm"][k].as_f64().unwrap(),
                y["crossing_mm"][k].as_f64().unwrap(),
            );
            assert!((p - q).abs() < 1e-9);
        }
    }
    for k in 0..3 {
        let a = offline["tcf"]["position_mm"][k].as_f64().unwrap();
        let b = live["tcf"]["position_mm"][k].as_f64().unwrap();
        assert!((a - b).abs() < 1e-6);
    }
    // The table too: the recalibration section of the live run is what analyze prints.
    let table = tcfcal(&["analyze", trace.to_str().unwrap()]);
    let text = String::from_utf8(table.stdout).unwrap();
    assert!(text.starts_with("Tool recalibration"));
    assert!(text.contains("URScript"));
}

#[test]
fn bench_prints_one_object_per_scenario() {
    let out = tcfcal(&[
        "bench",
        "--scenario",
        "ur10e-nominal",
        "--runs",
        "2",
        "--seed",
        "3",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let scenario = &json.as_array().unwrap()[0];
    assert_eq!(scenario["scenario"], "ur10e-nominal");
    assert_eq!(scenario["runs"], 2);
    assert_eq!(scenario["seed"], 3);
    for estimator in ["pose_lsq", "timing", "paper_midpoint"] {
        let e = &scenario["estimators"][estimator];
        for path in [
            ["tcp_error_mm", "rms"],
            ["tcp_error_mm", "p95"],
            ["tcp_error_mm", "max"],
            ["axis_error_deg", "rms"],
            ["axis_error_deg", "max"],
            ["solve_us", "median"],
        ] {
            assert!(
                e[path[0]][path[1]].as_f64().is_some_and(|x| x >= 0.0),
                "{estimator} {path:?}"
            );
        }
        assert!(e["repeatability_mm"].as_f64().is_some());
    }
    for kind in ["full", "check"] {
        let t = &scenario["cycle_time_s"][kind];
        assert!(
            t["median"].as_f64().unwrap() > 0.5
                && t["max"].as_f64().unwrap() >= t["median"].as_f64().unwrap()
        );
    }
    // The same two runs in process, their errors worked out here against the cell's ground
    // truth: the bench's statistics must be these (RMS and max of each estimator).
    use tcfcal::geometry::TcfDeviation;
    use tcfcal::procedure::{CalibrationKind, CalibrationSettings};
    use tcfcal::workflow::virtual_cell::VirtualCell;
    let mut cell = VirtualCell::commission(
        tcfcal::sim::Scenario::load("ur10e-nominal").unwrap(),
        3,
        CalibrationSettings::default(),
    )
    .unwrap();
    let reference = cell.reference.flange_from_tool;
    let mut errors: [Vec<f64>; 3] = Default::default();
    let mut full_times = Vec::new();
    for _ in 0..2 {
        let fault = cell.technician.random_fault();
        let full = cell.recalibrate(Some(fault), CalibrationKind::Full, reference);
        let result = full.result.as_ref().unwrap();
        full_times.push(result.cycle_time_s);
        let error = |frame: &nalgebra::Isometry3<f64>| {
            TcfDeviation::between(frame, &full.truth).position_mm
        };
        errors[0].push(error(&result.pose_lsq.unwrap().flange_from_tool));
        errors[1].push(error(&result.timing.unwrap().flange_from_tool));
        errors[2].push(error(
            &full.plan.paper_midpoint_estimate(&full.recording).unwrap(),
        ));
        cell.recalibrate(Some(fault), CalibrationKind::Check, result.flange_from_tool);
    }
    for (estimator, values) in ["pose_lsq", "timing", "paper_midpoint"].iter().zip(&errors) {
        let e = &scenario["estimators"][estimator]["tcp_error_mm"];
        let rms = (values.iter().map(|x| x * x).sum::<f64>() / 2.0).sqrt();
        let max = values.iter().copied().fold(0.0, f64::max);
        assert!(
            (e["rms"].as_f64().unwrap() - rms).abs() < 1e-9,
            "{estimator}: {e} vs {rms}"
        );
        assert!(
            (e["max"].as_f64().unwrap() - max).abs() < 1e-9,
            "{estimator}: {e} vs {max}"
        );
    }
    let longest = full_times.iter().copied().fold(0.0, f64::max);
    assert!((scenario["cycle_time_s"]["full"]["max"].as_f64().unwrap() - longest).abs() < 1e-9);
}

#[test]
fn bad_options_exit_2() {
    for args in [
        &["calibrate", "--fault", "tilt=abc"][..],
        &["calibrate", "--fault", "twist=3"][..],
        &["calibrate", "--scenario", "no-such-scenario"][..],
        &["bench", "--scenario", "no-such-scenario", "--runs", "1"][..],
        &["analyze", "/nonexistent/trace.json"][..],
        &["history", "--kind", "bend"][..],
        &["--db", "/nonexistent/h.sqlite", "history"][..],
    ] {
        let out = tcfcal(args);
        assert_eq!(
            out.status.code(),
            Some(2),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert_eq!(
            String::from_utf8_lossy(&out.stderr)
                .trim_end()
                .lines()
                .count(),
            1,
            "{args:?}"
        );
    }
    let not_a_trace = temp_file("not-a-trace.json", r#"{"units":"mm"}"#);
    let out = tcfcal(&["analyze", not_a_trace.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("not a tcfcal trace"));
}

/// `calibrate --robot` checks its settings as the app's robot form does, before it connects:
/// nothing listens on port 9 of this machine, so reaching the connection would fail otherwise.
#[test]
fn robot_settings_are_checked_before_connecting() {
    let stations = temp_file(
        "stations.json",
        r#"{"units": "mm, rotation vector in rad",
            "A": [500, 0, 300, 3.14159, 0, 0], "B": [500, 50, 300, 3.14159, 0, 0],
            "C": [550, 25, 300, 3.14159, 0, 0], "D": [450, 25, 300, 3.14159, 0, 0]}"#,
    );
    let robot = |taught: &str, extra: &[&str]| {
        let mut args = vec![
            "calibrate",
            "--robot",
            "127.0.0.1",
            "--rtde-port",
            "9",
            "--stations",
            stations.to_str().unwrap(),
            "--taught-tcf",
            taught,
            "--yes",
        ];
        args.extend_from_slice(extra);
        let out = tcfcal(&args);
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let good = "0,0,150,0,0,0";
    for (taught, extra, says) in [
        (good, &["--tool-diameter-mm=-1"][..], "--tool-diameter-mm"),
        (
            good,
            &["--x-beam-input", "1", "--y-beam-input", "1"][..],
            "its own input",
        ),
        (good, &["--x-beam-input", "16"][..], "no digital input"),
        (good, &["--watchdog-ms", "5"][..], "--watchdog-ms"),
        (good, &["--dashboard-port", "9"][..], "four different ports"),
        ("0,0,150", &[][..], "Taught TCF"),
    ] {
        let (code, stderr) = robot(taught, extra);
        assert_eq!(code, Some(2), "{extra:?}: {stderr}");
        assert!(stderr.contains(says), "{extra:?}: {stderr}");
    }
}

#[test]
fn a_repeat_study_from_the_command_line() {
    let out = tcfcal(&[
        "calibrate",
        "--scenario",
        "ur10e-nominal",
        "--seed",
        "2",
        "--repeat",
        "3",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let job: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let study = &job["repeat_study"];
    assert_eq!(study["runs"], 3);
    assert_eq!(study["succeeded"], 3);
    let r = study["repeatability_mm"].as_f64().unwrap();
    assert!(r > 0.0 && r < 0.08, "{r}");
    let out = tcfcal(&["calibrate", "--repeat", "0"]);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn a_long_repeat_study_shows_its_progress_on_stderr() {
    // Issue 15: --repeat 100000 ran 20 minutes without a word. From 20 runs on, every tenth
    // is counted on stderr (stdout stays the result).
    let out = tcfcal(&[
        "calibrate",
        "--scenario",
        "ur10e-nominal",
        "--seed",
        "2",
        "--repeat",
        "20",
        "--no-history",
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let counts: Vec<&str> = stderr
        .split(['\r', '\n'])
        .filter(|l| l.starts_with("repeat study:"))
        .collect();
    assert_eq!(
        counts,
        [
            "repeat study: 10/20 calibrations",
            "repeat study: 20/20 calibrations"
        ],
        "{stderr:?}"
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(!stdout.contains("repeat study:"), "{stdout}");
    assert!(
        stdout.contains("Repeat study: 20 calibrations of the same tool state"),
        "{stdout}"
    );
}

/// A fresh folder for one test's history.
fn history_folder(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("tcfcal-it-history-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn json_of(out: &std::process::Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn history_lists_what_calibrate_printed() {
    let dir = history_folder("list");
    let db = dir.join("h.sqlite");
    let db = db.to_str().unwrap();
    let full = json_of(&tcfcal(&[
        "calibrate",
        "--seed",
        "2",
        "--json",
        "--db",
        db,
        "--tool",
        "nozzle A",
        "--cell",
        "line 3",
    ]));
    let check = json_of(&tcfcal(&[
        "calibrate",
        "--check",
        "--fault",
        "none",
        "--seed",
        "4",
        "--json",
        "--db",
        db,
        "--tool",
        "nozzle B",
    ]));
    let rows = json_of(&tcfcal(&["history", "--json", "--db", db]));
    let rows = rows.as_array().unwrap();
    let kinds: Vec<&str> = rows.iter().map(|r| r["kind"].as_str().unwrap()).collect();
    assert_eq!(
        kinds,
        [
            "commissioning",
            "reference",
            "calibration",
            "commissioning",
            "reference",
            "check"
        ]
    );
    let tools: Vec<&str> = rows.iter().map(|r| r["tool"].as_str().unwrap()).collect();
    assert_eq!(
        tools,
        [
            "nozzle A", "nozzle A", "nozzle A", "nozzle B", "nozzle B", "nozzle B"
        ]
    );
    assert_eq!(rows[0]["cell"], "line 3");
    assert_eq!(rows[3]["cell"], "virtual cell ur10e-nominal");
    assert_eq!(rows[3]["sensor"], "virtual sensor");
    // The recorded figures are the printed ones, exactly.
    for (row, printed) in [
        (&rows[1], &full["reference"]),
        (&rows[2], &full["recalibration"]),
        (&rows[4], &check["reference"]),
        (&rows[5], &check["recalibration"]),
    ] {
        assert_eq!(
            row["deviation_from_reference"],
            printed["deviation_from_reference"]
        );
        assert_eq!(row["tcf"]["position_mm"], printed["tcf"]["position_mm"]);
        assert_eq!(row["tcf"]["urscript"], printed["tcf"]["urscript"]);
        assert_eq!(row["estimator"], printed["applied_estimator"]);
        let verdict = if printed["within_tolerance"] == true {
            "within"
        } else {
            "outside"
        };
        assert_eq!(row["verdict"], verdict);
        // The verdict judged the change from the TCF in use, and the row keeps it (the drift
        // plot draws it against the band): within exactly when the change is within the
        // tolerance.
        assert_eq!(row["change_from_current"], printed["change_from_current"]);
        let change = &row["change_from_current"];
        let tolerance = &row["tolerance"];
        let inside = change["position_mm"].as_f64().unwrap()
            <= tolerance["position_mm"].as_f64().unwrap()
            && change["axis_deg"].as_f64().unwrap() <= tolerance["axis_deg"].as_f64().unwrap();
        assert_eq!(row["verdict"], if inside { "within" } else { "outside" });
    }
    // The random fault of seed 2 moves the tip by millimetres; the good tool of the check not.
    assert!(
        rows[2]["deviation_from_reference"]["position_mm"]
            .as_f64()
            .unwrap()
            > 0.5
    );
    assert!(
        rows[5]["deviation_from_reference"]["position_mm"]
            .as_f64()
            .unwrap()
            < 0.1
    );
    // The calibration's trace is kept beside the database and carries the printed result.
    let trace_path = rows[2]["trace"].as_str().unwrap();
    assert!(
        trace_path.starts_with(dir.join("traces").to_str().unwrap()),
        "{trace_path}"
    );
    let trace = tcfcal::files::trace::TraceFile::read(std::path::Path::new(trace_path)).unwrap();
    assert_eq!(trace.result.as_ref(), Some(&full["recalibration"]));
    assert_eq!(rows[2]["trace_missing"], false);
    // So are the commissioning's and the reference's.
    let reference = tcfcal::files::trace::TraceFile::read(std::path::Path::new(
        rows[1]["trace"].as_str().unwrap(),
    ))
    .unwrap();
    assert_eq!(reference.result.as_ref(), Some(&full["reference"]));
    let commissioning = tcfcal::files::trace::TraceFile::read(std::path::Path::new(
        rows[0]["trace"].as_str().unwrap(),
    ))
    .unwrap();
    assert!(matches!(
        commissioning.procedure,
        tcfcal::files::trace::ProcedureTrace::Commissioning(_)
    ));
    // A deleted trace is told, not an error.
    std::fs::remove_file(trace_path).unwrap();
    let rows = json_of(&tcfcal(&[
        "history",
        "--json",
        "--db",
        db,
        "--kind",
        "calibration",
    ]));
    assert_eq!(rows.as_array().unwrap().len(), 1);
    assert_eq!(rows[0]["trace_missing"], true);
    let table = tcfcal(&["history", "--db", db]);
    assert!(table.status.success());
    let text = String::from_utf8(table.stdout).unwrap();
    for needle in [
        "nozzle A",
        "nozzle B",
        "commissioning",
        "check",
        "missing: ",
    ] {
        assert!(text.contains(needle), "table lacks {needle}:\n{text}");
    }
}

#[test]
fn history_filters_by_tool_and_records_a_repeat_study() {
    let dir = history_folder("filter");
    let db = dir.join("h.sqlite");
    let db = db.to_str().unwrap();
    let study = json_of(&tcfcal(&[
        "calibrate",
        "--repeat",
        "3",
        "--seed",
        "5",
        "--json",
        "--db",
        db,
        "--tool",
        "torch T7",
    ]));
    json_of(&tcfcal(&["calibrate", "--seed", "6", "--json", "--db", db]));
    let rows = json_of(&tcfcal(&[
        "history", "--json", "--db", db, "--tool", "torch T7",
    ]));
    let rows = rows.as_array().unwrap();
    assert_eq!(rows.len(), 3);
    assert!(rows.iter().all(|r| r["tool"] == "torch T7"));
    assert_eq!(rows[2]["kind"], "repeat");
    assert_eq!(rows[2]["repeat_runs"], 3);
    assert_eq!(
        rows[2]["repeatability_mm"],
        study["repeat_study"]["repeatability_mm"]
    );
    let others = json_of(&tcfcal(&[
        "history",
        "--json",
        "--db",
        db,
        "--tool",
        "virtual tool",
    ]));
    assert_eq!(others.as_array().unwrap().len(), 3);
    let none = json_of(&tcfcal(&[
        "history",
        "--json",
        "--db",
        db,
        "--tool",
        "no such tool",
    ]));
    assert_eq!(none, serde_json::json!([]));
}

#[test]
fn no_history_records_nothing() {
    let dir = history_folder("none");
    // A data folder of this test's own: nothing may appear in it.
    let out = Command::new(env!("CARGO_BIN_EXE_tcfcal"))
        .args(["calibrate", "--seed", "2", "--json", "--no-history"])
        .env("XDG_DATA_HOME", &dir)
        .env("APPDATA", &dir)
        .env("HOME", &dir)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("the tcfcal binary runs");
    json_of(&out);
    fn files_under(dir: &std::path::Path) -> Vec<std::path::PathBuf> {
        std::fs::read_dir(dir)
            .into_iter()
            .flatten()
            .flatten()
            .flat_map(|e| {
                let path = e.path();
                if path.is_dir() {
                    files_under(&path)
                } else {
                    vec![path]
                }
            })
            .collect()
    }
    assert_eq!(files_under(&dir), Vec::<std::path::PathBuf>::new());
    // Where to record and "record nothing" together are refused before the run.
    let db = dir.join("h.sqlite");
    let out = tcfcal(&[
        "calibrate",
        "--seed",
        "2",
        "--no-history",
        "--db",
        db.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("--no-history") && stderr.contains("--db"),
        "{stderr}"
    );
    assert!(!db.exists());
}

#[test]
fn a_history_of_a_newer_build_is_refused_and_kept() {
    let dir = history_folder("newer");
    let db = dir.join("h.sqlite");
    tcfcal::history::HistoryDb::open(&db).unwrap();
    rusqlite::Connection::open(&db)
        .unwrap()
        .pragma_update(None, "user_version", 42)
        .unwrap();
    let before = std::fs::read(&db).unwrap();
    for args in [
        &["history", "--db", db.to_str().unwrap()][..],
        &["calibrate", "--seed", "2", "--db", db.to_str().unwrap()][..],
    ] {
        let out = tcfcal(args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("schema version 42"), "{err}");
        assert!(err.contains("written by tcfcal"), "{err}");
        assert!(
            out.stdout.is_empty(),
            "nothing ran: {}",
            String::from_utf8_lossy(&out.stdout)
        );
    }
    assert_eq!(std::fs::read(&db).unwrap(), before);
    let text = dir.join("notes.txt");
    std::fs::write(&text, "not a database").unwrap();
    let out = tcfcal(&["history", "--db", text.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("not a tcfcal history"));
    assert_eq!(std::fs::read_to_string(&text).unwrap(), "not a database");
}

/// A calibration that fails once moving (the nozzle bent 40 mm: no cut on the search circles)
/// is kept in the history with why and its trace, so a failing check shows there.
#[test]
fn a_failed_calibration_is_recorded_with_why() {
    let dir = std::env::temp_dir().join(format!("tcfcal-it-failed-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let db = dir.join("h.sqlite");
    let db = db.to_str().unwrap();
    let run = tcfcal(&[
        "calibrate",
        "--fault",
        "offset=40:0",
        "--db",
        db,
        "--tool",
        "bent",
    ]);
    assert_eq!(run.status.code(), Some(1));
    let said = String::from_utf8_lossy(&run.stderr).into_owned();
    assert!(said.contains("no cut"), "{said}");
    let listed = tcfcal(&["history", "--db", db, "--kind", "calibration", "--json"]);
    assert!(listed.status.success());
    let rows: Vec<serde_json::Value> = serde_json::from_slice(&listed.stdout).unwrap();
    assert_eq!(rows.len(), 1, "{rows:?}");
    assert_eq!(rows[0]["verdict"], "failed");
    assert_eq!(rows[0]["tcf"], serde_json::Value::Null);
    let error = rows[0]["error"].as_str().unwrap();
    assert!(said.contains(error), "{error} vs {said}");
    let trace: serde_json::Value =
        serde_json::from_slice(&std::fs::read(rows[0]["trace"].as_str().unwrap()).unwrap())
            .unwrap();
    assert_eq!(trace["error"].as_str(), Some(error));
}
