//! Exact k-nearest-neighbour diagnostic prior over an embedding bank (paper Sec. 4.3,
//! Appendix A.2).
//!
//! For a query embedding `e`, the `k` bank entries with the highest cosine similarity
//! `sim(e, e_j)` are the neighbours `N_k(e)` (ties: lower bank index first). Their weights are a
//! softmax of the similarities at temperature `t`,
//! `w_j = exp(sim(e, e_j)/t) / Σ_{ℓ ∈ N_k(e)} exp(sim(e, e_ℓ)/t)`, and the prior is the
//! weighted vote `p̃_E(m | e) = Σ_j w_j · target_j(m)`, where `target_j` is the neighbour's
//! label as a distribution over (G1, G2, P) — one-hot for hard labels, which gives the paper's
//! `Σ_j w_j 1{m_j = m}`, or a soft target.
//!
//! ```
//! use gtpfa::attribution::{Mode, knn::{EmbeddingBank, KnnConfig}};
//! let mut bank = EmbeddingBank::new(2);
//! bank.push(&[1.0, 0.0], Mode::P.one_hot()).unwrap();
//! bank.push(&[0.0, 1.0], Mode::G2.one_hot()).unwrap();
//! let prior = bank.prior(&[1.0, 0.0], &KnnConfig::default()).unwrap().unwrap();
//! // sims 1 and 0 at t = 0.2: w = e^5 / (e^5 + 1)
//! let w = 5f32.exp() / (5f32.exp() + 1.0);
//! assert!((prior.p[2] - w).abs() < 1e-6 && (prior.p[1] - (1.0 - w)).abs() < 1e-6);
//! ```

use serde::{Deserialize, Serialize};

use super::ModeProbs;
use crate::error::{Error, Location, Result};

/// Neighbourhood size and temperature.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct KnnConfig {
    /// `k` (default 25). A bank smaller than `k` uses all its entries.
    pub k: usize,
    /// Temperature `t` of the similarity softmax (default 0.2).
    pub temperature: f32,
}

impl Default for KnnConfig {
    fn default() -> Self {
        Self { k: 25, temperature: 0.2 }
    }
}

/// Cosine similarity of two vectors (0 when either is zero).
///
/// ```
/// assert!((gtpfa::attribution::knn::cosine(&[1.0, 1.0], &[2.0, 0.0]) - 0.5f32.sqrt()).abs() < 1e-6);
/// ```
pub fn cosine(a: &[f32], b: &[f32]) -> f32 {
    let dot: f32 = a.iter().zip(b).map(|(x, y)| x * y).sum();
    let na: f32 = a.iter().map(|x| x * x).sum::<f32>().sqrt();
    let nb: f32 = b.iter().map(|x| x * x).sum::<f32>().sqrt();
    if na == 0.0 || nb == 0.0 { 0.0 } else { dot / (na * nb) }
}

/// The neighbour weights `w_j`: softmax of `sims / t` (computed stably).
///
/// ```
/// let w = gtpfa::attribution::knn::neighbour_weights(&[0.9, 0.5], 0.2);
/// let e = (0.4f32 / 0.2).exp();
/// assert!((w[0] - e / (e + 1.0)).abs() < 1e-6);
/// ```
pub fn neighbour_weights(sims: &[f32], temperature: f32) -> Vec<f32> {
    let max = sims.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let ex: Vec<f32> = sims.iter().map(|s| ((s - max) / temperature).exp()).collect();
    let z: f32 = ex.iter().sum();
    ex.into_iter().map(|v| v / z).collect()
}

/// One neighbour of a query.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Neighbour {
    /// Index in the bank.
    pub index: usize,
    /// Cosine similarity to the query.
    pub sim: f32,
    /// Vote weight `w_j`.
    pub weight: f32,
}

/// The prior of one query.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct KnnPrior {
    /// `p̃_E` over (G1, G2, P).
    pub p: ModeProbs,
    /// The neighbours, most similar first.
    pub neighbours: Vec<Neighbour>,
}

/// A bank of unit-length embeddings with their mode targets.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EmbeddingBank {
    dim: usize,
    data: Vec<f32>,
    targets: Vec<ModeProbs>,
}

