//! STL, ASCII and binary (through `stl_io`), with the size of a binary file checked against
//! its triangle count.

use super::Mesh;
use crate::error::{Error, Result};
use crate::math::Vec3;

/// Parses STL bytes into a mesh (not yet validated).
pub(super) fn parse(bytes: &[u8]) -> Result<Mesh> {
    // stl_io takes a file whose first line starts with `solid ` for ASCII, anything else for
    // binary. Some exporters start binary headers with `solid ` too: such a file is read as
    // binary when the ASCII reading fails and its size is exactly what its count says.
    let text = crate::io::strip_bom_bytes(bytes);
    let stl = if text.starts_with(b"solid ") {
        match stl_io::read_stl(&mut std::io::Cursor::new(text)) {
            Ok(stl) => stl,
            Err(e) if binary_stl_size(bytes).is_err() => {
                return Err(Error::parse("STL", format!("ASCII STL: {e}")));
            }
            Err(_) => read_binary_stl(bytes)?,
        }
    } else {
        read_binary_stl(bytes)?
    };
    let vertices = stl.vertices.iter().map(|v| Vec3::new(v[0], v[1], v[2])).collect();
    let triangles = stl.faces.iter().map(|f| f.vertices.map(|i| u32::try_from(i).unwrap_or(u32::MAX))).collect();
    Ok(Mesh { vertices, triangles })
}

/// The size a binary STL must have by its triangle count: `Ok(count)` when it has exactly that,
/// else the message.
fn binary_stl_size(bytes: &[u8]) -> Result<u32> {
    const HEADER: usize = 84;
    if bytes.len() < HEADER {
        return Err(Error::parse(
            "STL",
            format!(
                "binary STL is {} bytes, shorter than its {HEADER}-byte header (80 bytes of text and the triangle count)",
                bytes.len()
            ),
        ));
    }
    let count = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]);
    let expected = HEADER as u64 + 50 * u64::from(count);
    let actual = bytes.len() as u64;
    if actual != expected {
        let what = if actual < expected { "truncated" } else { "trailing bytes, or a wrong triangle count" };
        return Err(Error::parse(
            "STL",
            format!(
                "binary STL header says {count} triangles, which take {expected} bytes (84 + 50 x {count}), \
                 but the file has {actual} bytes ({what})"
            ),
        ));
    }
    Ok(count)
}

fn read_binary_stl(bytes: &[u8]) -> Result<stl_io::IndexedMesh> {
    binary_stl_size(bytes)?;
    stl_io::read_stl(&mut std::io::Cursor::new(bytes)).map_err(|e| Error::parse("STL", format!("binary STL: {e}")))
}
