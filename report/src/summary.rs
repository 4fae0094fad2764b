//! Merging `agent-<id>.json` files into one [`Summary`] and judging the run.
//!
//! Survivors are the agents the runner did not kill. The run is **ok** iff
//! every survivor wrote a result with status `done`, all survivors agree
//! (equal digests and equal task views), the assignment is conflict-free,
//! it is complete, and every committed trajectory passes the verifier.
//!
//! A survivor with status `split` counts as finished when every agent it
//! could not reach was killed (a peer killed before it was heard, or whose
//! token vanished while it was quiet, looks like a partition from inside).
//!
//! * **Agreed**: every survivor has a result, all digests are equal and all
//!   task views (winner and bid per task) are equal.
//! * **Conflict-free**: no task in two survivors' paths or twice in one; the
//!   agreed winner of every task in a path is that path's agent; every task
//!   with a surviving winner is in the winner's path; bundles within
//!   capacity and paths a reordering of bundles.
//! * **Complete**: no task is still won by a killed agent; a task nobody
//!   won is a failure while some survivor had spare capacity (it could
//!   have taken it), unless every survivor with room declined it in its
//!   result file (no feasible or profitable insertion into its path), and
//!   only a note when every survivor is full (a capacity shortfall after a
//!   kill is not the algorithm's fault).
//! * **Verified**: [`stgcs::verify::verify_trajectory`] on every survivor's
//!   trajectory (static and moving obstacles, speed, bounds, horizon, task
//!   met at its time), plus checks of our own: the trajectory starts at the
//!   agent's start, legs match the path and the arrivals, and each
//!   committed arrival equals the arrival its bid was computed with.
//!
//! The inter-agent minimum separation is reported (sampled every 10 ms) but
//! does not decide the outcome: CBBA+ST-GCS does not deconflict agents
//! from one another, so a close approach is information, not a bug here.

use crate::check::check;
use crate::traj::Separation;
use cbba_results::{AgentResult, AgentStatus, TransportKind};
use scenario::{NetemConfig, Scenario, Topology};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use stgcs::verify::{verify_trajectory, VerifyReport};
use stgcs::Target;

/// Time step of the inter-agent separation check (s).
pub const SEPARATION_STEP_S: f64 = 0.01;
/// Tolerance on times (s) when comparing arrivals.
const TIME_TOL: f64 = 1e-6;
/// Tolerance on the trajectory's first point vs the agent's start (m, s).
const START_TOL: f64 = 1e-3;
/// Violations kept per agent in the summary.
const MAX_VIOLATIONS: usize = 8;

/// What the runner knows that the agent files do not.
#[derive(Debug, Clone, Default)]
pub struct RunInfo {
    /// Agents the runner SIGKILLed while they ran.
    pub killed: BTreeSet<usize>,
    /// Exit codes of the agent processes, when known.
    pub exit_codes: BTreeMap<usize, i32>,
    /// Wall time of the whole run (s); otherwise the agents' longest.
    pub wall_time_s: Option<f64>,
    /// The `--netem` spec given to every agent.
    pub netem_spec: Option<String>,
}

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

/// How an agent ended, as the summary says it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    Done,
    Split,
    Timeout,
    Interrupted,
    /// Yielded to an older process with its id (a second process was
    /// started with the same `--id`).
    DuplicateId,
    /// Its peers ran another mission or scenario.
    WrongMission,
    /// SIGKILLed by the runner (fault injection).
    Killed,
    /// No result file.
    Missing,
    /// A result file that could not be used.
    Unreadable,
}

impl From<AgentStatus> for Outcome {
    fn from(s: AgentStatus) -> Outcome {
        match s {
            AgentStatus::Done => Outcome::Done,
            AgentStatus::Split => Outcome::Split,
            AgentStatus::Timeout => Outcome::Timeout,
            AgentStatus::Interrupted => Outcome::Interrupted,
            AgentStatus::DuplicateId => Outcome::DuplicateId,
            AgentStatus::WrongMission => Outcome::WrongMission,
        }
    }
}

impl Outcome {
    pub fn as_str(self) -> &'static str {
        match self {
            Outcome::Done => "done",
            Outcome::Split => "split",
            Outcome::Timeout => "timeout",
            Outcome::Interrupted => "interrupted",
            Outcome::DuplicateId => "duplicate_id",
            Outcome::WrongMission => "wrong_mission",
            Outcome::Killed => "killed",
            Outcome::Missing => "missing",
            Outcome::Unreadable => "unreadable",
        }
    }
}

