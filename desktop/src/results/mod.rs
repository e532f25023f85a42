//! `gtpfa results`: the tables of `docs/results.md` from many `gtpfa loop` folders (every
//! task, several seeds): per task and method success_once and success_at_end with 95 % Wilson
//! intervals, the paired difference GTP-FA − s_base on the shared trial seeds (cluster
//! bootstrap), the unseen-grasp macro-F1 of D / E / fused with bootstrap intervals, the
//! perturbation ablation of ManiSkill's OBB grasp, the time it took, and a plot per task.
//!
//! Pure functions of the folders' files, apart from [`load_runs`] (reads them) and
//! [`write`] (writes the Markdown section and the plots).

pub mod markdown;
pub mod stats;

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use gtpfa::attribution::metrics::Confusion;
use gtpfa::episode::{EpisodeRecord, parse_records};
use gtpfa::pipeline::{Method, Selection};
use serde::Deserialize;

use crate::inputs::{self, Kind, bad};
use crate::loop_report::{Summary, last_metrics};
use stats::{Diff, F1, Pair, Rate};

/// The tasks in the order of the tables (the paper's eight).
pub const TASKS: [&str; 8] = [
    "stack-cube",
    "poke-cube",
    "lift-peg-upright",
    "place-sphere",
    "pick-cube",
    "push-cube",
    "pull-cube",
    "pull-cube-tool",
];

/// The methods in the order of the tables.
pub const METHODS: [Method; 5] =
    [Method::SBase, Method::SBasePrior, Method::GtpFa, Method::ManiSkillObb, Method::ManiSkillSolution];

/// One `gtpfa loop` folder, read.
#[derive(Debug)]
pub struct Run {
    /// Its `summary.json`.
    pub summary: Summary,
    /// Its `eval/selection.json`.
    pub selection: Selection,
    /// Its `eval/eval.jsonl`.
    pub eval: Vec<EpisodeRecord>,
    /// Its `eval/solution.jsonl` (ManiSkill's own solution), empty when there is none.
    pub solution: Vec<EpisodeRecord>,
    /// Simulated seconds: the workers' wall time summed over every episode of the run.
    pub episode_seconds: f64,
    /// Episodes of the run (pool, evaluation, solution).
    pub episodes: usize,
    /// Wall-clock seconds `scripts/results.sh` measured for the folder (`wall_s.txt`, one
    /// line per invocation, summed), if it did.
    pub wall_s: Option<f64>,
}

fn records(path: &Path) -> Result<Vec<EpisodeRecord>> {
    let Some(bytes) = inputs::read_if_exists(path, Kind::Records)? else {
        return Ok(Vec::new());
    };
    let text = String::from_utf8(bytes).map_err(|_| inputs::BadInput(format!("{}: not UTF-8 text", path.display())))?;
    let parsed =
        parse_records(&text).map_err(|e| inputs::BadInput(format!("{}: bad records file: {e}", path.display())))?;
    Ok(parsed.records)
}

fn json<T: for<'de> Deserialize<'de>>(path: &Path, what: &str) -> Result<T> {
    let Some(bytes) = inputs::read_if_exists(path, Kind::LoopState)? else {
        return bad(format!("{}: missing ({what})", path.display()));
    };
    serde_json::from_slice(gtpfa::io::strip_bom_bytes(&bytes))
        .map_err(|e| inputs::BadInput(format!("{}: not {what}: {e}", path.display())).into())
}

