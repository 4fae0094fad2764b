//! An independent, conservative planner used as an oracle by the tests. It
//! shares no code with `stgcs`: it reads the scenario itself, inflates the
//! obstacles a little more than the planner does (`MARGIN`, and `T_MARGIN`
//! around moving obstacles' lifetimes), flies slower (`SPEED_FACTOR`), and
//! searches a space-time visibility graph: the start, the target and points
//! just outside every corner of every inflated static box (and a coarse
//! lattice), joined by straight constant-velocity segments checked exactly
//! against every box, with waits at nodes in steps of `WAIT_STEP`.
//!
//! Every trajectory it returns is collision-free, within speed and inside
//! the world with room to spare, so the planner (which optimises over all
//! such trajectories in its graph) must do at least as well: its cost is an
//! upper bound, and "oracle found a path" means the leg is feasible.
//! The cost is the spec's: w_t·T + w_d·length (straight segments have no
//! smoothness term).
#![allow(dead_code)]

use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// Extra inflation (m) over the agent's radius.
pub const MARGIN: f64 = 0.05;
/// Moving obstacles are taken to exist this much longer on each side (s).
pub const T_MARGIN: f64 = 0.05;
/// The oracle flies at this fraction of the agent's speed.
pub const SPEED_FACTOR: f64 = 0.97;
/// Waiting granularity (s) and the longest wait tried before one move.
pub const WAIT_STEP: f64 = 0.25;
pub const MAX_WAIT: f64 = 20.0;

type V3 = [f64; 3];

#[derive(Clone, Copy, Debug)]
struct Moving {
    lo: V3,
    hi: V3,
    v: V3,
    t0: f64,
    t1: f64,
}

pub struct Oracle {
    lo: V3,
    hi: V3,
    statics: Vec<(V3, V3)>,
    moving: Vec<Moving>,
    speed: f64,
    w_time: f64,
    w_dist: f64,
    horizon: f64,
    nodes: Vec<V3>,
}

/// A found trajectory: (position, time) waypoints, flown straight between.
#[derive(Debug, Clone)]
pub struct OraclePath {
    pub cost: f64,
    pub arrival: f64,
    pub waypoints: Vec<(V3, f64)>,
}

fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn len(a: V3) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

/// Whether the moving point q(τ) = q0 + dq (τ − ta)/(tb − ta), τ ∈ [ta, tb],
/// enters the open box (lo, hi) (a slab test on the time parameter).
fn hits_box(q0: V3, q1: V3, lo: V3, hi: V3) -> bool {
    let (mut u0, mut u1) = (0.0f64, 1.0f64);
    for k in 0..3 {
        let d = q1[k] - q0[k];
        if d.abs() < 1e-15 {
            if q0[k] <= lo[k] || q0[k] >= hi[k] {
                return false;
            }
        } else {
            let (mut a, mut b) = ((lo[k] - q0[k]) / d, (hi[k] - q0[k]) / d);
            if a > b {
                std::mem::swap(&mut a, &mut b);
            }
            u0 = u0.max(a);
            u1 = u1.min(b);
            if u0 >= u1 {
                return false;
            }
        }
    }
    u0 < u1
}

