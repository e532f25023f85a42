//! graspnetAPI's evaluation rule (`graspnetAPI/utils/eval_utils.py`, `collision_detection`).

use parry3d::glamx::DVec3;
use serde::{Deserialize, Serialize};

use super::frame::{GraspFrame, LocalBox, dot};
use super::index::PointCloudIndex;
use super::{PointCloudVerdict, RegionCounts, validate_grasps, validate_length, validate_param};
use crate::error::{Error, Location, Result};
use crate::grasp::Grasp;
use crate::math::Vec3;

/// An axis-aligned crop box with **open** faces: a point is kept when `min < p < max` on every
/// axis, as graspnetAPI crops the scene to the object's bounding box grown by `outlier`.
///
/// ```
/// use gtpfa::math::Vec3;
/// use gtpfa::pointcloud::CropBox;
/// let crop = CropBox::around(&[Vec3::ZERO, Vec3::ONE], 0.05).unwrap();
/// assert!(crop.contains([-0.04, 0.5, 1.04].into()));
/// assert!(!crop.contains([-0.05, 0.5, 0.5].into()), "the faces are open");
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CropBox {
    /// Lower corner (excluded).
    pub min: DVec3,
    /// Upper corner (excluded).
    pub max: DVec3,
}

impl CropBox {
    /// The bounding box of `model` grown by `outlier` on every side, computed in `f64` as
    /// `min − outlier` and `max + outlier` (graspnetAPI's `xmin-outlier`, `xmax+outlier`).
    ///
    /// Errors on an empty model, a NaN/infinite model point (naming it) or a non-finite `outlier`.
    pub fn around(model: &[Vec3], outlier: f64) -> Result<Self> {
        validate_param("outlier", outlier)?;
        if model.is_empty() {
            return Err(Error::invalid(
                Location { row: None, field: Some("model".into()) },
                "cannot crop around an empty model",
            ));
        }
        let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
        for (i, p) in model.iter().enumerate() {
            if !p.is_finite() {
                return Err(Error::invalid(
                    Location::field(i, "model point"),
                    format!("model point {p} has a NaN or infinite coordinate"),
                ));
            }
            let p = DVec3::new(f64::from(p.x), f64::from(p.y), f64::from(p.z));
            lo = lo.min(p);
            hi = hi.max(p);
        }
        Ok(Self { min: lo - DVec3::splat(outlier), max: hi + DVec3::splat(outlier) })
    }

    /// Whether `p` is strictly inside.
    #[inline]
    pub fn contains(&self, p: DVec3) -> bool {
        self.contains_branchless(p)
    }

    #[inline]
    fn contains_branchless(&self, p: DVec3) -> bool {
        (p.x > self.min.x)
            & (p.x < self.max.x)
            & (p.y > self.min.y)
            & (p.y < self.max.y)
            & (p.z > self.min.z)
            & (p.z < self.max.z)
    }
}

/// Parameters of graspnetAPI's evaluation rule; the defaults are its constants.
///
/// The gripper there has a fixed finger height (`height`, *not* the grasp's own height), a palm
/// ("bottom") box of thickness `finger_width` behind `depth_base`, and fingers of width
/// `finger_width` outside the opening.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct EvalParams {
    /// Finger height along the binormal, metres (graspnetAPI: `height = 0.02`).
    pub height: f64,
    /// How far behind the grasp centre the fingers start, metres (`depth_base = 0.02`).
    pub depth_base: f64,
    /// Finger (and palm) thickness, metres (`finger_width = 0.01`).
    pub finger_width: f64,
    /// A grasp with fewer points than this between the fingers is empty (`empty_thresh = 10`).
    pub empty_thresh: u32,
    /// Only points strictly inside this box count; `None` keeps every point.
    pub crop: Option<CropBox>,
}

impl Default for EvalParams {
    fn default() -> Self {
        Self { height: 0.02, depth_base: 0.02, finger_width: 0.01, empty_thresh: 10, crop: None }
    }
}

impl EvalParams {
    fn validate(&self) -> Result<()> {
        validate_length("height", self.height)?;
        validate_length("depth_base", self.depth_base)?;
        validate_length("finger_width", self.finger_width)?;
        if let Some(c) = &self.crop
            && !(c.min.is_finite() && c.max.is_finite())
        {
            return Err(Error::invalid(
                Location { row: None, field: Some("crop".into()) },
                "crop box has a NaN or infinite corner",
            ));
        }
        Ok(())
    }
}

