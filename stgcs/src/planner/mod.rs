//! Per-agent planner: the query checks, the cost-cap loop and the first
//! curve of a trapped departure; the exact per-query pruning and the
//! mapping from the world graph to the GCS problems it solves are in
//! `prune`.

use std::sync::Arc;
use std::time::Instant;

mod prune;

use crate::gcs::{self, GcsOptions, GcsProblem, GcsResult, GcsSettings};
use crate::{
    BoundSource, Departure, NoPlanReason, Plan, PlanStatus, Point4, Result, StgcsError, Target,
    WorldGraph,
};

/// Per-agent planner settings (defaults from the scenario's [planner]).
#[derive(Debug, Clone, PartialEq)]
pub struct PlannerSettings {
    /// m/s; the agent's `max_speed`.
    pub max_speed: f64,
    /// Bezier degree per set (scenario default 3).
    pub order: u32,
    /// Minimum time between consecutive control points, λε (default 0.05 s).
    pub min_dt: f64,
    /// Cost weights (default time 1, distance 0.02, smooth 0.01).
    pub weights: scenario::Weights,
    /// Distinct paths tried by rounding (default 10).
    pub rounding_paths: u32,
    /// Random walks drawn by rounding (default 100).
    pub rounding_trials: u32,
    /// Seeds rounding: the mission seed, so every agent gets the same bits.
    pub seed: u64,
    /// How every leg's GCS problem is solved (default
    /// [`GcsSettings::default`]; the benchmarks' baseline sets
    /// [`GcsSettings::baseline`]).
    pub gcs: GcsSettings,
    /// The first cost cap's margin over the free-space cost: a detour of
    /// this fraction of the distance flown at full speed (default 0.05).
    pub cap_detour: f64,
    /// Factor by which the cap's margin grows per step (default 3).
    pub cap_growth: f64,
    /// A solution at most this much (relative) above its cap ends the cap
    /// loop (default 1e-3): a wider graph could add only trajectories
    /// dearer than the cap, and solving it again on a graph often
    /// identical would buy nothing.
    pub cap_near: f64,
}

impl PlannerSettings {
    /// The agent's speed and the scenario's planner section. An out-of-range
    /// agent id falls back to the first agent's speed (or 1 m/s); callers
    /// check ids with `Scenario::agent` first.
    pub fn from_scenario(s: &scenario::Scenario, agent: usize) -> PlannerSettings {
        let max_speed = s
            .agents
            .get(agent)
            .or(s.agents.first())
            .map_or(1.0, |a| a.max_speed);
        PlannerSettings {
            max_speed,
            order: s.planner.order,
            min_dt: s.planner.min_dt,
            weights: s.planner.weights,
            rounding_paths: s.planner.rounding_paths,
            rounding_trials: s.planner.rounding_trials,
            seed: s.mission.seed,
            gcs: GcsSettings::default(),
            cap_detour: 0.05,
            cap_growth: 3.0,
            cap_near: 1e-3,
        }
    }

    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(StgcsError::Settings(m));
        if !(self.max_speed.is_finite() && self.max_speed > 0.0) {
            return bad(format!(
                "max_speed must be finite and > 0, got {}",
                self.max_speed
            ));
        }
        if self.order == 0 {
            return bad("order must be >= 1, got 0".into());
        }
        if !(self.min_dt.is_finite() && self.min_dt > 0.0) {
            return bad(format!(
                "min_dt must be finite and > 0, got {}",
                self.min_dt
            ));
        }
        // Time may weigh 0 here (no cost cap then); the scenario needs > 0.
        if let Err(e) = self.weights.validate(false) {
            return bad(e.to_string());
        }
        if self.rounding_paths == 0 {
            return bad("rounding_paths must be >= 1, got 0".into());
        }
        if self.rounding_trials == 0 {
            return bad("rounding_trials must be >= 1, got 0".into());
        }
        if !(self.cap_detour.is_finite() && self.cap_detour > 0.0) {
            return bad(format!(
                "cap_detour must be finite and > 0, got {}",
                self.cap_detour
            ));
        }
        if !(self.cap_growth.is_finite() && self.cap_growth > 1.0) {
            return bad(format!(
                "cap_growth must be finite and > 1, got {}",
                self.cap_growth
            ));
        }
        if !(self.cap_near.is_finite() && self.cap_near >= 0.0) {
            return bad(format!(
                "cap_near must be finite and >= 0, got {}",
                self.cap_near
            ));
        }
        self.gcs.validate()
    }

    /// Rounding's budget and seed, as every leg's problem carries them.
    pub fn gcs_options(&self) -> GcsOptions {
        GcsOptions {
            rounding_paths: self.rounding_paths,
            rounding_trials: self.rounding_trials,
            seed: self.seed,
        }
    }
}

