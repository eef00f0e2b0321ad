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
//! Other packages (the robot state, other message types) are skipped.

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

/// Takes the whole packages off the front of `buf` and returns the robot messages among them;
/// an incomplete package stays for the next call. A size that cannot be right empties the
/// buffer (so it stays bounded whatever arrives).
pub fn take_messages(buf: &mut Vec<u8>) -> Vec<RobotMessage> {
    let mut out = Vec::new();
    let mut at = 0;
    while buf.len() - at >= 5 {
        let size = u32::from_be_bytes([buf[at], buf[at + 1], buf[at + 2], buf[at + 3]]) as usize;
        if !(5..=MAX_PACKAGE).contains(&size) {
            buf.clear();
            return out;
        }
        if buf.len() - at < size {
            break;
        }
        out.extend(decode_package(&buf[at..at + size]));
        at += size;
    }
    buf.drain(..at);
    out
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
        let messages = take_messages(&mut self.buf);
        // Whole packages were taken off (or a stream that is not UR's was dropped).
        self.heard |= self.buf.len() < before;
        messages
    }
}
