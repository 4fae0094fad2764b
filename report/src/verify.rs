//! Re-verifying one agent's committed trajectory: the planner's verifier
//! ([`stgcs::verify::verify_trajectory`]: obstacles, speed, bounds, horizon,
//! tasks met at their times) plus checks of the result file itself (legs
//! match the path and the arrivals, each commit equals its bid, the
//! trajectory starts at the agent's start).

use cbba_results::{AgentResult, LegResult};
use scenario::Scenario;
use stgcs::verify::{verify_trajectory, VerifyReport};
use stgcs::{Point4, Target};

/// Tolerance on times (s) when comparing arrivals.
const TIME_TOL: f64 = 1e-6;
/// Tolerance on the trajectory's first point vs the agent's start (m, s).
const START_TOL: f64 = 1e-3;
/// Violations kept per agent in the summary.
const MAX_VIOLATIONS: usize = 8;

/// The checks a trajectory passes or fails. For the whole run each flag
/// holds iff it holds on every trajectory, the clearance is the smallest
/// and the speed the highest.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TrajectoryChecks {
    /// Clear of every static and moving obstacle.
    pub collision_free: bool,
    /// Never above the agent's speed limit.
    pub speed_ok: bool,
    /// Inside the world's bounds.
    pub in_bounds: bool,
    /// Within the mission's horizon.
    pub horizon_ok: bool,
    /// At every task of its path at the committed time.
    pub rendezvous_ok: bool,
    /// Starts at the agent's start.
    pub start_ok: bool,
    /// Every committed arrival equals the arrival its bid was computed with
    /// (with `planner.bids = "straight-line"` not required: the bids are
    /// straight-line estimates and the flown arrivals differ; see
    /// `max_bid_gap_s`).
    pub bids_match: bool,
    /// Largest |committed arrival - bid arrival| over the legs (s).
    #[serde(default)]
    pub max_bid_gap_s: f64,
    /// The legs match the path and the arrivals and end at known tasks.
    pub legs_consistent: bool,
    /// Smallest obstacle clearance (m); `None` without obstacles.
    pub min_clearance_m: Option<f64>,
    /// Highest speed sampled (m/s).
    pub max_speed_seen: f64,
}

impl TrajectoryChecks {
    /// Before any trajectory: every check holds until one fails it.
    fn all_pass() -> TrajectoryChecks {
        TrajectoryChecks {
            collision_free: true,
            speed_ok: true,
            in_bounds: true,
            horizon_ok: true,
            rendezvous_ok: true,
            start_ok: true,
            bids_match: true,
            max_bid_gap_s: 0.0,
            legs_consistent: true,
            min_clearance_m: None,
            max_speed_seen: 0.0,
        }
    }

    /// Both these and `other`'s trajectories.
    fn and(&mut self, other: &TrajectoryChecks) {
        self.collision_free &= other.collision_free;
        self.speed_ok &= other.speed_ok;
        self.in_bounds &= other.in_bounds;
        self.horizon_ok &= other.horizon_ok;
        self.rendezvous_ok &= other.rendezvous_ok;
        self.start_ok &= other.start_ok;
        self.bids_match &= other.bids_match;
        self.max_bid_gap_s = self.max_bid_gap_s.max(other.max_bid_gap_s);
        self.legs_consistent &= other.legs_consistent;
        self.max_speed_seen = self.max_speed_seen.max(other.max_speed_seen);
        if let Some(c) = other.min_clearance_m {
            self.min_clearance_m = Some(self.min_clearance_m.map_or(c, |m| m.min(c)));
        }
    }
}

/// One trajectory's verification, as kept in the summary.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AgentVerification {
    /// The verifier ran and every check passed.
    pub ok: bool,
    /// Flattened: the JSON keeps `collision_free`, `speed_ok`, ... here.
    #[serde(flatten)]
    pub checks: TrajectoryChecks,
    /// The first few violations, in words.
    pub violations: Vec<String>,
}

