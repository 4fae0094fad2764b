//! Shortest paths in a graph of convex sets (GCS) over (x, y, z, t).
//!
//! **Problem** (`stgcs-problem/1`, see the spec): sets X_i = {x : A_i x ≤ b_i}
//! ⊂ R⁴, directed edges, a source point, a target polytope (with
//! equalities, e.g. s = p + v τ). A trajectory is a path of sets with one
//! Bezier curve of degree d per set, control points inside the set,
//! consecutive curves sharing their junction, the first point at the
//! source, the last in the target; per curve ‖s_{i+1} − s_i‖ ≤ v_max Δτ_i,
//! Δτ_i ≥ min_dt; cost Σ w_t Δτ + w_d Σ‖Δs‖ + w_s Σ‖Δ²s‖.
//!
//! **Solve.** (1) Prune sets not on any source→target walk and edges whose
//! junction X_u ∩ X_v is empty (reduced H-rows: a shared face becomes one
//! equality). (2) One Clarabel SOCP, the convex relaxation of the
//! shortest-path program in perspective form (Marcucci et al. 2023): flows
//! φ_e ∈ [0, 1] with conservation, in-flow ≤ 1 and 2-cycle cuts; per edge a
//! perspective copy of the head set's curve (membership A y ≤ φ b, speed
//! cones, Δτ ≥ φ min_dt, cost epigraphs), copies meeting at the sets'
//! junctions (see `formulation`); the smoothness term is omitted there (it
//! is non-negative). Its optimum is `lower_bound`. By default both
//! programs are written over junction points with one segment per set
//! ([`Formulation`]: the degree-d programs equal them), and curves are
//! elevated back to degree d.
//! (3) Rounding: the greedy max-flow path and then seeded random
//! flow-weighted depth-first walks (ChaCha8 from `options.seed`), up to
//! `rounding_paths` distinct paths in at most `rounding_trials` walks; each
//! path's convex restriction (flows fixed to 1) is solved and the cheapest
//! kept; `cost` is recomputed from its control points by the spec's
//! definition. A leg left more than the escalation gap above its bound gets
//! a second opinion from a differently written relaxation
//! ([`solve_formulated`]).
//!
//! **Statuses.** Clarabel `Solved` is accepted. `AlmostSolved` for the
//! relaxation: its flows still guide rounding (every candidate is re-solved
//! exactly), but no bound is certified, so `lower_bound` is −inf (`null` in JSON). `AlmostSolved` for a restriction, and `NumericalError`,
//! `InsufficientProgress`, `MaxIterations`, `MaxTime`: no solution.
//! `PrimalInfeasible` (or no source→target walk at all) → `Infeasible`;
//! a relaxation that fails numerically, or rounding that finds no feasible
//! path, → `NumericalTrouble`. Single-threaded and seeded: same inputs,
//! same bits.

mod formulation;
mod json;
mod poly;
mod rounding;
mod socp;
#[cfg(test)]
mod tests;

use std::collections::{BTreeMap, BTreeSet};
use std::time::Instant;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::PlanStatus;
use formulation::{build_edge_relaxation, build_restriction, curve_cost, Net, NetEdge, Params};
use poly::{reduce, Poly};
use socp::{Outcome, Tolerances};

pub use json::{export_json, import_json, import_result, FORMAT};
pub use socp::ModelSize;

/// {x ∈ R⁴ : A x ≤ b}, bounded.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GcsSet {
    #[serde(rename = "A")]
    pub a: Vec<[f64; 4]>,
    pub b: Vec<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GcsSource {
    pub point: [f64; 4],
    /// Sets the first curve may lie in.
    pub sets: Vec<usize>,
}

/// Final point: A x ≤ b, A_eq x = b_eq.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GcsTarget {
    #[serde(rename = "A")]
    pub a: Vec<[f64; 4]>,
    pub b: Vec<f64>,
    #[serde(rename = "A_eq")]
    pub a_eq: Vec<[f64; 4]>,
    pub b_eq: Vec<f64>,
    /// Sets the last curve may lie in.
    pub sets: Vec<usize>,
}

/// Rounding controls. Defaults: 10 paths, 100 walks, seed 0.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GcsOptions {
    pub rounding_paths: u32,
    pub rounding_trials: u32,
    pub seed: u64,
}

impl Default for GcsOptions {
    fn default() -> Self {
        GcsOptions {
            rounding_paths: 10,
            rounding_trials: 100,
            seed: 0,
        }
    }
}

/// How the two convex programs are written down.
///
/// Every cost term of the spec lives inside one curve, and a straight
/// segment is a Bezier curve of any degree d (control points evenly spaced
/// on it, so every second difference is zero). For a curve in a convex set
/// with ends a, b the spec's terms are ≥ w_t Δτ + w_d ‖s_b − s_a‖, its
/// constraints imply ‖s_b − s_a‖ ≤ v_max Δτ and Δτ ≥ d·min_dt, and the
/// segment a → b meets all of them at exactly that cost. So a degree-d
/// program equals the degree-1 program over the junction points with
/// min_dt scaled by d (the argument is homogeneous, so it holds for the
/// perspective relaxation too), with a third of the variables and cones.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum Formulation {
    /// Both programs of degree 1 (default); curves are elevated back to
    /// degree d. In the relaxation every copy's exit point is also kept in
    /// its set (see `build_edge_relaxation`), which makes it at least as
    /// tight as the full-order one, with a third of the size and 2-3x
    /// faster (fewer interior-point iterations too). Its optimal flows are
    /// not the full-order ones, so rounding picks other paths: on the
    /// benchmark legs the costs are 0.05-0.09 % lower on average, a few
    /// legs dearer, more cheaper (figures in docs/planner.md). Repair gets
    /// three times the restriction solves, which still cost less in this
    /// form, and explores (swaps, one restart from a local optimum), and
    /// escalation continues while it pays.
    #[default]
    Reduced,
    /// Restrictions of degree 1, the relaxation full-order: the default
    /// before [`Formulation::Reduced`]. Same paths and costs as
    /// [`Formulation::FullOrder`] (the restrictions are equal programs),
    /// restrictions 3-5x faster.
    ReducedRestrictions,
    /// Every control point a variable in both: the planner before issue
    /// 12's speed work, kept as the baseline of benchmarks and tests.
    FullOrder,
}

