//! Resolution of defaults and validation. The first problem found is
//! reported; the checks run in file order so the message points at the
//! earliest bad field. [`resolve`] calls one function per section of the
//! file, in that order.

use std::collections::BTreeSet;
use std::path::PathBuf;

use crate::model::*;
use crate::{Agent, Scenario, ScenarioError};

type R<T = ()> = Result<T, ScenarioError>;

pub(crate) fn resolve(raw: ScenarioFile, file: PathBuf) -> R<Scenario> {
    let c = Check { file };
    let ScenarioFile {
        mission,
        mut world,
        agent_defaults,
        agents,
        mut tasks,
        planner,
        comms,
        netem,
    } = raw;
    c.mission(&mission)?;
    let horizon = mission.horizon;
    c.world(&mut world, horizon)?;
    let agents = c.agents(&agent_defaults, agents, &world)?;
    c.tasks(&mut tasks, &world, horizon, min_radius(&agents))?;
    c.planner(&planner, horizon)?;
    if planner.deconflict {
        c.separated_starts(&agents, planner.separation_margin)?;
    }
    c.comms(&comms, agents.len())?;
    if let Some(n) = &netem {
        c.netem(n, agents.len())?;
    }
    Ok(Scenario {
        source: c.file,
        mission,
        world,
        agents,
        tasks,
        planner,
        comms,
        netem,
    })
}

/// The file's name, for every message.
struct Check {
    /// Named at the start of every [`ScenarioError::Invalid`].
    file: PathBuf,
}

/// One function per section, in file order.
impl Check {
    /// `[mission]`: the name goes into zenoh key expressions.
    fn mission(&self, mission: &Mission) -> R {
        let plain = |ch: char| ch.is_ascii_alphanumeric() || "_-.".contains(ch);
        if mission.name.is_empty() || !mission.name.chars().all(plain) {
            return self.fail(
                "mission.name",
                format!("\"{}\" must be non-empty and use only A-Z a-z 0-9 _ - . (it is part of zenoh key expressions)", mission.name),
            );
        }
        self.positive("mission.horizon", mission.horizon)
    }

    /// `[world]` with its static and moving obstacles; fills in each moving
    /// obstacle's end time.
    fn world(&self, world: &mut World, horizon: f64) -> R {
        self.boxed("world", &world.min, &world.max)?;
        let names = world.obstacles.iter().map(|o| o.name.as_str());
        self.unique("world.obstacles", names)?;
        self.unique(
            "world.moving_obstacles",
            world.moving_obstacles.iter().map(|o| o.name.as_str()),
        )?;
        for o in &world.obstacles {
            self.static_obstacle(o, &world.moving_obstacles)?;
        }
        for o in &mut world.moving_obstacles {
            self.moving_obstacle(o, horizon)?;
        }
        Ok(())
    }

    fn static_obstacle(&self, o: &StaticObstacle, moving: &[MovingObstacle]) -> R {
        let f = format!("world.obstacles \"{}\"", o.name);
        self.boxed(&f, &o.min, &o.max)?;
        if moving.iter().any(|m| m.name == o.name) {
            return self.fail(f, "name is also used by a moving obstacle");
        }
        Ok(())
    }

    /// A moving obstacle without an end stays until the horizon.
    fn moving_obstacle(&self, o: &mut MovingObstacle, horizon: f64) -> R {
        let f = format!("world.moving_obstacles \"{}\"", o.name);
        self.boxed(&f, &o.min, &o.max)?;
        self.vec3(&format!("{f}.velocity"), &o.velocity)?;
        self.non_negative(&format!("{f}.start"), o.start)?;
        let end = o.end.unwrap_or(horizon);
        self.finite(&format!("{f}.end"), end)?;
        if end < o.start {
            return self.fail(
                format!("{f}.end"),
                format!("{end} is before start {}", o.start),
            );
        }
        o.end = Some(end);
        Ok(())
    }

    /// `[agent_defaults]` and `[[agents]]`: ids are 0.. in file order.
    fn agents(&self, d: &AgentDefaults, agents: Vec<AgentSpec>, world: &World) -> R<Vec<Agent>> {
        self.positive("agent_defaults.max_speed", d.max_speed)?;
        self.capacity("agent_defaults.capacity", d.capacity)?;
        self.non_negative("agent_defaults.radius", d.radius)?;
        if agents.is_empty() {
            return self.fail("agents", "at least one [[agents]] entry is needed");
        }
        self.unique("agents", agents.iter().map(|a| a.name.as_str()))?;
        agents
            .into_iter()
            .enumerate()
            .map(|(id, a)| self.agent(id, a, d, world))
            .collect()
    }

