//! The commissioning report (PDF) read back with an independent extractor (lopdf): a session
//! made by the real job on the virtual cell, its figures computed here from the session's own
//! data; an incomplete session; bad input; the page format and multi-page layout.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use nalgebra::{Isometry3, Point3};
use tcfcal::app::{Commissioned, Finished, Identifiers, Model, ReferenceTool};
use tcfcal::files::results::CalibrationReport;
use tcfcal::files::trace::{ProcedureTrace, TraceFile};
use tcfcal::geometry::{
    BeamPoints, PerpendicularityTolerance, PerpendicularityVerdict, SensorFrame, TcfDeviation,
    check_perpendicularity,
};
use tcfcal::procedure::{CalibrationKind, CalibrationSettings};
use tcfcal::report::{DriftPoint, ReportCalibration, ReportInput};
use tcfcal::session::SessionFile;
use tcfcal::sim::{Scenario, ToolFault};
use tcfcal::workflow::virtual_cell::VirtualCell;

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tcfcal-report-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

fn tcfcal(args: &[&str]) -> std::process::Output {
    tcfcal_in(Path::new(env!("CARGO_MANIFEST_DIR")), args)
}

fn tcfcal_in(dir: &Path, args: &[&str]) -> std::process::Output {
    // Never the machine's own history: its rows would land in the reports.
    crate::isolated_data_folder(&mut Command::new(env!("CARGO_BIN_EXE_tcfcal")))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("the tcfcal binary runs")
}

/// The session and trace of the whole job on the virtual cell: commissioning, reference,
/// a bent nozzle recalibrated; plus the poses the test checks against.
struct Job {
    session: SessionFile,
    trace: TraceFile,
    reference: Isometry3<f64>,
    recalibrated: Isometry3<f64>,
}

fn job() -> &'static Job {
    static JOB: OnceLock<Job> = OnceLock::new();
    JOB.get_or_init(|| {
        let mut cell = VirtualCell::commission(
            Scenario::load("ur10e-nominal").expect("scenario"),
            21,
            CalibrationSettings::default(),
        )
        .expect("commissioning and reference succeed");
        let reference = cell.reference.flange_from_tool;
        let fault = ToolFault {
            lateral_offset_mm: [1.5, -2.0],
            tilt_deg: 4.0,
            tilt_azimuth_deg: 60.0,
            length_change_mm: -2.0,
        };
        let run = cell.recalibrate(Some(fault), CalibrationKind::Full, reference);
        let result = run.result.expect("the recalibration succeeds");
        let report = CalibrationReport::new(&result);
        let mut model = Model::new();
        model.cell.identifiers = Identifiers {
            cell: "Line 3 / station 120".into(),
            sensor: "XL-2000 SN 4711".into(),
            tool: "glue nozzle G2".into(),
        };
        model.commissioning.sensor = Some(Commissioned::from_result(
            &cell.commissioning,
            model.measured_now(),
        ));
        model.calibrate.reference = Some(ReferenceTool {
            flange_from_tool: reference,
            tip_detection_height_mm: cell.reference.tip_detection_height_mm,
            report: CalibrationReport::new(&cell.reference),
            measured_for: model.measured_now(),
        });
        model.calibrate.settings = cell.settings;
        let recalibrated = result.flange_from_tool;
        model.calibrate.last = Some(Finished {
            result,
            report: report.clone(),
            truth: Some(run.truth),
            accepted: false,
            judged_against: None,
        });
        let mut trace = TraceFile::new(
            "virtual cell ur10e-nominal, seed 21".into(),
            ProcedureTrace::calibration(&run.plan),
            &run.recording,
        );
        trace.result = Some(serde_json::to_value(&report).expect("report as JSON"));
        Job {
            session: model.session_file(),
            trace,
            reference,
            recalibrated,
        }
    })
}

/// All text of a PDF, pages in order, whitespace collapsed; and its page boxes.
fn read_pdf(path: &Path) -> (String, Vec<[f32; 4]>, lopdf::Document) {
    let bytes = std::fs::read(path).expect("the report exists");
    let doc = lopdf::Document::load_mem(&bytes).expect("lopdf opens the report");
    let pages = doc.get_pages();
    let numbers: Vec<u32> = pages.keys().copied().collect();
    let text = doc.extract_text(&numbers).expect("text extraction");
    let boxes = pages
        .values()
        .map(|id| {
            let page = doc.get_dictionary(*id).expect("page dictionary");
            let b = page
                .get(b"MediaBox")
                .and_then(|b| b.as_array())
                .expect("a MediaBox");
            let v: Vec<f32> = b.iter().map(|x| x.as_float().expect("number")).collect();
            [v[0], v[1], v[2], v[3]]
        })
        .collect();
    let text = text.split_whitespace().collect::<Vec<_>>().join(" ");
    (text, boxes, doc)
}

