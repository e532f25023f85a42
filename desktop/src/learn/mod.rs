//! The planning side of GTP-FA on a learned policy, and the paper's `00 / 01 / 10 / 11` ablation
//! (the library behind `gtpfa learn`), stage by stage into one folder.
//!
//! candidates → checks → prior → training pool → expert demonstrations (the task's scripted
//! grasp-conditioned planner) → base policy (behaviour cloning in candle) → a round of the base
//! policy over the pool → attribution (weak labels, D, E, fusion, risk head, `routing.json`) →
//! per planning side: expert demonstrations from its starts, fine-tuning with its weights → per
//! variant: the evaluation grasp (argmax `s_base` or `S`) and policy on shared evaluation seeds →
//! report. Every stage writes its output into the folder and is read back on a rerun; rollouts
//! resume record by record.
//!
//! The variants and their starts are [`gtpfa::policy::starts`]; this module runs them.

mod demos;
mod report;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{Context, Result};
use gtpfa::attribution::nn::RiskHead;
use gtpfa::attribution::routing::{HardPConfig, RoutingExport, routing_export};
use gtpfa::attribution::train::{History, TrainConfig};
use gtpfa::episode::{EpisodeRecord, trial_seed};
use gtpfa::grasp::Grasp;
use gtpfa::pipeline::{NoRisk, RiskModel, SelectionWeights, argmax, by_s_base, pool_rows};
use gtpfa::policy::net::Policy;
use gtpfa::policy::starts::{GraspSide, PlanningSide, RoutedStarts, Start, Variant, failure_starts, routed_starts};
use gtpfa::policy::train::{BcSettings, fine_tune, train_policy};
use serde::{Deserialize, Serialize};

pub use self::demos::{Demo, DemoSet, read_demos};
pub use self::report::{LearnSummary, VariantResult};
use crate::attribution::{self, Settings};
use crate::closed_loop::store::{Stages, cached, claim_folder, read_json, write_json};
use crate::closed_loop::{Prepared, load_risk, prepare_candidates};
use crate::inputs::{self, bad};
use crate::rollout::{self, Batch, Seeds, SimArgs};

/// What a learn folder was made with (`learn.json`); a rerun must match it. Which variants run
/// is not part of it: they share every stage up to their own.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[allow(missing_docs)]
pub struct LearnConfig {
    pub format: String,
    pub task: String,
    pub candidates: usize,
    pub pool: usize,
    pub demo_trials: u32,
    pub round_trials: u32,
    pub fine_tune_demos: usize,
    pub eval_trials: u32,
    pub hidden: Vec<usize>,
    pub epochs: usize,
    pub fine_tune_epochs: usize,
    pub batch: usize,
    pub lr: f64,
    pub lambda: f32,
    pub beta: f32,
    pub seed: u64,
    pub theta_low: f32,
    pub theta_high: f32,
    pub soft: bool,
    pub split: f32,
    pub epochs_d: usize,
    pub batch_d: usize,
    pub epochs_e: usize,
    pub batch_e: usize,
    pub lr_attribution: f64,
    pub sim: serde_json::Map<String, serde_json::Value>,
}

/// One `gtpfa learn` run.
#[derive(Debug)]
pub struct LearnRun<'a> {
    /// The numbers (written to `learn.json`).
    pub config: LearnConfig,
    /// The variants to evaluate.
    pub variants: Vec<Variant>,
    /// Labelling and training settings of the attribution.
    pub settings: &'a Settings,
    /// Simulation settings.
    pub sim: &'a SimArgs,
    /// The output folder.
    pub out: &'a Path,
    /// The command line, for the report.
    pub command: String,
}

/// Seed streams of the stages, apart from each other.
const DEMO_SEEDS: u64 = 0xde30;
const ROUND_SEEDS: u64 = 0x7041;
const EVAL_SEEDS: u64 = 0xe7a1;

/// The evaluation trial seeds (shared by every variant).
pub fn eval_seeds(seed: u64) -> Seeds {
    Seeds::Shared(seed ^ EVAL_SEEDS)
}

/// A trained policy and how it was made, as `policy/<name>.json` + `.safetensors` and
/// `policy/<name>.train.json`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TrainedPolicy {
    /// `base`, `every-failure` or `gtpfa`.
    pub name: String,
    /// Demonstrations it was trained on (all of them, old and new).
    pub demos: usize,
    /// Training samples (control steps) of positive weight.
    pub samples: usize,
    /// Sum of the sample weights.
    pub weight: f64,
    /// Loss per epoch.
    pub history: History,
    /// Seconds the training took.
    pub seconds: f64,
}

