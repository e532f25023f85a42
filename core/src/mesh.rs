//! Triangle meshes from OBJ and STL bytes, validated.
//!
//! The core reads bytes, never files: callers pass the file's content (and, for OBJ files that
//! use several objects, may pick one by name).
//!
//! Errors say where: an OBJ syntax error names its line, a binary STL whose triangle count does
//! not match its size says how many bytes it should have. A leading UTF-8 byte order mark is
//! skipped. A closed mesh must be consistently oriented; one that is inside out (all triangles
//! facing inwards, a negative signed volume) is flipped by [`Mesh::orient_outward`], which the
//! object builder calls and reports as a warning.

use crate::error::{Error, Location, Result};
use crate::math::Vec3;

/// A validated triangle mesh: at least one triangle, finite vertices, indices in range, no
/// degenerate-only input.
#[derive(Clone, Debug, PartialEq)]
pub struct Mesh {
    /// Vertex positions, metres.
    pub vertices: Vec<Vec3>,
    /// Triangles as vertex index triples.
    pub triangles: Vec<[u32; 3]>,
}

/// The mesh file formats the core reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MeshFormat {
    /// Wavefront OBJ (text).
    Obj,
    /// STL, binary or ASCII.
    Stl,
}

impl MeshFormat {
    /// Guesses the format from a file name's extension.
    pub fn from_name(name: &str) -> Option<Self> {
        let lower = name.to_ascii_lowercase();
        if lower.ends_with(".obj") {
            Some(Self::Obj)
        } else if lower.ends_with(".stl") {
            Some(Self::Stl)
        } else {
            None
        }
    }
}

impl Mesh {
    /// Builds and validates a mesh from raw vertices and triangles.
    pub fn new(vertices: Vec<Vec3>, triangles: Vec<[u32; 3]>) -> Result<Self> {
        let m = Self { vertices, triangles };
        m.validate()?;
        Ok(m)
    }

    /// Parses OBJ or STL bytes. All objects of an OBJ file are merged into one mesh.
    pub fn parse(bytes: &[u8], format: MeshFormat) -> Result<Self> {
        match format {
            MeshFormat::Obj => Self::parse_obj(bytes),
            MeshFormat::Stl => Self::parse_stl(bytes),
        }
    }

