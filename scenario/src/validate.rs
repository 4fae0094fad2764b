//! Resolution of defaults and validation. The first problem found is
//! reported; the checks run in file order so the message points at the
//! earliest bad field.

use std::collections::BTreeSet;
use std::path::PathBuf;

use crate::model::*;
use crate::{Agent, Scenario, ScenarioError};

struct Check {
    file: PathBuf,
}

type R<T = ()> = Result<T, ScenarioError>;

impl Check {
    fn fail<T>(&self, field: impl Into<String>, message: impl Into<String>) -> R<T> {
        Err(ScenarioError::Invalid {
            file: self.file.clone(),
            field: field.into(),
            message: message.into(),
        })
    }

    fn finite(&self, field: &str, v: f64) -> R {
        if v.is_finite() {
            Ok(())
        } else {
            self.fail(field, format!("must be a finite number, got {v}"))
        }
    }

    fn vec3(&self, field: &str, v: &Vec3) -> R {
        for (k, x) in v.iter().enumerate() {
            if !x.is_finite() {
                return self.fail(
                    field,
                    format!("component {k} must be a finite number, got {x} in {v:?}"),
                );
            }
        }
        Ok(())
    }

    fn positive(&self, field: &str, v: f64) -> R {
        self.finite(field, v)?;
        if v > 0.0 {
            Ok(())
        } else {
            self.fail(field, format!("must be > 0, got {v}"))
        }
    }

    fn non_negative(&self, field: &str, v: f64) -> R {
        self.finite(field, v)?;
        if v >= 0.0 {
            Ok(())
        } else {
            self.fail(field, format!("must be >= 0, got {v}"))
        }
    }

    fn probability(&self, field: &str, v: f64) -> R {
        self.finite(field, v)?;
        if (0.0..=1.0).contains(&v) {
            Ok(())
        } else {
            self.fail(field, format!("must be a probability in [0, 1], got {v}"))
        }
    }

    fn boxed(&self, field: &str, min: &Vec3, max: &Vec3) -> R {
        self.vec3(&format!("{field}.min"), min)?;
        self.vec3(&format!("{field}.max"), max)?;
        for k in 0..3 {
            if min[k] >= max[k] {
                return self.fail(
                    field,
                    format!(
                        "box is empty or inverted: min {min:?} is not below max {max:?} on axis {}",
                        axis(k)
                    ),
                );
            }
        }
        Ok(())
    }

    fn unique<'a>(&self, list: &str, names: impl Iterator<Item = &'a str>) -> R {
        let mut seen = BTreeSet::new();
        for (i, n) in names.enumerate() {
            if n.trim().is_empty() {
                return self.fail(format!("{list}[{i}].name"), "must not be empty");
            }
            if !seen.insert(n) {
                return self.fail(
                    format!("{list}[{i}].name"),
                    format!("duplicate name \"{n}\""),
                );
            }
        }
        Ok(())
    }
}

fn axis(k: usize) -> char {
    ['x', 'y', 'z'][k]
}

/// Whether `p` is strictly inside the box [lo - r, hi + r].
fn inside_inflated(p: &Vec3, lo: &Vec3, hi: &Vec3, r: f64) -> bool {
    (0..3).all(|k| p[k] > lo[k] - r && p[k] < hi[k] + r)
}

