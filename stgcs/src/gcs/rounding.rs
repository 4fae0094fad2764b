//! Path sampling from relaxed flows: depth-first from the source, each step
//! taking an out-edge to an unvisited vertex with probability proportional
//! to its flow (or the largest flow, for the greedy path), backtracking from
//! dead ends. A vertex stays visited after backtracking, so one walk costs
//! O(V + E).
//!
//! Walks respect time: a walk carries the earliest time it can be at its
//! current vertex; a curve lasts at least `min_dwell`, so an edge whose
//! junction ends before that time, or a target that closes before it,
//! cannot be next. Without this, walks on spread-out flows wandered back
//! and forth between time slices and every sampled path was infeasible.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Adjacency of the relaxed graph: per local vertex the out-edges
/// (head, flow); `to_target[v]` is the flow into the target from v (None if
/// v is not a target set); `sources` are (vertex, flow).
/// An out-edge: (head, flow, time range of the junction).
pub(crate) type FlowEdge = (usize, f64, (f64, f64));

pub(crate) struct FlowGraph {
    pub out: Vec<Vec<FlowEdge>>,
    /// (flow, time range of the target inside the set).
    pub to_target: Vec<Option<(f64, (f64, f64))>>,
    pub sources: Vec<(usize, f64)>,
    /// Time of the source point.
    pub t0: f64,
    /// Shortest possible curve: order × min_dt.
    pub min_dwell: f64,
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

/// A vertex on the walk (None: the source), the earliest time at it, and
/// its untried candidates.
type Frame = (Option<usize>, f64, Vec<(Step, f64)>);

/// One walk; `rng = None` gives the greedy (max-flow) path.
pub(crate) fn walk(g: &FlowGraph, mut rng: Option<&mut ChaCha8Rng>) -> Option<Vec<usize>> {
    let mut visited = vec![false; g.out.len()];
    let roots: Vec<(Step, f64)> = g
        .sources
        .iter()
        .map(|&(v, f)| (Step::Vertex(v), f.max(0.0)))
        .collect();
    // Stack of (vertex, earliest time there, its untried candidates).
    let mut stack: Vec<Frame> = vec![(None, g.t0, roots)];
    const TOL: f64 = 1e-7;
    while let Some((here, t, cand)) = stack.last_mut() {
        let (here, t) = (*here, *t);
        // Leaving `here` takes at least one curve (none from the source).
        let leave = if here.is_some() { t + g.min_dwell } else { t };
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
                let enter = match here {
                    None => t,
                    Some(u) => match g.out[u].iter().find(|e| e.0 == v) {
                        Some(&(_, _, (lo, hi))) if leave <= hi + TOL => leave.max(lo),
                        _ => continue,
                    },
                };
                visited[v] = true;
                let out_by = enter + g.min_dwell;
                let mut next: Vec<(Step, f64)> = Vec::new();
                if let Some((f, (_, hi))) = g.to_target[v] {
                    if out_by <= hi + TOL {
                        next.push((Step::Target, f.max(0.0)));
                    }
                }
                next.extend(
                    g.out[v]
                        .iter()
                        .filter(|e| out_by <= e.2 .1 + TOL)
                        .map(|&(u, f, _)| (Step::Vertex(u), f.max(0.0))),
                );
                stack.push((Some(v), enter, next));
            }
        }
    }
    None
}
