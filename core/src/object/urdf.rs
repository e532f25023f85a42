//! Single-link URDF objects: the link's visual (else collision) geometry, its `origin`, a mesh's
//! `scale`, and the inertial `mass`.
//!
//! Parsed as XML with `roxmltree`, which keeps line numbers for messages and needs no file
//! system. Mesh file names are resolved through the caller's resolver, relative to the URDF: a
//! `package://pkg/meshes/mug.obj` is tried as `meshes/mug.obj`, then `../meshes/mug.obj` (the
//! URDF in `pkg/urdf/`), then `mug.obj`; `file://` is stripped.

use std::collections::HashMap;

use super::{ObjectSpec, PieceSpec, PoseSpec, RotationSpec, ShapeSpec};
use crate::error::{Error, Result};

fn err(message: impl std::fmt::Display) -> Error {
    Error::parse("URDF", message)
}

/// What a URDF gives: the object spec, notes for the warnings, and the mesh files already read
/// (by the name the spec uses for them).
pub(super) type Urdf = (ObjectSpec, Vec<String>, HashMap<String, Vec<u8>>);

/// Reads a URDF (see the module documentation).
pub(super) fn spec(text: &str, resolve: &mut dyn FnMut(&str) -> Result<Vec<u8>>) -> Result<Urdf> {
    let doc = roxmltree::Document::parse(text).map_err(|e| err(format!("not well-formed XML: {e}")))?;
    let line = |n: roxmltree::Node<'_, '_>| doc.text_pos_at(n.range().start).row;
    let root = doc.root_element();
    if root.tag_name().name() != "robot" {
        return Err(err(format!("line {}: the root element is <{}>, not <robot>", line(root), root.tag_name().name())));
    }
    let name = root.attribute("name").unwrap_or("urdf_object").to_owned();
    let links: Vec<_> = root.children().filter(|n| n.has_tag_name("link")).collect();
    let link_name = |n: &roxmltree::Node<'_, '_>| n.attribute("name").unwrap_or("(unnamed)").to_owned();
    let names: Vec<String> = links.iter().map(link_name).collect();
    let has_geometry = |n: &roxmltree::Node<'_, '_>| {
        n.children()
            .filter(|c| c.has_tag_name("visual") || c.has_tag_name("collision"))
            .any(|c| c.children().any(|g| g.has_tag_name("geometry")))
    };
    let mut notes = Vec::new();
    let link = match links.as_slice() {
        [] => return Err(err("the robot has no <link>")),
        [one] => *one,
        many => {
            let with: Vec<_> = many.iter().filter(|l| has_geometry(l)).collect();
            match with.as_slice() {
                [one] => {
                    notes.push(format!(
                        "the URDF has {} links ({}); using `{}`, the only one with geometry",
                        many.len(),
                        names.join(", "),
                        link_name(one)
                    ));
                    **one
                }
                _ => {
                    return Err(err(format!(
                        "the robot has {} links ({}), {} of them with geometry: an object must be a single link \
                         (split the URDF, or export the link you mean on its own)",
                        many.len(),
                        names.join(", "),
                        with.len()
                    )));
                }
            }
        }
    };
    let lname = link_name(&link);
    let visuals: Vec<_> = link.children().filter(|c| c.has_tag_name("visual")).collect();
    let collisions: Vec<_> = link.children().filter(|c| c.has_tag_name("collision")).collect();
    let (elements, kind) = if visuals.is_empty() { (collisions, "collision") } else { (visuals, "visual") };
    if elements.is_empty() {
        return Err(err(format!("line {}: link `{lname}` has no <visual> or <collision> geometry", line(link))));
    }
    let mut files = HashMap::new();
    let mut pieces = Vec::new();
    for (k, el) in elements.iter().enumerate() {
        let here =
            |n: roxmltree::Node<'_, '_>, m: String| err(format!("line {}: link `{lname}` {kind} {k}: {m}", line(n)));
        let origin = el.children().find(|c| c.has_tag_name("origin"));
        let pose = match origin {
            Some(o) => PoseSpec {
                translation: triple(o, "xyz", [0.0; 3]).map_err(|m| here(o, m))?,
                rotation: Some(RotationSpec::Rpy(triple(o, "rpy", [0.0; 3]).map_err(|m| here(o, m))?)),
            },
            None => PoseSpec::default(),
        };
        let Some(geometry) = el.children().find(|c| c.has_tag_name("geometry")) else {
            return Err(here(*el, "no <geometry>".into()));
        };
        let Some(g) = geometry.children().find(roxmltree::Node::is_element) else {
            return Err(here(geometry, "<geometry> is empty".into()));
        };
        let part_name = el.attribute("name").filter(|n| !n.trim().is_empty()).unwrap_or("body").to_owned();
        let number = |n: roxmltree::Node<'_, '_>, a: &str| -> Result<f32> {
            let v = n.attribute(a).ok_or_else(|| here(n, format!("<{}> has no `{a}`", n.tag_name().name())))?;
            v.trim().parse::<f32>().map_err(|_| here(n, format!("`{a}=\"{v}\"` is not a number")))
        };
        let (part, shape) = match g.tag_name().name() {
            "mesh" => {
                let Some(filename) = g.attribute("filename") else {
                    return Err(here(g, "<mesh> has no `filename`".into()));
                };
                let scale = match g.attribute("scale") {
                    Some(_) => Some(triple(g, "scale", [1.0; 3]).map_err(|m| here(g, m))?),
                    None => None,
                };
                let file = find_mesh(filename, resolve, &mut files).map_err(|m| here(g, m))?;
                (None, ShapeSpec::Mesh { file: Some(file), vertices: None, triangles: None, scale })
            }
            "box" => {
                let s = triple(g, "size", [0.0; 3]).map_err(|m| here(g, m))?;
                (Some(part_name), ShapeSpec::Box { half_extents: s.map(|x| x * 0.5) })
            }
            "cylinder" => (
                Some(part_name),
                ShapeSpec::Cylinder {
                    half_length: number(g, "length")? * 0.5,
                    radius: number(g, "radius")?,
                    axis: super::Axis::Z,
                },
            ),
            "sphere" => (Some(part_name), ShapeSpec::Sphere { radius: number(g, "radius")? }),
            other => {
                return Err(here(
                    g,
                    format!("geometry <{other}> is not supported (use mesh, box, cylinder or sphere)"),
                ));
            }
        };
        pieces.push(PieceSpec { part, shape, pose });
    }
    let mass = match link
        .children()
        .find(|c| c.has_tag_name("inertial"))
        .and_then(|i| i.children().find(|c| c.has_tag_name("mass")))
    {
        Some(m) => {
            let v = m.attribute("value").unwrap_or("");
            let x: f32 = v
                .trim()
                .parse()
                .map_err(|_| err(format!("line {}: link `{lname}` <mass value=\"{v}\"> is not a number", line(m))))?;
            if !(x.is_finite() && x > 0.0) {
                return Err(err(format!("line {}: link `{lname}` mass must be > 0 (got {v})", line(m))));
            }
            Some(x)
        }
        None => None,
    };
    let spec = ObjectSpec {
        name,
        description: None,
        functional_parts: vec![],
        density: super::default_density(),
        mass,
        parts: Default::default(),
        pieces,
    };
    Ok((spec, notes, files))
}