fn assert_a4(boxes: &[[f32; 4]]) {
    assert!(!boxes.is_empty(), "the report has pages");
    for b in boxes {
        // A4 is 210 × 297 mm = 595.28 × 841.89 pt.
        assert_eq!([b[0], b[1]], [0.0, 0.0]);
        assert!(
            (b[2] - 595.28).abs() < 0.5 && (b[3] - 841.89).abs() < 0.5,
            "{b:?}"
        );
    }
}

fn assert_contains(text: &str, needles: &[String]) {
    for needle in needles {
        assert!(
            text.contains(needle.as_str()),
            "the report lacks {needle:?}:\n{text}"
        );
    }
}

/// URScript pose of a frame, written out here (metres, rotation vector in radians).
fn urscript(pose: &Isometry3<f64>) -> String {
    let t = pose.translation.vector / 1000.0;
    let r = pose.rotation.scaled_axis();
    format!(
        "p[{:.6}, {:.6}, {:.6}, {:.6}, {:.6}, {:.6}]",
        t.x, t.y, t.z, r.x, r.y, r.z
    )
}

#[test]
fn the_report_of_the_real_job_prints_its_figures() {
    let job = job();
    let dir = temp_dir("job");
    let session = dir.join("job.tcfcal.json");
    let trace = dir.join("run.trace.json");
    let out = dir.join("report.pdf");
    job.session.write(&session).expect("session written");
    job.trace.write(&trace).expect("trace written");
    // Relative names, as a technician types them (and as the sample report shows them).
    let run = tcfcal_in(
        &dir,
        &[
            "report",
            "--session",
            "job.tcfcal.json",
            "--trace",
            "run.trace.json",
            "--out",
            "report.pdf",
        ],
    );
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    // `TCFCAL_SAMPLE_REPORT=docs/examples/commissioning-report.pdf` keeps this report as the
    // user guide's sample.
    if let Some(sample) = std::env::var_os("TCFCAL_SAMPLE_REPORT") {
        std::fs::copy(&out, sample).expect("sample report copied");
    }
    let (text, boxes, _) = read_pdf(&out);
    assert_a4(&boxes);

    // The sensor's figures, computed here from the session's four points.
    let stored = job.session.commissioning.as_ref().expect("commissioned");
    let p = stored.points_mm.map(|p| Point3::new(p[0], p[1], p[2]));
    let frame = SensorFrame::from_points(&BeamPoints {
        a: p[0],
        b: p[1],
        c: p[2],
        d: p[3],
    })
    .expect("a frame");
    let epsilon_deg = frame.epsilon_rad.to_degrees();
    let check =
        check_perpendicularity(&frame, &PerpendicularityTolerance::default()).expect("check");
    let verdict = match check.verdict {
        PerpendicularityVerdict::Pass => "verdict PASS",
        PerpendicularityVerdict::PassWithCorrection => "verdict PASS with oblique correction",
        PerpendicularityVerdict::Remount => "verdict RE-MOUNT the sensor",
    };
    let deviation = TcfDeviation::between(&job.recalibrated, &job.reference);
    let mut needles = vec![
        "Line 3 / station 120".to_owned(),
        "XL-2000 SN 4711".to_owned(),
        "glue nozzle G2".to_owned(),
        format!("tcfcal {}", env!("CARGO_PKG_VERSION")),
        format!("beam angle epsilon {epsilon_deg:.4}°"),
        format!("{:.2} arc-minutes", (epsilon_deg - 90.0).abs() * 60.0),
        verdict.to_owned(),
        urscript(&job.reference),
        {
            let t = job.reference.translation.vector;
            format!("{:.4}, {:.4}, {:.4}", t.x, t.y, t.z)
        },
        urscript(&job.recalibrated),
        format!("{:.4}", deviation.position_mm),
        format!("{:.4}", deviation.axis_deg),
        "Beam signals of the last run".to_owned(),
        "Beam plane from above".to_owned(),
        "Name".to_owned(),
        "Date".to_owned(),
        "Signature".to_owned(),
    ];
    for point in &stored.points_mm {
        for c in point {
            needles.push(format!("{c:.4}"));
        }
    }
    assert_contains(&text, &needles);
    // The plots' legends count what the trace holds: cuts on both beams, circle centres.
    let report: CalibrationReport =
        serde_json::from_value(job.trace.result.clone().unwrap()).unwrap();
    let centres = report
        .circles
        .iter()
        .filter(|c| c.crossing_mm.is_some())
        .count();
    assert!(centres >= 4, "{centres} fitted centres");
    assert_contains(&text, &[format!("fitted centres ({centres}")]);
    assert!(!text.contains("No sensor commissioning"), "{text}");
}

