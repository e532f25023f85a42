//! Choosing grasps by a method's score: the closed loop's selection methods and its rollout
//! pools. Pure functions of scored candidates.

use std::collections::BTreeSet;

use serde::{Deserialize, Serialize};

use super::{ScoredCandidate, top_k};

/// A way of choosing grasps.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Geometry-passing candidates by s_base alone.
    SBase,
    /// `S = s_base + λ·s_prior` among prior-kept/buffered candidates.
    SBasePrior,
    /// `S = s_base + λ·s_prior − β·r` with the trained risk head.
    GtpFa,
    /// ManiSkill's own scripted grasp (the OBB grasp of its motion-planning solution), run
    /// through gtpfa's planner like the others.
    #[serde(rename = "maniskill_obb")]
    ManiSkillObb,
    /// ManiSkill's own hand-written motion-planning solution, run through its own code (its
    /// own grasp and planner) on the same seeds and perturbations: the reference, no grasp row.
    #[serde(rename = "maniskill_solution")]
    ManiSkillSolution,
}

impl Method {
    /// Name in tables and plots.
    pub fn name(self) -> &'static str {
        match self {
            Self::SBase => "s_base",
            Self::SBasePrior => "s_base + prior",
            Self::GtpFa => "GTP-FA",
            Self::ManiSkillObb => "ManiSkill OBB",
            Self::ManiSkillSolution => "ManiSkill solution",
        }
    }
}

/// The grasps each method selected (the loop's `eval/selection.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Selection {
    /// Per method, its top-k rows, best first.
    pub methods: Vec<MethodRows>,
    /// Iteration whose risk head scored GTP-FA (`None`: no risk head, GTP-FA = s_base + prior).
    pub risk_from: Option<usize>,
}

/// One method's selection.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MethodRows {
    /// The method.
    pub method: Method,
    /// Candidate rows, best first.
    pub rows: Vec<usize>,
}

impl Selection {
    /// Every selected row once, ascending.
    pub fn union(&self) -> Vec<usize> {
        self.methods.iter().flat_map(|m| m.rows.iter().copied()).collect::<BTreeSet<_>>().into_iter().collect()
    }
}

/// Geometry-passing candidates by descending s_base (ties: lower row first), the prior ignored.
pub fn by_s_base(scored: &[ScoredCandidate]) -> Vec<usize> {
    let mut v: Vec<&ScoredCandidate> = scored.iter().filter(|s| s.geometry_pass).collect();
    v.sort_by(|a, b| b.s_base.total_cmp(&a.s_base).then(a.index.cmp(&b.index)));
    v.into_iter().map(|s| s.index).collect()
}

/// Top-k of each method: `prior` holds the scores without risk, `full` those with the risk head.
///
/// ```
/// use gtpfa::pipeline::{Method, ScoredCandidate, select_all};
/// use gtpfa::prior::Verdict;
/// let c = |index, prior_verdict, s_base, score| ScoredCandidate {
///     index, geometry_pass: true, prior_verdict, s_base, s_prior: 0.0, risk: 0.0, score,
///     reason: String::new(), code: String::new(),
/// };
/// let prior = [c(0, Verdict::Drop, 0.9, -0.1), c(1, Verdict::Keep, 0.5, 1.5)];
/// let sel = select_all(&prior, &prior, 1, None);
/// assert_eq!(sel.methods[0].rows, [0]); // s_base ignores the prior
/// assert_eq!(sel.methods[1].rows, [1]);
/// assert_eq!(sel.methods[1].method, Method::SBasePrior);
/// ```
pub fn select_all(
    prior: &[ScoredCandidate],
    full: &[ScoredCandidate],
    k: usize,
    risk_from: Option<usize>,
) -> Selection {
    let top = |s: &[ScoredCandidate]| top_k(s, k).iter().map(|c| c.index).collect::<Vec<_>>();
    let mut base = by_s_base(prior);
    base.truncate(k);
    Selection {
        methods: vec![
            MethodRows { method: Method::SBase, rows: base },
            MethodRows { method: Method::SBasePrior, rows: top(prior) },
            MethodRows { method: Method::GtpFa, rows: top(full) },
        ],
        risk_from,
    }
}

