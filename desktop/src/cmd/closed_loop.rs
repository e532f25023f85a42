//! `gtpfa loop`: the closed loop of GTP-FA on one task, stage by stage into one folder.
//!
//! sample → check → prior → score → (per iteration: pool → rollouts → weak labels, D, E,
//! fusion, risk head → re-score) → select top-k per method → paired evaluation rollouts →
//! report. Every stage writes its output into `--out DIR` and is skipped on a rerun when that
//! output exists; rollouts resume record by record.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use gtpfa::attribution::nn::RiskHead;
use gtpfa::check::{CheckConfig, GraspReport, check_grasps};
use gtpfa::episode::EpisodeRecord;
use gtpfa::grasp::Grasp;
use gtpfa::gripper::Gripper;
use gtpfa::prior::{
    NoRisk, PriorScene, PriorVerdict, RiskModel, ScoredCandidate, SelectionWeights, TaskPrior, score_candidates,
};
use gtpfa::sampler::AntipodalSampler;
use gtpfa::task::Task;
use serde::{Deserialize, Serialize};

use super::attribute::{self, MetricsFile};
use super::rollout::{self, Batch, Seeds, SimArgs};
use crate::inputs::{self, bad};
use crate::loop_report::{self, IterationSummary, Method, Selection};
use crate::rollout::obb::{ObbGrasp, maniskill_obb_grasp};

/// Arguments of `gtpfa loop`.
#[derive(Debug, clap::Args)]
#[command(after_help = "\
Example (about 10 minutes on 2 cores):
  gtpfa loop --task pull-cube-tool --iters 2 --out runs/loop-ptool
  gtpfa loop --task pull-cube-tool --iters 2 --out runs/loop-ptool      # again: skips what is done

