//! Episode records of grasp-conditioned rollouts and the grasp-level statistics built on them.
//!
//! A *grasp condition* `g` is one candidate grasp (a row of a candidates file, in the target
//! object's frame) on one task. For each condition the rollout worker runs `K` trials, each with
//! its own seed and small perturbations, and reports one [`EpisodeRecord`] per trial: the two
//! success flags with ManiSkill's meaning, the execution summary ξ ([`ExecutionSummary`]) and
//! the post-grasp features `x_g` ([`PostGraspFeatures`]).
//!
//! Records are stored as JSON Lines, one record per line, each with a schema version
//! ([`SCHEMA_VERSION`]). [`parse_records`] reads such a file's text, tolerating (and reporting) a
//! truncated last line, which is what an interrupted writer leaves behind.
//!
//! [`grasp_stats`] computes the paper's grasp-level statistics (Appendix A.1):
//! `q_end(g) = 1/K Σ 1[y_end = 1]`, `q_once(g) = 1/K Σ 1[y_once = 1]` and
//! `frac_unstable(g) = 1/K Σ 1[y_once = 1 ∧ y_end = 0]`, over the `n = K` valid trials.
//!
//! ```
//! use gtpfa::episode::{EpisodeRecord, grasp_stats, parse_records};
//! let mut a = EpisodeRecord::failed("pick-cube", "PickCube-v1", 0, 0, 1, "worker crashed");
//! a.status = gtpfa::episode::EpisodeStatus::Ok;
//! a.success_once = true;
//! let mut b = a.clone();
//! b.trial = 1;
//! b.success_at_end = true;
//! let text = format!("{}\n{}\n", a.to_json_line(), b.to_json_line());
//! let file = parse_records(&text).unwrap();
//! let stats = grasp_stats(&file.records);
//! assert_eq!(stats[0].n, 2);
//! assert_eq!(stats[0].q_once, 1.0);
//! assert_eq!(stats[0].q_end, 0.5);
//! assert_eq!(stats[0].frac_unstable, 0.5);
//! ```

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Location, Result};
use crate::grasp::Grasp;
use crate::math::{Pose, Quat, Vec3};

/// Version of the episode record schema (and of the worker line protocol that carries it).
/// Bumped on any change that an older reader would misread.
pub const SCHEMA_VERSION: u32 = 1;

/// A rigid pose as stored in records: translation and unit quaternion `[w, x, y, z]`
/// (SAPIEN's order), so that Python and Rust write and read the same numbers.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PoseRecord {
    /// Translation, metres.
    pub p: [f32; 3],
    /// Rotation as a unit quaternion, `[w, x, y, z]`.
    pub q: [f32; 4],
}

impl PoseRecord {
    /// The identity pose.
    pub const IDENTITY: Self = Self { p: [0.0; 3], q: [1.0, 0.0, 0.0, 0.0] };

    /// Converts a [`Pose`].
    pub fn from_pose(pose: &Pose) -> Self {
        let t = pose.translation;
        let r = pose.rotation;
        Self { p: [t.x, t.y, t.z], q: [r.w, r.x, r.y, r.z] }
    }

    /// Converts to a [`Pose`] (the quaternion is normalised).
    pub fn to_pose(&self) -> Pose {
        let [w, x, y, z] = self.q;
        Pose::from_parts(Vec3::from(self.p), Quat::from_xyzw(x, y, z, w).normalize())
    }
}

/// The grasp condition as the worker executed it: the candidate in the target object's frame
/// (the internal grasp frame of [`crate::grasp`], identical to ManiSkill's TCP frame).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GraspCondition {
    /// `object_from_grasp`.
    pub object_from_grasp: PoseRecord,
    /// Opening width before closing, metres.
    pub width: f32,
    /// Finger-tip reach beyond the grasp centre, metres.
    pub depth: f32,
}

impl GraspCondition {
    /// The condition of a candidate grasp given in the object frame.
    pub fn from_grasp(g: &Grasp) -> Self {
        Self { object_from_grasp: PoseRecord::from_pose(&g.pose), width: g.width, depth: g.depth }
    }

