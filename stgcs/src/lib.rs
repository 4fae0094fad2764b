//! # ST-GCS in 3D+time
//!
//! Points are x = (s, τ) ∈ R⁴ (position, time). The free space of a world
//! for an agent of radius r is the world box shrunk by r, minus every static
//! box inflated by r, minus every moving box inflated by r while it exists:
//! O = {lo + vτ ≤ s ≤ hi + vτ, t_s ≤ τ ≤ t_e}. [`WorldGraph::build`] covers
//! that set exactly (up to pieces thinner than 0.1 mm) by 4D H-polytopes
//! with disjoint interiors: maximal static boxes × [0, horizon], minus each
//! moving obstacle by facet splitting. Sets touching along a facet of
//! positive 3D measure are joined; a contact with unit normal n (from u to v)
//! can be crossed u → v at speed ≤ v_max only if |n_s| v_max + n_τ ≥ 0, so
//! contacts that time cannot flow through are one-way or dropped.
//!
//! A leg from a [`Departure`] (s₀, τ₀) to a [`Target`] (s_f = p + v τ_f,
//! τ_f in the window) is a shortest path in this graph with one Bezier curve
//! per set (speed cone ‖Δs‖ ≤ v_max Δτ, Δτ ≥ λε between control points),
//! cost w_t·T + w_d·length + w_s·smoothness, solved by the GCS relaxation
//! and rounding in the `gcs` module.
//!
//! **Exact per-query pruning.** For a cost cap C, a set X survives only if
//! some trajectory through it could cost ≤ C: with d₁ the distance from s₀
//! to X's spatial bounding box and d₂(τ_f) from that box to the target at
//! τ_f, we need τ_f ∈ window, τ_f ≤ τ₀ + C/w_t, d₁ + d₂ ≤ v_max(τ_f − τ₀),
//! the time ranges consistent, and w_t(τ_f − τ₀) + w_d(d₁ + d₂) ≤ C (every
//! cost term is non-negative and the control polygon is at least as long as
//! the straight line). Then only sets reachable from the source and
//! co-reachable to the target along passable edges are kept. A solution of
//! cost c ≤ C confirms the cap (the optimum costs ≤ c, so it lies in the
//! capped graph and the relaxation bound is global); otherwise the cap is
//! widened and the leg re-solved, unless c ≤ 1.001 C (a wider graph adds
//! only trajectories dearer than C, and min(bound, C) is global anyway).
//! The first cap is the obstacle-free cost plus the margin of a 5 % detour
//! flown at full speed (and 0.05 w_t; [`PlannerSettings`]'s `cap_detour`);
//! the margin triples per step (`cap_growth`; or the
//! cap goes to the best cost found when that is nearer) up to the window,
//! then there is none.
//!
//! **Decisions** (where the design is silent):
//! - The agent's centre stays in the world box shrunk by its radius (the
//!   scenario validates starts the same way); the verifier checks that too.
//! - Pieces and contacts with a Chebyshev radius below 0.1 mm are dropped
//!   ([`WorldGraph`] is exact up to them; the property tests skip points
//!   within 1 mm of a boundary).
//! - Facet splitting is windowed ([`FacetOrder::Fewest`], issue 26): an
//!   obstacle splits only the sets its box really meets, first along the
//!   planes of its 4D bounding box (sweep over its lifetime), then by its
//!   slanted facets (first, when it only passes through the set), and
//!   pieces of one static box with a convex union are merged again.
//!   Built with and without vertical (z) facets first, the one with fewer
//!   sets is kept. Always z second cut every box an obstacle's sweep
//!   touched into layers, and the next obstacle cut every layer; whole-
//!   presence splitting cut every box along an obstacle's whole sweep.
//! - Every set keeps its tight bounding box as axis rows (implied, but the
//!   solver turns them into variable bounds); other redundant rows are
//!   removed by LP.
//! - Edge directions depend on the agent's speed, so the world graph stores
//!   undirected [`Contact`]s with their normal and each [`Planner`] derives
//!   its directed edges.
//! - A cap where rounding finds no path in a feasible relaxation is
//!   retried with more rounding paths and walks ([`GcsSettings`]'s
//!   `escalation`), and then widened like an infeasible one, up to the uncapped graph: a
//!   weak relaxation is feasible under caps below every trajectory's cost.
//!   Only the uncapped graph's failure is reported as numerical trouble.
//! - A departure less than order × min_dt before the end of every set it
//!   is in has no first curve in the graph: that curve is flown outside
//!   it (straight towards the target, or a hover, whichever is free and
//!   cheaper), and the leg is planned from its end.

