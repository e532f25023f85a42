//! Scenes: objects placed in the world, a table plane, and point clouds.

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::math::{Pose, Vec3};
use crate::object::ObjectModel;

/// A horizontal table: the half-space `z <= height` in the world frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Table {
    /// Height of the table top, metres.
    pub height: f32,
}

impl Default for Table {
    fn default() -> Self {
        Self { height: 0.0 }
    }
}

/// An object placed in a scene.
#[derive(Clone, Debug)]
pub struct SceneObject {
    /// The object's model.
    pub model: Arc<ObjectModel>,
    /// `world_from_object`.
    pub world_from_object: Pose,
}

/// Objects with poses and an optional table.
#[derive(Clone, Debug, Default)]
pub struct Scene {
    /// The objects; index 0 is the target by convention of the built-in tasks.
    pub objects: Vec<SceneObject>,
    /// The table, if any.
    pub table: Option<Table>,
}

impl Scene {
    /// A scene with one object on a table at height 0.
    pub fn single(model: Arc<ObjectModel>, world_from_object: Pose) -> Self {
        Self { objects: vec![SceneObject { model, world_from_object }], table: Some(Table::default()) }
    }
}

/// A point cloud in some frame (usually the camera's or the world's).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PointCloud {
    /// The points, metres.
    pub points: Vec<Vec3>,
}

impl PointCloud {
    /// A cloud from points.
    pub fn new(points: Vec<Vec3>) -> Self {
        Self { points }
    }

    /// Samples the surface of an object placed at `world_from_object`, `n` points, seeded.
    pub fn sample_object(object: &ObjectModel, world_from_object: &Pose, n: usize, seed: u64) -> Self {
        let samples = crate::sampler::SurfaceSampler::new(object).sample(n, seed);
        Self::new(samples.into_iter().map(|s| world_from_object.transform_point(s.point)).collect())
    }
}
