//! The independent inter-agent separation check (issue 27,
//! docs/deconfliction.md "Checking separation").
//!
//! Every pair (i, j) of committed trajectories must keep its centres at
//! least `r_i + r_j + margin` apart at every instant of `[0, until]`, in
//! continuous time. The check uses only the trajectories
//! ([`cbba_results::Trajectory`]: waiting at the start before the first
//! curve, hovering where it ended after the last) and bounds computed from
//! their Bezier control points, never the planner's constraints.
//!
//! ## Why it is exact
//!
//! Each curve is cut (de Casteljau, at u = 1/2) into pieces on which the
//! time control values are nearly evenly spaced. On a piece of degree n with
//! control points (P_k, T_k), ΔT_k > 0:
//!
//! * speed ‖dp/dt‖ = ‖p'(u)‖ / τ'(u) ≤ max‖ΔP_k‖ / min ΔT_k =: v;
//! * acceleration ‖d²p/dt²‖ = ‖p''τ' − p'τ''‖ / τ'³
//!   ≤ (n − 1)(max‖Δ²P_k‖ · max ΔT_k + max‖ΔP_k‖ · max|Δ²T_k|) / (n · min ΔT_k³) =: a,
//!
//! since a Bezier curve's derivatives are Bezier curves of the differences
//! of its control points (convex combinations). For a pair on an interval
//! [t_a, t_b] of length h where both stay on one piece each, the difference
//! D(t) = p_i(t) − p_j(t) is smooth with ‖D'‖ ≤ v_i + v_j =: L and
//! ‖D''‖ ≤ a_i + a_j =: M, so for every t in the interval
//!
//! * ‖D(t)‖ ≥ (‖D(t_a)‖ + ‖D(t_b)‖ − L h) / 2 (Lipschitz), and
//! * ‖D(t)‖ ≥ dist(0, segment D(t_a)D(t_b)) − M h² / 8 (the linear
//!   interpolation's error), which is exact for straight segments and
//!   hovers (M = 0) and shrinks quadratically with h elsewhere.
//!
//! Branch and bound over time: an interval whose lower bound cannot bring
//! the pair below its requirement (less [`SEPARATION_TOL_M`]), nor below its
//! closest sampled approach by more than the report's precision, is done;
//! otherwise it is split and the split point evaluated. "Separated" is
//! therefore a proof up to 1e-9 m beyond the tolerance, and a violation is
//! a real sampled instant.

use crate::traj::Trajectory;

/// Tolerance on the requirement (m): planners touch their constraints.
pub const SEPARATION_TOL_M: f64 = 1e-6;
/// Slack of the proof beyond the tolerance (m).
const PROOF_SLACK_M: f64 = 1e-9;
/// Absolute precision of a pair's reported closest approach (m); far
/// pairs get 0.1 % of their clearance.
const CLOSEST_PRECISION_M: f64 = 1e-4;
/// Intervals are not split below this (s): only unbounded pieces get there.
const MIN_SPLIT_S: f64 = 1e-9;
/// Evaluations per pair before the pair is reported unresolved.
const MAX_EVALS_PER_PAIR: u64 = 2_000_000;
/// Subdivisions of a curve in u to make its time values evenly spaced.
const MAX_DEPTH: u32 = 12;
/// Pieces are cut until max ΔT ≤ this × min ΔT (tight bounds).
const EVEN_TIMES: f64 = 1.5;

/// The closest approach of one pair of agents.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Separation {
    /// The two agent ids (ascending).
    pub agents: [usize; 2],
    /// Smallest centre-to-centre distance (m).
    pub min_distance_m: f64,
    /// When (s).
    pub time_s: f64,
    /// What the pair needs: r_i + r_j + margin (m).
    pub required_m: f64,
    /// `min_distance_m - required_m` (m): negative when too close.
    #[serde(default)]
    pub clearance_m: f64,
    /// Not closer than required (within [`SEPARATION_TOL_M`]).
    pub ok: bool,
}

