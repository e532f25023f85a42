//! Objects as compounds of named parts, and their file format.
//!
//! An object lives in its own frame and is a list of **pieces**; each piece is a primitive (box,
//! sphere, capsule, cylinder) or a triangle mesh (or one part of one), posed in the object frame
//! (`object_from_piece`) and carrying a **part name** (`handle`, `hook`, `red_end`, …). Several
//! pieces may share a part name. An object also names the parts that are **functional** for its
//! task (the tool's hook, the peg's head), which later stages must keep free.
//!
//! Object files are TOML or JSON:
//!
//! ```
//! let toml = r#"
//! name = "l_tool"
//! functional_parts = ["hook"]
//! [[pieces]]
//! part = "handle"
//! shape = { type = "box", half_extents = [0.1, 0.025, 0.025] }
//! pose = { translation = [0.1, 0.0, 0.0] }
//! [[pieces]]
//! part = "hook"
//! shape = { type = "box", half_extents = [0.025, 0.05, 0.025] }
//! pose = { translation = [0.175, 0.05, 0.0] }
//! "#;
//! let tool = gtpfa::object::ObjectModel::from_toml_str(toml, &mut gtpfa::object::no_files).unwrap();
//! assert_eq!(tool.parts(), ["handle", "hook"]);
//! assert!(tool.is_functional("hook"));
//! ```
//!
//! A mesh piece either embeds its triangles (`vertices`, `triangles`) or names a `file` (OBJ,
//! STL, PLY, glTF/GLB), whose bytes the caller's resolver supplies (the core does not read
//! files). When such a piece has no `part`, the mesh's own groups name the parts (OBJ `g`/`o`
//! groups or `usemtl` materials, glTF nodes or meshes); a mesh without groups is part `body`.
//!
//! A part may be given `aliases` (other words people use for it, for grounding) and a one-line
//! `description` (for prompts), in a `[parts.<name>]` table:
//!
//! ```
//! let toml = r#"
//! name = "hammer"
//! functional_parts = ["head"]
//! [[pieces]]
//! part = "handle"
//! shape = { type = "cylinder", half_length = 0.1, radius = 0.012, axis = "x" }
//! [[pieces]]
//! part = "head"
//! shape = { type = "box", half_extents = [0.015, 0.04, 0.015] }
//! pose = { translation = [0.11, 0.0, 0.0] }
//! [parts.handle]
//! aliases = ["grip", "shaft"]
//! description = "the wooden shaft you hold"
//! "#;
//! let hammer = gtpfa::object::ObjectModel::from_toml_str(toml, &mut gtpfa::object::no_files).unwrap();
//! let k = hammer.find_part("grip").unwrap();
//! assert_eq!(hammer.part_name(k), "handle");
//! assert_eq!(hammer.part_aliases(k), ["grip", "shaft"]);
//! assert_eq!(hammer.part_description(k), Some("the wooden shaft you hold"));
//! ```
//!
//! **Meshes as they come.** A mesh that is open, non-manifold, has duplicate vertices or
//! degenerate triangles is accepted and repaired where that is safe ([`PartedMesh::repair`]);
//! [`ObjectModel::warnings`] says what was found and done. Each part of a mesh is a piece whose
//! shape is that part's triangles (an open soup: collisions, contacts and ray casts need no
//! more, and report the part they hit). What needs a closed volume uses the whole mesh instead,
//! as one **solid** ([`ObjectModel::contains_point`], [`ObjectModel::buried_part`], mass
//! properties):
//!
//! | the whole mesh is | inside tests | mass properties |
//! |---|---|---|
//! | closed, manifold, oriented | the mesh | the mesh |
//! | open (holes), orientable | the mesh's orientation (pseudo-normals): a cup's cavity and the hole of a handle stay outside | its convex hull |
//! | non-manifold or not orientable | its convex hull | its convex hull |
//!
//! [`ObjectModel::from_file_bytes`] is the one loader of both front ends: it picks the format
//! by the file name's extension (see [`OBJECT_FORMATS`]).

mod urdf;

use std::collections::BTreeMap;
use std::sync::Arc;

use parry3d::bounding_volume::{Aabb, BoundingVolume};
use parry3d::mass_properties::MassProperties;
use parry3d::shape::{Ball, Capsule, Cuboid, Cylinder, SharedShape, TriMesh, TriMeshFlags};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Location, Result};
use crate::math::{Mat3, Pose, Quat, Vec3};
use crate::mesh::{Mesh, MeshFormat, PartedMesh};

/// An axis of a shape's own frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    /// Local x.
    X,
    /// Local y.
    Y,
    /// Local z (default).
    #[default]
    Z,
}

impl Axis {
    /// The unit vector of this axis.
    pub fn unit(self) -> Vec3 {
        match self {
            Self::X => Vec3::X,
            Self::Y => Vec3::Y,
            Self::Z => Vec3::Z,
        }
    }
}

