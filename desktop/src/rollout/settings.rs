//! How episodes are simulated: the worker settings and their defaults, and the command-line
//! options that set them ([`SimArgs`], shared by `gtpfa rollout` and `gtpfa loop`).
//!
//! The defaults live in one place, `desktop/sapien/gtpfa_sapien/defaults.json`, compiled in
//! here ([`DEFAULTS`]). The driver sends every setting with each request
//! ([`SimArgs::worker_config`]); the worker keeps no defaults of its own (its `Config` needs
//! every field). Python code that runs episodes without the driver (tests, hard-P starts, the
//! perturbation ablation) reads the same file (`gtpfa_sapien.episode.driver_defaults`).

use std::path::{Path, PathBuf};
use std::sync::LazyLock;
use std::time::Duration;

use anyhow::Result;
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

use super::worker;
use crate::inputs::bad;

/// Everything a worker needs to run an episode besides the grasp and the seed: what
/// `gtpfa_sapien.episode.Config` holds, field for field.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorkerConfig {
    /// Std of the target object's initial position shift in the table plane, metres.
    pub object_xy_sigma: f64,
    /// Std of the target object's initial yaw change, radians.
    pub object_yaw_sigma: f64,
    /// Std of the grasp centre perturbation (grasp frame), metres.
    pub grasp_pos_sigma: f64,
    /// Std of the grasp rotation perturbation (grasp frame), radians.
    pub grasp_rot_sigma: f64,
    /// Std of the noise on each arm joint target per step, radians.
    pub action_noise: f64,
    /// In-hand drift that counts as a slip, metres.
    pub slip_translation: f64,
    /// In-hand rotation that counts as a slip, radians.
    pub slip_rotation: f64,
    /// Consecutive not-held steps (between closing and release) that count as a drop.
    pub drop_steps: u32,
    /// Steps holding still at the end (success needs a static robot and object).
    pub settle_steps: u32,
    /// Hard cap on control steps per episode.
    pub max_steps: u32,
    /// Fall back to RRTConnect when a screw motion fails.
    pub use_rrt: bool,
    /// A longer planned path counts as no plan, steps.
    pub max_path_steps: u32,
    /// Seconds between heartbeats while an episode runs.
    pub heartbeat_s: f64,
    /// Fault injection for the driver's recovery tests: at step 5 of this trial the worker
    /// exits hard or stops responding (`fault_kind`); -1 = off.
    pub fault_trial: i64,
    /// `crash` or `hang`.
    pub fault_kind: String,
    /// Samples per second of each episode's trajectory (object pose, TCP pose, finger
    /// opening), sent before the episode's record; 0 = none (`--trajectories` sets
    /// [`TRAJECTORY_HZ`]).
    pub trajectory_hz: f64,
    /// A learned post-grasp policy (`gtpfa.bc-policy` JSON; its safetensors beside it) that
    /// the worker runs after the grasp instead of the task's scripted planner; empty = the
    /// planner (`gtpfa learn` sets it).
    pub policy: String,
    /// A folder the worker writes each scripted episode's post-grasp demonstration into
    /// (`g<row>-t<trial>.npz`: inputs, actions, outcome); empty = none (`gtpfa learn` sets it).
    pub demo_out: String,
    /// Closed-loop correction of the scripted planners: at most this many corrective re-plans
    /// per episode when the held object missed a waypoint before a contact; 0 = plan once
    /// after the grasp and never look again.
    pub max_corrections: u32,
    /// A waypoint missed by more than this is corrected, metres.
    pub correction_tol_m: f64,
    /// The same for the object's orientation (where it matters to the task), radians.
    pub correction_tol_rad: f64,
    /// Run the task's ManiSkill motion-planning solution through its own code instead of the
    /// grasp and gtpfa's planner (the reference of `gtpfa loop`'s evaluation; same seeds,
    /// same perturbations of the start and of the arm commands).
    pub maniskill_solution: bool,
}

/// The trajectory rate `--trajectories` asks for, Hz.
pub const TRAJECTORY_HZ: f64 = 10.0;

/// The defaults file, as compiled in.
pub const DEFAULTS_JSON: &str = include_str!("../../sapien/gtpfa_sapien/defaults.json");

