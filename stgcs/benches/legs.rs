//! Single ST-GCS legs on both paper scenarios: decomposition time, and per
//! leg the whole plan (pruning, relaxation, rounding). Before timing, one
//! line per leg reports sets, edges, relaxation and rounding times.
//! Targets (release, 2 cores): exp1 start→East < 200 ms, exp2 legs < 50 ms.
//! Baseline in the same run: exp2 legs without per-query pruning.

use std::sync::Arc;

use criterion::{criterion_group, criterion_main, Criterion};
use stgcs::{Departure, Planner, PlannerSettings, Target, WorldGraph};

fn load(name: &str) -> scenario::Scenario {
    scenario::Scenario::load(format!("{}/../configs/{name}", env!("CARGO_MANIFEST_DIR")))
        .expect("scenario")
}

fn legs(c: &mut Criterion) {
    let cases: [(&str, usize, &str); 4] = [
        ("paper-exp1.toml", 0, "East"),
        ("paper-exp1.toml", 0, "West"),
        ("paper-exp2.toml", 0, "Southwest"),
        ("paper-exp2.toml", 0, "Moving Eastbound"),
    ];
    let mut group = c.benchmark_group("stgcs");
    group.sample_size(10);
    group.measurement_time(std::time::Duration::from_secs(5));
    for file in ["paper-exp1.toml", "paper-exp2.toml"] {
        let sc = load(file);
        let r = sc.agents[0].radius;
        group.bench_function(format!("decompose/{file}"), |b| {
            b.iter(|| WorldGraph::build(&sc, r).unwrap())
        });
    }
    for (file, agent, task) in cases {
        let sc = load(file);
        let a = &sc.agents[agent];
        let g = Arc::new(WorldGraph::build(&sc, a.radius).unwrap());
        let p = Planner::new(g.clone(), PlannerSettings::from_scenario(&sc, agent)).unwrap();
        let dep = Departure {
            position: a.start,
            time: 0.0,
        };
        let t = Target::from_task(&sc.tasks[sc.task_index(task).unwrap()]);
        let leg = p.plan_with_problem(&dep, &t);
        eprintln!(
            "{file} agent {agent} -> {task}: world {} sets / {} edges (built in {:.0} ms); solved {} sets / {} edges; \
             {:?} cost {:.4} lb {:.4}; relaxation {:.1} ms, rounding {:.1} ms, solve {:.1} ms, leg {:.1} ms; caps {}",
            g.num_sets(), p.num_edges(), g.build_ms(), leg.plan.num_sets, leg.plan.num_edges, leg.plan.status,
            leg.plan.cost, leg.plan.lower_bound.unwrap_or(f64::NAN), leg.plan.relaxation_ms, leg.plan.rounding_ms, leg.plan.solve_ms,
            leg.total_ms, leg.caps.len()
        );
        group.bench_function(format!("leg/{file}/{}->{task}", a.name), |b| {
            b.iter(|| p.plan(&dep, &t))
        });
        // Baseline in the same run: the same leg on the whole world graph
        // (no per-query pruning). Only on exp2, where the whole graph is
        // small enough to solve in a benchmark loop.
        if file == "paper-exp2.toml" {
            let full = Planner::new(g.clone(), PlannerSettings::from_scenario(&sc, agent))
                .unwrap()
                .with_pruning(false);
            let base = full.plan(&dep, &t);
            eprintln!(
                "baseline (no pruning) {file} -> {task}: {} sets / {} edges, cost {:.4} (pruned {:.4})",
                base.num_sets, base.num_edges, base.cost, leg.plan.cost
            );
            group.bench_function(
                format!("baseline-unpruned/{file}/{}->{task}", a.name),
                |b| b.iter(|| full.plan(&dep, &t)),
            );
        }
    }
    group.finish();
}

criterion_group!(benches, legs);
criterion_main!(benches);
