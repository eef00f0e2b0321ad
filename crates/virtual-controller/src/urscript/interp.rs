//! The URScript interpreter: the checked program compiled to code for a small stack machine,
//! and the program's threads, cooperatively scheduled on the controller's tick.
//!
//! Scoping follows the UR script manual ("Scoping rules"): a variable assigned with `global`
//! is global; with `local` it is local to its function, masking a global of the same name; a
//! free variable (no qualifier) is the global of that name if the program has one, else a
//! local. "Variables on the first scope level (first indentation) are treated as global, even
//! if the global qualifier is missing or the local qualifier is used": every variable the
//! program's own body assigns is a global, which its functions and threads read and write
//! (URCL's script reads `MULT_jointstate` in its functions). Functions and threads are known
//! program wide. A name that is read but is neither a parameter, nor assigned in its function,
//! nor a global, is a compile error (`compile_error_name_not_found`).
//!
//! Threads (manual, "Threads"): `run t()` starts thread `t` and gives its handle, `kill`
//! ends it (and the motion it commands), `join` waits for it. Each controller tick (a frame)
//! every thread that is not waiting runs until it executes a time-consuming statement
//! (`sync()`, `sleep`, a motion, `stopl`, `join`); `enter_critical`/`exit_critical` keep the
//! other threads from running in between. A thread that uses up its slice of the frame
//! without one is not runnable until the next frame (manual, "Thread scheduling": a thread
//! that uses up its time slice "by computational heavy instructions (such as an infinite loop
//! that do not control the robot) ... is not allowed to run until the next frame starts").
//! The program as a whole has a budget per frame ([`Limits`]): when its threads want more
//! than that for a while (many threads looping without `sync()`), the controller cannot keep
//! its real-time loop and the program stops with "Runtime is too much behind", URControl's
//! words for it (UR script manual, "Secondary Program Limitations"), instead of slowing the
//! controller's data streams.
//!
//! A `sec` program (a secondary program) runs beside the main one, to its end within one
//! frame; what would take time there (a motion, `sleep`, `sync()`) is "Runtime is too much
//! behind" as on a controller (same manual page).

use std::collections::HashMap;
use std::sync::Arc;

use nalgebra::Isometry3;

use super::builtins::{self, Builtin};
use super::call::{Ctx, Outcome, ParamDefault, RobotState};
use super::parser::{Expr, ExprKind, Param, Pos, Program, Scope, Stmt, UnOp};
use super::value::{self, Meter};
use super::{CompileError, CompileErrorKind, RuntimeError, Watchdog};
use crate::cell::VirtualCell;
use crate::registers::RegisterFile;
use crate::robot::Sample;

pub use super::call::Wait;
pub use super::value::Value;

/// How much a program may do per controller tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    /// Instructions one thread may run in one frame before it waits for the next one (the
    /// control scripts' main loops run a few hundred a pass).
    pub thread_slice: u32,
    /// Instructions all the program's threads together may run in one frame.
    pub program_budget: u32,
    /// Frames in a row in which the program wanted more than its budget before it is stopped
    /// ("Runtime is too much behind").
    pub behind_frames: u32,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            thread_slice: 20_000,
            program_budget: 60_000,
            behind_frames: 50,
        }
    }
}

/// URControl's text when the program takes more time than the real-time loop has.
pub const TOO_MUCH_BEHIND: &str = "Runtime is too much behind";

/// How deep functions may call each other.
const MAX_CALL_DEPTH: usize = 64;

/// How many threads may run at once (the program's own included).
const MAX_THREADS: usize = 64;

/// How many values a thread's stack may hold (locals of every frame and temporaries).
const MAX_STACK: usize = 8192;

/// One instruction.
#[derive(Debug, Clone, Copy)]
enum Op {
    Const(u32),
    LoadLocal(u16),
    StoreLocal(u16),
    LoadGlobal(u32),
    StoreGlobal(u32),
    /// Pops the value, then `n` indices: `x[i]...[k] = value`.
    StoreIndexLocal(u16, u8),
    StoreIndexGlobal(u32, u8),
    MakeList(u32),
    MakePose,
    Index,
    Neg,
    Not,
    Bin(super::parser::BinOp),
    Jump(u32),
    JumpIfFalse(u32),
    Call(u16),
    Builtin(Builtin),
    Return,
    Pop,
    Run(u16),
    Kill,
    Join,
    Critical(bool),
    Halt,
}

/// A compiled function, thread or the program itself.
#[derive(Debug)]
struct Func {
    params: u16,
    locals: Vec<String>,
    code: Vec<Op>,
    pos: Vec<Pos>,
}

/// A checked program, ready to run.
#[derive(Debug)]
pub struct Compiled {
    name: String,
    secondary: bool,
    funcs: Vec<Func>,
    consts: Vec<Value>,
    globals: Vec<String>,
}

impl Compiled {
    /// The program's name (its `def` or `sec`).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Whether it is a secondary (`sec`) program.
    pub fn is_secondary(&self) -> bool {
        self.secondary
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Function,
    Thread,
}

struct Unit<'a> {
    kind: Kind,
    name: &'a str,
    params: &'a [Param],
    body: &'a [Stmt],
    pos: Pos,
}

