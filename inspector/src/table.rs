//! The candidate table: sortable, filterable by verdict and reason, one row per candidate.

use std::collections::BTreeMap;

use egui_extras::{Column, TableBuilder};

use gtpfa::episode::GraspStats;
use gtpfa::pipeline::Bucket;

use crate::session::{Session, cloud_verdict};
use crate::view3d::{ColorMode, candidate_color};

/// Column the table is sorted by.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SortKey {
    /// Candidate index.
    Index,
    /// Base score.
    SBase,
    /// Prior score.
    SPrior,
    /// Risk.
    Risk,
    /// Total score S.
    Score,
    /// Verdict bucket.
    Verdict,
}

/// Which verdicts the table lists.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VerdictFilter {
    /// Every candidate.
    All,
    /// One bucket.
    Only(Bucket),
}

/// The table's sort and filter settings and its cached row order.
#[derive(Debug)]
pub struct TableState {
    /// Sort column.
    pub sort: SortKey,
    /// Descending order.
    pub descending: bool,
    /// Verdict filter.
    pub verdict: VerdictFilter,
    /// Reason code filter (`None`: all).
    pub reason: Option<String>,
    /// Rows marked by clicks (a click marks its row alone, ctrl-click or cmd-click adds or
    /// removes one): the selection the desktop tool rolls out.
    pub marked: std::collections::BTreeSet<usize>,
    rows: Vec<usize>,
    key: Option<(u64, SortKey, bool, VerdictFilter, Option<String>)>,
}

impl Default for TableState {
    fn default() -> Self {
        Self {
            sort: SortKey::Score,
            descending: true,
            verdict: VerdictFilter::All,
            reason: None,
            marked: std::collections::BTreeSet::new(),
            rows: Vec::new(),
            key: None,
        }
    }
}

impl TableState {
    /// Candidate indices in display order (after [`TableState::refresh`]).
    pub fn rows(&self) -> &[usize] {
        &self.rows
    }

    /// Recomputes the row order when the results or settings changed.
    pub fn refresh(&mut self, session: &Session) {
        let key = (session.generation(), self.sort, self.descending, self.verdict, self.reason.clone());
        if self.key.as_ref() == Some(&key) {
            return;
        }
        let scored = session.scored();
        let mut rows: Vec<usize> = (0..scored.len())
            .filter(|&i| {
                let s = &scored[i];
                let verdict_ok = match self.verdict {
                    VerdictFilter::All => true,
                    VerdictFilter::Only(b) => Bucket::of(s) == b,
                };
                verdict_ok && self.reason.as_ref().is_none_or(|r| *r == s.code)
            })
            .collect();
        let value = |i: usize| -> f32 {
            let s = &scored[i];
            match self.sort {
                SortKey::Index => i as f32,
                SortKey::SBase => s.s_base,
                SortKey::SPrior => s.s_prior,
                SortKey::Risk => s.risk,
                SortKey::Score => s.score,
                SortKey::Verdict => Bucket::of(s) as u8 as f32,
            }
        };
        rows.sort_by(|&a, &b| {
            // By S, eligible candidates come before the rest whatever their S (as in the ranking).
            let eligible = |i: usize| self.sort == SortKey::Score && scored[i].eligible();
            let o = eligible(a).cmp(&eligible(b)).then(value(a).total_cmp(&value(b)));
            (if self.descending { o.reverse() } else { o }).then(a.cmp(&b))
        });
        self.rows = rows;
        self.key = Some(key);
    }

    fn header_button(&mut self, ui: &mut egui::Ui, label: &str, key: SortKey) {
        let arrow = if self.sort == key { if self.descending { " v" } else { " ^" } } else { "" };
        if ui.button(format!("{label}{arrow}")).clicked() {
            if self.sort == key {
                self.descending = !self.descending;
            } else {
                self.sort = key;
                self.descending = key != SortKey::Index;
            }
        }
    }