/// graspnetAPI's evaluation rule on every grasp, with the points of `index`.
///
/// With local coordinates `(x, y, z)` in the grasp frame ([`GraspFrame`]; GraspNet's are
/// `(z, y, −x)`), half opening `w/2`, finger width `f`, `depth_base` `b`, the grasp's `depth` `d`
/// and the fixed finger height `h`, and only points inside the crop box:
///
/// - every region needs `−h/2 < x < h/2`;
/// - **left finger**: `−b < z < d` and `−(w/2 + f) < y < −w/2`; **right**: `w/2 < y < w/2 + f`;
/// - **bottom** (palm): `−(b + f) < z < −b` and `−(w/2 + f) < y < w/2 + f`;
/// - **inner**: `−b < z < d` and `−w/2 ≤ y ≤ w/2` (closed in `y`);
/// - `collision` = some point in left, right or bottom; `empty` = inner count `< empty_thresh`.
///
/// graspnetAPI's returned `collision_mask` is `collision || empty`
/// ([`PointCloudVerdict::rejected`]); its `empty_mask` is `empty`. Errors name the first invalid
/// grasp (NaN pose, non-unit rotation, negative width, …) or parameter. With the `parallel`
/// feature the grasps are checked on rayon's threads (same verdicts, same order).
///
/// ```
/// use gtpfa::grasp::Grasp;
/// use gtpfa::math::{Pose, Vec3};
/// use gtpfa::pointcloud::{EvalParams, PointCloudIndex, check_graspnet_eval};
/// // 27 points between the fingers of a 4 cm grasp at the origin.
/// let mut pts = Vec::new();
/// for i in -1..=1 { for j in -1..=1 { for k in -1..=1 {
///     pts.push(Vec3::new(i as f32 * 0.005, j as f32 * 0.01, k as f32 * 0.005));
/// }}}
/// let index = PointCloudIndex::new(&pts, 0.01).unwrap();
/// let grasp = Grasp::new(Pose::IDENTITY, 0.04);
/// let v = &check_graspnet_eval(&index, &[grasp], &EvalParams::default()).unwrap()[0];
/// assert!(!v.collision && !v.empty && v.counts.inner == 27);
/// // Close the jaws to 1 cm: the outer points are now inside the fingers.
/// let narrow = Grasp::new(Pose::IDENTITY, 0.01);
/// let v = &check_graspnet_eval(&index, &[narrow], &EvalParams::default()).unwrap()[0];
/// assert!(v.collision && v.counts.left == 9 && v.counts.right == 9);
/// ```
pub fn check_graspnet_eval(
    index: &PointCloudIndex,
    grasps: &[Grasp],
    params: &EvalParams,
) -> Result<Vec<PointCloudVerdict>> {
    params.validate()?;
    validate_grasps(grasps)?;
    // An index cropped to this very box holds no point outside it: no point needs the test.
    let crop = !(params.crop.is_none() || index.cropped_to() == params.crop.as_ref());
    Ok(crate::check::map_in_order(grasps, |_, g| {
        if crop { eval_one_wide::<true>(index, g, params) } else { eval_one_wide::<false>(index, g, params) }
    }))
}

/// [`eval_one`] compiled for AVX2 (four doubles per instruction) where the CPU has it, and
/// plain [`eval_one`] elsewhere. The same IEEE operations in the same order either way (Rust
/// never fuses a multiply and an add on its own), so the verdicts are identical bit for bit.
#[inline]
fn eval_one_wide<const CROP: bool>(index: &PointCloudIndex, grasp: &Grasp, p: &EvalParams) -> PointCloudVerdict {
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx2")]
        fn avx2<const CROP: bool>(index: &PointCloudIndex, grasp: &Grasp, p: &EvalParams) -> PointCloudVerdict {
            eval_one::<CROP>(index, grasp, p)
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (`is_x86_feature_detected!`), the only requirement of
            // calling a function compiled with `target_feature(enable = "avx2")`.
            #[allow(unsafe_code)]
            return unsafe { avx2::<CROP>(index, grasp, p) };
        }
    }
    eval_one::<CROP>(index, grasp, p)
}