/// The starts of one planning side and what their demonstrations gave.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct StartsFile {
    /// `every-failure` or `gtpfa`.
    pub side: String,
    /// The starts, one per row of the demonstration batch.
    pub starts: Vec<Start>,
    /// `ρ` in effect (GTP-FA).
    pub rho: Option<f64>,
    /// The hard-P conditions (GTP-FA).
    pub hard: Vec<usize>,
    /// Notes for the user (no hard-P condition, no attribution, no failure).
    pub notes: Vec<String>,
}

/// What a run reads at every stage.
struct Ctx<'a> {
    run: &'a LearnRun<'a>,
    p: Prepared,
    /// Absolute output folder (sent to the workers).
    abs: PathBuf,
}

impl Ctx<'_> {
    fn cfg(&self) -> &LearnConfig {
        &self.run.config
    }

    /// The simulation settings with extra worker settings (`policy`, `demo_out`).
    fn sim_with(&self, policy: Option<&Path>, demo_out: Option<&Path>) -> SimArgs {
        let mut sim = self.run.sim.clone();
        if let Some(p) = policy {
            sim.set.push(format!("policy={}", p.display()));
        }
        if let Some(d) = demo_out {
            sim.set.push(format!("demo_out={}", d.display()));
        }
        sim
    }

    /// Runs a batch (its records file's folder created first); its records in (grasp, trial)
    /// order.
    fn rollouts(&self, b: &Batch<'_>) -> Result<Vec<EpisodeRecord>> {
        if let Some(dir) = b.out.parent() {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        let mut recs = rollout::run_batch(b)?.records;
        recs.sort_by_key(EpisodeRecord::key);
        Ok(recs)
    }

    /// A batch over this run's candidates, resuming.
    fn batch<'b>(&'b self, rows: Vec<usize>, k: u32, seeds: Seeds, out: &'b Path, sim: &'b SimArgs) -> Batch<'b> {
        Batch {
            task: &self.p.task,
            grasps: &self.p.grasps,
            source: self.p.cand_path.display().to_string(),
            rows,
            k,
            seeds,
            out,
            resume: true,
            sim,
        }
    }
}

/// Runs `gtpfa learn`; returns the summary it wrote (with `report.md` and the plots).
pub fn run(r: &LearnRun<'_>) -> Result<LearnSummary> {
    let task = inputs::task(&r.config.task, None)?;
    if task.spec.env_id.ends_with("-real") {
        return bad(format!("task `{}` has no simulator environment ({})", task.spec.name, task.spec.env_id));
    }
    claim_folder(r.out, "learn.json", &r.config)?;
    let abs = std::fs::canonicalize(r.out).with_context(|| format!("resolving {}", r.out.display()))?;
    let sides: Vec<PlanningSide> = [PlanningSide::EveryFailure, PlanningSide::Routed]
        .into_iter()
        .filter(|s| r.variants.iter().any(|v| v.planning_side() == *s))
        .collect();
    let mut st = Stages::new(3 + 5 + 2 * sides.len() + r.variants.len() + 1);
    let weights = SelectionWeights { lambda: r.config.lambda, beta: r.config.beta };
    let p = prepare_candidates(r.out, r.config.candidates, r.config.seed, weights, task, &mut st)?;
    let ctx = Ctx { run: r, p, abs };

    let pool = training_pool(&ctx, &mut st)?;
    let base_demos = base_demonstrations(&ctx, &pool, &mut st)?;
    let (base, base_info) = base_policy(&ctx, &base_demos, &mut st)?;
    let round = policy_round(&ctx, &pool, &mut st)?;
    let attr = attribute(&ctx, &round, &mut st)?;

    let mut policies: BTreeMap<&'static str, (PathBuf, TrainedPolicy, Option<StartsFile>)> = BTreeMap::new();
    policies.insert("base", (ctx.abs.join("policy/base.json"), base_info, None));
    for side in sides {
        let (name, path, info, starts) = planning_side(&ctx, side, &round, &attr, &base, &base_demos, &mut st)?;
        policies.insert(name, (path, info, Some(starts)));
    }

    let mut results = Vec::new();
    for &v in &r.variants {
        results.push(evaluate(&ctx, v, &attr, &policies, &mut st)?);
    }

    st.begin("report");
    let summary = report::write(&ctx, &pool, &round, &attr, &policies, results, &st.timings)?;
    st.end("report", &format!("{}", r.out.join("report.md").display()));
    Ok(summary)
}

