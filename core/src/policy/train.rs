//! Behaviour cloning of the post-grasp policy, seeded and deterministic.
//!
//! The loss is the sample-weighted mean squared error in normalised action space,
//! `Σ_i w_i·‖f(x̂_i) − â_i‖² / (d·Σ_i w_i)` per batch; samples of weight 0 are left out.
//! Weights are how the planning side of GTP-FA reaches the learner: a demonstration collected
//! from a start that attribution blamed on the planner carries that failure's `w_P`.
//! From scratch ([`train_policy`]) the normalisers are fitted on the samples; fine-tuning
//! ([`fine_tune`]) keeps the trained policy's normalisers and goes on from its weights.
//!
//! ```
//! use gtpfa::policy::train::{BcSettings, Sample, train_policy};
//! // a = 2·x₀ − x₁, learned from 64 samples.
//! let samples: Vec<Sample> = (0..64)
//!     .map(|i| {
//!         let (a, b) = ((i % 8) as f32 / 8.0, (i / 8) as f32 / 8.0);
//!         Sample { input: vec![a, b], action: vec![2.0 * a - b], weight: 1.0 }
//!     })
//!     .collect();
//! let mut s = BcSettings::new("t", "T-v1", 10);
//! s.hidden = vec![16];
//! s.train.epochs = 300;
//! s.train.batch_size = 16;
//! let (p, hist) = train_policy(&samples, &s).unwrap();
//! assert!(hist.train_loss.last().unwrap() < &0.01);
//! let a = p.act(&[vec![0.5, 0.25]]).unwrap()[0][0];
//! assert!((a - 0.75).abs() < 0.1, "{a}");
//! ```

use candle_core::{Device, Tensor};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::net::{Policy, PolicyConfig, ce};
use crate::attribution::features::Normaliser;
use crate::attribution::train::{Adam, History, TrainConfig, train_mlp};
use crate::error::{Error, Location, Result};

/// One (input, expert action) pair and its weight in the loss.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// The input row.
    pub input: Vec<f32>,
    /// The expert's action.
    pub action: Vec<f32>,
    /// Weight in the loss (≥ 0).
    pub weight: f32,
}

/// What a policy is trained for and how.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BcSettings {
    /// Task name.
    pub task: String,
    /// ManiSkill env id.
    pub env_id: String,
    /// Steps the policy runs after the grasp.
    pub horizon: u32,
    /// Hidden widths (from scratch only; fine-tuning keeps the policy's).
    pub hidden: Vec<usize>,
    /// Floor on each input's standard deviation in the normaliser (from scratch only).
    pub min_input_std: f32,
    /// Epochs, batch size, learning rate, seed (`val_fraction` holds out that share of the
    /// samples for a validation loss).
    pub train: TrainConfig,
}

impl BcSettings {
    /// Defaults: two hidden layers of 256, input spread floored at 0.02, 100 epochs, batch 256,
    /// lr 1e-3, no validation.
    pub fn new(task: &str, env_id: &str, horizon: u32) -> Self {
        Self {
            task: task.into(),
            env_id: env_id.into(),
            horizon,
            hidden: vec![256, 256],
            min_input_std: 0.02,
            train: TrainConfig { epochs: 100, batch_size: 256, lr: 1e-3, val_fraction: 0.0, seed: 0 },
        }
    }
}

fn bad(field: &str, row: Option<usize>, msg: impl Into<String>) -> Error {
    Error::invalid(Location { row, field: Some(field.into()) }, msg)
}

/// Checks the samples against the sizes; returns the rows of positive weight.
fn usable(samples: &[Sample], input_dim: usize, action_dim: usize) -> Result<Vec<usize>> {
    if samples.is_empty() {
        return Err(bad("samples", None, "no demonstration samples"));
    }
    for (row, s) in samples.iter().enumerate() {
        if s.input.len() != input_dim {
            return Err(bad("input", Some(row), format!("{} values, expected {input_dim}", s.input.len())));
        }
        if s.action.len() != action_dim {
            return Err(bad("action", Some(row), format!("{} values, expected {action_dim}", s.action.len())));
        }
        if let Some(k) = s.input.iter().chain(&s.action).position(|v| !v.is_finite()) {
            return Err(bad("input", Some(row), format!("value {k} is not finite")));
        }
        if !(s.weight.is_finite() && s.weight >= 0.0) {
            return Err(bad("weight", Some(row), format!("weight {} is not a finite number ≥ 0", s.weight)));
        }
    }
    let keep: Vec<usize> = (0..samples.len()).filter(|&i| samples[i].weight > 0.0).collect();
    if keep.is_empty() {
        return Err(bad("weight", None, "every sample has weight 0"));
    }
    Ok(keep)
}

