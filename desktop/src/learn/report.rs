//! What `gtpfa learn` reports: `summary.json`, `report.md` and plots (success per variant with
//! 95 % intervals, training curves, success before and after fine-tuning).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{Context, Result};
use gtpfa::attribution::metrics::wilson_interval;
use gtpfa::episode::EpisodeRecord;
use gtpfa::policy::starts::Variant;
use serde::{Deserialize, Serialize};

use super::{Attribution, Ctx, StartsFile, TrainedPolicy, eval_seeds};
use crate::plots;

/// A success rate with its 95 % Wilson interval.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Rate {
    /// Successes.
    pub k: usize,
    /// Finished episodes.
    pub n: usize,
    /// `k / n` (0 without episodes).
    pub rate: f64,
    /// Lower end of the interval.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
}

impl Rate {
    fn of(recs: &[EpisodeRecord], hit: impl Fn(&EpisodeRecord) -> bool) -> Self {
        let ok: Vec<&EpisodeRecord> = recs.iter().filter(|r| r.is_ok()).collect();
        let k = ok.iter().filter(|r| hit(r)).count();
        let n = ok.len();
        let (lo, hi) = wilson_interval(k, n);
        #[allow(clippy::cast_precision_loss)]
        let rate = if n == 0 { 0.0 } else { k as f64 / n as f64 };
        Self { k, n, rate, lo, hi }
    }

    /// `0.62 [0.44, 0.77] (18/29)`.
    pub fn text(&self) -> String {
        format!("{:.2} [{:.2}, {:.2}] ({}/{})", self.rate, self.lo, self.hi, self.k, self.n)
    }
}

/// One variant's evaluation.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct VariantResult {
    /// The variant.
    pub variant: Variant,
    /// The evaluated grasp (candidate row).
    pub grasp: usize,
    /// How the grasp was chosen.
    pub grasp_rule: String,
    /// The policy (`base`, `every-failure`, `gtpfa`).
    pub policy: String,
    /// ManiSkill's `success_once`.
    pub success_once: Rate,
    /// ManiSkill's `success_at_end`.
    pub success_at_end: Rate,
    /// Episodes that ended with a worker error.
    pub errors: usize,
}

impl VariantResult {
    pub(super) fn of(v: Variant, grasp: usize, rule: &str, policy: &str, recs: &[EpisodeRecord]) -> Self {
        Self {
            variant: v,
            grasp,
            grasp_rule: rule.into(),
            policy: policy.into(),
            success_once: Rate::of(recs, |r| r.success_once),
            success_at_end: Rate::of(recs, |r| r.success_at_end),
            errors: recs.iter().filter(|r| !r.is_ok()).count(),
        }
    }

    /// The progress line of the evaluation.
    pub fn line(&self) -> String {
        format!("success_once {}, success_at_end {}", self.success_once.text(), self.success_at_end.text())
    }
}

/// `summary.json` of a learn folder.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct LearnSummary {
    /// Always `gtpfa.learn-summary`.
    pub format: String,
    /// Task.
    pub task: String,
    /// ManiSkill env id.
    pub env_id: String,
    /// The run's settings.
    pub config: super::LearnConfig,
    /// The training pool (candidate rows).
    pub pool: Vec<usize>,
    /// The base policy's round over the pool: success_at_end.
    pub round_success_at_end: Rate,
    /// Weak labels of the round's episodes (G1, G2, P, soft G2/P, success), when attribution ran.
    pub labels: Option<[usize; 5]>,
    /// Hard-P conditions.
    pub hard_p: Vec<usize>,
    /// Why attribution did not run.
    pub attribution_skipped: Option<String>,
    /// The policies trained.
    pub policies: Vec<TrainedPolicy>,
    /// The starts of each planning side.
    pub starts: Vec<StartsFile>,
    /// The evaluation trial seeds.
    pub eval_seeds: Vec<u64>,
    /// Each variant's result.
    pub variants: Vec<VariantResult>,
    /// Seconds per stage.
    pub timings: Vec<(String, f64)>,
}

type Policies = BTreeMap<&'static str, (PathBuf, TrainedPolicy, Option<StartsFile>)>;