/// The default worker settings (`desktop/sapien/gtpfa_sapien/defaults.json`; a unit test checks
/// that it parses, so this never panics in a tested build).
pub static DEFAULTS: LazyLock<WorkerConfig> = LazyLock::new(|| {
    serde_json::from_str(DEFAULTS_JSON).expect("desktop/sapien/gtpfa_sapien/defaults.json is a WorkerConfig")
});

/// The five perturbations, which have options of their own.
const PERTURBATIONS: [&str; 5] =
    ["object_xy_sigma", "object_yaw_sigma", "grasp_pos_sigma", "grasp_rot_sigma", "action_noise"];

/// [`DEFAULTS`] as a JSON map (keys sorted).
fn defaults_map() -> Map<String, Value> {
    match serde_json::to_value(&*DEFAULTS) {
        Ok(Value::Object(m)) => m,
        _ => Map::new(),
    }
}

/// Help of `--set`: every key with its default.
fn set_help() -> &'static str {
    static HELP: LazyLock<String> = LazyLock::new(|| {
        let keys: Vec<String> = defaults_map()
            .iter()
            .filter(|(k, _)| !PERTURBATIONS.contains(&k.as_str()) && !INTERNAL.contains(&k.as_str()))
            .map(|(k, v)| format!("{k} ({v})"))
            .collect();
        format!(
            "Other worker settings, KEY=VALUE (default in brackets): {}. The perturbation options' keys \
             (object_xy_sigma, ...) work too and win over the options",
            keys.join(", ")
        )
    });
    HELP.as_str()
}

/// How episodes are simulated: workers, perturbations, worker settings (shared by `gtpfa
/// rollout` and `gtpfa loop`).
#[derive(Debug, Clone, clap::Args)]
pub struct SimArgs {
    /// Worker processes (default: one per core).
    #[arg(long, short = 'w')]
    pub workers: Option<usize>,
    /// Std of the target object's initial position shift, metres.
    #[arg(long, default_value_t = DEFAULTS.object_xy_sigma)]
    pub object_xy_sigma: f64,
    /// Std of the target object's initial yaw change, radians.
    #[arg(long, default_value_t = DEFAULTS.object_yaw_sigma)]
    pub object_yaw_sigma: f64,
    /// Std of the grasp centre perturbation (grasp frame), metres.
    #[arg(long, default_value_t = DEFAULTS.grasp_pos_sigma)]
    pub grasp_pos_sigma: f64,
    /// Std of the grasp rotation perturbation, radians.
    #[arg(long, default_value_t = DEFAULTS.grasp_rot_sigma)]
    pub grasp_rot_sigma: f64,
    /// Std of the noise on each arm joint target per step, radians.
    #[arg(long, default_value_t = DEFAULTS.action_noise)]
    pub action_noise: f64,
    /// No perturbations at all (trials then differ only by ManiSkill's own reset randomisation).
    #[arg(long)]
    pub no_perturb: bool,
    #[arg(long = "set", value_name = "KEY=VALUE", help = set_help())]
    pub set: Vec<String>,
    /// A worker that sends nothing (not even a heartbeat) for this many seconds is restarted.
    #[arg(long, default_value_t = 120)]
    pub timeout_s: u64,
    /// Python interpreter with gtpfa_sapien's dependencies (default: $GTPFA_PYTHON, else
    /// .venv-sapien/bin/python, else python3).
    #[arg(long)]
    pub python: Option<PathBuf>,
    /// Record each episode's trajectory at ~10 Hz (target object pose, TCP pose, finger
    /// opening) into a sidecar of the records file: runs/pick.jsonl -> runs/pick.traj.jsonl.
    #[arg(long)]
    pub trajectories: bool,
    /// Publish the simulation live to a viser server (a web viewer) that a worker starts on
    /// HOST:PORT: robot links, objects, the grasp and TCP frames, episode events as labels.
    /// With several workers, one publishes at a time (the first started; when it exits, the
    /// next one started). A port in use is a warning, not an error: the run goes on unseen.
    #[arg(long, value_name = "HOST:PORT")]
    pub viser: Option<String>,
    /// Where the workers run: `process` (worker processes on this machine) or `ray` (each
    /// worker's episodes run in a Ray actor of one CPU, placed by Ray on any node of the
    /// cluster; the records are the same).
    #[arg(long, value_enum, default_value_t = Backend::Process)]
    pub backend: Backend,
    /// With --backend ray: the cluster, `auto` (the one `ray start` started on this machine) or
    /// HOST:PORT of its head. Without it, a local one-node cluster is started for the run and
    /// stopped after it. Default --workers with an address: the cluster's CPUs.
    #[arg(long, value_name = "auto|HOST:PORT")]
    pub ray_address: Option<String>,
    /// ManiSkill's physics: `physx_cpu`, or `physx_cuda` (GPU simulation, needs an NVIDIA GPU;
    /// refused without one).
    #[arg(long, value_name = "physx_cpu|physx_cuda", default_value = "physx_cpu")]
    pub sim_backend: String,
    /// Parallel environments of one worker with --sim-backend physx_cuda.
    #[arg(long, value_name = "N")]
    pub num_envs: Option<u32>,
    /// Run ManiSkill's own solution instead of the grasps (set by `gtpfa loop` for its
    /// reference; not an option: it would ignore the candidates).
    #[arg(skip)]
    pub maniskill_solution: bool,
}

