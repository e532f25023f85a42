//! Feature vectors of the attribution networks and their normalisation.
//!
//! - D's four input groups ([`DFeatures`]): the task `τ` (one-hot over a vocabulary, last slot
//!   for unknown tasks), the state/observation `o` (post-grasp state, terminal errors and the
//!   applied perturbation), the grasp `g` (pose in the object frame, width, depth) and the
//!   execution summary `ξ`.
//! - E's post-grasp feature `x_g` ([`xg_features`]): object pose in the TCP frame, finger
//!   opening, the contact region (mean contact point and normal, share on functional parts)
//!   and the grasp pose.
//! - The risk head's `z(g)` ([`risk_features`]): what is known *before* execution — the grasp,
//!   its geometry report and its prior verdict.
//!
//! Rotations enter as their first two columns (a continuous 6-number encoding). Missing parts
//! (no `x_g` because the gripper never closed, no grasp condition) are zeros plus a flag.
//!
//! ```
//! use gtpfa::attribution::features::{Normaliser, XG_DIM, xg_features};
//! use gtpfa::episode::EpisodeRecord;
//! let r = EpisodeRecord::failed("t", "T-v1", 0, 0, 0, "x");
//! assert_eq!(xg_features(&r, &[]).len(), XG_DIM);
//! let n = Normaliser::fit(&[vec![1.0, 5.0], vec![3.0, 5.0]]).unwrap();
//! assert_eq!(n.apply(&[2.0, 5.0], 0).unwrap(), vec![0.0, 0.0]);
//! ```

use serde::{Deserialize, Serialize};

use crate::check::GraspReport;
use crate::episode::{EpisodeRecord, PoseRecord};
use crate::error::{Error, Location, Result};
use crate::grasp::Grasp;
use crate::math::{Quat, Vec3};
use crate::prior::{PriorVerdict, Verdict};

/// Length of [`state_features`].
pub const STATE_DIM: usize = 21;
/// Length of [`grasp_features`].
pub const GRASP_DIM: usize = 12;
/// Length of [`xi_features`].
pub const XI_DIM: usize = 16;
/// Length of [`xg_features`].
pub const XG_DIM: usize = 30;
/// Length of [`risk_features`].
pub const RISK_DIM: usize = 32;

fn rot6(q: Quat) -> [f32; 6] {
    let x = q * Vec3::X;
    let y = q * Vec3::Y;
    [x.x, x.y, x.z, y.x, y.y, y.z]
}

fn pose9(p: &PoseRecord) -> [f32; 9] {
    let pose = p.to_pose();
    let r = rot6(pose.rotation);
    [p.p[0], p.p[1], p.p[2], r[0], r[1], r[2], r[3], r[4], r[5]]
}

#[allow(clippy::cast_precision_loss)]
fn frac(a: u32, b: u32) -> f32 {
    if b == 0 { 0.0 } else { a as f32 / b as f32 }
}

fn flag(b: bool) -> f32 {
    if b { 1.0 } else { 0.0 }
}

/// The task one-hot over `vocab` plus a last slot for tasks not in it.
pub fn task_features(task: &str, vocab: &[String]) -> Vec<f32> {
    let mut v = vec![0.0; vocab.len() + 1];
    let k = vocab.iter().position(|t| t == task).unwrap_or(vocab.len());
    v[k] = 1.0;
    v
}

/// The state/observation group `o` ([`STATE_DIM`] values).
pub fn state_features(r: &EpisodeRecord) -> Vec<f32> {
    let mut v = Vec::with_capacity(STATE_DIM);
    match &r.x_g {
        Some(x) => {
            v.push(1.0);
            v.extend(pose9(&x.tcp_from_object));
            v.push(x.finger_opening);
            #[allow(clippy::cast_precision_loss)]
            v.push(x.contacts.len() as f32);
        }
        None => v.extend([0.0; 12]),
    }
    v.push(r.xi.goal_error);
    v.push(r.xi.goal_angle_error);
    let p = &r.perturbation;
    v.extend(p.object_dxy);
    v.push(p.object_dyaw);
    v.extend(p.grasp_dp);
    v.push(p.action_noise);
    v.resize(STATE_DIM, 0.0);
    v
}

