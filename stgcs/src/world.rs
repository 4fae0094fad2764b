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
}