/// Seconds per stage as long as the stage took when it ran: a rerun reads most stages from
/// disk in no time, so a stage keeps the longer of its time now and in the summary already
/// there.
fn kept_timings(old: &std::path::Path, now: &[(String, f64)]) -> Vec<(String, f64)> {
    let before: Vec<(String, f64)> = std::fs::read(old)
        .ok()
        .and_then(|b| serde_json::from_slice::<serde_json::Value>(&b).ok())
        .and_then(|v| serde_json::from_value(v["timings"].clone()).ok())
        .unwrap_or_default();
    now.iter()
        .enumerate()
        .map(|(i, (name, t))| match before.get(i) {
            Some((n, b)) if n == name => (name.clone(), t.max(*b)),
            _ => (name.clone(), *t),
        })
        .collect()
}

/// Writes `summary.json`, `plots/*.png` and `report.md`.
pub(super) fn write(
    ctx: &Ctx<'_>,
    pool: &[usize],
    round: &[EpisodeRecord],
    attr: &Attribution,
    policies: &Policies,
    variants: Vec<VariantResult>,
    timings: &[(String, f64)],
) -> Result<LearnSummary> {
    let cfg = ctx.cfg();
    let s = LearnSummary {
        format: "gtpfa.learn-summary".into(),
        task: ctx.p.task.spec.name.clone(),
        env_id: ctx.p.task.spec.env_id.clone(),
        config: cfg.clone(),
        pool: pool.to_vec(),
        round_success_at_end: Rate::of(round, |r| r.success_at_end),
        labels: attr.metrics.as_ref().map(|m| [m.labels.g1, m.labels.g2, m.labels.p, m.labels.soft, m.labels.success]),
        hard_p: attr.routing.as_ref().map(|r| r.hard_p.iter().map(|h| h.grasp_index).collect()).unwrap_or_default(),
        attribution_skipped: attr.skipped.clone(),
        policies: policies.values().map(|p| p.1.clone()).collect(),
        starts: policies.values().filter_map(|p| p.2.clone()).collect(),
        eval_seeds: (0..cfg.eval_trials).map(|t| eval_seeds(cfg.seed).of(0, t)).collect(),
        variants,
        timings: kept_timings(&ctx.run.out.join("summary.json"), timings),
    };
    let dir = ctx.run.out;
    crate::output::write_file(&dir.join("summary.json"), serde_json::to_string_pretty(&s)?.as_bytes())?;
    let pdir = dir.join("plots");
    std::fs::create_dir_all(&pdir).with_context(|| format!("creating {}", pdir.display()))?;
    let groups: Vec<String> = s.variants.iter().map(|v| v.variant.code().to_string()).collect();
    let val = |f: fn(&VariantResult) -> f64| s.variants.iter().map(|v| Some(f(v))).collect::<Vec<_>>();
    let png = plots::bars(
        &format!("{}: learned policy, {} shared evaluation seeds", s.task, cfg.eval_trials),
        "success rate",
        &groups,
        &[
            ("success_once".into(), val(|v| v.success_once.rate)),
            ("success_at_end".into(), val(|v| v.success_at_end.rate)),
        ],
    )?;
    crate::output::write_file(&pdir.join("success.png"), &png)?;
    // Training curves: the base policy's epochs, then each fine-tuning's after them.
    let n_base = policies["base"].1.history.train_loss.len();
    let series: Vec<(String, Vec<(f64, f64)>)> = s
        .policies
        .iter()
        .map(|p| {
            let offset = if p.name == "base" { 0 } else { n_base };
            #[allow(clippy::cast_precision_loss)]
            let pts = p.history.train_loss.iter().enumerate().map(|(i, l)| ((offset + i + 1) as f64, f64::from(*l)));
            (p.name.clone(), pts.collect())
        })
        .collect();
    let png = plots::curves(
        "behaviour cloning: weighted MSE of normalised actions",
        "epoch (fine-tuning continues after the base policy's)",
        "loss",
        &series,
    )?;
    crate::output::write_file(&pdir.join("training.png"), &png)?;
    // Success before and after fine-tuning, on the same grasp: 00 → 01 (s_base), 10 → GTP-FA (S).
    let by: BTreeMap<Variant, &VariantResult> = s.variants.iter().map(|v| (v.variant, v)).collect();
    let pair = |a: Variant, b: Variant| -> Vec<Option<f64>> {
        vec![by.get(&a).map(|r| r.success_at_end.rate), by.get(&b).map(|r| r.success_at_end.rate)]
    };
    let rounds = vec!["round 0 (base policy)".to_string(), "round 1 (fine-tuned)".to_string()];
    let png = plots::lines(
        "success_at_end per fine-tuning round",
        "round",
        "success rate",
        &rounds,
        &[
            ("s_base grasp: 00 → 01".into(), pair(Variant::Original, Variant::PlanningOnly)),
            ("S grasp: 10 → gtpfa".into(), pair(Variant::GraspOnly, Variant::GtpFa)),
        ],
    )?;
    crate::output::write_file(&pdir.join("rounds.png"), &png)?;
    crate::output::write_file(&dir.join("report.md"), markdown(&s, &ctx.run.command).as_bytes())?;
    Ok(s)
}

