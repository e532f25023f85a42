//! # gtpfa — grasp-then-plan with failure attribution
//!
//! The portable core of gtpfa: parallel-jaw grasp geometry checks, candidate sampling and I/O,
//! task priors (a VLM's coarse constraints grounded on the object's parts), risk scoring, the
//! selection of g*, and failure attribution of rollouts to the grasp (FM-G1 / FM-G2) or to the
//! downstream planner (FM-P). It has no file system, threads or clocks — callers pass bytes and
//! text — and builds for `wasm32-unknown-unknown`. The `gtpfa` CLI, the egui inspector and the
//! browser's JavaScript API are thin front ends over it.
//!
//! # From candidates to g*
//!
//! The filtering pipeline ([`pipeline`]) runs the stages in order: candidates (sampled, or read
//! from a GraspNet `.npy`) → geometry checks ([`check`]) → the task prior's keep / buffer /
//! drop verdict ([`prior`]) → the score `S = s_base + λ·s_prior − β·r` with a risk model →
//! the ranking and g*, the best candidate that passes the checks and that the prior keeps or
//! buffers. The risk model is the extension point for scoring: [`pipeline::NoRisk`] before
//! training, the learned risk head after it (`attribution::nn::RiskHead`), or your own
//! [`pipeline::RiskModel`]:
//!
//! ```
//! use gtpfa::check::{CheckConfig, GraspReport};
//! use gtpfa::grasp::Grasp;
//! use gtpfa::gripper::Gripper;
//! use gtpfa::io::npy::{read_graspnet_npy, write_graspnet_npy};
//! use gtpfa::pipeline::{Bucket, FilterInput, Filtered, RiskModel, SelectionWeights};
//! use gtpfa::prior::{PriorVerdict, TaskPrior};
//! use gtpfa::sampler::AntipodalSampler;
//!
//! // A built-in task (PullCubeTool: an L-shaped tool on a table) and a gripper preset.
//! let task = gtpfa::assets::task("pull-cube-tool")?;
//! let object = &task.target_object().model;
//! let gripper = Gripper::panda();
//!
//! // Candidates in the object's frame: sampled here, and read back from the GraspNet
//! // `GraspGroup` bytes (N × 17) that a detector or `gtpfa sample` would give.
//! let sampled = AntipodalSampler::new(object, &gripper).sample(300, 7);
//! let grasps = read_graspnet_npy(&write_graspnet_npy(&sampled))?;
//!
//! // The task prior: the built-in one (a VLM-style reply and its grounded regions and rules).
//! // `TaskPrior::from_file_text` reads your own; `prior::GroundedPrior` builds one in code.
//! let prior = TaskPrior::builtin("pull-cube-tool", object)?;
//!
//! // A risk model r(g) ∈ [0, 1]: here, wide openings are riskier.
//! struct WideOpening;
//! impl RiskModel for WideOpening {
//!     fn risk(&self, grasp: &Grasp, _: &GraspReport, _: &PriorVerdict) -> f32 {
//!         grasp.width / 0.08
//!     }
//! }
//!
//! // Checks → prior → S = s_base + λ·s_prior − β·r → ranking → g*.
//! let check = CheckConfig::default();
//! let input = FilterInput::new(&task.scene, task.target, &gripper, &prior.compiled, &check);
//! let weights = SelectionWeights { lambda: 1.0, beta: 0.5 };
//! let f = Filtered::run(&input, &grasps, weights, &WideOpening);
//!
//! let c = f.counts; // every candidate lands in exactly one bucket
//! assert_eq!(c.total, 300);
//! assert_eq!(c.geometry_fail + c.keep + c.buffer + c.drop, c.total);
//! let best = f.selected().expect("some candidates pass the checks and the prior");
//! let s = &f.scored[best];
//! assert!(matches!(s.verdict(), Bucket::Keep | Bucket::Buffer));
//! assert!((s.score - (s.s_base + 1.0 * s.s_prior - 0.5 * s.risk)).abs() < 1e-6);
//! assert!(f.ranked.iter().all(|&i| f.scored[i].score <= s.score));
//! println!("g* = candidate {best}: S = {:.3} ({})", s.score, s.reason);
//!
//! // The kept set, best first, as a GraspNet .npy for the next tool in the chain.
//! let kept: Vec<Grasp> = f.kept(false).into_iter().map(|i| grasps[i]).collect();
//! assert_eq!(read_graspnet_npy(&write_graspnet_npy(&kept))?.len(), c.keep + c.buffer);
//! # Ok::<(), gtpfa::Error>(())
//! ```
//!
//! Each stage is also a method of [`pipeline::Filtered`] (`check`, `evaluate_prior`, `score`),
//! so a caller that caches — the inspector — re-scores a λ change without re-checking the
//! geometry. [`pipeline::FilterReport`] writes the JSON report of `gtpfa filter --report`.
//! The repository's `examples/` folder has whole programs that embed this crate.
//!
//! # Map of the modules
//!
//! Scenes and candidates:
//! - [`assets`] — the built-in objects, tasks and priors of the paper, compiled in.
//! - [`task`], [`scene`], [`object`] — task files; objects placed on a table; objects as named
//!   parts (boxes, spheres, capsules, cylinders, meshes) with functional parts and mass.
//! - [`mesh`] — OBJ / STL from bytes, closed-manifold validation.
//! - [`grasp`] — [`grasp::Grasp`] and the grasp frame; GraspNet and ManiSkill conversions.
//! - [`gripper`] — parallel-jaw gripper models: presets and TOML / JSON files.
//! - [`rest`] — how an object rests on the table: lowest point down, or its quasi-static
//!   stable poses with their probabilities.
//! - [`sampler`] — seeded surface sampler; antipodal grasp sampler that places candidates in
//!   the scene (table-aware approaches, fitted depth, back-off), with rejection counts.
//! - [`io`] — candidate files: GraspNet `.npy` ([`io::npy`]) and JSON ([`io::json`]).
//! - [`nms`] — grasp non-maximum suppression with GraspNet semantics.
//!
//! Filtering and selection:
//! - [`check`] — geometry checks (width, collisions, approach corridor, contacts, force
//!   closure), [`check::GraspReport`] with reason codes, `s_base`.
//! - [`pointcloud`] — the same decisions on a point cloud (graspnetAPI's rules).
//! - [`cloud_check`] — a batch's point-cloud verdicts as rows with reason codes and counts.
//! - [`prior`] — task priors: the VLM reply ([`prior::PriorText`]), its grounded regions and
//!   rules ([`prior::GroundedPrior`]), their evaluation ([`prior::CompiledPrior`]), prior files
//!   and built-in priors ([`prior::TaskPrior`]), image masks, the prompt and Set-of-Mark marks.
//! - [`pipeline`] — the stages above in one place, scores, [`pipeline::Bucket`] verdicts,
//!   [`pipeline::Counts`], ranking and g*, [`pipeline::FilterReport`].
//! - [`som`], [`camera`], [`palette`] — the Set-of-Mark picture a VLM is shown: cameras and
//!   the part colours.
//!
//! Rollouts and failure attribution:
//! - [`episode`] — episode records of grasp-conditioned rollouts (JSON Lines), grasp statistics.
//! - [`attribution`] — weak labels, features, kNN prior, D / E fusion, routing, metrics, a
//!   seeded synthetic run; with the feature `nn` the candle models D, E and the risk head
//!   (`attribution::nn`, safetensors + JSON), with `train` their seeded training
//!   (`attribution::train`). Both features are on by default.
//!
//! Shared: [`error`] ([`Error`]: what is wrong and where — row, field), [`math`] (glam types,
//! validated rotations).
//!
//! # Conventions
//!
//! - Transforms are named `a_from_b` and applied on the left (`world_from_object * p_object`).
//! - The grasp frame is described in [`grasp`] (z approach, y closing, origin between the pads).
//! - Units are metres, radians and seconds.
//! - Probabilities over failure modes are ordered G1, G2, P.
#![warn(missing_docs)]

pub mod assets;
pub mod attribution;
pub mod camera;
pub mod check;
pub mod cloud_check;
pub mod episode;
pub mod error;
pub mod grasp;
pub mod gripper;
pub mod io;
pub mod math;
pub mod mesh;
pub mod nms;
pub mod object;
pub mod palette;
pub mod pipeline;
pub mod pointcloud;
pub mod policy;
pub mod prior;
pub mod rest;
pub mod sampler;
pub mod scene;
pub mod som;
pub mod task;
pub mod trajectory;

pub use error::{Error, Result};
