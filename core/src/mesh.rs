//! Triangle meshes from OBJ and STL bytes, validated.
//!
//! The core reads bytes, never files: callers pass the file's content (and, for OBJ files that
//! use several objects, may pick one by name).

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
        let mut cursor = std::io::Cursor::new(bytes);
        let stl = stl_io::read_stl(&mut cursor).map_err(|e| Error::parse("STL", e))?;
        let vertices = stl.vertices.iter().map(|v| Vec3::new(v[0], v[1], v[2])).collect();
        let mut triangles = Vec::with_capacity(stl.faces.len());
        for f in &stl.faces {
            let idx = f.vertices.map(|i| u32::try_from(i).unwrap_or(u32::MAX));
            triangles.push(idx);
        }
        Self::new(vertices, triangles)
    }

    /// Checks the mesh: non-empty, finite vertices, indices in range, non-zero area, and that it
    /// is closed (every edge shared by exactly two triangles), which volume and inside tests need.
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
        let mut edges: HashMap<(u32, u32), u32> = HashMap::new();
        for t in &self.triangles {
            let c = t.map(|i| canon[i as usize]);
            if c[0] == c[1] || c[1] == c[2] || c[0] == c[2] {
                continue; // degenerate triangle, ignored
            }
            for (a, b) in [(c[0], c[1]), (c[1], c[2]), (c[2], c[0])] {
                *edges.entry((a.min(b), a.max(b))).or_default() += 1;
            }
        }
        let open = edges.values().filter(|&&k| k == 1).count();
        let non_manifold = edges.values().filter(|&&k| k > 2).count();
        if open > 0 || non_manifold > 0 {
            return Err(Error::invalid(
                Location::default(),
                format!(
                    "mesh is not a closed manifold: {open} boundary edge(s), {non_manifold} edge(s) shared by more than two triangles"
                ),
            ));
        }
        Ok(())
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
