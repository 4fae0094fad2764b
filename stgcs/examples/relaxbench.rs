//! Times the relaxation of one leg's final problem (median of 7 solves;
//! the solve time adds rounding at the problem's own budget, without
//! escalation): `--example relaxbench --
//! CONFIG TASK [FROM_TASK]`. A profiling aid for the slowest legs.
use std::sync::Arc;
use std::time::Instant;
use stgcs::*;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let sc = scenario::Scenario::load(&a[1]).expect("scenario");
    let g = Arc::new(WorldGraph::build(&sc, sc.agents[0].radius).expect("graph"));
    let p = Planner::new(g, PlannerSettings::from_scenario(&sc, 0)).expect("planner");
    let mut dep = Departure {
        position: sc.agents[0].start,
        time: 0.0,
    };
    if let Some(from) = a.get(3) {
        let ti = &sc.tasks[sc.task_index(from).expect("FROM_TASK")];
        dep = p.departure_after(&dep, ti).expect("a leg to FROM_TASK");
    }
    let t = &sc.tasks[sc.task_index(&a[2]).expect("TASK")];
    let leg = p.plan_with_problem(&dep, &Target::from_task(t));
    let prob = leg.problem.expect("problem");
    const RUNS: usize = 7;
    let mut times = Vec::new();
    let mut out = None;
    for _ in 0..RUNS {
        let t0 = Instant::now();
        let (r, st) = gcs_solve(&prob, &GcsSettings::default().without_escalation());
        times.push((t0.elapsed().as_secs_f64() * 1e3, r.relaxation_ms));
        out = Some((r, st));
    }
    times.sort_by(|x, y| x.1.total_cmp(&y.1));
    let (r, st) = out.unwrap();
    println!(
        "{} sets {} edges: relaxation median {:.1} ms ({} iterations, {:?}), solve {:.1} ms, cost {:.4} lb {:.4}",
        st.sets, st.edges, times[RUNS / 2].1, st.relaxation_iterations, st.relaxation, times[RUNS / 2].0, r.cost, r.lower_bound
    );
}