/// The geometry of one piece, as written in object files.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum ShapeSpec {
    /// A box with the given half extents.
    Box {
        /// Half extents along local x, y, z.
        half_extents: [f32; 3],
    },
    /// A sphere.
    Sphere {
        /// Radius.
        radius: f32,
    },
    /// A capsule: a segment of length `2·half_length` along `axis`, dilated by `radius`.
    Capsule {
        /// Half the length of the core segment.
        half_length: f32,
        /// Radius.
        radius: f32,
        /// The segment's axis.
        #[serde(default)]
        axis: Axis,
    },
    /// A solid cylinder of height `2·half_length` along `axis`.
    Cylinder {
        /// Half the height.
        half_length: f32,
        /// Radius.
        radius: f32,
        /// The cylinder's axis.
        #[serde(default)]
        axis: Axis,
    },
    /// A triangle mesh, inline or from a file the caller resolves (open meshes are accepted
    /// with a warning).
    Mesh {
        /// File (OBJ, STL, PLY, glTF or GLB) to read through the resolver; its groups name the
        /// parts when the piece has no `part`.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        file: Option<String>,
        /// Inline vertices.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        vertices: Option<Vec<[f32; 3]>>,
        /// Inline triangles.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        triangles: Option<Vec<[u32; 3]>>,
        /// Per-axis scale applied to the vertices.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        scale: Option<[f32; 3]>,
    },
}

/// A rotation as written in files: exactly one of the keys.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum RotationSpec {
    /// Quaternion `[x, y, z, w]` (glam/ROS order).
    QuatXyzw([f32; 4]),
    /// Quaternion `[w, x, y, z]` (SAPIEN/ManiSkill order).
    QuatWxyz([f32; 4]),
    /// Roll, pitch, yaw about fixed x, y, z (radians): `R = Rz(yaw)·Ry(pitch)·Rx(roll)`.
    Rpy([f32; 3]),
}

impl RotationSpec {
    /// The rotation as a unit quaternion; fails for zero or non-finite quaternions.
    pub fn to_quat(&self, location: Location) -> Result<Quat> {
        let q = match *self {
            Self::QuatXyzw([x, y, z, w]) | Self::QuatWxyz([w, x, y, z]) => Quat::from_xyzw(x, y, z, w),
            Self::Rpy([r, p, y]) => Quat::from_euler(glam::EulerRot::ZYX, y, p, r),
        };
        if !q.is_finite() || q.length() < 1e-6 {
            return Err(Error::invalid(location, "rotation is not finite or is a zero quaternion"));
        }
        Ok(q.normalize())
    }
}

/// A pose as written in files.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseSpec {
    /// Translation, metres.
    #[serde(default)]
    pub translation: [f32; 3],
    /// Rotation; identity when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotation: Option<RotationSpec>,
}

impl PoseSpec {
    /// The pose, validated.
    pub fn to_pose(&self, location: Location) -> Result<Pose> {
        let t = Vec3::from(self.translation);
        if !t.is_finite() {
            return Err(Error::invalid(location, "translation has a NaN or infinite component"));
        }
        let q = match &self.rotation {
            Some(r) => r.to_quat(location)?,
            None => Quat::IDENTITY,
        };
        Ok(Pose::from_parts(t, q))
    }

    /// The file form of a pose.
    pub fn from_pose(p: &Pose) -> Self {
        let q = p.rotation;
        Self { translation: p.translation.into(), rotation: Some(RotationSpec::QuatXyzw([q.x, q.y, q.z, q.w])) }
    }
}

/// One piece of an object, as written in files.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PieceSpec {
    /// The part this piece belongs to. Required for primitives; a mesh piece without it takes
    /// its part names from the mesh's groups (`body` when it has none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub part: Option<String>,
    /// Its geometry.
    pub shape: ShapeSpec,
    /// `object_from_piece`.
    #[serde(default)]
    pub pose: PoseSpec,
}

/// What an object file says about one part besides its geometry.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PartSpec {
    /// Other names for the part (`grip`, `shaft` for a `handle`), for grounding free text.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub aliases: Vec<String>,
    /// One line saying what the part is, for prompts.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
}

/// An object file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectSpec {
    /// Object name.
    pub name: String,
    /// Free text.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// Parts that the task needs free (the tool's working end, …).
    #[serde(default)]
    pub functional_parts: Vec<String>,
    /// Uniform density, kg/m³, for the centre of mass and inertia (default 1000).
    #[serde(default = "default_density")]
    pub density: f32,
    /// Total mass, kg; when given, the density is set to match it (a URDF's `<mass>`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mass: Option<f32>,
    /// Aliases and descriptions of parts, by part name (`[parts.handle]`).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub parts: BTreeMap<String, PartSpec>,
    /// The pieces.
    pub pieces: Vec<PieceSpec>,
}

fn default_density() -> f32 {
    1000.0
}

impl ObjectSpec {
    /// The spec of an object that is one mesh file, its parts from the file's groups.
    pub fn for_mesh_file(name: &str, file: &str) -> Self {
        let shape = ShapeSpec::Mesh { file: Some(file.to_owned()), vertices: None, triangles: None, scale: None };
        Self::one_piece(name, None, shape)
    }

    /// An object of one piece at the origin, default density, no functional parts.
    fn one_piece(name: &str, part: Option<String>, shape: ShapeSpec) -> Self {
        Self {
            name: name.to_owned(),
            description: None,
            functional_parts: vec![],
            density: default_density(),
            mass: None,
            parts: BTreeMap::new(),
            pieces: vec![PieceSpec { part, shape, pose: PoseSpec::default() }],
        }
    }

