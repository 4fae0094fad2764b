//! Exact per-query pruning (see the crate docs): the sets and edges that
//! some trajectory of cost ≤ the cap could use, and the GCS problem of
//! what is left.

use super::{min_convex, Planner, EPS};
use crate::gcs::{GcsProblem, GcsSet, GcsSource, GcsTarget};
use crate::Target;

/// One leg's pruning inputs.
struct Query {
    /// Departure position.
    s0: [f64; 3],
    /// Departure time.
    t0: f64,
    /// Earliest arrival.
    w0: f64,
    /// Latest arrival under the cap.
    t_end: f64,
    /// The cost cap (+inf: none).
    cap: f64,
    /// The task line.
    to: Target,
    /// Every usable trajectory stays in this 4D box (see `clip_box`).
    clip: ([f64; 4], [f64; 4]),
}

/// The world-graph part of one cap's problem.
struct Pruned {
    /// Kept world sets in order: local set k is world set `map[k]`.
    map: Vec<usize>,
    /// Passable edges between kept sets (world indices).
    out: Vec<Vec<usize>>,
    /// Per world set: kept, and met by the target line in time.
    is_target: Vec<bool>,
}

fn dist_to_box(p: &[f64; 3], lo: &[f64; 4], hi: &[f64; 4]) -> f64 {
    let mut d2 = 0.0;
    for k in 0..3 {
        let e = (lo[k] - p[k]).max(p[k] - hi[k]).max(0.0);
        d2 += e * e;
    }
    d2.sqrt()
}

impl Planner {
    /// A 4D box containing every trajectory that could matter under the
    /// cap: τ ∈ [τ₀, t_end]; per axis, |s_k − s₀_k| + |s_k − p_k(τ_f)| ≤ L
    /// where L bounds the path length d₁ + d₂: by the speed,
    /// L = v_max (t_end − τ₀), and by the cost, since τ_f − τ₀ ≥ L / v_max,
    /// (w_d + w_t / v_max) L ≤ cap.
    pub(super) fn clip_box(
        &self,
        s0: &[f64; 3],
        t0: f64,
        w0: f64,
        t_end: f64,
        cap: f64,
        to: &Target,
    ) -> ([f64; 4], [f64; 4]) {
        let vm = self.settings.max_speed;
        let w = self.settings.weights;
        let mut l = vm * (t_end - t0);
        let rate = w.distance + w.time / vm;
        if cap.is_finite() && rate > 0.0 {
            l = l.min(cap / rate);
        }
        let l = l.max(0.0) + 1e-6;
        let (pa, pb) = (to.position_at(w0), to.position_at(t_end));
        let mut lo = [0.0; 4];
        let mut hi = [0.0; 4];
        for k in 0..3 {
            let (pmin, pmax) = (pa[k].min(pb[k]), pa[k].max(pb[k]));
            lo[k] = s0[k].min(pmin).min(0.5 * (s0[k] + pmin - l));
            hi[k] = s0[k].max(pmax).max(0.5 * (s0[k] + pmax + l));
        }
        lo[3] = t0;
        hi[3] = t_end;
        (lo, hi)
    }

    /// Whether some trajectory of cost ≤ `q.cap` could pass through set `i`
    /// (a necessary condition, so pruning on it is exact). The set is cut
    /// into time slabs; in each, its spatial extent is bounded from the
    /// rows that involve one axis and time (static faces and moving-obstacle
    /// facets), and the slab must be reachable from the departure, able to
    /// reach the target inside its window, and cheap enough:
    /// w_t (τ_f − τ₀) + w_d (d₁ + d₂) ≤ cap.
    fn may_use(&self, i: usize, q: &Query) -> bool {
        let g = &*self.graph;
        let (lo, hi) = g.set_bbox(i);
        let (a, b) = g.set(i);
        self.may_use_region(lo, hi, a.iter().zip(b), q)
    }

