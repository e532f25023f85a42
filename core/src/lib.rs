//! # gtpfa — grasp-then-plan with failure attribution
//!
//! The portable core of gtpfa: parallel-jaw grasp geometry checks, candidate sampling and I/O,
//! task-prior region masks, risk scoring and failure attribution. It has no file system, threads
//! or clocks, and builds for `wasm32-unknown-unknown`.
//!
//! Conventions used everywhere:
//! - transforms are named `a_from_b` and applied on the left (`world_from_object * p_object`);
//! - the grasp frame is described in [`grasp`] (z approach, y closing, origin between the pads);
//! - units are metres, radians and seconds;
//! - probabilities over failure modes are ordered G1, G2, P.
//!
//! ```
//! use gtpfa::{assets, check::{CheckConfig, check_grasps}, gripper::Gripper, sampler::AntipodalSampler};
//! let task = assets::task("pick-cube").unwrap();
//! let gripper = Gripper::panda();
//! let target = task.target_object();
//! let grasps = AntipodalSampler::new(&target.model, &gripper).sample(50, 7);
//! let reports = check_grasps(&task.scene, task.target, &gripper, &grasps, &CheckConfig::default());
//! assert!(reports.iter().any(|r| r.pass), "some sampled grasps on a cube must pass");
//! ```
#![warn(missing_docs)]

pub mod assets;
pub mod attribution;
pub mod check;
pub mod episode;
pub mod error;
pub mod grasp;
pub mod gripper;
pub mod io;
pub mod math;
pub mod mesh;
pub mod nms;
pub mod object;
pub mod pointcloud;
pub mod prior;
pub mod sampler;
pub mod scene;
pub mod som;
pub mod task;

pub use error::{Error, Result};
