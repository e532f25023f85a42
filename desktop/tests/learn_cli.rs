//! The learned post-grasp policy and `gtpfa learn` on real SAPIEN episodes, tiny: the worker's
//! NumPy forward pass against candle's, a small ablation end to end (every planning side's
//! starts and weights recomputed from the files it wrote), a rerun that resumes, and bad
//! policies and demonstrations refused with exit 2.
#![allow(clippy::unwrap_used)]

mod rollout_support;

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;

use gtpfa::attribution::features::Normaliser;
use gtpfa::io::npz::{NpyValue, Npz};
use gtpfa::policy::net::{Policy, PolicyConfig};
use rollout_support::*;
use serde_json::Value;

fn json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())))
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn python() -> PathBuf {
    require_simulator();
    std::env::var_os("GTPFA_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../.venv-sapien/bin/python"))
}

/// A seeded pseudo-random number in [−1, 1).
fn noise(i: usize) -> f32 {
    let x = (i as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15).rotate_left(17) ^ 0x5555;
    (x % 20_000) as f32 / 10_000.0 - 1.0
}

fn save(dir: &Path, name: &str, p: &Policy) -> PathBuf {
    let json = dir.join(format!("{name}.json"));
    std::fs::write(dir.join(format!("{name}.safetensors")), p.to_safetensors().unwrap()).unwrap();
    std::fs::write(&json, p.config_json().unwrap()).unwrap();
    json
}

#[test]
fn worker_forward_pass_gives_candles_numbers() {
    let dir = tempfile::tempdir().unwrap();
    let (f, a) = (58, 7);
    let mut cfg = PolicyConfig::new("pull-cube-tool", "PullCubeTool-v1", f, a, vec![32, 16], 40);
    cfg.input_norm =
        Normaliser { mean: (0..f).map(noise).collect(), std: (0..f).map(|i| 0.5 + noise(i + 99).abs()).collect() };
    cfg.action_norm = Normaliser {
        mean: (0..a).map(|i| noise(i + 7)).collect(),
        std: (0..a).map(|i| 0.1 + noise(i + 3).abs()).collect(),
    };
    let policy = Policy::init(cfg, 3).unwrap();
    let path = save(dir.path(), "p", &policy);
    let rows: Vec<Vec<f32>> = (0..5).map(|r| (0..f).map(|k| 3.0 * noise(r * 1000 + k)).collect()).collect();
    let candle = policy.act(&rows).unwrap();
    let script = "import json, sys\nimport numpy as np\nfrom gtpfa_sapien.policy import load\n\
                  p = load(sys.argv[1])\nx = np.array(json.loads(sys.argv[2]), dtype=np.float32)\n\
                  print(json.dumps(p.forward(x).astype(float).tolist()))";
    let o = Command::new(python())
        .env("PYTHONPATH", Path::new(env!("CARGO_MANIFEST_DIR")).join("sapien"))
        .args(["-c", script])
        .arg(&path)
        .arg(serde_json::to_string(&rows).unwrap())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let numpy: Vec<Vec<f64>> = serde_json::from_slice(&o.stdout).unwrap();
    let mut worst = 0.0f64;
    for (c, n) in candle.iter().zip(&numpy) {
        assert_eq!(c.len(), n.len());
        for (x, y) in c.iter().zip(n) {
            worst = worst.max((f64::from(*x) - y).abs() / (1.0 + y.abs()));
        }
    }
    assert!(worst < 1e-5, "candle and the worker differ by {worst}");
}

#[test]
fn rollouts_refuse_a_policy_of_another_task_or_a_broken_one() {
    let dir = tempfile::tempdir().unwrap();
    let p = Policy::init(PolicyConfig::new("pick-cube", "PickCube-v1", 4, 7, vec![4], 5), 0).unwrap();
    let other = save(dir.path(), "pick", &p);
    let cands = write_candidates(dir.path(), "c.npy", &[top_down([0.0, 0.0, 0.0], [0.0, 1.0, 0.0], 0.06)]);
    let run = |policy: &Path| {
        gtpfa()
            .args(["rollout", "--task", "pull-cube-tool", "--candidates"])
            .arg(&cands)
            .args(["-k", "1", "--workers", "1", "--set"])
            .arg(format!("policy={}", policy.display()))
            .arg("--out")
            .arg(dir.path().join("r.jsonl"))
            .output()
            .unwrap()
    };
    let o = run(&other);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("PickCube-v1") && err.contains("PullCubeTool-v1"), "{err}");
    // Weights of another shape than the JSON says.
    let small = Policy::init(PolicyConfig::new("pull-cube-tool", "PullCubeTool-v1", 4, 7, vec![3], 5), 0).unwrap();
    let broken = save(dir.path(), "broken", &p);
    std::fs::write(dir.path().join("broken.safetensors"), small.to_safetensors().unwrap()).unwrap();
    let o = run(&broken);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("shape") && err.contains("broken.json"), "{err}");
    assert!(!dir.path().join("r.jsonl").exists(), "nothing ran");
}

