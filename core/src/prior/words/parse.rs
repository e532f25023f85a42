//! One clause read: its subjects, relations to reference parts, quantities, positions, sides
//! and negation.

use super::lexicon::{Mention, Referent};
use super::tokens::{Tok, Token};
use super::{Ctx, Field};
use crate::prior::region::SurfaceSide;

/// A relation to a reference.
#[derive(Clone, Debug, PartialEq)]
pub(super) enum Rel {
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
    /// between two points along the subject ("between the rear end and the middle").
    BetweenPos(Point, Point),
    /// furthest from, farthest from: the end away from X.
    Far(Referent),
    /// the half opposite X ("on the side opposite the handle").
    Opposite(Referent),
    /// (more than LENGTH) above a height.
    Above(f32, Height),
    /// (more than LENGTH) below a height.
    Below(f32, Height),
    /// within LENGTH above or below a height.
    Band(f32, Height),
    /// between LENGTH and LENGTH from a height or a part's end.
    Range(f32, f32, Height),
    /// between LENGTH and LENGTH from an end named by words ("from its free end").
    RangeFromEnd(f32, f32, EndWord),
    /// from LENGTH below to LENGTH above a height (offsets, metres, below negative).
    ZRange(f32, f32, Height),
    /// within LENGTH of a point along the subject ("within 5 cm of the middle").
    WithinPos(f32, Point),
    /// between LENGTH and LENGTH from an end of another part ("from the back of the tail cap").
    RangeFromPartEnd(f32, f32, Referent, EndWord),
    /// a part and everything past it ("from the head forward", "from the neck up"; `false`:
    /// without the part itself, "beyond the neck").
    Onward(Referent, Onward, bool),
    /// closer to the first than to the second ("closer to the tail cap than to the head").
    CloserTo(Referent, Referent),
    /// Object-frame coordinates: `lo <= axis <= hi`, metres ("x from 0.02 m to 0.10 m", "x > 0.22").
    Coord(crate::object::Axis, f32, f32),
}

/// Which way "from X onward" goes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Onward {
    /// Towards the subject's front.
    Front,
    /// Towards its rear.
    Rear,
    /// Up (object z).
    Up,
    /// Down.
    Down,
    /// Away from the rest of the subject ("from the head on", "beyond the neck").
    Out,
    /// Up to the part, not into it ("up to where the shoulder starts", "until the neck").
    Until,
}

/// A point along the subject's long axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Point {
    /// Where part X lies (its centre, or the end it touches).
    Part(Referent),
    /// The rear end (0).
    Rear,
    /// The front end (1).
    Front,
    /// The middle.
    Middle,
    /// Where two parts meet ("the point where the red and the blue halves meet", "the joint
    /// between the handle and the head").
    Joint(Referent, Referent),
    /// The end away from a part ("the end furthest from the scoop").
    Away(Referent),
    /// An end named by words ("the free end", "the far end").
    End(EndWord),
    /// An object-frame coordinate ("the x = 0 end").
    Coord(crate::object::Axis, f32),
    /// The whole object's centre ("within 4 cm of the centre" of one of its halves).
    ObjectCentre,
}

impl Point {
    /// The parts it names.
    fn parts(&self) -> Vec<Referent> {
        match self {
            Self::Part(x) => vec![*x],
            Self::Joint(a, b) => vec![*a, *b],
            Self::Away(a) => vec![*a],
            _ => vec![],
        }
    }
}

/// A height things are above or below.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Height {
    /// The table (the object's lowest point).
    Table,
    /// A part (above its top, below its bottom).
    Part(Referent),
    /// The subject's middle height.
    Centre,
    /// The subject's bottom ("within 5 mm of the bottom face").
    Bottom,
    /// The subject's top.
    Top,
}

/// Ends named by words.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum EndWord {
    Front,
    Rear,
    Both,
    /// "the end": the end that touches nothing, else the front.
    Free,
    /// "the outer half": the end away from the object's centre.
    Outer,
    /// "the inner half": the end towards the object's centre.
    Inner,
    /// "from the origin": the end nearer the object frame's origin (distances then count
    /// from the origin itself).
    Origin,
}

/// One clause, read.
#[derive(Clone, Debug, Default)]
pub(super) struct Parsed {
    pub(super) subjects: Vec<Referent>,
    pub(super) rels: Vec<Rel>,
    /// A fraction of the length, or a length in metres.
    pub(super) frac: Option<f32>,
    pub(super) len: Option<f32>,
    pub(super) first_last: bool,
    pub(super) end_word: Option<EndWord>,
    pub(super) tip: bool,
    pub(super) middle: bool,
    pub(super) middle_to: Option<EndWord>,
    /// "top" / "upper" (true) or "bottom" / "lower" (false), with "half" or not.
    pub(super) vertical: Option<bool>,
    pub(super) side: Option<SurfaceSide>,
    pub(super) negated: bool,
    pub(super) away: bool,
    pub(super) content_words: bool,
    /// "face", "underside": a thin layer at the named side, not a third.
    pub(super) face: bool,
    /// "wall", "side faces": without the top and bottom faces.
    pub(super) wall: bool,
    /// "resting on the table": the bottom, unless the clause says which bit of the bottom.
    pub(super) resting: bool,
    /// "everything else", "the rest of X": without what the other fields name.
    pub(super) rest: bool,
    /// "+x", "-y": the named side of an axis.
    pub(super) direction: Option<(crate::object::Axis, bool)>,
    /// "the ±y faces", "the faces perpendicular to y": both sides of an axis.
    pub(super) axis_faces: Option<crate::object::Axis>,
    /// "at least 8 mm from every edge": keep this far from the subject's box edges, metres.
    pub(super) edge_clear: Option<f32>,
    /// "the edges and corners (within 3 mm)": bands along the subject's box edges.
    pub(super) edges: bool,
    /// "the cap at the +x end": where a part is, not which bit of it.
    pub(super) locative: bool,
    /// "the butt end, rear 6 cm of the peg": only within these parts (a clause that restates
    /// the part before it by a stretch of the whole object).
    pub(super) within: Vec<Referent>,
}

impl Parsed {
    pub(super) fn has_modifier(&self) -> bool {
        self.frac.is_some()
            || self.len.is_some()
            || self.end_word.is_some()
            || self.tip
            || self.middle
            || self.middle_to.is_some()
            || self.vertical.is_some()
            || self.side.is_some()
            || self.face
            || self.wall
            || self.direction.is_some()
            || self.axis_faces.is_some()
            || self.edge_clear.is_some()
            || self.edges
            || !self.rels.is_empty()
    }

    /// Whether it says how much: a length, a fraction, a distance or a range.
    pub(super) fn measured(&self) -> bool {
        self.len.is_some()
            || self.frac.is_some()
            || self.edge_clear.is_some()
            || self.rels.iter().any(|r| {
                matches!(
                    r,
                    Rel::Within(..)
                        | Rel::Beyond(..)
                        | Rel::Range(..)
                        | Rel::RangeFromEnd(..)
                        | Rel::RangeFromPartEnd(..)
                        | Rel::ZRange(..)
                        | Rel::WithinPos(..)
                        | Rel::Band(..)
                        | Rel::BetweenPos(..)
                        | Rel::Between(..)
                        | Rel::MiddleTo(..)
                ) || matches!(r, Rel::Above(d, _) | Rel::Below(d, _) if *d != 0.0)
            })
    }

    /// Takes the modifiers of a clause that narrows this one.
    pub(super) fn refine(&mut self, other: Parsed) {
        self.rels.extend(other.rels);
        // A quantity already said stays ("the middle 60 %, leaving 20 % free at each end").
        self.frac = self.frac.or(other.frac);
        self.len = self.len.or(other.len);
        self.first_last |= other.first_last;
        self.end_word = other.end_word.or(self.end_word);
        self.tip |= other.tip;
        self.middle |= other.middle;
        self.middle_to = other.middle_to.or(self.middle_to);
        self.vertical = other.vertical.or(self.vertical);
        self.side = other.side.or(self.side);
        self.face |= other.face;
        self.wall |= other.wall;
        self.direction = other.direction.or(self.direction);
        self.axis_faces = other.axis_faces.or(self.axis_faces);
        self.edge_clear = other.edge_clear.or(self.edge_clear);
    }

