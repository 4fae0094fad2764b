//! The driver (docs/DESIGN.md §6): a thin async loop around the pure
//! [`Node`]. It owns the I/O the node must not: the zenoh transport, the
//! netem layer, the bundle worker thread, the clock, signals and the result file.
//!
//! ```text
//! zenoh sample ─► admit (topology) ─► netem ─► Node::step(State)
//! liveliness   ─────────────────────────────► Node::step(Alive)
//! worker       ─────────────────────────────► Node::step(Built)
//! heartbeat, end of quiet period ───────────► Node::tick
//! shutdown, --timeout ──────────────────────► Node::stop
//! actions: Publish → zenoh put; Build/Abandon → worker; Finish → result
//! ```
//!
//! The loop never plans and never waits on the worker, so heartbeats,
//! messages, liveliness, shutdown and `--timeout` are served while a leg
//! solve runs. It measures the gap between two of its own publications
//! (`max_publish_gap_ms` in the result).

use crate::inbox::{Inbox, InboxStats};
use crate::node::{Action, Duplicate, Event, Mismatch, Node, NodeConfig, NodeCounters};
use crate::transport::{Inbound, Transport};
use crate::wire::{Incarnation, Keys};
use crate::worker::{plan_points, BundleWorker, Commit, Report};
use crate::{AgentConfig, AgentError, Result, Security};
use cbba::CbbaAgent;
use cbba_results::{
    duplicate_result_path, write_result, write_result_at, AgentResult, AgentStatus, BundleChange,
    Counters, DeclineReason, DeclinedTask, TaskView,
};
use netem::{Netem, StatsSnapshot};
use std::future::Future;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};
use tokio::sync::mpsc;
use tokio::time::MissedTickBehavior;
use tracing::{info, warn};

/// How long a stopping agent (interrupted, timed out) waits for the
/// worker to hand over a commit it does not have yet.
const STOP_COMMIT_WAIT: Duration = Duration::from_millis(30);

