//! ST-GCS legs, cached by exact departure state and task.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

use stgcs::{Departure, Plan, PlanStatus, Planner, Target, WorldGraph};

use crate::bound::chain_bound;
use crate::reserve::{self, HoverTask, ObsSet, Piece, Reservation, Reserved, Seg};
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
///
/// **Reservations** ([`StgcsScorer::set_reservations`]): every leg and
/// path it returns then keeps clear of other agents' committed
/// trajectories (docs/deconfliction.md, "Reservations in the planner"): a
/// leg is planned alone (that cache is kept), checked exactly against the
/// reservations, and re-planned around the parts it comes too close to,
/// as moving obstacles in a world graph of their own, until clean (at most
/// [`MAX_ROUNDS`] re-plans; then infeasible). Solving ahead never
/// re-plans: a path whose leg would need it is not solved further ahead.
pub struct StgcsScorer {
    planner: Planner,
    start: Departure,
    max_speed: f64,
    targets: Vec<Target>,
    durations: Vec<f64>,
    cache: BTreeMap<LegKey, Cached>,
    stats: ScorerStats,
    /// The world the re-planning graphs are built from (`None` for a
    /// scorer made by [`StgcsScorer::new`]: a leg that conflicts is then
    /// infeasible).
    base: Option<Arc<scenario::Scenario>>,
    /// This agent's id, when known: its own reservation is ignored.
    id: Option<usize>,
    /// The agent's radius (the world graph's).
    radius: f64,
    /// The tasks as the service-hover check sees them.
    hovers: Vec<HoverTask>,
    /// The reservations as given, and the margin (a repeated call with the
    /// same ones keeps the deconflicted legs).
    given: (Vec<Reservation>, f64),
    /// The reservations in checkable form.
    reserved: Reserved,
    /// Legs checked against the current reservations: the alone plan when
    /// clean, else the re-planned one (feasible or not).
    deconf: BTreeMap<LegKey, Arc<Plan>>,
    /// Planners over world graphs with reservation parts added, by the
    /// obstacles' geometry (kept across reservation changes: the same boxes
    /// are the same world; cleared when it holds [`MAX_WORLDS`]).
    worlds: BTreeMap<Geom, Arc<Planner>>,
    /// Re-plans by (leg, the added obstacles' geometry): a pure function of
    /// the two, so kept across reservation changes; a leg whose conflicts
    /// are with parts that did not move is re-checked, not re-solved
    /// (cleared when it holds [`MAX_REPLANS`]).
    replans: BTreeMap<(LegKey, Geom), Arc<Plan>>,
}

/// The added obstacles of a re-planning world, canonical: per box its
/// min, max, velocity, start, end as bits, sorted.
type Geom = Vec<[u64; 11]>;

