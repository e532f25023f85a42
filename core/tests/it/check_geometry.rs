//! Geometry checks against cases whose answers are computed by hand.

#![allow(clippy::unwrap_used)]

use std::sync::Arc;

use gtpfa::check::{CheckConfig, Obstacle, Reason, Summary, check_grasp, check_grasps};
use gtpfa::grasp::Grasp;
use gtpfa::gripper::{Gripper, GripperBody};
use gtpfa::math::{Pose, Vec3, pose_from_axes};
use gtpfa::mesh::Mesh;
use gtpfa::object::{ObjectModel, no_files};
use gtpfa::scene::{Scene, SceneObject, Table};

fn cube(half: f32) -> ObjectModel {
    let toml = format!(
        "name = \"cube\"\n[[pieces]]\npart = \"body\"\nshape = {{ type = \"box\", half_extents = [{half}, {half}, {half}] }}\n"
    );
    ObjectModel::from_toml_str(&toml, &mut no_files).unwrap()
}

fn sphere(r: f32) -> ObjectModel {
    let toml = format!("name = \"ball\"\n[[pieces]]\npart = \"body\"\nshape = {{ type = \"sphere\", radius = {r} }}\n");
    ObjectModel::from_toml_str(&toml, &mut no_files).unwrap()
}

/// A cube of half size 0.02 resting on the table (object frame at its centre).
fn cube_scene() -> Scene {
    Scene::single(Arc::new(cube(0.02)), Pose::from_translation(Vec3::new(0.0, 0.0, 0.02)))
}

/// Top-down grasp (approach −z of the object), closing along object x, centred at `c`.
fn top_down(c: Vec3, width: f32, depth: f32) -> Grasp {
    let pose = pose_from_axes(Vec3::Y, Vec3::X, -Vec3::Z, c);
    Grasp { depth, ..Grasp::new(pose, width) }
}

#[test]
fn face_to_face_grasp_on_a_box_passes_with_expected_contacts() {
    let scene = cube_scene();
    let g = top_down(Vec3::ZERO, 0.06, 0.01);
    let r = check_grasp(&scene, 0, &Gripper::panda(), &g, &CheckConfig::default());
    assert!(r.pass, "expected pass, got {:?} ({})", r.reasons, r.summary());
    assert_eq!(r.contacts.len(), 2);
    for c in &r.contacts {
        // Each finger starts 0.03 from the centre and meets the face at 0.02: travel 0.01.
        assert!((c.travel - 0.01).abs() < 1e-4, "travel {} for {:?}", c.travel, c.finger);
        let sign = if c.finger == GripperBody::LeftFinger { -1.0 } else { 1.0 };
        // Left finger sits at −y of the grasp = −x of the object.
        assert!((c.point.x - sign * 0.02).abs() < 1e-4, "contact {:?} not on the x = {} face", c.point, sign * 0.02);
        assert!(c.point.y.abs() < 1e-4);
        // Finger face covers object z ∈ [−0.01, 0.044]; the cube z ∈ [−0.02, 0.02]: the patch
        // is z ∈ [−0.01, 0.02], centroid 0.005 (up to the ray grid's spacing of 6.75 mm).
        assert!((c.point.z - 0.005).abs() < 0.004, "patch centroid z {}", c.point.z);
        assert!((c.normal - Vec3::X * sign).length() < 1e-4, "normal {:?}", c.normal);
        assert_eq!(c.part, "body");
        assert!(c.on_pad);
    }
    let mu = r.mu_min.expect("two contacts give a friction coefficient");
    assert!(mu < 1e-3, "normals along the contact line need no friction, got μ = {mu}");
    assert_eq!(r.mu_graspnet, Some(0.2));
    assert!((r.closed_width.unwrap() - 0.04).abs() < 1e-4);
    assert!(r.torque_arm.unwrap() < 0.006, "contact line passes near the centre of mass");
    assert!(r.s_base > 0.9, "s_base {}", r.s_base);
}

