//! Exported paper-exp1 legs (`stgcs-problem/1`, written by `stgcs plan
//! --export`): solve them again, check the trajectory against every spec
//! constraint and the bound against the cost. Timing goes in the bench.

mod gcs_common;

use gcs_common::*;
use stgcs::{gcs_solve_with_stats, import_json, solve_restriction, PlanStatus};

fn load(name: &str) -> stgcs::GcsProblem {
    let path = format!("{}/tests/data/{name}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap();
    import_json(&serde_json::from_str(&text).unwrap()).unwrap()
}

fn check(name: &str) {
    let p = load(name);
    let (r, st) = gcs_solve_with_stats(&p);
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
    let (c, _) = solve_restriction(&p, &r.path).unwrap();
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

/// Timing probe (not a timed test: prints the minimum of repeated solves).
/// `cargo test -p stgcs --release --test gcs_exports -- --ignored --nocapture`
#[test]
#[ignore]
fn timing_probe() {
    let mut names = vec![
        "gcs_exp1_east.json".to_string(),
        "gcs_exp1_west.json".to_string(),
    ];
    if let Ok(extra) = std::env::var("GCS_EXTRA") {
        names.extend(extra.split(',').map(String::from));
    }
    for name in names {
        let p = if name.starts_with('/') {
            let text = std::fs::read_to_string(&name).unwrap();
            import_json(&serde_json::from_str(&text).unwrap()).unwrap()
        } else {
            load(&name)
        };
        let mut p = p;
        if let Some(n) = std::env::var("GCS_PATHS").ok().and_then(|v| v.parse().ok()) {
            p.options.rounding_paths = n;
            p.options.rounding_trials = 10 * n;
        }
        let mut best = (f64::INFINITY, 0.0, 0.0);
        let mut last = None;
        let reps: usize = std::env::var("GCS_REPS")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(5);
        for _ in 0..reps {
            let (r, st) = gcs_solve_with_stats(&p);
            if r.solve_ms < best.0 {
                best = (r.solve_ms, r.relaxation_ms, r.rounding_ms);
            }
            last = Some((r, st));
        }
        let (r, st) = last.unwrap();
        eprintln!(
            "{name}: {:?} cost {:.6} lb {:.6} gap {:.2}% | min total {:.1} ms relax {:.1} round {:.1} | {st:?}",
            r.status,
            r.cost,
            r.lower_bound,
            100.0 * (r.cost - r.lower_bound) / r.cost,
            best.0,
            best.1,
            best.2
        );
    }
}

#[test]
#[ignore]
fn restriction_timing_probe() {
    let p = load("gcs_exp1_east.json");
    let path = [0, 6, 8, 1, 3, 11, 22];
    let t = std::time::Instant::now();
    for _ in 0..50 {
        solve_restriction(&p, &path).unwrap();
    }
    eprintln!(
        "restriction of {path:?}: {:.3} ms each",
        t.elapsed().as_secs_f64() * 1e3 / 50.0
    );
}
