//! Bounded per-sender queues between the transport and the loop: one slot
//! per agent id holding that sender's latest state message. A state
//! message carries the sender's whole view, so a newer one supersedes an
//! unread older one; a flood on one key costs at most one slot
//! ([`crate::MAX_MESSAGE_BYTES`]) and never delays the other senders.

use crate::wire::MAX_MESSAGE_BYTES;
use std::collections::VecDeque;
use std::sync::{Arc, Mutex, MutexGuard};
use tokio::sync::Notify;

/// What the inbox dropped, for the result's counters.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct InboxStats {
    /// Messages replaced by a newer one of the same sender before the loop read them.
    pub superseded: u64,
}

#[derive(Debug, Default)]
struct Slots {
    /// Latest unread message per agent id.
    latest: Vec<Option<Vec<u8>>>,
    /// Ids with a filled slot, each once, in order of first arrival (fair between senders).
    ready: VecDeque<usize>,
    /// Samples that cannot be attributed (id out of range, bad key) or are
    /// above the size limit, not yet handed to the loop.
    rejected: u64,
    stats: InboxStats,
}

#[derive(Debug, Default)]
struct Shared {
    slots: Mutex<Slots>,
    notify: Notify,
}

/// The queue the transport's callback fills and the loop drains; cheap to clone.
#[derive(Debug, Clone, Default)]
pub struct Inbox {
    shared: Arc<Shared>,
}

impl Inbox {
    /// One slot per agent of an `n_agents` mission.
    pub fn new(n_agents: usize) -> Inbox {
        let inbox = Inbox::default();
        inbox.lock().latest = vec![None; n_agents];
        inbox
    }

    fn lock(&self) -> MutexGuard<'_, Slots> {
        // A panic while holding the lock leaves plain data: keep going.
        self.shared
            .slots
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    /// Keeps `bytes` as agent `key_id`'s latest message; an id outside the
    /// mission or an oversized payload is only counted.
    pub fn put(&self, key_id: usize, bytes: Vec<u8>) {
        let mut s = self.lock();
        if key_id >= s.latest.len() || bytes.len() > MAX_MESSAGE_BYTES {
            s.rejected += 1;
        } else {
            if s.latest[key_id].replace(bytes).is_some() {
                s.stats.superseded += 1;
            } else {
                s.ready.push_back(key_id);
            }
        }
        drop(s);
        self.shared.notify.notify_one();
    }

    /// Counts a sample that names no agent.
    pub fn reject(&self) {
        self.lock().rejected += 1;
        self.shared.notify.notify_one();
    }

    /// The oldest-waiting sender's latest message.
    pub fn take(&self) -> Option<(usize, Vec<u8>)> {
        let mut s = self.lock();
        let id = s.ready.pop_front()?;
        s.latest[id].take().map(|b| (id, b))
    }

    /// Rejected samples since the last call.
    pub fn take_rejected(&self) -> u64 {
        std::mem::take(&mut self.lock().rejected)
    }

    pub fn stats(&self) -> InboxStats {
        self.lock().stats
    }

    fn pending(&self) -> bool {
        let s = self.lock();
        !s.ready.is_empty() || s.rejected > 0
    }

    /// Resolves once there is something to take (cancel-safe: nothing is
    /// consumed by waiting).
    pub async fn ready(&self) {
        loop {
            let notified = self.shared.notify.notified();
            tokio::pin!(notified);
            notified.as_mut().enable();
            if self.pending() {
                return;
            }
            notified.await;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_the_latest_per_sender_in_arrival_order() {
        let q = Inbox::new(3);
        q.put(2, vec![1]);
        q.put(1, vec![2]);
        q.put(2, vec![3]);
        q.put(2, vec![4]);
        assert_eq!(q.take(), Some((2, vec![4])));
        assert_eq!(q.take(), Some((1, vec![2])));
        assert_eq!(q.take(), None);
        assert_eq!(q.stats().superseded, 2);
    }

    #[test]
    fn a_flood_holds_one_slot_and_foreign_or_oversized_samples_are_counted() {
        let q = Inbox::new(2);
        for i in 0..100_000u32 {
            q.put(0, i.to_le_bytes().to_vec());
        }
        q.put(1, vec![9]);
        q.put(5, vec![0]);
        q.put(1, vec![0; MAX_MESSAGE_BYTES + 1]);
        q.reject();
        assert_eq!(q.take_rejected(), 3);
        assert_eq!(q.take_rejected(), 0);
        assert_eq!(q.take(), Some((0, 99_999u32.to_le_bytes().to_vec())));
        assert_eq!(
            q.take(),
            Some((1, vec![9])),
            "the other sender is not starved"
        );
        assert_eq!(q.take(), None);
        assert_eq!(q.stats().superseded, 99_999);
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn ready_wakes_on_a_put_from_another_thread() {
        let q = Inbox::new(1);
        let q2 = q.clone();
        let t = std::thread::spawn(move || {
            std::thread::sleep(std::time::Duration::from_millis(20));
            q2.put(0, vec![7]);
        });
        tokio::time::timeout(std::time::Duration::from_secs(5), q.ready())
            .await
            .expect("woken");
        assert_eq!(q.take(), Some((0, vec![7])));
        t.join().expect("thread");
        // Already pending: resolves at once.
        q.reject();
        tokio::time::timeout(std::time::Duration::from_secs(5), q.ready())
            .await
            .expect("pending");
    }
}