/// One grasp; `CROP`: test each point against `p.crop`.
#[inline(always)]
fn eval_one<const CROP: bool>(index: &PointCloudIndex, grasp: &Grasp, p: &EvalParams) -> PointCloudVerdict {
    let frame = GraspFrame::from_grasp(grasp);
    let half_w = f64::from(grasp.width) / 2.0;
    let depth = f64::from(grasp.depth);
    let (hh, b, f) = (p.height / 2.0, p.depth_base, p.finger_width);
    let outer = half_w + f;
    let bottom_lo = -(b + f);
    let neg_b = -b;
    let neg_hw = -half_w;
    let query = LocalBox { lo: DVec3::new(-hh, -outer, bottom_lo), hi: DVec3::new(hh, outer, depth.max(neg_b)) };
    let crop = p.crop.unwrap_or(CropBox { min: DVec3::NEG_INFINITY, max: DVec3::INFINITY });
    let mut counts = RegionCounts::default();
    index.for_each_candidate(
        &frame,
        &query,
        #[inline(always)]
        |run| {
            let (mut left, mut right, mut inner, mut bottom) = (0u32, 0u32, 0u32, 0u32);
            for &pt in run {
                // Same arithmetic as `GraspFrame::to_local`. Non-short-circuit `&` keeps it branch-free.
                let off = pt - frame.centre;
                let (x, y, z) = (dot(off, frame.axes.x_axis), dot(off, frame.axes.y_axis), dot(off, frame.axes.z_axis));
                let keep = (!CROP || crop.contains_branchless(pt)) & (x > -hh) & (x < hh);
                let fingers_z = (z > neg_b) & (z < depth);
                let bottom_z = (z > bottom_lo) & (z < neg_b);
                let span_y = (y > -outer) & (y < outer);
                let left_y = y < neg_hw;
                let right_y = y > half_w;
                left += u32::from(keep & fingers_z & left_y & span_y);
                right += u32::from(keep & fingers_z & right_y & span_y);
                inner += u32::from(keep & fingers_z & !left_y & !right_y);
                bottom += u32::from(keep & bottom_z & span_y);
            }
            counts.left += left;
            counts.right += right;
            counts.inner += inner;
            counts.bottom += bottom;
        },
    );
    PointCloudVerdict {
        collision: counts.left + counts.right + counts.bottom > 0,
        empty: counts.inner < p.empty_thresh,
        counts,
        ious: None,
    }
}

#[cfg(test)]
mod tests {
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::math::{Pose, Quat};

    /// The AVX2 build of the loop and the plain one give the same verdicts and counts (on a CPU
    /// without AVX2 both are the plain one).
    #[test]
    fn wide_and_plain_loops_agree() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let points: Vec<Vec3> = (0..20_000)
            .map(|_| Vec3::new(rng.random::<f32>() - 0.5, rng.random::<f32>() - 0.5, rng.random::<f32>() - 0.5) * 0.4)
            .collect();
        let crop = CropBox::around(&points[..500], 0.02).expect("points");
        let index = PointCloudIndex::new(&points, 0.015).expect("points");
        let (mut collisions, mut empties) = (0, 0);
        for i in 0..500 {
            let q = Quat::from_xyzw(rng.random(), rng.random(), rng.random(), rng.random::<f32>() + 0.1).normalize();
            let c = points[i * 7] + Vec3::splat(0.01);
            let g = Grasp::new(Pose::from_parts(c, q), 0.01 + rng.random::<f32>() * 0.09);
            for p in [EvalParams::default(), EvalParams { crop: Some(crop), ..EvalParams::default() }] {
                let (plain, wide) = if p.crop.is_some() {
                    (eval_one::<true>(&index, &g, &p), eval_one_wide::<true>(&index, &g, &p))
                } else {
                    (eval_one::<false>(&index, &g, &p), eval_one_wide::<false>(&index, &g, &p))
                };
                assert_eq!(wide, plain, "grasp {i}");
                collisions += usize::from(plain.collision);
                empties += usize::from(plain.empty);
            }
        }
        assert!(collisions > 50 && empties > 50, "{collisions} collisions, {empties} empty");
    }
}
