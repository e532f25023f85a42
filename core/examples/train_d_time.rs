//! Times the training of the failure-attribution discriminator D (candle, CPU) on a seeded
//! synthetic data set and writes that data set, D's initial weights and the train/validation
//! split as `.npy` files, so that `scripts/peer_torch_d.py` can train the same network in PyTorch
//! on exactly the same inputs (`scripts/bench-train.sh` runs both).
//!
//! ```text
//! train_d_time [--rows 20000] [--epochs 80] [--batch 1024] [--lr 3e-4] [--seed 0] [--out DIR]
//! ```
//!
//! The data set: three tasks (plus the unknown-task slot), D's four input groups with their real
//! widths (task 4, state 21, grasp 12, ξ 16), and a class drawn per row with prior G1 0.2,
//! G2 0.3, P 0.5. The evidence for each class is partly nonlinear (G1: the radius of three grasp
//! features; G2: binary drop/slip flags and a slip magnitude; P: a goal error whose sign depends
//! on the task), on top of unit Gaussian noise, and 10 % of the labels are flipped at random, so
//! the classes overlap and a linear model does not separate them.
//!
//! Files under `DIR` (default `target/bench-train`): `task.npy`, `state.npy`, `grasp.npy`,
//! `xi.npy` (`N × d` float32), `targets.npy` (`N × 3` float32 one-hot), `train_idx.npy` and
//! `val_idx.npy` (int64, the split `train_discriminator` uses), `init.<layer>.weight.npy` and
//! `init.<layer>.bias.npy` (float32, the initial weights it starts from) and `meta.json`.
//!
//! The timing covers the call of `train_discriminator` only: normaliser fit, initialisation,
//! the epochs (class-weighted sampling, batching, forward, backward, Adam) and the per-epoch
//! validation. Generating and writing the data are not timed. Prints one JSON line with the wall
//! time in milliseconds, the final training and validation loss, the validation accuracy and the
//! number of threads candle's matrix products use (`RAYON_NUM_THREADS`, else all cores).

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use gtpfa::attribution::features::{DFeatures, GRASP_DIM, STATE_DIM, XI_DIM};
use gtpfa::attribution::nn::{Discriminator, DiscriminatorConfig};
use gtpfa::attribution::train::{TrainConfig, split_indices, train_discriminator};
use gtpfa::attribution::{Mode, ModeProbs};
use npyz::WriterBuilder;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

type AnyResult<T> = Result<T, Box<dyn std::error::Error>>;

const TASKS: [&str; 3] = ["pull-cube-tool", "poke-cube", "lift-peg-upright"];

struct Args {
    rows: usize,
    epochs: usize,
    batch: usize,
    lr: f64,
    seed: u64,
    out: PathBuf,
}

fn parse_args() -> AnyResult<Args> {
    let mut a = Args { rows: 20_000, epochs: 80, batch: 1024, lr: 3e-4, seed: 0, out: "target/bench-train".into() };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().ok_or_else(|| format!("{flag} needs a value"));
        let bad = |v: &str, e: &dyn std::fmt::Display| format!("{flag} {v}: {e}");
        match flag.as_str() {
            "--rows" => {
                let v = value()?;
                a.rows = v.parse().map_err(|e| bad(&v, &e))?;
            }
            "--epochs" => {
                let v = value()?;
                a.epochs = v.parse().map_err(|e| bad(&v, &e))?;
            }
            "--batch" => {
                let v = value()?;
                a.batch = v.parse().map_err(|e| bad(&v, &e))?;
            }
            "--lr" => {
                let v = value()?;
                a.lr = v.parse().map_err(|e| bad(&v, &e))?;
            }
            "--seed" => {
                let v = value()?;
                a.seed = v.parse().map_err(|e| bad(&v, &e))?;
            }
            "--out" => a.out = value()?.into(),
            "-h" | "--help" => {
                return Err(
                    "usage: train_d_time [--rows N] [--epochs E] [--batch B] [--lr LR] [--seed S] [--out DIR]".into()
                );
            }
            other => return Err(format!("unknown argument `{other}` (see --help)").into()),
        }
    }
    if a.rows < 10 {
        return Err(format!("--rows {}: need at least 10 rows", a.rows).into());
    }
    Ok(a)
}

/// A standard normal draw (Box–Muller).
fn normal(rng: &mut ChaCha8Rng) -> f32 {
    let u1: f64 = rng.random::<f64>().max(1e-12);
    let u2: f64 = rng.random::<f64>();
    #[allow(clippy::cast_possible_truncation)]
    let z = ((-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()) as f32;
    z
}

fn bernoulli(rng: &mut ChaCha8Rng, p: f32) -> f32 {
    if rng.random::<f32>() < p { 1.0 } else { 0.0 }
}

/// The synthetic data set (see the top of the file).
fn synthetic(n: usize, seed: u64) -> (Vec<DFeatures>, Vec<ModeProbs>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xd_7a1a);
    let mut rows = Vec::with_capacity(n);
    let mut targets = Vec::with_capacity(n);
    for _ in 0..n {
        let u: f32 = rng.random();
        let class = if u < 0.2 {
            Mode::G1
        } else if u < 0.5 {
            Mode::G2
        } else {
            Mode::P
        };
        let task_id = rng.random_range(0..TASKS.len());
        let mut task = vec![0.0; TASKS.len() + 1];
        task[task_id] = 1.0;
        let mut state: Vec<f32> = (0..STATE_DIM).map(|_| normal(&mut rng)).collect();
        let mut grasp: Vec<f32> = (0..GRASP_DIM).map(|_| normal(&mut rng)).collect();
        let mut xi: Vec<f32> = (0..XI_DIM).map(|_| normal(&mut rng)).collect();
        // G1: grasp features 1..4 on a wider shell (a radial, not a linear, signal).
        if class == Mode::G1 {
            for v in &mut grasp[1..4] {
                *v *= 1.8;
            }
        }
        // G2: drop and slip flags, a larger slip.
        let g2 = class == Mode::G2;
        xi[1] = bernoulli(&mut rng, if g2 { 0.6 } else { 0.15 });
        xi[2] = bernoulli(&mut rng, if g2 { 0.5 } else { 0.2 });
        xi[3] = normal(&mut rng).abs() * if g2 { 0.03 } else { 0.01 };
        // P: the goal error moves up for task 0 and down for the others (a task interaction).
        if class == Mode::P {
            state[12] += if task_id == 0 { 1.5 } else { -1.5 };
        }
        xi[0] = bernoulli(&mut rng, 0.9);
        // Label noise.
        let label = if rng.random::<f32>() < 0.1 { Mode::ALL[rng.random_range(0..3)] } else { class };
        rows.push(DFeatures { task, state, grasp, xi });
        targets.push(label.one_hot());
    }
    (rows, targets)
}

