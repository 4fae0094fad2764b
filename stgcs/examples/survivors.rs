//! Lists the sets that survive pruning for one leg at cap = factor × free cost.
use std::sync::Arc;
use stgcs::*;
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let sc = scenario::Scenario::load(&a[1]).unwrap();
    let task = sc.task_index(&a[2]).unwrap();
    let f: f64 = a[3].parse().unwrap();
    let g = Arc::new(WorldGraph::build(&sc, sc.agents[0].radius).unwrap());
    let p = Planner::new(g.clone(), PlannerSettings::from_scenario(&sc, 0)).unwrap();
    let dep = Departure {
        position: sc.agents[0].start,
        time: 0.0,
    };
    let t = Target::from_task(&sc.tasks[task]);
    let cf = p.free_space_cost(&dep, &t).unwrap();
    let q = p.pruned_problem(&dep, &t, cf * f).unwrap();
    for (i, s) in q.sets.iter().enumerate() {
        // find the world index by matching rows
        let wi = (0..g.num_sets()).find(|&k| g.set(k).1 == &s.b[..]).unwrap();
        let (lo, hi) = g.set_bbox(wi);
        let fmt = |v: [f64; 4]| {
            v.iter()
                .map(|x| format!("{x:7.1}"))
                .collect::<Vec<_>>()
                .join(" ")
        };
        println!(
            "{i:3} w{wi:3} rows {:2} lo [{}] hi [{}] src {} tgt {}",
            s.b.len(),
            fmt(lo),
            fmt(hi),
            q.source.sets.contains(&i),
            q.target.sets.contains(&i)
        );
    }
}
