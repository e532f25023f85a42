//! The prior panel (five fields, grounded rules, λ/β, rule toggles) and the charts
//! (per-reason counts, S histogram).

use egui_plot::{Bar, BarChart, Legend, Plot};
use gtpfa::pipeline::SelectionWeights;
use gtpfa::prior::GeometricRule;

use gtpfa::pipeline::Bucket;

use crate::session::Session;
use crate::view3d::colors;

/// A rule in words, for its toggle: code and parameters.
pub fn rule_label(rule: &GeometricRule) -> String {
    match rule {
        GeometricRule::ApproachCone { axis, max_angle_deg } => {
            format!("approach_cone: within {max_angle_deg:.0} deg of {axis:?}")
        }
        GeometricRule::NoApproachFromBelow { max_up } => format!("no_approach_from_below: up <= {max_up:.2}"),
        GeometricRule::CentreInsideBody => "centre_inside_body".to_owned(),
        GeometricRule::AwayFromEdges { min_distance } => {
            format!("away_from_edges: >= {:.0} mm", min_distance * 1e3)
        }
        GeometricRule::ContactsNotOn { part } => format!("contacts_not_on: `{part}`"),
        GeometricRule::MinCentreHeight { height } => format!("min_centre_height: >= {:.0} mm", height * 1e3),
    }
}

/// The lines of the grounding explanation the prior panel shows: [`gtpfa::prior::TaskPrior::explain`],
/// a line per field (`forbidden: part \`hook\` — 'the hook'`), the text `gtpfa filter --explain`
/// prints under its `grounding:` heading.
pub fn explanation_lines(session: &Session) -> Vec<String> {
    session.prior().explain().lines().map(str::to_owned).collect()
}

/// How each field of the prior was grounded (words → region, coloured as "show regions"
/// tints them) and where from (the reply's text, its structured block, or a grounded form given
/// in the prior file).
fn grounding_ui(ui: &mut egui::Ui, session: &Session) {
    use crate::view3d::{RegionField, field_color};
    ui.strong("Grounding: region — the words it came from");
    let prior = session.prior();
    for f in &prior.grounding {
        // The field's line of the explanation, as `explain` writes it.
        let line = gtpfa::prior::explain_fields(std::slice::from_ref(f));
        let line = line.trim_end_matches('\n');
        let color = match f.field.as_str() {
            "forbidden" => Some(field_color(RegionField::Forbidden)),
            "buffer" => Some(field_color(RegionField::Buffer)),
            "preferred" => Some(field_color(RegionField::Preferred)),
            _ => None,
        };
        // Monospace: its font (Hack) has the `∈` and `→` of the explanation, the proportional
        // one does not.
        let text = match color {
            Some(c) => egui::RichText::new(line).monospace().color(c),
            None => egui::RichText::new(line).monospace(),
        };
        let from = match f.source.as_str() {
            "text" => "the reply's text",
            "structured" => "the reply's structured answer",
            "given" => "the grounded form in the prior file",
            other => other,
        };
        ui.add(egui::Label::new(text).wrap()).on_hover_text(format!("{}: grounded from {from}", f.field));
    }
    if prior.grounding.is_empty() {
        ui.label(egui::RichText::new("no grounding recorded").weak());
    }
}

