//! Lean H-representations of 4D polytopes (sets, junctions, target).
//!
//! Rows are normalised to unit normals; axis-aligned rows collapse to one
//! bound per side and coordinate; a coordinate pinned from both sides (the
//! shared face of two touching sets) becomes one equality; general rows that
//! the axis bounds already imply are dropped (cheap sufficient test: the
//! row's maximum over the bounding box). Fewer rows is a smaller SOCP.

pub(crate) type Row = ([f64; 4], f64);

#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct Poly {
    /// a·x ≤ b
    pub ineq: Vec<Row>,
    /// a·x = b
    pub eq: Vec<Row>,
}

fn tol(b: f64) -> f64 {
    1e-9 * (1.0 + b.abs())
}

/// Reduces `{a x ≤ b (ineq)} ∩ {a x = b (eq)}`; `None` if that is
/// certainly empty (a cheap, incomplete test).
pub(crate) fn reduce<'a>(
    ineq: impl IntoIterator<Item = &'a Row>,
    eq: impl IntoIterator<Item = &'a Row>,
) -> Option<Poly> {
    let mut lo = [f64::NEG_INFINITY; 4];
    let mut hi = [f64::INFINITY; 4];
    let mut general: Vec<Row> = Vec::new();
    let mut eqs: Vec<Row> = Vec::new();
    for &(a, b) in eq {
        let n = norm(&a);
        if n == 0.0 {
            if b.abs() > tol(b) {
                return None;
            }
            continue;
        }
        let (a, b) = (a.map(|v| v / n), b / n);
        if let Some((j, s)) = axis(&a) {
            // s·x_j = b: a bound from both sides.
            let v = s * b;
            lo[j] = lo[j].max(v);
            hi[j] = hi[j].min(v);
        } else {
            eqs.push((a, b));
        }
    }
    for &(a, b) in ineq {
        let n = norm(&a);
        if n == 0.0 {
            if b < -tol(b) {
                return None;
            }
            continue;
        }
        let (a, b) = (a.map(|v| v / n), b / n);
        match axis(&a) {
            Some((j, s)) if s > 0.0 => hi[j] = hi[j].min(b),
            Some((j, _)) => lo[j] = lo[j].max(-b),
            None => general.push((a, b)),
        }
    }
    let mut out = Poly::default();
    for j in 0..4 {
        if hi[j] < lo[j] - tol(hi[j]) {
            return None;
        }
        let mut e = [0.0; 4];
        // Both bounds finite: with one side open, inf <= tol(inf) would hold.
        if hi[j].is_finite() && lo[j].is_finite() && hi[j] - lo[j] <= tol(hi[j]) {
            e[j] = 1.0;
            out.eq.push((e, 0.5 * (lo[j] + hi[j])));
        } else {
            if hi[j].is_finite() {
                e[j] = 1.0;
                out.ineq.push((e, hi[j]));
            }
            if lo[j].is_finite() {
                e[j] = -1.0;
                out.ineq.push((e, -lo[j]));
            }
        }
    }
    // General rows: drop duplicates (keep the tightest), drop rows implied
    // by the box, turn opposite pairs with equal offsets into equalities.
    general.sort_by(cmp_row);
    let mut kept: Vec<Row> = Vec::new();
    for (a, b) in general {
        if let Some(last) = kept.last_mut() {
            if same(&last.0, &a) {
                last.1 = last.1.min(b);
                continue;
            }
        }
        kept.push((a, b));
    }
    let mut used = vec![false; kept.len()];
    for i in 0..kept.len() {
        if used[i] {
            continue;
        }
        let (a, b) = kept[i];
        let (mx, mn) = box_range(&a, &lo, &hi);
        if mn > b + tol(b) {
            return None;
        }
        if mx <= b + tol(b) {
            continue; // implied by the bounds
        }
        let neg = a.map(|v| -v);
        if let Some(k) = (i + 1..kept.len()).find(|&k| !used[k] && same(&kept[k].0, &neg)) {
            let b2 = -kept[k].1; // a·x ≥ b2
            if b < b2 - tol(b) {
                return None;
            }
            if b - b2 <= tol(b) {
                used[k] = true;
                eqs.push((a, 0.5 * (b + b2)));
                continue;
            }
        }
        out.ineq.push((a, b));
    }
    out.eq.extend(eqs);
    Some(out)
}

impl Poly {
    /// The axis-aligned box given by the axis rows (±inf where open): it
    /// contains the polytope.
    pub fn axis_box(&self) -> ([f64; 4], [f64; 4]) {
        let (mut lo, mut hi) = ([f64::NEG_INFINITY; 4], [f64::INFINITY; 4]);
        for (a, b) in &self.ineq {
            match axis(a) {
                Some((j, s)) if s > 0.0 => hi[j] = hi[j].min(*b),
                Some((j, _)) => lo[j] = lo[j].max(-b),
                None => {}
            }
        }
        for (a, b) in &self.eq {
            if let Some((j, s)) = axis(a) {
                lo[j] = lo[j].max(s * b);
                hi[j] = hi[j].min(s * b);
            }
        }
        (lo, hi)
    }

