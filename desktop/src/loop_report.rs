//! What `gtpfa loop` selects, measures and reports: the three selection methods, their
//! evaluation results from the records, `summary.json`, the Markdown report and its plots.
//! Everything here except [`write`] is a pure function of its inputs.

use std::collections::BTreeSet;
use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result};
use gtpfa::check::GraspReport;
use gtpfa::episode::EpisodeRecord;
use gtpfa::prior::{ScoredCandidate, Verdict};
use serde::{Deserialize, Serialize};

use crate::cmd::attribute::MetricsFile;
use crate::{inputs, plots};

/// A way of choosing grasps.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Geometry-passing candidates by s_base alone.
    SBase,
    /// `S = s_base + λ·s_prior` among prior-kept/buffered candidates.
    SBasePrior,
    /// `S = s_base + λ·s_prior − β·r` with the trained risk head.
    GtpFa,
    /// ManiSkill's own scripted grasp (the OBB grasp of its motion-planning solution), run
    /// through gtpfa's planner like the others.
    #[serde(rename = "maniskill_obb")]
    ManiSkillObb,
}

impl Method {
    /// Name in tables and plots.
    pub fn name(self) -> &'static str {
        match self {
            Self::SBase => "s_base",
            Self::SBasePrior => "s_base + prior",
            Self::GtpFa => "GTP-FA",
            Self::ManiSkillObb => "ManiSkill OBB",
        }
    }
}

/// The grasps each method selected (`eval/selection.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Selection {
    /// Per method, its top-k rows, best first.
    pub methods: Vec<MethodRows>,
    /// Iteration whose risk head scored GTP-FA (`None`: no risk head, GTP-FA = s_base + prior).
    pub risk_from: Option<usize>,
}

/// One method's selection.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MethodRows {
    /// The method.
    pub method: Method,
    /// Candidate rows, best first.
    pub rows: Vec<usize>,
}

impl Selection {
    /// Every selected row once, ascending.
    pub fn union(&self) -> Vec<usize> {
        self.methods.iter().flat_map(|m| m.rows.iter().copied()).collect::<BTreeSet<_>>().into_iter().collect()
    }
}

/// Geometry-passing candidates by descending s_base (ties: lower row first), the prior ignored.
pub fn by_s_base(scored: &[ScoredCandidate]) -> Vec<usize> {
    let mut v: Vec<&ScoredCandidate> = scored.iter().filter(|s| s.geometry_pass).collect();
    v.sort_by(|a, b| b.s_base.total_cmp(&a.s_base).then(a.index.cmp(&b.index)));
    v.into_iter().map(|s| s.index).collect()
}

/// Top-k of each method: `prior` holds the scores without risk, `full` those with the risk head.
pub fn select_all(
    prior: &[ScoredCandidate],
    full: &[ScoredCandidate],
    k: usize,
    risk_from: Option<usize>,
) -> Selection {
    let top = |s: &[ScoredCandidate]| gtpfa::prior::top_k(s, k).iter().map(|c| c.index).collect::<Vec<_>>();
    let mut base = by_s_base(prior);
    base.truncate(k);
    Selection {
        methods: vec![
            MethodRows { method: Method::SBase, rows: base },
            MethodRows { method: Method::SBasePrior, rows: top(prior) },
            MethodRows { method: Method::GtpFa, rows: top(full) },
        ],
        risk_from,
    }
}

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

/// Candidates by outcome of the checks and the prior.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct CandidateCounts {
    /// Sampled.
    pub total: usize,
    /// Passed the geometry checks.
    pub geometry_pass: usize,
    /// Of those, kept by the prior.
    pub keep: usize,
    /// Buffered.
    pub buffer: usize,
    /// Dropped.
    pub drop: usize,
}

