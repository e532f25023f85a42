//! The structured answer: a machine-readable block the VLM is asked for next to the five text
//! fields, in terms of the object's listed parts, intervals along them, mark ids and rule codes.
//!
//! A reply carries it as JSON members `regions` and `rules` beside the five fields (the whole
//! reply one JSON object, or a fenced ```` ```json ```` block after the five `key: value` lines):
//!
//! ```json
//! {
//!   "preferred_grasp_region": "the rear two thirds of the handle",
//!   "forbidden_grasp_region": "the head and the first 3 cm of the handle next to it",
//!   "optional_buffer_region": "none",
//!   "geometric_rule": "do not approach from below",
//!   "explanation": "the head strikes the nail",
//!   "regions": {
//!     "preferred": [{"part": "handle", "from_end": "rear", "start": 0, "end": 0.667, "unit": "fraction"}],
//!     "forbidden": [{"part": "head"},
//!                   {"part": "handle", "from_end": "head", "start": 0, "end": 3, "unit": "cm"}],
//!     "buffer": []
//!   },
//!   "rules": [{"code": "no_approach_from_below"}]
//! }
//! ```
//!
//! A region entry names a `part` (a part name or one of its aliases) or a `mark` id. `start` and
//! `end` cut an interval along the part's long axis, measured from `from_end`: `"rear"`,
//! `"front"` (towards the functional parts), `"min"`, `"max"` (the axis' low and high end), or
//! the name of the neighbouring part that end touches; `unit` is `fraction` (default),
//! `percent`, `m`, `cm` or `mm`. `near` with `within` keeps only what lies within that distance
//! (in `unit`, metres when the unit is a fraction) of another part. `side` is `outer` or `inner`
//! (a wall's outside or inside), `top` or `bottom` (the upper or lower half along the object's
//! z). Grounding a structured answer is exact: no words are interpreted.
//!
//! [`answer_schema`] is the JSON schema of the whole answer for one object, with the object's
//! names as enumerations (OpenAI's `response_format: {"type": "json_schema"}` in strict mode:
//! every property required, nullable where optional, no other properties).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use serde_json::{Value, json};

use super::parts::{End, PartFrames};
use super::region::{GeometricRule, Region, SurfaceSide};
use super::reply::FIELDS;
use crate::object::ObjectModel;

/// The structured block of an answer.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct StructuredAnswer {
    /// Regions per field.
    pub regions: StructuredRegions,
    /// Rules by code.
    pub rules: Vec<RuleRef>,
}

/// The three region lists.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct StructuredRegions {
    /// Where to grasp.
    pub preferred: Vec<RegionRef>,
    /// Where never to grasp.
    pub forbidden: Vec<RegionRef>,
    /// Kept with a penalty.
    pub buffer: Vec<RegionRef>,
}

/// One region of a structured answer.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct RegionRef {
    /// A part name or alias.
    pub part: Option<String>,
    /// A Set-of-Mark id.
    pub mark: Option<i64>,
    /// Where `start`/`end` are measured from: `rear`, `front`, `min`, `max` or a neighbouring part.
    pub from_end: Option<String>,
    /// Interval start (in `unit`).
    pub start: Option<f64>,
    /// Interval end (in `unit`).
    pub end: Option<f64>,
    /// `fraction` (default), `percent`, `m`, `cm`, `mm`.
    pub unit: Option<String>,
    /// Keep only what lies within `within` of this part.
    pub near: Option<String>,
    /// Distance for `near`, in `unit` (metres for fractions).
    pub within: Option<f64>,
    /// `outer`, `inner`, `top`, `bottom`.
    pub side: Option<String>,
}

/// One rule of a structured answer.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct RuleRef {
    /// One of [`RULE_CODES`].
    pub code: String,
    /// `approach_cone`: half angle in degrees (default 60); `away_from_edges`,
    /// `min_centre_height`: metres (defaults 0.005, 0.01).
    pub value: Option<f64>,
    /// `contacts_not_on`: the part.
    pub part: Option<String>,
}

/// The rule codes a structured answer may use.
pub const RULE_CODES: [&str; 6] = [
    "approach_cone",
    "no_approach_from_below",
    "centre_inside_body",
    "away_from_edges",
    "contacts_not_on",
    "min_centre_height",
];

/// The JSON members of a reply that hold the structured block.
pub const STRUCTURED_KEYS: [&str; 2] = ["regions", "rules"];

impl StructuredAnswer {
    /// Whether the block holds nothing.
    pub fn is_empty(&self) -> bool {
        self.regions.preferred.is_empty()
            && self.regions.forbidden.is_empty()
            && self.regions.buffer.is_empty()
            && self.rules.is_empty()
    }
}

