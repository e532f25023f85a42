//! `gtpfa filter`: geometry checks + task prior + selection score.

use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;

use anyhow::{Context, Result};
use gtpfa::check::{CheckConfig, GraspReport, check_grasps};
use gtpfa::grasp::Grasp;
use gtpfa::prior::{
    FilterReport, NoRisk, PriorScene, PriorVerdict, Region, ScoredCandidate, SelectionWeights, TaskPrior, Verdict,
    score_candidates, top_k,
};

use super::SceneArgs;
use crate::inputs;

/// Arguments of `gtpfa filter`.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Examples:\n  gtpfa filter --task pull-cube-tool                          # built-in prior, sampled candidates\n  gtpfa filter --task pull-cube-tool --candidates c.npy --prior reply.txt --lambda 1 --beta 1 --out kept.npy\n\nThe prior is a TOML/JSON prior file (reply text + optional grounded form, see assets/priors/) or a bare\nVLM reply (.txt/.md/.yaml with the five `key: value` lines), grounded on the object's part names."
)]
pub struct Args {
    #[command(flatten)]
    pub scene: SceneArgs,
    #[command(flatten)]
    pub cands: super::CandidateArgs,
    /// Prior file; default: the task's built-in prior.
    #[arg(long, short = 'p')]
    pub prior: Option<PathBuf>,
    /// Set-of-Mark table (JSON, from `gtpfa prompt`) to ground mark ids in the prior.
    #[arg(long)]
    pub marks: Option<PathBuf>,
    /// Image mask (JSON: label PNG + camera, see the docs of `gtpfa filter --help`): contacts are
    /// projected into the label image; its verdict is combined with the prior's (the worse
    /// verdict and the lower s_prior win).
    #[arg(long)]
    pub mask: Option<PathBuf>,
    /// λ: weight of the prior score.
    #[arg(long, default_value_t = 1.0)]
    pub lambda: f32,
    /// β: weight of the risk penalty (risk is 0 until a risk model is trained).
    #[arg(long, default_value_t = 1.0)]
    pub beta: f32,
    /// Turn off a geometric rule of the prior by its code (e.g. `approach_cone`); repeatable.
    #[arg(long = "disable-rule")]
    pub disable_rules: Vec<String>,
    /// Leave buffer candidates out of the kept set.
    #[arg(long)]
    pub no_buffer: bool,
    /// Rows of the ranking table to print.
    #[arg(long, default_value_t = 10)]
    pub top: usize,
    /// Kept candidates, best first (.npy GraspNet GraspGroup or .json).
    #[arg(long, short = 'o')]
    pub out: Option<PathBuf>,
    /// Full JSON report: every candidate's terms, verdict and reason.
    #[arg(long)]
    pub report: Option<PathBuf>,
}

/// Reads a mark table written by `gtpfa prompt` (`marks.json`, format `gtpfa.marks`).
fn read_marks(path: &std::path::Path) -> Result<BTreeMap<u32, Region>> {
    let text =
        std::fs::read_to_string(path).map_err(|e| inputs::BadInput(format!("{}: cannot read: {e}", path.display())))?;
    let file =
        gtpfa::prior::MarkFile::from_json_str(&text).with_context(|| format!("{}: bad mark file", path.display()))?;
    Ok(file.regions)
}

