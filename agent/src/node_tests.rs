//! The node's transitions, one by one, with no processes, sockets or
//! threads: builds run synchronously with real straight-line scorers, and
//! messages go from one node's `Publish` to another's `step`.

use super::*;
use crate::guard::DEFAULT_CLOCK_SLACK_MS;
use cbba::{AnyScorer, Scorer};
use scenario::Scenario;

/// Three agents in three corners, each with a task next to it.
fn scenario_toml() -> String {
    testkit::ScenarioToml::new("node-test", 60.0)
        .world([0.0; 3], [100.0, 100.0, 30.0])
        .agent("a", [5.0, 5.0, 5.0])
        .agent("b", [95.0, 95.0, 5.0])
        .agent("c", [5.0, 95.0, 5.0])
        .task("near-a", [15.0, 10.0, 5.0], 50.0)
        .task("near-b", [85.0, 90.0, 5.0], 50.0)
        .task("near-c", [10.0, 85.0, 5.0], 50.0)
        .section("[planner]\nbids = \"straight-line\"\n")
        .section("[comms]\nheartbeat_ms = 100\nquiet_ms = 1000\n")
        .to_string()
}

const SPLIT: Duration = Duration::from_secs(8);
const LINGER: Duration = Duration::from_secs(2);
const UNIX0: u64 = 1_765_000_000_000;

fn scenario() -> Scenario {
    Scenario::from_toml(&scenario_toml(), "node-test.toml").expect("scenario")
}

fn ms(t: u64) -> Duration {
    Duration::from_millis(t)
}

/// One node with its scorer and what it asked for.
struct Peer {
    node: Node,
    scorer: AnyScorer,
    /// The build it asked for and not yet got back (gen, state, abandoned).
    build: Option<(u64, Box<CbbaAgent>, bool)>,
    /// Its publications, oldest first.
    sent: Vec<StateMessage>,
    /// Its plan books, oldest first.
    books: Vec<PlanBook>,
    /// The reservations its builds were asked to plan around.
    reserves: Vec<ReserveJob>,
    finish: Option<AgentStatus>,
    abandons: Vec<u64>,
}

impl Peer {
    fn new(s: &Scenario, id: usize, t0: Instant) -> Peer {
        let mut cbba =
            CbbaAgent::new(cbba::CbbaConfig::from_scenario(s, id).expect("cfg")).expect("cbba");
        cbba.set_counter_floor(UNIX0);
        Peer {
            node: Node::new(
                NodeConfig {
                    incarnation: Incarnation {
                        start_ms: UNIX0,
                        nonce: id as u64,
                    },
                    ..NodeConfig::from_scenario(s, id, SPLIT, LINGER)
                },
                cbba,
                t0,
                UNIX0,
            ),
            scorer: AnyScorer::from_scenario(s, id, None).expect("scorer"),
            build: None,
            sent: Vec::new(),
            books: Vec::new(),
            reserves: Vec::new(),
            finish: None,
            abandons: Vec::new(),
        }
    }

    /// A later incarnation of agent `id`, started at `now` when the unix
    /// clock read `unix_ms` (its counters start there).
    fn incarnation(s: &Scenario, id: usize, now: Instant, unix_ms: u64) -> Peer {
        let mut p = Peer::new(s, id, now);
        let mut cbba = p.node.cbba().clone();
        cbba.set_counter_floor(unix_ms);
        p.node = Node::new(
            NodeConfig {
                incarnation: Incarnation {
                    start_ms: unix_ms,
                    nonce: 100 + id as u64,
                },
                ..NodeConfig::from_scenario(s, id, SPLIT, LINGER)
            },
            cbba,
            now,
            unix_ms,
        );
        p
    }

    fn take(&mut self, actions: Vec<Action>) {
        for a in actions {
            match a {
                Action::Publish(m) => self.sent.push(*m),
                Action::Build {
                    gen,
                    agent,
                    reserve,
                } => {
                    assert!(self.build.is_none(), "two builds in flight");
                    self.build = Some((gen, agent, false));
                    self.reserves.extend(reserve.map(|r| *r));
                }
                Action::PublishPlans(b) => self.books.push(*b),
                Action::Abandon { gen } => {
                    self.abandons.push(gen);
                    if let Some(b) = self.build.as_mut().filter(|b| b.0 == gen) {
                        b.2 = true;
                    }
                }
                Action::Finish(s) => self.finish = Some(s),
            }
        }
    }

    fn start(&mut self, now: Instant) {
        let a = self.node.start(now);
        self.take(a);
    }

    /// Runs the requested build to its end (as the worker would) and hands
    /// it back; an abandoned one comes back empty.
    fn finish_build(&mut self, now: Instant) {
        self.finish_build_with(now, None);
    }

    /// As [`Peer::finish_build`], reporting `plan` as the built path's trajectory.
    fn finish_build_with(&mut self, now: Instant, plan: Option<Vec<[f64; 4]>>) {
        let (gen, mut agent, abandoned) = self.build.take().expect("a build was asked for");
        let agent = if abandoned {
            None
        } else {
            agent.build_bundle(&mut self.scorer);
            Some(agent)
        };
        let a = self.node.step(Event::Built { gen, agent, plan }, now);
        self.take(a);
    }

    fn tick(&mut self, now: Instant) {
        let a = self.node.tick(now);
        self.take(a);
    }

    fn hear(&mut self, msg: &StateMessage, now: Instant) {
        let a = self.node.step(
            Event::State {
                src: msg.cbba.sender,
                bytes: msg.encode(),
            },
            now,
        );
        self.take(a);
    }

    /// A message heard on this peer's own key (from another session).
    fn own_key(&mut self, msg: &StateMessage, now: Instant) {
        let a = self.node.step(
            Event::OwnKey {
                bytes: msg.encode(),
            },
            now,
        );
        self.take(a);
    }

    fn hear_plans(&mut self, book: &PlanBook, now: Instant) {
        let a = self.node.step(
            Event::Plans {
                src: book.sender,
                bytes: book.encode(),
            },
            now,
        );
        self.take(a);
    }

    fn alive(&mut self, id: usize, present: bool, now: Instant) {
        let a = self.node.step(Event::Alive { id, present }, now);
        self.take(a);
    }

    fn last(&self) -> &StateMessage {
        self.sent.last().expect("published something")
    }

    fn bundle_names(&self, s: &Scenario) -> Vec<String> {
        self.node
            .cbba()
            .bundle()
            .iter()
            .map(|&j| s.tasks[j].name.clone())
            .collect()
    }
}

