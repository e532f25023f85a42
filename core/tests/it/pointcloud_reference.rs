//! The indexed point-cloud rules against a brute-force reference written here: every point
//! against every grasp, with GraspNet's own frame (x approach, y closing, z height) and its masks
//! transcribed one by one. Random scenes and grasps; decisions *and* counts must be identical for
//! every grid cell size.

#![allow(clippy::unwrap_used)]

use std::collections::BTreeMap;

use gtpfa::grasp::Grasp;
use gtpfa::math::{Pose, Quat, Vec3};
use gtpfa::pointcloud::{
    CropBox, EvalParams, ModelFreeDetector, ModelFreeParams, PointCloudIndex, RegionCounts, check_graspnet_eval,
    voxel_downsample,
};
use parry3d::glamx::{DMat3, DQuat, DVec3};
use rand::{Rng, RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// GraspNet's rotation matrix (columns approach, closing, height) and translation, in f64,
/// built with glam (not the crate's own formula).
fn graspnet_frame(g: &Grasp) -> (DMat3, DVec3) {
    let q = g.pose.rotation;
    let q = DQuat::from_xyzw(f64::from(q.x), f64::from(q.y), f64::from(q.z), f64::from(q.w)).normalize();
    let m = DMat3::from_quat(q);
    let r = DMat3::from_cols(m.z_axis, m.y_axis, -m.x_axis);
    let t = g.pose.translation;
    (r, DVec3::new(f64::from(t.x), f64::from(t.y), f64::from(t.z)))
}

fn widen(p: Vec3) -> DVec3 {
    DVec3::new(f64::from(p.x), f64::from(p.y), f64::from(p.z))
}

/// graspnetAPI `collision_detection`, one grasp, dense over all points.
fn reference_eval(points: &[DVec3], g: &Grasp, p: &EvalParams) -> (bool, bool, RegionCounts) {
    let (r, t) = graspnet_frame(g);
    let rt = r.transpose();
    let (height, depth_base, finger_width) = (p.height, p.depth_base, p.finger_width);
    let (w, depth) = (f64::from(g.width), f64::from(g.depth));
    let mut c = RegionCounts::default();
    for &pt in points {
        if let Some(crop) = &p.crop {
            let inside = (0..3).all(|i| pt[i] > crop.min[i] && pt[i] < crop.max[i]);
            if !inside {
                continue;
            }
        }
        let target = rt * (pt - t);
        let mask1 = target.z > -height / 2.0 && target.z < height / 2.0;
        let mask2 = target.x > -depth_base && target.x < depth;
        let mask3 = target.y > -(w / 2.0 + finger_width);
        let mask4 = target.y < -w / 2.0;
        let mask5 = target.y < w / 2.0 + finger_width;
        let mask6 = target.y > w / 2.0;
        let mask7 = target.x > -(depth_base + finger_width) && target.x < -depth_base;
        c.left += u32::from(mask1 && mask2 && mask3 && mask4);
        c.right += u32::from(mask1 && mask2 && mask5 && mask6);
        c.bottom += u32::from(mask1 && mask3 && mask5 && mask7);
        c.inner += u32::from(mask1 && mask2 && !mask4 && !mask6);
    }
    (c.left + c.right + c.bottom > 0, c.inner < p.empty_thresh, c)
}

/// graspnet-baseline `ModelFreeCollisionDetector.detect`, one grasp, dense over all points.
fn reference_model_free(points: &[DVec3], voxel: f64, g: &Grasp, p: &ModelFreeParams) -> (bool, bool, RegionCounts) {
    let (r, t) = graspnet_frame(g);
    let rt = r.transpose();
    let (fl, fw) = (p.finger_length, p.finger_width);
    let approach = p.approach_dist.max(fw);
    let (h, d, w) = (f64::from(g.height), f64::from(g.depth), f64::from(g.width));
    let mut c = RegionCounts::default();
    for &pt in points {
        let target = rt * (pt - t);
        let mask1 = target.z > -h / 2.0 && target.z < h / 2.0;
        let mask2 = target.x > d - fl && target.x < d;
        let mask3 = target.y > -(w / 2.0 + fw);
        let mask4 = target.y < -w / 2.0;
        let mask5 = target.y < w / 2.0 + fw;
        let mask6 = target.y > w / 2.0;
        let mask7 = target.x <= d - fl && target.x > d - fl - fw;
        let mask8 = target.x <= d - fl - fw && target.x > d - fl - fw - approach;
        c.left += u32::from(mask1 && mask2 && mask3 && mask4);
        c.right += u32::from(mask1 && mask2 && mask5 && mask6);
        c.bottom += u32::from(mask1 && mask3 && mask5 && mask7);
        c.shifting += u32::from(mask1 && mask3 && mask5 && mask8);
        c.inner += u32::from(mask1 && mask2 && !mask4 && !mask6);
    }
    let v3 = voxel.powf(3.0);
    let lr = h * fl * fw / v3;
    let bottom = h * (w + 2.0 * fw) * fw / v3;
    let shifting = h * (w + 2.0 * fw) * approach / v3;
    let volume = lr * 2.0 + bottom + shifting;
    let global = f64::from(c.left + c.right + c.bottom + c.shifting) / (volume + 1e-6);
    let inner_volume = h * fl * w / v3;
    (global > p.collision_thresh, f64::from(c.inner) / inner_volume < p.empty_thresh, c)
}

fn random_unit_quat(rng: &mut impl Rng) -> Quat {
    loop {
        let v =
            [rng.random::<f32>(), rng.random::<f32>(), rng.random::<f32>(), rng.random::<f32>()].map(|x| x * 2.0 - 1.0);
        let n = v.iter().map(|x| x * x).sum::<f32>().sqrt();
        if n > 0.1 && n <= 1.0 {
            return Quat::from_xyzw(v[0] / n, v[1] / n, v[2] / n, v[3] / n);
        }
    }
}

/// A scene: a box surface, a slab "table" and uniform clutter (a fraction `clutter` of a third
/// of the points), about 0.2 m across.
fn random_scene(rng: &mut impl Rng, n: usize, clutter: f32) -> Vec<Vec3> {
    (0..n)
        .filter_map(|i| {
            let u = Vec3::new(rng.random::<f32>(), rng.random::<f32>(), rng.random::<f32>());
            match i % 3 {
                0 => {
                    // surface of a 6 × 4 × 8 cm box: pin one coordinate to a face
                    let mut p = (u - Vec3::splat(0.5)) * Vec3::new(0.06, 0.04, 0.08);
                    let axis = i % 9 / 3;
                    let half = [0.03, 0.02, 0.04][axis];
                    p[axis] = if rng.random::<bool>() { half } else { -half };
                    p
                }
                1 => Vec3::new(u.x * 0.2 - 0.1, u.y * 0.2 - 0.1, -0.04 - u.z * 0.002),
                _ if rng.random::<f32>() < clutter => (u - Vec3::splat(0.5)) * 0.12,
                _ => return None,
            }
            .into()
        })
        .collect()
}

/// Grasps near the scene points, random orientation and size; some axis-aligned.
fn random_grasps(rng: &mut impl Rng, points: &[Vec3], n: usize) -> Vec<Grasp> {
    (0..n)
        .map(|i| {
            let anchor = points[rng.random_range(0..points.len())];
            let offset = Vec3::new(rng.random::<f32>(), rng.random::<f32>(), rng.random::<f32>()) - Vec3::splat(0.5);
            let (centre, rotation) = match i % 7 {
                0 => (anchor + offset * 0.03, Quat::IDENTITY),
                1 => (anchor + offset * 0.03, Quat::from_rotation_x(std::f32::consts::FRAC_PI_2)),
                // Top-down across the box's 4 cm side, the tips below its top face: mostly clean
                // grasps, some near the thresholds.
                2 | 3 => {
                    let tilt = Quat::from_rotation_x(offset.x * 0.3) * Quat::from_rotation_z(offset.y * 0.5);
                    let centre = Vec3::new(offset.z * 0.05, offset.x * 0.01, 0.03 + offset.y * 0.01);
                    (centre, tilt * Quat::from_rotation_y(std::f32::consts::PI))
                }
                _ => (anchor + offset * 0.03, random_unit_quat(rng)),
            };
            let width =
                if matches!(i % 7, 2 | 3) { 0.045 + rng.random::<f32>() * 0.03 } else { rng.random::<f32>() * 0.1 };
            Grasp {
                pose: Pose::from_parts(centre, rotation),
                width,
                depth: rng.random::<f32>() * 0.05 - 0.005,
                height: 0.005 + rng.random::<f32>() * 0.03,
                score: 0.0,
                object_id: -1,
            }
        })
        .collect()
}

#[test]
fn eval_rule_matches_dense_reference() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let points = random_scene(&mut rng, 6000, 0.05);
    let grasps = random_grasps(&mut rng, &points, 400);
    let wide: Vec<DVec3> = points.iter().map(|p| widen(*p)).collect();
    let model: Vec<Vec3> = points.iter().step_by(3).copied().collect();
    let crop = CropBox::around(&model, 0.05).expect("model");
    let wider = CropBox::around(&model, 0.08).expect("model");
    let param_sets = [
        EvalParams::default(),
        EvalParams { crop: Some(crop), ..EvalParams::default() },
        EvalParams { height: 0.03, depth_base: 0.01, finger_width: 0.015, empty_thresh: 40, crop: Some(crop) },
    ];
    let mut tallies = [0usize; 3];
    for params in &param_sets {
        let expected: Vec<_> = grasps.iter().map(|g| reference_eval(&wide, g, params)).collect();
        for (i, e) in expected.iter().enumerate() {
            tallies[0] += usize::from(e.0);
            tallies[1] += usize::from(e.1);
            tallies[2] += usize::from(!e.0 && !e.1);
            assert!(e.2.inner < 1_000_000, "grasp {i}");
        }
        for cell in [0.003, 0.01, 0.04, 1.0] {
            // The whole cloud; the cloud cropped to the rule's own box (no per-point crop test
            // then); and to a larger box (the rule's box still tested per point).
            let mut indexes = vec![("whole", PointCloudIndex::new(&points, cell).expect("valid points"))];
            if let Some(crop) = &params.crop {
                indexes.push(("cropped", PointCloudIndex::within(&points, cell, crop).expect("valid points")));
            }
            indexes.push(("larger crop", PointCloudIndex::within(&points, cell, &wider).expect("valid points")));
            for (what, index) in &indexes {
                let got = check_graspnet_eval(index, &grasps, params).expect("valid grasps");
                for (i, (g, e)) in got.iter().zip(&expected).enumerate() {
                    assert_eq!(
                        (g.collision, g.empty, g.counts),
                        (e.0, e.1, e.2),
                        "grasp {i} with cell {cell}, the {what} index and {params:?} differs from the dense reference"
                    );
                }
            }
        }
    }
    // The random cases must exercise every outcome, or the comparison proves little.
    assert!(tallies.iter().all(|&t| t > 20), "outcome tallies (collision, empty, pass): {tallies:?}");
}

