//! The live view (docs/replay.md, "Live view"): a small local server that
//! joins a running mission's zenoh network as the read-only observer,
//! keeps what it hears per agent (its latest valid state message, its
//! liveliness, its committed plan) in a [`LiveSnapshot`], and streams it to
//! the replay page over Server-Sent Events.
//!
//! The server declares subscribers only (`state/*`, `plan/*`, liveliness
//! `alive/*`), never a publisher or a token; the agents' access control
//! would refuse one anyway, since the observer's certificate may only
//! subscribe (docs/security.md).

mod http;

use crate::model::round;
use crate::{agent_colour, Replay, ReplayAgent, ReplayTask, Result, ViewerError, ROUNDING};
use agent::{Identity, KeyFiles, Keys, StateMessage, MAX_MESSAGE_BYTES};
use scenario::Scenario;
use serde::Serialize;
use std::future::IntoFuture;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::mpsc::SyncSender;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use zenoh::sample::SampleKind;

/// Longest wait for opening the zenoh session, each declaration and the
/// close: a network that does not answer cannot hang the server.
const ZENOH_LIMIT: Duration = Duration::from_secs(10);

/// Room for zenoh's own headers above [`MAX_MESSAGE_BYTES`] (as the agents).
const ZENOH_HEADROOM: usize = 4096;

/// What `cbba-report live` is told.
#[derive(Debug, Clone)]
pub struct LiveOptions {
    /// The scenario the agents run.
    pub config: PathBuf,
    /// The mission's keys folder (`cbba-agent keys`): the server presents
    /// `observer.pem`. `None`: plain TCP, for missions run `--insecure`.
    pub keys: Option<PathBuf>,
    /// Zenoh endpoints to listen on (none by default).
    pub listen: Vec<String>,
    /// Zenoh endpoints to connect to; empty: every agent's default endpoint
    /// (`tls/127.0.0.1:<base_port + id>`, `tcp/` without keys).
    pub connect: Vec<String>,
    /// HTTP port on 127.0.0.1 (0: any free one).
    pub port: u16,
}

/// Everything the server knows, as the page receives it (`/state`, and the
/// first event of every stream).
#[derive(Debug, Clone, Serialize)]
pub struct LiveSnapshot {
    /// `[mission] name`.
    pub mission: String,
    /// Valid state messages received, all agents together.
    pub messages: u64,
    /// Samples dropped: undecodable, another mission's, failing validation,
    /// on a key without an agent id, or a plan that does not decode.
    pub rejected: u64,
    /// Whether the agents agree (see [`agreed`]).
    pub agreed: bool,
    /// Per task (scenario order) its current winner (see [`winners`]).
    pub winners: Vec<Option<usize>>,
    /// Per agent (by id) what was heard of it.
    pub agents: Vec<LiveAgent>,
    /// Per agent its newest committed plan heard (from its own plan book
    /// or a peer's), points rounded to [`ROUNDING`].
    pub plans: Vec<Option<LivePlan>>,
}

/// One agent's committed plan as the page draws it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LivePlan {
    /// Its owner's version of it: of two plans of one agent the higher is newer.
    pub version: u64,
    /// The agent whose plan book carried it.
    pub via: usize,
    /// Bezier curves of (x, y, z, t) control points, as the result files
    /// hold them (a polyline travels as its segments, degree 1).
    pub curves: Vec<Vec<[f64; 4]>>,
}

/// What the server heard of one agent.
#[derive(Debug, Clone, Serialize)]
pub struct LiveAgent {
    /// Agent id.
    pub id: usize,
    /// Its liveliness token: present, withdrawn, or never seen (`None`).
    pub alive: Option<bool>,
    /// Valid state messages received from it.
    pub messages: u64,
    /// Its latest valid state message (highest counter of its latest
    /// incarnation).
    pub state: Option<LiveState>,
}

