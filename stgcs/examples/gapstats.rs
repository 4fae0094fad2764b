//! Per leg: the final problem of the default planner, solved with each
//! preset (the baseline's and the default settings, with their escalation):
//! time, relaxation iterations, cost, bound; and a heavy-rounding reference.
//! `--example gapstats -- CONFIG [agents]`.
use std::sync::Arc;
use std::time::Instant;
use stgcs::*;
fn main() {
    let a: Vec<String> = std::env::args().collect();
    if a[1].ends_with(".json") {
        // An exported problem: each formulation, as the planner solves it.
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&a[1]).unwrap()).unwrap();
        let q = import_json(&v).expect("import");
        let reduced_restrictions = GcsSettings {
            formulation: Formulation::ReducedRestrictions,
            ..GcsSettings::baseline()
        };
        for s in [
            GcsSettings::baseline(),
            reduced_restrictions,
            GcsSettings::default(),
        ] {
            let f = s.formulation;
            let (r, st) = gcs_solve(&q, &s);
            println!("{f:?}: cost {:.4} lb {:.4} relax {:.0} ms ({} it) round {:.0} ms, rounds {:?}, paths {}, repair {}, path {:?}", r.cost, r.lower_bound, r.relaxation_ms, st.relaxation_iterations, r.rounding_ms, st.round_costs, st.paths, st.repair_solves, r.path);
        }
        return;
    }
    let sc = scenario::Scenario::load(&a[1]).unwrap();
    let na: usize = a.get(2).map_or(3, |x| x.parse().unwrap());
    let heavy = std::env::var("HEAVY").is_ok();
    let mut tot = [0.0f64; 2];
    let mut worse = [0usize; 2];
    for agent in 0..sc.agents.len().min(na) {
        let g = Arc::new(WorldGraph::build(&sc, sc.agents[agent].radius).unwrap());
        let dep = Departure {
            position: sc.agents[agent].start,
            time: 0.0,
        };
        let p = Planner::new(g.clone(), PlannerSettings::from_scenario(&sc, agent)).unwrap();
        for t in &sc.tasks {
            let leg = p.plan_with_problem(&dep, &Target::from_task(t));
            let Some(q) = leg.problem else { continue };
            let mut line = format!(
                "a{agent} {:>12} {:3}s {:4}e",
                t.name,
                q.sets.len(),
                q.edges.len()
            );
            let mut costs = [0.0; 2];
            for (k, s) in [GcsSettings::baseline(), GcsSettings::default()]
                .into_iter()
                .enumerate()
            {
                let f = s.formulation;
                let t0 = Instant::now();
                let (r, st) = gcs_solve(&q, &s);
                let ms = t0.elapsed().as_secs_f64() * 1e3;
                tot[k] += ms;
                costs[k] = r.cost;
                line += &format!(
                    " | {:?} {:4.0}ms relax {:4.0} it {:2} c {:.4} lb {:.4}",
                    f, ms, r.relaxation_ms, st.relaxation_iterations, r.cost, r.lower_bound
                );
            }
            if costs[1] > costs[0] * 1.001 {
                worse[1] += 1;
                line += " WORSE";
            }
            if heavy {
                let mut refc = f64::INFINITY;
                for s in [GcsSettings::baseline(), GcsSettings::default()] {
                    let f = s.formulation;
                    let mut q = q.clone();
                    q.options.rounding_paths = 200;
                    q.options.rounding_trials = 5000;
                    let (r, _) = gcs_solve(&q, &s.without_escalation());
                    refc = refc.min(r.cost);
                    line += &format!(" | heavy {:?} {:.4}", f, r.cost);
                }
                line += &format!(" | ref {refc:.4}");
            }
            println!("{line}");
        }
    }
    println!(
        "total ms full {:.0} reduced {:.0}; reduced worse by >0.1%: {}",
        tot[0], tot[1], worse[1]
    );
}
