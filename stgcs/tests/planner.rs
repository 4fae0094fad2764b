//! Tests that would catch a wrong planner: known optima in small worlds,
//! waiting for a moving obstacle, rendezvous with a moving task,
//! infeasibility, exactness of the pruning, determinism.

mod common;

use common::{planner, world, PAPER, TIME_ONLY};
use stgcs::{verify, Departure, PlanStatus, Target};

fn dep(sc: &scenario::Scenario, t: f64) -> Departure {
    Departure {
        position: sc.agents[0].start,
        time: t,
    }
}

fn task(sc: &scenario::Scenario, name: &str) -> Target {
    Target::from_task(&sc.tasks[sc.task_index(name).unwrap()])
}

fn check_verified(sc: &scenario::Scenario, plan: &stgcs::Plan, target: &Target) {
    let rep =
        verify::verify_trajectory(sc, 0, &plan.control_points, &[(*target, plan.arrival_time)]);
    assert!(rep.ok(), "verifier: {:?}", rep.violations);
    // The plan's cost is a real cost: above its own lower bound (up to the
    // interior-point solver's accuracy).
    assert!(
        plan.lower_bound.expect("solved legs carry a bound") <= plan.cost * (1.0 + 1e-6) + 1e-9,
        "lb {:?} > cost {}",
        plan.lower_bound,
        plan.cost
    );
}

const TASK_FAR: &str = "[[tasks]]\nname = \"goal\"\nposition = [90.0, 50.0, 20.0]\nreward = 1.0\n";

#[test]
fn empty_world_time_optimal_leg_is_distance_over_speed() {
    let sc = world(
        [100.0, 100.0, 50.0],
        30.0,
        [10.0, 10.0, 10.0],
        10.0,
        TASK_FAR,
        TIME_ONLY,
    );
    let p = planner(&sc);
    let t = task(&sc, "goal");
    let plan = p.plan(&dep(&sc, 0.0), &t);
    assert_eq!(plan.status, PlanStatus::Solved);
    let d = ((80.0f64).powi(2) + 40.0f64.powi(2) + 10.0f64.powi(2)).sqrt();
    assert!(
        (plan.cost - d / 10.0).abs() < 1e-4,
        "cost {} vs {}",
        plan.cost,
        d / 10.0
    );
    assert!((plan.arrival_time - d / 10.0).abs() < 1e-4);
    check_verified(&sc, &plan, &t);
    // A later departure shifts the arrival, not the cost.
    let later = p.plan(&dep(&sc, 5.0), &t);
    assert!(
        (later.cost - d / 10.0).abs() < 1e-4 && (later.arrival_time - 5.0 - d / 10.0).abs() < 1e-4
    );
}

const WALL: &str = r#"
[[world.obstacles]]
name = "wall"
kind = "building"
min = [45.0, 0.0, 0.0]
max = [55.0, 80.0, 10.0]

[[tasks]]
name = "goal"
position = [80.0, 40.0, 5.0]
reward = 1.0
"#;

#[test]
fn a_wall_forces_the_known_detour() {
    let sc = world(
        [100.0, 100.0, 10.0],
        30.0,
        [20.0, 40.0, 5.0],
        10.0,
        WALL,
        TIME_ONLY,
    );
    let p = planner(&sc);
    let t = task(&sc, "goal");
    let plan = p.plan(&dep(&sc, 0.0), &t);
    assert_eq!(plan.status, PlanStatus::Solved);
    // Around the inflated wall end (44.5..55.5, up to y = 80.5).
    let leg = (24.5f64.powi(2) + 40.5f64.powi(2)).sqrt();
    let len = 2.0 * leg + 11.0;
    assert!(
        (plan.cost - len / 10.0).abs() < 1e-3,
        "cost {} vs detour {}",
        plan.cost,
        len / 10.0
    );
    check_verified(&sc, &plan, &t);
}

/// A corridor 20 m wide, fully blocked at 45..55 m until t = 5 s.
const GATE: &str = r#"
[[world.moving_obstacles]]
name = "gate"
min = [45.0, -1.0, -1.0]
max = [55.0, 21.0, 11.0]
velocity = [0.0, 0.0, 0.0]
start = 0.0
end = 5.0

