//! The command line: one subcommand per job, headless. Exit status 0 on success, 2 for bad
//! input (with one line naming the field and the problem), 1 for a failure while running.

mod analyze;
mod bench;
mod calibrate;
mod calibrate_robot;
mod history;
mod job_options;
mod report;
mod sensor_frame;
mod sim_controller;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Commissioning of a cross-laser sensor and calibration of a robot's tool centre frame.
#[derive(Debug, Parser)]
#[command(name = "tcfcal", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// Without a subcommand: render the window once the view has data, save it as PNG, exit
    #[arg(long, value_name = "PATH")]
    screenshot: Option<std::path::PathBuf>,
    /// The view for --screenshot: cell, commissioning, perpendicularity, reference, calibrate,
    /// troubleshoot, history
    #[arg(long, value_name = "NAME", default_value = "cell")]
    view: String,
    /// The virtual cell's scenario the window opens with
    #[arg(long, value_name = "NAME")]
    scenario: Option<String>,
    /// The history database the window records into (default: history.sqlite in the
    /// platform's data folder)
    #[arg(long, value_name = "PATH")]
    db: Option<std::path::PathBuf>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Compute the sensor frame and the perpendicularity check from the jog points A, B, C, D.
    SensorFrame(sensor_frame::Args),
    /// Commission, calibrate the reference tool, recalibrate the tool: on the virtual cell (with a
    /// fault of your choice) or on a UR robot (--robot).
    Calibrate(Box<calibrate::Args>),
    /// Re-run both estimators on a recorded trace and print what the live run printed.
    Analyze(analyze::Args),
    /// Accuracy and cycle-time benchmark on the virtual cell (Monte Carlo over random faults).
    Bench(bench::Args),
    /// Run the virtual cell behind UR's RTDE, dashboard, secondary and primary interfaces.
    SimController(sim_controller::Args),
    /// The recorded commissionings, calibrations, checks and repeat studies, per tool.
    History(history::Args),
    /// Write the commissioning report of a saved session as a PDF to print and sign.
    Report(report::Args),
}

/// How a command ended, mapped to the exit status.
pub(crate) enum Failure {
    /// The input cannot be used (status 2).
    BadInput(String),
    /// A procedure or job failed while running (status 1).
    Procedure(String),
}

/// Writes a command's output to stdout; a closed pipe (`| head`) ends quietly, not in a panic.
pub(crate) fn print_out(text: &str) {
    use std::io::Write;
    let mut stdout = std::io::stdout().lock();
    let _ = stdout
        .write_all(text.as_bytes())
        .and_then(|()| stdout.flush());
}

/// No subcommand: the window on the virtual cell, or one screenshot of it.
fn gui(
    screenshot: Option<std::path::PathBuf>,
    view: &str,
    scenario: Option<String>,
    db: Option<std::path::PathBuf>,
) -> Result<(), Failure> {
    let screen = crate::app::Screen::from_view_name(view)
        .ok_or_else(|| Failure::BadInput(format!(
            "--view {view}: not a view; use cell, commissioning, perpendicularity, reference, calibrate, troubleshoot or history"
        )))?;
    if let Some(name) = &scenario {
        crate::sim::Scenario::load(name)
            .map_err(|e| Failure::BadInput(format!("--scenario: {e}")))?;
    }
    // Not yet a plant history for the window: a URI taken as a file name would make folders
    // named `postgresql:`.
    if let Some(db) = &db
        && db
            .to_str()
            .is_some_and(crate::history::plant::target::is_uri)
    {
        return Err(Failure::BadInput(format!(
            "--db {}: the window records into a laptop history only (a file) in this build; record into the plant history from the command line (calibrate --db URI)",
            crate::history::plant::target::redact(&db.to_string_lossy())
        )));
    }
    if let Some(png) = &screenshot {
        let mut inputs: Vec<(&str, &std::path::Path)> = Vec::new();
        if let Some(name) = &scenario {
            inputs.push(("--scenario", std::path::Path::new(name)));
        }
        if let Some(db) = &db {
            inputs.push(("--db", db));
        }
        crate::files::refuse_output_over_input("--screenshot", png, &inputs)
            .map_err(Failure::BadInput)?;
        crate::files::check_output("--screenshot", png).map_err(Failure::BadInput)?;
    }
    match screenshot {
        Some(path) => crate::ui::screenshot(&path, screen, scenario).map_err(Failure::Procedure),
        None => crate::ui::run(scenario, db).map_err(Failure::Procedure),
    }
}