/// Verification of all committed trajectories together.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Verification {
    /// Every verified trajectory is ok, and the agents are separated
    /// (unless `planner.deconflict = false`, which measures separation
    /// without requiring it).
    pub ok: bool,
    /// No two present agents closer than r_i + r_j +
    /// `planner.separation_margin` at any instant up to the horizon
    /// (`crate::check_separation`); measured whether required or not.
    #[serde(default = "yes")]
    pub separated: bool,
    /// The smallest clearance over every pair and instant: distance minus
    /// requirement (m), negative when too close; `None` with fewer than
    /// two agents. `separation` in the summary names the pair.
    #[serde(default)]
    pub min_separation_m: Option<f64>,
    /// Over every trajectory, flattened like [`AgentVerification::checks`].
    #[serde(flatten)]
    pub checks: TrajectoryChecks,
    /// Trajectories checked (survivors with at least one leg).
    pub trajectories: usize,
}

impl Verification {
    /// Before any trajectory: every check holds until one fails it.
    pub(crate) fn none_yet() -> Verification {
        Verification {
            ok: true,
            separated: true,
            min_separation_m: None,
            checks: TrajectoryChecks::all_pass(),
            trajectories: 0,
        }
    }

    /// Adds one trajectory's verification to the total.
    pub(crate) fn include(&mut self, v: &AgentVerification) {
        self.trajectories += 1;
        self.ok &= v.ok;
        self.checks.and(&v.checks);
    }
}

fn yes() -> bool {
    true
}

/// What the result file says of itself, checked before the verifier runs.
struct FileChecks {
    /// The legs match the path and the arrivals and end at known tasks.
    legs_consistent: bool,
    /// Every committed arrival equals the arrival its bid was computed with.
    bids_match: bool,
    /// Largest |committed - bid arrival| (s).
    max_bid_gap_s: f64,
    /// The trajectory starts at the agent's start (or there is no path).
    start_ok: bool,
    /// What failed, in words, in the order found.
    violations: Vec<String>,
}

/// Verifies one survivor's committed trajectory.
pub fn verify_agent(scenario: &Scenario, r: &AgentResult) -> AgentVerification {
    let mut checks = FileChecks {
        legs_consistent: r.legs.len() == r.path.len(),
        bids_match: true,
        max_bid_gap_s: 0.0,
        start_ok: true,
        violations: Vec::new(),
    };
    if !checks.legs_consistent {
        checks.violations.push(format!(
            "{} legs for a path of {} tasks",
            r.legs.len(),
            r.path.len()
        ));
    }
    let visits: Vec<(Target, f64)> = (r.legs.iter().enumerate())
        .filter_map(|(i, leg)| check_leg(scenario, r, i, leg, &mut checks))
        .collect();
    let curves: Vec<Vec<Point4>> = (r.legs.iter())
        .flat_map(|l| l.control_points.iter().cloned())
        .collect();
    checks.start_ok = starts_at_start(scenario, r, &curves, &mut checks.violations);
    if curves
        .iter()
        .any(|c| c.is_empty() || c.iter().any(|p| p.iter().any(|x| !x.is_finite())))
    {
        checks
            .violations
            .push("empty curve or non-finite control point".into());
        checks.legs_consistent = false;
        return finish(None, checks);
    }
    let rep = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        verify_trajectory(scenario, r.id, &curves, &visits)
    }));
    if rep.is_err() {
        (checks.violations).push("the verifier panicked (stgcs::verify not available?)".into());
    }
    finish(rep.ok(), checks)
}

