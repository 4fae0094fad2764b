//! Convergence and agreement on the simulated network, over many seeded
//! random instances, topologies, delays and losses (DESIGN.md §9).

use cbba::sim::{adjacency, SimConfig, SimNetwork, SimStatus};
use cbba::{CbbaAgent, CbbaConfig, Scorer, StraightLineScorer};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use scenario::{Task, Topology, Weights};

struct Instance {
    starts: Vec<[f64; 3]>,
    speeds: Vec<f64>,
    capacity: usize,
    tasks: Vec<Task>,
    weights: Weights,
}

fn instance(rng: &mut ChaCha8Rng, n: usize, m: usize, capacity: usize) -> Instance {
    let p = |rng: &mut ChaCha8Rng| {
        [
            rng.gen_range(0.0..200.0),
            rng.gen_range(0.0..200.0),
            rng.gen_range(5.0..30.0),
        ]
    };
    let tasks = (0..m)
        .map(|j| {
            let moving = rng.gen_bool(0.3);
            let windowed = rng.gen_bool(0.3);
            Task {
                name: format!("t{j}"),
                position: p(rng),
                velocity: if moving {
                    [rng.gen_range(-6.0..6.0), rng.gen_range(-6.0..6.0), 0.0]
                } else {
                    [0.0; 3]
                },
                window: Some(if windowed {
                    let a = rng.gen_range(0.0..20.0);
                    [a, a + rng.gen_range(5.0..40.0)]
                } else {
                    [0.0, 120.0]
                }),
                reward: rng.gen_range(20.0..100.0),
                duration: if rng.gen_bool(0.3) {
                    rng.gen_range(0.0..5.0)
                } else {
                    0.0
                },
            }
        })
        .collect();
    Instance {
        starts: (0..n).map(|_| p(rng)).collect(),
        speeds: (0..n).map(|_| rng.gen_range(8.0..14.0)).collect(),
        capacity,
        tasks,
        weights: Weights {
            time: 1.0,
            distance: rng.gen_range(0.0..0.1),
            smooth: 0.0,
        },
    }
}

fn scorers(inst: &Instance) -> Vec<StraightLineScorer> {
    (0..inst.starts.len())
        .map(|i| {
            StraightLineScorer::new(inst.starts[i], inst.speeds[i], inst.weights, &inst.tasks)
                .unwrap()
        })
        .collect()
}

fn agents(inst: &Instance, warping: bool) -> Vec<CbbaAgent> {
    let n = inst.starts.len();
    (0..n)
        .map(|id| {
            CbbaAgent::new(CbbaConfig {
                id,
                n_agents: n,
                capacity: inst.capacity,
                rewards: inst.tasks.iter().map(|t| t.reward).collect(),
                bid_warping: warping,
                bundle: Default::default(),
            })
            .unwrap()
        })
        .collect()
}

const TOPOLOGIES: [Topology; 4] = [
    Topology::Full,
    Topology::Ring,
    Topology::Line,
    Topology::Star,
];

fn net_config(rng: &mut ChaCha8Rng, topo: &Topology, n: usize, seed: u64) -> SimConfig {
    let mut cfg = SimConfig::new(adjacency(topo, n).unwrap(), seed);
    cfg.delay_min_ms = rng.gen_range(0..30);
    cfg.delay_max_ms = cfg.delay_min_ms + rng.gen_range(0..200);
    cfg.loss = [0.0, 0.1, 0.3][rng.gen_range(0..3)];
    cfg.duplicate = [0.0, 0.2][rng.gen_range(0..2)];
    cfg.quiet_ms = 2000;
    cfg
}

