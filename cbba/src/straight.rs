//! The straight-line scorer: the "Euclidean bids" baseline.
//!
//! A leg flies the straight segment to the task at full speed, ignoring
//! obstacles: cost = w_time · d / v_max + w_distance · d, independent of the
//! departure time (waiting for a window to open is free). A moving task
//! p(t) = p₀ + v t is met at the earliest τ in its window with
//! ‖p(τ) − a‖ ≤ v_max (τ − t₀), waiting allowed; none ⇒ infeasible.

use stgcs::{Departure, Target};

use crate::bound::chain_bound;
use crate::scorer::{agent_of, Leg, Scorer, ScorerStats};
use crate::{CbbaError, Result};

/// Earliest time τ ≥ `from.time`, inside `target.window`, at which an agent
/// leaving `from` at speed ≤ `max_speed` can be where the task is, or `None`.
///
/// With q = p₀ + v t₀ − a and u = τ − t₀, the condition ‖q + v u‖ ≤ v_max u
/// is the quadratic (‖v‖² − v_max²) u² + 2 (q·v) u + ‖q‖² ≤ 0.
pub fn intercept(from: &Departure, target: &Target, max_speed: f64) -> Option<f64> {
    let (t0, a) = (from.time, from.position);
    let (w0, w1) = (target.window[0], target.window[1]);
    let q: [f64; 3] = std::array::from_fn(|k| target.position[k] + target.velocity[k] * t0 - a[k]);
    let v = target.velocity;
    let dot = |x: &[f64; 3], y: &[f64; 3]| x[0] * y[0] + x[1] * y[1] + x[2] * y[2];
    let qa = dot(&v, &v) - max_speed * max_speed;
    let qb = 2.0 * dot(&q, &v);
    let qc = dot(&q, &q);
    let f = |u: f64| (qa * u + qb) * u + qc;
    let u_lo = (w0 - t0).max(0.0);
    let u_hi = w1 - t0;
    // Also rejects NaN.
    if u_hi.is_nan() || u_hi < u_lo {
        return None;
    }
    let u = if f(u_lo) <= 0.0 {
        u_lo
    } else if qa == 0.0 {
        if qb < 0.0 {
            -qc / qb
        } else {
            return None;
        }
    } else {
        let disc = qb * qb - 4.0 * qa * qc;
        if disc < 0.0 {
            return None;
        }
        // Numerically stable roots.
        let h = -0.5 * (qb + qb.signum() * disc.sqrt());
        let h = if qb == 0.0 { -0.5 * disc.sqrt() } else { h };
        let (r1, r2) = if h == 0.0 {
            (0.0, 0.0)
        } else {
            let (x, y) = (h / qa, qc / h);
            (x.min(y), x.max(y))
        };
        if qa < 0.0 {
            // Feasible for u ≥ r2 (and u ≤ r1 ≤ 0): f(u_lo) > 0 puts u_lo below r2.
            r2.max(u_lo)
        } else if u_lo < r1 {
            // Task faster than the agent: feasible only on [r1, r2].
            r1
        } else {
            return None;
        }
    };
    (u <= u_hi).then_some(t0 + u)
}

/// Straight-line legs at full speed (no obstacles, no cache: every leg is
/// computed, and counted as a solve).
#[derive(Debug, Clone)]
pub struct StraightLineScorer {
    start: Departure,
    max_speed: f64,
    weights: scenario::Weights,
    targets: Vec<Target>,
    durations: Vec<f64>,
    stats: ScorerStats,
}

impl StraightLineScorer {
    /// `max_speed` > 0 and weights by [`scenario::Weights::validate`].
    pub fn new(
        start: [f64; 3],
        max_speed: f64,
        weights: scenario::Weights,
        tasks: &[scenario::Task],
    ) -> Result<StraightLineScorer> {
        if !(max_speed.is_finite() && max_speed > 0.0) {
            return Err(CbbaError::Settings(format!(
                "max_speed must be finite and > 0, got {max_speed}"
            )));
        }
        // The planner's rule: time may weigh 0 outside a scenario.
        weights
            .validate(false)
            .map_err(|e| CbbaError::Settings(e.to_string()))?;
        Ok(StraightLineScorer {
            start: Departure {
                position: start,
                time: 0.0,
            },
            max_speed,
            weights,
            targets: tasks.iter().map(Target::from_task).collect(),
            durations: tasks.iter().map(|t| t.duration).collect(),
            stats: ScorerStats::default(),
        })
    }

