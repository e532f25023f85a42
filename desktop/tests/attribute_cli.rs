//! `gtpfa attribute` on a records file: the result does not depend on the order of the lines
//! (workers finish in any order), routing samples point at the right lines, bad files exit 2.

#![allow(clippy::unwrap_used)]

use std::path::Path;

use assert_cmd::Command;
use gtpfa::attribution::synthetic::pull_tool_run;
use gtpfa::episode::EpisodeRecord;

fn write_jsonl(path: &Path, recs: &[&EpisodeRecord]) {
    let text: String = recs.iter().map(|r| serde_json::to_string(r).unwrap() + "\n").collect();
    std::fs::write(path, text).unwrap();
}

fn attribute(records: &Path, out: &Path) -> std::process::Output {
    Command::cargo_bin("gtpfa")
        .unwrap()
        .args(["attribute", "--epochs-d", "10", "--epochs-e", "10", "--records"])
        .arg(records)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn line_order_does_not_change_the_attribution() {
    let dir = tempfile::tempdir().unwrap();
    let recs = pull_tool_run(24, 5, 11);
    // As one worker would write them, and as two workers finishing in turn would: odd
    // conditions first, each condition's trials backwards.
    let in_order: Vec<&EpisodeRecord> = recs.iter().collect();
    let mut shuffled = in_order.clone();
    shuffled.sort_by_key(|r| (r.grasp_index % 2 == 0, r.grasp_index, std::cmp::Reverse(r.trial)));
    assert_ne!(in_order, shuffled);
    let (a, b) = (dir.path().join("a.jsonl"), dir.path().join("b.jsonl"));
    write_jsonl(&a, &in_order);
    write_jsonl(&b, &shuffled);

    let (out_a, out_b) = (dir.path().join("out-a"), dir.path().join("out-b"));
    for (records, out) in [(&a, &out_a), (&b, &out_b)] {
        let o = attribute(records, out);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert!(String::from_utf8_lossy(&o.stdout).contains("120 records, 24 grasp conditions"));
    }
    let (ma, mb) = (json(&out_a.join("metrics.json")), json(&out_b.join("metrics.json")));
    assert_eq!(ma, mb, "metrics must not depend on the line order");
    assert_eq!(ma["records"], 120);
    assert_eq!(ma["conditions"], 24);

    // The routing's per-sample weights name lines of *their* file; the same (grasp, trial)
    // episodes get the same weights in both.
    let (ra, rb) = (json(&out_a.join("routing.json")), json(&out_b.join("routing.json")));
    assert_eq!(ra["per_grasp"], rb["per_grasp"]);
    let weights = |routing: &serde_json::Value, lines: &[&EpisodeRecord]| {
        let mut w: Vec<(u64, u64, String)> = routing["samples"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| {
                let line = lines[usize::try_from(s["record"].as_u64().unwrap()).unwrap()];
                assert_eq!(s["grasp_index"].as_u64().unwrap(), line.grasp_index as u64);
                assert_eq!(s["trial"].as_u64().unwrap(), u64::from(line.trial));
                assert!(!line.success_at_end, "weights are for failed episodes");
                (line.grasp_index as u64, u64::from(line.trial), s["w_p"].to_string())
            })
            .collect();
        w.sort();
        w
    };
    let (wa, wb) = (weights(&ra, &in_order), weights(&rb, &shuffled));
    assert_eq!(wa.len(), recs.iter().filter(|r| !r.success_at_end).count());
    assert_eq!(wa, wb);
}

#[test]
fn bad_records_exit_2_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let empty = dir.path().join("empty.jsonl");
    std::fs::write(&empty, "").unwrap();
    let garbage = dir.path().join("garbage.jsonl");
    std::fs::write(&garbage, "{\"not\": \"a record\"}\n{}\n").unwrap();
    for f in [&empty, &garbage] {
        let o = attribute(f, &dir.path().join("out"));
        assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(&f.file_name().unwrap().to_string_lossy().into_owned()), "{err}");
    }
    assert!(!dir.path().join("out").join("metrics.json").exists());
}

