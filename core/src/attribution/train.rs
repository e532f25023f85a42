//! Training of D, E and the risk head (paper Appendix A.1–A.2, A.5), seeded and deterministic:
//! the same data, configuration and seed give the same weights. Everything runs on candle's CPU
//! device with Adam (the arithmetic of candle_nn's AdamW without weight decay, in one pass per
//! parameter: `Adam` below).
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

use candle_core::backend::BackendStorage;
use std::sync::OnceLock;

use candle_core::backprop::GradStore;
use candle_core::{CpuStorage, CustomOp3, D, DType, Device, Layout, Shape, Storage, Tensor, Var};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::features::{DFeatures, Normaliser};
use super::labels::LabelKind;
use super::nn::{
    Discriminator, DiscriminatorConfig, Embedder, EmbedderConfig, Params, RiskHead, RiskHeadConfig, model_err,
    rows_tensor,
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

fn f32_slice<'a>(s: &'a CpuStorage, l: &Layout) -> candle_core::Result<&'a [f32]> {
    let Some((a, b)) = l.contiguous_offsets() else { candle_core::bail!("train-linear: non-contiguous operand") };
    Ok(&s.as_slice::<f32>()?[a..b])
}

/// One linear layer for training, `y = x·Wᵀ + b` (then ReLU with `relu`), as one graph node.
///
/// The values are candle's `Linear` and `relu` bit for bit: the same call of the CPU matrix
/// product, the same f32 sums and `max(z, 0)`. So are the gradients — candle's `g·[z ≥ 0]`, the
/// bias gradient summed over the rows in the order candle's reduction takes, `(xᵀ·g_z)ᵀ` for
/// the weight and `g_z·W` for the input — but without what candle's graph of four nodes
/// (transpose, product, broadcast sum, ReLU) spends besides: a zero tensor and an addition for
/// the gradient of each node, the ReLU's comparison mask and its f32 copy, the strided
/// reduction. With `data_input` (the input is data) the input's gradient, a product as large
/// as the weight's, is not formed at all.
struct TrainLinear {
    relu: bool,
    data_input: bool,
    /// `z ≥ 0` per output, set by the forward pass (with `relu`).
    mask: OnceLock<Vec<bool>>,
}

impl CustomOp3 for TrainLinear {
    fn name(&self) -> &'static str {
        "train-linear"
    }

    fn cpu_fwd(
        &self,
        x: &CpuStorage,
        xl: &Layout,
        w: &CpuStorage,
        wl: &Layout,
        b: &CpuStorage,
        bl: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let (&[m, k], &[n, k2], &[n2]) = (xl.dims(), wl.dims(), bl.dims()) else {
            candle_core::bail!("train-linear: shapes {:?}, {:?}, {:?}", xl.dims(), wl.dims(), bl.dims())
        };
        if k != k2 || n != n2 || n == 0 {
            candle_core::bail!("train-linear: {k} inputs, a {n}×{k2} weight, {n2} biases")
        }
        let CpuStorage::F32(mut z) = x.matmul(w, (1, m, n, k), xl, &wl.transpose(0, 1)?)? else {
            candle_core::bail!("train-linear: f32 only")
        };
        let b = f32_slice(b, bl)?;
        for row in z.chunks_exact_mut(n) {
            for (v, b) in row.iter_mut().zip(b) {
                *v += b;
            }
        }
        if self.relu {
            if self.mask.set(z.iter().map(|&v| v >= 0.0).collect()).is_err() {
                candle_core::bail!("train-linear: applied twice")
            }
            for v in &mut z {
                *v = v.max(0f32);
            }
        }
        Ok((CpuStorage::F32(z), Shape::from((m, n))))
    }

    fn bwd(
        &self,
        x: &Tensor,
        w: &Tensor,
        b: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> candle_core::Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let n = b.dim(0)?;
        let g = grad.contiguous()?;
        let mut b_grad = vec![0f32; n];
        let gz: Vec<f32> = {
            let (gs, gl) = g.storage_and_layout();
            let Storage::Cpu(gs) = &*gs else { candle_core::bail!("train-linear: CPU tensors only") };
            let gs = f32_slice(gs, gl)?;
            // `0 + …`: candle's gradient of z is the sum into a zero tensor.
            let gz: Vec<f32> = match (self.relu, self.mask.get()) {
                (false, _) => gs.iter().map(|&g| 0.0 + g).collect(),
                (true, Some(mask)) if mask.len() == gs.len() => {
                    gs.iter().zip(mask).map(|(&g, &m)| 0.0 + g * if m { 1.0 } else { 0.0 }).collect()
                }
                (true, _) => candle_core::bail!("train-linear: backward without its forward pass"),
            };
            for row in gz.chunks_exact(n) {
                for (s, v) in b_grad.iter_mut().zip(row) {
                    *s += v;
                }
            }
            gz
        };
        let gz = Tensor::from_vec(gz, g.shape(), g.device())?;
        let w_grad = x.t()?.matmul(&gz)?.t()?;
        let x_grad = if self.data_input { None } else { Some(gz.matmul(w)?) };
        Ok((x_grad, Some(w_grad), Some(Tensor::from_vec(b_grad, n, b.device())?)))
    }
}