    fn parse_obj(bytes: &[u8]) -> Result<Self> {
        let bytes = crate::io::strip_bom_bytes(bytes);
        check_obj_lines(bytes)?;
        let mut reader = std::io::BufReader::new(bytes);
        let opts = tobj::LoadOptions { triangulate: true, single_index: false, ..Default::default() };
        let (models, _) =
            tobj::load_obj_buf(&mut reader, &opts, |_| Ok(Default::default())).map_err(|e| Error::parse("OBJ", e))?;
        let mut vertices = Vec::new();
        let mut triangles = Vec::new();
        for m in models {
            let base = u32::try_from(vertices.len()).map_err(|_| Error::parse("OBJ", "too many vertices"))?;
            let pos = &m.mesh.positions;
            vertices.extend(pos.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])));
            let nv = u32::try_from(pos.len() / 3).unwrap_or(u32::MAX);
            for (t, c) in m.mesh.indices.chunks_exact(3).enumerate() {
                if c.iter().any(|&i| i >= nv) {
                    return Err(Error::invalid(
                        Location::field(t, "face"),
                        format!("OBJ object `{}`: face index out of range ({} vertices)", m.name, nv),
                    ));
                }
                triangles.push([base + c[0], base + c[1], base + c[2]]);
            }
        }
        Self::new(vertices, triangles)
    }

    fn parse_stl(bytes: &[u8]) -> Result<Self> {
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
        let mut triangles = Vec::with_capacity(stl.faces.len());
        for f in &stl.faces {
            let idx = f.vertices.map(|i| u32::try_from(i).unwrap_or(u32::MAX));
            triangles.push(idx);
        }
        Self::new(vertices, triangles)
    }

    /// Checks the mesh: non-empty, finite vertices, indices in range, non-zero area, and that it
    /// is closed (every edge shared by exactly two triangles) and consistently oriented (the two
    /// triangles at an edge run along it in opposite directions), which volume and inside tests
    /// need.
    pub fn validate(&self) -> Result<()> {
        if self.triangles.is_empty() || self.vertices.len() < 3 {
            return Err(Error::invalid(Location::default(), "mesh is empty (no triangles)"));
        }
        if let Some(i) = self.vertices.iter().position(|v| !v.is_finite()) {
            return Err(Error::invalid(Location::field(i, "vertex"), "vertex has a NaN or infinite coordinate"));
        }
        let n = self.vertices.len();
        if let Some(t) = self.triangles.iter().position(|t| t.iter().any(|&i| i as usize >= n)) {
            return Err(Error::invalid(
                Location::field(t, "triangle"),
                format!("vertex index out of range ({n} vertices)"),
            ));
        }
        let area: f32 = self.triangles.iter().map(|t| self.triangle_area(t)).sum();
        if area <= 1e-12 {
            return Err(Error::invalid(Location::default(), "mesh has zero surface area (all triangles degenerate)"));
        }
        self.check_closed()
    }

    fn triangle_area(&self, t: &[u32; 3]) -> f32 {
        let [a, b, c] = t.map(|i| self.vertices[i as usize]);
        0.5 * (b - a).cross(c - a).length()
    }

    /// Every undirected edge (after merging coincident vertices) must be used by exactly two
    /// triangles; otherwise the mesh has holes or non-manifold edges.
    fn check_closed(&self) -> Result<()> {
        use std::collections::HashMap;
        // Merge vertices that coincide (STL repeats them per face).
        let key = |v: Vec3| ((v.x * 1e6).round() as i64, (v.y * 1e6).round() as i64, (v.z * 1e6).round() as i64);
        let mut ids: HashMap<(i64, i64, i64), u32> = HashMap::new();
        let canon: Vec<u32> = self
            .vertices
            .iter()
            .map(|&v| {
                let next = u32::try_from(ids.len()).unwrap_or(u32::MAX);
                *ids.entry(key(v)).or_insert(next)
            })
            .collect();
        // Per undirected edge: how many triangles use it, and the sum of their directions along
        // it (+1 from the lower to the higher vertex id, -1 back), 0 when consistently oriented.
        let mut edges: HashMap<(u32, u32), (u32, i32)> = HashMap::new();
        for t in &self.triangles {
            let c = t.map(|i| canon[i as usize]);
            if c[0] == c[1] || c[1] == c[2] || c[0] == c[2] {
                continue; // degenerate triangle, ignored
            }
            for (a, b) in [(c[0], c[1]), (c[1], c[2]), (c[2], c[0])] {
                let e = edges.entry((a.min(b), a.max(b))).or_default();
                e.0 += 1;
                e.1 += if a < b { 1 } else { -1 };
            }
        }
        let open = edges.values().filter(|e| e.0 == 1).count();
        let non_manifold = edges.values().filter(|e| e.0 > 2).count();
        if open > 0 || non_manifold > 0 {
            return Err(Error::invalid(
                Location::default(),
                format!(
                    "mesh is not a closed manifold: {open} boundary edge(s), {non_manifold} edge(s) shared by more than two triangles"
                ),
            ));
        }
        let same_way = edges.values().filter(|e| e.1 != 0).count();
        if same_way > 0 {
            return Err(Error::invalid(
                Location::default(),
                format!(
                    "mesh is not consistently oriented: at {same_way} edge(s) both triangles run the same way \
                     (some triangles are flipped against their neighbours)"
                ),
            ));
        }
        Ok(())
    }

    /// The signed volume enclosed by the triangles, m³: positive when they wind
    /// counter-clockwise seen from outside (normals pointing out), negative for an inside-out
    /// mesh. Meaningful for closed, consistently oriented meshes (what [`Mesh::validate`]
    /// accepts).
    pub fn signed_volume(&self) -> f64 {
        let Some(&o) = self.vertices.first() else { return 0.0 };
        let v = |i: u32| {
            let p = self.vertices.get(i as usize).copied().unwrap_or(o) - o;
            [f64::from(p.x), f64::from(p.y), f64::from(p.z)]
        };
        let six_v: f64 = self
            .triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(v);
                let cross = [b[1] * c[2] - b[2] * c[1], b[2] * c[0] - b[0] * c[2], b[0] * c[1] - b[1] * c[0]];
                a[0] * cross[0] + a[1] * cross[1] + a[2] * cross[2]
            })
            .sum();
        six_v / 6.0
    }

    /// Flips every triangle of an inside-out mesh (negative [`Mesh::signed_volume`]) so that the
    /// normals point outwards; returns the signed volume found when it flipped, `None` when the
    /// mesh was already outward-facing.
    ///
    /// ```
    /// use gtpfa::mesh::Mesh;
    /// use gtpfa::math::Vec3;
    /// let v = vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::Z];
    /// let outward = vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]];
    /// let inward: Vec<[u32; 3]> = outward.iter().map(|&[a, b, c]| [a, c, b]).collect();
    /// let mut m = Mesh::new(v, inward).unwrap();
    /// assert!(m.signed_volume() < 0.0);
    /// assert!(m.orient_outward().is_some());
    /// assert!((m.signed_volume() - 1.0 / 6.0).abs() < 1e-9);
    /// assert_eq!(m.orient_outward(), None);
    /// ```
    pub fn orient_outward(&mut self) -> Option<f64> {
        let v = self.signed_volume();
        if v < 0.0 {
            for t in &mut self.triangles {
                t.swap(1, 2);
            }
            Some(v)
        } else {
            None
        }
    }

    /// Scales every vertex.
    #[must_use]
    pub fn scaled(mut self, s: Vec3) -> Self {
        for v in &mut self.vertices {
            *v *= s;
        }
        self
    }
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

