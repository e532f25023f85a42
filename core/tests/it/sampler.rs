//! The antipodal sampler: deterministic, and its candidates really are antipodal.

#![allow(clippy::unwrap_used)]

use gtpfa::check::{CheckConfig, check_grasps};
use gtpfa::gripper::Gripper;
use gtpfa::sampler::{AntipodalConfig, AntipodalSampler, SurfaceSampler};

#[test]
fn same_seed_same_candidates_other_seed_other_candidates() {
    let tool = gtpfa::assets::object("l_tool").unwrap();
    let g = Gripper::panda();
    let a = AntipodalSampler::new(&tool, &g).sample(200, 11);
    let b = AntipodalSampler::new(&tool, &g).sample(200, 11);
    let c = AntipodalSampler::new(&tool, &g).sample(200, 12);
    assert_eq!(a, b);
    assert_ne!(a, c);
    assert_eq!(a.len(), 200);
}

#[test]
fn surface_points_lie_on_the_surface_with_outward_normals() {
    let tool = gtpfa::assets::object("l_tool").unwrap();
    let pts = SurfaceSampler::new(&tool).sample(500, 5);
    assert!(pts.len() > 450);
    for p in &pts {
        let (_, d) = tool.nearest_part(p.point);
        assert!(d < 1e-4, "{:?} is {d} m off the surface", p.point);
        assert!(
            !tool.contains_point(p.point + p.normal * 1e-3),
            "normal {:?} at {:?} points inwards",
            p.normal,
            p.point
        );
        assert!(tool.contains_point(p.point - p.normal * 1e-3));
    }
}

#[test]
fn sampled_cube_grasps_close_on_opposite_faces_within_the_cone() {
    // On a cube every antipodal pair within a friction cone of μ = 0.3 lies on opposite faces,
    // and the closing axis is within atan(0.3) of the face normal.
    let task = gtpfa::assets::task("pick-cube").unwrap();
    let g = Gripper::panda();
    let cfg = AntipodalConfig { friction: 0.3, ..AntipodalConfig::default() };
    let grasps = AntipodalSampler::new(&task.target_object().model, &g).with_config(cfg).sample(300, 2);
    let reports = check_grasps(
        &task.scene,
        task.target,
        &g,
        &grasps,
        &CheckConfig { check_approach: false, ..Default::default() },
    );
    let limit = 0.3_f32.atan() + 1e-3;
    for (gr, r) in grasps.iter().zip(&reports) {
        let axis = gr.closing_axis();
        let dominant = axis.abs().max_element();
        assert!(
            dominant.acos() <= limit,
            "closing axis {axis:?} is {}° off every face normal",
            dominant.acos().to_degrees()
        );
        // Width = distance between the faces along the axis + 2 × 5 mm clearance.
        let expected = 0.04 / dominant + 0.01;
        assert!((gr.width - expected).abs() < 1e-3, "width {} expected {expected}", gr.width);
        if let [c1, c2] = r.contacts.as_slice() {
            // The contacts lie on the two faces perpendicular to the dominant axis component.
            let k = (0..3).max_by(|&i, &j| axis[i].abs().total_cmp(&axis[j].abs())).unwrap();
            for c in [c1, c2] {
                assert!((c.point[k].abs() - 0.02).abs() < 1e-3, "contact {:?} not on a face ⟂ axis {k}", c.point);
            }
            assert!(c1.point[k] * c2.point[k] < 0.0, "contacts {:?} / {:?} on the same face", c1.point, c2.point);
        }
    }
    // The cube is 4 cm on a table: a vertical closing axis puts a finger into the table, and a
    // level side approach puts the 63 mm tall Panda hand into it. Whatever passes keeps every
    // corner of every gripper box above the table (computed here from the box corners).
    let passed: Vec<_> = reports.iter().filter(|r| r.pass).collect();
    assert!(passed.len() > 30, "only {}/300 sampled cube grasps pass", passed.len());
    let world_from_object = task.target_object().world_from_object;
    for r in &passed {
        let gr = &grasps[r.index];
        assert!(gr.closing_axis().z.abs() < 0.5, "candidate {} closes vertically", r.index);
        for b in g.boxes(gr.width, gr.depth) {
            for corner in 0..8 {
                let s = |bit: usize| if corner & bit == 0 { -1.0 } else { 1.0 };
                let local = b.half_extents * gtpfa::math::Vec3::new(s(1), s(2), s(4));
                let world = world_from_object * gr.pose * b.pose * local;
                assert!(world.z > -1e-5, "candidate {} passes with a {:?} corner at z = {}", r.index, b.body, world.z);
            }
        }
    }
    assert!(reports.iter().any(|r| r.reasons.contains(&gtpfa::check::Reason::CollisionTable)));
}