fn write_npy_f32(path: &Path, shape: &[usize], data: &[f32]) -> AnyResult<()> {
    let shape: Vec<u64> = shape.iter().map(|&s| s as u64).collect();
    let mut out = BufWriter::new(File::create(path).map_err(|e| format!("{}: {e}", path.display()))?);
    let mut w = npyz::WriteOptions::new().default_dtype().shape(&shape).writer(&mut out).begin_nd()?;
    w.extend(data.iter().copied())?;
    w.finish()?;
    Ok(())
}

fn write_npy_i64(path: &Path, data: &[usize]) -> AnyResult<()> {
    let mut out = BufWriter::new(File::create(path).map_err(|e| format!("{}: {e}", path.display()))?);
    let mut w = npyz::WriteOptions::new().default_dtype().shape(&[data.len() as u64]).writer(&mut out).begin_nd()?;
    w.extend(data.iter().map(|&i| i as i64))?;
    w.finish()?;
    Ok(())
}

fn write_data(a: &Args, rows: &[DFeatures], targets: &[ModeProbs], cfg: &TrainConfig) -> AnyResult<()> {
    std::fs::create_dir_all(&a.out).map_err(|e| format!("{}: cannot create: {e}", a.out.display()))?;
    let n = rows.len();
    for (g, name) in ["task", "state", "grasp", "xi"].iter().enumerate() {
        let d = rows[0].groups()[g].len();
        let flat: Vec<f32> = rows.iter().flat_map(|r| r.groups()[g].iter().copied()).collect();
        write_npy_f32(&a.out.join(format!("{name}.npy")), &[n, d], &flat)?;
    }
    let flat: Vec<f32> = targets.iter().flatten().copied().collect();
    write_npy_f32(&a.out.join("targets.npy"), &[n, 3], &flat)?;
    let (train, val) = split_indices(n, cfg.val_fraction, cfg.seed);
    write_npy_i64(&a.out.join("train_idx.npy"), &train)?;
    write_npy_i64(&a.out.join("val_idx.npy"), &val)?;
    // The initial weights train_discriminator starts from: the same seeded init (the
    // normalisers, fitted later, do not enter it).
    let vocab: Vec<String> = TASKS.iter().map(|s| (*s).to_string()).collect();
    let init = Discriminator::init(DiscriminatorConfig::new(vocab), cfg.seed)?;
    let tensors = candle_core::safetensors::load_buffer(&init.to_safetensors()?, &candle_core::Device::Cpu)?;
    for (name, t) in &tensors {
        let dims = t.dims().to_vec();
        let flat: Vec<f32> = t.flatten_all()?.to_vec1()?;
        write_npy_f32(&a.out.join(format!("init.{name}.npy")), &dims, &flat)?;
    }
    let meta = serde_json::json!({
        "rows": n, "epochs": cfg.epochs, "batch": cfg.batch_size, "lr": cfg.lr,
        "val_fraction": cfg.val_fraction, "seed": cfg.seed,
        "layers": tensors.keys().collect::<Vec<_>>(),
    });
    std::fs::write(a.out.join("meta.json"), serde_json::to_string_pretty(&meta)?)
        .map_err(|e| format!("{}: {e}", a.out.join("meta.json").display()))?;
    Ok(())
}

fn run() -> AnyResult<()> {
    let a = parse_args()?;
    let cfg = TrainConfig { epochs: a.epochs, batch_size: a.batch, lr: a.lr, val_fraction: 0.2, seed: a.seed };
    let (rows, targets) = synthetic(a.rows, a.seed);
    write_data(&a, &rows, &targets, &cfg)?;
    let vocab: Vec<String> = TASKS.iter().map(|s| (*s).to_string()).collect();
    let start = Instant::now();
    let (_d, hist) = train_discriminator(&rows, &targets, vocab, &cfg)?;
    let ms = start.elapsed().as_secs_f64() * 1e3;
    let last = |v: &[f32]| v.last().copied().unwrap_or(f32::NAN);
    println!(
        "{}",
        serde_json::json!({
            "impl": "candle",
            "rows": a.rows,
            "epochs": a.epochs,
            "batch": a.batch,
            "lr": a.lr,
            "threads": candle_core::utils::get_num_threads(),
            "train_ms": ms,
            "first_train_loss": hist.train_loss.first().copied().unwrap_or(f32::NAN),
            "final_train_loss": last(&hist.train_loss),
            "final_val_loss": last(&hist.val_loss),
            "final_val_accuracy": last(&hist.val_accuracy),
            "data": a.out.display().to_string(),
        })
    );
    Ok(())
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("train_d_time: {e}");
            ExitCode::FAILURE
        }
    }
}