    /// The same object scaled uniformly by `s` about its origin: sizes, mesh vertices and piece
    /// translations (a mesh in millimetres loads in metres with `s = 0.001`).
    ///
    /// ```
    /// use gtpfa::object::{ObjectModel, no_files};
    /// let toml = "name = \"b\"\n[[pieces]]\npart = \"body\"\nshape = { type = \"box\", half_extents = [10, 10, 10] }\n";
    /// let spec = toml::from_str::<gtpfa::object::ObjectSpec>(toml).unwrap().scaled(0.01).unwrap();
    /// let b = ObjectModel::from_spec(spec, &mut no_files).unwrap();
    /// assert!((b.aabb.maxs.x - 0.1).abs() < 1e-6);
    /// ```
    pub fn scaled(mut self, s: f32) -> Result<Self> {
        if !(s.is_finite() && s > 0.0) {
            return Err(Error::invalid(
                Location { row: None, field: Some("scale".into()) },
                format!("scale must be finite and > 0 (got {s})"),
            ));
        }
        if s == 1.0 {
            return Ok(self);
        }
        for p in &mut self.pieces {
            p.pose.translation = p.pose.translation.map(|t| t * s);
            match &mut p.shape {
                ShapeSpec::Box { half_extents } => *half_extents = half_extents.map(|h| h * s),
                ShapeSpec::Sphere { radius } => *radius *= s,
                ShapeSpec::Capsule { half_length, radius, .. } | ShapeSpec::Cylinder { half_length, radius, .. } => {
                    *half_length *= s;
                    *radius *= s;
                }
                ShapeSpec::Mesh { scale, .. } => *scale = Some(scale.unwrap_or([1.0; 3]).map(|k| k * s)),
            }
        }
        Ok(self)
    }
}

/// A built piece: its part, pose and parry shape.
#[derive(Clone)]
pub struct Piece {
    /// Index into [`ObjectModel::parts`].
    pub part: usize,
    /// `object_from_piece`.
    pub pose: Pose,
    /// The collision shape: a primitive, or the triangles of one part of a mesh (which may be
    /// open; see [`ObjectModel::buried_part`] for inside tests).
    pub shape: SharedShape,
    /// Bounding box in the object frame.
    pub aabb: Aabb,
}

impl std::fmt::Debug for Piece {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Piece")
            .field("part", &self.part)
            .field("pose", &self.pose)
            .field("shape", &self.shape.shape_type())
            .finish()
    }
}

/// A closed volume of the object, for inside tests: a primitive piece, or the whole of a mesh
/// (or its convex hull) whose parts are several pieces.
#[derive(Clone)]
struct Solid {
    /// The volume, `None` for a flat mesh (nothing is inside it).
    shape: Option<SharedShape>,
    pose: Pose,
    aabb: Aabb,
    /// The pieces it covers.
    pieces: Vec<usize>,
    /// Whether it is a mesh (whose part surfaces are open on their own).
    mesh: bool,
}

impl std::fmt::Debug for Solid {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Solid")
            .field("shape", &self.shape.as_ref().map(|s| s.shape_type()))
            .field("pieces", &self.pieces)
            .finish()
    }
}

/// A resolver that knows no files: mesh pieces must embed their triangles.
pub fn no_files(name: &str) -> Result<Vec<u8>> {
    Err(Error::invalid(
        Location { row: None, field: Some("file".into()) },
        format!("mesh file `{name}` cannot be read here: embed `vertices`/`triangles` or load through the CLI"),
    ))
}

/// The object file formats [`ObjectModel::from_file_bytes`] reads, for messages.
pub const OBJECT_FORMATS: &str = ".toml, .json (object files), .obj, .stl, .ply, .gltf, .glb (meshes) or .urdf";

/// How [`ObjectModel::from_file_bytes`] loads a file.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LoadOptions {
    /// Uniform scale applied to the whole object (`0.001` for a mesh in millimetres).
    pub scale: f32,
}

impl Default for LoadOptions {
    fn default() -> Self {
        Self { scale: 1.0 }
    }
}

/// The largest extent, metres, that a table-top object is expected to have; a larger object
/// gets a warning that its file is probably in millimetres or centimetres. Graspable table-top
/// objects are about 1 cm to 60 cm across, and long tools reach a metre: 1.5 m leaves room for
/// them, while the same objects written in millimetres (10 to 600 units) are all above it and
/// those written in centimetres are above it from 1.5 cm on (a 1 cm object in centimetres is 1
/// unit and is missed; it would be too small to grasp anyway).
pub const MAX_TABLE_TOP_EXTENT: f32 = 1.5;

/// An object ready for geometric queries.
#[derive(Clone, Debug)]
pub struct ObjectModel {
    /// Object name.
    pub name: String,
    /// The spec it was built from.
    pub spec: ObjectSpec,
    parts: Vec<String>,
    functional: Vec<bool>,
    part_info: Vec<PartSpec>,
    /// The pieces.
    pub pieces: Vec<Piece>,
    solids: Vec<Solid>,
    /// Bounding box of all pieces in the object frame.
    pub aabb: Aabb,
    /// Mass properties (centre of mass, principal axes) at the spec's density.
    pub mass: MassProperties,
    /// Surface meshes of the pieces in the object frame (for sampling and drawing), one per
    /// piece, in the order of [`ObjectModel::pieces`].
    pub surfaces: Arc<Vec<Mesh>>,
    /// Non-fatal problems met while building (an inside-out mesh that was flipped, an open
    /// mesh, a size that suggests millimetres, …), for the caller to show.
    pub warnings: Vec<String>,
}

impl ObjectModel {
    /// Parses and builds an object from TOML; `resolve` supplies the bytes of mesh files.
    pub fn from_toml_str(s: &str, resolve: &mut dyn FnMut(&str) -> Result<Vec<u8>>) -> Result<Self> {
        let spec: ObjectSpec = toml::from_str(crate::io::strip_bom(s)).map_err(|e| Error::parse("TOML", e))?;
        Self::from_spec(spec, resolve)
    }

