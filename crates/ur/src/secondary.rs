//! The robot messages of UR's primary client interface (port 30001; the secondary one, 30002,
//! carries "only robot state and the Version messages": UR's primary/secondary guide), decoded
//! so a refused or failed script tells the technician why, and encoded for a virtual
//! controller. Both interfaces frame their packages alike, so one decoder reads either.
//!
//! Layouts as UR's Client Library parses them (`src/primary/robot_message/*.cpp`,
//! `include/ur_client_library/primary/robot_message.h`): a package is `int32 size` (the whole
//! package), `u8 type`; a robot message (type 20) goes on with `u64 timestamp`, `i8 source`,
//! `u8 robot message type`, then
//! - 0 text: the text;
//! - 6 error code: `i32 code, i32 argument, i32 report level, u8 data type, u32 data`, text;
//! - 7 key: `i32 code, i32 argument, u8 title size`, title, text;
//! - 10 runtime exception: `i32 line, i32 column`, text.
//!
//! Two packages say which controller a connection belongs to ([`Announcement`]): the version
//! message (robot message type 3, sent first on every connection: `i8 project name size`,
//! the name, `u8 major`, `u8 minor`, `i32 svn revision` (the bugfix), `i32 build`, the build
//! date; UR's Client Library `robot_message/version_message.cpp`) and, in the robot state
//! (package type 16), the configuration data (sub-package 6) whose `i32 robot type` follows
//! the joint limits (12 doubles), the joint speed and acceleration limits (12), five default
//! speeds and the equivalent radius (5), the DH parameters (24) and two `i32`s (masterboard
//! version, controller box type): `robot_state/configuration_data.cpp`; the type's numbers
//! are URCL's `RobotType` (`ur/datatypes.h`: UR5 1, UR10 2, UR3 3, UR16 4, UR18 5,
//! UR8 Long 6, UR20 7, UR30 8, UR15 9).
//!
//! Other packages (the rest of the robot state, other message types) are skipped.

use std::fmt;

/// Package type of a robot message.
pub const ROBOT_MESSAGE: u8 = 20;

/// A package larger than this is not believed: the stream is not UR's (or lost its frame).
pub const MAX_PACKAGE: usize = 1 << 20;

/// Source byte of messages from the robot interface (MESSAGE_SOURCE_ROBOTINTERFACE, -2 as
/// i8): texts and key messages.
const SOURCE_ROBOT_INTERFACE: u8 = 0xfe;

/// Source byte of runtime exceptions, which the RT machine that runs the program raises
/// (MESSAGE_SOURCE_RTMACHINE, -3 as i8; UR's message source table, as client libraries of the
/// primary interface copy it).
const SOURCE_RT_MACHINE: u8 = 0xfd;

/// A robot message from the controller.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RobotMessage {
    Text(String),
    ErrorCode {
        code: i32,
        argument: i32,
        report_level: i32,
        text: String,
    },
    Key {
        code: i32,
        argument: i32,
        title: String,
        text: String,
    },
    RuntimeException {
        line: i32,
        column: i32,
        text: String,
    },
}

impl RobotMessage {
    /// Whether the message reports that the program cannot run or has stopped on an error
    /// (a runtime exception, or an error code of level error or fault).
    pub fn is_error(&self) -> bool {
        match self {
            RobotMessage::RuntimeException { .. } => true,
            // UR's report levels: 0 debug, 1 info, 2 warning, 3 violation, 4 fault, ...
            RobotMessage::ErrorCode { report_level, .. } => *report_level >= 3,
            _ => false,
        }
    }

