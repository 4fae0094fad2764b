//! Path sampling from relaxed flows: depth-first from the source, each step
//! taking an out-edge to an unvisited vertex with probability proportional
//! to its flow (or the largest flow, for the greedy path), backtracking from
//! dead ends. A vertex stays visited after backtracking, so one walk costs
//! O(V + E).
//!
//! Walks respect time and speed: a walk carries the earliest time it can
//! be at its current vertex and a box around where it entered; a curve
//! lasts at least `min_dwell` and crossing to the next junction takes at
//! least the boxes' distance over v_max, so an edge whose junction ends
//! before then, or a target that closes before then, cannot be next.
//! Without this, walks on spread-out flows wandered back and forth between
//! time slices and every sampled path was infeasible.

use std::collections::BTreeSet;

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use scenario::Weights;

use super::formulation::Built;
use super::net::Net;
use super::problem::GcsProblem;
use super::restriction::{solve_local, Candidate};
use super::settings::GcsSettings;
use super::socp::Expr;
use super::solve::SolveStats;

/// A 4D axis box (lo, hi) containing a junction or target region.
pub(crate) type Region = ([f64; 4], [f64; 4]);

/// An out-edge: (head, flow, box of the junction).
pub(crate) type FlowEdge = (usize, f64, Region);

/// The relaxed graph rounding walks: per local vertex its out-edges, the
/// flow into the target (None if v is not a target set), and the sources
/// as (vertex, flow).
pub(crate) struct FlowGraph {
    /// Out-edges of each local vertex.
    pub out: Vec<Vec<FlowEdge>>,
    /// (flow, box of the target inside the set).
    pub to_target: Vec<Option<(f64, Region)>>,
    /// Source vertices and their flows.
    pub sources: Vec<(usize, f64)>,
    /// The source point.
    pub source: [f64; 4],
    /// Its time.
    pub t0: f64,
    /// Shortest possible curve: order × min_dt.
    pub min_dwell: f64,
    /// Speed bound (m/s).
    pub max_speed: f64,
}

