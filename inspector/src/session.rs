//! The data behind the inspector: a scene, a gripper, candidates, a prior and the cached
//! results of each stage of the filtering pipeline.
//!
//! No egui here: the web JavaScript API drives the same [`Session`] without a UI. Every stage
//! is the core's filtering pipeline ([`gtpfa::pipeline::Filtered`]); the session only remembers
//! which stage is stale, so a slider move re-scores without re-running the geometry checks.

use std::collections::{BTreeMap, BTreeSet};
use std::sync::Arc;

use gtpfa::check::{CheckConfig, GraspReport};
use gtpfa::grasp::Grasp;
use gtpfa::gripper::Gripper;
use gtpfa::io::json::GraspFrame;
use gtpfa::object::ObjectModel;
use gtpfa::pipeline::{Counts, FilterInput, FilterReport, Filtered, NoRisk, ScoredCandidate, SelectionWeights};
use gtpfa::prior::TaskPrior;
use gtpfa::sampler::AntipodalSampler;
use gtpfa::scene::Scene;
use serde::Serialize;

/// A problem with an input; the message names the file and what is wrong with it.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    /// A file could not be read as what its name says.
    #[error("{name}: {message}")]
    BadFile {
        /// The file name as given.
        name: String,
        /// What is wrong.
        message: String,
    },
    /// Anything else the core refused (unknown task or gripper, a prior that does not ground).
    #[error("{0}")]
    Core(String),
}

fn bad_file(name: &str, message: impl std::fmt::Display) -> SessionError {
    SessionError::BadFile { name: name.to_owned(), message: message.to_string() }
}

/// A compact summary of the current results (counts, reasons, g*), for the JavaScript API.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ResultSummary {
    /// Scene name.
    pub scene: String,
    /// Gripper name.
    pub gripper: String,
    /// Selection weights in use.
    pub weights: SelectionWeights,
    /// Counts per bucket.
    pub counts: Counts,
    /// Per-reason counts of the geometry-passing candidates that the prior did not keep.
    pub reasons: BTreeMap<String, usize>,
    /// Per-reason counts of geometry failures (a candidate may fail for several reasons).
    pub geometry_reasons: BTreeMap<String, usize>,
    /// g*: the selected candidate (highest S among the eligible), if any.
    pub selected: Option<usize>,
    /// Eligible candidate indices, best first.
    pub ranked: Vec<usize>,
    /// Non-fatal problems met while loading the prior.
    pub warnings: Vec<String>,
}

/// A scene, a gripper, candidates, a task prior and the results of filtering them.
#[derive(Debug)]
pub struct Session {
    scene_name: String,
    task: Option<String>,
    scene: Scene,
    target: usize,
    gripper: Gripper,
    config: CheckConfig,
    grasps: Vec<Grasp>,
    candidates_name: String,
    prior: TaskPrior,
    prior_name: String,
    weights: SelectionWeights,
    filtered: Filtered,
    geometry_stale: bool,
    prior_stale: bool,
    score_stale: bool,
    generation: u64,
}

/// Which stages [`Session::update`] ran.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Ran {
    /// The geometry checks.
    pub geometry: bool,
    /// The prior evaluation.
    pub prior: bool,
    /// The scoring and ranking.
    pub score: bool,
}

impl Ran {
    /// Whether anything ran.
    pub fn any(self) -> bool {
        self.geometry || self.prior || self.score
    }
}

impl Session {
    /// A built-in task with its built-in prior, the Panda gripper and no candidates yet.
    pub fn builtin(task: &str) -> Result<Self, SessionError> {
        let t = gtpfa::assets::task(task).map_err(|e| SessionError::Core(e.to_string()))?;
        let object = t.scene.objects[t.target].model.clone();
        let prior = TaskPrior::builtin(&t.spec.name, &object)
            .map_err(|e| SessionError::Core(format!("built-in prior of `{}`: {e}", t.spec.name)))?;
        Ok(Self {
            scene_name: t.spec.name.clone(),
            task: Some(t.spec.name.clone()),
            scene: t.scene,
            target: t.target,
            gripper: Gripper::panda(),
            config: CheckConfig::default(),
            grasps: Vec::new(),
            candidates_name: "none".into(),
            prior,
            prior_name: format!("built-in prior of {}", t.spec.name),
            weights: SelectionWeights::default(),
            filtered: Filtered::default(),
            geometry_stale: true,
            prior_stale: true,
            score_stale: true,
            generation: 0,
        })
    }

    /// Scene name (the task, or the object file).
    pub fn scene_name(&self) -> &str {
        &self.scene_name
    }

    /// The built-in task the scene came from, if any.
    pub fn task(&self) -> Option<&str> {
        self.task.as_deref()
    }

