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