#[test]
fn finger_cutting_the_box_is_a_collision() {
    let scene = cube_scene();
    let g = top_down(Vec3::ZERO, 0.03, 0.01);
    let r = check_grasp(&scene, 0, &Gripper::panda(), &g, &CheckConfig::default());
    assert!(!r.pass);
    assert!(r.reasons.contains(&Reason::CollisionObject), "reasons {:?}", r.reasons);
    let bodies: Vec<_> = r.collisions.iter().map(|c| c.body).collect();
    assert!(bodies.contains(&GripperBody::LeftFinger) && bodies.contains(&GripperBody::RightFinger), "{bodies:?}");
    assert!(r.collisions.iter().all(|c| c.with == Obstacle::Target { part: "body".into() }));
}

#[test]
fn openings_outside_the_gripper_limits_fail_the_width_check() {
    let scene = cube_scene();
    let wide = top_down(Vec3::ZERO, 0.09, 0.01);
    let r = check_grasp(&scene, 0, &Gripper::panda(), &wide, &CheckConfig::default());
    assert!(r.reasons.contains(&Reason::WidthTooLarge), "0.09 m > Panda's 0.08 m: {:?}", r.reasons);

    let mut g = Gripper::panda();
    g.min_width = 0.05;
    let narrow = top_down(Vec3::ZERO, 0.045, 0.01);
    let r = check_grasp(&scene, 0, &g, &narrow, &CheckConfig::default());
    assert!(r.reasons.contains(&Reason::WidthTooSmall), "{:?}", r.reasons);
    assert!(!r.reasons.contains(&Reason::WidthTooLarge));
}

#[test]
fn grasp_in_mid_air_is_empty() {
    let scene = cube_scene();
    let g = top_down(Vec3::new(0.1, 0.0, 0.0), 0.06, 0.01);
    let r = check_grasp(&scene, 0, &Gripper::panda(), &g, &CheckConfig::default());
    assert_eq!(r.reasons, vec![Reason::Empty]);
    assert!(r.contacts.is_empty());
    assert_eq!(r.s_base, 0.0);
}

#[test]
fn grasp_with_the_box_between_one_finger_and_the_centre_is_single_contact() {
    let scene = cube_scene();
    // GraspNet gripper (opens to 0.1 m): centre at x = 0.025, 0.1 m open. The left finger's
    // inner face starts at x = −0.025 (outside the cube) and meets the x = −0.02 face after
    // 5 mm; the right finger travels from x = 0.075 to the centre and meets nothing.
    let g = top_down(Vec3::new(0.025, 0.0, 0.0), 0.1, 0.01);
    let r = check_grasp(&scene, 0, &Gripper::graspnet(), &g, &CheckConfig::default());
    assert_eq!(r.reasons, vec![Reason::SingleContact], "{}", r.summary());
    assert_eq!(r.contacts.len(), 1);
    assert_eq!(r.contacts[0].finger, GripperBody::LeftFinger);
    assert!((r.contacts[0].travel - 0.005).abs() < 1e-4);
}

#[test]
fn too_deep_top_down_grasp_hits_the_table() {
    let scene = cube_scene();
    // Tips 0.03 below the cube centre = 0.01 below the table top.
    let g = top_down(Vec3::ZERO, 0.06, 0.03);
    let r = check_grasp(&scene, 0, &Gripper::panda(), &g, &CheckConfig::default());
    assert!(r.reasons.contains(&Reason::CollisionTable), "{:?}", r.reasons);
    assert!(!r.reasons.contains(&Reason::CollisionObject));
    // Without a table the same grasp passes.
    let mut no_table = scene.clone();
    no_table.table = None;
    let r = check_grasp(&no_table, 0, &Gripper::panda(), &g, &CheckConfig::default());
    assert!(r.pass, "{:?}", r.reasons);
}