fn compile_error(pos: Pos, text: String) -> CompileError {
    CompileError {
        line: pos.line,
        column: pos.column,
        text,
        kind: CompileErrorKind::Type,
    }
}

fn name_not_found(pos: Pos, name: &str, text: String) -> CompileError {
    CompileError {
        line: pos.line,
        column: pos.column,
        text,
        kind: CompileErrorKind::NameNotFound(name.to_owned()),
    }
}

/// Every `def` and `thread`, nested ones included.
fn collect_units<'a>(body: &'a [Stmt], out: &mut Vec<Unit<'a>>) {
    for s in body {
        match s {
            Stmt::Def {
                name,
                params,
                body,
                pos,
            } => {
                out.push(Unit {
                    kind: Kind::Function,
                    name,
                    params,
                    body,
                    pos: *pos,
                });
                collect_units(body, out);
            }
            Stmt::Thread { name, body, pos } => {
                out.push(Unit {
                    kind: Kind::Thread,
                    name,
                    params: &[],
                    body,
                    pos: *pos,
                });
                collect_units(body, out);
            }
            Stmt::If { arms, otherwise } => {
                for (_, b) in arms {
                    collect_units(b, out);
                }
                collect_units(otherwise, out);
            }
            Stmt::While { body, .. } => collect_units(body, out),
            _ => {}
        }
    }
}

/// Names assigned in `body` (not in nested functions), with their qualifier.
fn assignments<'a>(body: &'a [Stmt], out: &mut Vec<(Scope, &'a str)>) {
    for s in body {
        match s {
            Stmt::Assign { scope, name, .. } => out.push((*scope, name)),
            Stmt::If { arms, otherwise } => {
                for (_, b) in arms {
                    assignments(b, out);
                }
                assignments(otherwise, out);
            }
            Stmt::While { body, .. } => assignments(body, out),
            _ => {}
        }
    }
}

struct Pool {
    consts: Vec<Value>,
    globals: HashMap<String, u32>,
    /// Functions and threads: index, kind, parameters.
    units: HashMap<String, (u16, Kind, Vec<Param>)>,
}

impl Pool {
    fn constant(&mut self, v: Value) -> u32 {
        // Small constants repeat; strings are compared by text.
        if let Some(i) = self.consts.iter().position(|c| *c == v && same_kind(c, &v)) {
            return i as u32;
        }
        self.consts.push(v);
        (self.consts.len() - 1) as u32
    }
}

fn same_kind(a: &Value, b: &Value) -> bool {
    std::mem::discriminant(a) == std::mem::discriminant(b)
}

#[derive(Clone, Copy)]
enum Slot {
    Local(u16),
    Global(u32),
}

struct FnCompiler<'p> {
    pool: &'p mut Pool,
    declared_local: Vec<String>,
    locals: Vec<String>,
    code: Vec<Op>,
    pos: Vec<Pos>,
    /// The loops around the code being compiled: where `continue` jumps, and the `break`
    /// jumps to patch at the loop's end.
    loops: Vec<(u32, Vec<usize>)>,
}

