//! The loop's Markdown report (`report.md`), one function per section.

use std::fmt::Write as _;

use super::summary::{SelectedGrasp, Summary, fmt_rate, last_metrics};
use crate::attribution::{MetricsFile, splits_markdown, sweep_markdown};
use gtpfa::pipeline::Method;

/// Plot files that exist, by key (`success`, `reliability`, `sweep`) → relative path.
pub type Plots<'a> = [(&'a str, &'a str)];

fn f3(v: f32) -> String {
    if v.is_finite() { format!("{v:.3}") } else { "—".into() }
}

fn plot<'a>(plots: &Plots<'a>, key: &str) -> Option<&'a str> {
    plots.iter().find(|(k, _)| *k == key).map(|(_, p)| *p)
}

/// The Markdown report. `plots` lists the plot files that exist (relative paths).
pub fn markdown(
    s: &Summary,
    detail: &[SelectedGrasp],
    config: &serde_json::Value,
    command: &str,
    timings: &[(String, f64)],
    plots: &Plots<'_>,
) -> String {
    let mut md = String::new();
    header(&mut md, s, command);
    evaluation(&mut md, s, plots);
    selected_grasps(&mut md, s, detail);
    iterations(&mut md, s);
    attribution(&mut md, s, plots);
    settings(&mut md, config, timings);
    md
}

fn header(w: &mut String, s: &Summary, command: &str) {
    let _ = writeln!(w, "# GTP-FA closed loop: {} ({})\n", s.task, s.env_id);
    let _ = writeln!(w, "Command: `gtpfa {command}`\n");
    let c = s.candidates;
    let _ = writeln!(
        w,
        "{} candidates sampled (seed {}); {} pass the geometry checks; the task prior keeps {}, buffers {} and drops {} of those.\n",
        c.total,
        s.seed,
        c.geometry_pass(),
        c.keep,
        c.buffer,
        c.drop
    );
}

fn evaluation(w: &mut String, s: &Summary, plots: &Plots<'_>) {
    let _ = writeln!(w, "## Evaluation\n");
    let _ = writeln!(
        w,
        "Each method's top-{} grasps, each rolled out {} times; trial t of every grasp starts from the same seed, so the methods are compared on paired trials (a grasp selected by two methods is rolled out once and counts for both).{}\n",
        s.top_k,
        s.eval_trials,
        match s.baseline_trials {
            Some(b) if b != s.eval_trials => format!(
                " The references, ManiSkill's OBB grasp and ManiSkill's solution, have {b} trials each, trial t on the same t-th seed: the first {} are the methods' seeds.",
                s.eval_trials
            ),
            _ => String::new(),
        }
    );
    let _ = writeln!(w, "| method | grasps (rows) | episodes | success_once | success_at_end |");
    let _ = writeln!(w, "|---|---|---:|---:|---:|");
    for m in &s.methods {
        let rows: Vec<String> = m.rows.iter().map(ToString::to_string).collect();
        let rows = if m.method == Method::ManiSkillSolution { "its own".to_string() } else { rows.join(", ") };
        let _ = writeln!(
            w,
            "| {} | {} | {} | {} | {} |",
            m.method.name(),
            rows,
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
    match &s.maniskill_solution_missing {
        None => {
            let _ = writeln!(
                w,
                "\nManiSkill solution: ManiSkill's own hand-written motion-planning solution of the task (its grasp, its planner), run through its own code from the same starts, with the same arm-command noise."
            );
        }
        Some(why) => {
            let _ = writeln!(w, "\nNo ManiSkill solution: {why}.");
        }
    }
    if let Some(p) = plot(plots, "success") {
        let _ = writeln!(w, "\n![success per method]({p})\n");
    }
}

fn selected_grasps(w: &mut String, s: &Summary, detail: &[SelectedGrasp]) {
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
            d.verdict.name(),
            d.contacts.join(" + "),
            d.episodes,
            fmt_rate(d.q_once),
            fmt_rate(d.q_end)
        );
    }
    let seeds: Vec<String> = s.eval_seeds.iter().map(ToString::to_string).collect();
    let _ = writeln!(w, "\nEvaluation trial seeds: {}.\n", seeds.join(", "));
}

fn iterations(w: &mut String, s: &Summary) {
    let _ = writeln!(w, "## Iterations\n");
    let _ = writeln!(
        w,
        "| iteration | pool grasps | episodes | pool success_at_end | records trained on | G1 | G2 | P | success | left out | hard-P | risk head |"
    );
    let _ = writeln!(w, "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|");
    for it in &s.iterations {
        let cells: [String; 6] = it.attribution.as_ref().map_or_else(
            || std::array::from_fn(|_| "—".to_string()),
            |m| {
                let l = m.labels;
                [
                    l.g1.to_string(),
                    l.g2.to_string(),
                    l.p.to_string(),
                    l.success.to_string(),
                    (l.ambiguous + l.no_evidence + l.skipped).to_string(),
                    m.hard_p.to_string(),
                ]
            },
        );
        let _ = writeln!(
            w,
            "| {} | {} | {} | {} | {} | {} | {} |",
            it.iter,
            it.pool.len(),
            it.episodes,
            fmt_rate(it.success_at_end),
            it.records_trained_on,
            cells.join(" | "),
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
}

fn attribution(w: &mut String, s: &Summary, plots: &Plots<'_>) {
    let _ = writeln!(w, "\n## Attribution\n");
    let Some((i, m)) = last_metrics(s) else {
        let _ = writeln!(
            w,
            "No iteration had enough labelled failures to train D and E; GTP-FA was scored without a risk head (r = 0).\n"
        );
        return;
    };
    let _ = writeln!(
        w,
        "Iteration {i} ({} records, {} grasp conditions). Macro-F1 of the diagnosis against the weak labels:\n",
        m.records, m.conditions
    );
    let _ = write!(w, "{}", splits_markdown(&m.splits));
    risk_head(w, m, plots);
    if !m.sweep.is_empty() {
        let _ = writeln!(w, "\n### Threshold sweep\n");
        let _ = write!(w, "{}", sweep_markdown(&m.sweep));
        if let Some(p) = plot(plots, "sweep") {
            let _ = writeln!(w, "\n![threshold sweep]({p})");
        }
    }
}

fn risk_head(w: &mut String, m: &MetricsFile, plots: &Plots<'_>) {
    let Some(r) = &m.risk_reliability else {
        let _ = writeln!(w, "\nNo risk head was trained.");
        return;
    };
    let _ = writeln!(
        w,
        "\n### Risk head\n\nr_φ(z(g)) ≈ p_fuse(FM-G2) on pre-execution features; calibration on its training episodes (in-sample): ECE {}.\n",
        f3(r.ece)
    );
    if let Some(p) = plot(plots, "reliability") {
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

fn settings(w: &mut String, config: &serde_json::Value, timings: &[(String, f64)]) {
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
}
