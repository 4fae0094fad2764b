//! The ST-GCS scorer on the paper's experiment 2: real Clarabel solves.

use std::sync::Arc;

use cbba::{CbbaAgent, CbbaConfig, Scorer, StgcsScorer};
use stgcs::{Departure, Target, WorldGraph};

fn exp2() -> scenario::Scenario {
    scenario::Scenario::load(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../configs/paper-exp2.toml"
    ))
    .unwrap()
}

fn scorer(s: &scenario::Scenario, agent: usize, graph: &Arc<WorldGraph>) -> StgcsScorer {
    StgcsScorer::from_scenario(s, agent, graph.clone()).unwrap()
}

fn graph(s: &scenario::Scenario) -> Arc<WorldGraph> {
    Arc::new(WorldGraph::build(s, s.agents[0].radius).unwrap())
}

const SW: usize = 0;
const NW: usize = 1;
const SE: usize = 3;
const EASTBOUND: usize = 4;

#[test]
fn legs_are_cached_by_departure_and_middle_insertion_replans_only_later_legs() {
    let s = exp2();
    let g = graph(&s);
    let mut sc = scorer(&s, 0, &g);
    let p = sc.evaluate(&[SW, NW]);
    assert!(p.feasible);
    assert_eq!((sc.stats().solves, sc.stats().cache_hits), (2, 0));
    // Same path again: all from the cache.
    let again = sc.evaluate(&[SW, NW]);
    assert_eq!(again, p);
    assert_eq!((sc.stats().solves, sc.stats().cache_hits), (2, 2));
    // Insert SE in the middle: start→SW is reused; SW→SE and SE→NW are new.
    let mid = sc.evaluate(&[SW, SE, NW]);
    assert!(mid.feasible);
    assert_eq!((sc.stats().solves, sc.stats().cache_hits), (4, 3));
    assert_eq!(mid.legs[0], p.legs[0]);
    // Append to the original: only the last leg is new.
    sc.evaluate(&[SW, NW, SE]);
    assert_eq!((sc.stats().solves, sc.stats().cache_hits), (5, 5));
    // Legs chain: each departs where and when the previous met its task.
    for w in mid.legs.windows(2) {
        assert_eq!(w[1].departure, w[0].next);
        assert!(w[1].arrival_time > w[0].arrival_time);
    }
    // A leg the straight line cannot make is infeasible without a solve.
    let late = Departure {
        position: s.agents[0].start,
        time: 50.0,
    };
    assert!(sc.leg(&late, EASTBOUND).is_none());
    assert_eq!(sc.stats().solves, 5);
    assert_eq!(sc.stats().pruned, 1);
}

#[test]
fn committed_plans_come_from_the_cache_and_match_the_bids() {
    let s = exp2();
    let g = graph(&s);
    let mut sc = scorer(&s, 0, &g);
    let mut a = CbbaAgent::new(CbbaConfig::from_scenario(&s, 0).unwrap()).unwrap();
    assert!(a.build_bundle(&mut sc));
    assert!(!a.bundle().is_empty() && a.bundle().len() <= 2);
    for &j in a.bundle() {
        assert!(a.y()[j] > 0.0 && a.y()[j] < s.tasks[j].reward);
    }
    let solves = sc.stats().solves;
    let committed = a.committed(&mut sc);
    assert!(committed.feasible);
    let plans = sc.leg_plans(a.path()).unwrap();
    assert_eq!(
        sc.stats().solves,
        solves,
        "the committed path is all cached"
    );
    assert_eq!(plans.len(), a.path().len());
    let mut curves = Vec::new();
    let mut visits = Vec::new();
    for ((plan, leg), &j) in plans.iter().zip(&committed.legs).zip(a.path()) {
        assert_eq!(
            plan.arrival_time, leg.arrival_time,
            "bid arrival = trajectory arrival"
        );
        assert_eq!(plan.cost, leg.cost);
        let first = plan.control_points[0][0];
        assert_eq!([first[0], first[1], first[2], first[3]], {
            let d = leg.departure;
            [d.position[0], d.position[1], d.position[2], d.time]
        });
        curves.extend(plan.control_points.iter().cloned());
        visits.push((Target::from_task(&s.tasks[j]), leg.arrival_time));
    }
    let report = stgcs::verify::verify_trajectory(&s, 0, &curves, &visits);
    assert!(report.ok(), "{:?}", report.violations);
}

