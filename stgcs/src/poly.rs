//! 4D H-polytopes {x : A x ≤ b} over (x, y, z, t), rows normalised to unit
//! length so that Chebyshev radii are distances and equal hyperplanes have
//! equal rows.

use crate::lp::{solve_lp, LpOutcome};

/// Rows closer than this (after normalisation) are the same hyperplane.
pub(crate) const ROW_TOL: f64 = 1e-9;

#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Poly4 {
    pub a: Vec<[f64; 4]>,
    pub b: Vec<f64>,
}

pub(crate) fn dot(a: &[f64; 4], x: &[f64; 4]) -> f64 {
    a[0] * x[0] + a[1] * x[1] + a[2] * x[2] + a[3] * x[3]
}

pub(crate) fn norm(a: &[f64; 4]) -> f64 {
    dot(a, a).sqrt()
}

/// `a x ≤ b` with `|a| = 1`; `None` for a zero row.
pub(crate) fn normalised(a: [f64; 4], b: f64) -> Option<([f64; 4], f64)> {
    let n = norm(&a);
    if n < 1e-300 {
        return None;
    }
    // `+ 0.0` turns -0.0 into +0.0 (cleaner exports, same rows).
    Some((
        [
            a[0] / n + 0.0,
            a[1] / n + 0.0,
            a[2] / n + 0.0,
            a[3] / n + 0.0,
        ],
        b / n + 0.0,
    ))
}

pub(crate) fn same_row(a: &[f64; 4], b: f64, c: &[f64; 4], d: f64) -> bool {
    (0..4).all(|k| (a[k] - c[k]).abs() <= ROW_TOL) && (b - d).abs() <= ROW_TOL * (1.0 + b.abs())
}

impl Poly4 {
    /// The box lo ≤ x ≤ hi.
    pub fn from_box(lo: [f64; 4], hi: [f64; 4]) -> Poly4 {
        let mut p = Poly4 {
            a: Vec::new(),
            b: Vec::new(),
        };
        for k in 0..4 {
            let mut e = [0.0; 4];
            e[k] = 1.0;
            p.push(e, hi[k]);
            e[k] = -1.0;
            p.push(e, -lo[k]);
        }
        p
    }

    /// Adds `a x ≤ b` (normalised), skipping exact duplicates.
    pub fn push(&mut self, a: [f64; 4], b: f64) {
        if let Some((a, b)) = normalised(a, b) {
            if !self
                .a
                .iter()
                .zip(&self.b)
                .any(|(c, &d)| same_row(&a, b, c, d))
            {
                self.a.push(a);
                self.b.push(b);
            }
        }
    }

    fn le_rows(&self) -> Vec<(Vec<f64>, f64)> {
        self.a
            .iter()
            .zip(&self.b)
            .map(|(a, &b)| (a.to_vec(), b))
            .collect()
    }

    /// Radius of the largest inscribed 4D ball; `None` when empty (or unresolved).
    pub fn chebyshev_radius(&self) -> Option<f64> {
        let mut le: Vec<(Vec<f64>, f64)> = self
            .a
            .iter()
            .zip(&self.b)
            .map(|(a, &b)| (vec![a[0], a[1], a[2], a[3], 1.0], b))
            .collect();
        le.push((vec![0.0, 0.0, 0.0, 0.0, -1.0], 0.0));
        // Cap the radius so the LP stays bounded even for an unbounded input.
        le.push((vec![0.0, 0.0, 0.0, 0.0, 1.0], 1e6));
        match solve_lp(5, &[0.0, 0.0, 0.0, 0.0, -1.0], &[], &le) {
            LpOutcome::Optimal { value, .. } => Some(-value),
            _ => None,
        }
    }

    /// max c·x over the polytope (`None` when empty or unresolved).
    pub fn support(&self, c: &[f64; 4]) -> Option<f64> {
        let neg = [-c[0], -c[1], -c[2], -c[3]];
        match solve_lp(4, &neg, &[], &self.le_rows()) {
            LpOutcome::Optimal { value, .. } => Some(-value),
            _ => None,
        }
    }

    /// Axis-aligned bounding box (lo, hi); `None` if any LP fails.
    pub fn bounding_box(&self) -> Option<([f64; 4], [f64; 4])> {
        let mut lo = [0.0; 4];
        let mut hi = [0.0; 4];
        for k in 0..4 {
            let mut e = [0.0; 4];
            e[k] = 1.0;
            hi[k] = self.support(&e)?;
            e[k] = -1.0;
            lo[k] = -self.support(&e)?;
        }
        Some((lo, hi))
    }

    /// Drops rows implied by the others (one LP per row). A row is kept
    /// whenever its LP is unresolved, so the set never grows.
    pub fn remove_redundant(&mut self) {
        let mut i = 0;
        while i < self.a.len() {
            let mut rest = Poly4 {
                a: Vec::with_capacity(self.a.len()),
                b: Vec::with_capacity(self.a.len()),
            };
            for j in 0..self.a.len() {
                if j != i {
                    rest.a.push(self.a[j]);
                    rest.b.push(self.b[j]);
                }
            }
            // Relaxed copy of row i keeps the LP bounded.
            rest.a.push(self.a[i]);
            rest.b.push(self.b[i] + 1.0);
            let redundant = matches!(rest.support(&self.a[i]), Some(v) if v <= self.b[i] + 1e-9);
            if redundant {
                self.a.remove(i);
                self.b.remove(i);
            } else {
                i += 1;
            }
        }
    }
}

/// Chebyshev radius of `p ∩ q` inside the hyperplane `n·x = c` (|n| = 1):
/// positive iff the contact has positive 3D measure.
pub(crate) fn facet_contact_radius(p: &Poly4, q: &Poly4, n: &[f64; 4], c: f64) -> Option<f64> {
    let mut le = Vec::new();
    for (a, &b) in p.a.iter().zip(&p.b).chain(q.a.iter().zip(&q.b)) {
        let an = dot(a, n);
        let proj = [
            a[0] - an * n[0],
            a[1] - an * n[1],
            a[2] - an * n[2],
            a[3] - an * n[3],
        ];
        let pn = norm(&proj);
        if pn < 1e-9 {
            // Parallel to the hyperplane: a constant on it, holds or not.
            if an * c > b + 1e-9 {
                return None;
            }
            continue;
        }
        le.push((vec![a[0], a[1], a[2], a[3], pn], b));
    }
    le.push((vec![0.0, 0.0, 0.0, 0.0, -1.0], 0.0));
    le.push((vec![0.0, 0.0, 0.0, 0.0, 1.0], 1e6));
    let eq = vec![(vec![n[0], n[1], n[2], n[3], 0.0], c)];
    let out = solve_lp(5, &[0.0, 0.0, 0.0, 0.0, -1.0], &eq, &le);
    match out {
        LpOutcome::Optimal { value, .. } => Some(-value),
        _ => None,
    }
}
