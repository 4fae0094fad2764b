//! Heavy worlds (issue 26): cities drawn with big, long-lived street
//! vehicles (`stgcs/benches/worlds/heavy-m<K>-s<SEED>.toml`, each file's
//! header holds the `cbba-scenario gen` command that drew it).
//!
//! For every world and every agent radius in it: the decomposition and
//! world-graph build (`WorldGraph::build`: wall time, sets, facet
//! contacts, static boxes), printed as a table and written as a CSV and an
//! SVG plot of the growth with the number of moving obstacles.
//!
//! With `--legs N`: also N random legs per world (agent start at t = 0 ->
//! task, the pairs drawn from a fixed seed, so the worlds of one city share
//! them), planned once each on one thread: median / p95 / max of the leg's
//! wall time, the sets of the solved graphs, the cap loop's attempts, the
//! slowest legs, and a profile of the slowest leg of all (its final GCS
//! problem solved again for the solver's counts). `--reference` adds
//! configs/city-20x60.toml to the worlds, for a same-run comparison.
//!
//! `--swarm` adds `heavy-m4-s26` with 50, 100 and 200 short-lived small
//! boxes (`swarm`, seeded), to the tables but not the plot.
//!
//! `--whole-presence` builds every graph with the splitting before issue
//! 26 (the better of `FacetOrder::TimeThenLargest` and
//! `TimeAltitudeLargest`; its build ms is then one of the two builds),
//! for an A/B in one binary.
//!
//! `cargo bench -p stgcs --bench heavy_worlds -- [--legs N] [--reference]
//! [--swarm] [--whole-presence] [--out DIR] [/abs/WORLD.toml ...]`; DIR defaults to docs/images.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use plotters::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use stgcs::{
    gcs_solve, Departure, FacetOrder, GcsSettings, LegSolve, PlanStatus, Planner, PlannerSettings,
    Target, WorldGraph,
};

/// The worlds of `benches/worlds/`, growth series first.
const WORLDS: [&str; 7] = [
    "heavy-m1-s26.toml",
    "heavy-m4-s26.toml",
    "heavy-m10-s26.toml",
    "heavy-m30-s26.toml",
    "heavy-m100-s26.toml",
    "heavy-m4-s2026.toml",
    "heavy-m30-s2026.toml",
];

/// Seeds the (agent, task) pairs of the legs: fixed, and chosen before any
/// world was measured.
const LEG_SEED: u64 = 26;

/// The targets by moving obstacles: (median, p95, max) in ms.
fn targets(moving: usize) -> Option<(f64, f64, f64)> {
    match moving {
        4 => Some((30.0, 200.0, 1000.0)),
        30 => Some((60.0, 400.0, 2000.0)),
        _ => None,
    }
}

/// One world graph: the world, its moving obstacles, the agent radius.
struct GraphRow {
    world: String,
    seed: u64,
    moving: usize,
    radius: f64,
    static_boxes: usize,
    sets: usize,
    contacts: usize,
    build_ms: f64,
}

/// One planned leg.
struct Leg {
    name: String,
    ms: f64,
    solve: LegSolve,
}

fn pct(sorted: &[f64], q: f64) -> f64 {
    sorted[((sorted.len() as f64 - 1.0) * q).round() as usize]
}

fn sorted(mut v: Vec<f64>) -> Vec<f64> {
    v.sort_by(f64::total_cmp);
    v
}

/// Short-lived small boxes added by `--swarm` (other agents' trajectories
/// as reservations, the next issue's case).
const SWARM: [usize; 3] = [50, 100, 200];