/// The whole allocation of paper-exp2 over the simulated network with
/// ST-GCS bids: agreement, no conflicts, capacity, every task assigned (the
/// paper reports 6/6), every committed trajectory verified.
#[test]
fn paper_exp2_distributed_allocation() {
    use cbba::sim::{adjacency, SimConfig, SimNetwork, SimStatus};
    let s = exp2();
    let g = graph(&s);
    let n = s.agents.len();
    let agents = (0..n)
        .map(|i| CbbaAgent::new(CbbaConfig::from_scenario(&s, i).unwrap()).unwrap())
        .collect();
    let scorers = (0..n).map(|i| scorer(&s, i, &g)).collect();
    let mut cfg = SimConfig::new(adjacency(&s.comms.topology, n).unwrap(), s.mission.seed);
    cfg.loss = 0.2;
    cfg.delay_max_ms = 80;
    let mut net = SimNetwork::new(agents, scorers, cfg).unwrap();
    let out = net.run();
    assert_eq!(out.status, SimStatus::Quiet);
    assert!(out.agreed, "{out:?}");
    let z = net.agents[0].z().to_vec();
    assert!(
        z.iter().all(|w| w.is_some()),
        "all six tasks assigned: {z:?}"
    );
    let mut paths = Vec::new();
    for i in 0..n {
        let (a, sc) = (&net.agents[i], &mut net.scorers[i]);
        assert!(a.bundle().len() <= 2);
        for &j in a.bundle() {
            assert_eq!(z[j], Some(i));
        }
        let c = a.committed(sc);
        assert!(c.feasible);
        let plans = sc.leg_plans(a.path()).unwrap();
        let curves: Vec<_> = plans
            .iter()
            .flat_map(|p| p.control_points.iter().cloned())
            .collect();
        let visits: Vec<_> = a
            .path()
            .iter()
            .zip(&c.arrivals)
            .map(|(&j, &t)| (Target::from_task(&s.tasks[j]), t))
            .collect();
        let rep = stgcs::verify::verify_trajectory(&s, i, &curves, &visits);
        assert!(rep.ok(), "agent {i}: {:?}", rep.violations);
        let names: Vec<&str> = a.path().iter().map(|&j| s.tasks[j].name.as_str()).collect();
        println!(
            "agent {i}: path {names:?} arrivals {:?} stats {:?}",
            c.arrivals,
            sc.stats()
        );
        paths.push(c);
    }
    println!(
        "mission duration {:.2} s, sim {out:?}",
        cbba::mission_duration(&paths)
    );
}

#[test]
fn scorers_are_send_and_any_scorer_follows_the_planner_setting() {
    fn send<T: Send>() {}
    send::<StgcsScorer>();
    send::<cbba::StraightLineScorer>();
    send::<cbba::AnyScorer>();
    send::<CbbaAgent>();

    let mut s = exp2();
    s.planner.bids = scenario::Bids::StraightLine;
    let mut sc = cbba::AnyScorer::from_scenario(&s, 1, None).unwrap();
    assert!(matches!(sc, cbba::AnyScorer::StraightLine(_)));
    let start = sc.start();
    let leg = sc.leg(&start, NW).unwrap();
    let d = (0..3)
        .map(|k| (s.tasks[NW].position[k] - s.agents[1].start[k]).powi(2))
        .sum::<f64>()
        .sqrt();
    let w = s.planner.weights;
    assert!((leg.cost - (w.time * d / 12.0 + w.distance * d)).abs() < 1e-12);
    assert!(
        sc.leg_plans(&[NW]).is_none(),
        "no trajectories from straight lines"
    );
    assert!(
        cbba::AnyScorer::from_scenario(&s, 3, None).is_err(),
        "agent id out of range"
    );

    s.planner.bids = scenario::Bids::Stgcs;
    let mut sc = cbba::AnyScorer::from_scenario(&s, 1, None).unwrap();
    assert!(matches!(sc, cbba::AnyScorer::Stgcs(_)));
    let plans = sc.leg_plans(&[NW]).unwrap();
    assert_eq!(plans.len(), 1);
    assert_eq!(sc.stats().solves, 1);
}

/// Paper experiment 1 (one agent, three rooftop tasks, seven moving
/// obstacles): the paper reports the order East, West, North.
#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "minutes in a debug build (about 7 s in release): cargo test -p cbba --release"
)]
fn paper_exp1_single_agent_order_and_verified_trajectory() {
    let s = scenario::Scenario::load(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../configs/paper-exp1.toml"
    ))
    .unwrap();
    let g = graph(&s);
    let mut sc = scorer(&s, 0, &g);
    let mut a = CbbaAgent::new(CbbaConfig::from_scenario(&s, 0).unwrap()).unwrap();
    a.build_bundle(&mut sc);
    let names: Vec<&str> = a.path().iter().map(|&j| s.tasks[j].name.as_str()).collect();
    assert_eq!(names, ["East", "West", "North"]);
    let c = a.committed(&mut sc);
    let plans = sc.leg_plans(a.path()).unwrap();
    let curves: Vec<_> = plans
        .iter()
        .flat_map(|p| p.control_points.iter().cloned())
        .collect();
    let visits: Vec<_> = a
        .path()
        .iter()
        .zip(&c.arrivals)
        .map(|(&j, &t)| (Target::from_task(&s.tasks[j]), t))
        .collect();
    let rep = stgcs::verify::verify_trajectory(&s, 0, &curves, &visits);
    assert!(rep.ok(), "{:?}", rep.violations);
    println!(
        "exp1: {names:?} arrivals {:?} stats {:?}",
        c.arrivals,
        sc.stats()
    );
}
