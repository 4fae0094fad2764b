//! The agent's decisions as a pure state machine (docs/DESIGN.md §6), in the
//! style of raft-rs's `RawNode`: no sockets, threads, clocks or files.
//! The driver ([`crate::run`]) feeds it events with the time they happened
//! ([`Node::step`], [`Node::tick`]) and carries out the [`Action`]s it
//! returns: publish a message, start or abandon a bundle build, finish.
//!
//! ```text
//! start            → Publish(empty, bidding) + Build
//! State(msg)       → consensus → [Abandon stale build] → Build → Publish if changed
//! Built(agent)     → adopt (replaying what arrived meanwhile) → Publish
//! Alive(k, false)  → finished | dead (re-auction) | unreachable
//! Alive(k, true)   → restarted peer rejoins
//! OwnKey(msg)      → replay: dropped | a second process with our id: the younger → Finish(DuplicateId)
//! ForeignAlive     → evidence of another mission (as a message with another digest)
//! tick             → WrongMission if only other missions heard for mismatch_grace;
//!                    unreachable after split_after of silence; converged; done; linger → Finish
//!                    (back from a stall of `stall` and no peer heard since: release all, Split)
//! ```
//!
//! **Identity** (docs/DESIGN.md §6): every message carries the sender's
//! incarnation; of a peer's incarnations the node follows the first heard
//! and counts and drops the others' messages until the followed one's
//! token went or it has been silent for `takeover`.
//!
//! **Builds run elsewhere.** A [`Action::Build`] carries a copy of the CBBA
//! state; the driver plans on it in a worker and hands the result back as
//! [`Event::Built`]. Meanwhile the node stays authoritative: every message
//! and liveliness change is applied to its own state at once, and kept.
//! If one of them changes (y, z, bundle), the build in flight is stale:
//! [`Action::Abandon`] (the worker stops at its next leg) and, once it is
//! back, a new build from the current state. Otherwise the built state is
//! adopted and what arrived meanwhile is replayed on it, exactly as if the
//! messages had come right after the build; so published bids always have
//! every message heard applied (consensus), and a bundle is chosen on a
//! state older than the last message only in one case: after
//! `max_abandoned_in_a_row` abandoned builds the next one is adopted even
//! if stale (with the replay, which releases what it lost), since an agent
//! whose builds outlast the gaps between its peers' changes would
//! otherwise never bid.
//!
//! **Converged**: not bidding, (y, z, bundle) unchanged for `quiet`, and
//! the latest message of every live, reachable, unfinished neighbour
//! carries our digest and is not bidding. **Done**: converged, and gossip
//! shows every agent that is not dead or unreachable converged on our
//! digest. It then lingers (at most `linger`) until every such agent
//! reports done, so peers learn the outcome, and finishes.
//!
//! **Membership**: a peer whose token vanishes after it reported
//! agreement with us has *finished*; otherwise it is *dead* and its tasks
//! are re-auctioned. A token that vanishes while the peer was unheard
//! (never, or for `split_after / 2`) means *unreachable*: the far side of
//! a partition finishing. A token that comes back, or a message counted
//! above the time the token went (counters follow unix milliseconds), is
//! a *restart*: a new incarnation, or the same process back after a lease
//! expiry or link flap; either way it is alive again. A peer unheard, directly or by gossip, for `split_after`
//! (counted from the start for a peer never heard) is *unreachable*:
//! treated as dead for the auction, status `Split`. Hearing it undoes that.
//! Silence decides, not slowness: a planning agent still publishes.

use crate::guard::InputLimits;
use crate::wire::{
    short_mission_name, Gossip, Incarnation, PlanBook, PlanEntry, Reject, StateMessage,
    WIRE_VERSION,
};
use cbba::{CbbaAgent, CbbaMessage};
use cbba_results::AgentStatus;
use std::collections::BTreeSet;
use std::time::{Duration, Instant};
use tracing::{debug, info, warn};

/// What the node needs to know about the mission and its timers.
#[derive(Debug, Clone)]
pub struct NodeConfig {
    /// This agent's id.
    pub me: usize,
    /// Number of agents in the scenario.
    pub n: usize,
    /// Number of tasks (for message validation).
    pub n_tasks: usize,
    /// `Scenario::mission_hash()`: messages of other missions are rejected.
    pub mission_hash: u64,
    /// `neighbours[k]`: messages from agent k count (the topology).
    pub neighbours: Vec<bool>,
    /// Quiet period before converged (`comms.quiet_ms`, default 1 s).
    pub quiet: Duration,
    /// Silence after which a live peer is unreachable (`--split-after`, default 8 s).
    pub split_after: Duration,
    /// Longest wait after agreement for peers to learn it (`--linger`, default 2 s).
    pub linger: Duration,
    /// Bounds on counters and bids beyond the codec's checks (issue 13).
    pub limits: InputLimits,
    /// Stale builds abandoned in a row after which the next stale one is
    /// adopted (with what came meanwhile replayed on it) instead: without
    /// this bound an agent whose builds outlast the gaps between its peers'
    /// changes never finishes one. Default [`MAX_ABANDONED_IN_A_ROW`].
    pub max_abandoned_in_a_row: u32,
    /// `[mission] name` (for the messages and the errors).
    pub mission: String,
    /// This process's incarnation (the driver draws it; default zero).
    pub incarnation: Incarnation,
    /// Silence of the incarnation a peer's messages come from after which
    /// another incarnation of that id is followed instead (a restart whose
    /// token came before the old one went). Default `split_after / 4`.
    pub takeover: Duration,
    /// How long peers of another mission or scenario, with no peer of this
    /// one heard, are tolerated before the node stops `WrongMission`.
    /// Default `split_after / 4`.
    pub mismatch_grace: Duration,
    /// A gap this long between two inputs means the process itself was
    /// away (SIGSTOP, a paused VM): peers had reason to write it off and
    /// take its tasks. Default `split_after / 2`.
    pub stall: Duration,
    /// Exchange plan books and plan around the higher-priority agents'
    /// trajectories (`planner.deconflict`, docs/deconfliction.md).
    pub deconflict: bool,
    /// The scenario horizon (plan points must lie in [0, horizon]).
    pub horizon: f64,
    /// Shortest gap between two plan-book publications (the heartbeat): a
    /// book is up to ~100 points per agent, so changes are batched.
    pub plan_gap: Duration,
    /// The book is re-published at least this often even when unchanged
    /// (a lost book would stall agreement). Default `quiet / 2`.
    pub plan_refresh: Duration,
}

