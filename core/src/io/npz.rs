//! numpy `.npz` archives: a zip file of `.npy` members, as `np.savez` (stored) and
//! `np.savez_compressed` (deflated) write them.
//!
//! [`Npz::parse`] reads the zip's central directory (zip64 records included, as numpy writes
//! large archives); [`Npz::array`] reads one member and decodes it as an [`NpyValue`]: a numeric
//! array of any float, integer or boolean dtype, or an object array, whose pickle is read by
//! [`super::pickle`] (never executed). Members are checked against their CRC-32, inflated into at
//! most the size their directory entry declares, and that size is bounded by deflate's largest
//! compression ratio, so a small file cannot expand into a huge allocation. Encrypted members and
//! compression methods other than stored (0) and deflate (8) are errors.

use std::borrow::Cow;

use super::ndarray::{NdArray, NumDtype, decode};
use super::npy::{parse_raw_preamble, shape_str};
use super::pickle::{Value, unpickle};
use crate::error::{Error, Result};

const FORMAT: &str = "npz";

/// Deflate cannot compress better than about 1032 : 1; a member claiming more is corrupt.
const MAX_DEFLATE_RATIO: u64 = 1032;

/// One member of the archive, as its central directory entry describes it.
#[derive(Clone, Debug)]
struct Member {
    name: String,
    method: u16,
    flags: u16,
    crc: u32,
    compressed: u64,
    uncompressed: u64,
    local_offset: u64,
}

/// A parsed `.npz` archive over its bytes.
#[derive(Debug)]
pub struct Npz<'a> {
    bytes: &'a [u8],
    members: Vec<Member>,
}

/// The content of one `.npy` member.
#[derive(Clone, Debug, PartialEq)]
pub enum NpyValue {
    /// A numeric array.
    Numeric(NdArray),
    /// An object array (`dtype('O')`), read from its pickle: its shape and items in C order.
    Objects(Vec<usize>, Vec<Value>),
}

fn err(msg: impl std::fmt::Display) -> Error {
    Error::parse(FORMAT, msg)
}

fn u16_at(b: &[u8], at: usize) -> Option<u16> {
    Some(u16::from_le_bytes(b.get(at..at + 2)?.try_into().ok()?))
}

fn u32_at(b: &[u8], at: usize) -> Option<u32> {
    Some(u32::from_le_bytes(b.get(at..at + 4)?.try_into().ok()?))
}

fn u64_at(b: &[u8], at: usize) -> Option<u64> {
    Some(u64::from_le_bytes(b.get(at..at + 8)?.try_into().ok()?))
}

fn to_usize(v: u64, what: &str) -> Result<usize> {
    usize::try_from(v).map_err(|_| err(format!("{what} {v} is too large")))
}

