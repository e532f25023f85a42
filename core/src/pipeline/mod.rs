//! The filtering pipeline, in one place: candidates → geometry checks → prior verdicts →
//! scores → counts → [`FilterReport`], and the selection of grasps by a method's score
//! ([`select_all`], [`pool_rows`]).
//!
//! `gtpfa filter`, the closed loop, attribution, the inspector's `Session` and the JavaScript
//! API all run these stages. [`Filtered`] holds the output of every stage; each stage is a
//! method, so a caller that caches results (the inspector) re-runs only what is stale: a new
//! λ re-scores without re-checking the geometry.
//!
//! ```
//! use gtpfa::{assets, check::CheckConfig, gripper::Gripper, sampler::AntipodalSampler};
//! use gtpfa::pipeline::{Bucket, FilterInput, Filtered, NoRisk, SelectionWeights};
//! use gtpfa::prior::TaskPrior;
//!
//! let task = assets::task("pull-cube-tool").unwrap();
//! let gripper = Gripper::panda();
//! let object = &task.target_object().model;
//! let prior = TaskPrior::builtin("pull-cube-tool", object).unwrap();
//! let grasps = AntipodalSampler::new(object, &gripper).sample(200, 1);
//! let check = CheckConfig::default();
//! let input = FilterInput::new(&task.scene, task.target, &gripper, &prior.compiled, &check);
//! let f = Filtered::run(&input, &grasps, SelectionWeights::default(), &NoRisk);
//! assert_eq!(f.counts.total, 200);
//! // g* is kept or buffered, and never a geometry failure.
//! let best = &f.scored[f.selected().unwrap()];
//! assert!(matches!(best.verdict(), Bucket::Keep | Bucket::Buffer));
//! ```

use std::collections::BTreeMap;

use crate::check::{CheckConfig, GraspReport, check_grasps};
use crate::grasp::Grasp;
use crate::gripper::Gripper;
use crate::math::Pose;
use crate::prior::{CompiledPrior, ImageMaskPrior, PriorScene, PriorVerdict, Verdict};
use crate::scene::Scene;

mod counts;
mod report;
mod score;
mod selection;

pub use counts::{Counts, geometry_reasons, prior_reasons};
pub use report::{FILTER_REPORT_FORMAT, FILTER_REPORT_VERSION, FilterReport};
pub use score::{Bucket, NoRisk, RiskModel, ScoredCandidate, SelectionWeights, argmax, score_candidates, top_k};
pub use selection::{Method, MethodRows, Selection, by_s_base, pool_rows, select_all};

/// What the pipeline filters against: the scene with its target object, the gripper, the
/// compiled prior and the check settings.
#[derive(Clone, Copy, Debug)]
pub struct FilterInput<'a> {
    /// The scene (objects with poses, table).
    pub scene: &'a Scene,
    /// Index of the target object in `scene.objects`; candidates are in its frame.
    pub target: usize,
    /// The gripper.
    pub gripper: &'a Gripper,
    /// The task prior, grounded on the target object.
    pub prior: &'a CompiledPrior,
    /// Settings of the geometry checks.
    pub check: &'a CheckConfig,
}

impl<'a> FilterInput<'a> {
    /// The inputs of one filtering run.
    pub fn new(
        scene: &'a Scene,
        target: usize,
        gripper: &'a Gripper,
        prior: &'a CompiledPrior,
        check: &'a CheckConfig,
    ) -> Self {
        Self { scene, target, gripper, prior, check }
    }

    /// `world_from_object` of the target.
    pub fn world_from_object(&self) -> Pose {
        self.scene.objects[self.target].world_from_object
    }

    /// The target object as the prior sees it.
    pub fn prior_scene(&self) -> PriorScene<'a> {
        let placed = &self.scene.objects[self.target];
        PriorScene { object: &placed.model, world_from_object: placed.world_from_object, table: self.scene.table }
    }
}

