//! Routing the diagnosis to the grasp side or the planning side (paper Sec. 4.4,
//! Appendix A.3–A.4).
//!
//! - Per sample: `w_G = p_fuse(G1) + p_fuse(G2)` and `w_P = p_fuse(P)`
//!   ([`super::responsibility`]); `w_P` weights the sample in the downstream trainer's loss.
//! - Per grasp condition: the means `p̄_P(g)`, `p̄_G1(g)`, `p̄_G2(g)` over its diagnosed samples
//!   ([`per_grasp_means`]), and `n(g)`, their number.
//! - The hard-P set ([`hard_p`]): conditions with `p̄_P ≥ δ_P`, `p̄_G1 ≤ δ_G1`, `p̄_G2 ≤ δ_G2`
//!   and `n ≥ n_min` (all bounds inclusive), highest `p̄_P` first (ties: lower grasp index),
//!   at most `max_starts`.
//! - The reshaped start distribution ([`reshape`]): `μ_ρ = (1 − ρ)·μ_full + ρ·μ_hardP`, both
//!   uniform over their sets, with importance weights `ω_ρ(g) = μ_ρ(g) / μ_full(g)`, i.e.
//!   `1 − ρ + ρ·N/H` on the `H` hard-P conditions of a pool of `N` and `1 − ρ` elsewhere. With
//!   no hard-P condition `μ_ρ = μ_full`. Evaluation always uses `ρ = 0`.
//!
//! ```
//! use gtpfa::attribution::routing::reshape;
//! let d = reshape(&[0, 1, 2, 3], &[2], 0.2).unwrap();
//! assert!((d.mu[2] - (0.8 / 4.0 + 0.2)).abs() < 1e-12);
//! assert!((d.weight[2] - (0.8 + 0.2 * 4.0)).abs() < 1e-12);
//! assert!((d.weight[0] - 0.8).abs() < 1e-12);
//! ```

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::ModeProbs;
use crate::error::{Error, Location, Result};

/// The mean fused diagnosis of one grasp condition.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GraspRisk {
    /// The grasp condition.
    pub grasp_index: usize,
    /// Number of diagnosed samples `n(g)`.
    pub n: usize,
    /// `p̄_G1(g)`.
    pub p_g1: f32,
    /// `p̄_G2(g)`.
    pub p_g2: f32,
    /// `p̄_P(g)`.
    pub p_p: f32,
}

/// Per-condition means of `p_fuse` over `(grasp_index, p_fuse)` samples, ordered by grasp index.
///
/// ```
/// use gtpfa::attribution::routing::per_grasp_means;
/// let m = per_grasp_means(&[(3, [0.0, 0.2, 0.8]), (3, [0.2, 0.2, 0.6]), (1, [1.0, 0.0, 0.0])]);
/// assert_eq!((m[0].grasp_index, m[1].grasp_index, m[1].n), (1, 3, 2));
/// assert!((m[1].p_p - 0.7).abs() < 1e-6);
/// ```
pub fn per_grasp_means(samples: &[(usize, ModeProbs)]) -> Vec<GraspRisk> {
    let mut acc: BTreeMap<usize, (usize, [f64; 3])> = BTreeMap::new();
    for &(g, p) in samples {
        let e = acc.entry(g).or_insert((0, [0.0; 3]));
        e.0 += 1;
        for (acc_m, p_m) in e.1.iter_mut().zip(p) {
            *acc_m += f64::from(p_m);
        }
    }
    acc.into_iter()
        .map(|(grasp_index, (n, s))| {
            #[allow(clippy::cast_precision_loss, clippy::cast_possible_truncation)]
            let mean = |m: usize| (s[m] / n as f64) as f32;
            GraspRisk { grasp_index, n, p_g1: mean(0), p_g2: mean(1), p_p: mean(2) }
        })
        .collect()
}

/// Hard-P screening thresholds (defaults: the paper's).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct HardPConfig {
    /// δ_P: lower bound on `p̄_P` (0.65).
    pub delta_p: f32,
    /// δ_G1: upper bound on `p̄_G1` (0.20).
    pub delta_g1: f32,
    /// δ_G2: upper bound on `p̄_G2` (0.25).
    pub delta_g2: f32,
    /// n_min: fewest diagnosed samples (5).
    pub n_min: usize,
    /// Most starts kept (200).
    pub max_starts: usize,
}

impl Default for HardPConfig {
    fn default() -> Self {
        Self { delta_p: 0.65, delta_g1: 0.20, delta_g2: 0.25, n_min: 5, max_starts: 200 }
    }
}

/// The hard-P conditions, highest `p̄_P` first (see the module docs).
///
/// ```
/// use gtpfa::attribution::routing::{GraspRisk, HardPConfig, hard_p};
/// let r = |g, n, p_g1, p_g2, p_p| GraspRisk { grasp_index: g, n, p_g1, p_g2, p_p };
/// let pool = [r(0, 5, 0.10, 0.20, 0.70), r(1, 4, 0.0, 0.0, 1.0), r(2, 9, 0.0, 0.10, 0.90)];
/// let hard: Vec<usize> = hard_p(&pool, &HardPConfig::default()).iter().map(|h| h.grasp_index).collect();
/// assert_eq!(hard, [2, 0]); // 1 has too few samples
/// ```
pub fn hard_p(risks: &[GraspRisk], cfg: &HardPConfig) -> Vec<GraspRisk> {
    let mut v: Vec<GraspRisk> = risks
        .iter()
        .filter(|r| r.p_p >= cfg.delta_p && r.p_g1 <= cfg.delta_g1 && r.p_g2 <= cfg.delta_g2 && r.n >= cfg.n_min)
        .copied()
        .collect();
    v.sort_by(|a, b| b.p_p.total_cmp(&a.p_p).then(a.grasp_index.cmp(&b.grasp_index)));
    v.truncate(cfg.max_starts);
    v
}

