//! Every task of the paper has a grasp that succeeds and one that fails for a physical reason.
//! The slow check of the suite: 8 tasks x 2 grasps x K = 2, real SAPIEN episodes.

mod rollout_support;

use gtpfa::grasp::Grasp;
use rollout_support::*;

/// (task, succeeding grasp, failing grasp), in the target object's frame.
fn cases() -> Vec<(&'static str, Grasp, Grasp)> {
    let td = |c: [f32; 3]| top_down(c, [0.0, 1.0, 0.0], 0.07);
    let peg = |x: f32| grasp([x, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0], 0.07);
    vec![
        ("pick-cube", td([0.0, 0.0, 0.0]), td([0.1, 0.0, 0.0])),
        ("stack-cube", td([0.0, 0.0, 0.0]), td([0.0, 0.1, 0.0])),
        ("lift-peg-upright", peg(0.0), peg(-0.1)),
        ("place-sphere", td([0.0, 0.0, 0.0]), td([0.1, 0.0, 0.0])),
        ("push-cube", td([0.0, 0.0, 0.0]), td([0.1, 0.0, 0.0])),
        ("pull-cube", td([0.0, 0.0, 0.0]), td([0.0, 0.1, 0.0])),
        ("pull-cube-tool", td([0.075, 0.0, 0.0]), td([0.075, 0.1, 0.0])),
        ("poke-cube", td([-0.06, 0.0, 0.0]), td([-0.06, 0.1, 0.0])),
    ]
}

#[test]
fn every_task_has_a_succeeding_and_a_physically_failing_grasp() {
    let dir = tempfile::tempdir().unwrap();
    let mut report = String::new();
    for (task, good, bad) in cases() {
        let cands = write_candidates(dir.path(), &format!("{task}.npy"), &[good, bad]);
        let out = dir.path().join(format!("{task}.jsonl"));
        rollout(task, &cands, &out, 2, 2, &[]);
        let recs = records(&out);
        let s = stats(&out);
        report += &format!("{task}:\n{}\n", describe(&recs));
        assert!(s[0].q_end >= 0.5, "{task}: the good grasp never succeeded:\n{report}");
        assert_eq!(s[1].q_once, 0.0, "{task}: the bad grasp succeeded:\n{report}");
        for r in recs.iter().filter(|r| r.grasp_index == 1) {
            let physical = !r.xi.grasped || r.xi.dropped || r.xi.slipped || r.xi.functional_blocked;
            assert!(r.is_ok() && physical, "{task}: trial {} failed without a physical cause:\n{report}", r.trial);
        }
    }
    println!("{report}");
}