#[test]
fn an_incomplete_session_says_what_is_missing() {
    let dir = temp_dir("empty");
    let session = dir.join("empty.tcfcal.json");
    let out = dir.join("report.pdf");
    Model::new()
        .session_file()
        .write(&session)
        .expect("session written");
    let run = tcfcal(&[
        "report",
        "--session",
        session.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(stdout.contains("sensor commissioning"), "{stdout}");
    let (text, boxes, _) = read_pdf(&out);
    assert_a4(&boxes);
    assert_contains(
        &text,
        &[
            "not named (enter the cell name on screen 1)".into(),
            "not named (enter the sensor name on screen 1)".into(),
            "not named (enter the tool name on screen 1)".into(),
            "No sensor commissioning in this session: commission the sensor on screen 2".into(),
            "No reference tool in this session".into(),
            "No calibration or check in this session".into(),
            "No run trace in this report".into(),
            "No drift plot".into(),
            "Signature".into(),
        ],
    );
    // No blank figures stand in for the missing data.
    for blank in ["0.0000", "NaN", "inf"] {
        assert!(!text.contains(blank), "{blank} in {text}");
    }
}

#[test]
fn bad_input_is_refused_and_nothing_is_written() {
    let dir = temp_dir("bad");
    let out = dir.join("report.pdf");
    let missing = tcfcal(&[
        "report",
        "--session",
        dir.join("nope.json").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(missing.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&missing.stderr).contains("nope.json"));

    let corrupt = dir.join("corrupt.json");
    std::fs::write(&corrupt, "{ not a session").unwrap();
    let run = tcfcal(&[
        "report",
        "--session",
        corrupt.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(run.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&run.stderr).contains("not a tcfcal session"));

    let session = dir.join("empty.tcfcal.json");
    Model::new().session_file().write(&session).unwrap();
    let bad_trace = dir.join("bad.trace.json");
    std::fs::write(&bad_trace, r#"{"format": "tcfcal-trace", "version": 1}"#).unwrap();
    let run = tcfcal(&[
        "report",
        "--session",
        session.to_str().unwrap(),
        "--trace",
        bad_trace.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(run.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&run.stderr).contains("bad.trace.json"));
    assert!(!out.exists(), "no report from bad input");

    let unwritable = dir.join("no such folder").join("report.pdf");
    let run = tcfcal(&[
        "report",
        "--session",
        session.to_str().unwrap(),
        "--out",
        unwritable.to_str().unwrap(),
    ]);
    // Checked before the report is made (issue 22: outputs are checked before the work).
    assert_eq!(run.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&run.stderr).contains("does not exist; create it"));
    assert!(!unwritable.exists());
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp-"))
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
}

#[test]
fn a_long_history_runs_onto_more_pages_and_stays_on_them() {
    let job = job();
    let mut input = ReportInput::from_session(&job.session, None, "job.tcfcal.json").unwrap();
    // Names and warnings longer than a line stay on the page too.
    input.identifiers.cell = "Line 3 / station 120 / ".repeat(12);
    input.identifiers.sensor = "SN".repeat(150);
    let mut latest = job.session.last_result.clone().unwrap();
    latest.warnings.push("a warning that runs on ".repeat(20));
    let day = 86_400.0;
    let t0 = 1.8e9;
    // A history as the calibration history will give it: 60 dated recalibrations.
    input.calibrations = (0..60)
        .map(|i| ReportCalibration {
            time_utc: Some(tcfcal::report::utc_text(t0 + f64::from(i) * day)),
            ..ReportCalibration::of_report(None, &latest)
        })
        .collect();
    input.drift = (0..60)
        .map(|i| DriftPoint {
            unix_time_s: t0 + f64::from(i) * day,
            position_mm: 0.002 * f64::from(i),
            axis_deg: 0.001 * f64::from(i),
            change_position_mm: Some(0.001 * f64::from(i % 10)),
            change_axis_deg: Some(0.0005 * f64::from(i % 10)),
        })
        .collect();
    let dir = temp_dir("long");
    let out = dir.join("long.pdf");
    tcfcal::report::write(&input, &out).expect("written");
    let (text, boxes, doc) = read_pdf(&out);
    assert_a4(&boxes);
    assert!(boxes.len() >= 3, "{} pages", boxes.len());
    assert_contains(
        &text,
        &[
            "Drift: position".into(),
            "deviation from the reference (drift)".into(),
            "change from the TCF in use (judged)".into(),
            format!("tolerance of the verdict (up to {} mm)", input.tolerance_mm),
            // The last of the 60 days: 1.8e9 s + 59 days.
            "2027-03-15 08:00".into(),
            format!("page {} of {}", boxes.len(), boxes.len()),
        ],
    );
    // Every line of text starts on its page (the text operators' positions).
    for (number, id) in doc.get_pages() {
        let content =
            lopdf::content::Content::decode(&doc.get_page_content(id)).expect("content decodes");
        for op in content.operations.iter().filter(|o| o.operator == "Td") {
            let x = op.operands[0].as_float().unwrap();
            let y = op.operands[1].as_float().unwrap();
            assert!(
                (0.0..=560.0).contains(&x) && (20.0..=820.0).contains(&y),
                "page {number}: text at ({x}, {y})"
            );
        }
    }
    // The report dates follow the calendar (1.8e9 s is 2027-01-15 08:00 UTC).
    assert_eq!(tcfcal::report::utc_text(t0), "2027-01-15 08:00 UTC");
}

/// The report takes the tool's dated calibrations, the drift and the plots of the latest run
/// from the history the runs were recorded in; the figures are read back through
/// `tcfcal history --json`, not from the report's code.
#[test]
fn the_report_takes_the_tools_calibrations_from_the_history() {
    let dir = temp_dir("history");
    let db = dir.join("history.sqlite");
    let _ = std::fs::remove_file(&db);
    let db_arg = db.to_str().unwrap();
    for (seed, fault) in [
        ("4", "offset=1:0,tilt=1"),
        ("5", "offset=2:-1,tilt=2,length=-1"),
    ] {
        let run = tcfcal_in(
            &dir,
            &[
                "calibrate",
                "--scenario",
                "ur10e-nominal",
                "--seed",
                seed,
                "--fault",
                fault,
                "--db",
                db_arg,
                "--tool",
                "glue nozzle G2",
            ],
        );
        assert!(
            run.status.success(),
            "{}",
            String::from_utf8_lossy(&run.stderr)
        );
    }
    // Another tool's run must not appear.
    let other = tcfcal_in(
        &dir,
        &[
            "calibrate",
            "--seed",
            "6",
            "--db",
            db_arg,
            "--tool",
            "weld torch T1",
        ],
    );
    assert!(other.status.success());
    let listed = tcfcal_in(
        &dir,
        &[
            "history",
            "--db",
            db_arg,
            "--tool",
            "glue nozzle G2",
            "--json",
        ],
    );
    assert!(listed.status.success());
    let rows: Vec<serde_json::Value> = serde_json::from_slice(&listed.stdout).unwrap();
    let calibrations: Vec<&serde_json::Value> =
        rows.iter().filter(|r| r["kind"] == "calibration").collect();
    assert_eq!(calibrations.len(), 2, "{rows:?}");

    let session = dir.join("job.tcfcal.json");
    job().session.write(&session).expect("session written");
    let run = tcfcal_in(
        &dir,
        &[
            "report",
            "--session",
            "job.tcfcal.json",
            "--out",
            "report.pdf",
            "--db",
            db_arg,
        ],
    );
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let (text, boxes, _) = read_pdf(&dir.join("report.pdf"));
    assert_a4(&boxes);
    let mut needles = vec![
        "Drift: position".to_owned(),
        "change from the TCF in use (judged)".to_owned(),
        // No trace given: the latest recorded calibration's plots.
        "Beam signals of the last run".to_owned(),
        db_arg.to_owned(),
    ];
    for c in &calibrations {
        // "2026-12-13T12:05:00Z" is printed to the minute: "2026-12-13 12:05".
        let time = c["time"].as_str().unwrap();
        needles.push(time[..16].replace('T', " "));
        let deviation = c["deviation_from_reference"]["position_mm"]
            .as_f64()
            .unwrap();
        needles.push(tcfcal::files::results::num(deviation, 0, 4));
    }
    assert_contains(&text, &needles);
    assert!(
        !text.contains("weld torch"),
        "another tool's run is in the report"
    );
    assert!(
        !text.contains("in session"),
        "the history's dated rows replace the session's"
    );

    let missing = tcfcal_in(
        &dir,
        &[
            "report",
            "--session",
            "job.tcfcal.json",
            "--out",
            "r2.pdf",
            "--db",
            "no-such.sqlite",
        ],
    );
    assert_eq!(missing.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&missing.stderr).contains("no history at"));
    assert!(!dir.join("r2.pdf").exists());
}

#[test]
fn the_app_writes_the_report_of_its_session() {
    use egui_kittest::kittest::Queryable;

    let dir = temp_dir("app");
    let out = dir.join("from-the-app.pdf");
    let unwritable = dir.join("no such folder").join("report.pdf");
    let mut harness =
        crate::ui::harness_with_history([out.clone(), unwritable.clone()].into(), None);
    harness.run();
    harness
        .get_by_label("Commissioning report (PDF)...")
        .click();
    harness.run();
    assert!(
        harness.state().model.messages.error.is_none(),
        "{:?}",
        harness.state().model.messages.error
    );
    let (text, boxes, _) = read_pdf(&out);
    assert_a4(&boxes);
    assert_contains(&text, &["No sensor commissioning in this session".into()]);
    assert!(
        harness
            .state()
            .model
            .messages
            .log
            .iter()
            .any(|l| l.contains("commissioning report written")),
        "{:?}",
        harness.state().model.messages.log
    );
    // A folder that does not exist: the user is told, and nothing is left behind.
    harness
        .get_by_label("Commissioning report (PDF)...")
        .click();
    harness.run();
    let error = harness
        .state()
        .model
        .messages
        .error
        .clone()
        .unwrap_or_default();
    assert!(error.contains("the report was not written"), "{error}");
    assert!(!unwritable.exists());
}

/// Each page's text on its own.
fn page_texts(doc: &lopdf::Document) -> Vec<String> {
    doc.get_pages()
        .keys()
        .map(|n| {
            let text = doc.extract_text(&[*n]).expect("text extraction");
            text.split_whitespace().collect::<Vec<_>>().join(" ")
        })
        .collect()
}

#[test]
fn a_report_from_the_virtual_cell_says_training_on_every_page() {
    // Issue 13: a virtual-cell report looked like a real commissioning, ready to sign.
    let job = job();
    let dir = temp_dir("training");
    let input = ReportInput::from_session(&job.session, None, "job.tcfcal.json").unwrap();
    let out = dir.join("training.pdf");
    tcfcal::report::write(&input, &out).expect("written");
    let (text, _, doc) = read_pdf(&out);
    let pages = page_texts(&doc);
    assert!(pages.len() >= 2, "{} pages", pages.len());
    for (i, page) in pages.iter().enumerate() {
        assert!(
            page.contains("TRAINING: virtual cell, scenario ur10e-nominal"),
            "page {}: {page}",
            i + 1
        );
        assert!(page.contains("do not sign"), "page {}: {page}", i + 1);
    }
    assert!(text.contains("Do not sign it."), "{text}");

    // The same data from a UR robot is a real report; a UR session whose trace was recorded
    // on the virtual cell is not.
    let mut on_robot = job.session.clone();
    on_robot.cell = tcfcal::workflow::CellChoice::Ur(Box::default());
    let real = ReportInput::from_session(&on_robot, None, "robot.tcfcal.json").unwrap();
    let out = dir.join("real.pdf");
    tcfcal::report::write(&real, &out).expect("written");
    let (text, _, _) = read_pdf(&out);
    assert!(!text.contains("TRAINING"), "{text}");
    assert!(!text.contains("Do not sign"), "{text}");
    let mixed =
        ReportInput::from_session(&on_robot, Some(job.trace.clone()), "robot.tcfcal.json").unwrap();
    let out = dir.join("mixed.pdf");
    tcfcal::report::write(&mixed, &out).expect("written");
    let (_, _, doc) = read_pdf(&out);
    for page in page_texts(&doc) {
        assert!(
            page.contains("TRAINING: virtual cell ur10e-nominal, seed 21"),
            "{page}"
        );
    }
}