/// Leg `i` against the path, the arrivals and its bid; the task it visits
/// and when, for the verifier (`None` for an unknown task).
fn check_leg(
    scenario: &Scenario,
    r: &AgentResult,
    i: usize,
    leg: &LegResult,
    checks: &mut FileChecks,
) -> Option<(Target, f64)> {
    if r.path.get(i) != Some(&leg.task) {
        checks.legs_consistent = false;
        checks.violations.push(format!(
            "leg {i} goes to `{}`, path says {:?}",
            leg.task,
            r.path.get(i)
        ));
    }
    if r.arrivals
        .get(i)
        .is_none_or(|&a| (a - leg.arrival).abs() > TIME_TOL)
    {
        checks.legs_consistent = false;
        checks.violations.push(format!(
            "leg {i} arrives at {:.6} s, arrivals say {:?}",
            leg.arrival,
            r.arrivals.get(i)
        ));
    }
    let gap = (leg.arrival - leg.bid_arrival).abs();
    checks.max_bid_gap_s = checks.max_bid_gap_s.max(gap);
    // Straight-line bids are estimates: the flown arrival may differ
    // (reported, not required; issue 27's baseline).
    let bids_commit = scenario.planner.bids != scenario::Bids::StraightLine;
    if gap > TIME_TOL && bids_commit {
        checks.bids_match = false;
        checks.violations.push(format!(
            "leg {i} (`{}`): committed arrival {:.6} s, bid with {:.6} s",
            leg.task, leg.arrival, leg.bid_arrival
        ));
    }
    let Some(j) = scenario.task_index(&leg.task) else {
        checks.legs_consistent = false;
        (checks.violations).push(format!("leg {i}: unknown task `{}`", leg.task));
        return None;
    };
    Some((Target::from_task(&scenario.tasks[j]), leg.arrival))
}

/// The first control point is the agent's start, at a time not before 0;
/// with no control points, only an empty path passes.
fn starts_at_start(
    scenario: &Scenario,
    r: &AgentResult,
    curves: &[Vec<Point4>],
    violations: &mut Vec<String>,
) -> bool {
    let start = scenario.agents[r.id].start;
    let Some(p) = curves.first().and_then(|c| c.first()) else {
        if !r.path.is_empty() {
            violations.push("a path without control points".into());
        }
        return r.path.is_empty();
    };
    let d = (0..3)
        .map(|k| (p[k] - start[k]).powi(2))
        .sum::<f64>()
        .sqrt();
    let ok = d <= START_TOL && p[3] >= -START_TOL;
    if !ok {
        violations.push(format!(
            "trajectory starts at ({:.3}, {:.3}, {:.3}) t = {:.3}, the agent starts at {:?}",
            p[0], p[1], p[2], p[3], start
        ));
    }
    ok
}

/// The verdict from the verifier's report (`None`: it did not run, so
/// every one of its checks counts as failed) and the file's own checks.
fn finish(rep: Option<VerifyReport>, checks: FileChecks) -> AgentVerification {
    let ran = rep.is_some();
    let rep = rep.unwrap_or(VerifyReport {
        collision_free: false,
        speed_ok: false,
        in_bounds: false,
        horizon_ok: false,
        rendezvous_ok: false,
        min_clearance_m: f64::NAN,
        max_speed_seen: f64::NAN,
        violations: vec![],
    });
    let FileChecks {
        legs_consistent,
        bids_match,
        max_bid_gap_s,
        start_ok,
        mut violations,
    } = checks;
    violations.extend(rep.violations.iter().cloned());
    violations.truncate(MAX_VIOLATIONS);
    AgentVerification {
        ok: ran && rep.ok() && start_ok && bids_match && legs_consistent,
        checks: TrajectoryChecks {
            collision_free: rep.collision_free,
            speed_ok: rep.speed_ok,
            in_bounds: rep.in_bounds,
            horizon_ok: rep.horizon_ok,
            rendezvous_ok: rep.rendezvous_ok,
            start_ok,
            bids_match,
            max_bid_gap_s,
            legs_consistent,
            min_clearance_m: Some(rep.min_clearance_m).filter(|c| c.is_finite()),
            max_speed_seen: if rep.max_speed_seen.is_finite() {
                rep.max_speed_seen
            } else {
                0.0
            },
        },
        violations,
    }
}