impl Oracle {
    pub fn new(sc: &scenario::Scenario, agent: usize) -> Oracle {
        let a = &sc.agents[agent];
        let r = a.radius;
        let m = r + MARGIN;
        let w = &sc.world;
        let lo = [w.min[0] + m, w.min[1] + m, w.min[2] + m];
        let hi = [w.max[0] - m, w.max[1] - m, w.max[2] - m];
        let statics: Vec<(V3, V3)> = w
            .obstacles
            .iter()
            .map(|o| {
                (
                    [o.min[0] - m, o.min[1] - m, o.min[2] - m],
                    [o.max[0] + m, o.max[1] + m, o.max[2] + m],
                )
            })
            .collect();
        let moving = w
            .moving_obstacles
            .iter()
            .map(|o| Moving {
                lo: [o.min[0] - m, o.min[1] - m, o.min[2] - m],
                hi: [o.max[0] + m, o.max[1] + m, o.max[2] + m],
                v: o.velocity,
                t0: o.start - T_MARGIN,
                t1: o.end_time() + T_MARGIN,
            })
            .collect();
        let mut o = Oracle {
            lo,
            hi,
            statics,
            moving,
            speed: a.max_speed * SPEED_FACTOR,
            w_time: sc.planner.weights.time,
            w_dist: sc.planner.weights.distance,
            horizon: sc.mission.horizon,
            nodes: Vec::new(),
        };
        // Corners just outside each inflated static box (and on its roof).
        let e = 0.02;
        let mut cand = Vec::new();
        for (a, b) in o.statics.clone() {
            for &x in &[a[0] - e, b[0] + e] {
                for &y in &[a[1] - e, b[1] + e] {
                    for &z in &[
                        a[2] - e,
                        b[2] + e,
                        o.lo[2]
                            + 0.5
                                * (a[2].max(o.lo[2]) + b[2].min(o.hi[2]) - 2.0 * o.lo[2]).max(0.0),
                    ] {
                        cand.push([x, y, z]);
                    }
                }
            }
        }
        // A coarse lattice gives room to dodge moving obstacles.
        for i in 0..4 {
            for j in 0..4 {
                for k in 0..3 {
                    let f = |n: usize, d: usize| (n as f64 + 0.5) / d as f64;
                    cand.push([
                        o.lo[0] + (o.hi[0] - o.lo[0]) * f(i, 4),
                        o.lo[1] + (o.hi[1] - o.lo[1]) * f(j, 4),
                        o.lo[2] + (o.hi[2] - o.lo[2]) * f(k, 3),
                    ]);
                }
            }
        }
        for p in cand {
            if o.static_free(p) {
                o.nodes.push(p);
            }
        }
        o
    }

    fn static_free(&self, p: V3) -> bool {
        (0..3).all(|k| p[k] >= self.lo[k] && p[k] <= self.hi[k])
            && !self
                .statics
                .iter()
                .any(|(a, b)| (0..3).all(|k| p[k] > a[k] && p[k] < b[k]))
    }

    /// Whether flying straight from (p0, t0) to (p1, t1) at constant
    /// velocity is free (t1 ≥ t0; p0 = p1 is a wait).
    pub fn segment_free(&self, p0: V3, t0: f64, p1: V3, t1: f64) -> bool {
        if !self.static_free(p0) || !self.static_free(p1) || t1 < t0 {
            return false;
        }
        if self.statics.iter().any(|(a, b)| hits_box(p0, p1, *a, *b)) {
            return false;
        }
        for o in &self.moving {
            let (ta, tb) = (t0.max(o.t0), t1.min(o.t1));
            if ta > tb {
                continue;
            }
            let at = |t: f64| -> V3 {
                let u = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
                let s = [
                    p0[0] + (p1[0] - p0[0]) * u,
                    p0[1] + (p1[1] - p0[1]) * u,
                    p0[2] + (p1[2] - p0[2]) * u,
                ];
                // Into the obstacle's frame.
                [s[0] - o.v[0] * t, s[1] - o.v[1] * t, s[2] - o.v[2] * t]
            };
            let (qa, qb) = (at(ta), at(tb));
            // A closed time window of positive length, or an instant.
            if hits_box(qa, qb, o.lo, o.hi)
                || (0..3).all(|k| qa[k] > o.lo[k] && qa[k] < o.hi[k])
                || (0..3).all(|k| qb[k] > o.lo[k] && qb[k] < o.hi[k])
            {
                return false;
            }
        }
        true
    }

