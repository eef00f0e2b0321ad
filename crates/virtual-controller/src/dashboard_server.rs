//! The virtual controller's Dashboard Server (port 29999): every command of UR's command
//! table with the software version that brought it, UR's reply texts, and the command's
//! effect on the controller.
//!
//! The table is UR's Client Library's (`crates/ur/src/dashboard_client_implementation_g5.cpp`,
//! `g_command_list`: the command, the reply pattern a client matches, and the first CB3 and
//! e-Series software that has it; "5.99" / "3.99" there mean "never on that series"). A
//! command the claimed version does not have is answered `could not understand: '<line>'`,
//! as a real controller answers an unknown line. This server has its own table on purpose:
//! tcfcal's client (`crate::ur::dashboard`) is tested against it, so sharing the client's
//! parser would hide the client's mistakes.
//!
//! Where UR documents no reply text (the refusal in local control, `isProgramSaved` without
//! a program, the serial number), the reply is chosen to match the pattern URCL expects and
//! docs/ur-setup.md lists it.

use crate::ur::rtde::codec::ControllerVersion;

use super::safety::{BRAKE_RELEASE_S, POWER_ON_S, Power, SafetyMode};
use super::{Program, State};

/// Seconds after a protective stop before it may be unlocked (UR: 5 s).
pub const UNLOCK_DELAY_S: f64 = 5.0;

/// A Dashboard Server command, as the table names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Command {
    Load,
    Play,
    Stop,
    Pause,
    Quit,
    Shutdown,
    Running,
    RobotMode,
    GetLoadedProgram,
    Popup,
    ClosePopup,
    AddToLog,
    IsProgramSaved,
    ProgramState,
    PolyscopeVersion,
    Version,
    SetUserRole,
    GetUserRole,
    SetOperationalMode,
    GetOperationalMode,
    ClearOperationalMode,
    PowerOn,
    PowerOff,
    BrakeRelease,
    SafetyMode,
    SafetyStatus,
    UnlockProtectiveStop,
    CloseSafetyPopup,
    LoadInstallation,
    RestartSafety,
    IsInRemoteControl,
    GetSerialNumber,
    GetRobotModel,
    GenerateFlightReport,
    GenerateSupportFile,
    SaveLog,
}

/// One row of the table: the command's words (lower case), whether it takes an argument,
/// and the first CB3 and e-Series software with it (`None`: never on that series).
struct Row {
    command: Command,
    words: &'static str,
    argument: bool,
    cb3: Option<(u32, u32)>,
    e_series: Option<(u32, u32)>,
}

const fn row(
    command: Command,
    words: &'static str,
    argument: bool,
    cb3: Option<(u32, u32)>,
    e_series: Option<(u32, u32)>,
) -> Row {
    Row {
        command,
        words,
        argument,
        cb3,
        e_series,
    }
}