/// The grasp group `g` ([`GRASP_DIM`] values).
pub fn grasp_features(r: &EpisodeRecord) -> Vec<f32> {
    let mut v = Vec::with_capacity(GRASP_DIM);
    match &r.grasp {
        Some(g) => {
            v.push(1.0);
            v.extend(pose9(&g.object_from_grasp));
            v.push(g.width);
            v.push(g.depth);
        }
        None => v.extend([0.0; GRASP_DIM]),
    }
    v
}

/// The execution-summary group `ξ` ([`XI_DIM`] values).
pub fn xi_features(r: &EpisodeRecord) -> Vec<f32> {
    let x = &r.xi;
    let step = |s: Option<u32>| s.map_or(1.0, |s| frac(s, x.steps.max(1)));
    #[allow(clippy::cast_precision_loss)]
    let steps = x.steps as f32 / 100.0;
    vec![
        flag(x.grasped),
        flag(x.dropped),
        flag(x.slipped),
        x.max_slip_m,
        x.max_slip_rad,
        x.holding_s,
        frac(x.holding_steps, x.steps),
        frac(x.table_contact_steps, x.steps),
        frac(x.other_contact_steps, x.steps),
        flag(x.functional_blocked),
        flag(x.planner_failed),
        flag(x.abort.is_some()),
        step(x.grasp_step),
        step(x.drop_step),
        step(x.slip_step),
        steps,
    ]
}

/// D's four input groups of one episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DFeatures {
    /// Task one-hot.
    pub task: Vec<f32>,
    /// State/observation.
    pub state: Vec<f32>,
    /// Grasp.
    pub grasp: Vec<f32>,
    /// Execution summary.
    pub xi: Vec<f32>,
}

impl DFeatures {
    /// The groups of an episode, with the task one-hot over `vocab`.
    pub fn of(r: &EpisodeRecord, vocab: &[String]) -> Self {
        Self {
            task: task_features(&r.task, vocab),
            state: state_features(r),
            grasp: grasp_features(r),
            xi: xi_features(r),
        }
    }

    /// The groups in D's order (task, state, grasp, ξ).
    pub fn groups(&self) -> [&[f32]; 4] {
        [&self.task, &self.state, &self.grasp, &self.xi]
    }
}

/// E's post-grasp feature `x_g` ([`XG_DIM`] values); `functional_parts` names the object's
/// functional parts.
pub fn xg_features(r: &EpisodeRecord, functional_parts: &[String]) -> Vec<f32> {
    let mut v = Vec::with_capacity(XG_DIM);
    match &r.x_g {
        Some(x) => {
            v.push(1.0);
            v.extend(pose9(&x.tcp_from_object));
            v.push(x.finger_opening);
            let n = x.contacts.len();
            #[allow(clippy::cast_precision_loss)]
            let nf = n.max(1) as f32;
            #[allow(clippy::cast_precision_loss)]
            v.push(n as f32);
            let mut point = [0.0f32; 3];
            let mut normal = [0.0f32; 3];
            let mut on_functional = 0.0;
            let mut force = 0.0;
            for c in &x.contacts {
                for (acc, v) in point.iter_mut().zip(c.point_object) {
                    *acc += v / nf;
                }
                for (acc, v) in normal.iter_mut().zip(c.normal_object) {
                    *acc += v / nf;
                }
                if c.part.as_ref().is_some_and(|p| functional_parts.contains(p)) {
                    on_functional += 1.0 / nf;
                }
                force += c.force / nf;
            }
            v.extend(point);
            v.extend(normal);
            v.push(on_functional);
            v.push(force);
        }
        None => v.extend([0.0; 20]),
    }
    match &r.grasp {
        Some(g) => {
            v.extend(pose9(&g.object_from_grasp));
            v.push(g.width);
        }
        None => v.extend([0.0; 10]),
    }
    v.resize(XG_DIM, 0.0);
    v
}

