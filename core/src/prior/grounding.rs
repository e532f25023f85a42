//! Grounding a reply: which words (or structured entries) became which region, and the
//! grounded prior they make.
//!
//! [`ground_reply`] grounds each region field from the reply's structured block when it has
//! usable entries for that field (exact), else from the field's free text
//! ([`super::words`], a small grammar over tokens). Everything that is not taken as written is a
//! warning: words that ground to nothing, an ambiguous phrase (the reading that keeps the
//! forbidden region at least as large is taken), a structured entry that cannot be used, a
//! preferred region that overlaps a forbidden one (the forbidden region wins on the overlap).
//! Only a reply where *no* region field grounds to anything, although some field has text, is an
//! error; it lists the parts, aliases and marks.
//!
//! ```
//! use gtpfa::prior::{ground_reply, parse_reply};
//! let hammer = gtpfa::assets::object("l_tool").unwrap();
//! let reply = parse_reply("preferred_grasp_region: the rear half of the handle\nforbidden_grasp_region: the hook").unwrap();
//! let g = ground_reply(&reply, &hammer, &Default::default()).unwrap();
//! assert!(g.explain().contains("forbidden: part `hook` — 'the hook'"));
//! ```

use std::collections::BTreeMap;
use std::fmt::Write as _;

use serde::{Deserialize, Serialize};

use super::region::{GeometricRule, GroundedPrior, Region};
use super::reply::{ParsedReply, is_none_value};
use super::structured;
use crate::error::{Error, Location, Result};
use crate::object::ObjectModel;

/// One phrase of a field and the region it became.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Phrase {
    /// The words, as written (or the structured entry in compact words).
    pub words: String,
    /// The region (for rules: none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub region: Option<Region>,
    /// The rule (geometric_rule only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rule: Option<GeometricRule>,
    /// The region or rule in words with the object's geometry (`handle x ∈ [0.210, 0.240] m`).
    pub grounded_as: String,
}

/// How one field was grounded.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FieldGrounding {
    /// `preferred`, `forbidden`, `buffer` or `rules`.
    pub field: String,
    /// Where it came from: `text`, `structured` or `given` (a grounded form in the prior file).
    pub source: String,
    /// The phrases that grounded.
    pub phrases: Vec<Phrase>,
    /// Words that grounded to nothing.
    pub unmatched: Vec<String>,
}

/// A grounded reply: the prior, how each field was read, and the warnings.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Grounding {
    /// The grounded prior.
    pub prior: GroundedPrior,
    /// preferred, forbidden, buffer, rules.
    pub fields: Vec<FieldGrounding>,
    /// Everything not taken as written.
    pub warnings: Vec<String>,
}

/// The short names of the region fields, in the order of [`Grounding::fields`].
pub const FIELD_NAMES: [&str; 4] = ["preferred", "forbidden", "buffer", "rules"];

impl Grounding {
    /// The grounding in words, a line per field:
    /// `forbidden: part \`head\` — 'the head'; handle x ∈ [0.210, 0.240] m — 'the first 3 cm of the handle next to the head'`.
    /// The CLI (`gtpfa filter --explain`) and the inspector show this text.
    pub fn explain(&self) -> String {
        explain_fields(&self.fields)
    }