/// Reads one loop folder.
pub fn load_run(dir: &Path) -> Result<Run> {
    let summary: Summary = json(&dir.join("summary.json"), "a `gtpfa loop` summary")?;
    if summary.format != "gtpfa.loop-summary" {
        return bad(format!(
            "{}: format `{}`, expected gtpfa.loop-summary",
            dir.join("summary.json").display(),
            summary.format
        ));
    }
    let selection: Selection = json(&dir.join("eval").join("selection.json"), "a `gtpfa loop` selection")?;
    let eval = records(&dir.join("eval").join("eval.jsonl"))?;
    let solution = records(&dir.join("eval").join("solution.jsonl"))?;
    let mut episode_seconds = 0.0;
    let mut episodes = 0;
    let mut files = vec![dir.join("eval").join("eval.jsonl"), dir.join("eval").join("solution.jsonl")];
    for it in &summary.iterations {
        files.push(dir.join(format!("iter-{}", it.iter)).join("pool.jsonl"));
    }
    for f in files {
        for r in records(&f)? {
            episode_seconds += f64::from(r.wall_s);
            episodes += 1;
        }
    }
    let wall_s = match std::fs::read_to_string(dir.join("wall_s.txt")) {
        Ok(t) => {
            let mut sum = 0.0;
            for (i, line) in t.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
                let v: f64 = line.trim().parse().map_err(|_| {
                    inputs::BadInput(format!(
                        "{}: line {}: `{}` is not seconds",
                        dir.join("wall_s.txt").display(),
                        i + 1,
                        line.trim()
                    ))
                })?;
                sum += v;
            }
            Some(sum)
        }
        Err(_) => None,
    };
    Ok(Run { summary, selection, eval, solution, episode_seconds, episodes, wall_s })
}

/// Every loop folder directly under `root` (those with a `summary.json`), by name; the folders
/// without one are returned apart (runs not finished yet).
pub fn load_runs(root: &Path) -> Result<(Vec<Run>, Vec<PathBuf>)> {
    if !root.is_dir() {
        return bad(format!("--runs {}: not a folder (the folder of `gtpfa loop` folders)", root.display()));
    }
    let entries = std::fs::read_dir(root).with_context(|| format!("reading {}", root.display()))?;
    let mut dirs: Vec<PathBuf> = entries.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.is_dir()).collect();
    dirs.sort();
    let (mut runs, mut unfinished) = (Vec::new(), Vec::new());
    for d in dirs {
        if d.join("summary.json").is_file() {
            runs.push(load_run(&d)?);
        } else if d.join("loop.json").is_file() {
            unfinished.push(d);
        }
    }
    Ok((runs, unfinished))
}

/// One method on one task, over every run of the task.
#[derive(Clone, Debug, PartialEq)]
pub struct MethodRow {
    /// The method.
    pub method: Method,
    /// success_once.
    pub once: Rate,
    /// success_at_end.
    pub end: Rate,
    /// Runs it was evaluated in.
    pub runs: usize,
}

/// The unseen-grasp macro-F1 of D, E and the fusion on one task, the confusion matrices of
/// the runs' last attribution summed.
#[derive(Clone, Debug, PartialEq)]
pub struct F1Row {
    /// D alone.
    pub d: Option<F1>,
    /// E's kNN prior alone.
    pub e: Option<F1>,
    /// The paper's switch fusion.
    pub fused: Option<F1>,
    /// Runs with an unseen-grasp split.
    pub runs: usize,
}

/// One task's numbers.
#[derive(Clone, Debug, PartialEq)]
pub struct TaskResult {
    /// The task.
    pub task: String,
    /// Loop seeds of its runs.
    pub seeds: Vec<u64>,
    /// One row per method evaluated.
    pub methods: Vec<MethodRow>,
    /// success_at_end of GTP-FA minus s_base, paired on the trial seeds.
    pub gtpfa_minus_sbase: Option<Diff>,
    /// The same for success_once.
    pub gtpfa_minus_sbase_once: Option<Diff>,
    /// Attribution on the unseen-grasp split.
    pub f1: F1Row,
    /// Why ManiSkill's solution or OBB grasp is missing, once per reason.
    pub notes: Vec<String>,
    /// Episodes simulated, and their summed worker seconds.
    pub episodes: usize,
    /// See `episodes`.
    pub episode_seconds: f64,
    /// Wall-clock seconds measured by `scripts/results.sh` (runs that had it).
    pub wall_s: Option<f64>,
}

fn outcome(r: &EpisodeRecord, at_end: bool) -> bool {
    if at_end { r.success_at_end } else { r.success_once }
}