    /// Earliest-arrival search from `start` at `t0` to the target
    /// p + v τ, τ ∈ window. `None`: no trajectory found.
    pub fn plan(&self, start: V3, t0: f64, p: V3, v: V3, window: [f64; 2]) -> Option<OraclePath> {
        let target_at = |t: f64| [p[0] + v[0] * t, p[1] + v[1] * t, p[2] + v[2] * t];
        let w1 = window[1].min(self.horizon);
        let mut nodes = vec![start];
        nodes.extend(self.nodes.iter().copied());
        let n = nodes.len();
        let mut best_t = vec![f64::INFINITY; n];
        let mut prev: Vec<Option<(usize, f64)>> = vec![None; n];
        #[derive(PartialEq)]
        struct Item(f64, usize);
        impl Eq for Item {}
        impl PartialOrd for Item {
            fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
                Some(self.cmp(o))
            }
        }
        impl Ord for Item {
            fn cmp(&self, o: &Self) -> Ordering {
                o.0.total_cmp(&self.0).then(o.1.cmp(&self.1))
            }
        }
        let mut heap = BinaryHeap::new();
        best_t[0] = t0;
        heap.push(Item(t0, 0));
        let mut found: Option<(usize, f64, f64, f64)> = None; // (node, depart, arrive, cost-ish)
        let waits = (MAX_WAIT / WAIT_STEP) as usize;
        while let Some(Item(t, i)) = heap.pop() {
            if t > best_t[i] {
                continue;
            }
            if let Some((_, _, arr, _)) = found {
                if t >= arr {
                    break;
                }
            }
            let pi = nodes[i];
            // Try the target: earliest interception, waiting first if needed.
            for wk in 0..=waits {
                let dep = t + wk as f64 * WAIT_STEP;
                if dep > w1 || (wk > 0 && !self.segment_free(pi, t, pi, dep)) {
                    break;
                }
                // Earliest τ ≥ max(dep, w0) with |p(τ) − pi| ≤ speed (τ − dep): scan.
                let mut tau = window[0].max(dep);
                let mut hit = None;
                while tau <= w1 {
                    let d = len(sub(target_at(tau), pi));
                    if d <= self.speed * (tau - dep) + 1e-9 {
                        hit = Some(tau);
                        break;
                    }
                    // A safe step: the gap closes at most at speed + |v|.
                    let gap = d - self.speed * (tau - dep);
                    tau += (gap / (self.speed + len(v))).max(1e-3);
                }
                let Some(tau) = hit else { break };
                // Fly at full speed, then hover at the target point if early.
                let q = target_at(tau);
                let fly = len(sub(q, pi)) / self.speed;
                let ok = if v == [0.0, 0.0, 0.0] {
                    self.segment_free(pi, dep, q, dep + fly)
                        && self.segment_free(q, dep + fly, q, tau)
                } else {
                    self.segment_free(pi, dep, q, tau)
                };
                if ok {
                    if found.is_none_or(|f| tau < f.2) {
                        found = Some((i, dep, tau, fly));
                    }
                    break;
                }
            }
            for j in 1..n {
                if j == i {
                    continue;
                }
                let pj = nodes[j];
                let dt = len(sub(pj, pi)) / self.speed;
                for wk in 0..=waits {
                    let dep = t + wk as f64 * WAIT_STEP;
                    let arr = dep + dt;
                    if arr >= best_t[j] || arr > w1 {
                        break;
                    }
                    if wk > 0 && !self.segment_free(pi, t, pi, dep) {
                        break;
                    }
                    if self.segment_free(pi, dep, pj, arr) {
                        best_t[j] = arr;
                        prev[j] = Some((i, dep));
                        heap.push(Item(arr, j));
                        break;
                    }
                    if self.moving.is_empty() {
                        break;
                    }
                }
            }
        }
        let (last, dep, tau, fly) = found?;
        // Rebuild the waypoints: (node, arrival), (node, departure) pairs.
        let mut rev = vec![(target_at(tau), tau)];
        if v == [0.0, 0.0, 0.0] {
            rev.push((target_at(tau), dep + fly));
        }
        rev.push((nodes[last], dep));
        let mut k = last;
        while let Some((i, d)) = prev[k] {
            rev.push((nodes[k], best_t[k]));
            rev.push((nodes[i], d));
            k = i;
        }
        rev.push((start, t0));
        rev.reverse();
        rev.dedup_by(|a, b| a.0 == b.0 && a.1 == b.1);
        let length: f64 = rev.windows(2).map(|w| len(sub(w[1].0, w[0].0))).sum();
        Some(OraclePath {
            cost: self.w_time * (tau - t0) + self.w_dist * length,
            arrival: tau,
            waypoints: rev,
        })
    }
}
