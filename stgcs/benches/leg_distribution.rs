//! Per-leg plan times on the paper worlds and the generated cities, one
//! thread, release: for each world, legs from a fixed sample of agents'
//! starts to every task; prints the median, 95th percentile and max of the
//! whole leg (pruning, relaxation, rounding), with the sets and edges of
//! the solved graphs, and the worst legs, in the same run for the baseline
//! (full-order programs on the graph split altitude first: the planner
//! before issue 12's speed work), the current programs on that same graph
//! (the facet splitting before 17 Dec) and the current planner (of two
//! splitting rules the one with fewer sets), then their costs against the
//! baseline leg by leg.
//! Each leg is timed three times, its median kept (plans are checked
//! identical). `cargo bench -p stgcs --bench leg_distribution [-- /abs/WORLD.toml ...]`.
//! Targets (issue 12): median <= 30 ms, p95 <= 200 ms, max <= 1 s.

use std::sync::Arc;
use std::time::Instant;

use stgcs::{
    Departure, FacetOrder, Formulation, PlanStatus, Planner, PlannerSettings, Target, WorldGraph,
};

fn pct(v: &[f64], q: f64) -> f64 {
    let i = ((v.len() as f64 - 1.0) * q).round() as usize;
    v[i]
}

fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| a.ends_with(".toml"))
        .collect();
    let worlds: Vec<String> = if args.is_empty() {
        [
            "paper-exp1.toml",
            "paper-exp2.toml",
            "city-10x30.toml",
            "city-20x60.toml",
        ]
        .iter()
        .map(|f| format!("{}/../configs/{f}", env!("CARGO_MANIFEST_DIR")))
        .collect()
    } else {
        args
    };
    // At most this many agents' starts per world (the first ones).
    const AGENTS: usize = 3;
    // Timings per leg; the median is the leg's time.
    const REPEATS: usize = 3;
    for path in worlds {
        let sc = scenario::Scenario::load(&path).expect("scenario");
        let mut costs: Vec<Vec<(String, f64)>> = Vec::new();
        let mut graphs: Vec<(f64, FacetOrder, Arc<WorldGraph>)> = Vec::new();
        for (mode, formulation, order) in [
            (
                "baseline (full-order programs)",
                Formulation::FullOrder,
                FacetOrder::TimeAltitudeLargest,
            ),
            (
                "previous (current programs, altitude-first splitting)",
                Formulation::Reduced,
                FacetOrder::TimeAltitudeLargest,
            ),
            ("current", Formulation::Reduced, FacetOrder::default()),
        ] {
            let mut times = Vec::new();
            let mut rows = Vec::new();
            let (mut sets, mut edges, mut solved) = (Vec::new(), Vec::new(), 0);
            let mut cost = Vec::new();
            for a in 0..sc.agents.len().min(AGENTS) {
                let r = sc.agents[a].radius;
                let g = match graphs.iter().find(|(gr, o, _)| *gr == r && *o == order) {
                    Some((_, _, g)) => g.clone(),
                    None => {
                        let g = Arc::new(WorldGraph::build_with(&sc, r, order).unwrap());
                        graphs.push((r, order, g.clone()));
                        g
                    }
                };
                let mut settings = PlannerSettings::from_scenario(&sc, a);
                settings.formulation = formulation;
                let p = Planner::new(g, settings).unwrap();
                let dep = Departure {
                    position: sc.agents[a].start,
                    time: 0.0,
                };
                // Legs from the start to every task, and in worlds of at most
                // four tasks also between tasks (paper-exp1's East -> West),
                // leaving a task where and when the first leg reached it.
                let mut queries: Vec<(String, Departure, Target)> = sc
                    .tasks
                    .iter()
                    .map(|t| (t.name.clone(), dep, Target::from_task(t)))
                    .collect();
                if sc.tasks.len() <= 4 {
                    for (i, ti) in sc.tasks.iter().enumerate() {
                        let Some(from) = p.departure_after(&dep, ti) else {
                            continue;
                        };
                        for (j, tj) in sc.tasks.iter().enumerate() {
                            if i != j {
                                let name = format!("{} -> {}", ti.name, tj.name);
                                queries.push((name, from, Target::from_task(tj)));
                            }
                        }
                    }
                }
                for (name, dep, target) in queries {
                    // Each leg is planned REPEATS times (the plans are
                    // deterministic) and its time is the median: on this
                    // shared machine single timings moved by 10-25 %.
                    let mut runs = Vec::with_capacity(REPEATS);
                    let mut legs = Vec::with_capacity(REPEATS);
                    for _ in 0..REPEATS {
                        let t0 = Instant::now();
                        legs.push(p.plan_with_problem(&dep, &target));
                        runs.push(t0.elapsed().as_secs_f64() * 1e3);
                    }
                    let bits = |l: &stgcs::LegSolve| l.plan.cost.to_bits();
                    assert!(
                        legs.windows(2).all(|w| bits(&w[0]) == bits(&w[1])),
                        "{name}: not deterministic"
                    );
                    let leg = legs.swap_remove(0);
                    runs.sort_by(f64::total_cmp);
                    let ms = runs[REPEATS / 2];
                    times.push(ms);
                    sets.push(leg.plan.num_sets);
                    edges.push(leg.plan.num_edges);
                    solved += (leg.plan.status == PlanStatus::Solved) as usize;
                    cost.push((format!("agent {a} -> {name}"), leg.plan.cost));
                    rows.push((
                        ms,
                        a,
                        name,
                        leg.plan.num_sets,
                        leg.plan.num_edges,
                        leg.plan.cost,
                    ));
                }
            }
            let mut s = times.clone();
            s.sort_by(f64::total_cmp);
            let mut ns = sets.clone();
            ns.sort();
            let mut ne = edges.clone();
            ne.sort();
            let g = &graphs.iter().find(|(_, o, _)| *o == order).unwrap().2;
            println!(
                "{} [{mode}]: graph {} sets {} contacts (built {:.0} ms); {} legs, {} solved; leg ms median {:.1} p95 {:.1} max {:.1}; solved-graph sets median {} max {}, edges median {} max {}",
                sc.mission.name,
                g.num_sets(),
                g.contacts().len(),
                g.build_ms(),
                s.len(),
                solved,
                pct(&s, 0.5),
                pct(&s, 0.95),
                s[s.len() - 1],
                ns[ns.len() / 2],
                ns[ns.len() - 1],
                ne[ne.len() / 2],
                ne[ne.len() - 1]
            );
            rows.sort_by(|a, b| b.0.total_cmp(&a.0));
            for (ms, a, t, ns, ne, c) in rows.iter().take(3) {
                println!(
                    "   slowest: agent {a} -> {t}: {ms:.0} ms, {ns} sets, {ne} edges, cost {c:.3}"
                );
            }
            costs.push(cost);
        }
        // Costs against the baseline, leg by leg.
        for (mode, cost) in [("previous", &costs[1]), ("current", &costs[2])] {
            compare(mode, &costs[0], cost);
        }
    }
}

