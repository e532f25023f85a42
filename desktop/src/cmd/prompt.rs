//! `gtpfa prompt`: the task-prior prompt, its Set-of-Mark image and the mark table.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Result;
use gtpfa::camera::View;
use gtpfa::check::{CheckConfig, GraspReport, check_grasp};
use gtpfa::grasp::Grasp;
use gtpfa::prior::{MarkFile, MarkOptions, PromptOptions, build_prompt, choose_marks};
use gtpfa::som::{SomOptions, SomScene, render};
use rayon::prelude::*;

use super::SceneArgs;
use crate::inputs;
use crate::stdout::outln;

/// What the prompt is built from (shared by `gtpfa prompt` and `gtpfa vlm`).
#[derive(Debug, clap::Args)]
pub struct PromptInputs {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Task instruction; default: the built-in task's. Required with --alone.
    #[arg(long)]
    pub instruction: Option<String>,
    #[command(flatten)]
    pub cands: super::CandidateArgs,
    /// Largest number of numbered marks (well-spread passing candidates); 0 for none.
    #[arg(long, default_value_t = 12)]
    pub marks: usize,
    /// Choose marks among all candidates, not only those that pass the geometry checks, and
    /// draw the failing ones (grey).
    #[arg(long)]
    pub all_candidates: bool,
    /// Ask for a JSON reply that also carries a machine-readable `grounded` prior.
    #[arg(long)]
    pub grounded: bool,
    /// Image width, pixels.
    #[arg(long, default_value_t = 768)]
    pub width: u32,
    /// Image height, pixels.
    #[arg(long, default_value_t = 576)]
    pub height: u32,
    /// View azimuth: direction of the eye in the table plane from +x towards +y, degrees.
    #[arg(long, default_value_t = View::default().azimuth_deg, allow_negative_numbers = true)]
    pub azimuth: f32,
    /// View elevation above the table, degrees (90 = straight down).
    #[arg(long, default_value_t = View::default().elevation_deg, allow_negative_numbers = true)]
    pub elevation: f32,
    /// Perspective view with this vertical field of view, degrees (default: orthographic).
    #[arg(long)]
    pub fov: Option<f32>,
}

/// A prompt, its image and its mark table, ready to write or send.
#[derive(Debug)]
pub struct Prepared {
    /// The prompt (Markdown).
    pub prompt: String,
    /// The Set-of-Mark PNG.
    pub png: Vec<u8>,
    /// The mark table file.
    pub marks: MarkFile,
    /// Candidates, passing candidates.
    pub counts: (usize, usize),
    /// Image size.
    pub size: (u32, u32),
    /// Milliseconds spent rendering the image.
    pub render_ms: f64,
}

/// Builds the prompt, the image and the mark table.
pub fn prepare(a: &PromptInputs) -> Result<Prepared> {
    inputs::in_range("--width", a.width, 16..=4096, " pixels")?;
    inputs::in_range("--height", a.height, 16..=4096, " pixels")?;
    inputs::finite("--azimuth", a.azimuth)?;
    inputs::in_range("--elevation", a.elevation, -90.0..=90.0, " degrees")?;
    if let Some(fov) = a.fov {
        inputs::in_range("--fov", fov, 1.0..=170.0, " degrees")?;
    }
    let (scene, target, name) = a.scene.load()?;
    let instruction = match (&a.instruction, a.scene.alone) {
        (Some(s), _) => s.clone(),
        (None, false) => gtpfa::assets::task_spec(&a.scene.task)?.instruction,
        (None, true) => return inputs::bad("--alone has no task instruction: pass --instruction \"...\""),
    };
    if instruction.trim().is_empty() {
        return inputs::bad("the instruction is empty");
    }
    let gripper = inputs::gripper(&a.scene.gripper)?;
    let placed = &scene.objects[target];
    let grasps: Vec<Grasp> = a.cands.load(&scene, target, &gripper)?;
    let config = CheckConfig::default();
    let reports: Vec<GraspReport> = grasps
        .par_iter()
        .enumerate()
        .map(|(i, g)| GraspReport { index: i, ..check_grasp(&scene, target, &gripper, g, &config) })
        .collect();
    let passing = reports.iter().filter(|r| r.pass).count();
    let mark_options =
        MarkOptions { count: a.marks, only_passing: !a.all_candidates, seed: a.cands.seed, ..Default::default() };
    let table = choose_marks(&placed.model, &grasps, Some(&reports), &mark_options)?;

    let options = SomOptions {
        width: a.width,
        height: a.height,
        view: View { azimuth_deg: a.azimuth, elevation_deg: a.elevation, fov_y_deg: a.fov, ..View::default() },
        draw_failing: a.all_candidates,
        ..SomOptions::default()
    };
    let som_scene = SomScene::new(&placed.model, placed.world_from_object, &gripper, &grasps, &table)
        .with_table(scene.table)
        .with_reports(&reports);
    let t0 = Instant::now();
    let image = render(&som_scene, &options)?;
    let render_ms = t0.elapsed().as_secs_f64() * 1e3;

    let prompt_options = PromptOptions {
        grounded_json: a.grounded,
        world_from_object: placed.world_from_object,
        failing_drawn: a.all_candidates,
        ..PromptOptions::default()
    };
    let prompt = build_prompt(&instruction, &placed.model, &table, &prompt_options);
    let task_name = (!a.scene.alone).then_some(name.as_str());
    let marks = MarkFile::new(&placed.model.name, task_name, &table, Some(image.camera));
    Ok(Prepared {
        prompt,
        png: image.png,
        marks,
        counts: (grasps.len(), passing),
        size: (image.camera.width, image.camera.height),
        render_ms,
    })
}

