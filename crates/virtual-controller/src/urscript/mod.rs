//! URScript as the virtual controller runs it: the program a client sends to the secondary
//! interface is lexed, parsed and checked ([`compile`]), then interpreted one controller tick
//! at a time ([`Runtime::tick`]) with UR's thread semantics, its motions executed by the
//! virtual cell.
//!
//! What a real controller refuses, this one refuses the same way: a text that is no program,
//! unbalanced blocks, an unknown function, a wrong number of arguments or an undefined
//! variable do not start ([`CompileError`]); a type error or a failed built-in while running
//! stops the program ([`RuntimeError`]). Both carry the line and column the controller reports,
//! and a compile error the text a real controller sends in its runtime-exception message
//! ([`CompileError::report`]).
//!
//! How a text that arrives on the primary, secondary or real-time port is split into programs,
//! single-line programs and controller commands: [`intake`].

mod arm;
mod builtins;
mod call;
pub mod intake;
mod interp;
mod lexer;
mod motion;
mod parser;
mod value;

use std::fmt;

pub use interp::{Compiled, Limits, Runtime, TOO_MUCH_BEHIND, TickOutcome};

/// What kind of compile error, for the text a real controller reports.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum CompileErrorKind {
    /// A text the grammar refuses: URControl reports `syntax_error_on_line:<line>:<the line>:`.
    Syntax,
    /// A name that is no variable, function or built-in: URControl reports
    /// `compile_error_name_not_found:<name>:` (UR's Client Library, `test_primary_client.cpp`,
    /// `test_program_execution_reports_exception`: line 2, column 3 for an unknown call).
    NameNotFound(String),
    /// Anything else the checks refuse (argument counts, scoping): reported as a type error,
    /// as URControl words a wrong argument count ("Type error: str_sub takes exact...", a
    /// secondary program's exception quoted in public client code).
    Type,
}

/// Why a program does not start.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CompileError {
    pub line: u32,
    pub column: u32,
    /// What is wrong, for a person.
    pub text: String,
    pub kind: CompileErrorKind,
}

impl CompileError {
    pub fn syntax(line: u32, column: u32, text: String) -> Self {
        CompileError {
            line,
            column,
            text,
            kind: CompileErrorKind::Syntax,
        }
    }

    /// The text a real controller puts in its runtime-exception robot message for this error
    /// in `source` (the program as sent).
    pub fn report(&self, source: &str) -> String {
        match &self.kind {
            CompileErrorKind::Syntax => {
                let line = source
                    .lines()
                    .nth(self.line.saturating_sub(1) as usize)
                    .unwrap_or("");
                // A robot message is bounded: the line is quoted up to 200 characters.
                let quoted: String = line.chars().take(200).collect();
                format!("syntax_error_on_line:{}:{quoted}:", self.line)
            }
            CompileErrorKind::NameNotFound(name) => {
                format!("compile_error_name_not_found:{name}:")
            }
            CompileErrorKind::Type => format!("Type error: {}", self.text),
        }
    }
}

impl fmt::Display for CompileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "line {}, column {}: {}",
            self.line, self.column, self.text
        )
    }
}

/// Why a running program stopped.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RuntimeError {
    pub line: u32,
    pub column: u32,
    pub text: String,
}

impl fmt::Display for RuntimeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "line {}, column {}: {}",
            self.line, self.column, self.text
        )
    }
}

/// Lexes, parses and checks a program.
pub fn compile(text: &str) -> Result<Compiled, CompileError> {
    let tokens = lexer::lex(text)?;
    let program = parser::parse(&tokens)?;
    interp::compile(&program)
}

/// Why a value could not be made or a built-in could not run (the runtime error's text).
pub type Fault = String;

/// The RTDE watchdog a program set with `rtde_set_watchdog`.
#[derive(Debug, Clone, PartialEq)]
pub struct Watchdog {
    /// The RTDE input variable watched, e.g. `input_int_register_0`.
    pub variable: String,
    /// Updates expected per second at least, Hz.
    pub min_hz: f64,
    pub action: WatchdogAction,
}

/// What the controller does when a watched input falls silent (UR script manual,
/// `rtde_set_watchdog`: "ignore", "pause" (the default) or "stop" the program; the manual
/// writes the actions in capitals, `"PAUSE"`, and clients send either: the case is not
/// significant).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WatchdogAction {
    Ignore,
    Pause,
    Stop,
}

#[cfg(test)]
mod tests;
