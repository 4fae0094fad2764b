//! The per-link fault model: a pure function of (rng state, time).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use scenario::NetemConfig;
use std::time::Duration;

/// Why a message was dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum DropReason {
    /// An active partition separates `src` and `dst`.
    Partition,
    /// Bernoulli loss.
    Loss,
    /// Gilbert-Elliott (bursty) loss.
    Burst,
}

/// What the link does with one message.
#[derive(Debug, Clone, PartialEq)]
pub enum Decision {
    Drop(DropReason),
    /// Deliver one copy per delay (two when duplicated), each after that
    /// delay from arrival.
    Deliver {
        delays: Vec<Duration>,
        /// Whether the first copy was held back for reordering.
        reordered: bool,
    },
}

/// Seed of link `src → dst` under a mission seed (SplitMix64 mixing, so
/// neighbouring ids give unrelated streams).
pub fn link_seed(mission_seed: u64, src: usize, dst: usize) -> u64 {
    let mut x = mission_seed
        ^ (src as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (dst as u64)
            .wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
            .rotate_left(17);
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// The fault model of one directed link `src → dst`.
#[derive(Debug, Clone)]
pub struct LinkModel {
    /// Sending agent.
    pub src: usize,
    /// Receiving agent.
    pub dst: usize,
    cfg: NetemConfig,
    rng: ChaCha8Rng,
    /// Gilbert-Elliott state: true = bad.
    bad: bool,
}

impl LinkModel {
    /// A link with the (validated) settings `cfg`, seeded from
    /// ([`link_seed`] of) the mission seed and the two ids.
    pub fn new(cfg: NetemConfig, mission_seed: u64, src: usize, dst: usize) -> Self {
        LinkModel {
            src,
            dst,
            cfg,
            rng: ChaCha8Rng::seed_from_u64(link_seed(mission_seed, src, dst)),
            bad: false,
        }
    }

    /// Whether this link can never drop, delay or duplicate (so callers may
    /// bypass the timers).
    pub fn is_perfect(&self) -> bool {
        let c = &self.cfg;
        c.delay_ms == 0.0
            && c.jitter_ms == 0.0
            && c.loss == 0.0
            && c.duplicate == 0.0
            && c.reorder == 0.0
            && c.gilbert_elliott.is_none()
            && !c
                .partitions
                .iter()
                .any(|p| !p.same_side(self.src, self.dst))
    }

    /// Extra hold-back of a reordered message (ms).
    fn reorder_ms(&self) -> f64 {
        if self.cfg.reorder_ms > 0.0 {
            self.cfg.reorder_ms
        } else {
            (2.0 * self.cfg.delay_ms + self.cfg.jitter_ms).max(10.0)
        }
    }

    /// Decides the fate of the next message, which arrives `elapsed` after
    /// the receiver started. Always draws exactly seven random numbers, so
    /// the stream does not depend on earlier outcomes.
    pub fn decide(&mut self, elapsed: Duration) -> Decision {
        let u: [f64; 7] = std::array::from_fn(|_| self.rng.gen::<f64>());
        let elapsed_ms = elapsed.as_millis().min(u64::MAX as u128) as u64;

        // The chain steps on every message, even one a partition eats.
        let burst_lost = match &self.cfg.gilbert_elliott {
            Some(ge) => {
                let p_loss = if self.bad { ge.loss_bad } else { ge.loss_good };
                let lost = u[1] < p_loss;
                let p_switch = if self.bad {
                    ge.p_bad_good
                } else {
                    ge.p_good_bad
                };
                if u[2] < p_switch {
                    self.bad = !self.bad;
                }
                lost
            }
            None => false,
        };
        if self
            .cfg
            .partitions
            .iter()
            .any(|p| p.active(elapsed_ms) && !p.same_side(self.src, self.dst))
        {
            return Decision::Drop(DropReason::Partition);
        }
        if u[0] < self.cfg.loss {
            return Decision::Drop(DropReason::Loss);
        }
        if burst_lost {
            return Decision::Drop(DropReason::Burst);
        }
        let reordered = u[4] < self.cfg.reorder;
        let mut first = self.cfg.delay_ms + u[3] * self.cfg.jitter_ms;
        if reordered {
            first += self.reorder_ms();
        }
        let mut delays = vec![ms(first)];
        if u[5] < self.cfg.duplicate {
            delays.push(ms(self.cfg.delay_ms + u[6] * self.cfg.jitter_ms));
        }
        Decision::Deliver { delays, reordered }
    }
}

fn ms(v: f64) -> Duration {
    Duration::from_secs_f64(v.max(0.0) / 1000.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use scenario::{GilbertElliott, Partition};

    fn cfg() -> NetemConfig {
        NetemConfig::default()
    }

    fn run(model: &mut LinkModel, n: usize) -> Vec<Decision> {
        (0..n)
            .map(|i| model.decide(Duration::from_millis(i as u64)))
            .collect()
    }

    #[test]
    fn perfect_link_delivers_everything_at_once() {
        let mut m = LinkModel::new(cfg(), 1, 0, 1);
        assert!(m.is_perfect());
        for d in run(&mut m, 100) {
            assert_eq!(
                d,
                Decision::Deliver {
                    delays: vec![Duration::ZERO],
                    reordered: false
                }
            );
        }
    }

    #[test]
    fn same_seed_same_decisions_other_link_other_decisions() {
        let c = NetemConfig {
            loss: 0.3,
            jitter_ms: 50.0,
            ..cfg()
        };
        let a = run(&mut LinkModel::new(c.clone(), 7, 0, 1), 200);
        let b = run(&mut LinkModel::new(c.clone(), 7, 0, 1), 200);
        let reverse = run(&mut LinkModel::new(c.clone(), 7, 1, 0), 200);
        let other_seed = run(&mut LinkModel::new(c, 8, 0, 1), 200);
        assert_eq!(a, b);
        assert_ne!(a, reverse);
        assert_ne!(a, other_seed);
    }

    #[test]
    fn bernoulli_loss_rate_is_close_to_p() {
        let c = NetemConfig { loss: 0.3, ..cfg() };
        let mut m = LinkModel::new(c, 3, 2, 0);
        let n = 20_000;
        let lost = run(&mut m, n)
            .iter()
            .filter(|d| matches!(d, Decision::Drop(DropReason::Loss)))
            .count();
        let rate = lost as f64 / n as f64;
        assert!((rate - 0.3).abs() < 0.02, "loss rate {rate}");
    }

    #[test]
    fn delays_lie_in_delay_plus_jitter() {
        let c = NetemConfig {
            delay_ms: 100.0,
            jitter_ms: 50.0,
            ..cfg()
        };
        let mut m = LinkModel::new(c, 3, 0, 1);
        let mut min = f64::MAX;
        let mut max: f64 = 0.0;
        for d in run(&mut m, 5000) {
            let Decision::Deliver { delays, reordered } = d else {
                panic!("dropped without loss");
            };
            assert!(!reordered);
            assert_eq!(delays.len(), 1);
            let v = delays[0].as_secs_f64() * 1000.0;
            min = min.min(v);
            max = max.max(v);
        }
        assert!((100.0..101.0).contains(&min), "min {min}");
        assert!((149.0..=150.0).contains(&max), "max {max}");
    }

    #[test]
    fn duplication_and_reordering_rates() {
        let c = NetemConfig {
            delay_ms: 10.0,
            duplicate: 0.2,
            reorder: 0.1,
            reorder_ms: 40.0,
            ..cfg()
        };
        let mut m = LinkModel::new(c, 5, 0, 1);
        let n = 10_000;
        let (mut dup, mut reo) = (0, 0);
        for d in run(&mut m, n) {
            let Decision::Deliver { delays, reordered } = d else {
                panic!("dropped without loss");
            };
            if delays.len() == 2 {
                dup += 1;
                assert_eq!(delays[1], Duration::from_millis(10));
            }
            if reordered {
                reo += 1;
                assert_eq!(delays[0], Duration::from_millis(50));
            } else {
                assert_eq!(delays[0], Duration::from_millis(10));
            }
        }
        assert!((dup as f64 / n as f64 - 0.2).abs() < 0.02);
        assert!((reo as f64 / n as f64 - 0.1).abs() < 0.02);
    }

    #[test]
    fn gilbert_elliott_losses_come_in_bursts() {
        // Stationary bad fraction p_gb / (p_gb + p_bg) = 0.2; mean burst 1 / p_bg = 5.
        let c = NetemConfig {
            gilbert_elliott: Some(GilbertElliott {
                p_good_bad: 0.05,
                p_bad_good: 0.2,
                loss_good: 0.0,
                loss_bad: 1.0,
            }),
            ..cfg()
        };
        let mut m = LinkModel::new(c, 11, 0, 1);
        let lost: Vec<bool> = run(&mut m, 50_000)
            .iter()
            .map(|d| matches!(d, Decision::Drop(DropReason::Burst)))
            .collect();
        let rate = lost.iter().filter(|&&l| l).count() as f64 / lost.len() as f64;
        assert!((rate - 0.2).abs() < 0.03, "burst loss rate {rate}");
        let bursts = lost.windows(2).filter(|w| !w[0] && w[1]).count();
        let mean_burst = lost.iter().filter(|&&l| l).count() as f64 / bursts as f64;
        assert!((mean_burst - 5.0).abs() < 0.8, "mean burst {mean_burst}");
    }

    #[test]
    fn partitions_drop_across_groups_only_while_active() {
        let c = NetemConfig {
            partitions: vec![Partition {
                start_ms: 100,
                end_ms: Some(200),
                groups: vec![vec![0, 1], vec![2]],
            }],
            ..cfg()
        };
        let mut across = LinkModel::new(c.clone(), 1, 2, 0);
        let mut inside = LinkModel::new(c, 1, 1, 0);
        assert!(!across.is_perfect());
        assert!(inside.is_perfect());
        for (t, blocked) in [
            (0, false),
            (99, false),
            (100, true),
            (199, true),
            (200, false),
        ] {
            let d = across.decide(Duration::from_millis(t));
            assert_eq!(d == Decision::Drop(DropReason::Partition), blocked, "t={t}");
            assert!(matches!(
                inside.decide(Duration::from_millis(t)),
                Decision::Deliver { .. }
            ));
        }
    }

    #[test]
    fn a_partition_does_not_shift_later_decisions() {
        let base = NetemConfig { loss: 0.5, ..cfg() };
        let parted = NetemConfig {
            partitions: vec![Partition {
                start_ms: 0,
                end_ms: Some(50),
                groups: vec![vec![0], vec![1]],
            }],
            ..base.clone()
        };
        let a = run(&mut LinkModel::new(base, 9, 0, 1), 200);
        let b = run(&mut LinkModel::new(parted, 9, 0, 1), 200);
        assert!(b[..50]
            .iter()
            .all(|d| *d == Decision::Drop(DropReason::Partition)));
        assert_eq!(a[50..], b[50..]);
    }
}
