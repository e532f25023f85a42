//! Shared helpers of the rollout tests: real SAPIEN episodes through `gtpfa rollout`.
//!
//! They need the simulator installed (`desktop/sapien/install.sh`, which `scripts/test.sh` runs
//! first); without it they fail with the install instructions rather than pass vacuously.
#![allow(dead_code, clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use gtpfa::episode::{EpisodeRecord, GraspStats, grasp_stats, parse_records};
use gtpfa::grasp::Grasp;
use gtpfa::math::{Mat3, Pose, Quat, Vec3};

/// A grasp in the object frame from its approach and closing directions (object frame).
pub fn grasp(centre: [f32; 3], approach: [f32; 3], closing: [f32; 3], width: f32) -> Grasp {
    let z = Vec3::from(approach).normalize();
    let y = Vec3::from(closing).normalize();
    let x = y.cross(z);
    let q = Quat::from_mat3(&Mat3::from_cols(x, y, z)).normalize();
    Grasp::new(Pose::from_parts(Vec3::from(centre), q), width)
}

/// A top-down grasp for an object whose frame is the world's orientation (z up), closing along
/// object `closing`.
pub fn top_down(centre: [f32; 3], closing: [f32; 3], width: f32) -> Grasp {
    grasp(centre, [0.0, 0.0, -1.0], closing, width)
}

/// Writes candidates as a GraspNet .npy.
pub fn write_candidates(dir: &Path, name: &str, grasps: &[Grasp]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, gtpfa::io::npy::write_graspnet_npy(grasps)).unwrap();
    p
}

/// The `gtpfa` binary.
pub fn gtpfa() -> Command {
    Command::new(env!("CARGO_BIN_EXE_gtpfa"))
}

/// Fails with the install instructions when the simulator's Python is not there.
pub fn require_simulator() {
    let venv = Path::new(env!("CARGO_MANIFEST_DIR")).join("../.venv-sapien/bin/python");
    if std::env::var_os("GTPFA_PYTHON").is_none() && !venv.exists() {
        panic!(
            "the SAPIEN rollout tests need the simulator: run desktop/sapien/install.sh (scripts/test.sh does) \
             or set GTPFA_PYTHON"
        );
    }
}

/// Runs `gtpfa rollout` and returns its output; panics with stderr when it fails.
pub fn rollout(task: &str, candidates: &Path, out: &Path, k: u32, workers: u32, extra: &[&str]) -> Output {
    require_simulator();
    let mut cmd = gtpfa();
    cmd.args(["rollout", "--task", task, "--candidates"])
        .arg(candidates)
        .args(["-k", &k.to_string(), "--workers", &workers.to_string(), "--out"])
        .arg(out)
        .args(extra);
    let o = cmd.output().unwrap();
    assert!(
        o.status.success(),
        "gtpfa rollout --task {task} failed ({}):\n{}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// The records in a file.
pub fn records(path: &Path) -> Vec<EpisodeRecord> {
    parse_records(&std::fs::read_to_string(path).unwrap()).unwrap().records
}

/// The trajectories in a sidecar (`--trajectories`); panics when it is missing or broken.
pub fn trajectories(path: &Path) -> Vec<gtpfa::trajectory::Trajectory> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let file = gtpfa::trajectory::parse_trajectories(&text).unwrap();
    assert!(file.truncated_tail.is_none(), "{}: torn last line {:?}", path.display(), file.truncated_tail);
    file.trajectories
}

/// Grasp statistics of a file, by condition.
pub fn stats(path: &Path) -> Vec<GraspStats> {
    grasp_stats(&records(path))
}

/// One line per record, for assertion messages.
pub fn describe(recs: &[EpisodeRecord]) -> String {
    recs.iter()
        .map(|r| {
            format!(
                "  grasp {} trial {}: {:?} once={} end={} grasped={} drop={} slip={} ({:.3} m, {:.2} rad) blocked={} planner_failed={} abort={:?} phase={} err={:.3}",
                r.grasp_index,
                r.trial,
                r.status,
                r.success_once,
                r.success_at_end,
                r.xi.grasped,
                r.xi.dropped,
                r.xi.slipped,
                r.xi.max_slip_m,
                r.xi.max_slip_rad,
                r.xi.functional_blocked,
                r.xi.planner_failed,
                r.xi.abort,
                r.xi.last_phase,
                r.xi.goal_error
            )
        })
        .collect::<Vec<_>>()
        .join("\n")
}
