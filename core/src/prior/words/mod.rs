//! Free text read as regions: a small grammar over tokens.
//!
//! A region field is split into **clauses** at `,` `;` `.`, `and`, `or`, `but`, `plus`,
//! `including`, `as well as` (not at the `and` of `between X and Y`). A clause is
//!
//! ```text
//! clause    := [negation] [quantity] [position] [side] subject [relation reference]… [relative]
//! subject   := part name | alias | distinctive word of a name ("root") | colour | the object
//! relation  := next to | near | nearest | closest to | adjacent to | just before | at | towards | from
//!            | within LENGTH of | more than LENGTH from | at least LENGTH from | between X and Y
//!            | away from | far from
//! quantity  := LENGTH (3 cm, 5 mm) | FRACTION (two thirds, 60 %, a quarter)  [first | last]
//! position  := front | rear | back | tip | end | middle | centre | middle-to-rear | top | upper | bottom | lower
//! side      := outer | outside | exterior | inner | inside | interior
//! negation  := not | except | other than | but not | excluding | apart from | away from | avoid | keep … free
//! relative  := where … | which … | that … (its parts are not subjects; its relations still count)
//! ```
//!
//! Lengths run along the subject's long axis from an end: the end that touches the reference
//! part ("the first 3 cm of the handle next to the head"), the front (towards the functional
//! parts) or the rear. `top`/`bottom` cut along the object's z. A bulky subject next to a part
//! beside it ("the wall of the body next to the handle") is the subject within a distance of
//! that part. A clause with a position but no subject takes the subject of the clause before
//! it (or after it, or the whole object). A negated clause is subtracted from the field's other
//! clauses; in the forbidden field, `avoid X`, `do not grasp X` and `keep X free` name what is
//! forbidden. Marks (`mark 3`, `#4`, `marks 2 and 5`) stand for their regions.
//!
//! Where a phrase could be read two ways, the reading that keeps the forbidden region at least as
//! large is taken, with a warning: a length with no end in the forbidden field is cut from both
//! ends; an unspecified `half` of a part forbids all of it.

mod lexicon;
mod parse;
mod resolve;
mod rules;
mod span;
mod tokens;

use std::collections::BTreeMap;

use lexicon::{Lexicon, Referent};
use parse::{Parsed, parse_clause, starts_exclusion};
use resolve::{resolve, subtract};
pub use rules::ground_rules;
use span::Subject;
use tokens::{Tok, Token, tokenize};

use super::grounding::{FieldGrounding, Phrase};
use super::parts::PartFrames;
use super::region::Region;
use super::reply::is_none_value;
use crate::object::ObjectModel;

/// Which region field a text is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Field {
    Preferred,
    Forbidden,
    Buffer,
}

