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

/// Wire format version; bumped on any change of [`StateMessage`] or [`PlanBook`].
pub const WIRE_VERSION: u16 = 4;

/// Most points one plan may carry (a polyline of a whole mission).
pub const MAX_PLAN_POINTS: usize = 4096;

/// Largest accepted message (bytes). A 100-agent, 1000-task state is ~30 kB.
pub const MAX_MESSAGE_BYTES: usize = 1 << 20;

/// Longest mission name carried in a message (bytes); longer names are cut
/// at a character boundary (the name only labels errors; the hash decides).
pub const MAX_MISSION_NAME: usize = 64;

/// `name` cut to [`MAX_MISSION_NAME`] bytes at a character boundary.
pub fn short_mission_name(name: &str) -> String {
    let mut end = name.len().min(MAX_MISSION_NAME);
    while !name.is_char_boundary(end) {
        end -= 1;
    }
    name[..end].to_string()
}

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
    /// Its plan book's digest then ([`PlanBook::digest`]; 0 without
    /// deconfliction): agreement needs the same plans everywhere too.
    pub plans: u64,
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

/// One run of one agent process: two processes publishing with the same
/// id differ here (docs/DESIGN.md §6, "Two processes with one id").
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize,
)]
pub struct Incarnation {
    /// Unix time (ms) when the process started: the older process keeps the id.
    pub start_ms: u64,
    /// Random per process (ties of `start_ms`, and a process's own messages
    /// told from another's).
    pub nonce: u64,
}

impl Incarnation {
    /// A fresh incarnation starting at `start_ms`, its nonce drawn from the
    /// OS-seeded hasher, the process id and the time (deliberately not
    /// seeded: it must differ between processes).
    pub fn fresh(start_ms: u64) -> Incarnation {
        use std::hash::{BuildHasher, Hasher};
        let mut h = std::collections::hash_map::RandomState::new().build_hasher();
        h.write_u32(std::process::id());
        h.write_u64(start_ms);
        let t = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64);
        h.write_u64(t);
        Incarnation {
            start_ms,
            nonce: h.finish(),
        }
    }
}

impl std::fmt::Display for Incarnation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}-{:016x}", self.start_ms, self.nonce)
    }
}

/// The consensus message published on `cbba/<mission>/state/<id>`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StateMessage {
    /// [`WIRE_VERSION`].
    pub version: u16,
    /// `Scenario::mission_hash()` of the sender's scenario: the digest of
    /// the whole loaded scenario, so another version of it is caught too.
    pub mission_hash: u64,
    /// The sender's `[mission] name` (at most [`MAX_MISSION_NAME`] bytes),
    /// to name it in the error when `mission_hash` is not ours.
    pub mission: String,
    /// The sending process's incarnation.
    pub incarnation: Incarnation,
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
    /// [`PlanBook::digest`] of the sender's plan book (0 without deconfliction).
    pub plans: u64,
}

/// One agent's committed trajectory as a space-time polyline: (x, y, z, t)
/// points, t non-decreasing, position linear in t between them, from t = 0
/// (waiting at its start) to the horizon (hovering after its last task).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanEntry {
    /// Whose plan.
    pub agent: usize,
    /// Its owner's message counter when the plan was made (follows the
    /// owner's unix ms): of two entries for one agent the higher is newer.
    pub version: u64,
    /// The polyline.
    pub points: Vec<[f64; 4]>,
}

/// What an agent publishes on `cbba/<mission>/plan/<id>`: the latest plan
/// it knows of every agent (its own included), so plans reach agents that
/// are not neighbours of their owner, as gossip does
/// (docs/deconfliction.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanBook {
    /// [`WIRE_VERSION`].
    pub version: u16,
    /// The sender's scenario digest, as in [`StateMessage`].
    pub mission_hash: u64,
    /// Who sent it (must match the key).
    pub sender: usize,
    /// At most one entry per agent, in increasing agent order.
    pub entries: Vec<PlanEntry>,
}