/// One trajectory's verification, as kept in the summary.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AgentVerification {
    pub ok: bool,
    pub collision_free: bool,
    pub speed_ok: bool,
    pub in_bounds: bool,
    pub horizon_ok: bool,
    pub rendezvous_ok: bool,
    pub start_ok: bool,
    pub bids_match: bool,
    pub legs_consistent: bool,
    /// `None` without obstacles.
    pub min_clearance_m: Option<f64>,
    pub max_speed_seen: f64,
    /// The first few violations, in words.
    pub violations: Vec<String>,
}

/// One agent's line of the summary.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AgentSummary {
    pub id: usize,
    pub name: String,
    pub status: Outcome,
    pub exit_code: Option<i32>,
    /// Why the file could not be used, for missing/unreadable.
    pub error: Option<String>,
    pub bundle: Vec<String>,
    pub path: Vec<String>,
    pub arrivals: Vec<f64>,
    pub finish_time: f64,
    pub messages_sent: u64,
    pub messages_received: u64,
    pub messages_rejected: u64,
    pub netem_dropped: u64,
    pub gcs_solves: u64,
    pub cache_hits: u64,
    /// Bundle builds finished and used (`Counters::builds`).
    #[serde(default)]
    pub builds: u64,
    /// Builds abandoned as stale, and builds adopted although stale
    /// (`Counters::builds_abandoned`, `builds_adopted_stale`).
    #[serde(default)]
    pub builds_abandoned: u64,
    #[serde(default)]
    pub builds_adopted_stale: u64,
    /// Bundle-building (task, position) candidates, and of those the ones
    /// evaluated and the ones pruned by their optimistic bound
    /// (`Counters::bid_*`): how much planning exact pruning saved.
    #[serde(default)]
    pub bid_candidates: u64,
    /// Of `bid_candidates`: evaluated.
    #[serde(default)]
    pub bid_solved: u64,
    /// Of `bid_candidates`: pruned unevaluated.
    #[serde(default)]
    pub bid_pruned: u64,
    pub converged_after_s: Option<f64>,
    /// When it knew every agent agreed (`AgentResult::agreed_after_s`).
    pub agreed_after_s: Option<f64>,
    /// When its first bundle build finished (`AgentResult::first_bundle_s`).
    #[serde(default)]
    pub first_bundle_s: Option<f64>,
    /// Largest gap between two of its publications (ms).
    #[serde(default)]
    pub max_publish_gap_ms: Option<f64>,
    pub wall_time_s: Option<f64>,
    pub digest: Option<String>,
    pub dead: Vec<usize>,
    pub unreachable: Vec<usize>,
    pub verification: Option<AgentVerification>,
}

/// One task's line of the summary (the agreed view).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TaskSummary {
    pub name: String,
    pub moving: bool,
    /// Winning agent id, or null.
    pub winner: Option<usize>,
    pub winner_name: Option<String>,
    pub bid: Option<f64>,
    /// Arrival of the winner's committed trajectory (s).
    pub arrival: Option<f64>,
}

/// A task in two or more survivors' paths: the plan is not valid.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DoubleAssignment {
    pub task: String,
    /// The agents whose paths hold it (ids, ascending).
    pub agents: Vec<usize>,
}

/// Verification of all committed trajectories together.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Verification {
    /// All checks below passed on every verified trajectory.
    pub ok: bool,
    pub collision_free: bool,
    pub speed_ok: bool,
    pub in_bounds: bool,
    pub horizon_ok: bool,
    pub rendezvous_ok: bool,
    pub start_ok: bool,
    pub bids_match: bool,
    pub legs_consistent: bool,
    /// Smallest obstacle clearance over all trajectories (m); null without obstacles.
    pub min_clearance_m: Option<f64>,
    pub max_speed_seen: f64,
    /// Trajectories checked (survivors with at least one leg).
    pub trajectories: usize,
}

