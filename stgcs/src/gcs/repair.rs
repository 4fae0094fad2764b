//! Local repair of the best rounded path: rounding walks follow the largest
//! flows and can skip a thin set that the optimum crosses, or keep one it
//! does not need. Each neighbour path (a common successor of two
//! consecutive sets inserted between them, a set dropped where its
//! neighbours are joined directly, a shortcut, and with
//! `repair_explores` a set swapped for another between the same
//! neighbours) is re-solved exactly; the best improvement is taken until
//! none is left or the budget is spent.
//!
//! With `repair_explores`, a local optimum is left once (an iterated local
//! search with one kick): the search goes on from the cheapest neighbour,
//! a dearer path, for at most `kick_budget` more solves, and keeps the
//! best path found throughout. Where two segments must change together
//! and each change alone costs more, no improving move exists; the dearer
//! neighbour is often one of the two changes. No kick where the
//! relaxation's bound shows the best path within `kick_gap` of optimal.

use std::collections::BTreeSet;

use super::net::Net;
use super::problem::GcsProblem;
use super::restriction::{solve_local, Candidate};
use super::rounding::{path_bound, shortcut, FlowGraph};
use super::settings::GcsSettings;
use super::solve::{wide_gap, SolveStats};

/// A cost counts as an improvement when it is this much (relative) lower.
const IMPROVES: f64 = 1e-9;

/// The moves of the local search over one net.
struct Moves<'a> {
    net: &'a Net,
    fg: &'a FlowGraph,
    /// Successors of each local vertex.
    adj: Vec<BTreeSet<usize>>,
    /// Vertices the target is reached from.
    targets: BTreeSet<usize>,
    /// Whether swaps are among the moves (`repair_explores`).
    swaps: bool,
}

impl<'a> Moves<'a> {
    fn new(net: &'a Net, fg: &'a FlowGraph, swaps: bool) -> Moves<'a> {
        let mut adj: Vec<BTreeSet<usize>> = vec![BTreeSet::new(); net.sets.len()];
        for e in &net.edges {
            adj[e.u].insert(e.v);
        }
        let targets = net.targets.iter().map(|(v, _)| *v).collect();
        Moves {
            net,
            fg,
            adj,
            targets,
            swaps,
        }
    }

    /// Whether `v` may come just before `next` (None: the target).
    fn leads_to(&self, v: usize, next: Option<&usize>) -> bool {
        match next {
            Some(&w) => self.adj[v].contains(&w),
            None => self.targets.contains(&v),
        }
    }

    /// Every neighbour of `path`: per position a swap, the inserts and a
    /// drop, then the shortcuts.
    fn around(&self, path: &[usize]) -> Vec<Vec<usize>> {
        let mut cands: Vec<Vec<usize>> = Vec::new();
        for k in 0..path.len() {
            if self.swaps {
                self.swaps_at(path, k, &mut cands);
            }
            // Insert v between path[k] and path[k + 1] (or after the last set).
            for &v in &self.adj[path[k]] {
                if !path.contains(&v) && self.leads_to(v, path.get(k + 1)) {
                    let mut c = path.to_vec();
                    c.insert(k + 1, v);
                    cands.push(c);
                }
            }
            // Drop path[k] when its neighbours are joined directly.
            let joined = match (k.checked_sub(1).map(|j| path[j]), path.get(k + 1)) {
                (Some(u), next) => self.leads_to(u, next),
                (None, Some(&w)) => self.net.sources.contains(&w),
                (None, None) => false,
            };
            if joined {
                let mut c = path.to_vec();
                c.remove(k);
                cands.push(c);
            }
        }
        self.shortcuts(path, &mut cands);
        cands
    }

    /// Swap path[k] for a set between the same neighbours (another time
    /// slice or layer of the same street).
    fn swaps_at(&self, path: &[usize], k: usize, cands: &mut Vec<Vec<usize>>) {
        let before: Vec<usize> = match k.checked_sub(1) {
            Some(j) => self.adj[path[j]].iter().copied().collect(),
            None => self.net.sources.clone(),
        };
        for v in before {
            if self.leads_to(v, path.get(k + 1)) && !path.contains(&v) {
                let mut c = path.to_vec();
                c[k] = v;
                cands.push(c);
            }
        }
    }

    /// The segment between path[i] and path[j] (or from path[i] to the
    /// target) replaced by the shortest detour-free connection, when it
    /// visits fewer sets: rounding on a weak relaxation can follow a long
    /// way round that single inserts and drops cannot undo.
    fn shortcuts(&self, path: &[usize], cands: &mut Vec<Vec<usize>>) {
        for i in 0..path.len() {
            for j in i + 2..=path.len() {
                let avoid: BTreeSet<usize> = path[..i]
                    .iter()
                    .chain(path.get(j + 1..).unwrap_or(&[]))
                    .copied()
                    .collect();
                let to = path.get(j).copied();
                if let Some(mid) = shortcut(self.fg, path[i], to, &avoid) {
                    if mid.len() + 1 < j - i {
                        let mut c = path[..=i].to_vec();
                        c.extend(&mid);
                        c.extend(path.get(j..).unwrap_or(&[]));
                        cands.push(c);
                    }
                }
            }
        }
    }
}