impl PlanBook {
    /// FNV-1a over every entry's (agent, version): two books with the same
    /// digest hold the same plans.
    pub fn digest_of<'a>(entries: impl Iterator<Item = &'a PlanEntry>) -> u64 {
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for e in entries {
            for x in [e.agent as u64, e.version] {
                for b in x.to_le_bytes() {
                    h ^= b as u64;
                    h = h.wrapping_mul(0x0000_0100_0000_01b3);
                }
            }
        }
        h
    }

    /// This book's digest.
    pub fn digest(&self) -> u64 {
        Self::digest_of(self.entries.iter())
    }

    /// bincode bytes.
    pub fn encode(&self) -> Vec<u8> {
        bincode::serde::encode_to_vec(self, bincode_config()).unwrap_or_default()
    }

    /// Decodes and validates a book received on the key of agent `key_id`.
    pub fn decode(
        bytes: &[u8],
        key_id: usize,
        mission_hash: u64,
        n_agents: usize,
        horizon: f64,
    ) -> Result<PlanBook, Reject> {
        let book: PlanBook = decode_whole(bytes)?;
        book.validate(key_id, mission_hash, n_agents, horizon)?;
        Ok(book)
    }

    /// The checks of [`PlanBook::decode`] after decoding.
    pub fn validate(
        &self,
        key_id: usize,
        mission_hash: u64,
        n_agents: usize,
        horizon: f64,
    ) -> Result<(), Reject> {
        if self.version != WIRE_VERSION {
            return Err(Reject::Version(self.version));
        }
        if self.mission_hash != mission_hash {
            return Err(Reject::Mission {
                hash: self.mission_hash,
                mission: String::new(),
            });
        }
        if self.sender != key_id {
            return Err(Reject::Impostor {
                claimed: self.sender,
                key: key_id,
            });
        }
        let bad = |m: String| Err(Reject::Plan(m));
        let mut prev: Option<usize> = None;
        for e in &self.entries {
            if e.agent >= n_agents || prev.is_some_and(|p| e.agent <= p) {
                return bad(format!("entry for agent {} out of range or order", e.agent));
            }
            prev = Some(e.agent);
            if e.points.is_empty() || e.points.len() > MAX_PLAN_POINTS {
                return bad(format!("agent {}: {} points", e.agent, e.points.len()));
            }
            let mut t_prev = 0.0;
            for p in &e.points {
                if !p.iter().all(|x| x.is_finite()) {
                    return bad(format!("agent {}: a point is not finite", e.agent));
                }
                if p[3] < t_prev || p[3] < 0.0 || p[3] > horizon + 1e-6 {
                    return bad(format!(
                        "agent {}: time {} out of order or outside [0, {horizon}]",
                        e.agent, p[3]
                    ));
                }
                t_prev = p[3];
            }
        }
        Ok(())
    }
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
    #[error("mission `{mission}` with scenario digest {hash:016x} is another mission's or another version of the scenario")]
    Mission { hash: u64, mission: String },
    #[error("mission name of {0} bytes is above {MAX_MISSION_NAME}")]
    MissionName(usize),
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
    #[error("plan book: {0}")]
    Plan(String),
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
    pub fn plan_all(&self) -> String {
        format!("cbba/{}/plan/*", self.mission)
    }
    pub fn alive_all(&self) -> String {
        format!("cbba/{}/alive/*", self.mission)
    }

    /// `cbba/*/alive/*`: every mission's liveliness tokens, so an agent
    /// sees peers of another mission it is connected to.
    pub fn alive_any() -> &'static str {
        "cbba/*/alive/*"
    }

    /// (mission, id) of any mission's liveliness key `cbba/<mission>/alive/<id>`.
    pub fn parse_alive(key: &str) -> Option<(String, usize)> {
        let rest = key.strip_prefix("cbba/")?;
        let (mission, _) = rest.split_once("/alive/")?;
        if mission.is_empty() || mission.contains('/') {
            return None;
        }
        Some((mission.to_string(), Keys::new(mission).id_of("alive", key)?))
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

/// bincode of one `T` filling `bytes` exactly, within [`MAX_MESSAGE_BYTES`].
fn decode_whole<T: serde::de::DeserializeOwned>(bytes: &[u8]) -> Result<T, Reject> {
    if bytes.len() > MAX_MESSAGE_BYTES {
        return Err(Reject::TooLarge(bytes.len()));
    }
    let (value, used): (T, usize) = bincode::serde::decode_from_slice(bytes, bincode_config())
        .map_err(|e| Reject::Decode(e.to_string()))?;
    if used != bytes.len() {
        return Err(Reject::Decode(format!(
            "{} trailing bytes",
            bytes.len() - used
        )));
    }
    Ok(value)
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
        let msg: StateMessage = decode_whole(bytes)?;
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
            g.plans = self.plans;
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
        if self.mission.len() > MAX_MISSION_NAME {
            return Err(Reject::MissionName(self.mission.len()));
        }
        if self.mission_hash != mission_hash {
            return Err(Reject::Mission {
                hash: self.mission_hash,
                mission: self.mission.clone(),
            });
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
        assert_eq!(
            Keys::parse_alive(&k.alive(3)),
            Some(("paper_exp_2_".to_string(), 3))
        );
        assert_eq!(
            Keys::parse_alive("cbba/other/alive/12"),
            Some(("other".into(), 12))
        );
        assert_eq!(Keys::parse_alive("cbba/other/state/12"), None);
        assert_eq!(Keys::parse_alive("cbba/a/b/alive/1"), None);
        assert_eq!(Keys::parse_alive("cbba//alive/1"), None);
        assert_eq!(Keys::parse_alive("cbba/x/alive/1x"), None);
    }

    #[test]
    fn mission_names_are_cut_at_a_character_boundary() {
        assert_eq!(short_mission_name("abc"), "abc");
        let long = "é".repeat(40); // 80 bytes
        let cut = short_mission_name(&long);
        assert!(cut.len() <= MAX_MISSION_NAME && long.starts_with(&cut));
    }

    #[test]
    fn incarnations_differ_between_draws_and_order_by_start() {
        let a = Incarnation::fresh(5);
        let b = Incarnation::fresh(5);
        assert_ne!(a.nonce, b.nonce);
        assert!(Incarnation::fresh(4) < a);
        assert!(a.to_string().starts_with("5-"));
    }
}
