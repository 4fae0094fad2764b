//! First bundles with ST-GCS bids, three ways in the same run: the full
//! search (every candidate solved: the baseline), exact bid pruning on one
//! thread, and pruning with legs solved ahead on two threads. Every mode
//! starts from cold leg caches; the bench checks that all modes build the
//! same bundles and bids (bit for bit) and prints medians and counters.
//! Then the whole paper-exp2 allocation on the sim network, the
//! straight-line baseline and straight-line bundle timing.
//!
//! `cargo bench -p cbba`. Environment: `CBBA_BENCH_REPEATS` (default 5;
//! fewer on the bigger worlds), `CBBA_BENCH_CITY` (a scenario file, default
//! configs/city-10x30.toml; `none` skips it), `CBBA_BENCH_CITY_AGENTS`
//! (first bundles of this many of its agents, default 2).

use std::sync::Arc;
use std::time::Instant;

use cbba::{
    BundleSettings, BundleStats, CbbaAgent, CbbaConfig, Scorer, ScorerStats, StgcsScorer,
    StraightLineScorer,
};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

fn env_usize(name: &str, default: usize) -> usize {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn load(name: &str) -> scenario::Scenario {
    let path = format!("{}/../configs/{name}", env!("CARGO_MANIFEST_DIR"));
    scenario::Scenario::load(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// The scenario's whole team on the sim network (its topology, its seed),
/// agent `i` bidding with `scorer(i)`: fresh agents and, as built, cold caches.
fn sim_network<S: Scorer>(
    s: &scenario::Scenario,
    scorer: impl Fn(usize) -> S,
) -> cbba::sim::SimNetwork<S> {
    let n = s.agents.len();
    let agents = (0..n)
        .map(|i| CbbaAgent::new(CbbaConfig::from_scenario(s, i).unwrap()).unwrap())
        .collect();
    let scorers = (0..n).map(scorer).collect();
    let cfg = cbba::sim::SimConfig::new(
        cbba::sim::adjacency(&s.comms.topology, n).unwrap(),
        s.mission.seed,
    );
    cbba::sim::SimNetwork::new(agents, scorers, cfg).unwrap()
}

/// Graphs per distinct agent radius, shared by the agents like the runner does.
fn graphs(s: &scenario::Scenario) -> Vec<Arc<stgcs::WorldGraph>> {
    let mut built: Vec<(f64, Arc<stgcs::WorldGraph>)> = Vec::new();
    s.agents
        .iter()
        .map(|a| {
            if let Some((_, g)) = built.iter().find(|(r, _)| *r == a.radius) {
                return g.clone();
            }
            let g = Arc::new(stgcs::WorldGraph::build(s, a.radius).expect("world graph"));
            built.push((a.radius, g.clone()));
            g
        })
        .collect()
}

const fn mode(pruning: bool, threads: usize) -> BundleSettings {
    BundleSettings { pruning, threads }
}

const MODES: [(&str, BundleSettings); 3] = [
    ("full search", mode(false, 1)),
    ("pruned, 1 thread", mode(true, 1)),
    ("pruned, 2 threads", mode(true, 2)),
];

/// (bundle, y bits) of one agent.
type Built = (Vec<usize>, Vec<u64>);

/// One first bundle from a cold cache: time, result, counters.
fn first_bundle(
    s: &scenario::Scenario,
    g: &Arc<stgcs::WorldGraph>,
    id: usize,
    mode: BundleSettings,
) -> (f64, Built, BundleStats, ScorerStats) {
    let t = Instant::now();
    let mut sc = StgcsScorer::from_scenario(s, id, g.clone()).expect("scorer");
    let mut cfg = CbbaConfig::from_scenario(s, id).unwrap();
    cfg.bundle = mode;
    let mut a = CbbaAgent::new(cfg).unwrap();
    a.build_bundle(&mut sc);
    let secs = t.elapsed().as_secs_f64();
    let built = (
        a.bundle().to_vec(),
        a.y().iter().map(|y| y.to_bits()).collect(),
    );
    (secs, built, a.bundle_stats(), sc.stats())
}

/// First bundles of `agents` agents of `s` in every mode; prints a table.
fn compare_modes(label: &str, s: &scenario::Scenario, agents: usize, repeats: usize) {
    let t = Instant::now();
    let gs = graphs(s);
    println!(
        "{label}: {} agents ({} built here), {} tasks; world graph {} sets, {} edges, built in {:.0} ms",
        s.agents.len(),
        agents,
        s.tasks.len(),
        gs[0].num_sets(),
        gs[0].num_edges(),
        t.elapsed().as_secs_f64() * 1e3
    );
    let mut reference: Option<Vec<Built>> = None;
    let mut baseline = 0.0;
    for (name, mode) in MODES {
        let mut totals = Vec::new();
        let mut per_agent = vec![Vec::new(); agents];
        let mut last = Vec::new();
        for _ in 0..repeats {
            last.clear();
            let mut total = 0.0;
            for (id, times) in per_agent.iter_mut().enumerate() {
                let (secs, built, bs, ss) = first_bundle(s, &gs[id], id, mode);
                times.push(secs);
                total += secs;
                last.push((built, bs, ss));
            }
            totals.push(total);
        }
        let built: Vec<Built> = last.iter().map(|l| l.0.clone()).collect();
        let same = match &reference {
            None => {
                reference = Some(built);
                "baseline"
            }
            Some(r) if *r == built => "same bundles and bids",
            Some(_) => "DIFFERENT BUNDLES OR BIDS",
        };
        let (mut bs, mut ss) = (BundleStats::default(), ScorerStats::default());
        for (_, b, s) in &last {
            bs.add(b);
            ss.add(s);
        }
        let m = median(totals);
        if !mode.pruning {
            baseline = m;
        }
        let max_agent = per_agent
            .iter()
            .map(|t| median(t.clone()))
            .fold(0.0, f64::max);
        println!(
            "  {name:<19} median {m:8.3} s (x{:.2} vs full), slowest agent {max_agent:.3} s; candidates {}, solved {}, pruned {}; leg solves {}, cache hits {}, legs rejected {}, solved ahead unused {}; {same}",
            baseline / m,
            bs.candidates,
            bs.solved,
            bs.pruned,
            ss.solves,
            ss.cache_hits,
            ss.pruned,
            ss.speculative,
        );
    }
    if let Some(r) = reference {
        for (id, (bundle, y)) in r.iter().enumerate() {
            let names: Vec<&str> = bundle.iter().map(|&j| s.tasks[j].name.as_str()).collect();
            let bids: Vec<String> = bundle
                .iter()
                .map(|&j| format!("{:.2}", f64::from_bits(y[j])))
                .collect();
            println!("    agent {id}: bundle {names:?} bids {bids:?}");
        }
    }
}

fn main() {
    let repeats = env_usize("CBBA_BENCH_REPEATS", 5);
    let s = load("paper-exp2.toml");
    compare_modes("paper-exp2", &s, s.agents.len(), repeats);
    let s1 = load("paper-exp1.toml");
    compare_modes("paper-exp1", &s1, 1, repeats.min(3));
    let city = std::env::var("CBBA_BENCH_CITY").unwrap_or_else(|_| {
        concat!(env!("CARGO_MANIFEST_DIR"), "/../configs/city-10x30.toml").into()
    });
    if city != "none" {
        let sc = scenario::Scenario::load(&city).unwrap_or_else(|e| panic!("{city}: {e}"));
        let n = env_usize("CBBA_BENCH_CITY_AGENTS", 2).min(sc.agents.len());
        compare_modes(&city, &sc, n, 1);
    }

    let graph = Arc::new(stgcs::WorldGraph::build(&s, s.agents[0].radius).expect("world graph"));
    // The whole allocation over the simulated network (cold caches).
    let mut times = Vec::new();
    let mut summary = String::new();
    for _ in 0..repeats {
        let n = s.agents.len();
        let t = Instant::now();
        let mut net = sim_network(&s, |i| {
            StgcsScorer::from_scenario(&s, i, graph.clone()).unwrap()
        });
        let out = net.run();
        times.push(t.elapsed().as_secs_f64());
        let (solves, hits) = net.scorers.iter().fold((0, 0), |(a, b), sc| {
            (a + sc.stats().solves, b + sc.stats().cache_hits)
        });
        let pruned: u64 = net.agents.iter().map(|a| a.bundle_stats().pruned).sum();
        let paths: Vec<_> = (0..n)
            .map(|i| net.agents[i].committed(&mut net.scorers[i]))
            .collect();
        summary = format!(
            "agreed {}, {} messages, solves {solves}, cache hits {hits}, pruned candidates {pruned}, mission duration {:.2} s",
            out.agreed,
            out.sent,
            cbba::mission_duration(&paths)
        );
    }
    println!(
        "paper-exp2, full allocation on the sim network (pruned, 1 thread): median {:.3} s wall ({summary})",
        median(times)
    );

    // The baseline: allocate with straight-line bids, then fly that
    // allocation with real ST-GCS legs (what the paper argues against).
    {
        let n = s.agents.len();
        let mut net = sim_network(&s, |i| StraightLineScorer::from_scenario(&s, i).unwrap());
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

    for (name, pruning) in [("full search", false), ("pruned", true)] {
        let mut times = Vec::new();
        for _ in 0..repeats.max(20) {
            let t = Instant::now();
            for id in 0..s.agents.len() {
                let mut sc = StraightLineScorer::from_scenario(&s, id).unwrap();
                let mut cfg = CbbaConfig::from_scenario(&s, id).unwrap();
                cfg.bundle.pruning = pruning;
                let mut a = CbbaAgent::new(cfg).unwrap();
                a.build_bundle(&mut sc);
                std::hint::black_box(a.digest());
            }
            times.push(t.elapsed().as_secs_f64());
        }
        println!(
            "paper-exp2, straight-line bids, first bundles, {name}: median {:.1} µs",
            median(times) * 1e6
        );
    }
}