    /// Parses and builds an object from JSON; `resolve` supplies the bytes of mesh files.
    pub fn from_json_str(s: &str, resolve: &mut dyn FnMut(&str) -> Result<Vec<u8>>) -> Result<Self> {
        let spec: ObjectSpec = serde_json::from_str(crate::io::strip_bom(s)).map_err(|e| Error::parse("JSON", e))?;
        Self::from_spec(spec, resolve)
    }

    /// Loads any object file by its name's extension ([`OBJECT_FORMATS`]): an object file
    /// (TOML/JSON), a mesh (its groups as parts) or a single-link URDF. `resolve` supplies the
    /// files it refers to, by the name written in it (relative to the file); the file's own
    /// bytes are `bytes`. Errors do not repeat `name`: the caller adds it.
    ///
    /// ```
    /// use gtpfa::object::{LoadOptions, ObjectModel, no_files};
    /// // A unit cube in millimetres, split into two groups.
    /// let obj = "v 0 0 0\nv 10 0 0\nv 10 10 0\nv 0 10 0\nv 0 0 10\nv 10 0 10\nv 10 10 10\nv 0 10 10\n\
    ///            g bottom\nf 1 4 3 2\ng rest\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n";
    /// let cube = ObjectModel::from_file_bytes("cube.obj", obj.as_bytes(), &mut no_files, &LoadOptions { scale: 0.001 }).unwrap();
    /// assert_eq!(cube.parts(), ["bottom", "rest"]);
    /// assert!((cube.mass.mass() - 1e-6 * 1000.0).abs() < 1e-9);
    /// assert!(cube.contains_point(gtpfa::math::Vec3::splat(0.005)));
    /// ```
    pub fn from_file_bytes(
        name: &str,
        bytes: &[u8],
        resolve: &mut dyn FnMut(&str) -> Result<Vec<u8>>,
        options: &LoadOptions,
    ) -> Result<Self> {
        let base = name.rsplit(['/', '\\']).next().unwrap_or(name);
        let (stem, ext) = base.rsplit_once('.').map_or((base, String::new()), |(s, e)| (s, e.to_ascii_lowercase()));
        let text = || {
            std::str::from_utf8(crate::io::strip_bom_bytes(bytes))
                .map_err(|e| Error::parse("text", format!("not UTF-8 text: {e}")))
        };
        match ext.as_str() {
            "toml" => {
                let spec: ObjectSpec = toml::from_str(text()?).map_err(|e| Error::parse("TOML", e))?;
                Self::from_spec(spec.scaled(options.scale)?, resolve)
            }
            "json" => {
                let spec: ObjectSpec = serde_json::from_str(text()?).map_err(|e| Error::parse("JSON", e))?;
                Self::from_spec(spec.scaled(options.scale)?, resolve)
            }
            "urdf" => {
                let (spec, notes, files) = urdf::spec(text()?, resolve)?;
                let mut cached = |f: &str| match files.get(f) {
                    Some(b) => Ok(b.clone()),
                    None => resolve(f),
                };
                let mut model = Self::from_spec(spec.scaled(options.scale)?, &mut cached)?;
                model.warnings.splice(0..0, notes);
                Ok(model)
            }
            _ if let Some(format) = MeshFormat::from_name(base) => {
                // Parsed here, so that a bare mesh's errors are the mesh's own (no piece row).
                let mesh = PartedMesh::parse(bytes, format, resolve)?;
                let spec = ObjectSpec::for_mesh_file(stem, base).scaled(options.scale)?;
                Self::build(spec, resolve, Some(mesh))
            }
            _ => Err(Error::invalid(
                Location { row: None, field: Some("file".into()) },
                format!("unknown object format `.{ext}`: use {OBJECT_FORMATS}"),
            )),
        }
    }

    /// Builds an object from a single mesh, all of it one part.
    pub fn from_mesh(name: &str, part: &str, mesh: &Mesh) -> Result<Self> {
        let shape = ShapeSpec::Mesh {
            file: None,
            vertices: Some(mesh.vertices.iter().map(|v| v.to_array()).collect()),
            triangles: Some(mesh.triangles.clone()),
            scale: None,
        };
        Self::from_spec(ObjectSpec::one_piece(name, Some(part.into()), shape), &mut no_files)
    }

    /// Builds an object from its spec; validates every piece.
    pub fn from_spec(spec: ObjectSpec, resolve: &mut dyn FnMut(&str) -> Result<Vec<u8>>) -> Result<Self> {
        Self::build(spec, resolve, None)
    }

