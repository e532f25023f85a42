//! Wavefront OBJ: vertices, faces (polygons fan-triangulated), and the groups that name parts.
//!
//! Read by hand rather than through a general OBJ loader so that every error names its line,
//! negative (relative) indices and forward references work, and group and material names come
//! through even when the `.mtl` file is absent. Parts: the faces after `g name` or `o name`
//! belong to part `name` (both keywords start a part; the same name later continues it); when
//! the file has no groups, `usemtl name` does the same; faces before the first name belong to
//! part `body`. Texture coordinates, normals, `l` lines and everything else are checked for
//! syntax and otherwise ignored.

use std::collections::HashMap;

use super::{Mesh, PartedMesh};
use crate::error::{Error, Result};
use crate::math::Vec3;

/// The part name of faces that come before any group or material name, and of a whole mesh
/// that names no parts.
pub const UNNAMED_PART: &str = "body";

/// Interned names: name -> index, in first-appearance order.
#[derive(Default)]
struct Names {
    list: Vec<String>,
    index: HashMap<String, u32>,
}

impl Names {
    fn get(&mut self, name: &str) -> u32 {
        if let Some(&k) = self.index.get(name) {
            return k;
        }
        let k = u32::try_from(self.list.len()).unwrap_or(u32::MAX);
        self.list.push(name.to_owned());
        self.index.insert(name.to_owned(), k);
        k
    }
}

fn err(line: usize, msg: impl std::fmt::Display) -> Error {
    Error::parse("OBJ", format!("line {line}: {msg}"))
}

/// Reads `k` finite numbers.
fn numbers<'a>(words: &mut impl Iterator<Item = &'a str>, k: usize, what: &str, line: usize) -> Result<[f32; 3]> {
    let mut out = [0.0; 3];
    for (got, slot) in out.iter_mut().enumerate().take(k) {
        let Some(w) = words.next() else {
            return Err(err(line, format!("{what} needs {k} numbers, found {got}")));
        };
        let x: f32 = w.parse().map_err(|_| err(line, format!("{what}: `{w}` is not a number")))?;
        if !x.is_finite() {
            return Err(err(line, format!("{what}: `{w}` is not a finite number")));
        }
        *slot = x;
    }
    Ok(out)
}

/// Parses OBJ bytes (not yet validated beyond index ranges).
pub(super) fn parse(bytes: &[u8]) -> Result<PartedMesh> {
    let bytes = crate::io::strip_bom_bytes(bytes);
    let lines = || bytes.split(|&b| b == b'\n').enumerate().map(|(i, l)| (i + 1, l));
    // Positive indices may refer to vertices defined further down: count them first.
    let total =
        lines().filter(|(_, l)| l.split(|b| b.is_ascii_whitespace()).find(|w| !w.is_empty()) == Some(b"v")).count();
    let mut vertices: Vec<Vec3> = Vec::with_capacity(total);
    let mut triangles: Vec<[u32; 3]> = Vec::new();
    let mut tri_group: Vec<u32> = Vec::new();
    let mut tri_material: Vec<u32> = Vec::new();
    let mut groups = Names::default();
    let mut materials = Names::default();
    let none = u32::MAX;
    let (mut group, mut material) = (none, none);
    let mut polygon: Vec<u32> = Vec::new();
    for (n, raw) in lines() {
        let line = std::str::from_utf8(raw).map_err(|e| err(n, format!("not UTF-8 text ({e})")))?;
        let line = line.split('#').next().unwrap_or("");
        let mut words = line.split_whitespace();
        match words.next() {
            Some("v") => {
                let mut p = Vec3::from(numbers(&mut words, 3, "vertex (v x y z)", n)?);
                let rest: Vec<&str> = words.collect();
                match rest.as_slice() {
                    [] | [_, _, _] => {} // plain, or with a colour
                    [w] => {
                        let x: f32 = w.parse().map_err(|_| err(n, format!("vertex weight `{w}` is not a number")))?;
                        if !x.is_finite() || x == 0.0 {
                            return Err(err(n, format!("vertex weight w = {w} must be finite and not 0")));
                        }
                        p /= x;
                    }
                    more => {
                        return Err(err(
                            n,
                            format!(
                                "a vertex is `v x y z`, `v x y z w` or `v x y z r g b`; found {} numbers",
                                3 + more.len()
                            ),
                        ));
                    }
                }
                vertices.push(p);
            }
            Some("vt") => drop(numbers(&mut words, 2, "texture coordinate (vt u v)", n)?),
            Some("vn") => drop(numbers(&mut words, 3, "normal (vn x y z)", n)?),
            Some(kind @ ("f" | "l")) => {
                polygon.clear();
                let seen = vertices.len();
                for w in words {
                    let parts: Vec<&str> = w.split('/').collect();
                    if parts.len() > 3 {
                        return Err(err(n, format!("face entry `{w}` has more than v/vt/vn")));
                    }
                    for p in parts.iter().skip(1).filter(|p| !p.is_empty()) {
                        p.parse::<i64>().map_err(|_| err(n, format!("face entry `{w}`: `{p}` is not an index")))?;
                    }
                    let i: i64 = parts[0]
                        .parse()
                        .map_err(|_| err(n, format!("face entry `{w}`: `{}` is not a vertex index", parts[0])))?;
                    // 1-based from the start, or negative: counted back from the last vertex so far.
                    let absolute = match i {
                        0 => return Err(err(n, format!("face entry `{w}`: vertex index 0 (OBJ indices start at 1)"))),
                        i if i < 0 => (seen as i64 + i >= 0).then(|| seen as i64 + i),
                        i => (i as u64 <= total as u64).then_some(i - 1),
                    };
                    let Some(absolute) = absolute.and_then(|a| u32::try_from(a).ok()) else {
                        return Err(err(
                            n,
                            format!(
                                "face entry `{w}`: vertex index {i} is out of range ({} vertices {})",
                                if i < 0 { seen } else { total },
                                if i < 0 { "so far" } else { "in the file" }
                            ),
                        ));
                    };
                    polygon.push(absolute);
                }
                if kind == "l" {
                    continue;
                }
                if polygon.len() < 3 {
                    return Err(err(n, format!("a face needs at least 3 vertices, found {}", polygon.len())));
                }
                for k in 1..polygon.len() - 1 {
                    triangles.push([polygon[0], polygon[k], polygon[k + 1]]);
                    tri_group.push(group);
                    tri_material.push(material);
                }
            }
            Some("g" | "o") => {
                let name = words.collect::<Vec<_>>().join(" ");
                group = if name.is_empty() { none } else { groups.get(&name) };
            }
            Some("usemtl") => {
                let name = words.collect::<Vec<_>>().join(" ");
                material = if name.is_empty() { none } else { materials.get(&name) };
            }
            _ => {}
        }
    }
    let mesh = Mesh { vertices, triangles };
    // Groups name the parts when any face has one; else materials; else there are no parts.
    let by = if tri_group.iter().any(|&g| g != none) {
        Some((tri_group, groups.list))
    } else if tri_material.iter().any(|&m| m != none) {
        Some((tri_material, materials.list))
    } else {
        None
    };
    let Some((of, names)) = by else { return Ok(PartedMesh::unnamed(mesh)) };
    // Renumber to the names that have faces, in first-appearance order, `body` for the rest.
    let mut parts = Names::default();
    let triangle_part =
        of.iter().map(|&k| parts.get(names.get(k as usize).map_or(UNNAMED_PART, String::as_str))).collect();
    Ok(PartedMesh { mesh, parts: parts.list, triangle_part })
}
