//! `diagnose_records`: diagnose the failed episodes of a records file with trained models.
//!
//! Shows the failure-attribution inference of the core (feature `nn`) from another crate: it
//! loads the discriminator D, the embedding model E with its bank and, when present, the risk
//! head r_φ, as `gtpfa attribute --out MODELS` writes them (`d.json` + `d.safetensors`,
//! `e.json` + `e.safetensors`, `risk.json` + `risk.safetensors`), reads a records file (JSON
//! Lines of `EpisodeRecord`, as `gtpfa rollout` writes them) and prints, per failed episode,
//! the fused p(G1), p(G2), p(P) and the failure mode (D's output fused with E's kNN prior, the
//! paper's switch rule; α is the weight of E's prior, 0 where D alone decided), then how many
//! failures fell to each mode. With a risk head it also scores each failed episode's grasp
//! before execution: the grasp goes through `gtpfa::pipeline` with the task's built-in prior
//! and the head as the `RiskModel`, and the table shows r(g), the head's estimate of p(G2).
//!
//! Without a simulator, a synthetic run works (`synthetic_records`, same crate):
//!
//! ```sh
//! cargo run -p gtpfa-embed --bin synthetic_records -- synth.jsonl
//! gtpfa attribute --records synth.jsonl --out models --epochs-d 30 --epochs-e 30 --batch-d 32 --lr 3e-3
//! cargo run -p gtpfa-embed --bin diagnose_records -- models synth.jsonl
//! ```
//!
//! Missing or mismatched model files and a bad records file give a message naming the file and
//! exit code 2.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use gtpfa::attribution::Mode;
use gtpfa::attribution::features::{DFeatures, xg_features};
use gtpfa::attribution::fusion::FusionConfig;
use gtpfa::attribution::knn::KnnConfig;
use gtpfa::attribution::nn::{Discriminator, Embedder, RiskHead, diagnose};
use gtpfa::check::CheckConfig;
use gtpfa::episode::{EpisodeRecord, parse_records};
use gtpfa::grasp::Grasp;
use gtpfa::gripper::Gripper;
use gtpfa::pipeline::{FilterInput, Filtered, SelectionWeights};
use gtpfa::prior::TaskPrior;

const USAGE: &str = "usage: diagnose_records MODELS_DIR RECORDS.jsonl";

/// The trained models of one `gtpfa attribute --out` folder.
struct Models {
    d: Discriminator,
    e: Embedder,
    risk: Option<RiskHead>,
}

/// Reads `NAME.json` and `NAME.safetensors` from `dir`; `None` when both are absent and the
/// model is optional.
fn model_files(dir: &Path, name: &str, optional: bool) -> Result<Option<(String, Vec<u8>)>> {
    let (json, weights) = (dir.join(format!("{name}.json")), dir.join(format!("{name}.safetensors")));
    if optional && !json.exists() && !weights.exists() {
        return Ok(None);
    }
    let hint = "write the models with `gtpfa attribute --records R.jsonl --out DIR`";
    let config = std::fs::read_to_string(&json).with_context(|| format!("{}: cannot read ({hint})", json.display()))?;
    let bytes = std::fs::read(&weights).with_context(|| format!("{}: cannot read ({hint})", weights.display()))?;
    Ok(Some((config, bytes)))
}

fn load_models(dir: &Path) -> Result<Models> {
    let bad = |name: &str| format!("{}: bad {name} model files", dir.join(name).display());
    let Some((c, w)) = model_files(dir, "d", false)? else { bail!("unreachable: D is required") };
    let d = Discriminator::from_bytes(&c, &w).with_context(|| bad("d"))?;
    let Some((c, w)) = model_files(dir, "e", false)? else { bail!("unreachable: E is required") };
    let e = Embedder::from_bytes(&c, &w).with_context(|| bad("e"))?;
    let risk = match model_files(dir, "risk", true)? {
        Some((c, w)) => Some(RiskHead::from_bytes(&c, &w).with_context(|| bad("risk"))?),
        None => None,
    };
    Ok(Models { d, e, risk })
}

fn read_records(path: &Path) -> Result<Vec<EpisodeRecord>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("{}: cannot read", path.display()))?;
    let file = parse_records(&text).with_context(|| format!("{}: bad records", path.display()))?;
    if let Some(t) = &file.truncated_tail {
        eprintln!("warning: {}: line {}: {} (ignored)", path.display(), t.line, t.message);
    }
    if file.records.is_empty() {
        bail!("{}: no records", path.display());
    }
    Ok(file.records)
}

/// The grasp an episode was run with, in the target object's frame.
fn grasp_of(r: &EpisodeRecord) -> Option<Grasp> {
    let gc = r.grasp.as_ref()?;
    let mut g = Grasp::new(gc.object_from_grasp.to_pose(), gc.width);
    g.depth = gc.depth;
    Some(g)
}

