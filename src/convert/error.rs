//! Errors of the lab-log readers: each names the file and, for text formats, the line and
//! column, so a lab engineer can open the file at the spot.

use std::path::PathBuf;

use thiserror::Error;

/// An error reading a lab log (IMU log, QTM export) or a run sheet, or using it with the rig.
#[derive(Debug, Error)]
pub enum ConvertError {
    /// The file cannot be opened or read.
    #[error("{path}: cannot read: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// A text field that cannot be used. `column` is the column's name where the file has one,
    /// else its 1-based number.
    #[error("{path}: line {line}, column {column}: {problem}")]
    Field {
        /// The file.
        path: PathBuf,
        /// The line in the file, 1-based, counting every line (blank and comment lines too).
        line: usize,
        /// The column's header name, or its 1-based number where it has none (empty name, extra field).
        column: String,
        /// What is wrong with the field.
        problem: String,
    },
    /// A problem with the file as a whole or at a byte offset (binary formats).
    #[error("{path}: {problem}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong, with the byte offset where there is one.
        problem: String,
    },
}

/// A result whose error is a [`ConvertError`] unless given.
pub type Result<T, E = ConvertError> = std::result::Result<T, E>;
