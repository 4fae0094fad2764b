//! What the page shows, as the JSON it embeds: the scenario's world, agents
//! and tasks, each agent's result file as written, and what the run decided
//! per task (winner, winning bid, when it is served).
//!
//! Trajectories travel as the result files' Bezier control points, rounded
//! to [`ROUNDING`]; the page evaluates them itself (de Casteljau, bisection
//! on the monotone time coordinate, as `report`'s `Trajectory` does), so
//! scrubbing is exact at any time without a sampled copy of every path.

use crate::{Result, ViewerError};
use cbba_results::AgentResult;
use scenario::Scenario;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Control points are rounded to this (m and s): a millimetre is far below
/// what a pixel shows, and it halves the size of a city's page.
pub const ROUNDING: f64 = 1e-3;

/// The agents' colours (RGB), by id modulo the length: the one palette of
/// the replay and the report's SVGs (`report::agent_colour`), so a replay
/// and its pictures agree.
pub const AGENT_COLOURS: [[u8; 3]; 8] = [
    [31, 119, 180],
    [44, 160, 44],
    [148, 103, 189],
    [214, 39, 40],
    [23, 190, 207],
    [140, 86, 75],
    [227, 119, 194],
    [127, 127, 127],
];

/// The colour of agent `id` in the page, `#rrggbb`.
pub fn agent_colour(id: usize) -> String {
    let [r, g, b] = AGENT_COLOURS[id % AGENT_COLOURS.len()];
    format!("#{r:02x}{g:02x}{b:02x}")
}

/// Everything the page shows (embedded as JSON; read by `assets/replay.js`).
#[derive(Debug, Clone, Serialize)]
pub struct Replay {
    /// `[mission] name`, for the title.
    pub mission: String,
    /// The planning horizon (s), shown beside the duration.
    pub horizon: f64,
    /// Mission time the timeline spans (s): the latest trajectory end or
    /// finish (arrival plus service) of any agent, at least 1 s.
    pub duration: f64,
    /// Buildings, no-fly zones and moving obstacles, as the scenario has them.
    pub world: scenario::World,
    /// Every agent of the scenario, by id, with its result if it wrote one.
    pub agents: Vec<ReplayAgent>,
    /// Every task of the scenario, in scenario order.
    pub tasks: Vec<ReplayTask>,
    /// The scenario's partitions (`[[netem.partitions]]`, ms from each
    /// agent's start): the auction panel shades them.
    pub partitions: Vec<scenario::Partition>,
}

/// The partitions a scenario injects (none without `[netem]`).
pub fn partitions_of(scenario: &scenario::Scenario) -> Vec<scenario::Partition> {
    scenario
        .netem
        .as_ref()
        .map(|n| n.partitions.clone())
        .unwrap_or_default()
}

/// One agent: its scenario entry, colour and what it reported.
#[derive(Debug, Clone, Serialize)]
pub struct ReplayAgent {
    /// Id, name, start, speed, capacity and radius from the scenario.
    #[serde(flatten)]
    pub spec: scenario::Agent,
    /// Its colour in the scene and the panels ([`agent_colour`]).
    pub colour: String,
    /// Its `agent-<id>.json` as written (control points rounded); `None`
    /// when it wrote none (killed, or still running).
    pub run: Option<AgentResult>,
    /// Seconds after launch the runner SIGKILLed it (`.killed-<id>`, written
    /// by `scripts/run-mission.sh`), for the auction panel.
    pub killed_at_s: Option<f64>,
}

/// One task: its scenario entry and how the run settled it.
#[derive(Debug, Clone, Serialize)]
pub struct ReplayTask {
    /// Name, position, velocity, window, reward and duration from the scenario.
    #[serde(flatten)]
    pub spec: scenario::Task,
    /// The agent whose committed path holds it (the first, if several do:
    /// see `conflict`).
    pub winner: Option<usize>,
    /// The winning bid as the winner knows it.
    pub bid: Option<f64>,
    /// When the winner arrives (s): the task counts as served from then on.
    pub served_at: Option<f64>,
    /// More than one committed path holds it (a failed run; shown in the page).
    pub conflict: bool,
}

/// Reads `dir/agent-<id>.json` of every agent of `scenario` and puts the
/// replay together. A missing file is an agent without a run; a file of
/// another mission or config is an error naming it.
pub fn build_replay(scenario: &Scenario, dir: &Path) -> Result<Replay> {
    gather(scenario, dir, Some(ROUNDING))
}

/// [`build_replay`] with the control points as written (`rounding` `None`):
/// the MCAP export samples positions to the planner's precision.
pub(crate) fn gather(scenario: &Scenario, dir: &Path, rounding: Option<f64>) -> Result<Replay> {
    require_dir(dir)?;
    let want = format!("{:016x}", scenario.mission_hash());
    let mut agents = Vec::with_capacity(scenario.agents.len());
    for spec in &scenario.agents {
        let run = read_run(dir, spec.id, &want, rounding)?;
        agents.push(ReplayAgent {
            colour: agent_colour(spec.id),
            killed_at_s: killed_at(dir, spec.id),
            spec: spec.clone(),
            run,
        });
    }
    if agents.iter().all(|a| a.run.is_none()) {
        return Err(ViewerError::Usage(format!(
            "{}: no agent-<id>.json of mission `{}`: nothing to replay",
            dir.display(),
            scenario.mission.name
        )));
    }
    let tasks = scenario.tasks.iter().map(|t| settle(t, &agents)).collect();
    Ok(Replay {
        mission: scenario.mission.name.clone(),
        horizon: scenario.mission.horizon,
        duration: duration(&agents),
        world: scenario.world.clone(),
        agents,
        tasks,
        partitions: partitions_of(scenario),
    })
}