/// `base` with `k` extra moving boxes, seeded: 2-4 m cubes-ish, each
/// present for 2-6 s somewhere in the horizon, flying level at 5-12 m/s in
/// a random direction through the agents' band (12-30 m), clipped to the
/// world by their start point. Named `swarm-K-s<seed>`.
fn swarm(base: &scenario::Scenario, k: usize) -> scenario::Scenario {
    let mut sc = base.clone();
    let mut rng = ChaCha8Rng::seed_from_u64(LEG_SEED + k as u64);
    let (lo, hi) = (sc.world.min, sc.world.max);
    let horizon = sc.mission.horizon;
    for i in 0..k {
        let size: [f64; 3] = std::array::from_fn(|_| rng.gen_range(2.0..4.0));
        let life = rng.gen_range(2.0..6.0);
        let start = rng.gen_range(0.0..horizon - life);
        let speed = rng.gen_range(5.0..12.0);
        let dir = rng.gen_range(0.0..std::f64::consts::TAU);
        let v = [speed * dir.cos(), speed * dir.sin(), 0.0];
        // Where the box is at `start`: far enough from the walls that it
        // stays inside for its life.
        let reach = speed * life + 4.0;
        let at: [f64; 3] = [
            rng.gen_range(lo[0] + reach..hi[0] - reach),
            rng.gen_range(lo[1] + reach..hi[1] - reach),
            rng.gen_range(12.0..30.0 - size[2]),
        ];
        // min/max are the box at t = 0: back-project the start position.
        let min: [f64; 3] = std::array::from_fn(|d| at[d] - v[d] * start);
        let max: [f64; 3] = std::array::from_fn(|d| min[d] + size[d]);
        sc.world.moving_obstacles.push(scenario::MovingObstacle {
            name: format!("swarm-{i}"),
            min,
            max,
            velocity: v,
            start,
            end: Some(start + life),
        });
    }
    sc.mission.name = format!("swarm-{k}-s{}", sc.mission.seed);
    sc
}

/// The graphs of every agent radius of `sc`, built once each. `whole`:
/// the splitting before issue 26 instead (whole-presence facet
/// splitting, of its two facet orders the one with fewer sets).
fn build_graphs(sc: &scenario::Scenario, whole: bool) -> Vec<(f64, Arc<WorldGraph>)> {
    let mut radii: Vec<f64> = sc.agents.iter().map(|a| a.radius).collect();
    radii.sort_by(f64::total_cmp);
    radii.dedup();
    let build = |r: f64| -> WorldGraph {
        if !whole {
            return WorldGraph::build(sc, r).expect("world graph");
        }
        let t = Instant::now();
        let a = WorldGraph::build_with(sc, r, FacetOrder::TimeThenLargest).expect("world graph");
        let b =
            WorldGraph::build_with(sc, r, FacetOrder::TimeAltitudeLargest).expect("world graph");
        println!(
            "(whole-presence pair built in {:.0} ms)",
            t.elapsed().as_secs_f64() * 1e3
        );
        if b.num_sets() < a.num_sets() {
            b
        } else {
            a
        }
    };
    radii.into_iter().map(|r| (r, Arc::new(build(r)))).collect()
}

/// `n` legs from agents' starts at t = 0 to tasks, pairs drawn from `LEG_SEED`.
fn plan_legs(sc: &scenario::Scenario, graphs: &[(f64, Arc<WorldGraph>)], n: usize) -> Vec<Leg> {
    let mut rng = ChaCha8Rng::seed_from_u64(LEG_SEED);
    let mut legs = Vec::with_capacity(n);
    for _ in 0..n {
        let a = rng.gen_range(0..sc.agents.len());
        let t = rng.gen_range(0..sc.tasks.len());
        let g = &graphs
            .iter()
            .find(|(r, _)| *r == sc.agents[a].radius)
            .unwrap()
            .1;
        let p = Planner::new(g.clone(), PlannerSettings::from_scenario(sc, a)).unwrap();
        let dep = Departure {
            position: sc.agents[a].start,
            time: 0.0,
        };
        let t0 = Instant::now();
        let solve = p.plan_with_problem(&dep, &Target::from_task(&sc.tasks[t]));
        legs.push(Leg {
            name: format!("{} -> {}", sc.agents[a].name, sc.tasks[t].name),
            ms: t0.elapsed().as_secs_f64() * 1e3,
            solve,
        });
    }
    legs
}

