//! The Attribution section: D, E and the risk head, loaded from a models folder (as `gtpfa
//! attribute --out` writes it) or trained on the records so far with [`analyse`] on a
//! background thread; the risk head re-scores the inspector's candidates. Also the Report
//! section: a `gtpfa loop` folder's `report.md` and its plots.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::mpsc::{self, Receiver, TryRecvError};

use anyhow::{Context as _, Result};
use gtpfa::attribution::nn::{Discriminator, Embedder, RiskHead};
use gtpfa::episode::EpisodeRecord;
use gtpfa_inspector::{Inspector, Level};

use super::app::Records;
use crate::attribution::{Settings, analyse};
use crate::inputs::{self, Kind};

/// Trained models of one folder.
#[derive(Debug)]
pub struct Models {
    /// The folder.
    pub dir: PathBuf,
    /// The discriminator D.
    pub d: Discriminator,
    /// The embedding model E with its bank.
    pub e: Embedder,
    /// The risk head r_φ, when the folder has one.
    pub risk: Option<Arc<RiskHead>>,
}

/// Reads `NAME.json` + `NAME.safetensors` of `dir`; `None` when both are absent.
fn model_files(dir: &Path, name: &str) -> Result<Option<(String, Vec<u8>)>> {
    let (json, weights) = (dir.join(format!("{name}.json")), dir.join(format!("{name}.safetensors")));
    if !json.exists() && !weights.exists() {
        return Ok(None);
    }
    let config = inputs::read_text(&json, Kind::LoopState)?;
    let bytes = inputs::read(&weights, Kind::LoopState)?;
    Ok(Some((config, bytes)))
}

impl Models {
    /// Loads D, E and (if present) the risk head of `dir`, and checks they were trained on
    /// `task`.
    pub fn read(dir: &Path, task: &str) -> Result<Self> {
        let hint = "write them with `gtpfa attribute --records R.jsonl --out DIR` or the Train button";
        let need = |name: &str| -> Result<(String, Vec<u8>)> {
            model_files(dir, name)?.ok_or_else(|| {
                crate::inputs::BadInput(format!("{}: no {name}.json / {name}.safetensors ({hint})", dir.display()))
                    .into()
            })
        };
        let (c, w) = need("d")?;
        let d = Discriminator::from_bytes(&c, &w).with_context(|| format!("{}: bad D model files", dir.display()))?;
        let (c, w) = need("e")?;
        let e = Embedder::from_bytes(&c, &w).with_context(|| format!("{}: bad E model files", dir.display()))?;
        if !d.config.task_vocab.iter().any(|t| t == task) {
            return inputs::bad(format!(
                "{}: the models were trained on task(s) {}, not `{task}`",
                dir.display(),
                d.config.task_vocab.join(", ")
            ));
        }
        let risk = match model_files(dir, "risk")? {
            Some((c, w)) => Some(Arc::new(
                RiskHead::from_bytes(&c, &w).with_context(|| format!("{}: bad risk head files", dir.display()))?,
            )),
            None => None,
        };
        Ok(Self { dir: dir.to_path_buf(), d, e, risk })
    }
}

/// The Attribution section's state.
#[derive(Debug)]
pub struct ModelsPanel {
    /// Training settings (as `gtpfa attribute`'s flags).
    pub training: Settings,
    /// The models folder (load from, train into).
    pub dir: String,
    /// The loaded models.
    pub models: Option<Models>,
    /// Bumped when `models` changes.
    pub generation: u64,
    /// Results and errors, newest last.
    pub log: Vec<(Level, String)>,
    training_job: Option<Receiver<Result<String, String>>>,
}

impl ModelsPanel {
    /// A panel with these settings and folder (default `runs/models`).
    pub fn new(training: Settings, dir: Option<PathBuf>) -> Self {
        Self {
            training,
            dir: dir.map_or_else(|| "runs/models".into(), |d| d.display().to_string()),
            models: None,
            generation: 0,
            log: Vec::new(),
            training_job: None,
        }
    }

    fn note(&mut self, level: Level, text: impl Into<String>) {
        self.log.push((level, text.into()));
        let excess = self.log.len().saturating_sub(6);
        self.log.drain(..excess);
    }

    /// Whether training runs.
    pub fn is_training(&self) -> bool {
        self.training_job.is_some()
    }

