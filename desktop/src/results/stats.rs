//! The statistics of the results tables: Wilson intervals of rates, the paired (cluster)
//! bootstrap of a difference of rates on shared trial seeds, and bootstrap intervals of a
//! macro-F1 from its confusion matrix. Seeded: the same inputs and seed give the same numbers.

use gtpfa::attribution::metrics::{Confusion, wilson_interval};

/// A rate with its 95 % Wilson interval.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rate {
    /// Successes.
    pub k: usize,
    /// Trials.
    pub n: usize,
}

impl Rate {
    /// `k / n`, `None` for no trials.
    pub fn value(self) -> Option<f64> {
        #[allow(clippy::cast_precision_loss)]
        (self.n > 0).then(|| self.k as f64 / self.n as f64)
    }

    /// The 95 % Wilson score interval.
    pub fn interval(self) -> (f64, f64) {
        wilson_interval(self.k, self.n)
    }

    /// `0.43 [0.27, 0.61] (13/30)`, `—` for no trials.
    pub fn cell(self) -> String {
        match self.value() {
            None => "—".into(),
            Some(v) => {
                let (lo, hi) = self.interval();
                format!("{v:.2} [{lo:.2}, {hi:.2}] ({}/{})", self.k, self.n)
            }
        }
    }
}

/// SplitMix64: a small seeded generator for the resampling (the same seed, the same draws).
#[derive(Clone, Debug)]
pub struct SplitMix(u64);

impl SplitMix {
    /// A generator from `seed`.
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `0..n` (`n > 0`), by rejection so that no value is favoured.
    pub fn below(&mut self, n: usize) -> usize {
        let n = n as u64;
        let zone = u64::MAX - u64::MAX % n;
        loop {
            let v = self.next_u64();
            if v < zone {
                #[allow(clippy::cast_possible_truncation)]
                return (v % n) as usize;
            }
        }
    }
}

/// One cluster of paired trials: the trials of both methods that share a start (one run's
/// grasps on one evaluation seed). Counts of successes and trials per method.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Pair {
    /// Successes of method A.
    pub a: usize,
    /// Trials of method A.
    pub na: usize,
    /// Successes of method B.
    pub b: usize,
    /// Trials of method B.
    pub nb: usize,
}

/// A difference of two rates with its 95 % interval.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Diff {
    /// Rate of A minus rate of B over all clusters.
    pub value: f64,
    /// 2.5th and 97.5th percentiles of the bootstrap distribution.
    pub lo: f64,
    /// See `lo`.
    pub hi: f64,
    /// Clusters resampled.
    pub clusters: usize,
}

fn diff_of<'a>(pairs: impl Iterator<Item = &'a Pair>) -> Option<f64> {
    let (a, na, b, nb) = pairs.fold((0, 0, 0, 0), |(a, na, b, nb), p| (a + p.a, na + p.na, b + p.b, nb + p.nb));
    #[allow(clippy::cast_precision_loss)]
    (na > 0 && nb > 0).then(|| a as f64 / na as f64 - b as f64 / nb as f64)
}

/// The paired bootstrap of `rate(A) − rate(B)`: clusters resampled with replacement
/// `resamples` times (the trials of a cluster share their start, so they move together), the
/// interval the 2.5th–97.5th percentiles. `None` without a cluster that has trials of both.
/// Identical methods give exactly zero, interval included (tested below).
pub fn paired_bootstrap(pairs: &[Pair], resamples: usize, seed: u64) -> Option<Diff> {
    let pairs: Vec<Pair> = pairs.iter().copied().filter(|p| p.na > 0 && p.nb > 0).collect();
    let value = diff_of(pairs.iter())?;
    let mut rng = SplitMix::new(seed);
    let mut draws: Vec<f64> = (0..resamples.max(1))
        .filter_map(|_| {
            let pick: Vec<&Pair> = (0..pairs.len()).map(|_| &pairs[rng.below(pairs.len())]).collect();
            diff_of(pick.into_iter())
        })
        .collect();
    draws.sort_by(f64::total_cmp);
    Some(Diff { value, lo: percentile(&draws, 0.025), hi: percentile(&draws, 0.975), clusters: pairs.len() })
}

/// The `q`-quantile of sorted values (nearest rank); 0 for none.
pub fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    #[allow(clippy::cast_precision_loss, clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let i = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len()) - 1;
    sorted[i]
}

/// A macro-F1 with its 95 % bootstrap interval: the labelled samples behind the confusion
/// matrix resampled with replacement.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct F1 {
    /// Macro-F1 of the matrix.
    pub value: f64,
    /// Interval, see [`Diff::lo`].
    pub lo: f64,
    /// See `lo`.
    pub hi: f64,
    /// Samples.
    pub n: usize,
}

