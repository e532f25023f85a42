//! A small, bounded reader for the pickles numpy writes into `.npy` files of object arrays.
//!
//! `np.save` / `np.savez` store an array of Python objects (a dict saved as an array, as
//! Contact-GraspNet's `np.savez(..., pred_grasps_cam=dict)` does) as a pickle of the array. This
//! module reads such pickles *without* running a Python pickle machine: it understands the
//! opcodes of pickle protocols 2 to 5 that describe plain data (None, booleans, integers, floats,
//! strings, bytes, tuples, lists, dicts, the memo) and exactly four callables, recognised by name
//! and never called:
//!
//! - `numpy.core.multiarray._reconstruct` (numpy 1) / `numpy._core.multiarray._reconstruct`
//!   (numpy 2) with `numpy.ndarray`, followed by the array's state
//!   `(version, shape, dtype, fortran_order, data)`: a numeric array (its raw bytes) or an object
//!   array (a list of objects);
//! - `numpy.dtype(type_string, align, copy)` with its state (the byte order);
//! - `numpy.core.multiarray.scalar(dtype, bytes)` (a numpy scalar, such as a `np.uint8` dict key);
//! - `_codecs.encode(text, "latin1")` (bytes as protocol 2 writes them).
//!
//! Any other callable is an error naming it. The work is linear in the input: every opcode makes
//! at most one object, and the conversion into [`Value`]s has a node budget, so shared references
//! cannot expand exponentially.

use std::collections::HashMap;

use super::ndarray::{NdArray, NumDtype, decode};
use crate::error::{Error, Result};

const FORMAT: &str = "pickle";

/// A Python value as read from a pickle.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    /// `None`.
    None,
    /// `True` / `False`.
    Bool(bool),
    /// An integer (Python `int` or numpy integer scalar) that fits `i64`.
    Int(i64),
    /// A float (Python `float` or numpy float scalar).
    Float(f64),
    /// A string.
    Str(String),
    /// Bytes.
    Bytes(Vec<u8>),
    /// A tuple or a list.
    List(Vec<Value>),
    /// A dict, its items in pickle order.
    Dict(Vec<(Value, Value)>),
    /// A numeric numpy array.
    Array(NdArray),
    /// A numpy array of objects: its shape and its items in C order.
    ObjectArray(Vec<usize>, Vec<Value>),
}

impl Value {
    /// A short name of the value's type for messages.
    pub fn type_name(&self) -> &'static str {
        match self {
            Self::None => "None",
            Self::Bool(_) => "bool",
            Self::Int(_) => "int",
            Self::Float(_) => "float",
            Self::Str(_) => "str",
            Self::Bytes(_) => "bytes",
            Self::List(_) => "list",
            Self::Dict(_) => "dict",
            Self::Array(_) => "numeric array",
            Self::ObjectArray(..) => "object array",
        }
    }
}

type Id = usize;

#[derive(Clone, Debug)]
enum Obj<'a> {
    None,
    Bool(bool),
    Int(i64),
    Float(f64),
    Str(String),
    Bytes(std::borrow::Cow<'a, [u8]>),
    Tuple(Vec<Id>),
    List(Vec<Id>),
    Dict(Vec<(Id, Id)>),
    Global(String, String),
    /// An array made by `_reconstruct`, filled by its `BUILD`.
    Array(Option<ArrayState>),
    Dtype {
        descr: String,
        little: Option<bool>,
    },
}

#[derive(Clone, Debug)]
struct ArrayState {
    shape: Vec<usize>,
    dtype: Id,
    fortran: bool,
    data: Id,
}

struct Machine<'a> {
    input: &'a [u8],
    pos: usize,
    arena: Vec<Obj<'a>>,
    stack: Vec<Id>,
    marks: Vec<usize>,
    memo: HashMap<u64, Id>,
}

fn err(msg: impl std::fmt::Display) -> Error {
    Error::parse(FORMAT, msg)
}

fn is_multiarray(module: &str) -> bool {
    matches!(module, "numpy.core.multiarray" | "numpy._core.multiarray")
}