    /// The package the controller sends for this message (for a virtual controller).
    pub fn encode(&self) -> Vec<u8> {
        let mut body = vec![ROBOT_MESSAGE];
        body.extend_from_slice(&0u64.to_be_bytes());
        body.push(match self {
            RobotMessage::RuntimeException { .. } => SOURCE_RT_MACHINE,
            _ => SOURCE_ROBOT_INTERFACE,
        });
        match self {
            RobotMessage::Text(text) => {
                body.push(0);
                body.extend_from_slice(text.as_bytes());
            }
            RobotMessage::ErrorCode {
                code,
                argument,
                report_level,
                text,
            } => {
                body.push(6);
                body.extend_from_slice(&code.to_be_bytes());
                body.extend_from_slice(&argument.to_be_bytes());
                body.extend_from_slice(&report_level.to_be_bytes());
                body.push(0); // data type: none
                body.extend_from_slice(&0u32.to_be_bytes());
                body.extend_from_slice(text.as_bytes());
            }
            RobotMessage::Key {
                code,
                argument,
                title,
                text,
            } => {
                body.push(7);
                body.extend_from_slice(&code.to_be_bytes());
                body.extend_from_slice(&argument.to_be_bytes());
                let title = &title.as_bytes()[..title.len().min(255)];
                body.push(title.len() as u8);
                body.extend_from_slice(title);
                body.extend_from_slice(text.as_bytes());
            }
            RobotMessage::RuntimeException { line, column, text } => {
                body.push(10);
                body.extend_from_slice(&line.to_be_bytes());
                body.extend_from_slice(&column.to_be_bytes());
                body.extend_from_slice(text.as_bytes());
            }
        }
        let size = u32::try_from(body.len() + 4).unwrap_or(u32::MAX);
        let mut out = size.to_be_bytes().to_vec();
        out.extend_from_slice(&body);
        out
    }
}

impl fmt::Display for RobotMessage {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RobotMessage::Text(t) => f.write_str(t),
            // UR's own notation for error codes (C<code>A<argument>).
            RobotMessage::ErrorCode {
                code,
                argument,
                text,
                ..
            } => write!(f, "C{code}A{argument}: {text}"),
            RobotMessage::Key { title, text, .. } => write!(f, "{title}: {text}"),
            RobotMessage::RuntimeException { line, column, text } => {
                write!(f, "script error in line {line}, column {column}: {text}")
            }
        }
    }
}

fn i32_at(b: &[u8], at: usize) -> Option<i32> {
    Some(i32::from_be_bytes(b.get(at..at + 4)?.try_into().ok()?))
}

fn text_from(b: &[u8], at: usize) -> Option<String> {
    Some(String::from_utf8_lossy(b.get(at..)?).into_owned())
}

/// The robot message in one whole package, if it is one tcfcal reads.
fn decode_package(p: &[u8]) -> Option<RobotMessage> {
    if p.get(4) != Some(&ROBOT_MESSAGE) {
        return None;
    }
    // size 4, type 1, timestamp 8, source 1, robot message type 1.
    let body = 15;
    match *p.get(14)? {
        0 => Some(RobotMessage::Text(text_from(p, body)?)),
        6 => Some(RobotMessage::ErrorCode {
            code: i32_at(p, body)?,
            argument: i32_at(p, body + 4)?,
            report_level: i32_at(p, body + 8)?,
            text: text_from(p, body + 17)?,
        }),
        7 => {
            let title_len = usize::from(*p.get(body + 8)?);
            let title = p.get(body + 9..body + 9 + title_len)?;
            Some(RobotMessage::Key {
                code: i32_at(p, body)?,
                argument: i32_at(p, body + 4)?,
                title: String::from_utf8_lossy(title).into_owned(),
                text: text_from(p, body + 9 + title_len)?,
            })
        }
        10 => Some(RobotMessage::RuntimeException {
            line: i32_at(p, body)?,
            column: i32_at(p, body + 4)?,
            text: text_from(p, body + 8)?,
        }),
        _ => None,
    }
}

/// Robot message type of the version message.
const VERSION_MESSAGE: u8 = 3;
/// Package type of the robot state.
const ROBOT_STATE: u8 = 16;
/// Sub-package type of the configuration data in the robot state.
const CONFIGURATION_DATA: u8 = 6;
/// Where the robot type is in the configuration data's body: 53 doubles and two `i32`s.
const ROBOT_TYPE_AT: usize = 53 * 8 + 2 * 4;

