//! GraspNet `GraspGroup` arrays as `.npy` bytes.
//!
//! GraspNet (graspnetAPI's `GraspGroup.grasp_group_array`, also what `GraspGroup.save_npy` writes)
//! stores grasps as an `N × 17` array, one grasp per row:
//!
//! | columns | field         | meaning                                                     |
//! |---------|---------------|-------------------------------------------------------------|
//! | 0       | `score`       | detector score, higher is better                            |
//! | 1       | `width`       | jaw opening, metres, must be `≥ 0`                          |
//! | 2       | `height`      | finger height, metres, must be `≥ 0`                        |
//! | 3       | `depth`       | finger-tip reach beyond the centre, metres                  |
//! | 4–12    | `rotation`    | 3×3 rotation, **row-major**; columns approach, closing, height |
//! | 13–15   | `translation` | grasp centre, metres                                        |
//! | 16      | `object_id`   | integer object id stored as a float, `-1` when unknown      |
//!
//! [`read_graspnet_npy`] accepts little-endian `float32` (`'<f4'`) and `float64` (`'<f8'`)
//! arrays of shape `(N, 17)` in C or Fortran order, and a 1-D array of length 17 as a single
//! grasp; `N = 0` gives an empty list. npy format versions 1.0, 2.0 and 3.0 are read. Every row is
//! converted with [`Grasp::from_graspnet`], so rotations are checked to be proper rotations and all
//! values to be finite. Errors name the row and the field (`row 3, field `rotation``).
//!
//! The reader never panics and never allocates more than the input justifies: the header's shape
//! is checked against the number of data bytes actually present before anything is allocated.
//!
//! The npy header is parsed here rather than with a general npy library, because the header is a
//! tiny Python literal and the reader must reject lying or hostile headers (huge declared sizes,
//! overflowing shapes, deep nesting) with an error instead of an allocation or a panic.

use crate::error::{Error, Location, Result};
use crate::grasp::Grasp;
use crate::math::{Mat3, Vec3};

/// Number of columns of a GraspNet grasp array.
pub const GRASPNET_COLUMNS: usize = 17;

/// The field named by each column of a GraspNet grasp array, as used in error locations.
pub const GRASPNET_COLUMN_FIELDS: [&str; GRASPNET_COLUMNS] = [
    "score",
    "width",
    "height",
    "depth",
    "rotation",
    "rotation",
    "rotation",
    "rotation",
    "rotation",
    "rotation",
    "rotation",
    "rotation",
    "rotation",
    "translation",
    "translation",
    "translation",
    "object_id",
];

const MAGIC: &[u8; 6] = b"\x93NUMPY";
const FORMAT: &str = "npy";

/// Element type of the array data.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Dtype {
    F32,
    F64,
}

impl Dtype {
    fn size(self) -> usize {
        match self {
            Self::F32 => 4,
            Self::F64 => 8,
        }
    }

    fn descr(self) -> &'static str {
        match self {
            Self::F32 => "<f4",
            Self::F64 => "<f8",
        }
    }
}

/// The parsed header dictionary.
#[derive(Debug)]
struct Header {
    dtype: Dtype,
    fortran_order: bool,
    shape: Vec<u64>,
}