#[test]
fn object_above_the_grasp_blocks_the_approach_corridor() {
    // Target cube on the table; a second cube 2 cm above the target's top, at the height the
    // palm passes through when approaching from above.
    let model = Arc::new(cube(0.02));
    let mut scene = Scene {
        objects: vec![
            SceneObject { model: model.clone(), world_from_object: Pose::from_translation(Vec3::new(0.0, 0.0, 0.02)) },
            SceneObject {
                model,
                world_from_object: Pose::from_translation(Vec3::new(0.0, 0.0, 0.02 + 0.04 + 0.04 + 0.02)),
            },
        ],
        table: Some(Table::default()),
    };
    // Palm bottom at object z = 0.044, top at 0.1024: the upper cube (z ∈ [0.08, 0.12] in the
    // target's frame) overlaps the palm itself.
    let g = top_down(Vec3::ZERO, 0.06, 0.01);
    let r = check_grasp(&scene, 0, &Gripper::panda(), &g, &CheckConfig::default());
    assert!(r.reasons.contains(&Reason::CollisionScene), "{:?}", r.reasons);
    // Raise it above the palm (z ≥ 0.1024 + 0.02 margin): no collision, but it is in the
    // corridor the hand sweeps when it approaches from 5 cm away.
    scene.objects[1].world_from_object = Pose::from_translation(Vec3::new(0.0, 0.0, 0.02 + 0.125 + 0.02));
    let r = check_grasp(&scene, 0, &Gripper::panda(), &g, &CheckConfig::default());
    assert_eq!(r.reasons, vec![Reason::ApproachBlocked], "{}", r.summary());
    assert!(r.approach_blocked_by.iter().all(|c| matches!(c.with, Obstacle::Other { object: 1, .. })));
    // With a 1 cm stand-off the corridor ends below it.
    let cfg = CheckConfig { approach_standoff: 0.01, ..CheckConfig::default() };
    assert!(check_grasp(&scene, 0, &Gripper::panda(), &g, &cfg).pass);
}

/// A prism whose cross-section in the y–z plane is a trapezoid: half width `b` at z = −0.05,
/// `t` at z = 0.03, extruded ±0.01 along x. Its two slanted faces lean inwards by
/// `atan((b − t) / 0.08)`.
fn trapezoid_prism(b: f32, t: f32) -> ObjectModel {
    let (z0, z1, x) = (-0.05, 0.03, 0.01);
    let yz = [(-b, z0), (b, z0), (t, z1), (-t, z1)];
    let mut v = Vec::new();
    for sx in [-x, x] {
        v.extend(yz.iter().map(|&(y, z)| Vec3::new(sx, y, z)));
    }
    let tris = vec![
        [4, 5, 6],
        [4, 6, 7],
        [0, 2, 1],
        [0, 3, 2],
        [0, 1, 5],
        [0, 5, 4],
        [1, 2, 6],
        [1, 6, 5],
        [2, 3, 7],
        [2, 7, 6],
        [3, 0, 4],
        [3, 4, 7],
    ];
    ObjectModel::from_mesh("prism", "body", &Mesh::new(v, tris).unwrap()).unwrap()
}

#[test]
fn slanted_faces_need_the_friction_of_their_slant() {
    // Closing horizontally on faces that lean by θ: the finger tips touch the faces' interior,
    // the normals are tilted by θ from the (horizontal) contact line, so μ_min = tan θ.
    let cfg = CheckConfig { check_approach: false, ..CheckConfig::default() };
    for tan_theta in [0.0_f32, 0.15, 0.3, 0.4] {
        let b = 0.035;
        let prism = trapezoid_prism(b, b - 0.08 * tan_theta);
        let scene = Scene {
            objects: vec![SceneObject { model: Arc::new(prism), world_from_object: Pose::IDENTITY }],
            table: None,
        };
        // Approach from above (−z), closing along y, tips at z = −0.02.
        let pose = pose_from_axes(-Vec3::X, Vec3::Y, -Vec3::Z, Vec3::ZERO);
        let g = Grasp { depth: 0.02, ..Grasp::new(pose, 0.075) };
        let rep = check_grasp(&scene, 0, &Gripper::panda(), &g, &cfg);
        assert_eq!(rep.contacts.len(), 2, "tan θ = {tan_theta}: {}", rep.summary());
        let mu = rep.mu_min.unwrap_or(f32::NAN);
        assert!((mu - tan_theta).abs() < 2e-3, "tan θ = {tan_theta}: μ_min {mu}");
        let half_at_tip = b - (b - (b - 0.08 * tan_theta)) * (0.03 / 0.08);
        for c in &rep.contacts {
            assert!(
                (c.point.y.abs() - half_at_tip).abs() < 2e-3,
                "tan θ = {tan_theta}: contact {:?}, face at |y| = {half_at_tip}",
                c.point
            );
        }
        let listed = [0.2, 0.4, 0.6, 0.8, 1.0, 1.2].into_iter().find(|m: &f32| *m >= tan_theta - 1e-6);
        assert_eq!(rep.mu_graspnet, listed, "tan θ = {tan_theta}");
        assert!(rep.pass, "tan θ = {tan_theta}: {}", rep.summary());
    }
}

