//! The asynchronous agent loop (DESIGN.md §6).
//!
//! ```text
//! start → build bundle → publish
//! state sample (neighbours only) → netem → decode + validate → consensus
//!       → rebuild → publish if (y, z, bundle) changed
//! heartbeat (comms.heartbeat_ms) → membership, convergence, done → publish
//! ```
//!
//! **Converged**: (y, z, bundle) unchanged for `quiet_ms`, and the latest
//! message of every live, reachable neighbour carries our digest.
//! **Gossip**: every message carries the sender's view of each agent's last
//! self-report (counter, digest, converged, done); fresher counters win.
//! **Done**: converged, and every agent that is not dead or unreachable is
//! known converged on our digest. The agent then lingers (`--linger`, at
//! most) until every such agent reports done, so peers learn the outcome,
//! plans the committed trajectory from the scorer cache, publishes it, and
//! writes `agent-<id>.json`.
//!
//! **Membership**: a peer whose liveliness token vanishes while its last
//! report was converged on our digest has *finished* (it agreed, then
//! exited); otherwise it is *dead* and its tasks are re-auctioned
//! (`CbbaAgent::mark_dead`). A token that reappears is a restart:
//! `mark_alive`, and the restarted process counts above what we remember
//! (its counter floor is unix milliseconds). A token that vanishes while
//! the peer was unheard (never, or for `split_after / 2`) counts as
//! unreachable, not dead: the far side of a partition finishing. A peer unheard, directly or by
//! gossip, for `--split-after` is *unreachable* (a partition that did not
//! heal): treated as dead for the auction, listed in the result, status
//! `Split`. Hearing it again undoes that.

use crate::result::{AgentResult, AgentStatus, Counters, LegResult, TaskView};
use crate::transport::{Inbound, Transport};
use crate::wire::{Gossip, Keys, StateMessage, WIRE_VERSION};
use crate::{AgentConfig, AgentError, Result};
use cbba::{AnyScorer, CbbaAgent, Scorer};
use netem::Netem;
use std::collections::BTreeSet;
use std::future::Future;
use std::path::Path;
use std::time::{Duration, SystemTime, UNIX_EPOCH};
use tokio::sync::mpsc;
use tokio::time::{Instant, MissedTickBehavior};
use tracing::{debug, info, warn};

/// Liveliness of a peer as seen through its token.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Liveness {
    /// No token seen yet.
    Unknown,
    Present,
    /// The token went at this unix time (ms).
    Vanished(u64),
}

struct State {
    cfg: AgentConfig,
    me: usize,
    n: usize,
    mission_hash: u64,
    cbba: CbbaAgent,
    scorer: AnyScorer,
    start: Instant,
    /// Latest self-report of every agent (ours at `me`).
    view: Vec<Gossip>,
    /// When `view[k]` last advanced (start until then).
    advanced: Vec<Instant>,
    /// Counter and digest of the latest direct message of each neighbour.
    latest: Vec<Option<(u64, u64)>>,
    liveness: Vec<Liveness>,
    dead: BTreeSet<usize>,
    finished: BTreeSet<usize>,
    unreachable: BTreeSet<usize>,
    /// (digest, bundle) at the last change, and when.
    fingerprint: (u64, Vec<usize>),
    last_change: Instant,
    converged: bool,
    done: bool,
    counters: Counters,
}

