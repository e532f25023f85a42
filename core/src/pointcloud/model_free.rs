//! graspnet-baseline's `ModelFreeCollisionDetector` (`utils/collision_detector.py`) and the
//! open3d voxel downsampling it starts with.

use parry3d::glamx::DVec3;
use serde::{Deserialize, Serialize};

use super::frame::{GraspFrame, LocalBox, dot};
use super::index::{DEFAULT_CELL_SIZE, PointCloudIndex};
use super::{PointCloudVerdict, RegionCounts, RegionIous, validate_grasps, validate_length, validate_param};
use crate::error::{Error, Location, Result};
use crate::grasp::Grasp;
use crate::math::Vec3;

/// Voxel downsampling as open3d's `PointCloud.voxel_down_sample(voxel_size)` does it.
///
/// The voxel grid's origin is the cloud's minimum corner minus half a voxel; a point `p` goes to
/// voxel `floor((p − origin) / voxel_size)` (per axis, in `f64`), and each occupied voxel yields
/// the mean of its points (summed in input order, divided by the count). open3d returns the
/// voxels in hash-map order; here they come in the order of their first point, so the *set* of
/// output points is open3d's and the order is deterministic.
///
/// Errors: non-positive or non-finite `voxel_size`, a NaN/infinite point (named by index), or a
/// voxel size so small that the grid index overflows `i32` (open3d refuses that too). An empty
/// cloud gives an empty result.
///
/// ```
/// use gtpfa::math::Vec3;
/// use gtpfa::pointcloud::voxel_downsample;
/// let pts = [Vec3::new(0.0, 0.0, 0.0), Vec3::new(0.002, 0.0, 0.0), Vec3::new(0.01, 0.0, 0.0)];
/// let down = voxel_downsample(&pts, 0.005).unwrap();
/// assert_eq!(down.len(), 2);
/// assert!((down[0].x - 0.001).abs() < 1e-9);
/// ```
pub fn voxel_downsample(points: &[Vec3], voxel_size: f64) -> Result<Vec<DVec3>> {
    if !(voxel_size.is_finite() && voxel_size > 0.0) {
        return Err(Error::invalid(
            Location { row: None, field: Some("voxel_size".into()) },
            format!("voxel size must be a positive length, got {voxel_size}"),
        ));
    }
    let mut wide = Vec::with_capacity(points.len());
    for (i, p) in points.iter().enumerate() {
        if !p.is_finite() {
            return Err(Error::invalid(
                Location::field(i, "point"),
                format!("point {p} has a NaN or infinite coordinate"),
            ));
        }
        wide.push(DVec3::new(f64::from(p.x), f64::from(p.y), f64::from(p.z)));
    }
    if wide.is_empty() {
        return Ok(Vec::new());
    }
    let (mut lo, mut hi) = (wide[0], wide[0]);
    for p in &wide {
        lo = lo.min(*p);
        hi = hi.max(*p);
    }
    let half = DVec3::splat(voxel_size) * 0.5;
    let (min_bound, max_bound) = (lo - half, hi + half);
    if voxel_size * f64::from(i32::MAX) < (max_bound - min_bound).max_element() {
        return Err(Error::invalid(
            Location { row: None, field: Some("voxel_size".into()) },
            format!("voxel size {voxel_size} m is too small for the cloud's extent of {} m", (hi - lo).max_element()),
        ));
    }
    let voxel_of = |p: DVec3| -> [i64; 3] {
        let r = (p - min_bound) / voxel_size;
        [r.x.floor() as i64, r.y.floor() as i64, r.z.floor() as i64]
    };
    let mut order: Vec<([i64; 3], u32)> = wide.iter().enumerate().map(|(i, p)| (voxel_of(*p), i as u32)).collect();
    // Sorting by (voxel, index) groups each voxel's points in input order.
    order.sort_unstable();
    let mut groups: Vec<(u32, DVec3)> = Vec::new();
    let mut start = 0;
    while start < order.len() {
        let key = order[start].0;
        let mut end = start;
        let mut sum = DVec3::ZERO;
        while end < order.len() && order[end].0 == key {
            sum += wide[order[end].1 as usize];
            end += 1;
        }
        groups.push((order[start].1, sum / (end - start) as f64));
        start = end;
    }
    groups.sort_unstable_by_key(|&(first, _)| first);
    Ok(groups.into_iter().map(|(_, p)| p).collect())
}

