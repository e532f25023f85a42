//! Hand-built cases for the point-cloud rules, with answers that can be read off the geometry.
//!
//! Boundary cases use dyadic lengths (exact in `f32` and `f64`) and an identity grasp frame, so a
//! point can sit exactly on a face and the strict/non-strict comparisons are tested as such.

#![allow(clippy::unwrap_used)]

use gtpfa::Error;
use gtpfa::grasp::Grasp;
use gtpfa::math::{Mat3, Pose, Quat, Vec3};
use gtpfa::pointcloud::{
    CropBox, EvalParams, ModelFreeDetector, ModelFreeParams, PointCloudChecker, PointCloudIndex, PointCloudRule,
    PointCloudVerdict, RegionCounts, check_graspnet_eval,
};

// Dyadic test gripper: half opening 1/32, finger width 1/128, depth 1/32, height 1/32.
const W: f32 = 0.0625;
const HW: f32 = W / 2.0;
const F: f32 = 0.0078125;
const OUTER: f32 = HW + F;
const D: f32 = 0.03125;
const H: f32 = 0.03125;
const HH: f32 = H / 2.0;
const B: f32 = 0.015625; // depth_base

fn dyadic_eval() -> EvalParams {
    EvalParams {
        height: f64::from(H),
        depth_base: f64::from(B),
        finger_width: f64::from(F),
        empty_thresh: 1,
        crop: None,
    }
}

fn identity_grasp() -> Grasp {
    Grasp { depth: D, height: H, ..Grasp::new(Pose::IDENTITY, W) }
}

fn eval_points(points: &[Vec3], grasp: Grasp, params: &EvalParams) -> PointCloudVerdict {
    let index = PointCloudIndex::new(points, 0.01).expect("valid points");
    check_graspnet_eval(&index, &[grasp], params).expect("valid grasp")[0]
}

fn eval_counts(p: Vec3) -> RegionCounts {
    eval_points(&[p], identity_grasp(), &dyadic_eval()).counts
}

fn counts(left: u32, right: u32, bottom: u32, shifting: u32, inner: u32) -> RegionCounts {
    RegionCounts { left, right, bottom, shifting, inner }
}

const NONE: RegionCounts = RegionCounts { left: 0, right: 0, bottom: 0, shifting: 0, inner: 0 };

#[test]
fn eval_point_in_each_region() {
    let mid = (HW + OUTER) / 2.0;
    assert_eq!(eval_counts(Vec3::new(0.0, -mid, 0.01)), counts(1, 0, 0, 0, 0), "left finger");
    assert_eq!(eval_counts(Vec3::new(0.0, mid, 0.01)), counts(0, 1, 0, 0, 0), "right finger");
    assert_eq!(eval_counts(Vec3::new(0.0, 0.0, -B - F / 2.0)), counts(0, 0, 1, 0, 0), "palm");
    assert_eq!(eval_counts(Vec3::new(0.0, 0.0, 0.0)), counts(0, 0, 0, 0, 1), "between the fingers");
    assert_eq!(eval_counts(Vec3::new(0.0, 0.0, D + 0.001)), NONE, "beyond the tips");
    assert_eq!(eval_counts(Vec3::new(0.0, OUTER + 0.001, 0.0)), NONE, "outside the right finger");

    let v = eval_points(&[Vec3::new(0.0, -mid, 0.01)], identity_grasp(), &dyadic_eval());
    assert!(v.collision, "a point in the left finger is a collision: {v:?}");
    assert!(v.empty && v.rejected());
}

