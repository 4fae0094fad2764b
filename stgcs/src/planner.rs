//! Per-agent planner: exact per-query pruning, the cost-cap loop, and the
//! mapping between the world graph and the GCS problems it solves.

use std::sync::Arc;
use std::time::Instant;

use crate::gcs::{self, GcsOptions, GcsProblem, GcsResult, GcsSet, GcsSource, GcsTarget};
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
    /// How the convex programs are written (default: both over junction
    /// points, degree 1; see [`gcs::Formulation`]).
    pub formulation: gcs::Formulation,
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
            formulation: gcs::Formulation::default(),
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
        let w = self.weights;
        for (name, v) in [
            ("time", w.time),
            ("distance", w.distance),
            ("smooth", w.smooth),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(format!("weights.{name} must be finite and >= 0, got {v}"));
            }
        }
        if self.rounding_paths == 0 {
            return bad("rounding_paths must be >= 1, got 0".into());
        }
        if self.rounding_trials == 0 {
            return bad("rounding_trials must be >= 1, got 0".into());
        }
        Ok(())
    }
}

/// Planner for one agent over a shared [`WorldGraph`].
pub struct Planner {
    graph: Arc<WorldGraph>,
    settings: PlannerSettings,
    /// Directed edges passable at this agent's speed, as adjacency lists.
    out: Vec<Vec<usize>>,
    pruning: bool,
}

/// What one leg's solve produced, with the exact problem of the final
/// (confirmed) solve for export.
#[derive(Debug, Clone)]
pub struct LegSolve {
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
    pub cap: f64,
    pub num_sets: usize,
    pub num_edges: usize,
    /// `None`: pruning left no source-to-target path (no solve).
    pub status: Option<PlanStatus>,
    pub cost: f64,
    pub lower_bound: f64,
    pub solve_ms: f64,
}

const EPS: f64 = 1e-6;

/// Relative gap between the rounded cost and the relaxation bound above
/// which rounding gets one more round with a larger budget (and, where
/// that helped, the second opinion). 1 % for the reduced programs since
/// 18 Dec, the tolerance the oracle tests allow: at 2 % a leg whose
/// rounding landed 1.75 % above its bound was not retried, and more paths
/// found 0.6 % above the oracle instead of 1.3 % (random worlds: 3 of 8
/// legs above the oracle by > 1 % fixed). On the benchmark's 279 legs no
/// cost rose, 6 fell, city-10x30 took 7.6 % and city-20x60 1.9 % longer in
/// all. The baselines keep 2 %, the rule they were measured with.
fn rounding_gap(f: gcs::Formulation) -> f64 {
    match f {
        gcs::Formulation::Reduced => 0.01,
        _ => 0.02,
    }
}

/// A solution at most this much (relative) above the cost cap ends the cap
/// loop: a wider graph could add only trajectories dearer than the cap.
/// Before 17 Dec the cap was always widened to the solution's cost and the
/// leg solved again, on a graph often identical (city-20x60: 31 of 180
/// legs took two caps, street-13's second one 0.08 % wider at 243 ms).
const CAP_NEAR: f64 = 1e-3;

/// (cost, world-graph set path, control points).
type Best = (f64, Vec<usize>, Vec<Vec<[f64; 4]>>);

/// One leg's pruning inputs.
struct Query {
    s0: [f64; 3],
    t0: f64,
    w0: f64,
    /// Latest arrival under the cap.
    t_end: f64,
    cap: f64,
    to: Target,
    /// Every usable trajectory stays in this 4D box (see `clip_box`).
    clip: ([f64; 4], [f64; 4]),
}

