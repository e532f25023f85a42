//! The closed loop of GTP-FA on one task, stage by stage into one folder (the library behind
//! `gtpfa loop`).
//!
//! sample → check → prior → score → (per iteration: pool → rollouts → weak labels, D, E,
//! fusion, risk head → re-score) → select top-k per method → paired evaluation rollouts →
//! report. Every stage writes its output into the folder and is skipped on a rerun when that
//! output exists ([`store::cached`]); rollouts resume record by record.

mod config;
pub(crate) mod store;

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use gtpfa::attribution::nn::RiskHead;
use gtpfa::check::{CheckConfig, GraspReport};
use gtpfa::episode::EpisodeRecord;
use gtpfa::grasp::Grasp;
use gtpfa::gripper::Gripper;
use gtpfa::pipeline::{
    FilterInput, Filtered, Method, MethodRows, NoRisk, RiskModel, ScoredCandidate, Selection, SelectionWeights,
    pool_rows, score_candidates, select_all, top_k,
};
use gtpfa::prior::TaskPrior;
use gtpfa::sampler::AntipodalSampler;
use gtpfa::task::Task;
use serde::{Deserialize, Serialize};

pub use self::config::{LoopConfig, config_diff};
use self::store::{Stages, cached, cached_as, claim_folder, read_json, write_json};
use crate::attribution::{self, AttributionError, MetricsFile, Settings};
use crate::inputs::{self, bad};
use crate::loop_report::{self, IterationSummary, ObbNote, Summary};
use crate::rollout::obb::{ObbGrasp, maniskill_obb_grasp};
use crate::rollout::{self, Batch, Seeds, SimArgs};

/// One loop run: its settings, where it writes, how it simulates.
#[derive(Debug)]
pub struct LoopRun<'a> {
    /// The numbers (written to `loop.json`; a rerun in the same folder must match them).
    pub config: LoopConfig,
    /// Labelling and training settings (the same values as in `config`).
    pub settings: &'a Settings,
    /// Simulation settings.
    pub sim: &'a SimArgs,
    /// The output folder.
    pub out: &'a Path,
    /// Evaluate ManiSkill's own OBB grasp as a fourth method.
    pub maniskill_obb: bool,
    /// Evaluate ManiSkill's own hand-written solution (its own grasp and planner) on the same
    /// seeds and perturbations, where the task has one.
    pub maniskill_solution: bool,
    /// Trials of ManiSkill's OBB grasp and of its solution (at least the evaluation's: the
    /// first ones share the methods' seeds).
    pub baseline_trials: u32,
    /// The command line, for the report.
    pub command: String,
}

/// The seed base of the evaluation trials (a stream apart from the pool trials').
pub fn eval_seeds(seed: u64) -> Seeds {
    Seeds::Shared(seed.wrapping_add(1))
}

/// The candidates of a task with their checks and prior: what the loop's and `gtpfa learn`'s
/// stages after the first three read.
pub(crate) struct Prepared {
    pub task: Task,
    pub gripper: Gripper,
    pub prior: TaskPrior,
    pub weights: SelectionWeights,
    pub cand_path: PathBuf,
    pub grasps: Vec<Grasp>,
    /// Geometry reports and prior verdicts of the candidates (the pipeline's stages 1 and 2),
    /// scored without risk.
    pub filtered: Filtered,
}

impl Prepared {
    /// Scores of every candidate with `risk`.
    pub fn scores(&self, risk: &dyn RiskModel) -> Vec<ScoredCandidate> {
        score_candidates(&self.grasps, &self.filtered.reports, &self.filtered.verdicts, self.weights, risk)
    }
}

/// What every stage reads: the run, the task and the candidates with their checks and prior.
struct Ctx<'a> {
    run: &'a LoopRun<'a>,
    p: Prepared,
}

/// What the iterations carry forward.
#[derive(Default)]
struct State {
    used: BTreeSet<usize>,
    all_records: Vec<EpisodeRecord>,
    risk: Option<(usize, RiskHead)>,
    iterations: Vec<IterationSummary>,
}

