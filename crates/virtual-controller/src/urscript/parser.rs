//! The URScript parser: tokens to the syntax tree of one program (`def name():` ... `end`).
//!
//! The grammar is the part of URScript that real clients' programs use (tcfcal's control
//! script, SDU ur_rtde's `rtde_control.script`, URCL's `external_control.urscript`,
//! python-urx's one-line programs): nested `def` functions with default parameters
//! (`def f(a, b=False):`) and `thread`s, `global`/`local` assignments, assignments to list
//! and pose elements (`q[i] = v`), `if`/`elif`/`else`, `while`, `break`, `continue`,
//! `return`, `halt`, `run`/`kill`/`join`, `enter_critical`/`exit_critical`, and expressions
//! of numbers, booleans, strings, lists, pose literals `p[...]`, indexing, arithmetic,
//! comparison, `and`/`or`/`xor`/`not` and calls with keyword arguments. `p[i]` with one item
//! is the element `i` of a variable `p` (ur_rtde's `scale_pose(p, factor)` does
//! `p[0] = p[0] * factor`); a pose literal has six. What it does not know is a syntax error,
//! as it would be on a controller that did not know it.
//!
//! Every syntax tree is bounded in depth ([`MAX_DEPTH`] for nested brackets and blocks,
//! [`MAX_TREE_DEPTH`] for the tree itself, however long a chain like `1+1+...+1` or
//! `x[0][0]...` is), so that compiling and dropping it stays within a small stack.

use super::CompileError;
use super::lexer::{Tok, Token};

/// Where a node starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Pos {
    pub line: u32,
    pub column: u32,
}

/// The whole program.
#[derive(Debug, Clone, PartialEq)]
pub struct Program {
    pub name: String,
    pub body: Vec<Stmt>,
    pub pos: Pos,
    /// A `sec` program (runs beside the main program, within one tick).
    pub secondary: bool,
}

