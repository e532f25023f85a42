//! The subcommands.

pub mod attribute;
pub mod check;
pub mod closed_loop;
pub mod filter;
pub mod info;
pub mod prompt;
pub mod rollout;
pub mod sample;
pub mod serve;
#[cfg(feature = "vlm")]
pub mod vlm;

use std::path::PathBuf;

/// Where the scene comes from: a built-in task (optionally with a custom target object), or a
/// custom object alone on a table.
#[derive(Debug, clap::Args)]
pub struct SceneArgs {
    /// Built-in task (see `gtpfa tasks`), e.g. `pull-cube-tool` or `PullCubeTool-v1`.
    #[arg(long, short = 't', default_value = "pull-cube-tool")]
    pub task: String,
    /// Your own object (TOML/JSON object file, or an OBJ/STL mesh). With --task it replaces the
    /// task's target object; with --alone it is placed alone on a table at the origin.
    #[arg(long)]
    pub object: Option<PathBuf>,
    /// Place --object alone on a table instead of in the task's scene.
    #[arg(long, requires = "object")]
    pub alone: bool,
    /// Gripper preset (panda, robotiq-2f85, graspnet) or a TOML/JSON gripper file.
    #[arg(long, short = 'g', default_value = "panda")]
    pub gripper: String,
}

impl SceneArgs {
    /// The scene and the index of the target object.
    pub fn load(&self) -> anyhow::Result<(gtpfa::scene::Scene, usize, String)> {
        match (&self.object, self.alone) {
            (Some(path), true) => Ok((crate::inputs::object_scene(path)?, 0, path.display().to_string())),
            (custom, _) => {
                let t = crate::inputs::task(&self.task, custom.as_deref())?;
                let name = t.spec.name.clone();
                Ok((t.scene, t.target, name))
            }
        }
    }
}

/// Where the candidates come from: a file, or the antipodal sampler.
#[derive(Debug, clap::Args)]
pub struct CandidateArgs {
    /// Candidates (.npy GraspNet GraspGroup or .json) in the target object's frame. Without it,
    /// `-n` candidates are sampled with `--seed`.
    #[arg(long, short = 'c')]
    pub candidates: Option<PathBuf>,
    /// Candidates to sample when --candidates is not given.
    #[arg(short = 'n', long, default_value_t = 1000)]
    pub count: usize,
    /// Seed for sampling (the same seed gives the same candidates).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

impl CandidateArgs {
    /// Reads the candidates file, or samples on `object` with `gripper`.
    pub fn load(
        &self,
        object: &gtpfa::object::ObjectModel,
        gripper: &gtpfa::gripper::Gripper,
    ) -> anyhow::Result<Vec<gtpfa::grasp::Grasp>> {
        crate::inputs::sample_count("-n", self.count)?;
        match &self.candidates {
            Some(path) => crate::inputs::candidates(path),
            None => Ok(gtpfa::sampler::AntipodalSampler::new(object, gripper).sample(self.count, self.seed)),
        }
    }
}
