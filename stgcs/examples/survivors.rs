//! Lists the sets that survive pruning for one leg at cap = factor × free
//! cost (axis-row bounds per set, rows, source/target): a profiling aid,
//! `--example survivors -- CONFIG TASK FACTOR`.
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
    println!(
        "free cost {cf:.4}, {} sets, {} edges",
        q.sets.len(),
        q.edges.len()
    );
    for (i, s) in q.sets.iter().enumerate() {
        let mut lo = [f64::NEG_INFINITY; 4];
        let mut hi = [f64::INFINITY; 4];
        let mut other = 0;
        for (r, b) in s.a.iter().zip(&s.b) {
            let nz: Vec<usize> = (0..4).filter(|&j| r[j] != 0.0).collect();
            if nz.len() == 1 {
                let j = nz[0];
                if r[j] > 0.0 {
                    hi[j] = hi[j].min(b / r[j]);
                } else {
                    lo[j] = lo[j].max(b / r[j]);
                }
            } else {
                other += 1;
            }
        }
        let fmt = |v: [f64; 4]| {
            v.iter()
                .map(|x| format!("{x:6.1}"))
                .collect::<Vec<_>>()
                .join(" ")
        };
        let deg = q.edges.iter().filter(|e| e.0 == i || e.1 == i).count();
        println!(
            "{i:3} rows {:2} (+{other} oblique) lo [{}] hi [{}] deg {deg:2} src {} tgt {}",
            s.b.len(),
            fmt(lo),
            fmt(hi),
            q.source.sets.contains(&i),
            q.target.sets.contains(&i)
        );
    }
}