[[tasks]]
name = "goal"
position = [90.0, 10.0, 5.0]
reward = 1.0
"#;

#[test]
fn a_moving_obstacle_blocking_a_corridor_forces_waiting() {
    let sc = world(
        [100.0, 20.0, 10.0],
        30.0,
        [10.0, 10.0, 5.0],
        10.0,
        GATE,
        TIME_ONLY,
    );
    let p = planner(&sc);
    let t = task(&sc, "goal");
    let plan = p.plan(&dep(&sc, 0.0), &t);
    assert_eq!(plan.status, PlanStatus::Solved);
    // Wait at x = 44.5 until t = 5, then 45.5 m at 10 m/s.
    assert!(
        (plan.arrival_time - 9.55).abs() < 1e-3,
        "arrival {}",
        plan.arrival_time
    );
    assert!(
        plan.arrival_time > 8.0 + 1.0,
        "the free straight line (8 s) would go through the gate"
    );
    check_verified(&sc, &plan, &t);
}

/// A fast box sweeping the corridor: the agent must dodge over or wait.
const SWEEP: &str = r#"
[[world.moving_obstacles]]
name = "sweeper"
min = [40.0, 0.0, 0.0]
max = [50.0, 20.0, 6.0]
velocity = [4.0, 0.0, 0.0]

[[tasks]]
name = "goal"
position = [90.0, 10.0, 3.0]
reward = 1.0
"#;

#[test]
fn a_sweeping_obstacle_gives_a_verified_detour() {
    let sc = world(
        [100.0, 20.0, 12.0],
        40.0,
        [10.0, 10.0, 3.0],
        10.0,
        SWEEP,
        PAPER,
    );
    let p = planner(&sc);
    let t = task(&sc, "goal");
    let plan = p.plan(&dep(&sc, 0.0), &t);
    assert_eq!(plan.status, PlanStatus::Solved);
    // The straight line at z = 3 would hit the box: the trajectory climbs above it.
    let top = plan
        .control_points
        .iter()
        .flatten()
        .map(|x| x[2])
        .fold(0.0, f64::max);
    assert!(
        top >= 6.5 - 1e-6,
        "max altitude {top}: must pass over the sweeper"
    );
    check_verified(&sc, &plan, &t);
}

#[test]
fn a_moving_task_is_met_where_it_is_then() {
    let extra = "[[tasks]]\nname = \"car\"\nposition = [50.0, 50.0, 5.0]\nvelocity = [2.0, 0.0, 0.0]\nwindow = [0.0, 20.0]\nreward = 1.0\n";
    let sc = world(
        [100.0, 100.0, 20.0],
        30.0,
        [10.0, 50.0, 5.0],
        10.0,
        extra,
        TIME_ONLY,
    );
    let p = planner(&sc);
    let t = task(&sc, "car");
    let plan = p.plan(&dep(&sc, 0.0), &t);
    assert_eq!(plan.status, PlanStatus::Solved);
    // 10 τ = 40 + 2 τ.
    assert!(
        (plan.arrival_time - 5.0).abs() < 1e-4,
        "arrival {}",
        plan.arrival_time
    );
    let last = *plan.control_points.last().unwrap().last().unwrap();
    let q = t.position_at(last[3]);
    for k in 0..3 {
        assert!(
            (last[k] - q[k]).abs() < 1e-6,
            "final point {last:?} vs task {q:?}"
        );
    }
    check_verified(&sc, &plan, &t);
}