mod decompose;
mod gcs;
mod graph;
mod lp;
mod planner;
mod poly;
mod world;

pub mod verify;

pub use decompose::{Contact, FacetOrder};
pub use gcs::{
    export_json, import_json, import_result, path_lower_bound, relaxation_size, solve as gcs_solve,
    solve_restriction, Formulation, GcsOptions, GcsProblem, GcsResult, GcsSet, GcsSettings,
    GcsSource, GcsTarget, ModelSize, SolveStats, Tolerances, FORMAT as GCS_FORMAT,
};
pub use planner::{CapAttempt, LegSolve, Planner, PlannerSettings};

/// (x, y, z, t)
pub type Point4 = [f64; 4];

/// A leg's start: where and when the agent departs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Departure {
    /// Where (m).
    pub position: [f64; 3],
    /// When (s).
    pub time: f64,
}

/// A leg's end: the task point p + v τ, met at τ in `window`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Target {
    /// p: the task's position at τ = 0 (m).
    pub position: [f64; 3],
    /// v: the task's velocity (m/s).
    pub velocity: [f64; 3],
    /// When it may be met (s).
    pub window: [f64; 2],
}

impl Target {
    pub fn from_task(t: &scenario::Task) -> Target {
        Target {
            position: t.position,
            velocity: t.velocity,
            window: t.window(),
        }
    }

    /// Where the target is at time `t`.
    pub fn position_at(&self, t: f64) -> [f64; 3] {
        [
            self.position[0] + self.velocity[0] * t,
            self.position[1] + self.velocity[1] * t,
            self.position[2] + self.velocity[2] * t,
        ]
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

/// Why a leg has no trajectory (set with [`PlanStatus::Infeasible`] and
/// [`PlanStatus::NumericalTrouble`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NoPlanReason {
    /// A non-finite coordinate, or a departure outside [0, horizon].
    InvalidQuery,
    /// Even in free space the agent cannot reach the target inside its
    /// window (or the window closes before the departure).
    WindowUnreachable,
    /// The departure point lies in no free set (inside an obstacle then).
    DepartureBlocked,
    /// The target is inside an obstacle for its whole window.
    TargetBlocked,
    /// No chain of passable contacts joins the departure's sets to the
    /// target's sets: free space does not connect them in time at v_max.
    NotConnected,
    /// The relaxation or every rounded path failed numerically.
    Numerical,
}

/// Where a reported lower bound comes from. Either is a bound of the
/// problem (the decomposition is exact), not only of one pruned graph.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BoundSource {
    /// The GCS relaxation's optimum on a graph that provably holds the optimum.
    Relaxation,
    /// The obstacle-free cost (the relaxation gave no certified bound).
    FreeSpace,
}

/// One planned leg.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Plan {
    /// How the solve ended.
    pub status: PlanStatus,
    /// Cost of `control_points` (spec cost definition); +inf unless solved.
    pub cost: f64,
    /// A lower bound on the cost of every feasible trajectory of the leg;
    /// `None` when none is certified (then `bound_source` is `None` too).
    pub lower_bound: Option<f64>,
    /// What certified `lower_bound`.
    pub bound_source: Option<BoundSource>,
    /// Why there is no trajectory; `None` when solved.
    pub reason: Option<NoPlanReason>,
    /// τ of the final control point; NaN unless solved.
    pub arrival_time: f64,
    /// Indices of the visited sets in the world graph.
    pub set_path: Vec<usize>,
    /// One Bezier curve (order + 1 points) per visited set.
    pub control_points: Vec<Vec<Point4>>,
    /// Relaxation time of every solve of the leg (ms).
    pub relaxation_ms: f64,
    /// Rounding and repair time of every solve (ms).
    pub rounding_ms: f64,
    /// Time of every solve (ms), pruning excluded.
    pub solve_ms: f64,
    /// Sets of the (pruned) graph last solved.
    pub num_sets: usize,
    /// Edges of that graph.
    pub num_edges: usize,
}