impl Formulation {
    /// Solver tolerances of the relaxation.
    fn relaxation_tolerances(self) -> Tolerances {
        match self {
            Formulation::Reduced => RELAX_TOL_REDUCED,
            _ => RELAX_TOL,
        }
    }

    /// Solver tolerances of the restrictions.
    fn restriction_tolerances(self) -> Tolerances {
        match self {
            Formulation::Reduced => RESTRICT_TOL_REDUCED,
            _ => RESTRICT_TOL,
        }
    }

    /// Whether candidate paths are bounded over all pairs of their
    /// junctions (see `rounding::path_bound`; the reduced form, since 17
    /// Dec) or over consecutive ones only (the baselines, as they were).
    fn all_pair_bounds(self) -> bool {
        self == Formulation::Reduced
    }

    /// Whether rounding escalates past its first extra round while the
    /// last round found a cheaper path (see `solve_net`); the baselines
    /// go on only while no path is found, as they did.
    fn escalates_while_it_pays(self) -> bool {
        self == Formulation::Reduced
    }

    /// Restriction solves one repair may spend: degree-1 restrictions
    /// cost a third, so the reduced form affords more (on paper-exp1 North
    /// the move that reaches the baseline's path was the 30th). Three
    /// times since 18 Dec (twice before), paid for by solves without
    /// refinement: benchmark legs worse than the baseline by > 0.1 %
    /// 9 -> 7, oracle seeds 1-50 legs above the oracle 11 -> 10, total
    /// time within this machine's noise.
    fn repair_budget(self) -> usize {
        match self {
            Formulation::Reduced => 3 * REPAIR_BUDGET,
            _ => REPAIR_BUDGET,
        }
    }

    /// Whether repair also swaps one set for another between the same
    /// neighbours and, at a local optimum, restarts once from its cheapest
    /// neighbour (see [`repair`]); the baselines repair as they did.
    fn repair_explores(self) -> bool {
        self == Formulation::Reduced
    }
}

/// One leg's GCS problem, exactly the `stgcs-problem/1` fields.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GcsProblem {
    /// Bezier degree d ≥ 1.
    pub order: u32,
    pub max_speed: f64,
    pub min_dt: f64,
    pub weights: scenario::Weights,
    pub sets: Vec<GcsSet>,
    /// Directed edges (u, v), serialised as [u, v].
    pub edges: Vec<(usize, usize)>,
    pub source: GcsSource,
    pub target: GcsTarget,
    pub options: GcsOptions,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GcsResult {
    pub status: PlanStatus,
    /// Spec cost of `control_points`; +inf unless solved (null in JSON).
    #[serde(with = "json::inf_as_null_pos")]
    pub cost: f64,
    /// Relaxation optimum (valid lower bound); −inf when there is none.
    #[serde(with = "json::inf_as_null_neg")]
    pub lower_bound: f64,
    /// Visited set indices.
    pub path: Vec<usize>,
    /// order + 1 points per visited set.
    pub control_points: Vec<Vec<[f64; 4]>>,
    pub solve_ms: f64,
    pub relaxation_ms: f64,
    pub rounding_ms: f64,
    pub num_sets: usize,
    pub num_edges: usize,
}

