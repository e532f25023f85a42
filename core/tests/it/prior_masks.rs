//! Region masks on the built-in tasks: verdicts checked against the geometry independently.

#![allow(clippy::unwrap_used)]

use gtpfa::check::{CheckConfig, GraspReport, check_grasps};
use gtpfa::grasp::Grasp;
use gtpfa::gripper::Gripper;
use gtpfa::prior::{PriorScene, PriorVerdict, TaskPrior, Verdict};
use gtpfa::sampler::AntipodalSampler;

struct Run {
    reports: Vec<GraspReport>,
    verdicts: Vec<PriorVerdict>,
}

fn run(task: &str, n: usize) -> Run {
    let t = gtpfa::assets::task(task).unwrap();
    let target = t.target_object();
    let gripper = Gripper::panda();
    let grasps: Vec<Grasp> = AntipodalSampler::new(&target.model, &gripper).sample(n, 1);
    let reports = check_grasps(&t.scene, t.target, &gripper, &grasps, &CheckConfig::default());
    let prior = TaskPrior::builtin(task, &target.model).unwrap();
    let scene = PriorScene { object: &target.model, world_from_object: target.world_from_object, table: t.scene.table };
    let verdicts = grasps.iter().zip(&reports).map(|(g, r)| prior.compiled.evaluate(&scene, &gripper, g, r)).collect();
    Run { reports, verdicts }
}

/// Asserts the two halves of the acceptance rule: every candidate touching `bad` is
/// dropped; ≥ 95 % of geometry-passing candidates wholly in `good` are kept.
fn assert_masks(
    task: &str,
    bad: impl Fn(&gtpfa::check::Contact) -> bool,
    good: impl Fn(&gtpfa::check::Contact) -> bool,
) {
    let r = run(task, 3000);
    let mut n_bad = 0;
    let (mut n_good, mut kept_good) = (0, 0);
    for (rep, v) in r.reports.iter().zip(&r.verdicts) {
        if rep.contacts.iter().any(&bad) {
            n_bad += 1;
            assert_eq!(
                v.verdict,
                Verdict::Drop,
                "{task}: candidate {} touches the forbidden region but is {:?}: {}",
                rep.index,
                v.verdict,
                v.reason
            );
        }
        if rep.pass && rep.contacts.len() == 2 && rep.contacts.iter().all(&good) {
            n_good += 1;
            if v.verdict != Verdict::Drop {
                kept_good += 1;
            }
        }
    }
    assert!(n_bad > 20, "{task}: only {n_bad} candidates touch the forbidden region; the test needs more");
    assert!(n_good > 20, "{task}: only {n_good} passing candidates lie wholly in the preferred region");
    let frac = kept_good as f64 / n_good as f64;
    assert!(
        frac >= 0.95,
        "{task}: kept {kept_good}/{n_good} ({:.1}%) of the candidates wholly in the preferred region",
        frac * 100.0
    );
}

#[test]
fn pull_cube_tool_drops_the_hook_and_keeps_the_rear_handle() {
    // L-tool: handle x ∈ [0, 0.15]; hook root x ∈ [0.15, 0.2] (y ±0.025); hook x ∈ [0.15, 0.2],
    // y ∈ [0.025, 0.1]. Middle-to-rear of the handle: x ≤ 0.75 · 0.15.
    assert_masks(
        "pull-cube-tool",
        |c| c.part == "hook" || c.part == "hook_root" || c.point.x > 0.15 + 1e-4,
        |c| c.part == "handle" && c.point.x <= 0.75 * 0.15,
    );
}

#[test]
fn poke_cube_drops_the_front_end_and_keeps_the_rear_half() {
    // Peg x ∈ [−0.12, 0.12], head at +x; the front end is x ≥ 0.042 (35 % into the head).
    assert_masks("poke-cube", |c| c.point.x >= 0.042 + 1e-4, |c| c.point.x <= 0.0);
}

#[test]
fn lift_peg_upright_drops_the_red_end_and_keeps_the_middle_and_blue_side() {
    // Peg x ∈ [−0.12, 0.12], red half at −x; "near the red end" is its outer 60 %: x ≤ −0.048.
    assert_masks("lift-peg-upright", |c| c.point.x <= -0.048 - 1e-4, |c| c.point.x >= -0.024);
}

#[test]
fn pour_water_keeps_only_handle_grasps() {
    let r = run("pour-water", 3000);
    let mut kept = 0;
    for (rep, v) in r.reports.iter().zip(&r.verdicts) {
        if v.verdict != Verdict::Drop {
            kept += 1;
            assert!(
                rep.contacts.iter().all(|c| c.part == "handle"),
                "kept candidate {} touches {:?}",
                rep.index,
                rep.contacts.iter().map(|c| &c.part).collect::<Vec<_>>()
            );
        }
        if rep.contacts.iter().any(|c| c.part == "body" || c.part == "rim") {
            assert_eq!(v.verdict, Verdict::Drop);
        }
    }
    assert!(kept > 0, "some handle grasps must be kept");
}