impl FnCompiler<'_> {
    fn emit(&mut self, op: Op, pos: Pos) -> usize {
        self.code.push(op);
        self.pos.push(pos);
        self.code.len() - 1
    }

    fn here(&self) -> u32 {
        self.code.len() as u32
    }

    fn patch(&mut self, at: usize, target: u32) {
        match &mut self.code[at] {
            Op::Jump(t) | Op::JumpIfFalse(t) => *t = target,
            _ => {}
        }
    }

    fn local(&self, name: &str) -> Option<u16> {
        self.locals.iter().position(|l| l == name).map(|i| i as u16)
    }

    fn resolve(&self, name: &str) -> Option<Slot> {
        if self.declared_local.iter().any(|l| l == name) {
            return self.local(name).map(Slot::Local);
        }
        if let Some(g) = self.pool.globals.get(name) {
            return Some(Slot::Global(*g));
        }
        self.local(name).map(Slot::Local)
    }

    fn block(&mut self, body: &[Stmt]) -> Result<(), CompileError> {
        for s in body {
            self.stmt(s)?;
        }
        Ok(())
    }

    fn unknown(&self, name: &str, pos: Pos) -> CompileError {
        if self.pool.units.contains_key(name) || builtins::lookup(name).is_some() {
            return compile_error(pos, format!("`{name}` is a function, not a variable"));
        }
        name_not_found(pos, name, format!("undefined variable `{name}`"))
    }

    fn stmt(&mut self, s: &Stmt) -> Result<(), CompileError> {
        match s {
            Stmt::Def { .. } | Stmt::Thread { .. } => {}
            Stmt::Assign {
                scope,
                name,
                value,
                pos,
            } => {
                self.expr(value)?;
                let slot = match scope {
                    Scope::Global => self
                        .pool
                        .globals
                        .get(name.as_str())
                        .copied()
                        .map(Slot::Global),
                    Scope::Local => self.local(name).map(Slot::Local),
                    Scope::Free => self.resolve(name),
                };
                match slot {
                    Some(Slot::Local(l)) => self.emit(Op::StoreLocal(l), *pos),
                    Some(Slot::Global(g)) => self.emit(Op::StoreGlobal(g), *pos),
                    None => return Err(compile_error(*pos, format!("cannot assign `{name}`"))),
                };
            }
            Stmt::AssignIndex {
                name,
                indices,
                value,
                pos,
            } => {
                let n = u8::try_from(indices.len())
                    .map_err(|_| compile_error(*pos, "too many indices".into()))?;
                for i in indices {
                    self.expr(i)?;
                }
                self.expr(value)?;
                match self.resolve(name) {
                    Some(Slot::Local(l)) => self.emit(Op::StoreIndexLocal(l, n), *pos),
                    Some(Slot::Global(g)) => self.emit(Op::StoreIndexGlobal(g, n), *pos),
                    None => return Err(self.unknown(name, *pos)),
                };
            }
            Stmt::Expr(e) => {
                self.expr(e)?;
                self.emit(Op::Pop, e.pos);
            }
            Stmt::If { arms, otherwise } => {
                let mut ends = Vec::new();
                for (cond, body) in arms {
                    self.expr(cond)?;
                    let skip = self.emit(Op::JumpIfFalse(0), cond.pos);
                    self.block(body)?;
                    ends.push(self.emit(Op::Jump(0), cond.pos));
                    let next = self.here();
                    self.patch(skip, next);
                }
                self.block(otherwise)?;
                let end = self.here();
                for at in ends {
                    self.patch(at, end);
                }
            }
            Stmt::While { cond, body } => {
                let start = self.here();
                self.expr(cond)?;
                let exit = self.emit(Op::JumpIfFalse(0), cond.pos);
                self.loops.push((start, Vec::new()));
                self.block(body)?;
                self.emit(Op::Jump(start), cond.pos);
                let end = self.here();
                self.patch(exit, end);
                if let Some((_, breaks)) = self.loops.pop() {
                    for at in breaks {
                        self.patch(at, end);
                    }
                }
            }
            Stmt::Break(pos) => {
                let at = self.emit(Op::Jump(0), *pos);
                match self.loops.last_mut() {
                    Some((_, breaks)) => breaks.push(at),
                    None => return Err(compile_error(*pos, "`break` outside a loop".into())),
                }
            }
            Stmt::Continue(pos) => match self.loops.last() {
                Some((start, _)) => {
                    let start = *start;
                    self.emit(Op::Jump(start), *pos);
                }
                None => return Err(compile_error(*pos, "`continue` outside a loop".into())),
            },
            Stmt::Halt(pos) => {
                self.emit(Op::Halt, *pos);
            }
            Stmt::Return { value, pos } => {
                match value {
                    Some(e) => self.expr(e)?,
                    None => {
                        let k = self.pool.constant(Value::None);
                        self.emit(Op::Const(k), *pos);
                    }
                }
                self.emit(Op::Return, *pos);
            }
            Stmt::Kill(e) => {
                self.expr(e)?;
                self.emit(Op::Kill, e.pos);
            }
            Stmt::Join(e) => {
                self.expr(e)?;
                self.emit(Op::Join, e.pos);
            }
            Stmt::Critical(enter, pos) => {
                self.emit(Op::Critical(*enter), *pos);
            }
        }
        Ok(())
    }

    fn expr(&mut self, e: &Expr) -> Result<(), CompileError> {
        let pos = e.pos;
        match &e.kind {
            ExprKind::Int(v) => {
                let k = self.pool.constant(Value::Int(*v));
                self.emit(Op::Const(k), pos);
            }
            ExprKind::Float(v) => {
                let k = self.pool.constant(Value::Float(*v));
                self.emit(Op::Const(k), pos);
            }
            ExprKind::Bool(v) => {
                let k = self.pool.constant(Value::Bool(*v));
                self.emit(Op::Const(k), pos);
            }
            ExprKind::Str(s) => {
                let k = self.pool.constant(Value::constant_string(s));
                self.emit(Op::Const(k), pos);
            }
            ExprKind::Var(name) => match self.resolve(name) {
                Some(Slot::Local(l)) => {
                    self.emit(Op::LoadLocal(l), pos);
                }
                Some(Slot::Global(g)) => {
                    self.emit(Op::LoadGlobal(g), pos);
                }
                None => return Err(self.unknown(name, pos)),
            },
            ExprKind::List(items) => {
                if items.len() > value::MAX_LIST {
                    return Err(compile_error(
                        pos,
                        format!(
                            "a list of {} items (the virtual controller's lists hold at most {})",
                            items.len(),
                            value::MAX_LIST
                        ),
                    ));
                }
                for i in items {
                    self.expr(i)?;
                }
                self.emit(Op::MakeList(items.len() as u32), pos);
            }
            ExprKind::Pose(items) => {
                if items.len() != 6 {
                    return Err(compile_error(
                        pos,
                        format!("a pose has 6 elements, not {}", items.len()),
                    ));
                }
                for i in items {
                    self.expr(i)?;
                }
                self.emit(Op::MakePose, pos);
            }
            ExprKind::Index(a, i) => {
                self.expr(a)?;
                self.expr(i)?;
                self.emit(Op::Index, pos);
            }
            ExprKind::Unary(op, a) => {
                self.expr(a)?;
                self.emit(
                    match op {
                        UnOp::Neg => Op::Neg,
                        UnOp::Not => Op::Not,
                    },
                    pos,
                );
            }
            ExprKind::Binary(op, a, b) => {
                self.expr(a)?;
                self.expr(b)?;
                self.emit(Op::Bin(*op), pos);
            }
            ExprKind::Run(name) => match self.pool.units.get(name.as_str()) {
                Some((f, Kind::Thread, _)) => {
                    let f = *f;
                    self.emit(Op::Run(f), pos);
                }
                Some(_) => return Err(compile_error(pos, format!("`{name}` is not a thread"))),
                None => {
                    return Err(name_not_found(
                        pos,
                        name,
                        format!("`{name}` is not a thread"),
                    ));
                }
            },
            ExprKind::Call { name, args, kwargs } => self.call(name, args, kwargs, pos)?,
        }
        Ok(())
    }

    /// The value of a default parameter: a constant (a number, bool, string, or a list or
    /// pose of them, with signs).
    fn constant_of(&mut self, e: &Expr) -> Result<Value, CompileError> {
        let bad = || {
            compile_error(
                e.pos,
                "a default value must be a constant (a number, bool, string, list or pose)".into(),
            )
        };
        Ok(match &e.kind {
            ExprKind::Int(v) => Value::Int(*v),
            ExprKind::Float(v) => Value::Float(*v),
            ExprKind::Bool(v) => Value::Bool(*v),
            ExprKind::Str(s) => Value::constant_string(s),
            ExprKind::Unary(UnOp::Neg, a) => match self.constant_of(a)? {
                Value::Int(v) => Value::Int(v.checked_neg().ok_or_else(bad)?),
                Value::Float(v) => Value::Float(-v),
                _ => return Err(bad()),
            },
            ExprKind::List(items) | ExprKind::Pose(items) => {
                let values = items
                    .iter()
                    .map(|i| self.constant_of(i))
                    .collect::<Result<Vec<_>, _>>()?;
                if matches!(e.kind, ExprKind::Pose(_)) {
                    let numbers: Option<Vec<f64>> = values.iter().map(Value::number).collect();
                    let pose: [f64; 6] = numbers.and_then(|n| n.try_into().ok()).ok_or_else(bad)?;
                    Value::Pose(pose)
                } else {
                    // Constants are bounded by the program text; not charged.
                    Value::list(values, &Meter::default()).map_err(|t| compile_error(e.pos, t))?
                }
            }
            _ => return Err(bad()),
        })
    }

    /// Arguments in parameter order: positional, then by keyword, then defaults.
    fn arguments<'e>(
        &mut self,
        name: &str,
        params: &[(String, Option<Value>)],
        args: &'e [Expr],
        kwargs: &'e [(String, Expr)],
        pos: Pos,
    ) -> Result<(), CompileError> {
        let required = params.iter().filter(|p| p.1.is_none()).count();
        let wrong = || {
            compile_error(
                pos,
                format!(
                    "{name} takes {}{} arguments ({} given)",
                    if required == params.len() {
                        "exactly ".to_owned()
                    } else {
                        format!("{required} to ")
                    },
                    params.len(),
                    args.len() + kwargs.len()
                ),
            )
        };
        if args.len() > params.len() {
            return Err(wrong());
        }
        let mut given: Vec<Option<&Expr>> = vec![None; params.len()];
        for (slot, a) in given.iter_mut().zip(args) {
            *slot = Some(a);
        }
        for (key, e) in kwargs {
            let Some(i) = params.iter().position(|p| p.0 == *key) else {
                return Err(compile_error(
                    pos,
                    format!("{name} has no argument `{key}`"),
                ));
            };
            if given[i].is_some() {
                return Err(compile_error(
                    pos,
                    format!("argument `{key}` of {name} given twice"),
                ));
            }
            given[i] = Some(e);
        }
        for (p, g) in params.iter().zip(given) {
            match (g, &p.1) {
                (Some(e), _) => self.expr(e)?,
                (None, Some(d)) => {
                    let k = self.pool.constant(d.clone());
                    self.emit(Op::Const(k), pos);
                }
                (None, None) => return Err(wrong()),
            }
        }
        Ok(())
    }

    fn call(
        &mut self,
        name: &str,
        args: &[Expr],
        kwargs: &[(String, Expr)],
        pos: Pos,
    ) -> Result<(), CompileError> {
        if let Some((f, kind, params)) = self.pool.units.get(name).cloned() {
            if kind == Kind::Thread {
                return Err(compile_error(
                    pos,
                    format!("`{name}` is a thread: start it with `run {name}()`"),
                ));
            }
            let params = params
                .iter()
                .map(|p| {
                    let d = match &p.default {
                        Some(e) => Some(self.constant_of(e)?),
                        None => None,
                    };
                    Ok((p.name.clone(), d))
                })
                .collect::<Result<Vec<_>, CompileError>>()?;
            self.arguments(name, &params, args, kwargs, pos)?;
            self.emit(Op::Call(f), pos);
            return Ok(());
        }
        let Some((builtin, params)) = builtins::lookup(name) else {
            return Err(name_not_found(
                pos,
                name,
                format!("unknown function `{name}`"),
            ));
        };
        let params: Vec<(String, Option<Value>)> = params
            .iter()
            .map(|p| {
                (
                    p.name.to_owned(),
                    p.default.map(|d| match d {
                        ParamDefault::Int(v) => Value::Int(v),
                        ParamDefault::Float(v) => Value::Float(v),
                        ParamDefault::Bool(v) => Value::Bool(v),
                        ParamDefault::Str(s) => Value::constant_string(s),
                        ParamDefault::Pose(p) => Value::Pose(p),
                        ParamDefault::Numbers(n) => {
                            Value::numbers(n, &Meter::default()).unwrap_or(Value::None)
                        }
                        ParamDefault::None => Value::None,
                    }),
                )
            })
            .collect();
        self.arguments(name, &params, args, kwargs, pos)?;
        self.emit(Op::Builtin(builtin), pos);
        Ok(())
    }
}

