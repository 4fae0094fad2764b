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
//! * **Separated**: every pair of survivors at least r_i + r_j +
//!   `planner.separation_margin` apart at every instant up to the horizon
//!   ([`crate::check_separation`], exact in continuous time); with
//!   `planner.deconflict = false` measured and noted, not required.

use crate::check::{check, Findings, Invariants};
use crate::files::{duplicate_files, mission_hash, read_agent_file, AgentFile};
use crate::separation::Separation;
use crate::verify::{AgentVerification, Verification};
use cbba_results::{AgentResult, AgentStatus, Counters, TransportKind};
use scenario::{NetemConfig, Scenario, Topology};
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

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

/// One agent's line of the summary.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AgentSummary {
    /// Agent id (file order in the scenario) and name.
    pub id: usize,
    pub name: String,
    /// How it ended.
    pub status: Outcome,
    /// Its process's exit code, when the runner knows it.
    pub exit_code: Option<i32>,
    /// Why the file could not be used, for missing/unreadable.
    pub error: Option<String>,
    /// Its bundle (selection order), path (execution order), the arrival
    /// at each task of the path (s) and its finish time (s), from its file.
    pub bundle: Vec<String>,
    pub path: Vec<String>,
    pub arrivals: Vec<f64>,
    pub finish_time: f64,
    /// Its counters (zero without a usable result), flattened: the
    /// agent's line keeps the names `messages_sent`, `gcs_solves`, ...
    #[serde(flatten)]
    pub counters: Counters,
    /// When its state last changed (`AgentResult::converged_after_s`).
    pub converged_after_s: Option<f64>,
    /// When it knew every agent agreed (`AgentResult::agreed_after_s`).
    pub agreed_after_s: Option<f64>,
    /// When its first bundle build finished (`AgentResult::first_bundle_s`).
    #[serde(default)]
    pub first_bundle_s: Option<f64>,
    /// Largest gap between two of its publications (ms).
    #[serde(default)]
    pub max_publish_gap_ms: Option<f64>,
    /// Its process's run time (s).
    pub wall_time_s: Option<f64>,
    /// Its final (y, z) digest: equal digests mean agreement.
    pub digest: Option<String>,
    /// Peers it saw die, and peers it could not hear at the end.
    pub dead: Vec<usize>,
    pub unreachable: Vec<usize>,
    /// Its trajectory's verification (`None` without a path).
    pub verification: Option<AgentVerification>,
}

/// One task's line of the summary (the agreed view).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TaskSummary {
    /// Task name, and whether it moves (the table marks it).
    pub name: String,
    pub moving: bool,
    /// Winning agent id, or null.
    pub winner: Option<usize>,
    /// The winner's name, for readers of the JSON.
    pub winner_name: Option<String>,
    /// The winning bid (null when unknown or not finite).
    pub bid: Option<f64>,
    /// Arrival of the winner's committed trajectory (s).
    pub arrival: Option<f64>,
}

/// A task in two or more survivors' paths: the plan is not valid.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DoubleAssignment {
    /// The task's name.
    pub task: String,
    /// The agents whose paths hold it (ids, ascending).
    pub agents: Vec<usize>,
}

/// `<out>/summary.json`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Summary {
    /// `[mission] name`, the scenario's digest, the file it came from and
    /// the mission seed: which run this is.
    pub mission: String,
    pub mission_hash: String,
    pub config: String,
    pub seed: u64,
    /// The link model every agent ran with (scenario `[netem]` + `--netem`).
    pub netem: NetemConfig,
    /// The `--netem` spec as given.
    pub netem_spec: Option<String>,
    /// One line per agent and per task, in scenario order.
    pub agents: Vec<AgentSummary>,
    pub tasks: Vec<TaskSummary>,
    /// Agents the runner killed.
    pub killed: Vec<usize>,
    /// Tasks in some survivor's path.
    pub completed: usize,
    /// Tasks in the scenario.
    pub total_tasks: usize,
    /// Latest task arrival (s).
    pub mission_duration: f64,
    /// Sum of the survivors' committed leg costs (planner cost units).
    #[serde(default)]
    pub total_cost: f64,
    /// How the agents bid (`planner.bids`); `None` in older files.
    #[serde(default)]
    pub bids: Option<scenario::Bids>,
    /// The invariants of the module docs.
    pub agreed: bool,
    pub conflict_free: bool,
    /// Tasks in two or more paths (empty in a valid plan); the table and
    /// `problems[0]` name them.
    #[serde(default)]
    pub double_assigned: Vec<DoubleAssignment>,
    /// No task left that a survivor could have taken.
    pub complete: bool,
    /// All committed trajectories together.
    pub verification: Verification,
    /// Closest approach of two survivors: the pair with the smallest
    /// clearance (`verification.separated` says whether every pair held).
    pub separation: Option<Separation>,
    /// Every pair of survivors closer than required, worst first.
    #[serde(default)]
    pub separation_violations: Vec<Separation>,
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
    /// The agents' counters summed, flattened like [`AgentSummary::counters`].
    #[serde(flatten)]
    pub counters: Counters,
    /// The runner's wall time, else the survivors' longest (s).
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

