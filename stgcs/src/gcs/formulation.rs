//! The vertex-centred GCS program, relaxed (flows in [0, 1]) or restricted
//! to one path (every flow fixed to 1).
//!
//! Variables: a flow φ_e and a perspective junction point w_e ∈ R⁴ per edge
//! (φ_e·(X_u ∩ X_v), the point where the curve leaves u and enters v), and
//! per vertex only the interior control points y_{v,1..d−1} ∈ φ_v X_v. The
//! end points are substituted: y_{v,0} = Σ_in w_e, y_{v,d} = Σ_out w_e (on
//! source edges w_e = φ_e·source); they lie in φ_v X_v because each w_e
//! does and the perspective cone is convex. Every cost term and the speed
//! cone are positively homogeneous, so their perspectives are themselves;
//! only A y ≤ φ b and Δτ ≥ φ·min_dt carry the flow. Time cost telescopes
//! along edges. With flows fixed to 1 on a path this is exactly that path's
//! convex restriction; with flows free it is a relaxation (every path is a
//! feasible point), so its optimum is a lower bound. It is weaker than the
//! per-edge formulation of Marcucci et al. (one curve copy per vertex, not
//! per edge) but several times smaller.

use super::poly::{dot, Poly};
use super::socp::{Expr, Model};

#[derive(Debug, Clone, Copy)]
pub(crate) struct Params {
    pub order: usize,
    pub max_speed: f64,
    pub min_dt: f64,
    pub w_time: f64,
    pub w_dist: f64,
    pub w_smooth: f64,
}

#[derive(Debug, Clone)]
pub(crate) struct NetEdge {
    pub u: usize,
    pub v: usize,
    pub junction: Poly,
}

/// A graph ready to formulate (local vertex indices).
#[derive(Debug, Clone)]
pub(crate) struct Net {
    pub sets: Vec<Poly>,
    /// Global set index of each local vertex.
    pub ids: Vec<usize>,
    pub edges: Vec<NetEdge>,
    /// Local vertices the source enters.
    pub sources: Vec<usize>,
    /// Local vertices the target is reached from, with X_v ∩ target.
    pub targets: Vec<(usize, Poly)>,
    pub source_point: [f64; 4],
}

pub(crate) struct Built {
    pub model: Model,
    pub flow_edge: Vec<Expr>,
    pub flow_source: Vec<Expr>,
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

pub(crate) fn build(net: &Net, p: &Params, relaxed: bool) -> Built {
    let mut m = Model::default();
    let nv = net.sets.len();
    let d = p.order;
    let flow = |m: &mut Model| {
        if relaxed {
            Expr::var(m.new_var())
        } else {
            Expr::constant(1.0)
        }
    };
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
        for j in 0..4 {
            first[v][j].add(f, net.source_point[j]);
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
    for (k, (v, poly)) in net.targets.iter().enumerate() {
        let f = &flow_target[k];
        let w = new_point(&mut m);
        member(&mut m, poly, &w, f);
        phi_out[*v].add(f, 1.0);
        for j in 0..4 {
            last[*v][j].add(&w[j], 1.0);
        }
    }

    if relaxed {
        let mut total = Expr::constant(-1.0);
        for f in &flow_source {
            total.add(f, 1.0);
        }
        m.eq0(total);
        for f in flow_edge.iter().chain(&flow_source).chain(&flow_target) {
            m.nonneg(f.clone());
        }
        for v in 0..nv {
            // Name the sums (φ_v, y_{v,0}, y_{v,d}) once: substituted into
            // every row of the vertex they would join all its edges into
            // one dense block of the KKT factor.
            let phi = Expr::var(m.new_var());
            m.eq0(phi.plus(&phi_in[v], -1.0));
            m.eq0(phi.plus(&phi_out[v], -1.0));
            m.nonneg(Expr::constant(1.0).plus(&phi, -1.0));
            phi_in[v] = phi;
            for pt in [&mut first[v], &mut last[v]] {
                if pt[0].terms.len() > 1 {
                    let y = new_point(&mut m);
                    for j in 0..4 {
                        m.eq0(y[j].plus(&pt[j], -1.0));
                    }
                    *pt = y;
                }
            }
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
        for i in 0..d {
            let diff: Vec<Expr> = (0..4)
                .map(|j| pts[i + 1][j].plus(&pts[i][j], -1.0))
                .collect();
            let dt = &diff[3];
            m.nonneg(dt.plus(phi, -p.min_dt));
            if p.w_dist > 0.0 {
                // ‖Δs‖ ≤ r ≤ v_max Δτ: the same set as the speed cone, and
                // r is the distance epigraph.
                let r = Expr::var(m.new_var());
                m.add_cost(&r, p.w_dist);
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
        if p.w_smooth > 0.0 {
            for i in 0..d.saturating_sub(1) {
                let q = Expr::var(m.new_var());
                m.add_cost(&q, p.w_smooth);
                let mut cone = vec![q];
                for j in 0..3 {
                    let mut e = pts[i + 2][j].clone();
                    e.add(&pts[i + 1][j], -2.0);
                    e.add(&pts[i][j], 1.0);
                    cone.push(e);
                }
                m.soc(cone);
            }
        }
        m.add_cost(&pts[d][3], p.w_time);
        m.add_cost(&pts[0][3], -p.w_time);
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
    p.w_time * (c[n - 1][3] - c[0][3]) + p.w_dist * dist + p.w_smooth * smooth
}
