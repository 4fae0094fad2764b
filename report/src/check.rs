//! The one invariant checker (docs/DESIGN.md §9): agreement, conflicts,
//! completeness, verification and separation over a set of agent results.
//! The mission report ([`crate::summarize`]) and the coordinator-free tests
//! both judge runs with it.

use crate::separation::{check_separation, Separation};
use crate::traj::Trajectory;
use crate::verify::{verify_agent, AgentVerification, Verification};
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
    /// Closest approach of two agents: the pair with the smallest
    /// clearance (distance minus r_i + r_j + margin).
    pub separation: Option<Separation>,
    /// Every pair closer than required, worst first (a problem with
    /// `planner.deconflict`, a note without).
    pub separation_violations: Vec<Separation>,
    /// The agreed view, one entry per task in scenario order.
    pub view: Vec<AgreedTask>,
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

/// One task as the first present agent sees it (with disagreement the
/// table still shows something, and `agreed` says not to trust it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AgreedTask {
    /// Its winner, `None` when nobody won it (or nobody is present).
    pub winner: Option<usize>,
    /// The winning bid, `None` without a present agent.
    pub bid: Option<f64>,
}

/// Problems and notes in the order they are found.
#[derive(Debug, Default)]
pub(crate) struct Findings {
    /// Failed invariants, in words.
    pub problems: Vec<String>,
    /// Facts that fail nothing.
    pub notes: Vec<String>,
}

/// Checks the results of the agents that should agree (`alive`, e.g. the
/// survivors, or one side of a partition). `absent` are the agents that
/// should hold nothing (killed, or beyond a partition).
pub fn check(scenario: &Scenario, alive: &[&AgentResult], absent: &BTreeSet<usize>) -> Invariants {
    let mut found = Findings::default();
    let agreed = agreement(scenario, alive, &mut found);
    let view = agreed_view(scenario, alive);
    let held = holdings(scenario, alive, &view, &mut found);
    // A task in two paths first: two vehicles would serve it.
    let double = double_assignment_problems(scenario, &held.double_assigned);
    found.problems.splice(0..0, double);
    let wins_held = won_tasks_are_held(scenario, alive, absent, &view, &mut found);
    let completeness = completeness(scenario, alive, absent, &view, &mut found);
    let mut verified = verification(scenario, alive, &mut found);
    let separation = separation(scenario, alive, &mut found);
    let total = &mut verified.total;
    total.separated = separation.separated;
    total.min_separation_m = separation.closest.as_ref().map(|s| s.clearance_m);
    total.ok &= separation.separated || !scenario.planner.deconflict;
    Invariants {
        agreed,
        conflict_free: held.conflict_free && held.double_assigned.is_empty() && wins_held,
        complete: completeness.complete,
        unassigned: completeness.unassigned,
        completed: held.holder.len(),
        verification: verified.total,
        per_agent: verified.per_agent,
        separation: separation.closest,
        separation_violations: separation.violations,
        view,
        arrival_of: held.arrival_of,
        holder: held.holder,
        double_assigned: held.double_assigned,
        problems: found.problems,
        notes: found.notes,
    }
}

/// Equal digests, equal task views, and every view listing the scenario's
/// tasks in order.
fn agreement(scenario: &Scenario, alive: &[&AgentResult], found: &mut Findings) -> bool {
    let Some(first) = alive.first() else {
        return false;
    };
    let mut agreed = true;
    for r in &alive[1..] {
        if r.digest != first.digest {
            agreed = false;
            found.problems.push(format!(
                "disagreement: agent {} has digest {}, agent {} has {}",
                first.id, first.digest, r.id, r.digest
            ));
        } else if !same_views(first, r) {
            agreed = false;
            found.problems.push(format!(
                "disagreement: agents {} and {} have equal digests but different task views",
                first.id, r.id
            ));
        }
    }
    for r in alive {
        let in_order = r.tasks.len() == scenario.tasks.len()
            && (r.tasks.iter().zip(&scenario.tasks)).all(|(v, t)| v.task == t.name);
        if !in_order {
            agreed = false;
            found.problems.push(format!(
                "agent {}: its task view does not list the scenario's {} tasks in order",
                r.id,
                scenario.tasks.len()
            ));
        }
    }
    agreed
}