/// The invariants of a finished run, on the living agents.
fn check_invariants(net: &mut SimNetwork<StraightLineScorer>, what: &str) {
    let n = net.agents.len();
    let living: Vec<usize> = (0..n).filter(|&i| net.alive[i]).collect();
    let z = net.agents[living[0]].z().to_vec();
    for &i in &living {
        let a = &net.agents[i];
        assert_eq!(a.z(), &z[..], "{what}: agent {i} disagrees on z");
        assert!(
            a.bundle().len() <= a.config().capacity,
            "{what}: agent {i} over capacity"
        );
        let mut p = a.path().to_vec();
        let mut b = a.bundle().to_vec();
        p.sort();
        b.sort();
        assert_eq!(p, b, "{what}: path and bundle hold the same tasks");
        for &j in a.bundle() {
            assert_eq!(
                z[j],
                Some(i),
                "{what}: agent {i} holds task {j} it does not win"
            );
        }
    }
    for (j, w) in z.iter().enumerate() {
        let holders: Vec<usize> = living
            .iter()
            .copied()
            .filter(|&i| net.agents[i].bundle().contains(&j))
            .collect();
        match w {
            Some(w) => assert_eq!(holders, vec![*w], "{what}: task {j} winner vs holders"),
            None => assert!(holders.is_empty(), "{what}: task {j} held without a winner"),
        }
        if let Some(w) = w {
            assert!(net.alive[*w], "{what}: dead agent {w} still wins task {j}");
        }
    }
    // A fixed point: nobody can add anything.
    for &i in &living {
        let (a, s) = (&mut net.agents[i], &mut net.scorers[i]);
        assert!(
            !a.build_bundle(s),
            "{what}: agent {i} still finds a winnable task"
        );
    }
}

#[test]
fn converges_to_agreement_on_every_topology_with_delays_and_losses() {
    let mut rng = ChaCha8Rng::seed_from_u64(2024);
    let mut runs = 0;
    // CBBA_SIM_SEEDS widens the sweep for a local soak run.
    let seeds = std::env::var("CBBA_SIM_SEEDS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(40u64);
    for seed in 0..seeds {
        let n = rng.gen_range(2..=6);
        let m = rng.gen_range(1..=10);
        let capacity = rng.gen_range(1..=3);
        let inst = instance(&mut rng, n, m, capacity);
        for topo in &TOPOLOGIES {
            let cfg = net_config(&mut rng, topo, n, seed);
            let what = format!(
                "seed {seed} {topo:?} n={n} m={m} L={capacity} loss={}",
                cfg.loss
            );
            let mut net = SimNetwork::new(agents(&inst, true), scorers(&inst), cfg).unwrap();
            let out = net.run();
            assert_eq!(out.status, SimStatus::Quiet, "{what}: {out:?}");
            assert!(out.agreed, "{what}: {out:?}");
            check_invariants(&mut net, &what);
            runs += 1;
        }
    }
    assert_eq!(runs, 4 * seeds);
}

/// Centralised sequential greedy with capacity 1, written independently of
/// the crate's bundle code: repeatedly give the best remaining (agent, task)
/// pair, ties to the lower agent then the lower task; bids ≤ 0 never win.
fn sequential_greedy(inst: &Instance, living: &[usize]) -> Vec<Option<usize>> {
    let mut sc = scorers(inst);
    let m = inst.tasks.len();
    let bid = |i: usize, j: usize, sc: &mut Vec<StraightLineScorer>| {
        let start = sc[i].start();
        sc[i]
            .leg(&start, j)
            .map(|l| inst.tasks[j].reward - l.cost)
            .filter(|&b| b > 0.0)
    };
    let mut winner = vec![None; m];
    let mut free: Vec<usize> = living.to_vec();
    loop {
        let mut best: Option<(f64, usize, usize)> = None;
        for &i in &free {
            for j in (0..m).filter(|&j| winner[j].is_none()) {
                if let Some(b) = bid(i, j, &mut sc) {
                    if best.is_none_or(|(bb, _, _)| b > bb) {
                        best = Some((b, i, j));
                    }
                }
            }
        }
        let Some((_, i, j)) = best else { break };
        winner[j] = Some(i);
        free.retain(|&a| a != i);
    }
    winner
}

#[test]
fn capacity_one_equals_sequential_greedy_whatever_the_network() {
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    for seed in 0..60u64 {
        let n = rng.gen_range(2..=7);
        let m = rng.gen_range(1..=9);
        let inst = instance(&mut rng, n, m, 1);
        let greedy = sequential_greedy(&inst, &(0..n).collect::<Vec<_>>());
        for topo in &TOPOLOGIES {
            let cfg = net_config(&mut rng, topo, n, seed);
            let what = format!("seed {seed} {topo:?} n={n} m={m} loss={}", cfg.loss);
            let mut net = SimNetwork::new(agents(&inst, true), scorers(&inst), cfg).unwrap();
            let out = net.run();
            assert_eq!(out.status, SimStatus::Quiet, "{what}");
            check_invariants(&mut net, &what);
            assert_eq!(net.agents[0].z(), &greedy[..], "{what}");
        }
    }
}

/// An agent dies after the first allocation settled: the others release
/// its tasks and re-auction them. With capacity 1 the living keep what they
/// won (bids do not depend on other tasks, and nobody outbid them before),
/// and the freed tasks end up won or unwinnable (the fixed-point check).
#[test]
fn a_dead_agents_tasks_are_reauctioned() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut reassigned = 0;
    for seed in 0..30u64 {
        let n = rng.gen_range(3..=6);
        let m = rng.gen_range(1..n); // spare agents to take freed tasks
        let inst = instance(&mut rng, n, m, 1);
        let dead = rng.gen_range(0..n);
        // CBBA's pre-death allocation is the greedy one (test above).
        let before = sequential_greedy(&inst, &(0..n).collect::<Vec<_>>());
        let mut cfg = net_config(&mut rng, &Topology::Full, n, seed);
        cfg.deaths = vec![(5_000, dead)];
        let what = format!("seed {seed} n={n} m={m} dead={dead}");
        let mut net = SimNetwork::new(agents(&inst, true), scorers(&inst), cfg).unwrap();
        let out = net.run();
        assert_eq!(out.status, SimStatus::Quiet, "{what}");
        assert!(out.agreed, "{what}");
        assert!(
            out.last_change_ms >= 5_000,
            "{what}: the death was processed"
        );
        check_invariants(&mut net, &what);
        let living = (0..n).find(|&i| i != dead).unwrap();
        let after = net.agents[living].z().to_vec();
        for j in 0..m {
            match before[j] {
                Some(w) if w == dead => {
                    if after[j].is_some() {
                        reassigned += 1;
                    }
                }
                w => assert_eq!(after[j], w, "{what}: task {j} changed hands"),
            }
        }
    }
    assert!(
        reassigned > 5,
        "the test must exercise re-auctions ({reassigned})"
    );
}

