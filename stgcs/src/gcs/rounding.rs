//! Path sampling from relaxed flows: depth-first from the source, each step
//! taking an out-edge to an unvisited vertex with probability proportional
//! to its flow (or the largest flow, for the greedy path), backtracking from
//! dead ends. A vertex stays visited after backtracking, so one walk costs
//! O(V + E) and always finds a simple path when one exists.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Adjacency of the relaxed graph: per local vertex the out-edges
/// (head, flow); `to_target[v]` is the flow into the target from v (None if
/// v is not a target set); `sources` are (vertex, flow).
pub(crate) struct FlowGraph {
    pub out: Vec<Vec<(usize, f64)>>,
    pub to_target: Vec<Option<f64>>,
    pub sources: Vec<(usize, f64)>,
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

/// A vertex on the walk (None: the source) and its untried candidates.
type Frame = (Option<usize>, Vec<(Step, f64)>);

/// One walk; `rng = None` gives the greedy (max-flow) path.
pub(crate) fn walk(g: &FlowGraph, mut rng: Option<&mut ChaCha8Rng>) -> Option<Vec<usize>> {
    let mut visited = vec![false; g.out.len()];
    let roots: Vec<(Step, f64)> = g
        .sources
        .iter()
        .map(|&(v, f)| (Step::Vertex(v), f.max(0.0)))
        .collect();
    // Stack of (vertex, its untried candidates); the root is the source.
    let mut stack: Vec<Frame> = vec![(None, roots)];
    while let Some((_, cand)) = stack.last_mut() {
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
                visited[v] = true;
                let mut next: Vec<(Step, f64)> = Vec::new();
                if let Some(f) = g.to_target[v] {
                    next.push((Step::Target, f.max(0.0)));
                }
                next.extend(g.out[v].iter().map(|&(u, f)| (Step::Vertex(u), f.max(0.0))));
                stack.push((Some(v), next));
            }
        }
    }
    None
}