/// Successes and trials of `rows` on each trial seed of one run.
fn per_seed(recs: &[EpisodeRecord], rows: &BTreeSet<usize>, at_end: bool) -> BTreeMap<u64, (usize, usize)> {
    let mut m: BTreeMap<u64, (usize, usize)> = BTreeMap::new();
    for r in recs.iter().filter(|r| r.is_ok() && rows.contains(&r.grasp_index)) {
        let e = m.entry(r.seed).or_default();
        e.0 += usize::from(outcome(r, at_end));
        e.1 += 1;
    }
    m
}

/// A method's records in one run, only the trials its summary counts (a folder may hold more
/// from an earlier invocation), and the rows they are of.
fn method_records(run: &Run, method: Method) -> Option<(Vec<EpisodeRecord>, BTreeSet<usize>)> {
    let s = &run.summary;
    // A summary without the count (written before it was recorded) counts every reference
    // trial on disk.
    let refs = s.baseline_trials.unwrap_or(u32::MAX);
    let upto = |recs: &[EpisodeRecord], k: u32| recs.iter().filter(|r| r.trial < k).cloned().collect::<Vec<_>>();
    if method == Method::ManiSkillSolution {
        if s.maniskill_solution_missing.is_some() || run.solution.is_empty() {
            return None;
        }
        let rows: BTreeSet<usize> = run.solution.iter().map(|r| r.grasp_index).collect();
        return Some((upto(&run.solution, refs), rows));
    }
    let m = run.selection.methods.iter().find(|m| m.method == method)?;
    let k = if method == Method::ManiSkillObb { refs } else { s.eval_trials };
    Some((upto(&run.eval, k), m.rows.iter().copied().collect()))
}

fn rate_of(runs: &[&Run], method: Method, at_end: bool) -> (Rate, usize) {
    let (mut k, mut n, mut used) = (0, 0, 0);
    for run in runs {
        if let Some((recs, rows)) = method_records(run, method) {
            let before = n;
            for (s, t) in per_seed(&recs, &rows, at_end).values() {
                k += s;
                n += t;
            }
            used += usize::from(n > before);
        }
    }
    (Rate { k, n }, used)
}

fn paired(runs: &[&Run], a: Method, b: Method, at_end: bool, resamples: usize, seed: u64) -> Option<Diff> {
    let mut pairs = Vec::new();
    for run in runs {
        let (Some((ra, rows_a)), Some((rb, rows_b))) = (method_records(run, a), method_records(run, b)) else {
            continue;
        };
        let (sa, sb) = (per_seed(&ra, &rows_a, at_end), per_seed(&rb, &rows_b, at_end));
        for (seed, &(a, na)) in &sa {
            if let Some(&(b, nb)) = sb.get(seed) {
                pairs.push(Pair { a, na, b, nb });
            }
        }
    }
    stats::paired_bootstrap(&pairs, resamples, seed)
}

fn f1_row(runs: &[&Run], resamples: usize, seed: u64) -> F1Row {
    let (mut d, mut e, mut f) = (Confusion::default(), Confusion::default(), Confusion::default());
    let mut used = 0;
    for run in runs {
        let Some((_, m)) = last_metrics(&run.summary) else { continue };
        let Some(split) = m.splits.iter().find(|s| s.split.contains("unseen")) else { continue };
        used += 1;
        for (acc, rep) in [(&mut d, &split.d_only), (&mut e, &split.e_only), (&mut f, &split.fused_switch_g2p_top2)] {
            for (l, row) in rep.confusion.counts.iter().enumerate() {
                for (p, v) in row.iter().enumerate() {
                    acc.counts[l][p] += v;
                }
            }
        }
    }
    F1Row {
        d: stats::macro_f1_interval(&d, resamples, seed),
        e: stats::macro_f1_interval(&e, resamples, seed.wrapping_add(1)),
        fused: stats::macro_f1_interval(&f, resamples, seed.wrapping_add(2)),
        runs: used,
    }
}

