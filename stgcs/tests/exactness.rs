//! The planner against an independent, conservative oracle (tests/oracle)
//! on seeded random worlds: 1–15 buildings of random sizes and heights,
//! 0–4 moving obstacles with random lifetimes, street, rooftop and moving
//! targets, random departure times. Wherever the oracle flies a leg, the
//! planner must solve it, at a cost no higher than the oracle's, with a
//! verified trajectory and a lower bound below its cost. Where the planner
//! says infeasible, it says why.

mod common;
mod gcs_oracle;

use std::sync::Arc;

use gcs_oracle::Oracle;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use stgcs::{
    verify, Departure, GcsSettings, PlanStatus, Planner, PlannerSettings, Target, WorldGraph,
};

const W: [f64; 3] = [200.0, 200.0, 60.0];

/// How far above the oracle's cost the planner may land. Feasibility is
/// strict (the oracle flying a leg means the planner must solve it), but
/// rounding is a heuristic: on legs where the oracle's trajectory is
/// already optimal (a slow, nearly straight flight to a window opening),
/// the best sampled path has been seen up to 0.95 % above it (3 of ~300
/// flown legs above it at all). 1 % is the tolerance set for comparing legs
/// on unseen worlds with an independent planner.
const ROUNDING_TOL: f64 = 0.01;

/// A random world as scenario text: `n_boxes` buildings, `n_moving` moving
/// obstacles, one agent, no tasks (legs are built by the test).
pub fn random_world(rng: &mut ChaCha8Rng, n_boxes: usize, n_moving: usize) -> scenario::Scenario {
    let seed: u32 = rng.gen();
    let mut s = String::new();
    s += &format!("[mission]\nname = \"rand\"\nhorizon = 60.0\nseed = {seed}\n\n");
    s += &format!(
        "[world]\nmin = [0.0, 0.0, 0.0]\nmax = [{}, {}, {}]\n\n",
        W[0], W[1], W[2]
    );
    for i in 0..n_boxes {
        let (sx, sy) = (rng.gen_range(8.0..60.0), rng.gen_range(8.0..60.0));
        let (x, y) = (rng.gen_range(5.0..W[0] - sx), rng.gen_range(5.0..W[1] - sy));
        // Mostly buildings from the ground; some floating blocks (no-fly).
        let (z0, kind) = if rng.gen_bool(0.8) {
            (0.0, "building")
        } else {
            (rng.gen_range(5.0..30.0), "no-fly")
        };
        let h = rng.gen_range(5.0..50.0f64).min(W[2] - 4.0 - z0).max(2.0);
        s += &format!(
            "[[world.obstacles]]\nname = \"b{i}\"\nkind = \"{kind}\"\nmin = [{x}, {y}, {z0}]\nmax = [{}, {}, {}]\n\n",
            x + sx,
            y + sy,
            z0 + h
        );
    }
    for i in 0..n_moving {
        let (sx, sy, sz) = (
            rng.gen_range(2.0..12.0),
            rng.gen_range(2.0..12.0),
            rng.gen_range(2.0..15.0),
        );
        let (x, y, z) = (
            rng.gen_range(20.0..W[0] - 20.0 - sx),
            rng.gen_range(20.0..W[1] - 20.0 - sy),
            rng.gen_range(0.0..W[2] - sz - 5.0),
        );
        let v = [
            rng.gen_range(-4.0..4.0),
            rng.gen_range(-4.0..4.0),
            rng.gen_range(-0.5..0.5),
        ];
        let start: f64 = rng.gen_range(0.0..30.0);
        let end = start + rng.gen_range(5.0..40.0);
        s += &format!(
            "[[world.moving_obstacles]]\nname = \"m{i}\"\nmin = [{x}, {y}, {z}]\nmax = [{}, {}, {}]\nvelocity = [{}, {}, {}]\nstart = {start}\nend = {}\n\n",
            x + sx, y + sy, z + sz, v[0], v[1], v[2], end.min(60.0)
        );
    }
    let speed = rng.gen_range(6.0..12.0);
    let radius = rng.gen_range(0.3..1.0);
    s += &format!("[agent_defaults]\nmax_speed = {speed}\ncapacity = 3\nradius = {radius}\n\n");
    // The start is placed by the test (any free point); this one is a corner.
    s += "[[agents]]\nname = \"a\"\nstart = [2.0, 2.0, 2.0]\n\n";
    s += "[[tasks]]\nname = \"t\"\nposition = [2.0, 2.0, 3.0]\nreward = 1.0\n\n";
    // `STGCS_PLANNER` (diagnostics): another [planner] table body.
    let planner = std::env::var("STGCS_PLANNER").unwrap_or_else(|_| {
        "order = 3\nmin_dt = 0.05\nweights = { time = 1.0, distance = 0.02, smooth = 0.01 }".into()
    });
    s += &format!("[planner]\n{planner}\n");
    let sc = scenario::Scenario::from_toml(&s, "<random>").unwrap_or_else(|e| panic!("{e}\n{s}"));
    if let Ok(dir) = std::env::var("STGCS_DUMP") {
        std::fs::write(format!("{dir}/world-{seed}.toml"), &s).unwrap();
    }
    sc
}