/// Arguments of `gtpfa prompt`.
#[derive(Debug, clap::Args)]
#[command(after_help = "\
Writes three files: the prompt (Markdown), the Set-of-Mark image (PNG: the object in part colours,
functional parts striped, candidates as yellow U's, marked candidates bold red with their number),
and the mark table (JSON, format `gtpfa.marks`: mark id -> candidate row, grasp centre, and the
region the mark stands for, a ball around the grasp centre). Give the prompt and the image to a
VLM (or use `gtpfa vlm`), then ground its reply's mark ids with the mark table.

Examples:
  gtpfa prompt --task pull-cube-tool --out prompt.md --image marks.png        # also marks.json
  gtpfa prompt --task poke-cube --candidates c.npy --marks 8 --grounded --out poke.md --image poke.png")]
pub struct Args {
    #[command(flatten)]
    pub inputs: PromptInputs,
    /// Where to write the prompt (Markdown).
    #[arg(long, short = 'o', default_value = "prompt.md")]
    pub out: PathBuf,
    /// Where to write the Set-of-Mark image (PNG).
    #[arg(long, default_value = "marks.png")]
    pub image: PathBuf,
    /// Where to write the mark table; default: the image path with extension .json.
    #[arg(long)]
    pub marks_json: Option<PathBuf>,
}

/// `path` with its extension replaced, for default sibling files.
pub fn sibling(path: &Path, extension: &str) -> PathBuf {
    path.with_extension(extension)
}

/// Runs `gtpfa prompt`.
pub fn run(a: &Args) -> Result<()> {
    if !a.image.to_string_lossy().to_ascii_lowercase().ends_with(".png") {
        return inputs::bad(format!("{}: the image is written as PNG; give it a .png name", a.image.display()));
    }
    let p = prepare(&a.inputs)?;
    let marks_path = a.marks_json.clone().unwrap_or_else(|| sibling(&a.image, "json"));
    if marks_path == a.image || marks_path == a.out || a.out == a.image {
        return inputs::bad("--out, --image and --marks-json must be three different files");
    }
    crate::output::write_file(&a.out, p.prompt.as_bytes())?;
    crate::output::write_file(&a.image, &p.png)?;
    crate::output::write_file(&marks_path, p.marks.to_json().as_bytes())?;
    outln!("{} candidates, {} pass the geometry checks, {} marked", p.counts.0, p.counts.1, p.marks.marks.len())?;
    outln!("prompt: {} ({} characters)", a.out.display(), p.prompt.chars().count())?;
    outln!(
        "image:  {} ({}×{}, {} KiB, rendered in {:.0} ms)",
        a.image.display(),
        p.size.0,
        p.size.1,
        p.png.len().div_ceil(1024),
        p.render_ms
    )?;
    outln!("marks:  {}", marks_path.display())?;
    Ok(())
}