impl<'a> Machine<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8]> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.input.len()).ok_or_else(|| {
            err(format!("truncated: {n} bytes needed at byte {}, {} left", self.pos, self.input.len() - self.pos))
        })?;
        let s = &self.input[self.pos..end];
        self.pos = end;
        Ok(s)
    }

    fn u8(&mut self) -> Result<u8> {
        Ok(self.take(1)?[0])
    }

    fn le(&mut self, n: usize) -> Result<u64> {
        let b = self.take(n)?;
        Ok(b.iter().rev().fold(0_u64, |a, &x| (a << 8) | u64::from(x)))
    }

    fn len_field(&mut self, n: usize) -> Result<usize> {
        let v = self.le(n)?;
        usize::try_from(v).map_err(|_| err(format!("length {v} at byte {} is too large", self.pos)))
    }

    fn line(&mut self) -> Result<String> {
        let rest = &self.input[self.pos..];
        let end = rest.iter().position(|&c| c == b'\n').ok_or_else(|| err("truncated: unterminated text line"))?;
        let text = std::str::from_utf8(&rest[..end]).map_err(|_| err("a GLOBAL name is not UTF-8"))?.to_owned();
        self.pos += end + 1;
        Ok(text)
    }

    fn push(&mut self, o: Obj<'a>) {
        self.arena.push(o);
        self.stack.push(self.arena.len() - 1);
    }

    fn pop(&mut self) -> Result<Id> {
        let floor = self.marks.last().copied().unwrap_or(0);
        if self.stack.len() <= floor {
            return Err(err(format!("stack underflow at byte {}", self.pos)));
        }
        self.stack.pop().ok_or_else(|| err("stack underflow"))
    }

    fn top(&self) -> Result<Id> {
        self.stack.last().copied().ok_or_else(|| err(format!("empty stack at byte {}", self.pos)))
    }

    fn pop_mark(&mut self) -> Result<Vec<Id>> {
        let m = self.marks.pop().ok_or_else(|| err(format!("no MARK before byte {}", self.pos)))?;
        Ok(self.stack.split_off(m))
    }

    fn str_of(&self, id: Id) -> Result<&str> {
        match &self.arena[id] {
            Obj::Str(s) => Ok(s),
            other => Err(err(format!("expected a string, found {}", obj_name(other)))),
        }
    }

    fn run(mut self) -> Result<(Vec<Obj<'a>>, Id)> {
        loop {
            let at = self.pos;
            let op = self.u8().map_err(|_| err("truncated: the pickle has no STOP"))?;
            match op {
                0x80 => {
                    let proto = self.u8()?;
                    if proto > 5 {
                        return Err(err(format!("pickle protocol {proto} is not supported (2 to 5 are)")));
                    }
                }
                0x95 => {
                    self.le(8)?; // FRAME: a length hint only
                }
                b'.' => {
                    let root = self.pop()?;
                    return Ok((self.arena, root));
                }
                b'(' => self.marks.push(self.stack.len()),
                b'0' => {
                    self.pop()?;
                }
                b'1' => {
                    self.pop_mark()?;
                }
                b'2' => {
                    let t = self.top()?;
                    self.stack.push(t);
                }
                b'N' => self.push(Obj::None),
                0x88 => self.push(Obj::Bool(true)),
                0x89 => self.push(Obj::Bool(false)),
                b'J' => {
                    let v = self.le(4)? as u32 as i32;
                    self.push(Obj::Int(i64::from(v)));
                }
                b'K' => {
                    let v = self.u8()?;
                    self.push(Obj::Int(i64::from(v)));
                }
                b'M' => {
                    let v = self.le(2)?;
                    self.push(Obj::Int(v as i64));
                }
                0x8a | 0x8b => {
                    let n = if op == 0x8a { usize::from(self.u8()?) } else { self.len_field(4)? };
                    let b = self.take(n)?;
                    if n > 8 {
                        return Err(err(format!("integer of {n} bytes at byte {at} does not fit 64 bits")));
                    }
                    let mut raw = [0_u8; 8];
                    raw[..n].copy_from_slice(b);
                    let v = if n == 0 {
                        0
                    } else {
                        let shift = 64 - 8 * n as u32;
                        (i64::from_le_bytes(raw) << shift) >> shift
                    };
                    self.push(Obj::Int(v));
                }
                b'G' => {
                    let b = self.take(8)?;
                    let mut raw = [0_u8; 8];
                    raw.copy_from_slice(b);
                    self.push(Obj::Float(f64::from_be_bytes(raw)));
                }
                b'X' | 0x8c | 0x8d => {
                    let n = match op {
                        b'X' => self.len_field(4)?,
                        0x8c => usize::from(self.u8()?),
                        _ => self.len_field(8)?,
                    };
                    let b = self.take(n)?;
                    let s = std::str::from_utf8(b).map_err(|_| err(format!("string at byte {at} is not UTF-8")))?;
                    self.push(Obj::Str(s.to_owned()));
                }
                b'T' | b'U' => {
                    // Python 2 `str`: bytes, read as latin-1 text (numpy loads them that way).
                    let n = if op == b'T' { self.len_field(4)? } else { usize::from(self.u8()?) };
                    let b = self.take(n)?;
                    self.push(Obj::Bytes(std::borrow::Cow::Borrowed(b)));
                }
                b'B' | b'C' | 0x8e => {
                    let n = match op {
                        b'B' => self.len_field(4)?,
                        b'C' => usize::from(self.u8()?),
                        _ => self.len_field(8)?,
                    };
                    let b = self.take(n)?;
                    self.push(Obj::Bytes(std::borrow::Cow::Borrowed(b)));
                }
                b')' => self.push(Obj::Tuple(Vec::new())),
                0x85..=0x87 => {
                    let n = usize::from(op - 0x84);
                    if self.stack.len() < n + self.marks.last().copied().unwrap_or(0) {
                        return Err(err(format!("stack underflow at byte {at}")));
                    }
                    let items = self.stack.split_off(self.stack.len() - n);
                    self.push(Obj::Tuple(items));
                }
                b't' => {
                    let items = self.pop_mark()?;
                    self.push(Obj::Tuple(items));
                }
                b']' => self.push(Obj::List(Vec::new())),
                b'l' => {
                    let items = self.pop_mark()?;
                    self.push(Obj::List(items));
                }
                b'}' => self.push(Obj::Dict(Vec::new())),
                b'd' => {
                    let items = self.pop_mark()?;
                    let pairs = pairs(&items, at)?;
                    self.push(Obj::Dict(pairs));
                }
                b'a' => {
                    let v = self.pop()?;
                    let list = self.top()?;
                    self.list_mut(list, at)?.push(v);
                }
                b'e' => {
                    let items = self.pop_mark()?;
                    let list = self.top()?;
                    self.list_mut(list, at)?.extend(items);
                }
                b's' => {
                    let v = self.pop()?;
                    let k = self.pop()?;
                    let d = self.top()?;
                    self.dict_mut(d, at)?.push((k, v));
                }
                b'u' => {
                    let items = self.pop_mark()?;
                    let new = pairs(&items, at)?;
                    let d = self.top()?;
                    self.dict_mut(d, at)?.extend(new);
                }
                b'q' | b'r' => {
                    let k = if op == b'q' { u64::from(self.u8()?) } else { self.le(4)? };
                    let t = self.top()?;
                    self.memo.insert(k, t);
                }
                0x94 => {
                    let t = self.top()?;
                    let k = self.memo.len() as u64;
                    self.memo.insert(k, t);
                }
                b'h' | b'j' => {
                    let k = if op == b'h' { u64::from(self.u8()?) } else { self.le(4)? };
                    let id = *self.memo.get(&k).ok_or_else(|| err(format!("memo key {k} at byte {at} is not set")))?;
                    self.stack.push(id);
                }
                b'c' => {
                    let module = self.line()?;
                    let name = self.line()?;
                    self.push(Obj::Global(module, name));
                }
                0x93 => {
                    let name = self.pop()?;
                    let module = self.pop()?;
                    let (module, name) = (self.str_of(module)?.to_owned(), self.str_of(name)?.to_owned());
                    self.push(Obj::Global(module, name));
                }
                b'R' => {
                    let args = self.pop()?;
                    let callable = self.pop()?;
                    let o = self.reduce(callable, args, at)?;
                    self.push(o);
                }
                b'b' => {
                    let state = self.pop()?;
                    let target = self.top()?;
                    self.build(target, state, at)?;
                }
                other => {
                    return Err(err(format!(
                        "opcode 0x{other:02x} at byte {at} is not supported (only plain data and numpy arrays are read)"
                    )));
                }
            }
        }
    }

    fn list_mut(&mut self, id: Id, at: usize) -> Result<&mut Vec<Id>> {
        match &mut self.arena[id] {
            Obj::List(v) => Ok(v),
            other => Err(err(format!("APPEND at byte {at} to a {}", obj_name(other)))),
        }
    }

    fn dict_mut(&mut self, id: Id, at: usize) -> Result<&mut Vec<(Id, Id)>> {
        match &mut self.arena[id] {
            Obj::Dict(v) => Ok(v),
            other => Err(err(format!("SETITEM at byte {at} on a {}", obj_name(other)))),
        }
    }

    fn tuple(&self, id: Id) -> Result<&[Id]> {
        match &self.arena[id] {
            Obj::Tuple(v) => Ok(v),
            other => Err(err(format!("expected a tuple, found {}", obj_name(other)))),
        }
    }

    fn reduce(&self, callable: Id, args: Id, at: usize) -> Result<Obj<'a>> {
        let Obj::Global(module, name) = &self.arena[callable] else {
            return Err(err(format!("REDUCE at byte {at} on a {}", obj_name(&self.arena[callable]))));
        };
        let args = self.tuple(args)?;
        match (module.as_str(), name.as_str()) {
            (m, "_reconstruct") if is_multiarray(m) => match args.first().map(|&a| &self.arena[a]) {
                Some(Obj::Global(m, n)) if m == "numpy" && n == "ndarray" => Ok(Obj::Array(None)),
                _ => Err(err(format!("_reconstruct at byte {at} of something other than numpy.ndarray"))),
            },
            ("numpy", "dtype") => {
                let descr = args.first().ok_or_else(|| err("numpy.dtype without arguments"))?;
                Ok(Obj::Dtype { descr: self.str_of(*descr)?.to_owned(), little: None })
            }
            (m, "scalar") if is_multiarray(m) => {
                let (dtype, bytes) = match args {
                    [d, b, ..] => (*d, *b),
                    _ => return Err(err(format!("numpy scalar at byte {at} without dtype and bytes"))),
                };
                let dt = self.num_dtype(dtype)?;
                let Obj::Bytes(b) = &self.arena[bytes] else {
                    return Err(err(format!("numpy scalar at byte {at} without its bytes")));
                };
                if b.len() != dt.size {
                    return Err(err(format!(
                        "numpy scalar at byte {at}: {} bytes for a {}-byte type",
                        b.len(),
                        dt.size
                    )));
                }
                let v = dt.value(b);
                Ok(match dt.kind {
                    super::ndarray::NumKind::Float => Obj::Float(v),
                    super::ndarray::NumKind::Bool => Obj::Bool(v != 0.0),
                    _ => Obj::Int(v as i64),
                })
            }
            ("_codecs", "encode") => match args {
                [s, ..] => {
                    let text = self.str_of(*s)?;
                    // Latin-1: each char is one byte.
                    let bytes: Option<Vec<u8>> = text.chars().map(|c| u8::try_from(u32::from(c)).ok()).collect();
                    let bytes = bytes.ok_or_else(|| err(format!("_codecs.encode at byte {at}: not latin-1 text")))?;
                    Ok(Obj::Bytes(std::borrow::Cow::Owned(bytes)))
                }
                _ => Err(err("_codecs.encode without arguments")),
            },
            (m, n) => Err(err(format!(
                "the pickle calls {m}.{n} (at byte {at}); only numpy arrays, dtypes, scalars and plain Python data are read"
            ))),
        }
    }

    fn num_dtype(&self, id: Id) -> Result<NumDtype> {
        match &self.arena[id] {
            Obj::Dtype { descr, little } => NumDtype::parse(descr, little.unwrap_or(true))
                .ok_or_else(|| err(format!("numpy dtype '{descr}' is not a supported numeric type"))),
            other => Err(err(format!("expected a numpy dtype, found {}", obj_name(other)))),
        }
    }

    fn build(&mut self, target: Id, state: Id, at: usize) -> Result<()> {
        let items = self.tuple(state)?.to_vec();
        match &self.arena[target] {
            Obj::Array(_) => {
                let [_, shape, dtype, fortran, data] = items.as_slice() else {
                    return Err(err(format!("array state at byte {at} is not (version, shape, dtype, order, data)")));
                };
                let shape = self
                    .tuple(*shape)?
                    .iter()
                    .map(|&d| match self.arena[d] {
                        Obj::Int(v) => usize::try_from(v).map_err(|_| err(format!("array dimension {v} at byte {at}"))),
                        _ => Err(err(format!("array shape at byte {at} is not a tuple of integers"))),
                    })
                    .collect::<Result<Vec<_>>>()?;
                let fortran = matches!(self.arena[*fortran], Obj::Bool(true));
                if !matches!(self.arena[*dtype], Obj::Dtype { .. }) {
                    return Err(err(format!("array state at byte {at} has no dtype")));
                }
                let st = ArrayState { shape, dtype: *dtype, fortran, data: *data };
                self.arena[target] = Obj::Array(Some(st));
                Ok(())
            }
            Obj::Dtype { .. } => {
                let order = match items.get(1).map(|&i| &self.arena[i]) {
                    Some(Obj::Str(s)) => match s.as_str() {
                        ">" => Some(false),
                        _ => Some(true),
                    },
                    _ => None,
                };
                if let Obj::Dtype { little, .. } = &mut self.arena[target] {
                    *little = order;
                }
                Ok(())
            }
            other => Err(err(format!("BUILD at byte {at} on a {} (not a numpy array or dtype)", obj_name(other)))),
        }
    }
}