    /// Loads the models of `dir`; the risk head (if any) becomes the inspector's risk model. On
    /// error the models loaded before stay.
    pub fn load(&mut self, dir: &Path, inspector: &mut Inspector, task: &str) {
        match Models::read(dir, task) {
            Ok(m) => {
                let text = format!(
                    "{}: D and E (bank of {} episodes){}",
                    dir.display(),
                    m.e.bank.len(),
                    if m.risk.is_some() { ", risk head: the risk column and S now use r_φ" } else { ", no risk head" }
                );
                inspector.session.set_risk(m.risk.as_ref().map(|h| gtpfa_inspector::session::Risk {
                    model: Arc::clone(h) as _,
                    name: dir.display().to_string(),
                }));
                inspector.message(Level::Info, text.clone());
                self.note(Level::Info, text);
                self.models = Some(m);
                self.generation += 1;
            }
            Err(e) => {
                inspector.message(Level::Error, format!("{e:#}"));
                self.note(Level::Error, format!("{e:#}"));
            }
        }
    }

    /// Trains D, E and the risk head on `records` into the folder, on a background thread.
    pub fn train(&mut self, records: &[EpisodeRecord]) {
        if self.training_job.is_some() {
            return;
        }
        if let Err(e) = self.training.validate() {
            self.note(Level::Error, format!("{e:#}"));
            return;
        }
        let (settings, recs, dir) = (self.training.clone(), records.to_vec(), PathBuf::from(self.dir.trim()));
        let (tx, rx) = mpsc::channel();
        let spawned = std::thread::Builder::new().name("gtpfa-train".into()).spawn(move || {
            let result = analyse(&settings, &recs, false, Some(&dir))
                .map(|m| {
                    let f1 = m.splits.last().map_or(f32::NAN, |s| s.fused_switch_g2p_top2.macro_f1);
                    format!(
                        "trained on {} records ({} labelled failures); held-out macro-F1 of the fusion {f1:.3}; \
                         {} hard-P starts",
                        m.records,
                        m.labels.labelled_failures(),
                        m.hard_p
                    )
                })
                .map_err(|e| format!("training failed: {:#}", anyhow::Error::from(e)));
            let _ = tx.send(result);
        });
        match spawned {
            Ok(_) => {
                self.training_job = Some(rx);
                self.note(Level::Info, format!("training on {} records…", records.len()));
            }
            Err(e) => self.note(Level::Error, format!("cannot start training: {e}")),
        }
    }

    /// Takes the training result when it arrived, and loads the new models.
    pub fn poll(&mut self, inspector: &mut Inspector, task: &str) {
        let Some(rx) = &self.training_job else { return };
        let result = match rx.try_recv() {
            Ok(r) => r,
            Err(TryRecvError::Empty) => return,
            Err(TryRecvError::Disconnected) => Err("the training thread stopped without a result".into()),
        };
        self.training_job = None;
        match result {
            Ok(text) => {
                self.note(Level::Info, text);
                let dir = PathBuf::from(self.dir.trim());
                self.load(&dir, inspector, task);
            }
            Err(e) => {
                inspector.message(Level::Error, e.clone());
                self.note(Level::Error, e);
            }
        }
    }

    /// Draws the section.
    pub fn ui(&mut self, ui: &mut egui::Ui, records: &Records, inspector: &mut Inspector, task: &str) {
        ui.horizontal(|ui| {
            let name = ui.label("models");
            ui.add(egui::TextEdit::singleline(&mut self.dir).desired_width(220.0)).labelled_by(name.id);
        });
        ui.horizontal_wrapped(|ui| {
            if ui.button("Load").clicked() {
                let dir = PathBuf::from(self.dir.trim());
                self.load(&dir, inspector, task);
            }
            let can_train = !self.is_training() && !records.list.is_empty();
            if ui
                .add_enabled(can_train, egui::Button::new(format!("Train on {} records", records.list.len())))
                .on_hover_text("weak labels, D, E and the risk head, as `gtpfa attribute --out` (the folder above)")
                .clicked()
            {
                self.train(&records.list);
            }
            if self.is_training() {
                ui.spinner();
            }
        });
        egui::CollapsingHeader::new("training settings").default_open(false).show(ui, |ui| {
            let t = &mut self.training;
            egui::Grid::new("gtpfa_training").num_columns(2).show(ui, |ui| {
                ui.label("θ_low / θ_high");
                ui.horizontal(|ui| {
                    ui.add(egui::DragValue::new(&mut t.theta_low).range(0.0..=1.0).speed(0.01).prefix("θ_low "));
                    ui.add(egui::DragValue::new(&mut t.theta_high).range(0.0..=1.0).speed(0.01).prefix("θ_high "));
                });
                ui.end_row();
                ui.label("epochs");
                ui.horizontal(|ui| {
                    ui.add(egui::DragValue::new(&mut t.epochs_d).range(1..=10_000).prefix("D "));
                    ui.add(egui::DragValue::new(&mut t.epochs_e).range(1..=10_000).prefix("E "));
                });
                ui.end_row();
                ui.label("training seed");
                ui.add(egui::DragValue::new(&mut t.seed).prefix("seed "));
                ui.end_row();
            });
        });
        if let Some(m) = &self.models {
            ui.weak(format!(
                "loaded {}: D on {}, E bank {}, risk head {}",
                m.dir.display(),
                m.d.config.task_vocab.join(", "),
                m.e.bank.len(),
                if m.risk.is_some() { "yes" } else { "no" }
            ));
        }
        for (level, text) in &self.log {
            match level {
                Level::Info => ui.weak(text),
                Level::Error => ui.colored_label(ui.visuals().warn_fg_color, text),
            };
        }
    }
}

