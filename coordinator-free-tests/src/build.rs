//! Getting `cbba-agent`: one nested cargo, run as from the user's shell.
//!
//! `cbba-agent` belongs to another package, so `CARGO_BIN_EXE_*` is not
//! available here, and a test run alone (`cargo test -p
//! coordinator-free-tests`) may not have built it. The harness asks cargo:
//! [`WORKSPACE_TEST_BUILD`] (the README's `cargo test --workspace --release`
//! without running anything: the same units and features, so a no-op after
//! that command) with the environment of the shell that started the test
//! ([`shell_env`]). Cargo adds variables when it runs a test binary, and
//! build scripts (ring's) rerun when those change; passing them on made the
//! nested cargo rebuild ring, rustls, zenoh and the agent, and the next
//! `scripts/run-mission.sh` rebuild them back.

use std::ffi::{OsStr, OsString};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;
use std::time::Instant;

use crate::{target_dir, workspace_root, HarnessError, Result};

/// The build the harness asks of cargo: exactly the units of `cargo test
/// --workspace --release` (and of `scripts/lib/build.sh`).
pub const WORKSPACE_TEST_BUILD: [&str; 4] = ["test", "--workspace", "--release", "--no-run"];

/// The `cbba-agent` binary, built once per test process. `CBBA_AGENT_BIN`
/// names one and skips cargo.
pub fn agent_binary() -> Result<PathBuf> {
    static BIN: OnceLock<std::result::Result<PathBuf, String>> = OnceLock::new();
    BIN.get_or_init(build_agent)
        .clone()
        .map_err(HarnessError::Build)
}

fn build_agent() -> std::result::Result<PathBuf, String> {
    if let Some(p) = std::env::var_os("CBBA_AGENT_BIN") {
        let p = PathBuf::from(p);
        return if p.is_file() {
            Ok(p)
        } else {
            Err(format!("CBBA_AGENT_BIN={} is not a file", p.display()))
        };
    }
    let t0 = Instant::now();
    let log = target_dir().join("tmp").join("cfst-nested-cargo.log");
    let bin = match run_cargo(cargo_command(&WORKSPACE_TEST_BUILD), Some(&log))?.agent {
        Some(b) => b,
        // agent has no integration test that needs the binary: build it alone.
        None => {
            let alone = ["build", "--release", "-p", "agent", "--bin", "cbba-agent"];
            run_cargo(cargo_command(&alone), Some(&log))?
                .agent
                .ok_or_else(|| "cargo built no cbba-agent executable".to_string())?
        }
    };
    eprintln!(
        "cfst: cbba-agent ready after {:.1} s: {}",
        t0.elapsed().as_secs_f64(),
        bin.display()
    );
    Ok(bin)
}

/// `$CARGO <args> --message-format=json` on this workspace, from its root,
/// with [`shell_env`] as its whole environment.
pub fn cargo_command(args: &[&str]) -> Command {
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let root = workspace_root();
    let mut cmd = Command::new(cargo);
    cmd.args(args)
        .arg("--message-format=json")
        .arg("--manifest-path")
        .arg(root.join("Cargo.toml"))
        .current_dir(&root)
        .env_clear()
        .envs(shell_env())
        .env("PWD", &root)
        .stdin(Stdio::null());
    cmd
}

/// This process's environment without what cargo adds when it runs a test
/// (the Cargo book, "Environment variables Cargo sets for crates"): the
/// package's `CARGO_*` variables and `OUT_DIR` are dropped, and the
/// dynamic library path loses the entries cargo put in front of it.
pub fn shell_env() -> Vec<(OsString, OsString)> {
    std::env::vars_os()
        .filter(|(k, _)| !k.to_str().is_some_and(set_by_cargo))
        .filter_map(|(k, v)| {
            if k == DYLIB_PATH {
                shell_dylib_path(&v).map(|v| (k, v))
            } else {
                Some((k, v))
            }
        })
        .collect()
}

/// Whether cargo sets `key` for a test it runs (none is in a user's shell).
fn set_by_cargo(key: &str) -> bool {
    const EXACT: [&str; 10] = [
        "CARGO",
        "CARGO_MANIFEST_DIR",
        "CARGO_MANIFEST_PATH",
        "CARGO_MANIFEST_LINKS",
        "CARGO_CRATE_NAME",
        "CARGO_BIN_NAME",
        "CARGO_PRIMARY_PACKAGE",
        "CARGO_TARGET_TMPDIR",
        "CARGO_RUSTC_CURRENT_DIR",
        "OUT_DIR",
    ];
    EXACT.contains(&key) || key.starts_with("CARGO_PKG_") || key.starts_with("CARGO_BIN_EXE_")
}

