//! The thin tokio layer: ask the link model, sleep, forward.

use crate::stats::{Counter, NetemStats, StatsSnapshot};
use crate::{Decision, DropReason, LinkModel};
use scenario::NetemConfig;
use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};
use tokio::sync::mpsc;
use tokio::time::Instant;

/// The receive side of one agent (`me`): every incoming message goes
/// through the model of its link `src → me` and comes out of the channel
/// returned by [`Netem::new`] as `(src, message)` when due.
pub struct Netem<T> {
    me: usize,
    cfg: NetemConfig,
    mission_seed: u64,
    start: Instant,
    links: Mutex<BTreeMap<usize, Link<T>>>,
    out: mpsc::UnboundedSender<(usize, T)>,
    stats: Arc<NetemStats>,
}

/// A link's model and, without jitter, its in-order delivery queue (a
/// fixed delay must not reorder: equal-deadline timers fire in any order).
struct Link<T> {
    model: LinkModel,
    fifo: Option<mpsc::UnboundedSender<(Instant, T)>>,
}

impl<T: Clone + Send + 'static> Netem<T> {
    /// A layer for agent `me` with (validated) settings `cfg`; partitions
    /// are timed from `start` (the agent's start). Links are created, and
    /// seeded, on their first message.
    pub fn new(
        cfg: NetemConfig,
        mission_seed: u64,
        me: usize,
        start: Instant,
    ) -> (Self, mpsc::UnboundedReceiver<(usize, T)>) {
        let (out, rx) = mpsc::unbounded_channel();
        let layer = Netem {
            me,
            cfg,
            mission_seed,
            start,
            links: Mutex::new(BTreeMap::new()),
            out,
            stats: Arc::new(NetemStats::default()),
        };
        (layer, rx)
    }

    /// The counters now.
    pub fn stats(&self) -> StatsSnapshot {
        self.stats.snapshot()
    }

    /// Hands a message from `src` to the layer. Must be called inside a
    /// tokio runtime (delayed copies are delivered by spawned timers).
    pub fn push(&self, src: usize, msg: T) {
        self.stats.bump(Counter::Received);
        let (decision, fifo) = {
            let mut links = self.links.lock().unwrap_or_else(|p| p.into_inner());
            let link = links.entry(src).or_insert_with(|| Link {
                model: LinkModel::new(self.cfg.clone(), self.mission_seed, src, self.me),
                fifo: (self.cfg.jitter_ms == 0.0 && self.cfg.delay_ms > 0.0)
                    .then(|| self.spawn_fifo(src)),
            });
            (link.model.decide(self.start.elapsed()), link.fifo.clone())
        };
        match decision {
            Decision::Drop(reason) => self.stats.bump(match reason {
                DropReason::Partition => Counter::DroppedPartition,
                DropReason::Loss => Counter::DroppedLoss,
                DropReason::Burst => Counter::DroppedBurst,
            }),
            Decision::Deliver { delays, reordered } => {
                if reordered {
                    self.stats.bump(Counter::Reordered);
                }
                if delays.len() > 1 {
                    self.stats.bump(Counter::Duplicated);
                }
                if !delays[0].is_zero() {
                    self.stats.bump(Counter::Delayed);
                }
                let now = Instant::now();
                for (copy, delay) in delays.into_iter().enumerate() {
                    let held_back = copy == 0 && reordered;
                    if let (Some(q), false, false) = (&fifo, held_back, delay.is_zero()) {
                        if q.send((now + delay, msg.clone())).is_err() {
                            self.stats.bump(Counter::DroppedClosed);
                        }
                    } else if delay.is_zero() {
                        // Keep order and avoid a task when nothing is due.
                        deliver(&self.out, &self.stats, src, msg.clone());
                    } else {
                        let (out, stats, msg) = (self.out.clone(), self.stats.clone(), msg.clone());
                        tokio::spawn(async move {
                            tokio::time::sleep_until(now + delay).await;
                            deliver(&out, &stats, src, msg);
                        });
                    }
                }
            }
        }
    }
}

impl<T: Send + 'static> Netem<T> {
    /// The in-order delivery task of one link: deadlines arrive sorted.
    fn spawn_fifo(&self, src: usize) -> mpsc::UnboundedSender<(Instant, T)> {
        let (tx, mut rx) = mpsc::unbounded_channel::<(Instant, T)>();
        let (out, stats) = (self.out.clone(), self.stats.clone());
        tokio::spawn(async move {
            while let Some((due, msg)) = rx.recv().await {
                tokio::time::sleep_until(due).await;
                deliver(&out, &stats, src, msg);
            }
        });
        tx
    }
}