/// Three numbers from an attribute (`"0 0.1 0"`), or `default` when it is absent.
fn triple(n: roxmltree::Node<'_, '_>, attr: &str, default: [f32; 3]) -> std::result::Result<[f32; 3], String> {
    let Some(v) = n.attribute(attr) else { return Ok(default) };
    let nums: Vec<f32> = v
        .split_whitespace()
        .map(str::parse)
        .collect::<std::result::Result<_, _>>()
        .map_err(|_| format!("`{attr}=\"{v}\"` is not three numbers"))?;
    match nums.as_slice() {
        [a, b, c] if [a, b, c].iter().all(|x| x.is_finite()) => Ok([*a, *b, *c]),
        _ => Err(format!("`{attr}=\"{v}\"` must be three finite numbers")),
    }
}

/// Finds a mesh file named in a URDF through the resolver; returns the name it was found under
/// (its bytes kept in `files`).
fn find_mesh(
    filename: &str,
    resolve: &mut dyn FnMut(&str) -> Result<Vec<u8>>,
    files: &mut HashMap<String, Vec<u8>>,
) -> std::result::Result<String, String> {
    let mut candidates = Vec::new();
    if let Some(rest) = filename.strip_prefix("package://") {
        // `package://<package>/<path>`: the package root is unknown here.
        let path = rest.split_once('/').map_or(rest, |(_, p)| p);
        candidates.push(path.to_owned());
        candidates.push(format!("../{path}"));
    } else if let Some(rest) = filename.strip_prefix("file://") {
        candidates.push(rest.to_owned());
    } else {
        candidates.push(filename.to_owned());
    }
    if let Some(base) = filename.rsplit('/').next()
        && !candidates.iter().any(|c| c == base)
    {
        candidates.push(base.to_owned());
    }
    if crate::mesh::MeshFormat::from_name(filename).is_none() {
        let ext = filename.rsplit_once('.').map_or("", |(_, e)| e);
        return Err(format!(
            "mesh `{filename}`: the .{ext} format is not read here; convert it to .obj, .stl, .ply, .gltf or .glb"
        ));
    }
    let mut last = String::new();
    for c in &candidates {
        match resolve(c) {
            Ok(bytes) => {
                files.insert(c.clone(), bytes);
                return Ok(c.clone());
            }
            Err(e) => last = e.to_string(),
        }
    }
    Err(format!("mesh file `{filename}` not found (tried {}): {last}", candidates.join(", ")))
}
