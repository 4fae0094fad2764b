//! How a GCS solve is written down and how hard it tries: one settings
//! struct with documented defaults and a `validate()`, like Clarabel's
//! `DefaultSettings`.

use super::socp::Tolerances;
use crate::{Result, StgcsError};

/// How the two convex programs are written down.
///
/// Every cost term of the spec lives inside one curve, and a straight
/// segment is a Bezier curve of any degree d (control points evenly spaced
/// on it, so every second difference is zero). For a curve in a convex set
/// with ends a, b the spec's terms are ≥ w_t Δτ + w_d ‖s_b − s_a‖, its
/// constraints imply ‖s_b − s_a‖ ≤ v_max Δτ and Δτ ≥ d·min_dt, and the
/// segment a → b meets all of them at exactly that cost. So a degree-d
/// program equals the degree-1 program over the junction points with
/// min_dt scaled by d (the argument is homogeneous, so it holds for the
/// perspective relaxation too), with a third of the variables and cones.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum Formulation {
    /// Both programs of degree 1 (default); curves are elevated back to
    /// degree d. In the relaxation every copy's exit point is also kept in
    /// its set (see `build_edge_relaxation`), which makes it at least as
    /// tight as the full-order one, with a third of the size and fewer
    /// interior-point iterations. Its optimal flows are not the full-order
    /// ones, so rounding picks other paths (docs/planner.md compares them).
    #[default]
    Reduced,
    /// Restrictions of degree 1, the relaxation full-order. Same paths and
    /// costs as [`Formulation::FullOrder`] (the restrictions are equal
    /// programs), with faster restrictions.
    ReducedRestrictions,
    /// Every control point a variable in both: the planner before the
    /// reduced form, kept as the baseline of benchmarks and tests.
    FullOrder,
}

/// Everything a GCS solve may be tuned by. [`GcsSettings::default`] is what
/// the planner uses; [`GcsSettings::baseline`] is the frozen planner the
/// benchmarks compare against. Check a hand-made value with
/// [`GcsSettings::validate`] (the planner does).
#[derive(Debug, Clone, PartialEq)]
pub struct GcsSettings {
    /// How the programs are written. Default [`Formulation::Reduced`].
    pub formulation: Formulation,
    /// Solver accuracy of the relaxation. Default gap 1e-6, feasibility
    /// 1e-8, no refinement: its objective settles in fewer iterations than
    /// at 1e-8 and its flows round as well; feasibility 1e-8 keeps the
    /// bound within `bound_slack` of the optimum.
    pub relaxation_tolerances: Tolerances,
    /// Solver accuracy of a path's restriction. Default gap and feasibility
    /// 1e-8, no refinement (a solve short of full accuracy is repeated with
    /// refinement, see `Model::solve`).
    pub restriction_tolerances: Tolerances,
    /// Relative margin taken off the relaxation's optimum so that the bound
    /// stays a bound: an interior-point optimum is only accurate to the
    /// solver's tolerances. Default 1e-5, ten times the relaxation's gap.
    pub bound_slack: f64,
    /// Whether a candidate path's cheap lower bound runs over all pairs of
    /// its junctions (see `rounding::path_bound`), not only consecutive
    /// ones. Default true.
    pub all_pair_bounds: bool,
    /// Extra rounding rounds from the same relaxation, as factors (paths,
    /// walks) of the problem's `rounding_paths` and `rounding_trials`.
    /// Default [(5, 10), (20, 50)]; empty: one round only.
    pub escalation: Vec<(u32, u32)>,
    /// Relative gap between the best cost and the relaxation bound above
    /// which rounding takes the next round (and, where that helped, the
    /// second opinion runs). Default 0.01, the tolerance the oracle tests
    /// allow.
    pub escalation_gap: f64,
    /// Whether rounding goes on past its first extra round while the last
    /// round found a cheaper path (where more paths found nothing, the gap
    /// is the relaxation's). Default true; false: only while no path is
    /// found.
    pub escalate_while_it_pays: bool,
    /// Whether a leg whose escalation helped but left it more than
    /// `escalation_gap` above its bound (or that found no path) is solved
    /// again from the degree-1 relaxation without the exit rows, whose
    /// optimal flows differ. Default true; needs [`Formulation::Reduced`].
    pub second_opinion: bool,
    /// Restriction solves one local repair of the best path may spend.
    /// Default 72: degree-1 restrictions are cheap, and a repair move that
    /// matters can be far down the list.
    pub repair_budget: usize,
    /// Whether repair also swaps a set for another between the same
    /// neighbours and, at a local optimum, restarts once from its cheapest
    /// neighbour (a kick). Default true.
    pub repair_explores: bool,
    /// Restriction solves the repair may spend after its kick. Default 6.
    pub kick_budget: usize,
    /// No kick for a path within this (relative) of the relaxation's bound:
    /// it is that close to optimal, and every neighbour would be ruled out
    /// by its bound. Default 1e-3.
    pub kick_gap: f64,
}