/// Checks and compiles a parsed program.
pub fn compile(program: &Program) -> Result<Compiled, CompileError> {
    let mut units = vec![Unit {
        kind: Kind::Function,
        name: &program.name,
        params: &[],
        body: &program.body,
        pos: program.pos,
    }];
    collect_units(&program.body, &mut units);
    let mut pool = Pool {
        consts: Vec::new(),
        globals: HashMap::new(),
        units: HashMap::new(),
    };
    for (i, u) in units.iter().enumerate().skip(1) {
        if builtins::lookup(u.name).is_some() {
            return Err(compile_error(
                u.pos,
                format!("`{}` is the name of a built-in function", u.name),
            ));
        }
        let index = u16::try_from(i)
            .map_err(|_| compile_error(u.pos, "more than 65535 functions".into()))?;
        if pool
            .units
            .insert(u.name.to_owned(), (index, u.kind, u.params.to_vec()))
            .is_some()
        {
            return Err(compile_error(
                u.pos,
                format!("`{}` is defined twice", u.name),
            ));
        }
    }
    // Globals: every name the program's own body assigns (the first scope level, qualifier
    // or not), and every name assigned with `global` anywhere.
    let mut globals = Vec::new();
    for (n, u) in units.iter().enumerate() {
        let mut assigned = Vec::new();
        assignments(u.body, &mut assigned);
        for (scope, name) in assigned {
            if (n == 0 || scope == Scope::Global) && !pool.globals.contains_key(name) {
                pool.globals.insert(name.to_owned(), globals.len() as u32);
                globals.push(name.to_owned());
            }
        }
    }
    let mut funcs = Vec::new();
    for (n, u) in units.iter().enumerate() {
        let mut assigned = Vec::new();
        assignments(u.body, &mut assigned);
        let params: Vec<String> = u.params.iter().map(|p| p.name.clone()).collect();
        let mut declared_local: Vec<String> = params.clone();
        let mut locals: Vec<String> = params.clone();
        if n > 0 {
            for (scope, name) in &assigned {
                let local = match scope {
                    Scope::Local => {
                        declared_local.push((*name).to_owned());
                        true
                    }
                    Scope::Free => !pool.globals.contains_key(*name),
                    Scope::Global => false,
                };
                if local && !locals.iter().any(|l| l == name) {
                    locals.push((*name).to_owned());
                }
            }
        }
        let mut fc = FnCompiler {
            pool: &mut pool,
            declared_local,
            locals,
            code: Vec::new(),
            pos: Vec::new(),
            loops: Vec::new(),
        };
        fc.block(u.body)?;
        let k = fc.pool.constant(Value::None);
        fc.emit(Op::Const(k), u.pos);
        fc.emit(Op::Return, u.pos);
        funcs.push(Func {
            params: u.params.len() as u16,
            locals: fc.locals,
            code: fc.code,
            pos: fc.pos,
        });
    }
    Ok(Compiled {
        name: program.name.clone(),
        secondary: program.secondary,
        funcs,
        consts: pool.consts,
        globals,
    })
}

