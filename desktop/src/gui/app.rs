//! The desktop tool's window: the inspector, and a side panel with the Rollouts, Episodes,
//! Attribution and Report sections over one records file.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use anyhow::Result;
use gtpfa::episode::{EpisodeRecord, GraspCondition, grasp_stats, parse_records};
use gtpfa::trajectory::Trajectory;
use gtpfa_inspector::{Inspector, Level, TextureFormat};

use super::episodes::EpisodesView;
use super::models::ModelsPanel;
use super::rollouts::RolloutPanel;
use crate::attribution::Settings;
use crate::inputs;
use crate::rollout::SimArgs;

/// What the window starts with, read and checked before it opens.
#[derive(Debug)]
pub struct Setup {
    /// Built-in task.
    pub task: String,
    /// Candidates from a file (name, grasps), or `None` to sample `samples`.
    pub candidates: Option<(String, Vec<gtpfa::grasp::Grasp>)>,
    /// Candidates to sample without a file.
    pub samples: usize,
    /// The records file.
    pub records: PathBuf,
    /// The models folder, if given.
    pub models: Option<PathBuf>,
    /// A loop folder for the Report section.
    pub loop_dir: Option<PathBuf>,
    /// Trials per grasp.
    pub k: u32,
    /// Top-k selection of the Rollouts panel.
    pub top: usize,
    /// Rows selection of the Rollouts panel (instead of the top k).
    pub rows: Option<String>,
    /// Base seed of the rollouts' trials.
    pub rollout_seed: u64,
    /// Start the run at once.
    pub run: bool,
    /// Rollout settings.
    pub sim: SimArgs,
    /// Training settings.
    pub training: Settings,
    /// Test and script hooks.
    pub hooks: Hooks,
    /// Where the window puts an error that should make `gtpfa gui` exit non-zero (a failed
    /// screenshot, a failed `--run`).
    pub failed: Option<Arc<Mutex<Option<String>>>>,
}

impl Setup {
    /// Reads the files named by `gtpfa gui`'s arguments (errors name the file).
    pub fn from_args(a: &super::Args) -> Result<Self> {
        let task = inputs::task(&a.task, None)?;
        let candidates = match &a.candidates {
            Some(p) => Some((p.display().to_string(), inputs::candidates(p)?)),
            None => None,
        };
        let records = a.records.clone().unwrap_or_else(|| PathBuf::from(format!("runs/{}.jsonl", task.spec.name)));
        Ok(Self {
            candidates,
            models: a.models.clone(),
            loop_dir: a.loop_dir.clone(),
            k: a.k,
            top: a.top,
            rows: a.rows.clone(),
            rollout_seed: a.rollout_seed,
            run: a.run,
            sim: a.sim.clone(),
            training: a.training.clone(),
            ..Self::new(&task.spec.name, a.samples, records)
        })
    }

    /// A setup on a built-in task with `samples` sampled candidates, records at `records`, and
    /// the rollout and training defaults of the CLI (for tests and embedding).
    pub fn new(task: &str, samples: usize, records: PathBuf) -> Self {
        use clap::{Args as _, FromArgMatches as _};
        let cmd = SimArgs::augment_args(Settings::augment_args(clap::Command::new("gui")));
        let m = cmd.get_matches_from(["gui"]);
        Self {
            task: task.into(),
            candidates: None,
            samples,
            records,
            models: None,
            loop_dir: None,
            k: 20,
            top: 5,
            rows: None,
            rollout_seed: 0,
            run: false,
            sim: SimArgs::from_arg_matches(&m).unwrap_or_else(|e| unreachable!("default rollout settings: {e}")),
            training: Settings::from_arg_matches(&m).unwrap_or_else(|e| unreachable!("default training settings: {e}")),
            hooks: Hooks::default(),
            failed: None,
        }
    }
}

/// Hooks for scripts and tests: a screenshot, a frame limit, closing when a run ends.
#[derive(Debug, Default, Clone)]
pub struct Hooks {
    /// Save a screenshot here when the frame limit is reached.
    pub screenshot: Option<PathBuf>,
    /// Close after this many frames.
    pub exit_after_frames: Option<u64>,
    /// Close when the run started with `--run` ends.
    pub exit_when_done: bool,
}