    /// [`ObjectModel::from_spec`], with the first mesh piece's triangles already parsed.
    fn build(
        spec: ObjectSpec,
        resolve: &mut dyn FnMut(&str) -> Result<Vec<u8>>,
        mut preloaded: Option<PartedMesh>,
    ) -> Result<Self> {
        if spec.pieces.is_empty() {
            return Err(Error::invalid(Location::default(), format!("object `{}` has no pieces", spec.name)));
        }
        if !(spec.density.is_finite() && spec.density > 0.0) {
            return Err(Error::invalid(
                Location { row: None, field: Some("density".into()) },
                format!("object `{}`: density must be > 0", spec.name),
            ));
        }
        if let Some(m) = spec.mass
            && !(m.is_finite() && m > 0.0)
        {
            return Err(Error::invalid(
                Location { row: None, field: Some("mass".into()) },
                format!("object `{}`: mass must be finite and > 0 (got {m})", spec.name),
            ));
        }
        let mut b = Builder::default();
        for (i, p) in spec.pieces.iter().enumerate() {
            if let Some(name) = &p.part
                && name.trim().is_empty()
            {
                return Err(Error::invalid(Location::field(i, "part"), "piece has an empty part name"));
            }
            let pose = p.pose.to_pose(Location::field(i, "pose"))?;
            match &p.shape {
                ShapeSpec::Mesh { file, vertices, triangles, scale } => {
                    let (mesh, what) = match preloaded.take() {
                        Some(m) => {
                            let what = format!("mesh `{}`", file.as_deref().unwrap_or("inline"));
                            (scale_mesh(m, scale, i)?, what)
                        }
                        None => load_mesh(file, vertices, triangles, scale, i, resolve)?,
                    };
                    b.add_mesh(mesh, p.part.as_deref(), pose, i, &what)?;
                }
                primitive => {
                    let Some(part) = p.part.as_deref() else {
                        return Err(Error::invalid(
                            Location::field(i, "part"),
                            "piece has no `part` (only a mesh piece may take its part names from its groups)",
                        ));
                    };
                    let (shape, surface) = build_primitive(primitive, i)?;
                    b.add_primitive(part, pose, shape, surface);
                }
            }
        }
        b.finish(spec)
    }

    /// The part names, in first-appearance order.
    pub fn parts(&self) -> &[String] {
        &self.parts
    }

    /// The name of part `k`.
    pub fn part_name(&self, k: usize) -> &str {
        &self.parts[k]
    }

    /// The index of a part by name, with a helpful error listing the known parts.
    pub fn part_index(&self, name: &str) -> Result<usize> {
        self.parts.iter().position(|n| n == name).ok_or_else(|| Error::unknown("part", name, &self.parts))
    }

    /// The part a word names: a part name exactly, else one of a part's aliases (ignoring
    /// ASCII case).
    pub fn find_part(&self, word: &str) -> Option<usize> {
        self.parts.iter().position(|n| n == word).or_else(|| {
            self.part_info.iter().position(|info| info.aliases.iter().any(|a| a.eq_ignore_ascii_case(word)))
        })
    }

    /// The aliases of part `k` (empty when the object file gives none).
    pub fn part_aliases(&self, k: usize) -> &[String] {
        self.part_info.get(k).map_or(&[], |i| i.aliases.as_slice())
    }

    /// The one-line description of part `k`, when the object file gives one.
    pub fn part_description(&self, k: usize) -> Option<&str> {
        self.part_info.get(k).and_then(|i| i.description.as_deref())
    }

    /// Whether the named part is functional for the object's task.
    pub fn is_functional(&self, name: &str) -> bool {
        self.parts.iter().position(|n| n == name).is_some_and(|k| self.functional[k])
    }

    /// Whether part `k` is functional.
    pub fn is_functional_index(&self, k: usize) -> bool {
        self.functional.get(k).copied().unwrap_or(false)
    }

    /// Centre of mass in the object frame.
    pub fn com(&self) -> Vec3 {
        self.mass.local_com
    }

    /// Principal axes of inertia (columns) in the object frame, sorted from the smallest
    /// principal moment (the long axis) to the largest.
    pub fn principal_axes(&self) -> Mat3 {
        let m = Mat3::from_quat(self.mass.principal_inertia_local_frame);
        let inertia = self.mass.principal_inertia();
        let mut idx = [0usize, 1, 2];
        idx.sort_by(|&a, &b| inertia[a].total_cmp(&inertia[b]));
        Mat3::from_cols(m.col(idx[0]), m.col(idx[1]), m.col(idx[2]))
    }

    /// The part of the piece whose surface is nearest to `p_object`, and that distance.
    pub fn nearest_part(&self, p_object: Vec3) -> (usize, f32) {
        let mut best = (0, f32::INFINITY);
        for piece in &self.pieces {
            let proj = piece.shape.project_point(&piece.pose, p_object, false);
            let d = (proj.point - p_object).length();
            if d < best.1 {
                best = (piece.part, d);
            }
        }
        best
    }

    /// Whether `p_object` lies inside (or on) the object: inside one of its solids (a
    /// primitive, a closed mesh, an open mesh by its orientation, or a convex hull; see the
    /// [module documentation](self)).
    pub fn contains_point(&self, p_object: Vec3) -> bool {
        self.solids.iter().any(|s| solid_contains(s, p_object))
    }