/// Runs one agent until it is done, times out or `shutdown` resolves.
/// Returns the result it also wrote to `<out>/agent-<id>.json`.
pub async fn run(cfg: AgentConfig, shutdown: impl Future<Output = ()>) -> Result<AgentResult> {
    cfg.validate()?;
    std::fs::create_dir_all(&cfg.out).map_err(|source| AgentError::Io {
        path: cfg.out.clone(),
        source,
    })?;
    let start = Instant::now();
    let me = cfg.id;
    let scenario = &cfg.scenario;
    let keys = Keys::new(&scenario.mission.name);
    let mission_hash = scenario.mission_hash();
    let n = scenario.agents.len();
    info!(
        id = me,
        mission = %scenario.mission.name,
        hash = format!("{mission_hash:016x}"),
        listen = %cfg.listen,
        connect = ?cfg.connect,
        netem = ?cfg.netem,
        "starting"
    );

    let (in_tx, mut in_rx) = mpsc::unbounded_channel();
    let transport = Transport::open(&cfg, &keys, in_tx).await?;
    let (net, mut net_rx) =
        Netem::<Vec<u8>>::new(cfg.netem.clone(), scenario.mission.seed, me, start);

    // Building the scorer may build the world graph: CPU work off the
    // reactor (zenoh discovery proceeds on its own threads meanwhile).
    let mut cbba = CbbaAgent::new(cbba::AgentConfig::from_scenario(scenario, me)?)?;
    cbba.set_counter_floor(unix_ms());
    let scorer = tokio::task::block_in_place(|| AnyScorer::from_scenario(scenario, me, None))?;
    info!(after_s = start.elapsed().as_secs_f64(), "scorer ready");

    let mut st = State {
        me,
        n,
        mission_hash,
        cbba,
        scorer,
        start,
        view: vec![Gossip::default(); n],
        advanced: vec![start; n],
        latest: vec![None; n],
        liveness: vec![Liveness::Unknown; n],
        dead: BTreeSet::new(),
        finished: BTreeSet::new(),
        unreachable: BTreeSet::new(),
        fingerprint: (0, vec![]),
        last_change: start,
        converged: false,
        done: false,
        counters: Counters::default(),
        cfg,
    };
    st.rebuild();
    info!(
        after_s = start.elapsed().as_secs_f64(),
        bundle = ?st.cbba.bundle(),
        "first bundle"
    );
    st.fingerprint = st.fingerprint_now();
    st.last_change = Instant::now();
    st.publish(&transport).await;

    let mut heartbeat = tokio::time::interval(Duration::from_millis(
        st.cfg.scenario.comms.heartbeat_ms.max(1),
    ));
    heartbeat.set_missed_tick_behavior(MissedTickBehavior::Delay);
    let deadline = start + st.cfg.timeout;
    let mut done_at: Option<Instant> = None;
    tokio::pin!(shutdown);

    let quiet = Duration::from_millis(st.cfg.scenario.comms.quiet_ms);
    let status = loop {
        // Wake when the quiet period ends rather than at the next heartbeat.
        let quiet_at = st.last_change + quiet;
        let quiet_pending = !st.converged && quiet_at > Instant::now();
        let reported = (st.converged, st.done);
        tokio::select! {
            _ = tokio::time::sleep_until(quiet_at), if quiet_pending => {}
            _ = &mut shutdown => break AgentStatus::Interrupted,
            _ = tokio::time::sleep_until(deadline) => break AgentStatus::Timeout,
            Some(inbound) = in_rx.recv() => {
                match inbound {
                    Inbound::State { key_id, bytes } => {
                        if key_id >= st.n {
                            st.counters.messages_rejected += 1;
                            debug!(key_id, "state from an id outside the scenario");
                        } else if !st.cfg.scenario.linked(me, key_id) {
                            st.counters.messages_ignored += 1;
                        } else {
                            net.push(key_id, bytes);
                        }
                    }
                    Inbound::BadKey(key) => {
                        st.counters.messages_rejected += 1;
                        debug!(%key, "state sample on a key without an agent id");
                    }
                    Inbound::Alive { id, present } => {
                        if id < st.n && st.on_liveliness(id, present) {
                            st.publish(&transport).await;
                        }
                    }
                }
            }
            Some((src, bytes)) = net_rx.recv() => {
                if st.on_state(src, &bytes) {
                    st.publish(&transport).await;
                }
            }
            _ = heartbeat.tick() => {
                st.check_membership();
                st.on_change_check();
                st.publish(&transport).await;
            }
        }
        st.on_change_check();
        st.update_convergence();
        if (st.converged && !reported.0) || (st.done && !reported.1) {
            // Tell peers at once: their done check waits on our report.
            st.publish(&transport).await;
        }
        if st.done {
            let at = *done_at.get_or_insert_with(Instant::now);
            let all_done = st
                .required()
                .iter()
                .all(|&k| st.finished.contains(&k) || st.view[k].done);
            if all_done || at.elapsed() >= st.cfg.linger {
                break if st.unreachable.is_empty() {
                    AgentStatus::Done
                } else {
                    AgentStatus::Split
                };
            }
        } else {
            done_at = None;
        }
    };
    // One last message so peers see the final report.
    st.publish(&transport).await;
    let ns = net.stats();
    st.counters.netem_dropped = ns.dropped();
    st.counters.netem_delayed = ns.delayed;
    st.counters.netem_duplicated = ns.duplicated;
    st.counters.netem_dropped_loss = ns.dropped_loss;
    st.counters.netem_dropped_burst = ns.dropped_burst;
    st.counters.netem_dropped_partition = ns.dropped_partition;
    st.counters.netem_reordered = ns.reordered;

    let result = st.result(status);
    let plan = serde_json::to_vec(&result.legs).unwrap_or_default();
    if let Err(e) = transport.publish_plan(plan).await {
        warn!("{e}");
    }
    write_result(&st.cfg.out, me, &result)?;
    info!(
        status = ?result.status,
        digest = %result.digest,
        path = ?result.path,
        converged_after_s = result.converged_after_s,
        counters = ?result.counters,
        "finished"
    );
    transport.close().await;
    Ok(result)
}