/// The records file shown and appended to, with its trajectories.
#[derive(Debug, Default)]
pub struct Records {
    /// The file.
    pub path: PathBuf,
    /// Its records, in file order (a run appends as they arrive).
    pub list: Vec<EpisodeRecord>,
    /// Trajectories of the sidecar by (grasp, trial).
    pub trajectories: BTreeMap<(usize, u32), Trajectory>,
    /// Bumped whenever `list` changes (views recompute their caches).
    pub generation: u64,
}

impl Records {
    /// Adds a record that a run wrote.
    pub fn push(&mut self, rec: EpisodeRecord) {
        self.list.push(rec);
        self.generation += 1;
    }
}

/// The desktop tool.
#[derive(Debug)]
pub struct App {
    /// The inspector (scene, candidates, prior, table, charts, 3D view).
    pub inspector: Inspector,
    /// The records shown.
    pub records: Records,
    /// The Rollouts section.
    pub rollouts: RolloutPanel,
    /// The Episodes section.
    pub episodes: EpisodesView,
    /// The Attribution section.
    pub models: ModelsPanel,
    /// The Report section: the loop folder and its report, read once.
    pub report: Option<super::models::LoopReport>,
    task: String,
    hooks: Hooks,
    failed: Option<Arc<Mutex<Option<String>>>>,
    frames: u64,
    screenshot_asked: bool,
    screenshot: Arc<Mutex<Option<Arc<egui::ColorImage>>>>,
    ctx: Option<egui::Context>,
    pending_run: bool,
    candidates_key: Option<u64>,
    candidates_seen: Option<u64>,
    stats_generation: u64,
}

impl App {
    /// The window's state from a setup; `target_format` is the wgpu target (`None`: no 3D view).
    pub fn new(setup: Setup, target_format: Option<TextureFormat>) -> Result<Self> {
        let mut inspector = Inspector::new(&setup.task, setup.samples, target_format)?;
        if let Some((name, grasps)) = setup.candidates {
            inspector.session.set_grasps(&name, grasps);
        }
        let mut app = Self {
            inspector,
            records: Records { path: setup.records.clone(), ..Records::default() },
            rollouts: RolloutPanel::new(setup.sim, setup.k, setup.top, setup.rows, setup.rollout_seed),
            episodes: EpisodesView::default(),
            models: ModelsPanel::new(setup.training, setup.models.clone()),
            report: setup.loop_dir.as_deref().map(super::models::LoopReport::read),
            task: setup.task,
            hooks: setup.hooks,
            failed: setup.failed,
            frames: 0,
            screenshot_asked: false,
            screenshot: Arc::default(),
            ctx: None,
            pending_run: false,
            candidates_key: None,
            candidates_seen: None,
            stats_generation: u64::MAX,
        };
        app.open_records(&setup.records);
        if let Some(dir) = &setup.models {
            app.models.load(dir, &mut app.inspector, &app.task);
        }
        app.pending_run = setup.run;
        Ok(app)
    }

    /// Reads a records file (and its trajectory sidecar) to show and append to. A file of another
    /// task, or made with other candidates, is refused with a message; a missing file is a new,
    /// empty one.
    pub fn open_records(&mut self, path: &Path) {
        match read_records(path, &self.task, self.inspector.session.grasps()) {
            Ok((list, note)) => {
                let trajectories = self.read_trajectories(path).unwrap_or_default();
                let n = list.len();
                self.records =
                    Records { path: path.to_path_buf(), list, trajectories, generation: self.records.generation + 1 };
                self.rollouts.out = path.display().to_string();
                let text = if n == 0 && !path.exists() {
                    format!("{}: new records file (rollouts append here)", path.display())
                } else {
                    format!("{}: {n} records, {} trajectories", path.display(), self.records.trajectories.len())
                };
                self.inspector.message(Level::Info, text);
                if let Some(note) = note {
                    self.inspector.message(Level::Error, note);
                }
            }
            Err(e) => self.inspector.message(Level::Error, format!("{e:#}")),
        }
    }

