//! How many candidates ended in each [`Bucket`], and why the prior did not keep the others.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::{Bucket, ScoredCandidate};
use crate::check::GraspReport;

/// How many candidates ended where: the one count type of the CLI, the loop, the inspector and
/// the JavaScript API.
///
/// Serialised with `geometry_pass` beside the four buckets (`total`, `geometry_pass`,
/// `geometry_fail`, `keep`, `buffer`, `drop`), so that readers of either view find it.
///
/// ```
/// use gtpfa::pipeline::{Counts, ScoredCandidate};
/// use gtpfa::prior::Verdict;
/// let c = |index, geometry_pass, prior_verdict| ScoredCandidate {
///     index, geometry_pass, prior_verdict, s_base: 0.5, s_prior: 0.0, risk: 0.0, score: 0.5,
///     reason: String::new(), code: String::new(),
/// };
/// let counts = Counts::of(&[c(0, true, Verdict::Keep), c(1, false, Verdict::Keep), c(2, true, Verdict::Drop)]);
/// assert_eq!((counts.total, counts.geometry_fail, counts.keep, counts.drop), (3, 1, 1, 1));
/// assert_eq!(counts.geometry_pass(), 2);
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(into = "CountsRepr", from = "CountsRepr")]
pub struct Counts {
    /// All candidates.
    pub total: usize,
    /// Failed the geometry checks.
    pub geometry_fail: usize,
    /// Passed the geometry checks and the prior keeps them.
    pub keep: usize,
    /// Passed the geometry checks; the prior puts them in the buffer band.
    pub buffer: usize,
    /// Passed the geometry checks; the prior drops them.
    pub drop: usize,
}

impl Counts {
    /// Counts scored candidates by [`Bucket`].
    pub fn of(scored: &[ScoredCandidate]) -> Self {
        let mut c = Self { total: scored.len(), ..Self::default() };
        for s in scored {
            *c.get_mut(s.verdict()) += 1;
        }
        c
    }

    /// The count of one bucket.
    pub fn get(&self, bucket: Bucket) -> usize {
        match bucket {
            Bucket::GeometryFail => self.geometry_fail,
            Bucket::Keep => self.keep,
            Bucket::Buffer => self.buffer,
            Bucket::Drop => self.drop,
        }
    }

    fn get_mut(&mut self, bucket: Bucket) -> &mut usize {
        match bucket {
            Bucket::GeometryFail => &mut self.geometry_fail,
            Bucket::Keep => &mut self.keep,
            Bucket::Buffer => &mut self.buffer,
            Bucket::Drop => &mut self.drop,
        }
    }

    /// Candidates that passed the geometry checks.
    pub fn geometry_pass(&self) -> usize {
        self.keep + self.buffer + self.drop
    }

    /// Candidates that can be selected: kept plus buffer.
    pub fn eligible(&self) -> usize {
        self.keep + self.buffer
    }

    /// The non-empty buckets by name (`geometry_fail`, `keep`, `buffer`, `drop`), as the filter
    /// report's `counts` member has them.
    pub fn by_name(&self) -> BTreeMap<String, usize> {
        Bucket::ALL.iter().filter(|&&b| self.get(b) > 0).map(|&b| (b.name().to_owned(), self.get(b))).collect()
    }
}

#[derive(Serialize, Deserialize)]
struct CountsRepr {
    total: usize,
    geometry_pass: usize,
    #[serde(default)]
    geometry_fail: Option<usize>,
    keep: usize,
    buffer: usize,
    drop: usize,
}

impl From<Counts> for CountsRepr {
    fn from(c: Counts) -> Self {
        Self {
            total: c.total,
            geometry_pass: c.geometry_pass(),
            geometry_fail: Some(c.geometry_fail),
            keep: c.keep,
            buffer: c.buffer,
            drop: c.drop,
        }
    }
}

impl From<CountsRepr> for Counts {
    fn from(r: CountsRepr) -> Self {
        // Files written before `geometry_fail` was stored (loop summaries) have only the pass count.
        let geometry_fail = r.geometry_fail.unwrap_or(r.total.saturating_sub(r.geometry_pass));
        Self { total: r.total, geometry_fail, keep: r.keep, buffer: r.buffer, drop: r.drop }
    }
}

/// Per-reason counts of the geometry-passing candidates that the prior did not keep (its
/// buffer and drop decisions, by the deciding rule's code).
pub fn prior_reasons(scored: &[ScoredCandidate]) -> BTreeMap<String, usize> {
    let mut out = BTreeMap::new();
    for s in scored.iter().filter(|s| matches!(s.verdict(), Bucket::Buffer | Bucket::Drop)) {
        *out.entry(s.code.clone()).or_default() += 1;
    }
    out
}

/// Per-reason counts of the geometry failures (a candidate may fail for several reasons).
pub fn geometry_reasons(reports: &[GraspReport]) -> BTreeMap<String, usize> {
    let mut out = BTreeMap::new();
    for r in reports.iter().filter(|r| !r.pass) {
        for reason in &r.reasons {
            *out.entry(reason.code().to_owned()).or_default() += 1;
        }
    }
    out
}
