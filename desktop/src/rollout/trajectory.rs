//! The trajectories sidecar of a records file (`gtpfa rollout --trajectories`): one
//! [`Trajectory`] a line in `<records stem>.traj.jsonl` beside the records
//! (`runs/pick.jsonl` → `runs/pick.traj.jsonl`).
//!
//! Same durability as the records: each line is written with its newline in one `write` and
//! synced; on `--resume` a torn last line is cut and the `(grasp, trial)` pairs on disk are not
//! written again. A trajectory is written before its record, so a run killed between the two
//! leaves a trajectory whose trial `--resume` runs again (and does not write twice), never a
//! record without its trajectory.

use std::collections::BTreeSet;
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use gtpfa::trajectory::{TrajectoriesFile, Trajectory, parse_trajectories};

use crate::inputs::{BadInput, Kind, read_if_exists};

/// The sidecar of a records file: `<stem>.traj.jsonl` in the same folder (`pick.jsonl` →
/// `pick.traj.jsonl`, `pick` → `pick.traj.jsonl`).
pub fn sidecar_path(records: &Path) -> PathBuf {
    let stem = records.file_stem().map_or_else(|| "records".into(), |s| s.to_string_lossy().into_owned());
    records.with_file_name(format!("{stem}.traj.jsonl"))
}

/// Reads the sidecar of `records`: `None` when there is none; an error naming the file and the
/// line when it is broken (a torn last line is not an error: see
/// [`TrajectoriesFile::truncated_tail`]).
pub fn read_sidecar(records: &Path) -> Result<Option<TrajectoriesFile>> {
    let path = sidecar_path(records);
    let Some(bytes) = read_if_exists(&path, Kind::Records)? else {
        return Ok(None);
    };
    let text = String::from_utf8_lossy(&bytes);
    let file = parse_trajectories(&text).with_context(|| format!("{}: bad trajectories file", path.display()))?;
    Ok(Some(file))
}

/// The append-only writer of a sidecar. The file is created at the first trajectory, so a run
/// without `--trajectories` leaves none.
#[derive(Debug)]
pub struct SidecarWriter {
    /// `None` when the records go to something that is not a regular file (a device): the
    /// trajectories are then dropped.
    path: Option<PathBuf>,
    file: Option<File>,
    written: BTreeSet<(usize, u32)>,
    /// A warning about a torn last line that was cut, if there was one.
    pub warning: Option<String>,
}

impl SidecarWriter {
    /// Opens the sidecar of `records`. With `resume`, reads it (cutting a torn last line, or
    /// adding a missing newline) and remembers its `(grasp, trial)` pairs; without, refuses a
    /// non-empty sidecar (it belongs to records that are gone). `regular` says whether the
    /// records are a regular file (or will be one); otherwise nothing is written.
    pub fn open(records: &Path, resume: bool, regular: bool) -> Result<Self> {
        let mut w = Self { path: None, file: None, written: BTreeSet::new(), warning: None };
        if !regular {
            return Ok(w);
        }
        let path = sidecar_path(records);
        if let Some(bytes) = read_if_exists(&path, Kind::Records)? {
            let text = String::from_utf8_lossy(&bytes);
            if !resume && !text.trim().is_empty() {
                return Err(BadInput(format!(
                    "{}: holds trajectories of an earlier run, but {} has no records; remove it, or pass --resume",
                    path.display(),
                    records.display()
                ))
                .into());
            }
            let parsed =
                parse_trajectories(&text).with_context(|| format!("{}: bad trajectories file", path.display()))?;
            let mut file =
                OpenOptions::new().append(true).open(&path).with_context(|| format!("opening {}", path.display()))?;
            if parsed.valid_len < bytes.len() {
                // Cut the torn line so that the next trajectory starts on a line of its own.
                file.set_len(parsed.valid_len as u64).with_context(|| format!("truncating {}", path.display()))?;
            }
            if parsed.missing_newline {
                file.write_all(b"\n").with_context(|| format!("writing {}", path.display()))?;
            }
            if let Some(issue) = &parsed.truncated_tail {
                w.warning = Some(format!("{}: line {}: {}", path.display(), issue.line, issue.message));
            }
            w.written = parsed.trajectories.iter().map(Trajectory::key).collect();
            w.file = Some(file);
        }
        w.path = Some(path);
        Ok(w)
    }