/// Default of [`NodeConfig::max_abandoned_in_a_row`]. Lower values adopt
/// bundles chosen on old news, which makes churn; agents of small teams
/// abandon at most 4 builds in all, so 4 leaves them as they were.
pub const MAX_ABANDONED_IN_A_ROW: u32 = 4;

impl NodeConfig {
    /// The node's settings for agent `me` of `scenario`.
    pub fn from_scenario(
        scenario: &scenario::Scenario,
        me: usize,
        split_after: Duration,
        linger: Duration,
    ) -> NodeConfig {
        let n = scenario.agents.len();
        NodeConfig {
            me,
            n,
            n_tasks: scenario.tasks.len(),
            mission_hash: scenario.mission_hash(),
            neighbours: (0..n).map(|k| k != me && scenario.linked(me, k)).collect(),
            quiet: Duration::from_millis(scenario.comms.quiet_ms),
            split_after,
            linger,
            limits: InputLimits::from_scenario(scenario),
            max_abandoned_in_a_row: MAX_ABANDONED_IN_A_ROW,
            mission: short_mission_name(&scenario.mission.name),
            incarnation: Incarnation::default(),
            takeover: split_after / 4,
            mismatch_grace: split_after / 4,
            stall: split_after / 2,
            deconflict: scenario.planner.deconflict,
            horizon: scenario.mission.horizon,
            plan_gap: Duration::from_millis(scenario.comms.heartbeat_ms.max(1)),
            plan_refresh: Duration::from_millis(scenario.comms.quiet_ms / 2)
                .max(Duration::from_millis(100)),
        }
    }

    /// Checks ids and durations.
    pub fn validate(&self) -> Result<(), String> {
        if self.me >= self.n {
            return Err(format!("agent id {} of {} agents", self.me, self.n));
        }
        if self.neighbours.len() != self.n {
            return Err(format!(
                "{} neighbour flags for {} agents",
                self.neighbours.len(),
                self.n
            ));
        }
        if [
            self.split_after,
            self.takeover,
            self.mismatch_grace,
            self.stall,
        ]
        .iter()
        .any(Duration::is_zero)
        {
            return Err("split_after, takeover, mismatch_grace and stall must be positive".into());
        }
        self.limits.validate()
    }
}

/// Something that happened, for [`Node::step`].
#[derive(Debug, Clone)]
pub enum Event {
    /// A state message from agent `src` (after netem), still encoded.
    State { src: usize, bytes: Vec<u8> },
    /// Agent `id`'s liveliness token appeared (`present`) or vanished.
    Alive { id: usize, present: bool },
    /// A state message on our own key from another session: a second
    /// process with our id, or a replay of one of ours.
    OwnKey { bytes: Vec<u8> },
    /// A liveliness token of agent `id` of another mission (key
    /// `cbba/<mission>/alive/<id>`) on the network we joined.
    ForeignAlive { mission: String, id: usize },
    /// The build `gen` ended: the built state, or `None` when the worker
    /// abandoned it, and the built path's committed trajectory as a
    /// space-time polyline (the own entry of the plan book).
    Built {
        gen: u64,
        agent: Option<Box<CbbaAgent>>,
        plan: Option<Vec<[f64; 4]>>,
    },
    /// A plan book from agent `src` (after netem), still encoded.
    Plans { src: usize, bytes: Vec<u8> },
}

/// What a build must know about the other agents' plans
/// (docs/deconfliction.md): the reservations to plan around and whether
/// the state's bids were made under them.
#[derive(Debug, Clone, PartialEq)]
pub struct ReserveJob {
    /// Bumped whenever a higher-priority agent's plan changes.
    pub version: u64,
    /// The version the state's current bids were made under: when it
    /// differs, the worker re-plans the current path and, if it no longer
    /// flies `own_plan`, releases the bundle and bids again (bids = what
    /// is flown).
    pub honest_under: u64,
    /// The trajectory the current bids fly (the own book entry).
    pub own_plan: Option<Vec<[f64; 4]>>,
    /// (agent, polyline) of every live higher-priority agent with a plan.
    pub plans: Vec<(usize, Vec<[f64; 4]>)>,
}

/// What the driver must do, in order.
#[derive(Debug, Clone)]
pub enum Action {
    /// Publish this state message on our state key.
    Publish(Box<StateMessage>),
    /// Build the bundle of this state (in a worker) and return it as
    /// [`Event::Built`] with the same `gen`; with deconfliction, around
    /// `reserve`.
    Build {
        gen: u64,
        agent: Box<CbbaAgent>,
        reserve: Option<Box<ReserveJob>>,
    },
    /// Publish this plan book on our plan key.
    PublishPlans(Box<PlanBook>),
    /// The build `gen` is stale: stop it at the next leg.
    Abandon { gen: u64 },
    /// Stop with this status (after a last publication).
    Finish(AgentStatus),
}

/// Liveliness of a peer as seen through its token.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Liveness {
    /// No token seen yet.
    Unknown,
    Present,
    /// The token went at this unix time (ms).
    Vanished(u64),
}

/// A change of the CBBA state kept while a build is in flight, to replay
/// on the built state.
#[derive(Debug, Clone)]
enum Input {
    Message(CbbaMessage),
    Dead(usize),
    Alive(usize),
}

/// The build in flight.
#[derive(Debug, Clone)]
struct InFlight {
    /// Its generation (matches [`Event::Built`]).
    gen: u64,
    /// Inputs applied to the node's state since the build started.
    since: Vec<Input>,
    /// One of them changed (y, z, bundle): the result is of no use.
    stale: bool,
    /// Started after `max_abandoned_in_a_row` abandoned builds: adopted
    /// even when an input changes the state meanwhile (never made stale).
    adopt_anyway: bool,
    /// The reservation version it plans around.
    reserve_version: u64,
}

