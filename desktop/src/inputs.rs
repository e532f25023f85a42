//! Loading the inputs of a command: task, object, gripper and candidate files, with the file
//! name in every error.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{Context, Result, bail};
use gtpfa::grasp::Grasp;
use gtpfa::gripper::Gripper;
use gtpfa::io::json::GraspFrame;
use gtpfa::math::Pose;
use gtpfa::object::ObjectModel;
use gtpfa::scene::Scene;
use gtpfa::task::Task;

/// A usage problem that is not a core error (missing file, unknown extension): exit code 2.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct BadInput(pub String);

/// Fails with [`BadInput`].
pub fn bad<T>(msg: impl Into<String>) -> Result<T> {
    Err(BadInput(msg.into()).into())
}

fn read(path: &Path) -> Result<Vec<u8>> {
    match std::fs::read(path) {
        Ok(b) => Ok(b),
        Err(e) => bad(format!("{}: cannot read: {e}", path.display())),
    }
}

fn read_text(path: &Path) -> Result<String> {
    let bytes = read(path)?;
    match String::from_utf8(bytes) {
        Ok(s) => Ok(s),
        Err(e) => bad(format!("{}: not UTF-8 text: {e}", path.display())),
    }
}

/// A gripper: a preset name or a TOML/JSON file.
pub fn gripper(spec: &str) -> Result<Gripper> {
    let path = Path::new(spec);
    let is_file = spec.ends_with(".toml") || spec.ends_with(".json") || path.exists();
    if !is_file {
        return Ok(Gripper::preset(spec)?);
    }
    let text = read_text(path)?;
    let g = if spec.ends_with(".json") { Gripper::from_json_str(&text) } else { Gripper::from_toml_str(&text) };
    g.with_context(|| format!("{}: bad gripper file", path.display()))
}

/// An object file (TOML/JSON object spec, or a bare OBJ/STL mesh as a one-part object). Mesh
/// files referred to by the spec are read relative to the object file.
pub fn object(path: &Path) -> Result<ObjectModel> {
    let name = path.display().to_string();
    let lower = name.to_ascii_lowercase();
    let dir: PathBuf = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let mut resolve = |file: &str| -> gtpfa::Result<Vec<u8>> {
        let p = dir.join(file);
        std::fs::read(&p).or_else(|e| {
            // Fall back to the built-in meshes (so copies of built-in objects work anywhere).
            gtpfa::assets::mesh_bytes(file).map_err(|_| {
                gtpfa::Error::invalid(
                    gtpfa::error::Location { row: None, field: Some("file".into()) },
                    format!("mesh file {}: {e}", p.display()),
                )
            })
        })
    };
    let model = if lower.ends_with(".toml") {
        ObjectModel::from_toml_str(&read_text(path)?, &mut resolve)
    } else if lower.ends_with(".json") {
        ObjectModel::from_json_str(&read_text(path)?, &mut resolve)
    } else if let Some(fmt) = gtpfa::mesh::MeshFormat::from_name(&lower) {
        let bytes = read(path)?;
        gtpfa::mesh::Mesh::parse(&bytes, fmt).and_then(|m| {
            let stem = path.file_stem().map_or("mesh".into(), |s| s.to_string_lossy().into_owned());
            ObjectModel::from_mesh(&stem, "body", &m)
        })
    } else {
        return bad(format!("{name}: unknown object format (use .toml, .json, .obj or .stl)"));
    };
    model.with_context(|| format!("{name}: bad object"))
}

/// The task scene, with the target object replaced by a custom object when given.
pub fn task(task: &str, custom_object: Option<&Path>) -> Result<Task> {
    let mut t = gtpfa::assets::task(task)?;
    if let Some(path) = custom_object {
        let model = object(path)?;
        let target = t.target;
        t.scene.objects[target].model = Arc::new(model);
    }
    Ok(t)
}

/// A scene with a single custom object on a table, with its frame at the world origin.
pub fn object_scene(path: &Path) -> Result<Scene> {
    let model = object(path)?;
    Ok(Scene::single(Arc::new(model), Pose::IDENTITY))
}

/// Reads candidates (.npy GraspNet GraspGroup or .json) with the file name in every error.
pub fn candidates(path: &Path) -> Result<Vec<Grasp>> {
    let name = path.display().to_string();
    let lower = name.to_ascii_lowercase();
    if lower.ends_with(".npy") {
        let bytes = read(path)?;
        gtpfa::io::npy::read_graspnet_npy(&bytes).with_context(|| format!("{name}: bad GraspNet .npy"))
    } else if lower.ends_with(".json") {
        let list = gtpfa::io::json::read_grasps_json(&read_text(path)?)
            .with_context(|| format!("{name}: bad candidates JSON"))?;
        if list.frame == Some(GraspFrame::World) {
            bail!(BadInput(format!("{name}: candidates are in the world frame; gtpfa check expects the object frame")));
        }
        Ok(list.grasps)
    } else {
        bad(format!("{name}: unknown candidates format (use .npy or .json)"))
    }
}

/// Writes candidates by extension.
pub fn write_candidates(path: &Path, grasps: &[Grasp]) -> Result<()> {
    let lower = path.display().to_string().to_ascii_lowercase();
    let bytes = if lower.ends_with(".npy") {
        gtpfa::io::npy::write_graspnet_npy(grasps)
    } else if lower.ends_with(".json") {
        gtpfa::io::json::write_grasps_json(grasps, GraspFrame::Object).into_bytes()
    } else {
        return bad(format!("{}: unknown candidates format (use .npy or .json)", path.display()));
    };
    crate::output::write_file(path, &bytes)
}