#[derive(Debug, Clone, Copy)]
struct Frame {
    func: u16,
    pc: u32,
    base: u32,
}

#[derive(Debug, Default)]
struct Thread {
    frames: Vec<Frame>,
    stack: Vec<Value>,
    wait: Wait,
    critical: u32,
    generation: u32,
}

/// How a tick ended for the program.
#[derive(Debug, Clone, PartialEq)]
pub enum TickOutcome {
    Running,
    /// The program's main function returned, or ran `halt`.
    Finished,
    /// A runtime error: the program stops.
    Failed(RuntimeError),
}

/// A running program.
#[derive(Debug)]
pub struct Runtime {
    program: Arc<Compiled>,
    globals: Vec<Value>,
    threads: Vec<Thread>,
    critical_owner: Option<usize>,
    robot: RobotState,
    meter: Meter,
    limits: Limits,
    /// Frames in a row in which the program wanted more than its budget.
    behind: u32,
    /// Instructions run in the last tick (for tests and the log).
    last_tick_work: u32,
    halted: bool,
}

impl Runtime {
    /// The program at its first line, the TCP at the flange.
    pub fn start(program: Arc<Compiled>) -> Self {
        Runtime::with_limits(program, Limits::default())
    }

    /// The program with other per-tick limits (tests).
    pub fn with_limits(program: Arc<Compiled>, limits: Limits) -> Self {
        let mut main = Thread::default();
        let n = program.funcs[0].locals.len();
        main.stack.extend(std::iter::repeat_n(Value::None, n));
        main.frames.push(Frame {
            func: 0,
            pc: 0,
            base: 0,
        });
        Runtime {
            globals: vec![Value::None; program.globals.len()],
            program,
            threads: vec![main],
            critical_owner: None,
            robot: RobotState::default(),
            meter: Meter::default(),
            limits,
            behind: 0,
            last_tick_work: 0,
            halted: false,
        }
    }

