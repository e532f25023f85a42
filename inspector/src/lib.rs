//! `gtpfa-inspector`: the grasp-filtering inspector's egui views, shared by the web page and
//! the desktop tool. No platform code: the host (eframe on the web or natively, or an
//! egui_kittest harness) gives the wgpu target format, passes dropped files to
//! [`Inspector::open_file`] and saves what [`Inspector::take_downloads`] returns.
//!
//! The views:
//! - a 3D view ([`view3d`], drawn with wgpu through an egui paint callback, [`render3d`]): the
//!   object shaded by part, functional parts starred, the table, every candidate as a gripper
//!   (yellow raw; green kept, orange buffer, red dropped; g* cyan; the picked one white);
//! - the candidate table ([`table`]): sortable, filterable by verdict and reason;
//! - the prior panel and charts ([`panels`]): five fields, how each field was grounded (words →
//!   region, the text of `gtpfa filter --explain`) and the prior's warnings, grounded rules with
//!   toggles, λ/β sliders, per-reason bar chart, S histogram; "show regions" tints the object in
//!   the 3D view by the grounded regions (forbidden red, buffer amber, preferred green).
//!
//! A dropped point cloud ([`FileKind::Points`]) switches to point-cloud mode: the points in the
//! 3D view, the candidates judged by graspnetAPI's evaluation rule on them (pass,
//! `collision_points`, `empty`) in the counts, the table and the gripper colours, no sampling.
//!
//! The data and the pipeline are in [`session`].
#![warn(missing_docs)]

pub mod panels;
pub mod render3d;
pub mod session;
pub mod table;
pub mod view3d;

pub use egui_wgpu::wgpu::TextureFormat;
pub use session::{ResultSummary, Session, SessionError};

/// A file the inspector wants saved (the host offers it as a download or writes it).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Download {
    /// Suggested file name.
    pub name: String,
    /// MIME type.
    pub mime: &'static str,
    /// Contents.
    pub bytes: Vec<u8>,
}

/// How serious a message is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Level {
    /// Something worked.
    Info,
    /// Something was refused; the inspector kept what it had.
    Error,
}

/// A message shown at the top of the inspector.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Message {
    /// Info or error.
    pub level: Level,
    /// The text, naming the file and the problem.
    pub text: String,
}

/// What a file is, judged by its name, for JSON/TOML by its top-level keys, for `.npy` by the
/// array's shape and for `.ply` by whether it has faces.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FileKind {
    /// Candidates (a GraspNet `.npy` of shape N×17, or JSON with `grasps` or a bare array).
    Candidates,
    /// An object (a mesh `.obj`, `.stl`, `.ply` with faces, `.gltf`, `.glb`, a `.urdf`, or
    /// TOML/JSON with `pieces`).
    Object,
    /// A prior file or a bare VLM reply.
    Prior,
    /// A scene point cloud (`.pcd`, a `.ply` without faces, an `.npy` of shape N×3..9, H×W×3..9
    /// or (3,)): switches to point-cloud mode.
    Points,
}

/// The shape in an `.npy` header, `None` when the header cannot be read (then the file is taken
/// as candidates, whose reader says what is wrong).
fn npy_shape(bytes: &[u8]) -> Option<Vec<u64>> {
    let major = *bytes.get(6)?;
    let start = if major == 1 { 10 } else { 12 };
    let header = bytes.get(start..bytes.len().min(start + 4096))?;
    let text = String::from_utf8_lossy(header);
    let after = &text[text.find("'shape'")? + 7..];
    let inside = &after[after.find('(')? + 1..];
    let inside = &inside[..inside.find(')')?];
    inside.split(',').map(str::trim).filter(|t| !t.is_empty()).map(|t| t.trim_end_matches('L').parse().ok()).collect()
}

/// Whether an `.npy` array of this shape holds points rather than GraspNet grasps (N×17).
fn npy_is_points(shape: &[u64]) -> bool {
    match shape {
        [3] => true,
        [_, c] | [_, _, c] => (3..=9).contains(c),
        _ => false,
    }
}

