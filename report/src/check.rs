//! The one invariant checker (docs/DESIGN.md §9): agreement, conflicts,
//! completeness, verification and separation over a set of agent results.
//! The mission report ([`crate::summarize`]) and the coordinator-free tests
//! both judge runs with it.

use crate::summary::{verify_agent, AgentVerification, Verification, SEPARATION_STEP_S};
use crate::traj::{min_separation, Separation, Trajectory};
use cbba_results::AgentResult;
use scenario::Scenario;
use std::collections::{BTreeMap, BTreeSet};

/// What [`check`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct Invariants {
    /// Equal digests and equal task views (winner and bid per task), every
    /// view listing the scenario's tasks in order.
    pub agreed: bool,
    /// No task in two paths or twice in one; every task in a path is won by
    /// that path's agent; every task won by a present agent is in its path;
    /// bundles within capacity and paths a reordering of bundles.
    pub conflict_free: bool,
    /// No task still won by an absent agent; unassigned tasks only when
    /// every present agent's bundle is full, or every one with room
    /// declined the task (no feasible or profitable insertion).
    pub complete: bool,
    /// Tasks nobody won (in scenario order).
    pub unassigned: Vec<String>,
    /// Tasks in some path.
    pub completed: usize,
    /// All trajectories together.
    pub verification: Verification,
    /// Each present agent's trajectory, by id (agents with no path are skipped).
    pub per_agent: BTreeMap<usize, AgentVerification>,
    /// Closest approach of two agents (reported, not judged).
    pub separation: Option<Separation>,
    /// The agreed view per task: (winner, bid) of the first result.
    pub view: Vec<(Option<usize>, Option<f64>)>,
    /// Task name → committed arrival.
    pub arrival_of: BTreeMap<String, f64>,
    /// Task name → the agent whose path holds it (the first, in id order,
    /// when several do: see `double_assigned`).
    pub holder: BTreeMap<String, usize>,
    /// Task name → every agent whose path holds it, for tasks in two or
    /// more paths: not a valid plan, whatever else holds.
    pub double_assigned: BTreeMap<String, Vec<usize>>,
    /// Every failed invariant, in words, most fundamental first.
    pub problems: Vec<String>,
    /// Things worth knowing that fail nothing.
    pub notes: Vec<String>,
}

impl Invariants {
    /// Agreed, conflict-free, complete and verified.
    pub fn ok(&self) -> bool {
        self.problems.is_empty()
    }
}

