//! The VLM's reply: the paper's five fields as free text, and a tolerant parser.
//!
//! Accepted shapes (case-insensitive keys; `-`/`*` bullets, `**bold**` keys and a surrounding
//! markdown fence are ignored; a value may continue on following lines until the next key):
//!
//! ```text
//! preferred_grasp_region: the middle-to-rear part of the straight handle
//! forbidden_grasp_region: the hook tip, the curved hook and the hook-root transition
//! optional_buffer_region: 2 cm of handle next to the hook root
//! geometric_rule: approach from above; do not grasp from below
//! explanation: the hook must stay free to engage the cube
//! ```
//!
//! or the same keys in a JSON object (optionally with a `grounded` member, see
//! [`super::GroundedPrior`]).

use serde::{Deserialize, Serialize};

use crate::error::{Error, Location, Result};

/// The five fields of the paper's task-prior reply, as text.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct PriorText {
    /// Which region should be grasped.
    pub preferred_grasp_region: String,
    /// Which region must not be grasped.
    pub forbidden_grasp_region: String,
    /// A margin region between them (may be empty).
    #[serde(default)]
    pub optional_buffer_region: String,
    /// Geometric constraints (approach direction, avoid bottom/corners, …).
    #[serde(default)]
    pub geometric_rule: String,
    /// Why.
    #[serde(default)]
    pub explanation: String,
}

/// The field names, in the paper's order.
pub const FIELDS: [&str; 5] =
    ["preferred_grasp_region", "forbidden_grasp_region", "optional_buffer_region", "geometric_rule", "explanation"];

/// A parsed reply: the text, a grounded form if the reply carried one, and warnings about
/// fields that were missing and filled with a documented default.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ParsedReply {
    /// The five fields.
    pub text: PriorText,
    /// A machine-readable prior carried by the reply (JSON replies only).
    pub grounded: Option<super::GroundedPrior>,
    /// The structured block ([`super::StructuredAnswer`]): JSON members `regions` / `rules`
    /// of a JSON reply, or a fenced JSON block after the `key: value` lines.
    pub structured: Option<super::StructuredAnswer>,
    /// Non-fatal problems.
    pub warnings: Vec<String>,
}

/// Parses a VLM reply. `preferred_grasp_region` and `forbidden_grasp_region` are required (the
/// value may be `none`); a missing buffer, rule or explanation is a warning and becomes empty.
///
/// ```
/// let r = gtpfa::prior::parse_reply("```\npreferred_grasp_region: handle\nforbidden_grasp_region: hook\n```").unwrap();
/// assert_eq!(r.text.forbidden_grasp_region, "hook");
/// assert_eq!(r.warnings.len(), 3);
/// let e = gtpfa::prior::parse_reply("preferred_grasp_region: handle").unwrap_err();
/// assert!(e.to_string().contains("forbidden_grasp_region"));
/// ```
pub fn parse_reply(reply: &str) -> Result<ParsedReply> {
    let body = strip_fence(crate::io::strip_bom(reply).trim());
    if body.trim_start().starts_with('{') {
        return parse_json(body);
    }
    let (body, block) = split_json_block(body);
    let mut values: [Option<String>; 5] = Default::default();
    let mut twice: Vec<&str> = Vec::new();
    let mut current: Option<usize> = None;
    for line in body.lines().flat_map(split_keys) {
        let line = line.as_str();
        if let Some((k, v, alias)) = key_value(line)
            && let Some(i) = FIELDS.iter().position(|f| *f == k)
            // ("Rule: …" inside a field already given is its text)
            && !(alias && values[i].is_some())
        {
            // A reply that drafts its answer and then gives it again: the last one counts.
            if values[i].is_some() {
                twice.push(FIELDS[i]);
            }
            values[i] = Some(v.to_owned());
            current = Some(i);
            continue;
        }
        let t = line.trim();
        if t.is_empty() || t.starts_with("```") {
            continue;
        }
        if let Some(i) = current {
            let v = values[i].get_or_insert_with(String::new);
            // A list under the key ("- the head"): items, kept apart.
            let item = t.strip_prefix(['-', '*', '•']).filter(|r| r.starts_with(' ')).map(str::trim);
            if !v.is_empty() {
                v.push_str(if item.is_some() { "; " } else { " " });
            }
            v.push_str(clean(item.unwrap_or(t)));
        }
    }
    // Prose, then the answer as JSON (fenced or not): the JSON is the reply.
    if values[0].is_none() && values[1].is_none() {
        let json = block.or_else(|| {
            let (a, b) = (body.find('{')?, body.rfind('}')?);
            (a < b).then(|| &body[a..=b])
        });
        if let Some(Ok(parsed)) = json.map(parse_json) {
            return Ok(parsed);
        }
    }
    let mut warnings = Vec::new();
    let structured = match block {
        Some(json) => structured_from_json(json, &mut warnings),
        None => None,
    };
    let mut parsed = finish(values, None)?;
    parsed.structured = structured;
    parsed.warnings.extend(warnings);
    for f in twice {
        parsed.warnings.push(format!("`{f}` appears more than once in the reply; the last one is used"));
    }
    Ok(parsed)
}

