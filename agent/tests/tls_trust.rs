//! Issue 28: an agent's outgoing TLS link trusts only the mission CA. Real
//! zenoh sessions in this process: one connects out with an agent's TLS
//! settings ([`agent::insert_tls`]) to a listener whose certificate comes
//! from another CA (refused), or from the mission CA (a link). The
//! vendored link's own tests (`cargo test -p zenoh-link-tls`) show that
//! the public web roots are not trusted either.

use agent::{insert_tls, write_mission_keys, Identity, KeyFiles};
use scenario::Scenario;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// Two agents, one task (only the mission name and team size matter).
fn scenario(name: &str) -> Scenario {
    let text = testkit::ScenarioToml::new(name, 30.0)
        .world([0.0; 3], [50.0, 50.0, 20.0])
        .agent("a", [1.0, 1.0, 1.0])
        .agent("b", [40.0, 40.0, 1.0])
        .task("t", [25.0, 25.0, 1.0], 10.0)
        .to_string();
    Scenario::from_toml(&text, format!("{name}.toml")).expect("scenario")
}

/// A fresh keys folder for `mission` (each call its own CA).
fn keys(mission: &str, tag: &str) -> PathBuf {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("tls-trust-{}-{tag}", std::process::id()));
    write_mission_keys(&scenario(mission), &dir).expect("keys");
    dir
}

/// A free loopback port (bound then released).
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("port")
        .port()
}

/// A peer session with TLS settings from `files`, listening on or
/// connecting to `tls/127.0.0.1:port`.
fn config(files: &KeyFiles, port: u16, listen: bool) -> zenoh::Config {
    let mut c = zenoh::Config::default();
    let ep = format!("[\"tls/127.0.0.1:{port}\"]");
    let (listen_eps, connect_eps) = if listen {
        (ep.as_str(), "[]")
    } else {
        ("[]", ep.as_str())
    };
    for (k, v) in [
        ("mode", "\"peer\""),
        ("scouting/multicast/enabled", "false"),
        ("listen/endpoints", listen_eps),
        ("connect/endpoints", connect_eps),
        (
            "connect/retry",
            "{period_init_ms: 100, period_max_ms: 200, period_increase_factor: 2}",
        ),
    ] {
        c.insert_json5(k, v).expect(k);
    }
    insert_tls(&mut c, files).expect("tls settings");
    c
}

/// Whether a client with agent 1's mission settings gets a link to a
/// listener presenting `server` within `wait`.
async fn links(client: &KeyFiles, server: &KeyFiles, wait: Duration) -> bool {
    let port = free_port();
    let limit = Duration::from_secs(10);
    let listener = tokio::time::timeout(limit, zenoh::open(config(server, port, true)))
        .await
        .expect("listener open in time")
        .expect("listener opens");
    let session = tokio::time::timeout(limit, zenoh::open(config(client, port, false)))
        .await
        .expect("client open in time")
        .expect("client opens");
    let t0 = Instant::now();
    let mut linked = false;
    while !linked && t0.elapsed() < wait {
        tokio::time::sleep(Duration::from_millis(100)).await;
        linked = tokio::time::timeout(limit, async { session.info().peers_zid().await.count() })
            .await
            .expect("peers in time")
            > 0;
    }
    for s in [session, listener] {
        let _ = tokio::time::timeout(limit, s.close()).await;
    }
    linked
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn connecting_out_trusts_the_mission_ca_and_no_other() {
    let mission = keys("tls-trust", "mission");
    // The same mission name: a CA with the mission CA's very name, and
    // leaves with the same common names and SANs; only the keys differ.
    let impostor = keys("tls-trust", "impostor");
    let client =
        KeyFiles::load(&mission, &scenario("tls-trust"), Identity::Agent(1)).expect("mission keys");
    let rightful = KeyFiles::of(&mission, Identity::Agent(0));
    // The impostor's listener trusts the mission CA for client
    // certificates: only the client's own check can refuse the link.
    let other = KeyFiles {
        ca: rightful.ca.clone(),
        ..KeyFiles::of(&impostor, Identity::Agent(0))
    };
    assert!(
        links(&client, &rightful, Duration::from_secs(5)).await,
        "no link to a listener of the mission CA within 5 s"
    );
    // 2 s is ten connect retries; a link, if trusted, comes in ~100 ms.
    assert!(
        !links(&client, &other, Duration::from_secs(2)).await,
        "connected out to a listener whose certificate comes from another CA"
    );
}
