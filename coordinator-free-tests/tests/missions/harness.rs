//! The harness's own promises: a hanging agent is killed at the limit,
//! dropping a mission (a failed test) leaves no process behind, and its
//! nested cargo shares the user's build (compiles nothing after it).

use super::common::*;
use std::collections::{BTreeMap, BTreeSet};
use std::ffi::{OsStr, OsString};
use std::os::unix::ffi::OsStringExt;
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

/// The environment of the cargo that runs this test (`cargo test` from a
/// shell: the shell's, as rustup passed it on), from `/proc`; `None` when
/// the parent is not cargo (a runner, the binary started by hand).
fn outer_cargo_env() -> Option<BTreeMap<OsString, OsString>> {
    let parent = std::os::unix::process::parent_id();
    let exe = std::fs::read_link(format!("/proc/{parent}/exe")).ok()?;
    if exe.file_name()? != "cargo" {
        return None;
    }
    let raw = std::fs::read(format!("/proc/{parent}/environ")).ok()?;
    let pairs = raw.split(|&b| b == 0).filter_map(|kv| {
        let eq = kv.iter().position(|&b| b == b'=')?;
        Some((
            OsString::from_vec(kv[..eq].to_vec()),
            OsString::from_vec(kv[eq + 1..].to_vec()),
        ))
    });
    Some(pairs.collect())
}

/// What the nested cargo is given is what the user's cargo had, but for
/// the working directory: a variable cargo adds for tests and the harness
/// does not take off shows here by name.
#[test]
fn nested_cargo_gets_the_outer_cargos_environment() {
    let Some(mut outer) = outer_cargo_env() else {
        eprintln!("not run by cargo: nothing to compare with");
        return;
    };
    let mut nested: BTreeMap<OsString, OsString> = shell_env().into_iter().collect();
    for cwd in ["PWD", "OLDPWD"] {
        outer.remove(OsStr::new(cwd));
        nested.remove(OsStr::new(cwd));
    }
    let keys: BTreeSet<&OsString> = outer.keys().chain(nested.keys()).collect();
    let differ: Vec<_> = keys
        .into_iter()
        .filter(|k| outer.get(*k) != nested.get(*k))
        .map(|k| {
            format!(
                "{}: outer {:?}, nested {:?}",
                k.to_string_lossy(),
                outer.get(k),
                nested.get(k)
            )
        })
        .collect();
    assert!(
        differ.is_empty(),
        "environments differ:\n{}",
        differ.join("\n")
    );
}

/// After the user's build of the workspace's tests, the harness's cargo
/// compiles nothing and reruns no build script: one build serves `cargo
/// test --workspace --release`, this suite and `scripts/run-mission.sh`.
/// The user's build is made here first, with the outer cargo's
/// environment (a no-op when `cargo test --workspace --release` runs this).
#[test]
fn nested_cargo_compiles_nothing() {
    if std::env::var_os("CBBA_AGENT_BIN").is_some() {
        eprintln!("CBBA_AGENT_BIN is set: the harness runs no cargo");
        return;
    }
    let mut users = cargo_command(&WORKSPACE_TEST_BUILD);
    if let Some(outer) = outer_cargo_env() {
        users.env_clear().envs(outer);
    } else {
        eprintln!("not run by cargo: the harness's own build is the reference");
    }
    run_cargo(users, None).expect("the user's build");
    let nested = run_cargo(cargo_command(&WORKSPACE_TEST_BUILD), None).expect("nested cargo");
    assert!(
        nested.compiled.is_empty() && nested.stale.is_empty(),
        "the nested cargo rebuilt what the user's build had built:\n{}\nstale artifacts:\n{}",
        nested.compiled.join("\n"),
        nested.stale.join("\n")
    );
    assert!(nested.agent.is_some(), "no cbba-agent among the artifacts");
}