/// Every peer's latest message to every other peer, then a tick each.
fn exchange(peers: &mut [Peer], now: Instant) {
    let msgs: Vec<Option<StateMessage>> = peers.iter().map(|p| p.sent.last().cloned()).collect();
    for (i, p) in peers.iter_mut().enumerate() {
        for (k, m) in msgs.iter().enumerate() {
            if let (true, Some(m)) = (i != k, m) {
                p.hear(m, now);
            }
        }
    }
    for p in peers.iter_mut() {
        if p.build.is_some() {
            p.finish_build(now);
        }
        p.tick(now);
    }
}

/// Runs three peers to the end with 100 ms rounds; returns the time.
fn run_to_end(peers: &mut [Peer], t0: Instant, limit: Duration) -> Instant {
    let mut now = t0;
    while peers.iter().any(|p| p.finish.is_none()) {
        now += ms(100);
        assert!(now - t0 < limit, "no end within {limit:?}");
        exchange(peers, now);
    }
    now
}

fn three(t0: Instant) -> (Scenario, Vec<Peer>) {
    let s = scenario();
    let mut peers: Vec<Peer> = (0..3).map(|i| Peer::new(&s, i, t0)).collect();
    for p in &mut peers {
        p.start(t0);
    }
    (s, peers)
}

#[test]
fn start_publishes_an_empty_bidding_state_and_asks_for_a_build() {
    let t0 = Instant::now();
    let s = scenario();
    let mut p = Peer::new(&s, 0, t0);
    p.start(t0);
    assert_eq!(p.sent.len(), 1, "one publication at once");
    let m = p.last();
    assert!(m.bidding, "the first message says bidding");
    assert!(m.cbba.z.iter().all(Option::is_none), "and holds nothing");
    assert!(
        m.cbba.counter > UNIX0,
        "counters start above the unix floor"
    );
    assert!(p.build.is_some(), "a build is asked for");
    assert!(p.node.bidding() && !p.node.converged());
    assert_eq!(p.node.first_bundle_s(), None);
}

#[test]
fn heartbeats_go_out_while_the_build_runs_and_the_build_is_adopted() {
    let t0 = Instant::now();
    let s = scenario();
    let mut p = Peer::new(&s, 0, t0);
    p.start(t0);
    // A slow build: ten heartbeats while it runs, each a publication, all bidding.
    for k in 1..=10 {
        p.tick(t0 + ms(100 * k));
    }
    assert_eq!(p.sent.len(), 11);
    assert!(p.sent.iter().all(|m| m.bidding));
    let counter_before = p.last().cbba.counter;
    p.finish_build(t0 + ms(1050));
    assert_eq!(p.bundle_names(&s), ["near-a", "near-c"]);
    let m = p.last();
    assert!(!m.bidding, "the bids go out at once, not bidding");
    assert!(
        m.cbba.counter > counter_before,
        "the counter goes on above the heartbeats sent during the build"
    );
    assert_eq!(p.node.first_bundle_s(), Some(1.05));
    assert_eq!(p.node.counters().builds, 1);
}

#[test]
fn a_message_that_changes_the_state_abandons_the_build_in_flight() {
    let t0 = Instant::now();
    let s = scenario();
    let (mut a, mut b) = (Peer::new(&s, 0, t0), Peer::new(&s, 1, t0));
    a.start(t0);
    b.start(t0);
    b.finish_build(t0 + ms(10));
    // b now claims near-b (and more); a is still building from the empty state.
    let gen = a.build.as_ref().map(|b| b.0).expect("building");
    a.hear(b.last(), t0 + ms(20));
    assert_eq!(a.abandons, vec![gen], "the stale build is abandoned");
    a.finish_build(t0 + ms(30)); // comes back empty
    assert_eq!(a.node.counters().abandoned, 1);
    assert_eq!(a.node.counters().builds, 0);
    let (gen2, snapshot, _) = a.build.as_ref().expect("a new build is asked for");
    assert!(*gen2 > gen);
    assert_eq!(
        snapshot.z(),
        a.node.cbba().z(),
        "the new build starts from the state with b's bids"
    );
    // No publication of a's own bids happened before the fresh build.
    assert!(a
        .sent
        .iter()
        .all(|m| m.cbba.z.iter().all(|w| *w != Some(0))));
    a.finish_build(t0 + ms(40));
    assert!(!a.node.cbba().bundle().is_empty());
}

#[test]
fn after_the_bound_on_abandoned_builds_the_next_is_adopted_even_if_stale_and_the_news_replayed() {
    let t0 = Instant::now();
    let s = scenario();
    let (mut a, mut b, mut c) = (
        Peer::new(&s, 0, t0),
        Peer::new(&s, 1, t0),
        Peer::new(&s, 2, t0),
    );
    assert_eq!(a.node.cfg.max_abandoned_in_a_row, MAX_ABANDONED_IN_A_ROW);
    // One abandoned build in a row is enough here (the default allows more).
    let mut cfg = NodeConfig::from_scenario(&s, 0, SPLIT, LINGER);
    cfg.max_abandoned_in_a_row = 1;
    a.node = Node::new(cfg, a.node.cbba().clone(), t0, UNIX0);
    for p in [&mut a, &mut b, &mut c] {
        p.start(t0);
    }
    b.finish_build(t0 + ms(10));
    c.finish_build(t0 + ms(10));
    let gen1 = a.build.as_ref().map(|b| b.0).expect("building");
    a.hear(b.last(), t0 + ms(20));
    assert_eq!(a.abandons, vec![gen1], "the first stale build is abandoned");
    a.finish_build(t0 + ms(30)); // comes back empty
    let gen2 = a.build.as_ref().map(|b| b.0).expect("a new build");
    // c claims near-c, which a's build (from a state without c's bids)
    // will take too: the state changes, yet this build is not abandoned.
    a.hear(c.last(), t0 + ms(40));
    assert_eq!(a.abandons, vec![gen1], "no second abandon in a row");
    a.finish_build(t0 + ms(50));
    let nc = a.node.counters();
    assert_eq!((nc.builds, nc.abandoned, nc.adopted_stale), (1, 1, 1));
    let near_c = s.task_index("near-c").unwrap();
    assert_eq!(
        a.node.cbba().z()[near_c],
        Some(2),
        "c's better bid replayed on the built state"
    );
    assert_eq!(a.bundle_names(&s), ["near-a"], "near-c released");
    assert_eq!(
        a.last().cbba.z[near_c],
        Some(2),
        "what a publishes has c's claim applied"
    );
    let (gen3, snapshot, _) = a
        .build
        .as_ref()
        .expect("the replay changed the state: rebuild");
    assert!(*gen3 > gen2);
    assert_eq!(snapshot.z(), a.node.cbba().z());
    let gen3 = *gen3;
    a.hear(c.last(), t0 + ms(60)); // nothing new: no abandon
    assert_eq!(a.abandons, vec![gen1]);
    assert_eq!(a.build.as_ref().map(|b| b.0), Some(gen3));
}