/// Every task's numbers, in [`TASKS`] order (then any other task), from `runs`.
pub fn aggregate(runs: &[Run], resamples: usize, seed: u64) -> Vec<TaskResult> {
    let mut names: Vec<String> = TASKS.iter().map(ToString::to_string).collect();
    for r in runs {
        if !names.contains(&r.summary.task) {
            names.push(r.summary.task.clone());
        }
    }
    names
        .into_iter()
        .filter_map(|task| {
            let mine: Vec<&Run> = runs.iter().filter(|r| r.summary.task == task).collect();
            if mine.is_empty() {
                return None;
            }
            let methods = METHODS
                .iter()
                .filter_map(|&m| {
                    let (once, runs_once) = rate_of(&mine, m, false);
                    let (end, _) = rate_of(&mine, m, true);
                    (end.n > 0).then_some(MethodRow { method: m, once, end, runs: runs_once })
                })
                .collect();
            let mut notes: Vec<String> = Vec::new();
            for r in &mine {
                let s = &r.summary;
                let mut add = |n: String| {
                    if !notes.contains(&n) {
                        notes.push(n);
                    }
                };
                if s.maniskill_obb.row.is_none() && !s.maniskill_obb.text.is_empty() {
                    add(format!("no ManiSkill OBB grasp: {}", s.maniskill_obb.text));
                }
                if let Some(why) = &s.maniskill_solution_missing {
                    add(format!("no ManiSkill solution: {why}"));
                }
            }
            let walls: Vec<f64> = mine.iter().filter_map(|r| r.wall_s).collect();
            Some(TaskResult {
                seeds: mine.iter().map(|r| r.summary.seed).collect(),
                methods,
                gtpfa_minus_sbase: paired(&mine, Method::GtpFa, Method::SBase, true, resamples, seed),
                gtpfa_minus_sbase_once: paired(&mine, Method::GtpFa, Method::SBase, false, resamples, seed),
                f1: f1_row(&mine, resamples, seed),
                notes,
                episodes: mine.iter().map(|r| r.episodes).sum(),
                episode_seconds: mine.iter().map(|r| r.episode_seconds).sum(),
                wall_s: (!walls.is_empty()).then(|| walls.iter().sum()),
                task,
            })
        })
        .collect()
}

/// One setting of the perturbation ablation (`python -m gtpfa_sapien.perturb_ablation --json`).
#[derive(Clone, Debug, Deserialize, PartialEq)]
pub struct AblationRow {
    /// The setting (`none`, `object pose only`, …, `all (defaults)`).
    pub setting: String,
    /// Trials.
    pub trials: usize,
    /// Trials without an outcome.
    #[serde(default)]
    pub errors: usize,
    /// Successes at the end.
    pub successes: usize,
    /// Trials that slipped.
    #[serde(default)]
    pub slips: usize,
    /// What was rolled out (ManiSkill's OBB grasp through gtpfa's planner, or its solution).
    #[serde(default)]
    pub subject: String,
}

/// One task's perturbation ablation.
#[derive(Clone, Debug, Deserialize, PartialEq)]
pub struct Ablation {
    /// The task.
    pub task: String,
    /// One row per setting.
    pub rows: Vec<AblationRow>,
}

/// The ablation files `ablation-*.json` under `dir`, by task order.
pub fn load_ablations(dir: &Path) -> Result<Vec<Ablation>> {
    let Ok(entries) = std::fs::read_dir(dir) else { return Ok(Vec::new()) };
    let mut out: Vec<Ablation> = Vec::new();
    let mut paths: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name().and_then(|n| n.to_str()).is_some_and(|n| n.starts_with("ablation-") && n.ends_with(".json"))
        })
        .collect();
    paths.sort();
    for p in paths {
        out.push(json(&p, "a perturbation ablation (gtpfa_sapien.perturb_ablation --json)")?);
    }
    out.sort_by_key(|a| TASKS.iter().position(|t| *t == a.task).unwrap_or(TASKS.len()));
    Ok(out)
}

