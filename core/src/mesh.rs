//! Triangle meshes from OBJ, STL, PLY and glTF/GLB bytes: parsed, checked and repaired.
//!
//! The core reads bytes, never files: callers pass the file's content, and for formats that
//! refer to other files (a `.gltf` with an external `.bin`) a resolver that supplies their bytes.
//!
//! Two levels:
//!
//! - [`Mesh`]: vertices and triangles. [`Mesh::new`] refuses what is truly broken: no triangles,
//!   a NaN or infinite vertex (it says which), a triangle indexing a missing vertex, zero total
//!   area. Open, non-manifold or inconsistently oriented meshes are *accepted*: real meshes from
//!   scanners and asset libraries are often like that.
//! - [`PartedMesh`]: a mesh whose triangles carry a part name: OBJ `g`/`o` groups (or `usemtl`
//!   materials when there are no groups), glTF nodes or meshes. Its [`PartedMesh::repair`]
//!   merges duplicate vertices, drops degenerate and repeated triangles, makes the orientation
//!   consistent and outward, and reports what it found ([`Topology`], [`Repair`]).
//!
//! What a mesh is used for decides what it must be: collisions, contacts and ray casts work on
//! any triangle soup, while inside tests and mass properties need a closed volume. The object
//! builder ([`crate::object`]) uses the whole closed surface for those when the mesh is closed,
//! and a closed proxy (the convex hull) where it is not, with a warning saying so.
//!
//! Errors say where: an OBJ syntax error names its line, a PLY error its element and row, a
//! binary STL whose triangle count does not match its size says how many bytes it should have.
//! A leading UTF-8 byte order mark is skipped.

mod gltf;
mod obj;
mod stl;

use std::collections::HashMap;

use crate::error::{Error, Location, Result};
use crate::math::Vec3;

pub use gltf::MAX_GLTF_TRIANGLES;
pub use obj::UNNAMED_PART;

/// A triangle mesh: at least one triangle, finite vertices, indices in range, non-zero area.
/// It may be open, non-manifold or inconsistently oriented (see [`Mesh::topology`]).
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
    /// Wavefront OBJ (text); `g`/`o` groups or `usemtl` materials are parts.
    Obj,
    /// STL, binary or ASCII.
    Stl,
    /// PLY, ASCII or binary (little or big endian).
    Ply,
    /// glTF 2.0 JSON (`.gltf`): buffers embedded as data URIs or external through the resolver.
    Gltf,
    /// glTF 2.0 binary (`.glb`).
    Glb,
}

impl MeshFormat {
    /// Every format with its file extensions.
    pub const ALL: [(Self, &'static str); 5] =
        [(Self::Obj, "obj"), (Self::Stl, "stl"), (Self::Ply, "ply"), (Self::Gltf, "gltf"), (Self::Glb, "glb")];

    /// Guesses the format from a file name's extension (case-insensitive).
    ///
    /// ```
    /// use gtpfa::mesh::MeshFormat;
    /// assert_eq!(MeshFormat::from_name("scans/Mug.PLY"), Some(MeshFormat::Ply));
    /// assert_eq!(MeshFormat::from_name("mug.dae"), None);
    /// ```
    pub fn from_name(name: &str) -> Option<Self> {
        let ext = name.rsplit_once('.')?.1.to_ascii_lowercase();
        Self::ALL.iter().find(|(_, e)| *e == ext).map(|(f, _)| *f)
    }

    /// The format's name in messages.
    pub fn name(self) -> &'static str {
        match self {
            Self::Obj => "OBJ",
            Self::Stl => "STL",
            Self::Ply => "PLY",
            Self::Gltf => "glTF",
            Self::Glb => "GLB",
        }
    }
}

/// A mesh whose triangles belong to named parts.
#[derive(Clone, Debug, PartialEq)]
pub struct PartedMesh {
    /// All the triangles, sharing one vertex list (a part-annotated mesh is usually one surface).
    pub mesh: Mesh,
    /// Part names, in first-appearance order; empty when the file names no parts.
    pub parts: Vec<String>,
    /// The part of each triangle (index into `parts`); empty when `parts` is.
    pub triangle_part: Vec<u32>,
}

/// What the edges of a mesh say about it (after merging coincident vertices).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Topology {
    /// Edges used by one triangle only: holes, an open top.
    pub boundary_edges: usize,
    /// Edges used by more than two triangles.
    pub non_manifold_edges: usize,
    /// Edges whose two triangles run along them the same way (one of them is flipped).
    pub misoriented_edges: usize,
}

