//! The error type of the core.
//!
//! Errors say *what* is wrong and *where*: the row and the field of a record, the piece of an
//! object, the name that was not found together with the names that exist. The core never sees a
//! file name; callers that read files add it (the CLI does, with `anyhow::Context`).

use std::fmt;

/// Where in an input a problem was found.
#[derive(Clone, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Location {
    /// Zero-based row (record, candidate, piece) index, when the input has rows.
    pub row: Option<usize>,
    /// The field within the row, e.g. `rotation` or `width`.
    pub field: Option<String>,
}

impl Location {
    /// A location naming a row only.
    pub fn row(row: usize) -> Self {
        Self { row: Some(row), field: None }
    }

    /// A location naming a row and a field.
    pub fn field(row: usize, field: impl Into<String>) -> Self {
        Self { row: Some(row), field: Some(field.into()) }
    }
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (&self.row, &self.field) {
            (Some(r), Some(field)) => write!(f, "row {r}, field `{field}`"),
            (Some(r), None) => write!(f, "row {r}"),
            (None, Some(field)) => write!(f, "field `{field}`"),
            (None, None) => write!(f, "input"),
        }
    }
}

/// Everything that can go wrong in the core.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A value is present but not acceptable (NaN, negative width, not a rotation, …).
    #[error("{location}: {message}")]
    Invalid {
        /// Where the bad value is.
        location: Location,
        /// What is wrong with it.
        message: String,
    },
    /// The input could not be parsed at all (bad header, truncated data, syntax error).
    #[error("{format} parse error: {message}")]
    Parse {
        /// The format being parsed, e.g. `npy`, `OBJ`, `STL`, `TOML`.
        format: &'static str,
        /// What went wrong.
        message: String,
    },
    /// A name (task, part, gripper, mark) does not exist.
    #[error("unknown {kind} `{name}`; known: {}", known.join(", "))]
    Unknown {
        /// What kind of thing was looked up.
        kind: &'static str,
        /// The name asked for.
        name: String,
        /// The names that exist.
        known: Vec<String>,
    },
}

impl Error {
    /// Shorthand for [`Error::Invalid`].
    pub fn invalid(location: Location, message: impl Into<String>) -> Self {
        Self::Invalid { location, message: message.into() }
    }

    /// Shorthand for [`Error::Parse`].
    pub fn parse(format: &'static str, message: impl fmt::Display) -> Self {
        Self::Parse { format, message: message.to_string() }
    }

    /// Shorthand for [`Error::Unknown`].
    pub fn unknown<S: AsRef<str>>(kind: &'static str, name: &str, known: impl IntoIterator<Item = S>) -> Self {
        Self::Unknown { kind, name: name.to_owned(), known: known.into_iter().map(|s| s.as_ref().to_owned()).collect() }
    }
}

/// The result type of the core.
pub type Result<T, E = Error> = std::result::Result<T, E>;
