//! UR's Dashboard Server (TCP port 29999): a line-based client, and the server's reply texts.
//!
//! The client sends one command line and reads one reply line; replies are parsed into types
//! and anything but the documented success reply becomes an error that quotes UR's text, so
//! the technician sees what the robot said. [`reply`] produces the same texts from a
//! [`DashboardState`], so a virtual controller answers exactly like a real one.
//!
//! Texts follow UR's "Dashboard Server e-Series, port 29999" manual and the reply patterns
//! in UR's Client Library (`crates/ur/src/dashboard_client_implementation_g5.cpp`).

use std::fmt;
use std::io::{self, Read, Write};
use std::net::{TcpStream, ToSocketAddrs};
use std::time::{Duration, Instant};

use thiserror::Error;

/// The TCP port of the Dashboard Server.
pub const DASHBOARD_PORT: u16 = 29999;

/// The line the server sends on connection.
pub const GREETING: &str = "Connected: Universal Robots Dashboard Server";

/// Reply to `unlock protective stop` within 5 s of the stop.
pub const UNLOCK_TOO_EARLY: &str = "Cannot unlock protective stop until 5s after occurrence. \
                                    Always inspect cause of protective stop before unlocking";

/// Seconds after a protective stop before it may be unlocked.
pub const PROTECTIVE_STOP_UNLOCK_DELAY_S: f64 = 5.0;

macro_rules! wire_enum {
    ($(#[$m:meta])* $name:ident { $($variant:ident => $text:literal),+ $(,)? }) => {
        $(#[$m])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum $name { $($variant),+ }

        impl $name {
            /// Every value, in the manual's order.
            pub const ALL: &'static [$name] = &[$($name::$variant),+];

            /// The name as the Dashboard Server spells it.
            pub fn name(self) -> &'static str {
                match self { $($name::$variant => $text),+ }
            }

            /// The value for a name as the Dashboard Server spells it.
            pub fn from_name(name: &str) -> Option<Self> {
                match name { $($text => Some($name::$variant),)+ _ => None }
            }
        }

        impl fmt::Display for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(self.name())
            }
        }
    };
}

wire_enum!(
    /// The robot mode (`robotmode` reply).
    RobotMode {
        NoController => "NO_CONTROLLER",
        Disconnected => "DISCONNECTED",
        ConfirmSafety => "CONFIRM_SAFETY",
        Booting => "BOOTING",
        PowerOff => "POWER_OFF",
        PowerOn => "POWER_ON",
        Idle => "IDLE",
        Backdrive => "BACKDRIVE",
        Running => "RUNNING",
    }
);

wire_enum!(
    /// The safety status (`safetystatus` reply; `safetymode` on older software uses the
    /// first nine).
    SafetyStatus {
        Normal => "NORMAL",
        Reduced => "REDUCED",
        ProtectiveStop => "PROTECTIVE_STOP",
        Recovery => "RECOVERY",
        SafeguardStop => "SAFEGUARD_STOP",
        SystemEmergencyStop => "SYSTEM_EMERGENCY_STOP",
        RobotEmergencyStop => "ROBOT_EMERGENCY_STOP",
        Violation => "VIOLATION",
        Fault => "FAULT",
        AutomaticModeSafeguardStop => "AUTOMATIC_MODE_SAFEGUARD_STOP",
        SystemThreePositionEnablingStop => "SYSTEM_THREE_POSITION_ENABLING_STOP",
    }
);

/// A Dashboard Server command tcfcal uses.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Command {
    RobotMode,
    /// e-Series 5.4 and later.
    SafetyStatus,
    /// CB3 and older e-Series software.
    SafetyMode,
    PowerOn,
    PowerOff,
    BrakeRelease,
    Play,
    Stop,
    /// Load a program, e.g. `tcfcal.urp` (a path relative to the programs folder).
    Load(String),
    UnlockProtectiveStop,
    CloseSafetyPopup,
    PolyscopeVersion,
    GetRobotModel,
    /// CB3 3.12 and e-Series 5.6 and later.
    GetSerialNumber,
    IsInRemoteControl,
}

