//! The two programs over a pruned graph: the edge-copy relaxation (flows in
//! [0, 1]) and a path's restriction (every flow fixed to 1).
//!
//! Both are homogeneous: every cost term and the speed cone are positively
//! homogeneous, so a perspective copy (y = φ·x) keeps them as they are; only
//! set membership (A y ≤ φ b) and Δτ ≥ φ·min_dt carry the flow.
//!
//! **Restriction** (path i₁..i_K): per edge a junction point w_e ∈ X_u ∩ X_v
//! (shared by both curves, so continuity is by construction), the first
//! point fixed to the source, per set only the interior control points as
//! variables; the junction's rows are the reduced rows of X_u ∩ X_v (a
//! shared face is one equality).
//!
//! **Relaxation** ([`build_edge_relaxation`]): see there.

use scenario::Weights;

use super::net::Net;
use super::poly::{dot, Poly};
use super::problem::GcsProblem;
use super::settings::Formulation;
use super::socp::{Expr, Model};

/// The constants a program is written with: the problem's, or the
/// degree-1 form's (see [`program_params`]).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Params {
    /// Bezier degree of each curve.
    pub order: usize,
    /// Speed bound (m/s).
    pub max_speed: f64,
    /// Least time between consecutive control points (s).
    pub min_dt: f64,
    /// Cost weights, as in the problem.
    pub weights: Weights,
}

/// The relaxation of formulation `f`; `loose`: the degree-1 form without
/// the exit rows (the second opinion, see `solve::solve`).
pub(crate) fn relaxation(p: &GcsProblem, net: &Net, f: Formulation, loose: bool) -> Built {
    match f {
        Formulation::Reduced => build_edge_relaxation(net, &program_params(p, f), !loose, true),
        _ => build_edge_relaxation(net, &p.params(), false, false),
    }
}

/// The parameters a restriction is built with (see [`Formulation`]).
pub(crate) fn program_params(p: &GcsProblem, f: Formulation) -> Params {
    let p = p.params();
    match f {
        Formulation::FullOrder => p,
        Formulation::Reduced | Formulation::ReducedRestrictions => Params {
            order: 1,
            min_dt: p.min_dt * p.order as f64,
            ..p
        },
    }
}

/// A written program and where its flows are (rounding reads them).
pub(crate) struct Built {
    /// The SOCP.
    pub model: Model,
    /// φ_e of each net edge (the constant 1 in a restriction).
    pub flow_edge: Vec<Expr>,
    /// Flow out of the source into each source vertex.
    pub flow_source: Vec<Expr>,
    /// Flow into the target from each target vertex.
    pub flow_target: Vec<Expr>,
    /// Control-point expressions per local vertex (perspective in the
    /// relaxation, actual points in a restriction).
    pub points: Vec<Vec<[Expr; 4]>>,
}

type P4 = [Expr; 4];

fn lin(a: &[f64; 4], y: &P4) -> Expr {
    let mut e = Expr::default();
    for j in 0..4 {
        e.add(&y[j], a[j]);
    }
    e
}

fn new_point(m: &mut Model) -> P4 {
    std::array::from_fn(|_| Expr::var(m.new_var()))
}

/// `y ∈ φ·P` for a polytope P (perspective membership).
fn member(m: &mut Model, poly: &Poly, y: &P4, phi: &Expr) {
    for (a, b) in &poly.ineq {
        m.nonneg(phi.scaled(*b).plus(&lin(a, y), -1.0));
    }
    for (a, b) in &poly.eq {
        m.eq0(lin(a, y).plus(phi, -*b));
    }
}

/// The final point of each target edge, in φ·(X_v ∩ target), its flow
/// counted out of v; in `net.targets` order.
fn target_points(m: &mut Model, net: &Net, flow_target: &[Expr], phi_out: &mut [Expr]) -> Vec<P4> {
    let mut points = Vec::with_capacity(net.targets.len());
    for ((v, poly), f) in net.targets.iter().zip(flow_target) {
        let w = new_point(m);
        member(m, poly, &w, f);
        phi_out[*v].add(f, 1.0);
        points.push(w);
    }
    points
}