fn dist_to_box(p: &[f64; 3], lo: &[f64; 4], hi: &[f64; 4]) -> f64 {
    let mut d2 = 0.0;
    for k in 0..3 {
        let e = (lo[k] - p[k]).max(p[k] - hi[k]).max(0.0);
        d2 += e * e;
    }
    d2.sqrt()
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

    /// Plans one leg and returns the exact GCS problem of the final solve.
    pub fn plan_with_problem(&self, from: &Departure, to: &Target) -> LegSolve {
        let t_all = Instant::now();
        let mut leg = LegSolve {
            plan: infeasible_plan(),
            problem: None,
            result: None,
            caps: Vec::new(),
            attempts: Vec::new(),
            total_ms: 0.0,
        };
        let st = &self.settings;
        let w = st.weights;
        let h = self.graph.horizon();
        let s0 = from.position;
        let t0 = from.time;
        let finite = s0
            .iter()
            .chain(to.position.iter())
            .chain(to.velocity.iter())
            .chain(to.window.iter())
            .all(|v| v.is_finite())
            && t0.is_finite();
        if !finite || t0 < 0.0 || t0 > h {
            leg.plan.reason = Some(NoPlanReason::InvalidQuery);
            return leg;
        }
        let w0 = to.window[0].max(t0);
        let w1 = to.window[1].min(h);
        // Cheapest obstacle-free arrival: a lower bound on any leg's cost.
        let Some(c_free) = self.free_space_cost(from, to) else {
            leg.plan.reason = Some(NoPlanReason::WindowUnreachable);
            return leg;
        };
        let x0 = [s0[0], s0[1], s0[2], t0];
        let sources = self.source_sets(&x0);
        if sources.is_empty() {
            leg.plan.reason = Some(NoPlanReason::DepartureBlocked);
            return leg;
        }
        // A curve lasts at least order × min_dt; a departure that close to
        // the end of every set it is in (beside an obstacle about to
        // vanish) has no first curve in the graph. Its first curve is flown
        // outside it, if free: straight at full speed towards where the
        // free-space optimum arrives, or a hover; the leg is planned from
        // its end, and the cheaper of the two kept.
        let hover = st.order as f64 * st.min_dt;
        let trapped = (sources.iter()).all(|&i| self.graph.set_bbox(i).1[3] < t0 + hover - EPS);
        if trapped && t0 + hover <= h {
            if let Some(leg) = self.plan_after_first_curve(from, to, sources[0], hover, c_free) {
                return LegSolve {
                    total_ms: t_all.elapsed().as_secs_f64() * 1e3,
                    ..leg
                };
            }
        }
        if !(0..self.graph.num_sets()).any(|i| self.target_span(i, to, w0, w1).is_some()) {
            leg.plan.reason = Some(NoPlanReason::TargetBlocked);
            return leg;
        }
        // Cost caps: the free-space cost plus a margin for a 5 % detour
        // flown at full speed, the margin tripled per step, then none. The
        // margin scales with the distance, not the cost: a leg that must
        // wait for its window has a large, fixed time cost, and 5 % of it
        // would let the agent wander (city legs: 154 sets instead of 30).
        let mut caps = Vec::new();
        let q0 = to.position_at(w0);
        let d0 = norm3(&[q0[0] - s0[0], q0[1] - s0[1], q0[2] - s0[2]]);
        let m0 = 0.05 * (d0 * (w.time / st.max_speed + w.distance) + w.time);
        if self.pruning && w.time > 0.0 {
            let c_max = w.time * (w1 - t0) + w.distance * st.max_speed * (w1 - t0);
            let mut m = m0;
            while c_free + m < c_max {
                caps.push(c_free + m);
                m *= 3.0;
            }
        }
        caps.push(f64::INFINITY);

        // (cost, world set path, control points) of the best solution so far.
        let mut best: Option<Best> = None;
        let (mut relax_ms, mut round_ms, mut solve_ms) = (0.0, 0.0, 0.0);
        let mut trouble = false;
        let mut next_cap = 0usize;
        let mut cap = caps[0];
        loop {
            leg.caps.push(cap);
            let mut lb = f64::NEG_INFINITY;
            match self.build_problem(&x0, &sources, to, t0, w0, w1, cap) {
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
                }
                Some((mut prob, map)) => {
                    // No path, or a gap above `rounding_gap`: more rounding from the same
                    // relaxation (5x the paths and 10x the walks, then, while
                    // no path is found or the last round found a cheaper one
                    // and the gap is still wide, 20x and 50x). The exported
                    // problem records the budget that was used.
                    let o = &prob.options;
                    let escalate = [
                        (
                            o.rounding_paths.saturating_mul(5),
                            o.rounding_trials.saturating_mul(10),
                        ),
                        (
                            o.rounding_paths.saturating_mul(20),
                            o.rounding_trials.saturating_mul(50),
                        ),
                    ];
                    let (mut r, stats) = gcs::solve_formulated(
                        &prob,
                        &escalate,
                        rounding_gap(st.formulation),
                        st.formulation,
                    );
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
                    relax_ms += r.relaxation_ms;
                    round_ms += r.rounding_ms;
                    solve_ms += r.solve_ms;
                    leg.plan.num_sets = prob.sets.len();
                    leg.plan.num_edges = prob.edges.len();
                    match r.status {
                        PlanStatus::Solved => {
                            lb = r.lower_bound;
                            let path: Vec<usize> = r.path.iter().map(|&i| map[i]).collect();
                            if best.as_ref().is_none_or(|b| r.cost < b.0) {
                                best = Some((r.cost, path, r.control_points.clone()));
                            }
                        }
                        PlanStatus::Infeasible => {}
                        PlanStatus::NumericalTrouble => trouble = true,
                    }
                    // Express the best solution so far on this problem's indices.
                    if let Some(b) = best.as_ref() {
                        let inv: std::collections::BTreeMap<usize, usize> =
                            map.iter().enumerate().map(|(k, &g)| (g, k)).collect();
                        if b.1.iter().all(|g| inv.contains_key(g)) {
                            r.status = PlanStatus::Solved;
                            r.cost = b.0;
                            r.path = b.1.iter().map(|g| inv[g]).collect();
                            r.control_points = b.2.clone();
                        }
                    }
                    leg.result = Some(r);
                    leg.problem = Some(prob);
                }
            }
            if let Some(b) = best.as_ref() {
                if b.0 <= cap * (1.0 + CAP_NEAR) {
                    // Every trajectory of cost <= cap lies in this capped
                    // graph, so min(its relaxation bound, cap) is a global
                    // bound; and a wider graph adds only trajectories dearer
                    // than the cap, at most CAP_NEAR cheaper than b.0.
                    if lb.is_finite() {
                        leg.plan.lower_bound = Some(lb.min(cap));
                        leg.plan.bound_source = Some(BoundSource::Relaxation);
                    }
                    break;
                }
                // Widen towards the best cost found (reached, it confirms by
                // construction); at most 3x the margin per step keeps
                // graphs small.
                cap = b.0.min(c_free + 3.0 * (cap - c_free));
                continue;
            }
            // No solution at this cap: widen, up to the uncapped graph,
            // whether the relaxation was infeasible or rounding found no
            // path in a feasible one. The latter is what a cap below every
            // trajectory's cost looks like when the relaxation is weak (a
            // random world: capped graphs at 23.2 and 29.5, relaxation
            // bound 20.1, the one trajectory 40.2 after a 17 s wait); until
            // 18 Dec the loop gave up after two such caps and called the
            // leg numerical trouble.
            next_cap += 1;
            if next_cap >= caps.len() {
                break;
            }
            cap = caps[next_cap];
        }
        leg.plan.relaxation_ms = relax_ms;
        leg.plan.rounding_ms = round_ms;
        leg.plan.solve_ms = solve_ms;
        leg.total_ms = t_all.elapsed().as_secs_f64() * 1e3;
        if let Some((cost, path, cps)) = best {
            leg.plan.status = PlanStatus::Solved;
            leg.plan.cost = cost;
            leg.plan.arrival_time = cps.last().and_then(|c| c.last()).map_or(f64::NAN, |p| p[3]);
            leg.plan.set_path = path;
            leg.plan.control_points = cps;
            if leg.plan.lower_bound.is_none_or(|b| !b.is_finite()) {
                // The confirming relaxation gave no certified bound: the
                // obstacle-free cost is still one, of every trajectory.
                leg.plan.lower_bound = Some(c_free);
                leg.plan.bound_source = Some(BoundSource::FreeSpace);
            }
        } else if trouble {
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
            r.relaxation_ms = relax_ms;
            r.rounding_ms = round_ms;
            r.solve_ms = solve_ms;
            if leg.plan.status != PlanStatus::Solved {
                r.status = leg.plan.status;
            }
        }
        leg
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

    /// A 4D box containing every trajectory that could matter under the
    /// cap: τ ∈ [τ₀, t_end]; per axis, |s_k − s₀_k| + |s_k − p_k(τ_f)| ≤ L
    /// where L bounds the path length d₁ + d₂: by the speed,
    /// L = v_max (t_end − τ₀), and by the cost, since τ_f − τ₀ ≥ L / v_max,
    /// (w_d + w_t / v_max) L ≤ cap.
    fn clip_box(
        &self,
        s0: &[f64; 3],
        t0: f64,
        w0: f64,
        t_end: f64,
        cap: f64,
        to: &Target,
    ) -> ([f64; 4], [f64; 4]) {
        let vm = self.settings.max_speed;
        let w = self.settings.weights;
        let mut l = vm * (t_end - t0);
        let rate = w.distance + w.time / vm;
        if cap.is_finite() && rate > 0.0 {
            l = l.min(cap / rate);
        }
        let l = l.max(0.0) + 1e-6;
        let (pa, pb) = (to.position_at(w0), to.position_at(t_end));
        let mut lo = [0.0; 4];
        let mut hi = [0.0; 4];
        for k in 0..3 {
            let (pmin, pmax) = (pa[k].min(pb[k]), pa[k].max(pb[k]));
            lo[k] = s0[k].min(pmin).min(0.5 * (s0[k] + pmin - l));
            hi[k] = s0[k].max(pmax).max(0.5 * (s0[k] + pmax + l));
        }
        lo[3] = t0;
        hi[3] = t_end;
        (lo, hi)
    }

    /// Whether some trajectory of cost ≤ `q.cap` could pass through set `i`
    /// (a necessary condition, so pruning on it is exact). The set is cut
    /// into time slabs; in each, its spatial extent is bounded from the
    /// rows that involve one axis and time (static faces and moving-obstacle
    /// facets), and the slab must be reachable from the departure, able to
    /// reach the target inside its window, and cheap enough:
    /// w_t (τ_f − τ₀) + w_d (d₁ + d₂) ≤ cap.
    fn may_use(&self, i: usize, q: &Query) -> bool {
        let g = &*self.graph;
        let (lo, hi) = g.set_bbox(i);
        let (a, b) = g.set(i);
        self.may_use_region(lo, hi, a.iter().zip(b), q)
    }

    /// [`Self::may_use`] for the region {x in the box lo..hi, rows hold}.
    fn may_use_region<'r>(
        &self,
        lo: [f64; 4],
        hi: [f64; 4],
        rows: impl Iterator<Item = (&'r [f64; 4], &'r f64)> + Clone,
        q: &Query,
    ) -> bool {
        let vm = self.settings.max_speed;
        let w = self.settings.weights;
        let (mut lo, mut hi) = (lo, hi);
        for k in 0..4 {
            lo[k] = lo[k].max(q.clip.0[k]);
            hi[k] = hi[k].min(q.clip.1[k]);
            if lo[k] > hi[k] + EPS {
                return false;
            }
        }
        let ta = lo[3].max(q.t0);
        let tb = hi[3].min(q.t_end);
        if tb < ta - EPS {
            return false;
        }
        const SLABS: usize = 12;
        let n = if tb - ta > 1e-6 { SLABS } else { 1 };
        for j in 0..n {
            let sa = ta + (tb - ta) * j as f64 / n as f64;
            let sb = if j + 1 == n {
                tb
            } else {
                ta + (tb - ta) * (j + 1) as f64 / n as f64
            };
            let (mut l, mut h) = (lo, hi);
            let mut empty = false;
            for (r, &bb) in rows.clone() {
                let axes: Vec<usize> = (0..3).filter(|&k| r[k] != 0.0).collect();
                if axes.len() != 1 {
                    continue;
                }
                let k = axes[0];
                let v1 = (bb - r[3] * sa) / r[k];
                let v2 = (bb - r[3] * sb) / r[k];
                if r[k] > 0.0 {
                    h[k] = h[k].min(v1.max(v2));
                } else {
                    l[k] = l[k].max(v1.min(v2));
                }
                if l[k] > h[k] + EPS {
                    empty = true;
                    break;
                }
            }
            if empty {
                continue;
            }
            let d1 = dist_to_box(&q.s0, &l, &h);
            if d1 > vm * (sb - q.t0) + EPS {
                continue;
            }
            let a0 = q.w0.max(sa);
            if a0 > q.t_end + EPS {
                continue;
            }
            let f = |tf: f64| {
                let d2 = dist_to_box(&q.to.position_at(tf), &l, &h);
                let h1 = d2 - vm * (tf - sa);
                let h2 = d1 + d2 - vm * (tf - q.t0);
                let gc = if q.cap.is_finite() {
                    w.time * (tf - q.t0) + w.distance * (d1 + d2) - q.cap
                } else {
                    f64::NEG_INFINITY
                };
                h1.max(h2).max(gc)
            };
            if min_convex(a0.min(q.t_end), q.t_end, &f).1 <= EPS {
                return true;
            }
        }
        false
    }

    /// The times τ ∈ [lo, hi] at which the target line (p + vτ, τ) is in
    /// set `i` (an interval, as the set is convex); `None` if never.
    fn target_span(&self, i: usize, to: &Target, lo: f64, hi: f64) -> Option<(f64, f64)> {
        let (a, b) = self.graph.set(i);
        let (mut lo, mut hi) = (lo, hi);
        for (r, &bb) in a.iter().zip(b) {
            let coef = r[0] * to.velocity[0] + r[1] * to.velocity[1] + r[2] * to.velocity[2] + r[3];
            let rhs = bb - (r[0] * to.position[0] + r[1] * to.position[1] + r[2] * to.position[2]);
            if coef.abs() < 1e-12 {
                if rhs < -1e-9 {
                    return None;
                }
            } else if coef > 0.0 {
                hi = hi.min((rhs + 1e-9) / coef);
            } else {
                lo = lo.max((rhs + 1e-9) / coef);
            }
        }
        (lo <= hi).then_some((lo, hi))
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

    /// The pruned GCS problem for cost cap `cap` (+inf: only the window),
    /// and the map from its set indices to world-graph indices. `None` when
    /// the pruned graph has no source-to-target path.
    #[allow(clippy::too_many_arguments)]
    fn build_problem(
        &self,
        x0: &[f64; 4],
        sources: &[usize],
        to: &Target,
        t0: f64,
        w0: f64,
        w1: f64,
        cap: f64,
    ) -> Option<(GcsProblem, Vec<usize>)> {
        let st = &self.settings;
        let w = st.weights;
        let g = &*self.graph;
        let n = g.num_sets();
        let s0 = [x0[0], x0[1], x0[2]];
        let t_end = if cap.is_finite() && w.time > 0.0 {
            w1.min(t0 + cap / w.time)
        } else {
            w1
        };
        if t_end < w0 - EPS {
            return None;
        }
        let clip = if self.pruning {
            self.clip_box(&s0, t0, w0, t_end, cap, to)
        } else {
            ([f64::NEG_INFINITY; 4], [f64::INFINITY; 4])
        };
        let mut keep = vec![true; n];
        if self.pruning {
            let q = Query {
                s0,
                t0,
                w0,
                t_end,
                cap,
                to: *to,
                clip,
            };
            for (i, k) in keep.iter_mut().enumerate() {
                *k = self.may_use(i, &q);
            }
        }
        // Target sets: the target line (p + vτ, τ), τ ∈ [w0, t_end], meets the set.
        let is_target: Vec<bool> = (0..n)
            .map(|i| keep[i] && self.target_span(i, to, w0, t_end).is_some())
            .collect();
        // Passable edges between kept sets whose junction passes the same test.
        let q = Query {
            s0,
            t0,
            w0,
            t_end,
            cap,
            to: *to,
            clip,
        };
        let mut out: Vec<Vec<usize>> = vec![Vec::new(); n];
        let mut inn: Vec<Vec<usize>> = vec![Vec::new(); n];
        for u in (0..n).filter(|&u| keep[u]) {
            for &v in &self.out[u] {
                if !keep[v] {
                    continue;
                }
                if self.pruning {
                    let ((lu, hu), (lv, hv)) = (g.set_bbox(u), g.set_bbox(v));
                    let mut lo = lu;
                    let mut hi = hu;
                    for k in 0..4 {
                        lo[k] = lo[k].max(lv[k]);
                        hi[k] = hi[k].min(hv[k]);
                    }
                    let (au, bu) = g.set(u);
                    let (av, bv) = g.set(v);
                    if !self.may_use_region(lo, hi, au.iter().zip(bu).chain(av.iter().zip(bv)), &q)
                    {
                        continue;
                    }
                }
                out[u].push(v);
                inn[v].push(u);
            }
        }
        // Forward reachability from the sources, backward from the targets.
        let fwd = crate::graph::reachable(&out, sources.iter().copied(), |s| keep[s]);
        let targets = (0..n).filter(|&i| is_target[i]);
        let bwd = crate::graph::reachable(&inn, targets, |u| fwd[u]);
        let map: Vec<usize> = (0..n).filter(|&i| bwd[i]).collect();
        if map.is_empty() {
            return None;
        }
        let mut local = vec![usize::MAX; n];
        for (k, &i) in map.iter().enumerate() {
            local[i] = k;
        }
        let sets: Vec<GcsSet> = map
            .iter()
            .map(|&i| {
                let (a, b) = g.set(i);
                // Axis rows tightened to the clip box (exact: no usable
                // trajectory leaves it), which also tightens the relaxation.
                let b = a
                    .iter()
                    .zip(b)
                    .map(|(r, &bb)| {
                        let nz: Vec<usize> = (0..4).filter(|&k| r[k] != 0.0).collect();
                        match nz.as_slice() {
                            [k] if r[*k] > 0.0 => bb.min(clip.1[*k] * r[*k]),
                            [k] => bb.min(clip.0[*k] * r[*k]),
                            _ => bb,
                        }
                    })
                    .collect();
                GcsSet { a: a.to_vec(), b }
            })
            .collect();
        let mut edges = Vec::new();
        for &u in &map {
            for &v in &out[u] {
                if local[v] != usize::MAX {
                    edges.push((local[u], local[v]));
                }
            }
        }
        edges.sort_unstable();
        let src: Vec<usize> = sources
            .iter()
            .filter(|&&s| local[s] != usize::MAX)
            .map(|&s| local[s])
            .collect();
        let tgt: Vec<usize> = map
            .iter()
            .enumerate()
            .filter(|(_, &i)| is_target[i])
            .map(|(k, _)| k)
            .collect();
        if src.is_empty() || tgt.is_empty() {
            return None;
        }
        let v = to.velocity;
        let target = GcsTarget {
            a: vec![[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, -1.0]],
            b: vec![t_end, 0.0 - w0],
            // `0.0 - v` writes +0.0 (not -0.0) for a static task.
            a_eq: vec![
                [1.0, 0.0, 0.0, 0.0 - v[0]],
                [0.0, 1.0, 0.0, 0.0 - v[1]],
                [0.0, 0.0, 1.0, 0.0 - v[2]],
            ],
            b_eq: to.position.to_vec(),
            sets: tgt,
        };
        Some((
            GcsProblem {
                order: st.order,
                max_speed: st.max_speed,
                min_dt: st.min_dt,
                weights: st.weights,
                sets,
                edges,
                source: GcsSource {
                    point: *x0,
                    sets: src,
                },
                target,
                options: GcsOptions {
                    rounding_paths: st.rounding_paths,
                    rounding_trials: st.rounding_trials,
                    seed: st.seed,
                },
            },
            map,
        ))
    }
}

fn infeasible_plan() -> Plan {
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
