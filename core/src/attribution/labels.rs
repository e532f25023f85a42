//! Weak failure-attribution labels from repeated trials (paper Sec. 4.2, Appendix A.1).
//!
//! Each valid episode (status `ok`) of a grasp condition `g` gets one [`WeakLabel`]. The rules
//! are applied in the paper's order, "separate G1 first, then distinguish P from G2":
//!
//! 1. **Success** — the episode ended in success (`success_at_end`). Kept for class balance
//!    and as the success class of the embedding's objective; no failure mode.
//! 2. **FM-G1** — functional/contact-region evidence in this episode: ξ says the tool's
//!    functional part was blocked (`xi.functional_blocked`), or a post-grasp contact in `x_g`
//!    lies on one of the object's functional parts.
//! 3. **FM-P** — otherwise, if `q_end(g) ≥ θ_high`: the task is usually achievable with this
//!    grasp, so this failure is put on the planner.
//! 4. **FM-G2** — otherwise, if `q_end(g) ≤ θ_low` *and* there is instability evidence: the
//!    episode dropped or slipped the object, or (with [`LabelConfig::never_held_is_unstable`])
//!    never held it after closing, or the condition's `frac_unstable ≥`
//!    [`LabelConfig::frac_unstable_min`]. Without evidence the episode is
//!    [`LabelKind::NoEvidence`] and is not used.
//! 5. **Middle band** `θ_low < q_end < θ_high` — [`MiddleBand::Discard`] drops the episode
//!    ([`LabelKind::Ambiguous`]); [`MiddleBand::Soft`] gives it the soft target
//!    `[0, 1 − t, t]` with `t = (q_end − θ_low)/(θ_high − θ_low)` when there is instability
//!    evidence, and `[0, 0, 1]` when there is none (G2 always needs evidence).
//!
//! With `θ_low = θ_high` the middle band is empty: rule 3 takes `q_end ≥ θ`, rule 4 the rest.
//!
//! ```
//! use gtpfa::attribution::{Mode, labels::{LabelConfig, LabelKind, weak_labels}};
//! use gtpfa::episode::{EpisodeRecord, EpisodeStatus};
//! let mut recs = Vec::new();
//! for trial in 0..5 {
//!     let mut r = EpisodeRecord::failed("t", "T-v1", 0, trial, 0, "x");
//!     r.status = EpisodeStatus::Ok;
//!     r.error = None;
//!     r.success_at_end = trial < 4; // q_end = 0.8 = θ_high
//!     recs.push(r);
//! }
//! let set = weak_labels(&recs, &[], &LabelConfig::default()).unwrap();
//! assert_eq!(set.labels[4].kind, LabelKind::Mode(Mode::P));
//! assert_eq!(set.counts.success, 4);
//! ```

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::{Mode, ModeProbs};
use crate::episode::{EpisodeRecord, GraspStats, grasp_stats};
use crate::error::{Error, Location, Result};

/// What to do with failures in the ambiguous band `θ_low < q_end < θ_high`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MiddleBand {
    /// Leave them out (the paper's default).
    #[default]
    Discard,
    /// Give them a soft G2/P target (see the module docs).
    Soft,
}

/// Thresholds and options of the labelling rule.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct LabelConfig {
    /// θ_low (default 0.2).
    pub theta_low: f32,
    /// θ_high (default 0.8).
    pub theta_high: f32,
    /// Treatment of the middle band.
    pub middle: MiddleBand,
    /// A condition whose `frac_unstable` is at least this counts as instability evidence for
    /// all its failures (default 0.25, the paper's "G2 fraction threshold").
    pub frac_unstable_min: f32,
    /// An episode in which the object was never held after closing counts as instability
    /// evidence (the limiting case of a slip at the first step). Default `true`; set `false`
    /// for the paper's literal "drop or slip" reading.
    pub never_held_is_unstable: bool,
}

impl Default for LabelConfig {
    fn default() -> Self {
        Self {
            theta_low: 0.2,
            theta_high: 0.8,
            middle: MiddleBand::Discard,
            frac_unstable_min: 0.25,
            never_held_is_unstable: true,
        }
    }
}

impl LabelConfig {
    /// The same options with other thresholds.
    pub fn with_thresholds(self, theta_low: f32, theta_high: f32) -> Self {
        Self { theta_low, theta_high, ..self }
    }

    /// Checks `0 ≤ θ_low ≤ θ_high ≤ 1` and finite values.
    pub fn validate(&self) -> Result<()> {
        let bad =
            |field: &str, msg: String| Err(Error::invalid(Location { row: None, field: Some(field.into()) }, msg));
        for (name, v) in [
            ("theta_low", self.theta_low),
            ("theta_high", self.theta_high),
            ("frac_unstable_min", self.frac_unstable_min),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return bad(name, format!("{name} must be in [0, 1], got {v}"));
            }
        }
        if self.theta_low > self.theta_high {
            return bad("theta_low", format!("theta_low {} is above theta_high {}", self.theta_low, self.theta_high));
        }
        Ok(())
    }
}