impl State {
    fn risk_from(&self) -> Option<usize> {
        self.risk.as_ref().map(|(i, _)| *i)
    }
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

/// Runs the loop; returns the summary it wrote (with `report.md` and the plots).
pub fn run(r: &LoopRun<'_>) -> Result<Summary> {
    let task = inputs::task(&r.config.task, None)?;
    if task.spec.env_id.ends_with("-real") {
        return bad(format!("task `{}` has no simulator environment ({})", task.spec.name, task.spec.env_id));
    }
    claim_folder(r.out, "loop.json", &r.config)?;
    let solution_stage = r.maniskill_solution && MANISKILL_SOLUTIONS.contains(&task.spec.name.as_str());
    let mut st = Stages::new(3 + 4 * r.config.iters + 3 + usize::from(solution_stage));
    let ctx = prepare(r, task, &mut st)?;
    // Stage 3 of `prepare` scored without risk: those are the prior scores.
    let prior_scores = ctx.p.filtered.scored.clone();
    let mut state = State::default();
    let mut current = prior_scores.clone();
    for it in 0..r.config.iters {
        current = iteration(&ctx, &mut state, &current, &prior_scores, it, &mut st)?;
    }
    let (selection, eval_grasps, prior_ext, full_ext, reports_ext, obb_note) =
        select(&ctx, &state, &prior_scores, current, &mut st)?;
    let eval = evaluate(&ctx, &selection, &eval_grasps, &mut st)?;
    let solution = evaluate_solution(&ctx, &eval_grasps, &mut st)?;

    st.begin("report");
    let cfg = &r.config;
    let summary = Summary {
        format: "gtpfa.loop-summary".into(),
        task: ctx.p.task.spec.name.clone(),
        env_id: ctx.p.task.spec.env_id.clone(),
        seed: cfg.seed,
        candidates: ctx.p.filtered.counts,
        iterations: state.iterations,
        top_k: cfg.top_k,
        eval_trials: cfg.eval_trials,
        eval_seeds: (0..cfg.eval_trials).map(|t| eval_seeds(cfg.seed).of(0, t)).collect(),
        methods: {
            let mut m = loop_report::method_results(&selection, &eval);
            m.extend(solution.as_ref().ok().cloned());
            m
        },
        maniskill_obb: obb_note,
        maniskill_solution_missing: solution.err(),
        baseline_trials: Some(r.baseline_trials.max(cfg.eval_trials)),
    };
    let detail = loop_report::selection_detail(&selection, &prior_ext, &full_ext, &reports_ext, &eval);
    let files = loop_report::write(r.out, &serde_json::to_value(cfg)?, &summary, &detail, &r.command, &st.timings)?;
    st.end("report", &format!("{} and {} plots", r.out.join("report.md").display(), files));
    Ok(summary)
}

/// Stages 1–3: candidates, geometry checks, prior.
fn prepare<'a>(r: &'a LoopRun<'a>, task: Task, st: &mut Stages) -> Result<Ctx<'a>> {
    let weights = SelectionWeights { lambda: r.config.lambda, beta: r.config.beta };
    let p = prepare_candidates(r.out, r.config.candidates, r.config.seed, weights, task, st)?;
    Ok(Ctx { run: r, p })
}

/// Stages 1–3 into folder `out`: `n` candidates sampled with `seed` (`candidates.npy`, read
/// back when there), geometry checks (`check.json`), prior and scores without risk.
pub(crate) fn prepare_candidates(
    out: &Path,
    n: usize,
    seed: u64,
    weights: SelectionWeights,
    task: Task,
    st: &mut Stages,
) -> Result<Prepared> {
    let gripper = Gripper::panda();
    let name = task.spec.name.clone();
    let placed = &task.scene.objects[task.target];
    st.begin("sample candidates");
    let cand_path = out.join("candidates.npy");
    let (grasps, note) = if cand_path.exists() {
        (inputs::candidates(&cand_path)?, "on disk")
    } else {
        let g = AntipodalSampler::in_scene(&task.scene, task.target, &gripper).sample(n, seed);
        inputs::write_candidates(&cand_path, &g)?;
        (g, "sampled")
    };
    if grasps.is_empty() {
        return bad(format!("{}: the sampler found no candidates on `{}`", cand_path.display(), placed.model.name));
    }
    st.end("sample", &format!("{} candidates {note} ({})", grasps.len(), cand_path.display()));

    let prior = TaskPrior::builtin(&name, &placed.model).with_context(|| format!("built-in prior of `{name}`"))?;
    let check = CheckConfig::default();
    let input = FilterInput::new(&task.scene, task.target, &gripper, &prior.compiled, &check);
    st.begin("geometry checks");
    let mut filtered = Filtered::default();
    let (reports, on_disk) = cached_as(
        &out.join("check.json"),
        |r: &Vec<GraspReport>| r.len() == grasps.len(),
        || {
            filtered.check(&input, &grasps);
            Ok(std::mem::take(&mut filtered.reports))
        },
        |r| Ok(serde_json::to_vec(r)?),
    )?;
    filtered.reports = reports;
    let passing = filtered.reports.iter().filter(|r| r.pass).count();
    let note = if on_disk { "on disk" } else { "checked" };
    st.end("check", &format!("{passing} of {} pass ({note})", filtered.reports.len()));

    st.begin("task prior and scores (S = s_base + λ·s_prior)");
    filtered.evaluate_prior(&input, &grasps);
    filtered.score(&grasps, weights, &NoRisk);
    let c = filtered.counts;
    st.end("prior", &format!("keep {}, buffer {}, drop {} of the passing", c.keep, c.buffer, c.drop));
    Ok(Prepared { task, gripper, prior, weights, cand_path, grasps, filtered })
}

/// One iteration: pool, rollouts, attribution, re-score. Returns the new scores.
fn iteration(
    ctx: &Ctx<'_>,
    state: &mut State,
    current: &[ScoredCandidate],
    prior_scores: &[ScoredCandidate],
    it: usize,
    st: &mut Stages,
) -> Result<Vec<ScoredCandidate>> {
    let cfg = &ctx.run.config;
    let iters = cfg.iters;
    let idir = ctx.run.out.join(format!("iter-{it}"));
    std::fs::create_dir_all(&idir).with_context(|| format!("creating {}", idir.display()))?;

    st.begin(&format!("iteration {}/{iters}: grasp pool", it + 1));
    let pool_path = idir.join("pool.json");
    let (pool, on_disk) = cached(
        &pool_path,
        |_| true,
        || {
            let picked = pool_rows(current, &state.used, cfg.pool, cfg.seed.wrapping_add(it as u64));
            Ok(PoolFile {
                rows: picked.iter().map(|p| p.0).collect(),
                why: picked.iter().map(|p| p.1.to_string()).collect(),
            })
        },
    )?;
    if let Some(&r) = pool.rows.iter().find(|&&r| r >= ctx.p.grasps.len()) {
        return bad(format!("{}: row {r} is not a candidate", pool_path.display()));
    }
    if pool.rows.is_empty() {
        return bad(format!(
            "iteration {it}: no geometry-passing candidate left for the pool; sample more (--candidates)"
        ));
    }
    state.used.extend(pool.rows.iter().copied());
    let note = if on_disk { "on disk" } else { "picked" };
    st.end("pool", &format!("{} grasps ({note}): rows {:?}", pool.rows.len(), pool.rows));

    st.begin(&format!("iteration {}/{iters}: rollouts ({} grasps x {} trials)", it + 1, pool.rows.len(), cfg.trials));
    let out = rollout::run_batch(&Batch {
        task: &ctx.p.task,
        grasps: &ctx.p.grasps,
        source: ctx.p.cand_path.display().to_string(),
        rows: pool.rows.clone(),
        k: cfg.trials,
        seeds: Seeds::PerCondition(cfg.seed),
        out: &idir.join("pool.jsonl"),
        resume: true,
        sim: ctx.run.sim,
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
    state.all_records.extend(recs.iter().cloned());

    st.begin(&format!("iteration {}/{iters}: weak labels, D, E, fusion, risk head", it + 1));
    let adir = idir.join("attribution");
    let last = it + 1 == iters;
    let (metrics, skipped) = attribute(ctx.run.settings, &state.all_records, last && cfg.sweep, &adir, st)?;
    if metrics.is_some()
        && let Some(head) = load_risk(&adir)?
    {
        state.risk = Some((it, head));
    }

    st.begin(&format!("iteration {}/{iters}: re-score (S = s_base + λ·s_prior − β·r)", it + 1));
    let next = match &state.risk {
        Some((_, head)) => ctx.p.scores(head),
        None => prior_scores.to_vec(),
    };
    let top: Vec<usize> = top_k(&next, cfg.top_k).iter().map(|s| s.index).collect();
    let mean_risk = loop_report::mean(next.iter().filter(|s| s.eligible()).map(|s| f64::from(s.risk)));
    let head = match &state.risk {
        Some((i, _)) => format!("risk head of iteration {i}, mean risk of eligible {:.3}", mean_risk.unwrap_or(0.0)),
        None => "no risk head yet (r = 0)".into(),
    };
    st.end("re-score", &format!("{head}; top {} now {top:?}", cfg.top_k));
    state.iterations.push(IterationSummary {
        iter: it,
        pool: pool.rows,
        pool_why: pool.why,
        episodes: recs.iter().filter(|r| r.is_ok()).count(),
        success_at_end: loop_report::success_rate(&recs, |r| r.success_at_end),
        records_trained_on: state.all_records.len(),
        attribution: metrics,
        skipped,
        risk_from: state.risk_from(),
    });
    Ok(next)
}

/// Attribution on the records so far: `metrics.json` (or `skipped.json` when there was too
/// little data) read from `adir`, else trained and written there.
fn attribute(
    settings: &Settings,
    records: &[EpisodeRecord],
    sweep: bool,
    adir: &Path,
    st: &mut Stages,
) -> Result<(Option<MetricsFile>, Option<String>)> {
    let (metrics, skipped, note) = attribute_in(settings, records, sweep, adir)?;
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
    Ok((metrics, skipped))
}

/// Attribution of `records` into `adir` (models, `routing.json`, `metrics.json`), or what an
/// earlier run left there: the metrics, or why there was too little data (`skipped.json`).
pub(crate) fn attribute_into(
    settings: &Settings,
    records: &[EpisodeRecord],
    adir: &Path,
) -> Result<(Option<MetricsFile>, Option<String>)> {
    let (m, s, _) = attribute_in(settings, records, false, adir)?;
    Ok((m, s))
}

type Attributed = (Option<MetricsFile>, Option<String>, &'static str);

fn attribute_in(settings: &Settings, records: &[EpisodeRecord], sweep: bool, adir: &Path) -> Result<Attributed> {
    let metrics_path = adir.join("metrics.json");
    let skipped_path = adir.join("skipped.json");
    Ok(if let Some(m) = read_json::<MetricsFile>(&metrics_path)? {
        (Some(m), None, "on disk")
    } else if let Some(s) = read_json::<Skipped>(&skipped_path)? {
        (None, Some(s.reason), "on disk")
    } else {
        let mut pooled = records.to_vec();
        pooled.sort_by_key(|r| (r.grasp_index, r.trial));
        match attribution::analyse(settings, &pooled, sweep, Some(adir)) {
            Ok(m) => (Some(m), None, "trained"),
            // Too few labelled failures, degenerate training data: the run goes on without a
            // new risk head and the report says why.
            Err(e @ (AttributionError::NotEnoughData(_) | AttributionError::Degenerate { .. })) => {
                std::fs::create_dir_all(adir).with_context(|| format!("creating {}", adir.display()))?;
                let reason = e.to_string();
                write_json(&skipped_path, &Skipped { reason: reason.clone() })?;
                (None, Some(reason), "skipped")
            }
            Err(AttributionError::Other(e)) => return Err(e),
        }
    })
}

/// The risk head of a models folder (`risk.json` + `risk.safetensors`), `None` when it has none.
pub(crate) fn load_risk(dir: &Path) -> Result<Option<RiskHead>> {
    let (json, st) = (dir.join("risk.json"), dir.join("risk.safetensors"));
    if !json.exists() || !st.exists() {
        return Ok(None);
    }
    let text = inputs::read_text(&json, inputs::Kind::LoopState)?;
    let bytes = inputs::read(&st, inputs::Kind::LoopState)?;
    Ok(Some(RiskHead::from_bytes(&text, &bytes).with_context(|| format!("{}: bad risk head", dir.display()))?))
}

type Selected = (Selection, Vec<Grasp>, Vec<ScoredCandidate>, Vec<ScoredCandidate>, Vec<GraspReport>, ObbNote);

/// Top-k per method (and ManiSkill's OBB grasp, appended after the candidates as one more
/// evaluation row): the selection, the evaluation's grasps and their scores and reports.
fn select(
    ctx: &Ctx<'_>,
    state: &State,
    prior_scores: &[ScoredCandidate],
    full: Vec<ScoredCandidate>,
    st: &mut Stages,
) -> Result<Selected> {
    let cfg = &ctx.run.config;
    st.begin(&format!("select top {} per method", cfg.top_k));
    let edir = ctx.run.out.join("eval");
    std::fs::create_dir_all(&edir).with_context(|| format!("creating {}", edir.display()))?;
    let obb = maniskill_obb(ctx, &edir)?;
    let mut eval_grasps = ctx.p.grasps.clone();
    let (mut prior_ext, mut full_ext, mut reports_ext) =
        (prior_scores.to_vec(), full.clone(), ctx.p.filtered.reports.clone());
    let obb_note = match &obb {
        Ok(o) => {
            let row = ctx.p.grasps.len();
            let check = CheckConfig::default();
            let task = &ctx.p.task;
            let input = FilterInput::new(&task.scene, task.target, &ctx.p.gripper, &ctx.p.prior.compiled, &check);
            let one = std::slice::from_ref(&o.grasp);
            let mut f = Filtered::run(&input, one, ctx.p.weights, &NoRisk);
            let mut p = f.scored.remove(0);
            if let Some((_, head)) = &state.risk {
                f.score(one, ctx.p.weights, head);
            } else {
                f.score(one, ctx.p.weights, &NoRisk);
            }
            let mut full_one = f.scored.remove(0);
            (p.index, full_one.index) = (row, row);
            prior_ext.push(p);
            full_ext.push(full_one);
            reports_ext.extend(f.reports);
            eval_grasps.push(o.grasp);
            ObbNote { row: Some(row), text: o.source.clone() }
        }
        Err(why) => ObbNote { row: None, text: why.clone() },
    };
    let sel_path = edir.join("selection.json");
    let (selection, on_disk) = cached(
        &sel_path,
        |_| true,
        || {
            let mut s = select_all(prior_scores, &full, cfg.top_k, state.risk_from());
            if let Some(row) = obb_note.row {
                s.methods.push(MethodRows { method: Method::ManiSkillObb, rows: vec![row] });
            }
            Ok(s)
        },
    )?;
    let rows = selection.union();
    if rows.is_empty() {
        return bad("no eligible candidate for any method; sample more (--candidates)");
    }
    if let Some(&r) = rows.iter().find(|&&r| r >= eval_grasps.len()) {
        return bad(format!("{}: row {r} is not a candidate", sel_path.display()));
    }
    let picks: Vec<String> = selection.methods.iter().map(|m| format!("{} {:?}", m.method.name(), m.rows)).collect();
    let note = if on_disk { "on disk" } else { "selected" };
    st.end("select", &format!("{note}: {}", picks.join(", ")));
    Ok((selection, eval_grasps, prior_ext, full_ext, reports_ext, obb_note))
}

/// The evaluation rollouts: every selected grasp on the same trial seeds.
fn evaluate(
    ctx: &Ctx<'_>,
    selection: &Selection,
    eval_grasps: &[Grasp],
    st: &mut Stages,
) -> Result<Vec<EpisodeRecord>> {
    let cfg = &ctx.run.config;
    let rows = selection.union();
    st.begin(&format!("evaluation rollouts ({} grasps x {} trials, shared seeds)", rows.len(), cfg.eval_trials));
    let out = rollout::run_batch(&Batch {
        task: &ctx.p.task,
        grasps: eval_grasps,
        source: ctx.p.cand_path.display().to_string(),
        rows,
        k: cfg.eval_trials,
        seeds: eval_seeds(cfg.seed),
        out: &ctx.run.out.join("eval").join("eval.jsonl"),
        resume: true,
        sim: ctx.run.sim,
    })?;
    let (mut written, existing, mut eval) = (out.tally.written, out.existing, out.records);
    // ManiSkill's OBB grasp, a reference, gets its own number of trials (the first ones are
    // the shared seeds, run above).
    let obb_rows: Vec<usize> =
        selection.methods.iter().filter(|m| m.method == Method::ManiSkillObb).flat_map(|m| m.rows.clone()).collect();
    if ctx.run.baseline_trials > cfg.eval_trials && !obb_rows.is_empty() {
        let more = rollout::run_batch(&Batch {
            task: &ctx.p.task,
            grasps: eval_grasps,
            source: ctx.p.cand_path.display().to_string(),
            rows: obb_rows,
            k: ctx.run.baseline_trials,
            seeds: eval_seeds(cfg.seed),
            out: &ctx.run.out.join("eval").join("eval.jsonl"),
            resume: true,
            sim: ctx.run.sim,
        })?;
        (written, eval) = (written + more.tally.written, more.records);
    }
    // Only the trials asked for now: a folder run before with more trials keeps them on disk.
    let obb: BTreeSet<usize> =
        selection.methods.iter().filter(|m| m.method == Method::ManiSkillObb).flat_map(|m| m.rows.clone()).collect();
    let refs = ctx.run.baseline_trials.max(cfg.eval_trials);
    eval.retain(|r| r.trial < if obb.contains(&r.grasp_index) { refs } else { cfg.eval_trials });
    eval.sort_by_key(EpisodeRecord::key);
    let results = loop_report::method_results(selection, &eval);
    let rates: Vec<String> =
        results.iter().map(|m| format!("{} {}", m.method.name(), loop_report::fmt_rate(m.success_at_end))).collect();
    st.end("evaluation", &format!("{written} new episodes, {existing} on disk; success_at_end {}", rates.join(", ")));
    Ok(eval)
}

/// The tasks whose ManiSkill solution the worker runs (`gtpfa_sapien.solution.SOLUTIONS`; a
/// Python test checks the two lists agree).
pub const MANISKILL_SOLUTIONS: &[&str] =
    &["lift-peg-upright", "pick-cube", "place-sphere", "pull-cube", "pull-cube-tool", "push-cube", "stack-cube"];

/// ManiSkill's own solution of the task on the evaluation seeds (`eval/solution.jsonl`, resumed
/// like the others): its rates as a method with no grasp row, or why there are none.
fn evaluate_solution(
    ctx: &Ctx<'_>,
    eval_grasps: &[Grasp],
    st: &mut Stages,
) -> Result<std::result::Result<loop_report::MethodResult, String>> {
    let cfg = &ctx.run.config;
    let name = ctx.p.task.spec.name.as_str();
    if !ctx.run.maniskill_solution {
        return Ok(Err("left out (--no-maniskill-solution)".into()));
    }
    if !MANISKILL_SOLUTIONS.contains(&name) {
        return Ok(Err(format!("task `{name}` has no ManiSkill motion-planning solution")));
    }
    let Some(any) = eval_grasps.first() else {
        return Ok(Err("no candidate to carry the request".into()));
    };
    let k = ctx.run.baseline_trials.max(cfg.eval_trials);
    st.begin(&format!("ManiSkill's solution through its own code ({k} trials, the evaluation's seeds)"));
    let mut sim = ctx.run.sim.clone();
    sim.maniskill_solution = true;
    // The worker ignores the grasp of a solution request; row 0 of a one-grasp list names it.
    let out = rollout::run_batch(&Batch {
        task: &ctx.p.task,
        grasps: std::slice::from_ref(any),
        source: format!("ManiSkill's {} solution", ctx.p.task.spec.env_id),
        rows: vec![0],
        k,
        seeds: eval_seeds(cfg.seed),
        out: &ctx.run.out.join("eval").join("solution.jsonl"),
        resume: true,
        sim: &sim,
    })?;
    let recs: Vec<EpisodeRecord> = out.records.into_iter().filter(|r| r.trial < k).collect();
    let result = loop_report::MethodResult {
        method: Method::ManiSkillSolution,
        rows: Vec::new(),
        episodes: recs.iter().filter(|r| r.is_ok()).count(),
        errors: recs.iter().filter(|r| !r.is_ok()).count(),
        success_once: loop_report::success_rate(&recs, |r| r.success_once),
        success_at_end: loop_report::success_rate(&recs, |r| r.success_at_end),
        seeds: recs.iter().map(|r| r.seed).collect::<BTreeSet<_>>().into_iter().collect(),
    };
    st.end(
        "solution",
        &format!(
            "{} new episodes, {} on disk; success_at_end {}",
            out.tally.written,
            out.existing,
            loop_report::fmt_rate(result.success_at_end)
        ),
    );
    Ok(Ok(result))
}

/// What `eval/obb_grasp.json` holds: ManiSkill's grasp of the task, or why there is none.
#[derive(Serialize, Deserialize)]
struct ObbFile {
    grasp: Option<ObbGrasp>,
    reason: Option<String>,
}

/// ManiSkill's OBB grasp of the task at the first evaluation seed's reset (asked of a worker
/// once, then read from `eval/obb_grasp.json`), or why there is none.
fn maniskill_obb(ctx: &Ctx<'_>, edir: &Path) -> Result<std::result::Result<ObbGrasp, String>> {
    if !ctx.run.maniskill_obb {
        return Ok(Err("left out (--no-maniskill-obb)".into()));
    }
    let seed = eval_seeds(ctx.run.config.seed).of(0, 0);
    let (file, _) = cached(
        &edir.join("obb_grasp.json"),
        |_| true,
        || {
            Ok(match maniskill_obb_grasp(ctx.run.sim, &ctx.p.task, seed)? {
                Ok(g) => ObbFile { grasp: Some(g), reason: None },
                Err(why) => ObbFile { grasp: None, reason: Some(why) },
            })
        },
    )?;
    Ok(file.grasp.ok_or_else(|| file.reason.unwrap_or_default()))
}