/// The merge: `files[id]` is agent `id`'s file.
pub fn summarize(
    scenario: &Scenario,
    files: &[AgentFile],
    info: &RunInfo,
) -> crate::Result<Summary> {
    check_run_info(scenario, files, info)?;
    let netem = match &info.netem_spec {
        Some(s) => netem::NetemSpec::parse(s)?.apply(scenario.netem.as_ref())?,
        None => netem::NetemSpec::default().apply(scenario.netem.as_ref())?,
    };
    let mut agents = judge_agents(scenario, files, info);
    let team = judge_team(scenario, info, &mut agents);
    Ok(assemble(scenario, info, netem, agents, team))
}

/// Every agent's line and what its ending says, before the team is judged.
struct Agents<'a> {
    /// One line per agent, in id order.
    lines: Vec<AgentSummary>,
    /// The survivors with a usable result.
    alive: Vec<&'a AgentResult>,
    /// Problems and notes so far, in the summary's order.
    found: Findings,
}

/// One line per agent, and the problems and notes of how each ended.
fn judge_agents<'a>(scenario: &Scenario, files: &'a [AgentFile], info: &RunInfo) -> Agents<'a> {
    let mut agents = Agents {
        lines: Vec::with_capacity(files.len()),
        alive: Vec::new(),
        found: Findings::default(),
    };
    for (id, file) in files.iter().enumerate() {
        let ended = Ended::of(file, info.killed.contains(&id));
        let exit_code = info.exit_codes.get(&id).copied();
        let label = format!("agent {id} ({})", scenario.agents[id].name);
        judge_agent(&label, &ended, exit_code, &info.killed, &mut agents.found);
        agents
            .lines
            .push(agent_line(scenario, id, &ended, exit_code));
        agents.alive.extend(ended.result);
    }
    agents
}

/// The team's verdict: the invariant checker over the survivors that ran
/// this mission, whose problems and notes join the agents' own.
struct Team {
    /// What [`check`] found.
    inv: Invariants,
    /// Agreed, and every survivor had a usable result.
    agreed: bool,
}

/// Checks the survivors together; fills in each agent's verification and
/// leaves only the survivors of this team in `agents.alive`.
fn judge_team(scenario: &Scenario, info: &RunInfo, agents: &mut Agents) -> Team {
    let found = &mut agents.found;
    let survivors: Vec<usize> = (0..scenario.agents.len())
        .filter(|k| !info.killed.contains(k))
        .collect();
    if survivors.is_empty() {
        found.problems.push("every agent was killed".into());
    }
    (found.notes).extend(topology_cut(scenario, &survivors, &info.killed));
    let all_present = agents.alive.len() == survivors.len();
    // An agent that stopped misconfigured holds no plan of this team.
    agents.alive.retain(|r| !misconfigured(r.status));
    let inv = check(scenario, &agents.alive, &info.killed);
    // A task in two paths heads the list: whatever else failed, the plan
    // must not be read as valid.
    let n_double = inv.double_assigned.len();
    (found.problems).splice(0..0, inv.problems[..n_double].iter().cloned());
    (found.problems).extend(inv.problems[n_double..].iter().cloned());
    found.notes.extend(inv.notes.iter().cloned());
    for (id, v) in &inv.per_agent {
        agents.lines[*id].verification = Some(v.clone());
    }
    Team {
        agreed: inv.agreed && all_present,
        inv,
    }
}