/// The class an episode was given.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LabelKind {
    /// A successful episode (no failure mode).
    Success,
    /// A high-confidence failure mode.
    Mode(Mode),
    /// A middle-band failure with a soft G2/P target ([`MiddleBand::Soft`]).
    Soft,
    /// A middle-band failure left out ([`MiddleBand::Discard`]).
    Ambiguous,
    /// A failure with `q_end ≤ θ_low` but no instability evidence: left out.
    NoEvidence,
}

/// The weak label of one episode.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct WeakLabel {
    /// Index of the record in the input slice.
    pub record: usize,
    /// Its grasp condition.
    pub grasp_index: usize,
    /// Its trial.
    pub trial: u32,
    /// The class.
    pub kind: LabelKind,
    /// Target distribution over (G1, G2, P) for failures used in training: one-hot for
    /// [`LabelKind::Mode`], soft for [`LabelKind::Soft`], `None` otherwise.
    pub target: Option<ModeProbs>,
    /// The episode's `success_at_end`.
    pub success: bool,
    /// `q_end` of its condition.
    pub q_end: f32,
    /// Which rule decided, in words (`functional part blocked`, `q_end ≥ θ_high`, …).
    pub rule: &'static str,
}

impl WeakLabel {
    /// The hard failure mode, for [`LabelKind::Mode`] labels.
    pub fn mode(&self) -> Option<Mode> {
        match self.kind {
            LabelKind::Mode(m) => Some(m),
            _ => None,
        }
    }

    /// Whether the label is usable for supervised training (success, hard or soft mode).
    pub fn is_kept(&self) -> bool {
        matches!(self.kind, LabelKind::Success | LabelKind::Mode(_) | LabelKind::Soft)
    }
}

/// How many episodes got each class.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct LabelCounts {
    /// FM-G1 labels.
    pub g1: usize,
    /// FM-G2 labels.
    pub g2: usize,
    /// FM-P labels.
    pub p: usize,
    /// Successful episodes.
    pub success: usize,
    /// Soft middle-band labels.
    pub soft: usize,
    /// Middle-band failures left out.
    pub ambiguous: usize,
    /// Low-`q_end` failures without instability evidence, left out.
    pub no_evidence: usize,
    /// Records without an outcome (status `error`), not labelled.
    pub skipped: usize,
}

/// In words, for messages: `G1 1, G2 0, P 0, soft 0, success 3, ambiguous 4, no evidence 0,
/// no outcome 0`.
impl std::fmt::Display for LabelCounts {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "G1 {}, G2 {}, P {}, soft {}, success {}, ambiguous {}, no evidence {}, no outcome {}",
            self.g1, self.g2, self.p, self.soft, self.success, self.ambiguous, self.no_evidence, self.skipped
        )
    }
}

impl LabelCounts {
    /// Failures with a usable (hard or soft) target.
    pub fn labelled_failures(&self) -> usize {
        self.g1 + self.g2 + self.p + self.soft
    }

    /// Fraction of failed episodes with a usable target (label coverage), 0 when no failures.
    pub fn coverage(&self) -> f32 {
        let failures = self.labelled_failures() + self.ambiguous + self.no_evidence;
        if failures == 0 {
            0.0
        } else {
            #[allow(clippy::cast_precision_loss)]
            let c = self.labelled_failures() as f32 / failures as f32;
            c
        }
    }
}

/// The labels of a set of records.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LabelSet {
    /// One label per valid record, in record order.
    pub labels: Vec<WeakLabel>,
    /// Per-condition statistics the rule used, ordered by grasp index.
    pub stats: Vec<GraspStats>,
    /// Counts per class.
    pub counts: LabelCounts,
    /// The configuration used.
    pub config: LabelConfig,
}

impl LabelSet {
    /// The labels kept for training (success, hard or soft mode).
    pub fn kept(&self) -> impl Iterator<Item = &WeakLabel> {
        self.labels.iter().filter(|l| l.is_kept())
    }
}

/// Whether the episode shows functional/contact-region evidence (rule 2).
pub fn functional_evidence(rec: &EpisodeRecord, functional_parts: &[String]) -> bool {
    rec.xi.functional_blocked
        || rec.x_g.as_ref().is_some_and(|x| {
            x.contacts.iter().any(|c| c.part.as_ref().is_some_and(|p| functional_parts.iter().any(|f| f == p)))
        })
}

/// Whether the episode (or its condition) shows instability evidence (rule 4).
pub fn instability_evidence(rec: &EpisodeRecord, stats: &GraspStats, cfg: &LabelConfig) -> bool {
    rec.xi.dropped
        || rec.xi.slipped
        || (cfg.never_held_is_unstable && !rec.xi.grasped)
        || stats.frac_unstable >= cfg.frac_unstable_min
}