/// Macro-F1 of `c` and its bootstrap interval (`None` for an empty matrix).
pub fn macro_f1_interval(c: &Confusion, resamples: usize, seed: u64) -> Option<F1> {
    let cells: Vec<(usize, usize)> =
        (0..3).flat_map(|l| (0..3).flat_map(move |p| std::iter::repeat_n((l, p), c.counts[l][p]))).collect();
    if cells.is_empty() {
        return None;
    }
    let mut rng = SplitMix::new(seed);
    let mut draws: Vec<f64> = (0..resamples.max(1))
        .map(|_| {
            let mut m = Confusion::default();
            for _ in 0..cells.len() {
                let (l, p) = cells[rng.below(cells.len())];
                m.counts[l][p] += 1;
            }
            f64::from(m.macro_f1())
        })
        .collect();
    draws.sort_by(f64::total_cmp);
    Some(F1 {
        value: f64::from(c.macro_f1()),
        lo: percentile(&draws, 0.025),
        hi: percentile(&draws, 0.975),
        n: cells.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_and_their_cells() {
        let r = Rate { k: 13, n: 30 };
        assert_eq!(r.cell(), "0.43 [0.27, 0.61] (13/30)");
        assert_eq!(Rate { k: 0, n: 0 }.cell(), "—");
    }

    #[test]
    fn the_generator_is_seeded_and_uniform_enough() {
        let (mut a, mut b) = (SplitMix::new(3), SplitMix::new(3));
        let xs: Vec<usize> = (0..1000).map(|_| a.below(10)).collect();
        assert_eq!(xs, (0..1000).map(|_| b.below(10)).collect::<Vec<_>>());
        for v in 0..10 {
            let c = xs.iter().filter(|&&x| x == v).count();
            assert!((60..=140).contains(&c), "value {v} drawn {c} times of 1000");
        }
    }

    #[test]
    fn identical_methods_differ_by_nothing() {
        let pairs = vec![Pair { a: 1, na: 2, b: 1, nb: 2 }; 10];
        let d = paired_bootstrap(&pairs, 500, 7).unwrap();
        assert_eq!((d.value, d.lo, d.hi, d.clusters), (0.0, 0.0, 0.0, 10));
    }

    #[test]
    fn a_clear_difference_has_an_interval_above_zero() {
        // A succeeds on 9 of 10 starts, B on 2 of the same 10 (each cluster one trial each).
        let pairs: Vec<Pair> =
            (0..10).map(|i| Pair { a: usize::from(i < 9), na: 1, b: usize::from(i < 2), nb: 1 }).collect();
        let d = paired_bootstrap(&pairs, 2000, 1).unwrap();
        assert!((d.value - 0.7).abs() < 1e-12);
        assert!(d.lo > 0.0 && d.lo <= d.value && d.value <= d.hi && d.hi <= 1.0, "{d:?}");
        // The paired interval is narrower than the unpaired worst case: B's successes are on A's.
        assert!(d.hi - d.lo < 0.75, "{d:?}");
        // The same seed gives the same interval; clusters without trials of both are left out.
        let mut more = pairs.clone();
        more.push(Pair { a: 1, na: 1, b: 0, nb: 0 });
        assert_eq!(paired_bootstrap(&more, 2000, 1), Some(d));
        assert_eq!(paired_bootstrap(&[Pair::default()], 10, 1), None);
    }

    #[test]
    fn f1_interval_brackets_the_value() {
        let c = Confusion { counts: [[8, 2, 0], [1, 7, 2], [0, 3, 5]] };
        let f = macro_f1_interval(&c, 1000, 5).unwrap();
        assert!((f.value - f64::from(c.macro_f1())).abs() < 1e-12);
        assert!(f.lo < f.value && f.value < f.hi, "{f:?}");
        assert_eq!(f.n, 28);
        // A perfect classifier stays perfect under resampling.
        let p = Confusion { counts: [[3, 0, 0], [0, 4, 0], [0, 0, 2]] };
        let f = macro_f1_interval(&p, 200, 5).unwrap();
        assert_eq!((f.value, f.hi), (1.0, 1.0));
        assert!(macro_f1_interval(&Confusion::default(), 10, 1).is_none());
    }

    #[test]
    fn percentiles_by_nearest_rank() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(percentile(&v, 0.025), 3.0);
        assert_eq!(percentile(&v, 0.975), 98.0);
        assert_eq!(percentile(&[], 0.5), 0.0);
    }
}
