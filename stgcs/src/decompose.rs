//! Space-time decomposition: an exact cover of the free space of one world
//! by 4D H-polytopes with disjoint interiors, and the facet contacts
//! between them.
//!
//! 1. Static free space (shrunk world box minus inflated static boxes): the
//!    grid of all face coordinates, free cells merged greedily into maximal
//!    boxes (best of the six axis orders, fewest boxes).
//! 2. Each box is lifted to box × [0, horizon].
//! 3. Each inflated moving obstacle O = {hₖ : aₖ·x ≤ bₖ} is subtracted from
//!    every set C it meets with positive measure by facet splitting:
//!    C \ O = ⋃ₖ C ∩ {h_j, j < k kept} ∩ {aₖ·x ≥ bₖ}, time facets first,
//!    then greedily the largest piece, with or without vertical facets
//!    before it ([`FacetOrder`]), a time facet that would leave a piece
//!    shorter than two curves after the spatial ones; pieces with Chebyshev radius below
//!    [`THIN`] are dropped (and their facet is then not imposed on later pieces, so the
//!    only space lost is inside those thin pieces).
//! 4. Two sets are in contact when they share a facet hyperplane
//!    (rows n·x ≤ c and −n·x ≤ −c) on which their intersection has a
//!    positive 3D Chebyshev radius.

use crate::poly::{dot, facet_contact_radius, normalised, Poly4};
use crate::world::{InflatedWorld, MovingBox};

/// Pieces and contacts thinner than this (m, Chebyshev radius in 4D/3D) are dropped.
pub(crate) const THIN: f64 = 1e-4;

/// Which facet of a moving obstacle splits a set first (step 3).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum FacetOrder {
    /// Both rules below, and the one that leaves fewer sets (ties: time
    /// then largest), as the static cover keeps the best of its six axis
    /// orders. The default.
    #[default]
    Fewest,
    /// Time facets, then the largest piece (by Chebyshev radius): a piece
    /// beside an obstacle's sweep keeps its full height, so later obstacles
    /// split fewer sets.
    TimeThenLargest,
    /// Time facets, then vertical (z) ones, then the largest: the rule
    /// before [`FacetOrder::Fewest`] (altitude bands whole, cut across every
    /// box an obstacle's sweep touches), kept for the benchmark's baseline.
    /// Street traffic under rooftops is split well by it.
    TimeAltitudeLargest,
}

/// A facet contact between sets `u` and `v`; `normal` is the unit outward
/// normal of `u` on the shared hyperplane (it points into `v`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    pub u: usize,
    pub v: usize,
    pub normal: [f64; 4],
}

impl Contact {
    /// Whether a trajectory with speed ≤ `max_speed` can pass from `u` to `v`
    /// (forward = true) or from `v` to `u`: the crossing needs
    /// n·(ṡ, 1) ≥ 0 for some |ṡ| ≤ v_max, i.e. |n_s| v_max + n_τ ≥ 0.
    pub fn passable(&self, max_speed: f64, forward: bool) -> bool {
        let n = self.normal;
        let ns = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        let nt = if forward { n[3] } else { -n[3] };
        ns * max_speed + nt >= -1e-9
    }
}

pub(crate) struct Decomposition {
    pub static_boxes: Vec<([f64; 3], [f64; 3])>,
    pub sets: Vec<Poly4>,
    pub bboxes: Vec<([f64; 4], [f64; 4])>,
    pub contacts: Vec<Contact>,
}

