//! Grasp non-maximum suppression with GraspNet semantics.
//!
//! [`grasp_nms`] reproduces graspnetAPI's `GraspGroup.nms(translation_thresh=0.03,
//! rotation_thresh=30.0 / 180.0 * np.pi)`, which calls `nms_grasp` of the `grasp_nms` package
//! (C++ `grasp_nms` in `graspnms.cpp`). Its behaviour, as read from that source:
//!
//! 1. Grasps are ordered by score, highest first.
//! 2. Greedy sweep: the best remaining grasp is kept and every *later* grasp that is close to it
//!    is removed; then the next remaining grasp is taken, and so on. A removed grasp never
//!    removes anything, so grasp `j` is kept exactly when no already-*kept* grasp is close to it.
//! 3. Two grasps are **close** when **both** `t < translation_thresh` **and**
//!    `r < rotation_thresh` (strict comparisons), where
//!    - `t` is the Euclidean distance between the grasp centres (GraspNet's translation
//!      columns), and
//!    - `r` is the geodesic angle between the full rotations,
//!      `r = acos((trace(R₁ R₂ᵀ) − 1) / 2)` with the trace clamped to `[-1, 3]`, in `[0, π]`.
//!
//!    Width, depth, height and object id play no part. The angle uses the whole rotation, not
//!    only the approach or closing axis, and there is no allowance for the gripper's symmetry: a
//!    grasp turned by 180° about its approach axis is *not* close to the original (`r = π`).
//!    GraspNet's frame (x approach, y closing) and ours (z approach, y closing) differ by a
//!    constant rotation on the right, which cancels in `R₁ R₂ᵀ`, so the angle is the same in
//!    either frame; it is computed here from the unit quaternions as
//!    `2 · atan2(|vec(q₁⁻¹ q₂)|, |w(q₁⁻¹ q₂)|)`, in `f64`, which equals the trace formula and is
//!    better conditioned for small angles.
//!
//! Where this implementation has to choose, it does so deterministically:
//! - equal scores keep their input order (GraspNet uses an unstable `std::sort`, so its order
//!   for ties is unspecified);
//! - NaN scores sort after every other score;
//! - a threshold that is `≤ 0` or NaN suppresses nothing (no distance is strictly below it), so
//!   every grasp is kept, sorted by score — as in GraspNet.
//!
//! Kept indices are returned in processing order, i.e. by descending score, which is also the
//! order of GraspNet's output array. The work is `O(n log n + n·k)` in the worst case (`k` kept
//! grasps), and close to `O(n log n)` for spread-out candidates: kept grasps are bucketed on a
//! grid of cell size `translation_thresh`, so each candidate is only compared with kept grasps
//! in its own and the 26 neighbouring cells.

use std::cmp::Ordering;
use std::collections::HashMap;

use crate::grasp::Grasp;
use crate::math::Quat;

/// Thresholds for [`grasp_nms`]. The default is GraspNet's: 0.03 m and 30°.
///
/// ```
/// use gtpfa::nms::NmsConfig;
/// let c = NmsConfig::default();
/// assert_eq!(c.translation_thresh, 0.03);
/// assert!((c.rotation_thresh.to_degrees() - 30.0).abs() < 1e-4);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct NmsConfig {
    /// Grasps whose centres are closer than this (metres, strictly) may suppress each other.
    pub translation_thresh: f32,
    /// Grasps whose rotations differ by less than this (radians, strictly) may suppress each
    /// other.
    pub rotation_thresh: f32,
}

impl Default for NmsConfig {
    fn default() -> Self {
        Self { translation_thresh: 0.03, rotation_thresh: 30.0_f32.to_radians() }
    }
}

impl NmsConfig {
    /// [`grasp_nms`] with these thresholds: the kept indices, best score first.
    pub fn apply(&self, grasps: &[Grasp]) -> Vec<usize> {
        grasp_nms(grasps, self.translation_thresh, self.rotation_thresh)
    }

    /// The kept grasps themselves, best score first.
    ///
    /// ```
    /// use gtpfa::grasp::Grasp;
    /// use gtpfa::math::{Pose, Vec3};
    /// use gtpfa::nms::NmsConfig;
    /// let at = |x: f32, score: f32| Grasp {
    ///     score,
    ///     ..Grasp::new(Pose::from_translation(Vec3::new(x, 0.0, 0.0)), 0.05)
    /// };
    /// // 1 cm apart with the same rotation: only the better one survives.
    /// let kept = NmsConfig::default().select(&[at(0.0, 0.2), at(0.01, 0.9)]);
    /// assert_eq!(kept.len(), 1);
    /// assert_eq!(kept[0].score, 0.9);
    /// ```
    pub fn select(&self, grasps: &[Grasp]) -> Vec<Grasp> {
        self.apply(grasps).into_iter().map(|i| grasps[i]).collect()
    }
}

/// Geodesic angle between two rotations, radians in `[0, π]`: the angle of the rotation that
/// takes one to the other. Quaternion sign and scale do not matter.
///
/// ```
/// use gtpfa::math::Quat;
/// use gtpfa::nms::rotation_angle;
/// let a = Quat::from_rotation_z(0.3);
/// let b = Quat::from_rotation_z(-0.2);
/// assert!((rotation_angle(a, b) - 0.5).abs() < 1e-6);
/// assert!((rotation_angle(a, -a)).abs() < 1e-6); // same rotation
/// ```
pub fn rotation_angle(a: Quat, b: Quat) -> f32 {
    rotation_angle_f64(a, b) as f32
}