    /// The program's name.
    pub fn name(&self) -> &str {
        self.program.name()
    }

    /// Whether it is a secondary (`sec`) program.
    pub fn is_secondary(&self) -> bool {
        self.program.secondary
    }

    /// The active TCP (`set_tcp`), flange frame, mm.
    pub fn tcp(&self) -> Isometry3<f64> {
        self.robot.tcp
    }

    /// The RTDE watchdog the program set, if any.
    pub fn watchdog(&self) -> Option<&Watchdog> {
        self.robot.watchdog.as_ref()
    }

    /// Whether `rtde_set_watchdog` ran since the last call (the watchdog counts from then).
    pub fn take_watchdog_set(&mut self) -> bool {
        std::mem::take(&mut self.robot.watchdog_set)
    }

    /// The `textmsg` texts since the last call (at most [`super::call::MAX_MESSAGES`] a tick;
    /// how many more were dropped).
    pub fn take_messages(&mut self) -> (Vec<String>, usize) {
        (
            std::mem::take(&mut self.robot.messages),
            std::mem::take(&mut self.robot.messages_dropped),
        )
    }

    /// Whether the program asked for a protective stop (`protective_stop()`).
    pub fn take_protective_stop(&mut self) -> bool {
        std::mem::take(&mut self.robot.protective_stop)
    }

    /// Bytes of strings and lists the program holds.
    pub fn heap_bytes(&self) -> usize {
        self.meter.held()
    }

    /// Instructions the program ran in its last tick.
    pub fn last_tick_work(&self) -> u32 {
        self.last_tick_work
    }

    /// The program stops (watchdog, dashboard, a new program): its motion stops.
    pub fn halt(&mut self, cell: &mut VirtualCell) {
        self.robot.planner.halt(cell);
        for t in &mut self.threads {
            t.wait = Wait::Done;
        }
    }

    /// The program pauses: its motion stops, its threads wait.
    pub fn halt_motion(&mut self, cell: &mut VirtualCell) {
        self.robot.planner.halt(cell);
    }

    /// One controller tick: the threads see `sample` (motions over, the robot at rest, the
    /// time) and run until each waits again, within the program's budget.
    pub fn tick(
        &mut self,
        sample: &Sample,
        regs: &mut RegisterFile,
        cell: &mut VirtualCell,
    ) -> TickOutcome {
        for i in 0..self.threads.len() {
            let ready = match self.threads[i].wait {
                Wait::Ready | Wait::Tick => true,
                Wait::Until(t) => sample.time_s + 1e-9 >= t,
                Wait::Motion(id) => {
                    let over = sample.motion.is_over(id);
                    if over {
                        self.robot.planner.motion_over(id);
                    }
                    over
                }
                Wait::Still => sample.motion.executing.is_none(),
                Wait::Join { slot, generation } => {
                    let t = &self.threads[slot as usize];
                    t.generation != generation || t.wait == Wait::Done
                }
                Wait::Done => false,
            };
            if ready {
                self.threads[i].wait = Wait::Ready;
            }
        }
        let program = Arc::clone(&self.program);
        let secondary = program.secondary;
        let mut budget = self.limits.program_budget;
        let mut starved = false;
        let mut i = 0;
        while i < self.threads.len() {
            if self.critical_owner.is_some_and(|o| o != i) {
                i += 1;
                continue;
            }
            if self.threads[i].wait == Wait::Ready {
                if budget == 0 {
                    starved = true;
                    break;
                }
                let slice = if secondary {
                    budget
                } else {
                    self.limits.thread_slice.min(budget)
                };
                match self.run_thread(i, &program, sample, regs, cell, slice) {
                    Ok(used) => budget = budget.saturating_sub(used),
                    Err(e) => {
                        self.halt(cell);
                        return TickOutcome::Failed(e);
                    }
                }
                if self.halted {
                    self.halt(cell);
                    return TickOutcome::Finished;
                }
            }
            i += 1;
        }
        self.last_tick_work = self.limits.program_budget - budget;
        if secondary && self.threads[0].wait != Wait::Done {
            // A secondary program runs to its end within one frame.
            self.halt(cell);
            return TickOutcome::Failed(RuntimeError {
                line: 0,
                column: 0,
                text: TOO_MUCH_BEHIND.into(),
            });
        }
        if starved || budget == 0 {
            self.behind += 1;
            if self.behind >= self.limits.behind_frames {
                self.halt(cell);
                return TickOutcome::Failed(RuntimeError {
                    line: 0,
                    column: 0,
                    text: TOO_MUCH_BEHIND.into(),
                });
            }
        } else {
            self.behind = 0;
        }
        if self.threads[0].wait == Wait::Done {
            self.halt(cell);
            return TickOutcome::Finished;
        }
        TickOutcome::Running
    }

