//! The data behind the inspector: a scene, a gripper, candidates, a prior and the cached
//! results of each stage of the filtering pipeline.
//!
//! No egui here: the web JavaScript API drives the same [`Session`] without a UI. Every stage
//! is the core's filtering pipeline ([`gtpfa::pipeline::Filtered`]); the session only remembers
//! which stage is stale, so a slider move re-scores without re-running the geometry checks.
//!
//! Opening a point cloud ([`Session::load_points`]) switches the session into point-cloud mode
//! ([`PointCloud`]): the candidates are then judged by graspnetAPI's evaluation rule on the
//! points, as `gtpfa check --points` (default rule, no crop) does, instead of by the pipeline.
//! Opening an object or a task leaves that mode.

use std::collections::{BTreeMap, BTreeSet};
use std::sync::Arc;

use gtpfa::check::{CheckConfig, GraspReport};
use gtpfa::cloud_check::{CloudRow, CloudSummary, PointCloudReason};
use gtpfa::grasp::Grasp;
use gtpfa::gripper::Gripper;
use gtpfa::io::json::GraspFrame;
use gtpfa::io::points::PointFormat;
use gtpfa::math::Vec3;
use gtpfa::object::ObjectModel;
use gtpfa::pipeline::{Counts, FilterInput, FilterReport, Filtered, NoRisk, ScoredCandidate, SelectionWeights};
use gtpfa::pointcloud::{EvalParams, PointCloudChecker, PointCloudRule};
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
    /// In point-cloud mode, the point-cloud checks' counts (the fields above are then those of
    /// the last mesh scene and mean nothing).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub point_cloud: Option<CloudSummary>,
}

/// The rule applied in point-cloud mode: graspnetAPI's evaluation rule with its default
/// parameters and no crop box, as `gtpfa check --points` by default.
pub fn cloud_rule() -> PointCloudRule {
    PointCloudRule::GraspNetEval(EvalParams::default())
}

/// The rule of [`cloud_rule`] in words, for the views.
pub const CLOUD_RULE_TEXT: &str = "graspnetAPI's evaluation rule (default parameters: any point in a finger or the \
     palm is collision_points, fewer than 10 points between the fingers is empty), no crop: every point counts";

/// A scene point cloud and the verdicts of the candidates against it (point-cloud mode).
#[derive(Debug)]
pub struct PointCloud {
    name: String,
    points: Vec<Vec3>,
    total: usize,
    notes: Vec<String>,
    bounds: (Vec3, Vec3),
    checker: PointCloudChecker,
    rows: Vec<CloudRow>,
    summary: CloudSummary,
    error: Option<String>,
    stale: bool,
}

impl PointCloud {
    /// The file the points came from.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The finite points (the candidates' frame).
    pub fn points(&self) -> &[Vec3] {
        &self.points
    }

    /// Points in the file, finite or not.
    pub fn total(&self) -> usize {
        self.total
    }

    /// Remarks on reading the file (ignored fields, dropped NaN points).
    pub fn notes(&self) -> &[String] {
        &self.notes
    }

    /// Lower and upper corners of the points' bounding box.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        self.bounds
    }

    /// One row per candidate (after [`Session::update`]).
    pub fn rows(&self) -> &[CloudRow] {
        &self.rows
    }

    /// Counts over the candidates (after [`Session::update`]).
    pub fn summary(&self) -> &CloudSummary {
        &self.summary
    }

    /// Why the candidates could not be checked, if they could not.
    pub fn error(&self) -> Option<&str> {
        self.error.as_deref()
    }

    fn check(&mut self, grasps: &[Grasp]) {
        match self.checker.check(grasps) {
            Ok(verdicts) => {
                self.rows = gtpfa::cloud_check::rows(&verdicts);
                self.error = None;
            }
            Err(e) => {
                self.rows.clear();
                self.error = Some(format!("the candidates cannot be checked: {e}"));
            }
        }
        self.summary = CloudSummary::of(&self.rows);
        if self.error.is_none() && self.summary.nothing_near_any() {
            self.error = Some(
                "no point lies near any candidate: are the points and the candidates in the same frame \
                 (camera or world) and in metres?"
                    .into(),
            );
        }
    }
}

