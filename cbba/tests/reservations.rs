//! The ST-GCS scorer around other agents' reserved trajectories: real
//! Clarabel solves on small open worlds; separation checked by dense
//! sampling of the Bezier curves, independently of the scorer's own check.

use std::sync::Arc;

use cbba::{CbbaAgent, CbbaConfig, Declined, Reservation, Scorer, StgcsScorer};
use stgcs::{Departure, Plan, WorldGraph};

const HORIZON: f64 = 40.0;
const MARGIN: f64 = 0.5;
/// Two agents of radius 0.5 with the margin.
const SEP: f64 = 1.5;
const A: usize = 0;
const B: usize = 1;

/// A 100 x 100 x 30 m open world: agent a flies east along y = 50, agent
/// b north along x = 50, both at 10 m/s, so alone they meet at (50, 50)
/// at t = 4. Task 0 is a's, task 1 b's, task 2 b's with 10 s of service.
fn world() -> scenario::Scenario {
    let toml = format!(
        r#"
[mission]
name = "reservations"
horizon = {HORIZON}

[world]
min = [0.0, 0.0, 0.0]
max = [100.0, 100.0, 30.0]

[agent_defaults]
max_speed = 10.0
capacity = 2
radius = 0.5

[[agents]]
name = "a"
start = [10.0, 50.0, 10.0]

[[agents]]
name = "b"
start = [50.0, 10.0, 10.0]

[[tasks]]
name = "ta"
position = [90.0, 50.0, 10.0]
reward = 100.0

[[tasks]]
name = "tb"
position = [50.0, 90.0, 10.0]
reward = 100.0

[[tasks]]
name = "ts"
position = [50.0, 90.0, 10.0]
reward = 100.0
duration = 10.0

[planner]
separation_margin = {MARGIN}
"#
    );
    scenario::Scenario::from_toml(&toml, "<reservations>").unwrap()
}

fn scorer(s: &scenario::Scenario, agent: usize) -> StgcsScorer {
    let g = Arc::new(WorldGraph::build(s, s.agents[agent].radius).unwrap());
    StgcsScorer::from_scenario(s, agent, g).unwrap()
}

fn start(s: &scenario::Scenario, agent: usize) -> Departure {
    Departure {
        position: s.agents[agent].start,
        time: 0.0,
    }
}

/// A reservation flying straight from `p` at `t0` to `q` at `t1` (waiting
/// at `p` before, hovering at `q` after).
fn straight(agent: usize, p: [f64; 3], t0: f64, q: [f64; 3], t1: f64) -> Reservation {
    Reservation {
        agent,
        radius: 0.5,
        points: vec![
            [p[0], p[1], p[2], 0.0],
            [p[0], p[1], p[2], t0],
            [q[0], q[1], q[2], t1],
            [q[0], q[1], q[2], HORIZON],
        ],
    }
}

/// De Casteljau in 4D.
fn bezier(c: &[[f64; 4]], u: f64) -> [f64; 4] {
    let mut p = c.to_vec();
    for n in (1..p.len()).rev() {
        for i in 0..n {
            p[i] = std::array::from_fn(|k| (1.0 - u) * p[i][k] + u * p[i + 1][k]);
        }
    }
    p[0]
}

