//! The JSON report of a filtering run (format `gtpfa.filter-report`, version 1): what
//! `gtpfa filter --report` writes and the inspector exports, one writer for both.

use std::collections::BTreeMap;

use serde::Serialize;

use super::{GroundedPrior, PriorText, ScoredCandidate, SelectionWeights, TaskPrior};
use crate::check::GraspReport;

/// The report's format name.
pub const FILTER_REPORT_FORMAT: &str = "gtpfa.filter-report";

/// Everything a filter report holds, borrowed from the run that produced it.
#[derive(Clone, Copy, Debug)]
pub struct FilterReport<'a> {
    /// Scene (task or object file) name.
    pub scene: &'a str,
    /// Gripper name.
    pub gripper: &'a str,
    /// λ and β.
    pub weights: SelectionWeights,
    /// The prior used (its five fields, grounded form and warnings go into the report).
    pub prior: &'a TaskPrior,
    /// Candidates per bucket (`geometry_fail`, `keep`, `buffer`, `drop`).
    pub counts: &'a BTreeMap<String, usize>,
    /// Prior decisions on geometry-passing candidates, by reason code.
    pub reasons: &'a BTreeMap<String, usize>,
    /// g*, the index of the selected candidate.
    pub selected: Option<usize>,
    /// Every candidate's terms, in candidate order.
    pub scored: &'a [ScoredCandidate],
    /// The geometry reports, indexed by candidate (for the contact parts).
    pub reports: &'a [GraspReport],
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
    warnings: &'a [String],
    counts: &'a BTreeMap<String, usize>,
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
        let candidates = self
            .scored
            .iter()
            .map(|s| Row {
                scored: s,
                contacts: self
                    .reports
                    .get(s.index)
                    .map_or_else(Vec::new, |r| r.contacts.iter().map(|c| c.part.as_str()).collect()),
            })
            .collect();
        serde_json::to_string_pretty(&File {
            format: FILTER_REPORT_FORMAT,
            version: 1,
            scene: self.scene,
            gripper: self.gripper,
            weights: self.weights,
            prior: &self.prior.text,
            grounded: self.prior.compiled.prior(),
            warnings: &self.prior.warnings,
            counts: self.counts,
            reasons: self.reasons,
            selected: self.selected,
            candidates,
        })
    }
}