#[test]
fn a_message_that_changes_nothing_is_replayed_on_the_built_state() {
    let t0 = Instant::now();
    let s = scenario();
    let (mut a, mut b) = (Peer::new(&s, 0, t0), Peer::new(&s, 1, t0));
    a.start(t0);
    b.start(t0);
    // b's empty bidding state changes nothing of a's: a's build goes on.
    a.hear(b.last(), t0 + ms(20));
    assert!(a.abandons.is_empty());
    a.finish_build(t0 + ms(30));
    assert_eq!(a.node.counters().builds, 1);
    assert_eq!(a.bundle_names(&s), ["near-a", "near-c"]);
    // b bids later; a hears it and rebuilds on the merged state.
    b.finish_build(t0 + ms(40));
    a.hear(b.last(), t0 + ms(50));
    assert!(a.build.is_some(), "consensus changed a's state: rebuild");
}

#[test]
fn three_agents_converge_agree_and_finish_done() {
    let t0 = Instant::now();
    let (s, mut peers) = three(t0);
    let end = run_to_end(&mut peers, t0, Duration::from_secs(10));
    let digest = peers[0].node.cbba().digest();
    for p in &peers {
        assert_eq!(p.finish, Some(AgentStatus::Done));
        assert_eq!(p.node.cbba().digest(), digest, "agreement");
        assert!(p.node.converged() && p.node.done());
        let agreed = p.node.agreed_after_s().expect("agreement time");
        assert!(agreed >= 1.0, "not before the quiet period: {agreed}");
        assert!(agreed <= (end - t0).as_secs_f64());
        assert!(p.node.unreachable().is_empty() && p.node.dead().is_empty());
    }
    assert_eq!(peers[0].bundle_names(&s), ["near-a"]);
    assert_eq!(peers[1].bundle_names(&s), ["near-b"]);
    assert_eq!(peers[2].bundle_names(&s), ["near-c"]);
}

#[test]
fn not_converged_while_a_neighbour_is_bidding() {
    let t0 = Instant::now();
    let s = scenario();
    let mut peers: Vec<Peer> = (0..2).map(|i| Peer::new(&s, i, t0)).collect();
    let mut c = Peer::new(&s, 2, t0);
    for p in &mut peers {
        p.start(t0);
    }
    c.start(t0);
    // c's planner is slow: it publishes bidding heartbeats for 20 s
    // (longer than split_after) and never finishes a build.
    let mut now = t0;
    for _ in 0..200 {
        now += ms(100);
        c.tick(now);
        for p in &mut peers {
            p.hear(c.last(), now);
        }
        exchange(&mut peers, now);
    }
    for p in &peers {
        assert!(!p.node.converged(), "converged while c still bids");
        assert!(p.finish.is_none());
        assert!(
            p.node.unreachable().is_empty(),
            "a slow planner that publishes is not unreachable"
        );
    }
    // Then c finishes its build and everyone ends done.
    c.finish_build(now);
    let mut all = vec![peers.remove(0), peers.remove(0), c];
    run_to_end(&mut all, now, Duration::from_secs(10));
    for p in &all {
        assert_eq!(p.finish, Some(AgentStatus::Done));
        assert!(p.node.first_bundle_s().is_some());
    }
    assert_eq!(all[2].node.first_bundle_s(), Some(20.0));
}

#[test]
fn linger_waits_for_peers_to_report_done_then_finishes() {
    let t0 = Instant::now();
    let (_s, mut peers) = three(t0);
    // Run until agent 0 is done, then let it alone (nobody hears it, it hears nobody).
    let mut now = t0;
    while !peers[0].node.done() {
        now += ms(100);
        exchange(&mut peers, now);
    }
    if peers[0].finish.is_none() {
        let at = now;
        while peers[0].finish.is_none() {
            now += ms(100);
            peers[0].tick(now);
            assert!(now - at <= LINGER + ms(100), "linger overran");
        }
    }
    assert_eq!(peers[0].finish, Some(AgentStatus::Done));
    assert!(peers[0].last().gossip[0].done, "the last message says done");
}

#[test]
fn token_gone_mid_auction_is_dead_and_its_tasks_are_reauctioned() {
    let t0 = Instant::now();
    let (s, mut peers) = three(t0);
    let mut now = t0 + ms(100);
    exchange(&mut peers, now);
    now += ms(100);
    exchange(&mut peers, now);
    // Agent 2 holds near-c in everyone's view; then its token goes.
    assert_eq!(peers[0].node.cbba().z()[2], Some(2));
    let c = peers.pop().expect("c");
    drop(c);
    for p in &mut peers {
        p.alive(2, false, now);
        assert_eq!(p.node.dead(), vec![2]);
        assert_eq!(p.node.cbba().z()[2], None, "its task is released");
    }
    run_to_end(&mut peers, now, Duration::from_secs(10));
    let held: Vec<String> = peers.iter().flat_map(|p| p.bundle_names(&s)).collect();
    assert!(
        held.contains(&"near-c".to_string()),
        "re-auctioned: {held:?}"
    );
    for p in &peers {
        assert_eq!(p.finish, Some(AgentStatus::Done));
    }
}

#[test]
fn token_gone_after_agreeing_is_finished_not_dead() {
    let t0 = Instant::now();
    let (_s, mut peers) = three(t0);
    let mut now = t0;
    while !peers.iter().all(|p| p.node.converged()) {
        now += ms(100);
        exchange(&mut peers, now);
    }
    now += ms(100);
    exchange(&mut peers, now); // gossip of everyone's convergence
    peers[0].alive(2, false, now);
    assert_eq!(peers[0].node.finished_peers(), vec![2]);
    assert!(peers[0].node.dead().is_empty());
    assert_eq!(peers[0].node.cbba().z()[2], Some(2), "its task stays won");
}

