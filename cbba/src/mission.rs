//! Mission-level views of a converged agent.

use crate::scorer::Leg;

/// The path an agent commits to, with the planned arrival per task.
#[derive(Debug, Clone, PartialEq)]
pub struct CommittedPath {
    pub agent: usize,
    /// Tasks in execution order.
    pub path: Vec<usize>,
    /// Planned arrival at `path[ℓ]` (s).
    pub arrivals: Vec<f64>,
    pub legs: Vec<Leg>,
    /// False if some leg of the path can no longer be planned.
    pub feasible: bool,
}

impl CommittedPath {
    /// Arrival at the last task (0 for an empty path).
    pub fn finish_time(&self) -> f64 {
        self.arrivals.last().copied().unwrap_or(0.0)
    }

    /// Planned arrival at `task`, if it is on this path.
    pub fn arrival_at(&self, task: usize) -> Option<f64> {
        self.path
            .iter()
            .position(|&t| t == task)
            .and_then(|i| self.arrivals.get(i).copied())
    }
}

/// Latest planned task arrival over all agents (0 if nothing is assigned).
pub fn mission_duration(paths: &[CommittedPath]) -> f64 {
    paths
        .iter()
        .map(CommittedPath::finish_time)
        .fold(0.0, f64::max)
}