    /// Shows `path`'s records from scratch: when they cannot be shown (another task, other
    /// candidates), none are, so that no statistics of other rows stay in the table.
    fn reopen_records(&mut self, path: &Path) {
        self.inspector.rollouts.clear();
        self.inspector.table.marked.clear();
        self.records =
            Records { path: path.to_path_buf(), generation: self.records.generation + 1, ..Records::default() };
        self.rollouts.out = path.display().to_string();
        self.open_records(path);
    }

    /// Re-reads the records when the candidates changed (sampled again, a file opened or
    /// dropped): records name candidate rows, which now hold other grasps. Not during a run,
    /// which goes on with the candidates it started with.
    fn follow_candidates(&mut self) {
        let generation = self.inspector.session.generation();
        if self.rollouts.is_running() || self.candidates_seen == Some(generation) {
            return;
        }
        self.candidates_seen = Some(generation);
        let key = candidates_key(self.inspector.session.grasps());
        if self.candidates_key.is_some_and(|k| k != key) {
            let path = self.records.path.clone();
            self.reopen_records(&path);
        }
        self.candidates_key = Some(key);
    }

    /// The trajectories of `path`'s sidecar by (grasp, trial), none when it has no sidecar; a torn
    /// last line is a message, a broken sidecar a message and `None`.
    fn read_trajectories(&mut self, path: &Path) -> Option<BTreeMap<(usize, u32), Trajectory>> {
        match crate::rollout::trajectory::read_sidecar(path) {
            Ok(Some(file)) => {
                if let Some(t) = &file.truncated_tail {
                    self.inspector.message(
                        Level::Error,
                        format!(
                            "{}: line {}: {} (the torn line is ignored)",
                            crate::rollout::trajectory::sidecar_path(path).display(),
                            t.line,
                            t.message
                        ),
                    );
                }
                Some(file.trajectories.into_iter().map(|t| (t.key(), t)).collect())
            }
            Ok(None) => Some(BTreeMap::new()),
            Err(e) => {
                self.inspector.message(Level::Error, format!("{e:#} (replay is off for this file)"));
                None
            }
        }
    }

    /// Re-reads the trajectory sidecar of the shown records (after a run appended to it).
    pub fn reload_trajectories(&mut self) {
        let path = self.records.path.clone();
        if let Some(t) = self.read_trajectories(&path) {
            self.records.trajectories = t;
        }
    }

    /// Starts the Rollouts panel's run (as its Run button does).
    pub fn start_rollouts(&mut self) {
        // The choice reads the current scores.
        self.inspector.update();
        let out = PathBuf::from(self.rollouts.out.trim());
        if out != self.records.path {
            self.open_records(&out);
            if self.records.path != out {
                return;
            }
        }
        if let Err(e) = self.rollouts.start(&self.task, &self.inspector, &self.records, self.ctx.clone()) {
            self.inspector.message(Level::Error, format!("rollouts not started: {e:#}"));
        }
    }

    /// Opens a dropped file: records (`.jsonl`) and model files here, everything else in the
    /// inspector.
    pub fn open_file(&mut self, name: &str, path: Option<&Path>, bytes: &[u8]) {
        let lower = name.to_ascii_lowercase();
        if lower.ends_with(".jsonl") {
            match path {
                Some(p) => self.open_records(p),
                None => self.inspector.message(Level::Error, format!("{name}: records need a file on disk")),
            }
            return;
        }
        if let Some(dir) = path.and_then(|p| p.parent())
            && ["d.json", "e.json", "risk.json", "d.safetensors", "e.safetensors", "risk.safetensors"]
                .iter()
                .any(|m| lower == *m)
        {
            self.models.dir = dir.display().to_string();
            self.models.load(dir, &mut self.inspector, &self.task);
            return;
        }
        // New candidates are noticed by `follow_candidates` on the next frame.
        let _ = self.inspector.open_file(name, bytes);
        self.task = self.inspector.session.task().unwrap_or(&self.task).to_owned();
    }