/// Runs `gtpfa filter`.
pub fn run(a: &Args) -> Result<()> {
    let (scene, target, name) = a.scene.load()?;
    let gripper = inputs::gripper(&a.scene.gripper)?;
    let placed = &scene.objects[target];
    let object = &placed.model;
    let grasps: Vec<Grasp> = a.cands.load(object, &gripper)?;
    let marks = match &a.marks {
        Some(p) => read_marks(p)?,
        None => BTreeMap::new(),
    };
    let mut prior = match &a.prior {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .map_err(|e| inputs::BadInput(format!("{}: cannot read: {e}", path.display())))?;
            TaskPrior::from_file_text(&path.display().to_string(), &text, object, &marks)
                .with_context(|| format!("{}: bad prior", path.display()))?
        }
        None => TaskPrior::builtin(&a.scene.task, object)
            .with_context(|| format!("built-in prior of `{}`", a.scene.task))?,
    };
    let known: BTreeSet<&str> = prior.compiled.prior().rules.iter().map(|r| r.code()).collect();
    for code in &a.disable_rules {
        if !known.contains(code.as_str()) {
            return inputs::bad(format!(
                "--disable-rule {code}: the prior has no such rule (it has: {})",
                known.iter().copied().collect::<Vec<_>>().join(", ")
            ));
        }
    }
    let enabled: Vec<bool> =
        prior.compiled.prior().rules.iter().map(|r| !a.disable_rules.iter().any(|c| c == r.code())).collect();
    prior.compiled.rule_enabled = enabled;
    for w in &prior.warnings {
        eprintln!("warning: {w}");
    }

    let reports: Vec<GraspReport> = check_grasps(&scene, target, &gripper, &grasps, &CheckConfig::default());
    let pscene = PriorScene { object, world_from_object: placed.world_from_object, table: scene.table };
    let mut verdicts: Vec<PriorVerdict> =
        grasps.iter().zip(&reports).map(|(g, r)| prior.compiled.evaluate(&pscene, &gripper, g, r)).collect();
    if let Some(path) = &a.mask {
        let mask = crate::mask_file::read(path)?;
        for (v, r) in verdicts.iter_mut().zip(&reports) {
            let world: Vec<_> = r.contacts.iter().map(|c| placed.world_from_object.transform_point(c.point)).collect();
            let m = mask.evaluate(&world);
            if m.verdict > v.verdict {
                *v = PriorVerdict { s_prior: m.s_prior.min(v.s_prior), ..m };
            } else {
                v.s_prior = v.s_prior.min(m.s_prior);
            }
        }
    }
    let weights = SelectionWeights { lambda: a.lambda, beta: a.beta };
    let scored = score_candidates(&grasps, &reports, &verdicts, weights, &NoRisk);

    let mut counts: BTreeMap<String, usize> = BTreeMap::new();
    let mut reasons: BTreeMap<String, usize> = BTreeMap::new();
    for s in &scored {
        let bucket = match (s.geometry_pass, s.verdict) {
            (false, _) => "geometry_fail",
            (true, Verdict::Keep) => "keep",
            (true, Verdict::Buffer) => "buffer",
            (true, Verdict::Drop) => "drop",
        };
        *counts.entry(bucket.into()).or_default() += 1;
        if s.geometry_pass && s.verdict != Verdict::Keep {
            *reasons.entry(s.code.clone()).or_default() += 1;
        }
    }
    let ranked = top_k(&scored, usize::MAX);
    let kept: Vec<&ScoredCandidate> =
        ranked.iter().copied().filter(|s| !(a.no_buffer && s.verdict == Verdict::Buffer)).collect();

    println!("{name}, gripper {}: {} candidates (λ = {}, β = {})", gripper.name, grasps.len(), a.lambda, a.beta);
    let c = |k: &str| counts.get(k).copied().unwrap_or(0);
    println!(
        "  geometry fails {:>6}   prior keeps {:>6}   buffer {:>6}   drops {:>6}",
        c("geometry_fail"),
        c("keep"),
        c("buffer"),
        c("drop")
    );
    if !reasons.is_empty() {
        println!("prior decisions on geometry-passing candidates:");
        for (code, k) in &reasons {
            println!("  {code:<24} {k:>6}");
        }
    }
    if let Some(first) = verdicts.iter().zip(&reports).find(|(v, r)| r.pass && v.verdict == Verdict::Drop) {
        println!("e.g. {}", first.0.reason);
    }
    println!("\n  rank  cand   s_base  s_prior   risk       S  verdict  contacts");
    for (rank, s) in ranked.iter().take(a.top).enumerate() {
        let parts: Vec<&str> = reports[s.index].contacts.iter().map(|c| c.part.as_str()).collect();
        println!(
            "  {:>4} {:>5}  {:>7.3}  {:>7.2}  {:>5.2}  {:>6.3}  {:<7}  {}",
            rank + 1,
            s.index,
            s.s_base,
            s.s_prior,
            s.risk,
            s.score,
            format!("{:?}", s.verdict).to_lowercase(),
            parts.join(" + ")
        );
    }
    match ranked.first() {
        Some(best) => println!("g* = candidate {} (S = {:.3})", best.index, best.score),
        None => println!("no candidate passes both the geometry checks and the prior"),
    }

    if let Some(path) = &a.out {
        let kept_grasps: Vec<Grasp> = kept.iter().map(|s| grasps[s.index]).collect();
        inputs::write_candidates(path, &kept_grasps)?;
        println!("kept {} candidates → {}", kept_grasps.len(), path.display());
    }
    if let Some(path) = &a.report {
        let file = FilterReport {
            scene: &name,
            gripper: &gripper.name,
            weights,
            prior: &prior,
            counts: &counts,
            reasons: &reasons,
            selected: ranked.first().map(|s| s.index),
            scored: &scored,
            reports: &reports,
        };
        inputs::write_atomic(path, file.to_json()?.as_bytes())?;
        println!("report → {}", path.display());
    }
    Ok(())
}