/// Worker settings that are not the user's to `--set` (the driver sets them).
const INTERNAL: [&str; 1] = ["maniskill_solution"];

/// Where rollout workers run ([`SimArgs::backend`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Backend {
    /// Worker processes on this machine.
    Process,
    /// Ray actors on a cluster.
    Ray,
}

impl SimArgs {
    /// How to start a worker process (`--python`, the `gtpfa_sapien` package).
    ///
    /// With `--viser`, the spec carries the address and the claim that lets one worker at a
    /// time publish; clones of the spec share the claim.
    pub fn worker_spec(&self) -> worker::WorkerSpec {
        let python = worker::find_python(self.python.as_deref());
        let ray = (self.backend == Backend::Ray).then(|| {
            let cpus = self.workers.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, usize::from));
            super::ray::Cluster::shared(self.ray_address.as_deref(), &python, cpus)
        });
        worker::WorkerSpec {
            python,
            package_dir: worker::package_dir(),
            viser: self.viser.as_deref().map(worker::ViserSpec::new),
            ray,
        }
    }

    /// Checks the backend options: `--ray-address` only with `--backend ray` and well formed;
    /// `--sim-backend` known, GPU simulation only where there is a GPU.
    pub fn check_backends(&self) -> Result<()> {
        if let Some(addr) = &self.ray_address {
            if self.backend != Backend::Ray {
                return bad(format!("--ray-address {addr}: needs --backend ray"));
            }
            if let Err(m) = super::ray::check_address(addr) {
                return bad(m);
            }
        }
        match self.sim_backend.as_str() {
            "physx_cpu" => {
                if let Some(n) = self.num_envs {
                    return bad(format!(
                        "--num-envs {n}: batched environments need --sim-backend physx_cuda (GPU simulation)"
                    ));
                }
                Ok(())
            }
            "physx_cuda" | "gpu" | "cuda" => {
                if self.num_envs == Some(0) {
                    return bad("--num-envs: need at least 1");
                }
                match gpu_device() {
                    None => bad(format!(
                        "--sim-backend {}: this machine has no NVIDIA GPU (no /dev/nvidia0 and no `nvidia-smi`); \
                         ManiSkill's GPU simulation needs one. Use --sim-backend physx_cpu (the default) here",
                        self.sim_backend
                    )),
                    Some(dev) => bad(format!(
                        "--sim-backend {}: {dev} is there, but the worker's batched GPU environments are not \
                         built yet; use --sim-backend physx_cpu (the default), with --backend ray to spread \
                         workers over machines",
                        self.sim_backend
                    )),
                }
            }
            other => bad(format!("--sim-backend `{other}`: expected physx_cpu or physx_cuda")),
        }
    }

    /// Silence after which a running worker counts as hung (`--timeout-s`, at least 1 s).
    pub fn timeout(&self) -> Duration {
        Duration::from_secs(self.timeout_s.max(1))
    }

    /// How long a worker may take to start (importing SAPIEN, building an env): at least 300 s.
    pub fn startup(&self) -> Duration {
        Duration::from_secs(300.max(self.timeout_s))
    }

    /// The five perturbation standard deviations by their worker key (before `--no-perturb`).
    pub fn perturbations(&self) -> [(&'static str, f64); 5] {
        [
            ("object_xy_sigma", self.object_xy_sigma),
            ("object_yaw_sigma", self.object_yaw_sigma),
            ("grasp_pos_sigma", self.grasp_pos_sigma),
            ("grasp_rot_sigma", self.grasp_rot_sigma),
            ("action_noise", self.action_noise),
        ]
    }

    /// What the options chose: the perturbation standard deviations (zero with --no-perturb)
    /// and the `--set` pairs, checked (known keys, values of the setting's type). This is what
    /// `gtpfa loop` records in `loop.json` and compares on a rerun; it has the same keys as
    /// before the worker needed every setting, so folders made then still resume.
    pub fn config(&self) -> Result<Map<String, Value>> {
        let a = self;
        if a.workers == Some(0) {
            return bad("--workers: need at least one");
        }
        if a.timeout_s == 0 {
            return bad("--timeout-s: must be at least 1 second, got 0");
        }
        if let Some(addr) = &a.viser {
            viser_address(addr)?;
        }
        a.check_backends()?;
        let mut m = Map::new();
        let s = if a.no_perturb { 0.0 } else { 1.0 };
        for (k, v) in a.perturbations() {
            if !(v.is_finite() && v >= 0.0) {
                return bad(format!("--{}: must be a finite number >= 0, got {v}", k.replace('_', "-")));
            }
            m.insert(k.into(), serde_json::json!(v * s));
        }
        let defaults = defaults_map();
        for kv in &a.set {
            let Some((k, v)) = kv.split_once('=') else {
                return bad(format!("--set `{kv}`: expected KEY=VALUE"));
            };
            let (k, v) = (k.trim(), v.trim());
            if INTERNAL.contains(&k) {
                return bad(format!(
                    "--set `{kv}`: `{k}` is set by `gtpfa loop` for its ManiSkill-solution reference, not by hand (it would ignore the candidates)"
                ));
            }
            let Some(default) = defaults.get(k) else {
                let known: Vec<&str> = defaults.keys().map(String::as_str).filter(|k| !INTERNAL.contains(k)).collect();
                return bad(format!("--set `{kv}`: unknown worker setting `{k}`; known: {}", known.join(", ")));
            };
            let value = serde_json::from_str(v).unwrap_or_else(|_| Value::String(v.into()));
            let mut one = defaults.clone();
            one.insert(k.into(), value.clone());
            if serde_json::from_value::<WorkerConfig>(Value::Object(one)).is_err() {
                return bad(format!("--set `{kv}`: {k} must be {}", expected(default)));
            }
            m.insert(k.into(), value);
        }
        Ok(m)
    }

    /// What the worker is sent: every setting, [`DEFAULTS`] where the options chose nothing.
    ///
    /// `--trajectories` sets `trajectory_hz` to [`TRAJECTORY_HZ`] unless `--set trajectory_hz=..`
    /// chose a rate; it is not part of [`Self::config`] (what `gtpfa loop` compares), since it
    /// changes no outcome.
    pub fn worker_config(&self) -> Result<Map<String, Value>> {
        let mut m = defaults_map();
        let chosen = self.config()?;
        if self.trajectories && !chosen.contains_key("trajectory_hz") {
            m.insert("trajectory_hz".into(), serde_json::json!(TRAJECTORY_HZ));
        }
        m.extend(chosen);
        if self.maniskill_solution {
            m.insert("maniskill_solution".into(), Value::Bool(true));
        }
        Ok(m)
    }
}

