//! Tokens of a field's text: words, numbers with units, separators; each with its byte span in
//! the text, so that a phrase can be quoted as written.

/// What a token is.
#[derive(Clone, Debug, PartialEq)]
pub enum Tok {
    /// A lowercase word (letters, digits inside words, apostrophes dropped).
    Word(String),
    /// A number (`3`, `2.5`, `1/3`).
    Num(f32),
    /// A length in metres (`3 cm`, `5mm`, `0.1 m`, `2 inches`).
    Len(f32),
    /// A fraction of a whole (`60 %`, `two thirds`, `a quarter`, `half`).
    Frac(f32),
    /// `,` `;` `.` `(` `)` `:` `/` and the like.
    Sep(char),
}

/// A token and where it stands in the text.
#[derive(Clone, Debug, PartialEq)]
pub struct Token {
    /// The token.
    pub tok: Tok,
    /// Byte range in the text.
    pub span: (usize, usize),
}

impl Token {
    /// The word, if it is one.
    pub fn word(&self) -> Option<&str> {
        match &self.tok {
            Tok::Word(w) => Some(w),
            _ => None,
        }
    }

    /// Whether it is the word `w`.
    pub fn is(&self, w: &str) -> bool {
        self.word() == Some(w)
    }
}

/// The most tokens read from one field (a longer field is cut, with a warning).
pub const MAX_TOKENS: usize = 4000;

/// Splits a text into tokens (lowercase words; hyphens and underscores split words).
pub fn tokenize(text: &str) -> Vec<Token> {
    let mut raw: Vec<Token> = Vec::new();
    let mut chars = text.char_indices().peekable();
    while let Some(&(i, c)) = chars.peek() {
        if raw.len() > MAX_TOKENS {
            break;
        }
        if c.is_alphabetic() {
            let mut w = String::new();
            let mut end = i;
            while let Some(&(j, d)) = chars.peek() {
                if d.is_alphanumeric() || d == '\'' || d == '’' {
                    if d != '\'' && d != '’' {
                        w.extend(d.to_lowercase());
                    }
                    end = j + d.len_utf8();
                    chars.next();
                } else {
                    break;
                }
            }
            // "hook's" → "hook" (the possessive), "it's" stays "its".
            let w = w.strip_suffix('s').filter(|_| text[i..end].ends_with("'s") || text[i..end].ends_with("’s"));
            let w = w.map(str::to_owned).unwrap_or_else(|| {
                text[i..end].chars().filter(|c| *c != '\'' && *c != '’').flat_map(char::to_lowercase).collect()
            });
            raw.push(Token { tok: Tok::Word(w), span: (i, end) });
        } else if c.is_ascii_digit() || (c == '.' && next_is_digit(text, i)) {
            let mut end = i;
            while let Some(&(j, d)) = chars.peek() {
                if d.is_ascii_digit() || d == '.' && next_is_digit(text, j) {
                    end = j + 1;
                    chars.next();
                } else {
                    break;
                }
            }
            let mut value: f32 = text[i..end].parse().unwrap_or(f32::NAN);
            // 1/3, 2/3: a fraction.
            if text[end..].starts_with('/') && text[end + 1..].starts_with(|c: char| c.is_ascii_digit()) {
                let rest = &text[end + 1..];
                let n = rest.find(|c: char| !c.is_ascii_digit()).unwrap_or(rest.len());
                if let Ok(d) = rest[..n].parse::<f32>()
                    && d > 0.0
                {
                    value /= d;
                    for _ in 0..=n {
                        chars.next();
                    }
                    end += 1 + n;
                    raw.push(Token { tok: Tok::Frac(value), span: (i, end) });
                    continue;
                }
            }
            raw.push(Token { tok: Tok::Num(value), span: (i, end) });
            // "2-9 cm", "2–9 cm": a range.
            let rest = &text[end..];
            if let Some(dash) = rest.strip_prefix('-').or_else(|| rest.strip_prefix('–'))
                && dash.starts_with(|c: char| c.is_ascii_digit())
            {
                let n = rest.len() - dash.len();
                raw.push(Token { tok: Tok::Word("to".into()), span: (end, end + n) });
                for _ in 0..1 {
                    chars.next();
                }
            }
        } else if (c == '+' && !text[i + 1..].starts_with(['x', 'y', 'z', 'X', 'Y', 'Z'])) || c == '&' {
            raw.push(Token { tok: Tok::Sep(','), span: (i, i + 1) });
            chars.next();
        } else if c == '±' && !text[i + c.len_utf8()..].starts_with(['x', 'y', 'z', 'X', 'Y', 'Z']) {
            // "±2 cm" (a "±y" stays the axis' sign, read from the text).
            raw.push(Token { tok: Tok::Word("plusminus".into()), span: (i, i + c.len_utf8()) });
            chars.next();
        } else if c == '→' || matches!(c, '-' | '=') && text[i + 1..].starts_with('>') {
            // "edge -> front half of the blade": what it comes to, a restatement.
            let n = if c == '→' { c.len_utf8() } else { 2 };
            raw.push(Token { tok: Tok::Sep('-'), span: (i, i + n) });
            for _ in 0..(if c == '→' { 1 } else { 2 }) {
                chars.next();
            }
        } else if matches!(c, '—' | '–') || c == '-' && text[..i].ends_with(' ') && text[i + 1..].starts_with(' ') {
            // A dash between numbers is a range ("2 – 9 cm"); between words it sets off an
            // aside or a list, like a comma.
            let between_numbers = matches!(raw.last().map(|t| &t.tok), Some(Tok::Num(_)))
                && text[i + c.len_utf8()..].trim_start().starts_with(|d: char| d.is_ascii_digit());
            let tok = if between_numbers { Tok::Word("to".into()) } else { Tok::Sep('-') };
            raw.push(Token { tok, span: (i, i + c.len_utf8()) });
            chars.next();
        } else if matches!(c, '=' | '>' | '<' | '≥' | '≤' | '∈' | '≈') {
            // Comparisons of coordinates: "x > 0.22 m", "x ∈ [0.05, 0.15]", "x = 0.02".
            let n = c.len_utf8();
            let eq_after = text[i + n..].starts_with('=');
            let w = match (c, eq_after) {
                ('>', true) | ('≥', _) => "ge",
                ('>', false) => "gt",
                ('<', true) | ('≤', _) => "le",
                ('<', false) => "lt",
                ('∈', _) => "in",
                ('≈', _) => "about",
                _ => "eq",
            };
            let len = n + usize::from(eq_after && matches!(c, '>' | '<'));
            raw.push(Token { tok: Tok::Word(w.into()), span: (i, i + len) });
            for _ in 0..1 + usize::from(len > n) {
                chars.next();
            }
        } else if c == '%' {
            raw.push(Token { tok: Tok::Word("percent".into()), span: (i, i + 1) });
            chars.next();
        } else if matches!(c, ',' | ';' | '.' | '(' | ')' | ':' | '/' | '!' | '?' | '\n' | '[' | ']' | '{' | '}') {
            raw.push(Token { tok: Tok::Sep(if c == '\n' { ';' } else { c }), span: (i, i + c.len_utf8()) });
            chars.next();
        } else {
            chars.next();
        }
    }
    combine(raw)
}