    /// Draws the window.
    pub fn ui(&mut self, ui: &mut egui::Ui) {
        self.frames += 1;
        let dropped = ui.ctx().input(|i| i.raw.dropped_files.clone());
        for file in dropped {
            let path = file.path().to_path_buf();
            let name =
                path.file_name().map_or_else(|| path.display().to_string(), |n| n.to_string_lossy().into_owned());
            match file.bytes() {
                Ok(bytes) => self.open_file(&name, Some(&path), &bytes),
                Err(e) => self.inspector.message(Level::Error, format!("{}: cannot read: {e}", path.display())),
            }
        }
        if self.inspector.session.task() != Some(self.task.as_str())
            && let Some(t) = self.inspector.session.task()
        {
            // The task was switched in the inspector's top bar: a new records file.
            self.task = t.to_owned();
            let path = PathBuf::from(format!("runs/{}.jsonl", self.task));
            self.reopen_records(&path);
        }
        self.follow_candidates();
        let finished = self.rollouts.poll(&mut self.records, &mut self.inspector);
        if finished.is_some() {
            self.reload_trajectories();
        }
        self.models.poll(&mut self.inspector, &self.task);
        if self.stats_generation != self.records.generation {
            self.inspector.rollouts = grasp_stats(&self.records.list).into_iter().map(|s| (s.grasp_index, s)).collect();
            self.stats_generation = self.records.generation;
        }
        if self.ctx.is_none() {
            self.ctx = Some(ui.ctx().clone());
        }
        if std::mem::take(&mut self.pending_run) {
            // `--run`: started on the first frame, so that the run can wake the window.
            self.start_rollouts();
            if !self.rollouts.is_running() && self.hooks.exit_when_done {
                let why = self.inspector.messages.last().map_or_else(String::new, |m| m.text.clone());
                self.fail(format!("--run: {why}"));
                ui.ctx().send_viewport_cmd(egui::ViewportCommand::Close);
            }
        }
        // The run wakes the window on each record; this only keeps the elapsed time and the
        // spinner moving (each frame renders the 3D view, which is not free on a software
        // renderer beside the simulation).
        if self.rollouts.is_running() || self.models.is_training() {
            ui.ctx().request_repaint_after(std::time::Duration::from_secs(1));
        }

        egui::Panel::left("gtpfa_desktop").resizable(true).default_size(420.0).show(ui, |ui| {
            egui::ScrollArea::vertical().id_salt("gtpfa_desktop_scroll").show(ui, |ui| {
                ui.heading("gtpfa desktop");
                egui::CollapsingHeader::new("Rollouts").default_open(true).show(ui, |ui| {
                    if self.rollouts.ui(ui, &self.inspector) {
                        self.start_rollouts();
                    }
                });
                egui::CollapsingHeader::new("Episodes").default_open(true).show(ui, |ui| {
                    self.episodes.ui(ui, &self.records, &mut self.inspector, &self.models);
                });
                egui::CollapsingHeader::new("Attribution").default_open(true).show(ui, |ui| {
                    self.models.ui(ui, &self.records, &mut self.inspector, &self.task);
                });
                if let Some(report) = &mut self.report {
                    egui::CollapsingHeader::new("Report").default_open(false).show(ui, |ui| report.ui(ui));
                }
            });
        });
        self.inspector.ui(ui);
        for d in self.inspector.take_downloads() {
            let path = PathBuf::from(&d.name);
            match crate::output::write_file(&path, &d.bytes) {
                Ok(()) => self.inspector.message(Level::Info, format!("saved {}", path.display())),
                Err(e) => self.inspector.message(Level::Error, format!("{}: {e:#}", path.display())),
            }
        }
        self.run_hooks(ui.ctx(), finished);
    }

    fn fail(&self, why: String) {
        if let Some(f) = &self.failed
            && let Ok(mut f) = f.lock()
        {
            f.get_or_insert(why);
        }
    }

