//! The CBBA consensus decision table (Choi, Brunet & How 2009, Table 1).
//!
//! Receiver i gets from sender k its view (y_kj, z_kj, s_k) of task j and
//! compares with its own (y_ij, z_ij, s_i). m and n stand for agents other
//! than i and k (n also ≠ m). "k outbids" compares bids with ties to the
//! lower agent id.
//!
//! | row | z_kj | z_ij | action |
//! |----:|------|------|--------|
//! | 1 | k | i | update if y_kj outbids y_ij |
//! | 2 | k | k | update |
//! | 3 | k | m | update if s_km > s_im or y_kj outbids y_ij |
//! | 4 | k | none | update |
//! | 5 | i | i | leave |
//! | 6 | i | k | reset |
//! | 7 | i | m | reset if s_km > s_im |
//! | 8 | i | none | leave |
//! | 9 | m | i | update if s_km > s_im and y_kj outbids y_ij |
//! | 10 | m | k | update if s_km > s_im, else reset |
//! | 11 | m | m | update if s_km > s_im |
//! | 12 | m | n | update if s_km > s_im and s_kn > s_in; update if s_km > s_im and y_kj outbids y_ij; reset if s_kn > s_in and s_im > s_km |
//! | 13 | m | none | update if s_km > s_im |
//! | 14 | none | i | leave |
//! | 15 | none | k | update |
//! | 16 | none | m | update if s_km > s_im |
//! | 17 | none | none | leave |
//!
//! Update: (y_ij, z_ij) ← (y_kj, z_kj). Reset: (y_ij, z_ij) ← (0, none).

/// What the receiver does with its entry (y_ij, z_ij) for one task: named
/// for the entry so it is not taken for the agent process's `agent::Action`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EntryAction {
    /// Take the sender's bid and winner.
    Update,
    /// Forget the task: no winner, bid 0.
    Reset,
    /// Keep the receiver's own entry.
    Leave,
}

/// The table's row (1..=17) and its action.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Decision {
    pub row: u8,
    pub action: EntryAction,
}

/// One side's view of one task: bid, winner, and its timestamp vector.
#[derive(Debug, Clone, Copy)]
pub struct Side<'a> {
    pub y: f64,
    pub z: Option<usize>,
    pub s: &'a [u64],
}

/// `(ya, a)` outbids `(yb, b)`: higher bid, ties to the lower agent id.
pub(crate) fn outbids(ya: f64, a: usize, yb: f64, b: usize) -> bool {
    ya > yb || (ya == yb && a < b)
}