/// The NVIDIA GPU of this machine, in words, if it has one: `/dev/nvidia0`, or a GPU that
/// `nvidia-smi -L` lists.
pub fn gpu_device() -> Option<String> {
    if Path::new("/dev/nvidia0").exists() {
        return Some("/dev/nvidia0".to_owned());
    }
    let out = std::process::Command::new("nvidia-smi").arg("-L").output().ok()?;
    let list = String::from_utf8_lossy(&out.stdout);
    let first = list.lines().find(|l| l.starts_with("GPU "))?;
    out.status.success().then(|| first.trim().to_owned())
}

/// Checks a `--viser` address: `HOST:PORT` with a port in 1..=65535 (`[::1]:8081` for IPv6).
/// Returns the host (without brackets) and the port.
pub fn viser_address(addr: &str) -> Result<(String, u16)> {
    let Some((host, port)) = addr.trim().rsplit_once(':') else {
        return bad(format!("--viser `{addr}`: expected HOST:PORT, e.g. 127.0.0.1:8081"));
    };
    let host = host.trim_start_matches('[').trim_end_matches(']');
    match port.parse::<u16>() {
        Ok(p) if p > 0 && !host.is_empty() => Ok((host.to_owned(), p)),
        _ => bad(format!("--viser `{addr}`: expected HOST:PORT with a port in 1..=65535, e.g. 127.0.0.1:8081")),
    }
}