/// The forward pass of the MLP `prefix.0 … prefix.{n−1}` of `params` for training: the values
/// of `Mlp::forward` (candle's `Linear`, ReLU between layers and after the last with
/// `final_relu`) from [`TrainLinear`] layers, with cheaper gradients. `data_input`: `x` is
/// data, no gradient flows to it.
pub(crate) fn train_mlp(
    params: &Params,
    prefix: &str,
    n_layers: usize,
    final_relu: bool,
    data_input: bool,
    x: &Tensor,
) -> candle_core::Result<Tensor> {
    let get = |key: String| {
        params.tensors.get(&key).ok_or_else(|| candle_core::Error::Msg(format!("tensor `{key}` is missing")))
    };
    let mut h = x.clone();
    for i in 0..n_layers {
        let (w, b) = (get(format!("{prefix}.{i}.weight"))?, get(format!("{prefix}.{i}.bias"))?);
        let op = TrainLinear {
            relu: i + 1 < n_layers || final_relu,
            data_input: i == 0 && data_input,
            mask: OnceLock::new(),
        };
        h = h.apply_op3(w, b, op)?;
    }
    Ok(h)
}

/// Adam without weight decay, with exactly the arithmetic of `candle_nn::AdamW` at
/// `weight_decay: 0` and its default β₁ 0.9, β₂ 0.999, ε 1e-8 — the same f32 operations in the
/// same order per element (`x·c + 0` for each of candle's scalar multiplications, `θ·1 + 0` for
/// its weight-decay factor), so the weights it produces are bit for bit those of `AdamW`. It
/// makes one pass over each parameter and its gradient (moments kept as plain vectors) instead
/// of candle's dozen tensor operations, each a fresh allocation.
pub(crate) struct Adam {
    vars: Vec<Var>,
    m: Vec<Vec<f32>>,
    v: Vec<Vec<f32>>,
    lr: f64,
    step_t: i32,
}

impl Adam {
    const BETA1: f64 = 0.9;
    const BETA2: f64 = 0.999;
    const EPS: f64 = 1e-8;

    pub(crate) fn new(vars: Vec<Var>, lr: f64) -> candle_core::Result<Self> {
        let mut m = Vec::with_capacity(vars.len());
        for var in &vars {
            if var.dtype() != DType::F32 || !var.device().is_cpu() {
                candle_core::bail!("Adam: f32 CPU variables only, got {:?}", var.dtype());
            }
            m.push(vec![0f32; var.elem_count()]);
        }
        Ok(Self { v: m.clone(), m, vars, lr, step_t: 0 })
    }

    /// Backpropagates `loss` and makes one step.
    pub(crate) fn backward_step(&mut self, loss: &Tensor) -> candle_core::Result<()> {
        let grads = loss.backward()?;
        self.step(&grads)
    }