/// Counters the node keeps (the driver adds transport and netem ones).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct NodeCounters {
    /// Valid state messages processed.
    pub received: u64,
    /// Messages dropped as invalid, foreign or from unknown ids (all reasons).
    pub rejected: u64,
    /// Of `rejected`: a counter, timestamp or gossip counter above our clock + slack.
    pub rejected_ahead: u64,
    /// Of `rejected`: a bid above the scenario's largest.
    pub rejected_bid: u64,
    /// Of `rejected`: another mission's or scenario's digest.
    pub rejected_foreign: u64,
    /// Of `rejected`: from an incarnation of a peer other than the one followed.
    pub rejected_duplicate: u64,
    /// Of `rejected`: on our own key from another session.
    pub rejected_own_key: u64,
    /// Plan books merged (valid, from neighbours).
    pub plans_received: u64,
    /// Plan books dropped as invalid (also counted in `rejected`).
    pub plans_rejected: u64,
    /// Plan books published.
    pub plans_sent: u64,
    /// Messages from agents that are not neighbours.
    pub ignored: u64,
    /// Builds finished and adopted.
    pub builds: u64,
    /// Builds abandoned as stale.
    pub abandoned: u64,
    /// Builds adopted although the state changed during them (after
    /// `max_abandoned_in_a_row` abandoned ones), the inputs replayed.
    pub adopted_stale: u64,
}

/// Evidence that this agent's peers run another mission or scenario.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Mismatch {
    /// The peer's agent id.
    pub peer: usize,
    /// Its mission name (from its message or its liveliness key).
    pub mission: String,
    /// Its scenario digest, when it came in a message.
    pub digest: Option<u64>,
}

/// Another process seen publishing with this agent's id.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Duplicate {
    /// Its incarnation.
    pub other: Incarnation,
    /// It is older: this process yielded (status `DuplicateId`).
    pub yielded: bool,
}

/// One agent's decisions; see the module docs.
#[derive(Debug, Clone)]
pub struct Node {
    cfg: NodeConfig,
    /// The authoritative CBBA state: every input is applied here at once.
    cbba: CbbaAgent,
    /// When the node started (all reported times are relative to it).
    start: Instant,
    /// Unix time (ms) at `start`, for restart detection.
    unix_start_ms: u64,
    /// Latest self-report of every agent (ours at `me`).
    view: Vec<Gossip>,
    /// When `view[k]` last advanced (`start` until then).
    advanced: Vec<Instant>,
    /// Counter, digest, bidding flag and plan-book digest of each
    /// neighbour's latest direct message.
    latest: Vec<Option<(u64, u64, bool, u64)>>,
    liveness: Vec<Liveness>,
    dead: BTreeSet<usize>,
    finished: BTreeSet<usize>,
    unreachable: BTreeSet<usize>,
    restarted: BTreeSet<usize>,
    /// (digest, bundle, plan-book digest) at the last change, and when.
    fingerprint: (u64, Vec<usize>, u64),
    last_change: Instant,
    converged: bool,
    done: bool,
    /// When `done` last became true (for linger and the agreement time).
    done_at: Option<Instant>,
    first_bundle_at: Option<Instant>,
    build: Option<InFlight>,
    /// Builds abandoned since the last adopted one.
    abandoned_in_a_row: u32,
    /// A build is due once none is in flight.
    rebuild_wanted: bool,
    next_gen: u64,
    /// What we last told peers (converged, done, bidding): a flip is published at once.
    told: (bool, bool, bool),
    finish: Option<AgentStatus>,
    counters: NodeCounters,
    /// The latest time given to the node (counters follow it when publishing).
    clock: Instant,
    /// Per peer: the incarnation whose messages are followed, and when it
    /// was last heard.
    incarnations: Vec<Option<(Incarnation, Instant)>>,
    /// Peers already warned about as having two processes.
    warned_duplicate: BTreeSet<usize>,
    /// A second process with our id, once seen.
    duplicate: Option<Duplicate>,
    /// A valid message from some peer was processed.
    heard_valid: bool,
    /// The first evidence of peers of another mission, and when.
    mismatch: Option<(Mismatch, Instant)>,
    /// Longest gap between two inputs (see `NodeConfig::stall`).
    longest_gap: Duration,
    /// Back from a stall and no message sent after it heard from a peer.
    away: bool,
    /// Our unix time (ms) when we came back from the last stall: a peer's
    /// message counted above it was sent after (counters follow the clock);
    /// what waited in the sockets meanwhile is older.
    away_since_ms: u64,
    /// Finished holding nothing because it was `away` (see [`Node::released`]).
    released: bool,
    /// The latest plan known of every agent (ours at `me`).
    book: Vec<Option<PlanEntry>>,
    /// The book changed since it was last published.
    book_dirty: bool,
    /// When the book was last published.
    book_sent: Option<Instant>,
    /// Bumped when a higher-priority agent's plan changes (see [`ReserveJob`]).
    reserve_version: u64,
    /// The reservation version the adopted state's bids were made under.
    honest_under: u64,
    /// (since start, bundle) at every bundle change, oldest first, at most
    /// `cbba_results::MAX_BUNDLE_CHANGES` (the latest kept).
    bundle_log: std::collections::VecDeque<(Duration, Vec<usize>)>,
}

impl Node {
    /// A node around `cbba` (whose counter floor the caller has set).
    pub fn new(cfg: NodeConfig, cbba: CbbaAgent, start: Instant, unix_start_ms: u64) -> Node {
        let n = cfg.n;
        Node {
            view: vec![Gossip::default(); n],
            advanced: vec![start; n],
            latest: vec![None; n],
            liveness: vec![Liveness::Unknown; n],
            dead: BTreeSet::new(),
            finished: BTreeSet::new(),
            unreachable: BTreeSet::new(),
            restarted: BTreeSet::new(),
            fingerprint: (
                cbba.digest(),
                cbba.bundle().to_vec(),
                if cfg.deconflict {
                    PlanBook::digest_of(std::iter::empty())
                } else {
                    0
                },
            ),
            last_change: start,
            converged: false,
            done: false,
            done_at: None,
            first_bundle_at: None,
            build: None,
            abandoned_in_a_row: 0,
            rebuild_wanted: true,
            next_gen: 0,
            told: (false, false, true),
            finish: None,
            counters: NodeCounters::default(),
            clock: start,
            incarnations: vec![None; n],
            warned_duplicate: BTreeSet::new(),
            duplicate: None,
            heard_valid: false,
            mismatch: None,
            longest_gap: Duration::ZERO,
            away: false,
            away_since_ms: 0,
            released: false,
            book: vec![None; n],
            book_dirty: false,
            book_sent: None,
            reserve_version: 0,
            honest_under: 0,
            bundle_log: std::collections::VecDeque::new(),
            cbba,
            start,
            unix_start_ms,
            cfg,
        }
    }

