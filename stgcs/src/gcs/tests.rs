//! Local repair on a hand-made ladder (real restriction solves).

use std::collections::BTreeSet;

use super::net::relaxation_net;
use super::repair::repair;
use super::restriction::{solve_local, Candidate};
use super::rounding::flow_graph;
use super::*;

/// No relaxation bound (repair may kick).
const NONE: f64 = f64::NEG_INFINITY;

/// A ladder of boxes in (x, y), z in [0, 10], t in [0, 200]: the source
/// in A (bottom), the target in E (top), and between them two rungs of two
/// ways each, west (x ≤ 10) and east (x ≥ 90), joined by the corridor C:
///
/// ```text
///   E  [0,100]×[80,100]    target (30, 90)
///   D1 [0,10]×[60,80]   D2 [90,100]×[60,80]
///   C  [0,100]×[40,60]
///   B1 [0,10]×[20,40]   B2 [90,100]×[20,40]
///   A  [0,100]×[0,20]      source (30, 10)
/// ```
///
/// West-west (A B1 C D1 E, ~105 m) is the cheapest; east-east (~182 m)
/// is a local optimum of single moves: either swap alone crosses the
/// corridor (~206 m), and no set can be dropped or inserted.
fn ladder() -> GcsProblem {
    let b = |x: [f64; 2], y: [f64; 2]| {
        let q = crate::poly::Poly4::from_box([x[0], y[0], 0.0, 0.0], [x[1], y[1], 10.0, 200.0]);
        GcsSet { a: q.a, b: q.b }
    };
    let (w, e, all) = ([0.0, 10.0], [90.0, 100.0], [0.0, 100.0]);
    let sets = vec![
        b(all, [0.0, 20.0]),   // 0 A
        b(w, [20.0, 40.0]),    // 1 B1
        b(e, [20.0, 40.0]),    // 2 B2
        b(all, [40.0, 60.0]),  // 3 C
        b(w, [60.0, 80.0]),    // 4 D1
        b(e, [60.0, 80.0]),    // 5 D2
        b(all, [80.0, 100.0]), // 6 E
    ];
    let mut edges = Vec::new();
    for (u, v) in [
        (0, 1),
        (0, 2),
        (1, 3),
        (2, 3),
        (3, 4),
        (3, 5),
        (4, 6),
        (5, 6),
    ] {
        edges.push((u, v));
        edges.push((v, u));
    }
    let eq = |k: usize| {
        let mut r = [0.0; 4];
        r[k] = 1.0;
        r
    };
    GcsProblem {
        order: 3,
        max_speed: 5.0,
        min_dt: 0.05,
        weights: scenario::Weights {
            time: 1.0,
            distance: 0.02,
            smooth: 0.01,
        },
        sets,
        edges,
        source: GcsSource {
            point: [30.0, 10.0, 5.0, 0.0],
            sets: vec![0],
        },
        target: GcsTarget {
            a: vec![eq(3), [0.0, 0.0, 0.0, -1.0]],
            b: vec![200.0, 0.0],
            a_eq: vec![eq(0), eq(1), eq(2)],
            b_eq: vec![30.0, 90.0, 5.0],
            sets: vec![6],
        },
        options: GcsOptions::default(),
    }
}

/// Repairs `start` (global set indices) with settings `f`, `budget`
/// solves and a relaxation bound of `bound` times the start's cost (−inf:
/// none): (best cost, best path in global indices, solves, kicks, the
/// start's cost).
fn repaired(
    start: &[usize],
    f: &GcsSettings,
    budget: usize,
    bound: f64,
    seen: &mut BTreeSet<Vec<usize>>,
) -> (f64, Vec<usize>, usize, usize, f64) {
    let p = ladder();
    let net = relaxation_net(&p).expect("a source-target walk");
    let fg = flow_graph(&p, &net, None);
    let local: Vec<usize> = start
        .iter()
        .map(|g| {
            net.ids
                .iter()
                .position(|x| x == g)
                .expect("kept by pruning")
        })
        .collect();
    let mut it = 0;
    let mut best: Candidate =
        solve_local(&p, &net, local.clone(), f, &mut it).expect("start is feasible");
    seen.insert(local);
    let c0 = best.cost;
    let mut st = SolveStats::default();
    let spent = repair(
        &p,
        &net,
        &fg,
        f,
        budget,
        bound * c0,
        &mut best,
        seen,
        &mut st,
    );
    let path = best.path.iter().map(|&v| net.ids[v]).collect();
    (best.cost, path, spent, st.repair_kicks, c0)
}

/// [`repaired`] as the baselines repair (no swaps, no kick), no bound.
fn repaired_plainly(
    start: &[usize],
    budget: usize,
    seen: &mut BTreeSet<Vec<usize>>,
) -> (f64, Vec<usize>, usize, usize, f64) {
    let plain = GcsSettings {
        formulation: Formulation::ReducedRestrictions,
        ..GcsSettings::baseline()
    };
    repaired(start, &plain, budget, NONE, seen)
}

