//! `gtpfa rollout --trajectories`: one trajectory per record in `<stem>.traj.jsonl`, at ~10 Hz,
//! that shows the cube rising under the centred grasp and the fingers at the record's opening;
//! a torn sidecar line is cut on `--resume` and a trajectory on disk is not written twice.
//! Real SAPIEN episodes (PickCube).

mod rollout_support;

use std::collections::BTreeSet;

use gtpfa::episode::EpisodeRecord;
use gtpfa::trajectory::Trajectory;
use rollout_support::*;

#[test]
fn sidecar_follows_the_records_and_resume_cuts_a_torn_line() {
    let dir = tempfile::tempdir().unwrap();
    let cands = write_candidates(
        dir.path(),
        "pick.npy",
        &[top_down([0.0, 0.0, 0.0], [0.0, 1.0, 0.0], 0.06), top_down([0.1, 0.0, 0.0], [0.0, 1.0, 0.0], 0.06)],
    );
    let out = dir.path().join("pick.jsonl");
    let side = dir.path().join("pick.traj.jsonl");
    rollout("pick-cube", &cands, &out, 2, 2, &["--trajectories"]);
    let recs = records(&out);
    assert_eq!(recs.len(), 4, "2 grasps x 2 trials:\n{}", describe(&recs));
    assert!(!std::fs::read_to_string(&out).unwrap().contains("\"frames\""), "the records file holds no trajectory");
    let trajs = trajectories(&side);
    assert_eq!(trajs.len(), recs.len(), "one trajectory per record");
    let keys = |k: Vec<(usize, u32)>| k.into_iter().collect::<BTreeSet<_>>();
    assert_eq!(keys(trajs.iter().map(Trajectory::key).collect()), keys(recs.iter().map(|r| r.key()).collect()));

    for t in &trajs {
        let r = recs.iter().find(|r| r.key() == t.key()).unwrap();
        assert_eq!((t.seed, t.task.as_str()), (r.seed, "pick-cube"));
        assert!((t.hz - 10.0).abs() < 1e-3, "rate {} Hz", t.hz);
        let steps: Vec<u32> = t.frames.iter().map(|f| f.step).collect();
        assert_eq!(steps[0], 0, "a frame at the reset");
        assert_eq!(*steps.last().unwrap(), r.xi.steps, "a frame at the end");
        // 10 Hz at ManiSkill's 20 Hz control: every second step (the last frame may come sooner).
        let gaps: BTreeSet<u32> = steps.windows(2).take(steps.len().saturating_sub(2)).map(|w| w[1] - w[0]).collect();
        assert_eq!(gaps, BTreeSet::from([2]), "grasp {} trial {}: steps {steps:?}", t.grasp_index, t.trial);
        for f in &t.frames {
            assert!((f.t - f.step as f32 * 0.05).abs() < 1e-4, "t {} at step {}", f.t, f.step);
        }
        let x = r.x_g.as_ref().expect("post-grasp features");
        let end = t.frames.last().unwrap();
        if t.grasp_index == 0 && r.success_once {
            // Lifted by 10 cm first (tasks.py's LIFT), then carried to the goal (its height is
            // random, above the table): higher at the end than at the start.
            let (z0, z1) = (t.frames[0].object.p[2], end.object.p[2]);
            let top = t.frames.iter().map(|f| f.object.p[2]).fold(f32::MIN, f32::max);
            assert!(z1 > z0 + 0.005, "trial {}: the cube went from z {z0:.3} to {z1:.3}, not up", t.trial);
            assert!(top > z0 + 0.08, "trial {}: the cube rose only to z {top:.3} from {z0:.3}", t.trial);
            // Held from closing to the end: the fingers stay at the opening the record measured.
            let grasped = r.xi.grasp_step.unwrap();
            let held: Vec<f32> =
                t.frames.iter().filter(|f| f.step > grasped + 10 && f.step < r.xi.steps).map(|f| f.opening).collect();
            assert!(held.len() > 5, "frames while held: {held:?}");
            for o in &held {
                assert!((o - x.finger_opening).abs() < 0.003, "opening {o:.4} vs x_g {:.4}", x.finger_opening);
            }
            // The TCP carried the cube: it ends near it.
            let d = gtpfa::math::Vec3::from(end.tcp.p).distance(gtpfa::math::Vec3::from(end.object.p));
            assert!(d < 0.02, "TCP {d:.3} m from the cube at the end");
        }
        if t.grasp_index == 1 {
            assert!(end.opening < 0.005 && x.finger_opening < 0.005, "closed on air: {:.4}", end.opening);
            let moved = (end.object.p[2] - t.frames[0].object.p[2]).abs();
            assert!(moved < 0.005, "the cube beside the grasp stayed on the table (moved {moved:.4} m)");
        }
    }
    assert!(recs.iter().any(|r| r.grasp_index == 0 && r.success_once), "{}", describe(&recs));

    // A run killed while writing grasp 0's trial 1: its record is gone, its trajectory torn.
    let lines: Vec<String> = std::fs::read_to_string(&out).unwrap().lines().map(str::to_owned).collect();
    let keep: Vec<&String> =
        lines.iter().filter(|l| EpisodeRecord::from_json_line(l, 0).unwrap().key() != (0, 1)).collect();
    assert_eq!(keep.len(), 3);
    std::fs::write(&out, keep.iter().map(|l| format!("{l}\n")).collect::<String>()).unwrap();
    let t01 = trajs.iter().find(|t| t.key() == (0, 1)).unwrap().to_json_line();
    let others: String =
        trajs.iter().filter(|t| t.key() != (0, 1)).map(|t| format!("{}\n", t.to_json_line())).collect();
    std::fs::write(&side, format!("{others}{}", &t01[..t01.len() / 2])).unwrap();
    let o = rollout("pick-cube", &cands, &out, 2, 1, &["--trajectories", "--resume"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("pick.traj.jsonl: line 4: truncated last line ignored"), "{err}");
    let after = trajectories(&side);
    assert_eq!(records(&out).len(), 4);
    assert_eq!(after.len(), 4, "the torn line replaced by the rerun trial's");
    let rerun = after.iter().find(|t| t.key() == (0, 1)).unwrap();
    assert_eq!(rerun.frames.len(), trajs.iter().find(|t| t.key() == (0, 1)).unwrap().frames.len(), "same seed");

    // Killed between trajectory and record: the rerun trial's trajectory is not written twice.
    std::fs::write(&out, keep.iter().map(|l| format!("{l}\n")).collect::<String>()).unwrap();
    rollout("pick-cube", &cands, &out, 2, 1, &["--trajectories", "--resume"]);
    assert_eq!(records(&out).len(), 4);
    assert_eq!(trajectories(&side).len(), 4, "no duplicate (grasp, trial) in the sidecar");

    // Without --resume, a sidecar left by an earlier run is refused.
    std::fs::remove_file(&out).unwrap();
    let o = gtpfa()
        .args(["rollout", "--task", "pick-cube", "--candidates"])
        .arg(&cands)
        .args(["-k", "1", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("pick.traj.jsonl: holds trajectories of an earlier run"), "{err}");
}
