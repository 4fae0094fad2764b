//! One agent's CBBA state machine: bundle building, consensus, release.

use crate::bundle::{BundleSettings, BundleStats};
use crate::consensus::{decide, outbids, EntryAction, Side};
use crate::message::{digest_of, CbbaMessage};
use crate::mission::CommittedPath;
use crate::scorer::{PathEval, Scorer};
use crate::{CbbaError, Result};
use stgcs::Departure;

/// What a CBBA agent needs to know about the mission (the agent process's
/// own settings are `agent::AgentConfig`).
#[derive(Debug, Clone, PartialEq)]
pub struct CbbaConfig {
    /// This agent's index in the scenario (ties go to the lower id).
    pub id: usize,
    /// Team size: the length of the timestamp vector s.
    pub n_agents: usize,
    /// Most tasks in the bundle (L_capacity).
    pub capacity: usize,
    /// R_j per task.
    pub rewards: Vec<f64>,
    /// Cap each new bid at the previous bid in the bundle. Default true.
    pub bid_warping: bool,
    /// How candidates are searched (pruning, threads); never changes bids.
    pub bundle: BundleSettings,
}

impl CbbaConfig {
    /// Agent `id` of the scenario: its capacity, the task rewards, the
    /// planner's `bid_warping`.
    pub fn from_scenario(s: &scenario::Scenario, id: usize) -> Result<CbbaConfig> {
        let a = crate::scorer::agent_of(s, id)?;
        let cfg = CbbaConfig {
            id,
            n_agents: s.agents.len(),
            capacity: a.capacity,
            rewards: s.tasks.iter().map(|t| t.reward).collect(),
            bid_warping: s.planner.bid_warping,
            bundle: BundleSettings::default(),
        };
        cfg.validate()?;
        Ok(cfg)
    }

    /// Checks what [`CbbaAgent::new`] relies on: the id in range, finite rewards.
    pub fn validate(&self) -> Result<()> {
        self.bundle.validate()?;
        if self.id >= self.n_agents {
            return Err(CbbaError::Settings(format!(
                "agent id {} out of range (n_agents = {})",
                self.id, self.n_agents
            )));
        }
        if let Some((j, r)) = self
            .rewards
            .iter()
            .enumerate()
            .find(|(_, r)| !r.is_finite())
        {
            return Err(CbbaError::Settings(format!(
                "reward of task {j} is {r}: must be finite"
            )));
        }
        Ok(())
    }
}

/// Agent i's CBBA state. No I/O: feed it messages, build, send its message.
#[derive(Debug, Clone)]
pub struct CbbaAgent {
    cfg: CbbaConfig,
    bundle: Vec<usize>,
    path: Vec<usize>,
    y: Vec<f64>,
    z: Vec<Option<usize>>,
    s: Vec<u64>,
    counter: u64,
    /// Counter of the last message processed directly from each agent.
    last_heard: Vec<Option<u64>>,
    dead: Vec<bool>,
    /// Bundle-building counters (reported in the agent's result).
    stats: BundleStats,
}

/// One greedy step's fixed inputs: the held path's plan and score.
struct Step {
    base: PathEval,
    base_rewards: f64,
    base_score: f64,
    /// Bid warping's cap (+∞ without it or for the first task).
    cap: f64,
}

/// Why an agent with room does not bid on an unassigned task
/// ([`CbbaAgent::declined`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Declined {
    /// Every insertion into its path is infeasible (a window missed, the
    /// target unreachable, or a later task made late).
    NoFeasibleInsertion,
    /// No insertion adds to its score (feasible or not).
    NoPositiveScore,
    /// Every insertion is infeasible, but some would be feasible without
    /// the reserved trajectories of other agents: blocked by a
    /// higher-priority agent's trajectory.
    Reserved,
}

/// The step's winner so far: (raw marginal score, task, insertion index).
type Best = Option<(f64, usize, usize)>;

impl CbbaAgent {
    pub fn new(cfg: CbbaConfig) -> Result<CbbaAgent> {
        cfg.validate()?;
        let (n, m) = (cfg.n_agents, cfg.rewards.len());
        Ok(CbbaAgent {
            bundle: Vec::new(),
            path: Vec::new(),
            y: vec![0.0; m],
            z: vec![None; m],
            s: vec![0; n],
            counter: 0,
            last_heard: vec![None; n],
            dead: vec![false; n],
            stats: BundleStats::default(),
            cfg,
        })
    }

