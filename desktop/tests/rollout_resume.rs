//! Nothing is lost: a killed run resumes with exactly the missing records; a torn last line is
//! ignored with a warning; a worker that crashes or hangs is restarted, its condition retried
//! once and then recorded as failed. Real SAPIEN episodes.

mod rollout_support;

use std::collections::BTreeSet;
use std::time::{Duration, Instant};

use rollout_support::*;

#[test]
fn killed_run_resumes_with_exactly_the_missing_records() {
    require_simulator();
    let dir = tempfile::tempdir().unwrap();
    let cands = write_candidates(
        dir.path(),
        "c.npy",
        &[top_down([0.0, 0.0, 0.0], [0.0, 1.0, 0.0], 0.06), top_down([0.0, 0.1, 0.0], [0.0, 1.0, 0.0], 0.06)],
    );
    let out = dir.path().join("r.jsonl");
    let mut child = gtpfa()
        .args(["rollout", "--task", "pick-cube", "--candidates"])
        .arg(&cands)
        .args(["-k", "3", "--workers", "1", "--out"])
        .arg(&out)
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // Kill the driver (and so its worker's pipes) once two records are on disk.
    let t0 = Instant::now();
    loop {
        let n = std::fs::read_to_string(&out).map(|s| s.lines().count()).unwrap_or(0);
        if n >= 2 {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(240), "no records after 240 s");
        assert!(child.try_wait().unwrap().is_none(), "the run ended before it was killed");
        std::thread::sleep(Duration::from_millis(100));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let before = records(&out);
    assert!(before.len() >= 2 && before.len() < 6, "{} records before the kill", before.len());
    // A torn write: half a record without its newline.
    let first = std::fs::read_to_string(&out).unwrap();
    let torn = &first.lines().next().unwrap()[..40];
    std::fs::write(&out, format!("{first}{torn}")).unwrap();

    // Without --resume the file is refused (exit 2), not overwritten.
    let o = gtpfa()
        .args(["rollout", "--task", "pick-cube", "--candidates"])
        .arg(&cands)
        .args(["-k", "3", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--resume"));

    let o = rollout("pick-cube", &cands, &out, 3, 2, &["--resume"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("truncated last line"), "a warning names the torn line:\n{err}");
    let after = records(&out);
    let keys: Vec<_> = after.iter().map(gtpfa::episode::EpisodeRecord::key).collect();
    let unique: BTreeSet<_> = keys.iter().copied().collect();
    assert_eq!(keys.len(), unique.len(), "duplicates: {keys:?}");
    assert_eq!(unique, (0..2).flat_map(|g| (0..3).map(move |t| (g, t))).collect(), "every (grasp, trial) once");
    assert_eq!(&after[..before.len()], &before[..], "records on disk are kept as they were");
    assert_eq!(after.len() - before.len(), 6 - before.len(), "exactly the missing records were run");

    // A second resume has nothing to do.
    let o = rollout("pick-cube", &cands, &out, 3, 1, &["--resume"]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("0 to run"));
    assert_eq!(records(&out).len(), 6);
}

#[test]
fn crashed_and_hung_workers_are_restarted_and_the_condition_recorded_as_failed() {
    let dir = tempfile::tempdir().unwrap();
    let cands = write_candidates(dir.path(), "c.npy", &[top_down([0.0, 0.0, 0.0], [0.0, 1.0, 0.0], 0.06)]);
    for (kind, extra) in [("crash", vec![]), ("hang", vec!["--timeout-s", "8"])] {
        let out = dir.path().join(format!("{kind}.jsonl"));
        let mut args = vec!["--set", "fault_trial=1"];
        let fk = format!("fault_kind={kind}");
        args.extend(["--set", fk.as_str()]);
        args.extend(extra.iter().copied());
        let o = rollout("pick-cube", &cands, &out, 3, 1, &args);
        let err = String::from_utf8_lossy(&o.stderr);
        let recs = records(&out);
        assert_eq!(recs.len(), 3, "{kind}: every trial has a record:\n{}\n{err}", describe(&recs));
        let bad: Vec<_> = recs.iter().filter(|r| !r.is_ok()).collect();
        assert_eq!(bad.len(), 1, "{kind}: only the faulty trial fails:\n{}", describe(&recs));
        assert_eq!(bad[0].trial, 1);
        let why = bad[0].error.as_deref().unwrap();
        let expect = if kind == "crash" { "crashed" } else { "hung" };
        assert!(why.contains(expect) && why.contains("twice"), "{kind}: reason `{why}`");
        assert!(err.contains("retrying grasp 0"), "{kind}: the condition is retried once:\n{err}");
        let stats = stats(&out);
        assert_eq!((stats[0].n, stats[0].n_errors), (2, 1), "error records are not trials");
    }
}

#[test]
fn missing_python_is_a_clear_bad_input_error() {
    let dir = tempfile::tempdir().unwrap();
    let cands = write_candidates(dir.path(), "c.npy", &[top_down([0.0, 0.0, 0.0], [0.0, 1.0, 0.0], 0.06)]);
    let o = gtpfa()
        .args(["rollout", "--task", "pick-cube", "--candidates"])
        .arg(&cands)
        .args(["-k", "1", "--python", "/nonexistent/python3", "--out"])
        .arg(dir.path().join("x.jsonl"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("install.sh") && err.contains("bookworm-backports"), "says how to install:\n{err}");

    // A Python without ManiSkill: the system interpreter (when there is one).
    if !std::path::Path::new("/usr/bin/python3").exists() {
        return;
    }
    let o = gtpfa()
        .args(["rollout", "--task", "pick-cube", "--candidates"])
        .arg(&cands)
        .args(["-k", "1", "--python", "/usr/bin/python3", "--out"])
        .arg(dir.path().join("y.jsonl"))
        .env("PYTHONNOUSERSITE", "1")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("lacks ManiSkill3") && err.contains("install.sh"), "{err}");
}
