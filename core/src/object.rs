//! Objects as compounds of named parts, and their file format.
//!
//! An object lives in its own frame and is a list of **pieces**; each piece is a primitive (box,
//! sphere, capsule, cylinder) or a closed triangle mesh, posed in the object frame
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
//! A mesh piece either embeds its triangles (`vertices`, `triangles`) or names a `file`, whose
//! bytes the caller's resolver supplies (the core does not read files).

use std::sync::Arc;

use parry3d::bounding_volume::{Aabb, BoundingVolume};
use parry3d::mass_properties::MassProperties;
use parry3d::shape::{Ball, Capsule, Cuboid, Cylinder, SharedShape, TriMesh, TriMeshFlags};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Location, Result};
use crate::math::{Mat3, Pose, Quat, Vec3};
use crate::mesh::{Mesh, MeshFormat};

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
    /// A closed triangle mesh, inline or from a file the caller resolves.
    Mesh {
        /// File (OBJ or STL) to read through the resolver.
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
    /// The part this piece belongs to.
    pub part: String,
    /// Its geometry.
    pub shape: ShapeSpec,
    /// `object_from_piece`.
    #[serde(default)]
    pub pose: PoseSpec,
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
    /// The pieces.
    pub pieces: Vec<PieceSpec>,
}

fn default_density() -> f32 {
    1000.0
}

/// A built piece: its part, pose and parry shape.
#[derive(Clone)]
pub struct Piece {
    /// Index into [`ObjectModel::parts`].
    pub part: usize,
    /// `object_from_piece`.
    pub pose: Pose,
    /// The collision shape.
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

/// A resolver that knows no files: mesh pieces must embed their triangles.
pub fn no_files(name: &str) -> Result<Vec<u8>> {
    Err(Error::invalid(
        Location { row: None, field: Some("file".into()) },
        format!("mesh file `{name}` cannot be read here: embed `vertices`/`triangles` or load through the CLI"),
    ))
}

/// An object ready for geometric queries.
#[derive(Clone, Debug)]
pub struct ObjectModel {
    /// Object name.
    pub name: String,
    /// The spec it was built from.
    pub spec: ObjectSpec,
    parts: Vec<String>,
    functional: Vec<bool>,
    /// The pieces.
    pub pieces: Vec<Piece>,
    /// Bounding box of all pieces in the object frame.
    pub aabb: Aabb,
    /// Mass properties (centre of mass, principal axes) at the spec's density.
    pub mass: MassProperties,
    /// Surface meshes of the pieces in the object frame (for sampling and drawing).
    pub surfaces: Arc<Vec<Mesh>>,
    /// Non-fatal problems met while building (an inside-out mesh that was flipped, …), for the
    /// caller to show.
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

    /// Builds an object from a single closed mesh, all of it one part.
    pub fn from_mesh(name: &str, part: &str, mesh: &Mesh) -> Result<Self> {
        let spec = ObjectSpec {
            name: name.into(),
            description: None,
            functional_parts: vec![],
            density: default_density(),
            pieces: vec![PieceSpec {
                part: part.into(),
                shape: ShapeSpec::Mesh {
                    file: None,
                    vertices: Some(mesh.vertices.iter().map(|v| v.to_array()).collect()),
                    triangles: Some(mesh.triangles.clone()),
                    scale: None,
                },
                pose: PoseSpec::default(),
            }],
        };
        Self::from_spec(spec, &mut no_files)
    }

