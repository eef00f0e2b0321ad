//! The URScript lexer: the program text as tokens with their line and column.
//!
//! URScript is line oriented: a statement ends at the end of its line, except inside
//! brackets and after a token that needs something after it (an operator, `=`, `,`), where
//! the statement goes on on the next line: ur_rtde 1.6.5 sends
//! `global reg_offset_float = # float register offset` with the value on the next line, and
//! URCL's `external_control.urscript` continues conditions after a trailing `or`. `#` starts
//! a comment to the end of the line.

use super::CompileError;

/// One token.
#[derive(Debug, Clone, PartialEq)]
pub enum Tok {
    Ident(String),
    Int(i64),
    Float(f64),
    Str(String),
    /// Keywords.
    Def,
    Sec,
    Thread,
    Run,
    Kill,
    Join,
    Global,
    Local,
    While,
    If,
    Elif,
    Else,
    End,
    Return,
    Break,
    Continue,
    Halt,
    True,
    False,
    And,
    Or,
    Xor,
    Not,
    /// Punctuation and operators.
    LParen,
    RParen,
    LBracket,
    RBracket,
    Comma,
    Colon,
    Assign,
    Eq,
    Ne,
    Lt,
    Le,
    Gt,
    Ge,
    Plus,
    Minus,
    Star,
    Slash,
    Percent,
    /// The end of a logical line.
    Newline,
}

/// A token and where it starts (1-based line and column).
#[derive(Debug, Clone, PartialEq)]
pub struct Token {
    pub tok: Tok,
    pub line: u32,
    pub column: u32,
}

fn keyword(word: &str) -> Option<Tok> {
    Some(match word {
        "def" => Tok::Def,
        "sec" => Tok::Sec,
        "thread" => Tok::Thread,
        "run" => Tok::Run,
        "kill" => Tok::Kill,
        "join" => Tok::Join,
        "global" => Tok::Global,
        "local" => Tok::Local,
        "while" => Tok::While,
        "if" => Tok::If,
        "elif" => Tok::Elif,
        "else" => Tok::Else,
        "end" => Tok::End,
        "return" => Tok::Return,
        "break" => Tok::Break,
        "continue" => Tok::Continue,
        "halt" => Tok::Halt,
        "True" => Tok::True,
        "False" => Tok::False,
        "and" => Tok::And,
        "or" => Tok::Or,
        "xor" => Tok::Xor,
        "not" => Tok::Not,
        _ => return None,
    })
}

/// Whether a line ending in `tok` goes on on the next line: nothing yet, a line already
/// ended, or a token that needs an operand or item after it.
fn continues(tok: &Tok) -> bool {
    matches!(
        tok,
        Tok::Newline
            | Tok::Assign
            | Tok::Comma
            | Tok::Plus
            | Tok::Minus
            | Tok::Star
            | Tok::Slash
            | Tok::Percent
            | Tok::Eq
            | Tok::Ne
            | Tok::Lt
            | Tok::Le
            | Tok::Gt
            | Tok::Ge
            | Tok::And
            | Tok::Or
            | Tok::Xor
            | Tok::Not
    )
}