/// A start distribution over a pool of grasp conditions, with importance weights.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StartDistribution {
    /// The pool `G_full` (grasp indices).
    pub pool: Vec<usize>,
    /// ρ.
    pub rho: f64,
    /// `μ_full(g)` per pool entry (uniform).
    pub mu_full: Vec<f64>,
    /// `μ_ρ(g)` per pool entry.
    pub mu: Vec<f64>,
    /// `ω_ρ(g) = μ_ρ(g)/μ_full(g)` per pool entry.
    pub weight: Vec<f64>,
    /// Which pool entries are hard-P.
    pub hard: Vec<bool>,
}

impl StartDistribution {
    /// The pool entry for a uniform number `u ∈ [0, 1)` (inverse CDF of `μ_ρ`).
    ///
    /// ```
    /// let d = gtpfa::attribution::routing::reshape(&[10, 11], &[11], 0.5).unwrap();
    /// // μ_ρ = [0.25, 0.75]
    /// assert_eq!(d.sample(0.2), 10);
    /// assert_eq!(d.sample(0.3), 11);
    /// ```
    pub fn sample(&self, u: f64) -> usize {
        let mut acc = 0.0;
        for (g, m) in self.pool.iter().zip(&self.mu) {
            acc += m;
            if u < acc {
                return *g;
            }
        }
        self.pool.last().copied().unwrap_or(0)
    }
}

/// `μ_ρ` and `ω_ρ` over `pool` (see the module docs). Errors: `ρ ∉ [0, 1]`, an empty pool, or a
/// hard-P index that is not in the pool.
pub fn reshape(pool: &[usize], hard: &[usize], rho: f64) -> Result<StartDistribution> {
    let field = |f: &str| Location { row: None, field: Some(f.into()) };
    if !(0.0..=1.0).contains(&rho) {
        return Err(Error::invalid(field("rho"), format!("ρ must be in [0, 1], got {rho}")));
    }
    if pool.is_empty() {
        return Err(Error::invalid(field("pool"), "the start pool is empty"));
    }
    if let Some((row, g)) = hard.iter().enumerate().find(|(_, g)| !pool.contains(g)) {
        return Err(Error::invalid(
            Location::field(row, "grasp_index"),
            format!("hard-P start {g} is not in the pool"),
        ));
    }
    let is_hard: Vec<bool> = pool.iter().map(|g| hard.contains(g)).collect();
    let h = is_hard.iter().filter(|&&b| b).count();
    #[allow(clippy::cast_precision_loss)]
    let (n, hf) = (pool.len() as f64, h as f64);
    let rho_eff = if h == 0 { 0.0 } else { rho };
    let mu_full = vec![1.0 / n; pool.len()];
    let mu: Vec<f64> = is_hard.iter().map(|&b| (1.0 - rho_eff) / n + if b { rho_eff / hf } else { 0.0 }).collect();
    let weight = mu.iter().zip(&mu_full).map(|(m, f)| m / f).collect();
    Ok(StartDistribution { pool: pool.to_vec(), rho, mu_full, mu, weight, hard: is_hard })
}

/// Per-sample weights for the downstream trainer.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SampleWeight {
    /// Index of the record.
    pub record: usize,
    /// Its grasp condition.
    pub grasp_index: usize,
    /// Its trial.
    pub trial: u32,
    /// `w_G`.
    pub w_g: f32,
    /// `w_P`, the weight of the sample in the planning-side loss.
    pub w_p: f32,
}

/// What a downstream trainer needs: the hard-P starts, the start distribution and the per-sample
/// weights. Serialises to the `gtpfa.routing` JSON file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RoutingExport {
    /// Always `gtpfa.routing`.
    pub format: String,
    /// The screening thresholds used.
    pub hard_p_config: HardPConfig,
    /// The hard-P conditions with their mean diagnosis, highest `p̄_P` first.
    pub hard_p: Vec<GraspRisk>,
    /// Every diagnosed condition.
    pub per_grasp: Vec<GraspRisk>,
    /// The reshaped training start distribution.
    pub start_distribution: StartDistribution,
    /// Per-sample responsibility weights.
    pub samples: Vec<SampleWeight>,
}

/// Builds the routing export from diagnosed samples `(record, grasp_index, trial, p_fuse)` and
/// the start pool.
pub fn routing_export(
    samples: &[(usize, usize, u32, ModeProbs)],
    pool: &[usize],
    cfg: &HardPConfig,
    rho: f64,
) -> Result<RoutingExport> {
    let per_grasp = per_grasp_means(&samples.iter().map(|s| (s.1, s.3)).collect::<Vec<_>>());
    let hard = hard_p(&per_grasp, cfg);
    let start_distribution = reshape(pool, &hard.iter().map(|h| h.grasp_index).collect::<Vec<_>>(), rho)?;
    let samples = samples
        .iter()
        .map(|&(record, grasp_index, trial, p)| {
            let (w_g, w_p) = super::responsibility(p);
            SampleWeight { record, grasp_index, trial, w_g, w_p }
        })
        .collect();
    Ok(RoutingExport {
        format: "gtpfa.routing".into(),
        hard_p_config: *cfg,
        hard_p: hard,
        per_grasp,
        start_distribution,
        samples,
    })
}
