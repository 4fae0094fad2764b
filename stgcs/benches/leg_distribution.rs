//! Per-leg plan times on the paper worlds and the generated cities, one
//! thread, release: for each world, legs from a fixed sample of agents'
//! starts to every task; prints the median, 95th percentile and max of the
//! whole leg (pruning, relaxation, rounding), with the sets and edges of
//! the solved graphs, and the worst legs, in the same run for the baseline
//! (full-order programs on the graph split altitude first: the planner
//! before issue 12's speed work), the current programs on that same graph
//! (the altitude-first facet splitting) and the current planner (of two
//! splitting rules the one with fewer sets), then their costs against the
//! baseline leg by leg.
//!
//! Rounding is seeded (the mission seed), and on a weak relaxation which
//! paths it samples is luck: the baseline's own costs move on many city
//! legs when only its seed changes. So the costs of the baseline and the current planner are also
//! compared over `SEEDS` rounding seeds (the mission seed and the next
//! ones; untimed): per leg the median over the seeds, how many legs the
//! seed alone moves, and for the legs dearer at the mission seed their
//! costs at every seed.
//!
//! Each timed leg runs three times, its median kept (plans are checked
//! identical). `cargo bench -p stgcs --bench leg_distribution [-- /abs/WORLD.toml ...]`.
//!
//! `-- --costs FILE` plans every leg once in each mode at the mission seed,
//! untimed, and writes one line per leg (world, mode, leg, the cost's bits
//! and value) to FILE: two such files from before and after a change that
//! must not move the plans are compared with `diff`.
//! Targets (issue 12): median <= 30 ms, p95 <= 200 ms, max <= 1 s.

use std::sync::Arc;
use std::time::Instant;

use stgcs::{
    Departure, FacetOrder, GcsSettings, PlanStatus, Planner, PlannerSettings, Target, WorldGraph,
};

/// At most this many agents' starts per world (the first ones).
const AGENTS: usize = 3;
/// Timings per leg; the median is the leg's time.
const REPEATS: usize = 3;
/// Rounding seeds of the cost comparison (the mission seed first).
const SEEDS: u64 = 5;

fn pct(v: &[f64], q: f64) -> f64 {
    let i = ((v.len() as f64 - 1.0) * q).round() as usize;
    v[i]
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    s[s.len() / 2]
}

/// One planned leg: its name, median time, sets, edges, cost, status.
struct Leg {
    name: String,
    ms: f64,
    sets: usize,
    edges: usize,
    cost: f64,
    solved: bool,
}

/// Graphs by (agent radius, splitting rule), built once per world.
type Graphs = Vec<(f64, FacetOrder, Arc<WorldGraph>)>;

