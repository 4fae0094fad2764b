//! The scenario file's data model (docs/DESIGN.md §3). The serde structs are the
//! file format: `deny_unknown_fields` everywhere, defaults documented on
//! each field. [`crate::Scenario`] is the resolved, validated form.

use serde::{Deserialize, Serialize};

/// A 3-vector in metres (or m/s for velocities).
pub type Vec3 = [f64; 3];

/// The raw file, exactly as written. Resolved into [`crate::Scenario`].
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// `[mission]`: name, horizon, seed.
    pub mission: Mission,
    /// `[world]`: the flyable box and its obstacles.
    pub world: World,
    /// `[agent_defaults]`: what an `[[agents]]` entry does not say.
    pub agent_defaults: AgentDefaults,
    /// `[[agents]]`, in id order.
    pub agents: Vec<AgentSpec>,
    /// `[[tasks]]`, in id order.
    pub tasks: Vec<Task>,
    /// `[planner]`; absent: every default.
    #[serde(default)]
    pub planner: PlannerSection,
    /// `[comms]`; absent: every default.
    #[serde(default)]
    pub comms: Comms,
    /// Absent means a perfect network (no emulated faults).
    #[serde(default)]
    pub netem: Option<NetemConfig>,
}

#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Mission {
    /// Names the mission in zenoh key expressions and the output folder, so it
    /// is restricted to `[A-Za-z0-9_.-]`.
    pub name: String,
    /// Planning horizon in seconds: every trajectory ends by then.
    pub horizon: f64,
    /// Seeds every random choice (rounding, netem), so runs repeat.
    #[serde(default)]
    pub seed: u64,
}

#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct World {
    /// Lower corner of the flyable box (m).
    pub min: Vec3,
    /// Upper corner of the flyable box (m).
    pub max: Vec3,
    /// Static boxes: buildings and no-fly zones.
    #[serde(default)]
    pub obstacles: Vec<StaticObstacle>,
    /// Boxes moving at constant velocity during [start, end].
    #[serde(default)]
    pub moving_obstacles: Vec<MovingObstacle>,
}

#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum ObstacleKind {
    Building,
    NoFly,
}

#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct StaticObstacle {
    /// Unique among all obstacles, static and moving: messages name it.
    pub name: String,
    /// Only changes how it is drawn: both kinds are hard constraints.
    pub kind: ObstacleKind,
    /// Lower corner (m).
    pub min: Vec3,
    /// Upper corner (m).
    pub max: Vec3,
}

#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MovingObstacle {
    /// Unique among all obstacles, static and moving: messages name it.
    pub name: String,
    /// The box's lower corner at t = 0 (it is only present during [start, end]).
    pub min: Vec3,
    /// The box's upper corner at t = 0.
    pub max: Vec3,
    /// m/s; the box at time t is [min + v t, max + v t].
    pub velocity: Vec3,
    /// When it appears (s). Default 0.
    #[serde(default)]
    pub start: f64,
    /// When it disappears (s). Default: the horizon (filled in at load).
    #[serde(default)]
    pub end: Option<f64>,
}

impl MovingObstacle {
    /// The time the box disappears, resolved at load.
    pub fn end_time(&self) -> f64 {
        self.end.unwrap_or(f64::INFINITY)
    }

    /// The box (without inflation) at time `t`, or `None` when absent then.
    pub fn box_at(&self, t: f64) -> Option<(Vec3, Vec3)> {
        if t < self.start || t > self.end_time() {
            return None;
        }
        let mut lo = self.min;
        let mut hi = self.max;
        for k in 0..3 {
            lo[k] += self.velocity[k] * t;
            hi[k] += self.velocity[k] * t;
        }
        Some((lo, hi))
    }
}

#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct AgentDefaults {
    /// m/s, enforced on every Bezier segment.
    pub max_speed: f64,
    /// Most tasks one agent may hold. Signed so that a negative value gets a
    /// clear message instead of a type error.
    pub capacity: i64,
    /// Obstacles are inflated by this (m).
    pub radius: f64,
}

#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct AgentSpec {
    /// Unique among the agents: messages and reports name it.
    pub name: String,
    /// Position at t = 0 (m).
    pub start: Vec3,
    /// Default: `agent_defaults.max_speed`.
    #[serde(default)]
    pub max_speed: Option<f64>,
    /// Default: `agent_defaults.capacity`.
    #[serde(default)]
    pub capacity: Option<i64>,
    /// Default: `agent_defaults.radius`.
    #[serde(default)]
    pub radius: Option<f64>,
}

#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Task {
    /// Unique among the tasks: bundles and reports name it.
    pub name: String,
    /// Position at t = 0; at time t it is `position + velocity * t`.
    pub position: Vec3,
    /// Default 0 (a static task).
    #[serde(default)]
    pub velocity: Vec3,
    /// [earliest, latest] arrival (s). Default [0, horizon] (filled at load).
    #[serde(default)]
    pub window: Option<[f64; 2]>,
    /// What serving the task is worth: a bundle scores its rewards minus its cost.
    pub reward: f64,
    /// Service time at the task (s): the next leg departs this much later.
    #[serde(default)]
    pub duration: f64,
}

