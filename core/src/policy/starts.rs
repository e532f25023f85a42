//! The ablation variants of the paper's planning-side table and the starts each one's
//! fine-tuning learns from.
//!
//! A *start* is a grasp condition and a scene seed: the initial state a rollout trial of that
//! grasp with that seed begins from (`gtpfa_sapien.hardp`). After a round of rollouts of the
//! base policy over the training pool:
//!
//! | variant | grasp side (evaluation grasp) | planning side (fine-tuning starts, weights) |
//! |---|---|---|
//! | `00` | argmax `s_base` | none (the base policy) |
//! | `01` | argmax `s_base` | every failure's start, weight 1 |
//! | `10` | argmax `S` with the attributed risk head | none |
//! | `11` | argmax `S` with a risk head that counts every failure | every failure's start, weight 1 |
//! | `gtpfa` | argmax `S` with the attributed risk head | hard-P starts from `μ_ρ`, weight `w_P` |
//!
//! GTP-FA's starts ([`routed_starts`]) are drawn from the reshaped distribution
//! `μ_ρ = (1−ρ)·μ_full + ρ·μ_hardP` of `routing.json`; a drawn condition replays its recorded
//! trials (failures first, highest `w_P` first), each with the weight of that failure — `w_P`,
//! the planner's responsibility — or 1 for a replayed success or a fresh seed once the recorded
//! ones are used up. With no hard-P condition `μ_ρ` is uniform over the pool, and the result
//! says so.
//!
//! ```
//! use gtpfa::episode::{EpisodeRecord, EpisodeStatus};
//! use gtpfa::policy::starts::failure_starts;
//! let mut ok = EpisodeRecord::failed("t", "T-v1", 0, 0, 11, "");
//! ok.status = EpisodeStatus::Ok;
//! let mut won = ok.clone();
//! (won.trial, won.seed, won.success_at_end) = (1, 12, true);
//! let crashed = EpisodeRecord::failed("t", "T-v1", 0, 2, 13, "worker crashed");
//! let s = failure_starts(&[ok, won, crashed]);
//! assert_eq!((s.len(), s[0].seed, s[0].weight), (1, 11, 1.0));
//! ```

use std::collections::{BTreeMap, BTreeSet};
use std::fmt;
use std::str::FromStr;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::attribution::routing::RoutingExport;
use crate::episode::{EpisodeRecord, trial_seed};
use crate::error::{Error, Location, Result};

/// One row of the ablation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub enum Variant {
    /// `00`: the base policy, the `s_base` grasp.
    #[serde(rename = "00")]
    Original,
    /// `01`: planning side only, every failure's start with weight 1.
    #[serde(rename = "01")]
    PlanningOnly,
    /// `10`: grasp side only (S with the attributed risk head), the base policy.
    #[serde(rename = "10")]
    GraspOnly,
    /// `11`: both sides without attribution: every failure counts as the planner's (starts,
    /// weight 1) and as the grasp's (risk head target 1).
    #[serde(rename = "11")]
    Both,
    /// Full GTP-FA: attribution routes each failure to its side.
    #[serde(rename = "gtpfa")]
    GtpFa,
}

/// Where a variant's evaluation grasp comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GraspSide {
    /// argmax `s_base`.
    SBase,
    /// argmax `S` with the risk head trained on attributed targets (`p_fuse(G2)`).
    Attributed,
    /// argmax `S` with a risk head trained on every failure (target 1).
    EveryFailure,
}

/// Which starts a variant fine-tunes on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlanningSide {
    /// No fine-tuning.
    None,
    /// Every failure's start, weight 1.
    EveryFailure,
    /// Hard-P starts from `μ_ρ`, weight `w_P`.
    Routed,
}

impl Variant {
    /// Every variant, in the table's order.
    pub const ALL: [Variant; 5] =
        [Variant::Original, Variant::PlanningOnly, Variant::GraspOnly, Variant::Both, Variant::GtpFa];

