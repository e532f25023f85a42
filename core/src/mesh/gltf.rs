//! glTF 2.0 (`.gltf` JSON and `.glb` binary) through the `gltf` crate, without its file
//! access: a GLB's embedded buffer and `data:` URIs are read here, other buffer URIs through
//! the caller's resolver.
//!
//! Every node of the default scene (or of the first scene, or every root mesh when the file has
//! no scene) that holds a mesh contributes its triangles, moved by the node's world transform.
//! A part is named after the node when the node has a name, else after its mesh, else
//! `mesh<k>`. Triangle strips and fans are unrolled; points and lines are skipped.
//!
//! Accessor bounds, strides and types are checked before any data is read, so a file whose
//! buffer views point past its buffers is an error, never a panic.

use base64::Engine as _;
use gltf::accessor::{DataType, Dimensions};
use gltf::mesh::Mode;

use super::{Mesh, PartedMesh};
use crate::error::{Error, Result};
use crate::math::Vec3;
use glam::Mat4;

/// The most triangles a glTF file may expand to (nodes may instance one mesh many times).
pub const MAX_GLTF_TRIANGLES: usize = 20_000_000;

/// Deepest node nesting followed (a malformed file could loop).
const MAX_DEPTH: usize = 64;

fn err(message: impl std::fmt::Display) -> Error {
    Error::parse("glTF", message)
}

/// Parses `.gltf` or `.glb` bytes.
pub(super) fn parse(bytes: &[u8], resolve: &mut dyn FnMut(&str) -> Result<Vec<u8>>) -> Result<PartedMesh> {
    // Parsed without validation first: gltf-json's validation indexes the accessor a POSITION
    // attribute names before checking that it exists (and panics when it does not).
    let bytes = crate::io::strip_bom_bytes(bytes);
    // The GLB reader subtracts the 12-byte header from the length it declares unchecked.
    if let Some(len) = bytes.strip_prefix(b"glTF").and_then(|rest| rest.get(4..8))
        && let Ok(len) = <[u8; 4]>::try_from(len)
        && u32::from_le_bytes(len) < 12
    {
        return Err(err(format!(
            "GLB header declares a total length of {} bytes, less than the 12-byte header itself",
            u32::from_le_bytes(len)
        )));
    }
    let raw = gltf::Gltf::from_slice_without_validation(bytes).map_err(err)?;
    check_position_indices(raw.document.as_json())?;
    let blob = raw.blob;
    let document = gltf::Document::from_json(raw.document.into_json()).map_err(err)?;
    let file = gltf::Gltf { document, blob };
    let doc = &file.document;
    // The bytes of every buffer, checked against the length the file declares.
    let mut buffers: Vec<Vec<u8>> = Vec::new();
    for b in doc.buffers() {
        let data = match b.source() {
            gltf::buffer::Source::Bin => file.blob.clone().ok_or_else(|| {
                err(format!("buffer {} refers to the GLB binary chunk, but there is none", b.index()))
            })?,
            gltf::buffer::Source::Uri(uri) => read_uri(uri, resolve).map_err(|e| match e {
                Error::Parse { message, .. } => err(format!("buffer {} (`{}`): {message}", b.index(), short(uri))),
                other => other,
            })?,
        };
        if data.len() < b.length() {
            return Err(err(format!(
                "buffer {} declares {} bytes but has {} (truncated)",
                b.index(),
                b.length(),
                data.len()
            )));
        }
        buffers.push(data);
    }
    if doc.meshes().len() == 0 {
        return Err(err("the file has no meshes (nothing to grasp)"));
    }
    let mut out = Builder::default();
    let scene = doc.default_scene().or_else(|| doc.scenes().next());
    match scene {
        Some(scene) => {
            for node in scene.nodes() {
                out.visit(&node, Mat4::IDENTITY, &buffers, 0)?;
            }
        }
        None => {
            for mesh in doc.meshes() {
                let name = mesh.name().map_or_else(|| format!("mesh{}", mesh.index()), str::to_owned);
                out.add_mesh(&mesh, &name, Mat4::IDENTITY, &buffers)?;
            }
        }
    }
    if out.triangles.is_empty() {
        return Err(err(
            "the file has meshes but no triangles in its scene (only points or lines, or no node uses a mesh)",
        ));
    }
    let mesh = Mesh { vertices: out.vertices, triangles: out.triangles };
    Ok(PartedMesh { mesh, parts: out.parts, triangle_part: out.triangle_part })
}