/// `<out>/summary.json`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Summary {
    pub mission: String,
    pub mission_hash: String,
    pub config: String,
    pub seed: u64,
    /// The link model every agent ran with (scenario `[netem]` + `--netem`).
    pub netem: NetemConfig,
    pub netem_spec: Option<String>,
    pub agents: Vec<AgentSummary>,
    pub tasks: Vec<TaskSummary>,
    pub killed: Vec<usize>,
    /// Tasks in some survivor's path.
    pub completed: usize,
    pub total_tasks: usize,
    /// Latest task arrival (s).
    pub mission_duration: f64,
    pub agreed: bool,
    pub conflict_free: bool,
    /// Tasks in two or more paths (empty in a valid plan); the table and
    /// `problems[0]` name them.
    #[serde(default)]
    pub double_assigned: Vec<DoubleAssignment>,
    pub complete: bool,
    pub verification: Verification,
    pub separation: Option<Separation>,
    /// Latest `converged_after_s` among survivors (s): the last change of
    /// any agent's state.
    pub convergence_time_s: Option<f64>,
    /// Latest `agreed_after_s` among survivors (s): when the last of them
    /// knew the team agreed (the quiet period after the last change and the
    /// gossip round). `None` unless every survivor reports one.
    pub agreement_time_s: Option<f64>,
    /// Latest `first_bundle_s` among survivors (s): when the slowest
    /// planner had its first bids.
    #[serde(default)]
    pub first_bundle_time_s: Option<f64>,
    /// Largest `max_publish_gap_ms` among survivors (ms).
    #[serde(default)]
    pub max_publish_gap_ms: Option<f64>,
    pub messages_sent: u64,
    pub messages_received: u64,
    pub messages_rejected: u64,
    pub netem_dropped: u64,
    pub gcs_solves: u64,
    pub cache_hits: u64,
    /// Sums of the agents' bundle-building counters (see [`AgentSummary`]).
    #[serde(default)]
    pub builds: u64,
    #[serde(default)]
    pub bid_candidates: u64,
    #[serde(default)]
    pub bid_solved: u64,
    #[serde(default)]
    pub bid_pruned: u64,
    pub wall_time_s: f64,
    /// Agents that ran over plain TCP without authentication
    /// (`--insecure`); the table says so in capitals.
    #[serde(default)]
    pub insecure_agents: Vec<usize>,
    /// Agents whose result does not say which transport they ran over
    /// (files from before the field).
    #[serde(default)]
    pub transport_unknown: Vec<usize>,
    /// The run counts: see the module docs.
    pub ok: bool,
    /// Why not, most fundamental first; `problems[0]` is the one-line reason.
    pub problems: Vec<String>,
    /// Things worth knowing that do not fail the run.
    pub notes: Vec<String>,
}

impl Summary {
    /// The one-line reason the run failed, or `None` when it is ok.
    pub fn reason(&self) -> Option<String> {
        if self.ok {
            None
        } else {
            let first = self
                .problems
                .first()
                .cloned()
                .unwrap_or_else(|| "failed".into());
            Some(if self.problems.len() > 1 {
                format!("{first} (+{} more)", self.problems.len() - 1)
            } else {
                first
            })
        }
    }
}

/// Path of agent `id`'s result file in `dir`.
pub fn agent_file_path(dir: &Path, id: usize) -> PathBuf {
    dir.join(format!("agent-{id}.json"))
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
    let want = format!("{:016x}", scenario.mission_hash());
    let message = if result.id != id {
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
    };
    match message {
        Some(message) => AgentFile::Unreadable { path, message },
        None => AgentFile::Loaded(Box::new(result)),
    }
}

/// Reads every agent's result file from `dir` and summarises the run.
/// A result a second process with an agent's id left when it yielded
/// (`agent-<id>.duplicate-<nonce>.json`) is a problem too: the older
/// process may never have heard it.
pub fn summarize_dir(scenario: &Scenario, dir: &Path, info: &RunInfo) -> crate::Result<Summary> {
    let files: Vec<AgentFile> = (0..scenario.agents.len())
        .map(|id| read_agent_file(scenario, dir, id))
        .collect();
    let mut summary = summarize(scenario, &files, info)?;
    for (id, name) in duplicate_files(dir) {
        let label = scenario.agents.get(id).map_or(format!("agent {id}"), |a| {
            format!("agent {id} ({})", a.name)
        });
        summary.problems.push(format!(
            "{label}: a second process with its id ran and yielded ({name})"
        ));
        summary.ok = false;
    }
    Ok(summary)
}