/// A random world with 1..=`boxes` static and 0..=`moving` moving
/// obstacles, agent 0's planner on it and the oracle.
fn random_planner(
    rng: &mut ChaCha8Rng,
    boxes: usize,
    moving: usize,
) -> (scenario::Scenario, Planner, Oracle) {
    let nb = rng.gen_range(1..=boxes);
    let nm = rng.gen_range(0..=moving);
    let sc = random_world(rng, nb, nm);
    let g = Arc::new(WorldGraph::build(&sc, sc.agents[0].radius).unwrap());
    let p = Planner::new(g, PlannerSettings::from_scenario(&sc, 0)).unwrap();
    let o = Oracle::new(&sc, 0);
    (sc, p, o)
}

fn free_point(rng: &mut ChaCha8Rng, o: &Oracle, t: f64, zmax: f64) -> Option<[f64; 3]> {
    for _ in 0..200 {
        let p = [
            rng.gen_range(2.0..W[0] - 2.0),
            rng.gen_range(2.0..W[1] - 2.0),
            rng.gen_range(2.0..zmax),
        ];
        if o.segment_free(p, t, p, t) {
            return Some(p);
        }
    }
    None
}

/// One random leg; returns (oracle found, planner solved).
fn leg(
    rng: &mut ChaCha8Rng,
    sc: &scenario::Scenario,
    o: &Oracle,
    p: &Planner,
    fails: &mut Vec<String>,
) -> Option<(bool, bool)> {
    let t0: f64 = if rng.gen_bool(0.5) {
        0.0
    } else {
        rng.gen_range(0.0..25.0)
    };
    let start = free_point(rng, o, t0, 30.0)?;
    let kind = rng.gen_range(0..3);
    let target = match kind {
        0 => Target {
            position: free_point(rng, o, t0, 40.0)?,
            velocity: [0.0; 3],
            window: [0.0, 60.0],
        },
        1 if !sc.world.obstacles.is_empty() => {
            let b = &sc.world.obstacles[rng.gen_range(0..sc.world.obstacles.len())];
            let top = b.max[2] + rng.gen_range(1.5..4.0);
            if top > W[2] - 2.0 {
                return None;
            }
            let q = [
                rng.gen_range(b.min[0]..b.max[0]),
                rng.gen_range(b.min[1]..b.max[1]),
                top,
            ];
            Target {
                position: q,
                velocity: [0.0; 3],
                window: [0.0, 60.0],
            }
        }
        _ => {
            let w0 = rng.gen_range(0.0..30.0);
            let w1 = w0 + rng.gen_range(5.0..30.0);
            let q = free_point(rng, o, w0, 20.0)?;
            let v = [rng.gen_range(-3.0..3.0), rng.gen_range(-3.0..3.0), 0.0];
            // Expressed at t = 0: p(t) = q + v (t - w0).
            let p0 = [q[0] - v[0] * w0, q[1] - v[1] * w0, q[2]];
            Target {
                position: p0,
                velocity: v,
                window: [w0, w1.min(60.0)],
            }
        }
    };
    let or = o.plan(start, t0, target.position, target.velocity, target.window);
    let from = Departure {
        position: start,
        time: t0,
    };
    let plan = p.plan(&from, &target);
    let ctx = || {
        format!("start {start:?} t0 {t0} target {target:?}\nplan {:?} {:?} cost {} lb {:?}\noracle {or:?}", plan.status, plan.reason, plan.cost, plan.lower_bound)
    };
    if plan.status == PlanStatus::Solved {
        let rep =
            verify::verify_trajectory(sc, 0, &plan.control_points, &[(target, plan.arrival_time)]);
        assert!(rep.ok(), "verifier: {:?}\n{}", rep.violations, ctx());
        let lb = plan.lower_bound.expect("solved legs carry a bound");
        assert!(
            lb <= plan.cost * (1.0 + 1e-6) + 1e-9,
            "bound above cost\n{}",
            ctx()
        );
    } else {
        assert!(plan.reason.is_some(), "no reason\n{}", ctx());
    }
    if let Some(or) = &or {
        if plan.status == PlanStatus::Solved && plan.cost > or.cost + 1e-6 {
            eprintln!(
                "note: planner {:.4} % above the oracle ({} sets)",
                100.0 * (plan.cost / or.cost - 1.0),
                plan.num_sets
            );
        }
        if plan.status != PlanStatus::Solved || plan.cost > or.cost * (1.0 + ROUNDING_TOL) + 1e-6 {
            if let Ok(dir) = std::env::var("STGCS_DUMP") {
                // Diagnostics: the solved problem, for examples/rounding.rs.
                let l = p.plan_with_problem(&from, &target);
                if let (Some(pr), Some(r)) = (l.problem, l.result) {
                    let f = format!("{dir}/fail-{}-{}.json", sc.mission.seed, fails.len());
                    std::fs::write(&f, stgcs::export_json(&pr, &r).to_string()).unwrap();
                    let f = format!("{dir}/fail-{}-{}.txt", sc.mission.seed, fails.len());
                    std::fs::write(
                        &f,
                        format!("{}\n{:?} {t0} {:?}\n", sc.source.display(), start, target),
                    )
                    .unwrap();
                }
            }
            if plan.status != PlanStatus::Solved {
                fails.push(format!("oracle flies it, planner does not\n{}", ctx()));
            } else {
                fails.push(format!(
                    "planner cost {:.3} % above the oracle's ({} sets)\n{}",
                    100.0 * (plan.cost / or.cost - 1.0),
                    plan.num_sets,
                    ctx()
                ));
            }
        }
    }
    Some((or.is_some(), plan.status == PlanStatus::Solved))
}

