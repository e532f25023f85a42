//! Grounding a VLM's free text onto the object's parts and Set-of-Mark ids.
//!
//! Each region field is split into clauses (`,` `;` `and` `or`). A clause names parts (by their
//! names, with `_`, `-` or spaces) or marks (`mark 3`, `marks 2 and 5`, `#4`), optionally with a
//! qualifier along the part's longest axis, where *front* is the side towards the object's
//! functional parts (or, for a functional part itself, away from the object's centre):
//!
//! | words | interval (front = 1) |
//! |---|---|
//! | `rear half`, `back half` | 0 – 0.5 |
//! | `front half` | 0.5 – 1 |
//! | `middle-to-rear`, `middle to rear` | 0 – 0.75 |
//! | `middle-to-front` | 0.25 – 1 |
//! | `middle`, `center`, `centre` | 0.25 – 0.75 |
//! | `rear`, `back` | 0 – 0.33 |
//! | `front`, `end` | 0.67 – 1 |
//! | `tip` | 0.8 – 1 |
//!
//! `geometric_rule` maps words to rules: `top-down` / `from above` → an approach cone of 60°
//! around straight down; `below` / `bottom` / `underneath` → no approach from below; `corner` /
//! `edge` → contacts at least 5 mm from box edges; `main body` / `off-object` / `outside` → grasp
//! centre inside the body; `table` → grasp centre at least 1 cm above the table. Text that maps
//! to nothing is a warning (no rule applied), never silently ignored. A region field that names
//! no known part or mark is an error listing the parts and marks that exist.

use std::collections::BTreeMap;

use super::region::{Along, GeometricRule, GroundedPrior, Region};
use super::reply::{PriorText, is_none_value};
use crate::error::{Error, Location, Result};
use crate::math::Vec3;
use crate::object::{Axis, ObjectModel};

/// Grounds the free text of a reply. Returns the grounded prior and warnings.
///
/// ```
/// use gtpfa::prior::{ground_text, PriorText, Region};
/// let tool = gtpfa::assets::object("l_tool").unwrap();
/// let text = PriorText {
///     preferred_grasp_region: "middle-to-rear of the handle".into(),
///     forbidden_grasp_region: "the hook and the hook root".into(),
///     ..Default::default()
/// };
/// let (g, _) = ground_text(&text, &tool, &Default::default()).unwrap();
/// assert_eq!(g.forbidden, vec![Region::part("hook"), Region::part("hook_root")]);
/// ```
pub fn ground_text(
    text: &PriorText,
    object: &ObjectModel,
    marks: &BTreeMap<u32, Region>,
) -> Result<(GroundedPrior, Vec<String>)> {
    let mut warnings = Vec::new();
    let preferred = ground_field("preferred_grasp_region", &text.preferred_grasp_region, object, marks)?;
    let forbidden = ground_field("forbidden_grasp_region", &text.forbidden_grasp_region, object, marks)?;
    let buffer = ground_field("optional_buffer_region", &text.optional_buffer_region, object, marks)?;
    let rules = ground_rules(&text.geometric_rule, &mut warnings);
    for r in &preferred {
        if forbidden.contains(r) {
            return Err(Error::invalid(
                loc("forbidden_grasp_region"),
                format!("contradictory prior: {} is both preferred and forbidden", r.describe()),
            ));
        }
    }
    let prior = GroundedPrior { preferred, forbidden, buffer, rules, marks: marks.clone(), ..GroundedPrior::default() };
    Ok((prior, warnings))
}

fn loc(field: &str) -> Location {
    Location { row: None, field: Some(field.into()) }
}

