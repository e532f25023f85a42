//! Expert demonstrations the worker writes (`demo_out`): one `g<row>-t<trial>.npz` per
//! scripted episode, with the post-grasp input rows, the expert's actions and the outcome.

use std::path::{Path, PathBuf};

use anyhow::Result;
use gtpfa::episode::EpisodeRecord;
use gtpfa::io::ndarray::NdArray;
use gtpfa::io::npz::{NpyValue, Npz};
use gtpfa::policy::train::Sample;

use crate::inputs::{self, BadInput};

/// One demonstration.
#[derive(Clone, Debug, PartialEq)]
pub struct Demo {
    /// Row of the batch it was collected in.
    pub row: usize,
    /// Trial.
    pub trial: u32,
    /// Scene seed.
    pub seed: u64,
    /// The expert reached the goal and ended there.
    pub success_at_end: bool,
    /// Input rows, one per control step.
    pub inputs: Vec<Vec<f32>>,
    /// The expert's actions, one per control step.
    pub actions: Vec<Vec<f32>>,
}

/// The file of a trial's demonstration in `dir`.
pub fn demo_path(dir: &Path, row: usize, trial: u32) -> PathBuf {
    dir.join(format!("g{row:05}-t{trial:04}.npz"))
}

fn member(path: &Path, npz: &Npz<'_>, name: &str) -> Result<NdArray> {
    let bad = |why: String| BadInput(format!("{}: member `{name}`: {why}", path.display()));
    match npz.array(name) {
        None => Err(bad("missing".into()).into()),
        Some(Err(e)) => Err(bad(e.to_string()).into()),
        Some(Ok(NpyValue::Numeric(a))) => Ok(a),
        Some(Ok(NpyValue::Objects(..))) => Err(bad("an object array; expected numbers".into()).into()),
    }
}

fn matrix(path: &Path, a: &NdArray, name: &str, cols: Option<usize>) -> Result<Vec<Vec<f32>>> {
    let [n, d] = a.shape[..] else {
        return Err(
            BadInput(format!("{}: `{name}` has shape {}, expected (T, D)", path.display(), a.shape_text())).into()
        );
    };
    if d == 0 || cols.is_some_and(|c| c != d) {
        return Err(BadInput(format!(
            "{}: `{name}` has {d} columns, expected {}",
            path.display(),
            cols.map_or("at least one".into(), |c| c.to_string())
        ))
        .into());
    }
    #[allow(clippy::cast_possible_truncation)]
    let rows: Vec<Vec<f32>> = (0..n).map(|i| a.data[i * d..(i + 1) * d].iter().map(|&v| v as f32).collect()).collect();
    if let Some((i, k)) =
        rows.iter().enumerate().find_map(|(i, r)| r.iter().position(|v| !v.is_finite()).map(|k| (i, k)))
    {
        return Err(BadInput(format!("{}: `{name}` row {i} column {k} is not finite", path.display())).into());
    }
    Ok(rows)
}

fn scalar(path: &Path, npz: &Npz<'_>, name: &str) -> Result<f64> {
    let a = member(path, npz, name)?;
    a.data.first().copied().ok_or_else(|| BadInput(format!("{}: `{name}` is empty", path.display())).into())
}

/// Reads one demonstration file.
pub fn read_demo(path: &Path) -> Result<Demo> {
    let bytes = inputs::read(path, inputs::Kind::LoopState)?;
    let npz = Npz::parse(&bytes).map_err(|e| BadInput(format!("{}: {e}", path.display())))?;
    let x = member(path, &npz, "inputs")?;
    let inputs = matrix(path, &x, "inputs", None)?;
    let a = member(path, &npz, "actions")?;
    let actions = matrix(path, &a, "actions", None)?;
    if inputs.len() != actions.len() {
        return Err(
            BadInput(format!("{}: {} input rows but {} actions", path.display(), inputs.len(), actions.len())).into()
        );
    }
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    Ok(Demo {
        row: scalar(path, &npz, "grasp_index")? as usize,
        trial: scalar(path, &npz, "trial")? as u32,
        seed: scalar(path, &npz, "seed")? as u64,
        success_at_end: scalar(path, &npz, "success_at_end")? != 0.0,
        inputs,
        actions,
    })
}

/// What a folder of demonstrations gave.
#[derive(Debug, Default)]
pub struct DemoSet {
    /// The successful demonstrations, in (row, trial) order.
    pub demos: Vec<Demo>,
    /// Finished episodes whose expert did not succeed (left out).
    pub failed: usize,
    /// Finished episodes without a demonstration (the grasp phase did not hold the object).
    pub missing: usize,
}

/// The demonstrations of `records` in `dir`: each finished record's file, kept when the expert
/// succeeded at the end. Errors: a file that cannot be read, or one of another trial.
pub fn read_demos(dir: &Path, records: &[EpisodeRecord]) -> Result<DemoSet> {
    let mut recs: Vec<&EpisodeRecord> = records.iter().filter(|r| r.is_ok()).collect();
    recs.sort_by_key(|r| r.key());
    let mut set = DemoSet::default();
    for r in recs {
        let path = demo_path(dir, r.grasp_index, r.trial);
        if !path.exists() {
            set.missing += 1;
            continue;
        }
        let d = read_demo(&path)?;
        if (d.row, d.trial, d.seed) != (r.grasp_index, r.trial, r.seed) {
            return Err(BadInput(format!(
                "{}: holds row {} trial {} seed {}, but its record is row {} trial {} seed {}",
                path.display(),
                d.row,
                d.trial,
                d.seed,
                r.grasp_index,
                r.trial,
                r.seed
            ))
            .into());
        }
        if d.success_at_end && !d.inputs.is_empty() {
            set.demos.push(d);
        } else {
            set.failed += 1;
        }
    }
    Ok(set)
}

/// Training samples of demonstrations, each demonstration's rows with `weight(demo)`.
pub fn samples(demos: &[Demo], weight: impl Fn(&Demo) -> f32) -> Vec<Sample> {
    demos
        .iter()
        .flat_map(|d| {
            let w = weight(d);
            d.inputs.iter().zip(&d.actions).map(move |(x, a)| Sample { input: x.clone(), action: a.clone(), weight: w })
        })
        .collect()
}
