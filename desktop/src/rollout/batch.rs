//! One batch of rollouts (candidate rows of one candidates list, K trials each, into one
//! records file), as `gtpfa rollout` and each rollout stage of `gtpfa loop` run it.

use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::Result;
use gtpfa::episode::{EpisodeRecord, GraspCondition, trial_seed};
use gtpfa::grasp::Grasp;
use gtpfa::task::Task;

use super::settings::SimArgs;
use super::{Cancel, Plan, RecordWriter, RunEvent, Tally};
use crate::inputs::{BadInput, bad};
use crate::progress;

/// How each trial's seed is chosen.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Seeds {
    /// From the base seed, the candidate row and the trial (`gtpfa rollout`): every condition
    /// gets its own trials.
    PerCondition(u64),
    /// From the base seed and the trial only: trial t starts from the same seed whatever the
    /// grasp, so conditions (and methods that select them) are compared on paired trials.
    Shared(u64),
    /// Trial 0 of row `r` starts from seed `r` of the list (a list of starts, one per row, as
    /// `gtpfa learn` collects demonstrations from chosen starts); later trials from seeds
    /// derived from it. A row beyond the list derives from seed 0.
    ByRow(std::sync::Arc<Vec<u64>>),
}

impl Seeds {
    /// The seed of `trial` of the condition in candidate row `row`.
    pub fn of(&self, row: usize, trial: u32) -> u64 {
        match self {
            Self::PerCondition(base) => trial_seed(*base, row, trial),
            Self::Shared(base) => trial_seed(*base, 0, trial),
            Self::ByRow(list) => {
                let s = list.get(row).copied().unwrap_or(0);
                if trial == 0 { s } else { trial_seed(s, 0, trial) }
            }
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
    /// The run was cancelled before every trial ran.
    pub cancelled: bool,
}

/// What [`run_batch_with`] reports while it goes.
#[derive(Debug)]
pub enum BatchEvent<'a> {
    /// The run starts: `on_disk` trials are already done, `todo` will run on `workers` worker
    /// processes.
    Started {
        /// Records already in the file.
        on_disk: usize,
        /// Trials to run.
        todo: usize,
        /// Worker processes.
        workers: usize,
    },
    /// A record arrived or a warning, as [`super::run`] reports them.
    Run(RunEvent<'a>),
}

/// Checks a policy file (`--set policy=FILE`) before any worker starts: both files readable, the
/// weights of the shapes the JSON names, and made for `env_id`. The worker checks the input
/// size against the env's observation.
pub fn check_policy(json: &Path, env_id: &str) -> Result<()> {
    let text = crate::inputs::read_text(json, crate::inputs::Kind::LoopState)?;
    let weights = json.with_extension("safetensors");
    let bytes = crate::inputs::read(&weights, crate::inputs::Kind::LoopState)?;
    let p = gtpfa::policy::net::Policy::from_bytes(&text, &bytes)
        .map_err(|e| BadInput(format!("{}: not a usable policy: {e}", json.display())))?;
    if p.config.action_dim != gtpfa::policy::net::ACTION_DIM {
        return bad(format!(
            "{}: the policy gives {} actions; the worker acts with {} (an end-effector delta pose and the gripper)",
            json.display(),
            p.config.action_dim,
            gtpfa::policy::net::ACTION_DIM
        ));
    }
    if p.config.env_id != env_id {
        return bad(format!(
            "{}: the policy was trained for {} ({}), this run is {env_id}",
            json.display(),
            p.config.env_id,
            p.config.task
        ));
    }
    Ok(())
}

/// Runs a batch: checks the records already in `out` against the task and candidates, runs
/// the missing trials on worker processes with a progress bar and warnings on stderr, and
/// returns all records.
pub fn run_batch(b: &Batch<'_>) -> Result<BatchOutcome> {
    let mut pb = None;
    // Ray actors started and the nodes they run on, for the bar's message.
    let (mut actors, mut nodes) = (0usize, std::collections::BTreeSet::new());
    let out = run_batch_with(b, &Cancel::default(), &mut |e| match e {
        BatchEvent::Started { todo, .. } => {
            let bar = progress::bar(todo, 1, "episodes");
            bar.enable_steady_tick(Duration::from_millis(500));
            pb = Some(bar);
        }
        BatchEvent::Run(RunEvent::Record(_, true)) => {
            if let Some(bar) = &pb {
                bar.inc(1);
            }
        }
        BatchEvent::Run(RunEvent::Record(_, false) | RunEvent::Started(None)) => {}
        BatchEvent::Run(RunEvent::Started(Some(node))) => {
            actors += 1;
            nodes.insert(node.to_owned());
            if let Some(bar) = &pb {
                bar.set_message(format!("episodes on Ray: {actors} actor(s) started on {} node(s)", nodes.len()));
            }
        }
        BatchEvent::Run(RunEvent::Notice(s)) => {
            if let Some(bar) = &pb {
                bar.suspend(|| eprintln!("warning: {s}"));
            } else {
                eprintln!("warning: {s}");
            }
        }
    });
    if let Some(bar) = pb {
        bar.finish_and_clear();
    }
    if actors > 0 {
        let names: Vec<&str> = nodes.iter().map(String::as_str).collect();
        eprintln!("Ray: {actors} actor(s) started on {} node(s): {}", nodes.len(), names.join(", "));
    }
    out
}

/// [`run_batch`] without the progress bar: `on_event` sees the start, every record and every
/// warning, and `cancel` stops the run early (the records written so far stay; the outcome says
/// `cancelled`). The desktop tool's Rollouts panel runs batches this way on a background thread.
pub fn run_batch_with(
    b: &Batch<'_>,
    cancel: &Cancel,
    on_event: &mut dyn FnMut(BatchEvent<'_>),
) -> Result<BatchOutcome> {
    let task = b.task;
    if task.spec.env_id.ends_with("-real") {
        return bad(format!("task `{}` has no simulator environment ({})", task.spec.name, task.spec.env_id));
    }
    if b.k == 0 {
        return bad("-k: need at least one trial per grasp");
    }
    // Checked before anything is written (an unknown --set key, a bad value, a policy that
    // cannot run here).
    let config = b.sim.worker_config()?;
    if let Some(p) = config.get("policy").and_then(|v| v.as_str()).filter(|p| !p.is_empty()) {
        check_policy(Path::new(p), &task.spec.env_id)?;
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
    let jobs = super::pending_jobs(&conditions, b.k, &|row, t| b.seeds.of(row, t), &done);
    let todo: usize = jobs.iter().map(|j| j.trials.len()).sum();
    let spec = b.sim.worker_spec();
    let cluster_cpus = match (&spec.ray, b.sim.workers) {
        (Some(cluster), None) => cluster.cpus(&spec.package_dir),
        _ => None,
    };
    let workers = b
        .sim
        .workers
        .or(cluster_cpus)
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, std::num::NonZero::get));
    if workers == 0 {
        return bad("--workers: need at least one");
    }
    let used_workers = workers.min(todo.max(1));
    let on = match (&b.sim.backend, &b.sim.ray_address) {
        (super::settings::Backend::Process, _) => "worker(s)".to_owned(),
        (super::settings::Backend::Ray, Some(a)) => format!("Ray actor(s) on the cluster at {a}"),
        (super::settings::Backend::Ray, None) => "Ray actor(s) on a local cluster".to_owned(),
    };
    eprintln!(
        "{}: {} grasp conditions x {} trials; {} on disk, {} to run on {} {on}",
        task.spec.env_id,
        conditions.len(),
        b.k,
        done.len(),
        todo,
        used_workers
    );
    let plan = Plan {
        task: task.spec.name.clone(),
        env_id: task.spec.env_id.clone(),
        object: std::sync::Arc::clone(&task.target_object().model),
        spec,
        workers,
        timeout: b.sim.timeout(),
        startup: b.sim.startup(),
        config,
        cancel: cancel.clone(),
    };
    on_event(BatchEvent::Started { on_disk: done.len(), todo, workers: used_workers });
    let start = Instant::now();
    let mut tally = Tally::default();
    let n_existing = existing.records.len();
    let mut all: Vec<EpisodeRecord> = existing.records;
    super::run(&plan, jobs, &mut writer, &mut |e| {
        if let RunEvent::Record(rec, true) = e {
            tally.add(rec);
            all.push(rec.clone());
        }
        on_event(BatchEvent::Run(e));
    })?;
    let cancelled = cancel.is_cancelled() && tally.written < todo;
    Ok(BatchOutcome { records: all, existing: n_existing, tally, seconds: start.elapsed().as_secs_f64(), cancelled })
}
