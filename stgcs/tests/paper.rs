//! Legs of the paper scenarios pass the independent verifier, chain from a
//! task at a departure time, and meet moving tasks where they are.

mod common;

use std::sync::Arc;

use stgcs::{verify, Departure, PlanStatus, Planner, PlannerSettings, Target, WorldGraph};

fn check(
    sc: &scenario::Scenario,
    agent: usize,
    p: &Planner,
    from: Departure,
    task: &str,
) -> stgcs::Plan {
    let t = Target::from_task(&sc.tasks[sc.task_index(task).unwrap()]);
    let plan = p.plan(&from, &t);
    assert_eq!(plan.status, PlanStatus::Solved, "{task}");
    assert!(plan.arrival_time >= from.time && plan.arrival_time >= t.window[0] - 1e-6);
    let rep = verify::verify_trajectory(sc, agent, &plan.control_points, &[(t, plan.arrival_time)]);
    assert!(rep.ok(), "{task}: {:?}", rep.violations);
    assert!(
        plan.lower_bound.unwrap() <= plan.cost * (1.0 + 1e-6),
        "{task}: lb {:?} cost {}",
        plan.lower_bound,
        plan.cost
    );
    plan
}

#[test]
fn exp2_legs_from_every_start_are_verified() {
    let sc = common::load("paper-exp2.toml");
    let g = Arc::new(WorldGraph::build(&sc, 0.5).unwrap());
    for a in 0..sc.agents.len() {
        let p = Planner::new(g.clone(), PlannerSettings::from_scenario(&sc, a)).unwrap();
        let start = Departure {
            position: sc.agents[a].start,
            time: 0.0,
        };
        for task in ["Southwest", "Moving Eastbound", "Moving Southbound"] {
            let plan = check(&sc, a, &p, start, task);
            // Chain: from that task, onwards to another one.
            let t = &sc.tasks[sc.task_index(task).unwrap()];
            let next = Departure {
                position: t.position_at(plan.arrival_time),
                time: plan.arrival_time,
            };
            check(&sc, a, &p, next, "Northeast");
        }
    }
}

#[test]
fn exp1_first_leg_is_verified() {
    let sc = common::load("paper-exp1.toml");
    let g = Arc::new(WorldGraph::build(&sc, 0.5).unwrap());
    let p = Planner::new(g, PlannerSettings::from_scenario(&sc, 0)).unwrap();
    let plan = check(
        &sc,
        0,
        &p,
        Departure {
            position: sc.agents[0].start,
            time: 0.0,
        },
        "East",
    );
    // The straight line takes 69.9 m / 12 m/s = 5.83 s; obstacles cost a little.
    assert!(
        plan.arrival_time > 5.82 && plan.arrival_time < 7.0,
        "arrival {}",
        plan.arrival_time
    );
    assert!(plan.num_sets < 60, "pruned graph {} sets", plan.num_sets);
}

/// The long exp1 leg (start to North) crosses many sets and spreads the
/// relaxation's flow; the planner's second rounding round must bring the
/// rounded cost within 2 % of the bound (the first round alone left 3.7 %).
#[test]
fn exp1_long_leg_is_within_two_percent_of_its_bound() {
    let sc = common::load("paper-exp1.toml");
    let g = Arc::new(WorldGraph::build(&sc, 0.5).unwrap());
    let p = Planner::new(g, PlannerSettings::from_scenario(&sc, 0)).unwrap();
    let start = Departure {
        position: sc.agents[0].start,
        time: 0.0,
    };
    let plan = check(&sc, 0, &p, start, "North");
    let gap = (plan.cost - plan.lower_bound.unwrap()) / plan.cost;
    assert!(
        gap <= 0.02,
        "cost {} lb {:?} gap {:.2} %",
        plan.cost,
        plan.lower_bound,
        100.0 * gap
    );
}
