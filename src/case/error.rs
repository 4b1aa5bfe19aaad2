//! Errors a user sees when a case file is wrong: each names the key, the value and what was
//! expected, with the line and column where the parser knows them.

use std::fmt;
use std::path::PathBuf;

/// Where in the case file a problem sits.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Location {
    pub line: usize,
    pub column: usize,
}

impl Location {
    /// Line and column (both 1-based) of byte offset `offset` in `src`.
    pub fn from_offset(src: &str, offset: usize) -> Self {
        let offset = offset.min(src.len());
        let before = &src[..offset];
        let line = before.matches('\n').count() + 1;
        let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
        Location { line, column }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum CaseError {
    #[error("cannot read case file {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The TOML does not parse, or does not fit the case schema (unknown or missing key,
    /// wrong type). The message comes from the TOML parser and carries line and column.
    #[error("{origin}: {message}")]
    Parse { origin: String, message: String },
    /// A value that parses but is not acceptable.
    #[error("{origin}{}: `{key}`: {message}", .location.as_ref().map(|l| format!(":{}:{}", l.line, l.column)).unwrap_or_default())]
    Invalid {
        origin: String,
        location: Option<Location>,
        key: String,
        message: String,
    },
}

impl CaseError {
    /// The key the error is about, where there is one.
    pub fn key(&self) -> Option<&str> {
        match self {
            CaseError::Invalid { key, .. } => Some(key),
            _ => None,
        }
    }
}

/// Collects the context needed to turn a span into a located error.
pub(crate) struct Reporter<'a> {
    pub origin: String,
    pub src: &'a str,
}

impl Reporter<'_> {
    pub fn at(
        &self,
        span: Option<std::ops::Range<usize>>,
        key: impl Into<String>,
        message: impl fmt::Display,
    ) -> CaseError {
        CaseError::Invalid {
            origin: self.origin.clone(),
            location: span.map(|s| Location::from_offset(self.src, s.start)),
            key: key.into(),
            message: message.to_string(),
        }
    }
}