impl EmbeddingBank {
    /// An empty bank of `dim`-dimensional embeddings.
    pub fn new(dim: usize) -> Self {
        Self { dim, data: Vec::new(), targets: Vec::new() }
    }

    /// Embedding dimension.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Number of entries.
    pub fn len(&self) -> usize {
        self.targets.len()
    }

    /// Whether the bank is empty.
    pub fn is_empty(&self) -> bool {
        self.targets.is_empty()
    }

    /// The target of entry `j`.
    pub fn target(&self, j: usize) -> Option<ModeProbs> {
        self.targets.get(j).copied()
    }

    /// The (unit-length) embedding of entry `j`.
    pub fn embedding(&self, j: usize) -> Option<&[f32]> {
        (j < self.len()).then(|| &self.data[j * self.dim..(j + 1) * self.dim])
    }

    /// Adds an entry; the embedding is normalised to unit length. Errors (naming the entry's
    /// row): wrong length, a non-finite or zero vector, a target that is not a distribution.
    pub fn push(&mut self, e: &[f32], target: ModeProbs) -> Result<()> {
        let row = self.len();
        if e.len() != self.dim {
            return Err(Error::invalid(
                Location::field(row, "embedding"),
                format!("embedding has {} values, the bank holds {}-dimensional ones", e.len(), self.dim),
            ));
        }
        let n: f32 = e.iter().map(|x| x * x).sum::<f32>().sqrt();
        if !n.is_finite() || n == 0.0 {
            return Err(Error::invalid(Location::field(row, "embedding"), format!("embedding norm is {n}")));
        }
        let sum: f32 = target.iter().sum();
        if target.iter().any(|v| !v.is_finite() || *v < 0.0) || (sum - 1.0).abs() > 1e-3 {
            return Err(Error::invalid(
                Location::field(row, "target"),
                format!("target {target:?} is not a distribution over G1, G2, P"),
            ));
        }
        self.data.extend(e.iter().map(|x| x / n));
        self.targets.push(target);
        Ok(())
    }

    /// The exact kNN prior of `e`; `None` for an empty bank. Errors: wrong length,
    /// non-finite values, or a non-positive temperature.
    pub fn prior(&self, e: &[f32], cfg: &KnnConfig) -> Result<Option<KnnPrior>> {
        if e.len() != self.dim {
            return Err(Error::invalid(
                Location { row: None, field: Some("embedding".into()) },
                format!("query has {} values, the bank holds {}-dimensional ones", e.len(), self.dim),
            ));
        }
        if e.iter().any(|v| !v.is_finite()) {
            return Err(Error::invalid(Location { row: None, field: Some("embedding".into()) }, "non-finite query"));
        }
        if !(cfg.temperature > 0.0 && cfg.temperature.is_finite()) || cfg.k == 0 {
            return Err(Error::invalid(
                Location { row: None, field: Some("temperature".into()) },
                format!("kNN needs k ≥ 1 and a positive temperature, got k {} and t {}", cfg.k, cfg.temperature),
            ));
        }
        if self.is_empty() {
            return Ok(None);
        }
        let n: f32 = e.iter().map(|x| x * x).sum::<f32>().sqrt();
        let inv = if n > 0.0 { 1.0 / n } else { 0.0 };
        let mut sims: Vec<(usize, f32)> = (0..self.len())
            .map(|j| {
                let row = &self.data[j * self.dim..(j + 1) * self.dim];
                (j, row.iter().zip(e).map(|(a, b)| a * b).sum::<f32>() * inv)
            })
            .collect();
        sims.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
        sims.truncate(cfg.k);
        let weights = neighbour_weights(&sims.iter().map(|s| s.1).collect::<Vec<_>>(), cfg.temperature);
        let mut p = [0.0f32; 3];
        for (&(j, _), w) in sims.iter().zip(&weights) {
            for (pm, tm) in p.iter_mut().zip(self.targets[j]) {
                *pm += w * tm;
            }
        }
        let neighbours =
            sims.iter().zip(&weights).map(|(&(index, sim), &weight)| Neighbour { index, sim, weight }).collect();
        Ok(Some(KnnPrior { p, neighbours }))
    }
}