/// Grounds one region field's free text.
pub fn ground_field(
    field: &str,
    value: &str,
    object: &ObjectModel,
    marks: &BTreeMap<u32, Region>,
    before: &[Vec<Region>],
    warnings: &mut Vec<String>,
) -> FieldGrounding {
    let (kind, short) = match field {
        "preferred_grasp_region" => (Field::Preferred, "preferred"),
        "forbidden_grasp_region" => (Field::Forbidden, "forbidden"),
        _ => (Field::Buffer, "buffer"),
    };
    let mut fg = FieldGrounding { field: short.into(), source: "text".into(), ..Default::default() };
    if is_none_value(value) {
        return fg;
    }
    let mut tokens = tokenize(value);
    if tokens.len() > tokens::MAX_TOKENS {
        tokens.truncate(tokens::MAX_TOKENS);
        warnings.push(format!("`{field}` is very long: only its first {} words were read", tokens::MAX_TOKENS));
    }
    let ctx = Ctx {
        object,
        frames: PartFrames::new(object),
        lexicon: Lexicon::new(object),
        field: kind,
        name: field,
        text: value,
        before,
    };
    // Marks first: their numbers are not quantities.
    for (id, words) in take_marks(value, &mut tokens) {
        if marks.contains_key(&id) {
            fg.phrases.push(phrase(object, words, Region::Mark { id }));
        } else {
            let known: Vec<String> = marks.keys().map(u32::to_string).collect();
            warnings.push(format!(
                "`{field}`: '{words}' names mark {id}, which is not in the mark table ({}); ignored",
                if known.is_empty() { "no marks".into() } else { known.join(", ") }
            ));
        }
    }
    let clauses = split_clauses(&tokens);
    let mut parsed: Vec<Parsed> = Vec::new();
    let mut spans: Vec<(usize, usize)> = Vec::new();
    let mut last_base: Option<Parsed> = None;
    // "The handle. More precisely, the part of it …", "the tail, especially its rearmost 5 cm":
    // the clause after the marker narrows the one before (outside the forbidden field, where
    // the larger reading stays).
    let mut narrow_next = false;
    for &Clause { start: a, end: b, after_comma, restating } in &clauses {
        let words_here: Vec<&str> = tokens[a..b].iter().filter_map(Token::word).collect();
        // "…, so the thumb can rest on top of the loop", "because it strikes": a reason.
        if !parsed.is_empty() && matches!(words_here.first(), Some(&("so" | "because" | "since" | "hence" | "thus"))) {
            fg.unmatched.push(value[tokens[a].span.0..tokens[b - 1].span.1].trim().to_owned());
            continue;
        }
        if kind != Field::Forbidden && !parsed.is_empty() && words_here.iter().all(|w| narrowing_marker(w)) {
            narrow_next = !words_here.is_empty();
            continue;
        }
        // A parenthesis without a part of its own restates the clause before:
        // "the far half of the blade (the end away from the handle)".
        // (inside a parenthesis that holds a list: "the pan (cooking surface, side wall and base)")
        let depth = tokens[..a].iter().fold(0i32, |d, t| match t.tok {
            Tok::Sep('(') => d + 1,
            Tok::Sep(')') => (d - 1).max(0),
            _ => d,
        });
        let in_parens = a > 0 && matches!(tokens[a - 1].tok, Tok::Sep('(')) || depth > 0;
        // ("before that" in the buffer field's first clause: what the field before named)
        let pronoun = parsed.iter().rev().find_map(|p: &Parsed| p.subjects.first().copied()).or_else(|| {
            before.iter().rposition(|r| !r.is_empty()).and_then(|k| u8::try_from(k).ok()).map(Referent::Field)
        });
        let prev_vertical = parsed.last().and_then(|p: &Parsed| p.vertical);
        let p = parse_clause(&ctx, &tokens[a..b], pronoun, prev_vertical);
        // "stay 3 cm clear of the head" in the buffer field: the band within that distance is
        // the buffer (what the fingers should keep out of), not what lies beyond it.
        let mut p = p;
        if kind == Field::Buffer
            && words_here.iter().any(|w| matches!(*w, "stay" | "keep" | "clear" | "away" | "avoid"))
        {
            for r in &mut p.rels {
                if let parse::Rel::Beyond(d, x) = *r {
                    *r = parse::Rel::Within(d, x);
                }
            }
        }
        let p = p;
        let marked = std::mem::take(&mut narrow_next)
            || kind != Field::Forbidden
                && words_here.iter().take(3).any(|w| narrowing_marker(w) && !matches!(*w, "more" | "in" | "best"));
        // "the blue grip near its middle — the central 6 cm": a measured stretch after a vague
        // one says it exactly.
        let restating = restating
            || a > 0
                && matches!(tokens[a - 1].tok, Tok::Sep('-'))
                && kind != Field::Forbidden
                && (p.subjects.is_empty() || parsed.last().is_some_and(|q| q.subjects.is_empty()))
                && p.measured()
                && parsed.last().is_some_and(|q| q.has_modifier() && !q.measured() && !q.negated)
            || marked
                && p.has_modifier()
                && !p.negated
                && parsed.last().is_some_and(|q| {
                    !q.negated && p.subjects.iter().all(|s| q.subjects.contains(s) || *s == Referent::Object)
                });
        // "the rear two thirds of the tail, i.e. the part farthest from the head": of a clause
        // and its restatement, the one that says how much is kept.
        // (after an exclusion the restatement says what is left: "everything except the handle
        // (i.e. the hoop, the neck and the blade)")
        let restating = restating && !parsed.last().is_some_and(|q| q.negated);
        if restating && !parsed.is_empty() {
            let prev = parsed.last().map(Parsed::measured).unwrap_or(false);
            if prev && !p.measured() {
                if let Some(last) = spans.last_mut() {
                    last.1 = b;
                }
                continue;
            }
            // "the bristle-free part of the handle, i.e. the back 8 cm": of the handle.
            let prev = parsed.pop();
            spans.pop();
            last_base = None;
            if p.subjects.is_empty()
                && let Some(prev) = prev
            {
                let mut p = p;
                p.subjects = prev.subjects;
                parsed.push(p);
                spans.push((a, b));
                continue;
            }
        }
        // "the outer wall of the body, on the side opposite the handle": a comma and no
        // subject of its own narrows the clause before.
        // A clause that starts with "the" names something new ("the hook, the tip"); one that
        // starts with a relation or a modifier narrows ("the grip, rear 70 %").
        if in_parens && p.subjects.is_empty() && !parsed.is_empty() && (p.negated || !p.has_modifier()) {
            continue;
        }
        // "x between 20 and 90 mm (the middle of the barrel)", "within 3 cm of the end (the plug
        // and the start of the barrel)": a gloss of a measured clause adds nothing.
        if in_parens
            && !p.negated
            && !p.measured()
            && p.rels.is_empty()
            && p.end_word.is_none()
            && p.direction.is_none()
            && parsed.last().is_some_and(Parsed::measured)
        {
            continue;
        }
        // "the middle 8 cm of the handle (the rubber sleeve)": the parenthesis names the same part.
        if in_parens
            && !p.negated
            && !p.has_modifier()
            && !p.subjects.is_empty()
            && parsed.last().is_some_and(|q| p.subjects.iter().all(|s| q.subjects.contains(s)))
        {
            continue;
        }
        // "the head (the striking face and claw)", "the blade - both faces and the edge": in the
        // forbidden field an aside that only names faces, sides or edges of it describes the
        // part; the whole part stays forbidden.
        if kind == Field::Forbidden
            && (in_parens
                || after_comma
                    && !tokens[a - 1].is("and")
                    && !tokens[a - 1].is("or")
                    && !starts_with_article(&tokens[a..b]))
            && p.subjects.is_empty()
            && !parsed.is_empty()
            && !p.measured()
            && p.end_word.is_none()
            && !p.middle
            && !p.tip
            && p.rels.is_empty()
            && p.direction.is_none()
            && p.axis_faces.is_none()
        {
            continue;
        }
        let same_subject = p.subjects.is_empty() || parsed.last().is_some_and(|q| q.subjects == p.subjects);
        // After "and"/"or" only a relation narrows ("the top and bottom faces" are two).
        let comma = a > 0 && matches!(tokens[a - 1].tok, Tok::Sep(',' | '(' | ')' | '-'));
        // "base included", "the tip as well": more of the same, not a narrowing.
        let adds = tokens[a..b].iter().any(|t| matches!(t.word(), Some("included" | "inclusive" | "too" | "also")))
            && !too_much(&tokens[a..b]);
        let narrows = !adds
            && (!p.rels.is_empty()
                || comma
                    && same_subject
                    && p.has_modifier()
                    && (in_parens || !starts_with_article(&tokens[a..b]) || refers_back(&tokens[a..b]))
                // "the wooden scales, the rear two thirds of the handle": the same part, now cut
                // (in the forbidden field both count).
                || comma
                    && kind != Field::Forbidden
                    && !p.subjects.is_empty()
                    && same_subject
                    && p.has_modifier()
                    && parsed.last().is_some_and(|q| !q.has_modifier())
                // "the grip end, the rear 8 cm": a stretch with no part of its own restates
                // the part before (in the forbidden field both count).
                || comma
                    && kind != Field::Forbidden
                    && p.subjects.is_empty()
                    && p.has_modifier()
                    && parsed.last().is_some_and(|q| !q.has_modifier() && !q.subjects.is_empty()));
        if after_comma
            && !p.negated
            && narrows
            && let Some(prev) = parsed.last_mut()
            && !prev.negated
            && (!prev.subjects.is_empty() || prev.has_modifier())
            && p.subjects.iter().all(|s| prev.subjects.contains(s))
        {
            // "the tail, top or sides": refinements joined by "or" are alternatives.
            if tokens[a - 1].is("or")
                && let Some(base) = last_base.clone()
            {
                let mut alt = base;
                alt.refine(p);
                parsed.push(alt);
                spans.push((a, b));
                continue;
            }
            last_base = Some(prev.clone());
            prev.refine(p);
            if let Some(last) = spans.last_mut() {
                last.1 = b;
            }
            continue;
        }
        last_base = None;
        let mut p = p;
        // "the butt end, rear 6 cm of the peg": a stretch of the whole object after a comma
        // restates the part before it (outside the forbidden field, where both count).
        if kind != Field::Forbidden
            && a > 0
            && matches!(tokens[a - 1].tok, Tok::Sep(',' | '-'))
            && !p.negated
            && p.subjects == [Referent::Object]
            && p.has_modifier()
            && let Some(prev) = parsed.last()
            && !prev.negated
            && !prev.has_modifier()
            && !prev.subjects.is_empty()
            && prev.subjects.iter().all(|s| matches!(s, Referent::Part(_)))
        {
            p.within = prev.subjects.clone();
            parsed.pop();
            let start = spans.pop().map_or(a, |s| s.0);
            parsed.push(p);
            spans.push((start, b));
            continue;
        }
        // "all of the marker but the lid": but = except.
        if a > 0
            && tokens[a - 1].is("but")
            && !p.negated
            && !p.has_modifier()
            && !p.subjects.is_empty()
            && parsed.last().is_some_and(|q| q.subjects == [Referent::Object] && !q.has_modifier() && !q.negated)
        {
            p.negated = true;
        }
        // "other than the cap and the neck": a bare name after an exclusion continues it (but
        // not "except the blade - the grip or the neck are both fine").
        if after_comma
            && !p.negated
            && !p.has_modifier()
            && !p.subjects.is_empty()
            && a > 0
            && !tokens[a - 1].is("but")
            && parsed.last().is_some_and(|q| q.negated)
            && !tokens[a..b].iter().any(|t| matches!(t.word(), Some("grasp" | "hold" | "grab" | "pick" | "use")))
            && !approves(&tokens[a..])
        {
            p.negated = true;
        }
        parsed.push(p);
        spans.push((a, b));
    }
    let clauses = spans;

    // "the top and bottom faces": the noun of the last one names the others too.
    for k in (0..parsed.len().saturating_sub(1)).rev() {
        if parsed[k + 1].face
            && parsed[k].subjects.is_empty()
            && (parsed[k].vertical.is_some() || parsed[k].direction.is_some())
        {
            parsed[k].face = true;
        }
    }
    let mut positives: Vec<(String, Vec<Region>)> = Vec::new();
    let mut exclusions: Vec<(String, Region)> = Vec::new();
    for (i, (c, p)) in clauses.iter().zip(&parsed).enumerate() {
        let words = value[tokens[c.0].span.0..tokens[c.1 - 1].span.1].trim().to_owned();
        // "the inside", "the outside" alone are the object's.
        let side_only = p.side.is_some() && p.rels.is_empty() && !p.middle && p.end_word.is_none() && p.frac.is_none();
        let mut p = p.clone();
        let subjects = if p.subjects.is_empty() && side_only {
            vec![Referent::Object]
        } else if p.subjects.is_empty() && p.has_modifier() {
            // "the outside of the body, base included": the base of that outside (but "the
            // inside of the mug, the underside" names a new thing).
            let (subjects, from) = inherited_subject(&parsed, i);
            if p.side.is_none()
                && !starts_with_article(&tokens[c.0..c.1])
                && let Some(k) = from
            {
                p.side = parsed[k].side;
            }
            subjects
        } else {
            p.subjects.clone()
        };
        let p = &p;
        // "Nothing needs to be forbidden", "which should stay untouched": remarks, not regions.
        let remark = tokens[c.0..c.1]
            .first()
            .and_then(Token::word)
            .is_some_and(|w| matches!(w, "nothing" | "none" | "no" | "which" | "that" | "this" | "these" | "where"));
        // "Holding it too close to the very end makes the grasp unstable": a reason, with no
        // extent of its own, outside the forbidden field.
        // "This ensures the head stays clear", "which keeps the peg balanced": a reason.
        let because = {
            let w: Vec<&str> = tokens[c.0..c.1].iter().filter_map(Token::word).take(2).collect();
            matches!(w.first(), Some(&("this" | "that" | "which" | "it" | "these" | "doing" | "so" | "they")))
                && matches!(
                    w.get(1),
                    Some(
                        &("ensures"
                            | "keeps"
                            | "means"
                            | "makes"
                            | "allows"
                            | "gives"
                            | "avoids"
                            | "prevents"
                            | "helps"
                            | "leaves"
                            | "lets"
                            | "guarantees"
                            | "reduces"
                            | "minimises"
                            | "minimizes"
                            | "provides"
                            | "maximises"
                            | "maximizes"
                            | "will"
                            | "would"
                            | "ensure"
                            | "keep"
                            | "avoid"
                            | "must"
                            | "should"
                            | "has"
                            | "have"
                            | "needs"
                            | "need"
                            | "sits"
                            | "can"
                            | "could"
                            | "touches"
                            | "goes"
                            | "gets"
                            | "rests"
                            | "stands")
                    )
                )
        };
        let reason = kind != Field::Forbidden && too_much(&tokens[c.0..c.1]) || because;
        if reason {
            fg.unmatched.push(words);
            continue;
        }
        if subjects.is_empty() && p.references().is_empty() && (!p.has_modifier() || remark) {
            if p.content_words && !remark {
                fg.unmatched.push(words);
            }
            continue;
        }
        let subjects = if subjects.is_empty() { vec![Referent::Object] } else { subjects };
        let mut regions = Vec::new();
        for s in subjects {
            let Some(subject) = Subject::new(s, object, &ctx.frames) else { continue };
            let (r, notes) = resolve(&ctx, p, &subject);
            for n in notes {
                warnings.push(format!("`{field}`: '{words}': {n}"));
            }
            regions.extend(r);
        }
        if !p.within.is_empty() {
            let mut inside: Vec<Region> = p.within.iter().map(|r| ctx.region_of(*r)).collect();
            let inside = if inside.len() == 1 { inside.remove(0) } else { Region::Union { of: inside } };
            regions = regions.into_iter().map(|r| Region::Intersection { of: vec![r, inside.clone()] }).collect();
        }
        // "everything else", "the rest of the head": without what the other fields name.
        if p.rest {
            regions = regions.into_iter().filter_map(|r| before.iter().flatten().try_fold(r, subtract)).collect();
        }
        if p.negated {
            // Excluding the whole object would leave nothing: a remark ("the fingers must not
            // reach the cube below"), not an exclusion.
            if p.subjects == [Referent::Object] && !p.has_modifier() {
                warnings.push(format!("`{field}`: '{words}' would exclude the whole object; ignored"));
                continue;
            }
            for r in regions {
                exclusions.push((words.clone(), r));
            }
            // "away from Y": also the part of the other clauses' subjects nearest Y.
            if p.away {
                for y in p.references() {
                    exclusions
                        .push((words.clone(), Region::Margin { around: Box::new(ctx.region_of(y)), margin: 0.0 }));
                }
            }
        } else {
            positives.push((words, regions));
        }
    }
    for (words, regions) in positives {
        for r in regions {
            let mut r = Some(r);
            for (_, x) in &exclusions {
                r = r.and_then(|r| subtract(r, x));
            }
            let Some(r) = r else { continue };
            if !fg.phrases.iter().any(|p| p.region.as_ref() == Some(&r)) {
                fg.phrases.push(phrase(object, words.clone(), r));
            }
        }
    }
    for (words, x) in exclusions {
        let grounded_as = format!("not {}", x.describe_on(object));
        fg.phrases.push(Phrase { words, region: None, rule: None, grounded_as });
    }
    fg
}

