//! Step (1) of a solve: the graph the programs are written over. Sets not
//! on any source→target walk are pruned, and edges whose junction
//! X_u ∩ X_v is empty are dropped; every set, junction and the target are
//! kept as reduced H-rows (a shared face becomes one equality), which keeps
//! the programs small. A path's restriction gets its own small net.

use std::collections::{BTreeMap, BTreeSet};

use super::poly::{reduce, Poly};
use super::problem::{GcsProblem, GcsSet, GcsTarget};

/// An edge of a [`Net`] (local indices) with its junction X_u ∩ X_v.
#[derive(Debug, Clone)]
pub(crate) struct NetEdge {
    /// Tail.
    pub u: usize,
    /// Head.
    pub v: usize,
    /// Where the curves in `u` and `v` meet.
    pub junction: Poly,
}

/// A graph ready to formulate (local vertex indices).
#[derive(Debug, Clone)]
pub(crate) struct Net {
    /// Each local vertex's set, reduced.
    pub sets: Vec<Poly>,
    /// Global set index of each local vertex.
    pub ids: Vec<usize>,
    /// Edges with non-empty junctions.
    pub edges: Vec<NetEdge>,
    /// Local vertices the source enters.
    pub sources: Vec<usize>,
    /// Local vertices the target is reached from, with X_v ∩ target.
    pub targets: Vec<(usize, Poly)>,
    /// The departure (x, y, z, t).
    pub source_point: [f64; 4],
}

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
pub(crate) fn relaxation_net(p: &GcsProblem) -> Option<Net> {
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
pub(crate) fn path_net(p: &GcsProblem, path: &[usize], cache: Option<&Net>) -> Option<Net> {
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