    /// The first actions: publish the (empty) state at once, flagged
    /// bidding, and start the first build.
    pub fn start(&mut self, now: Instant) -> Vec<Action> {
        let mut out = Vec::new();
        self.clock = self.clock.max(now);
        self.pump(now, &mut out);
        out.push(self.publish());
        out
    }

    /// Whether a state sample on agent `key_id`'s key may go on to netem
    /// and [`Node::step`]: counts ids outside the scenario as rejected and
    /// non-neighbours as ignored.
    pub fn admit(&mut self, key_id: usize) -> bool {
        if key_id >= self.cfg.n || key_id == self.cfg.me {
            self.counters.rejected += 1;
            false
        } else if !self.cfg.neighbours[key_id] {
            self.counters.ignored += 1;
            false
        } else {
            true
        }
    }

    /// Counts a sample the transport could not attribute to an agent.
    pub fn reject(&mut self) {
        self.counters.rejected += 1;
    }

    /// Handles one event that happened at `now`.
    pub fn step(&mut self, event: Event, now: Instant) -> Vec<Action> {
        let mut out = Vec::new();
        if self.finish.is_some() {
            return out;
        }
        self.note_gap(now);
        let publish = match event {
            Event::State { src, bytes } => self.on_state(src, &bytes, now, &mut out),
            Event::Alive { id, present } => self.on_liveliness(id, present, now, &mut out),
            Event::OwnKey { bytes } => self.on_own_key(&bytes, now, &mut out),
            Event::ForeignAlive { mission, id } => {
                self.note_mismatch(
                    Mismatch {
                        peer: id,
                        mission,
                        digest: None,
                    },
                    now,
                );
                false
            }
            Event::Built { gen, agent, plan } => self.on_built(gen, agent, plan, now, &mut out),
            Event::Plans { src, bytes } => self.on_plans(src, &bytes, now, &mut out),
        };
        self.after(now, publish, &mut out);
        out
    }

    /// The heartbeat (and any timer): membership, convergence, done,
    /// linger; always publishes.
    pub fn tick(&mut self, now: Instant) -> Vec<Action> {
        let mut out = Vec::new();
        if self.finish.is_some() {
            return out;
        }
        self.note_gap(now);
        if self.check_mismatch(now, &mut out) {
            return out;
        }
        self.check_membership(now, &mut out);
        self.after(now, true, &mut out);
        out
    }

    /// Stops now with `status` (shutdown, timeout): abandons a build in
    /// flight and publishes a last time.
    pub fn stop(&mut self, status: AgentStatus) -> Vec<Action> {
        let mut out = Vec::new();
        if let Some(b) = &self.build {
            out.push(Action::Abandon { gen: b.gen });
        }
        out.push(self.publish());
        self.finish = Some(status);
        out.push(Action::Finish(status));
        out
    }

    /// When, after `now`, the node needs a [`Node::tick`] sooner than the
    /// heartbeat: the end of the quiet period, if one is pending.
    pub fn wake_at(&self, now: Instant) -> Option<Instant> {
        let at = self.last_change + self.cfg.quiet;
        (!self.converged && !self.bidding() && at > now).then_some(at)
    }

    /// The CBBA state.
    pub fn cbba(&self) -> &CbbaAgent {
        &self.cbba
    }
    /// A build is in flight or due.
    pub fn bidding(&self) -> bool {
        self.build.is_some() || self.rebuild_wanted
    }
    pub fn converged(&self) -> bool {
        self.converged
    }
    pub fn done(&self) -> bool {
        self.done
    }
    /// How it ended, once it did.
    pub fn finished_with(&self) -> Option<AgentStatus> {
        self.finish
    }
    pub fn counters(&self) -> NodeCounters {
        self.counters
    }
    /// Peers whose token vanished before they agreed (re-auctioned).
    pub fn dead(&self) -> Vec<usize> {
        self.dead.iter().copied().collect()
    }
    /// Peers unheard for `split_after` (or gone while unheard).
    pub fn unreachable(&self) -> Vec<usize> {
        self.unreachable.iter().copied().collect()
    }
    /// Peers that left after agreeing with us.
    pub fn finished_peers(&self) -> Vec<usize> {
        self.finished.iter().copied().collect()
    }
    /// This process's incarnation.
    pub fn incarnation(&self) -> Incarnation {
        self.cfg.incarnation
    }
    /// A second process seen publishing with our id.
    pub fn duplicate(&self) -> Option<Duplicate> {
        self.duplicate
    }
    /// Evidence of peers of another mission or scenario (the first seen).
    pub fn mismatch(&self) -> Option<&Mismatch> {
        self.mismatch.as_ref().map(|(m, _)| m)
    }
    /// Peers seen coming back after their token vanished.
    pub fn restarted(&self) -> Vec<usize> {
        self.restarted.iter().copied().collect()
    }
    /// Seconds from the start to the last change of (y, z, bundle).
    pub fn converged_after_s(&self) -> f64 {
        (self.last_change - self.start).as_secs_f64()
    }
    /// Seconds from the start to the first adopted build.
    pub fn first_bundle_s(&self) -> Option<f64> {
        self.first_bundle_at.map(|t| (t - self.start).as_secs_f64())
    }
    /// Seconds from the start to when it last knew everyone agreed
    /// (`None` if it does not know it now).
    pub fn agreed_after_s(&self) -> Option<f64> {
        self.done_at
            .filter(|_| self.done)
            .map(|t| (t - self.start).as_secs_f64())
    }

    /// It gave up its tasks at the end: it had been away (a stall of at
    /// least `stall`) and heard no peer after it, so its peers may well
    /// have re-auctioned them (and finished); keeping them could put a
    /// task in two paths.
    pub fn released(&self) -> bool {
        self.released
    }
    /// Longest gap between two inputs of the node.
    pub fn longest_gap(&self) -> Duration {
        self.longest_gap
    }

    // ---- events -------------------------------------------------------