/// Every primitive's POSITION accessor exists.
fn check_position_indices(root: &gltf::json::Root) -> Result<()> {
    let n = root.accessors.len();
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, prim) in mesh.primitives.iter().enumerate() {
            let position = gltf::json::validation::Checked::Valid(gltf::Semantic::Positions);
            if let Some(i) = prim.attributes.get(&position)
                && i.value() >= n
            {
                return Err(err(format!(
                    "mesh {m} primitive {p}: POSITION names accessor {}, but the file has {n} accessors",
                    i.value()
                )));
            }
        }
    }
    Ok(())
}

/// A URI shortened for messages (data URIs are long).
fn short(uri: &str) -> String {
    if uri.len() > 40 { format!("{}…", uri.chars().take(40).collect::<String>()) } else { uri.to_owned() }
}

/// The bytes of a buffer URI: a base64 `data:` URI, or a file through the resolver.
fn read_uri(uri: &str, resolve: &mut dyn FnMut(&str) -> Result<Vec<u8>>) -> Result<Vec<u8>> {
    if let Some(rest) = uri.strip_prefix("data:") {
        let Some((_, payload)) = rest.split_once(";base64,") else {
            return Err(err("a data URI must be base64 (`data:…;base64,…`)"));
        };
        return base64::engine::general_purpose::STANDARD
            .decode(payload.trim())
            .map_err(|e| err(format!("bad base64 in the data URI: {e}")));
    }
    // Relative file names in URIs are percent-encoded (`my%20mesh.bin`).
    resolve(&percent_decode(uri))
}

