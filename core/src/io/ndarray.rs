//! Numeric n-dimensional arrays as numpy stores them (`.npy` data, arrays inside pickles), widened
//! to `f64` in C order.
//!
//! The readers of point clouds and of `.npz` archives accept more element types than a GraspNet
//! grasp array: floats of 2, 4 and 8 bytes, signed and unsigned integers of 1 to 8 bytes and
//! booleans, little- or big-endian. Sizes are checked against the bytes present before anything
//! is allocated.

use crate::error::{Error, Result};

/// A numeric array: its shape and its values in C (row-major) order, widened to `f64`.
///
/// Integers beyond ±2⁵³ lose precision in the widening; the arrays read here (poses, scores,
/// points, segment ids) never hold such values.
#[derive(Clone, Debug, PartialEq)]
pub struct NdArray {
    /// The shape; `[]` for a 0-dimensional array (one value).
    pub shape: Vec<usize>,
    /// `shape.iter().product()` values, C order.
    pub data: Vec<f64>,
}

impl NdArray {
    /// The number of values.
    pub fn len(&self) -> usize {
        self.data.len()
    }

    /// Whether the array holds no values.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// The shape written as numpy prints it: `(3,)`, `(2, 4, 4)`, `()`.
    pub fn shape_text(&self) -> String {
        match self.shape.as_slice() {
            [n] => format!("({n},)"),
            s => format!("({})", s.iter().map(usize::to_string).collect::<Vec<_>>().join(", ")),
        }
    }
}

/// The kind of a numeric element.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum NumKind {
    Float,
    Signed,
    Unsigned,
    Bool,
}

/// A numeric dtype: kind, size in bytes and byte order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct NumDtype {
    pub kind: NumKind,
    pub size: usize,
    pub little: bool,
}

impl NumDtype {
    /// Parses a numpy type string such as `<f4`, `>i8`, `|u1`, `|b1`, `=f8` or (inside pickles,
    /// without an order character) `f4`; `default_little` applies to `=`, `|` and no character.
    /// `None` for anything else (objects, strings, structured types, complex numbers).
    pub fn parse(descr: &str, default_little: bool) -> Option<Self> {
        let (little, rest) = match descr.as_bytes().first()? {
            b'<' => (true, &descr[1..]),
            b'>' => (false, &descr[1..]),
            b'|' | b'=' => (default_little, &descr[1..]),
            _ => (default_little, descr),
        };
        let mut chars = rest.chars();
        let kind = match chars.next()? {
            'f' => NumKind::Float,
            'i' => NumKind::Signed,
            'u' => NumKind::Unsigned,
            'b' => NumKind::Bool,
            _ => return None,
        };
        let size: usize = chars.as_str().parse().ok()?;
        let ok = match kind {
            NumKind::Float => matches!(size, 2 | 4 | 8),
            NumKind::Signed | NumKind::Unsigned => matches!(size, 1 | 2 | 4 | 8),
            NumKind::Bool => size == 1,
        };
        ok.then_some(Self { kind, size, little })
    }

    /// The value of the element starting at `b[0]` (`b.len() >= size`).
    pub fn value(&self, b: &[u8]) -> f64 {
        let mut raw = [0_u8; 8];
        let n = self.size.min(8).min(b.len());
        raw[..n].copy_from_slice(&b[..n]);
        if !self.little {
            raw[..n].reverse();
        }
        match (self.kind, self.size) {
            (NumKind::Float, 2) => half_to_f64(u16::from_le_bytes([raw[0], raw[1]])),
            (NumKind::Float, 4) => f64::from(f32::from_le_bytes([raw[0], raw[1], raw[2], raw[3]])),
            (NumKind::Float, _) => f64::from_le_bytes(raw),
            (NumKind::Signed, s) => {
                // Sign-extend from `s` bytes.
                let shift = 64 - 8 * s as u32;
                ((i64::from_le_bytes(raw) << shift) >> shift) as f64
            }
            (NumKind::Unsigned | NumKind::Bool, _) => u64::from_le_bytes(raw) as f64,
        }
    }
}