    /// [`Self::may_use`] for the region {x in the box lo..hi, rows hold}.
    fn may_use_region<'r>(
        &self,
        lo: [f64; 4],
        hi: [f64; 4],
        rows: impl Iterator<Item = (&'r [f64; 4], &'r f64)> + Clone,
        q: &Query,
    ) -> bool {
        let vm = self.settings.max_speed;
        let w = self.settings.weights;
        let (mut lo, mut hi) = (lo, hi);
        for k in 0..4 {
            lo[k] = lo[k].max(q.clip.0[k]);
            hi[k] = hi[k].min(q.clip.1[k]);
            if lo[k] > hi[k] + EPS {
                return false;
            }
        }
        let ta = lo[3].max(q.t0);
        let tb = hi[3].min(q.t_end);
        if tb < ta - EPS {
            return false;
        }
        const SLABS: usize = 12;
        let n = if tb - ta > 1e-6 { SLABS } else { 1 };
        for j in 0..n {
            let sa = ta + (tb - ta) * j as f64 / n as f64;
            let sb = if j + 1 == n {
                tb
            } else {
                ta + (tb - ta) * (j + 1) as f64 / n as f64
            };
            let (mut l, mut h) = (lo, hi);
            let mut empty = false;
            for (r, &bb) in rows.clone() {
                let axes: Vec<usize> = (0..3).filter(|&k| r[k] != 0.0).collect();
                if axes.len() != 1 {
                    continue;
                }
                let k = axes[0];
                let v1 = (bb - r[3] * sa) / r[k];
                let v2 = (bb - r[3] * sb) / r[k];
                if r[k] > 0.0 {
                    h[k] = h[k].min(v1.max(v2));
                } else {
                    l[k] = l[k].max(v1.min(v2));
                }
                if l[k] > h[k] + EPS {
                    empty = true;
                    break;
                }
            }
            if empty {
                continue;
            }
            let d1 = dist_to_box(&q.s0, &l, &h);
            if d1 > vm * (sb - q.t0) + EPS {
                continue;
            }
            let a0 = q.w0.max(sa);
            if a0 > q.t_end + EPS {
                continue;
            }
            let f = |tf: f64| {
                let d2 = dist_to_box(&q.to.position_at(tf), &l, &h);
                let h1 = d2 - vm * (tf - sa);
                let h2 = d1 + d2 - vm * (tf - q.t0);
                let gc = if q.cap.is_finite() {
                    w.time * (tf - q.t0) + w.distance * (d1 + d2) - q.cap
                } else {
                    f64::NEG_INFINITY
                };
                h1.max(h2).max(gc)
            };
            if min_convex(a0.min(q.t_end), q.t_end, &f).1 <= EPS {
                return true;
            }
        }
        false
    }

    /// The times τ ∈ [lo, hi] at which the target line (p + vτ, τ) is in
    /// set `i` (an interval, as the set is convex); `None` if never.
    pub(super) fn target_span(
        &self,
        i: usize,
        to: &Target,
        lo: f64,
        hi: f64,
    ) -> Option<(f64, f64)> {
        let (a, b) = self.graph.set(i);
        let (mut lo, mut hi) = (lo, hi);
        for (r, &bb) in a.iter().zip(b) {
            let coef = r[0] * to.velocity[0] + r[1] * to.velocity[1] + r[2] * to.velocity[2] + r[3];
            let rhs = bb - (r[0] * to.position[0] + r[1] * to.position[1] + r[2] * to.position[2]);
            if coef.abs() < 1e-12 {
                if rhs < -1e-9 {
                    return None;
                }
            } else if coef > 0.0 {
                hi = hi.min((rhs + 1e-9) / coef);
            } else {
                lo = lo.max((rhs + 1e-9) / coef);
            }
        }
        (lo <= hi).then_some((lo, hi))
    }

    /// The pruned GCS problem for cost cap `cap` (+inf: only the window),
    /// and the map from its set indices to world-graph indices. `None` when
    /// the pruned graph has no source-to-target path.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn build_problem(
        &self,
        x0: &[f64; 4],
        sources: &[usize],
        to: &Target,
        t0: f64,
        w0: f64,
        w1: f64,
        cap: f64,
    ) -> Option<(GcsProblem, Vec<usize>)> {
        let w = self.settings.weights;
        let n = self.graph.num_sets();
        let s0 = [x0[0], x0[1], x0[2]];
        let t_end = if cap.is_finite() && w.time > 0.0 {
            w1.min(t0 + cap / w.time)
        } else {
            w1
        };
        if t_end < w0 - EPS {
            return None;
        }
        let clip = if self.pruning {
            self.clip_box(&s0, t0, w0, t_end, cap, to)
        } else {
            ([f64::NEG_INFINITY; 4], [f64::INFINITY; 4])
        };
        let q = Query {
            s0,
            t0,
            w0,
            t_end,
            cap,
            to: *to,
            clip,
        };
        let mut keep = vec![true; n];
        if self.pruning {
            for (i, k) in keep.iter_mut().enumerate() {
                *k = self.may_use(i, &q);
            }
        }
        // Target sets: the target line (p + vτ, τ), τ ∈ [w0, t_end], meets the set.
        let is_target: Vec<bool> = (0..n)
            .map(|i| keep[i] && self.target_span(i, to, w0, t_end).is_some())
            .collect();
        let (out, inn) = self.passable_edges(&keep, &q);
        // Forward reachability from the sources, backward from the targets.
        let fwd = crate::graph::reachable(&out, sources.iter().copied(), |s| keep[s]);
        let targets = (0..n).filter(|&i| is_target[i]);
        let bwd = crate::graph::reachable(&inn, targets, |u| fwd[u]);
        let map: Vec<usize> = (0..n).filter(|&i| bwd[i]).collect();
        if map.is_empty() {
            return None;
        }
        let pruned = Pruned {
            map,
            out,
            is_target,
        };
        let p = self.problem_of(x0, sources, &q, &pruned)?;
        Some((p, pruned.map))
    }

    /// Passable edges between kept sets whose junction passes the pruning
    /// test too, as out- and in-adjacency lists (world indices).
    fn passable_edges(&self, keep: &[bool], q: &Query) -> (Vec<Vec<usize>>, Vec<Vec<usize>>) {
        let g = &*self.graph;
        let n = keep.len();
        let mut out: Vec<Vec<usize>> = vec![Vec::new(); n];
        let mut inn: Vec<Vec<usize>> = vec![Vec::new(); n];
        for u in (0..n).filter(|&u| keep[u]) {
            for &v in &self.out[u] {
                if !keep[v] {
                    continue;
                }
                if self.pruning {
                    let ((lu, hu), (lv, hv)) = (g.set_bbox(u), g.set_bbox(v));
                    let mut lo = lu;
                    let mut hi = hu;
                    for k in 0..4 {
                        lo[k] = lo[k].max(lv[k]);
                        hi[k] = hi[k].min(hv[k]);
                    }
                    let (au, bu) = g.set(u);
                    let (av, bv) = g.set(v);
                    if !self.may_use_region(lo, hi, au.iter().zip(bu).chain(av.iter().zip(bv)), q) {
                        continue;
                    }
                }
                out[u].push(v);
                inn[v].push(u);
            }
        }
        (out, inn)
    }

    /// The GCS problem over the pruned sets; None when no source or no
    /// target set is left.
    fn problem_of(
        &self,
        x0: &[f64; 4],
        sources: &[usize],
        q: &Query,
        pruned: &Pruned,
    ) -> Option<GcsProblem> {
        let st = &self.settings;
        let map = &pruned.map;
        let mut local = vec![usize::MAX; pruned.is_target.len()];
        for (k, &i) in map.iter().enumerate() {
            local[i] = k;
        }
        let sets: Vec<GcsSet> = map.iter().map(|&i| self.clipped_set(i, &q.clip)).collect();
        let mut edges = Vec::new();
        for &u in map {
            for &v in &pruned.out[u] {
                if local[v] != usize::MAX {
                    edges.push((local[u], local[v]));
                }
            }
        }
        edges.sort_unstable();
        let src: Vec<usize> = sources
            .iter()
            .filter(|&&s| local[s] != usize::MAX)
            .map(|&s| local[s])
            .collect();
        let tgt: Vec<usize> = map
            .iter()
            .enumerate()
            .filter(|(_, &i)| pruned.is_target[i])
            .map(|(k, _)| k)
            .collect();
        if src.is_empty() || tgt.is_empty() {
            return None;
        }
        Some(GcsProblem {
            order: st.order,
            max_speed: st.max_speed,
            min_dt: st.min_dt,
            weights: st.weights,
            sets,
            edges,
            source: GcsSource {
                point: *x0,
                sets: src,
            },
            target: GcsTarget::task_line(&q.to, q.w0, q.t_end, tgt),
            options: st.gcs_options(),
        })
    }

    /// World set `i` with its axis rows tightened to the clip box (exact:
    /// no usable trajectory leaves it), which also tightens the relaxation.
    fn clipped_set(&self, i: usize, clip: &([f64; 4], [f64; 4])) -> GcsSet {
        let (a, b) = self.graph.set(i);
        let b = a
            .iter()
            .zip(b)
            .map(|(r, &bb)| {
                let nz: Vec<usize> = (0..4).filter(|&k| r[k] != 0.0).collect();
                match nz.as_slice() {
                    [k] if r[*k] > 0.0 => bb.min(clip.1[*k] * r[*k]),
                    [k] => bb.min(clip.0[*k] * r[*k]),
                    _ => bb,
                }
            })
            .collect();
        GcsSet { a: a.to_vec(), b }
    }
}