fn next_is_digit(text: &str, i: usize) -> bool {
    text[i + 1..].starts_with(|c: char| c.is_ascii_digit())
}

/// Metres per unit word.
fn unit(w: &str) -> Option<f64> {
    Some(match w {
        "m" | "meter" | "meters" | "metre" | "metres" => 1.0,
        "cm" | "centimeter" | "centimeters" | "centimetre" | "centimetres" => 0.01,
        "mm" | "millimeter" | "millimeters" | "millimetre" | "millimetres" => 0.001,
        "inch" | "inches" => 0.0254,
        _ => return None,
    })
}

fn number_word(w: &str) -> Option<f32> {
    Some(match w {
        "one" | "a" | "an" => 1.0,
        "two" => 2.0,
        "three" => 3.0,
        "four" => 4.0,
        "five" => 5.0,
        "six" => 6.0,
        "seven" => 7.0,
        "eight" => 8.0,
        "nine" => 9.0,
        "ten" => 10.0,
        "eleven" => 11.0,
        "twelve" => 12.0,
        "thirteen" => 13.0,
        "fourteen" => 14.0,
        "fifteen" => 15.0,
        "sixteen" => 16.0,
        "seventeen" => 17.0,
        "eighteen" => 18.0,
        "nineteen" => 19.0,
        "twenty" => 20.0,
        "thirty" => 30.0,
        "forty" => 40.0,
        "fifty" => 50.0,
        _ => return None,
    })
}

fn fraction_word(w: &str) -> Option<f32> {
    Some(match w {
        "half" | "halves" => 2.0,
        "third" | "thirds" => 3.0,
        "quarter" | "quarters" | "fourth" | "fourths" => 4.0,
        "fifth" | "fifths" => 5.0,
        "tenth" | "tenths" => 10.0,
        _ => return None,
    })
}

