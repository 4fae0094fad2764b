//! Real Clarabel solves of small hand-made GCS problems.

mod gcs_common;

use gcs_common::*;
use stgcs::{GcsProblem, GcsSource, PlanStatus};

/// Rounding must find the best simple path (checked by enumerating every
/// one and solving its restriction) and the bound must not exceed it.
fn check_against_enumeration(p: &GcsProblem) -> (f64, usize) {
    let paths = simple_paths(p);
    assert!(!paths.is_empty());
    let mut best = f64::INFINITY;
    let mut feasible = 0;
    for path in &paths {
        if let Some((c, pts)) = restriction(p, path) {
            feasible += 1;
            assert!(
                max_violation(p, path, &pts) < 1e-6,
                "restriction of {path:?} violates"
            );
            assert!((c - spec_cost(p, &pts)).abs() < 1e-9 * (1.0 + c));
            best = best.min(c);
        }
    }
    let r = solve(p);
    assert_eq!(r.status, PlanStatus::Solved, "{r:?}");
    assert!(max_violation(p, &r.path, &r.control_points) < 1e-6);
    assert!((r.cost - spec_cost(p, &r.control_points)).abs() < 1e-9 * (1.0 + r.cost));
    assert!(
        (r.cost - best).abs() <= 1e-6 * best,
        "rounding cost {} but best enumerated path costs {best} ({} paths)",
        r.cost,
        paths.len()
    );
    assert!(
        r.lower_bound <= best + 1e-7 * (1.0 + best),
        "bound {} > best {best}",
        r.lower_bound
    );
    assert!(r.lower_bound > 0.0);
    eprintln!(
        "{} paths ({feasible} feasible): best {best:.6}, rounding {:.6}, bound {:.6}, {:.1} ms (relax {:.1})",
        paths.len(),
        r.cost,
        r.lower_bound,
        r.solve_ms,
        r.relaxation_ms
    );
    (best, paths.len())
}

#[test]
fn grid_with_obstacle_matches_enumeration() {
    // 3 × 3 cells of 10 m, centre blocked: a ring, two ways round,
    // asymmetric target.
    let p = grid_problem(3, 3, 10.0, &[(1, 1)], [5.0, 5.0, 5.0], [25.0, 22.0, 4.0]);
    let (_, n) = check_against_enumeration(&p);
    assert_eq!(n, 2);
}

#[test]
fn open_grid_matches_enumeration() {
    // 4 × 4 open cells: many simple paths.
    let p = grid_problem(4, 4, 10.0, &[], [3.0, 4.0, 5.0], [37.0, 36.0, 6.0]);
    let (_, n) = check_against_enumeration(&p);
    assert!(n > 20, "{n}");
}

#[test]
fn source_and_target_on_shared_faces() {
    // Source on the face between two cells, target on a corner of four.
    let mut p = grid_problem(3, 3, 10.0, &[(0, 2)], [10.0, 5.0, 5.0], [20.0, 20.0, 5.0]);
    assert_eq!(p.source.sets.len(), 2);
    assert_eq!(p.target.sets.len(), 4);
    p.weights = weights(1.0, 0.1, 0.05);
    check_against_enumeration(&p);
}

#[test]
fn time_limited_cells_force_a_detour() {
    // Ring of 8 cells; one way round is only open after t = 40 s in one
    // cell, so the other way wins, and the solver must know it.
    let mut p = grid_problem(3, 3, 10.0, &[(1, 1)], [5.0, 5.0, 5.0], [25.0, 25.0, 5.0]);
    let cell = p
        .sets
        .iter()
        .position(|s| contains(s, &[15.0, 5.0, 5.0, 1.0], 0.0))
        .unwrap();
    p.sets[cell] = box4_full([10.0, 0.0, 0.0, 40.0], [20.0, 10.0, 10.0, H]);
    p.weights = weights(1.0, 0.0, 0.0);
    let (best, _) = check_against_enumeration(&p);
    let r = solve(&p);
    assert!(!r.path.contains(&cell), "{:?}", r.path);
    // The other way round: (5,5)→(10,20)→(25,25) is 2·√250 m at 5 m/s,
    // plus a little for the smoothness of corners; through the late cell
    // it would take ≥ 40 s.
    assert!(
        best >= 2.0 * 250f64.sqrt() / 5.0 - 1e-6 && best < 7.0,
        "{best}"
    );
}

#[test]
fn single_set_straight_line_at_max_speed() {
    let sets = vec![box4_full([0.0, 0.0, 0.0, 0.0], [100.0, 10.0, 10.0, 100.0])];
    let src = [0.0, 5.0, 5.0, 0.0];
    let p = GcsProblem {
        order: 3,
        max_speed: 5.0,
        min_dt: 0.05,
        weights: weights(1.0, 0.0, 0.0),
        sets,
        edges: vec![],
        source: GcsSource {
            point: src,
            sets: vec![0],
        },
        target: moving_target([50.0, 5.0, 5.0], [0.0; 3], [0.0, 100.0], vec![0]),
        options: Default::default(),
    };
    let r = solve(&p);
    assert_eq!(r.status, PlanStatus::Solved);
    assert_eq!(r.path, vec![0]);
    assert!((r.cost - 10.0).abs() < 1e-4, "{}", r.cost);
    // The reported bound is the optimum less 1e-5 relative (solver slack).
    assert!(
        r.lower_bound <= r.cost && (r.lower_bound - 10.0).abs() < 2e-4,
        "{}",
        r.lower_bound
    );
    assert!(max_violation(&p, &r.path, &r.control_points) < 1e-6);
    // With distance and smoothness weights the straight line is still
    // optimal: cost 10 + 0.02 * 50.
    let mut q = p.clone();
    q.weights = weights(1.0, 0.02, 0.01);
    let r = solve(&q);
    assert!((r.cost - 11.0).abs() < 1e-4, "{}", r.cost);
}