impl GcsProblem {
    /// Checks shapes, indices and constants; the message names the field.
    pub fn validate(&self) -> Result<(), String> {
        // `what` is built only on failure: validation runs on every solve.
        fn finite(v: f64, what: impl FnOnce() -> String) -> Result<(), String> {
            if v.is_finite() {
                Ok(())
            } else {
                Err(format!("{}: not finite ({v})", what()))
            }
        }
        if self.order < 1 || self.order > 12 {
            return Err(format!("order: must be in 1..=12, got {}", self.order));
        }
        if !(self.max_speed > 0.0 && self.max_speed.is_finite()) {
            return Err(format!("max_speed: must be > 0, got {}", self.max_speed));
        }
        if !(self.min_dt >= 0.0 && self.min_dt.is_finite()) {
            return Err(format!("min_dt: must be >= 0, got {}", self.min_dt));
        }
        let w = &self.weights;
        for (name, v) in [
            ("time", w.time),
            ("distance", w.distance),
            ("smooth", w.smooth),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(format!("weights.{name}: must be >= 0, got {v}"));
            }
        }
        let n = self.sets.len();
        for (i, s) in self.sets.iter().enumerate() {
            if s.a.len() != s.b.len() {
                return Err(format!(
                    "sets[{i}]: A has {} rows but b has {}",
                    s.a.len(),
                    s.b.len()
                ));
            }
            for (r, row) in s.a.iter().enumerate() {
                for v in row {
                    finite(*v, || format!("sets[{i}].A[{r}]"))?;
                }
                finite(s.b[r], || format!("sets[{i}].b[{r}]"))?;
            }
        }
        for (k, &(u, v)) in self.edges.iter().enumerate() {
            if u >= n || v >= n {
                return Err(format!("edges[{k}]: [{u}, {v}] out of range ({n} sets)"));
            }
        }
        for v in self.source.point {
            finite(v, || "source.point".into())?;
        }
        for (name, list) in [
            ("source.sets", &self.source.sets),
            ("target.sets", &self.target.sets),
        ] {
            if let Some(&i) = list.iter().find(|&&i| i >= n) {
                return Err(format!("{name}: index {i} out of range ({n} sets)"));
            }
        }
        let t = &self.target;
        if t.a.len() != t.b.len() {
            return Err(format!(
                "target: A has {} rows but b has {}",
                t.a.len(),
                t.b.len()
            ));
        }
        if t.a_eq.len() != t.b_eq.len() {
            return Err(format!(
                "target: A_eq has {} rows but b_eq has {}",
                t.a_eq.len(),
                t.b_eq.len()
            ));
        }
        for v in
            t.a.iter()
                .chain(&t.a_eq)
                .flatten()
                .chain(&t.b)
                .chain(&t.b_eq)
        {
            finite(*v, || "target".into())?;
        }
        Ok(())
    }

    fn params(&self) -> Params {
        Params {
            order: self.order as usize,
            max_speed: self.max_speed,
            min_dt: self.min_dt,
            w_time: self.weights.time,
            w_dist: self.weights.distance,
            w_smooth: self.weights.smooth,
        }
    }

    /// The relaxation of formulation `f`; `loose`: the degree-1 form
    /// without the exit rows (the second opinion, see [`solve_formulated`]).
    fn relaxation(&self, net: &Net, f: Formulation, loose: bool) -> formulation::Built {
        match f {
            Formulation::Reduced => {
                build_edge_relaxation(net, &self.program_params(f), !loose, true)
            }
            _ => build_edge_relaxation(net, &self.params(), false, false),
        }
    }

    /// The parameters a restriction is built with (see [`Formulation`]).
    fn program_params(&self, f: Formulation) -> Params {
        let p = self.params();
        match f {
            Formulation::FullOrder => p,
            Formulation::Reduced | Formulation::ReducedRestrictions => Params {
                order: 1,
                min_dt: p.min_dt * p.order as f64,
                ..p
            },
        }
    }
}

type Curves = Vec<Vec<[f64; 4]>>;

/// Source point tolerance: a source set must contain the point to this
/// distance (m, s).
const SOURCE_TOL: f64 = 1e-6;

fn set_poly(s: &GcsSet) -> Option<Poly> {
    let rows: Vec<_> = s.a.iter().copied().zip(s.b.iter().copied()).collect();
    reduce(rows.iter(), std::iter::empty())
}

fn target_poly(t: &GcsTarget) -> Option<Poly> {
    let ineq: Vec<_> = t.a.iter().copied().zip(t.b.iter().copied()).collect();
    let eq: Vec<_> = t.a_eq.iter().copied().zip(t.b_eq.iter().copied()).collect();
    reduce(ineq.iter(), eq.iter())
}

fn intersect(x: &Poly, y: &Poly) -> Option<Poly> {
    reduce(x.ineq.iter().chain(&y.ineq), x.eq.iter().chain(&y.eq))
}

/// The pruned relaxation graph, or None when no source→target walk exists.
fn relaxation_net(p: &GcsProblem) -> Option<Net> {
    let n = p.sets.len();
    let polys: Vec<Option<Poly>> = p.sets.iter().map(set_poly).collect();
    let tpoly = target_poly(&p.target)?;
    let src: BTreeSet<usize> = p
        .source
        .sets
        .iter()
        .copied()
        .filter(|&i| {
            polys[i]
                .as_ref()
                .is_some_and(|q| q.violation(&p.source.point) <= SOURCE_TOL)
        })
        .collect();
    let tgt: BTreeMap<usize, Poly> = p
        .target
        .sets
        .iter()
        .filter_map(|&i| Some((i, intersect(polys[i].as_ref()?, &tpoly)?)))
        .collect();
    let mut edges: BTreeMap<(usize, usize), Poly> = BTreeMap::new();
    for &(u, v) in &p.edges {
        if u == v || edges.contains_key(&(u, v)) {
            continue;
        }
        if let (Some(a), Some(b)) = (&polys[u], &polys[v]) {
            if let Some(j) = intersect(a, b) {
                edges.insert((u, v), j);
            }
        }
    }
    // Forward from the source, backward from the target.
    let mut out: Vec<Vec<usize>> = vec![Vec::new(); n];
    let mut inn: Vec<Vec<usize>> = vec![Vec::new(); n];
    for &(u, v) in edges.keys() {
        out[u].push(v);
        inn[v].push(u);
    }
    let fwd = crate::graph::reachable(&out, src.iter().copied(), |_| true);
    let bwd = crate::graph::reachable(&inn, tgt.keys().copied(), |_| true);
    let keep: Vec<usize> = (0..n).filter(|&i| fwd[i] && bwd[i]).collect();
    if keep.is_empty() {
        return None;
    }
    let mut local = vec![usize::MAX; n];
    for (k, &i) in keep.iter().enumerate() {
        local[i] = k;
    }
    let sets = keep
        .iter()
        .map(|&i| polys[i].clone().unwrap_or_default())
        .collect();
    let edges = edges
        .into_iter()
        .filter(|((u, v), _)| local[*u] != usize::MAX && local[*v] != usize::MAX)
        .map(|((u, v), junction)| NetEdge {
            u: local[u],
            v: local[v],
            junction,
        })
        .collect();
    let sources = src
        .iter()
        .filter(|&&i| local[i] != usize::MAX)
        .map(|&i| local[i])
        .collect();
    let targets = tgt
        .into_iter()
        .filter(|(i, _)| local[*i] != usize::MAX)
        .map(|(i, q)| (local[i], q))
        .collect();
    Some(Net {
        sets,
        ids: keep,
        edges,
        sources,
        targets,
        source_point: p.source.point,
    })
}

