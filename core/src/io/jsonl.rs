//! JSON Lines files that a writer appends to line by line (episode records, trajectory
//! sidecars): the valid prefix, a torn last line, a missing final newline.

use crate::Result;

/// A problem with one line of a JSON Lines file that did not stop the reading.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LineIssue {
    /// One-based line number.
    pub line: usize,
    /// What is wrong.
    pub message: String,
}

/// The parsed lines of a JSON Lines file and how the file ends.
#[derive(Clone, Debug, PartialEq)]
pub struct JsonLines<T> {
    /// The complete, valid items, in file order.
    pub items: Vec<T>,
    /// The byte length of the valid prefix: everything up to and including the last complete
    /// line (a leading byte order mark counts). A writer that appends must first cut the file to
    /// this length.
    pub valid_len: usize,
    /// A last line without a newline that does not parse (what an interrupted writer leaves),
    /// ignored.
    pub truncated_tail: Option<LineIssue>,
    /// The last item parses but its newline is missing: a writer that appends must write a
    /// newline first (after cutting the file to [`Self::valid_len`]).
    pub missing_newline: bool,
}

/// Parses JSON Lines with `parse(line, row)` (`row` zero-based). Blank lines are skipped; a last
/// line without a newline that does not parse is reported in [`JsonLines::truncated_tail`];
/// any other line that does not parse is the error `parse` returned. A leading UTF-8 byte order
/// mark is skipped.
///
/// ```
/// use gtpfa::io::jsonl::parse_json_lines;
/// let parse = |l: &str, _row: usize| l.trim().parse::<u32>().map_err(|e| gtpfa::Error::parse("number", e));
/// let f = parse_json_lines("1\n\n2\n3", parse).unwrap();
/// assert_eq!((f.items, f.missing_newline, f.valid_len), (vec![1, 2, 3], true, 6));
/// let torn = parse_json_lines("1\nx", parse).unwrap();
/// assert_eq!((torn.items, torn.valid_len, torn.truncated_tail.unwrap().line), (vec![1], 2, 2));
/// assert!(parse_json_lines("x\n1\n", parse).is_err());
/// ```
pub fn parse_json_lines<T>(text: &str, mut parse: impl FnMut(&str, usize) -> Result<T>) -> Result<JsonLines<T>> {
    let mut out = JsonLines { items: Vec::new(), valid_len: 0, truncated_tail: None, missing_newline: false };
    let body = super::strip_bom(text);
    let mut offset = text.len() - body.len();
    out.valid_len = offset;
    for (row, chunk) in body.split_inclusive('\n').enumerate() {
        let complete = chunk.ends_with('\n');
        let line = chunk.trim_end_matches(['\n', '\r']);
        if line.trim().is_empty() {
            if complete {
                offset += chunk.len();
                out.valid_len = offset;
            }
            continue;
        }
        match parse(line, row) {
            Ok(item) => {
                out.items.push(item);
                offset += chunk.len();
                out.valid_len = offset;
                out.missing_newline = !complete;
            }
            Err(e) if !complete => {
                out.truncated_tail =
                    Some(LineIssue { line: row + 1, message: format!("truncated last line ignored: {e}") });
            }
            Err(e) => return Err(e),
        }
    }
    Ok(out)
}
