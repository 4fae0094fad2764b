//! An in-process, deterministic network of CBBA agents for tests and
//! experiments (feature `sim`; not the product path, which is the agent
//! process over zenoh).
//!
//! Discrete events in integer milliseconds: every directed link draws a
//! uniform delay in `[delay_min_ms, delay_max_ms]`, drops with probability
//! `loss` and duplicates with probability `duplicate`, from its own ChaCha
//! stream (seed, link), so a run repeats bit for bit and delays reorder
//! messages. Agents behave like the
//! agent process: build and broadcast at start; on each message consensus,
//! rebuild, broadcast if changed; heartbeat re-broadcast; a death makes the
//! others `mark_dead` it at once (its liveliness token vanished);
//! partitions (as in the scenario's netem) cut links between groups; a
//! restart brings an agent back with an empty state and a counter floor. The run
//! stops when no agent changed for `quiet_ms` ([`SimStatus::Quiet`]) or at
//! `max_ms` ([`SimStatus::TimedOut`]); agreement is checked, not assumed.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::{CbbaAgent, CbbaMessage, Scorer};

/// Who hears whom: `adjacency[i]` are i's neighbours (symmetric).
pub type Adjacency = Vec<Vec<usize>>;

/// The scenario's named topologies for `n` agents (`None` for range-based).
pub fn adjacency(topology: &scenario::Topology, n: usize) -> Option<Adjacency> {
    use scenario::Topology::*;
    let linked = |a: usize, b: usize| match topology {
        Full => true,
        Line => a.abs_diff(b) == 1,
        Ring => a.abs_diff(b) == 1 || a.abs_diff(b) == n - 1,
        Star => a == 0 || b == 0,
        Range(_) => false,
    };
    if matches!(topology, Range(_)) {
        return None;
    }
    Some(
        (0..n)
            .map(|a| (0..n).filter(|&b| b != a && linked(a, b)).collect())
            .collect(),
    )
}

/// Network and run settings.
#[derive(Debug, Clone, PartialEq)]
pub struct SimConfig {
    pub adjacency: Adjacency,
    /// Per-message one-way delay, uniform in [min, max] ms. Default 1..=20.
    pub delay_min_ms: u64,
    pub delay_max_ms: u64,
    /// Per-message loss probability. Default 0.
    pub loss: f64,
    /// Probability that a delivered message arrives twice (own delay). Default 0.
    pub duplicate: f64,
    /// Re-broadcast period. Default 50 ms.
    pub heartbeat_ms: u64,
    /// Stop after no change for this long. Default 1000 ms.
    pub quiet_ms: u64,
    /// Give up at this time. Default 600 000 ms.
    pub max_ms: u64,
    pub seed: u64,
    /// (time ms, agent): the agent dies then.
    pub deaths: Vec<(u64, usize)>,
    /// Messages sent while a partition is active only cross within a group.
    pub partitions: Vec<scenario::Partition>,
    /// Agents that crash and come back as a fresh process.
    pub restarts: Vec<Restart>,
}

/// Agent `agent` dies at `down_ms` and restarts with an empty state at
/// `up_ms`, its counter starting at `counter_floor` (the agent process uses
/// an epoch; 0 models a naive restart that relies on peers' stamps).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Restart {
    pub agent: usize,
    pub down_ms: u64,
    pub up_ms: u64,
    pub counter_floor: u64,
}

impl SimConfig {
    /// Defaults on the given adjacency.
    pub fn new(adjacency: Adjacency, seed: u64) -> SimConfig {
        SimConfig {
            adjacency,
            delay_min_ms: 1,
            delay_max_ms: 20,
            loss: 0.0,
            duplicate: 0.0,
            heartbeat_ms: 50,
            quiet_ms: 1000,
            max_ms: 600_000,
            seed,
            deaths: Vec::new(),
            partitions: Vec::new(),
            restarts: Vec::new(),
        }
    }