/// UR's Client Library's table (the CB3 "1.x" versions are older than any CB3 3.x: from
/// 3.0 here).
const TABLE: &[Row] = {
    use Command as C;
    const ALL: Option<(u32, u32)> = Some((3, 0));
    const E5: Option<(u32, u32)> = Some((5, 0));
    &[
        row(
            C::LoadInstallation,
            "load installation",
            true,
            Some((3, 2)),
            E5,
        ),
        row(C::Load, "load", true, ALL, E5),
        row(C::Play, "play", false, ALL, E5),
        row(C::Stop, "stop", false, ALL, E5),
        row(C::Pause, "pause", false, ALL, E5),
        row(C::Quit, "quit", false, ALL, E5),
        row(C::Shutdown, "shutdown", false, ALL, E5),
        row(C::Running, "running", false, ALL, E5),
        row(C::RobotMode, "robotmode", false, ALL, E5),
        row(C::GetLoadedProgram, "get loaded program", false, ALL, E5),
        row(C::ClosePopup, "close popup", false, ALL, E5),
        row(C::Popup, "popup", true, ALL, E5),
        row(C::AddToLog, "addtolog", true, ALL, E5),
        row(C::IsProgramSaved, "isprogramsaved", false, ALL, E5),
        row(C::ProgramState, "programstate", false, ALL, E5),
        row(C::PolyscopeVersion, "polyscopeversion", false, ALL, E5),
        row(C::Version, "version", false, None, E5),
        row(C::SetUserRole, "setuserrole", true, Some((3, 1)), None),
        row(C::GetUserRole, "getuserrole", false, Some((3, 1)), None),
        row(
            C::SetOperationalMode,
            "set operational mode",
            true,
            None,
            E5,
        ),
        row(
            C::GetOperationalMode,
            "get operational mode",
            false,
            None,
            Some((5, 6)),
        ),
        row(
            C::ClearOperationalMode,
            "clear operational mode",
            false,
            None,
            E5,
        ),
        row(C::PowerOn, "power on", false, ALL, E5),
        row(C::PowerOff, "power off", false, ALL, E5),
        row(C::BrakeRelease, "brake release", false, ALL, E5),
        row(C::SafetyMode, "safetymode", false, ALL, E5),
        row(C::SafetyStatus, "safetystatus", false, None, Some((5, 4))),
        row(
            C::UnlockProtectiveStop,
            "unlock protective stop",
            false,
            Some((3, 1)),
            E5,
        ),
        row(
            C::CloseSafetyPopup,
            "close safety popup",
            false,
            Some((3, 1)),
            E5,
        ),
        row(
            C::RestartSafety,
            "restart safety",
            false,
            Some((3, 7)),
            Some((5, 1)),
        ),
        row(
            C::IsInRemoteControl,
            "is in remote control",
            false,
            None,
            Some((5, 6)),
        ),
        row(
            C::GetSerialNumber,
            "get serial number",
            false,
            Some((3, 12)),
            Some((5, 6)),
        ),
        row(
            C::GetRobotModel,
            "get robot model",
            false,
            Some((3, 12)),
            Some((5, 6)),
        ),
        row(
            C::GenerateFlightReport,
            "generate flight report",
            true,
            Some((3, 13)),
            Some((5, 8)),
        ),
        row(
            C::GenerateSupportFile,
            "generate support file",
            true,
            Some((3, 13)),
            Some((5, 8)),
        ),
        row(C::SaveLog, "savelog", false, Some((3, 13)), Some((5, 8))),
    ]
};

/// The command in `line` and its argument, if the claimed software `v` has it.
pub fn parse(line: &str, v: &ControllerVersion) -> Option<(Command, String)> {
    let line = line.trim();
    let lower = line.to_ascii_lowercase();
    let row = TABLE.iter().find(|r| {
        if r.argument {
            lower == r.words || lower.starts_with(&format!("{} ", r.words))
        } else {
            lower == r.words
        }
    })?;
    let first = if v.is_cb3() { row.cb3 } else { row.e_series }?;
    if (v.major, v.minor) < first {
        return None;
    }
    let argument = line.get(row.words.len()..).unwrap_or("").trim().to_owned();
    Some((row.command, argument))
}

/// Commands the pendant's local control refuses from the network (e-Series): those that move
/// or power the arm or change the program.
fn needs_remote_control(c: Command) -> bool {
    use Command as C;
    matches!(
        c,
        C::Load
            | C::LoadInstallation
            | C::Play
            | C::Pause
            | C::Stop
            | C::PowerOn
            | C::PowerOff
            | C::BrakeRelease
            | C::UnlockProtectiveStop
            | C::RestartSafety
            | C::SetOperationalMode
            | C::ClearOperationalMode
            | C::Shutdown
    )
}

/// What the server does after replying.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum After {
    Continue,
    /// `quit`: close this connection.
    Close,
    /// `shutdown`: the controller shuts down.
    Shutdown,
}

/// The reply to `line` and its effect on the controller at controller time `now_s`.
pub fn answer(st: &mut State, v: &ControllerVersion, line: &str, now_s: f64) -> (String, After) {
    let Some((command, argument)) = parse(line, v) else {
        return (
            format!("could not understand: '{}'", line.trim()),
            After::Continue,
        );
    };
    if !v.is_cb3() && !st.remote_control && needs_remote_control(command) {
        return (
            format!(
                "Failed to execute: {}: the robot is in local control (switch the pendant to \
                 Remote)",
                line.trim()
            ),
            After::Continue,
        );
    }
    (reply(st, v, command, &argument, now_s), after(command))
}