impl Default for GcsSettings {
    fn default() -> Self {
        GcsSettings {
            formulation: Formulation::Reduced,
            relaxation_tolerances: Tolerances {
                gap: 1e-6,
                feas: 1e-8,
                refine: false,
            },
            restriction_tolerances: Tolerances {
                gap: 1e-8,
                feas: 1e-8,
                refine: false,
            },
            bound_slack: 1e-5,
            all_pair_bounds: true,
            escalation: vec![(5, 10), (20, 50)],
            escalation_gap: 0.01,
            escalate_while_it_pays: true,
            second_opinion: true,
            repair_budget: 3 * BASELINE_REPAIR_BUDGET,
            repair_explores: true,
            kick_budget: 6,
            kick_gap: 1e-3,
        }
    }
}

/// The baseline's repair budget (full-order restrictions cost three times
/// the degree-1 ones, so the default affords three times as many).
const BASELINE_REPAIR_BUDGET: usize = 24;

impl GcsSettings {
    /// The frozen planner the benchmarks measure against: full-order
    /// programs, refined solves, chained path bounds, escalation only while
    /// no path is found, 2 % gap, no second opinion, a smaller repair
    /// without swaps or kick.
    pub fn baseline() -> GcsSettings {
        let refined = |gap| Tolerances {
            gap,
            feas: 1e-8,
            refine: true,
        };
        GcsSettings {
            formulation: Formulation::FullOrder,
            relaxation_tolerances: refined(1e-7),
            restriction_tolerances: refined(1e-8),
            all_pair_bounds: false,
            escalation_gap: 0.02,
            escalate_while_it_pays: false,
            second_opinion: false,
            repair_budget: BASELINE_REPAIR_BUDGET,
            repair_explores: false,
            ..GcsSettings::default()
        }
    }

    /// These settings with one rounding round only (no escalation): how a
    /// stand-alone problem is solved by the tests and the JSON tools.
    pub fn without_escalation(self) -> GcsSettings {
        GcsSettings {
            escalation: Vec::new(),
            ..self
        }
    }

    /// Checks every field; the message names it.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(StgcsError::Settings(m));
        for (name, t) in [
            ("relaxation_tolerances", &self.relaxation_tolerances),
            ("restriction_tolerances", &self.restriction_tolerances),
        ] {
            if !(t.gap.is_finite() && t.gap > 0.0 && t.feas.is_finite() && t.feas > 0.0) {
                return bad(format!("gcs.{name}: gap and feas must be finite and > 0"));
            }
        }
        for (name, v) in [
            ("bound_slack", self.bound_slack),
            ("kick_gap", self.kick_gap),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(format!("gcs.{name} must be finite and >= 0, got {v}"));
            }
        }
        if self.escalation_gap.is_nan() || self.escalation_gap < 0.0 {
            return bad(format!(
                "gcs.escalation_gap must be >= 0, got {}",
                self.escalation_gap
            ));
        }
        if let Some(f) = self.escalation.iter().find(|f| f.0 == 0 || f.1 == 0) {
            return bad(format!("gcs.escalation: factors must be >= 1, got {f:?}"));
        }
        if self.second_opinion && self.formulation != Formulation::Reduced {
            return bad("gcs.second_opinion needs the reduced formulation".into());
        }
        Ok(())
    }
}
