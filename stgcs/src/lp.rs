//! Small linear programs over 4D (and 5D) H-polytopes, solved exactly by
//! a revised simplex method on the dual.
//!
//! The primal is `min cᵀx` over free x ∈ Rⁿ s.t. `G x ≤ h` (equalities are
//! two opposite rows). Its dual in standard form is `min hᵀy` s.t.
//! `Gᵀ y = −c`, `y ≥ 0`: only n equality rows, so a basis is n of the
//! polytope's rows, and the simplex multipliers π = B⁻ᵀ h_B are the primal
//! vertex — the point where those rows are tight. The answer is therefore
//! a vertex to floating-point accuracy, not an interior-point estimate
//! 1e-7 inside the set: bounding boxes built from it are exact, so two sets
//! touching along a facet are seen touching (an interior-point LP shrank
//! every bounding box by ~1e-7 and lost those contacts).
//!
//! Phase 1 uses n artificial columns; Bland's rule (smallest index enters,
//! smallest basic index leaves on ties) prevents cycling on the heavily
//! degenerate vertices of boxes cut by moving obstacles. Each iteration
//! refactors the n × n basis (n ≤ 5), so round-off does not accumulate.

use nalgebra::{DMatrix, DVector};

/// Outcome of one LP.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum LpOutcome {
    Optimal {
        x: Vec<f64>,
        value: f64,
    },
    Infeasible,
    /// Unbounded or numerically unresolved.
    Unknown,
}

/// Reduced costs below −RC_TOL enter the basis.
const RC_TOL: f64 = 1e-10;
/// Pivot entries at most this are treated as zero.
const PIV_TOL: f64 = 1e-10;
/// Phase 1 ends feasible when the artificials sum to at most this.
const FEAS_TOL: f64 = 1e-8;

enum Phase {
    Optimal(Vec<usize>),
    Unbounded,
    Singular,
}

/// Revised simplex for `min cost·y`, `a y = b`, `y ≥ 0`, from a feasible
/// `basis`; columns `>= allowed` never enter.
fn simplex(
    a: &DMatrix<f64>,
    b: &DVector<f64>,
    cost: &[f64],
    mut basis: Vec<usize>,
    allowed: usize,
) -> Phase {
    let n = a.nrows();
    // Bland's rule terminates; the cap only guards against round-off loops.
    let max_iter = 50 * (a.ncols() + n) + 100;
    for _ in 0..max_iter {
        let bm = DMatrix::from_fn(n, n, |i, j| a[(i, basis[j])]);
        let lu = bm.clone().lu();
        let Some(xb) = lu.solve(b) else {
            return Phase::Singular;
        };
        let cb = DVector::from_fn(n, |j, _| cost[basis[j]]);
        let Some(pi) = bm.transpose().lu().solve(&cb) else {
            return Phase::Singular;
        };
        let entering = (0..allowed).find(|j| {
            !basis.contains(j)
                && cost[*j] - a.column(*j).dot(&pi) < -RC_TOL * (1.0 + cost[*j].abs())
        });
        let Some(q) = entering else {
            return Phase::Optimal(basis);
        };
        let Some(d) = lu.solve(&a.column(q).into_owned()) else {
            return Phase::Singular;
        };
        let mut leave: Option<(usize, f64)> = None;
        for i in 0..n {
            if d[i] > PIV_TOL {
                let theta = xb[i].max(0.0) / d[i];
                let better = match leave {
                    None => true,
                    Some((l, t)) => {
                        theta < t - 1e-14 * (1.0 + t)
                            || (theta <= t + 1e-14 * (1.0 + t) && basis[i] < basis[l])
                    }
                };
                if better {
                    leave = Some((i, theta));
                }
            }
        }
        match leave {
            None => return Phase::Unbounded,
            Some((i, _)) => basis[i] = q,
        }
    }
    Phase::Singular
}

