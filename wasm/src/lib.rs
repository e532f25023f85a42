//! `gtpfa-wasm`: the gtpfa inspector in the browser and a JavaScript API over the core.
//!
//! - [`Pipeline`] (all targets; used from JavaScript on wasm32): load candidates, objects and
//!   priors, run the checks and the filtering, read the results as plain JavaScript objects.
//!   Thin bindings over [`gtpfa_inspector::Session`], which calls the core; errors are thrown
//!   as JavaScript `Error`s with the message naming the file and the problem.
//! - `WebHandle` (wasm32 only): the inspector running in a canvas through eframe's `WebRunner`.
//!
//! Build the page with `scripts/build-web.sh`, open it with `gtpfa serve`.
#![warn(missing_docs)]

mod api;
#[cfg(target_arch = "wasm32")]
mod web;

pub use api::Pipeline;
#[cfg(target_arch = "wasm32")]
pub use web::WebHandle;