impl Topology {
    /// Closed (no boundary edge), manifold and consistently oriented: it bounds a volume.
    pub fn is_closed(&self) -> bool {
        self.boundary_edges == 0 && self.non_manifold_edges == 0 && self.misoriented_edges == 0
    }
}

/// What [`PartedMesh::repair`] found and did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Repair {
    /// Vertices merged into another at the same position.
    pub merged_vertices: usize,
    /// Triangles dropped because they have no area (a repeated vertex, or collinear).
    pub degenerate_triangles: usize,
    /// Triangles dropped because the same triangle came earlier.
    pub duplicate_triangles: usize,
    /// Triangles flipped to agree with their neighbours.
    pub flipped_to_agree: usize,
    /// Signed volume before the whole mesh was turned outwards, when it was inside out.
    pub inside_out_volume: Option<f64>,
    /// The edges after the repair.
    pub topology: Topology,
    /// Whether every connected piece could be oriented consistently (false for a Möbius-like
    /// surface or one whose non-manifold edges force a contradiction).
    pub orientable: bool,
}

impl Repair {
    /// Sentences for the warnings of an object, one per thing found (empty when the mesh was
    /// clean).
    pub fn notes(&self) -> Vec<String> {
        let mut out = Vec::new();
        if self.merged_vertices > 0 {
            out.push(format!("{} duplicate vertices merged", self.merged_vertices));
        }
        if self.degenerate_triangles > 0 {
            out.push(format!("{} degenerate triangles (no area) dropped", self.degenerate_triangles));
        }
        if self.duplicate_triangles > 0 {
            out.push(format!("{} repeated triangles dropped", self.duplicate_triangles));
        }
        if self.flipped_to_agree > 0 {
            out.push(format!(
                "{} triangles faced against their neighbours and were flipped to agree",
                self.flipped_to_agree
            ));
        }
        if let Some(v) = self.inside_out_volume {
            out.push(format!(
                "the mesh is inside out (signed volume {v:.3e} m³, triangles facing inwards); its triangles were \
                 flipped to face outwards"
            ));
        }
        out
    }
}

impl Mesh {
    /// Builds and checks a mesh from raw vertices and triangles (see [`Mesh::validate`]).
    pub fn new(vertices: Vec<Vec3>, triangles: Vec<[u32; 3]>) -> Result<Self> {
        let m = Self { vertices, triangles };
        m.validate()?;
        Ok(m)
    }

    /// Parses mesh bytes; all parts are merged into one mesh. A `.gltf` file must embed its
    /// buffers here (use [`PartedMesh::parse`] with a resolver for external ones).
    pub fn parse(bytes: &[u8], format: MeshFormat) -> Result<Self> {
        let mut none = |name: &str| {
            Err(Error::invalid(
                Location { row: None, field: Some("file".into()) },
                format!("`{name}` cannot be read here: give a resolver (`PartedMesh::parse`)"),
            ))
        };
        PartedMesh::parse(bytes, format, &mut none).map(|p| p.mesh)
    }