/// Checks the results of the agents that should agree (`alive`, e.g. the
/// survivors, or one side of a partition). `absent` are the agents that
/// should hold nothing (killed, or beyond a partition).
pub fn check(scenario: &Scenario, alive: &[&AgentResult], absent: &BTreeSet<usize>) -> Invariants {
    let mut problems = Vec::new();
    let mut notes = Vec::new();
    let mut per_agent = BTreeMap::new();
    let mut agreed = !alive.is_empty();
    if let Some(first) = alive.first() {
        for r in &alive[1..] {
            if r.digest != first.digest {
                agreed = false;
                problems.push(format!(
                    "disagreement: agent {} has digest {}, agent {} has {}",
                    first.id, first.digest, r.id, r.digest
                ));
            } else if !same_views(first, r) {
                agreed = false;
                problems.push(format!(
                    "disagreement: agents {} and {} have equal digests but different task views",
                    first.id, r.id
                ));
            }
        }
        for r in alive {
            if r.tasks.len() != scenario.tasks.len()
                || r.tasks
                    .iter()
                    .zip(&scenario.tasks)
                    .any(|(v, t)| v.task != t.name)
            {
                agreed = false;
                problems.push(format!(
                    "agent {}: its task view does not list the scenario's {} tasks in order",
                    r.id,
                    scenario.tasks.len()
                ));
            }
        }
    }

    // The agreed view (the first survivor's; with disagreement the table
    // still shows something, and `agreed` says not to trust it).
    let view: Vec<(Option<usize>, Option<f64>)> = (0..scenario.tasks.len())
        .map(|j| {
            alive
                .first()
                .and_then(|r| r.tasks.get(j))
                .map_or((None, None), |v| (v.winner, Some(v.bid)))
        })
        .collect();

    // Conflicts.
    let mut conflict_free = true;
    let mut holder: BTreeMap<String, usize> = BTreeMap::new();
    let mut holders: BTreeMap<String, Vec<usize>> = BTreeMap::new();
    let mut arrival_of: BTreeMap<String, f64> = BTreeMap::new();
    for r in alive {
        let cap = scenario.agents[r.id].capacity;
        if r.bundle.len() > cap {
            conflict_free = false;
            problems.push(format!(
                "conflict: agent {} holds {} tasks, capacity {cap}",
                r.id,
                r.bundle.len()
            ));
        }
        let (mut b, mut p) = (r.bundle.clone(), r.path.clone());
        b.sort();
        p.sort();
        if b != p {
            conflict_free = false;
            problems.push(format!(
                "conflict: agent {} path {:?} is not a reordering of its bundle {:?}",
                r.id, r.path, r.bundle
            ));
        }
        for (task, &t) in r.path.iter().zip(&r.arrivals) {
            let Some(j) = scenario.task_index(task) else {
                conflict_free = false;
                problems.push(format!("agent {}: path has unknown task `{task}`", r.id));
                continue;
            };
            let agents = holders.entry(task.clone()).or_default();
            if agents.contains(&r.id) {
                conflict_free = false;
                problems.push(format!("conflict: `{task}` twice in agent {}'s path", r.id));
            } else {
                agents.push(r.id);
            }
            holder.entry(task.clone()).or_insert(r.id);
            arrival_of.entry(task.clone()).or_insert(t);
            if view[j].0 != Some(r.id) {
                conflict_free = false;
                problems.push(format!(
                    "conflict: `{task}` is in agent {}'s path but the agreed winner is {}",
                    r.id,
                    view[j].0.map_or("nobody".into(), |w| format!("agent {w}"))
                ));
            }
        }
    }
    // A task in two paths first: two vehicles would serve it.
    let double_assigned: BTreeMap<String, Vec<usize>> =
        holders.into_iter().filter(|(_, a)| a.len() > 1).collect();
    let mut double = Vec::new();
    for (task, agents) in &double_assigned {
        conflict_free = false;
        double.push(format!(
            "conflict: `{task}` in the paths of agents {} ({}): not a valid plan",
            and_list(agents.iter().map(|a| a.to_string())),
            agents
                .iter()
                .map(|&a| scenario.agents.get(a).map_or("?", |x| x.name.as_str()))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    problems.splice(0..0, double);
    for (j, t) in scenario.tasks.iter().enumerate() {
        if let Some(w) = view[j].0 {
            let in_path = alive.iter().any(|r| r.id == w && r.path.contains(&t.name));
            if !absent.contains(&w) && alive.iter().any(|r| r.id == w) && !in_path {
                conflict_free = false;
                problems.push(format!(
                    "conflict: agent {w} won `{}` but it is not in its path",
                    t.name
                ));
            }
        }
    }

    // Completeness.
    let mut complete = true;
    let spare: usize = alive
        .iter()
        .map(|r| scenario.agents[r.id].capacity.saturating_sub(r.path.len()))
        .sum();
    let mut unassigned = Vec::new();
    for (j, t) in scenario.tasks.iter().enumerate() {
        match view[j].0 {
            Some(w) if absent.contains(&w) => {
                complete = false;
                problems.push(format!(
                    "incomplete: `{}` is still assigned to killed agent {w}",
                    t.name
                ));
            }
            Some(_) => {}
            None => unassigned.push(t.name.clone()),
        }
    }
    if !unassigned.is_empty() && !alive.is_empty() {
        if spare > 0 {
            // A greedy auction fills bundles in bid order: a task left
            // over is no fault when every survivor with room has no
            // feasible, or no profitable, insertion for it (each says so
            // in its result file).
            let roomy: Vec<&AgentResult> = (alive.iter().copied())
                .filter(|r| r.path.len() < scenario.agents[r.id].capacity)
                .collect();
            let (declined, open): (Vec<String>, Vec<String>) = unassigned
                .iter()
                .cloned()
                .partition(|t| (roomy.iter()).all(|r| r.declined.iter().any(|d| d.task == *t)));
            if !declined.is_empty() {
                let ids: Vec<String> = roomy.iter().map(|r| r.id.to_string()).collect();
                notes.push(format!(
                    "declined: {} unassigned; every survivor with room ({} {}) has no feasible or profitable insertion for it",
                    declined.join(", "),
                    if ids.len() == 1 { "agent" } else { "agents" },
                    ids.join(", ")
                ));
            }
            if !open.is_empty() {
                complete = false;
                problems.push(format!(
                    "incomplete: {} unassigned while survivors had {spare} free bundle slots",
                    open.join(", ")
                ));
            }
        } else {
            notes.push(format!(
                "capacity-limited: {} unassigned, every survivor's bundle is full",
                unassigned.join(", ")
            ));
        }
    }

    // Verification.
    let mut ver = Verification {
        ok: true,
        collision_free: true,
        speed_ok: true,
        in_bounds: true,
        horizon_ok: true,
        rendezvous_ok: true,
        start_ok: true,
        bids_match: true,
        legs_consistent: true,
        min_clearance_m: None,
        max_speed_seen: 0.0,
        trajectories: 0,
    };
    let mut trajs = Vec::new();
    let mut radii = Vec::new();
    for r in alive {
        let start = scenario.agents[r.id].start;
        trajs.push(Trajectory::from_result(r, start));
        radii.push(scenario.agents[r.id].radius);
        if r.legs.is_empty() && r.path.is_empty() {
            continue;
        }
        let v = verify_agent(scenario, r);
        ver.trajectories += 1;
        ver.collision_free &= v.collision_free;
        ver.speed_ok &= v.speed_ok;
        ver.in_bounds &= v.in_bounds;
        ver.horizon_ok &= v.horizon_ok;
        ver.rendezvous_ok &= v.rendezvous_ok;
        ver.start_ok &= v.start_ok;
        ver.bids_match &= v.bids_match;
        ver.legs_consistent &= v.legs_consistent;
        ver.max_speed_seen = ver.max_speed_seen.max(v.max_speed_seen);
        if let Some(c) = v.min_clearance_m {
            ver.min_clearance_m = Some(ver.min_clearance_m.map_or(c, |m: f64| m.min(c)));
        }
        if !v.ok {
            ver.ok = false;
            problems.push(format!(
                "verification failed for agent {}: {}",
                r.id,
                v.violations
                    .first()
                    .cloned()
                    .unwrap_or_else(|| "see summary.json".into())
            ));
        }
        per_agent.insert(r.id, v);
    }
    let separation = min_separation(&trajs, &radii, SEPARATION_STEP_S);
    if let Some(s) = &separation {
        if !s.ok {
            notes.push(format!(
                "agents {} and {} come within {:.2} m at t = {:.2} s (radii sum {:.2} m): not deconflicted",
                s.agents[0], s.agents[1], s.min_distance_m, s.time_s, s.required_m
            ));
        }
    }

    Invariants {
        agreed,
        conflict_free,
        complete,
        unassigned,
        completed: holder.len(),
        verification: ver,
        per_agent,
        separation,
        view,
        arrival_of,
        holder,
        double_assigned,
        problems,
        notes,
    }
}

/// "0 and 1", "0, 1 and 2".
fn and_list(items: impl Iterator<Item = String>) -> String {
    let v: Vec<String> = items.collect();
    match v.split_last() {
        Some((last, rest)) if !rest.is_empty() => format!("{} and {last}", rest.join(", ")),
        _ => v.join(""),
    }
}

fn same_views(a: &AgentResult, b: &AgentResult) -> bool {
    a.tasks.len() == b.tasks.len()
        && a.tasks.iter().zip(&b.tasks).all(|(x, y)| {
            x.task == y.task && x.winner == y.winner && x.bid.to_bits() == y.bid.to_bits()
        })
}