    /// Advances the clock; a gap of `stall` or more means we were away.
    fn note_gap(&mut self, now: Instant) {
        let gap = now.saturating_duration_since(self.clock);
        self.longest_gap = self.longest_gap.max(gap);
        if gap >= self.cfg.stall {
            warn!(
                away_s = gap.as_secs_f64(),
                "this process was away (suspended?): its tasks count as its own again only once a peer is heard"
            );
            self.away = true;
            self.away_since_ms = self.unix_ms(now);
        }
        self.clock = self.clock.max(now);
    }

    /// A state message on `src`'s key, decoded and within the input
    /// limits; anything else is counted against `src` and dropped.
    fn decode_checked(&mut self, src: usize, bytes: &[u8], now: Instant) -> Option<StateMessage> {
        let c = &self.cfg;
        match StateMessage::decode(bytes, src, c.mission_hash, c.n, c.n_tasks)
            .and_then(|m| c.limits.check(&m, self.unix_ms(now)).map(|()| m))
        {
            Ok(m) => Some(m),
            Err(e) => {
                self.count_reject(src, e, now);
                None
            }
        }
    }

    fn on_state(&mut self, src: usize, bytes: &[u8], now: Instant, out: &mut Vec<Action>) -> bool {
        let Some(msg) = self.decode_checked(src, bytes, now) else {
            return false;
        };
        // Another process than the one followed (checked before following it).
        let other_incarnation = self.incarnations[src].is_some_and(|(k, _)| k != msg.incarnation);
        if !self.follow_incarnation(src, &msg, now) {
            return false;
        }
        self.counters.received += 1;
        self.heard_valid = true;
        if self.away && msg.cbba.counter > self.away_since_ms {
            info!(
                agent = src,
                "a peer heard, in a message sent after the stall"
            );
            self.away = false;
        }
        if let Liveness::Vanished(at_ms) = self.liveness[src] {
            // Counters follow the sender's clock, which may lead ours by up
            // to the slack (skew, bursts): only a counter above the vanishing
            // time + slack proves a message sent after it (the same process
            // after a lease expiry or link flap). Another incarnation counted
            // above the vanishing time is a restart whose token came before
            // the old one's deletion. Anything else may be the dead one's
            // last message, handled after its token went: no revival.
            let slack = self.cfg.limits.clock_slack_ms;
            let sent_after = msg.cbba.counter > at_ms.saturating_add(slack);
            if sent_after || (other_incarnation && msg.cbba.counter > at_ms) {
                info!(agent = src, "a message sent after its token went: alive");
                self.liveness[src] = Liveness::Present;
                self.restarted.insert(src);
                self.finished.remove(&src);
                self.dead.remove(&src);
                self.unreachable.remove(&src);
                self.apply(Input::Alive(src), out);
            }
        } else if self.unreachable.remove(&src) || self.dead.remove(&src) {
            info!(agent = src, "heard again: reachable");
            self.apply(Input::Alive(src), out);
        }
        for (k, g) in msg.gossip.iter().enumerate() {
            if k != self.cfg.me && self.view[k].merge(g) {
                self.advanced[k] = now;
            }
        }
        if self.latest[src].is_none_or(|(c, _, _, _)| msg.cbba.counter > c) {
            self.latest[src] = Some((msg.cbba.counter, msg.digest, msg.bidding, msg.plans));
        }
        // CBBA itself ignores the messages of agents it holds dead.
        self.apply(Input::Message(msg.cbba), out);
        false
    }

    /// Counts a rejected message of (or on the key of) agent `src`; another
    /// mission's digest is also evidence for [`Node::check_mismatch`].
    fn count_reject(&mut self, src: usize, e: Reject, now: Instant) {
        self.counters.rejected += 1;
        match e {
            Reject::AheadOfClock { .. } => self.counters.rejected_ahead += 1,
            Reject::BidTooHigh { .. } => self.counters.rejected_bid += 1,
            Reject::Mission { hash, ref mission } => {
                self.counters.rejected_foreign += 1;
                let m = Mismatch {
                    peer: src,
                    mission: mission.clone(),
                    digest: Some(hash),
                };
                self.note_mismatch(m, now);
            }
            _ => {}
        }
        debug!(src, "rejected: {e}");
    }

    /// Whether `msg` comes from the incarnation of `src` we follow. The
    /// first one heard is followed; another replaces it when it was heard
    /// after the followed one's token went, or once the followed one has
    /// been silent for `takeover` (a restart). Otherwise two processes
    /// publish as `src`: the other's messages are counted and dropped.
    fn follow_incarnation(&mut self, src: usize, msg: &StateMessage, now: Instant) -> bool {
        let inc = msg.incarnation;
        match self.incarnations[src] {
            Some((known, ref mut last)) if known == inc => {
                *last = now;
                true
            }
            Some((known, last)) => {
                let after_vanish = matches!(self.liveness[src],
                    Liveness::Vanished(at) if msg.cbba.counter > at);
                if after_vanish || now - last >= self.cfg.takeover {
                    info!(agent = src, old = %known, new = %inc, "following a new incarnation");
                    self.incarnations[src] = Some((inc, now));
                    true
                } else {
                    self.counters.rejected += 1;
                    self.counters.rejected_duplicate += 1;
                    if self.warned_duplicate.insert(src) {
                        warn!(
                            agent = src,
                            followed = %known,
                            other = %inc,
                            "two processes publish as agent {src}: following the one heard first, dropping the other's messages"
                        );
                    }
                    false
                }
            }
            None => {
                self.incarnations[src] = Some((inc, now));
                true
            }
        }
    }

    /// A message on our own key from another session (ours never loop
    /// back): a replay of ours (same incarnation: dropped), or a second
    /// process with our id. The younger of the two yields: it stops with
    /// `DuplicateId`; the older keeps the id and records the other.
    fn on_own_key(&mut self, bytes: &[u8], now: Instant, out: &mut Vec<Action>) -> bool {
        let me = self.cfg.me;
        let Some(msg) = self.decode_checked(me, bytes, now) else {
            return false;
        };
        self.counters.rejected += 1;
        self.counters.rejected_own_key += 1;
        let own = self.cfg.incarnation;
        if msg.incarnation == own {
            debug!("a copy of one of our own messages on our key: dropped");
            return false;
        }
        let yielded = msg.incarnation < own;
        if self.duplicate.is_none() {
            if yielded {
                tracing::error!(
                    other = %msg.incarnation,
                    own = %own,
                    "another process runs as agent {me} and started earlier: this one yields and stops"
                );
            } else {
                tracing::error!(
                    other = %msg.incarnation,
                    own = %own,
                    "another process runs as agent {me}, started later: it must yield; this one keeps the id"
                );
            }
        }
        if self.duplicate.is_none() || yielded {
            self.duplicate = Some(Duplicate {
                other: msg.incarnation,
                yielded,
            });
        }
        if yielded {
            // No last message: peers follow the older process.
            if let Some(b) = &self.build {
                out.push(Action::Abandon { gen: b.gen });
            }
            self.finish = Some(AgentStatus::DuplicateId);
            out.push(Action::Finish(AgentStatus::DuplicateId));
        }
        false
    }

