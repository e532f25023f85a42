//! `gtpfa loop` end to end on real SAPIEN episodes, tiny: one iteration, a small pool, two
//! evaluation grasps per method. The report's numbers are recomputed from the files it wrote;
//! the methods share their trial seeds; a rerun resumes without new episodes; bad settings
//! exit with 2.
#![allow(clippy::unwrap_used)]

mod rollout_support;

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use rollout_support::*;
use serde_json::Value;

fn json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())))
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn run_loop(out: &Path, workers: u32) -> std::process::Output {
    require_simulator();
    let o = gtpfa()
        .args(["loop", "--task", "pull-cube-tool", "--iters", "1", "--candidates", "2000", "--pool", "4", "-k", "2"])
        .args(["--top-k", "2", "--eval-trials", "2", "--epochs-d", "5", "--epochs-e", "5", "--out"])
        .arg(out)
        .args(["--workers", &workers.to_string()])
        .output()
        .unwrap();
    assert!(o.status.success(), "gtpfa loop failed ({}):\n{}", o.status, String::from_utf8_lossy(&o.stderr));
    o
}

fn rate(recs: &[&gtpfa::episode::EpisodeRecord], f: impl Fn(&gtpfa::episode::EpisodeRecord) -> bool) -> Option<f64> {
    let ok: Vec<_> = recs.iter().filter(|r| r.is_ok()).collect();
    (!ok.is_empty()).then(|| ok.iter().filter(|r| f(r)).count() as f64 / ok.len() as f64)
}

fn fmt(v: Option<f64>) -> String {
    v.map_or("—".into(), |v| format!("{v:.3}"))
}

/// Decodes a PNG; returns (width, height, pixels that are not pure grey).
fn png_colour(path: &Path) -> (u32, u32, usize) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut r = png::Decoder::new(std::io::Cursor::new(bytes)).read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size().unwrap()];
    let info = r.next_frame(&mut buf).unwrap();
    let px = &buf[..info.buffer_size()];
    let step = info.color_type.samples();
    let coloured = px.chunks(step).filter(|p| !(p[0] == p[1] && p[1] == p[2])).count();
    (info.width, info.height, coloured)
}