/// A `gtpfa loop` folder's report: its `report.md` text and the PNG plots beside it.
pub struct LoopReport {
    /// The folder.
    pub dir: PathBuf,
    /// The report text, or why it could not be read.
    pub text: Result<String, String>,
    /// Plot files (PNG) in the folder, by name.
    pub plots: Vec<PathBuf>,
    textures: Vec<Option<egui::TextureHandle>>,
}

impl std::fmt::Debug for LoopReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LoopReport").field("dir", &self.dir).field("plots", &self.plots).finish_non_exhaustive()
    }
}

impl LoopReport {
    /// Reads `dir/report.md` and lists `dir/*.png` (sorted by name).
    pub fn read(dir: &Path) -> Self {
        let text = inputs::read_text(&dir.join("report.md"), Kind::LoopState).map_err(|e| format!("{e:#}"));
        let mut plots: Vec<PathBuf> = std::fs::read_dir(dir)
            .map(|it| {
                it.filter_map(|e| e.ok().map(|e| e.path()))
                    .filter(|p| p.extension().is_some_and(|x| x.eq_ignore_ascii_case("png")))
                    .collect()
            })
            .unwrap_or_default();
        plots.sort();
        let textures = vec![None; plots.len()];
        Self { dir: dir.to_path_buf(), text, plots, textures }
    }

    /// Draws the report: text first, then the plots.
    pub fn ui(&mut self, ui: &mut egui::Ui) {
        match &self.text {
            Ok(t) => {
                ui.label(egui::RichText::new(t).monospace().size(11.0));
            }
            Err(e) => {
                ui.colored_label(ui.visuals().warn_fg_color, e);
            }
        }
        for (path, tex) in self.plots.iter().zip(&mut self.textures) {
            if tex.is_none() {
                match decode_png(path) {
                    Ok(image) => {
                        *tex = Some(ui.ctx().load_texture(
                            path.display().to_string(),
                            image,
                            egui::TextureOptions::LINEAR,
                        ));
                    }
                    Err(e) => {
                        ui.colored_label(ui.visuals().warn_fg_color, format!("{}: {e:#}", path.display()));
                        continue;
                    }
                }
            }
            if let Some(t) = tex {
                ui.weak(path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default());
                let w = ui.available_width().min(t.size_vec2().x);
                ui.image((t.id(), egui::vec2(w, w * t.size_vec2().y / t.size_vec2().x.max(1.0))));
            }
        }
    }
}

/// Decodes an 8-bit RGB or RGBA PNG (as the plots are written).
fn decode_png(path: &Path) -> Result<egui::ColorImage> {
    let bytes = inputs::read(path, Kind::LoopState)?;
    let mut decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    decoder.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
    let mut reader = decoder.read_info()?;
    let mut buf = vec![0; reader.output_buffer_size().context("PNG too large")?];
    let info = reader.next_frame(&mut buf)?;
    let data = &buf[..info.buffer_size()];
    let size = [info.width as usize, info.height as usize];
    Ok(match info.color_type {
        png::ColorType::Rgba => egui::ColorImage::from_rgba_unmultiplied(size, data),
        png::ColorType::Rgb => egui::ColorImage::from_rgb(size, data),
        png::ColorType::Grayscale => {
            egui::ColorImage::from_rgb(size, &data.iter().flat_map(|&v| [v, v, v]).collect::<Vec<u8>>())
        }
        png::ColorType::GrayscaleAlpha => egui::ColorImage::from_rgba_unmultiplied(
            size,
            &data.chunks(2).flat_map(|c| [c[0], c[0], c[0], c[1]]).collect::<Vec<u8>>(),
        ),
        png::ColorType::Indexed => anyhow::bail!("indexed PNG after expansion"),
    })
}
