//! Independent check of a trajectory (own code path, parry3d shapes).
//!
//! Each Bezier curve is sampled densely (at least every 5 ms of its time
//! span, by de Casteljau). At every sample the agent's centre must keep
//! its radius from every static box and every moving box active at that
//! time (parry3d cuboid distances, tolerance 0.1 mm), stay in the world box
//! shrunk by the radius and inside [0, horizon]; the speed |ds/dτ| must
//! not exceed the agent's limit, time must not run backwards, consecutive
//! curves must join, and each visit's task must be at the trajectory's
//! position at the claimed time (moving tasks: p + v t), within its window.

use parry3d_f64::math::{Pose, Vector};
use parry3d_f64::query::PointQuery;
use parry3d_f64::shape::Cuboid;

use crate::{Point4, Target};

/// Geometric tolerance of every check (m, or s for times).
const TOL: f64 = 1e-4;

/// What the verifier found; `violations` says where, in words.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct VerifyReport {
    pub collision_free: bool,
    pub speed_ok: bool,
    pub in_bounds: bool,
    pub horizon_ok: bool,
    pub rendezvous_ok: bool,
    /// Smallest distance to any (uninflated) obstacle over the samples (m).
    pub min_clearance_m: f64,
    pub max_speed_seen: f64,
    pub violations: Vec<String>,
}

impl VerifyReport {
    pub fn ok(&self) -> bool {
        self.collision_free
            && self.speed_ok
            && self.in_bounds
            && self.horizon_ok
            && self.rendezvous_ok
    }
}

fn bezier(cp: &[Point4], u: f64) -> Point4 {
    let mut pts = cp.to_vec();
    let n = pts.len();
    for r in 1..n {
        for i in 0..n - r {
            let next = pts[i + 1];
            for (p, q) in pts[i].iter_mut().zip(next) {
                *p = (1.0 - u) * *p + u * q;
            }
        }
    }
    pts[0]
}

/// d/du of the curve.
fn bezier_deriv(cp: &[Point4], u: f64) -> Point4 {
    let d = cp.len() - 1;
    if d == 0 {
        return [0.0; 4];
    }
    let diff: Vec<Point4> = (0..d)
        .map(|i| {
            let mut p = [0.0; 4];
            for k in 0..4 {
                p[k] = d as f64 * (cp[i + 1][k] - cp[i][k]);
            }
            p
        })
        .collect();
    bezier(&diff, u)
}

fn cuboid(lo: [f64; 3], hi: [f64; 3]) -> (Cuboid, Pose) {
    let half = Vector::new(
        0.5 * (hi[0] - lo[0]),
        0.5 * (hi[1] - lo[1]),
        0.5 * (hi[2] - lo[2]),
    );
    let pose = Pose::translation(
        0.5 * (hi[0] + lo[0]),
        0.5 * (hi[1] + lo[1]),
        0.5 * (hi[2] + lo[2]),
    );
    (Cuboid::new(half), pose)
}

