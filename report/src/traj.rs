//! Committed trajectories as functions of time, and the inter-agent
//! minimum separation.
//!
//! A trajectory is a chain of Bezier curves in (x, y, z, t). Within a curve
//! the time coordinate τ(u) is a Bezier polynomial with non-decreasing
//! control values (the planner's Δτ ≥ λε), so τ is monotone in u and the
//! position at a time t is found by bisection on u. Before its first curve
//! an agent waits at its start; after its last it hovers where it ended
//! (that is what a multirotor does, and a hovering agent is still in the
//! way of the others).

use cbba_results::AgentResult;
use stgcs::Point4;

/// de Casteljau evaluation of a Bezier curve at u ∈ [0, 1].
pub fn bezier(cp: &[Point4], u: f64) -> Point4 {
    let mut pts = cp.to_vec();
    let n = pts.len();
    for r in 1..n {
        for i in 0..n - r {
            let next = pts[i + 1];
            for (x, y) in pts[i].iter_mut().zip(next) {
                *x = (1.0 - u) * *x + u * y;
            }
        }
    }
    pts.first().copied().unwrap_or([f64::NAN; 4])
}

/// One agent's committed trajectory, queryable by time.
#[derive(Debug, Clone)]
pub struct Trajectory {
    /// Agent id.
    pub agent: usize,
    /// Where it waits before its first curve.
    pub start: [f64; 3],
    /// Non-empty curves, in order.
    pub curves: Vec<Vec<Point4>>,
}

impl Trajectory {
    /// The trajectory of an agent result (all legs' curves, in order).
    pub fn from_result(r: &AgentResult, start: [f64; 3]) -> Trajectory {
        let curves = r
            .legs
            .iter()
            .flat_map(|l| l.control_points.iter().cloned())
            .filter(|c| !c.is_empty())
            .collect();
        Trajectory {
            agent: r.id,
            start,
            curves,
        }
    }

    /// Time of the first control point (0 when it never moves).
    pub fn t_begin(&self) -> f64 {
        self.curves.first().map_or(0.0, |c| c[0][3])
    }

    /// Time of the last control point (0 when it never moves).
    pub fn t_end(&self) -> f64 {
        self.curves
            .last()
            .and_then(|c| c.last())
            .map_or(0.0, |p| p[3])
    }

    /// Position at time `t` (waiting at the start before, hovering after).
    pub fn position_at(&self, t: f64) -> [f64; 3] {
        let Some(first) = self.curves.first() else {
            return self.start;
        };
        if t <= first[0][3] {
            return self.start;
        }
        // The first curve whose end time reaches t.
        let idx = self
            .curves
            .iter()
            .position(|c| c.last().is_some_and(|p| p[3] >= t));
        let Some(i) = idx else {
            let p = self
                .curves
                .last()
                .and_then(|c| c.last())
                .copied()
                .unwrap_or([0.0; 4]);
            return [p[0], p[1], p[2]];
        };
        let c = &self.curves[i];
        let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
        for _ in 0..50 {
            let mid = 0.5 * (lo + hi);
            if bezier(c, mid)[3] < t {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let p = bezier(c, 0.5 * (lo + hi));
        [p[0], p[1], p[2]]
    }

    /// Points along the curves for drawing: `per_curve` samples each.
    pub fn polyline(&self, per_curve: usize) -> Vec<Point4> {
        let n = per_curve.max(2);
        let mut out = Vec::new();
        for c in &self.curves {
            for k in 0..n {
                out.push(bezier(c, k as f64 / (n - 1) as f64));
            }
        }
        out
    }
}

/// The closest approach of two agents.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Separation {
    /// Smallest centre-to-centre distance over the samples (m).
    pub min_distance_m: f64,
    /// The two agent ids.
    pub agents: [usize; 2],
    /// When (s).
    pub time_s: f64,
    /// Sum of the two radii: below it the bodies overlap.
    pub required_m: f64,
    /// `min_distance_m >= required_m`.
    pub ok: bool,
    /// Sampling step used (s).
    pub step_s: f64,
}

/// Samples every pair of trajectories on a common time grid (step
/// `step_s`, plus both ends) over [0, latest end] and returns the closest
/// pair; `None` with fewer than two agents. `radius[i]` pairs with
/// `trajs[i]`.
pub fn min_separation(trajs: &[Trajectory], radius: &[f64], step_s: f64) -> Option<Separation> {
    if trajs.len() < 2 || step_s.is_nan() || step_s <= 0.0 {
        return None;
    }
    let t_end = trajs.iter().map(Trajectory::t_end).fold(0.0_f64, f64::max);
    let steps = ((t_end / step_s).ceil() as usize).max(1);
    let mut best: Option<Separation> = None;
    let mut positions = vec![[0.0; 3]; trajs.len()];
    for k in 0..=steps {
        let t = (k as f64 * step_s).min(t_end);
        for (p, tr) in positions.iter_mut().zip(trajs) {
            *p = tr.position_at(t);
        }
        for a in 0..trajs.len() {
            for b in a + 1..trajs.len() {
                let d = dist(&positions[a], &positions[b]);
                if best.as_ref().is_none_or(|s| d < s.min_distance_m) {
                    let required = radius.get(a).copied().unwrap_or(0.0)
                        + radius.get(b).copied().unwrap_or(0.0);
                    best = Some(Separation {
                        min_distance_m: d,
                        agents: [trajs[a].agent, trajs[b].agent],
                        time_s: t,
                        required_m: required,
                        ok: d >= required,
                        step_s,
                    });
                }
            }
        }
    }
    best
}

fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}