    /// Checks what no use of a mesh can do without: at least one triangle, finite vertices
    /// (the first bad one is named), indices in range, non-zero total area. Open and
    /// non-manifold meshes pass: see [`Mesh::topology`].
    pub fn validate(&self) -> Result<()> {
        if self.triangles.is_empty() || self.vertices.len() < 3 {
            return Err(Error::invalid(
                Location::default(),
                format!(
                    "mesh is empty ({} vertices, {} triangles): nothing to check grasps against",
                    self.vertices.len(),
                    self.triangles.len()
                ),
            ));
        }
        if let Some(i) = self.vertices.iter().position(|v| !v.is_finite()) {
            let v = self.vertices[i];
            return Err(Error::invalid(
                Location::field(i, "vertex"),
                format!("vertex {i} has a NaN or infinite coordinate ({}, {}, {})", v.x, v.y, v.z),
            ));
        }
        let n = self.vertices.len();
        if let Some(t) = self.triangles.iter().position(|t| t.iter().any(|&i| i as usize >= n)) {
            let bad = self.triangles[t].iter().copied().find(|&i| i as usize >= n).unwrap_or_default();
            return Err(Error::invalid(
                Location::field(t, "triangle"),
                format!("triangle {t} uses vertex {bad}, which does not exist ({n} vertices)"),
            ));
        }
        let area: f64 = self.triangles.iter().map(|t| f64::from(self.triangle_area(t))).sum();
        if area <= 1e-18 {
            return Err(Error::invalid(
                Location::default(),
                "mesh has zero surface area (every triangle is degenerate)",
            ));
        }
        Ok(())
    }

    fn triangle_area(&self, t: &[u32; 3]) -> f32 {
        let [a, b, c] = t.map(|i| self.vertices[i as usize]);
        0.5 * (b - a).cross(c - a).length()
    }

    /// Boundary, non-manifold and misoriented edges, after merging coincident vertices.
    ///
    /// ```
    /// use gtpfa::mesh::Mesh;
    /// use gtpfa::math::Vec3;
    /// let v = vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::Z];
    /// let closed = Mesh::new(v.clone(), vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]).unwrap();
    /// assert!(closed.topology().is_closed());
    /// let open = Mesh::new(v, vec![[0, 2, 1], [0, 1, 3], [0, 3, 2]]).unwrap();
    /// assert_eq!(open.topology().boundary_edges, 3);
    /// ```
    pub fn topology(&self) -> Topology {
        let canon = weld_map(&self.vertices).0;
        let tris: Vec<[u32; 3]> = self.triangles.iter().map(|t| t.map(|i| canon[i as usize])).collect();
        edge_topology(&tris)
    }

    /// The signed volume enclosed by the triangles, m³: positive when they wind
    /// counter-clockwise seen from outside (normals pointing out), negative for an inside-out
    /// mesh. Meaningful for closed, consistently oriented meshes.
    pub fn signed_volume(&self) -> f64 {
        let Some(&o) = self.vertices.first() else { return 0.0 };
        signed_volume_about(&self.vertices, self.triangles.iter(), o)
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

    /// Axis-aligned bounds `(min, max)` of the vertices.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        let mut lo = Vec3::splat(f32::INFINITY);
        let mut hi = Vec3::splat(f32::NEG_INFINITY);
        for v in &self.vertices {
            lo = lo.min(*v);
            hi = hi.max(*v);
        }
        (lo, hi)
    }

    /// The triangles listed in `which`, with only the vertices they use (renumbered).
    pub fn subset(&self, which: &[u32]) -> Self {
        let mut map: HashMap<u32, u32> = HashMap::new();
        let mut vertices = Vec::new();
        let mut triangles = Vec::with_capacity(which.len());
        for &t in which {
            let Some(tri) = self.triangles.get(t as usize) else { continue };
            triangles.push(tri.map(|i| {
                *map.entry(i).or_insert_with(|| {
                    vertices.push(self.vertices.get(i as usize).copied().unwrap_or(Vec3::ZERO));
                    u32::try_from(vertices.len() - 1).unwrap_or(u32::MAX)
                })
            }));
        }
        Self { vertices, triangles }
    }
}

impl PartedMesh {
    /// A mesh with no part names.
    pub fn unnamed(mesh: Mesh) -> Self {
        Self { mesh, parts: Vec::new(), triangle_part: Vec::new() }
    }