    fn run_hooks(&mut self, ctx: &egui::Context, finished: Option<Result<(), String>>) {
        if let Some(done) = finished
            && self.hooks.exit_when_done
        {
            if let Err(e) = done {
                self.fail(format!("the rollouts failed: {e}"));
            }
            ctx.send_viewport_cmd(egui::ViewportCommand::Close);
        }
        let Some(limit) = self.hooks.exit_after_frames else { return };
        if self.frames < limit {
            ctx.request_repaint();
            return;
        }
        let Some(path) = self.hooks.screenshot.clone() else {
            ctx.send_viewport_cmd(egui::ViewportCommand::Close);
            return;
        };
        if !self.screenshot_asked {
            let (slot, repaint) = (Arc::clone(&self.screenshot), ctx.clone());
            ctx.request_screenshot(move |image| {
                if let Ok(mut s) = slot.lock() {
                    *s = Some(image);
                }
                repaint.request_repaint();
            });
            self.screenshot_asked = true;
            ctx.request_repaint();
            return;
        }
        let image = self.screenshot.lock().ok().and_then(|mut s| s.take());
        match image {
            Some(image) => {
                if let Err(e) = save_png(&path, &image) {
                    self.fail(format!("{}: cannot save the screenshot: {e:#}", path.display()));
                } else {
                    eprintln!("saved {} ({}x{})", path.display(), image.size[0], image.size[1]);
                }
                ctx.send_viewport_cmd(egui::ViewportCommand::Close);
            }
            None if self.frames > limit + 120 => {
                self.fail("no screenshot arrived from the renderer".into());
                ctx.send_viewport_cmd(egui::ViewportCommand::Close);
            }
            None => ctx.request_repaint(),
        }
    }
}

impl eframe::App for App {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        App::ui(self, ui);
    }
}

/// A fingerprint of a candidate list (poses, widths, depths).
fn candidates_key(grasps: &[gtpfa::grasp::Grasp]) -> u64 {
    use std::hash::{Hash as _, Hasher as _};
    let mut h = std::collections::hash_map::DefaultHasher::new();
    grasps.len().hash(&mut h);
    for g in grasps {
        let c = GraspCondition::from_grasp(g);
        for v in c.object_from_grasp.p.iter().chain(&c.object_from_grasp.q).chain([&c.width, &c.depth]) {
            v.to_bits().hash(&mut h);
        }
    }
    h.finish()
}

/// Writes an egui image as an RGBA PNG.
pub fn save_png(path: &Path, image: &egui::ColorImage) -> Result<()> {
    let mut bytes = Vec::new();
    {
        let [w, h] = image.size;
        let mut enc = png::Encoder::new(&mut bytes, u32::try_from(w)?, u32::try_from(h)?);
        enc.set_color(png::ColorType::Rgba);
        enc.set_depth(png::BitDepth::Eight);
        let mut writer = enc.write_header()?;
        let data: Vec<u8> = image.pixels.iter().flat_map(|c| c.to_srgba_unmultiplied()).collect();
        writer.write_image_data(&data)?;
    }
    crate::output::write_file(path, &bytes)
}

/// Reads a records file for the window: checks that its records are of `task` and were made
/// with these candidates (the same grasp in the same row). A missing file is empty. Returns the
/// records and a warning about a torn last line.
pub fn read_records(
    path: &Path,
    task: &str,
    grasps: &[gtpfa::grasp::Grasp],
) -> Result<(Vec<EpisodeRecord>, Option<String>)> {
    let Some(bytes) = inputs::read_if_exists(path, inputs::Kind::Records)? else { return Ok((Vec::new(), None)) };
    let text = String::from_utf8_lossy(&bytes);
    let parsed = parse_records(&text).map_err(|e| anyhow::anyhow!("{}: bad records file: {e}", path.display()))?;
    for (line, r) in parsed.records.iter().enumerate() {
        if r.task != task {
            return inputs::bad(format!(
                "{}: record {} is for task `{}`, not `{task}`; open a records file of `{task}` or switch the task",
                path.display(),
                line + 1,
                r.task
            ));
        }
        if let (Some(g), Some(c)) = (&r.grasp, grasps.get(r.grasp_index))
            && !g.same_as(&GraspCondition::from_grasp(c))
        {
            return inputs::bad(format!(
                "{}: record {} (grasp {}) was made with a different candidate than row {} of the candidates shown; \
                 open the candidates the records were made with",
                path.display(),
                line + 1,
                r.grasp_index,
                r.grasp_index
            ));
        }
    }
    let mut notes: Vec<String> = parsed
        .truncated_tail
        .iter()
        .map(|t| format!("{}: line {}: {} (ignored)", path.display(), t.line, t.message))
        .collect();
    let distinct = gtpfa::episode::distinct_records(parsed.records)
        .map_err(|e| inputs::BadInput(format!("{}: {e}", path.display())))?;
    notes.extend(distinct.warning().map(|w| format!("{}: {w}", path.display())));
    Ok((distinct.records, (!notes.is_empty()).then(|| notes.join("; "))))
}