#[test]
fn token_back_is_a_restart_and_the_peer_rejoins() {
    let t0 = Instant::now();
    let s = scenario();
    let (_, mut peers) = three(t0);
    let mut now = t0 + ms(100);
    exchange(&mut peers, now);
    now += ms(100);
    exchange(&mut peers, now);
    peers[0].alive(2, false, now);
    assert_eq!(peers[0].node.dead(), vec![2]);
    // A new incarnation of agent 2: counters from a later unix time.
    now += ms(500);
    let mut c = Peer::incarnation(&s, 2, now, UNIX0 + 1_000);
    c.start(now);
    peers[0].alive(2, true, now);
    assert!(peers[0].node.dead().is_empty(), "token back: alive");
    assert_eq!(peers[0].node.restarted(), vec![2]);
    peers[2] = c;
    run_to_end(&mut peers, now, Duration::from_secs(10));
    for p in &peers {
        assert_eq!(p.finish, Some(AgentStatus::Done));
    }
}

#[test]
fn messages_above_the_vanishing_time_revive_a_peer_late_messages_do_not() {
    let t0 = Instant::now();
    let (s, mut peers) = three(t0);
    let now = t0 + ms(100);
    exchange(&mut peers, now);
    let old = peers[2].last().clone();
    // The token goes a lease after the last message was sent.
    peers[0].alive(2, false, now + ms(50));
    assert_eq!(peers[0].node.dead(), vec![2]);
    // A late message of the old incarnation: still dead.
    let mut late = old.clone();
    late.cbba.counter += 1;
    late.cbba.s[2] = late.cbba.counter;
    late.gossip[2].counter = late.cbba.counter;
    peers[0].hear(&late, now + ms(60));
    assert_eq!(peers[0].node.dead(), vec![2]);
    // A message counted above the vanishing time: a restart.
    let mut c = Peer::incarnation(&s, 2, now, UNIX0 + 1_000);
    c.start(now);
    peers[0].hear(c.last(), now + ms(70));
    assert!(peers[0].node.dead().is_empty());
    assert_eq!(peers[0].node.restarted(), vec![2]);
}

/// Issue 28: agent 2's clock runs `skew_ms` ahead of agent 0's (within the
/// slack); it publishes and is killed at once; agent 0 handles the token's
/// deletion first and that last message after it.
fn crash_with_a_message_in_flight(skew_ms: u64) -> (Vec<Peer>, Instant, StateMessage) {
    let t0 = Instant::now();
    let (s, mut peers) = three(t0);
    peers[2] = Peer::incarnation(&s, 2, t0, UNIX0 + skew_ms);
    peers[2].start(t0);
    let mut now = t0 + ms(100);
    exchange(&mut peers, now);
    now += ms(100);
    exchange(&mut peers, now);
    peers[2].tick(now);
    let last = peers[2].last().clone();
    peers[0].alive(2, false, now + ms(1));
    assert_eq!(peers[0].node.dead(), vec![2]);
    (peers, now, last)
}

#[test]
fn a_crashed_peers_last_message_handled_after_its_token_went_does_not_revive_it() {
    for skew_ms in [2, 300, DEFAULT_CLOCK_SLACK_MS - 10] {
        let (mut peers, now, last) = crash_with_a_message_in_flight(skew_ms);
        assert!(
            last.cbba.counter > UNIX0 + 201,
            "the sender's counter is above our clock when the token went"
        );
        peers[0].hear(&last, now + ms(2));
        assert_eq!(
            peers[0].node.counters().rejected,
            0,
            "skew {skew_ms} ms: accepted, within the slack"
        );
        assert_eq!(
            peers[0].node.dead(),
            vec![2],
            "skew {skew_ms} ms: a message from before the crash revived the dead peer"
        );
        assert!(peers[0].node.restarted().is_empty(), "skew {skew_ms} ms");
        assert_eq!(peers[0].node.cbba().z()[2], None, "its task stays released");
    }
}

#[test]
fn silence_for_split_after_is_unreachable_and_ends_split() {
    let t0 = Instant::now();
    let (_s, mut peers) = three(t0);
    let c = peers.pop().expect("c");
    // Agent 2 is never heard (a partition from the start).
    let mut now = t0;
    let mut unreachable_at = None;
    while peers.iter().any(|p| p.finish.is_none()) {
        now += ms(100);
        assert!(now - t0 < Duration::from_secs(20), "no end");
        exchange(&mut peers, now);
        if unreachable_at.is_none() && !peers[0].node.unreachable().is_empty() {
            unreachable_at = Some(now - t0);
        }
    }
    let at = unreachable_at.expect("declared unreachable");
    assert!(
        at >= SPLIT && at < SPLIT + ms(200),
        "counted from the start for a peer never heard: {at:?}"
    );
    for p in &peers {
        assert_eq!(p.finish, Some(AgentStatus::Split));
        assert_eq!(p.node.unreachable(), vec![2]);
    }
    drop(c);
}

#[test]
fn split_after_counts_from_the_last_message_heard_and_hearing_again_undoes_it() {
    let t0 = Instant::now();
    let (_s, mut peers) = three(t0);
    let mut c = peers.pop().expect("c");
    // c is a slow planner heard for 5 s (bidding heartbeats), then silent.
    let mut now = t0;
    let mut declared = None;
    while declared.is_none() {
        now += ms(100);
        assert!(now - t0 < Duration::from_secs(20), "never unreachable");
        if now - t0 <= Duration::from_secs(5) {
            c.tick(now);
            for p in &mut peers {
                p.hear(c.last(), now);
            }
        }
        exchange(&mut peers, now);
        if peers[0].node.unreachable() == vec![2] {
            declared = Some(now - t0);
        }
    }
    let at = declared.expect("declared");
    assert!(
        at >= Duration::from_secs(5) + SPLIT && at < Duration::from_secs(5) + SPLIT + ms(200),
        "unreachable {at:?} after the start: not {SPLIT:?} after its last message at 5 s"
    );
    // Hearing it again undoes that.
    c.tick(now);
    peers[0].hear(c.last(), now);
    assert!(
        peers[0].node.unreachable().is_empty(),
        "heard again: reachable"
    );
}

#[test]
fn token_gone_while_unheard_is_unreachable_not_dead() {
    let t0 = Instant::now();
    let (_s, mut peers) = three(t0);
    // Never heard from agent 2, then its token goes: the far side finishing.
    peers[0].alive(2, true, t0);
    peers[0].alive(2, false, t0 + ms(500));
    assert_eq!(peers[0].node.unreachable(), vec![2]);
    assert!(peers[0].node.dead().is_empty());
}

