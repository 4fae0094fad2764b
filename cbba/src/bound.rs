//! Free-space lower bounds on the legs of a path, for exact bid pruning.
//!
//! Every leg a scorer plans flies at most `max_speed` (the planner's
//! per-segment speed limit makes the control polygon, hence the straight
//! chord, no longer than `max_speed` × flight time), leaves where the
//! previous task was met, after its service time, and meets its task inside
//! the task's window. Obstacles only make legs longer. From the exact
//! departure of the first leg, this gives for every later leg a lower bound
//! on its departure time, a set of possible departure points (the previous
//! task's track over the times it can be met) and, from those, a lower
//! bound on its straight-line length and arrival time.
//!
//! The planner's states are numerical solutions: positions and times are
//! only trusted to [`POS_SLACK`] and [`TIME_SLACK`] per leg, which keeps the
//! bound admissible at the cost of a negligible loss of tightness.

use nalgebra::Vector3;
use stgcs::{Departure, Target};

use crate::straight::intercept;

/// Distance (m) by which a planned leg's end points may miss the exact
/// task point (solver tolerance is orders of magnitude smaller).
pub(crate) const POS_SLACK: f64 = 1e-3;
/// Time (s) by which a planned leg may beat the speed limit or a window.
pub(crate) const TIME_SLACK: f64 = 1e-3;

/// Points p + v τ for τ ∈ [lo, hi] (hi may be +∞); v = 0 is one point.
#[derive(Debug, Clone, Copy)]
struct Track {
    p: Vector3<f64>,
    v: Vector3<f64>,
    lo: f64,
    hi: f64,
}

impl Track {
    fn point(p: [f64; 3]) -> Track {
        Track {
            p: Vector3::from(p),
            v: Vector3::zeros(),
            lo: 0.0,
            hi: 0.0,
        }
    }

    /// Where `t` can be met between `lo` and `hi`.
    fn of(t: &Target, lo: f64, hi: f64) -> Track {
        let v = Vector3::from(t.velocity);
        if v == Vector3::zeros() {
            return Track::point(t.position);
        }
        Track {
            p: Vector3::from(t.position),
            v,
            lo,
            hi,
        }
    }

    fn is_point(&self) -> bool {
        self.v == Vector3::zeros() || self.lo == self.hi
    }

    fn at(&self, tau: f64) -> Vector3<f64> {
        if self.v == Vector3::zeros() {
            self.p
        } else {
            self.p + self.v * tau
        }
    }
}

/// min over the track of ‖x − c‖.
fn point_track(c: &Vector3<f64>, t: &Track) -> f64 {
    if t.is_point() {
        return (t.at(t.lo) - c).norm();
    }
    // max/min, not clamp: no panic on an empty range (then τ = hi).
    let tau = (-(t.p - c).dot(&t.v) / t.v.norm_squared())
        .max(t.lo)
        .min(t.hi);
    (t.at(tau) - c).norm()
}

/// min over both tracks of ‖a(τa) − b(τb)‖.
fn track_track(a: &Track, b: &Track) -> f64 {
    if a.is_point() {
        return point_track(&a.at(a.lo), b);
    }
    if b.is_point() {
        return point_track(&b.at(b.lo), a);
    }
    // On the boundary of the (τa, τb) box: one end fixed.
    let mut best = point_track(&a.at(a.lo), b).min(point_track(&b.at(b.lo), a));
    if a.hi.is_finite() {
        best = best.min(point_track(&a.at(a.hi), b));
    }
    if b.hi.is_finite() {
        best = best.min(point_track(&b.at(b.hi), a));
    }
    // Inside: the stationary point of ‖d + A τa − B τb‖², if not parallel.
    let d = a.p - b.p;
    let (aa, ab, bb) = (a.v.dot(&a.v), a.v.dot(&b.v), b.v.dot(&b.v));
    let (ad, bd) = (a.v.dot(&d), b.v.dot(&d));
    let det = aa * bb - ab * ab;
    if det > 1e-12 * aa * bb {
        let ta = (ab * bd - bb * ad) / det;
        let tb = (aa * bd - ab * ad) / det;
        if (a.lo..=a.hi).contains(&ta) && (b.lo..=b.hi).contains(&tb) {
            best = best.min((a.at(ta) - b.at(tb)).norm());
        }
    }
    best
}