/// (agent id, file name) of every `agent-<id>.duplicate-*.json` in `dir`, sorted.
fn duplicate_files(dir: &Path) -> Vec<(usize, String)> {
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

/// The merge: `files[id]` is agent `id`'s file.
pub fn summarize(
    scenario: &Scenario,
    files: &[AgentFile],
    info: &RunInfo,
) -> crate::Result<Summary> {
    let n = scenario.agents.len();
    if files.len() != n {
        return Err(crate::ReportError::Usage(format!(
            "{} agent files for a scenario with {n} agents",
            files.len()
        )));
    }
    if let Some(&k) = info.killed.iter().find(|&&k| k >= n) {
        return Err(crate::ReportError::Usage(format!(
            "--killed {k}: the scenario has {n} agents (ids 0..={})",
            n.saturating_sub(1)
        )));
    }
    let netem = match &info.netem_spec {
        Some(s) => netem::NetemSpec::parse(s)?.apply(scenario.netem.as_ref())?,
        None => netem::NetemSpec::default().apply(scenario.netem.as_ref())?,
    };
    let mut problems = Vec::new();
    let mut notes = Vec::new();

    // Per-agent lines; `alive` are survivors with a usable result.
    let mut agents = Vec::with_capacity(n);
    let mut alive: Vec<&AgentResult> = Vec::new();
    for (id, file) in files.iter().enumerate() {
        let a = &scenario.agents[id];
        let exit_code = info.exit_codes.get(&id).copied();
        let killed = info.killed.contains(&id);
        let (status, error, result) = match file {
            _ if killed => (Outcome::Killed, None, None),
            AgentFile::Loaded(r) => (Outcome::from(r.status), None, Some(r.as_ref())),
            AgentFile::Missing(p) => (
                Outcome::Missing,
                Some(format!("no result file {}", p.display())),
                None,
            ),
            AgentFile::Unreadable { path, message } => (
                Outcome::Unreadable,
                Some(format!("{}: {message}", path.display())),
                None,
            ),
        };
        let label = format!("agent {id} ({})", a.name);
        match status {
            Outcome::Done | Outcome::Killed => {}
            Outcome::Missing | Outcome::Unreadable => problems.push(format!(
                "{label}: {}{}",
                error.clone().unwrap_or_default(),
                exit_code
                    .map(|c| format!(" (exit code {c})"))
                    .unwrap_or_default()
            )),
            Outcome::Split => {
                let u = result.map(|r| r.unreachable.clone()).unwrap_or_default();
                if u.is_empty() {
                    // Nobody unreachable: it split because it was away (a
                    // suspended process that heard no peer after gave up
                    // its tasks). Not "split from killed agents": that
                    // would be vacuously true and hide it.
                } else if u.iter().all(|k| info.killed.contains(k)) {
                    // A killed peer whose token went while it was (nearly)
                    // unheard looks like a partition from inside; finishing
                    // without it is right.
                    notes.push(format!(
                        "{label}: finished split from agents {u:?}, which were killed (counted unreachable, not dead)"
                    ));
                } else {
                    problems.push(format!("{label}: finished split, agents {u:?} unreachable"))
                }
                let stall = result.filter(|r| r.released_after_stall).map(|r| {
                    format!(
                        "{label}: was suspended for {:.1} s and heard no peer after: it gave up its tasks",
                        r.longest_stall_s
                    )
                });
                match stall {
                    // Its own line is the problem when nothing else names it.
                    Some(line) if u.is_empty() => problems.push(line),
                    Some(line) => notes.push(line),
                    None if u.is_empty() => {
                        problems.push(format!("{label}: finished split, no peer unreachable"))
                    }
                    None => {}
                }
            }
            Outcome::DuplicateId | Outcome::WrongMission => {
                let why = result
                    .and_then(|r| r.duplicate_id.clone().or_else(|| r.config_mismatch.clone()))
                    .unwrap_or_default();
                problems.push(format!("{label}: status {}: {why}", status.as_str()))
            }
            other => problems.push(format!("{label}: status {}", other.as_str())),
        }
        if let Some(d) = result.and_then(|r| r.duplicate_id.as_ref()) {
            if status != Outcome::DuplicateId {
                problems.push(format!("{label}: {d}"));
            }
        }
        if let Some(r) = result {
            alive.push(r);
        }
        let c = result.map(|r| r.counters.clone()).unwrap_or_default();
        agents.push(AgentSummary {
            id,
            name: a.name.clone(),
            status,
            exit_code,
            error,
            bundle: result.map(|r| r.bundle.clone()).unwrap_or_default(),
            path: result.map(|r| r.path.clone()).unwrap_or_default(),
            arrivals: result.map(|r| r.arrivals.clone()).unwrap_or_default(),
            finish_time: result.map_or(0.0, |r| r.finish_time),
            messages_sent: c.messages_sent,
            messages_received: c.messages_received,
            messages_rejected: c.messages_rejected,
            netem_dropped: c.netem_dropped,
            gcs_solves: c.gcs_solves,
            cache_hits: c.cache_hits,
            builds: c.builds,
            builds_abandoned: c.builds_abandoned,
            builds_adopted_stale: c.builds_adopted_stale,
            bid_candidates: c.bid_candidates,
            bid_solved: c.bid_solved,
            bid_pruned: c.bid_pruned,
            converged_after_s: result.map(|r| r.converged_after_s),
            agreed_after_s: result.and_then(|r| r.agreed_after_s).filter(|_| !killed),
            first_bundle_s: result.and_then(|r| r.first_bundle_s),
            max_publish_gap_ms: result.map(|r| r.max_publish_gap_ms),
            wall_time_s: result.map(|r| r.wall_time_s),
            digest: result.map(|r| r.digest.clone()),
            dead: result.map(|r| r.dead.clone()).unwrap_or_default(),
            unreachable: result.map(|r| r.unreachable.clone()).unwrap_or_default(),
            verification: None,
        });
    }
    let survivors: Vec<usize> = (0..n).filter(|k| !info.killed.contains(k)).collect();
    if survivors.is_empty() {
        problems.push("every agent was killed".into());
    }
    if let Some(cut) = topology_cut(scenario, &survivors, &info.killed) {
        notes.push(cut);
    }

    let all_present = alive.len() == survivors.len();
    // An agent that stopped misconfigured holds no plan of this team.
    alive.retain(|r| {
        !matches!(
            r.status,
            AgentStatus::DuplicateId | AgentStatus::WrongMission
        )
    });
    let inv = check(scenario, &alive, &info.killed);
    // A task in two paths heads the list: whatever else failed, the plan
    // must not be read as valid.
    let n_double = inv.double_assigned.len();
    problems.splice(0..0, inv.problems[..n_double].iter().cloned());
    problems.extend(inv.problems[n_double..].iter().cloned());
    notes.extend(inv.notes.iter().cloned());
    for (id, v) in &inv.per_agent {
        agents[*id].verification = Some(v.clone());
    }
    let agreed = inv.agreed && all_present;
    let (view, arrival_of) = (&inv.view, &inv.arrival_of);

    let tasks: Vec<TaskSummary> = scenario
        .tasks
        .iter()
        .enumerate()
        .map(|(j, t)| {
            let winner = view[j].0;
            TaskSummary {
                name: t.name.clone(),
                moving: t.is_moving(),
                winner,
                winner_name: winner
                    .and_then(|w| scenario.agents.get(w))
                    .map(|a| a.name.clone()),
                bid: view[j].1.filter(|b| b.is_finite()),
                arrival: arrival_of.get(&t.name).copied(),
            }
        })
        .collect();
    let completed = inv.completed;
    let mission_duration = arrival_of.values().copied().fold(0.0, f64::max);
    let sum = |f: fn(&AgentSummary) -> u64| agents.iter().map(f).sum::<u64>();
    let wall_time_s = info
        .wall_time_s
        .unwrap_or_else(|| alive.iter().map(|r| r.wall_time_s).fold(0.0, f64::max));
    let convergence_time_s = if alive.is_empty() {
        None
    } else {
        Some(
            alive
                .iter()
                .map(|r| r.converged_after_s)
                .fold(0.0, f64::max),
        )
    };
    // The latest of each survivor's own figure; unknown if one lacks it.
    let latest = |f: fn(&AgentResult) -> Option<f64>| {
        if alive.is_empty() {
            return None;
        }
        alive
            .iter()
            .map(|r| f(r))
            .collect::<Option<Vec<f64>>>()
            .map(|v| v.into_iter().fold(0.0, f64::max))
    };
    let agreement_time_s = latest(|r| r.agreed_after_s);
    let first_bundle_time_s = latest(|r| r.first_bundle_s);
    let max_publish_gap_ms = latest(|r| Some(r.max_publish_gap_ms));
    let ran_over = |k: Option<TransportKind>| -> Vec<usize> {
        alive
            .iter()
            .filter(|r| r.transport == k)
            .map(|r| r.id)
            .collect()
    };
    let insecure_agents = ran_over(Some(TransportKind::TcpInsecure));
    let transport_unknown = ran_over(None);
    Ok(Summary {
        mission: scenario.mission.name.clone(),
        mission_hash: format!("{:016x}", scenario.mission_hash()),
        config: scenario.source.display().to_string(),
        seed: scenario.mission.seed,
        netem,
        netem_spec: info.netem_spec.clone(),
        messages_sent: sum(|a| a.messages_sent),
        messages_received: sum(|a| a.messages_received),
        messages_rejected: sum(|a| a.messages_rejected),
        netem_dropped: sum(|a| a.netem_dropped),
        gcs_solves: sum(|a| a.gcs_solves),
        cache_hits: sum(|a| a.cache_hits),
        builds: sum(|a| a.builds),
        bid_candidates: sum(|a| a.bid_candidates),
        bid_solved: sum(|a| a.bid_solved),
        bid_pruned: sum(|a| a.bid_pruned),
        agents,
        tasks,
        killed: info.killed.iter().copied().collect(),
        completed,
        total_tasks: scenario.tasks.len(),
        mission_duration,
        agreed,
        conflict_free: inv.conflict_free,
        double_assigned: inv
            .double_assigned
            .iter()
            .map(|(task, agents)| DoubleAssignment {
                task: task.clone(),
                agents: agents.clone(),
            })
            .collect(),
        complete: inv.complete,
        ok: problems.is_empty(),
        verification: inv.verification.clone(),
        separation: inv.separation.clone(),
        convergence_time_s,
        agreement_time_s,
        first_bundle_time_s,
        max_publish_gap_ms,
        wall_time_s,
        insecure_agents,
        transport_unknown,
        problems,
        notes,
    })
}

/// Verifies one survivor's committed trajectory.
pub fn verify_agent(scenario: &Scenario, r: &AgentResult) -> AgentVerification {
    let mut violations = Vec::new();
    let agent = &scenario.agents[r.id];
    // Legs against the path and arrivals.
    let mut legs_consistent = r.legs.len() == r.path.len();
    if !legs_consistent {
        violations.push(format!(
            "{} legs for a path of {} tasks",
            r.legs.len(),
            r.path.len()
        ));
    }
    let mut bids_match = true;
    let mut visits = Vec::new();
    for (i, leg) in r.legs.iter().enumerate() {
        if r.path.get(i) != Some(&leg.task) {
            legs_consistent = false;
            violations.push(format!(
                "leg {i} goes to `{}`, path says {:?}",
                leg.task,
                r.path.get(i)
            ));
        }
        if r.arrivals
            .get(i)
            .is_none_or(|&a| (a - leg.arrival).abs() > TIME_TOL)
        {
            legs_consistent = false;
            violations.push(format!(
                "leg {i} arrives at {:.6} s, arrivals say {:?}",
                leg.arrival,
                r.arrivals.get(i)
            ));
        }
        if (leg.arrival - leg.bid_arrival).abs() > TIME_TOL {
            bids_match = false;
            violations.push(format!(
                "leg {i} (`{}`): committed arrival {:.6} s, bid with {:.6} s",
                leg.task, leg.arrival, leg.bid_arrival
            ));
        }
        match scenario.task_index(&leg.task) {
            Some(j) => visits.push((Target::from_task(&scenario.tasks[j]), leg.arrival)),
            None => {
                legs_consistent = false;
                violations.push(format!("leg {i}: unknown task `{}`", leg.task));
            }
        }
    }
    let curves: Vec<Vec<stgcs::Point4>> = r
        .legs
        .iter()
        .flat_map(|l| l.control_points.iter().cloned())
        .collect();
    let start_ok = match curves.first().and_then(|c| c.first()) {
        Some(p) => {
            let d = (0..3)
                .map(|k| (p[k] - agent.start[k]).powi(2))
                .sum::<f64>()
                .sqrt();
            let ok = d <= START_TOL && p[3] >= -START_TOL;
            if !ok {
                violations.push(format!(
                    "trajectory starts at ({:.3}, {:.3}, {:.3}) t = {:.3}, the agent starts at {:?}",
                    p[0], p[1], p[2], p[3], agent.start
                ));
            }
            ok
        }
        None => {
            if !r.path.is_empty() {
                violations.push("a path without control points".into());
            }
            r.path.is_empty()
        }
    };
    if curves
        .iter()
        .any(|c| c.is_empty() || c.iter().any(|p| p.iter().any(|x| !x.is_finite())))
    {
        violations.push("empty curve or non-finite control point".into());
        return finish(false, None, start_ok, bids_match, false, violations);
    }
    let rep = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        verify_trajectory(scenario, r.id, &curves, &visits)
    }));
    match rep {
        Ok(rep) => finish(
            true,
            Some(rep),
            start_ok,
            bids_match,
            legs_consistent,
            violations,
        ),
        Err(_) => {
            violations.push("the verifier panicked (stgcs::verify not available?)".into());
            finish(
                false,
                None,
                start_ok,
                bids_match,
                legs_consistent,
                violations,
            )
        }
    }
}