/// Splits off a fenced JSON block (```` ```json ```` … ```` ``` ````) that follows the `key:
/// value` lines: the text before it and the block's contents.
fn split_json_block(body: &str) -> (&str, Option<&str>) {
    let Some(start) = body.find("```json").or_else(|| body.find("```JSON")) else { return (body, None) };
    let rest = &body[start + 7..];
    let end = rest.find("```").unwrap_or(rest.len());
    (&body[..start], Some(rest[..end].trim()))
}

/// The structured block of a JSON value (an object with `regions` / `rules`); problems are
/// warnings (the text still counts).
fn structured_from_json(json: &str, warnings: &mut Vec<String>) -> Option<super::StructuredAnswer> {
    let v: serde_json::Value = match serde_json::from_str(json) {
        Ok(v) => v,
        Err(e) => {
            warnings.push(format!("the reply's JSON block does not parse ({e}); the text fields are used"));
            return None;
        }
    };
    structured_from_value(&v, warnings)
}

fn structured_from_value(v: &serde_json::Value, warnings: &mut Vec<String>) -> Option<super::StructuredAnswer> {
    let obj = v.as_object()?;
    if !super::STRUCTURED_KEYS.iter().any(|k| obj.contains_key(*k)) {
        return None;
    }
    let mut answer = super::StructuredAnswer::default();
    if let Some(r) = obj.get("regions").filter(|r| !r.is_null()) {
        match serde_json::from_value::<super::StructuredRegions>(r.clone()) {
            Ok(x) => answer.regions = x,
            Err(e) => {
                warnings.push(format!("structured answer: `regions` is not usable ({e}); the text fields are used"))
            }
        }
    }
    if let Some(r) = obj.get("rules").filter(|r| !r.is_null()) {
        match serde_json::from_value::<Vec<super::RuleRef>>(r.clone()) {
            Ok(x) => answer.rules = x,
            Err(e) => {
                warnings.push(format!("structured answer: `rules` is not usable ({e}); geometric_rule's text is used"))
            }
        }
    }
    Some(answer)
}

fn parse_json(body: &str) -> Result<ParsedReply> {
    let mut v: serde_json::Value = serde_json::from_str(body).map_err(|e| Error::parse("JSON", e))?;
    // `{"task_prior": {"preferred_grasp_region": …}}`: the one member that holds the fields.
    if let Some(obj) = v.as_object()
        && !obj.contains_key(FIELDS[0])
        && obj.len() == 1
        && let Some(inner) = obj.values().next().filter(|x| x.get(FIELDS[0]).is_some())
    {
        v = inner.clone();
    }
    let obj = v.as_object().ok_or_else(|| Error::parse("JSON", "the reply is not a JSON object"))?;
    let mut values: [Option<String>; 5] = Default::default();
    for (i, f) in FIELDS.iter().enumerate() {
        if let Some(x) = obj.get(*f) {
            values[i] = Some(match x {
                serde_json::Value::String(s) => s.clone(),
                serde_json::Value::Null => String::new(),
                other => other.to_string(),
            });
        }
    }
    let mut extra = Vec::new();
    for k in obj.keys() {
        if !FIELDS.contains(&k.as_str()) && !super::STRUCTURED_KEYS.contains(&k.as_str()) && k != "grounded" {
            extra.push(format!("the reply has an unknown member `{k}`; ignored"));
        }
    }
    let structured = structured_from_value(&v, &mut extra);
    let grounded = match obj.get("grounded") {
        Some(g) => Some(
            serde_json::from_value(g.clone())
                .map_err(|e| Error::invalid(field_loc("grounded"), format!("grounded prior: {e}")))?,
        ),
        None => None,
    };
    let mut parsed = finish(values, grounded)?;
    parsed.structured = structured;
    parsed.warnings.extend(extra);
    Ok(parsed)
}

fn finish(values: [Option<String>; 5], grounded: Option<super::GroundedPrior>) -> Result<ParsedReply> {
    let mut warnings = Vec::new();
    for required in [0, 1] {
        if values[required].is_none() {
            return Err(Error::invalid(
                field_loc(FIELDS[required]),
                format!("the reply has no `{}` field (expected `{}: …`)", FIELDS[required], FIELDS[required]),
            ));
        }
    }
    for optional in [2, 3, 4] {
        if values[optional].is_none() {
            warnings.push(format!("reply has no `{}`; treated as empty", FIELDS[optional]));
        }
    }
    let [a, b, c, d, e] = values.map(|v| v.map(|s| clean(&s).to_owned()).unwrap_or_default());
    Ok(ParsedReply {
        text: PriorText {
            preferred_grasp_region: a,
            forbidden_grasp_region: b,
            optional_buffer_region: c,
            geometric_rule: d,
            explanation: e,
        },
        grounded,
        structured: None,
        warnings,
    })
}

