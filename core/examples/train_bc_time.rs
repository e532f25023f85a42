//! Times the training of the behaviour-cloning policy (candle, CPU) on a seeded synthetic
//! demonstration set and writes that set, the policy's initial weights and normalisers and the
//! exact batch order the trainer uses, so that `scripts/peer_torch_bc.py` can train the same
//! network in PyTorch on the same inputs in the same order (`scripts/bench-train.sh --model bc`
//! runs both).
//!
//! ```text
//! train_bc_time [--rows 8000] [--inputs 58] [--epochs 30] [--batch 256] [--lr 1e-3] [--seed 0] [--out DIR]
//! ```
//!
//! The data set: `rows` input rows of `inputs` values (unit Gaussian, a few columns scaled and
//! shifted as a flat state observation is), 8 actions (7 smooth nonlinear functions of the
//! inputs plus noise, then a gripper command in {−1, 1}), and a weight per row in {1, 0.5}
//! (a quarter of the rows at 0.5, as demonstrations from planner-blamed starts carry `w_P`).
//! The network is the default policy: input → 256 → 256 → 8, ReLU.
//!
//! Two timings, both of the training call only (no data generation or file writing):
//! - `train_policy` (from scratch: normaliser fit, seeded init, the epochs);
//! - `fine_tune` from the initial policy written to DIR (its normalisers and weights are
//!   exactly what `train_policy` fits and initialises, so both runs give the same history;
//!   the JSON says whether they did).
//!
//! Files under `DIR` (default `target/bench-train/bc`): `inputs.npy` (`N × d` float32),
//! `actions.npy` (`N × 8`), `weights.npy` (`N`), `epoch_rows.npy` (`epochs × n_train` int64: the
//! sample rows of each epoch in batch order, as the trainer draws them), `init.json` and
//! `init.safetensors` (the policy's files), `init.<layer>.{weight,bias}.npy` (the same weights
//! as NumPy arrays) and `meta.json` (sizes, settings, the normalisers). Prints one JSON line.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use gtpfa::attribution::features::Normaliser;
use gtpfa::attribution::train::TrainConfig;
use gtpfa::policy::net::{Policy, PolicyConfig};
use gtpfa::policy::train::{BcSettings, Sample, fine_tune, train_policy};
use npyz::WriterBuilder;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

type AnyResult<T> = Result<T, Box<dyn std::error::Error>>;

const ACTIONS: usize = 8;

struct Args {
    rows: usize,
    inputs: usize,
    epochs: usize,
    batch: usize,
    lr: f64,
    seed: u64,
    out: PathBuf,
}

fn parse_args() -> AnyResult<Args> {
    let mut a =
        Args { rows: 8000, inputs: 58, epochs: 30, batch: 256, lr: 1e-3, seed: 0, out: "target/bench-train/bc".into() };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().ok_or_else(|| format!("{flag} needs a value"));
        let bad = |v: &str, e: &dyn std::fmt::Display| format!("{flag} {v}: {e}");
        match flag.as_str() {
            "--rows" => {
                let v = value()?;
                a.rows = v.parse().map_err(|e| bad(&v, &e))?;
            }
            "--inputs" => {
                let v = value()?;
                a.inputs = v.parse().map_err(|e| bad(&v, &e))?;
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
                return Err("usage: train_bc_time [--rows N] [--inputs D] [--epochs E] [--batch B] [--lr LR] \
                            [--seed S] [--out DIR]"
                    .into());
            }
            other => return Err(format!("unknown argument `{other}` (see --help)").into()),
        }
    }
    if a.rows < 2 || a.inputs < 4 || a.epochs == 0 || a.batch == 0 {
        return Err("need --rows ≥ 2, --inputs ≥ 4, positive --epochs and --batch".into());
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

/// The synthetic demonstration set (see the top of the file).
fn synthetic(n: usize, d: usize, seed: u64) -> Vec<Sample> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xbc_da7a);
    // A fixed random projection per arm joint; columns of different scales and offsets.
    let proj: Vec<Vec<f32>> =
        (0..ACTIONS - 1).map(|_| (0..d).map(|_| normal(&mut rng) / (d as f32).sqrt()).collect()).collect();
    let scale: Vec<f32> = (0..d).map(|k| if k % 5 == 0 { 10.0 } else { 1.0 }).collect();
    let shift: Vec<f32> = (0..d).map(|k| if k % 7 == 0 { 0.5 } else { 0.0 }).collect();
    (0..n)
        .map(|_| {
            let z: Vec<f32> = (0..d).map(|_| normal(&mut rng)).collect();
            let mut action: Vec<f32> = proj
                .iter()
                .enumerate()
                .map(|(j, p)| {
                    let s: f32 = p.iter().zip(&z).map(|(a, b)| a * b).sum();
                    0.05 * (s + 0.5 * z[j] * z[j + 1]).tanh() + 0.005 * normal(&mut rng)
                })
                .collect();
            action.push(if z[0] + 0.3 * z[1] > 0.0 { 1.0 } else { -1.0 });
            let input = z.iter().zip(scale.iter().zip(&shift)).map(|(v, (s, m))| v * s + m).collect();
            let weight = if rng.random::<f32>() < 0.25 { 0.5 } else { 1.0 };
            Sample { input, action, weight }
        })
        .collect()
}