impl Command {
    /// The command line, without the newline.
    pub fn text(&self) -> String {
        match self {
            Command::RobotMode => "robotmode".into(),
            Command::SafetyStatus => "safetystatus".into(),
            Command::SafetyMode => "safetymode".into(),
            Command::PowerOn => "power on".into(),
            Command::PowerOff => "power off".into(),
            Command::BrakeRelease => "brake release".into(),
            Command::Play => "play".into(),
            Command::Stop => "stop".into(),
            Command::Load(program) => format!("load {program}"),
            Command::UnlockProtectiveStop => "unlock protective stop".into(),
            Command::CloseSafetyPopup => "close safety popup".into(),
            Command::PolyscopeVersion => "PolyscopeVersion".into(),
            Command::GetRobotModel => "get robot model".into(),
            Command::GetSerialNumber => "get serial number".into(),
            Command::IsInRemoteControl => "is in remote control".into(),
        }
    }

    /// Every command that takes no argument, in the order of [`Command::slot`].
    pub const WITHOUT_ARGUMENT: [Command; 14] = [
        Command::RobotMode,
        Command::SafetyStatus,
        Command::SafetyMode,
        Command::PowerOn,
        Command::PowerOff,
        Command::BrakeRelease,
        Command::Play,
        Command::Stop,
        Command::UnlockProtectiveStop,
        Command::CloseSafetyPopup,
        Command::PolyscopeVersion,
        Command::GetRobotModel,
        Command::IsInRemoteControl,
        Command::GetSerialNumber,
    ];

    /// Where the command stands in [`Command::WITHOUT_ARGUMENT`] (`None`: it takes one). The
    /// match names every command, so a new one does not compile until it is placed here and
    /// in the list (a unit test checks the two agree), and [`Command::parse`] knows it.
    pub const fn slot(&self) -> Option<usize> {
        match self {
            Command::RobotMode => Some(0),
            Command::SafetyStatus => Some(1),
            Command::SafetyMode => Some(2),
            Command::PowerOn => Some(3),
            Command::PowerOff => Some(4),
            Command::BrakeRelease => Some(5),
            Command::Play => Some(6),
            Command::Stop => Some(7),
            Command::UnlockProtectiveStop => Some(8),
            Command::CloseSafetyPopup => Some(9),
            Command::PolyscopeVersion => Some(10),
            Command::GetRobotModel => Some(11),
            Command::IsInRemoteControl => Some(12),
            Command::GetSerialNumber => Some(13),
            Command::Load(_) => None,
        }
    }

    /// The command in a received line (server side). Commands are case-insensitive; the
    /// program name of `load` keeps its case.
    pub fn parse(line: &str) -> Option<Command> {
        let line = line.trim();
        let lower = line.to_ascii_lowercase();
        if let Some(command) = Command::WITHOUT_ARGUMENT
            .iter()
            .find(|c| c.text().to_ascii_lowercase() == lower)
        {
            return Some(command.clone());
        }
        let program = lower
            .strip_prefix("load ")
            .and_then(|_| line.get("load ".len()..))
            .map(str::trim)
            .filter(|p| !p.is_empty() && !lower.starts_with("load installation"))?;
        Some(Command::Load(program.to_owned()))
    }

    /// Reads UR's reply to this command; `None` if it is not the success reply.
    pub fn parse_reply(&self, reply: &str) -> Option<Reply> {
        let reply = reply.trim_end();
        let ack = |expected: &str| (reply == expected).then_some(Reply::Ack);
        match self {
            Command::RobotMode => reply
                .strip_prefix("Robotmode: ")
                .and_then(RobotMode::from_name)
                .map(Reply::RobotMode),
            Command::SafetyStatus => reply
                .strip_prefix("Safetystatus: ")
                .and_then(SafetyStatus::from_name)
                .map(Reply::Safety),
            Command::SafetyMode => reply
                .strip_prefix("Safetymode: ")
                .and_then(SafetyStatus::from_name)
                .map(Reply::Safety),
            Command::PowerOn => ack("Powering on"),
            Command::PowerOff => ack("Powering off"),
            Command::BrakeRelease => ack("Brake releasing"),
            Command::Play => ack("Starting program"),
            Command::Stop => ack("Stopped"),
            // Real controllers answer with the full path, newer ones with the installation
            // too (`Loading program: /programs/x.urp, /programs/default.installation`); UR's
            // Client Library matches `(?:Loading program: ).*(?:<name>).*`.
            Command::Load(program) => (reply.starts_with("Loading program: ")
                && reply["Loading program: ".len()..].contains(program.as_str()))
            .then_some(Reply::Ack),
            Command::UnlockProtectiveStop => ack("Protective stop releasing"),
            Command::CloseSafetyPopup => ack("closing safety popup"),
            Command::PolyscopeVersion => PolyscopeVersion::parse(reply).map(Reply::Version),
            Command::GetRobotModel => (reply.starts_with("UR") && !reply.contains(' '))
                .then(|| Reply::RobotModel(reply.to_owned())),
            // URCL's pattern `(?:20).*`: UR's serial numbers begin with the year.
            Command::GetSerialNumber => (reply.starts_with("20")
                && reply.chars().all(|c| c.is_ascii_alphanumeric()))
            .then(|| Reply::SerialNumber(reply.to_owned())),
            Command::IsInRemoteControl => match reply {
                "true" => Some(Reply::RemoteControl(true)),
                "false" => Some(Reply::RemoteControl(false)),
                _ => None,
            },
        }
    }
}