fn phrase(object: &ObjectModel, words: String, r: Region) -> Phrase {
    Phrase { words, grounded_as: r.describe_on(object), region: Some(r), rule: None }
}

/// What grounding one field needs.
struct Ctx<'a> {
    object: &'a ObjectModel,
    frames: PartFrames,
    lexicon: Lexicon,
    field: Field,
    name: &'a str,
    /// The field's text (for signs before axis letters).
    text: &'a str,
    /// What the fields before this one grounded to (preferred, forbidden).
    before: &'a [Vec<Region>],
}

impl Ctx<'_> {
    /// A referent's region: a part, the object, or another field's regions.
    fn region_of(&self, r: Referent) -> Region {
        match r {
            Referent::Field(f) => {
                let mut of: Vec<Region> = self.before.get(usize::from(f)).cloned().unwrap_or_default();
                if of.len() == 1 { of.remove(0) } else { Region::Union { of } }
            }
            _ => span::whole_region(self.object, r),
        }
    }
}

/// `mark 3`, `marks 2 and 5`, `#4`, `mark #2`: the ids and their words; their tokens become
/// separators.
fn take_marks(text: &str, tokens: &mut [Token]) -> Vec<(u32, String)> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < tokens.len() {
        let hash = matches!(tokens[i].tok, Tok::Num(_)) && text[..tokens[i].span.0].ends_with('#');
        let word = tokens[i].word().is_some_and(|w| matches!(w, "mark" | "marks" | "marked"));
        if !(hash || word) {
            i += 1;
            continue;
        }
        let start = i;
        let mut ids = Vec::new();
        let mut j = if hash { i } else { i + 1 };
        while j < tokens.len() {
            match &tokens[j].tok {
                Tok::Num(v) if *v >= 0.0 && v.fract() == 0.0 => ids.push((*v as u32, j)),
                Tok::Word(w)
                    if matches!(
                        w.as_str(),
                        "and" | "or" | "id" | "ids" | "number" | "numbers" | "grasp" | "grasps" | "no"
                    ) => {}
                Tok::Sep(',') => {}
                _ => break,
            }
            j += 1;
        }
        if ids.is_empty() {
            i += 1;
            continue;
        }
        let last = ids.last().map_or(j, |x| x.1);
        for (id, _) in &ids {
            out.push((
                *id,
                text[tokens[start].span.0.saturating_sub(usize::from(hash))..tokens[last].span.1].to_owned(),
            ));
        }
        for t in &mut tokens[start..=last] {
            t.tok = Tok::Sep(',');
        }
        i = last + 1;
    }
    out
}