/// The solves one repair spends.
struct Solver<'a> {
    p: &'a GcsProblem,
    net: &'a Net,
    s: &'a GcsSettings,
    st: &'a mut SolveStats,
    /// Restriction solves spent so far.
    spent: usize,
}

impl Solver<'_> {
    /// Solves `path`'s restriction, counting it.
    fn solve(&mut self, path: Vec<usize>) -> Option<Candidate> {
        self.spent += 1;
        let iters = &mut self.st.restriction_iterations;
        solve_local(self.p, self.net, path, self.s, iters)
    }

    /// Where a kick goes: the cheapest neighbour. The ruled-out ones
    /// (`above`) are solved, cheapest bound first, while one could beat the
    /// cheapest found (`dearer`) and the budget lasts.
    fn kick_target(
        &mut self,
        above: Vec<(f64, Vec<usize>)>,
        mut dearer: Option<Candidate>,
        budget: usize,
    ) -> Option<Candidate> {
        for (bound, c) in above {
            if dearer.as_ref().is_some_and(|d| d.cost <= bound) || self.spent >= budget {
                break;
            }
            if let Some(n) = self.solve(c) {
                if dearer.as_ref().is_none_or(|d| n.cost < d.cost) {
                    dearer = Some(n);
                }
            }
        }
        dearer
    }
}

/// Repairs `best` in place (see the module docs). Spends at most `budget`
/// restriction solves and returns how many it spent; `lower_bound` is the
/// relaxation's, `seen` the paths already tried.
#[allow(clippy::too_many_arguments)]
pub(crate) fn repair(
    p: &GcsProblem,
    net: &Net,
    fg: &FlowGraph,
    s: &GcsSettings,
    budget: usize,
    lower_bound: f64,
    best: &mut Candidate,
    seen: &mut BTreeSet<Vec<usize>>,
    st: &mut SolveStats,
) -> usize {
    let moves = Moves::new(net, fg, s.repair_explores);
    let mut solver = Solver {
        p,
        net,
        s,
        st,
        spent: 0,
    };
    let mut kicks = usize::from(s.repair_explores);
    // Solves spent when the kick was taken: the kicked search gets
    // `kick_budget` more.
    let mut kicked_at: Option<usize> = None;
    // Where the local search stands: the best path, or after a kick a
    // dearer neighbour of a local optimum.
    let mut cur = best.clone();
    loop {
        // Cheapest bound first: once a bound cannot beat the best, none can.
        // A candidate is marked seen when it is solved or ruled out by its
        // bound, not when the budget runs out before it: a later round may
        // still reach it.
        let mut ranked: Vec<(f64, Vec<usize>)> = (moves.around(&cur.path).into_iter())
            .filter(|c| !seen.contains(c))
            .map(|c| {
                let b = path_bound(fg, &c, &p.weights, s.all_pair_bounds);
                (b.unwrap_or(f64::INFINITY), c)
            })
            .collect();
        ranked.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut improved = false;
        // Where a kick may go: the cheapest solved neighbour that did not
        // improve, and those whose bound ruled them out.
        let mut dearer: Option<Candidate> = None;
        let mut above: Vec<(f64, Vec<usize>)> = Vec::new();
        for (bound, c) in ranked {
            let spent = solver.spent;
            if spent >= budget || kicked_at.is_some_and(|k| spent >= k + s.kick_budget) {
                return spent;
            }
            if !seen.insert(c.clone()) {
                continue; // a duplicate move of this batch
            }
            if bound >= cur.cost {
                solver.st.bound_skips += 1;
                if kicks > 0 && bound.is_finite() {
                    above.push((bound, c));
                }
                continue;
            }
            if let Some(n) = solver.solve(c) {
                if n.cost < cur.cost * (1.0 - IMPROVES) {
                    if n.cost < best.cost * (1.0 - IMPROVES) {
                        *best = n.clone();
                    }
                    cur = n;
                    improved = true;
                } else if dearer.as_ref().is_none_or(|d| n.cost < d.cost) {
                    dearer = Some(n);
                }
            }
        }
        if improved {
            continue;
        }
        let near = lower_bound.is_finite() && !wide_gap(best.cost, lower_bound, s.kick_gap);
        if kicks == 0 || near {
            return solver.spent;
        }
        kicks -= 1;
        match solver.kick_target(above, dearer, budget) {
            Some(d) => {
                kicked_at = Some(solver.spent);
                solver.st.repair_kicks += 1;
                cur = d;
            }
            None => return solver.spent,
        }
    }
}
