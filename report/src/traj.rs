//! Committed trajectories as functions of time ([`cbba_results::Trajectory`]).
//! The inter-agent separation check is [`crate::check_separation`].

pub use cbba_results::{bezier, Trajectory};
