//! Exported paper-exp1 legs (`stgcs-problem/1`, written by `stgcs plan
//! --export`): solve them again, check the trajectory against every spec
//! constraint and the bound against the cost. Timing goes in the bench.

mod gcs_common;

use gcs_common::*;
use stgcs::{import_json, PlanStatus};

fn load(name: &str) -> stgcs::GcsProblem {
    let path = format!("{}/tests/data/{name}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap();
    import_json(&serde_json::from_str(&text).unwrap()).unwrap()
}

fn check(name: &str) {
    let p = load(name);
    let (r, st) = solve_with_stats(&p);
    eprintln!(
        "{name}: {r:?}\n{st:?}",
        r = (
            r.status,
            r.cost,
            r.lower_bound,
            r.solve_ms,
            r.relaxation_ms,
            r.rounding_ms,
            &r.path
        )
    );
    assert_eq!(r.status, PlanStatus::Solved);
    assert!(max_violation(&p, &r.path, &r.control_points) < 1e-6);
    assert!((r.cost - spec_cost(&p, &r.control_points)).abs() < 1e-9 * (1.0 + r.cost));
    assert!(r.lower_bound <= r.cost + 1e-7 * (1.0 + r.cost));
    // The restriction of the returned path is what was reported.
    let (c, _) = restriction(&p, &r.path).unwrap();
    assert!((c - r.cost).abs() < 1e-9 * (1.0 + c), "{c} vs {}", r.cost);
}

#[test]
fn exp1_east() {
    check("gcs_exp1_east.json");
}

#[test]
fn exp1_west() {
    check("gcs_exp1_west.json");
}
