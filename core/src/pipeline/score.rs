//! The scoring stage: `S = s_base + λ·s_prior − β·r`, the overall verdict ([`Bucket`]),
//! ranking, top-k and argmax.

use serde::{Deserialize, Serialize};

use crate::check::GraspReport;
use crate::grasp::Grasp;
use crate::prior::{PriorVerdict, Verdict};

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

/// Where one candidate ended: the overall verdict of the pipeline.
///
/// A geometry failure is never kept, whatever the prior says: its bucket is
/// [`Bucket::GeometryFail`]; otherwise the bucket is the prior's verdict.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Bucket {
    /// Failed the geometry checks (whatever the prior's verdict).
    GeometryFail,
    /// Passed the geometry checks and the prior keeps it.
    Keep,
    /// Passed the geometry checks; the prior puts it in the buffer band.
    Buffer,
    /// Passed the geometry checks; the prior drops it.
    Drop,
}

impl Bucket {
    /// Every bucket, in report order.
    pub const ALL: [Self; 4] = [Self::GeometryFail, Self::Keep, Self::Buffer, Self::Drop];

    /// The overall verdict of a candidate from its geometry result and the prior's verdict.
    ///
    /// ```
    /// use gtpfa::pipeline::Bucket;
    /// use gtpfa::prior::Verdict;
    /// assert_eq!(Bucket::new(false, Verdict::Keep), Bucket::GeometryFail);
    /// assert_eq!(Bucket::new(true, Verdict::Buffer), Bucket::Buffer);
    /// ```
    pub fn new(geometry_pass: bool, prior: Verdict) -> Self {
        match (geometry_pass, prior) {
            (false, _) => Self::GeometryFail,
            (true, Verdict::Keep) => Self::Keep,
            (true, Verdict::Buffer) => Self::Buffer,
            (true, Verdict::Drop) => Self::Drop,
        }
    }

    /// The bucket of a scored candidate.
    pub fn of(s: &ScoredCandidate) -> Self {
        Self::new(s.geometry_pass, s.prior_verdict)
    }

    /// Lower-case name, as in reports (`geometry_fail`, `keep`, `buffer`, `drop`).
    pub fn name(self) -> &'static str {
        match self {
            Self::GeometryFail => "geometry_fail",
            Self::Keep => "keep",
            Self::Buffer => "buffer",
            Self::Drop => "drop",
        }
    }
}

/// Every term of one candidate's score.
///
/// Serialised with both verdicts: `verdict` is the overall one ([`Bucket`]: a geometry failure
/// is `geometry_fail`, never `keep`) and `prior_verdict` is the prior's own.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(into = "ScoredRow")]
pub struct ScoredCandidate {
    /// Index in the candidate list.
    pub index: usize,
    /// Passed the geometry checks.
    pub geometry_pass: bool,
    /// The prior's own verdict (also for candidates that fail the geometry checks; see
    /// [`ScoredCandidate::verdict`] for the overall one).
    pub prior_verdict: Verdict,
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

/// The serialised form of a [`ScoredCandidate`]: both verdicts, named apart.
#[derive(Serialize)]
struct ScoredRow {
    index: usize,
    geometry_pass: bool,
    verdict: Bucket,
    prior_verdict: Verdict,
    s_base: f32,
    s_prior: f32,
    risk: f32,
    score: f32,
    reason: String,
    code: String,
}

impl From<ScoredCandidate> for ScoredRow {
    fn from(s: ScoredCandidate) -> Self {
        Self {
            verdict: s.verdict(),
            index: s.index,
            geometry_pass: s.geometry_pass,
            prior_verdict: s.prior_verdict,
            s_base: s.s_base,
            s_prior: s.s_prior,
            risk: s.risk,
            score: s.score,
            reason: s.reason,
            code: s.code,
        }
    }
}

impl ScoredCandidate {
    /// Whether the candidate can be selected (geometry passes, prior keeps or buffers).
    pub fn eligible(&self) -> bool {
        matches!(self.verdict(), Bucket::Keep | Bucket::Buffer)
    }

    /// The overall verdict: [`Bucket::GeometryFail`] for a geometry failure, else the prior's.
    pub fn verdict(&self) -> Bucket {
        Bucket::of(self)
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
                prior_verdict: v.verdict,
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
/// use gtpfa::pipeline::{ScoredCandidate, argmax};
/// use gtpfa::prior::Verdict;
/// let c = |index, score, prior_verdict| ScoredCandidate {
///     index, geometry_pass: true, prior_verdict, s_base: score, s_prior: 0.0, risk: 0.0, score,
///     reason: String::new(), code: String::new(),
/// };
/// let all = [c(0, 0.9, Verdict::Drop), c(1, 0.5, Verdict::Keep), c(2, 0.7, Verdict::Buffer)];
/// assert_eq!(argmax(&all).unwrap().index, 2);
/// ```
pub fn argmax(scored: &[ScoredCandidate]) -> Option<&ScoredCandidate> {
    top_k(scored, 1).into_iter().next()
}
