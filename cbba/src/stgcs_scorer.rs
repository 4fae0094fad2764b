//! ST-GCS legs, cached by exact departure state and task.

use std::collections::BTreeMap;
use std::sync::Arc;

use stgcs::{Departure, Plan, PlanStatus, Planner, Target, WorldGraph};

use crate::scorer::{agent_of, Leg, Scorer, ScorerStats};
use crate::straight::intercept;
use crate::Result;

/// (position bits, time bits, task): legs chain deterministically, so the
/// same departure is the same bits.
type LegKey = ([u64; 3], u64, usize);

/// Bids from ST-GCS trajectories (the paper's bid model).
///
/// Every leg is solved at most once per departure state: bundle building
/// asks for the same legs over and over (prefixes, appends), and inserting
/// in the middle of a path re-plans only the legs after the insertion
/// (their departure states changed). A leg the straight line cannot make
/// (speed limit, window) is infeasible without a solve (`pruned`): no
/// trajectory beats the straight line at full speed.
pub struct StgcsScorer {
    planner: Planner,
    start: Departure,
    max_speed: f64,
    targets: Vec<Target>,
    durations: Vec<f64>,
    cache: BTreeMap<LegKey, Arc<Plan>>,
    stats: ScorerStats,
}

fn key(from: &Departure, task: usize) -> LegKey {
    (from.position.map(f64::to_bits), from.time.to_bits(), task)
}

impl StgcsScorer {
    /// A scorer over `planner` for an agent starting at `start` (t = 0).
    pub fn new(
        planner: Planner,
        start: [f64; 3],
        max_speed: f64,
        tasks: &[scenario::Task],
    ) -> StgcsScorer {
        StgcsScorer {
            planner,
            start: Departure {
                position: start,
                time: 0.0,
            },
            max_speed,
            targets: tasks.iter().map(Target::from_task).collect(),
            durations: tasks.iter().map(|t| t.duration).collect(),
            cache: BTreeMap::new(),
            stats: ScorerStats::default(),
        }
    }

    /// Agent `agent` of the scenario, planning over the shared `graph`.
    pub fn from_scenario(
        s: &scenario::Scenario,
        agent: usize,
        graph: Arc<WorldGraph>,
    ) -> Result<StgcsScorer> {
        let a = agent_of(s, agent)?;
        let settings = stgcs::PlannerSettings::from_scenario(s, agent);
        let planner = Planner::new(graph, settings)?;
        Ok(Self::new(planner, a.start, a.max_speed, &s.tasks))
    }

    /// Cached legs (solved or not).
    pub fn cache_len(&self) -> usize {
        self.cache.len()
    }

    /// The cached plan of one leg, if it was ever solved.
    pub fn cached(&self, from: &Departure, task: usize) -> Option<&Arc<Plan>> {
        self.cache.get(&key(from, task))
    }

    fn plan(&mut self, from: &Departure, task: usize) -> Option<Arc<Plan>> {
        let k = key(from, task);
        if let Some(p) = self.cache.get(&k) {
            self.stats.cache_hits += 1;
            return Some(p.clone());
        }
        if intercept(from, &self.targets[task], self.max_speed).is_none() {
            self.stats.pruned += 1;
            return None;
        }
        self.stats.solves += 1;
        let plan = Arc::new(self.planner.plan(from, &self.targets[task]));
        self.cache.insert(k, plan.clone());
        Some(plan)
    }
}

/// The leg a solved plan describes; `None` unless solved with finite numbers.
fn leg_of(plan: &Plan, from: &Departure, task: usize, duration: f64) -> Option<Leg> {
    let last = plan.control_points.last()?.last()?;
    let ok = plan.status == PlanStatus::Solved
        && plan.cost.is_finite()
        && plan.arrival_time.is_finite()
        && last.iter().all(|x| x.is_finite());
    ok.then(|| Leg {
        task,
        departure: *from,
        cost: plan.cost,
        arrival_time: plan.arrival_time,
        // The next leg starts at the trajectory's last point, so the
        // committed curves join exactly.
        next: Departure {
            position: [last[0], last[1], last[2]],
            time: plan.arrival_time + duration,
        },
    })
}

impl Scorer for StgcsScorer {
    fn start(&self) -> Departure {
        self.start
    }

    fn n_tasks(&self) -> usize {
        self.targets.len()
    }

    fn leg(&mut self, from: &Departure, task: usize) -> Option<Leg> {
        let plan = self.plan(from, task)?;
        leg_of(&plan, from, task, self.durations[task])
    }

    fn stats(&self) -> ScorerStats {
        self.stats
    }

    fn leg_plans(&mut self, path: &[usize]) -> Option<Vec<Arc<Plan>>> {
        let eval = self.evaluate(path);
        if !eval.feasible {
            return None;
        }
        eval.legs
            .iter()
            .map(|l| self.cache.get(&key(&l.departure, l.task)).cloned())
            .collect()
    }
}