/// The platform's dynamic library search path, which cargo extends.
const DYLIB_PATH: &str = if cfg!(windows) {
    "PATH"
} else if cfg!(target_os = "macos") {
    "DYLD_FALLBACK_LIBRARY_PATH"
} else {
    "LD_LIBRARY_PATH"
};

/// `value` without its leading entries inside this binary's profile dir
/// (`<target>/release`: deps, build-script outputs) or a toolchain's
/// `lib/rustlib`: what cargo prepends. `None` when nothing else is left.
fn shell_dylib_path(value: &OsStr) -> Option<OsString> {
    let exe = std::env::current_exe().ok();
    let profile = exe.as_deref().and_then(Path::parent).and_then(Path::parent);
    let added = |p: &Path| {
        profile.is_some_and(|d| p.starts_with(d))
            || p.components()
                .collect::<Vec<_>>()
                .windows(2)
                .any(|w| w[0].as_os_str() == "lib" && w[1].as_os_str() == "rustlib")
    };
    let rest: Vec<PathBuf> = std::env::split_paths(value)
        .skip_while(|p| added(p))
        .collect();
    if rest.is_empty() {
        return None;
    }
    std::env::join_paths(rest).ok()
}

/// What one cargo run did.
#[derive(Debug, Default)]
pub struct CargoRun {
    /// The `cbba-agent` executable it produced or found up to date.
    pub agent: Option<PathBuf>,
    /// Its `Compiling ...` lines: empty when everything was up to date.
    pub compiled: Vec<String>,
    /// Artifacts it did not report `fresh`, as `package target`.
    pub stale: Vec<String>,
}

/// Runs `cmd` (a [`cargo_command`]), keeping its stderr in `log` for
/// post-mortems (what it compiled and why it took long).
pub fn run_cargo(mut cmd: Command, log: Option<&Path>) -> std::result::Result<CargoRun, String> {
    let shown = std::iter::once(cmd.get_program())
        .chain(cmd.get_args())
        .map(|a| a.to_string_lossy())
        .collect::<Vec<_>>()
        .join(" ");
    let out = cmd
        .output()
        .map_err(|e| format!("cannot run {shown}: {e}"))?;
    if let Some(log) = log {
        if let Some(dir) = log.parent() {
            let _ = std::fs::create_dir_all(dir);
        }
        let _ = std::fs::write(log, &out.stderr);
    }
    let stderr = String::from_utf8_lossy(&out.stderr);
    if !out.status.success() {
        let tail: Vec<&str> = stderr.lines().rev().take(30).collect();
        return Err(format!(
            "{shown}: {}:\n{}",
            out.status,
            tail.into_iter().rev().collect::<Vec<_>>().join("\n")
        ));
    }
    let mut run = CargoRun {
        compiled: stderr
            .lines()
            .map(str::trim)
            .filter(|l| l.starts_with("Compiling "))
            .map(String::from)
            .collect(),
        ..CargoRun::default()
    };
    read_artifacts(&String::from_utf8_lossy(&out.stdout), &mut run);
    Ok(run)
}

/// Notes from cargo's JSON messages the artifacts that were not fresh and
/// the `cbba-agent` executable.
fn read_artifacts(stdout: &str, run: &mut CargoRun) {
    for line in stdout.lines() {
        let Ok(v) = serde_json::from_str::<serde_json::Value>(line) else {
            continue;
        };
        if v["reason"] != "compiler-artifact" {
            continue;
        }
        if v["fresh"] != true {
            run.stale
                .push(format!("{} {}", v["package_id"], v["target"]["name"]));
        }
        let is_agent = v["target"]["name"] == "cbba-agent"
            && v["profile"]["test"] == false
            && v["target"]["kind"]
                .as_array()
                .is_some_and(|k| k.iter().any(|x| x == "bin"));
        if let (true, Some(exe)) = (is_agent, v["executable"].as_str()) {
            run.agent = Some(PathBuf::from(exe)).filter(|p| p.is_file());
        }
    }
}