/// A path's restriction net; None if some junction is certainly empty or
/// the path does not start at a source set / end at a target set.
fn path_net(p: &GcsProblem, path: &[usize], cache: Option<&Net>) -> Option<Net> {
    let n = p.sets.len();
    if path.is_empty() || path.iter().any(|&i| i >= n) {
        return None;
    }
    if !p.source.sets.contains(&path[0]) || !p.target.sets.contains(path.last()?) {
        return None;
    }
    let sets: Vec<Poly> = path
        .iter()
        .map(|&i| set_poly(&p.sets[i]))
        .collect::<Option<_>>()?;
    if sets[0].violation(&p.source.point) > SOURCE_TOL {
        return None;
    }
    let mut edges = Vec::with_capacity(path.len() - 1);
    for k in 0..path.len() - 1 {
        let cached = cache.and_then(|net| {
            let (a, b) = (
                net.ids.binary_search(&path[k]).ok()?,
                net.ids.binary_search(&path[k + 1]).ok()?,
            );
            net.edges
                .iter()
                .find(|e| e.u == a && e.v == b)
                .map(|e| e.junction.clone())
        });
        let junction = match cached {
            Some(j) => j,
            None => intersect(&sets[k], &sets[k + 1])?,
        };
        edges.push(NetEdge {
            u: k,
            v: k + 1,
            junction,
        });
    }
    let last = intersect(sets.last()?, &target_poly(&p.target)?)?;
    Some(Net {
        targets: vec![(path.len() - 1, last)],
        sets,
        ids: path.to_vec(),
        edges,
        sources: vec![0],
        source_point: p.source.point,
    })
}

/// Relative safety margin taken off the relaxation's optimum.
const BOUND_SLACK: f64 = 1e-5;

/// The reduced relaxation's accuracy: its objective is settled to 1e-5
/// in fewer iterations than 1e-8 takes (exp1 North: 43 against 55), and
/// its flows round as well (benchmark legs: geometric mean cost against
/// the baseline 0.9991-0.9995 at either accuracy). The bound's margin
/// stays ten times the gap tolerance. Feasibility to 1e-7: with one flow
/// variable per set, 1e-6 let a random leg's bound come out 1.2e-5
/// relative above its (straight-line, optimal) cost.
///
/// No iterative refinement, and feasibility to 1e-8 (18 Dec): refinement
/// was 20-25 % of the relaxation's time, at the same 23 iterations on
/// exp1 North. Without it, at 1e-7, one random leg's bound came out 1.3e-5
/// relative above its optimal cost (past the margin); at 1e-8 (one more
/// iteration on North) the oracle seeds 1-50 have fewer bounds within
/// 1e-5 of their costs than before (80 against 206), and their legs
/// round as well or better.
const RELAX_TOL_REDUCED: Tolerances = Tolerances {
    gap: 1e-6,
    feas: 1e-8,
    refine: false,
};

const RELAX_TOL: Tolerances = Tolerances {
    gap: 1e-7,
    feas: 1e-8,
    refine: true,
};
const RESTRICT_TOL: Tolerances = Tolerances {
    gap: 1e-8,
    feas: 1e-8,
    refine: true,
};
/// The reduced restrictions without refinement (18 Dec): ~10 % less
/// rounding time, the same costs on the benchmark legs and the same legs
/// on the oracle seeds 1-50. One restriction in ~400 of the random-legs
/// test then stopped short of full accuracy; such a solve is repeated
/// with refinement (see `Model::solve`).
const RESTRICT_TOL_REDUCED: Tolerances = Tolerances {
    refine: false,
    ..RESTRICT_TOL
};

/// (cost, control points) of a restriction net, or None.
fn restrict(
    p: &GcsProblem,
    net: &Net,
    f: Formulation,
    iters: &mut u32,
) -> Option<(f64, Vec<Vec<[f64; 4]>>)> {
    let params = p.params();
    let built = build_restriction(net, &p.program_params(f));
    let sol = built.model.solve(f.restriction_tolerances());
    *iters += sol.iterations;
    if sol.outcome != Outcome::Solved {
        return None;
    }
    let d = params.order;
    let curves: Vec<Vec<[f64; 4]>> = built
        .points
        .iter()
        .map(|c| {
            let pts: Vec<[f64; 4]> = c
                .iter()
                .map(|pt| std::array::from_fn(|j| pt[j].eval(&sol.x)))
                .collect();
            if pts.len() == d + 1 {
                return pts;
            }
            // A degree-1 curve elevated to degree d: evenly spaced points.
            let (a, b) = (
                nalgebra::Vector4::from(pts[0]),
                nalgebra::Vector4::from(pts[1]),
            );
            (0..=d)
                .map(|i| {
                    let x = a.lerp(&b, i as f64 / d as f64);
                    [x[0], x[1], x[2], x[3]]
                })
                .collect()
        })
        .collect();
    let cost = curves.iter().map(|c| curve_cost(&params, c)).sum();
    Some((cost, curves))
}