    /// Whether two conditions describe the same grasp (up to float noise from a JSON round trip).
    pub fn same_as(&self, other: &Self) -> bool {
        let close = |a: &[f32], b: &[f32], tol: f32| a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol);
        close(&self.object_from_grasp.p, &other.object_from_grasp.p, 1e-5)
            && close(&self.object_from_grasp.q, &other.object_from_grasp.q, 1e-5)
            && (self.width - other.width).abs() <= 1e-5
            && (self.depth - other.depth).abs() <= 1e-5
    }
}

/// The random perturbations a trial actually applied (drawn by the worker from the trial seed).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct AppliedPerturbation {
    /// Shift of the target object's initial position in the table plane, metres.
    pub object_dxy: [f32; 2],
    /// Rotation of the target object's initial pose about the vertical, radians.
    pub object_dyaw: f32,
    /// Shift of the grasp centre, in the grasp frame, metres.
    pub grasp_dp: [f32; 3],
    /// Rotation of the grasp frame (axis × angle, grasp frame), radians.
    pub grasp_drot: [f32; 3],
    /// Standard deviation of the Gaussian noise added to each arm joint target, radians.
    pub action_noise: f32,
}

/// Whether the episode ran, or why there is no outcome.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EpisodeStatus {
    /// The episode ran to its end (successfully or not); the outcome fields are meaningful.
    #[default]
    Ok,
    /// No outcome: the worker failed on this trial (crash, hang, exception) even after a retry.
    /// [`EpisodeRecord::error`] says why. Such records are left out of [`grasp_stats`].
    Error,
}

/// The execution summary ξ of one episode (paper Sec. 4.2 and Appendix A.1).
///
/// Steps are control steps of the environment (ManiSkill's default 20 Hz for these tasks), counted
/// from the first step after reset.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ExecutionSummary {
    /// The target object was held (ManiSkill's `is_grasping`: both fingers in contact, pushing
    /// against each other) at some step after the gripper closed.
    pub grasped: bool,
    /// First step at which it was held.
    pub grasp_step: Option<u32>,
    /// The grasp was lost after the object had been lifted or moved, before the planned release.
    pub dropped: bool,
    /// Step at which the grasp was lost for good (see `dropped`).
    pub drop_step: Option<u32>,
    /// The object moved in the hand: its pose relative to the TCP drifted, while held, beyond the
    /// slip thresholds from the pose it had right after closing.
    pub slipped: bool,
    /// First step at which the drift exceeded a threshold.
    pub slip_step: Option<u32>,
    /// Largest in-hand translation drift while held, metres.
    pub max_slip_m: f32,
    /// Largest in-hand rotation drift while held, radians.
    pub max_slip_rad: f32,
    /// Number of steps the object was held.
    pub holding_steps: u32,
    /// The same in seconds (steps × control period).
    pub holding_s: f32,
    /// Steps at which a gripper link (hand or finger) touched the table.
    pub table_contact_steps: u32,
    /// Steps at which a gripper link touched an object other than the target (e.g. the other
    /// cube of StackCube, or the cube PullCubeTool's hook should pull).
    pub other_contact_steps: u32,
    /// Names of the other objects the gripper touched.
    pub other_contacts: Vec<String>,
    /// The tool's functional part was blocked: a gripper contact on it after closing (its part is
    /// given by the driver from the object model), or the gripper itself touched the object that
    /// the tool should act on.
    pub functional_blocked: bool,
    /// Terminal goal error in metres (task-specific: distance of the object, or of the pushed /
    /// pulled cube, to the goal at the last step; see the worker's task table).
    pub goal_error: f32,
    /// Terminal orientation error in radians where the goal has one (LiftPegUpright), else 0.
    pub goal_angle_error: f32,
    /// The motion planner found no path for some phase.
    pub planner_failed: bool,
    /// The phase the planner failed in, or the phase at which the downstream planner stopped
    /// because the object was not held (`abort`).
    pub failed_phase: Option<String>,
    /// Why the downstream planner stopped early (`not_grasped`, `planner_failed`), if it did.
    pub abort: Option<String>,
    /// Last phase reached (`reach`, `grasp`, `lift`, `transport`, `place`, `release`, …, `done`).
    pub last_phase: String,
    /// Number of control steps the episode ran.
    pub steps: u32,
    /// Closed-loop corrections the scripted planner made: re-plans after the held object
    /// missed a waypoint before a contact (bounded by the worker's `max_corrections`).
    pub corrections: u32,
    /// Control steps the corrective motions (and the settling before each check) took.
    pub correction_steps: u32,
    /// The phase of each correction, in order.
    pub correction_phases: Vec<String>,
    /// Largest waypoint miss that caused a correction, metres.
    pub max_correction_m: f32,
    /// Largest waypoint miss in orientation that caused a correction, radians.
    pub max_correction_rad: f32,
}

