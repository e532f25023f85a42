//! Training of D, E and the risk head (paper Appendix A.1–A.2, A.5), seeded and deterministic:
//! the same data, configuration and seed give the same weights. Everything runs on candle's CPU
//! device with Adam (AdamW without weight decay).
//!
//! - **D**: cross-entropy `−Σ_m target(m)·log p_D(m)` (one-hot targets give the paper's
//!   `−log p_D(m̃)`; soft middle-band targets work the same way), with a class-weighted sampler
//!   (each epoch draws as many training rows as there are, with replacement, with probability
//!   ∝ 1 / size of the row's class, the class being the target's argmax); a validation split.
//! - **E**: `L_E = L_con + λ·L_aux`, where `L_con` is the supervised contrastive loss over
//!   cosine similarities at temperature `t` with positives = same class (G1, G2, P or
//!   success), averaged over the anchors that have a positive in the batch, and
//!   `L_aux = CE(success head) + CE(mode head)`, the mode term over failures only.
//! - **r_φ**: binary cross-entropy of `sigmoid(r_φ(z))` against a soft target in [0, 1]
//!   (`p_fuse(G2)` of failed episodes, 0 for successful ones — see [`risk_targets`]).
//!
//! ```
//! use gtpfa::attribution::{Mode, train::split_indices};
//! let (train, val) = split_indices(10, 0.2, 0);
//! assert_eq!((train.len(), val.len()), (8, 2));
//! assert_eq!(split_indices(10, 0.2, 0), (train, val)); // seeded
//! ```

use candle_core::{D, Device, Tensor};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::features::{DFeatures, Normaliser};
use super::labels::LabelKind;
use super::nn::{
    Discriminator, DiscriminatorConfig, Embedder, EmbedderConfig, RiskHead, RiskHeadConfig, model_err, rows_tensor,
};
use super::{Mode, ModeProbs};
use crate::error::{Error, Location, Result};

fn ce(e: candle_core::Error) -> Error {
    model_err("training", e)
}

/// Optimisation settings shared by the three trainers.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TrainConfig {
    /// Epochs.
    pub epochs: usize,
    /// Batch size.
    pub batch_size: usize,
    /// Learning rate.
    pub lr: f64,
    /// Fraction of the rows held out for validation.
    pub val_fraction: f32,
    /// Seed of initialisation, split and sampling.
    pub seed: u64,
}

impl TrainConfig {
    /// D's defaults: 80 epochs, batch 1024, lr 3e-4, validation 0.2.
    pub fn discriminator() -> Self {
        Self { epochs: 80, batch_size: 1024, lr: 3e-4, val_fraction: 0.2, seed: 0 }
    }

    /// E's defaults: 200 epochs, batch 256, lr 3e-4, no validation split.
    pub fn embedder() -> Self {
        Self { epochs: 200, batch_size: 256, lr: 3e-4, val_fraction: 0.0, seed: 0 }
    }

    /// The risk head's defaults: 50 epochs, batch 256, lr 1e-3, no validation split.
    pub fn risk_head() -> Self {
        Self { epochs: 50, batch_size: 256, lr: 1e-3, val_fraction: 0.0, seed: 0 }
    }

    fn validate(&self) -> Result<()> {
        let field = |f: &str| Location { row: None, field: Some(f.into()) };
        if self.epochs == 0 || self.batch_size == 0 {
            return Err(Error::invalid(field("epochs"), "epochs and batch size must be positive"));
        }
        if !(self.lr > 0.0 && self.lr.is_finite()) {
            return Err(Error::invalid(field("lr"), format!("learning rate {} is not positive", self.lr)));
        }
        if !(0.0..1.0).contains(&self.val_fraction) {
            return Err(Error::invalid(
                field("val_fraction"),
                format!("validation fraction {} not in [0, 1)", self.val_fraction),
            ));
        }
        Ok(())
    }
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self::discriminator()
    }
}

/// Loss per epoch (and validation figures when there is a validation split).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct History {
    /// Mean training loss of each epoch.
    pub train_loss: Vec<f32>,
    /// Validation loss after each epoch (empty without a split).
    pub val_loss: Vec<f32>,
    /// Validation accuracy after each epoch (D only).
    pub val_accuracy: Vec<f32>,
}

