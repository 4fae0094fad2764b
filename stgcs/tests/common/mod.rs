//! Shared helpers of the stgcs integration tests: small worlds as TOML text
//! and an independent free-space oracle (straight from the scenario).
#![allow(dead_code)]

use std::sync::Arc;

use stgcs::{Planner, PlannerSettings, WorldGraph};

/// A scenario with one agent at `start`, the given extra TOML (obstacles,
/// tasks) and time-only weights unless `weights` says otherwise.
pub fn world(
    max: [f64; 3],
    horizon: f64,
    start: [f64; 3],
    speed: f64,
    extra: &str,
    weights: &str,
) -> scenario::Scenario {
    let text = format!(
        r#"
[mission]
name = "t"
horizon = {horizon}
seed = 3

[world]
min = [0.0, 0.0, 0.0]
max = [{}, {}, {}]

[agent_defaults]
max_speed = {speed}
capacity = 3
radius = 0.5

[[agents]]
name = "a"
start = [{}, {}, {}]

{extra}

[planner]
order = 3
min_dt = 0.05
weights = {weights}
"#,
        max[0], max[1], max[2], start[0], start[1], start[2]
    );
    scenario::Scenario::from_toml(&text, "<test>").unwrap_or_else(|e| panic!("{e}"))
}

pub const TIME_ONLY: &str = "{ time = 1.0, distance = 0.0, smooth = 0.0 }";
pub const PAPER: &str = "{ time = 1.0, distance = 0.02, smooth = 0.01 }";

pub fn planner(sc: &scenario::Scenario) -> Planner {
    let g = Arc::new(WorldGraph::build(sc, sc.agents[0].radius).expect("graph"));
    Planner::new(g, PlannerSettings::from_scenario(sc, 0)).expect("planner")
}

pub fn load(name: &str) -> scenario::Scenario {
    let path = format!("{}/../configs/{name}", env!("CARGO_MANIFEST_DIR"));
    scenario::Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// Free at (s, t) for radius r: inside the world box shrunk by r, and not
/// strictly inside any obstacle inflated by r (moving ones while active).
/// `margin` > 0 makes points near a boundary count as "unclear" (None).
pub fn free(sc: &scenario::Scenario, r: f64, x: [f64; 4], margin: f64) -> Option<bool> {
    let s = [x[0], x[1], x[2]];
    let t = x[3];
    let mut near = false;
    // Signed "inside" depth of s in the box [lo, hi]: > 0 inside.
    let depth = |lo: [f64; 3], hi: [f64; 3]| {
        (0..3)
            .map(|k| (s[k] - lo[k]).min(hi[k] - s[k]))
            .fold(f64::INFINITY, f64::min)
    };
    let w = &sc.world;
    let dw = depth(
        [w.min[0] + r, w.min[1] + r, w.min[2] + r],
        [w.max[0] - r, w.max[1] - r, w.max[2] - r],
    );
    if dw.abs() < margin {
        near = true;
    }
    let mut is_free = dw > 0.0;
    for o in &w.obstacles {
        let d = depth(
            [o.min[0] - r, o.min[1] - r, o.min[2] - r],
            [o.max[0] + r, o.max[1] + r, o.max[2] + r],
        );
        if d.abs() < margin {
            near = true;
        }
        if d > 0.0 {
            is_free = false;
        }
    }
    for o in &w.moving_obstacles {
        let end = o.end_time().min(sc.mission.horizon);
        if (t - o.start).abs() < margin || (t - end).abs() < margin {
            near = true;
        }
        if let Some((lo, hi)) = o.box_at(t) {
            let d = depth(
                [lo[0] - r, lo[1] - r, lo[2] - r],
                [hi[0] + r, hi[1] + r, hi[2] + r],
            );
            if d.abs() < margin {
                near = true;
            }
            if d > 0.0 {
                is_free = false;
            }
        }
    }
    if near {
        None
    } else {
        Some(is_free)
    }
}

/// A planner for agent `agent` of `sc` (its radius and speed).
pub fn planner_for(sc: &scenario::Scenario, agent: usize) -> Planner {
    let g = Arc::new(WorldGraph::build(sc, sc.agents[agent].radius).expect("graph"));
    Planner::new(g, PlannerSettings::from_scenario(sc, agent)).expect("planner")
}

/// All simple source→target paths of a problem (up to `max_len` sets).
pub fn all_paths(p: &stgcs::GcsProblem, max_len: usize) -> Vec<Vec<usize>> {
    let mut adj = vec![Vec::new(); p.sets.len()];
    for &(u, v) in &p.edges {
        adj[u].push(v);
    }
    let mut res = Vec::new();
    let mut stack: Vec<Vec<usize>> = p.source.sets.iter().map(|&s| vec![s]).collect();
    while let Some(path) = stack.pop() {
        let u = *path.last().unwrap();
        if p.target.sets.contains(&u) {
            res.push(path.clone());
        }
        if path.len() < max_len {
            for &v in &adj[u] {
                if !path.contains(&v) {
                    let mut q = path.clone();
                    q.push(v);
                    stack.push(q);
                }
            }
        }
    }
    res
}
