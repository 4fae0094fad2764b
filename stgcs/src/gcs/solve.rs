//! The driver: prune (see `net`), relax, round, repair, escalate, and
//! where that is not enough a second opinion. One relaxation is solved per
//! opinion; every further rounding round reuses its flows.

use std::collections::BTreeSet;
use std::time::Instant;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::formulation::{relaxation, Built};
use super::net::{relaxation_net, Net};
use super::problem::{GcsProblem, GcsResult};
use super::repair::repair;
use super::restriction::Candidate;
use super::rounding::{self, flow_graph, path_bound, FlowGraph};
use super::settings::{Formulation, GcsSettings};
use super::socp::{ModelSize, Outcome, Solution};
use crate::PlanStatus;

/// Sizes and counts of one [`solve`], for reports and benchmarks.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SolveStats {
    /// Sets left after pruning.
    pub sets: usize,
    /// Edges left after pruning.
    pub edges: usize,
    /// Size of the relaxation SOCP.
    pub relaxation: ModelSize,
    /// Interior-point iterations of the relaxation(s).
    pub relaxation_iterations: u32,
    /// Milliseconds building the relaxation (inside `relaxation_ms`).
    pub build_ms: f64,
    /// Distinct candidate paths rounding sampled.
    pub paths: usize,
    /// Interior-point iterations of every restriction solve.
    pub restriction_iterations: u32,
    /// Restriction solves spent by the local repair of the best path.
    pub repair_solves: usize,
    /// Times repair left a local optimum for its cheapest, dearer
    /// neighbour (the iterated local search).
    pub repair_kicks: usize,
    /// Candidate paths (rounded or repair) not solved: their cheap lower
    /// bound could not beat the best cost found, or they cannot be flown
    /// in time.
    pub bound_skips: usize,
    /// The rounding budget (paths, walks) last used.
    pub budget: (u32, u32),
    /// Best cost after each rounding round (escalations and the second
    /// opinion add rounds).
    pub round_costs: Vec<f64>,
    /// Whether the second opinion ran.
    pub second_opinion: bool,
}

impl SolveStats {
    /// Adds the counts of a second opinion `o` (sizes stay the first's).
    fn add(&mut self, o: &SolveStats) {
        self.relaxation_iterations += o.relaxation_iterations;
        self.paths += o.paths;
        self.restriction_iterations += o.restriction_iterations;
        self.repair_solves += o.repair_solves;
        self.repair_kicks += o.repair_kicks;
        self.bound_skips += o.bound_skips;
        self.round_costs.extend(&o.round_costs);
    }
}

/// Solves `p` as `settings` say: relaxation, rounding with escalation,
/// repair, and the second opinion (see the module docs of `gcs`).
/// `SolveStats::budget` is the rounding budget last used.
///
/// With `second_opinion`, a leg whose best path is still more than
/// `escalation_gap` above the bound after escalation, and whose escalation
/// found a cheaper path (so rounding, not the relaxation, is what holds it
/// back), or that found none, is solved again from the degree-1 relaxation
/// without the exit rows, whose optimal flows differ; the cheaper path wins
/// and the larger bound is kept (both are bounds).
pub fn solve(p: &GcsProblem, settings: &GcsSettings) -> (GcsResult, SolveStats) {
    let t0 = Instant::now();
    let empty = GcsResult::unsolved(p.sets.len(), p.edges.len());
    // Malformed problems cannot be solved; they are reported infeasible
    // rather than panicking (import_json/validate name the field).
    let Some(net) = p.validate().ok().and_then(|_| relaxation_net(p)) else {
        let r = GcsResult {
            solve_ms: ms(t0),
            ..empty
        };
        return (r, SolveStats::default());
    };
    let mut search = Search::default();
    let (mut r, mut st) = solve_net(p, &net, settings, false, empty.clone(), &mut search);
    // Only where more rounding helped: when more paths from the same flows
    // found nothing cheaper, the gap is the relaxation's, and another
    // relaxation's flows rarely do better.
    let helped = match st.round_costs.as_slice() {
        [first, .., last] => last < first,
        _ => false,
    };
    let wide = r.status == PlanStatus::NumericalTrouble
        || (r.status == PlanStatus::Solved
            && helped
            && wide_gap(r.cost, r.lower_bound, settings.escalation_gap));
    if settings.second_opinion && wide {
        // Shares what was tried (not solved twice) and the incumbent (a
        // candidate whose bound cannot beat it is skipped); its bound
        // starts at the first one.
        let floor = GcsResult {
            lower_bound: r.lower_bound,
            ..empty
        };
        let (r2, st2) = solve_net(p, &net, settings, true, floor, &mut search);
        st.second_opinion = true;
        st.add(&st2);
        let lb = r.lower_bound.max(r2.lower_bound);
        let (relax, round) = (
            r.relaxation_ms + r2.relaxation_ms,
            r.rounding_ms + r2.rounding_ms,
        );
        if r2.status == PlanStatus::Solved && (r.status != PlanStatus::Solved || r2.cost < r.cost) {
            r = r2;
        }
        r.lower_bound = lb;
        r.relaxation_ms = relax;
        r.rounding_ms = round;
    }
    r.solve_ms = ms(t0);
    (r, st)
}