/// Runs one agent until it is done, times out or `shutdown` resolves.
/// Returns the result it also wrote to `<out>/agent-<id>.json`.
pub async fn run(cfg: AgentConfig, shutdown: impl Future<Output = ()>) -> Result<AgentResult> {
    cfg.validate()?;
    std::fs::create_dir_all(&cfg.out).map_err(|source| AgentError::Io {
        path: cfg.out.clone(),
        source,
    })?;
    let start = Instant::now();
    let unix_start = unix_ms();
    let me = cfg.id;
    let scenario = &cfg.scenario;
    let keys = Keys::new(&scenario.mission.name);
    info!(
        id = me,
        mission = %scenario.mission.name,
        hash = format!("{:016x}", scenario.mission_hash()),
        listen = %cfg.listen,
        connect = ?cfg.connect,
        netem = ?cfg.netem,
        transport = ?cfg.security.kind(),
        "starting"
    );
    if cfg.security == Security::Insecure {
        warn!("INSECURE: plain TCP, no authentication (--insecure): any local process can publish as any agent");
    }
    let mut cbba_cfg = cbba::CbbaConfig::from_scenario(scenario, me)?;
    cbba_cfg.bundle.threads = cfg.threads;
    let mut cbba = CbbaAgent::new(cbba_cfg)?;
    cbba.set_counter_floor(unix_start);
    let incarnation = Incarnation::fresh(unix_start);
    info!(%incarnation, "incarnation");
    let mut node_cfg = NodeConfig::from_scenario(scenario, me, cfg.split_after, cfg.linger);
    node_cfg.incarnation = incarnation;
    node_cfg.validate().map_err(|message| AgentError::Arg {
        flag: "--id".into(),
        message,
    })?;

    let (in_tx, mut in_rx) = mpsc::unbounded_channel();
    let inbox = Inbox::new(scenario.agents.len());
    let plans = Inbox::new(scenario.agents.len());
    let transport = Transport::open(&cfg, &keys, inbox.clone(), plans.clone(), in_tx).await?;
    let (net, mut net_rx) = Netem::<Wire>::new(
        cfg.netem.clone(),
        scenario.mission.seed,
        me,
        tokio::time::Instant::from_std(start),
    );
    // The scorer (and the world graph) is built on the worker thread:
    // the agent publishes while it is built.
    let (worker, mut reports) =
        BundleWorker::spawn(scenario.clone(), me).map_err(|source| AgentError::Io {
            path: "planner thread".into(),
            source,
        })?;
    let mut node = Node::new(node_cfg, cbba, start, unix_start);
    let mut d = Driver {
        transport: &transport,
        worker,
        last_publish: None,
        max_gap: Duration::ZERO,
        sent: 0,
        last_commit: None,
    };

    let mut heartbeat =
        tokio::time::interval(Duration::from_millis(scenario.comms.heartbeat_ms.max(1)));
    heartbeat.set_missed_tick_behavior(MissedTickBehavior::Delay);
    heartbeat.tick().await; // the first tick is immediate; start() publishes
    let deadline = tokio::time::Instant::from_std(start + cfg.timeout);
    tokio::pin!(shutdown);

    let mut finished = d.carry(node.start(Instant::now())).await;
    let status = loop {
        if let Some(s) = finished {
            break s;
        }
        let wake = node.wake_at(Instant::now());
        let actions = tokio::select! {
            _ = &mut shutdown => node.stop(AgentStatus::Interrupted),
            _ = tokio::time::sleep_until(deadline) => node.stop(AgentStatus::Timeout),
            _ = inbox.ready() => {
                for _ in 0..inbox.take_rejected() {
                    node.reject();
                }
                // One message per turn: the other branches stay served.
                match inbox.take() {
                    // Not through netem: no link of ours carried it.
                    Some((key_id, bytes)) if key_id == me => {
                        node.step(Event::OwnKey { bytes }, Instant::now())
                    }
                    Some((key_id, bytes)) => {
                        if node.admit(key_id) {
                            net.push(key_id, Wire::State(bytes));
                        }
                        Vec::new()
                    }
                    None => Vec::new(),
                }
            }
            _ = plans.ready() => {
                for _ in 0..plans.take_rejected() {
                    node.reject();
                }
                match plans.take() {
                    // Our plan publisher sends only to other sessions.
                    Some((key_id, _)) if key_id == me => {
                        node.reject();
                        Vec::new()
                    }
                    Some((key_id, bytes)) => {
                        if node.admit(key_id) {
                            net.push(key_id, Wire::Plans(bytes));
                        }
                        Vec::new()
                    }
                    None => Vec::new(),
                }
            }
            Some(inbound) = in_rx.recv() => match inbound {
                Inbound::Alive { id, present } => {
                    node.step(Event::Alive { id, present }, Instant::now())
                }
                Inbound::Foreign { mission, id } => {
                    node.step(Event::ForeignAlive { mission, id }, Instant::now())
                }
            },
            Some((src, wire)) = net_rx.recv() => match wire {
                Wire::State(bytes) => node.step(Event::State { src, bytes }, Instant::now()),
                Wire::Plans(bytes) => node.step(Event::Plans { src, bytes }, Instant::now()),
            },
            report = reports.recv() => match report {
                Some(Report::Ready { secs }) => {
                    info!(scorer_s = secs, "planner ready");
                    Vec::new()
                }
                Some(Report::Built { gen, agent, commit, secs }) => {
                    d.worker.reported(gen);
                    let plan = commit.as_ref().map(|c| c.points.clone());
                    if commit.is_some() {
                        d.last_commit = commit;
                    }
                    tracing::debug!(gen, secs, used = agent.is_some(), "build back");
                    node.step(Event::Built { gen, agent, plan }, Instant::now())
                }
                Some(Report::Committed(c)) => {
                    d.last_commit = Some(c);
                    Vec::new()
                }
                Some(Report::Failed(e)) => {
                    transport.close().await;
                    return Err(e.into());
                }
                None => {
                    transport.close().await;
                    return Err(AgentError::Planner("the planner thread died".into()));
                }
            },
            _ = heartbeat.tick() => node.tick(Instant::now()),
            _ = sleep_until_opt(wake), if wake.is_some() => node.tick(Instant::now()),
        };
        finished = d.carry(actions).await;
    };
    info!(?status, after_s = start.elapsed().as_secs_f64(), "stopping");
    let nc = node.counters();
    info!(
        rejected = nc.rejected,
        ahead_of_clock = nc.rejected_ahead,
        bid_above_bound = nc.rejected_bid,
        superseded_in_inbox = inbox.stats().superseded,
        "input hardening"
    );
    d.worker.abandon_all();
    let commit = d.final_commit(&node, status, &mut reports).await;
    let counters = result_counters(
        d.sent,
        &node.counters(),
        &net.stats(),
        &inbox.stats(),
        commit.as_ref(),
    );
    let result = result(&cfg, &node, status, commit, counters, d.max_gap, start);
    let misconfigured = matches!(status, AgentStatus::DuplicateId | AgentStatus::WrongMission);
    if !misconfigured {
        // The final book, with the trajectory reported (observers read it).
        let points = plan_points(
            scenario.agents[me].start,
            &result.legs,
            scenario.mission.horizon,
        );
        let book = node.final_plans(points, Instant::now());
        if let Err(e) = transport.publish_plan(book.encode()).await {
            warn!("{e}");
        }
    }
    if let Some(e) = result
        .duplicate_id
        .iter()
        .chain(&result.config_mismatch)
        .next()
    {
        tracing::error!("{e}");
    }
    if status == AgentStatus::DuplicateId {
        // The older process owns agent-<id>.json.
        let path = duplicate_result_path(&cfg.out, me, incarnation.nonce);
        write_result_at(&path, &result)?;
    } else {
        write_result(&cfg.out, me, &result)?;
    }
    info!(
        status = ?result.status,
        digest = %result.digest,
        path = ?result.path,
        converged_after_s = result.converged_after_s,
        first_bundle_s = result.first_bundle_s,
        agreed_after_s = result.agreed_after_s,
        max_publish_gap_ms = result.max_publish_gap_ms,
        counters = ?result.counters,
        "finished"
    );
    transport.close().await;
    Ok(result)
}

