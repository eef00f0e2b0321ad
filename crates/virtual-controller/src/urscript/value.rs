//! URScript values and their arithmetic, with the memory a program may hold bounded.
//!
//! Numbers, booleans and poses are plain values; strings and lists live on a heap whose size a
//! running program's [`Meter`] counts: every string or list a program makes is charged to it
//! and released when the last copy goes, and one that would take the program over its
//! allowance is a runtime error instead of memory taken from the controller (a loop of
//! `str_cat(s, s)` or of copies of a long list cannot grow the process). A real controller
//! allocates nothing while a program runs ("Runtime dynamic heap allocations are not allowed
//! due to the real-time nature of URScript", UR's forum post on variable-length lists, 5.15).
//!
//! Lists hold numbers, booleans or poses, all of one kind (UR: "List can hold only one type of
//! value"); ints and floats mix as numbers.

use std::fmt::Write as _;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use super::Fault;
use super::parser::BinOp;

/// The heap a running program may hold, bytes.
pub const HEAP_BYTES: usize = 16 << 20;

/// The longest list a program can make.
pub const MAX_LIST: usize = 10_000;

/// Counts the bytes of the strings and lists of one running program.
#[derive(Debug, Clone, Default)]
pub struct Meter(Arc<AtomicUsize>);

impl Meter {
    /// Bytes held now.
    pub fn held(&self) -> usize {
        self.0.load(Ordering::Relaxed)
    }

    fn charge(&self, bytes: usize) -> Result<Charge, Fault> {
        let held = self.0.fetch_add(bytes, Ordering::Relaxed);
        if held.saturating_add(bytes) > HEAP_BYTES {
            self.0.fetch_sub(bytes, Ordering::Relaxed);
            return Err(format!(
                "runtime error: out of memory: the program holds {} KB of strings and lists, \
                 {} KB more would pass the controller's {} MB",
                held / 1024,
                bytes.div_ceil(1024),
                HEAP_BYTES >> 20
            ));
        }
        Ok(Charge {
            meter: Some(self.clone()),
            bytes,
        })
    }
}

/// The bytes one string or list holds on its program's meter, given back when it goes.
#[derive(Debug)]
struct Charge {
    /// None for the program's constants, which the program text already bounds.
    meter: Option<Meter>,
    bytes: usize,
}

impl Drop for Charge {
    fn drop(&mut self) {
        if let Some(m) = &self.meter {
            m.0.fetch_sub(self.bytes, Ordering::Relaxed);
        }
    }
}

/// A string value.
#[derive(Debug)]
pub struct Text {
    pub text: String,
    _charge: Charge,
}

/// A list value.
#[derive(Debug)]
pub struct Items {
    pub items: Vec<Value>,
    _charge: Charge,
}

/// A URScript value.
#[derive(Debug, Clone)]
pub enum Value {
    None,
    Bool(bool),
    Int(i64),
    Float(f64),
    Str(Arc<Text>),
    List(Arc<Items>),
    Pose([f64; 6]),
    Thread { slot: u32, generation: u32 },
}

impl PartialEq for Value {
    fn eq(&self, other: &Self) -> bool {
        use Value as V;
        match (self, other) {
            (V::None, V::None) => true,
            (V::Bool(a), V::Bool(b)) => a == b,
            (V::Int(a), V::Int(b)) => a == b,
            (V::Float(a), V::Float(b)) => a == b,
            (V::Int(a), V::Float(b)) | (V::Float(b), V::Int(a)) => (*a as f64) == *b,
            (V::Str(a), V::Str(b)) => a.text == b.text,
            (V::List(a), V::List(b)) => a.items == b.items,
            (V::Pose(a), V::Pose(b)) => a == b,
            (
                V::Thread { slot, generation },
                V::Thread {
                    slot: s,
                    generation: g,
                },
            ) => slot == s && generation == g,
            _ => false,
        }
    }
}

const VALUE_BYTES: usize = std::mem::size_of::<Value>();