/// The JSON schema of a whole answer (five text fields and the structured block) for `object`
/// with the given mark ids: part names and aliases, ends and rule codes as enumerations.
///
/// ```
/// let tool = gtpfa::assets::object("l_tool").unwrap();
/// let schema = gtpfa::prior::answer_schema(&tool, &[1, 2]);
/// let parts = &schema["properties"]["regions"]["properties"]["preferred"]["items"]["properties"]["part"]["enum"];
/// assert!(parts.as_array().unwrap().iter().any(|p| p == "hook_root"));
/// ```
pub fn answer_schema(object: &ObjectModel, mark_ids: &[u32]) -> Value {
    let mut names: Vec<Value> = Vec::new();
    for (k, n) in object.parts().iter().enumerate() {
        names.push(json!(n));
        for a in object.part_aliases(k) {
            names.push(json!(a));
        }
    }
    let mut ends = vec![json!("rear"), json!("front"), json!("min"), json!("max")];
    ends.extend(object.parts().iter().map(|n| json!(n)));
    let mut part_or_null = names.clone();
    part_or_null.push(Value::Null);
    let mut ends_or_null = ends;
    ends_or_null.push(Value::Null);
    let marks: Vec<Value> = mark_ids.iter().map(|m| json!(m)).chain([Value::Null]).collect();
    let nullable_number = json!({"type": ["number", "null"]});
    let region = json!({
        "type": "object",
        "additionalProperties": false,
        "required": ["part", "mark", "from_end", "start", "end", "unit", "near", "within", "side"],
        "properties": {
            "part": {"type": ["string", "null"], "enum": part_or_null, "description": "a listed part name or alias"},
            "mark": {"type": ["integer", "null"], "enum": marks, "description": "a mark number from the image"},
            "from_end": {"type": ["string", "null"], "enum": ends_or_null,
                          "description": "where start/end are measured from: rear, front, min, max or the neighbouring part that end touches"},
            "start": nullable_number.clone(),
            "end": nullable_number.clone(),
            "unit": {"type": ["string", "null"], "enum": ["fraction", "percent", "m", "cm", "mm", null]},
            "near": {"type": ["string", "null"], "enum": part_or_null, "description": "keep only what lies within `within` of this part"},
            "within": nullable_number.clone(),
            "side": {"type": ["string", "null"], "enum": ["outer", "inner", "top", "bottom", null]}
        }
    });
    let list = json!({"type": "array", "items": region});
    let rule = json!({
        "type": "object",
        "additionalProperties": false,
        "required": ["code", "value", "part"],
        "properties": {
            "code": {"type": "string", "enum": RULE_CODES},
            "value": nullable_number,
            "part": {"type": ["string", "null"], "enum": part_or_null}
        }
    });
    let mut properties = serde_json::Map::new();
    for f in FIELDS {
        properties.insert(f.into(), json!({"type": "string"}));
    }
    properties.insert(
        "regions".into(),
        json!({
            "type": "object",
            "additionalProperties": false,
            "required": ["preferred", "forbidden", "buffer"],
            "properties": {"preferred": list, "forbidden": list, "buffer": list}
        }),
    );
    properties.insert("rules".into(), json!({"type": "array", "items": rule}));
    let required: Vec<&str> = FIELDS.iter().copied().chain(STRUCTURED_KEYS).collect();
    json!({
        "type": "object",
        "additionalProperties": false,
        "required": required,
        "properties": properties
    })
}

/// A region entry that could not be used: which one and why.
#[derive(Clone, Debug, PartialEq)]
pub struct Rejected {
    /// `regions.forbidden[1]`, `rules[0]`.
    pub at: String,
    /// What is wrong.
    pub why: String,
}

/// What [`resolve`] gives: per field (preferred, forbidden, buffer) the entries in words and
/// their regions, the rules, and the entries left out.
pub type Resolved = ([Vec<(String, Region)>; 3], Vec<(String, GeometricRule)>, Vec<Rejected>);

/// The structured block's regions and rules, resolved on `object`. Each entry that cannot be
/// used is returned as [`Rejected`] (the others still count).
pub fn resolve(answer: &StructuredAnswer, object: &ObjectModel, marks: &BTreeMap<u32, Region>) -> Resolved {
    let frames = PartFrames::new(object);
    let mut rejected = Vec::new();
    let mut out: [Vec<(String, Region)>; 3] = Default::default();
    let lists = [&answer.regions.preferred, &answer.regions.forbidden, &answer.regions.buffer];
    for (slot, (name, list)) in out.iter_mut().zip(["preferred", "forbidden", "buffer"].into_iter().zip(lists)) {
        for (i, r) in list.iter().enumerate() {
            let at = format!("regions.{name}[{i}]");
            match resolve_region(r, object, &frames, marks) {
                Ok(region) => slot.push((describe_ref(r), region)),
                Err(why) => rejected.push(Rejected { at, why }),
            }
        }
    }
    let mut rules = Vec::new();
    for (i, r) in answer.rules.iter().enumerate() {
        match resolve_rule(r, object) {
            Ok(rule) => rules.push((r.code.clone(), rule)),
            Err(why) => rejected.push(Rejected { at: format!("rules[{i}]"), why }),
        }
    }
    (out, rules, rejected)
}