/// What [`check_separation`] found over all pairs.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SeparationCheck {
    /// The pair with the smallest clearance (`None` with fewer than two agents).
    pub closest: Option<Separation>,
    /// Every pair closer than required, worst first, at its closest approach.
    pub violations: Vec<Separation>,
    /// What could not be checked exactly, in words (a trajectory that
    /// moves in no time or goes back in time, non-finite points, a pair
    /// not resolved): the check then proves nothing about it.
    pub unchecked: Vec<String>,
    /// Pairs of positions evaluated (the check's cost).
    pub evaluations: u64,
}

impl SeparationCheck {
    /// No pair too close and nothing left unchecked.
    pub fn separated(&self) -> bool {
        self.violations.is_empty() && self.unchecked.is_empty()
    }
}

/// Checks every pair of `trajs` (`radius[k]` pairs with `trajs[k]`) over
/// `[min(0, first curve), max(until, last curve)]`: at least
/// `r_i + r_j + margin` apart at every instant.
pub fn check_separation(
    trajs: &[Trajectory],
    radius: &[f64],
    margin: f64,
    until: f64,
) -> SeparationCheck {
    let mut out = SeparationCheck::default();
    let curves = trajs.iter().flat_map(|t| t.curves.iter().flatten());
    let lo = curves.clone().map(|p| p[3]).fold(0.0_f64, f64::min);
    let hi = curves.map(|p| p[3]).fold(until, f64::max);
    if !(lo.is_finite() && hi.is_finite()) {
        (out.unchecked).push("a trajectory has non-finite times".into());
        return out;
    }
    let tracks: Vec<Track> = (trajs.iter())
        .map(|t| Track::of(t, lo, hi, &mut out.unchecked))
        .collect();
    let mut pairs = Vec::new();
    for a in 0..tracks.len() {
        for b in a + 1..tracks.len() {
            let required = radius.get(a).copied().unwrap_or(0.0)
                + radius.get(b).copied().unwrap_or(0.0)
                + margin;
            let mut pair = Pair::new(required);
            pair.run(&tracks[a], &tracks[b]);
            out.evaluations += pair.evals;
            let mut ids = [trajs[a].agent, trajs[b].agent];
            ids.sort();
            if pair.unresolved {
                out.unchecked.push(format!(
                    "agents {} and {}: not resolved within {MAX_EVALS_PER_PAIR} evaluations",
                    ids[0], ids[1]
                ));
            }
            if let Some((clearance, t, d)) = pair.best {
                pairs.push(Separation {
                    agents: ids,
                    min_distance_m: d,
                    time_s: t,
                    required_m: required,
                    clearance_m: clearance,
                    ok: clearance >= -SEPARATION_TOL_M,
                });
            }
        }
    }
    pairs.sort_by(|x, y| x.clearance_m.total_cmp(&y.clearance_m));
    out.closest = pairs.first().cloned();
    out.violations = pairs.into_iter().filter(|s| !s.ok).collect();
    out
}

/// A stretch of one agent's motion with bounds on its speed and
/// acceleration: a hover (one point) or a Bezier piece whose time
/// increases from `t0` to `t1`.
#[derive(Debug, Clone)]
struct Piece {
    /// Start and end time (s), `t0 < t1`.
    t0: f64,
    t1: f64,
    /// Control points (x, y, z, t); one point for a hover.
    cp: Vec<[f64; 4]>,
    /// Bound on the speed (m/s); infinite when none holds.
    speed: f64,
    /// Bound on the acceleration (m/s²).
    accel: f64,
}

impl Piece {
    fn hover(t0: f64, t1: f64, p: [f64; 3]) -> Piece {
        Piece {
            t0,
            t1,
            cp: vec![[p[0], p[1], p[2], t0]],
            speed: 0.0,
            accel: 0.0,
        }
    }