/// A seeded shuffle of `0..n` split into `(train, validation)` with `round(n·fraction)`
/// validation rows.
pub fn split_indices(n: usize, fraction: f32, seed: u64) -> (Vec<usize>, Vec<usize>) {
    let mut idx: Vec<usize> = (0..n).collect();
    shuffle(&mut idx, &mut ChaCha8Rng::seed_from_u64(seed ^ 0x5eed_5117));
    #[allow(clippy::cast_precision_loss, clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let n_val = ((n as f32 * fraction).round() as usize).min(n);
    let val = idx.split_off(n - n_val);
    (idx, val)
}

fn shuffle(v: &mut [usize], rng: &mut ChaCha8Rng) {
    for i in (1..v.len()).rev() {
        let j = rng.random_range(0..=i);
        v.swap(i, j);
    }
}

/// Draws `n` indices from `pool` with replacement, with probability ∝ `1/count(class)`.
fn weighted_draw(pool: &[usize], class: &[usize], rng: &mut ChaCha8Rng) -> Vec<usize> {
    let mut counts = [0usize; 8];
    for &i in pool {
        counts[class[i]] += 1;
    }
    #[allow(clippy::cast_precision_loss)]
    let w: Vec<f64> = pool.iter().map(|&i| 1.0 / counts[class[i]] as f64).collect();
    let mut cum = Vec::with_capacity(w.len());
    let mut acc = 0.0;
    for x in &w {
        acc += x;
        cum.push(acc);
    }
    (0..pool.len())
        .map(|_| {
            let u = rng.random::<f64>() * acc;
            let k = cum.partition_point(|&c| c <= u).min(pool.len() - 1);
            pool[k]
        })
        .collect()
}

fn targets_tensor(t: &[ModeProbs]) -> Result<Tensor> {
    let flat: Vec<f32> = t.iter().flatten().copied().collect();
    Tensor::from_vec(flat, (t.len(), 3), &Device::Cpu).map_err(ce)
}

/// Rows `batch` of `t` (inputs are normalised once per training run, then gathered per batch).
fn take(t: &Tensor, batch: &[usize]) -> Result<Tensor> {
    #[allow(clippy::cast_possible_truncation)]
    let idx =
        Tensor::from_vec(batch.iter().map(|&i| i as u32).collect::<Vec<_>>(), batch.len(), &Device::Cpu).map_err(ce)?;
    t.index_select(&idx, 0).map_err(ce)
}

/// One epoch over `order` in batches: `step` takes a batch, makes one optimiser step and
/// returns its mean loss; the result is the epoch's mean loss per sample.
fn epoch(order: &[usize], batch_size: usize, mut step: impl FnMut(&[usize]) -> Result<Tensor>) -> Result<f32> {
    let (mut sum, mut n) = (0.0f32, 0usize);
    for batch in order.chunks(batch_size) {
        let loss = step(batch)?;
        #[allow(clippy::cast_precision_loss)]
        {
            sum += loss.to_scalar::<f32>().map_err(ce)? * batch.len() as f32;
        }
        n += batch.len();
    }
    #[allow(clippy::cast_precision_loss)]
    Ok(sum / n.max(1) as f32)
}

/// Soft cross-entropy `mean_i −Σ_m t_im log softmax(x)_im`.
fn soft_ce(logits: &Tensor, targets: &Tensor) -> candle_core::Result<Tensor> {
    let lp = candle_nn::ops::log_softmax(logits, D::Minus1)?;
    (targets * lp)?.sum(1)?.neg()?.mean_all()
}

fn check_targets(targets: &[ModeProbs]) -> Result<()> {
    for (row, t) in targets.iter().enumerate() {
        let s: f32 = t.iter().sum();
        if t.iter().any(|v| !v.is_finite() || *v < 0.0) || (s - 1.0).abs() > 1e-3 {
            return Err(Error::invalid(
                Location::field(row, "target"),
                format!("{t:?} is not a distribution over G1, G2, P"),
            ));
        }
    }
    Ok(())
}