fn unix_ms() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_millis() as u64)
        .unwrap_or(0)
}

impl State {
    fn fingerprint_now(&self) -> (u64, Vec<usize>) {
        (self.cbba.digest(), self.cbba.bundle().to_vec())
    }

    /// Builds the bundle (CPU work: off the reactor).
    fn rebuild(&mut self) {
        let (cbba, scorer) = (&mut self.cbba, &mut self.scorer);
        tokio::task::block_in_place(|| cbba.build_bundle(scorer));
    }

    /// Notes a change of (y, z, bundle): restarts the quiet period.
    fn on_change_check(&mut self) -> bool {
        let now = self.fingerprint_now();
        if now != self.fingerprint {
            self.fingerprint = now;
            self.last_change = Instant::now();
            self.converged = false;
            if self.done {
                info!("state changed after agreement: resuming");
            }
            self.done = false;
            true
        } else {
            false
        }
    }

    /// Agents whose agreement we need: all but us, the dead and the unreachable.
    fn required(&self) -> Vec<usize> {
        (0..self.n)
            .filter(|&k| k != self.me && !self.dead.contains(&k) && !self.unreachable.contains(&k))
            .collect()
    }

    fn update_convergence(&mut self) {
        let digest = self.cbba.digest();
        let quiet =
            self.last_change.elapsed() >= Duration::from_millis(self.cfg.scenario.comms.quiet_ms);
        let neighbours_agree = self
            .cfg
            .scenario
            .neighbours(self.me)
            .into_iter()
            .filter(|k| {
                !self.dead.contains(k)
                    && !self.unreachable.contains(k)
                    && !self.finished.contains(k)
            })
            .all(|k| self.latest[k].is_some_and(|(_, d)| d == digest));
        let converged = quiet && neighbours_agree;
        if converged != self.converged {
            debug!(converged, digest = format!("{digest:016x}"), "convergence");
            self.converged = converged;
        }
        let done = converged
            && self
                .required()
                .iter()
                .all(|&k| self.view[k].converged && self.view[k].digest == digest);
        if done && !self.done {
            info!(
                digest = format!("{digest:016x}"),
                after_s = self.start.elapsed().as_secs_f64(),
                "every agent converged on our digest"
            );
        }
        self.done = done;
    }