/// Greedy maximal-box cover of the free grid cells, axes extended in `order`.
fn cover_with_order(
    coords: &[Vec<f64>; 3],
    free: &dyn Fn(usize, usize, usize) -> bool,
    order: [usize; 3],
) -> Vec<([usize; 3], [usize; 3])> {
    let n = [
        coords[0].len() - 1,
        coords[1].len() - 1,
        coords[2].len() - 1,
    ];
    let idx = |c: [usize; 3]| (c[2] * n[1] + c[1]) * n[0] + c[0];
    let mut used = vec![false; n[0] * n[1] * n[2]];
    let ok = |c: [usize; 3], used: &Vec<bool>| free(c[0], c[1], c[2]) && !used[idx(c)];
    let [a0, a1, a2] = order;
    let mut boxes = Vec::new();
    // Scan with the first axis fastest.
    for i2 in 0..n[a2] {
        for i1 in 0..n[a1] {
            for i0 in 0..n[a0] {
                let mut c = [0; 3];
                c[a0] = i0;
                c[a1] = i1;
                c[a2] = i2;
                if !ok(c, &used) {
                    continue;
                }
                let lo = c;
                let mut hi = c; // inclusive
                                // Grow along each axis in order while the whole new slab is usable.
                for &ax in &order {
                    loop {
                        if hi[ax] + 1 >= n[ax] {
                            break;
                        }
                        let mut slab_ok = true;
                        let mut q = lo;
                        q[ax] = hi[ax] + 1;
                        let others: Vec<usize> = (0..3).filter(|&k| k != ax).collect();
                        'outer: for u in lo[others[0]]..=hi[others[0]] {
                            for v in lo[others[1]]..=hi[others[1]] {
                                q[others[0]] = u;
                                q[others[1]] = v;
                                if !ok(q, &used) {
                                    slab_ok = false;
                                    break 'outer;
                                }
                            }
                        }
                        if !slab_ok {
                            break;
                        }
                        hi[ax] += 1;
                    }
                }
                for x in lo[0]..=hi[0] {
                    for y in lo[1]..=hi[1] {
                        for z in lo[2]..=hi[2] {
                            used[idx([x, y, z])] = true;
                        }
                    }
                }
                boxes.push((lo, hi));
            }
        }
    }
    boxes
}

/// Exact cover of the static free space by disjoint axis-aligned boxes.
pub(crate) fn static_cover(w: &InflatedWorld) -> Vec<([f64; 3], [f64; 3])> {
    let mut coords: [Vec<f64>; 3] = [vec![], vec![], vec![]];
    for k in 0..3 {
        coords[k].push(w.lo[k]);
        coords[k].push(w.hi[k]);
        for (a, b) in &w.statics {
            coords[k].push(a[k]);
            coords[k].push(b[k]);
        }
        coords[k].sort_by(|x, y| x.total_cmp(y));
        coords[k].dedup_by(|x, y| (*x - *y).abs() < 1e-12);
    }
    let cells: Vec<Vec<f64>> = coords
        .iter()
        .map(|c| c.windows(2).map(|p| 0.5 * (p[0] + p[1])).collect())
        .collect();
    let free = |i: usize, j: usize, k: usize| {
        let c = [cells[0][i], cells[1][j], cells[2][k]];
        !w.statics
            .iter()
            .any(|(a, b)| (0..3).all(|d| c[d] > a[d] && c[d] < b[d]))
    };
    let orders = [
        [0, 1, 2],
        [0, 2, 1],
        [1, 0, 2],
        [1, 2, 0],
        [2, 0, 1],
        [2, 1, 0],
    ];
    let mut best: Option<Vec<([usize; 3], [usize; 3])>> = None;
    for o in orders {
        let c = cover_with_order(&coords, &free, o);
        if best.as_ref().is_none_or(|b| c.len() < b.len()) {
            best = Some(c);
        }
    }
    best.unwrap_or_default()
        .into_iter()
        .map(|(lo, hi)| {
            (
                [coords[0][lo[0]], coords[1][lo[1]], coords[2][lo[2]]],
                [
                    coords[0][hi[0] + 1],
                    coords[1][hi[1] + 1],
                    coords[2][hi[2] + 1],
                ],
            )
        })
        .collect()
}

/// The moving obstacle's half-spaces (normalised), time facets first.
fn obstacle_rows(o: &MovingBox) -> Vec<([f64; 4], f64)> {
    let mut rows = Vec::new();
    rows.extend(normalised([0.0, 0.0, 0.0, -1.0], -o.start));
    rows.extend(normalised([0.0, 0.0, 0.0, 1.0], o.end));
    for k in 0..3 {
        // s_k ≥ lo_k + v_k τ  ⇔  −s_k + v_k τ ≤ −lo_k
        let mut a = [0.0; 4];
        a[k] = -1.0;
        a[3] = o.v[k];
        rows.extend(normalised(a, -o.lo[k]));
        // s_k ≤ hi_k + v_k τ  ⇔  s_k − v_k τ ≤ hi_k
        let mut a = [0.0; 4];
        a[k] = 1.0;
        a[3] = -o.v[k];
        rows.extend(normalised(a, o.hi[k]));
    }
    rows
}

