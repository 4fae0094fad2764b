//! The crate's error type: everything that stops an agent before or outside
//! the normal outcomes (which are [`crate::AgentStatus`] values).

use std::path::PathBuf;

/// Errors of the agent library.
#[derive(Debug, thiserror::Error)]
pub enum AgentError {
    /// The scenario file (its errors name file, field and value).
    #[error(transparent)]
    Scenario(#[from] scenario::ScenarioError),
    /// A bad `--netem` spec or `[netem]` value.
    #[error(transparent)]
    Netem(#[from] netem::NetemError),
    /// A bad command-line value.
    #[error("{flag}: {message}")]
    Arg { flag: String, message: String },
    /// The CBBA settings derived from the scenario were refused.
    #[error("cbba: {0}")]
    Cbba(#[from] cbba::CbbaError),
    /// A key or certificate file of `--keys` (or the key tool's folder):
    /// missing, unreadable, unwritable or not what this agent needs.
    #[error("{}: {message}", path.display())]
    Keys { path: PathBuf, message: String },
    /// Zenoh could not open the session or declare an entity.
    #[error("zenoh: {0}")]
    Zenoh(String),
    /// The planner thread failed.
    #[error("planner: {0}")]
    Planner(String),
    /// Writing the result file failed.
    #[error(transparent)]
    Results(#[from] cbba_results::ResultsError),
    /// Writing the output folder failed.
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

impl AgentError {
    /// Whether the user gave bad input (exit code 2) rather than the
    /// environment failing (exit code 1).
    pub fn is_usage(&self) -> bool {
        matches!(
            self,
            AgentError::Scenario(_)
                | AgentError::Netem(_)
                | AgentError::Arg { .. }
                | AgentError::Cbba(_)
                | AgentError::Keys { .. }
        )
    }
}

/// `Result` with [`AgentError`].
pub type Result<T, E = AgentError> = std::result::Result<T, E>;