/// A contact between a finger (or the hand) and the target object right after closing.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ContactFeature {
    /// The gripper link, e.g. `panda_leftfinger`.
    pub link: String,
    /// Contact point in the object frame, metres.
    pub point_object: [f32; 3],
    /// Contact normal in the object frame (pointing from the gripper into the object).
    pub normal_object: [f32; 3],
    /// Normal force magnitude, newtons.
    pub force: f32,
    /// Part of the object model nearest to the point (filled in by the driver, which knows the
    /// object's parts), or `None` when unknown.
    #[serde(default)]
    pub part: Option<String>,
}

/// Post-grasp features `x_g`, measured after the gripper closed (paper Sec. 4.2), for the
/// embedding model E.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PostGraspFeatures {
    /// The object's pose relative to the TCP after closing: `tcp_from_object`.
    pub tcp_from_object: PoseRecord,
    /// Distance between the two finger pads after closing, metres.
    pub finger_opening: f32,
    /// Finger–object contacts after closing (at most a few per finger).
    pub contacts: Vec<ContactFeature>,
}

/// One grasp-conditioned episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRecord {
    /// Schema version ([`SCHEMA_VERSION`]).
    pub schema: u32,
    /// Built-in task name, e.g. `pull-cube-tool`.
    pub task: String,
    /// ManiSkill environment id, e.g. `PullCubeTool-v1`.
    pub env_id: String,
    /// Index of the grasp condition: the row of the candidate in its file.
    pub grasp_index: usize,
    /// Trial number within the condition, `0..K`.
    pub trial: u32,
    /// The trial's seed (environment reset and perturbations); see [`trial_seed`].
    pub seed: u64,
    /// [`EpisodeStatus::Ok`], or [`EpisodeStatus::Error`] with [`Self::error`].
    pub status: EpisodeStatus,
    /// Why the trial has no outcome (status `error`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// The grasp as given (object frame), when known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grasp: Option<GraspCondition>,
    /// The perturbations the trial applied.
    #[serde(default)]
    pub perturbation: AppliedPerturbation,
    /// ManiSkill's `success_once`: the task's success predicate held at some step.
    #[serde(default)]
    pub success_once: bool,
    /// ManiSkill's `success_at_end`: the success predicate held at the last step.
    #[serde(default)]
    pub success_at_end: bool,
    /// Execution summary ξ.
    #[serde(default)]
    pub xi: ExecutionSummary,
    /// Post-grasp features `x_g`; `None` when the gripper never closed (e.g. unreachable grasp).
    #[serde(default)]
    pub x_g: Option<PostGraspFeatures>,
    /// Wall-clock seconds the worker spent on the episode.
    #[serde(default)]
    pub wall_s: f32,
}

impl EpisodeRecord {
    /// A record of a trial that has no outcome, with the reason.
    pub fn failed(
        task: &str,
        env_id: &str,
        grasp_index: usize,
        trial: u32,
        seed: u64,
        reason: impl Into<String>,
    ) -> Self {
        Self {
            schema: SCHEMA_VERSION,
            task: task.to_owned(),
            env_id: env_id.to_owned(),
            grasp_index,
            trial,
            seed,
            status: EpisodeStatus::Error,
            error: Some(reason.into()),
            grasp: None,
            perturbation: AppliedPerturbation::default(),
            success_once: false,
            success_at_end: false,
            xi: ExecutionSummary::default(),
            x_g: None,
            wall_s: 0.0,
        }
    }