    /// The code in the table and on the command line.
    pub fn code(self) -> &'static str {
        match self {
            Variant::Original => "00",
            Variant::PlanningOnly => "01",
            Variant::GraspOnly => "10",
            Variant::Both => "11",
            Variant::GtpFa => "gtpfa",
        }
    }

    /// The grasp side.
    pub fn grasp_side(self) -> GraspSide {
        match self {
            Variant::Original | Variant::PlanningOnly => GraspSide::SBase,
            Variant::GraspOnly | Variant::GtpFa => GraspSide::Attributed,
            Variant::Both => GraspSide::EveryFailure,
        }
    }

    /// The planning side.
    pub fn planning_side(self) -> PlanningSide {
        match self {
            Variant::Original | Variant::GraspOnly => PlanningSide::None,
            Variant::PlanningOnly | Variant::Both => PlanningSide::EveryFailure,
            Variant::GtpFa => PlanningSide::Routed,
        }
    }

    /// Whether the variant fine-tunes the policy.
    pub fn fine_tunes(self) -> bool {
        self.planning_side() != PlanningSide::None
    }

    /// Whether the evaluation grasp uses a risk head.
    pub fn uses_risk(self) -> bool {
        self.grasp_side() != GraspSide::SBase
    }
}

impl fmt::Display for Variant {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.code())
    }
}

impl FromStr for Variant {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self> {
        let t = s.trim().to_ascii_lowercase();
        Variant::ALL.into_iter().find(|v| v.code() == t || (t == "gtp-fa" && *v == Variant::GtpFa)).ok_or_else(|| {
            Error::invalid(
                Location { row: None, field: Some("variant".into()) },
                format!("unknown variant `{s}`; known: 00, 01, 10, 11, gtpfa"),
            )
        })
    }
}

/// Why a start was chosen.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StartSource {
    /// A failed trial's start (its seed replayed).
    Failure,
    /// A successful trial's start of a drawn condition (its seed replayed).
    Success,
    /// A fresh seed for a drawn condition whose recorded trials were all used.
    Fresh,
}

/// A start to collect an expert demonstration from, and that demonstration's weight.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Start {
    /// The grasp condition (row of the candidates).
    pub grasp_index: usize,
    /// The scene seed.
    pub seed: u64,
    /// Weight of the demonstration's samples in the fine-tuning loss.
    pub weight: f32,
    /// Why it was chosen.
    pub source: StartSource,
    /// The trial it replays, if any.
    pub trial: Option<u32>,
    /// Whether the condition is in the hard-P set.
    pub hard_p: bool,
}

fn failed(r: &EpisodeRecord) -> bool {
    r.is_ok() && !r.success_at_end
}

/// `01` / `11`: the start of every failed trial (finished episodes that did not succeed at the
/// end), weight 1, in (grasp, trial) order.
pub fn failure_starts(records: &[EpisodeRecord]) -> Vec<Start> {
    let mut v: Vec<&EpisodeRecord> = records.iter().filter(|r| failed(r)).collect();
    v.sort_by_key(|r| r.key());
    v.into_iter()
        .map(|r| Start {
            grasp_index: r.grasp_index,
            seed: r.seed,
            weight: 1.0,
            source: StartSource::Failure,
            trial: Some(r.trial),
            hard_p: false,
        })
        .collect()
}

/// GTP-FA's starts and what the caller should be told.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RoutedStarts {
    /// The starts, in draw order.
    pub starts: Vec<Start>,
    /// `ρ` in effect (0 without hard-P conditions).
    pub rho: f64,
    /// The hard-P conditions.
    pub hard: Vec<usize>,
    /// A note for the user (no hard-P starts: the uniform distribution is used).
    pub note: Option<String>,
}

