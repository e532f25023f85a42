//! The Episodes section: every episode of the records file with its execution summary ξ as a
//! timeline (grasp, slip, drop, contacts, success), its weak label and, with models loaded, D's
//! p(G1), p(G2), p(P), E's kNN prior and their fusion with the reason in words; filters by
//! label and grasp; a trajectory replay in the 3D view for episodes that have one.

use std::collections::BTreeMap;

use egui::{Color32, Stroke, pos2, vec2};
use gtpfa::attribution::Mode;
use gtpfa::attribution::features::{DFeatures, xg_features};
use gtpfa::attribution::fusion::FusionConfig;
use gtpfa::attribution::knn::KnnConfig;
use gtpfa::attribution::labels::{LabelConfig, LabelKind, WeakLabel, weak_labels};
use gtpfa::attribution::nn::{Diagnosis, diagnose};
use gtpfa::episode::EpisodeRecord;
use gtpfa_inspector::Inspector;

use super::app::Records;
use super::models::ModelsPanel;

/// Which episodes the list shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LabelFilter {
    /// Every episode.
    All,
    /// Successful episodes.
    Success,
    /// Failures of one mode (weak label).
    Mode(Mode),
    /// Failures without a hard label (middle band, no evidence, soft).
    Unlabelled,
    /// Trials without outcome (the worker failed).
    Error,
}

impl LabelFilter {
    const ALL: [Self; 7] = [
        Self::All,
        Self::Success,
        Self::Mode(Mode::G1),
        Self::Mode(Mode::G2),
        Self::Mode(Mode::P),
        Self::Unlabelled,
        Self::Error,
    ];

    fn name(self) -> &'static str {
        match self {
            Self::All => "all episodes",
            Self::Success => "successes",
            Self::Mode(Mode::G1) => "G1 failures",
            Self::Mode(Mode::G2) => "G2 failures",
            Self::Mode(Mode::P) => "P failures",
            Self::Unlabelled => "unlabelled failures",
            Self::Error => "no outcome",
        }
    }
}

/// What a failure mode means, in words.
pub fn mode_words(m: Mode) -> &'static str {
    match m {
        Mode::G1 => {
            "G1: the grasp is on the wrong part for the task (task-irrelevant contact, functional part blocked)"
        }
        Mode::G2 => "G2: the grasp is unstable (the object slipped or dropped)",
        Mode::P => "P: the grasp held; the planning or execution after it failed",
    }
}

/// The weak label in a few words.
pub fn label_words(l: &WeakLabel) -> String {
    match l.kind {
        LabelKind::Success => "success".into(),
        LabelKind::Mode(m) => m.name().into(),
        LabelKind::Soft => "soft G2/P".into(),
        LabelKind::Ambiguous => "ambiguous".into(),
        LabelKind::NoEvidence => "no evidence".into(),
    }
}

/// The fusion's reason, in words: what D says, what E's neighbours say, what was decided.
pub fn diagnosis_words(x: &Diagnosis) -> String {
    let fmt = |p: [f32; 3]| format!("G1 {:.2} · G2 {:.2} · P {:.2}", p[0], p[1], p[2]);
    let mode = Mode::argmax(x.fused.p);
    let d_mode = Mode::argmax(x.p_d);
    let e_part = match x.p_e {
        Some(p) => {
            let e_mode = Mode::argmax(p);
            let agree = if e_mode == d_mode { "agrees" } else { "disagrees" };
            format!("E's kNN prior {} ({agree}, weight α {:.2})", fmt(p), x.fused.alpha)
        }
        None => "E's bank is empty: D alone".into(),
    };
    let decided = if x.fused.alpha <= 0.0 {
        format!("D is confident ({:.2}) or out of E's scope: D decides", x.fused.confidence)
    } else {
        "fused".into()
    };
    format!("D {} → {}; {e_part}; {decided}: {} ({})", fmt(x.p_d), d_mode.name(), mode_words(mode), fmt(x.fused.p))
}