    pub fn id(&self) -> usize {
        self.cfg.id
    }
    pub fn config(&self) -> &CbbaConfig {
        &self.cfg
    }
    pub fn n_tasks(&self) -> usize {
        self.y.len()
    }
    /// Tasks in selection order.
    pub fn bundle(&self) -> &[usize] {
        &self.bundle
    }
    /// Tasks in execution order.
    pub fn path(&self) -> &[usize] {
        &self.path
    }
    /// Winning bids (0 = no winner).
    pub fn y(&self) -> &[f64] {
        &self.y
    }
    /// Winners.
    pub fn z(&self) -> &[Option<usize>] {
        &self.z
    }
    /// Logical timestamps.
    pub fn timestamps(&self) -> &[u64] {
        &self.s
    }
    /// Counter of the last message made.
    pub fn counter(&self) -> u64 {
        self.counter
    }
    /// Bundle-building counters, summed over every build so far.
    pub fn bundle_stats(&self) -> BundleStats {
        self.stats
    }
    pub fn is_dead(&self, k: usize) -> bool {
        self.dead.get(k).copied().unwrap_or(false)
    }

    /// FNV-1a digest of (y, z), see [`digest_of`].
    pub fn digest(&self) -> u64 {
        digest_of(&self.y, &self.z)
    }

    /// Makes the next message: increments the counter.
    pub fn message(&mut self) -> CbbaMessage {
        self.counter = self.counter.saturating_add(1);
        self.s[self.cfg.id] = self.counter;
        CbbaMessage {
            sender: self.cfg.id,
            counter: self.counter,
            y: self.y.clone(),
            z: self.z.clone(),
            s: self.s.clone(),
        }
    }

    /// Continue counting above `floor` (a restarted process).
    pub fn set_counter_floor(&mut self, floor: u64) {
        self.counter = self.counter.max(floor);
        self.s[self.cfg.id] = self.counter;
    }

    /// Greedy bundle building (Algorithm 1) up to capacity. Returns whether
    /// the bundle grew. A scorer for another task count builds nothing.
    pub fn build_bundle(&mut self, scorer: &mut dyn Scorer) -> bool {
        debug_assert_eq!(
            scorer.n_tasks(),
            self.n_tasks(),
            "scorer for another mission"
        );
        if scorer.n_tasks() != self.n_tasks() {
            return false;
        }
        let mut grew = false;
        while self.bundle.len() < self.cfg.capacity {
            let cap = match (self.cfg.bid_warping, self.bundle.last()) {
                (true, Some(&last)) => self.y[last],
                _ => f64::INFINITY,
            };
            // A held path that can no longer be planned gets nothing added.
            let Some(step) = self.step(scorer, cap) else {
                break;
            };
            let best = if self.cfg.bundle.pruning {
                self.best_pruned(scorer, &step)
            } else {
                self.best_exhaustive(scorer, &step)
            };
            let Some((c, j, at)) = best else { break };
            self.bundle.push(j);
            self.path.insert(at, j);
            self.y[j] = c.min(step.cap);
            self.z[j] = Some(self.cfg.id);
            grew = true;
        }
        grew
    }

    /// The held path's plan and score, or None if it cannot be planned.
    fn step(&self, scorer: &mut dyn Scorer, cap: f64) -> Option<Step> {
        let base = scorer.evaluate(&self.path);
        if !base.feasible {
            return None;
        }
        let base_rewards = self.rewards_of(&self.path);
        Some(Step {
            base_score: base_rewards - base.cost(),
            base,
            base_rewards,
            cap,
        })
    }

    /// Where the insertion at index `k` departs: the start or the meeting
    /// of the task before it.
    fn departure(scorer: &dyn Scorer, step: &Step, k: usize) -> Departure {
        if k == 0 {
            scorer.start()
        } else {
            step.base.legs[k - 1].next
        }
    }

    /// An upper bound u ≥ the marginal score of inserting `j` at `k`, from
    /// the scorer's admissible cost bound, with that insertion's departure
    /// and tail; None when the scorer says it is surely infeasible.
    fn optimistic(
        &self,
        scorer: &dyn Scorer,
        step: &Step,
        j: usize,
        k: usize,
    ) -> Option<(f64, Departure, Vec<usize>)> {
        let dep = Self::departure(scorer, step, k);
        let tail = self.tail(j, k);
        let lb = scorer.cost_lower_bound(&dep, &tail)?;
        let lb = if lb.is_nan() { f64::NEG_INFINITY } else { lb };
        let r = self.cfg.rewards[j];
        let replaced = step.base.legs[k..].iter().fold(0.0, |a, l| a + l.cost);
        // c = R_j + (replaced legs) − (new legs) ≤ u; the margin covers
        // rounding in `marginal`.
        let margin = 1e-9
            * (1.0
                + r.abs()
                + replaced.abs()
                + lb.abs()
                + step.base_rewards.abs()
                + step.base.cost());
        Some((r + replaced - lb + margin, dep, tail))
    }