    /// The filter bar.
    fn filters_ui(&mut self, ui: &mut egui::Ui, session: &Session) {
        ui.horizontal(|ui| {
            ui.label("Show");
            let name = |f: VerdictFilter| match f {
                VerdictFilter::All => "all verdicts",
                VerdictFilter::Only(b) => b.name(),
            };
            egui::ComboBox::from_label("verdict").selected_text(name(self.verdict)).show_ui(ui, |ui| {
                for f in [
                    VerdictFilter::All,
                    VerdictFilter::Only(Bucket::Keep),
                    VerdictFilter::Only(Bucket::Buffer),
                    VerdictFilter::Only(Bucket::Drop),
                    VerdictFilter::Only(Bucket::GeometryFail),
                ] {
                    ui.selectable_value(&mut self.verdict, f, name(f));
                }
            });
            let mut codes: Vec<String> = session.reasons().keys().cloned().collect();
            codes.extend(["preferred", "neutral", "geometry"].map(String::from));
            codes.sort();
            codes.dedup();
            egui::ComboBox::from_label("reason")
                .selected_text(self.reason.clone().unwrap_or_else(|| "all reasons".into()))
                .show_ui(ui, |ui| {
                    ui.selectable_value(&mut self.reason, None, "all reasons");
                    for c in codes {
                        ui.selectable_value(&mut self.reason, Some(c.clone()), c);
                    }
                });
            ui.label(format!("{} of {} rows", self.rows.len(), session.scored().len()));
        });
    }

    /// Draws the table; a clicked row becomes the picked candidate. `scroll_to` scrolls to a
    /// candidate picked elsewhere. With rollout statistics (`rollouts`, by candidate row; the
    /// desktop tool fills them while rollouts run) the table gains the columns n, q_end, q_once
    /// and unstable (`frac_unstable`); rows without episodes show `-` there.
    pub fn ui(
        &mut self,
        ui: &mut egui::Ui,
        session: &Session,
        rollouts: &BTreeMap<usize, GraspStats>,
        picked: &mut Option<usize>,
        scroll_to: bool,
    ) {
        if session.is_cloud() {
            self.cloud_ui(ui, session, picked, scroll_to);
            return;
        }
        self.refresh(session);
        self.filters_ui(ui, session);
        self.refresh(session);
        let mut builder = TableBuilder::new(ui)
            .id_salt("gtpfa_candidates")
            .striped(true)
            .resizable(true)
            .auto_shrink([false, false])
            .cell_layout(egui::Layout::left_to_right(egui::Align::Center))
            .column(Column::exact(64.0))
            .column(Column::exact(70.0))
            .columns(Column::exact(58.0), 4);
        let with_rollouts = !rollouts.is_empty();
        if with_rollouts {
            builder = builder.column(Column::exact(36.0)).columns(Column::exact(58.0), 3);
        }
        builder = builder.column(Column::remainder().clip(true));
        if scroll_to
            && let Some(p) = *picked
            && let Some(row) = self.rows.iter().position(|&i| i == p)
        {
            builder = builder.scroll_to_row(row, Some(egui::Align::Center));
        }
        let scored = session.scored();
        let mut clicked = None;
        builder
            .header(22.0, |mut h| {
                h.col(|ui| self.header_button(ui, "#", SortKey::Index));
                h.col(|ui| self.header_button(ui, "verdict", SortKey::Verdict));
                h.col(|ui| self.header_button(ui, "s_base", SortKey::SBase));
                h.col(|ui| self.header_button(ui, "s_prior", SortKey::SPrior));
                h.col(|ui| self.header_button(ui, "risk", SortKey::Risk));
                h.col(|ui| self.header_button(ui, "S", SortKey::Score));
                if with_rollouts {
                    for (title, hover) in [
                        ("n", "episodes run with this grasp"),
                        ("q_end", "fraction of its episodes that succeeded at the end"),
                        ("q_once", "fraction of its episodes that succeeded at some step"),
                        ("unstable", "fraction of its episodes that slipped or dropped (frac_unstable)"),
                    ] {
                        h.col(|ui| {
                            ui.strong(title).on_hover_text(hover);
                        });
                    }
                }
                h.col(|ui| {
                    ui.strong("reason");
                });
            })
            .body(|body| {
                body.rows(20.0, self.rows.len(), |mut row| {
                    let i = self.rows[row.index()];
                    let s = &scored[i];
                    row.set_selected(*picked == Some(i) || self.marked.contains(&i));
                    let color = candidate_color(session, i, ColorMode::Filtered, None).unwrap_or_default();
                    row.col(|ui| {
                        let label = if session.selected() == Some(i) { format!("#{i} g*") } else { format!("#{i}") };
                        if ui.selectable_label(*picked == Some(i), label).clicked() {
                            clicked = Some(i);
                        }
                    });
                    row.col(|ui| {
                        ui.colored_label(color, Bucket::of(s).name());
                    });
                    for v in [s.s_base, s.s_prior, s.risk, s.score] {
                        row.col(|ui| {
                            ui.monospace(format!("{v:.3}"));
                        });
                    }
                    if with_rollouts {
                        match rollouts.get(&i) {
                            Some(st) => {
                                row.col(|ui| {
                                    ui.monospace(st.n.to_string());
                                });
                                for v in [st.q_end, st.q_once, st.frac_unstable] {
                                    row.col(|ui| {
                                        ui.monospace(format!("{v:.2}"));
                                    });
                                }
                            }
                            None => {
                                for _ in 0..4 {
                                    row.col(|ui| {
                                        ui.weak("-");
                                    });
                                }
                            }
                        }
                    }
                    row.col(|ui| {
                        ui.label(&s.reason);
                    });
                    if row.response().clicked() {
                        clicked = Some(i);
                    }
                });
            });
        if let Some(i) = clicked {
            *picked = Some(i);
            if ui.input(|inp| inp.modifiers.command) {
                if !self.marked.remove(&i) {
                    self.marked.insert(i);
                }
            } else {
                self.marked = std::iter::once(i).collect();
            }
        }
    }
}