#[test]
fn model_free_rule_matches_dense_reference() {
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let points = random_scene(&mut rng, 20000, 0.3);
    let grasps = random_grasps(&mut rng, &points, 400);
    for voxel in [0.005, 0.003] {
        let down = voxel_downsample(&points, voxel).expect("valid points");
        let param_sets = [
            ModelFreeParams::default(),
            ModelFreeParams {
                collision_thresh: 0.01,
                empty_thresh: 0.05,
                approach_dist: 0.0,
                ..ModelFreeParams::default()
            },
            ModelFreeParams { finger_length: 0.04, finger_width: 0.02, ..ModelFreeParams::default() },
        ];
        let mut tallies = [0usize; 3];
        for params in &param_sets {
            let expected: Vec<_> = grasps.iter().map(|g| reference_model_free(&down, voxel, g, params)).collect();
            for e in &expected {
                tallies[0] += usize::from(e.0);
                tallies[1] += usize::from(e.1);
                tallies[2] += usize::from(!e.0 && !e.1);
            }
            for cell in [0.004, 0.01, 0.05] {
                let det = ModelFreeDetector::with_cell_size(&points, voxel, cell).expect("valid points");
                let got = det.detect(&grasps, params).expect("valid grasps");
                for (i, (g, e)) in got.iter().zip(&expected).enumerate() {
                    assert_eq!(
                        (g.collision, g.empty, g.counts),
                        (e.0, e.1, e.2),
                        "grasp {i}, voxel {voxel}, cell {cell}, {params:?}: differs from the dense reference"
                    );
                }
            }
        }
        assert!(tallies.iter().all(|&t| t > 20), "outcome tallies (collision, empty, pass): {tallies:?}");
    }
}

