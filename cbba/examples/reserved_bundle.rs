//! How long a low-priority agent's bundle build takes when it plans around
//! the committed trajectories of the agents above it.
//!
//! `cargo run --release -p cbba --example reserved_bundle [CONFIG] [HIGH] [REPS]`
//! (default configs/city-10x30.toml, 6 higher-priority agents, 3
//! repetitions; medians printed). Agents 0..HIGH build their bundles in
//! priority order, each around the reservations of those before it and
//! having heard their messages; then agent HIGH builds from a fresh scorer
//! around all HIGH reservations (cold), again after one plan above changed
//! (agent HIGH-1 drops its last leg), and again after it changed back, each
//! time as a fresh CBBA agent (a release and rebuild) on the same scorer:
//! once dropping the re-plans at every change (`forget_replans`, what the
//! scorer did before it kept them by geometry), once keeping them. The
//! world graphs are built once per radius and shared, as in the agent
//! process. Checks that both give the same bundles, and that every bid's
//! legs are what the scorer returns for the path afterwards.

use std::sync::Arc;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use cbba::{BundleSettings, CbbaAgent, CbbaConfig, CbbaMessage, Reservation, Scorer, StgcsScorer};
use stgcs::WorldGraph;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// One bundle build of agent `id` around `res` after hearing `msgs`, from
/// a fresh scorer: (seconds, agent, scorer).
fn build(
    s: &scenario::Scenario,
    graph: &Arc<WorldGraph>,
    id: usize,
    res: &[Reservation],
    msgs: &[CbbaMessage],
    bundle: BundleSettings,
) -> Result<(f64, CbbaAgent, StgcsScorer)> {
    let mut sc = StgcsScorer::from_scenario(s, id, graph.clone())?;
    sc.set_reservations(res.to_vec(), s.planner.separation_margin);
    let mut cfg = CbbaConfig::from_scenario(s, id)?;
    cfg.bundle = bundle;
    let mut a = CbbaAgent::new(cfg)?;
    for m in msgs {
        a.handle_message(m);
    }
    let t = Instant::now();
    a.build_bundle(&mut sc);
    Ok((t.elapsed().as_secs_f64(), a, sc))
}

/// Honest bids: the path's legs evaluated again are the ones bid with
/// (same costs and arrivals, bit for bit, from the cache the build left).
fn honest(a: &CbbaAgent, sc: &mut StgcsScorer) -> bool {
    let e1 = sc.evaluate(a.path());
    let plans = sc.leg_plans(a.path());
    let e2 = sc.evaluate(a.path());
    e1.feasible
        && e1 == e2
        && plans.is_some_and(|p| {
            p.len() == e1.legs.len()
                && p.iter()
                    .zip(&e1.legs)
                    .all(|(p, l)| p.cost.to_bits() == l.cost.to_bits())
        })
}