/// Planner for one agent over a shared [`WorldGraph`].
pub struct Planner {
    /// The decomposition, shared by every agent of this radius.
    graph: Arc<WorldGraph>,
    /// Validated in [`Planner::new`].
    settings: PlannerSettings,
    /// Directed edges passable at this agent's speed, as adjacency lists.
    out: Vec<Vec<usize>>,
    /// Per-query pruning and the cost cap (off only in tests).
    pruning: bool,
}

/// What one leg's solve produced, with the exact problem of the final
/// (confirmed) solve for export.
#[derive(Debug, Clone)]
pub struct LegSolve {
    /// The leg as the caller uses it.
    pub plan: Plan,
    /// The problem of the last solve (`None` when no solve was needed,
    /// e.g. the target is unreachable in the pruned graph).
    pub problem: Option<GcsProblem>,
    /// `plan` expressed on `problem` (path indices into its sets).
    pub result: Option<GcsResult>,
    /// Cost caps tried, in order (+inf: uncapped).
    pub caps: Vec<f64>,
    /// One entry per cap tried.
    pub attempts: Vec<CapAttempt>,
    /// Wall-clock time of the whole leg, pruning included (ms).
    pub total_ms: f64,
}

/// One solve of the cap loop (diagnostics for tests and benchmarks).
#[derive(Debug, Clone, PartialEq)]
pub struct CapAttempt {
    /// The cost cap (+inf: uncapped).
    pub cap: f64,
    /// Sets of the pruned problem (0: pruning left no path).
    pub num_sets: usize,
    /// Edges of the pruned problem.
    pub num_edges: usize,
    /// `None`: pruning left no source-to-target path (no solve).
    pub status: Option<PlanStatus>,
    /// The solve's cost (+inf unless solved).
    pub cost: f64,
    /// The solve's relaxation bound.
    pub lower_bound: f64,
    /// The solve's wall-clock time (ms).
    pub solve_ms: f64,
}

const EPS: f64 = 1e-6;

/// The best trajectory found over the caps.
struct Found {
    /// Its spec cost.
    cost: f64,
    /// Visited world-graph sets.
    set_path: Vec<usize>,
    /// One curve per visited set.
    control_points: Vec<Vec<Point4>>,
}

/// A checked leg query: where it starts and what any trajectory costs.
struct Start {
    /// The departure (x, y, z, t).
    x0: [f64; 4],
    /// World sets containing it.
    sources: Vec<usize>,
    /// The arrival window clipped to [departure, horizon].
    w0: f64,
    /// See `w0`.
    w1: f64,
    /// Obstacle-free cost: a lower bound on every trajectory of the leg.
    c_free: f64,
}

/// What the cap loop gathers over its solves.
#[derive(Default)]
struct CapLoop {
    /// The cheapest trajectory of any cap.
    best: Option<Found>,
    /// Some solve failed numerically.
    trouble: bool,
    /// Summed over the solves (ms).
    relaxation_ms: f64,
    /// Summed over the solves (ms).
    rounding_ms: f64,
    /// Summed over the solves (ms).
    solve_ms: f64,
}