    /// The `(grasp_index, trial)` key that identifies the record within a run.
    pub fn key(&self) -> (usize, u32) {
        (self.grasp_index, self.trial)
    }

    /// Whether the episode has an outcome ([`EpisodeStatus::Ok`]).
    pub fn is_ok(&self) -> bool {
        self.status == EpisodeStatus::Ok
    }

    /// The record as one JSON line (without the newline).
    pub fn to_json_line(&self) -> String {
        // Serialising plain data with string keys cannot fail.
        serde_json::to_string(self).unwrap_or_default()
    }

    /// Parses one JSON line and checks the schema version and the values. `row` (zero-based
    /// line number) goes into error locations.
    pub fn from_json_line(line: &str, row: usize) -> Result<Self> {
        let value: serde_json::Value =
            serde_json::from_str(line).map_err(|e| Error::parse("JSON", format!("line {}: {e}", row + 1)))?;
        let schema = value.get("schema").and_then(serde_json::Value::as_u64);
        match schema {
            Some(v) if v == u64::from(SCHEMA_VERSION) => {}
            Some(v) => {
                return Err(Error::invalid(
                    Location::field(row, "schema"),
                    format!("episode schema version {v}, this gtpfa reads version {SCHEMA_VERSION}"),
                ));
            }
            None => return Err(Error::invalid(Location::field(row, "schema"), "missing schema version")),
        }
        let rec: Self =
            serde_json::from_value(value).map_err(|e| Error::parse("JSON", format!("line {}: {e}", row + 1)))?;
        rec.validate(row)?;
        Ok(rec)
    }

    /// Checks the values a reader relies on (finite numbers, `error` set exactly for errors).
    pub fn validate(&self, row: usize) -> Result<()> {
        if self.task.is_empty() {
            return Err(Error::invalid(Location::field(row, "task"), "empty task name"));
        }
        match (&self.status, &self.error) {
            (EpisodeStatus::Error, None) => {
                return Err(Error::invalid(Location::field(row, "error"), "status is `error` but no reason is given"));
            }
            (EpisodeStatus::Ok, Some(_)) | (EpisodeStatus::Ok | EpisodeStatus::Error, _) => {}
        }
        for (name, v) in [
            ("xi.goal_error", self.xi.goal_error),
            ("xi.max_slip_m", self.xi.max_slip_m),
            ("xi.max_slip_rad", self.xi.max_slip_rad),
            ("xi.holding_s", self.xi.holding_s),
        ] {
            if !v.is_finite() {
                return Err(Error::invalid(Location::field(row, name), format!("{name} is {v}")));
            }
        }
        if let Some(x) = &self.x_g
            && x.tcp_from_object.p.iter().chain(&x.tcp_from_object.q).any(|v| !v.is_finite())
        {
            return Err(Error::invalid(Location::field(row, "x_g.tcp_from_object"), "non-finite pose"));
        }
        Ok(())
    }
}

pub use crate::io::jsonl::LineIssue;

/// The parsed content of a JSON Lines records file.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RecordsFile {
    /// The complete, valid records, in file order.
    pub records: Vec<EpisodeRecord>,
    /// The byte length of the file's valid prefix: everything up to and including the last
    /// complete line. A writer that appends must first cut the file to this length.
    pub valid_len: usize,
    /// A truncated last line (no newline at the end and not a valid record), ignored.
    pub truncated_tail: Option<LineIssue>,
    /// The last record is complete but its newline is missing: a writer that appends must
    /// write a newline first (after cutting the file to [`Self::valid_len`]).
    pub missing_newline: bool,
}

