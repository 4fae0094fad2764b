//! The crate's error type: input the report cannot work with (usage,
//! scenario, unwritable output). A failed mission is not an error: it is a
//! [`crate::Summary`] with `ok == false` and its `problems`.

use std::path::PathBuf;

/// Errors of the report library; binaries print them as one line.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The scenario file (its errors name file, field and value).
    #[error(transparent)]
    Scenario(#[from] scenario::ScenarioError),
    /// A bad `--netem` spec.
    #[error(transparent)]
    Netem(#[from] netem::NetemError),
    /// A bad command-line value.
    #[error("{0}")]
    Usage(String),
    /// Reading or writing a file failed.
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A file that exists but cannot be used (malformed JSON, other mission).
    #[error("{}: {message}", path.display())]
    BadFile { path: PathBuf, message: String },
    /// Drawing a picture failed.
    #[error("{}: cannot draw: {message}", path.display())]
    Plot { path: PathBuf, message: String },
}

impl ReportError {
    /// Whether the user gave bad input (exit code 2).
    pub fn is_usage(&self) -> bool {
        matches!(
            self,
            ReportError::Scenario(_)
                | ReportError::Netem(_)
                | ReportError::Usage(_)
                | ReportError::BadFile { .. }
        )
    }
}

/// `Result` with [`ReportError`].
pub type Result<T, E = ReportError> = std::result::Result<T, E>;
