//! The same rollout run with one worker and with two gives the same records: an episode
//! depends on its seed only, not on which worker ran it or what that worker ran before.
//! Real SAPIEN episodes.

mod rollout_support;

use rollout_support::*;

#[test]
fn one_worker_and_two_workers_write_the_same_records() {
    let dir = tempfile::tempdir().unwrap();
    // Three conditions: with two workers, the second worker's history differs from the first's.
    let cands = write_candidates(
        dir.path(),
        "pick.npy",
        &[
            top_down([0.0, 0.0, 0.0], [0.0, 1.0, 0.0], 0.06),
            top_down([0.005, 0.0, 0.0], [1.0, 0.0, 0.0], 0.06),
            top_down([0.0, 0.008, 0.0], [0.0, 1.0, 0.0], 0.06),
        ],
    );
    let (one, two) = (dir.path().join("one.jsonl"), dir.path().join("two.jsonl"));
    rollout("pick-cube", &cands, &one, 2, 1, &[]);
    rollout("pick-cube", &cands, &two, 2, 2, &[]);
    let key = |mut v: Vec<gtpfa::episode::EpisodeRecord>| {
        v.sort_by_key(gtpfa::episode::EpisodeRecord::key);
        v.into_iter()
            .map(|mut r| {
                r.wall_s = 0.0;
                serde_json::to_string(&r).unwrap()
            })
            .collect::<Vec<_>>()
    };
    let (a, b) = (key(records(&one)), key(records(&two)));
    assert_eq!(a.len(), 6);
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x, y, "the same (grasp, trial) differs between 1 and 2 workers");
    }
}