    /// Agent `agent`'s start and speed, the planner's weights, the tasks.
    pub fn from_scenario(s: &scenario::Scenario, agent: usize) -> Result<StraightLineScorer> {
        let a = agent_of(s, agent)?;
        Self::new(a.start, a.max_speed, s.planner.weights, &s.tasks)
    }
}

impl Scorer for StraightLineScorer {
    fn start(&self) -> Departure {
        self.start
    }

    fn n_tasks(&self) -> usize {
        self.targets.len()
    }

    fn leg(&mut self, from: &Departure, task: usize) -> Option<Leg> {
        self.stats.solves += 1;
        let target = &self.targets[task];
        let tau = intercept(from, target, self.max_speed)?;
        let meet: [f64; 3] = std::array::from_fn(|k| target.position[k] + target.velocity[k] * tau);
        let d = (0..3)
            .map(|k| (meet[k] - from.position[k]).powi(2))
            .sum::<f64>()
            .sqrt();
        let cost = self.weights.time * d / self.max_speed + self.weights.distance * d;
        Some(Leg {
            task,
            departure: *from,
            cost,
            arrival_time: tau,
            next: Departure {
                position: meet,
                time: tau + self.durations[task],
            },
        })
    }

    fn stats(&self) -> ScorerStats {
        self.stats
    }

