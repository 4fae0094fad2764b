//! Hand-made GCS problems for the solver tests: 2D box worlds lifted to 4D
//! (each box in x, y times a z slab and a t slab).
#![allow(dead_code)]

use stgcs::{
    GcsOptions, GcsProblem, GcsResult, GcsSet, GcsSettings, GcsSource, GcsTarget, SolveStats,
};

/// How these tests solve a stand-alone problem: the default settings with
/// one rounding round.
pub fn solve_with_stats(p: &GcsProblem) -> (GcsResult, SolveStats) {
    stgcs::gcs_solve(p, &GcsSettings::default().without_escalation())
}

/// [`solve_with_stats`] without the stats.
pub fn solve(p: &GcsProblem) -> GcsResult {
    solve_with_stats(p).0
}

/// A path's restriction with the default settings.
pub fn restriction(p: &GcsProblem, path: &[usize]) -> Option<(f64, Vec<Vec<[f64; 4]>>)> {
    stgcs::solve_restriction(p, path, &GcsSettings::default())
}

pub const Z: [f64; 2] = [0.0, 10.0];
pub const H: f64 = 200.0;

/// {lo ≤ x ≤ hi} for x, y; z in Z, t in [0, H].
pub fn box4(lo: [f64; 2], hi: [f64; 2]) -> GcsSet {
    box4_full([lo[0], lo[1], Z[0], 0.0], [hi[0], hi[1], Z[1], H])
}

pub fn box4_full(lo: [f64; 4], hi: [f64; 4]) -> GcsSet {
    let mut a = Vec::new();
    let mut b = Vec::new();
    for j in 0..4 {
        let mut e = [0.0; 4];
        e[j] = 1.0;
        a.push(e);
        b.push(hi[j]);
        e[j] = -1.0;
        a.push(e);
        b.push(-lo[j]);
    }
    GcsSet { a, b }
}

pub fn contains(s: &GcsSet, x: &[f64; 4], tol: f64) -> bool {
    s.a.iter()
        .zip(&s.b)
        .all(|(a, b)| a.iter().zip(x).map(|(p, q)| p * q).sum::<f64>() <= b + tol)
}

/// Both directions between boxes whose x,y footprints share a segment of
/// positive length.
pub fn grid_edges(cells: &[([f64; 2], [f64; 2])]) -> Vec<(usize, usize)> {
    let mut e = Vec::new();
    for (i, a) in cells.iter().enumerate() {
        for (j, b) in cells.iter().enumerate() {
            if i == j {
                continue;
            }
            let ov = |k: usize| a.1[k].min(b.1[k]) - a.0[k].max(b.0[k]);
            let touch = (0..2).any(|k| ov(k).abs() < 1e-12 && ov(1 - k) > 1e-9);
            if touch {
                e.push((i, j));
            }
        }
    }
    e
}

/// Target s = p + v τ, τ in window.
pub fn moving_target(p: [f64; 3], v: [f64; 3], window: [f64; 2], sets: Vec<usize>) -> GcsTarget {
    GcsTarget {
        a: vec![[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, -1.0]],
        b: vec![window[1], -window[0]],
        a_eq: (0..3)
            .map(|j| {
                let mut r = [0.0; 4];
                r[j] = 1.0;
                r[3] = -v[j];
                r
            })
            .collect(),
        b_eq: p.to_vec(),
        sets,
    }
}

pub fn weights(time: f64, distance: f64, smooth: f64) -> scenario::Weights {
    scenario::Weights {
        time,
        distance,
        smooth,
    }
}

/// Sets whose box contains the point.
pub fn sets_containing(sets: &[GcsSet], x: &[f64; 4]) -> Vec<usize> {
    (0..sets.len())
        .filter(|&i| contains(&sets[i], x, 1e-9))
        .collect()
}