    fn new_thread(&mut self, func: u16) -> Option<Value> {
        let slot = match self.threads.iter().position(|t| t.wait == Wait::Done) {
            Some(s) if s != 0 => s,
            _ if self.threads.len() >= MAX_THREADS => return None,
            _ => {
                self.threads.push(Thread::default());
                self.threads.len() - 1
            }
        };
        let t = &mut self.threads[slot];
        t.generation = t.generation.wrapping_add(1);
        t.frames.clear();
        t.stack.clear();
        t.critical = 0;
        t.wait = Wait::Ready;
        let n = self.program.funcs[usize::from(func)].locals.len();
        t.stack.extend(std::iter::repeat_n(Value::None, n));
        t.frames.push(Frame {
            func,
            pc: 0,
            base: 0,
        });
        Some(Value::Thread {
            slot: slot as u32,
            generation: t.generation,
        })
    }

    fn end_thread(&mut self, slot: usize, killed: bool, cell: &mut VirtualCell) {
        self.robot.planner.thread_ended(slot, killed, cell);
        if self.critical_owner == Some(slot) {
            self.critical_owner = None;
        }
    }

    /// Runs thread `i` for at most `slice` instructions; the instructions it used.
    fn run_thread(
        &mut self,
        i: usize,
        program: &Compiled,
        sample: &Sample,
        regs: &mut RegisterFile,
        cell: &mut VirtualCell,
        slice: u32,
    ) -> Result<u32, RuntimeError> {
        let mut t = std::mem::take(&mut self.threads[i]);
        let mut used = 0;
        let result = self.execute(i, &mut t, program, sample, regs, cell, slice, &mut used);
        let done = t.wait == Wait::Done;
        self.threads[i] = t;
        if done {
            self.end_thread(i, false, cell);
        }
        result.map(|()| used)
    }