    /// The part that a point inside one of the object's *meshes* is buried in: the part of
    /// that mesh whose triangles are nearest to it; `None` when the point is inside no mesh.
    /// The surfaces of a mesh's parts are open on their own, so a box deep inside a mesh meets
    /// none of them: the geometry checks ask this instead. (Primitive pieces are solid to
    /// parry's queries already and are not considered.)
    ///
    /// ```
    /// use gtpfa::object::{LoadOptions, ObjectModel, no_files};
    /// use gtpfa::math::Vec3;
    /// let obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nv 0 0 1\nv 1 0 1\nv 0 1 1\nv 1 1 1\n\
    ///            g base\nf 1 3 4 2\ng walls\nf 5 6 8 7\nf 1 2 6 5\nf 3 7 8 4\nf 1 5 7 3\nf 2 4 8 6\n";
    /// let cube = ObjectModel::from_file_bytes("cube.obj", obj.as_bytes(), &mut no_files, &LoadOptions::default()).unwrap();
    /// assert_eq!(cube.buried_part(Vec3::new(0.5, 0.5, 0.1)), Some(0)); // nearest the base
    /// assert_eq!(cube.buried_part(Vec3::new(0.5, 0.5, 0.8)), Some(1)); // nearest the walls
    /// assert_eq!(cube.buried_part(Vec3::new(0.5, 0.5, 1.5)), None);
    /// ```
    pub fn buried_part(&self, p_object: Vec3) -> Option<usize> {
        let solid = self.solids.iter().find(|s| s.mesh && solid_contains(s, p_object))?;
        let mut best: Option<(f32, usize)> = None;
        for &i in &solid.pieces {
            let Some(pc) = self.pieces.get(i) else { continue };
            let d = (pc.shape.project_point(&pc.pose, p_object, false).point - p_object).length();
            if best.is_none_or(|b| d < b.0) {
                best = Some((d, pc.part));
            }
        }
        best.map(|b| b.1)
    }
}

fn solid_contains(s: &Solid, p: Vec3) -> bool {
    s.aabb.contains_local_point(p) && s.shape.as_ref().is_some_and(|sh| sh.contains_point(&s.pose, p))
}

/// Collects pieces, solids and mass while an object is built.
#[derive(Default)]
struct Builder {
    parts: Vec<String>,
    pieces: Vec<Piece>,
    surfaces: Vec<Mesh>,
    solids: Vec<Solid>,
    /// What gives the mass properties: a shape at a pose (possibly not the collision shape).
    mass_shapes: Vec<(SharedShape, Pose)>,
    aabb: Option<Aabb>,
    warnings: Vec<String>,
}

impl Builder {
    fn part(&mut self, name: &str) -> usize {
        match self.parts.iter().position(|n| n == name) {
            Some(k) => k,
            None => {
                self.parts.push(name.to_owned());
                self.parts.len() - 1
            }
        }
    }

    fn push_piece(&mut self, part: usize, pose: Pose, shape: SharedShape, surface: Mesh) {
        let aabb = shape.compute_aabb(&pose);
        self.aabb = Some(self.aabb.map_or(aabb, |a| a.merged(&aabb)));
        self.surfaces.push(transform_mesh(surface, &pose));
        self.pieces.push(Piece { part, pose, shape, aabb });
    }

    fn add_primitive(&mut self, part: &str, pose: Pose, shape: SharedShape, surface: Mesh) {
        let part = self.part(part);
        self.solids.push(Solid {
            shape: Some(shape.clone()),
            pose,
            aabb: shape.compute_aabb(&pose),
            pieces: vec![self.pieces.len()],
            mesh: false,
        });
        self.mass_shapes.push((shape.clone(), pose));
        self.push_piece(part, pose, shape, surface);
    }

    fn add_mesh(&mut self, mut mesh: PartedMesh, part: Option<&str>, pose: Pose, row: usize, what: &str) -> Result<()> {
        if let Some(name) = part {
            mesh.parts = vec![name.to_owned()];
            mesh.triangle_part = vec![0; mesh.mesh.triangles.len()];
        } else if mesh.parts.is_empty() {
            mesh.parts = vec![crate::mesh::UNNAMED_PART.to_owned()];
            mesh.triangle_part = vec![0; mesh.mesh.triangles.len()];
        }
        let repair = mesh.repair().map_err(|e| with_row(e, row, what))?;
        let say = |w: &mut Vec<String>, s: String| w.push(format!("piece {row} ({what}): {s}"));
        for note in repair.notes() {
            say(&mut self.warnings, note);
        }
        let topo = repair.topology;
        let trimesh = |m: &Mesh| -> Result<SharedShape> {
            TriMesh::with_flags(m.vertices.clone(), m.triangles.clone(), TriMeshFlags::ORIENTED)
                .map(SharedShape::new)
                .map_err(|e| Error::invalid(Location::field(row, "shape"), format!("{what}: mesh rejected: {e}")))
        };
        let whole = trimesh(&mesh.mesh)?;
        let closed = topo.is_closed() && repair.orientable;
        let oriented_inside = repair.orientable && topo.non_manifold_edges == 0;
        // The convex hull, where the mesh cannot give a volume itself.
        let hull = if closed { None } else { SharedShape::convex_hull(&mesh.mesh.vertices) };
        let hull_volume = hull.as_ref().map_or(0.0, |h| h.mass_properties(1.0).mass());
        let flat = !closed && hull_volume <= 1e-15;
        let proxy = if flat {
            "its bounding box (it is flat: nothing is inside it)".to_owned()
        } else {
            format!("its convex hull ({hull_volume:.3e} m³)")
        };
        if !closed {
            let mut found = Vec::new();
            if topo.boundary_edges > 0 {
                found.push(format!("{} boundary edges (open mesh)", topo.boundary_edges));
            }
            if topo.non_manifold_edges > 0 {
                found.push(format!(
                    "{} edges shared by more than two triangles (non-manifold)",
                    topo.non_manifold_edges
                ));
            }
            if !repair.orientable || topo.misoriented_edges > 0 {
                found.push("triangles that cannot all be oriented the same way".to_owned());
            }
            let inside = if flat {
                "nothing is inside it"
            } else if oriented_inside {
                "inside tests use the triangles' orientation (a cavity or the hole of a handle stays outside)"
            } else {
                "inside tests use its convex hull"
            };
            say(
                &mut self.warnings,
                format!(
                    "{}: collisions and contacts use its triangles; {inside}; mass properties use {proxy}",
                    found.join(", ")
                ),
            );
        }
        let solid_shape = if closed || (oriented_inside && !flat) {
            Some(whole.clone())
        } else if flat {
            None
        } else {
            hull.clone()
        };
        let mass_shape = if closed {
            whole.clone()
        } else if let Some(h) = hull.filter(|_| !flat) {
            h
        } else {
            // A flat mesh: a box 1 mm thick around it, so that it still has a centre of mass.
            let (lo, hi) = mesh.mesh.bounds();
            let half = ((hi - lo) * 0.5).max(Vec3::splat(5e-4));
            SharedShape::compound(vec![(
                Pose::from_translation((lo + hi) * 0.5),
                SharedShape::cuboid(half.x, half.y, half.z),
            )])
        };
        self.mass_shapes.push((mass_shape, pose));
        let first_piece = self.pieces.len();
        let groups = mesh.part_triangles();
        let nonempty: Vec<(usize, &Vec<u32>)> = groups.iter().enumerate().filter(|(_, g)| !g.is_empty()).collect();
        if nonempty.len() == 1 {
            let part = self.part(&mesh.parts[nonempty[0].0]);
            let surface = mesh.mesh.clone();
            self.push_piece(part, pose, whole.clone(), surface);
        } else {
            for (k, tris) in nonempty {
                let part = self.part(&mesh.parts[k]);
                let sub = mesh.mesh.subset(tris);
                let shape = trimesh(&sub)?;
                self.push_piece(part, pose, shape, sub);
            }
        }
        let aabb = whole.compute_aabb(&pose);
        self.solids.push(Solid {
            shape: solid_shape,
            pose,
            aabb,
            pieces: (first_piece..self.pieces.len()).collect(),
            mesh: true,
        });
        Ok(())
    }