pub(crate) fn resolve(raw: ScenarioFile, file: PathBuf) -> R<Scenario> {
    let c = Check { file };
    let ScenarioFile {
        mission,
        mut world,
        agent_defaults: d,
        agents,
        mut tasks,
        planner,
        comms,
        netem,
    } = raw;

    // [mission]
    if mission.name.is_empty()
        || !mission
            .name
            .chars()
            .all(|ch| ch.is_ascii_alphanumeric() || "_-.".contains(ch))
    {
        return c.fail(
            "mission.name",
            format!("\"{}\" must be non-empty and use only A-Z a-z 0-9 _ - . (it is part of zenoh key expressions)", mission.name),
        );
    }
    c.positive("mission.horizon", mission.horizon)?;
    let horizon = mission.horizon;

    // [world]
    c.boxed("world", &world.min, &world.max)?;
    let names = world.obstacles.iter().map(|o| o.name.as_str());
    c.unique("world.obstacles", names)?;
    c.unique(
        "world.moving_obstacles",
        world.moving_obstacles.iter().map(|o| o.name.as_str()),
    )?;
    for o in &world.obstacles {
        c.boxed(&format!("world.obstacles \"{}\"", o.name), &o.min, &o.max)?;
        if world.moving_obstacles.iter().any(|m| m.name == o.name) {
            return c.fail(
                format!("world.obstacles \"{}\"", o.name),
                "name is also used by a moving obstacle",
            );
        }
    }
    for o in &mut world.moving_obstacles {
        let f = format!("world.moving_obstacles \"{}\"", o.name);
        c.boxed(&f, &o.min, &o.max)?;
        c.vec3(&format!("{f}.velocity"), &o.velocity)?;
        c.non_negative(&format!("{f}.start"), o.start)?;
        let end = o.end.unwrap_or(horizon);
        c.finite(&format!("{f}.end"), end)?;
        if end < o.start {
            return c.fail(
                format!("{f}.end"),
                format!("{end} is before start {}", o.start),
            );
        }
        o.end = Some(end);
    }

    // [agent_defaults] and [[agents]]
    c.positive("agent_defaults.max_speed", d.max_speed)?;
    if d.capacity < 0 {
        return c.fail(
            "agent_defaults.capacity",
            format!("must be >= 0, got {}", d.capacity),
        );
    }
    c.non_negative("agent_defaults.radius", d.radius)?;
    if agents.is_empty() {
        return c.fail("agents", "at least one [[agents]] entry is needed");
    }
    c.unique("agents", agents.iter().map(|a| a.name.as_str()))?;
    let mut resolved = Vec::with_capacity(agents.len());
    for (id, a) in agents.into_iter().enumerate() {
        let f = format!("agents \"{}\"", a.name);
        c.vec3(&format!("{f}.start"), &a.start)?;
        let max_speed = a.max_speed.unwrap_or(d.max_speed);
        c.positive(&format!("{f}.max_speed"), max_speed)?;
        let capacity = a.capacity.unwrap_or(d.capacity);
        if capacity < 0 {
            return c.fail(
                format!("{f}.capacity"),
                format!("must be >= 0, got {capacity}"),
            );
        }
        let radius = a.radius.unwrap_or(d.radius);
        c.non_negative(&format!("{f}.radius"), radius)?;
        for k in 0..3 {
            if a.start[k] < world.min[k] + radius || a.start[k] > world.max[k] - radius {
                return c.fail(
                    format!("{f}.start"),
                    format!(
                        "{:?} is outside the world box {:?}..{:?} (shrunk by radius {radius}) on axis {}",
                        a.start, world.min, world.max, axis(k)
                    ),
                );
            }
        }
        for o in &world.obstacles {
            if inside_inflated(&a.start, &o.min, &o.max, radius) {
                return c.fail(
                    format!("{f}.start"),
                    format!(
                        "{:?} is inside obstacle \"{}\" inflated by radius {radius}",
                        a.start, o.name
                    ),
                );
            }
        }
        for o in &world.moving_obstacles {
            if let Some((lo, hi)) = o.box_at(0.0) {
                if inside_inflated(&a.start, &lo, &hi, radius) {
                    return c.fail(
                        format!("{f}.start"),
                        format!("{:?} is inside moving obstacle \"{}\" at t = 0 (inflated by radius {radius})", a.start, o.name),
                    );
                }
            }
        }
        resolved.push(Agent {
            id,
            name: a.name,
            start: a.start,
            max_speed,
            capacity: capacity as usize,
            radius,
        });
    }
    let min_radius = resolved
        .iter()
        .map(|a| a.radius)
        .fold(f64::INFINITY, f64::min);

    // [[tasks]]
    c.unique("tasks", tasks.iter().map(|t| t.name.as_str()))?;
    for t in &mut tasks {
        let f = format!("tasks \"{}\"", t.name);
        c.vec3(&format!("{f}.position"), &t.position)?;
        c.vec3(&format!("{f}.velocity"), &t.velocity)?;
        c.non_negative(&format!("{f}.reward"), t.reward)?;
        c.non_negative(&format!("{f}.duration"), t.duration)?;
        let w = t.window.unwrap_or([0.0, horizon]);
        c.finite(&format!("{f}.window"), w[0])?;
        c.finite(&format!("{f}.window"), w[1])?;
        if w[0] > w[1] {
            return c.fail(
                format!("{f}.window"),
                format!("{w:?} is inverted: earliest is after latest"),
            );
        }
        if w[0] < 0.0 || w[1] > horizon {
            return c.fail(
                format!("{f}.window"),
                format!("{w:?} is outside the horizon [0, {horizon}]"),
            );
        }
        t.window = Some(w);
        // The times in the window at which the task is inside the world box.
        let (mut lo, mut hi) = (w[0], w[1]);
        for k in 0..3 {
            let (p, v) = (t.position[k], t.velocity[k]);
            let (a, b) = (world.min[k], world.max[k]);
            if v == 0.0 {
                if p < a || p > b {
                    lo = f64::INFINITY;
                }
            } else {
                let (t1, t2) = ((a - p) / v, (b - p) / v);
                lo = lo.max(t1.min(t2));
                hi = hi.min(t1.max(t2));
            }
        }
        if lo > hi {
            return c.fail(
                format!("{f}.position"),
                format!(
                    "the task is outside the world box {:?}..{:?} during its whole window {w:?}",
                    world.min, world.max
                ),
            );
        }
        if !t.is_moving() {
            for o in &world.obstacles {
                if inside_inflated(&t.position, &o.min, &o.max, min_radius) {
                    return c.fail(
                        format!("{f}.position"),
                        format!("{:?} is inside obstacle \"{}\" (inflated by radius {min_radius}): no agent can reach it", t.position, o.name),
                    );
                }
            }
        }
    }

    // [planner]
    if planner.order == 0 {
        return c.fail("planner.order", "the Bezier order must be >= 1, got 0");
    }
    c.positive("planner.min_dt", planner.min_dt)?;
    c.positive("planner.weights.time", planner.weights.time)?;
    c.non_negative("planner.weights.distance", planner.weights.distance)?;
    c.non_negative("planner.weights.smooth", planner.weights.smooth)?;
    if planner.rounding_paths == 0 {
        return c.fail("planner.rounding_paths", "must be >= 1, got 0");
    }
    if planner.rounding_trials == 0 {
        return c.fail("planner.rounding_trials", "must be >= 1, got 0");
    }
    if planner.min_dt * planner.order as f64 > horizon {
        return c.fail(
            "planner.min_dt",
            format!(
                "{} × order {} exceeds the horizon {horizon}: no segment fits",
                planner.min_dt, planner.order
            ),
        );
    }

    // [comms]
    if comms.heartbeat_ms == 0 {
        return c.fail("comms.heartbeat_ms", "must be >= 1, got 0");
    }
    if comms.quiet_ms == 0 {
        return c.fail("comms.quiet_ms", "must be >= 1, got 0");
    }
    if let Topology::Range(r) = comms.topology {
        c.positive("comms.topology.range", r)?;
    }
    if comms.base_port as usize + resolved.len() > u16::MAX as usize {
        return c.fail(
            "comms.base_port",
            format!(
                "{} + {} agents exceeds port 65535",
                comms.base_port,
                resolved.len()
            ),
        );
    }

    // [netem]
    if let Some(n) = &netem {
        c.non_negative("netem.delay_ms", n.delay_ms)?;
        c.non_negative("netem.jitter_ms", n.jitter_ms)?;
        c.probability("netem.loss", n.loss)?;
        c.probability("netem.duplicate", n.duplicate)?;
        c.probability("netem.reorder", n.reorder)?;
        c.non_negative("netem.reorder_ms", n.reorder_ms)?;
        if let Some(g) = &n.gilbert_elliott {
            c.probability("netem.gilbert_elliott.p_good_bad", g.p_good_bad)?;
            c.probability("netem.gilbert_elliott.p_bad_good", g.p_bad_good)?;
            c.probability("netem.gilbert_elliott.loss_good", g.loss_good)?;
            c.probability("netem.gilbert_elliott.loss_bad", g.loss_bad)?;
        }
        for (i, p) in n.partitions.iter().enumerate() {
            let f = format!("netem.partitions[{i}]");
            if let Some(e) = p.end_ms {
                if e < p.start_ms {
                    return c.fail(
                        format!("{f}.end_ms"),
                        format!("{e} is before start_ms {}", p.start_ms),
                    );
                }
            }
            let mut seen = BTreeSet::new();
            for g in &p.groups {
                for &a in g {
                    if a >= resolved.len() {
                        return c.fail(
                            format!("{f}.groups"),
                            format!(
                                "agent id {a} is out of range: the scenario has {} agents",
                                resolved.len()
                            ),
                        );
                    }
                    if !seen.insert(a) {
                        return c.fail(
                            format!("{f}.groups"),
                            format!("agent id {a} is in two groups"),
                        );
                    }
                }
            }
        }
    }

    Ok(Scenario {
        source: c.file,
        mission,
        world,
        agents: resolved,
        tasks,
        planner,
        comms,
        netem,
    })
}
