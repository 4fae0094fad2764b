//! Result files: written atomically, read with a message naming the file.

use crate::{AgentResult, Result, ResultsError};
use std::path::{Path, PathBuf};

/// `<out>/agent-<id>.json`.
pub fn result_path(out: &Path, id: usize) -> PathBuf {
    out.join(format!("agent-{id}.json"))
}

/// Writes `<out>/agent-<id>.json` via a temporary file and a rename, so
/// readers never see half a file.
pub fn write_result(out: &Path, id: usize, result: &AgentResult) -> Result<()> {
    write_result_at(&result_path(out, id), result)
}

/// Path of the result a process that yielded its id to an older one
/// writes (`nonce`: its incarnation nonce), so it never replaces the
/// rightful agent's `agent-<id>.json`.
pub fn duplicate_result_path(out: &Path, id: usize, nonce: u64) -> PathBuf {
    out.join(format!("agent-{id}.duplicate-{nonce:016x}.json"))
}

/// Writes `result` to `path` via a temporary file (named per process: two
/// processes with one id may write at once) and a rename.
pub fn write_result_at(path: &Path, result: &AgentResult) -> Result<()> {
    let path = path.to_path_buf();
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
    let io = |source| ResultsError::Io {
        path: path.clone(),
        source,
    };
    let json = serde_json::to_vec_pretty(result).map_err(|e| io(std::io::Error::other(e)))?;
    std::fs::write(&tmp, json)
        .and_then(|()| std::fs::rename(&tmp, &path))
        .map_err(io)
}

/// Reads and parses one result file.
pub fn read_result(path: &Path) -> Result<AgentResult> {
    let text = std::fs::read_to_string(path).map_err(|source| ResultsError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    serde_json::from_str(&text).map_err(|e| ResultsError::Parse {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}
