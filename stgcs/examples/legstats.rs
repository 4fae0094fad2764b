//! Prints decomposition and per-leg figures: `cargo run --release -p stgcs --example legstats -- CONFIG [agent] [task]`.
use std::sync::Arc;
use stgcs::*;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let sc = scenario::Scenario::load(&args[1]).expect("scenario");
    let agent: usize = args.get(2).map_or(0, |a| a.parse().unwrap());
    let a = &sc.agents[agent];
    let g = Arc::new(WorldGraph::build(&sc, a.radius).unwrap());
    println!(
        "static boxes {} sets {} contacts {} edges {} build {:.0} ms",
        g.num_static_boxes(),
        g.num_sets(),
        g.contacts().len(),
        g.num_edges(),
        g.build_ms()
    );
    let p = Planner::new(g.clone(), PlannerSettings::from_scenario(&sc, agent)).unwrap();
    println!("edges at agent speed {}", p.num_edges());
    let dep = Departure {
        position: a.start,
        time: 0.0,
    };
    for t in &sc.tasks {
        if args.len() > 3 && t.name != args[3] {
            continue;
        }
        let cf = p
            .free_space_cost(&dep, &Target::from_task(t))
            .unwrap_or(f64::NAN);
        for f in [1.0, 1.05, 1.1, 1.2, 1.3, 1.5, 2.0] {
            let n = p
                .pruned_problem(&dep, &Target::from_task(t), cf * f)
                .map_or((0, 0), |q| (q.sets.len(), q.edges.len()));
            println!("   cap {:.2} x free {:.3}: {:?}", f, cf, n);
        }
        if std::env::var("NOSOLVE").is_ok() {
            continue;
        }
        let leg = p.plan_with_problem(&dep, &Target::from_task(t));
        let pl = &leg.plan;
        println!(
            "{:>18}: {:?} cost {:.4} lb {:.4} arr {:.3} sets {} edges {} caps {:?} relax {:.1} round {:.1} solve {:.1} total {:.1} ms path {:?}",
            t.name, pl.status, pl.cost, pl.lower_bound.unwrap_or(f64::NAN), pl.arrival_time, pl.num_sets, pl.num_edges, leg.caps,
            pl.relaxation_ms, pl.rounding_ms, pl.solve_ms, leg.total_ms, pl.set_path
        );
        for a in &leg.attempts {
            println!(
                "   cap {:.3}: sets {} edges {} {:?} cost {:.4} lb {:.4} {:.1} ms",
                a.cap, a.num_sets, a.num_edges, a.status, a.cost, a.lower_bound, a.solve_ms
            );
        }
        if pl.status == PlanStatus::Solved {
            let rep = verify::verify_trajectory(
                &sc,
                agent,
                &pl.control_points,
                &[(Target::from_task(t), pl.arrival_time)],
            );
            println!(
                "   verify ok={} clearance {:.3} vmax {:.3} {:?}",
                rep.ok(),
                rep.min_clearance_m,
                rep.max_speed_seen,
                &rep.violations[..rep.violations.len().min(3)]
            );
        }
    }
}