fn field_loc(f: &str) -> Location {
    Location { row: None, field: Some(f.into()) }
}

/// Removes one surrounding markdown code fence, if any.
fn strip_fence(s: &str) -> &str {
    let Some(rest) = s.strip_prefix("```") else { return s };
    let rest = rest.split_once('\n').map_or("", |(_, r)| r);
    rest.trim_end().strip_suffix("```").unwrap_or(rest)
}

/// One line of a reply as `key: value` lines: a Markdown table row (`| key | value |`) becomes
/// `key: value`, and a line holding several fields (`preferred_grasp_region: a; forbidden_grasp_region:
/// b`) is split before each field's name.
fn split_keys(line: &str) -> Vec<String> {
    let t = line.trim();
    if t.starts_with('|') {
        let cells: Vec<&str> = t.trim_matches('|').split('|').map(str::trim).collect();
        if let [k, v, ..] = cells.as_slice()
            && key_value(&format!("{k}:")).is_some_and(|(k, _, _)| FIELDS.contains(&k.as_str()))
        {
            return vec![format!("{k}: {v}")];
        }
        return vec![line.to_owned()];
    }
    let lower = line.to_ascii_lowercase();
    let mut cuts: Vec<usize> =
        FIELDS.iter().flat_map(|f| lower.match_indices(&format!("{f}:")).map(|(i, _)| i).collect::<Vec<_>>()).collect();
    if cuts.is_empty() {
        return vec![line.to_owned()];
    }
    cuts.sort_unstable();
    let mut out = Vec::new();
    let mut start = 0;
    for c in cuts {
        // (only after some words: "- **preferred_grasp_region:**", "2. forbidden…" are one key)
        if line[start..c].chars().any(char::is_alphabetic) {
            out.push(line[start..c].trim_end().trim_end_matches([';', ',', '|']).to_owned());
            start = c;
        }
    }
    out.push(line[start..].to_owned());
    out
}

/// `key: value` with the key normalised (lowercase; bullets, list numbers, bold, backticks and
/// spaces removed; short names such as `forbidden` or `geometric rules` taken for the field,
/// with `true`).
fn key_value(line: &str) -> Option<(String, &str, bool)> {
    let (k, v) = match line.split_once(':') {
        Some(kv) => kv,
        // "**Preferred grasp region** – the handle", "forbidden = the head": only for a field's name.
        None => {
            let kv = [" – ", " — ", " - ", " = ", "="].iter().find_map(|sep| line.split_once(sep))?;
            let (key, _, _) = key_value(&format!("{}:", kv.0))?;
            if !FIELDS.contains(&key.as_str()) {
                return None;
            }
            kv
        }
    };
    let k = k.trim().trim_start_matches(['-', '*', '#', '>', '•', ' ']);
    // "1. preferred_grasp_region", "2) forbidden…"
    let k = k.trim_start_matches(|c: char| c.is_ascii_digit());
    let k = k.strip_prefix(['.', ')']).unwrap_or(k);
    let key: String = k.trim().trim_matches(['*', '`', '"', '\'']).trim().to_ascii_lowercase().replace([' ', '-'], "_");
    if key.is_empty() || key.contains(|c: char| !(c.is_ascii_alphanumeric() || c == '_')) {
        return None;
    }
    let v = v.trim();
    Some(match field_alias(&key) {
        Some(f) => (f.to_owned(), v, true),
        None => (key, v, false),
    })
}

/// The field a short or varied key names ("forbidden", "buffer_region", "geometric_rules").
fn field_alias(key: &str) -> Option<&'static str> {
    Some(match key {
        "preferred" | "preferred_region" | "preferred_grasp" | "preferred_regions" | "preferred_grasp_regions" => {
            FIELDS[0]
        }
        "forbidden" | "forbidden_region" | "forbidden_grasp" | "forbidden_regions" | "forbidden_grasp_regions" => {
            FIELDS[1]
        }
        "buffer" | "buffer_region" | "optional_buffer" | "buffer_regions" | "optional_buffer_regions" => FIELDS[2],
        "geometric_rules" | "rule" | "rules" | "geometric_constraint" | "geometric_constraints" => FIELDS[3],
        "reasoning" | "rationale" | "explanations" => FIELDS[4],
        _ => return None,
    })
}

fn clean(s: &str) -> &str {
    s.trim().trim_matches('*').trim().trim_matches('"').trim()
}

/// Whether a field's value means "nothing" (`none`, `n/a`, `-`, empty).
pub fn is_none_value(s: &str) -> bool {
    let t = s.trim().trim_end_matches('.').to_ascii_lowercase();
    matches!(t.as_str(), "" | "none" | "n/a" | "na" | "-" | "nothing" | "no" | "null")
}
