//! Real `cbba-agent` processes on localhost (straight-line bids, so the
//! test does not depend on the ST-GCS planner's speed).

use agent::{AgentResult, AgentStatus, Gossip, Keys, StateMessage, WIRE_VERSION};
use cbba_results::DeclineReason;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// Two agents in opposite corners, a task near each, one between them and
/// a moving one; `NAME` in the mission name is replaced per test.
fn scenario_toml() -> String {
    testkit::ScenarioToml::new("agent-test-NAME", 60.0)
        .seed(3)
        .world([0.0; 3], [100.0, 100.0, 30.0])
        .agent("a", [5.0, 5.0, 5.0])
        .agent("b", [95.0, 95.0, 5.0])
        .task("near-a", [20.0, 10.0, 5.0], 50.0)
        .task("near-b", [80.0, 90.0, 5.0], 50.0)
        .task("middle", [50.0, 45.0, 5.0], 50.0)
        .task("moving", [10.0, 90.0, 5.0], 50.0)
        .velocity([2.0, 0.0, 0.0])
        .window([0.0, 30.0])
        .section("[planner]\nbids = \"straight-line\"\n")
        .section("[comms]\nheartbeat_ms = 50\nquiet_ms = 400\n")
        .to_string()
}

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_cbba-agent")
}