/// Parses a JSON Lines records file. Blank lines are skipped. A last line without a newline that
/// does not parse is what an interrupted writer leaves: it is ignored and reported in
/// [`RecordsFile::truncated_tail`]. Any other bad line is an error naming its row. A leading
/// UTF-8 byte order mark is skipped (and counted in `valid_len`, which is a byte offset into
/// `text`).
///
/// ```
/// use gtpfa::episode::{EpisodeRecord, parse_records};
/// let r = EpisodeRecord::failed("pick-cube", "PickCube-v1", 3, 0, 42, "hung");
/// let line = r.to_json_line();
/// let text = format!("{line}\n{}", &line[..20]);
/// let file = parse_records(&text).unwrap();
/// assert_eq!(file.records.len(), 1);
/// assert_eq!(file.valid_len, line.len() + 1);
/// assert_eq!(file.truncated_tail.unwrap().line, 2);
/// assert!(parse_records(&format!("{}\n{line}\n", &line[..20])).is_err());
/// ```
pub fn parse_records(text: &str) -> Result<RecordsFile> {
    let f = crate::io::jsonl::parse_json_lines(text, EpisodeRecord::from_json_line)?;
    Ok(RecordsFile {
        records: f.items,
        valid_len: f.valid_len,
        truncated_tail: f.truncated_tail,
        missing_newline: f.missing_newline,
    })
}

/// The records of one run, each `(grasp, trial)` once: what [`distinct_records`] kept.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DistinctRecords {
    /// The records, first occurrences in file order.
    pub records: Vec<EpisodeRecord>,
    /// Exact repeats left out, as (record number, number of the record it repeats), one-based.
    pub repeats: Vec<(usize, usize)>,
}

impl DistinctRecords {
    /// A one-line warning about the repeats, `None` without any.
    pub fn warning(&self) -> Option<String> {
        let (first, of) = *self.repeats.first()?;
        Some(format!(
            "{} record(s) repeat earlier ones and are counted once (record {first} repeats record {of}{})",
            self.repeats.len(),
            if self.repeats.len() > 1 { ", …" } else { "" }
        ))
    }
}

/// Checks that `records` are one task's run and keeps each `(grasp, trial)` once. A record equal
/// to an earlier one with the same key (a file concatenated with itself, a run appended twice;
/// the wall time may differ) is left out and listed in [`DistinctRecords::repeats`]; a record of
/// another task, or one with the key of an earlier record but another seed, grasp or outcome, is
/// an error naming both records (one-based numbers in file order). Grasp statistics group
/// records by row, so two tasks' rows — or two different trials under one key — would be mixed.
///
/// ```
/// use gtpfa::episode::{EpisodeRecord, distinct_records};
/// let a = EpisodeRecord::failed("pick-cube", "PickCube-v1", 0, 0, 7, "hung");
/// let d = distinct_records(vec![a.clone(), a.clone()]).unwrap();
/// assert_eq!((d.records.len(), d.repeats), (1, vec![(2, 1)]));
/// let other_seed = EpisodeRecord { seed: 8, ..a.clone() };
/// assert!(distinct_records(vec![a.clone(), other_seed]).unwrap_err().to_string().contains("record 2"));
/// let other_task = EpisodeRecord { task: "push-cube".into(), trial: 1, ..a.clone() };
/// assert!(distinct_records(vec![a, other_task]).is_err());
/// ```
pub fn distinct_records(records: Vec<EpisodeRecord>) -> Result<DistinctRecords> {
    let mut out = DistinctRecords::default();
    // (grasp, trial) → (position in `out.records`, one-based record number in the file).
    let mut seen: BTreeMap<(usize, u32), (usize, usize)> = BTreeMap::new();
    for (i, r) in records.into_iter().enumerate() {
        if let Some(first) = out.records.first()
            && first.task != r.task
        {
            return Err(Error::invalid(
                Location::field(i + 1, "task"),
                format!(
                    "record {} is for task `{}` but record 1 for `{}`: one records file holds one task's run \
                     (their grasp rows would be merged)",
                    i + 1,
                    r.task,
                    first.task
                ),
            ));
        }
        match seen.get(&r.key()) {
            Some(&(j, number)) => {
                let earlier = &out.records[j];
                if (EpisodeRecord { wall_s: earlier.wall_s, ..r.clone() }) == *earlier {
                    out.repeats.push((i + 1, number));
                } else {
                    return Err(Error::invalid(
                        Location::field(i + 1, "trial"),
                        format!(
                            "record {} has the grasp and trial of record {} (grasp {}, trial {}) but differs from it \
                             (seed {} vs {}): two runs were mixed",
                            i + 1,
                            number,
                            r.grasp_index,
                            r.trial,
                            r.seed,
                            earlier.seed
                        ),
                    ));
                }
            }
            None => {
                seen.insert(r.key(), (out.records.len(), i + 1));
                out.records.push(r);
            }
        }
    }
    Ok(out)
}

