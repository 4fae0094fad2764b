//! Deconfliction with real processes (issue 27, docs/deconfliction.md):
//! agents that must cross the same street at the same time, and two tasks
//! closer together than two agents may come.

use super::common::*;
use agent::DeclineReason;

/// `config`'s text with `[planner] deconflict = false` (a copy next to the
/// test's output), so the same world flies without deconfliction.
fn undeconflicted(config: &std::path::Path, test: &str) -> anyhow::Result<std::path::PathBuf> {
    let text = std::fs::read_to_string(config)?;
    let text = if text.contains("[planner]\n") {
        text.replace("[planner]\n", "[planner]\ndeconflict = false\n")
    } else {
        format!("{text}\n[planner]\ndeconflict = false\n")
    };
    let path = temp_dir(test)?.join("undeconflicted.toml");
    std::fs::write(&path, text)?;
    Ok(path)
}

#[test]
fn two_agents_crossing_one_street_at_the_same_time_are_kept_apart() -> anyhow::Result<()> {
    let fixture = fixture("cross-street.toml");
    // Without deconfliction the world really flies them into each other:
    // otherwise the test below would prove nothing.
    let (m, r) = run(
        "cross-street-off",
        &undeconflicted(&fixture, "cross-street-off")?,
        &[],
    )?;
    describe(&m, &r);
    let inv = invariants(&m.scenario, &r);
    let closest = inv.separation.clone().expect("two agents");
    assert!(
        !closest.ok && !inv.separation_violations.is_empty(),
        "the crossing should be a conflict without deconfliction: {closest:?}"
    );
    assert!(
        inv.ok(),
        "without deconfliction separation is only noted: {:?}",
        inv.problems
    );
    let alone = r[1].arrivals.clone();

    let (m, r) = run("cross-street", &fixture, &[])?;
    describe(&m, &r);
    assert_team(&m.scenario, &r, true);
    let inv = invariants(&m.scenario, &r);
    let closest = inv.separation.clone().expect("two agents");
    assert!(closest.ok, "deconflicted, yet {closest:?}");
    assert!(inv.separation_violations.is_empty());
    // "south" gave way (it plans around "west"): it arrives later than alone.
    assert_eq!(r[1].path, vec!["north-end".to_string()]);
    assert!(
        r[1].arrivals[0] > alone[0] + 1e-3,
        "south did not give way: {:?} deconflicted, {alone:?} alone",
        r[1].arrivals
    );
    Ok(())
}

#[test]
fn of_two_tasks_closer_than_two_agents_one_is_declined_as_reserved() -> anyhow::Result<()> {
    let (m, r) = run("close-tasks", &fixture("close-tasks.toml"), &[])?;
    describe(&m, &r);
    assert_status(&r, agent::AgentStatus::Done);
    let inv = invariants(&m.scenario, &r);
    assert!(inv.ok(), "{:?}", inv.problems);
    assert_eq!(inv.completed, 1, "only one of the two can be served");
    assert_eq!(inv.unassigned.len(), 1);
    let declined: Vec<_> = r
        .iter()
        .flat_map(|a| a.declined.iter().map(move |d| (a.id, d)))
        .collect();
    assert!(
        declined
            .iter()
            .any(|(_, d)| d.task == inv.unassigned[0] && d.reason == DeclineReason::Reserved),
        "the unserved task is declined as reserved: {declined:?}"
    );
    assert!(inv.separation.is_some_and(|s| s.ok));
    Ok(())
}