/// The reservation's centre at `t`, by linear interpolation of its points.
fn reserved_at(r: &Reservation, t: f64) -> [f64; 3] {
    let p = &r.points;
    let first = p[0];
    if t <= first[3] {
        return [first[0], first[1], first[2]];
    }
    for w in p.windows(2) {
        if t <= w[1][3] && w[1][3] > w[0][3] {
            let s = (t - w[0][3]) / (w[1][3] - w[0][3]);
            return std::array::from_fn(|k| w[0][k] + s * (w[1][k] - w[0][k]));
        }
    }
    let l = p[p.len() - 1];
    [l[0], l[1], l[2]]
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// The closest approach, sampled densely, of a leg's flight and its hover
/// at the end during [arrival, until] to reservation `r`.
fn closest(plan: &Plan, until: f64, r: &Reservation) -> f64 {
    let mut m = f64::INFINITY;
    for c in &plan.control_points {
        for i in 0..=4000 {
            let x = bezier(c, i as f64 / 4000.0);
            m = m.min(dist([x[0], x[1], x[2]], reserved_at(r, x[3])));
        }
    }
    let last = plan.control_points.last().unwrap().last().unwrap();
    let steps = ((until - last[3]) / 1e-3).ceil().max(0.0) as usize;
    for i in 0..=steps {
        let t = (last[3] + i as f64 * 1e-3).min(until);
        m = m.min(dist([last[0], last[1], last[2]], reserved_at(r, t)));
    }
    m
}

#[test]
fn crossing_leg_is_replanned_and_separated_at_every_instant() {
    let s = world();
    let mut a = scorer(&s, A);
    let a_leg = a.leg(&start(&s, A), 0).unwrap();
    let a_plans = a.leg_plans(&[0]).unwrap();
    let res = Reservation::from_plans(A, 0.5, s.agents[A].start, &a_plans, HORIZON);
    assert!(a_leg.arrival_time < 10.0);

    let mut b = scorer(&s, B);
    let from = start(&s, B);
    let alone = b.leg(&from, 1).unwrap();
    let alone_plan = b.cached(&from, 1).unwrap().clone();
    // Alone, b flies through a.
    assert!(closest(&alone_plan, alone.arrival_time, &res) < SEP);
    let before = b.stats();

    b.set_reservations(vec![res.clone()], MARGIN);
    assert_eq!(b.reservations(), std::slice::from_ref(&res));
    let leg = b.leg(&from, 1).unwrap();
    let st = b.stats();
    assert_eq!(st.deconflicted, before.deconflicted + 1);
    assert!(st.graphs >= 1 && st.solves > before.solves);
    assert!(leg.cost >= alone.cost, "{} < {}", leg.cost, alone.cost);
    // What is bid is what is committed: the re-planned trajectory.
    let plans = b.leg_plans(&[1]).unwrap();
    assert_eq!(plans[0].cost, leg.cost);
    assert!(closest(&plans[0], HORIZON, &res) >= SEP - 1e-9);
    // The path (final hover included) is feasible and counted once.
    let eval = b.evaluate(&[1]);
    assert!(eval.feasible);
    assert_eq!(eval.legs[0], leg);
    assert_eq!(b.stats().deconflicted, st.deconflicted);
}

#[test]
fn distant_reservation_leaves_the_leg_bit_identical() {
    let s = world();
    let mut b = scorer(&s, B);
    let from = start(&s, B);
    let alone = b.leg(&from, 1).unwrap();
    // Parked in the far corner the whole mission.
    b.set_reservations(
        vec![straight(
            A,
            [95.0, 95.0, 25.0],
            0.0,
            [95.0, 95.0, 25.0],
            1.0,
        )],
        MARGIN,
    );
    let leg = b.leg(&from, 1).unwrap();
    assert_eq!(leg, alone);
    assert_eq!(leg.cost.to_bits(), alone.cost.to_bits());
    assert_eq!(b.stats().deconflicted, 0);
    assert_eq!(b.stats().graphs, 0);
    assert!(b.evaluate(&[1]).feasible);
}

#[test]
fn final_hover_in_a_reservations_way_makes_the_path_infeasible() {
    let s = world();
    let mut b = scorer(&s, B);
    let from = start(&s, B);
    // Flies along y = 90 through b's task at t = 20, long after b arrives
    // (~8 s) and hovers there.
    let res = straight(A, [0.0, 90.0, 10.0], 15.0, [100.0, 90.0, 10.0], 25.0);
    b.set_reservations(vec![res.clone()], MARGIN);
    let leg = b.leg(&from, 1).unwrap();
    let plan = b.effective(&from, 1).unwrap().clone();
    // The flight itself is clear; the hover until the horizon is not.
    assert!(closest(&plan, leg.arrival_time, &res) >= SEP);
    assert!(closest(&plan, HORIZON, &res) < SEP);
    let eval = b.evaluate(&[1]);
    assert!(!eval.feasible && eval.legs.is_empty());
    assert_eq!(b.evaluate_many(&[(from, vec![1])], 1), vec![eval]);
    assert!(b.leg_plans(&[1]).is_none());
    assert_eq!(b.feasible_alone(&from, &[1]), Some(true));
    // Not last, it is fine.
    assert!(b.evaluate(&[1, 0]).feasible);
    // Bidding agrees (with room for one task, only this one worth it);
    // the reason names the reservation.
    let mut cfg = CbbaConfig::from_scenario(&s, B).unwrap();
    cfg.capacity = 1;
    cfg.rewards = vec![0.0, 100.0, 0.0];
    let mut ag = CbbaAgent::new(cfg).unwrap();
    ag.build_bundle(&mut b);
    assert!(ag.bundle().is_empty());
    assert_eq!(ag.declined(&mut b, 1), Some(Declined::Reserved));
}

#[test]
fn service_hover_conflict_moves_the_arrival() {
    let s = world();
    let mut b = scorer(&s, B);
    let from = start(&s, B);
    let alone = b.leg(&from, 2).unwrap();
    let alone_plan = b.cached(&from, 2).unwrap().clone();
    let dur = s.tasks[2].duration;
    // Passes through the task's point at t = 12, during b's 10 s of
    // service from its alone arrival (~8 s), far from its flight.
    let res = straight(A, [0.0, 90.0, 10.0], 7.0, [100.0, 90.0, 10.0], 17.0);
    assert!(closest(&alone_plan, alone.arrival_time, &res) >= SEP);
    assert!(closest(&alone_plan, alone.arrival_time + dur, &res) < SEP);
    b.set_reservations(vec![res.clone()], MARGIN);
    let leg = b.leg(&from, 2).unwrap();
    let plan = b.effective(&from, 2).unwrap().clone();
    assert_eq!(b.stats().deconflicted, 1);
    assert!(closest(&plan, leg.arrival_time + dur, &res) >= SEP - 1e-9);
    // It cannot be done before the pass: b arrives after it.
    assert!(leg.arrival_time > 12.0 && leg.cost > alone.cost);
    assert_eq!(leg.next.time, leg.arrival_time + dur);
    // With the pass behind it, hovering on until the horizon is clear.
    assert!(b.evaluate(&[2]).feasible);
}

#[test]
fn clearing_reservations_restores_the_alone_costs() {
    let s = world();
    let mut a = scorer(&s, A);
    a.leg(&start(&s, A), 0).unwrap();
    let res = Reservation::from_plans(
        A,
        0.5,
        s.agents[A].start,
        &a.leg_plans(&[0]).unwrap(),
        HORIZON,
    );
    let mut b = scorer(&s, B);
    let from = start(&s, B);
    let alone = b.evaluate(&[1, 2]);
    b.set_reservations(vec![res], MARGIN);
    let with = b.evaluate(&[1]);
    assert!(with.feasible);
    assert_ne!(with.legs[0], alone.legs[0]);
    let solves = b.stats().solves;
    b.set_reservations(Vec::new(), MARGIN);
    let again = b.evaluate(&[1, 2]);
    assert_eq!(again, alone);
    assert_eq!(again.cost().to_bits(), alone.cost().to_bits());
    // From the alone cache: nothing re-solved.
    assert_eq!(b.stats().solves, solves);
    assert_eq!(b.cached(&from, 1).unwrap().cost, alone.legs[0].cost);
}

#[test]
fn replans_are_kept_when_the_parts_avoided_do_not_change() {
    let s = world();
    let mut a = scorer(&s, A);
    a.leg(&start(&s, A), 0).unwrap();
    let a_plans = a.leg_plans(&[0]).unwrap();
    let res = Reservation::from_plans(A, 0.5, s.agents[A].start, &a_plans, HORIZON);
    // A third agent parked far away, then parked elsewhere far away.
    let parked = |p: [f64; 3]| straight(7, p, 0.0, p, 1.0);
    let (r1, r2) = (parked([95.0, 95.0, 25.0]), parked([5.0, 95.0, 25.0]));
    let from = start(&s, B);

    let mut b = scorer(&s, B);
    b.set_reservations(vec![res.clone(), r1], MARGIN);
    let first = b.leg(&from, 1).unwrap();
    let st = b.stats();
    assert_eq!(st.deconflicted, 1);
    b.set_reservations(vec![res.clone(), r2.clone()], MARGIN);
    let again = b.leg(&from, 1).unwrap();
    // Checked again (counted), but not solved again, nor a graph built.
    assert_eq!(b.stats().deconflicted, 2);
    assert_eq!(b.stats().solves, st.solves);
    assert_eq!(b.stats().graphs, st.graphs);
    assert_eq!(again, first);
    let kept = b.leg_plans(&[1]).unwrap();
    // The same as a scorer that never saw the old reservations: the
    // re-plan is a function of the leg and the reservations alone.
    let mut c = scorer(&s, B);
    c.set_reservations(vec![res.clone(), r2], MARGIN);
    let fresh = c.leg(&from, 1).unwrap();
    assert_eq!(fresh, again);
    assert_eq!(fresh.cost.to_bits(), again.cost.to_bits());
    let fresh_plans = c.leg_plans(&[1]).unwrap();
    assert_eq!(fresh_plans[0].control_points, kept[0].control_points);
    assert!(closest(&kept[0], HORIZON, &res) >= SEP - 1e-9);
    // Moving the part avoided makes it a new re-plan.
    let moved = straight(A, [50.0, 40.0, 10.0], 0.0, [50.0, 40.0, 10.0], 1.0);
    b.set_reservations(vec![moved.clone()], MARGIN);
    let around = b.leg(&from, 1).unwrap();
    assert!(b.stats().solves > st.solves);
    let plans = b.leg_plans(&[1]).unwrap();
    assert!(closest(&plans[0], HORIZON, &moved) >= SEP - 1e-9);
    assert!(around.cost.is_finite());
}
