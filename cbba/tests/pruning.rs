//! Exact bid pruning and parallel solves: on seeded random instances the
//! pruned search (any thread count) builds the same bundles and
//! bids, to the bit, as solving every candidate; its counters do not depend
//! on the thread count; the scorers' lower bounds are admissible.

use std::sync::Arc;

use cbba::sim::{adjacency, SimConfig, SimNetwork};
use cbba::{
    BundleSettings, BundleStats, CbbaAgent, CbbaConfig, Leg, PathEval, Scorer, ScorerStats,
    StgcsScorer, StraightLineScorer,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use scenario::{Task, Topology, Weights};
use stgcs::{Departure, WorldGraph};

/// Everything a build decides, bids as bits.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Outcome {
    bundle: Vec<usize>,
    path: Vec<usize>,
    y: Vec<u64>,
    z: Vec<Option<usize>>,
}

fn outcome(a: &CbbaAgent) -> Outcome {
    Outcome {
        bundle: a.bundle().to_vec(),
        path: a.path().to_vec(),
        y: a.y().iter().map(|y| y.to_bits()).collect(),
        z: a.z().to_vec(),
    }
}

fn settings(pruning: bool, threads: usize) -> BundleSettings {
    BundleSettings { pruning, threads }
}

fn task(rng: &mut ChaCha8Rng, j: usize, size: f64) -> Task {
    let moving = rng.gen_bool(0.3);
    let windowed = rng.gen_bool(0.4);
    Task {
        name: format!("t{j}"),
        position: [
            rng.gen_range(0.1 * size..0.9 * size),
            rng.gen_range(0.1 * size..0.9 * size),
            rng.gen_range(5.0..15.0),
        ],
        velocity: if moving {
            [rng.gen_range(-4.0..4.0), rng.gen_range(-4.0..4.0), 0.0]
        } else {
            [0.0; 3]
        },
        window: if windowed {
            let a = rng.gen_range(0.0..15.0);
            Some([a, a + rng.gen_range(5.0..30.0)])
        } else {
            None
        },
        reward: [50.0, 80.0, 100.0][rng.gen_range(0..3)],
        duration: if rng.gen_bool(0.3) {
            rng.gen_range(0.0..3.0)
        } else {
            0.0
        },
    }
}

/// Random tasks, some of them exact copies of earlier ones (ties).
fn tasks(rng: &mut ChaCha8Rng, m: usize, size: f64) -> Vec<Task> {
    let mut out: Vec<Task> = Vec::new();
    for j in 0..m {
        if j > 0 && rng.gen_bool(0.25) {
            let mut t = out[rng.gen_range(0..j)].clone();
            t.name = format!("t{j}");
            out.push(t);
        } else {
            out.push(task(rng, j, size));
        }
    }
    out
}

/// A straight-line instance: n agents (some sharing a start and speed, for
/// equal bids), m tasks.
struct Instance {
    starts: Vec<[f64; 3]>,
    speeds: Vec<f64>,
    capacity: usize,
    tasks: Vec<Task>,
    weights: Weights,
}

fn instance(rng: &mut ChaCha8Rng) -> Instance {
    let (n, m) = (rng.gen_range(1..5), rng.gen_range(1..9));
    let mut starts: Vec<[f64; 3]> = Vec::new();
    let mut speeds: Vec<f64> = Vec::new();
    for i in 0..n {
        if i > 0 && rng.gen_bool(0.3) {
            starts.push(starts[i - 1]);
            speeds.push(speeds[i - 1]);
        } else {
            starts.push([rng.gen_range(0.0..200.0), rng.gen_range(0.0..200.0), 10.0]);
            speeds.push(rng.gen_range(6.0..14.0));
        }
    }
    Instance {
        starts,
        speeds,
        capacity: rng.gen_range(1..5),
        tasks: tasks(rng, m, 200.0),
        weights: Weights {
            time: rng.gen_range(0.5..2.0),
            distance: [0.0, 0.02, 0.1][rng.gen_range(0..3)],
            smooth: 0.0,
        },
    }
}

