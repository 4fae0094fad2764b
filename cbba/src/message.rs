//! The consensus message and its validation.

use serde::{Deserialize, Serialize};

/// What an agent tells its neighbours: its whole (y, z, s) view.
///
/// "No winner" is `y[j] == 0.0` and `z[j] == None`; every other entry has
/// `y[j] > 0` and `z[j] == Some(id)`. `s[sender] == counter`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CbbaMessage {
    pub sender: usize,
    /// The sender's message counter (strictly increasing per sender).
    pub counter: u64,
    /// Winning bid per task, as the sender knows it.
    pub y: Vec<f64>,
    /// Winner per task, as the sender knows it.
    pub z: Vec<Option<usize>>,
    /// Logical timestamp per agent: highest counter of that agent known to the sender.
    pub s: Vec<u64>,
}

/// Why a message is malformed (the agent counts and drops these).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Invalid {
    #[error("sender {sender} out of range (n_agents = {n_agents})")]
    Sender { sender: usize, n_agents: usize },
    #[error("{field} has length {got}, expected {expected}")]
    Length {
        field: &'static str,
        got: usize,
        expected: usize,
    },
    #[error("bid for task {task} is {value}: must be finite and >= 0")]
    Bid { task: usize, value: f64 },
    #[error("winner of task {task} is agent {winner}, out of range (n_agents = {n_agents})")]
    Winner {
        task: usize,
        winner: usize,
        n_agents: usize,
    },
    #[error("task {task}: bid {bid} with winner {winner:?} (no winner iff bid 0)")]
    NoWinner {
        task: usize,
        bid: f64,
        winner: Option<usize>,
    },
    #[error("s[sender] = {stamp} differs from counter {counter}")]
    Stamp { stamp: u64, counter: u64 },
}

impl CbbaMessage {
    /// Checks lengths, ids, bids and the no-winner convention.
    pub fn validate(&self, n_agents: usize, n_tasks: usize) -> Result<(), Invalid> {
        if self.sender >= n_agents {
            return Err(Invalid::Sender {
                sender: self.sender,
                n_agents,
            });
        }
        for (field, got, expected) in [
            ("y", self.y.len(), n_tasks),
            ("z", self.z.len(), n_tasks),
            ("s", self.s.len(), n_agents),
        ] {
            if got != expected {
                return Err(Invalid::Length {
                    field,
                    got,
                    expected,
                });
            }
        }
        for (task, (&bid, &winner)) in self.y.iter().zip(&self.z).enumerate() {
            if !bid.is_finite() || bid < 0.0 {
                return Err(Invalid::Bid { task, value: bid });
            }
            match winner {
                Some(w) if w >= n_agents => {
                    return Err(Invalid::Winner {
                        task,
                        winner: w,
                        n_agents,
                    })
                }
                Some(_) if bid > 0.0 => {}
                None if bid == 0.0 => {}
                _ => return Err(Invalid::NoWinner { task, bid, winner }),
            }
        }
        if self.s[self.sender] != self.counter {
            return Err(Invalid::Stamp {
                stamp: self.s[self.sender],
                counter: self.counter,
            });
        }
        Ok(())
    }

    /// [`digest_of`] this message's (y, z).
    pub fn digest(&self) -> u64 {
        digest_of(&self.y, &self.z)
    }
}

/// FNV-1a over, per task, the bid's IEEE bits then the winner (little
/// endian u64; `u64::MAX` for none): stable across platforms. `-0.0` is
/// hashed as `0.0`.
pub fn digest_of(y: &[f64], z: &[Option<usize>]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |x: u64| {
        for b in x.to_le_bytes() {
            h ^= b as u64;
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    };
    for (bid, w) in y.iter().zip(z) {
        let bid = if *bid == 0.0 { 0.0f64 } else { *bid };
        eat(bid.to_bits());
        eat(w.map_or(u64::MAX, |w| w as u64));
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ok() -> CbbaMessage {
        CbbaMessage {
            sender: 1,
            counter: 7,
            y: vec![0.0, 3.5],
            z: vec![None, Some(0)],
            s: vec![2, 7],
        }
    }

    #[test]
    fn validate_accepts_good_and_names_each_fault() {
        assert_eq!(ok().validate(2, 2), Ok(()));
        let mut m = ok();
        m.sender = 2;
        assert!(matches!(m.validate(2, 2), Err(Invalid::Sender { .. })));
        assert!(matches!(
            ok().validate(2, 3),
            Err(Invalid::Length { field: "y", .. })
        ));
        assert!(matches!(
            ok().validate(3, 2),
            Err(Invalid::Length { field: "s", .. })
        ));
        let mut m = ok();
        m.y[1] = f64::NAN;
        assert!(matches!(
            m.validate(2, 2),
            Err(Invalid::Bid { task: 1, .. })
        ));
        let mut m = ok();
        m.y[1] = -1.0;
        assert!(matches!(m.validate(2, 2), Err(Invalid::Bid { .. })));
        let mut m = ok();
        m.z[1] = Some(5);
        assert!(matches!(m.validate(2, 2), Err(Invalid::Winner { .. })));
        let mut m = ok();
        m.z[0] = Some(1);
        assert!(matches!(
            m.validate(2, 2),
            Err(Invalid::NoWinner { task: 0, .. })
        ));
        let mut m = ok();
        m.z[1] = None;
        assert!(matches!(
            m.validate(2, 2),
            Err(Invalid::NoWinner { task: 1, .. })
        ));
        let mut m = ok();
        m.s[1] = 6;
        assert!(matches!(m.validate(2, 2), Err(Invalid::Stamp { .. })));
    }

    #[test]
    fn digest_is_pinned_and_sensitive() {
        let m = ok();
        // Defined bytes: bid bits then winner, little endian, FNV-1a.
        let mut bytes = Vec::new();
        for (b, w) in [(0.0f64, u64::MAX), (3.5, 0)] {
            bytes.extend_from_slice(&b.to_bits().to_le_bytes());
            bytes.extend_from_slice(&w.to_le_bytes());
        }
        let d = m.digest();
        assert_eq!(d, scenario::fnv1a(&bytes));
        assert_eq!(d, digest_of(&[-0.0, 3.5], &[None, Some(0)]));
        assert_ne!(d, digest_of(&[0.0, 3.5], &[None, Some(1)]));
        assert_ne!(d, digest_of(&[0.0, 3.5000001], &[None, Some(0)]));
        assert_ne!(
            digest_of(&[1.0, 0.0], &[Some(0), None]),
            digest_of(&[0.0, 1.0], &[None, Some(0)])
        );
    }
}