/// What a value of a setting whose default is `default` must be, in words.
fn expected(default: &Value) -> &'static str {
    match default {
        Value::Bool(_) => "true or false",
        Value::Number(n) if n.is_u64() => "a whole number >= 0",
        Value::Number(n) if n.is_i64() => "a whole number",
        Value::Number(_) => "a number",
        _ => "a string",
    }
}

#[cfg(test)]
mod tests {
    use clap::Parser;

    use super::*;

    #[derive(Debug, Parser)]
    struct Cli {
        #[command(flatten)]
        sim: SimArgs,
    }

    fn sim(args: &[&str]) -> SimArgs {
        Cli::try_parse_from(std::iter::once("gtpfa").chain(args.iter().copied())).expect("arguments parse").sim
    }

    fn file() -> Map<String, Value> {
        serde_json::from_str(DEFAULTS_JSON).expect("defaults.json is a JSON object")
    }

    #[test]
    fn defaults_file_is_every_worker_setting_and_the_options_default_to_it() {
        // Every field present (no Option, unknown fields denied), of the right type.
        let d = serde_json::from_str::<WorkerConfig>(DEFAULTS_JSON).expect("defaults.json is a WorkerConfig");
        assert_eq!(d, *DEFAULTS);
        // Sent unchanged when no option changes anything ...
        let sent = sim(&[]).worker_config().expect("config");
        assert_eq!(sent, file(), "the worker gets exactly the defaults file");
        // ... and the clap defaults of the perturbation options are the file's.
        let a = sim(&[]);
        let f = file();
        for (k, v) in a.perturbations() {
            assert_eq!(f[k].as_f64(), Some(v), "{k}");
        }
    }

    #[test]
    fn recorded_config_keeps_its_old_keys() {
        // A loop.json written before the worker needed every setting holds these keys for the
        // default options (with the defaults of then: a folder made with another action noise
        // is another run); a rerun must compare equal to it.
        let old = serde_json::json!({
            "object_xy_sigma": 0.005, "object_yaw_sigma": 0.05, "grasp_pos_sigma": 0.002,
            "grasp_rot_sigma": 0.02, "action_noise": 0.001
        });
        assert_eq!(Value::Object(sim(&[]).config().expect("config")), old);
        // What loop.json records: the five perturbations and the --set pairs, as before.
        let m = sim(&["--no-perturb", "--set", "drop_steps=5", "--set", "fault_kind=hang"]).config().expect("config");
        let keys: Vec<&str> = m.keys().map(String::as_str).collect();
        let mut want = PERTURBATIONS.to_vec();
        want.extend(["drop_steps", "fault_kind"]);
        want.sort_unstable();
        let mut keys = keys;
        keys.sort_unstable();
        assert_eq!(keys, want);
        assert!(PERTURBATIONS.iter().all(|k| m[*k] == serde_json::json!(0.0)));
        let sent = sim(&["--no-perturb", "--set", "drop_steps=5", "--set", "fault_kind=hang"])
            .worker_config()
            .expect("config");
        assert_eq!(sent["drop_steps"], serde_json::json!(5));
        assert_eq!(sent["fault_kind"], serde_json::json!("hang"));
        assert_eq!(sent["max_steps"], file()["max_steps"]);
        assert_eq!(sent.len(), file().len());
    }

    #[test]
    fn the_solution_switch_is_the_drivers_not_the_users() {
        let e = sim(&["--set", "maniskill_solution=true"]).config().unwrap_err().to_string();
        assert!(e.contains("set by `gtpfa loop`"), "{e}");
        assert!(!set_help().contains("maniskill_solution"), "{}", set_help());
        let mut a = sim(&[]);
        assert_eq!(a.worker_config().expect("config")["maniskill_solution"], Value::Bool(false));
        a.maniskill_solution = true;
        assert_eq!(a.worker_config().expect("config")["maniskill_solution"], Value::Bool(true));
        assert_eq!(a.config().expect("config"), sim(&[]).config().expect("config"), "not in loop.json's config");
    }