/// Trains a fresh policy on `samples` (normalisers fitted on them).
///
/// Errors (naming the sample): no samples, rows of different sizes, non-finite values, negative
/// weights, all weights zero, a bad configuration.
pub fn train_policy(samples: &[Sample], s: &BcSettings) -> Result<(Policy, History)> {
    let first = samples.first().ok_or_else(|| bad("samples", None, "no demonstration samples"))?;
    let (input_dim, action_dim) = (first.input.len(), first.action.len());
    let keep = usable(samples, input_dim, action_dim)?;
    let mut cfg = PolicyConfig::new(&s.task, &s.env_id, input_dim, action_dim, s.hidden.clone(), s.horizon);
    cfg.input_norm = Normaliser::fit(&keep.iter().map(|&i| samples[i].input.clone()).collect::<Vec<_>>())?;
    // A floor on the inputs' spread: a feature that barely varies in the demonstrations (a
    // resting object's height, a quaternion component) would otherwise turn the millimetres a
    // policy run strays by into many standard deviations, inputs the network never saw.
    for sd in &mut cfg.input_norm.std {
        *sd = sd.max(s.min_input_std);
    }
    cfg.action_norm = Normaliser::fit(&keep.iter().map(|&i| samples[i].action.clone()).collect::<Vec<_>>())?;
    let policy = Policy::init(cfg, s.train.seed)?;
    fit(policy, samples, &keep, &s.train)
}

/// Trains `policy` further on `samples` (its normalisers and sizes kept). The result is a new
/// policy; `policy` is unchanged.
pub fn fine_tune(policy: &Policy, samples: &[Sample], train: &TrainConfig) -> Result<(Policy, History)> {
    let keep = usable(samples, policy.config.input_dim, policy.config.action_dim)?;
    fit(policy.trainable()?, samples, &keep, train)
}

fn normalised(rows: impl Iterator<Item = Vec<f32>>, n: &Normaliser, count: usize) -> Result<Tensor> {
    let mut flat = Vec::with_capacity(count * n.dim());
    for (row, r) in rows.enumerate() {
        flat.extend(n.apply(&r, row)?);
    }
    Tensor::from_vec(flat, (count, n.dim()), &Device::Cpu).map_err(ce)
}

/// The rows `idx` of `x`, `t` and `w` (one index tensor for the three).
fn take(x: &Tensor, t: &Tensor, w: &Tensor, idx: &[usize]) -> Result<(Tensor, Tensor, Tensor)> {
    #[allow(clippy::cast_possible_truncation)]
    let i = Tensor::from_vec(idx.iter().map(|&i| i as u32).collect::<Vec<_>>(), idx.len(), &Device::Cpu).map_err(ce)?;
    let pick = |a: &Tensor| a.index_select(&i, 0).map_err(ce);
    Ok((pick(x)?, pick(t)?, pick(w)?))
}

/// Weighted mean squared error of a batch, `Σ w·‖y − t‖² / (d·Σ w)`, and `Σ w`.
fn weighted_mse(y: &Tensor, t: &Tensor, w: &Tensor) -> candle_core::Result<(Tensor, Tensor)> {
    let d = y.dim(1)?;
    let per = (y - t)?.sqr()?.sum(1)?;
    let w_sum = w.sum_all()?;
    #[allow(clippy::cast_precision_loss)]
    let denom = (&w_sum * d as f64)?;
    Ok(((per * w)?.sum_all()?.div(&denom)?, w_sum))
}