#[test]
fn weak_cube_prior_drops_bottom_corner_and_edge_grasps_only() {
    let t = gtpfa::assets::task("pick-cube").unwrap();
    let grasps = AntipodalSampler::new(&t.target_object().model, &Gripper::panda()).sample(2000, 1);
    let r = run("pick-cube", 2000);
    let mut kept = 0;
    for ((rep, v), g) in r.reports.iter().zip(&r.verdicts).zip(&grasps) {
        if !rep.pass {
            continue;
        }
        // Where the closing line through the centre meets the 2 cm half-size cube: solve
        // |c + s·a|∞ = 0.02 on each side (slab method), then the distance to the nearest edge
        // of that face is 0.02 − the second largest |coordinate|.
        let (c, a) = (g.centre(), g.closing_axis());
        let near_edge = [1.0_f32, -1.0].iter().any(|&sgn| {
            let d = a * sgn;
            let s = (0..3)
                .filter(|&k| d[k].abs() > 1e-6)
                .map(|k| (0.02 * d[k].signum() - c[k]) / d[k])
                .fold(f32::INFINITY, f32::min);
            let p = c + d * s;
            let mut q = p.abs().to_array();
            q.sort_by(f32::total_cmp);
            0.02 - q[1] < 0.005 - 1e-4
        });
        let bottom = rep.contacts.iter().any(|c| c.point.z <= -0.018);
        if near_edge || bottom {
            assert_eq!(v.verdict, Verdict::Drop, "candidate {} near an edge or on the bottom: {}", rep.index, v.reason);
        } else if v.verdict == Verdict::Keep {
            kept += 1;
        }
    }
    let passing = r.reports.iter().filter(|rep| rep.pass).count();
    // Surface points are sampled uniformly, and 1 − (30/40)² = 44 % of a 4 cm face lies within
    // 5 mm of an edge, so about half of the passing grasps are edge grasps; the rest are kept.
    assert!(
        kept * 100 >= passing * 35,
        "the weak prior must keep the centred side/top grasps (kept {kept} of {passing})"
    );
}

#[test]
fn verdict_reasons_name_the_part_and_the_rule() {
    let r = run("pull-cube-tool", 1500);
    let hook = r
        .reports
        .iter()
        .zip(&r.verdicts)
        .find(|(rep, _)| rep.pass && rep.contacts.iter().any(|c| c.part == "hook"))
        .map(|(_, v)| v.clone())
        .expect("a passing hook grasp");
    assert!(
        hook.reason.starts_with("dropped:") && hook.reason.contains("part `hook`") && hook.reason.contains("forbidden"),
        "{}",
        hook.reason
    );
    assert_eq!(hook.s_prior, -1.0);
}

#[test]
fn contacts_on_a_side_face_count_in_the_part_slab_whatever_the_rounding() {
    // A side grasp near the rear of the L-tool's handle closes on its y = ±0.025 faces, inside
    // the slab "handle, x 0–75 %". The projection of a point inside the slab onto it goes
    // through the slab's frame and back and rounds; here it came out a few nanometres off the
    // point (on the CLI, not in the browser), and the contact did not count. Both contacts
    // count, also when they are rounded a little outside the face.
    let t = gtpfa::assets::task("pull-cube-tool").unwrap();
    let target = t.target_object();
    let gripper = Gripper::panda();
    let pose = gtpfa::math::pose_from_axes(
        gtpfa::math::Vec3::X,
        gtpfa::math::Vec3::Y,
        -gtpfa::math::Vec3::Z,
        gtpfa::math::Vec3::new(0.015, 0.0, 0.0),
    );
    let g = Grasp { depth: 0.01, ..Grasp::new(pose, 0.07) };
    let mut report = check_grasps(&t.scene, t.target, &gripper, &[g], &CheckConfig::default()).remove(0);
    assert!(report.pass, "{:?}", report.reasons);
    let prior = TaskPrior::builtin("pull-cube-tool", &target.model).unwrap();
    let scene = PriorScene { object: &target.model, world_from_object: target.world_from_object, table: t.scene.table };
    for off in [0.0_f32, 4e-9, -4e-9, 3e-7] {
        for c in &mut report.contacts {
            c.point.y = c.point.y.signum() * (0.025 + off);
        }
        let v = prior.compiled.evaluate(&scene, &gripper, &g, &report);
        assert_eq!(v.reason, "kept: 2 contact(s) in a preferred region", "offset {off}: {}", v.reason);
        assert_eq!(v.s_prior, 1.0);
    }
}