fn norm3(a: &[f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

/// min over [a, b] of a convex function (ternary search); (argmin, value).
fn min_convex(a: f64, b: f64, f: &dyn Fn(f64) -> f64) -> (f64, f64) {
    let (mut lo, mut hi) = (a, b);
    for _ in 0..100 {
        if hi - lo <= 1e-12 * (1.0 + hi.abs()) {
            break;
        }
        let m1 = lo + (hi - lo) / 3.0;
        let m2 = hi - (hi - lo) / 3.0;
        if f(m1) <= f(m2) {
            hi = m2;
        } else {
            lo = m1;
        }
    }
    let x = 0.5 * (lo + hi);
    let mut best = (x, f(x));
    for y in [a, b] {
        let v = f(y);
        if v < best.1 {
            best = (y, v);
        }
    }
    best
}

impl Planner {
    pub fn new(graph: Arc<WorldGraph>, settings: PlannerSettings) -> Result<Planner> {
        settings.validate()?;
        let n = graph.num_sets();
        let mut out = vec![Vec::new(); n];
        for c in graph.contacts() {
            if c.passable(settings.max_speed, true) {
                out[c.u].push(c.v);
            }
            if c.passable(settings.max_speed, false) {
                out[c.v].push(c.u);
            }
        }
        for l in out.iter_mut() {
            l.sort_unstable();
        }
        Ok(Planner {
            graph,
            settings,
            out,
            pruning: true,
        })
    }

    /// Turns the per-query pruning and the cost cap off (for tests that
    /// check pruning does not change the optimum): the full graph is solved.
    pub fn with_pruning(mut self, on: bool) -> Planner {
        self.pruning = on;
        self
    }

    pub fn settings(&self) -> &PlannerSettings {
        &self.settings
    }

    pub fn graph(&self) -> &Arc<WorldGraph> {
        &self.graph
    }

    /// Directed edges passable at this agent's speed.
    pub fn num_edges(&self) -> usize {
        self.out.iter().map(|l| l.len()).sum()
    }

    /// Sets containing the departure point; a point a hair outside every
    /// set (e.g. a previous leg's numerically computed arrival) gets the
    /// solver's own source tolerance, 1e-6.
    fn source_sets(&self, x0: &[f64; 4]) -> Vec<usize> {
        let s = self.graph.sets_containing(x0, 1e-7);
        if s.is_empty() {
            self.graph.sets_containing(x0, 1e-6)
        } else {
            s
        }
    }

    /// Plans one leg. Deterministic: same inputs, same bits.
    pub fn plan(&self, from: &Departure, to: &Target) -> Plan {
        self.plan_with_problem(from, to).plan
    }

    /// Where and when the agent leaves `task` after flying there from
    /// `from` (the task's position at arrival, after its duration); None
    /// if that leg has no trajectory.
    pub fn departure_after(&self, from: &Departure, task: &scenario::Task) -> Option<Departure> {
        let to = Target::from_task(task);
        let leg = self.plan(from, &to);
        (leg.status == PlanStatus::Solved).then(|| Departure {
            position: to.position_at(leg.arrival_time),
            time: leg.arrival_time + task.duration,
        })
    }

    /// Plans one leg and returns the exact GCS problem of the final solve:
    /// checks the query, flies a trapped departure's first curve outside
    /// the graph, then solves under growing cost caps until a solution
    /// confirms its cap (see the crate docs).
    pub fn plan_with_problem(&self, from: &Departure, to: &Target) -> LegSolve {
        let t_all = Instant::now();
        let mut leg = LegSolve::unsolved();
        let start = match self.start(from, to) {
            Ok(s) => s,
            Err(reason) => {
                leg.plan.reason = Some(reason);
                return leg;
            }
        };
        if let Some(leg) = self.escape_trap(from, to, &start) {
            return LegSolve {
                total_ms: t_all.elapsed().as_secs_f64() * 1e3,
                ..leg
            };
        }
        let (w0, w1) = (start.w0, start.w1);
        if !(0..self.graph.num_sets()).any(|i| self.target_span(i, to, w0, w1).is_some()) {
            leg.plan.reason = Some(NoPlanReason::TargetBlocked);
            return leg;
        }
        let caps = self.cost_caps(from, to, &start);
        let run = self.run_caps(&mut leg, &caps, from, to, &start);
        leg.plan.relaxation_ms = run.relaxation_ms;
        leg.plan.rounding_ms = run.rounding_ms;
        leg.plan.solve_ms = run.solve_ms;
        leg.total_ms = t_all.elapsed().as_secs_f64() * 1e3;
        self.finish(&mut leg, run, start.c_free);
        leg
    }

    /// Checks the query and finds where it starts; the reason when the leg
    /// has no trajectory for a reason seen before any solve.
    fn start(&self, from: &Departure, to: &Target) -> Result<Start, NoPlanReason> {
        let h = self.graph.horizon();
        let (s0, t0) = (from.position, from.time);
        let finite = s0
            .iter()
            .chain(to.position.iter())
            .chain(to.velocity.iter())
            .chain(to.window.iter())
            .all(|v| v.is_finite())
            && t0.is_finite();
        if !finite || t0 < 0.0 || t0 > h {
            return Err(NoPlanReason::InvalidQuery);
        }
        let w0 = to.window[0].max(t0);
        let w1 = to.window[1].min(h);
        // Cheapest obstacle-free arrival: a lower bound on any leg's cost.
        let c_free = self
            .free_space_cost(from, to)
            .ok_or(NoPlanReason::WindowUnreachable)?;
        let x0 = [s0[0], s0[1], s0[2], t0];
        let sources = self.source_sets(&x0);
        if sources.is_empty() {
            return Err(NoPlanReason::DepartureBlocked);
        }
        Ok(Start {
            x0,
            sources,
            w0,
            w1,
            c_free,
        })
    }

    /// A curve lasts at least order × min_dt; a departure that close to
    /// the end of every set it is in (beside an obstacle about to vanish)
    /// has no first curve in the graph. Its first curve is flown outside
    /// it, if free (see [`Self::plan_after_first_curve`]); None when the
    /// departure is not trapped or neither curve is free.
    fn escape_trap(&self, from: &Departure, to: &Target, start: &Start) -> Option<LegSolve> {
        let st = &self.settings;
        let t0 = from.time;
        let hover = st.order as f64 * st.min_dt;
        let trapped =
            (start.sources.iter()).all(|&i| self.graph.set_bbox(i).1[3] < t0 + hover - EPS);
        if !trapped || t0 + hover > self.graph.horizon() {
            return None;
        }
        self.plan_after_first_curve(from, to, start.sources[0], hover, start.c_free)
    }

    /// Cost caps: the free-space cost plus a margin for a `cap_detour`
    /// detour flown at full speed, the margin times `cap_growth` per step,
    /// then none (+inf). The
    /// margin scales with the distance, not the cost: a leg that must wait
    /// for its window has a large, fixed time cost, and 5 % of it would let
    /// the agent wander.
    fn cost_caps(&self, from: &Departure, to: &Target, start: &Start) -> Vec<f64> {
        let st = &self.settings;
        let w = st.weights;
        let (s0, t0) = (from.position, from.time);
        let mut caps = Vec::new();
        let q0 = to.position_at(start.w0);
        let d0 = norm3(&[q0[0] - s0[0], q0[1] - s0[1], q0[2] - s0[2]]);
        let m0 = st.cap_detour * (d0 * (w.time / st.max_speed + w.distance) + w.time);
        if self.pruning && w.time > 0.0 {
            let c_max = w.time * (start.w1 - t0) + w.distance * st.max_speed * (start.w1 - t0);
            let mut m = m0;
            while start.c_free + m < c_max {
                caps.push(start.c_free + m);
                m *= st.cap_growth;
            }
        }
        caps.push(f64::INFINITY);
        caps
    }

    /// Solves the leg under `caps` in turn until a solution confirms its
    /// cap: it costs at most the cap (every trajectory of cost ≤ cap lies
    /// in the capped graph). A dearer solution widens the cap towards its
    /// cost; no solution moves to the next cap, up to the uncapped graph.
    fn run_caps(
        &self,
        leg: &mut LegSolve,
        caps: &[f64],
        from: &Departure,
        to: &Target,
        start: &Start,
    ) -> CapLoop {
        let mut run = CapLoop::default();
        let c_free = start.c_free;
        let mut next_cap = 0usize;
        let mut cap = caps[0];
        loop {
            leg.caps.push(cap);
            let (x0, w0, w1) = (&start.x0, start.w0, start.w1);
            let lb = match self.build_problem(x0, &start.sources, to, from.time, w0, w1, cap) {
                None => {
                    leg.problem = None;
                    leg.result = None;
                    leg.attempts.push(CapAttempt {
                        cap,
                        num_sets: 0,
                        num_edges: 0,
                        status: None,
                        cost: f64::INFINITY,
                        lower_bound: f64::INFINITY,
                        solve_ms: 0.0,
                    });
                    f64::NEG_INFINITY
                }
                Some((prob, map)) => self.solve_at_cap(leg, &mut run, cap, prob, &map),
            };
            if let Some(b) = run.best.as_ref() {
                if b.cost <= cap * (1.0 + self.settings.cap_near) {
                    // Every trajectory of cost <= cap lies in this capped
                    // graph, so min(its relaxation bound, cap) is a global
                    // bound; and a wider graph adds only trajectories dearer
                    // than the cap, at most `cap_near` cheaper than b.cost.
                    if lb.is_finite() {
                        leg.plan.lower_bound = Some(lb.min(cap));
                        leg.plan.bound_source = Some(BoundSource::Relaxation);
                    }
                    break;
                }
                // Widen towards the best cost found (reached, it confirms by
                // construction); at most `cap_growth` times the margin per
                // step keeps graphs small.
                cap = b
                    .cost
                    .min(c_free + self.settings.cap_growth * (cap - c_free));
                continue;
            }
            // No solution at this cap: widen, up to the uncapped graph,
            // whether the relaxation was infeasible or rounding found no
            // path in a feasible one. The latter is what a cap below every
            // trajectory's cost looks like when the relaxation is weak.
            next_cap += 1;
            if next_cap >= caps.len() {
                break;
            }
            cap = caps[next_cap];
        }
        run
    }

    /// Solves one cap's problem (`map`: its sets in the world graph),
    /// records the attempt, keeps the best trajectory in `run`, and leaves
    /// the problem and the best trajectory expressed on it in `leg`.
    /// Returns the relaxation bound of a solved leg (else −inf).
    fn solve_at_cap(
        &self,
        leg: &mut LegSolve,
        run: &mut CapLoop,
        cap: f64,
        mut prob: GcsProblem,
        map: &[usize],
    ) -> f64 {
        // No path, or a wide gap: more rounding from the same relaxation
        // (see `GcsSettings::escalation`). The exported problem records the
        // budget that was used.
        let (mut r, stats) = gcs::solve(&prob, &self.settings.gcs);
        prob.options.rounding_paths = stats.budget.0;
        prob.options.rounding_trials = stats.budget.1;
        leg.attempts.push(CapAttempt {
            cap,
            num_sets: prob.sets.len(),
            num_edges: prob.edges.len(),
            status: Some(r.status),
            cost: r.cost,
            lower_bound: r.lower_bound,
            solve_ms: r.solve_ms,
        });
        run.relaxation_ms += r.relaxation_ms;
        run.rounding_ms += r.rounding_ms;
        run.solve_ms += r.solve_ms;
        leg.plan.num_sets = prob.sets.len();
        leg.plan.num_edges = prob.edges.len();
        let mut lb = f64::NEG_INFINITY;
        match r.status {
            PlanStatus::Solved => {
                lb = r.lower_bound;
                if run.best.as_ref().is_none_or(|b| r.cost < b.cost) {
                    run.best = Some(Found {
                        cost: r.cost,
                        set_path: r.path.iter().map(|&i| map[i]).collect(),
                        control_points: r.control_points.clone(),
                    });
                }
            }
            PlanStatus::Infeasible => {}
            PlanStatus::NumericalTrouble => run.trouble = true,
        }
        // Express the best solution so far on this problem's indices.
        if let Some(b) = run.best.as_ref() {
            let inv: std::collections::BTreeMap<usize, usize> =
                map.iter().enumerate().map(|(k, &g)| (g, k)).collect();
            if b.set_path.iter().all(|g| inv.contains_key(g)) {
                r.status = PlanStatus::Solved;
                r.cost = b.cost;
                r.path = b.set_path.iter().map(|g| inv[g]).collect();
                r.control_points = b.control_points.clone();
            }
        }
        leg.result = Some(r);
        leg.problem = Some(prob);
        lb
    }

    /// The plan from what the cap loop found, and the exported result in
    /// step with it.
    fn finish(&self, leg: &mut LegSolve, run: CapLoop, c_free: f64) {
        if let Some(found) = run.best {
            let cps = found.control_points;
            leg.plan.status = PlanStatus::Solved;
            leg.plan.cost = found.cost;
            leg.plan.arrival_time = cps.last().and_then(|c| c.last()).map_or(f64::NAN, |p| p[3]);
            leg.plan.set_path = found.set_path;
            leg.plan.control_points = cps;
            if leg.plan.lower_bound.is_none_or(|b| !b.is_finite()) {
                // The confirming relaxation gave no certified bound: the
                // obstacle-free cost is still one, of every trajectory.
                leg.plan.lower_bound = Some(c_free);
                leg.plan.bound_source = Some(BoundSource::FreeSpace);
            }
        } else if run.trouble {
            leg.plan.status = PlanStatus::NumericalTrouble;
            leg.plan.reason = Some(NoPlanReason::Numerical);
        } else {
            // The window is reachable in free space and the target is free
            // at some time in it, yet no graph (up to the uncapped one) has
            // a passable source-to-target path, or its relaxation is
            // infeasible: the free space does not connect them in time.
            leg.plan.reason = Some(NoPlanReason::NotConnected);
        }
        if let Some(r) = leg.result.as_mut() {
            if leg.plan.status == PlanStatus::Solved {
                r.lower_bound = leg.plan.lower_bound.unwrap_or(f64::NEG_INFINITY);
            }
            r.relaxation_ms = run.relaxation_ms;
            r.rounding_ms = run.rounding_ms;
            r.solve_ms = run.solve_ms;
            if leg.plan.status != PlanStatus::Solved {
                r.status = leg.plan.status;
            }
        }
    }

    /// The leg from `from` whose first curve, `dur` seconds long, is flown
    /// outside the graph (see [`Self::plan_with_problem`]): straight at
    /// full speed towards the target's position at the free-space optimal
    /// arrival, or a hover, whichever is free and gives the cheaper leg
    /// (the hover is not planned when the flight's leg already costs no
    /// more than the hover's free-space bound). The curve is the plan's
    /// first, in `first_set`; the exported problem is the one from its
    /// end. The bound is the free-space cost of the leg itself. None when
    /// neither curve is free.
    fn plan_after_first_curve(
        &self,
        from: &Departure,
        to: &Target,
        first_set: usize,
        dur: f64,
        c_free: f64,
    ) -> Option<LegSolve> {
        let st = &self.settings;
        let w = st.weights;
        let (s0, t1) = (from.position, from.time + dur);
        let (_, tf) = self.free_space_optimum(from, to)?;
        let q = to.position_at(tf);
        let gap = [q[0] - s0[0], q[1] - s0[1], q[2] - s0[2]];
        let d = norm3(&gap);
        let step = if d > 0.0 {
            (st.max_speed * dur * (1.0 - 1e-6)).min(d) / d
        } else {
            0.0
        };
        let toward: [f64; 3] = std::array::from_fn(|k| s0[k] + step * gap[k]);
        let mut ends = vec![toward];
        if toward != s0 {
            ends.push(s0);
        }
        let mut best: Option<LegSolve> = None;
        for s1 in ends {
            let curve_cost =
                w.time * dur + w.distance * norm3(&std::array::from_fn(|k| s1[k] - s0[k]));
            let later = Departure {
                position: s1,
                time: t1,
            };
            if let Some(b) = best
                .as_ref()
                .filter(|b| b.plan.status == PlanStatus::Solved)
            {
                // The hover's leg costs at least this.
                let floor = self.free_space_cost(&later, to).unwrap_or(f64::INFINITY);
                if b.plan.cost <= floor + curve_cost {
                    break;
                }
            }
            if !self.graph.world.segment_free(s0, from.time, s1, t1) {
                continue;
            }
            let mut leg = self.plan_with_problem(&later, to);
            if leg.plan.status == PlanStatus::Solved {
                let n = st.order as usize;
                let curve: Vec<Point4> = (0..=n)
                    .map(|i| {
                        let f = i as f64 / n as f64;
                        let p: [f64; 3] = std::array::from_fn(|k| s0[k] + f * (s1[k] - s0[k]));
                        [p[0], p[1], p[2], from.time + f * dur]
                    })
                    .collect();
                leg.plan.control_points.insert(0, curve);
                leg.plan.set_path.insert(0, first_set);
                leg.plan.cost += curve_cost;
                leg.plan.lower_bound = Some(c_free);
                leg.plan.bound_source = Some(BoundSource::FreeSpace);
            }
            let better = match best.as_ref() {
                None => true,
                Some(b) => {
                    leg.plan.status == PlanStatus::Solved
                        && (b.plan.status != PlanStatus::Solved || leg.plan.cost < b.plan.cost)
                }
            };
            if better {
                best = Some(leg);
            }
        }
        best
    }

    /// The pruned problem of a leg under cost cap `cap` (+inf: window
    /// only), without solving it; `None` when pruning leaves no path.
    /// For diagnostics, benchmarks and export of a chosen cap.
    pub fn pruned_problem(&self, from: &Departure, to: &Target, cap: f64) -> Option<GcsProblem> {
        let t0 = from.time;
        let w0 = to.window[0].max(t0);
        let w1 = to.window[1].min(self.graph.horizon());
        let x0 = [from.position[0], from.position[1], from.position[2], t0];
        let sources = self.source_sets(&x0);
        self.build_problem(&x0, &sources, to, t0, w0, w1, cap)
            .map(|(p, _)| p)
    }

    /// Lower bound on the cost of the leg ignoring obstacles (None: the
    /// target cannot be reached in its window even in free space).
    pub fn free_space_cost(&self, from: &Departure, to: &Target) -> Option<f64> {
        self.free_space_optimum(from, to).map(|o| o.0)
    }

    /// [`Self::free_space_cost`] and the arrival time that attains it.
    fn free_space_optimum(&self, from: &Departure, to: &Target) -> Option<(f64, f64)> {
        let st = &self.settings;
        let (s0, t0) = (from.position, from.time);
        let w0 = to.window[0].max(t0);
        let w1 = to.window[1].min(self.graph.horizon());
        if w0 > w1 {
            return None;
        }
        let gap = |tf: f64| {
            let q = to.position_at(tf);
            norm3(&[q[0] - s0[0], q[1] - s0[1], q[2] - s0[2]])
        };
        let reach = |tf: f64| gap(tf) - st.max_speed * (tf - t0);
        if min_convex(w0, w1, &reach).1 > EPS {
            return None;
        }
        let w = st.weights;
        let f = |tf: f64| {
            let c = w.time * (tf - t0) + w.distance * gap(tf);
            let r = reach(tf);
            if r > EPS {
                c + 1e6 * r
            } else {
                c
            }
        };
        let (tf, c) = min_convex(w0, w1, &f);
        Some((c, tf))
    }
}

impl LegSolve {
    /// No trajectory yet, nothing tried.
    fn unsolved() -> LegSolve {
        LegSolve {
            plan: unsolved_plan(),
            problem: None,
            result: None,
            caps: Vec::new(),
            attempts: Vec::new(),
            total_ms: 0.0,
        }
    }
}

fn unsolved_plan() -> Plan {
    Plan {
        status: PlanStatus::Infeasible,
        cost: f64::INFINITY,
        lower_bound: None,
        bound_source: None,
        reason: None,
        arrival_time: f64::NAN,
        set_path: Vec::new(),
        control_points: Vec::new(),
        relaxation_ms: 0.0,
        rounding_ms: 0.0,
        solve_ms: 0.0,
        num_sets: 0,
        num_edges: 0,
    }
}
