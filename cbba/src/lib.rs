//! CBBA (Consensus-Based Bundle Algorithm, Choi, Brunet & How 2009) with
//! ST-GCS trajectory bids, as a library with no I/O and no clocks: messages
//! in, messages out. The agent process and in-process tests drive the same
//! code.
//!
//! # Model
//!
//! Agent i holds a bundle bᵢ (tasks in the order it selected them), a path
//! pᵢ (the same tasks in execution order), winning bids yᵢⱼ, winners zᵢⱼ and
//! logical timestamps sᵢₖ (the highest message counter of agent k that i
//! knows of, heard directly or relayed; no clock sync is needed).
//!
//! **Path score.** S(p) = Σ_{j∈p} R_j − Σ_ℓ G(p_ℓ, p_ℓ₊₁): legs are planned
//! one after another from the agent's start at t = 0; a leg departs where
//! and when the previous task was met, after its service time. An
//! infeasible leg makes S = −∞, so such an insertion never wins.
//!
//! **Bundle building** (the paper's Algorithm 1): for every task j not in the
//! bundle, c_ij = max_k S(p ⊕ₖ j) − S(p) over every insertion index k (ties
//! to the lowest k); with bid warping (default) the bid is capped at the
//! previous bid in the bundle, c̄ = min(c, y_last); j is winnable when
//! c̄ > y_ij, or c̄ = y_ij and i is a lower id than z_ij; the best winnable
//! task is appended to the bundle and inserted in the path; repeat to
//! capacity or until nothing is winnable.
//!
//! **Exact bid pruning** ([`BundleSettings::pruning`], default on): every
//! candidate (task j, index k) first gets an optimistic score u ≥ c from
//! [`Scorer::cost_lower_bound`]: R_j + (cost of the held legs from k on,
//! which are re-planned) − (a free-space lower bound on the new legs: each
//! leg no shorter than the straight line at full speed between where the
//! previous task can be met and where the next can, and for ST-GCS the
//! times telescoping to the earliest possible last arrival). Candidates are
//! solved best u first; the search stops once the next u is below the best
//! exact winnable score (or equal and later in (task, index) order). As the
//! warped bid never decreases with c, this picks the same task, index and
//! bid as solving everything. With [`BundleSettings::threads`] = n > 1 the
//! legs of the next n candidates that can still win are solved ahead in
//! parallel ([`Scorer::prefetch`]); bundles, bids and counters stay those
//! of one thread.
//!
//! **Consensus**: the 17-row decision table (update / reset / leave) of Choi
//! et al. 2009, Table 1, per task, then release: a task of the bundle
//! outbid at position n drops with every later task, and the later ones it
//! still held are reset.
//!
//! # Conventions
//!
//! - "No winner" is `y = 0.0` and `z = None`; a winner always has `y > 0`
//!   (bids ≤ 0 never win). Messages must satisfy `z = None ⇔ y = 0`.
//! - Ties between equal bids go to the lower agent id, in bidding and in
//!   consensus alike. Ties between tasks of equal (warped) bid go to the
//!   larger raw marginal score, then the lower task index.
//! - Counters are `u64`, only compared, never assumed to start at 0
//!   ([`CbbaAgent::set_counter_floor`]).
//! - A direct message whose counter is not above the last one processed from
//!   that sender is stale (reordered or duplicated) and ignored.
//!
//! # Driving it
//!
//! ```text
//! let mut a = CbbaAgent::new(CbbaConfig::from_scenario(&scenario, id)?)?;
//! let mut scorer = AnyScorer::from_scenario(&scenario, id, None)?;
//! a.build_bundle(&mut scorer);            send(a.message());
//! on message m:  if a.handle_message(&m) | a.build_bundle(&mut scorer) { send(a.message()) }
//! on heartbeat:  send(a.message())
//! peer k gone:   a.mark_dead(k); a.build_bundle(&mut scorer); send(a.message())
//! converged:     a.committed(&mut scorer), scorer.leg_plans(a.path())
//! ```
//!
//! The `sim` feature adds [`sim`], an in-process deterministic network
//! (topology, seeded per-link delay and loss, deaths) that drives the same
//! code for convergence tests.
//!
//! # Scorers
//!
//! [`Scorer`] plans one leg at a time; [`StraightLineScorer`] (the
//! "Euclidean bids" baseline: straight lines at full speed, moving tasks
//! intercepted) and [`StgcsScorer`] (ST-GCS legs through
//! [`stgcs::Planner`], cached by exact departure state and task). Given
//! other agents' committed trajectories as [`Reservation`]s
//! ([`StgcsScorer::set_reservations`]), the ST-GCS scorer re-plans every
//! leg that comes too close around them, and a path whose final hover is
//! in their way is infeasible (docs/deconfliction.md). A wrapper scorer
//! must forward [`Scorer::evaluate_from`]: that is where the final hover is
//! checked.

mod agent;
mod bound;
mod bundle;
mod consensus;
mod message;
mod mission;
mod reserve;
mod scorer;
#[cfg(feature = "sim")]
pub mod sim;
mod stgcs_scorer;
mod straight;

pub use agent::{CbbaAgent, CbbaConfig, Declined};
pub use bundle::{BundleSettings, BundleStats};
pub use consensus::{decide, Decision, EntryAction, Side};
pub use message::{digest_of, CbbaMessage, Invalid};
pub use mission::{mission_duration, CommittedPath};
pub use reserve::Reservation;
pub use scorer::{AnyScorer, Leg, PathEval, Scorer, ScorerStats};
pub use stgcs_scorer::{StgcsScorer, MAX_ROUNDS};
pub use straight::{intercept, StraightLineScorer};

/// Errors of this crate: bad settings given by the caller.
#[derive(Debug, thiserror::Error)]
pub enum CbbaError {
    #[error("invalid CBBA settings: {0}")]
    Settings(String),
    #[error("planner: {0}")]
    Planner(#[from] stgcs::StgcsError),
}

pub type Result<T, E = CbbaError> = std::result::Result<T, E>;