#[test]
fn eval_faces_strict_and_closed() {
    // Closing axis: the inner region is closed at ±w/2, the fingers open at ±w/2 and ±(w/2 + f).
    assert_eq!(eval_counts(Vec3::new(0.0, -HW, 0.01)), counts(0, 0, 0, 0, 1), "y = -w/2 is inner");
    assert_eq!(eval_counts(Vec3::new(0.0, HW, 0.01)), counts(0, 0, 0, 0, 1), "y = +w/2 is inner");
    assert_eq!(eval_counts(Vec3::new(0.0, -OUTER, 0.01)), NONE, "y = -(w/2+f) is outside the left finger");
    assert_eq!(eval_counts(Vec3::new(0.0, OUTER, 0.01)), NONE, "y = w/2+f is outside the right finger");
    // Height axis: open at ±h/2 for every region.
    assert_eq!(eval_counts(Vec3::new(HH, 0.0, 0.0)), NONE, "x = h/2 is outside");
    assert_eq!(eval_counts(Vec3::new(-HH, -(HW + F / 2.0), 0.0)), NONE, "x = -h/2 is outside");
    assert_eq!(eval_counts(Vec3::new(HH - 1e-4, 0.0, 0.0)), counts(0, 0, 0, 0, 1));
    // Approach axis: tips open at z = depth; the plane z = -depth_base is in neither the fingers
    // nor the palm; the palm is open at -(depth_base + f).
    assert_eq!(eval_counts(Vec3::new(0.0, 0.0, D)), NONE, "z = depth is beyond the tips");
    assert_eq!(eval_counts(Vec3::new(0.0, -(HW + F / 2.0), D)), NONE);
    assert_eq!(eval_counts(Vec3::new(0.0, 0.0, -B)), NONE, "z = -depth_base is a gap plane");
    assert_eq!(eval_counts(Vec3::new(0.0, -(HW + F / 2.0), -B)), NONE);
    assert_eq!(eval_counts(Vec3::new(0.0, 0.0, -B - F)), NONE, "z = -(depth_base+f) is behind the palm");
    // The palm spans the fingers in y, open at ±(w/2 + f), and includes ±w/2.
    let zb = -B - F / 2.0;
    assert_eq!(eval_counts(Vec3::new(0.0, HW, zb)), counts(0, 0, 1, 0, 0));
    assert_eq!(eval_counts(Vec3::new(0.0, -(HW + F / 2.0), zb)), counts(0, 0, 1, 0, 0));
    assert_eq!(eval_counts(Vec3::new(0.0, OUTER, zb)), NONE);
}

#[test]
fn eval_empty_threshold_is_strict_less_than() {
    let block: Vec<Vec3> = (0..10).map(|i| Vec3::new(0.0, -0.02 + 0.004 * i as f32, 0.005)).collect();
    let p = EvalParams { empty_thresh: 10, ..dyadic_eval() };
    let v = eval_points(&block, identity_grasp(), &p);
    assert_eq!(v.counts.inner, 10);
    assert!(!v.empty, "10 points with empty_thresh 10 is not empty");
    assert!(!v.collision && !v.rejected());
    let v = eval_points(&block[..9], identity_grasp(), &p);
    assert!(v.empty, "9 points with empty_thresh 10 is empty");
    let v = eval_points(&[], identity_grasp(), &EvalParams { empty_thresh: 0, ..p });
    assert!(!v.empty, "empty_thresh 0 never flags empty");
}

#[test]
fn eval_dense_block_between_default_fingers() {
    // graspnetAPI's own constants: a 4 cm grasp around a 2 cm block of 1 mm-spaced points.
    let mut block = Vec::new();
    for i in -4..=4 {
        for j in -10..=10 {
            for k in -5..=5 {
                block.push(Vec3::new(i as f32 * 0.001, j as f32 * 0.001, k as f32 * 0.001));
            }
        }
    }
    let g = Grasp::new(Pose::IDENTITY, 0.04);
    let v = eval_points(&block, g, &EvalParams::default());
    assert_eq!(v.counts.inner as usize, block.len());
    assert!(!v.empty && !v.collision, "{v:?}");
    let narrow = Grasp::new(Pose::IDENTITY, 0.015);
    assert!(eval_points(&block, narrow, &EvalParams::default()).collision, "a 1.5 cm opening hits the block");
    let v = eval_points(&[], g, &EvalParams::default());
    assert!(v.empty && !v.collision, "nothing between the fingers is empty, not a collision");
}