    /// Keeps the first evidence of a peer of another mission or scenario.
    fn note_mismatch(&mut self, m: Mismatch, now: Instant) {
        if self.mismatch.is_none() {
            let digest = m
                .digest
                .map_or(String::new(), |d| format!(" (scenario digest {d:016x})"));
            warn!(
                "peer {} runs mission `{}`{digest}, this agent mission `{}` (scenario digest {:016x})",
                m.peer, m.mission, self.cfg.mission, self.cfg.mission_hash
            );
            self.mismatch = Some((m, now));
        }
    }

    /// Stops `WrongMission` when peers of another mission or scenario have
    /// been seen for `mismatch_grace` and no peer of ours ever was: this
    /// agent is the one misconfigured. (Once a peer of ours is heard, such
    /// evidence is only counted: the other side is.)
    fn check_mismatch(&mut self, now: Instant, out: &mut Vec<Action>) -> bool {
        let Some((m, at)) = &self.mismatch else {
            return false;
        };
        if self.heard_valid || now - *at < self.cfg.mismatch_grace {
            return false;
        }
        tracing::error!(
            peer = m.peer,
            mission = %m.mission,
            "every peer heard runs another mission or scenario: stopping"
        );
        if let Some(b) = &self.build {
            out.push(Action::Abandon { gen: b.gen });
        }
        self.finish = Some(AgentStatus::WrongMission);
        out.push(Action::Finish(AgentStatus::WrongMission));
        true
    }

    fn on_liveliness(
        &mut self,
        k: usize,
        present: bool,
        now: Instant,
        out: &mut Vec<Action>,
    ) -> bool {
        if k >= self.cfg.n || k == self.cfg.me {
            return false;
        }
        if present {
            let was = self.liveness[k];
            self.liveness[k] = Liveness::Present;
            if matches!(was, Liveness::Vanished(_)) {
                info!(agent = k, "liveliness back: restarted peer rejoins");
                // Whichever incarnation speaks next is followed.
                self.incarnations[k] = None;
                self.restarted.insert(k);
                self.dead.remove(&k);
                self.finished.remove(&k);
                self.unreachable.remove(&k);
                self.advanced[k] = now;
                self.apply(Input::Alive(k), out);
            }
            return false;
        }
        self.liveness[k] = Liveness::Vanished(self.unix_ms(now));
        let g = self.view[k];
        if (g.converged || g.done) && g.digest == self.cbba.digest() {
            info!(agent = k, "liveliness gone after agreeing: finished");
            self.finished.insert(k);
            return false;
        }
        let unheard =
            self.view[k].counter == 0 || now - self.advanced[k] >= self.cfg.split_after / 2;
        if self.away {
            // Our links expired while we were away: it may have finished
            // (with our tasks) or died; we cannot tell.
            warn!(
                agent = k,
                "liveliness gone while this process was away: unreachable"
            );
            self.unreachable.insert(k);
        } else if unheard {
            // The other side of a partition giving up on us: it was
            // unreachable long before its token went.
            warn!(agent = k, "liveliness gone while unheard: unreachable");
            self.unreachable.insert(k);
        } else {
            warn!(agent = k, "liveliness gone: dead, re-auctioning its tasks");
            self.dead.insert(k);
        }
        self.apply(Input::Dead(k), out);
        true
    }

    fn on_built(
        &mut self,
        gen: u64,
        agent: Option<Box<CbbaAgent>>,
        plan: Option<Vec<[f64; 4]>>,
        now: Instant,
        out: &mut Vec<Action>,
    ) -> bool {
        let Some(b) = self.build.take_if(|b| b.gen == gen) else {
            debug!(gen, "result of an unknown build ignored");
            return false;
        };
        match agent {
            Some(mut built) if !b.stale => {
                let mut changed = false;
                for input in &b.since {
                    changed |= apply_to(&mut built, input);
                }
                self.abandoned_in_a_row = 0;
                if b.adopt_anyway && changed {
                    self.counters.adopted_stale += 1;
                }
                // Heartbeats went out during the build: count on from there.
                built.set_counter_floor(self.cbba.counter());
                self.cbba = *built;
                self.counters.builds += 1;
                self.honest_under = b.reserve_version;
                if self.honest_under != self.reserve_version {
                    // Adopted anyway while a plan changed: bid again around it.
                    self.rebuild_wanted = true;
                }
                if let Some(points) = plan {
                    self.set_own_plan(points, now);
                }
                if self.first_bundle_at.is_none() {
                    self.first_bundle_at = Some(now);
                    info!(
                        after_s = (now - self.start).as_secs_f64(),
                        bundle = ?self.cbba.bundle(),
                        "first bundle"
                    );
                }
                if changed {
                    self.rebuild_wanted = true;
                }
            }
            _ => {
                self.counters.abandoned += 1;
                self.abandoned_in_a_row += 1;
                self.rebuild_wanted = true;
            }
        }
        self.pump(now, out);
        false
    }

    // ---- plans --------------------------------------------------------

    /// Our plan changed: a new own entry, newer than the last.
    fn set_own_plan(&mut self, points: Vec<[f64; 4]>, now: Instant) {
        if !self.cfg.deconflict {
            return;
        }
        let me = self.cfg.me;
        if self.book[me].as_ref().is_some_and(|e| e.points == points) {
            return;
        }
        let prev = self.book[me].as_ref().map_or(0, |e| e.version);
        self.book[me] = Some(PlanEntry {
            agent: me,
            version: (prev + 1).max(self.unix_ms(now)),
            points,
        });
        self.book_dirty = true;
    }