/// Reads a GraspNet `GraspGroup` array (`N × 17`, `float32` or `float64`) from `.npy` bytes.
///
/// See the [module docs](self) for the layout and what is accepted. Values are converted to
/// `f32`; `object_id` must hold an integer.
///
/// ```
/// use gtpfa::io::{read_graspnet_npy, write_graspnet_npy};
/// use gtpfa::grasp::Grasp;
/// use gtpfa::math::{Pose, Vec3};
/// let g = Grasp::new(Pose::from_translation(Vec3::new(0.1, 0.0, 0.3)), 0.05);
/// let bytes = write_graspnet_npy(&[g]);
/// let back = read_graspnet_npy(&bytes).unwrap();
/// assert_eq!(back.len(), 1);
/// assert!((back[0].centre() - g.centre()).length() < 1e-6);
///
/// // Garbage is an error, not a panic:
/// let err = read_graspnet_npy(b"\x93NUMPY\x01\x00\xff\xff").unwrap_err();
/// assert!(err.to_string().contains("truncated"));
/// ```
pub fn read_graspnet_npy(bytes: &[u8]) -> Result<Vec<Grasp>> {
    let (header, data_start) = parse_preamble(bytes)?;
    let data = bytes.get(data_start..).unwrap_or_default();

    let (rows, fortran) = match header.shape.as_slice() {
        [] => {
            return Err(Error::parse(
                FORMAT,
                format!("array is 0-dimensional; expected shape (N, {GRASPNET_COLUMNS})"),
            ));
        }
        [n] if *n == GRASPNET_COLUMNS as u64 => (1_usize, false),
        [n] => {
            return Err(Error::parse(
                FORMAT,
                format!(
                    "1-D array of length {n}; expected {GRASPNET_COLUMNS} values (one grasp) or \
                     shape (N, {GRASPNET_COLUMNS})"
                ),
            ));
        }
        [n, c] if *c == GRASPNET_COLUMNS as u64 => {
            let rows =
                usize::try_from(*n).map_err(|_| Error::parse(FORMAT, format!("shape ({n}, {c}) is too large")))?;
            (rows, header.fortran_order)
        }
        [n, c] => {
            return Err(Error::parse(
                FORMAT,
                format!(
                    "shape ({n}, {c}) has {c} columns; a GraspNet grasp array has \
                     {GRASPNET_COLUMNS} [score, width, height, depth, rotation (9), \
                     translation (3), object_id]"
                ),
            ));
        }
        more => {
            return Err(Error::parse(
                FORMAT,
                format!("{}-D array of shape {}; expected shape (N, {GRASPNET_COLUMNS})", more.len(), shape_str(more)),
            ));
        }
    };

    let elem = header.dtype.size();
    let needed = rows
        .checked_mul(GRASPNET_COLUMNS)
        .and_then(|v| v.checked_mul(elem))
        .ok_or_else(|| Error::parse(FORMAT, format!("shape {} is too large", shape_str(&header.shape))))?;
    if data.len() < needed {
        return Err(Error::parse(
            FORMAT,
            format!(
                "truncated data: shape {} of '{}' needs {needed} bytes after the header, found {}",
                shape_str(&header.shape),
                header.dtype.descr(),
                data.len()
            ),
        ));
    }
    if data.len() > needed {
        return Err(Error::parse(
            FORMAT,
            format!(
                "{} unexpected trailing bytes after the {needed} data bytes of shape {}",
                data.len() - needed,
                shape_str(&header.shape)
            ),
        ));
    }

    // `data.len() == rows * 17 * elem` now, so every index below is in range and the allocation
    // is bounded by the input size.
    let value = |row: usize, col: usize| -> f64 {
        let k = if fortran { col * rows + row } else { row * GRASPNET_COLUMNS + col };
        let at = k * elem;
        match header.dtype {
            Dtype::F32 => data
                .get(at..at + 4)
                .and_then(|b| b.try_into().ok())
                .map_or(f64::NAN, |b| f64::from(f32::from_le_bytes(b))),
            Dtype::F64 => data.get(at..at + 8).and_then(|b| b.try_into().ok()).map_or(f64::NAN, f64::from_le_bytes),
        }
    };

    let mut grasps = Vec::with_capacity(rows);
    for row in 0..rows {
        let mut v = [0.0_f64; GRASPNET_COLUMNS];
        for (col, slot) in v.iter_mut().enumerate() {
            *slot = value(row, col);
        }
        grasps.push(grasp_from_row(row, &v)?);
    }
    Ok(grasps)
}

