//! The JSON report of a filtering run (format `gtpfa.filter-report`): what `gtpfa filter
//! --report` writes and the inspector exports, one writer for both.
//!
//! Version 2 (this one): each candidate's `verdict` is the overall verdict ([`super::Bucket`]:
//! `geometry_fail`, `keep`, `buffer` or `drop`), so selecting `verdict == "keep"` never gives a
//! candidate that fails the geometry checks; the prior's own verdict is in `prior_verdict`.
//! Version 1 had only the prior's verdict, named `verdict`, also on geometry failures.
//!
//! Beside the prior's five fields (`prior`) and its grounded form (`grounded`), `grounding`
//! says how each field was read: a [`crate::prior::FieldGrounding`] per field (`preferred`,
//! `forbidden`, `buffer`, `rules`) with its phrases (words → region, in metres) and the words
//! that grounded to nothing; `warnings` lists everything not taken as written.

use std::collections::BTreeMap;

use serde::Serialize;

use super::Filtered;
use crate::prior::{FieldGrounding, GroundedPrior, PriorText, TaskPrior};

use super::{ScoredCandidate, SelectionWeights};

/// The report's format name.
pub const FILTER_REPORT_FORMAT: &str = "gtpfa.filter-report";

/// The report's format version.
pub const FILTER_REPORT_VERSION: u32 = 2;

/// Everything a filter report holds, borrowed from the run that produced it.
#[derive(Clone, Copy, Debug)]
pub struct FilterReport<'a> {
    /// Scene (task or object file) name.
    pub scene: &'a str,
    /// Gripper name.
    pub gripper: &'a str,
    /// The prior used (its five fields, grounded form, grounding and warnings go into the report).
    pub prior: &'a TaskPrior,
    /// The pipeline's results (weights, counts, reasons, g*, every candidate's terms).
    pub filtered: &'a Filtered,
}

#[derive(Serialize)]
struct Row<'a> {
    #[serde(flatten)]
    scored: &'a ScoredCandidate,
    contacts: Vec<&'a str>,
}

#[derive(Serialize)]
struct File<'a> {
    format: &'static str,
    version: u32,
    scene: &'a str,
    gripper: &'a str,
    weights: SelectionWeights,
    prior: &'a PriorText,
    grounded: &'a GroundedPrior,
    grounding: &'a [FieldGrounding],
    warnings: &'a [String],
    counts: BTreeMap<String, usize>,
    reasons: &'a BTreeMap<String, usize>,
    selected: Option<usize>,
    candidates: Vec<Row<'a>>,
}

impl FilterReport<'_> {
    /// The report as pretty-printed JSON.
    ///
    /// # Errors
    /// When serialisation fails (a non-finite number in the terms).
    pub fn to_json(&self) -> serde_json::Result<String> {
        let f = self.filtered;
        let candidates = f
            .scored
            .iter()
            .map(|s| Row {
                scored: s,
                contacts: f
                    .reports
                    .get(s.index)
                    .map_or_else(Vec::new, |r| r.contacts.iter().map(|c| c.part.as_str()).collect()),
            })
            .collect();
        serde_json::to_string_pretty(&File {
            format: FILTER_REPORT_FORMAT,
            version: FILTER_REPORT_VERSION,
            scene: self.scene,
            gripper: self.gripper,
            weights: f.weights,
            prior: &self.prior.text,
            grounded: self.prior.compiled.prior(),
            grounding: &self.prior.grounding,
            warnings: &self.prior.warnings,
            counts: f.counts.by_name(),
            reasons: &f.reasons,
            selected: f.selected(),
            candidates,
        })
    }
}