impl<'a> Npz<'a> {
    /// Reads the archive's directory. Errors when `bytes` is not a zip archive or its directory
    /// is damaged.
    pub fn parse(bytes: &'a [u8]) -> Result<Self> {
        const EOCD: u32 = 0x0605_4b50;
        if bytes.len() < 22 {
            return Err(err(format!("not a zip archive: {} bytes is shorter than its end record", bytes.len())));
        }
        // The end record sits in the last 22 + 65535 bytes (its comment is at most 64 KiB).
        let lowest = bytes.len().saturating_sub(22 + 0xffff);
        let eocd = (lowest..=bytes.len() - 22).rev().find(|&i| u32_at(bytes, i) == Some(EOCD)).ok_or_else(|| {
            err("not a zip archive (no end-of-central-directory record); an .npz is what np.savez writes")
        })?;
        let rd16 = |at| u16_at(bytes, at).ok_or_else(|| err("truncated end record"));
        let rd32 = |at| u32_at(bytes, at).ok_or_else(|| err("truncated end record"));
        let mut count = u64::from(rd16(eocd + 10)?);
        let mut cd_size = u64::from(rd32(eocd + 12)?);
        let mut cd_offset = u64::from(rd32(eocd + 16)?);
        if count == 0xffff || cd_size == 0xffff_ffff || cd_offset == 0xffff_ffff {
            // zip64: a locator right before the end record points at the zip64 end record.
            let loc = eocd.checked_sub(20).ok_or_else(|| err("zip64 archive without its locator"))?;
            if u32_at(bytes, loc) != Some(0x0706_4b50) {
                return Err(err("zip64 archive without its locator"));
            }
            let at = to_usize(u64_at(bytes, loc + 8).unwrap_or(u64::MAX), "zip64 record offset")?;
            if u32_at(bytes, at) != Some(0x0606_4b50) {
                return Err(err("zip64 end record missing where its locator points"));
            }
            count = u64_at(bytes, at + 32).ok_or_else(|| err("truncated zip64 end record"))?;
            cd_size = u64_at(bytes, at + 40).ok_or_else(|| err("truncated zip64 end record"))?;
            cd_offset = u64_at(bytes, at + 48).ok_or_else(|| err("truncated zip64 end record"))?;
        }
        let start = to_usize(cd_offset, "central directory offset")?;
        let end = start
            .checked_add(to_usize(cd_size, "central directory size")?)
            .filter(|&e| e <= bytes.len())
            .ok_or_else(|| err("the central directory lies outside the file (truncated archive?)"))?;
        let dir = &bytes[start..end];
        if count > (dir.len() / 46) as u64 {
            return Err(err(format!("the end record claims {count} members, more than the directory can hold")));
        }
        let mut members = Vec::with_capacity(count as usize);
        let mut at = 0_usize;
        for k in 0..count {
            let bad = || err(format!("central directory entry {k} is damaged"));
            if u32_at(dir, at) != Some(0x0201_4b50) {
                return Err(bad());
            }
            let flags = u16_at(dir, at + 8).ok_or_else(bad)?;
            let method = u16_at(dir, at + 10).ok_or_else(bad)?;
            let crc = u32_at(dir, at + 16).ok_or_else(bad)?;
            let mut compressed = u64::from(u32_at(dir, at + 20).ok_or_else(bad)?);
            let mut uncompressed = u64::from(u32_at(dir, at + 24).ok_or_else(bad)?);
            let name_len = usize::from(u16_at(dir, at + 28).ok_or_else(bad)?);
            let extra_len = usize::from(u16_at(dir, at + 30).ok_or_else(bad)?);
            let comment_len = usize::from(u16_at(dir, at + 32).ok_or_else(bad)?);
            let mut local_offset = u64::from(u32_at(dir, at + 42).ok_or_else(bad)?);
            let name = dir.get(at + 46..at + 46 + name_len).ok_or_else(bad)?;
            let name = String::from_utf8_lossy(name).into_owned();
            let extra = dir.get(at + 46 + name_len..at + 46 + name_len + extra_len).ok_or_else(bad)?;
            // The zip64 extra field (id 1) holds, in order, the sizes and offset that are 0xffffffff.
            let mut e = 0;
            while e + 4 <= extra.len() {
                let id = u16_at(extra, e).unwrap_or(0);
                let len = usize::from(u16_at(extra, e + 2).unwrap_or(0));
                let body = extra.get(e + 4..e + 4 + len).ok_or_else(bad)?;
                if id == 1 {
                    let mut p = 0;
                    for slot in [&mut uncompressed, &mut compressed, &mut local_offset] {
                        if *slot == 0xffff_ffff {
                            *slot = u64_at(body, p).ok_or_else(bad)?;
                            p += 8;
                        }
                    }
                }
                e += 4 + len;
            }
            members.push(Member { name, method, flags, crc, compressed, uncompressed, local_offset });
            at += 46 + name_len + extra_len + comment_len;
        }
        Ok(Self { bytes, members })
    }

    /// The member names, `.npy` suffix removed (the keys `np.load` gives), in archive order.
    pub fn names(&self) -> Vec<&str> {
        self.members.iter().map(|m| m.name.strip_suffix(".npy").unwrap_or(&m.name)).collect()
    }

