//! Faults injected by the agents' netem layer: the team still converges,
//! agrees and stays conflict-free, and the counters show the faults.

use super::common::*;

fn faulty(name: &str, check: impl Fn(&agent::Counters) -> u64, what: &str) -> anyhow::Result<()> {
    let (m, r) = run(name, &fixture(&format!("{name}.toml")), &[])?;
    describe(&m, &r);
    assert_team(&m.scenario, &r, true);
    let n = total(&r, &check);
    eprintln!("cfst: {name}: {what} = {n}");
    assert!(n > 0, "{name}: no {what} counted: the fault did not happen");
    Ok(())
}

#[test]
fn loss_0_3() -> anyhow::Result<()> {
    faulty(
        "fault-loss-0.3",
        |c| c.netem_dropped_loss,
        "netem_dropped_loss",
    )
}

#[test]
fn loss_0_5() -> anyhow::Result<()> {
    faulty(
        "fault-loss-0.5",
        |c| c.netem_dropped_loss,
        "netem_dropped_loss",
    )
}

#[test]
fn delay_200ms_with_jitter() -> anyhow::Result<()> {
    faulty("fault-delay-jitter", |c| c.netem_delayed, "netem_delayed")
}

#[test]
fn duplication_0_2() -> anyhow::Result<()> {
    faulty(
        "fault-duplicate",
        |c| c.netem_duplicated,
        "netem_duplicated",
    )
}

#[test]
fn bursty_gilbert_elliott_loss() -> anyhow::Result<()> {
    faulty(
        "fault-gilbert-elliott",
        |c| c.netem_dropped_burst,
        "netem_dropped_burst",
    )
}

#[test]
fn small_stgcs_world_with_loss_and_delay() -> anyhow::Result<()> {
    let (m, r) = run("stgcs-small-lossy", &fixture("stgcs-small-lossy.toml"), &[])?;
    describe(&m, &r);
    assert_team(&m.scenario, &r, true);
    assert!(total(&r, |c| c.netem_dropped) > 0, "no loss happened");
    assert!(total(&r, |c| c.gcs_solves) > 0, "ST-GCS bids expected");
    Ok(())
}

/// The same lossless scenario twice: the same assignment, arrivals, digest.
#[test]
fn determinism_two_runs_same_assignment() -> anyhow::Result<()> {
    let (m1, r1) = run("determinism-a", &fixture("determinism.toml"), &[])?;
    let (_m2, r2) = run("determinism-b", &fixture("determinism.toml"), &[])?;
    describe(&m1, &r1);
    assert_team(&m1.scenario, &r1, true);
    assert_team(&m1.scenario, &r2, true);
    assert_eq!(
        assignment(&r1[0]),
        assignment(&r2[0]),
        "assignment differs between runs"
    );
    assert_eq!(r1[0].digest, r2[0].digest);
    for (a, b) in r1.iter().zip(&r2) {
        assert_eq!(a.path, b.path, "agent {}: path differs between runs", a.id);
        assert_eq!(a.arrivals, b.arrivals, "agent {}: arrivals differ", a.id);
    }
    Ok(())
}
