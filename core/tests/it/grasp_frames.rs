//! Frame conventions: GraspNet and ManiSkill TCP conversions round-trip and mean what they say.

#![allow(clippy::unwrap_used)]

use gtpfa::grasp::Grasp;
use gtpfa::gripper::Gripper;
use gtpfa::math::{Mat3, Pose, Quat, Vec3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random_rotation(rng: &mut ChaCha8Rng) -> Quat {
    // Uniform unit quaternion (Shoemake).
    let (u1, u2, u3): (f32, f32, f32) = (rng.random(), rng.random(), rng.random());
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    let t = std::f32::consts::TAU;
    Quat::from_xyzw(a * (t * u2).sin(), a * (t * u2).cos(), b * (t * u3).sin(), b * (t * u3).cos())
}

#[test]
fn graspnet_round_trip_preserves_every_field() {
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    for i in 0..500 {
        let r = Mat3::from_quat(random_rotation(&mut rng));
        let t = Vec3::new(rng.random(), rng.random(), rng.random());
        let g = Grasp::from_graspnet(&r, t, 0.05, 0.02, 0.03, 0.7, 3, i).unwrap();
        let (r2, t2) = g.to_graspnet();
        let err = (r2 - r).to_cols_array().iter().fold(0.0_f32, |m, v| m.max(v.abs()));
        assert!(err < 1e-5, "row {i}: rotation changed by {err}");
        assert_eq!(t2, t);
        assert_eq!((g.width, g.height, g.depth, g.score, g.object_id), (0.05, 0.02, 0.03, 0.7, 3));
    }
}

#[test]
fn graspnet_axes_map_to_ours() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for i in 0..100 {
        let r = Mat3::from_quat(random_rotation(&mut rng));
        let g = Grasp::from_graspnet(&r, Vec3::ZERO, 0.05, 0.02, 0.02, 1.0, 0, i).unwrap();
        // GraspNet column 0 is the approach, column 1 the closing axis, column 2 the height axis.
        assert!((g.approach() - r.x_axis).length() < 1e-5);
        assert!((g.closing_axis() - r.y_axis).length() < 1e-5);
        // Our x = y × z, GraspNet z = x × y, so ours is minus theirs.
        assert!((g.binormal() + r.z_axis).length() < 1e-5);
    }
}

#[test]
fn graspnet_import_rejects_reflections_and_skew() {
    let reflect = Mat3::from_cols(Vec3::X, Vec3::Y, -Vec3::Z);
    let e = Grasp::from_graspnet(&reflect, Vec3::ZERO, 0.05, 0.02, 0.02, 1.0, 0, 12).unwrap_err().to_string();
    assert!(e.contains("row 12") && e.contains("rotation") && e.contains("reflection"), "{e}");
    let skew = Mat3::from_cols(Vec3::X, Vec3::new(0.3, 1.0, 0.0), Vec3::Z);
    let e = Grasp::from_graspnet(&skew, Vec3::ZERO, 0.05, 0.02, 0.02, 1.0, 0, 3).unwrap_err().to_string();
    assert!(e.contains("row 3") && e.contains("not a rotation"), "{e}");
    let e = Grasp::from_graspnet(&Mat3::IDENTITY, Vec3::ZERO, -0.01, 0.02, 0.02, 1.0, 0, 5).unwrap_err().to_string();
    assert!(e.contains("row 5") && e.contains("width") && e.contains("negative"), "{e}");
    let e = Grasp::from_graspnet(&Mat3::IDENTITY, Vec3::new(f32::NAN, 0.0, 0.0), 0.01, 0.02, 0.02, 1.0, 0, 9)
        .unwrap_err()
        .to_string();
    assert!(e.contains("row 9") && e.contains("translation"), "{e}");
}

#[test]
fn maniskill_tcp_round_trip_and_finger_tips() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let panda = Gripper::panda();
    for _ in 0..100 {
        let tcp = Pose::from_parts(Vec3::new(rng.random(), rng.random(), rng.random()), random_rotation(&mut rng));
        let g = Grasp::from_maniskill_tcp(tcp, 0.04, panda.tcp_depth);
        assert_eq!(g.to_maniskill_tcp(), tcp);
        // TCP z is the approach, y the closing axis.
        assert!((g.approach() - tcp.rotation * Vec3::Z).length() < 1e-6);
        assert!((g.closing_axis() - tcp.rotation * Vec3::Y).length() < 1e-6);
        // The finger tips sit `tcp_depth` beyond the TCP: the pad (18.5 mm) is centred on it.
        let boxes = panda.boxes(g.width, g.depth);
        let tip_z = boxes[0].pose.translation.z + boxes[0].half_extents.z;
        assert!((tip_z - panda.pad_length() / 2.0).abs() < 1e-6);
    }
}

#[test]
fn hand_frame_to_tcp_matches_maniskill_offset() {
    // ManiSkill's Panda TCP is 0.1034 m along the hand z axis; the hand body is 58.4 mm deep and
    // the fingers start at its front face, so the palm's back face is 0.1034 m behind the TCP.
    let panda = Gripper::panda();
    let boxes = panda.boxes(0.08, panda.tcp_depth);
    let palm = boxes.iter().find(|b| b.body == gtpfa::gripper::GripperBody::Palm).unwrap();
    let back = palm.pose.translation.z - palm.half_extents.z;
    assert!((back + 0.1034).abs() < 2e-3, "palm back face at {back}, expected ≈ −0.1034");
}

#[test]
fn transformed_grasp_composes_on_the_left() {
    let object_from_grasp = Pose::from_translation(Vec3::new(0.1, 0.0, 0.0));
    let world_from_object =
        Pose::from_parts(Vec3::new(0.0, 0.0, 0.5), Quat::from_rotation_z(std::f32::consts::FRAC_PI_2));
    let g = Grasp::new(object_from_grasp, 0.05).transformed(&world_from_object);
    assert!((g.centre() - Vec3::new(0.0, 0.1, 0.5)).length() < 1e-6, "{:?}", g.centre());
}
