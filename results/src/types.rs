//! `<out>/agent-<id>.json`: what one agent process reports when it stops.
//! The mission report (`cbba-report`) merges these files; keep fields
//! additive (`#[serde(default)]`) so older files still parse.

use serde::{Deserialize, Serialize};

/// How the agent process ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AgentStatus {
    /// Every live agent was known converged on this agent's digest.
    Done,
    /// Converged with the agents it could hear, while live agents stayed
    /// unreachable (a partition that did not heal): `unreachable` says who.
    Split,
    /// `--timeout` expired before agreement; the state is what it had.
    Timeout,
    /// Stopped by SIGINT/SIGTERM before agreement.
    Interrupted,
    /// Yielded to an older process running with the same agent id
    /// (`duplicate_id` says which); exit code 2. Its file is
    /// `agent-<id>.duplicate-<nonce>.json`, never the other's `agent-<id>.json`.
    DuplicateId,
    /// Its peers run another mission or another version of the scenario
    /// (`config_mismatch` says which) and none runs this one; exit code 2.
    WrongMission,
}

/// One leg of the committed trajectory: from the previous task (or the
/// start) to `task`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LegResult {
    /// Name of the task this leg ends at.
    pub task: String,
    /// Departure time of the leg (s).
    pub depart: f64,
    /// Arrival time of the committed trajectory (s).
    pub arrival: f64,
    /// Arrival time that the winning bid was computed with (s); equals
    /// `arrival` because commits come from the bid cache.
    pub bid_arrival: f64,
    /// Planner cost of the leg.
    pub cost: f64,
    /// A certified lower bound on `cost` (= `cost` for straight-line bids);
    /// `None` when the planner certified none.
    pub lower_bound: Option<f64>,
    /// Bezier curves of (x, y, z, t) control points.
    pub control_points: Vec<Vec<[f64; 4]>>,
}

/// The agent's view of one task at the end.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskView {
    /// Task name.
    pub task: String,
    /// Winning agent id as this agent knows it.
    pub winner: Option<usize>,
    /// Winning bid as this agent knows it.
    pub bid: f64,
}

/// Message, fault and planning counters. Every counter defaults to 0, so
/// files from before a counter existed still load; [`Counters::add`] sums
/// them (a team's total), and the report keeps them in this one type.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Counters {
    /// State messages published.
    pub messages_sent: u64,
    /// Valid state messages processed (after netem).
    pub messages_received: u64,
    /// Undecodable, foreign-mission, impostor or invalid messages dropped.
    pub messages_rejected: u64,
    /// Messages from agents that are not neighbours under the topology.
    pub messages_ignored: u64,
    /// Messages netem dropped (partition, loss, burst loss).
    pub netem_dropped: u64,
    /// Messages netem held back by a non-zero delay.
    pub netem_delayed: u64,
    /// Messages netem delivered twice.
    pub netem_duplicated: u64,
    /// Of `netem_dropped`: dropped by Bernoulli loss.
    pub netem_dropped_loss: u64,
    /// Of `netem_dropped`: dropped by Gilbert-Elliott burst loss.
    pub netem_dropped_burst: u64,
    /// Of `netem_dropped`: dropped because a partition separated the link.
    pub netem_dropped_partition: u64,
    /// Messages netem held back behind later ones (explicit reordering).
    pub netem_reordered: u64,
    /// Legs planned (ST-GCS solves, or straight-line computations).
    pub gcs_solves: u64,
    /// Legs answered from the scorer's cache.
    pub cache_hits: u64,
    /// Bundle builds finished and used.
    pub builds: u64,
    /// Bundle builds abandoned because a newer message made them stale.
    pub builds_abandoned: u64,
    /// Of `builds`: adopted although a newer message changed the state
    /// during them (after too many abandoned in a row), the messages
    /// replayed on the built state.
    pub builds_adopted_stale: u64,
    /// (task, insertion position) candidates considered by bundle building,
    /// over every build of the committed state's agent.
    pub bid_candidates: u64,
    /// Of `bid_candidates`: evaluated (their legs solved or cached).
    pub bid_solved: u64,
    /// Of `bid_candidates`: pruned unevaluated, as their optimistic score
    /// could not win (`bid_candidates = bid_solved + bid_pruned`).
    pub bid_pruned: u64,
    /// Of `messages_rejected`: a counter, timestamp or gossip counter above
    /// the receiver's clock plus the slack.
    pub rejected_ahead: u64,
    /// Of `messages_rejected`: a bid above the scenario's largest.
    pub rejected_bid: u64,
    /// Of `messages_rejected`: another mission's or scenario's digest.
    pub rejected_foreign: u64,
    /// Of `messages_rejected`: on a peer's key from a second process with
    /// that peer's id (not the incarnation this agent follows).
    pub rejected_duplicate: u64,
    /// Of `messages_rejected`: on this agent's own key from another session
    /// (a second process with its id, or a replay of its own messages).
    pub rejected_own_key: u64,
    /// Messages replaced in the per-sender inbox by a newer one of the same
    /// sender before the loop read them (a flood costs one slot).
    pub inbox_superseded: u64,
}

