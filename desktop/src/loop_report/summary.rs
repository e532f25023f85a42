//! What `gtpfa loop` measured: `summary.json` ([`Summary`]) and the per-method, per-iteration
//! and per-grasp numbers in it. Pure functions of their inputs.

use std::collections::BTreeSet;

use gtpfa::check::GraspReport;
use gtpfa::episode::EpisodeRecord;
use gtpfa::pipeline::{Bucket, Counts, Method, ScoredCandidate, Selection};
use serde::{Deserialize, Serialize};

use crate::attribution::MetricsFile;

/// Mean of the values, `None` for none.
pub fn mean(values: impl Iterator<Item = f64>) -> Option<f64> {
    let (s, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    #[allow(clippy::cast_precision_loss)]
    (n > 0).then(|| s / n as f64)
}

/// Fraction of the records with an outcome for which `hit` holds.
pub fn success_rate(recs: &[EpisodeRecord], hit: impl Fn(&EpisodeRecord) -> bool) -> Option<f64> {
    mean(recs.iter().filter(|r| r.is_ok()).map(|r| if hit(r) { 1.0 } else { 0.0 }))
}

/// A rate with three decimals, `—` for none.
pub fn fmt_rate(v: Option<f64>) -> String {
    v.map_or_else(|| "—".into(), |v| format!("{v:.3}"))
}

/// One method's evaluation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MethodResult {
    /// The method.
    pub method: Method,
    /// Its grasps, best first.
    pub rows: Vec<usize>,
    /// Episodes with an outcome on those grasps.
    pub episodes: usize,
    /// Episodes without an outcome (worker errors), left out of the rates.
    pub errors: usize,
    /// Mean success_once.
    pub success_once: Option<f64>,
    /// Mean success_at_end.
    pub success_at_end: Option<f64>,
    /// Trial seeds used (sorted, unique).
    pub seeds: Vec<u64>,
}

/// Each method's rates over the evaluation records of its grasps.
pub fn method_results(sel: &Selection, eval: &[EpisodeRecord]) -> Vec<MethodResult> {
    sel.methods
        .iter()
        .map(|m| {
            let rows: BTreeSet<usize> = m.rows.iter().copied().collect();
            let mine: Vec<EpisodeRecord> = eval.iter().filter(|r| rows.contains(&r.grasp_index)).cloned().collect();
            MethodResult {
                method: m.method,
                rows: m.rows.clone(),
                episodes: mine.iter().filter(|r| r.is_ok()).count(),
                errors: mine.iter().filter(|r| !r.is_ok()).count(),
                success_once: success_rate(&mine, |r| r.success_once),
                success_at_end: success_rate(&mine, |r| r.success_at_end),
                seeds: mine.iter().map(|r| r.seed).collect::<BTreeSet<_>>().into_iter().collect(),
            }
        })
        .collect()
}

/// One iteration of the loop.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct IterationSummary {
    /// 0-based.
    pub iter: usize,
    /// Pool rows.
    pub pool: Vec<usize>,
    /// Why each was picked.
    pub pool_why: Vec<String>,
    /// Pool episodes with an outcome.
    pub episodes: usize,
    /// Their success_at_end rate.
    pub success_at_end: Option<f64>,
    /// Records of iterations 0..=iter that attribution saw.
    pub records_trained_on: usize,
    /// Attribution metrics (`None` when skipped).
    pub attribution: Option<MetricsFile>,
    /// Why attribution was skipped.
    pub skipped: Option<String>,
    /// Iteration whose risk head re-scored the candidates afterwards.
    pub risk_from: Option<usize>,
}