fn pairs(items: &[Id], at: usize) -> Result<Vec<(Id, Id)>> {
    if !items.len().is_multiple_of(2) {
        return Err(err(format!("odd number of items for a dict at byte {at}")));
    }
    Ok(items.chunks_exact(2).map(|c| (c[0], c[1])).collect())
}

fn obj_name(o: &Obj<'_>) -> String {
    match o {
        Obj::None => "None".into(),
        Obj::Bool(_) => "bool".into(),
        Obj::Int(_) => "int".into(),
        Obj::Float(_) => "float".into(),
        Obj::Str(_) => "str".into(),
        Obj::Bytes(_) => "bytes".into(),
        Obj::Tuple(_) => "tuple".into(),
        Obj::List(_) => "list".into(),
        Obj::Dict(_) => "dict".into(),
        Obj::Global(m, n) => format!("{m}.{n}"),
        Obj::Array(_) => "numpy array".into(),
        Obj::Dtype { .. } => "numpy dtype".into(),
    }
}

/// Converts the object graph into values, with a budget on nodes and array elements.
struct Converter<'m, 'a> {
    arena: &'m [Obj<'a>],
    budget: usize,
}

const MAX_DEPTH: usize = 64;

impl Converter<'_, '_> {
    fn spend(&mut self, n: usize) -> Result<()> {
        self.budget = self.budget.checked_sub(n).ok_or_else(|| {
            err("the pickle refers to the same objects too many times (more values than its size allows)")
        })?;
        Ok(())
    }

