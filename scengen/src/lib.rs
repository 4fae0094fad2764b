//! # City scenario generator (`cbba-scenario gen`)
//!
//! Builds a seeded city-grid scenario for cbba-stgcs: buildings of random
//! heights on a block grid (some blocks parks, some no-fly), street traffic
//! as moving obstacles with lifetimes, rooftop / street / vehicle tasks, and
//! agents that differ in speed, capacity and radius (see [`draw`] for the
//! layout and every constant).
//!
//! Valid by construction, and checked: [`generate`] writes the file through
//! serde/toml, loads it back through `scenario`'s validation, asks the
//! ST-GCS planner whether each task is reachable from some agent's start
//! ([`check_reachability`]), drops the tasks no agent reaches (with a
//! note, also written in the file's header), and validates the final text
//! again. Same arguments, same bytes. Layout, defaults and decisions:
//! `docs/scenario-generator.md`.

mod city;
mod emit;
mod reach;

use scenario::{Scenario, ScenarioFile, Topology};

pub use city::{
    draw, BlockUse, City, TaskKind, AIR_ABOVE, BLOCK, HEIGHTS, RADII, SPEEDS, STREET,
    TRAFFIC_MAX_HEIGHT, VEHICLE_LENGTH, VEHICLE_WIDTH,
};
pub use emit::to_toml;
pub use reach::{check as check_reachability, Reachability, TaskReach};

/// Errors of the generator.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A generator setting out of range (the user's input): exit 2.
    #[error("{flag} {value}: {message}")]
    Config {
        /// The command-line flag, e.g. `--agents`.
        flag: &'static str,
        /// The value given, as typed.
        value: String,
        /// What is wrong with it.
        message: String,
    },
    /// The planner refused the world or settings.
    #[error("planner: {0}")]
    Planner(String),
    /// The TOML serializer failed.
    #[error("cannot write TOML: {0}")]
    Emit(String),
    /// The generated text did not pass the scenario validation (a bug here).
    #[error("generated scenario does not validate (a generator bug): {0}")]
    Invalid(#[from] scenario::ScenarioError),
}

pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Generator settings. Defaults: 36 blocks of [`BLOCK`] m with [`STREET`] m
/// streets, 4 moving obstacles of today's size each driving one pass of its
/// street, full topology, base port 7800, name
/// `city-<agents>x<tasks>-s<seed>`, reachability checked on one thread.
#[derive(Debug, Clone, PartialEq)]
pub struct GenConfig {
    /// Agents in the team (1..=1000).
    pub agents: usize,
    /// Tasks drawn (1..=10000); unreachable ones are dropped afterwards.
    pub tasks: usize,
    /// Seeds every random choice and becomes `mission.seed`.
    pub seed: u64,
    /// City blocks (1..=400), in rows of ⌈√blocks⌉.
    pub blocks: usize,
    /// Street vehicles as moving obstacles (0..=200).
    pub moving_obstacles: usize,
    /// Every vehicle's length, width and height (m); `None`: [`VEHICLE_LENGTH`]
    /// x [`VEHICLE_WIDTH`] with a height drawn from 3 to [`TRAFFIC_MAX_HEIGHT`]
    /// m. Heavy-traffic worlds need bigger boxes than the default draws.
    pub vehicle_size: Option<[f64; 3]>,
    /// How long each vehicle stays in the world (default: one pass).
    pub vehicle_lifetime: VehicleLifetime,
    /// The world's width along x (m); `None`: what [`BLOCK`] m blocks and
    /// [`STREET`] m streets give. Blocks and streets scale together.
    pub city_size: Option<f64>,
    /// `mission.horizon` (s, 10..=3600); `None`: long enough for the
    /// fullest bundle (see [`draw`]). A world drawn to match another's
    /// horizon needs it.
    pub horizon: Option<f64>,
    /// `comms.topology`.
    pub topology: Topology,
    /// `comms.base_port`: agent i listens on base_port + i. The default,
    /// 7800, is clear of the shipped paper configs (7447, 7457).
    pub base_port: u16,
    /// `mission.name`; `None` gives `city-<agents>x<tasks>-s<seed>`.
    pub name: Option<String>,
    /// Run the planner reachability check (off only for quick drafts; the
    /// header then says the tasks are unchecked).
    pub check: bool,
    /// Threads for the reachability check (1..=64); results do not depend on it.
    pub threads: usize,
}

impl Default for GenConfig {
    fn default() -> Self {
        GenConfig {
            agents: 10,
            tasks: 30,
            seed: 0,
            blocks: 36,
            moving_obstacles: 4,
            vehicle_size: None,
            vehicle_lifetime: VehicleLifetime::Pass,
            city_size: None,
            horizon: None,
            topology: Topology::Full,
            base_port: 7800,
            name: None,
            check: true,
            threads: 1,
        }
    }
}