/// Grasp-level statistics of one grasp condition (paper Appendix A.1), over its valid trials.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GraspStats {
    /// The grasp condition (candidate row).
    pub grasp_index: usize,
    /// Number of valid trials `K` (records with status `ok`).
    pub n: usize,
    /// Records of this condition without an outcome (status `error`), not in `n`.
    pub n_errors: usize,
    /// End success rate `q_end = 1/K Σ 1[y_end = 1]`.
    pub q_end: f32,
    /// Success-once rate `q_once = 1/K Σ 1[y_once = 1]`.
    pub q_once: f32,
    /// Non-stationary fraction `frac_unstable = 1/K Σ 1[y_once = 1 ∧ y_end = 0]`.
    pub frac_unstable: f32,
    /// Fraction of trials in which the object was held at all.
    pub grasp_rate: f32,
    /// Fraction of trials with a drop.
    pub drop_rate: f32,
    /// Fraction of trials with a slip.
    pub slip_rate: f32,
    /// Fraction of trials in which the planner failed.
    pub planner_fail_rate: f32,
    /// Fraction of trials in which the tool's functional part was blocked.
    pub functional_blocked_rate: f32,
    /// Mean terminal goal error, metres.
    pub mean_goal_error: f32,
}

/// Grasp-level statistics per grasp condition, ordered by `grasp_index`. Records with status
/// `error` are counted in `n_errors` only; a condition with no valid trial has `n = 0` and all
/// rates 0.
pub fn grasp_stats(records: &[EpisodeRecord]) -> Vec<GraspStats> {
    let mut groups: BTreeMap<usize, Vec<&EpisodeRecord>> = BTreeMap::new();
    for r in records {
        groups.entry(r.grasp_index).or_default().push(r);
    }
    groups
        .into_iter()
        .map(|(grasp_index, rs)| {
            let ok: Vec<&&EpisodeRecord> = rs.iter().filter(|r| r.is_ok()).collect();
            let n = ok.len();
            #[allow(clippy::cast_precision_loss)]
            let frac = |f: &dyn Fn(&EpisodeRecord) -> bool| {
                if n == 0 { 0.0 } else { ok.iter().filter(|r| f(r)).count() as f32 / n as f32 }
            };
            #[allow(clippy::cast_precision_loss)]
            let mean_goal_error = if n == 0 { 0.0 } else { ok.iter().map(|r| r.xi.goal_error).sum::<f32>() / n as f32 };
            GraspStats {
                grasp_index,
                n,
                n_errors: rs.len() - n,
                q_end: frac(&|r| r.success_at_end),
                q_once: frac(&|r| r.success_once),
                frac_unstable: frac(&|r| r.success_once && !r.success_at_end),
                grasp_rate: frac(&|r| r.xi.grasped),
                drop_rate: frac(&|r| r.xi.dropped),
                slip_rate: frac(&|r| r.xi.slipped),
                planner_fail_rate: frac(&|r| r.xi.planner_failed),
                functional_blocked_rate: frac(&|r| r.xi.functional_blocked),
                mean_goal_error,
            }
        })
        .collect()
}