#[test]
fn eval_crop_box_faces_are_open() {
    let p_in = Vec3::new(0.0, 0.0, 0.0);
    let crop = CropBox { min: [-1.0, -1.0, 0.0].into(), max: [1.0, 1.0, 1.0].into() };
    let params = EvalParams { crop: Some(crop), ..dyadic_eval() };
    assert_eq!(eval_points(&[p_in], identity_grasp(), &params).counts, NONE, "z = min.z is cropped");
    let crop = CropBox { min: [-1.0, -1.0, -0.001].into(), max: [1.0, 1.0, 1.0].into() };
    let params = EvalParams { crop: Some(crop), ..dyadic_eval() };
    assert_eq!(eval_points(&[p_in], identity_grasp(), &params).counts.inner, 1);
    let around = CropBox::around(&[Vec3::new(0.0, 0.0, 0.25), Vec3::new(0.5, 0.5, 0.5)], 0.25).expect("valid model");
    assert_eq!(around.min.z, 0.0);
    assert_eq!(around.max.x, 0.75);
}

#[test]
fn eval_rotated_translated_grasp_graspnet_convention() {
    // GraspNet rotation: approach along world -z (top-down), closing along world x.
    let r = Mat3::from_cols(-Vec3::Z, Vec3::X, -Vec3::Z.cross(Vec3::X));
    let centre = Vec3::new(1.0, 2.0, 3.0);
    let g = Grasp::from_graspnet(&r, centre, 0.04, 0.02, 0.02, 1.0, 0, 0).expect("valid grasp");
    let between = centre - Vec3::Z * 0.01; // 1 cm along the approach
    let in_left = centre - Vec3::X * 0.025; // 2.5 cm along -closing
    let behind_palm = centre + Vec3::Z * 0.025; // in the palm box
    let v = eval_points(&[between], g, &EvalParams::default());
    assert_eq!(v.counts, counts(0, 0, 0, 0, 1));
    let v = eval_points(&[in_left, behind_palm], g, &EvalParams::default());
    assert_eq!(v.counts, counts(1, 0, 1, 0, 0));
    // The evaluation rule uses its fixed height (2 cm), not the grasp's.
    let tall = Grasp { height: 0.1, ..g };
    let off_plane = between + Vec3::Y * 0.03;
    assert_eq!(eval_points(&[off_plane], tall, &EvalParams::default()).counts, NONE);
}

// ---- model-free rule ----

const L: f32 = 0.0625; // finger length
const A: f32 = 0.03125; // approach distance

fn dyadic_model_free() -> ModelFreeParams {
    ModelFreeParams {
        approach_dist: f64::from(A),
        collision_thresh: 0.0,
        empty_thresh: 0.0,
        finger_length: f64::from(L),
        finger_width: f64::from(F),
    }
}

fn mf(points: &[Vec3], grasp: Grasp, params: &ModelFreeParams) -> PointCloudVerdict {
    let det = ModelFreeDetector::new(points, 0.005).expect("valid points");
    det.detect(&[grasp], params).expect("valid grasp")[0]
}

fn mf_counts(p: Vec3) -> RegionCounts {
    mf(&[p], identity_grasp(), &dyadic_model_free()).counts
}

#[test]
fn model_free_regions_and_faces() {
    let fl = D - L; // -1/32: the plane between the fingers and the palm
    let bl = fl - F; // palm / approach space
    let sl = bl - A; // end of the approach space
    assert_eq!(mf_counts(Vec3::new(0.0, -(HW + F / 2.0), 0.0)), counts(1, 0, 0, 0, 0));
    assert_eq!(mf_counts(Vec3::new(0.0, HW + F / 2.0, 0.0)), counts(0, 1, 0, 0, 0));
    assert_eq!(mf_counts(Vec3::new(0.0, 0.0, 0.0)), counts(0, 0, 0, 0, 1));
    assert_eq!(mf_counts(Vec3::new(0.0, -HW, 0.0)), counts(0, 0, 0, 0, 1), "y = -w/2 is inner");
    assert_eq!(mf_counts(Vec3::new(0.0, OUTER, 0.0)), NONE, "y = w/2+f is outside");
    assert_eq!(mf_counts(Vec3::new(0.0, 0.0, D)), NONE, "z = depth is beyond the tips");
    assert_eq!(mf_counts(Vec3::new(HH, 0.0, 0.0)), NONE, "x = h/2 is outside");
    assert_eq!(mf_counts(Vec3::new(0.0, 0.0, fl)), counts(0, 0, 1, 0, 0), "z = d - L belongs to the palm");
    assert_eq!(mf_counts(Vec3::new(0.0, -(HW + F / 2.0), fl)), counts(0, 0, 1, 0, 0));
    assert_eq!(mf_counts(Vec3::new(0.0, 0.0, bl)), counts(0, 0, 0, 1, 0), "z = d - L - f is approach space");
    assert_eq!(mf_counts(Vec3::new(0.0, 0.0, sl)), NONE, "z = d - L - f - a is outside");
    assert_eq!(mf_counts(Vec3::new(0.0, OUTER, bl + F / 2.0)), NONE, "palm is open at y = w/2+f");
    assert_eq!(mf_counts(Vec3::new(0.0, OUTER - 1e-4, sl + 1e-4)), counts(0, 0, 0, 1, 0));
}