fn straight(inst: &Instance, i: usize) -> StraightLineScorer {
    StraightLineScorer::new(inst.starts[i], inst.speeds[i], inst.weights, &inst.tasks).unwrap()
}

fn agent(inst: &Instance, id: usize, bundle: BundleSettings) -> CbbaAgent {
    CbbaAgent::new(CbbaConfig {
        id,
        n_agents: inst.starts.len(),
        capacity: inst.capacity,
        rewards: inst.tasks.iter().map(|t| t.reward).collect(),
        bid_warping: true,
        bundle,
    })
    .unwrap()
}

/// The straight-line scorer with its bound replaced by the exact cost: the
/// tightest admissible bound, so the search prunes as much as it can and
/// meets bounds equal to scores (up to the rounding margin).
#[derive(Clone)]
struct ExactBound(StraightLineScorer);

impl Scorer for ExactBound {
    fn start(&self) -> Departure {
        self.0.start()
    }
    fn n_tasks(&self) -> usize {
        self.0.n_tasks()
    }
    fn leg(&mut self, from: &Departure, task: usize) -> Option<Leg> {
        self.0.leg(from, task)
    }
    fn stats(&self) -> ScorerStats {
        self.0.stats()
    }
    fn cost_lower_bound(&self, from: &Departure, path: &[usize]) -> Option<f64> {
        let e = self.0.clone().evaluate_from(from, path);
        e.feasible.then(|| e.cost())
    }
}

/// Every candidate (task, insertion index) of `a`'s current path: the bound
/// is at most the planned cost, and `None` only for infeasible tails.
/// Returns how many candidates were checked.
fn check_admissible(a: &CbbaAgent, sc: &mut dyn Scorer, what: &str) -> usize {
    let base = sc.evaluate(a.path());
    if !base.feasible {
        return 0;
    }
    let mut n = 0;
    for j in 0..a.n_tasks() {
        if a.path().contains(&j) {
            continue;
        }
        for k in 0..=a.path().len() {
            let dep = if k == 0 {
                sc.start()
            } else {
                base.legs[k - 1].next
            };
            let mut tail = vec![j];
            tail.extend_from_slice(&a.path()[k..]);
            let lb = sc.cost_lower_bound(&dep, &tail);
            let exact: PathEval = sc.evaluate_from(&dep, &tail);
            match lb {
                None => assert!(!exact.feasible, "{what}: bound says infeasible: {tail:?}"),
                Some(lb) if exact.feasible => {
                    assert!(
                        lb <= exact.cost(),
                        "{what}: bound {lb} above cost {} for {tail:?} from {dep:?}",
                        exact.cost()
                    );
                }
                Some(_) => {}
            }
            n += 1;
        }
    }
    n
}

/// First bundles with straight-line bids (its own bound and the exact one):
/// every thread count gives the reference bundles and bids;
/// counters match across thread counts; the bounds are admissible.
#[test]
fn straight_line_first_bundles_match_the_full_search() {
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let mut total = BundleStats::default();
    let mut tight = BundleStats::default();
    let mut checked = 0;
    for case in 0..300 {
        let inst = instance(&mut rng);
        for id in 0..inst.starts.len() {
            let mut reference = agent(&inst, id, settings(false, 1));
            let mut sc = straight(&inst, id);
            reference.build_bundle(&mut sc);
            let want = outcome(&reference);
            let st = reference.bundle_stats();
            assert_eq!(st.solved, st.candidates);
            assert_eq!(st.pruned, 0);
            checked += check_admissible(&reference, &mut sc, &format!("case {case}"));
            let mut counters = None;
            for threads in [1, 2, 4] {
                let mut a = agent(&inst, id, settings(true, threads));
                a.build_bundle(&mut straight(&inst, id));
                assert_eq!(
                    outcome(&a),
                    want,
                    "case {case} agent {id} threads {threads}"
                );
                let c = a.bundle_stats();
                assert_eq!(c.candidates, st.candidates);
                assert_eq!(c.solved + c.pruned, c.candidates);
                assert_eq!(*counters.get_or_insert(c), c, "threads {threads}");
                let mut e = agent(&inst, id, settings(true, threads));
                e.build_bundle(&mut ExactBound(straight(&inst, id)));
                assert_eq!(outcome(&e), want, "exact bound, case {case}");
                if threads == 1 {
                    total.candidates += c.candidates;
                    total.solved += c.solved;
                    total.pruned += c.pruned;
                    tight.candidates += e.bundle_stats().candidates;
                    tight.solved += e.bundle_stats().solved;
                    tight.pruned += e.bundle_stats().pruned;
                }
            }
        }
    }
    assert!(checked > 1000, "{checked} candidates checked");
    // The test would pass vacuously if nothing were ever pruned.
    assert!(
        total.pruned * 5 > total.candidates,
        "free-space bound pruned too little: {total:?}"
    );
    assert!(tight.pruned > total.pruned, "{tight:?} vs {total:?}");
}

