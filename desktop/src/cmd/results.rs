//! `gtpfa results`: the results section of `docs/results.md` from `gtpfa loop` folders (the
//! library is `crate::results`); `scripts/results.sh` runs the loops and then this.

use std::path::PathBuf;

use anyhow::Result;

use crate::inputs::bad;
use crate::results::{self, markdown::Header};
use crate::stdout::outln;

/// Arguments of `gtpfa results`.
#[derive(Debug, clap::Args)]
#[command(after_help = "\
Example (what scripts/results.sh does after its runs):
  gtpfa results --runs results/runs --out docs/results.md --plots docs/results

Every folder directly under --runs with a summary.json is one `gtpfa loop` run (any task, any
seed); folders still without one are listed as unfinished and left out. The section between
the markers `<!-- gtpfa results: begin ... -->` and `<!-- gtpfa results: end -->` of --out is
replaced (appended when the file has none); the rest of the file is kept. ablation-TASK.json
files in --runs (`python -m gtpfa_sapien.perturb_ablation TASK --json`) add the perturbation
table. The same files and --seed give the same numbers.")]
pub struct Args {
    /// The folder holding one `gtpfa loop` folder per task and seed.
    #[arg(long)]
    pub runs: PathBuf,
    /// The Markdown file the section goes into.
    #[arg(long, short = 'o', default_value = "docs/results.md")]
    pub out: PathBuf,
    /// Where the per-task plots go (TASK.png).
    #[arg(long, default_value = "docs/results")]
    pub plots: PathBuf,
    /// Bootstrap resamples of the intervals of differences and F1.
    #[arg(long, default_value_t = 2000)]
    pub resamples: usize,
    /// Seed of the bootstrap.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// The command that made the runs, quoted in the section.
    #[arg(long, default_value = "")]
    pub command: String,
    /// The machine the runs ran on, in words, quoted in the section.
    #[arg(long, default_value = "")]
    pub machine: String,
}

/// Runs `gtpfa results`.
pub fn run(a: &Args) -> Result<()> {
    if a.resamples == 0 {
        return bad("--resamples: need at least 1");
    }
    if crate::inputs::is_stdio(&a.out) || crate::inputs::is_stdio(&a.plots) {
        return bad(
            "--out/--plots: `-` is not supported here (the section is spliced into a file, the plots are PNG files)",
        );
    }
    let (runs, unfinished) = results::load_runs(&a.runs)?;
    if runs.is_empty() {
        return bad(format!("{}: no `gtpfa loop` folder with a summary.json", a.runs.display()));
    }
    for d in &unfinished {
        eprintln!("warning: {}: unfinished (no summary.json yet), left out", d.display());
    }
    let tasks = results::aggregate(&runs, a.resamples, a.seed);
    let ablations = results::load_ablations(&a.runs)?;
    let header = Header { command: a.command.clone(), machine: a.machine.clone(), resamples: a.resamples };
    let plots = results::write(&a.out, &a.plots, &tasks, &ablations, &header)?;
    for t in &tasks {
        let cells: Vec<String> = t
            .methods
            .iter()
            .map(|m| format!("{} {}", m.method.name(), m.end.value().map_or_else(|| "—".into(), |v| format!("{v:.2}"))))
            .collect();
        outln!("{} ({} seeds): success_at_end {}", t.task, t.seeds.len(), cells.join(", "))?;
    }
    for g in results::markdown::goals(&tasks) {
        outln!("goal: {}", g.replace("**", ""))?;
    }
    outln!("wrote {} and {} plots under {}", a.out.display(), plots.len(), a.plots.display())?;
    Ok(())
}