#[test]
fn a_target_blocked_for_its_whole_window_is_infeasible_without_a_solve() {
    let extra = r#"
[[world.moving_obstacles]]
name = "parked"
min = [60.0, 40.0, 0.0]
max = [70.0, 60.0, 10.0]
velocity = [0.0, 0.0, 0.0]
start = 0.0
end = 25.0

[[tasks]]
name = "hidden"
position = [65.0, 50.0, 5.0]
window = [0.0, 20.0]
reward = 1.0
"#;
    let sc = world(
        [100.0, 100.0, 20.0],
        30.0,
        [10.0, 50.0, 5.0],
        10.0,
        extra,
        PAPER,
    );
    let p = planner(&sc);
    let leg = p.plan_with_problem(&dep(&sc, 0.0), &task(&sc, "hidden"));
    assert_eq!(leg.plan.status, PlanStatus::Infeasible);
    assert!(leg.plan.cost.is_infinite() && leg.plan.arrival_time.is_nan());
    assert!(
        leg.attempts.iter().all(|a| a.status.is_none()),
        "pruning alone decides: {:?}",
        leg.attempts
    );
    // Unreachable in time (too far for the window) is infeasible as well.
    let extra2 = "[[tasks]]\nname = \"far\"\nposition = [95.0, 95.0, 5.0]\nwindow = [0.0, 2.0]\nreward = 1.0\n";
    let sc2 = world(
        [100.0, 100.0, 20.0],
        30.0,
        [10.0, 10.0, 5.0],
        10.0,
        extra2,
        PAPER,
    );
    let p2 = planner(&sc2);
    assert_eq!(
        p2.plan(&dep(&sc2, 0.0), &task(&sc2, "far")).status,
        PlanStatus::Infeasible
    );
    // A departure outside the horizon, or non-finite, is infeasible, not a panic.
    assert_eq!(
        p2.plan(&dep(&sc2, 31.0), &task(&sc2, "far")).status,
        PlanStatus::Infeasible
    );
    assert_eq!(
        p2.plan(&dep(&sc2, f64::NAN), &task(&sc2, "far")).status,
        PlanStatus::Infeasible
    );
}

fn best_by_enumeration(p: &stgcs::GcsProblem, max_len: usize) -> (f64, usize) {
    let all = common::all_paths(p, max_len);
    let best = all
        .iter()
        .filter_map(|path| {
            stgcs::solve_restriction(p, path, &stgcs::GcsSettings::default()).map(|(c, _)| c)
        })
        .fold(f64::INFINITY, f64::min);
    (best, all.len())
}

#[test]
fn pruning_does_not_change_the_optimum() {
    // A pillar and a box crossing the direct line: several routes.
    let extra = testkit::ScenarioToml::tables()
        .building("pillar", [40.0, 20.0, 0.0], [50.0, 30.0, 10.0])
        .moving_obstacle("crosser", [60.0, 0.0, 0.0], [66.0, 6.0, 10.0])
        .velocity([0.0, 6.0, 0.0])
        .task("goal", [90.0, 25.0, 5.0], 1.0)
        .to_string();
    let sc = world(
        [100.0, 50.0, 10.0],
        20.0,
        [10.0, 25.0, 5.0],
        10.0,
        &extra,
        PAPER,
    );
    let pruned = planner(&sc);
    let full = planner(&sc).with_pruning(false);
    let (d, t) = (dep(&sc, 0.0), task(&sc, "goal"));
    let leg = pruned.plan_with_problem(&d, &t);
    assert_eq!(leg.plan.status, PlanStatus::Solved);
    let cap = *leg.caps.last().unwrap();
    let pp = pruned.pruned_problem(&d, &t, cap).expect("pruned problem");
    let fp = full
        .pruned_problem(&d, &t, f64::INFINITY)
        .expect("full problem");
    assert!(
        pp.sets.len() < fp.sets.len(),
        "pruning must remove something: {} vs {}",
        pp.sets.len(),
        fp.sets.len()
    );
    let (best_pruned, np) = best_by_enumeration(&pp, 7);
    let (best_full, nf) = best_by_enumeration(&fp, 7);
    assert!(nf > np && np > 0, "paths: full {nf}, pruned {np}");
    assert!(
        (best_pruned - best_full).abs() <= 1e-5 * best_full,
        "optimum over the pruned graph {best_pruned} != over the full graph {best_full}"
    );
    // The planner finds that optimum (small graph, so rounding should).
    assert!(
        leg.plan.cost <= best_full * (1.0 + 1e-4),
        "plan {} vs optimum {best_full}",
        leg.plan.cost
    );
    // And the whole solve without pruning agrees.
    let plan_full = full.plan(&d, &t);
    assert!(plan_full.cost >= best_full * (1.0 - 1e-5));
    assert!(
        plan_full.lower_bound.unwrap() <= best_full + 1e-6
            && leg.plan.lower_bound.unwrap() <= best_full + 1e-6
    );
}

