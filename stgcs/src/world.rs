//! The world model for one agent radius: the flyable box shrunk by the
//! radius (the agent's body stays inside the world), static boxes and moving
//! boxes inflated by the radius, the horizon.

use scenario::Scenario;

/// An inflated moving box: lo + v τ ≤ s ≤ hi + v τ while start ≤ τ ≤ end.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct MovingBox {
    pub lo: [f64; 3],
    pub hi: [f64; 3],
    pub v: [f64; 3],
    pub start: f64,
    pub end: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub(crate) struct InflatedWorld {
    pub lo: [f64; 3],
    pub hi: [f64; 3],
    pub horizon: f64,
    /// Inflated static boxes, clipped to the shrunk world box (non-empty ones only).
    pub statics: Vec<([f64; 3], [f64; 3])>,
    /// Inflated moving boxes whose active interval meets [0, horizon].
    pub moving: Vec<MovingBox>,
}

impl InflatedWorld {
    pub fn new(s: &Scenario, radius: f64) -> InflatedWorld {
        let w = &s.world;
        let lo = [w.min[0] + radius, w.min[1] + radius, w.min[2] + radius];
        let hi = [w.max[0] - radius, w.max[1] - radius, w.max[2] - radius];
        let horizon = s.mission.horizon;
        let mut statics = Vec::new();
        for o in &w.obstacles {
            let mut a = [0.0; 3];
            let mut b = [0.0; 3];
            for k in 0..3 {
                a[k] = (o.min[k] - radius).max(lo[k]);
                b[k] = (o.max[k] + radius).min(hi[k]);
            }
            if (0..3).all(|k| a[k] < b[k]) {
                statics.push((a, b));
            }
        }
        let mut moving = Vec::new();
        for o in &w.moving_obstacles {
            let start = o.start.max(0.0);
            let end = o.end_time().min(horizon);
            if start > end {
                continue;
            }
            let mut a = o.min;
            let mut b = o.max;
            for k in 0..3 {
                a[k] -= radius;
                b[k] += radius;
            }
            moving.push(MovingBox {
                lo: a,
                hi: b,
                v: o.velocity,
                start,
                end,
            });
        }
        InflatedWorld {
            lo,
            hi,
            horizon,
            statics,
            moving,
        }
    }

    /// Whether flying straight at constant velocity from `s0` at `t0` to
    /// `s1` at `t1` (t1 > t0) stays in the world box and out of every
    /// inflated box (touching one is allowed, as the sets do). A moving
    /// box seen from the agent moves at v − u, so both cases are one
    /// interval test per axis.
    pub(crate) fn segment_free(&self, s0: [f64; 3], t0: f64, s1: [f64; 3], t1: f64) -> bool {
        let w = self;
        let inside = |p: &[f64; 3]| (0..3).all(|k| w.lo[k] <= p[k] && p[k] <= w.hi[k]);
        if !inside(&s0) || !inside(&s1) {
            return false;
        }
        // Whether c + d·λ lies strictly inside (lo, hi) on every axis for
        // some λ in (a, b).
        let meets = |c: [f64; 3], d: [f64; 3], lo: [f64; 3], hi: [f64; 3], a: f64, b: f64| {
            let (mut a, mut b) = (a, b);
            for k in 0..3 {
                if d[k] == 0.0 {
                    if !(lo[k] < c[k] && c[k] < hi[k]) {
                        return false;
                    }
                } else {
                    let (x, y) = ((lo[k] - c[k]) / d[k], (hi[k] - c[k]) / d[k]);
                    a = a.max(x.min(y));
                    b = b.min(x.max(y));
                }
            }
            a < b
        };
        let d: [f64; 3] = std::array::from_fn(|k| s1[k] - s0[k]);
        if (w.statics.iter()).any(|&(lo, hi)| meets(s0, d, lo, hi, 0.0, 1.0)) {
            return false;
        }
        // Position c + u τ against lo + v τ .. hi + v τ: c relative to the
        // box moving at v − u.
        let u: [f64; 3] = std::array::from_fn(|k| d[k] / (t1 - t0));
        let c: [f64; 3] = std::array::from_fn(|k| s0[k] - u[k] * t0);
        !w.moving.iter().any(|o| {
            let rel: [f64; 3] = std::array::from_fn(|k| u[k] - o.v[k]);
            meets(c, rel, o.lo, o.hi, t0.max(o.start), t1.min(o.end))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::{InflatedWorld, MovingBox};

    /// A 100 x 40 x 30 m world inflated by a 0.5 m radius: a building at
    /// x 40..50 (39.5..50.5 inflated) and a box at x 70..72 moving at
    /// -5 m/s along x from t = 0.
    fn world() -> InflatedWorld {
        InflatedWorld {
            lo: [0.5; 3],
            hi: [99.5, 39.5, 29.5],
            horizon: 20.0,
            statics: vec![([39.5, 9.5, 0.5], [50.5, 30.5, 20.5])],
            moving: vec![MovingBox {
                lo: [69.5, 14.5, 23.5],
                hi: [72.5, 25.5, 28.5],
                v: [-5.0, 0.0, 0.0],
                start: 0.0,
                end: 20.0,
            }],
        }
    }

    #[test]
    fn segments_are_checked_against_static_and_moving_boxes() {
        let g = world();
        // Through the building, over it, and ending on its inflated face
        // (touching is allowed).
        assert!(!g.segment_free([30.0, 20.0, 10.0], 0.0, [60.0, 20.0, 10.0], 3.0));
        assert!(g.segment_free([30.0, 20.0, 21.0], 0.0, [60.0, 20.0, 21.0], 3.0));
        assert!(g.segment_free([30.0, 20.0, 10.0], 0.0, [39.5, 20.0, 10.0], 1.0));
        // Out of the world box (shrunk by the radius).
        assert!(!g.segment_free([5.0, 20.0, 10.0], 0.0, [5.0, 20.0, 29.8], 1.0));
        // Head-on with the moving box at z = 26: at 10 m/s from x 55 the
        // agent meets it (x 69.5 - 5t .. 72.5 - 5t) near t = 1; flying the
        // same line 10 s later it is long past; hovering in its path at
        // x 60 it arrives at t ~ 1.9.
        assert!(!g.segment_free([55.0, 20.0, 26.0], 0.0, [75.0, 20.0, 26.0], 2.0));
        assert!(g.segment_free([55.0, 20.0, 26.0], 10.0, [75.0, 20.0, 26.0], 12.0));
        assert!(g.segment_free([60.0, 20.0, 26.0], 0.0, [60.0, 20.0, 26.0], 1.5));
        assert!(!g.segment_free([60.0, 20.0, 26.0], 0.0, [60.0, 20.0, 26.0], 2.0));
    }
}