/// What a connection says of the controller behind it.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Announcement {
    /// The version message: the controller software's version.
    Version {
        major: u8,
        minor: u8,
        bugfix: i32,
        build: i32,
    },
    /// A robot state, with the robot type its configuration data gives, as URCL names it
    /// (`UR10`; `None`: it carries no configuration data, or a type URCL does not know).
    RobotState { model: Option<String> },
}

/// URCL's name of a robot type number (`ur/datatypes.h`, `robotTypeString`).
fn robot_type_name(number: i32) -> Option<&'static str> {
    Some(match number {
        1 => "UR5",
        2 => "UR10",
        3 => "UR3",
        4 => "UR16",
        5 => "UR18",
        6 => "UR8 Long",
        7 => "UR20",
        8 => "UR30",
        9 => "UR15",
        _ => return None,
    })
}

/// The robot type in a robot-state package's configuration data.
fn robot_type_in_state(p: &[u8]) -> Option<&'static str> {
    // Sub-packages: `int32 size` (all of it), `u8 type`, the body.
    let mut at = 5;
    while at + 5 <= p.len() {
        let size = usize::try_from(i32_at(p, at)?).ok()?;
        if size < 5 || at + size > p.len() {
            return None;
        }
        if p[at + 4] == CONFIGURATION_DATA {
            // Within this sub-package, or it is not the layout read here.
            if 5 + ROBOT_TYPE_AT + 4 > size {
                return None;
            }
            return robot_type_name(i32_at(p, at + 5 + ROBOT_TYPE_AT)?);
        }
        at += size;
    }
    None
}

/// The version message or a robot state in one whole package, if it is either.
fn decode_announcement(p: &[u8]) -> Option<Announcement> {
    match *p.get(4)? {
        ROBOT_MESSAGE if p.get(14) == Some(&VERSION_MESSAGE) => {
            let name_len = usize::from(*p.get(15)?);
            let at = 16 + name_len;
            Some(Announcement::Version {
                major: *p.get(at)?,
                minor: *p.get(at + 1)?,
                bugfix: i32_at(p, at + 2)?,
                build: i32_at(p, at + 6)?,
            })
        }
        ROBOT_STATE => Some(Announcement::RobotState {
            model: robot_type_in_state(p).map(String::from),
        }),
        _ => None,
    }
}

/// Takes the whole packages off the front of `buf` and returns the robot messages among them;
/// an incomplete package stays for the next call. A size that cannot be right empties the
/// buffer (so it stays bounded whatever arrives).
pub fn take_messages(buf: &mut Vec<u8>) -> Vec<RobotMessage> {
    take_packages(buf).0
}

/// [`take_messages`], with what the packages announce of the controller besides.
fn take_packages(buf: &mut Vec<u8>) -> (Vec<RobotMessage>, Vec<Announcement>) {
    let mut out = Vec::new();
    let mut announced = Vec::new();
    let mut at = 0;
    while buf.len() - at >= 5 {
        let size = u32::from_be_bytes([buf[at], buf[at + 1], buf[at + 2], buf[at + 3]]) as usize;
        if !(5..=MAX_PACKAGE).contains(&size) {
            buf.clear();
            return (out, announced);
        }
        if buf.len() - at < size {
            break;
        }
        let package = &buf[at..at + size];
        out.extend(decode_package(package));
        announced.extend(decode_announcement(package));
        at += size;
    }
    buf.drain(..at);
    (out, announced)
}

/// The robot messages in `bytes` (whole packages only), as text.
pub fn robot_message_texts(bytes: &[u8]) -> Vec<String> {
    let mut buf = bytes.to_vec();
    take_messages(&mut buf)
        .iter()
        .map(ToString::to_string)
        .collect()
}

