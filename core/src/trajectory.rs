//! Episode trajectories: what a rollout looked like over time, for replaying it.
//!
//! With `gtpfa rollout --trajectories` the worker samples each episode at about 10 Hz: the
//! target object's pose, the Panda TCP pose (both in ManiSkill's world frame) and the finger
//! opening. The driver writes one [`Trajectory`] per episode as one JSON line to a sidecar of
//! the records file (`runs/pick.jsonl` → `runs/pick.traj.jsonl`), keyed like the records by
//! `(grasp_index, trial)`. [`parse_trajectories`] reads such a file's text the way
//! [`crate::episode::parse_records`] reads records: a torn last line is reported, any other bad
//! line is an error naming its line and field.
//!
//! ```
//! use gtpfa::episode::PoseRecord;
//! use gtpfa::trajectory::{TRAJECTORY_SCHEMA, Trajectory, TrajectoryFrame, parse_trajectories};
//! let frame = |step: u32, z: f32| TrajectoryFrame {
//!     step,
//!     t: step as f32 * 0.05,
//!     object: PoseRecord { p: [0.0, 0.0, z], q: [1.0, 0.0, 0.0, 0.0] },
//!     tcp: PoseRecord::IDENTITY,
//!     opening: 0.04,
//! };
//! let traj = Trajectory {
//!     schema: TRAJECTORY_SCHEMA,
//!     task: "pick-cube".into(),
//!     grasp_index: 3,
//!     trial: 1,
//!     seed: 42,
//!     hz: 10.0,
//!     frames: vec![frame(0, 0.02), frame(2, 0.03), frame(4, 0.05)],
//! };
//! let line = traj.to_json_line();
//! let file = parse_trajectories(&format!("{line}\n{}", &line[..30])).unwrap();
//! assert_eq!(file.trajectories, vec![traj.clone()]);
//! assert_eq!(file.truncated_tail.unwrap().line, 2);
//! assert_eq!(traj.key(), (3, 1));
//! assert_eq!(traj.frame_at(0.12).unwrap().step, 2);
//! assert_eq!(traj.frame_at(-1.0).unwrap().step, 0);
//! assert!((traj.duration() - 0.2).abs() < 1e-6);
//! ```

use serde::{Deserialize, Serialize};

use crate::episode::{LineIssue, PoseRecord};
use crate::error::{Error, Location, Result};

/// Version of the trajectory line format. Bumped on any change an older reader would misread.
pub const TRAJECTORY_SCHEMA: u32 = 1;

/// How far a stored quaternion's norm may be from 1 (the worker writes unit quaternions in
/// double precision; this allows for rounding and for f32).
pub const QUATERNION_NORM_TOLERANCE: f32 = 1e-3;

/// One sample of an episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrajectoryFrame {
    /// Control step (0 = just after the reset).
    pub step: u32,
    /// Seconds since the reset (`step` × the env's control time step).
    pub t: f32,
    /// `world_from_object` of the target object.
    pub object: PoseRecord,
    /// `world_from_tcp`: ManiSkill Panda's TCP frame (z = approach, y = closing).
    pub tcp: PoseRecord,
    /// Finger opening, metres (the sum of the two finger joints: the gap between the pads).
    pub opening: f32,
}

/// One episode's frames, keyed like its [`crate::episode::EpisodeRecord`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    /// [`TRAJECTORY_SCHEMA`].
    pub schema: u32,
    /// Built-in task name (kebab case), as in the record.
    pub task: String,
    /// Candidate row, as in the record.
    pub grasp_index: usize,
    /// Trial number, as in the record.
    pub trial: u32,
    /// The trial's seed, as in the record.
    pub seed: u64,
    /// Sampling rate of the frames, Hz (the last frame, the episode's end, may come sooner).
    pub hz: f32,
    /// The frames, by increasing step.
    pub frames: Vec<TrajectoryFrame>,
}

impl Trajectory {
    /// The `(grasp_index, trial)` pair, the same key as [`crate::episode::EpisodeRecord::key`].
    pub fn key(&self) -> (usize, u32) {
        (self.grasp_index, self.trial)
    }

    /// The last frame at or before `t` seconds; the first frame for a `t` before it; `None`
    /// without frames.
    pub fn frame_at(&self, t: f32) -> Option<&TrajectoryFrame> {
        let after = self.frames.partition_point(|f| f.t <= t);
        self.frames.get(after.saturating_sub(1))
    }

    /// Seconds from the first frame to the last (0 with fewer than two frames).
    pub fn duration(&self) -> f32 {
        match (self.frames.first(), self.frames.last()) {
            (Some(a), Some(b)) => (b.t - a.t).max(0.0),
            _ => 0.0,
        }
    }

    /// The trajectory as one JSON line (without the newline).
    pub fn to_json_line(&self) -> String {
        // Serialising plain data with string keys cannot fail.
        serde_json::to_string(self).unwrap_or_default()
    }