/// The first present agent's view of every task.
fn agreed_view(scenario: &Scenario, alive: &[&AgentResult]) -> Vec<AgreedTask> {
    (0..scenario.tasks.len())
        .map(|j| {
            let v = alive.first().and_then(|r| r.tasks.get(j));
            AgreedTask {
                winner: v.and_then(|v| v.winner),
                bid: v.map(|v| v.bid),
            }
        })
        .collect()
}

/// Who holds which task, from the present agents' paths.
struct Holdings {
    /// Bundles within capacity, paths a reordering of bundles, no unknown
    /// task or task twice in a path, every task in a path won by its agent.
    conflict_free: bool,
    /// Task → the first agent (by id) whose path holds it.
    holder: BTreeMap<String, usize>,
    /// Task → its arrival in that agent's path.
    arrival_of: BTreeMap<String, f64>,
    /// Tasks in two or more paths → those agents.
    double_assigned: BTreeMap<String, Vec<usize>>,
}

fn holdings(
    scenario: &Scenario,
    alive: &[&AgentResult],
    view: &[AgreedTask],
    found: &mut Findings,
) -> Holdings {
    let mut conflict_free = true;
    let mut holder = BTreeMap::new();
    let mut holders: BTreeMap<String, Vec<usize>> = BTreeMap::new();
    let mut arrival_of = BTreeMap::new();
    for r in alive {
        conflict_free &= bundle_fits(scenario, r, found);
        for (task, &t) in r.path.iter().zip(&r.arrivals) {
            let Some(j) = scenario.task_index(task) else {
                conflict_free = false;
                (found.problems).push(format!("agent {}: path has unknown task `{task}`", r.id));
                continue;
            };
            let agents = holders.entry(task.clone()).or_default();
            if agents.contains(&r.id) {
                conflict_free = false;
                (found.problems).push(format!("conflict: `{task}` twice in agent {}'s path", r.id));
            } else {
                agents.push(r.id);
            }
            holder.entry(task.clone()).or_insert(r.id);
            arrival_of.entry(task.clone()).or_insert(t);
            if view[j].winner != Some(r.id) {
                conflict_free = false;
                found.problems.push(format!(
                    "conflict: `{task}` is in agent {}'s path but the agreed winner is {}",
                    r.id,
                    view[j]
                        .winner
                        .map_or("nobody".into(), |w| format!("agent {w}"))
                ));
            }
        }
    }
    Holdings {
        conflict_free,
        holder,
        arrival_of,
        double_assigned: holders.into_iter().filter(|(_, a)| a.len() > 1).collect(),
    }
}

/// The bundle is within capacity and the path is a reordering of it.
fn bundle_fits(scenario: &Scenario, r: &AgentResult, found: &mut Findings) -> bool {
    let mut fits = true;
    let cap = scenario.agents[r.id].capacity;
    if r.bundle.len() > cap {
        fits = false;
        found.problems.push(format!(
            "conflict: agent {} holds {} tasks, capacity {cap}",
            r.id,
            r.bundle.len()
        ));
    }
    let (mut b, mut p) = (r.bundle.clone(), r.path.clone());
    b.sort();
    p.sort();
    if b != p {
        fits = false;
        found.problems.push(format!(
            "conflict: agent {} path {:?} is not a reordering of its bundle {:?}",
            r.id, r.path, r.bundle
        ));
    }
    fits
}

