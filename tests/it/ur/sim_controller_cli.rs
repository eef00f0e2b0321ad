//! `tcfcal sim-controller` as a user runs it: where it listens, bad input, exit statuses.

use std::process::Command;

fn tcfcal(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_tcfcal"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("the tcfcal binary runs")
}

const FREE_PORTS: [&str; 10] = [
    "--rtde-port",
    "0",
    "--dashboard-port",
    "0",
    "--secondary-port",
    "0",
    "--primary-port",
    "0",
    "--realtime-port",
    "0",
];

#[test]
fn says_where_it_listens_and_stops_after_its_duration() {
    let mut args = vec![
        "sim-controller",
        "--scenario",
        "ur10-cb3",
        "--duration-s",
        "0.3",
    ];
    args.extend(FREE_PORTS);
    let out = tcfcal(&args);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("controller 3.15"), "{stdout}");
    for name in ["RTDE", "dashboard", "secondary", "primary", "real-time"] {
        assert!(
            stdout
                .lines()
                .any(|l| l.trim_start().starts_with(name) && l.contains("127.0.0.1:")),
            "{stdout}"
        );
    }
    assert!(!String::from_utf8_lossy(&out.stderr).contains("WARNING"));
}

#[test]
fn an_unknown_scenario_is_bad_input_on_one_line() {
    let mut args = vec![
        "sim-controller",
        "--scenario",
        "no-such-cell",
        "--duration-s",
        "0",
    ];
    args.extend(FREE_PORTS);
    let out = tcfcal(&args);
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
    assert!(stderr.contains("no-such-cell"), "{stderr}");
}

#[test]
fn a_negative_duration_is_bad_input() {
    let mut args = vec!["sim-controller", "--duration-s", "-1"];
    args.extend(FREE_PORTS);
    let out = tcfcal(&args);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--duration-s"));
}