/// GTP-FA: `budget` starts drawn (seeded) from `routing`'s `μ_ρ`, each replaying a recorded
/// trial of the drawn condition (failures first, highest `w_P` first, then successes) or a fresh
/// seed, without repeating a start. The weight is the replayed failure's `w_P` (the routing
/// sample of that record; 0 when attribution left that failure undiagnosed), else 1.
///
/// Errors: a routing file whose pool holds a condition the records do not have (it was made
/// from other records or another task).
pub fn routed_starts(
    records: &[EpisodeRecord],
    routing: &RoutingExport,
    budget: usize,
    seed: u64,
) -> Result<RoutedStarts> {
    let dist = &routing.start_distribution;
    let loc = |f: &str| Location { row: None, field: Some(f.into()) };
    if dist.pool.is_empty() {
        return Err(Error::invalid(loc("start_distribution.pool"), "the routing's start pool is empty"));
    }
    let mut by_grasp: BTreeMap<usize, Vec<&EpisodeRecord>> = BTreeMap::new();
    for r in records.iter().filter(|r| r.is_ok()) {
        by_grasp.entry(r.grasp_index).or_default().push(r);
    }
    if let Some(g) = dist.pool.iter().find(|g| !by_grasp.contains_key(g)) {
        return Err(Error::invalid(
            loc("start_distribution.pool"),
            format!(
                "grasp condition {g} of the routing has no finished trial in the records (another task's or run's routing?)"
            ),
        ));
    }
    let w_p: BTreeMap<(usize, u32), f32> = routing.samples.iter().map(|s| ((s.grasp_index, s.trial), s.w_p)).collect();
    // Each condition's recorded trials in replay order.
    let mut queue: BTreeMap<usize, Vec<Start>> = BTreeMap::new();
    let hard: BTreeSet<usize> = routing.hard_p.iter().map(|h| h.grasp_index).collect();
    for (&g, recs) in &by_grasp {
        let mut v: Vec<Start> = recs
            .iter()
            .map(|r| {
                let (source, weight) = if failed(r) {
                    (StartSource::Failure, w_p.get(&(g, r.trial)).copied().unwrap_or(0.0))
                } else {
                    (StartSource::Success, 1.0)
                };
                Start { grasp_index: g, seed: r.seed, weight, source, trial: Some(r.trial), hard_p: hard.contains(&g) }
            })
            .collect();
        v.sort_by(|a, b| {
            (a.source != StartSource::Failure)
                .cmp(&(b.source != StartSource::Failure))
                .then(b.weight.total_cmp(&a.weight))
                .then(a.trial.cmp(&b.trial))
        });
        v.reverse(); // popped from the back
        queue.insert(g, v);
    }
    let (rho, note) = if hard.is_empty() {
        (
            0.0,
            Some("no hard-P condition in the routing: starts drawn from the uniform distribution over the pool".into()),
        )
    } else {
        (dist.rho, None)
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x57a7_75ee);
    let mut fresh: BTreeMap<usize, u32> = BTreeMap::new();
    let hard_list: Vec<usize> = routing.hard_p.iter().map(|h| h.grasp_index).collect();
    let mut starts = Vec::with_capacity(budget);
    for _ in 0..budget {
        // μ_ρ: the hard-P branch with probability ρ, else uniform over the pool.
        let g = if rng.random::<f64>() < rho {
            hard_list[rng.random_range(0..hard_list.len())]
        } else {
            dist.pool[rng.random_range(0..dist.pool.len())]
        };
        let next = queue.get_mut(&g).and_then(Vec::pop);
        starts.push(next.unwrap_or_else(|| {
            let k = fresh.entry(g).or_insert(0);
            *k += 1;
            Start {
                grasp_index: g,
                seed: trial_seed(seed ^ 0xf4e5_5eed, g, *k),
                weight: 1.0,
                source: StartSource::Fresh,
                trial: None,
                hard_p: hard.contains(&g),
            }
        }));
    }
    Ok(RoutedStarts { starts, rho, hard: hard_list, note })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::attribution::routing::{HardPConfig, routing_export};
    use crate::episode::EpisodeStatus;

    fn rec(g: usize, trial: u32, success: bool) -> EpisodeRecord {
        let mut r = EpisodeRecord::failed("t", "T-v1", g, trial, 1000 + 10 * g as u64 + u64::from(trial), "");
        r.status = EpisodeStatus::Ok;
        r.success_at_end = success;
        r.success_once = success;
        r
    }

    /// Conditions 0..4 with 6 trials; condition 3 fails every trial and is blamed on the
    /// planner, condition 1 fails every trial and is blamed on the grasp.
    fn run() -> (Vec<EpisodeRecord>, RoutingExport) {
        let mut recs = Vec::new();
        let mut samples = Vec::new();
        for g in 0..4 {
            for t in 0..6 {
                let fail = g == 1 || g == 3 || (g == 0 && t == 0);
                recs.push(rec(g, t, !fail));
                if fail {
                    let p = if g == 3 { [0.02, 0.08, 0.9] } else { [0.05, 0.9, 0.05] };
                    samples.push((recs.len() - 1, g, t, p));
                }
            }
        }
        let routing = routing_export(&samples, &[0, 1, 2, 3], &HardPConfig::default(), 0.5).unwrap();
        (recs, routing)
    }

    #[test]
    fn failure_starts_take_every_failure_once_with_weight_one() {
        let (recs, _) = run();
        let s = failure_starts(&recs);
        assert_eq!(s.len(), 13);
        assert!(s.iter().all(|s| s.weight == 1.0 && s.source == StartSource::Failure));
        let grasps: BTreeSet<usize> = s.iter().map(|s| s.grasp_index).collect();
        assert_eq!(grasps, BTreeSet::from([0, 1, 3]));
    }

    #[test]
    fn routed_starts_follow_mu_rho_and_carry_w_p() {
        let (recs, routing) = run();
        assert_eq!(routing.hard_p.iter().map(|h| h.grasp_index).collect::<Vec<_>>(), vec![3]);
        let r = routed_starts(&recs, &routing, 400, 7).unwrap();
        assert_eq!(r.note, None);
        // μ_ρ(3) = (1−ρ)/4 + ρ = 0.625 at ρ = 0.5; each other condition 0.125.
        let n3 = r.starts.iter().filter(|s| s.grasp_index == 3).count();
        assert!((200..300).contains(&n3), "{n3}");
        // Condition 3's six recorded failures come first, weighted by w_P (= p_P / (p_G1+p_G2+p_P)).
        let (_, w_p) = crate::attribution::responsibility([0.02, 0.08, 0.9]);
        let first3: Vec<&Start> = r.starts.iter().filter(|s| s.grasp_index == 3).take(6).collect();
        assert!(first3.iter().all(|s| s.source == StartSource::Failure && (s.weight - w_p).abs() < 1e-6 && s.hard_p));
        // Condition 1's failures are the grasp's: their weight w_P is small.
        let w1 = r.starts.iter().find(|s| s.grasp_index == 1).unwrap();
        assert!(w1.weight < 0.1, "{w1:?}");
        // No start twice.
        let keys: BTreeSet<(usize, u64)> = r.starts.iter().map(|s| (s.grasp_index, s.seed)).collect();
        assert_eq!(keys.len(), r.starts.len());
        // Replayed seeds are the records'.
        let s0 = r.starts.iter().find(|s| s.grasp_index == 0 && s.source == StartSource::Failure).unwrap();
        assert_eq!(s0.seed, recs[0].seed);
        assert_eq!(routed_starts(&recs, &routing, 400, 7).unwrap(), r, "seeded");
    }

    #[test]
    fn no_hard_p_falls_back_to_uniform_and_says_so() {
        let (recs, mut routing) = run();
        routing.hard_p.clear();
        let r = routed_starts(&recs, &routing, 400, 1).unwrap();
        assert_eq!(r.rho, 0.0);
        assert!(r.note.as_deref().unwrap().contains("uniform"));
        let n3 = r.starts.iter().filter(|s| s.grasp_index == 3).count();
        assert!((70..130).contains(&n3), "{n3}");
    }

    #[test]
    fn routing_of_other_records_is_refused() {
        let (recs, mut routing) = run();
        routing.start_distribution.pool.push(9);
        let e = routed_starts(&recs, &routing, 4, 0).unwrap_err().to_string();
        assert!(e.contains("grasp condition 9"), "{e}");
    }

    #[test]
    fn variants_parse_and_map_to_their_sides() {
        for v in Variant::ALL {
            assert_eq!(v.code().parse::<Variant>().unwrap(), v);
        }
        assert_eq!("GTP-FA".parse::<Variant>().unwrap(), Variant::GtpFa);
        assert!("12".parse::<Variant>().unwrap_err().to_string().contains("known: 00, 01"));
        assert_eq!(Variant::Both.grasp_side(), GraspSide::EveryFailure);
        assert_eq!(Variant::GtpFa.planning_side(), PlanningSide::Routed);
        assert!(!Variant::GraspOnly.fine_tunes() && Variant::GraspOnly.uses_risk());
    }
}