/// `summary.json` from the agents' lines and the team's verdict.
fn assemble(
    scenario: &Scenario,
    info: &RunInfo,
    netem: NetemConfig,
    agents: Agents,
    team: Team,
) -> Summary {
    let Agents {
        lines,
        alive,
        found,
    } = agents;
    let inv = team.inv;
    let times = Times::of(&alive, info);
    Summary {
        mission: scenario.mission.name.clone(),
        mission_hash: mission_hash(scenario),
        config: scenario.source.display().to_string(),
        seed: scenario.mission.seed,
        netem,
        netem_spec: info.netem_spec.clone(),
        counters: lines.iter().map(|a| &a.counters).sum(),
        tasks: task_lines(scenario, &inv),
        agents: lines,
        killed: info.killed.iter().copied().collect(),
        completed: inv.completed,
        total_tasks: scenario.tasks.len(),
        mission_duration: inv.arrival_of.values().copied().fold(0.0, f64::max),
        total_cost: (alive.iter())
            .flat_map(|r| r.legs.iter().map(|l| l.cost))
            .sum(),
        bids: Some(scenario.planner.bids),
        agreed: team.agreed,
        conflict_free: inv.conflict_free,
        double_assigned: (inv.double_assigned.iter())
            .map(|(task, agents)| DoubleAssignment {
                task: task.clone(),
                agents: agents.clone(),
            })
            .collect(),
        complete: inv.complete,
        ok: found.problems.is_empty(),
        verification: inv.verification,
        separation: inv.separation,
        separation_violations: inv.separation_violations,
        convergence_time_s: times.convergence,
        agreement_time_s: times.agreement,
        first_bundle_time_s: times.first_bundle,
        max_publish_gap_ms: times.max_publish_gap_ms,
        wall_time_s: times.wall,
        insecure_agents: ran_over(&alive, Some(TransportKind::TcpInsecure)),
        transport_unknown: ran_over(&alive, None),
        problems: found.problems,
        notes: found.notes,
    }
}

/// One file per agent, and the killed agents are the scenario's.
fn check_run_info(scenario: &Scenario, files: &[AgentFile], info: &RunInfo) -> crate::Result<()> {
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
    Ok(())
}

/// How one agent ended: its file read in the light of the runner's kills.
struct Ended<'a> {
    /// What the summary says.
    status: Outcome,
    /// Why its file could not be used (missing or unreadable).
    error: Option<String>,
    /// Its result, when it was not killed and the file is usable.
    result: Option<&'a AgentResult>,
}