fn main() {
    let argv: Vec<String> = std::env::args().skip(1).collect();
    let value = |flag: &str| {
        argv.iter().position(|a| a == flag).map(|i| {
            argv.get(i + 1)
                .unwrap_or_else(|| panic!("{flag} needs a value"))
        })
    };
    let n_legs: usize = value("--legs").map_or(0, |v| v.parse().expect("--legs N"));
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let out = value("--out").map_or(root.join("docs/images"), PathBuf::from);
    let mut worlds: Vec<PathBuf> = argv
        .iter()
        .filter(|a| a.ends_with(".toml"))
        .map(PathBuf::from)
        .collect();
    if worlds.is_empty() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/worlds");
        worlds = WORLDS.iter().map(|w| dir.join(w)).collect();
    }
    if argv.iter().any(|a| a == "--reference") {
        worlds.push(root.join("configs/city-20x60.toml"));
    }

    let mut rows = Vec::new();
    let mut leg_table = String::new();
    let mut leg_csv =
        String::from("world,moving,leg,ms,status,sets,edges,caps,relaxation_ms,rounding_ms\n");
    let mut slowest: Option<(String, Leg)> = None;
    let whole = argv.iter().any(|a| a == "--whole-presence");
    let mut scenarios: Vec<scenario::Scenario> = worlds
        .iter()
        .map(|p| scenario::Scenario::load(p).expect("scenario"))
        .collect();
    if argv.iter().any(|a| a == "--swarm") {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/worlds");
        let base = scenario::Scenario::load(dir.join("heavy-m4-s26.toml")).expect("scenario");
        for k in SWARM {
            scenarios.push(swarm(&base, k));
        }
    }
    for sc in &scenarios {
        let name = sc.mission.name.clone();
        let moving = sc.world.moving_obstacles.len();
        let graphs = build_graphs(sc, whole);
        for (r, g) in &graphs {
            let row = GraphRow {
                world: name.clone(),
                seed: sc.mission.seed,
                moving,
                radius: *r,
                static_boxes: g.num_static_boxes(),
                sets: g.num_sets(),
                contacts: g.contacts().len(),
                build_ms: g.build_ms(),
            };
            println!(
                "{name}: {moving} moving, radius {r} m: {} static boxes, {} sets, {} contacts, built in {:.0} ms",
                row.static_boxes, row.sets, row.contacts, row.build_ms
            );
            rows.push(row);
        }
        if n_legs == 0 {
            continue;
        }
        let legs = plan_legs(sc, &graphs, n_legs);
        summarise_legs(&name, moving, &legs, &mut leg_table);
        for l in &legs {
            let p = &l.solve.plan;
            let _ = writeln!(
                leg_csv,
                "{name},{moving},{},{:.3},{:?},{},{},{},{:.3},{:.3}",
                l.name,
                l.ms,
                p.status,
                p.num_sets,
                p.num_edges,
                l.solve.attempts.len(),
                p.relaxation_ms,
                p.rounding_ms
            );
        }
        for l in legs {
            if slowest.as_ref().is_none_or(|(_, s)| l.ms > s.ms) {
                slowest = Some((name.clone(), l));
            }
        }
    }

    write_growth(&rows, &out);
    if n_legs > 0 {
        println!("\n| world | moving | legs | solved | median ms | p95 ms | max ms | sets per solved leg (median / max) | legs with > 1 cap | target (median / p95 / max) |");
        println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|---|");
        print!("{leg_table}");
        std::fs::write(out.join("heavy-legs.csv"), leg_csv).expect("write legs CSV");
        println!("wrote {}/heavy-legs.csv", out.display());
        if let Some((world, leg)) = slowest {
            profile(&world, &leg);
        }
    }
}

/// The graph table (markdown, to stdout), its CSV and the growth plot.
fn write_growth(rows: &[GraphRow], out: &Path) {
    println!(
        "\n| world | moving obstacles | radius (m) | static boxes | sets | contacts | build ms |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|");
    for r in rows {
        println!(
            "| {} | {} | {} | {} | {} | {} | {:.0} |",
            r.world, r.moving, r.radius, r.static_boxes, r.sets, r.contacts, r.build_ms
        );
    }
    std::fs::create_dir_all(out).expect("output folder");
    let mut csv = String::from("world,seed,moving,radius,static_boxes,sets,contacts,build_ms\n");
    for r in rows {
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{},{},{:.1}",
            r.world, r.seed, r.moving, r.radius, r.static_boxes, r.sets, r.contacts, r.build_ms
        );
    }
    std::fs::write(out.join("heavy-growth.csv"), csv).expect("write CSV");
    plot_growth(rows, &out.join("heavy-growth.svg")).expect("write SVG");
    println!(
        "wrote {}/heavy-growth.csv and heavy-growth.svg",
        out.display()
    );
}