/// Writes grasps as a GraspNet `GraspGroup` array: npy format 1.0, `'<f4'`, C order, shape
/// `(N, 17)`, rows built with [`Grasp::to_graspnet`] (see the [module docs](self) for the
/// columns).
///
/// Writing never fails; grasps with non-finite values are written as they are and will be
/// rejected when read back.
///
/// ```
/// use gtpfa::io::write_graspnet_npy;
/// let empty = write_graspnet_npy(&[]);
/// assert!(empty.starts_with(b"\x93NUMPY\x01\x00"));
/// assert_eq!(empty.len() % 64, 0); // header padded like numpy does, no data
/// ```
pub fn write_graspnet_npy(grasps: &[Grasp]) -> Vec<u8> {
    let dict = format!(
        "{{'descr': '{}', 'fortran_order': False, 'shape': ({}, {GRASPNET_COLUMNS}), }}",
        Dtype::F32.descr(),
        grasps.len()
    );
    // numpy pads the header with spaces so that the data starts on a 64-byte boundary, and ends
    // it with a newline.
    let unpadded = MAGIC.len() + 2 + 2 + dict.len() + 1;
    let padding = (64 - unpadded % 64) % 64;
    let header_len = dict.len() + padding + 1;

    let mut out = Vec::with_capacity(unpadded + padding + grasps.len() * GRASPNET_COLUMNS * Dtype::F32.size());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&[1, 0]);
    // A shape of (N, 17) with any `usize` N keeps the header far below 64 KiB.
    out.extend_from_slice(&u16::try_from(header_len).unwrap_or(u16::MAX).to_le_bytes());
    out.extend_from_slice(dict.as_bytes());
    out.extend(std::iter::repeat_n(b' ', padding));
    out.push(b'\n');

    for g in grasps {
        let (r, t) = g.to_graspnet();
        let mut row = [0.0_f32; GRASPNET_COLUMNS];
        row[0] = g.score;
        row[1] = g.width;
        row[2] = g.height;
        row[3] = g.depth;
        for i in 0..3 {
            for j in 0..3 {
                // Row-major: element (i, j) is column j's i-th component.
                row[4 + 3 * i + j] = r.col(j)[i];
            }
        }
        row[13] = t.x;
        row[14] = t.y;
        row[15] = t.z;
        row[16] = g.object_id as f32;
        for v in row {
            // `+ 0.0` turns the −0.0 that negated axes produce into 0.0 (NaN stays NaN).
            out.extend_from_slice(&(v + 0.0).to_le_bytes());
        }
    }
    out
}

/// Converts one 17-value row, naming the row and the field in errors.
fn grasp_from_row(row: usize, v: &[f64; GRASPNET_COLUMNS]) -> Result<Grasp> {
    for (col, &x) in v.iter().enumerate() {
        let field = GRASPNET_COLUMN_FIELDS[col];
        let what = match field {
            "rotation" => format!("rotation[{}][{}]", (col - 4) / 3, (col - 4) % 3),
            "translation" => format!("translation[{}]", col - 13),
            other => other.to_owned(),
        };
        if !x.is_finite() {
            return Err(Error::invalid(Location::field(row, field), format!("{what} is {x}")));
        }
        if x.abs() > f64::from(f32::MAX) {
            return Err(Error::invalid(
                Location::field(row, field),
                format!("{what} = {x:e} is outside the float32 range"),
            ));
        }
    }
    let f = |col: usize| v[col] as f32;
    let id = v[16];
    if id.fract() != 0.0 || id < f64::from(i32::MIN) || id > f64::from(i32::MAX) {
        return Err(Error::invalid(
            Location::field(row, "object_id"),
            format!("object_id {id} is not a 32-bit integer"),
        ));
    }
    // Column-major construction of the row-major matrix, then transpose.
    let rotation = Mat3::from_cols_array(&[f(4), f(5), f(6), f(7), f(8), f(9), f(10), f(11), f(12)]).transpose();
    let translation = Vec3::new(f(13), f(14), f(15));
    Grasp::from_graspnet(&rotation, translation, f(1), f(2), f(3), f(0), id as i32, row)
}

pub(crate) fn shape_str(shape: &[u64]) -> String {
    match shape {
        [n] => format!("({n},)"),
        _ => format!("({})", shape.iter().map(u64::to_string).collect::<Vec<_>>().join(", ")),
    }
}

/// Parses magic, version, header length and header dictionary. Returns the header and the offset
/// of the first data byte.
fn parse_preamble(bytes: &[u8]) -> Result<(Header, usize)> {
    let (raw, end) = parse_raw_preamble(bytes)?;
    Ok((Header { dtype: parse_descr(&raw.descr)?, fortran_order: raw.fortran_order, shape: raw.shape }, end))
}

/// An npy header with its dtype left as text, for the other readers of this crate (point clouds,
/// `.npz` members) that accept more dtypes than a grasp array.
#[derive(Debug)]
pub(crate) struct RawHeader {
    /// The `descr` string, e.g. `<f4` or `|O`.
    pub descr: String,
    /// Whether the data is in Fortran (column-major) order.
    pub fortran_order: bool,
    /// The shape.
    pub shape: Vec<u64>,
}