impl Command {
    /// Whether the Dashboard Server of PolyScope `software` knows this command. From UR's
    /// Client Library's command table (`dashboard_client_implementation_g5.cpp`):
    /// `safetystatus` from 5.4, `is in remote control` from 5.6, `get robot model` and `get
    /// serial number` from 3.12 and 5.6; SDU's ur_rtde (`dashboard_client.cpp`) gates `is in remote control` on 5.6 as
    /// well. The others exist on every CB3 3.x and e-Series 5.x.
    pub fn available_in(&self, software: &PolyscopeVersion) -> bool {
        let at_least = |major: u32, minor: u32| {
            software.major > major || (software.major == major && software.minor >= minor)
        };
        match self {
            Command::SafetyStatus => software.is_e_series() && at_least(5, 4),
            Command::IsInRemoteControl => software.is_e_series() && at_least(5, 6),
            Command::GetRobotModel | Command::GetSerialNumber => {
                if software.is_e_series() {
                    at_least(5, 6)
                } else {
                    at_least(3, 12)
                }
            }
            Command::RobotMode
            | Command::SafetyMode
            | Command::PowerOn
            | Command::PowerOff
            | Command::BrakeRelease
            | Command::Play
            | Command::Stop
            | Command::Load(_)
            | Command::UnlockProtectiveStop
            | Command::CloseSafetyPopup
            | Command::PolyscopeVersion => true,
        }
    }
}

impl fmt::Display for Command {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.text())
    }
}

/// A parsed success reply.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Reply {
    /// The command was accepted (`Powering on`, `Starting program`, ...).
    Ack,
    RobotMode(RobotMode),
    Safety(SafetyStatus),
    Version(PolyscopeVersion),
    RobotModel(String),
    SerialNumber(String),
    RemoteControl(bool),
}

/// The `PolyscopeVersion` reply, e.g. `URSoftware 5.11.1.108318 (Mar 22 2022)`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PolyscopeVersion {
    pub major: u32,
    pub minor: u32,
    pub bugfix: u32,
    pub build: Option<u32>,
    /// The reply as UR sent it.
    pub text: String,
}

impl PolyscopeVersion {
    /// Parses a `PolyscopeVersion` reply.
    pub fn parse(reply: &str) -> Option<PolyscopeVersion> {
        let number = reply.strip_prefix("URSoftware ")?.split(' ').next()?;
        let mut parts = number.split('.').map(|p| p.parse::<u32>().ok());
        let major = parts.next()??;
        let minor = parts.next()??;
        let bugfix = parts.next()??;
        let build = match parts.next() {
            Some(b) => Some(b?),
            None => None,
        };
        Some(PolyscopeVersion {
            major,
            minor,
            bugfix,
            build,
            text: reply.to_owned(),
        })
    }

    /// Whether this is e-Series (or later) software rather than CB3.
    pub fn is_e_series(&self) -> bool {
        self.major >= 5
    }
}