#[derive(Debug, Default)]
struct Cache {
    key: (u64, u64),
    labels: BTreeMap<(usize, u32), WeakLabel>,
    label_error: Option<String>,
    diagnoses: BTreeMap<(usize, u32), Diagnosis>,
    diagnosis_error: Option<String>,
}

/// The Episodes section's state.
#[derive(Debug)]
pub struct EpisodesView {
    /// Label filter.
    pub filter: LabelFilter,
    /// Only the picked candidate's episodes.
    pub only_picked: bool,
    /// The episode shown in detail (and replayed), by (grasp, trial).
    pub selected: Option<(usize, u32)>,
    /// Replay time, seconds.
    pub replay_t: f32,
    /// The replay plays.
    pub playing: bool,
    cache: Cache,
}

impl Default for EpisodesView {
    fn default() -> Self {
        Self {
            filter: LabelFilter::All,
            only_picked: false,
            selected: None,
            replay_t: 0.0,
            playing: false,
            cache: Cache { key: (u64::MAX, u64::MAX), ..Cache::default() },
        }
    }
}

impl EpisodesView {
    /// The diagnosis of a failed episode with the loaded models.
    pub fn diagnosis(&self, key: (usize, u32)) -> Option<&Diagnosis> {
        self.cache.diagnoses.get(&key)
    }

    /// Recomputes labels and diagnoses when the records or the models changed.
    pub fn refresh(&mut self, records: &Records, models: &ModelsPanel) {
        let key = (records.generation, models.generation);
        if self.cache.key == key {
            return;
        }
        let mut cache = Cache { key, ..Cache::default() };
        let recs = &records.list;
        let parts: Vec<String> = recs
            .first()
            .and_then(|r| gtpfa::assets::task(&r.task).ok())
            .map(|t| t.target_object().model.spec.functional_parts.clone())
            .unwrap_or_default();
        if !recs.is_empty() {
            match weak_labels(recs, &parts, &LabelConfig::default()) {
                Ok(set) => {
                    cache.labels = set.labels.into_iter().map(|l| ((l.grasp_index, l.trial), l)).collect();
                }
                Err(e) => cache.label_error = Some(format!("no weak labels: {e}")),
            }
        }
        if let Some(m) = &models.models {
            let failed: Vec<&EpisodeRecord> = recs.iter().filter(|r| r.is_ok() && !r.success_at_end).collect();
            let d_rows: Vec<DFeatures> = failed.iter().map(|r| DFeatures::of(r, &m.d.config.task_vocab)).collect();
            let xg: Vec<Vec<f32>> = failed.iter().map(|r| xg_features(r, &m.e.config.functional_parts)).collect();
            match diagnose(&m.d, &m.e, &d_rows, &xg, &KnnConfig::default(), &FusionConfig::default()) {
                Ok(diag) => cache.diagnoses = failed.iter().map(|r| r.key()).zip(diag).collect(),
                Err(e) => cache.diagnosis_error = Some(format!("diagnosis failed: {e}")),
            }
        }
        self.cache = cache;
    }

    fn shows(&self, r: &EpisodeRecord, picked: Option<usize>) -> bool {
        if self.only_picked && picked != Some(r.grasp_index) {
            return false;
        }
        let label = self.cache.labels.get(&r.key()).map(|l| l.kind);
        match self.filter {
            LabelFilter::All => true,
            LabelFilter::Success => r.is_ok() && r.success_at_end,
            LabelFilter::Mode(m) => label == Some(LabelKind::Mode(m)),
            LabelFilter::Unlabelled => {
                r.is_ok() && !r.success_at_end && !matches!(label, Some(LabelKind::Mode(_) | LabelKind::Success))
            }
            LabelFilter::Error => !r.is_ok(),
        }
    }

