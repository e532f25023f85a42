//! Attribution metrics: confusion matrix, per-mode and macro F1 (paper Appendix A.1), and
//! calibration (reliability bins, expected calibration error).
//!
//! ```
//! use gtpfa::attribution::{Mode::*, metrics::Confusion};
//! let c = Confusion::from_pairs(&[G1, G2, P, P], &[G1, P, P, P]).unwrap();
//! assert_eq!(c.counts[2][2], 2); // rows: label, columns: prediction
//! assert!((c.f1(P) - 0.8).abs() < 1e-6); // precision 2/3, recall 1
//! assert!((c.macro_f1() - (1.0 + 0.0 + 0.8) / 3.0).abs() < 1e-6);
//! ```

use serde::{Deserialize, Serialize};

use super::Mode;
use crate::error::{Error, Location, Result};

/// A 3×3 confusion matrix: `counts[label][prediction]`, modes in G1, G2, P order.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Confusion {
    /// The counts.
    pub counts: [[usize; 3]; 3],
}

impl Confusion {
    /// Counts label/prediction pairs. Errors when the lengths differ.
    pub fn from_pairs(labels: &[Mode], predictions: &[Mode]) -> Result<Self> {
        if labels.len() != predictions.len() {
            return Err(Error::invalid(
                Location { row: None, field: Some("predictions".into()) },
                format!("{} labels but {} predictions", labels.len(), predictions.len()),
            ));
        }
        let mut c = Self::default();
        for (l, p) in labels.iter().zip(predictions) {
            c.counts[l.index()][p.index()] += 1;
        }
        Ok(c)
    }

    /// Number of pairs.
    pub fn total(&self) -> usize {
        self.counts.iter().flatten().sum()
    }

    /// Samples labelled `m`.
    pub fn support(&self, m: Mode) -> usize {
        self.counts[m.index()].iter().sum()
    }

    /// Samples predicted `m`.
    pub fn predicted(&self, m: Mode) -> usize {
        self.counts.iter().map(|r| r[m.index()]).sum()
    }

    /// Precision of `m` (0 when nothing is predicted `m`).
    pub fn precision(&self, m: Mode) -> f32 {
        ratio(self.counts[m.index()][m.index()], self.predicted(m))
    }

    /// Recall of `m` (0 when nothing is labelled `m`).
    pub fn recall(&self, m: Mode) -> f32 {
        ratio(self.counts[m.index()][m.index()], self.support(m))
    }

    /// F1 of `m`: `2PR/(P + R)`, 0 when both are 0.
    pub fn f1(&self, m: Mode) -> f32 {
        let (p, r) = (self.precision(m), self.recall(m));
        if p + r == 0.0 { 0.0 } else { 2.0 * p * r / (p + r) }
    }

    /// Macro-F1: the mean F1 over the modes that occur as a label or a prediction (all three
    /// when all occur, as in the paper); 0 for an empty matrix.
    pub fn macro_f1(&self) -> f32 {
        let present: Vec<Mode> = Mode::ALL.into_iter().filter(|&m| self.support(m) + self.predicted(m) > 0).collect();
        if present.is_empty() {
            return 0.0;
        }
        #[allow(clippy::cast_precision_loss)]
        let n = present.len() as f32;
        present.iter().map(|&m| self.f1(m)).sum::<f32>() / n
    }

    /// Fraction of correct predictions.
    pub fn accuracy(&self) -> f32 {
        ratio((0..3).map(|i| self.counts[i][i]).sum(), self.total())
    }

    /// The matrix as a Markdown table.
    pub fn to_markdown(&self) -> String {
        let mut s = String::from("| label \\ predicted | G1 | G2 | P |\n|---|---:|---:|---:|\n");
        for m in Mode::ALL {
            let r = self.counts[m.index()];
            s.push_str(&format!("| {m} | {} | {} | {} |\n", r[0], r[1], r[2]));
        }
        s
    }
}

#[allow(clippy::cast_precision_loss)]
fn ratio(a: usize, b: usize) -> f32 {
    if b == 0 { 0.0 } else { a as f32 / b as f32 }
}

/// The summary of a classification: macro-F1, F1 per mode, accuracy and the matrix.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClassificationReport {
    /// Macro-F1.
    pub macro_f1: f32,
    /// F1 of G1, G2, P.
    pub f1: [f32; 3],
    /// Accuracy.
    pub accuracy: f32,
    /// Number of samples.
    pub n: usize,
    /// The confusion matrix.
    pub confusion: Confusion,
}

impl From<Confusion> for ClassificationReport {
    fn from(c: Confusion) -> Self {
        Self {
            macro_f1: c.macro_f1(),
            f1: Mode::ALL.map(|m| c.f1(m)),
            accuracy: c.accuracy(),
            n: c.total(),
            confusion: c,
        }
    }
}