impl GenConfig {
    pub fn validate(&self) -> Result<()> {
        fn range(flag: &'static str, v: usize, lo: usize, hi: usize) -> Result<()> {
            if v < lo || v > hi {
                return Err(Error::Config {
                    flag,
                    value: v.to_string(),
                    message: format!("must be in {lo}..={hi}"),
                });
            }
            Ok(())
        }
        range("--agents", self.agents, 1, 1000)?;
        range("--tasks", self.tasks, 1, 10_000)?;
        range("--blocks", self.blocks, 1, 400)?;
        range("--moving-obstacles", self.moving_obstacles, 0, 200)?;
        range("--threads", self.threads, 1, 64)?;
        self.validate_city()?;
        if self.base_port as usize + self.agents > u16::MAX as usize {
            return Err(Error::Config {
                flag: "--base-port",
                value: self.base_port.to_string(),
                message: format!("+ {} agents exceeds port 65535", self.agents),
            });
        }
        if let Topology::Range(r) = self.topology {
            if !(r.is_finite() && r > 0.0) {
                return Err(Error::Config {
                    flag: "--topology",
                    value: format!("range:{r}"),
                    message: "the range must be a finite number of metres > 0".into(),
                });
            }
        }
        if let Some(n) = &self.name {
            let ok = !n.is_empty()
                && n.chars()
                    .all(|c| c.is_ascii_alphanumeric() || "_-.".contains(c));
            if !ok {
                return Err(Error::Config {
                    flag: "--name",
                    value: format!("{n:?}"),
                    message: "must be non-empty and use only A-Z a-z 0-9 _ - .".into(),
                });
            }
        }
        Ok(())
    }

    /// The city size and the vehicles' shape and lifetime: vehicles must
    /// fit their half of a street, leave room to drive on the shortest
    /// street, and stay below the lowest roof (starts and vehicle tasks
    /// are lifted above them).
    fn validate_city(&self) -> Result<()> {
        let bad = |flag: &'static str, value: String, message: String| {
            Err(Error::Config {
                flag,
                value,
                message,
            })
        };
        if let Some(w) = self.city_size {
            let base = city::Grid::new(&GenConfig {
                city_size: None,
                ..self.clone()
            })
            .size[0];
            let (lo, hi) = (0.5 * base, 4.0 * base);
            if !(w.is_finite() && lo <= w && w <= hi) {
                return bad(
                    "--city-size",
                    w.to_string(),
                    format!(
                        "must be in {lo}..={hi} m for {} blocks (half to four times the default {base} m)",
                        self.blocks
                    ),
                );
            }
        }
        if let Some(h) = self.horizon {
            if !(h.is_finite() && (10.0..=3600.0).contains(&h)) {
                return bad("--horizon", h.to_string(), "must be in 10..=3600 s".into());
            }
        }
        if let VehicleLifetime::Seconds(a, b) = self.vehicle_lifetime {
            if !(a.is_finite() && b.is_finite() && 0.0 < a && a <= b) {
                return bad(
                    "--vehicle-lifetime",
                    self.vehicle_lifetime.to_string(),
                    "the lifetimes must be finite with 0 < first <= second".into(),
                );
            }
        }
        let Some([l, w, h]) = self.vehicle_size else {
            return Ok(());
        };
        let grid = city::Grid::new(self);
        let value = format!("{l}x{w}x{h}");
        let shortest = grid.size[0].min(grid.size[1]) - 2.0 * city::TRAFFIC_MARGIN;
        // The first rule broken, in this order.
        let rules = [
            (
                !([l, w, h].iter().all(|x| x.is_finite() && *x > 0.0)),
                "every size must be a finite number of metres > 0".to_string(),
            ),
            (
                l >= shortest,
                format!("a vehicle {l} m long cannot drive the shortest street ({shortest} m between the world's ends)"),
            ),
            (
                w > grid.street / 2.0,
                format!(
                    "a vehicle {w} m wide does not fit its lane (half the {} m street); use a larger --city-size",
                    grid.street
                ),
            ),
            (
                h > HEIGHTS[0],
                format!("a vehicle {h} m tall is above the lowest roof ({} m)", HEIGHTS[0]),
            ),
        ];
        match rules.into_iter().find(|(broken, _)| *broken) {
            Some((_, message)) => bad("--vehicle-size", value, message),
            None => Ok(()),
        }
    }
}

/// How long a street vehicle stays in the world (`--vehicle-lifetime`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum VehicleLifetime {
    /// One pass of its street at its drawn speed (6-12 m/s), appearing in
    /// the first half of the horizon: the default, today's traffic.
    #[default]
    Pass,
    /// The whole horizon, driving its street slowly enough to stay on it.
    Full,
    /// Seconds drawn from lo..=hi (to 0.1 s, at most the horizon), also
    /// slowed to stay on its street.
    Seconds(f64, f64),
}