fn run(seed: u64, worlds: usize, legs: usize) {
    run_sized(seed, worlds, legs, 15, 4);
}

/// [`run`] with up to `boxes` static and `moving` moving obstacles per world.
fn run_sized(seed: u64, worlds: usize, legs: usize, boxes: usize, moving: usize) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut total, mut found, mut solved) = (0, 0, 0);
    let mut fails = Vec::new();
    for _ in 0..worlds {
        let (sc, p, o) = random_planner(&mut rng, boxes, moving);
        for _ in 0..legs {
            if let Some((f, s)) = leg(&mut rng, &sc, &o, &p, &mut fails) {
                total += 1;
                found += f as usize;
                solved += s as usize;
            }
        }
    }
    eprintln!("seed {seed}: {total} legs, oracle found {found}, planner solved {solved}");
    assert!(
        fails.is_empty(),
        "{} of {total} legs failed:\n{}",
        fails.len(),
        fails.join("\n\n")
    );
    assert!(
        total >= worlds * legs / 2,
        "too few legs generated: {total}"
    );
    assert!(
        found >= total / 2,
        "the oracle found too few paths to mean anything: {found}/{total}"
    );
}

#[test]
#[ignore = "diagnostics: STGCS_SEED=n [STGCS_BOXES=15 STGCS_MOVING=4 STGCS_PLANNER=toml] STGCS_DUMP=dir"]
fn one_seed() {
    let var = |k: &str, d: u64| std::env::var(k).map_or(d, |s| s.parse().unwrap());
    let seed = var("STGCS_SEED", 1);
    let (boxes, moving) = (var("STGCS_BOXES", 15), var("STGCS_MOVING", 4));
    run_sized(seed, 12, 10, boxes as usize, moving as usize);
}

