//! The problem, `stgcs-problem/1` (see the spec): sets X_i = {x : A_i x ≤ b_i}
//! ⊂ R⁴, directed edges, a source point, a target polytope (with
//! equalities, e.g. s = p + v τ), and the constants of the trajectory:
//! one Bezier curve of degree d per visited set, ‖s_{i+1} − s_i‖ ≤ v_max Δτ_i,
//! Δτ_i ≥ min_dt, cost Σ w_t Δτ + w_d Σ‖Δs‖ + w_s Σ‖Δ²s‖. Its types are
//! exactly the export's fields; `validate` is the check every solve and
//! import runs.

use serde::{Deserialize, Serialize};

use super::formulation::Params;
use super::json;
use crate::PlanStatus;

/// {x ∈ R⁴ : A x ≤ b}, bounded.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GcsSet {
    /// Row normals of the half-spaces.
    #[serde(rename = "A")]
    pub a: Vec<[f64; 4]>,
    /// Right-hand sides, one per row of `a`.
    pub b: Vec<f64>,
}

/// Where the trajectory starts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GcsSource {
    /// The departure (x, y, z, t).
    pub point: [f64; 4],
    /// Sets the first curve may lie in.
    pub sets: Vec<usize>,
}

/// Final point: A x ≤ b, A_eq x = b_eq.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GcsTarget {
    /// Inequality rows (the arrival window).
    #[serde(rename = "A")]
    pub a: Vec<[f64; 4]>,
    /// Their right-hand sides.
    pub b: Vec<f64>,
    /// Equality rows (the task line).
    #[serde(rename = "A_eq")]
    pub a_eq: Vec<[f64; 4]>,
    /// Their right-hand sides.
    pub b_eq: Vec<f64>,
    /// Sets the last curve may lie in.
    pub sets: Vec<usize>,
}

/// Rounding controls. Defaults: 10 paths, 100 walks, seed 0.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GcsOptions {
    /// Distinct paths rounding solves in its first round.
    pub rounding_paths: u32,
    /// Random walks it may draw to find them.
    pub rounding_trials: u32,
    /// Seeds the walks (ChaCha8): same seed, same bits.
    pub seed: u64,
}

impl Default for GcsOptions {
    fn default() -> Self {
        GcsOptions {
            rounding_paths: 10,
            rounding_trials: 100,
            seed: 0,
        }
    }
}

/// One leg's GCS problem, exactly the `stgcs-problem/1` fields.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GcsProblem {
    /// Bezier degree d ≥ 1.
    pub order: u32,
    /// Speed bound of every curve (m/s).
    pub max_speed: f64,
    /// Least time between consecutive control points (s).
    pub min_dt: f64,
    /// Cost weights, the scenario's `[planner] weights` as they are.
    pub weights: scenario::Weights,
    /// The convex sets, indexed from 0.
    pub sets: Vec<GcsSet>,
    /// Directed edges (u, v), serialised as [u, v].
    pub edges: Vec<(usize, usize)>,
    /// Where the trajectory starts.
    pub source: GcsSource,
    /// Where it may end.
    pub target: GcsTarget,
    /// Rounding's budget and seed.
    pub options: GcsOptions,
}

/// What a solve found, exactly the export's `result` fields.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GcsResult {
    /// How the solve ended.
    pub status: PlanStatus,
    /// Spec cost of `control_points`; +inf unless solved (null in JSON).
    #[serde(with = "json::inf_as_null_pos")]
    pub cost: f64,
    /// Relaxation optimum (valid lower bound); −inf when there is none.
    #[serde(with = "json::inf_as_null_neg")]
    pub lower_bound: f64,
    /// Visited set indices.
    pub path: Vec<usize>,
    /// order + 1 points per visited set.
    pub control_points: Vec<Vec<[f64; 4]>>,
    /// Wall-clock time of the whole solve (ms).
    pub solve_ms: f64,
    /// Of it, building and solving the relaxation (ms).
    pub relaxation_ms: f64,
    /// Of it, rounding, repair and their restrictions (ms).
    pub rounding_ms: f64,
    /// Sets and edges of the problem as given (before pruning).
    pub num_sets: usize,
    /// See `num_sets`.
    pub num_edges: usize,
}