fn deliver<T>(out: &mpsc::UnboundedSender<(usize, T)>, stats: &NetemStats, src: usize, msg: T) {
    if out.send((src, msg)).is_ok() {
        stats.bump(Counter::Delivered);
    } else {
        stats.bump(Counter::DroppedClosed);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use scenario::Partition;
    use std::time::Duration;

    #[tokio::test(start_paused = true)]
    async fn delivers_after_the_delay_on_tokio_time() {
        let cfg = NetemConfig {
            delay_ms: 100.0,
            ..NetemConfig::default()
        };
        let (net, mut rx) = Netem::new(cfg, 1, 0, Instant::now());
        let t0 = Instant::now();
        net.push(1, "a");
        net.push(2, "b");
        tokio::time::sleep(Duration::from_millis(99)).await;
        assert!(rx.try_recv().is_err(), "delivered early");
        let mut got = vec![];
        for _ in 0..2 {
            let m = tokio::time::timeout(Duration::from_secs(1), rx.recv())
                .await
                .unwrap()
                .unwrap();
            got.push(m);
        }
        got.sort();
        assert_eq!(got, vec![(1, "a"), (2, "b")]);
        assert_eq!(t0.elapsed(), Duration::from_millis(100));
        let s = net.stats();
        assert_eq!(
            (s.received, s.delivered, s.delayed, s.dropped()),
            (2, 2, 2, 0)
        );
    }

    #[tokio::test(start_paused = true)]
    async fn jitter_reorders_and_counts_match() {
        let cfg = NetemConfig {
            delay_ms: 10.0,
            jitter_ms: 50.0,
            loss: 0.3,
            duplicate: 0.1,
            ..NetemConfig::default()
        };
        let (net, mut rx) = Netem::new(cfg, 42, 0, Instant::now());
        for i in 0..500u32 {
            net.push(1, i);
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
        let mut got = vec![];
        while let Ok((_, m)) = rx.try_recv() {
            got.push(m);
        }
        let s = net.stats();
        assert_eq!(s.received, 500);
        assert_eq!(got.len() as u64, s.delivered);
        assert_eq!(s.delivered, 500 - s.dropped_loss + s.duplicated);
        assert!(s.dropped_loss > 100 && s.dropped_loss < 200, "{s:?}");
        assert!(
            got.windows(2).any(|w| w[0] > w[1]),
            "jitter never reordered"
        );
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn fixed_delay_keeps_order_duplicates_included() {
        let cfg = NetemConfig {
            delay_ms: 5.0,
            duplicate: 0.3,
            ..NetemConfig::default()
        };
        let (net, mut rx) = Netem::new(cfg, 9, 0, Instant::now());
        for i in 0..300u32 {
            net.push(1, i);
        }
        let mut got = vec![];
        while got.len() < 300 {
            let (_, m) = tokio::time::timeout(Duration::from_secs(5), rx.recv())
                .await
                .expect("delivered in time")
                .expect("open");
            got.push(m);
        }
        let dups = net.stats().duplicated as usize;
        assert!(dups > 40, "{dups} duplicates");
        let deadline = tokio::time::sleep(Duration::from_millis(50));
        tokio::pin!(deadline);
        loop {
            tokio::select! {
                Some((_, m)) = rx.recv() => got.push(m),
                _ = &mut deadline => break,
            }
        }
        assert_eq!(got.len(), 300 + dups);
        assert!(
            got.windows(2).all(|w| w[0] <= w[1]),
            "reordered without jitter"
        );
    }

    #[tokio::test(start_paused = true)]
    async fn same_seed_same_drops() {
        async fn run() -> Vec<u32> {
            let cfg = NetemConfig {
                loss: 0.5,
                ..NetemConfig::default()
            };
            let (net, mut rx) = Netem::new(cfg, 5, 3, Instant::now());
            for i in 0..100u32 {
                net.push(0, i);
            }
            let mut got = vec![];
            while let Ok((_, m)) = rx.try_recv() {
                got.push(m);
            }
            got
        }
        let a = run().await;
        assert_eq!(a, run().await);
        assert!(a.len() > 20 && a.len() < 80);
    }

    #[tokio::test(start_paused = true)]
    async fn partition_heals_on_time() {
        let cfg = NetemConfig {
            partitions: vec![Partition {
                start_ms: 0,
                end_ms: Some(3000),
                groups: vec![vec![0], vec![1]],
            }],
            ..NetemConfig::default()
        };
        let (net, mut rx) = Netem::new(cfg, 1, 0, Instant::now());
        net.push(1, 1);
        assert!(rx.try_recv().is_err());
        tokio::time::sleep(Duration::from_millis(3000)).await;
        net.push(1, 2);
        assert_eq!(rx.try_recv().unwrap(), (1, 2));
        assert_eq!(net.stats().dropped_partition, 1);
    }
}
