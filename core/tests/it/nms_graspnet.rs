//! Grasp NMS against hand-built cases and an independent brute-force reference that follows
//! graspnetAPI's procedure literally (sorted list, erase-while-iterating, rotation distance from
//! the trace of `R₁ R₂ᵀ` of GraspNet rotation matrices built in `f64`).

#![allow(clippy::unwrap_used)]

use gtpfa::grasp::Grasp;
use gtpfa::math::{Pose, Quat, Vec3};
use gtpfa::nms::{NmsConfig, grasp_nms, rotation_angle};

use crate::support::Rng;

fn grasp(t: Vec3, q: Quat, score: f32) -> Grasp {
    Grasp { score, ..Grasp::new(Pose::from_parts(t, q), 0.05) }
}

fn at(x: f32, score: f32) -> Grasp {
    grasp(Vec3::new(x, 0.0, 0.0), Quat::IDENTITY, score)
}

const DEG: f32 = std::f32::consts::PI / 180.0;

fn default_nms(g: &[Grasp]) -> Vec<usize> {
    NmsConfig::default().apply(g)
}

// ---------------------------------------------------------------------------------------------
// Hand-built cases.

#[test]
fn duplicates_collapse_to_the_best() {
    let g = [at(0.0, 0.5), at(0.0, 0.9), at(0.0, 0.7)];
    assert_eq!(default_nms(&g), vec![1]);
}

#[test]
fn translation_threshold() {
    // 2 cm (< 3 cm) apart: suppressed. 4 cm apart: kept.
    assert_eq!(default_nms(&[at(0.0, 0.9), at(0.02, 0.8)]), vec![0]);
    assert_eq!(default_nms(&[at(0.0, 0.9), at(0.04, 0.8)]), vec![0, 1]);
    // Along a diagonal: |(0.02, 0.02, 0.02)| = 3.46 cm > 3 cm: kept.
    let d = grasp(Vec3::splat(0.02), Quat::IDENTITY, 0.8);
    assert_eq!(default_nms(&[at(0.0, 0.9), d]), vec![0, 1]);
}

#[test]
fn rotation_threshold_uses_the_full_rotation() {
    let origin = Vec3::ZERO;
    let best = grasp(origin, Quat::IDENTITY, 0.9);
    for (axis, name) in [(Vec3::Z, "approach"), (Vec3::Y, "closing"), (Vec3::X, "binormal")] {
        let r20 = grasp(origin, Quat::from_axis_angle(axis, 20.0 * DEG), 0.8);
        let r40 = grasp(origin, Quat::from_axis_angle(axis, 40.0 * DEG), 0.7);
        assert_eq!(default_nms(&[best, r20, r40]), vec![0, 2], "about the {name} axis");
    }
    // No gripper symmetry: the same grasp turned 180° about its approach axis is a different
    // grasp for GraspNet (angle π).
    let flipped = grasp(origin, Quat::from_rotation_z(std::f32::consts::PI), 0.8);
    assert_eq!(default_nms(&[best, flipped]), vec![0, 1]);
}

#[test]
fn both_conditions_are_needed() {
    // Close in rotation but far in translation, and close in translation but far in rotation.
    let far = grasp(Vec3::new(0.1, 0.0, 0.0), Quat::IDENTITY, 0.8);
    let turned = grasp(Vec3::ZERO, Quat::from_rotation_x(90.0 * DEG), 0.7);
    assert_eq!(default_nms(&[at(0.0, 0.9), far, turned]), vec![0, 1, 2]);
}

#[test]
fn comparisons_are_strict() {
    // 0.5 and 0.25 are exact in binary: the distance equals the threshold exactly.
    let g = [at(0.0, 0.9), at(0.5, 0.8), at(0.25, 0.7)];
    assert_eq!(grasp_nms(&g, 0.5, 1.0), vec![0, 1]);
    // Zero thresholds suppress nothing, not even exact duplicates (distance 0 is not < 0).
    let dup = [at(0.0, 0.1), at(0.0, 0.3), at(0.0, 0.2)];
    assert_eq!(grasp_nms(&dup, 0.0, 1.0), vec![1, 2, 0]);
    assert_eq!(grasp_nms(&dup, 1.0, 0.0), vec![1, 2, 0]);
    assert_eq!(grasp_nms(&dup, -1.0, -1.0), vec![1, 2, 0]);
    assert_eq!(grasp_nms(&dup, f32::NAN, 1.0), vec![1, 2, 0]);
}

#[test]
fn suppressed_grasps_do_not_suppress() {
    // A (best) at 0, B at 2 cm, C at 4 cm. B is within 3 cm of A and removed; C is within 3 cm of
    // B only, and B was removed, so C stays.
    let g = [at(0.04, 0.7), at(0.0, 0.9), at(0.02, 0.8)];
    assert_eq!(default_nms(&g), vec![1, 0]);
}

