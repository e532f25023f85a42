//! What words name on one object: its parts (names, aliases, the distinctive words of their
//! names, their colours in the Set-of-Mark image) and the object itself.

use super::tokens::Token;
use crate::object::ObjectModel;

/// What a mention refers to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Referent {
    /// Part `k`.
    Part(usize),
    /// The whole object.
    Object,
    /// What another field grounded to: 0 preferred, 1 forbidden, 2 buffer ("next to the
    /// forbidden zone", "between the preferred region and the head").
    Field(u8),
}

/// How surely a phrase names its referent (higher wins when two phrases overlap).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Strength {
    /// A word only that part's description uses ("button" for a tail cap "with the on/off
    /// button").
    Described,
    Colour,
    Object,
    Token,
    Name,
}

/// A phrase (a sequence of words) and what it names.
#[derive(Clone, Debug)]
struct Entry {
    words: Vec<String>,
    referent: Referent,
    strength: Strength,
}

/// A mention found in a clause: token range and referent.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Mention {
    /// First token.
    pub start: usize,
    /// One past the last token.
    pub end: usize,
    /// What it names.
    pub referent: Referent,
}

/// Words that say *which bit* of something, never which part on their own.
pub const GENERIC: [&str; 31] = [
    "end", "ends", "part", "parts", "side", "sides", "half", "section", "portion", "area", "region", "piece",
    "surface", "bit", "zone", "segment", "top", "bottom", "front", "rear", "back", "middle", "center", "centre", "tip",
    "l", "the", "of", "a", "v1", "shaped",
];

/// Words of part descriptions that say nothing about which part: function words, verbs of
/// holding and use, sizes and directions.
const DESCRIPTION_STOP: [&str; 76] = [
    "wall",
    "walls",
    "face",
    "faces",
    "surface",
    "surfaces",
    "edge",
    "edges",
    "base",
    "bottom",
    "underside",
    "corner",
    "corners",
    "sides",
    "that",
    "this",
    "with",
    "where",
    "which",
    "from",
    "into",
    "onto",
    "over",
    "under",
    "along",
    "between",
    "around",
    "about",
    "their",
    "there",
    "they",
    "them",
    "your",
    "when",
    "while",
    "comes",
    "come",
    "does",
    "goes",
    "holds",
    "hold",
    "held",
    "used",
    "uses",
    "grasp",
    "grip",
    "grips",
    "touch",
    "sits",
    "sit",
    "lies",
    "lying",
    "long",
    "short",
    "wide",
    "thin",
    "thick",
    "large",
    "small",
    "big",
    "wider",
    "narrow",
    "round",
    "flat",
    "straight",
    "towards",
    "toward",
    "away",
    "front",
    "rear",
    "outer",
    "inner",
    "upper",
    "lower",
    "part",
    "parts",
];

/// Words that name the whole object whatever it is.
const OBJECT_WORDS: [&str; 10] =
    ["object", "item", "thing", "whole", "entire", "everything", "anything", "all", "anywhere", "everywhere"];

/// Kinds of objects and their synonyms: a word of the object's name or description found here
/// names the object, and so do its synonyms.
const KINDS: [&[&str]; 16] = [
    &["cup", "mug", "glass", "beaker", "tumbler"],
    &["bottle", "flask", "jar", "vial"],
    &["hammer", "mallet"],
    &["tool", "implement", "utensil"],
    &["peg", "stick", "rod", "block", "bar"],
    &["cube", "block", "box"],
    &["sphere", "ball"],
    &["bin", "tray", "container", "box"],
    &["knife", "blade"],
    &["spatula", "turner"],
    &["screwdriver", "driver"],
    &["wrench", "spanner"],
    &["pan", "pot", "saucepan", "skillet"],
    &["spoon", "ladle"],
    &["kettle", "teapot", "jug", "pitcher"],
    &["brush", "broom"],
];

/// Kinds of parts and their usual other names.
const PART_KINDS: [&[&str]; 10] = [
    &["body", "barrel", "vessel", "main body", "housing", "casing"],
    &["handle", "grip", "haft", "helve", "hilt"],
    &["neck", "throat", "bottleneck"],
    &["cap", "lid", "closure", "stopper"],
    &["rim", "lip", "brim", "mouth"],
    &["shaft", "shank", "rod", "stem"],
    &["head", "striking head"],
    &["blade", "cutting edge"],
    &["spout", "nozzle"],
    &["base", "foot", "stand"],
];

/// The phrases of one object.
#[derive(Clone, Debug)]
pub struct Lexicon {
    entries: Vec<Entry>,
}

fn words_of(s: &str) -> Vec<String> {
    s.split(|c: char| !c.is_alphanumeric()).filter(|w| !w.is_empty()).map(str::to_lowercase).collect()
}