/// The one line for options that mean nothing together, from clap's error: which two, and
/// why they conflict.
fn conflict_message(e: &clap::Error) -> String {
    use clap::error::{ContextKind, ContextValue};
    let names = |kind| match e.get(kind) {
        Some(ContextValue::String(s)) => vec![s.clone()],
        Some(ContextValue::Strings(list)) => list.clone(),
        _ => Vec::new(),
    };
    // clap names an option with its value placeholder (`--scenario <SCENARIO>`): the option
    // alone reads better in one line.
    let option = |text: &str| text.split_whitespace().next().unwrap_or(text).to_owned();
    let given: Vec<String> = names(ContextKind::InvalidArg)
        .iter()
        .map(|n| option(n))
        .collect();
    let prior: Vec<String> = names(ContextKind::PriorArg)
        .iter()
        .map(|n| option(n))
        .collect();
    let all: Vec<&str> = given.iter().chain(&prior).map(String::as_str).collect();
    let why = if all.contains(&"--robot") {
        " (--scenario, --seed, --fault and --repeat are the virtual cell's)"
    } else if all.contains(&"--no-history") {
        " (--no-history records nothing; --db says where to record)"
    } else {
        ""
    };
    match (given.is_empty(), prior.is_empty()) {
        (false, false) if prior.len() == 1 => format!(
            "{} cannot be used with {}: leave one out{why}",
            given.join(", "),
            prior[0]
        ),
        (false, false) => format!(
            "{} cannot be used with {}: leave out {} or those{why}",
            given.join(", "),
            prior.join(", "),
            given.join(", ")
        ),
        // An error without its context (not what clap gives today): its own first line.
        _ => {
            let text = e.to_string();
            let first = text.lines().next().unwrap_or_default();
            format!("{}{why}", first.trim_start_matches("error: "))
        }
    }
}

/// Parses the command line and runs the chosen command.
pub fn run() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        // Options that mean nothing together (`--repeat` with `--robot`): one line that says
        // which, not silently ignored and not the whole usage.
        Err(e) if e.kind() == clap::error::ErrorKind::ArgumentConflict => {
            eprintln!("tcfcal: {}", conflict_message(&e));
            return ExitCode::from(2);
        }
        Err(e) => e.exit(),
    };
    // `tcfcal --db X history` would otherwise read the default history without a word.
    if cli.db.is_some() && cli.command.is_some() {
        eprintln!(
            "tcfcal: --db before a subcommand is the window's; put it after: tcfcal history --db PATH"
        );
        return ExitCode::from(2);
    }
    let outcome = match cli.command {
        Some(Command::SensorFrame(args)) => sensor_frame::run(&args),
        Some(Command::Calibrate(args)) => calibrate::run(&args),
        Some(Command::Analyze(args)) => analyze::run(&args),
        Some(Command::Bench(args)) => bench::run(&args),
        Some(Command::SimController(args)) => sim_controller::run(&args),
        Some(Command::History(args)) => history::run(&args),
        Some(Command::Report(args)) => report::run(&args),
        None => gui(cli.screenshot, &cli.view, cli.scenario, cli.db),
    };
    match outcome {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::BadInput(message)) => {
            eprintln!("tcfcal: {message}");
            ExitCode::from(2)
        }
        Err(Failure::Procedure(message)) => {
            eprintln!("tcfcal: {message}");
            ExitCode::from(1)
        }
    }
}
