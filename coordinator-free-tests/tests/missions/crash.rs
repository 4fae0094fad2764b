//! Crash (SIGKILL) mid-auction, restart, late join.

use super::common::*;
use std::time::Duration;

/// Agent 3 is killed 0.3 s after it published its first bids (quiet 3 s:
/// nobody can be done yet); the survivors see its liveliness token vanish,
/// re-auction its tasks and finish with every task among themselves.
#[test]
fn sigkill_mid_auction_survivors_reauction() -> anyhow::Result<()> {
    let mut m = Mission::start("crash", &fixture("crash.toml"))?;
    m.spawn_all()?;
    let held = wait_first_bundle(&m, 3);
    assert!(
        !held.is_empty(),
        "agent 3 bid on nothing: nothing to re-auction"
    );
    assert!(m.running(3), "agent 3 ended before the kill");
    assert!(
        !m.out.join("agent-3.json").exists(),
        "agent 3 finished before the kill: not mid-auction"
    );
    m.kill(3);
    let exits = m.wait(&[0, 1, 2], LIMIT)?;
    for e in &exits {
        assert_eq!(e.code, Some(0), "agent {}: {}", e.id, e.stderr);
    }
    let r = m.results(&[0, 1, 2])?;
    describe(&m, &r);
    assert_team(&m.scenario, &r, true);
    for a in &r {
        assert_eq!(a.dead, vec![3], "agent {}: dead", a.id);
    }
    let owners = paths(&r);
    for t in &held {
        eprintln!(
            "cfst: crash: agent 3 had bid on {t}, now held by agent {}",
            owners[t]
        );
    }
    assert!(
        (0..3).any(|i| m.wait_for_log(i, "re-auctioning", Duration::from_millis(1))),
        "no survivor logged the re-auction"
    );
    Ok(())
}

/// As above, then agent 3 is restarted once a survivor noticed the death:
/// the newcomer joins, and all four converge on one assignment.
#[test]
fn sigkill_then_restart_rejoins() -> anyhow::Result<()> {
    let mut m = Mission::start("crash-restart", &fixture("crash-restart.toml"))?;
    m.spawn_all()?;
    let held = wait_first_bundle(&m, 3);
    assert!(!held.is_empty(), "agent 3 bid on nothing");
    assert!(
        !m.out.join("agent-3.json").exists(),
        "agent 3 finished before the kill"
    );
    m.kill(3);
    let noticed = (0..3).any(|i| m.wait_for_log(i, "re-auctioning", Duration::from_secs(5)));
    assert!(noticed, "no survivor noticed the death within 5 s");
    m.spawn(3)?;
    let exits = m.wait_all(LIMIT)?;
    for e in &exits {
        assert_eq!(e.code, Some(0), "agent {}: {}", e.id, e.stderr);
    }
    let r = m.results(&[0, 1, 2, 3])?;
    describe(&m, &r);
    assert_team(&m.scenario, &r, true);
    for a in &r {
        assert!(
            a.dead.is_empty(),
            "agent {} still lists {:?} dead",
            a.id,
            a.dead
        );
    }
    assert!(
        (0..3).any(|i| m.wait_for_log(i, "rejoins", Duration::from_millis(1))),
        "no survivor logged the rejoin"
    );
    Ok(())
}

/// Agent 3 starts 2 s after the others; nobody finishes without it.
#[test]
fn late_joiner_two_seconds() -> anyhow::Result<()> {
    let mut m = Mission::start("late-joiner", &fixture("late-joiner.toml"))?;
    for i in 0..3 {
        m.spawn(i)?;
    }
    std::thread::sleep(Duration::from_secs(2));
    for i in 0..3 {
        assert!(m.running(i), "agent {i} finished without the late joiner");
    }
    m.spawn(3)?;
    let exits = m.wait_all(LIMIT)?;
    for e in &exits {
        assert_eq!(e.code, Some(0), "agent {}: {}", e.id, e.stderr);
    }
    let r = m.results(&[0, 1, 2, 3])?;
    describe(&m, &r);
    assert_team(&m.scenario, &r, true);
    assert!(
        r[3].counters.messages_received > 0,
        "the late joiner heard nobody"
    );
    Ok(())
}