/// `summary.json`: every number of the report (no timings).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Summary {
    /// `gtpfa.loop-summary`.
    pub format: String,
    /// Task.
    pub task: String,
    /// ManiSkill env id.
    pub env_id: String,
    /// `--seed`.
    pub seed: u64,
    /// Candidate counts.
    pub candidates: Counts,
    /// Per iteration.
    pub iterations: Vec<IterationSummary>,
    /// Grasps selected per method.
    pub top_k: usize,
    /// Evaluation trials per grasp.
    pub eval_trials: u32,
    /// The evaluation's trial seeds (trial t of every grasp uses the t-th).
    pub eval_seeds: Vec<u64>,
    /// Per method.
    pub methods: Vec<MethodResult>,
    /// The ManiSkill OBB baseline: where its grasp came from, or why there is none.
    #[serde(default)]
    pub maniskill_obb: ObbNote,
    /// ManiSkill's own solution: why it is not in `methods` (no solution for the task, left
    /// out), or `None` when it is.
    #[serde(default)]
    pub maniskill_solution_missing: Option<String>,
    /// Trials of the references (ManiSkill's OBB grasp and solution), trial t on the t-th
    /// evaluation seed; `None` in summaries from before it was recorded.
    #[serde(default)]
    pub baseline_trials: Option<u32>,
}

/// What the report says about the ManiSkill OBB baseline.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ObbNote {
    /// The grasp's row in the evaluation (one past the last candidate) and its source.
    pub row: Option<usize>,
    /// Where the grasp came from, or why the baseline is missing.
    pub text: String,
}

/// One selected grasp's terms and evaluation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SelectedGrasp {
    /// Method.
    pub method: Method,
    /// Rank in the method's selection (1 = best).
    pub rank: usize,
    /// Candidate row.
    pub row: usize,
    /// s_base.
    pub s_base: f32,
    /// s_prior.
    pub s_prior: f32,
    /// Risk (GTP-FA's scores; 0 without a risk head).
    pub risk: f32,
    /// The method's score.
    pub score: f32,
    /// The overall verdict (`geometry_fail` if the grasp fails the geometry checks, else the
    /// prior's).
    pub verdict: Bucket,
    /// Contact parts.
    pub contacts: Vec<String>,
    /// Episodes with an outcome.
    pub episodes: usize,
    /// success_once rate.
    pub q_once: Option<f64>,
    /// success_at_end rate.
    pub q_end: Option<f64>,
}

/// The terms and results of every selected grasp.
pub fn selection_detail(
    sel: &Selection,
    prior: &[ScoredCandidate],
    full: &[ScoredCandidate],
    reports: &[GraspReport],
    eval: &[EpisodeRecord],
) -> Vec<SelectedGrasp> {
    let mut out = Vec::new();
    for m in &sel.methods {
        for (rank, &row) in m.rows.iter().enumerate() {
            let (Some(p), Some(f)) = (prior.get(row), full.get(row)) else { continue };
            let mine: Vec<EpisodeRecord> = eval.iter().filter(|r| r.grasp_index == row).cloned().collect();
            let score = match m.method {
                Method::SBase => p.s_base,
                Method::SBasePrior => p.score,
                // ManiSkill's grasp has no score of its own: GTP-FA's S shows how it would rank.
                Method::GtpFa | Method::ManiSkillObb | Method::ManiSkillSolution => f.score,
            };
            out.push(SelectedGrasp {
                method: m.method,
                rank: rank + 1,
                row,
                s_base: p.s_base,
                s_prior: p.s_prior,
                risk: f.risk,
                score,
                verdict: p.verdict(),
                contacts: reports
                    .get(row)
                    .map(|r| r.contacts.iter().map(|c| c.part.clone()).collect())
                    .unwrap_or_default(),
                episodes: mine.iter().filter(|r| r.is_ok()).count(),
                q_once: success_rate(&mine, |r| r.success_once),
                q_end: success_rate(&mine, |r| r.success_at_end),
            });
        }
    }
    out
}

/// One line with the evaluation's success_at_end per method.
pub fn headline(s: &Summary) -> String {
    let parts: Vec<String> = s
        .methods
        .iter()
        .map(|m| format!("{} {} (once {})", m.method.name(), fmt_rate(m.success_at_end), fmt_rate(m.success_once)))
        .collect();
    let refs = match s.baseline_trials {
        Some(b) if b != s.eval_trials => format!(" (the references on {b}, those first)"),
        _ => String::new(),
    };
    format!("{}: success_at_end on the same {} seeds{refs}: {}", s.task, s.eval_trials, parts.join(" · "))
}

/// The last iteration with attribution metrics.
pub fn last_metrics(s: &Summary) -> Option<(usize, &MetricsFile)> {
    s.iterations.iter().rev().find_map(|i| i.attribution.as_ref().map(|m| (i.iter, m)))
}
