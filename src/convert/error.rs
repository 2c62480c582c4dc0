//! Errors of the lab-log readers: each names the file and, for text formats, the line and
//! column, so a lab engineer can open the file at the spot.

use std::path::PathBuf;

use thiserror::Error;

#[derive(Debug, Error)]
pub enum ConvertError {
    #[error("{path}: cannot read: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A text field that cannot be used. `column` is the column's name where the file has one,
    /// else its 1-based number.
    #[error("{path}: line {line}, column {column}: {problem}")]
    Field {
        path: PathBuf,
        line: usize,
        column: String,
        problem: String,
    },
    /// A problem with the file as a whole or at a byte offset (binary formats).
    #[error("{path}: {problem}")]
    Format { path: PathBuf, problem: String },
}

pub type Result<T, E = ConvertError> = std::result::Result<T, E>;