/// The seed of trial `trial` of grasp condition `grasp_index` in a run with seed `base_seed`:
/// a SplitMix64 hash of the three, reduced to 31 bits (what NumPy's and ManiSkill's seeding
/// accept everywhere). Deterministic, and different for every (condition, trial) pair in
/// practice, so a resumed or re-distributed run reproduces the same episodes.
///
/// ```
/// use gtpfa::episode::trial_seed;
/// assert_eq!(trial_seed(0, 3, 1), trial_seed(0, 3, 1));
/// assert_ne!(trial_seed(0, 3, 1), trial_seed(0, 3, 2));
/// assert_ne!(trial_seed(0, 3, 1), trial_seed(1, 3, 1));
/// assert!(trial_seed(7, 100, 19) < 1 << 31);
/// ```
pub fn trial_seed(base_seed: u64, grasp_index: usize, trial: u32) -> u64 {
    fn mix(mut z: u64) -> u64 {
        z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    let h = mix(mix(mix(base_seed) ^ grasp_index as u64) ^ u64::from(trial));
    h & 0x7FFF_FFFF
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ok(grasp_index: usize, trial: u32, once: bool, end: bool) -> EpisodeRecord {
        let mut r = EpisodeRecord::failed("t", "T-v1", grasp_index, trial, 0, "x");
        r.status = EpisodeStatus::Ok;
        r.error = None;
        r.success_once = once;
        r.success_at_end = end;
        r
    }

    #[test]
    fn stats_follow_appendix_a1() {
        let rs = vec![
            ok(0, 0, true, true),
            ok(0, 1, true, false),
            ok(0, 2, false, false),
            ok(0, 3, true, true),
            EpisodeRecord::failed("t", "T-v1", 0, 4, 0, "crashed twice"),
            ok(2, 0, false, false),
        ];
        let s = grasp_stats(&rs);
        assert_eq!(s.len(), 2, "one entry per condition");
        assert_eq!((s[0].n, s[0].n_errors), (4, 1), "error records are not trials");
        assert!((s[0].q_end - 0.5).abs() < 1e-6, "q_end {}", s[0].q_end);
        assert!((s[0].q_once - 0.75).abs() < 1e-6, "q_once {}", s[0].q_once);
        assert!((s[0].frac_unstable - 0.25).abs() < 1e-6, "frac_unstable {}", s[0].frac_unstable);
        assert_eq!(s[1].grasp_index, 2);
        assert_eq!(s[1].q_once, 0.0);
    }

    #[test]
    fn round_trip_and_schema_check() {
        let mut r = ok(5, 2, true, false);
        r.x_g = Some(PostGraspFeatures {
            tcp_from_object: PoseRecord::IDENTITY,
            finger_opening: 0.04,
            contacts: vec![ContactFeature { link: "panda_leftfinger".into(), force: 3.0, ..Default::default() }],
        });
        r.xi.other_contacts = vec!["cubeB".into()];
        let line = r.to_json_line();
        assert_eq!(EpisodeRecord::from_json_line(&line, 0).unwrap(), r);
        let newer = line.replace("\"schema\":1", "\"schema\":99");
        let e = EpisodeRecord::from_json_line(&newer, 6).unwrap_err().to_string();
        assert!(e.contains("row 6") && e.contains("schema"), "error should name row and field: {e}");
    }

    #[test]
    fn error_record_needs_a_reason() {
        let mut r = EpisodeRecord::failed("t", "T-v1", 0, 0, 0, "x");
        r.error = None;
        let e = EpisodeRecord::from_json_line(&r.to_json_line(), 2).unwrap_err().to_string();
        assert!(e.contains("field `error`"), "{e}");
    }

    #[test]
    fn unterminated_but_complete_last_line_is_kept() {
        let line = ok(1, 0, true, true).to_json_line();
        let text = format!("{line}\n{line}");
        let f = parse_records(&text).unwrap();
        assert_eq!(f.records.len(), 2);
        assert_eq!(f.valid_len, text.len(), "a complete record must not be cut away");
        assert!(f.missing_newline && f.truncated_tail.is_none());
    }

    #[test]
    fn pose_record_round_trip() {
        let p = Pose::from_parts(Vec3::new(0.1, -0.2, 0.3), Quat::from_rotation_z(0.7));
        let back = PoseRecord::from_pose(&p).to_pose();
        assert!((back.translation - p.translation).length() < 1e-6);
        assert!(back.rotation.angle_between(p.rotation) < 1e-5);
    }
}