/// Whether `cost` is more than `gap` (relative) above a finite bound: the
/// rule for one more rounding round, the second opinion and the kick.
pub(crate) fn wide_gap(cost: f64, bound: f64, gap: f64) -> bool {
    bound.is_finite() && cost - bound > gap * cost.abs()
}

/// What rounding has tried and the best it found (local indices), shared
/// by the second opinion.
#[derive(Default)]
struct Search {
    /// Paths solved or ruled out by their bound.
    seen: BTreeSet<Vec<usize>>,
    /// The cheapest solved path.
    best: Option<Candidate>,
}

/// One relaxation of `net` (`loose`: the second opinion's), rounded with
/// escalation and repaired; `r` is the empty result to fill (its
/// `lower_bound`, a bound already known, is kept if larger).
fn solve_net(
    p: &GcsProblem,
    net: &Net,
    s: &GcsSettings,
    loose: bool,
    mut r: GcsResult,
    search: &mut Search,
) -> (GcsResult, SolveStats) {
    let floor = r.lower_bound;
    let mut st = SolveStats::default();
    let t0 = Instant::now();
    st.sets = net.sets.len();
    st.edges = net.edges.len();
    let Some((built, sol)) = relax(p, net, s, loose, &mut r, &mut st) else {
        r.solve_ms = ms(t0);
        return (r, st);
    };
    r.lower_bound = r.lower_bound.max(floor);
    let t2 = Instant::now();
    let fg = flow_graph(p, net, Some((&built, &sol.x)));
    round(p, net, &fg, s, r.lower_bound, search, &mut st);
    r.rounding_ms = ms(t2);
    match search.best.as_ref() {
        Some(b) => {
            r.status = PlanStatus::Solved;
            r.cost = b.cost;
            r.path = b.path.iter().map(|&v| net.ids[v]).collect();
            r.control_points = b.curves.clone();
        }
        None => r.status = PlanStatus::NumericalTrouble,
    }
    r.solve_ms = ms(t0);
    (r, st)
}

/// Builds and solves the relaxation, setting `r.lower_bound` (−inf when it
/// is not certified) and `r.relaxation_ms`. None when it ends the solve:
/// infeasible (`r` stays so) or failed (numerical trouble).
fn relax(
    p: &GcsProblem,
    net: &Net,
    s: &GcsSettings,
    loose: bool,
    r: &mut GcsResult,
    st: &mut SolveStats,
) -> Option<(Built, Solution)> {
    let t1 = Instant::now();
    let built = relaxation(p, net, s.formulation, loose);
    st.build_ms = ms(t1);
    st.relaxation = built.model.size();
    let sol = built.model.solve(s.relaxation_tolerances);
    st.relaxation_iterations = sol.iterations;
    r.relaxation_ms = ms(t1);
    match sol.outcome {
        // An interior-point optimum is accurate to the solver's tolerances
        // only: `bound_slack` is taken off to keep the bound a bound.
        Outcome::Solved => {
            let v = sol.cost_primal.min(sol.cost_dual);
            r.lower_bound = v - s.bound_slack * (1.0 + v.abs());
        }
        Outcome::Almost => r.lower_bound = f64::NEG_INFINITY,
        Outcome::Infeasible => return None,
        Outcome::Failed => {
            r.status = PlanStatus::NumericalTrouble;
            return None;
        }
    }
    Some((built, sol))
}