/// `curves`: the agent's whole committed trajectory (consecutive Bezier
/// curves of (x, y, z, t) control points); `visits`: each task to be met
/// and the claimed time.
pub fn verify_trajectory(
    scenario: &scenario::Scenario,
    agent: usize,
    curves: &[Vec<Point4>],
    visits: &[(Target, f64)],
) -> VerifyReport {
    let mut rep = VerifyReport {
        collision_free: true,
        speed_ok: true,
        in_bounds: true,
        horizon_ok: true,
        rendezvous_ok: true,
        min_clearance_m: f64::INFINITY,
        max_speed_seen: 0.0,
        violations: Vec::new(),
    };
    let Some(a) = scenario.agents.get(agent) else {
        rep.in_bounds = false;
        rep.violations
            .push(format!("agent id {agent} is not in the scenario"));
        return rep;
    };
    let (r, vmax) = (a.radius, a.max_speed);
    let horizon = scenario.mission.horizon;
    let statics: Vec<(String, Cuboid, Pose)> = scenario
        .world
        .obstacles
        .iter()
        .map(|o| {
            let (c, p) = cuboid(o.min, o.max);
            (o.name.clone(), c, p)
        })
        .collect();
    let first_hit = |rep: &mut VerifyReport, msg: String| {
        if rep.violations.len() < 50 {
            rep.violations.push(msg);
        }
    };
    for (ci, cp) in curves.iter().enumerate() {
        if cp.is_empty() || cp.iter().flatten().any(|v| !v.is_finite()) {
            rep.speed_ok = false;
            first_hit(
                &mut rep,
                format!("curve {ci}: empty or non-finite control points"),
            );
            continue;
        }
        if ci > 0 {
            if let Some(prev) = curves[ci - 1].last() {
                let gap = (0..4)
                    .map(|k| (prev[k] - cp[0][k]).abs())
                    .fold(0.0, f64::max);
                if gap > TOL {
                    rep.speed_ok = false;
                    first_hit(
                        &mut rep,
                        format!(
                            "curve {ci} does not start where curve {} ends (gap {gap:.3e})",
                            ci - 1
                        ),
                    );
                }
            }
        }
        let dur = (cp[cp.len() - 1][3] - cp[0][3]).abs();
        let n = ((dur / 0.005).ceil() as usize).clamp(64, 200_000);
        for j in 0..=n {
            let u = j as f64 / n as f64;
            let x = bezier(cp, u);
            let t = x[3];
            let s = Vector::new(x[0], x[1], x[2]);
            if t < -TOL || t > horizon + TOL {
                rep.horizon_ok = false;
                first_hit(
                    &mut rep,
                    format!("curve {ci}: t = {t:.4} outside [0, {horizon}]"),
                );
            }
            for k in 0..3 {
                if x[k] < scenario.world.min[k] + r - TOL || x[k] > scenario.world.max[k] - r + TOL
                {
                    rep.in_bounds = false;
                    first_hit(
                        &mut rep,
                        format!(
                            "curve {ci}: {:?} at t = {t:.4} leaves the world box (radius {r})",
                            &x[..3]
                        ),
                    );
                }
            }
            for (name, c, p) in &statics {
                let d = c.distance_to_point(p, s, true);
                rep.min_clearance_m = rep.min_clearance_m.min(d);
                if d < r - TOL {
                    rep.collision_free = false;
                    first_hit(&mut rep, format!("curve {ci}: {:?} at t = {t:.4} is {d:.4} m from \"{name}\" (radius {r})", &x[..3]));
                }
            }
            for o in &scenario.world.moving_obstacles {
                if let Some((lo, hi)) = o.box_at(t) {
                    let (c, p) = cuboid(lo, hi);
                    let d = c.distance_to_point(&p, s, true);
                    rep.min_clearance_m = rep.min_clearance_m.min(d);
                    if d < r - TOL {
                        rep.collision_free = false;
                        first_hit(
                            &mut rep,
                            format!("curve {ci}: {:?} at t = {t:.4} is {d:.4} m from moving \"{}\" (radius {r})", &x[..3], o.name),
                        );
                    }
                }
            }
            let dx = bezier_deriv(cp, u);
            let ds = (dx[0] * dx[0] + dx[1] * dx[1] + dx[2] * dx[2]).sqrt();
            if dx[3] < -1e-9 {
                rep.speed_ok = false;
                first_hit(
                    &mut rep,
                    format!("curve {ci}: time runs backwards at t = {t:.4}"),
                );
            } else if ds > 1e-9 {
                let speed = if dx[3] > 0.0 {
                    ds / dx[3]
                } else {
                    f64::INFINITY
                };
                rep.max_speed_seen = rep.max_speed_seen.max(speed);
                if speed > vmax * (1.0 + 1e-6) + 1e-6 {
                    rep.speed_ok = false;
                    first_hit(
                        &mut rep,
                        format!("curve {ci}: speed {speed:.4} m/s at t = {t:.4} exceeds {vmax}"),
                    );
                }
            }
        }
    }
    for (vi, (target, t)) in visits.iter().enumerate() {
        if *t < target.window[0] - TOL || *t > target.window[1] + TOL {
            rep.rendezvous_ok = false;
            first_hit(
                &mut rep,
                format!(
                    "visit {vi}: claimed time {t} outside the window {:?}",
                    target.window
                ),
            );
        }
        match position_at_time(curves, *t) {
            None => {
                rep.rendezvous_ok = false;
                first_hit(
                    &mut rep,
                    format!("visit {vi}: the trajectory does not cover t = {t}"),
                );
            }
            Some(s) => {
                let q = target.position_at(*t);
                let err =
                    ((s[0] - q[0]).powi(2) + (s[1] - q[1]).powi(2) + (s[2] - q[2]).powi(2)).sqrt();
                if err > 1e-3 {
                    rep.rendezvous_ok = false;
                    first_hit(
                        &mut rep,
                        format!(
                            "visit {vi}: at t = {t} the agent is {err:.4} m from the task at {q:?}"
                        ),
                    );
                }
            }
        }
    }
    rep
}

/// The trajectory's position at time `t` (τ is monotone along each curve).
fn position_at_time(curves: &[Vec<Point4>], t: f64) -> Option<[f64; 3]> {
    for cp in curves {
        let (Some(first), Some(last)) = (cp.first(), cp.last()) else {
            continue;
        };
        if t < first[3] - TOL || t > last[3] + TOL {
            continue;
        }
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..80 {
            let m = 0.5 * (lo + hi);
            if bezier(cp, m)[3] < t {
                lo = m;
            } else {
                hi = m;
            }
        }
        let x = bezier(cp, 0.5 * (lo + hi));
        return Some([x[0], x[1], x[2]]);
    }
    None
}
