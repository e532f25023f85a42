//! Grasp location matters through physics: on PullCubeTool a grasp on the middle of the handle
//! succeeds clearly more often than one on the hook; on LiftPegUpright a grasp near an end slips
//! or drops more often than a central one. Real SAPIEN episodes.

mod rollout_support;

use rollout_support::*;

#[test]
fn pull_cube_tool_handle_middle_beats_hook() {
    let dir = tempfile::tempdir().unwrap();
    // The tool's frame: handle along +x from the origin (x in [0, 0.15]), hook at x in
    // [0.15, 0.2] sticking out towards +y. Top-down grasps; the handle is closed across (y),
    // the hook across its 5 cm (x).
    let cands = write_candidates(
        dir.path(),
        "tool.npy",
        &[top_down([0.075, 0.0, 0.0], [0.0, 1.0, 0.0], 0.07), top_down([0.175, 0.0625, 0.0], [1.0, 0.0, 0.0], 0.07)],
    );
    let out = dir.path().join("tool.jsonl");
    rollout("pull-cube-tool", &cands, &out, 5, 2, &[]);
    let recs = records(&out);
    let s = stats(&out);
    assert_eq!((s[0].n, s[1].n), (5, 5), "{}", describe(&recs));
    assert!(
        s[0].q_end >= 0.6 && s[0].q_end >= s[1].q_end + 0.4,
        "handle middle q_end {} should clearly beat hook q_end {}:\n{}",
        s[0].q_end,
        s[1].q_end,
        describe(&recs)
    );
    // Independently of success: fingers on the hook are on the tool's functional part.
    assert_eq!(s[1].functional_blocked_rate, 1.0, "{}", describe(&recs));
    assert_eq!(s[0].functional_blocked_rate, 0.0, "{}", describe(&recs));
    for r in recs.iter().filter(|r| r.grasp_index == 1) {
        let parts: Vec<_> = r.x_g.as_ref().unwrap().contacts.iter().filter_map(|c| c.part.clone()).collect();
        assert!(parts.iter().any(|p| p == "hook"), "hook grasp contacts on {parts:?}");
    }
}

#[test]
fn lift_peg_upright_near_end_grasp_slips_more_than_central() {
    let dir = tempfile::tempdir().unwrap();
    // The peg's frame is turned +90 deg about x (ManiSkill's reset): object -y is world up...
    // so world down (the top-down approach) is object -y and world y (closing) is object -z.
    let peg = |x: f32| grasp([x, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0], 0.07);
    let cands = write_candidates(dir.path(), "peg.npy", &[peg(0.0), peg(-0.1)]);
    let out = dir.path().join("peg.jsonl");
    rollout("lift-peg-upright", &cands, &out, 3, 2, &[]);
    let recs = records(&out);
    let s = stats(&out);
    let unstable = |i: usize| s[i].slip_rate.max(s[i].drop_rate);
    assert!(
        unstable(1) > unstable(0),
        "near-end slip/drop {} should exceed central {}:\n{}",
        unstable(1),
        unstable(0),
        describe(&recs)
    );
    assert!(s[0].q_end >= s[1].q_end, "central q_end {} < near-end {}", s[0].q_end, s[1].q_end);
    // The in-hand rotation of a slipping near-end grasp is large (the peg pivots in the fingers).
    let max_rot = recs.iter().filter(|r| r.grasp_index == 1).map(|r| r.xi.max_slip_rad).fold(0.0, f32::max);
    assert!(max_rot > 0.15, "near-end grasp: largest in-hand rotation {max_rot} rad");
}
