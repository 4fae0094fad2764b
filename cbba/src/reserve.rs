//! Other agents' committed trajectories, reserved in space-time: the exact
//! separation check of a planned leg against them, and the moving obstacles
//! that keep a re-planned leg clear of them (docs/deconfliction.md,
//! "Reservations in the planner").

use std::collections::{BTreeMap, BTreeSet};

/// Another agent's committed trajectory, reserved in space-time.
#[derive(Debug, Clone, PartialEq)]
pub struct Reservation {
    /// Whose (agent id).
    pub agent: usize,
    /// Its radius (m).
    pub radius: f64,
    /// (x, y, z, t) points with non-decreasing t, position linear in t between consecutive points;
    /// covers its whole mission: from t = 0 (waiting at its start) to the horizon (hovering after its last task).
    pub points: Vec<[f64; 4]>,
}

impl Reservation {
    /// The reservation of a committed path: waiting at `start` from t = 0,
    /// the legs' curves by their end points (the planner's curves are
    /// degree-1 segments elevated, linear in time), the hover at each task
    /// until the next leg departs, and the hover after the last until
    /// `horizon`.
    pub fn from_plans(
        agent: usize,
        radius: f64,
        start: [f64; 3],
        plans: &[std::sync::Arc<stgcs::Plan>],
        horizon: f64,
    ) -> Reservation {
        let mut points = vec![[start[0], start[1], start[2], 0.0]];
        for c in plans.iter().flat_map(|p| &p.control_points) {
            for x in [c.first(), c.last()].into_iter().flatten() {
                if points.last() != Some(x) {
                    points.push(*x);
                }
            }
        }
        if let Some(&[x, y, z, t]) = points.last() {
            if horizon > t {
                points.push([x, y, z, horizon]);
            }
        }
        Reservation {
            agent,
            radius,
            points,
        }
    }
}

/// An obstacle box's half-size beyond the distance it must keep (m): a
/// re-planned leg keeps 1 mm more than the check asks, so solver tolerances
/// cannot turn it into a conflict.
const PAD: f64 = 1e-3;
/// The time grid (s) on which a segment's obstacle is first cut: a conflict
/// blocks the cells it touches and one on each side, not the whole segment
/// (a long hover would otherwise block a departure near it for good).
const CELL: f64 = 1.0;
/// Bad-arrival intervals of a service hover are widened by this (s) on each
/// side: bisection and the solver's tolerances stay on the safe side.
const HOVER_PAD: f64 = 1e-3;

/// Motion at constant velocity: position `p + v (t − tr)` for t in [t0, t1]
/// (t0 may be −∞ and t1 +∞ for a reservation's hovers before its first and
/// after its last point; then v = 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Seg {
    /// Start of the span (s).
    pub t0: f64,
    /// End of the span (s).
    pub t1: f64,
    /// Position at `tr` (m).
    pub p: [f64; 3],
    /// Velocity (m/s).
    pub v: [f64; 3],
    /// Reference time of `p`: a finite end of the span.
    pub tr: f64,
}

impl Seg {
    pub(crate) fn hover(p: [f64; 3], t0: f64, t1: f64) -> Seg {
        let tr = if t0.is_finite() { t0 } else { t1 };
        Seg {
            t0,
            t1,
            p,
            v: [0.0; 3],
            tr: if tr.is_finite() { tr } else { 0.0 },
        }
    }

    /// From (x, y, z, t) `a` to `b`, b.t > a.t.
    fn between(a: &[f64; 4], b: &[f64; 4]) -> Seg {
        let dt = b[3] - a[3];
        Seg {
            t0: a[3],
            t1: b[3],
            p: [a[0], a[1], a[2]],
            v: std::array::from_fn(|k| (b[k] - a[k]) / dt),
            tr: a[3],
        }
    }

    fn at(&self, t: f64) -> [f64; 3] {
        let dt = t - self.tr;
        if self.v == [0.0; 3] {
            return self.p;
        }
        std::array::from_fn(|k| self.p[k] + self.v[k] * dt)
    }
}

/// A piece of the planning agent's own motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Piece {
    /// Linear in time (a degree-1 curve elevated, or a hover).
    Line(Seg),
    /// A curve that is not linear: somewhere in this spatial box during
    /// [t0, t1] (a Bezier curve stays in its control points' hull).
    Hull {
        t0: f64,
        t1: f64,
        lo: [f64; 3],
        hi: [f64; 3],
    },
}

