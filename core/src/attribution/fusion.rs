//! D/E fusion: `p_fuse = (1 − α)·p_D + α·p̃_E` (paper Sec. 4.3, Appendix A.2).
//!
//! The *confidence* of D on a sample is its largest probability, `c = max_m p_D(m)`, in
//! `[1/3, 1]`. Two rules choose `α` from it:
//!
//! - [`FusionRule::Linear`]: `α = clamp((1 − c) / (1 − 1/3), 0, 1) = clamp(1.5·(1 − c), 0, 1)`:
//!   a certain D (`c = 1`) gets `α = 0` (D alone), a uniform D (`c = 1/3`) gets `α = 1`
//!   (the neighbourhood prior alone), linearly in between.
//! - [`FusionRule::Switch`] (the paper's setting): `α = 0` when `c ≥` the confidence threshold
//!   (default 0.97), else `α = 1` — D is kept when it is confident and replaced by the
//!   neighbourhood prior when it is not.
//!
//! The *scope* says which samples the rule may touch; outside it `α = 0` (`p_fuse = p_D`):
//!
//! - [`FusionScope::All`]: every sample.
//! - [`FusionScope::G2pTop2`] (the paper's setting, `g2p_top2`): only samples whose two most
//!   probable modes under D are G2 and P (in either order) — the pair the weak labels find
//!   hardest to separate; G1 decisions, which rest on direct functional evidence, stay D's.
//!
//! Without a prior (empty bank), `α = 0`.
//!
//! ```
//! use gtpfa::attribution::fusion::{FusionConfig, FusionRule, FusionScope, fuse};
//! let linear = FusionConfig { rule: FusionRule::Linear, scope: FusionScope::All, ..Default::default() };
//! let out = fuse([0.6, 0.2, 0.2], Some([0.0, 0.0, 1.0]), &linear);
//! assert!((out.alpha - 0.6).abs() < 1e-6); // 1.5 · (1 − 0.6)
//! assert!((out.p[2] - (0.4 * 0.2 + 0.6)).abs() < 1e-6);
//! ```

use serde::{Deserialize, Serialize};

use super::{Mode, ModeProbs};

/// How α follows from D's confidence.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FusionRule {
    /// `α = clamp(1.5·(1 − c), 0, 1)`.
    Linear,
    /// `α = 0` if `c ≥ threshold`, else 1.
    #[default]
    Switch,
}

/// Which samples are fused.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FusionScope {
    /// All samples.
    All,
    /// Only samples whose top-two modes under D are G2 and P.
    #[default]
    #[serde(rename = "g2p_top2")]
    G2pTop2,
}

/// Fusion settings (defaults: the paper's `switch`, `g2p_top2`, threshold 0.97).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct FusionConfig {
    /// The rule.
    pub rule: FusionRule,
    /// The scope.
    pub scope: FusionScope,
    /// Confidence threshold of [`FusionRule::Switch`].
    pub confidence_threshold: f32,
}

impl Default for FusionConfig {
    fn default() -> Self {
        Self { rule: FusionRule::Switch, scope: FusionScope::G2pTop2, confidence_threshold: 0.97 }
    }
}

/// D's confidence: its largest probability.
pub fn confidence(p: ModeProbs) -> f32 {
    p.iter().copied().fold(f32::NEG_INFINITY, f32::max)
}

/// The two most probable modes, most probable first (ties: G1, G2, P order).
///
/// ```
/// use gtpfa::attribution::{Mode, fusion::top2};
/// assert_eq!(top2([0.1, 0.3, 0.6]), (Mode::P, Mode::G2));
/// ```
pub fn top2(p: ModeProbs) -> (Mode, Mode) {
    let mut idx = [0usize, 1, 2];
    idx.sort_by(|&a, &b| p[b].total_cmp(&p[a]).then(a.cmp(&b)));
    (Mode::ALL[idx[0]], Mode::ALL[idx[1]])
}

/// The result of fusing one sample.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Fused {
    /// `p_fuse` over (G1, G2, P).
    pub p: ModeProbs,
    /// The α used.
    pub alpha: f32,
    /// D's confidence.
    pub confidence: f32,
    /// Whether the sample was in the scope.
    pub in_scope: bool,
}

/// α for a D output under `cfg` (before the scope and prior checks).
pub fn alpha(p_d: ModeProbs, cfg: &FusionConfig) -> f32 {
    let c = confidence(p_d);
    match cfg.rule {
        FusionRule::Linear => (1.5 * (1.0 - c)).clamp(0.0, 1.0),
        FusionRule::Switch => {
            if c >= cfg.confidence_threshold {
                0.0
            } else {
                1.0
            }
        }
    }
}

/// Fuses D's output with the kNN prior (see the module docs).
///
/// ```
/// use gtpfa::attribution::fusion::{FusionConfig, fuse};
/// let cfg = FusionConfig::default(); // switch, g2p_top2, 0.97
/// // top two are G2 and P, confidence 0.6 < 0.97: E's prior replaces D
/// assert_eq!(fuse([0.1, 0.6, 0.3], Some([0.0, 0.2, 0.8]), &cfg).p, [0.0, 0.2, 0.8]);
/// // top two are G1 and G2: out of scope, D is kept
/// assert_eq!(fuse([0.5, 0.4, 0.1], Some([0.0, 0.2, 0.8]), &cfg).p, [0.5, 0.4, 0.1]);
/// // confident D: kept
/// assert_eq!(fuse([0.0, 0.98, 0.02], Some([0.0, 0.2, 0.8]), &cfg).p, [0.0, 0.98, 0.02]);
/// ```
pub fn fuse(p_d: ModeProbs, p_e: Option<ModeProbs>, cfg: &FusionConfig) -> Fused {
    let c = confidence(p_d);
    let in_scope = match cfg.scope {
        FusionScope::All => true,
        FusionScope::G2pTop2 => {
            let (a, b) = top2(p_d);
            matches!((a, b), (Mode::G2, Mode::P) | (Mode::P, Mode::G2))
        }
    };
    let Some(p_e) = p_e.filter(|_| in_scope) else {
        return Fused { p: p_d, alpha: 0.0, confidence: c, in_scope };
    };
    let a = alpha(p_d, cfg);
    let p: ModeProbs = std::array::from_fn(|m| (1.0 - a) * p_d[m] + a * p_e[m]);
    Fused { p, alpha: a, confidence: c, in_scope }
}