/// Labels every valid record (see the module docs for the rule). `functional_parts` are the
/// names of the task object's functional parts (`ObjectModel::spec.functional_parts`).
///
/// Errors: an invalid configuration (names the field).
pub fn weak_labels(records: &[EpisodeRecord], functional_parts: &[String], cfg: &LabelConfig) -> Result<LabelSet> {
    cfg.validate()?;
    let stats = grasp_stats(records);
    let by_index: BTreeMap<usize, &GraspStats> = stats.iter().map(|s| (s.grasp_index, s)).collect();
    let mut counts = LabelCounts::default();
    let mut labels = Vec::with_capacity(records.len());
    for (i, rec) in records.iter().enumerate() {
        if !rec.is_ok() {
            counts.skipped += 1;
            continue;
        }
        let Some(s) = by_index.get(&rec.grasp_index) else {
            counts.skipped += 1;
            continue;
        };
        let q = s.q_end;
        let (kind, target, rule) = if rec.success_at_end {
            (LabelKind::Success, None, "success at end")
        } else if functional_evidence(rec, functional_parts) {
            (LabelKind::Mode(Mode::G1), Some(Mode::G1.one_hot()), "functional part blocked or contacted")
        } else if q >= cfg.theta_high {
            (LabelKind::Mode(Mode::P), Some(Mode::P.one_hot()), "q_end ≥ θ_high")
        } else if q <= cfg.theta_low {
            if instability_evidence(rec, s, cfg) {
                (LabelKind::Mode(Mode::G2), Some(Mode::G2.one_hot()), "q_end ≤ θ_low with instability")
            } else {
                (LabelKind::NoEvidence, None, "q_end ≤ θ_low without instability evidence")
            }
        } else {
            match cfg.middle {
                MiddleBand::Discard => (LabelKind::Ambiguous, None, "θ_low < q_end < θ_high"),
                MiddleBand::Soft => {
                    let t = (q - cfg.theta_low) / (cfg.theta_high - cfg.theta_low);
                    let target = if instability_evidence(rec, s, cfg) { [0.0, 1.0 - t, t] } else { Mode::P.one_hot() };
                    (LabelKind::Soft, Some(target), "θ_low < q_end < θ_high, soft")
                }
            }
        };
        match kind {
            LabelKind::Success => counts.success += 1,
            LabelKind::Mode(Mode::G1) => counts.g1 += 1,
            LabelKind::Mode(Mode::G2) => counts.g2 += 1,
            LabelKind::Mode(Mode::P) => counts.p += 1,
            LabelKind::Soft => counts.soft += 1,
            LabelKind::Ambiguous => counts.ambiguous += 1,
            LabelKind::NoEvidence => counts.no_evidence += 1,
        }
        labels.push(WeakLabel {
            record: i,
            grasp_index: rec.grasp_index,
            trial: rec.trial,
            kind,
            target,
            success: rec.success_at_end,
            q_end: q,
            rule,
        });
    }
    Ok(LabelSet { labels, stats, counts, config: *cfg })
}

/// The eight `(θ_low, θ_high)` pairs of the threshold sensitivity study, from the conservative
/// `(0.2, 0.8)` to the band-free `(0.45, 0.45)`. The paper names `(0.2, 0.8)`, `(0.2, 0.7)`,
/// `(0.3, 0.7)`, `(0.3, 0.6)` and `(0.45, 0.45)`; the other three narrow the band in between.
pub const THRESHOLD_SWEEP: [(f32, f32); 8] =
    [(0.2, 0.8), (0.2, 0.7), (0.3, 0.7), (0.3, 0.6), (0.35, 0.6), (0.4, 0.6), (0.4, 0.5), (0.45, 0.45)];

/// One row of a threshold sweep.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepRow<T> {
    /// θ_low.
    pub theta_low: f32,
    /// θ_high.
    pub theta_high: f32,
    /// Label counts at these thresholds.
    pub counts: LabelCounts,
    /// What `evaluate` returned (e.g. the fused macro-F1 of models trained on these labels).
    pub value: T,
}

/// Re-labels the records at each threshold pair (other options from `base`) and calls
/// `evaluate` on each label set, e.g. to train D and E and measure macro-F1.
///
/// ```
/// use gtpfa::attribution::labels::{LabelConfig, THRESHOLD_SWEEP, threshold_sweep};
/// let rows = threshold_sweep(&[], &[], &LabelConfig::default(), &THRESHOLD_SWEEP, |s| s.labels.len()).unwrap();
/// assert_eq!(rows.len(), 8);
/// assert_eq!((rows[7].theta_low, rows[7].theta_high), (0.45, 0.45));
/// ```
pub fn threshold_sweep<T>(
    records: &[EpisodeRecord],
    functional_parts: &[String],
    base: &LabelConfig,
    pairs: &[(f32, f32)],
    mut evaluate: impl FnMut(&LabelSet) -> T,
) -> Result<Vec<SweepRow<T>>> {
    pairs
        .iter()
        .map(|&(lo, hi)| {
            let set = weak_labels(records, functional_parts, &base.with_thresholds(lo, hi))?;
            let value = evaluate(&set);
            Ok(SweepRow { theta_low: lo, theta_high: hi, counts: set.counts, value })
        })
        .collect()
}