/// A listen port from the one finder of the workspace (below the ephemeral range).
fn free_port() -> u16 {
    cbba_results::free_ports(1).expect("a free port")[0]
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("agent-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

fn write_scenario(dir: &Path, name: &str) -> PathBuf {
    let p = dir.join("scenario.toml");
    std::fs::write(&p, scenario_toml().replace("NAME", name)).expect("write scenario");
    p
}

/// Agent `id` of `ports` (agent i listens on ports[i]), also connecting to
/// `also` (a test session), with `extra` arguments: over TLS when `extra`
/// has `--keys DIR`, else plain TCP with `--insecure`.
fn spawn(
    config: &Path,
    id: usize,
    out: &Path,
    ports: &[u16],
    also: Option<u16>,
    extra: &[&str],
) -> Child {
    let scheme = if extra.contains(&"--keys") {
        "tls"
    } else {
        "tcp"
    };
    let mut c = Command::new(bin());
    c.arg("--config")
        .arg(config)
        .args(["--id", &id.to_string()])
        .arg("--out")
        .arg(out)
        .args(["--listen", &format!("{scheme}/127.0.0.1:{}", ports[id])]);
    if scheme == "tcp" {
        c.arg("--insecure");
    }
    if !extra.contains(&"--timeout") {
        c.args(["--timeout", "30"]);
    }
    for (j, p) in ports.iter().enumerate() {
        if j != id {
            c.args(["--connect", &format!("{scheme}/127.0.0.1:{p}")]);
        }
    }
    if let Some(p) = also {
        c.args(["--connect", &format!("{scheme}/127.0.0.1:{p}")]);
    }
    c.args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn cbba-agent")
}

/// Waits for a child with a deadline (kills it past the deadline).
fn wait(mut child: Child, limit: Duration) -> Output {
    let t0 = Instant::now();
    loop {
        if let Ok(Some(_)) = child.try_wait() {
            return child.wait_with_output().expect("output");
        }
        if t0.elapsed() > limit {
            let _ = child.kill();
            let out = child.wait_with_output().expect("output");
            panic!(
                "agent did not exit within {limit:?}: {}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn read_result(out: &Path, id: usize) -> AgentResult {
    agent::read_result(&agent::result_path(out, id)).expect("result file")
}

/// Listens on `port` and publishes hostile samples on the agents' state
/// keys until `stop`; says `ready` once the session is open.
fn inject(
    port: u16,
    mission: String,
    hash: u64,
    ready: std::sync::mpsc::Sender<()>,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
) {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .expect("runtime");
    rt.block_on(async move {
        let mut cfg = zenoh::Config::default();
        for (k, v) in [
            ("mode", "\"peer\"".to_string()),
            ("scouting/multicast/enabled", "false".to_string()),
            ("scouting/delay", "0".to_string()),
            ("listen/endpoints", format!("[\"tcp/127.0.0.1:{port}\"]")),
        ] {
            cfg.insert_json5(k, &v).expect("zenoh config");
        }
        let session = tokio::time::timeout(Duration::from_secs(10), zenoh::open(cfg))
            .await
            .expect("open in time")
            .expect("open");
        let keys = Keys::new(&mission);
        // Well-formed messages: an impostor (sender 0 on agent 1's key) and
        // one of another mission (on agent 0's key).
        let forged = |sender: usize, hash: u64| {
            let cbba = cbba::CbbaMessage {
                sender,
                counter: u64::MAX / 2,
                y: vec![1000.0; 4],
                z: vec![Some(sender); 4],
                s: vec![u64::MAX / 2; 2],
            };
            let digest = cbba.digest();
            let mut gossip = vec![Gossip::default(); 2];
            gossip[sender] = Gossip {
                counter: cbba.counter,
                digest,
                converged: true,
                done: true,
                plans: 0,
            };
            StateMessage {
                version: WIRE_VERSION,
                mission_hash: hash,
                mission: mission.clone(),
                incarnation: Default::default(),
                cbba,
                digest,
                gossip,
                bidding: false,
                plans: 0,
            }
            .encode()
        };
        let impostor = forged(0, hash);
        let foreign = forged(0, hash ^ 0x5555);
        let _ = ready.send(());
        while !stop.load(std::sync::atomic::Ordering::Relaxed) {
            // Garbage on both agents' keys, and a key without an id.
            let _ = session.put(keys.state(0), vec![0xffu8; 37]).await;
            let _ = session.put(keys.state(1), b"not bincode".to_vec()).await;
            let _ = session.put(keys.state(1), impostor.clone()).await;
            let _ = session.put(keys.state(0), foreign.clone()).await;
            let _ = session
                .put(format!("cbba/{}/state/x", keys.mission), vec![1u8])
                .await;
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        let _ = session.close().await;
    });
}

#[test]
fn two_processes_agree_and_count_hostile_messages() {
    let dir = temp_dir("agree");
    let config = write_scenario(&dir, "agree");
    let out = dir.join("out");
    let ports = [free_port(), free_port()];
    let rogue = free_port();
    let hash = scenario::Scenario::load(&config)
        .expect("test scenario")
        .mission_hash();
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let (ready_tx, ready_rx) = std::sync::mpsc::channel();
    let injector = {
        let s = stop.clone();
        std::thread::spawn(move || inject(rogue, "agent-test-agree".into(), hash, ready_tx, s))
    };
    ready_rx
        .recv_timeout(Duration::from_secs(10))
        .expect("rogue session open");
    let netem = ["--netem", "delay=20ms,jitter=20ms,loss=0.3,dup=0.1"];
    let children: Vec<Child> = (0..2)
        .map(|i| spawn(&config, i, &out, &ports, Some(rogue), &netem))
        .collect();
    let outputs: Vec<Output> = children
        .into_iter()
        .map(|c| wait(c, Duration::from_secs(40)))
        .collect();
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    injector.join().expect("injector");
    for (i, o) in outputs.iter().enumerate() {
        assert!(
            o.status.success(),
            "agent {i}: {:?} {}",
            o.status,
            String::from_utf8_lossy(&o.stderr)
        );
    }
    let r: Vec<AgentResult> = (0..2).map(|i| read_result(&out, i)).collect();
    assert_eq!(r[0].status, AgentStatus::Done);
    assert_eq!(r[1].status, AgentStatus::Done);
    assert_eq!(r[0].digest, r[1].digest, "agents disagree");
    // Conflict-free and consistent: every task has one winner, in its path.
    let mut assigned = 0;
    for (j, t) in r[0].tasks.iter().enumerate() {
        assert_eq!(t.winner, r[1].tasks[j].winner);
        if let Some(w) = t.winner {
            assigned += 1;
            assert!(
                r[w].path.contains(&t.task),
                "{} not in agent {w}'s path",
                t.task
            );
            assert!(!r[1 - w].path.contains(&t.task));
        }
    }
    assert_eq!(assigned, 4, "capacity 2 x 2 agents, 4 positive-score tasks");
    let dropped: u64 = r.iter().map(|x| x.counters.netem_dropped).sum();
    assert!(dropped > 0, "loss 0.3 dropped nothing");
    for x in &r {
        assert!(x.bundle.len() <= 2);
        assert_eq!(x.arrivals.len(), x.path.len());
        // Straight-line bids are flown with ST-GCS trajectories: never
        // earlier than the straight line at full speed.
        for leg in &x.legs {
            assert!(
                leg.arrival >= leg.bid_arrival - 1e-9,
                "{}: flown {} before the straight line's {}",
                leg.task,
                leg.arrival,
                leg.bid_arrival
            );
        }
        assert!(x.counters.messages_sent > 0 && x.counters.messages_received > 0);
        assert!(x.counters.netem_delayed > 0, "{:?}", x.counters);
        // Garbage, impostor, foreign mission, bad keys: counted, not fatal.
        assert!(x.counters.messages_rejected > 0, "{:?}", x.counters);
        assert!(dir.join("out").join(format!("agent-{}.log", x.id)).exists());
        // heartbeat_ms = 50: the loop kept publishing.
        assert!(
            x.max_publish_gap_ms > 0.0 && x.max_publish_gap_ms <= 100.0,
            "agent {}: publication gap {} ms",
            x.id,
            x.max_publish_gap_ms
        );
        let first = x.first_bundle_s.expect("a first bundle time");
        let agreed = x.agreed_after_s.expect("an agreement time");
        assert!(first <= x.converged_after_s && x.converged_after_s <= agreed);
        assert!(agreed <= x.wall_time_s);
        assert!(x.counters.builds >= 1);
        let c = &x.counters;
        assert!(c.bid_candidates > 0, "{c:?}");
        assert_eq!(c.bid_candidates, c.bid_solved + c.bid_pruned, "{c:?}");
    }
}

#[test]
fn bad_arguments_exit_2_with_one_line() {
    let dir = temp_dir("args");
    let config = write_scenario(&dir, "args");
    // `--config F` then the rest.
    let args = |config: &Path, rest: &[&str]| -> Vec<String> {
        let mut v = vec!["--config".to_string(), config.display().to_string()];
        v.extend(rest.iter().map(|s| s.to_string()));
        v
    };
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            args(&dir.join("missing.toml"), &["--id", "0"]),
            "cannot read",
        ),
        (args(&config, &["--id", "5"]), "--id 5"),
        (
            args(&config, &["--id", "0", "--insecure", "--netem", "loss=3"]),
            "loss=3",
        ),
        (
            args(&config, &["--id", "0", "--insecure", "--listen", "nowhere"]),
            "--listen",
        ),
        (
            args(&config, &["--id", "0", "--insecure", "--timeout", "0"]),
            "--timeout",
        ),
        (args(&config, &["--id", "0"]), "--keys: missing"),
        (
            args(
                &config,
                &["--id", "0", "--insecure", "--listen", "tls/127.0.0.1:9000"],
            ),
            "with --insecure every endpoint is tcp/",
        ),
    ];
    for (args, needle) in cases {
        let o = Command::new(bin()).args(&args).output().expect("run");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!err.contains("panicked"));
    }
}

#[test]
fn alone_it_times_out_with_exit_3_and_writes_its_state() {
    let dir = temp_dir("timeout");
    let config = write_scenario(&dir, "timeout");
    let out = dir.join("out");
    let ports = [free_port(), free_port()];
    let child = spawn(
        &config,
        0,
        &out,
        &ports,
        None,
        &["--timeout", "1.5", "--split-after", "60"],
    );
    let o = wait(child, Duration::from_secs(20));
    assert_eq!(
        o.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(String::from_utf8_lossy(&o.stderr).contains("--timeout"));
    let r = read_result(&out, 0);
    assert_eq!(r.transport, Some(agent::TransportKind::TcpInsecure));
    assert!(
        std::fs::read_to_string(out.join("agent-0.log"))
            .unwrap_or_default()
            .contains("WARN") // the INSECURE line at start
    );
    assert_eq!(r.status, AgentStatus::Timeout);
    assert_eq!(r.counters.messages_received, 0);
    assert!(!r.bundle.is_empty(), "it bid alone");
}

/// A lone agent with room left says in its result file which unassigned
/// tasks it declined and why: one out of reach in its window (90 m in
/// 2 s at 10 m/s), one whose reward is below its cost.
#[test]
fn an_agent_with_room_lists_the_tasks_it_declined() {
    let dir = temp_dir("declined");
    let text = scenario_toml().replace("NAME", "declined").replacen(
        "[[agents]]\nname = \"b\"\nstart = [95.0, 95.0, 5.0]\n",
        "",
        1,
    ) + "\n[[tasks]]\nname = \"late\"\nposition = [95.0, 5.0, 5.0]\nwindow = [0.0, 2.0]\nreward = 50.0\n\
         \n[[tasks]]\nname = \"poor\"\nposition = [95.0, 50.0, 25.0]\nreward = 0.5\n";
    let text = text.replace("capacity = 2", "capacity = 9");
    let config = dir.join("scenario.toml");
    std::fs::write(&config, text).expect("write scenario");
    let out = dir.join("out");
    let o = wait(
        spawn(&config, 0, &out, &[free_port()], None, &[]),
        Duration::from_secs(30),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r = read_result(&out, 0);
    assert_eq!(r.status, AgentStatus::Done);
    assert_eq!(r.path.len(), 4, "{:?}", r.path);
    let reasons: Vec<(&str, DeclineReason)> = (r.declined.iter())
        .map(|d| (d.task.as_str(), d.reason))
        .collect();
    assert_eq!(
        reasons,
        [
            ("late", DeclineReason::NoFeasibleInsertion),
            ("poor", DeclineReason::NoPositiveScore)
        ]
    );
}

/// `cbba-agent keys` for the scenario in `dir`, into `dir/keys`.
fn write_keys(config: &Path, dir: &Path) -> PathBuf {
    let keys = dir.join("keys");
    let o = Command::new(bin())
        .args(["keys", "--config"])
        .arg(config)
        .arg("--out")
        .arg(&keys)
        .output()
        .expect("run cbba-agent keys");
    assert!(
        o.status.success(),
        "keys: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    keys
}

#[test]
fn two_processes_agree_over_mtls_with_keys_from_the_key_tool() {
    use std::os::unix::fs::PermissionsExt;
    let dir = temp_dir("tls");
    let config = write_scenario(&dir, "tls");
    let keys = write_keys(&config, &dir);
    let mut names: Vec<String> = std::fs::read_dir(&keys)
        .expect("keys dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(
        names,
        [
            "agent-0.key",
            "agent-0.pem",
            "agent-1.key",
            "agent-1.pem",
            "ca.key",
            "ca.pem",
            "observer.key",
            "observer.pem"
        ]
    );
    for n in names.iter().filter(|n| n.ends_with(".key")) {
        let mode = std::fs::metadata(keys.join(n))
            .expect("meta")
            .permissions()
            .mode();
        assert_eq!(mode & 0o777, 0o600, "{n}");
    }
    let out = dir.join("out");
    let ports = [free_port(), free_port()];
    let k = keys.display().to_string();
    let children: Vec<Child> = (0..2)
        .map(|i| spawn(&config, i, &out, &ports, None, &["--keys", &k]))
        .collect();
    let outputs: Vec<Output> = children
        .into_iter()
        .map(|c| wait(c, Duration::from_secs(40)))
        .collect();
    for (i, o) in outputs.iter().enumerate() {
        assert!(
            o.status.success(),
            "agent {i}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    let r: Vec<AgentResult> = (0..2).map(|i| read_result(&out, i)).collect();
    for x in &r {
        assert_eq!(x.status, AgentStatus::Done, "agent {}", x.id);
        assert_eq!(x.transport, Some(agent::TransportKind::Tls));
        assert!(x.counters.messages_received > 0, "{:?}", x.counters);
        assert_eq!(x.counters.messages_rejected, 0, "{:?}", x.counters);
    }
    assert_eq!(r[0].digest, r[1].digest, "agents disagree");
}

#[test]
fn bad_keys_exit_2_naming_the_file() {
    let dir = temp_dir("badkeys");
    let config = write_scenario(&dir, "badkeys");
    let keys = write_keys(&config, &dir);
    let other_dir = dir.join("other");
    std::fs::create_dir_all(&other_dir).expect("dir");
    let other = write_keys(&write_scenario(&other_dir, "another"), &other_dir);
    let run = |args: &[&str]| {
        let o = Command::new(bin()).args(args).output().expect("run");
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    };
    let c = config.display().to_string();
    let k = keys.display().to_string();
    let missing = dir.join("nokeys").display().to_string();
    let o = other.display().to_string();
    // Agent 1 given agent 0's files: swap them in a copy.
    let swapped = dir.join("swapped");
    std::fs::create_dir_all(&swapped).expect("dir");
    for f in ["ca.pem", "agent-0.key"] {
        std::fs::copy(keys.join(f), swapped.join(f)).expect("copy");
    }
    std::fs::copy(keys.join("agent-0.pem"), swapped.join("agent-1.pem")).expect("copy");
    std::fs::copy(keys.join("agent-0.key"), swapped.join("agent-1.key")).expect("copy");
    let garbled = dir.join("garbled");
    std::fs::create_dir_all(&garbled).expect("dir");
    for f in ["ca.pem", "agent-0.pem"] {
        std::fs::copy(keys.join(f), garbled.join(f)).expect("copy");
    }
    std::fs::write(garbled.join("agent-0.key"), "not a key").expect("write");
    let sw = swapped.display().to_string();
    let ga = garbled.display().to_string();
    let unwritable = dir.join("file");
    std::fs::write(&unwritable, "x").expect("write");
    let cases: Vec<(Vec<&str>, String)> = vec![
        (
            vec!["--config", &c, "--id", "0", "--keys", &missing],
            format!("{}: ", Path::new(&missing).join("ca.pem").display()),
        ),
        (
            vec!["--config", &c, "--id", "0", "--keys", &o],
            "not `cbba-agent-test-badkeys-agent-0`".into(),
        ),
        (
            vec!["--config", &c, "--id", "1", "--keys", &sw],
            "agent-1.pem: certificate is for `cbba-agent-test-badkeys-agent-0`".into(),
        ),
        (
            vec!["--config", &c, "--id", "0", "--keys", &ga],
            "agent-0.key: not a PEM private key".into(),
        ),
        (
            vec!["--config", &c, "--id", "0", "--keys", &k, "--insecure"],
            "--insecure".into(),
        ),
        (
            vec![
                "--config",
                &c,
                "--id",
                "0",
                "--keys",
                &k,
                "--listen",
                "tcp/127.0.0.1:9000",
            ],
            "with --keys every endpoint is tls/".into(),
        ),
        (
            vec!["keys", "--config", "/nonexistent.toml", "--out", &k],
            "cannot read".into(),
        ),
    ];
    for (args, needle) in cases {
        let (code, err) = run(&args);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert!(err.contains(&needle), "{args:?}: {err} (wanted {needle})");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
    // An unwritable keys folder (a file in the way): exit 2, naming it.
    let (code, err) = run(&[
        "keys",
        "--config",
        &c,
        "--out",
        &unwritable.join("k").display().to_string(),
    ]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains(&unwritable.display().to_string()), "{err}");
}