    /// Merges a peer's plan book: newer entries replace older ones; one of
    /// a higher-priority agent (lower id) changes our reservations, so the
    /// build in flight is stale and we bid again around it.
    fn on_plans(&mut self, src: usize, bytes: &[u8], now: Instant, out: &mut Vec<Action>) -> bool {
        if !self.cfg.deconflict {
            return false;
        }
        let c = &self.cfg;
        let limit = self.unix_ms(now).saturating_add(c.limits.clock_slack_ms);
        let book = match PlanBook::decode(bytes, src, c.mission_hash, c.n, c.horizon) {
            Ok(b) => match b.entries.iter().find(|e| e.version > limit) {
                Some(e) => Err(Reject::AheadOfClock {
                    field: "plan version",
                    agent: e.agent,
                    counter: e.version,
                    limit,
                }),
                None => Ok(b),
            },
            Err(e) => Err(e),
        };
        let book = match book {
            Ok(b) => b,
            Err(e) => {
                debug!(agent = src, "plan book rejected: {e}");
                self.counters.plans_rejected += 1;
                self.counters.rejected += 1;
                return false;
            }
        };
        self.counters.plans_received += 1;
        let mut reserve = false;
        for e in book.entries {
            let k = e.agent;
            if k == self.cfg.me || self.dead.contains(&k) {
                continue;
            }
            if self.book[k]
                .as_ref()
                .is_none_or(|old| e.version > old.version)
            {
                let moved = self.book[k]
                    .as_ref()
                    .is_none_or(|old| old.points != e.points);
                self.book[k] = Some(e);
                self.book_dirty = true;
                reserve |= moved && k < self.cfg.me;
            }
        }
        if reserve {
            self.reservations_changed(out);
        }
        false
    }

    /// A higher-priority plan appeared, changed or went: the next build
    /// plans around the new reservations. The build in flight is not
    /// abandoned: its state is adopted as usual and, made under the older
    /// reservations, checked again by the next build (builds with
    /// reservations are slow, and during an auction the plans above change
    /// often; abandoning each time starved the lowest priorities).
    fn reservations_changed(&mut self, _out: &mut Vec<Action>) {
        self.reserve_version += 1;
        self.rebuild_wanted = true;
    }

    /// Dead agents' plans go with them (their reservations too).
    fn prune_book(&mut self, out: &mut Vec<Action>) {
        let gone: Vec<usize> = self
            .dead
            .iter()
            .copied()
            .filter(|&k| self.book[k].is_some())
            .collect();
        for &k in &gone {
            self.book[k] = None;
            self.book_dirty = true;
        }
        if gone.iter().any(|&k| k < self.cfg.me) {
            self.reservations_changed(out);
        }
    }

    /// The digest of our plan book (0 without deconfliction).
    fn plans_digest(&self) -> u64 {
        if !self.cfg.deconflict {
            return 0;
        }
        PlanBook::digest_of(self.book.iter().flatten())
    }

    /// What the next build plans around.
    fn reserve_job(&self) -> Option<Box<ReserveJob>> {
        if !self.cfg.deconflict {
            return None;
        }
        Some(Box::new(ReserveJob {
            version: self.reserve_version,
            honest_under: self.honest_under,
            own_plan: self.book[self.cfg.me].as_ref().map(|e| e.points.clone()),
            plans: self.book[..self.cfg.me]
                .iter()
                .flatten()
                .map(|e| (e.agent, e.points.clone()))
                .collect(),
        }))
    }

    /// Publishes the book when it changed (at most once per `plan_gap`)
    /// or when `plan_refresh` passed since the last time.
    fn maybe_publish_plans(&mut self, now: Instant, out: &mut Vec<Action>) {
        if !self.cfg.deconflict || self.book.iter().all(Option::is_none) {
            return;
        }
        let since = self.book_sent.map(|t| now - t);
        let due = match since {
            None => true,
            Some(d) => (self.book_dirty && d >= self.cfg.plan_gap) || d >= self.cfg.plan_refresh,
        };
        if !due {
            return;
        }
        self.book_dirty = false;
        self.book_sent = Some(now);
        self.counters.plans_sent += 1;
        out.push(Action::PublishPlans(Box::new(PlanBook {
            version: WIRE_VERSION,
            mission_hash: self.cfg.mission_hash,
            sender: self.cfg.me,
            entries: self.book.iter().flatten().cloned().collect(),
        })));
    }

    /// The book to publish when finishing, with our entry set to the
    /// trajectory reported (observers read it; also without deconfliction).
    pub fn final_plans(&mut self, points: Vec<[f64; 4]>, now: Instant) -> PlanBook {
        let me = self.cfg.me;
        if self.book[me].as_ref().is_none_or(|e| e.points != points) {
            let prev = self.book[me].as_ref().map_or(0, |e| e.version);
            self.book[me] = Some(PlanEntry {
                agent: me,
                version: (prev + 1).max(self.unix_ms(now)),
                points,
            });
        }
        PlanBook {
            version: WIRE_VERSION,
            mission_hash: self.cfg.mission_hash,
            sender: me,
            entries: self.book.iter().flatten().cloned().collect(),
        }
    }

    /// Every bundle change (time since start, bundle), oldest first.
    pub fn bundle_log(&self) -> impl Iterator<Item = &(Duration, Vec<usize>)> {
        self.bundle_log.iter()
    }

    /// The plan book (ours at `me`), for the result file and tests.
    pub fn plan_book(&self) -> &[Option<PlanEntry>] {
        &self.book
    }

    // ---- state --------------------------------------------------------

    /// Applies one input to the state now, keeps it for the build in
    /// flight, and marks that build stale when the input changed (y, z,
    /// bundle).
    fn apply(&mut self, input: Input, out: &mut Vec<Action>) {
        let changed = apply_to(&mut self.cbba, &input);
        if let Some(b) = &mut self.build {
            b.since.push(input);
            if changed && !b.stale && !b.adopt_anyway {
                b.stale = true;
                debug!(gen = b.gen, "build made stale by a newer input: abandoning");
                out.push(Action::Abandon { gen: b.gen });
            }
        }
        if changed {
            self.rebuild_wanted = true;
        }
    }

