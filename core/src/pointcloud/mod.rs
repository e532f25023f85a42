//! Point-cloud collision and emptiness checks (the GraspNet tools' model-free rules).
//!
//! When a scene is known only from a depth camera there are no object models to collide with,
//! just points. The GraspNet tools judge a grasp from the points that fall into boxes around its
//! fingers; this module reproduces the two rule sets they use, decision for decision:
//!
//! - [`check_graspnet_eval`] — graspnetAPI's evaluation rule (`collision_detection` in
//!   `graspnetAPI/utils/eval_utils.py`): any point in a finger or the palm box is a collision,
//!   fewer than 10 points between the fingers is an empty grasp; optional crop box
//!   ([`CropBox::around`]) as graspnetAPI crops the scene to the object's bounding box.
//! - [`ModelFreeDetector`] — graspnet-baseline's `ModelFreeCollisionDetector`
//!   (`utils/collision_detector.py`): the scene is voxel-downsampled like open3d
//!   ([`voxel_downsample`]), and counts per voxel volume are compared with thresholds, with the
//!   approach space behind the palm included.
//!
//! Both classify each point by its coordinates in the grasp frame ([`GraspFrame`]: `x` binormal,
//! `y` closing, `z` approach, see [`crate::grasp`]), computed in `f64` from the `f32` inputs, with
//! the same strict and non-strict comparisons as the Python code. Given the same rotation matrix
//! (see [`GraspFrame`]) and `float64` inputs, the decisions are identical to those tools'. (Run on
//! `float32` arrays, numpy rounds every intermediate to `f32`, so a point within ~1e-8 m of a
//! face can be classified differently there.)
//!
//! Instead of the dense points × grasps tensors of the Python code, the points live in a compact
//! uniform grid ([`PointCloudIndex`]); each grasp visits only the cells its boxes can reach, so
//! 100k points × 10k grasps need a few megabytes. Results are deterministic.
//!
//! [`PointCloudRule`] and [`PointCloudChecker`] select a rule at run time.
//!
//! ```
//! use gtpfa::grasp::Grasp;
//! use gtpfa::math::{Pose, Vec3};
//! use gtpfa::pointcloud::{EvalParams, PointCloudChecker, PointCloudRule};
//! let points = vec![Vec3::new(0.0, -0.025, 0.0)]; // inside the left finger of a 4 cm grasp
//! let checker = PointCloudChecker::new(&points, &PointCloudRule::GraspNetEval(EvalParams::default())).unwrap();
//! let v = checker.check(&[Grasp::new(Pose::IDENTITY, 0.04)]).unwrap();
//! assert!(v[0].collision && v[0].counts.left == 1);
//! assert!(v[0].empty, "nothing between the fingers");
//! ```

mod eval;
mod frame;
mod index;
mod model_free;

use serde::{Deserialize, Serialize};

pub use eval::{CropBox, EvalParams, check_graspnet_eval};
pub use frame::GraspFrame;
pub use index::{DEFAULT_CELL_SIZE, PointCloudIndex};
pub use model_free::{ModelFreeDetector, ModelFreeParams, voxel_downsample};

use crate::error::{Error, Location, Result};
use crate::grasp::Grasp;
use crate::math::Vec3;

/// Numbers of points found in each region of a grasp.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RegionCounts {
    /// In the left finger (closing coordinate `y < −w/2`).
    pub left: u32,
    /// In the right finger (`y > w/2`).
    pub right: u32,
    /// In the palm ("bottom") box.
    pub bottom: u32,
    /// In the approach space behind the palm (model-free rule only; 0 for the evaluation rule).
    pub shifting: u32,
    /// Between the fingers.
    pub inner: u32,
}

/// The model-free detector's per-region "ious": point counts divided by region volume in voxels
/// (plus 1e-6), as `return_ious=True` gives them.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RegionIous {
    /// All collision regions together (compared with `collision_thresh`).
    pub global: f64,
    /// Left finger.
    pub left: f64,
    /// Right finger.
    pub right: f64,
    /// Palm box.
    pub bottom: f64,
    /// Approach space.
    pub shifting: f64,
}

