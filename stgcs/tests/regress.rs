//! Legs that an independent decomposition (CVXPY + Clarabel, same weights)
//! solved on worlds this planner was not built on (issue 10). Each must come
//! within 0.5 % of the independent cost, or below it, and never below the
//! independent lower bound (that would mean an infeasible trajectory).
//!
//! Root cause these caught: the small LPs of the decomposition were solved
//! by an interior-point method, whose answers lie ~1e-7 inside a set; every
//! set's bounding box shrank by that much, its axis rows were tightened to
//! it, and sets touching along a facet were no longer seen touching. The
//! rooftop column, the corner street and exp2's north-east were cut off.

mod common;

use stgcs::{verify, Departure, PlanStatus, Target};

/// (independent cost, independent bound, independent arrival)
fn check_leg(sc: &scenario::Scenario, agent: usize, task: &str, reference: (f64, f64, f64)) {
    let p = common::planner_for(sc, agent);
    let t = Target::from_task(&sc.tasks[sc.task_index(task).unwrap()]);
    let from = Departure {
        position: sc.agents[agent].start,
        time: 0.0,
    };
    let plan = p.plan(&from, &t);
    assert_eq!(plan.status, PlanStatus::Solved, "{task}: {plan:?}");
    let (cost, bound, arrival) = reference;
    assert!(
        plan.cost <= cost * 1.005,
        "{task}: cost {} above the independent {cost} by more than 0.5 %",
        plan.cost
    );
    assert!(
        plan.cost >= bound - 1e-6,
        "{task}: cost {} below the independent bound {bound}",
        plan.cost
    );
    assert!(
        (plan.arrival_time - arrival).abs() < 0.5,
        "{task}: arrival {}",
        plan.arrival_time
    );
    let lb = plan.lower_bound.expect("a solved leg reports a bound");
    assert!(
        lb <= plan.cost * (1.0 + 1e-6),
        "{task}: bound {lb} above cost {}",
        plan.cost
    );
    let rep = verify::verify_trajectory(sc, agent, &plan.control_points, &[(t, plan.arrival_time)]);
    assert!(rep.ok(), "{task}: {:?}", rep.violations);
}

#[test]
fn rooftop_task_above_a_tower_is_reached() {
    let sc = common::load("regress-rooftop.toml");
    check_leg(&sc, 0, "roof", (12.902, 12.029, 10.75));
}

#[test]
fn corner_truck_is_met_round_the_corner_with_and_without_the_far_tower() {
    let mut sc = common::load("regress-corner.toml");
    check_leg(&sc, 0, "truck", (13.541, 13.451, 11.28));
    sc.world.obstacles.retain(|o| o.name != "west-tower");
    check_leg(&sc, 0, "truck", (13.541, 13.451, 11.28));
}

#[test]
fn paper_exp2_agent_3_reaches_northeast_directly() {
    let sc = common::load("paper-exp2.toml");
    check_leg(&sc, 2, "Northeast", (20.069, 20.069 - 1e-3, 16.18));
}
