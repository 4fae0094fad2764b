//! A slow planner stays heard: a generated city (`fixtures/city-slow-first-bids.toml`,
//! made by `cbba-scenario gen`, see its header) whose first bundles take
//! seconds on this machine. Silence, not slowness, makes a peer
//! unreachable; shutdown and `--timeout` are honoured mid-solve.

use super::common::*;
use agent::AgentStatus;
use std::time::{Duration, Instant};

const CITY: &str = "city-slow-first-bids.toml";
/// Below the slowest first bundle (docs/benchmarks.md, first bids): an
/// agent deaf while it plans would be declared unreachable by the others.
/// Still 10 heartbeats (100 ms).
const SPLIT_AFTER: f64 = 1.0;

#[test]
fn slow_first_bids_nobody_unreachable_all_done() -> anyhow::Result<()> {
    let split = SPLIT_AFTER.to_string();
    let (m, r) = run_within(
        "city-slow-first-bids",
        &fixture(CITY),
        &["--split-after", &split],
        PAPER_LIMIT,
    )?;
    describe(&m, &r);
    assert_team(&m.scenario, &r, true);
    for a in &r {
        assert!(
            a.unreachable.is_empty() && a.dead.is_empty(),
            "agent {}: unreachable {:?}, dead {:?}",
            a.id,
            a.unreachable,
            a.dead
        );
    }
    let slowest = r
        .iter()
        .filter_map(|a| a.first_bundle_s)
        .fold(0.0, f64::max);
    eprintln!("cfst: city: slowest first bids {slowest:.2} s, split_after {SPLIT_AFTER} s");
    assert!(
        slowest > SPLIT_AFTER,
        "first bids by {slowest:.2} s: not slower than --split-after {SPLIT_AFTER} s, so this tests nothing (make the city bigger)"
    );
    Ok(())
}

/// `--timeout` lands while the slowest agent is still in its first build:
/// every agent stops within 100 ms of it, writes its result and exits 3.
#[test]
fn timeout_is_honoured_mid_solve() -> anyhow::Result<()> {
    let mut m = Mission::start("city-timeout", &fixture(CITY))?;
    // Before the slowest first bundle (see SPLIT_AFTER).
    let timeout = 1.0;
    m.agent_timeout = timeout;
    m.spawn_all()?;
    let exits = m.wait_all(LIMIT)?;
    for e in &exits {
        assert_eq!(e.code, Some(3), "agent {}: {}", e.id, e.stderr);
    }
    let r = m.results(&(0..m.n()).collect::<Vec<_>>())?;
    describe(&m, &r);
    assert_status(&r, AgentStatus::Timeout);
    assert!(
        r.iter().any(|a| a.first_bundle_s.is_none()),
        "every agent had bid by {timeout} s: no solve was running at the timeout"
    );
    for a in &r {
        let late = a.wall_time_s - timeout;
        eprintln!(
            "cfst: city-timeout: agent {} stopped {:.0} ms after --timeout",
            a.id,
            late * 1e3
        );
        assert!(
            (0.0..=0.1).contains(&late),
            "agent {}: stopped {late:.3} s after --timeout",
            a.id
        );
    }
    Ok(())
}

/// SIGTERM to an agent in the middle of its first build: it exits 130
/// with its result written within 100 ms.
#[test]
fn sigterm_is_honoured_mid_solve() -> anyhow::Result<()> {
    let mut m = Mission::start("city-sigterm", &fixture(CITY))?;
    m.spawn_all()?;
    let obs = m.observer()?;
    // Someone has bid while someone else is still in its first build.
    let mut victim = None;
    let seen = obs.wait_until(Duration::from_secs(30), |l| {
        let bid = l.iter().flatten().any(|x| !x.bidding);
        bid && l.iter().flatten().any(|x| x.bidding)
    });
    assert!(seen, "never saw one agent bid while another planned");
    for i in 0..m.n() {
        if obs.latest(i).is_some_and(|x| x.bidding) {
            victim = Some(i);
        }
    }
    let v = victim.expect("a planning agent");
    let t = Instant::now();
    m.terminate(v)?;
    let exits = m.wait(&[v], Duration::from_secs(10))?;
    let latency = t.elapsed();
    eprintln!(
        "cfst: city-sigterm: agent {v} exited {:.0} ms after SIGTERM",
        latency.as_secs_f64() * 1e3
    );
    assert_eq!(exits[0].code, Some(130), "{}", exits[0].stderr);
    let r = m.result(v)?;
    assert_eq!(r.status, AgentStatus::Interrupted);
    assert!(
        latency <= Duration::from_millis(100),
        "agent {v} took {latency:?} to stop after SIGTERM"
    );
    for i in (0..m.n()).filter(|&i| i != v) {
        m.kill(i);
    }
    Ok(())
}