/// Parameters of graspnet-baseline's `ModelFreeCollisionDetector.detect`; the defaults are its
/// defaults and constants.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ModelFreeParams {
    /// Free space required behind the palm along the approach, metres (`approach_dist = 0.03`;
    /// raised to at least `finger_width`, as there).
    pub approach_dist: f64,
    /// Collision when (points in fingers, palm and approach space) / (their volume in voxels)
    /// exceeds this (`collision_thresh = 0.05`).
    pub collision_thresh: f64,
    /// Empty when (points between the fingers) / (that volume in voxels) is below this
    /// (`empty_thresh = 0.01`).
    pub empty_thresh: f64,
    /// Finger length along the approach, metres (the detector's `finger_length = 0.06`).
    pub finger_length: f64,
    /// Finger (and palm) thickness, metres (`finger_width = 0.01`).
    pub finger_width: f64,
}

impl Default for ModelFreeParams {
    fn default() -> Self {
        Self {
            approach_dist: 0.03,
            collision_thresh: 0.05,
            empty_thresh: 0.01,
            finger_length: 0.06,
            finger_width: 0.01,
        }
    }
}

impl ModelFreeParams {
    fn validate(&self) -> Result<()> {
        validate_param("approach_dist", self.approach_dist)?;
        validate_param("collision_thresh", self.collision_thresh)?;
        validate_param("empty_thresh", self.empty_thresh)?;
        validate_length("finger_length", self.finger_length)?;
        validate_length("finger_width", self.finger_width)
    }
}

/// graspnet-baseline's model-free collision detector: the scene is voxel-downsampled once
/// ([`voxel_downsample`]), then each grasp counts the downsampled points in its finger, palm and
/// approach regions and compares counts per voxel volume with thresholds.
///
/// ```
/// use gtpfa::grasp::Grasp;
/// use gtpfa::math::{Pose, Vec3};
/// use gtpfa::pointcloud::{ModelFreeDetector, ModelFreeParams};
/// // A 3 cm cube of points, 5 mm apart, centred between the fingers.
/// let mut pts = Vec::new();
/// for i in -3..=3 { for j in -3..=3 { for k in -3..=3 {
///     pts.push(Vec3::new(i as f32, j as f32, k as f32) * 0.005);
/// }}}
/// let detector = ModelFreeDetector::new(&pts, 0.005).unwrap();
/// let wide = Grasp { depth: 0.02, ..Grasp::new(Pose::IDENTITY, 0.08) };
/// let narrow = Grasp { depth: 0.02, ..Grasp::new(Pose::IDENTITY, 0.01) };
/// let v = detector.detect(&[wide, narrow], &ModelFreeParams::default()).unwrap();
/// assert!(!v[0].collision && !v[0].empty);
/// assert!(v[1].collision, "a 1 cm opening cuts through the cube");
/// ```
#[derive(Clone, Debug)]
pub struct ModelFreeDetector {
    voxel_size: f64,
    index: PointCloudIndex,
}

impl ModelFreeDetector {
    /// Downsamples `points` with `voxel_size` (graspnet-baseline's default is 0.005 m) and indexes
    /// the result with cells of [`DEFAULT_CELL_SIZE`].
    pub fn new(points: &[Vec3], voxel_size: f64) -> Result<Self> {
        Self::with_cell_size(points, voxel_size, DEFAULT_CELL_SIZE)
    }

    /// As [`new`](Self::new), with a chosen grid cell size for the index.
    pub fn with_cell_size(points: &[Vec3], voxel_size: f64, cell_size: f64) -> Result<Self> {
        let down = voxel_downsample(points, voxel_size)?;
        Ok(Self { voxel_size, index: PointCloudIndex::from_f64(down, cell_size)? })
    }

    /// The voxel size, metres.
    pub fn voxel_size(&self) -> f64 {
        self.voxel_size
    }

    /// The index over the downsampled points.
    pub fn index(&self) -> &PointCloudIndex {
        &self.index
    }