    /// Parses one JSON line and checks its schema version and values; `line` (one-based) goes
    /// into the errors.
    pub fn from_json_line(text: &str, line: usize) -> Result<Self> {
        let value: serde_json::Value =
            serde_json::from_str(text).map_err(|e| Error::parse("JSON", format!("line {line}: {e}")))?;
        match value.get("schema").and_then(serde_json::Value::as_u64) {
            Some(v) if v == u64::from(TRAJECTORY_SCHEMA) => {}
            Some(v) => {
                return Err(invalid(
                    line,
                    "schema",
                    format!("trajectory schema version {v}, this gtpfa reads version {TRAJECTORY_SCHEMA}"),
                ));
            }
            None => return Err(invalid(line, "schema", "missing schema version")),
        }
        let traj: Self =
            serde_json::from_value(value).map_err(|e| Error::parse("JSON", format!("line {line}: {e}")))?;
        traj.validate(line)?;
        Ok(traj)
    }

    /// Checks what a replay relies on: a task name, a finite positive rate, finite poses with
    /// unit quaternions, finite openings, strictly increasing steps and non-decreasing times.
    /// `line` (one-based) goes into the errors, with the field (`frames[3].tcp.q`).
    pub fn validate(&self, line: usize) -> Result<()> {
        if self.task.is_empty() {
            return Err(invalid(line, "task", "empty task name"));
        }
        if !(self.hz.is_finite() && self.hz > 0.0) {
            return Err(invalid(line, "hz", format!("sampling rate is {}, not a positive number", self.hz)));
        }
        let mut prev: Option<&TrajectoryFrame> = None;
        for (i, f) in self.frames.iter().enumerate() {
            let field = |name: &str| format!("frames[{i}].{name}");
            if !f.t.is_finite() {
                return Err(invalid(line, field("t"), format!("time is {}", f.t)));
            }
            for (name, pose) in [("object", &f.object), ("tcp", &f.tcp)] {
                if let Some(v) = pose.p.iter().find(|v| !v.is_finite()) {
                    return Err(invalid(line, field(&format!("{name}.p")), format!("non-finite position ({v})")));
                }
                if pose.q.iter().any(|v| !v.is_finite()) {
                    return Err(invalid(line, field(&format!("{name}.q")), "non-finite quaternion"));
                }
                let norm = pose.q.iter().map(|v| v * v).sum::<f32>().sqrt();
                if (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
                    return Err(invalid(
                        line,
                        field(&format!("{name}.q")),
                        format!("quaternion {:?} has norm {norm}, not 1", pose.q),
                    ));
                }
            }
            if !f.opening.is_finite() {
                return Err(invalid(line, field("opening"), format!("opening is {}", f.opening)));
            }
            if let Some(p) = prev {
                if f.step <= p.step {
                    return Err(invalid(
                        line,
                        field("step"),
                        format!("step {} does not come after the previous frame's step {}", f.step, p.step),
                    ));
                }
                if f.t < p.t {
                    return Err(invalid(
                        line,
                        field("t"),
                        format!("time {} is before the previous frame's time {}", f.t, p.t),
                    ));
                }
            }
            prev = Some(f);
        }
        Ok(())
    }
}

/// An [`Error::Invalid`] at one-based `line` (zero-based in the [`Location`], as elsewhere in
/// the core; the message names the line).
fn invalid(line: usize, field: impl Into<String>, message: impl std::fmt::Display) -> Error {
    Error::invalid(Location::field(line.saturating_sub(1), field), format!("line {line}: {message}"))
}

/// The parsed content of a trajectories sidecar (JSON Lines, one [`Trajectory`] a line).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TrajectoriesFile {
    /// The complete, valid trajectories, in file order.
    pub trajectories: Vec<Trajectory>,
    /// A torn last line (no newline at the end and not a valid trajectory), ignored.
    pub truncated_tail: Option<LineIssue>,
    /// Byte length of the valid prefix: a writer that appends must first cut the file to it.
    pub valid_len: usize,
    /// The last trajectory is complete but its newline is missing: a writer that appends must
    /// write a newline first.
    pub missing_newline: bool,
}

impl TrajectoriesFile {
    /// The trajectory of `(grasp_index, trial)`, if the file has it (the first, if several).
    pub fn get(&self, key: (usize, u32)) -> Option<&Trajectory> {
        self.trajectories.iter().find(|t| t.key() == key)
    }
}