    fn value(&mut self, id: Id, depth: usize) -> Result<Value> {
        if depth > MAX_DEPTH {
            return Err(err(format!("objects nested more than {MAX_DEPTH} deep")));
        }
        self.spend(1)?;
        let many = |c: &mut Self, ids: &[Id]| ids.iter().map(|&i| c.value(i, depth + 1)).collect::<Result<Vec<_>>>();
        Ok(match &self.arena[id] {
            Obj::None => Value::None,
            Obj::Bool(b) => Value::Bool(*b),
            Obj::Int(v) => Value::Int(*v),
            Obj::Float(v) => Value::Float(*v),
            Obj::Str(s) => Value::Str(s.clone()),
            Obj::Bytes(b) => {
                self.spend(b.len() / 8)?;
                Value::Bytes(b.to_vec())
            }
            Obj::Tuple(v) | Obj::List(v) => Value::List(many(self, v)?),
            Obj::Dict(items) => {
                let mut out = Vec::with_capacity(items.len());
                for &(k, v) in items {
                    out.push((self.value(k, depth + 1)?, self.value(v, depth + 1)?));
                }
                Value::Dict(out)
            }
            Obj::Global(m, n) => return Err(err(format!("a bare reference to {m}.{n} is not data"))),
            Obj::Dtype { descr, .. } => Value::Str(descr.clone()),
            Obj::Array(None) => return Err(err("a numpy array without its state")),
            Obj::Array(Some(st)) => self.array(st, depth)?,
        })
    }