/// The trainer's shuffle (Fisher–Yates from the back), to write its batch order.
fn shuffle(v: &mut [usize], rng: &mut ChaCha8Rng) {
    for i in (1..v.len()).rev() {
        let j = rng.random_range(0..=i);
        v.swap(i, j);
    }
}

/// The sample rows of each epoch in batch order, as `policy::train` draws them (no validation
/// split; every weight is positive here, so every row is kept).
fn epoch_rows(n: usize, cfg: &TrainConfig) -> Vec<usize> {
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed ^ 0xbc_5eed);
    let mut train: Vec<usize> = (0..n).collect();
    shuffle(&mut train, &mut rng);
    let mut pos: Vec<usize> = (0..n).collect();
    let mut out = Vec::with_capacity(n * cfg.epochs);
    for _ in 0..cfg.epochs {
        shuffle(&mut pos, &mut rng);
        out.extend(pos.iter().map(|&p| train[p]));
    }
    out
}

fn write_npy_f32(path: &Path, shape: &[usize], data: &[f32]) -> AnyResult<()> {
    let shape: Vec<u64> = shape.iter().map(|&s| s as u64).collect();
    let mut out = BufWriter::new(File::create(path).map_err(|e| format!("{}: {e}", path.display()))?);
    let mut w = npyz::WriteOptions::new().default_dtype().shape(&shape).writer(&mut out).begin_nd()?;
    w.extend(data.iter().copied())?;
    w.finish()?;
    Ok(())
}

fn write_npy_i64(path: &Path, shape: &[usize], data: &[usize]) -> AnyResult<()> {
    let shape: Vec<u64> = shape.iter().map(|&s| s as u64).collect();
    let mut out = BufWriter::new(File::create(path).map_err(|e| format!("{}: {e}", path.display()))?);
    let mut w = npyz::WriteOptions::new().default_dtype().shape(&shape).writer(&mut out).begin_nd()?;
    w.extend(data.iter().map(|&i| i as i64))?;
    w.finish()?;
    Ok(())
}

fn write(path: &Path, bytes: &[u8]) -> AnyResult<()> {
    std::fs::write(path, bytes).map_err(|e| format!("{}: {e}", path.display()).into())
}