/// The planning agent's motion along a leg's Bezier curves. A curve whose
/// control points are evenly spaced on a 4D line (what the planner's
/// degree-1 restriction elevated gives) is linear in time; any other is
/// bounded by its control polygon's box over its time span.
pub(crate) fn pieces(curves: &[Vec<[f64; 4]>]) -> Vec<Piece> {
    let mut out = Vec::with_capacity(curves.len());
    for c in curves {
        let (Some(a), Some(b)) = (c.first(), c.last()) else {
            continue;
        };
        let d = (c.len() - 1).max(1) as f64;
        let scale = 1.0 + a.iter().chain(b).fold(0.0f64, |m, x| m.max(x.abs()));
        let linear = b[3] > a[3]
            && c.iter().enumerate().all(|(i, x)| {
                let s = i as f64 / d;
                (0..4).all(|k| (x[k] - (a[k] + s * (b[k] - a[k]))).abs() <= 1e-9 * scale)
            });
        if linear {
            out.push(Piece::Line(Seg::between(a, b)));
        } else {
            let mut lo = [f64::INFINITY; 4];
            let mut hi = [f64::NEG_INFINITY; 4];
            for x in c {
                for k in 0..4 {
                    lo[k] = lo[k].min(x[k]);
                    hi[k] = hi[k].max(x[k]);
                }
            }
            out.push(Piece::Hull {
                t0: lo[3],
                t1: hi[3],
                lo: [lo[0], lo[1], lo[2]],
                hi: [hi[0], hi[1], hi[2]],
            });
        }
    }
    out
}