    /// The episodes the filters let through, in file order.
    pub fn visible<'a>(&self, records: &'a Records, picked: Option<usize>) -> Vec<&'a EpisodeRecord> {
        records.list.iter().filter(|r| self.shows(r, picked)).collect()
    }

    /// Draws the section.
    pub fn ui(&mut self, ui: &mut egui::Ui, records: &Records, inspector: &mut Inspector, models: &ModelsPanel) {
        self.refresh(records, models);
        ui.horizontal_wrapped(|ui| {
            egui::ComboBox::from_label("show").selected_text(self.filter.name()).show_ui(ui, |ui| {
                for f in LabelFilter::ALL {
                    ui.selectable_value(&mut self.filter, f, f.name());
                }
            });
            ui.checkbox(&mut self.only_picked, "picked grasp only");
        });
        for e in [&self.cache.label_error, &self.cache.diagnosis_error].into_iter().flatten() {
            ui.weak(e);
        }
        let visible = self.visible(records, inspector.picked);
        ui.weak(format!("{} of {} episodes", visible.len(), records.list.len()));
        let with_diag = models.models.is_some();
        let mut clicked = None;
        egui::ScrollArea::vertical().id_salt("gtpfa_episodes").max_height(260.0).show_rows(
            ui,
            20.0,
            visible.len(),
            |ui, range| {
                for r in &visible[range] {
                    let key = r.key();
                    ui.horizontal(|ui| {
                        let text = format!("#{} t{}", r.grasp_index, r.trial);
                        if ui.selectable_label(self.selected == Some(key), text).clicked() {
                            clicked = Some(key);
                        }
                        timeline(ui, r, 150.0);
                        let label = self.cache.labels.get(&key).map_or_else(|| "-".into(), label_words);
                        ui.label(label);
                        if with_diag && let Some(x) = self.cache.diagnoses.get(&key) {
                            let p = x.fused.p;
                            ui.monospace(format!("{:.2} {:.2} {:.2}", p[0], p[1], p[2]))
                                .on_hover_text("fused p(G1) p(G2) p(P)");
                        }
                    });
                }
            },
        );
        if let Some(key) = clicked {
            self.selected = Some(key);
            self.replay_t = 0.0;
            inspector.picked = Some(key.0);
        }
        let Some(key) = self.selected else { return };
        let Some(r) = records.list.iter().find(|r| r.key() == key) else {
            self.selected = None;
            return;
        };
        ui.separator();
        ui.strong(format!("grasp #{} trial {} (seed {})", r.grasp_index, r.trial, r.seed));
        ui.label(episode_words(r));
        if let Some(l) = self.cache.labels.get(&key) {
            ui.label(format!("weak label: {} ({})", label_words(l), l.rule));
        }
        if let Some(x) = self.diagnosis(key) {
            ui.label(diagnosis_words(x));
        }
        self.replay_ui(ui, records, inspector, key);
    }

    fn replay_ui(&mut self, ui: &mut egui::Ui, records: &Records, inspector: &mut Inspector, key: (usize, u32)) {
        let Some(traj) = records.trajectories.get(&key) else {
            ui.weak("no trajectory for this episode (run with the trajectories option to record one)");
            super::replay::clear(inspector);
            return;
        };
        let end = traj.duration();
        ui.horizontal(|ui| {
            if ui.button(if self.playing { "Pause" } else { "Play" }).clicked() {
                self.playing = !self.playing;
                if self.replay_t >= end {
                    self.replay_t = 0.0;
                }
            }
            ui.add(egui::Slider::new(&mut self.replay_t, 0.0..=end.max(1e-3)).suffix(" s").text("replay"));
        });
        if self.playing {
            self.replay_t += ui.input(|i| i.stable_dt).min(0.1);
            if self.replay_t >= end {
                self.replay_t = end;
                self.playing = false;
            }
            ui.ctx().request_repaint();
        }
        super::replay::show(inspector, traj, self.replay_t);
    }
}

