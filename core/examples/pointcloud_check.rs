//! Runs gtpfa's point-cloud rules on `.npy` inputs and writes the decisions, for comparisons with
//! the GraspNet tools (`scripts/peer_graspnet.py`).
//!
//! ```text
//! pointcloud_check --rule eval|model-free|voxel --points P.npy [--grasps G.npy] --out OUT.npy
//!                  [--crop C.npy] [--voxel 0.005] [--cell 0.015] [--empty-thresh N] [--repeat R]
//!                  [--threads N]
//! ```
//!
//! With the `parallel` feature (a default) the grasps are checked on `--threads` threads (default:
//! `RAYON_NUM_THREADS`, else one per core); `--threads 1` is the single-threaded rule.
//!
//! - `P.npy`: `(N, 3)` float32 points.
//! - `G.npy`: `(M, 10)` float32 grasps: quaternion `x y z w`, translation `x y z`, width, depth,
//!   height (the quaternion in gtpfa's grasp frame: z approach, y closing).
//! - `C.npy`: `(2, 3)` float64 crop box (open faces), evaluation rule only.
//! - `OUT.npy`: `(M, 12)` float64 per grasp: collision, empty, counts left, right, bottom,
//!   shifting, inner, ious global, left, right, bottom, shifting (NaN for the evaluation rule);
//!   for `--rule voxel`, the `(K, 3)` float64 downsampled points.
//!
//! Prints one JSON line with the sizes and the best build and check times over `--repeat` runs.

use std::fs::File;
use std::io::{BufReader, BufWriter};
use std::process::ExitCode;
use std::time::Instant;

use gtpfa::grasp::Grasp;
use gtpfa::math::{Pose, Quat, Vec3};
use gtpfa::pointcloud::{
    CropBox, DEFAULT_CELL_SIZE, EvalParams, ModelFreeDetector, ModelFreeParams, PointCloudIndex, PointCloudVerdict,
    check_graspnet_eval, voxel_downsample,
};
use npyz::WriterBuilder;

type AnyResult<T> = Result<T, Box<dyn std::error::Error>>;

fn read_npy<T: npyz::Deserialize>(path: &str, cols: u64) -> AnyResult<(Vec<T>, usize)> {
    let npy = npyz::NpyFile::new(BufReader::new(File::open(path).map_err(|e| format!("{path}: {e}"))?))?;
    let shape = npy.shape().to_vec();
    if shape.len() != 2 || shape[1] != cols {
        return Err(format!("{path}: expected shape (n, {cols}), got {shape:?}").into());
    }
    if npy.order() != npyz::Order::C {
        return Err(format!("{path}: expected C order").into());
    }
    Ok((npy.into_vec::<T>()?, shape[0] as usize))
}

fn write_npy(path: &str, rows: usize, cols: usize, data: &[f64]) -> AnyResult<()> {
    let mut out = BufWriter::new(File::create(path).map_err(|e| format!("{path}: {e}"))?);
    let mut w =
        npyz::WriteOptions::new().default_dtype().shape(&[rows as u64, cols as u64]).writer(&mut out).begin_nd()?;
    w.extend(data.iter().copied())?;
    w.finish()?;
    Ok(())
}

fn verdict_row(v: &PointCloudVerdict) -> [f64; 12] {
    let c = v.counts;
    let i = v.ious.map_or([f64::NAN; 5], |i| [i.global, i.left, i.right, i.bottom, i.shifting]);
    [
        f64::from(u8::from(v.collision)),
        f64::from(u8::from(v.empty)),
        f64::from(c.left),
        f64::from(c.right),
        f64::from(c.bottom),
        f64::from(c.shifting),
        f64::from(c.inner),
        i[0],
        i[1],
        i[2],
        i[3],
        i[4],
    ]
}

struct Args {
    rule: String,
    points: String,
    grasps: Option<String>,
    out: String,
    crop: Option<String>,
    voxel: f64,
    cell: f64,
    empty_thresh: u32,
    repeat: usize,
    threads: Option<usize>,
}

fn parse_args() -> AnyResult<Args> {
    let mut a = Args {
        rule: String::new(),
        points: String::new(),
        grasps: None,
        out: String::new(),
        crop: None,
        voxel: 0.005,
        cell: DEFAULT_CELL_SIZE,
        empty_thresh: 10,
        repeat: 1,
        threads: None,
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().ok_or_else(|| format!("{flag} needs a value"));
        match flag.as_str() {
            "--rule" => a.rule = value()?,
            "--points" => a.points = value()?,
            "--grasps" => a.grasps = Some(value()?),
            "--out" => a.out = value()?,
            "--crop" => a.crop = Some(value()?),
            "--voxel" => a.voxel = value()?.parse()?,
            "--cell" => a.cell = value()?.parse()?,
            "--empty-thresh" => a.empty_thresh = value()?.parse()?,
            "--repeat" => a.repeat = value()?.parse::<usize>()?.max(1),
            "--threads" => a.threads = Some(value()?.parse::<usize>()?.max(1)),
            other => return Err(format!("unknown argument {other}").into()),
        }
    }
    if a.rule.is_empty() || a.points.is_empty() || a.out.is_empty() {
        return Err("--rule, --points and --out are required".into());
    }
    Ok(a)
}