#[test]
fn runs_repeat_bit_for_bit() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let inst = instance(&mut rng, 5, 8, 2);
    let cfg = net_config(&mut rng, &Topology::Ring, 5, 3);
    let run = || {
        let mut net = SimNetwork::new(agents(&inst, true), scorers(&inst), cfg.clone()).unwrap();
        let out = net.run();
        (
            out,
            net.agents
                .iter()
                .map(|a| (a.digest(), a.path().to_vec()))
                .collect::<Vec<_>>(),
        )
    };
    assert_eq!(run(), run());
}

/// Travel-time scores lack diminishing marginal gains, so plain CBBA can
/// cycle; bid warping restores convergence. Find an instance where the
/// unwarped run never settles, and check the warped run of the same
/// instance and network settles in agreement.
#[test]
fn bid_warping_is_what_makes_travel_time_bids_converge() {
    let mut rng = ChaCha8Rng::seed_from_u64(77);
    let mut cycling = 0;
    for seed in 0..60u64 {
        let n = rng.gen_range(4..=9);
        let m = rng.gen_range(4..=12);
        let capacity = rng.gen_range(2..=4);
        let inst = instance(&mut rng, n, m, capacity);
        let mut cfg = net_config(&mut rng, &Topology::Ring, n, seed);
        cfg.max_ms = 30_000;
        let mut plain = SimNetwork::new(agents(&inst, false), scorers(&inst), cfg.clone()).unwrap();
        if plain.run().status != SimStatus::TimedOut {
            continue;
        }
        cycling += 1;
        let what = format!("seed {seed} n={n} m={m} L={capacity}");
        let mut warped = SimNetwork::new(agents(&inst, true), scorers(&inst), cfg).unwrap();
        let out = warped.run();
        assert_eq!(out.status, SimStatus::Quiet, "{what}");
        assert!(out.agreed, "{what}");
        check_invariants(&mut warped, &what);
        if cycling == 2 {
            break;
        }
    }
    assert!(
        cycling > 0,
        "no cycling instance found: the test shows nothing"
    );
}