/// Trains D on feature rows and their targets. The normalisers are fitted on the training
/// part of the split. Errors: no rows, length mismatches, bad targets or feature rows (naming
/// the row), a bad configuration.
pub fn train_discriminator(
    rows: &[DFeatures],
    targets: &[ModeProbs],
    task_vocab: Vec<String>,
    cfg: &TrainConfig,
) -> Result<(Discriminator, History)> {
    cfg.validate()?;
    if rows.is_empty() || rows.len() != targets.len() {
        return Err(model_err(
            "targets",
            format!("{} rows and {} targets; need as many, at least one", rows.len(), targets.len()),
        ));
    }
    check_targets(targets)?;
    let (train, val) = split_indices(rows.len(), cfg.val_fraction, cfg.seed);
    let mut config = DiscriminatorConfig::new(task_vocab);
    for g in 0..4 {
        let group: Vec<Vec<f32>> = train.iter().map(|&i| rows[i].groups()[g].to_vec()).collect();
        config.normalisers[g] = Normaliser::fit(&group).map_err(|e| match e {
            Error::Invalid { location, message } => Error::Invalid {
                location: Location { row: location.row.map(|r| train[r]), field: location.field },
                message: format!("group {g}: {message}"),
            },
            other => other,
        })?;
    }
    let d = Discriminator::init(config, cfg.seed)?;
    let class: Vec<usize> = targets.iter().map(|t| Mode::argmax(*t).index()).collect();
    let mut opt =
        AdamW::new(d.params.vars.clone(), ParamsAdamW { lr: cfg.lr, weight_decay: 0.0, ..Default::default() })
            .map_err(ce)?;
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed.wrapping_add(1));
    let mut hist = History::default();
    let all_x = d.inputs(&rows.iter().collect::<Vec<_>>())?;
    let all_t = targets_tensor(targets)?;
    let gather = |batch: &[usize]| -> Result<[Tensor; 4]> {
        let [a, b, c, e] = &all_x;
        Ok([take(a, batch)?, take(b, batch)?, take(c, batch)?, take(e, batch)?])
    };
    let val_x = if val.is_empty() { None } else { Some(gather(&val)?) };
    let val_t = if val.is_empty() { None } else { Some(take(&all_t, &val)?) };
    for _ in 0..cfg.epochs {
        let order = weighted_draw(&train, &class, &mut rng);
        let loss = epoch(&order, cfg.batch_size, |batch| {
            let loss = soft_ce(&d.logits(&gather(batch)?).map_err(ce)?, &take(&all_t, batch)?).map_err(ce)?;
            opt.backward_step(&loss).map_err(ce)?;
            Ok(loss)
        })?;
        hist.train_loss.push(loss);
        if let (Some(vx), Some(val_t)) = (&val_x, &val_t) {
            let logits = d.logits(vx).map_err(ce)?;
            hist.val_loss.push(soft_ce(&logits, val_t).and_then(|l| l.to_scalar::<f32>()).map_err(ce)?);
            let pred: Vec<u32> = logits.argmax(1).and_then(|a| a.to_vec1()).map_err(ce)?;
            let hits = pred.iter().zip(&val).filter(|(p, i)| **p as usize == class[**i]).count();
            #[allow(clippy::cast_precision_loss)]
            hist.val_accuracy.push(hits as f32 / val.len() as f32);
        }
    }
    Ok((d, hist))
}

/// The class of a sample for E's objective.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum EClass {
    /// A successful episode.
    Success,
    /// A failure with this (hard or argmax of soft) mode.
    Failure(Mode),
}

impl EClass {
    fn id(self) -> usize {
        match self {
            EClass::Failure(m) => m.index(),
            EClass::Success => 3,
        }
    }

    /// The class of a weak label kind with its target; `None` for labels left out.
    pub fn of(kind: LabelKind, target: Option<ModeProbs>) -> Option<Self> {
        match kind {
            LabelKind::Success => Some(EClass::Success),
            LabelKind::Mode(m) => Some(EClass::Failure(m)),
            LabelKind::Soft => target.map(|t| EClass::Failure(Mode::argmax(t))),
            LabelKind::Ambiguous | LabelKind::NoEvidence => None,
        }
    }
}

/// E's objective settings.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct EmbedderObjective {
    /// λ, the weight of `L_aux` (0.5).
    pub lambda: f32,
    /// Temperature of the contrastive loss (0.2).
    pub temperature: f32,
}

impl Default for EmbedderObjective {
    fn default() -> Self {
        Self { lambda: 0.5, temperature: 0.2 }
    }
}

