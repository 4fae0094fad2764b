//! Shared by the mission tests.

use agent::AgentResult;
pub use coordinator_free_tests::*;
use std::path::Path;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

/// Hard limit for one mission's processes (they also get `--timeout`).
pub const LIMIT: Duration = Duration::from_secs(90);

/// Runs a whole mission from `config` (every agent at once) and returns it
/// with the results; any agent exiting non-zero fails the test.
pub fn run(
    name: &str,
    config: &Path,
    extra: &[&str],
) -> anyhow::Result<(Mission, Vec<AgentResult>)> {
    run_within(name, config, extra, LIMIT)
}

/// Hard limit for the paper experiments (ST-GCS bids in the real worlds).
pub const PAPER_LIMIT: Duration = Duration::from_secs(180);

/// [`run`] with another hard limit (agents get `--timeout` just below it).
pub fn run_within(
    name: &str,
    config: &Path,
    extra: &[&str],
    limit: Duration,
) -> anyhow::Result<(Mission, Vec<AgentResult>)> {
    let mut m = Mission::start(name, config)?;
    // `--insecure` is the mission's (endpoints and observer follow it).
    m.insecure = extra.contains(&"--insecure");
    m.extra_args = extra
        .iter()
        .filter(|s| **s != "--insecure")
        .map(|s| s.to_string())
        .collect();
    m.agent_timeout = (limit.as_secs_f64() - 10.0).max(5.0);
    let r = m.run_to_end(limit)?;
    Ok((m, r))
}

/// One line per agent for the test log.
pub fn describe(m: &Mission, results: &[AgentResult]) {
    for r in results {
        eprintln!(
            "cfst: {} agent {} {:?} path {:?} arrivals {:?} first bids {:?}s converged {:.2}s agreed {:?}s wall {:.2}s max publish gap {:.0} ms {:?}",
            m.name,
            r.id,
            r.status,
            r.path,
            r.arrivals,
            r.first_bundle_s,
            r.converged_after_s,
            r.agreed_after_s,
            r.wall_time_s,
            r.max_publish_gap_ms,
            r.counters
        );
    }
}

/// Waits until agent `id` has published bids of its own (seen on the
/// wire by `obs`) and then 300 ms more (a few heartbeats, so peers have
/// them too); returns the names of the tasks it held.
pub fn wait_first_bundle(m: &Mission, obs: &Observer, id: usize) -> Vec<String> {
    let held = obs
        .wait_for_bids(id, Duration::from_secs(20))
        .unwrap_or_else(|| panic!("agent {id} never published bids"));
    std::thread::sleep(Duration::from_millis(300));
    held.iter()
        .map(|&j| m.scenario.tasks[j].name.clone())
        .collect()
}

/// Spawns every agent and waits (10 s at most) until each was heard on
/// the wire; returns the observer that heard them.
pub fn spawn_all_heard(m: &mut Mission) -> anyhow::Result<Observer> {
    m.spawn_all()?;
    let obs = m.observer()?;
    assert!(
        obs.wait_until(Duration::from_secs(10), |l| l.iter().all(Option::is_some)),
        "not every agent was heard on the wire within 10 s"
    );
    Ok(obs)
}

/// The unix clock (ms), as agents count.
pub fn unix_ms() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_millis() as u64)
}