    fn step(&mut self, grads: &GradStore) -> candle_core::Result<()> {
        self.step_t += 1;
        // The scalars as candle's affine ops see them: computed in f64, then cast to f32.
        #[allow(clippy::cast_possible_truncation)]
        let f = |x: f64| x as f32;
        let (b1, nb1) = (f(Self::BETA1), f(1.0 - Self::BETA1));
        let (b2, nb2) = (f(Self::BETA2), f(1.0 - Self::BETA2));
        let scale_m = f(1.0 / (1.0 - Self::BETA1.powi(self.step_t)));
        let scale_v = f(1.0 / (1.0 - Self::BETA2.powi(self.step_t)));
        let (lr, eps, keep) = (f(self.lr), f(Self::EPS), f(1.0 - self.lr * 0.0));
        for ((var, m), v) in self.vars.iter().zip(&mut self.m).zip(&mut self.v) {
            let Some(g) = grads.get(var.as_tensor()) else { continue };
            let g = g.contiguous()?;
            let next = {
                let (gs, gl) = g.storage_and_layout();
                let (ts, tl) = var.storage_and_layout();
                let (Storage::Cpu(gs), Storage::Cpu(ts)) = (&*gs, &*ts) else {
                    candle_core::bail!("Adam: CPU tensors only")
                };
                let (Some((g0, g1)), Some((t0, t1))) = (gl.contiguous_offsets(), tl.contiguous_offsets()) else {
                    candle_core::bail!("Adam: non-contiguous parameter or gradient")
                };
                let (gs, ts) = (&gs.as_slice::<f32>()?[g0..g1], &ts.as_slice::<f32>()?[t0..t1]);
                if gs.len() != m.len() || ts.len() != m.len() {
                    candle_core::bail!("Adam: gradient of {} values for {} parameters", gs.len(), m.len())
                }
                // Plain slice loops, so that they vectorise.
                for (m, &g) in m.iter_mut().zip(gs) {
                    *m = (*m * b1 + 0.0) + (g * nb1 + 0.0);
                }
                for (v, &g) in v.iter_mut().zip(gs) {
                    *v = (*v * b2 + 0.0) + ((g * g) * nb2 + 0.0);
                }
                m.iter()
                    .zip(v.iter())
                    .zip(ts)
                    .map(|((&m, &v), &theta)| {
                        let (m_hat, v_hat) = (m * scale_m + 0.0, v * scale_v + 0.0);
                        let adjusted = m_hat / (v_hat.sqrt() * 1.0 + eps);
                        (theta * keep + 0.0) - (adjusted * lr + 0.0)
                    })
                    .collect::<Vec<f32>>()
            };
            var.set(&Tensor::from_vec(next, var.shape(), &Device::Cpu)?)?;
        }
        Ok(())
    }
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

/// `Discriminator::logits` for training: the same values, cheaper gradients (see [`train_mlp`]).
fn train_logits(d: &Discriminator, x: &[Tensor; 4]) -> candle_core::Result<Tensor> {
    let enc = (0..4)
        .map(|g| train_mlp(&d.params, &format!("enc{g}"), 2, true, true, &x[g]))
        .collect::<candle_core::Result<Vec<_>>>()?;
    // The head's input is no data: its first layer needs the input's gradient.
    train_mlp(&d.params, "head", 2, false, false, &Tensor::cat(&enc, 1)?)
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
    let mut opt = Adam::new(d.params.vars.clone(), cfg.lr).map_err(ce)?;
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
    let positions: Vec<usize> = (0..train.len()).collect();
    for _ in 0..cfg.epochs {
        let order = weighted_draw(&train, &class, &mut rng);
        // The epoch's rows gathered once in draw order; each batch is a contiguous slice.
        let (ex, et) = (gather(&order)?, take(&all_t, &order)?);
        let loss = epoch(&positions, cfg.batch_size, |batch| {
            let (start, len) = (batch[0], batch.len());
            let loss = (|| {
                let [a, b, c, e] = &ex;
                let x = [
                    a.narrow(0, start, len)?,
                    b.narrow(0, start, len)?,
                    c.narrow(0, start, len)?,
                    e.narrow(0, start, len)?,
                ];
                soft_ce(&train_logits(&d, &x)?, &et.narrow(0, start, len)?)
            })()
            .map_err(ce)?;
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
    let mut opt = Adam::new(e.params.vars.clone(), cfg.lr).map_err(ce)?;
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
    let mut opt = Adam::new(r.params.vars.clone(), cfg.lr).map_err(ce)?;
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

#[cfg(test)]
mod tests {
    use candle_nn::{AdamW, Optimizer, ParamsAdamW};

    use super::*;

    fn bits(t: &Tensor) -> Vec<u32> {
        t.flatten_all().unwrap().to_vec1::<f32>().unwrap().iter().map(|v| v.to_bits()).collect()
    }

    #[test]
    fn train_mlp_is_candle_linear_bit_for_bit() {
        // Outputs and weight gradients of the training forward pass against `Mlp::forward`
        // (candle's Linear, broadcast_add, relu), with and without a data input, on a batch
        // sliced out of a larger tensor (as the trainers do).
        let layers = crate::attribution::nn::mlp_layers("m", &[5, 7, 6, 3]);
        let x_all =
            Tensor::from_vec((0..60).map(|i| (i as f32 * 0.71).sin()).collect::<Vec<_>>(), (12, 5), &Device::Cpu)
                .unwrap();
        let x = x_all.narrow(0, 3, 8).unwrap();
        for (final_relu, data_input) in [(false, true), (true, true), (false, false)] {
            let (p, q) = (Params::init(&layers, 3).unwrap(), Params::init(&layers, 3).unwrap());
            let ours = train_mlp(&p, "m", 3, final_relu, data_input, &x).unwrap();
            let theirs = q.mlp("m", 3, final_relu).unwrap().forward(&x).unwrap();
            assert_eq!(bits(&ours), bits(&theirs));
            let (g, h) = (ours.sqr().unwrap().sum_all().unwrap().backward().unwrap(), {
                theirs.sqr().unwrap().sum_all().unwrap().backward().unwrap()
            });
            for (a, b) in p.vars.iter().zip(&q.vars) {
                assert_eq!(bits(g.get(a).unwrap()), bits(h.get(b).unwrap()));
            }
        }
    }

    #[test]
    fn adam_is_candle_adamw_bit_for_bit() {
        // A small MLP trained a few steps with each optimiser from the same weights.
        let make = || -> Vec<Var> {
            let mut rng = ChaCha8Rng::seed_from_u64(7);
            [(6usize, 5usize), (6, 1), (3, 6), (3, 1)]
                .iter()
                .map(|&(r, c)| {
                    let v: Vec<f32> = (0..r * c).map(|_| rng.random::<f32>() - 0.5).collect();
                    Var::from_vec(v, (r, c), &Device::Cpu).unwrap()
                })
                .collect()
        };
        let x = Tensor::from_vec((0..40).map(|i| (i as f32 * 0.37).sin()).collect::<Vec<_>>(), (8, 5), &Device::Cpu)
            .unwrap();
        let loss = |p: &[Var]| -> Tensor {
            let h = x.matmul(&p[0].t().unwrap()).unwrap().broadcast_add(&p[1].t().unwrap()).unwrap().relu().unwrap();
            let y = h.matmul(&p[2].t().unwrap()).unwrap().broadcast_add(&p[3].t().unwrap()).unwrap();
            (y - 0.3).unwrap().sqr().unwrap().mean_all().unwrap()
        };
        let (a, b) = (make(), make());
        let mut ours = Adam::new(a.clone(), 1e-2).unwrap();
        let mut theirs =
            AdamW::new(b.clone(), ParamsAdamW { lr: 1e-2, weight_decay: 0.0, ..Default::default() }).unwrap();
        for _ in 0..25 {
            ours.backward_step(&loss(&a)).unwrap();
            theirs.backward_step(&loss(&b)).unwrap();
        }
        for (p, q) in a.iter().zip(&b) {
            let (p, q): (Vec<f32>, Vec<f32>) =
                (p.flatten_all().unwrap().to_vec1().unwrap(), q.flatten_all().unwrap().to_vec1().unwrap());
            assert_eq!(
                p.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                q.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
            );
        }
    }
}
