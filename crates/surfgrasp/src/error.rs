//! Errors of the pipeline. Every message names the file, key or value at fault.

use std::path::PathBuf;

/// The crate's error type.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("{path}: {reason}")]
    Image { path: PathBuf, reason: String },
    // The underlying error is part of the message rather than a `source`, so that printing
    // the error chain does not repeat it.
    #[error("{path}: {err}")]
    Io { path: PathBuf, err: std::io::Error },
    #[error("{context}: {err}")]
    Surf {
        context: String,
        err: surfgrasp_surf::SurfError,
    },
    #[error("{0}")]
    Invalid(String),
}

impl Error {
    /// Wraps a SURF error with the name of the image it concerns.
    pub fn surf(context: impl std::fmt::Display, source: surfgrasp_surf::SurfError) -> Self {
        Error::Surf {
            context: context.to_string(),
            err: source,
        }
    }
}

/// Shorthand for results of this crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;
