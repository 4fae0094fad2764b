//! Messages on the wire: key expressions, the state message, its codec and
//! validation.
//!
//! A state message is bincode 2 (standard config: little endian, varints)
//! of [`StateMessage`], decoded with a size limit of [`MAX_MESSAGE_BYTES`].
//! Anything that does not decode, carries another version or mission hash,
//! claims a sender other than the id in its key expression, or fails
//! [`cbba::CbbaMessage::validate`] is a [`Reject`]: counted and dropped.

use cbba::CbbaMessage;
use serde::{Deserialize, Serialize};

/// Wire format version; bumped on any change of [`StateMessage`].
pub const WIRE_VERSION: u16 = 2;

/// Largest accepted message (bytes). A 100-agent, 1000-task state is ~30 kB.
pub const MAX_MESSAGE_BYTES: usize = 1 << 20;

/// One agent's latest self-report, as known to the sender of a message
/// (directly or relayed). Freshness is the reporter's own counter.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Gossip {
    /// The reporter's message counter when it made this report (0: nothing known).
    pub counter: u64,
    /// Its (y, z) digest then.
    pub digest: u64,
    /// Its state had been quiet and its neighbours agreed.
    pub converged: bool,
    /// It knew every agent converged on `digest` and is finishing.
    pub done: bool,
}

impl Gossip {
    /// Keeps the fresher of two reports about the same agent.
    pub fn merge(&mut self, other: &Gossip) -> bool {
        if other.counter > self.counter {
            *self = *other;
            true
        } else {
            false
        }
    }
}

/// The consensus message published on `cbba/<mission>/state/<id>`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StateMessage {
    /// [`WIRE_VERSION`].
    pub version: u16,
    /// `Scenario::mission_hash()` of the sender's scenario.
    pub mission_hash: u64,
    /// Sender, counter, y, z, s.
    pub cbba: CbbaMessage,
    /// `cbba::digest_of(y, z)`, checked on receipt.
    pub digest: u64,
    /// The sender's view of every agent's report, indexed by agent id; the
    /// sender's own entry is its report in this message.
    pub gossip: Vec<Gossip>,
    /// The sender is building its bundle (or about to): its (y, z) may
    /// still change, so nobody counts it as converged. Agents publish from
    /// their first moment with this set, so a slow planner is still heard.
    pub bidding: bool,
}

/// Why a received message was dropped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Reject {
    #[error("key expression `{0}` is not cbba/<mission>/state/<id>")]
    Key(String),
    #[error("{0} bytes is above the limit of {MAX_MESSAGE_BYTES}")]
    TooLarge(usize),
    #[error("undecodable: {0}")]
    Decode(String),
    #[error("wire version {0}, expected {WIRE_VERSION}")]
    Version(u16),
    #[error("mission hash {0:016x} is another mission's")]
    Mission(u64),
    #[error("sender {claimed} published on the key of agent {key}")]
    Impostor { claimed: usize, key: usize },
    #[error("invalid: {0}")]
    Invalid(#[from] cbba::Invalid),
    #[error("digest {got:016x} does not match (y, z) ({want:016x})")]
    Digest { got: u64, want: u64 },
    #[error("gossip has {got} entries, expected {expected}")]
    Gossip { got: usize, expected: usize },
    #[error("own gossip entry does not match the message")]
    OwnGossip,
    #[error("{field} of agent {agent} is {counter}, above the receiver's clock + slack ({limit})")]
    AheadOfClock {
        field: &'static str,
        agent: usize,
        counter: u64,
        limit: u64,
    },
    #[error("bid {bid} on task {task} is above the largest the scenario permits ({max})")]
    BidTooHigh { task: usize, bid: f64, max: f64 },
}

/// Key expressions of one mission.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Keys {
    /// The mission name made safe for key expressions.
    pub mission: String,
}