/// Rounding rounds from one relaxation's flows: the greedy path and seeded
/// walks up to the budget, their restrictions cheapest bound first, then
/// repair of the best. Another round with the next `escalation` budget
/// follows while no path is found, or while the best is more than
/// `escalation_gap` above `lower_bound`: once, then (with
/// `escalate_while_it_pays`) as long as the last round found a cheaper
/// path. The best is left in `search.best`.
fn round(
    p: &GcsProblem,
    net: &Net,
    fg: &FlowGraph,
    s: &GcsSettings,
    lower_bound: f64,
    search: &mut Search,
    st: &mut SolveStats,
) {
    let o = &p.options;
    let escalate: Vec<(u32, u32)> = (s.escalation.iter())
        .map(|&(kp, kw)| {
            let paths = o.rounding_paths.saturating_mul(kp);
            (paths, o.rounding_trials.saturating_mul(kw))
        })
        .collect();
    let Search { seen, best } = search;
    let mut paths: Vec<Vec<usize>> = Vec::new();
    if let Some(g) = rounding::walk(fg, None) {
        if seen.insert(g.clone()) {
            paths.push(g);
        }
    }
    let mut rng = ChaCha8Rng::seed_from_u64(o.seed);
    let mut solved = 0;
    let mut budget = (o.rounding_paths.max(1), o.rounding_trials);
    let mut walks = 0u32;
    for round in 0..=escalate.len() {
        let want = budget.0 as usize;
        rounding::sample(fg, &mut rng, seen, &mut paths, want, &mut walks, budget.1);
        rounding::solve_batch(p, net, fg, s, &paths[solved..], best, st);
        solved = paths.len();
        if let Some(b) = best.as_mut() {
            st.repair_solves += repair(p, net, fg, s, s.repair_budget, lower_bound, b, seen, st);
        }
        st.budget = budget;
        st.round_costs
            .push(best.as_ref().map_or(f64::INFINITY, |b| b.cost));
        // No path earns every round; a wide gap the first round, and each
        // further one while the last round found a cheaper path: where
        // more paths found nothing, the gap is the relaxation's.
        let n = st.round_costs.len();
        let helped = round == 0
            || (s.escalate_while_it_pays && st.round_costs[n - 1] < st.round_costs[n - 2]);
        let good = (best.as_ref())
            .is_some_and(|b| !helped || !wide_gap(b.cost, lower_bound, s.escalation_gap));
        if good || round == escalate.len() {
            break;
        }
        budget = escalate[round];
    }
    st.paths = paths.len();
}

/// The lower bound rounding and repair compare a candidate path with
/// before solving it (set indices, source to target; see
/// `rounding::path_bound`): at most its restriction's cost. Inside a solve
/// it takes microseconds; this entry point also prunes the graph first,
/// once per call. None if the path cannot be flown in time (or is not a
/// path of the pruned graph): its restriction is then infeasible.
pub fn path_lower_bound(p: &GcsProblem, path: &[usize]) -> Option<f64> {
    p.validate().ok()?;
    let net = relaxation_net(p)?;
    let local: Vec<usize> = (path.iter())
        .map(|g| net.ids.binary_search(g).ok())
        .collect::<Option<_>>()?;
    if !net.sources.contains(local.first()?) {
        return None;
    }
    let fg = flow_graph(p, &net, None);
    path_bound(&fg, &local, &p.weights, true)
}

/// Size of the relaxation SOCP after pruning (None: no source→target walk
/// or invalid problem).
pub fn relaxation_size(p: &GcsProblem) -> Option<ModelSize> {
    p.validate().ok()?;
    let net = relaxation_net(p)?;
    Some(
        relaxation(p, &net, Formulation::default(), false)
            .model
            .size(),
    )
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}