#[test]
fn bad_foreign_and_non_neighbour_messages_are_counted_and_dropped() {
    let t0 = Instant::now();
    let (_s, mut peers) = three(t0);
    let before = peers[0].node.cbba().clone().digest();
    let a = peers[0].node.step(
        Event::State {
            src: 1,
            bytes: vec![1, 2, 3],
        },
        t0,
    );
    assert!(a.is_empty(), "garbage causes nothing: {a:?}");
    let mut foreign = peers[1].last().clone();
    foreign.mission_hash ^= 1;
    peers[0].hear(&foreign, t0);
    assert_eq!(peers[0].node.counters().rejected, 2);
    assert_eq!(peers[0].node.cbba().digest(), before);
    assert!(!peers[0].node.admit(7), "unknown id");
    assert!(!peers[0].node.admit(0), "our own id");
    assert_eq!(peers[0].node.counters().rejected, 4);
    assert!(peers[0].node.admit(1));

    // A line topology: 0 - 1 - 2, so 0 ignores 2.
    let text = scenario_toml().replace("quiet_ms = 1000", "quiet_ms = 1000\ntopology = \"line\"");
    let s = Scenario::from_toml(&text, "line.toml").expect("scenario");
    let mut p = Peer::new(&s, 0, t0);
    assert!(!p.node.admit(2));
    assert_eq!(p.node.counters().ignored, 1);
    assert!(p.node.admit(1));
    p.start(t0);
}

#[test]
fn stop_abandons_the_build_publishes_and_finishes() {
    let t0 = Instant::now();
    let s = scenario();
    let mut p = Peer::new(&s, 0, t0);
    p.start(t0);
    let gen = p.build.as_ref().map(|b| b.0).expect("building");
    let a = p.node.stop(AgentStatus::Interrupted);
    p.take(a);
    assert_eq!(p.abandons, vec![gen]);
    assert_eq!(p.finish, Some(AgentStatus::Interrupted));
    assert_eq!(p.sent.len(), 2, "a last publication");
    // Nothing happens after the end.
    assert!(p.node.tick(t0 + ms(100)).is_empty());
    assert_eq!(p.node.finished_with(), Some(AgentStatus::Interrupted));
}

#[test]
fn quiet_period_end_is_a_wake_up_time() {
    let t0 = Instant::now();
    let s = scenario();
    let mut p = Peer::new(&s, 0, t0);
    p.start(t0);
    assert_eq!(p.node.wake_at(t0), None, "no wake-up while bidding");
    p.finish_build(t0 + ms(50));
    assert_eq!(p.node.wake_at(t0 + ms(60)), Some(t0 + ms(1050)));
    assert_eq!(p.node.wake_at(t0 + ms(1100)), None, "not in the past");
    let _ = p.scorer.stats();
}

// ---- input hardening (issue 13) ---------------------------------------

#[test]
fn counters_follow_the_clock_and_never_run_ahead_of_it() {
    let t0 = Instant::now();
    let (_s, mut peers) = three(t0);
    let now = run_to_end(&mut peers, t0, Duration::from_secs(10));
    for p in &peers {
        for m in &p.sent {
            assert!(m.cbba.counter >= UNIX0, "counters start at the clock");
        }
        let last = p.last().cbba.counter;
        // Published at most at `now`: the counter is the clock then, give or
        // take the publications within one millisecond.
        let clock = UNIX0 + (now - t0).as_millis() as u64;
        assert!(
            last >= clock - 100 && last <= clock + 10,
            "{last} vs {clock}"
        );
        assert_eq!(p.node.counters().rejected, 0, "honest peers pass the guard");
    }
}

#[test]
fn honest_bids_stay_below_the_scenario_bound() {
    let t0 = Instant::now();
    let (s, mut peers) = three(t0);
    run_to_end(&mut peers, t0, Duration::from_secs(10));
    let bound = InputLimits::from_scenario(&s).max_bid;
    assert_eq!(bound, 50.0, "warping: the largest reward");
    for p in &peers {
        for m in &p.sent {
            assert!(m.cbba.y.iter().all(|&y| y <= bound), "{:?}", m.cbba.y);
        }
        assert!(p.node.cbba().y().iter().any(|&y| y > 0.0));
    }
}

#[test]
fn a_forged_huge_counter_is_rejected_and_the_real_sender_still_counts() {
    let t0 = Instant::now();
    let (_s, mut peers) = three(t0);
    let now = t0 + ms(100);
    exchange(&mut peers, now);
    let digest = peers[0].node.cbba().digest();
    // Agent 1's key, a counter pinned near 2^64, every task claimed.
    let mut forged = peers[1].last().clone();
    forged.cbba.counter = u64::MAX - 1;
    let forged = forged.sealed();
    peers[0].hear(&forged, now);
    let c = peers[0].node.counters();
    assert_eq!((c.rejected, c.rejected_ahead), (1, 1));
    assert_eq!(peers[0].node.cbba().digest(), digest, "changed nothing");
    // The forger's best in-bounds try: just at the edge of the slack.
    let mut edge = peers[1].last().clone();
    edge.cbba.counter = UNIX0 + 100 + DEFAULT_CLOCK_SLACK_MS + 1;
    peers[0].hear(&edge.sealed(), now);
    assert_eq!(peers[0].node.counters().rejected_ahead, 2);
    // Agent 1's real messages still count, and the team finishes.
    let received = peers[0].node.counters().received;
    let end = run_to_end(&mut peers, now, Duration::from_secs(10));
    assert!(peers[0].node.counters().received > received);
    for p in &peers {
        assert_eq!(p.finish, Some(AgentStatus::Done), "ended at {:?}", end - t0);
    }
}

#[test]
fn forged_gossip_about_a_third_agent_ahead_of_the_clock_is_rejected() {
    let t0 = Instant::now();
    let (_s, mut peers) = three(t0);
    let now = t0 + ms(100);
    exchange(&mut peers, now);
    let view = peers[0].node.cbba().timestamps().to_vec();
    // On agent 1's key, claims about agent 2: a timestamp, then a gossip report.
    let mut m = peers[1].last().clone();
    m.cbba.s[2] = u64::MAX;
    peers[0].hear(&m.sealed(), now);
    let mut m = peers[1].last().clone();
    m.gossip[2].counter = UNIX0 + 3_600_000;
    m.gossip[2].done = true;
    peers[0].hear(&m.sealed(), now);
    assert_eq!(peers[0].node.counters().rejected_ahead, 2);
    assert_eq!(peers[0].node.cbba().timestamps(), &view[..]);
    // ... and about us: no jump of our own counter.
    let mut m = peers[1].last().clone();
    m.cbba.s[0] = u64::MAX - 5;
    peers[0].hear(&m.sealed(), now);
    peers[0].tick(now);
    assert!(peers[0].last().cbba.counter < UNIX0 + 10_000);
}