/// The grasp pool of one loop iteration: about a third top by the current score `current`
/// (eligible candidates), a third top by s_base among geometry-passing candidates, the rest
/// drawn by a seeded hash among the remaining geometry-passing candidates (prior-dropped ones
/// included, so that functional-mismatch failures are seen). Candidates in `used` are never
/// drawn again. Returns (row, why) in pick order; the same seed gives the same pool.
pub fn pool_rows(
    current: &[ScoredCandidate],
    used: &BTreeSet<usize>,
    n: usize,
    seed: u64,
) -> Vec<(usize, &'static str)> {
    let mut picked: Vec<(usize, &'static str)> = Vec::with_capacity(n);
    let mut taken: BTreeSet<usize> = used.clone();
    let n_top = n.div_ceil(3);
    let n_base = (n - n_top).div_ceil(2);
    let mut take = |rows: Vec<usize>, quota: usize, why: &'static str, picked: &mut Vec<(usize, &'static str)>| {
        let mut n = 0;
        for r in rows {
            if n == quota {
                break;
            }
            if taken.insert(r) {
                picked.push((r, why));
                n += 1;
            }
        }
    };
    let by_s: Vec<usize> = top_k(current, usize::MAX).iter().map(|s| s.index).collect();
    take(by_s, n_top, "top S", &mut picked);
    take(by_s_base(current), n_base, "top s_base", &mut picked);
    let mut rest: Vec<usize> = current.iter().filter(|s| s.geometry_pass).map(|s| s.index).collect();
    rest.sort_by_key(|&r| (crate::episode::trial_seed(seed, r, 0), r));
    let left = n - picked.len();
    take(rest, left, "random", &mut picked);
    picked
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::prior::Verdict;

    fn cand(index: usize, pass: bool, prior_verdict: Verdict, s_base: f32, score: f32) -> ScoredCandidate {
        ScoredCandidate {
            index,
            geometry_pass: pass,
            prior_verdict,
            s_base,
            s_prior: 0.0,
            risk: 0.0,
            score,
            reason: String::new(),
            code: String::new(),
        }
    }

    #[test]
    fn methods_select_by_their_own_score() {
        let prior = vec![
            cand(0, true, Verdict::Drop, 0.9, -0.1),
            cand(1, true, Verdict::Keep, 0.5, 1.5),
            cand(2, false, Verdict::Keep, 0.99, 2.0),
            cand(3, true, Verdict::Buffer, 0.6, 1.2),
        ];
        let mut full = prior.clone();
        full[1].score = 0.4; // the risk head penalises row 1
        let sel = select_all(&prior, &full, 2, Some(1));
        assert_eq!(sel.methods[0].rows, vec![0, 3], "s_base ignores the prior, not the geometry");
        assert_eq!(sel.methods[1].rows, vec![1, 3]);
        assert_eq!(sel.methods[2].rows, vec![3, 1]);
        assert_eq!(sel.union(), vec![0, 1, 3]);
    }

    #[test]
    fn pool_takes_top_s_then_top_base_then_random_never_twice() {
        // 0: best S; 5: best s_base but dropped by the prior; 3 fails geometry.
        let c = vec![
            cand(0, true, Verdict::Keep, 0.5, 2.0),
            cand(1, true, Verdict::Keep, 0.4, 1.5),
            cand(2, true, Verdict::Buffer, 0.3, 1.0),
            cand(3, false, Verdict::Keep, 0.99, 3.0),
            cand(4, true, Verdict::Drop, 0.2, -1.0),
            cand(5, true, Verdict::Drop, 0.9, -0.5),
            cand(6, true, Verdict::Keep, 0.1, 0.2),
        ];
        let p = pool_rows(&c, &BTreeSet::new(), 4, 7);
        // n = 4: 2 by S, 1 by s_base, 1 random.
        assert_eq!(&p[..3], &[(0, "top S"), (1, "top S"), (5, "top s_base")]);
        assert_eq!(p[3].1, "random");
        assert!([2, 4, 6].contains(&p[3].0), "{p:?}");
        // Used rows are skipped; geometry failures never drawn; at most what is left.
        let used: BTreeSet<usize> = [0, 5].into_iter().collect();
        let p = pool_rows(&c, &used, 10, 7);
        let rows: BTreeSet<usize> = p.iter().map(|x| x.0).collect();
        assert_eq!(rows, [1, 2, 4, 6].into_iter().collect());
        assert_eq!(p[0], (1, "top S"));
        // The same seed gives the same pool.
        assert_eq!(pool_rows(&c, &BTreeSet::new(), 5, 3), pool_rows(&c, &BTreeSet::new(), 5, 3));
    }
}