/// Every leg of the sample, planned `repeats` times each with rounding
/// seed `seed` (None: the mission's).
fn plan_legs(
    sc: &scenario::Scenario,
    graphs: &mut Graphs,
    gcs: &GcsSettings,
    order: FacetOrder,
    seed: Option<u64>,
    repeats: usize,
) -> Vec<Leg> {
    let mut out = Vec::new();
    for a in 0..sc.agents.len().min(AGENTS) {
        let r = sc.agents[a].radius;
        let g = match graphs.iter().find(|(gr, o, _)| *gr == r && *o == order) {
            Some((_, _, g)) => g.clone(),
            None => {
                let g = Arc::new(WorldGraph::build_with(sc, r, order).unwrap());
                graphs.push((r, order, g.clone()));
                g
            }
        };
        let mut settings = PlannerSettings::from_scenario(sc, a);
        settings.gcs = gcs.clone();
        if let Some(s) = seed {
            settings.seed = s;
        }
        let p = Planner::new(g, settings).unwrap();
        let dep = Departure {
            position: sc.agents[a].start,
            time: 0.0,
        };
        // Legs from the start to every task, and in worlds of at most four
        // tasks also between tasks (paper-exp1's East -> West), leaving a
        // task where and when the first leg reached it.
        let mut queries: Vec<(String, Departure, Target)> = sc
            .tasks
            .iter()
            .map(|t| (t.name.clone(), dep, Target::from_task(t)))
            .collect();
        if sc.tasks.len() <= 4 {
            for (i, ti) in sc.tasks.iter().enumerate() {
                let Some(from) = p.departure_after(&dep, ti) else {
                    continue;
                };
                for (j, tj) in sc.tasks.iter().enumerate() {
                    if i != j {
                        let name = format!("{} -> {}", ti.name, tj.name);
                        queries.push((name, from, Target::from_task(tj)));
                    }
                }
            }
        }
        for (name, dep, target) in queries {
            // The plans are deterministic and the time is the median: on
            // a shared machine single timings move a lot.
            let mut runs = Vec::with_capacity(repeats);
            let mut legs = Vec::with_capacity(repeats);
            for _ in 0..repeats {
                let t0 = Instant::now();
                legs.push(p.plan_with_problem(&dep, &target));
                runs.push(t0.elapsed().as_secs_f64() * 1e3);
            }
            let bits = |l: &stgcs::LegSolve| l.plan.cost.to_bits();
            assert!(
                legs.windows(2).all(|w| bits(&w[0]) == bits(&w[1])),
                "{name}: not deterministic"
            );
            let leg = legs.swap_remove(0);
            out.push(Leg {
                name: format!("agent {a} -> {name}"),
                ms: median(&runs),
                sets: leg.plan.num_sets,
                edges: leg.plan.num_edges,
                cost: leg.plan.cost,
                solved: leg.plan.status == PlanStatus::Solved,
            });
        }
    }
    out
}

fn main() {
    let argv: Vec<String> = std::env::args().skip(1).collect();
    let costs_file = argv
        .iter()
        .position(|a| a == "--costs")
        .map(|i| argv.get(i + 1).expect("--costs FILE").clone());
    let args: Vec<String> = argv
        .iter()
        .filter(|a| a.ends_with(".toml"))
        .cloned()
        .collect();
    let worlds: Vec<String> = if args.is_empty() {
        [
            "paper-exp1.toml",
            "paper-exp2.toml",
            "city-10x30.toml",
            "city-20x60.toml",
        ]
        .iter()
        .map(|f| format!("{}/../configs/{f}", env!("CARGO_MANIFEST_DIR")))
        .collect()
    } else {
        args
    };
    let modes = [
        (
            "baseline (full-order programs)",
            GcsSettings::baseline(),
            FacetOrder::TimeAltitudeLargest,
        ),
        (
            "previous (current programs, altitude-first splitting)",
            GcsSettings::default(),
            FacetOrder::TimeAltitudeLargest,
        ),
        ("current", GcsSettings::default(), FacetOrder::default()),
    ];
    if let Some(file) = costs_file {
        write_costs(&worlds, &modes, &file);
        return;
    }
    for path in worlds {
        let sc = scenario::Scenario::load(&path).expect("scenario");
        let mut costs: Vec<Vec<(String, f64)>> = Vec::new();
        let mut graphs: Graphs = Vec::new();
        for (mode, gcs, order) in &modes {
            let (mode, order) = (*mode, *order);
            let legs = plan_legs(&sc, &mut graphs, gcs, order, None, REPEATS);
            let mut s: Vec<f64> = legs.iter().map(|l| l.ms).collect();
            s.sort_by(f64::total_cmp);
            let mut ns: Vec<usize> = legs.iter().map(|l| l.sets).collect();
            ns.sort();
            let mut ne: Vec<usize> = legs.iter().map(|l| l.edges).collect();
            ne.sort();
            let solved = legs.iter().filter(|l| l.solved).count();
            let g = &graphs.iter().find(|(_, o, _)| *o == order).unwrap().2;
            println!(
                "{} [{mode}]: graph {} sets {} contacts (built {:.0} ms); {} legs, {} solved; leg ms median {:.1} p95 {:.1} max {:.1}; solved-graph sets median {} max {}, edges median {} max {}",
                sc.mission.name,
                g.num_sets(),
                g.contacts().len(),
                g.build_ms(),
                s.len(),
                solved,
                pct(&s, 0.5),
                pct(&s, 0.95),
                s[s.len() - 1],
                ns[ns.len() / 2],
                ns[ns.len() - 1],
                ne[ne.len() / 2],
                ne[ne.len() - 1]
            );
            let mut slow: Vec<&Leg> = legs.iter().collect();
            slow.sort_by(|a, b| b.ms.total_cmp(&a.ms));
            for l in slow.iter().take(3) {
                println!(
                    "   slowest: {}: {:.0} ms, {} sets, {} edges, cost {:.3}",
                    l.name, l.ms, l.sets, l.edges, l.cost
                );
            }
            costs.push(legs.into_iter().map(|l| (l.name, l.cost)).collect());
        }
        // Costs against the baseline, leg by leg.
        for (mode, cost) in [("previous", &costs[1]), ("current", &costs[2])] {
            compare(mode, &costs[0], cost);
        }
        over_seeds(&sc, &mut graphs, &modes[0], &modes[2], &costs[0], &costs[2]);
    }
}