/// Re-plans per leg before a leg that still conflicts is given up.
pub const MAX_ROUNDS: usize = 8;
/// Re-planning world graphs kept at a time.
const MAX_WORLDS: usize = 32;
/// Re-planned legs kept at a time.
const MAX_REPLANS: usize = 4096;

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
            start: Departure {
                position: start,
                time: 0.0,
            },
            max_speed,
            targets: tasks.iter().map(Target::from_task).collect(),
            durations: tasks.iter().map(|t| t.duration).collect(),
            cache: BTreeMap::new(),
            stats: ScorerStats::default(),
            base: None,
            id: None,
            radius: planner.graph().radius(),
            hovers: tasks
                .iter()
                .enumerate()
                .map(|(task, t)| HoverTask {
                    task,
                    position: t.position,
                    velocity: t.velocity,
                    duration: t.duration,
                })
                .collect(),
            given: (Vec::new(), 0.0),
            reserved: Reserved::default(),
            deconf: BTreeMap::new(),
            worlds: BTreeMap::new(),
            replans: BTreeMap::new(),
            planner,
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
        let mut sc = Self::new(planner, a.start, a.max_speed, &s.tasks);
        sc.base = Some(Arc::new(s.clone()));
        sc.id = Some(agent);
        Ok(sc)
    }

    /// Keeps every leg and path this scorer returns from now on at least
    /// r_me + r_other + `margin` (centre to centre) from every reservation
    /// at every instant: each leg's flight, its service-time hover, and the
    /// hover after a path's last task until the horizon (a path whose
    /// final hover conflicts is infeasible at its last leg). Reservations
    /// of this agent's own id are ignored; the wait at the start before the
    /// first departure is not checked here. Replacing them drops only the
    /// legs checked against the old ones (the same ones again keep them);
    /// their re-plans are kept by the geometry they avoided, so a leg whose
    /// conflicts are with parts that did not change is checked again but
    /// not solved again. An empty list restores the alone plans.
    pub fn set_reservations(&mut self, res: Vec<Reservation>, margin: f64) {
        if self.given.0 == res && self.given.1.to_bits() == margin.to_bits() {
            return;
        }
        self.reserved = Reserved::new(res.clone(), margin, self.radius, self.id);
        self.given = (res, margin);
        self.deconf.clear();
    }

    /// Drops the re-planned legs and re-planning worlds kept across
    /// reservation changes (and the legs checked against the current
    /// ones): what `set_reservations` did before they were kept, for
    /// comparisons, or to free memory. Changes no result.
    pub fn forget_replans(&mut self) {
        self.deconf.clear();
        self.replans.clear();
        self.worlds.clear();
    }

    /// The reservations set last.
    pub fn reservations(&self) -> &[Reservation] {
        &self.given.0
    }

    /// The plan of one leg as this scorer returns it: re-planned around the
    /// reservations when it needed that, else the alone plan; `None` if it
    /// was never solved.
    pub fn effective(&self, from: &Departure, task: usize) -> Option<&Arc<Plan>> {
        let k = key(from, task);
        if self.reserved.is_empty() {
            return self.cache.get(&k).map(|c| &c.plan);
        }
        self.deconf.get(&k)
    }

    /// Cached legs (feasible or not, solved ahead or not).
    pub fn cache_len(&self) -> usize {
        self.cache.len()
    }

    /// The cached alone plan of one leg (reservations ignored), if it was
    /// ever solved.
    pub fn cached(&self, from: &Departure, task: usize) -> Option<&Arc<Plan>> {
        self.cache.get(&key(from, task)).map(|c| &c.plan)
    }

    /// The shortest a leg can take: one Bezier curve of `order` steps of at
    /// least `min_dt` each.
    fn min_leg_time(&self) -> f64 {
        let st = self.planner.settings();
        f64::from(st.order) * st.min_dt
    }

    /// The leg as returned: alone, then checked against the reservations.
    fn plan(&mut self, from: &Departure, task: usize) -> Option<Arc<Plan>> {
        let alone = self.plan_alone(from, task)?;
        Some(self.deconflict(from, task, alone))
    }

    /// The leg planned as if the agent were alone in the sky (cached).
    fn plan_alone(&mut self, from: &Departure, task: usize) -> Option<Arc<Plan>> {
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

    /// `alone` checked against the reservations, re-planned if it needs
    /// it (cached per leg until the reservations change).
    fn deconflict(&mut self, from: &Departure, task: usize, alone: Arc<Plan>) -> Arc<Plan> {
        if self.reserved.is_empty() || alone.status != PlanStatus::Solved {
            return alone;
        }
        let k = key(from, task);
        if let Some(p) = self.deconf.get(&k) {
            return p.clone();
        }
        let out = self.replan(from, task, alone);
        self.deconf.insert(k, out.clone());
        out
    }

    /// What solving ahead may use without re-planning: the checked leg
    /// when known, the alone plan when it is clean, else `None`.
    fn deconflict_quiet(
        &mut self,
        from: &Departure,
        task: usize,
        alone: Arc<Plan>,
    ) -> Option<Arc<Plan>> {
        if self.reserved.is_empty() || alone.status != PlanStatus::Solved {
            return Some(alone);
        }
        let k = key(from, task);
        if let Some(p) = self.deconf.get(&k) {
            return Some(p.clone());
        }
        let hits = reserve::conflicts(
            &self.reserved,
            &alone.control_points,
            alone.arrival_time,
            &self.hovers[task],
            &ObsSet::new(),
        );
        hits.is_empty().then(|| {
            self.deconf.insert(k, alone.clone());
            alone
        })
    }

    /// The constraint-generation loop: check, add the reservation parts
    /// hit as obstacles, re-plan in that world, until clean; a leg that
    /// cannot be cleaned (infeasible re-plan, no new part hit, or
    /// [`MAX_ROUNDS`] re-plans) is infeasible.
    fn replan(&mut self, from: &Departure, task: usize, alone: Arc<Plan>) -> Arc<Plan> {
        let hover = self.hovers[task];
        let mut set = ObsSet::new();
        let mut plan = alone.clone();
        for round in 0..=MAX_ROUNDS {
            let hits = reserve::conflicts(
                &self.reserved,
                &plan.control_points,
                plan.arrival_time,
                &hover,
                &set,
            );
            if hits.is_empty() {
                return plan;
            }
            if round == 0 {
                self.stats.deconflicted += 1;
            }
            let before = set.len();
            set.extend(hits);
            if set.len() == before || round == MAX_ROUNDS {
                break;
            }
            let Some(geom) = self.geometry(&set) else {
                break;
            };
            let memo = (key(from, task), geom);
            let mut next = match self.replans.get(&memo) {
                Some(p) => {
                    self.stats.cache_hits += 1;
                    (**p).clone()
                }
                None => {
                    let Some(planner) = self.planner_for(&memo.1) else {
                        break;
                    };
                    self.stats.solves += 1;
                    let p = planner.plan(from, &self.targets[task]);
                    if self.replans.len() >= MAX_REPLANS {
                        self.replans.clear();
                    }
                    self.replans.insert(memo, Arc::new(p.clone()));
                    p
                }
            };
            // The leg's solve times are those of all its solves.
            next.relaxation_ms += plan.relaxation_ms;
            next.rounding_ms += plan.rounding_ms;
            next.solve_ms += plan.solve_ms;
            plan = Arc::new(next);
            if plan.status != PlanStatus::Solved {
                return plan;
            }
        }
        Arc::new(blocked(&plan))
    }

    /// The moving obstacles that keep a leg clear of the reservation parts
    /// `set`, canonical (see [`Geom`]); `None` without a base scenario.
    fn geometry(&self, set: &ObsSet) -> Option<Geom> {
        let horizon = self.base.as_ref()?.mission.horizon;
        let mut g: Geom = reserve::obstacles(&self.reserved, set, &self.hovers, horizon)
            .iter()
            .map(|o| {
                let mut b = [0u64; 11];
                let v = o.min.iter().chain(&o.max).chain(&o.velocity);
                for (x, y) in b.iter_mut().zip(v) {
                    *x = y.to_bits();
                }
                b[9] = o.start.to_bits();
                b[10] = o.end_time().to_bits();
                b
            })
            .collect();
        g.sort_unstable();
        Some(g)
    }

    /// A planner over the world with the obstacles `geom` added; `None`
    /// without a base scenario or if the graph cannot be built (the leg is
    /// then infeasible, never unsafe).
    fn planner_for(&mut self, geom: &Geom) -> Option<Arc<Planner>> {
        if let Some(p) = self.worlds.get(geom) {
            return Some(p.clone());
        }
        let mut world = (**self.base.as_ref()?).clone();
        let f = |b: &[u64]| -> [f64; 3] { std::array::from_fn(|k| f64::from_bits(b[k])) };
        world
            .world
            .moving_obstacles
            .extend(
                geom.iter()
                    .enumerate()
                    .map(|(i, b)| scenario::MovingObstacle {
                        name: format!("reserved-{i}"),
                        min: f(&b[0..3]),
                        max: f(&b[3..6]),
                        velocity: f(&b[6..9]),
                        start: f64::from_bits(b[9]),
                        end: Some(f64::from_bits(b[10])),
                    }),
            );
        let graph = WorldGraph::build(&world, self.radius).ok()?;
        self.stats.graphs += 1;
        let planner = Planner::new(Arc::new(graph), self.planner.settings().clone()).ok()?;
        let planner = Arc::new(planner);
        if self.worlds.len() >= MAX_WORLDS {
            self.worlds.clear();
        }
        self.worlds.insert(geom.clone(), planner.clone());
        Some(planner)
    }

    /// Whether hovering at the end of `leg` (a path's last) from its
    /// arrival until the horizon keeps clear of every reservation.
    fn final_hover_clear(&self, leg: &Leg) -> bool {
        if self.reserved.is_empty() {
            return true;
        }
        let horizon = self.planner.graph().horizon().max(leg.arrival_time);
        let hover = Seg::hover(leg.next.position, leg.arrival_time, horizon);
        !self.reserved.hits(&Piece::Line(hover))
    }

    /// Makes `eval` infeasible at its last leg when that leg's final hover
    /// conflicts with a reservation.
    fn check_final(&self, eval: &mut PathEval) {
        if eval.feasible {
            if let Some(last) = eval.legs.last() {
                if !self.final_hover_clear(last) {
                    eval.legs.pop();
                    eval.feasible = false;
                }
            }
        }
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
            // Legs re-planned around reservations are planned one by one
            // below; only the alone legs are solved in parallel.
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
                let plan = k.and_then(|k| {
                    let alone = self.cache[&k].plan.clone();
                    if count {
                        Some(self.deconflict(&dep[i], task, alone))
                    } else {
                        self.deconflict_quiet(&dep[i], task, alone)
                    }
                });
                let leg = plan.and_then(|p| leg_of(&p, &dep[i], task, self.durations[task]));
                match leg {
                    Some(l) => {
                        dep[i] = l.next;
                        out[i].legs.push(l);
                    }
                    None => out[i].feasible = false,
                }
            }
        }
        for e in &mut out {
            self.check_final(e);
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

/// A leg given up on: `plan` (the last re-plan, still conflicting) made
/// infeasible, without a trajectory (no [`stgcs::NoPlanReason`] fits, so
/// none is given).
fn blocked(plan: &Plan) -> Plan {
    Plan {
        status: PlanStatus::Infeasible,
        cost: f64::INFINITY,
        lower_bound: None,
        bound_source: None,
        reason: None,
        arrival_time: f64::NAN,
        set_path: Vec::new(),
        control_points: Vec::new(),
        ..plan.clone()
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

    /// The legs one after another, then the final hover checked against
    /// the reservations.
    fn evaluate_from(&mut self, from: &Departure, path: &[usize]) -> PathEval {
        let mut legs = Vec::with_capacity(path.len());
        let mut dep = *from;
        let mut feasible = true;
        for &task in path {
            match self.leg(&dep, task) {
                Some(l) => {
                    dep = l.next;
                    legs.push(l);
                }
                None => {
                    feasible = false;
                    break;
                }
            }
        }
        let mut eval = PathEval { legs, feasible };
        self.check_final(&mut eval);
        eval
    }

    /// The alone legs one after another (counted like any request).
    fn feasible_alone(&mut self, from: &Departure, path: &[usize]) -> Option<bool> {
        if self.reserved.is_empty() {
            return None;
        }
        let mut dep = *from;
        for &task in path {
            let Some(plan) = self.plan_alone(&dep, task) else {
                return Some(false);
            };
            let Some(l) = leg_of(&plan, &dep, task, self.durations[task]) else {
                return Some(false);
            };
            dep = l.next;
        }
        Some(true)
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
        // The plans bid are the plans flown: re-planned where needed.
        eval.legs
            .iter()
            .map(|l| self.effective(&l.departure, l.task).cloned())
            .collect()
    }
}