impl Value {
    pub fn type_name(&self) -> &'static str {
        match self {
            Value::None => "none",
            Value::Bool(_) => "bool",
            Value::Int(_) => "int",
            Value::Float(_) => "float",
            Value::Str(_) => "string",
            Value::List(_) => "list",
            Value::Pose(_) => "pose",
            Value::Thread { .. } => "thread",
        }
    }

    /// An int or float as f64.
    pub fn number(&self) -> Option<f64> {
        match self {
            Value::Int(v) => Some(*v as f64),
            Value::Float(v) => Some(*v),
            _ => None,
        }
    }

    /// A string made by the program, charged to `meter`.
    pub fn string(text: String, meter: &Meter) -> Result<Value, Fault> {
        let charge = meter.charge(text.len())?;
        Ok(Value::Str(Arc::new(Text {
            text,
            _charge: charge,
        })))
    }

    /// A string of the program's text (a literal): not charged.
    pub fn constant_string(text: &str) -> Value {
        Value::Str(Arc::new(Text {
            text: text.to_owned(),
            _charge: Charge {
                meter: None,
                bytes: 0,
            },
        }))
    }

    /// A list made by the program, charged to `meter`; its items must be of one kind.
    pub fn list(items: Vec<Value>, meter: &Meter) -> Result<Value, Fault> {
        check_items(&items)?;
        let charge = meter.charge(items.len() * VALUE_BYTES)?;
        Ok(Value::List(Arc::new(Items {
            items,
            _charge: charge,
        })))
    }

    /// A list of floats (for built-ins that give joint positions, speeds, ...).
    pub fn numbers(values: &[f64], meter: &Meter) -> Result<Value, Fault> {
        Value::list(values.iter().map(|x| Value::Float(*x)).collect(), meter)
    }

    /// The items of a list of numbers, as f64.
    pub fn as_numbers(&self) -> Option<Vec<f64>> {
        match self {
            Value::List(l) => l.items.iter().map(Value::number).collect(),
            _ => None,
        }
    }

    /// A pose, or a list of six numbers, as six numbers.
    pub fn pose6(&self) -> Option<[f64; 6]> {
        match self {
            Value::Pose(p) => Some(*p),
            _ => {
                let v = self.as_numbers()?;
                v.try_into().ok()
            }
        }
    }

    /// The string's text, if this is a string.
    pub fn as_str(&self) -> Option<&str> {
        match self {
            Value::Str(s) => Some(&s.text),
            _ => None,
        }
    }

    /// How much work an operation on this value is, in instructions (for the tick budget).
    pub fn cost(&self) -> u32 {
        match self {
            Value::List(l) => 1 + (l.items.len() / 8) as u32,
            Value::Str(s) => 1 + (s.text.len() / 64) as u32,
            _ => 1,
        }
    }
}

fn kind_of(v: &Value) -> Option<u8> {
    match v {
        Value::Int(_) | Value::Float(_) => Some(0),
        Value::Bool(_) => Some(1),
        Value::Pose(_) => Some(2),
        _ => None,
    }
}

fn check_items(items: &[Value]) -> Result<(), Fault> {
    if items.len() > MAX_LIST {
        return Err(format!(
            "runtime error: a list of {} items (the virtual controller's lists hold at most {MAX_LIST})",
            items.len()
        ));
    }
    let mut kind = None;
    for v in items {
        let Some(k) = kind_of(v) else {
            return Err(format!(
                "type error: a list item is a {}: lists hold numbers, bools or poses",
                v.type_name()
            ));
        };
        if kind.is_some_and(|first| first != k) {
            return Err(format!(
                "type error: a list of {} and {}: a list holds one type of value",
                items[0].type_name(),
                v.type_name()
            ));
        }
        kind = Some(k);
    }
    Ok(())
}

/// `of[index]`.
pub fn index(of: &Value, index: &Value) -> Result<Value, Fault> {
    let Value::Int(k) = index else {
        return Err(format!(
            "type error: an index is a {}, not an int",
            index.type_name()
        ));
    };
    let (len, item) = match of {
        Value::List(l) => (
            l.items.len(),
            usize::try_from(*k)
                .ok()
                .and_then(|k| l.items.get(k).cloned()),
        ),
        Value::Pose(p) => (
            6,
            usize::try_from(*k)
                .ok()
                .and_then(|k| p.get(k))
                .map(|x| Value::Float(*x)),
        ),
        other => {
            return Err(format!(
                "type error: a {} cannot be indexed",
                other.type_name()
            ));
        }
    };
    item.ok_or_else(|| {
        format!(
            "runtime error: index {k} out of range (0 to {})",
            len as i64 - 1
        )
    })
}

