//! `tcfcal sim-controller`: the virtual cell behind UR's own protocols (RTDE, dashboard,
//! secondary and primary interfaces), paced to the wall clock, until Ctrl-C or `--duration-s`.

use std::net::IpAddr;
use std::time::{Duration, Instant};

use super::Failure;
use crate::sim::Mounted;
use crate::virtual_controller::{
    ControllerError, ControllerOptions, SafetyEvent, VirtualController,
};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Scenario: a built-in name (ideal, ur10e-nominal, ur10-cb3, stress) or a TOML file
    #[arg(long, default_value = "ur10e-nominal")]
    scenario: String,
    /// Seed of the cell's noise
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Address to listen on; anything but loopback exposes a robot-controlling server
    #[arg(long, default_value = "127.0.0.1")]
    bind: IpAddr,
    /// RTDE port (0: any free port)
    #[arg(long, default_value_t = crate::ur::rtde::RTDE_PORT)]
    rtde_port: u16,
    /// Dashboard server port (0: any free port)
    #[arg(long, default_value_t = crate::ur::dashboard::DASHBOARD_PORT)]
    dashboard_port: u16,
    /// Secondary interface port, where scripts are sent (0: any free port)
    #[arg(long, default_value_t = crate::ur::SECONDARY_PORT)]
    secondary_port: u16,
    /// Primary interface port: the robot state and every robot message (a refused script, a
    /// runtime error), as on a real controller; scripts are taken there too (0: any free port)
    #[arg(long, default_value_t = crate::ur::PRIMARY_PORT)]
    primary_port: u16,
    /// Real-time interface port: scripts are taken there too (ur_rtde sends its control
    /// script to it); its state package is not streamed (0: any free port)
    #[arg(long, default_value_t = crate::virtual_controller::REALTIME_PORT)]
    realtime_port: u16,
    /// Stop after this many seconds (default: run until Ctrl-C)
    #[arg(long, allow_negative_numbers = true)]
    duration_s: Option<f64>,
    /// Move the robot to and fro across the beams while no program runs
    #[arg(long)]
    demo_motion: bool,
    /// What is on the flange: the tool being calibrated or the calibration pin
    #[arg(long, value_enum, default_value_t = OnFlange::Tool)]
    mounted: OnFlange,
    /// Simulated seconds per wall-clock second (a trainer's fast-forward; 1 = real time)
    #[arg(long, default_value_t = 1.0)]
    speed_factor: f64,
    /// Controller software to claim, e.g. 3.8 or 5.3 (3.x for a CB3 scenario, 5.x for
    /// e-Series; default 3.15.7 / 5.11.1): registers 24-47 exist from 3.9 / 5.3, dashboard
    /// commands by version
    #[arg(long)]
    controller_version: Option<String>,
    /// The arm: UR3, UR5, UR10 (CB3 scenario) or UR3e, UR5e, UR10e, UR16e (e-Series; default
    /// UR10 / UR10e); its kinematics give the joints and the reach
    #[arg(long, value_parser = parse_robot_model)]
    robot_model: Option<crate::virtual_controller::kinematics::RobotModel>,
}

fn parse_robot_model(
    text: &str,
) -> Result<crate::virtual_controller::kinematics::RobotModel, String> {
    use crate::virtual_controller::kinematics::RobotModel;
    RobotModel::from_name(text).ok_or_else(|| {
        let names: Vec<&str> = RobotModel::ALL.iter().map(|m| m.name()).collect();
        format!("no robot model {text:?}: one of {}", names.join(", "))
    })
}

/// The trainer's console on standard input: what a person does by hand at the cell.
const CONSOLE_HELP: &str = "console commands (one per line on standard input):
  mount pin | mount tool     put the calibration pin or the tool on the flange
  fault SPEC | fault none    bend the tool (offset=x:y,tilt=deg,azimuth=deg,length=mm) or repair it
  stations FILE              jog the pin near A, B, C, D and write their poses to FILE
  protective stop            the safety system stops the arm (unlock 5 s later)
  safeguard stop | safeguard reset   a safeguard (door, light curtain) opens / is reset
  estop | system estop | estop release   the pendant's / the cell's emergency stop
  reduced on | reduced off   the reduced safety limits apply / no longer
  violation | safety fault   the safety system stops and powers off the arm (restart safety)
  remote on | remote off     the pendant's Remote/Local switch (e-Series)";

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum OnFlange {
    Tool,
    Pin,
}

