//! Solves an exported `stgcs-problem/1` file again: `--example solvejson -- FILE`.
fn main() {
    let path = std::env::args().nth(1).expect("file");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let p = stgcs::import_json(&v).expect("import");
    println!("size {:?}", stgcs::relaxation_size(&p));
    // Sub-problems: only the source set, then the first k sets.
    for k in [1usize, 2, 5, 10, 20, 50, 100, 200, p.sets.len()] {
        let mut q = p.clone();
        let keep = |i: usize| i < k || p.source.sets.contains(&i) || p.target.sets.contains(&i);
        q.edges.retain(|&(u, v)| keep(u) && keep(v));
        println!("k {k}: size {:?}", stgcs::relaxation_size(&q).is_some());
    }
    let (r, _) = stgcs::gcs_solve(&p, &stgcs::GcsSettings::default().without_escalation());
    println!(
        "{:?} cost {} lb {} path {:?} relax {:.1} round {:.1} solve {:.1}",
        r.status, r.cost, r.lower_bound, r.path, r.relaxation_ms, r.rounding_ms, r.solve_ms
    );
}