/// Every corner of every gripper box of `g` (and of the corridor behind each box, `standoff`
/// long) in the world, computed from the box dimensions.
fn corners(
    gripper: &Gripper,
    g: &gtpfa::grasp::Grasp,
    world_from_object: gtpfa::math::Pose,
    standoff: f32,
) -> Vec<gtpfa::math::Vec3> {
    use gtpfa::math::Vec3;
    let mut out = Vec::new();
    for b in gripper.boxes(g.width, g.depth) {
        for corner in 0..8 {
            let s = |bit: usize| if corner & bit == 0 { -1.0 } else { 1.0 };
            let mut local = b.pose.translation + b.half_extents * Vec3::new(s(1), s(2), s(4));
            if corner & 4 == 0 {
                local.z -= standoff; // the corridor's far end
            }
            out.push(world_from_object * g.pose * local);
            out.push(world_from_object * g.pose * (b.pose.translation + b.half_extents * Vec3::new(s(1), s(2), s(4))));
        }
    }
    out
}

#[test]
fn placed_candidates_clear_the_table_and_mostly_pass() {
    use gtpfa::check::Reason;
    let g = Gripper::panda();
    for task in ["pull-cube-tool", "pick-cube", "lift-peg-upright", "place-sphere"] {
        let t = gtpfa::assets::task(task).unwrap();
        let sampler = AntipodalSampler::in_scene(&t.scene, t.target, &g);
        let (grasps, stats) = sampler.sample_with_stats(400, 9);
        assert_eq!(grasps.len(), 400, "{task}");
        assert_eq!(stats.returned, 400);
        // Every draw is accounted for: a point becomes a pair or a rejection, an approach a
        // candidate or a rejection.
        let rejected = |rs: &[gtpfa::sampler::Rejection]| {
            rs.iter().map(|r| stats.rejected.get(r).copied().unwrap_or(0)).sum::<usize>()
        };
        use gtpfa::sampler::Rejection as R;
        let pair_level = [R::SurfaceMiss, R::OnTable, R::NoSecondContact, R::NotAntipodal, R::TooWide, R::TooNarrow];
        let approach_level = [R::IntoTable, R::Collision, R::ApproachBlocked, R::Empty];
        assert_eq!(stats.points_drawn, stats.pairs + rejected(&pair_level), "{task}: {stats:?}");
        assert_eq!(stats.approaches, stats.returned + rejected(&approach_level), "{task}: {stats:?}");
        let world_from_object = t.target_object().world_from_object;
        let table = t.scene.table.unwrap().height;
        for (i, gr) in grasps.iter().enumerate() {
            for c in corners(&g, gr, world_from_object, 0.05) {
                assert!(c.z > table - 1e-5, "{task}: candidate {i} has a corner at z = {} below the table", c.z);
            }
        }
        let reports = check_grasps(&t.scene, t.target, &g, &grasps, &CheckConfig::default());
        for r in &reports {
            for reason in
                [Reason::CollisionTable, Reason::ApproachBlocked, Reason::CollisionObject, Reason::CollisionScene]
            {
                assert!(!r.reasons.contains(&reason), "{task}: candidate {} placed with {reason:?}", r.index);
            }
        }
        let passed = reports.iter().filter(|r| r.pass).count();
        assert!(passed * 10 >= grasps.len() * 6, "{task}: only {passed}/400 placed candidates pass");
    }
}