    /// The path from insertion index `k` on with `j` inserted there.
    fn tail(&self, j: usize, k: usize) -> Vec<usize> {
        let mut tail = Vec::with_capacity(self.path.len() - k + 1);
        tail.push(j);
        tail.extend_from_slice(&self.path[k..]);
        tail
    }

    /// S(p ⊕ₖ j) − S(p), with `t` the evaluated tail; one expression for
    /// both searches so that they agree to the bit.
    fn marginal(&self, step: &Step, j: usize, k: usize, t: &PathEval) -> f64 {
        let rewards = step.base_rewards + self.cfg.rewards[j];
        let cost = step.base.legs[..k]
            .iter()
            .chain(&t.legs)
            .fold(0.0, |a, l| a + l.cost);
        (rewards - cost) - step.base_score
    }

    /// Whether a bid (already warped) on `j` would win it now.
    fn winnable(&self, j: usize, bid: f64) -> bool {
        let me = self.cfg.id;
        bid > 0.0
            && match self.z[j] {
                None => true,
                Some(w) => w != me && outbids(bid, me, self.y[j], w),
            }
    }

    /// The reference search: every candidate, in (task, index) order. Per
    /// task the best index (ties to the lowest); the best winnable task by
    /// (warped bid, raw score), ties to the lowest task.
    fn best_exhaustive(&mut self, scorer: &mut dyn Scorer, step: &Step) -> Best {
        // (warped bid, raw bid, task, insertion index)
        let mut best: Option<(f64, f64, usize, usize)> = None;
        for j in 0..self.n_tasks() {
            if self.bundle.contains(&j) {
                continue;
            }
            let (mut c, mut at) = (f64::NEG_INFINITY, 0);
            for k in 0..=self.path.len() {
                self.stats.candidates += 1;
                self.stats.solved += 1;
                let dep = Self::departure(scorer, step, k);
                let t = scorer.evaluate_from(&dep, &self.tail(j, k));
                if !t.feasible {
                    continue;
                }
                let delta = self.marginal(step, j, k, &t);
                if delta > c {
                    (c, at) = (delta, k);
                }
            }
            if c == f64::NEG_INFINITY {
                continue;
            }
            let bid = c.min(step.cap);
            let better = match best {
                None => true,
                Some((b, r, _, _)) => bid > b || (bid == b && c > r),
            };
            if self.winnable(j, bid) && better {
                best = Some((bid, c, j, at));
            }
        }
        best.map(|(_, c, j, at)| (c, j, at))
    }