/// Why a dashboard exchange failed.
#[derive(Debug, Error)]
pub enum DashboardError {
    #[error("cannot connect to the dashboard server at {addr}: {source}")]
    Connect { addr: String, source: io::Error },
    #[error("dashboard connection error: {0}")]
    Io(#[from] io::Error),
    #[error("the dashboard server closed the connection")]
    Closed,
    #[error("no reply from the dashboard server to `{command}` within {timeout:?}")]
    Timeout { command: String, timeout: Duration },
    #[error("not a UR dashboard server: it greeted with {0:?}")]
    Greeting(String),
    #[error("the robot refused `{command}`: \"{reply}\"")]
    Refused { command: String, reply: String },
    #[error("unexpected reply to `{command}`: \"{reply}\"")]
    Unexpected { command: String, reply: String },
}

/// Reply beginnings UR uses for a refused command (as opposed to a reply this client
/// simply does not understand).
const REFUSALS: &[&str] = &[
    "Failed to execute",
    "File not found",
    "Error while loading program",
    "Cannot unlock protective stop",
    "could not understand",
];

/// A connection to a Dashboard Server.
#[derive(Debug)]
pub struct DashboardClient {
    stream: TcpStream,
    buf: Vec<u8>,
    timeout: Duration,
}

impl DashboardClient {
    /// Connects and reads the greeting. `timeout` bounds the connection and every reply.
    pub fn connect(addr: impl ToSocketAddrs, timeout: Duration) -> Result<Self, DashboardError> {
        let stream =
            super::connect::connect_tcp(addr, timeout).map_err(|f| DashboardError::Connect {
                addr: f.addr,
                source: f.source,
            })?;
        stream.set_write_timeout(Some(timeout))?;
        let mut client = DashboardClient {
            stream,
            buf: Vec::new(),
            timeout,
        };
        let greeting = client.read_line("(greeting)")?;
        if greeting != GREETING {
            return Err(DashboardError::Greeting(greeting));
        }
        Ok(client)
    }

    /// Sends one line and returns the reply line, without its line end.
    pub fn send_raw(&mut self, line: &str) -> Result<String, DashboardError> {
        let mut out = line.trim_end().as_bytes().to_vec();
        out.push(b'\n');
        self.stream.write_all(&out).map_err(|e| match e.kind() {
            io::ErrorKind::BrokenPipe
            | io::ErrorKind::ConnectionReset
            | io::ErrorKind::ConnectionAborted => DashboardError::Closed,
            _ => DashboardError::Io(e),
        })?;
        self.read_line(line)
    }

    /// Sends a command and parses the reply; any other reply is an error quoting UR.
    pub fn command(&mut self, command: &Command) -> Result<Reply, DashboardError> {
        let text = command.text();
        let reply = self.send_raw(&text)?;
        command.parse_reply(&reply).ok_or_else(|| {
            if REFUSALS.iter().any(|r| reply.starts_with(r)) {
                DashboardError::Refused {
                    command: text,
                    reply,
                }
            } else {
                DashboardError::Unexpected {
                    command: text,
                    reply,
                }
            }
        })
    }

    pub fn robot_mode(&mut self) -> Result<RobotMode, DashboardError> {
        match self.command(&Command::RobotMode)? {
            Reply::RobotMode(m) => Ok(m),
            other => Err(self.mismatch(&Command::RobotMode, other)),
        }
    }

    /// The safety status (e-Series 5.4 and later).
    pub fn safety_status(&mut self) -> Result<SafetyStatus, DashboardError> {
        self.safety(&Command::SafetyStatus)
    }

    /// The safety mode (CB3 and older e-Series software).
    pub fn safety_mode(&mut self) -> Result<SafetyStatus, DashboardError> {
        self.safety(&Command::SafetyMode)
    }

    pub fn power_on(&mut self) -> Result<(), DashboardError> {
        self.ack(&Command::PowerOn)
    }

    pub fn power_off(&mut self) -> Result<(), DashboardError> {
        self.ack(&Command::PowerOff)
    }

    pub fn brake_release(&mut self) -> Result<(), DashboardError> {
        self.ack(&Command::BrakeRelease)
    }

    pub fn play(&mut self) -> Result<(), DashboardError> {
        self.ack(&Command::Play)
    }

    pub fn stop(&mut self) -> Result<(), DashboardError> {
        self.ack(&Command::Stop)
    }

    pub fn load(&mut self, program: &str) -> Result<(), DashboardError> {
        self.ack(&Command::Load(program.to_owned()))
    }