/// Two copies of one task, and two agents with the same start: the pruned
/// search breaks the ties like the full search (lowest task, lowest index;
/// lower agent id in consensus).
#[test]
fn ties_break_like_the_full_search() {
    let t = Task {
        name: "a".into(),
        position: [50.0, 0.0, 10.0],
        velocity: [0.0; 3],
        window: None,
        reward: 100.0,
        duration: 0.0,
    };
    let far = Task {
        position: [-80.0, 0.0, 10.0],
        name: "far".into(),
        ..t.clone()
    };
    let inst = Instance {
        starts: vec![[0.0, 0.0, 10.0]; 2],
        speeds: vec![10.0; 2],
        capacity: 2,
        tasks: vec![far, t.clone(), t.clone(), t],
        weights: Weights {
            time: 1.0,
            distance: 0.0,
            smooth: 0.0,
        },
    };
    for pruning in [false, true] {
        let mut a = agent(&inst, 0, settings(pruning, 1));
        a.build_bundle(&mut straight(&inst, 0));
        assert_eq!(a.bundle(), &[1, 2], "pruning {pruning}");
        // Inserting task 2 before or after task 1 (same place) scores the
        // same: the lowest index wins.
        assert_eq!(a.path(), &[2, 1], "pruning {pruning}");
        let mut e = agent(&inst, 0, settings(pruning, 1));
        e.build_bundle(&mut ExactBound(straight(&inst, 0)));
        assert_eq!(outcome(&e), outcome(&a));
    }
    let runs: Vec<_> = [false, true]
        .map(|pruning| sim_run(&inst, pruning, 2, 5))
        .into_iter()
        .collect();
    assert_eq!(runs[0], runs[1]);
    assert_eq!(runs[0].0[1].z[1], Some(0), "equal bids: agent 0 wins");
}

type Run = (Vec<Outcome>, cbba::sim::SimOutcome);

fn sim_run(inst: &Instance, pruning: bool, threads: usize, seed: u64) -> Run {
    let n = inst.starts.len();
    let agents = (0..n)
        .map(|i| agent(inst, i, settings(pruning, threads)))
        .collect();
    let scorers = (0..n).map(|i| straight(inst, i)).collect();
    let mut cfg = SimConfig::new(adjacency(&Topology::Ring, n).unwrap(), seed);
    cfg.delay_max_ms = 50;
    cfg.loss = 0.1;
    let mut net = SimNetwork::new(agents, scorers, cfg).unwrap();
    let out = net.run();
    (net.agents.iter().map(outcome).collect(), out)
}

/// Whole CBBA runs on the simulated network (rebuilds after consensus,
/// releases, bids capped by warping): identical message for message.
#[test]
fn straight_line_sim_runs_match_the_full_search() {
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    for case in 0..60 {
        let inst = instance(&mut rng);
        let want = sim_run(&inst, false, 1, case);
        assert_eq!(sim_run(&inst, true, 1, case), want, "case {case}");
        assert_eq!(sim_run(&inst, true, 3, case), want, "case {case}");
    }
}

/// A small random world for real ST-GCS legs: one or two buildings, maybe
/// a moving obstacle, two agents, five tasks (copies among them). Drawn
/// again until it validates (no task or start inside a building).
fn world(rng: &mut ChaCha8Rng) -> scenario::Scenario {
    loop {
        if let Ok(s) = scenario::Scenario::from_toml(&world_toml(rng), "random.toml") {
            return s;
        }
    }
}