#[test]
fn random_worlds_planner_at_most_the_oracle_a() {
    run(1, 12, 10);
}

#[test]
fn random_worlds_planner_at_most_the_oracle_b() {
    run(2, 12, 10);
}

#[test]
fn random_worlds_planner_at_most_the_oracle_c() {
    run(3, 12, 10);
}

/// A leg whose only trajectories wait 17 s: its relaxation is feasible
/// under caps below their cost, where rounding finds no path (a cap loop
/// that gives up there fails it).
#[test]
fn random_worlds_planner_at_most_the_oracle_d() {
    run(13, 12, 10);
}

/// Obstacles appearing 0.02-0.08 s after the departure (time pieces shorter
/// than a curve must not cut the departure's box).
#[test]
fn random_worlds_planner_at_most_the_oracle_e() {
    run(20, 12, 10);
}

/// A 26 s wait for a moving target over 114 sets: rounding landed 1.75 %
/// above the bound and above the oracle when rounding was not retried at
/// gaps between 1 % and 2 %.
#[test]
fn random_worlds_planner_at_most_the_oracle_f() {
    run(45, 12, 10);
}

/// The exact optimum of a small problem: every path's restriction.
fn optimum(p: &stgcs::GcsProblem, max_len: usize) -> f64 {
    common::all_paths(p, max_len)
        .iter()
        .filter_map(|path| {
            stgcs::solve_restriction(p, path, &GcsSettings::default()).map(|(c, _)| c)
        })
        .fold(f64::INFINITY, f64::min)
}

/// Every exact pruning step (time slabs, per-query clipping, the confirmed
/// cost cap) keeps the optimum: on small random worlds the optimum over all
/// paths of the pruned graphs equals that over the whole world graph.
#[test]
fn pruning_keeps_the_optimum_on_random_worlds() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut compared = 0;
    for _ in 0..40 {
        let nb = rng.gen_range(1..=3);
        let nm = rng.gen_range(0..=1);
        let sc = random_world(&mut rng, nb, nm);
        let g = Arc::new(WorldGraph::build(&sc, sc.agents[0].radius).unwrap());
        if g.num_sets() > 14 {
            continue;
        }
        let p = Planner::new(g.clone(), PlannerSettings::from_scenario(&sc, 0)).unwrap();
        let full = Planner::new(g, PlannerSettings::from_scenario(&sc, 0))
            .unwrap()
            .with_pruning(false);
        let o = Oracle::new(&sc, 0);
        let Some(start) = free_point(&mut rng, &o, 0.0, 30.0) else {
            continue;
        };
        let Some(goal) = free_point(&mut rng, &o, 0.0, 40.0) else {
            continue;
        };
        let t = Target {
            position: goal,
            velocity: [0.0; 3],
            window: [0.0, 60.0],
        };
        let d = Departure {
            position: start,
            time: rng.gen_range(0.0..10.0),
        };
        let leg = p.plan_with_problem(&d, &t);
        let Some(fp) = full.pruned_problem(&d, &t, f64::INFINITY) else {
            assert_ne!(
                leg.plan.status,
                PlanStatus::Solved,
                "solved with no full graph path"
            );
            continue;
        };
        let best_full = optimum(&fp, 7);
        if !best_full.is_finite() {
            continue;
        }
        assert_eq!(
            leg.plan.status,
            PlanStatus::Solved,
            "the full graph has a path: {leg:?}"
        );
        let uncapped = p
            .pruned_problem(&d, &t, f64::INFINITY)
            .expect("pruned, uncapped");
        let capped = p
            .pruned_problem(&d, &t, *leg.caps.last().unwrap())
            .expect("pruned, capped");
        for (what, q) in [
            ("slabs + clipping", &uncapped),
            ("the confirmed cap", &capped),
        ] {
            let b = optimum(q, 7);
            assert!(
                (b - best_full).abs() <= 1e-5 * best_full,
                "{what}: optimum {b} != {best_full} over the whole graph ({} vs {} sets)",
                q.sets.len(),
                fp.sets.len()
            );
        }
        assert!(
            leg.plan.cost >= best_full * (1.0 - 1e-5),
            "below the optimum"
        );
        assert!(leg.plan.lower_bound.unwrap() <= best_full * (1.0 + 1e-6));
        compared += 1;
    }
    eprintln!("{compared} legs compared with the unpruned graph");
    assert!(compared >= 15, "too few legs compared: {compared}");
}

