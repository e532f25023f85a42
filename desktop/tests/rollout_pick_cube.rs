//! PickCube: a centred top-down grasp succeeds in most trials; a grasp 10 cm beside the cube
//! never holds it, and the records say so. Real SAPIEN episodes.

mod rollout_support;

use rollout_support::*;

#[test]
fn centred_grasp_succeeds_and_grasp_beside_the_cube_never_holds_it() {
    let dir = tempfile::tempdir().unwrap();
    let cands = write_candidates(
        dir.path(),
        "pick.npy",
        &[top_down([0.0, 0.0, 0.0], [0.0, 1.0, 0.0], 0.06), top_down([0.1, 0.0, 0.0], [0.0, 1.0, 0.0], 0.06)],
    );
    let out = dir.path().join("pick.jsonl");
    rollout("pick-cube", &cands, &out, 4, 2, &[]);
    let recs = records(&out);
    assert_eq!(recs.len(), 8, "2 grasps x 4 trials:\n{}", describe(&recs));
    let s = stats(&out);

    let centred: Vec<_> = recs.iter().filter(|r| r.grasp_index == 0).collect();
    assert!(s[0].q_end >= 0.75, "centred top-down grasp: q_end {} < 0.75:\n{}", s[0].q_end, describe(&recs));
    for r in &centred {
        // Independent of the success flag: the fingers closed on the 4 cm cube, centred.
        let x = r.x_g.as_ref().expect("a closed grasp has post-grasp features");
        assert!(
            (0.035..0.046).contains(&x.finger_opening),
            "trial {}: fingers closed to {:.4} m on a 0.04 m cube",
            r.trial,
            x.finger_opening
        );
        let off = gtpfa::math::Vec3::from(x.tcp_from_object.p).length();
        assert!(off < 0.01, "trial {}: cube {off:.4} m from the TCP after closing", r.trial);
        assert!(
            x.contacts.iter().any(|c| c.link.contains("left")) && x.contacts.iter().any(|c| c.link.contains("right"))
        );
        assert!(x.contacts.iter().all(|c| c.part.as_deref() == Some("body")), "contact parts labelled from the model");
    }

    for r in recs.iter().filter(|r| r.grasp_index == 1) {
        assert!(r.is_ok(), "{}", describe(&recs));
        assert!(!r.xi.grasped && !r.success_once && !r.success_at_end, "grasp beside the cube:\n{}", describe(&recs));
        assert_eq!(r.xi.abort.as_deref(), Some("not_grasped"));
        assert_eq!(r.xi.holding_steps, 0);
        let x = r.x_g.as_ref().unwrap();
        assert!(x.finger_opening < 0.005, "fingers closed on air, opening {:.4}", x.finger_opening);
        assert!(x.contacts.is_empty(), "no finger touches the cube: {:?}", x.contacts);
        assert!(r.xi.goal_error > 0.02, "the cube stayed away from the goal");
    }
    assert_eq!(s[1].grasp_rate, 0.0);

    // Seeds are the documented function of (base seed, row, trial).
    for r in &recs {
        assert_eq!(r.seed, gtpfa::episode::trial_seed(0, r.grasp_index, r.trial));
    }
}
