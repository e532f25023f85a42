//! Point-cloud checks of a candidate batch as the CLI and the inspector report them: reason
//! codes, one row per candidate, counts per reason.
//!
//! [`crate::pointcloud`] gives one [`PointCloudVerdict`] per grasp; this module turns the
//! verdicts into [`CloudRow`]s with [`PointCloudReason`] codes (in the style of
//! [`crate::check::Reason`]: a failed candidate carries every reason that applies) and a
//! [`CloudSummary`], and builds crop boxes from the candidates ([`crop_around_centres`]).
//!
//! ```
//! use gtpfa::cloud_check::{CloudSummary, PointCloudReason, rows};
//! use gtpfa::grasp::Grasp;
//! use gtpfa::math::{Pose, Vec3};
//! use gtpfa::pointcloud::{EvalParams, PointCloudChecker, PointCloudRule};
//! let points = vec![Vec3::new(0.0, -0.025, 0.0)]; // inside the left finger of a 4 cm grasp
//! let checker = PointCloudChecker::new(&points, &PointCloudRule::GraspNetEval(EvalParams::default())).unwrap();
//! let r = rows(&checker.check(&[Grasp::new(Pose::IDENTITY, 0.04)]).unwrap());
//! assert_eq!(r[0].reasons, vec![PointCloudReason::CollisionPoints, PointCloudReason::Empty]);
//! assert_eq!(CloudSummary::of(&r).passed, 0);
//! ```

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::grasp::Grasp;
use crate::math::Vec3;
use crate::pointcloud::{CropBox, PointCloudVerdict, RegionCounts, RegionIous};

/// Why a candidate failed a point-cloud rule.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PointCloudReason {
    /// Points in a finger or the palm box (evaluation rule), or too many per volume in the
    /// fingers, palm and approach space (model-free rule).
    CollisionPoints,
    /// Too few points between the fingers.
    Empty,
}

impl PointCloudReason {
    /// All codes, in report order.
    pub const ALL: [Self; 2] = [Self::CollisionPoints, Self::Empty];

    /// The snake-case code used in files.
    pub fn code(self) -> &'static str {
        match self {
            Self::CollisionPoints => "collision_points",
            Self::Empty => "empty",
        }
    }

    /// A sentence for people.
    pub fn describe(self) -> &'static str {
        match self {
            Self::CollisionPoints => "scene points inside the fingers or palm (or behind it)",
            Self::Empty => "too few points between the fingers",
        }
    }
}

impl std::fmt::Display for PointCloudReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.code())
    }
}

/// The result for one candidate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CloudRow {
    /// The candidate's index in the input.
    pub index: usize,
    /// No reason applies.
    pub pass: bool,
    /// Every reason that applies, in [`PointCloudReason::ALL`] order.
    pub reasons: Vec<PointCloudReason>,
    /// Points per region.
    pub counts: RegionCounts,
    /// Counts per volume (model-free rule only).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub ious: Option<RegionIous>,
}

/// One row per verdict, in order.
pub fn rows(verdicts: &[PointCloudVerdict]) -> Vec<CloudRow> {
    verdicts
        .iter()
        .enumerate()
        .map(|(index, v)| {
            let mut reasons = Vec::new();
            if v.collision {
                reasons.push(PointCloudReason::CollisionPoints);
            }
            if v.empty {
                reasons.push(PointCloudReason::Empty);
            }
            CloudRow { index, pass: reasons.is_empty(), reasons, counts: v.counts, ious: v.ious }
        })
        .collect()
}

/// Counts over a batch.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CloudSummary {
    /// Candidates checked.
    pub total: usize,
    /// Candidates that pass.
    pub passed: usize,
    /// `passed / total` (0 for no candidates).
    pub pass_rate: f64,
    /// Failed candidates per reason (a candidate can have several).
    pub reason_counts: BTreeMap<PointCloudReason, usize>,
    /// Candidates without a single point in any of their regions.
    pub no_points_near: usize,
}

impl CloudSummary {
    /// The summary of `rows`.
    pub fn of(rows: &[CloudRow]) -> Self {
        let mut s = Self { total: rows.len(), ..Self::default() };
        for r in rows {
            s.passed += usize::from(r.pass);
            for reason in &r.reasons {
                *s.reason_counts.entry(*reason).or_default() += 1;
            }
            let c = r.counts;
            s.no_points_near += usize::from(c.left + c.right + c.bottom + c.shifting + c.inner == 0);
        }
        s.pass_rate = if s.total == 0 { 0.0 } else { s.passed as f64 / s.total as f64 };
        s
    }

    /// Whether there are candidates and none has a point in any region: the points and the
    /// candidates are most likely in different frames or units.
    pub fn nothing_near_any(&self) -> bool {
        self.total > 0 && self.no_points_near == self.total
    }
}

/// The bounding box of the candidates' centres grown by `margin` (open faces), the crop box
/// graspnetAPI would use if the object were the candidates' centres. Errors for no candidates.
///
/// ```
/// use gtpfa::grasp::Grasp;
/// use gtpfa::math::{Pose, Vec3};
/// let g = [Grasp::new(Pose::from_translation(Vec3::new(0.0, 0.0, 0.1)), 0.05)];
/// let crop = gtpfa::cloud_check::crop_around_centres(&g, 0.05).unwrap();
/// assert!(crop.contains([0.04, 0.0, 0.14].into()) && !crop.contains([0.06, 0.0, 0.1].into()));
/// ```
pub fn crop_around_centres(grasps: &[Grasp], margin: f64) -> Result<CropBox> {
    let centres: Vec<Vec3> = grasps.iter().map(Grasp::centre).collect();
    CropBox::around(&centres, margin)
}

/// The points strictly inside `crop`, for rules that have no crop box of their own.
pub fn points_inside(points: &[Vec3], crop: &CropBox) -> Vec<Vec3> {
    points.iter().copied().filter(|p| crop.contains([f64::from(p.x), f64::from(p.y), f64::from(p.z)].into())).collect()
}
