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
//!
//!    The default rule ([`FacetOrder::Fewest`], issue 26) is *windowed*:
//!    a set is split only if the obstacle's box really meets the set's
//!    bounding box at some time (`presence_window`, no LP otherwise);
//!    the split takes first the axis-aligned planes of the obstacle's 4D
//!    bounding box (its sweep over its own lifetime: the pieces outside
//!    it are boxes kept whole, the largest share of the set first), then
//!    its slanted facets. An obstacle that only passes through a set (in
//!    its box for under half the set's time span) is split off by its
//!    slanted facets before the spatial planes, so "ahead" and "behind"
//!    also hold the times before and after it instead of cutting the set
//!    along the obstacle's lane for the whole horizon. Last, pieces of
//!    one static box whose union is convex are merged (`merged`: an exact
//!    LP test), until none is left.
//! 4. Two sets are in contact when they share a facet hyperplane
//!    (rows n·x ≤ c and −n·x ≤ −c) on which their intersection has a
//!    positive 3D Chebyshev radius.

use crate::poly::{dot, facet_contact_radius, normalised, same_row, Poly4, ROW_TOL};
use crate::world::{InflatedWorld, MovingBox};

/// Pieces and contacts thinner than this (m, Chebyshev radius in 4D/3D) are dropped.
pub(crate) const THIN: f64 = 1e-4;

/// Which facet of a moving obstacle splits a set first (step 3).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum FacetOrder {
    /// Windowed splitting (issue 26; the module docs, step 3): an obstacle
    /// splits a set only where and when it really is, pieces that no
    /// obstacle separates are merged again; built with and without
    /// vertical facets first, and the one with fewer sets kept (ties:
    /// without), as the static cover keeps the best of its six axis
    /// orders. The default.
    #[default]
    Fewest,
    /// Time facets, then the largest piece (by Chebyshev radius): a piece
    /// beside an obstacle's sweep keeps its full height, so later obstacles
    /// split fewer sets. Whole-presence splitting, no merging (with the
    /// next one, the default before issue 26).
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

/// A sweep-box plane across which an obstacle moves cuts a set only if
/// it cuts off at least this share of the set's extent on its axis.
const SWEEP_SHARE: f64 = 0.2;

/// An obstacle present in a set's box for less than this share of the
/// box's time span only passes through it ([`split_moving`]).
const PASSING: f64 = 0.5;

/// How step 3 splits (internal; [`FacetOrder`] picks it).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Rule {
    /// Per set, the obstacle's time facets are moved to when its box
    /// really meets the set's bounding box, and axis-aligned facets go
    /// before slanted ones (see [`subtract`]). Off: the rules before
    /// issue 26, whole-presence time facets first.
    windowed: bool,
    /// Vertical (z) facets before the others.
    altitude: bool,
}

/// The axis of a row that is ±e_k (normalised), if any.
fn axis_of(a: &[f64; 4]) -> Option<usize> {
    let mut axis = None;
    for (k, &x) in a.iter().enumerate() {
        if x != 0.0 {
            if axis.is_some() {
                return None;
            }
            axis = Some(k);
        }
    }
    axis
}

/// `lb` tightened by `p`'s axis-aligned rows: a box holding `p`, no LP.
fn axis_box(p: &Poly4, lb: &([f64; 4], [f64; 4])) -> ([f64; 4], [f64; 4]) {
    let (mut lo, mut hi) = *lb;
    for (a, &b) in p.a.iter().zip(&p.b) {
        if let Some(k) = axis_of(a) {
            if a[k] > 0.0 {
                hi[k] = hi[k].min(b / a[k]);
            } else {
                lo[k] = lo[k].max(b / a[k]);
            }
        }
    }
    (lo, hi)
}