/// The I/O side of the loop: carries out the node's actions.
struct Driver<'a> {
    transport: &'a Transport,
    /// The bundle-building thread: builds, abandons and commits go to it.
    worker: BundleWorker,
    /// When we last published (for the gap).
    last_publish: Option<Instant>,
    /// Largest gap between two publications so far.
    max_gap: Duration,
    /// State messages published.
    sent: u64,
    /// The trajectory of the last finished build.
    last_commit: Option<Commit>,
}

impl Driver<'_> {
    /// Carries out `actions` in order; returns the status of a `Finish`.
    async fn carry(&mut self, actions: Vec<Action>) -> Option<AgentStatus> {
        let mut finish = None;
        for a in actions {
            match a {
                Action::Publish(msg) => match self.transport.publish_state(msg.encode()).await {
                    Ok(()) => {
                        let now = Instant::now();
                        if let Some(t) = self.last_publish {
                            self.max_gap = self.max_gap.max(now - t);
                        }
                        self.last_publish = Some(now);
                        self.sent += 1;
                    }
                    Err(e) => warn!("{e}"),
                },
                Action::Build {
                    gen,
                    agent,
                    reserve,
                } => self.worker.build(gen, agent, reserve),
                Action::PublishPlans(book) => {
                    if let Err(e) = self.transport.publish_plan(book.encode()).await {
                        warn!("{e}");
                    }
                }
                Action::Abandon { gen } => self.worker.abandon(gen),
                Action::Finish(s) => finish = Some(s),
            }
        }
        finish
    }

    /// The committed trajectory to report: the last build's when it is of
    /// the final state; otherwise asked of the worker (done or split:
    /// waited for, bounded by `--timeout`; interrupted or timed out: only
    /// if it answers at once, else the last build's).
    async fn final_commit(
        &mut self,
        node: &Node,
        status: AgentStatus,
        reports: &mut mpsc::UnboundedReceiver<Report>,
    ) -> Option<Commit> {
        if matches!(status, AgentStatus::DuplicateId | AgentStatus::WrongMission) {
            // Not this process's plan to report.
            return None;
        }
        let cbba = node.cbba();
        let current = |c: &Commit| c.bundle == cbba.bundle() && c.path == cbba.path();
        if self.last_commit.as_ref().is_some_and(current) {
            return self.last_commit.take();
        }
        let wait = match status {
            AgentStatus::DuplicateId | AgentStatus::WrongMission => return None,
            AgentStatus::Done | AgentStatus::Split => Duration::from_secs(30),
            // A build still runs there: its next answer would be late.
            AgentStatus::Timeout | AgentStatus::Interrupted if self.worker.busy() => {
                return self.last_commit.take();
            }
            AgentStatus::Timeout | AgentStatus::Interrupted => STOP_COMMIT_WAIT,
        };
        self.worker.commit(Box::new(cbba.clone()));
        let got = tokio::time::timeout(wait, async {
            while let Some(r) = reports.recv().await {
                if let Report::Committed(c) = r {
                    return Some(c);
                }
            }
            None
        })
        .await;
        match got {
            Ok(Some(c)) => Some(c),
            _ => {
                warn!("no commit of the final state from the planner: reporting the last build's");
                self.last_commit.take()
            }
        }
    }
}