fn percent_decode(s: &str) -> String {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%'
            && i + 2 < b.len()
            && let Some(v) = std::str::from_utf8(&b[i + 1..i + 3]).ok().and_then(|h| u8::from_str_radix(h, 16).ok())
        {
            out.push(v);
            i += 3;
            continue;
        }
        out.push(b[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

#[derive(Default)]
struct Builder {
    vertices: Vec<Vec3>,
    triangles: Vec<[u32; 3]>,
    parts: Vec<String>,
    triangle_part: Vec<u32>,
}

impl Builder {
    fn visit(&mut self, node: &gltf::Node<'_>, parent: Mat4, buffers: &[Vec<u8>], depth: usize) -> Result<()> {
        if depth > MAX_DEPTH {
            return Err(err(format!("nodes nest deeper than {MAX_DEPTH} levels (a loop in `children`?)")));
        }
        let local = Mat4::from_cols_array_2d(&node.transform().matrix());
        let world = parent * local;
        if !world.is_finite() {
            return Err(err(format!("node {}: its transform is not finite", node.index())));
        }
        if let Some(mesh) = node.mesh() {
            let name =
                node.name().or_else(|| mesh.name()).map_or_else(|| format!("mesh{}", mesh.index()), str::to_owned);
            self.add_mesh(&mesh, &name, world, buffers)?;
        }
        for child in node.children() {
            self.visit(&child, world, buffers, depth + 1)?;
        }
        Ok(())
    }

    fn add_mesh(&mut self, mesh: &gltf::Mesh<'_>, name: &str, world: Mat4, buffers: &[Vec<u8>]) -> Result<()> {
        let part = match self.parts.iter().position(|p| p == name) {
            Some(k) => k,
            None => {
                self.parts.push(name.to_owned());
                self.parts.len() - 1
            }
        };
        let part = u32::try_from(part).unwrap_or(u32::MAX);
        for prim in mesh.primitives() {
            let what = format!("mesh {} (`{name}`) primitive {}", mesh.index(), prim.index());
            if !matches!(prim.mode(), Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan) {
                continue;
            }
            let Some(pos) = prim.get(&gltf::Semantic::Positions) else {
                return Err(err(format!("{what}: no POSITION attribute")));
            };
            check_accessor(&pos, buffers, &what, "POSITION", &[(DataType::F32, Dimensions::Vec3)])?;
            let index_types = [
                (DataType::U8, Dimensions::Scalar),
                (DataType::U16, Dimensions::Scalar),
                (DataType::U32, Dimensions::Scalar),
            ];
            if let Some(ind) = prim.indices() {
                check_accessor(&ind, buffers, &what, "indices", &index_types)?;
            }
            let reader = prim.reader(|b| buffers.get(b.index()).map(Vec::as_slice));
            let base = self.vertices.len();
            let Some(positions) = reader.read_positions() else {
                return Err(err(format!("{what}: POSITION cannot be read")));
            };
            self.vertices.extend(positions.map(|p| world.transform_point3(Vec3::from(p))));
            let count = self.vertices.len() - base;
            let indices: Vec<u32> = match reader.read_indices() {
                Some(i) => i.into_u32().collect(),
                None => (0..u32::try_from(count).unwrap_or(u32::MAX)).collect(),
            };
            if let Some(&bad) = indices.iter().find(|&&i| i as usize >= count) {
                return Err(err(format!("{what}: index {bad} is past its {count} vertices")));
            }
            let tris: Vec<[u32; 3]> = match prim.mode() {
                Mode::TriangleStrip => (2..indices.len())
                    .map(|k| {
                        let (a, b, c) = (indices[k - 2], indices[k - 1], indices[k]);
                        if k % 2 == 0 { [a, b, c] } else { [b, a, c] }
                    })
                    .collect(),
                Mode::TriangleFan => (2..indices.len()).map(|k| [indices[0], indices[k - 1], indices[k]]).collect(),
                _ => indices.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
            };
            // A mirroring transform (negative determinant) turns the winding inside out.
            let mirrored = world.determinant() < 0.0;
            let base = u32::try_from(base).map_err(|_| err("too many vertices"))?;
            for t in tris {
                let t = t.map(|i| i + base);
                self.triangles.push(if mirrored { [t[0], t[2], t[1]] } else { t });
                self.triangle_part.push(part);
            }
            if self.triangles.len() > MAX_GLTF_TRIANGLES {
                return Err(err(format!(
                    "the scene expands to more than {MAX_GLTF_TRIANGLES} triangles (nodes instancing large meshes)"
                )));
            }
        }
        Ok(())
    }
}

/// Checks that an accessor reads inside its buffer with a type we expect, so that reading it
/// cannot go out of bounds.
fn check_accessor(
    a: &gltf::Accessor<'_>,
    buffers: &[Vec<u8>],
    what: &str,
    field: &str,
    types: &[(DataType, Dimensions)],
) -> Result<()> {
    let here = |m: String| err(format!("{what}: {field} accessor {}: {m}", a.index()));
    if !types.iter().any(|(t, d)| *t == a.data_type() && *d == a.dimensions()) {
        return Err(here(format!("type {:?} {:?} is not supported here", a.dimensions(), a.data_type())));
    }
    if a.sparse().is_some() {
        return Err(here("sparse accessors are not supported".into()));
    }
    let Some(view) = a.view() else { return Err(here("has no buffer view".into())) };
    if a.count() == 0 {
        return Err(here("has no elements".into()));
    }
    let size = a.size();
    let stride = view.stride().unwrap_or(size);
    if stride < size {
        return Err(here(format!("stride {stride} is smaller than an element ({size} bytes)")));
    }
    let end = (a.count() - 1)
        .checked_mul(stride)
        .and_then(|x| x.checked_add(size))
        .and_then(|x| x.checked_add(a.offset()))
        .ok_or_else(|| here("size overflows".into()))?;
    if end > view.length() {
        return Err(here(format!("reads {end} bytes but its buffer view has {}", view.length())));
    }
    let data = buffers.get(view.buffer().index()).map_or(0, Vec::len);
    let view_end = view.offset().checked_add(view.length()).ok_or_else(|| here("view size overflows".into()))?;
    if view_end > data {
        return Err(here(format!("its buffer view ends at byte {view_end}, past its buffer's {data} bytes")));
    }
    Ok(())
}