/// `Policy::forward` for training: the same values, cheaper gradients (see [`train_mlp`]).
fn forward(policy: &Policy, x: &Tensor) -> candle_core::Result<Tensor> {
    train_mlp(&policy.params, "net", policy.config.hidden.len() + 1, false, true, x)
}

fn fit(policy: Policy, samples: &[Sample], keep: &[usize], cfg: &TrainConfig) -> Result<(Policy, History)> {
    validate(cfg)?;
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed ^ 0xbc_5eed);
    let mut order = keep.to_vec();
    shuffle(&mut order, &mut rng);
    #[allow(clippy::cast_precision_loss, clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let n_val = ((order.len() as f32 * cfg.val_fraction).round() as usize).min(order.len().saturating_sub(1));
    let val = order.split_off(order.len() - n_val);
    let train = order;
    let pc = &policy.config;
    let all: Vec<usize> = train.iter().chain(&val).copied().collect();
    let x = normalised(all.iter().map(|&i| samples[i].input.clone()), &pc.input_norm, all.len())?;
    let t = normalised(all.iter().map(|&i| samples[i].action.clone()), &pc.action_norm, all.len())?;
    let w = Tensor::from_vec(all.iter().map(|&i| samples[i].weight).collect::<Vec<_>>(), all.len(), &Device::Cpu)
        .map_err(ce)?;
    let mut opt = Adam::new(policy.params.vars.clone(), cfg.lr).map_err(ce)?;
    let mut hist = History::default();
    let mut pos: Vec<usize> = (0..train.len()).collect();
    let val_pos: Vec<usize> = (train.len()..all.len()).collect();
    let val = if val_pos.is_empty() { None } else { Some(take(&x, &t, &w, &val_pos)?) };
    for _ in 0..cfg.epochs {
        shuffle(&mut pos, &mut rng);
        // The epoch's rows gathered once in batch order; each batch is a contiguous slice.
        let (xe, te, we) = take(&x, &t, &w, &pos)?;
        let (mut sum, mut weight) = (0.0f64, 0.0f64);
        for start in (0..pos.len()).step_by(cfg.batch_size) {
            let len = cfg.batch_size.min(pos.len() - start);
            let slice = |a: &Tensor| a.narrow(0, start, len);
            let (loss, w_sum) =
                (|| weighted_mse(&forward(&policy, &slice(&xe)?)?, &slice(&te)?, &slice(&we)?))().map_err(ce)?;
            opt.backward_step(&loss).map_err(ce)?;
            let bw = f64::from(w_sum.to_scalar::<f32>().map_err(ce)?);
            sum += f64::from(loss.to_scalar::<f32>().map_err(ce)?) * bw;
            weight += bw;
        }
        #[allow(clippy::cast_possible_truncation)]
        hist.train_loss.push((sum / weight.max(f64::MIN_POSITIVE)) as f32);
        if let Some((xv, tv, wv)) = &val {
            let (l, _) = forward(&policy, xv).and_then(|y| weighted_mse(&y, tv, wv)).map_err(ce)?;
            hist.val_loss.push(l.to_scalar::<f32>().map_err(ce)?);
        }
    }
    Ok((policy, hist))
}

fn validate(cfg: &TrainConfig) -> Result<()> {
    if cfg.epochs == 0 || cfg.batch_size == 0 {
        return Err(bad("epochs", None, "epochs and batch size must be positive"));
    }
    if !(cfg.lr > 0.0 && cfg.lr.is_finite()) {
        return Err(bad("lr", None, format!("learning rate {} is not positive", cfg.lr)));
    }
    if !(0.0..1.0).contains(&cfg.val_fraction) {
        return Err(bad("val_fraction", None, format!("validation fraction {} not in [0, 1)", cfg.val_fraction)));
    }
    Ok(())
}