impl CandidateCounts {
    /// Counts scored candidates.
    pub fn of(scored: &[ScoredCandidate]) -> Self {
        let mut c = Self { total: scored.len(), ..Self::default() };
        for s in scored.iter().filter(|s| s.geometry_pass) {
            c.geometry_pass += 1;
            match s.verdict {
                Verdict::Keep => c.keep += 1,
                Verdict::Buffer => c.buffer += 1,
                Verdict::Drop => c.drop += 1,
            }
        }
        c
    }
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
    pub candidates: CandidateCounts,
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
    /// Prior verdict.
    pub verdict: Verdict,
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
                Method::GtpFa | Method::ManiSkillObb => f.score,
            };
            out.push(SelectedGrasp {
                method: m.method,
                rank: rank + 1,
                row,
                s_base: p.s_base,
                s_prior: p.s_prior,
                risk: f.risk,
                score,
                verdict: p.verdict,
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

/// Which settings differ between two configs, e.g. `pool 8 → 4`.
pub fn config_diff(old: &serde_json::Value, new: &serde_json::Value) -> String {
    let (Some(o), Some(n)) = (old.as_object(), new.as_object()) else { return "different format".into() };
    let keys: BTreeSet<&String> = o.keys().chain(n.keys()).collect();
    let diffs: Vec<String> = keys
        .into_iter()
        .filter(|k| o.get(*k) != n.get(*k))
        .map(|k| {
            let show = |v: Option<&serde_json::Value>| v.map_or("—".into(), ToString::to_string);
            format!("{k} {} → {}", show(o.get(k)), show(n.get(k)))
        })
        .collect();
    diffs.join(", ")
}

/// One line with the evaluation's success_at_end per method.
pub fn headline(s: &Summary) -> String {
    let parts: Vec<String> = s
        .methods
        .iter()
        .map(|m| format!("{} {} (once {})", m.method.name(), fmt_rate(m.success_at_end), fmt_rate(m.success_once)))
        .collect();
    format!("{}: success_at_end on the same {} seeds: {}", s.task, s.eval_trials, parts.join(" · "))
}

fn f3(v: f32) -> String {
    if v.is_finite() { format!("{v:.3}") } else { "—".into() }
}

/// The last iteration with attribution metrics.
pub fn last_metrics(s: &Summary) -> Option<(usize, &MetricsFile)> {
    s.iterations.iter().rev().find_map(|i| i.attribution.as_ref().map(|m| (i.iter, m)))
}

/// The Markdown report. `plots` lists the plot files that exist (relative paths).
#[allow(clippy::too_many_lines)]
pub fn markdown(
    s: &Summary,
    detail: &[SelectedGrasp],
    config: &serde_json::Value,
    command: &str,
    timings: &[(String, f64)],
    plots: &[(&str, &str)],
) -> String {
    let mut md = String::new();
    let w = &mut md;
    let _ = writeln!(w, "# GTP-FA closed loop: {} ({})\n", s.task, s.env_id);
    let _ = writeln!(w, "Command: `gtpfa {command}`\n");
    let c = s.candidates;
    let _ = writeln!(
        w,
        "{} candidates sampled (seed {}); {} pass the geometry checks; the task prior keeps {}, buffers {} and drops {} of those.\n",
        c.total, s.seed, c.geometry_pass, c.keep, c.buffer, c.drop
    );

    let _ = writeln!(w, "## Evaluation\n");
    let _ = writeln!(
        w,
        "Each method's top-{} grasps, each rolled out {} times; trial t of every grasp starts from the same seed, so the methods are compared on paired trials (a grasp selected by two methods is rolled out once and counts for both).\n",
        s.top_k, s.eval_trials
    );
    let _ = writeln!(w, "| method | grasps (rows) | episodes | success_once | success_at_end |");
    let _ = writeln!(w, "|---|---|---:|---:|---:|");
    for m in &s.methods {
        let rows: Vec<String> = m.rows.iter().map(ToString::to_string).collect();
        let _ = writeln!(
            w,
            "| {} | {} | {} | {} | {} |",
            m.method.name(),
            rows.join(", "),
            m.episodes,
            fmt_rate(m.success_once),
            fmt_rate(m.success_at_end)
        );
    }
    if s.methods.iter().any(|m| m.errors > 0) {
        let e: usize = s.methods.iter().map(|m| m.errors).sum();
        let _ = writeln!(w, "\n{e} evaluation episodes had no outcome (worker errors) and are left out of the rates.");
    }
    let obb = &s.maniskill_obb;
    match obb.row {
        Some(row) => {
            let _ = writeln!(
                w,
                "\nManiSkill OBB: {} — evaluated as row {row} (after the candidates) through gtpfa's planner on the same seeds; its S below is GTP-FA's score of it.",
                obb.text
            );
        }
        None if !obb.text.is_empty() => {
            let _ = writeln!(w, "\nNo ManiSkill OBB baseline: {}", obb.text);
        }
        None => {}
    }
    if let Some((_, p)) = plots.iter().find(|(k, _)| *k == "success") {
        let _ = writeln!(w, "\n![success per method]({p})\n");
    }
    let _ = writeln!(w, "Selected grasps (S is the method's own score; risk is the risk head's r):\n");
    let _ = writeln!(
        w,
        "| method | rank | row | s_base | s_prior | risk | S | verdict | contacts | episodes | q_once | q_end |"
    );
    let _ = writeln!(w, "|---|---:|---:|---:|---:|---:|---:|---|---|---:|---:|---:|");
    for d in detail {
        let _ = writeln!(
            w,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            d.method.name(),
            d.rank,
            d.row,
            f3(d.s_base),
            f3(d.s_prior),
            f3(d.risk),
            f3(d.score),
            format!("{:?}", d.verdict).to_lowercase(),
            d.contacts.join(" + "),
            d.episodes,
            fmt_rate(d.q_once),
            fmt_rate(d.q_end)
        );
    }
    let seeds: Vec<String> = s.eval_seeds.iter().map(ToString::to_string).collect();
    let _ = writeln!(w, "\nEvaluation trial seeds: {}.\n", seeds.join(", "));

    let _ = writeln!(w, "## Iterations\n");
    let _ = writeln!(
        w,
        "| iteration | pool grasps | episodes | pool success_at_end | records trained on | G1 | G2 | P | success | left out | hard-P | risk head |"
    );
    let _ = writeln!(w, "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|");
    for it in &s.iterations {
        let (g1, g2, p, ok, out, hp) = it.attribution.as_ref().map_or_else(
            || {
                let d = || "—".to_string();
                (d(), d(), d(), d(), d(), d())
            },
            |m| {
                let l = m.labels;
                (
                    l.g1.to_string(),
                    l.g2.to_string(),
                    l.p.to_string(),
                    l.success.to_string(),
                    (l.ambiguous + l.no_evidence + l.skipped).to_string(),
                    m.hard_p.to_string(),
                )
            },
        );
        let _ = writeln!(
            w,
            "| {} | {} | {} | {} | {} | {g1} | {g2} | {p} | {ok} | {out} | {hp} | {} |",
            it.iter,
            it.pool.len(),
            it.episodes,
            fmt_rate(it.success_at_end),
            it.records_trained_on,
            it.risk_from.map_or("none".into(), |i| format!("iteration {i}"))
        );
    }
    for it in s.iterations.iter().filter(|i| i.skipped.is_some()) {
        let _ = writeln!(w, "\nIteration {}: attribution skipped — {}.", it.iter, it.skipped.as_deref().unwrap_or(""));
    }
    for it in &s.iterations {
        let picks: Vec<String> = it.pool.iter().zip(&it.pool_why).map(|(r, y)| format!("{r} ({y})")).collect();
        let _ = writeln!(w, "\nIteration {} pool: {}.", it.iter, picks.join(", "));
    }

    let _ = writeln!(w, "\n## Attribution\n");
    match last_metrics(s) {
        None => {
            let _ = writeln!(
                w,
                "No iteration had enough labelled failures to train D and E; GTP-FA was scored without a risk head (r = 0).\n"
            );
        }
        Some((i, m)) => {
            let _ = writeln!(
                w,
                "Iteration {i} ({} records, {} grasp conditions). Macro-F1 of the diagnosis against the weak labels:\n",
                m.records, m.conditions
            );
            let _ = write!(w, "{}", crate::cmd::attribute::splits_markdown(&m.splits));
            match &m.risk_reliability {
                Some(r) => {
                    let _ = writeln!(
                        w,
                        "\n### Risk head\n\nr_φ(z(g)) ≈ p_fuse(FM-G2) on pre-execution features; calibration on its training episodes (in-sample): ECE {}.\n",
                        f3(r.ece)
                    );
                    if let Some((_, p)) = plots.iter().find(|(k, _)| *k == "reliability") {
                        let _ = writeln!(w, "![reliability diagram]({p})\n");
                    }
                    let _ = writeln!(w, "| bin | samples | mean predicted | mean observed |");
                    let _ = writeln!(w, "|---|---:|---:|---:|");
                    for b in r.bins.iter().filter(|b| b.count > 0) {
                        let _ = writeln!(
                            w,
                            "| {:.1}–{:.1} | {} | {} | {} |",
                            b.lo,
                            b.hi,
                            b.count,
                            f3(b.mean_predicted),
                            f3(b.mean_observed)
                        );
                    }
                }
                None => {
                    let _ = writeln!(w, "\nNo risk head was trained.");
                }
            }
            if !m.sweep.is_empty() {
                let _ = writeln!(w, "\n### Threshold sweep\n");
                let _ = write!(w, "{}", crate::cmd::attribute::sweep_markdown(&m.sweep));
                if let Some((_, p)) = plots.iter().find(|(k, _)| *k == "sweep") {
                    let _ = writeln!(w, "\n![threshold sweep]({p})");
                }
            }
        }
    }

    let _ =
        writeln!(w, "\n## Settings\n\n```json\n{}\n```\n", serde_json::to_string_pretty(config).unwrap_or_default());
    let _ = writeln!(w, "## Timings (this run; stages found on disk take ~0 s)\n");
    let _ = writeln!(w, "| stage | seconds |\n|---|---:|");
    for (k, v) in timings {
        let _ = writeln!(w, "| {k} | {v:.1} |");
    }
    let _ = writeln!(
        w,
        "\nFiles: `summary.json` (every number above), `eval/selection.json`, `eval/eval.jsonl`, `iter-N/pool.jsonl`, `iter-N/attribution/metrics.json` and models, `candidates.npy`, `check.json`, `loop.json`."
    );
    md
}

/// Writes `summary.json`, the plots under `plots/` and `report.md` into `dir`; returns how
/// many plots were written.
pub fn write(
    dir: &Path,
    config: &serde_json::Value,
    s: &Summary,
    detail: &[SelectedGrasp],
    command: &str,
    timings: &[(String, f64)],
) -> Result<usize> {
    inputs::write_atomic(&dir.join("summary.json"), serde_json::to_string_pretty(s)?.as_bytes())?;
    let pdir = dir.join("plots");
    std::fs::create_dir_all(&pdir).with_context(|| format!("creating {}", pdir.display()))?;
    let mut written: Vec<(&str, &str)> = Vec::new();
    let groups: Vec<String> = s.methods.iter().map(|m| m.method.name().to_string()).collect();
    let val = |f: fn(&MethodResult) -> Option<f64>| s.methods.iter().map(f).collect::<Vec<_>>();
    let png = plots::bars(
        &format!("{}: evaluation on {} paired seeds", s.task, s.eval_trials),
        "success rate",
        &groups,
        &[("success_once".into(), val(|m| m.success_once)), ("success_at_end".into(), val(|m| m.success_at_end))],
    )?;
    inputs::write_atomic(&pdir.join("success.png"), &png)?;
    written.push(("success", "plots/success.png"));
    if let Some((i, m)) = last_metrics(s) {
        if let Some(r) = &m.risk_reliability {
            let png = plots::reliability(&format!("risk head (iteration {i}): ECE {:.3}", r.ece), &r.bins)?;
            inputs::write_atomic(&pdir.join("reliability.png"), &png)?;
            written.push(("reliability", "plots/reliability.png"));
        }
        if !m.sweep.is_empty() {
            let names: Vec<String> = m.sweep.iter().map(|r| format!("{}/{}", r.theta_low, r.theta_high)).collect();
            let f1: Vec<Option<f64>> = m.sweep.iter().map(|r| r.value.map(f64::from)).collect();
            let cov: Vec<Option<f64>> = m.sweep.iter().map(|r| Some(f64::from(r.counts.coverage()))).collect();
            let png = plots::lines(
                &format!("threshold sweep (iteration {i})"),
                "value",
                &names,
                &[("unseen-grasp fused macro-F1".into(), f1), ("label coverage".into(), cov)],
            )?;
            inputs::write_atomic(&pdir.join("sweep.png"), &png)?;
            written.push(("sweep", "plots/sweep.png"));
        }
    }
    let md = markdown(s, detail, config, command, timings, &written);
    inputs::write_atomic(&dir.join("report.md"), md.as_bytes())?;
    Ok(written.len())
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A scored candidate with the given index, geometry result, verdict, s_base and S.
    pub(crate) fn cand(index: usize, pass: bool, verdict: Verdict, s_base: f32, score: f32) -> ScoredCandidate {
        ScoredCandidate {
            index,
            geometry_pass: pass,
            verdict,
            s_base,
            s_prior: 0.0,
            risk: 0.0,
            score,
            reason: String::new(),
            code: String::new(),
        }
    }

    fn rec(grasp: usize, trial: u32, seed: u64, once: bool, end: bool) -> EpisodeRecord {
        let line = format!(
            r#"{{"schema":1,"task":"pick-cube","env_id":"PickCube-v1","grasp_index":{grasp},"trial":{trial},"seed":{seed},"status":"ok","success_once":{once},"success_at_end":{end}}}"#
        );
        EpisodeRecord::from_json_line(&line, 0).unwrap_or_else(|e| panic!("{e}: {line}"))
    }

    #[test]
    fn methods_select_by_their_own_score() {
        let prior = vec![
            cand(0, true, Verdict::Drop, 0.9, -0.1),
            cand(1, true, Verdict::Keep, 0.5, 1.5),
            cand(2, false, Verdict::Keep, 0.99, 2.0),
            cand(3, true, Verdict::Buffer, 0.6, 1.2),
        ];
        let mut full = prior.clone();
        full[1].score = 0.4; // the risk head penalises row 1
        let sel = select_all(&prior, &full, 2, Some(1));
        assert_eq!(sel.methods[0].rows, vec![0, 3], "s_base ignores the prior, not the geometry");
        assert_eq!(sel.methods[1].rows, vec![1, 3]);
        assert_eq!(sel.methods[2].rows, vec![3, 1]);
        assert_eq!(sel.union(), vec![0, 1, 3]);
    }

    #[test]
    fn method_rates_count_shared_grasps_for_both_and_skip_errors() {
        let sel = Selection {
            methods: vec![
                MethodRows { method: Method::SBase, rows: vec![0] },
                MethodRows { method: Method::GtpFa, rows: vec![0, 1] },
            ],
            risk_from: None,
        };
        let mut eval = vec![rec(0, 0, 11, true, true), rec(0, 1, 12, true, false), rec(1, 0, 11, false, false)];
        let mut err = rec(1, 1, 12, false, false);
        err.status = gtpfa::episode::EpisodeStatus::Error;
        eval.push(err);
        let r = method_results(&sel, &eval);
        assert_eq!((r[0].episodes, r[0].success_once, r[0].success_at_end), (2, Some(1.0), Some(0.5)));
        assert_eq!((r[1].episodes, r[1].errors), (3, 1));
        assert_eq!(r[1].success_once, Some(2.0 / 3.0));
        assert_eq!(r[1].success_at_end, Some(1.0 / 3.0));
        assert_eq!(r[0].seeds, vec![11, 12]);
        assert_eq!(fmt_rate(None), "—");
        assert_eq!(mean([1.0, 2.0].into_iter()), Some(1.5));
    }

    #[test]
    fn config_diff_names_what_changed() {
        let a = serde_json::json!({"pool": 8, "seed": 0});
        let b = serde_json::json!({"pool": 4, "seed": 0});
        assert_eq!(config_diff(&a, &b), "pool 8 → 4");
    }
}
