//! The agents' result files as the report finds them in a run folder:
//! loaded, missing, or unusable (and why).

use cbba_results::AgentResult;
use scenario::Scenario;
use std::path::{Path, PathBuf};

/// One agent file as found on disk.
#[derive(Debug, Clone)]
pub enum AgentFile {
    Loaded(Box<AgentResult>),
    /// No file at this path.
    Missing(PathBuf),
    /// A file that is not a result of this mission; the message says why.
    Unreadable {
        path: PathBuf,
        message: String,
    },
}

/// Path of agent `id`'s result file in `dir` (`agent-<id>.json`).
pub fn agent_file_path(dir: &Path, id: usize) -> PathBuf {
    cbba_results::result_path(dir, id)
}

/// Reads `<dir>/agent-<id>.json` and checks it belongs to this mission.
pub fn read_agent_file(scenario: &Scenario, dir: &Path, id: usize) -> AgentFile {
    let path = agent_file_path(dir, id);
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return AgentFile::Missing(path),
        Err(e) => {
            return AgentFile::Unreadable {
                path,
                message: e.to_string(),
            }
        }
    };
    let result: AgentResult = match serde_json::from_str(&text) {
        Ok(r) => r,
        Err(e) => {
            return AgentFile::Unreadable {
                path,
                message: format!("not an agent result: {e}"),
            }
        }
    };
    match foreign(scenario, id, &result) {
        Some(message) => AgentFile::Unreadable { path, message },
        None => AgentFile::Loaded(Box::new(result)),
    }
}

/// Why a parsed result is not agent `id`'s of this mission, if it is not.
fn foreign(scenario: &Scenario, id: usize, result: &AgentResult) -> Option<String> {
    let want = mission_hash(scenario);
    if result.id != id {
        Some(format!("holds agent {} instead of {id}", result.id))
    } else if result.mission_hash != want {
        Some(format!(
            "written for another mission or config (mission `{}`, hash {}; expected `{}`, {want})",
            result.mission, result.mission_hash, scenario.mission.name
        ))
    } else if result.path.len() != result.arrivals.len() {
        Some(format!(
            "path has {} tasks but arrivals has {}",
            result.path.len(),
            result.arrivals.len()
        ))
    } else {
        None
    }
}

/// The scenario's digest as result files write it.
pub(crate) fn mission_hash(scenario: &Scenario) -> String {
    format!("{:016x}", scenario.mission_hash())
}

/// (agent id, file name) of every `agent-<id>.duplicate-*.json` in `dir`,
/// sorted: the files a second process with an agent's id left when it
/// yielded.
pub(crate) fn duplicate_files(dir: &Path) -> Vec<(usize, String)> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut found: Vec<(usize, String)> = entries
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            let (id, rest) = name.strip_prefix("agent-")?.split_once(".duplicate-")?;
            rest.ends_with(".json").then_some(())?;
            Some((id.parse().ok()?, name))
        })
        .collect();
    found.sort();
    found
}