/// Writes the results section into `out` (between the markers, the rest of the file kept; a
/// new file when there is none) and a plot per task into `plots`; returns the plot files.
pub fn write(
    out: &Path,
    plots_dir: &Path,
    results: &[TaskResult],
    ablations: &[Ablation],
    header: &markdown::Header,
) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(plots_dir).with_context(|| format!("creating {}", plots_dir.display()))?;
    let mut written = Vec::new();
    for t in results {
        let groups: Vec<String> = t.methods.iter().map(|m| m.method.name().to_string()).collect();
        let with = |r: stats::Rate| r.value().map(|v| (v, r.interval().0, r.interval().1));
        let png = crate::plots::bars_with_intervals(
            &format!("{}: {} loop seeds, 95 % Wilson intervals", t.task, t.seeds.len()),
            "success rate",
            &groups,
            &[
                ("success_once".into(), t.methods.iter().map(|m| with(m.once)).collect()),
                ("success_at_end".into(), t.methods.iter().map(|m| with(m.end)).collect()),
            ],
        )?;
        let path = plots_dir.join(format!("{}.png", t.task));
        crate::output::write_file(&path, &png)?;
        written.push(path);
    }
    let rel = relative(plots_dir, out.parent().unwrap_or(Path::new(".")));
    let section = markdown::section(results, ablations, header, &rel);
    let old = match inputs::read_if_exists(out, Kind::LoopState)? {
        Some(b) => String::from_utf8(b).map_err(|_| inputs::BadInput(format!("{}: not UTF-8 text", out.display())))?,
        None => String::new(),
    };
    let text = markdown::splice(&old, &section).map_err(|m| inputs::BadInput(format!("{}: {m}", out.display())))?;
    crate::output::write_file(out, text.as_bytes())?;
    Ok(written)
}

/// `path` relative to `base` (for the links of the Markdown), both made absolute first so that
/// `./docs` and `docs` agree; `..` where `path` is beside `base`, not under it.
fn relative(path: &Path, base: &Path) -> String {
    let abs =
        |p: &Path| std::fs::canonicalize(p).unwrap_or_else(|_| std::env::current_dir().unwrap_or_default().join(p));
    let (p, b) = (abs(path), abs(if base.as_os_str().is_empty() { Path::new(".") } else { base }));
    let (pc, bc): (Vec<_>, Vec<_>) = (p.components().collect(), b.components().collect());
    let common = pc.iter().zip(&bc).take_while(|(x, y)| x == y).count();
    let mut parts: Vec<String> = std::iter::repeat_n("..".to_string(), bc.len() - common).collect();
    parts.extend(pc[common..].iter().map(|c| c.as_os_str().to_string_lossy().into_owned()));
    if parts.is_empty() { ".".into() } else { parts.join("/") }
}

#[cfg(test)]
mod tests {
    use gtpfa::episode::EpisodeStatus;
    use gtpfa::pipeline::{Counts, MethodRows};

    use super::*;
    use crate::loop_report::ObbNote;

    fn rec(task: &str, row: usize, seed: u64, ok: bool) -> EpisodeRecord {
        let mut r = EpisodeRecord::failed(task, "X-v1", row, 0, seed, "");
        r.status = EpisodeStatus::Ok;
        r.error = None;
        r.success_at_end = ok;
        r.success_once = true;
        r.wall_s = 2.0;
        r
    }

    /// A run whose s_base grasp (row 1) succeeds on the seeds in `base_ok`, whose GTP-FA
    /// grasp (row 2) succeeds on those in `gtp_ok`, over seeds 0..n.
    fn run(task: &str, loop_seed: u64, n: u64, base_ok: &[u64], gtp_ok: &[u64], solution: bool) -> Run {
        let mut eval = Vec::new();
        for s in 0..n {
            eval.push(rec(task, 1, 100 * loop_seed + s, base_ok.contains(&s)));
            eval.push(rec(task, 2, 100 * loop_seed + s, gtp_ok.contains(&s)));
        }
        let sol: Vec<EpisodeRecord> =
            if solution { (0..n).map(|s| rec(task, 0, 100 * loop_seed + s, s % 2 == 0)).collect() } else { Vec::new() };
        let summary = Summary {
            format: "gtpfa.loop-summary".into(),
            task: task.into(),
            env_id: "X-v1".into(),
            seed: loop_seed,
            candidates: Counts::default(),
            iterations: Vec::new(),
            top_k: 1,
            eval_trials: n as u32,
            eval_seeds: Vec::new(),
            methods: Vec::new(),
            maniskill_obb: ObbNote { row: None, text: "none here".into() },
            maniskill_solution_missing: (!solution)
                .then(|| "task `x` has no ManiSkill motion-planning solution".into()),
            baseline_trials: Some(n as u32),
        };
        let selection = Selection {
            methods: vec![
                MethodRows { method: Method::SBase, rows: vec![1] },
                MethodRows { method: Method::SBasePrior, rows: vec![1] },
                MethodRows { method: Method::GtpFa, rows: vec![2] },
            ],
            risk_from: Some(0),
        };
        let episodes = eval.len() + sol.len();
        Run {
            summary,
            selection,
            eval,
            solution: sol,
            episode_seconds: 2.0 * episodes as f64,
            episodes,
            wall_s: Some(60.0),
        }
    }

