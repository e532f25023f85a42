//! What `gtpfa loop` reports: `summary.json` ([`summary`]), the Markdown report
//! ([`markdown`]) and its plots. Everything except [`write`] is a pure function of its inputs.

mod markdown;
mod summary;

use std::path::Path;

use anyhow::{Context, Result};

pub use summary::{
    IterationSummary, MethodResult, ObbNote, SelectedGrasp, Summary, fmt_rate, headline, last_metrics, mean,
    method_results, selection_detail, success_rate,
};

use crate::plots;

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
    crate::output::write_file(&dir.join("summary.json"), serde_json::to_string_pretty(s)?.as_bytes())?;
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
    crate::output::write_file(&pdir.join("success.png"), &png)?;
    written.push(("success", "plots/success.png"));
    if let Some((i, m)) = last_metrics(s) {
        if let Some(r) = &m.risk_reliability {
            let png = plots::reliability(&format!("risk head (iteration {i}): ECE {:.3}", r.ece), &r.bins)?;
            crate::output::write_file(&pdir.join("reliability.png"), &png)?;
            written.push(("reliability", "plots/reliability.png"));
        }
        if !m.sweep.is_empty() {
            let names: Vec<String> = m.sweep.iter().map(|r| format!("{}/{}", r.theta_low, r.theta_high)).collect();
            let f1: Vec<Option<f64>> = m.sweep.iter().map(|r| r.value.map(f64::from)).collect();
            let cov: Vec<Option<f64>> = m.sweep.iter().map(|r| Some(f64::from(r.counts.coverage()))).collect();
            let png = plots::lines(
                &format!("threshold sweep (iteration {i})"),
                "θ_low / θ_high",
                "value",
                &names,
                &[("unseen-grasp fused macro-F1".into(), f1), ("label coverage".into(), cov)],
            )?;
            crate::output::write_file(&pdir.join("sweep.png"), &png)?;
            written.push(("sweep", "plots/sweep.png"));
        }
    }
    let md = markdown::markdown(s, detail, config, command, timings, &written);
    crate::output::write_file(&dir.join("report.md"), md.as_bytes())?;
    Ok(written.len())
}

#[cfg(test)]
mod tests {
    use gtpfa::episode::EpisodeRecord;
    use gtpfa::pipeline::{Method, MethodRows, Selection};

    use super::*;

    fn rec(grasp: usize, trial: u32, seed: u64, once: bool, end: bool) -> EpisodeRecord {
        let line = format!(
            r#"{{"schema":1,"task":"pick-cube","env_id":"PickCube-v1","grasp_index":{grasp},"trial":{trial},"seed":{seed},"status":"ok","success_once":{once},"success_at_end":{end}}}"#
        );
        EpisodeRecord::from_json_line(&line, 0).unwrap_or_else(|e| panic!("{e}: {line}"))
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
}
