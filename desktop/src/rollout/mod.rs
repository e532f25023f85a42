//! The rollout driver: spreads grasp conditions over worker processes and appends every
//! episode record to a JSON Lines file as it arrives.
//!
//! Durability: each record is written with its newline in one `write` and synced before the
//! next; `--resume` re-reads the file (ignoring a truncated last line, with a warning) and runs
//! only the missing `(grasp, trial)` pairs. A worker that crashes or stops sending messages for
//! `timeout` is killed and restarted; its condition's remaining trials are retried once; a
//! trial that fails again is recorded as `status: "error"` with the reason, and the condition's
//! later trials go on.
//!
//! With `--trajectories` each episode's trajectory goes, just before its record, to the
//! records file's sidecar ([`trajectory`]: `runs/pick.traj.jsonl`), with the same durability.
//!
//! Cancelling ([`Cancel`]) stops handing out work and kills the workers at once: every record
//! that arrived before is on disk, the trials in flight are not recorded, and `--resume` (or the
//! next run of the desktop tool) runs them later.

pub mod batch;
pub mod obb;
pub mod ray;
pub mod settings;
pub mod trajectory;
pub mod worker;

use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, RecvTimeoutError};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use anyhow::{Context, Result};
use gtpfa::episode::{EpisodeRecord, EpisodeStatus, GraspCondition, parse_records};
use gtpfa::object::ObjectModel;
use gtpfa::trajectory::Trajectory;

pub use self::batch::{Batch, BatchEvent, Seeds, run_batch, run_batch_with};
pub use self::settings::SimArgs;
use self::worker::{Event, Message, RunRequest, StartError, TrialSpec, Worker, WorkerSpec};
use crate::inputs::BadInput;

/// One grasp condition's pending trials.
#[derive(Clone, Debug)]
pub struct Job {
    /// Candidate row.
    pub grasp_index: usize,
    /// The candidate (object frame).
    pub grasp: GraspCondition,
    /// Trials still to run.
    pub trials: Vec<TrialSpec>,
    /// 0 on the first attempt, 1 on the retry after a crash or hang.
    pub attempt: u32,
}

/// Settings of a rollout run.
#[derive(Debug)]
pub struct Plan {
    /// Built-in task name (kebab case).
    pub task: String,
    /// ManiSkill env id.
    pub env_id: String,
    /// The target object's model (labels contact parts, functional parts).
    pub object: Arc<ObjectModel>,
    /// How to start workers.
    pub spec: WorkerSpec,
    /// Number of worker processes.
    pub workers: usize,
    /// A worker silent for this long is considered hung.
    pub timeout: Duration,
    /// Start-up time allowed for a worker (imports, first env).
    pub startup: Duration,
    /// Worker config: every setting of the worker's `Config` ([`SimArgs::worker_config`]).
    pub config: serde_json::Map<String, serde_json::Value>,
    /// Set from another thread to stop the run early.
    pub cancel: Cancel,
}

/// A flag another thread sets to stop a run (the desktop tool's Cancel button). Clones share the
/// flag.
#[derive(Clone, Debug, Default)]
pub struct Cancel(Arc<AtomicBool>);

impl Cancel {
    /// Asks the run to stop: no new trial starts, running workers are killed, records already
    /// written stay.
    pub fn cancel(&self) {
        self.0.store(true, Ordering::SeqCst);
    }

    /// Whether [`Self::cancel`] was called.
    pub fn is_cancelled(&self) -> bool {
        self.0.load(Ordering::SeqCst)
    }
}