    #[allow(clippy::too_many_lines, clippy::too_many_arguments)]
    fn execute(
        &mut self,
        me: usize,
        t: &mut Thread,
        program: &Compiled,
        sample: &Sample,
        regs: &mut RegisterFile,
        cell: &mut VirtualCell,
        slice: u32,
        used: &mut u32,
    ) -> Result<(), RuntimeError> {
        loop {
            if *used >= slice {
                // Its time slice is used up: on in the next frame.
                t.wait = Wait::Tick;
                return Ok(());
            }
            let Some(frame) = t.frames.last_mut() else {
                t.wait = Wait::Done;
                return Ok(());
            };
            let func = &program.funcs[usize::from(frame.func)];
            let pc = frame.pc as usize;
            let base = frame.base as usize;
            let (Some(op), Some(pos)) = (func.code.get(pc).copied(), func.pos.get(pc).copied())
            else {
                t.wait = Wait::Done;
                return Ok(());
            };
            frame.pc += 1;
            *used += 1;
            let err = |text: String| RuntimeError {
                line: pos.line,
                column: pos.column,
                text,
            };
            if t.stack.len() > MAX_STACK {
                return Err(err(format!(
                    "runtime error: the thread's stack holds more than {MAX_STACK} values"
                )));
            }
            let meter = &self.meter;
            let stack = &mut t.stack;
            match op {
                Op::Const(k) => stack.push(program.consts[k as usize].clone()),
                Op::LoadLocal(s) => {
                    let v = stack[base + usize::from(s)].clone();
                    if v == Value::None {
                        return Err(err(format!(
                            "runtime error: variable `{}` is read before it is assigned",
                            func.locals[usize::from(s)]
                        )));
                    }
                    *used += v.cost() - 1;
                    stack.push(v);
                }
                Op::StoreLocal(s) => {
                    let v = pop(stack);
                    stack[base + usize::from(s)] = v;
                }
                Op::LoadGlobal(g) => {
                    let v = self.globals[g as usize].clone();
                    if v == Value::None {
                        return Err(err(format!(
                            "runtime error: global variable `{}` is read before it is assigned",
                            program.globals[g as usize]
                        )));
                    }
                    stack.push(v);
                }
                Op::StoreGlobal(g) => self.globals[g as usize] = pop(stack),
                Op::StoreIndexLocal(s, n) => {
                    let v = pop(stack);
                    let first = stack.len() - usize::from(n);
                    let indices: Vec<Value> = stack.drain(first..).collect();
                    let slot = &mut stack[base + usize::from(s)];
                    *used += slot.cost();
                    value::set_index(slot, &indices, v, meter).map_err(err)?;
                }
                Op::StoreIndexGlobal(g, n) => {
                    let v = pop(stack);
                    let first = stack.len() - usize::from(n);
                    let indices: Vec<Value> = stack.drain(first..).collect();
                    let slot = &mut self.globals[g as usize];
                    *used += slot.cost();
                    value::set_index(slot, &indices, v, meter).map_err(err)?;
                }
                Op::MakeList(n) => {
                    let first = stack.len() - n as usize;
                    let items: Vec<Value> = stack.drain(first..).collect();
                    *used += n / 8;
                    let list = Value::list(items, meter).map_err(err)?;
                    stack.push(list);
                }
                Op::MakePose => {
                    let first = stack.len() - 6;
                    let mut pose = [0.0; 6];
                    for (k, v) in stack[first..].iter().enumerate() {
                        pose[k] = v.number().ok_or_else(|| {
                            err(format!(
                                "type error: a pose element is a {}, not a number",
                                v.type_name()
                            ))
                        })?;
                    }
                    stack.truncate(first);
                    stack.push(Value::Pose(pose));
                }
                Op::Index => {
                    let index = pop(stack);
                    let of = pop(stack);
                    stack.push(value::index(&of, &index).map_err(err)?);
                }
                Op::Neg => {
                    let v = pop(stack);
                    *used += v.cost() - 1;
                    stack.push(value::negate(&v, meter).map_err(err)?);
                }
                Op::Not => match pop(stack) {
                    Value::Bool(b) => stack.push(Value::Bool(!b)),
                    other => {
                        return Err(err(format!(
                            "type error: `not` of a {}, not a bool",
                            other.type_name()
                        )));
                    }
                },
                Op::Bin(op) => {
                    let b = pop(stack);
                    let a = pop(stack);
                    *used += a.cost().max(b.cost()) - 1;
                    stack.push(value::binary(op, &a, &b, meter).map_err(err)?);
                }
                Op::Jump(to) => {
                    if let Some(f) = t.frames.last_mut() {
                        f.pc = to;
                    }
                }
                Op::JumpIfFalse(to) => match pop(stack) {
                    Value::Bool(true) => {}
                    Value::Bool(false) => {
                        if let Some(f) = t.frames.last_mut() {
                            f.pc = to;
                        }
                    }
                    other => {
                        return Err(err(format!(
                            "type error: the condition is a {}, not a bool",
                            other.type_name()
                        )));
                    }
                },
                Op::Call(f) => {
                    if t.frames.len() >= MAX_CALL_DEPTH {
                        return Err(err(
                            "runtime error: functions call each other too deep".into()
                        ));
                    }
                    let callee = &program.funcs[usize::from(f)];
                    let base = stack.len() - usize::from(callee.params);
                    stack.extend(std::iter::repeat_n(
                        Value::None,
                        callee.locals.len() - usize::from(callee.params),
                    ));
                    t.frames.push(Frame {
                        func: f,
                        pc: 0,
                        base: base as u32,
                    });
                }
                Op::Return => {
                    let v = pop(stack);
                    if let Some(f) = t.frames.pop() {
                        stack.truncate(f.base as usize);
                    }
                    if t.frames.is_empty() {
                        t.wait = Wait::Done;
                        return Ok(());
                    }
                    stack.push(v);
                }
                Op::Pop => {
                    pop(stack);
                }
                Op::Halt => {
                    self.halted = true;
                    t.wait = Wait::Done;
                    return Ok(());
                }
                Op::Builtin(b) => {
                    let n = builtins::params(b).len();
                    let first = stack.len() - n;
                    let args: Vec<Value> = stack.drain(first..).collect();
                    *used += args.iter().map(Value::cost).sum::<u32>();
                    let mut cx = Ctx {
                        regs: &mut *regs,
                        cell: &mut *cell,
                        sample,
                        robot: &mut self.robot,
                        thread: me,
                        meter,
                    };
                    match builtins::call(b, &args, &mut cx).map_err(err)? {
                        Outcome::Value(v) => t.stack.push(v),
                        Outcome::Block(v, wait) => {
                            if program.secondary {
                                // A secondary program cannot wait (UR script manual,
                                // "Secondary Program Limitations").
                                return Err(err(TOO_MUCH_BEHIND.into()));
                            }
                            t.stack.push(v);
                            t.wait = wait;
                            return Ok(());
                        }
                    }
                }
                Op::Run(f) => {
                    let handle = self.new_thread(f).ok_or_else(|| {
                        err(format!("runtime error: more than {MAX_THREADS} threads"))
                    })?;
                    t.stack.push(handle);
                }
                Op::Kill => match pop(stack) {
                    Value::Thread { slot, generation } => {
                        let slot = slot as usize;
                        if slot == me {
                            t.wait = Wait::Done;
                            return Ok(());
                        }
                        let target = &mut self.threads[slot];
                        if target.generation == generation && target.wait != Wait::Done {
                            target.wait = Wait::Done;
                            target.frames.clear();
                            target.stack.clear();
                            self.end_thread(slot, true, cell);
                        }
                    }
                    // `kill` of a handle variable still at its initial 0 (URCL kills
                    // `thread_trajectory` before it ever ran) does nothing.
                    Value::Int(0) => {}
                    other => {
                        return Err(err(format!(
                            "type error: `kill` of a {}, not a thread",
                            other.type_name()
                        )));
                    }
                },
                Op::Join => match pop(stack) {
                    Value::Thread { slot, generation } => {
                        if slot as usize == me {
                            return Err(err("runtime error: a thread cannot join itself".into()));
                        }
                        t.wait = Wait::Join { slot, generation };
                        return Ok(());
                    }
                    Value::Int(0) => {}
                    other => {
                        return Err(err(format!(
                            "type error: `join` of a {}, not a thread",
                            other.type_name()
                        )));
                    }
                },
                Op::Critical(true) => {
                    t.critical += 1;
                    self.critical_owner = Some(me);
                }
                Op::Critical(false) => {
                    t.critical = t.critical.saturating_sub(1);
                    if t.critical == 0 && self.critical_owner == Some(me) {
                        self.critical_owner = None;
                    }
                }
            }
        }
    }
}

fn pop(stack: &mut Vec<Value>) -> Value {
    stack.pop().unwrap_or(Value::None)
}
