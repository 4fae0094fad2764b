//! GCS solver timings: the exported paper-exp1 legs (tests/data) and a
//! small 3 × 3 grid leg. `cargo bench -p stgcs --bench gcs_solve`.

// The solver tests' hand-made problems.
#[path = "../tests/gcs_common/mod.rs"]
mod gcs_common;

use criterion::{criterion_group, criterion_main, Criterion};
use stgcs::{gcs_solve, import_json, GcsProblem, GcsSettings};

fn load(name: &str) -> GcsProblem {
    let path = format!("{}/tests/data/{name}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).expect("fixture");
    import_json(&serde_json::from_str(&text).expect("json")).expect("problem")
}

/// 3 × 3 cells of 10 m (centre blocked) × z [0, 10] × t [0, 200].
fn grid() -> GcsProblem {
    gcs_common::grid_problem(3, 3, 10.0, &[(1, 1)], [5.0, 5.0, 5.0], [25.0, 22.0, 4.0])
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("gcs_solve");
    g.sample_size(10);
    for (name, p) in [
        ("grid3x3", grid()),
        ("exp1_east", load("gcs_exp1_east.json")),
        ("exp1_west", load("gcs_exp1_west.json")),
    ] {
        // One rounding round, as a stand-alone problem is solved.
        let settings = GcsSettings::default().without_escalation();
        let (r, st) = gcs_solve(&p, &settings);
        eprintln!(
            "{name}: {:?} cost {:.6} lb {:.6}; {} sets {} edges; relaxation {:?}, {} iterations; {} paths",
            r.status, r.cost, r.lower_bound, st.sets, st.edges, st.relaxation, st.relaxation_iterations, st.paths
        );
        g.bench_function(name, |b| b.iter(|| gcs_solve(&p, &settings)));
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