#[test]
fn unplaced_sampling_is_the_raw_antipodal_sampler() {
    // With placing off, every approach of every pair is returned at the nominal depth, so the
    // table rejects many of them, as the checks show.
    let t = gtpfa::assets::task("pick-cube").unwrap();
    let g = Gripper::panda();
    let raw = AntipodalConfig { place: false, ..AntipodalConfig::default() };
    let (grasps, stats) = AntipodalSampler::in_scene(&t.scene, t.target, &g).with_config(raw).sample_with_stats(400, 2);
    assert!(grasps.iter().all(|gr| gr.depth == g.tcp_depth));
    assert_eq!(stats.approaches, grasps.len());
    let reports = check_grasps(&t.scene, t.target, &g, &grasps, &CheckConfig::default());
    let table = reports.iter().filter(|r| r.reasons.contains(&gtpfa::check::Reason::CollisionTable)).count();
    assert!(table > 40, "only {table}/400 raw candidates hit the table");
}

#[test]
fn a_hand_that_collides_is_backed_off_along_its_approach() {
    // On the 4 cm cube on the table, candidates whose contacts sit low get their depth fitted
    // (tips just above the table) and tilted ones whose palm meets the table or the cube are
    // backed off, instead of being dropped.
    let t = gtpfa::assets::task("pick-cube").unwrap();
    let g = Gripper::panda();
    let (grasps, stats) = AntipodalSampler::in_scene(&t.scene, t.target, &g).sample_with_stats(600, 4);
    assert!(stats.depth_fitted > 0, "{stats:?}");
    assert!(stats.backed_off > 0, "{stats:?}");
    let world_from_object = t.target_object().world_from_object;
    // Every candidate clears the table; the fitted ones (depth cut short of the nominal one by
    // the table) touch it within the margin, and they are many.
    let lowest: Vec<f32> = grasps
        .iter()
        .map(|gr| corners(&g, gr, world_from_object, 0.0).into_iter().map(|c| c.z).fold(f32::MAX, f32::min))
        .collect();
    assert!(lowest.iter().all(|z| *z > -1e-5));
    let at_table = lowest.iter().filter(|z| **z < 1e-3).count();
    assert!(at_table >= stats.depth_fitted, "{at_table} candidates touch the table, {} fitted", stats.depth_fitted);
    // Without the table every approach is drawn: top-down and bottom-up alike.
    let alone = AntipodalSampler::new(&t.target_object().model, &g).sample(400, 4);
    let up = alone.iter().filter(|gr| (world_from_object.rotation * gr.approach()).z > 0.5).count();
    assert!(up > 40, "{up}/400 bottom-up approaches without a table");
    let placed_up = grasps.iter().filter(|gr| (world_from_object.rotation * gr.approach()).z > 1e-4).count();
    assert_eq!(placed_up, 0, "approaches pointing up from the table were drawn");
}

#[test]
fn candidates_do_not_depend_on_the_count_asked_or_the_threads() {
    // Points are drawn in chunks whose size follows the count still wanted, and placed in
    // parallel: asking for fewer candidates gives a prefix of asking for more, and one thread
    // gives what two give.
    let t = gtpfa::assets::task("pull-cube-tool").unwrap();
    let g = Gripper::panda();
    let sampler = AntipodalSampler::in_scene(&t.scene, t.target, &g);
    let (all, _) = sampler.sample_with_stats(900, 5);
    for n in [1, 9, 37, 400] {
        assert_eq!(sampler.sample(n, 5), all[..n], "sample({n}) is not a prefix of sample(900)");
    }
    #[cfg(feature = "parallel")]
    {
        let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let two = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
        let a = one.install(|| sampler.sample_with_stats(500, 8));
        let b = two.install(|| sampler.sample_with_stats(500, 8));
        assert_eq!(a, b);
    }
}
