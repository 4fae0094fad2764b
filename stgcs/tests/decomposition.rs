//! The space-time decomposition is exact: a seeded random space-time point
//! is in some set iff it is free, on the paper scenarios and random worlds;
//! sets have disjoint interiors; contacts are real facets.

mod common;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use stgcs::WorldGraph;

fn check_exact(sc: &scenario::Scenario, samples: usize, seed: u64) -> (usize, usize) {
    let g = WorldGraph::build(sc, sc.agents[0].radius).expect("graph");
    check_exact_in(sc, &g, samples, seed)
}

/// The exp1 graph, built once for the tests of this file (it is the slow one).
fn exp1() -> &'static (scenario::Scenario, WorldGraph) {
    static G: std::sync::OnceLock<(scenario::Scenario, WorldGraph)> = std::sync::OnceLock::new();
    G.get_or_init(|| {
        let sc = common::load("paper-exp1.toml");
        let g = WorldGraph::build(&sc, sc.agents[0].radius).expect("graph");
        (sc, g)
    })
}

fn check_exact_in(
    sc: &scenario::Scenario,
    g: &WorldGraph,
    samples: usize,
    seed: u64,
) -> (usize, usize) {
    let r = sc.agents[0].radius;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut free_n, mut blocked_n) = (0, 0);
    for _ in 0..samples {
        let w = &sc.world;
        let x = [
            rng.gen_range(w.min[0]..w.max[0]),
            rng.gen_range(w.min[1]..w.max[1]),
            rng.gen_range(w.min[2]..w.max[2]),
            rng.gen_range(0.0..sc.mission.horizon),
        ];
        // Points within 1 mm of a boundary are skipped (pieces thinner than
        // 0.1 mm may be dropped there).
        let Some(is_free) = common::free(sc, r, x, 1e-3) else {
            continue;
        };
        let inside = g.sets_containing(&x, 1e-9);
        assert_eq!(
            !inside.is_empty(),
            is_free,
            "point {x:?}: free = {is_free}, in sets {inside:?}"
        );
        // Disjoint interiors: a point clear of every boundary is in one set
        // unless it lies on a shared facet (measure zero for random points).
        assert!(
            inside.len() <= 1,
            "point {x:?} is in several sets {inside:?}"
        );
        if is_free {
            free_n += 1;
        } else {
            blocked_n += 1;
        }
    }
    (free_n, blocked_n)
}

#[test]
fn paper_exp1_is_covered_exactly() {
    let (sc, g) = exp1();
    let (f, b) = check_exact_in(sc, g, 20_000, 11);
    assert!(
        f > 10_000 && b > 100,
        "free {f} blocked {b}: the sample must see both"
    );
}

#[test]
fn paper_exp2_is_covered_exactly() {
    let sc = common::load("paper-exp2.toml");
    let (f, b) = check_exact(&sc, 20_000, 12);
    assert!(f > 5_000 && b > 1_000, "free {f} blocked {b}");
}