impl Counters {
    /// Adds `other`'s counts to these: a team's total, a run's sum.
    pub fn add(&mut self, other: &Counters) {
        // Destructured, so that a new counter does not compile until it is summed here.
        let Counters {
            messages_sent,
            messages_received,
            messages_rejected,
            messages_ignored,
            netem_dropped,
            netem_delayed,
            netem_duplicated,
            netem_dropped_loss,
            netem_dropped_burst,
            netem_dropped_partition,
            netem_reordered,
            gcs_solves,
            cache_hits,
            builds,
            builds_abandoned,
            builds_adopted_stale,
            bid_candidates,
            bid_solved,
            bid_pruned,
            rejected_ahead,
            rejected_bid,
            rejected_foreign,
            rejected_duplicate,
            rejected_own_key,
            inbox_superseded,
        } = other;
        self.messages_sent += messages_sent;
        self.messages_received += messages_received;
        self.messages_rejected += messages_rejected;
        self.messages_ignored += messages_ignored;
        self.netem_dropped += netem_dropped;
        self.netem_delayed += netem_delayed;
        self.netem_duplicated += netem_duplicated;
        self.netem_dropped_loss += netem_dropped_loss;
        self.netem_dropped_burst += netem_dropped_burst;
        self.netem_dropped_partition += netem_dropped_partition;
        self.netem_reordered += netem_reordered;
        self.gcs_solves += gcs_solves;
        self.cache_hits += cache_hits;
        self.builds += builds;
        self.builds_abandoned += builds_abandoned;
        self.builds_adopted_stale += builds_adopted_stale;
        self.bid_candidates += bid_candidates;
        self.bid_solved += bid_solved;
        self.bid_pruned += bid_pruned;
        self.rejected_ahead += rejected_ahead;
        self.rejected_bid += rejected_bid;
        self.rejected_foreign += rejected_foreign;
        self.rejected_duplicate += rejected_duplicate;
        self.rejected_own_key += rejected_own_key;
        self.inbox_superseded += inbox_superseded;
    }
}

impl<'a> std::iter::Sum<&'a Counters> for Counters {
    fn sum<I: Iterator<Item = &'a Counters>>(counters: I) -> Counters {
        counters.fold(Counters::default(), |mut total, c| {
            total.add(c);
            total
        })
    }
}