    /// Starts the wanted build when none is in flight.
    fn pump(&mut self, _now: Instant, out: &mut Vec<Action>) {
        if self.rebuild_wanted && self.build.is_none() {
            self.rebuild_wanted = false;
            self.next_gen += 1;
            self.build = Some(InFlight {
                gen: self.next_gen,
                since: Vec::new(),
                stale: false,
                adopt_anyway: self.abandoned_in_a_row >= self.cfg.max_abandoned_in_a_row,
                reserve_version: self.reserve_version,
            });
            out.push(Action::Build {
                gen: self.next_gen,
                agent: Box::new(self.cbba.clone()),
                reserve: self.reserve_job(),
            });
        }
    }

    /// After any event: start a due build, note changes, update
    /// convergence and done, publish what peers must hear, finish.
    fn after(&mut self, now: Instant, mut publish: bool, out: &mut Vec<Action>) {
        self.prune_book(out);
        self.pump(now, out);
        publish |= self.change_check(now);
        self.update_convergence(now);
        let told = (self.converged, self.done, self.bidding());
        // Tell peers at once: their convergence and done checks wait on us.
        publish |= told != self.told;
        if publish {
            out.push(self.publish());
        }
        self.maybe_publish_plans(now, out);
        if self.done {
            let at = *self.done_at.get_or_insert(now);
            let all_done = self
                .required()
                .iter()
                .all(|&k| self.finished.contains(&k) || self.view[k].done);
            if all_done || now - at >= self.cfg.linger {
                let mut status = if self.unreachable.is_empty() {
                    AgentStatus::Done
                } else {
                    AgentStatus::Split
                };
                if self.away {
                    warn!(
                        bundle = ?self.cbba.bundle(),
                        "no peer heard since this process was away: giving up its tasks (status split)"
                    );
                    self.cbba.release_all();
                    self.released = true;
                    status = AgentStatus::Split;
                    publish = false;
                }
                // One last message so peers see the final report.
                if !publish {
                    out.push(self.publish());
                }
                self.finish = Some(status);
                out.push(Action::Finish(status));
            }
        } else {
            self.done_at = None;
        }
    }

    /// Notes a change of (y, z, bundle): restarts the quiet period.
    fn change_check(&mut self, now: Instant) -> bool {
        let fp = (
            self.cbba.digest(),
            self.cbba.bundle().to_vec(),
            self.plans_digest(),
        );
        if fp == self.fingerprint {
            return false;
        }
        if fp.1 != self.fingerprint.1 {
            if self.bundle_log.len() >= cbba_results::MAX_BUNDLE_CHANGES {
                self.bundle_log.pop_front();
            }
            self.bundle_log.push_back((now - self.start, fp.1.clone()));
        }
        self.fingerprint = fp;
        self.last_change = now;
        self.converged = false;
        if self.done {
            info!("state changed after agreement: resuming");
        }
        self.done = false;
        true
    }

    /// Agents whose agreement we need: all but us, the dead and the unreachable.
    fn required(&self) -> Vec<usize> {
        (0..self.cfg.n)
            .filter(|&k| {
                k != self.cfg.me && !self.dead.contains(&k) && !self.unreachable.contains(&k)
            })
            .collect()
    }

    fn update_convergence(&mut self, now: Instant) {
        let digest = self.cbba.digest();
        let plans = self.plans_digest();
        let quiet = now - self.last_change >= self.cfg.quiet;
        let neighbours_agree = (0..self.cfg.n)
            .filter(|&k| self.cfg.neighbours[k])
            .filter(|k| {
                !self.dead.contains(k)
                    && !self.unreachable.contains(k)
                    && !self.finished.contains(k)
            })
            .all(|k| {
                self.latest[k]
                    .is_some_and(|(_, d, bidding, p)| d == digest && !bidding && p == plans)
            });
        let converged = !self.bidding() && quiet && neighbours_agree;
        if converged != self.converged {
            debug!(converged, digest = format!("{digest:016x}"), "convergence");
            self.converged = converged;
        }
        let done = converged
            && self.required().iter().all(|&k| {
                self.view[k].converged
                    && self.view[k].digest == digest
                    && self.view[k].plans == plans
            });
        if done && !self.done {
            info!(
                digest = format!("{digest:016x}"),
                after_s = (now - self.start).as_secs_f64(),
                "every agent converged on our digest"
            );
        }
        self.done = done;
    }

    /// Peers unheard for `split_after` become unreachable.
    fn check_membership(&mut self, now: Instant, out: &mut Vec<Action>) {
        for k in 0..self.cfg.n {
            if k == self.cfg.me
                || self.dead.contains(&k)
                || self.finished.contains(&k)
                || self.unreachable.contains(&k)
            {
                continue;
            }
            let unheard = now - self.advanced[k];
            if unheard >= self.cfg.split_after {
                warn!(
                    agent = k,
                    unheard_s = unheard.as_secs_f64(),
                    "unreachable: finishing without it"
                );
                self.unreachable.insert(k);
                self.apply(Input::Dead(k), out);
            }
        }
    }

    /// Our next message: counter max(previous + 1, unix ms now), so
    /// counters follow the clock (see [`crate::guard`]).
    fn publish(&mut self) -> Action {
        let floor = self.unix_ms(self.clock).saturating_sub(1);
        self.cbba.set_counter_floor(floor);
        let cbba = self.cbba.message();
        let digest = cbba.digest();
        let bidding = self.bidding();
        let plans = self.plans_digest();
        self.view[self.cfg.me] = Gossip {
            counter: cbba.counter,
            digest,
            converged: self.converged,
            done: self.done,
            plans,
        };
        self.told = (self.converged, self.done, bidding);
        Action::Publish(Box::new(StateMessage {
            version: WIRE_VERSION,
            mission_hash: self.cfg.mission_hash,
            mission: self.cfg.mission.clone(),
            incarnation: self.cfg.incarnation,
            cbba,
            digest,
            gossip: self.view.clone(),
            bidding,
            plans,
        }))
    }

    fn unix_ms(&self, now: Instant) -> u64 {
        self.unix_start_ms + (now - self.start).as_millis() as u64
    }
}

/// One input on a CBBA state; whether (y, z, bundle) changed.
fn apply_to(cbba: &mut CbbaAgent, input: &Input) -> bool {
    match input {
        Input::Message(m) => cbba.handle_message(m),
        Input::Dead(k) => cbba.mark_dead(*k),
        Input::Alive(k) => {
            cbba.mark_alive(*k);
            false
        }
    }
}

#[cfg(test)]
#[path = "node_tests.rs"]
mod tests;
