//! The crate's error type.

use std::path::PathBuf;

/// Errors of reading and writing results and of finding ports.
#[derive(Debug, thiserror::Error)]
pub enum ResultsError {
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A file that is not an [`crate::AgentResult`].
    #[error("{}: not an agent result: {message}", path.display())]
    Parse { path: PathBuf, message: String },
    /// Fewer free ports than asked for.
    #[error("fewer than {wanted} free TCP ports on 127.0.0.1 in {lo}..{hi}")]
    NoPorts { wanted: usize, lo: u32, hi: u32 },
}

/// `Result` with [`ResultsError`].
pub type Result<T, E = ResultsError> = std::result::Result<T, E>;