    /// The sidecar's path (`None` when trajectories are dropped).
    pub fn path(&self) -> Option<&Path> {
        self.path.as_deref()
    }

    /// Appends a trajectory (one write of the line and its newline, then a sync). Returns
    /// `false` for a `(grasp, trial)` already written, and when trajectories are dropped.
    pub fn append(&mut self, traj: &Trajectory) -> Result<bool> {
        let Some(path) = &self.path else { return Ok(false) };
        if self.written.contains(&traj.key()) {
            return Ok(false);
        }
        let file = match &mut self.file {
            Some(f) => f,
            None => self.file.insert(
                OpenOptions::new()
                    .create(true)
                    .append(true)
                    .open(path)
                    .with_context(|| format!("creating {}", path.display()))?,
            ),
        };
        let mut line = traj.to_json_line();
        line.push('\n');
        file.write_all(line.as_bytes()).with_context(|| format!("writing {}", path.display()))?;
        file.sync_data().with_context(|| format!("syncing {}", path.display()))?;
        self.written.insert(traj.key());
        Ok(true)
    }
}

#[cfg(test)]
mod tests {
    use gtpfa::episode::PoseRecord;
    use gtpfa::trajectory::{TRAJECTORY_SCHEMA, TrajectoryFrame};

    use super::*;

    fn traj(trial: u32) -> Trajectory {
        Trajectory {
            schema: TRAJECTORY_SCHEMA,
            task: "pick-cube".into(),
            grasp_index: 1,
            trial,
            seed: 3,
            hz: 10.0,
            frames: vec![TrajectoryFrame {
                step: 0,
                t: 0.0,
                object: PoseRecord::IDENTITY,
                tcp: PoseRecord::IDENTITY,
                opening: 0.08,
            }],
        }
    }

    #[test]
    fn sidecar_is_the_stem_plus_traj_jsonl() {
        assert_eq!(sidecar_path(Path::new("runs/pick.jsonl")), Path::new("runs/pick.traj.jsonl"));
        assert_eq!(sidecar_path(Path::new("pick")), Path::new("pick.traj.jsonl"));
        assert_eq!(sidecar_path(Path::new("/a/b.c.jsonl")), Path::new("/a/b.c.traj.jsonl"));
    }

    #[test]
    fn written_once_torn_tail_cut_on_resume_and_stale_file_refused() {
        let dir = tempfile::tempdir().unwrap();
        let records = dir.path().join("r.jsonl");
        assert!(read_sidecar(&records).unwrap().is_none());
        let mut w = SidecarWriter::open(&records, false, true).unwrap();
        assert!(!sidecar_path(&records).exists(), "no file before the first trajectory");
        assert!(w.append(&traj(0)).unwrap());
        assert!(!w.append(&traj(0)).unwrap(), "a duplicate is not written");
        assert!(w.append(&traj(1)).unwrap());
        drop(w);
        let side = sidecar_path(&records);
        let good = std::fs::read_to_string(&side).unwrap();
        let torn = traj(2).to_json_line();
        std::fs::write(&side, format!("{good}{}", &torn[..torn.len() / 2])).unwrap();
        let e = SidecarWriter::open(&records, false, true).unwrap_err().to_string();
        assert!(e.contains("earlier run") && e.contains("--resume"), "{e}");
        let mut w = SidecarWriter::open(&records, true, true).unwrap();
        assert!(w.warning.as_deref().unwrap().contains("line 3"), "{:?}", w.warning);
        assert_eq!(std::fs::read_to_string(&side).unwrap(), good, "torn line cut");
        assert!(!w.append(&traj(1)).unwrap());
        assert!(w.append(&traj(2)).unwrap());
        let f = read_sidecar(&records).unwrap().unwrap();
        assert_eq!(f.trajectories.iter().map(|t| t.trial).collect::<Vec<_>>(), [0, 1, 2]);
        assert!(f.truncated_tail.is_none());
        // A broken middle line names the file and the line.
        std::fs::write(&side, format!("{}\n{good}", &torn[..10])).unwrap();
        let e = format!("{:#}", read_sidecar(&records).unwrap_err());
        assert!(e.contains("r.traj.jsonl") && e.contains("line 1"), "{e}");
        // Not a regular file: nothing is written.
        let mut w = SidecarWriter::open(Path::new("/dev/null"), false, false).unwrap();
        assert!(!w.append(&traj(0)).unwrap() && w.path().is_none());
    }
}