    /// Builds an object from its spec; validates every piece.
    pub fn from_spec(spec: ObjectSpec, resolve: &mut dyn FnMut(&str) -> Result<Vec<u8>>) -> Result<Self> {
        if spec.pieces.is_empty() {
            return Err(Error::invalid(Location::default(), format!("object `{}` has no pieces", spec.name)));
        }
        if !(spec.density.is_finite() && spec.density > 0.0) {
            return Err(Error::invalid(
                Location { row: None, field: Some("density".into()) },
                format!("object `{}`: density must be > 0", spec.name),
            ));
        }
        let mut parts: Vec<String> = Vec::new();
        let mut pieces = Vec::with_capacity(spec.pieces.len());
        let mut surfaces = Vec::with_capacity(spec.pieces.len());
        let mut mass: Option<MassProperties> = None;
        let mut aabb = Aabb::new_invalid();
        let mut warnings = Vec::new();
        for (i, p) in spec.pieces.iter().enumerate() {
            if p.part.trim().is_empty() {
                return Err(Error::invalid(Location::field(i, "part"), "piece has an empty part name"));
            }
            let part = match parts.iter().position(|n| n == &p.part) {
                Some(k) => k,
                None => {
                    parts.push(p.part.clone());
                    parts.len() - 1
                }
            };
            let pose = p.pose.to_pose(Location::field(i, "pose"))?;
            let (shape, surface) = build_shape(&p.shape, i, resolve, &mut warnings)?;
            let piece_aabb = shape.compute_aabb(&pose);
            aabb.merge(&piece_aabb);
            let mp = shape.mass_properties(spec.density).transform_by(&pose);
            mass = Some(match mass {
                Some(m) => m + mp,
                None => mp,
            });
            surfaces.push(transform_mesh(surface, &pose));
            pieces.push(Piece { part, pose, shape, aabb: piece_aabb });
        }
        let mut functional = vec![false; parts.len()];
        for f in &spec.functional_parts {
            match parts.iter().position(|n| n == f) {
                Some(k) => functional[k] = true,
                None => {
                    return Err(Error::unknown("functional part", f, &parts));
                }
            }
        }
        Ok(Self {
            name: spec.name.clone(),
            spec,
            parts,
            functional,
            pieces,
            aabb,
            mass: mass.unwrap_or_else(|| MassProperties::new(Vec3::ZERO, 0.0, Vec3::ZERO)),
            surfaces: Arc::new(surfaces),
            warnings,
        })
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

    /// Whether `p_object` lies inside (or on) the object.
    pub fn contains_point(&self, p_object: Vec3) -> bool {
        self.pieces
            .iter()
            .any(|piece| piece.aabb.contains_local_point(p_object) && piece.shape.contains_point(&piece.pose, p_object))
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

fn build_shape(
    spec: &ShapeSpec,
    row: usize,
    resolve: &mut dyn FnMut(&str) -> Result<Vec<u8>>,
    warnings: &mut Vec<String>,
) -> Result<(SharedShape, Mesh)> {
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
        ShapeSpec::Mesh { file, vertices, triangles, scale } => {
            let mesh = match (file, vertices, triangles) {
                (Some(f), None, None) => {
                    let fmt = MeshFormat::from_name(f).ok_or_else(|| {
                        Error::invalid(
                            Location::field(row, "shape.file"),
                            format!("`{f}`: unknown mesh format (use .obj or .stl)"),
                        )
                    })?;
                    let bytes = resolve(f)?;
                    Mesh::parse(&bytes, fmt).map_err(|e| with_row(e, row, &format!("mesh `{f}`")))?
                }
                (None, Some(v), Some(t)) => Mesh::new(v.iter().map(|a| Vec3::from(*a)).collect(), t.clone())
                    .map_err(|e| with_row(e, row, "inline mesh"))?,
                _ => {
                    return Err(Error::invalid(
                        Location::field(row, "shape"),
                        "a mesh piece needs either `file` or both `vertices` and `triangles`",
                    ));
                }
            };
            let mut mesh = match scale {
                Some(s) => {
                    for (k, v) in s.iter().enumerate() {
                        positive(*v, row, &format!("shape.scale[{k}]"))?;
                    }
                    mesh.scaled(Vec3::from(*s))
                }
                None => mesh,
            };
            // An inside-out mesh would make every inside test, volume and contact normal wrong.
            if let Some(v) = mesh.orient_outward() {
                let what = file.as_deref().map_or_else(|| "inline mesh".to_owned(), |f| format!("mesh `{f}`"));
                warnings.push(format!(
                    "piece {row} ({what}): the mesh is inside out (signed volume {v:.3e} m³, triangles facing \
                     inwards); its triangles were flipped to face outwards"
                ));
            }
            let tm = TriMesh::with_flags(
                mesh.vertices.clone(),
                mesh.triangles.clone(),
                TriMeshFlags::ORIENTED | TriMeshFlags::MERGE_DUPLICATE_VERTICES,
            )
            .map_err(|e| Error::invalid(Location::field(row, "shape"), format!("mesh rejected: {e}")))?;
            let out = (mesh.vertices, mesh.triangles);
            (SharedShape::new(tm), out)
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
