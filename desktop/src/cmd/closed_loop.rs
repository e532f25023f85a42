//! `gtpfa loop`: the closed loop of GTP-FA on one task (the library is `crate::closed_loop`);
//! this module parses and checks the arguments and prints the headline.

use std::path::PathBuf;

use anyhow::Result;

use crate::attribution::Settings;
use crate::closed_loop::{self, LoopConfig, LoopRun};
use crate::inputs::{self, bad};
use crate::loop_report;
use crate::rollout::SimArgs;
use crate::stdout::outln;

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
the same trial seeds; ManiSkill's OBB grasp on --baseline-trials of them), eval/solution.jsonl
(ManiSkill's own solution, --baseline-trials), and report.md with plots/*.png and summary.json.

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
    pub settings: Settings,
    /// Skip the threshold sweep of the last iteration (eight relabel-and-train runs).
    #[arg(long)]
    pub no_sweep: bool,
    /// Leave out the ManiSkill OBB-grasp baseline (ManiSkill's own scripted grasp, evaluated
    /// through gtpfa's planner on the same seeds; only tasks whose ManiSkill solution grasps).
    #[arg(long)]
    pub no_maniskill_obb: bool,
    /// Leave out ManiSkill's own hand-written solution (its own grasp and planner, run through
    /// its own code on the same seeds and perturbations; every task but PokeCube has one).
    #[arg(long)]
    pub no_maniskill_solution: bool,
    /// Trials of each reference, ManiSkill's OBB grasp and ManiSkill's solution: trial t on
    /// the evaluation's t-th seed, the first --eval-trials shared with the methods (default:
    /// top-k × eval-trials, as many episodes as each method has).
    #[arg(long, value_name = "N")]
    pub baseline_trials: Option<u32>,
    #[command(flatten)]
    pub sim: SimArgs,
}

fn validate(a: &Args) -> Result<()> {
    inputs::not_stdio("--out", &a.out, "the run writes a folder of files; give a folder name")?;
    inputs::sample_count("--candidates", a.count)?;
    let checks: [(bool, &str); 9] = [
        (a.iters >= 1, "--iters: need at least 1"),
        (a.count >= 1, "--candidates: need at least 1"),
        (a.pool >= 1, "--pool: need at least 1 grasp"),
        (a.k >= 1, "-k: need at least one trial per grasp"),
        (a.top_k >= 1, "--top-k: need at least 1"),
        (a.eval_trials >= 1, "--eval-trials: need at least 1"),
        (a.baseline_trials != Some(0), "--baseline-trials: need at least 1"),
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

/// Runs `gtpfa loop`.
pub fn run(a: &Args) -> Result<()> {
    validate(a)?;
    let task = inputs::task(&a.task, None)?;
    let command: Vec<String> = std::env::args().skip(1).collect();
    let summary = closed_loop::run(&LoopRun {
        config: config(a, &task.spec.name)?,
        settings: &a.settings,
        sim: &a.sim,
        out: &a.out,
        maniskill_obb: !a.no_maniskill_obb,
        maniskill_solution: !a.no_maniskill_solution,
        baseline_trials: a
            .baseline_trials
            .unwrap_or_else(|| u32::try_from(a.top_k).unwrap_or(u32::MAX).saturating_mul(a.eval_trials)),
        command: command.join(" "),
    })?;
    outln!("{}", loop_report::headline(&summary))?;
    outln!("report: {}", a.out.join("report.md").display())?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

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
