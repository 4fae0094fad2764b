//! Shared by the mission tests.

use agent::AgentResult;
pub use coordinator_free_tests::*;
use std::path::Path;
use std::time::Duration;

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
    m.extra_args = extra.iter().map(|s| s.to_string()).collect();
    m.agent_timeout = (limit.as_secs_f64() - 10.0).max(5.0);
    let r = m.run_to_end(limit)?;
    Ok((m, r))
}

/// One line per agent for the test log.
pub fn describe(m: &Mission, results: &[AgentResult]) {
    for r in results {
        eprintln!(
            "cfst: {} agent {} {:?} path {:?} arrivals {:?} converged {:.2}s wall {:.2}s {:?}",
            m.name,
            r.id,
            r.status,
            r.path,
            r.arrivals,
            r.converged_after_s,
            r.wall_time_s,
            r.counters
        );
    }
}

/// The task names of agent `id`'s first bundle, from its log line
/// `first bundle ... bundle=[3, 4, 5]` (None until it is written).
pub fn first_bundle(m: &Mission, id: usize) -> Option<Vec<String>> {
    let log = std::fs::read_to_string(m.out.join(format!("agent-{id}.log"))).ok()?;
    let line = log.lines().rev().find(|l| l.contains("first bundle"))?;
    let list = line.split("bundle=[").nth(1)?.split(']').next()?;
    list.split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| {
            s.parse::<usize>()
                .ok()
                .and_then(|j| m.scenario.tasks.get(j))
                .map(|t| t.name.clone())
        })
        .collect()
}

/// Waits until agent `id` has bid (its first bundle is logged and, 300 ms
/// later, published a few heartbeats), then returns that bundle.
pub fn wait_first_bundle(m: &Mission, id: usize) -> Vec<String> {
    assert!(
        m.wait_for_log(id, "first bundle", Duration::from_secs(20)),
        "agent {id} never bid"
    );
    std::thread::sleep(Duration::from_millis(300));
    first_bundle(m, id).unwrap_or_else(|| panic!("agent {id}: unreadable first-bundle log line"))
}