#[test]
fn bids_above_the_bound_are_rejected_and_counted() {
    let t0 = Instant::now();
    let (_s, mut peers) = three(t0);
    let now = t0 + ms(100);
    exchange(&mut peers, now);
    let digest = peers[0].node.cbba().digest();
    let mut m = peers[1].last().clone();
    m.cbba.counter += 1;
    m.cbba.y = vec![1e12; 3];
    m.cbba.z = vec![Some(1); 3];
    peers[0].hear(&m.sealed(), now);
    let c = peers[0].node.counters();
    assert_eq!((c.rejected, c.rejected_bid), (1, 1));
    assert_eq!(peers[0].node.cbba().digest(), digest);
}

#[test]
fn a_peer_dead_on_token_loss_is_revived_by_its_fresh_messages() {
    // A lease expiry or link flap: the same process, still publishing.
    let t0 = Instant::now();
    let (_s, mut peers) = three(t0);
    let mut now = t0 + ms(100);
    exchange(&mut peers, now);
    now += ms(100);
    exchange(&mut peers, now);
    peers[0].alive(2, false, now);
    peers[1].alive(2, false, now);
    assert_eq!(peers[0].node.dead(), vec![2]);
    // Agent 2 never stopped: its heartbeats go on. One counted within the
    // slack of the loss may have been sent before it (issue 28); the
    // first beyond proves it alive.
    let lost = now;
    let slack = ms(DEFAULT_CLOCK_SLACK_MS);
    loop {
        now += ms(100);
        assert!(now - lost < slack + ms(500), "never revived");
        peers[2].tick(now);
        let fresh = peers[2].last().clone();
        peers[0].hear(&fresh, now);
        peers[1].hear(&fresh, now);
        if now - lost < slack {
            assert_eq!(peers[0].node.dead(), vec![2], "{:?} after", now - lost);
        } else if now - lost > slack {
            assert!(peers[0].node.dead().is_empty(), "revived");
            assert!(peers[1].node.dead().is_empty(), "revived");
            assert_eq!(peers[0].node.restarted(), vec![2]);
            break;
        }
    }
    run_to_end(&mut peers, now, Duration::from_secs(10));
    let mut held = std::collections::BTreeMap::new();
    for (i, p) in peers.iter().enumerate() {
        assert_eq!(p.finish, Some(AgentStatus::Done));
        for &j in p.node.cbba().path() {
            if let Some(other) = held.insert(j, i) {
                panic!("task {j} in the paths of {other} and {i}");
            }
        }
    }
    assert_eq!(held.len(), 3, "every task is served once");
}

// ---- two processes with one id, another mission (issue 13) -------------

#[test]
fn a_second_process_with_our_id_yields_if_younger_the_older_keeps_the_id() {
    let t0 = Instant::now();
    let (s, mut peers) = three(t0);
    let now = t0 + ms(100);
    exchange(&mut peers, now);
    // A second agent 1, started 100 ms later.
    let mut dup = Peer::incarnation(&s, 1, now, UNIX0 + 100);
    dup.start(now);
    let (orig_msg, dup_msg) = (peers[1].last().clone(), dup.last().clone());
    assert_ne!(orig_msg.incarnation, dup_msg.incarnation);
    // Each hears the other on its own key.
    dup.own_key(&orig_msg, now + ms(10));
    peers[1].own_key(&dup_msg, now + ms(10));
    assert_eq!(
        dup.finish,
        Some(AgentStatus::DuplicateId),
        "the younger yields: {:?}",
        dup.node.counters()
    );
    let d = dup.node.duplicate().expect("recorded");
    assert!(d.yielded && d.other == orig_msg.incarnation);
    assert_eq!(dup.node.counters().rejected_own_key, 1);
    assert_eq!(peers[1].finish, None, "the older keeps running");
    let d = peers[1].node.duplicate().expect("recorded");
    assert!(!d.yielded && d.other == dup_msg.incarnation);
    // A copy of our own message (a replay) is dropped, not a duplicate.
    let mut lone = Peer::new(&s, 2, t0);
    lone.start(t0);
    let own = lone.last().clone();
    lone.own_key(&own, t0 + ms(5));
    assert_eq!(lone.node.counters().rejected_own_key, 1);
    assert!(lone.node.duplicate().is_none() && lone.finish.is_none());
    // Nothing is merged from our own key.
    assert_eq!(peers[1].node.counters().received, 2);
}

#[test]
fn peers_follow_the_incarnation_heard_first_and_drop_a_second_one() {
    let t0 = Instant::now();
    let (s, mut peers) = three(t0);
    let mut now = t0 + ms(100);
    exchange(&mut peers, now);
    let mut dup = Peer::incarnation(&s, 1, now, UNIX0 + 100);
    dup.start(now);
    let before = peers[0].node.counters();
    now += ms(50);
    peers[0].hear(&dup.last().clone(), now);
    let c = peers[0].node.counters();
    assert_eq!(c.rejected_duplicate, before.rejected_duplicate + 1);
    assert_eq!(c.received, before.received, "not merged");
    // The original keeps being followed.
    peers[1].tick(now);
    let m1 = peers[1].last().clone();
    peers[0].hear(&m1, now);
    assert_eq!(peers[0].node.counters().received, before.received + 1);
    // Once the followed one is silent for `takeover` (a restart whose
    // token came first), the other is followed.
    now += SPLIT / 4;
    dup.tick(now);
    peers[0].hear(&dup.last().clone(), now);
    assert_eq!(peers[0].node.counters().received, before.received + 2);
}

/// Agent 0 of `s`, alone, hearing agent 1 of another version of the scenario.
fn foreign_version(t0: Instant) -> (Peer, StateMessage) {
    let s = scenario();
    let text = scenario_toml().replace("reward = 50.0", "reward = 51.0");
    let other = Scenario::from_toml(&text, "other.toml").expect("scenario");
    assert_ne!(s.mission_hash(), other.mission_hash());
    let mut p = Peer::new(&s, 0, t0);
    p.start(t0);
    let mut q = Peer::new(&other, 1, t0);
    q.start(t0);
    (p, q.last().clone())
}

