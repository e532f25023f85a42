//! A seeded synthetic rollout run with known failure structure, for tests, demos and benchmarks
//! of the attribution stack when no simulator is at hand.
//!
//! ```
//! use gtpfa::attribution::synthetic::pull_tool_run;
//! let recs = pull_tool_run(10, 4, 0);
//! assert_eq!(recs.len(), 40);
//! assert_eq!(recs, pull_tool_run(10, 4, 0)); // same seed, same run
//! ```

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::episode::{ContactFeature, EpisodeRecord, EpisodeStatus, GraspCondition, PoseRecord, PostGraspFeatures};

/// A synthetic PullCubeTool-like run: each grasp condition sits at a position `u ∈ [−1, 1]`
/// along the tool. The hook end (`u < −0.5`) blocks the functional part in most trials, the
/// next stretch holds badly (drops and slips, rarely succeeds), the middle usually succeeds
/// but the planner sometimes fails, the far end nearly always succeeds. Features overlap
/// between regions (noise, missing flags), so separating them takes learning. The functional
/// part is `hook`; records are in (grasp, trial) order.
pub fn pull_tool_run(n_conditions: usize, k: u32, seed: u64) -> Vec<EpisodeRecord> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::new();
    for g in 0..n_conditions {
        let u: f32 = rng.random::<f32>() * 2.0 - 1.0;
        let region = if u < -0.5 {
            0
        } else if u < 0.0 {
            1
        } else if u < 0.5 {
            2
        } else {
            3
        };
        let p_success = [0.1, 0.1, 0.85, 0.97][region];
        let grasp = GraspCondition {
            object_from_grasp: PoseRecord {
                p: [0.1 + 0.1 * u, 0.01 * rng.random::<f32>(), 0.0],
                q: [1.0, 0.0, 0.0, 0.0],
            },
            width: 0.06,
            depth: 0.02,
        };
        for t in 0..k {
            let mut r = EpisodeRecord::failed("pull-cube-tool", "PullCubeTool-v1", g, t, u64::from(t), "x");
            r.status = EpisodeStatus::Ok;
            r.error = None;
            r.grasp = Some(grasp);
            let noise = |rng: &mut ChaCha8Rng, s: f32| (rng.random::<f32>() - 0.5) * 2.0 * s;
            r.x_g = Some(PostGraspFeatures {
                tcp_from_object: PoseRecord {
                    p: [-0.1 * u + noise(&mut rng, 0.01), noise(&mut rng, 0.005), 0.0],
                    q: [1.0, 0.0, 0.0, 0.0],
                },
                finger_opening: 0.05 + if region == 1 { -0.01 } else { 0.0 } + noise(&mut rng, 0.008),
                contacts: vec![ContactFeature {
                    link: "panda_leftfinger".into(),
                    point_object: [0.1 + 0.1 * u, 0.0, 0.0],
                    normal_object: [0.0, 1.0, 0.0],
                    force: 5.0 + noise(&mut rng, 2.0),
                    part: Some(if u < -0.5 && rng.random::<f32>() < 0.5 { "hook" } else { "handle" }.into()),
                }],
            });
            r.xi.grasped = true;
            r.xi.steps = 100;
            r.xi.holding_steps = 90;
            r.success_at_end = rng.random::<f32>() < p_success;
            r.success_once = r.success_at_end;
            if !r.success_at_end {
                match region {
                    0 => r.xi.functional_blocked = rng.random::<f32>() < 0.6,
                    1 => {
                        r.xi.dropped = rng.random::<f32>() < 0.7;
                        r.xi.slipped = rng.random::<f32>() < 0.5;
                        r.xi.holding_steps = 20 + (rng.random::<f32>() * 40.0) as u32;
                        r.xi.max_slip_m = 0.02 + noise(&mut rng, 0.015);
                        r.success_once = rng.random::<f32>() < 0.3;
                    }
                    _ => {
                        r.xi.planner_failed = rng.random::<f32>() < 0.5;
                        r.xi.max_slip_m = 0.005 + noise(&mut rng, 0.004);
                    }
                }
                r.xi.goal_error = 0.05 + noise(&mut rng, 0.03);
            }
            r.xi.holding_s = r.xi.holding_steps as f32 * 0.05;
            out.push(r);
        }
    }
    out
}