#[test]
fn loop_runs_end_to_end_reports_recomputable_numbers_and_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("loop");
    let first = run_loop(&out, 2);
    let err = String::from_utf8_lossy(&first.stderr);
    for stage in [
        "sample candidates",
        "geometry checks",
        "grasp pool",
        "rollouts",
        "weak labels",
        "re-score",
        "select top 2",
        "evaluation rollouts",
        "ManiSkill's solution through its own code",
        "report",
    ] {
        assert!(err.contains(stage), "a progress line for `{stage}`:\n{err}");
    }

    // Files of every stage.
    for f in [
        "loop.json",
        "candidates.npy",
        "check.json",
        "iter-0/pool.json",
        "iter-0/pool.jsonl",
        "eval/selection.json",
        "eval/eval.jsonl",
        "eval/solution.jsonl",
        "summary.json",
        "report.md",
        "plots/success.png",
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    let summary = json(&out.join("summary.json"));
    let selection = json(&out.join("eval/selection.json"));

    // The pool file holds the pool's K trials per grasp.
    let pool: Vec<usize> = json(&out.join("iter-0/pool.json"))["rows"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap() as usize)
        .collect();
    assert_eq!(pool.len(), 4);
    let pool_recs = records(&out.join("iter-0/pool.jsonl"));
    assert_eq!(pool_recs.len(), 8);
    assert_eq!(pool_recs.iter().map(|r| r.grasp_index).collect::<BTreeSet<_>>(), pool.iter().copied().collect());

    // Success per method recomputed from the evaluation records and the selection.
    let eval = records(&out.join("eval/eval.jsonl"));
    let methods = selection["methods"].as_array().unwrap();
    assert_eq!(methods.len(), 4, "s_base, s_base + prior, GTP-FA and ManiSkill's OBB grasp");

    // ManiSkill's grasp of the L-tool: one extra evaluation row after the candidates, in the
    // tool's frame 2 cm from its origin along the handle, approaching straight down.
    let n_candidates = json(&out.join("check.json")).as_array().unwrap().len();
    let obb = &methods[3];
    assert_eq!(obb["method"], "maniskill_obb");
    assert_eq!(obb["rows"], serde_json::json!([n_candidates]));
    let g = &json(&out.join("eval/obb_grasp.json"))["grasp"]["grasp"];
    let grasp: gtpfa::grasp::Grasp = serde_json::from_value(g.clone()).unwrap();
    assert!((grasp.pose.translation.length() - 0.02).abs() < 1e-4, "{g}");
    assert!((grasp.approach() - gtpfa::math::Vec3::NEG_Z).length() < 1e-4, "{g}");
    assert!(report.contains("ManiSkill OBB: ManiSkill PullCubeToolEnv motion-planning solution"), "{report}");
    let mut seeds_per_method = Vec::new();
    for (m, s) in methods.iter().zip(summary["methods"].as_array().unwrap()) {
        assert_eq!(m["method"], s["method"]);
        let rows: BTreeSet<usize> =
            m["rows"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap() as usize).collect();
        assert!(!rows.is_empty() && rows.len() <= 2, "{m}");
        let mine: Vec<_> = eval.iter().filter(|r| rows.contains(&r.grasp_index)).collect();
        // ManiSkill's OBB grasp, a reference, has top-k × eval-trials trials (as many episodes as
        // a method); its first 2 are the shared seeds.
        let trials = if m["method"] == "maniskill_obb" { 4 } else { 2 };
        assert_eq!(mine.len(), rows.len() * trials, "every selected grasp has its {trials} trials");
        let once = rate(&mine, |r| r.success_once);
        let end = rate(&mine, |r| r.success_at_end);
        assert_eq!(s["success_once"].as_f64(), once, "{m}");
        assert_eq!(s["success_at_end"].as_f64(), end, "{m}");
        let name = match m["method"].as_str().unwrap() {
            "s_base" => "s_base",
            "s_base_prior" => "s_base + prior",
            "maniskill_obb" => "ManiSkill OBB",
            _ => "GTP-FA",
        };
        let rows_txt: Vec<String> = m["rows"].as_array().unwrap().iter().map(ToString::to_string).collect();
        let line = format!("| {name} | {} | {} | {} | {} |", rows_txt.join(", "), mine.len(), fmt(once), fmt(end));
        assert!(report.contains(&line), "report has `{line}`:\n{report}");
        // Paired: every grasp ran trial t on the same seed, for every method.
        let by_trial: BTreeMap<u32, BTreeSet<u64>> = mine.iter().fold(BTreeMap::new(), |mut acc, r| {
            acc.entry(r.trial).or_default().insert(r.seed);
            acc
        });
        assert!(by_trial.values().all(|s| s.len() == 1), "one seed per trial: {by_trial:?}");
        seeds_per_method.push(by_trial.into_iter().filter(|(t, _)| *t < 2).collect::<BTreeMap<_, _>>());
    }
    assert!(seeds_per_method.windows(2).all(|w| w[0] == w[1]), "the four methods used the same seeds");
    let eval_seeds: Vec<u64> = summary["eval_seeds"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap()).collect();
    assert_eq!(seeds_per_method[0].values().map(|s| *s.iter().next().unwrap()).collect::<Vec<_>>(), eval_seeds);

    // ManiSkill's own solution: run through its own code on the same trial seeds, a fifth
    // method without a grasp row, its rate recomputed from its records.
    let mut sol = records(&out.join("eval/solution.jsonl"));
    sol.sort_by_key(|r| r.trial);
    assert_eq!(sol.len(), 4, "top-k × eval-trials episodes");
    assert_eq!(sol.iter().take(2).map(|r| r.seed).collect::<Vec<_>>(), eval_seeds, "the evaluation's seeds first");
    assert!(sol.iter().all(|r| r.is_ok() && r.x_g.is_none()), "solution episodes have outcomes and no x_g");
    let s5 = &summary["methods"][4];
    assert_eq!(s5["method"], "maniskill_solution");
    assert_eq!(s5["rows"], serde_json::json!([]));
    let sol_refs: Vec<_> = sol.iter().collect();
    assert_eq!(s5["success_at_end"].as_f64(), rate(&sol_refs, |r| r.success_at_end));
    let line = format!(
        "| ManiSkill solution | its own | 4 | {} | {} |",
        fmt(rate(&sol_refs, |r| r.success_once)),
        fmt(rate(&sol_refs, |r| r.success_at_end))
    );
    assert!(report.contains(&line), "report has `{line}`:\n{report}");

    // Attribution: either its metrics are in the report as in metrics.json, or the report says why not.
    let it = &summary["iterations"][0];
    if it["attribution"].is_null() {
        assert!(report.contains("attribution skipped"), "{report}");
        assert!(out.join("iter-0/attribution/skipped.json").exists());
    } else {
        let m = json(&out.join("iter-0/attribution/metrics.json"));
        for sp in m["splits"].as_array().unwrap() {
            let f = |k: &str| format!("{:.3}", sp[k]["macro_f1"].as_f64().unwrap());
            let row = format!(
                "| {} | {} | {} | {} | {} | {} | {} |",
                sp["split"].as_str().unwrap(),
                sp["n_train"],
                sp["n_test"],
                f("d_only"),
                f("e_only"),
                f("fused_switch_g2p_top2"),
                f("fused_linear_all")
            );
            assert!(report.contains(&row), "report has `{row}`");
        }
        if let Some(ece) = m["risk_reliability"]["ece"].as_f64() {
            assert!(report.contains(&format!("ECE {ece:.3}")), "report has the ECE");
            let (w, h, c) = png_colour(&out.join("plots/reliability.png"));
            assert!(w > 100 && h > 100 && c > 100, "reliability plot is drawn");
        }
    }
    let (w, h, c) = png_colour(&out.join("plots/success.png"));
    assert!(w > 100 && h > 100 && c > 1000, "success plot is not blank ({c} coloured pixels)");
    assert!(report.contains("](plots/success.png)"));

    // A rerun with the same settings resumes: no new episodes, the same numbers.
    let n_pool = std::fs::read_to_string(out.join("iter-0/pool.jsonl")).unwrap().lines().count();
    let n_eval = std::fs::read_to_string(out.join("eval/eval.jsonl")).unwrap().lines().count();
    let again = run_loop(&out, 1);
    let err = String::from_utf8_lossy(&again.stderr);
    assert!(err.contains("0 to run") && !err.contains(" 1 to run"), "nothing re-run:\n{err}");
    assert_eq!(std::fs::read_to_string(out.join("iter-0/pool.jsonl")).unwrap().lines().count(), n_pool);
    assert_eq!(std::fs::read_to_string(out.join("eval/eval.jsonl")).unwrap().lines().count(), n_eval);
    assert_eq!(json(&out.join("summary.json")), summary, "same numbers after the rerun");

    // Other settings in the same folder: refused with exit 2, naming what changed.
    let o = gtpfa()
        .args(["loop", "--task", "pull-cube-tool", "--iters", "1", "--candidates", "2000", "--pool", "3", "-k", "2"])
        .args(["--top-k", "2", "--eval-trials", "2", "--epochs-d", "5", "--epochs-e", "5", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("pool 4 → 3"), "{err}");
}

#[test]
fn bad_loop_input_exits_with_2() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x");
    for (args, needle) in [
        (&["--task", "no-such-task"][..], "no-such-task"),
        (&["--iters", "0"], "--iters"),
        (&["--beta=-1"], "--beta"),
        (&["--theta-low", "0.9", "--theta-high", "0.1"], "θ_low"),
        (&["--pool", "many"], "--pool"),
    ] {
        let o = gtpfa().arg("loop").args(args).arg("--out").arg(&out).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
    assert!(!out.join("loop.json").exists(), "nothing written for bad settings");
}