    /// Each leg is at least as long as the free-space distance bound, and
    /// its cost is (w_time / v_max + w_distance) × its length.
    fn cost_lower_bound(&self, from: &Departure, path: &[usize]) -> Option<f64> {
        let b = chain_bound(
            from,
            path,
            &self.targets,
            &self.durations,
            self.max_speed,
            0.0,
        )?;
        Some((self.weights.time / self.max_speed + self.weights.distance) * b.dist)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn dep(p: [f64; 3], t: f64) -> Departure {
        Departure {
            position: p,
            time: t,
        }
    }

    #[test]
    fn static_task_is_distance_over_speed_and_waits_for_window() {
        let tg = Target {
            position: [30.0, 40.0, 0.0],
            velocity: [0.0; 3],
            window: [0.0, 100.0],
        };
        assert_eq!(intercept(&dep([0.0; 3], 1.0), &tg, 10.0), Some(6.0));
        let late = Target {
            window: [20.0, 100.0],
            ..tg
        };
        assert_eq!(intercept(&dep([0.0; 3], 1.0), &late, 10.0), Some(20.0));
        let closed = Target {
            window: [0.0, 5.0],
            ..tg
        };
        assert_eq!(intercept(&dep([0.0; 3], 1.0), &closed, 10.0), None);
        let past = Target {
            window: [0.0, 0.5],
            ..tg
        };
        assert_eq!(intercept(&dep([0.0; 3], 1.0), &past, 10.0), None);
    }

    #[test]
    fn head_on_and_chasing() {
        // Task at x = 100 coming at 5 m/s, agent at 0 with 10 m/s: meet at t = 100/15.
        let tg = Target {
            position: [100.0, 0.0, 0.0],
            velocity: [-5.0, 0.0, 0.0],
            window: [0.0, 100.0],
        };
        let t = intercept(&dep([0.0; 3], 0.0), &tg, 10.0).unwrap();
        assert!((t - 100.0 / 15.0).abs() < 1e-12);
        // Running away at 5: 100 / 5 = 20 s.
        let away = Target {
            velocity: [5.0, 0.0, 0.0],
            ..tg
        };
        let t = intercept(&dep([0.0; 3], 0.0), &away, 10.0).unwrap();
        assert!((t - 20.0).abs() < 1e-12);
        // Running away faster than the agent: never.
        let fast = Target {
            velocity: [15.0, 0.0, 0.0],
            ..tg
        };
        assert_eq!(intercept(&dep([0.0; 3], 0.0), &fast, 10.0), None);
        // Same speed, running away: never (qa = 0, qb > 0).
        let same = Target {
            velocity: [10.0, 0.0, 0.0],
            ..tg
        };
        assert_eq!(intercept(&dep([0.0; 3], 0.0), &same, 10.0), None);
        // Same speed, coming closer: meet half way at t = 5.
        let toward = Target {
            velocity: [-10.0, 0.0, 0.0],
            ..tg
        };
        let t = intercept(&dep([0.0; 3], 0.0), &toward, 10.0).unwrap();
        assert!((t - 5.0).abs() < 1e-12);
        // Faster task passing by: feasible only in a time interval [r1, r2].
        let pass = Target {
            position: [-50.0, 10.0, 0.0],
            velocity: [20.0, 0.0, 0.0],
            window: [0.0, 100.0],
        };
        let t = intercept(&dep([0.0; 3], 0.0), &pass, 10.0).unwrap();
        let p = [-50.0 + 20.0 * t, 10.0, 0.0f64];
        assert!(((p[0] * p[0] + p[1] * p[1]).sqrt() - 10.0 * t).abs() < 1e-9);
        // ...and too late once the window opens after it passed.
        let gone = Target {
            window: [10.0, 100.0],
            ..pass
        };
        assert_eq!(intercept(&dep([0.0; 3], 0.0), &gone, 10.0), None);
    }

    /// Against brute force: the earliest feasible time on a fine grid.
    #[test]
    fn matches_brute_force_on_random_instances() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for _ in 0..300 {
            let r = |rng: &mut rand_chacha::ChaCha8Rng, a: f64| rng.gen_range(-a..a);
            let tg = Target {
                position: [r(&mut rng, 100.0), r(&mut rng, 100.0), r(&mut rng, 10.0)],
                velocity: [r(&mut rng, 15.0), r(&mut rng, 15.0), 0.0],
                window: {
                    let a = rng.gen_range(0.0..10.0);
                    [a, a + rng.gen_range(0.0..30.0)]
                },
            };
            let from = dep(
                [r(&mut rng, 50.0), r(&mut rng, 50.0), 0.0],
                rng.gen_range(0.0..5.0),
            );
            let vmax = 10.0;
            let ok = |t: f64| {
                let p: [f64; 3] =
                    std::array::from_fn(|k| tg.position[k] + tg.velocity[k] * t - from.position[k]);
                (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt() <= vmax * (t - from.time) + 1e-9
            };
            let lo = tg.window[0].max(from.time);
            let step = 1e-3;
            let mut brute = None;
            let mut t = lo;
            while t <= tg.window[1] {
                if ok(t) {
                    brute = Some(t);
                    break;
                }
                t += step;
            }
            if ok(tg.window[1]) && brute.is_none() && tg.window[1] >= lo {
                brute = Some(tg.window[1]);
            }
            match (intercept(&from, &tg, vmax), brute) {
                (Some(a), Some(b)) => {
                    assert!(ok(a), "claimed time infeasible");
                    assert!(a <= b + 1e-9 && a >= b - step - 1e-9, "{a} vs brute {b}");
                }
                (None, None) => {}
                (a, b) => panic!("intercept {a:?} but brute force {b:?} for {tg:?} from {from:?}"),
            }
        }
    }

    #[test]
    fn leg_cost_and_chaining() {
        let task = scenario::Task {
            name: "a".into(),
            position: [30.0, 40.0, 0.0],
            velocity: [0.0; 3],
            window: Some([0.0, 60.0]),
            reward: 10.0,
            duration: 2.0,
        };
        let w = scenario::Weights {
            time: 1.0,
            distance: 0.5,
            smooth: 0.0,
        };
        let mut s = StraightLineScorer::new([0.0; 3], 10.0, w, &[task]).unwrap();
        let leg = s.leg(&s.start(), 0).unwrap();
        assert_eq!(leg.cost, 50.0 / 10.0 + 0.5 * 50.0);
        assert_eq!(leg.arrival_time, 5.0);
        assert_eq!(leg.next, dep([30.0, 40.0, 0.0], 7.0));
        assert_eq!(s.stats().solves, 1);
        assert!(StraightLineScorer::new([0.0; 3], 0.0, w, &[]).is_err());
    }
}