/// Solves one path's convex restriction: `path` are set indices, starting
/// in a source set and ending in a target set (consecutive sets need not
/// be listed as an edge; their junction is constrained to both). Returns
/// the spec cost and the control points, or None if infeasible or not
/// solved to full accuracy.
pub fn solve_restriction(p: &GcsProblem, path: &[usize]) -> Option<(f64, Vec<Vec<[f64; 4]>>)> {
    solve_restriction_formulated(p, path, Formulation::default())
}

/// [`solve_restriction`] with the program written as `f` says.
pub fn solve_restriction_formulated(
    p: &GcsProblem,
    path: &[usize],
    f: Formulation,
) -> Option<(f64, Vec<Vec<[f64; 4]>>)> {
    p.validate().ok()?;
    restrict(p, &path_net(p, path, None)?, f, &mut 0)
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
    let w = p.params();
    let fg = flow_graph(p, &net, None);
    rounding::path_bound(&fg, &local, w.w_time, w.w_dist, true)
}

/// Size of the relaxation SOCP after pruning (None: no source→target walk
/// or invalid problem).
pub fn relaxation_size(p: &GcsProblem) -> Option<ModelSize> {
    p.validate().ok()?;
    let net = relaxation_net(p)?;
    Some(
        p.relaxation(&net, Formulation::default(), false)
            .model
            .size(),
    )
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

/// Sizes and counts of one [`solve`], for reports and benchmarks.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SolveStats {
    /// Sets and edges left after pruning.
    pub sets: usize,
    pub edges: usize,
    pub relaxation: ModelSize,
    pub relaxation_iterations: u32,
    /// Milliseconds building the relaxation (inside `relaxation_ms`).
    pub build_ms: f64,
    /// Distinct candidate paths and their restriction solves' iterations.
    pub paths: usize,
    pub restriction_iterations: u32,
    /// Restriction solves spent by the local repair of the best path.
    pub repair_solves: usize,
    /// Times repair left a local optimum for its cheapest, dearer
    /// neighbour (the reduced form's iterated local search).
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
    /// Whether the second opinion ran (see [`solve_formulated`]).
    pub second_opinion: bool,
}

/// The restriction of a path given in `net`'s local indices.
fn solve_local(
    p: &GcsProblem,
    net: &Net,
    local: &[usize],
    f: Formulation,
    iters: &mut u32,
) -> Option<(f64, Curves)> {
    let global: Vec<usize> = local.iter().map(|&v| net.ids[v]).collect();
    restrict(p, &path_net(p, &global, Some(net))?, f, iters)
}

/// Restriction solves one [`repair`] may spend (full-order programs; see
/// [`Formulation::repair_budget`]).
const REPAIR_BUDGET: usize = 24;

/// Restriction solves the search may spend after its kick (see [`repair`]):
/// the hand-made ladder of the tests needs 2; on the benchmark cities 6 and
/// the whole remaining budget gave the same costs over five rounding seeds
/// but for one leg (0.1 %) and the same oracle sweeps, with 7 % fewer
/// restriction iterations on city-20x60.
const KICK_BUDGET: usize = 6;

/// No kick for a path within this (relative) of the relaxation's bound: it
/// is that close to optimal already, and on a tight leg every neighbour is
/// ruled out by its bound, so a kick would only buy solves.
const KICK_GAP: f64 = 1e-3;