/// [`parse_preamble`] without the dtype check: the raw header and the offset of the first data
/// byte. Same limits and messages.
pub(crate) fn parse_raw_preamble(bytes: &[u8]) -> Result<(RawHeader, usize)> {
    if bytes.len() < 10 {
        if bytes.len() >= MAGIC.len() && !bytes.starts_with(MAGIC) {
            return Err(Error::parse(FORMAT, "not an npy file (the magic string \\x93NUMPY is missing)"));
        }
        return Err(Error::parse(FORMAT, format!("truncated: {} bytes is shorter than the npy preamble", bytes.len())));
    }
    if !bytes.starts_with(MAGIC) {
        return Err(Error::parse(FORMAT, "not an npy file (the magic string \\x93NUMPY is missing)"));
    }
    let (major, minor) = (bytes[6], bytes[7]);
    let (header_len, prefix) = match major {
        1 => (usize::from(u16::from_le_bytes([bytes[8], bytes[9]])), 10_usize),
        2 | 3 => {
            let b = bytes
                .get(8..12)
                .ok_or_else(|| Error::parse(FORMAT, "truncated: the version 2/3 header length is missing"))?;
            let n = u32::from_le_bytes([b[0], b[1], b[2], b[3]]);
            (usize::try_from(n).unwrap_or(usize::MAX), 12_usize)
        }
        _ => {
            return Err(Error::parse(
                FORMAT,
                format!("unsupported npy format version {major}.{minor} (1.0, 2.0 and 3.0 are read)"),
            ));
        }
    };
    let available = bytes.len() - prefix;
    if header_len > available {
        return Err(Error::parse(
            FORMAT,
            format!("truncated header: it declares {header_len} bytes, only {available} follow"),
        ));
    }
    let end = prefix + header_len;
    let text =
        std::str::from_utf8(&bytes[prefix..end]).map_err(|_| Error::parse(FORMAT, "header is not ASCII/UTF-8 text"))?;
    let header = parse_header_dict(text)?;
    Ok((header, end))
}

/// A cursor over the header text: a Python dict literal such as
/// `{'descr': '<f4', 'fortran_order': False, 'shape': (3, 17), }`.
struct Cursor<'a> {
    s: &'a [u8],
    pos: usize,
}

enum Value {
    Str(String),
    Bool(bool),
    Ints(Vec<u64>),
}

impl Cursor<'_> {
    fn err(&self, what: impl std::fmt::Display) -> Error {
        Error::parse(FORMAT, format!("bad header at byte {}: {what}", self.pos))
    }

    fn skip_ws(&mut self) {
        while self.s.get(self.pos).is_some_and(u8::is_ascii_whitespace) {
            self.pos += 1;
        }
    }

    fn peek(&self) -> Option<u8> {
        self.s.get(self.pos).copied()
    }

    fn expect(&mut self, c: u8) -> Result<()> {
        self.skip_ws();
        if self.peek() == Some(c) {
            self.pos += 1;
            Ok(())
        } else {
            Err(self.err(format!("expected `{}`", c as char)))
        }
    }

    fn string(&mut self) -> Result<String> {
        self.skip_ws();
        let quote = match self.peek() {
            Some(q @ (b'\'' | b'"')) => q,
            _ => return Err(self.err("expected a quoted string")),
        };
        self.pos += 1;
        let start = self.pos;
        loop {
            match self.peek() {
                None => return Err(self.err("unterminated string")),
                Some(b'\\') => return Err(self.err("escape sequences are not supported")),
                Some(c) if c == quote => break,
                Some(_) => self.pos += 1,
            }
        }
        let text = String::from_utf8_lossy(&self.s[start..self.pos]).into_owned();
        self.pos += 1;
        Ok(text)
    }

    fn int(&mut self) -> Result<u64> {
        self.skip_ws();
        if self.peek() == Some(b'-') {
            return Err(self.err("negative dimension in shape"));
        }
        let start = self.pos;
        while self.peek().is_some_and(|c| c.is_ascii_digit()) {
            self.pos += 1;
        }
        if start == self.pos {
            return Err(self.err("expected a non-negative integer"));
        }
        let digits = std::str::from_utf8(&self.s[start..self.pos]).unwrap_or_default();
        let n = digits.parse::<u64>().map_err(|_| self.err(format!("dimension {digits} is too large")))?;
        // Python 2 wrote longs as `17L`.
        if matches!(self.peek(), Some(b'L' | b'l')) {
            self.pos += 1;
        }
        Ok(n)
    }

    /// A tuple or list of non-negative integers (a shape).
    fn ints(&mut self) -> Result<Vec<u64>> {
        self.skip_ws();
        let close = match self.peek() {
            Some(b'(') => b')',
            Some(b'[') => b']',
            _ => return Err(self.err("expected a tuple")),
        };
        self.pos += 1;
        let mut out = Vec::new();
        loop {
            self.skip_ws();
            if self.peek() == Some(close) {
                self.pos += 1;
                return Ok(out);
            }
            out.push(self.int()?);
            self.skip_ws();
            match self.peek() {
                Some(b',') => self.pos += 1,
                Some(c) if c == close => {}
                _ => return Err(self.err("expected `,` or the end of the tuple")),
            }
        }
    }

    fn value(&mut self, key: &str) -> Result<Value> {
        self.skip_ws();
        match self.peek() {
            Some(b'\'' | b'"') => Ok(Value::Str(self.string()?)),
            Some(b'[') if key == "descr" => Err(Error::parse(
                FORMAT,
                "structured (record) dtypes are not supported; GraspNet arrays are plain float32 \
                 or float64",
            )),
            Some(b'(' | b'[') => Ok(Value::Ints(self.ints()?)),
            _ => {
                let rest = &self.s[self.pos..];
                if rest.starts_with(b"True") {
                    self.pos += 4;
                    Ok(Value::Bool(true))
                } else if rest.starts_with(b"False") {
                    self.pos += 5;
                    Ok(Value::Bool(false))
                } else {
                    Err(self.err(format!("unexpected value for '{key}'")))
                }
            }
        }
    }
}