fn dot(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn sub(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// min over τ in [0, len] of |r + w τ|², and its argmin.
fn min_sq(r: &[f64; 3], w: &[f64; 3], len: f64) -> (f64, f64) {
    let ww = dot(w, w);
    let tau = if ww > 0.0 {
        (-dot(r, w) / ww).clamp(0.0, len)
    } else {
        0.0
    };
    let x: [f64; 3] = std::array::from_fn(|k| r[k] + w[k] * tau);
    (dot(&x, &x), tau)
}

/// The times when `a` and `b` are closer than `d` (an interval: the
/// squared distance is a convex quadratic in t), within both spans; `None`
/// when they never are. Exact up to rounding.
pub(crate) fn close_interval(a: &Seg, b: &Seg, d: f64) -> Option<(f64, f64)> {
    let lo = a.t0.max(b.t0);
    let hi = a.t1.min(b.t1);
    if !lo.is_finite() || !hi.is_finite() || lo > hi {
        return None;
    }
    let r = sub(&a.at(lo), &b.at(lo));
    let w = sub(&a.v, &b.v);
    let len = hi - lo;
    let (m, _) = min_sq(&r, &w, len);
    if m >= d * d {
        return None;
    }
    // Roots of |r + w τ|² = d², clipped to the overlap; any rounding
    // trouble falls back to the whole overlap (safe).
    let ww = dot(&w, &w);
    let rw = dot(&r, &w);
    let disc = rw * rw - ww * (dot(&r, &r) - d * d);
    if ww <= 0.0 || disc.is_nan() || disc <= 0.0 {
        return Some((lo, hi));
    }
    let s = disc.sqrt();
    let t1 = ((-rw - s) / ww).clamp(0.0, len);
    let t2 = ((-rw + s) / ww).clamp(0.0, len);
    if t1 <= t2 {
        Some((lo + t1, lo + t2))
    } else {
        Some((lo, hi))
    }
}

/// Distance from point `x` to the box [lo, hi].
fn box_dist(x: &[f64; 3], lo: &[f64; 3], hi: &[f64; 3]) -> f64 {
    let e: [f64; 3] = std::array::from_fn(|k| (lo[k] - x[k]).max(x[k] - hi[k]).max(0.0));
    dot(&e, &e).sqrt()
}

/// The minimum over [a, b] of a convex `f` (golden-section search, both
/// ends compared).
fn min_convex(a: f64, b: f64, f: impl Fn(f64) -> f64) -> f64 {
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let (mut lo, mut hi) = (a, b);
    let mut best = f(a).min(f(b));
    for _ in 0..200 {
        if hi - lo <= 1e-12 * (1.0 + hi.abs()) {
            break;
        }
        let m1 = hi - g * (hi - lo);
        let m2 = lo + g * (hi - lo);
        let (f1, f2) = (f(m1), f(m2));
        best = best.min(f1).min(f2);
        if f1 <= f2 {
            hi = m2;
        } else {
            lo = m1;
        }
    }
    best.min(f(0.5 * (lo + hi)))
}

/// The overlap of `p`'s span with `b`'s when `p` comes closer than `d` to
/// `b` in it (for a hull piece: the box comes closer, so the whole overlap).
pub(crate) fn piece_conflict(p: &Piece, b: &Seg, d: f64) -> Option<(f64, f64)> {
    match p {
        Piece::Line(a) => close_interval(a, b, d),
        Piece::Hull { t0, t1, lo, hi } => {
            let a = t0.max(b.t0);
            let z = t1.min(b.t1);
            if !a.is_finite() || !z.is_finite() || a > z {
                return None;
            }
            // Convex in t (the distance to a convex set along a line); the
            // search's error is far below the 1e-9 m given to it.
            let m = min_convex(a, z, |t| box_dist(&b.at(t), lo, hi));
            (m < d + 1e-9).then_some((a, z))
        }
    }
}

/// The reservations in the form the checks use.
#[derive(Debug, Clone, Default)]
pub(crate) struct Reserved {
    /// As given (other agents' only).
    pub list: Vec<Reservation>,
    /// Per reservation: its segments, with a hover before its first point
    /// (from −∞) and after its last (to +∞).
    pub segs: Vec<Vec<Seg>>,
    /// Per reservation: the distance the planning agent's centre keeps
    /// from its centre (r_me + r_other + margin).
    pub dist: Vec<f64>,
    /// Per reservation: the half-size of its obstacle boxes, r_other +
    /// margin + 1 mm (the planner adds r_me by inflating them).
    pub half: Vec<f64>,
}

/// A reservation's segments. Points with a non-finite coordinate are
/// dropped, and a step back in time or of zero duration is no segment (its
/// end points are the neighbouring segments').
fn segments(points: &[[f64; 4]]) -> Vec<Seg> {
    let pts: Vec<&[f64; 4]> = points
        .iter()
        .filter(|p| p.iter().all(|x| x.is_finite()))
        .collect();
    let (Some(first), Some(last)) = (pts.first(), pts.last()) else {
        return Vec::new();
    };
    let mut out = vec![Seg::hover(
        [first[0], first[1], first[2]],
        f64::NEG_INFINITY,
        first[3],
    )];
    for w in pts.windows(2) {
        if w[1][3] > w[0][3] {
            out.push(Seg::between(w[0], w[1]));
        }
    }
    out.push(Seg::hover(
        [last[0], last[1], last[2]],
        last[3],
        f64::INFINITY,
    ));
    out
}

impl Reserved {
    /// `list` checked for an agent of radius `radius`; its own reservation
    /// (`me`) is left out. A negative or non-finite radius or margin
    /// counts as 0.
    pub fn new(list: Vec<Reservation>, margin: f64, radius: f64, me: Option<usize>) -> Reserved {
        let ok = |x: f64| if x.is_finite() { x.max(0.0) } else { 0.0 };
        let margin = ok(margin);
        let list: Vec<Reservation> = list.into_iter().filter(|r| Some(r.agent) != me).collect();
        Reserved {
            segs: list.iter().map(|r| segments(&r.points)).collect(),
            dist: list
                .iter()
                .map(|r| ok(radius) + ok(r.radius) + margin)
                .collect(),
            half: list.iter().map(|r| ok(r.radius) + margin + PAD).collect(),
            list,
        }
    }

    pub fn is_empty(&self) -> bool {
        self.list.is_empty()
    }

    /// Whether `p` comes closer than allowed to any reservation.
    pub fn hits(&self, p: &Piece) -> bool {
        self.segs
            .iter()
            .zip(&self.dist)
            .any(|(segs, &d)| segs.iter().any(|s| piece_conflict(p, s, d).is_some()))
    }
}

/// What a re-planned leg avoids: one part of a reservation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) enum ObsKey {
    /// Reservation `res`'s segment `seg` during time cell `cell`
    /// ([cell, cell + 1] × CELL s).
    Cell { res: usize, seg: usize, cell: i64 },
    /// The whole segment (hit again after its cells were added).
    Whole { res: usize, seg: usize },
    /// Arrivals at task `task` whose service hover the segment would
    /// come too close to.
    Hover { res: usize, seg: usize, task: usize },
}

/// A set of reservation parts: the key of a re-planning world.
pub(crate) type ObsSet = BTreeSet<ObsKey>;

/// The task of a leg as the hover check needs it.
#[derive(Debug, Clone, Copy)]
pub(crate) struct HoverTask {
    /// Task index.
    pub task: usize,
    /// Position at t = 0 (m).
    pub position: [f64; 3],
    /// Velocity (m/s).
    pub velocity: [f64; 3],
    /// Service time (s).
    pub duration: f64,
}

impl HoverTask {
    fn at(&self, t: f64) -> [f64; 3] {
        std::array::from_fn(|k| self.position[k] + self.velocity[k] * t)
    }
}

/// The distance from a hover at the task's point at arrival `a` during
/// [a, a + duration] to segment `b` (+∞ when they do not overlap in time);
/// convex in `a`.
fn hover_dist(task: &HoverTask, b: &Seg, a: f64) -> f64 {
    let h = task.at(a);
    let lo = a.max(b.t0);
    let hi = (a + task.duration).min(b.t1);
    if lo.is_nan() || hi.is_nan() || lo > hi {
        return f64::INFINITY;
    }
    let r = sub(&b.at(lo), &h);
    min_sq(&r, &b.v, hi - lo).0.sqrt()
}

/// The arrival times at `task` whose service hover comes closer than `d`
/// to `b`, given one such arrival `hit`: an interval (the distance is
/// convex in the arrival time), found by bisection within [0, horizon] and
/// widened by [`HOVER_PAD`].
fn bad_arrivals(task: &HoverTask, b: &Seg, d: f64, hit: f64, horizon: f64) -> (f64, f64) {
    let f = |a: f64| hover_dist(task, b, a);
    let edge = |mut inside: f64, mut outside: f64| {
        for _ in 0..100 {
            let m = 0.5 * (inside + outside);
            if f(m) < d {
                inside = m;
            } else {
                outside = m;
            }
        }
        outside
    };
    let a0 = (b.t0 - task.duration).max(0.0).min(hit);
    let a1 = b.t1.min(horizon).max(hit);
    let lo = if f(a0) < d { a0 } else { edge(hit, a0) };
    let hi = if f(a1) < d { a1 } else { edge(hit, a1) };
    (lo - HOVER_PAD, hi + HOVER_PAD)
}

/// The reservation parts a leg comes too close to: its curves, then its
/// service hover at `task` from `arrival`; empty iff the leg is clean. A
/// segment hit again after its cells are in `have` is asked for whole.
pub(crate) fn conflicts(
    r: &Reserved,
    curves: &[Vec<[f64; 4]>],
    arrival: f64,
    task: &HoverTask,
    have: &ObsSet,
) -> Vec<ObsKey> {
    let mut out = BTreeSet::new();
    let flight = pieces(curves);
    for (res, (segs, &d)) in r.segs.iter().zip(&r.dist).enumerate() {
        for (seg, s) in segs.iter().enumerate() {
            for p in &flight {
                let Some((lo, hi)) = piece_conflict(p, s, d) else {
                    continue;
                };
                let seen = have
                    .range(
                        ObsKey::Cell {
                            res,
                            seg,
                            cell: i64::MIN,
                        }..=ObsKey::Cell {
                            res,
                            seg,
                            cell: i64::MAX,
                        },
                    )
                    .next()
                    .is_some();
                if seen {
                    out.insert(ObsKey::Whole { res, seg });
                } else {
                    let c0 = (lo / CELL).floor() as i64 - 1;
                    let c1 = (hi / CELL).floor() as i64 + 1;
                    for cell in c0..=c1 {
                        out.insert(ObsKey::Cell { res, seg, cell });
                    }
                }
            }
            if task.duration > 0.0 {
                let last = curves.last().and_then(|c| c.last());
                if let Some(x) = last {
                    let hover = Seg::hover([x[0], x[1], x[2]], arrival, arrival + task.duration);
                    if close_interval(&hover, s, d).is_some() {
                        out.insert(ObsKey::Hover {
                            res,
                            seg,
                            task: task.task,
                        });
                    }
                }
            }
        }
    }
    out.into_iter().collect()
}

/// The moving obstacles that keep a leg clear of the parts in `set`: a
/// segment's box of half-size r_other + margin + 1 mm around its centre
/// over its (cut) span (the planner inflates it by the agent's own radius,
/// and a box of half-size ≥ the distance contains the ball); a service
/// hover's bad arrivals as a 1 mm box on the task's point over them (with
/// the agent's radius it blocks exactly the arrivals there, and the flight
/// within r_me of the point meanwhile).
pub(crate) fn obstacles(
    r: &Reserved,
    set: &ObsSet,
    tasks: &[HoverTask],
    horizon: f64,
) -> Vec<scenario::MovingObstacle> {
    // Per (res, seg): whole, or its cells.
    let mut parts: BTreeMap<(usize, usize), (bool, Vec<i64>)> = BTreeMap::new();
    let mut out = Vec::new();
    for k in set {
        match *k {
            ObsKey::Cell { res, seg, cell } => parts.entry((res, seg)).or_default().1.push(cell),
            ObsKey::Whole { res, seg } => parts.entry((res, seg)).or_default().0 = true,
            ObsKey::Hover { res, seg, task } => {
                let (Some(s), Some(t)) = (r.segs[res].get(seg), tasks.get(task)) else {
                    continue;
                };
                // The interval is a function of the key alone: seeded
                // with the arrival closest to the segment.
                let Some(hit) = hover_seed(t, s, r.dist[res], horizon) else {
                    continue;
                };
                let (lo, hi) = bad_arrivals(t, s, r.dist[res], hit, horizon);
                let (lo, hi) = (lo.max(0.0), hi.min(horizon));
                if hi > lo {
                    out.push(scenario::MovingObstacle {
                        name: format!("reserved-hover-{res}-{seg}-{task}"),
                        min: t.position.map(|x| x - PAD),
                        max: t.position.map(|x| x + PAD),
                        velocity: t.velocity,
                        start: lo,
                        end: Some(hi),
                    });
                }
            }
        }
    }
    for ((res, seg), (whole, cells)) in parts {
        let s = r.segs[res][seg];
        let h = r.half[res];
        let mut spans: Vec<(f64, f64)> = Vec::new();
        if whole {
            spans.push((s.t0, s.t1));
        } else {
            // Runs of consecutive cells, one obstacle each (sorted: from
            // the set's order).
            let mut run: Option<(i64, i64)> = None;
            for &c in &cells {
                run = match run {
                    Some((a, b)) if c == b + 1 => Some((a, c)),
                    Some((a, b)) => {
                        spans.push((a as f64 * CELL, (b + 1) as f64 * CELL));
                        Some((c, c))
                    }
                    None => Some((c, c)),
                };
            }
            if let Some((a, b)) = run {
                spans.push((a as f64 * CELL, (b + 1) as f64 * CELL));
            }
        }
        for (i, (a, b)) in spans.into_iter().enumerate() {
            let lo = a.max(s.t0).max(0.0);
            let hi = b.min(s.t1).min(horizon);
            if lo.is_nan() || hi.is_nan() || hi <= lo {
                continue;
            }
            // The box at t = 0, extrapolated back along the velocity.
            let c0 = s.at(0.0);
            out.push(scenario::MovingObstacle {
                name: format!("reserved-{res}-{seg}-{i}"),
                min: c0.map(|x| x - h),
                max: c0.map(|x| x + h),
                velocity: s.v,
                start: lo,
                end: Some(hi),
            });
        }
    }
    out
}

/// An arrival at `t` whose service hover comes closer than `d` to `s`:
/// the minimiser of the (convex) hover distance over the arrivals possible
/// in [0, horizon] (golden section), if it comes closer.
fn hover_seed(t: &HoverTask, s: &Seg, d: f64, horizon: f64) -> Option<f64> {
    let a0 = (s.t0 - t.duration).max(0.0);
    let a1 = s.t1.min(horizon);
    if a0.is_nan() || a1.is_nan() || a0 > a1 {
        return None;
    }
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let f = |a: f64| hover_dist(t, s, a);
    let (mut lo, mut hi) = (a0, a1);
    for _ in 0..200 {
        if hi - lo <= 1e-12 * (1.0 + hi.abs()) {
            break;
        }
        let m1 = hi - g * (hi - lo);
        let m2 = lo + g * (hi - lo);
        if f(m1) <= f(m2) {
            hi = m2;
        } else {
            lo = m1;
        }
    }
    [a0, a1, 0.5 * (lo + hi)]
        .into_iter()
        .filter(|&a| f(a) < d)
        .min_by(|x, y| f(*x).total_cmp(&f(*y)))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Sampled closest approach of two linear motions over their overlap.
    fn sampled(a: &Seg, b: &Seg) -> f64 {
        let (lo, hi) = (a.t0.max(b.t0), a.t1.min(b.t1));
        (0..=100_000)
            .map(|i| {
                let t = lo + (hi - lo) * i as f64 / 100_000.0;
                let d = sub(&a.at(t), &b.at(t));
                dot(&d, &d).sqrt()
            })
            .fold(f64::INFINITY, f64::min)
    }

    #[test]
    fn close_interval_agrees_with_sampling() {
        let a = Seg::between(&[0.0, 0.0, 10.0, 0.0], &[40.0, 0.0, 10.0, 4.0]);
        // Crossing a's line at x = 20 at t = 2 with an offset in z.
        for (dz, near) in [(0.0, true), (1.0, true), (1.6, false)] {
            let b = Seg::between(
                &[20.0, -20.0, 10.0 + dz, 0.0],
                &[20.0, 20.0, 10.0 + dz, 4.0],
            );
            let m = sampled(&a, &b);
            let got = close_interval(&a, &b, 1.5);
            assert_eq!(got.is_some(), near, "dz {dz}: sampled {m}");
            assert_eq!(m < 1.5, near);
            if let Some((lo, hi)) = got {
                // The edges are at distance 1.5, the middle closer.
                for (t, want) in [(lo, 1.5), (hi, 1.5)] {
                    let d = sub(&a.at(t), &b.at(t));
                    assert!((dot(&d, &d).sqrt() - want).abs() < 1e-9);
                }
                assert!(lo < 2.0 && 2.0 < hi);
            }
        }
        // A hover after the last point, from t = 4 on, meets a parked peer.
        let h = Seg::hover([40.0, 0.0, 10.0], 4.0, 30.0);
        let parked = Seg::hover([41.0, 0.0, 10.0], f64::NEG_INFINITY, f64::INFINITY);
        assert_eq!(close_interval(&h, &parked, 1.5), Some((4.0, 30.0)));
    }

    #[test]
    fn elevated_segments_are_linear_and_other_curves_are_boxed() {
        let a = [0.0, 0.0, 0.0, 1.0];
        let b = [3.0, 6.0, 0.0, 4.0];
        let elevated: Vec<[f64; 4]> = (0..4)
            .map(|i| std::array::from_fn(|k| a[k] + i as f64 / 3.0 * (b[k] - a[k])))
            .collect();
        assert_eq!(
            pieces(std::slice::from_ref(&elevated)),
            vec![Piece::Line(Seg::between(&a, &b))]
        );
        let mut bent = elevated;
        bent[1][1] += 2.0;
        assert_eq!(
            pieces(&[bent]),
            vec![Piece::Hull {
                t0: 1.0,
                t1: 4.0,
                lo: [0.0, 0.0, 0.0],
                hi: [3.0, 6.0, 0.0],
            }]
        );
    }

    #[test]
    fn bad_arrivals_bracket_the_pass() {
        // A peer passes the task point (50, 90, 10) at t = 12 at 10 m/s;
        // 10 s of service, 1.5 m apart: arrivals in (2 - 0.15, 12 + 0.15)
        // are bad.
        let task = HoverTask {
            task: 0,
            position: [50.0, 90.0, 10.0],
            velocity: [0.0; 3],
            duration: 10.0,
        };
        let s = Seg::between(&[0.0, 90.0, 10.0, 7.0], &[100.0, 90.0, 10.0, 17.0]);
        let hit = hover_seed(&task, &s, 1.5, 40.0).unwrap();
        let (lo, hi) = bad_arrivals(&task, &s, 1.5, hit, 40.0);
        assert!((lo - (1.85 - HOVER_PAD)).abs() < 1e-6, "{lo}");
        assert!((hi - (12.15 + HOVER_PAD)).abs() < 1e-6, "{hi}");
    }
}
