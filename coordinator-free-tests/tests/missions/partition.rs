//! Partitions from the scenario's `[[netem.partitions]]`.

use super::common::*;
use agent::AgentStatus;

#[test]
fn partition_that_heals_reunites_the_team() -> anyhow::Result<()> {
    let (m, r) = run("partition-heals", &fixture("partition-heals.toml"), &[])?;
    describe(&m, &r);
    assert_team(&m.scenario, &r, true);
    assert!(
        total(&r, |c| c.netem_dropped_partition) > 0,
        "the partition dropped nothing"
    );
    for a in &r {
        assert!(
            a.unreachable.is_empty(),
            "agent {} still reports {:?} unreachable",
            a.id,
            a.unreachable
        );
        // It cannot have finished inside the partition (3 s).
        assert!(
            a.wall_time_s > 3.0,
            "agent {} finished at {:.2} s, inside the partition",
            a.id,
            a.wall_time_s
        );
    }
    Ok(())
}

/// Each side ends with its own agreed, conflict-free assignment of every
/// task, reports the other side unreachable (status split), and exits 0.
#[test]
fn partition_that_never_heals_each_side_plans_alone() -> anyhow::Result<()> {
    let (m, r) = run(
        "partition-never-heals",
        &fixture("partition-never-heals.toml"),
        &["--split-after", "3"],
    )?;
    describe(&m, &r);
    for side in [[0usize, 1], [2, 3]] {
        let other: Vec<usize> = (0..4).filter(|k| !side.contains(k)).collect();
        let rs: Vec<_> = r.iter().filter(|a| side.contains(&a.id)).cloned().collect();
        assert_status(&rs, AgentStatus::Split);
        for a in &rs {
            assert_eq!(a.unreachable, other, "agent {}: unreachable", a.id);
        }
        assert_agreement(&m.scenario, &rs);
        assert_conflict_free(&m.scenario, &rs);
        assert_all_assigned(&m.scenario, &rs);
        assert_verified(&m.scenario, &rs);
    }
    assert_ne!(
        r[0].digest, r[2].digest,
        "the sides cannot have agreed across the partition"
    );
    Ok(())
}