/// How an assignment binds its name (UR script manual, "Scoping rules").
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scope {
    /// No qualifier: a global of that name if there is one, else a local.
    Free,
    Global,
    Local,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Stmt {
    Def {
        name: String,
        params: Vec<Param>,
        body: Vec<Stmt>,
        pos: Pos,
    },
    Thread {
        name: String,
        body: Vec<Stmt>,
        pos: Pos,
    },
    Assign {
        scope: Scope,
        name: String,
        value: Expr,
        pos: Pos,
    },
    /// `name[i][j]... = value`.
    AssignIndex {
        name: String,
        indices: Vec<Expr>,
        value: Expr,
        pos: Pos,
    },
    Expr(Expr),
    If {
        arms: Vec<(Expr, Vec<Stmt>)>,
        otherwise: Vec<Stmt>,
    },
    While {
        cond: Expr,
        body: Vec<Stmt>,
    },
    Return {
        value: Option<Expr>,
        pos: Pos,
    },
    Break(Pos),
    Continue(Pos),
    /// `halt`: the program ends here (UR script manual, "Special keywords").
    Halt(Pos),
    Kill(Expr),
    Join(Expr),
    /// `enter_critical` (true) or `exit_critical` (false).
    Critical(bool, Pos),
}

/// A function's parameter and its default value (a constant), if it has one.
#[derive(Debug, Clone, PartialEq)]
pub struct Param {
    pub name: String,
    pub default: Option<Expr>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UnOp {
    Neg,
    Not,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BinOp {
    Add,
    Sub,
    Mul,
    Div,
    Mod,
    Eq,
    Ne,
    Lt,
    Le,
    Gt,
    Ge,
    And,
    Or,
    Xor,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Expr {
    pub kind: ExprKind,
    pub pos: Pos,
    /// The depth of this expression's tree (1 for a leaf).
    pub depth: u32,
}

impl Expr {
    fn new(kind: ExprKind, pos: Pos) -> Self {
        let depth = 1 + match &kind {
            ExprKind::List(items) | ExprKind::Pose(items) => {
                items.iter().map(|e| e.depth).max().unwrap_or(0)
            }
            ExprKind::Index(a, b) | ExprKind::Binary(_, a, b) => a.depth.max(b.depth),
            ExprKind::Unary(_, a) => a.depth,
            ExprKind::Call { args, kwargs, .. } => args
                .iter()
                .chain(kwargs.iter().map(|(_, e)| e))
                .map(|e| e.depth)
                .max()
                .unwrap_or(0),
            _ => 0,
        };
        Expr { kind, pos, depth }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub enum ExprKind {
    Int(i64),
    Float(f64),
    Bool(bool),
    Str(String),
    Var(String),
    List(Vec<Expr>),
    Pose(Vec<Expr>),
    Index(Box<Expr>, Box<Expr>),
    Unary(UnOp, Box<Expr>),
    Binary(BinOp, Box<Expr>, Box<Expr>),
    Call {
        name: String,
        args: Vec<Expr>,
        kwargs: Vec<(String, Expr)>,
    },
    Run(String),
}

/// How deep brackets and blocks may nest: any sent text parses in bounded stack.
pub const MAX_DEPTH: u32 = 64;

/// How deep an expression's tree may be (a chain `a + b + ...` of n operators is n deep):
/// the compiler walks it recursively, and so does dropping it.
pub const MAX_TREE_DEPTH: u32 = 256;

struct Parser<'a> {
    toks: &'a [Token],
    at: usize,
    depth: u32,
}

fn describe(tok: Option<&Tok>) -> String {
    match tok {
        None => "the end of the program".into(),
        Some(Tok::Newline) => "the end of the line".into(),
        Some(Tok::Ident(name)) => format!("`{name}`"),
        Some(t) => format!("{t:?}"),
    }
}

impl<'a> Parser<'a> {
    fn peek(&self) -> Option<&'a Tok> {
        self.toks.get(self.at).map(|t| &t.tok)
    }

    fn peek2(&self) -> Option<&'a Tok> {
        self.toks.get(self.at + 1).map(|t| &t.tok)
    }

    fn pos(&self) -> Pos {
        match self.toks.get(self.at).or(self.toks.last()) {
            Some(t) => Pos {
                line: t.line,
                column: t.column,
            },
            None => Pos { line: 1, column: 1 },
        }
    }

    fn error(&self, text: String) -> CompileError {
        let pos = self.pos();
        CompileError::syntax(pos.line, pos.column, format!("syntax error: {text}"))
    }

    fn bump(&mut self) -> Option<&'a Tok> {
        let t = self.peek();
        self.at += 1;
        t
    }

    fn eat(&mut self, tok: &Tok) -> bool {
        if self.peek() == Some(tok) {
            self.at += 1;
            true
        } else {
            false
        }
    }

    fn expect(&mut self, tok: &Tok, what: &str) -> Result<(), CompileError> {
        if self.eat(tok) {
            Ok(())
        } else {
            Err(self.error(format!("expected {what}, found {}", describe(self.peek()))))
        }
    }

    fn ident(&mut self, what: &str) -> Result<String, CompileError> {
        match self.peek() {
            Some(Tok::Ident(name)) => {
                self.at += 1;
                Ok(name.clone())
            }
            other => Err(self.error(format!("expected {what}, found {}", describe(other)))),
        }
    }

    /// The end of a statement: the end of its line, or a statement that begins with a
    /// keyword on the same line (ur_rtde 1.6.5 sends `global reg_offset_float = # ...` with
    /// the value on the next line, followed there by `global reg_offset_int = ...`).
    fn end_of_line(&mut self) -> Result<(), CompileError> {
        match self.peek() {
            None => Ok(()),
            Some(
                Tok::Global
                | Tok::Local
                | Tok::Def
                | Tok::Thread
                | Tok::If
                | Tok::While
                | Tok::Return
                | Tok::Break
                | Tok::Continue
                | Tok::Halt
                | Tok::Kill
                | Tok::Join
                | Tok::End
                | Tok::Elif
                | Tok::Else,
            ) => Ok(()),
            _ => self.expect(&Tok::Newline, "the end of the line"),
        }
    }

    /// Statements up to (not including) `end`, `elif` or `else`; `opened` names the block for
    /// the error when the program ends first.
    fn block(&mut self, opened: &str, at: Pos) -> Result<Vec<Stmt>, CompileError> {
        self.enter()?;
        let body = self.block_body(opened, at);
        self.depth -= 1;
        body
    }

    fn enter(&mut self) -> Result<(), CompileError> {
        self.depth += 1;
        if self.depth > MAX_DEPTH {
            self.depth -= 1;
            return Err(self.error(format!("nested more than {MAX_DEPTH} deep")));
        }
        Ok(())
    }

    fn block_body(&mut self, opened: &str, at: Pos) -> Result<Vec<Stmt>, CompileError> {
        let mut body = Vec::new();
        loop {
            match self.peek() {
                None => {
                    return Err(CompileError::syntax(
                        at.line,
                        at.column,
                        format!(
                            "syntax error: the {opened} in line {} has no `end`",
                            at.line
                        ),
                    ));
                }
                Some(Tok::End | Tok::Elif | Tok::Else) => return Ok(body),
                Some(Tok::Newline) => {
                    self.at += 1;
                }
                Some(_) => body.push(self.statement()?),
            }
        }
    }

    fn close(&mut self) -> Result<(), CompileError> {
        self.expect(&Tok::End, "`end`")?;
        self.end_of_line()
    }

    fn function(&mut self, pos: Pos) -> Result<(String, Vec<Param>, Vec<Stmt>), CompileError> {
        let name = self.ident("a function name")?;
        self.expect(&Tok::LParen, "`(`")?;
        let mut params: Vec<Param> = Vec::new();
        if !self.eat(&Tok::RParen) {
            loop {
                let pname = self.ident("a parameter name")?;
                let default = if self.eat(&Tok::Assign) {
                    Some(self.expr()?)
                } else {
                    if params.iter().any(|p| p.default.is_some()) {
                        return Err(self.error(format!(
                            "parameter `{pname}` without a default after one with a default"
                        )));
                    }
                    None
                };
                if params.iter().any(|p| p.name == pname) {
                    return Err(self.error(format!("parameter `{pname}` given twice")));
                }
                params.push(Param {
                    name: pname,
                    default,
                });
                if self.eat(&Tok::RParen) {
                    break;
                }
                self.expect(&Tok::Comma, "`,` or `)`")?;
            }
        }
        self.expect(&Tok::Colon, "`:`")?;
        self.end_of_line()?;
        let body = self.block(&format!("`def {name}`"), pos)?;
        self.close()?;
        Ok((name, params, body))
    }

    fn statement(&mut self) -> Result<Stmt, CompileError> {
        let pos = self.pos();
        match self.peek() {
            Some(Tok::Def) => {
                self.at += 1;
                let (name, params, body) = self.function(pos)?;
                Ok(Stmt::Def {
                    name,
                    params,
                    body,
                    pos,
                })
            }
            Some(Tok::Thread) => {
                self.at += 1;
                let (name, params, body) = self.function(pos)?;
                if !params.is_empty() {
                    return Err(CompileError::syntax(
                        pos.line,
                        pos.column,
                        format!("syntax error: thread {name} takes no parameters"),
                    ));
                }
                Ok(Stmt::Thread { name, body, pos })
            }
            Some(Tok::Global | Tok::Local) => {
                let scope = if self.bump() == Some(&Tok::Global) {
                    Scope::Global
                } else {
                    Scope::Local
                };
                let name = self.ident("a variable name")?;
                self.expect(&Tok::Assign, "`=`")?;
                let value = self.expr()?;
                self.end_of_line()?;
                Ok(Stmt::Assign {
                    scope,
                    name,
                    value,
                    pos,
                })
            }
            Some(Tok::If) => {
                self.at += 1;
                let mut arms = Vec::new();
                let cond = self.expr()?;
                self.expect(&Tok::Colon, "`:`")?;
                self.end_of_line()?;
                arms.push((cond, self.block("`if`", pos)?));
                let mut otherwise = Vec::new();
                loop {
                    if self.eat(&Tok::Elif) {
                        let cond = self.expr()?;
                        self.expect(&Tok::Colon, "`:`")?;
                        self.end_of_line()?;
                        arms.push((cond, self.block("`if`", pos)?));
                    } else if self.eat(&Tok::Else) {
                        self.expect(&Tok::Colon, "`:`")?;
                        self.end_of_line()?;
                        otherwise = self.block("`if`", pos)?;
                        if matches!(self.peek(), Some(Tok::Elif | Tok::Else)) {
                            return Err(self.error("`elif` or `else` after `else`".into()));
                        }
                    } else {
                        break;
                    }
                }
                self.close()?;
                Ok(Stmt::If { arms, otherwise })
            }
            Some(Tok::While) => {
                self.at += 1;
                let cond = self.expr()?;
                self.expect(&Tok::Colon, "`:`")?;
                self.end_of_line()?;
                let body = self.block("`while`", pos)?;
                if matches!(self.peek(), Some(Tok::Elif | Tok::Else)) {
                    return Err(self.error("`elif` or `else` in a `while`".into()));
                }
                self.close()?;
                Ok(Stmt::While { cond, body })
            }
            Some(Tok::Return) => {
                self.at += 1;
                let value = if matches!(self.peek(), Some(Tok::Newline) | None) {
                    None
                } else {
                    Some(self.expr()?)
                };
                self.end_of_line()?;
                Ok(Stmt::Return { value, pos })
            }
            Some(Tok::Break | Tok::Continue | Tok::Halt) => {
                let stmt = match self.bump() {
                    Some(Tok::Break) => Stmt::Break(pos),
                    Some(Tok::Continue) => Stmt::Continue(pos),
                    _ => Stmt::Halt(pos),
                };
                self.end_of_line()?;
                Ok(stmt)
            }
            Some(Tok::Kill | Tok::Join) => {
                let kill = self.bump() == Some(&Tok::Kill);
                let e = self.expr()?;
                self.end_of_line()?;
                Ok(if kill { Stmt::Kill(e) } else { Stmt::Join(e) })
            }
            Some(Tok::Ident(name))
                if (name == "enter_critical" || name == "exit_critical")
                    && matches!(self.peek2(), Some(Tok::Newline) | None) =>
            {
                self.at += 1;
                self.end_of_line()?;
                Ok(Stmt::Critical(name == "enter_critical", pos))
            }
            Some(Tok::Ident(name)) if self.peek2() == Some(&Tok::Assign) => {
                self.at += 2;
                let value = self.expr()?;
                self.end_of_line()?;
                Ok(Stmt::Assign {
                    scope: Scope::Free,
                    name: name.clone(),
                    value,
                    pos,
                })
            }
            Some(Tok::End) => Err(self.error("`end` without a block to close".into())),
            _ => {
                let e = self.expr()?;
                if self.peek() == Some(&Tok::Assign) {
                    // `x[i][j] = v`: the target is a variable's element.
                    let mut indices = Vec::new();
                    let mut target = e;
                    let name = loop {
                        match target.kind {
                            ExprKind::Index(of, index) => {
                                indices.push(*index);
                                target = *of;
                            }
                            ExprKind::Var(name) => break name,
                            _ => {
                                return Err(
                                    self.error("cannot assign to this (not a variable)".into())
                                );
                            }
                        }
                    };
                    indices.reverse();
                    self.at += 1;
                    let value = self.expr()?;
                    self.end_of_line()?;
                    return Ok(Stmt::AssignIndex {
                        name,
                        indices,
                        value,
                        pos,
                    });
                }
                self.end_of_line()?;
                Ok(Stmt::Expr(e))
            }
        }
    }

    fn expr(&mut self) -> Result<Expr, CompileError> {
        self.enter()?;
        let e = self.binary(0);
        self.depth -= 1;
        e
    }

    /// `e`, unless its tree is deeper than [`MAX_TREE_DEPTH`].
    fn bounded(&self, e: Expr) -> Result<Expr, CompileError> {
        if e.depth > MAX_TREE_DEPTH {
            return Err(CompileError::syntax(
                e.pos.line,
                e.pos.column,
                format!("syntax error: an expression more than {MAX_TREE_DEPTH} operations deep"),
            ));
        }
        Ok(e)
    }

    /// Binary operators by precedence level: 0 `or` `xor`, 1 `and`, 2 `not` (unary),
    /// 3 comparison, 4 `+ -`, 5 `* / %`.
    fn binary(&mut self, level: u8) -> Result<Expr, CompileError> {
        if level == 2 {
            let pos = self.pos();
            if self.eat(&Tok::Not) {
                self.enter()?;
                let e = self.binary(2);
                self.depth -= 1;
                let e = e?;
                return self.bounded(Expr::new(ExprKind::Unary(UnOp::Not, Box::new(e)), pos));
            }
            return self.binary(3);
        }
        if level == 6 {
            return self.unary();
        }
        let mut left = self.binary(level + 1)?;
        loop {
            let pos = self.pos();
            let op = match (level, self.peek()) {
                (0, Some(Tok::Or)) => BinOp::Or,
                (0, Some(Tok::Xor)) => BinOp::Xor,
                (1, Some(Tok::And)) => BinOp::And,
                (3, Some(Tok::Eq)) => BinOp::Eq,
                (3, Some(Tok::Ne)) => BinOp::Ne,
                (3, Some(Tok::Lt)) => BinOp::Lt,
                (3, Some(Tok::Le)) => BinOp::Le,
                (3, Some(Tok::Gt)) => BinOp::Gt,
                (3, Some(Tok::Ge)) => BinOp::Ge,
                (4, Some(Tok::Plus)) => BinOp::Add,
                (4, Some(Tok::Minus)) => BinOp::Sub,
                (5, Some(Tok::Star)) => BinOp::Mul,
                (5, Some(Tok::Slash)) => BinOp::Div,
                (5, Some(Tok::Percent)) => BinOp::Mod,
                _ => return Ok(left),
            };
            self.at += 1;
            let right = self.binary(level + 1)?;
            left = self.bounded(Expr::new(
                ExprKind::Binary(op, Box::new(left), Box::new(right)),
                pos,
            ))?;
        }
    }

    fn unary(&mut self) -> Result<Expr, CompileError> {
        let pos = self.pos();
        if self.eat(&Tok::Minus) {
            self.enter()?;
            let e = self.unary();
            self.depth -= 1;
            let e = e?;
            return self.bounded(Expr::new(ExprKind::Unary(UnOp::Neg, Box::new(e)), pos));
        }
        if self.eat(&Tok::Plus) {
            self.enter()?;
            let e = self.unary();
            self.depth -= 1;
            return e;
        }
        let mut e = self.primary()?;
        while self.peek() == Some(&Tok::LBracket) {
            let pos = self.pos();
            self.at += 1;
            let index = self.expr()?;
            self.expect(&Tok::RBracket, "`]`")?;
            e = self.bounded(Expr::new(
                ExprKind::Index(Box::new(e), Box::new(index)),
                pos,
            ))?;
        }
        Ok(e)
    }

    fn items(&mut self, close: &Tok) -> Result<Vec<Expr>, CompileError> {
        let mut items = Vec::new();
        if self.eat(close) {
            return Ok(items);
        }
        loop {
            items.push(self.expr()?);
            if self.eat(close) {
                return Ok(items);
            }
            self.expect(&Tok::Comma, "`,`")?;
        }
    }

    fn primary(&mut self) -> Result<Expr, CompileError> {
        let pos = self.pos();
        let kind = match self.bump() {
            Some(Tok::Int(v)) => ExprKind::Int(*v),
            Some(Tok::Float(v)) => ExprKind::Float(*v),
            Some(Tok::True) => ExprKind::Bool(true),
            Some(Tok::False) => ExprKind::Bool(false),
            Some(Tok::Str(s)) => ExprKind::Str(s.clone()),
            Some(Tok::LParen) => {
                let e = self.expr()?;
                self.expect(&Tok::RParen, "`)`")?;
                return Ok(e);
            }
            Some(Tok::LBracket) => ExprKind::List(self.items(&Tok::RBracket)?),
            Some(Tok::Run) => {
                let name = self.ident("a thread name")?;
                self.expect(&Tok::LParen, "`(`")?;
                self.expect(&Tok::RParen, "`)` (threads take no arguments)")?;
                ExprKind::Run(name)
            }
            Some(Tok::Ident(name)) if name == "p" && self.peek() == Some(&Tok::LBracket) => {
                self.at += 1;
                let mut items = self.items(&Tok::RBracket)?;
                if items.len() == 1 {
                    // `p[i]`: the element i of a variable named p, not a pose.
                    let index = items.remove(0);
                    let var = Expr::new(ExprKind::Var("p".into()), pos);
                    ExprKind::Index(Box::new(var), Box::new(index))
                } else {
                    ExprKind::Pose(items)
                }
            }
            Some(Tok::Ident(name)) if self.peek() == Some(&Tok::LParen) => {
                self.at += 1;
                let mut args = Vec::new();
                let mut kwargs: Vec<(String, Expr)> = Vec::new();
                if !self.eat(&Tok::RParen) {
                    loop {
                        if let (Some(Tok::Ident(key)), Some(Tok::Assign)) =
                            (self.peek(), self.peek2())
                        {
                            self.at += 2;
                            kwargs.push((key.clone(), self.expr()?));
                        } else if kwargs.is_empty() {
                            args.push(self.expr()?);
                        } else {
                            return Err(
                                self.error("a positional argument after a keyword argument".into())
                            );
                        }
                        if self.eat(&Tok::RParen) {
                            break;
                        }
                        self.expect(&Tok::Comma, "`,` or `)`")?;
                    }
                }
                ExprKind::Call {
                    name: name.clone(),
                    args,
                    kwargs,
                }
            }
            Some(Tok::Ident(name)) => ExprKind::Var(name.clone()),
            other => {
                self.at = self.at.saturating_sub(1);
                return Err(self.error(format!("unexpected {}", describe(other))));
            }
        };
        self.bounded(Expr::new(kind, pos))
    }
}

/// Parses a whole program: one `def name():` (or `sec`) in the first column, its body, and
/// its `end`; nothing after it.
pub fn parse(tokens: &[Token]) -> Result<Program, CompileError> {
    let mut p = Parser {
        toks: tokens,
        at: 0,
        depth: 0,
    };
    while p.eat(&Tok::Newline) {}
    let pos = p.pos();
    let secondary = p.peek() == Some(&Tok::Sec);
    if !(p.eat(&Tok::Def) || p.eat(&Tok::Sec)) || pos.column != 1 {
        return Err(p.error("the program does not start with `def` or `sec`".into()));
    }
    let (name, params, body) = p.function(pos)?;
    if !params.is_empty() {
        return Err(CompileError::syntax(
            pos.line,
            pos.column,
            format!("syntax error: the program {name} takes no parameters"),
        ));
    }
    while p.eat(&Tok::Newline) {}
    if p.peek().is_some() {
        return Err(p.error(format!(
            "{} after the end of the program (an `end` too many?)",
            describe(p.peek())
        )));
    }
    Ok(Program {
        name,
        body,
        pos,
        secondary,
    })
}