fn ground_field(field: &str, value: &str, object: &ObjectModel, marks: &BTreeMap<u32, Region>) -> Result<Vec<Region>> {
    if is_none_value(value) {
        return Ok(vec![]);
    }
    let lower = value.to_ascii_lowercase();
    let mut out = Vec::new();
    for clause in split_clauses(&lower) {
        let qualifier = qualifier(&clause);
        for part in parts_mentioned(&clause, object) {
            let region = match qualifier {
                Some((from, to)) => {
                    let (axis, front_positive) = part_axis(object, &part);
                    let (a, b) = if front_positive { (from, to) } else { (1.0 - to, 1.0 - from) };
                    Region::Part { part, along: Some(Along { axis, from: a, to: b }) }
                }
                None => Region::Part { part, along: None },
            };
            if !out.contains(&region) {
                out.push(region);
            }
        }
    }
    for id in marks_mentioned(&lower) {
        if !marks.contains_key(&id) {
            let known: Vec<String> = marks.keys().map(u32::to_string).collect();
            return Err(Error::unknown(
                "mark",
                &id.to_string(),
                if known.is_empty() { vec!["(no marks)".into()] } else { known },
            ));
        }
        let region = Region::Mark { id };
        if !out.contains(&region) {
            out.push(region);
        }
    }
    if out.is_empty() {
        let marks: Vec<String> = marks.keys().map(|k| format!("mark {k}")).collect();
        return Err(Error::invalid(
            loc(field),
            format!(
                "cannot ground `{field}` = \"{value}\": it names none of the parts ({}){}",
                object.parts().join(", "),
                if marks.is_empty() { String::new() } else { format!(" or marks ({})", marks.join(", ")) }
            ),
        ));
    }
    Ok(out)
}

fn split_clauses(s: &str) -> Vec<String> {
    let mut parts = vec![s.to_owned()];
    for sep in [";", ",", " and ", " or ", " as well as ", "/"] {
        parts = parts.iter().flat_map(|p| p.split(sep).map(str::to_owned).collect::<Vec<_>>()).collect();
    }
    parts.into_iter().map(|p| p.trim().to_owned()).filter(|p| !p.is_empty()).collect()
}

/// Part names mentioned in a clause, longest names first so `hook root` is not also `hook`.
fn parts_mentioned(clause: &str, object: &ObjectModel) -> Vec<String> {
    let mut names: Vec<&String> = object.parts().iter().collect();
    names.sort_by_key(|n| std::cmp::Reverse(n.len()));
    let mut rest = format!(" {} ", clause.replace(['-', '_', '(', ')', '.', '"', '\''], " "));
    let mut found = Vec::new();
    for n in names {
        let spaced = n.replace('_', " ");
        for variant in [format!(" {spaced} "), format!(" {spaced}s ")] {
            if let Some(i) = rest.find(&variant) {
                found.push((i, n.clone()));
                rest.replace_range(i..i + variant.len(), &" ".repeat(variant.len()));
                break;
            }
        }
    }
    found.sort();
    found.into_iter().map(|(_, n)| n).collect()
}

fn marks_mentioned(clause: &str) -> Vec<u32> {
    let mut out = Vec::new();
    let mut after_mark = false;
    for token in clause.split(|c: char| c.is_whitespace() || c == ',' || c == '[' || c == ']') {
        let t = token.trim_matches(|c: char| !c.is_ascii_alphanumeric() && c != '#');
        if t.starts_with("mark") {
            after_mark = true;
            if let Ok(n) = t.trim_start_matches("marks").trim_start_matches("mark").parse::<u32>() {
                out.push(n);
            }
            continue;
        }
        if let Some(n) = t.strip_prefix('#').and_then(|n| n.parse::<u32>().ok()) {
            out.push(n);
            continue;
        }
        if after_mark {
            match t.parse::<u32>() {
                Ok(n) => out.push(n),
                Err(_) if t.is_empty() || t == "and" || t == "or" || t == "id" || t == "ids" || t == "number" => {}
                Err(_) => after_mark = false,
            }
        }
    }
    out
}

