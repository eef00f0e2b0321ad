//! How the controller takes what a client sends on the primary, secondary or real-time port:
//! "URScript programs or commands are sent in clear text on the socket. Each line is
//! terminated by '\n'" (UR script manual, "Connecting to URControl"). A program starts with
//! `def` or `sec` in the first column and ends with an `end` in the first column; its other
//! lines are indented. Any other line is taken on its own: a controller command (`stop
//! program`, `power on`, ... as UR's Client Library's `PrimaryClient` sends them) or a
//! single-line program (python-urx's `movel(p[...], a, v)`, URCL's `protective_stop()`).
//! URCL sends `stop program` on the line before its `def externalControl():`.

/// One thing to do, in the order it arrived.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Piece {
    /// A whole program (`def` or `sec` to `end`), as sent.
    Program(String),
    /// One line outside a program that is URScript: run as a program of that one line.
    Line(String),
    Command(Command),
}

/// The commands a controller takes as a line of their own (UR's Client Library,
/// `src/primary/primary_client.cpp`: `commandPowerOn` ... `commandStop` send these texts).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Command {
    /// `stop program`: the running program stops.
    StopProgram,
    /// `power on`.
    PowerOn,
    /// `power off`.
    PowerOff,
    /// `set robotmode run` (or `brake release`): the brakes are released.
    BrakeRelease,
    /// `set unlock protective stop` (or `unlock protective stop`).
    UnlockProtectiveStop,
}

impl Command {
    fn parse(line: &str) -> Option<Command> {
        let words: Vec<&str> = line.split_whitespace().collect();
        Some(match words.as_slice() {
            ["stop", "program"] => Command::StopProgram,
            ["power", "on"] => Command::PowerOn,
            ["power", "off"] => Command::PowerOff,
            ["set", "robotmode", "run"] | ["brake", "release"] => Command::BrakeRelease,
            ["set", "unlock", "protective", "stop"] | ["unlock", "protective", "stop"] => {
                Command::UnlockProtectiveStop
            }
            _ => return None,
        })
    }
}

/// Whether a line starts a program (`def` or `sec` in the first column).
fn starts_program(line: &str) -> bool {
    line.starts_with("def ") || line.starts_with("sec ")
}

/// Whether a line ends a program (`end` in the first column).
fn ends_program(line: &str) -> bool {
    line.trim_end() == "end"
}

/// Takes the complete pieces off the front of `text`: what they are, and how many bytes of
/// `text` they took (the rest waits for more to arrive). With `closed`, the client has gone:
/// an unfinished program is taken as it is (and is then refused by the compiler).
pub fn take(text: &str, closed: bool) -> (Vec<Piece>, usize) {
    let mut pieces = Vec::new();
    let mut at = 0;
    let mut program: Option<usize> = None;
    let mut rest = text;
    while let Some(newline) = rest.find('\n') {
        let line = &rest[..newline];
        let line_start = at;
        at += newline + 1;
        rest = &rest[newline + 1..];
        match program {
            Some(start) => {
                if ends_program(line) {
                    pieces.push(Piece::Program(text[start..at].to_owned()));
                    program = None;
                }
            }
            None if starts_program(line) => program = Some(line_start),
            None => {
                let trimmed = line.trim();
                if trimmed.is_empty() || trimmed.starts_with('#') {
                    continue;
                }
                pieces.push(match Command::parse(trimmed) {
                    Some(c) => Piece::Command(c),
                    None => Piece::Line(trimmed.to_owned()),
                });
            }
        }
    }
    let consumed = match program {
        Some(start) if !closed => start,
        Some(start) => {
            pieces.push(Piece::Program(text[start..].to_owned()));
            text.len()
        }
        None if closed && !rest.trim().is_empty() => {
            let trimmed = rest.trim();
            pieces.push(match Command::parse(trimmed) {
                Some(c) => Piece::Command(c),
                None => Piece::Line(trimmed.to_owned()),
            });
            text.len()
        }
        None => at,
    };
    (pieces, consumed)
}

/// The program a single line runs as (named as URSim names such programs is not documented:
/// here `line_program`), with the line as its line 2.
pub fn line_program(line: &str) -> String {
    format!("def line_program():\n  {line}\nend\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn urcl_stop_program_before_its_def_is_a_command_then_the_program() {
        let text = "stop program\ndef externalControl():\n\tx = 1\nend\n";
        let (pieces, used) = take(text, false);
        assert_eq!(used, text.len());
        assert_eq!(
            pieces,
            vec![
                Piece::Command(Command::StopProgram),
                Piece::Program("def externalControl():\n\tx = 1\nend\n".into())
            ]
        );
    }

    #[test]
    fn a_program_waits_for_its_end() {
        let text = "def f():\n  sync()\n";
        assert_eq!(take(text, false), (vec![], 0));
        // An `end` that is indented does not end it.
        let text = "def f():\n  if True:\n  end\n";
        assert_eq!(take(text, false), (vec![], 0));
        // A client that leaves sends what it sent.
        assert_eq!(take(text, true).0, vec![Piece::Program(text.into())]);
    }

    #[test]
    fn single_lines_are_programs_or_commands() {
        let text = "movel(p[0.1, 0, 0.3, 0, 3.14, 0], a=0.1, v=0.05)\n# a comment\n\npower on\nset robotmode run\nset unlock protective stop\nmovel(";
        let (pieces, used) = take(text, false);
        assert_eq!(
            pieces,
            vec![
                Piece::Line("movel(p[0.1, 0, 0.3, 0, 3.14, 0], a=0.1, v=0.05)".into()),
                Piece::Command(Command::PowerOn),
                Piece::Command(Command::BrakeRelease),
                Piece::Command(Command::UnlockProtectiveStop),
            ]
        );
        assert_eq!(&text[used..], "movel(", "an unfinished line waits");
    }
}