/// Whether a `.ply` file declares no faces (or zero of them): a point cloud, not a mesh.
fn ply_has_no_faces(bytes: &[u8]) -> bool {
    let head = &bytes[..bytes.len().min(8192)];
    let text = String::from_utf8_lossy(head);
    let header = text.split("end_header").next().unwrap_or("");
    !header.lines().any(|l| {
        let mut w = l.split_whitespace();
        w.next() == Some("element") && w.next() == Some("face") && w.next().is_none_or(|n| n != "0")
    })
}

impl FileKind {
    /// Guesses the kind of a file; `None` when the name says nothing we read.
    pub fn guess(name: &str, bytes: &[u8]) -> Option<Self> {
        let lower = name.to_ascii_lowercase();
        let text = std::str::from_utf8(bytes).unwrap_or("");
        let has_key =
            |k: &str| text.contains(&format!("\"{k}\"")) || text.lines().any(|l| l.trim_start().starts_with(k));
        if lower.ends_with(".npy") {
            match npy_shape(bytes) {
                Some(shape) if npy_is_points(&shape) => Some(Self::Points),
                _ => Some(Self::Candidates),
            }
        } else if lower.ends_with(".pcd") || (lower.ends_with(".ply") && ply_has_no_faces(bytes)) {
            Some(Self::Points)
        } else if gtpfa::mesh::MeshFormat::from_name(&lower).is_some() || lower.ends_with(".urdf") {
            Some(Self::Object)
        } else if [".txt", ".md", ".yaml", ".yml"].iter().any(|e| lower.ends_with(e)) {
            Some(Self::Prior)
        } else if lower.ends_with(".json") || lower.ends_with(".toml") {
            if has_key("pieces") {
                Some(Self::Object)
            } else if has_key("reply") || has_key("preferred_grasp_region") {
                Some(Self::Prior)
            } else {
                Some(Self::Candidates)
            }
        } else {
            None
        }
    }
}

/// Timings of the last update, for the performance readout and the browser benchmark.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Timing {
    /// Milliseconds the last pipeline update took (checks / prior / scoring as needed).
    pub update_ms: f64,
    /// Milliseconds the last whole `ui` call took (update + views + geometry).
    pub frame_ms: f64,
}

/// The inspector: a [`Session`] and the state of every view.
#[derive(Debug)]
pub struct Inspector {
    /// Data and results.
    pub session: Session,
    /// The candidate picked in the table or the 3D view.
    pub picked: Option<usize>,
    /// The 3D view.
    pub view: view3d::View3d,
    /// The candidate table.
    pub table: table::TableState,
    /// Messages shown at the top (newest last).
    pub messages: Vec<Message>,
    /// Timings of the last frame.
    pub timing: Timing,
    /// Candidates to sample with the "Sample" button.
    pub sample_count: usize,
    /// Seed for sampling.
    pub seed: u64,
    /// Leave buffer candidates out of the exported kept set.
    pub export_without_buffer: bool,
    /// Rollout statistics per candidate row (q_end, q_once, frac_unstable), shown as table
    /// columns when not empty; the desktop tool fills them while its rollouts run.
    pub rollouts: std::collections::BTreeMap<usize, gtpfa::episode::GraspStats>,
    target_format: Option<TextureFormat>,
    downloads: Vec<Download>,
    scroll_table: bool,
}

impl Inspector {
    /// An inspector on a built-in task with `n` sampled candidates. `target_format` is the
    /// host's wgpu target format (`None`: no 3D view).
    pub fn new(task: &str, n: usize, target_format: Option<TextureFormat>) -> Result<Self, SessionError> {
        let mut session = Session::builtin(task)?;
        session.sample(n, 0);
        Ok(Self {
            session,
            picked: None,
            view: view3d::View3d::default(),
            table: table::TableState::default(),
            messages: Vec::new(),
            timing: Timing::default(),
            sample_count: n,
            seed: 0,
            export_without_buffer: false,
            rollouts: std::collections::BTreeMap::new(),
            target_format,
            downloads: Vec::new(),
            scroll_table: false,
        })
    }