fn qualifier(clause: &str) -> Option<(f32, f32)> {
    let c = clause.replace('-', " ");
    let table: [(&str, (f32, f32)); 12] = [
        ("middle to rear", (0.0, 0.75)),
        ("middle to back", (0.0, 0.75)),
        ("middle to front", (0.25, 1.0)),
        ("rear half", (0.0, 0.5)),
        ("back half", (0.0, 0.5)),
        ("front half", (0.5, 1.0)),
        ("middle", (0.25, 0.75)),
        ("center", (0.25, 0.75)),
        ("centre", (0.25, 0.75)),
        ("tip", (0.8, 1.0)),
        ("rear", (0.0, 0.33)),
        ("back", (0.0, 0.33)),
    ];
    for (words, range) in table {
        if contains_word(&c, words) {
            return Some(range);
        }
    }
    if contains_word(&c, "front") || contains_word(&c, "end") {
        return Some((0.67, 1.0));
    }
    None
}

fn contains_word(haystack: &str, words: &str) -> bool {
    let h = format!(" {} ", haystack.split_whitespace().collect::<Vec<_>>().join(" "));
    h.contains(&format!(" {words} ")) || h.contains(&format!(" {words}s "))
}

/// The part's longest axis and whether "front" is towards +axis.
fn part_axis(object: &ObjectModel, part: &str) -> (Axis, bool) {
    let Ok(k) = object.part_index(part) else { return (Axis::X, true) };
    let centroid = |pred: &dyn Fn(usize) -> bool| {
        let mut sum = Vec3::ZERO;
        let mut n = 0.0;
        for p in object.pieces.iter().filter(|p| pred(p.part)) {
            sum += p.aabb.center();
            n += 1.0;
        }
        (n > 0.0).then(|| sum / n)
    };
    let mut ext = Vec3::ZERO;
    let mut mins = Vec3::splat(f32::INFINITY);
    let mut maxs = Vec3::splat(f32::NEG_INFINITY);
    for p in object.pieces.iter().filter(|p| p.part == k) {
        mins = mins.min(p.aabb.mins);
        maxs = maxs.max(p.aabb.maxs);
    }
    if mins.is_finite() {
        ext = maxs - mins;
    }
    let (axis, unit) = if ext.x >= ext.y && ext.x >= ext.z {
        (Axis::X, Vec3::X)
    } else if ext.y >= ext.z {
        (Axis::Y, Vec3::Y)
    } else {
        (Axis::Z, Vec3::Z)
    };
    let part_c = centroid(&|i| i == k).unwrap_or_default();
    let functional = centroid(&|i| object.is_functional_index(i) && i != k);
    let dir = match functional {
        Some(f) => f - part_c,
        None => part_c - centroid(&|_| true).unwrap_or_default(),
    };
    let d = dir.dot(unit);
    (axis, d >= 0.0)
}

fn ground_rules(text: &str, warnings: &mut Vec<String>) -> Vec<GeometricRule> {
    if is_none_value(text) {
        return vec![];
    }
    let t = text.to_ascii_lowercase().replace('-', " ");
    let mut rules = Vec::new();
    let has = |w: &str| t.contains(w);
    if has("top down") || has("from above") || has("from the top") || has("upper side") {
        rules.push(GeometricRule::ApproachCone { axis: [0.0, 0.0, -1.0], max_angle_deg: 60.0 });
    }
    if has("below") || has("bottom") || has("underneath") || has("beneath") {
        rules.push(GeometricRule::NoApproachFromBelow { max_up: 0.0 });
    }
    if has("corner") || has("edge") {
        rules.push(GeometricRule::AwayFromEdges { min_distance: 0.005 });
    }
    if has("main body") || has("off object") || has("outside") || has("off the object") {
        rules.push(GeometricRule::CentreInsideBody);
    }
    if has("table") {
        rules.push(GeometricRule::MinCentreHeight { height: 0.01 });
    }
    if rules.is_empty() {
        warnings.push(format!("geometric_rule \"{text}\" matches no known rule; no geometric rule applied"));
    }
    rules
}
