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
mod rules;
mod span;
mod tokens;

use std::collections::BTreeMap;

use lexicon::{Lexicon, Mention, Referent};
pub use rules::ground_rules;
use span::Subject;
use tokens::{Tok, Token, tokenize};

use super::grounding::{FieldGrounding, Phrase};
use super::parts::{End, PartFrames, axis_index};
use super::region::{Along, Region, SurfaceSide};
use super::reply::is_none_value;
use crate::object::{Axis, ObjectModel};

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
    let ctx = Ctx { object, frames: PartFrames::new(object), lexicon: Lexicon::new(object), field: kind, name: field };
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
    for c in &clauses {
        let pronoun = parsed.iter().rev().find_map(|p: &Parsed| p.subjects.first().copied());
        parsed.push(parse_clause(&ctx, &tokens[c.0..c.1], pronoun));
    }
    let mut positives: Vec<(String, Vec<Region>)> = Vec::new();
    let mut exclusions: Vec<(String, Region)> = Vec::new();
    for (i, (c, p)) in clauses.iter().zip(&parsed).enumerate() {
        let words = value[tokens[c.0].span.0..tokens[c.1 - 1].span.1].trim().to_owned();
        // "the inside", "the outside" alone are the object's.
        let side_only = p.side.is_some() && p.rels.is_empty() && !p.middle && p.end_word.is_none() && p.frac.is_none();
        let subjects = if p.subjects.is_empty() && side_only {
            vec![Referent::Object]
        } else if p.subjects.is_empty() && p.has_modifier() {
            inherited_subject(&parsed, i)
        } else {
            p.subjects.clone()
        };
        if subjects.is_empty() && p.references().is_empty() {
            if p.content_words {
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
        if p.negated {
            for r in regions {
                exclusions.push((words.clone(), r));
            }
            // "away from Y": also the part of the other clauses' subjects nearest Y.
            if p.away {
                for y in p.references() {
                    exclusions
                        .push((words.clone(), Region::Margin { around: Box::new(whole(object, y)), margin: 0.0 }));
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

fn whole(object: &ObjectModel, r: Referent) -> Region {
    match r {
        Referent::Part(k) => Region::part(object.part_name(k)),
        Referent::Object => Region::Union { of: object.parts().iter().map(|n| Region::part(n)).collect() },
    }
}

/// What grounding one field needs.
struct Ctx<'a> {
    object: &'a ObjectModel,
    frames: PartFrames,
    lexicon: Lexicon,
    field: Field,
    name: &'a str,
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

/// Token ranges of the clauses.
fn split_clauses(tokens: &[Token]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut start = 0;
    let mut open_between = false;
    let mut i = 0;
    while i < tokens.len() {
        let t = &tokens[i];
        let mut cut = 0; // tokens the separator takes
        match &t.tok {
            Tok::Sep(_) => cut = 1,
            Tok::Word(_) if i > start && starts_exclusion(tokens, i) => {
                out.push((start, i));
                start = i;
            }
            Tok::Word(w) => match w.as_str() {
                "between" => open_between = true,
                "and" if open_between => open_between = false,
                "but" if tokens.get(i + 1).is_some_and(|t| t.is("not")) => {}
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
    out
}

/// Whether an exclusion starts at `i` ("except", "other than", "but not", "excluding", …):
/// a clause of its own.
fn starts_exclusion(tokens: &[Token], i: usize) -> bool {
    EXCLUSIONS.iter().any(|h| seq(tokens, i, h))
}

const EXCLUSIONS: [&[&str]; 9] = [
    &["except"],
    &["excluding"],
    &["exclude"],
    &["other", "than"],
    &["apart", "from"],
    &["aside", "from"],
    &["but", "not"],
    &["rather", "than"],
    &["instead", "of"],
];

/// A relation to a reference.
#[derive(Clone, Debug, PartialEq)]
enum Rel {
    /// next to, near, nearest, at, towards, just before, from.
    Near(Referent),
    /// near/nearest the front, the rear, the end ("the 60 % nearest the end").
    NearEnd(EndWord),
    /// within LENGTH of.
    Within(f32, Referent),
    /// more than / at least LENGTH from.
    Beyond(f32, Referent),
    /// between X and Y.
    Between(Referent, Referent),
    /// away from, far from (inside a clause).
    Away(Referent),
    /// between the middle and X.
    MiddleTo(Referent),
}

/// Ends named by words.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum EndWord {
    Front,
    Rear,
    Both,
}

/// One clause, read.
#[derive(Clone, Debug, Default)]
struct Parsed {
    subjects: Vec<Referent>,
    rels: Vec<Rel>,
    /// A fraction of the length, or a length in metres.
    frac: Option<f32>,
    len: Option<f32>,
    first_last: bool,
    end_word: Option<EndWord>,
    tip: bool,
    middle: bool,
    middle_to: Option<EndWord>,
    /// "top" / "upper" (true) or "bottom" / "lower" (false), with "half" or not.
    vertical: Option<bool>,
    side: Option<SurfaceSide>,
    negated: bool,
    away: bool,
    content_words: bool,
}

impl Parsed {
    fn has_modifier(&self) -> bool {
        self.frac.is_some()
            || self.len.is_some()
            || self.end_word.is_some()
            || self.tip
            || self.middle
            || self.middle_to.is_some()
            || self.vertical.is_some()
            || self.side.is_some()
            || !self.rels.is_empty()
    }

    fn references(&self) -> Vec<Referent> {
        let mut out = Vec::new();
        for r in &self.rels {
            match r {
                Rel::Near(x) | Rel::Within(_, x) | Rel::Beyond(_, x) | Rel::Away(x) | Rel::MiddleTo(x) => out.push(*x),
                Rel::Between(a, b) => out.extend([*a, *b]),
                Rel::NearEnd(_) => {}
            }
        }
        out
    }
}

const STOP: [&str; 34] = [
    "the", "a", "an", "of", "its", "it", "their", "this", "that", "these", "those", "on", "in", "to", "with", "for",
    "is", "are", "be", "should", "must", "only", "any", "area", "region", "part", "portion", "section", "surface",
    "piece", "grasp", "hold", "please", "there",
];

/// Words that start a relative clause: the parts after them are not what the clause is about.
const RELATIVE: [&str; 10] = ["where", "which", "that", "whose", "who", "because", "since", "so", "when", "while"];

fn word_at(tokens: &[Token], i: usize) -> Option<&str> {
    tokens.get(i).and_then(Token::word)
}

fn seq(tokens: &[Token], i: usize, words: &[&str]) -> bool {
    words.iter().enumerate().all(|(j, w)| word_at(tokens, i + j) == Some(*w))
}

/// Reads one clause.
fn parse_clause(ctx: &Ctx<'_>, tokens: &[Token], pronoun: Option<Referent>) -> Parsed {
    let mentions = ctx.lexicon.mentions(tokens);
    let mut p = Parsed::default();
    let mut used = vec![false; mentions.len()];
    // The reference after a relation word: a mention within a few words, or "it"/"them"
    // standing for the clause before's subject.
    let mention_after = |from: usize, used: &mut Vec<bool>| -> Option<(usize, Referent)> {
        let found = mentions.iter().enumerate().find(|(_, m)| m.start >= from && m.start <= from + 4).map(|(k, m)| {
            used[k] = true;
            (m.end, m.referent)
        });
        found.or_else(|| {
            let j = (from..tokens.len().min(from + 2))
                .find(|&j| matches!(word_at(tokens, j), Some("it" | "them" | "this" | "those")))?;
            pronoun.map(|r| (j + 1, r))
        })
    };
    let mut relative_from = usize::MAX;
    let mut i = 0;
    while i < tokens.len() {
        let t = &tokens[i];
        match &t.tok {
            Tok::Len(d) => p.len = Some(*d),
            Tok::Frac(f) => p.frac = Some(*f),
            Tok::Num(_) | Tok::Sep(_) => {}
            Tok::Word(w) => {
                let w = w.as_str();
                if RELATIVE.contains(&w) && relative_from == usize::MAX && i > 0 {
                    relative_from = i;
                }
                // Negations.
                let neg_len = negation_at(ctx.field, tokens, i);
                if neg_len > 0 {
                    if seq(tokens, i, &["away", "from"]) || seq(tokens, i, &["far", "from"]) {
                        if i > 0 && mentions.iter().any(|m| m.end <= i) {
                            // "the handle away from the head": inside the clause.
                            if let Some((_, r)) = mention_after(i + 2, &mut used) {
                                p.rels.push(Rel::Away(r));
                            }
                            i += 2;
                            continue;
                        }
                        p.away = true;
                    }
                    p.negated = true;
                    i += neg_len;
                    continue;
                }
                if let Some((n, kind)) = relation_at(tokens, i) {
                    let after = i + n;
                    match kind {
                        RelKind::Near => {
                            if let Some(e) = end_word_after(tokens, after, &mentions) {
                                p.rels.push(Rel::NearEnd(e));
                            } else if let Some((_, r)) = mention_after(after, &mut used) {
                                p.rels.push(Rel::Near(r));
                            }
                        }
                        RelKind::Within | RelKind::Beyond => {
                            let d = tokens[i..tokens.len().min(after + 3)].iter().find_map(|t| match t.tok {
                                Tok::Len(d) => Some(d),
                                _ => None,
                            });
                            let skip = tokens[after..].iter().take(3).position(|t| matches!(t.tok, Tok::Len(_)));
                            let from = skip.map_or(after, |k| after + k + 1);
                            if let (Some(d), Some((end, r))) = (d, mention_after(from, &mut used)) {
                                p.rels.push(if kind == RelKind::Within {
                                    Rel::Within(d, r)
                                } else {
                                    Rel::Beyond(d, r)
                                });
                                i = end;
                                continue;
                            }
                        }
                        RelKind::Between => {
                            // "between the middle and the head": from the middle to that end.
                            let middle = (after..tokens.len().min(after + 2))
                                .any(|j| matches!(word_at(tokens, j), Some("middle" | "center" | "centre")));
                            if middle && let Some((end, r)) = mention_after(after + 2, &mut used) {
                                p.rels.push(Rel::MiddleTo(r));
                                i = end;
                                continue;
                            }
                            if let Some((end, a)) = mention_after(after, &mut used)
                                && let Some((_, b)) = mention_after(end, &mut used)
                            {
                                p.rels.push(Rel::Between(a, b));
                            }
                        }
                    }
                    i = after;
                    continue;
                }
                match w {
                    "first" | "last" => p.first_last = true,
                    "front" | "forward" | "far" | "distal" | "leading" => p.end_word = Some(EndWord::Front),
                    "rear" | "back" | "butt" | "proximal" => {
                        if seq(tokens, i.saturating_sub(2), &["middle", "to"]) {
                            p.middle_to = Some(EndWord::Rear);
                            p.middle = false;
                        } else {
                            p.end_word = Some(EndWord::Rear);
                        }
                    }
                    "end" if seq(tokens, i.saturating_sub(2), &["middle", "to"]) => {
                        p.middle_to = Some(EndWord::Front);
                        p.middle = false;
                    }
                    "ends" | "both" => p.end_word = Some(EndWord::Both),
                    "end" if p.end_word.is_none() => {
                        // "the end of X" is its front; "the X end" names an end by a part
                        // ("at the hook end"), handled as a relation.
                        if !mentions.iter().any(|m| m.end == i) {
                            p.end_word = Some(EndWord::Front);
                        }
                    }
                    "tip" | "tips" => p.tip = true,
                    "middle" | "center" | "centre" | "central" | "mid" | "midpoint" | "midsection" => {
                        if seq(tokens, i + 1, &["to"]) && matches!(word_at(tokens, i + 2), Some("rear" | "back")) {
                            p.middle_to = Some(EndWord::Rear);
                            i += 3;
                            continue;
                        }
                        if seq(tokens, i + 1, &["to"])
                            && matches!(word_at(tokens, i + 2), Some("front" | "end" | "tip"))
                        {
                            p.middle_to = Some(EndWord::Front);
                            i += 3;
                            continue;
                        }
                        p.middle = true;
                    }
                    "top" | "upper" | "uppermost" | "above" => p.vertical = Some(true),
                    "bottom" | "lower" | "lowest" | "underside" | "base" => {
                        if !mentions.iter().any(|m| m.start <= i && i < m.end) {
                            p.vertical = Some(false);
                        }
                    }
                    "outer" | "outside" | "exterior" | "external" | "outward" => p.side = Some(SurfaceSide::Outer),
                    "inner" | "inside" | "interior" | "internal" | "inward" => p.side = Some(SurfaceSide::Inner),
                    _ => {
                        if !STOP.contains(&w) && !mentions.iter().any(|m| m.start <= i && i < m.end) {
                            p.content_words = true;
                        }
                    }
                }
            }
        }
        i += 1;
    }
    for (k, m) in mentions.iter().enumerate() {
        if !used[k] && m.start < relative_from && !p.subjects.contains(&m.referent) {
            p.subjects.push(m.referent);
        }
    }
    // A part and the object named together ("the handle of the hammer"): the part.
    if p.subjects.len() > 1 {
        p.subjects.retain(|s| *s != Referent::Object);
    }
    if !p.subjects.is_empty() || !p.rels.is_empty() {
        p.content_words = true;
    }
    p
}

/// Tokens a negation takes at `i` (0: none). In the forbidden field, words that avoid
/// something ("avoid", "do not grasp", "keep … free") restate the field: no negation.
fn negation_at(field: Field, tokens: &[Token], i: usize) -> usize {
    for h in EXCLUSIONS {
        if seq(tokens, i, h) {
            return h.len();
        }
    }
    let verb = |j: usize| {
        matches!(
            word_at(tokens, j),
            Some(
                "grasp"
                    | "grab"
                    | "touch"
                    | "hold"
                    | "contact"
                    | "grip"
                    | "cover"
                    | "use"
                    | "pinch"
                    | "squeeze"
                    | "block"
            )
        )
    };
    let soft: [&[&str]; 12] = [
        &["away", "from"],
        &["far", "from"],
        &["stay", "away", "from"],
        &["keep", "away", "from"],
        &["avoid"],
        &["avoiding"],
        &["never"],
        &["without"],
        &["do", "not"],
        &["dont"],
        &["must", "not"],
        &["should", "not"],
    ];
    let mut n = 0;
    for s in soft {
        if seq(tokens, i, s) {
            n = s.len();
            break;
        }
    }
    if n == 0 && matches!(word_at(tokens, i), Some("not" | "no" | "mustnt" | "shouldnt" | "cannot" | "cant")) {
        n = 1;
    }
    if n == 0
        && word_at(tokens, i) == Some("keep")
        && tokens[i..].iter().any(|t| t.is("free") || t.is("clear") || t.is("open") || t.is("untouched"))
    {
        n = 1;
    }
    if n == 0 {
        return 0;
    }
    // A verb of grasping after the negation: "do not grasp X".
    let mut m = n;
    while verb(i + m) || word_at(tokens, i + m) == Some("be") {
        m += 1;
    }
    if field == Field::Forbidden {
        // "not the handle" excludes; "do not grasp the head", "avoid the head" restate.
        let bare = matches!(word_at(tokens, i), Some("not" | "no")) && m == n;
        return if bare { n } else { 0 };
    }
    m
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum RelKind {
    Near,
    Within,
    Beyond,
    Between,
}

/// A relation word at `i`: how many tokens it takes and its kind.
fn relation_at(tokens: &[Token], i: usize) -> Option<(usize, RelKind)> {
    let near: [&[&str]; 21] = [
        &["next", "to"],
        &["closest", "to"],
        &["close", "to"],
        &["closer", "to"],
        &["nearest", "to"],
        &["nearest"],
        &["nearer", "to"],
        &["nearer"],
        &["near", "to"],
        &["near"],
        &["adjacent", "to"],
        &["right", "before"],
        &["just", "before"],
        &["before"],
        &["beside"],
        &["towards"],
        &["toward"],
        &["leading", "to"],
        &["bordering"],
        &["at"],
        &["from"],
    ];
    if seq(tokens, i, &["between"]) {
        return Some((1, RelKind::Between));
    }
    if seq(tokens, i, &["within"]) || seq(tokens, i, &["up", "to"]) {
        return Some((if seq(tokens, i, &["up", "to"]) { 2 } else { 1 }, RelKind::Within));
    }
    for b in [&["more", "than"][..], &["at", "least"], &["further", "than"], &["farther", "than"], &["over"]] {
        if seq(tokens, i, b) && matches!(tokens.get(i + b.len()).map(|t| &t.tok), Some(Tok::Len(_))) {
            return Some((b.len(), RelKind::Beyond));
        }
    }
    // "3 cm from X" / "5 mm away from X": a length then from.
    if matches!(tokens.get(i).map(|t| &t.tok), Some(Tok::Len(_))) {
        if seq(tokens, i + 1, &["away", "from"]) {
            return Some((3, RelKind::Beyond));
        }
        if seq(tokens, i + 1, &["of"]) && i > 0 && word_at(tokens, i - 1) == Some("within") {
            return None;
        }
    }
    for n in near {
        if seq(tokens, i, n) {
            return Some((n.len(), RelKind::Near));
        }
    }
    None
}

/// An end named after a nearness word: "nearest the end", "towards the front".
fn end_word_after(tokens: &[Token], from: usize, mentions: &[Mention]) -> Option<EndWord> {
    for j in from..tokens.len().min(from + 3) {
        if mentions.iter().any(|m| m.start == j) {
            return None;
        }
        match word_at(tokens, j) {
            Some("end" | "front" | "tip") => return Some(EndWord::Front),
            Some("rear" | "back") => return Some(EndWord::Rear),
            Some("the" | "its" | "their" | "free" | "far" | "working") => {}
            _ => return None,
        }
    }
    None
}

/// The subject a clause without one takes: the clause before's, else the clause after's.
fn inherited_subject(parsed: &[Parsed], i: usize) -> Vec<Referent> {
    if let Some(p) = parsed[..i].iter().rev().find(|p| !p.subjects.is_empty() && !p.negated) {
        return p.subjects.clone();
    }
    if let Some(p) = parsed[i + 1..].iter().find(|p| !p.subjects.is_empty() && !p.negated) {
        return p.subjects.clone();
    }
    vec![]
}

/// The regions of a clause on one subject, and notes about readings taken.
fn resolve(ctx: &Ctx<'_>, p: &Parsed, s: &Subject) -> (Vec<Region>, Vec<String>) {
    let object = ctx.object;
    let mut notes = Vec::new();
    let len = s.length();
    // Along the long axis: an interval [a, b] of axis fractions, or several (both ends).
    let mut intervals: Vec<(f32, f32)> = vec![(0.0, 1.0)];
    let mut extra: Vec<Region> = Vec::new();
    let amount = p.len.map(|d| d / len).or(p.frac);
    let rear = s.front.opposite();
    let cut = |ivs: &mut Vec<(f32, f32)>, (a, b): (f32, f32)| {
        *ivs = ivs
            .iter()
            .filter_map(|&(x, y)| {
                let (lo, hi) = (x.max(a), y.min(b));
                (hi > lo + 1e-6).then_some((lo, hi))
            })
            .collect();
    };
    let mut ref_end: Option<End> = None;
    let mut along_used = false;
    for rel in &p.rels {
        match *rel {
            Rel::Near(Referent::Part(k)) => match s.end_towards(k, &ctx.frames) {
                Some(e) => ref_end = Some(e),
                None => {
                    let d = p.len.unwrap_or_else(|| default_near(s));
                    if p.len.is_none() {
                        notes.push(format!(
                            "no distance given for nearness to `{}`: took {:.0} mm",
                            object.part_name(k),
                            d * 1e3
                        ));
                    }
                    extra.push(Region::Margin { around: Box::new(Region::part(object.part_name(k))), margin: d });
                    along_used = true;
                }
            },
            Rel::NearEnd(e) => {
                ref_end = Some(match e {
                    EndWord::Front => s.front,
                    EndWord::Rear | EndWord::Both => rear,
                });
            }
            Rel::MiddleTo(Referent::Part(k)) => {
                if let Some(e) = s.end_towards(k, &ctx.frames) {
                    cut(&mut intervals, s.from_end(e, 0.0, 0.5));
                    along_used = true;
                }
            }
            Rel::Within(d, Referent::Part(k)) if s.referent == Referent::Object => {
                // "anything within 2 cm of the head": every part, that close.
                extra.push(Region::Margin { around: Box::new(Region::part(object.part_name(k))), margin: d });
                along_used = true;
            }
            Rel::Within(d, Referent::Part(k)) => match s.end_towards(k, &ctx.frames) {
                Some(e) if Referent::Part(k) != s.referent => {
                    cut(&mut intervals, s.from_end(e, 0.0, d / len));
                    along_used = true;
                }
                _ => extra.push(Region::Margin { around: Box::new(Region::part(object.part_name(k))), margin: d }),
            },
            Rel::Beyond(d, Referent::Part(k)) if s.referent == Referent::Object => {
                extra.push(Region::Difference {
                    base: Box::new(s.whole(object)),
                    minus: vec![Region::Margin { around: Box::new(Region::part(object.part_name(k))), margin: d }],
                });
                along_used = true;
            }
            Rel::Beyond(d, Referent::Part(k)) => match s.end_towards(k, &ctx.frames) {
                Some(e) if Referent::Part(k) != s.referent => {
                    cut(&mut intervals, s.from_end(e, d / len, 1.0));
                    along_used = true;
                }
                _ => {
                    let base = std::mem::replace(&mut extra, vec![]);
                    extra = base;
                    extra.push(Region::Difference {
                        base: Box::new(s.whole(object)),
                        minus: vec![Region::Margin { around: Box::new(Region::part(object.part_name(k))), margin: d }],
                    });
                }
            },
            Rel::Between(a, b) => {
                let i = axis_index(s.axis);
                let (lo, hi) = s.range(s.axis);
                let c = |r: Referent| match r {
                    Referent::Part(k) => ctx.frames.by_index(k).map(|f| f.aabb.center()[i]),
                    Referent::Object => None,
                };
                if let (Some(x), Some(y)) = (c(a), c(b)) {
                    let t = |v: f32| ((v - lo) / (hi - lo).max(1e-9)).clamp(0.0, 1.0);
                    let (ta, tb) = (t(x).min(t(y)), t(x).max(t(y)));
                    cut(&mut intervals, (ta, tb));
                    along_used = true;
                }
            }
            Rel::Away(Referent::Part(k)) => {
                if let Some(e) = s.end_towards(k, &ctx.frames) {
                    cut(&mut intervals, s.from_end(e, 1.0 / 3.0, 1.0));
                    along_used = true;
                }
            }
            _ => {}
        }
    }
    // Which end a quantity or a position counts from.
    let end = ref_end.or(match p.end_word {
        Some(EndWord::Front) => Some(s.front),
        Some(EndWord::Rear) => Some(rear),
        _ => None,
    });
    if p.middle_to.is_some() {
        let e = if p.middle_to == Some(EndWord::Front) { s.front } else { rear };
        cut(&mut intervals, s.from_end(e, 0.0, 0.75));
    } else if p.middle {
        let q = amount.filter(|q| *q < 1.0).unwrap_or(0.5);
        cut(&mut intervals, (0.5 - q / 2.0, 0.5 + q / 2.0));
    } else if p.tip && p.len.is_none() && p.frac.is_none() {
        cut(&mut intervals, s.from_end(end.unwrap_or(s.front), 0.0, 0.2));
    } else if let Some(e) = end {
        let q = match amount {
            Some(q) => q,
            None if p.end_word.is_some() || ref_end.is_some() && p.vertical.is_none() => {
                if ref_end.is_some() && p.end_word.is_none() && !along_used {
                    notes.push(format!("no length given: took the third of `{}` nearest it", s.name));
                }
                1.0 / 3.0
            }
            None => 1.0,
        };
        if q > 1.0 + 1e-6 {
            notes.push(format!("{:.3} m is longer than `{}` ({len:.3} m): took all of it", q * len, s.name));
        }
        cut(&mut intervals, s.from_end(e, 0.0, q.min(1.0)));
    } else if p.end_word == Some(EndWord::Both)
        || (amount.is_some() && p.vertical.is_none() && (p.len.is_some() || p.first_last))
    {
        // A length with no end: from both ends where forbidden, else from the rear.
        let q = amount.unwrap_or(1.0 / 3.0).min(0.5);
        if ctx.field == Field::Forbidden || p.end_word == Some(EndWord::Both) {
            if p.end_word != Some(EndWord::Both) {
                notes.push(format!(
                    "which end of `{}` is not said: took both ends (the larger forbidden region)",
                    s.name
                ));
            }
            let a = s.from_end(End::Min, 0.0, q);
            let b = s.from_end(End::Max, 0.0, q);
            intervals = vec![a, b];
        } else {
            notes.push(format!("which end of `{}` is not said: took the rear", s.name));
            cut(&mut intervals, s.from_end(rear, 0.0, q));
        }
    } else if amount.is_some_and(|q| (q - 0.5).abs() > 1e-6) && p.vertical.is_none() && !along_used && p.rels.is_empty()
    {
        notes.push(format!("a fraction of `{}` without an end: took all of it", s.name));
    }
    // Height: top / bottom along the object's z.
    if let Some(up) = p.vertical {
        let q = p.frac.unwrap_or(if p.frac.is_none() && !p.middle { 1.0 / 3.0 } else { 0.5 });
        let (lo, hi) = s.range(Axis::Z);
        let (a, b) = if up { (1.0 - q, 1.0) } else { (0.0, q) };
        if s.axis == Axis::Z {
            cut(&mut intervals, (a, b));
        } else {
            let (z0, z1) = (lo + (hi - lo) * a, lo + (hi - lo) * b);
            extra.push(super::structured::z_slab(&ctx.frames, z0, z1));
        }
    }
    if let Some(side) = p.side {
        match s.referent {
            Referent::Part(k) => extra.push(Region::Surface { part: object.part_name(k).to_owned(), side }),
            Referent::Object => {
                // The object's inside: the inner side of the parts around its centre (a mug's
                // body, not its handle); its outside: every part's outer side.
                let c = object.aabb.center();
                let mut of: Vec<Region> = Vec::new();
                for (k, name) in object.parts().iter().enumerate() {
                    let planes = super::parts::hull_planes(object, k);
                    let around = !planes.is_empty() && super::parts::hull_depth(&planes, c) > 0.0;
                    if side == SurfaceSide::Outer || around {
                        of.push(Region::Surface { part: name.clone(), side });
                    }
                }
                if !of.is_empty() {
                    return (vec![if of.len() == 1 { of.remove(0) } else { Region::Union { of } }], notes);
                }
            }
        }
    }
    let mut out = Vec::new();
    for (a, b) in intervals {
        let base = s.interval(object, s.axis, a, b);
        out.push(if extra.is_empty() {
            base
        } else {
            let mut of = vec![base];
            of.extend(extra.iter().cloned());
            Region::Intersection { of }
        });
    }
    let _ = ctx.name;
    (out, notes)
}

/// "Next to" with no distance, for a subject beside its neighbour: a quarter of its length,
/// 1 to 3 cm.
fn default_near(s: &Subject) -> f32 {
    (s.length() / 4.0).clamp(0.01, 0.03)
}

/// `r` without `x` (`None`: nothing is left): intervals of one part are cut exactly; a whole
/// other part is disjoint from `r`'s part and changes nothing; anything else becomes a difference.
fn subtract(r: Region, x: &Region) -> Option<Region> {
    let difference = |r: Region| Some(Region::Difference { base: Box::new(r), minus: vec![x.clone()] });
    match (&r, x) {
        (Region::Part { part: a, along }, Region::Part { part: b, along: xa }) => {
            if a != b {
                return Some(r);
            }
            let Some(xa) = xa else { return None };
            let ra = along.unwrap_or(Along { axis: xa.axis, from: 0.0, to: 1.0 });
            if ra.axis != xa.axis {
                return difference(r);
            }
            let mut pieces = Vec::new();
            if xa.from > ra.from + 1e-6 {
                pieces.push((ra.from, xa.from.min(ra.to)));
            }
            if xa.to < ra.to - 1e-6 {
                pieces.push((xa.to.max(ra.from), ra.to));
            }
            let mut pieces: Vec<Region> = pieces
                .into_iter()
                .filter(|(f, t)| t > f)
                .map(|(f, t)| Region::Part { part: a.clone(), along: Some(Along { axis: ra.axis, from: f, to: t }) })
                .collect();
            match pieces.len() {
                0 => None,
                1 => pieces.pop(),
                _ => Some(Region::Union { of: pieces }),
            }
        }
        (Region::Union { of }, _) => {
            let mut of: Vec<Region> = of.iter().filter_map(|m| subtract(m.clone(), x)).collect();
            match of.len() {
                0 => None,
                1 => of.pop(),
                _ => Some(Region::Union { of }),
            }
        }
        (_, Region::Margin { around, margin }) if *margin == 0.0 => subtract(r, around),
        (_, Region::Union { of }) => of.iter().try_fold(r, |acc, m| subtract(acc, m)),
        // A whole other part cannot hold a contact on this part's interval.
        (Region::Intersection { of }, Region::Part { part: b, along: None })
            if of.iter().any(|m| matches!(m, Region::Part { part, .. } if part != b)) =>
        {
            Some(r)
        }
        _ => difference(r),
    }
}