    #[test]
    fn seeds_pool_per_task_and_pair_on_trial_seeds() {
        let mut runs = vec![
            run("pull-cube-tool", 0, 10, &[0, 1], &[0, 1, 2, 3, 4, 5, 6, 7], true),
            run("pull-cube-tool", 1, 10, &[3], &[3, 4, 5, 6, 7, 8, 9], true),
            run("poke-cube", 0, 4, &[], &[0, 1, 2, 3], false),
        ];
        // Trials past the summary's counts (left by an earlier, larger invocation) do not count.
        let mut stale = rec("pull-cube-tool", 1, 5000, true);
        stale.trial = 10;
        runs[0].eval.push(stale.clone());
        runs[0].solution.push(stale);
        let t = aggregate(&runs, 500, 3);
        // Task order is the tables' (poke-cube before pull-cube-tool), whatever the runs' order.
        assert_eq!(t.iter().map(|t| t.task.as_str()).collect::<Vec<_>>(), ["poke-cube", "pull-cube-tool"]);
        let ptool = &t[1];
        let row = |m: Method| ptool.methods.iter().find(|r| r.method == m).unwrap();
        assert_eq!(row(Method::SBase).end, Rate { k: 3, n: 20 });
        assert_eq!(row(Method::SBasePrior).end, Rate { k: 3, n: 20 }); // the same grasp counts for both
        assert_eq!(row(Method::GtpFa).end, Rate { k: 15, n: 20 });
        assert_eq!(row(Method::GtpFa).once, Rate { k: 20, n: 20 });
        assert_eq!(row(Method::ManiSkillSolution).end, Rate { k: 10, n: 20 });
        assert_eq!(row(Method::GtpFa).runs, 2);
        assert!(ptool.methods.iter().all(|r| r.method != Method::ManiSkillObb));
        let d = ptool.gtpfa_minus_sbase.unwrap();
        assert!((d.value - 0.6).abs() < 1e-12 && d.lo > 0.0 && d.hi <= 1.0, "{d:?}");
        assert_eq!(d.clusters, 20);
        assert_eq!(ptool.gtpfa_minus_sbase_once.unwrap().value, 0.0);
        assert_eq!(ptool.seeds, [0, 1]);
        assert_eq!((ptool.episodes, ptool.episode_seconds, ptool.wall_s), (60, 120.0, Some(120.0)));
        // No attribution in these runs: no F1, said as such.
        assert_eq!((ptool.f1.runs, ptool.f1.d), (0, None));
        let poke = &t[0];
        assert!(poke.methods.iter().all(|r| r.method != Method::ManiSkillSolution));
        assert!(poke.notes.iter().any(|n| n.contains("no ManiSkill solution")), "{:?}", poke.notes);
        // The same runs and seed, the same numbers.
        assert_eq!(aggregate(&runs, 500, 3), t);
        // The goals in words: the PokeCube bar, the paired-difference bar.
        let g = markdown::goals(&t).join("\n");
        assert!(
            g.contains("poke-cube (no ManiSkill solution): GTP-FA's success_at_end 1.00 against the goal 0.80: met"),
            "{g}"
        );
        assert!(
            g.contains("pull-cube-tool: GTP-FA's success_at_end 0.75 against ManiSkill's solution 0.50: met"),
            "{g}"
        );
        assert!(g.contains("pull-cube-tool: GTP-FA − s_base +0.60"), "{g}");
    }

