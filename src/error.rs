//! Errors: every one names where it happened.
//!
//! Libraries return these typed values; only `main` turns them into an exit code.

use std::fmt;
use std::path::PathBuf;

/// A place in a source file, 1-based, counted in characters.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct SourcePos {
    /// Line number, starting at 1 (0: the place is not known).
    pub line: u32,
    /// Column number, starting at 1 (in characters, not bytes).
    pub col: u32,
    /// For a primitive of a RON file, whose reader keeps no positions past
    /// parsing: 1 + the primitive's ordinal among the file's primitives, so
    /// that an error found later can be placed by reading the file again
    /// (`load::place`). 0 otherwise.
    pub ron_leaf: u32,
}

impl SourcePos {
    /// A position at `line`, `col` (both 1-based).
    #[must_use]
    pub const fn new(line: u32, col: u32) -> Self {
        Self { line, col, ron_leaf: 0 }
    }

    /// The unknown place of the `ordinal`-th primitive (from 0) of a RON
    /// file.
    #[must_use]
    pub const fn ron_leaf(ordinal: u32) -> Self {
        Self { line: 0, col: 0, ron_leaf: ordinal.saturating_add(1) }
    }
}

impl fmt::Display for SourcePos {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}", self.line, self.col)
    }
}

/// An error that stops a model from loading or a query from running.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Bad input at a known place in a named file (line 0: place unknown).
    #[error("{}", located(file, pos, message))]
    At {
        /// The file (or `<stdin>`).
        file: String,
        /// Where in it.
        pos: SourcePos,
        /// What was expected, and what was found.
        message: String,
    },
    /// A file that could not be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The path involved.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// An output file that could not be written (whatever was at its path
    /// before is left as it was).
    #[error("cannot write {}: {source}", path.display())]
    Write {
        /// The path of the output.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A request that cannot be carried out, not tied to a place in a file
    /// (for example an unknown file extension or a bad command-line value).
    #[error("{0}")]
    Usage(String),
}

fn located(file: &str, pos: &SourcePos, message: &str) -> String {
    if pos.line == 0 { format!("{file}: {message}") } else { format!("{file}:{pos}: {message}") }
}

impl Error {
    /// An error at `pos` in `file`.
    #[must_use]
    pub fn at(file: &str, pos: SourcePos, message: impl Into<String>) -> Self {
        Self::At { file: file.to_owned(), pos, message: message.into() }
    }
}

/// A geometric value that is out of range (for example a negative radius
/// or a singular matrix). Parsers attach the file and position.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct GeomError(pub String);

/// Result alias for this crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;