/// One agent's latest state message, as the page shows it.
#[derive(Debug, Clone, Serialize)]
pub struct LiveState {
    /// Its message counter.
    pub counter: u64,
    /// Its process's incarnation (`start_ms-nonce`).
    pub incarnation: String,
    /// It was still building its bundle.
    pub bidding: bool,
    /// Its own gossip entry: its state was quiet and its neighbours agreed.
    pub converged: bool,
    /// Its own gossip entry: it knew everyone converged and is finishing.
    pub done: bool,
    /// `cbba::digest_of(y, z)` in hex (a u64 does not fit a JS number).
    pub digest: String,
    /// Winner per task as it knows it (z).
    pub winners: Vec<Option<usize>>,
    /// Winning bid per task as it knows it (y).
    pub bids: Vec<f64>,
    /// The tasks it holds itself (z = its id), in task order.
    pub bundle: Vec<usize>,
    /// Seconds since the server started when it arrived.
    pub at_s: f64,
}

/// One update on the event stream: an agent changed (`agent`) or its plan
/// came (`plan`); the totals ride along.
#[derive(Debug, Clone, Serialize)]
struct Update<'a> {
    messages: u64,
    rejected: u64,
    agreed: bool,
    winners: &'a [Option<usize>],
    id: usize,
    #[serde(skip_serializing_if = "Option::is_none")]
    agent: Option<&'a LiveAgent>,
    #[serde(skip_serializing_if = "Option::is_none")]
    plan: Option<&'a LivePlan>,
}

