//! Scenario files for cbba-stgcs (docs/DESIGN.md §3): one TOML file describes the
//! world (a box, static boxes, moving boxes), the agents, the tasks (static or
//! moving at constant velocity), the planner, the comms and the network faults.
//!
//! [`Scenario::load`] parses with serde (unknown fields rejected), fills in
//! defaults and validates. Every problem is one [`ScenarioError`] whose
//! `Display` is a single line naming the file, the field (or the named
//! agent/task/obstacle) and the bad value; binaries print it and exit 2.

mod model;
mod validate;

use std::path::{Path, PathBuf};

pub use model::*;

/// Errors of this crate: all of them are the user's input, none a bug.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("{file}: cannot read: {source}")]
    Io {
        file: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// TOML syntax, unknown or missing fields, wrong types.
    #[error("{file}:{line}:{column}: {message}")]
    Parse {
        file: PathBuf,
        line: usize,
        column: usize,
        message: String,
    },
    /// A well-formed file with a value that makes no sense.
    #[error("{file}: {field}: {message}")]
    Invalid {
        file: PathBuf,
        field: String,
        message: String,
    },
    /// An agent id given on the command line that the file does not have.
    #[error("{file}: --id {id} is out of range: the scenario has {count} agents (ids 0..={max})", max = count.saturating_sub(1))]
    AgentId {
        file: PathBuf,
        id: usize,
        count: usize,
    },
}

pub type Result<T, E = ScenarioError> = std::result::Result<T, E>;

/// One agent with its defaults applied. Ids are 0.. in file order.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Agent {
    /// Its index in [`Scenario::agents`]: the id of the wire and of `--id`.
    pub id: usize,
    /// As in the file.
    pub name: String,
    /// Position at t = 0 (m).
    pub start: Vec3,
    /// m/s, the agent's own or the default.
    pub max_speed: f64,
    /// Most tasks in its bundle, the agent's own or the default.
    pub capacity: usize,
    /// Obstacles are inflated by this for it (m).
    pub radius: f64,
}

/// A loaded, resolved and validated scenario.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Scenario {
    /// Where it was read from (for messages); `<inline>` for strings.
    pub source: PathBuf,
    /// As in the file.
    pub mission: Mission,
    /// Moving obstacles' end times are resolved (never `None`).
    pub world: World,
    /// Defaults applied, ids 0.. in file order.
    pub agents: Vec<Agent>,
    /// Windows and moving-obstacle end times are resolved (never `None`).
    pub tasks: Vec<Task>,
    /// As in the file, defaults filled in.
    pub planner: PlannerSection,
    /// As in the file, defaults filled in.
    pub comms: Comms,
    /// `None`: perfect links.
    pub netem: Option<NetemConfig>,
}

impl Scenario {
    /// Reads, parses and validates a scenario file.
    pub fn load(path: impl AsRef<Path>) -> Result<Scenario> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
            file: path.to_path_buf(),
            source,
        })?;
        Self::from_toml(&text, path)
    }

    /// Parses and validates scenario text; `path` is only used in messages.
    pub fn from_toml(text: &str, path: impl AsRef<Path>) -> Result<Scenario> {
        let file = path.as_ref().to_path_buf();
        let raw: ScenarioFile = toml::from_str(text).map_err(|e| {
            let (line, column) = e.span().map(|s| line_col(text, s.start)).unwrap_or((1, 1));
            ScenarioError::Parse {
                file: file.clone(),
                line,
                column,
                message: e.message().replace('\n', " "),
            }
        })?;
        validate::resolve(raw, file)
    }

    /// The agent with this id, or the error binaries print for `--id`.
    pub fn agent(&self, id: usize) -> Result<&Agent> {
        self.agents.get(id).ok_or_else(|| ScenarioError::AgentId {
            file: self.source.clone(),
            id,
            count: self.agents.len(),
        })
    }

    /// The id of the task with this name.
    pub fn task_index(&self, name: &str) -> Option<usize> {
        self.tasks.iter().position(|t| t.name == name)
    }

    /// The agents `id` hears under the configured topology (sorted, without `id`).
    pub fn neighbours(&self, id: usize) -> Vec<usize> {
        let n = self.agents.len();
        (0..n).filter(|&j| j != id && self.linked(id, j)).collect()
    }

    /// Whether agents `a` and `b` are linked by the topology (symmetric).
    pub fn linked(&self, a: usize, b: usize) -> bool {
        let n = self.agents.len();
        if a == b || a >= n || b >= n {
            return false;
        }
        match &self.comms.topology {
            Topology::Full => true,
            Topology::Line => a.abs_diff(b) == 1,
            Topology::Ring => a.abs_diff(b) == 1 || a.abs_diff(b) == n - 1,
            Topology::Star => a == 0 || b == 0,
            Topology::Range(r) => {
                let (p, q) = (self.agents[a].start, self.agents[b].start);
                let d2: f64 = (0..3).map(|k| (p[k] - q[k]).powi(2)).sum();
                d2 <= r * r
            }
        }
    }

    /// A 64-bit digest of the resolved scenario (FNV-1a over its canonical
    /// JSON). Messages carry it so agents of another mission, or of the same
    /// mission with other settings, are rejected.
    pub fn mission_hash(&self) -> u64 {
        let mut canonical = self.clone();
        canonical.source = PathBuf::new();
        let json = serde_json::to_vec(&canonical).expect("scenario serialises");
        fnv1a(&json)
    }
}

/// FNV-1a, 64 bit: tiny, stable across platforms and releases.
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
    (line, column)
}