/// `net` with its junction and target boxes, and the relaxation's flows
/// (all 0 without one).
pub(crate) fn flow_graph(p: &GcsProblem, net: &Net, flows: Option<(&Built, &[f64])>) -> FlowGraph {
    let nv = net.sets.len();
    let flow = |e: Option<&Expr>| flows.zip(e).map_or(0.0, |((_, x), e)| e.eval(x));
    let built = flows.map(|f| f.0);
    let mut fg = FlowGraph {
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

/// Draws random walks until `paths` holds `want` distinct paths not in
/// `seen` or `walks` reaches `max_walks`; each new path is marked seen.
pub(crate) fn sample(
    fg: &FlowGraph,
    rng: &mut ChaCha8Rng,
    seen: &mut BTreeSet<Vec<usize>>,
    paths: &mut Vec<Vec<usize>>,
    want: usize,
    walks: &mut u32,
    max_walks: u32,
) {
    while paths.len() < want && *walks < max_walks {
        *walks += 1;
        if let Some(w) = walk(fg, Some(&mut *rng)) {
            if seen.insert(w.clone()) {
                paths.push(w);
            }
        }
    }
}

/// Solves the restrictions of `batch`, cheapest path bound first, so a good
/// path found early rules out the rest; `best` keeps the cheapest.
pub(crate) fn solve_batch(
    p: &GcsProblem,
    net: &Net,
    fg: &FlowGraph,
    s: &GcsSettings,
    batch: &[Vec<usize>],
    best: &mut Option<Candidate>,
    st: &mut SolveStats,
) {
    let mut ranked: Vec<(f64, &Vec<usize>)> = batch
        .iter()
        .map(|l| {
            let b = path_bound(fg, l, &p.weights, s.all_pair_bounds);
            (b.unwrap_or(f64::INFINITY), l)
        })
        .collect();
    ranked.sort_by(|a, b| a.0.total_cmp(&b.0));
    for (bound, local) in ranked {
        if best.as_ref().is_some_and(|b| bound >= b.cost) || bound == f64::INFINITY {
            st.bound_skips += 1;
            continue;
        }
        if let Some(c) = solve_local(p, net, local.clone(), s, &mut st.restriction_iterations) {
            if best.as_ref().is_none_or(|b| c.cost < b.cost) {
                *best = Some(c);
            }
        }
    }
}

/// Spatial distance between two boxes (0 if they meet).
fn gap(a: &Region, b: &Region) -> f64 {
    (0..3)
        .map(|k| (a.0[k] - b.1[k]).max(b.0[k] - a.1[k]).max(0.0))
        .map(|d| d * d)
        .sum::<f64>()
        .sqrt()
}

/// Where a walk can go next.
#[derive(Clone, Copy)]
enum Step {
    Vertex(usize),
    Target,
}

fn pick(c: &[(Step, f64)], rng: Option<&mut ChaCha8Rng>) -> usize {
    match rng {
        None => {
            // Largest flow, first on ties: deterministic.
            let mut best = 0;
            for (i, x) in c.iter().enumerate() {
                if x.1 > c[best].1 {
                    best = i;
                }
            }
            best
        }
        Some(rng) => {
            let total: f64 = c.iter().map(|x| x.1).sum();
            if total <= 0.0 {
                return rng.gen_range(0..c.len());
            }
            let mut u = rng.gen::<f64>() * total;
            for (i, x) in c.iter().enumerate() {
                u -= x.1;
                if u < 0.0 {
                    return i;
                }
            }
            c.len() - 1
        }
    }
}

/// A vertex on the walk (None: the source), the earliest time at it, the
/// box it was entered in, and its untried candidates.
type Frame = (Option<usize>, f64, Region, Vec<(Step, f64)>);

/// One walk; `rng = None` gives the greedy (max-flow) path.
pub(crate) fn walk(g: &FlowGraph, mut rng: Option<&mut ChaCha8Rng>) -> Option<Vec<usize>> {
    let mut visited = vec![false; g.out.len()];
    let roots: Vec<(Step, f64)> = g
        .sources
        .iter()
        .map(|&(v, f)| (Step::Vertex(v), f.max(0.0)))
        .collect();
    // Stack of (vertex, earliest time there, entry box, untried candidates).
    let start = (g.source, g.source);
    let mut stack: Vec<Frame> = vec![(None, g.t0, start, roots)];
    const TOL: f64 = 1e-7;
    // Earliest time to leave a vertex entered at `t` in `from` through `to`.
    let leave =
        |t: f64, from: &Region, to: &Region| t + g.min_dwell.max(gap(from, to) / g.max_speed);
    while let Some((here, t, entry, cand)) = stack.last_mut() {
        let (here, t, entry) = (*here, *t, *entry);
        cand.retain(|c| match c.0 {
            Step::Vertex(v) => !visited[v],
            Step::Target => true,
        });
        if cand.is_empty() {
            stack.pop(); // dead end: back up
            continue;
        }
        let i = pick(cand, rng.as_deref_mut());
        match cand.remove(i).0 {
            Step::Target => return Some(stack.iter().filter_map(|s| s.0).collect()),
            Step::Vertex(v) => {
                let (enter, bx) = match here {
                    None => (t, entry),
                    Some(u) => match g.out[u].iter().find(|e| e.0 == v) {
                        Some(&(_, _, j)) => (leave(t, &entry, &j).max(j.0[3]), j),
                        None => continue,
                    },
                };
                visited[v] = true;
                let mut next: Vec<(Step, f64)> = Vec::new();
                if let Some((f, tb)) = g.to_target[v] {
                    if leave(enter, &bx, &tb) <= tb.1[3] + TOL {
                        next.push((Step::Target, f.max(0.0)));
                    }
                }
                next.extend(
                    g.out[v]
                        .iter()
                        .filter(|e| leave(enter, &bx, &e.2) <= e.2 .1[3] + TOL)
                        .map(|&(u, f, _)| (Step::Vertex(u), f.max(0.0))),
                );
                stack.push((Some(v), enter, bx, next));
            }
        }
    }
    None
}

/// A lower bound on the restriction cost of `path` (local vertices, source
/// to target), or None if the path cannot be flown in time. The trajectory
/// passes the source, the junctions and the target in order; between any
/// two of them, i before j, it covers at least their boxes' distance, at
/// most at `max_speed`, in j − i curves of at least `min_dwell` each, and
/// it reaches each one before its box closes. So the earliest arrival and
/// the length to each are bounded by a longest-path recursion over all
/// earlier ones, not only the previous one (consecutive junction boxes
/// often touch: a time-split set's junction is the whole box), and cost ≥
/// w_t T + w_d L (smoothness ≥ 0). Microseconds against a millisecond for
/// a restriction solve: rounding and repair skip a candidate whose bound
/// cannot beat the best cost found.
///
/// `all_pairs = false` recurses over the previous one only (the chained
/// bound of the planner before, kept for the benchmark's baselines).
pub(crate) fn path_bound(
    g: &FlowGraph,
    path: &[usize],
    w: &Weights,
    all_pairs: bool,
) -> Option<f64> {
    const TOL: f64 = 1e-7;
    let last = *path.last()?;
    let mut boxes: Vec<Region> = Vec::with_capacity(path.len() + 1);
    boxes.push((g.source, g.source));
    for w in path.windows(2) {
        boxes.push(g.out[w[0]].iter().find(|e| e.0 == w[1])?.2);
    }
    boxes.push(g.to_target.get(last)?.as_ref()?.1);
    // (earliest time, least length) at each box.
    let mut at: Vec<(f64, f64)> = Vec::with_capacity(boxes.len());
    at.push((g.t0, 0.0));
    for (j, bj) in boxes.iter().enumerate().skip(1) {
        let (mut t, mut len) = (bj.0[3], 0.0f64);
        let from = if all_pairs { 0 } else { j - 1 };
        for (i, (bi, &(ti, li))) in boxes.iter().zip(&at).enumerate().skip(from) {
            let d = gap(bi, bj);
            let curves = (j - i) as f64;
            t = t.max(ti + (curves * g.min_dwell).max(d / g.max_speed));
            len = len.max(li + d);
        }
        if t > bj.1[3] + TOL {
            return None;
        }
        at.push((t, len));
    }
    let (t, len) = *at.last()?;
    Some(w.time * (t - g.t0) + w.distance * len)
}

/// The sets strictly between `from` and `to` (None: a target set, then
/// the target) on the shortest connection by chained junction-box
/// distance (each set a tiny extra, so fewer sets win ties), avoiding
/// `avoid`; None if there is none.
pub(crate) fn shortcut(
    g: &FlowGraph,
    from: usize,
    to: Option<usize>,
    avoid: &std::collections::BTreeSet<usize>,
) -> Option<Vec<usize>> {
    const HOP: f64 = 1e-3;
    let n = g.out.len();
    let mut dist = vec![f64::INFINITY; n];
    let mut parent: Vec<Option<usize>> = vec![None; n];
    let mut entry: Vec<Option<Region>> = vec![None; n];
    let mut done = vec![false; n];
    dist[from] = 0.0;
    // Dense Dijkstra: the pruned graphs have tens of sets.
    loop {
        let u = (0..n)
            .filter(|&v| !done[v] && dist[v].is_finite())
            .min_by(|&a, &b| dist[a].total_cmp(&dist[b]))?;
        done[u] = true;
        let reached = match to {
            Some(t) => u == t,
            None => u != from && g.to_target[u].is_some(),
        };
        if reached {
            let mut mid = Vec::new();
            let mut k = parent[u];
            while let Some(v) = k {
                if v == from {
                    break;
                }
                mid.push(v);
                k = parent[v];
            }
            mid.reverse();
            if to.is_none() {
                mid.push(u);
            }
            return Some(mid);
        }
        for &(v, _, j) in &g.out[u] {
            if done[v] || avoid.contains(&v) || (v == from) {
                continue;
            }
            let d = dist[u] + HOP + entry[u].map_or(0.0, |e| gap(&e, &j));
            if d < dist[v] {
                dist[v] = d;
                parent[v] = Some(u);
                entry[v] = Some(j);
            }
        }
    }
}