/// Prints one world's leg figures (and the slowest legs), and appends its
/// row to the markdown `table`.
fn summarise_legs(name: &str, moving: usize, legs: &[Leg], table: &mut String) {
    let ms = sorted(legs.iter().map(|l| l.ms).collect());
    let solved: Vec<&Leg> = legs
        .iter()
        .filter(|l| l.solve.plan.status == PlanStatus::Solved)
        .collect();
    let sets = sorted(
        solved
            .iter()
            .map(|l| l.solve.plan.num_sets as f64)
            .collect(),
    );
    let (s_med, s_max) = if sets.is_empty() {
        (0.0, 0.0)
    } else {
        (pct(&sets, 0.5), sets[sets.len() - 1])
    };
    let recapped = legs.iter().filter(|l| l.solve.attempts.len() > 1).count();
    let (med, p95, max) = (pct(&ms, 0.5), pct(&ms, 0.95), ms[ms.len() - 1]);
    let target = match targets(moving) {
        Some((a, b, c)) => {
            let met = |x: f64, t: f64| if x <= t { "met" } else { "NOT met" };
            format!(
                "{a:.0} / {b:.0} / {c:.0} ms: {} / {} / {}",
                met(med, a),
                met(p95, b),
                met(max, c)
            )
        }
        None => "-".into(),
    };
    println!(
        "{name}: {} legs, {} solved; leg ms median {med:.1} p95 {p95:.1} max {max:.1}; solved-leg sets median {s_med} max {s_max}; {recapped} legs needed more than one cap",
        legs.len(),
        solved.len()
    );
    let mut slow: Vec<&Leg> = legs.iter().collect();
    slow.sort_by(|a, b| b.ms.total_cmp(&a.ms));
    for l in slow.iter().take(3) {
        let p = &l.solve.plan;
        let attempts: Vec<String> = l
            .solve
            .attempts
            .iter()
            .map(|a| {
                format!(
                    "cap {:.1}: {} sets {} edges {:?} {:.0} ms",
                    a.cap, a.num_sets, a.num_edges, a.status, a.solve_ms
                )
            })
            .collect();
        println!(
            "   slowest: {}: {:.0} ms ({:?}, cost {:.2}; relaxation {:.0} ms, rounding {:.0} ms); caps: {}",
            l.name,
            l.ms,
            p.status,
            p.cost,
            p.relaxation_ms,
            p.rounding_ms,
            attempts.join("; ")
        );
    }
    let _ = writeln!(
        table,
        "| {name} | {moving} | {} | {} | {med:.1} | {p95:.1} | {max:.1} | {s_med} / {s_max} | {recapped} | {target} |",
        legs.len(),
        solved.len()
    );
}

/// Where the slowest leg's time went: the cap loop's attempts (pruning is
/// the rest of the leg's time) and the solver's counts on its final
/// problem, solved again with the default settings.
fn profile(world: &str, leg: &Leg) {
    let s = &leg.solve;
    let solves: f64 = s.attempts.iter().map(|a| a.solve_ms).sum();
    println!(
        "\nprofile of the slowest leg, {world}: {}: {:.0} ms in all: {} cap attempts, {:.0} ms in their solves, {:.0} ms outside them (pruning, problem building, the first curve)",
        leg.name,
        leg.ms,
        s.attempts.len(),
        solves,
        leg.ms - solves
    );
    let Some(problem) = &s.problem else {
        println!("   (no final problem: no solve was needed)");
        return;
    };
    let t0 = Instant::now();
    let (_, st) = gcs_solve(problem, &GcsSettings::default());
    let m = &st.relaxation;
    println!(
        "   its final problem solved again: {:.0} ms; {} sets, {} edges; relaxation {} variables, {} cones, {} non-zeros, {} iterations (building it {:.0} ms); {} rounded paths, {} restriction iterations, {} repair solves, {} kicks, {} bound skips, budget {:?}, rounds {:?}, second opinion {}",
        t0.elapsed().as_secs_f64() * 1e3,
        st.sets,
        st.edges,
        m.variables,
        m.soc_cones,
        m.nonzeros,
        st.relaxation_iterations,
        st.build_ms,
        st.paths,
        st.restriction_iterations,
        st.repair_solves,
        st.repair_kicks,
        st.bound_skips,
        st.budget,
        st.round_costs,
        st.second_opinion
    );
}