/// The longest `--duration-s`: a year (longer is "until Ctrl-C", which is the default).
const MAX_DURATION_S: f64 = 365.0 * 24.0 * 3600.0;

pub fn run(args: &Args) -> Result<(), Failure> {
    let (lo, hi) = crate::virtual_controller::SPEED_FACTOR_RANGE;
    if !(args.speed_factor >= lo && args.speed_factor <= hi) {
        return Err(Failure::BadInput(format!(
            "--speed-factor must be {lo} to {hi} (1 = real time), got {}",
            args.speed_factor
        )));
    }
    let duration = match args.duration_s {
        Some(d) if !(d.is_finite() && (0.0..=MAX_DURATION_S).contains(&d)) => {
            return Err(Failure::BadInput(format!(
                "--duration-s must be 0 to {MAX_DURATION_S} seconds (a year), got {d}; leave it out to run until Ctrl-C"
            )));
        }
        Some(d) => Some(Duration::from_secs_f64(d)),
        None => None,
    };
    if !args.bind.is_loopback() {
        eprintln!(
            "tcfcal: WARNING: listening on {}, not on loopback: anyone who can reach this \
             address can command the virtual robot",
            args.bind
        );
    }
    let options = ControllerOptions {
        scenario: args.scenario.clone(),
        seed: args.seed,
        bind: args.bind,
        rtde_port: args.rtde_port,
        dashboard_port: args.dashboard_port,
        secondary_port: args.secondary_port,
        primary_port: args.primary_port,
        realtime_port: args.realtime_port,
        demo_motion: args.demo_motion,
        mounted: match args.mounted {
            OnFlange::Tool => Mounted::Tool,
            OnFlange::Pin => Mounted::Pin,
        },
        speed_factor: args.speed_factor,
        missing_outputs: Vec::new(),
        software_version: args.controller_version.clone(),
        robot_model: args.robot_model,
    };
    let controller = VirtualController::start(&options).map_err(|e| match e {
        ControllerError::Scenario(m) => Failure::BadInput(m),
        other => Failure::Procedure(other.to_string()),
    })?;
    let a = controller.addrs();
    super::print_out(&format!(
        "tcfcal sim-controller: scenario {} (seed {}), controller {}\n  RTDE       {}\n  \
         dashboard  {}\n  secondary  {}\n  primary    {}\n  real-time  {}\n{}\n",
        args.scenario,
        args.seed,
        controller.controller_version(),
        a.rtde,
        a.dashboard,
        a.secondary,
        a.primary,
        a.realtime,
        match duration {
            Some(d) => format!("running for {:.1} s", d.as_secs_f64()),
            None => "running until Ctrl-C".to_owned(),
        }
    ));
    super::print_out(&format!("{CONSOLE_HELP}\n"));
    let controller = std::sync::Arc::new(controller);
    let scenario =
        crate::sim::Scenario::load(&args.scenario).map_err(|e| Failure::BadInput(e.to_string()))?;
    {
        let controller = controller.clone();
        let seed = args.seed;
        let source = std::path::PathBuf::from(&args.scenario);
        // Ends by itself when standard input closes (no console: nothing to do).
        std::thread::spawn(move || console(&controller, &scenario, &source, seed));
    }
    let start = Instant::now();
    loop {
        std::thread::sleep(Duration::from_millis(50));
        if duration.is_some_and(|d| start.elapsed() >= d) {
            break;
        }
    }
    // While the console thread holds the controller the process ends and closes everything.
    if let Ok(controller) = std::sync::Arc::try_unwrap(controller) {
        controller.shutdown();
    }
    Ok(())
}