    fn array(&mut self, st: &ArrayState, depth: usize) -> Result<Value> {
        let n = super::ndarray::element_count(FORMAT, &st.shape)?;
        match &self.arena[st.data] {
            Obj::List(items) => {
                if items.len() != n {
                    return Err(err(format!("object array of shape {:?} holds {} items", st.shape, items.len())));
                }
                let items = items.clone();
                let values = items.iter().map(|&i| self.value(i, depth + 1)).collect::<Result<Vec<_>>>()?;
                Ok(Value::ObjectArray(st.shape.clone(), values))
            }
            Obj::Bytes(b) => {
                self.spend(n)?;
                let dt = match &self.arena[st.dtype] {
                    Obj::Dtype { descr, little } => NumDtype::parse(descr, little.unwrap_or(true))
                        .ok_or_else(|| err(format!("array dtype '{descr}' is not a supported numeric type")))?,
                    _ => return Err(err("array without a dtype")),
                };
                Ok(Value::Array(decode(FORMAT, "pickled array", dt, &st.shape, st.fortran, b)?))
            }
            other => Err(err(format!("array data is a {}", obj_name(other)))),
        }
    }
}

/// Reads one pickle (up to its `STOP`) from `bytes`.
///
/// ```
/// use gtpfa::io::pickle::{Value, unpickle};
/// // pickle.dumps({-1: 2.5}, protocol=3)
/// let bytes = b"\x80\x03}q\x00J\xff\xff\xff\xffG@\x04\x00\x00\x00\x00\x00\x00s.";
/// assert_eq!(unpickle(bytes).unwrap(), Value::Dict(vec![(Value::Int(-1), Value::Float(2.5))]));
/// // A call of anything but numpy's array helpers is refused, never made:
/// assert!(unpickle(b"\x80\x03cos\nsystem\nX\x01\x00\x00\x00x\x85R.").is_err());
/// ```
pub fn unpickle(bytes: &[u8]) -> Result<Value> {
    let m =
        Machine { input: bytes, pos: 0, arena: Vec::new(), stack: Vec::new(), marks: Vec::new(), memo: HashMap::new() };
    let (arena, root) = m.run()?;
    let mut c = Converter { arena: &arena, budget: bytes.len().saturating_mul(2).saturating_add(64) };
    c.value(root, 0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn calls_other_than_numpy_are_refused_by_name() {
        // GLOBAL os.system, ("echo",) REDUCE
        let evil = b"\x80\x03cos\nsystem\nX\x04\x00\x00\x00echo\x85R.";
        let e = unpickle(evil).unwrap_err().to_string();
        assert!(e.contains("os.system"), "{e}");
    }

    #[test]
    fn truncated_and_unbalanced_pickles_are_errors() {
        assert!(unpickle(b"\x80\x03}q\x00").unwrap_err().to_string().contains("STOP"));
        assert!(unpickle(b"\x80\x03s.").is_err());
        assert!(unpickle(b"\x80\x03X\xff\xff\xff\x7fab").unwrap_err().to_string().contains("truncated"));
        assert!(unpickle(b"\x80\x03h\x05.").unwrap_err().to_string().contains("memo"));
    }

    #[test]
    fn shared_references_cannot_blow_up() {
        // l = []; then 40 times: l = [l, l] (through the memo), each level doubling the values.
        let mut p = b"\x80\x03]q\x00".to_vec();
        for i in 0..40_u8 {
            p.extend_from_slice(&[b'h', i, b'h', i, 0x86, b'q', i + 1]);
        }
        p.push(b'.');
        let e = unpickle(&p).unwrap_err().to_string();
        assert!(e.contains("too many times"), "{e}");
    }
}