/// `target[indices...] = value`, in place where the list is not shared.
pub fn set_index(
    target: &mut Value,
    indices: &[Value],
    value: Value,
    meter: &Meter,
) -> Result<(), Fault> {
    let Some((first, rest)) = indices.split_first() else {
        *target = value;
        return Ok(());
    };
    let Value::Int(k) = first else {
        return Err(format!(
            "type error: an index is a {}, not an int",
            first.type_name()
        ));
    };
    let out_of_range = |len: usize| {
        format!(
            "runtime error: index {k} out of range (0 to {})",
            len as i64 - 1
        )
    };
    match target {
        Value::Pose(p) => {
            let i = usize::try_from(*k)
                .ok()
                .filter(|i| *i < 6)
                .ok_or_else(|| out_of_range(6))?;
            if !rest.is_empty() {
                return Err("type error: a pose element cannot be indexed".into());
            }
            p[i] = value.number().ok_or_else(|| {
                format!(
                    "type error: a pose element is a number, not a {}",
                    value.type_name()
                )
            })?;
            Ok(())
        }
        Value::List(l) => {
            let len = l.items.len();
            let i = usize::try_from(*k)
                .ok()
                .filter(|i| *i < len)
                .ok_or_else(|| out_of_range(len))?;
            if Arc::get_mut(l).is_none() {
                // Shared with another variable: this one gets its own copy.
                let copy = Value::list(l.items.clone(), meter)?;
                *target = copy;
            }
            let Value::List(l) = target else {
                return Err("runtime error: the list is gone".into());
            };
            let Some(items) = Arc::get_mut(l) else {
                return Err("runtime error: the list is shared".into());
            };
            let slot = &mut items.items[i];
            if rest.is_empty() && kind_of(slot) != kind_of(&value) {
                return Err(format!(
                    "type error: a {} into a list of {}",
                    value.type_name(),
                    slot.type_name()
                ));
            }
            set_index(slot, rest, value, meter)
        }
        other => Err(format!(
            "type error: a {} cannot be indexed",
            other.type_name()
        )),
    }
}

fn op_text(op: BinOp) -> &'static str {
    use BinOp as B;
    match op {
        B::Add => "+",
        B::Sub => "-",
        B::Mul => "*",
        B::Div => "/",
        B::Mod => "%",
        B::Eq => "==",
        B::Ne => "!=",
        B::Lt => "<",
        B::Le => "<=",
        B::Gt => ">",
        B::Ge => ">=",
        B::And => "and",
        B::Or => "or",
        B::Xor => "xor",
    }
}

/// `-v`.
pub fn negate(v: &Value, meter: &Meter) -> Result<Value, Fault> {
    Ok(match v {
        Value::Int(x) => Value::Int(
            x.checked_neg()
                .ok_or_else(|| format!("runtime error: -({x}) is out of the int range"))?,
        ),
        Value::Float(x) => Value::Float(-x),
        Value::Pose(p) => Value::Pose(p.map(|x| -x)),
        Value::List(l) => Value::list(
            l.items
                .iter()
                .map(|x| negate(x, meter))
                .collect::<Result<_, _>>()?,
            meter,
        )?,
        other => {
            return Err(format!("type error: cannot negate a {}", other.type_name()));
        }
    })
}

/// An arithmetic operation on two ints, or `None` when it is not one.
fn int_op(op: BinOp, x: i64, y: i64) -> Option<Result<Value, Fault>> {
    use BinOp as B;
    let overflow = || {
        format!(
            "runtime error: {x} {} {y} is out of the int range",
            op_text(op)
        )
    };
    Some(match op {
        B::Add => x.checked_add(y).map(Value::Int).ok_or_else(overflow),
        B::Sub => x.checked_sub(y).map(Value::Int).ok_or_else(overflow),
        B::Mul => x.checked_mul(y).map(Value::Int).ok_or_else(overflow),
        B::Mod => {
            if y == 0 {
                Err("runtime error: modulo by zero".into())
            } else {
                // checked: the least int modulo -1 overflows in two's complement.
                x.checked_rem_euclid(y).map(Value::Int).ok_or_else(overflow)
            }
        }
        _ => return None,
    })
}

fn float_op(op: BinOp, x: f64, y: f64) -> Result<Value, Fault> {
    use BinOp as B;
    Ok(match op {
        B::Add => Value::Float(x + y),
        B::Sub => Value::Float(x - y),
        B::Mul => Value::Float(x * y),
        // Int / int is a float (URCL divides ints by its int multiplier to get floats).
        B::Div => {
            if y == 0.0 {
                return Err("runtime error: division by zero".into());
            }
            Value::Float(x / y)
        }
        B::Mod => {
            if y == 0.0 {
                return Err("runtime error: modulo by zero".into());
            }
            Value::Float(x.rem_euclid(y))
        }
        B::Eq => Value::Bool(x == y),
        B::Ne => Value::Bool(x != y),
        B::Lt => Value::Bool(x < y),
        B::Le => Value::Bool(x <= y),
        B::Gt => Value::Bool(x > y),
        B::Ge => Value::Bool(x >= y),
        B::And | B::Or | B::Xor => return Err("type error: a number is not a bool".into()),
    })
}