impl std::fmt::Display for VehicleLifetime {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            VehicleLifetime::Pass => write!(f, "pass"),
            VehicleLifetime::Full => write!(f, "full"),
            VehicleLifetime::Seconds(a, b) => write!(f, "{a}..{b}"),
        }
    }
}

/// Parses `--vehicle-lifetime`: `pass`, `full` or `S..S` (seconds).
pub fn parse_vehicle_lifetime(s: &str) -> std::result::Result<VehicleLifetime, String> {
    let bad = || format!("{s:?}: expected pass, full or SECONDS..SECONDS (e.g. 30..90)");
    match s {
        "pass" => Ok(VehicleLifetime::Pass),
        "full" => Ok(VehicleLifetime::Full),
        _ => {
            let (a, b) = s.split_once("..").ok_or_else(bad)?;
            let (a, b): (f64, f64) = (a.parse().map_err(|_| bad())?, b.parse().map_err(|_| bad())?);
            if a.is_finite() && b.is_finite() && 0.0 < a && a <= b {
                Ok(VehicleLifetime::Seconds(a, b))
            } else {
                Err(format!(
                    "{s:?}: the lifetimes must be finite with 0 < first <= second"
                ))
            }
        }
    }
}

/// Parses `--vehicle-size`: `LxWxH` in metres, each finite and > 0 (the
/// ranges that fit the streets are checked by [`GenConfig::validate`]).
pub fn parse_vehicle_size(s: &str) -> std::result::Result<[f64; 3], String> {
    let bad = || format!("{s:?}: expected LENGTHxWIDTHxHEIGHT in metres (e.g. 15x12x10)");
    let v: Vec<f64> = s
        .split('x')
        .map(|p| p.parse::<f64>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|_| bad())?;
    match v[..] {
        [l, w, h] if [l, w, h].iter().all(|x| x.is_finite() && *x > 0.0) => Ok([l, w, h]),
        [_, _, _] => Err(format!(
            "{s:?}: every size must be a finite number of metres > 0"
        )),
        _ => Err(bad()),
    }
}

/// Parses `--topology`: `full`, `ring`, `line`, `star` or `range:METRES`.
pub fn parse_topology(s: &str) -> std::result::Result<Topology, String> {
    let bad = || format!("{s:?}: expected full, ring, line, star or range:METRES (e.g. range:150)");
    match s {
        "full" => Ok(Topology::Full),
        "ring" => Ok(Topology::Ring),
        "line" => Ok(Topology::Line),
        "star" => Ok(Topology::Star),
        _ => {
            let r = s
                .strip_prefix("range:")
                .or_else(|| s.strip_prefix("range="))
                .ok_or_else(bad)?;
            let r: f64 = r.parse().map_err(|_| bad())?;
            if r.is_finite() && r > 0.0 {
                Ok(Topology::Range(r))
            } else {
                Err(format!(
                    "{s:?}: the range must be a finite number of metres > 0"
                ))
            }
        }
    }
}

/// A generated scenario.
#[derive(Debug, Clone)]
pub struct Generated {
    /// The file's text (header comments, then TOML).
    pub text: String,
    /// `text` loaded back through the scenario validation.
    pub scenario: Scenario,
    /// The city as drawn, before any task was dropped.
    pub city: City,
    /// `None` when the check was off.
    pub reach: Option<Reachability>,
    /// One line per dropped task (also in the header).
    pub notes: Vec<String>,
}

/// Draws the city for `cfg`, checks it and returns the file's text.
/// `command` is recorded in the header (the exact command line used).
pub fn generate(cfg: &GenConfig, command: &str) -> Result<Generated> {
    cfg.validate()?;
    finish(cfg, command, city::draw(cfg)?)
}

/// The second half of [`generate`]: validates `city` (as drawn by [`draw`],
/// or edited after), checks reachability when `cfg.check`, drops the tasks
/// no agent reaches and writes the text.
pub fn finish(cfg: &GenConfig, command: &str, city: City) -> Result<Generated> {
    let draft = to_toml(&city.file, &[])?;
    let sc = Scenario::from_toml(&draft, "<generated>")?;
    let mut file = city.file.clone();
    let mut notes = Vec::new();
    let reach = if cfg.check {
        let r = reach::check(&sc, cfg.threads)?;
        for d in r.dropped() {
            notes.push(format!(
                "dropped task {:?}: no agent reaches it from its start ({} legs solved, none feasible)",
                d.task, d.solves
            ));
        }
        for t in r.tasks.iter().filter(|t| t.rejected > 0) {
            notes.push(format!(
                "task {:?}: the verifier rejected {} solved legs to it (a planner bug; those agents were not counted)",
                t.task, t.rejected
            ));
        }
        let keep: std::collections::BTreeSet<&str> = r
            .tasks
            .iter()
            .filter(|t| t.reached_by.is_some())
            .map(|t| t.task.as_str())
            .collect();
        file.tasks.retain(|t| keep.contains(t.name.as_str()));
        Some(r)
    } else {
        None
    };
    let header = header(cfg, command, &city, &file, reach.as_ref(), &notes);
    let text = to_toml(&file, &header)?;
    let scenario = Scenario::from_toml(&text, "<generated>")?;
    Ok(Generated {
        text,
        scenario,
        city,
        reach,
        notes,
    })
}