fn compare(mode: &str, base: &[(String, f64)], cost: &[(String, f64)]) {
    let pairs: Vec<(&str, f64, f64)> = base
        .iter()
        .zip(cost)
        .map(|((n, b), (_, c))| (n.as_str(), *b, *c))
        .collect();
    let ratios: Vec<f64> = pairs
        .iter()
        .filter(|(_, b, c)| b.is_finite() && c.is_finite())
        .map(|(_, b, c)| c / b)
        .collect();
    let worse = ratios.iter().filter(|&&r| r > 1.001).count();
    let better = ratios.iter().filter(|&&r| r < 0.999).count();
    let status = pairs
        .iter()
        .filter(|(_, b, c)| b.is_finite() != c.is_finite())
        .count();
    let max = ratios.iter().cloned().fold(1.0, f64::max);
    let min = ratios.iter().cloned().fold(1.0, f64::min);
    let mean = (ratios.iter().map(|r| r.ln()).sum::<f64>() / ratios.len().max(1) as f64).exp();
    println!(
        "   cost {mode}/baseline: {} legs, {worse} worse and {better} better by > 0.1 %, geometric mean {mean:.5}, range {min:.4}..{max:.4}; {status} legs solved by only one",
        ratios.len()
    );
    for (n, b, c) in pairs {
        if c / b > 1.001 {
            println!("      {n}: baseline {b:.4}, {mode} {c:.4}");
        }
    }
}
