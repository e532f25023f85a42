//! A loop folder's stage outputs: read what an earlier run wrote, else compute and write it;
//! and the one-line-per-stage progress.

use std::path::Path;
use std::time::Instant;

use anyhow::Result;
use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::inputs;

/// Reads a JSON file written by an earlier run, if it is there.
pub fn read_json<T: DeserializeOwned>(path: &Path) -> Result<Option<T>> {
    match inputs::read_if_exists(path, inputs::Kind::LoopState)? {
        Some(bytes) => serde_json::from_slice(gtpfa::io::strip_bom_bytes(&bytes)).map(Some).map_err(|e| {
            inputs::BadInput(format!("{}: not what an earlier `gtpfa loop` wrote: {e}", path.display())).into()
        }),
        None => Ok(None),
    }
}

/// Writes pretty-printed JSON atomically.
pub fn write_json(path: &Path, value: &impl Serialize) -> Result<()> {
    crate::output::write_file(path, serde_json::to_string_pretty(value)?.as_bytes())
}

/// The stage output at `path` if an earlier run wrote it (and `valid` accepts it), else
/// `compute`d and written there as pretty JSON. The flag says whether it was on disk.
pub fn cached<T: Serialize + DeserializeOwned>(
    path: &Path,
    valid: impl FnOnce(&T) -> bool,
    compute: impl FnOnce() -> Result<T>,
) -> Result<(T, bool)> {
    cached_as(path, valid, compute, |v| Ok(serde_json::to_string_pretty(v)?.into_bytes()))
}

/// [`cached`] with the file's bytes made by `encode` (e.g. compact JSON for large stages).
pub fn cached_as<T: Serialize + DeserializeOwned>(
    path: &Path,
    valid: impl FnOnce(&T) -> bool,
    compute: impl FnOnce() -> Result<T>,
    encode: impl FnOnce(&T) -> Result<Vec<u8>>,
) -> Result<(T, bool)> {
    match read_json::<T>(path)? {
        Some(v) if valid(&v) => Ok((v, true)),
        _ => {
            let v = compute()?;
            crate::output::write_file(path, &encode(&v)?)?;
            Ok((v, false))
        }
    }
}

/// Creates the folder `dir` and records its settings in `dir/name`; a folder made with other
/// settings is refused, naming what differs (a rerun with the same ones resumes).
pub fn claim_folder<T: Serialize + DeserializeOwned + PartialEq>(dir: &Path, name: &str, config: &T) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| inputs::BadInput(format!("{}: cannot create: {e}", dir.display())))?;
    let path = dir.join(name);
    match read_json::<T>(&path)? {
        Some(old) if old != *config => inputs::bad(format!(
            "{} was made with other settings ({}); rerun with the same arguments or use another --out",
            dir.display(),
            super::config_diff(&serde_json::to_value(&old)?, &serde_json::to_value(config)?)
        )),
        Some(_) => Ok(()),
        None => write_json(&path, config),
    }
}

/// Prints one progress line per stage and keeps the timings.
#[derive(Debug)]
pub struct Stages {
    n: usize,
    total: usize,
    t: Instant,
    /// (stage, seconds) of the stages that ended.
    pub timings: Vec<(String, f64)>,
}

impl Stages {
    /// `total` stages to come.
    pub fn new(total: usize) -> Self {
        Self { n: 0, total, t: Instant::now(), timings: Vec::new() }
    }

    /// A stage starts.
    pub fn begin(&mut self, what: &str) {
        self.n += 1;
        self.t = Instant::now();
        eprintln!("[{}/{}] {what}", self.n, self.total);
    }

    /// The stage ends with `result`.
    pub fn end(&mut self, what: &str, result: &str) {
        let s = self.t.elapsed().as_secs_f64();
        eprintln!("      {result} ({s:.1} s)");
        self.timings.push((what.into(), s));
    }
}