#[derive(Debug, Serialize, Deserialize)]
struct PoolFile {
    rows: Vec<usize>,
    why: Vec<String>,
}

/// The training pool: grasp conditions the demonstrations and the round come from (a third top
/// by S, a third top by s_base, the rest drawn among geometry-passing candidates, as the loop's
/// pools).
fn training_pool(ctx: &Ctx<'_>, st: &mut Stages) -> Result<Vec<usize>> {
    st.begin("training pool");
    let cfg = ctx.cfg();
    let (pool, on_disk) = cached(
        &ctx.run.out.join("pool.json"),
        |p: &PoolFile| p.rows.iter().all(|&r| r < ctx.p.grasps.len()),
        || {
            let picked = pool_rows(&ctx.p.filtered.scored, &Default::default(), cfg.pool, cfg.seed);
            Ok(PoolFile {
                rows: picked.iter().map(|p| p.0).collect(),
                why: picked.iter().map(|p| p.1.into()).collect(),
            })
        },
    )?;
    if pool.rows.is_empty() {
        return bad("no geometry-passing candidate for the training pool; sample more (--candidates)");
    }
    st.end("pool", &format!("{} grasps ({}): rows {:?}", pool.rows.len(), on_disk_word(on_disk), pool.rows));
    Ok(pool.rows)
}

fn on_disk_word(on_disk: bool) -> &'static str {
    if on_disk { "on disk" } else { "picked" }
}

/// Expert demonstrations on the pool: `demo_trials` scripted episodes per pool grasp.
fn base_demonstrations(ctx: &Ctx<'_>, pool: &[usize], st: &mut Stages) -> Result<Vec<Demo>> {
    let cfg = ctx.cfg();
    st.begin(&format!("expert demonstrations ({} grasps x {} trials, scripted planner)", pool.len(), cfg.demo_trials));
    let dir = ctx.abs.join("demos/base");
    let (file, sim) = (ctx.abs.join("demos/base.jsonl"), ctx.sim_with(None, Some(&dir)));
    let seeds = Seeds::PerCondition(cfg.seed ^ DEMO_SEEDS);
    let recs = ctx.rollouts(&ctx.batch(pool.to_vec(), cfg.demo_trials, seeds, &file, &sim))?;
    let set = read_demos(&dir, &recs)?;
    if set.demos.is_empty() {
        return bad(format!(
            "{}: none of the {} expert episodes succeeded ({} failed, {} never held the object), so there is nothing to \
             imitate; try more --demo-trials, a larger --pool, or another --seed",
            dir.display(),
            recs.len(),
            set.failed,
            set.missing
        ));
    }
    let steps: usize = set.demos.iter().map(|d| d.inputs.len()).sum();
    st.end(
        "demonstrations",
        &format!(
            "{} successful demonstrations ({steps} steps) of {} episodes; {} failed, {} without a grasp",
            set.demos.len(),
            recs.len(),
            set.failed,
            set.missing
        ),
    );
    Ok(set.demos)
}

fn bc_train(cfg: &LearnConfig, epochs: usize) -> TrainConfig {
    TrainConfig { epochs, batch_size: cfg.batch, lr: cfg.lr, val_fraction: 0.0, seed: cfg.seed }
}

/// Writes a policy's two files and its training record into `policy/`.
fn save_policy(dir: &Path, name: &str, p: &Policy, info: &TrainedPolicy) -> Result<PathBuf> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    crate::output::write_file(&dir.join(format!("{name}.safetensors")), &p.to_safetensors()?)?;
    write_json(&dir.join(format!("{name}.train.json")), info)?;
    // The JSON last: its presence means the policy is complete.
    let json = dir.join(format!("{name}.json"));
    crate::output::write_file(&json, p.config_json()?.as_bytes())?;
    Ok(json)
}

/// A policy written by an earlier run, if complete.
fn load_policy(dir: &Path, name: &str) -> Result<Option<(Policy, TrainedPolicy)>> {
    let json = dir.join(format!("{name}.json"));
    let Some(info) = read_json::<TrainedPolicy>(&dir.join(format!("{name}.train.json")))? else { return Ok(None) };
    if !json.exists() {
        return Ok(None);
    }
    let text = inputs::read_text(&json, inputs::Kind::LoopState)?;
    let bytes = inputs::read(&dir.join(format!("{name}.safetensors")), inputs::Kind::LoopState)?;
    let p = Policy::from_bytes(&text, &bytes).with_context(|| format!("{}: bad policy", json.display()))?;
    Ok(Some((p, info)))
}