impl Task {
    /// Position at time `t`.
    pub fn position_at(&self, t: f64) -> Vec3 {
        [
            self.position[0] + self.velocity[0] * t,
            self.position[1] + self.velocity[1] * t,
            self.position[2] + self.velocity[2] * t,
        ]
    }

    /// The arrival window, resolved at load.
    pub fn window(&self) -> [f64; 2] {
        self.window.unwrap_or([0.0, f64::INFINITY])
    }

    pub fn is_moving(&self) -> bool {
        self.velocity != [0.0; 3]
    }
}

/// How bids are computed.
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Bids {
    /// Leg costs from ST-GCS trajectories (the paper's method).
    #[default]
    Stgcs,
    /// Leg costs from straight lines (the "Euclidean bids" baseline).
    StraightLine,
}

/// The cost weights of a leg, by these names from the TOML to the solver:
/// cost = time·T + distance·length + smooth·Σ‖Δ²s‖. Their one rule is
/// [`Weights::validate`].
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Weights {
    /// Per second of flight. Must be > 0 in a scenario, for the planner's
    /// exact time cap.
    pub time: f64,
    /// Per metre flown.
    pub distance: f64,
    /// Per metre of second difference of control points.
    pub smooth: f64,
}

impl Default for Weights {
    fn default() -> Self {
        Weights {
            time: 1.0,
            distance: 0.02,
            smooth: 0.01,
        }
    }
}

/// A weight that breaks [`Weights::validate`]'s rule: which, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct BadWeight {
    /// `time`, `distance` or `smooth`.
    pub field: &'static str,
    /// What is wrong, e.g. "must be >= 0, got -1".
    pub message: String,
}

impl std::fmt::Display for BadWeight {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "weights.{}: {}", self.field, self.message)
    }
}

impl Weights {
    /// The one rule for cost weights, used wherever weights enter (the
    /// scenario, the planner, the GCS problem, the straight-line scorer):
    /// each finite and >= 0, and `time` > 0 where `time_required` (a
    /// scenario: the planner's cost cap needs it; a GCS problem or a
    /// planner alone may price distance only). The first bad one, in field
    /// order, is reported.
    pub fn validate(&self, time_required: bool) -> Result<(), BadWeight> {
        for (field, v, positive) in [
            ("time", self.time, time_required),
            ("distance", self.distance, false),
            ("smooth", self.smooth, false),
        ] {
            let message = if !v.is_finite() {
                format!("must be a finite number, got {v}")
            } else if positive && v <= 0.0 {
                format!("must be > 0, got {v}")
            } else if v < 0.0 {
                format!("must be >= 0, got {v}")
            } else {
                continue;
            };
            return Err(BadWeight { field, message });
        }
        Ok(())
    }
}

/// The `[planner]` section: how agents plan their legs and bid (the planner
/// itself is `stgcs::Planner`).
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PlannerSection {
    /// Default "stgcs".
    #[serde(default)]
    pub bids: Bids,
    /// Bezier degree per set. Default 3.
    #[serde(default = "default_order")]
    pub order: u32,
    /// Minimum time between consecutive control points, λε (s). Default 0.05.
    #[serde(default = "default_min_dt")]
    pub min_dt: f64,
    /// The leg cost's weights. Default time 1, distance 0.02, smooth 0.01.
    #[serde(default)]
    pub weights: Weights,
    /// Distinct paths tried by randomised rounding. Default 10.
    #[serde(default = "default_rounding_paths")]
    pub rounding_paths: u32,
    /// Random walks drawn to find those paths. Default 100.
    #[serde(default = "default_rounding_trials")]
    pub rounding_trials: u32,
    /// Cap each new bid at the previous bid in the bundle (Johnson et al.),
    /// which keeps CBBA convergent for travel-time scores. Default true.
    #[serde(default = "default_true")]
    pub bid_warping: bool,
    /// Plan around the other agents' committed trajectories (docs/deconfliction.md).
    /// Default true; false only for experiments (the price of safety), and
    /// then the report does not require separation.
    #[serde(default = "default_true")]
    pub deconflict: bool,
    /// Extra clearance between two agents' centres beyond the sum of their
    /// radii (m): two agents i, j stay r_i + r_j + margin apart at every
    /// instant. Default 0.5 m (position error and downwash of a small
    /// multirotor).
    #[serde(default = "default_separation_margin")]
    pub separation_margin: f64,
}

fn default_order() -> u32 {
    3
}
fn default_min_dt() -> f64 {
    0.05
}
fn default_rounding_paths() -> u32 {
    10
}
fn default_rounding_trials() -> u32 {
    100
}
fn default_true() -> bool {
    true
}
fn default_separation_margin() -> f64 {
    0.5
}