/// Local repair of the best rounded path: rounding walks follow the largest
/// flows and can skip a thin set that the optimum crosses, or keep one it
/// does not need. Each neighbour path (a common successor of two
/// consecutive sets inserted between them, a set dropped where its
/// neighbours are joined directly, a shortcut, and with
/// [`Formulation::repair_explores`] a set swapped for another between the
/// same neighbours) is re-solved exactly; the best improvement is taken
/// until none is left or the budget is spent.
///
/// With `repair_explores`, a local optimum is left once (an iterated local
/// search with one kick): the search goes on from the cheapest neighbour,
/// a dearer path, for at most [`KICK_BUDGET`] more solves, and keeps the
/// best path found throughout. Where two segments must change together
/// and each change alone costs more, no improving move exists; the dearer
/// neighbour is often one of the two changes. No kick where
/// `lower_bound` (the relaxation's) shows the best path within
/// [`KICK_GAP`] of optimal.
///
/// Spends at most `budget` restriction solves and returns how many it
/// spent.
#[allow(clippy::too_many_arguments)]
fn repair(
    p: &GcsProblem,
    net: &Net,
    fg: &rounding::FlowGraph,
    f: Formulation,
    budget: usize,
    lower_bound: f64,
    best: &mut (f64, Vec<usize>, Curves),
    seen: &mut BTreeSet<Vec<usize>>,
    st: &mut SolveStats,
) -> usize {
    let w = p.params();
    let n = net.sets.len();
    let mut adj: Vec<BTreeSet<usize>> = vec![BTreeSet::new(); n];
    for e in &net.edges {
        adj[e.u].insert(e.v);
    }
    let targets: BTreeSet<usize> = net.targets.iter().map(|(v, _)| *v).collect();
    let mut spent = 0;
    let mut kicks = usize::from(f.repair_explores());
    // Solves spent when the kick was taken: the kicked search gets
    // KICK_BUDGET more.
    let mut kicked_at: Option<usize> = None;
    // Where the local search stands: the best path, or after a kick a
    // dearer neighbour of a local optimum.
    let mut cur = best.clone();
    loop {
        let path = cur.1.clone();
        let mut cands: Vec<Vec<usize>> = Vec::new();
        for k in 0..path.len() {
            // Swap path[k] for a set between the same neighbours (another
            // time slice or layer of the same street).
            if f.repair_explores() {
                let before: Vec<usize> = match k.checked_sub(1) {
                    Some(j) => adj[path[j]].iter().copied().collect(),
                    None => net.sources.clone(),
                };
                for v in before {
                    let fits = match path.get(k + 1) {
                        Some(&w) => adj[v].contains(&w),
                        None => targets.contains(&v),
                    };
                    if fits && !path.contains(&v) {
                        let mut c = path.clone();
                        c[k] = v;
                        cands.push(c);
                    }
                }
            }
            // Insert v between path[k] and path[k + 1] (or after the last set).
            for &v in &adj[path[k]] {
                if path.contains(&v) {
                    continue;
                }
                let fits = match path.get(k + 1) {
                    Some(&w) => adj[v].contains(&w),
                    None => targets.contains(&v),
                };
                if fits {
                    let mut c = path.clone();
                    c.insert(k + 1, v);
                    cands.push(c);
                }
            }
            // Drop path[k] when its neighbours are joined directly.
            let joined = match (k.checked_sub(1).map(|j| path[j]), path.get(k + 1)) {
                (Some(u), Some(&w)) => adj[u].contains(&w),
                (Some(u), None) => targets.contains(&u),
                (None, Some(&w)) => net.sources.contains(&w),
                (None, None) => false,
            };
            if joined {
                let mut c = path.clone();
                c.remove(k);
                cands.push(c);
            }
        }
        // Shortcuts: the segment between path[i] and path[j] (or from
        // path[i] to the target) replaced by the shortest detour-free
        // connection, when it visits fewer sets: rounding on a weak
        // relaxation can follow a long way round that single inserts and
        // drops cannot undo (paper-exp1 North: 15.38 against 15.22).
        for i in 0..path.len() {
            for j in i + 2..=path.len() {
                let avoid: BTreeSet<usize> = path[..i]
                    .iter()
                    .chain(path.get(j + 1..).unwrap_or(&[]))
                    .copied()
                    .collect();
                let to = path.get(j).copied();
                if let Some(mid) = rounding::shortcut(fg, path[i], to, &avoid) {
                    if mid.len() + 1 < j - i {
                        let mut c = path[..=i].to_vec();
                        c.extend(&mid);
                        c.extend(path.get(j..).unwrap_or(&[]));
                        cands.push(c);
                    }
                }
            }
        }
        // Cheapest bound first: once a bound cannot beat the best, none can.
        // A candidate is marked seen when it is solved or ruled out by its
        // bound, not when the budget runs out before it: a later round may
        // still reach it.
        let mut ranked: Vec<(f64, Vec<usize>)> = cands
            .into_iter()
            .filter(|c| !seen.contains(c))
            .map(|c| {
                let b = rounding::path_bound(fg, &c, w.w_time, w.w_dist, f.all_pair_bounds());
                (b.unwrap_or(f64::INFINITY), c)
            })
            .collect();
        ranked.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut improved = false;
        // Where a kick may go: the cheapest solved neighbour that did not
        // improve, and those whose bound ruled them out.
        let mut dearer: Option<(f64, Vec<usize>, Curves)> = None;
        let mut above: Vec<(f64, Vec<usize>)> = Vec::new();
        for (bound, c) in ranked {
            if spent >= budget || kicked_at.is_some_and(|k| spent >= k + KICK_BUDGET) {
                return spent;
            }
            if !seen.insert(c.clone()) {
                continue; // a duplicate move of this batch
            }
            if bound >= cur.0 {
                st.bound_skips += 1;
                if kicks > 0 && bound.is_finite() {
                    above.push((bound, c));
                }
                continue;
            }
            spent += 1;
            if let Some((cost, pts)) = solve_local(p, net, &c, f, &mut st.restriction_iterations) {
                if cost < cur.0 * (1.0 - 1e-9) {
                    if cost < best.0 * (1.0 - 1e-9) {
                        *best = (cost, c.clone(), pts.clone());
                    }
                    cur = (cost, c, pts);
                    improved = true;
                } else if dearer.as_ref().is_none_or(|d| cost < d.0) {
                    dearer = Some((cost, c, pts));
                }
            }
        }
        if !improved {
            let near = lower_bound.is_finite() && !wide_gap(best.0, lower_bound, KICK_GAP);
            if kicks == 0 || near {
                return spent;
            }
            kicks -= 1;
            // The cheapest neighbour: the ruled-out ones are solved, cheapest
            // bound first, while one could beat the cheapest found.
            for (bound, c) in above {
                if dearer.as_ref().is_some_and(|d| d.0 <= bound) || spent >= budget {
                    break;
                }
                spent += 1;
                if let Some((cost, pts)) =
                    solve_local(p, net, &c, f, &mut st.restriction_iterations)
                {
                    if dearer.as_ref().is_none_or(|d| cost < d.0) {
                        dearer = Some((cost, c, pts));
                    }
                }
            }
            match dearer {
                Some(d) => {
                    kicked_at = Some(spent);
                    st.repair_kicks += 1;
                    cur = d;
                }
                None => return spent,
            }
        }
    }
}

