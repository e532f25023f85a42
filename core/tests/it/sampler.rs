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