impl Default for PlannerSection {
    fn default() -> Self {
        PlannerSection {
            bids: Bids::default(),
            order: default_order(),
            min_dt: default_min_dt(),
            weights: Weights::default(),
            rounding_paths: default_rounding_paths(),
            rounding_trials: default_rounding_trials(),
            bid_warping: true,
            deconflict: true,
            separation_margin: default_separation_margin(),
        }
    }
}

/// Who hears whom. Links are symmetric.
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub enum Topology {
    #[default]
    Full,
    /// i hears i-1 and i+1 (mod n).
    Ring,
    /// i hears i-1 and i+1.
    Line,
    /// Agent 0 is the hub.
    Star,
    /// Agents hear each other when their start positions are within this (m).
    Range(f64),
}

impl<'de> Deserialize<'de> for Topology {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct RangeTable {
            range: f64,
        }
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Raw {
            Name(String),
            Range(RangeTable),
        }
        let expected = r#"expected "full", "ring", "line", "star" or { range = metres }"#;
        match Raw::deserialize(d)
            .map_err(|_| serde::de::Error::custom(format!("invalid topology: {expected}")))?
        {
            Raw::Name(n) => match n.as_str() {
                "full" => Ok(Topology::Full),
                "ring" => Ok(Topology::Ring),
                "line" => Ok(Topology::Line),
                "star" => Ok(Topology::Star),
                other => Err(serde::de::Error::custom(format!(
                    "unknown topology \"{other}\": {expected}"
                ))),
            },
            Raw::Range(r) => Ok(Topology::Range(r.range)),
        }
    }
}

#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Comms {
    /// Who hears whom. Default "full".
    #[serde(default)]
    pub topology: Topology,
    /// Re-publish period: messages sent before discovery are lost. Default 100.
    #[serde(default = "default_heartbeat")]
    pub heartbeat_ms: u64,
    /// No local change for this long counts as converged. Default 1000.
    #[serde(default = "default_quiet")]
    pub quiet_ms: u64,
    /// Agent i listens on tcp/127.0.0.1:(base_port + i). Default 7447.
    #[serde(default = "default_base_port")]
    pub base_port: u16,
}

fn default_heartbeat() -> u64 {
    100
}
fn default_quiet() -> u64 {
    1000
}
fn default_base_port() -> u16 {
    7447
}

impl Default for Comms {
    fn default() -> Self {
        Comms {
            topology: Topology::Full,
            heartbeat_ms: default_heartbeat(),
            quiet_ms: default_quiet(),
            base_port: default_base_port(),
        }
    }
}

/// Default fault model of every directed link (docs/DESIGN.md §7).
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct NetemConfig {
    /// Fixed one-way delay (ms).
    #[serde(default)]
    pub delay_ms: f64,
    /// Uniform extra delay in [0, jitter_ms] (ms); reorders messages.
    #[serde(default)]
    pub jitter_ms: f64,
    /// Bernoulli loss probability.
    #[serde(default)]
    pub loss: f64,
    /// Probability that a delivered message is delivered twice.
    #[serde(default)]
    pub duplicate: f64,
    /// Probability that a message is held back by an extra `reorder_ms`.
    #[serde(default)]
    pub reorder: f64,
    /// Extra delay of a reordered message (ms). Default 0 means 2 × delay + jitter.
    #[serde(default)]
    pub reorder_ms: f64,
    /// Bursty loss; applied on top of `loss`.
    #[serde(default)]
    pub gilbert_elliott: Option<GilbertElliott>,
    /// Time windows during which only agents in the same group hear each other.
    #[serde(default)]
    pub partitions: Vec<Partition>,
}

/// Two-state Markov loss (Gilbert-Elliott), stepped once per message.
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct GilbertElliott {
    /// P(good -> bad) per message.
    pub p_good_bad: f64,
    /// P(bad -> good) per message.
    pub p_bad_good: f64,
    /// Loss probability in the good state. Default 0.
    #[serde(default)]
    pub loss_good: f64,
    /// Loss probability in the bad state. Default 1.
    #[serde(default = "one")]
    pub loss_bad: f64,
}

fn one() -> f64 {
    1.0
}

#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Partition {
    /// Milliseconds after the agent's start.
    pub start_ms: u64,
    /// Milliseconds after the agent's start; the partition heals then.
    /// Absent: it never heals.
    #[serde(default)]
    pub end_ms: Option<u64>,
    /// Agent ids; agents in different groups (or in none) cannot talk.
    pub groups: Vec<Vec<usize>>,
}

impl Partition {
    pub fn active(&self, elapsed_ms: u64) -> bool {
        elapsed_ms >= self.start_ms && self.end_ms.is_none_or(|e| elapsed_ms < e)
    }

    /// Whether `a` and `b` can talk while this partition is active.
    pub fn same_side(&self, a: usize, b: usize) -> bool {
        self.groups.iter().any(|g| g.contains(&a) && g.contains(&b))
    }
}