/// The output of every stage of the pipeline, one entry per candidate in candidate order
/// (`ranked` excepted).
#[derive(Clone, Debug, Default)]
pub struct Filtered {
    /// Stage 1: geometry reports.
    pub reports: Vec<GraspReport>,
    /// Stage 2: the prior's verdicts (combined with an image mask when one was applied).
    pub verdicts: Vec<PriorVerdict>,
    /// Stage 3: every candidate's score terms and verdicts.
    pub scored: Vec<ScoredCandidate>,
    /// The weights stage 3 used.
    pub weights: SelectionWeights,
    /// Eligible candidate indices (kept or buffered), best S first.
    pub ranked: Vec<usize>,
    /// Candidates per [`Bucket`].
    pub counts: Counts,
    /// Per-reason counts of the geometry-passing candidates the prior did not keep.
    pub reasons: BTreeMap<String, usize>,
}

impl Filtered {
    /// Runs every stage.
    pub fn run(input: &FilterInput<'_>, grasps: &[Grasp], weights: SelectionWeights, risk: &dyn RiskModel) -> Self {
        let mut f = Self::default();
        f.check(input, grasps);
        f.evaluate_prior(input, grasps);
        f.score(grasps, weights, risk);
        f
    }

    /// Stage 1: the geometry checks of every candidate. Later stages must run again.
    pub fn check(&mut self, input: &FilterInput<'_>, grasps: &[Grasp]) {
        self.reports = check_grasps(input.scene, input.target, input.gripper, grasps, input.check);
    }

    /// Stage 2: the prior's verdict on every candidate (needs stage 1). Stage 3 must run again.
    pub fn evaluate_prior(&mut self, input: &FilterInput<'_>, grasps: &[Grasp]) {
        self.verdicts = prior_verdicts(input, grasps, &self.reports);
    }

    /// Stage 2b (optional): combines an image-mask prior with the verdicts: the contacts are
    /// projected into the label image, and the worse verdict and the lower `s_prior` win.
    pub fn apply_image_mask(&mut self, mask: &ImageMaskPrior, world_from_object: Pose) {
        for (v, r) in self.verdicts.iter_mut().zip(&self.reports) {
            let world: Vec<_> = r.contacts.iter().map(|c| world_from_object.transform_point(c.point)).collect();
            let m = mask.evaluate(&world);
            if m.verdict > v.verdict {
                *v = PriorVerdict { s_prior: m.s_prior.min(v.s_prior), ..m };
            } else {
                v.s_prior = v.s_prior.min(m.s_prior);
            }
        }
    }

    /// Stage 3: `S = s_base + λ·s_prior − β·r` with the risk model, the ranking, the counts
    /// and the reasons (needs stages 1 and 2).
    pub fn score(&mut self, grasps: &[Grasp], weights: SelectionWeights, risk: &dyn RiskModel) {
        self.set_scored(score_candidates(grasps, &self.reports, &self.verdicts, weights, risk), weights);
    }

    /// Stage 3 from scores computed elsewhere: the ranking, the counts and the reasons.
    pub fn set_scored(&mut self, scored: Vec<ScoredCandidate>, weights: SelectionWeights) {
        self.ranked = top_k(&scored, usize::MAX).iter().map(|s| s.index).collect();
        self.counts = Counts::of(&scored);
        self.reasons = prior_reasons(&scored);
        self.scored = scored;
        self.weights = weights;
    }

    /// g*: the best eligible candidate.
    pub fn selected(&self) -> Option<usize> {
        self.ranked.first().copied()
    }

    /// The kept candidates' indices, best first: kept and buffered ones, or kept ones only
    /// with `without_buffer`.
    pub fn kept(&self, without_buffer: bool) -> Vec<usize> {
        self.ranked
            .iter()
            .copied()
            .filter(|&i| !(without_buffer && self.scored[i].prior_verdict == Verdict::Buffer))
            .collect()
    }

    /// Per-reason counts of the geometry failures (one candidate may count under several).
    pub fn geometry_reasons(&self) -> BTreeMap<String, usize> {
        geometry_reasons(&self.reports)
    }
}

/// The prior's verdict on each candidate, given its geometry report.
pub fn prior_verdicts(input: &FilterInput<'_>, grasps: &[Grasp], reports: &[GraspReport]) -> Vec<PriorVerdict> {
    let pscene = input.prior_scene();
    grasps.iter().zip(reports).map(|(g, r)| input.prior.evaluate(&pscene, input.gripper, g, r)).collect()
}