    /// One agent with the defaults applied, starting in free space.
    fn agent(&self, id: usize, a: AgentSpec, d: &AgentDefaults, world: &World) -> R<Agent> {
        let f = format!("agents \"{}\"", a.name);
        self.vec3(&format!("{f}.start"), &a.start)?;
        let max_speed = a.max_speed.unwrap_or(d.max_speed);
        self.positive(&format!("{f}.max_speed"), max_speed)?;
        let capacity = self.capacity(&format!("{f}.capacity"), a.capacity.unwrap_or(d.capacity))?;
        let radius = a.radius.unwrap_or(d.radius);
        self.non_negative(&format!("{f}.radius"), radius)?;
        self.free_start(&format!("{f}.start"), &a.start, radius, world)?;
        Ok(Agent {
            id,
            name: a.name,
            start: a.start,
            max_speed,
            capacity,
            radius,
        })
    }

    /// The start lies in the world box and outside every obstacle (moving
    /// ones at t = 0), all inflated by the agent's radius.
    fn free_start(&self, field: &str, start: &Vec3, radius: f64, world: &World) -> R {
        for k in 0..3 {
            if start[k] < world.min[k] + radius || start[k] > world.max[k] - radius {
                return self.fail(
                    field,
                    format!(
                        "{:?} is outside the world box {:?}..{:?} (shrunk by radius {radius}) on axis {}",
                        start, world.min, world.max, axis(k)
                    ),
                );
            }
        }
        for o in &world.obstacles {
            if inside_inflated(start, &o.min, &o.max, radius) {
                return self.fail(
                    field,
                    format!(
                        "{:?} is inside obstacle \"{}\" inflated by radius {radius}",
                        start, o.name
                    ),
                );
            }
        }
        for o in &world.moving_obstacles {
            if let Some((lo, hi)) = o.box_at(0.0) {
                if inside_inflated(start, &lo, &hi, radius) {
                    return self.fail(
                        field,
                        format!("{:?} is inside moving obstacle \"{}\" at t = 0 (inflated by radius {radius})", start, o.name),
                    );
                }
            }
        }
        Ok(())
    }

    /// `[[tasks]]`; fills in each window. `min_radius` is the smallest agent's.
    fn tasks(&self, tasks: &mut [Task], world: &World, horizon: f64, min_radius: f64) -> R {
        self.unique("tasks", tasks.iter().map(|t| t.name.as_str()))?;
        for t in tasks {
            self.task(t, world, horizon, min_radius)?;
        }
        Ok(())
    }

