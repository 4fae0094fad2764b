//! How long one ST-GCS leg takes when it must be re-planned around other
//! agents' reservations, against the same leg alone.
//!
//! `cargo run --release -p cbba --example deconflict_leg [CONFIG] [REPS]`
//! (default configs/city-10x30.toml, 3 repetitions; medians printed).
//! Agent 0's first leg that flies at least 6 s gets 3 reservations that
//! cross it at a quarter, half and three quarters of its flight, flying
//! across it at 8 m/s. Every repetition starts from a fresh scorer (no
//! cached legs or graphs); the world graph of the scenario itself is
//! built once and shared, as in the agent process.

use std::sync::Arc;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use cbba::{Reservation, Scorer, StgcsScorer};
use stgcs::{Departure, WorldGraph};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Position and velocity of a leg's (linear) curves at time `t`.
fn at(curves: &[Vec<[f64; 4]>], t: f64) -> Option<([f64; 3], [f64; 3])> {
    curves.iter().find_map(|c| {
        let (a, b) = (c.first()?, c.last()?);
        (a[3] <= t && t <= b[3] && b[3] > a[3]).then(|| {
            let s = (t - a[3]) / (b[3] - a[3]);
            (
                std::array::from_fn(|k| a[k] + s * (b[k] - a[k])),
                std::array::from_fn(|k| (b[k] - a[k]) / (b[3] - a[3])),
            )
        })
    })
}

fn main() -> Result<()> {
    let mut args = std::env::args().skip(1);
    let path = args.next().unwrap_or_else(|| {
        concat!(env!("CARGO_MANIFEST_DIR"), "/../configs/city-10x30.toml").into()
    });
    let reps: usize = match args.next() {
        Some(r) => r.parse().context("REPS must be a positive integer")?,
        None => 3,
    };
    if reps == 0 {
        bail!("REPS must be a positive integer");
    }
    let s = scenario::Scenario::load(&path)?;
    let me = 0;
    let t = Instant::now();
    let graph = Arc::new(WorldGraph::build(&s, s.agents[me].radius)?);
    let base_ms = t.elapsed().as_secs_f64() * 1e3;
    let from = Departure {
        position: s.agents[me].start,
        time: 0.0,
    };
    let margin = s.planner.separation_margin;

    // The leg: the first one of agent 0 that flies >= 6 s.
    let mut probe = StgcsScorer::from_scenario(&s, me, graph.clone())?;
    let task = (0..s.tasks.len())
        .find(|&j| probe.leg(&from, j).is_some_and(|l| l.arrival_time >= 6.0))
        .context("no leg of agent 0 flies 6 s")?;
    let alone_plan = probe.cached(&from, task).context("leg not cached")?.clone();
    let flight = alone_plan.arrival_time;

    // Three peers crossing it, perpendicular in the horizontal plane.
    let mut res = Vec::new();
    for (i, f) in [0.25, 0.5, 0.75].into_iter().enumerate() {
        let tc = f * flight;
        let (p, v) = at(&alone_plan.control_points, tc).context("no curve at the crossing")?;
        let h = (v[0] * v[0] + v[1] * v[1]).sqrt().max(1e-9);
        let u = [-v[1] / h * 8.0, v[0] / h * 8.0, 0.0];
        let (a, b) = (
            std::array::from_fn::<f64, 3, _>(|k| p[k] - 3.0 * u[k]),
            std::array::from_fn::<f64, 3, _>(|k| p[k] + 3.0 * u[k]),
        );
        res.push(Reservation {
            agent: 100 + i,
            radius: 0.5,
            points: vec![
                [a[0], a[1], a[2], 0.0],
                [a[0], a[1], a[2], tc - 3.0],
                [b[0], b[1], b[2], tc + 3.0],
                [b[0], b[1], b[2], s.mission.horizon],
            ],
        });
    }

    let (mut alone_ms, mut dec_ms, mut dec_solve_ms) = (Vec::new(), Vec::new(), Vec::new());
    let mut last = None;
    for _ in 0..reps {
        let mut sc = StgcsScorer::from_scenario(&s, me, graph.clone())?;
        let t = Instant::now();
        let alone = sc.leg(&from, task);
        alone_ms.push(t.elapsed().as_secs_f64() * 1e3);

        let mut sc = StgcsScorer::from_scenario(&s, me, graph.clone())?;
        sc.set_reservations(res.clone(), margin);
        let t = Instant::now();
        let leg = sc.leg(&from, task);
        dec_ms.push(t.elapsed().as_secs_f64() * 1e3);
        let plan = sc.effective(&from, task).context("leg not cached")?.clone();
        dec_solve_ms.push(plan.solve_ms);
        last = Some((alone, leg, sc.stats(), plan.num_sets));
    }
    let (alone, leg, st, sets) = last.context("no repetition")?;
    println!(
        "{path}: agent {me} -> task {task} ({}), {reps} reps, medians",
        s.tasks[task].name
    );
    println!(
        "world graph: {} sets, built in {base_ms:.0} ms (once, shared)",
        graph.num_sets()
    );
    println!(
        "alone:        {:8.1} ms  cost {:.3}  arrival {:.2} s",
        median(alone_ms),
        alone.map_or(f64::NAN, |l| l.cost),
        flight
    );
    println!(
        "3 crossings:  {:8.1} ms  cost {:.3}  arrival {:.2} s  ({} solves incl. the alone one, {} graphs built, last graph's pruned problem {sets} sets)",
        median(dec_ms.clone()),
        leg.map_or(f64::NAN, |l| l.cost),
        leg.map_or(f64::NAN, |l| l.arrival_time),
        st.solves,
        st.graphs,
    );
    let solve = median(dec_solve_ms);
    println!(
        "  of which solves {solve:.1} ms, the rest (graph builds, pruning, checks) {:.1} ms",
        median(dec_ms) - solve
    );
    Ok(())
}
