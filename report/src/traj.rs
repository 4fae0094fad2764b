//! Committed trajectories as functions of time ([`cbba_results::Trajectory`]),
//! and the inter-agent minimum separation.
//!
//! A hovering agent is still in the way of the others: separation is
//! sampled from the first start to the last end of any trajectory.

pub use cbba_results::{bezier, Trajectory};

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