/// The prior panel. Changes go straight into the session (which re-scores on the next update).
pub fn prior_ui(ui: &mut egui::Ui, session: &mut Session) {
    ui.heading("Task prior");
    ui.label(egui::RichText::new(session.prior_name()).weak());
    let text = session.prior().text.clone();
    egui::Grid::new("gtpfa_prior_fields").num_columns(2).striped(true).show(ui, |ui| {
        for (k, v) in [
            ("preferred", &text.preferred_grasp_region),
            ("forbidden", &text.forbidden_grasp_region),
            ("buffer", &text.optional_buffer_region),
            ("rule", &text.geometric_rule),
            ("why", &text.explanation),
        ] {
            ui.strong(k);
            ui.add(egui::Label::new(if v.trim().is_empty() { "—" } else { v.as_str() }).wrap());
            ui.end_row();
        }
    });

    ui.separator();
    grounding_ui(ui, session);

    ui.separator();
    ui.strong("Grounded");
    let g = session.prior().compiled.prior().clone();
    let list = |ui: &mut egui::Ui, what: &str, regions: &[gtpfa::prior::Region]| {
        let words: Vec<String> = regions.iter().map(gtpfa::prior::Region::describe).collect();
        ui.add(
            egui::Label::new(format!("{what}: {}", if words.is_empty() { "none".into() } else { words.join("; ") }))
                .wrap(),
        );
    };
    list(ui, "preferred", &g.preferred);
    list(ui, "forbidden", &g.forbidden);
    list(ui, "buffer", &g.buffer);
    if g.buffer_margin > 0.0 {
        ui.label(format!("buffer margin: {:.0} mm", g.buffer_margin * 1e3));
    }
    if g.require_preferred {
        ui.label("contacts must be in a preferred region");
    }
    ui.label("rules (a violated rule drops the candidate):");
    if g.rules.is_empty() {
        ui.label(egui::RichText::new("none").weak());
    }
    let toggles: Vec<(String, bool)> = session.rules().map(|(r, on)| (rule_label(r), on)).collect();
    for (i, (label, mut on)) in toggles.into_iter().enumerate() {
        if ui.checkbox(&mut on, label).changed() {
            session.set_rule_enabled(i, on);
        }
    }
    for w in &session.prior().warnings.clone() {
        // Monospace, as the explanation: a warning may quote a region in its words (`∈`).
        let text = egui::RichText::new(format!("warning: {w}")).monospace().color(ui.visuals().warn_fg_color);
        ui.add(egui::Label::new(text).wrap());
    }

    ui.separator();
    ui.strong("S = s_base + λ·s_prior − β·risk");
    let mut w: SelectionWeights = session.weights();
    ui.add(egui::Slider::new(&mut w.lambda, 0.0..=5.0).text("λ (prior)"));
    ui.add(egui::Slider::new(&mut w.beta, 0.0..=5.0).text("β (risk)"));
    session.set_weights(w);
}

/// The left panel in point-cloud mode: the points, the rule and the crop.
pub fn cloud_info_ui(ui: &mut egui::Ui, session: &Session) {
    let Some(cloud) = session.cloud() else { return };
    ui.heading("Point cloud");
    ui.label(egui::RichText::new(cloud.name()).weak());
    ui.label(format!("{} points ({} in the file)", cloud.points().len(), cloud.total()));
    for note in cloud.notes() {
        ui.add(egui::Label::new(egui::RichText::new(note).weak()).wrap());
    }
    ui.separator();
    ui.strong("Rule");
    ui.add(egui::Label::new(crate::session::CLOUD_RULE_TEXT).wrap());
    ui.add(
        egui::Label::new(
            "The same decisions as `gtpfa check --points` (default --rule graspnet-eval, --crop none). The task \
             prior and the mesh checks do not apply in point-cloud mode.",
        )
        .wrap(),
    );
}

/// Counts in words, with the bucket colours.
pub fn counts_ui(ui: &mut egui::Ui, session: &Session) {
    if let Some(cloud) = session.cloud() {
        let s = cloud.summary();
        let reason = |r| s.reason_counts.get(&r).copied().unwrap_or(0);
        ui.horizontal_wrapped(|ui| {
            ui.label(format!("{} candidates:", s.total));
            ui.colored_label(colors::KEEP, format!("pass {}", s.passed));
            ui.colored_label(
                colors::DROP,
                format!("collision_points {}", reason(gtpfa::cloud_check::PointCloudReason::CollisionPoints)),
            );
            ui.colored_label(colors::BUFFER, format!("empty {}", reason(gtpfa::cloud_check::PointCloudReason::Empty)));
        });
        ui.label(egui::RichText::new("a candidate can fail for both reasons").weak());
        if s.no_points_near > 0 {
            ui.label(format!("{} candidates have no point in any of their regions", s.no_points_near));
        }
        if let Some(e) = cloud.error() {
            ui.colored_label(ui.visuals().warn_fg_color, e);
        }
        return;
    }
    let c = session.counts();
    ui.horizontal_wrapped(|ui| {
        ui.label(format!("{} candidates:", c.total));
        ui.colored_label(colors::KEEP, format!("kept {}", c.keep));
        ui.colored_label(colors::BUFFER, format!("buffer {}", c.buffer));
        ui.colored_label(colors::DROP, format!("dropped {}", c.drop));
        ui.colored_label(colors::GEOMETRY_FAIL.gamma_multiply(1.6), format!("geometry fails {}", c.geometry_fail));
        match session.selected() {
            Some(i) => ui.colored_label(colors::BEST, format!("g* = #{i} (S = {:.3})", session.scored()[i].score)),
            None => ui.label("no g*"),
        };
    });
}

