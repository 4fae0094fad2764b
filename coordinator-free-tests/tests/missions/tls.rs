//! Issue 13 over mTLS with zenoh access control (the default transport):
//! a session without a certificate cannot take part at all, and agent 1's
//! own certificate (nor the observer's) cannot put on agent 2's key. Both replay the forgeries
//! of forgery.rs (counter pinned near 2^64, counter beyond the clock
//! slack, every task claimed with a huge bid); the outcome and the
//! agreement time are the undisturbed run's, and no agent saw a single
//! forged message (`messages_rejected` stays 0: had one arrived, the input
//! guard would have counted it).

use super::common::*;
use super::forgery::forgeries;
use agent::{AgentResult, Identity, InputLimits, Keys, TransportKind};
use std::collections::BTreeSet;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Latest agreement among the agents (s).
fn agreed(rs: &[AgentResult]) -> f64 {
    rs.iter()
        .map(|a| a.agreed_after_s.unwrap_or(f64::INFINITY))
        .fold(0.0, f64::max)
}

/// Runs the undisturbed baseline over mTLS.
fn baseline(name: &str) -> anyhow::Result<Vec<AgentResult>> {
    let (b, base) = run(name, &fixture("rogue.toml"), &[])?;
    assert_team(&b.scenario, &base, true);
    Ok(base)
}

/// Starts the mission over mTLS and waits until the observer (with its
/// read-only certificate) heard every agent; returns agent `victim`'s real
/// latest message.
fn start(name: &str, victim: usize) -> anyhow::Result<(Mission, agent::StateMessage)> {
    let mut m = Mission::start(name, &fixture("rogue.toml"))?;
    m.spawn_all()?;
    let obs = m.observer()?;
    assert!(
        obs.wait_until(Duration::from_secs(10), |l| l.iter().all(Option::is_some)),
        "the observer's certificate did not let it hear every agent within 10 s"
    );
    let real = obs.latest(victim).expect("victim heard");
    Ok((m, real))
}

/// Waits for the agents, checks the outcome against `base`: same
/// assignment and digest, agreement within 2 s of it, TLS recorded and
/// nothing rejected (no forgery reached an agent).
fn judge(mut m: Mission, base: &[AgentResult], sent: u64) -> anyhow::Result<()> {
    let exits = m.wait_all(LIMIT)?;
    for e in &exits {
        assert_eq!(e.code, Some(0), "agent {}: {}", e.id, e.stderr);
    }
    let r = m.results(&(0..m.n()).collect::<Vec<_>>())?;
    describe(&m, &r);
    assert_team(&m.scenario, &r, true);
    for a in &r {
        assert_eq!(a.transport, Some(TransportKind::Tls), "agent {}", a.id);
        assert_eq!(
            a.counters.messages_rejected, 0,
            "agent {}: a forged message got through zenoh ({:?})",
            a.id, a.counters
        );
    }
    assert_eq!(
        assignment(&r[0]),
        assignment(&base[0]),
        "assignment changed"
    );
    assert_eq!(r[0].digest, base[0].digest, "outcome changed");
    let (t_base, t_attack) = (agreed(base), agreed(&r));
    eprintln!(
        "cfst: {}: {sent} forgeries sent; agreement {t_base:.2} s undisturbed, {t_attack:.2} s attacked",
        m.name
    );
    assert!(
        (t_attack - t_base).abs() <= 2.0,
        "agreement {t_attack:.2} s against {t_base:.2} s undisturbed"
    );
    Ok(())
}