    /// Position at `t` in `[t0, t1]`: the u with τ(u) = t by safeguarded
    /// Newton (τ is increasing on a bounded piece).
    fn at(&self, t: f64) -> [f64; 3] {
        let cp = &self.cp;
        let n = cp.len() - 1;
        if n == 0 || t <= cp[0][3] {
            return xyz(cp[0]);
        }
        if t >= cp[n][3] {
            return xyz(cp[n]);
        }
        let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
        let mut u = (t - cp[0][3]) / (cp[n][3] - cp[0][3]);
        let mut p = cp[0];
        for _ in 0..100 {
            let (q, dq) = casteljau(cp, u);
            p = q;
            let f = q[3] - t;
            if f.abs() <= 1e-13 * (1.0 + t.abs()) || hi - lo < 1e-15 {
                break;
            }
            if f < 0.0 {
                lo = u;
            } else {
                hi = u;
            }
            let newton = u - f / dq[3];
            u = if dq[3] > 0.0 && newton > lo && newton < hi {
                newton
            } else {
                0.5 * (lo + hi)
            };
        }
        xyz(p)
    }
}

fn xyz(p: [f64; 4]) -> [f64; 3] {
    [p[0], p[1], p[2]]
}

/// de Casteljau at u: the point and the derivative in u.
fn casteljau(cp: &[[f64; 4]], u: f64) -> ([f64; 4], [f64; 4]) {
    let n = cp.len();
    let mut stack = [[0.0; 4]; 16];
    let mut heap = Vec::new();
    let pts: &mut [[f64; 4]] = if n <= stack.len() {
        stack[..n].copy_from_slice(cp);
        &mut stack[..n]
    } else {
        heap.extend_from_slice(cp);
        &mut heap
    };
    if n == 1 {
        return (pts[0], [0.0; 4]);
    }
    for r in 1..n - 1 {
        for i in 0..n - r {
            let next = pts[i + 1];
            for (x, y) in pts[i].iter_mut().zip(next) {
                *x += u * (y - *x);
            }
        }
    }
    let (q0, q1) = (pts[0], pts[1]);
    let deg = (n - 1) as f64;
    let mut p = [0.0; 4];
    let mut d = [0.0; 4];
    for k in 0..4 {
        p[k] = q0[k] + u * (q1[k] - q0[k]);
        d[k] = deg * (q1[k] - q0[k]);
    }
    (p, d)
}

/// The two halves of a Bezier curve at u = 1/2.
fn split_half(cp: &[[f64; 4]]) -> (Vec<[f64; 4]>, Vec<[f64; 4]>) {
    let n = cp.len();
    let mut pts = cp.to_vec();
    let mut left = Vec::with_capacity(n);
    let mut right = Vec::with_capacity(n);
    left.push(pts[0]);
    right.push(pts[n - 1]);
    for r in 1..n {
        for i in 0..n - r {
            let next = pts[i + 1];
            for (x, y) in pts[i].iter_mut().zip(next) {
                *x = 0.5 * (*x + y);
            }
        }
        left.push(pts[0]);
        right.push(pts[n - 1 - r]);
    }
    right.reverse();
    (left, right)
}