/// A binary operation; the error text when the types do not allow it.
pub fn binary(op: BinOp, a: &Value, b: &Value, meter: &Meter) -> Result<Value, Fault> {
    use BinOp as B;
    let mismatch = || {
        format!(
            "type error: {} {} {}",
            a.type_name(),
            op_text(op),
            b.type_name()
        )
    };
    match (op, a, b) {
        (B::And, Value::Bool(x), Value::Bool(y)) => return Ok(Value::Bool(*x && *y)),
        (B::Or, Value::Bool(x), Value::Bool(y)) => return Ok(Value::Bool(*x || *y)),
        (B::Xor, Value::Bool(x), Value::Bool(y)) => return Ok(Value::Bool(*x != *y)),
        (B::And | B::Or | B::Xor, _, _) => return Err(mismatch()),
        (B::Eq, _, _) => return Ok(Value::Bool(equal(a, b)?)),
        (B::Ne, _, _) => return Ok(Value::Bool(!equal(a, b)?)),
        _ => {}
    }
    match (a, b) {
        (Value::Int(x), Value::Int(y)) => {
            if let Some(v) = int_op(op, *x, *y) {
                return v;
            }
            float_op(op, *x as f64, *y as f64)
        }
        (Value::Int(_) | Value::Float(_), Value::Int(_) | Value::Float(_)) => {
            let (Some(x), Some(y)) = (a.number(), b.number()) else {
                return Err(mismatch());
            };
            float_op(op, x, y)
        }
        // Elementwise on lists (URCL's spline coefficients: `(-3 * start_q + end_q * 3) /
        // pow(time, 2)`), a number with every item.
        (Value::List(x), Value::List(y)) if matches!(op, B::Add | B::Sub | B::Mul | B::Div) => {
            if x.items.len() != y.items.len() {
                return Err(format!(
                    "type error: lists of {} and {} items {} each other",
                    x.items.len(),
                    y.items.len(),
                    op_text(op)
                ));
            }
            let items = x
                .items
                .iter()
                .zip(&y.items)
                .map(|(p, q)| scalar(op, p, q))
                .collect::<Result<_, _>>()?;
            Value::list(items, meter)
        }
        (Value::List(x), Value::Int(_) | Value::Float(_))
            if matches!(op, B::Add | B::Sub | B::Mul | B::Div) =>
        {
            let items = x
                .items
                .iter()
                .map(|p| scalar(op, p, b))
                .collect::<Result<_, _>>()?;
            Value::list(items, meter)
        }
        (Value::Int(_) | Value::Float(_), Value::List(y))
            if matches!(op, B::Add | B::Sub | B::Mul) =>
        {
            let items = y
                .items
                .iter()
                .map(|q| scalar(op, a, q))
                .collect::<Result<_, _>>()?;
            Value::list(items, meter)
        }
        // String concatenation with `+` is not URScript (it has `str_cat`).
        _ => Err(mismatch()),
    }
}

fn scalar(op: BinOp, a: &Value, b: &Value) -> Result<Value, Fault> {
    match (a, b) {
        (Value::Int(x), Value::Int(y)) => {
            if let Some(v) = int_op(op, *x, *y) {
                return v;
            }
            float_op(op, *x as f64, *y as f64)
        }
        _ => match (a.number(), b.number()) {
            (Some(x), Some(y)) => float_op(op, x, y),
            _ => Err(format!(
                "type error: {} {} {}",
                a.type_name(),
                op_text(op),
                b.type_name()
            )),
        },
    }
}

/// `a == b` for values that can be compared.
fn equal(a: &Value, b: &Value) -> Result<bool, Fault> {
    Ok(match (a, b) {
        (Value::Int(_) | Value::Float(_), Value::Int(_) | Value::Float(_))
        | (Value::Bool(_), Value::Bool(_))
        | (Value::Str(_), Value::Str(_))
        | (Value::Pose(_), Value::Pose(_))
        | (Value::List(_), Value::List(_))
        | (Value::Thread { .. }, Value::Thread { .. }) => a == b,
        // A thread handle compares with the int a program initialised its variable with
        // (`if thrd == 0:`, as SDU's ur_rtde control script does).
        (Value::Thread { .. }, Value::Int(_)) | (Value::Int(_), Value::Thread { .. }) => false,
        _ => {
            return Err(format!(
                "type error: {} == {}",
                a.type_name(),
                b.type_name()
            ));
        }
    })
}

