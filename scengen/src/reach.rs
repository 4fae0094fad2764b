//! Reachability of every task, decided by the ST-GCS planner itself
//! (`stgcs::WorldGraph` + `stgcs::Planner`, the code the agents bid with).
//!
//! A task is reachable when some agent has a solved leg from its start at
//! t = 0 to the task within its window. Agents are tried in order of their
//! obstacle-free cost to the task (cheapest first, ties by id); agents that
//! cannot make the window even in free space are skipped without a solve;
//! the first solved leg that also passes `stgcs::verify` (the independent
//! trajectory checker: clearance, speed, bounds, rendezvous) settles it. So
//! a reachable task usually costs one solve, and an unreachable one is
//! proven so by every agent's planner.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::Instant;

use scenario::Scenario;
use stgcs::{Departure, PlanStatus, Planner, PlannerSettings, Target, WorldGraph};

use crate::{Error, Result};

/// The verdict on one task.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskReach {
    /// The task's name (stable across drops, unlike its index).
    pub task: String,
    /// The first agent (id) whose leg from its start was solved; `None`:
    /// no agent reaches it and the task is dropped.
    pub reached_by: Option<usize>,
    /// Legs solved for this task (the candidates tried up to the first success).
    pub solves: usize,
    /// Cost of the leg that reached it (+inf when none did).
    pub cost: f64,
    /// Solved legs the verifier rejected (a planner bug; those agents do
    /// not count as reaching the task). Normally 0.
    pub rejected: usize,
    /// Wall time of this task's solves and checks (ms; not deterministic).
    pub ms: f64,
}

/// The verdicts on every task, with what they cost to get.
#[derive(Debug, Clone)]
pub struct Reachability {
    /// One per task, in file order.
    pub tasks: Vec<TaskReach>,
    /// World graphs built (one per distinct agent radius).
    pub graphs: usize,
    /// Wall time of the graph builds (ms).
    pub graph_ms: f64,
    /// Wall time of the leg solves (ms).
    pub solve_ms: f64,
}

impl Reachability {
    /// Legs solved in all.
    pub fn solves(&self) -> usize {
        self.tasks.iter().map(|t| t.solves).sum()
    }

    /// (median, max) wall time per task (ms).
    pub fn task_ms(&self) -> (f64, f64) {
        let mut v: Vec<f64> = self.tasks.iter().map(|t| t.ms).collect();
        if v.is_empty() {
            return (0.0, 0.0);
        }
        v.sort_by(f64::total_cmp);
        (v[v.len() / 2], v[v.len() - 1])
    }

    /// Tasks no agent reaches.
    pub fn dropped(&self) -> Vec<&TaskReach> {
        self.tasks
            .iter()
            .filter(|t| t.reached_by.is_none())
            .collect()
    }
}

/// Checks every task of `sc` on `threads` threads (>= 1). The verdicts do
/// not depend on the thread count: each task's candidates are tried in the
/// same order, and every solve is deterministic.
pub fn check(sc: &Scenario, threads: usize) -> Result<Reachability> {
    let t = Instant::now();
    // One graph per distinct radius (keyed by its bits: radii are exact
    // values from the file).
    let mut graphs: BTreeMap<u64, Arc<WorldGraph>> = BTreeMap::new();
    for a in &sc.agents {
        if let std::collections::btree_map::Entry::Vacant(e) = graphs.entry(a.radius.to_bits()) {
            let g = WorldGraph::build(sc, a.radius).map_err(|e| Error::Planner(e.to_string()))?;
            e.insert(Arc::new(g));
        }
    }
    let graph_ms = t.elapsed().as_secs_f64() * 1e3;
    let planners = sc
        .agents
        .iter()
        .map(|a| {
            let g = graphs[&a.radius.to_bits()].clone();
            Planner::new(g, PlannerSettings::from_scenario(sc, a.id))
                .map_err(|e| Error::Planner(e.to_string()))
        })
        .collect::<Result<Vec<_>>>()?;

    let t = Instant::now();
    let next = AtomicUsize::new(0);
    let one = |i: usize| task_reach(sc, &planners, i);
    let mut verdicts: Vec<(usize, TaskReach)> = std::thread::scope(|s| {
        let workers: Vec<_> = (0..threads.max(1))
            .map(|_| {
                s.spawn(|| {
                    let mut mine = Vec::new();
                    loop {
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        if i >= sc.tasks.len() {
                            break mine;
                        }
                        mine.push((i, one(i)));
                    }
                })
            })
            .collect();
        workers
            .into_iter()
            .flat_map(|w| w.join().expect("a reachability worker panicked"))
            .collect()
    });
    verdicts.sort_by_key(|(i, _)| *i);
    Ok(Reachability {
        tasks: verdicts.into_iter().map(|(_, v)| v).collect(),
        graphs: graphs.len(),
        graph_ms,
        solve_ms: t.elapsed().as_secs_f64() * 1e3,
    })
}

fn task_reach(sc: &Scenario, planners: &[Planner], i: usize) -> TaskReach {
    let t0 = Instant::now();
    let ms = || t0.elapsed().as_secs_f64() * 1e3;
    let task = &sc.tasks[i];
    let target = Target::from_task(task);
    let departure = |a: usize| Departure {
        position: sc.agents[a].start,
        time: 0.0,
    };
    let mut order: Vec<(f64, usize)> = planners
        .iter()
        .enumerate()
        .filter_map(|(a, p)| p.free_space_cost(&departure(a), &target).map(|c| (c, a)))
        .collect();
    order.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
    let (mut solves, mut rejected) = (0, 0);
    for (_, a) in order {
        solves += 1;
        let plan = planners[a].plan(&departure(a), &target);
        if plan.status != PlanStatus::Solved {
            continue;
        }
        let visit = [(target, plan.arrival_time)];
        if !stgcs::verify::verify_trajectory(sc, a, &plan.control_points, &visit).ok() {
            rejected += 1;
            continue;
        }
        return TaskReach {
            task: task.name.clone(),
            reached_by: Some(a),
            solves,
            cost: plan.cost,
            rejected,
            ms: ms(),
        };
    }
    TaskReach {
        task: task.name.clone(),
        reached_by: None,
        solves,
        cost: f64::INFINITY,
        rejected,
        ms: ms(),
    }
}