    /// Shows a message.
    pub fn message(&mut self, level: Level, text: impl Into<String>) {
        self.messages.push(Message { level, text: text.into() });
        let excess = self.messages.len().saturating_sub(4);
        self.messages.drain(..excess);
    }

    /// Opens a dropped or picked file by its kind; on error shows a message and keeps
    /// everything as it was.
    pub fn open_file(&mut self, name: &str, bytes: &[u8]) -> Result<FileKind, SessionError> {
        let result = match FileKind::guess(name, bytes) {
            Some(FileKind::Candidates) => self.session.load_candidates(name, bytes).map(|n| {
                (FileKind::Candidates, format!("{name}: {n} candidates"))
            }),
            Some(FileKind::Object) => {
                self.session.load_object(name, bytes).map(|()| (FileKind::Object, format!("{name}: object loaded")))
            }
            Some(FileKind::Points) => self.session.load_points(name, bytes).map(|n| {
                let candidates = self.session.grasps().len();
                (
                    FileKind::Points,
                    format!(
                        "{name}: {n} points: point-cloud mode ({candidates} candidates; open GraspNet .npy or .json \
                         candidates in the points' frame, or an object or task to leave)"
                    ),
                )
            }),
            Some(FileKind::Prior) => match std::str::from_utf8(bytes) {
                Ok(text) => self.session.load_prior(name, text).map(|()| (FileKind::Prior, format!("{name}: prior loaded"))),
                Err(e) => Err(SessionError::BadFile { name: name.into(), message: format!("not UTF-8 text: {e}") }),
            },
            None => Err(SessionError::BadFile {
                name: name.into(),
                message: "unknown file type (candidates .npy/.json, objects .toml/.json/.obj/.stl/.ply/.gltf/.glb/.urdf, priors .toml/.json/.txt/.md/.yaml, point clouds .pcd/.ply/.npy)".into(),
            }),
        };
        match result {
            Ok((kind, text)) => {
                if kind != FileKind::Prior {
                    self.picked = None;
                }
                self.message(Level::Info, text);
                if kind == FileKind::Object {
                    // What the loader repaired or suspects (a flipped mesh, an open one, a size
                    // that looks like millimetres), as the CLI prints it.
                    let notes: Vec<String> = self.session.object().warnings.clone();
                    for note in notes {
                        self.message(Level::Error, format!("{name}: warning: {note}"));
                    }
                }
                if kind == FileKind::Points {
                    let notes: Vec<String> = self.session.cloud().map(|c| c.notes().to_vec()).unwrap_or_default();
                    for note in notes {
                        self.message(Level::Info, format!("{name}: {note}"));
                    }
                }
                Ok(kind)
            }
            Err(e) => {
                self.message(Level::Error, e.to_string());
                Err(e)
            }
        }
    }

    /// Switches to a built-in task and samples candidates on it.
    pub fn load_task(&mut self, task: &str) -> Result<(), SessionError> {
        match self.session.load_task(task) {
            Ok(()) => {
                self.session.sample(self.sample_count, self.seed);
                self.picked = None;
                Ok(())
            }
            Err(e) => {
                self.message(Level::Error, e.to_string());
                Err(e)
            }
        }
    }

    /// Files the user asked to export since the last call.
    pub fn take_downloads(&mut self) -> Vec<Download> {
        std::mem::take(&mut self.downloads)
    }

    /// Queues the kept candidates (`.npy`) for download.
    pub fn export_kept(&mut self) {
        self.session.update();
        self.downloads.push(Download {
            name: "kept.npy".into(),
            mime: "application/octet-stream",
            bytes: self.session.kept_npy(self.export_without_buffer),
        });
    }

    /// Queues the JSON report for download.
    pub fn export_report(&mut self) {
        self.session.update();
        self.downloads.push(Download {
            name: "report.json".into(),
            mime: "application/json",
            bytes: self.session.report_json().into_bytes(),
        });
    }