fn finish(
    ran: bool,
    rep: Option<VerifyReport>,
    start_ok: bool,
    bids_match: bool,
    legs_consistent: bool,
    mut violations: Vec<String>,
) -> AgentVerification {
    let rep = rep.unwrap_or(VerifyReport {
        collision_free: false,
        speed_ok: false,
        in_bounds: false,
        horizon_ok: false,
        rendezvous_ok: false,
        min_clearance_m: f64::NAN,
        max_speed_seen: f64::NAN,
        violations: vec![],
    });
    violations.extend(rep.violations.iter().cloned());
    violations.truncate(MAX_VIOLATIONS);
    AgentVerification {
        ok: ran && rep.ok() && start_ok && bids_match && legs_consistent,
        collision_free: rep.collision_free,
        speed_ok: rep.speed_ok,
        in_bounds: rep.in_bounds,
        horizon_ok: rep.horizon_ok,
        rendezvous_ok: rep.rendezvous_ok,
        start_ok,
        bids_match,
        legs_consistent,
        min_clearance_m: Some(rep.min_clearance_m).filter(|c| c.is_finite()),
        max_speed_seen: if rep.max_speed_seen.is_finite() {
            rep.max_speed_seen
        } else {
            0.0
        },
        violations,
    }
}

/// When the kills left the survivors in more than one part of the
/// topology (a line's or star's relay killed), the note that says so:
/// survivors in different parts cannot hear each other, so they finish
/// split and cannot agree (the run fails by construction, not by CBBA).
fn topology_cut(
    scenario: &Scenario,
    survivors: &[usize],
    killed: &BTreeSet<usize>,
) -> Option<String> {
    if killed.is_empty() || survivors.len() < 2 {
        return None;
    }
    let mut placed = vec![false; scenario.agents.len()];
    let mut parts: Vec<Vec<usize>> = Vec::new();
    for &s in survivors {
        if placed[s] {
            continue;
        }
        placed[s] = true;
        let (mut todo, mut members) = (vec![s], Vec::new());
        while let Some(a) = todo.pop() {
            members.push(a);
            for &b in survivors {
                if !placed[b] && scenario.linked(a, b) {
                    placed[b] = true;
                    todo.push(b);
                }
            }
        }
        members.sort();
        parts.push(members);
    }
    if parts.len() < 2 {
        return None;
    }
    let topology = match &scenario.comms.topology {
        Topology::Full => "full".to_string(),
        Topology::Ring => "ring".into(),
        Topology::Line => "line".into(),
        Topology::Star => "star".into(),
        Topology::Range(r) => format!("range {r} m"),
    };
    let list = |v: &[usize]| {
        v.iter()
            .map(|a| a.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    };
    let killed: Vec<usize> = killed.iter().copied().collect();
    Some(format!(
        "topology cut: killing agent(s) {} split the {topology} topology into {}: agents in different parts cannot hear each other, so they cannot agree",
        list(&killed),
        parts.iter().map(|p| format!("{{{}}}", list(p))).collect::<Vec<_>>().join(" | ")
    ))
}