    pub(super) fn references(&self) -> Vec<Referent> {
        let mut out = Vec::new();
        for r in &self.rels {
            match r {
                Rel::Near(x)
                | Rel::Within(_, x)
                | Rel::Beyond(_, x)
                | Rel::Away(x)
                | Rel::MiddleTo(x)
                | Rel::Far(x)
                | Rel::Opposite(x)
                | Rel::RangeFromPartEnd(_, _, x, _)
                | Rel::Onward(x, _, _) => out.push(*x),
                Rel::CloserTo(a, b) => out.extend([*a, *b]),
                Rel::Between(a, b) => out.extend([*a, *b]),
                Rel::Above(_, Height::Part(x))
                | Rel::Below(_, Height::Part(x))
                | Rel::Band(_, Height::Part(x))
                | Rel::Range(_, _, Height::Part(x)) => {
                    out.push(*x);
                }
                Rel::BetweenPos(a, b) => {
                    for q in [a, b] {
                        out.extend(q.parts());
                    }
                }
                Rel::WithinPos(_, q) => out.extend(q.parts()),
                _ => {}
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
const RELATIVE: [&str; 20] = [
    "where",
    "which",
    "that",
    "whose",
    "who",
    "because",
    "since",
    "so",
    "when",
    "while",
    "joining",
    "connecting",
    "linking",
    "attaching",
    "attached",
    "connected",
    "joined",
    "holding",
    "carrying",
    "bearing",
];

pub(super) fn word_at(tokens: &[Token], i: usize) -> Option<&str> {
    tokens.get(i).and_then(Token::word)
}

pub(super) fn seq(tokens: &[Token], i: usize, words: &[&str]) -> bool {
    words.iter().enumerate().all(|(j, w)| word_at(tokens, i + j) == Some(*w))
}

/// Reads one clause.
pub(super) fn parse_clause(
    ctx: &Ctx<'_>,
    tokens: &[Token],
    pronoun: Option<Referent>,
    prev_vertical: Option<bool>,
) -> Parsed {
    // "…, so the thumb can rest on top of the loop", "because the head strikes": a reason, not
    // more of the region.
    let reason = tokens
        .iter()
        .enumerate()
        .skip(1)
        .find(|(k, t)| {
            matches!(t.word(), Some("because" | "since"))
                || t.is("so") && !matches!(tokens.get(k + 1).and_then(Token::word), Some("that" | "far" | "much"))
                || t.is("as") && matches!(tokens.get(k + 1).and_then(Token::word), Some("this" | "that" | "it"))
        })
        .map_or(tokens.len(), |(k, _)| k);
    let tokens = &tokens[..reason];
    let mut mentions = ctx.lexicon.mentions(tokens);
    // "the top 2 cm of the barrel": a part named by a position word ("top" for a cap) is the
    // position when "of" another part follows.
    let positional = |m: &Mention| {
        m.end == m.start + 1
            && matches!(
                word_at(tokens, m.start),
                Some("top" | "bottom" | "base" | "end" | "tip" | "front" | "back" | "rear" | "middle" | "side")
            )
    };
    // ... and when a quantity follows it ("the top 2 cm", "top 40 %", "the bottom half").
    let quantity_after = |m: &Mention| {
        matches!(tokens.get(m.end).map(|t| &t.tok), Some(Tok::Len(_) | Tok::Frac(_)))
            || matches!(tokens.get(m.end).map(|t| &t.tok), Some(Tok::Num(_)))
                && word_at(tokens, m.end + 1) == Some("percent")
    };
    // ... and "the loop on the side": where on the other part named.
    let placed = |k: usize| {
        let m = &mentions[k];
        let before: Vec<&str> = tokens[m.start.saturating_sub(2)..m.start].iter().filter_map(Token::word).collect();
        matches!(before.as_slice(), [.., "on" | "at", "the" | "its"] | [.., "on" | "at"])
            && mentions.iter().any(|o| o.referent != m.referent && !positional(o))
    };
    let drop: Vec<usize> = (0..mentions.len())
        .filter(|&k| {
            positional(&mentions[k])
                && (quantity_after(&mentions[k])
                    || placed(k)
                    || mentions[k + 1..]
                        .iter()
                        .any(|m2| (mentions[k].end..m2.start).any(|j| word_at(tokens, j) == Some("of"))))
        })
        .collect();
    for k in drop.into_iter().rev() {
        mentions.remove(k);
    }
    // "the forbidden zone", "the preferred region", "the grasp area": a field grounded before.
    for j in 0..tokens.len() {
        let f = match word_at(tokens, j) {
            Some("preferred" | "grasp" | "grasping" | "grip" | "gripping") => 0u8,
            Some("forbidden" | "keepout" | "exclusion" | "prohibited") => 1,
            _ => continue,
        };
        if !matches!(
            word_at(tokens, j + 1),
            Some("zone" | "region" | "area" | "section" | "band" | "stretch" | "range")
        ) || ctx.before.get(usize::from(f)).is_none_or(Vec::is_empty)
            || mentions.iter().any(|m| m.start <= j + 1 && j < m.end)
        {
            continue;
        }
        let at = mentions.iter().position(|m| m.start > j).unwrap_or(mentions.len());
        mentions.insert(at, Mention { start: j, end: j + 2, referent: Referent::Field(f) });
    }
    let mentions = mentions;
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
                .find(|&j| matches!(word_at(tokens, j), Some("it" | "them" | "this" | "those" | "that")))?;
            pronoun.map(|r| (j + 1, r))
        })
    };
    // "the cap at the +x end", "the plug at the rear": a part placed, not cut.
    p.locative = mentions.iter().any(|m| {
        matches!(m.referent, Referent::Part(_))
            && word_at(tokens, m.end) == Some("at")
            && (m.end + 1..tokens.len().min(m.end + 5)).any(|k| word_at(tokens, k) == Some("end"))
    });
    let mut relative_from = usize::MAX;
    let mut near_after_relative = false;
    let mut i = 0;
    while i < tokens.len() {
        let t = &tokens[i];
        // "3 to 9 cm up from the bottom", "2 to 10 cm from the butt": a range of distances.
        if let (Tok::Len(d1), true, Some(Tok::Len(d2))) =
            (&t.tok, word_at(tokens, i + 1) == Some("to"), tokens.get(i + 2).map(|t| &t.tok))
        {
            let k = skip_measuring(tokens, i + 3);
            // "1 to 3 cm behind the head".
            if matches!(word_at(tokens, k), Some("behind" | "before" | "past" | "beyond" | "after"))
                && let Some((k2, m)) = mentions.iter().enumerate().find(|(_, m)| m.start > k && m.start <= k + 3)
            {
                used[k2] = true;
                p.rels.push(Rel::Range(*d1, *d2, Height::Part(m.referent)));
                i = m.end;
                continue;
            }
            if matches!(word_at(tokens, k), Some("from" | "above" | "of"))
                && let Some((r, e, end, idx)) = part_end_at(tokens, k + 1, &mentions)
            {
                used[idx] = true;
                p.rels.push(Rel::RangeFromPartEnd(*d1, *d2, r, e));
                i = end;
                continue;
            }
            // "3 cm to 11 cm along the bar": from its rear (said in a note).
            if (k > i + 3 && word_at(tokens, i + 3) == Some("along") || k >= tokens.len())
                && !matches!(word_at(tokens, k), Some("from" | "above" | "of"))
            {
                p.rels.push(Rel::RangeFromEnd(*d1, *d2, EndWord::Rear));
                i = k;
                continue;
            }
            if matches!(word_at(tokens, k), Some("from" | "above" | "of")) {
                let h = (k + 1..tokens.len().min(k + 4)).find_map(|j| {
                    if let Some((idx, m)) = mentions.iter().enumerate().find(|(_, m)| m.start == j) {
                        return Some((Height::Part(m.referent), m.end, Some(idx)));
                    }
                    match word_at(tokens, j) {
                        Some("bottom" | "base" | "table" | "ground" | "floor") => Some((Height::Bottom, j + 1, None)),
                        Some("top") => Some((Height::Top, j + 1, None)),
                        _ => None,
                    }
                });
                if let Some((h, end, idx)) = h {
                    if let Some(idx) = idx {
                        used[idx] = true;
                    }
                    p.rels.push(Rel::Range(*d1, *d2, h));
                    i = end;
                    continue;
                }
                if let Some((e, end)) = end_after(tokens, k + 1) {
                    p.rels.push(Rel::RangeFromEnd(*d1, *d2, e));
                    i = end;
                    continue;
                }
            }
        }
        match &t.tok {
            // "the 15 cm long arm": what it is, not how much of it.
            Tok::Len(_)
                if matches!(
                    word_at(tokens, i + 1),
                    Some("long" | "wide" | "thick" | "tall" | "high" | "deep" | "across" | "diameter")
                ) && mentions.iter().any(|m| (i + 1..=i + 3).contains(&m.start)) =>
            {
                // ("long arm" may itself be the part's name)
                i += if mentions.iter().any(|m| m.start == i + 1) { 1 } else { 2 };
                continue;
            }
            // (a part's name with a fraction in it: "the blue half", "the red half")
            Tok::Frac(f)
                if mentions.iter().any(|m| m.start <= i && i < m.end || m.end == i)
                    && (f - 0.5).abs() < 1e-6
                    && ctx.text[t.span.0..t.span.1].to_ascii_lowercase().starts_with("hal") => {}
            // "4 cm either side of its midpoint": within that of the point.
            Tok::Len(d)
                if let Some(k) = [
                    &["either", "side", "of"][..],
                    &["on", "either", "side", "of"],
                    &["each", "side", "of"],
                    &["on", "each", "side", "of"],
                    &["to", "either", "side", "of"],
                ]
                .iter()
                .find(|w| seq(tokens, i + 1, w))
                .map(|w| w.len())
                    && let Some((q, end)) = point_at(tokens, i + 1 + k, &mentions, 3) =>
            {
                for (j, m) in mentions.iter().enumerate() {
                    if m.start > i && m.end <= end {
                        used[j] = true;
                    }
                }
                p.rels.push(Rel::WithinPos(*d, q));
                p.middle = false;
                i = end;
                continue;
            }
            // "stay 3 cm clear of the head", "5 mm away from the rim": a distance from it.
            Tok::Len(d)
                if (seq(tokens, i + 1, &["clear", "of"]) || seq(tokens, i + 1, &["away", "from"]))
                    && let Some((k, m)) =
                        mentions.iter().enumerate().find(|(_, m)| m.start >= i + 3 && m.start <= i + 5) =>
            {
                used[k] = true;
                p.rels.push(Rel::Beyond(*d, m.referent));
                i = m.end;
                continue;
            }
            Tok::Len(d) => p.len = Some(*d),
            Tok::Frac(f) => p.frac = Some(*f),
            Tok::Num(_) | Tok::Sep(_) => {}
            Tok::Word(w) => {
                let w = w.as_str();
                // (an exclusion such as "that is not" is not a relative clause)
                if RELATIVE.contains(&w) && relative_from == usize::MAX && !starts_exclusion(tokens, i) {
                    relative_from = i;
                }
                // "at least 8 mm from every edge", "away from the edges and corners".
                if let Some(k) = (i..tokens.len().min(i + 7)).find(|&k| {
                    matches!(word_at(tokens, k), Some("edge" | "edges" | "corner" | "corners"))
                        && !mentions.iter().any(|m| m.start <= k && k < m.end)
                }) && matches!(w, "at" | "more" | "over" | "away" | "clear" | "keeping" | "well" | "far")
                    && (i..k).any(|j| matches!(word_at(tokens, j), Some("from" | "of")))
                {
                    let d = tokens[i..k].iter().find_map(|t| match t.tok {
                        Tok::Len(d) => Some(d),
                        _ => None,
                    });
                    p.edge_clear = Some(d.unwrap_or(0.005));
                    p.len = None;
                    i = k + 1;
                    continue;
                }
                // "the side (facing) away from the handle": the half opposite it.
                if matches!(w, "side" | "half") {
                    let k = i + 1 + usize::from(word_at(tokens, i + 1) == Some("facing"));
                    if seq(tokens, k, &["away", "from"])
                        && let Some((end, r)) = mention_after(k + 2, &mut used)
                    {
                        p.rels.push(Rel::Opposite(r));
                        i = end;
                        continue;
                    }
                }
                // "from 8 cm to 16 cm (measured) from the butt", "from 5 mm below to 5 mm above the
                // centre".
                if w == "from"
                    && let Some(Tok::Len(d1)) = tokens.get(i + 1).map(|t| &t.tok)
                {
                    let (d1, mut k) = (*d1, i + 2);
                    let dir1 = match word_at(tokens, k) {
                        Some("below" | "under") => {
                            k += 1;
                            Some(-1.0)
                        }
                        Some("above") => {
                            k += 1;
                            Some(1.0)
                        }
                        _ => None,
                    };
                    if word_at(tokens, k) == Some("to")
                        && let Some(Tok::Len(d2)) = tokens.get(k + 1).map(|t| &t.tok)
                    {
                        let d2 = *d2;
                        let mut j = k + 2;
                        let dir2 = match word_at(tokens, j) {
                            Some("below" | "under") => {
                                j += 1;
                                Some(-1.0)
                            }
                            Some("above") => {
                                j += 1;
                                Some(1.0)
                            }
                            _ => None,
                        };
                        if let (Some(a), Some(b)) = (dir1, dir2) {
                            let h = (j..tokens.len().min(j + 3)).find_map(|k| match word_at(tokens, k) {
                                Some("centre" | "center" | "middle" | "equator" | "midpoint") => {
                                    Some((Height::Centre, k + 1))
                                }
                                Some("bottom" | "base" | "table") => Some((Height::Bottom, k + 1)),
                                Some("top") => Some((Height::Top, k + 1)),
                                _ => None,
                            });
                            if let Some((h, end)) = h {
                                let (lo, hi) = (a * d1, b * d2);
                                p.rels.push(Rel::ZRange(lo.min(hi), lo.max(hi), h));
                                i = end;
                                continue;
                            }
                        }
                        if dir1.is_none() && dir2.is_none() {
                            j = skip_measuring(tokens, j);
                            // "from 1 cm to 3 cm behind the head": from that part.
                            if matches!(word_at(tokens, j), Some("behind" | "before" | "past" | "beyond" | "after"))
                                && let Some((end, r)) = mention_after(j + 1, &mut used)
                            {
                                p.rels.push(Rel::Range(d1, d2, Height::Part(r)));
                                i = end;
                                continue;
                            }
                            if matches!(word_at(tokens, j), Some("from")) {
                                if let Some((r, e, end, idx)) = part_end_at(tokens, j + 1, &mentions) {
                                    used[idx] = true;
                                    p.rels.push(Rel::RangeFromPartEnd(d1, d2, r, e));
                                    i = end;
                                    continue;
                                }
                                if let Some((e, end)) = end_after(tokens, j + 1) {
                                    p.rels.push(Rel::RangeFromEnd(d1, d2, e));
                                    i = end;
                                    continue;
                                }
                                if let Some((end, r)) = mention_after(j + 1, &mut used) {
                                    p.rels.push(Rel::Range(d1, d2, Height::Part(r)));
                                    i = end;
                                    continue;
                                }
                            }
                        }
                    }
                }
                // "from the head forward", "from the neck up", "beyond the shoulder".
                if matches!(w, "from" | "beyond" | "past")
                    && let Some((k, m)) = mentions.iter().enumerate().find(|(_, m)| m.start > i && m.start <= i + 3)
                    && (i + 1..m.start).all(|j| matches!(word_at(tokens, j), Some("the" | "its")))
                {
                    let dir = match word_at(tokens, m.end) {
                        _ if w != "from" => Some(Onward::Out),
                        Some("forward" | "forwards") => Some(Onward::Front),
                        Some("back" | "backward" | "backwards" | "rearward" | "rearwards") => Some(Onward::Rear),
                        Some("up" | "upward" | "upwards") => Some(Onward::Up),
                        Some("down" | "downward" | "downwards") => Some(Onward::Down),
                        Some("on" | "onward" | "onwards" | "outward" | "outwards" | "out") => Some(Onward::Out),
                        _ => None,
                    };
                    // ("the first 6 cm of the blade past the bolster": the end at the bolster)
                    let counted = w != "from" && (p.len.is_some() || p.frac.is_some() || p.first_last);
                    if counted {
                        used[k] = true;
                        p.rels.push(Rel::Near(m.referent));
                        i = m.end;
                        continue;
                    }
                    if let Some(dir) = dir {
                        used[k] = true;
                        p.rels.push(Rel::Onward(m.referent, dir, w == "from"));
                        i = m.end + usize::from(w == "from");
                        continue;
                    }
                }
                // "closer to the tail cap than to the head", "nearer the butt than the head".
                if matches!(w, "closer" | "nearer")
                    && let Some(than) = (i + 1..tokens.len().min(i + 8)).find(|&j| word_at(tokens, j) == Some("than"))
                    && let Some((ka, a)) = mentions.iter().enumerate().find(|(_, m)| m.start > i && m.end <= than)
                    && let Some((kb, b)) =
                        mentions.iter().enumerate().find(|(_, m)| m.start > than && m.start <= than + 3)
                {
                    used[ka] = true;
                    used[kb] = true;
                    p.rels.push(Rel::CloserTo(a.referent, b.referent));
                    i = b.end;
                    continue;
                }
                // "the barrel's midpoint ± 2 cm": within that of the middle.
                if w == "plusminus"
                    && let Some(Tok::Len(d)) = tokens.get(i + 1).map(|t| &t.tok)
                {
                    p.middle = false;
                    p.rels.push(Rel::WithinPos(*d, Point::Middle));
                    i += 2;
                    continue;
                }
                // "up to where the shoulder starts", "until the neck", "as far as the bolster".
                let until = if seq(tokens, i, &["up", "to"]) || seq(tokens, i, &["all", "the", "way", "to"]) {
                    Some(i + if w == "up" { 2 } else { 4 })
                } else if matches!(w, "until" | "till") {
                    Some(i + 1)
                } else if seq(tokens, i, &["as", "far", "as"]) {
                    Some(i + 3)
                } else {
                    None
                };
                if let Some(from) = until
                    && let Some((k, m)) =
                        mentions.iter().enumerate().find(|(_, m)| m.start >= from && m.start <= from + 3)
                    && (from..m.start).all(|j| matches!(word_at(tokens, j), Some("the" | "its" | "where" | "it")))
                {
                    used[k] = true;
                    p.rels.push(Rel::Onward(m.referent, Onward::Until, false));
                    let mut end = m.end;
                    if matches!(word_at(tokens, end), Some("starts" | "begins" | "start" | "begin")) {
                        end += 1;
                    }
                    i = end;
                    continue;
                }
                // "from its midpoint to its rear end": two points along it.
                if w == "from"
                    && let Some((a, end_a)) = point_at(tokens, i + 1, &mentions, 3)
                    && let Some(to) =
                        [&["to"][..], &["up", "to"], &["until"], &["till"], &["through"], &["all", "the", "way", "to"]]
                            .iter()
                            .find(|t| seq(tokens, end_a, t))
                            .map(|t| t.len())
                    && let Some((b, end_b)) = point_at(tokens, end_a + to, &mentions, 3)
                {
                    for (k, m) in mentions.iter().enumerate() {
                        if m.start > i && m.end <= end_b {
                            used[k] = true;
                        }
                    }
                    p.rels.push(Rel::BetweenPos(a, b));
                    i = end_b;
                    continue;
                }
                // Negations.
                let neg_len = negation_at(ctx.field, tokens, i);
                if neg_len > 0 {
                    if seq(tokens, i, &["away", "from"]) || seq(tokens, i, &["far", "from"]) {
                        // "its rear half away from the neck": a stretch of something named before.
                        let stretch = tokens[..i].iter().any(|t| {
                            matches!(t.tok, Tok::Frac(_) | Tok::Len(_))
                                || matches!(
                                    t.word(),
                                    Some("half" | "third" | "quarter" | "portion" | "section" | "its")
                                )
                        });
                        if i > 0 && (mentions.iter().any(|m| m.end <= i) || stretch) {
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
                // "the lid over the tip", "the cap covering the nib": what it covers, not which bit.
                if matches!(w, "over" | "covering" | "protecting")
                    && matches!(word_at(tokens, i + 1), Some("the" | "its"))
                    && matches!(word_at(tokens, i + 2), Some("tip" | "nib" | "point" | "end" | "opening"))
                    && !mentions.iter().any(|m| m.start == i + 2)
                {
                    i += 3;
                    continue;
                }
                if let Some((rel, end)) = vertical_relation(tokens, i, &mentions, &mut used, pronoun, prev_vertical) {
                    // The length right before the relation was its distance, not a length along.
                    if matches!(i.checked_sub(1).and_then(|k| tokens.get(k)).map(|t| &t.tok), Some(Tok::Len(_))) {
                        p.len = None;
                    }
                    p.rels.push(rel);
                    i = end;
                    continue;
                }
                // "the end without the hook": the end away from it.
                if matches!(w, "end" | "side")
                    && word_at(tokens, i + 1) == Some("without")
                    && let Some((end, r)) = mention_after(i + 2, &mut used)
                {
                    p.rels.push(Rel::Far(r));
                    i = end;
                    continue;
                }
                // "two opposite faces": an adjective, not "opposite X".
                let adjective = w == "opposite"
                    && matches!(
                        word_at(tokens, i + 1),
                        Some(
                            "face"
                                | "faces"
                                | "side"
                                | "sides"
                                | "vertical"
                                | "lateral"
                                | "wall"
                                | "walls"
                                | "ends"
                                | "edges"
                                | "flat"
                                | "flats"
                                | "long"
                                | "narrow"
                                | "broad"
                                | "large"
                        )
                    );
                if !adjective
                    && (seq(tokens, i, &["furthest", "from"])
                        || seq(tokens, i, &["farthest", "from"])
                        || seq(tokens, i, &["most", "distant", "from"])
                        || seq(tokens, i, &["farther", "from"])
                        || seq(tokens, i, &["further", "from"])
                        || seq(tokens, i, &["opposite"])
                        || seq(tokens, i, &["across", "from"]))
                {
                    // "the end opposite the poking end" is the far end, not a half.
                    let at_end = (i.saturating_sub(2)..i).any(|k| matches!(word_at(tokens, k), Some("end" | "ends")));
                    let opposite = (w == "opposite" || w == "across") && !at_end;
                    let n = if w == "opposite" {
                        1
                    } else if w == "most" {
                        3
                    } else {
                        2
                    };
                    let skip = usize::from(word_at(tokens, i + n) == Some("to"));
                    if let Some((end, r)) = mention_after(i + n + skip, &mut used) {
                        p.rels.push(if opposite { Rel::Opposite(r) } else { Rel::Far(r) });
                        i = end;
                        continue;
                    }
                }
                if let Some((n, kind)) = relation_at(tokens, i) {
                    let after = i + n;
                    if kind == RelKind::Near && i > relative_from {
                        near_after_relative = true;
                    }
                    match kind {
                        // "at the barrel's midpoint": the barrel is what is held, at a position.
                        RelKind::Near
                            if mentions.iter().find(|m| m.start >= after && m.start <= after + 2).is_some_and(
                                |m| {
                                    let words = &ctx.text[tokens[m.start].span.0..tokens[m.end - 1].span.1];
                                    (words.ends_with("'s") || words.ends_with("’s"))
                                        && matches!(
                                            word_at(tokens, m.end),
                                            Some(
                                                "middle"
                                                    | "midpoint"
                                                    | "centre"
                                                    | "center"
                                                    | "end"
                                                    | "tip"
                                                    | "rear"
                                                    | "front"
                                                    | "back"
                                                    | "top"
                                                    | "bottom"
                                                    | "half"
                                                    | "base"
                                            )
                                        )
                                },
                            ) => {}
                        RelKind::Near => {
                            if let Some(e) = end_word_after(tokens, after, &mentions) {
                                // ("butt end of the handle, first 4 cm from the end cap": the
                                // end said first)
                                let bare_end =
                                    (after..tokens.len().min(after + 3)).any(|k| word_at(tokens, k) == Some("end"));
                                if !(bare_end && e == EndWord::Front && p.end_word.is_some()) {
                                    p.rels.push(Rel::NearEnd(e));
                                }
                                // (the centre word is said: no middle besides)
                                if e == EndWord::Inner
                                    && let Some(k) = (after..tokens.len().min(after + 3))
                                        .find(|&k| matches!(word_at(tokens, k), Some("centre" | "center" | "middle")))
                                {
                                    i = k + 1;
                                    // ("of the peg": the object, said)
                                    if let Some(m) = mentions
                                        .iter()
                                        .find(|m| m.referent == Referent::Object && (i + 1..=i + 2).contains(&m.start))
                                    {
                                        i = m.end;
                                    }
                                    continue;
                                }
                            } else if let Some((_, r)) = mention_after(after, &mut used) {
                                p.rels.push(Rel::Near(r));
                            }
                        }
                        RelKind::Within | RelKind::Beyond => {
                            let len_of = |t: &Token| match t.tok {
                                Tok::Len(d) => Some(d),
                                _ => None,
                            };
                            // The length after the word ("within 2 cm of"), else before it ("a 2 cm
                            // margin around").
                            let d_after = tokens[i..tokens.len().min(after + 3)].iter().find_map(len_of);
                            let d = d_after.or_else(|| tokens[i.saturating_sub(4)..i].iter().rev().find_map(len_of));
                            // "a 2 cm margin around the head": the length was the distance.
                            if d_after.is_none() && d.is_some() && p.len == d {
                                p.len = None;
                            }
                            let skip = tokens[after..].iter().take(3).position(|t| matches!(t.tok, Tok::Len(_)));
                            let mut from = skip.map_or(after, |k| after + k + 1);
                            // "at least 1 cm away from where it joins the shaft": from the shaft.
                            let mut k = from;
                            while matches!(
                                word_at(tokens, k),
                                Some(
                                    "away" | "from" | "off" | "clear" | "where" | "it" | "joins" | "meets" | "touches"
                                )
                            ) {
                                k += 1;
                            }
                            if k > from + 2 && mentions.iter().any(|m| m.start >= k && m.start <= k + 2) {
                                from = k;
                            }
                            // "within 4 cm either side of the joint": the same band.
                            for lead in [
                                &["on", "either", "side"][..],
                                &["on", "each", "side"],
                                &["either", "side"],
                                &["each", "side"],
                                &["to", "either", "side"],
                                &["on", "both", "sides"],
                                &["both", "sides"],
                            ] {
                                if seq(tokens, from, lead) {
                                    from += lead.len();
                                    break;
                                }
                            }
                            // "within 5 mm of the bottom (face)": a height.
                            if let Some(d) = d
                                && let Some(k) = (from..tokens.len().min(from + 3)).find(|&k| {
                                    matches!(word_at(tokens, k), Some("bottom" | "top" | "underside" | "base"))
                                        // (not a part's name: "the top edge" of a cup is its rim)
                                        && !mentions.iter().any(|m| m.start <= k && k < m.end)
                                })
                            {
                                let top = word_at(tokens, k) == Some("top");
                                p.rels.push(if top {
                                    Rel::Above(-d, Height::Top)
                                } else {
                                    Rel::Below(-d, Height::Bottom)
                                });
                                let skip_face = usize::from(matches!(word_at(tokens, k + 1), Some("face" | "surface")));
                                i = k + 1 + skip_face;
                                continue;
                            }
                            // "within 5 cm of the middle": a point along the subject.
                            if kind == RelKind::Within
                                && let Some(d) = d
                                && let Some((q, end)) = point_at(tokens, from, &mentions, 3)
                                && !matches!(q, Point::Part(_))
                            {
                                for (k, m) in mentions.iter().enumerate() {
                                    if m.start >= from && m.end <= end {
                                        used[k] = true;
                                    }
                                }
                                // "the blue half, within 4 cm of the centre": the object's centre
                                // (but "of its middle", "of the middle of the handle": the subject's).
                                let own = (from..end).any(|k| word_at(tokens, k) == Some("its"))
                                    || word_at(tokens, end) == Some("of");
                                let q = if q == Point::Middle && !own { Point::ObjectCentre } else { q };
                                p.rels.push(Rel::WithinPos(d, q));
                                i = end;
                                continue;
                            }
                            if let Some(d) = d
                                && !mentions.iter().any(|m| m.start >= from && m.start <= from + 4)
                                && let Some((e, end)) = end_after(
                                    tokens,
                                    from + usize::from(matches!(word_at(tokens, from), Some("from" | "of" | "away"))),
                                )
                            {
                                p.rels.push(if kind == RelKind::Within {
                                    Rel::RangeFromEnd(0.0, d, e)
                                } else {
                                    Rel::RangeFromEnd(d, f32::INFINITY, e)
                                });
                                i = end;
                                continue;
                            }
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
                            // "between 4 cm and 10 cm from the bottom": a range of distances.
                            if let (Some(Tok::Len(d1)), true, Some(Tok::Len(d2))) = (
                                tokens.get(after).map(|t| &t.tok),
                                word_at(tokens, after + 1) == Some("and"),
                                tokens.get(after + 2).map(|t| &t.tok),
                            ) && matches!(
                                word_at(tokens, after + 3),
                                Some(
                                    "from"
                                        | "above"
                                        | "of"
                                        | "behind"
                                        | "before"
                                        | "past"
                                        | "beyond"
                                        | "after"
                                        | "up"
                                        | "high"
                                )
                            ) {
                                // ("from where it meets the knee": from the knee)
                                let mut k0 = after + 4;
                                while k0 < tokens.len()
                                    && matches!(
                                        word_at(tokens, k0),
                                        Some("where" | "it" | "meets" | "joins" | "touches" | "attaches" | "connects")
                                    )
                                {
                                    k0 += 1;
                                }
                                if let Some((r, e, end, idx)) = part_end_at(tokens, k0, &mentions) {
                                    used[idx] = true;
                                    p.rels.push(Rel::RangeFromPartEnd(*d1, *d2, r, e));
                                    i = end;
                                    continue;
                                }
                                let anchor = (k0..tokens.len().min(k0 + 3)).find_map(|k| {
                                    if let Some((idx, m)) = mentions.iter().enumerate().find(|(_, m)| m.start == k) {
                                        used[idx] = true;
                                        return Some((Height::Part(m.referent), m.end));
                                    }
                                    match word_at(tokens, k) {
                                        Some("bottom" | "base" | "table" | "ground" | "floor") => {
                                            Some((Height::Bottom, k + 1))
                                        }
                                        Some("top") => Some((Height::Top, k + 1)),
                                        _ => None,
                                    }
                                });
                                if let Some((h, end)) = anchor {
                                    p.rels.push(Rel::Range(*d1, *d2, h));
                                    i = end;
                                    continue;
                                }
                                // "… from its rear end", "… from the butt": along, from an end.
                                if let Some((e, end)) = end_after(tokens, k0) {
                                    p.rels.push(Rel::RangeFromEnd(*d1, *d2, e));
                                    i = end;
                                    continue;
                                }
                                // "between 5 and 10 cm up": heights above the table.
                                if matches!(word_at(tokens, after + 3), Some("up" | "high")) {
                                    p.rels.push(Rel::Range(*d1, *d2, Height::Table));
                                    i = after + 4;
                                    continue;
                                }
                            }
                            // "between the equator and 1 cm above it": a band of heights.
                            if let Some((Point::Middle, end_a)) = point_at(tokens, after, &mentions, 3)
                                && word_at(tokens, end_a) == Some("and")
                                && let Some(Tok::Len(d)) = tokens.get(end_a + 1).map(|t| &t.tok)
                                && let Some(dir) = word_at(tokens, end_a + 2).and_then(|w| match w {
                                    "above" => Some(1.0),
                                    "below" => Some(-1.0),
                                    _ => None,
                                })
                            {
                                let d = dir * *d;
                                p.rels.push(Rel::ZRange(d.min(0.0), d.max(0.0), Height::Centre));
                                let skip =
                                    usize::from(matches!(word_at(tokens, end_a + 3), Some("it" | "that" | "this")));
                                i = end_a + 3 + skip;
                                continue;
                            }
                            // "between the rear end and the middle": two points along it.
                            if let Some((a, end_a)) = point_at(tokens, after, &mentions, 3)
                                && word_at(tokens, end_a) == Some("and")
                                && let Some((b, end_b)) = point_at(tokens, end_a + 1, &mentions, 3)
                                && (!matches!(a, Point::Part(_)) || !matches!(b, Point::Part(_)))
                            {
                                for (k, m) in mentions.iter().enumerate() {
                                    if m.start >= after && m.end <= end_b {
                                        used[k] = true;
                                    }
                                }
                                p.rels.push(Rel::BetweenPos(a, b));
                                i = end_b;
                                continue;
                            }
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
                // A word of a part's name ("tip", "bottom", "blue end") is not a position (but
                // "wall" still says: not the top and bottom faces).
                if let Some(m) = mentions.iter().find(|m| m.start <= i && i < m.end) {
                    // (unless the part is itself the wall: a bin's walls are all of it)
                    let own = matches!(m.referent, Referent::Part(k) if ctx.object.part_name(k).contains("wall"));
                    if matches!(w, "wall" | "walls" | "sidewall" | "sidewalls") && !own {
                        p.wall = true;
                    }
                    i += 1;
                    continue;
                }
                // "inside and out": both sides, no side.
                if matches!(w, "inside" | "inner")
                    && seq(tokens, i + 1, &["and"])
                    && matches!(word_at(tokens, i + 2), Some("out" | "outside" | "outer"))
                {
                    i += 3;
                    continue;
                }
                // "resting on the table", "touching the table": the bottom face.
                if matches!(w, "table" | "ground" | "floor")
                    && (i.saturating_sub(3)..i).any(|k| {
                        matches!(
                            word_at(tokens, k),
                            Some("on" | "touching" | "resting" | "rests" | "sits" | "contact" | "against")
                        )
                    })
                {
                    p.resting = true;
                    i += 1;
                    continue;
                }
                match w {
                    "first" => p.first_last = true,
                    // "its last 2 cm": at its free end (unless a reference says which end).
                    "last" => {
                        p.first_last = true;
                        if p.end_word.is_none() {
                            p.end_word = Some(EndWord::Free);
                        }
                    }
                    // "the far end", "the far half": away from the object's centre.
                    "far"
                        if matches!(word_at(tokens, i + 1), Some("end" | "half" | "side" | "third"))
                            || matches!(tokens.get(i + 1).map(|t| &t.tok), Some(Tok::Frac(_))) =>
                    {
                        p.end_word = Some(EndWord::Outer);
                        if word_at(tokens, i + 1) == Some("end") {
                            i += 1;
                        }
                    }
                    "hemisphere" | "hemispheres" => p.frac = Some(0.5),
                    // "the next 2 cm of handle" in the buffer field: beyond what is forbidden.
                    "next"
                        if ctx.field == Field::Buffer
                            && word_at(tokens, i + 1) != Some("to")
                            && ctx.before.get(1).is_some_and(|r| !r.is_empty()) =>
                    {
                        p.rels.push(Rel::Near(Referent::Field(1)));
                    }
                    // "corners and edges within 3 mm", "the cube's edges": bands along them.
                    "edge" | "edges" | "corner" | "corners" if p.edge_clear.is_none() => p.edges = true,
                    "front" | "forward" | "distal" | "leading" | "foremost" | "frontmost" | "forwardmost" => {
                        p.end_word = Some(EndWord::Front);
                    }
                    "face" | "faces" | "facet" | "underside" | "underneath" => {
                        p.face = true;
                        if w == "underside" || w == "underneath" {
                            p.vertical = Some(false);
                        }
                        if seq(tokens, i.saturating_sub(1), &["side", w])
                            || seq(tokens, i.saturating_sub(2), &["side", "four", w])
                            || (i.saturating_sub(3)..i).any(|k| {
                                matches!(word_at(tokens, k), Some("vertical" | "lateral" | "upright" | "sideways"))
                            })
                        {
                            p.wall = true;
                            p.face = false;
                        }
                    }
                    "wall" | "walls" | "sides" | "sidewall" | "sidewalls" => p.wall = true,
                    "x" | "y" | "z" if let Some((rel, end)) = coord_at(ctx, tokens, i) => {
                        p.rels.push(rel);
                        i = end;
                        continue;
                    }
                    "from" | "between"
                        if matches!(word_at(tokens, i + 1), Some("x" | "y" | "z"))
                            && let Some((rel, end)) = coord_at(ctx, tokens, i + 1) =>
                    {
                        p.rels.push(rel);
                        i = end;
                        continue;
                    }
                    "x" | "y" | "z" if t.span.0 > 0 => {
                        // "+x", "-y": the sign stands right before the letter.
                        let text_before = ctx.text[..t.span.0].chars().last();
                        let axis = match w {
                            "x" => crate::object::Axis::X,
                            "y" => crate::object::Axis::Y,
                            _ => crate::object::Axis::Z,
                        };
                        // "perpendicular to y", "normal to the y axis", "the y faces": both sides.
                        let across = (i.saturating_sub(3)..i).any(|k| {
                            matches!(word_at(tokens, k), Some("perpendicular" | "normal" | "orthogonal" | "facing"))
                        }) || matches!(word_at(tokens, i + 1), Some("face" | "faces" | "sides"))
                            || matches!(word_at(tokens, i + 1), Some("axis"))
                                && matches!(word_at(tokens, i + 2), Some("face" | "faces" | "sides"));
                        // "the +x side facing the goal": that face.
                        if matches!(text_before, Some('+' | '-' | '−'))
                            && matches!(word_at(tokens, i + 1), Some("side" | "end"))
                        {
                            p.face = true;
                        }
                        match text_before {
                            Some('+') => p.direction = Some((axis, true)),
                            Some('-' | '−') => p.direction = Some((axis, false)),
                            Some('±') => p.axis_faces = Some(axis),
                            _ if across => p.axis_faces = Some(axis),
                            _ => {}
                        }
                        if p.axis_faces.is_some() {
                            p.face = true;
                            p.wall = false;
                        }
                    }
                    "rear" | "back" | "butt" | "proximal" | "rearmost" | "backmost" | "hindmost" => {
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
                    "ends" => p.end_word = Some(EndWord::Both),
                    "each" | "either" if matches!(word_at(tokens, i + 1), Some("end" | "ends" | "side")) => {
                        p.end_word = Some(EndWord::Both);
                        i += 2;
                        continue;
                    }
                    "both" if matches!(word_at(tokens, i + 1), Some("ends" | "sides" | "halves")) => {
                        p.end_word = Some(EndWord::Both);
                    }
                    "else" | "rest" | "remaining" | "remainder" => p.rest = true,
                    "other" if word_at(tokens, i + 1) != Some("than") => p.rest = true,
                    "end" if p.end_word.is_none() => {
                        // "the end of X" is its free end; "the X end" names an end by a part
                        // ("at the hook end"), handled as a relation.
                        if !mentions.iter().any(|m| m.end == i) {
                            p.end_word = Some(EndWord::Free);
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
                    // "its lower (rear) 60 %": the parenthesis says which way is meant.
                    "top" | "upper" | "bottom" | "lower"
                        if matches!(tokens.get(i + 1).map(|t| &t.tok), Some(Tok::Sep('(')))
                            && matches!(
                                word_at(tokens, i + 2),
                                Some("rear" | "back" | "front" | "butt" | "distal" | "proximal")
                            ) => {}
                    "top" | "upper" | "uppermost" | "above" => p.vertical = Some(true),
                    "bottom" | "lower" | "lowest" | "base" => {
                        if !mentions.iter().any(|m| m.start <= i && i < m.end) {
                            p.vertical = Some(false);
                        }
                    }
                    "outer" | "inner" | "outermost" | "innermost"
                        if matches!(tokens.get(i + 1).map(|t| &t.tok), Some(Tok::Frac(_) | Tok::Len(_)))
                            || matches!(word_at(tokens, i + 1), Some("end" | "ends" | "tip")) =>
                    {
                        // "the outer half", "the inner end": an end, by the object's centre.
                        p.end_word = Some(if w.starts_with("out") { EndWord::Outer } else { EndWord::Inner });
                        if word_at(tokens, i + 1) == Some("end") {
                            i += 1;
                        }
                    }
                    "outer" | "outside" | "exterior" | "external" | "outward" => p.side = Some(SurfaceSide::Outer),
                    "inner" | "inside" | "interior" | "internal" | "inward" => p.side = Some(SurfaceSide::Inner),
                    _ => {
                        if w.chars().count() > 1
                            && !STOP.contains(&w)
                            && !mentions.iter().any(|m| m.start <= i && i < m.end)
                        {
                            p.content_words = true;
                        }
                    }
                }
            }
        }
        i += 1;
    }
    // "the corner where it joins the bar": where the part is, not which bit of it (but "the 2 cm
    // of handle where it is riveted to the pan" says which end).
    if relative_from < usize::MAX && p.len.is_none() && p.frac.is_none() && !p.first_last && near_after_relative {
        p.rels.retain(|r| !matches!(r, Rel::Near(_)));
    }
    for (k, m) in mentions.iter().enumerate() {
        if !used[k] && m.start < relative_from && !p.subjects.contains(&m.referent) {
            p.subjects.push(m.referent);
        }
    }
    // "the rear 60 % of it": the clause before's subject.
    if p.subjects.iter().all(|s| *s == Referent::Object)
        && let Some(r) = pronoun.filter(|r| !matches!(r, Referent::Field(_)))
        && tokens[..tokens.len().min(relative_from)]
            .windows(3)
            .any(|w| !matches!(w[0].tok, Tok::Len(_)) && w[1].is("of") && matches!(w[2].word(), Some("it" | "them")))
    {
        p.subjects = vec![r];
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
    if seq(tokens, i, &["no", "more", "than"])
        || seq(tokens, i, &["not", "more", "than"])
        || matches!(word_at(tokens, i), Some("no" | "not" | "never"))
            && matches!(word_at(tokens, i + 1), Some("closer" | "nearer"))
            && word_at(tokens, i + 2) == Some("than")
    {
        return 0;
    }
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
        // "the end away from the handle": a position, not a restatement.
        let away = i > 0 && matches!(word_at(tokens, i), Some("away" | "far")) && n == 2;
        return if bare || away { n } else { 0 };
    }
    m
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum RelKind {
    Near,
    Within,
    Beyond,
    Between,
}

/// A relation word at `i`: how many tokens it takes and its kind.
fn relation_at(tokens: &[Token], i: usize) -> Option<(usize, RelKind)> {
    let near: [&[&str]; 40] = [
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
        &["in", "front", "of"],
        &["ahead", "of"],
        &["forward", "of"],
        &["right", "before"],
        &["just", "before"],
        &["before"],
        &["beside"],
        &["towards"],
        &["toward"],
        &["leading", "to"],
        &["bordering"],
        &["adjoining"],
        &["right", "behind"],
        &["just", "behind"],
        &["behind"],
        &["adjoins"],
        &["abutting"],
        &["touching"],
        &["touches"],
        &["meets"],
        &["meet"],
        &["joins"],
        &["attaches", "to"],
        &["connects", "to"],
        &["closest"],
        &["at", "the"],
        &["at", "its"],
        &["at"],
        &["from"],
    ];
    if seq(tokens, i, &["between"]) {
        return Some((1, RelKind::Between));
    }
    // "where it is riveted to the pan", "fixed to", "welded onto": where it meets it.
    if let Some(w) = word_at(tokens, i)
        && w.len() > 4
        && w.ends_with("ed")
        && matches!(word_at(tokens, i + 1), Some("to" | "into" | "onto"))
        && !matches!(w, "need" | "used" | "reached" | "exposed" | "opposed")
    {
        return Some((2, RelKind::Near));
    }
    // "a 2 cm margin around the head": within 2 cm of it.
    if matches!(word_at(tokens, i), Some("around" | "surrounding" | "round"))
        && tokens[..i].iter().rev().take(4).any(|t| matches!(t.tok, Tok::Len(_)))
    {
        return Some((1, RelKind::Within));
    }
    if seq(tokens, i, &["within"]) || seq(tokens, i, &["up", "to"]) {
        return Some((if seq(tokens, i, &["up", "to"]) { 2 } else { 1 }, RelKind::Within));
    }
    // A length followed by "from" or "away": a distance ("at least 4 cm from the head"), not an
    // amount ("at least 4 cm of shaft").
    let distance_follows = |k: usize| {
        matches!(tokens.get(k).map(|t| &t.tok), Some(Tok::Len(_)))
            && matches!(word_at(tokens, k + 1), Some("from" | "away" | "off" | "clear"))
    };
    // "closer than 3 cm to the head" (within), "no closer than 10 cm to it" (beyond).
    let closeness_follows = |k: usize| {
        matches!(tokens.get(k).map(|t| &t.tok), Some(Tok::Len(_)))
            && matches!(word_at(tokens, k + 1), Some("to" | "of" | "from"))
    };
    for b in [
        &["no", "closer", "than"][..],
        &["not", "closer", "than"],
        &["no", "nearer", "than"],
        &["not", "nearer", "than"],
        &["never", "closer", "than"],
    ] {
        if seq(tokens, i, b) && closeness_follows(i + b.len()) {
            return Some((b.len(), RelKind::Beyond));
        }
    }
    for b in [&["closer", "than"][..], &["nearer", "than"]] {
        if seq(tokens, i, b) && closeness_follows(i + b.len()) {
            return Some((b.len(), RelKind::Within));
        }
    }
    for b in [&["no", "more", "than"][..], &["not", "more", "than"], &["at", "most"], &["less", "than"], &["under"]] {
        if seq(tokens, i, b) && distance_follows(i + b.len()) {
            return Some((b.len(), RelKind::Within));
        }
    }
    for b in [&["more", "than"][..], &["at", "least"], &["further", "than"], &["farther", "than"], &["over"]] {
        if seq(tokens, i, b) && distance_follows(i + b.len()) {
            return Some((b.len(), RelKind::Beyond));
        }
    }
    // "3 cm from X" / "5 mm away from X" / "3 cm clear of X": a length then from.
    if matches!(tokens.get(i).map(|t| &t.tok), Some(Tok::Len(_))) {
        if seq(tokens, i + 1, &["away", "from"]) || seq(tokens, i + 1, &["clear", "of"]) {
            return Some((3, RelKind::Beyond));
        }
        if seq(tokens, i + 1, &["of"]) && i > 0 && word_at(tokens, i - 1) == Some("within") {
            return None;
        }
    }
    // "at least", "at most": not a place.
    if seq(tokens, i, &["at", "least"]) || seq(tokens, i, &["at", "most"]) {
        return None;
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
            Some("far" | "outer") => return Some(EndWord::Outer),
            Some("free") => return Some(EndWord::Free),
            // "next to the centre", "close to the centre of the peg": the inner end (but "near
            // its middle", "near the middle of the handle" are the subject's middle).
            Some("centre" | "center" | "middle")
                if mentions.iter().any(|m| m.referent == Referent::Object && (j + 2..=j + 3).contains(&m.start))
                    || word_at(tokens, j + 1) != Some("of")
                        && word_at(tokens, j.saturating_sub(1)) != Some("its")
                        && (from.saturating_sub(2)..from).any(|k| {
                            matches!(
                                word_at(tokens, k),
                                Some(
                                    "next"
                                        | "adjacent"
                                        | "nearest"
                                        | "closest"
                                        | "close"
                                        | "near"
                                        | "towards"
                                        | "toward"
                                )
                            )
                        }) =>
            {
                return Some(EndWord::Inner);
            }
            Some("the" | "its" | "their" | "working") => {}
            _ => return None,
        }
    }
    None
}

/// Whether an exclusion starts at `i` ("except", "other than", "but not", "excluding", …):
/// a clause of its own.
pub(super) fn starts_exclusion(tokens: &[Token], i: usize) -> bool {
    EXCLUSIONS.iter().any(|h| seq(tokens, i, h))
}

pub(super) const EXCLUSIONS: [&[&str]; 13] = [
    &["that", "is", "not"],
    &["which", "is", "not"],
    &["that", "isnt"],
    &["that", "are", "not"],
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

/// A point along the subject at `from` (within `window` words): a part, or the rear, front,
/// middle; with the index after it.
fn point_at(tokens: &[Token], from: usize, mentions: &[Mention], window: usize) -> Option<(Point, usize)> {
    if let Some(found) = joint_at(tokens, from, mentions) {
        return Some(found);
    }
    // "the end furthest from the scoop", "the end away from the head".
    let k = past_articles(tokens, from);
    if matches!(word_at(tokens, k), Some("end" | "side")) {
        let n = [&["furthest", "from"][..], &["farthest", "from"], &["away", "from"], &["opposite"], &["far", "from"]]
            .iter()
            .find(|w| seq(tokens, k + 1, w))
            .map(|w| w.len());
        if let Some(n) = n
            && let Some(m) = mentions.iter().find(|m| m.start >= k + 1 + n && m.start <= k + 3 + n)
        {
            return Some((Point::Away(m.referent), m.end));
        }
    }
    for j in from..tokens.len().min(from + window) {
        if let Some(m) = mentions.iter().find(|m| m.start == j) {
            return Some((Point::Part(m.referent), m.end));
        }
        // "the x = 0 end", "x = 0.12 m"
        if let Some(axis) = word_at(tokens, j).and_then(|w| match w {
            "x" => Some(crate::object::Axis::X),
            "y" => Some(crate::object::Axis::Y),
            "z" => Some(crate::object::Axis::Z),
            _ => None,
        }) && word_at(tokens, j + 1) == Some("eq")
            && let Some((v, end)) = match tokens.get(j + 2).map(|t| &t.tok) {
                Some(Tok::Len(v)) => Some((*v, j + 3)),
                Some(Tok::Num(v)) => Some((*v, j + 3)),
                _ => None,
            }
        {
            let end = end + usize::from(matches!(word_at(tokens, end), Some("end" | "m" | "point")));
            return Some((Point::Coord(axis, v), end));
        }
        let q = match word_at(tokens, j) {
            Some("rear" | "back" | "butt") => Point::Rear,
            Some("front" | "tip") => Point::Front,
            Some("middle" | "center" | "centre" | "midpoint" | "equator") => Point::Middle,
            // "between the free end and the corner"
            Some("free") if word_at(tokens, j + 1) == Some("end") => Point::End(EndWord::Free),
            Some("far" | "outer") if word_at(tokens, j + 1) == Some("end") => Point::End(EndWord::Outer),
            Some("inner") if word_at(tokens, j + 1) == Some("end") => Point::End(EndWord::Inner),
            _ => continue,
        };
        // "the rear end": the noun after the position.
        let end = if matches!(word_at(tokens, j + 1), Some("end" | "point")) { j + 2 } else { j + 1 };
        return Some((q, end));
    }
    None
}

/// "more than 2 cm above the table", "below the shoulder", "within 5 mm above or below its
/// middle", "lower than 1 cm below the centre": the relation and the index after it.
fn vertical_relation(
    tokens: &[Token],
    i: usize,
    mentions: &[Mention],
    used: &mut [bool],
    pronoun: Option<Referent>,
    prev_vertical: Option<bool>,
) -> Option<(Rel, usize)> {
    let w = word_at(tokens, i)?;
    let up = match w {
        "above" | "over" | "higher" => true,
        "below" | "under" | "beneath" | "lower" => false,
        _ => return None,
    };
    let mut j = i + 1;
    if matches!(w, "higher" | "lower") {
        if word_at(tokens, j) != Some("than") {
            return None;
        }
        j += 1;
        // "lower than 1 cm below the centre": the inner relation says it.
        if let Some(Tok::Len(_)) = tokens.get(j).map(|t| &t.tok)
            && matches!(word_at(tokens, j + 1), Some("above" | "below"))
        {
            return vertical_relation(tokens, j + 1, mentions, used, pronoun, prev_vertical);
        }
    }
    // "below a height of 4 cm", "above 2 cm": heights over the bottom.
    let mut k = j;
    if seq(tokens, k, &["a", "height", "of"]) {
        k += 3;
    } else if seq(tokens, k, &["height"]) {
        k += 1;
    }
    if let Some(Tok::Len(h)) = tokens.get(k).map(|t| &t.tok) {
        let rel = if up { Rel::Above(*h, Height::Bottom) } else { Rel::Below(-*h, Height::Bottom) };
        return Some((rel, k + 1));
    }
    let band = seq(tokens, j, &["or", "below"]) || seq(tokens, j, &["or", "above"]);
    if band {
        j += 2;
    }
    // The height: the table, the middle, a part, or "it".
    let mut height = None;
    let mut end = j;
    for k in j..tokens.len().min(j + 3) {
        if let Some((idx, m)) = mentions.iter().enumerate().find(|(_, m)| m.start == k) {
            used[idx] = true;
            height = Some(Height::Part(m.referent));
            end = m.end;
            break;
        }
        match word_at(tokens, k) {
            Some("table" | "ground" | "floor" | "surface") => {
                height = Some(Height::Table);
                end = k + 1;
                break;
            }
            Some("middle" | "centre" | "center" | "equator" | "midpoint" | "midline") => {
                height = Some(Height::Centre);
                end = k + 1;
                break;
            }
            // "18 cm above the base", "1 cm below the top": the subject's own bottom or top.
            Some("base" | "bottom" | "foot") => {
                height = Some(Height::Bottom);
                end = k + 1 + usize::from(matches!(word_at(tokens, k + 1), Some("face" | "surface")));
                break;
            }
            Some("top") => {
                height = Some(Height::Top);
                end = k + 1 + usize::from(matches!(word_at(tokens, k + 1), Some("face" | "surface")));
                break;
            }
            // "above mid-height", "below half its height": the middle height.
            Some("mid" | "half") if matches!(word_at(tokens, k + 1), Some("height")) => {
                height = Some(Height::Centre);
                end = k + 2;
                break;
            }
            Some("it") => {
                // "the bottom face and a strip above it": the face's height.
                height = match prev_vertical {
                    Some(true) => Some(Height::Top),
                    Some(false) => Some(Height::Bottom),
                    None => pronoun.map(Height::Part),
                };
                end = k + 1;
                break;
            }
            Some("the" | "its" | "their") => {}
            _ => break,
        }
    }
    let height = height?;
    // A length right before: "2 cm above", "more than 2 cm above", "within 5 mm above or
    // below" (not "a 1 cm band below": that is the band's height).
    let d = match i.checked_sub(1).and_then(|k| tokens.get(k)).map(|t| &t.tok) {
        Some(Tok::Len(d)) => Some(*d),
        _ => None,
    };
    let within = (i.saturating_sub(4)..i).any(|k| word_at(tokens, k) == Some("within"));
    let d = d.unwrap_or(0.0);
    let rel = if band || within && d > 0.0 {
        Rel::Band(d, height)
    } else if up {
        Rel::Above(d, height)
    } else {
        Rel::Below(d, height)
    };
    Some((rel, end))
}

/// An end named by words at `from` ("its rear end", "the butt", "its free end", "the front"):
/// the end and the index after it.
fn end_after(tokens: &[Token], from: usize) -> Option<(EndWord, usize)> {
    for k in from..tokens.len().min(from + 3) {
        let e = match word_at(tokens, k) {
            Some("rear" | "back" | "butt") => EndWord::Rear,
            Some("front" | "tip") => EndWord::Front,
            Some("free") => EndWord::Free,
            Some("outer") => EndWord::Outer,
            Some("inner") => EndWord::Inner,
            // "from its end": the end that touches nothing.
            Some("end") if k > from => EndWord::Free,
            // "3 cm to 12 cm from the origin": from the object frame's origin.
            Some("origin") => EndWord::Origin,
            Some("the" | "its" | "their") => continue,
            _ => return None,
        };
        let end = if matches!(word_at(tokens, k + 1), Some("end")) { k + 2 } else { k + 1 };
        return Some((e, end));
    }
    None
}

/// Where two parts meet, named at `from` (within a few words): "the point where X and Y meet",
/// "where X meets Y", "the joint / junction / seam between X and Y", "the join of X and Y";
/// with the index after it.
fn joint_at(tokens: &[Token], from: usize, mentions: &[Mention]) -> Option<(Point, usize)> {
    let lead = (from..tokens.len().min(from + 4)).find(|&j| {
        matches!(
            word_at(tokens, j),
            Some("where" | "joint" | "junction" | "join" | "seam" | "boundary" | "transition" | "interface")
        )
    })?;
    // Only articles and "point", "line", "place" before the lead word.
    if (from..lead).any(|j| {
        !matches!(word_at(tokens, j), Some("the" | "a" | "point" | "line" | "place" | "spot" | "of" | "at" | "on"))
    }) {
        return None;
    }
    let after: Vec<&Mention> = mentions.iter().filter(|m| m.start > lead && m.start <= lead + 8).take(2).collect();
    let [a, b] = after.as_slice() else { return None };
    if a.referent == b.referent {
        return None;
    }
    // The words between and after the two parts: "and", "meet", "meets", "join", "joins" ...
    let joined = (a.end..b.start).all(|j| {
        matches!(word_at(tokens, j), Some("and" | "the" | "meets" | "joins" | "touches" | "with" | "to" | "into"))
            || matches!(tokens[j].tok, Tok::Sep(','))
    });
    if !joined {
        return None;
    }
    let mut end = b.end;
    if matches!(word_at(tokens, end), Some("meet" | "join" | "touch" | "connect" | "each")) {
        end += 1;
        if word_at(tokens, end) == Some("other") {
            end += 1;
        }
    }
    Some((Point::Joint(a.referent, b.referent), end))
}

/// Past the words between a range of lengths and what it is measured from: "along it
/// (measured from …", "up from", "counted from".
fn skip_measuring(tokens: &[Token], mut k: usize) -> usize {
    while k < tokens.len()
        && (matches!(
            word_at(tokens, k),
            Some("up" | "along" | "measured" | "counting" | "counted" | "in" | "it" | "its" | "length" | "when")
        ) || matches!(tokens[k].tok, Tok::Sep('('))
            || matches!(tokens[k].tok, Tok::Sep(',')) && measuring_word(word_at(tokens, k + 1)))
    {
        k += 1;
    }
    k
}

/// Words that say how a length is measured ("counting from", "measured from").
pub(super) fn measuring_word(w: Option<&str>) -> bool {
    matches!(w, Some("measured" | "counted" | "counting" | "measuring" | "starting"))
}

/// "the back of the tail cap", "the far end of the handle": an end of a named part at `from`;
/// the part, the end, the index after it and the mention's index.
fn part_end_at(tokens: &[Token], from: usize, mentions: &[Mention]) -> Option<(Referent, EndWord, usize, usize)> {
    let mut k = past_articles(tokens, from);
    // "the tail end of the flashlight": the object's end at that part.
    if let Some((idx, m)) = mentions.iter().enumerate().find(|(_, m)| m.start == k)
        && matches!(m.referent, Referent::Part(_))
        && word_at(tokens, m.end) == Some("end")
        && word_at(tokens, m.end + 1) == Some("of")
    {
        let j = past_articles(tokens, m.end + 2);
        if let Some(o) = mentions.iter().find(|o| o.start == j && o.referent == Referent::Object) {
            return Some((m.referent, EndWord::Outer, o.end, idx));
        }
    }
    let e = match word_at(tokens, k)? {
        "back" | "rear" | "butt" => EndWord::Rear,
        "front" | "tip" => EndWord::Front,
        "far" | "outer" => EndWord::Outer,
        "free" => EndWord::Free,
        "inner" | "near" => EndWord::Inner,
        _ => return None,
    };
    k += 1;
    if matches!(word_at(tokens, k), Some("end" | "face" | "edge")) {
        k += 1;
    }
    if word_at(tokens, k) != Some("of") {
        return None;
    }
    k = past_articles(tokens, k + 1);
    let (idx, m) = mentions.iter().enumerate().find(|(_, m)| m.start == k)?;
    matches!(m.referent, Referent::Part(_)).then_some((m.referent, e, m.end, idx))
}

/// Object-frame coordinates at `i` (an axis letter): "x = 0.02 m to x = 0.10 m", "x between 180
/// and 220 mm", "x ∈ [0.05, 0.15] m", "x from 0.2 to 0.24", "x > 0.22 m", "z below 3 cm"; the
/// relation and the index after it. A number without a unit takes the unit written after the
/// range, else metres.
fn coord_at(ctx: &Ctx<'_>, tokens: &[Token], i: usize) -> Option<(Rel, usize)> {
    let axis = match word_at(tokens, i)? {
        "x" => crate::object::Axis::X,
        "y" => crate::object::Axis::Y,
        "z" => crate::object::Axis::Z,
        _ => return None,
    };
    // (a sign glued to the letter is a direction: "+x face")
    if tokens[i].span.0 > 0 && matches!(ctx.text[..tokens[i].span.0].chars().last(), Some('+' | '-' | '−' | '±')) {
        return None;
    }
    let mut k = i + 1;
    let skip = |k: &mut usize, words: &[&str]| {
        while word_at(tokens, *k).is_some_and(|w| words.contains(&w))
            || matches!(tokens.get(*k).map(|t| &t.tok), Some(Tok::Sep('[' | '(' | ':')))
        {
            *k += 1;
        }
    };
    // Comparisons.
    let cmp = match word_at(tokens, k) {
        Some("gt" | "ge" | "above" | "over" | "beyond" | "past") => Some(true),
        Some("lt" | "le" | "below" | "under") => Some(false),
        Some("greater" | "more" | "larger" | "higher") if word_at(tokens, k + 1) == Some("than") => {
            k += 1;
            Some(true)
        }
        Some("less" | "smaller" | "lower") if word_at(tokens, k + 1) == Some("than") => {
            k += 1;
            Some(false)
        }
        _ => None,
    };
    let number = |k: usize| -> Option<(f32, bool)> {
        match tokens.get(k).map(|t| &t.tok)? {
            Tok::Len(v) => Some((*v, true)),
            Tok::Num(v) => Some((*v, false)),
            _ => None,
        }
    };
    // The unit written after a bare number (or after the closing bracket).
    let unit_after = |k: usize| -> (f32, usize) {
        let mut j = k;
        if matches!(tokens.get(j).map(|t| &t.tok), Some(Tok::Sep(']' | ')'))) {
            j += 1;
        }
        match word_at(tokens, j) {
            Some("m" | "metre" | "metres" | "meter" | "meters") => (1.0, j + 1),
            Some("cm") => (0.01, j + 1),
            Some("mm") => (0.001, j + 1),
            _ => (1.0, k),
        }
    };
    if let Some(up) = cmp {
        k += 1;
        skip(&mut k, &["about", "eq", "than"]);
        let (v, has_unit) = number(k)?;
        let (u, end) = if has_unit { (1.0, k + 1) } else { unit_after(k + 1) };
        let v = v * u;
        let rel = if up { Rel::Coord(axis, v, f32::INFINITY) } else { Rel::Coord(axis, f32::NEG_INFINITY, v) };
        return Some((rel, end));
    }
    skip(
        &mut k,
        &[
            "eq",
            "in",
            "from",
            "between",
            "is",
            "of",
            "about",
            "approximately",
            "roughly",
            "range",
            "spanning",
            "values",
        ],
    );
    let (a, a_unit) = number(k)?;
    let mut j = k + 1;
    if !(matches!(tokens.get(j).map(|t| &t.tok), Some(Tok::Sep(',')))
        || matches!(word_at(tokens, j), Some("to" | "and" | "through" | "until")))
    {
        // One value: "beyond x = 0.22 m", "below x = 3 cm"; else not a stretch.
        let (u, end) = if a_unit { (1.0, k + 1) } else { unit_after(k + 1) };
        let v = a * u;
        return match i.checked_sub(1).and_then(|b| word_at(tokens, b)) {
            Some("beyond" | "past" | "above" | "after" | "over") => Some((Rel::Coord(axis, v, f32::INFINITY), end)),
            Some("below" | "before" | "under" | "until") => Some((Rel::Coord(axis, f32::NEG_INFINITY, v), end)),
            _ => None,
        };
    }
    j += 1;
    // "x = 0.02 m to x = 0.10 m"
    if word_at(tokens, j) == word_at(tokens, i) && word_at(tokens, j + 1) == Some("eq") {
        j += 2;
    }
    skip(&mut j, &["about", "eq"]);
    let (b, b_unit) = number(j)?;
    let (u, end) = if b_unit { (1.0, j + 1) } else { unit_after(j + 1) };
    // A bare first number takes the second's unit ("180 and 220 mm" comes as lengths already).
    let a = if a_unit { a } else { a * u };
    let b = b * u;
    Some((Rel::Coord(axis, a.min(b), a.max(b)), end))
}

/// The index past "the" / "its" at `k`.
fn past_articles(tokens: &[Token], mut k: usize) -> usize {
    while matches!(word_at(tokens, k), Some("the" | "its")) {
        k += 1;
    }
    k
}