    /// Runs the stale pipeline stages, timing them.
    pub fn update(&mut self) {
        let start = web_time::Instant::now();
        if self.session.update().any() {
            self.timing.update_ms = start.elapsed().as_secs_f64() * 1e3;
        }
        if self.picked.is_some_and(|p| p >= self.session.grasps().len()) {
            self.picked = None;
        }
    }

    fn top_bar_ui(&mut self, ui: &mut egui::Ui) {
        ui.horizontal_wrapped(|ui| {
            ui.strong("gtpfa inspector");
            let current = self.session.task().unwrap_or("custom").to_owned();
            let mut chosen = current.clone();
            egui::ComboBox::from_label("task").selected_text(&chosen).show_ui(ui, |ui| {
                for t in gtpfa::assets::task_names() {
                    ui.selectable_value(&mut chosen, t.to_owned(), t);
                }
            });
            if chosen != current {
                let _ = self.load_task(&chosen);
            }
            let gripper = self.session.gripper().name.clone();
            let mut g = gripper.clone();
            egui::ComboBox::from_label("gripper").selected_text(&g).show_ui(ui, |ui| {
                for p in gtpfa::gripper::PRESETS {
                    ui.selectable_value(&mut g, p.to_owned(), p);
                }
            });
            if g != gripper
                && let Err(e) = self.session.set_gripper_preset(&g)
            {
                self.message(Level::Error, e.to_string());
            }
            ui.add(egui::DragValue::new(&mut self.sample_count).range(1..=50_000).prefix("n = "));
            ui.add(egui::DragValue::new(&mut self.seed).prefix("seed "));
            let sample = ui.add_enabled(!self.session.is_cloud(), egui::Button::new("Sample")).on_disabled_hover_text(
                "Sampling needs an object: not available in point-cloud mode (open an object or a task to leave it)",
            );
            if sample.clicked() && self.session.sample(self.sample_count, self.seed) {
                self.picked = None;
            }
            ui.separator();
            if ui.button("Export kept .npy").clicked() {
                self.export_kept();
            }
            if ui.button("Export report .json").clicked() {
                self.export_report();
            }
            ui.checkbox(&mut self.export_without_buffer, "without buffer");
        });
        let hint = if self.session.is_cloud() {
            "point-cloud mode: drop GraspNet .npy/.json candidates in the points' frame here, or an object or task to leave it"
        } else {
            "drop .npy/.json candidates, .toml/.json/.obj/.stl/.ply/.gltf/.glb/.urdf objects or prior files here"
        };
        ui.label(
            egui::RichText::new(format!(
                "{} · candidates: {} · {hint}",
                self.session.scene_name(),
                self.session.candidates_name()
            ))
            .weak(),
        );
        for m in &self.messages {
            let color = match m.level {
                Level::Info => ui.visuals().text_color(),
                Level::Error => ui.visuals().error_fg_color,
            };
            ui.colored_label(color, &m.text);
        }
    }

    fn view_options_ui(&mut self, ui: &mut egui::Ui) {
        ui.horizontal_wrapped(|ui| {
            use view3d::ColorMode;
            ui.selectable_value(&mut self.view.color_mode, ColorMode::Raw, "raw");
            ui.selectable_value(&mut self.view.color_mode, ColorMode::Filtered, "filtered");
            let show = egui::DragValue::new(&mut self.view.max_shown).range(0..=100_000).prefix("show ");
            ui.add(show).on_hover_text("how many candidates to draw: the top N by S (raw or point cloud: first N)");
            if self.session.is_cloud() {
                ui.colored_label(view3d::colors::KEEP, "pass");
                ui.colored_label(view3d::colors::DROP, "collision_points");
                ui.colored_label(view3d::colors::BUFFER, "empty");
                ui.label(egui::RichText::new(self.view.points_drawn_text()).weak());
            } else {
                let v = &mut self.view.visibility;
                ui.checkbox(&mut v.keep, "kept");
                ui.checkbox(&mut v.buffer, "buffer");
                ui.checkbox(&mut v.drop, "dropped");
                ui.checkbox(&mut v.geometry_fail, "geometry fails");
                ui.separator();
                ui.checkbox(&mut self.view.show_regions, "show regions")
                    .on_hover_text("tint the object's surface by the prior's grounded regions");
                if self.view.show_regions {
                    use view3d::RegionField::{Buffer, Forbidden, Preferred};
                    let legend =
                        [(Forbidden, "forbidden region"), (Buffer, "buffer region"), (Preferred, "preferred region")];
                    for (f, name) in legend {
                        ui.colored_label(view3d::field_color(f), name);
                    }
                }
            }
            ui.label(
                egui::RichText::new(format!(
                    "drag: orbit · right/shift-drag: pan · scroll: zoom · click: pick · update {:.1} ms, frame {:.1} ms",
                    self.timing.update_ms, self.timing.frame_ms
                ))
                .weak(),
            );
        });
    }