/// IEEE half precision to `f64`.
fn half_to_f64(h: u16) -> f64 {
    let sign = if h & 0x8000 != 0 { -1.0 } else { 1.0 };
    let exp = i32::from((h >> 10) & 0x1f);
    let frac = f64::from(h & 0x3ff);
    match exp {
        0 => sign * frac * 2f64.powi(-24),
        31 if frac == 0.0 => sign * f64::INFINITY,
        31 => f64::NAN,
        e => sign * (1.0 + frac / 1024.0) * 2f64.powi(e - 15),
    }
}

/// The number of elements of `shape`, or an error when it overflows.
pub(crate) fn element_count(format: &'static str, shape: &[usize]) -> Result<usize> {
    shape
        .iter()
        .try_fold(1_usize, |a, &d| a.checked_mul(d))
        .ok_or_else(|| Error::parse(format, format!("shape {shape:?} is too large")))
}

/// Decodes `data` (exactly the array's bytes) into an [`NdArray`] in C order.
pub(crate) fn decode(
    format: &'static str,
    what: &str,
    dtype: NumDtype,
    shape: &[usize],
    fortran: bool,
    data: &[u8],
) -> Result<NdArray> {
    let n = element_count(format, shape)?;
    let needed = n.checked_mul(dtype.size).ok_or_else(|| Error::parse(format, format!("{what}: too large")))?;
    if data.len() != needed {
        let found = data.len();
        let how = if found < needed { "truncated" } else { "too long" };
        return Err(Error::parse(
            format,
            format!("{what}: {how} data: shape {shape:?} needs {needed} bytes, found {found}"),
        ));
    }
    let mut out = Vec::with_capacity(n);
    if fortran && shape.len() > 1 {
        // Element k in C order has the multi-index of k; its Fortran offset reverses the strides.
        let mut index = vec![0_usize; shape.len()];
        for _ in 0..n {
            let mut off = 0;
            let mut stride = 1;
            for (i, &d) in index.iter().zip(shape) {
                off += i * stride;
                stride *= d;
            }
            out.push(dtype.value(&data[off * dtype.size..]));
            for (i, &d) in index.iter_mut().zip(shape).rev() {
                *i += 1;
                if *i < d {
                    break;
                }
                *i = 0;
            }
        }
    } else {
        out.extend(data.chunks_exact(dtype.size).map(|c| dtype.value(c)));
    }
    Ok(NdArray { shape: shape.to_vec(), data: out })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dtypes_parse_and_decode() {
        let f4 = NumDtype::parse("<f4", true).unwrap();
        assert_eq!(f4.value(&1.5_f32.to_le_bytes()), 1.5);
        let be = NumDtype::parse(">i2", true).unwrap();
        assert_eq!(be.value(&[0xff, 0xfe]), -2.0);
        let u1 = NumDtype::parse("|u1", true).unwrap();
        assert_eq!(u1.value(&[200]), 200.0);
        let i8 = NumDtype::parse("i8", true).unwrap();
        assert_eq!(i8.value(&(-7_i64).to_le_bytes()), -7.0);
        let f2 = NumDtype::parse("<f2", true).unwrap();
        assert_eq!(f2.value(&[0x00, 0x3c]), 1.0); // 0x3c00 = 1.0
        assert!(NumDtype::parse("|O", true).is_none());
        assert!(NumDtype::parse("<c16", true).is_none());
        assert!(NumDtype::parse("<f3", true).is_none());
    }

    #[test]
    fn fortran_order_is_turned_into_c_order() {
        // [[1, 2, 3], [4, 5, 6]] in Fortran order is 1 4 2 5 3 6.
        let bytes: Vec<u8> = [1u8, 4, 2, 5, 3, 6].to_vec();
        let d = NumDtype::parse("|u1", true).unwrap();
        let a = decode("npy", "a", d, &[2, 3], true, &bytes).unwrap();
        assert_eq!(a.data, vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert_eq!(a.shape_text(), "(2, 3)");
        let err = decode("npy", "a", d, &[2, 3], false, &bytes[..5]).unwrap_err();
        assert!(err.to_string().contains("truncated"), "{err}");
    }
}