/// What a run reports while it goes, besides the records file.
#[derive(Debug)]
pub enum RunEvent<'a> {
    /// A record arrived; `fresh` is false for a duplicate that was not written.
    Record(&'a EpisodeRecord, bool),
    /// A worker was restarted, a trial recorded as failed, a line ignored (a warning).
    Notice(&'a str),
    /// A worker started; with the Ray backend, the node its actor was placed on.
    Started(Option<&'a str>),
}

/// The trials of `rows × 0..k` not yet in `done`, grouped by condition, each with the seed
/// `seed(row, trial)`.
pub fn pending_jobs(
    grasps: &[(usize, GraspCondition)],
    k: u32,
    seed: &dyn Fn(usize, u32) -> u64,
    done: &BTreeSet<(usize, u32)>,
) -> Vec<Job> {
    grasps
        .iter()
        .filter_map(|&(grasp_index, grasp)| {
            let trials: Vec<TrialSpec> = (0..k)
                .filter(|t| !done.contains(&(grasp_index, *t)))
                .map(|trial| TrialSpec { trial, seed: seed(grasp_index, trial) })
                .collect();
            (!trials.is_empty()).then_some(Job { grasp_index, grasp, trials, attempt: 0 })
        })
        .collect()
}

/// Splits conditions into runs of their trials while there are fewer jobs than workers, so that
/// every worker has work: a reference rolled out as one condition with many trials (ManiSkill's
/// solution, its OBB grasp) then runs on every core. An episode depends on its seed only, so the
/// records are the same; the largest job is halved each time, its trials kept in order.
fn spread(mut jobs: Vec<Job>, workers: usize) -> Vec<Job> {
    while jobs.len() < workers {
        let Some(i) = (0..jobs.len())
            .max_by_key(|&i| (jobs[i].trials.len(), std::cmp::Reverse(i)))
            .filter(|&i| jobs[i].trials.len() >= 2)
        else {
            break;
        };
        let half = jobs[i].trials.len() / 2;
        let rest = jobs[i].trials.split_off(half);
        let second = Job { trials: rest, ..jobs[i].clone() };
        jobs.insert(i + 1, second);
    }
    jobs
}

/// An append-only records file, and its trajectories sidecar ([`trajectory::SidecarWriter`]).
#[derive(Debug)]
pub struct RecordWriter {
    file: File,
    path: PathBuf,
    written: BTreeSet<(usize, u32)>,
    trajectories: trajectory::SidecarWriter,
    /// Trajectories arrived but the records are not a regular file (said once).
    dropped_trajectories: bool,
}

/// What was already in an output file.
#[derive(Debug, Default)]
pub struct Existing {
    /// The records on disk.
    pub records: Vec<EpisodeRecord>,
    /// A warning about a truncated last line (of the records, or of the trajectories
    /// sidecar: then one `warning:` line each), if there was one.
    pub warning: Option<String>,
}

#[cfg(unix)]
fn is_fifo(m: &std::fs::Metadata) -> bool {
    use std::os::unix::fs::FileTypeExt as _;
    m.file_type().is_fifo()
}

#[cfg(not(unix))]
fn is_fifo(_: &std::fs::Metadata) -> bool {
    false
}

impl RecordWriter {
    /// Opens `path` for appending. With `resume`, reads what is there (cutting a truncated last
    /// line); without, refuses a non-empty existing file.
    pub fn open(path: &Path, resume: bool) -> Result<(Self, Existing)> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        let mut existing = Existing::default();
        // A device (/dev/null) has no sidecar next to it.
        let regular = !matches!(std::fs::metadata(path), Ok(m) if !m.is_file());
        let text = match std::fs::metadata(path) {
            Ok(m) if is_fifo(&m) => {
                return Err(BadInput(format!(
                    "{}: is a FIFO (named pipe); --out must be a regular file (records are appended to it and read back by --resume)",
                    path.display()
                ))
                .into());
            }
            // A device such as /dev/null is written through and holds nothing to resume.
            Ok(m) if !resume && !m.is_file() && !m.is_dir() => Vec::new(),
            _ => crate::inputs::read_if_exists(path, crate::inputs::Kind::Records)?.unwrap_or_default(),
        };
        if !text.is_empty() && !resume {
            return Err(BadInput(format!(
                "{}: already has records; pass --resume to run only the missing (grasp, trial) pairs, or choose another --out",
                path.display()
            ))
            .into());
        }
        let text = String::from_utf8_lossy(&text);
        let parsed = parse_records(&text).with_context(|| format!("{}: bad records file", path.display()))?;
        // Checked (a stale or broken sidecar) before the records file is created.
        let trajectories = trajectory::SidecarWriter::open(path, resume, regular)?;
        let file = OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .with_context(|| format!("opening {}", path.display()))?;
        if parsed.valid_len < text.len() {
            // Cut the torn line so that the next record starts on a line of its own.
            file.set_len(parsed.valid_len as u64).with_context(|| format!("truncating {}", path.display()))?;
        }
        if let Some(issue) = &parsed.truncated_tail {
            existing.warning = Some(format!("{}: line {}: {}", path.display(), issue.line, issue.message));
        }
        if let Some(t) = &trajectories.warning {
            existing.warning = Some(match existing.warning.take() {
                Some(w) => format!("{w}\nwarning: {t}"),
                None => t.clone(),
            });
        }
        let mut w = Self {
            file,
            path: path.to_path_buf(),
            written: BTreeSet::new(),
            trajectories,
            dropped_trajectories: false,
        };
        if parsed.missing_newline {
            w.file.write_all(b"\n")?;
        }
        for r in &parsed.records {
            w.written.insert(r.key());
        }
        existing.records = parsed.records;
        Ok((w, existing))
    }

    /// Appends a record (one write of the line and its newline, then a sync). Returns `false`
    /// for a duplicate `(grasp, trial)`, which is not written.
    pub fn append(&mut self, rec: &EpisodeRecord) -> Result<bool> {
        if !self.written.insert(rec.key()) {
            return Ok(false);
        }
        let mut line = rec.to_json_line();
        line.push('\n');
        self.file.write_all(line.as_bytes()).with_context(|| format!("writing {}", self.path.display()))?;
        self.file.sync_data().with_context(|| format!("syncing {}", self.path.display()))?;
        Ok(true)
    }

    /// Appends a trajectory to the sidecar (created at the first one; one write and a sync).
    /// Returns `false` for a duplicate `(grasp, trial)`, which is not written, and when the
    /// records are not a regular file (a device), where there is no sidecar.
    pub fn append_trajectory(&mut self, traj: &Trajectory) -> Result<bool> {
        self.trajectories.append(traj)
    }

    /// The trajectories sidecar's path (`None` when the records are not a regular file).
    pub fn sidecar(&self) -> Option<&Path> {
        self.trajectories.path()
    }
}

/// Fills in what only the driver knows: the object part of each contact, and whether a contact
/// lies on a functional part of the target (the tool's working end is blocked).
///
/// Only for tasks whose target is a tool acting on another object ([`TOOL_TASKS`]); elsewhere a
/// functional part is one the task prefers free (LiftPegUpright's red end), and touching it is
/// not a blocked tool.
pub fn annotate(rec: &mut EpisodeRecord, object: &ObjectModel) {
    let tool = TOOL_TASKS.contains(&rec.task.as_str());
    if let Some(x) = &mut rec.x_g {
        for c in &mut x.contacts {
            let (part, _) = object.nearest_part(c.point_object.into());
            c.part = Some(object.part_name(part).to_owned());
            if tool && object.is_functional_index(part) {
                rec.xi.functional_blocked = true;
            }
        }
    }
}

/// Tasks whose target object is a tool with a working end (hook, peg head).
pub const TOOL_TASKS: &[&str] = &["pull-cube-tool", "poke-cube"];

enum ToMain {
    Started(Option<String>),
    Record(Box<EpisodeRecord>),
    Trajectory(Box<Trajectory>),
    Beat,
    Notice(String),
    Fatal(anyhow::Error),
}

/// Runs all `jobs`, writing records through `writer`; `on_event` sees every record written and
/// every warning. Returns early (with `Ok`) when `plan.cancel` is set.
pub fn run(
    plan: &Plan,
    jobs: Vec<Job>,
    writer: &mut RecordWriter,
    on_event: &mut dyn FnMut(RunEvent<'_>),
) -> Result<()> {
    let total: usize = jobs.iter().map(|j| j.trials.len()).sum();
    if total == 0 {
        return Ok(());
    }
    let jobs = spread(jobs, plan.workers);
    let n_workers = plan.workers.clamp(1, jobs.len());
    let queue = Arc::new(Mutex::new(jobs.into_iter().collect::<VecDeque<_>>()));
    let (tx, rx) = mpsc::channel::<ToMain>();
    let started = std::sync::atomic::AtomicUsize::new(0);
    std::thread::scope(|scope| -> Result<()> {
        for id in 0..n_workers {
            let tx = tx.clone();
            let queue = Arc::clone(&queue);
            let started = &started;
            scope.spawn(move || worker_loop(id, plan, &queue, &tx, started));
        }
        drop(tx);
        let mut fatal = None;
        for msg in rx {
            match msg {
                ToMain::Record(mut rec) => {
                    annotate(&mut rec, &plan.object);
                    let fresh = writer.append(&rec)?;
                    on_event(RunEvent::Record(&rec, fresh));
                }
                ToMain::Trajectory(t) => {
                    if writer.sidecar().is_none() && !writer.dropped_trajectories {
                        writer.dropped_trajectories = true;
                        on_event(RunEvent::Notice(&format!(
                            "{}: not a regular file; trajectories are not written",
                            writer.path.display()
                        )));
                    }
                    writer.append_trajectory(&t)?;
                }
                ToMain::Beat => {}
                ToMain::Started(node) => on_event(RunEvent::Started(node.as_deref())),
                ToMain::Notice(s) => on_event(RunEvent::Notice(&s)),
                ToMain::Fatal(e) => {
                    // Stop handing out work; the other workers finish their current condition.
                    if let Ok(mut q) = queue.lock() {
                        q.clear();
                    }
                    fatal.get_or_insert(e);
                }
            }
        }
        if let Some(e) = fatal {
            return Err(e);
        }
        // Every worker gave up (the cluster had no room for them) with work left: say so rather
        // than end as if the run were complete.
        let left: usize = queue.lock().map_or(0, |q| q.iter().map(|j| j.trials.len()).sum());
        if left > 0 && !plan.cancel.is_cancelled() {
            anyhow::bail!("{left} trial(s) were not run: no worker was left to run them; run again with --resume");
        }
        Ok(())
    })
}

pub(crate) fn start_error(e: StartError) -> anyhow::Error {
    match e {
        StartError::NoPython(m) => BadInput(format!("cannot run Python ({m}); {}", worker::install_hint())).into(),
        StartError::Fatal(code, m) => {
            let what = match code.as_str() {
                "no_vulkan" => {
                    "SAPIEN finds no Vulkan rendering device (ManiSkill needs one even for state-only simulation)"
                }
                "missing_package" => "the Python environment lacks ManiSkill3/SAPIEN or gtpfa_sapien",
                "ray_missing" => "Ray is not installed for the worker's Python",
                "ray_unreachable" => "no Ray cluster at --ray-address",
                "ray_auth" => "the Ray cluster refused the connection (token authentication)",
                "ray_version" => "the Ray cluster runs another version of Ray or Python than the worker",
                "ray_no_resources" => "the Ray cluster has no room for a rollout actor",
                "ray_start_failed" => "the local Ray cluster did not start",
                "ray_init_failed" | "ray_actor_failed" => "the Ray backend failed",
                _ => "the simulator cannot build an environment",
            };
            let m = m.lines().rev().take(6).collect::<Vec<_>>().into_iter().rev().collect::<Vec<_>>().join("\n  ");
            let hint = match code.as_str() {
                "ray_unreachable" => {
                    "start a cluster with `ray start --head --port 6379` (then --ray-address 127.0.0.1:6379), \
                     or leave --ray-address out to run on a local cluster started for the run"
                        .to_owned()
                }
                "ray_auth" => "put the cluster's token (`ray get-auth-token` on the head) in ~/.ray/auth_token or \
                     RAY_AUTH_TOKEN for gtpfa"
                    .to_owned(),
                "ray_version" => {
                    "run the cluster with the worker's pinned Ray (desktop/sapien/requirements.lock)".to_owned()
                }
                "ray_no_resources" => "add nodes or CPUs, or ask for fewer --workers".to_owned(),
                "missing_package" if m.contains("on node ") || m.contains("a node of the cluster") => {
                    "install the worker's pinned packages (desktop/sapien/requirements.lock: ManiSkill3, SAPIEN, \
                     mplib, Ray) into the Python that runs `ray start` on that node"
                        .to_owned()
                }
                _ => worker::install_hint(),
            };
            BadInput(format!("{what}: {m}\n{hint}")).into()
        }
        StartError::Other(m) => anyhow::anyhow!("rollout worker failed to start: {m}"),
    }
}

/// One worker thread: keeps a process alive and feeds it jobs.
fn worker_loop(
    id: usize,
    plan: &Plan,
    queue: &Mutex<VecDeque<Job>>,
    tx: &mpsc::Sender<ToMain>,
    started: &std::sync::atomic::AtomicUsize,
) {
    let mut proc: Option<Worker> = None;
    let mut start_failures = 0;
    while let Some(job) = queue.lock().ok().and_then(|mut q| q.pop_front()) {
        if plan.cancel.is_cancelled() {
            break;
        }
        if proc.is_none() {
            match Worker::start(&plan.spec, plan.startup) {
                Ok(w) => {
                    start_failures = 0;
                    started.fetch_add(1, Ordering::SeqCst);
                    let _ = tx.send(ToMain::Started(w.node().map(str::to_owned)));
                    proc = Some(w);
                }
                Err(StartError::Fatal(code, m)) if code == "ray_no_resources" && started.load(Ordering::SeqCst) > 0 => {
                    // The cluster is full: the actors already placed go on with the work.
                    let _ = tx.send(ToMain::Notice(format!(
                        "worker {id}: no room on the Ray cluster for another actor ({}); going on with fewer",
                        m.lines().next().unwrap_or_default()
                    )));
                    if let Ok(mut q) = queue.lock() {
                        q.push_front(job);
                    }
                    break;
                }
                Err(e) => {
                    let fatal = !matches!(e, StartError::Other(_));
                    start_failures += 1;
                    if fatal || start_failures >= 2 {
                        let _ = tx.send(ToMain::Fatal(start_error(e)));
                        // Put the job back so that nothing is claimed as done.
                        break;
                    }
                    let _ = tx.send(ToMain::Notice(format!("worker {id}: {}", start_error(e))));
                    if let Ok(mut q) = queue.lock() {
                        q.push_front(job);
                    }
                    continue;
                }
            }
        }
        let Some(w) = proc.as_mut() else { break };
        match run_job(w, plan, &job, tx) {
            Ok(()) => {}
            Err((reason, remaining)) => {
                if let Some(mut w) = proc.take() {
                    w.kill();
                }
                if plan.cancel.is_cancelled() {
                    break;
                }
                if remaining.is_empty() {
                    continue;
                }
                if job.attempt == 0 {
                    let _ = tx.send(ToMain::Notice(format!(
                        "worker {id}: {reason}; restarting it and retrying grasp {} ({} trials left)",
                        job.grasp_index,
                        remaining.len()
                    )));
                    if let Ok(mut q) = queue.lock() {
                        q.push_front(Job { trials: remaining, attempt: 1, ..job });
                    }
                } else {
                    // The trial in flight (trials run in order) failed twice: record it, and give
                    // the condition's later trials a fresh start.
                    let (failed, rest) = remaining.split_at(1);
                    let t = failed[0];
                    let _ = tx.send(ToMain::Notice(format!(
                        "worker {id}: {reason} again on grasp {} trial {}; recording it as failed",
                        job.grasp_index, t.trial
                    )));
                    let msg = format!("{reason} (twice: first attempt and retry)");
                    let rec = EpisodeRecord {
                        grasp: Some(job.grasp),
                        ..EpisodeRecord::failed(&plan.task, &plan.env_id, job.grasp_index, t.trial, t.seed, msg)
                    };
                    let _ = tx.send(ToMain::Record(Box::new(rec)));
                    if !rest.is_empty()
                        && let Ok(mut q) = queue.lock()
                    {
                        q.push_front(Job { trials: rest.to_vec(), attempt: 0, ..job });
                    }
                }
            }
        }
    }
    if let Some(w) = proc {
        w.shutdown();
    }
}

/// Runs one job on a live worker. On a crash or hang returns the reason and the trials that
/// produced no record.
fn run_job(w: &mut Worker, plan: &Plan, job: &Job, tx: &mpsc::Sender<ToMain>) -> Result<(), (String, Vec<TrialSpec>)> {
    let mut left: BTreeMap<u32, TrialSpec> = job.trials.iter().map(|t| (t.trial, *t)).collect();
    let req = RunRequest::new(&plan.task, job.grasp_index, &job.grasp, &job.trials, &plan.config);
    if let Err(e) = w.send(&req) {
        return Err((format!("cannot send to worker: {e}"), left.into_values().collect()));
    }
    // Waits in short slices so that a cancel is seen within a fraction of a second; the worker
    // counts as hung after `plan.timeout` of silence.
    let slice = Duration::from_millis(200).min(plan.timeout);
    let mut silent = Duration::ZERO;
    loop {
        if plan.cancel.is_cancelled() {
            return Err(("cancelled".into(), left.into_values().collect()));
        }
        let event = match w.next(slice) {
            Err(RecvTimeoutError::Timeout) if silent + slice < plan.timeout => {
                silent += slice;
                continue;
            }
            other => other,
        };
        silent = Duration::ZERO;
        match event {
            Ok(Event::Msg(Message::Episode { record })) => {
                let key_ok = record.grasp_index == job.grasp_index && left.remove(&record.trial).is_some();
                if key_ok {
                    let _ = tx.send(ToMain::Record(record));
                } else {
                    let _ = tx.send(ToMain::Notice(format!(
                        "worker sent an unexpected record (grasp {}, trial {}); ignored",
                        record.grasp_index, record.trial
                    )));
                }
            }
            Ok(Event::Msg(Message::Trajectory { trajectory })) => {
                // Sent just before its record: written first, so a record never lacks it.
                if trajectory.grasp_index == job.grasp_index && left.contains_key(&trajectory.trial) {
                    let _ = tx.send(ToMain::Trajectory(trajectory));
                } else {
                    let _ = tx.send(ToMain::Notice(format!(
                        "worker sent an unexpected trajectory (grasp {}, trial {}); ignored",
                        trajectory.grasp_index, trajectory.trial
                    )));
                }
            }
            Ok(Event::Msg(Message::Notice { message })) => {
                let _ = tx.send(ToMain::Notice(format!("worker: {message}")));
            }
            Ok(Event::Msg(Message::Heartbeat {})) => {
                let _ = tx.send(ToMain::Beat);
            }
            Ok(Event::Msg(Message::Done { grasp_index })) => {
                if grasp_index == job.grasp_index && left.is_empty() {
                    return Ok(());
                }
                return Err(("worker finished without all records".into(), left.into_values().collect()));
            }
            Ok(Event::Msg(Message::Error { message, .. })) => {
                // The request itself is bad (e.g. an unknown config field): not worth a retry.
                let _ = tx.send(ToMain::Fatal(BadInput(format!("the worker rejected the request: {message}")).into()));
                return Ok(());
            }
            Ok(Event::Garbage(line)) => {
                let _ = tx.send(ToMain::Notice(format!("worker wrote a non-protocol line: {line}")));
            }
            Ok(Event::Msg(Message::Ready { .. } | Message::Fatal { .. } | Message::ObbGrasp { .. })) => {}
            Ok(Event::Eof) => {
                std::thread::sleep(Duration::from_millis(200));
                let status = w.exit_status().unwrap_or_else(|| "unknown status".into());
                let tail = w.stderr_tail(3).replace('\n', " | ");
                return Err((format!("worker crashed ({status}; stderr: {tail})"), left.into_values().collect()));
            }
            Err(RecvTimeoutError::Timeout) => {
                return Err((
                    format!("worker hung (no message for {} s)", plan.timeout.as_secs()),
                    left.into_values().collect(),
                ));
            }
            Err(RecvTimeoutError::Disconnected) => {
                return Err(("worker output closed".into(), left.into_values().collect()));
            }
        }
    }
}

/// Counts of a finished run, for the summary line.
#[derive(Debug, Default, Clone, Copy)]
pub struct Tally {
    /// Records written in this run.
    pub written: usize,
    /// Of those, status `error`.
    pub errors: usize,
}

impl Tally {
    /// Adds a record.
    pub fn add(&mut self, rec: &EpisodeRecord) {
        self.written += 1;
        if rec.status == EpisodeStatus::Error {
            self.errors += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn job(row: usize, trials: std::ops::Range<u32>) -> Job {
        let grasp = GraspCondition {
            object_from_grasp: gtpfa::episode::PoseRecord { p: [0.0; 3], q: [1.0, 0.0, 0.0, 0.0] },
            width: 0.05,
            depth: 0.02,
        };
        Job {
            grasp_index: row,
            grasp,
            trials: trials.map(|t| TrialSpec { trial: t, seed: 100 + u64::from(t) }).collect(),
            attempt: 0,
        }
    }

    fn shape(jobs: &[Job]) -> Vec<(usize, Vec<u32>)> {
        jobs.iter().map(|j| (j.grasp_index, j.trials.iter().map(|t| t.trial).collect())).collect()
    }

    #[test]
    fn one_condition_is_spread_over_the_workers_and_nothing_is_lost() {
        // One condition of 5 trials, 2 workers: two runs, the trials in order, each once.
        assert_eq!(shape(&spread(vec![job(7, 0..5)], 2)), [(7, vec![0, 1]), (7, vec![2, 3, 4])]);
        // 4 workers, 2 conditions of 3 and 1 trials: the larger one is split until there are 4
        // jobs or nothing left to split.
        let s = spread(vec![job(1, 0..3), job(2, 0..1)], 4);
        assert_eq!(shape(&s), [(1, vec![0]), (1, vec![1]), (1, vec![2]), (2, vec![0])]);
        assert_eq!(s.iter().flat_map(|j| j.trials.iter().map(|t| t.seed)).collect::<Vec<_>>(), [100, 101, 102, 100]);
        // As many jobs as workers already: unchanged; single trials are not split.
        assert_eq!(shape(&spread(vec![job(1, 0..9), job(2, 0..9)], 2)), [(1, (0..9).collect()), (2, (0..9).collect())]);
        assert_eq!(shape(&spread(vec![job(3, 0..1)], 8)), [(3, vec![0])]);
        assert!(spread(Vec::new(), 2).is_empty());
    }
}