    /// Parses mesh bytes with their parts; `resolve` supplies files the mesh refers to (a
    /// `.gltf`'s external buffers), by the name written in the file.
    ///
    /// ```
    /// use gtpfa::mesh::{MeshFormat, PartedMesh};
    /// let obj = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\ng base\nf 1 3 2\ng sides\nf 1 2 4\nf 1 4 3\nf 2 3 4\n";
    /// let m = PartedMesh::parse(obj, MeshFormat::Obj, &mut gtpfa::object::no_files).unwrap();
    /// assert_eq!(m.parts, ["base", "sides"]);
    /// assert_eq!(m.triangle_part, [0, 1, 1, 1]);
    /// ```
    pub fn parse(bytes: &[u8], format: MeshFormat, resolve: &mut dyn FnMut(&str) -> Result<Vec<u8>>) -> Result<Self> {
        let parted = match format {
            MeshFormat::Obj => obj::parse(bytes)?,
            MeshFormat::Stl => Self::unnamed(stl::parse(bytes)?),
            MeshFormat::Ply => {
                let ply = crate::io::ply::read(bytes)?;
                if ply.faces.is_empty() {
                    return Err(Error::parse(
                        "PLY",
                        format!(
                            "the file has {} vertices and no faces: it is a point cloud, not a mesh (give it to \
                             the point-cloud mode instead)",
                            ply.vertices.len()
                        ),
                    ));
                }
                Self::unnamed(Mesh { vertices: ply.vertices, triangles: ply.faces })
            }
            MeshFormat::Gltf | MeshFormat::Glb => gltf::parse(bytes, resolve)?,
        };
        parted.mesh.validate()?;
        Ok(parted)
    }

    /// The triangles of each part, as indices into `mesh.triangles`: one list per part name,
    /// or a single list of all triangles when the mesh names no parts.
    pub fn part_triangles(&self) -> Vec<Vec<u32>> {
        let n = u32::try_from(self.mesh.triangles.len()).unwrap_or(u32::MAX);
        if self.parts.is_empty() {
            return vec![(0..n).collect()];
        }
        let mut out = vec![Vec::new(); self.parts.len()];
        for (t, &p) in self.triangle_part.iter().enumerate() {
            if let Some(list) = out.get_mut(p as usize) {
                list.push(u32::try_from(t).unwrap_or(u32::MAX));
            }
        }
        out
    }

    /// Scales every vertex.
    #[must_use]
    pub fn scaled(mut self, s: Vec3) -> Self {
        self.mesh = self.mesh.scaled(s);
        self
    }

    /// Merges coincident vertices, drops degenerate and repeated triangles, flips triangles to
    /// agree with their neighbours and turns the mesh outwards; returns what it found. Part
    /// names stay with their triangles. Runs in O(n) expected time (hash maps, one flood fill).
    ///
    /// ```
    /// use gtpfa::mesh::{Mesh, PartedMesh};
    /// use gtpfa::math::Vec3;
    /// // A tetrahedron with one face flipped and a vertex repeated (as STL files do).
    /// let v = vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::Z, Vec3::X];
    /// let t = vec![[0, 2, 1], [0, 4, 3], [0, 2, 3], [1, 2, 3]];
    /// let mut m = PartedMesh::unnamed(Mesh::new(v, t).unwrap());
    /// let r = m.repair().unwrap();
    /// assert_eq!((r.merged_vertices, r.flipped_to_agree), (1, 1));
    /// assert!(r.topology.is_closed());
    /// assert!((m.mesh.signed_volume() - 1.0 / 6.0).abs() < 1e-9);
    /// ```
    pub fn repair(&mut self) -> Result<Repair> {
        let mut report = Repair::default();
        let (canon, merged) = weld_map(&self.mesh.vertices);
        report.merged_vertices = merged;
        // Compact the welded vertices.
        let mut new_index = vec![u32::MAX; self.mesh.vertices.len()];
        let mut vertices = Vec::with_capacity(self.mesh.vertices.len() - merged);
        for (i, &c) in canon.iter().enumerate() {
            if c as usize == i {
                new_index[i] = u32::try_from(vertices.len()).unwrap_or(u32::MAX);
                vertices.push(self.mesh.vertices[i]);
            }
        }
        let (lo, hi) = self.mesh.bounds();
        let diag = (hi - lo).length();
        let min_area = (diag * 1e-7).powi(2);
        let mut triangles = Vec::with_capacity(self.mesh.triangles.len());
        let mut parts = Vec::with_capacity(self.triangle_part.len());
        let mut seen: HashMap<[u32; 3], ()> = HashMap::with_capacity(self.mesh.triangles.len());
        for (t, tri) in self.mesh.triangles.iter().enumerate() {
            let c = tri.map(|i| new_index[canon[i as usize] as usize]);
            let [a, b, d] = c.map(|i| vertices[i as usize]);
            if c[0] == c[1] || c[1] == c[2] || c[0] == c[2] || 0.5 * (b - a).cross(d - a).length() <= min_area {
                report.degenerate_triangles += 1;
                continue;
            }
            // The same triangle twice (in the same winding, up to rotation) is dropped; a
            // triangle and its reverse (a two-sided sheet) are both kept.
            let k = rotate_min(c);
            if seen.insert(k, ()).is_some() {
                report.duplicate_triangles += 1;
                continue;
            }
            triangles.push(c);
            if let Some(&p) = self.triangle_part.get(t) {
                parts.push(p);
            }
        }
        if triangles.is_empty() {
            return Err(Error::invalid(
                Location::default(),
                format!("mesh has zero surface area: all {} triangles are degenerate", self.mesh.triangles.len()),
            ));
        }
        let oriented = orient_consistently(&vertices, &mut triangles);
        report.flipped_to_agree = oriented.flipped;
        report.orientable = oriented.consistent;
        report.inside_out_volume = oriented.inside_out;
        self.mesh = Mesh { vertices, triangles };
        self.triangle_part = parts;
        report.topology = edge_topology(&self.mesh.triangles);
        Ok(report)
    }
}