#[test]
fn an_agent_hearing_only_another_scenario_stops_wrong_mission() {
    let t0 = Instant::now();
    let (mut p, foreign) = foreign_version(t0);
    p.hear(&foreign, t0 + ms(100));
    let c = p.node.counters();
    assert_eq!((c.rejected, c.rejected_foreign, c.received), (1, 1, 0));
    let m = p.node.mismatch().expect("evidence").clone();
    assert_eq!(m.peer, 1);
    assert_eq!(m.mission, "node-test");
    assert_eq!(m.digest, Some(foreign.mission_hash));
    p.tick(t0 + ms(100) + SPLIT / 8);
    assert_eq!(p.finish, None, "within the grace");
    p.tick(t0 + ms(100) + SPLIT / 4);
    assert_eq!(p.finish, Some(AgentStatus::WrongMission));
    assert_eq!(p.node.finished_with(), Some(AgentStatus::WrongMission));
}

#[test]
fn another_missions_token_alone_stops_wrong_mission_a_team_member_only_counts() {
    let t0 = Instant::now();
    let s = scenario();
    let mut p = Peer::new(&s, 0, t0);
    p.start(t0);
    let a = p.node.step(
        Event::ForeignAlive {
            mission: "other".into(),
            id: 2,
        },
        t0,
    );
    p.take(a);
    assert_eq!(
        p.node.mismatch().map(|m| (m.peer, m.digest)),
        Some((2, None))
    );
    p.tick(t0 + SPLIT / 4);
    assert_eq!(p.finish, Some(AgentStatus::WrongMission));

    // A member of a working team: the foreign peer is only counted.
    let (_s, mut peers) = three(t0);
    let (_, foreign) = foreign_version(t0);
    let now = t0 + ms(100);
    exchange(&mut peers, now);
    peers[0].hear(&foreign, now);
    assert_eq!(peers[0].node.counters().rejected_foreign, 1);
    run_to_end(&mut peers, now, Duration::from_secs(10));
    assert_eq!(peers[0].finish, Some(AgentStatus::Done));
}

// ---- an agent suspended past its peers' patience (issue 13) ------------

/// Agent 2 holds a task, then is suspended (no input at all) while 0 and 1
/// write it off, re-auction its task and finish; it comes back alone.
fn suspended_then_back(t0: Instant) -> (Vec<Peer>, Instant) {
    let (_s, mut peers) = three(t0);
    let mut now = t0;
    for _ in 0..3 {
        now += ms(100);
        exchange(&mut peers, now);
    }
    assert!(
        !peers[2].node.cbba().bundle().is_empty(),
        "agent 2 holds a task"
    );
    let (ab, _) = peers.split_at_mut(2);
    let end = run_to_end(ab, now, Duration::from_secs(30));
    for p in ab.iter() {
        assert_eq!(p.finish, Some(AgentStatus::Split));
        assert_eq!(p.node.unreachable(), vec![2]);
    }
    (peers, end + ms(500))
}

#[test]
fn back_from_a_stall_and_alone_it_gives_up_its_tasks() {
    let t0 = Instant::now();
    let (mut peers, mut now) = suspended_then_back(t0);
    // SIGCONT: its first input in ~10 s; what its peers sent before they
    // finished waited in the sockets; then its links' tokens go.
    peers[2].tick(now);
    let waited: Vec<StateMessage> = peers[..2].iter().map(|p| p.last().clone()).collect();
    for m in &waited {
        peers[2].hear(m, now);
    }
    assert!(
        peers[2].node.counters().received >= 2,
        "heard, but not after the stall"
    );
    peers[2].alive(0, false, now);
    peers[2].alive(1, false, now);
    while peers[2].finish.is_none() {
        now += ms(100);
        assert!(now - t0 < Duration::from_secs(60), "no end");
        if peers[2].build.is_some() {
            peers[2].finish_build(now);
        }
        peers[2].tick(now);
    }
    let p = &peers[2];
    assert_eq!(p.finish, Some(AgentStatus::Split));
    assert!(p.node.released() && p.node.longest_gap() >= SPLIT / 2);
    assert!(p.node.cbba().path().is_empty(), "holds nothing");
    assert!(
        p.last().cbba.z.iter().all(|&w| w != Some(2)),
        "claims nothing"
    );
    let mut held = std::collections::BTreeMap::new();
    for (i, p) in peers.iter().enumerate() {
        for &j in p.node.cbba().path() {
            assert!(held.insert(j, i).is_none(), "task {j} in two paths");
        }
    }
    assert_eq!(held.len(), 3, "the survivors took every task");
}

#[test]
fn back_from_a_stall_a_peer_heard_again_means_it_keeps_what_consensus_gives() {
    let t0 = Instant::now();
    let (_s, mut peers) = three(t0);
    let mut now = t0;
    for _ in 0..3 {
        now += ms(100);
        exchange(&mut peers, now);
    }
    // Agent 2 is away for 5 s while the others keep publishing.
    for _ in 0..50 {
        now += ms(100);
        let (ab, _) = peers.split_at_mut(2);
        exchange(ab, now);
    }
    let end = run_to_end(&mut peers, now, Duration::from_secs(30));
    assert!(end > now);
    assert!(!peers[2].node.released(), "heard its peers after the stall");
    assert!(peers[2].node.longest_gap() >= ms(5000));
    let mut held = std::collections::BTreeMap::new();
    for (i, p) in peers.iter().enumerate() {
        assert_eq!(p.finish, Some(AgentStatus::Done), "agent {i}");
        for &j in p.node.cbba().path() {
            assert!(held.insert(j, i).is_none(), "task {j} in two paths");
        }
    }
}

// ---- plan books (deconfliction) ---------------------------------------

/// A hover of agent `id` at height `z` for the whole horizon.
fn hover(s: &Scenario, id: usize, z: f64) -> Vec<[f64; 4]> {
    let p = s.agents[id].start;
    vec![[p[0], p[1], z, 0.0], [p[0], p[1], z, s.mission.horizon]]
}

/// Every peer's latest state and book to every other peer, builds finished
/// with each peer's `plans` entry as its trajectory, then a tick each.
fn exchange_with_plans(peers: &mut [Peer], plans: &[Vec<[f64; 4]>], now: Instant) {
    let books: Vec<Option<PlanBook>> = peers.iter().map(|p| p.books.last().cloned()).collect();
    for (i, p) in peers.iter_mut().enumerate() {
        for (k, b) in books.iter().enumerate() {
            if let (true, Some(b)) = (i != k, b) {
                p.hear_plans(b, now);
            }
        }
    }
    let msgs: Vec<Option<StateMessage>> = peers.iter().map(|p| p.sent.last().cloned()).collect();
    for (i, p) in peers.iter_mut().enumerate() {
        for (k, m) in msgs.iter().enumerate() {
            if let (true, Some(m)) = (i != k, m) {
                p.hear(m, now);
            }
        }
    }
    for (i, p) in peers.iter_mut().enumerate() {
        if p.build.is_some() {
            p.finish_build_with(now, Some(plans[i].clone()));
        }
        p.tick(now);
    }
}