impl<'a> Update<'a> {
    fn of(s: &'a LiveSnapshot, id: usize) -> Update<'a> {
        Update {
            messages: s.messages,
            rejected: s.rejected,
            agreed: s.agreed,
            winners: &s.winners,
            id,
            agent: None,
            plan: None,
        }
    }
}

/// The shared state: the snapshot and the open event streams.
pub(crate) struct Hub {
    inner: Mutex<HubState>,
    started: Instant,
    hash: u64,
    n_tasks: usize,
    horizon: f64,
}

struct HubState {
    snap: LiveSnapshot,
    /// Per agent the incarnation of its latest message (a restarted process
    /// starts its counter again).
    incarnations: Vec<Option<agent::Incarnation>>,
    /// One sender per open event stream; a stream whose queue is full is
    /// dropped (the browser reconnects and gets a fresh snapshot).
    clients: Vec<SyncSender<Arc<str>>>,
}

/// Events queued per stream before a slow browser is cut off.
const CLIENT_QUEUE: usize = 4096;

/// One Server-Sent Event.
fn sse(event: &str, data: &impl Serialize) -> Arc<str> {
    let json = serde_json::to_string(data).unwrap_or_else(|_| "null".into());
    format!("event: {event}\ndata: {json}\n\n").into()
}

impl Hub {
    fn new(scenario: &Scenario) -> Hub {
        let n = scenario.agents.len();
        Hub {
            inner: Mutex::new(HubState {
                snap: LiveSnapshot {
                    mission: scenario.mission.name.clone(),
                    messages: 0,
                    rejected: 0,
                    agreed: false,
                    winners: vec![None; scenario.tasks.len()],
                    agents: (0..n)
                        .map(|id| LiveAgent {
                            id,
                            alive: None,
                            messages: 0,
                            state: None,
                        })
                        .collect(),
                    plans: vec![None; n],
                },
                incarnations: vec![None; n],
                clients: Vec::new(),
            }),
            started: Instant::now(),
            hash: scenario.mission_hash(),
            n_tasks: scenario.tasks.len(),
            horizon: scenario.mission.horizon,
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, HubState> {
        self.inner.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// A copy of everything known now.
    pub(crate) fn snapshot(&self) -> LiveSnapshot {
        self.lock().snap.clone()
    }

    /// Registers an event stream: its first event is the snapshot, taken
    /// under the same lock, so no update falls between the two.
    pub(crate) fn subscribe(&self) -> std::sync::mpsc::Receiver<Arc<str>> {
        let (tx, rx) = std::sync::mpsc::sync_channel(CLIENT_QUEUE);
        let mut h = self.lock();
        if tx.try_send(sse("snapshot", &h.snap)).is_ok() {
            h.clients.push(tx);
        }
        rx
    }

    fn broadcast(h: &mut HubState, event: Arc<str>) {
        h.clients.retain(|c| c.try_send(event.clone()).is_ok());
    }

    fn agent_update(h: &mut HubState, id: usize) {
        let s = &h.snap;
        let e = sse(
            "agent",
            &Update {
                agent: Some(&s.agents[id]),
                ..Update::of(s, id)
            },
        );
        Hub::broadcast(h, e);
    }

    fn reject(&self) {
        self.lock().snap.rejected += 1;
    }

    /// A sample on `state/<key_id>`.
    fn state(&self, key_id: usize, bytes: &[u8]) {
        let n = self.lock().snap.agents.len();
        let msg = match StateMessage::decode(bytes, key_id, self.hash, n, self.n_tasks) {
            Ok(m) => m,
            Err(_) => return self.reject(),
        };
        let at_s = self.started.elapsed().as_secs_f64();
        let mut h = self.lock();
        let newer = match (&h.incarnations[key_id], &h.snap.agents[key_id].state) {
            (Some(inc), Some(old)) if *inc == msg.incarnation => msg.cbba.counter > old.counter,
            // A later process of this id replaces the earlier one.
            (Some(inc), _) => msg.incarnation > *inc,
            (None, _) => true,
        };
        h.snap.messages += 1;
        h.snap.agents[key_id].messages += 1;
        if newer {
            h.incarnations[key_id] = Some(msg.incarnation);
            h.snap.agents[key_id].state = Some(live_state(&msg, at_s));
            refresh(&mut h.snap);
        }
        Hub::agent_update(&mut h, key_id);
    }

    /// A liveliness token of agent `id` appeared or vanished.
    fn alive(&self, id: usize, present: bool) {
        let mut h = self.lock();
        if id >= h.snap.agents.len() {
            h.snap.rejected += 1;
            return;
        }
        h.snap.agents[id].alive = Some(present);
        refresh(&mut h.snap);
        Hub::agent_update(&mut h, id);
    }

    /// A sample on `plan/<key_id>`: every plan in it newer than the one
    /// known replaces it.
    fn plan(&self, key_id: usize, bytes: &[u8]) {
        let n = self.lock().snap.agents.len();
        let plans = match decode_plan(bytes, key_id, self.hash, n, self.horizon) {
            Ok(p) => p,
            Err(_) => return self.reject(),
        };
        let mut h = self.lock();
        for (id, mut plan) in plans {
            if id >= n
                || h.snap.plans[id]
                    .as_ref()
                    .is_some_and(|p| p.version >= plan.version)
            {
                continue;
            }
            for x in plan.curves.iter_mut().flatten().flatten() {
                *x = round(*x, ROUNDING);
            }
            h.snap.plans[id] = Some(plan);
            let s = &h.snap;
            let e = sse(
                "plan",
                &Update {
                    plan: s.plans[id].as_ref(),
                    ..Update::of(s, id)
                },
            );
            Hub::broadcast(&mut h, e);
        }
    }
}

/// The plans one `plan/<key_id>` sample carries, by agent: the sender's
/// plan book (bincode, `agent::PlanBook::decode` with its limits and
/// checks), each polyline as its segments. The one place to change when
/// the plans' wire format changes.
pub fn decode_plan(
    bytes: &[u8],
    key_id: usize,
    mission_hash: u64,
    n_agents: usize,
    horizon: f64,
) -> std::result::Result<Vec<(usize, LivePlan)>, String> {
    let book = agent::PlanBook::decode(bytes, key_id, mission_hash, n_agents, horizon)
        .map_err(|e| e.to_string())?;
    Ok(book
        .entries
        .into_iter()
        .map(|e| {
            let curves = e.points.windows(2).map(|w| w.to_vec()).collect();
            let plan = LivePlan {
                version: e.version,
                via: key_id,
                curves,
            };
            (e.agent, plan)
        })
        .collect())
}

fn live_state(m: &StateMessage, at_s: f64) -> LiveState {
    let me = m.cbba.sender;
    let own = m.gossip.get(me).copied().unwrap_or_default();
    LiveState {
        counter: m.cbba.counter,
        incarnation: m.incarnation.to_string(),
        bidding: m.bidding,
        converged: own.converged,
        done: own.done,
        digest: format!("{:016x}", m.digest),
        winners: m.cbba.z.clone(),
        bids: m.cbba.y.clone(),
        bundle: (0..m.cbba.z.len())
            .filter(|&j| m.cbba.z[j] == Some(me))
            .collect(),
        at_s,
    }
}

/// Recomputes the derived fields after a change.
fn refresh(s: &mut LiveSnapshot) {
    s.winners = winners(&s.agents, s.winners.len());
    s.agreed = agreed(&s.agents);
}

/// The current winner of each task: the agent that holds it itself in its
/// latest message; when several do (the auction is not settled), the one
/// with the highest own bid, the lower id on a tie (CBBA's rule); `None`
/// when nobody does.
pub fn winners(agents: &[LiveAgent], n_tasks: usize) -> Vec<Option<usize>> {
    (0..n_tasks)
        .map(|j| {
            let mut best: Option<(usize, f64)> = None;
            for a in agents {
                let Some(s) = &a.state else { continue };
                if s.winners.get(j) != Some(&Some(a.id)) {
                    continue;
                }
                let bid = s.bids.get(j).copied().unwrap_or(0.0);
                if best.is_none_or(|(_, b)| bid > b) {
                    best = Some((a.id, bid));
                }
            }
            best.map(|(id, _)| id)
        })
        .collect()
}

/// Whether the agents agree: every agent that counts has been heard, none
/// of them is still bidding, and all their latest digests of (y, z) are
/// equal. An agent whose token vanished before it said it was done (it
/// crashed) does not count; one that finished and left does.
pub fn agreed(agents: &[LiveAgent]) -> bool {
    let counted: Vec<&LiveAgent> = agents
        .iter()
        .filter(|a| a.alive != Some(false) || a.state.as_ref().is_some_and(|s| s.done))
        .collect();
    let mut digest = None;
    !counted.is_empty()
        && counted.iter().all(|a| match &a.state {
            Some(s) if !s.bidding => *digest.get_or_insert(&s.digest) == &s.digest,
            _ => false,
        })
}

/// The zenoh configuration of the observer: a peer with multicast scouting
/// off, the given endpoints, fast connect retries (agents start later),
/// the agents' message size limit, and with keys mTLS presenting the
/// mission's `observer` certificate.
fn zenoh_config(opts: &LiveOptions, scenario: &Scenario) -> Result<zenoh::Config> {
    let scheme = if opts.keys.is_some() { "tls" } else { "tcp" };
    let connect = if opts.connect.is_empty() {
        (0..scenario.agents.len())
            .map(|i| {
                let port = scenario.comms.base_port as usize + i;
                if port > u16::MAX as usize {
                    return Err(ViewerError::Usage(format!(
                        "comms.base_port {} + agent id {i} is above 65535: pass --connect",
                        scenario.comms.base_port
                    )));
                }
                Ok(format!("{scheme}/127.0.0.1:{port}"))
            })
            .collect::<Result<Vec<_>>>()?
    } else {
        opts.connect.clone()
    };
    let json = |v: &[String]| serde_json::to_string(v).unwrap_or_else(|_| "[]".into());
    let mut c = zenoh::Config::default();
    for (key, value) in [
        ("mode", "\"peer\"".to_string()),
        ("scouting/multicast/enabled", "false".to_string()),
        ("scouting/delay", "0".to_string()),
        ("listen/endpoints", json(&opts.listen)),
        ("connect/endpoints", json(&connect)),
        (
            "connect/retry",
            "{period_init_ms: 100, period_max_ms: 1000, period_increase_factor: 2}".to_string(),
        ),
        (
            "transport/link/rx/max_message_size",
            (MAX_MESSAGE_BYTES + ZENOH_HEADROOM).to_string(),
        ),
    ] {
        c.insert_json5(key, &value)
            .map_err(|e| ViewerError::Usage(format!("zenoh config {key} = {value}: {e}")))?;
    }
    if let Some(dir) = &opts.keys {
        let files = KeyFiles::load(dir, scenario, Identity::Observer)
            .map_err(|e| ViewerError::Usage(format!("--keys: {e}")))?;
        agent::insert_tls(&mut c, &files).map_err(ViewerError::Usage)?;
    }
    Ok(c)
}

/// The page of the live view: the replay page with every agent at its
/// start and no run yet (the stream fills them in), over the horizon.
pub fn live_replay(scenario: &Scenario) -> Replay {
    Replay {
        mission: scenario.mission.name.clone(),
        horizon: scenario.mission.horizon,
        duration: scenario.mission.horizon.max(1.0),
        world: scenario.world.clone(),
        agents: scenario
            .agents
            .iter()
            .map(|spec| ReplayAgent {
                colour: agent_colour(spec.id),
                spec: spec.clone(),
                run: None,
                killed_at_s: None,
            })
            .collect(),
        tasks: scenario
            .tasks
            .iter()
            .map(|t| ReplayTask {
                spec: t.clone(),
                winner: None,
                bid: None,
                served_at: None,
                conflict: false,
            })
            .collect(),
        partitions: crate::model::partitions_of(scenario),
    }
}

/// A running live server: the observer's zenoh session and the HTTP
/// server on 127.0.0.1. Dropping it stops both.
pub struct LiveServer {
    addr: SocketAddr,
    hub: Arc<Hub>,
    http: Option<http::Server>,
    session: Option<zenoh::Session>,
    subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
    /// Declared last, dropped last: the session opens and closes on it.
    rt: tokio::runtime::Runtime,
}

fn net(what: &str, e: impl std::fmt::Display) -> ViewerError {
    let s = e.to_string();
    // Zenoh errors end with their source location: not for users.
    let s = s.find(" at /").map_or(s.as_str(), |i| &s[..i]).to_string();
    ViewerError::Network(format!("{what}: {s}"))
}

impl LiveServer {
    /// Loads the scenario and the observer's keys, opens the zenoh session
    /// and its subscribers, and starts serving the page.
    pub fn start(opts: &LiveOptions) -> Result<LiveServer> {
        let scenario = Scenario::load(&opts.config)?;
        let config = zenoh_config(opts, &scenario)?;
        let html = crate::page::render_live_html(&live_replay(&scenario))?;
        // zenoh needs a multi-thread runtime (it panics on a current-thread one).
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
            .map_err(|e| net("tokio runtime", e))?;
        let hub = Arc::new(Hub::new(&scenario));
        let http = http::Server::start(opts.port, html, hub.clone())?;
        let keys = Keys::new(&scenario.mission.name);
        let (session, subscribers) = rt.block_on(open(config, &keys, &hub))?;
        Ok(LiveServer {
            addr: http.addr(),
            hub,
            http: Some(http),
            session: Some(session),
            subscribers,
            rt,
        })
    }

    /// `http://127.0.0.1:PORT/`.
    pub fn url(&self) -> String {
        format!("http://{}/", self.addr)
    }

    /// The address the page is served on.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Everything heard so far.
    pub fn snapshot(&self) -> LiveSnapshot {
        self.hub.snapshot()
    }

    /// Serves until SIGINT or SIGTERM.
    pub fn run_until_signal(self) -> Result<()> {
        self.rt.block_on(async {
            #[cfg(unix)]
            {
                use tokio::signal::unix::{signal, SignalKind};
                let mut term = signal(SignalKind::terminate()).map_err(|e| net("signal", e))?;
                tokio::select! {
                    r = tokio::signal::ctrl_c() => r.map_err(|e| net("signal", e)),
                    _ = term.recv() => Ok(()),
                }
            }
            #[cfg(not(unix))]
            tokio::signal::ctrl_c().await.map_err(|e| net("signal", e))
        })
    }
}

impl Drop for LiveServer {
    fn drop(&mut self) {
        self.http.take();
        self.subscribers.clear();
        if let Some(s) = self.session.take() {
            let _ = self.rt.block_on(async {
                tokio::time::timeout(ZENOH_LIMIT, s.close().into_future()).await
            });
        }
    }
}

/// Opens the session and declares the three subscribers.
async fn open(
    config: zenoh::Config,
    keys: &Keys,
    hub: &Arc<Hub>,
) -> Result<(zenoh::Session, Vec<zenoh::pubsub::Subscriber<()>>)> {
    let limit = |what: &'static str| move |_| net(what, "timed out");
    let session = tokio::time::timeout(ZENOH_LIMIT, zenoh::open(config).into_future())
        .await
        .map_err(limit("open zenoh session"))?
        .map_err(|e| net("open zenoh session", e))?;
    let mut subs = Vec::new();
    let (k, h) = (keys.clone(), hub.clone());
    let state = session
        .declare_subscriber(keys.state_all())
        .callback(move |s| {
            match k.id_of("state", s.key_expr().as_str()) {
                // Not even copied, as the agents do.
                Some(_) if s.payload().len() > MAX_MESSAGE_BYTES => h.reject(),
                Some(id) => h.state(id, &s.payload().to_bytes()),
                None => h.reject(),
            }
        });
    subs.push(
        tokio::time::timeout(ZENOH_LIMIT, state.into_future())
            .await
            .map_err(limit("subscribe"))?
            .map_err(|e| net("subscribe to state", e))?,
    );
    let (k, h) = (keys.clone(), hub.clone());
    let n = hub.lock().snap.agents.len();
    let plan = session
        .declare_subscriber(format!("cbba/{}/plan/*", keys.mission))
        .callback(move |s| match k.id_of("plan", s.key_expr().as_str()) {
            Some(id) if id < n && s.payload().len() <= MAX_MESSAGE_BYTES => {
                h.plan(id, &s.payload().to_bytes())
            }
            _ => h.reject(),
        });
    subs.push(
        tokio::time::timeout(ZENOH_LIMIT, plan.into_future())
            .await
            .map_err(limit("subscribe"))?
            .map_err(|e| net("subscribe to plans", e))?,
    );
    let (k, h) = (keys.clone(), hub.clone());
    let alive = session
        .liveliness()
        .declare_subscriber(keys.alive_all())
        .history(true)
        .callback(move |s| match k.id_of("alive", s.key_expr().as_str()) {
            Some(id) => h.alive(id, s.kind() == SampleKind::Put),
            None => h.reject(),
        });
    subs.push(
        tokio::time::timeout(ZENOH_LIMIT, alive.into_future())
            .await
            .map_err(limit("subscribe"))?
            .map_err(|e| net("subscribe to liveliness", e))?,
    );
    Ok((session, subs))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn agent(id: usize, alive: Option<bool>, z: Vec<Option<usize>>, y: Vec<f64>) -> LiveAgent {
        LiveAgent {
            id,
            alive,
            messages: 1,
            state: Some(LiveState {
                counter: 1,
                incarnation: "0-0".into(),
                bidding: false,
                converged: false,
                done: false,
                digest: format!("{:?}{:?}", z, y),
                bundle: Vec::new(),
                winners: z,
                bids: y,
                at_s: 0.0,
            }),
        }
    }

    #[test]
    fn the_winner_is_the_highest_self_claim() {
        // 0 claims tasks 0 and 1, 1 claims task 1 higher and task 2; 2 claims
        // task 2 with an equal bid; nobody claims task 3.
        let a = vec![
            agent(
                0,
                Some(true),
                vec![Some(0), Some(0), None, None],
                vec![5.0, 1.0, 0.0, 0.0],
            ),
            agent(
                1,
                Some(true),
                vec![None, Some(1), Some(1), None],
                vec![0.0, 2.0, 3.0, 0.0],
            ),
            agent(
                2,
                Some(true),
                vec![None, None, Some(2), None],
                vec![0.0, 0.0, 3.0, 0.0],
            ),
        ];
        assert_eq!(winners(&a, 4), vec![Some(0), Some(1), Some(1), None]);
        assert!(!agreed(&a), "different digests");
    }

    #[test]
    fn agreement_needs_every_live_agent_on_one_digest() {
        let z = vec![Some(0), Some(1)];
        let y = vec![1.0, 2.0];
        let mut a: Vec<LiveAgent> = (0..3)
            .map(|i| agent(i, Some(true), z.clone(), y.clone()))
            .collect();
        assert!(agreed(&a));
        a[2].state.as_mut().unwrap().bidding = true;
        assert!(!agreed(&a), "one still bidding");
        a[2].state = None;
        assert!(!agreed(&a), "one never heard");
        // Crashed (token gone, not done): it no longer counts.
        a[2].alive = Some(false);
        assert!(agreed(&a));
        // Finished and left: its last word still counts.
        a[2] = agent(2, Some(false), vec![Some(0), Some(2)], y.clone());
        a[2].state.as_mut().unwrap().done = true;
        assert!(!agreed(&a));
        assert!(!agreed(&[]));
    }

    #[test]
    fn plans_travel_as_segments_and_bad_books_are_refused() {
        let book = agent::PlanBook {
            version: agent::WIRE_VERSION,
            mission_hash: 7,
            sender: 1,
            entries: vec![
                agent::PlanEntry {
                    agent: 0,
                    version: 3,
                    points: vec![
                        [0.0, 0.0, 0.0, 0.0],
                        [1.0, 0.0, 0.0, 1.0],
                        [1.0, 2.0, 0.0, 3.0],
                    ],
                },
                agent::PlanEntry {
                    agent: 1,
                    version: 9,
                    points: vec![[5.0, 5.0, 5.0, 0.0]],
                },
            ],
        };
        let bytes = book.encode();
        let plans = decode_plan(&bytes, 1, 7, 2, 10.0).unwrap();
        assert_eq!(plans.len(), 2);
        assert_eq!((plans[0].0, plans[0].1.version, plans[0].1.via), (0, 3, 1));
        assert_eq!(
            plans[0].1.curves,
            vec![
                vec![[0.0, 0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 1.0]],
                vec![[1.0, 0.0, 0.0, 1.0], [1.0, 2.0, 0.0, 3.0]],
            ]
        );
        // One point: it never moves, no curve.
        assert!(plans[1].1.curves.is_empty());
        // Another sender's key, another mission, garbage.
        assert!(decode_plan(&bytes, 0, 7, 2, 10.0).is_err());
        assert!(decode_plan(&bytes, 1, 8, 2, 10.0).is_err());
        assert!(decode_plan(b"not a plan book", 1, 7, 2, 10.0).is_err());
    }

    #[test]
    fn the_hub_keeps_the_newest_plan_and_counts_rejects() {
        let scenario = Scenario::from_toml(
            r#"
[mission]
name = "m"
horizon = 10
[world]
min = [0, 0, 0]
max = [10, 10, 10]
[agent_defaults]
max_speed = 1
capacity = 1
radius = 0.1
[[agents]]
name = "a"
start = [1, 1, 1]
[[agents]]
name = "b"
start = [2, 2, 2]
[[tasks]]
name = "t"
position = [5, 5, 5]
reward = 1
"#,
            "inline",
        )
        .unwrap();
        let hub = Hub::new(&scenario);
        let rx = hub.subscribe();
        assert!(rx.try_recv().unwrap().starts_with("event: snapshot\n"));
        let book = |sender: usize, version: u64, x: f64| agent::PlanBook {
            version: agent::WIRE_VERSION,
            mission_hash: scenario.mission_hash(),
            sender,
            entries: vec![agent::PlanEntry {
                agent: 0,
                version,
                points: vec![[1.0, 1.0, 1.0, 0.0], [x, 1.0, 1.0, 2.0]],
            }],
        };
        hub.plan(0, &book(0, 5, 3.0).encode());
        // A peer relays an older version: kept as it was.
        hub.plan(1, &book(1, 4, 9.0).encode());
        hub.plan(1, b"junk");
        let snap = hub.snapshot();
        let plan = snap.plans[0].as_ref().unwrap();
        assert_eq!((plan.version, plan.via, plan.curves[0][1][0]), (5, 0, 3.0));
        assert_eq!(snap.rejected, 1);
        assert!(rx.try_recv().unwrap().starts_with("event: plan\n"));
        assert!(rx.try_recv().is_err(), "one plan event only");
        hub.alive(1, true);
        let e = rx.try_recv().unwrap();
        assert!(e.starts_with("event: agent\n") && e.contains(r#""alive":true"#));
    }
}
