//! Input hardening that holds whatever the transport (issue 13): bounds a
//! well-formed message must also respect before it reaches consensus.
//!
//! **Counters follow the clock.** Every agent publishes with counter
//! `max(previous + 1, its unix ms)` (see `Node::publish`), so no honest
//! agent's counter, nor any timestamp or gossip counter relayed about it,
//! is above the receiver's unix clock plus [`InputLimits::clock_slack_ms`]
//! (skew between hosts, bursts above one message per ms). A value above
//! that is forged or broken: the whole message is rejected. So a forged
//! counter can hold an agent's real messages stale for at most the slack,
//! after which its clock-tracking counters pass it again; a counter pinned
//! near 2^64 is never accepted. This bound is also what an agent's own
//! messages allow for gossip about it relayed by others: without
//! authentication a relay may still lie within it (mTLS is not built).
//!
//! **Bids are bounded by the scenario.** See [`max_bid`].

use crate::wire::{Reject, StateMessage};

/// How far ahead of the receiver's clock a counter may be, by default (ms).
pub const DEFAULT_CLOCK_SLACK_MS: u64 = 2_000;

/// The bounds of [`InputLimits::check`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InputLimits {
    /// Largest lead of a counter over the receiver's unix clock (ms): clock
    /// skew between hosts plus publication bursts. Default
    /// [`DEFAULT_CLOCK_SLACK_MS`]; also how long a forged counter can keep
    /// an agent's real messages stale.
    pub clock_slack_ms: u64,
    /// Largest bid any agent of the scenario can make ([`max_bid`]).
    pub max_bid: f64,
}

impl InputLimits {
    /// The default slack and the scenario's bid bound.
    pub fn from_scenario(s: &scenario::Scenario) -> InputLimits {
        let caps: Vec<usize> = s.agents.iter().map(|a| a.capacity).collect();
        let rewards: Vec<f64> = s.tasks.iter().map(|t| t.reward).collect();
        InputLimits {
            clock_slack_ms: DEFAULT_CLOCK_SLACK_MS,
            max_bid: max_bid(&rewards, &caps, s.planner.bid_warping),
        }
    }

    /// The bid bound must be a number (+∞ would disable the check, NaN reject all).
    pub fn validate(&self) -> Result<(), String> {
        if !self.max_bid.is_finite() || self.max_bid < 0.0 {
            return Err(format!(
                "max_bid is {}: must be finite and >= 0",
                self.max_bid
            ));
        }
        Ok(())
    }

    /// Rejects counters, timestamps and gossip counters above
    /// `now_unix_ms + clock_slack_ms`, and bids above `max_bid` (with a
    /// relative 1e-9 for rounding). Run after [`StateMessage::decode`].
    pub fn check(&self, msg: &StateMessage, now_unix_ms: u64) -> Result<(), Reject> {
        let limit = now_unix_ms.saturating_add(self.clock_slack_ms);
        let stamps = msg.cbba.s.iter().map(|&c| ("timestamp", c));
        let gossip = msg.gossip.iter().map(|g| ("gossip counter", g.counter));
        for (agent, (field, counter)) in stamps.enumerate().chain(gossip.enumerate()) {
            if counter > limit {
                return Err(Reject::AheadOfClock {
                    field,
                    agent,
                    counter,
                    limit,
                });
            }
        }
        let max = self.max_bid * (1.0 + 1e-9) + 1e-9;
        if let Some((task, &bid)) = msg.cbba.y.iter().enumerate().find(|(_, &y)| y > max) {
            return Err(Reject::BidTooHigh {
                task,
                bid,
                max: self.max_bid,
            });
        }
        Ok(())
    }
}