/// The risk head's `z(g)` ([`RISK_DIM`] values): the grasp (object frame), its geometry report
/// and its prior verdict. `functional_parts` names the object's functional parts.
pub fn risk_features(g: &Grasp, report: &GraspReport, prior: &PriorVerdict, functional_parts: &[String]) -> Vec<f32> {
    let mut v = Vec::with_capacity(RISK_DIM);
    let t = g.pose.translation;
    v.extend([t.x, t.y, t.z]);
    v.extend(rot6(g.pose.rotation));
    v.push(g.width);
    v.push(g.depth);
    v.push(flag(report.pass));
    v.push(report.s_base);
    v.push(flag(report.mu_min.is_some()));
    v.push(report.mu_min.unwrap_or(2.0).min(2.0));
    v.push(report.closed_width.unwrap_or(g.width));
    let c = report.com_offset.unwrap_or(Vec3::ZERO);
    v.extend([c.x, c.y, c.z]);
    v.push(report.torque_arm.unwrap_or(0.0));
    let a = report.approach_world;
    v.extend([a.x, a.y, a.z]);
    #[allow(clippy::cast_precision_loss)]
    {
        v.push(report.contacts.len() as f32);
        v.push(report.contacts.iter().filter(|c| c.on_pad).count() as f32);
        v.push(report.contacts.iter().filter(|c| functional_parts.contains(&c.part)).count() as f32);
        v.push(report.collisions.len() as f32);
        v.push(report.approach_blocked_by.len() as f32);
    }
    v.push(prior.s_prior);
    v.push(flag(prior.verdict == Verdict::Keep));
    v.push(flag(prior.verdict == Verdict::Buffer));
    v.push(flag(prior.verdict == Verdict::Drop));
    v.resize(RISK_DIM, 0.0);
    v.iter_mut().for_each(|x| {
        if !x.is_finite() {
            *x = 0.0;
        }
    });
    v
}

/// Per-feature standardisation `(x − mean) / std`, fitted on training rows (a feature with
/// `std < 1e-6` is only centred). Stored in the models' JSON configs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Normaliser {
    /// Mean per feature.
    pub mean: Vec<f32>,
    /// Standard deviation per feature (1 where it was below 1e-6).
    pub std: Vec<f32>,
}

impl Normaliser {
    /// The identity normaliser for `dim` features.
    pub fn identity(dim: usize) -> Self {
        Self { mean: vec![0.0; dim], std: vec![1.0; dim] }
    }

    /// Fits mean and standard deviation. Errors (naming the row): no rows, rows of different
    /// lengths, non-finite values.
    pub fn fit(rows: &[Vec<f32>]) -> Result<Self> {
        let Some(first) = rows.first() else {
            return Err(Error::invalid(Location { row: None, field: Some("features".into()) }, "no training rows"));
        };
        let dim = first.len();
        let mut sum = vec![0.0f64; dim];
        let mut sq = vec![0.0f64; dim];
        for (row, r) in rows.iter().enumerate() {
            check_row(r, dim, row)?;
            for ((s, q), x) in sum.iter_mut().zip(&mut sq).zip(r) {
                *s += f64::from(*x);
                *q += f64::from(*x) * f64::from(*x);
            }
        }
        #[allow(clippy::cast_precision_loss)]
        let n = rows.len() as f64;
        #[allow(clippy::cast_possible_truncation)]
        let (mean, std) = (0..dim)
            .map(|k| {
                let m = sum[k] / n;
                let s = (sq[k] / n - m * m).max(0.0).sqrt();
                (m as f32, if s < 1e-6 { 1.0 } else { s as f32 })
            })
            .unzip();
        Ok(Self { mean, std })
    }

    /// Number of features.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// Normalises one row (`row` goes into errors).
    pub fn apply(&self, r: &[f32], row: usize) -> Result<Vec<f32>> {
        check_row(r, self.dim(), row)?;
        Ok(r.iter().zip(&self.mean).zip(&self.std).map(|((x, m), s)| (x - m) / s).collect())
    }
}

fn check_row(r: &[f32], dim: usize, row: usize) -> Result<()> {
    if r.len() != dim {
        return Err(Error::invalid(
            Location::field(row, "features"),
            format!("feature row has {} values, expected {dim}", r.len()),
        ));
    }
    if let Some(k) = r.iter().position(|v| !v.is_finite()) {
        return Err(Error::invalid(
            Location::field(row, format!("features[{k}]")),
            format!("value {} is not finite", r[k]),
        ));
    }
    Ok(())
}