/// Checks the lines of an OBJ file that tobj reads (vertices, texture coordinates, normals,
/// faces) the way tobj reads them, so that a syntax error names its line (tobj's errors do not)
/// and nothing tobj would accept is refused. Face vertex indices must exist in the file.
fn check_obj_lines(bytes: &[u8]) -> Result<()> {
    let err = |line: usize, msg: String| Error::parse("OBJ", format!("line {line}: {msg}"));
    let lines = || bytes.split(|&b| b == b'\n').enumerate().map(|(i, l)| (i + 1, l));
    let total =
        lines().filter(|(_, l)| l.split(|b| b.is_ascii_whitespace()).find(|w| !w.is_empty()) == Some(b"v")).count();
    let mut seen = 0usize;
    for (n, raw) in lines() {
        let line = std::str::from_utf8(raw).map_err(|e| err(n, format!("not UTF-8 text ({e})")))?;
        let mut words = line.split_whitespace();
        let numbers = |words: &mut std::str::SplitWhitespace<'_>, k: usize, what: &str| -> Result<Vec<f32>> {
            let mut out = Vec::with_capacity(k);
            for _ in 0..k {
                let Some(w) = words.next() else {
                    return Err(err(n, format!("{what} needs {k} numbers, found {}", out.len())));
                };
                let x: f32 = w.parse().map_err(|_| err(n, format!("{what}: `{w}` is not a number")))?;
                if !x.is_finite() {
                    return Err(err(n, format!("{what}: `{w}` is not a finite number")));
                }
                out.push(x);
            }
            Ok(out)
        };
        match words.next() {
            Some("v") => {
                numbers(&mut words, 3, "vertex (v x y z)")?;
                let rest: Vec<&str> = words.collect();
                match rest.as_slice() {
                    [] => {}
                    [w] => {
                        let x: f32 = w.parse().map_err(|_| err(n, format!("vertex weight `{w}` is not a number")))?;
                        if !x.is_finite() || x == 0.0 {
                            return Err(err(n, format!("vertex weight w = {w} must be finite and not 0")));
                        }
                    }
                    [_, _, _] => {}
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
                seen += 1;
            }
            Some("vt") => drop(numbers(&mut words, 2, "texture coordinate (vt u v)")?),
            Some("vn") => drop(numbers(&mut words, 3, "normal (vn x y z)")?),
            Some(kind @ ("f" | "l")) => {
                let mut k = 0;
                for w in words {
                    k += 1;
                    let parts: Vec<&str> = w.split('/').collect();
                    if parts.len() > 3 {
                        return Err(err(n, format!("face entry `{w}` has more than v/vt/vn")));
                    }
                    for p in parts.iter().skip(1).filter(|p| !p.is_empty()) {
                        p.parse::<isize>().map_err(|_| err(n, format!("face entry `{w}`: `{p}` is not an index")))?;
                    }
                    let i: isize = parts[0]
                        .parse()
                        .map_err(|_| err(n, format!("face entry `{w}`: `{}` is not a vertex index", parts[0])))?;
                    let ok = match i {
                        0 => return Err(err(n, format!("face entry `{w}`: vertex index 0 (OBJ indices start at 1)"))),
                        i if i < 0 => i.unsigned_abs() <= seen,
                        i => i.unsigned_abs() <= total,
                    };
                    if !ok {
                        return Err(err(
                            n,
                            format!(
                                "face entry `{w}`: vertex index {i} is out of range ({} vertices {})",
                                if i < 0 { seen } else { total },
                                if i < 0 { "so far" } else { "in the file" }
                            ),
                        ));
                    }
                }
                if kind == "f" && k < 3 {
                    return Err(err(n, format!("a face needs at least 3 vertices, found {k}")));
                }
            }
            _ => {}
        }
    }
    Ok(())
}