#[derive(Debug, thiserror::Error)]
pub enum StgcsError {
    /// A [`PlannerSettings`] or [`GcsSettings`] field out of range.
    #[error("invalid settings: {0}")]
    Settings(String),
    /// The scenario or radius cannot be decomposed (e.g. a non-finite radius).
    #[error("invalid world: {0}")]
    World(String),
}
pub type Result<T, E = StgcsError> = std::result::Result<T, E>;

/// The decomposition of one world for one agent radius; built once, shared
/// by every leg of every query.
pub struct WorldGraph {
    world: world::InflatedWorld,
    radius: f64,
    static_boxes: usize,
    sets: Vec<poly::Poly4>,
    bboxes: Vec<([f64; 4], [f64; 4])>,
    contacts: Vec<Contact>,
    build_ms: f64,
}

impl WorldGraph {
    pub fn build(scenario: &scenario::Scenario, radius: f64) -> Result<WorldGraph> {
        Self::build_with(scenario, radius, FacetOrder::default())
    }

    /// [`WorldGraph::build`] with another facet-splitting rule (the
    /// benchmark's baseline uses [`FacetOrder::TimeAltitudeLargest`]).
    pub fn build_with(
        scenario: &scenario::Scenario,
        radius: f64,
        order: FacetOrder,
    ) -> Result<WorldGraph> {
        if !radius.is_finite() || radius < 0.0 {
            return Err(StgcsError::World(format!(
                "radius must be finite and >= 0, got {radius}"
            )));
        }
        let t = std::time::Instant::now();
        let world = world::InflatedWorld::new(scenario, radius);
        if (0..3).any(|k| world.lo[k] >= world.hi[k]) {
            return Err(StgcsError::World(format!(
                "the world box {:?}..{:?} shrunk by radius {radius} is empty",
                scenario.world.min, scenario.world.max
            )));
        }
        // A curve lasts at least order × min_dt; time pieces shorter than
        // two such curves are avoided where the splitting can
        // (decompose::subtract): one would stop trajectories, a barely
        // longer one would pin them to its whole span.
        let min_span = 2.0 * scenario.planner.order as f64 * scenario.planner.min_dt;
        let d = decompose::decompose(&world, order, min_span);
        Ok(WorldGraph {
            world,
            radius,
            static_boxes: d.static_boxes.len(),
            sets: d.sets,
            bboxes: d.bboxes,
            contacts: d.contacts,
            build_ms: t.elapsed().as_secs_f64() * 1e3,
        })
    }

    pub fn num_sets(&self) -> usize {
        self.sets.len()
    }

    /// Directed edges at unbounded speed: two per contact, except contacts
    /// that only a forward-in-time crossing can use (pure time facets).
    pub fn num_edges(&self) -> usize {
        self.num_edges_at(f64::INFINITY)
    }

    /// Directed edges passable at speed `max_speed`.
    pub fn num_edges_at(&self, max_speed: f64) -> usize {
        let v = if max_speed.is_finite() {
            max_speed
        } else {
            1e12
        };
        self.contacts
            .iter()
            .map(|c| c.passable(v, true) as usize + c.passable(v, false) as usize)
            .sum()
    }

    /// Undirected facet contacts.
    pub fn contacts(&self) -> &[Contact] {
        &self.contacts
    }

    /// Set `i` as (A rows, b): {x : A x ≤ b}.
    pub fn set(&self, i: usize) -> (&[[f64; 4]], &[f64]) {
        (&self.sets[i].a, &self.sets[i].b)
    }

    /// Axis-aligned 4D bounding box (lo, hi) of set `i`.
    pub fn set_bbox(&self, i: usize) -> ([f64; 4], [f64; 4]) {
        self.bboxes[i]
    }

    /// The sets containing `x` (within `tol`).
    pub fn sets_containing(&self, x: &Point4, tol: f64) -> Vec<usize> {
        (0..self.sets.len())
            .filter(|&i| decompose::inside(&self.sets[i], x, tol))
            .collect()
    }

    /// Boxes of the static cover before lifting.
    pub fn num_static_boxes(&self) -> usize {
        self.static_boxes
    }

    pub fn radius(&self) -> f64 {
        self.radius
    }

    pub fn horizon(&self) -> f64 {
        self.world.horizon
    }

    /// Wall-clock time of [`WorldGraph::build`] (ms).
    pub fn build_ms(&self) -> f64 {
        self.build_ms
    }
}