/// A random world's planner and one leg in it (a moving target, window
/// [0, 60]): its pruned uncapped problem, if it has one of at most 30 sets.
fn random_leg(rng: &mut ChaCha8Rng) -> Option<(scenario::Scenario, Target, stgcs::GcsProblem)> {
    let (sc, p, o) = random_planner(rng, 4, 2);
    let start = free_point(rng, &o, 0.0, 30.0);
    let goal = free_point(rng, &o, 0.0, 40.0);
    let (Some(start), Some(goal)) = (start, goal) else {
        return None;
    };
    let t = Target {
        position: goal,
        velocity: [rng.gen_range(-0.5..0.5), rng.gen_range(-0.5..0.5), 0.0],
        window: [0.0, 60.0],
    };
    let d = Departure {
        position: start,
        time: rng.gen_range(0.0..10.0),
    };
    let q = p.pruned_problem(&d, &t, f64::INFINITY)?;
    (q.sets.len() <= 30).then_some((sc, t, q))
}

/// The reduced (degree-1) programs equal the full-order ones: on random
/// legs every enumerated path's restriction has the same cost (and the
/// same feasibility) under both. The reduced relaxation (exit points kept
/// in their sets) is at least as tight as the full-order one and still a
/// bound: below every enumerated path's cost.
#[test]
fn reduced_programs_equal_full_order_on_random_worlds() {
    let mut rng = ChaCha8Rng::seed_from_u64(23);
    let (mut paths, mut legs, mut full_failed) = (0, 0, 0);
    let (mut bounds, mut tighter) = (0, 0);
    for _ in 0..30 {
        let Some((sc, t, q)) = random_leg(&mut rng) else {
            continue;
        };
        legs += 1;
        let mut cheapest = f64::INFINITY;
        for path in common::all_paths(&q, 6).iter().take(40) {
            let full = stgcs::solve_restriction(&q, path, &GcsSettings::baseline());
            let red = stgcs::solve_restriction(&q, path, &GcsSettings::default());
            match (full, red) {
                (Some((cf, _)), Some((cr, pts))) => {
                    assert!(
                        (cf - cr).abs() <= 1e-5 * (1.0 + cf.abs()),
                        "path {path:?}: full {cf} reduced {cr}"
                    );
                    assert!(pts.iter().all(|c| c.len() == q.order as usize + 1));
                    cheapest = cheapest.min(cf);
                    paths += 1;
                }
                (None, None) => {}
                // The programs are equal, so this is the larger one failing
                // numerically (seen: Clarabel short of full accuracy): the
                // reduced answer must still be a valid trajectory.
                (None, Some((cr, pts))) => {
                    let arrival = pts.last().and_then(|c| c.last()).unwrap()[3];
                    let rep = verify::verify_trajectory(&sc, 0, &pts, &[(t, arrival)]);
                    assert!(
                        rep.ok(),
                        "path {path:?}: reduced {cr}: {:?}",
                        rep.violations
                    );
                    full_failed += 1;
                }
                (Some((cf, _)), None) => panic!("path {path:?}: full {cf}, reduced none"),
            }
        }
        let bound = |s: GcsSettings| stgcs::gcs_solve(&q, &s.without_escalation()).0.lower_bound;
        let (bf, br) = (
            bound(GcsSettings::baseline()),
            bound(GcsSettings::default()),
        );
        if bf.is_finite() && br.is_finite() {
            assert!(
                br >= bf - 1e-4 * (1.0 + bf.abs()),
                "relaxation bounds: full {bf} reduced {br}"
            );
            tighter += (br > bf + 1e-4 * (1.0 + bf.abs())) as usize;
            bounds += 1;
        }
        if br.is_finite() {
            assert!(
                br <= cheapest * (1.0 + 1e-6),
                "reduced bound {br} above a path of cost {cheapest}"
            );
        }
    }
    eprintln!(
        "{legs} legs, {paths} paths compared, {full_failed} solved by the reduced program only; \
         {bounds} bounds compared, {tighter} strictly tighter reduced"
    );
    assert!(bounds >= 10, "too few bounds compared: {bounds}");
    assert!(paths >= 100, "too few paths compared: {paths}");
    assert!(
        full_failed * 20 <= paths,
        "full order failed on {full_failed} of {paths}"
    );
}