    /// The explanation of a grounded form given as is (a prior file's `[grounded]` table); the
    /// words quoted are the reply's field, marked as given.
    pub fn given(prior: GroundedPrior, object: &ObjectModel, text: &super::PriorText) -> Self {
        let quote = |t: &str| {
            if is_none_value(t) { "(grounded form)".to_owned() } else { format!("{} (grounded form)", t.trim()) }
        };
        let words = [
            quote(&text.preferred_grasp_region),
            quote(&text.forbidden_grasp_region),
            quote(&text.optional_buffer_region),
            quote(&text.geometric_rule),
        ];
        let mut fields = Vec::new();
        for ((name, list), words) in
            FIELD_NAMES.iter().zip([&prior.preferred, &prior.forbidden, &prior.buffer]).zip(&words)
        {
            fields.push(FieldGrounding {
                field: (*name).into(),
                source: "given".into(),
                phrases: list
                    .iter()
                    .map(|r| Phrase {
                        words: words.clone(),
                        region: Some(r.clone()),
                        rule: None,
                        grounded_as: r.describe_on(object),
                    })
                    .collect(),
                unmatched: vec![],
            });
        }
        if prior.buffer_margin > 0.0
            && let Some(buffer) = fields.get_mut(2)
        {
            buffer.phrases.push(Phrase {
                words: words[2].clone(),
                region: None,
                rule: None,
                grounded_as: format!("within {:.0} mm of a forbidden region", prior.buffer_margin * 1e3),
            });
        }
        fields.push(FieldGrounding {
            field: "rules".into(),
            source: "given".into(),
            phrases: prior
                .rules
                .iter()
                .map(|r| Phrase {
                    words: words[3].clone(),
                    region: None,
                    rule: Some(r.clone()),
                    grounded_as: r.code().into(),
                })
                .collect(),
            unmatched: vec![],
        });
        Self { prior, fields, warnings: vec![] }
    }
}

/// The text of [`Grounding::explain`] for fields.
pub fn explain_fields(fields: &[FieldGrounding]) -> String {
    let mut s = String::new();
    for f in fields {
        let _ = write!(s, "{}:", f.field);
        if f.phrases.is_empty() {
            s.push_str(" (nothing)");
        }
        for (i, p) in f.phrases.iter().enumerate() {
            let _ = write!(s, "{} {} — '{}'", if i == 0 { "" } else { ";" }, p.grounded_as, p.words);
        }
        for u in &f.unmatched {
            let _ = write!(s, "; (not grounded: '{u}')");
        }
        s.push('\n');
    }
    s
}

fn loc(field: &str) -> Location {
    Location { row: None, field: Some(field.into()) }
}