/// Decides receiver `i`'s action on one task given sender `k`'s view.
/// `i != k`; timestamp slices have one entry per agent.
pub fn decide(i: usize, k: usize, sender: Side<'_>, receiver: Side<'_>) -> Decision {
    use EntryAction::*;
    let (sk, si) = (sender.s, receiver.s);
    let newer = |m: usize| sk[m] > si[m];
    let d = |row, action| Decision { row, action };
    // Outbid test between the two winners named (both present when called).
    let k_outbids = || {
        outbids(
            sender.y,
            sender.z.expect("sender winner"),
            receiver.y,
            receiver.z.expect("receiver winner"),
        )
    };
    match (sender.z, receiver.z) {
        (Some(zk), zi) if zk == k => match zi {
            Some(w) if w == i => d(1, if k_outbids() { Update } else { Leave }),
            Some(w) if w == k => d(2, Update),
            Some(m) => d(
                3,
                if newer(m) || k_outbids() {
                    Update
                } else {
                    Leave
                },
            ),
            None => d(4, Update),
        },
        (Some(zk), zi) if zk == i => match zi {
            Some(w) if w == i => d(5, Leave),
            Some(w) if w == k => d(6, Reset),
            Some(m) => d(7, if newer(m) { Reset } else { Leave }),
            None => d(8, Leave),
        },
        (Some(m), zi) => match zi {
            Some(w) if w == i => d(
                9,
                if newer(m) && k_outbids() {
                    Update
                } else {
                    Leave
                },
            ),
            Some(w) if w == k => d(10, if newer(m) { Update } else { Reset }),
            Some(w) if w == m => d(11, if newer(m) { Update } else { Leave }),
            Some(n) => {
                // Two update conditions of the paper's row, kept apart.
                let action = if newer(m) && (newer(n) || k_outbids()) {
                    Update
                } else if newer(n) && si[m] > sk[m] {
                    Reset
                } else {
                    Leave
                };
                d(12, action)
            }
            None => d(13, if newer(m) { Update } else { Leave }),
        },
        (None, zi) => match zi {
            Some(w) if w == i => d(14, Leave),
            Some(w) if w == k => d(15, Update),
            Some(m) => d(16, if newer(m) { Update } else { Leave }),
            None => d(17, Leave),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::EntryAction::*;
    use super::*;

    // Agents: receiver i = 1, sender k = 2, others m = 0, n = 3.
    const I: usize = 1;
    const K: usize = 2;
    const M: usize = 0;
    const N: usize = 3;

    /// Timestamps: `old` = sender knows less about m/n than the receiver,
    /// `new` = more; `eq` = same.
    #[derive(Clone, Copy, Debug)]
    enum T {
        Old,
        Eq,
        New,
    }

    fn stamps(tm: T, tn: T) -> ([u64; 4], [u64; 4]) {
        let v = |t| match t {
            T::Old => 3,
            T::Eq => 5,
            T::New => 8,
        };
        // receiver has 5 for everyone; sender's m and n entries vary.
        let si = [5, 5, 5, 5];
        let sk = [v(tm), 5, 5, v(tn)];
        (sk, si)
    }

    struct Row {
        row: u8,
        zk: Option<usize>,
        yk: f64,
        zi: Option<usize>,
        yi: f64,
        tm: T,
        tn: T,
        want: EntryAction,
    }

    #[allow(clippy::too_many_arguments)]
    fn row(
        row: u8,
        zk: Option<usize>,
        yk: f64,
        zi: Option<usize>,
        yi: f64,
        tm: T,
        tn: T,
        want: EntryAction,
    ) -> Row {
        Row {
            row,
            zk,
            yk,
            zi,
            yi,
            tm,
            tn,
            want,
        }
    }

    #[test]
    fn every_row_and_branch_of_the_table() {
        use T::*;
        let (k, i, m, n) = (Some(K), Some(I), Some(M), Some(N));
        let cases = [
            // 1: k vs i, by bid; equal bids go to the lower id (i = 1 < k = 2).
            row(1, k, 9.0, i, 5.0, Eq, Eq, Update),
            row(1, k, 4.0, i, 5.0, Eq, Eq, Leave),
            row(1, k, 5.0, i, 5.0, Eq, Eq, Leave),
            // 2: k's own word on itself.
            row(2, k, 1.0, k, 9.0, Old, Old, Update),
            // 3: k vs m: newer info on m, or k outbids m.
            row(3, k, 1.0, m, 9.0, New, Eq, Update),
            row(3, k, 10.0, m, 9.0, Old, Eq, Update),
            row(3, k, 1.0, m, 9.0, Old, Eq, Leave),
            row(3, k, 1.0, m, 9.0, Eq, Eq, Leave),
            row(3, k, 9.0, m, 9.0, Old, Eq, Leave), // tie: m = 0 < k = 2
            // 4
            row(4, k, 1.0, None, 0.0, Eq, Eq, Update),
            // 5..8: k thinks i wins.
            row(5, i, 3.0, i, 3.0, New, New, Leave),
            row(6, i, 3.0, k, 4.0, Eq, Eq, Reset),
            row(7, i, 3.0, m, 4.0, New, Eq, Reset),
            row(7, i, 3.0, m, 4.0, Eq, Eq, Leave),
            row(7, i, 3.0, m, 4.0, Old, Eq, Leave),
            row(8, i, 3.0, None, 0.0, New, New, Leave),
            // 9: k thinks m wins, i thinks i wins.
            row(9, m, 9.0, i, 5.0, New, Eq, Update),
            row(9, m, 9.0, i, 5.0, Eq, Eq, Leave),
            row(9, m, 4.0, i, 5.0, New, Eq, Leave),
            row(9, m, 5.0, i, 5.0, New, Eq, Update), // tie: m = 0 < i = 1
            // 10
            row(10, m, 1.0, k, 9.0, New, Eq, Update),
            row(10, m, 1.0, k, 9.0, Eq, Eq, Reset),
            row(10, m, 1.0, k, 9.0, Old, Eq, Reset),
            // 11
            row(11, m, 1.0, m, 9.0, New, Eq, Update),
            row(11, m, 1.0, m, 9.0, Eq, Eq, Leave),
            // 12: k thinks m, i thinks n.
            row(12, m, 1.0, n, 9.0, New, New, Update),
            row(12, m, 10.0, n, 9.0, New, Eq, Update),
            row(12, m, 9.0, n, 9.0, New, Eq, Update), // tie: m = 0 < n = 3
            row(12, m, 1.0, n, 9.0, New, Eq, Leave),
            row(12, m, 1.0, n, 9.0, Old, New, Reset),
            row(12, m, 1.0, n, 9.0, Eq, New, Leave),
            row(12, m, 10.0, n, 9.0, Old, Eq, Leave),
            row(12, m, 10.0, n, 9.0, Eq, Eq, Leave),
            // 13
            row(13, m, 1.0, None, 0.0, New, Eq, Update),
            row(13, m, 1.0, None, 0.0, Eq, Eq, Leave),
            // 14..17: k knows no winner.
            row(14, None, 0.0, i, 3.0, New, New, Leave),
            row(15, None, 0.0, k, 3.0, Old, Old, Update),
            row(16, None, 0.0, m, 3.0, New, Eq, Update),
            row(16, None, 0.0, m, 3.0, Eq, Eq, Leave),
            row(16, None, 0.0, m, 3.0, Old, Eq, Leave),
            row(17, None, 0.0, None, 0.0, New, New, Leave),
        ];
        let mut seen = [false; 18];
        for c in &cases {
            let (sk, si) = stamps(c.tm, c.tn);
            let got = decide(
                I,
                K,
                Side {
                    y: c.yk,
                    z: c.zk,
                    s: &sk,
                },
                Side {
                    y: c.yi,
                    z: c.zi,
                    s: &si,
                },
            );
            assert_eq!(
                got,
                Decision {
                    row: c.row,
                    action: c.want
                },
                "row {} zk={:?} yk={} zi={:?} yi={} tm={:?} tn={:?}",
                c.row,
                c.zk,
                c.yk,
                c.zi,
                c.yi,
                c.tm,
                c.tn
            );
            seen[c.row as usize] = true;
        }
        assert!(seen[1..].iter().all(|&s| s), "every row covered");
    }

    #[test]
    fn row_12_uses_n_distinct_from_m() {
        // With five agents: m = 3, n = 4 instead; the roles must not depend on ids.
        let sk = [0, 0, 0, 9, 9];
        let si = [0, 0, 0, 1, 1];
        let got = decide(
            0,
            1,
            Side {
                y: 1.0,
                z: Some(3),
                s: &sk,
            },
            Side {
                y: 2.0,
                z: Some(4),
                s: &si,
            },
        );
        assert_eq!(
            got,
            Decision {
                row: 12,
                action: Update
            }
        );
    }
}