#[test]
fn moving_target_is_met_where_it_is() {
    // Target starts at x = 30 moving +2 m/s in x: meet at 5 m/s from x = 0
    // at τ with 5τ = 30 + 2τ, τ = 10, x = 50 (a straight pursuit).
    let sets = vec![
        box4_full([0.0, 0.0, 0.0, 0.0], [40.0, 10.0, 10.0, 100.0]),
        box4_full([40.0, 0.0, 0.0, 0.0], [100.0, 10.0, 10.0, 100.0]),
    ];
    let p = GcsProblem {
        order: 3,
        max_speed: 5.0,
        min_dt: 0.05,
        weights: weights(1.0, 0.0, 0.0),
        sets,
        edges: vec![(0, 1), (1, 0)],
        source: GcsSource {
            point: [0.0, 5.0, 5.0, 0.0],
            sets: vec![0],
        },
        target: moving_target([30.0, 5.0, 5.0], [2.0, 0.0, 0.0], [0.0, 100.0], vec![0, 1]),
        options: Default::default(),
    };
    let r = solve(&p);
    assert_eq!(r.status, PlanStatus::Solved);
    assert_eq!(r.path, vec![0, 1]);
    let xf = *r.control_points.last().unwrap().last().unwrap();
    assert!((xf[3] - 10.0).abs() < 1e-4, "{xf:?}");
    assert!((xf[0] - (30.0 + 2.0 * xf[3])).abs() < 1e-6, "{xf:?}");
    assert!((xf[0] - 50.0).abs() < 1e-3, "{xf:?}");
    assert!((r.cost - 10.0).abs() < 1e-4);
    assert!(max_violation(&p, &r.path, &r.control_points) < 1e-6);
}

#[test]
fn unreachable_window_is_infeasible() {
    // 50 m at 5 m/s needs 10 s; the window closes at 5 s.
    let sets = vec![box4_full([0.0, 0.0, 0.0, 0.0], [100.0, 10.0, 10.0, 100.0])];
    let p = GcsProblem {
        order: 3,
        max_speed: 5.0,
        min_dt: 0.05,
        weights: weights(1.0, 0.02, 0.01),
        sets,
        edges: vec![],
        source: GcsSource {
            point: [0.0, 5.0, 5.0, 0.0],
            sets: vec![0],
        },
        target: moving_target([50.0, 5.0, 5.0], [0.0; 3], [0.0, 5.0], vec![0]),
        options: Default::default(),
    };
    let r = solve(&p);
    assert_eq!(r.status, PlanStatus::Infeasible, "{r:?}");
    assert!(r.path.is_empty() && r.cost.is_infinite());
    assert!(restriction(&p, &[0]).is_none());
    // Open the window: now feasible.
    let mut q = p.clone();
    q.target = moving_target([50.0, 5.0, 5.0], [0.0; 3], [0.0, 11.0], vec![0]);
    assert_eq!(solve(&q).status, PlanStatus::Solved);
}

#[test]
fn disconnected_graph_is_infeasible_without_a_solve() {
    let mut p = grid_problem(3, 1, 10.0, &[], [5.0, 5.0, 5.0], [25.0, 5.0, 5.0]);
    p.edges.retain(|&(u, v)| !(u.min(v) == 1 && u.max(v) == 2));
    let r = solve(&p);
    assert_eq!(r.status, PlanStatus::Infeasible);
    assert_eq!(r.relaxation_ms, 0.0, "no relaxation should be built");
    // One-way edges the wrong way round are also disconnected.
    let mut q = grid_problem(3, 1, 10.0, &[], [5.0, 5.0, 5.0], [25.0, 5.0, 5.0]);
    q.edges.retain(|&(u, v)| u > v);
    assert_eq!(solve(&q).status, PlanStatus::Infeasible);
}

#[test]
fn infeasible_in_the_relaxation_too() {
    // Connected, but the target can only be reached after the horizon.
    let mut p = grid_problem(4, 1, 10.0, &[], [5.0, 5.0, 5.0], [35.0, 5.0, 5.0]);
    p.target = moving_target(
        [35.0, 5.0, 5.0],
        [0.0; 3],
        [0.0, 3.0],
        p.target.sets.clone(),
    );
    let r = solve(&p);
    assert_eq!(r.status, PlanStatus::Infeasible, "{r:?}");
}

#[test]
fn deterministic_bits() {
    let p = grid_problem(
        4,
        3,
        10.0,
        &[(1, 1), (2, 2)],
        [3.0, 4.0, 5.0],
        [37.0, 26.0, 6.0],
    );
    let a = solve(&p);
    let b = solve(&p);
    assert_eq!(a.cost.to_bits(), b.cost.to_bits());
    assert_eq!(a.lower_bound.to_bits(), b.lower_bound.to_bits());
    assert_eq!(a.path, b.path);
    assert_eq!(a.control_points, b.control_points);
}

#[test]
fn restriction_rejects_paths_off_source_or_target() {
    let p = grid_problem(3, 1, 10.0, &[], [5.0, 5.0, 5.0], [25.0, 5.0, 5.0]);
    assert!(restriction(&p, &[0, 1, 2]).is_some());
    assert!(restriction(&p, &[1, 2]).is_none());
    assert!(restriction(&p, &[0, 1]).is_none());
    assert!(restriction(&p, &[]).is_none());
    assert!(restriction(&p, &[0, 7]).is_none());
}