/// The triangle rotated so that its smallest index comes first (same winding).
fn rotate_min(t: [u32; 3]) -> [u32; 3] {
    let k = (0..3).min_by_key(|&k| t[k]).unwrap_or(0);
    [t[k], t[(k + 1) % 3], t[(k + 2) % 3]]
}

/// For each vertex, the index of the first vertex at the same position (itself when it is the
/// first), and how many were merged. Positions are compared exactly, after `-0.0 == 0.0`.
fn weld_map(vertices: &[Vec3]) -> (Vec<u32>, usize) {
    let key = |v: Vec3| (v + Vec3::ZERO).to_array().map(f32::to_bits);
    let mut first: HashMap<[u32; 3], u32> = HashMap::with_capacity(vertices.len());
    let mut merged = 0;
    let canon = vertices
        .iter()
        .enumerate()
        .map(|(i, &v)| {
            let i = u32::try_from(i).unwrap_or(u32::MAX);
            let c = *first.entry(key(v)).or_insert(i);
            if c != i {
                merged += 1;
            }
            c
        })
        .collect();
    (canon, merged)
}

/// Edge counts of triangles whose vertices are already welded.
fn edge_topology(triangles: &[[u32; 3]]) -> Topology {
    // Per undirected edge: how many triangles use it, and the sum of their directions along
    // it (+1 from the lower to the higher vertex id, -1 back), 0 when consistently oriented.
    let mut edges: HashMap<(u32, u32), (u32, i32)> = HashMap::with_capacity(triangles.len() * 3 / 2);
    for c in triangles {
        if c[0] == c[1] || c[1] == c[2] || c[0] == c[2] {
            continue;
        }
        for (a, b) in [(c[0], c[1]), (c[1], c[2]), (c[2], c[0])] {
            let e = edges.entry((a.min(b), a.max(b))).or_default();
            e.0 += 1;
            e.1 += if a < b { 1 } else { -1 };
        }
    }
    let mut t = Topology::default();
    for e in edges.values() {
        match e.0 {
            1 => t.boundary_edges += 1,
            2 if e.1 != 0 => t.misoriented_edges += 1,
            2 => {}
            _ => t.non_manifold_edges += 1,
        }
    }
    t
}