/// The entry in compact words, for explanations: `handle from head 0–3 cm`.
fn describe_ref(r: &RegionRef) -> String {
    let mut s = match (&r.part, r.mark) {
        (Some(p), _) => p.clone(),
        (None, Some(m)) => format!("mark {m}"),
        _ => "?".into(),
    };
    if r.start.is_some() || r.end.is_some() {
        let unit = r.unit.as_deref().unwrap_or("fraction");
        let fmt = |x: Option<f64>| x.map_or("…".to_owned(), |v| format!("{v}"));
        s += &format!(
            " from {} {}–{} {}",
            r.from_end.as_deref().unwrap_or("rear"),
            fmt(r.start),
            fmt(r.end),
            if unit == "fraction" { "" } else { unit }
        );
        s = s.trim_end().to_owned();
    }
    if let Some(n) = &r.near {
        s += &format!(" within {} of {n}", r.within.map_or("?".to_owned(), |w| format!("{w} {}", metric(r))));
    }
    if let Some(side) = &r.side {
        s += &format!(" ({side})");
    }
    format!("structured: {s}")
}

fn metric(r: &RegionRef) -> &str {
    match r.unit.as_deref() {
        Some(u @ ("m" | "cm" | "mm")) => u,
        _ => "m",
    }
}

/// Metres per unit, or `None` for fractions (`percent` → 0.01 of the length).
fn unit_scale(unit: Option<&str>) -> Result<(bool, f64), String> {
    match unit.unwrap_or("fraction") {
        "fraction" => Ok((false, 1.0)),
        "percent" | "%" => Ok((false, 0.01)),
        "m" => Ok((true, 1.0)),
        "cm" => Ok((true, 0.01)),
        "mm" => Ok((true, 0.001)),
        other => Err(format!("unknown unit `{other}` (expected fraction, percent, m, cm or mm)")),
    }
}

fn find(object: &ObjectModel, word: &str, what: &str) -> Result<usize, String> {
    object.find_part(word).ok_or_else(|| {
        let mut names: Vec<String> = object.parts().to_vec();
        for k in 0..object.parts().len() {
            names.extend(object.part_aliases(k).iter().cloned());
        }
        format!("{what} `{word}` is not a part of `{}` (parts and aliases: {})", object.name, names.join(", "))
    })
}