#[test]
fn demonstrations_that_never_hold_the_object_are_refused() {
    require_simulator();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("learn");
    // A step budget the grasp phase cannot finish in: the expert never holds the tool.
    let o = gtpfa()
        .args(["learn", "--task", "pull-cube-tool", "-n", "200", "--pool", "1", "--demo-trials", "1"])
        .args(["--set", "max_steps=20", "--workers", "1", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("none of the 1 expert episodes succeeded") && err.contains("1 never held"), "{err}");
    assert_eq!(records(&out.join("demos/base.jsonl")).len(), 1, "the episode's record is kept");
}

/// Rows of an npz member.
fn npz_rows(path: &Path, name: &str) -> usize {
    let bytes = std::fs::read(path).unwrap();
    let npz = Npz::parse(&bytes).unwrap();
    match npz.array(name).unwrap().unwrap() {
        NpyValue::Numeric(a) => a.shape[0],
        NpyValue::Objects(..) => panic!("object array"),
    }
}

fn run_learn(out: &Path) -> std::process::Output {
    require_simulator();
    let o = gtpfa()
        .args(["learn", "--task", "pull-cube-tool", "--pool", "4", "--demo-trials", "2", "--round-trials", "5"])
        .args(["--fine-tune-demos", "3", "--eval-trials", "2", "--hidden", "32", "--epochs", "20"])
        .args(["--fine-tune-epochs", "5", "--epochs-d", "5", "--epochs-e", "5", "--workers", "2", "--out"])
        .arg(out)
        .output()
        .unwrap();
    assert!(o.status.success(), "gtpfa learn failed ({}):\n{}", o.status, String::from_utf8_lossy(&o.stderr));
    o
}

#[test]
fn learn_runs_the_ablation_with_the_starts_and_weights_of_each_side_and_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("learn");
    let first = run_learn(&out);
    let s = json(&out.join("summary.json"));
    let round = records(&out.join("round/rollouts.jsonl"));
    assert_eq!(round.len(), 4 * 5);

    // The base policy ran in the round: every finished episode went through phase `policy`.
    let base = json(&out.join("policy/base.json"));
    assert_eq!(base["format"], "gtpfa.bc-policy");
    let horizon = base["horizon"].as_u64().unwrap() as u32;
    for r in round.iter().filter(|r| r.is_ok()) {
        if r.xi.abort.is_none() {
            assert!(r.xi.steps >= horizon, "trial ran the policy's {horizon} steps: {}", r.xi.steps);
        }
    }

    // 01 / 11: the starts of every failure of the round (up to the budget), weight 1.
    let failed: BTreeSet<(usize, u64)> =
        round.iter().filter(|r| r.is_ok() && !r.success_at_end).map(|r| (r.grasp_index, r.seed)).collect();
    let every = json(&out.join("fine-tune/every-failure/starts.json"));
    let starts = every["starts"].as_array().unwrap();
    assert_eq!(starts.len(), failed.len().min(3));
    for st in starts {
        let key = (st["grasp_index"].as_u64().unwrap() as usize, st["seed"].as_u64().unwrap());
        assert!(failed.contains(&key), "{st} is a failure's start");
        assert_eq!(st["weight"].as_f64(), Some(1.0));
    }

    // GTP-FA: a replayed failure carries its routed w_P; hard-P marks follow routing.json.
    let g = json(&out.join("fine-tune/gtpfa/starts.json"));
    let gstarts = g["starts"].as_array().unwrap();
    assert_eq!(gstarts.len(), starts.len(), "both sides get the same budget");
    let routing_path = out.join("round/attribution/routing.json");
    let (w_p, hard): (BTreeMap<(u64, u64), f64>, BTreeSet<u64>) = if routing_path.exists() {
        let routing = json(&routing_path);
        let w = routing["samples"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| ((x["grasp_index"].as_u64().unwrap(), x["trial"].as_u64().unwrap()), x["w_p"].as_f64().unwrap()))
            .collect();
        let h = routing["hard_p"].as_array().unwrap().iter().map(|h| h["grasp_index"].as_u64().unwrap()).collect();
        (w, h)
    } else {
        (BTreeMap::new(), BTreeSet::new())
    };
    let by_trial: BTreeMap<(u64, u64), &gtpfa::episode::EpisodeRecord> =
        round.iter().map(|r| ((r.grasp_index as u64, u64::from(r.trial)), r)).collect();
    for st in gstarts {
        let gi = st["grasp_index"].as_u64().unwrap();
        assert_eq!(st["hard_p"].as_bool(), Some(hard.contains(&gi)), "{st}");
        let w = st["weight"].as_f64().unwrap();
        match st["source"].as_str().unwrap() {
            "failure" => {
                let t = st["trial"].as_u64().unwrap();
                let r = by_trial[&(gi, t)];
                assert_eq!(st["seed"].as_u64(), Some(r.seed), "replays the trial's seed");
                assert!(!r.success_at_end);
                let want = w_p.get(&(gi, t)).copied().unwrap_or(0.0);
                assert!((w - want).abs() < 1e-6, "{st}: weight {w}, routed w_P {want}");
            }
            _ => assert_eq!(w, 1.0, "{st}"),
        }
    }

    // Each fine-tuning's total weight = the old demonstrations' steps + Σ new steps × weight.
    let base_steps =
        s["policies"].as_array().unwrap().iter().find(|p| p["name"] == "base").unwrap()["samples"].as_f64().unwrap();
    for (side, st) in [("every-failure", starts), ("gtpfa", gstarts)] {
        let demos = records(&out.join(format!("fine-tune/{side}/demos.jsonl")));
        let mut want = base_steps;
        for d in demos.iter().filter(|d| d.is_ok() && d.success_at_end) {
            let npz = out.join(format!("fine-tune/{side}/demos/g{:05}-t{:04}.npz", d.grasp_index, d.trial));
            want += npz_rows(&npz, "inputs") as f64 * st[d.grasp_index]["weight"].as_f64().unwrap();
        }
        let p = s["policies"].as_array().unwrap().iter().find(|p| p["name"] == side).unwrap();
        let got = p["weight"].as_f64().unwrap();
        assert!((got - want).abs() < 1e-3 * want.max(1.0), "{side}: weight {got}, recomputed {want}");
        assert!(out.join(format!("policy/{side}.safetensors")).exists());
    }

    // Every variant evaluated on the same seeds, with its policy and grasp rule.
    let variants = s["variants"].as_array().unwrap();
    let codes: Vec<&str> = variants.iter().map(|v| v["variant"].as_str().unwrap()).collect();
    assert_eq!(codes, ["00", "01", "10", "11", "gtpfa"]);
    let seeds: Vec<u64> = s["eval_seeds"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap()).collect();
    for v in variants {
        let policy = v["policy"].as_str().unwrap();
        let want = match v["variant"].as_str().unwrap() {
            "00" | "10" => "base",
            "01" | "11" => "every-failure",
            _ => "gtpfa",
        };
        assert_eq!(policy, want);
        let file = out.join(format!("eval/{policy}-g{}.jsonl", v["grasp"]));
        // Trial order (one condition's trials may run on several workers and land in any order).
        let mut recs = records(&file);
        recs.sort_by_key(|r| r.trial);
        assert_eq!(recs.iter().map(|r| r.seed).collect::<Vec<_>>(), seeds, "{}", file.display());
        let k = recs.iter().filter(|r| r.is_ok() && r.success_at_end).count();
        assert_eq!(v["success_at_end"]["k"].as_u64(), Some(k as u64));
    }
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("| `gtpfa` |") && report.contains("success_at_end [95 %]"), "{report}");
    for png in ["success", "training", "rounds"] {
        assert!(out.join(format!("plots/{png}.png")).exists());
    }
    assert!(String::from_utf8_lossy(&first.stdout).contains("gtpfa"));

    // A rerun runs nothing new and gives the same summary (timings aside).
    let again = run_learn(&out);
    let err = String::from_utf8_lossy(&again.stderr);
    for line in err.lines().filter(|l| l.contains("to run on")) {
        assert!(line.contains(", 0 to run on"), "nothing left to run: {line}");
    }
    let s2 = json(&out.join("summary.json"));
    assert_eq!(s2["variants"], s["variants"]);
}