fn obstacle_bbox(o: &MovingBox) -> ([f64; 4], [f64; 4]) {
    let mut lo = [0.0; 4];
    let mut hi = [0.0; 4];
    for k in 0..3 {
        let (d0, d1) = (o.v[k] * o.start, o.v[k] * o.end);
        lo[k] = o.lo[k] + d0.min(d1);
        hi[k] = o.hi[k] + d0.max(d1);
    }
    lo[3] = o.start;
    hi[3] = o.end;
    (lo, hi)
}

fn boxes_overlap(a: &([f64; 4], [f64; 4]), b: &([f64; 4], [f64; 4]), tol: f64) -> bool {
    (0..4).all(|k| a.0[k] <= b.1[k] + tol && b.0[k] <= a.1[k] + tol)
}

/// C \ O by facet splitting (see the module docs); `None` when O does not
/// meet C with positive measure (C is kept whole).
///
/// A time facet that would leave its piece, or the rest of the set, shorter
/// than `min_span` is taken after the spatial ones: a set shorter than a
/// curve's least duration (order × min_dt) cannot hold a curve, so a whole
/// box cut into such a sliver (an obstacle appearing just after the box's
/// start, just after another one appeared or vanished) would stop every
/// trajectory crossing it in time. Taken last, the time facet cuts only
/// the column the obstacle sweeps.
fn subtract(
    c: &Poly4,
    rows: &[([f64; 4], f64)],
    order: FacetOrder,
    min_span: f64,
) -> Option<Vec<Poly4>> {
    let mut inter = c.clone();
    for (a, b) in rows {
        inter.push(*a, *b);
    }
    match inter.chebyshev_radius() {
        Some(r) if r >= THIN => {}
        _ => return None,
    }
    let mut acc = c.clone();
    let mut remaining: Vec<usize> = (0..rows.len()).collect();
    let mut pieces = Vec::new();
    while !remaining.is_empty() {
        // The biggest remaining piece first (fewer, larger sets).
        let mut best: Option<(usize, (u8, f64), Poly4)> = None;
        let mut dead = Vec::new();
        // Time facets first: whole "before/after" pieces are the largest
        // sets a box that comes and goes leaves.
        let is_time = |k: usize| rows[k].0[..3] == [0.0; 3];
        // acc's time span: two LPs, only while a time facet is left.
        let (t_lo, t_hi) = if remaining.iter().any(|&k| is_time(k)) {
            (
                -acc.support(&[0.0, 0.0, 0.0, -1.0]).unwrap_or(f64::INFINITY),
                acc.support(&[0.0, 0.0, 0.0, 1.0]).unwrap_or(f64::INFINITY),
            )
        } else {
            (f64::NEG_INFINITY, f64::INFINITY)
        };
        let rank = |k: usize| -> u8 {
            let (a, b) = rows[k];
            if is_time(k) {
                // The obstacle's start or end cuts acc at τ = c into the
                // piece beyond it and the rest, which the spatial facets
                // then split: both must last.
                let c = b / a[3];
                if (c - t_lo).min(t_hi - c) < min_span {
                    3
                } else {
                    0
                }
            } else if a[2] != 0.0 && order == FacetOrder::TimeAltitudeLargest {
                1
            } else {
                2
            }
        };
        for (slot, &k) in remaining.iter().enumerate() {
            let (a, b) = rows[k];
            let mut piece = acc.clone();
            piece.push([-a[0], -a[1], -a[2], -a[3]], -b);
            match piece.chebyshev_radius() {
                Some(r) if r >= THIN => {
                    let key = (rank(k), -r);
                    if best
                        .as_ref()
                        .is_none_or(|(_, bk, _)| key.0 < bk.0 || (key.0 == bk.0 && key.1 < bk.1))
                    {
                        best = Some((slot, key, piece));
                    }
                }
                _ => dead.push(slot),
            }
        }
        match best {
            None => break,
            Some((slot, _, mut piece)) => {
                let k = remaining[slot];
                piece.remove_redundant();
                pieces.push(piece);
                acc.push(rows[k].0, rows[k].1);
                // Facets whose piece was thin or empty are never imposed.
                let mut keep = Vec::new();
                for (s, &j) in remaining.iter().enumerate() {
                    if s != slot && !dead.contains(&s) {
                        keep.push(j);
                    }
                }
                remaining = keep;
            }
        }
    }
    Some(pieces)
}