Stages, each writing into --out: candidates.npy (sampled with --seed), check.json (geometry
reports), then per iteration iter-N/pool.json (the grasp pool: a third top by the current S, a
third top by s_base, the rest drawn at random among geometry-passing candidates not rolled out
before), iter-N/pool.jsonl (K trials per pool grasp), iter-N/attribution/ (weak labels, D, E,
fusion, risk head trained on the records of iterations 0..N; metrics.json, models), then
eval/selection.json (top-k by each method), eval/eval.jsonl (the selected grasps, every one on
the same trial seeds), and report.md with plots/*.png and summary.json.

Methods compared: `s_base` (geometry-passing candidates by s_base alone), `s_base + prior`
(S = s_base + λ·s_prior among prior-kept/buffered candidates) and `GTP-FA` (S = s_base +
λ·s_prior − β·r with the last trained risk head). Defaults follow the paper where it gives a value
(θ 0.2/0.8, split 0.8, D 80 epochs batch 1024, E 200 epochs batch 256, lr 3e-4, 2 iterations);
K, the pool and the evaluation are scaled down from the paper's K = 100 on 512 environments to
fit two CPU cores. The gripper is the Panda's (the simulator's).")]
pub struct Args {
    /// Built-in task (see `gtpfa tasks`).
    #[arg(long, short = 't', default_value = "pull-cube-tool")]
    pub task: String,
    /// Output folder (created; a rerun with the same settings resumes in it).
    #[arg(long, short = 'o')]
    pub out: PathBuf,
    /// Loop iterations (the paper's N_iters).
    #[arg(long, default_value_t = 2)]
    pub iters: usize,
    /// Candidates to sample (antipodal sampler, Panda gripper).
    #[arg(short = 'n', long = "candidates", default_value_t = 2000)]
    pub count: usize,
    /// Grasp conditions rolled out per iteration.
    #[arg(long, default_value_t = 10)]
    pub pool: usize,
    /// Trials per pool grasp (K; at least 5 so that q_end can reach θ_high without being 1).
    #[arg(short = 'k', long = "trials", default_value_t = 5)]
    pub k: u32,
    /// Grasps selected per method for the evaluation (top-k by the method's score).
    #[arg(long, default_value_t = 3)]
    pub top_k: usize,
    /// Evaluation trials per selected grasp (the same seeds for every grasp and method).
    #[arg(long, default_value_t = 8)]
    pub eval_trials: u32,
    /// λ: weight of the prior score.
    #[arg(long, default_value_t = 1.0)]
    pub lambda: f32,
    /// β: weight of the risk penalty.
    #[arg(long, default_value_t = 1.0)]
    pub beta: f32,
    /// Labelling and training settings (as `gtpfa attribute`); its `--seed` also seeds the
    /// candidate sampling, the pools and the trial seeds (same seed, same report numbers).
    #[command(flatten)]
    pub settings: attribute::Settings,
    /// Skip the threshold sweep of the last iteration (eight relabel-and-train runs).
    #[arg(long)]
    pub no_sweep: bool,
    /// Leave out the ManiSkill OBB-grasp baseline (ManiSkill's own scripted grasp, evaluated
    /// through gtpfa's planner on the same seeds; only tasks whose ManiSkill solution grasps).
    #[arg(long)]
    pub no_maniskill_obb: bool,
    #[command(flatten)]
    pub sim: SimArgs,
}

/// What a folder was made with (`loop.json`); a rerun must match it. Worker count, Python and
/// timeout may change between runs: they do not change the numbers.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct LoopConfig {
    format: String,
    task: String,
    iters: usize,
    candidates: usize,
    pool: usize,
    trials: u32,
    top_k: usize,
    eval_trials: u32,
    lambda: f32,
    beta: f32,
    seed: u64,
    theta_low: f32,
    theta_high: f32,
    soft: bool,
    split: f32,
    epochs_d: usize,
    batch_d: usize,
    epochs_e: usize,
    batch_e: usize,
    lr: f64,
    sweep: bool,
    sim: serde_json::Map<String, serde_json::Value>,
}

fn validate(a: &Args) -> Result<()> {
    let checks: [(bool, &str); 8] = [
        (a.iters >= 1, "--iters: need at least 1"),
        (a.count >= 1, "--candidates: need at least 1"),
        (a.pool >= 1, "--pool: need at least 1 grasp"),
        (a.k >= 1, "-k: need at least one trial per grasp"),
        (a.top_k >= 1, "--top-k: need at least 1"),
        (a.eval_trials >= 1, "--eval-trials: need at least 1"),
        (a.lambda.is_finite(), "--lambda: must be a finite number"),
        (a.beta.is_finite() && a.beta >= 0.0, "--beta: must be a finite number >= 0"),
    ];
    match checks.iter().find(|(ok, _)| !ok) {
        Some((_, msg)) => bad(*msg),
        None => a.settings.validate(),
    }
}

fn config(a: &Args, task: &str) -> Result<LoopConfig> {
    Ok(LoopConfig {
        format: "gtpfa.loop".into(),
        task: task.into(),
        iters: a.iters,
        candidates: a.count,
        pool: a.pool,
        trials: a.k,
        top_k: a.top_k,
        eval_trials: a.eval_trials,
        lambda: a.lambda,
        beta: a.beta,
        seed: a.settings.seed,
        theta_low: a.settings.theta_low,
        theta_high: a.settings.theta_high,
        soft: a.settings.soft,
        split: a.settings.split,
        epochs_d: a.settings.epochs_d,
        batch_d: a.settings.batch_d,
        epochs_e: a.settings.epochs_e,
        batch_e: a.settings.batch_e,
        lr: a.settings.lr,
        sweep: !a.no_sweep,
        sim: a.sim.config()?,
    })
}

/// The seed base of the evaluation trials (a stream apart from the pool trials').
pub fn eval_seeds(seed: u64) -> Seeds {
    Seeds::Shared(seed.wrapping_add(1))
}

/// Prints one progress line per stage.
struct Stages {
    n: usize,
    total: usize,
    t: Instant,
    timings: Vec<(String, f64)>,
}

impl Stages {
    fn begin(&mut self, what: &str) {
        self.n += 1;
        self.t = Instant::now();
        eprintln!("[{}/{}] {what}", self.n, self.total);
    }

    fn end(&mut self, what: &str, result: &str) {
        let s = self.t.elapsed().as_secs_f64();
        eprintln!("      {result} ({s:.1} s)");
        self.timings.push((what.into(), s));
    }
}

/// Reads a JSON file written by an earlier run, if it is there.
fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<Option<T>> {
    match std::fs::read_to_string(path) {
        Ok(text) => serde_json::from_str(&text).map(Some).map_err(|e| {
            inputs::BadInput(format!("{}: not what an earlier `gtpfa loop` wrote: {e}", path.display())).into()
        }),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => bad(format!("{}: cannot read: {e}", path.display())),
    }
}

fn write_json(path: &Path, value: &impl Serialize) -> Result<()> {
    inputs::write_atomic(path, serde_json::to_string_pretty(value)?.as_bytes())
}

/// The grasp pool of one iteration: about a third top by the current score `current` (eligible
/// candidates), a third top by s_base among geometry-passing candidates, the rest drawn by a
/// seeded hash among the remaining geometry-passing candidates (prior-dropped ones included, so
/// that functional-mismatch failures are seen). Candidates in `used` are never drawn again.
/// Returns (row, why) in pick order.
pub fn pool_rows(
    current: &[ScoredCandidate],
    used: &BTreeSet<usize>,
    n: usize,
    seed: u64,
) -> Vec<(usize, &'static str)> {
    let mut picked: Vec<(usize, &'static str)> = Vec::with_capacity(n);
    let mut taken: BTreeSet<usize> = used.clone();
    let n_top = n.div_ceil(3);
    let n_base = (n - n_top).div_ceil(2);
    let mut take = |rows: Vec<usize>, quota: usize, why: &'static str, picked: &mut Vec<(usize, &'static str)>| {
        let mut n = 0;
        for r in rows {
            if n == quota {
                break;
            }
            if taken.insert(r) {
                picked.push((r, why));
                n += 1;
            }
        }
    };
    let by_s: Vec<usize> = gtpfa::prior::top_k(current, usize::MAX).iter().map(|s| s.index).collect();
    take(by_s, n_top, "top S", &mut picked);
    take(loop_report::by_s_base(current), n_base, "top s_base", &mut picked);
    let mut rest: Vec<usize> = current.iter().filter(|s| s.geometry_pass).map(|s| s.index).collect();
    rest.sort_by_key(|&r| (gtpfa::episode::trial_seed(seed, r, 0), r));
    let left = n - picked.len();
    take(rest, left, "random", &mut picked);
    picked
}

/// What the scores need: the candidates, their geometry reports and prior verdicts.
struct Scoring<'a> {
    grasps: &'a [Grasp],
    reports: &'a [GraspReport],
    verdicts: Vec<PriorVerdict>,
    weights: SelectionWeights,
}

impl Scoring<'_> {
    fn scores(&self, risk: &dyn RiskModel) -> Vec<ScoredCandidate> {
        score_candidates(self.grasps, self.reports, &self.verdicts, self.weights, risk)
    }

    fn new<'a>(
        task: &'a Task,
        gripper: &'a Gripper,
        prior: &'a TaskPrior,
        grasps: &'a [Grasp],
        reports: &'a [GraspReport],
        weights: SelectionWeights,
    ) -> Scoring<'a> {
        let placed = &task.scene.objects[task.target];
        let pscene =
            PriorScene { object: &placed.model, world_from_object: placed.world_from_object, table: task.scene.table };
        let verdicts =
            grasps.iter().zip(reports).map(|(g, r)| prior.compiled.evaluate(&pscene, gripper, g, r)).collect();
        Scoring { grasps, reports, verdicts, weights }
    }
}

fn load_risk(dir: &Path) -> Result<Option<RiskHead>> {
    let (json, st) = (dir.join("risk.json"), dir.join("risk.safetensors"));
    if !json.exists() || !st.exists() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&json).with_context(|| format!("reading {}", json.display()))?;
    let bytes = std::fs::read(&st).with_context(|| format!("reading {}", st.display()))?;
    Ok(Some(RiskHead::from_bytes(&text, &bytes).with_context(|| format!("{}: bad risk head", dir.display()))?))
}

#[derive(Debug, Serialize, Deserialize)]
struct PoolFile {
    rows: Vec<usize>,
    why: Vec<String>,
}

#[derive(Debug, Serialize, Deserialize)]
struct Skipped {
    reason: String,
}

/// Runs `gtpfa loop`.
#[allow(clippy::too_many_lines)]
pub fn run(a: &Args) -> Result<()> {
    validate(a)?;
    let task = inputs::task(&a.task, None)?;
    if task.spec.env_id.ends_with("-real") {
        return bad(format!("task `{}` has no simulator environment ({})", task.spec.name, task.spec.env_id));
    }
    let name = task.spec.name.clone();
    let cfg = config(a, &name)?;
    let dir = &a.out;
    std::fs::create_dir_all(dir).map_err(|e| inputs::BadInput(format!("{}: cannot create: {e}", dir.display())))?;
    let cfg_path = dir.join("loop.json");
    match read_json::<LoopConfig>(&cfg_path)? {
        Some(old) if old != cfg => {
            return bad(format!(
                "{} was made with other settings ({}); rerun with the same arguments or use another --out",
                dir.display(),
                loop_report::config_diff(&serde_json::to_value(&old)?, &serde_json::to_value(&cfg)?)
            ));
        }
        Some(_) => {}
        None => write_json(&cfg_path, &cfg)?,
    }
    let mut st = Stages { n: 0, total: 3 + 4 * a.iters + 3, t: Instant::now(), timings: Vec::new() };
    let gripper = Gripper::panda();
    let placed = &task.scene.objects[task.target];

    // Candidates.
    st.begin("sample candidates");
    let cand_path = dir.join("candidates.npy");
    let (grasps, note) = if cand_path.exists() {
        (inputs::candidates(&cand_path)?, "on disk")
    } else {
        let g = AntipodalSampler::new(&placed.model, &gripper).sample(a.count, a.settings.seed);
        inputs::write_candidates(&cand_path, &g)?;
        (g, "sampled")
    };
    if grasps.is_empty() {
        return bad(format!("{}: the sampler found no candidates on `{}`", cand_path.display(), placed.model.name));
    }
    st.end("sample", &format!("{} candidates {note} ({})", grasps.len(), cand_path.display()));

    // Geometry checks.
    st.begin("geometry checks");
    let check_path = dir.join("check.json");
    let (reports, note) = match read_json::<Vec<GraspReport>>(&check_path)? {
        Some(r) if r.len() == grasps.len() => (r, "on disk"),
        _ => {
            let r = check_grasps(&task.scene, task.target, &gripper, &grasps, &CheckConfig::default());
            inputs::write_atomic(&check_path, &serde_json::to_vec(&r)?)?;
            (r, "checked")
        }
    };
    let passing = reports.iter().filter(|r| r.pass).count();
    st.end("check", &format!("{passing} of {} pass ({note})", reports.len()));

    // Prior and first scores.
    st.begin("task prior and scores (S = s_base + λ·s_prior)");
    let prior = TaskPrior::builtin(&name, &placed.model).with_context(|| format!("built-in prior of `{name}`"))?;
    let weights = SelectionWeights { lambda: a.lambda, beta: a.beta };
    let scoring = Scoring::new(&task, &gripper, &prior, &grasps, &reports, weights);
    let prior_scores = scoring.scores(&NoRisk);
    let counts = loop_report::CandidateCounts::of(&prior_scores);
    st.end("prior", &format!("keep {}, buffer {}, drop {} of the passing", counts.keep, counts.buffer, counts.drop));

    let settings = &a.settings;
    let mut used: BTreeSet<usize> = BTreeSet::new();
    let mut all_records: Vec<EpisodeRecord> = Vec::new();
    let mut risk: Option<(usize, RiskHead)> = None;
    let mut current = prior_scores.clone();
    let mut iterations: Vec<IterationSummary> = Vec::new();
    for it in 0..a.iters {
        let idir = dir.join(format!("iter-{it}"));
        std::fs::create_dir_all(&idir).with_context(|| format!("creating {}", idir.display()))?;

        st.begin(&format!("iteration {}/{}: grasp pool", it + 1, a.iters));
        let pool_path = idir.join("pool.json");
        let (pool, note) = match read_json::<PoolFile>(&pool_path)? {
            Some(p) => (p, "on disk"),
            None => {
                let picked = pool_rows(&current, &used, a.pool, a.settings.seed.wrapping_add(it as u64));
                let p = PoolFile {
                    rows: picked.iter().map(|p| p.0).collect(),
                    why: picked.iter().map(|p| p.1.to_string()).collect(),
                };
                write_json(&pool_path, &p)?;
                (p, "picked")
            }
        };
        if let Some(&r) = pool.rows.iter().find(|&&r| r >= grasps.len()) {
            return bad(format!("{}: row {r} is not a candidate", pool_path.display()));
        }
        if pool.rows.is_empty() {
            return bad(format!(
                "iteration {it}: no geometry-passing candidate left for the pool; sample more (--candidates)"
            ));
        }
        used.extend(pool.rows.iter().copied());
        st.end("pool", &format!("{} grasps ({note}): rows {:?}", pool.rows.len(), pool.rows));

        st.begin(&format!("iteration {}/{}: rollouts ({} grasps x {} trials)", it + 1, a.iters, pool.rows.len(), a.k));
        let rec_path = idir.join("pool.jsonl");
        let out = rollout::run_batch(&Batch {
            task: &task,
            grasps: &grasps,
            source: cand_path.display().to_string(),
            rows: pool.rows.clone(),
            k: a.k,
            seeds: Seeds::PerCondition(a.settings.seed),
            out: &rec_path,
            resume: true,
            sim: &a.sim,
        })?;
        let mut recs = out.records;
        recs.sort_by_key(EpisodeRecord::key);
        st.end(
            "rollouts",
            &format!(
                "{} new episodes, {} on disk; success_at_end {:.2}",
                out.tally.written,
                out.existing,
                loop_report::success_rate(&recs, |r| r.success_at_end).unwrap_or(0.0)
            ),
        );
        all_records.extend(recs.iter().cloned());

        st.begin(&format!("iteration {}/{}: weak labels, D, E, fusion, risk head", it + 1, a.iters));
        let adir = idir.join("attribution");
        let last = it + 1 == a.iters;
        let metrics_path = adir.join("metrics.json");
        let skipped_path = adir.join("skipped.json");
        let (metrics, skipped, note): (Option<MetricsFile>, Option<String>, &str) =
            if let Some(m) = read_json::<MetricsFile>(&metrics_path)? {
                (Some(m), None, "on disk")
            } else if let Some(s) = read_json::<Skipped>(&skipped_path)? {
                (None, Some(s.reason), "on disk")
            } else {
                let mut pooled = all_records.clone();
                pooled.sort_by_key(|r| (r.grasp_index, r.trial));
                match attribute::analyse(settings, &pooled, last && !a.no_sweep, Some(&adir)) {
                    Ok(m) => (Some(m), None, "trained"),
                    // Too few labelled failures, degenerate training data: the loop goes on
                    // without a new risk head and the report says why.
                    Err(e)
                        if e.downcast_ref::<inputs::BadInput>().is_some()
                            || e.chain().any(|c| c.downcast_ref::<gtpfa::Error>().is_some()) =>
                    {
                        std::fs::create_dir_all(&adir).with_context(|| format!("creating {}", adir.display()))?;
                        let reason = format!("{e:#}");
                        write_json(&skipped_path, &Skipped { reason: reason.clone() })?;
                        (None, Some(reason), "skipped")
                    }
                    Err(e) => return Err(e),
                }
            };
        if metrics.is_some()
            && let Some(head) = load_risk(&adir)?
        {
            risk = Some((it, head));
        }
        let result = match (&metrics, &skipped) {
            (Some(m), _) => {
                let f1 = |i: usize| m.splits.get(i).map_or(f32::NAN, |s| s.fused_switch_g2p_top2.macro_f1);
                format!(
                    "{note}: labels G1 {} G2 {} P {} success {}; fused macro-F1 {:.3} (0.8 split), {:.3} (unseen grasps); ECE {}",
                    m.labels.g1,
                    m.labels.g2,
                    m.labels.p,
                    m.labels.success,
                    f1(0),
                    f1(1),
                    m.risk_reliability.as_ref().map_or("—".into(), |r| format!("{:.3}", r.ece))
                )
            }
            (None, Some(why)) => format!("{note}: attribution skipped: {why}"),
            (None, None) => String::new(),
        };
        st.end("attribution", &result);

        st.begin(&format!("iteration {}/{}: re-score (S = s_base + λ·s_prior − β·r)", it + 1, a.iters));
        current = match &risk {
            Some((_, head)) => scoring.scores(head),
            None => prior_scores.clone(),
        };
        let top: Vec<usize> = gtpfa::prior::top_k(&current, a.top_k).iter().map(|s| s.index).collect();
        let mean_risk = loop_report::mean(current.iter().filter(|s| s.eligible()).map(|s| f64::from(s.risk)));
        st.end(
            "re-score",
            &format!(
                "{}; top {} now {top:?}",
                match &risk {
                    Some((i, _)) =>
                        format!("risk head of iteration {i}, mean risk of eligible {:.3}", mean_risk.unwrap_or(0.0)),
                    None => "no risk head yet (r = 0)".into(),
                },
                a.top_k
            ),
        );
        iterations.push(IterationSummary {
            iter: it,
            pool: pool.rows.clone(),
            pool_why: pool.why.clone(),
            episodes: recs.iter().filter(|r| r.is_ok()).count(),
            success_at_end: loop_report::success_rate(&recs, |r| r.success_at_end),
            records_trained_on: all_records.len(),
            attribution: metrics,
            skipped,
            risk_from: risk.as_ref().map(|(i, _)| *i),
        });
    }

    // Selection.
    st.begin(&format!("select top {} per method", a.top_k));
    let edir = dir.join("eval");
    std::fs::create_dir_all(&edir).with_context(|| format!("creating {}", edir.display()))?;
    let full = current;
    // ManiSkill's own grasp, appended after the candidates as one more evaluation row.
    let obb = maniskill_obb(a, &task, &edir)?;
    let mut eval_grasps = grasps.clone();
    let (mut prior_ext, mut full_ext, mut reports_ext) = (prior_scores.clone(), full.clone(), reports.clone());
    let obb_note = match &obb {
        Ok(o) => {
            let row = grasps.len();
            let rep = check_grasps(&task.scene, task.target, &gripper, &[o.grasp], &CheckConfig::default());
            let one = Scoring::new(&task, &gripper, &prior, std::slice::from_ref(&o.grasp), &rep, weights);
            let mut p = one.scores(&NoRisk).remove(0);
            let mut f = match &risk {
                Some((_, head)) => one.scores(head),
                None => one.scores(&NoRisk),
            }
            .remove(0);
            (p.index, f.index) = (row, row);
            prior_ext.push(p);
            full_ext.push(f);
            reports_ext.extend(rep);
            eval_grasps.push(o.grasp);
            loop_report::ObbNote { row: Some(row), text: o.source.clone() }
        }
        Err(why) => loop_report::ObbNote { row: None, text: why.clone() },
    };
    let sel_path = edir.join("selection.json");
    let (selection, note) = match read_json::<Selection>(&sel_path)? {
        Some(s) => (s, "on disk"),
        None => {
            let mut s = loop_report::select_all(&prior_scores, &full, a.top_k, risk.as_ref().map(|(i, _)| *i));
            if let Some(row) = obb_note.row {
                s.methods.push(loop_report::MethodRows { method: Method::ManiSkillObb, rows: vec![row] });
            }
            write_json(&sel_path, &s)?;
            (s, "selected")
        }
    };
    let rows = selection.union();
    if rows.is_empty() {
        return bad("no eligible candidate for any method; sample more (--candidates)");
    }
    if let Some(&r) = rows.iter().find(|&&r| r >= eval_grasps.len()) {
        return bad(format!("{}: row {r} is not a candidate", sel_path.display()));
    }
    st.end(
        "select",
        &format!(
            "{note}: {}",
            selection
                .methods
                .iter()
                .map(|m| format!("{} {:?}", m.method.name(), m.rows))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    );

    // Evaluation.
    st.begin(&format!("evaluation rollouts ({} grasps x {} trials, shared seeds)", rows.len(), a.eval_trials));
    let eval_path = edir.join("eval.jsonl");
    let out = rollout::run_batch(&Batch {
        task: &task,
        grasps: &eval_grasps,
        source: cand_path.display().to_string(),
        rows: rows.clone(),
        k: a.eval_trials,
        seeds: eval_seeds(a.settings.seed),
        out: &eval_path,
        resume: true,
        sim: &a.sim,
    })?;
    let mut eval = out.records;
    eval.sort_by_key(EpisodeRecord::key);
    let results = loop_report::method_results(&selection, &eval);
    st.end(
        "evaluation",
        &format!(
            "{} new episodes, {} on disk; success_at_end {}",
            out.tally.written,
            out.existing,
            results
                .iter()
                .map(|m| format!("{} {}", m.method.name(), loop_report::fmt_rate(m.success_at_end)))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    );

    // Report.
    st.begin("report");
    let summary = loop_report::Summary {
        format: "gtpfa.loop-summary".into(),
        task: name.clone(),
        env_id: task.spec.env_id.clone(),
        seed: a.settings.seed,
        candidates: counts,
        iterations,
        top_k: a.top_k,
        eval_trials: a.eval_trials,
        eval_seeds: (0..a.eval_trials).map(|t| eval_seeds(a.settings.seed).of(0, t)).collect(),
        methods: results,
        maniskill_obb: obb_note,
    };
    let detail = loop_report::selection_detail(&selection, &prior_ext, &full_ext, &reports_ext, &eval);
    let command: Vec<String> = std::env::args().skip(1).collect();
    let files = loop_report::write(dir, &cfg_json(&cfg)?, &summary, &detail, &command.join(" "), &st.timings)?;
    st.end("report", &format!("{} and {} plots", dir.join("report.md").display(), files));
    println!("{}", loop_report::headline(&summary));
    println!("report: {}", dir.join("report.md").display());
    Ok(())
}

/// What `eval/obb_grasp.json` holds: ManiSkill's grasp of the task, or why there is none.
#[derive(Serialize, Deserialize)]
struct ObbFile {
    grasp: Option<ObbGrasp>,
    reason: Option<String>,
}

/// ManiSkill's OBB grasp of the task at the first evaluation seed's reset (asked of a worker
/// once, then read from `eval/obb_grasp.json`), or why there is none.
fn maniskill_obb(a: &Args, task: &Task, edir: &Path) -> Result<std::result::Result<ObbGrasp, String>> {
    if a.no_maniskill_obb {
        return Ok(Err("left out (--no-maniskill-obb)".into()));
    }
    let path = edir.join("obb_grasp.json");
    if let Some(f) = read_json::<ObbFile>(&path)? {
        return Ok(f.grasp.ok_or_else(|| f.reason.unwrap_or_default()));
    }
    let got = maniskill_obb_grasp(&a.sim, task, eval_seeds(a.settings.seed).of(0, 0))?;
    let file = match &got {
        Ok(g) => ObbFile { grasp: Some(g.clone()), reason: None },
        Err(why) => ObbFile { grasp: None, reason: Some(why.clone()) },
    };
    write_json(&path, &file)?;
    Ok(got)
}

fn cfg_json(cfg: &LoopConfig) -> Result<serde_json::Value> {
    Ok(serde_json::to_value(cfg)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use gtpfa::prior::Verdict;

    use crate::loop_report::tests::cand;

    #[test]
    fn pool_takes_top_s_then_top_base_then_random_never_twice() {
        // 0: best S; 5: best s_base but dropped by the prior; 3 fails geometry.
        let c = vec![
            cand(0, true, Verdict::Keep, 0.5, 2.0),
            cand(1, true, Verdict::Keep, 0.4, 1.5),
            cand(2, true, Verdict::Buffer, 0.3, 1.0),
            cand(3, false, Verdict::Keep, 0.99, 3.0),
            cand(4, true, Verdict::Drop, 0.2, -1.0),
            cand(5, true, Verdict::Drop, 0.9, -0.5),
            cand(6, true, Verdict::Keep, 0.1, 0.2),
        ];
        let p = pool_rows(&c, &BTreeSet::new(), 4, 7);
        // n = 4: 2 by S, 1 by s_base, 1 random.
        assert_eq!(&p[..3], &[(0, "top S"), (1, "top S"), (5, "top s_base")]);
        assert_eq!(p[3].1, "random");
        assert!([2, 4, 6].contains(&p[3].0), "{p:?}");
        // Used rows are skipped; geometry failures never drawn; at most what is left.
        let used: BTreeSet<usize> = [0, 5].into_iter().collect();
        let p = pool_rows(&c, &used, 10, 7);
        let rows: BTreeSet<usize> = p.iter().map(|x| x.0).collect();
        assert_eq!(rows, [1, 2, 4, 6].into_iter().collect());
        assert_eq!(p[0], (1, "top S"));
        // The same seed gives the same pool.
        assert_eq!(pool_rows(&c, &BTreeSet::new(), 5, 3), pool_rows(&c, &BTreeSet::new(), 5, 3));
    }

    #[test]
    fn bad_settings_are_bad_input() {
        use clap::Parser;
        #[derive(Parser)]
        struct Cli {
            #[command(flatten)]
            a: Args,
        }
        let parse = |extra: &[&str]| {
            let mut v = vec!["x", "--out", "d"];
            v.extend_from_slice(extra);
            Cli::try_parse_from(v).map(|c| c.a)
        };
        assert!(validate(&parse(&[]).expect("defaults parse")).is_ok());
        for bad_args in [
            &["--iters", "0"][..],
            &["--pool", "0"],
            &["--beta=-1"],
            &["--theta-low", "0.9", "--theta-high", "0.1"],
            &["--split", "1"],
            &["--lr", "0"],
            &["--lambda", "NaN"],
        ] {
            let e = validate(&parse(bad_args).expect("parses")).expect_err("rejected");
            assert!(e.downcast_ref::<inputs::BadInput>().is_some(), "{bad_args:?}: {e}");
        }
    }
}