/// Joins numbers with their units (`3 cm` → a length, `60 percent` → a fraction, `two thirds`
/// → a fraction, a bare `half` → one half).
fn combine(raw: Vec<Token>) -> Vec<Token> {
    let mut out: Vec<Token> = Vec::with_capacity(raw.len());
    let mut i = 0;
    while i < raw.len() {
        let t = &raw[i];
        let next = raw.get(i + 1);
        let num = match &t.tok {
            Tok::Num(v) => Some(*v),
            Tok::Word(w) => number_word(w),
            _ => None,
        };
        // "5 and 10 cm", "3 to 9 cm": the first number takes the second's unit.
        if let (Tok::Num(v), Some(conj), Some(Tok::Num(_)), Some(u)) = (
            &t.tok,
            raw.get(i + 1).and_then(Token::word),
            raw.get(i + 2).map(|t| &t.tok),
            raw.get(i + 3).and_then(Token::word).and_then(unit),
        ) && matches!(conj, "and" | "to" | "or")
        {
            out.push(Token { tok: Tok::Len((f64::from(*v) * u) as f32), span: t.span });
            i += 1;
            continue;
        }
        // "40 per cent"
        if let (Tok::Num(v), Some("per"), Some("cent")) =
            (&t.tok, raw.get(i + 1).and_then(Token::word), raw.get(i + 2).and_then(Token::word))
        {
            out.push(Token { tok: Tok::Frac(v / 100.0), span: (t.span.0, raw[i + 2].span.1) });
            i += 3;
            continue;
        }
        // "half a centimetre", "half a cm", "half centimetre": half the unit.
        if t.is("half") {
            let k = i + 1 + usize::from(raw.get(i + 1).is_some_and(|n| n.is("a")));
            if let Some(u) = raw.get(k).and_then(Token::word).and_then(unit) {
                out.push(Token { tok: Tok::Len((0.5 * u) as f32), span: (t.span.0, raw[k].span.1) });
                i = k + 1;
                continue;
            }
        }
        if let (Some(v), Some(n)) = (num, next) {
            let span = (t.span.0, n.span.1);
            if let Some(w) = n.word() {
                if let Some(u) = unit(w) {
                    out.push(Token { tok: Tok::Len((f64::from(v) * u) as f32), span });
                    i += 2;
                    continue;
                }
                if w == "percent" && matches!(t.tok, Tok::Num(_)) {
                    out.push(Token { tok: Tok::Frac(v / 100.0), span });
                    i += 2;
                    continue;
                }
                if let Some(d) = fraction_word(w) {
                    // "a half", "two thirds", "one quarter"; "a third of".
                    out.push(Token { tok: Tok::Frac(v / d), span });
                    i += 2;
                    continue;
                }
            }
        }
        // "3cm" written as one word: a number glued to a unit is split by the lexer already
        // (digits then letters), so only bare words are left here.
        // "the last centimetre": one of the unit.
        if let Some(w) = t.word()
            && let Some(u) = unit(w).filter(|_| w.len() > 2)
        {
            out.push(Token { tok: Tok::Len(u as f32), span: t.span });
            i += 1;
            continue;
        }
        if let Some(w) = t.word()
            && matches!(w, "half" | "halves" | "third" | "quarter" | "fifth" | "tenth")
            && let Some(d) = fraction_word(w)
        {
            out.push(Token { tok: Tok::Frac(1.0 / d), span: t.span });
            i += 1;
            continue;
        }
        out.push(t.clone());
        i += 1;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn toks(s: &str) -> Vec<Tok> {
        tokenize(s).into_iter().map(|t| t.tok).collect()
    }

    #[test]
    fn lengths_fractions_and_words() {
        assert_eq!(toks("first 3 cm"), vec![Tok::Word("first".into()), Tok::Len(0.03)]);
        assert_eq!(toks("5mm"), vec![Tok::Len(0.005)]);
        assert_eq!(toks("the 60 % nearest")[1], Tok::Frac(0.6));
        assert_eq!(toks("rear two thirds")[1], Tok::Frac(2.0 / 3.0));
        assert_eq!(toks("1/3 of")[0], Tok::Frac(1.0 / 3.0));
        assert_eq!(toks("the hook's tip")[1], Tok::Word("hook".into()));
        assert_eq!(toks("middle-to-rear").len(), 3);
        assert_eq!(toks("upper half")[1], Tok::Frac(0.5));
        assert_eq!(toks("40 per cent")[0], Tok::Frac(0.4));
        assert_eq!(toks("half a centimetre")[0], Tok::Len(0.005));
        assert_eq!(toks("twelve mm")[0], Tok::Len(0.012));
        assert_eq!(toks("x >= 0.2")[1], Tok::Word("ge".into()));
        assert_eq!(toks("x ≤ 3 cm")[1], Tok::Word("le".into()));
        assert_eq!(toks("x ∈ [0.05, 0.15]")[1], Tok::Word("in".into()));
    }
}
