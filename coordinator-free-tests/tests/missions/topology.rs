//! Sparse topologies: bids must travel over several hops (agents ignore
//! messages from non-neighbours), and still everyone agrees.

use super::common::*;

fn sparse(name: &str) -> anyhow::Result<()> {
    let (m, r) = run(name, &fixture(&format!("{name}.toml")), &[])?;
    describe(&m, &r);
    assert_team(&m.scenario, &r, true);
    // The topology was enforced: non-neighbours' messages arrived and were ignored.
    for a in &r {
        let expected_ignore = m.scenario.neighbours(a.id).len() + 1 < m.n();
        if expected_ignore {
            assert!(
                a.counters.messages_ignored > 0,
                "agent {} has non-neighbours but ignored nothing",
                a.id
            );
        }
    }
    // Bids crossed more than one hop: some agent knows (and agrees on) a
    // task won by an agent it never hears directly.
    let relayed: Vec<(usize, String, usize)> = r
        .iter()
        .flat_map(|a| {
            let near = m.scenario.neighbours(a.id);
            a.tasks
                .iter()
                .filter_map(|t| t.winner.map(|w| (t.task.clone(), w)))
                .filter(move |(_, w)| *w != a.id && !near.contains(w))
                .map(move |(t, w)| (a.id, t, w))
        })
        .collect();
    eprintln!(
        "cfst: {name}: {} (agent, task, far winner) relays, e.g. {:?}",
        relayed.len(),
        relayed.first()
    );
    assert!(
        !relayed.is_empty(),
        "{name}: no bid needed a relay: the topology is not under test"
    );
    Ok(())
}

#[test]
fn ring_of_five_agrees() -> anyhow::Result<()> {
    sparse("topology-ring")
}

#[test]
fn line_of_five_relays_end_to_end() -> anyhow::Result<()> {
    sparse("topology-line")
}

#[test]
fn star_of_five_agrees() -> anyhow::Result<()> {
    sparse("topology-star")
}

#[test]
fn range_limited_agrees() -> anyhow::Result<()> {
    sparse("topology-range")
}