fn span(xs: impl Iterator<Item = f64>) -> (f64, f64) {
    xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
        (lo.min(x), hi.max(x))
    })
}

fn header(
    cfg: &GenConfig,
    command: &str,
    city: &City,
    file: &ScenarioFile,
    reach: Option<&Reachability>,
    notes: &[String],
) -> Vec<String> {
    let count = |f: &dyn Fn(&BlockUse) -> bool| city.blocks.iter().filter(|b| f(b)).count();
    let buildings = count(&|b| matches!(b, BlockUse::Building(_)));
    let parks = count(&|b| matches!(b, BlockUse::Park));
    let nofly = count(&|b| matches!(b, BlockUse::NoFly));
    let (hlo, hhi) = span(city.blocks.iter().filter_map(|b| match b {
        BlockUse::Building(h) => Some(*h),
        _ => None,
    }));
    let kinds = |k: TaskKind| city.kinds.iter().filter(|x| **x == k).count();
    let (slo, shi) = span(file.agents.iter().filter_map(|a| a.max_speed));
    let (rlo, rhi) = span(file.agents.iter().filter_map(|a| a.radius));
    let (clo, chi) = span(
        file.agents
            .iter()
            .filter_map(|a| a.capacity.map(|c| c as f64)),
    );
    let csum: i64 = file.agents.iter().filter_map(|a| a.capacity).sum();
    let heights = if buildings > 0 {
        format!(" ({hlo}-{hhi} m)")
    } else {
        String::new()
    };
    // Said only when asked for, so default files keep their header.
    let mut vehicles = Vec::new();
    if let Some([l, w, h]) = cfg.vehicle_size {
        vehicles.push(format!("{l} x {w} x {h} m"));
    }
    match cfg.vehicle_lifetime {
        VehicleLifetime::Pass => {}
        VehicleLifetime::Full => vehicles.push("present for the whole horizon".into()),
        VehicleLifetime::Seconds(a, b) => vehicles.push(format!("present for {a}-{b} s")),
    }
    let vehicles = if vehicles.is_empty() {
        String::new()
    } else {
        format!(" ({})", vehicles.join(", "))
    };
    let mut h = vec![
        "Generated by cbba-scenario (crate scengen); this command makes this file again:".into(),
        format!("  {command}"),
        format!(
            "City: {} x {} grid of {} blocks of {} m, streets {} m wide; buildings: {buildings}{heights}, \
             parks: {parks}, no-fly blocks: {nofly}, street vehicles (moving obstacles): {}{vehicles}.",
            city.cols,
            city.rows,
            cfg.blocks,
            city.block,
            city.street,
            file.world.moving_obstacles.len()
        ),
        format!(
            "Agents: {}, speeds {slo}-{shi} m/s, radii {rlo}-{rhi} m, capacities {clo}-{chi} (sum {csum}).",
            file.agents.len()
        ),
        format!(
            "Tasks drawn: {} rooftop, {} street, {} vehicle rendezvous (moving, windowed); rewards exceed any leg cost within the horizon.",
            kinds(TaskKind::Rooftop),
            kinds(TaskKind::Street),
            kinds(TaskKind::Vehicle)
        ),
    ];
    match reach {
        Some(r) => h.push(format!(
            "Reachability: checked with the ST-GCS planner (a verified leg from an agent's start at t = 0, \
             cheapest agents first): {} of {} tasks reached, {} legs solved.",
            r.tasks.len() - r.dropped().len(),
            r.tasks.len(),
            r.solves()
        )),
        None => {
            h.push("Reachability: NOT checked (--no-check): some tasks may be unreachable.".into())
        }
    }
    h.extend(notes.iter().map(|n| format!("Note: {n}")));
    h
}

/// Quotes `args` for a POSIX shell where needed (for the header).
pub fn shell_line<S: AsRef<str>>(args: &[S]) -> String {
    args.iter()
        .map(|a| {
            let a = a.as_ref();
            let plain = !a.is_empty()
                && a.chars()
                    .all(|c| c.is_ascii_alphanumeric() || "_-./:=,+@%".contains(c));
            if plain {
                a.to_string()
            } else {
                format!("'{}'", a.replace('\'', r"'\''"))
            }
        })
        .collect::<Vec<_>>()
        .join(" ")
}
