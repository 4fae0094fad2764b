//! Issue 13, "no hidden split brain": a second process started with a
//! running agent's id, and an agent started with another mission's
//! config. Both are found at run time and stop with exit code 2 and one
//! clear message; the team they disturbed still ends done and consistent.

use super::common::*;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Starts the rogue.toml team (over mTLS unless `insecure`) and waits
/// until every agent is on the wire.
fn team(name: &str, insecure: bool) -> anyhow::Result<Mission> {
    let mut m = Mission::start(name, &fixture("rogue.toml"))?;
    m.insecure = insecure;
    drop(spawn_all_heard(&mut m)?);
    Ok(m)
}

/// Waits for the team, asserts exit 0 and done, returns the results.
fn team_ends_done(m: &mut Mission) -> anyhow::Result<Vec<agent::AgentResult>> {
    let exits = m.wait_all(LIMIT)?;
    for e in &exits {
        assert_eq!(e.code, Some(0), "agent {}: {}", e.id, e.stderr);
    }
    let r = m.results(&(0..m.n()).collect::<Vec<_>>())?;
    describe(m, &r);
    assert_team(&m.scenario, &r, true);
    Ok(r)
}

/// `rogue.toml` with `edit` applied, written to `dir/name`.
fn edited_config(dir: &Path, name: &str, edit: impl Fn(String) -> String) -> PathBuf {
    let text = std::fs::read_to_string(fixture("rogue.toml")).expect("fixture");
    let edited = edit(text.clone());
    assert_ne!(edited, text, "the edit changed nothing");
    let path = dir.join(name);
    std::fs::write(&path, edited).expect("write config");
    path
}

/// Runs an agent 1 with `config`, writing to `out`, beside `m`'s team;
/// asserts it exits 2 within 20 s with one line on stderr, and returns it.
fn extra_agent_exits_2(
    m: &Mission,
    config: &Path,
    out: &Path,
    what: &str,
) -> anyhow::Result<String> {
    let t = Instant::now();
    let mut p = m.spawn_extra(config, 1, out)?;
    let status = p.wait_until(Instant::now() + Duration::from_secs(20))?;
    let err = p.stderr();
    eprintln!(
        "cfst: {what}: the extra agent 1 exited {:?} after {:.2} s: {}",
        status.code(),
        t.elapsed().as_secs_f64(),
        err.trim()
    );
    assert_eq!(status.code(), Some(2), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
    Ok(err)
}

#[test]
fn a_second_process_with_a_running_agents_id_yields_with_exit_2() -> anyhow::Result<()> {
    // Over mTLS: the second process holds agent 1's own key, so access
    // control lets it in; the payload's incarnation gives it away.
    let mut m = team("duplicate-id", false)?;
    // Same config, same id, same output folder.
    let out = m.out.clone();
    let err = extra_agent_exits_2(&m, &m.config, &out, "duplicate-id")?;
    assert!(
        err.contains("another process runs as agent 1") && err.contains("yielded"),
        "{err}"
    );
    // Its record is beside, not over, the original's file.
    let dup_files: Vec<PathBuf> = std::fs::read_dir(&out)?
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with("agent-1.duplicate-"))
        })
        .collect();
    assert_eq!(dup_files.len(), 1, "{dup_files:?}");
    let d = read_result(&dup_files[0])?;
    assert_eq!(d.status, agent::AgentStatus::DuplicateId);
    assert!(d.path.is_empty(), "the yielding process claims no plan");

    let r = team_ends_done(&mut m)?;
    assert_ne!(r[1].incarnation, d.incarnation);
    // The younger may yield before any of its messages got through (its
    // links come up after the older's heartbeat reached it): what the
    // others saw of it is reported, not required.
    let dropped = total(&r, |c| c.rejected_duplicate + c.rejected_own_key);
    eprintln!(
        "cfst: duplicate-id: messages of the second process dropped by the team: {dropped}; agent 1 recorded {:?}",
        r[1].duplicate_id
    );
    if let Some(kept) = &r[1].duplicate_id {
        assert!(kept.contains("started later"), "agent 1: {kept}");
    }
    // The report flags it from the file the younger left.
    let sum = report::summarize_dir(&m.scenario, &m.out, &report::RunInfo::default())?;
    assert!(!sum.ok && sum.double_assigned.is_empty());
    assert!(
        sum.problems
            .iter()
            .any(|p| p.contains("agent 1 (a1): a second process with its id ran and yielded")),
        "{:?}",
        sum.problems
    );
    Ok(())
}

/// Runs an agent with `config` (another mission's or scenario's) next to
/// the team; asserts exit 2 with the message, and the team still done.
fn wrong_config(
    name: &str,
    insecure: bool,
    edit: impl Fn(String) -> String,
    expect: &[&str],
) -> anyhow::Result<()> {
    let mut m = team(name, insecure)?;
    let config = edited_config(&m.out, "other.toml", edit);
    let out = m.out.join("other");
    let err = extra_agent_exits_2(&m, &config, &out, name)?;
    for e in expect {
        assert!(err.contains(e), "`{e}` not in: {err}");
    }
    assert!(err.contains(&config.display().to_string()), "{err}");
    let r = read_result(&out.join("agent-1.json"))?;
    assert_eq!(r.status, agent::AgentStatus::WrongMission);
    assert!(r.path.is_empty());
    team_ends_done(&mut m)?;
    Ok(())
}

#[test]
fn an_agent_with_another_missions_config_exits_2_naming_both() -> anyhow::Result<()> {
    // Over plain TCP the run-time check finds it (over mTLS the mission's
    // keys do not fit the other config: the next test).
    wrong_config(
        "wrong-mission",
        true,
        |t| t.replace("name = \"cfst-rogue\"", "name = \"cfst-other\""),
        &[
            "runs mission `cfst-rogue`",
            "but this agent loaded mission `cfst-other`",
        ],
    )
}

/// Over mTLS, another mission's config with this mission's keys is refused
/// at start: the certificate names the other mission.
#[test]
fn another_missions_config_with_this_missions_keys_exits_2_naming_both() -> anyhow::Result<()> {
    let m = Mission::start("wrong-mission-tls", &fixture("rogue.toml"))?;
    let config = edited_config(&m.out, "other.toml", |t| {
        t.replace("name = \"cfst-rogue\"", "name = \"cfst-other\"")
    });
    let err = extra_agent_exits_2(&m, &config, &m.out.join("other"), "wrong-mission-tls")?;
    for e in ["cbba-cfst-rogue-agent-1", "cbba-cfst-other-agent-1"] {
        assert!(err.contains(e), "`{e}` not in: {err}");
    }
    Ok(())
}

#[test]
fn an_agent_with_another_version_of_the_scenario_exits_2_naming_digests() -> anyhow::Result<()> {
    // Same mission name, so the mission's keys fit: found over mTLS.
    wrong_config(
        "wrong-scenario",
        false,
        |t| t.replacen("reward = 100.0", "reward = 90.0", 1),
        &[
            "runs mission `cfst-rogue` (scenario digest",
            "but this agent loaded mission `cfst-rogue` (scenario digest",
        ],
    )
}
