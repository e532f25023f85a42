//! The core's integration tests, one binary (one link instead of one per file).

mod assets;
mod attribution_formulas;
mod attribution_training;
mod check_equivalence;
mod check_geometry;
mod grasp_frames;
mod gripper_files;
mod grounding_corpus;
mod hostile_inputs;
mod io_fuzz_regressions;
mod io_json;
mod io_npy;
mod mesh_import;
mod nms_graspnet;
mod pipeline;
mod pointcloud_reference;
mod pointcloud_rules;
mod prior_masks;
mod prior_reply;
mod prompt_marks;
mod rest;
mod sampler;
mod som_render;
mod support;
