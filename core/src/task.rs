//! Tasks: a scene of objects on a table, the object to grasp, and the instruction.
//!
//! Task files are TOML and refer to objects by name:
//!
//! ```toml
//! name = "pull-cube-tool"
//! env_id = "PullCubeTool-v1"
//! instruction = "Use the L-shaped tool to pull the red cube towards the robot."
//! target = "l_tool"
//! [table]
//! height = 0.0
//! [[objects]]
//! object = "l_tool"
//! pose = { translation = [0.0, 0.0, 0.025] }
//! ```

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Location, Result};
use crate::object::{ObjectModel, PoseSpec};
use crate::scene::{Scene, SceneObject, Table};

/// An object placement in a task file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlacementSpec {
    /// Object name (an object asset).
    pub object: String,
    /// `world_from_object` at the task's nominal reset.
    #[serde(default)]
    pub pose: PoseSpec,
}

/// A task file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskSpec {
    /// Our task name (kebab case), e.g. `pull-cube-tool`.
    pub name: String,
    /// The ManiSkill3 environment id, e.g. `PullCubeTool-v1`.
    pub env_id: String,
    /// The language instruction.
    pub instruction: String,
    /// Name of the object to grasp.
    pub target: String,
    /// The table; absent means no table.
    #[serde(default)]
    pub table: Option<Table>,
    /// Objects in the scene.
    pub objects: Vec<PlacementSpec>,
}

/// A loaded task.
#[derive(Clone, Debug)]
pub struct Task {
    /// The spec.
    pub spec: TaskSpec,
    /// The scene at nominal reset.
    pub scene: Scene,
    /// Index of the target object in `scene.objects`.
    pub target: usize,
}

impl Task {
    /// Builds a task from its spec; `object` looks up object models by name.
    pub fn from_spec(spec: TaskSpec, object: &mut dyn FnMut(&str) -> Result<ObjectModel>) -> Result<Self> {
        let mut objects = Vec::with_capacity(spec.objects.len());
        let mut target = None;
        for (i, p) in spec.objects.iter().enumerate() {
            let model = Arc::new(object(&p.object)?);
            if p.object == spec.target {
                target = Some(i);
            }
            let world_from_object = p.pose.to_pose(Location::field(i, "pose"))?;
            objects.push(SceneObject { model, world_from_object });
        }
        let target = target.ok_or_else(|| {
            Error::unknown("target object", &spec.target, spec.objects.iter().map(|o| o.object.as_str()))
        })?;
        Ok(Self { scene: Scene { objects, table: spec.table }, target, spec })
    }

    /// The target object.
    pub fn target_object(&self) -> &SceneObject {
        &self.scene.objects[self.target]
    }
}