/// `L_con + λ·L_aux` of a batch.
fn embedder_loss(e: &Embedder, x: &Tensor, classes: &[usize], obj: &EmbedderObjective) -> candle_core::Result<Tensor> {
    let b = classes.len();
    let emb = e.embed_tensor(x)?;
    let sim = (emb.matmul(&emb.t()?)? / f64::from(obj.temperature))?;
    let mut diag = vec![0f32; b * b];
    let mut pos = vec![0f32; b * b];
    let mut has_pos = vec![0f32; b];
    for i in 0..b {
        diag[i * b + i] = -1e4;
        let n_pos = (0..b).filter(|&j| j != i && classes[j] == classes[i]).count();
        if n_pos > 0 {
            has_pos[i] = 1.0;
            #[allow(clippy::cast_precision_loss)]
            let w = 1.0 / n_pos as f32;
            for j in (0..b).filter(|&j| j != i && classes[j] == classes[i]) {
                pos[i * b + j] = w;
            }
        }
    }
    let dev = &Device::Cpu;
    let logits = (sim + Tensor::from_vec(diag, (b, b), dev)?)?;
    let lp = candle_nn::ops::log_softmax(&logits, D::Minus1)?;
    let per_anchor = (Tensor::from_vec(pos, (b, b), dev)? * lp)?.sum(1)?.neg()?;
    let n_anchor: f32 = has_pos.iter().sum();
    let l_con = if n_anchor > 0.0 {
        (per_anchor * Tensor::from_vec(has_pos, b, dev)?)?.sum_all()?.affine(1.0 / f64::from(n_anchor), 0.0)?
    } else {
        Tensor::new(0f32, dev)?
    };
    // Auxiliary heads.
    let succ_t: Vec<f32> = classes.iter().flat_map(|&c| if c == 3 { [0.0, 1.0] } else { [1.0, 0.0] }).collect();
    let l_succ = {
        let lp = candle_nn::ops::log_softmax(&candle_nn::Module::forward(&e.success_head, &emb)?, D::Minus1)?;
        (Tensor::from_vec(succ_t, (b, 2), dev)? * lp)?.sum(1)?.neg()?.mean_all()?
    };
    let failures: Vec<usize> = (0..b).filter(|&i| classes[i] < 3).collect();
    let l_mode = if failures.is_empty() {
        Tensor::new(0f32, dev)?
    } else {
        let mut t = vec![0f32; b * 3];
        let mut m = vec![0f32; b];
        for &i in &failures {
            t[i * 3 + classes[i]] = 1.0;
            m[i] = 1.0;
        }
        let lp = candle_nn::ops::log_softmax(&candle_nn::Module::forward(&e.mode_head, &emb)?, D::Minus1)?;
        #[allow(clippy::cast_precision_loss)]
        let k = 1.0 / failures.len() as f64;
        ((Tensor::from_vec(t, (b, 3), dev)? * lp)?.sum(1)?.neg()? * Tensor::from_vec(m, b, dev)?)?
            .sum_all()?
            .affine(k, 0.0)?
    };
    l_con + ((l_succ + l_mode)? * f64::from(obj.lambda))?
}

/// Trains E on `x_g` rows and their classes, then fills its bank with the embeddings and
/// one-hot targets of the failure rows. Errors as for [`train_discriminator`].
pub fn train_embedder(
    rows: &[Vec<f32>],
    classes: &[EClass],
    functional_parts: Vec<String>,
    obj: &EmbedderObjective,
    cfg: &TrainConfig,
) -> Result<(Embedder, History)> {
    cfg.validate()?;
    if rows.is_empty() || rows.len() != classes.len() {
        return Err(model_err(
            "classes",
            format!("{} rows and {} classes; need as many, at least one", rows.len(), classes.len()),
        ));
    }
    let mut config = EmbedderConfig::new(functional_parts);
    config.normaliser = Normaliser::fit(rows)?;
    config.input_dim = config.normaliser.dim();
    let mut e = Embedder::init(config, cfg.seed)?;
    let ids: Vec<usize> = classes.iter().map(|c| c.id()).collect();
    let mut opt =
        AdamW::new(e.params.vars.clone(), ParamsAdamW { lr: cfg.lr, weight_decay: 0.0, ..Default::default() })
            .map_err(ce)?;
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed.wrapping_add(2));
    let mut order: Vec<usize> = (0..rows.len()).collect();
    let mut hist = History::default();
    let all_x = rows_tensor(&rows.iter().map(Vec::as_slice).collect::<Vec<_>>(), &e.config.normaliser)?;
    for _ in 0..cfg.epochs {
        shuffle(&mut order, &mut rng);
        let loss = epoch(&order, cfg.batch_size, |batch| {
            let c: Vec<usize> = batch.iter().map(|&i| ids[i]).collect();
            let loss = embedder_loss(&e, &take(&all_x, batch)?, &c, obj).map_err(ce)?;
            opt.backward_step(&loss).map_err(ce)?;
            Ok(loss)
        })?;
        hist.train_loss.push(loss);
    }
    let failures: Vec<usize> = (0..rows.len()).filter(|&i| ids[i] < 3).collect();
    let emb = e.embed(&failures.iter().map(|&i| rows[i].clone()).collect::<Vec<_>>())?;
    let targets: Vec<ModeProbs> = failures.iter().map(|&i| Mode::ALL[ids[i]].one_hot()).collect();
    e.set_bank(&emb, &targets)?;
    Ok((e, hist))
}