/// What netem carries: state messages and plan books, still encoded.
#[derive(Debug, Clone)]
enum Wire {
    State(Vec<u8>),
    Plans(Vec<u8>),
}

async fn sleep_until_opt(at: Option<Instant>) {
    match at {
        Some(t) => tokio::time::sleep_until(tokio::time::Instant::from_std(t)).await,
        None => std::future::pending().await,
    }
}

fn unix_ms() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_millis() as u64)
        .unwrap_or(0)
}

/// The result's counters, each from the part that counts it: the driver
/// (publications), the node (inputs and builds), netem, the inbox, and
/// the committed state's planner (zero without a commit).
fn result_counters(
    sent: u64,
    node: &NodeCounters,
    net: &StatsSnapshot,
    inbox: &InboxStats,
    commit: Option<&Commit>,
) -> Counters {
    let planned = commit.map(|c| c.stats).unwrap_or_default();
    let built = commit.map(|c| c.bundle_stats).unwrap_or_default();
    Counters {
        messages_sent: sent,
        messages_received: node.received,
        messages_rejected: node.rejected,
        messages_ignored: node.ignored,
        rejected_ahead: node.rejected_ahead,
        rejected_bid: node.rejected_bid,
        rejected_foreign: node.rejected_foreign,
        rejected_duplicate: node.rejected_duplicate,
        rejected_own_key: node.rejected_own_key,
        builds: node.builds,
        builds_abandoned: node.abandoned,
        builds_adopted_stale: node.adopted_stale,
        netem_dropped: net.dropped(),
        netem_delayed: net.delayed,
        netem_duplicated: net.duplicated,
        netem_dropped_loss: net.dropped_loss,
        netem_dropped_burst: net.dropped_burst,
        netem_dropped_partition: net.dropped_partition,
        netem_reordered: net.reordered,
        inbox_superseded: inbox.superseded,
        gcs_solves: planned.solves,
        cache_hits: planned.cache_hits,
        bid_candidates: built.candidates,
        bid_solved: built.solved,
        bid_pruned: built.pruned,
    }
}