/// ξ in one sentence.
pub fn episode_words(r: &EpisodeRecord) -> String {
    if !r.is_ok() {
        return format!("no outcome: {}", r.error.as_deref().unwrap_or("worker failure"));
    }
    let x = &r.xi;
    let mut parts = Vec::new();
    parts.push(match (x.grasped, x.grasp_step) {
        (true, Some(s)) => format!("grasped at step {s}"),
        (true, None) => "grasped".into(),
        (false, _) => "never held the object".into(),
    });
    if x.slipped {
        parts.push(format!(
            "slipped at step {} (max {:.1} mm, {:.1}°)",
            x.slip_step.map_or_else(|| "?".into(), |s| s.to_string()),
            x.max_slip_m * 1e3,
            x.max_slip_rad.to_degrees()
        ));
    }
    if x.dropped {
        parts.push(format!("dropped at step {}", x.drop_step.map_or_else(|| "?".into(), |s| s.to_string())));
    }
    if x.table_contact_steps > 0 {
        parts.push(format!("gripper on the table for {} steps", x.table_contact_steps));
    }
    if x.other_contact_steps > 0 {
        parts.push(format!("touched {} for {} steps", x.other_contacts.join(", "), x.other_contact_steps));
    }
    if x.functional_blocked {
        parts.push("functional part blocked".into());
    }
    if x.corrections > 0 {
        let mut phases = x.correction_phases.clone();
        phases.dedup();
        parts.push(format!(
            "corrected {}× in {} (missed by up to {:.1} mm, {:.1}°)",
            x.corrections,
            phases.join(", "),
            x.max_correction_m * 1e3,
            x.max_correction_rad.to_degrees()
        ));
    }
    if x.planner_failed {
        parts.push(format!("planner failed in {}", x.failed_phase.as_deref().unwrap_or("?")));
    } else if let Some(a) = &x.abort {
        parts.push(format!("stopped: {a}"));
    }
    if x.last_phase.is_empty() {
        parts.push(format!("{} steps", x.steps));
    } else {
        parts.push(format!("last phase {}, {} steps", x.last_phase, x.steps));
    }
    parts.push(if r.success_at_end {
        "success".into()
    } else if r.success_once {
        format!("succeeded once, not at the end (goal error {:.3} m)", x.goal_error)
    } else {
        format!("failure (goal error {:.3} m)", x.goal_error)
    });
    parts.join("; ")
}

/// Colours of the timeline.
pub mod colors {
    use egui::Color32;
    /// Held.
    pub const HELD: Color32 = Color32::from_rgb(70, 170, 90);
    /// Slip marker.
    pub const SLIP: Color32 = Color32::from_rgb(235, 170, 40);
    /// Drop marker.
    pub const DROP: Color32 = Color32::from_rgb(220, 60, 50);
    /// Contacts with the table or other objects.
    pub const CONTACT: Color32 = Color32::from_rgb(170, 110, 220);
    /// Success at the end.
    pub const SUCCESS: Color32 = Color32::from_rgb(60, 200, 120);
    /// Failure at the end.
    pub const FAILURE: Color32 = Color32::from_rgb(200, 70, 70);
}

/// The episode's ξ as a small timeline: the steps as a grey bar, held in green from the grasp to
/// the drop (or the end), slip and drop markers, a purple tick when the gripper touched the table
/// or another object, the end as a green (success) or red (failure) square; hover for words.
pub fn timeline(ui: &mut egui::Ui, r: &EpisodeRecord, width: f32) -> egui::Response {
    let (rect, response) = ui.allocate_exact_size(vec2(width, 14.0), egui::Sense::hover());
    let p = ui.painter_at(rect);
    let x = &r.xi;
    let steps = x.steps.max(1) as f32;
    let at = |s: u32| rect.left() + (rect.width() - 10.0) * (s as f32 / steps).clamp(0.0, 1.0);
    let mid = rect.center().y;
    p.line_segment([pos2(rect.left(), mid), pos2(rect.right() - 10.0, mid)], Stroke::new(2.0, Color32::GRAY));
    if r.is_ok() {
        if x.grasped {
            // Without the grasp step, the held stretch is the last `holding_steps` before the drop.
            let end = x.drop_step.unwrap_or(x.steps);
            let start = x.grasp_step.unwrap_or_else(|| end.saturating_sub(x.holding_steps));
            p.line_segment([pos2(at(start), mid), pos2(at(end), mid)], Stroke::new(5.0, colors::HELD));
        }
        if let (true, Some(s)) = (x.slipped, x.slip_step) {
            p.circle_filled(pos2(at(s), mid), 3.5, colors::SLIP);
        }
        if let (true, Some(s)) = (x.dropped, x.drop_step) {
            p.line_segment([pos2(at(s), rect.top()), pos2(at(s), rect.bottom())], Stroke::new(2.5, colors::DROP));
        }
        if x.table_contact_steps > 0 || x.other_contact_steps > 0 {
            p.line_segment(
                [pos2(rect.left() + 1.0, rect.top()), pos2(rect.left() + 1.0, rect.bottom())],
                Stroke::new(2.5, colors::CONTACT),
            );
        }
        let end = if r.success_at_end { colors::SUCCESS } else { colors::FAILURE };
        p.rect_filled(egui::Rect::from_center_size(pos2(rect.right() - 5.0, mid), vec2(8.0, 8.0)), 1.0, end);
    } else {
        p.text(
            rect.center(),
            egui::Align2::CENTER_CENTER,
            "no outcome",
            egui::FontId::proportional(10.0),
            Color32::GRAY,
        );
    }
    response.on_hover_text(episode_words(r))
}

