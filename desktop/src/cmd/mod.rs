//! The subcommands.

pub mod attribute;
pub mod check;
pub mod check_points;
pub mod closed_loop;
pub mod filter;
pub mod info;
pub mod learn;
pub mod prompt;
pub mod results;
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
    /// Your own object: a TOML/JSON object file, a mesh (.obj, .stl, .ply, .gltf, .glb; OBJ groups,
    /// materials or glTF nodes become named parts) or a single-link .urdf. With --task it
    /// replaces the task's target object; with --alone it is placed alone on a table.
    #[arg(long)]
    pub object: Option<PathBuf>,
    /// Place --object alone on a table instead of in the task's scene (see --rest).
    #[arg(long, requires = "object")]
    pub alone: bool,
    /// Scale --object uniformly by this factor (0.001 for a mesh in millimetres, 0.01 for
    /// centimetres); a warning suggests it when the object is larger than a table-top object.
    #[arg(long, default_value_t = 1.0, requires = "object")]
    pub scale: f32,
    /// How --alone rests the object on the table: `lowest` (its lowest point on the table, as
    /// oriented in its file), `stable` (its most probable quasi-static resting pose),
    /// `stable:K` (the K-th most probable, from 1), or `origin` (its frame's origin on the
    /// table, as is). The pose is printed and saved in reports.
    #[arg(long, default_value = "lowest", requires = "alone", value_parser = crate::inputs::parse_rest)]
    pub rest: crate::inputs::Rest,
    /// Gripper preset (panda, robotiq-2f85, graspnet) or a TOML/JSON gripper file.
    #[arg(long, short = 'g', default_value = "panda")]
    pub gripper: String,
}

impl SceneArgs {
    /// How --object is loaded (`--scale`).
    pub fn load_options(&self) -> anyhow::Result<gtpfa::object::LoadOptions> {
        let scale = crate::inputs::in_range("--scale", self.scale, 1e-6..=1e6, "")?;
        Ok(gtpfa::object::LoadOptions { scale })
    }

    /// The scene and the index of the target object.
    pub fn load(&self) -> anyhow::Result<(gtpfa::scene::Scene, usize, String)> {
        match (&self.object, self.alone) {
            (Some(path), true) => Ok((
                crate::inputs::object_scene(path, self.rest, &self.load_options()?)?,
                0,
                path.display().to_string(),
            )),
            (custom, _) => {
                let t = crate::inputs::task_with_object(&self.task, custom.as_deref(), &self.load_options()?)?;
                let name = t.spec.name.clone();
                Ok((t.scene, t.target, name))
            }
        }
    }
}

/// Where the candidates come from: a file, or the antipodal sampler.
#[derive(Debug, clap::Args)]
pub struct CandidateArgs {
    /// Candidates (.npy GraspNet GraspGroup or .json) in the target object's frame; `-` reads
    /// them from standard input (either format). Without it, `-n` candidates are sampled with
    /// `--seed`.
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
    /// Reads the candidates file, or samples on `scene.objects[target]` with `gripper`, placed
    /// in the scene (see [`gtpfa::sampler::AntipodalSampler::in_scene`]).
    pub fn load(
        &self,
        scene: &gtpfa::scene::Scene,
        target: usize,
        gripper: &gtpfa::gripper::Gripper,
    ) -> anyhow::Result<Vec<gtpfa::grasp::Grasp>> {
        crate::inputs::sample_count("-n", self.count)?;
        match &self.candidates {
            Some(path) => crate::inputs::candidates(path),
            None => {
                Ok(gtpfa::sampler::AntipodalSampler::in_scene(scene, target, gripper).sample(self.count, self.seed))
            }
        }
    }
}