/// Whether the sentence from here on says its parts are fine ("the grip or the neck are both
/// fine", "… is acceptable").
fn approves(tokens: &[Token]) -> bool {
    tokens
        .iter()
        .take_while(|t| !matches!(t.tok, Tok::Sep('.' | ';')))
        .any(|t| matches!(t.word(), Some("fine" | "ok" | "okay" | "acceptable" | "allowed" | "good" | "suitable")))
}

/// Words that say the words after them narrow what was said ("ideally", "more precisely").
fn narrowing_marker(w: &str) -> bool {
    matches!(
        w,
        "ideally"
            | "preferably"
            | "especially"
            | "particularly"
            | "specifically"
            | "precisely"
            | "more"
            | "in"
            | "particular"
            | "optimally"
            | "best"
            | "ideal"
    )
}

/// "too close", "too far up", "too near": a clause that says what goes wrong, not where.
fn too_much(tokens: &[Token]) -> bool {
    tokens.windows(2).any(|w| {
        w[0].is("too")
            && matches!(
                w[1].word(),
                Some(
                    "close"
                        | "near"
                        | "far"
                        | "high"
                        | "low"
                        | "much"
                        | "little"
                        | "tight"
                        | "loose"
                        | "short"
                        | "long"
                        | "deep"
                        | "shallow"
                        | "narrow"
                        | "wide"
                )
            )
    })
}

