//! PCL's `.pcd` point clouds (version 0.7 and the older headers PCL still reads).
//!
//! The header is text: `FIELDS` (names), `SIZE` (bytes), `TYPE` (`F` float, `I` signed, `U`
//! unsigned), `COUNT` (values per field, default 1), `WIDTH`, `HEIGHT`, `POINTS` (must be
//! `WIDTH × HEIGHT`), `DATA` (`ascii`, `binary` or `binary_compressed`), plus `VERSION` and
//! `VIEWPOINT`, which are read and not used; `#` starts a comment. The fields `x`, `y` and `z`
//! must exist (one value each); every other field (`rgb`, `intensity`, `normal_x`, …) is skipped
//! and named in [`PointsRead::notes`].
//!
//! - `ascii`: one point per line, the values of all fields separated by spaces; the number of
//!   lines must be `POINTS`. A value that is not a number is an error naming its row (point) and
//!   field; `nan` is a number (a missing point, dropped).
//! - `binary`: `POINTS` packed little-endian records right after the `DATA` line.
//! - `binary_compressed`: two little-endian `u32` (compressed and uncompressed size), then LZF
//!   data that inflates to the fields one after the other (all `x`, then all `y`, …).
//!
//! Header lies (a `POINTS` that disagrees with `WIDTH × HEIGHT`, less data than declared, lists
//! of different lengths) are errors that name the key; nothing is allocated beyond what the data
//! present justifies.

use super::points::PointsRead;
use crate::error::{Error, Location, Result};

const FORMAT: &str = "PCD";

