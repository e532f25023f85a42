//! Failure attribution (paper Sec. 4.2–4.4, Appendix A.1–A.2): weak labels from repeated trials,
//! the discriminator D, the grasp-conditioned embedding E with its kNN prior, D/E fusion,
//! routing (responsibility weights, hard-P starts, reshaped start distribution), the risk head
//! r_φ and the metrics to judge them.
//!
//! Probabilities over failure modes are `[f32; 3]` in the order G1, G2, P ([`Mode::ALL`]).
//!
//! The pieces that need no network ([`labels`], [`knn`], [`fusion`], [`routing`], [`metrics`],
//! [`features`]) are plain Rust. The networks ([`nn`], feature `nn`) use candle on the CPU and
//! save as safetensors plus a JSON config; their training ([`train`], feature `train`) is seeded
//! and deterministic. All of it builds for `wasm32-unknown-unknown`.
//!
//! ```
//! use gtpfa::attribution::{Mode, fusion::{FusionConfig, fuse}};
//! let p_d = [0.05, 0.50, 0.45]; // D unsure between G2 and P
//! let p_e = [0.0, 0.1, 0.9]; // the neighbourhood says P
//! let out = fuse(p_d, Some(p_e), &FusionConfig::default());
//! assert_eq!(Mode::argmax(out.p), Mode::P);
//! ```

use serde::{Deserialize, Serialize};

pub mod features;
pub mod fusion;
pub mod knn;
pub mod labels;
pub mod metrics;
pub mod routing;
pub mod synthetic;

#[cfg(feature = "nn")]
pub mod nn;
#[cfg(feature = "train")]
pub mod train;

/// A failure mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub enum Mode {
    /// FM-G1: task-irrelevant contact or functional mismatch of the grasp.
    #[serde(rename = "G1")]
    G1,
    /// FM-G2: unstable grasp, slip or drop during execution.
    #[serde(rename = "G2")]
    G2,
    /// FM-P: downstream planning/control insufficiency.
    #[serde(rename = "P")]
    P,
}

impl Mode {
    /// All modes in the canonical order G1, G2, P.
    pub const ALL: [Mode; 3] = [Mode::G1, Mode::G2, Mode::P];

    /// Position in [`Mode::ALL`] and in every probability vector.
    pub fn index(self) -> usize {
        match self {
            Mode::G1 => 0,
            Mode::G2 => 1,
            Mode::P => 2,
        }
    }

    /// The mode at position `i` (0, 1 or 2), `None` otherwise.
    pub fn from_index(i: usize) -> Option<Mode> {
        Mode::ALL.get(i).copied()
    }

    /// Short name: `G1`, `G2` or `P`.
    pub fn name(self) -> &'static str {
        match self {
            Mode::G1 => "G1",
            Mode::G2 => "G2",
            Mode::P => "P",
        }
    }

    /// The one-hot probability vector of this mode.
    pub fn one_hot(self) -> [f32; 3] {
        let mut p = [0.0; 3];
        p[self.index()] = 1.0;
        p
    }

    /// The most probable mode (ties: the earlier mode in G1, G2, P order).
    ///
    /// ```
    /// use gtpfa::attribution::Mode;
    /// assert_eq!(Mode::argmax([0.2, 0.4, 0.4]), Mode::G2);
    /// ```
    pub fn argmax(p: [f32; 3]) -> Mode {
        let mut best = 0;
        for i in 1..3 {
            if p[i] > p[best] {
                best = i;
            }
        }
        Mode::ALL[best]
    }
}

impl std::fmt::Display for Mode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Probability vector over (G1, G2, P).
pub type ModeProbs = [f32; 3];

/// Grasp-side and planning-side responsibility of one sample: `w_G = p(G1) + p(G2)`,
/// `w_P = p(P)` (paper Sec. 4.4).
///
/// ```
/// let (w_g, w_p) = gtpfa::attribution::responsibility([0.1, 0.2, 0.7]);
/// assert!((w_g - 0.3).abs() < 1e-6 && (w_p - 0.7).abs() < 1e-6);
/// ```
pub fn responsibility(p: ModeProbs) -> (f32, f32) {
    (p[0] + p[1], p[2])
}