/// `min cᵀx` s.t. `eq` rows (`a·x = b`) and `le` rows (`a·x ≤ b`); `n` variables.
pub(crate) fn solve_lp(
    n: usize,
    c: &[f64],
    eq: &[(Vec<f64>, f64)],
    le: &[(Vec<f64>, f64)],
) -> LpOutcome {
    // Rows of G: every ≤ row, and each equality as two opposite rows.
    let mut rows: Vec<(&[f64], f64, f64)> = Vec::new();
    for (a, b) in le {
        rows.push((a, *b, 1.0));
    }
    for (a, b) in eq {
        rows.push((a, *b, 1.0));
        rows.push((a, *b, -1.0));
    }
    let m = rows.len();
    if rows
        .iter()
        .any(|(a, b, _)| a.len() != n || !b.is_finite() || a.iter().any(|v| !v.is_finite()))
        || c.len() != n
        || c.iter().any(|v| !v.is_finite())
    {
        return LpOutcome::Unknown;
    }
    // Standard-form dual: columns 0..m are the rows of G, m..m+n artificials.
    let rhs = DVector::from_fn(n, |i, _| -c[i]);
    let a = DMatrix::from_fn(n, m + n, |i, j| {
        if j < m {
            rows[j].2 * rows[j].0[i]
        } else if j - m == i {
            if rhs[i] < 0.0 {
                -1.0
            } else {
                1.0
            }
        } else {
            0.0
        }
    });
    let h: Vec<f64> = rows.iter().map(|(_, b, s)| s * b).collect();
    // Phase 1: minimise the artificials.
    let mut cost1 = vec![0.0; m + n];
    for v in cost1.iter_mut().skip(m) {
        *v = 1.0;
    }
    let mut basis = match simplex(&a, &rhs, &cost1, (m..m + n).collect(), m + n) {
        Phase::Optimal(b) => b,
        _ => return LpOutcome::Unknown,
    };
    let bm = DMatrix::from_fn(n, n, |i, j| a[(i, basis[j])]);
    let Some(xb) = bm.clone().lu().solve(&rhs) else {
        return LpOutcome::Unknown;
    };
    let infeas: f64 = (0..n).filter(|&i| basis[i] >= m).map(|i| xb[i].abs()).sum();
    if infeas > FEAS_TOL * (1.0 + rhs.amax()) {
        // The dual is infeasible: the primal is unbounded (or empty).
        return LpOutcome::Unknown;
    }
    // Drive zero-level artificials out of the basis.
    for i in 0..n {
        if basis[i] < m {
            continue;
        }
        let bm = DMatrix::from_fn(n, n, |r, k| a[(r, basis[k])]);
        let lu = bm.lu();
        let swap = (0..m).filter(|j| !basis.contains(j)).find(|&j| {
            lu.solve(&a.column(j).into_owned())
                .is_some_and(|d| d[i].abs() > 1e-9)
        });
        match swap {
            Some(j) => basis[i] = j,
            // Rank-deficient rows: the primal is unbounded along some axis.
            None => return LpOutcome::Unknown,
        }
    }
    let mut cost2 = h.clone();
    cost2.extend(std::iter::repeat_n(0.0, n));
    match simplex(&a, &rhs, &cost2, basis, m) {
        Phase::Optimal(basis) => {
            let bm = DMatrix::from_fn(n, n, |i, j| a[(i, basis[j])]);
            let cb = DVector::from_fn(n, |j, _| cost2[basis[j]]);
            match bm.transpose().lu().solve(&cb) {
                Some(pi) => {
                    let x: Vec<f64> = pi.iter().map(|v| v + 0.0).collect();
                    let value = x.iter().zip(c).map(|(x, c)| x * c).sum();
                    LpOutcome::Optimal { x, value }
                }
                None => LpOutcome::Unknown,
            }
        }
        // The dual is unbounded below: the primal is empty.
        Phase::Unbounded => LpOutcome::Infeasible,
        Phase::Singular => LpOutcome::Unknown,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit_box(n: usize) -> Vec<(Vec<f64>, f64)> {
        let mut le = Vec::new();
        for k in 0..n {
            let mut e = vec![0.0; n];
            e[k] = 1.0;
            le.push((e.clone(), 1.0));
            e[k] = -1.0;
            le.push((e, 0.0));
        }
        le
    }

    #[test]
    fn box_vertex_is_exact() {
        let le = unit_box(4);
        match solve_lp(4, &[-1.0, -2.0, 0.5, 0.0], &[], &le) {
            LpOutcome::Optimal { x, value } => {
                assert_eq!(&x[..3], &[1.0, 1.0, 0.0]);
                assert_eq!(value, -3.0);
            }
            o => panic!("{o:?}"),
        }
    }

    #[test]
    fn empty_and_unbounded() {
        let mut le = unit_box(2);
        le.push((vec![1.0, 1.0], -0.5));
        assert_eq!(solve_lp(2, &[1.0, 0.0], &[], &le), LpOutcome::Infeasible);
        let half = vec![(vec![1.0, 0.0], 1.0), (vec![0.0, 1.0], 1.0)];
        assert_eq!(solve_lp(2, &[1.0, 0.0], &[], &half), LpOutcome::Unknown);
    }

    #[test]
    fn equalities_and_a_cut() {
        // min -x - y on the unit square with x + y <= 1.5 and x = 0.75.
        let mut le = unit_box(2);
        le.push((vec![1.0, 1.0], 1.5));
        let eq = vec![(vec![1.0, 0.0], 0.75)];
        match solve_lp(2, &[-1.0, -1.0], &eq, &le) {
            LpOutcome::Optimal { x, value } => {
                assert!((x[0] - 0.75).abs() < 1e-14 && (x[1] - 0.75).abs() < 1e-14);
                assert!((value + 1.5).abs() < 1e-14);
            }
            o => panic!("{o:?}"),
        }
    }
}