/// The Markdown report.
pub fn markdown(s: &LearnSummary, command: &str) -> String {
    let mut w = String::new();
    let c = &s.config;
    let _ = writeln!(w, "# `gtpfa learn`: {} ({})\n", s.task, s.env_id);
    let _ = writeln!(w, "```\ngtpfa {command}\n```\n");
    let _ = writeln!(
        w,
        "Pool of {} grasps; {} expert demonstrations per grasp; the base policy over the pool {} times per grasp; \
         fine-tuning on up to {} new demonstrations; {} evaluation trials on shared seeds. Seed {}.\n",
        s.pool.len(),
        c.demo_trials,
        c.round_trials,
        c.fine_tune_demos,
        c.eval_trials,
        c.seed
    );
    let _ = writeln!(w, "## Results\n");
    let _ = writeln!(w, "| variant | grasp | how | policy | success_once [95 %] | success_at_end [95 %] |");
    let _ = writeln!(w, "|---|---|---|---|---|---|");
    for v in &s.variants {
        let err = if v.errors > 0 { format!(" ({} errors)", v.errors) } else { String::new() };
        let _ = writeln!(
            w,
            "| `{}` | {} | {} | `{}` | {} | {}{err} |",
            v.variant,
            v.grasp,
            v.grasp_rule,
            v.policy,
            v.success_once.text(),
            v.success_at_end.text()
        );
    }
    let _ = writeln!(w, "\n![success](plots/success.png)\n\n![rounds](plots/rounds.png)\n");
    let _ = writeln!(w, "## The round and its attribution\n");
    let _ = writeln!(w, "Base policy over the pool: success_at_end {}.", s.round_success_at_end.text());
    match (&s.labels, &s.attribution_skipped) {
        (Some([g1, g2, p, soft, ok]), _) => {
            let _ = writeln!(
                w,
                "Weak labels: G1 {g1}, G2 {g2}, P {p}, soft G2/P {soft} (`--soft`), success {ok}. Hard-P conditions: {:?}.\n",
                s.hard_p
            );
        }
        (None, Some(why)) => {
            let _ = writeln!(w, "Attribution skipped: {why}.\n");
        }
        _ => {}
    }
    let _ = writeln!(w, "## Planning sides\n");
    for st in &s.starts {
        let failures = st.starts.iter().filter(|x| x.source == gtpfa::policy::starts::StartSource::Failure).count();
        let weight: f32 = st.starts.iter().map(|x| x.weight).sum();
        let hard = st.starts.iter().filter(|x| x.hard_p).count();
        let _ = writeln!(
            w,
            "- `{}`: {} starts ({failures} replayed failures, {hard} on hard-P conditions), total start weight {weight:.2}{}.",
            st.side,
            st.starts.len(),
            st.rho.map_or(String::new(), |r| format!(", ρ = {r}"))
        );
        for n in &st.notes {
            let _ = writeln!(w, "  - {n}");
        }
    }
    let _ = writeln!(w, "\n## Policies\n");
    let _ = writeln!(w, "| policy | demonstrations | samples | final loss | training s |");
    let _ = writeln!(w, "|---|---|---|---|---|");
    for p in &s.policies {
        let last = p.history.train_loss.last().copied().unwrap_or(f32::NAN);
        let _ = writeln!(w, "| `{}` | {} | {} | {last:.4} | {:.1} |", p.name, p.demos, p.samples, p.seconds);
    }
    let _ = writeln!(w, "\n![training](plots/training.png)\n");
    let _ = writeln!(w, "## Time per stage\n");
    let total: f64 = s.timings.iter().map(|t| t.1).sum();
    for (what, secs) in &s.timings {
        let _ = writeln!(w, "- {what}: {secs:.1} s");
    }
    let _ = writeln!(w, "\nTotal {:.1} min.", total / 60.0);
    w
}