fn starts_with_article(tokens: &[Token]) -> bool {
    matches!(tokens.first().and_then(Token::word), Some("the" | "a" | "an" | "this" | "that"))
}

/// "the middle 5 cm of it", "its rear half": the clause speaks of what was named before.
fn refers_back(tokens: &[Token]) -> bool {
    tokens.first().is_some_and(|t| t.is("its") || t.is("their"))
        || tokens.windows(2).any(|w| w[0].is("of") && (w[1].is("it") || w[1].is("them")))
}

/// Whether the parenthesis opened at `open` stays in its clause: a short one ("(+x)", "(the
/// shaft)") or one that says how a length is measured ("(measured from the ring end)").
fn paren_stays(tokens: &[Token], open: usize) -> bool {
    let close = tokens[open..].iter().position(|t| matches!(t.tok, Tok::Sep(')'))).map_or(tokens.len(), |k| open + k);
    close - open <= 3 || parse::measuring_word(tokens.get(open + 1).and_then(Token::word))
}

/// The clauses of a field.
fn split_clauses(tokens: &[Token]) -> Vec<Clause> {
    let mut out = Vec::new();
    let mut start = 0;
    let mut open_between = false;
    let mut in_relative = false;
    let mut i = 0;
    let mut bracket = 0usize;
    while i < tokens.len() {
        let t = &tokens[i];
        let mut cut = 0; // tokens the separator takes
        // "x ∈ [0.05, 0.15] m": an interval, one clause.
        match t.tok {
            Tok::Sep('[') if matches!(tokens.get(i + 1).map(|t| &t.tok), Some(Tok::Num(_) | Tok::Len(_))) => {
                bracket += 1
            }
            Tok::Sep(']') if bracket > 0 => {
                bracket -= 1;
                i += 1;
                continue;
            }
            _ => {}
        }
        if bracket > 0 {
            i += 1;
            continue;
        }
        match &t.tok {
            // A short parenthesis stays in its clause ("the face towards the goal (+x)", "the rod
            // (shaft)"); a longer one is a clause of its own.
            Tok::Sep('(') if !paren_stays(tokens, i) => cut = 1,
            Tok::Sep('(') => {}
            Tok::Sep(')') => {
                let open = tokens[..i].iter().rposition(|t| matches!(t.tok, Tok::Sep('(')));
                if open.is_some_and(|o| !paren_stays(tokens, o)) {
                    cut = 1;
                }
            }
            // "from 2 cm to 10 cm, counting from the ring": how the length is measured; "the
            // midpoint, ±2 cm": around it.
            Tok::Sep(',')
                if parse::measuring_word(tokens.get(i + 1).and_then(Token::word))
                    || tokens.get(i + 1).is_some_and(|t| t.is("plusminus")) => {}
            Tok::Sep(_) => {
                cut = 1;
                in_relative = false;
            }
            Tok::Word(_) if i > start && starts_exclusion(tokens, i) => {
                // (an exclusion inside a clause starts a clause of its own)
                out.push((start, i));
                start = i;
            }
            // "centred where the red and blue halves meet": no clause starts inside a relative
            // clause.
            Tok::Word(w) if in_relative && matches!(w.as_str(), "and" | "or") => {}
            Tok::Word(w) => match w.as_str() {
                "where" | "which" | "whose" if i > start => in_relative = true,
                "between" => open_between = true,
                "and" if open_between => open_between = false,
                "but" if tokens.get(i + 1).is_some_and(|t| t.is("not")) => {}
                // "inside and out": one side word.
                "and"
                    if i > 0
                        && matches!(tokens[i - 1].word(), Some("inside" | "inner"))
                        && matches!(tokens.get(i + 1).and_then(Token::word), Some("out" | "outside" | "outer")) => {}
                // "above or below": one relation.
                "or" if i > 0
                    && matches!(tokens[i - 1].word(), Some("above" | "below"))
                    && matches!(tokens.get(i + 1).and_then(Token::word), Some("above" | "below")) => {}
                // "either side of the joint": a band, not a choice.
                "either"
                    if matches!(
                        tokens.get(i + 1).and_then(Token::word),
                        Some("side" | "sides" | "end" | "ends" | "way")
                    ) => {}
                "and" | "or" | "but" | "plus" | "nor" | "including" | "whereas" | "also" | "either" => cut = 1,
                "as" if tokens.get(i + 1).is_some_and(|t| t.is("well"))
                    && tokens.get(i + 2).is_some_and(|t| t.is("as")) =>
                {
                    cut = 3;
                }
                _ => {}
            },
            _ => {}
        }
        // "but not X": the `not` stays with X.
        if cut > 0 {
            if i > start {
                out.push((start, i));
            }
            start = i + cut;
            i += cut;
            continue;
        }
        i += 1;
    }
    if start < tokens.len() {
        out.push((start, tokens.len()));
    }
    // "near the red end, i.e. the outer half of the red side": what follows "i.e." restates.
    let restates = |a: usize| {
        let before: Vec<&str> = tokens[a.saturating_sub(5)..a].iter().filter_map(Token::word).collect();
        before.ends_with(&["i", "e"])
            || before.ends_with(&["ie"])
            || before.ends_with(&["namely"])
            || before.ends_with(&["that", "is"])
    };
    let out: Vec<(usize, usize)> = out
        .into_iter()
        .filter(|&(a, b)| {
            // The "i" and "e" of "i.e." and the "that is" are not clauses.
            let words: Vec<&str> = tokens[a..b].iter().filter_map(Token::word).collect();
            !matches!(words.as_slice(), ["i"] | ["e"] | ["ie"] | ["namely"] | ["that", "is"])
        })
        .collect();
    // "…, that is within 4 cm of the joint", "…, namely the rear half": a clause that starts
    // by restating the one before replaces it.
    let restating_lead = |a: usize, b: usize| -> usize {
        let w = |k: usize| if k < b { tokens[k].word() } else { None };
        if w(a) == Some("that") && w(a + 1) == Some("is") && w(a + 2) != Some("not") && a + 2 < b {
            2
        } else if matches!(w(a), Some("namely" | "meaning" | "ie")) && a + 1 < b {
            1
        } else if w(a) == Some("in") && w(a + 1) == Some("other") && w(a + 2) == Some("words") && a + 3 < b {
            3
        } else {
            0
        }
    };
    let mut merged: Vec<(usize, usize, bool)> = Vec::new();
    for (a, b) in out {
        let lead = restating_lead(a, b);
        let restating = (restates(a) || lead > 0) && !merged.is_empty();
        merged.push((a + lead, b, restating));
    }
    merged
        .into_iter()
        .map(|(a, b, restating)| {
            let sep = |k: usize| {
                matches!(tokens[k].tok, Tok::Sep(',' | '(' | ')' | '-'))
                    || tokens[k].is("but")
                    || tokens[k].is("and")
                    || tokens[k].is("or")
                    || tokens[k].is("nor")
            };
            Clause { start: a, end: b, after_comma: a > 0 && sep(a - 1), restating }
        })
        .collect()
}