#[test]
fn a_client_without_a_certificate_cannot_take_part() -> anyhow::Result<()> {
    let base = baseline("tls-nocert-baseline")?;
    let (m, real) = start("tls-nocert", 0)?;
    let max_bid = InputLimits::from_scenario(&m.scenario).max_bid;
    // The best a local process can do: trust the (public) mission CA but
    // present no certificate; or speak plain TCP to the TLS ports.
    let ca = m.key_files(Identity::Agent(0)).ca;
    let with_ca = RoguePublisher::connect_as(&m.endpoints(), &Credentials::CaOnly(ca))?;
    let tcp: Vec<String> = m
        .ports
        .iter()
        .map(|p| format!("tcp/127.0.0.1:{p}"))
        .collect();
    let plain = RoguePublisher::connect(&tcp)?;
    let key = Keys::new(&m.scenario.mission.name).state(0);
    let (mut sent, t0) = (0u64, Instant::now());
    while t0.elapsed() < Duration::from_secs(2) {
        for f in forgeries(&real, max_bid) {
            with_ca.put(&key, f.encode())?;
            plain.put(&key, f.encode())?;
            sent += 2;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    // After 2 s of connect retries neither has a link to any agent.
    assert_eq!(
        with_ca.peers()?,
        0,
        "a session without a certificate got a link"
    );
    assert_eq!(
        plain.peers()?,
        0,
        "a plain TCP session got a link to a TLS port"
    );
    let res = judge(m, &base, sent);
    drop((with_ca, plain));
    res
}

#[test]
fn agent_1s_certificate_cannot_publish_on_agent_2s_key() -> anyhow::Result<()> {
    let base = baseline("tls-acl-baseline")?;
    let (m, real) = start("tls-acl", 2)?;
    let max_bid = InputLimits::from_scenario(&m.scenario).max_bid;
    // A second session with agent 1's certificate: mTLS accepts it, so the
    // denial below is zenoh's access control, not the handshake.
    let as_1 = RoguePublisher::connect_as(
        &m.endpoints(),
        &Credentials::Identity(m.key_files(Identity::Agent(1))),
    )?;
    let deadline = Instant::now() + Duration::from_secs(10);
    while as_1.peers()? < m.n() {
        assert!(
            Instant::now() < deadline,
            "agent 1's certificate got links to only {} of {} agents",
            as_1.peers()?,
            m.n()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    // And the read-only observer certificate: it may subscribe, not put.
    let as_observer = RoguePublisher::connect_as(
        &m.endpoints(),
        &Credentials::Identity(m.key_files(Identity::Observer)),
    )?;
    let keys = Keys::new(&m.scenario.mission.name);
    let (mut sent, t0) = (0u64, Instant::now());
    while t0.elapsed() < Duration::from_secs(2) {
        for f in forgeries(&real, max_bid) {
            as_1.put(&keys.state(2), f.encode())?;
            as_1.put(&keys.plan(2), b"[]".to_vec())?;
            as_observer.put(&keys.state(2), f.encode())?;
            sent += 3;
        }
        // The links stay up under the forgeries (the agents exit when done).
        if sent == 9 {
            assert_eq!(as_1.peers()?, m.n(), "links dropped by the first forgeries");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let res = judge(m, &base, sent);
    drop((as_1, as_observer));
    res
}

/// Liveliness tokens are under the access control too: agent 1's
/// certificate cannot declare agent 2's token (a forged `alive/2` would
/// keep a dead agent 2 "present", so its tasks would never be re-auctioned).
/// The receiving side is a session configured exactly as agent 0's
/// (`agent::zenoh_config`: mTLS and the ACL), on agent 0's port; the same
/// rogue session's own token `alive/1` must arrive, so the channel works
/// and the absence of `alive/2` is the access control's doing.
#[test]
fn agent_1s_certificate_cannot_declare_agent_2s_liveliness_token() -> anyhow::Result<()> {
    let m = Mission::start("tls-token", &fixture("rogue.toml"))?;
    let cfg = agent::Args {
        config: m.config.clone(),
        id: 0,
        out: Some(m.out.join("receiver")),
        netem: None,
        keys: Some(m.keys.clone()),
        insecure: false,
        listen: Some(m.endpoints()[0].clone()),
        connect: Vec::new(),
        timeout: 30.0,
        split_after: 8.0,
        linger: 2.0,
        threads: None,
    }
    .into_config()?;
    let keys = Keys::new(&m.scenario.mission.name);
    let seen: Arc<Mutex<BTreeSet<String>>> = Arc::default();
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    let sink = seen.clone();
    let (receiver, subscriber) = rt.block_on(async {
        tokio::time::timeout(LIMIT, async {
            let s = zenoh::open(agent::zenoh_config(&cfg)?)
                .await
                .map_err(|e| anyhow::anyhow!("open: {e}"))?;
            let sub = s
                .liveliness()
                .declare_subscriber(keys.alive_all())
                .callback(move |sample| {
                    if sample.kind() == zenoh::sample::SampleKind::Put {
                        let key = sample.key_expr().as_str().to_string();
                        sink.lock().expect("seen").insert(key);
                    }
                })
                .await
                .map_err(|e| anyhow::anyhow!("liveliness subscriber: {e}"))?;
            anyhow::Ok((s, sub))
        })
        .await
        .map_err(|_| anyhow::anyhow!("receiver did not open within {LIMIT:?}"))?
    })?;
    let as_1 = RoguePublisher::connect_as(
        &m.endpoints()[..1],
        &Credentials::Identity(m.key_files(Identity::Agent(1))),
    )?;
    let own = as_1.declare_token(&keys.alive(1))?;
    let forged = as_1.declare_token(&keys.alive(2))?;
    let has = |k: &str| seen.lock().expect("seen").contains(k);
    let deadline = Instant::now() + Duration::from_secs(10);
    while !has(&keys.alive(1)) {
        assert!(
            Instant::now() < deadline,
            "agent 1's own token did not arrive within 10 s (links: {})",
            as_1.peers()?
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    // The forged token was declared right after the real one, on the same link.
    std::thread::sleep(Duration::from_secs(1));
    let got: Vec<String> = seen.lock().expect("seen").iter().cloned().collect();
    eprintln!("cfst: tls-token: tokens seen by the receiver: {got:?}");
    assert!(
        !has(&keys.alive(2)),
        "a token on alive/2 from agent 1's certificate got through: {got:?}"
    );
    drop((own, forged, as_1));
    rt.block_on(async {
        let _ = tokio::time::timeout(
            LIMIT,
            std::future::IntoFuture::into_future(subscriber.undeclare()),
        )
        .await;
        let _ = tokio::time::timeout(
            LIMIT,
            std::future::IntoFuture::into_future(receiver.close()),
        )
        .await;
    });
    Ok(())
}
