//! Bad scenario files and bad arguments: exit code 2 and one message
//! naming the file/field/flag and the value; no agent starts.

use super::common::*;
use std::time::Duration;

/// Runs cbba-agent with `args` (plus a free `--listen` and a short
/// `--timeout` unless given) and checks exit 2 and every needle.
fn rejects(args: &[&str], needles: &[&str]) {
    let port = free_ports(1).expect("port")[0];
    let listen = format!("tcp/127.0.0.1:{port}");
    let mut all: Vec<&str> = args.to_vec();
    // Plain TCP here: these cases are about the scenario and the flags.
    if !args.iter().any(|a| *a == "--keys" || *a == "--insecure") {
        all.push("--insecure");
    }
    if !args.iter().any(|a| a.starts_with("--listen")) {
        all.extend(["--listen", &listen, "--connect", &listen]);
    }
    if !args.iter().any(|a| a.starts_with("--timeout")) {
        all.extend(["--timeout", "3"]);
    }
    let (code, stderr) = run_agent_args(&all, Duration::from_secs(20)).expect("run cbba-agent");
    assert_eq!(
        code,
        Some(2),
        "args {all:?}: exit {code:?}, stderr:\n{stderr}"
    );
    let first = stderr.lines().next().unwrap_or_default();
    assert!(!stderr.contains("panicked"), "panic: {stderr}");
    for n in needles {
        assert!(
            stderr.contains(n),
            "args {all:?}: {first:?} does not name {n:?}"
        );
    }
}

fn bad(file: &str) -> String {
    fixture(&format!("bad/{file}")).display().to_string()
}

macro_rules! bad_config {
    ($name:ident, $file:literal, $($needle:literal),+) => {
        #[test]
        fn $name() {
            let f = bad($file);
            rejects(&["--config", &f, "--id", "0"], &[$file, $($needle),+]);
        }
    };
}

bad_config!(config_unknown_field, "unknown-field.toml", "speed");
bad_config!(
    config_nan_speed,
    "nan-speed.toml",
    "agent_defaults.max_speed",
    "NaN"
);
bad_config!(
    config_negative_speed,
    "negative-speed.toml",
    "agent_defaults.max_speed",
    "-2"
);
bad_config!(
    config_negative_capacity,
    "negative-capacity.toml",
    "capacity",
    "-1"
);
bad_config!(config_duplicate_task, "duplicate-task.toml", "name", "T0");
bad_config!(
    config_task_outside_world,
    "task-outside-world.toml",
    "T1",
    "position"
);
bad_config!(config_bad_topology, "bad-topology.toml", "topology", "mesh");
bad_config!(config_syntax_error, "syntax-error.toml", "8:8");
bad_config!(
    config_start_in_obstacle,
    "start-in-obstacle.toml",
    "a0",
    "start",
    "blocker"
);
bad_config!(
    config_netem_loss_above_one,
    "bad-netem-loss.toml",
    "netem.loss",
    "1.5"
);

fn good() -> String {
    fixture("determinism.toml").display().to_string()
}

#[test]
fn arg_missing_config_file() {
    rejects(
        &["--config", "no-such-file.toml", "--id", "0"],
        &["no-such-file.toml"],
    );
}

#[test]
fn arg_id_out_of_range() {
    rejects(&["--config", &good(), "--id", "9"], &["--id", "9"]);
}

#[test]
fn arg_id_not_a_number() {
    rejects(&["--config", &good(), "--id", "x"], &["--id", "'x'"]);
}

#[test]
fn arg_config_missing() {
    rejects(&["--id", "0"], &["--config"]);
}

#[test]
fn arg_netem_loss_out_of_range() {
    rejects(
        &["--config", &good(), "--id", "0", "--netem", "loss=2"],
        &["--netem", "loss=2"],
    );
}

#[test]
fn arg_netem_unknown_key() {
    rejects(
        &["--config", &good(), "--id", "0", "--netem", "bogus=1"],
        &["--netem", "bogus"],
    );
}

#[test]
fn arg_netem_bad_duration() {
    rejects(
        &["--config", &good(), "--id", "0", "--netem", "delay=abc"],
        &["--netem", "abc"],
    );
}

#[test]
fn arg_listen_not_an_endpoint() {
    rejects(
        &["--config", &good(), "--id", "0", "--listen", "nonsense"],
        &["--listen", "nonsense"],
    );
}

#[test]
fn arg_timeout_not_positive() {
    rejects(
        &["--config", &good(), "--id", "0", "--timeout=0"],
        &["--timeout", "0"],
    );
}

#[test]
fn arg_split_after_nan() {
    rejects(
        &["--config", &good(), "--id", "0", "--split-after", "NaN"],
        &["--split-after", "NaN"],
    );
}