#[test]
fn output_is_by_descending_score_with_stable_ties() {
    let g = [at(0.0, 0.2), at(1.0, 0.9), at(2.0, 0.5), at(3.0, 0.9), at(4.0, f32::NAN), at(5.0, -1.0)];
    assert_eq!(default_nms(&g), vec![1, 3, 2, 0, 5, 4]);
    // A tie between duplicates: the earlier index wins.
    assert_eq!(default_nms(&[at(0.0, 0.5), at(0.0, 0.5)]), vec![0]);
    assert_eq!(default_nms(&[]), Vec::<usize>::new());
}

#[test]
fn infinite_thresholds_keep_only_the_best() {
    let mut rng = Rng(5);
    let g = random_grasps(&mut rng, 50, 1.0, 3.0);
    // The first index with the highest score (ties keep input order).
    let top = g.iter().map(|x| x.score).fold(f32::MIN, f32::max);
    let best = g.iter().position(|x| x.score == top).unwrap();
    assert_eq!(grasp_nms(&g, f32::INFINITY, 4.0), vec![best]);
}

#[test]
fn non_finite_centres_are_never_close() {
    let g = [
        grasp(Vec3::new(f32::NAN, 0.0, 0.0), Quat::IDENTITY, 0.9),
        at(0.0, 0.8),
        grasp(Vec3::new(f32::INFINITY, 0.0, 0.0), Quat::IDENTITY, 0.7),
        grasp(Vec3::new(f32::INFINITY, 0.0, 0.0), Quat::IDENTITY, 0.6),
        at(f32::MAX, 0.5),
        at(f32::MAX, 0.4),
    ];
    // inf − inf is NaN: never close. MAX − MAX = 0: close.
    assert_eq!(default_nms(&g), vec![0, 1, 2, 3, 4]);
}

#[test]
fn rotation_angle_matches_the_trace_formula() {
    let mut rng = Rng(9);
    for _ in 0..1000 {
        let a = rng.quat();
        let b = rng.quat();
        let expected = reference_angle(&graspnet_matrix(a), &graspnet_matrix(b));
        let got = f64::from(rotation_angle(a, b));
        assert!((got - expected).abs() < 1e-5, "{got} vs {expected}");
    }
}

// ---------------------------------------------------------------------------------------------
// Independent reference.

/// GraspNet's rotation matrix (columns approach, closing, height) in f64, built from the unit
/// quaternion with the textbook formula (not with glam), then mapped from our frame
/// (z approach, y closing, x = y × z) to GraspNet's: columns (z, y, −x).
fn graspnet_matrix(q: Quat) -> [[f64; 3]; 3] {
    let n = (f64::from(q.x).powi(2) + f64::from(q.y).powi(2) + f64::from(q.z).powi(2) + f64::from(q.w).powi(2)).sqrt();
    let (x, y, z, w) = (f64::from(q.x) / n, f64::from(q.y) / n, f64::from(q.z) / n, f64::from(q.w) / n);
    // Rows of the rotation matrix of q.
    let m = [
        [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - z * w), 2.0 * (x * z + y * w)],
        [2.0 * (x * y + z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - x * w)],
        [2.0 * (x * z - y * w), 2.0 * (y * z + x * w), 1.0 - 2.0 * (x * x + y * y)],
    ];
    let mut g = [[0.0; 3]; 3];
    for r in 0..3 {
        g[r] = [m[r][2], m[r][1], -m[r][0]];
    }
    g
}

