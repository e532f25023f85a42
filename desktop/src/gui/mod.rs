//! `gtpfa gui`: the desktop tool. The browser inspector's views (`gtpfa-inspector`: scene,
//! candidates, prior panel, table, charts, exports) in a native eframe window, plus what needs a
//! machine: rollouts on the driver of `gtpfa rollout` ([`rollouts`]), the episodes they recorded
//! with their weak labels and diagnoses ([`episodes`]), trajectory replay in the 3D view, and
//! attribution models trained or loaded on the records so far, whose risk head re-scores the
//! candidates ([`models`]).
//!
//! The window calls the same library code as the CLI: [`crate::rollout::run_batch_with`] for
//! rollouts (the same records file, resume and crash handling), [`crate::attribution::analyse`]
//! for training, the core's weak labels and diagnosis for the episodes.

pub mod app;
pub mod episodes;
pub mod models;
pub mod replay;
pub mod rollouts;

use std::path::PathBuf;

use anyhow::{Context as _, Result};

pub use self::app::App;
use crate::attribution::Settings;
use crate::rollout::SimArgs;

/// Arguments of `gtpfa gui`.
#[derive(Debug, clap::Args)]
#[command(after_help = "\
Examples:
  gtpfa gui --task pick-cube
  gtpfa gui --task pull-cube-tool --candidates kept.npy --records runs/ptool.jsonl --models runs/models
  gtpfa gui --task pick-cube --screenshot shot.png --exit-after-frames 10

Files can also be dropped on the window: candidates (.npy/.json), objects, priors, point clouds
(as in the browser inspector), records files (.jsonl) and models folders' .json files.
The rollout settings below are the initial values of the Rollouts panel (the same flags and
defaults as `gtpfa rollout`); the training settings those of the Attribution panel (as
`gtpfa attribute`).")]
pub struct Args {
    /// Built-in task (see `gtpfa tasks`).
    #[arg(long, short = 't', default_value = "pick-cube")]
    pub task: String,
    /// Grasp candidates (.npy GraspNet GraspGroup or .json) in the target object's frame; without
    /// it the window samples `-n` candidates.
    #[arg(long, short = 'c')]
    pub candidates: Option<PathBuf>,
    /// Candidates to sample when no --candidates are given.
    #[arg(short = 'n', long, default_value_t = 300)]
    pub samples: usize,
    /// Records file (JSON Lines, as `gtpfa rollout --out` writes): shown, and where the Rollouts
    /// panel appends (default: runs/<task>.jsonl).
    #[arg(long, short = 'r')]
    pub records: Option<PathBuf>,
    /// Models folder (as `gtpfa attribute --out` writes it): D, E and the risk head are loaded,
    /// the risk head re-scores the candidates. Training in the window writes here too.
    #[arg(long, short = 'm')]
    pub models: Option<PathBuf>,
    /// A `gtpfa loop` folder whose report.md (and its plots) the Report panel shows.
    #[arg(long = "loop")]
    pub loop_dir: Option<PathBuf>,
    /// Trials per grasp (K) in the Rollouts panel.
    #[arg(short = 'k', long = "trials", default_value_t = 20)]
    pub k: u32,
    /// Start the Rollouts panel's run as soon as the window opens (top-k or --rows).
    #[arg(long)]
    pub run: bool,
    /// Top-k grasps by S that the Rollouts panel selects.
    #[arg(long, default_value_t = 5)]
    pub top: usize,
    /// Candidate rows the Rollouts panel selects instead of the top k, e.g. `0-9,15`.
    #[arg(long)]
    pub rows: Option<String>,
    /// Base seed of the Rollouts panel's trials (as `gtpfa rollout --seed`).
    #[arg(long, default_value_t = 0)]
    pub rollout_seed: u64,
    /// Close the window when the run started by --run ends (for scripts and timings).
    #[arg(long, requires = "run")]
    pub exit_when_done: bool,
    /// Save a screenshot of the window as PNG (after --exit-after-frames frames, default 5),
    /// then close.
    #[arg(long)]
    pub screenshot: Option<PathBuf>,
    /// Close the window after this many frames (with --screenshot: take it then).
    #[arg(long)]
    pub exit_after_frames: Option<u64>,
    /// Window size in points, WIDTHxHEIGHT.
    #[arg(long, default_value = "1600x1000", value_parser = parse_size)]
    pub size: [f32; 2],
    #[command(flatten)]
    pub sim: SimArgs,
    #[command(flatten)]
    pub training: Settings,
}

fn parse_size(s: &str) -> Result<[f32; 2], String> {
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(|| format!("`{s}`: expected WIDTHxHEIGHT, e.g. 1600x1000"))?;
    let p = |v: &str| v.trim().parse::<f32>().ok().filter(|v| v.is_finite() && (200.0..=10_000.0).contains(v));
    match (p(w), p(h)) {
        (Some(w), Some(h)) => Ok([w, h]),
        _ => Err(format!("`{s}`: width and height must be numbers between 200 and 10000")),
    }
}

/// Runs `gtpfa gui`: checks the inputs, opens the window and returns when it is closed.
pub fn run(a: &Args) -> Result<()> {
    a.training.validate()?;
    let mut setup = app::Setup::from_args(a)?;
    let options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default().with_title("gtpfa").with_inner_size(a.size).with_drag_and_drop(true),
        ..Default::default()
    };
    let hooks = app::Hooks {
        screenshot: a.screenshot.clone(),
        exit_after_frames: a.exit_after_frames.or(a.screenshot.as_ref().map(|_| 5)),
        exit_when_done: a.exit_when_done,
    };
    let failed: std::sync::Arc<std::sync::Mutex<Option<String>>> = std::sync::Arc::default();
    let failed_in_app = std::sync::Arc::clone(&failed);
    eframe::run_native(
        "gtpfa",
        options,
        Box::new(move |cc| {
            let format = cc.wgpu_render_state.as_ref().map(|rs| rs.target_format);
            setup.hooks = hooks;
            setup.failed = Some(failed_in_app);
            let app = App::new(setup, format).map_err(|e| e.to_string())?;
            Ok(Box::new(app))
        }),
    )
    .map_err(|e| anyhow::anyhow!("{e}"))
    .context(
        "cannot open the window (no display? Under SSH or in CI run it as `xvfb-run -a gtpfa gui ...`; wgpu needs a \
         Vulkan or GL driver, e.g. Mesa's lavapipe)",
    )?;
    if let Some(why) = failed.lock().ok().and_then(|mut f| f.take()) {
        anyhow::bail!("{why}");
    }
    Ok(())
}

#[cfg(test)]
mod tests;
