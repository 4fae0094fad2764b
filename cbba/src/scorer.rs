//! The bid model: legs planned one after another in time.

use std::sync::Arc;

use stgcs::{Departure, Plan};

use crate::{StgcsScorer, StraightLineScorer};

/// One planned leg of a path: from `departure` to `task`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Leg {
    pub task: usize,
    pub departure: Departure,
    /// G(p_ℓ, p_ℓ₊₁), finite.
    pub cost: f64,
    /// When the task is met (inside its window).
    pub arrival_time: f64,
    /// Where and when the next leg departs: the meeting point, after the
    /// task's service time.
    pub next: Departure,
}

/// A whole path's legs, or the first leg that is infeasible.
#[derive(Debug, Clone, PartialEq)]
pub struct PathEval {
    /// Planned legs, in path order; shorter than the path iff infeasible.
    pub legs: Vec<Leg>,
    pub feasible: bool,
}

impl PathEval {
    /// Σ leg costs (+∞ if infeasible).
    pub fn cost(&self) -> f64 {
        if self.feasible {
            self.legs.iter().fold(0.0, |a, l| a + l.cost)
        } else {
            f64::INFINITY
        }
    }

    /// Arrival time of the last task (0 for an empty path, NaN if infeasible).
    pub fn finish_time(&self) -> f64 {
        if !self.feasible {
            return f64::NAN;
        }
        self.legs.last().map_or(0.0, |l| l.arrival_time)
    }
}

/// Planning counters, reported in the results.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ScorerStats {
    /// Legs actually planned (ST-GCS solves; straight-line computations).
    pub solves: u64,
    /// Legs answered from the cache.
    pub cache_hits: u64,
    /// Legs rejected without a solve (the straight line already cannot make it).
    pub pruned: u64,
    /// Legs solved ahead on spare threads ([`Scorer::prefetch`]) that no
    /// one has asked for (yet). The only counter that depends on the thread
    /// count: solves done = `solves + speculative`.
    pub speculative: u64,
    /// Legs re-planned because their plan came too close to a reserved
    /// trajectory ([`crate::StgcsScorer::set_reservations`]); each re-plan
    /// is also one of `solves`.
    pub deconflicted: u64,
    /// World graphs built around reservations for those re-plans.
    pub graphs: u64,
}

impl ScorerStats {
    /// Adds `o`'s counts (a team's total from its agents').
    pub fn add(&mut self, o: &ScorerStats) {
        self.solves += o.solves;
        self.cache_hits += o.cache_hits;
        self.pruned += o.pruned;
        self.speculative += o.speculative;
        self.deconflicted += o.deconflicted;
        self.graphs += o.graphs;
    }
}

/// A bid model for one agent: it knows the agent's start and the tasks,
/// and plans single legs. `Send` so the agent may run it on a blocking thread.
pub trait Scorer: Send {
    /// Where and when the agent starts (t = 0).
    fn start(&self) -> Departure;
    fn n_tasks(&self) -> usize;
    /// Plans one leg, `None` if infeasible.
    fn leg(&mut self, from: &Departure, task: usize) -> Option<Leg>;
    fn stats(&self) -> ScorerStats;

    /// The trajectories of `path`'s legs when this scorer has them (ST-GCS);
    /// `None` for scorers without trajectories or an infeasible path.
    fn leg_plans(&mut self, _path: &[usize]) -> Option<Vec<Arc<Plan>>> {
        None
    }

    /// A lower bound on the total cost of the legs [`Scorer::evaluate_from`]
    /// would plan for `path` from `from`, or `None` when that evaluation is
    /// surely infeasible. Bundle building prunes with it, so it must be
    /// admissible: never above the planned cost, and `None` only if the
    /// evaluation would be infeasible. The default knows nothing (−∞) and
    /// so prunes nothing.
    fn cost_lower_bound(&self, _from: &Departure, _path: &[usize]) -> Option<f64> {
        Some(f64::NEG_INFINITY)
    }

    /// Evaluates several paths, each from its own departure, in order.
    /// Results and counters must equal calling [`Scorer::evaluate_from`] on
    /// each in turn; an implementation may plan their legs on up to
    /// `threads` threads (the default plans one after another).
    fn evaluate_many(
        &mut self,
        paths: &[(Departure, Vec<usize>)],
        _threads: usize,
    ) -> Vec<PathEval> {
        paths
            .iter()
            .map(|(from, path)| self.evaluate_from(from, path))
            .collect()
    }

    /// Plans ahead, on up to `threads` threads, the legs that evaluating
    /// these paths would need, without counting them: a later request for a
    /// leg solved ahead counts as the solve it stands for, so counters and
    /// results equal a run without prefetching (the legs never asked for
    /// show in [`ScorerStats::speculative`]). The default does nothing.
    fn prefetch(&mut self, _paths: &[(Departure, Vec<usize>)], _threads: usize) {}

