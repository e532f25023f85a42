//! `gtpfa sample`: antipodal candidates on an object.

use std::path::PathBuf;

use anyhow::Result;
use gtpfa::nms::NmsConfig;
use gtpfa::sampler::{AntipodalConfig, AntipodalSampler};

use super::SceneArgs;
use crate::inputs;

/// Arguments of `gtpfa sample`.
#[derive(Debug, clap::Args)]
#[command(after_help = "Example:\n  gtpfa sample --task pull-cube-tool -n 1000 -o cands.npy")]
pub struct Args {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Number of candidates.
    #[arg(short = 'n', long, default_value_t = 1000)]
    pub count: usize,
    /// Random seed; the same seed gives the same candidates.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Friction coefficient of the sampling cone.
    #[arg(long, default_value_t = 0.5)]
    pub friction: f32,
    /// Approach directions per contact pair.
    #[arg(long, default_value_t = 8)]
    pub rotations: usize,
    /// Apply GraspNet-style NMS (0.03 m, 30°) to the samples.
    #[arg(long)]
    pub nms: bool,
    /// Output file: .npy (GraspNet GraspGroup, object frame) or .json.
    #[arg(short = 'o', long)]
    pub out: PathBuf,
}

/// Runs `gtpfa sample`.
pub fn run(a: &Args) -> Result<()> {
    inputs::sample_count("-n", a.count)?;
    inputs::in_range("--friction", a.friction, 0.0..=10.0, "")?;
    inputs::in_range("--rotations", a.rotations, 1..=1000, "")?;
    let (scene, target, name) = a.scene.load()?;
    let gripper = inputs::gripper(&a.scene.gripper)?;
    let model = &scene.objects[target].model;
    let cfg = AntipodalConfig { friction: a.friction, rotations: a.rotations.max(1), ..AntipodalConfig::default() };
    let mut grasps = AntipodalSampler::new(model, &gripper).with_config(cfg).sample(a.count, a.seed);
    if a.nms {
        let keep = NmsConfig::default().apply(&grasps);
        grasps = keep.into_iter().map(|i| grasps[i]).collect();
    }
    inputs::write_candidates(&a.out, &grasps)?;
    eprintln!(
        "sampled {} candidates on `{}` ({name}, gripper {}) with seed {} → {}",
        grasps.len(),
        model.name,
        gripper.name,
        a.seed,
        a.out.display()
    );
    Ok(())
}