impl Lexicon {
    /// The phrases of `object`.
    pub fn new(object: &ObjectModel) -> Self {
        let mut entries = Vec::new();
        let names: Vec<Vec<String>> = object.parts().iter().map(|n| words_of(n)).collect();
        for (k, w) in names.iter().enumerate() {
            entries.push(Entry { words: w.clone(), referent: Referent::Part(k), strength: Strength::Name });
            for a in object.part_aliases(k) {
                entries.push(Entry { words: words_of(a), referent: Referent::Part(k), strength: Strength::Name });
            }
        }
        // The distinctive words of multi-word names: `root` of `hook_root` (not `hook`, another
        // part's whole name), `red` of `red_end`.
        for (k, w) in names.iter().enumerate() {
            if w.len() < 2 {
                continue;
            }
            for word in w {
                let generic = GENERIC.contains(&word.as_str()) || word.len() < 3;
                let whole_name_elsewhere =
                    names.iter().enumerate().any(|(j, n)| j != k && n.len() == 1 && &n[0] == word);
                let shared = names.iter().enumerate().any(|(j, n)| j != k && n.contains(word));
                if !(generic || whole_name_elsewhere || shared) {
                    entries.push(Entry {
                        words: vec![word.clone()],
                        referent: Referent::Part(k),
                        strength: Strength::Token,
                    });
                }
            }
        }
        // The object: its name's words and the noun its description starts with ("… peg:",
        // "… tool (red)"), plus the words for any object.
        let part_words: Vec<&String> = names.iter().flatten().collect();
        let mut object_words: Vec<String> = words_of(&object.name);
        if let Some(d) = object.spec.description.as_deref() {
            let head = d.split(['(', ':', ',', ';']).next().unwrap_or("");
            if let Some(last) = words_of(head).pop() {
                object_words.push(last);
            }
        }
        // Their synonyms ("cup": "mug").
        let kinds: Vec<String> = object_words
            .iter()
            .flat_map(|w| {
                KINDS.iter().filter(|k| k.contains(&w.as_str())).flat_map(|k| k.iter().map(|s| (*s).to_owned()))
            })
            .collect();
        object_words.extend(kinds);
        object_words.extend(OBJECT_WORDS.iter().map(|w| (*w).to_owned()));
        for w in object_words {
            // Task verbs in names ("peg_poke", "cube_pick") name no object.
            const VERBS: [&str; 16] = [
                "pick", "place", "push", "pull", "poke", "lift", "stack", "pour", "grasp", "hold", "open", "close",
                "move", "put", "insert", "turn",
            ];
            if VERBS.contains(&w.as_str()) {
                continue;
            }
            if w.len() >= 3 && !GENERIC.contains(&w.as_str()) && !part_words.contains(&&w) {
                entries.push(Entry { words: vec![w], referent: Referent::Object, strength: Strength::Object });
            }
        }
        // Common other names of common parts ("barrel" for a body, "lid" for a cap), weaker
        // than anything the object file says.
        for (k, w) in names.iter().enumerate() {
            for group in PART_KINDS {
                if w.len() == 1 && group.contains(&w[0].as_str()) {
                    for syn in group.iter() {
                        if !names.iter().any(|n| n.len() == 1 && n[0] == *syn) {
                            entries.push(Entry {
                                words: words_of(syn),
                                referent: Referent::Part(k),
                                strength: Strength::Object,
                            });
                        }
                    }
                }
            }
        }
        // Words only one part's description uses ("wooden" for "the wooden grip you hold"),
        // weaker than anything else.
        let described: Vec<Vec<String>> = (0..names.len())
            .map(|k| {
                object
                    .part_description(k)
                    .map(words_of)
                    .unwrap_or_default()
                    .into_iter()
                    .filter(|w| {
                        w.len() >= 4
                            && w.chars().all(char::is_alphabetic)
                            && !GENERIC.contains(&w.as_str())
                            && !DESCRIPTION_STOP.contains(&w.as_str())
                    })
                    .collect()
            })
            .collect();
        let named: Vec<String> = entries.iter().flat_map(|e| e.words.clone()).collect();
        for (k, words) in described.iter().enumerate() {
            for w in words {
                let elsewhere = described.iter().enumerate().any(|(j, d)| j != k && d.contains(w));
                if !elsewhere && !named.contains(w) && !entries.iter().any(|e| e.words == [w.clone()]) {
                    entries.push(Entry {
                        words: vec![w.clone()],
                        referent: Referent::Part(k),
                        strength: Strength::Described,
                    });
                }
            }
        }
        // The colours the image paints the parts in (weakest: a part's own words win).
        for k in 0..names.len() {
            let colour = crate::palette::part_colour(k).0.to_owned();
            entries.push(Entry { words: vec![colour], referent: Referent::Part(k), strength: Strength::Colour });
        }
        Self { entries }
    }

    /// The mentions in `tokens`, left to right: at each position the longest phrase (the
    /// strongest among equally long ones); plural `s` and `es` are tried too.
    pub fn mentions(&self, tokens: &[Token]) -> Vec<Mention> {
        let mut out = Vec::new();
        let mut i = 0;
        while i < tokens.len() {
            let mut best: Option<(usize, Strength, Referent)> = None;
            for e in &self.entries {
                let n = e.words.len();
                if i + n > tokens.len() {
                    continue;
                }
                let ok = e.words.iter().enumerate().all(|(j, w)| tokens[i + j].word().is_some_and(|t| same_word(t, w)));
                if ok && best.is_none_or(|(bn, bs, _)| n > bn || (n == bn && e.strength > bs)) {
                    best = Some((n, e.strength, e.referent));
                }
            }
            match best {
                Some((n, strength, referent)) => {
                    out.push((Mention { start: i, end: i + n, referent }, strength));
                    i += n;
                }
                None => i += 1,
            }
        }
        // A colour word names a part only when no part's own word is next to it ("the blue
        // sleeve" of a wrench is its handle's sleeve, whatever part the image paints blue).
        let keep: Vec<bool> = out
            .iter()
            .map(|(m, st)| {
                *st != Strength::Colour
                    || !out.iter().any(|(o, os)| *os != Strength::Colour && (o.start == m.end || o.end == m.start))
            })
            .collect();
        out.into_iter().zip(keep).filter(|(_, k)| *k).map(|((m, _), _)| m).collect()
    }
}

/// `t` (from the text) is the word `w` or its plural.
fn same_word(t: &str, w: &str) -> bool {
    t == w || t.strip_suffix('s') == Some(w) || t.strip_suffix("es") == Some(w)
}