    pub fn validate(&self, n: usize) -> crate::Result<()> {
        let bad = |m: String| Err(crate::CbbaError::Settings(m));
        if self.adjacency.len() != n || self.adjacency.iter().flatten().any(|&k| k >= n) {
            return bad(format!("adjacency must list neighbours of {n} agents"));
        }
        if self.delay_min_ms > self.delay_max_ms {
            return bad("delay_min_ms > delay_max_ms".into());
        }
        if !(0.0..=1.0).contains(&self.duplicate) {
            return bad(format!(
                "duplicate must be in [0, 1], got {}",
                self.duplicate
            ));
        }
        if !(0.0..1.0).contains(&self.loss) {
            return bad(format!("loss must be in [0, 1), got {}", self.loss));
        }
        if self.heartbeat_ms == 0 {
            return bad("heartbeat_ms must be > 0".into());
        }
        Ok(())
    }
}

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SimStatus {
    /// No agent changed for `quiet_ms`.
    Quiet,
    TimedOut,
}

#[derive(Debug, Clone, PartialEq)]
pub struct SimOutcome {
    pub status: SimStatus,
    /// Simulated time at the end (ms).
    pub time_ms: u64,
    /// Time of the last state change anywhere (ms).
    pub last_change_ms: u64,
    pub sent: u64,
    pub delivered: u64,
    pub dropped: u64,
    /// All living agents hold the same (y, z).
    pub agreed: bool,
}

enum Event {
    Deliver {
        to: usize,
        msg: CbbaMessage,
    },
    /// Agent, incarnation (a restart starts a new heartbeat chain).
    Heartbeat(usize, u32),
    Death(usize),
    Revive(usize, u64),
}

/// N agents with their scorers on a simulated network.
pub struct SimNetwork<S: Scorer> {
    pub agents: Vec<CbbaAgent>,
    pub scorers: Vec<S>,
    pub alive: Vec<bool>,
    lives: Vec<u32>,
    cfg: SimConfig,
    links: Vec<Vec<ChaCha8Rng>>,
    queue: BinaryHeap<Reverse<(u64, u64)>>,
    events: Vec<Option<Event>>,
    now: u64,
    last_change: u64,
    sent: u64,
    delivered: u64,
    dropped: u64,
}

impl<S: Scorer> SimNetwork<S> {
    pub fn new(agents: Vec<CbbaAgent>, scorers: Vec<S>, cfg: SimConfig) -> crate::Result<Self> {
        let n = agents.len();
        cfg.validate(n)?;
        if scorers.len() != n || agents.iter().enumerate().any(|(i, a)| a.id() != i) {
            return Err(crate::CbbaError::Settings(
                "one scorer per agent, agents in id order".into(),
            ));
        }
        let links = (0..n)
            .map(|a| {
                (0..n)
                    .map(|b| {
                        let mut r = ChaCha8Rng::seed_from_u64(cfg.seed);
                        r.set_stream((a * n + b) as u64);
                        r
                    })
                    .collect()
            })
            .collect();
        Ok(SimNetwork {
            agents,
            scorers,
            alive: vec![true; n],
            lives: vec![0; n],
            cfg,
            links,
            queue: BinaryHeap::new(),
            events: Vec::new(),
            now: 0,
            last_change: 0,
            sent: 0,
            delivered: 0,
            dropped: 0,
        })
    }

    fn push(&mut self, at: u64, e: Event) {
        self.queue.push(Reverse((at, self.events.len() as u64)));
        self.events.push(Some(e));
    }

    fn broadcast(&mut self, from: usize) {
        let msg = self.agents[from].message();
        for idx in 0..self.cfg.adjacency[from].len() {
            let to = self.cfg.adjacency[from][idx];
            self.sent += 1;
            let rng = &mut self.links[from][to];
            let lost = self.cfg.loss > 0.0 && rng.gen_bool(self.cfg.loss);
            let delay = rng.gen_range(self.cfg.delay_min_ms..=self.cfg.delay_max_ms);
            let cut = self
                .cfg
                .partitions
                .iter()
                .any(|p| p.active(self.now) && !p.same_side(from, to));
            if lost || cut {
                self.dropped += 1;
            } else {
                self.push(
                    self.now + delay,
                    Event::Deliver {
                        to,
                        msg: msg.clone(),
                    },
                );
            }
        }
    }