    /// The scene.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The target object.
    pub fn object(&self) -> &ObjectModel {
        &self.scene.objects[self.target].model
    }

    /// `world_from_object` of the target.
    pub fn world_from_object(&self) -> gtpfa::math::Pose {
        self.scene.objects[self.target].world_from_object
    }

    /// The gripper.
    pub fn gripper(&self) -> &Gripper {
        &self.gripper
    }

    /// The candidates (target object frame).
    pub fn grasps(&self) -> &[Grasp] {
        &self.grasps
    }

    /// Where the candidates came from.
    pub fn candidates_name(&self) -> &str {
        &self.candidates_name
    }

    /// The task prior.
    pub fn prior(&self) -> &TaskPrior {
        &self.prior
    }

    /// Where the prior came from.
    pub fn prior_name(&self) -> &str {
        &self.prior_name
    }

    /// Selection weights.
    pub fn weights(&self) -> SelectionWeights {
        self.weights
    }

    /// Geometry reports, one per candidate (after [`Session::update`]).
    pub fn reports(&self) -> &[GraspReport] {
        &self.filtered.reports
    }

    /// Scored candidates, one per candidate, in candidate order (after [`Session::update`]).
    pub fn scored(&self) -> &[ScoredCandidate] {
        &self.filtered.scored
    }

    /// Eligible candidate indices, best first.
    pub fn ranked(&self) -> &[usize] {
        &self.filtered.ranked
    }

    /// g*: the best eligible candidate.
    pub fn selected(&self) -> Option<usize> {
        self.filtered.selected()
    }

    /// Counts per bucket.
    pub fn counts(&self) -> Counts {
        self.filtered.counts
    }

    /// Per-reason counts of the geometry-passing candidates the prior did not keep.
    pub fn reasons(&self) -> &BTreeMap<String, usize> {
        &self.filtered.reasons
    }

    /// Bumped every time results change; views cache derived data by it.
    pub fn generation(&self) -> u64 {
        self.generation
    }

    /// Whether some stage must run before the results are current.
    pub fn is_stale(&self) -> bool {
        self.geometry_stale || self.prior_stale || self.score_stale
    }

    /// Loads another built-in task (scene, object, built-in prior); keeps candidates only if
    /// asked to (they are in the old object's frame).
    pub fn load_task(&mut self, task: &str) -> Result<(), SessionError> {
        let mut next = Self::builtin(task)?;
        next.gripper = self.gripper.clone();
        next.weights = self.weights;
        next.generation = self.generation + 1;
        *self = next;
        Ok(())
    }

    /// Selects a gripper preset (`panda`, `robotiq-2f85`, `graspnet`).
    pub fn set_gripper_preset(&mut self, name: &str) -> Result<(), SessionError> {
        self.gripper = Gripper::preset(name).map_err(|e| SessionError::Core(e.to_string()))?;
        self.geometry_stale = true;
        Ok(())
    }

    /// Replaces the candidates with `n` antipodal samples on the target object, placed in the scene.
    pub fn sample(&mut self, n: usize, seed: u64) {
        self.grasps = AntipodalSampler::in_scene(&self.scene, self.target, &self.gripper).sample(n, seed);
        self.candidates_name = format!("{n} sampled (seed {seed})");
        self.geometry_stale = true;
    }

    /// Replaces the candidates.
    pub fn set_grasps(&mut self, name: &str, grasps: Vec<Grasp>) {
        self.grasps = grasps;
        self.candidates_name = name.to_owned();
        self.geometry_stale = true;
    }

    /// Reads a candidates file by its name: GraspNet `.npy` or `.json`. On error nothing changes.
    pub fn load_candidates(&mut self, name: &str, bytes: &[u8]) -> Result<usize, SessionError> {
        let lower = name.to_ascii_lowercase();
        let grasps = if lower.ends_with(".npy") {
            gtpfa::io::npy::read_graspnet_npy(bytes).map_err(|e| bad_file(name, format!("bad GraspNet .npy: {e}")))?
        } else if lower.ends_with(".json") {
            let text = std::str::from_utf8(bytes).map_err(|e| bad_file(name, format!("not UTF-8 text: {e}")))?;
            let list = gtpfa::io::json::read_grasps_json(text)
                .map_err(|e| bad_file(name, format!("bad candidates JSON: {e}")))?;
            if list.frame == Some(GraspFrame::World) {
                return Err(bad_file(
                    name,
                    "candidates are in the world frame; the inspector expects the object frame",
                ));
            }
            list.grasps
        } else {
            return Err(bad_file(name, "unknown candidates format (use .npy or .json)"));
        };
        let n = grasps.len();
        self.set_grasps(name, grasps);
        Ok(n)
    }