impl TableState {
    /// The table in point-cloud mode: one row per candidate in input order, with its verdict,
    /// the points per region and every reason. The verdict filter does not apply there.
    fn cloud_ui(&mut self, ui: &mut egui::Ui, session: &Session, picked: &mut Option<usize>, scroll_to: bool) {
        let Some(cloud) = session.cloud() else { return };
        let rows = cloud.rows();
        self.rows = (0..rows.len()).collect();
        self.key = None;
        ui.label(format!("{} rows · point-cloud checks (graspnetAPI's evaluation rule, no crop)", rows.len()));
        let mut builder = TableBuilder::new(ui)
            .id_salt("gtpfa_cloud_candidates")
            .striped(true)
            .resizable(true)
            .auto_shrink([false, false])
            .cell_layout(egui::Layout::left_to_right(egui::Align::Center))
            .column(Column::exact(64.0))
            .column(Column::exact(120.0))
            .columns(Column::exact(58.0), 4)
            .column(Column::remainder().clip(true));
        if scroll_to && let Some(p) = *picked {
            builder = builder.scroll_to_row(p, Some(egui::Align::Center));
        }
        let mut clicked = None;
        builder
            .header(22.0, |mut h| {
                for title in ["#", "verdict", "left", "right", "palm", "inner", "reasons"] {
                    h.col(|ui| {
                        ui.strong(title);
                    });
                }
            })
            .body(|body| {
                body.rows(20.0, rows.len(), |mut row| {
                    let r = &rows[row.index()];
                    let i = r.index;
                    row.set_selected(*picked == Some(i));
                    let color = candidate_color(session, i, ColorMode::Filtered, None).unwrap_or_default();
                    row.col(|ui| {
                        if ui.selectable_label(*picked == Some(i), format!("#{i}")).clicked() {
                            clicked = Some(i);
                        }
                    });
                    row.col(|ui| {
                        ui.colored_label(color, cloud_verdict(r));
                    });
                    for v in [r.counts.left, r.counts.right, r.counts.bottom, r.counts.inner] {
                        row.col(|ui| {
                            ui.monospace(v.to_string());
                        });
                    }
                    row.col(|ui| {
                        let reasons: Vec<&str> = r.reasons.iter().map(|x| x.code()).collect();
                        ui.label(if reasons.is_empty() { "pass".to_owned() } else { reasons.join(", ") });
                    });
                    if row.response().clicked() {
                        clicked = Some(i);
                    }
                });
            });
        if let Some(i) = clicked {
            *picked = Some(i);
        }
    }
}