/// `acos((trace(A Bᵀ) − 1) / 2)` with the trace clamped to [−1, 3], as GraspNet does.
fn reference_angle(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> f64 {
    let mut trace = 0.0;
    for i in 0..3 {
        for k in 0..3 {
            trace += a[i][k] * b[i][k]; // (A Bᵀ)_ii = Σ_k A_ik B_ik
        }
    }
    let trace = trace.clamp(-1.0, 3.0);
    (0.5 * (trace - 1.0)).acos()
}

fn reference_distances(a: &Grasp, b: &Grasp) -> (f64, f64) {
    let (p, q) = (a.centre(), b.centre());
    let t = ((f64::from(p.x) - f64::from(q.x)).powi(2)
        + (f64::from(p.y) - f64::from(q.y)).powi(2)
        + (f64::from(p.z) - f64::from(q.z)).powi(2))
    .sqrt();
    (t, reference_angle(&graspnet_matrix(a.pose.rotation), &graspnet_matrix(b.pose.rotation)))
}

/// GraspNet's procedure, step by step: sort by score (descending, ties by index), then for each
/// surviving element erase every later one that is close to it.
fn reference_nms(g: &[Grasp], t_thresh: f32, r_thresh: f32) -> Vec<usize> {
    let mut list: Vec<usize> = (0..g.len()).collect();
    list.sort_by(|&a, &b| g[b].score.partial_cmp(&g[a].score).unwrap().then(a.cmp(&b)));
    let mut current = 0;
    while current < list.len() {
        let mut next = current + 1;
        while next < list.len() {
            let (t, r) = reference_distances(&g[list[current]], &g[list[next]]);
            if t < f64::from(t_thresh) && r < f64::from(r_thresh) {
                list.remove(next);
            } else {
                next += 1;
            }
        }
        current += 1;
    }
    list
}

/// True when some pair is so near a threshold that rounding could decide it.
fn ambiguous(g: &[Grasp], t_thresh: f32, r_thresh: f32) -> bool {
    for i in 0..g.len() {
        for j in i + 1..g.len() {
            let (t, r) = reference_distances(&g[i], &g[j]);
            if (t - f64::from(t_thresh)).abs() < 1e-6 || (r - f64::from(r_thresh)).abs() < 1e-5 {
                return true;
            }
        }
    }
    false
}

/// `n` grasps in a cube of side `side` metres, rotated from one of three base orientations by
/// up to `spread` radians, with scores on a coarse grid so that ties happen.
fn random_grasps(rng: &mut Rng, n: usize, side: f32, spread: f32) -> Vec<Grasp> {
    let bases = [rng.quat(), rng.quat(), rng.quat()];
    (0..n)
        .map(|_| {
            let t = Vec3::new(rng.range(0.0, side), rng.range(0.0, side), rng.range(0.0, side));
            let base = bases[(rng.next() % 3) as usize];
            let axis = Vec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0))
                .try_normalize()
                .unwrap_or(Vec3::X);
            let q = (base * Quat::from_axis_angle(axis, rng.range(0.0, spread))).normalize();
            let score = (rng.unit() * 20.0).floor() / 20.0;
            grasp(t, q, score)
        })
        .collect()
}

#[test]
fn matches_brute_force_reference_on_random_sets() {
    let mut rng = Rng(2024);
    let mut compared = 0;
    let mut skipped = 0;
    let mut total_kept = 0;
    let mut total = 0;
    for trial in 0..300 {
        let n = 1 + (rng.next() % 120) as usize;
        let side = [0.02, 0.06, 0.2, 1.0][trial % 4];
        let spread = [0.3, 1.0, 3.2][trial % 3];
        let (t, r) = match trial % 5 {
            0 => (0.01, 10.0 * DEG),
            1 => (0.05, 60.0 * DEG),
            _ => (0.03, 30.0 * DEG),
        };
        let g = random_grasps(&mut rng, n, side, spread);
        if ambiguous(&g, t, r) {
            skipped += 1;
            continue;
        }
        let got = grasp_nms(&g, t, r);
        assert_eq!(got, reference_nms(&g, t, r), "trial {trial}: n={n} side={side} t={t} r={r}");
        compared += 1;
        total_kept += got.len();
        total += n;
    }
    assert!(compared >= 250, "only {compared} trials compared ({skipped} ambiguous)");
    // The sets must actually exercise suppression.
    assert!(total_kept * 10 < total * 9, "kept {total_kept} of {total}: too little suppression");
    assert!(total_kept * 10 > total, "kept {total_kept} of {total}: too much suppression");
}

#[test]
fn grid_cells_do_not_lose_neighbours() {
    // Centres on a lattice of half the threshold with small jitter: many close pairs straddle
    // the grid's cell boundaries, including at negative coordinates.
    let mut rng = Rng(77);
    for trial in 0..100 {
        let step = 0.015;
        let g: Vec<Grasp> = (0..150)
            .map(|_| {
                let c = |rng: &mut Rng| (rng.next() % 9) as f32 * step - 0.06 + rng.range(-0.004, 0.004);
                let t = Vec3::new(c(&mut rng), c(&mut rng), c(&mut rng));
                grasp(t, Quat::from_rotation_z(rng.range(0.0, 0.3)), rng.unit())
            })
            .collect();
        if ambiguous(&g, 0.03, 30.0 * DEG) {
            continue;
        }
        assert_eq!(default_nms(&g), reference_nms(&g, 0.03, 30.0 * DEG), "trial {trial}");
    }
}

#[test]
fn kept_set_is_independent_and_dominating() {
    let mut rng = Rng(31);
    for _ in 0..50 {
        let g = random_grasps(&mut rng, 200, 0.1, 1.0);
        let kept = default_nms(&g);
        let cfg = NmsConfig::default();
        let close = |a: usize, b: usize| {
            let (t, r) = reference_distances(&g[a], &g[b]);
            t < f64::from(cfg.translation_thresh) && r < f64::from(cfg.rotation_thresh)
        };
        for (x, &a) in kept.iter().enumerate() {
            for &b in &kept[x + 1..] {
                assert!(!close(a, b), "kept {a} and {b} are close");
                assert!(g[a].score >= g[b].score, "not in descending score order");
            }
        }
        for i in (0..g.len()).filter(|i| !kept.contains(i)) {
            assert!(kept.iter().any(|&k| close(k, i) && g[k].score >= g[i].score), "{i} was suppressed by nothing");
        }
    }
}