/// Sets and contacts (left) and build time (right) against the number of
/// moving obstacles, log-log, one line per city seed at its smallest radius
/// (the heavy worlds only: a reference world is no point of the growth).
fn plot_growth(rows: &[GraphRow], path: &Path) -> Result<(), String> {
    let e = |x: String| format!("{}: {x}", path.display());
    let rows: Vec<&GraphRow> = rows
        .iter()
        .filter(|r| r.world.starts_with("heavy-"))
        .collect();
    let r_min = rows.iter().map(|r| r.radius).fold(f64::INFINITY, f64::min);
    let mut seeds: Vec<u64> = rows.iter().map(|r| r.seed).collect();
    seeds.sort();
    seeds.dedup();
    let pick = |seed: u64| -> Vec<&GraphRow> {
        let mut v: Vec<&GraphRow> = rows
            .iter()
            .copied()
            .filter(|r| r.seed == seed && r.radius == r_min && r.moving > 0)
            .collect();
        v.sort_by_key(|r| r.moving);
        v
    };
    let x_hi = rows.iter().map(|r| r.moving).max().unwrap_or(1).max(2) as f64 * 1.3;
    let c_hi = rows
        .iter()
        .map(|r| r.contacts.max(r.sets))
        .max()
        .unwrap_or(10) as f64
        * 2.0;
    let t_hi = rows.iter().map(|r| r.build_ms).fold(10.0, f64::max) * 2.0;
    let root = SVGBackend::new(path, (1200, 520)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(x.to_string()))?;
    let root = root
        .titled(
            &format!("Heavy worlds: world graph against moving obstacles (agent radius {r_min} m)"),
            ("sans-serif", 20),
        )
        .map_err(|x| e(x.to_string()))?;
    let (left, right) = root.split_horizontally(600);
    let colours = [BLUE, RED, GREEN, MAGENTA];
    for (panel, y_hi, y_desc) in [(&left, c_hi, "sets, contacts"), (&right, t_hi, "build ms")] {
        let mut chart = ChartBuilder::on(panel)
            .margin(15)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d((0.8..x_hi).log_scale(), (1.0..y_hi).log_scale())
            .map_err(|x| e(x.to_string()))?;
        chart
            .configure_mesh()
            .x_desc("moving obstacles")
            .y_desc(y_desc)
            .draw()
            .map_err(|x| e(x.to_string()))?;
        type Pick = fn(&GraphRow) -> f64;
        let series: Vec<(&str, Pick)> = if y_desc == "build ms" {
            vec![("build ms", |r| r.build_ms.max(1.0))]
        } else {
            vec![
                ("sets", |r| r.sets as f64),
                ("contacts", |r| r.contacts as f64),
            ]
        };
        for (k, (label, f)) in series.iter().enumerate() {
            for (j, &seed) in seeds.iter().enumerate() {
                let colour = colours[(k * 2 + j) % colours.len()];
                let pts: Vec<(f64, f64)> =
                    pick(seed).iter().map(|r| (r.moving as f64, f(r))).collect();
                chart
                    .draw_series(LineSeries::new(pts.clone(), colour.stroke_width(2)))
                    .map_err(|x| e(x.to_string()))?
                    .label(format!("{label}, city seed {seed}"))
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                    });
                chart
                    .draw_series(pts.into_iter().map(|p| Circle::new(p, 4, colour.filled())))
                    .map_err(|x| e(x.to_string()))?;
            }
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|x| e(x.to_string()))?;
    }
    root.present().map_err(|x| e(x.to_string()))?;
    Ok(())
}