    fn finish(mut self, spec: ObjectSpec) -> Result<ObjectModel> {
        let mass_at = |density: f32| {
            self.mass_shapes
                .iter()
                .map(|(s, p)| s.mass_properties(density).transform_by(p))
                .reduce(|a, b| a + b)
                .unwrap_or_else(|| MassProperties::new(Vec3::ZERO, 0.0, Vec3::ZERO))
        };
        let mut mass = mass_at(spec.density);
        if let Some(m) = spec.mass {
            let at = mass.mass();
            if !(at.is_finite() && at > 0.0) {
                return Err(Error::invalid(
                    Location { row: None, field: Some("mass".into()) },
                    format!("object `{}`: its volume is zero, so a mass of {m} kg gives no density", spec.name),
                ));
            }
            mass = mass_at(spec.density * m / at);
        }
        let mut functional = vec![false; self.parts.len()];
        for f in &spec.functional_parts {
            match self.parts.iter().position(|n| n == f) {
                Some(k) => functional[k] = true,
                None => return Err(Error::unknown("functional part", f, &self.parts)),
            }
        }
        let mut part_info = vec![PartSpec::default(); self.parts.len()];
        for (name, info) in &spec.parts {
            let Some(k) = self.parts.iter().position(|n| n == name) else {
                return Err(Error::unknown("part (in `parts`)", name, &self.parts));
            };
            for a in &info.aliases {
                let clash =
                    self.parts.iter().position(|n| n.eq_ignore_ascii_case(a)).filter(|&j| j != k).or_else(|| {
                        spec.parts
                            .iter()
                            .find(|(other, i)| *other != name && i.aliases.iter().any(|b| b.eq_ignore_ascii_case(a)))
                            .and_then(|(other, _)| self.parts.iter().position(|n| n == other))
                    });
                if let Some(j) = clash {
                    return Err(Error::invalid(
                        Location { row: None, field: Some(format!("parts.{name}.aliases")) },
                        format!("alias `{a}` of part `{name}` also names part `{}`", self.parts[j]),
                    ));
                }
            }
            part_info[k] = info.clone();
        }
        let aabb = self.aabb.unwrap_or_else(Aabb::new_invalid);
        let size = aabb.maxs - aabb.mins;
        let extent = size.max_element();
        if extent > MAX_TABLE_TOP_EXTENT {
            self.warnings.push(format!(
                "the object is {extent:.3} units across ({:.3} x {:.3} x {:.3}), large for a table-top object in \
                 metres: if the file is in millimetres load it with scale 0.001 (it would be {:.3} m; the CLI's \
                 `--scale 0.001`, or `scale = [0.001, 0.001, 0.001]` on a mesh piece), if in centimetres with scale \
                 0.01 ({:.3} m)",
                size.x,
                size.y,
                size.z,
                extent * 0.001,
                extent * 0.01
            ));
        }
        Ok(ObjectModel {
            name: spec.name.clone(),
            spec,
            parts: self.parts,
            functional,
            part_info,
            pieces: self.pieces,
            solids: self.solids,
            aabb,
            mass,
            surfaces: Arc::new(self.surfaces),
            warnings: self.warnings,
        })
    }
}