impl Keys {
    /// Characters outside `[A-Za-z0-9_.-]` become `_` (zenoh reserves
    /// `*`, `$`, `#`, `?`, `/`).
    pub fn new(mission_name: &str) -> Keys {
        let mission: String = mission_name
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || "_.-".contains(c) {
                    c
                } else {
                    '_'
                }
            })
            .collect();
        Keys {
            mission: if mission.is_empty() {
                "_".into()
            } else {
                mission
            },
        }
    }
    pub fn state(&self, id: usize) -> String {
        format!("cbba/{}/state/{id}", self.mission)
    }
    pub fn plan(&self, id: usize) -> String {
        format!("cbba/{}/plan/{id}", self.mission)
    }
    pub fn alive(&self, id: usize) -> String {
        format!("cbba/{}/alive/{id}", self.mission)
    }
    pub fn state_all(&self) -> String {
        format!("cbba/{}/state/*", self.mission)
    }
    pub fn alive_all(&self) -> String {
        format!("cbba/{}/alive/*", self.mission)
    }

    /// The agent id at the end of one of this mission's keys of `kind`
    /// (`state`, `alive`, `plan`).
    pub fn id_of(&self, kind: &str, key: &str) -> Option<usize> {
        let rest = key
            .strip_prefix("cbba/")?
            .strip_prefix(self.mission.as_str())?
            .strip_prefix('/')?
            .strip_prefix(kind)?
            .strip_prefix('/')?;
        if rest.is_empty() || rest.len() > 6 || !rest.bytes().all(|b| b.is_ascii_digit()) {
            return None;
        }
        rest.parse().ok()
    }
}

fn bincode_config() -> impl bincode::config::Config {
    bincode::config::standard().with_limit::<MAX_MESSAGE_BYTES>()
}

impl StateMessage {
    /// bincode bytes.
    pub fn encode(&self) -> Vec<u8> {
        // Encoding plain data into a Vec cannot fail below the limit.
        bincode::serde::encode_to_vec(self, bincode_config()).unwrap_or_default()
    }

    /// Decodes and validates a message received on the key of agent `key_id`.
    pub fn decode(
        bytes: &[u8],
        key_id: usize,
        mission_hash: u64,
        n_agents: usize,
        n_tasks: usize,
    ) -> Result<StateMessage, Reject> {
        if bytes.len() > MAX_MESSAGE_BYTES {
            return Err(Reject::TooLarge(bytes.len()));
        }
        let (msg, used): (StateMessage, usize) =
            bincode::serde::decode_from_slice(bytes, bincode_config())
                .map_err(|e| Reject::Decode(e.to_string()))?;
        if used != bytes.len() {
            return Err(Reject::Decode(format!(
                "{} trailing bytes",
                bytes.len() - used
            )));
        }
        msg.validate(key_id, mission_hash, n_agents, n_tasks)?;
        Ok(msg)
    }

    /// Makes the sender's stamp, the digest and the sender's own gossip
    /// entry consistent with `cbba` after an edit (tests and tools that
    /// craft messages; a forger can do the same, which is why
    /// [`crate::InputLimits`] bounds what such a message may claim).
    pub fn sealed(mut self) -> StateMessage {
        let k = self.cbba.sender;
        if let Some(s) = self.cbba.s.get_mut(k) {
            *s = self.cbba.counter;
        }
        self.digest = self.cbba.digest();
        if let Some(g) = self.gossip.get_mut(k) {
            g.counter = self.cbba.counter;
            g.digest = self.digest;
        }
        self
    }

    /// The checks of [`StateMessage::decode`] after decoding.
    pub fn validate(
        &self,
        key_id: usize,
        mission_hash: u64,
        n_agents: usize,
        n_tasks: usize,
    ) -> Result<(), Reject> {
        if self.version != WIRE_VERSION {
            return Err(Reject::Version(self.version));
        }
        if self.mission_hash != mission_hash {
            return Err(Reject::Mission(self.mission_hash));
        }
        if self.cbba.sender != key_id {
            return Err(Reject::Impostor {
                claimed: self.cbba.sender,
                key: key_id,
            });
        }
        self.cbba.validate(n_agents, n_tasks)?;
        let want = self.cbba.digest();
        if self.digest != want {
            return Err(Reject::Digest {
                got: self.digest,
                want,
            });
        }
        if self.gossip.len() != n_agents {
            return Err(Reject::Gossip {
                got: self.gossip.len(),
                expected: n_agents,
            });
        }
        let own = &self.gossip[key_id];
        if own.counter != self.cbba.counter || own.digest != self.digest {
            return Err(Reject::OwnGossip);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_round_trip_and_refuse_others() {
        let k = Keys::new("paper exp/2*");
        assert_eq!(k.mission, "paper_exp_2_");
        assert_eq!(k.id_of("state", &k.state(12)), Some(12));
        assert_eq!(k.id_of("alive", &k.alive(0)), Some(0));
        assert_eq!(k.id_of("state", &k.alive(0)), None);
        assert_eq!(k.id_of("state", "cbba/other/state/1"), None);
        assert_eq!(k.id_of("state", "cbba/paper_exp_2_/state/x"), None);
        assert_eq!(k.id_of("state", "cbba/paper_exp_2_/state/"), None);
        assert_eq!(k.id_of("state", "cbba/paper_exp_2_/state/1/2"), None);
    }
}