fn norm3(a: [f64; 4], b: [f64; 4]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Speed and acceleration bounds of a curve from its control points (see
/// the module docs), and its smallest and largest time step (the bounds
/// hold only when the smallest is positive).
fn bounds(cp: &[[f64; 4]]) -> (f64, f64, f64, f64) {
    let n = cp.len() - 1;
    let dt: Vec<f64> = cp.windows(2).map(|w| w[1][3] - w[0][3]).collect();
    let min_dt = dt.iter().copied().fold(f64::INFINITY, f64::min);
    let max_dt = dt.iter().copied().fold(0.0_f64, f64::max);
    let a1 = cp.windows(2).map(|w| norm3(w[1], w[0])).fold(0.0, f64::max);
    let (mut a2, mut b2) = (0.0_f64, 0.0_f64);
    for w in cp.windows(3) {
        let s = (0..3)
            .map(|k| (w[2][k] - 2.0 * w[1][k] + w[0][k]).powi(2))
            .sum::<f64>()
            .sqrt();
        a2 = a2.max(s);
        b2 = b2.max((w[2][3] - 2.0 * w[1][3] + w[0][3]).abs());
    }
    let speed = a1 / min_dt;
    let accel = if n >= 2 {
        (n - 1) as f64 * (a2 * max_dt + a1 * b2) / (n as f64 * min_dt.powi(3))
    } else {
        0.0
    };
    (speed, accel, min_dt, max_dt)
}

/// One agent's motion over the whole checked span, as contiguous pieces.
#[derive(Debug, Clone)]
struct Track {
    pieces: Vec<Piece>,
}

impl Track {
    /// The pieces of `traj` over `[lo, hi]`, with the same meaning as
    /// [`Trajectory::position_at`]: the start before the first curve, the
    /// next curve's first point in a gap, the last point after the end.
    fn of(traj: &Trajectory, lo: f64, hi: f64, unchecked: &mut Vec<String>) -> Track {
        let id = traj.agent;
        let mut pieces = Vec::new();
        let mut now = lo;
        let mut here = traj.start;
        let finite = (traj.curves.iter().flatten()).all(|p| p.iter().all(|x| x.is_finite()))
            && traj.start.iter().all(|x| x.is_finite());
        if !finite {
            unchecked.push(format!("agent {id}: non-finite start or control point"));
            return Track { pieces: vec![] };
        }
        for (k, c) in traj.curves.iter().enumerate() {
            let (t0, t1) = (c[0][3], c[c.len() - 1][3]);
            if t0 < now - 1e-9 {
                unchecked.push(format!(
                    "agent {id}: curve {k} starts at t = {t0:.6} s, before the previous one ends ({now:.6} s)"
                ));
                continue;
            }
            if t0 > now {
                pieces.push(Piece::hover(now, t0, here));
            }
            let moves = c.iter().any(|p| norm3(*p, c[0]) > 0.0);
            if !moves {
                if t1 > t0 {
                    pieces.push(Piece::hover(t0, t1, xyz(c[0])));
                }
            } else if t1 <= t0 {
                unchecked.push(format!(
                    "agent {id}: curve {k} moves in no time at t = {t0:.6} s"
                ));
            } else {
                cut(c.clone(), 0, &mut pieces, id, k, unchecked);
            }
            now = now.max(t1);
            here = xyz(c[c.len() - 1]);
        }
        if hi > now {
            pieces.push(Piece::hover(now, hi, here));
        }
        // Pieces meet exactly, so two tracks' boundaries merge cleanly.
        for k in 1..pieces.len() {
            pieces[k].t0 = pieces[k - 1].t1;
        }
        pieces.retain(|p| p.t1 > p.t0);
        Track { pieces }
    }
}

/// Cuts a moving curve until its time values are evenly spaced.
fn cut(
    cp: Vec<[f64; 4]>,
    depth: u32,
    pieces: &mut Vec<Piece>,
    id: usize,
    k: usize,
    unchecked: &mut Vec<String>,
) {
    let (speed, accel, min_dt, max_dt) = bounds(&cp);
    let even = min_dt > 0.0 && max_dt <= EVEN_TIMES * min_dt;
    if !even && depth < MAX_DEPTH {
        let (l, r) = split_half(&cp);
        cut(l, depth + 1, pieces, id, k, unchecked);
        cut(r, depth + 1, pieces, id, k, unchecked);
        return;
    }
    let (t0, t1) = (cp[0][3], cp[cp.len() - 1][3]);
    let bounded = min_dt > 0.0 && speed.is_finite() && accel.is_finite();
    if !bounded {
        unchecked.push(format!(
            "agent {id}: curve {k} does not move forward in time near t = {t0:.6} s"
        ));
    }
    if t1 > t0 {
        pieces.push(Piece {
            t0,
            t1,
            cp,
            speed: if bounded { speed } else { f64::INFINITY },
            accel: if bounded { accel } else { f64::INFINITY },
        });
    }
}

/// One pair's branch and bound.
struct Pair {
    /// r_i + r_j + margin (m).
    required: f64,
    /// Smallest clearance found, when, and the distance then.
    best: Option<(f64, f64, f64)>,
    /// Pairs of positions evaluated.
    evals: u64,
    /// Some interval could not be decided.
    unresolved: bool,
}

impl Pair {
    fn new(required: f64) -> Pair {
        Pair {
            required,
            best: None,
            evals: 0,
            unresolved: false,
        }
    }

    fn sample(&mut self, pa: &Piece, pb: &Piece, t: f64) -> [f64; 3] {
        self.evals += 1;
        let (x, y) = (pa.at(t), pb.at(t));
        let d = [x[0] - y[0], x[1] - y[1], x[2] - y[2]];
        let dist = len(d);
        let clearance = dist - self.required;
        if dist.is_nan() {
            self.unresolved = true;
        } else if self.best.is_none_or(|b| clearance < b.0) {
            self.best = Some((clearance, t, dist));
        }
        d
    }

    /// Both tracks' pieces merged in time, every common interval checked.
    fn run(&mut self, a: &Track, b: &Track) {
        let mut intervals = Vec::new();
        let (mut i, mut j) = (0, 0);
        while i < a.pieces.len() && j < b.pieces.len() {
            let (pa, pb) = (&a.pieces[i], &b.pieces[j]);
            let (t0, t1) = (pa.t0.max(pb.t0), pa.t1.min(pb.t1));
            if t1 > t0 {
                let (d0, d1) = (self.sample(pa, pb, t0), self.sample(pa, pb, t1));
                intervals.push((pa, pb, t0, t1, d0, d1));
            }
            if pa.t1 <= pb.t1 {
                i += 1;
            }
            if pb.t1 <= pa.t1 {
                j += 1;
            }
        }
        // Every interval's ends are sampled first, so the pruning starts
        // from a real closest approach.
        for (pa, pb, t0, t1, d0, d1) in intervals {
            self.refine(pa, pb, t0, t1, d0, d1);
        }
    }

    /// Branch and bound on one interval where both stay on one piece.
    fn refine(&mut self, pa: &Piece, pb: &Piece, t0: f64, t1: f64, d0: [f64; 3], d1: [f64; 3]) {
        let lip = pa.speed + pb.speed;
        let acc = pa.accel + pb.accel;
        if !(lip.is_finite() && acc.is_finite()) {
            // Reported unchecked by the track; sample its middle only.
            self.sample(pa, pb, 0.5 * (t0 + t1));
            return;
        }
        let mut stack = vec![(t0, t1, d0, d1)];
        while let Some((ta, tb, da, db)) = stack.pop() {
            let h = tb - ta;
            let lip_bound = 0.5 * (len(da) + len(db) - lip * h);
            let (s, seg) = closest_on_segment(da, db);
            let bound = lip_bound.max(seg - acc * h * h / 8.0) - self.required;
            let best = self.best.map_or(f64::INFINITY, |b| b.0);
            let precision = CLOSEST_PRECISION_M.max(1e-3 * best);
            let cannot_violate =
                best < -SEPARATION_TOL_M || bound >= -SEPARATION_TOL_M - PROOF_SLACK_M;
            if bound >= best - precision && cannot_violate {
                continue;
            }
            if h <= MIN_SPLIT_S || self.evals >= MAX_EVALS_PER_PAIR {
                self.unresolved = true;
                continue;
            }
            // Split near the linear estimate of the closest instant: exact
            // in a few steps for straight segments.
            let tm = ta + s.clamp(0.2, 0.8) * h;
            let dm = self.sample(pa, pb, tm);
            stack.push((tm, tb, dm, db));
            stack.push((ta, tm, da, dm));
        }
    }
}

fn len(d: [f64; 3]) -> f64 {
    (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
}

/// The point of segment a–b closest to the origin: its parameter in
/// [0, 1] and its distance.
fn closest_on_segment(a: [f64; 3], b: [f64; 3]) -> (f64, f64) {
    let e = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let ee = e[0] * e[0] + e[1] * e[1] + e[2] * e[2];
    let s = if ee > 0.0 {
        (-(a[0] * e[0] + a[1] * e[1] + a[2] * e[2]) / ee).clamp(0.0, 1.0)
    } else {
        0.5
    };
    let p = [a[0] + s * e[0], a[1] + s * e[1], a[2] + s * e[2]];
    (s, len(p))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn traj(agent: usize, start: [f64; 3], curves: Vec<Vec<[f64; 4]>>) -> Trajectory {
        Trajectory {
            agent,
            start,
            curves,
        }
    }

    /// A straight flight from `a` at `t0` to `b` at `t1` as a cubic with
    /// evenly spaced control points.
    fn line(a: [f64; 3], b: [f64; 3], t0: f64, t1: f64) -> Vec<[f64; 4]> {
        (0..4)
            .map(|k| {
                let s = k as f64 / 3.0;
                [
                    a[0] + s * (b[0] - a[0]),
                    a[1] + s * (b[1] - a[1]),
                    a[2] + s * (b[2] - a[2]),
                    t0 + s * (t1 - t0),
                ]
            })
            .collect()
    }

    /// The exact closest approach by dense sampling (for the tests only).
    fn brute(a: &Trajectory, b: &Trajectory, until: f64, n: usize) -> (f64, f64) {
        (0..=n)
            .map(|k| {
                let t = until * k as f64 / n as f64;
                let (p, q) = (a.position_at(t), b.position_at(t));
                let d =
                    ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt();
                (d, t)
            })
            .fold((f64::INFINITY, 0.0), |m, x| if x.0 < m.0 { x } else { m })
    }

    #[test]
    fn crossing_at_the_same_time_fails() {
        // Head-on along x at 10 m/s, 1 m apart in z: closest 1 m at t = 5.
        let a = traj(
            0,
            [0.0, 0.0, 5.0],
            vec![line([0.0, 0.0, 5.0], [100.0, 0.0, 5.0], 0.0, 10.0)],
        );
        let b = traj(
            3,
            [100.0, 0.0, 6.0],
            vec![line([100.0, 0.0, 6.0], [0.0, 0.0, 6.0], 0.0, 10.0)],
        );
        let c = check_separation(&[a, b], &[0.75, 0.75], 0.5, 20.0);
        let v = c.violations.first().expect("a violation");
        assert_eq!(v.agents, [0, 3]);
        assert!((v.min_distance_m - 1.0).abs() < 1e-4, "{v:?}");
        assert!((v.time_s - 5.0).abs() < 1e-3, "{v:?}");
        assert!((v.required_m - 2.0).abs() < 1e-12);
        assert!(!c.separated() && c.unchecked.is_empty());
    }

    #[test]
    fn crossing_at_different_times_passes() {
        // The same crossing, b one way 10 s later: both at x = 50 at 5 s
        // and 15 s. Waiting at its start, b is 100 m from a's path.
        let a = traj(
            0,
            [0.0, 0.0, 5.0],
            vec![line([0.0, 0.0, 5.0], [100.0, 0.0, 5.0], 0.0, 10.0)],
        );
        let b = traj(
            1,
            [50.0, -50.0, 5.0],
            vec![line([50.0, -50.0, 5.0], [50.0, 50.0, 5.0], 10.0, 20.0)],
        );
        let c = check_separation(&[a.clone(), b.clone()], &[0.5, 0.5], 0.5, 30.0);
        assert!(c.separated(), "{c:?}");
        let s = c.closest.unwrap();
        let (d, _) = brute(&a, &b, 30.0, 300_000);
        assert!(s.min_distance_m <= d + 1e-9, "{s:?} vs sampled {d}");
        assert!(s.min_distance_m >= d - 1e-3, "{s:?} vs sampled {d}");
    }

    #[test]
    fn a_hover_in_the_way_fails() {
        // b finished early and hovers at (50, 0.5, 5); a flies through later.
        let a = traj(
            0,
            [0.0, 0.0, 5.0],
            vec![line([0.0, 0.0, 5.0], [100.0, 0.0, 5.0], 20.0, 30.0)],
        );
        let b = traj(
            1,
            [50.0, 40.0, 5.0],
            vec![line([50.0, 40.0, 5.0], [50.0, 0.5, 5.0], 0.0, 5.0)],
        );
        let c = check_separation(&[a, b], &[0.5, 0.5], 0.5, 60.0);
        let v = c.violations.first().expect("hover in the way");
        assert!(
            (v.min_distance_m - 0.5).abs() < 1e-4 && (v.time_s - 25.0).abs() < 1e-3,
            "{v:?}"
        );
        // An agent without curves hovers at its start the whole mission.
        let still = traj(2, [50.0, 0.0, 6.0], vec![]);
        let a = traj(
            0,
            [0.0, 0.0, 5.0],
            vec![line([0.0, 0.0, 5.0], [100.0, 0.0, 5.0], 20.0, 30.0)],
        );
        let c = check_separation(&[a, still], &[0.5, 0.5], 0.5, 60.0);
        assert!(!c.separated() && (c.violations[0].min_distance_m - 1.0).abs() < 1e-4);
    }

    #[test]
    fn a_near_miss_between_samples_is_caught() {
        // Two fast agents cross at right angles with a 1.9 m miss at
        // t = 5.05, halfway between two samples of a 0.1 s grid: there they
        // are 2.03 m apart, more than the 2 m needed.
        let a = traj(
            0,
            [-50.5, 0.0, 5.0],
            vec![line([-50.5, 0.0, 5.0], [49.5, 0.0, 5.0], 0.0, 10.0)],
        );
        let b = traj(
            1,
            [0.0, -50.5, 6.9],
            vec![line([0.0, -50.5, 6.9], [0.0, 49.5, 6.9], 0.0, 10.0)],
        );
        let (grid, _) = (0..=100)
            .map(|k| {
                let t = k as f64 * 0.1;
                let (p, q) = (a.position_at(t), b.position_at(t));
                (len([p[0] - q[0], p[1] - q[1], p[2] - q[2]]), t)
            })
            .fold((f64::INFINITY, 0.0), |m, x| if x.0 < m.0 { x } else { m });
        assert!(grid > 2.0, "the coarse grid sees {grid} m: not a near miss");
        let c = check_separation(&[a, b], &[0.75, 0.75], 0.5, 20.0);
        let v = c.violations.first().expect("the near miss");
        assert!(
            (v.min_distance_m - 1.9).abs() < 1e-4 && (v.time_s - 5.05).abs() < 1e-3,
            "{v:?}"
        );
    }

    #[test]
    fn curved_pieces_match_dense_sampling_and_touching_passes() {
        // A quadratic with uneven time values (a braking arc) against a
        // hover placed exactly at the requirement from the arc's closest
        // point, found by dense sampling first.
        let arc = vec![
            [0.0, 0.0, 5.0, 0.0],
            [10.0, 20.0, 5.0, 1.0],
            [20.0, 0.0, 5.0, 6.0],
        ];
        let a = traj(0, [0.0, 0.0, 5.0], vec![arc]);
        let probe = traj(1, [10.0, 30.0, 5.0], vec![]);
        let (d, _) = brute(&a, &probe, 10.0, 2_000_000);
        let c = check_separation(&[a.clone(), probe.clone()], &[0.0, 0.0], 0.0, 10.0);
        let s = c.closest.unwrap();
        assert!((s.min_distance_m - d).abs() < 1e-4, "{s:?} vs {d}");
        // Just inside the closest distance passes, just beyond fails.
        let c = check_separation(
            &[a.clone(), probe.clone()],
            &[0.0, 0.0],
            s.min_distance_m - 2e-4,
            10.0,
        );
        assert!(c.separated(), "{c:?}");
        let c = check_separation(&[a, probe], &[0.0, 0.0], s.min_distance_m + 1e-5, 10.0);
        assert!(!c.separated());
        // Straight legs passing exactly at the requirement (2 m) touch: ok.
        let a = traj(
            0,
            [0.0, 0.0, 5.0],
            vec![line([0.0, 0.0, 5.0], [100.0, 0.0, 5.0], 0.0, 10.0)],
        );
        let b = traj(
            1,
            [100.0, 0.0, 7.0],
            vec![line([100.0, 0.0, 7.0], [0.0, 0.0, 7.0], 0.0, 10.0)],
        );
        let c = check_separation(&[a, b], &[0.75, 0.75], 0.5, 20.0);
        assert!(c.separated(), "{c:?}");
        assert!(c.closest.unwrap().clearance_m.abs() < 1e-9);
    }

    #[test]
    fn pieces_agree_with_the_trajectory() {
        let c0 = vec![
            [0.0, 0.0, 5.0, 1.0],
            [3.0, 9.0, 5.0, 1.2],
            [7.0, -2.0, 8.0, 4.0],
            [9.0, 1.0, 5.0, 4.5],
        ];
        let c1 = vec![[9.0, 1.0, 5.0, 4.5], [9.0, 1.0, 5.0, 7.0]];
        let t = traj(0, [0.0, 0.0, 5.0], vec![c0, c1]);
        let mut unchecked = vec![];
        let track = Track::of(&t, 0.0, 10.0, &mut unchecked);
        assert!(unchecked.is_empty());
        for k in 0..=1000 {
            let s = k as f64 * 0.01;
            let p = track
                .pieces
                .iter()
                .find(|p| p.t0 <= s && s <= p.t1)
                .unwrap()
                .at(s);
            let q = t.position_at(s);
            assert!(
                len([p[0] - q[0], p[1] - q[1], p[2] - q[2]]) < 1e-9,
                "t = {s}: {p:?} vs {q:?}"
            );
        }
        // Each piece's speed bound holds on it.
        for p in &track.pieces {
            let n = 200;
            for k in 0..n {
                let (s0, s1) = (
                    p.t0 + (p.t1 - p.t0) * k as f64 / n as f64,
                    p.t0 + (p.t1 - p.t0) * (k + 1) as f64 / n as f64,
                );
                let (x, y) = (p.at(s0), p.at(s1));
                let v = len([x[0] - y[0], x[1] - y[1], x[2] - y[2]]) / (s1 - s0);
                assert!(v <= p.speed * (1.0 + 1e-9) + 1e-9, "{v} > {}", p.speed);
            }
        }
    }

    #[test]
    fn a_jump_in_no_time_is_unchecked() {
        let a = traj(
            0,
            [0.0, 0.0, 5.0],
            vec![vec![[0.0, 0.0, 5.0, 2.0], [50.0, 0.0, 5.0, 2.0]]],
        );
        let b = traj(1, [0.0, 50.0, 5.0], vec![]);
        let c = check_separation(&[a, b], &[0.5, 0.5], 0.5, 10.0);
        assert!(
            !c.separated() && c.unchecked[0].contains("no time"),
            "{c:?}"
        );
    }
}
