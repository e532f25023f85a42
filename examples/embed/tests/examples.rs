//! The embedding examples as programs: good input ranks or writes, bad input exits 2 with a
//! message naming the file. (The whole chain synthetic records → `gtpfa attribute` →
//! `diagnose_records` runs in scripts/test.sh, which has the CLI at hand.)

use std::path::PathBuf;
use std::process::{Command, Output};

use gtpfa::gripper::Gripper;
use gtpfa::sampler::AntipodalSampler;

fn tmp(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("gtpfa-embed");
    std::fs::create_dir_all(&dir).expect("cannot create the test folder");
    dir.join(name)
}

fn run(bin: &str, args: &[&str]) -> Output {
    Command::new(bin).args(args).output().expect("cannot run the example")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

#[test]
fn rank_graspnet_ranks_a_sampled_file() {
    let task = gtpfa::assets::task("pull-cube-tool").unwrap();
    let grasps = AntipodalSampler::new(&task.target_object().model, &Gripper::panda()).sample(120, 3);
    let path = tmp("cands.npy");
    std::fs::write(&path, gtpfa::io::npy::write_graspnet_npy(&grasps)).unwrap();

    let o = run(env!("CARGO_BIN_EXE_rank_graspnet"), &[path.to_str().unwrap(), "--top", "5"]);
    let out = text(&o.stdout);
    assert!(o.status.success(), "{out}{}", text(&o.stderr));
    assert!(out.starts_with("120 candidates of"), "{out}");
    // The four buckets add up to the candidates.
    let counts = out.lines().find_map(|l| l.strip_prefix("counts: ")).unwrap();
    let sum: usize = counts.split(", ").map(|kv| kv.rsplit(' ').next().unwrap().parse::<usize>().unwrap()).sum();
    assert_eq!(sum, 120, "{counts}");
    let rows: Vec<&str> = out.lines().filter(|l| l.starts_with('#')).collect();
    assert!(!rows.is_empty() && rows.len() <= 5, "{out}");
    assert!(rows.iter().all(|r| r.ends_with("keep") || r.ends_with("buffer")), "only eligible candidates rank: {out}");
    assert!(out.contains("g* = candidate "), "{out}");
}

#[test]
fn rank_graspnet_refuses_bad_files() {
    let bad = tmp("bad.npy");
    std::fs::write(&bad, b"\x93NUMPY\x01\x00garbage").unwrap();
    let o = run(env!("CARGO_BIN_EXE_rank_graspnet"), &[bad.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let err = text(&o.stderr);
    assert!(err.contains("bad.npy: bad GraspNet .npy"), "{err}");

    let o = run(env!("CARGO_BIN_EXE_rank_graspnet"), &["/nonexistent/cands.npy"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("/nonexistent/cands.npy: cannot read"), "{}", text(&o.stderr));

    let o = run(env!("CARGO_BIN_EXE_rank_graspnet"), &[]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("usage: rank_graspnet"), "{}", text(&o.stderr));
}

#[test]
fn synthetic_records_round_trip_and_diagnose_needs_models() {
    let recs = tmp("synth.jsonl");
    let o =
        run(env!("CARGO_BIN_EXE_synthetic_records"), &[recs.to_str().unwrap(), "--conditions", "6", "--trials", "3"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let file = gtpfa::episode::parse_records(&std::fs::read_to_string(&recs).unwrap()).unwrap();
    assert_eq!(file.records, gtpfa::attribution::synthetic::pull_tool_run(6, 3, 0));

    let models = tmp("no-models");
    let o = run(env!("CARGO_BIN_EXE_diagnose_records"), &[models.to_str().unwrap(), recs.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let err = text(&o.stderr);
    assert!(err.contains("d.json: cannot read") && err.contains("gtpfa attribute"), "{err}");
}