/// The `--costs FILE` mode: every leg once per mode, its cost's bits.
fn write_costs(worlds: &[String], modes: &[(&str, GcsSettings, FacetOrder)], file: &str) {
    use std::fmt::Write as _;
    let mut out = String::new();
    for path in worlds {
        let sc = scenario::Scenario::load(path).expect("scenario");
        let mut graphs: Graphs = Vec::new();
        for (mode, gcs, order) in modes {
            for l in plan_legs(&sc, &mut graphs, gcs, *order, None, 1) {
                let _ = writeln!(
                    out,
                    "{} | {mode} | {} | {:016x} | {} | {} sets",
                    sc.mission.name,
                    l.name,
                    l.cost.to_bits(),
                    l.cost,
                    l.sets
                );
            }
        }
    }
    std::fs::write(file, out).expect("write --costs file");
    println!("wrote {file}");
}

/// The baseline's and the current planner's costs over `SEEDS` rounding
/// seeds: how many legs the seed alone moves by > 0.1 %, and the per-leg
/// medians compared. `base0`, `cur0`: the mission seed's costs.
fn over_seeds(
    sc: &scenario::Scenario,
    graphs: &mut Graphs,
    base: &(&str, GcsSettings, FacetOrder),
    cur: &(&str, GcsSettings, FacetOrder),
    base0: &[(String, f64)],
    cur0: &[(String, f64)],
) {
    let seeds: Vec<u64> = (1..SEEDS)
        .map(|k| sc.mission.seed.wrapping_add(k))
        .collect();
    let costs =
        |m: &(&str, GcsSettings, FacetOrder), first: &[(String, f64)], graphs: &mut Graphs| {
            let mut per: Vec<Vec<f64>> = first.iter().map(|(_, c)| vec![*c]).collect();
            for &s in &seeds {
                let legs = plan_legs(sc, graphs, &m.1, m.2, Some(s), 1);
                for (v, l) in per.iter_mut().zip(legs) {
                    v.push(l.cost);
                }
            }
            per
        };
    let b = costs(base, base0, graphs);
    let c = costs(cur, cur0, graphs);
    let moved = |v: &[Vec<f64>]| {
        v.iter()
            .filter(|x| x.iter().all(|c| c.is_finite()))
            .filter(|x| {
                let (lo, hi) = x
                    .iter()
                    .fold((f64::INFINITY, 0.0f64), |(l, h), &c| (l.min(c), h.max(c)));
                hi > 1.001 * lo
            })
            .count()
    };
    let pairs: Vec<(&str, &Vec<f64>, &Vec<f64>)> = base0
        .iter()
        .zip(b.iter().zip(&c))
        .map(|((n, _), (x, y))| (n.as_str(), x, y))
        .filter(|(_, x, y)| x.iter().chain(y.iter()).all(|c| c.is_finite()))
        .collect();
    let ratio = |x: &Vec<f64>, y: &Vec<f64>| median(y) / median(x);
    let worse: Vec<_> = pairs
        .iter()
        .filter(|(_, x, y)| ratio(x, y) > 1.001)
        .collect();
    let better = pairs.iter().filter(|(_, x, y)| ratio(x, y) < 0.999).count();
    let outside = pairs
        .iter()
        .filter(|(_, x, y)| median(y) > 1.001 * x.iter().cloned().fold(0.0, f64::max))
        .count();
    let gm = (pairs.iter().map(|(_, x, y)| ratio(x, y).ln()).sum::<f64>()
        / pairs.len().max(1) as f64)
        .exp();
    println!(
        "   cost over {SEEDS} rounding seeds ({} and the next {}): the seed alone moves {} baseline legs and {} current legs by > 0.1 %; per-leg median current/baseline: {} legs, {} worse and {better} better by > 0.1 %, geometric mean {gm:.5}; {outside} legs above the baseline's dearest seed",
        sc.mission.seed,
        SEEDS - 1,
        moved(&b),
        moved(&c),
        pairs.len(),
        worse.len(),
    );
    let show = |v: &Vec<f64>| {
        v.iter()
            .map(|c| format!("{c:.3}"))
            .collect::<Vec<_>>()
            .join(" ")
    };
    for (n, x, y) in worse {
        println!("      {n}: baseline {}, current {}", show(x), show(y));
    }
    // The legs dearer at the mission seed, at every seed: whether a leg is
    // dearer at one seed depends on the baseline's draw there too, so also
    // how often that draw was the baseline's cheapest.
    let dearer: Vec<_> = pairs
        .iter()
        .filter(|(_, x, y)| y[0] > 1.001 * x[0])
        .collect();
    let luck = dearer
        .iter()
        .filter(|(_, x, _)| x.iter().all(|&c| c >= x[0]))
        .count();
    println!(
        "   legs dearer by > 0.1 % at the mission seed: {}, of which {luck} where the baseline's cost there is its cheapest of the {SEEDS} seeds",
        dearer.len()
    );
    for (n, x, y) in dearer {
        println!("      {n}: baseline {}, current {}", show(x), show(y));
    }
}

