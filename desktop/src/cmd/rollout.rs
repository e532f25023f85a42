//! `gtpfa rollout`: grasp-conditioned SAPIEN rollouts through ManiSkill3.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::Result;
use gtpfa::episode::{EpisodeRecord, GraspCondition, grasp_stats, trial_seed};
use gtpfa::grasp::Grasp;
use gtpfa::task::Task;

use crate::inputs::{self, BadInput, bad};
use crate::progress;
use crate::rollout::{self, Plan, RecordWriter, Tally, worker};

/// Arguments of `gtpfa rollout`.
#[derive(Debug, clap::Args)]
#[command(after_help = "\
Examples:
  gtpfa rollout --task pull-cube-tool --candidates kept.npy -k 20 --workers 2 --out runs/ptool.jsonl
  gtpfa rollout --task pull-cube-tool --candidates kept.npy -k 20 --out runs/ptool.jsonl --resume
  gtpfa rollout --task pick-cube --candidates c.npy --rows 0-9 -k 5 --no-perturb --out runs/pick.jsonl

Each line of --out is one EpisodeRecord (JSON, schema version 1): the trial's seed and
perturbations, success_once / success_at_end (ManiSkill's meaning), the execution summary xi
(grasped, drop, slip, holding, contacts, goal error, planner failure) and the post-grasp
features x_g. The simulator is the Python package in desktop/sapien (install it with
desktop/sapien/install.sh).")]
pub struct Args {
    /// Built-in task (see `gtpfa tasks`), e.g. `pull-cube-tool` or `PullCubeTool-v1`.
    #[arg(long, short = 't')]
    pub task: String,
    /// Grasp candidates (.npy GraspNet GraspGroup or .json) in the target object's frame.
    #[arg(long, short = 'c')]
    pub candidates: PathBuf,
    /// Trials per grasp condition (K).
    #[arg(short = 'k', long = "trials", default_value_t = 20)]
    pub k: u32,
    /// Output JSON Lines file (appended record by record).
    #[arg(long, short = 'o')]
    pub out: PathBuf,
    /// Keep the records already in --out and run only the missing (grasp, trial) pairs.
    #[arg(long)]
    pub resume: bool,
    /// Candidate rows to run, e.g. `0-9,15` (default: all).
    #[arg(long)]
    pub rows: Option<String>,
    /// Base seed; each trial's seed is derived from it, the row and the trial number.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    #[command(flatten)]
    pub sim: SimArgs,
}

/// How episodes are simulated: workers, perturbations, worker settings (shared by `gtpfa
/// rollout` and `gtpfa loop`).
#[derive(Debug, Clone, clap::Args)]
pub struct SimArgs {
    /// Worker processes (default: one per core).
    #[arg(long, short = 'w')]
    pub workers: Option<usize>,
    /// Std of the target object's initial position shift, metres.
    #[arg(long, default_value_t = 0.005)]
    pub object_xy_sigma: f64,
    /// Std of the target object's initial yaw change, radians.
    #[arg(long, default_value_t = 0.05)]
    pub object_yaw_sigma: f64,
    /// Std of the grasp centre perturbation (grasp frame), metres.
    #[arg(long, default_value_t = 0.002)]
    pub grasp_pos_sigma: f64,
    /// Std of the grasp rotation perturbation, radians.
    #[arg(long, default_value_t = 0.02)]
    pub grasp_rot_sigma: f64,
    /// Std of the noise on each arm joint target per step, radians.
    #[arg(long, default_value_t = 0.002)]
    pub action_noise: f64,
    /// No perturbations at all (trials then differ only by ManiSkill's own reset randomisation).
    #[arg(long)]
    pub no_perturb: bool,
    /// Other worker settings, `KEY=VALUE` (slip_translation, slip_rotation, drop_steps,
    /// settle_steps, max_steps, max_path_steps, use_rrt).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// A worker that sends nothing (not even a heartbeat) for this many seconds is restarted.
    #[arg(long, default_value_t = 120)]
    pub timeout_s: u64,
    /// Python interpreter with gtpfa_sapien's dependencies (default: $GTPFA_PYTHON, else
    /// .venv-sapien/bin/python, else python3).
    #[arg(long)]
    pub python: Option<PathBuf>,
}

fn parse_rows(spec: &str, n: usize) -> Result<Vec<usize>> {
    let mut rows = Vec::new();
    for part in spec.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let (a, b) = match part.split_once('-') {
            Some((a, b)) => (a.trim(), b.trim()),
            None => (part, part),
        };
        let (Ok(a), Ok(b)) = (a.parse::<usize>(), b.parse::<usize>()) else {
            return bad(format!("--rows: `{part}` is not a row or a range like 3-7"));
        };
        if a > b || b >= n {
            return bad(format!("--rows: `{part}` is outside the {n} candidate rows (0-{})", n.saturating_sub(1)));
        }
        rows.extend(a..=b);
    }
    rows.sort_unstable();
    rows.dedup();
    Ok(rows)
}