/// The path bound rounding and repair skip candidates by (a longest-path
/// recursion over junction boxes) is a bound: on random legs, never above
/// an enumerated path's restriction cost, and "cannot be flown" only for
/// paths whose restriction is infeasible. Skips decided by it then leave
/// every batch's cheapest path as if all were solved.
#[test]
fn path_bounds_never_above_restrictions_on_random_worlds() {
    let mut rng = ChaCha8Rng::seed_from_u64(29);
    let (mut feasible, mut ruled_out, mut ratio) = (0, 0, 0.0);
    for _ in 0..30 {
        let Some((_, _, q)) = random_leg(&mut rng) else {
            continue;
        };
        for path in common::all_paths(&q, 7).iter().take(60) {
            let bound = stgcs::path_lower_bound(&q, path);
            match (
                stgcs::solve_restriction(&q, path, &GcsSettings::default()),
                bound,
            ) {
                (Some((c, _)), Some(b)) => {
                    assert!(
                        b <= c * (1.0 + 1e-7) + 1e-9,
                        "path {path:?}: bound {b} > cost {c}"
                    );
                    ratio += b / c;
                    feasible += 1;
                }
                (Some((c, _)), None) => panic!("path {path:?} of cost {c} ruled out"),
                (None, None) => ruled_out += 1,
                (None, Some(_)) => {}
            }
        }
    }
    let mean = ratio / feasible.max(1) as f64;
    eprintln!("{feasible} feasible paths, mean bound / cost {mean:.3}; {ruled_out} ruled out");
    assert!(feasible >= 100, "too few paths compared: {feasible}");
}

/// Static worlds: two free points that the oracle joins (so free space
/// connects them) lie in sets the graph's contacts connect.
#[test]
fn connected_free_space_is_a_connected_graph() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut checked = 0;
    for _ in 0..20 {
        let nb = rng.gen_range(1..=15);
        let sc = random_world(&mut rng, nb, 0);
        let g = WorldGraph::build(&sc, sc.agents[0].radius).unwrap();
        let o = Oracle::new(&sc, 0);
        let mut adj = vec![Vec::new(); g.num_sets()];
        for c in g.contacts() {
            adj[c.u].push(c.v);
            adj[c.v].push(c.u);
        }
        for _ in 0..10 {
            let t = rng.gen_range(0.0..50.0);
            let (Some(a), Some(b)) = (
                free_point(&mut rng, &o, t, 55.0),
                free_point(&mut rng, &o, t, 55.0),
            ) else {
                continue;
            };
            if o.plan(a, 0.0, b, [0.0; 3], [0.0, 60.0]).is_none() {
                continue;
            }
            let sa = g.sets_containing(&[a[0], a[1], a[2], t], 1e-9);
            let sb = g.sets_containing(&[b[0], b[1], b[2], t], 1e-9);
            assert!(
                !sa.is_empty() && !sb.is_empty(),
                "free points outside every set"
            );
            let mut seen = vec![false; g.num_sets()];
            let mut stack = sa.clone();
            for &s in &sa {
                seen[s] = true;
            }
            while let Some(u) = stack.pop() {
                for &v in &adj[u] {
                    if !seen[v] {
                        seen[v] = true;
                        stack.push(v);
                    }
                }
            }
            assert!(
                sb.iter().any(|&s| seen[s]),
                "{a:?} and {b:?} are joined in free space, not in the graph"
            );
            checked += 1;
        }
    }
    assert!(checked >= 100, "too few pairs: {checked}");
}