fn require_dir(dir: &Path) -> Result<()> {
    if dir.is_dir() {
        Ok(())
    } else {
        Err(ViewerError::Usage(format!(
            "{}: no such folder (did the agents run?)",
            dir.display()
        )))
    }
}

/// The result of agent `id`, checked against the mission hash and rounded
/// to `rounding` (when given).
fn read_run(
    dir: &Path,
    id: usize,
    mission_hash: &str,
    rounding: Option<f64>,
) -> Result<Option<AgentResult>> {
    let path = cbba_results::result_path(dir, id);
    if !path.exists() {
        return Ok(None);
    }
    let mut r = cbba_results::read_result(&path).map_err(|e| ViewerError::BadFile {
        path: path.clone(),
        message: e.to_string(),
    })?;
    if r.id != id || r.mission_hash != mission_hash {
        return Err(ViewerError::BadFile {
            path,
            message: format!(
                "agent {} of mission `{}` (hash {}), not agent {id} of this config (hash {mission_hash}): pass the scenario the agents ran",
                r.id, r.mission, r.mission_hash
            ),
        });
    }
    if let Some(step) = rounding {
        for p in r
            .legs
            .iter_mut()
            .flat_map(|l| l.control_points.iter_mut().flatten())
        {
            for x in p.iter_mut() {
                *x = round(*x, step);
            }
        }
    }
    Ok(Some(r))
}

/// `x` to the nearest multiple of `step`.
pub(crate) fn round(x: f64, step: f64) -> f64 {
    (x / step).round() * step
}

/// `.killed-<id>` holds the seconds after launch of the runner's SIGKILL
/// (or `finished` when the agent was done before it).
fn killed_at(dir: &Path, id: usize) -> Option<f64> {
    let text = std::fs::read_to_string(dir.join(format!(".killed-{id}"))).ok()?;
    text.trim().parse().ok().filter(|s: &f64| s.is_finite())
}

/// Winner, bid and service time of `task` from the committed paths.
fn settle(task: &scenario::Task, agents: &[ReplayAgent]) -> ReplayTask {
    let mut holders = agents.iter().filter_map(|a| {
        let run = a.run.as_ref()?;
        let k = run.path.iter().position(|p| *p == task.name)?;
        Some((a.spec.id, run, k))
    });
    let first = holders.next();
    let conflict = holders.next().is_some();
    let (winner, bid, served_at) = match first {
        Some((id, run, k)) => (
            Some(id),
            run.tasks
                .iter()
                .find(|v| v.task == task.name)
                .map(|v| v.bid),
            run.arrivals.get(k).copied(),
        ),
        None => (None, None, None),
    };
    ReplayTask {
        spec: task.clone(),
        winner,
        bid,
        served_at,
        conflict,
    }
}

/// The latest trajectory end or finish time of any run, at least 1 s.
fn duration(agents: &[ReplayAgent]) -> f64 {
    agents
        .iter()
        .filter_map(|a| a.run.as_ref())
        .flat_map(|r| {
            let last = r
                .legs
                .iter()
                .flat_map(|l| l.control_points.iter().flatten())
                .map(|p| p[3]);
            last.chain([r.finish_time])
        })
        .filter(|t| t.is_finite())
        .fold(1.0, f64::max)
}

/// The scenario of run folder `dir`: `config`, or [`default_config`].
pub(crate) fn load_scenario(dir: &Path, config: Option<&Path>) -> Result<Scenario> {
    let config = match config {
        Some(c) => c.to_path_buf(),
        None => default_config(dir)?,
    };
    Ok(Scenario::load(&config)?)
}

/// The scenario a run folder was made with when none is given:
/// `configs/<mission>.toml` (relative to the working directory), the
/// mission named in the folder's first result file. The result files'
/// mission hash is checked when the replay is built.
pub fn default_config(dir: &Path) -> Result<PathBuf> {
    require_dir(dir)?;
    let entries = std::fs::read_dir(dir).map_err(|source| ViewerError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut files: Vec<PathBuf> = entries
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .and_then(|n| n.strip_prefix("agent-")?.strip_suffix(".json"))
                .is_some_and(|id| id.parse::<usize>().is_ok())
        })
        .collect();
    files.sort();
    let Some(first) = files.first() else {
        return Err(ViewerError::Usage(format!(
            "{}: no agent-<id>.json: nothing to replay",
            dir.display()
        )));
    };
    let r = cbba_results::read_result(first).map_err(|e| ViewerError::BadFile {
        path: first.clone(),
        message: e.to_string(),
    })?;
    let config = Path::new("configs").join(format!("{}.toml", r.mission));
    if config.is_file() {
        Ok(config)
    } else {
        Err(ViewerError::Usage(format!(
            "{}: mission `{}`, but no {}: pass --config FILE",
            dir.display(),
            r.mission,
            config.display()
        )))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_page_gets_the_scenarios_partitions() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let with = scenario::Scenario::load(root.join("configs/paper-exp2-partition.toml"))
            .expect("paper-exp2-partition loads");
        let parts = partitions_of(&with);
        assert_eq!(parts, with.netem.as_ref().expect("netem").partitions);
        assert!(!parts.is_empty());
        let without = scenario::Scenario::load(root.join("configs/paper-exp2.toml"))
            .expect("paper-exp2 loads");
        assert!(partitions_of(&without).is_empty());
    }
}