    /// Runs the detector on every grasp.
    ///
    /// With local coordinates `(x, y, z)` in the grasp frame ([`GraspFrame`]), the grasp's own
    /// `height` `h`, `depth` `d` and opening `w`, finger length `L`, finger width `f` and
    /// approach distance `a = max(approach_dist, f)`:
    ///
    /// - every region needs `−h/2 < x < h/2`;
    /// - **left**: `d − L < z < d` and `−(w/2 + f) < y < −w/2`; **right**: `w/2 < y < w/2 + f`;
    /// - **bottom**: `d − L − f < z ≤ d − L`, `−(w/2 + f) < y < w/2 + f`;
    /// - **shifting** (approach space): `d − L − f − a < z ≤ d − L − f`, same `y`;
    /// - **inner**: `d − L < z < d`, `−w/2 ≤ y ≤ w/2`;
    /// - volumes in voxels `v³`: fingers `h·L·f/v³` each, bottom `h·(w + 2f)·f/v³`, shifting
    ///   `h·(w + 2f)·a/v³`, inner `h·L·w/v³`;
    /// - `collision`: (left + right + bottom + shifting) / (2·finger + bottom + shifting + 1e−6)
    ///   `> collision_thresh`; `empty`: inner / inner volume `< empty_thresh` (a zero inner volume
    ///   gives ∞ or NaN there, so never empty, as in numpy); the ious divide each count by its
    ///   volume + 1e−6.
    ///
    /// Errors name the first invalid grasp or parameter. With the `parallel` feature the grasps
    /// are checked on rayon's threads (same verdicts, same order).
    pub fn detect(&self, grasps: &[Grasp], params: &ModelFreeParams) -> Result<Vec<PointCloudVerdict>> {
        params.validate()?;
        validate_grasps(grasps)?;
        Ok(crate::check::map_in_order(grasps, |_, g| self.detect_one(g, params)))
    }

    fn detect_one(&self, grasp: &Grasp, p: &ModelFreeParams) -> PointCloudVerdict {
        let frame = GraspFrame::from_grasp(grasp);
        let (h, d, w) = (f64::from(grasp.height), f64::from(grasp.depth), f64::from(grasp.width));
        let (fl, fw) = (p.finger_length, p.finger_width);
        let a = if fw > p.approach_dist { fw } else { p.approach_dist };
        let hh = h / 2.0;
        let half_w = w / 2.0;
        let outer = half_w + fw;
        let finger_lo = d - fl;
        let bottom_lo = d - fl - fw;
        let shift_lo = d - fl - fw - a;
        let query = LocalBox { lo: DVec3::new(-hh, -outer, shift_lo), hi: DVec3::new(hh, outer, d) };
        let mut c = RegionCounts::default();
        self.index.for_each_candidate(&frame, &query, |run| {
            let (mut left, mut right, mut inner, mut bottom, mut shifting) = (0u32, 0u32, 0u32, 0u32, 0u32);
            for &pt in run {
                // Same arithmetic as `GraspFrame::to_local`. Non-short-circuit `&` keeps it
                // branch-free.
                let off = pt - frame.centre;
                let (x, y, z) = (dot(off, frame.axes.x_axis), dot(off, frame.axes.y_axis), dot(off, frame.axes.z_axis));
                let keep = (x > -hh) & (x < hh);
                let fingers_z = (z > finger_lo) & (z < d);
                let bottom_z = (z <= finger_lo) & (z > bottom_lo);
                let shifting_z = (z <= bottom_lo) & (z > shift_lo);
                let span_y = (y > -outer) & (y < outer);
                let left_y = y < -half_w;
                let right_y = y > half_w;
                left += u32::from(keep & fingers_z & left_y & span_y);
                right += u32::from(keep & fingers_z & right_y & span_y);
                inner += u32::from(keep & fingers_z & !left_y & !right_y);
                bottom += u32::from(keep & bottom_z & span_y);
                shifting += u32::from(keep & shifting_z & span_y);
            }
            c.left += left;
            c.right += right;
            c.inner += inner;
            c.bottom += bottom;
            c.shifting += shifting;
        });
        let v3 = self.voxel_size.powf(3.0);
        let finger_volume = h * fl * fw / v3;
        let bottom_volume = h * (w + 2.0 * fw) * fw / v3;
        let shifting_volume = h * (w + 2.0 * fw) * a / v3;
        let volume = finger_volume * 2.0 + bottom_volume + shifting_volume;
        let inner_volume = h * fl * w / v3;
        let global = f64::from(c.left + c.right + c.bottom + c.shifting) / (volume + 1e-6);
        let ious = RegionIous {
            global,
            left: f64::from(c.left) / (finger_volume + 1e-6),
            right: f64::from(c.right) / (finger_volume + 1e-6),
            bottom: f64::from(c.bottom) / (bottom_volume + 1e-6),
            shifting: f64::from(c.shifting) / (shifting_volume + 1e-6),
        };
        PointCloudVerdict {
            collision: global > p.collision_thresh,
            empty: f64::from(c.inner) / inner_volume < p.empty_thresh,
            counts: c,
            ious: Some(ious),
        }
    }
}