/// One line per task in two or more paths, naming the agents.
fn double_assignment_problems(
    scenario: &Scenario,
    double_assigned: &BTreeMap<String, Vec<usize>>,
) -> Vec<String> {
    (double_assigned.iter())
        .map(|(task, agents)| {
            format!(
                "conflict: `{task}` in the paths of agents {} ({}): not a valid plan",
                and_list(agents.iter().map(|a| a.to_string())),
                agents
                    .iter()
                    .map(|&a| scenario.agents.get(a).map_or("?", |x| x.name.as_str()))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        })
        .collect()
}

/// Every task won by a present agent is in that agent's path.
fn won_tasks_are_held(
    scenario: &Scenario,
    alive: &[&AgentResult],
    absent: &BTreeSet<usize>,
    view: &[AgreedTask],
    found: &mut Findings,
) -> bool {
    let mut held = true;
    for (t, w) in scenario.tasks.iter().zip(view) {
        let Some(w) = w.winner else { continue };
        let in_path = alive.iter().any(|r| r.id == w && r.path.contains(&t.name));
        if !absent.contains(&w) && alive.iter().any(|r| r.id == w) && !in_path {
            held = false;
            found.problems.push(format!(
                "conflict: agent {w} won `{}` but it is not in its path",
                t.name
            ));
        }
    }
    held
}

/// What [`completeness`] found.
struct Completeness {
    /// No task held by an absent agent, no task left over that could have
    /// been taken.
    complete: bool,
    /// Tasks nobody won, in scenario order.
    unassigned: Vec<String>,
}

/// No task is still won by an absent agent, and a task nobody won is a
/// failure only while some present agent had room for it.
fn completeness(
    scenario: &Scenario,
    alive: &[&AgentResult],
    absent: &BTreeSet<usize>,
    view: &[AgreedTask],
    found: &mut Findings,
) -> Completeness {
    let mut complete = true;
    let mut unassigned = Vec::new();
    for (t, w) in scenario.tasks.iter().zip(view) {
        match w.winner {
            Some(w) if absent.contains(&w) => {
                complete = false;
                found.problems.push(format!(
                    "incomplete: `{}` is still assigned to killed agent {w}",
                    t.name
                ));
            }
            Some(_) => {}
            None => unassigned.push(t.name.clone()),
        }
    }
    if !unassigned.is_empty() && !alive.is_empty() {
        complete &= leftovers(scenario, alive, &unassigned, found);
    }
    Completeness {
        complete,
        unassigned,
    }
}

/// Tasks nobody won: fine when every survivor's bundle is full (a note),
/// or when every survivor with room declined them; a failure otherwise.
fn leftovers(
    scenario: &Scenario,
    alive: &[&AgentResult],
    unassigned: &[String],
    found: &mut Findings,
) -> bool {
    let room = |r: &AgentResult| scenario.agents[r.id].capacity.saturating_sub(r.path.len());
    let spare: usize = alive.iter().map(|r| room(r)).sum();
    if spare == 0 {
        found.notes.push(format!(
            "capacity-limited: {} unassigned, every survivor's bundle is full",
            unassigned.join(", ")
        ));
        return true;
    }
    // A greedy auction fills bundles in bid order: a task left over is no
    // fault when every survivor with room has no feasible, or no
    // profitable, insertion for it (each says so in its result file).
    let roomy: Vec<&AgentResult> = (alive.iter().copied()).filter(|r| room(r) > 0).collect();
    let (declined, open): (Vec<String>, Vec<String>) = (unassigned.iter().cloned())
        .partition(|t| (roomy.iter()).all(|r| r.declined.iter().any(|d| d.task == *t)));
    if !declined.is_empty() {
        let ids: Vec<String> = roomy.iter().map(|r| r.id.to_string()).collect();
        found.notes.push(format!(
            "declined: {} unassigned; every survivor with room ({} {}) has no feasible or profitable insertion for it",
            declined.join(", "),
            if ids.len() == 1 { "agent" } else { "agents" },
            ids.join(", ")
        ));
    }
    if !open.is_empty() {
        found.problems.push(format!(
            "incomplete: {} unassigned while survivors had {spare} free bundle slots",
            open.join(", ")
        ));
    }
    open.is_empty()
}

/// What [`verification`] found.
struct Verified {
    /// All trajectories together.
    total: Verification,
    /// Each verified trajectory, by agent id.
    per_agent: BTreeMap<usize, AgentVerification>,
}

/// Every present agent's trajectory that has a leg or a task.
fn verification(scenario: &Scenario, alive: &[&AgentResult], found: &mut Findings) -> Verified {
    let mut total = Verification::none_yet();
    let mut per_agent = BTreeMap::new();
    for r in alive {
        if r.legs.is_empty() && r.path.is_empty() {
            continue;
        }
        let v = verify_agent(scenario, r);
        total.include(&v);
        if !v.ok {
            found.problems.push(format!(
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
    let gap = total.checks.max_bid_gap_s;
    if scenario.planner.bids == scenario::Bids::StraightLine && gap > 1e-6 {
        found.notes.push(format!(
            "straight-line bids: flown arrivals differ from the bids' by up to {gap:.2} s (bids = commits not required)"
        ));
    }
    Verified { total, per_agent }
}

/// What [`separation`] found.
struct Separated {
    /// The pair with the smallest clearance.
    closest: Option<Separation>,
    /// Every pair closer than required, worst first.
    violations: Vec<Separation>,
    /// No pair too close and nothing left unchecked.
    separated: bool,
}

/// Violating pairs named one problem each, the rest counted.
const MAX_PAIR_LINES: usize = 5;

/// Every pair of present agents at least r_i + r_j +
/// `planner.separation_margin` apart at every instant from 0 to the horizon
/// ([`check_separation`]). Present agents fly their committed trajectories
/// (one without a path hovers at its start all mission); agents not given
/// (killed, without a usable result, beyond a partition) are not in the
/// air. A problem with `planner.deconflict`, a note without.
fn separation(scenario: &Scenario, alive: &[&AgentResult], found: &mut Findings) -> Separated {
    let trajs: Vec<Trajectory> = (alive.iter())
        .map(|r| Trajectory::from_result(r, scenario.agents[r.id].start))
        .collect();
    let radii: Vec<f64> = alive.iter().map(|r| scenario.agents[r.id].radius).collect();
    let planner = &scenario.planner;
    let c = check_separation(
        &trajs,
        &radii,
        planner.separation_margin,
        scenario.mission.horizon,
    );
    let name = |id: usize| scenario.agents.get(id).map_or("?", |a| a.name.as_str());
    let line = |s: &Separation| {
        // Enough digits that a touch never reads "2.00 m apart, need 2.00 m".
        let digits = if -s.clearance_m < 0.01 { 6 } else { 2 };
        format!(
            "agents {} ({}) and {} ({}) {:.digits$} m apart at t = {:.2} s, need {:.digits$} m",
            s.agents[0],
            name(s.agents[0]),
            s.agents[1],
            name(s.agents[1]),
            s.min_distance_m,
            s.time_s,
            s.required_m
        )
    };
    if planner.deconflict {
        for v in c.violations.iter().take(MAX_PAIR_LINES) {
            found.problems.push(format!("separation: {}", line(v)));
        }
        if c.violations.len() > MAX_PAIR_LINES {
            found.problems.push(format!(
                "separation: {} more pairs closer than required (summary.json: separation)",
                c.violations.len() - MAX_PAIR_LINES
            ));
        }
        for u in &c.unchecked {
            (found.problems).push(format!("separation not checked exactly: {u}"));
        }
    } else if let Some(s) = &c.closest {
        found.notes.push(format!(
            "not deconflicted (planner.deconflict = false): closest pair {}{}",
            line(s),
            match c.violations.len() {
                0 => String::new(),
                n => format!("; {n} pairs closer than required"),
            }
        ));
        for u in &c.unchecked {
            (found.notes).push(format!("separation not checked exactly: {u}"));
        }
    }
    Separated {
        separated: c.separated(),
        closest: c.closest,
        violations: c.violations,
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