#[test]
fn a_higher_priority_plan_is_reserved_and_a_lower_one_is_not() {
    let t0 = Instant::now();
    let (s, mut peers) = three(t0);
    let now = t0 + ms(100);
    for (i, p) in peers.iter_mut().enumerate() {
        p.finish_build_with(now, Some(hover(&s, i, 5.0)));
        p.tick(now);
    }
    let book0 = peers[0]
        .books
        .last()
        .cloned()
        .expect("agent 0 published its book");
    assert_eq!(book0.entries.len(), 1);
    assert_eq!(book0.entries[0].points, hover(&s, 0, 5.0));
    let book2 = peers[2]
        .books
        .last()
        .cloned()
        .expect("agent 2 published its book");
    // Agent 1 hears agent 2 (lower priority): no new reservation, no rebuild.
    let before = peers[1].reserves.len();
    peers[1].hear_plans(&book2, now);
    assert_eq!(
        peers[1].reserves.len(),
        before,
        "a lower-priority plan is not planned around"
    );
    // Agent 1 hears agent 0: its next build plans around agent 0's hover.
    peers[1].hear_plans(&book0, now);
    let r = peers[1]
        .reserves
        .last()
        .expect("a build around the new reservation");
    assert_eq!(r.plans, vec![(0, hover(&s, 0, 5.0))]);
    assert_ne!(
        r.version, r.honest_under,
        "its bids are to be checked against it"
    );
    // And it relays both: its book holds agents 0, 1 and 2.
    peers[1].finish_build_with(now + ms(10), Some(hover(&s, 1, 5.0)));
    peers[1].tick(now + ms(200));
    let relayed = peers[1].books.last().expect("agent 1 published");
    let agents: Vec<usize> = relayed.entries.iter().map(|e| e.agent).collect();
    assert_eq!(agents, vec![0, 1, 2]);
    // Agent 2 (not hearing agent 0 directly) learns agent 0's plan from it.
    let relayed = relayed.clone();
    peers[2].hear_plans(&relayed, now + ms(200));
    let r = peers[2]
        .reserves
        .last()
        .expect("agent 2 plans around agents 0 and 1");
    assert_eq!(
        r.plans.iter().map(|(k, _)| *k).collect::<Vec<_>>(),
        vec![0, 1]
    );
}

#[test]
fn agreement_waits_for_the_same_plans_everywhere() {
    let t0 = Instant::now();
    let (s, mut peers) = three(t0);
    let plans: Vec<Vec<[f64; 4]>> = (0..3).map(|i| hover(&s, i, 5.0)).collect();
    // States only, books never delivered: no agreement.
    let mut now = t0;
    for (i, p) in peers.iter_mut().enumerate() {
        now = t0 + ms(100);
        p.finish_build_with(now, Some(plans[i].clone()));
        p.tick(now);
    }
    for _ in 0..40 {
        now += ms(100);
        exchange(&mut peers, now);
    }
    assert!(
        peers.iter().all(|p| !p.node.done()),
        "without each other's plans nobody may agree"
    );
    // With the books: all agree and finish.
    let mut end = now;
    while peers.iter().any(|p| p.finish.is_none()) {
        end += ms(100);
        assert!(
            end - now < Duration::from_secs(20),
            "no agreement with the books"
        );
        exchange_with_plans(&mut peers, &plans, end);
    }
    for p in &peers {
        let agents: Vec<usize> = p
            .node
            .plan_book()
            .iter()
            .flatten()
            .map(|e| e.agent)
            .collect();
        assert_eq!(agents, vec![0, 1, 2], "every plan everywhere");
    }
}

#[test]
fn a_dead_agents_plan_goes_with_it() {
    let t0 = Instant::now();
    let (s, mut peers) = three(t0);
    let now = t0 + ms(100);
    for (i, p) in peers.iter_mut().enumerate() {
        p.finish_build_with(now, Some(hover(&s, i, 5.0)));
        p.tick(now);
    }
    let book0 = peers[0].books.last().cloned().expect("book");
    let m0 = peers[0].last().clone();
    peers[2].hear(&m0, now);
    peers[2].hear_plans(&book0, now);
    peers[2].alive(0, true, now);
    if peers[2].build.is_some() {
        peers[2].finish_build(now + ms(10));
    }
    peers[2].alive(0, false, now + ms(50));
    assert!(peers[2].node.dead().contains(&0));
    assert!(
        peers[2].node.plan_book()[0].is_none(),
        "its plan is dropped"
    );
    for k in 0..4 {
        if peers[2].build.is_some() {
            peers[2].finish_build(now + ms(60 + k));
        }
    }
    let r = peers[2].reserves.last().expect("a build after the death");
    assert!(
        r.plans.iter().all(|(k, _)| *k != 0),
        "and no longer reserved"
    );
    // A late relay of the dead agent's plan is not taken back.
    peers[2].hear_plans(&book0, now + ms(60));
    assert!(peers[2].node.plan_book()[0].is_none());
}

#[test]
fn a_plan_book_ahead_of_the_clock_or_malformed_is_dropped() {
    let t0 = Instant::now();
    let (s, mut peers) = three(t0);
    let now = t0 + ms(100);
    peers[0].finish_build_with(now, Some(hover(&s, 0, 5.0)));
    peers[0].tick(now);
    let good = peers[0].books.last().cloned().expect("book");
    let mut ahead = good.clone();
    ahead.entries[0].version = UNIX0 + 3_600_000;
    let mut backwards = good.clone();
    backwards.entries[0].points.reverse();
    let mut impostor = good.clone();
    impostor.sender = 2;
    let base = peers[1].node.counters().plans_rejected;
    peers[1].hear_plans(&ahead, now);
    peers[1].hear_plans(&backwards, now);
    // Heard on agent 0's key while claiming agent 2.
    let a = peers[1].node.step(
        Event::Plans {
            src: 0,
            bytes: impostor.encode(),
        },
        now,
    );
    peers[1].take(a);
    let a = peers[1].node.step(
        Event::Plans {
            src: 0,
            bytes: vec![0xff; 17],
        },
        now,
    );
    peers[1].take(a);
    assert_eq!(peers[1].node.counters().plans_rejected, base + 4);
    assert!(peers[1].node.plan_book()[0].is_none(), "nothing merged");
    peers[1].hear_plans(&good, now);
    assert!(peers[1].node.plan_book()[0].is_some(), "the good one is");
}