/// Everything one agent reports (`<out>/agent-<id>.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AgentResult {
    /// Agent id (file order in the scenario).
    pub id: usize,
    /// Agent name from the scenario.
    pub name: String,
    /// `[mission] name`.
    pub mission: String,
    /// Hex of `Scenario::mission_hash()`, so files of other runs are caught.
    pub mission_hash: String,
    /// How the process ended.
    pub status: AgentStatus,
    /// Selection order.
    pub bundle: Vec<String>,
    /// Execution order.
    pub path: Vec<String>,
    /// Arrival time at each task of `path` (s).
    pub arrivals: Vec<f64>,
    /// Arrival at the last task plus its service time; 0 with no tasks.
    pub finish_time: f64,
    /// The committed trajectory, one entry per task of `path`.
    pub legs: Vec<LegResult>,
    /// This agent's final view of every task (scenario order).
    pub tasks: Vec<TaskView>,
    /// Hex digest of (y, z) at the end: equal digests mean agreement.
    pub digest: String,
    /// Peers whose liveliness token vanished (their tasks were re-auctioned).
    pub dead: Vec<usize>,
    /// Peers that came back after their token vanished (a restart).
    #[serde(default)]
    pub restarted: Vec<usize>,
    /// Live peers never heard (or no longer heard) when it stopped.
    pub unreachable: Vec<usize>,
    /// Message, fault and planning counters.
    pub counters: Counters,
    /// Seconds from process start to the last change of its state.
    pub converged_after_s: f64,
    /// Seconds from process start to its first finished bundle build
    /// (`None`: it never finished one).
    #[serde(default)]
    pub first_bundle_s: Option<f64>,
    /// Seconds from process start to when it last learned that every agent
    /// it waits for was converged on its digest (`None`: it never did, or
    /// its state changed again after that).
    #[serde(default)]
    pub agreed_after_s: Option<f64>,
    /// Largest gap between two of its own consecutive state publications
    /// (ms): the heartbeat kept going while it planned iff this stays near
    /// `comms.heartbeat_ms`.
    #[serde(default)]
    pub max_publish_gap_ms: f64,
    /// Seconds from process start to writing this file.
    pub wall_time_s: f64,
    /// This process's incarnation, `<start unix ms>-<nonce hex>`: two
    /// processes with one id differ here.
    #[serde(default)]
    pub incarnation: String,
    /// Another process published as this agent (a second process with the
    /// same id), in words; set whichever of the two yielded.
    #[serde(default)]
    pub duplicate_id: Option<String>,
    /// Why this agent stopped with status `wrong_mission`, in words.
    #[serde(default)]
    pub config_mismatch: Option<String>,
    /// Longest gap between two inputs of its loop (s): the loop never waits
    /// on planning, so a large value means the process was suspended.
    #[serde(default)]
    pub longest_stall_s: f64,
    /// Back from such a stall it heard no peer again, so it gave up its
    /// tasks at the end (its peers may have re-auctioned them): empty
    /// path, status `split`.
    #[serde(default)]
    pub released_after_stall: bool,
    /// How it talked to its peers (`None`: a file from before this field).
    #[serde(default)]
    pub transport: Option<TransportKind>,
    /// Tasks nobody won at the end that this agent left alone though its
    /// bundle had room, and why (scenario order): the report passes such
    /// a task only if every survivor with room declined it.
    #[serde(default)]
    pub declined: Vec<DeclinedTask>,
    /// Every change of its bundle, oldest first (the replay's auction
    /// panel; at most [`MAX_BUNDLE_CHANGES`], the latest kept).
    #[serde(default)]
    pub bundle_changes: Vec<BundleChange>,
}

/// Most bundle changes an agent records.
pub const MAX_BUNDLE_CHANGES: usize = 10_000;

/// The agent's bundle from `at_s` on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BundleChange {
    /// Seconds since the agent started.
    pub at_s: f64,
    /// Task names in bundle order.
    pub bundle: Vec<String>,
}

/// An unassigned task an agent with room did not bid on.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct DeclinedTask {
    pub task: String,
    pub reason: DeclineReason,
}

/// Why (`cbba::Declined`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DeclineReason {
    /// Every insertion into its path is infeasible.
    NoFeasibleInsertion,
    /// No insertion adds to its score (some may be feasible).
    NoPositiveScore,
    /// Feasible alone, but every insertion is blocked by a higher-priority
    /// agent's trajectory (deconfliction).
    Reserved,
}

/// The link an agent ran over (issue 13).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum TransportKind {
    /// mTLS with the mission's certificates and zenoh access control.
    #[serde(rename = "tls")]
    Tls,
    /// Plain TCP, no authentication (`--insecure`).
    #[serde(rename = "tcp-insecure")]
    TcpInsecure,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counters_add_every_field_and_old_files_load() {
        // A distinct count in every field, through the JSON names.
        let mut v = serde_json::to_value(Counters::default()).unwrap();
        for (k, (_, x)) in v.as_object_mut().unwrap().iter_mut().enumerate() {
            *x = (k as u64 + 1).into();
        }
        let c: Counters = serde_json::from_value(v).unwrap();
        let twice: Counters = [c.clone(), c].iter().sum();
        let v = serde_json::to_value(twice).unwrap();
        for (k, (name, x)) in v.as_object().unwrap().iter().enumerate() {
            assert_eq!(x.as_u64(), Some(2 * (k as u64 + 1)), "{name} not summed");
        }
        // A file from before most counters existed.
        let old: Counters = serde_json::from_str(r#"{"messages_sent": 3}"#).unwrap();
        assert_eq!(
            old,
            Counters {
                messages_sent: 3,
                ..Counters::default()
            }
        );
    }
}