    pub fn unlock_protective_stop(&mut self) -> Result<(), DashboardError> {
        self.ack(&Command::UnlockProtectiveStop)
    }

    pub fn close_safety_popup(&mut self) -> Result<(), DashboardError> {
        self.ack(&Command::CloseSafetyPopup)
    }

    pub fn polyscope_version(&mut self) -> Result<PolyscopeVersion, DashboardError> {
        match self.command(&Command::PolyscopeVersion)? {
            Reply::Version(v) => Ok(v),
            other => Err(self.mismatch(&Command::PolyscopeVersion, other)),
        }
    }

    /// The robot model, e.g. `UR5`.
    pub fn robot_model(&mut self) -> Result<String, DashboardError> {
        match self.command(&Command::GetRobotModel)? {
            Reply::RobotModel(m) => Ok(m),
            other => Err(self.mismatch(&Command::GetRobotModel, other)),
        }
    }

    /// The robot's serial number, e.g. `20185500020` (CB3 3.12 and e-Series 5.6 and later).
    pub fn serial_number(&mut self) -> Result<String, DashboardError> {
        match self.command(&Command::GetSerialNumber)? {
            Reply::SerialNumber(s) => Ok(s),
            other => Err(self.mismatch(&Command::GetSerialNumber, other)),
        }
    }

    /// Whether the pendant has handed control to remote clients (e-Series 5.6 and later).
    pub fn is_in_remote_control(&mut self) -> Result<bool, DashboardError> {
        match self.command(&Command::IsInRemoteControl)? {
            Reply::RemoteControl(r) => Ok(r),
            other => Err(self.mismatch(&Command::IsInRemoteControl, other)),
        }
    }

    /// The safety status by the query PolyScope `software` has: `safetystatus` from 5.4,
    /// `safetymode` before.
    pub fn safety_for(
        &mut self,
        software: &PolyscopeVersion,
    ) -> Result<SafetyStatus, DashboardError> {
        if Command::SafetyStatus.available_in(software) {
            self.safety_status()
        } else {
            self.safety_mode()
        }
    }

    fn safety(&mut self, command: &Command) -> Result<SafetyStatus, DashboardError> {
        match self.command(command)? {
            Reply::Safety(s) => Ok(s),
            other => Err(self.mismatch(command, other)),
        }
    }

    fn ack(&mut self, command: &Command) -> Result<(), DashboardError> {
        match self.command(command)? {
            Reply::Ack => Ok(()),
            other => Err(self.mismatch(command, other)),
        }
    }

    // `parse_reply` gives each command only its own reply kind, so this is not reached; it is
    // an error rather than a panic all the same.
    fn mismatch(&self, command: &Command, reply: Reply) -> DashboardError {
        DashboardError::Unexpected {
            command: command.text(),
            reply: format!("{reply:?}"),
        }
    }