#[test]
fn flat_fingers_on_a_sphere_touch_at_the_equator() {
    // Whatever the offset along the approach axis, a flat pad first meets a sphere where the
    // sphere's normal is parallel to the closing axis: an antipodal pair through the centre.
    let r_s = 0.03;
    let scene = Scene {
        objects: vec![SceneObject { model: Arc::new(sphere(r_s)), world_from_object: Pose::IDENTITY }],
        table: None,
    };
    let cfg = CheckConfig { check_approach: false, ..CheckConfig::default() };
    for h in [0.0_f32, 0.005, 0.01] {
        let pose = pose_from_axes(Vec3::Y, Vec3::X, -Vec3::Z, Vec3::new(0.0, 0.0, h));
        let g = Grasp { depth: Gripper::panda().tcp_depth, ..Grasp::new(pose, 0.075) };
        let rep = check_grasp(&scene, 0, &Gripper::panda(), &g, &cfg);
        assert!(rep.pass, "h = {h}: {}", rep.summary());
        for c in &rep.contacts {
            // The patch (surface within 1 mm of the first touch) is a small cap around the
            // equator point; its centroid lies within ~1 mm of it.
            assert!((c.point.abs() - Vec3::new(r_s, 0.0, 0.0)).length() < 2e-3, "h = {h}: {:?}", c.point);
            assert!((c.normal.abs() - Vec3::X).length() < 0.05, "h = {h}: normal {:?}", c.normal);
        }
        assert!(rep.mu_min.unwrap() < 0.05);
    }
}

#[test]
fn summary_counts_every_failed_check() {
    let scene = cube_scene();
    let grasps = [
        top_down(Vec3::ZERO, 0.06, 0.01),               // pass
        top_down(Vec3::ZERO, 0.03, 0.01),               // collision
        top_down(Vec3::new(0.2, 0.0, 0.0), 0.06, 0.01), // empty
        top_down(Vec3::new(0.2, 0.0, 0.0), 0.09, 0.01), // empty + width
    ];
    let reports = check_grasps(&scene, 0, &Gripper::panda(), &grasps, &CheckConfig::default());
    assert_eq!(reports.iter().map(|r| r.index).collect::<Vec<_>>(), vec![0, 1, 2, 3]);
    let s = Summary::of(&reports);
    assert_eq!(s.total, 4);
    assert_eq!(s.passed, 1);
    assert_eq!(s.reason_counts.get(&Reason::Empty), Some(&2));
    assert_eq!(s.reason_counts.get(&Reason::WidthTooLarge), Some(&1));
    assert_eq!(s.reason_counts.get(&Reason::CollisionObject), Some(&1));
}

#[test]
fn nan_grasp_is_reported_not_panicking() {
    let scene = cube_scene();
    let mut g = top_down(Vec3::ZERO, 0.06, 0.01);
    g.pose.translation.x = f32::NAN;
    let r = check_grasp(&scene, 0, &Gripper::panda(), &g, &CheckConfig::default());
    assert_eq!(r.reasons, vec![Reason::InvalidGrasp]);
}