#[test]
fn model_free_approach_dist_is_at_least_finger_width() {
    let p = ModelFreeParams { approach_dist: 0.001, ..dyadic_model_free() };
    let z = D - L - F - F / 2.0; // inside a finger-width approach space, outside a 1 mm one
    let v = mf(&[Vec3::new(0.0, 0.0, z)], identity_grasp(), &p);
    assert_eq!(v.counts, counts(0, 0, 0, 1, 0));
}

#[test]
fn model_free_thresholds_and_ious() {
    let g = identity_grasp();
    let p = dyadic_model_free();
    let one_left = [Vec3::new(0.0, -(HW + F / 2.0), 0.0)];
    let v = mf(&one_left, g, &p);
    assert!(v.collision, "1 point / volume > 0");
    let v = mf(&[], g, &p);
    assert!(!v.collision, "0 > 0 is false: collision is a strict comparison");
    let ious = v.ious.expect("model-free verdicts carry ious");
    assert_eq!(ious.global, 0.0);

    // The ious: count / (volume in voxels + 1e-6).
    let v = mf(&one_left, g, &p);
    let ious = v.ious.expect("ious");
    let v3 = 0.005f64.powf(3.0);
    let (h, fl, fw) = (f64::from(H), f64::from(L), f64::from(F));
    let finger = h * fl * fw / v3;
    assert_eq!(ious.left, 1.0 / (finger + 1e-6));
    assert_eq!(ious.right, 0.0);
    let w = f64::from(W);
    let volume = finger * 2.0 + h * (w + 2.0 * fw) * fw / v3 + h * (w + 2.0 * fw) * f64::from(A) / v3;
    assert_eq!(ious.global, 1.0 / (volume + 1e-6));
    let default =
        ModelFreeParams { finger_length: fl, finger_width: fw, approach_dist: f64::from(A), ..Default::default() };
    assert!(!mf(&one_left, g, &default).collision, "one point is far below 5 % of the volume");

    // Empty: inner count / inner volume < empty_thresh, strictly.
    let p_empty = ModelFreeParams { empty_thresh: 1e-9, ..p };
    assert!(mf(&[], g, &p_empty).empty);
    assert!(!mf(&[Vec3::ZERO], g, &p_empty).empty);
    assert!(!mf(&[], g, &p).empty, "0 < 0 is false");
    // A zero opening has zero inner volume: 0/0 is NaN and never empty (as in numpy).
    let closed = Grasp { width: 0.0, ..g };
    assert!(!mf(&[], closed, &p_empty).empty);
}

#[test]
fn model_free_dense_block() {
    // 5 mm lattice (one point per voxel) filling 3 cm: not empty for a 4 cm grasp, and a
    // collision when the fingers are closed to 1 cm.
    let mut block = Vec::new();
    for i in -3..=3 {
        for j in -3..=3 {
            for k in -3..=3 {
                block.push(Vec3::new(i as f32, j as f32, k as f32) * 0.005);
            }
        }
    }
    let wide = Grasp { depth: 0.02, ..Grasp::new(Pose::IDENTITY, 0.04) };
    let v = mf(&block, wide, &ModelFreeParams::default());
    assert!(!v.empty && !v.collision, "{v:?}");
    let narrow = Grasp { width: 0.01, ..wide };
    assert!(mf(&block, narrow, &ModelFreeParams::default()).collision);
    assert!(mf(&[], wide, &ModelFreeParams::default()).empty);
}