fn world_toml(rng: &mut ChaCha8Rng) -> String {
    let size = 160.0;
    let mut toml = format!(
        "[mission]\nname = \"rand\"\nhorizon = 40.0\nseed = {}\n\n[world]\nmin = [0.0, 0.0, 0.0]\nmax = [{size}, {size}, 40.0]\n",
        rng.gen_range(0..1000)
    );
    for b in 0..rng.gen_range(1..3) {
        let (x, y) = (rng.gen_range(30.0..110.0), rng.gen_range(30.0..110.0));
        let (w, h) = (rng.gen_range(10.0..30.0), rng.gen_range(15.0..35.0));
        toml += &format!(
            "\n[[world.obstacles]]\nname = \"b{b}\"\nkind = \"building\"\nmin = [{x}, {y}, 0.0]\nmax = [{}, {}, {h}]\n",
            x + w,
            y + w
        );
    }
    if rng.gen_bool(0.5) {
        let y = rng.gen_range(20.0..140.0);
        toml += &format!(
            "\n[[world.moving_obstacles]]\nname = \"car\"\nmin = [0.0, {y}, 0.0]\nmax = [6.0, {}, 6.0]\nvelocity = [5.0, 0.0, 0.0]\n",
            y + 6.0
        );
    }
    toml += "\n[agent_defaults]\nmax_speed = 12.0\ncapacity = 3\nradius = 0.5\n";
    for a in 0..2 {
        toml += &format!(
            "\n[[agents]]\nname = \"a{a}\"\nstart = [{}, {}, 10.0]\n",
            rng.gen_range(5.0..25.0) + a as f64 * 130.0,
            rng.gen_range(5.0..155.0)
        );
    }
    for t in tasks(rng, 5, size) {
        toml += &format!(
            "\n[[tasks]]\nname = \"{}\"\nposition = [{}, {}, {}]\nvelocity = [{}, {}, 0.0]\nreward = {}\nduration = {}\n",
            t.name,
            t.position[0],
            t.position[1],
            t.position[2],
            t.velocity[0],
            t.velocity[1],
            t.reward,
            t.duration
        );
        if let Some([a, b]) = t.window {
            toml += &format!("window = [{a}, {b}]\n");
        }
    }
    toml += "\n[planner]\norder = 3\nmin_dt = 0.05\nweights = { time = 1.0, distance = 0.02, smooth = 0.01 }\nrounding_paths = 10\nrounding_trials = 100\n\n[comms]\ntopology = \"full\"\n";
    toml
}

fn stgcs_first_bundle(
    s: &scenario::Scenario,
    g: &Arc<WorldGraph>,
    id: usize,
    bundle: BundleSettings,
) -> (CbbaAgent, StgcsScorer) {
    let mut cfg = CbbaConfig::from_scenario(s, id).unwrap();
    cfg.bundle = bundle;
    let mut a = CbbaAgent::new(cfg).unwrap();
    let mut sc = StgcsScorer::from_scenario(s, id, g.clone()).unwrap();
    a.build_bundle(&mut sc);
    (a, sc)
}