    /// Draws the whole inspector into `ui`.
    pub fn ui(&mut self, ui: &mut egui::Ui) {
        let start = web_time::Instant::now();
        self.update();
        egui::Panel::top("gtpfa_top").show(ui, |ui| self.top_bar_ui(ui));
        egui::Panel::left("gtpfa_prior").resizable(true).default_size(280.0).show(ui, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| {
                if self.session.is_cloud() {
                    panels::cloud_info_ui(ui, &self.session);
                } else {
                    panels::prior_ui(ui, &mut self.session);
                }
            });
        });
        // Slider and toggle changes re-score now, so every view below shows the same results.
        self.update();
        egui::Panel::right("gtpfa_charts").resizable(true).default_size(260.0).show(ui, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| {
                panels::counts_ui(ui, &self.session);
                ui.separator();
                if !self.session.is_cloud() {
                    panels::charts_ui(ui, &self.session);
                }
            });
        });
        egui::Panel::bottom("gtpfa_table").resizable(true).default_size(220.0).show(ui, |ui| {
            let before = self.picked;
            let scroll = std::mem::take(&mut self.scroll_table);
            self.table.ui(ui, &self.session, &self.rollouts, &mut self.picked, scroll);
            if self.picked != before {
                self.scroll_table = false;
            }
        });
        egui::CentralPanel::default().show(ui, |ui| {
            self.view_options_ui(ui);
            if let Some(i) = self.view.ui(ui, &self.session, self.picked, self.target_format) {
                self.picked = Some(i);
                self.table.marked = std::iter::once(i).collect();
                self.scroll_table = true;
            }
        });
        self.timing.frame_ms = start.elapsed().as_secs_f64() * 1e3;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 4 cm cube standing on z = 0 as OBJ text, every face wound inwards.
    fn inside_out_cube() -> String {
        let mut text = String::new();
        for (x, y, z) in [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)] {
            let c = |k: i32| if k == 0 { -0.02 } else { 0.02 };
            text.push_str(&format!("v {} {} {}\n", c(x), c(y), if z == 1 { 0.04 } else { 0.0 }));
        }
        let faces = [[1, 3, 2], [1, 4, 3], [5, 6, 7], [5, 7, 8], [1, 2, 6], [1, 6, 5]];
        let more = [[2, 3, 7], [2, 7, 6], [3, 4, 8], [3, 8, 7], [4, 1, 5], [4, 5, 8]];
        for [a, b, c] in faces.into_iter().chain(more) {
            text.push_str(&format!("f {a} {c} {b}\n"));
        }
        text
    }

    #[test]
    fn an_objects_load_warnings_are_shown() {
        let mut inspector = Inspector::new("pick-cube", 10, None).unwrap();
        let kind = inspector.open_file("flipped.obj", inside_out_cube().as_bytes()).unwrap();
        assert_eq!(kind, FileKind::Object);
        let warnings = inspector.session.object().warnings.clone();
        assert!(!warnings.is_empty(), "an inside-out mesh loads without a warning");
        for w in &warnings {
            let shown = inspector.messages.iter().any(|m| m.level == Level::Error && m.text.contains(w.as_str()));
            assert!(shown, "warning `{w}` is not among the messages {:?}", inspector.messages);
        }
    }
}
