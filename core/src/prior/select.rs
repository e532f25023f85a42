//! Grasp selection: `S = s_base + λ·s_prior − β·r`, ranking, top-k and argmax.

use serde::{Deserialize, Serialize};

use super::mask::{PriorVerdict, Verdict};
use crate::check::GraspReport;
use crate::grasp::Grasp;

/// A risk model `r_φ(z(g))`: the instability (FM-G2) risk of a candidate, from what is known
/// before execution. The attribution stage provides a learned one; [`NoRisk`] returns 0.
pub trait RiskModel {
    /// Risk in [0, 1] for a candidate with its geometry report and prior verdict.
    fn risk(&self, grasp: &Grasp, report: &GraspReport, prior: &PriorVerdict) -> f32;
}

/// The risk model before any is trained: always 0.
#[derive(Clone, Copy, Debug, Default)]
pub struct NoRisk;

impl RiskModel for NoRisk {
    fn risk(&self, _: &Grasp, _: &GraspReport, _: &PriorVerdict) -> f32 {
        0.0
    }
}

/// Weights of the selection score.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SelectionWeights {
    /// λ: strength of the task prior.
    pub lambda: f32,
    /// β: strength of the risk penalty.
    pub beta: f32,
}

impl Default for SelectionWeights {
    fn default() -> Self {
        Self { lambda: 1.0, beta: 1.0 }
    }
}

/// Every term of one candidate's score.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScoredCandidate {
    /// Index in the candidate list.
    pub index: usize,
    /// Passed the geometry checks.
    pub geometry_pass: bool,
    /// Prior verdict.
    pub verdict: Verdict,
    /// Base score.
    pub s_base: f32,
    /// Prior score.
    pub s_prior: f32,
    /// Risk.
    pub risk: f32,
    /// `S = s_base + λ·s_prior − β·risk`.
    pub score: f32,
    /// Why (geometry failure or prior rule), in words.
    pub reason: String,
    /// Short code of what decided.
    pub code: String,
}

impl ScoredCandidate {
    /// Whether the candidate can be selected (geometry passes, prior keeps or buffers).
    pub fn eligible(&self) -> bool {
        self.geometry_pass && self.verdict != Verdict::Drop
    }
}

/// Scores every candidate.
pub fn score_candidates(
    grasps: &[Grasp],
    reports: &[GraspReport],
    verdicts: &[PriorVerdict],
    weights: SelectionWeights,
    risk: &dyn RiskModel,
) -> Vec<ScoredCandidate> {
    grasps
        .iter()
        .zip(reports)
        .zip(verdicts)
        .enumerate()
        .map(|(index, ((g, r), v))| {
            let risk = risk.risk(g, r, v).clamp(0.0, 1.0);
            let score = r.s_base + weights.lambda * v.s_prior - weights.beta * risk;
            let (reason, code) = if r.pass {
                (v.reason.clone(), v.code.clone())
            } else {
                (format!("geometry: {}", r.summary()), "geometry".into())
            };
            ScoredCandidate {
                index,
                geometry_pass: r.pass,
                verdict: v.verdict,
                s_base: r.s_base,
                s_prior: v.s_prior,
                risk,
                score,
                reason,
                code,
            }
        })
        .collect()
}

/// Eligible candidates sorted by descending score (ties: lower index first), at most `k`.
pub fn top_k(scored: &[ScoredCandidate], k: usize) -> Vec<&ScoredCandidate> {
    let mut v: Vec<&ScoredCandidate> = scored.iter().filter(|s| s.eligible()).collect();
    v.sort_by(|a, b| b.score.total_cmp(&a.score).then(a.index.cmp(&b.index)));
    v.truncate(k);
    v
}

/// `g*`: the eligible candidate with the highest score.
///
/// ```
/// use gtpfa::prior::{ScoredCandidate, Verdict, argmax};
/// let c = |index, score, verdict| ScoredCandidate {
///     index, geometry_pass: true, verdict, s_base: score, s_prior: 0.0, risk: 0.0, score,
///     reason: String::new(), code: String::new(),
/// };
/// let all = [c(0, 0.9, Verdict::Drop), c(1, 0.5, Verdict::Keep), c(2, 0.7, Verdict::Buffer)];
/// assert_eq!(argmax(&all).unwrap().index, 2);
/// ```
pub fn argmax(scored: &[ScoredCandidate]) -> Option<&ScoredCandidate> {
    top_k(scored, 1).into_iter().next()
}
