//! Command line → AgentConfig: defaults, the netem merge, errors.

use agent::Args;
use clap::Parser;
use std::path::PathBuf;

/// Three agents, one task, a base port and a netem section with a partition.
fn scenario_toml() -> String {
    testkit::ScenarioToml::new("cfg-test", 30.0)
        .seed(1)
        .world([0.0; 3], [50.0, 50.0, 20.0])
        .agent_defaults(5.0, 1, 0.5)
        .agent("a", [1.0, 1.0, 1.0])
        .agent("b", [40.0, 40.0, 1.0])
        .agent("c", [1.0, 40.0, 1.0])
        .task("t", [25.0, 25.0, 1.0], 10.0)
        .section("[comms]\nbase_port = 9100\n")
        .section("[netem]\ndelay_ms = 10.0\nloss = 0.1\nduplicate = 0.2\n")
        .section("[[netem.partitions]]\nstart_ms = 0\nend_ms = 1000\ngroups = [[0], [1, 2]]\n")
        .to_string()
}

fn scenario_file() -> PathBuf {
    // One file per call: tests run in parallel.
    static NEXT: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let k = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let p = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("agent-cfg-test-{}-{k}.toml", std::process::id()));
    std::fs::write(&p, scenario_toml()).expect("write");
    p
}

fn args(extra: &[&str]) -> Args {
    let file = scenario_file();
    let mut v = vec!["cbba-agent", "--config", file.to_str().unwrap()];
    v.extend_from_slice(extra);
    if !extra.contains(&"--keys") {
        v.push("--insecure");
    }
    Args::try_parse_from(v).expect("parses")
}

#[test]
fn defaults_follow_the_scenario() {
    let c = args(&["--id", "1"]).into_config().expect("valid");
    assert_eq!(c.listen, "tcp/127.0.0.1:9101");
    assert_eq!(c.connect, vec!["tcp/127.0.0.1:9100", "tcp/127.0.0.1:9102"]);
    assert_eq!(c.out, PathBuf::from("out/cfg-test"));
    assert_eq!(c.timeout.as_secs(), 120);
    assert_eq!(c.split_after.as_secs(), 8);
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    assert_eq!(
        c.threads,
        (cores / 3).clamp(1, 256),
        "cores shared by 3 agents"
    );
    assert_eq!(
        args(&["--id", "1", "--threads", "2"])
            .into_config()
            .unwrap()
            .threads,
        2
    );
    assert_eq!(c.netem.loss, 0.1);
    assert_eq!(c.netem.partitions.len(), 1);
}

#[test]
fn netem_spec_overrides_field_by_field_and_keeps_partitions() {
    let c = args(&["--id", "0", "--netem", "loss=0.3,jitter=5ms"])
        .into_config()
        .expect("valid");
    assert_eq!(c.netem.loss, 0.3);
    assert_eq!(c.netem.jitter_ms, 5.0);
    assert_eq!(c.netem.delay_ms, 10.0, "kept from the file");
    assert_eq!(c.netem.duplicate, 0.2, "kept from the file");
    assert_eq!(c.netem.partitions.len(), 1, "partitions come from the file");
    let c = args(&["--id", "0", "--netem", "none"])
        .into_config()
        .expect("valid");
    assert_eq!(
        (c.netem.loss, c.netem.delay_ms, c.netem.duplicate),
        (0.0, 0.0, 0.0)
    );
    assert_eq!(c.netem.partitions.len(), 1);
}

#[test]
fn explicit_endpoints_and_errors() {
    let c = args(&[
        "--id",
        "2",
        "--listen",
        "tcp/127.0.0.1:1",
        "--connect",
        "tcp/10.0.0.1:7447",
    ])
    .into_config()
    .expect("valid");
    assert_eq!(c.listen, "tcp/127.0.0.1:1");
    assert_eq!(c.connect, vec!["tcp/10.0.0.1:7447"]);
    for (extra, needle) in [
        (vec!["--id", "3"], "--id 3"),
        (vec!["--id", "0", "--netem", "jitter=soon"], "jitter=soon"),
        (vec!["--id", "0", "--split-after", "NaN"], "--split-after"),
        (vec!["--id", "0", "--threads", "0"], "--threads"),
        (vec!["--id", "0", "--connect", "127.0.0.1"], "--connect"),
    ] {
        let e = args(&extra).into_config().expect_err("invalid").to_string();
        assert!(e.contains(needle), "{extra:?}: {e}");
        assert!(!e.contains('\n') && !e.contains(".rs:"), "{e}");
    }
}

#[test]
fn with_keys_the_defaults_are_tls_endpoints_and_the_agents_certificate() {
    let file = scenario_file();
    let scenario = scenario::Scenario::load(&file).expect("scenario");
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("agent-cfg-keys-{}", std::process::id()));
    agent::write_mission_keys(&scenario, &dir).expect("keys");
    let d = dir.display().to_string();
    let c = args(&["--id", "2", "--keys", &d])
        .into_config()
        .expect("valid");
    assert_eq!(c.listen, "tls/127.0.0.1:9102");
    assert_eq!(c.connect, vec!["tls/127.0.0.1:9100", "tls/127.0.0.1:9101"]);
    assert_eq!(
        c.security,
        agent::Security::Tls(agent::KeyFiles::of(&dir, agent::Identity::Agent(2)))
    );
    // The zenoh config carries mTLS and a default-deny access control.
    let z = agent::zenoh_config(&c).expect("zenoh config");
    let json = format!("{z:?}");
    assert!(json.contains("enable_mtls: Some(true)"), "{json}");
    let acl = agent::access_control(&agent::Keys::new("cfg-test"), 3);
    assert_eq!(acl["default_permission"], "deny");
    assert_eq!(
        acl["subjects"][1]["cert_common_names"][0],
        "cbba-cfg-test-agent-1"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