    /// Largest violation of the rows at `x` (≤ 0 inside).
    pub fn violation(&self, x: &[f64; 4]) -> f64 {
        let i = self.ineq.iter().map(|(a, b)| dot(a, x) - b);
        let e = self.eq.iter().map(|(a, b)| (dot(a, x) - b).abs());
        i.chain(e).fold(f64::NEG_INFINITY, f64::max)
    }
}

pub(crate) use crate::poly::{dot, norm};

fn axis(a: &[f64; 4]) -> Option<(usize, f64)> {
    let nz: Vec<usize> = (0..4).filter(|&j| a[j].abs() > 1e-14).collect();
    match nz.as_slice() {
        [j] => Some((*j, a[*j].signum())),
        _ => None,
    }
}

fn same(a: &[f64; 4], b: &[f64; 4]) -> bool {
    (0..4).all(|j| (a[j] - b[j]).abs() <= 1e-12)
}

fn cmp_row(x: &Row, y: &Row) -> std::cmp::Ordering {
    for j in 0..4 {
        match x.0[j].total_cmp(&y.0[j]) {
            std::cmp::Ordering::Equal => {}
            o => return o,
        }
    }
    x.1.total_cmp(&y.1)
}

/// (max, min) of a·x over the box [lo, hi] (±inf when unbounded).
fn box_range(a: &[f64; 4], lo: &[f64; 4], hi: &[f64; 4]) -> (f64, f64) {
    let mut mx = 0.0;
    let mut mn = 0.0;
    for j in 0..4 {
        if a[j] == 0.0 {
            continue;
        }
        let (p, q) = (a[j] * lo[j], a[j] * hi[j]);
        mx += p.max(q);
        mn += p.min(q);
    }
    (mx, mn)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn boxrows(lo: [f64; 4], hi: [f64; 4]) -> Vec<Row> {
        let mut r = Vec::new();
        for j in 0..4 {
            let mut e = [0.0; 4];
            e[j] = 1.0;
            r.push((e, hi[j]));
            e[j] = -1.0;
            r.push((e, -lo[j]));
        }
        r
    }

    #[test]
    fn a_coordinate_open_on_one_side_is_not_an_equality() {
        // A half-space in t only: t <= 5, and a slanted row keeps x bounded.
        let rows = [([0.0, 0.0, 0.0, 1.0], 5.0), ([1.0, 0.0, 0.0, 1.0], 3.0)];
        let p = reduce(rows.iter(), std::iter::empty()).unwrap();
        assert!(p.eq.is_empty(), "{:?}", p.eq);
        assert!(p.violation(&[0.0, 0.0, 0.0, 1.0]) <= 0.0);
    }

    #[test]
    fn touching_boxes_give_an_equality() {
        let a = boxrows([0.0, 0.0, 0.0, 0.0], [1.0, 1.0, 1.0, 10.0]);
        let b = boxrows([1.0, 0.5, 0.0, 0.0], [2.0, 1.0, 1.0, 10.0]);
        let p = reduce(a.iter().chain(b.iter()), std::iter::empty()).unwrap();
        assert_eq!(p.eq, vec![([1.0, 0.0, 0.0, 0.0], 1.0)]);
        assert_eq!(p.ineq.len(), 6);
        assert!(p.violation(&[1.0, 0.7, 0.5, 3.0]) <= 0.0);
        assert!(p.violation(&[1.0, 0.2, 0.5, 3.0]) > 0.0);
    }

    #[test]
    fn disjoint_boxes_are_empty_and_implied_rows_dropped() {
        let a = boxrows([0.0; 4], [1.0; 4]);
        let b = boxrows([2.0, 0.0, 0.0, 0.0], [3.0, 1.0, 1.0, 1.0]);
        assert!(reduce(a.iter().chain(b.iter()), std::iter::empty()).is_none());
        let mut c = a.clone();
        c.push(([1.0, 1.0, 0.0, 0.0], 5.0)); // implied by the box
        c.push(([1.0, 1.0, 0.0, 0.0], 1.5)); // not implied
        c.push(([2.0, 2.0, 0.0, 0.0], 4.0)); // duplicate, looser
        let p = reduce(c.iter(), std::iter::empty()).unwrap();
        assert_eq!(p.ineq.len(), 9);
        let s = std::f64::consts::FRAC_1_SQRT_2;
        assert!(p
            .ineq
            .iter()
            .any(|r| (r.0[0] - s).abs() < 1e-15 && (r.1 - 1.5 * s).abs() < 1e-12));
    }
}
