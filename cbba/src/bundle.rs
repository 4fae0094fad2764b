//! How bundle building searches its candidates, and what it counted.

use crate::{CbbaError, Result};

/// Bundle-building search settings. Neither field changes the bundle or the
/// bids: pruning is exact and the thread count only spreads solves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BundleSettings {
    /// Solve candidates (task, insertion index) best optimistic score first
    /// and stop once no remaining bound can beat the best exact marginal
    /// score; `false` solves every candidate in (task, index) order, the
    /// reference search. Default `true`.
    pub pruning: bool,
    /// Threads planning the legs of one batch of candidates in parallel
    /// (1..=256). Default 1: the process that runs several agents on one
    /// host picks it ([`BundleSettings::threads_for`]). Results and counters
    /// do not depend on it.
    pub threads: usize,
    /// Candidates solved per round of the pruned search (1..=1024): the unit
    /// of parallel work. Fixed apart from `threads` so that the counters do
    /// not depend on the thread count; larger batches may solve a few
    /// candidates a one-by-one search would have pruned. Default 2.
    pub batch: usize,
}

impl Default for BundleSettings {
    fn default() -> Self {
        BundleSettings {
            pruning: true,
            threads: 1,
            batch: 2,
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
        if !(1..=1024).contains(&self.batch) {
            return Err(CbbaError::Settings(format!(
                "bundle batch must be in 1..=1024, got {}",
                self.batch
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
