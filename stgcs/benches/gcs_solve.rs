//! GCS solver timings: the exported paper-exp1 legs (tests/data) and a
//! small 3 × 3 grid leg. `cargo bench -p stgcs --bench gcs_solve`.

use criterion::{criterion_group, criterion_main, Criterion};
use stgcs::{gcs_solve, gcs_solve_with_stats, import_json, GcsProblem};

fn load(name: &str) -> GcsProblem {
    let path = format!("{}/tests/data/{name}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).expect("fixture");
    import_json(&serde_json::from_str(&text).expect("json")).expect("problem")
}

fn grid() -> GcsProblem {
    // 3 × 3 cells of 10 m (centre blocked) × z [0, 10] × t [0, 200].
    let mut sets = Vec::new();
    let mut cells = Vec::new();
    for i in 0..3i32 {
        for j in 0..3i32 {
            if (i, j) == (1, 1) {
                continue;
            }
            let lo = [i as f64 * 10.0, j as f64 * 10.0, 0.0, 0.0];
            let hi = [lo[0] + 10.0, lo[1] + 10.0, 10.0, 200.0];
            let mut a = Vec::new();
            let mut b = Vec::new();
            for k in 0..4 {
                let mut e = [0.0; 4];
                e[k] = 1.0;
                a.push(e);
                b.push(hi[k]);
                e[k] = -1.0;
                a.push(e);
                b.push(-lo[k]);
            }
            sets.push(stgcs::GcsSet { a, b });
            cells.push((i, j));
        }
    }
    let mut edges = Vec::new();
    for (u, a) in cells.iter().enumerate() {
        for (v, b) in cells.iter().enumerate() {
            if (a.0 - b.0).abs() + (a.1 - b.1).abs() == 1 {
                edges.push((u, v));
            }
        }
    }
    let idx = |c: (i32, i32)| cells.iter().position(|&x| x == c).unwrap();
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
        source: stgcs::GcsSource {
            point: [5.0, 5.0, 5.0, 0.0],
            sets: vec![idx((0, 0))],
        },
        target: stgcs::GcsTarget {
            a: vec![[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, -1.0]],
            b: vec![200.0, 0.0],
            a_eq: vec![
                [1.0, 0.0, 0.0, 0.0],
                [0.0, 1.0, 0.0, 0.0],
                [0.0, 0.0, 1.0, 0.0],
            ],
            b_eq: vec![25.0, 22.0, 4.0],
            sets: vec![idx((2, 2))],
        },
        options: Default::default(),
    }
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("gcs_solve");
    g.sample_size(10);
    for (name, p) in [
        ("grid3x3", grid()),
        ("exp1_east", load("gcs_exp1_east.json")),
        ("exp1_west", load("gcs_exp1_west.json")),
    ] {
        let (r, st) = gcs_solve_with_stats(&p);
        eprintln!(
            "{name}: {:?} cost {:.6} lb {:.6}; {} sets {} edges; relaxation {:?}, {} iterations; {} paths",
            r.status, r.cost, r.lower_bound, st.sets, st.edges, st.relaxation, st.relaxation_iterations, st.paths
        );
        g.bench_function(name, |b| b.iter(|| gcs_solve(&p)));
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