/// The times (ta, tb) during which `o`'s box overlaps the box `bb` with
/// positive measure (within `bb`'s own time range); `None` if never.
/// Outside them O ∩ C is empty for every C ⊆ bb, so O may be cut to
/// ta ≤ τ ≤ tb there without changing C \ O.
fn presence_window(o: &MovingBox, bb: &([f64; 4], [f64; 4])) -> Option<(f64, f64)> {
    let (mut ta, mut tb) = (o.start.max(bb.0[3]), o.end.min(bb.1[3]));
    for k in 0..3 {
        // lo_k + v_k τ < hi'_k and hi_k + v_k τ > lo'_k
        let (p, q) = (bb.1[k] - o.lo[k], bb.0[k] - o.hi[k]);
        let v = o.v[k];
        if v == 0.0 {
            if !(p > 0.0 && q < 0.0) {
                return None;
            }
        } else if v > 0.0 {
            tb = tb.min(p / v);
            ta = ta.max(q / v);
        } else {
            ta = ta.max(p / v);
            tb = tb.min(q / v);
        }
    }
    (tb - ta > 1e-9).then_some((ta, tb))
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
    rule: Rule,
    min_span: f64,
    lb: &([f64; 4], [f64; 4]),
    passing: bool,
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
        let sliver = |k: usize| -> bool {
            // The obstacle's start or end cuts acc at τ = c into the
            // piece beyond it and the rest, which the spatial facets
            // then split: both must last.
            let (a, b) = rows[k];
            let c = b / a[3];
            (c - t_lo).min(t_hi - c) < min_span
        };
        let rank = |k: usize| -> u8 {
            let a = rows[k].0;
            if is_time(k) {
                if sliver(k) {
                    3
                } else {
                    0
                }
            } else if a[2] != 0.0 && rule.altitude {
                1
            } else {
                2
            }
        };
        // Windowed rule: axis-aligned facets (time, and the spatial ones
        // the obstacle does not move across) before slanted ones, the one
        // cutting off the largest share of acc's extent first. Such a
        // piece is a box beside the obstacle's footprint that later
        // obstacles leave whole or split cleanly; slanted pieces only
        // fill the slab where the obstacle really is.
        let abox = axis_box(&acc, lb);
        let windowed_key = |k: usize, radius: f64| -> (u8, f64) {
            let (a, b) = rows[k];
            match axis_of(&a) {
                Some(ax) => {
                    if is_time(k) && sliver(k) {
                        return (3, -radius);
                    }
                    let (lo, hi) = (abox.0[ax], abox.1[ax]);
                    let share = if hi > lo {
                        let cut = if a[ax] > 0.0 { hi - b } else { -b - lo };
                        (cut / (hi - lo)).clamp(0.0, 1.0)
                    } else {
                        0.0
                    };
                    if is_time(k) {
                        return (0, -share);
                    }
                    let first = rule.altitude && ax == 2;
                    match (first, passing) {
                        (true, _) => (0, -share),
                        (false, false) => (1, -share),
                        (false, true) => (2, -share),
                    }
                }
                None => (if passing { 1 } else { 2 }, -radius),
            }
        };
        for (slot, &k) in remaining.iter().enumerate() {
            let (a, b) = rows[k];
            let mut piece = acc.clone();
            piece.push([-a[0], -a[1], -a[2], -a[3]], -b);
            match piece.chebyshev_radius() {
                Some(r) if r >= THIN => {
                    let key = if rule.windowed {
                        windowed_key(k, r)
                    } else {
                        (rank(k), -r)
                    };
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
    rule: Rule,
    min_span: f64,
) -> (Vec<Poly4>, Vec<([f64; 4], [f64; 4])>) {
    let mut sets: Vec<Poly4> = Vec::new();
    let mut loose: Vec<([f64; 4], [f64; 4])> = Vec::new();
    // Each set's static box (pieces merge only within one).
    let mut parent: Vec<usize> = (0..static_boxes.len()).collect();
    for (a, b) in static_boxes {
        let lo = [a[0], a[1], a[2], 0.0];
        let hi = [b[0], b[1], b[2], w.horizon];
        sets.push(Poly4::from_box(lo, hi));
        loose.push((lo, hi));
    }
    for o in &w.moving {
        let rows = obstacle_rows(o);
        let ob = obstacle_bbox(o);
        // Windowed rule: first the planes of the obstacle's 4D bounding
        // box (its sweep over its lifetime; O lies inside it, so cutting
        // C there first is exact), then its slanted facets. The pieces
        // outside that box stay whole, and where the obstacle only
        // crosses C (it enters and leaves through C's sides) its slanted
        // facets split C into "ahead" and "behind" pieces that hold the
        // before and after times too, instead of four.
        let mut clipped = Vec::with_capacity(8 + rows.len());
        for k in 0..4 {
            let mut e = [0.0; 4];
            e[k] = -1.0;
            clipped.extend(normalised(e, -ob.0[k]));
            e[k] = 1.0;
            clipped.extend(normalised(e, ob.1[k]));
        }
        clipped.extend(rows.iter().filter(|(a, _)| axis_of(a).is_none()));
        let mut next = Vec::with_capacity(sets.len());
        let mut next_loose = Vec::with_capacity(sets.len());
        let mut next_parent = Vec::with_capacity(sets.len());
        for ((c, lb), par) in sets.into_iter().zip(loose).zip(parent) {
            if !boxes_overlap(&lb, &ob, 0.0) {
                next.push(c);
                next_loose.push(lb);
                next_parent.push(par);
                continue;
            }
            let pieces = if rule.windowed {
                // Never meets this set's box: no LP.
                presence_window(o, &lb).and_then(|(ta, tb)| {
                    // An obstacle that only passes through the set (in it
                    // for under half its time span) is split off by its
                    // slanted facets first: "ahead" and "behind" then hold
                    // the times before and after, like time slabs, and the
                    // set is not cut along the obstacle's lane for the
                    // whole horizon.
                    let passing = tb - ta < PASSING * (lb.1[3] - lb.0[3]);
                    // A sweep plane across which the obstacle moves is
                    // optional (its slanted facets bound O there too):
                    // kept only where it cuts off a real share of the
                    // set, not a sliver along the sweep's end.
                    let rows: Vec<([f64; 4], f64)> = clipped
                        .iter()
                        .enumerate()
                        .filter(|&(i, (a, b))| {
                            let k = i / 2;
                            if i >= 8 || k == 3 || o.v[k] == 0.0 {
                                return true;
                            }
                            let (lo, hi) = (lb.0[k], lb.1[k]);
                            let cut = if a[k] > 0.0 { hi - b } else { -b - lo };
                            hi > lo && cut / (hi - lo) >= SWEEP_SHARE
                        })
                        .map(|(_, r)| *r)
                        .collect();
                    subtract(&c, &rows, rule, min_span, &lb, passing)
                })
            } else {
                subtract(&c, &rows, rule, min_span, &lb, false)
            };
            match pieces {
                None => {
                    next.push(c);
                    next_loose.push(lb);
                    next_parent.push(par);
                }
                Some(pieces) => {
                    for p in pieces {
                        // A tighter prefilter box (axis rows only, no LP).
                        let b = if rule.windowed { axis_box(&p, &lb) } else { lb };
                        next.push(p);
                        next_loose.push(b);
                        next_parent.push(par);
                    }
                }
            }
        }
        sets = next;
        loose = next_loose;
        parent = next_parent;
    }
    if rule.windowed {
        merge_pieces(&mut sets, &mut loose, &parent);
    }
    (sets, loose)
}

/// P ∪ Q when it is convex and P, Q lie on either side of one of P's
/// rows (n·x ≤ c, Q having −n·x ≤ −c): with M the rows of both but that
/// pair, every row of Q holds on P and every row of P on Q, so
/// P = M ∩ {n·x ≤ c}, Q = M ∩ {n·x ≥ c} and P ∪ Q = M. `None` otherwise.
fn merged(p: &Poly4, q: &Poly4) -> Option<Poly4> {
    let (i, j) = p.a.iter().zip(&p.b).enumerate().find_map(|(i, (a, &b))| {
        let j = q.a.iter().zip(&q.b).position(|(c, &d)| {
            (0..4).all(|k| (a[k] + c[k]).abs() <= ROW_TOL)
                && (b + d).abs() <= ROW_TOL * (1.0 + b.abs())
        })?;
        Some((i, j))
    })?;
    // Each row of one that the other lacks must hold on the other.
    let holds = |x: &Poly4, y: &Poly4, skip: usize| {
        y.a.iter().zip(&y.b).enumerate().all(|(k, (a, &b))| {
            k == skip
                || x.a.iter().zip(&x.b).any(|(c, &d)| same_row(a, b, c, d))
                || matches!(x.support(a), Some(v) if v <= b + 1e-9)
        })
    };
    if !holds(p, q, j) || !holds(q, p, i) {
        return None;
    }
    let mut m = Poly4 {
        a: Vec::new(),
        b: Vec::new(),
    };
    for (k, (a, &b)) in p.a.iter().zip(&p.b).enumerate() {
        if k != i {
            m.push(*a, b);
        }
    }
    for (k, (a, &b)) in q.a.iter().zip(&q.b).enumerate() {
        if k != j {
            m.push(*a, b);
        }
    }
    m.remove_redundant();
    Some(m)
}

/// Merges pieces of one static box whose union is convex (time slabs that
/// no obstacle separates, the two halves of a cut a later obstacle made
/// moot), until none is left: fewer sets and contacts, the same cover.
fn merge_pieces(sets: &mut Vec<Poly4>, loose: &mut Vec<([f64; 4], [f64; 4])>, parent: &[usize]) {
    let n_parents = parent.iter().max().map_or(0, |m| m + 1);
    let mut groups: Vec<Vec<(Poly4, Box4)>> = vec![Vec::new(); n_parents];
    for ((s, l), &p) in sets.drain(..).zip(loose.drain(..)).zip(parent) {
        groups[p].push((s, l));
    }
    for g in &mut groups {
        let mut changed = true;
        while changed {
            changed = false;
            let mut u = 0;
            while u < g.len() {
                let mut v = u + 1;
                while v < g.len() {
                    if boxes_overlap(&g[u].1, &g[v].1, 1e-7) {
                        if let Some(m) = merged(&g[u].0, &g[v].0) {
                            let lb = union_box(&g[u].1, &g[v].1);
                            g.swap_remove(v);
                            g[u] = (m, lb);
                            changed = true;
                            // The merged set may now merge with earlier ones.
                            v = u + 1;
                            continue;
                        }
                    }
                    v += 1;
                }
                u += 1;
            }
        }
        for (s, l) in g.drain(..) {
            sets.push(s);
            loose.push(l);
        }
    }
}

/// An axis-aligned 4D box (lo, hi).
type Box4 = ([f64; 4], [f64; 4]);

fn union_box(a: &([f64; 4], [f64; 4]), b: &([f64; 4], [f64; 4])) -> ([f64; 4], [f64; 4]) {
    (
        std::array::from_fn(|k| a.0[k].min(b.0[k])),
        std::array::from_fn(|k| a.1[k].max(b.1[k])),
    )
}

/// `min_span`: the least duration of a curve (see [`subtract`]).
pub(crate) fn decompose(w: &InflatedWorld, order: FacetOrder, min_span: f64) -> Decomposition {
    let static_boxes = static_cover(w);
    let rule = |windowed, altitude| Rule { windowed, altitude };
    let (mut sets, loose) = match order {
        FacetOrder::Fewest => {
            let a = split_moving(w, &static_boxes, rule(true, false), min_span);
            let b = split_moving(w, &static_boxes, rule(true, true), min_span);
            if b.0.len() < a.0.len() {
                b
            } else {
                a
            }
        }
        FacetOrder::TimeThenLargest => split_moving(w, &static_boxes, rule(false, false), min_span),
        FacetOrder::TimeAltitudeLargest => {
            split_moving(w, &static_boxes, rule(false, true), min_span)
        }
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
