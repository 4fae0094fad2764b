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
    let obs = m.observer()?;
    let held = wait_first_bundle(&m, &obs, 3);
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
    let owners = paths(&m.scenario, &r);
    for t in &held {
        let owner = owners.get(t).copied();
        eprintln!("cfst: crash: agent 3 had bid on {t}, now held by agent {owner:?}");
        assert!(
            owner.is_some_and(|o| o < 3),
            "{t}, held by agent 3 before the kill, was not re-auctioned"
        );
    }
    Ok(())
}

/// As above, then agent 3 is restarted once a survivor noticed the death:
/// the newcomer joins, and all four converge on one assignment.
#[test]
fn sigkill_then_restart_rejoins() -> anyhow::Result<()> {
    let mut m = Mission::start("crash-restart", &fixture("crash-restart.toml"))?;
    m.spawn_all()?;
    let obs = m.observer()?;
    let held = wait_first_bundle(&m, &obs, 3);
    let held_ids: Vec<usize> = held
        .iter()
        .filter_map(|t| m.scenario.task_index(t))
        .collect();
    assert!(!held.is_empty(), "agent 3 bid on nothing");
    assert!(
        !m.out.join("agent-3.json").exists(),
        "agent 3 finished before the kill"
    );
    m.kill(3);
    // Noticed on the wire: a survivor no longer lists agent 3 as the winner
    // of what it held.
    let noticed = obs.wait_until(Duration::from_secs(5), |l| {
        (0..3).any(|i| {
            l[i].as_ref()
                .is_some_and(|msg| held_ids.iter().all(|&j| msg.cbba.z[j] != Some(3)))
        })
    });
    assert!(noticed, "no survivor released agent 3's tasks within 5 s");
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
        r[..3].iter().any(|a| a.restarted == vec![3]),
        "no survivor saw agent 3 restart: {:?}",
        r.iter().map(|a| &a.restarted).collect::<Vec<_>>()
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