pub(crate) fn build_restriction(net: &Net, p: &Params) -> Built {
    let mut m = Model::default();
    let nv = net.sets.len();
    let d = p.order;
    let flow = |_: &mut Model| Expr::constant(1.0);
    let flow_edge: Vec<Expr> = net.edges.iter().map(|_| flow(&mut m)).collect();
    let flow_source: Vec<Expr> = net.sources.iter().map(|_| flow(&mut m)).collect();
    let flow_target: Vec<Expr> = net.targets.iter().map(|_| flow(&mut m)).collect();

    let mut phi_in = vec![Expr::default(); nv];
    let mut phi_out = vec![Expr::default(); nv];
    let zero4 = || -> P4 { std::array::from_fn(|_| Expr::default()) };
    let mut first: Vec<P4> = (0..nv).map(|_| zero4()).collect();
    let mut last: Vec<P4> = (0..nv).map(|_| zero4()).collect();

    for (k, &v) in net.sources.iter().enumerate() {
        let f = &flow_source[k];
        phi_in[v].add(f, 1.0);
        for (c, x) in first[v].iter_mut().zip(net.source_point) {
            c.add(f, x);
        }
    }
    for (k, e) in net.edges.iter().enumerate() {
        let f = &flow_edge[k];
        let w = new_point(&mut m);
        member(&mut m, &e.junction, &w, f);
        phi_out[e.u].add(f, 1.0);
        phi_in[e.v].add(f, 1.0);
        for j in 0..4 {
            last[e.u][j].add(&w[j], 1.0);
            first[e.v][j].add(&w[j], 1.0);
        }
    }
    for ((v, _), w) in
        net.targets
            .iter()
            .zip(target_points(&mut m, net, &flow_target, &mut phi_out))
    {
        for j in 0..4 {
            last[*v][j].add(&w[j], 1.0);
        }
    }

    let mut points = Vec::with_capacity(nv);
    for v in 0..nv {
        let phi = &phi_in[v];
        let mut pts: Vec<P4> = Vec::with_capacity(d + 1);
        pts.push(first[v].clone());
        for _ in 1..d {
            let y = new_point(&mut m);
            member(&mut m, &net.sets[v], &y, phi);
            pts.push(y);
        }
        pts.push(last[v].clone());
        curve_rows(&mut m, p, &pts, phi);
        points.push(pts);
    }
    Built {
        model: m,
        flow_edge,
        flow_source,
        flow_target,
        points,
    }
}

/// Spec cost of one curve.
pub(crate) fn curve_cost(p: &Params, c: &[[f64; 4]]) -> f64 {
    let n = c.len();
    if n == 0 {
        return 0.0;
    }
    let sp = |a: &[f64; 4]| [a[0], a[1], a[2], 0.0];
    let mut dist = 0.0;
    for i in 0..n.saturating_sub(1) {
        let dlt: [f64; 4] = std::array::from_fn(|j| sp(&c[i + 1])[j] - sp(&c[i])[j]);
        dist += dot(&dlt, &dlt).sqrt();
    }
    let mut smooth = 0.0;
    for i in 0..n.saturating_sub(2) {
        let s: [f64; 4] =
            std::array::from_fn(|j| sp(&c[i + 2])[j] - 2.0 * sp(&c[i + 1])[j] + sp(&c[i])[j]);
        smooth += dot(&s, &s).sqrt();
    }
    let w = &p.weights;
    w.time * (c[n - 1][3] - c[0][3]) + w.distance * dist + w.smooth * smooth
}

/// The edge-copy relaxation: one perspective copy of the head's curve per
/// edge (and per source edge), entered through that edge, instead of one
/// aggregated curve per set. Each copy is a curve in its own right (speed,
/// min_dt, monotone time, membership scaled by its own flow), so flow can
/// no longer circulate by averaging early and late passes through a set;
/// copies meet only at the junctions, Σ_in z_e[d] = Σ_out z_e'[0] per set.
/// Still a relaxation (a path is the point with its edges' flows 1 and the
/// path's curves as copies), still homogeneous costs; larger but much
/// tighter than one aggregated (vertex) curve per set, whose rounding gaps
/// were far wider (docs/planner.md).
///
/// With `exits`, each copy's exit point is kept in φ·X_v as well (used by
/// the degree-1 form): the elevated curve's control points are then convex
/// combinations of two points of φ·X_v, so this relaxation is at least as
/// tight as the full-order one.
/// `vertex_flows`: each set's flow φ_v = Σ φ_in is one variable, used by
/// the 2-cycle cuts and φ_v ≤ 1, instead of the sum repeated in each of
/// those rows. The same program; but every cut row then held all of the
/// set's in-flows, and the factorisation filled in around them (more
/// iterations, each slower).
pub(crate) fn build_edge_relaxation(
    net: &Net,
    p: &Params,
    exits: bool,
    vertex_flows: bool,
) -> Built {
    // The smoothness term is left out of the relaxation: it is
    // non-negative, so the optimum stays a lower bound, and it is small
    // while its cones are a large part of the solve. Restrictions keep it.
    let lean = Params {
        weights: Weights {
            smooth: 0.0,
            ..p.weights
        },
        ..*p
    };
    let mut m = Model::default();
    let nv = net.sets.len();
    let d = p.order;
    let flow_edge: Vec<Expr> = net.edges.iter().map(|_| Expr::var(m.new_var())).collect();
    let flow_source: Vec<Expr> = net.sources.iter().map(|_| Expr::var(m.new_var())).collect();
    let flow_target: Vec<Expr> = net.targets.iter().map(|_| Expr::var(m.new_var())).collect();

    let mut phi_in = vec![Expr::default(); nv];
    let mut phi_out = vec![Expr::default(); nv];
    // Junction balance per set: Σ exits of copies in v − Σ entries of copies leaving v.
    let mut balance: Vec<P4> = (0..nv)
        .map(|_| std::array::from_fn(|_| Expr::default()))
        .collect();

    let mut total = Expr::constant(-1.0);
    for f in &flow_source {
        total.add(f, 1.0);
    }
    m.eq0(total);
    for f in flow_edge.iter().chain(&flow_source).chain(&flow_target) {
        m.nonneg(f.clone());
    }

    // (head, flow, entry point) of every copy.
    let mut copies: Vec<(usize, Expr, P4)> = Vec::new();
    for (k, &v) in net.sources.iter().enumerate() {
        let f = flow_source[k].clone();
        let start: P4 = std::array::from_fn(|j| f.scaled(net.source_point[j]));
        phi_in[v].add(&f, 1.0);
        copies.push((v, f, start));
    }
    for (k, e) in net.edges.iter().enumerate() {
        let f = flow_edge[k].clone();
        let w = new_point(&mut m);
        member(&mut m, &e.junction, &w, &f);
        phi_in[e.v].add(&f, 1.0);
        phi_out[e.u].add(&f, 1.0);
        for j in 0..4 {
            balance[e.u][j].add(&w[j], -1.0);
        }
        copies.push((e.v, f, w));
    }
    for ((v, _), w) in
        net.targets
            .iter()
            .zip(target_points(&mut m, net, &flow_target, &mut phi_out))
    {
        for j in 0..4 {
            balance[*v][j].add(&w[j], -1.0);
        }
    }
    for v in 0..nv {
        m.eq0(phi_in[v].plus(&phi_out[v], -1.0));
        if vertex_flows {
            let phi = Expr::var(m.new_var());
            m.eq0(phi.plus(&phi_in[v], -1.0));
            phi_in[v] = phi;
        }
        m.nonneg(Expr::constant(1.0).plus(&phi_in[v], -1.0));
    }
    two_cycle_cuts(&mut m, net, &flow_edge, &phi_in);

    for (v, phi, start) in copies {
        let mut pts: Vec<P4> = Vec::with_capacity(d + 1);
        pts.push(start);
        for i in 1..=d {
            let y = new_point(&mut m);
            // The exit point is in φ_v X_v in aggregate already (it sums
            // to the next junctions, each in its own φ_e X_v); per copy only
            // with `exits`: the degree-1 form without these rows let copies
            // leave their set, and its flows rounded dearer.
            if i < d || exits {
                member(&mut m, &net.sets[v], &y, &phi);
            }
            pts.push(y);
        }
        for j in 0..4 {
            balance[v][j].add(&pts[d][j], 1.0);
        }
        curve_rows(&mut m, &lean, &pts, &phi);
    }
    for b in balance {
        for e in b {
            m.eq0(e);
        }
    }
    Built {
        model: m,
        flow_edge,
        flow_source,
        flow_target,
        points: Vec::new(),
    }
}

