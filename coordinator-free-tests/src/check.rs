//! The invariants of DESIGN.md §9 as assertions over agent result files.
//! They panic with a message naming the agent and task (test helpers).

use agent::{AgentResult, AgentStatus};
use scenario::Scenario;
use std::collections::BTreeMap;

/// Task name → winner, as one agent sees it (the assignment z).
pub fn assignment(r: &AgentResult) -> BTreeMap<String, Option<usize>> {
    r.tasks.iter().map(|t| (t.task.clone(), t.winner)).collect()
}

/// Task name → the agent whose committed path holds it.
pub fn paths(results: &[AgentResult]) -> BTreeMap<String, usize> {
    let mut m = BTreeMap::new();
    for r in results {
        for t in &r.path {
            if let Some(prev) = m.insert(t.clone(), r.id) {
                panic!(
                    "conflict: task {t} is in the paths of agents {prev} and {}",
                    r.id
                );
            }
        }
    }
    m
}

/// Every result has `status`.
pub fn assert_status(results: &[AgentResult], status: AgentStatus) {
    for r in results {
        assert_eq!(
            r.status, status,
            "agent {} ended {:?}, expected {:?}",
            r.id, r.status, status
        );
    }
}

/// Equal digests and equal task views (winners, bids) across `results`.
pub fn assert_agreement(results: &[AgentResult]) {
    let Some(first) = results.first() else {
        return;
    };
    for r in &results[1..] {
        assert_eq!(
            assignment(r),
            assignment(first),
            "agents {} and {} disagree on z",
            first.id,
            r.id
        );
        for (a, b) in first.tasks.iter().zip(&r.tasks) {
            assert!(
                a.bid == b.bid || (a.bid - b.bid).abs() <= 1e-9 * a.bid.abs().max(1.0),
                "agents {} and {} disagree on the bid of {}: {} vs {}",
                first.id,
                r.id,
                a.task,
                a.bid,
                b.bid
            );
        }
        assert_eq!(
            r.digest, first.digest,
            "agents {} and {} have different digests",
            first.id, r.id
        );
    }
}

/// Each task in at most one path; every task an agent holds is won by it in
/// its own view, and every task it believes it won is in its path; no
/// bundle exceeds the agent's capacity.
pub fn assert_conflict_free(scenario: &Scenario, results: &[AgentResult]) {
    let held = paths(results);
    for r in results {
        let cap = scenario.agents[r.id].capacity;
        assert!(
            r.path.len() <= cap && r.bundle.len() <= cap,
            "agent {} holds {} tasks (bundle {}), capacity {cap}",
            r.id,
            r.path.len(),
            r.bundle.len()
        );
        let mut b = r.bundle.clone();
        let mut p = r.path.clone();
        b.sort();
        p.sort();
        assert_eq!(b, p, "agent {}: bundle and path hold different tasks", r.id);
        for t in &r.tasks {
            let mine = r.path.contains(&t.task);
            assert_eq!(
                t.winner == Some(r.id),
                mine,
                "agent {}: task {} winner {:?} in its view, in its path: {mine}",
                r.id,
                t.task,
                t.winner
            );
            if let Some(w) = t.winner {
                assert!(
                    w < scenario.agents.len(),
                    "agent {}: task {} won by unknown agent {w}",
                    r.id,
                    t.task
                );
            }
        }
    }
    // Across agents: a winner in someone's view that is also reported holds it.
    for r in results {
        for t in &r.tasks {
            if let (Some(w), Some(&h)) = (t.winner, held.get(&t.task)) {
                assert_eq!(
                    w, h,
                    "agent {} thinks {} is won by {w}, agent {h} holds it",
                    r.id, t.task
                );
            }
        }
    }
}

/// Every task of the scenario is in some path.
pub fn assert_all_assigned(scenario: &Scenario, results: &[AgentResult]) {
    let held = paths(results);
    for t in &scenario.tasks {
        assert!(
            held.contains_key(&t.name),
            "task {} is in no agent's path (assignment {:?})",
            t.name,
            held
        );
    }
}

/// The committed trajectory passes the verifier, and each leg's committed
/// arrival equals the arrival its winning bid was computed with.
pub fn assert_verified(scenario: &Scenario, results: &[AgentResult]) {
    for r in results {
        assert_eq!(r.legs.len(), r.path.len(), "agent {}: legs vs path", r.id);
        assert_eq!(r.arrivals.len(), r.path.len(), "agent {}: arrivals", r.id);
        let mut curves = Vec::new();
        let mut visits = Vec::new();
        for (k, leg) in r.legs.iter().enumerate() {
            assert_eq!(leg.task, r.path[k], "agent {}: leg order", r.id);
            assert!(
                (leg.arrival - leg.bid_arrival).abs() <= 1e-6,
                "agent {} task {}: committed arrival {} != bid arrival {}",
                r.id,
                leg.task,
                leg.arrival,
                leg.bid_arrival
            );
            assert!(
                (leg.arrival - r.arrivals[k]).abs() <= 1e-6,
                "agent {} task {}: leg arrival {} != reported arrival {}",
                r.id,
                leg.task,
                leg.arrival,
                r.arrivals[k]
            );
            curves.extend(leg.control_points.iter().cloned());
            let j = scenario
                .task_index(&leg.task)
                .unwrap_or_else(|| panic!("agent {}: unknown task {}", r.id, leg.task));
            visits.push((stgcs::Target::from_task(&scenario.tasks[j]), leg.arrival));
        }
        if curves.is_empty() {
            continue;
        }
        let rep = stgcs::verify::verify_trajectory(scenario, r.id, &curves, &visits);
        assert!(
            rep.ok(),
            "agent {}: verifier failed: {:?}",
            r.id,
            rep.violations
        );
    }
}

/// The full check of a team that finished together: status done, agreement,
/// conflict-free, every task assigned (if `all_tasks`), verifier.
pub fn assert_team(scenario: &Scenario, results: &[AgentResult], all_tasks: bool) {
    assert_status(results, AgentStatus::Done);
    assert_agreement(results);
    assert_conflict_free(scenario, results);
    if all_tasks {
        assert_all_assigned(scenario, results);
    }
    assert_verified(scenario, results);
}

/// Sum of one counter over the agents.
pub fn total(results: &[AgentResult], f: impl Fn(&agent::Counters) -> u64) -> u64 {
    results.iter().map(|r| f(&r.counters)).sum()
}
