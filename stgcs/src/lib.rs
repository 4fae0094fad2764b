//! CONTRACT SKELETON (written before the planner exists; helpers fill it in).
//! The public names and signatures below are what `cbba` and `agent` code
//! against. Bodies and private modules are the stgcs helpers' to write.

use std::sync::Arc;

/// (x, y, z, t)
pub type Point4 = [f64; 4];

/// A leg's start: where and when the agent departs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Departure {
    pub position: [f64; 3],
    pub time: f64,
}

/// A leg's end: the task point p + v τ, met at τ in `window`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Target {
    pub position: [f64; 3],
    pub velocity: [f64; 3],
    pub window: [f64; 2],
}

impl Target {
    pub fn from_task(t: &scenario::Task) -> Target {
        Target { position: t.position, velocity: t.velocity, window: t.window() }
    }
}

/// How a leg's solve ended. Infeasible is an outcome, not an error.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlanStatus {
    Solved,
    Infeasible,
    NumericalTrouble,
}

/// One planned leg.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Plan {
    pub status: PlanStatus,
    /// Cost of `control_points` (spec cost definition); +inf unless solved.
    pub cost: f64,
    /// The relaxation's optimum; a lower bound on every feasible cost.
    pub lower_bound: f64,
    /// τ of the final control point; NaN unless solved.
    pub arrival_time: f64,
    /// Indices of the visited sets in the world graph.
    pub set_path: Vec<usize>,
    /// One Bezier curve (order + 1 points) per visited set.
    pub control_points: Vec<Vec<Point4>>,
    pub relaxation_ms: f64,
    pub rounding_ms: f64,
    pub solve_ms: f64,
    /// Sets and edges of the (pruned) graph actually solved.
    pub num_sets: usize,
    pub num_edges: usize,
}

#[derive(Debug, thiserror::Error)]
pub enum StgcsError {
    #[error("invalid settings: {0}")]
    Settings(String),
}
pub type Result<T, E = StgcsError> = std::result::Result<T, E>;

/// The decomposition of one world for one agent radius; built once, shared
/// by every leg of every query.
pub struct WorldGraph {/* helpers */}

impl WorldGraph {
    pub fn build(_scenario: &scenario::Scenario, _radius: f64) -> Result<WorldGraph> {
        unimplemented!("contract skeleton")
    }
    pub fn num_sets(&self) -> usize {
        unimplemented!("contract skeleton")
    }
    pub fn num_edges(&self) -> usize {
        unimplemented!("contract skeleton")
    }
}

/// Per-agent planner settings (defaults from the scenario's [planner]).
#[derive(Debug, Clone, PartialEq)]
pub struct PlannerSettings {
    pub max_speed: f64,
    pub order: u32,
    pub min_dt: f64,
    pub weights: scenario::Weights,
    pub rounding_paths: u32,
    pub rounding_trials: u32,
    pub seed: u64,
}

impl PlannerSettings {
    pub fn from_scenario(_s: &scenario::Scenario, _agent: usize) -> PlannerSettings {
        unimplemented!("contract skeleton")
    }
    pub fn validate(&self) -> Result<()> {
        unimplemented!("contract skeleton")
    }
}

/// Planner for one agent over a shared [`WorldGraph`].
pub struct Planner {/* helpers */}

impl Planner {
    pub fn new(_graph: Arc<WorldGraph>, _settings: PlannerSettings) -> Result<Planner> {
        unimplemented!("contract skeleton")
    }
    /// Plans one leg. Deterministic: same inputs, same bits.
    pub fn plan(&self, _from: &Departure, _to: &Target) -> Plan {
        unimplemented!("contract skeleton")
    }
}

/// Independent check of a trajectory (own code path, parry3d shapes).
pub mod verify {
    use super::*;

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
            self.collision_free && self.speed_ok && self.in_bounds && self.horizon_ok && self.rendezvous_ok
        }
    }

    /// `curves`: the agent's whole committed trajectory (consecutive Bezier
    /// curves of (x, y, z, t) control points); `visits`: each task to be met
    /// and the claimed time.
    pub fn verify_trajectory(
        _scenario: &scenario::Scenario,
        _agent: usize,
        _curves: &[Vec<Point4>],
        _visits: &[(Target, f64)],
    ) -> VerifyReport {
        unimplemented!("contract skeleton")
    }
}
