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
//! before then, or a target that closes before then, cannot be next. Without this, walks on spread-out flows wandered back
//! and forth between time slices and every sampled path was infeasible.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Adjacency of the relaxed graph: per local vertex the out-edges
/// (head, flow); `to_target[v]` is the flow into the target from v (None if
/// v is not a target set); `sources` are (vertex, flow).
/// A 4D axis box (lo, hi) containing a junction or target region.
pub(crate) type Region = ([f64; 4], [f64; 4]);

/// An out-edge: (head, flow, box of the junction).
pub(crate) type FlowEdge = (usize, f64, Region);

pub(crate) struct FlowGraph {
    pub out: Vec<Vec<FlowEdge>>,
    /// (flow, box of the target inside the set).
    pub to_target: Vec<Option<(f64, Region)>>,
    pub sources: Vec<(usize, f64)>,
    /// The source point, and its time.
    pub source: [f64; 4],
    pub t0: f64,
    /// Shortest possible curve: order × min_dt.
    pub min_dwell: f64,
    pub max_speed: f64,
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
    w_time: f64,
    w_dist: f64,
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
    Some(w_time * (t - g.t0) + w_dist * len)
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
