//! Shortest paths in a graph of convex sets (GCS) over (x, y, z, t).
//!
//! **Problem** (`stgcs-problem/1`, see the spec): sets X_i = {x : A_i x ≤ b_i}
//! ⊂ R⁴, directed edges, a source point, a target polytope (with
//! equalities, e.g. s = p + v τ). A trajectory is a path of sets with one
//! Bezier curve of degree d per set, control points inside the set,
//! consecutive curves sharing their junction, the first point at the
//! source, the last in the target; per curve ‖s_{i+1} − s_i‖ ≤ v_max Δτ_i,
//! Δτ_i ≥ min_dt; cost Σ w_t Δτ + w_d Σ‖Δs‖ + w_s Σ‖Δ²s‖.
//!
//! **Solve.** (1) Prune sets not on any source→target walk and edges whose
//! junction X_u ∩ X_v is empty (reduced H-rows: a shared face becomes one
//! equality). (2) One Clarabel SOCP, the convex relaxation of the
//! shortest-path program in perspective form (Marcucci et al. 2023): flows
//! φ_e ∈ [0, 1] with conservation, in-flow ≤ 1 and 2-cycle cuts; per edge a
//! perspective copy of the head set's curve (membership A y ≤ φ b, speed
//! cones, Δτ ≥ φ min_dt, cost epigraphs), copies meeting at the sets'
//! junctions (see `formulation`); the smoothness term is omitted there (it
//! is non-negative). Its optimum is `lower_bound`. By default both
//! programs are written over junction points with one segment per set
//! ([`Formulation`]: the degree-d programs equal them), and curves are
//! elevated back to degree d.
//! (3) Rounding: the greedy max-flow path and then seeded random
//! flow-weighted depth-first walks (ChaCha8 from `options.seed`), up to
//! `rounding_paths` distinct paths in at most `rounding_trials` walks; each
//! path's convex restriction (flows fixed to 1) is solved and the cheapest
//! kept; `cost` is recomputed from its control points by the spec's
//! definition. A leg left more than the escalation gap above its bound gets
//! more rounding rounds and then a second opinion from a differently
//! written relaxation ([`solve`]). (4) Repair of the best path by local
//! moves (`repair`). Every budget, tolerance and rule of these steps is a
//! field of [`GcsSettings`].
//!
//! Files follow the steps: `problem` (types, validation), `net` (1),
//! `formulation` (the programs), `restriction` (a path's program solved),
//! `rounding` (3), `repair` (4), `solve` (the driver), `settings`.
//!
//! **Statuses.** Clarabel `Solved` is accepted. `AlmostSolved` for the
//! relaxation: its flows still guide rounding (every candidate is re-solved
//! exactly), but no bound is certified, so `lower_bound` is −inf (`null`
//! in JSON). `AlmostSolved` for a restriction, and `NumericalError`,
//! `InsufficientProgress`, `MaxIterations`, `MaxTime`: no solution.
//! `PrimalInfeasible` (or no source→target walk at all) → `Infeasible`;
//! a relaxation that fails numerically, or rounding that finds no feasible
//! path, → `NumericalTrouble`. Single-threaded and seeded: same inputs,
//! same bits.

mod formulation;
mod json;
mod net;
mod poly;
mod problem;
mod repair;
mod restriction;
mod rounding;
mod settings;
mod socp;
mod solve;
#[cfg(test)]
mod tests;

pub use json::{export_json, import_json, import_result, FORMAT};
pub use problem::{GcsOptions, GcsProblem, GcsResult, GcsSet, GcsSource, GcsTarget};
pub use restriction::solve_restriction;
pub use settings::{Formulation, GcsSettings};
pub use socp::{ModelSize, Tolerances};
pub use solve::{path_lower_bound, relaxation_size, solve, SolveStats};