impl GcsProblem {
    /// Checks shapes, indices and constants; the message names the field.
    pub fn validate(&self) -> Result<(), String> {
        // `what` is built only on failure: validation runs on every solve.
        fn finite(v: f64, what: impl FnOnce() -> String) -> Result<(), String> {
            if v.is_finite() {
                Ok(())
            } else {
                Err(format!("{}: not finite ({v})", what()))
            }
        }
        if self.order < 1 || self.order > 12 {
            return Err(format!("order: must be in 1..=12, got {}", self.order));
        }
        if !(self.max_speed > 0.0 && self.max_speed.is_finite()) {
            return Err(format!("max_speed: must be > 0, got {}", self.max_speed));
        }
        if !(self.min_dt >= 0.0 && self.min_dt.is_finite()) {
            return Err(format!("min_dt: must be >= 0, got {}", self.min_dt));
        }
        // Time may weigh 0 here: a problem may price only distance.
        self.weights.validate(false).map_err(|e| e.to_string())?;
        let n = self.sets.len();
        for (i, s) in self.sets.iter().enumerate() {
            if s.a.len() != s.b.len() {
                return Err(format!(
                    "sets[{i}]: A has {} rows but b has {}",
                    s.a.len(),
                    s.b.len()
                ));
            }
            for (r, row) in s.a.iter().enumerate() {
                for v in row {
                    finite(*v, || format!("sets[{i}].A[{r}]"))?;
                }
                finite(s.b[r], || format!("sets[{i}].b[{r}]"))?;
            }
        }
        for (k, &(u, v)) in self.edges.iter().enumerate() {
            if u >= n || v >= n {
                return Err(format!("edges[{k}]: [{u}, {v}] out of range ({n} sets)"));
            }
        }
        for v in self.source.point {
            finite(v, || "source.point".into())?;
        }
        for (name, list) in [
            ("source.sets", &self.source.sets),
            ("target.sets", &self.target.sets),
        ] {
            if let Some(&i) = list.iter().find(|&&i| i >= n) {
                return Err(format!("{name}: index {i} out of range ({n} sets)"));
            }
        }
        let t = &self.target;
        if t.a.len() != t.b.len() {
            return Err(format!(
                "target: A has {} rows but b has {}",
                t.a.len(),
                t.b.len()
            ));
        }
        if t.a_eq.len() != t.b_eq.len() {
            return Err(format!(
                "target: A_eq has {} rows but b_eq has {}",
                t.a_eq.len(),
                t.b_eq.len()
            ));
        }
        for v in
            t.a.iter()
                .chain(&t.a_eq)
                .flatten()
                .chain(&t.b)
                .chain(&t.b_eq)
        {
            finite(*v, || "target".into())?;
        }
        Ok(())
    }

    /// The constants the programs are written with.
    pub(crate) fn params(&self) -> Params {
        Params {
            order: self.order as usize,
            max_speed: self.max_speed,
            min_dt: self.min_dt,
            weights: self.weights,
        }
    }
}

impl GcsTarget {
    /// The point on the task line s = p + v τ, τ ∈ [`from`, `until`], of
    /// `to`, reached from `sets`.
    pub fn task_line(to: &crate::Target, from: f64, until: f64, sets: Vec<usize>) -> GcsTarget {
        let v = to.velocity;
        GcsTarget {
            a: vec![[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, -1.0]],
            b: vec![until, 0.0 - from],
            // `0.0 - v` writes +0.0 (not -0.0) for a static task.
            a_eq: vec![
                [1.0, 0.0, 0.0, 0.0 - v[0]],
                [0.0, 1.0, 0.0, 0.0 - v[1]],
                [0.0, 0.0, 1.0, 0.0 - v[2]],
            ],
            b_eq: to.position.to_vec(),
            sets,
        }
    }
}

impl GcsResult {
    /// No trajectory (status `Infeasible`, cost +inf, no bound) on a graph
    /// of `num_sets` sets and `num_edges` edges: what a solve starts from.
    pub fn unsolved(num_sets: usize, num_edges: usize) -> GcsResult {
        GcsResult {
            status: PlanStatus::Infeasible,
            cost: f64::INFINITY,
            lower_bound: f64::NEG_INFINITY,
            path: Vec::new(),
            control_points: Vec::new(),
            solve_ms: 0.0,
            relaxation_ms: 0.0,
            rounding_ms: 0.0,
            num_sets,
            num_edges,
        }
    }
}