fn rotation_angle_f64(a: Quat, b: Quat) -> f64 {
    let (ax, ay, az, aw) = (f64::from(a.x), f64::from(a.y), f64::from(a.z), f64::from(a.w));
    let (bx, by, bz, bw) = (f64::from(b.x), f64::from(b.y), f64::from(b.z), f64::from(b.w));
    // conj(a) * b
    let w = aw * bw + ax * bx + ay * by + az * bz;
    let x = aw * bx - bw * ax - (ay * bz - az * by);
    let y = aw * by - bw * ay - (az * bx - ax * bz);
    let z = aw * bz - bw * az - (ax * by - ay * bx);
    2.0 * (x * x + y * y + z * z).sqrt().atan2(w.abs())
}

/// Non-maximum suppression with graspnetAPI's `GraspGroup.nms` semantics (see the
/// [module docs](self)): returns the indices of the kept grasps, highest score first.
///
/// `translation_thresh` is in metres and `rotation_thresh` in radians; GraspNet's defaults are
/// [`NmsConfig::default`] (0.03 m, 30°). A grasp is suppressed when an already kept, better
/// grasp is both strictly closer than `translation_thresh` and strictly less rotated than
/// `rotation_thresh`.
///
/// ```
/// use gtpfa::grasp::Grasp;
/// use gtpfa::math::{Pose, Quat, Vec3};
/// use gtpfa::nms::grasp_nms;
/// let g = |x: f32, yaw_deg: f32, score: f32| Grasp {
///     score,
///     ..Grasp::new(
///         Pose::from_parts(Vec3::new(x, 0.0, 0.0), Quat::from_rotation_z(yaw_deg.to_radians())),
///         0.05,
///     )
/// };
/// let grasps = [
///     g(0.00, 0.0, 0.5),  // 0
///     g(0.01, 10.0, 0.9), // 1: best; 1 cm and 10° from 0, so 0 is suppressed
///     g(0.01, 60.0, 0.7), // 2: same place as 1 but turned 50°: kept
///     g(0.10, 0.0, 0.1),  // 3: far away: kept
/// ];
/// assert_eq!(grasp_nms(&grasps, 0.03, 30f32.to_radians()), vec![1, 2, 3]);
/// ```
pub fn grasp_nms(grasps: &[Grasp], translation_thresh: f32, rotation_thresh: f32) -> Vec<usize> {
    let mut order: Vec<usize> = (0..grasps.len()).collect();
    // Stable: equal scores keep input order. NaN goes last.
    order.sort_by(|&a, &b| score_order(grasps[a].score, grasps[b].score));

    let t_max = f64::from(translation_thresh);
    let r_max = f64::from(rotation_thresh);
    // `!(x > 0)` also catches NaN: nothing can be strictly below such a threshold.
    if !(t_max > 0.0 && r_max > 0.0) {
        return order;
    }

    // Cells slightly larger than the threshold, so that two centres closer than the threshold
    // are always in the same or adjacent cells despite rounding in the division. An infinite
    // threshold puts everything in one cell.
    let cell = t_max * (1.0 + 1e-9);
    let cell_of = |g: &Grasp| -> [i64; 3] {
        let c = g.pose.translation;
        // `as` saturates and maps NaN to 0; a wrong cell for a non-finite centre is harmless
        // because such a centre is never within the threshold of anything.
        [c.x, c.y, c.z].map(|v| (f64::from(v) / cell).floor() as i64)
    };

    let mut kept = Vec::new();
    let mut grid: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
    for &i in &order {
        let gi = &grasps[i];
        let ci = cell_of(gi);
        let suppressed = neighbour_cells(ci)
            .any(|c| grid.get(&c).is_some_and(|members| members.iter().any(|&k| close(&grasps[k], gi, t_max, r_max))));
        if !suppressed {
            kept.push(i);
            grid.entry(ci).or_default().push(i);
        }
    }
    kept
}

/// Descending score, NaN last.
fn score_order(a: f32, b: f32) -> Ordering {
    match (a.is_nan(), b.is_nan()) {
        (false, false) => b.partial_cmp(&a).unwrap_or(Ordering::Equal),
        (false, true) => Ordering::Less,
        (true, false) => Ordering::Greater,
        (true, true) => Ordering::Equal,
    }
}

/// The 27 cells around `c` (fewer at the edges of the `i64` range, where neighbours coincide).
fn neighbour_cells(c: [i64; 3]) -> impl Iterator<Item = [i64; 3]> {
    let axis = |v: i64| {
        let lo = v.saturating_sub(1);
        let hi = v.saturating_add(1);
        lo..=hi
    };
    axis(c[0]).flat_map(move |x| axis(c[1]).flat_map(move |y| axis(c[2]).map(move |z| [x, y, z])))
}

/// GraspNet's closeness test: both distances strictly below their thresholds.
fn close(a: &Grasp, b: &Grasp, t_max: f64, r_max: f64) -> bool {
    let (p, q) = (a.pose.translation, b.pose.translation);
    // Differences of `f32` values are exact in `f64`.
    let (dx, dy, dz) =
        (f64::from(p.x) - f64::from(q.x), f64::from(p.y) - f64::from(q.y), f64::from(p.z) - f64::from(q.z));
    let t = (dx * dx + dy * dy + dz * dz).sqrt();
    t < t_max && rotation_angle_f64(a.pose.rotation, b.pose.rotation) < r_max
}
