//! Plans start -> every task for the first agents with the default planner
//! and prints each leg's relaxation and rounding time (a profiling aid):
//! `--example planlegs -- CONFIG [agents]`.
use std::sync::Arc;
use std::time::Instant;
use stgcs::*;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let sc = scenario::Scenario::load(&a[1]).expect("scenario");
    let na: usize = a.get(2).map_or(3, |x| x.parse().expect("agents"));
    let (mut relax, mut round, mut total) = (0.0, 0.0, 0.0);
    for agent in 0..sc.agents.len().min(na) {
        let g = Arc::new(WorldGraph::build(&sc, sc.agents[agent].radius).expect("graph"));
        let p = Planner::new(g, PlannerSettings::from_scenario(&sc, agent)).expect("planner");
        let mut dep = Departure {
            position: sc.agents[agent].start,
            time: 0.0,
        };
        if let Some(from) = a.get(3) {
            let ti = &sc.tasks[sc.task_index(from).expect("FROM_TASK")];
            dep = p.departure_after(&dep, ti).expect("a leg to FROM_TASK");
        }
        for t in &sc.tasks {
            if a.get(3) == Some(&t.name) {
                continue;
            }
            let t0 = Instant::now();
            let leg = p.plan_with_problem(&dep, &Target::from_task(t));
            let ms = t0.elapsed().as_secs_f64() * 1e3;
            let pl = &leg.plan;
            relax += pl.relaxation_ms;
            round += pl.rounding_ms;
            total += ms;
            println!(
                "agent {agent} -> {}: {ms:.1} ms (relax {:.1}, round {:.1}), caps {}, sets {} edges {}, cost {:.4} lb {:.4}",
                t.name,
                pl.relaxation_ms,
                pl.rounding_ms,
                leg.caps.len(),
                pl.num_sets,
                pl.num_edges,
                pl.cost,
                pl.lower_bound.unwrap_or(f64::NAN)
            );
            if leg.attempts.len() > 1 {
                for at in &leg.attempts {
                    println!(
                        "    cap {:.4}: {} sets {} edges, {:?}, cost {:.4} lb {:.4}, {:.1} ms",
                        at.cap,
                        at.num_sets,
                        at.num_edges,
                        at.status,
                        at.cost,
                        at.lower_bound,
                        at.solve_ms
                    );
                }
            }
        }
    }
    println!("total {total:.0} ms: relaxation {relax:.0}, rounding {round:.0}");
}