    #[test]
    fn trajectories_and_viser_options() {
        let plain = sim(&[]).worker_config().expect("config");
        assert_eq!(plain["trajectory_hz"], serde_json::json!(0.0), "off by default");
        let on = sim(&["--trajectories"]);
        assert_eq!(on.worker_config().expect("config")["trajectory_hz"], serde_json::json!(TRAJECTORY_HZ));
        assert_eq!(on.config().expect("config"), sim(&[]).config().expect("config"), "not in loop.json's config");
        let five = sim(&["--trajectories", "--set", "trajectory_hz=5"]).worker_config().expect("config");
        assert_eq!(five["trajectory_hz"], serde_json::json!(5), "--set wins");
        assert_eq!(viser_address("127.0.0.1:8081").expect("valid"), ("127.0.0.1".into(), 8081));
        assert_eq!(viser_address("[::1]:9").expect("valid"), ("::1".into(), 9));
        for bad in ["8081", "host:0", "host:70000", ":8081", "host:x"] {
            let e = sim(&["--viser", bad]).config().expect_err(bad).to_string();
            assert!(e.contains("--viser") && e.contains("HOST:PORT"), "{bad}: {e}");
        }
        let spec = sim(&["--viser", "127.0.0.1:8081"]).worker_spec();
        assert_eq!(spec.viser.as_ref().map(|v| v.address.as_str()), Some("127.0.0.1:8081"));
        assert!(sim(&[]).worker_spec().viser.is_none());
    }

    #[test]
    fn set_rejects_unknown_keys_and_wrong_types() {
        let e = sim(&["--set", "drop_stpes=4"]).config().expect_err("unknown key").to_string();
        assert!(e.contains("unknown worker setting `drop_stpes`; known: action_noise, correction_tol_m, correction_tol_rad, demo_out, drop_steps, "), "{e}");
        assert!(e.contains("settle_steps") && e.contains("use_rrt"), "{e}");
        for (kv, what) in [
            ("drop_steps=abc", "a whole number >= 0"),
            ("drop_steps=-1", "a whole number >= 0"),
            ("use_rrt=False", "true or false"),
            ("slip_rotation=x", "a number"),
            ("fault_trial=0.5", "a whole number"),
        ] {
            let e = sim(&["--set", kv]).config().expect_err(kv).to_string();
            assert!(e.contains(what), "{kv}: {e}");
        }
        let e = sim(&["--set", "drop_steps"]).config().expect_err("no =").to_string();
        assert!(e.contains("expected KEY=VALUE"), "{e}");
        let ok = sim(&["--set", "use_rrt=false", "--set", "slip_rotation=1", "--set", "fault_trial=2"]);
        let m = ok.worker_config().expect("valid");
        assert_eq!((m["use_rrt"].clone(), m["fault_trial"].clone()), (Value::Bool(false), serde_json::json!(2)));
    }

    /// The Python `Config` has exactly the file's fields, with matching types and no defaults of
    /// its own (read from episode.py's source with Python's `ast`; no simulator needed).
    #[test]
    fn python_config_has_the_same_fields_and_no_defaults() {
        let episode = worker::package_dir().join("gtpfa_sapien/episode.py");
        let script = "import ast, json, sys\n\
            tree = ast.parse(open(sys.argv[1]).read())\n\
            cls = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == 'Config')\n\
            print(json.dumps([[s.target.id, ast.unparse(s.annotation), s.value is not None] \
            for s in cls.body if isinstance(s, ast.AnnAssign)]))";
        let python = worker::find_python(None);
        let out = match std::process::Command::new(&python).arg("-c").arg(script).arg(&episode).output() {
            Ok(o) => o,
            Err(e) => {
                eprintln!("skipped: cannot run {} ({e})", python.display());
                return;
            }
        };
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let fields: Vec<(String, String, bool)> = serde_json::from_slice(&out.stdout).expect("field list");
        let file = file();
        let mut names: Vec<&str> = fields.iter().map(|f| f.0.as_str()).collect();
        names.sort_unstable();
        assert_eq!(names, file.keys().map(String::as_str).collect::<Vec<_>>(), "Config fields vs defaults.json");
        for (name, ty, has_default) in &fields {
            assert!(!has_default, "Config.{name} has a default of its own; defaults live in defaults.json");
            let v = &file[name];
            let ok = match ty.as_str() {
                "float" => v.is_f64(),
                "int" => v.is_i64() || v.is_u64(),
                "bool" => v.is_boolean(),
                "str" => v.is_string(),
                _ => false,
            };
            assert!(ok, "Config.{name}: {ty} but defaults.json has {v}");
        }
    }
}
