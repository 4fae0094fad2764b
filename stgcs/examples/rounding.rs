//! Re-solves one leg's pruned problem with more rounding effort:
//! `--example rounding -- CONFIG TASK CAP_FACTOR`.
use std::sync::Arc;
use stgcs::*;
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let sc = scenario::Scenario::load(&a[1]).unwrap();
    let t = Target::from_task(&sc.tasks[sc.task_index(&a[2]).unwrap()]);
    let f: f64 = a[3].parse().unwrap();
    let g = Arc::new(WorldGraph::build(&sc, sc.agents[0].radius).unwrap());
    let p = Planner::new(g, PlannerSettings::from_scenario(&sc, 0)).unwrap();
    let dep = Departure {
        position: sc.agents[0].start,
        time: 0.0,
    };
    let cf = p.free_space_cost(&dep, &t).unwrap();
    let base = p.pruned_problem(&dep, &t, cf * f + 0.05).unwrap();
    for (paths, trials) in [(10, 100), (50, 1000), (200, 5000)] {
        let mut q = base.clone();
        q.options.rounding_paths = paths;
        q.options.rounding_trials = trials;
        let (r, _) = gcs_solve(&q, &GcsSettings::default().without_escalation());
        println!("paths {paths} trials {trials}: {:?} cost {} lb {} relax {:.0} round {:.0} sets {} edges {}", r.status, r.cost, r.lower_bound, r.relaxation_ms, r.rounding_ms, q.sets.len(), q.edges.len());
    }
}