fn main() -> Result<()> {
    let mut args = std::env::args().skip(1);
    let path = args.next().unwrap_or_else(|| {
        concat!(env!("CARGO_MANIFEST_DIR"), "/../configs/city-10x30.toml").into()
    });
    let high: usize = match args.next() {
        Some(h) => h.parse().context("HIGH must be a non-negative integer")?,
        None => 6,
    };
    let reps: usize = match args.next() {
        Some(r) => r.parse().context("REPS must be a positive integer")?,
        None => 3,
    };
    if reps == 0 {
        bail!("REPS must be a positive integer");
    }
    let s = scenario::Scenario::load(&path)?;
    if high >= s.agents.len() {
        bail!("HIGH = {high}: the scenario has {} agents", s.agents.len());
    }
    // One world graph per radius, shared by the agents of that radius.
    let t = Instant::now();
    let mut built: Vec<(f64, Arc<WorldGraph>)> = Vec::new();
    let mut graphs = Vec::new();
    for a in &s.agents[..=high] {
        let g = match built.iter().find(|(r, _)| *r == a.radius) {
            Some((_, g)) => g.clone(),
            None => {
                let g = Arc::new(WorldGraph::build(&s, a.radius)?);
                built.push((a.radius, g.clone()));
                g
            }
        };
        graphs.push(g);
    }
    println!(
        "{path}: {} agents, {} tasks; {} world graphs ({} sets) in {:.0} ms",
        s.agents.len(),
        s.tasks.len(),
        built.len(),
        graphs[0].num_sets(),
        t.elapsed().as_secs_f64() * 1e3
    );
    let bundle = BundleSettings::default();
    let (mut res, mut msgs, mut paths) = (Vec::new(), Vec::new(), Vec::new());
    for (id, graph) in graphs.iter().enumerate().take(high) {
        let (secs, mut a, mut sc) = build(&s, graph, id, &res, &msgs, bundle)?;
        let plans = sc
            .leg_plans(a.path())
            .context("a committed path is infeasible")?;
        println!(
            "  agent {id}: bundle {:?} in {secs:.1} s around {} reservations ({} legs re-planned)",
            a.bundle(),
            res.len(),
            sc.stats().deconflicted
        );
        res.push(Reservation::from_plans(
            id,
            s.agents[id].radius,
            s.agents[id].start,
            &plans,
            s.mission.horizon,
        ));
        msgs.push(a.message());
        paths.push(plans);
    }
    // One higher-priority plan changes (the agent just above drops its last
    // leg: it hovers at its previous task from then on), then changes back.
    let mut changed = res.clone();
    if let (Some(last), Some(plans)) = (changed.last_mut(), paths.last()) {
        let k = last.agent;
        *last = Reservation::from_plans(
            k,
            s.agents[k].radius,
            s.agents[k].start,
            &plans[..plans.len().saturating_sub(1)],
            s.mission.horizon,
        );
    }
    let phases = [
        ("cold", &res),
        ("one plan above changed", &changed),
        ("changed back", &res),
    ];
    // keep = false: every reservation change drops the re-plans (before).
    let mut reference: Option<Vec<Vec<usize>>> = None;
    for (name, keep) in [
        ("re-plans dropped on change", false),
        ("re-plans kept by geometry", true),
    ] {
        let mut times = vec![Vec::new(); phases.len()];
        let mut last = Vec::new();
        for _ in 0..reps {
            last.clear();
            let mut sc = StgcsScorer::from_scenario(&s, high, graphs[high].clone())?;
            for (i, (_, r)) in phases.iter().enumerate() {
                sc.set_reservations(r.to_vec(), s.planner.separation_margin);
                if !keep {
                    sc.forget_replans();
                }
                let before = sc.stats();
                let mut a = CbbaAgent::new(CbbaConfig::from_scenario(&s, high)?)?;
                for m in &msgs {
                    a.handle_message(m);
                }
                let t = Instant::now();
                a.build_bundle(&mut sc);
                times[i].push(t.elapsed().as_secs_f64());
                let ok = honest(&a, &mut sc);
                let st = sc.stats();
                last.push((
                    a.bundle().to_vec(),
                    ok,
                    st.solves - before.solves,
                    st.deconflicted - before.deconflicted,
                    st.graphs - before.graphs,
                ));
            }
        }
        let bundles: Vec<Vec<usize>> = last.iter().map(|l| l.0.clone()).collect();
        let same = match &reference {
            None => {
                reference = Some(bundles);
                "reference"
            }
            Some(r) if *r == bundles => "same bundles",
            Some(_) => "OTHER BUNDLES",
        };
        println!("  agent {high}, {name} ({same}), medians over {reps}:");
        for (i, (phase, _)) in phases.iter().enumerate() {
            let (b, ok, solves, dec, graphs) = &last[i];
            println!(
                "    {phase:<24} {:7.2} s  bundle {b:?} honest {ok}; leg solves {solves}, legs re-planned {dec}, graphs built {graphs}",
                median(times[i].clone())
            );
        }
    }
    Ok(())
}