    /// A state sample that went through netem. Returns whether to publish.
    fn on_state(&mut self, src: usize, bytes: &[u8]) -> bool {
        let n_tasks = self.cfg.scenario.tasks.len();
        let msg = match StateMessage::decode(bytes, src, self.mission_hash, self.n, n_tasks) {
            Ok(m) => m,
            Err(e) => {
                self.counters.messages_rejected += 1;
                debug!(src, "rejected: {e}");
                return false;
            }
        };
        self.counters.messages_received += 1;
        let now = Instant::now();
        if let Liveness::Vanished(at_ms) = self.liveness[src] {
            // Counters start at the process's unix milliseconds and grow
            // ~10/s, so a counter above the vanishing time is a new
            // incarnation whose token came before the old one's deletion;
            // anything else is a late message of the old one: no revival.
            if msg.cbba.counter > at_ms {
                info!(agent = src, "messages of a restarted peer: alive");
                self.liveness[src] = Liveness::Present;
                self.finished.remove(&src);
                self.dead.remove(&src);
                self.unreachable.remove(&src);
                self.cbba.mark_alive(src);
            }
        } else if self.unreachable.remove(&src) || self.dead.remove(&src) {
            info!(agent = src, "heard again: reachable");
            self.cbba.mark_alive(src);
        }
        for (k, g) in msg.gossip.iter().enumerate() {
            if k != self.me && self.view[k].merge(g) {
                self.advanced[k] = now;
            }
        }
        if self.latest[src].is_none_or(|(c, _)| msg.cbba.counter > c) {
            self.latest[src] = Some((msg.cbba.counter, msg.digest));
        }
        if self.cbba.handle_message(&msg.cbba) {
            let t = Instant::now();
            self.rebuild();
            debug!(src, rebuild_s = t.elapsed().as_secs_f64(), bundle = ?self.cbba.bundle(), "consensus changed the state");
        }
        self.on_change_check()
    }

    /// A liveliness change. Returns whether to publish.
    fn on_liveliness(&mut self, k: usize, present: bool) -> bool {
        if present {
            let was = self.liveness[k];
            self.liveness[k] = Liveness::Present;
            if matches!(was, Liveness::Vanished(_)) {
                info!(agent = k, "liveliness back: restarted peer rejoins");
                self.dead.remove(&k);
                self.finished.remove(&k);
                self.cbba.mark_alive(k);
                self.advanced[k] = Instant::now();
            }
            return false;
        }
        self.liveness[k] = Liveness::Vanished(unix_ms());
        let g = self.view[k];
        if (g.converged || g.done) && g.digest == self.cbba.digest() {
            info!(agent = k, "liveliness gone after agreeing: finished");
            self.finished.insert(k);
            return false;
        }
        let unheard =
            self.view[k].counter == 0 || self.advanced[k].elapsed() >= self.cfg.split_after / 2;
        if unheard {
            // The other side of a partition giving up on us: it was
            // unreachable long before its token went.
            warn!(agent = k, "liveliness gone while unheard: unreachable");
            self.unreachable.insert(k);
        } else {
            warn!(agent = k, "liveliness gone: dead, re-auctioning its tasks");
            self.dead.insert(k);
        }
        if self.cbba.mark_dead(k) {
            self.rebuild();
        }
        self.on_change_check()
    }

    /// Peers unheard for `split_after` become unreachable.
    fn check_membership(&mut self) {
        for k in 0..self.n {
            if k == self.me
                || self.dead.contains(&k)
                || self.finished.contains(&k)
                || self.unreachable.contains(&k)
            {
                continue;
            }
            if self.advanced[k].elapsed() >= self.cfg.split_after {
                warn!(
                    agent = k,
                    unheard_s = self.advanced[k].elapsed().as_secs_f64(),
                    "unreachable: finishing without it"
                );
                self.unreachable.insert(k);
                if self.cbba.mark_dead(k) {
                    self.rebuild();
                }
            }
        }
    }