impl SimArgs {
    /// How to start a worker process (`--python`, the `gtpfa_sapien` package).
    pub fn worker_spec(&self) -> worker::WorkerSpec {
        worker::WorkerSpec { python: worker::find_python(self.python.as_deref()), package_dir: worker::package_dir() }
    }

    /// Silence after which a running worker counts as hung (`--timeout-s`, at least 1 s).
    pub fn timeout(&self) -> Duration {
        Duration::from_secs(self.timeout_s.max(1))
    }

    /// How long a worker may take to start (importing SAPIEN, building an env): at least 300 s.
    pub fn startup(&self) -> Duration {
        Duration::from_secs(300.max(self.timeout_s))
    }

    /// The worker config: perturbation standard deviations (zero with --no-perturb) and the
    /// `--set` pairs.
    pub fn config(&self) -> Result<serde_json::Map<String, serde_json::Value>> {
        let a = self;
        let mut m = serde_json::Map::new();
        let s = if a.no_perturb { 0.0 } else { 1.0 };
        for (k, v) in [
            ("object_xy_sigma", a.object_xy_sigma),
            ("object_yaw_sigma", a.object_yaw_sigma),
            ("grasp_pos_sigma", a.grasp_pos_sigma),
            ("grasp_rot_sigma", a.grasp_rot_sigma),
            ("action_noise", a.action_noise),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(format!("--{}: must be a finite number >= 0, got {v}", k.replace('_', "-")));
            }
            m.insert(k.into(), serde_json::json!(v * s));
        }
        for kv in &a.set {
            let Some((k, v)) = kv.split_once('=') else {
                return bad(format!("--set `{kv}`: expected KEY=VALUE"));
            };
            let value = serde_json::from_str(v.trim()).unwrap_or_else(|_| serde_json::Value::String(v.trim().into()));
            m.insert(k.trim().into(), value);
        }
        Ok(m)
    }
}

/// How each trial's seed is chosen.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Seeds {
    /// From the base seed, the candidate row and the trial (`gtpfa rollout`): every condition
    /// gets its own trials.
    PerCondition(u64),
    /// From the base seed and the trial only: trial t starts from the same seed whatever the
    /// grasp, so conditions (and methods that select them) are compared on paired trials.
    Shared(u64),
}

impl Seeds {
    /// The seed of `trial` of the condition in candidate row `row`.
    pub fn of(self, row: usize, trial: u32) -> u64 {
        match self {
            Self::PerCondition(base) => trial_seed(base, row, trial),
            Self::Shared(base) => trial_seed(base, 0, trial),
        }
    }
}

/// One batch of rollouts: candidate rows of one candidates list, K trials each, appended to
/// one records file.
#[derive(Debug)]
pub struct Batch<'a> {
    /// The task (built-in, with a simulator environment).
    pub task: &'a Task,
    /// All candidates; records name their row in this list.
    pub grasps: &'a [Grasp],
    /// What the candidates are called in messages (their file).
    pub source: String,
    /// Rows to run.
    pub rows: Vec<usize>,
    /// Trials per row.
    pub k: u32,
    /// Trial seeds.
    pub seeds: Seeds,
    /// Records file.
    pub out: &'a Path,
    /// Keep what is in `out` and run only the missing (row, trial) pairs.
    pub resume: bool,
    /// Simulation settings.
    pub sim: &'a SimArgs,
}

/// What a batch did.
#[derive(Debug)]
pub struct BatchOutcome {
    /// Every record in the file afterwards (old and new).
    pub records: Vec<EpisodeRecord>,
    /// Records on disk before the run.
    pub existing: usize,
    /// Counts of the new records.
    pub tally: Tally,
    /// Wall time of the simulation, seconds.
    pub seconds: f64,
}