/// The result file's content.
fn result(
    cfg: &AgentConfig,
    node: &Node,
    status: AgentStatus,
    commit: Option<Commit>,
    counters: Counters,
    max_gap: Duration,
    start: Instant,
) -> AgentResult {
    let scenario = &cfg.scenario;
    let name = |j: usize| scenario.tasks[j].name.clone();
    let cbba = node.cbba();
    let commit = commit.unwrap_or(Commit {
        bundle: vec![],
        path: vec![],
        arrivals: vec![],
        finish_time: 0.0,
        legs: vec![],
        stats: Default::default(),
        bundle_stats: Default::default(),
        declined: vec![],
        points: vec![],
    });
    let agent = &scenario.agents[cfg.id];
    AgentResult {
        id: cfg.id,
        name: agent.name.clone(),
        mission: scenario.mission.name.clone(),
        mission_hash: format!("{:016x}", scenario.mission_hash()),
        status,
        bundle: commit.bundle.iter().map(|&j| name(j)).collect(),
        path: commit.path.iter().map(|&j| name(j)).collect(),
        arrivals: commit.arrivals,
        finish_time: commit.finish_time,
        legs: commit.legs,
        tasks: (0..scenario.tasks.len())
            .map(|j| TaskView {
                task: name(j),
                winner: cbba.z()[j],
                bid: cbba.y()[j],
            })
            .collect(),
        digest: format!("{:016x}", cbba.digest()),
        dead: node.dead(),
        restarted: node.restarted(),
        unreachable: node.unreachable(),
        counters,
        converged_after_s: node.converged_after_s(),
        first_bundle_s: node.first_bundle_s(),
        agreed_after_s: node.agreed_after_s(),
        max_publish_gap_ms: max_gap.as_secs_f64() * 1e3,
        wall_time_s: start.elapsed().as_secs_f64(),
        transport: Some(cfg.security.kind()),
        incarnation: node.incarnation().to_string(),
        longest_stall_s: node.longest_gap().as_secs_f64(),
        released_after_stall: node.released(),
        duplicate_id: node
            .duplicate()
            .map(|d| duplicate_text(cfg.id, node.incarnation(), d)),
        config_mismatch: node
            .mismatch()
            .filter(|_| status == AgentStatus::WrongMission)
            .map(|m| mismatch_text(cfg, m)),
        declined: (commit.declined.iter())
            .map(|&(j, d)| DeclinedTask {
                task: name(j),
                reason: match d {
                    cbba::Declined::NoFeasibleInsertion => DeclineReason::NoFeasibleInsertion,
                    cbba::Declined::NoPositiveScore => DeclineReason::NoPositiveScore,
                    cbba::Declined::Reserved => DeclineReason::Reserved,
                },
            })
            .collect(),
        bundle_changes: node
            .bundle_log()
            .map(|(at, b)| BundleChange {
                at_s: at.as_secs_f64(),
                bundle: b.iter().map(|&j| name(j)).collect(),
            })
            .collect(),
    }
}

/// The one-line account of a second process with our id.
pub(crate) fn duplicate_text(id: usize, own: Incarnation, d: Duplicate) -> String {
    if d.yielded {
        format!(
            "another process runs as agent {id} (incarnation {}, started earlier): this process (incarnation {own}) yielded and stopped; two processes were started with --id {id}",
            d.other
        )
    } else {
        format!(
            "a second process ran as agent {id} (incarnation {}, started later): it yields; this process (incarnation {own}) kept the id; two processes were started with --id {id}",
            d.other
        )
    }
}

/// The one-line config error of an agent whose peers run another mission.
pub(crate) fn mismatch_text(cfg: &AgentConfig, m: &Mismatch) -> String {
    let s = &cfg.scenario;
    let theirs = match m.digest {
        Some(d) => format!("scenario digest {d:016x}"),
        None => "seen by its liveliness token".into(),
    };
    format!(
        "peer {} runs mission `{}` ({theirs}) but this agent loaded mission `{}` (scenario digest {:016x}) from {}; no peer of this mission was heard (connected to {})",
        m.peer,
        m.mission,
        s.mission.name,
        s.mission_hash(),
        s.source.display(),
        if cfg.connect.is_empty() {
            "nothing".into()
        } else {
            cfg.connect.join(", ")
        }
    )
}