/// open3d's voxel_down_sample, written as plainly as possible: a BTreeMap from voxel to sums.
fn reference_downsample(points: &[Vec3], voxel: f64) -> Vec<DVec3> {
    let wide: Vec<DVec3> = points.iter().map(|p| widen(*p)).collect();
    let lo = wide.iter().fold(DVec3::splat(f64::INFINITY), |a, p| a.min(*p));
    let min_bound = lo - DVec3::splat(voxel) * 0.5;
    let mut acc: BTreeMap<[i64; 3], (DVec3, usize)> = BTreeMap::new();
    for p in &wide {
        let r = (*p - min_bound) / voxel;
        let key = [r.x.floor() as i64, r.y.floor() as i64, r.z.floor() as i64];
        let e = acc.entry(key).or_insert((DVec3::ZERO, 0));
        e.0 += *p;
        e.1 += 1;
    }
    acc.values().map(|(s, n)| *s / *n as f64).collect()
}

fn sorted(mut v: Vec<DVec3>) -> Vec<[f64; 3]> {
    let mut out: Vec<[f64; 3]> = v.drain(..).map(|p| p.to_array()).collect();
    out.sort_by(|a, b| a.partial_cmp(b).expect("finite"));
    out
}

#[test]
fn voxel_downsample_matches_reference() {
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    let points = random_scene(&mut rng, 30000, 1.0);
    for voxel in [0.002, 0.005, 0.013] {
        let ours = voxel_downsample(&points, voxel).expect("valid");
        let reference = reference_downsample(&points, voxel);
        assert!(ours.len() < points.len());
        assert_eq!(sorted(ours.clone()), sorted(reference), "voxel {voxel}: downsampled sets differ");
        // Deterministic order: by first point of each voxel.
        assert_eq!(ours, voxel_downsample(&points, voxel).expect("valid"));
    }
    assert!(voxel_downsample(&[], 0.005).expect("empty is fine").is_empty());
}