    async fn publish(&mut self, transport: &Transport) {
        let cbba = self.cbba.message();
        let digest = cbba.digest();
        self.view[self.me] = Gossip {
            counter: cbba.counter,
            digest,
            converged: self.converged,
            done: self.done,
        };
        let msg = StateMessage {
            version: WIRE_VERSION,
            mission_hash: self.mission_hash,
            cbba,
            digest,
            gossip: self.view.clone(),
        };
        match transport.publish_state(msg.encode()).await {
            Ok(()) => self.counters.messages_sent += 1,
            Err(e) => warn!("{e}"),
        }
    }

    fn result(&mut self, status: AgentStatus) -> AgentResult {
        let scenario = &self.cfg.scenario;
        let name = |j: usize| scenario.tasks[j].name.clone();
        let committed = tokio::task::block_in_place(|| self.cbba.committed(&mut self.scorer));
        let plans = self.scorer.leg_plans(&committed.path);
        let legs: Vec<LegResult> = committed
            .legs
            .iter()
            .enumerate()
            .map(|(i, leg)| {
                let plan = plans.as_ref().and_then(|p| p.get(i));
                LegResult {
                    task: name(leg.task),
                    depart: leg.departure.time,
                    arrival: plan.map_or(leg.arrival_time, |p| p.arrival_time),
                    bid_arrival: leg.arrival_time,
                    cost: leg.cost,
                    lower_bound: plan.map_or(leg.cost, |p| p.lower_bound),
                    control_points: plan.map_or_else(
                        || {
                            // Straight line: one segment, depart → meet.
                            let d = leg.departure;
                            let p = scenario.tasks[leg.task].position_at(leg.arrival_time);
                            vec![vec![
                                [d.position[0], d.position[1], d.position[2], d.time],
                                [p[0], p[1], p[2], leg.arrival_time],
                            ]]
                        },
                        |p| p.control_points.clone(),
                    ),
                }
            })
            .collect();
        let finish_time = committed.path.last().map_or(0.0, |&j| {
            committed.finish_time() + scenario.tasks[j].duration
        });
        let stats = self.scorer.stats();
        self.counters.gcs_solves = stats.solves;
        self.counters.cache_hits = stats.cache_hits;
        let agent = &scenario.agents[self.me];
        AgentResult {
            id: self.me,
            name: agent.name.clone(),
            mission: scenario.mission.name.clone(),
            mission_hash: format!("{:016x}", self.mission_hash),
            status,
            bundle: self.cbba.bundle().iter().map(|&j| name(j)).collect(),
            path: committed.path.iter().map(|&j| name(j)).collect(),
            arrivals: committed.arrivals.clone(),
            finish_time,
            legs,
            tasks: (0..scenario.tasks.len())
                .map(|j| TaskView {
                    task: name(j),
                    winner: self.cbba.z()[j],
                    bid: self.cbba.y()[j],
                })
                .collect(),
            digest: format!("{:016x}", self.cbba.digest()),
            dead: self.dead.iter().copied().collect(),
            unreachable: self.unreachable.iter().copied().collect(),
            counters: self.counters.clone(),
            converged_after_s: (self.last_change - self.start).as_secs_f64(),
            wall_time_s: self.start.elapsed().as_secs_f64(),
        }
    }
}

/// Writes `<out>/agent-<id>.json` (via a temporary file and a rename, so
/// readers never see half a file).
pub fn write_result(out: &Path, id: usize, result: &AgentResult) -> Result<()> {
    let path = out.join(format!("agent-{id}.json"));
    let tmp = out.join(format!(".agent-{id}.json.tmp"));
    let json = serde_json::to_vec_pretty(result).unwrap_or_default();
    std::fs::write(&tmp, json)
        .and_then(|()| std::fs::rename(&tmp, &path))
        .map_err(|source| AgentError::Io { path, source })
}