fn load_grasps(path: &str) -> AnyResult<Vec<Grasp>> {
    let (g, m) = read_npy::<f32>(path, 10)?;
    Ok((0..m)
        .map(|i| {
            let r = &g[i * 10..i * 10 + 10];
            let pose = Pose::from_parts(Vec3::new(r[4], r[5], r[6]), Quat::from_xyzw(r[0], r[1], r[2], r[3]));
            Grasp { width: r[7], depth: r[8], height: r[9], ..Grasp::new(pose, r[7]) }
        })
        .collect())
}

/// Sets the number of threads the checks run on; returns how many they use.
#[cfg(feature = "parallel")]
fn set_threads(threads: Option<usize>) -> AnyResult<usize> {
    if let Some(n) = threads {
        rayon::ThreadPoolBuilder::new().num_threads(n).build_global()?;
    }
    Ok(rayon::current_num_threads())
}

#[cfg(not(feature = "parallel"))]
fn set_threads(_threads: Option<usize>) -> AnyResult<usize> {
    Ok(1)
}

fn run() -> AnyResult<()> {
    let args = parse_args()?;
    let threads = set_threads(args.threads)?;
    let (raw, n) = read_npy::<f32>(&args.points, 3)?;
    let points: Vec<Vec3> = raw.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect();
    let grasps = match &args.grasps {
        Some(p) => load_grasps(p)?,
        None => Vec::new(),
    };
    let mut best_build = f64::INFINITY;
    let mut best_check = f64::INFINITY;
    let mut rows: Vec<f64> = Vec::new();
    let mut n_rows = 0;
    let mut cols = 12;
    for _ in 0..args.repeat {
        let t0 = Instant::now();
        let verdicts = match args.rule.as_str() {
            "eval" => {
                let crop = match &args.crop {
                    Some(p) => {
                        let (c, _) = read_npy::<f64>(p, 3)?;
                        Some(CropBox { min: [c[0], c[1], c[2]].into(), max: [c[3], c[4], c[5]].into() })
                    }
                    None => None,
                };
                // The crop as graspnetAPI applies it: before the checks.
                let index = match &crop {
                    Some(c) => PointCloudIndex::within(&points, args.cell, c)?,
                    None => PointCloudIndex::new(&points, args.cell)?,
                };
                best_build = best_build.min(t0.elapsed().as_secs_f64());
                let t1 = Instant::now();
                let params = EvalParams { empty_thresh: args.empty_thresh, crop, ..EvalParams::default() };
                let v = check_graspnet_eval(&index, &grasps, &params)?;
                best_check = best_check.min(t1.elapsed().as_secs_f64());
                v
            }
            "model-free" => {
                let det = ModelFreeDetector::with_cell_size(&points, args.voxel, args.cell)?;
                best_build = best_build.min(t0.elapsed().as_secs_f64());
                let t1 = Instant::now();
                let v = det.detect(&grasps, &ModelFreeParams::default())?;
                best_check = best_check.min(t1.elapsed().as_secs_f64());
                v
            }
            "voxel" => {
                let down = voxel_downsample(&points, args.voxel)?;
                best_build = best_build.min(t0.elapsed().as_secs_f64());
                best_check = 0.0;
                rows = down.iter().flat_map(|p| p.to_array()).collect();
                n_rows = down.len();
                cols = 3;
                continue;
            }
            other => return Err(format!("unknown rule {other} (eval, model-free, voxel)").into()),
        };
        rows = verdicts.iter().flat_map(verdict_row).collect();
        n_rows = verdicts.len();
    }
    write_npy(&args.out, n_rows, cols, &rows)?;
    println!(
        "{{\"rule\": \"{}\", \"points\": {n}, \"grasps\": {}, \"rows\": {n_rows}, \"build_s\": {best_build:.6}, \"check_s\": {best_check:.6}, \"repeat\": {}, \"threads\": {threads}}}",
        args.rule,
        grasps.len(),
        args.repeat
    );
    Ok(())
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("pointcloud_check: {e}");
            ExitCode::FAILURE
        }
    }
}