    /// The same choice as [`Self::best_exhaustive`], solving candidates
    /// best optimistic score first.
    ///
    /// Candidates are solved one by one; with several threads, each group of
    /// `threads` candidates that can still win is first solved ahead in
    /// parallel ([`Scorer::prefetch`]), which changes neither the result nor
    /// the counters.
    ///
    /// Since the warped bid min(c, cap) never decreases with c, the
    /// reference picks the candidate of largest raw marginal score among
    /// those whose own score makes its task winnable, ties to the lowest
    /// (task, index): that candidate's score is its task's best, and any
    /// other winnable task has a candidate scoring at least as high that is
    /// also winnable. So with an upper bound u ≥ c per candidate, sorted by
    /// (u desc, task, index), the search may stop at the first candidate
    /// with u below the best exact score, or equal to it but after it in
    /// (task, index) order: no later candidate can be better.
    fn best_pruned(&mut self, scorer: &mut dyn Scorer, step: &Step) -> Best {
        // (bound, task, index), and the tails to evaluate.
        let mut cands: Vec<(f64, usize, usize)> = Vec::new();
        let mut tails: Vec<(Departure, Vec<usize>)> = Vec::new();
        let mut considered = 0u64;
        for j in 0..self.n_tasks() {
            if self.bundle.contains(&j) {
                continue;
            }
            for k in 0..=self.path.len() {
                considered += 1;
                let Some((u, dep, tail)) = self.optimistic(scorer, step, j, k) else {
                    continue; // surely infeasible
                };
                if !self.winnable(j, u.min(step.cap)) {
                    continue;
                }
                cands.push((u, j, k));
                tails.push((dep, tail));
            }
        }
        let mut order: Vec<usize> = (0..cands.len()).collect();
        order.sort_by(|&a, &b| {
            let (x, y) = (cands[a], cands[b]);
            y.0.total_cmp(&x.0).then((x.1, x.2).cmp(&(y.1, y.2)))
        });
        let can_beat = |best: &Best, (u, j, k): (f64, usize, usize)| match *best {
            None => true,
            Some((c, bj, bk)) => u > c || (u == c && (j, k) < (bj, bk)),
        };
        let threads = self.cfg.bundle.threads;
        let mut best: Best = None;
        let mut solved = 0u64;
        let mut next = 0;
        'search: while next < order.len() {
            if threads > 1 {
                // The next `threads` candidates that can still win: their
                // legs in parallel, ahead of the one-by-one search below,
                // which then finds them cached (and counts as without).
                let ahead: Vec<(Departure, Vec<usize>)> = order[next..]
                    .iter()
                    .take(threads)
                    .take_while(|&&i| can_beat(&best, cands[i]))
                    .map(|&i| tails[i].clone())
                    .collect();
                if ahead.len() > 1 {
                    scorer.prefetch(&ahead, threads);
                }
            }
            for _ in 0..threads {
                let Some(&i) = order.get(next) else {
                    break 'search;
                };
                let (u, j, k) = cands[i];
                if !can_beat(&best, (u, j, k)) {
                    break 'search;
                }
                next += 1;
                solved += 1;
                let t = scorer.evaluate_from(&tails[i].0, &tails[i].1);
                if !t.feasible {
                    continue;
                }
                let c = self.marginal(step, j, k, &t);
                debug_assert!(c <= u, "bound {u} below the score {c} of task {j} at {k}");
                let better = match best {
                    None => true,
                    Some((b, bj, bk)) => c > b || (c == b && (j, k) < (bj, bk)),
                };
                if better && self.winnable(j, c.min(step.cap)) {
                    best = Some((c, j, k));
                }
            }
        }
        self.stats.candidates += considered;
        self.stats.solved += solved;
        self.stats.pruned += considered - solved;
        best
    }

    /// Consensus with one incoming message, then release of outbid tasks.
    /// Returns whether (y, z) or the bundle changed (then rebuild and send).
    /// Invalid, own, stale (counter not above the last one from that
    /// sender) and dead senders' messages are ignored (`false`).
    pub fn handle_message(&mut self, msg: &CbbaMessage) -> bool {
        let (me, k) = (self.cfg.id, msg.sender);
        if msg.validate(self.cfg.n_agents, self.n_tasks()).is_err() || k == me || self.dead[k] {
            return false;
        }
        if self.last_heard[k].is_some_and(|c| msg.counter <= c) {
            return false;
        }
        self.last_heard[k] = Some(msg.counter);
        let before = (self.y.clone(), self.z.clone(), self.bundle.len());
        for j in 0..self.n_tasks() {
            // A dead agent wins nothing, whoever relays it.
            let (yk, zk) = match msg.z[j] {
                Some(w) if self.dead[w] => (0.0, None),
                w => (msg.y[j], w),
            };
            let d = decide(
                me,
                k,
                Side {
                    y: yk,
                    z: zk,
                    s: &msg.s,
                },
                Side {
                    y: self.y[j],
                    z: self.z[j],
                    s: &self.s,
                },
            );
            match d.action {
                EntryAction::Update => (self.y[j], self.z[j]) = (yk, zk),
                EntryAction::Reset => (self.y[j], self.z[j]) = (0.0, None),
                EntryAction::Leave => {}
            }
        }
        for (m, &sm) in msg.s.iter().enumerate() {
            if m != me {
                self.s[m] = self.s[m].max(sm);
            }
        }
        // Peers remember a later counter of ours (we restarted): go above it.
        if msg.s[me] > self.counter {
            self.set_counter_floor(msg.s[me]);
        }
        self.release();
        (self.y.clone(), self.z.clone(), self.bundle.len()) != before
    }

    /// Drops the first bundle task this agent no longer wins and everything
    /// after it; the later ones it still held are reset.
    fn release(&mut self) {
        let me = Some(self.cfg.id);
        let Some(n) = self.bundle.iter().position(|&j| self.z[j] != me) else {
            return;
        };
        for &j in &self.bundle[n + 1..] {
            if self.z[j] == me {
                (self.y[j], self.z[j]) = (0.0, None);
            }
        }
        let dropped: Vec<usize> = self.bundle.drain(n..).collect();
        self.path.retain(|j| !dropped.contains(j));
    }

    /// Agent `k` is gone: its tasks are released, and it wins nothing in any
    /// later message. Returns whether (y, z) changed.
    pub fn mark_dead(&mut self, k: usize) -> bool {
        if k == self.cfg.id || k >= self.cfg.n_agents {
            return false;
        }
        self.dead[k] = true;
        let mut changed = false;
        for j in 0..self.n_tasks() {
            if self.z[j] == Some(k) {
                (self.y[j], self.z[j]) = (0.0, None);
                changed = true;
            }
        }
        changed
    }

    /// Gives up everything this agent holds: bundle, path and its own
    /// winning bids (an agent that was away so long its peers must have
    /// re-auctioned its tasks, and cannot confirm with any of them).
    /// Returns whether (y, z) changed.
    pub fn release_all(&mut self) -> bool {
        let me = Some(self.cfg.id);
        let mut changed = false;
        for j in 0..self.n_tasks() {
            if self.z[j] == me {
                (self.y[j], self.z[j]) = (0.0, None);
                changed = true;
            }
        }
        self.bundle.clear();
        self.path.clear();
        changed
    }

    /// Agent `k` is back: its messages count again.
    pub fn mark_alive(&mut self, k: usize) {
        if k < self.cfg.n_agents {
            self.dead[k] = false;
        }
    }

    /// The current path with its planned legs and arrival times.
    pub fn committed(&self, scorer: &mut dyn Scorer) -> CommittedPath {
        let eval = scorer.evaluate(&self.path);
        CommittedPath {
            agent: self.cfg.id,
            path: self.path.clone(),
            arrivals: eval.legs.iter().map(|l| l.arrival_time).collect(),
            feasible: eval.feasible,
            legs: eval.legs,
        }
    }

    /// Why this agent does not bid on task `j`, though its bundle has
    /// room and nobody holds `j`; `None` when it could bid (a positive
    /// marginal score at some insertion), or when `j` is held, in its
    /// bundle, or its bundle is full. For the result file: a task left
    /// unassigned is the allocation's to explain only if a survivor with
    /// room could have taken it (a greedy auction fills bundles in bid
    /// order, so a task no survivor can still fit in is not a fault).
    /// Plans only the insertions whose optimistic score is positive, as
    /// bundle building does (mostly cache hits).
    pub fn declined(&self, scorer: &mut dyn Scorer, j: usize) -> Option<Declined> {
        if j >= self.n_tasks()
            || self.z[j].is_some()
            || self.bundle.contains(&j)
            || self.bundle.len() >= self.cfg.capacity
        {
            return None;
        }
        let Some(step) = self.step(scorer, f64::INFINITY) else {
            let start = scorer.start();
            return Some(match scorer.feasible_alone(&start, &self.path) {
                Some(true) => Declined::Reserved,
                _ => Declined::NoFeasibleInsertion,
            });
        };
        // Whether some insertion is, or may be, feasible: only those whose
        // bound is positive are planned (bundle building prunes the same
        // way), so the others' feasibility stays unknown.
        let mut maybe = false;
        // Some infeasible insertion would be feasible without reservations.
        let mut reserved = false;
        for k in 0..=self.path.len() {
            let Some((u, dep, tail)) = self.optimistic(scorer, &step, j, k) else {
                continue; // surely infeasible
            };
            if u <= 0.0 {
                maybe = true;
                continue;
            }
            let t = scorer.evaluate_from(&dep, &tail);
            if t.feasible {
                if self.marginal(&step, j, k, &t) > 0.0 {
                    return None;
                }
                maybe = true;
            } else if !reserved {
                reserved = scorer.feasible_alone(&dep, &tail) == Some(true);
            }
        }
        // Unplanned insertions may be feasible: the weaker reason.
        Some(if maybe {
            Declined::NoPositiveScore
        } else if reserved {
            Declined::Reserved
        } else {
            Declined::NoFeasibleInsertion
        })
    }

    fn rewards_of(&self, path: &[usize]) -> f64 {
        path.iter().fold(0.0, |a, &j| a + self.cfg.rewards[j])
    }

    #[cfg(test)]
    pub(crate) fn force(&mut self, bundle: &[usize], y: &[f64], z: &[Option<usize>]) {
        self.bundle = bundle.to_vec();
        self.path = bundle.to_vec();
        self.y = y.to_vec();
        self.z = z.to_vec();
    }
}

#[cfg(test)]
#[path = "agent_tests.rs"]
mod tests;