/// Parses a trajectories sidecar. Blank lines are skipped; a last line without a newline that
/// does not parse is what an interrupted writer leaves: it is ignored and reported in
/// [`TrajectoriesFile::truncated_tail`]. Any other bad line is an error naming its line and,
/// for a bad value, its field. A leading UTF-8 byte order mark is skipped (and counted in
/// `valid_len`, a byte offset into `text`).
///
/// ```
/// let bad = r#"{"schema":1,"task":"pick-cube","grasp_index":0,"trial":0,"seed":1,"hz":10,
///   "frames":[{"step":0,"t":0,"object":{"p":[0,0,0],"q":[2,0,0,0]},
///   "tcp":{"p":[0,0,0],"q":[1,0,0,0]},"opening":0.04}]}"#.replace('\n', "");
/// let e = gtpfa::trajectory::parse_trajectories(&format!("\n{bad}\n")).unwrap_err().to_string();
/// assert!(e.contains("line 2") && e.contains("frames[0].object.q"), "{e}");
/// ```
pub fn parse_trajectories(text: &str) -> Result<TrajectoriesFile> {
    let f = crate::io::jsonl::parse_json_lines(text, |line, row| Trajectory::from_json_line(line, row + 1))?;
    Ok(TrajectoriesFile {
        trajectories: f.items,
        truncated_tail: f.truncated_tail,
        valid_len: f.valid_len,
        missing_newline: f.missing_newline,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(step: u32) -> TrajectoryFrame {
        TrajectoryFrame {
            step,
            t: step as f32 * 0.05,
            object: PoseRecord { p: [0.0, 0.0, 0.02 + step as f32 * 1e-3], q: [1.0, 0.0, 0.0, 0.0] },
            tcp: PoseRecord { p: [0.0, 0.0, 0.2], q: [0.0, 1.0, 0.0, 0.0] },
            opening: 0.08 - step as f32 * 1e-3,
        }
    }

    fn traj(grasp_index: usize, trial: u32) -> Trajectory {
        Trajectory {
            schema: TRAJECTORY_SCHEMA,
            task: "pick-cube".into(),
            grasp_index,
            trial,
            seed: 7,
            hz: 10.0,
            frames: (0..5).map(|i| frame(2 * i)).collect(),
        }
    }

    #[test]
    fn round_trip_and_torn_tail() {
        let a = traj(0, 0).to_json_line();
        let b = traj(0, 1).to_json_line();
        let text = format!("{a}\n\n{b}\n{}", &a[..a.len() / 2]);
        let f = parse_trajectories(&text).unwrap();
        assert_eq!(f.trajectories, vec![traj(0, 0), traj(0, 1)]);
        assert_eq!(f.valid_len, a.len() + 2 + b.len() + 1, "the valid prefix ends after the last full line");
        let tail = f.truncated_tail.as_ref().expect("torn tail reported");
        assert_eq!(tail.line, 4);
        assert!(tail.message.contains("truncated last line"), "{}", tail.message);
        assert!(!f.missing_newline);
        assert_eq!(f.get((0, 1)), Some(&traj(0, 1)));
        assert_eq!(f.get((1, 0)), None);
    }

    #[test]
    fn complete_last_line_without_newline_is_kept() {
        let a = traj(2, 0).to_json_line();
        let f = parse_trajectories(&format!("{a}\n{a}")).unwrap();
        assert_eq!(f.trajectories.len(), 2);
        assert!(f.missing_newline && f.truncated_tail.is_none());
        assert_eq!(f.valid_len, 2 * a.len() + 1);
    }

    #[test]
    fn bad_quaternion_names_line_and_field() {
        let mut t = traj(0, 0);
        t.frames[3].tcp.q = [0.5, 0.5, 0.0, 0.0];
        let text = format!("{}\n{}\n", traj(0, 1).to_json_line(), t.to_json_line());
        let e = parse_trajectories(&text).unwrap_err().to_string();
        assert!(e.contains("line 2") && e.contains("field `frames[3].tcp.q`") && e.contains("norm"), "{e}");
    }

    #[test]
    fn broken_middle_line_is_an_error_with_its_line() {
        let a = traj(0, 0).to_json_line();
        let e = parse_trajectories(&format!("{a}\n{}\n{a}\n", &a[..10])).unwrap_err().to_string();
        assert!(e.contains("line 2"), "{e}");
    }

    #[test]
    fn validate_checks_order_rate_schema_and_numbers() {
        let mut t = traj(0, 0);
        t.frames[2].step = t.frames[1].step;
        let e = t.validate(5).unwrap_err().to_string();
        assert!(e.contains("line 5") && e.contains("frames[2].step"), "{e}");
        let mut t = traj(0, 0);
        t.frames[1].object.p[2] = f32::NAN;
        assert!(t.validate(1).unwrap_err().to_string().contains("frames[1].object.p"));
        let mut t = traj(0, 0);
        t.hz = 0.0;
        assert!(t.validate(1).unwrap_err().to_string().contains("field `hz`"));
        let newer = traj(0, 0).to_json_line().replace("\"schema\":1", "\"schema\":9");
        let e = parse_trajectories(&format!("{newer}\n")).unwrap_err().to_string();
        assert!(e.contains("line 1") && e.contains("schema version 9"), "{e}");
    }

    #[test]
    fn frame_at_and_duration() {
        let t = traj(0, 0);
        assert_eq!(t.frame_at(0.0).unwrap().step, 0);
        assert_eq!(t.frame_at(0.099).unwrap().step, 0);
        assert_eq!(t.frame_at(0.1).unwrap().step, 2);
        assert_eq!(t.frame_at(100.0).unwrap().step, 8);
        assert_eq!(t.frame_at(-5.0).unwrap().step, 0, "before the start: the first frame");
        assert!((t.duration() - 0.4).abs() < 1e-6);
        let empty = Trajectory { frames: vec![], ..traj(0, 0) };
        assert!(empty.frame_at(0.0).is_none());
        assert_eq!(empty.duration(), 0.0);
        assert!(empty.validate(1).is_ok());
    }
}