/// Step 3: the static boxes lifted over the horizon, minus every moving
/// obstacle, with conservative bounding boxes (a piece's box ⊆ its
/// parent's) for prefiltering.
#[allow(clippy::type_complexity)]
fn split_moving(
    w: &InflatedWorld,
    static_boxes: &[([f64; 3], [f64; 3])],
    order: FacetOrder,
    min_span: f64,
) -> (Vec<Poly4>, Vec<([f64; 4], [f64; 4])>) {
    let mut sets: Vec<Poly4> = Vec::new();
    let mut loose: Vec<([f64; 4], [f64; 4])> = Vec::new();
    for (a, b) in static_boxes {
        let lo = [a[0], a[1], a[2], 0.0];
        let hi = [b[0], b[1], b[2], w.horizon];
        sets.push(Poly4::from_box(lo, hi));
        loose.push((lo, hi));
    }
    for o in &w.moving {
        let rows = obstacle_rows(o);
        let ob = obstacle_bbox(o);
        let mut next = Vec::with_capacity(sets.len());
        let mut next_loose = Vec::with_capacity(sets.len());
        for (c, lb) in sets.into_iter().zip(loose) {
            if !boxes_overlap(&lb, &ob, 0.0) {
                next.push(c);
                next_loose.push(lb);
                continue;
            }
            match subtract(&c, &rows, order, min_span) {
                None => {
                    next.push(c);
                    next_loose.push(lb);
                }
                Some(pieces) => {
                    for p in pieces {
                        next.push(p);
                        next_loose.push(lb);
                    }
                }
            }
        }
        sets = next;
        loose = next_loose;
    }
    (sets, loose)
}

/// `min_span`: the least duration of a curve (see [`subtract`]).
pub(crate) fn decompose(w: &InflatedWorld, order: FacetOrder, min_span: f64) -> Decomposition {
    let static_boxes = static_cover(w);
    let (mut sets, loose) = match order {
        FacetOrder::Fewest => {
            let a = split_moving(w, &static_boxes, FacetOrder::TimeThenLargest, min_span);
            let b = split_moving(w, &static_boxes, FacetOrder::TimeAltitudeLargest, min_span);
            if b.0.len() < a.0.len() {
                b
            } else {
                a
            }
        }
        o => split_moving(w, &static_boxes, o, min_span),
    };
    let mut bboxes = Vec::with_capacity(sets.len());
    for (s, lb) in sets.iter_mut().zip(&loose) {
        let bb = s.bounding_box().unwrap_or(*lb);
        // Every set carries its tight bounding box as axis rows: implied,
        // but they bound every coordinate explicitly (solvers reduce them
        // to variable bounds).
        for k in 0..4 {
            let mut e = [0.0; 4];
            e[k] = 1.0;
            s.push(e, bb.1[k]);
            e[k] = -1.0;
            s.push(e, -bb.0[k]);
        }
        bboxes.push(bb);
    }
    let contacts = find_contacts(&sets, &bboxes);
    Decomposition {
        static_boxes,
        sets,
        bboxes,
        contacts,
    }
}

fn find_contacts(sets: &[Poly4], bboxes: &[([f64; 4], [f64; 4])]) -> Vec<Contact> {
    let mut out = Vec::new();
    for u in 0..sets.len() {
        for v in u + 1..sets.len() {
            if !boxes_overlap(&bboxes[u], &bboxes[v], 1e-7) {
                continue;
            }
            let (p, q) = (&sets[u], &sets[v]);
            'rows: for (a, &b) in p.a.iter().zip(&p.b) {
                for (c, &d) in q.a.iter().zip(&q.b) {
                    let opposite = (0..4).all(|k| (a[k] + c[k]).abs() <= 1e-9)
                        && (b + d).abs() <= 1e-9 * (1.0 + b.abs());
                    if !opposite {
                        continue;
                    }
                    if let Some(r) = facet_contact_radius(p, q, a, b) {
                        if r >= THIN {
                            out.push(Contact { u, v, normal: *a });
                            break 'rows;
                        }
                    }
                }
            }
        }
    }
    out
}

/// Whether the point is inside set `p` (with tolerance).
pub(crate) fn inside(p: &Poly4, x: &[f64; 4], tol: f64) -> bool {
    p.a.iter().zip(&p.b).all(|(a, &b)| dot(a, x) <= b + tol)
}