/// The largest bid the scenario permits. A path's score is
/// S(p) = Σ R_j − Σ G with every leg cost G ≥ 0 (non-negative planner
/// weights, checked by the scenario), and a bundle grows only by positive
/// marginal scores, so S(p) > 0 for every held path. With bid warping
/// (default) the first bid is S({j}) ≤ R_j and each later one is capped by
/// the one before: no bid exceeds the largest reward. Without it a bid
/// S(p ⊕ j) − S(p) < Σ_{p ⊕ j} R is below the sum of the largest
/// `max(capacities)` positive rewards.
pub fn max_bid(rewards: &[f64], capacities: &[usize], bid_warping: bool) -> f64 {
    let mut positive: Vec<f64> = rewards.iter().copied().filter(|&r| r > 0.0).collect();
    positive.sort_by(|a, b| b.total_cmp(a));
    if bid_warping {
        positive.first().copied().unwrap_or(0.0)
    } else {
        let cap = capacities.iter().copied().max().unwrap_or(0);
        positive.iter().take(cap).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::{Gossip, WIRE_VERSION};
    use cbba::CbbaMessage;

    const NOW: u64 = 1_765_000_000_000;

    fn msg(counter: u64) -> StateMessage {
        let cbba = CbbaMessage {
            sender: 1,
            counter,
            y: vec![0.0, 40.0],
            z: vec![None, Some(1)],
            s: vec![NOW - 5, counter],
        };
        let digest = cbba.digest();
        StateMessage {
            version: WIRE_VERSION,
            mission_hash: 7,
            mission: "guard".into(),
            incarnation: Default::default(),
            gossip: vec![
                Gossip {
                    counter: NOW - 5,
                    ..Gossip::default()
                },
                Gossip {
                    counter,
                    digest,
                    ..Gossip::default()
                },
            ],
            cbba,
            digest,
            bidding: false,
            plans: 0,
        }
    }

    fn limits() -> InputLimits {
        InputLimits {
            clock_slack_ms: 2_000,
            max_bid: 50.0,
        }
    }

    #[test]
    fn counters_within_the_slack_pass_beyond_are_rejected() {
        let l = limits();
        assert_eq!(l.check(&msg(NOW), NOW), Ok(()));
        assert_eq!(l.check(&msg(NOW + 2_000), NOW), Ok(()));
        for forged in [NOW + 2_001, u64::MAX - 1, u64::MAX] {
            assert!(
                matches!(
                    l.check(&msg(forged), NOW),
                    Err(Reject::AheadOfClock { agent: 1, .. })
                ),
                "counter {forged}"
            );
        }
        // The receiver's clock moving on lets a real counter through again.
        assert_eq!(l.check(&msg(NOW + 2_001), NOW + 1), Ok(()));
        // No overflow when the clock itself is near the top.
        assert_eq!(l.check(&msg(NOW), u64::MAX), Ok(()));
    }

    #[test]
    fn third_party_timestamps_and_gossip_ahead_of_the_clock_are_rejected() {
        let l = limits();
        let mut m = msg(NOW);
        m.cbba.s[0] = NOW + 10_000;
        assert_eq!(
            l.check(&m, NOW),
            Err(Reject::AheadOfClock {
                field: "timestamp",
                agent: 0,
                counter: NOW + 10_000,
                limit: NOW + 2_000
            })
        );
        let mut m = msg(NOW);
        m.gossip[0].counter = u64::MAX;
        assert!(matches!(
            l.check(&m, NOW),
            Err(Reject::AheadOfClock {
                field: "gossip counter",
                agent: 0,
                ..
            })
        ));
    }

    #[test]
    fn bids_above_the_bound_are_rejected() {
        let l = limits();
        let mut m = msg(NOW);
        m.cbba.y[1] = 50.0;
        assert_eq!(l.check(&m, NOW), Ok(()));
        m.cbba.y[1] = 50.01;
        assert!(matches!(
            l.check(&m, NOW),
            Err(Reject::BidTooHigh { task: 1, .. })
        ));
        m.cbba.y[1] = 1e300;
        assert!(l.check(&m, NOW).is_err());
    }

    #[test]
    fn the_bound_follows_warping_and_capacities() {
        let r = [10.0, -3.0, 30.0, 20.0];
        assert_eq!(max_bid(&r, &[2, 1], true), 30.0);
        assert_eq!(max_bid(&r, &[2, 1], false), 50.0);
        assert_eq!(max_bid(&r, &[9], false), 60.0);
        assert_eq!(max_bid(&[], &[3], true), 0.0);
        assert!(limits().validate().is_ok());
        let bad = InputLimits {
            max_bid: f64::INFINITY,
            ..limits()
        };
        assert!(bad.validate().is_err());
    }
}
