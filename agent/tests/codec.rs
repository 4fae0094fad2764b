//! The state-message codec: good messages round-trip, everything else is a
//! `Reject` (never a panic).

use agent::{Gossip, Reject, StateMessage, MAX_MESSAGE_BYTES, WIRE_VERSION};
use cbba::CbbaMessage;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const HASH: u64 = 0xdead_beef_0123_4567;
const N: usize = 3;
const M: usize = 4;

fn good() -> StateMessage {
    let cbba = CbbaMessage {
        sender: 1,
        counter: 1_765_000_000_123,
        y: vec![0.0, 42.5, 17.25, 0.0],
        z: vec![None, Some(1), Some(2), None],
        s: vec![5, 1_765_000_000_123, 9],
    };
    let digest = cbba.digest();
    let mut gossip = vec![Gossip::default(); N];
    gossip[1] = Gossip {
        counter: cbba.counter,
        digest,
        converged: true,
        done: false,
        plans: 0,
    };
    gossip[2] = Gossip {
        counter: 9,
        digest: 77,
        converged: false,
        done: false,
        plans: 0,
    };
    StateMessage {
        version: WIRE_VERSION,
        mission_hash: HASH,
        mission: "codec".into(),
        incarnation: Default::default(),
        cbba,
        digest,
        gossip,
        bidding: false,
        plans: 0,
    }
}

fn decode(bytes: &[u8], key: usize) -> Result<StateMessage, Reject> {
    StateMessage::decode(bytes, key, HASH, N, M)
}

#[test]
fn good_message_round_trips() {
    let m = good();
    let bytes = m.encode();
    assert!(bytes.len() < 200, "{} bytes", bytes.len());
    assert_eq!(decode(&bytes, 1), Ok(m));
}

#[test]
fn foreign_mission_impostor_and_version_are_rejected() {
    let bytes = good().encode();
    assert!(matches!(
        StateMessage::decode(&bytes, 1, HASH ^ 1, N, M),
        Err(Reject::Mission { .. })
    ));
    assert_eq!(
        decode(&bytes, 2),
        Err(Reject::Impostor { claimed: 1, key: 2 })
    );
    let mut m = good();
    m.version = WIRE_VERSION + 1;
    assert_eq!(
        decode(&m.encode(), 1),
        Err(Reject::Version(WIRE_VERSION + 1))
    );
}

#[test]
fn invalid_contents_are_rejected() {
    let mut m = good();
    m.cbba.y[1] = f64::NAN;
    assert!(matches!(decode(&m.encode(), 1), Err(Reject::Invalid(_))));

    let mut m = good();
    m.cbba.z[0] = Some(7);
    m.cbba.y[0] = 1.0;
    m.digest = m.cbba.digest();
    m.gossip[1].digest = m.digest;
    assert!(matches!(decode(&m.encode(), 1), Err(Reject::Invalid(_))));

    let mut m = good();
    m.cbba.y.push(0.0);
    m.cbba.z.push(None);
    assert!(matches!(decode(&m.encode(), 1), Err(Reject::Invalid(_))));

    let mut m = good();
    m.digest ^= 1;
    assert!(matches!(decode(&m.encode(), 1), Err(Reject::Digest { .. })));

    let mut m = good();
    m.gossip.pop();
    assert_eq!(
        decode(&m.encode(), 1),
        Err(Reject::Gossip {
            got: N - 1,
            expected: N
        })
    );

    let mut m = good();
    m.gossip[1].counter -= 1;
    assert_eq!(decode(&m.encode(), 1), Err(Reject::OwnGossip));
}

#[test]
fn garbage_truncation_and_oversize_are_rejected_without_panic() {
    let bytes = good().encode();
    for cut in 0..bytes.len() {
        assert!(
            matches!(decode(&bytes[..cut], 1), Err(Reject::Decode(_))),
            "truncated at {cut}"
        );
    }
    let mut trailing = bytes.clone();
    trailing.push(0);
    assert!(matches!(decode(&trailing, 1), Err(Reject::Decode(_))));

    assert!(matches!(
        decode(&vec![0u8; MAX_MESSAGE_BYTES + 1], 1),
        Err(Reject::TooLarge(_))
    ));
    // A length prefix claiming a huge vector must not allocate it.
    let mut huge = bytes[..12].to_vec();
    huge.extend_from_slice(&[0xfd, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0x7f]);
    assert!(decode(&huge, 1).is_err());

    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut accepted = 0;
    for _ in 0..20_000 {
        let len = rng.gen_range(0..300);
        let mut b: Vec<u8> = (0..len).map(|_| rng.gen()).collect();
        if rng.gen_bool(0.5) && !b.is_empty() {
            // Mutate a good message instead of pure noise.
            b = bytes.clone();
            let i = rng.gen_range(0..b.len());
            b[i] = rng.gen();
        }
        if decode(&b, 1).is_ok() {
            accepted += 1;
        }
    }
    // Flipping a byte of a bid or a gossip field of our own message can
    // still be a valid message; noise never is.
    assert!(accepted < 2_000, "{accepted} random inputs accepted");
}