#[test]
fn single_moves_cannot_leave_the_east_east_ladder() {
    // Without swaps and kicks (the baselines' repair) the east path stays:
    // what makes the next test mean something.
    let mut seen = BTreeSet::new();
    let (c, path, _, kicks, c0) = repaired_plainly(&[0, 2, 3, 5, 6], 72, &mut seen);
    assert_eq!(path, vec![0, 2, 3, 5, 6]);
    assert_eq!((c, kicks), (c0, 0));
}

#[test]
fn a_kick_leaves_a_local_optimum_where_two_swaps_are_needed() {
    let mut seen = BTreeSet::new();
    let (c, path, spent, kicks, c0) = repaired(
        &[0, 2, 3, 5, 6],
        &GcsSettings::default(),
        72,
        NONE,
        &mut seen,
    );
    assert_eq!(
        path,
        vec![0, 1, 3, 4, 6],
        "cost {c} from {c0}, spent {spent}, kicks {kicks}, seen {seen:?}"
    );
    assert_eq!(kicks, 1);
    assert!(c < 0.7 * c0, "{c} vs {c0}");
    // Each swap alone is dearer than the start: the kick, not a swap, made
    // the difference (the crossed paths were solved on the way).
    let mut one = BTreeSet::new();
    let (c1, p1, _, _, _) = repaired_plainly(&[0, 1, 3, 5, 6], 0, &mut one);
    let (c2, p2, _, _, _) = repaired_plainly(&[0, 2, 3, 4, 6], 0, &mut one);
    assert_eq!((p1, p2), (vec![0, 1, 3, 5, 6], vec![0, 2, 3, 4, 6]));
    assert!(c1 > c0 && c2 > c0, "{c1} {c2} vs {c0}");
    assert!(spent <= 72);
}

#[test]
fn a_swap_takes_the_other_way_between_the_same_sets() {
    let mut seen = BTreeSet::new();
    let (c, path, _, _, c0) = repaired(
        &[0, 2, 3, 4, 6],
        &GcsSettings::default(),
        72,
        NONE,
        &mut seen,
    );
    assert_eq!(path, vec![0, 1, 3, 4, 6]);
    assert!(c < 0.6 * c0, "{c} vs {c0}");
    // Without swaps: no insert, drop or shortcut applies.
    let mut seen = BTreeSet::new();
    let (c, path, spent, _, c0) = repaired_plainly(&[0, 2, 3, 4, 6], 72, &mut seen);
    assert_eq!((path, c, spent), (vec![0, 2, 3, 4, 6], c0, 0));
}

#[test]
fn moves_left_when_the_budget_runs_out_stay_untried() {
    // From a crossed path the candidates are two swaps, B2 -> B1 (the
    // cheaper bound) and D1 -> D2. With one solve only the first is tried
    // and marked; a second repair with the same record still reaches the
    // other (were every ranked move marked, the second repair would try
    // nothing and stay).
    let p = ladder();
    let net = relaxation_net(&p).expect("a source-target walk");
    let reduced = GcsSettings::default();
    let global = |s: &BTreeSet<Vec<usize>>| -> BTreeSet<Vec<usize>> {
        s.iter()
            .map(|l| l.iter().map(|&v| net.ids[v]).collect())
            .collect()
    };
    let mut seen = BTreeSet::new();
    let (_, _, spent, _, _) = repaired(&[0, 2, 3, 4, 6], &reduced, 1, NONE, &mut seen);
    assert_eq!(spent, 1);
    let tried: BTreeSet<Vec<usize>> = [vec![0, 2, 3, 4, 6], vec![0, 1, 3, 4, 6]].into();
    assert_eq!(global(&seen), tried);
    let (c, path, spent, _, c0) = repaired(
        &[0, 2, 3, 4, 6],
        &GcsSettings::default(),
        72,
        NONE,
        &mut seen,
    );
    assert!(spent >= 1);
    assert_eq!(path, vec![0, 2, 3, 5, 6], "{c} from {c0}");
    assert!(c < c0);
}

#[test]
fn no_kick_where_the_bound_shows_the_path_near_optimal() {
    // The same local optimum as above, but a bound within `kick_gap` of its
    // cost: the kick could not pay, so it is not taken.
    let mut seen = BTreeSet::new();
    let (c, path, spent, kicks, c0) = repaired(
        &[0, 2, 3, 5, 6],
        &GcsSettings::default(),
        72,
        1.0 - GcsSettings::default().kick_gap / 2.0,
        &mut seen,
    );
    assert_eq!((path, c, kicks, spent), (vec![0, 2, 3, 5, 6], c0, 0, 0));
}
