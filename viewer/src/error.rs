//! The crate's error type: input the replay or the MCAP export cannot be
//! made from, and the live view's network failures.

use std::path::PathBuf;

/// Errors of the viewer library; binaries print them as one line.
#[derive(Debug, thiserror::Error)]
pub enum ViewerError {
    /// The scenario file (its errors name file, field and value).
    #[error(transparent)]
    Scenario(#[from] scenario::ScenarioError),
    /// Reading or writing a file failed.
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A file that exists but cannot be used (malformed, another mission).
    #[error("{}: {message}", path.display())]
    BadFile { path: PathBuf, message: String },
    /// Nothing to replay, or no way to tell which scenario the run used.
    #[error("{0}")]
    Usage(String),
    /// The live view's network side: the zenoh session, the HTTP port
    /// (not the user's input, exit 1).
    #[error("{0}")]
    Network(String),
    /// The MCAP writer refused a record (not the user's input).
    #[error("{}: {source}", path.display())]
    Mcap {
        path: PathBuf,
        #[source]
        source: mcap::McapError,
    },
}

impl ViewerError {
    /// Whether the user gave bad input (exit code 2), not a failed write.
    pub fn is_usage(&self) -> bool {
        !matches!(
            self,
            ViewerError::Io { .. } | ViewerError::Mcap { .. } | ViewerError::Network(_)
        )
    }
}

/// `Result` with [`ViewerError`].
pub type Result<T, E = ViewerError> = std::result::Result<T, E>;