/// The safety event a console line names, and what it does in words.
fn safety_command(line: &str) -> Option<(SafetyEvent, &'static str)> {
    let words: Vec<String> = line
        .split_whitespace()
        .map(str::to_ascii_lowercase)
        .collect();
    let words: Vec<&str> = words.iter().map(String::as_str).collect();
    Some(match words.as_slice() {
        ["protective", "stop"] => (SafetyEvent::ProtectiveStop, "protective stop"),
        ["safeguard", "stop"] => (SafetyEvent::SafeguardStop, "safeguard stop"),
        ["safeguard", "reset"] => (SafetyEvent::SafeguardReset, "safeguard reset"),
        ["estop"] => (
            SafetyEvent::EmergencyStop,
            "the pendant's emergency stop pressed",
        ),
        ["system", "estop"] => (
            SafetyEvent::SystemEmergencyStop,
            "the cell's emergency stop input open",
        ),
        ["estop", "release"] => (
            SafetyEvent::EmergencyStopReleased,
            "emergency stop released (power on and release the brakes)",
        ),
        ["reduced", "on"] => (SafetyEvent::Reduced(true), "reduced mode"),
        ["reduced", "off"] => (SafetyEvent::Reduced(false), "reduced mode off"),
        ["violation"] => (SafetyEvent::Violation, "safety violation (restart safety)"),
        ["safety", "fault"] => (SafetyEvent::Fault, "safety fault (restart safety)"),
        ["remote", "on"] => (SafetyEvent::RemoteControl(true), "remote control"),
        ["remote", "off"] => (SafetyEvent::RemoteControl(false), "local control"),
        _ => return None,
    })
}

/// Reads console commands until standard input closes; answers on standard output.
fn console(
    controller: &VirtualController,
    scenario: &crate::sim::Scenario,
    scenario_source: &std::path::Path,
    seed: u64,
) {
    use std::io::BufRead;
    let mut technician = crate::sim::technician::Technician::new(seed);
    for line in std::io::stdin().lock().lines() {
        let Ok(line) = line else { break };
        let line = line.trim();
        if let Some((event, what)) = safety_command(line) {
            controller.safety_event(event);
            super::print_out(&format!(
                "ok: {what}; safety mode {}\n",
                controller.safety_mode().name()
            ));
            continue;
        }
        let answer = match line.split_once(' ').unwrap_or((line, "")) {
            ("", _) => continue,
            ("mount", "pin") => {
                controller.mount(Mounted::Pin);
                "ok: the calibration pin is mounted".to_owned()
            }
            ("mount", "tool") => {
                controller.mount(Mounted::Tool);
                "ok: the tool is mounted".to_owned()
            }
            ("fault", spec) => {
                use super::calibrate::FaultChoice;
                let fault = match super::calibrate::parse_fault(spec.trim()) {
                    Ok(FaultChoice::Given(fault)) => Ok(Some(fault)),
                    Ok(FaultChoice::None) => Ok(None),
                    Ok(FaultChoice::Random) => Ok(Some(technician.random_fault())),
                    Err(message) => Err(message),
                };
                match fault {
                    Ok(fault) => {
                        controller.set_tool_fault(fault);
                        format!("ok: tool fault {fault:?}")
                    }
                    Err(message) => format!("error: {message}"),
                }
            }
            ("stations", path)
                if crate::files::same_file(std::path::Path::new(path.trim()), scenario_source) =>
            {
                format!(
                    "error: {} is the scenario file this controller runs; write the stations elsewhere",
                    path.trim()
                )
            }
            ("stations", path) => {
                let pin = crate::sim::technician::pin_geometry(scenario);
                let truth = controller.ground_truth_for_tests_and_training();
                let stations = technician.jog_stations(&truth, &pin);
                match crate::files::stations::write(
                    std::path::Path::new(path.trim()),
                    &stations,
                    "jogged by the virtual cell's technician",
                ) {
                    Ok(()) => format!("ok: stations written to {}", path.trim()),
                    Err(e) => format!("error: {e}"),
                }
            }
            _ => format!("error: unknown command `{line}`\n{CONSOLE_HELP}"),
        };
        super::print_out(&format!("{answer}\n"));
    }
}