fn resolve_region(
    r: &RegionRef,
    object: &ObjectModel,
    frames: &PartFrames,
    marks: &BTreeMap<u32, Region>,
) -> Result<Region, String> {
    let part = match (&r.part, r.mark) {
        (Some(_), Some(_)) => return Err("names both a part and a mark; give one".into()),
        (None, Some(m)) => {
            let id = u32::try_from(m).map_err(|_| format!("mark {m} is not a mark number"))?;
            if !marks.contains_key(&id) {
                let known: Vec<String> = marks.keys().map(u32::to_string).collect();
                return Err(format!(
                    "mark {id} is not in the mark table ({})",
                    if known.is_empty() { "no marks".into() } else { known.join(", ") }
                ));
            }
            return Ok(Region::Mark { id });
        }
        (Some(p), None) => find(object, p, "part")?,
        (None, None) => return Err("names neither a part nor a mark".into()),
    };
    let name = object.part_name(part).to_owned();
    let frame = frames.by_index(part).ok_or_else(|| format!("part `{name}` has no geometry"))?;
    let (metric, scale) = unit_scale(r.unit.as_deref())?;
    let mut members = Vec::new();
    let mut along = None;
    if r.start.is_some() || r.end.is_some() {
        let start = r.start.unwrap_or(0.0);
        let end = r.end.unwrap_or(if metric { f64::from(frame.length()) / scale } else { 1.0 / scale });
        if !(start.is_finite() && end.is_finite()) {
            return Err("start and end must be finite numbers".into());
        }
        if start < 0.0 || end < 0.0 {
            return Err(format!("negative distance ({start} to {end})"));
        }
        if start > end {
            return Err(format!("start {start} is after end {end}"));
        }
        let from = match r.from_end.as_deref().unwrap_or("rear") {
            "rear" | "back" => frame.front.opposite(),
            "front" => frame.front,
            "min" => End::Min,
            "max" => End::Max,
            other => {
                let k = find(object, other, "from_end")?;
                match frame.end_touching(k) {
                    Some(e) => e,
                    None => nearest_end(frame, frames, k)
                        .ok_or_else(|| format!("from_end `{other}`: it does not touch an end of `{name}`"))?,
                }
            }
        };
        let (a, clamped) = if metric {
            frame.metres_from_end(from, (start * scale) as f32, (end * scale) as f32)
        } else {
            frame.fraction_from_end(from, (start * scale) as f32, (end * scale) as f32)
        };
        if clamped {
            return Err(if metric {
                format!(
                    "interval {start}–{end} {} is longer than `{name}` ({:.3} m)",
                    r.unit.as_deref().unwrap_or("m"),
                    frame.length()
                )
            } else {
                format!("interval {}–{} lies outside [0, 1]", start * scale, end * scale)
            });
        }
        along = Some(a);
    }
    let base = Region::Part { part: name.clone(), along };
    members.push(base);
    if let Some(near) = &r.near {
        let k = find(object, near, "near")?;
        let w = r.within.ok_or("`near` needs `within` (a distance)")?;
        if !(w.is_finite() && w >= 0.0) {
            return Err(format!("within {w}: a distance must be a finite number >= 0"));
        }
        let metres = if metric { w * scale } else { w };
        members.push(Region::Margin { around: Box::new(Region::part(object.part_name(k))), margin: metres as f32 });
    }
    match r.side.as_deref() {
        None => {}
        Some("outer") => members.push(Region::Surface { part: name.clone(), side: SurfaceSide::Outer }),
        Some("inner") => members.push(Region::Surface { part: name.clone(), side: SurfaceSide::Inner }),
        Some(s @ ("top" | "bottom")) => {
            let (lo, hi) = (frame.aabb.mins.z, frame.aabb.maxs.z);
            let mid = 0.5 * (lo + hi);
            let (z0, z1) = if s == "top" { (mid, hi) } else { (lo, mid) };
            members.push(z_slab(frames, z0, z1));
        }
        Some(other) => return Err(format!("unknown side `{other}` (expected outer, inner, top or bottom)")),
    }
    Ok(if members.len() == 1 { members.remove(0) } else { Region::Intersection { of: members } })
}

/// The end of `frame` nearer to part `k`'s centre.
fn nearest_end(frame: &super::parts::PartFrame, frames: &PartFrames, k: usize) -> Option<End> {
    let other = frames.by_index(k)?;
    let i = super::parts::axis_index(frame.axis);
    let c = other.aabb.center()[i];
    let (lo, hi) = frame.range(frame.axis);
    Some(if (c - lo).abs() <= (c - hi).abs() { End::Min } else { End::Max })
}

/// The object's slab `z ∈ [z0, z1]` as a box region.
pub(crate) fn z_slab(frames: &PartFrames, z0: f32, z1: f32) -> Region {
    let a = frames.object_aabb.loosened(1e-3);
    let c = a.center();
    let h = a.half_extents();
    Region::Box { centre: [c.x, c.y, 0.5 * (z0 + z1)], half_extents: [h.x, h.y, (0.5 * (z1 - z0)).max(1e-6)] }
}

use parry3d::bounding_volume::BoundingVolume as _;

fn resolve_rule(r: &RuleRef, object: &ObjectModel) -> Result<GeometricRule, String> {
    let value = |default: f64| -> Result<f32, String> {
        let v = r.value.unwrap_or(default);
        if !(v.is_finite() && v >= 0.0) {
            return Err(format!("value {v} must be a finite number >= 0"));
        }
        Ok(v as f32)
    };
    Ok(match r.code.as_str() {
        "approach_cone" => {
            let deg = value(60.0)?;
            if deg > 180.0 {
                return Err(format!("approach_cone: {deg}° is more than 180°"));
            }
            GeometricRule::ApproachCone { axis: [0.0, 0.0, -1.0], max_angle_deg: deg }
        }
        "no_approach_from_below" => GeometricRule::NoApproachFromBelow { max_up: 0.0 },
        "centre_inside_body" => GeometricRule::CentreInsideBody,
        "away_from_edges" => GeometricRule::AwayFromEdges { min_distance: value(0.005)? },
        "min_centre_height" => GeometricRule::MinCentreHeight { height: value(0.01)? },
        "contacts_not_on" => {
            let p = r.part.as_deref().ok_or("contacts_not_on needs `part`")?;
            let k = find(object, p, "part")?;
            GeometricRule::ContactsNotOn { part: object.part_name(k).to_owned() }
        }
        other => return Err(format!("unknown rule code `{other}` (expected one of {})", RULE_CODES.join(", "))),
    })
}