/// A connection to the primary (or secondary) interface, read without blocking for the robot
/// messages it streams (a real controller also streams its robot state there at 10 Hz:
/// skipped; the secondary has no messages, only the state).
#[derive(Debug)]
pub struct MessageReader {
    stream: std::net::TcpStream,
    buf: Vec<u8>,
    closed: bool,
    /// Whether a whole package has arrived.
    heard: bool,
    /// Messages read by [`MessageReader::wait_until_heard`], for the next `poll`.
    pending: Vec<RobotMessage>,
    /// The version the connection's version message gave, once it arrived.
    version: Option<(u8, u8, i32, i32)>,
    /// The robot type its robot state gave, once one with configuration data arrived.
    robot_model: Option<String>,
    /// Whether a robot state without configuration data arrived (so none will tell the model).
    state_without_model: bool,
}

impl MessageReader {
    /// Reads `stream` from now on; it is made non-blocking.
    pub fn new(stream: std::net::TcpStream) -> Self {
        let _ = stream.set_nonblocking(true);
        MessageReader {
            stream,
            buf: Vec::new(),
            closed: false,
            heard: false,
            pending: Vec::new(),
            version: None,
            robot_model: None,
            state_without_model: false,
        }
    }

    /// The controller software version the connection's version message gave: major, minor,
    /// bugfix, build (read so far; see [`MessageReader::wait_for_identity`]).
    pub fn version(&self) -> Option<(u8, u8, i32, i32)> {
        self.version
    }

    /// The robot type the connection's robot state gave (`UR10`), if it carries configuration
    /// data.
    pub fn robot_model(&self) -> Option<&str> {
        self.robot_model.as_deref()
    }

    /// Waits until the version message and a robot state have arrived (or the connection
    /// closed, or `deadline`): what the connection can say of its controller.
    pub fn wait_for_identity(&mut self, deadline: std::time::Instant) {
        loop {
            let more = self.read_more();
            self.pending.extend(more);
            let model_known = self.robot_model.is_some() || self.state_without_model;
            if (self.version.is_some() && model_known)
                || self.closed
                || std::time::Instant::now() >= deadline
            {
                return;
            }
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
    }

    /// The messages that arrived since the last call (at most 256 KiB read per call).
    pub fn poll(&mut self) -> Vec<RobotMessage> {
        let mut out = std::mem::take(&mut self.pending);
        out.extend(self.read_more());
        out
    }

    /// Waits until the first whole package has arrived (a controller sends its version
    /// message on connect, once it has taken the connection in: a robot message from then
    /// on reaches it), or until `deadline`; whether it did.
    pub fn wait_until_heard(&mut self, deadline: std::time::Instant) -> bool {
        loop {
            let more = self.read_more();
            self.pending.extend(more);
            if self.heard || self.closed || std::time::Instant::now() >= deadline {
                return self.heard;
            }
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
    }

    fn read_more(&mut self) -> Vec<RobotMessage> {
        use std::io::Read;
        let mut chunk = [0u8; 16384];
        let mut read = 0;
        while !self.closed && read < 256 * 1024 {
            match self.stream.read(&mut chunk) {
                Ok(0) => self.closed = true,
                Ok(n) => {
                    self.buf.extend_from_slice(&chunk[..n]);
                    read += n;
                }
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => break,
                Err(_) => self.closed = true,
            }
        }
        let before = self.buf.len();
        let (messages, announced) = take_packages(&mut self.buf);
        // Whole packages were taken off (or a stream that is not UR's was dropped).
        self.heard |= self.buf.len() < before;
        for a in announced {
            match a {
                Announcement::Version {
                    major,
                    minor,
                    bugfix,
                    build,
                } => self.version = self.version.or(Some((major, minor, bugfix, build))),
                Announcement::RobotState { model: Some(m) } => {
                    self.robot_model.get_or_insert(m);
                }
                Announcement::RobotState { model: None } => self.state_without_model = true,
            }
        }
        messages
    }
}