    #[test]
    fn plot_links_are_relative_to_the_document() {
        let dir = tempfile::tempdir().unwrap();
        let docs = dir.path().join("docs");
        std::fs::create_dir_all(docs.join("results")).unwrap();
        std::fs::create_dir_all(dir.path().join("elsewhere")).unwrap();
        assert_eq!(relative(&docs.join("results"), &docs), "results");
        assert_eq!(relative(&docs.join("./results"), &docs.join(".")), "results");
        assert_eq!(relative(&dir.path().join("elsewhere"), &docs), "../elsewhere");
        assert_eq!(relative(&docs, &docs), ".");
    }

    #[test]
    fn ablation_files_make_their_table() {
        let dir = tempfile::tempdir().unwrap();
        let row = |setting: &str, k: usize| serde_json::json!({"setting": setting, "subject": "ManiSkill's OBB grasp, gtpfa's planner", "trials": 20, "errors": 0, "successes": k, "slips": 1});
        let a = serde_json::json!({"task": "pick-cube", "rows": [row("none", 20), row("all (defaults)", 17)]});
        let b = serde_json::json!({"task": "pull-cube-tool", "rows": [row("none", 18), row("all (defaults)", 18)]});
        std::fs::write(dir.path().join("ablation-pull-cube-tool.json"), b.to_string()).unwrap();
        std::fs::write(dir.path().join("ablation-pick-cube.json"), a.to_string()).unwrap();
        std::fs::write(dir.path().join("notes.json"), "{}").unwrap(); // not an ablation file
        let abl = load_ablations(dir.path()).unwrap();
        // In the tables' task order (pick-cube before pull-cube-tool), whatever the file names.
        assert_eq!(abl.iter().map(|a| a.task.as_str()).collect::<Vec<_>>(), ["pick-cube", "pull-cube-tool"]);
        let text = markdown::section(&[], &abl, &markdown::Header::default(), "results");
        assert!(text.contains("| pick-cube | ManiSkill's OBB grasp, gtpfa's planner | 1.00 [0.84, 1.00] (20/20) | 0.85 [0.64, 0.95] (17/20) | -0.15 |"), "{text}");
        assert!(text.contains("| +0.00 |"), "{text}");
        std::fs::write(dir.path().join("ablation-bad.json"), "{\"task\": 3}").unwrap();
        let e = load_ablations(dir.path()).unwrap_err().to_string();
        assert!(e.contains("ablation-bad.json") && e.contains("not a perturbation ablation"), "{e}");
    }

    #[test]
    fn the_section_lands_between_its_markers() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("results.md");
        std::fs::write(&out, "# Results\n\nKept.\n").unwrap();
        let runs = vec![run("pick-cube", 0, 5, &[0], &[0, 1], true)];
        let t = aggregate(&runs, 100, 0);
        let header =
            markdown::Header { command: "scripts/results.sh".into(), machine: "a test".into(), resamples: 100 };
        let plots = write(&out, &dir.path().join("results"), &t, &[], &header).unwrap();
        assert_eq!(plots.len(), 1);
        assert!(png::Decoder::new(std::io::Cursor::new(std::fs::read(&plots[0]).unwrap())).read_info().is_ok());
        let text = std::fs::read_to_string(&out).unwrap();
        assert!(text.starts_with("# Results\n\nKept.\n\n<!-- gtpfa results: begin"), "{text}");
        assert!(text.contains("| pick-cube | 1 | 0.20 [0.04, 0.62] (1/5) |"), "{text}");
        assert!(text.contains("![pick-cube: success per method](results/pick-cube.png)"), "{text}");
        // Again: replaced, not appended.
        write(&out, &dir.path().join("results"), &t, &[], &header).unwrap();
        assert_eq!(std::fs::read_to_string(&out).unwrap(), text);
    }
}