    /// Reads an object file (any of [`gtpfa::object::OBJECT_FORMATS`]: a `.toml`/`.json` object
    /// spec, a mesh whose groups become parts, or a single-link `.urdf`) and makes it the
    /// target. Files it refers to can only be built-in meshes here. The prior is grounded again
    /// on the new object; when it does not ground, a neutral prior takes its place and a warning
    /// says so. On error nothing changes.
    pub fn load_object(&mut self, name: &str, bytes: &[u8]) -> Result<(), SessionError> {
        let mut resolve = |file: &str| gtpfa::assets::mesh_bytes(file).or_else(|_| gtpfa::object::no_files(file));
        let model = ObjectModel::from_file_bytes(name, bytes, &mut resolve, &gtpfa::object::LoadOptions::default())
            .map_err(|e| bad_file(name, format!("bad object: {e}")))?;
        let (prior, warning) = match self.reground(&model) {
            Ok(p) => (p, None),
            Err(e) => (neutral_prior(&model)?, Some(format!("{}: {e}; using a neutral prior", self.prior_name))),
        };
        self.scene.objects[self.target].model = Arc::new(model);
        self.scene_name = format!("{} with {name}", self.task.as_deref().unwrap_or("scene"));
        self.prior = prior;
        if let Some(w) = warning {
            self.prior.warnings.push(w);
            self.prior_name = "neutral prior".into();
        }
        self.geometry_stale = true;
        self.prior_stale = true;
        Ok(())
    }

    fn reground(&self, object: &ObjectModel) -> gtpfa::Result<TaskPrior> {
        let grounded = Some(self.prior.compiled.prior().clone());
        let reply = prior_reply_text(&self.prior.text);
        TaskPrior::new(&reply, grounded, object, &BTreeMap::new())
    }

    /// Reads a prior file (TOML/JSON prior file, or a bare reply in `.txt`/`.md`/`.yaml`) and
    /// grounds it on the target object. On error nothing changes.
    pub fn load_prior(&mut self, name: &str, text: &str) -> Result<(), SessionError> {
        let prior = TaskPrior::from_file_text(name, text, self.object(), &BTreeMap::new())
            .map_err(|e| bad_file(name, format!("bad prior: {e}")))?;
        self.prior = prior;
        self.prior_name = name.to_owned();
        self.prior_stale = true;
        Ok(())
    }

    /// Sets λ and β.
    pub fn set_weights(&mut self, weights: SelectionWeights) {
        if weights != self.weights {
            self.weights = weights;
            self.score_stale = true;
        }
    }

    /// The prior's geometric rules with their enable switches.
    pub fn rules(&self) -> impl Iterator<Item = (&gtpfa::prior::GeometricRule, bool)> {
        self.prior.compiled.prior().rules.iter().zip(self.prior.compiled.rule_enabled.iter().copied())
    }

    /// Turns rule `index` of the prior on or off.
    pub fn set_rule_enabled(&mut self, index: usize, on: bool) {
        if let Some(flag) = self.prior.compiled.rule_enabled.get_mut(index)
            && *flag != on
        {
            *flag = on;
            self.prior_stale = true;
        }
    }

    /// Turns every rule with this code on or off; an unknown code is an error naming the known ones.
    pub fn set_rule_enabled_by_code(&mut self, code: &str, on: bool) -> Result<(), SessionError> {
        let known: BTreeSet<&str> = self.prior.compiled.prior().rules.iter().map(|r| r.code()).collect();
        if !known.contains(code) {
            return Err(SessionError::Core(format!(
                "the prior has no rule `{code}` (it has: {})",
                if known.is_empty() { "none".to_owned() } else { known.into_iter().collect::<Vec<_>>().join(", ") }
            )));
        }
        let hits: Vec<usize> =
            self.rules().enumerate().filter(|(_, (r, _))| r.code() == code).map(|(i, _)| i).collect();
        for i in hits {
            self.set_rule_enabled(i, on);
        }
        Ok(())
    }

    /// Runs the stale stages: geometry checks, prior evaluation, scoring.
    pub fn update(&mut self) -> Ran {
        let mut ran = Ran::default();
        let input = FilterInput::new(&self.scene, self.target, &self.gripper, &self.prior.compiled, &self.config);
        if self.geometry_stale {
            self.filtered.check(&input, &self.grasps);
            self.geometry_stale = false;
            self.prior_stale = true;
            ran.geometry = true;
        }
        if self.prior_stale {
            self.filtered.evaluate_prior(&input, &self.grasps);
            self.prior_stale = false;
            self.score_stale = true;
            ran.prior = true;
        }
        if self.score_stale {
            self.filtered.score(&self.grasps, self.weights, &NoRisk);
            self.score_stale = false;
            ran.score = true;
            self.generation += 1;
        }
        ran
    }

