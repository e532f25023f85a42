//! `synthetic_records`: write a seeded synthetic rollout run as an episode records file.
//!
//! The companion of `diagnose_records` for machines without a simulator: the records come
//! from [`gtpfa::attribution::synthetic::pull_tool_run`] (PullCubeTool-like grasp conditions
//! with a known failure structure: the hook end blocks the functional part, the next stretch
//! slips, the middle sometimes fails in the planner) and are written as JSON Lines of
//! `EpisodeRecord`, the format `gtpfa rollout` appends and `gtpfa attribute` reads.
//!
//! ```sh
//! cargo run -p gtpfa-embed --bin synthetic_records -- runs/synth.jsonl --conditions 40 --trials 8 --seed 0
//! gtpfa attribute --records runs/synth.jsonl --out runs/models --epochs-d 30 --epochs-e 30 --batch-d 32 --lr 3e-3
//! cargo run -p gtpfa-embed --bin diagnose_records -- runs/models runs/synth.jsonl
//! ```

use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use gtpfa::attribution::synthetic::pull_tool_run;

const USAGE: &str = "usage: synthetic_records OUT.jsonl [--conditions N] [--trials K] [--seed S]";

fn run() -> Result<()> {
    let mut args = std::env::args().skip(1);
    let (mut out, mut conditions, mut trials, mut seed) = (None, 40_usize, 8_u32, 0_u64);
    while let Some(a) = args.next() {
        let mut value = |name: &str| args.next().with_context(|| format!("{name} needs a value\n{USAGE}"));
        match a.as_str() {
            "--conditions" => conditions = value("--conditions")?.parse().context("--conditions")?,
            "--trials" => trials = value("--trials")?.parse().context("--trials")?,
            "--seed" => seed = value("--seed")?.parse().context("--seed")?,
            s if s.starts_with('-') => bail!("unknown option `{s}`\n{USAGE}"),
            s if out.is_none() => out = Some(s.to_owned()),
            s => bail!("unexpected argument `{s}`\n{USAGE}"),
        }
    }
    let out = out.context(USAGE)?;
    if conditions == 0 || trials == 0 {
        bail!("--conditions and --trials must be at least 1");
    }
    let recs = pull_tool_run(conditions, trials, seed);
    let mut text = String::new();
    for r in &recs {
        text.push_str(&r.to_json_line());
        text.push('\n');
    }
    std::fs::write(&out, text).with_context(|| format!("{out}: cannot write"))?;
    let failed = recs.iter().filter(|r| !r.success_at_end).count();
    println!(
        "wrote {} records ({conditions} grasp conditions × {trials} trials, {failed} failed) to {out}",
        recs.len()
    );
    Ok(())
}

fn main() -> ExitCode {
    run().map_or_else(
        |e| {
            eprintln!("synthetic_records: {e:#}");
            ExitCode::from(2)
        },
        |()| ExitCode::SUCCESS,
    )
}
