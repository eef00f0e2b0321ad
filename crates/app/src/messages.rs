//! What the app tells the technician in words: the error that stands until dismissed, the
//! notice of the last file written, and the log, each line stamped with the time of the
//! intent or event that wrote it (the model reads no clock: the shell says when).

/// The log keeps this many lines; older ones go a thousand at a time.
const LOG_LINES: usize = 2000;

/// The error, the notice and the log.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Messages {
    /// An error the user must see, in words that say what to do.
    pub error: Option<String>,
    /// The last file written and where ("session saved to ..."), shown in the top bar.
    pub notice: Option<String>,
    pub log: Vec<String>,
    /// When the intent or event being taken in happened, Unix seconds: the shell's clock,
    /// handed in with it.
    at_unix_s: i64,
}

impl Messages {
    /// The time of what is taken in next; its log lines carry it.
    pub(crate) fn set_time(&mut self, at_unix_s: i64) {
        self.at_unix_s = at_unix_s;
    }

    /// When the intent or event being taken in happened, Unix seconds.
    pub fn at_unix_s(&self) -> i64 {
        self.at_unix_s
    }

    /// Adds a line to the log, stamped with the time of day (UTC) of the intent or event
    /// that wrote it: the troubleshooter reads it against the robot's own log and the history.
    pub fn log(&mut self, line: impl Into<String>) {
        let at = tcfcal_history::time::time_of_day_utc(self.at_unix_s);
        self.log.push(format!("{at}  {}", line.into()));
        if self.log.len() > LOG_LINES {
            self.log.drain(..LOG_LINES / 2);
        }
    }

    /// Shows why something asked for is refused, and logs it.
    pub fn refuse(&mut self, why: &str) {
        self.error = Some(why.to_string());
        self.log(format!("refused: {why}"));
    }
}