/// Relaxation, rounding, best restriction (see the module docs).
pub fn solve(p: &GcsProblem) -> GcsResult {
    solve_with_stats(p).0
}

/// [`solve`], also returning sizes and iteration counts.
pub fn solve_with_stats(p: &GcsProblem) -> (GcsResult, SolveStats) {
    solve_escalating(p, &[], f64::INFINITY)
}

/// [`solve_with_stats`] that rounds again from the same relaxation (it is
/// not solved twice) with the budgets of `escalate` in turn, as (total
/// distinct paths, total walks): while rounding has found no feasible path,
/// and while the best path is more than `escalate_gap` (relative) above
/// the relaxation bound, once, then (with [`Formulation::Reduced`]) again
/// as long as the last round found a cheaper path. `SolveStats::budget` is
/// the budget last used.
pub fn solve_escalating(
    p: &GcsProblem,
    escalate: &[(u32, u32)],
    escalate_gap: f64,
) -> (GcsResult, SolveStats) {
    solve_formulated(p, escalate, escalate_gap, Formulation::default())
}

/// [`solve_escalating`] with the programs written as `f` says.
///
/// With [`Formulation::Reduced`], a leg whose best path is still more than
/// `escalate_gap` above the bound after escalation, and whose escalation
/// found a cheaper path (so rounding, not the relaxation, is what holds it
/// back), or that found none, gets a second opinion: the degree-1
/// relaxation without the exit rows, whose optimal flows differ, solved
/// and rounded the same way; the cheaper path wins and the larger bound is
/// kept (both are bounds). On random worlds this turned a leg 2.3 % above
/// the oracle into 0.3 % below it. Run after every wide gap it improved 10
/// of 130 city legs, 9 of them among the 26 whose escalation had helped.
pub fn solve_formulated(
    p: &GcsProblem,
    escalate: &[(u32, u32)],
    escalate_gap: f64,
    f: Formulation,
) -> (GcsResult, SolveStats) {
    let t0 = Instant::now();
    let empty = GcsResult {
        status: PlanStatus::Infeasible,
        cost: f64::INFINITY,
        lower_bound: f64::NEG_INFINITY,
        path: Vec::new(),
        control_points: Vec::new(),
        solve_ms: 0.0,
        relaxation_ms: 0.0,
        rounding_ms: 0.0,
        num_sets: p.sets.len(),
        num_edges: p.edges.len(),
    };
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
    let (mut r, mut st) = solve_net(
        p,
        &net,
        escalate,
        escalate_gap,
        f,
        false,
        empty.clone(),
        &mut search,
    );
    // Only where more rounding helped: when more paths from the same flows
    // found nothing cheaper, the gap is the relaxation's, and another
    // relaxation's flows rarely do better (city legs: 1 in ~100).
    let helped = match st.round_costs.as_slice() {
        [first, .., last] => last < first,
        _ => false,
    };
    let wide = r.status == PlanStatus::NumericalTrouble
        || (r.status == PlanStatus::Solved
            && helped
            && wide_gap(r.cost, r.lower_bound, escalate_gap));
    if f == Formulation::Reduced && wide {
        // Shares what was tried (not solved twice) and the incumbent (a
        // candidate whose bound cannot beat it is skipped); its bound
        // starts at the first one.
        let floor = GcsResult {
            lower_bound: r.lower_bound,
            ..empty
        };
        let (r2, st2) = solve_net(p, &net, escalate, escalate_gap, f, true, floor, &mut search);
        st.second_opinion = true;
        st.relaxation_iterations += st2.relaxation_iterations;
        st.paths += st2.paths;
        st.restriction_iterations += st2.restriction_iterations;
        st.repair_solves += st2.repair_solves;
        st.repair_kicks += st2.repair_kicks;
        st.bound_skips += st2.bound_skips;
        st.round_costs.extend(&st2.round_costs);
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
/// rule for one more rounding round and for the second opinion.
fn wide_gap(cost: f64, bound: f64, gap: f64) -> bool {
    bound.is_finite() && cost - bound > gap * cost.abs()
}

/// What rounding has tried and the best it found (local indices), shared
/// by the second opinion.
#[derive(Default)]
struct Search {
    seen: BTreeSet<Vec<usize>>,
    best: Option<(f64, Vec<usize>, Curves)>,
}

/// `net` with its junction and target boxes, and the relaxation's flows
/// (all 0 without one).
fn flow_graph(
    p: &GcsProblem,
    net: &Net,
    flows: Option<(&formulation::Built, &[f64])>,
) -> rounding::FlowGraph {
    let nv = net.sets.len();
    let flow = |e: Option<&socp::Expr>| flows.zip(e).map_or(0.0, |((_, x), e)| e.eval(x));
    let built = flows.map(|f| f.0);
    let mut fg = rounding::FlowGraph {
        out: vec![Vec::new(); nv],
        to_target: vec![None; nv],
        source: net.source_point,
        t0: net.source_point[3],
        min_dwell: p.order as f64 * p.min_dt,
        max_speed: p.max_speed,
        sources: (net.sources.iter().enumerate())
            .map(|(k, &v)| (v, flow(built.map(|b| &b.flow_source[k]))))
            .collect(),
    };
    for (k, e) in net.edges.iter().enumerate() {
        let f = flow(built.map(|b| &b.flow_edge[k]));
        fg.out[e.u].push((e.v, f, e.junction.axis_box()));
    }
    for (k, (v, q)) in net.targets.iter().enumerate() {
        let f = flow(built.map(|b| &b.flow_target[k]));
        fg.to_target[*v] = Some((f, q.axis_box()));
    }
    fg
}

/// One relaxation of `net` (`loose`: see [`Formulation::relaxation`]),
/// rounded with escalation; `r` is the empty result to fill (its
/// `lower_bound`, a bound already known, is kept if larger).
#[allow(clippy::too_many_arguments)]
fn solve_net(
    p: &GcsProblem,
    net: &Net,
    escalate: &[(u32, u32)],
    escalate_gap: f64,
    f: Formulation,
    loose: bool,
    mut r: GcsResult,
    search: &mut Search,
) -> (GcsResult, SolveStats) {
    let floor = r.lower_bound;
    let mut st = SolveStats::default();
    let t0 = Instant::now();
    st.sets = net.sets.len();
    st.edges = net.edges.len();
    let t1 = Instant::now();
    let built = p.relaxation(net, f, loose);
    st.build_ms = ms(t1);
    st.relaxation = built.model.size();
    let sol = built.model.solve(f.relaxation_tolerances());
    st.relaxation_iterations = sol.iterations;
    r.relaxation_ms = ms(t1);
    match sol.outcome {
        // An interior-point optimum is accurate to the solver's tolerances;
        // seen up to 6e-6 relative above a feasible cost on random worlds,
        // so 1e-5 relative is taken off to keep the bound a bound.
        Outcome::Solved => {
            let v = sol.cost_primal.min(sol.cost_dual);
            r.lower_bound = v - BOUND_SLACK * (1.0 + v.abs());
        }
        Outcome::Almost => r.lower_bound = f64::NEG_INFINITY,
        Outcome::Infeasible => {
            r.solve_ms = ms(t0);
            return (r, st);
        }
        Outcome::Failed => {
            r.status = PlanStatus::NumericalTrouble;
            r.solve_ms = ms(t0);
            return (r, st);
        }
    }
    r.lower_bound = r.lower_bound.max(floor);
    let t2 = Instant::now();
    let fg = flow_graph(p, net, Some((&built, &sol.x)));
    let mut paths: Vec<Vec<usize>> = Vec::new();
    let Search { seen, best } = search;
    if let Some(g) = rounding::walk(&fg, None) {
        if seen.insert(g.clone()) {
            paths.push(g);
        }
    }
    let w = p.params();
    let mut rng = ChaCha8Rng::seed_from_u64(p.options.seed);
    let mut solved = 0;
    let mut budget = (p.options.rounding_paths.max(1), p.options.rounding_trials);
    let mut walks = 0u32;
    for round in 0..=escalate.len() {
        let want = budget.0 as usize;
        while paths.len() < want && walks < budget.1 {
            walks += 1;
            if let Some(w) = rounding::walk(&fg, Some(&mut rng)) {
                if seen.insert(w.clone()) {
                    paths.push(w);
                }
            }
        }
        // Cheapest bound first, so a good path found early rules out the rest.
        let mut batch: Vec<(f64, &Vec<usize>)> = paths[solved..]
            .iter()
            .map(|l| {
                let b = rounding::path_bound(&fg, l, w.w_time, w.w_dist, f.all_pair_bounds());
                (b.unwrap_or(f64::INFINITY), l)
            })
            .collect();
        batch.sort_by(|a, b| a.0.total_cmp(&b.0));
        for (bound, local) in batch {
            if best.as_ref().is_some_and(|b| bound >= b.0) || bound == f64::INFINITY {
                st.bound_skips += 1;
                continue;
            }
            if let Some((c, pts)) = solve_local(p, net, local, f, &mut st.restriction_iterations) {
                if best.as_ref().is_none_or(|b| c < b.0) {
                    *best = Some((c, local.clone(), pts));
                }
            }
        }
        solved = paths.len();
        if let Some(b) = best.as_mut() {
            st.repair_solves += repair(
                p,
                net,
                &fg,
                f,
                f.repair_budget(),
                r.lower_bound,
                b,
                seen,
                &mut st,
            );
        }
        st.budget = budget;
        st.round_costs
            .push(best.as_ref().map_or(f64::INFINITY, |b| b.0));
        // No path earns every round; a gap above `escalate_gap` the first
        // round, and each further one while the last round found a cheaper
        // path: where more paths found nothing, the gap is the
        // relaxation's (18 Dec: 4 of the benchmark's 297 legs took a
        // third round, all got 0.2-1.8 % cheaper, two of them from above
        // the baseline's cost to it or below).
        let n = st.round_costs.len();
        let helped = round == 0
            || (f.escalates_while_it_pays() && st.round_costs[n - 1] < st.round_costs[n - 2]);
        let good = best
            .as_ref()
            .is_some_and(|b| !helped || !wide_gap(b.0, r.lower_bound, escalate_gap));
        if good || round == escalate.len() {
            break;
        }
        budget = escalate[round];
    }
    st.paths = paths.len();
    let best = best.clone().map(|(c, local, pts)| {
        (
            c,
            local.iter().map(|&v| net.ids[v]).collect::<Vec<_>>(),
            pts,
        )
    });
    r.rounding_ms = ms(t2);
    match best {
        Some((c, path, pts)) => {
            r.status = PlanStatus::Solved;
            r.cost = c;
            r.path = path;
            r.control_points = pts;
        }
        None => r.status = PlanStatus::NumericalTrouble,
    }
    r.solve_ms = ms(t0);
    (r, st)
}