#[test]
fn plans_are_deterministic_and_the_planner_is_shareable() {
    fn shareable<T: Send + Sync>() {}
    shareable::<stgcs::Planner>();
    shareable::<stgcs::WorldGraph>();
    let sc = world(
        [100.0, 100.0, 10.0],
        30.0,
        [20.0, 40.0, 5.0],
        10.0,
        WALL,
        PAPER,
    );
    let p = std::sync::Arc::new(planner(&sc));
    let t = task(&sc, "goal");
    let a = p.plan(&dep(&sc, 0.0), &t);
    let p2 = p.clone();
    let sc2 = sc.clone();
    let b = std::thread::spawn(move || p2.plan(&dep(&sc2, 0.0), &t))
        .join()
        .unwrap();
    assert_eq!(a.status, PlanStatus::Solved);
    assert_eq!(a.cost.to_bits(), b.cost.to_bits());
    assert_eq!(a.set_path, b.set_path);
    assert_eq!(a.control_points, b.control_points);
}

#[test]
fn settings_validate() {
    let sc = world(
        [100.0, 100.0, 50.0],
        30.0,
        [10.0, 10.0, 10.0],
        10.0,
        TASK_FAR,
        TIME_ONLY,
    );
    let mut s = stgcs::PlannerSettings::from_scenario(&sc, 0);
    assert!(s.validate().is_ok());
    assert_eq!(s.seed, 3);
    assert_eq!(s.max_speed, 10.0);
    s.max_speed = -1.0;
    assert!(s.validate().is_err());
    s.max_speed = 10.0;
    s.min_dt = 0.0;
    assert!(s.validate().is_err());
}

/// Where the still boxes of the straight-line tests stand, far from the
/// route from (10, 20, 10) to (60, 20, 10): a corner and a side street.
const CORNER: ([f64; 3], [f64; 3]) = ([80.0, 0.0, 0.0], [90.0, 5.0, 5.0]);
const SIDE: ([f64; 3], [f64; 3]) = ([20.0, 35.0, 0.0], [30.0, 40.0, 5.0]);

/// A still box at `at` over [start, end] (`None`: to the horizon).
fn still_box(name: &str, at: ([f64; 3], [f64; 3]), start: f64, end: Option<f64>) -> String {
    let (lo, hi) = at;
    let end = end.map_or(String::new(), |e| format!("end = {e}\n"));
    format!(
        "[[world.moving_obstacles]]\nname = \"{name}\"\nmin = {lo:?}\nmax = {hi:?}\n\
         velocity = [0.0, 0.0, 0.0]\nstart = {start}\n{end}\n"
    )
}

/// The 100 x 40 x 30 m world of [`straight_line_legs`] with `boxes` and
/// the goal at (60, 20, 10).
fn straight_line_world(boxes: &[String]) -> scenario::Scenario {
    let extra = boxes.concat()
        + "[[tasks]]\nname = \"goal\"\nposition = [60.0, 20.0, 10.0]\nreward = 1.0\n";
    world(
        [100.0, 40.0, 30.0],
        30.0,
        [10.0, 20.0, 10.0],
        10.0,
        &extra,
        TIME_ONLY,
    )
}

/// The 5 s straight line (50 m at 10 m/s) from each departure time, in
/// [`straight_line_world`]; a curve still lasts 0.15 s in each set it
/// crosses, so cutting a set's corner may cost up to that much.
fn straight_line_legs(boxes: &[String], departures: &[f64]) {
    let sc = straight_line_world(boxes);
    let p = planner(&sc);
    let t = task(&sc, "goal");
    for &t0 in departures {
        let plan = p.plan(&dep(&sc, t0), &t);
        assert_eq!(
            plan.status,
            PlanStatus::Solved,
            "from {t0}: {:?}",
            plan.reason
        );
        assert!(
            plan.cost > 5.0 - 1e-3 && plan.cost < 5.0 + 0.15 + 1e-3,
            "from {t0}: cost {}",
            plan.cost
        );
        check_verified(&sc, &plan, &t);
    }
}