/// Regression targets for the risk head: `p_fuse(G2)` for failed episodes, 0 for successful
/// ones (a success is no G2 failure), from `(success, p_fuse)` per episode.
pub fn risk_targets(samples: &[(bool, Option<ModeProbs>)]) -> Vec<f32> {
    samples.iter().map(|(ok, p)| if *ok { 0.0 } else { p.map_or(0.0, |p| p[1].clamp(0.0, 1.0)) }).collect()
}

/// Trains the risk head on `z(g)` rows and targets in [0, 1] (at most `max_samples` rows,
/// the paper's 200 000; a seeded subsample beyond that).
pub fn train_risk_head(
    rows: &[Vec<f32>],
    targets: &[f32],
    functional_parts: Vec<String>,
    max_samples: usize,
    cfg: &TrainConfig,
) -> Result<(RiskHead, History)> {
    cfg.validate()?;
    if rows.is_empty() || rows.len() != targets.len() {
        return Err(model_err(
            "targets",
            format!("{} rows and {} targets; need as many, at least one", rows.len(), targets.len()),
        ));
    }
    if let Some(row) = targets.iter().position(|t| !(0.0..=1.0).contains(t)) {
        return Err(Error::invalid(
            Location::field(row, "target"),
            format!("risk target {} not in [0, 1]", targets[row]),
        ));
    }
    let mut idx: Vec<usize> = (0..rows.len()).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed.wrapping_add(3));
    if idx.len() > max_samples {
        shuffle(&mut idx, &mut rng);
        idx.truncate(max_samples);
        idx.sort_unstable();
    }
    let mut config = RiskHeadConfig::new(functional_parts);
    config.normaliser = Normaliser::fit(&idx.iter().map(|&i| rows[i].clone()).collect::<Vec<_>>())?;
    config.input_dim = config.normaliser.dim();
    let r = RiskHead::init(config, cfg.seed)?;
    let mut opt =
        AdamW::new(r.params.vars.clone(), ParamsAdamW { lr: cfg.lr, weight_decay: 0.0, ..Default::default() })
            .map_err(ce)?;
    let mut hist = History::default();
    // Positions into the (sorted) subsample; shuffled in place each epoch.
    let x_sub = rows_tensor(&idx.iter().map(|&i| rows[i].as_slice()).collect::<Vec<_>>(), &r.config.normaliser)?;
    let t_sub = Tensor::from_vec(idx.iter().map(|&i| targets[i]).collect::<Vec<_>>(), (idx.len(), 1), &Device::Cpu)
        .map_err(ce)?;
    let mut pos: Vec<usize> = (0..idx.len()).collect();
    for _ in 0..cfg.epochs {
        shuffle(&mut pos, &mut rng);
        let loss = epoch(&pos, cfg.batch_size, |batch| {
            let t = take(&t_sub, batch)?;
            let z = r.logits(&take(&x_sub, batch)?).map_err(ce)?;
            // BCE with logits, stable: max(z, 0) − t·z + log(1 + e^(−|z|)).
            let loss = (z.relu().map_err(ce)? - (&t * &z).map_err(ce)?)
                .and_then(|a| a + z.abs()?.neg()?.exp()?.affine(1.0, 1.0)?.log()?)
                .and_then(|l| l.mean_all())
                .map_err(ce)?;
            opt.backward_step(&loss).map_err(ce)?;
            Ok(loss)
        })?;
        hist.train_loss.push(loss);
    }
    Ok((r, hist))
}
