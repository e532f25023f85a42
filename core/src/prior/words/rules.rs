//! The geometric_rule field read as rules, clause by clause, with negation.
//!
//! | words | rule |
//! |---|---|
//! | from above, top-down, vertical approach (alone, not "or from the side") | approach cone of 60° (or the angle given) around straight down |
//! | not from below, bottom, underneath, beneath, upward | no approach from below |
//! | corner, edge (with a distance or 5 mm) | contacts away from edges |
//! | main body, off the object, outside, centred on the object | grasp centre inside the body |
//! | table (with a height or 1 cm) | grasp centre above the table |
//! | do not touch X, no contact on X, keep X free, keep the contacts off X (X a part) | no contact on X |

use super::super::grounding::{FieldGrounding, Phrase};
use super::super::region::GeometricRule;
use super::super::reply::is_none_value;
use super::lexicon::{Lexicon, Referent};
use super::tokens::{Tok, tokenize};
use crate::object::ObjectModel;

/// Grounds the geometric_rule field.
pub fn ground_rules(text: &str, object: &ObjectModel, warnings: &mut Vec<String>) -> FieldGrounding {
    let mut fg = FieldGrounding { field: "rules".into(), source: "text".into(), ..Default::default() };
    if is_none_value(text) {
        return fg;
    }
    let tokens = tokenize(text);
    let lexicon = Lexicon::new(object);
    // Clauses at separators only: "from the side or from above" is one clause.
    let mut clauses = Vec::new();
    let mut start = 0;
    for (i, t) in tokens.iter().enumerate() {
        // ("contacts_not_on: hook" is one rule)
        let cut = matches!(t.tok, Tok::Sep(c) if c != ':')
            || t.is("but")
            || t.is("and")
                && tokens
                    .get(i + 1)
                    .is_some_and(|n| n.is("do") || n.is("never") || n.is("not") || n.is("avoid") || n.is("keep"));
        if cut {
            if i > start {
                clauses.push((start, i));
            }
            start = i + 1;
        }
    }
    if start < tokens.len() {
        clauses.push((start, tokens.len()));
    }
    let push = |fg: &mut FieldGrounding, words: &str, rule: GeometricRule| {
        if !fg.phrases.iter().any(|p| p.rule.as_ref().is_some_and(|r| r.code() == rule.code())) {
            fg.phrases.push(Phrase {
                words: words.to_owned(),
                region: None,
                grounded_as: describe(&rule),
                rule: Some(rule),
            });
        }
    };
    for (a, b) in clauses {
        let c = &tokens[a..b];
        let words = text[c[0].span.0..c[b - a - 1].span.1].trim();
        let has = |w: &str| c.iter().any(|t| t.is(w));
        let seq = |ws: &[&str]| c.windows(ws.len()).any(|win| win.iter().zip(ws).all(|(t, w)| t.is(w)));
        let negated = ["not", "never", "no", "avoid", "without", "dont", "cannot", "cant", "mustnt", "shouldnt", "nothing"]
                .iter()
                .any(|w| has(w))
                // "keep the contacts off the lens", "stay away from the bristles", "keep the head free".
                || (has("keep") || has("stay") || has("stays") || has("remain"))
                    && (has("off") || has("away") || has("free") || has("clear") || has("untouched"))
                    && !seq(&["off", "the", "object"]);
        let length = c.iter().find_map(|t| if let Tok::Len(d) = t.tok { Some(d) } else { None });
        let degrees = c.windows(2).find_map(|w| match (&w[0].tok, w[1].word()) {
            (Tok::Num(v), Some("degree" | "degrees" | "deg")) => Some(*v),
            _ => None,
        });
        let mut matched = false;
        let below = has("below")
            || has("bottom")
            || has("underneath")
            || has("beneath")
            || has("upward")
            || has("upwards")
            || seq(&["from", "under"]);
        let upper_side = seq(&["upper", "side"]) || seq(&["top", "side"]);
        let above_table =
            seq(&["above", "the", "table"]) || seq(&["above", "table"]) || seq(&["above", "the", "ground"]);
        let above = !upper_side && has("above") && !above_table
            || seq(&["top", "down"])
            || has("topdown")
            || seq(&["from", "the", "top"])
            || has("vertical")
            || has("vertically")
            || has("overhead")
            // "within 30 degrees of straight down"
            || seq(&["straight", "down"])
            || seq(&["straight", "downwards"]);
        let side =
            !upper_side && has("side") || has("sideways") || has("horizontal") || has("horizontally") || has("lateral");
        if below && (negated || !above) || upper_side {
            push(&mut fg, words, GeometricRule::NoApproachFromBelow { max_up: 0.0 });
            matched = true;
        }
        if above && !side && !negated {
            let deg = degrees.filter(|d| *d > 0.0 && *d <= 90.0).unwrap_or(60.0);
            push(&mut fg, words, GeometricRule::ApproachCone { axis: [0.0, 0.0, -1.0], max_angle_deg: deg });
            matched = true;
        } else if above && side && !below {
            // "from the side or from above": only not from below.
            push(&mut fg, words, GeometricRule::NoApproachFromBelow { max_up: 0.0 });
            matched = true;
        } else if above && negated && !below {
            warnings.push(format!("geometric_rule: '{words}': no rule forbids approaching from above; ignored"));
            matched = true;
        }
        if has("corner") || has("corners") || has("edge") || has("edges") {
            push(&mut fg, words, GeometricRule::AwayFromEdges { min_distance: length.unwrap_or(0.005) });
            matched = true;
        }
        let centre_in = (has("centre") || has("center")) && (has("inside") || has("within") || has("in"));
        if centre_in
            || seq(&["main", "body"])
            || seq(&["off", "the", "object"])
            || seq(&["off", "object"])
            || (has("outside") && !has("table"))
            || has("centred")
            || has("centered")
            // "centre the grasp on the bottle's axis"
            || seq(&["centre", "the"])
            || seq(&["center", "the"])
        {
            push(&mut fg, words, GeometricRule::CentreInsideBody);
            matched = true;
        }
        // "above the table", "clear of the table", "2 cm off the table" (not "through the
        // table": the geometry checks keep fingers out of the table already).
        let table = has("table") || has("ground") || has("floor");
        let height_words =
            has("above") || has("clear") || has("off") || has("height") || has("high") || length.is_some();
        if table && height_words {
            push(&mut fg, words, GeometricRule::MinCentreHeight { height: length.unwrap_or(0.01) });
            matched = true;
        }
        // "do not touch the hook", "no contact with the rim": a part named with a negation.
        let edges = has("edge") || has("edges") || has("corner") || has("corners");
        if negated && !below && !above && !edges {
            for m in lexicon.mentions(c) {
                if let Referent::Part(k) = m.referent {
                    push(&mut fg, words, GeometricRule::ContactsNotOn { part: object.part_name(k).to_owned() });
                    matched = true;
                }
            }
        }
        let content = c.iter().any(|t| t.word().is_some_and(|w| w.len() > 3));
        if !matched && content {
            fg.unmatched.push(words.to_owned());
        }
    }
    fg
}

fn describe(r: &GeometricRule) -> String {
    match r {
        GeometricRule::ApproachCone { max_angle_deg, .. } => {
            format!("approach_cone ({max_angle_deg:.0}° around straight down)")
        }
        GeometricRule::AwayFromEdges { min_distance } => format!("away_from_edges ({:.0} mm)", min_distance * 1e3),
        GeometricRule::MinCentreHeight { height } => {
            format!("min_centre_height ({:.0} mm above the table)", height * 1e3)
        }
        GeometricRule::ContactsNotOn { part } => format!("contacts_not_on `{part}`"),
        other => other.code().to_owned(),
    }
}
