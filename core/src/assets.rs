//! The built-in assets (objects and tasks of the paper), compiled into the library.
//!
//! ```
//! let task = gtpfa::assets::task("pull-cube-tool").unwrap();
//! assert_eq!(task.spec.env_id, "PullCubeTool-v1");
//! assert!(task.target_object().model.is_functional("hook"));
//! assert!(gtpfa::assets::task("pull-cube-tools").is_err());
//! ```

use crate::error::{Error, Result};
use crate::object::ObjectModel;
use crate::task::{Task, TaskSpec};

macro_rules! embed {
    ($dir:literal: $($name:literal),* $(,)?) => {
        &[$(($name, include_str!(concat!("../../assets/", $dir, "/", $name, ".toml")))),*]
    };
}

/// Built-in object files: (name, TOML).
pub const OBJECTS: &[(&str, &str)] = embed!("objects":
    "cube_pick", "l_tool",
);

/// Built-in task files: (name, TOML).
pub const TASKS: &[(&str, &str)] = embed!("tasks":
    "pick-cube", "pull-cube-tool",
);

/// Mesh files the built-in objects refer to: (file name, bytes).
pub const MESHES: &[(&str, &[u8])] = &[];

/// Names of the built-in tasks.
pub fn task_names() -> impl Iterator<Item = &'static str> {
    TASKS.iter().map(|(n, _)| *n)
}

/// Resolves a built-in mesh file by name.
pub fn mesh_bytes(name: &str) -> Result<Vec<u8>> {
    MESHES
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, b)| b.to_vec())
        .ok_or_else(|| Error::unknown("built-in mesh", name, MESHES.iter().map(|(n, _)| *n)))
}

/// A built-in object by name.
pub fn object(name: &str) -> Result<ObjectModel> {
    let (_, text) = OBJECTS
        .iter()
        .find(|(n, _)| *n == name)
        .ok_or_else(|| Error::unknown("object", name, OBJECTS.iter().map(|(n, _)| *n)))?;
    ObjectModel::from_toml_str(text, &mut mesh_bytes)
}

/// A built-in task by name (kebab case, e.g. `pull-cube-tool`; the ManiSkill id such as
/// `PullCubeTool-v1` is accepted too).
pub fn task(name: &str) -> Result<Task> {
    let spec = task_spec(name)?;
    Task::from_spec(spec, &mut object)
}

/// The spec of a built-in task.
pub fn task_spec(name: &str) -> Result<TaskSpec> {
    for (n, text) in TASKS {
        let spec: TaskSpec = toml::from_str(text).map_err(|e| Error::parse("TOML", format!("built-in task `{n}`: {e}")))?;
        if *n == name || spec.env_id.eq_ignore_ascii_case(name) {
            return Ok(spec);
        }
    }
    Err(Error::unknown("task", name, task_names()))
}