    fn read_line(&mut self, command: &str) -> Result<String, DashboardError> {
        let deadline = Instant::now() + self.timeout;
        let mut chunk = [0u8; 512];
        loop {
            if let Some(end) = self.buf.iter().position(|b| *b == b'\n') {
                let line: Vec<u8> = self.buf.drain(..=end).collect();
                return Ok(String::from_utf8_lossy(&line).trim_end().to_owned());
            }
            let now = Instant::now();
            if now >= deadline {
                return Err(DashboardError::Timeout {
                    command: command.to_owned(),
                    timeout: self.timeout,
                });
            }
            self.stream
                .set_read_timeout(Some((deadline - now).max(Duration::from_millis(1))))?;
            match self.stream.read(&mut chunk) {
                Ok(0) => return Err(DashboardError::Closed),
                Ok(n) => self.buf.extend_from_slice(&chunk[..n]),
                Err(e)
                    if matches!(
                        e.kind(),
                        io::ErrorKind::WouldBlock
                            | io::ErrorKind::TimedOut
                            | io::ErrorKind::Interrupted
                    ) => {}
                Err(e)
                    if matches!(
                        e.kind(),
                        io::ErrorKind::ConnectionReset | io::ErrorKind::ConnectionAborted
                    ) =>
                {
                    return Err(DashboardError::Closed);
                }
                Err(e) => return Err(e.into()),
            }
        }
    }
}

/// What a Dashboard Server's replies depend on (server side, for a virtual controller).
#[derive(Debug, Clone, PartialEq)]
pub struct DashboardState {
    pub robot_mode: RobotMode,
    pub safety_status: SafetyStatus,
    /// The version part of the `PolyscopeVersion` reply, e.g. `5.11.1.108318 (Mar 22 2022)`.
    pub polyscope_version: String,
    /// e.g. `UR5`.
    pub robot_model: String,
    /// e.g. `20215300001`.
    pub serial_number: String,
    pub remote_control: bool,
    /// Programs `load` can find.
    pub programs: Vec<String>,
    pub loaded_program: Option<String>,
    pub program_running: bool,
    /// Seconds since the current protective stop began.
    pub protective_stop_age_s: f64,
}

impl Default for DashboardState {
    fn default() -> Self {
        DashboardState {
            robot_mode: RobotMode::PowerOff,
            safety_status: SafetyStatus::Normal,
            polyscope_version: "5.11.1.108318 (Mar 22 2022)".into(),
            robot_model: "UR5".into(),
            serial_number: "20215300001".into(),
            remote_control: true,
            programs: Vec::new(),
            loaded_program: None,
            program_running: false,
            protective_stop_age_s: 0.0,
        }
    }
}

/// UR's reply text to `command` in `state` (without the newline). Does not change the state:
/// the virtual controller applies the command's effect itself.
pub fn reply(command: &Command, state: &DashboardState) -> String {
    match command {
        Command::RobotMode => format!("Robotmode: {}", state.robot_mode),
        Command::SafetyStatus => format!("Safetystatus: {}", state.safety_status),
        Command::SafetyMode => format!("Safetymode: {}", state.safety_status),
        Command::PowerOn => "Powering on".into(),
        Command::PowerOff => "Powering off".into(),
        Command::BrakeRelease => "Brake releasing".into(),
        Command::Play => {
            let safe = matches!(
                state.safety_status,
                SafetyStatus::Normal | SafetyStatus::Reduced
            );
            if state.loaded_program.is_some() && state.robot_mode == RobotMode::Running && safe {
                "Starting program".into()
            } else {
                "Failed to execute: play".into()
            }
        }
        Command::Stop => {
            if state.program_running {
                "Stopped".into()
            } else {
                "Failed to execute: stop".into()
            }
        }
        Command::Load(program) => {
            if state.programs.iter().any(|p| p == program) {
                format!("Loading program: /programs/{program}, /programs/default.installation")
            } else {
                format!("File not found: {program}")
            }
        }
        Command::UnlockProtectiveStop => {
            if state.safety_status == SafetyStatus::ProtectiveStop
                && state.protective_stop_age_s < PROTECTIVE_STOP_UNLOCK_DELAY_S
            {
                UNLOCK_TOO_EARLY.into()
            } else {
                "Protective stop releasing".into()
            }
        }
        Command::CloseSafetyPopup => "closing safety popup".into(),
        Command::PolyscopeVersion => format!("URSoftware {}", state.polyscope_version),
        Command::GetRobotModel => state.robot_model.clone(),
        Command::GetSerialNumber => state.serial_number.clone(),
        Command::IsInRemoteControl => state.remote_control.to_string(),
    }
}

/// UR's reply to a received line: [`reply`] for the commands the state's PolyScope version
/// knows ([`Command::available_in`]), UR's "could not understand" otherwise.
pub fn reply_to_line(line: &str, state: &DashboardState) -> String {
    let software = PolyscopeVersion::parse(&format!("URSoftware {}", state.polyscope_version));
    match Command::parse(line) {
        Some(command) if software.as_ref().is_none_or(|v| command.available_in(v)) => {
            reply(&command, state)
        }
        _ => format!("could not understand: '{}'", line.trim()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_command_without_argument_stands_in_its_slot_and_parses_back() {
        for (i, command) in Command::WITHOUT_ARGUMENT.iter().enumerate() {
            assert_eq!(command.slot(), Some(i), "{command}");
            assert_eq!(Command::parse(&command.text()), Some(command.clone()));
            assert_eq!(
                Command::parse(&command.text().to_ascii_uppercase()),
                Some(command.clone())
            );
        }
        let load = Command::Load("tcfcal.urp".into());
        assert_eq!(load.slot(), None);
        assert_eq!(Command::parse("load tcfcal.urp"), Some(load));
    }
}
