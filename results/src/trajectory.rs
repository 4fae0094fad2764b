//! Committed trajectories as functions of time: one definition for the
//! report's checks and pictures and the viewer's replay and MCAP export.
//!
//! A trajectory is a chain of Bezier curves in (x, y, z, t). Within a curve
//! the time coordinate τ(u) is a Bezier polynomial with non-decreasing
//! control values (the planner's Δτ ≥ λε), so τ is monotone in u and the
//! position at a time t is found by bisection on u. Before its first curve
//! an agent waits at its start; after its last it hovers where it ended
//! (that is what a multirotor does, and a hovering agent is still in the
//! way of the others).

use crate::AgentResult;

/// de Casteljau evaluation of a Bezier curve at u ∈ [0, 1].
pub fn bezier(cp: &[[f64; 4]], u: f64) -> [f64; 4] {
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
    pub curves: Vec<Vec<[f64; 4]>>,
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
    pub fn polyline(&self, per_curve: usize) -> Vec<[f64; 4]> {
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

#[cfg(test)]
mod tests {
    use super::*;

    fn trajectory(curves: Vec<Vec<[f64; 4]>>) -> Trajectory {
        Trajectory {
            agent: 0,
            start: [0.0, 0.0, 1.0],
            curves,
        }
    }

    #[test]
    fn a_straight_curve_is_flown_at_its_speed() {
        // 10 m along x in 5 s, control points evenly spaced: constant speed.
        let t = trajectory(vec![vec![
            [0.0, 0.0, 1.0, 1.0],
            [5.0, 0.0, 1.0, 3.5],
            [10.0, 0.0, 1.0, 6.0],
        ]]);
        assert_eq!(t.position_at(0.5), [0.0, 0.0, 1.0]);
        let p = t.position_at(2.0);
        assert!((p[0] - 2.0).abs() < 1e-9, "{p:?}");
        assert_eq!(t.position_at(9.0), [10.0, 0.0, 1.0]);
        assert_eq!(t.polyline(3).len(), 3);
        assert_eq!((t.t_begin(), t.t_end()), (1.0, 6.0));
    }

    #[test]
    fn the_second_curve_takes_over_at_its_start() {
        let t = trajectory(vec![
            vec![[0.0, 0.0, 1.0, 0.0], [4.0, 0.0, 1.0, 4.0]],
            vec![[4.0, 0.0, 1.0, 4.0], [4.0, 4.0, 1.0, 8.0]],
        ]);
        let p = t.position_at(6.0);
        assert!(
            (p[0] - 4.0).abs() < 1e-9 && (p[1] - 2.0).abs() < 1e-9,
            "{p:?}"
        );
        assert_eq!(trajectory(vec![]).position_at(5.0), [0.0, 0.0, 1.0]);
    }
}