/// The base policy: behaviour cloning on the successful expert demonstrations.
fn base_policy(ctx: &Ctx<'_>, demos: &[Demo], st: &mut Stages) -> Result<(Policy, TrainedPolicy)> {
    let cfg = ctx.cfg();
    st.begin(&format!("base policy (behaviour cloning, {} epochs)", cfg.epochs));
    let dir = ctx.abs.join("policy");
    if let Some((p, info)) = load_policy(&dir, "base")? {
        st.end("base policy", &format!("on disk ({} demonstrations)", info.demos));
        return Ok((p, info));
    }
    let samples = demos::samples(demos, |_| 1.0);
    let longest = demos.iter().map(|d| d.inputs.len()).max().unwrap_or(1);
    // The policy runs a little longer than the longest demonstration, then settles.
    #[allow(clippy::cast_possible_truncation)]
    let horizon = (longest + longest / 10 + 5) as u32;
    let t = ctx.p.task.spec.clone();
    let s = BcSettings {
        hidden: cfg.hidden.clone(),
        train: bc_train(cfg, cfg.epochs),
        ..BcSettings::new(&t.name, &t.env_id, horizon)
    };
    let start = std::time::Instant::now();
    let (p, history) = train_policy(&samples, &s).context("training the base policy")?;
    let info = TrainedPolicy {
        name: "base".into(),
        demos: demos.len(),
        samples: samples.len(),
        weight: samples.len() as f64,
        history,
        seconds: start.elapsed().as_secs_f64(),
    };
    save_policy(&dir, "base", &p, &info)?;
    let last = info.history.train_loss.last().copied().unwrap_or(f32::NAN);
    st.end(
        "base policy",
        &format!("{} samples, horizon {horizon} steps, final loss {last:.4} ({:.1} s)", samples.len(), info.seconds),
    );
    Ok((p, info))
}

/// A round of the base policy over the training pool (what attribution diagnoses).
fn policy_round(ctx: &Ctx<'_>, pool: &[usize], st: &mut Stages) -> Result<Vec<EpisodeRecord>> {
    let cfg = ctx.cfg();
    st.begin(&format!("base policy on the pool ({} grasps x {} trials)", pool.len(), cfg.round_trials));
    let (file, sim) =
        (ctx.abs.join("round/rollouts.jsonl"), ctx.sim_with(Some(&ctx.abs.join("policy/base.json")), None));
    let seeds = Seeds::PerCondition(cfg.seed ^ ROUND_SEEDS);
    let recs = ctx.rollouts(&ctx.batch(pool.to_vec(), cfg.round_trials, seeds, &file, &sim))?;
    let ok = recs.iter().filter(|r| r.is_ok()).count();
    let failed = recs.iter().filter(|r| r.is_ok() && !r.success_at_end).count();
    st.end("round", &format!("{ok} episodes, {failed} failed"));
    Ok(recs)
}

/// What attribution of the round gave.
pub struct Attribution {
    /// The routing (hard-P, `μ_ρ`, `w_P`), when attribution ran.
    pub routing: Option<RoutingExport>,
    /// The attributed risk head (`p_fuse(G2)` targets).
    pub risk: Option<RiskHead>,
    /// The risk head that counts every failure (`11`).
    pub risk_every_failure: Option<RiskHead>,
    /// Labels and scores of the attribution.
    pub metrics: Option<attribution::MetricsFile>,
    /// Why attribution did not run.
    pub skipped: Option<String>,
}

fn attribute(ctx: &Ctx<'_>, round: &[EpisodeRecord], st: &mut Stages) -> Result<Attribution> {
    st.begin("attribution of the round (weak labels, D, E, fusion, routing, risk heads)");
    let adir = ctx.abs.join("round/attribution");
    let (metrics, skipped) = crate::closed_loop::attribute_into(ctx.run.settings, round, &adir)?;
    let routing = if metrics.is_some() { read_json::<RoutingExport>(&adir.join("routing.json"))? } else { None };
    let risk = if metrics.is_some() { load_risk(&adir)? } else { None };
    let every = ctx.abs.join("round/risk-every-failure");
    let risk_every_failure = if ctx.run.variants.iter().any(|v| v.grasp_side() == GraspSide::EveryFailure) {
        if load_risk(&every)?.is_none() {
            attribution::every_failure_risk_head(round, ctx.cfg().seed, &every)?;
        }
        load_risk(&every)?
    } else {
        None
    };
    let result = match (&metrics, &skipped) {
        (Some(m), _) => format!(
            "labels G1 {} G2 {} P {} success {}; hard-P conditions {}",
            m.labels.g1, m.labels.g2, m.labels.p, m.labels.success, m.hard_p
        ),
        (None, Some(why)) => format!("attribution skipped: {why}"),
        (None, None) => String::new(),
    };
    st.end("attribution", &result);
    Ok(Attribution { routing, risk, risk_every_failure, metrics, skipped })
}