/// r_φ of each failed episode's grasp (by position in `failed`), scored before execution through
/// the filtering pipeline: the task's scene and built-in prior, the Panda gripper, the head as the
/// risk model. Episodes of tasks that are not built in, or without a grasp, get `None`.
fn grasp_risks(head: &RiskHead, failed: &[&EpisodeRecord]) -> Result<Vec<Option<f32>>> {
    let mut out = vec![None; failed.len()];
    let mut by_task: BTreeMap<&str, Vec<(usize, Grasp)>> = BTreeMap::new();
    for (k, r) in failed.iter().enumerate() {
        if let Some(g) = grasp_of(r) {
            by_task.entry(r.task.as_str()).or_default().push((k, g));
        }
    }
    let gripper = Gripper::panda();
    let check = CheckConfig::default();
    for (name, rows) in by_task {
        let Ok(task) = gtpfa::assets::task(name) else {
            eprintln!("note: task `{name}` is not built in; its grasps get no risk");
            continue;
        };
        let object = &task.target_object().model;
        let prior = TaskPrior::builtin(name, object).with_context(|| format!("built-in prior of `{name}`"))?;
        let input = FilterInput::new(&task.scene, task.target, &gripper, &prior.compiled, &check);
        let grasps: Vec<Grasp> = rows.iter().map(|(_, g)| *g).collect();
        let f = Filtered::run(&input, &grasps, SelectionWeights::default(), head);
        for ((k, _), s) in rows.iter().zip(&f.scored) {
            out[*k] = Some(s.risk);
        }
    }
    Ok(out)
}

fn run(models_dir: &Path, records: &Path) -> Result<()> {
    let m = load_models(models_dir)?;
    let recs = read_records(records)?;
    // Failed episodes with an outcome (a crashed worker's record has none).
    let failed: Vec<&EpisodeRecord> = recs.iter().filter(|r| r.is_ok() && !r.success_at_end).collect();

    // D's features use D's task vocabulary; x_g uses the functional parts E was trained with.
    let vocab = &m.d.config.task_vocab;
    let parts = &m.e.config.functional_parts;
    let d_rows: Vec<DFeatures> = failed.iter().map(|r| DFeatures::of(r, vocab)).collect();
    let xg_rows: Vec<Vec<f32>> = failed.iter().map(|r| xg_features(r, parts)).collect();
    let diag = diagnose(&m.d, &m.e, &d_rows, &xg_rows, &KnnConfig::default(), &FusionConfig::default())
        .context("diagnosing the failed episodes")?;
    let risks = match &m.risk {
        Some(head) => grasp_risks(head, &failed)?,
        None => vec![None; failed.len()],
    };

    println!(
        "models in {}: D (tasks {}), E (bank of {} episodes, functional parts {}), risk head {}",
        models_dir.display(),
        vocab.join(", "),
        m.e.bank.len(),
        parts.join(", "),
        if m.risk.is_some() { "yes" } else { "no" }
    );
    println!("{}: {} records, {} failed episodes", records.display(), recs.len(), failed.len());
    let risk_col = m.risk.is_some();
    println!(
        "{:>6} {:>5}  {:>6} {:>6} {:>6}  mode  {:>4}{}",
        "grasp",
        "trial",
        "p(G1)",
        "p(G2)",
        "p(P)",
        "α",
        if risk_col { "    r(g)" } else { "" }
    );
    let mut per_mode: BTreeMap<Mode, usize> = BTreeMap::new();
    for ((r, x), risk) in failed.iter().zip(&diag).zip(&risks) {
        let p = x.fused.p;
        let mode = Mode::argmax(p);
        let risk = match (risk_col, risk) {
            (false, _) => String::new(),
            (true, Some(v)) => format!("  {v:>6.3}"),
            (true, None) => format!("  {:>6}", "-"),
        };
        println!(
            "{:>6} {:>5}  {:>6.3} {:>6.3} {:>6.3}  {:<4}  {:>4.2}{risk}",
            r.grasp_index,
            r.trial,
            p[0],
            p[1],
            p[2],
            mode.name(),
            x.fused.alpha
        );
        *per_mode.entry(mode).or_default() += 1;
    }
    let summary: Vec<String> =
        Mode::ALL.iter().map(|mode| format!("{} {}", mode.name(), per_mode.get(mode).copied().unwrap_or(0))).collect();
    println!("failures per mode: {} (of {})", summary.join(", "), failed.len());
    Ok(())
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [models, records] = args.as_slice() else {
        eprintln!("{USAGE}");
        return ExitCode::from(2);
    };
    match run(&PathBuf::from(models), &PathBuf::from(records)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("diagnose_records: {e:#}");
            ExitCode::from(2)
        }
    }
}