impl<'a> Ended<'a> {
    fn of(file: &'a AgentFile, killed: bool) -> Ended<'a> {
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
        Ended {
            status,
            error,
            result,
        }
    }
}

/// The problems and notes one agent's ending makes, one rule per outcome.
fn judge_agent(
    label: &str,
    ended: &Ended,
    exit_code: Option<i32>,
    killed: &BTreeSet<usize>,
    found: &mut Findings,
) {
    match ended.status {
        Outcome::Done | Outcome::Killed => {}
        Outcome::Missing | Outcome::Unreadable => found.problems.push(format!(
            "{label}: {}{}",
            ended.error.clone().unwrap_or_default(),
            exit_code
                .map(|c| format!(" (exit code {c})"))
                .unwrap_or_default()
        )),
        Outcome::Split => judge_split(label, ended.result, killed, found),
        Outcome::DuplicateId | Outcome::WrongMission => {
            let why = (ended.result)
                .and_then(|r| r.duplicate_id.clone().or_else(|| r.config_mismatch.clone()))
                .unwrap_or_default();
            (found.problems).push(format!("{label}: status {}: {why}", ended.status.as_str()))
        }
        other => found
            .problems
            .push(format!("{label}: status {}", other.as_str())),
    }
    if let Some(d) = ended.result.and_then(|r| r.duplicate_id.as_ref()) {
        if ended.status != Outcome::DuplicateId {
            found.problems.push(format!("{label}: {d}"));
        }
    }
}

/// A split is finished when every agent it could not reach was killed;
/// a split with nobody unreachable is a process that was away.
fn judge_split(
    label: &str,
    result: Option<&AgentResult>,
    killed: &BTreeSet<usize>,
    found: &mut Findings,
) {
    let u = result.map(|r| r.unreachable.clone()).unwrap_or_default();
    if u.is_empty() {
        // Nobody unreachable: it split because it was away (a suspended
        // process that heard no peer after gave up its tasks). Not "split
        // from killed agents": that would be vacuously true and hide it.
    } else if u.iter().all(|k| killed.contains(k)) {
        // A killed peer whose token went while it was (nearly) unheard
        // looks like a partition from inside; finishing without it is right.
        found.notes.push(format!(
            "{label}: finished split from agents {u:?}, which were killed (counted unreachable, not dead)"
        ));
    } else {
        (found.problems).push(format!("{label}: finished split, agents {u:?} unreachable"))
    }
    let stall = result.filter(|r| r.released_after_stall).map(|r| {
        format!(
            "{label}: was suspended for {:.1} s and heard no peer after: it gave up its tasks",
            r.longest_stall_s
        )
    });
    match stall {
        // Its own line is the problem when nothing else names it.
        Some(line) if u.is_empty() => found.problems.push(line),
        Some(line) => found.notes.push(line),
        None if u.is_empty() => {
            (found.problems).push(format!("{label}: finished split, no peer unreachable"))
        }
        None => {}
    }
}

/// It stopped because it is not part of this team's run.
fn misconfigured(status: AgentStatus) -> bool {
    matches!(status, AgentStatus::DuplicateId | AgentStatus::WrongMission)
}

/// Agent `id`'s line of the summary (verification filled in later).
fn agent_line(
    scenario: &Scenario,
    id: usize,
    ended: &Ended,
    exit_code: Option<i32>,
) -> AgentSummary {
    let r = ended.result;
    AgentSummary {
        id,
        name: scenario.agents[id].name.clone(),
        status: ended.status,
        exit_code,
        error: ended.error.clone(),
        bundle: r.map(|r| r.bundle.clone()).unwrap_or_default(),
        path: r.map(|r| r.path.clone()).unwrap_or_default(),
        arrivals: r.map(|r| r.arrivals.clone()).unwrap_or_default(),
        finish_time: r.map_or(0.0, |r| r.finish_time),
        counters: r.map(|r| r.counters.clone()).unwrap_or_default(),
        converged_after_s: r.map(|r| r.converged_after_s),
        agreed_after_s: r.and_then(|r| r.agreed_after_s),
        first_bundle_s: r.and_then(|r| r.first_bundle_s),
        max_publish_gap_ms: r.map(|r| r.max_publish_gap_ms),
        wall_time_s: r.map(|r| r.wall_time_s),
        digest: r.map(|r| r.digest.clone()),
        dead: r.map(|r| r.dead.clone()).unwrap_or_default(),
        unreachable: r.map(|r| r.unreachable.clone()).unwrap_or_default(),
        verification: None,
    }
}

/// One line per task of the agreed view.
fn task_lines(scenario: &Scenario, inv: &Invariants) -> Vec<TaskSummary> {
    (scenario.tasks.iter().zip(&inv.view))
        .map(|(t, v)| TaskSummary {
            name: t.name.clone(),
            moving: t.is_moving(),
            winner: v.winner,
            winner_name: (v.winner)
                .and_then(|w| scenario.agents.get(w))
                .map(|a| a.name.clone()),
            bid: v.bid.filter(|b| b.is_finite()),
            arrival: inv.arrival_of.get(&t.name).copied(),
        })
        .collect()
}

/// The run's times, from the survivors' own figures.
struct Times {
    /// The runner's wall time, else the survivors' longest.
    wall: f64,
    /// Latest `converged_after_s` (`None` without a survivor).
    convergence: Option<f64>,
    /// Latest `agreed_after_s`; like the two below, `None` unless every
    /// survivor reports one.
    agreement: Option<f64>,
    /// Latest `first_bundle_s`.
    first_bundle: Option<f64>,
    /// Largest `max_publish_gap_ms`.
    max_publish_gap_ms: Option<f64>,
}

impl Times {
    fn of(alive: &[&AgentResult], info: &RunInfo) -> Times {
        let latest = |f: fn(&AgentResult) -> Option<f64>| {
            if alive.is_empty() {
                return None;
            }
            (alive.iter().map(|r| f(r)).collect::<Option<Vec<f64>>>())
                .map(|v| v.into_iter().fold(0.0, f64::max))
        };
        Times {
            wall: (info.wall_time_s)
                .unwrap_or_else(|| alive.iter().map(|r| r.wall_time_s).fold(0.0, f64::max)),
            convergence: latest(|r| Some(r.converged_after_s)),
            agreement: latest(|r| r.agreed_after_s),
            first_bundle: latest(|r| r.first_bundle_s),
            max_publish_gap_ms: latest(|r| Some(r.max_publish_gap_ms)),
        }
    }
}

/// The survivors whose result names transport `kind`.
fn ran_over(alive: &[&AgentResult], kind: Option<TransportKind>) -> Vec<usize> {
    (alive.iter())
        .filter(|r| r.transport == kind)
        .map(|r| r.id)
        .collect()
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