fn parse_header_dict(text: &str) -> Result<RawHeader> {
    let mut c = Cursor { s: text.as_bytes(), pos: 0 };
    c.expect(b'{')?;
    let mut descr = None;
    let mut fortran = None;
    let mut shape = None;
    loop {
        c.skip_ws();
        if c.peek() == Some(b'}') {
            c.pos += 1;
            break;
        }
        let key = c.string()?;
        c.expect(b':')?;
        let value = c.value(&key)?;
        let slot_taken = match (key.as_str(), value) {
            ("descr", Value::Str(s)) => descr.replace(s).is_some(),
            ("fortran_order", Value::Bool(b)) => fortran.replace(b).is_some(),
            ("shape", Value::Ints(v)) => shape.replace(v).is_some(),
            ("descr" | "fortran_order" | "shape", _) => {
                return Err(Error::parse(FORMAT, format!("header key '{key}' has a value of the wrong type")));
            }
            _ => {
                return Err(Error::parse(
                    FORMAT,
                    format!("unexpected header key '{key}' (expected descr, fortran_order, shape)"),
                ));
            }
        };
        if slot_taken {
            return Err(Error::parse(FORMAT, format!("header key '{key}' appears twice")));
        }
        c.skip_ws();
        match c.peek() {
            Some(b',') => c.pos += 1,
            Some(b'}') => {}
            _ => return Err(c.err("expected `,` or `}`")),
        }
    }
    c.skip_ws();
    if c.pos != c.s.len() {
        return Err(c.err("unexpected text after the header dictionary"));
    }
    let missing = |k: &str| Error::parse(FORMAT, format!("header has no '{k}' key"));
    let descr = descr.ok_or_else(|| missing("descr"))?;
    let fortran_order = fortran.ok_or_else(|| missing("fortran_order"))?;
    let shape = shape.ok_or_else(|| missing("shape"))?;
    Ok(RawHeader { descr, fortran_order, shape })
}

fn parse_descr(descr: &str) -> Result<Dtype> {
    match descr {
        "<f4" => Ok(Dtype::F32),
        "<f8" => Ok(Dtype::F64),
        ">f4" | ">f8" => Err(Error::parse(
            FORMAT,
            format!(
                "big-endian dtype '{descr}' is not supported; save the array as little-endian \
                 (e.g. `a.astype('<f{}')`)",
                &descr[2..]
            ),
        )),
        other => Err(Error::parse(
            FORMAT,
            format!(
                "dtype '{other}' is not supported; GraspNet grasp arrays must be float32 ('<f4') \
                 or float64 ('<f8')"
            ),
        )),
    }
}