/// Reads a mesh piece's triangles: from its file (through `resolve`) or inline; scaled.
fn load_mesh(
    file: &Option<String>,
    vertices: &Option<Vec<[f32; 3]>>,
    triangles: &Option<Vec<[u32; 3]>>,
    scale: &Option<[f32; 3]>,
    row: usize,
    resolve: &mut dyn FnMut(&str) -> Result<Vec<u8>>,
) -> Result<(PartedMesh, String)> {
    let (mesh, what) = match (file, vertices, triangles) {
        (Some(f), None, None) => {
            let what = format!("mesh `{f}`");
            let fmt = MeshFormat::from_name(f).ok_or_else(|| {
                Error::invalid(
                    Location::field(row, "shape.file"),
                    format!("`{f}`: unknown mesh format (use .obj, .stl, .ply, .gltf or .glb)"),
                )
            })?;
            let bytes = resolve(f)?;
            // A glTF's external buffers are named relative to it.
            let dir = f.rsplit_once(['/', '\\']).map_or("", |(d, _)| d).to_owned();
            let mut relative = |name: &str| {
                if dir.is_empty() || name.starts_with('/') { resolve(name) } else { resolve(&format!("{dir}/{name}")) }
            };
            let m = PartedMesh::parse(&bytes, fmt, &mut relative).map_err(|e| with_row(e, row, &what))?;
            (m, what)
        }
        (None, Some(v), Some(t)) => {
            let what = "inline mesh".to_owned();
            let m = Mesh::new(v.iter().map(|a| Vec3::from(*a)).collect(), t.clone())
                .map_err(|e| with_row(e, row, &what))?;
            (PartedMesh::unnamed(m), what)
        }
        _ => {
            return Err(Error::invalid(
                Location::field(row, "shape"),
                "a mesh piece needs either `file` or both `vertices` and `triangles`",
            ));
        }
    };
    Ok((scale_mesh(mesh, scale, row)?, what))
}

/// A mesh piece's triangles scaled by its `scale`.
fn scale_mesh(mesh: PartedMesh, scale: &Option<[f32; 3]>, row: usize) -> Result<PartedMesh> {
    match scale {
        Some(s) => {
            for (k, v) in s.iter().enumerate() {
                positive(*v, row, &format!("shape.scale[{k}]"))?;
            }
            Ok(mesh.scaled(Vec3::from(*s)))
        }
        None => Ok(mesh),
    }
}

fn transform_mesh(mut m: Mesh, pose: &Pose) -> Mesh {
    for v in &mut m.vertices {
        *v = pose.transform_point(*v);
    }
    m
}

fn positive(v: f32, row: usize, field: &str) -> Result<f32> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(Error::invalid(Location::field(row, field), format!("{field} must be finite and > 0 (got {v})")))
    }
}

/// Rotation taking parry's canonical y axis (capsules, cylinders) to `axis`.
fn y_to(axis: Axis) -> Pose {
    Pose::from_rotation(Quat::from_rotation_arc(Vec3::Y, axis.unit()))
}

/// The shape and surface mesh of a primitive piece.
fn build_primitive(spec: &ShapeSpec, row: usize) -> Result<(SharedShape, Mesh)> {
    let oriented = |local: Pose, s: SharedShape| -> SharedShape {
        if local == Pose::IDENTITY { s } else { SharedShape::compound(vec![(local, s)]) }
    };
    let (shape, (verts, tris)) = match spec {
        ShapeSpec::Box { half_extents } => {
            let h = Vec3::from(*half_extents);
            for (k, v) in h.to_array().iter().enumerate() {
                positive(*v, row, &format!("shape.half_extents[{k}]"))?;
            }
            let c = Cuboid::new(h);
            let m = c.to_trimesh();
            (SharedShape::new(c), m)
        }
        ShapeSpec::Sphere { radius } => {
            let b = Ball::new(positive(*radius, row, "shape.radius")?);
            let m = b.to_trimesh(16, 24);
            (SharedShape::new(b), m)
        }
        ShapeSpec::Capsule { half_length, radius, axis } => {
            let c = Capsule::new_y(
                positive(*half_length, row, "shape.half_length")?,
                positive(*radius, row, "shape.radius")?,
            );
            let (v, t) = c.to_trimesh(24, 8);
            let local = y_to(*axis);
            let v = v.into_iter().map(|p| local.transform_point(p)).collect();
            (oriented(local, SharedShape::new(c)), (v, t))
        }
        ShapeSpec::Cylinder { half_length, radius, axis } => {
            let c = Cylinder::new(
                positive(*half_length, row, "shape.half_length")?,
                positive(*radius, row, "shape.radius")?,
            );
            let (v, t) = c.to_trimesh(32);
            let local = y_to(*axis);
            let v = v.into_iter().map(|p| local.transform_point(p)).collect();
            (oriented(local, SharedShape::new(c)), (v, t))
        }
        ShapeSpec::Mesh { .. } => {
            return Err(Error::invalid(Location::field(row, "shape"), "a mesh is not a primitive"));
        }
    };
    Ok((shape, Mesh { vertices: verts, triangles: tris }))
}

/// Adds the piece row (and a prefix) to an error from a nested parser.
fn with_row(e: Error, row: usize, what: &str) -> Error {
    match e {
        Error::Invalid { location, message } => {
            let inner = match (location.row, location.field) {
                (Some(r), Some(f)) => format!(" ({f} {r})"),
                (Some(r), None) => format!(" (element {r})"),
                (None, Some(f)) => format!(" ({f})"),
                (None, None) => String::new(),
            };
            Error::invalid(Location::field(row, "shape"), format!("{what}{inner}: {message}"))
        }
        Error::Parse { format, message } => {
            Error::invalid(Location::field(row, "shape"), format!("{what}: {format} parse error: {message}"))
        }
        other => other,
    }
}