/// The effect of `command` (without an argument) as the dashboard applies it: the
/// controller commands of the primary and secondary interfaces (`power on`, ...) do the same.
pub fn apply(st: &mut State, command: Command) {
    let v = st.software;
    let now_s = st.now_s;
    let _ = reply(st, &v, command, "", now_s);
}

fn after(c: Command) -> After {
    match c {
        Command::Quit => After::Close,
        Command::Shutdown => After::Shutdown,
        _ => After::Continue,
    }
}

fn program_name(st: &State) -> String {
    match &st.program {
        Program::Running { .. } => st.program_name.clone(),
        _ => st
            .loaded_program
            .clone()
            .unwrap_or_else(|| "<unnamed>".into()),
    }
}

fn reply(st: &mut State, v: &ControllerVersion, c: Command, arg: &str, now_s: f64) -> String {
    use Command as C;
    st.power = st.power.at(now_s);
    let running = matches!(st.program, Program::Running { paused: false, .. });
    let paused = matches!(st.program, Program::Running { paused: true, .. });
    match c {
        C::Load => {
            // No .urp program exists on the virtual controller (it runs scripts only).
            if arg.is_empty() {
                "Error while loading program: no program given".into()
            } else {
                format!("File not found: {arg}")
            }
        }
        C::LoadInstallation => {
            if arg == "default.installation" || arg == "/programs/default.installation" {
                "Loading installation: /programs/default.installation".into()
            } else {
                format!("File not found: {arg}")
            }
        }
        // `play` starts the program loaded on the pendant; a script sent over a socket is
        // none (UR's ROS driver issues #380 and #130: such a script is sent again, not
        // played), and no .urp is ever loaded here.
        C::Play => "Failed to execute: play".into(),
        C::Stop => {
            if running || paused {
                super::stop_program(st, "stopped from the dashboard".into());
                "Stopped".into()
            } else {
                "Failed to execute: stop".into()
            }
        }
        C::Pause => {
            if running {
                super::pause_program(st, "paused from the dashboard");
                "Pausing program".into()
            } else {
                "Failed to execute: pause".into()
            }
        }
        C::Quit => "Disconnected".into(),
        C::Shutdown => {
            super::stop_program(st, "the controller shuts down (dashboard)".into());
            st.power = Power::Off;
            "Shutting down".into()
        }
        C::Running => format!("Program running: {}", running),
        C::RobotMode => format!("Robotmode: {}", st.power.robot_mode().name()),
        C::GetLoadedProgram => match &st.loaded_program {
            Some(p) => format!("Loaded program: {p}"),
            None => "No program loaded".into(),
        },
        C::Popup => {
            st.popup = Some(arg.to_owned());
            st.log.push(format!("popup: {arg}"));
            "showing popup".into()
        }
        C::ClosePopup => {
            st.popup = None;
            "closing popup".into()
        }
        C::AddToLog => {
            if arg.is_empty() {
                "No log text given".into()
            } else {
                st.log.push(format!("dashboard log: {arg}"));
                "Added log message".into()
            }
        }
        C::IsProgramSaved => format!("true {}", program_name(st)),
        C::ProgramState => {
            let state = if running {
                "PLAYING"
            } else if paused {
                "PAUSED"
            } else {
                "STOPPED"
            };
            format!("{state} {}", program_name(st))
        }
        C::PolyscopeVersion => format!(
            "URSoftware {}.{}.{}.{} ({})",
            v.major,
            v.minor,
            v.bugfix,
            v.build,
            super::BUILD_DATE_SHORT
        ),
        C::Version => format!("{}.{}.{}.{}", v.major, v.minor, v.bugfix, v.build),
        C::SetUserRole => format!("Setting user role: {arg}"),
        C::GetUserRole => "PROGRAMMER".into(),
        C::SetOperationalMode => match arg.to_ascii_lowercase().as_str() {
            "manual" | "automatic" => {
                st.operational_mode = Some(arg.to_ascii_uppercase());
                format!("Operational mode {} is set", arg.to_ascii_uppercase())
            }
            _ => format!("Failed setting operational mode: {arg} is not manual or automatic"),
        },
        C::GetOperationalMode => st.operational_mode.clone().unwrap_or_else(|| "NONE".into()),
        C::ClearOperationalMode => {
            st.operational_mode = None;
            "No longer controlling the operational mode. Current operational mode: 'AUTOMATIC'."
                .into()
        }
        C::PowerOn => {
            if st.safety.powers_off() {
                return "Failed to execute: power on (the safety system holds the power off: \
                        release the emergency stop or restart safety first)"
                    .into();
            }
            if st.power == Power::Off {
                st.power = Power::PoweringOn {
                    until_s: now_s + POWER_ON_S,
                };
            }
            "Powering on".into()
        }
        C::PowerOff => {
            super::stop_program(st, "powered off from the dashboard".into());
            st.cell.stop();
            st.power = Power::Off;
            "Powering off".into()
        }
        C::BrakeRelease => {
            match st.power {
                Power::Idle => {
                    st.power = Power::Releasing {
                        until_s: now_s + BRAKE_RELEASE_S,
                    }
                }
                Power::PoweringOn { until_s } => {
                    st.power = Power::Releasing {
                        until_s: until_s + BRAKE_RELEASE_S,
                    }
                }
                _ => {}
            }
            "Brake releasing".into()
        }
        C::SafetyMode => format!("Safetymode: {}", st.safety.name()),
        C::SafetyStatus => format!("Safetystatus: {}", st.safety.name()),
        C::UnlockProtectiveStop => {
            if st.safety != SafetyMode::ProtectiveStop {
                return "Protective stop releasing".into();
            }
            let age = st
                .protective_stop_at
                .map_or(f64::INFINITY, |t| t.elapsed().as_secs_f64());
            if age < UNLOCK_DELAY_S {
                crate::ur::dashboard::UNLOCK_TOO_EARLY.into()
            } else {
                super::clear_safety(st, SafetyMode::ProtectiveStop);
                "Protective stop releasing".into()
            }
        }
        C::CloseSafetyPopup => "closing safety popup".into(),
        C::RestartSafety => {
            // The safety system restarts: a violation or fault is cleared, the arm is off.
            super::stop_program(st, "safety restarted (dashboard)".into());
            let was = st.safety;
            super::clear_safety(st, was);
            st.power = Power::Off;
            "Restarting safety".into()
        }
        C::IsInRemoteControl => st.remote_control.to_string(),
        // URCL matches "(?:20).*": UR's serial numbers begin with the year.
        C::GetSerialNumber => "20215300001".into(),
        C::GetRobotModel => st.cell.model().family().into(),
        C::GenerateFlightReport => format!("Generating flight report: {arg}"),
        C::GenerateSupportFile => format!("Generating support file: {arg}"),
        C::SaveLog => "Log saved to disk".into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(major: u32, minor: u32) -> ControllerVersion {
        ControllerVersion {
            major,
            minor,
            bugfix: 0,
            build: 1,
        }
    }

    #[test]
    fn commands_exist_from_the_versions_of_urs_table() {
        let has = |line: &str, ver: ControllerVersion| parse(line, &ver).is_some();
        // The 15 commands issue 24 found missing, on 5.11.
        for line in [
            "programState",
            "running",
            "get loaded program",
            "isProgramSaved",
            "get serial number",
            "get operational mode",
            "version",
            "pause",
            "popup hello",
            "close popup",
            "addToLog hello",
            "load installation default.installation",
            "saveLog",
            "restart safety",
            "quit",
        ] {
            assert!(has(line, v(5, 11)), "{line}");
        }
        assert!(!has("safetystatus", v(5, 3)));
        assert!(has("safetystatus", v(5, 4)));
        assert!(!has("safetystatus", v(3, 15)));
        assert!(!has("is in remote control", v(5, 5)));
        assert!(!has("get robot model", v(3, 11)));
        assert!(has("get robot model", v(3, 12)));
        assert!(!has("restart safety", v(3, 6)));
        assert!(!has("version", v(3, 15)));
        assert!(!has("setUserRole programmer", v(5, 11)));
        assert!(has("setUserRole programmer", v(3, 15)));
        assert!(!has("saveLog", v(5, 7)));
        // Arguments keep their case; "load installation" is not "load".
        assert_eq!(
            parse("load installation x.installation", &v(5, 11)),
            Some((Command::LoadInstallation, "x.installation".into()))
        );
        assert_eq!(
            parse("load Prog.urp", &v(5, 11)),
            Some((Command::Load, "Prog.urp".into()))
        );
        assert_eq!(parse("loadx", &v(5, 11)), None);
    }
}