/// Real ST-GCS solves on small random worlds: the pruned search with 1, 2
/// and 4 threads builds the reference bundles and bids; counters, leg
/// solves and cache hits do not depend on the thread count (only the legs
/// solved ahead in vain do); the bound is admissible on every candidate of
/// the final paths.
#[test]
fn stgcs_first_bundles_match_the_full_search() {
    let mut rng = ChaCha8Rng::seed_from_u64(2026);
    let mut total = BundleStats::default();
    let mut checked = 0;
    let mut speculative = 0;
    for case in 0..6 {
        let s = world(&mut rng);
        let g = Arc::new(WorldGraph::build(&s, s.agents[0].radius).unwrap());
        for id in 0..s.agents.len() {
            let (reference, mut sc) = stgcs_first_bundle(&s, &g, id, settings(false, 1));
            let want = outcome(&reference);
            let (one, sc1) = stgcs_first_bundle(&s, &g, id, settings(true, 1));
            assert_eq!(outcome(&one), want, "case {case} agent {id}");
            assert_eq!(
                sc1.stats().speculative,
                0,
                "one thread solves nothing ahead"
            );
            for threads in [2, 4] {
                let (more, sc2) = stgcs_first_bundle(&s, &g, id, settings(true, threads));
                assert_eq!(
                    outcome(&more),
                    want,
                    "case {case} agent {id}, {threads} threads"
                );
                assert_eq!(one.bundle_stats(), more.bundle_stats());
                let (a, mut b) = (sc1.stats(), sc2.stats());
                speculative += b.speculative;
                b.speculative = 0;
                assert_eq!(a, b, "leg counters, {threads} threads");
            }
            let c = one.bundle_stats();
            total.solved += c.solved;
            total.candidates += c.candidates;
            total.pruned += c.pruned;
            checked += check_admissible(&reference, &mut sc, &format!("world {case}"));
        }
    }
    eprintln!("random worlds: {total:?}, {checked} candidates checked, {speculative} legs solved ahead unused");
    assert!(checked > 20, "{checked} candidates checked");
    assert!(total.pruned > 0, "nothing pruned: {total:?}");
}

/// paper-exp2's first bundles (the benchmark's case), 1 and 2 threads.
#[test]
fn paper_exp2_first_bundles_match_the_full_search() {
    let s = scenario::Scenario::load(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../configs/paper-exp2.toml"
    ))
    .unwrap();
    let g = Arc::new(WorldGraph::build(&s, s.agents[0].radius).unwrap());
    for id in 0..s.agents.len() {
        let (reference, _) = stgcs_first_bundle(&s, &g, id, settings(false, 1));
        for threads in [1, 2] {
            let (a, _) = stgcs_first_bundle(&s, &g, id, settings(true, threads));
            assert_eq!(outcome(&a), outcome(&reference), "agent {id}");
        }
    }
}

/// Legs solved ahead are counted when first asked for, as the solves they
/// stand for; the ones never asked for stay `speculative`.
#[test]
fn prefetched_legs_count_as_solves_when_used() {
    let s = scenario::Scenario::load(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../configs/paper-exp2.toml"
    ))
    .unwrap();
    let g = Arc::new(WorldGraph::build(&s, s.agents[0].radius).unwrap());
    let start = Departure {
        position: s.agents[0].start,
        time: 0.0,
    };
    let paths: Vec<(Departure, Vec<usize>)> =
        vec![(start, vec![0, 1]), (start, vec![3]), (start, vec![0, 2])];
    let mut plain = StgcsScorer::from_scenario(&s, 0, g.clone()).unwrap();
    let mut ahead = StgcsScorer::from_scenario(&s, 0, g.clone()).unwrap();
    ahead.prefetch(&paths, 2);
    // start->0, 0->1, start->3, 0->2 (start->0 once).
    assert_eq!(ahead.stats().speculative, 4);
    assert_eq!(ahead.stats().solves, 0);
    for (from, path) in &paths[..2] {
        assert_eq!(
            ahead.evaluate_from(from, path),
            plain.evaluate_from(from, path)
        );
    }
    let (a, p) = (ahead.stats(), plain.stats());
    assert_eq!(
        (a.solves, a.cache_hits, a.pruned),
        (p.solves, p.cache_hits, p.pruned)
    );
    assert_eq!(
        (a.solves, a.speculative),
        (3, 1),
        "0->2 solved ahead, never used"
    );
    // evaluate_many in parallel counts like one by one.
    let mut many = StgcsScorer::from_scenario(&s, 0, g.clone()).unwrap();
    let evals = many.evaluate_many(&paths, 2);
    for (e, (from, path)) in evals.iter().zip(&paths) {
        assert_eq!(*e, plain.evaluate_from(from, path));
    }
    let mut fresh = StgcsScorer::from_scenario(&s, 0, g).unwrap();
    for (from, path) in &paths {
        fresh.evaluate_from(from, path);
    }
    assert_eq!(many.stats(), fresh.stats());
}