fn random_world(seed: u64) -> scenario::Scenario {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut extra = String::new();
    for i in 0..rng.gen_range(1..4) {
        let lo = [rng.gen_range(5.0..70.0), rng.gen_range(5.0..70.0), 0.0];
        let sz = [
            rng.gen_range(5.0..25.0),
            rng.gen_range(5.0..25.0),
            rng.gen_range(5.0..30.0),
        ];
        extra += &format!(
            "[[world.obstacles]]\nname = \"s{i}\"\nkind = \"building\"\nmin = [{}, {}, {}]\nmax = [{}, {}, {}]\n\n",
            lo[0], lo[1], lo[2], lo[0] + sz[0], lo[1] + sz[1], sz[2]
        );
    }
    for i in 0..rng.gen_range(1..5) {
        let lo = [
            rng.gen_range(0.0..80.0),
            rng.gen_range(0.0..80.0),
            rng.gen_range(0.0..30.0),
        ];
        let sz = rng.gen_range(2.0..10.0);
        let v = [
            rng.gen_range(-6.0..6.0),
            rng.gen_range(-6.0..6.0),
            rng.gen_range(-1.0..1.0),
        ];
        let start = rng.gen_range(0.0..10.0);
        let end = start + rng.gen_range(2.0..20.0);
        extra += &format!(
            "[[world.moving_obstacles]]\nname = \"m{i}\"\nmin = [{}, {}, {}]\nmax = [{}, {}, {}]\nvelocity = [{}, {}, {}]\nstart = {start}\nend = {end}\n\n",
            lo[0], lo[1], lo[2], lo[0] + sz, lo[1] + sz, lo[2] + sz, v[0], v[1], v[2]
        );
    }
    // The agent start only has to be valid for the scenario checks.
    let text = format!(
        "[mission]\nname = \"r\"\nhorizon = 20.0\n\n[world]\nmin = [0.0, 0.0, 0.0]\nmax = [100.0, 100.0, 40.0]\n\n{extra}\
         [agent_defaults]\nmax_speed = 10.0\ncapacity = 1\nradius = 0.5\n\n[[agents]]\nname = \"a\"\nstart = [99.0, 99.0, 39.0]\n\n\
         [[tasks]]\nname = \"t\"\nposition = [99.0, 99.0, 39.0]\nreward = 1.0\n"
    );
    scenario::Scenario::from_toml(&text, "<random>").unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn random_worlds_are_covered_exactly() {
    for seed in 0..6 {
        let sc = random_world(seed);
        check_exact(&sc, 3_000, 100 + seed);
    }
}

#[test]
fn contacts_are_shared_facets_with_consistent_normals() {
    let (_, g) = exp1();
    assert!(g.num_sets() > 50 && g.contacts().len() > g.num_sets());
    for c in g.contacts() {
        // The normal is a row of u and its negation a row of v.
        let (au, bu) = g.set(c.u);
        let (av, bv) = g.set(c.v);
        let ku = au
            .iter()
            .position(|r| (0..4).all(|k| (r[k] - c.normal[k]).abs() < 1e-9))
            .expect("row of u");
        let kv = av
            .iter()
            .position(|r| (0..4).all(|k| (r[k] + c.normal[k]).abs() < 1e-9))
            .expect("row of v");
        assert!(
            (bu[ku] + bv[kv]).abs() < 1e-6,
            "contact {c:?}: offsets {} vs {}",
            bu[ku],
            bv[kv]
        );
    }
    // Pure time facets (τ = t_s) are one-way: fewer directed edges than 2 per contact.
    assert!(g.num_edges() <= 2 * g.contacts().len());
}

#[test]
fn bad_radius_is_an_error() {
    let sc = common::load("paper-exp1.toml");
    assert!(WorldGraph::build(&sc, f64::NAN).is_err());
    assert!(WorldGraph::build(&sc, -1.0).is_err());
    assert!(WorldGraph::build(&sc, 1000.0).is_err());
}

/// Every facet-splitting rule covers the free space exactly: the two
/// whole-presence rules and the default (windowed splitting, merged
/// pieces), on random worlds where either of the old two can win.
#[test]
fn every_splitting_rule_is_exact() {
    use stgcs::FacetOrder;
    let (mut z_won, mut largest_won) = (0, 0);
    for seed in 0..6 {
        let sc = random_world(seed);
        let r = sc.agents[0].radius;
        let build = |o| WorldGraph::build_with(&sc, r, o).expect("graph");
        let (a, z) = (
            build(FacetOrder::TimeThenLargest),
            build(FacetOrder::TimeAltitudeLargest),
        );
        check_exact_in(&sc, &a, 1_000, 200 + seed);
        check_exact_in(&sc, &z, 1_000, 300 + seed);
        let d = WorldGraph::build(&sc, r).expect("graph");
        check_exact_in(&sc, &d, 1_000, 400 + seed);
        z_won += (z.num_sets() < a.num_sets()) as usize;
        largest_won += (a.num_sets() < z.num_sets()) as usize;
    }
    eprintln!("fewer sets: time-then-largest {largest_won}, altitude first {z_won} of 6");
}
