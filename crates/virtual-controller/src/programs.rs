//! How the controller takes programs and commands from its primary, secondary and real-time
//! ports ([`urscript::intake`] splits the text): a program is compiled before the controller's
//! lock is taken (a 1 MB script must not stop the real-time loop while it compiles), then
//! started or refused with the robot messages a real controller sends; a `sec` program runs
//! beside the main program; a controller command acts at once. Also the controller's log,
//! bounded so that nothing a client sends can grow it without end.

use std::collections::VecDeque;
use std::sync::Arc;

use super::urscript::intake::{self, Command, Piece};
use super::urscript::{self, Runtime};
use super::{Program, Shared, State};
use crate::ur::secondary::RobotMessage;

/// Entries the log keeps (the oldest go first), and the longest entry, characters.
const LOG_ENTRIES: usize = 2000;
const LOG_ENTRY_CHARS: usize = 1024;

/// Secondary programs that may run at once beside the main program.
const MAX_SECONDARY: usize = 8;

/// The controller's log of what happened, oldest first, bounded in entries and length.
#[derive(Debug, Default)]
pub struct Log {
    entries: VecDeque<String>,
    dropped: usize,
}

impl Log {
    pub fn push(&mut self, entry: String) {
        let entry = if entry.chars().count() > LOG_ENTRY_CHARS {
            let mut cut: String = entry.chars().take(LOG_ENTRY_CHARS).collect();
            cut.push_str(" ...");
            cut
        } else {
            entry
        };
        if self.entries.len() >= LOG_ENTRIES {
            self.entries.pop_front();
            self.dropped += 1;
        }
        self.entries.push_back(entry);
    }

    /// The entries kept, oldest first.
    pub fn to_vec(&self) -> Vec<String> {
        let mut out = Vec::with_capacity(self.entries.len() + 1);
        if self.dropped > 0 {
            out.push(format!("({} older entries dropped)", self.dropped));
        }
        out.extend(self.entries.iter().cloned());
        out
    }
}

/// What a compiled piece becomes once the lock is held.
enum Ready {
    Start(Arc<urscript::Compiled>),
    Refuse(RobotMessage),
    Command(Command),
}

/// Takes the pieces a client sent, in order: compiles each program without the lock, then
/// applies it under the lock.
pub(super) fn take(shared: &Shared, pieces: Vec<Piece>) {
    for piece in pieces {
        let ready = match piece {
            Piece::Command(c) => Ready::Command(c),
            Piece::Program(source) => compiled(&source),
            Piece::Line(line) => compiled(&intake::line_program(&line)),
        };
        let mut st = shared.lock();
        if st.dead || st.frozen {
            return;
        }
        match ready {
            Ready::Command(c) => command(&mut st, c),
            Ready::Refuse(message) => {
                st.log.push(format!("script refused: {message}"));
                super::broadcast(&mut st, &message);
            }
            Ready::Start(program) => start(&mut st, program),
        }
    }
}

fn compiled(source: &str) -> Ready {
    match urscript::compile(source) {
        Ok(program) => Ready::Start(Arc::new(program)),
        // A compile error comes as the runtime-exception message of the RT machine, with
        // URControl's text (`syntax_error_on_line:...`, `compile_error_name_not_found:...`).
        Err(e) => Ready::Refuse(RobotMessage::RuntimeException {
            line: i32::try_from(e.line).unwrap_or(i32::MAX),
            column: i32::try_from(e.column).unwrap_or(i32::MAX),
            text: e.report(source),
        }),
    }
}

fn start(st: &mut State, program: Arc<urscript::Compiled>) {
    if program.is_secondary() {
        // A secondary program runs beside the main one (UR script manual, "Secondary
        // Programs"); the main program goes on.
        if st.secondary.len() >= MAX_SECONDARY {
            st.log.push(format!(
                "secondary program {} not run: {MAX_SECONDARY} are running",
                program.name()
            ));
            return;
        }
        st.log
            .push(format!("secondary program {} started", program.name()));
        st.secondary.push(Runtime::start(program));
        return;
    }
    if matches!(st.program, Program::Running { paused: true, .. }) {
        // A script sent while the program is paused only stops it (UR's Client Library,
        // issue #123).
        super::stop_program(
            st,
            "a script sent while the program was paused: the program stopped, the script \
             was not run"
                .into(),
        );
        return;
    }
    super::start_program(st, program);
}

fn command(st: &mut State, c: Command) {
    st.log.push(format!("controller command {c:?}"));
    use super::dashboard_server::Command as D;
    let as_dashboard = match c {
        Command::StopProgram => {
            if matches!(st.program, Program::Running { .. }) {
                super::stop_program(st, "stopped by `stop program`".into());
            }
            return;
        }
        Command::PowerOn => D::PowerOn,
        Command::PowerOff => D::PowerOff,
        Command::BrakeRelease => D::BrakeRelease,
        Command::UnlockProtectiveStop => D::UnlockProtectiveStop,
    };
    // The same effect as the dashboard's command of that name (its reply goes nowhere).
    super::dashboard_server::apply(st, as_dashboard);
}

/// One tick of the secondary programs: each runs to its end (or its error) within the tick.
pub(super) fn tick_secondary(st: &mut State, sample: &crate::robot::Sample) {
    if st.secondary.is_empty() {
        return;
    }
    let mut running = std::mem::take(&mut st.secondary);
    for mut runtime in running.drain(..) {
        let outcome = runtime.tick(sample, &mut st.regs, &mut st.cell);
        super::post_messages(st, runtime.take_messages());
        match outcome {
            urscript::TickOutcome::Running => st.secondary.push(runtime),
            urscript::TickOutcome::Finished => st
                .log
                .push(format!("secondary program {} finished", runtime.name())),
            // A secondary program's error comes as a key message (public client code that
            // read URSim's primary interface quotes
            // "SECONDARY_PROGRAM_EXCEPTION_XXXType error: str_sub takes exact...").
            urscript::TickOutcome::Failed(e) => {
                st.log.push(format!(
                    "secondary program {} stopped: line {}: {}",
                    runtime.name(),
                    e.line,
                    e.text
                ));
                super::broadcast(
                    st,
                    &RobotMessage::Key {
                        code: 0,
                        argument: 0,
                        title: "SECONDARY_PROGRAM_EXCEPTION_XXX".into(),
                        text: e.text,
                    },
                );
            }
        }
    }
}