/// A clause's token range.
#[derive(Clone, Copy, Debug)]
struct Clause {
    start: usize,
    end: usize,
    /// A comma (alone), `and`, `or`, `but`, `nor` stands before it.
    after_comma: bool,
    /// It restates the clause before ("…, i.e. the rear half", "…, that is within 4 cm of …").
    restating: bool,
}

/// The subject a clause without one takes: the clause before's, else the clause after's.
/// The subject a clause without one takes: the clause before's, else the clause after's (not
/// for "within 1 cm of the jaw; the ring end": a distance from a part alone is the object's);
/// with the index of that clause.
fn inherited_subject(parsed: &[Parsed], i: usize) -> (Vec<Referent>, Option<usize>) {
    if let Some(k) = parsed[..i].iter().rposition(|p| !p.subjects.is_empty() && !p.negated) {
        return (parsed[k].subjects.clone(), Some(k));
    }
    let p = &parsed[i];
    let distances_only = !p.rels.is_empty()
        && p.rels.iter().all(|r| matches!(r, parse::Rel::Within(..) | parse::Rel::Beyond(..)))
        && p.frac.is_none()
        && p.end_word.is_none()
        && !p.middle
        && p.vertical.is_none()
        && p.side.is_none();
    if distances_only {
        return (vec![], None);
    }
    if let Some(k) = parsed[i + 1..].iter().position(|p| !p.subjects.is_empty() && !p.negated) {
        return (parsed[i + 1 + k].subjects.clone(), Some(i + 1 + k));
    }
    (vec![], None)
}