type SideOut = (&'static str, PathBuf, TrainedPolicy, StartsFile);

/// One planning side: its starts, expert demonstrations from them, the fine-tuned policy.
#[allow(clippy::too_many_arguments)]
fn planning_side(
    ctx: &Ctx<'_>,
    side: PlanningSide,
    round: &[EpisodeRecord],
    attr: &Attribution,
    base: &Policy,
    base_demos: &[Demo],
    st: &mut Stages,
) -> Result<SideOut> {
    let cfg = ctx.cfg();
    let name = if side == PlanningSide::Routed { "gtpfa" } else { "every-failure" };
    let sdir = ctx.abs.join("fine-tune").join(name);
    st.begin(&format!("planning side `{name}`: starts and expert demonstrations"));
    std::fs::create_dir_all(&sdir).with_context(|| format!("creating {}", sdir.display()))?;
    let failures = failure_starts(round);
    let budget = cfg.fine_tune_demos.min(failures.len());
    let (starts, on_disk) = cached(
        &sdir.join("starts.json"),
        |_| true,
        || choose_starts(side, name, round, attr, failures.clone(), budget, cfg.seed),
    )?;
    let note = if on_disk { "on disk" } else { "chosen" };
    // One row per start: the start's grasp, its seed as trial 0's.
    let grasps: Vec<Grasp> = starts.starts.iter().map(|s| ctx.p.grasps[s.grasp_index]).collect();
    let seeds = Seeds::ByRow(Arc::new(starts.starts.iter().map(|s| s.seed).collect()));
    let demo_dir = sdir.join("demos");
    let recs = if starts.starts.is_empty() {
        Vec::new()
    } else {
        let (file, sim) = (sdir.join("demos.jsonl"), ctx.sim_with(None, Some(&demo_dir)));
        ctx.rollouts(&Batch {
            grasps: &grasps,
            source: format!("the starts of {}", sdir.join("starts.json").display()),
            ..ctx.batch((0..grasps.len()).collect(), 1, seeds, &file, &sim)
        })?
    };
    let set = if recs.is_empty() { DemoSet::default() } else { read_demos(&demo_dir, &recs)? };
    for n in &starts.notes {
        eprintln!("note: {n}");
    }
    st.end(
        &format!("starts `{name}`"),
        &format!(
            "{} starts ({note}), {} successful expert demonstrations, {} failed, {} without a grasp",
            starts.starts.len(),
            set.demos.len(),
            set.failed,
            set.missing
        ),
    );

    st.begin(&format!("planning side `{name}`: fine-tuning ({} epochs)", cfg.fine_tune_epochs));
    let pdir = ctx.abs.join("policy");
    let path = pdir.join(format!("{name}.json"));
    if let Some((_, info)) = load_policy(&pdir, name)? {
        st.end(&format!("fine-tune `{name}`"), "on disk");
        return Ok((name, path, info, starts));
    }
    // Old data with weight 1, new demonstrations with their start's weight.
    let weight_of = |d: &Demo| starts.starts.get(d.row).map_or(0.0, |s| s.weight);
    let mut samples = demos::samples(base_demos, |_| 1.0);
    let new = demos::samples(&set.demos, weight_of);
    let new_weight: f64 = new.iter().map(|s| f64::from(s.weight)).sum();
    samples.extend(new);
    let start = std::time::Instant::now();
    let (p, history) = fine_tune(base, &samples, &bc_train(cfg, cfg.fine_tune_epochs))
        .with_context(|| format!("fine-tuning the `{name}` policy"))?;
    let info = TrainedPolicy {
        name: name.into(),
        demos: base_demos.len() + set.demos.len(),
        samples: samples.iter().filter(|s| s.weight > 0.0).count(),
        weight: samples.iter().map(|s| f64::from(s.weight)).sum(),
        history,
        seconds: start.elapsed().as_secs_f64(),
    };
    save_policy(&pdir, name, &p, &info)?;
    st.end(
        &format!("fine-tune `{name}`"),
        &format!(
            "{} new demonstrations of total weight {new_weight:.1} (in steps) on top of {} old ({:.1} s)",
            set.demos.len(),
            base_demos.len(),
            info.seconds
        ),
    );
    Ok((name, path, info, starts))
}

/// The starts of a planning side: every failure (a seeded subset of `budget`), or GTP-FA's
/// routed starts (`budget` of them).
fn choose_starts(
    side: PlanningSide,
    name: &str,
    round: &[EpisodeRecord],
    attr: &Attribution,
    mut failures: Vec<Start>,
    budget: usize,
    seed: u64,
) -> Result<StartsFile> {
    let mut notes = Vec::new();
    if budget == 0 {
        notes.push("the base policy failed no trial of the round: nothing to fine-tune on".into());
    }
    match side {
        PlanningSide::Routed => {
            let routing = match &attr.routing {
                Some(r) => r.clone(),
                None => {
                    notes.push(format!(
                        "no attribution ({}): GTP-FA's starts come from the uniform distribution over the pool",
                        attr.skipped.as_deref().unwrap_or("no routing")
                    ));
                    let mut pool: Vec<usize> = round.iter().filter(|r| r.is_ok()).map(|r| r.grasp_index).collect();
                    pool.dedup();
                    if pool.is_empty() {
                        return bad("the round has no finished episode to draw starts from");
                    }
                    routing_export(&[], &pool, &HardPConfig::default(), 0.0)?
                }
            };
            let RoutedStarts { starts, rho, hard, note } = routed_starts(round, &routing, budget, seed)?;
            notes.extend(note);
            Ok(StartsFile { side: name.into(), starts, rho: Some(rho), hard, notes })
        }
        _ => {
            if failures.len() > budget {
                // A seeded subset: the failures ordered by a hash of (seed, grasp, trial).
                failures.sort_by_key(|s| trial_seed(seed ^ 0x0f41, s.grasp_index, s.trial.unwrap_or(0)));
                failures.truncate(budget);
                failures.sort_by_key(|s| (s.grasp_index, s.trial));
            }
            Ok(StartsFile { side: name.into(), starts: failures, rho: None, hard: Vec::new(), notes })
        }
    }
}

/// One variant's evaluation: its grasp (argmax of its score) and policy on the shared seeds.
fn evaluate(
    ctx: &Ctx<'_>,
    v: Variant,
    attr: &Attribution,
    policies: &BTreeMap<&'static str, (PathBuf, TrainedPolicy, Option<StartsFile>)>,
    st: &mut Stages,
) -> Result<VariantResult> {
    let cfg = ctx.cfg();
    let (risk, why): (&dyn RiskModel, &str) = match v.grasp_side() {
        GraspSide::SBase => (&NoRisk, "argmax s_base"),
        GraspSide::Attributed => match &attr.risk {
            Some(r) => (r, "argmax S, attributed risk head"),
            None => (&NoRisk, "argmax S without risk (no attributed risk head)"),
        },
        GraspSide::EveryFailure => match &attr.risk_every_failure {
            Some(r) => (r, "argmax S, every-failure risk head"),
            None => (&NoRisk, "argmax S without risk"),
        },
    };
    let row = if v.grasp_side() == GraspSide::SBase {
        by_s_base(&ctx.p.filtered.scored).first().copied()
    } else {
        argmax(&ctx.p.scores(risk)).map(|s| s.index)
    };
    let Some(row) = row else { return bad("no eligible candidate to evaluate; sample more (--candidates)") };
    let policy = match v.planning_side() {
        PlanningSide::None => "base",
        PlanningSide::EveryFailure => "every-failure",
        PlanningSide::Routed => "gtpfa",
    };
    let (path, _, _) = &policies[policy];
    st.begin(&format!("evaluate `{v}`: grasp {row} ({why}), policy `{policy}`, {} trials", cfg.eval_trials));
    // Variants with the same grasp and policy share their records (the seeds are shared).
    let file = ctx.abs.join("eval").join(format!("{policy}-g{row}.jsonl"));
    let sim = ctx.sim_with(Some(path), None);
    let recs = ctx.rollouts(&ctx.batch(vec![row], cfg.eval_trials, eval_seeds(cfg.seed), &file, &sim))?;
    let res = VariantResult::of(v, row, why, policy, &recs);
    st.end(&format!("evaluate `{v}`"), &res.line());
    Ok(res)
}
