//! First bundles of the three agents of paper-exp2 with ST-GCS bids (target:
//! all three together under 1 s in release, thanks to the leg cache), and
//! with straight-line bids for comparison. Prints medians over repeats;
//! every repeat starts from empty caches. `cargo bench -p cbba`.

use std::sync::Arc;
use std::time::Instant;

use cbba::{AgentConfig, CbbaAgent, Scorer, StgcsScorer, StraightLineScorer};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

fn main() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../configs/paper-exp2.toml");
    let s = scenario::Scenario::load(path).expect("paper-exp2 loads");
    let repeats: usize = std::env::var("CBBA_BENCH_REPEATS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(5);

    let t = Instant::now();
    let graph = Arc::new(stgcs::WorldGraph::build(&s, s.agents[0].radius).expect("world graph"));
    println!(
        "paper-exp2 world graph: {} sets, {} edges, built in {:.1} ms",
        graph.num_sets(),
        graph.num_edges(),
        t.elapsed().as_secs_f64() * 1e3
    );

    let mut times = Vec::new();
    let mut per_agent = vec![Vec::new(); s.agents.len()];
    let mut last = Vec::new();
    for _ in 0..repeats {
        let t_all = Instant::now();
        last.clear();
        for (id, times) in per_agent.iter_mut().enumerate() {
            let t = Instant::now();
            let mut sc = StgcsScorer::from_scenario(&s, id, graph.clone()).expect("scorer");
            let mut a = CbbaAgent::new(AgentConfig::from_scenario(&s, id).unwrap()).unwrap();
            a.build_bundle(&mut sc);
            times.push(t.elapsed().as_secs_f64());
            last.push((a, sc.stats()));
        }
        times.push(t_all.elapsed().as_secs_f64());
    }
    println!("stgcs bids, first bundles of all {} agents: median {:.3} s over {repeats} runs (target < 1 s)", s.agents.len(), median(times));
    for (id, (a, st)) in last.iter().enumerate() {
        let names: Vec<&str> = a
            .bundle()
            .iter()
            .map(|&j| s.tasks[j].name.as_str())
            .collect();
        let bids: Vec<String> = a
            .bundle()
            .iter()
            .map(|&j| format!("{:.2}", a.y()[j]))
            .collect();
        println!(
            "  agent {id}: median {:.3} s, solves {}, cache hits {}, pruned {}, bundle {:?} bids {:?}",
            median(per_agent[id].clone()),
            st.solves,
            st.cache_hits,
            st.pruned,
            names,
            bids
        );
    }

    // The whole allocation over the simulated network (cold caches).
    let mut times = Vec::new();
    let mut summary = String::new();
    for _ in 0..repeats {
        let n = s.agents.len();
        let t = Instant::now();
        let agents = (0..n)
            .map(|i| CbbaAgent::new(AgentConfig::from_scenario(&s, i).unwrap()).unwrap())
            .collect();
        let scorers = (0..n)
            .map(|i| StgcsScorer::from_scenario(&s, i, graph.clone()).unwrap())
            .collect();
        let cfg = cbba::sim::SimConfig::new(
            cbba::sim::adjacency(&s.comms.topology, n).unwrap(),
            s.mission.seed,
        );
        let mut net = cbba::sim::SimNetwork::new(agents, scorers, cfg).unwrap();
        let out = net.run();
        times.push(t.elapsed().as_secs_f64());
        let (solves, hits) = net.scorers.iter().fold((0, 0), |(a, b), sc| {
            (a + sc.stats().solves, b + sc.stats().cache_hits)
        });
        let paths: Vec<_> = (0..n)
            .map(|i| net.agents[i].committed(&mut net.scorers[i]))
            .collect();
        summary = format!(
            "agreed {}, {} messages, solves {solves}, cache hits {hits}, mission duration {:.2} s",
            out.agreed,
            out.sent,
            cbba::mission_duration(&paths)
        );
    }
    println!(
        "stgcs bids, full allocation on the sim network: median {:.3} s wall ({summary})",
        median(times)
    );

    // The baseline: allocate with straight-line bids, then fly that
    // allocation with real ST-GCS legs (what the paper argues against).
    {
        let n = s.agents.len();
        let agents = (0..n)
            .map(|i| CbbaAgent::new(AgentConfig::from_scenario(&s, i).unwrap()).unwrap())
            .collect();
        let scorers = (0..n)
            .map(|i| StraightLineScorer::from_scenario(&s, i).unwrap())
            .collect();
        let cfg = cbba::sim::SimConfig::new(
            cbba::sim::adjacency(&s.comms.topology, n).unwrap(),
            s.mission.seed,
        );
        let mut net = cbba::sim::SimNetwork::new(agents, scorers, cfg).unwrap();
        let out = net.run();
        let mut flown = Vec::new();
        let mut believed = Vec::new();
        let mut desc = Vec::new();
        for i in 0..n {
            let a = &net.agents[i];
            believed.push(a.committed(&mut net.scorers[i]));
            let mut st = StgcsScorer::from_scenario(&s, i, graph.clone()).unwrap();
            let c = a.committed(&mut st);
            let names: Vec<&str> = a.path().iter().map(|&j| s.tasks[j].name.as_str()).collect();
            desc.push(format!(
                "{i}: {names:?}{}",
                if c.feasible {
                    ""
                } else {
                    " (infeasible when flown)"
                }
            ));
            flown.push(c);
        }
        println!(
            "straight-line allocation (agreed {}): {}; believed duration {:.2} s, flown with ST-GCS {:.2} s",
            out.agreed,
            desc.join(", "),
            cbba::mission_duration(&believed),
            cbba::mission_duration(&flown)
        );
    }

    // paper-exp1: one agent, three tasks, seven moving obstacles.
    let path1 = concat!(env!("CARGO_MANIFEST_DIR"), "/../configs/paper-exp1.toml");
    let s1 = scenario::Scenario::load(path1).expect("paper-exp1 loads");
    let t = Instant::now();
    let g1 = Arc::new(stgcs::WorldGraph::build(&s1, s1.agents[0].radius).expect("world graph"));
    let build_ms = t.elapsed().as_secs_f64() * 1e3;
    let mut times = Vec::new();
    let mut summary = String::new();
    for _ in 0..repeats.min(3) {
        let t = Instant::now();
        let mut sc = StgcsScorer::from_scenario(&s1, 0, g1.clone()).expect("scorer");
        let mut a = CbbaAgent::new(AgentConfig::from_scenario(&s1, 0).unwrap()).unwrap();
        a.build_bundle(&mut sc);
        times.push(t.elapsed().as_secs_f64());
        let c = a.committed(&mut sc);
        let names: Vec<&str> = c.path.iter().map(|&j| s1.tasks[j].name.as_str()).collect();
        summary = format!(
            "path {names:?}, mission {:.2} s, solves {}, cache hits {}",
            c.finish_time(),
            sc.stats().solves,
            sc.stats().cache_hits
        );
    }
    println!(
        "paper-exp1 ({} sets, {} edges, built in {build_ms:.0} ms): bundle median {:.3} s ({summary})",
        g1.num_sets(),
        g1.num_edges(),
        median(times)
    );

    let mut times = Vec::new();
    for _ in 0..repeats.max(20) {
        let t = Instant::now();
        for id in 0..s.agents.len() {
            let mut sc = StraightLineScorer::from_scenario(&s, id).unwrap();
            let mut a = CbbaAgent::new(AgentConfig::from_scenario(&s, id).unwrap()).unwrap();
            a.build_bundle(&mut sc);
            std::hint::black_box(a.digest());
        }
        times.push(t.elapsed().as_secs_f64());
    }
    println!(
        "straight-line bids, first bundles: median {:.1} µs",
        median(times) * 1e6
    );
}