fn compare(mode: &str, base: &[(String, f64)], cost: &[(String, f64)]) {
    let pairs: Vec<(&str, f64, f64)> = base
        .iter()
        .zip(cost)
        .map(|((n, b), (_, c))| (n.as_str(), *b, *c))
        .collect();
    let ratios: Vec<f64> = pairs
        .iter()
        .filter(|(_, b, c)| b.is_finite() && c.is_finite())
        .map(|(_, b, c)| c / b)
        .collect();
    let worse = ratios.iter().filter(|&&r| r > 1.001).count();
    let better = ratios.iter().filter(|&&r| r < 0.999).count();
    let status = pairs
        .iter()
        .filter(|(_, b, c)| b.is_finite() != c.is_finite())
        .count();
    let max = ratios.iter().cloned().fold(1.0, f64::max);
    let min = ratios.iter().cloned().fold(1.0, f64::min);
    let mean = (ratios.iter().map(|r| r.ln()).sum::<f64>() / ratios.len().max(1) as f64).exp();
    println!(
        "   cost {mode}/baseline: {} legs, {worse} worse and {better} better by > 0.1 %, geometric mean {mean:.5}, range {min:.4}..{max:.4}; {status} legs solved by only one",
        ratios.len()
    );
    for (n, b, c) in pairs {
        if c / b > 1.001 {
            println!("      {n}: baseline {b:.4}, {mode} {c:.4}");
        }
    }
}
