//! A rogue zenoh session (not an agent) publishes junk on the agents'
//! state key expressions while they auction: garbage bytes, truncated and
//! oversized messages, another mission's hash, a wrong wire version, NaN
//! bids, impostor sender ids, keys without a valid id. The agents survive,
//! count the rejects and reach the same outcome as without the rogue.
//! Over plain TCP (`--insecure`): this is the decoder's hardening, which
//! holds whatever the transport; over mTLS the rogue could not connect.

use super::common::*;
use agent::{Gossip, Keys, Reject, StateMessage, MAX_MESSAGE_BYTES, WIRE_VERSION};
use cbba::CbbaMessage;
use std::time::{Duration, Instant};

/// A message of `sender` that passes every check (the variants each break one).
fn well_formed(m: &Mission, sender: usize) -> StateMessage {
    let (n, t) = (m.n(), m.scenario.tasks.len());
    let mut s = vec![0; n];
    s[sender] = 1;
    let cbba = CbbaMessage {
        sender,
        counter: 1,
        y: vec![0.0; t],
        z: vec![None; t],
        s,
    };
    let digest = cbba.digest();
    let mut gossip = vec![Gossip::default(); n];
    gossip[sender] = Gossip {
        counter: 1,
        digest,
        converged: false,
        done: false,
        plans: 0,
    };
    StateMessage {
        version: WIRE_VERSION,
        mission_hash: m.scenario.mission_hash(),
        mission: m.scenario.mission.name.clone(),
        incarnation: Default::default(),
        cbba,
        digest,
        gossip,
        bidding: false,
        plans: 0,
    }
}

/// (key id, payload, what it is) for every junk message aimed at agent key `k`.
fn junk(m: &Mission, k: usize) -> Vec<(usize, Vec<u8>, &'static str)> {
    let n = m.n();
    let other = (k + 1) % n;
    let mut lcg: u64 = 0x9e37_79b9_7f4a_7c15 ^ k as u64;
    let garbage: Vec<u8> = (0..97)
        .map(|_| {
            lcg = lcg
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (lcg >> 56) as u8
        })
        .collect();
    let good = well_formed(m, k).encode();
    let mut foreign = well_formed(m, k);
    foreign.mission_hash ^= 0x5a5a;
    let mut version = well_formed(m, k);
    version.version = WIRE_VERSION + 1;
    let mut nan = well_formed(m, k);
    nan.cbba.y[0] = f64::NAN;
    nan.cbba.z[0] = Some(k);
    nan.digest = nan.cbba.digest();
    nan.gossip[k].digest = nan.digest;
    let impostor = well_formed(m, other).encode();
    vec![
        (k, garbage, "garbage"),
        (k, Vec::new(), "empty"),
        (k, good[..good.len() / 2].to_vec(), "truncated"),
        (k, vec![0u8; MAX_MESSAGE_BYTES + 1], "oversized"),
        (k, foreign.encode(), "other mission"),
        (k, version.encode(), "wire version"),
        (k, nan.encode(), "NaN bid"),
        (k, impostor, "impostor"),
    ]
}

#[test]
fn junk_is_really_rejected_by_the_agents_decoder() -> anyhow::Result<()> {
    // Self-check of the junk (no processes): the base passes, each variant fails.
    let m = Mission::start("rogue-selfcheck", &fixture("rogue.toml"))?;
    let (hash, n, t) = (m.scenario.mission_hash(), m.n(), m.scenario.tasks.len());
    assert!(StateMessage::decode(&well_formed(&m, 2).encode(), 2, hash, n, t).is_ok());
    for (key, bytes, what) in junk(&m, 2) {
        let e = StateMessage::decode(&bytes, key, hash, n, t)
            .expect_err(&format!("{what} was accepted"));
        let expected = match what {
            "other mission" => matches!(e, Reject::Mission { .. }),
            "wire version" => matches!(e, Reject::Version(_)),
            "NaN bid" => matches!(e, Reject::Invalid(_)),
            "impostor" => matches!(e, Reject::Impostor { .. }),
            "oversized" => matches!(e, Reject::TooLarge(_)),
            _ => matches!(e, Reject::Decode(_)),
        };
        assert!(expected, "{what}: rejected for another reason: {e}");
    }
    Ok(())
}

#[test]
fn rogue_publisher_is_survived_and_changes_nothing() -> anyhow::Result<()> {
    // Baseline without the rogue.
    let (_b, base) = run("rogue-baseline", &fixture("rogue.toml"), &["--insecure"])?;
    assert_team(&_b.scenario, &base, true);
    drop(_b);

    let mut m = Mission::start("rogue", &fixture("rogue.toml"))?;
    m.insecure = true;
    m.spawn_all()?;
    let obs = m.observer()?;
    assert!(
        obs.wait_until(Duration::from_secs(10), |l| l.iter().all(Option::is_some)),
        "not every agent was heard on the wire within 10 s"
    );
    drop(obs);
    let rogue = RoguePublisher::connect(&m.endpoints())?;
    let keys = Keys::new(&m.scenario.mission.name);
    let mut sent = 0u64;
    let t0 = Instant::now();
    // quiet_ms is 2.5 s: publish for 2 s, well inside the auction.
    while t0.elapsed() < Duration::from_secs(2) {
        for k in 0..m.n() {
            for (key, bytes, _) in junk(&m, k) {
                rogue.put(&keys.state(key), bytes)?;
                sent += 1;
            }
        }
        let bad = format!("cbba/{}/state/", keys.mission);
        rogue.put(&format!("{bad}999"), vec![1, 2, 3])?;
        rogue.put(&format!("{bad}abc"), vec![1, 2, 3])?;
        sent += 2;
        std::thread::sleep(Duration::from_millis(100));
    }
    let exits = m.wait_all(LIMIT)?;
    drop(rogue);
    for e in &exits {
        assert_eq!(
            e.code,
            Some(0),
            "agent {} did not survive: {}",
            e.id,
            e.stderr
        );
    }
    let r = m.results(&(0..m.n()).collect::<Vec<_>>())?;
    describe(&m, &r);
    eprintln!("cfst: rogue sent {sent} junk messages");
    assert_team(&m.scenario, &r, true);
    for a in &r {
        assert!(
            a.counters.messages_rejected >= 10,
            "agent {} counted only {} rejects",
            a.id,
            a.counters.messages_rejected
        );
    }
    assert_eq!(
        assignment(&r[0]),
        assignment(&base[0]),
        "the rogue changed the assignment"
    );
    assert_eq!(r[0].digest, base[0].digest, "the rogue changed the outcome");
    Ok(())
}