/// Lower bounds on the legs of a path, see the module docs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ChainBound {
    /// Σ over legs of a lower bound on each leg's straight length (m).
    pub dist: f64,
    /// Σ over legs of a lower bound on each leg's flight time (s).
    pub flight: f64,
    /// Lower bound on the arrival at the last task (s).
    pub last_arrival: f64,
    /// Service time of every task but the last (s): with the first
    /// departure, what turns `last_arrival` into a bound on Σ leg times.
    pub service: f64,
}

impl ChainBound {
    /// Lower bound on Σ leg durations (arrival − departure), waiting included.
    pub fn total_time(&self, from: &Departure) -> f64 {
        (self.last_arrival - from.time - self.service)
            .max(self.flight)
            .max(0.0)
    }
}

/// Bounds on the legs of `path` planned from `from` at speed ≤ `max_speed`,
/// each taking at least `min_leg_time`; `None` when no leg sequence can
/// meet every task in its window (the first leg: exactly when
/// [`intercept`] finds no meeting, which is when the scorers reject it).
pub(crate) fn chain_bound(
    from: &Departure,
    path: &[usize],
    targets: &[Target],
    durations: &[f64],
    max_speed: f64,
    min_leg_time: f64,
) -> Option<ChainBound> {
    let mut b = ChainBound {
        dist: 0.0,
        flight: 0.0,
        last_arrival: from.time,
        service: 0.0,
    };
    let mut dep = Track::point(from.position);
    let mut t_dep = from.time;
    for (i, &task) in path.iter().enumerate() {
        let tg = targets.get(task)?;
        let w1 = tg.window[1] + TIME_SLACK;
        let (d, arrive) = if i == 0 {
            let tau = intercept(from, tg, max_speed)?;
            let arrive = tau.max(t_dep + min_leg_time) - TIME_SLACK;
            if arrive > w1 {
                return None;
            }
            (point_track(&dep.p, &Track::of(tg, arrive, w1)), arrive)
        } else {
            let mut arrive = tg.window[0].max(t_dep + min_leg_time) - TIME_SLACK;
            let mut d = 0.0;
            // Each pass narrows the target's times, so the distance grows.
            for _ in 0..2 {
                d = track_track(&dep, &Track::of(tg, arrive, w1));
                let reach = t_dep + (d - POS_SLACK).max(0.0) / max_speed;
                arrive = arrive.max(reach - TIME_SLACK);
            }
            if arrive > w1 {
                return None;
            }
            (d, arrive)
        };
        let d = (d - POS_SLACK).max(0.0);
        b.dist += d;
        b.flight += (d / max_speed).max(min_leg_time - TIME_SLACK);
        b.last_arrival = arrive;
        if i > 0 {
            b.service += durations[path[i - 1]];
        }
        dep = Track::of(tg, arrive, w1);
        t_dep = arrive + durations[task];
    }
    Some(b)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn brute(a: &Track, b: &Track) -> f64 {
        let span = |t: &Track| {
            if t.is_point() {
                (t.lo, t.lo)
            } else {
                (t.lo, t.hi.min(t.lo + 50.0))
            }
        };
        let ((a0, a1), (b0, b1)) = (span(a), span(b));
        let n = 400;
        let mut best = f64::INFINITY;
        for i in 0..=n {
            let ta = a0 + (a1 - a0) * i as f64 / n as f64;
            for k in 0..=n {
                let tb = b0 + (b1 - b0) * k as f64 / n as f64;
                best = best.min((a.at(ta) - b.at(tb)).norm());
            }
        }
        best
    }

    /// Never above the sampled minimum (admissible), and close to it.
    #[test]
    fn track_distance_matches_sampling() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut r = |a: f64| rng.gen_range(-a..a);
        for n in 0..400 {
            let mut track = |still: bool| {
                let lo = r(10.0).abs();
                Track {
                    p: Vector3::new(r(100.0), r(100.0), r(20.0)),
                    v: if still {
                        Vector3::zeros()
                    } else {
                        Vector3::new(r(10.0), r(10.0), r(2.0))
                    },
                    lo,
                    hi: if n % 7 == 0 {
                        f64::INFINITY
                    } else {
                        lo + r(30.0).abs()
                    },
                }
            };
            let (a, b) = (track(n % 5 == 0), track(n % 3 == 0));
            let (exact, sampled) = (track_track(&a, &b), brute(&a, &b));
            assert!(exact <= sampled + 1e-9, "{exact} > sampled {sampled}");
            if a.hi.is_finite() && b.hi.is_finite() {
                assert!(exact >= sampled - 0.5, "{exact} far below {sampled}");
            }
        }
    }
}
