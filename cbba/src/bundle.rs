//! How bundle building searches its candidates, and what it counted.

use crate::{CbbaError, Result};

/// Bundle-building search settings. Neither field changes the bundle or the
/// bids: pruning is exact and the thread count only spreads solves.
/// `pruning = false` is the reference search and uses one thread.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BundleSettings {
    /// Solve candidates (task, insertion index) best optimistic score first
    /// and stop once no remaining bound can beat the best exact marginal
    /// score; `false` solves every candidate in (task, index) order, the
    /// reference search. Default `true`.
    pub pruning: bool,
    /// Threads planning legs (1..=256). With n > 1 the pruned search solves
    /// the legs of the next n candidates that can still win in parallel,
    /// ahead of deciding which it needs; bundles, bids and counters are
    /// those of one thread (the solves ahead that were not needed show in
    /// `ScorerStats::speculative`). Default 1: the process that runs several
    /// agents on one host picks it ([`BundleSettings::threads_for`]).
    pub threads: usize,
}

impl Default for BundleSettings {
    fn default() -> Self {
        BundleSettings {
            pruning: true,
            threads: 1,
        }
    }
}

impl BundleSettings {
    pub fn validate(&self) -> Result<()> {
        if !(1..=256).contains(&self.threads) {
            return Err(CbbaError::Settings(format!(
                "bundle threads must be in 1..=256, got {}",
                self.threads
            )));
        }
        Ok(())
    }

    /// Threads per agent when `agents` agents share `cores` cores: an even
    /// share, at least 1, at most 256.
    pub fn threads_for(cores: usize, agents: usize) -> usize {
        (cores / agents.max(1)).clamp(1, 256)
    }
}

/// Bundle-building counters, summed over every build of an agent. Equal
/// for any thread count.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct BundleStats {
    /// (task, insertion index) pairs considered, over every greedy step.
    pub candidates: u64,
    /// Candidates whose path was evaluated (legs solved or cached).
    pub solved: u64,
    /// Candidates never evaluated: their optimistic score could not win
    /// (`candidates = solved + pruned`).
    pub pruned: u64,
}

impl BundleStats {
    /// Adds `o`'s counts (a team's total from its agents').
    pub fn add(&mut self, o: &BundleStats) {
        self.candidates += o.candidates;
        self.solved += o.solved;
        self.pruned += o.pruned;
    }
}