#[test]
fn rule_enum_selects_rule() {
    let pts = [Vec3::new(0.0, -0.025, 0.0)];
    let g = [Grasp::new(Pose::IDENTITY, 0.04)];
    let eval = PointCloudChecker::new(&pts, &PointCloudRule::GraspNetEval(EvalParams::default())).expect("valid");
    let v = eval.check(&g).expect("valid");
    assert!(v[0].collision && v[0].ious.is_none());
    let mfree = PointCloudChecker::new(&pts, &PointCloudRule::model_free_default()).expect("valid");
    let v = mfree.check(&g).expect("valid");
    assert!(!v[0].collision && v[0].ious.is_some(), "one point is below the model-free threshold");
}

// ---- errors ----

fn message(e: Error) -> String {
    e.to_string()
}

#[test]
fn nan_point_is_an_error_naming_it() {
    let pts = [Vec3::ZERO, Vec3::ONE, Vec3::new(0.0, f32::NAN, 0.0)];
    let e = message(PointCloudIndex::new(&pts, 0.01).expect_err("NaN point"));
    assert!(e.contains("row 2"), "{e}");
    let e = message(ModelFreeDetector::new(&pts, 0.005).expect_err("NaN point"));
    assert!(e.contains("row 2"), "{e}");
    let inf = [Vec3::new(f32::INFINITY, 0.0, 0.0)];
    assert!(PointCloudChecker::new(&inf, &PointCloudRule::model_free_default()).is_err());
}

#[test]
fn bad_grasp_is_an_error_naming_it() {
    let index = PointCloudIndex::new(&[Vec3::ZERO], 0.01).expect("valid");
    let good = Grasp::new(Pose::IDENTITY, 0.04);
    let mut nan_width = good;
    nan_width.width = f32::NAN;
    let e = message(check_graspnet_eval(&index, &[good, nan_width], &EvalParams::default()).expect_err("NaN width"));
    assert!(e.contains("row 1") && e.contains("width"), "{e}");
    let mut nan_pose = good;
    nan_pose.pose = Pose::from_parts(Vec3::new(f32::NAN, 0.0, 0.0), Quat::IDENTITY);
    let det = ModelFreeDetector::new(&[Vec3::ZERO], 0.005).expect("valid");
    let e = message(det.detect(&[good, good, nan_pose], &ModelFreeParams::default()).expect_err("NaN pose"));
    assert!(e.contains("row 2") && e.contains("translation"), "{e}");
}

#[test]
fn bad_parameters_are_errors() {
    assert!(PointCloudIndex::new(&[Vec3::ZERO], 0.0).is_err());
    assert!(PointCloudIndex::new(&[Vec3::ZERO], f64::NAN).is_err());
    let e = message(PointCloudIndex::new(&[Vec3::ZERO, Vec3::splat(1000.0)], 1e-6).expect_err("tiny cell"));
    assert!(e.contains("too small"), "{e}");
    assert!(ModelFreeDetector::new(&[Vec3::ZERO], -0.005).is_err());
    let index = PointCloudIndex::new(&[Vec3::ZERO], 0.01).expect("valid");
    let g = [Grasp::new(Pose::IDENTITY, 0.04)];
    let bad = EvalParams { finger_width: -0.01, ..Default::default() };
    let e = message(check_graspnet_eval(&index, &g, &bad).expect_err("negative finger"));
    assert!(e.contains("finger_width"), "{e}");
    let det = ModelFreeDetector::new(&[Vec3::ZERO], 0.005).expect("valid");
    let bad = ModelFreeParams { collision_thresh: f64::NAN, ..Default::default() };
    assert!(det.detect(&g, &bad).is_err());
    assert!(CropBox::around(&[], 0.05).is_err());
}