    /// Runs to quiet or timeout.
    pub fn run(&mut self) -> SimOutcome {
        let n = self.agents.len();
        for i in 0..n {
            self.agents[i].build_bundle(&mut self.scorers[i]);
            self.broadcast(i);
            let phase = self.cfg.heartbeat_ms * (i as u64 + 1) / n as u64;
            self.push(phase.max(1), Event::Heartbeat(i, 0));
        }
        let mut pending_deaths = self.cfg.deaths.len() + 2 * self.cfg.restarts.len();
        for r in self.cfg.restarts.clone() {
            self.push(r.down_ms, Event::Death(r.agent));
            self.push(
                r.up_ms.max(r.down_ms + 1),
                Event::Revive(r.agent, r.counter_floor),
            );
        }
        // Quiet counts from the heal too: nothing can change across a cut.
        let heal = self
            .cfg
            .partitions
            .iter()
            .map(|p| p.end_ms.unwrap_or(0))
            .max()
            .unwrap_or(0);
        for (t, a) in self.cfg.deaths.clone() {
            self.push(t, Event::Death(a));
        }
        let status = loop {
            let Some(Reverse((t, id))) = self.queue.pop() else {
                break SimStatus::Quiet;
            };
            if t > self.cfg.max_ms {
                break SimStatus::TimedOut;
            }
            if pending_deaths == 0
                && t.saturating_sub(self.last_change.max(heal)) >= self.cfg.quiet_ms
            {
                break SimStatus::Quiet;
            }
            self.now = t;
            match self.events[id as usize].take().expect("event once") {
                Event::Deliver { to, msg } => {
                    if !self.alive[to] {
                        continue;
                    }
                    self.delivered += 1;
                    let changed = self.agents[to].handle_message(&msg);
                    let grew = self.agents[to].build_bundle(&mut self.scorers[to]);
                    if changed || grew {
                        self.last_change = t;
                        self.broadcast(to);
                    }
                }
                Event::Heartbeat(i, life) => {
                    if self.alive[i] && life == self.lives[i] {
                        self.broadcast(i);
                        self.push(t + self.cfg.heartbeat_ms, Event::Heartbeat(i, life));
                    }
                }
                Event::Revive(k, floor) => {
                    pending_deaths -= 1;
                    self.alive[k] = true;
                    self.last_change = t;
                    let mut fresh =
                        CbbaAgent::new(self.agents[k].config().clone()).expect("valid config");
                    fresh.set_counter_floor(floor);
                    self.agents[k] = fresh;
                    for i in 0..n {
                        if i != k && self.alive[i] {
                            self.agents[i].mark_alive(k);
                        }
                    }
                    self.agents[k].build_bundle(&mut self.scorers[k]);
                    self.broadcast(k);
                    self.lives[k] += 1;
                    self.push(
                        t + self.cfg.heartbeat_ms,
                        Event::Heartbeat(k, self.lives[k]),
                    );
                }
                Event::Death(d) => {
                    pending_deaths -= 1;
                    self.alive[d] = false;
                    self.last_change = t;
                    for i in 0..n {
                        if self.alive[i] {
                            self.agents[i].mark_dead(d);
                            self.agents[i].build_bundle(&mut self.scorers[i]);
                            self.broadcast(i);
                        }
                    }
                }
            }
        };
        let digests: Vec<u64> = (0..n)
            .filter(|&i| self.alive[i])
            .map(|i| self.agents[i].digest())
            .collect();
        SimOutcome {
            status,
            time_ms: self.now,
            last_change_ms: self.last_change,
            sent: self.sent,
            delivered: self.delivered,
            dropped: self.dropped,
            agreed: digests.windows(2).all(|w| w[0] == w[1]),
        }
    }
}