#[cfg(test)]
mod tests {
    use gtpfa::episode::{EpisodeRecord, ExecutionSummary};

    use super::*;

    fn record(xi: ExecutionSummary, success: bool) -> EpisodeRecord {
        EpisodeRecord {
            success_at_end: success,
            success_once: success,
            status: gtpfa::episode::EpisodeStatus::Ok,
            error: None,
            xi,
            ..EpisodeRecord::failed("pick-cube", "PickCube-v1", 3, 1, 7, "")
        }
    }

    #[test]
    fn the_words_follow_the_summary() {
        let xi = ExecutionSummary {
            grasped: true,
            grasp_step: Some(12),
            dropped: true,
            drop_step: Some(40),
            last_phase: "transport".into(),
            steps: 60,
            goal_error: 0.2,
            corrections: 3,
            correction_phases: vec!["transport".into(), "transport".into(), "lower".into()],
            max_correction_m: 0.0123,
            max_correction_rad: 0.5f32.to_radians(),
            ..ExecutionSummary::default()
        };
        let w = episode_words(&record(xi, false));
        assert!(w.starts_with("grasped at step 12; dropped at step 40;"), "{w}");
        assert!(w.contains("corrected 3× in transport, lower (missed by up to 12.3 mm, 0.5°)"), "{w}");
        assert!(w.ends_with("failure (goal error 0.200 m)"), "{w}");
        let none = episode_words(&EpisodeRecord::failed("pick-cube", "PickCube-v1", 0, 0, 0, "worker hung"));
        assert_eq!(none, "no outcome: worker hung");
    }

    #[test]
    fn the_filters_split_the_records_by_outcome() {
        let ok = record(ExecutionSummary { grasped: true, grasp_step: Some(5), steps: 50, ..Default::default() }, true);
        let bad = record(ExecutionSummary { steps: 50, ..Default::default() }, false);
        let err = EpisodeRecord::failed("pick-cube", "PickCube-v1", 3, 2, 0, "crash");
        let mut view = EpisodesView::default();
        let records = Records { list: vec![ok, bad, err], ..Records::default() };
        let count = |view: &mut EpisodesView, f| {
            view.filter = f;
            view.visible(&records, None).len()
        };
        assert_eq!(count(&mut view, LabelFilter::All), 3);
        assert_eq!(count(&mut view, LabelFilter::Success), 1);
        assert_eq!(count(&mut view, LabelFilter::Error), 1);
        // Without labels computed, the failure with an outcome counts as unlabelled.
        assert_eq!(count(&mut view, LabelFilter::Unlabelled), 1);
        view.filter = LabelFilter::All;
        view.only_picked = true;
        assert_eq!(view.visible(&records, Some(3)).len(), 3);
        assert_eq!(view.visible(&records, Some(4)).len(), 0);
    }
}
