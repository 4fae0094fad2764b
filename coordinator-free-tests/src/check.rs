//! Assertions over agent result files. The invariants themselves
//! (docs/DESIGN.md §9: agreement, conflict-free, complete, verified,
//! separation) are the mission report's checker, [`report::check`]: one
//! implementation judges both `cbba-report` runs and these tests. The
//! helpers here panic with that checker's problems (test helpers).

use agent::{AgentResult, AgentStatus};
use report::Invariants;
use scenario::Scenario;
use std::collections::{BTreeMap, BTreeSet};

/// Task name → winner, as one agent sees it (the assignment z).
pub fn assignment(r: &AgentResult) -> BTreeMap<String, Option<usize>> {
    r.tasks.iter().map(|t| (t.task.clone(), t.winner)).collect()
}

/// The checker's verdict on `results`, the agents that should agree; every
/// agent of the scenario not among them should hold nothing (killed, or
/// beyond a partition).
pub fn invariants(scenario: &Scenario, results: &[AgentResult]) -> Invariants {
    let present: BTreeSet<usize> = results.iter().map(|r| r.id).collect();
    let absent: BTreeSet<usize> = (0..scenario.agents.len())
        .filter(|k| !present.contains(k))
        .collect();
    let refs: Vec<&AgentResult> = results.iter().collect();
    report::check(scenario, &refs, &absent)
}

fn fail(what: &str, inv: &Invariants) -> ! {
    panic!("{what}:\n  {}", inv.problems.join("\n  "))
}

/// Task name → the agent whose committed path holds it (conflict-free).
pub fn paths(scenario: &Scenario, results: &[AgentResult]) -> BTreeMap<String, usize> {
    let inv = invariants(scenario, results);
    if !inv.conflict_free {
        fail("conflict", &inv);
    }
    inv.holder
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
pub fn assert_agreement(scenario: &Scenario, results: &[AgentResult]) {
    let inv = invariants(scenario, results);
    if !inv.agreed {
        fail("no agreement", &inv);
    }
}

/// Each task in at most one path; every task an agent holds is won by it,
/// every task won by one of `results` is in its path; capacities hold.
pub fn assert_conflict_free(scenario: &Scenario, results: &[AgentResult]) {
    let inv = invariants(scenario, results);
    if !inv.conflict_free {
        fail("conflict", &inv);
    }
}

/// Every task of the scenario is in some path (stricter than the
/// checker's completeness, which forgives tasks left when all are full).
pub fn assert_all_assigned(scenario: &Scenario, results: &[AgentResult]) {
    let inv = invariants(scenario, results);
    if !inv.complete {
        fail("incomplete", &inv);
    }
    assert!(
        inv.unassigned.is_empty() && inv.completed == scenario.tasks.len(),
        "tasks in no agent's path: {:?} (held: {:?})",
        inv.unassigned,
        inv.holder
    );
}

/// Every committed trajectory passes the verifier, and each leg's committed
/// arrival equals the arrival its winning bid was computed with.
pub fn assert_verified(scenario: &Scenario, results: &[AgentResult]) {
    let inv = invariants(scenario, results);
    if !inv.verification.ok {
        fail("verification", &inv);
    }
}

/// The loop stayed live: the largest gap between two of an agent's own
/// publications is at most twice `comms.heartbeat_ms`.
pub fn assert_heartbeats(scenario: &Scenario, results: &[AgentResult]) {
    let limit = 2.0 * scenario.comms.heartbeat_ms as f64;
    for r in results {
        assert!(
            r.counters.messages_sent > 1 && r.max_publish_gap_ms > 0.0,
            "agent {}: no publication gap measured ({} sent)",
            r.id,
            r.counters.messages_sent
        );
        assert!(
            r.max_publish_gap_ms <= limit,
            "agent {}: {:.1} ms between two of its publications (heartbeat {} ms, limit {limit} ms)",
            r.id,
            r.max_publish_gap_ms,
            scenario.comms.heartbeat_ms
        );
    }
}

/// The full check of a team that finished together: status done, the
/// checker's verdict ok (agreed, conflict-free, complete, verified), every
/// task assigned (if `all_tasks`), heartbeats kept.
pub fn assert_team(scenario: &Scenario, results: &[AgentResult], all_tasks: bool) {
    assert_status(results, AgentStatus::Done);
    let inv = invariants(scenario, results);
    if !inv.ok() {
        fail("the team's outcome fails the checker", &inv);
    }
    if all_tasks {
        assert_all_assigned(scenario, results);
    }
    assert_heartbeats(scenario, results);
    for r in results {
        assert!(
            r.first_bundle_s.is_some() && r.agreed_after_s.is_some(),
            "agent {}: first bundle {:?}, agreement {:?}",
            r.id,
            r.first_bundle_s,
            r.agreed_after_s
        );
    }
}

/// Sum of one counter over the agents.
pub fn total(results: &[AgentResult], f: impl Fn(&agent::Counters) -> u64) -> u64 {
    results.iter().map(|r| f(&r.counters)).sum()
}