/// Flips triangles so that neighbours across every manifold edge run along it in opposite
/// directions (a flood fill per connected piece, keeping each piece's majority winding), then
/// turns the whole mesh outwards when its signed volume is negative.
fn orient_consistently(vertices: &[Vec3], triangles: &mut [[u32; 3]]) -> Oriented {
    let n = triangles.len();
    // Undirected edge -> the triangles using it.
    let mut edges: HashMap<(u32, u32), Vec<u32>> = HashMap::with_capacity(n * 3 / 2);
    for (t, c) in triangles.iter().enumerate() {
        for (a, b) in [(c[0], c[1]), (c[1], c[2]), (c[2], c[0])] {
            edges.entry((a.min(b), a.max(b))).or_default().push(u32::try_from(t).unwrap_or(u32::MAX));
        }
    }
    let runs = |t: &[u32; 3], a: u32, b: u32| (0..3).any(|k| t[k] == a && t[(k + 1) % 3] == b);
    let mut flip = vec![false; n];
    let mut visited = vec![false; n];
    let mut consistent = true;
    let mut flipped = 0;
    let mut stack = Vec::new();
    let mut component = Vec::new();
    for start in 0..n {
        if visited[start] {
            continue;
        }
        visited[start] = true;
        stack.push(start);
        component.clear();
        while let Some(t) = stack.pop() {
            component.push(t);
            let mut tri = triangles[t];
            if flip[t] {
                tri.swap(1, 2);
            }
            for (a, b) in [(tri[0], tri[1]), (tri[1], tri[2]), (tri[2], tri[0])] {
                let Some(users) = edges.get(&(a.min(b), a.max(b))) else { continue };
                if users.len() != 2 {
                    continue; // boundary or non-manifold: no neighbour to agree with
                }
                for &u in users {
                    let u = u as usize;
                    if u == t {
                        continue;
                    }
                    let mut other = triangles[u];
                    if flip[u] {
                        other.swap(1, 2);
                    }
                    // Agreeing neighbours run along the shared edge as b -> a.
                    let agrees = !runs(&other, a, b);
                    if visited[u] {
                        consistent &= agrees;
                    } else {
                        visited[u] = true;
                        if !agrees {
                            flip[u] = !flip[u];
                        }
                        stack.push(u);
                    }
                }
            }
        }
        // Keep the majority winding of the piece as it came.
        let flips = component.iter().filter(|&&t| flip[t]).count();
        if 2 * flips > component.len() {
            for &t in &component {
                flip[t] = !flip[t];
            }
        }
        for &t in &component {
            if flip[t] {
                flipped += 1;
                triangles[t].swap(1, 2);
            }
        }
    }
    // Then turn the whole mesh outwards when it encloses a negative volume. Pieces are not
    // turned one by one: the inner wall of a hollow or open cup rightly faces inwards.
    let centre = vertices.iter().fold(Vec3::ZERO, |acc, &v| acc + v) / vertices.len().max(1) as f32;
    let volume = signed_volume_about(vertices, triangles.iter(), centre);
    let mut inside_out = None;
    if volume < 0.0 {
        inside_out = Some(volume);
        for t in triangles.iter_mut() {
            t.swap(1, 2);
        }
    }
    Oriented { flipped, consistent, inside_out }
}

/// What [`orient_consistently`] did.
struct Oriented {
    /// Triangles flipped to agree with the majority of their piece.
    flipped: usize,
    /// Whether every piece could be made consistent.
    consistent: bool,
    /// The signed volume of the mesh when it was inside out (and turned).
    inside_out: Option<f64>,
}

fn signed_volume_about<'a>(vertices: &[Vec3], triangles: impl Iterator<Item = &'a [u32; 3]>, o: Vec3) -> f64 {
    let v = |i: u32| {
        let p = vertices.get(i as usize).copied().unwrap_or(o) - o;
        [f64::from(p.x), f64::from(p.y), f64::from(p.z)]
    };
    let six_v: f64 = triangles
        .map(|t| {
            let [a, b, c] = t.map(v);
            let cross = [b[1] * c[2] - b[2] * c[1], b[2] * c[0] - b[0] * c[2], b[0] * c[1] - b[1] * c[0]];
            a[0] * cross[0] + a[1] * cross[1] + a[2] * cross[2]
        })
        .sum();
    six_v / 6.0
}