/// Grounds a parsed reply on `object`; `marks` resolve Set-of-Mark ids. See the
/// [module documentation](self).
pub fn ground_reply(reply: &ParsedReply, object: &ObjectModel, marks: &BTreeMap<u32, Region>) -> Result<Grounding> {
    let mut warnings = Vec::new();
    let (from_block, block_rules) = match &reply.structured {
        Some(block) => {
            let (lists, rules, rejected) = structured::resolve(block, object, marks);
            for r in rejected {
                warnings.push(format!("structured answer: {}: {} (entry left out)", r.at, r.why));
            }
            (Some(lists), Some(rules))
        }
        None => (None, None),
    };
    let t = &reply.text;
    let texts = [
        ("preferred_grasp_region", &t.preferred_grasp_region),
        ("forbidden_grasp_region", &t.forbidden_grasp_region),
        ("optional_buffer_region", &t.optional_buffer_region),
    ];
    let mut fields: Vec<FieldGrounding> = Vec::new();
    let mut by_field: [Option<FieldGrounding>; 3] = Default::default();
    let mut regions: [Vec<Region>; 3] = Default::default();
    // A field that names "the rest" or "everything else" is read after the others, whatever
    // their order in the reply ("preferred: the rest of the butt" after the forbidden and buffer
    // fields have said what they take).
    let rest_words = |v: &str| {
        let v = v.to_ascii_lowercase();
        ["the rest", "everything else", "anything else", "remaining", "remainder", "all other", "elsewhere"]
            .iter()
            .any(|w| v.contains(w))
    };
    let mut order: Vec<usize> = (0..3).filter(|&i| !rest_words(texts[i].1)).collect();
    order.extend((0..3).filter(|&i| rest_words(texts[i].1)));
    for i in order {
        let (field, value) = texts[i];
        let short = FIELD_NAMES[i];
        let block = from_block.as_ref().map(|l| &l[i]).filter(|l| !l.is_empty());
        let fg = match block {
            Some(list) => FieldGrounding {
                field: short.into(),
                source: "structured".into(),
                phrases: list
                    .iter()
                    .map(|(w, r)| Phrase {
                        words: w.clone(),
                        region: Some(r.clone()),
                        rule: None,
                        grounded_as: r.describe_on(object),
                    })
                    .collect(),
                unmatched: vec![],
            },
            None => {
                // "everything else", "the rest": other than what the fields read before name
                // (and "next to the forbidden zone": what they grounded to).
                let read = super::words::ground_field(field, value, object, marks, &regions, &mut warnings);
                if reply.structured.is_some() && !is_none_value(value) && !read.phrases.is_empty() {
                    // The block said nothing usable for this field; the words did.
                    warnings.push(format!("`{field}`: the structured answer has no usable entry; read from the text"));
                }
                read
            }
        };
        for u in &fg.unmatched {
            warnings.push(format!("`{field}`: '{u}' grounds to nothing; ignored"));
        }
        regions[i] = fg.phrases.iter().filter_map(|p| p.region.clone()).collect();
        by_field[i] = Some(fg);
    }
    fields.extend(by_field.into_iter().flatten());
    let rules_field = match block_rules.filter(|r| !r.is_empty()) {
        Some(rules) => FieldGrounding {
            field: "rules".into(),
            source: "structured".into(),
            phrases: rules
                .into_iter()
                .map(|(w, r)| Phrase {
                    words: format!("structured: {w}"),
                    grounded_as: r.code().into(),
                    region: None,
                    rule: Some(r),
                })
                .collect(),
            unmatched: vec![],
        },
        None => {
            let fg = super::words::ground_rules(&t.geometric_rule, object, &mut warnings);
            for u in &fg.unmatched {
                warnings.push(format!("`geometric_rule`: '{u}' matches no known rule; ignored"));
            }
            fg
        }
    };
    let rules: Vec<GeometricRule> = rules_field.phrases.iter().filter_map(|p| p.rule.clone()).collect();
    fields.push(rules_field);

    let any_text = texts.iter().any(|(_, v)| !is_none_value(v));
    if any_text && regions.iter().all(Vec::is_empty) {
        return Err(no_region_grounds(&fields, object, marks));
    }
    let [preferred, forbidden, buffer] = regions;
    for p in &preferred {
        if forbidden.contains(p) {
            warnings.push(format!(
                "{} is both preferred and forbidden: forbidden wins (it is not preferred)",
                p.describe_on(object)
            ));
        }
    }
    let prior = GroundedPrior { preferred, forbidden, buffer, rules, marks: marks.clone(), ..GroundedPrior::default() };
    Ok(Grounding { prior, fields, warnings })
}

fn no_region_grounds(fields: &[FieldGrounding], object: &ObjectModel, marks: &BTreeMap<u32, Region>) -> Error {
    let mut names = Vec::new();
    for (k, n) in object.parts().iter().enumerate() {
        let aliases = object.part_aliases(k);
        if aliases.is_empty() {
            names.push(format!("`{n}`"));
        } else {
            names.push(format!("`{n}` ({})", aliases.join(", ")));
        }
    }
    let unmatched: Vec<String> = fields.iter().flat_map(|f| f.unmatched.iter().map(|u| format!("'{u}'"))).collect();
    let marks: Vec<String> = marks.keys().map(|k| format!("mark {k}")).collect();
    Error::invalid(
        loc("preferred_grasp_region"),
        format!(
            "cannot ground the reply: no region field names anything on `{}`{}; its parts are {}{}",
            object.name,
            if unmatched.is_empty() { String::new() } else { format!(" (read: {})", unmatched.join(", ")) },
            names.join(", "),
            if marks.is_empty() { String::new() } else { format!(", and the marks are {}", marks.join(", ")) }
        ),
    )
}

/// Grounds the five fields' text alone (no structured block): the prior and the warnings.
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
    text: &super::PriorText,
    object: &ObjectModel,
    marks: &BTreeMap<u32, Region>,
) -> Result<(GroundedPrior, Vec<String>)> {
    let reply = ParsedReply { text: text.clone(), ..ParsedReply::default() };
    let g = ground_reply(&reply, object, marks)?;
    Ok((g.prior, g.warnings))
}