fn shuffle(v: &mut [usize], rng: &mut ChaCha8Rng) {
    for i in (1..v.len()).rev() {
        let j = rng.random_range(0..=i);
        v.swap(i, j);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(n: usize, weight: impl Fn(usize) -> f32) -> Vec<Sample> {
        // Two clusters with contradicting actions: x ≈ 0 → a = +1 (odd i) or −1 (even i).
        (0..n)
            .map(|i| {
                #[allow(clippy::cast_precision_loss)]
                let x = (i as f32) * 1e-3;
                Sample { input: vec![x], action: vec![if i % 2 == 1 { 1.0 } else { -1.0 }], weight: weight(i) }
            })
            .collect()
    }

    fn settings() -> BcSettings {
        let mut s = BcSettings::new("t", "T-v1", 5);
        s.hidden = vec![8];
        s.train.epochs = 200;
        s.train.batch_size = 32;
        s
    }

    #[test]
    fn weights_decide_between_contradicting_demonstrations() {
        // The same inputs, opposite actions: the weighted mean is what MSE learns. Odd rows
        // weigh 3, even rows 1: the mean action is (3·1 + 1·(−1)) / 4 = 0.5.
        let samples = line(64, |i| if i % 2 == 1 { 3.0 } else { 1.0 });
        let (p, _) = train_policy(&samples, &settings()).unwrap();
        let a = p.act(&[vec![0.03]]).unwrap()[0][0];
        assert!((a - 0.5).abs() < 0.15, "{a}");
        // Weight 0 on the odd rows leaves only −1.
        let only_even = line(64, |i| if i % 2 == 1 { 0.0 } else { 1.0 });
        let (p0, _) = train_policy(&only_even, &settings()).unwrap();
        let a0 = p0.act(&[vec![0.03]]).unwrap()[0][0];
        assert!((a0 + 1.0).abs() < 0.15, "{a0}");
    }

    #[test]
    fn fine_tuning_moves_a_policy_towards_new_data_and_is_seeded() {
        let base = line(64, |i| if i % 2 == 1 { 0.0 } else { 1.0 }); // learns −1
        let (p, _) = train_policy(&base, &settings()).unwrap();
        let new: Vec<Sample> = line(64, |_| 1.0).into_iter().map(|s| Sample { action: vec![1.0], ..s }).collect();
        let cfg = TrainConfig { epochs: 100, lr: 1e-2, ..settings().train };
        let (q, h) = fine_tune(&p, &new, &cfg).unwrap();
        let after = q.act(&[vec![0.03]]).unwrap()[0][0];
        assert!(after > 0.7, "{after}");
        assert!(p.act(&[vec![0.03]]).unwrap()[0][0] < -0.7, "the original is unchanged");
        assert_eq!(q.config.input_norm, p.config.input_norm, "normalisers kept");
        let (q2, h2) = fine_tune(&p, &new, &cfg).unwrap();
        assert_eq!(h, h2);
        assert_eq!(q.to_safetensors().unwrap(), q2.to_safetensors().unwrap());
    }

    #[test]
    fn bad_samples_name_the_row() {
        let s = settings();
        let mut v = line(4, |_| 1.0);
        v[2].input = vec![f32::NAN];
        assert!(train_policy(&v, &s).unwrap_err().to_string().contains("row 2"));
        let mut v = line(4, |_| 1.0);
        v[3].action = vec![1.0, 2.0];
        assert!(train_policy(&v, &s).unwrap_err().to_string().contains("row 3"));
        assert!(train_policy(&line(4, |_| 0.0), &s).unwrap_err().to_string().contains("weight 0"));
        assert!(train_policy(&line(4, |i| if i == 1 { -1.0 } else { 1.0 }), &s).is_err());
        assert!(train_policy(&[], &s).is_err());
        let (p, _) = train_policy(&line(8, |_| 1.0), &s).unwrap();
        let wide = vec![Sample { input: vec![0.0, 1.0], action: vec![0.0], weight: 1.0 }];
        assert!(fine_tune(&p, &wide, &s.train).unwrap_err().to_string().contains("expected 1"));
    }

    #[test]
    fn validation_split_reports_a_loss_per_epoch() {
        let mut s = settings();
        s.train.val_fraction = 0.25;
        s.train.epochs = 3;
        let (_, h) = train_policy(&line(40, |_| 1.0), &s).unwrap();
        assert_eq!((h.train_loss.len(), h.val_loss.len()), (3, 3));
    }
}
