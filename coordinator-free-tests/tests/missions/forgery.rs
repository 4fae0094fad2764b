//! Issue 13's attack over plain TCP (`--insecure`, explicitly: over mTLS
//! the forger could not connect, see tls.rs): an independent zenoh
//! session captures agent 0's real state and republishes forged copies on
//! agent 0's key while the team auctions: a counter pinned near 2^64, a
//! counter just beyond the receivers' clock slack, and every task claimed
//! for agent 0 with a bid far above the scenario's largest. Every forgery
//! is rejected and counted; the outcome and the agreement time are the
//! undisturbed run's.

use super::common::*;
use agent::{InputLimits, Keys, StateMessage, DEFAULT_CLOCK_SLACK_MS};
use std::time::{Duration, Instant};

/// The three forgeries of an agent's real message `real` (also used over
/// mTLS by tls.rs).
pub fn forgeries(real: &StateMessage, max_bid: f64) -> Vec<StateMessage> {
    let claim_all = |mut m: StateMessage| {
        m.cbba.y = vec![max_bid * 1e6; m.cbba.y.len()];
        m.cbba.z = vec![Some(m.cbba.sender); m.cbba.z.len()];
        m
    };
    let mut pinned = claim_all(real.clone());
    pinned.cbba.counter = u64::MAX - 1;
    let mut ahead = real.clone();
    ahead.cbba.counter = unix_ms() + 10 * DEFAULT_CLOCK_SLACK_MS;
    let mut bids = claim_all(real.clone());
    bids.cbba.counter = real.cbba.counter + 1;
    [pinned, ahead, bids]
        .into_iter()
        .map(StateMessage::sealed)
        .collect()
}

#[test]
fn forged_counters_and_bids_on_an_agents_key_are_rejected_and_change_nothing() -> anyhow::Result<()>
{
    let (b, base) = run("forgery-baseline", &fixture("rogue.toml"), &["--insecure"])?;
    assert_team(&b.scenario, &base, true);
    drop(b);

    let mut m = Mission::start("forgery", &fixture("rogue.toml"))?;
    m.insecure = true;
    let max_bid = InputLimits::from_scenario(&m.scenario).max_bid;
    let obs = spawn_all_heard(&mut m)?;
    let real = obs.latest(0).expect("agent 0 heard");
    drop(obs);
    let rogue = RoguePublisher::connect(&m.endpoints())?;
    let key = Keys::new(&m.scenario.mission.name).state(0);
    let mut sent = 0u64;
    let t0 = Instant::now();
    // Inside the auction (quiet_ms is 2.5 s), re-forged from the clock each round.
    while t0.elapsed() < Duration::from_secs(2) {
        for f in forgeries(&real, max_bid) {
            rogue.put(&key, f.encode())?;
            sent += 1;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let exits = m.wait_all(LIMIT)?;
    drop(rogue);
    for e in &exits {
        assert_eq!(e.code, Some(0), "agent {}: {}", e.id, e.stderr);
    }
    let r = m.results(&(0..m.n()).collect::<Vec<_>>())?;
    describe(&m, &r);
    eprintln!("cfst: forger sent {sent} messages on agent 0's key");
    assert_team(&m.scenario, &r, true);
    for a in &r {
        assert_eq!(a.transport, Some(agent::TransportKind::TcpInsecure));
    }
    for a in r.iter().filter(|a| a.id != 0) {
        assert!(
            a.counters.messages_rejected > 0,
            "agent {} rejected nothing",
            a.id
        );
    }
    assert_eq!(
        assignment(&r[0]),
        assignment(&base[0]),
        "assignment changed"
    );
    assert_eq!(r[0].digest, base[0].digest, "outcome changed");
    let agreed = |rs: &[agent::AgentResult]| {
        rs.iter()
            .map(|a| a.agreed_after_s.unwrap_or(f64::INFINITY))
            .fold(0.0, f64::max)
    };
    let (t_base, t_attack) = (agreed(&base), agreed(&r));
    eprintln!("cfst: agreement {t_base:.2} s undisturbed, {t_attack:.2} s under forgery");
    assert!(
        (t_attack - t_base).abs() <= 2.0,
        "agreement {t_attack:.2} s under forgery against {t_base:.2} s undisturbed (must be within 2 s)"
    );
    Ok(())
}