/// The decision for one grasp.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PointCloudVerdict {
    /// Points in the gripper's boxes: any point (evaluation rule) or too many per volume
    /// (model-free rule). Does *not* include `empty`.
    pub collision: bool,
    /// Too few points between the fingers.
    pub empty: bool,
    /// Point counts per region.
    pub counts: RegionCounts,
    /// Counts per volume (model-free rule only).
    pub ious: Option<RegionIous>,
}

impl PointCloudVerdict {
    /// `collision || empty`: what graspnetAPI's `collision_detection` returns as its
    /// `collision_mask` (it counts empty grasps as collisions).
    pub fn rejected(&self) -> bool {
        self.collision || self.empty
    }
}

/// Which rule set to apply to a point cloud.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "rule", rename_all = "snake_case")]
pub enum PointCloudRule {
    /// graspnetAPI's evaluation rule on the raw points ([`check_graspnet_eval`]).
    GraspNetEval(EvalParams),
    /// graspnet-baseline's model-free detector ([`ModelFreeDetector`]).
    ModelFree {
        /// Voxel size of the downsampling, metres (0.005 there).
        voxel_size: f64,
        /// Detection parameters.
        params: ModelFreeParams,
    },
}

impl PointCloudRule {
    /// The model-free rule with graspnet-baseline's defaults (voxel 0.005 m).
    pub fn model_free_default() -> Self {
        Self::ModelFree { voxel_size: 0.005, params: ModelFreeParams::default() }
    }
}

/// A point cloud prepared for one [`PointCloudRule`]: indexed (and, for the model-free rule,
/// downsampled) once, then checked against any number of grasp batches.
#[derive(Clone, Debug)]
pub struct PointCloudChecker {
    inner: CheckerKind,
}

#[derive(Clone, Debug)]
enum CheckerKind {
    Eval { index: PointCloudIndex, params: EvalParams },
    ModelFree { detector: ModelFreeDetector, params: ModelFreeParams },
}

impl PointCloudChecker {
    /// Prepares `points` for `rule`, with grid cells of [`DEFAULT_CELL_SIZE`].
    pub fn new(points: &[Vec3], rule: &PointCloudRule) -> Result<Self> {
        Self::with_cell_size(points, rule, DEFAULT_CELL_SIZE)
    }

    /// As [`new`](Self::new), with a chosen grid cell size.
    pub fn with_cell_size(points: &[Vec3], rule: &PointCloudRule, cell_size: f64) -> Result<Self> {
        let inner = match *rule {
            PointCloudRule::GraspNetEval(params) => {
                let index = match &params.crop {
                    Some(crop) => PointCloudIndex::within(points, cell_size, crop)?,
                    None => PointCloudIndex::new(points, cell_size)?,
                };
                CheckerKind::Eval { index, params }
            }
            PointCloudRule::ModelFree { voxel_size, params } => CheckerKind::ModelFree {
                detector: ModelFreeDetector::with_cell_size(points, voxel_size, cell_size)?,
                params,
            },
        };
        Ok(Self { inner })
    }

    /// One verdict per grasp, in order.
    pub fn check(&self, grasps: &[Grasp]) -> Result<Vec<PointCloudVerdict>> {
        match &self.inner {
            CheckerKind::Eval { index, params } => check_graspnet_eval(index, grasps, params),
            CheckerKind::ModelFree { detector, params } => detector.detect(grasps, params),
        }
    }
}

fn param_location(name: &str) -> Location {
    Location { row: None, field: Some(name.to_owned()) }
}

/// A parameter that must be a finite number.
pub(crate) fn validate_param(name: &str, v: f64) -> Result<()> {
    if v.is_finite() { Ok(()) } else { Err(Error::invalid(param_location(name), format!("{name} is {v}"))) }
}

/// A parameter that must be a finite, non-negative length.
pub(crate) fn validate_length(name: &str, v: f64) -> Result<()> {
    validate_param(name, v)?;
    if v < 0.0 {
        return Err(Error::invalid(param_location(name), format!("{name} is negative ({v} m)")));
    }
    Ok(())
}

pub(crate) fn validate_grasps(grasps: &[Grasp]) -> Result<()> {
    grasps.iter().enumerate().try_for_each(|(i, g)| g.validate(i))
}