/// The tokens of `text`, ending with a `Newline`.
pub fn lex(text: &str) -> Result<Vec<Token>, CompileError> {
    let mut out = Vec::new();
    let chars: Vec<char> = text.chars().collect();
    let (mut i, mut line, mut column) = (0usize, 1u32, 1u32);
    let mut depth = 0u32;
    let err = CompileError::syntax;
    while i < chars.len() {
        let c = chars[i];
        let (l0, c0) = (line, column);
        let push = |tok, out: &mut Vec<Token>| {
            out.push(Token {
                tok,
                line: l0,
                column: c0,
            })
        };
        match c {
            '\n' => {
                if depth == 0 && out.last().is_some_and(|t: &Token| !continues(&t.tok)) {
                    push(Tok::Newline, &mut out);
                }
                i += 1;
                line += 1;
                column = 1;
                continue;
            }
            ' ' | '\t' | '\r' => {}
            '#' => {
                while i < chars.len() && chars[i] != '\n' {
                    i += 1;
                }
                continue;
            }
            '"' | '\'' => {
                let mut s = String::new();
                let mut j = i + 1;
                while j < chars.len() && chars[j] != c {
                    if chars[j] == '\n' {
                        return Err(err(l0, c0, "syntax error: a string without its end".into()));
                    }
                    s.push(chars[j]);
                    j += 1;
                }
                if j >= chars.len() {
                    return Err(err(l0, c0, "syntax error: a string without its end".into()));
                }
                push(Tok::Str(s), &mut out);
                column += u32::try_from(j - i).unwrap_or(u32::MAX);
                i = j;
            }
            c if c.is_ascii_digit()
                || (c == '.' && chars.get(i + 1).is_some_and(char::is_ascii_digit)) =>
            {
                let mut j = i;
                let mut float = false;
                while j < chars.len() && (chars[j].is_ascii_digit() || chars[j] == '.') {
                    float |= chars[j] == '.';
                    j += 1;
                }
                if j < chars.len() && (chars[j] == 'e' || chars[j] == 'E') {
                    let mut k = j + 1;
                    if k < chars.len() && (chars[k] == '+' || chars[k] == '-') {
                        k += 1;
                    }
                    if k < chars.len() && chars[k].is_ascii_digit() {
                        float = true;
                        j = k;
                        while j < chars.len() && chars[j].is_ascii_digit() {
                            j += 1;
                        }
                    }
                }
                let word: String = chars[i..j].iter().collect();
                let bad = || err(l0, c0, format!("syntax error: bad number {word:?}"));
                let tok = if float {
                    Tok::Float(word.parse().map_err(|_| bad())?)
                } else {
                    Tok::Int(word.parse().map_err(|_| bad())?)
                };
                push(tok, &mut out);
                column += u32::try_from(j - i).unwrap_or(u32::MAX);
                i = j;
                continue;
            }
            c if c.is_ascii_alphabetic() || c == '_' => {
                let mut j = i;
                while j < chars.len() && (chars[j].is_ascii_alphanumeric() || chars[j] == '_') {
                    j += 1;
                }
                let word: String = chars[i..j].iter().collect();
                push(keyword(&word).unwrap_or(Tok::Ident(word)), &mut out);
                column += u32::try_from(j - i).unwrap_or(u32::MAX);
                i = j;
                continue;
            }
            _ => {
                let next = chars.get(i + 1).copied();
                let (tok, len) = match (c, next) {
                    ('=', Some('=')) => (Tok::Eq, 2),
                    ('!', Some('=')) => (Tok::Ne, 2),
                    ('<', Some('=')) => (Tok::Le, 2),
                    ('>', Some('=')) => (Tok::Ge, 2),
                    ('=', _) => (Tok::Assign, 1),
                    ('<', _) => (Tok::Lt, 1),
                    ('>', _) => (Tok::Gt, 1),
                    ('(', _) => (Tok::LParen, 1),
                    (')', _) => (Tok::RParen, 1),
                    ('[', _) => (Tok::LBracket, 1),
                    (']', _) => (Tok::RBracket, 1),
                    (',', _) => (Tok::Comma, 1),
                    (':', _) => (Tok::Colon, 1),
                    ('+', _) => (Tok::Plus, 1),
                    ('-', _) => (Tok::Minus, 1),
                    ('*', _) => (Tok::Star, 1),
                    ('/', _) => (Tok::Slash, 1),
                    ('%', _) => (Tok::Percent, 1),
                    _ => {
                        return Err(err(
                            l0,
                            c0,
                            format!("syntax error: unexpected character {c:?}"),
                        ));
                    }
                };
                match tok {
                    Tok::LParen | Tok::LBracket => depth += 1,
                    Tok::RParen | Tok::RBracket => depth = depth.saturating_sub(1),
                    _ => {}
                }
                push(tok, &mut out);
                i += len;
                column += u32::try_from(len).unwrap_or(1);
                continue;
            }
        }
        i += 1;
        column += 1;
    }
    if !matches!(
        out.last(),
        None | Some(Token {
            tok: Tok::Newline,
            ..
        })
    ) {
        out.push(Token {
            tok: Tok::Newline,
            line,
            column,
        });
    }
    Ok(out)
}