/// Runs a batch: checks the records already in `out` against the task and candidates, runs
/// the missing trials on worker processes with a progress bar, and returns all records.
pub fn run_batch(b: &Batch<'_>) -> Result<BatchOutcome> {
    let task = b.task;
    if task.spec.env_id.ends_with("-real") {
        return bad(format!("task `{}` has no simulator environment ({})", task.spec.name, task.spec.env_id));
    }
    if b.k == 0 {
        return bad("-k: need at least one trial per grasp");
    }
    let conditions: Vec<(usize, GraspCondition)> =
        b.rows.iter().map(|&i| (i, GraspCondition::from_grasp(&b.grasps[i]))).collect();
    let (mut writer, existing) = RecordWriter::open(b.out, b.resume)?;
    if let Some(w) = &existing.warning {
        eprintln!("warning: {w}");
    }
    let mut done = std::collections::BTreeSet::new();
    for (line, r) in existing.records.iter().enumerate() {
        if r.task != task.spec.name {
            return Err(BadInput(format!(
                "{}: record {} is for task `{}`, not `{}`; use another --out",
                b.out.display(),
                line + 1,
                r.task,
                task.spec.name
            ))
            .into());
        }
        if let (Some(g), Some(c)) = (&r.grasp, b.grasps.get(r.grasp_index))
            && !g.same_as(&GraspCondition::from_grasp(c))
        {
            return Err(BadInput(format!(
                "{}: record {} (grasp {}) was made with a different candidate than row {} of {}; use another --out",
                b.out.display(),
                line + 1,
                r.grasp_index,
                r.grasp_index,
                b.source
            ))
            .into());
        }
        done.insert(r.key());
    }
    let jobs = rollout::pending_jobs(&conditions, b.k, &|row, t| b.seeds.of(row, t), &done);
    let todo: usize = jobs.iter().map(|j| j.trials.len()).sum();
    let workers =
        b.sim.workers.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, std::num::NonZero::get));
    if workers == 0 {
        return bad("--workers: need at least one");
    }
    eprintln!(
        "{}: {} grasp conditions x {} trials; {} on disk, {} to run on {} worker(s)",
        task.spec.env_id,
        conditions.len(),
        b.k,
        done.len(),
        todo,
        workers.min(jobs.len().max(1))
    );
    let plan = Plan {
        task: task.spec.name.clone(),
        env_id: task.spec.env_id.clone(),
        object: std::sync::Arc::clone(&task.target_object().model),
        spec: b.sim.worker_spec(),
        workers,
        timeout: b.sim.timeout(),
        startup: b.sim.startup(),
        config: b.sim.config()?,
    };
    let pb = progress::bar(todo, 1, "episodes");
    pb.enable_steady_tick(Duration::from_millis(500));
    let start = Instant::now();
    let mut tally = Tally::default();
    let n_existing = existing.records.len();
    let mut all: Vec<EpisodeRecord> = existing.records;
    let result = rollout::run(&plan, jobs, &mut writer, &mut |rec, fresh| {
        if fresh {
            tally.add(rec);
            all.push(rec.clone());
            pb.inc(1);
        }
    });
    pb.finish_and_clear();
    result?;
    Ok(BatchOutcome { records: all, existing: n_existing, tally, seconds: start.elapsed().as_secs_f64() })
}

/// Runs `gtpfa rollout`.
pub fn run(a: &Args) -> Result<()> {
    let task = inputs::task(&a.task, None)?;
    let grasps = inputs::candidates(&a.candidates)?;
    if grasps.is_empty() {
        return bad(format!("{}: no candidates", a.candidates.display()));
    }
    let rows = match &a.rows {
        Some(spec) => parse_rows(spec, grasps.len())?,
        None => (0..grasps.len()).collect(),
    };
    let done = run_batch(&Batch {
        task: &task,
        grasps: &grasps,
        source: a.candidates.display().to_string(),
        rows: rows.clone(),
        k: a.k,
        seeds: Seeds::PerCondition(a.seed),
        out: &a.out,
        resume: a.resume,
        sim: &a.sim,
    })?;
    let (tally, secs) = (&done.tally, done.seconds);
    #[allow(clippy::cast_precision_loss)]
    let rate = if secs > 0.0 { tally.written as f64 / secs } else { 0.0 };
    eprintln!(
        "wrote {} records ({} without outcome) to {} in {secs:.1} s ({rate:.2} episodes/s)",
        tally.written,
        tally.errors,
        a.out.display()
    );
    let wanted: std::collections::BTreeSet<usize> = rows.into_iter().collect();
    println!("grasp      n   q_end  q_once  unstable  grasped  drop  slip  planfail  blocked  goal_err");
    for s in grasp_stats(&done.records).iter().filter(|s| wanted.contains(&s.grasp_index)) {
        println!(
            "{:>5} {:>6} {:>7.2} {:>7.2} {:>9.2} {:>8.2} {:>5.2} {:>5.2} {:>9.2} {:>8.2} {:>9.3}",
            s.grasp_index,
            s.n,
            s.q_end,
            s.q_once,
            s.frac_unstable,
            s.grasp_rate,
            s.drop_rate,
            s.slip_rate,
            s.planner_fail_rate,
            s.functional_blocked_rate,
            s.mean_goal_error
        );
    }
    Ok(())
}