fn write_data(a: &Args, samples: &[Sample], init: &Policy, cfg: &TrainConfig) -> AnyResult<()> {
    std::fs::create_dir_all(&a.out).map_err(|e| format!("{}: cannot create: {e}", a.out.display()))?;
    let n = samples.len();
    let flat: Vec<f32> = samples.iter().flat_map(|s| s.input.iter().copied()).collect();
    write_npy_f32(&a.out.join("inputs.npy"), &[n, a.inputs], &flat)?;
    let flat: Vec<f32> = samples.iter().flat_map(|s| s.action.iter().copied()).collect();
    write_npy_f32(&a.out.join("actions.npy"), &[n, ACTIONS], &flat)?;
    write_npy_f32(&a.out.join("weights.npy"), &[n], &samples.iter().map(|s| s.weight).collect::<Vec<_>>())?;
    write_npy_i64(&a.out.join("epoch_rows.npy"), &[cfg.epochs, n], &epoch_rows(n, cfg))?;
    let st = init.to_safetensors()?;
    write(&a.out.join("init.safetensors"), &st)?;
    write(&a.out.join("init.json"), init.config_json()?.as_bytes())?;
    let tensors = candle_core::safetensors::load_buffer(&st, &candle_core::Device::Cpu)?;
    for (name, t) in &tensors {
        let dims = t.dims().to_vec();
        let flat: Vec<f32> = t.flatten_all()?.to_vec1()?;
        write_npy_f32(&a.out.join(format!("init.{name}.npy")), &dims, &flat)?;
    }
    let pc = &init.config;
    let meta = serde_json::json!({
        "rows": n, "inputs": a.inputs, "actions": ACTIONS, "hidden": pc.hidden,
        "epochs": cfg.epochs, "batch": cfg.batch_size, "lr": cfg.lr, "seed": cfg.seed,
        "adam": {"beta1": 0.9, "beta2": 0.999, "eps": 1e-8, "weight_decay": 0.0},
        "layers": (0..=pc.hidden.len()).map(|i| format!("net.{i}")).collect::<Vec<_>>(),
        "input_norm": pc.input_norm, "action_norm": pc.action_norm,
    });
    write(&a.out.join("meta.json"), serde_json::to_string_pretty(&meta)?.as_bytes())
}

fn run() -> AnyResult<()> {
    let a = parse_args()?;
    let samples = synthetic(a.rows, a.inputs, a.seed);
    let mut s = BcSettings::new("bench", "Bench-v1", 50);
    s.train = TrainConfig { epochs: a.epochs, batch_size: a.batch, lr: a.lr, val_fraction: 0.0, seed: a.seed };
    // The policy train_policy starts from: normalisers fitted on the (all kept) samples, the
    // seeded init.
    let mut pc = PolicyConfig::new(&s.task, &s.env_id, a.inputs, ACTIONS, s.hidden.clone(), s.horizon);
    pc.input_norm = Normaliser::fit(&samples.iter().map(|r| r.input.clone()).collect::<Vec<_>>())?;
    pc.action_norm = Normaliser::fit(&samples.iter().map(|r| r.action.clone()).collect::<Vec<_>>())?;
    let init = Policy::init(pc, a.seed)?;
    write_data(&a, &samples, &init, &s.train)?;
    // Read the written policy back: fine-tuning starts from exactly the files torch reads.
    let json = std::fs::read_to_string(a.out.join("init.json"))?;
    let st = std::fs::read(a.out.join("init.safetensors"))?;
    let loaded = Policy::from_bytes(&json, &st)?;

    let start = Instant::now();
    let (_, hist_ft) = fine_tune(&loaded, &samples, &s.train)?;
    let ft_ms = start.elapsed().as_secs_f64() * 1e3;
    let start = Instant::now();
    let (_, hist) = train_policy(&samples, &s)?;
    let ms = start.elapsed().as_secs_f64() * 1e3;
    let last = |v: &[f32]| v.last().copied().unwrap_or(f32::NAN);
    println!(
        "{}",
        serde_json::json!({
            "impl": "candle",
            "model": "bc",
            "rows": a.rows,
            "inputs": a.inputs,
            "hidden": s.hidden,
            "epochs": a.epochs,
            "batch": a.batch,
            "lr": a.lr,
            "threads": candle_core::utils::get_num_threads(),
            "train_ms": ft_ms,
            "train_policy_ms": ms,
            "first_train_loss": hist_ft.train_loss.first().copied().unwrap_or(f32::NAN),
            "final_train_loss": last(&hist_ft.train_loss),
            "train_policy_same_history": hist == hist_ft,
            "data": a.out.display().to_string(),
        })
    );
    Ok(())
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("train_bc_time: {e}");
            ExitCode::FAILURE
        }
    }
}
