//! The harness's own promises: a hanging agent is killed at the limit, and
//! dropping a mission (a failed test) leaves no process behind.

use super::common::*;
use std::time::{Duration, Instant};

#[test]
fn hard_limit_kills_a_hanging_agent() -> anyhow::Result<()> {
    // Alone, agent 0 waits for peers that never come (split after 8 s).
    let mut m = Mission::start("harness-limit", &fixture("late-joiner.toml"))?;
    m.spawn(0)?;
    let t = Instant::now();
    let e = m
        .wait(&[0], Duration::from_secs(1))
        .expect_err("agent 0 cannot finish alone within 1 s");
    assert!(matches!(e, HarnessError::Hang { id: 0, .. }), "{e}");
    assert!(
        t.elapsed() < Duration::from_secs(3),
        "the limit was not kept"
    );
    assert!(!m.running(0), "still running after the limit");
    Ok(())
}

#[test]
fn dropping_a_mission_leaves_no_process() -> anyhow::Result<()> {
    let mut m = Mission::start("harness-drop", &fixture("late-joiner.toml"))?;
    m.spawn(0)?;
    m.spawn(1)?;
    let pids: Vec<u32> = [0, 1].iter().filter_map(|&i| m.pid(i)).collect();
    assert_eq!(pids.len(), 2);
    for p in &pids {
        assert!(std::path::Path::new(&format!("/proc/{p}")).exists());
    }
    drop(m);
    for p in &pids {
        assert!(
            !std::path::Path::new(&format!("/proc/{p}")).exists(),
            "agent process {p} outlived its mission"
        );
    }
    Ok(())
}
