//! Counters of what the layer did, shared with the delivery tasks.

use std::sync::atomic::{AtomicU64, Ordering};

/// Live counters (atomics: delivery runs in spawned tasks).
#[derive(Debug, Default)]
pub struct NetemStats {
    received: AtomicU64,
    delivered: AtomicU64,
    dropped_partition: AtomicU64,
    dropped_loss: AtomicU64,
    dropped_burst: AtomicU64,
    dropped_closed: AtomicU64,
    delayed: AtomicU64,
    duplicated: AtomicU64,
    reordered: AtomicU64,
}

/// A copy of the counters at one instant.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StatsSnapshot {
    /// Messages handed to the layer.
    pub received: u64,
    /// Copies delivered to the output (duplicates count twice).
    pub delivered: u64,
    /// Dropped by an active partition.
    pub dropped_partition: u64,
    /// Dropped by Bernoulli loss.
    pub dropped_loss: u64,
    /// Dropped by Gilbert-Elliott loss.
    pub dropped_burst: u64,
    /// Copies that were due when the receiver had gone away.
    pub dropped_closed: u64,
    /// Messages held back by a non-zero delay.
    pub delayed: u64,
    /// Messages delivered twice.
    pub duplicated: u64,
    /// Messages held back for reordering.
    pub reordered: u64,
}

impl StatsSnapshot {
    /// Every message the fault model dropped (partition, loss, burst).
    pub fn dropped(&self) -> u64 {
        self.dropped_partition + self.dropped_loss + self.dropped_burst
    }
}

pub(crate) enum Counter {
    Received,
    Delivered,
    DroppedPartition,
    DroppedLoss,
    DroppedBurst,
    DroppedClosed,
    Delayed,
    Duplicated,
    Reordered,
}

impl NetemStats {
    pub(crate) fn bump(&self, c: Counter) {
        let a = match c {
            Counter::Received => &self.received,
            Counter::Delivered => &self.delivered,
            Counter::DroppedPartition => &self.dropped_partition,
            Counter::DroppedLoss => &self.dropped_loss,
            Counter::DroppedBurst => &self.dropped_burst,
            Counter::DroppedClosed => &self.dropped_closed,
            Counter::Delayed => &self.delayed,
            Counter::Duplicated => &self.duplicated,
            Counter::Reordered => &self.reordered,
        };
        a.fetch_add(1, Ordering::Relaxed);
    }

    /// The counters now.
    pub fn snapshot(&self) -> StatsSnapshot {
        let g = |a: &AtomicU64| a.load(Ordering::Relaxed);
        StatsSnapshot {
            received: g(&self.received),
            delivered: g(&self.delivered),
            dropped_partition: g(&self.dropped_partition),
            dropped_loss: g(&self.dropped_loss),
            dropped_burst: g(&self.dropped_burst),
            dropped_closed: g(&self.dropped_closed),
            delayed: g(&self.delayed),
            duplicated: g(&self.duplicated),
            reordered: g(&self.reordered),
        }
    }
}