/// One bin of a reliability diagram.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReliabilityBin {
    /// Lower edge (inclusive).
    pub lo: f32,
    /// Upper edge (exclusive, inclusive for the last bin).
    pub hi: f32,
    /// Samples in the bin.
    pub count: usize,
    /// Mean predicted probability.
    pub mean_predicted: f32,
    /// Mean observed outcome.
    pub mean_observed: f32,
}

/// A reliability diagram and its expected calibration error
/// `ECE = Σ_b (n_b / N)·|mean_observed_b − mean_predicted_b|`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Reliability {
    /// Equal-width bins over [0, 1].
    pub bins: Vec<ReliabilityBin>,
    /// ECE.
    pub ece: f32,
}

/// Reliability of predicted probabilities against observed outcomes in [0, 1] (0/1 events or
/// soft targets), in `n_bins` equal-width bins. Errors (naming the row): different lengths,
/// values outside [0, 1] or NaN, `n_bins = 0`.
///
/// ```
/// let r = gtpfa::attribution::metrics::reliability(&[0.1, 0.1, 0.9, 0.9], &[0.0, 1.0, 1.0, 1.0], 10).unwrap();
/// // bin of 0.1: observed 0.5 (gap 0.4); bin of 0.9: observed 1 (gap 0.1)
/// assert!((r.ece - 0.25).abs() < 1e-6);
/// ```
pub fn reliability(predicted: &[f32], observed: &[f32], n_bins: usize) -> Result<Reliability> {
    if predicted.len() != observed.len() {
        return Err(Error::invalid(
            Location { row: None, field: Some("observed".into()) },
            format!("{} predictions but {} outcomes", predicted.len(), observed.len()),
        ));
    }
    if n_bins == 0 {
        return Err(Error::invalid(Location { row: None, field: Some("bins".into()) }, "need at least one bin"));
    }
    let mut sums = vec![(0usize, 0.0f64, 0.0f64); n_bins];
    for (row, (&p, &o)) in predicted.iter().zip(observed).enumerate() {
        for (name, v) in [("predicted", p), ("observed", o)] {
            if !(0.0..=1.0).contains(&v) {
                return Err(Error::invalid(Location::field(row, name), format!("{name} {v} is not in [0, 1]")));
            }
        }
        #[allow(clippy::cast_precision_loss, clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        let b = ((p * n_bins as f32) as usize).min(n_bins - 1);
        sums[b].0 += 1;
        sums[b].1 += f64::from(p);
        sums[b].2 += f64::from(o);
    }
    let total = predicted.len();
    let mut ece = 0.0f64;
    #[allow(clippy::cast_precision_loss, clippy::cast_possible_truncation)]
    let bins = sums
        .iter()
        .enumerate()
        .map(|(b, &(count, sp, so))| {
            let (mp, mo) = if count == 0 { (0.0, 0.0) } else { (sp / count as f64, so / count as f64) };
            if count > 0 {
                ece += count as f64 / total as f64 * (mo - mp).abs();
            }
            ReliabilityBin {
                lo: b as f32 / n_bins as f32,
                hi: (b + 1) as f32 / n_bins as f32,
                count,
                mean_predicted: mp as f32,
                mean_observed: mo as f32,
            }
        })
        .collect();
    #[allow(clippy::cast_possible_truncation)]
    Ok(Reliability { bins, ece: ece as f32 })
}

/// Reliability of a classifier's confidence (its top probability) against correctness.
pub fn confidence_reliability(probs: &[[f32; 3]], labels: &[Mode], n_bins: usize) -> Result<Reliability> {
    let conf: Vec<f32> = probs.iter().map(|p| super::fusion::confidence(*p).clamp(0.0, 1.0)).collect();
    let hit: Vec<f32> = probs.iter().zip(labels).map(|(p, l)| if Mode::argmax(*p) == *l { 1.0 } else { 0.0 }).collect();
    if probs.len() != labels.len() {
        return Err(Error::invalid(
            Location { row: None, field: Some("labels".into()) },
            format!("{} predictions but {} labels", probs.len(), labels.len()),
        ));
    }
    reliability(&conf, &hit, n_bins)
}

/// The 95 % Wilson score interval of a success rate `k / n` (`(0, 1)` when `n = 0`).
///
/// ```
/// use gtpfa::attribution::metrics::wilson_interval;
/// let (lo, hi) = wilson_interval(5, 10);
/// assert!((lo - 0.2366).abs() < 1e-3 && (hi - 0.7634).abs() < 1e-3);
/// assert_eq!(wilson_interval(0, 0), (0.0, 1.0));
/// ```
pub fn wilson_interval(k: usize, n: usize) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    const Z: f64 = 1.959_963_984_540_054;
    #[allow(clippy::cast_precision_loss)]
    let (k, n) = (k.min(n) as f64, n as f64);
    let p = k / n;
    let z2 = Z * Z;
    let centre = (p + z2 / (2.0 * n)) / (1.0 + z2 / n);
    let half = Z / (1.0 + z2 / n) * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    ((centre - half).max(0.0), (centre + half).min(1.0))
}