    fn task(&self, t: &mut Task, world: &World, horizon: f64, min_radius: f64) -> R {
        let f = format!("tasks \"{}\"", t.name);
        self.vec3(&format!("{f}.position"), &t.position)?;
        self.vec3(&format!("{f}.velocity"), &t.velocity)?;
        self.non_negative(&format!("{f}.reward"), t.reward)?;
        self.non_negative(&format!("{f}.duration"), t.duration)?;
        let w = self.window(&f, t.window, horizon)?;
        t.window = Some(w);
        if !in_world_during(t, w, world) {
            return self.fail(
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
                    return self.fail(
                        format!("{f}.position"),
                        format!("{:?} is inside obstacle \"{}\" (inflated by radius {min_radius}): no agent can reach it", t.position, o.name),
                    );
                }
            }
        }
        Ok(())
    }

    /// A task's arrival window, [0, horizon] when absent.
    fn window(&self, f: &str, window: Option<[f64; 2]>, horizon: f64) -> R<[f64; 2]> {
        let w = window.unwrap_or([0.0, horizon]);
        self.finite(&format!("{f}.window"), w[0])?;
        self.finite(&format!("{f}.window"), w[1])?;
        if w[0] > w[1] {
            return self.fail(
                format!("{f}.window"),
                format!("{w:?} is inverted: earliest is after latest"),
            );
        }
        if w[0] < 0.0 || w[1] > horizon {
            return self.fail(
                format!("{f}.window"),
                format!("{w:?} is outside the horizon [0, {horizon}]"),
            );
        }
        Ok(w)
    }

    /// `[planner]`: at least one segment of `order` steps of `min_dt` fits.
    fn planner(&self, planner: &PlannerSection, horizon: f64) -> R {
        if planner.order == 0 {
            return self.fail("planner.order", "the Bezier order must be >= 1, got 0");
        }
        self.positive("planner.min_dt", planner.min_dt)?;
        if let Err(e) = planner.weights.validate(true) {
            return self.fail(format!("planner.weights.{}", e.field), e.message);
        }
        self.at_least_one("planner.rounding_paths", planner.rounding_paths.into())?;
        self.at_least_one("planner.rounding_trials", planner.rounding_trials.into())?;
        self.non_negative("planner.separation_margin", planner.separation_margin)?;
        if planner.min_dt * planner.order as f64 > horizon {
            return self.fail(
                "planner.min_dt",
                format!(
                    "{} × order {} exceeds the horizon {horizon}: no segment fits",
                    planner.min_dt, planner.order
                ),
            );
        }
        Ok(())
    }

    /// With deconfliction, two agents waiting at their starts must already
    /// be `r_i + r_j + margin` apart: no plan can separate them at t = 0.
    fn separated_starts(&self, agents: &[Agent], margin: f64) -> R {
        for (i, a) in agents.iter().enumerate() {
            for b in &agents[i + 1..] {
                let d = (0..3)
                    .map(|k| (a.start[k] - b.start[k]).powi(2))
                    .sum::<f64>()
                    .sqrt();
                let need = a.radius + b.radius + margin;
                if d < need {
                    return self.fail(
                        format!("agents \"{}\".start", b.name),
                        format!(
                            "{:?} is {d:.3} m from agent \"{}\"'s start {:?}; deconfliction needs \
                             r + r + planner.separation_margin = {need:.3} m at t = 0",
                            b.start, a.name, a.start
                        ),
                    );
                }
            }
        }
        Ok(())
    }

    /// `[comms]`: every agent's port fits in 16 bits.
    fn comms(&self, comms: &Comms, agents: usize) -> R {
        self.at_least_one("comms.heartbeat_ms", comms.heartbeat_ms)?;
        self.at_least_one("comms.quiet_ms", comms.quiet_ms)?;
        if let Topology::Range(r) = comms.topology {
            self.positive("comms.topology.range", r)?;
        }
        if comms.base_port as usize + agents > u16::MAX as usize {
            return self.fail(
                "comms.base_port",
                format!("{} + {agents} agents exceeds port 65535", comms.base_port),
            );
        }
        Ok(())
    }

    /// `[netem]`: probabilities, delays and the partitions.
    fn netem(&self, n: &NetemConfig, agents: usize) -> R {
        self.non_negative("netem.delay_ms", n.delay_ms)?;
        self.non_negative("netem.jitter_ms", n.jitter_ms)?;
        self.probability("netem.loss", n.loss)?;
        self.probability("netem.duplicate", n.duplicate)?;
        self.probability("netem.reorder", n.reorder)?;
        self.non_negative("netem.reorder_ms", n.reorder_ms)?;
        if let Some(g) = &n.gilbert_elliott {
            self.probability("netem.gilbert_elliott.p_good_bad", g.p_good_bad)?;
            self.probability("netem.gilbert_elliott.p_bad_good", g.p_bad_good)?;
            self.probability("netem.gilbert_elliott.loss_good", g.loss_good)?;
            self.probability("netem.gilbert_elliott.loss_bad", g.loss_bad)?;
        }
        for (i, p) in n.partitions.iter().enumerate() {
            self.partition(&format!("netem.partitions[{i}]"), p, agents)?;
        }
        Ok(())
    }

    /// A partition names each agent id of the scenario at most once.
    fn partition(&self, f: &str, p: &Partition, agents: usize) -> R {
        if let Some(e) = p.end_ms {
            if e < p.start_ms {
                return self.fail(
                    format!("{f}.end_ms"),
                    format!("{e} is before start_ms {}", p.start_ms),
                );
            }
        }
        let mut seen = BTreeSet::new();
        for &a in p.groups.iter().flatten() {
            if a >= agents {
                return self.fail(
                    format!("{f}.groups"),
                    format!("agent id {a} is out of range: the scenario has {agents} agents"),
                );
            }
            if !seen.insert(a) {
                return self.fail(
                    format!("{f}.groups"),
                    format!("agent id {a} is in two groups"),
                );
            }
        }
        Ok(())
    }
}

/// The checks of single values every section uses.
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

    /// A count that must be nonzero (periods, rounding budgets).
    fn at_least_one(&self, field: &str, v: u64) -> R {
        if v == 0 {
            self.fail(field, "must be >= 1, got 0")
        } else {
            Ok(())
        }
    }

    /// A capacity, signed in the file so that a negative one gets this message.
    fn capacity(&self, field: &str, v: i64) -> R<usize> {
        usize::try_from(v).or_else(|_| self.fail(field, format!("must be >= 0, got {v}")))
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

/// The smallest agent radius: a static task inside an obstacle inflated by
/// it is out of every agent's reach.
fn min_radius(agents: &[Agent]) -> f64 {
    agents
        .iter()
        .map(|a| a.radius)
        .fold(f64::INFINITY, f64::min)
}

/// Whether the task is inside the world box at some time of its window.
fn in_world_during(t: &Task, w: [f64; 2], world: &World) -> bool {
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
    lo <= hi
}

fn axis(k: usize) -> char {
    ['x', 'y', 'z'][k]
}

/// Whether `p` is strictly inside the box [lo - r, hi + r].
fn inside_inflated(p: &Vec3, lo: &Vec3, hi: &Vec3, r: f64) -> bool {
    (0..3).all(|k| p[k] > lo[k] - r && p[k] < hi[k] + r)
}