    /// Per-reason counts of the geometry failures (one candidate may count under several).
    pub fn geometry_reasons(&self) -> BTreeMap<String, usize> {
        self.filtered.geometry_reasons()
    }

    /// Counts, reasons, g* and the ranking.
    pub fn summary(&self) -> ResultSummary {
        ResultSummary {
            scene: self.scene_name.clone(),
            gripper: self.gripper.name.clone(),
            weights: self.weights,
            counts: self.filtered.counts,
            reasons: self.filtered.reasons.clone(),
            geometry_reasons: self.geometry_reasons(),
            selected: self.selected(),
            ranked: self.filtered.ranked.clone(),
            warnings: self.prior.warnings.clone(),
        }
    }

    /// The kept candidates, best first (buffer ones too unless `without_buffer`).
    pub fn kept(&self, without_buffer: bool) -> Vec<Grasp> {
        self.filtered.kept(without_buffer).into_iter().map(|i| self.grasps[i]).collect()
    }

    /// The kept candidates as a GraspNet `.npy` file.
    pub fn kept_npy(&self, without_buffer: bool) -> Vec<u8> {
        gtpfa::io::npy::write_graspnet_npy(&self.kept(without_buffer))
    }

    /// The full report (every candidate's terms, verdict and reason) as JSON, in the format of
    /// `gtpfa filter --report`.
    pub fn report_json(&self) -> String {
        let file = FilterReport {
            scene: &self.scene_name,
            gripper: &self.gripper.name,
            prior: &self.prior,
            filtered: &self.filtered,
        };
        file.to_json().unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
    }
}

/// The five fields written back as a reply text.
fn prior_reply_text(t: &gtpfa::prior::PriorText) -> String {
    let value = |s: &str| if s.trim().is_empty() { "none".to_owned() } else { s.replace('\n', " ") };
    format!(
        "preferred_grasp_region: {}\nforbidden_grasp_region: {}\noptional_buffer_region: {}\ngeometric_rule: {}\nexplanation: {}\n",
        value(&t.preferred_grasp_region),
        value(&t.forbidden_grasp_region),
        value(&t.optional_buffer_region),
        value(&t.geometric_rule),
        value(&t.explanation),
    )
}

fn neutral_prior(object: &ObjectModel) -> Result<TaskPrior, SessionError> {
    TaskPrior::neutral(object).map_err(|e| SessionError::Core(format!("neutral prior: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_add_up_and_rules_change_them() {
        let mut s = Session::builtin("pull-cube-tool").unwrap();
        s.sample(300, 0);
        assert!(s.update().geometry);
        let c = s.counts();
        assert_eq!(c.total, 300);
        assert_eq!(c.geometry_fail + c.keep + c.buffer + c.drop, 300, "buckets {c:?} do not add up");
        // λ only re-scores.
        s.set_weights(SelectionWeights { lambda: 2.0, beta: 1.0 });
        let ran = s.update();
        assert!(ran.score && !ran.prior && !ran.geometry, "a weight change ran {ran:?}");
        assert_eq!(s.counts(), c, "λ changed the counts");
    }

    #[test]
    fn bad_files_leave_the_session_as_it_was() {
        let mut s = Session::builtin("pull-cube-tool").unwrap();
        s.sample(50, 1);
        s.update();
        let before = s.summary();
        let e = s.load_candidates("cands.npy", b"not a numpy file").unwrap_err();
        assert!(e.to_string().starts_with("cands.npy: bad GraspNet .npy"), "{e}");
        let e = s.load_candidates("cands.csv", b"1,2,3").unwrap_err();
        assert!(e.to_string().contains("unknown candidates format"), "{e}");
        let e = s.load_prior("p.txt", "preferred_grasp_region: handle").unwrap_err();
        assert!(e.to_string().contains("forbidden_grasp_region"), "{e}");
        let e = s.load_object("o.stl", b"solid nothing").unwrap_err();
        assert!(e.to_string().starts_with("o.stl: bad object"), "{e}");
        s.update();
        assert_eq!(s.summary(), before);
    }

    #[test]
    fn kept_npy_round_trips() {
        let mut s = Session::builtin("pick-cube").unwrap();
        s.sample(100, 2);
        s.update();
        let bytes = s.kept_npy(false);
        let back = gtpfa::io::npy::read_graspnet_npy(&bytes).unwrap();
        assert_eq!(back.len(), s.counts().eligible());
        let report: serde_json::Value = serde_json::from_str(&s.report_json()).unwrap();
        assert_eq!(report["candidates"].as_array().unwrap().len(), 100);
    }
}
