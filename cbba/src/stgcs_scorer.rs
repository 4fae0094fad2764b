//! ST-GCS legs, cached by exact departure state and task.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

use stgcs::{Departure, Plan, PlanStatus, Planner, Target, WorldGraph};

use crate::bound::chain_bound;
use crate::scorer::{agent_of, Leg, PathEval, Scorer, ScorerStats};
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
///
/// Legs solved ahead by [`Scorer::prefetch`] wait in the cache uncounted;
/// the first request for one counts the solve it stands for, so `solves`
/// and `cache_hits` are those of a run without prefetching.
pub struct StgcsScorer {
    planner: Planner,
    start: Departure,
    max_speed: f64,
    targets: Vec<Target>,
    durations: Vec<f64>,
    cache: BTreeMap<LegKey, Cached>,
    stats: ScorerStats,
}

/// A solved leg; `counted` is false while it was only solved ahead.
struct Cached {
    plan: Arc<Plan>,
    counted: bool,
}

impl Cached {
    /// Accounts one request for this leg: a cache hit, or the solve it
    /// stands for when it was solved ahead and not asked for yet.
    fn take(&mut self, stats: &mut ScorerStats) -> Arc<Plan> {
        if self.counted {
            stats.cache_hits += 1;
        } else {
            self.counted = true;
            stats.solves += 1;
            stats.speculative -= 1;
        }
        self.plan.clone()
    }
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

    /// Cached legs (feasible or not, solved ahead or not).
    pub fn cache_len(&self) -> usize {
        self.cache.len()
    }

    /// The cached plan of one leg, if it was ever solved.
    pub fn cached(&self, from: &Departure, task: usize) -> Option<&Arc<Plan>> {
        self.cache.get(&key(from, task)).map(|c| &c.plan)
    }

    /// The shortest a leg can take: one Bezier curve of `order` steps of at
    /// least `min_dt` each.
    fn min_leg_time(&self) -> f64 {
        let st = self.planner.settings();
        f64::from(st.order) * st.min_dt
    }

    fn plan(&mut self, from: &Departure, task: usize) -> Option<Arc<Plan>> {
        let k = key(from, task);
        if let Some(c) = self.cache.get_mut(&k) {
            return Some(c.take(&mut self.stats));
        }
        if intercept(from, &self.targets[task], self.max_speed).is_none() {
            self.stats.pruned += 1;
            return None;
        }
        self.stats.solves += 1;
        let plan = Arc::new(self.planner.plan(from, &self.targets[task]));
        self.cache.insert(
            k,
            Cached {
                plan: plan.clone(),
                counted: true,
            },
        );
        Some(plan)
    }

    /// Plans the paths leg by leg in waves (every path's first leg, then
    /// every second leg, ...); the distinct legs of a wave that are not
    /// cached are solved on up to `threads` threads. With `count`, every
    /// request is a solve, a cache hit or pruned exactly as in one-by-one
    /// evaluation (a leg asked twice is solved once); without, nothing is
    /// counted but the legs solved ahead (`speculative`).
    fn waves(
        &mut self,
        paths: &[(Departure, Vec<usize>)],
        threads: usize,
        count: bool,
    ) -> Vec<PathEval> {
        let mut out: Vec<PathEval> = paths
            .iter()
            .map(|_| PathEval {
                legs: Vec::new(),
                feasible: true,
            })
            .collect();
        let mut dep: Vec<Departure> = paths.iter().map(|p| p.0).collect();
        // Solving ahead counts nothing but the legs it solves.
        let mut quiet = ScorerStats::default();
        for depth in 0.. {
            // (path, leg key; None = pruned) in path order.
            let mut wave: Vec<(usize, Option<LegKey>)> = Vec::new();
            let mut jobs: Vec<(LegKey, Departure, Target)> = Vec::new();
            let mut queued = std::collections::BTreeSet::new();
            for (i, (_, path)) in paths.iter().enumerate() {
                if !out[i].feasible || depth >= path.len() {
                    continue;
                }
                let task = path[depth];
                let k = key(&dep[i], task);
                let stats = if count { &mut self.stats } else { &mut quiet };
                if let Some(c) = self.cache.get_mut(&k) {
                    if count {
                        c.take(stats);
                    }
                    wave.push((i, Some(k)));
                } else if queued.contains(&k) {
                    stats.cache_hits += 1;
                    wave.push((i, Some(k)));
                } else if intercept(&dep[i], &self.targets[task], self.max_speed).is_none() {
                    stats.pruned += 1;
                    wave.push((i, None));
                } else {
                    if count {
                        self.stats.solves += 1;
                    } else {
                        self.stats.speculative += 1;
                    }
                    queued.insert(k);
                    jobs.push((k, dep[i], self.targets[task]));
                    wave.push((i, Some(k)));
                }
            }
            if wave.is_empty() {
                break;
            }
            let plans = solve_all(&self.planner, &jobs, threads);
            for ((k, _, _), plan) in jobs.iter().zip(plans) {
                let plan = Arc::new(plan);
                self.cache.insert(
                    *k,
                    Cached {
                        plan,
                        counted: count,
                    },
                );
            }
            for (i, k) in wave {
                let task = paths[i].1[depth];
                let leg = k.and_then(|k| {
                    leg_of(&self.cache[&k].plan, &dep[i], task, self.durations[task])
                });
                match leg {
                    Some(l) => {
                        dep[i] = l.next;
                        out[i].legs.push(l);
                    }
                    None => out[i].feasible = false,
                }
            }
        }
        out
    }
}