#[test]
fn far_outliers_take_the_sparse_grid_path() {
    // Outliers 40 m away make the (x, y) column table too large to keep, so columns are found by
    // binary search over all keys; the answers must not change.
    let mut rng = ChaCha8Rng::seed_from_u64(14);
    let mut points = random_scene(&mut rng, 5000, 0.2);
    let n_scene = points.len();
    // 80 m / 4 mm = 20000 cells per axis: 4e8 columns, far above the table's limit.
    points.extend([Vec3::new(40.0, -40.0, 3.0), Vec3::new(-40.0, 40.0, -3.0), Vec3::new(0.05, 0.0, 0.0)]);
    let grasps = random_grasps(&mut rng, &points[..n_scene], 300);
    let wide: Vec<DVec3> = points.iter().map(|p| widen(*p)).collect();
    let params = EvalParams::default();
    let index = PointCloudIndex::new(&points, 0.004).expect("valid points");
    let got = check_graspnet_eval(&index, &grasps, &params).expect("valid grasps");
    for (i, (g, grasp)) in got.iter().zip(&grasps).enumerate() {
        let e = reference_eval(&wide, grasp, &params);
        assert_eq!((g.collision, g.empty, g.counts), (e.0, e.1, e.2), "grasp {i} differs from the dense reference");
    }
    let det = ModelFreeDetector::with_cell_size(&points, 0.005, 0.004).expect("valid points");
    let down = voxel_downsample(&points, 0.005).expect("valid points");
    let p = ModelFreeParams::default();
    for (i, (g, grasp)) in det.detect(&grasps, &p).expect("valid").iter().zip(&grasps).enumerate() {
        let e = reference_model_free(&down, 0.005, grasp, &p);
        assert_eq!((g.collision, g.empty, g.counts), (e.0, e.1, e.2), "grasp {i} differs from the dense reference");
    }
}