#[test]
fn bad_settings_exit_2_naming_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    let recs = dir.path().join("r.jsonl");
    std::fs::write(&recs, "").unwrap();
    for (args, needle) in [
        (&["--split", "1.5"][..], "--split"),
        (&["--theta-low", "0.9", "--theta-high", "0.1"], "θ_low"),
        (&["--lr", "NaN"], "--lr"),
        (&["--epochs-d", "0"], "--epochs-d"),
    ] {
        let o = Command::cargo_bin("gtpfa")
            .unwrap()
            .arg("attribute")
            .arg("--records")
            .arg(&recs)
            .args(args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

#[test]
fn filter_with_models_scores_the_risk_head_of_the_folder() {
    use gtpfa::attribution::nn::RiskHead;
    use gtpfa::pipeline::RiskModel as _;
    let dir = tempfile::tempdir().unwrap();
    let recs = pull_tool_run(30, 5, 2);
    let records = dir.path().join("r.jsonl");
    write_jsonl(&records, &recs.iter().collect::<Vec<_>>());
    let models = dir.path().join("models");
    let o = attribute(&records, &models);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let cands = dir.path().join("c.npy");
    let o = Command::cargo_bin("gtpfa")
        .unwrap()
        .args(["sample", "--task", "pull-cube-tool", "-n", "200", "--seed", "3", "-o"])
        .arg(&cands)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report = dir.path().join("report.json");
    let o = Command::cargo_bin("gtpfa")
        .unwrap()
        .args(["filter", "--task", "pull-cube-tool", "--candidates"])
        .arg(&cands)
        .arg("--models")
        .arg(&models)
        .arg("--report")
        .arg(&report)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    // The same head, loaded here, on the same candidates and checks.
    let head = RiskHead::from_bytes(
        &std::fs::read_to_string(models.join("risk.json")).unwrap(),
        &std::fs::read(models.join("risk.safetensors")).unwrap(),
    )
    .unwrap();
    let grasps = gtpfa::io::npy::read_graspnet_npy(&std::fs::read(&cands).unwrap()).unwrap();
    let task = gtpfa::assets::task("pull-cube-tool").unwrap();
    let prior = gtpfa::prior::TaskPrior::builtin("pull-cube-tool", &task.target_object().model).unwrap();
    let gripper = gtpfa::gripper::Gripper::panda();
    let check = gtpfa::check::CheckConfig::default();
    let input = gtpfa::pipeline::FilterInput::new(&task.scene, task.target, &gripper, &prior.compiled, &check);
    let mut f = gtpfa::pipeline::Filtered::default();
    f.check(&input, &grasps);
    f.evaluate_prior(&input, &grasps);
    let r = json(&report);
    let rows = r["candidates"].as_array().unwrap();
    assert_eq!(rows.len(), grasps.len());
    let mut nonzero = 0;
    for row in rows {
        let i = usize::try_from(row["index"].as_u64().unwrap()).unwrap();
        let expect = head.risk(&grasps[i], &f.reports[i], &f.verdicts[i]);
        #[allow(clippy::cast_possible_truncation)]
        let got = row["risk"].as_f64().unwrap() as f32;
        assert!((got - expect).abs() < 1e-4, "candidate {i}: report risk {got} vs head {expect}");
        if got > 0.0 {
            nonzero += 1;
        }
    }
    assert!(nonzero > 0, "every risk is 0");

    // A folder without a risk head is a bad input.
    let empty = dir.path().join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let o = Command::cargo_bin("gtpfa")
        .unwrap()
        .args(["filter", "--task", "pull-cube-tool", "--candidates"])
        .arg(&cands)
        .arg("--models")
        .arg(&empty)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no risk head"));
}
