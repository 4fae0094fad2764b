//! Committed trajectories as functions of time, in Rust, for the MCAP
//! export's fixed-rate samples (the page evaluates the same curves in JS).
//!
//! Each curve is a Bezier curve in (x, y, z, t) whose time coordinate is
//! monotone in the curve parameter (the planner keeps Δτ > 0 between
//! control points), so the position at a time is found by bisection on the
//! parameter. Before its first curve an agent waits at its start; after its
//! last it hovers where it ended, as `report`'s `Trajectory` and the page
//! have it.

use cbba_results::AgentResult;

/// Bisection steps on the curve parameter: 2⁻⁶⁰ is far below a nanosecond
/// on any curve of a mission.
const BISECTIONS: usize = 60;

/// One agent's committed trajectory, queryable by time.
#[derive(Debug, Clone)]
pub(crate) struct Track {
    /// Where it waits before its first curve (and stays without a run).
    start: [f64; 3],
    /// Its legs' non-empty curves, in order (so in time).
    curves: Vec<Vec<[f64; 4]>>,
}

impl Track {
    /// The track of an agent starting at `start` with `run`'s legs, if any.
    pub(crate) fn new(start: [f64; 3], run: Option<&AgentResult>) -> Track {
        let curves = run
            .into_iter()
            .flat_map(|r| &r.legs)
            .flat_map(|l| l.control_points.iter())
            .filter(|c| !c.is_empty())
            .cloned()
            .collect();
        Track { start, curves }
    }

    /// Position at mission time `t`.
    pub(crate) fn at(&self, t: f64) -> [f64; 3] {
        let (Some(first), Some(last)) = (self.curves.first(), self.curves.last()) else {
            return self.start;
        };
        if t <= first[0][3] {
            return self.start;
        }
        // Curves follow each other in time: the first one ending at or after t.
        let i = self.curves.partition_point(|c| c[c.len() - 1][3] < t);
        let Some(curve) = self.curves.get(i) else {
            let end = last[last.len() - 1];
            return [end[0], end[1], end[2]];
        };
        let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
        for _ in 0..BISECTIONS {
            let u = 0.5 * (lo + hi);
            if point_on(curve, u)[3] < t {
                lo = u;
            } else {
                hi = u;
            }
        }
        let p = point_on(curve, 0.5 * (lo + hi));
        [p[0], p[1], p[2]]
    }

    /// `per_curve` points along every curve (ends included), for drawing.
    pub(crate) fn points(&self, per_curve: usize) -> Vec<[f64; 3]> {
        let n = per_curve.max(2);
        self.curves
            .iter()
            .flat_map(|c| (0..n).map(move |k| point_on(c, k as f64 / (n - 1) as f64)))
            .map(|p| [p[0], p[1], p[2]])
            .collect()
    }
}

/// The point of Bezier curve `control` at parameter `u` ∈ [0, 1] (de
/// Casteljau: repeated linear interpolation, numerically stable).
fn point_on(control: &[[f64; 4]], u: f64) -> [f64; 4] {
    let mut p = control.to_vec();
    for level in (1..p.len()).rev() {
        for i in 0..level {
            let next = p[i + 1];
            for (x, y) in p[i].iter_mut().zip(next) {
                *x += u * (y - *x);
            }
        }
    }
    p[0]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn track(curves: Vec<Vec<[f64; 4]>>) -> Track {
        Track {
            start: [0.0, 0.0, 1.0],
            curves,
        }
    }

    #[test]
    fn a_straight_curve_is_flown_at_its_speed() {
        // 10 m along x in 5 s, control points evenly spaced: constant speed.
        let t = track(vec![vec![
            [0.0, 0.0, 1.0, 1.0],
            [5.0, 0.0, 1.0, 3.5],
            [10.0, 0.0, 1.0, 6.0],
        ]]);
        assert_eq!(t.at(0.5), [0.0, 0.0, 1.0]);
        let p = t.at(2.0);
        assert!((p[0] - 2.0).abs() < 1e-9, "{p:?}");
        assert_eq!(t.at(9.0), [10.0, 0.0, 1.0]);
        assert_eq!(t.points(3).len(), 3);
    }

    #[test]
    fn the_second_curve_takes_over_at_its_start() {
        let t = track(vec![
            vec![[0.0, 0.0, 1.0, 0.0], [4.0, 0.0, 1.0, 4.0]],
            vec![[4.0, 0.0, 1.0, 4.0], [4.0, 4.0, 1.0, 8.0]],
        ]);
        let p = t.at(6.0);
        assert!(
            (p[0] - 4.0).abs() < 1e-9 && (p[1] - 2.0).abs() < 1e-9,
            "{p:?}"
        );
        assert_eq!(Track::new([1.0, 2.0, 3.0], None).at(5.0), [1.0, 2.0, 3.0]);
    }
}