/// 2-cycle cuts: a simple path uses at most one of u→v and v→u, and only
/// if it visits both: φ_uv + φ_vu ≤ φ_u, φ_v.
fn two_cycle_cuts(m: &mut Model, net: &Net, flow_edge: &[Expr], phi_in: &[Expr]) {
    let idx: std::collections::BTreeMap<(usize, usize), usize> = net
        .edges
        .iter()
        .enumerate()
        .map(|(k, e)| ((e.u, e.v), k))
        .collect();
    for (&(u, v), &k) in &idx {
        if u < v {
            if let Some(&k2) = idx.get(&(v, u)) {
                let both = flow_edge[k].plus(&flow_edge[k2], 1.0);
                m.nonneg(phi_in[u].plus(&both, -1.0));
                m.nonneg(phi_in[v].plus(&both, -1.0));
            }
        }
    }
}

/// Speed, min_dt, distance, smoothness and time-cost rows of one
/// (perspective) curve.
fn curve_rows(m: &mut Model, p: &Params, pts: &[P4], phi: &Expr) {
    let d = pts.len() - 1;
    for i in 0..d {
        let diff: Vec<Expr> = (0..4)
            .map(|j| pts[i + 1][j].plus(&pts[i][j], -1.0))
            .collect();
        let dt = &diff[3];
        m.nonneg(dt.plus(phi, -p.min_dt));
        if p.weights.distance > 0.0 {
            let r = Expr::var(m.new_var());
            m.add_cost(&r, p.weights.distance);
            m.nonneg(dt.scaled(p.max_speed).plus(&r, -1.0));
            m.soc(vec![r, diff[0].clone(), diff[1].clone(), diff[2].clone()]);
        } else {
            m.soc(vec![
                dt.scaled(p.max_speed),
                diff[0].clone(),
                diff[1].clone(),
                diff[2].clone(),
            ]);
        }
    }
    if p.weights.smooth > 0.0 {
        for i in 0..d.saturating_sub(1) {
            let q = Expr::var(m.new_var());
            m.add_cost(&q, p.weights.smooth);
            let mut cone = vec![q];
            for (j, a) in pts[i + 2].iter().take(3).enumerate() {
                let mut e = a.clone();
                e.add(&pts[i + 1][j], -2.0);
                e.add(&pts[i][j], 1.0);
                cone.push(e);
            }
            m.soc(cone);
        }
    }
    m.add_cost(&pts[d][3], p.weights.time);
    m.add_cost(&pts[0][3], -p.weights.time);
}