/// Two halves allocate on their own (conflicting), then the partition
/// heals and the whole team reconciles to one conflict-free assignment.
#[test]
fn partitioned_halves_reconcile_after_healing() {
    let mut rng = ChaCha8Rng::seed_from_u64(31);
    let mut conflicts_seen = 0;
    for seed in 0..30u64 {
        let n = rng.gen_range(4..=7);
        let m = rng.gen_range(2..=10);
        let capacity = rng.gen_range(1..=3);
        let inst = instance(&mut rng, n, m, capacity);
        let mut cfg = net_config(&mut rng, &Topology::Full, n, seed);
        let half = n / 2;
        cfg.partitions = vec![scenario::Partition {
            start_ms: 0,
            end_ms: Some(4_000),
            groups: vec![(0..half).collect(), (half..n).collect()],
        }];
        let what = format!("seed {seed} n={n} m={m} L={capacity}");
        // Stop at the heal: the halves disagree then (when they compete).
        let mut split = cfg.clone();
        split.partitions[0].end_ms = None;
        split.max_ms = 3_900;
        let mut during = SimNetwork::new(agents(&inst, true), scorers(&inst), split).unwrap();
        during.run();
        if during.agents[0].z() != during.agents[n - 1].z() {
            conflicts_seen += 1;
        }
        let mut net = SimNetwork::new(agents(&inst, true), scorers(&inst), cfg).unwrap();
        let out = net.run();
        assert_eq!(out.status, SimStatus::Quiet, "{what}: {out:?}");
        assert!(out.agreed, "{what}: {out:?}");
        check_invariants(&mut net, &what);
    }
    assert!(
        conflicts_seen > 10,
        "partitions must cause disagreement first ({conflicts_seen})"
    );
}

/// An agent crashes and comes back empty-handed: the team re-auctions its
/// tasks, then takes it back in. With an epoch counter floor its messages
/// are fresh at once; with a naive restart at 0 it lifts its counter above
/// the stamps its peers relay, so it is not ignored for long either.
#[test]
fn restarted_agents_rejoin() {
    use cbba::sim::Restart;
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    for seed in 0..30u64 {
        let n = rng.gen_range(3..=6);
        let m = rng.gen_range(2..=10);
        let capacity = rng.gen_range(1..=3);
        let inst = instance(&mut rng, n, m, capacity);
        let agent = rng.gen_range(0..n);
        for floor in [1u64 << 40, 0] {
            let mut cfg = net_config(&mut rng, &Topology::Ring, n, seed);
            cfg.restarts = vec![Restart {
                agent,
                down_ms: 3_000,
                up_ms: 6_000,
                counter_floor: floor,
            }];
            let what =
                format!("seed {seed} n={n} m={m} L={capacity} restart {agent} floor {floor}");
            let mut net = SimNetwork::new(agents(&inst, true), scorers(&inst), cfg).unwrap();
            let out = net.run();
            assert_eq!(out.status, SimStatus::Quiet, "{what}: {out:?}");
            assert!(out.agreed, "{what}: {out:?}");
            assert!(net.alive.iter().all(|&a| a));
            assert!(
                net.agents.iter().all(|a| !a.is_dead(agent)),
                "{what}: everyone counts the restarted agent again"
            );
            check_invariants(&mut net, &what);
            if floor > 0 {
                assert!(net.agents[agent].counter() > floor);
            }
        }
    }
}