/// Per-reason bar chart and S histogram.
pub fn charts_ui(ui: &mut egui::Ui, session: &Session) {
    ui.strong("Why candidates were not kept");
    let mut bars = Vec::new();
    let mut names = Vec::new();
    for (code, n) in session.reasons() {
        names.push(code.clone());
        bars.push((code.clone(), *n, colors::DROP));
    }
    for (code, n) in session.geometry_reasons() {
        names.push(format!("geometry: {code}"));
        bars.push((format!("geometry: {code}"), n, colors::GEOMETRY_FAIL));
    }
    let chart_bars: Vec<Bar> = bars
        .iter()
        .enumerate()
        .map(|(k, (name, n, color))| Bar::new(k as f64, *n as f64).name(format!("{name}: {n}")).fill(*color).width(0.7))
        .collect();
    Plot::new("gtpfa_reasons")
        .height(160.0)
        .allow_zoom(false)
        .allow_drag(false)
        .allow_scroll(false)
        .show_x(false)
        .x_axis_formatter(move |mark, _| {
            let k = mark.value.round();
            if (mark.value - k).abs() < 1e-6 && k >= 0.0 {
                names.get(k as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        })
        .show(ui, |p| p.bar_chart(BarChart::new("reasons", chart_bars)));
    for (name, n, color) in &bars {
        ui.colored_label(*color, format!("{name}: {n}"));
    }

    ui.separator();
    ui.strong("S distribution");
    let scored = session.scored();
    let values: Vec<(f32, Bucket)> =
        scored.iter().filter(|s| s.geometry_pass).map(|s| (s.score, Bucket::of(s))).collect();
    if values.is_empty() {
        ui.label(egui::RichText::new("no geometry-passing candidates").weak());
        return;
    }
    let (lo, hi) = values.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), (v, _)| (lo.min(*v), hi.max(*v)));
    let bins = 30usize;
    let width = ((hi - lo) / bins as f32).max(1e-3);
    let mut eligible = vec![0usize; bins];
    let mut dropped = vec![0usize; bins];
    for (v, b) in &values {
        let k = (((v - lo) / width) as usize).min(bins - 1);
        if *b == Bucket::Drop { dropped[k] += 1 } else { eligible[k] += 1 }
    }
    let centre = |k: usize| f64::from(lo + (k as f32 + 0.5) * width);
    let kept_bars: Vec<Bar> = eligible
        .iter()
        .enumerate()
        .map(|(k, n)| Bar::new(centre(k), *n as f64).width(f64::from(width) * 0.9))
        .collect();
    let drop_bars: Vec<Bar> = dropped
        .iter()
        .enumerate()
        .map(|(k, n)| Bar::new(centre(k), *n as f64).width(f64::from(width) * 0.9).base_offset(eligible[k] as f64))
        .collect();
    Plot::new("gtpfa_s_histogram")
        .height(160.0)
        .allow_zoom(false)
        .allow_drag(false)
        .allow_scroll(false)
        .legend(Legend::default())
        .show(ui, |p| {
            p.bar_chart(BarChart::new("kept + buffer", kept_bars).color(colors::KEEP));
            p.bar_chart(BarChart::new("dropped", drop_bars).color(colors::DROP));
        });
}
