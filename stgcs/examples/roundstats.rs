//! Where one leg's time goes: `--example roundstats -- CONFIG [agent]`.
//! Re-solves each leg's final problem with its statistics, and times one
//! restriction solve of the chosen path.
use std::sync::Arc;
use std::time::Instant;
use stgcs::*;
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let sc = scenario::Scenario::load(&a[1]).unwrap();
    let agent: usize = a.get(2).map_or(0, |x| x.parse().unwrap());
    let g = Arc::new(WorldGraph::build(&sc, sc.agents[agent].radius).unwrap());
    let p = Planner::new(g, PlannerSettings::from_scenario(&sc, agent)).unwrap();
    let dep = Departure {
        position: sc.agents[agent].start,
        time: 0.0,
    };
    for t in &sc.tasks {
        let tg = Target::from_task(t);
        let leg = p.plan_with_problem(&dep, &tg);
        let Some(prob) = leg.problem.as_ref() else {
            continue;
        };
        let mut q = prob.clone();
        q.options.rounding_paths = 10;
        q.options.rounding_trials = 100;
        let (r, st) = gcs_solve(&q, &GcsSettings::default());
        let path = &r.path;
        let t0 = Instant::now();
        let n = 5;
        for _ in 0..n {
            solve_restriction(prob, path, &GcsSettings::default());
        }
        let one = t0.elapsed().as_secs_f64() * 1e3 / n as f64;
        println!(
            "{:>12} total {:6.0} caps {} | sets {} edges {} relax {:.0} ms ({} it, build {:.1}) round {:.0} ms paths {} repair {} skips {} restr-it {} | one restriction {:.2} ms, path len {} rounds {:?} lb {:.4}",
            t.name, leg.total_ms, leg.caps.len(), st.sets, st.edges, r.relaxation_ms, st.relaxation_iterations, st.build_ms,
            r.rounding_ms, st.paths, st.repair_solves, st.bound_skips, st.restriction_iterations, one, path.len(), st.round_costs, r.lower_bound
        );
    }
}