fn err(msg: impl std::fmt::Display) -> Error {
    Error::parse(FORMAT, msg)
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Ty {
    F,
    I,
    U,
}

#[derive(Clone, Debug)]
struct Field {
    name: String,
    size: usize,
    ty: Ty,
    count: usize,
}

impl Field {
    fn bytes(&self) -> usize {
        self.size * self.count
    }

    fn value(&self, b: &[u8]) -> f64 {
        let mut raw = [0_u8; 8];
        raw[..self.size].copy_from_slice(&b[..self.size]);
        match (self.ty, self.size) {
            (Ty::F, 4) => f64::from(f32::from_le_bytes([raw[0], raw[1], raw[2], raw[3]])),
            (Ty::F, _) => f64::from_le_bytes(raw),
            (Ty::I, s) => {
                let shift = 64 - 8 * s as u32;
                ((i64::from_le_bytes(raw) << shift) >> shift) as f64
            }
            (Ty::U, _) => u64::from_le_bytes(raw) as f64,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Data {
    Ascii,
    Binary,
    Compressed,
}

struct Header {
    fields: Vec<Field>,
    points: usize,
    data: Data,
    /// Byte offset of the first data byte.
    start: usize,
    /// The 1-based line number of the `DATA` line.
    data_line: usize,
}

fn parse_usize(key: &str, v: &str) -> Result<usize> {
    v.parse::<usize>().map_err(|_| err(format!("{key} `{v}` is not a non-negative integer")))
}

fn parse_header(bytes: &[u8]) -> Result<Header> {
    let mut names: Option<Vec<String>> = None;
    let mut sizes: Option<Vec<usize>> = None;
    let mut types: Option<Vec<Ty>> = None;
    let mut counts: Option<Vec<usize>> = None;
    let (mut width, mut height, mut points) = (None, None, None);
    let mut pos = 0;
    let mut line_no = 0;
    loop {
        if pos >= bytes.len() {
            return Err(err("the header ends without a DATA line (not a PCD file, or truncated)"));
        }
        let rest = &bytes[pos..];
        let end = rest.iter().position(|&c| c == b'\n').unwrap_or(rest.len());
        let raw = &rest[..end];
        pos += (end + 1).min(rest.len());
        line_no += 1;
        let line = std::str::from_utf8(raw)
            .map_err(|_| err(format!("header line {line_no} is not text (not a PCD file?)")))?
            .trim();
        let line = super::strip_bom(line);
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let mut words = line.split_whitespace();
        let key = words.next().unwrap_or_default().to_ascii_uppercase();
        let values: Vec<&str> = words.collect();
        match key.as_str() {
            "VERSION" | "VIEWPOINT" => {}
            "FIELDS" | "COLUMNS" => names = Some(values.iter().map(|s| (*s).to_owned()).collect()),
            "SIZE" => sizes = Some(values.iter().map(|v| parse_usize("SIZE", v)).collect::<Result<_>>()?),
            "TYPE" => {
                types = Some(
                    values
                        .iter()
                        .map(|v| match *v {
                            "F" | "f" => Ok(Ty::F),
                            "I" | "i" => Ok(Ty::I),
                            "U" | "u" => Ok(Ty::U),
                            other => Err(err(format!("TYPE `{other}` is not F, I or U"))),
                        })
                        .collect::<Result<_>>()?,
                );
            }
            "COUNT" => counts = Some(values.iter().map(|v| parse_usize("COUNT", v)).collect::<Result<_>>()?),
            "WIDTH" | "HEIGHT" | "POINTS" => {
                let [v] = values.as_slice() else {
                    return Err(err(format!("{key} needs one value, found {}", values.len())));
                };
                let v = parse_usize(&key, v)?;
                match key.as_str() {
                    "WIDTH" => width = Some(v),
                    "HEIGHT" => height = Some(v),
                    _ => points = Some(v),
                }
            }
            "DATA" => {
                let data = match values.first().map(|s| s.to_ascii_lowercase()).as_deref() {
                    Some("ascii") => Data::Ascii,
                    Some("binary") => Data::Binary,
                    Some("binary_compressed") => Data::Compressed,
                    other => {
                        return Err(err(format!(
                            "DATA `{}` is not ascii, binary or binary_compressed",
                            other.unwrap_or_default()
                        )));
                    }
                };
                let names = names.ok_or_else(|| err("the header has no FIELDS line"))?;
                let n = names.len();
                let sizes = sizes.ok_or_else(|| err("the header has no SIZE line"))?;
                let types = types.ok_or_else(|| err("the header has no TYPE line"))?;
                let counts = counts.unwrap_or_else(|| vec![1; n]);
                for (key, len) in [("SIZE", sizes.len()), ("TYPE", types.len()), ("COUNT", counts.len())] {
                    if len != n {
                        return Err(err(format!("{key} has {len} values for {n} FIELDS")));
                    }
                }
                let mut fields = Vec::with_capacity(n);
                for i in 0..n {
                    let f = Field { name: names[i].clone(), size: sizes[i], ty: types[i], count: counts[i] };
                    let ok = match f.ty {
                        Ty::F => matches!(f.size, 4 | 8),
                        Ty::I | Ty::U => matches!(f.size, 1 | 2 | 4 | 8),
                    };
                    if !ok {
                        return Err(err(format!("field `{}` has TYPE {:?} with SIZE {}", f.name, f.ty, f.size)));
                    }
                    if f.count > 1 << 16 {
                        return Err(err(format!("field `{}` has COUNT {}", f.name, f.count)));
                    }
                    fields.push(f);
                }
                let width = width.ok_or_else(|| err("the header has no WIDTH line"))?;
                let height = height.unwrap_or(1);
                let wh = width.checked_mul(height).ok_or_else(|| err("WIDTH × HEIGHT is too large"))?;
                let points = points.unwrap_or(wh);
                if points != wh {
                    return Err(err(format!("POINTS {points} disagrees with WIDTH {width} × HEIGHT {height} = {wh}")));
                }
                return Ok(Header { fields, points, data, start: pos, data_line: line_no });
            }
            other => return Err(err(format!("unknown header key `{other}` on line {line_no} (not a PCD file?)"))),
        }
    }
}

/// Decompresses LZF data into exactly `expected` bytes.
fn lzf_decompress(input: &[u8], expected: usize) -> Result<Vec<u8>> {
    let bad = || err("binary_compressed data is damaged (bad LZF stream)");
    let mut out = Vec::with_capacity(expected);
    let mut ip = 0;
    while ip < input.len() {
        let ctrl = usize::from(input[ip]);
        ip += 1;
        if ctrl < 32 {
            let n = ctrl + 1;
            let lit = input.get(ip..ip + n).ok_or_else(bad)?;
            if out.len() + n > expected {
                return Err(bad());
            }
            out.extend_from_slice(lit);
            ip += n;
        } else {
            let mut n = ctrl >> 5;
            if n == 7 {
                n += usize::from(*input.get(ip).ok_or_else(bad)?);
                ip += 1;
            }
            let low = usize::from(*input.get(ip).ok_or_else(bad)?);
            ip += 1;
            let back = ((ctrl & 0x1f) << 8) + low + 1;
            let from = out.len().checked_sub(back).ok_or_else(bad)?;
            n += 2;
            if out.len() + n > expected {
                return Err(bad());
            }
            for k in 0..n {
                let b = out[from + k];
                out.push(b);
            }
        }
    }
    if out.len() != expected {
        return Err(err(format!(
            "binary_compressed data inflates to {} bytes, the header needs {expected}",
            out.len()
        )));
    }
    Ok(out)
}

/// Reads a `.pcd` point cloud (see the [module docs](self)).
///
/// ```
/// let pcd = b"VERSION 0.7\nFIELDS x y z rgb\nSIZE 4 4 4 4\nTYPE F F F U\nCOUNT 1 1 1 1\n\
///             WIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA ascii\n0.1 0.2 0.3 0\nnan nan nan 0\n";
/// let r = gtpfa::io::pcd::read_pcd(pcd).unwrap();
/// assert_eq!((r.points.len(), r.dropped), (1, 1));
/// assert!(r.notes[0].contains("rgb"));
/// ```
pub fn read_pcd(bytes: &[u8]) -> Result<PointsRead> {
    let h = parse_header(bytes)?;
    let find = |axis: &str| -> Result<(usize, usize)> {
        let mut offset = 0;
        let mut value_index = 0;
        for (i, f) in h.fields.iter().enumerate() {
            if f.name == axis {
                if f.count != 1 {
                    return Err(err(format!("field `{axis}` has COUNT {}; a coordinate has one value", f.count)));
                }
                return Ok((i, if h.data == Data::Ascii { value_index } else { offset }));
            }
            offset += f.bytes();
            value_index += f.count;
        }
        let names: Vec<&str> = h.fields.iter().map(|f| f.name.as_str()).collect();
        Err(err(format!("no field `{axis}` (FIELDS {}); a point cloud needs x, y and z", names.join(" "))))
    };
    let axes = [find("x")?, find("y")?, find("z")?];
    let mut out = match h.data {
        Data::Ascii => read_ascii(bytes, &h, axes)?,
        Data::Binary | Data::Compressed => read_binary(bytes, &h, axes)?,
    };
    let others: Vec<&str> =
        h.fields.iter().map(|f| f.name.as_str()).filter(|n| !matches!(*n, "x" | "y" | "z" | "_")).collect();
    if !others.is_empty() {
        out.notes.push(format!("fields {} are ignored (only x, y, z are used)", others.join(", ")));
    }
    Ok(out)
}

fn read_ascii(bytes: &[u8], h: &Header, axes: [(usize, usize); 3]) -> Result<PointsRead> {
    let values_per_point: usize = h.fields.iter().map(|f| f.count).sum();
    let text = std::str::from_utf8(&bytes[h.start.min(bytes.len())..])
        .map_err(|_| err("DATA ascii holds bytes that are not text"))?;
    // Each point needs at least two bytes of text per value: bound the allocation by the input.
    let mut out = PointsRead::with_capacity(h.points.min(text.len() / (2 * values_per_point.max(1)) + 1));
    let mut line_no = h.data_line;
    for line in text.lines() {
        line_no += 1;
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        let row = out.total;
        if row >= h.points {
            return Err(err(format!("line {line_no}: more data lines than POINTS {}", h.points)));
        }
        let tokens: Vec<&str> = line.split_whitespace().collect();
        if tokens.len() != values_per_point {
            return Err(Error::invalid(
                Location::row(row),
                format!("PCD line {line_no}: {} values, the header's FIELDS need {values_per_point}", tokens.len()),
            ));
        }
        let mut xyz = [0.0_f64; 3];
        for (slot, &(field, k)) in xyz.iter_mut().zip(&axes) {
            let t = tokens[k];
            *slot = t.parse::<f64>().map_err(|_| {
                Error::invalid(
                    Location::field(row, h.fields[field].name.clone()),
                    format!("PCD line {line_no}: `{t}` is not a number"),
                )
            })?;
        }
        out.push(xyz[0], xyz[1], xyz[2]);
    }
    if out.total != h.points {
        return Err(err(format!("the header says POINTS {}, the data has {} lines", h.points, out.total)));
    }
    Ok(out)
}

fn read_binary(bytes: &[u8], h: &Header, axes: [(usize, usize); 3]) -> Result<PointsRead> {
    let record: usize = h.fields.iter().map(Field::bytes).sum();
    let needed = h.points.checked_mul(record).ok_or_else(|| err("POINTS × record size is too large"))?;
    let data = bytes.get(h.start..).unwrap_or_default();
    let inflated;
    // Where value `k` of field `f` starts, for point `r`.
    let (buf, soa) = if h.data == Data::Compressed {
        let sizes = data.get(..8).ok_or_else(|| err("binary_compressed data without its two sizes"))?;
        let compressed = u32::from_le_bytes([sizes[0], sizes[1], sizes[2], sizes[3]]) as usize;
        let raw = u32::from_le_bytes([sizes[4], sizes[5], sizes[6], sizes[7]]) as usize;
        if raw != needed {
            return Err(err(format!(
                "binary_compressed data inflates to {raw} bytes; POINTS {} × {record} bytes per point = {needed}",
                h.points
            )));
        }
        let payload = data
            .get(8..8 + compressed)
            .ok_or_else(|| err(format!("binary_compressed data is truncated: {compressed} bytes declared")))?;
        inflated = lzf_decompress(payload, raw)?;
        (&inflated[..], true)
    } else {
        if data.len() < needed {
            return Err(err(format!(
                "truncated binary data: POINTS {} × {record} bytes per point = {needed} bytes, found {}",
                h.points,
                data.len()
            )));
        }
        if data.len() > needed {
            return Err(err(format!(
                "{} bytes after the binary data of POINTS {} × {record} bytes (does POINTS lie?)",
                data.len() - needed,
                h.points
            )));
        }
        (data, false)
    };
    // Offsets of the fields' blocks in the column-wise (compressed) layout.
    let mut block = Vec::with_capacity(h.fields.len());
    let mut acc = 0;
    for f in &h.fields {
        block.push(acc);
        acc += f.bytes() * h.points;
    }
    let mut out = PointsRead::with_capacity(h.points);
    for r in 0..h.points {
        let mut xyz = [0.0_f64; 3];
        for (slot, &(field, offset)) in xyz.iter_mut().zip(&axes) {
            let f = &h.fields[field];
            let at = if soa { block[field] + r * f.size } else { r * record + offset };
            *slot = f.value(&buf[at..at + f.size]);
        }
        out.push(xyz[0], xyz[1], xyz[2]);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn binary_pcd(fields: &str, size: &str, ty: &str, points: usize, body: &[u8]) -> Vec<u8> {
        let mut v = format!(
            "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS {fields}\nSIZE {size}\nTYPE {ty}\n\
             WIDTH {points}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {points}\nDATA binary\n"
        )
        .into_bytes();
        v.extend_from_slice(body);
        v
    }

    #[test]
    fn ascii_with_colour_and_nan() {
        let pcd = b"VERSION .7\nFIELDS x y z rgb\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\nWIDTH 3\nHEIGHT 1\n\
                    POINTS 3\nDATA ascii\n1 2 3 4.2e6\nnan 0 0 0\n-0.5 0.25 1e-3 0\n";
        let r = read_pcd(pcd).unwrap();
        assert_eq!(r.points.len(), 2);
        assert_eq!((r.total, r.dropped, r.first_dropped), (3, 1, Some(1)));
        assert_eq!(r.points[1].to_array(), [-0.5, 0.25, 0.001]);
    }

    #[test]
    fn ascii_errors_name_row_field_and_line() {
        let pcd = b"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nPOINTS 2\nDATA ascii\n1 2 3\n1 oops 3\n";
        let e = read_pcd(pcd).unwrap_err().to_string();
        assert!(e.contains("row 1") && e.contains("`y`") && e.contains("line 8") && e.contains("oops"), "{e}");
        let short = b"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 3\nPOINTS 3\nDATA ascii\n1 2 3\n";
        assert!(read_pcd(short).unwrap_err().to_string().contains("POINTS 3"));
        let cols = b"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nDATA ascii\n1 2\n";
        assert!(read_pcd(cols).unwrap_err().to_string().contains("2 values"));
    }

    #[test]
    fn binary_records_with_mixed_fields() {
        // x y z as f32, then a u8 label and an f64 intensity: record of 4·3 + 1 + 8 = 21 bytes.
        let mut body = Vec::new();
        for (p, label) in [([0.1_f32, 0.2, 0.3], 7_u8), ([1.0, -2.0, 3.5], 9)] {
            for v in p {
                body.extend_from_slice(&v.to_le_bytes());
            }
            body.push(label);
            body.extend_from_slice(&0.5_f64.to_le_bytes());
        }
        let pcd = binary_pcd("x y z label intensity", "4 4 4 1 8", "F F F U F", 2, &body);
        let r = read_pcd(&pcd).unwrap();
        assert_eq!(r.points[1].to_array(), [1.0, -2.0, 3.5]);
        assert!(r.notes[0].contains("label, intensity"), "{:?}", r.notes);
        // The header lies about the number of points: too little data.
        let lie = binary_pcd("x y z label intensity", "4 4 4 1 8", "F F F U F", 3, &body);
        let e = read_pcd(&lie).unwrap_err().to_string();
        assert!(e.contains("truncated binary data") && e.contains("63"), "{e}");
    }

    #[test]
    fn header_lies_and_gaps_are_named() {
        let wh = b"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 4\nHEIGHT 2\nPOINTS 7\nDATA binary\n";
        assert!(read_pcd(wh).unwrap_err().to_string().contains("POINTS 7 disagrees with WIDTH 4 × HEIGHT 2"));
        let sizes = b"FIELDS x y z\nSIZE 4 4\nTYPE F F F\nWIDTH 1\nDATA binary\n";
        assert!(read_pcd(sizes).unwrap_err().to_string().contains("SIZE has 2 values for 3 FIELDS"));
        let noz = b"FIELDS x y\nSIZE 4 4\nTYPE F F\nWIDTH 0\nDATA ascii\n";
        assert!(read_pcd(noz).unwrap_err().to_string().contains("no field `z`"));
        assert!(read_pcd(b"ply\nformat ascii 1.0\n").unwrap_err().to_string().contains("unknown header key"));
        assert!(read_pcd(b"FIELDS x y z\n").unwrap_err().to_string().contains("DATA"));
    }

    #[test]
    fn binary_compressed_is_column_wise_lzf() {
        // Two points (1, 2, 3) and (1, 2, 3): columns x x y y z z as f32 = 24 bytes. LZF: a
        // literal run of the first 4 bytes (x0), a back-reference copying them (x1), then the
        // remaining 16 bytes as a literal run.
        let col = |v: f32| [v.to_le_bytes(), v.to_le_bytes()].concat();
        let raw = [col(1.0), col(2.0), col(3.0)].concat();
        let mut lzf = vec![3];
        lzf.extend_from_slice(&raw[..4]);
        // Back-reference of length 4 (stored as 4 − 2 = 2 in the top 3 bits), offset 4 − 1 = 3.
        lzf.extend_from_slice(&[2 << 5, 3]);
        lzf.push(15);
        lzf.extend_from_slice(&raw[8..]);
        let mut body = (lzf.len() as u32).to_le_bytes().to_vec();
        body.extend_from_slice(&(raw.len() as u32).to_le_bytes());
        body.extend_from_slice(&lzf);
        let mut pcd = b"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 1\nPOINTS 2\n\
                        DATA binary_compressed\n"
            .to_vec();
        pcd.extend_from_slice(&body);
        let r = read_pcd(&pcd).unwrap();
        assert_eq!(r.points.iter().map(|p| p.to_array()).collect::<Vec<_>>(), vec![[1.0, 2.0, 3.0]; 2]);
        // A back-reference before the start of the output is damage, not a panic.
        assert!(lzf_decompress(&[2 << 5, 9], 4).is_err());
    }
}
