//! `gtpfa results` on hostile folders: a missing folder, no runs, a summary that is not one, a
//! torn records file and a broken marker pair all exit 2 with the file named; nothing of the
//! document outside the markers is lost. (The happy path runs in CI through
//! `scripts/results.sh --quick`, on real loops.)

#![allow(clippy::unwrap_used)]

use std::path::Path;

use assert_cmd::Command;

fn results(runs: &Path, out: &Path) -> std::process::Output {
    Command::cargo_bin("gtpfa")
        .unwrap()
        .args(["results", "--resamples", "50", "--runs"])
        .arg(runs)
        .arg("--out")
        .arg(out)
        .arg("--plots")
        .arg(out.with_extension("plots"))
        .output()
        .unwrap()
}

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A loop folder with a summary, a selection and evaluation records (one grasp per method).
fn loop_folder(dir: &Path, task: &str) {
    std::fs::create_dir_all(dir.join("eval")).unwrap();
    let summary = serde_json::json!({
        "format": "gtpfa.loop-summary", "task": task, "env_id": "PickCube-v1", "seed": 0,
        "candidates": {"total": 10, "geometry_pass": 5, "keep": 5, "buffer": 0, "drop": 0},
        "iterations": [], "top_k": 1, "eval_trials": 2, "eval_seeds": [5, 6], "methods": [],
        "maniskill_obb": {"row": null, "text": "left out"}
    });
    std::fs::write(dir.join("summary.json"), summary.to_string()).unwrap();
    let sel = serde_json::json!({"methods": [
        {"method": "s_base", "rows": [1]}, {"method": "s_base_prior", "rows": [1]}, {"method": "gtp_fa", "rows": [2]}
    ], "risk_from": null});
    std::fs::write(dir.join("eval/selection.json"), sel.to_string()).unwrap();
    let rec = |row: usize, seed: u64, ok: bool| {
        serde_json::json!({"schema": 1, "task": task, "env_id": "PickCube-v1", "grasp_index": row, "trial": 0,
            "seed": seed, "status": "ok", "success_once": ok, "success_at_end": ok, "wall_s": 1.5})
        .to_string()
    };
    let lines = [rec(1, 5, false), rec(1, 6, true), rec(2, 5, true), rec(2, 6, true)].join("\n") + "\n";
    std::fs::write(dir.join("eval/eval.jsonl"), lines).unwrap();
}

#[test]
fn a_good_folder_gives_the_section_and_bad_ones_exit_2_naming_the_file() {
    let tmp = tempfile::tempdir().unwrap();
    let runs = tmp.path().join("runs");
    let out = tmp.path().join("results.md");

    // No folder at all.
    let o = results(&runs, &out);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("not a folder"), "{}", stderr(&o));
    // A folder without runs.
    std::fs::create_dir_all(&runs).unwrap();
    let o = results(&runs, &out);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("no `gtpfa loop` folder"), "{}", stderr(&o));

    // One good run: its numbers, recomputed here, in the section; the document kept around it.
    loop_folder(&runs.join("pick-cube-s0"), "pick-cube");
    std::fs::write(&out, "# Results\n\nBy hand.\n").unwrap();
    let o = results(&runs, &out);
    assert!(o.status.success(), "{}", stderr(&o));
    let doc = std::fs::read_to_string(&out).unwrap();
    assert!(doc.starts_with("# Results\n\nBy hand.\n"), "{doc}");
    // s_base: 1 of 2 (Wilson [0.09, 0.91]); GTP-FA: 2 of 2 ([0.34, 1.00]); paired difference +0.50.
    assert!(doc.contains("| pick-cube | 1 | 0.50 [0.09, 0.91] (1/2) | 0.50 [0.09, 0.91] (1/2) | 1.00 [0.34, 1.00] (2/2) | — | — | +0.50"), "{doc}");
    assert!(out.with_extension("plots").join("pick-cube.png").is_file());
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("pick-cube (1 seeds): success_at_end s_base 0.50"), "{stdout}");

    // An unfinished run (loop.json, no summary yet) is named and left out.
    std::fs::create_dir_all(runs.join("poke-cube-s0")).unwrap();
    std::fs::write(runs.join("poke-cube-s0/loop.json"), "{}").unwrap();
    let o = results(&runs, &out);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("poke-cube-s0: unfinished"), "{}", stderr(&o));

    // A torn records file (a half-written last line) is read up to the tear; a malformed line
    // in the middle is an error naming the file.
    let eval = runs.join("pick-cube-s0/eval/eval.jsonl");
    let good = std::fs::read_to_string(&eval).unwrap();
    std::fs::write(&eval, format!("{good}{{\"schema\": 1, \"ta")).unwrap();
    assert!(results(&runs, &out).status.success());
    std::fs::write(&eval, format!("{{not json\n{good}")).unwrap();
    let o = results(&runs, &out);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("eval.jsonl"), "{}", stderr(&o));
    std::fs::write(&eval, good).unwrap();

    // A summary that is not one.
    std::fs::write(runs.join("pick-cube-s0/summary.json"), "{\"format\": \"something else\"}").unwrap();
    let o = results(&runs, &out);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("pick-cube-s0/summary.json"), "{}", stderr(&o));
    loop_folder(&runs.join("pick-cube-s0"), "pick-cube");

    // Broken markers: refused, and the document is left as it was.
    let broken = "# Results\n<!-- gtpfa results: end -->\nmine\n";
    std::fs::write(&out, broken).unwrap();
    let o = results(&runs, &out);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("markers"), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(&out).unwrap(), broken);

    // `-` cannot be spliced into.
    let o = Command::cargo_bin("gtpfa")
        .unwrap()
        .args(["results", "--runs"])
        .arg(&runs)
        .args(["--out", "-"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
}