/// A grid world of `nx` × `ny` cells of `size` m, minus the `blocked` cells,
/// source at `from` (t = 0), static target at `to` in [0, H].
pub fn grid_problem(
    nx: usize,
    ny: usize,
    size: f64,
    blocked: &[(usize, usize)],
    from: [f64; 3],
    to: [f64; 3],
) -> GcsProblem {
    let mut cells = Vec::new();
    for i in 0..nx {
        for j in 0..ny {
            if blocked.contains(&(i, j)) {
                continue;
            }
            let lo = [i as f64 * size, j as f64 * size];
            cells.push((lo, [lo[0] + size, lo[1] + size]));
        }
    }
    let sets: Vec<GcsSet> = cells.iter().map(|c| box4(c.0, c.1)).collect();
    let edges = grid_edges(&cells);
    let src = [from[0], from[1], from[2], 0.0];
    let source = GcsSource {
        point: src,
        sets: sets_containing(&sets, &src),
    };
    let tsets = sets_containing(&sets, &[to[0], to[1], to[2], 1.0]);
    GcsProblem {
        order: 3,
        max_speed: 5.0,
        min_dt: 0.05,
        weights: weights(1.0, 0.02, 0.01),
        sets,
        edges,
        source,
        target: moving_target(to, [0.0; 3], [0.0, H], tsets),
        options: GcsOptions {
            rounding_paths: 10,
            rounding_trials: 100,
            seed: 0,
        },
    }
}

/// Every simple path from a source set that ends in a target set.
pub fn simple_paths(p: &GcsProblem) -> Vec<Vec<usize>> {
    fn go(p: &GcsProblem, path: &mut Vec<usize>, out: &mut Vec<Vec<usize>>) {
        let v = *path.last().unwrap();
        if p.target.sets.contains(&v) {
            out.push(path.clone());
        }
        for &(a, b) in &p.edges {
            if a == v && !path.contains(&b) {
                path.push(b);
                go(p, path, out);
                path.pop();
            }
        }
    }
    let mut out = Vec::new();
    for &s in &p.source.sets {
        go(p, &mut vec![s], &mut out);
    }
    out
}

/// Spec cost of a trajectory, computed here independently of the solver.
pub fn spec_cost(p: &GcsProblem, curves: &[Vec<[f64; 4]>]) -> f64 {
    let w = &p.weights;
    let norm3 = |v: [f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    let mut c = 0.0;
    for x in curves {
        c += w.time * (x[x.len() - 1][3] - x[0][3]);
        for i in 0..x.len() - 1 {
            c += w.distance * norm3(std::array::from_fn(|j| x[i + 1][j] - x[i][j]));
        }
        for i in 0..x.len().saturating_sub(2) {
            c += w.smooth
                * norm3(std::array::from_fn(|j| {
                    x[i + 2][j] - 2.0 * x[i + 1][j] + x[i][j]
                }));
        }
    }
    c
}

/// Checks every spec constraint of a trajectory on `path`; returns the
/// largest violation.
pub fn max_violation(p: &GcsProblem, path: &[usize], curves: &[Vec<[f64; 4]>]) -> f64 {
    let mut worst: f64 = 0.0;
    assert_eq!(path.len(), curves.len());
    let d = p.order as usize;
    for (k, (&s, x)) in path.iter().zip(curves).enumerate() {
        assert_eq!(x.len(), d + 1, "curve {k} has {} points", x.len());
        for pt in x {
            for (a, b) in p.sets[s].a.iter().zip(&p.sets[s].b) {
                worst = worst.max(a.iter().zip(pt).map(|(u, v)| u * v).sum::<f64>() - b);
            }
        }
        for i in 0..d {
            let ds = (0..3)
                .map(|j| (x[i + 1][j] - x[i][j]).powi(2))
                .sum::<f64>()
                .sqrt();
            let dt = x[i + 1][3] - x[i][3];
            worst = worst.max(ds - p.max_speed * dt).max(p.min_dt - dt);
        }
        if k + 1 < curves.len() {
            let y = &curves[k + 1][0];
            worst = worst.max((0..4).map(|j| (x[d][j] - y[j]).abs()).fold(0.0, f64::max));
        }
    }
    let x0 = curves[0][0];
    worst = worst.max(
        (0..4)
            .map(|j| (x0[j] - p.source.point[j]).abs())
            .fold(0.0, f64::max),
    );
    let xf = curves.last().unwrap()[d];
    let t = &p.target;
    for (a, b) in t.a.iter().zip(&t.b) {
        worst = worst.max(a.iter().zip(&xf).map(|(u, v)| u * v).sum::<f64>() - b);
    }
    for (a, b) in t.a_eq.iter().zip(&t.b_eq) {
        worst = worst.max((a.iter().zip(&xf).map(|(u, v)| u * v).sum::<f64>() - b).abs());
    }
    worst
}