/// Two boxes appearing 0.02 s apart (the later one first in the file):
/// splitting the piece before the first one at the second's start would
/// leave a 0.02 s rest, which the second's spatial facets then cut across
/// the whole box (random oracle worlds with eight moving obstacles: a leg
/// "not connected", another certified 28 % above the oracle's cost).
#[test]
fn obstacles_appearing_moments_apart_leave_no_sliver_between_them() {
    let boxes = [
        still_box("later", CORNER, 5.0, None),
        still_box("earlier", SIDE, 4.98, None),
    ];
    // Leaving at t = 4 the line crosses t = 4.98..5.
    straight_line_legs(&boxes, &[4.0]);
}

/// A box that appears 0.03 s after the departure and another that appears
/// 0.1 s after the first one vanishes. Splitting the whole box at each
/// appearance would leave it cut into pieces of 0.03 s and 0.1 s, shorter
/// than a curve (order 3 × min_dt 0.05 = 0.15 s): the departure (in the
/// first) and every trajectory through t = 2.05 (in the second) could not
/// be flown. Found on random oracle worlds (seeds 20, 22, 24: legs
/// reported not connected where the straight line was free).
#[test]
fn obstacles_appearing_moments_apart_do_not_cut_the_free_space_in_time() {
    let boxes = [
        still_box("early", CORNER, 0.03, Some(2.0)),
        still_box("next", SIDE, 2.1, Some(20.0)),
    ];
    // From t = 0 the line spends 0.05 s in the set beside the second box
    // at t = 2.0..2.05 (5.1 s); from t = 0.5 it crosses t = 2.05.
    straight_line_legs(&boxes, &[0.0, 0.5]);
}

/// Leaving at t = 4.95, the departure's set (beside a box that vanishes
/// at 5) has no room for a 0.15 s curve. The first curve is flown outside
/// the graph, straight towards the goal at full speed, and the leg costs
/// what the straight line does (5 s), not "not connected" and not a
/// 0.15 s hover first (5.15 s).
#[test]
fn a_departure_just_before_its_set_ends_flies_its_first_curve_outside_the_graph() {
    let boxes = [still_box("gone", CORNER, 0.0, Some(5.0))];
    let sc = straight_line_world(&boxes);
    let t = task(&sc, "goal");
    let plan = planner(&sc).plan(&dep(&sc, 4.95), &t);
    assert_eq!(plan.status, PlanStatus::Solved, "{:?}", plan.reason);
    assert!((plan.cost - 5.0).abs() < 1e-3, "cost {}", plan.cost);
    let first = &plan.control_points[0];
    let (a, b) = (first[0], first[first.len() - 1]);
    assert_eq!(a[..3], sc.agents[0].start[..]);
    assert!((b[0] - a[0] - 1.5).abs() < 1e-4 && b[1] == a[1] && b[2] == a[2]);
    assert!((b[3] - 5.1).abs() < 1e-9);
    assert_eq!(plan.control_points.len(), plan.set_path.len());
    check_verified(&sc, &plan, &t);
}

/// A trapped departure facing a wall 1 m ahead that stands until 5.2 s
/// (leaving at 5.1 s, every set there ends at 5.2): the straight first
/// curve would hit the wall, so the agent hovers 0.15 s where it is, and
/// the wall is gone by then (5.15 s in all).
#[test]
fn a_trapped_departure_facing_a_wall_hovers_first() {
    let wall = ([11.0, 15.0, 0.0], [12.0, 25.0, 15.0]);
    let sc = straight_line_world(&[still_box("wall", wall, 0.0, Some(5.2))]);
    let t = task(&sc, "goal");
    let plan = planner(&sc).plan(&dep(&sc, 5.1), &t);
    assert_eq!(plan.status, PlanStatus::Solved, "{:?}", plan.reason);
    let hover = &plan.control_points[0];
    assert!(hover.iter().all(|p| p[..3] == sc.agents[0].start[..]));
    assert!((hover[hover.len() - 1][3] - 5.25).abs() < 1e-9);
    assert!((plan.cost - 5.15).abs() < 1e-3, "cost {}", plan.cost);
    check_verified(&sc, &plan, &t);
}