    /// Whether `path` from `from` would be feasible if the scorer ignored
    /// the reserved trajectories of other agents; `None` when it holds none
    /// (the default). Tells "blocked by a reservation" from "infeasible".
    fn feasible_alone(&mut self, _from: &Departure, _path: &[usize]) -> Option<bool> {
        None
    }

    /// Plans the legs of `path` from [`Scorer::start`], chained in time.
    fn evaluate(&mut self, path: &[usize]) -> PathEval {
        let start = self.start();
        self.evaluate_from(&start, path)
    }

    /// Plans the legs of `path` from `from`, chained in time. Scorers
    /// with reservations check the final hover here too, so a wrapper must
    /// forward it.
    fn evaluate_from(&mut self, from: &Departure, path: &[usize]) -> PathEval {
        let mut legs = Vec::with_capacity(path.len());
        let mut dep = *from;
        for &task in path {
            match self.leg(&dep, task) {
                Some(l) => {
                    dep = l.next;
                    legs.push(l);
                }
                None => {
                    return PathEval {
                        legs,
                        feasible: false,
                    }
                }
            }
        }
        PathEval {
            legs,
            feasible: true,
        }
    }
}

/// Either scorer, chosen at runtime by `[planner] bids`.
pub enum AnyScorer {
    Stgcs(Box<StgcsScorer>),
    StraightLine(StraightLineScorer),
}

impl AnyScorer {
    /// The scorer the scenario asks for. ST-GCS needs the world graph (built
    /// once per radius, shared by the agent's queries).
    pub fn from_scenario(
        scenario: &scenario::Scenario,
        agent: usize,
        graph: Option<Arc<stgcs::WorldGraph>>,
    ) -> crate::Result<AnyScorer> {
        match scenario.planner.bids {
            scenario::Bids::StraightLine => Ok(AnyScorer::StraightLine(
                StraightLineScorer::from_scenario(scenario, agent)?,
            )),
            scenario::Bids::Stgcs => {
                let graph = match graph {
                    Some(g) => g,
                    None => {
                        let radius = agent_of(scenario, agent)?.radius;
                        Arc::new(stgcs::WorldGraph::build(scenario, radius)?)
                    }
                };
                Ok(AnyScorer::Stgcs(Box::new(StgcsScorer::from_scenario(
                    scenario, agent, graph,
                )?)))
            }
        }
    }

    /// Other agents' committed trajectories to keep clear of, with the
    /// extra separation `margin` (m); see
    /// [`StgcsScorer::set_reservations`]. The straight-line scorer ignores
    /// them: its bids are distances, not trajectories, and nothing it
    /// plans is flown.
    pub fn set_reservations(&mut self, res: Vec<crate::Reservation>, margin: f64) {
        if let AnyScorer::Stgcs(s) = self {
            s.set_reservations(res, margin);
        }
    }

    fn inner(&mut self) -> &mut dyn Scorer {
        match self {
            AnyScorer::Stgcs(s) => s.as_mut(),
            AnyScorer::StraightLine(s) => s,
        }
    }

    fn inner_ref(&self) -> &dyn Scorer {
        match self {
            AnyScorer::Stgcs(s) => s.as_ref(),
            AnyScorer::StraightLine(s) => s,
        }
    }
}

impl Scorer for AnyScorer {
    fn start(&self) -> Departure {
        self.inner_ref().start()
    }
    fn n_tasks(&self) -> usize {
        self.inner_ref().n_tasks()
    }
    fn leg(&mut self, from: &Departure, task: usize) -> Option<Leg> {
        self.inner().leg(from, task)
    }
    fn stats(&self) -> ScorerStats {
        self.inner_ref().stats()
    }
    fn leg_plans(&mut self, path: &[usize]) -> Option<Vec<Arc<Plan>>> {
        self.inner().leg_plans(path)
    }
    fn cost_lower_bound(&self, from: &Departure, path: &[usize]) -> Option<f64> {
        self.inner_ref().cost_lower_bound(from, path)
    }
    fn evaluate_many(
        &mut self,
        paths: &[(Departure, Vec<usize>)],
        threads: usize,
    ) -> Vec<PathEval> {
        self.inner().evaluate_many(paths, threads)
    }
    fn prefetch(&mut self, paths: &[(Departure, Vec<usize>)], threads: usize) {
        self.inner().prefetch(paths, threads)
    }
    fn evaluate_from(&mut self, from: &Departure, path: &[usize]) -> PathEval {
        self.inner().evaluate_from(from, path)
    }
    fn feasible_alone(&mut self, from: &Departure, path: &[usize]) -> Option<bool> {
        self.inner().feasible_alone(from, path)
    }
}

pub(crate) fn agent_of(s: &scenario::Scenario, id: usize) -> crate::Result<&scenario::Agent> {
    s.agents.get(id).ok_or_else(|| {
        crate::CbbaError::Settings(format!(
            "agent id {id} out of range ({} agents)",
            s.agents.len()
        ))
    })
}