/// Plans every job, on up to `threads` scoped threads pulling jobs in
/// order; results in job order (each solve is deterministic, so which
/// thread ran it does not matter).
fn solve_all(planner: &Planner, jobs: &[(LegKey, Departure, Target)], threads: usize) -> Vec<Plan> {
    let workers = threads.min(jobs.len());
    if workers <= 1 {
        return jobs.iter().map(|(_, d, t)| planner.plan(d, t)).collect();
    }
    let next = AtomicUsize::new(0);
    let mut done: Vec<(usize, Plan)> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..workers)
            .map(|_| {
                s.spawn(|| {
                    let mut mine = Vec::new();
                    loop {
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        let Some((_, d, t)) = jobs.get(i) else { break };
                        mine.push((i, planner.plan(d, t)));
                    }
                    mine
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap_or_else(|e| std::panic::resume_unwind(e)))
            .collect()
    });
    done.sort_unstable_by_key(|(i, _)| *i);
    done.into_iter().map(|(_, p)| p).collect()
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

    /// The planner's cost is w_time · (arrival − departure) + w_distance ·
    /// control-polygon length + w_smooth · (≥ 0): summed over the legs, the
    /// times telescope to the last arrival minus the first departure and
    /// the service times between, and each polygon is no shorter than the
    /// straight chord (see `bound`).
    fn cost_lower_bound(&self, from: &Departure, path: &[usize]) -> Option<f64> {
        // The planner's speed is the real limit; the scorer's (equal when
        // built from a scenario) decides the rejections without a solve.
        let st = self.planner.settings();
        let b = chain_bound(
            from,
            path,
            &self.targets,
            &self.durations,
            self.max_speed.max(st.max_speed),
            self.min_leg_time(),
        )?;
        let w = st.weights;
        Some(w.time * b.total_time(from) + w.distance * b.dist)
    }

    /// Plans the paths in waves of legs, each wave's new legs on up to
    /// `threads` threads; counters and cache as one-by-one evaluation.
    fn evaluate_many(
        &mut self,
        paths: &[(Departure, Vec<usize>)],
        threads: usize,
    ) -> Vec<PathEval> {
        self.waves(paths, threads, true)
    }

    /// Solves the paths' legs ahead in waves, uncounted (see the type docs).
    fn prefetch(&mut self, paths: &[(Departure, Vec<usize>)], threads: usize) {
        self.waves(paths, threads, false);
    }

    fn leg_plans(&mut self, path: &[usize]) -> Option<Vec<Arc<Plan>>> {
        let eval = self.evaluate(path);
        if !eval.feasible {
            return None;
        }
        eval.legs
            .iter()
            .map(|l| {
                self.cache
                    .get(&key(&l.departure, l.task))
                    .map(|c| c.plan.clone())
            })
            .collect()
    }
}