    /// The raw bytes of the member `name` (with or without `.npy`), inflated and CRC-checked;
    /// `None` when the archive has no such member.
    pub fn member_bytes(&self, name: &str) -> Option<Result<Cow<'a, [u8]>>> {
        let m = self.members.iter().find(|m| m.name == name || m.name.strip_suffix(".npy") == Some(name))?;
        Some(self.extract(m))
    }

    fn extract(&self, m: &Member) -> Result<Cow<'a, [u8]>> {
        let name = &m.name;
        if m.flags & 1 != 0 {
            return Err(err(format!("member {name} is encrypted")));
        }
        let lo = to_usize(m.local_offset, "member offset")?;
        if u32_at(self.bytes, lo) != Some(0x0403_4b50) {
            return Err(err(format!("member {name}: no local header at offset {lo} (damaged archive)")));
        }
        let name_len = usize::from(u16_at(self.bytes, lo + 26).unwrap_or(0));
        let extra_len = usize::from(u16_at(self.bytes, lo + 28).unwrap_or(0));
        let start = lo + 30 + name_len + extra_len;
        let data = start
            .checked_add(to_usize(m.compressed, "member size")?)
            .and_then(|end| self.bytes.get(start..end))
            .ok_or_else(|| err(format!("member {name} is truncated ({} bytes declared)", m.compressed)))?;
        let out: Cow<'a, [u8]> = match m.method {
            0 => {
                if m.compressed != m.uncompressed {
                    return Err(err(format!("stored member {name} has two different sizes")));
                }
                Cow::Borrowed(data)
            }
            8 => {
                if m.uncompressed > m.compressed.saturating_mul(MAX_DEFLATE_RATIO).saturating_add(1024) {
                    return Err(err(format!(
                        "member {name} claims {} bytes from {} compressed bytes, more than deflate can give",
                        m.uncompressed, m.compressed
                    )));
                }
                let limit = to_usize(m.uncompressed, "member size")?;
                let v = miniz_oxide::inflate::decompress_to_vec_with_limit(data, limit)
                    .map_err(|e| err(format!("member {name}: bad deflate data ({:?})", e.status)))?;
                if v.len() != limit {
                    return Err(err(format!("member {name}: inflated to {} bytes, {limit} declared", v.len())));
                }
                Cow::Owned(v)
            }
            other => {
                return Err(err(format!(
                    "member {name} uses compression method {other}; only stored (0) and deflate (8), what numpy writes, are read"
                )));
            }
        };
        let crc = crc32fast::hash(&out);
        if crc != m.crc {
            return Err(err(format!("member {name}: CRC-32 mismatch (damaged archive)")));
        }
        Ok(out)
    }

    /// Member `name` (with or without `.npy`) decoded as an array; `None` when absent.
    pub fn array(&self, name: &str) -> Option<Result<NpyValue>> {
        let bytes = self.member_bytes(name)?;
        Some(bytes.and_then(|b| read_npy_value(&b).map_err(|e| err(format!("member {name}: {e}")))))
    }
}

/// Decodes `.npy` bytes holding any numeric array or an object array.
///
/// ```
/// use gtpfa::io::npz::{NpyValue, read_npy_value};
/// let mut npy = b"\x93NUMPY\x01\x00\x76\x00".to_vec();
/// let dict = "{'descr': '<i2', 'fortran_order': False, 'shape': (2,), }";
/// npy.extend_from_slice(format!("{dict:<117}\n").as_bytes());
/// npy.extend_from_slice(&[0xff, 0xff, 7, 0]);
/// let NpyValue::Numeric(a) = read_npy_value(&npy).unwrap() else { panic!() };
/// assert_eq!(a.data, vec![-1.0, 7.0]);
/// ```
pub fn read_npy_value(bytes: &[u8]) -> Result<NpyValue> {
    let (h, start) = parse_raw_preamble(bytes)?;
    let data = bytes.get(start..).unwrap_or_default();
    let shape: Vec<usize> = h
        .shape
        .iter()
        .map(|&d| {
            usize::try_from(d).map_err(|_| Error::parse("npy", format!("shape {} is too large", shape_str(&h.shape))))
        })
        .collect::<Result<_>>()?;
    if h.descr == "|O" || h.descr == "O" {
        return match unpickle(data)? {
            Value::ObjectArray(s, items) => Ok(NpyValue::Objects(s, items)),
            other => Err(Error::parse(
                "npy",
                format!("object array holds a pickled {} instead of an array", other.type_name()),
            )),
        };
    }
    let dtype = NumDtype::parse(&h.descr, true).ok_or_else(|| {
        Error::parse("npy", format!("dtype '{}' is not supported (numeric arrays and object arrays are read)", h.descr))
    })?;
    Ok(NpyValue::Numeric(decode("npy", "array", dtype, &shape, h.fortran_order, data)?))
}