/// How a value prints (`textmsg`, `to_str`, `str_cat`).
pub fn text(v: &Value) -> String {
    let mut out = String::new();
    write_text(&mut out, v);
    out
}

fn write_text(out: &mut String, v: &Value) {
    match v {
        Value::None => out.push_str("None"),
        Value::Bool(b) => out.push_str(if *b { "True" } else { "False" }),
        Value::Int(i) => {
            let _ = write!(out, "{i}");
        }
        Value::Float(x) => write_float(out, *x),
        Value::Str(s) => out.push_str(&s.text),
        Value::List(l) => {
            out.push('[');
            for (k, x) in l.items.iter().enumerate() {
                if k > 0 {
                    out.push_str(", ");
                }
                write_text(out, x);
            }
            out.push(']');
        }
        Value::Pose(p) => {
            out.push_str("p[");
            for (k, x) in p.iter().enumerate() {
                if k > 0 {
                    out.push_str(", ");
                }
                write_float(out, *x);
            }
            out.push(']');
        }
        Value::Thread { slot, .. } => {
            let _ = write!(out, "thread {slot}");
        }
    }
}

fn write_float(out: &mut String, x: f64) {
    if x.is_finite() && x == x.trunc() && x.abs() < 1e15 {
        let _ = write!(out, "{x:.1}");
    } else {
        let _ = write!(out, "{x}");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_heap_is_given_back_when_the_last_copy_goes() {
        let meter = Meter::default();
        let a = Value::numbers(&[1.0; 100], &meter).expect("list");
        let held = meter.held();
        assert_eq!(held, 100 * VALUE_BYTES);
        let b = a.clone();
        assert_eq!(meter.held(), held, "a copy shares the list");
        drop(a);
        assert_eq!(meter.held(), held);
        drop(b);
        assert_eq!(meter.held(), 0);
    }

    #[test]
    fn a_program_cannot_take_more_than_its_heap() {
        let meter = Meter::default();
        let mut keep = Vec::new();
        let e = loop {
            match Value::string("x".repeat(1 << 20), &meter) {
                Ok(v) => keep.push(v),
                Err(e) => break e,
            }
        };
        assert!(e.contains("out of memory"), "{e}");
        assert_eq!(keep.len(), HEAP_BYTES >> 20);
    }

    #[test]
    fn the_least_int_modulo_minus_one_is_an_error_not_a_panic() {
        let m = Meter::default();
        let e =
            binary(BinOp::Mod, &Value::Int(i64::MIN), &Value::Int(-1), &m).expect_err("overflow");
        assert!(e.contains("out of the int range"), "{e}");
        assert!(binary(BinOp::Mul, &Value::Int(i64::MAX), &Value::Int(2), &m).is_err());
        assert!(negate(&Value::Int(i64::MIN), &m).is_err());
        assert_eq!(
            binary(BinOp::Mod, &Value::Int(-7), &Value::Int(3), &m),
            Ok(Value::Int(2))
        );
    }

    #[test]
    fn lists_compute_elementwise() {
        let m = Meter::default();
        let a = Value::numbers(&[1.0, 2.0, 3.0], &m).expect("list");
        let b = Value::list(vec![Value::Int(3), Value::Int(2), Value::Int(1)], &m).expect("list");
        let sum = binary(BinOp::Add, &a, &b, &m).expect("sum");
        assert_eq!(sum.as_numbers(), Some(vec![4.0, 4.0, 4.0]));
        let scaled = binary(BinOp::Mul, &Value::Int(-3), &a, &m).expect("product");
        assert_eq!(scaled.as_numbers(), Some(vec![-3.0, -6.0, -9.0]));
        let halved = binary(BinOp::Div, &a, &Value::Int(2), &m).expect("quotient");
        assert_eq!(halved.as_numbers(), Some(vec![0.5, 1.0, 1.5]));
        let short = Value::numbers(&[1.0], &m).expect("list");
        assert!(binary(BinOp::Add, &a, &short, &m).is_err());
        assert!(Value::list(vec![Value::Int(1), Value::Bool(true)], &m).is_err());
    }
}