/// A point-cloud row's verdict: `pass`, else its first reason (`collision_points`, `empty`).
pub fn cloud_verdict(row: &CloudRow) -> &'static str {
    row.reasons.first().map_or("pass", |r| r.code())
}

/// Whether the row fails for `reason`.
pub fn cloud_fails(row: &CloudRow, reason: PointCloudReason) -> bool {
    row.reasons.contains(&reason)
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
    grasps_sampled: bool,
    cloud: Option<PointCloud>,
    risk: Option<Risk>,
}

/// A risk model r(g) the session scores with, and what it is called.
#[derive(Clone)]
pub struct Risk {
    /// The model (e.g. a trained risk head r_φ).
    pub model: std::sync::Arc<dyn gtpfa::pipeline::RiskModel + Send + Sync>,
    /// Where it came from, for the panels (e.g. the models folder).
    pub name: String,
}

impl std::fmt::Debug for Risk {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Risk").field("name", &self.name).finish_non_exhaustive()
    }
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
            grasps_sampled: false,
            cloud: None,
            risk: None,
        })
    }

    /// Scores with `risk` from now on (`None`: no risk, r = 0). Only the scoring stage re-runs.
    pub fn set_risk(&mut self, risk: Option<Risk>) {
        self.risk = risk;
        self.score_stale = true;
    }

    /// The risk model scoring uses, if any.
    pub fn risk(&self) -> Option<&Risk> {
        self.risk.as_ref()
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

    /// The pose of the candidates' frame in the view: the target object's in the mesh scene,
    /// the identity in point-cloud mode (points and candidates share a frame).
    pub fn world_from_candidates(&self) -> gtpfa::math::Pose {
        if self.cloud.is_some() { gtpfa::math::Pose::IDENTITY } else { self.world_from_object() }
    }

    /// The point cloud, in point-cloud mode.
    pub fn cloud(&self) -> Option<&PointCloud> {
        self.cloud.as_ref()
    }

    /// Whether the session is in point-cloud mode.
    pub fn is_cloud(&self) -> bool {
        self.cloud.is_some()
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
        match &self.cloud {
            Some(c) => c.stale,
            None => self.geometry_stale || self.prior_stale || self.score_stale,
        }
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
        if let Some(c) = &mut self.cloud {
            // The rule does not use the gripper, but the view draws it: redraw.
            c.stale = true;
        }
        Ok(())
    }

    /// Replaces the candidates with `n` antipodal samples on the target object, placed in the
    /// scene. Not available in point-cloud mode (there is no object to sample on): returns
    /// `false` and changes nothing.
    pub fn sample(&mut self, n: usize, seed: u64) -> bool {
        if self.cloud.is_some() {
            return false;
        }
        let grasps = AntipodalSampler::in_scene(&self.scene, self.target, &self.gripper).sample(n, seed);
        self.set_grasps(&format!("{n} sampled (seed {seed})"), grasps);
        self.grasps_sampled = true;
        true
    }

    /// Replaces the candidates.
    pub fn set_grasps(&mut self, name: &str, grasps: Vec<Grasp>) {
        self.grasps = grasps;
        self.candidates_name = name.to_owned();
        self.grasps_sampled = false;
        self.geometry_stale = true;
        if let Some(c) = &mut self.cloud {
            c.stale = true;
        }
    }

    /// Reads a scene point cloud (`.pcd`, `.ply` vertices, `.npy` N×3..9, see
    /// [`gtpfa::io::points`]) and switches to point-cloud mode: from now on the candidates are
    /// judged by [`cloud_rule`] on these points. Candidates sampled on the object are dropped
    /// (they are in its frame); candidates read from a file are kept. Returns the number of
    /// finite points. On error nothing changes.
    pub fn load_points(&mut self, name: &str, bytes: &[u8]) -> Result<usize, SessionError> {
        let format = PointFormat::from_name(name)
            .ok_or_else(|| bad_file(name, "unknown point cloud format (use .pcd, .ply or .npy)"))?;
        let read = gtpfa::io::points::read_points(bytes, format)
            .map_err(|e| bad_file(name, format!("bad point cloud: {e}")))?;
        if read.points.is_empty() {
            let why = if read.total == 0 {
                "the file holds no points".to_owned()
            } else {
                format!("all {} points have a NaN or infinite coordinate", read.total)
            };
            return Err(bad_file(name, format!("no finite points: {why}")));
        }
        let checker = PointCloudChecker::new(&read.points, &cloud_rule())
            .map_err(|e| bad_file(name, format!("bad point cloud: {e}")))?;
        let bounds = read.points.iter().fold((read.points[0], read.points[0]), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
        let mut notes = read.notes.clone();
        notes.extend(read.dropped_warning());
        if self.grasps_sampled {
            self.set_grasps("none", Vec::new());
        }
        let n = read.points.len();
        self.cloud = Some(PointCloud {
            name: name.to_owned(),
            points: read.points,
            total: read.total,
            notes,
            bounds,
            checker,
            rows: Vec::new(),
            summary: CloudSummary::default(),
            error: None,
            stale: true,
        });
        self.scene_name = format!("point cloud {name}");
        // The pipeline's results are of the mesh scene: none of them applies any more.
        self.filtered = Filtered::default();
        self.geometry_stale = true;
        Ok(n)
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
        self.cloud = None;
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
    /// In point-cloud mode, runs the point-cloud checks instead (reported as `geometry`).
    pub fn update(&mut self) -> Ran {
        let mut ran = Ran::default();
        if let Some(cloud) = &mut self.cloud {
            if cloud.stale {
                cloud.check(&self.grasps);
                cloud.stale = false;
                ran.geometry = true;
                self.generation += 1;
            }
            return ran;
        }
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
            match &self.risk {
                Some(r) => self.filtered.score(&self.grasps, self.weights, r.model.as_ref()),
                None => self.filtered.score(&self.grasps, self.weights, &NoRisk),
            }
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
            point_cloud: self.cloud.as_ref().map(|c| c.summary.clone()),
        }
    }

    /// The kept candidates, best first (buffer ones too unless `without_buffer`). In
    /// point-cloud mode, the passing candidates in input order.
    pub fn kept(&self, without_buffer: bool) -> Vec<Grasp> {
        if let Some(c) = &self.cloud {
            return c.rows.iter().filter(|r| r.pass).filter_map(|r| self.grasps.get(r.index).copied()).collect();
        }
        self.filtered.kept(without_buffer).into_iter().map(|i| self.grasps[i]).collect()
    }

    /// The kept candidates as a GraspNet `.npy` file.
    pub fn kept_npy(&self, without_buffer: bool) -> Vec<u8> {
        gtpfa::io::npy::write_graspnet_npy(&self.kept(without_buffer))
    }

    /// The full report (every candidate's terms, verdict and reason) as JSON, in the format of
    /// `gtpfa filter --report`. In point-cloud mode: the points file, the rule, the summary and
    /// one row per candidate (as the rows of `gtpfa check --points --out`).
    pub fn report_json(&self) -> String {
        if let Some(c) = &self.cloud {
            let report = serde_json::json!({
                "format": "gtpfa.inspector-points-report",
                "version": 1,
                "points": { "file": c.name, "total": c.total, "used": c.points.len() },
                "candidates_file": self.candidates_name,
                "parameters": cloud_rule(),
                "crop": "none",
                "summary": c.summary,
                "candidates": c.rows,
            });
            return serde_json::to_string_pretty(&report).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"));
        }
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

    use gtpfa::math::Pose;

    /// A text PCD of `points`.
    /// Twelve points between the fingers of a 4 cm grasp at `x` (identity rotation).
    fn inner(x: f32) -> Vec<[f32; 3]> {
        (0..12)
            .map(|k| [x + 0.001 * (k % 3) as f32, 0.003 * (k % 4) as f32 - 0.005, 0.002 * (k % 5) as f32 - 0.004])
            .collect()
    }

    #[test]
    fn npy_and_ply_files_are_routed_by_shape_and_faces() {
        use crate::FileKind;
        let grasps = gtpfa::io::npy::write_graspnet_npy(&[Grasp::new(Pose::IDENTITY, 0.04)]);
        assert_eq!(FileKind::guess("g.npy", &grasps), Some(FileKind::Candidates), "N×17 is candidates");
        let points = gtpfa::io::points::write_points_npy(&[[0.0, 0.0, 0.0], [1.0, 2.0, 3.0]]);
        assert_eq!(FileKind::guess("scene.NPY", &points), Some(FileKind::Points), "N×3 is points");
        assert_eq!(
            FileKind::guess("junk.npy", b"\x93NUMPY junk"),
            Some(FileKind::Candidates),
            "unreadable: candidates"
        );
        assert_eq!(FileKind::guess("scene.pcd", b"# .PCD v0.7\nFIELDS x y z\n"), Some(FileKind::Points));
        let cloud = b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n";
        assert_eq!(FileKind::guess("scan.ply", cloud), Some(FileKind::Points), "vertices only: points");
        let mesh = b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n\
            element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
        assert_eq!(FileKind::guess("part.ply", mesh), Some(FileKind::Object), "a PLY with faces stays an object");
    }

    #[test]
    fn a_point_cloud_switches_modes_and_an_object_or_task_leaves_it() {
        let mut s = Session::builtin("pick-cube").unwrap();
        s.sample(40, 0);
        s.update();
        assert!(!s.is_cloud());
        // A pass (12 inner points), a collision (a point in the left finger) and an empty grasp.
        let mut pts = inner(0.0);
        pts.extend(inner(0.5));
        pts.push([0.5, -0.025, 0.0]);
        pts.extend(inner(1.0).into_iter().take(3));
        assert_eq!(s.load_points("scene.npy", &gtpfa::io::points::write_points_npy(&pts)).unwrap(), pts.len());
        assert!(s.is_cloud() && s.grasps().is_empty(), "sampled candidates are dropped on entering the mode");
        assert!(!s.sample(10, 0), "sampling is refused in point-cloud mode");
        let at = |x: f32| Grasp::new(Pose::from_translation(Vec3::new(x, 0.0, 0.0)), 0.04);
        let bytes = gtpfa::io::npy::write_graspnet_npy(&[at(0.0), at(0.5), at(1.0)]);
        assert_eq!(s.load_candidates("g.npy", &bytes).unwrap(), 3);
        assert!(s.update().geometry);
        let cloud = s.cloud().unwrap();
        let verdicts: Vec<&str> = cloud.rows().iter().map(cloud_verdict).collect();
        assert_eq!(verdicts, ["pass", "collision_points", "empty"]);
        assert_eq!(cloud.summary().passed, 1);
        assert_eq!(s.kept(false).len(), 1, "the passing candidate is the kept one");
        assert_eq!(s.summary().point_cloud.as_ref().map(|c| c.total), Some(3));
        let report: serde_json::Value = serde_json::from_str(&s.report_json()).unwrap();
        assert_eq!(report["candidates"][1]["reasons"][0], "collision_points");
        // Candidates loaded in the mode are kept when another cloud comes.
        s.load_points("again.npy", &gtpfa::io::points::write_points_npy(&[[0.0, 0.0, 0.0]])).unwrap();
        assert_eq!(s.grasps().len(), 3);
        // A bad cloud changes nothing.
        assert!(
            s.load_points("bad.pcd", b"not a pcd").unwrap_err().to_string().starts_with("bad.pcd: bad point cloud")
        );
        assert_eq!(s.cloud().unwrap().name(), "again.npy");

        let obj = b"v 0 0 0\nv 0.05 0 0\nv 0 0.05 0\nv 0 0 0.05\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n";
        s.load_object("tet.obj", obj).unwrap();
        assert!(!s.is_cloud(), "an object leaves point-cloud mode");
        s.update();
        assert_eq!(s.counts().total, 3, "the pipeline runs again on the candidates");

        s.load_points("scene.npy", &gtpfa::io::points::write_points_npy(&pts)).unwrap();
        s.load_task("pick-cube").unwrap();
        assert!(!s.is_cloud(), "a task leaves point-cloud mode");
        assert!(s.sample(10, 0));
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
