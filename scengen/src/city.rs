//! The city layout and its seeded random draw (no planner, no I/O).
//!
//! Layout: `blocks` square blocks of [`BLOCK`] m in rows of ⌈√blocks⌉,
//! separated by (and surrounded with) streets [`STREET`] m wide (with
//! `--city-size`, both scaled so the world is that wide). A short last
//! row leaves open ground. Each block is a building (one box over the whole
//! block, height one of [`HEIGHTS`]), a park (empty) or a no-fly block (a box
//! from the ground to the top of the world). Everything lies on the block and
//! street grid, so the decomposition has few distinct coordinates.
//!
//! Every random choice uses its own ChaCha8 stream of the seed (city, agents,
//! traffic, tasks), so e.g. asking for more tasks keeps the same city,
//! agents and traffic.

use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use scenario::{
    AgentDefaults, AgentSpec, Comms, Mission, MovingObstacle, ObstacleKind, PlannerSection,
    ScenarioFile, StaticObstacle, Task, Topology, World,
};

use crate::{Error, GenConfig, Result, VehicleLifetime};

/// Side of a block (m).
pub const BLOCK: f64 = 40.0;
/// Width of a street, kerb to kerb (m).
pub const STREET: f64 = 20.0;
/// Building heights (m); few levels keep the decomposition small.
pub const HEIGHTS: [f64; 4] = [20.0, 30.0, 40.0, 50.0];
/// Free air above the tallest building (m): the world's top is 70 m.
pub const AIR_ABOVE: f64 = 20.0;
/// Agent speeds drawn from (m/s).
pub const SPEEDS: [f64; 4] = [8.0, 10.0, 12.0, 15.0];
/// Agent radii drawn from (m).
pub const RADII: [f64; 3] = [0.5, 0.75, 1.0];
/// Street vehicles (moving obstacles) are at most this tall (m); with the
/// largest radius their inflated top stays below every agent start and
/// every moving task. Taller vehicles (`--vehicle-size`) lift both by the
/// difference.
pub const TRAFFIC_MAX_HEIGHT: f64 = 5.0;
/// Length and width of a street vehicle (m) unless `--vehicle-size` is
/// given; its height is then drawn from 3 m to [`TRAFFIC_MAX_HEIGHT`].
pub const VEHICLE_LENGTH: f64 = 10.0;
/// See [`VEHICLE_LENGTH`].
pub const VEHICLE_WIDTH: f64 = 3.0;
/// A street vehicle keeps this far from the world's ends (m).
pub(crate) const TRAFFIC_MARGIN: f64 = 1.0;

/// What a task is, for the header and the tests.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TaskKind {
    /// Above a building roof.
    Rooftop,
    /// A static point in a street.
    Street,
    /// A rendezvous with a vehicle driving along a street (moving, windowed).
    Vehicle,
}

/// What one block holds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BlockUse {
    /// A building over the whole block, this tall (m).
    Building(f64),
    /// Open ground: nothing on it.
    Park,
    /// A no-fly column from the ground to the top of the world.
    NoFly,
}

/// A generated city before the reachability check.
#[derive(Debug, Clone)]
pub struct City {
    /// The scenario exactly as it will be written (before dropping tasks).
    pub file: ScenarioFile,
    /// Kind of each task, in file order.
    pub kinds: Vec<TaskKind>,
    /// Block columns of the grid (blocks in a row).
    pub cols: usize,
    /// Block rows of the grid (the last may be short).
    pub rows: usize,
    /// Use of each block, row-major.
    pub blocks: Vec<BlockUse>,
    /// Side of a block (m): [`BLOCK`] unless `--city-size` scales it.
    pub block: f64,
    /// Width of a street (m): [`STREET`] unless `--city-size` scales it.
    pub street: f64,
}

/// Rounds to 1 mm so files print short, exact-looking numbers.
fn mm(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}

/// Rounds to 0.1.
fn r1(x: f64) -> f64 {
    (x * 10.0).round() / 10.0
}

fn stream(seed: u64, k: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(k);
    r
}

/// A street centre line: `vertical` streets run along y at x = `at`.
#[derive(Debug, Clone, Copy)]
struct Street {
    /// Runs along y (else along x).
    vertical: bool,
    /// Its centre line's x (vertical) or y coordinate.
    at: f64,
}

/// The block grid's shape.
pub(crate) struct Grid {
    /// Blocks per row.
    cols: usize,
    /// Rows of blocks.
    rows: usize,
    /// Side of a block (m), kept to twice the street width when scaled.
    block: f64,
    /// Width of a street (m).
    pub(crate) street: f64,
    /// World extent in x and y (m).
    pub(crate) size: [f64; 2],
}

impl Grid {
    /// The grid of `cfg.blocks` blocks; with `cfg.city_size` the street
    /// width is that width over 3 ⌈√blocks⌉ + 1, to the mm, and a block
    /// twice it (the default 40 m blocks and 20 m streets, scaled).
    pub(crate) fn new(cfg: &GenConfig) -> Grid {
        let cols = (cfg.blocks as f64).sqrt().ceil() as usize;
        let rows = cfg.blocks.div_ceil(cols);
        let (block, street) = match cfg.city_size {
            None => (BLOCK, STREET),
            Some(w) => {
                let u = mm(w / (3 * cols + 1) as f64);
                (2.0 * u, u)
            }
        };
        let pitch = block + street;
        Grid {
            cols,
            rows,
            block,
            street,
            size: [cols as f64 * pitch + street, rows as f64 * pitch + street],
        }
    }

    /// Footprint (x0, y0, x1, y1) of block `i` (row-major).
    fn block(&self, i: usize) -> [f64; 4] {
        let (r, c) = (i / self.cols, i % self.cols);
        let pitch = self.block + self.street;
        let x0 = self.street + c as f64 * pitch;
        let y0 = self.street + r as f64 * pitch;
        [x0, y0, x0 + self.block, y0 + self.block]
    }

    fn streets(&self) -> Vec<Street> {
        let pitch = self.block + self.street;
        let mut s: Vec<Street> = (0..=self.cols)
            .map(|k| Street {
                vertical: true,
                at: k as f64 * pitch + self.street / 2.0,
            })
            .collect();
        s.extend((0..=self.rows).map(|k| Street {
            vertical: false,
            at: k as f64 * pitch + self.street / 2.0,
        }));
        s
    }

    /// Length of a street (the world's extent along it).
    fn length(&self, s: Street) -> f64 {
        if s.vertical {
            self.size[1]
        } else {
            self.size[0]
        }
    }

    /// The point `along` the street, `across` metres from its centre line.
    fn point(&self, s: Street, along: f64, across: f64, z: f64) -> [f64; 3] {
        if s.vertical {
            [s.at + across, along, z]
        } else {
            [along, s.at + across, z]
        }
    }
}

/// Lane offset from the centre line for travel in direction `dir` (±1):
/// right-hand traffic, lanes at a quarter of the street width.
fn lane(grid: &Grid, s: Street, dir: f64) -> f64 {
    if s.vertical {
        dir * grid.street / 4.0
    } else {
        -dir * grid.street / 4.0
    }
}

/// How far agent starts and vehicle tasks are raised above their default
/// heights so they stay clear of vehicles taller than [`TRAFFIC_MAX_HEIGHT`].
fn lift(cfg: &GenConfig) -> f64 {
    cfg.vehicle_size
        .map_or(0.0, |[_, _, h]| (h - TRAFFIC_MAX_HEIGHT).max(0.0))
}

/// Unit vector along the street in direction `dir`.
fn along_unit(s: Street, dir: f64) -> [f64; 3] {
    if s.vertical {
        [0.0, dir, 0.0]
    } else {
        [dir, 0.0, 0.0]
    }
}

/// Draws the city for `cfg` (which must have passed `validate`): blocks
/// of [`BLOCK`] m in rows of ⌈√blocks⌉ with [`STREET`] m streets between and
/// around them (scaled by `city_size`); each block a building (height from [`HEIGHTS`]), a park
/// (1 in 6) or a no-fly column (1 in 12, at least one from 4 blocks); agents
/// on streets at 8-14 m with speeds from [`SPEEDS`], radii from [`RADII`] and
/// capacities around tasks / agents (summing to 1.2 x tasks or more); street
/// vehicles in their lane over one pass of the street (or the lifetime
/// `vehicle_lifetime` asks for); 40 % rooftop, 25 %
/// vehicle and the rest street tasks. Horizon: the fullest bundle of
/// half-diagonal legs at the slowest speed, in tens of seconds (60..600),
/// unless `cfg.horizon` sets it.
///
/// With a range topology every start after the first is drawn within the
/// range of an earlier one, so the agents' graph is connected (CBBA cannot
/// agree across a split); a range too short for that is an error naming
/// `--topology`.
pub fn draw(cfg: &GenConfig) -> Result<City> {
    let grid = Grid::new(cfg);
    let top = HEIGHTS[HEIGHTS.len() - 1] + AIR_ABOVE;
    let (blocks, obstacles) = draw_blocks(cfg, &grid, top);
    let (agents, cap_base) = draw_agents(cfg, &grid)?;
    let cap_max = agents.iter().filter_map(|a| a.capacity).max().unwrap_or(1) as f64;
    let v_min = agents
        .iter()
        .filter_map(|a| a.max_speed)
        .fold(f64::INFINITY, f64::min);
    // Long enough for the fullest bundle of half-diagonal legs at the
    // slowest speed, in whole tens of seconds.
    let diag = grid.size[0].hypot(grid.size[1]);
    let drawn = ((0.5 * (cap_max + 1.0) * diag / v_min / 10.0).ceil() * 10.0).clamp(60.0, 600.0);
    let horizon = cfg.horizon.unwrap_or(drawn);
    let moving_obstacles = draw_traffic(cfg, &grid, horizon);
    let (tasks, kinds) = draw_tasks(cfg, &grid, &blocks, horizon);
    let name = cfg
        .name
        .clone()
        .unwrap_or_else(|| format!("city-{}x{}-s{}", cfg.agents, cfg.tasks, cfg.seed));
    let file = ScenarioFile {
        mission: Mission {
            name,
            horizon,
            seed: cfg.seed,
        },
        world: World {
            min: [0.0, 0.0, 0.0],
            max: [grid.size[0], grid.size[1], top],
            obstacles,
            moving_obstacles,
        },
        agent_defaults: AgentDefaults {
            max_speed: SPEEDS[1],
            capacity: cap_base,
            radius: RADII[0],
        },
        agents,
        tasks,
        planner: PlannerSection::default(),
        comms: Comms {
            topology: cfg.topology.clone(),
            base_port: cfg.base_port,
            ..Comms::default()
        },
        netem: None,
    };
    Ok(City {
        file,
        kinds,
        cols: grid.cols,
        rows: grid.rows,
        blocks,
        block: grid.block,
        street: grid.street,
    })
}

/// Which blocks are parks and no-fly columns, the heights of the rest,
/// and their boxes (stream 1).
fn draw_blocks(cfg: &GenConfig, grid: &Grid, top: f64) -> (Vec<BlockUse>, Vec<StaticObstacle>) {
    let mut rng = stream(cfg.seed, 1);
    let n = cfg.blocks;
    let n_nofly = if n >= 4 { (n / 12).max(1) } else { 0 };
    let n_park = n / 6;
    let mut order: Vec<usize> = (0..n).collect();
    order.shuffle(&mut rng);
    let mut blocks: Vec<BlockUse> = (0..n)
        .map(|_| BlockUse::Building(HEIGHTS[rng.gen_range(0..HEIGHTS.len())]))
        .collect();
    for &i in &order[..n_park] {
        blocks[i] = BlockUse::Park;
    }
    for &i in &order[n_park..n_park + n_nofly] {
        blocks[i] = BlockUse::NoFly;
    }
    let mut obstacles = Vec::new();
    for (i, b) in blocks.iter().enumerate() {
        let f = grid.block(i);
        let (r, c) = (i / grid.cols, i % grid.cols);
        match *b {
            BlockUse::Building(h) => obstacles.push(StaticObstacle {
                name: format!("building-r{r}c{c}"),
                kind: ObstacleKind::Building,
                min: [f[0], f[1], 0.0],
                max: [f[2], f[3], h],
            }),
            BlockUse::NoFly => obstacles.push(StaticObstacle {
                name: format!("no-fly-r{r}c{c}"),
                kind: ObstacleKind::NoFly,
                min: [f[0], f[1], 0.0],
                max: [f[2], f[3], top],
            }),
            BlockUse::Park => {}
        }
    }
    (blocks, obstacles)
}

/// A random point in a random street, `z` drawn by the caller's range in
/// half metres, at least 2 m from the kerbs and the world's ends.
fn street_point(rng: &mut ChaCha8Rng, grid: &Grid, half_metres: (i32, i32)) -> [f64; 3] {
    let streets = grid.streets();
    let s = streets[rng.gen_range(0..streets.len())];
    let len = grid.length(s);
    let along = r1(rng.gen_range(2.0..len - 2.0));
    let half = grid.street / 2.0 - 2.0;
    let across = r1(rng.gen_range(-half..half));
    let z = (rng.gen_range(half_metres.0..=half_metres.1) as f64) / 2.0;
    grid.point(s, along, across, z)
}

/// Tries for one agent's start (a street point 5 m from the others and,
/// with a range topology, within range of one of them).
const START_TRIES: usize = 1000;
/// Tries when the range must also be met: a short range leaves few points.
const RANGE_TRIES: usize = 100_000;

/// Agents (speed, radius, start: stream 2; capacity: stream 5, so the team
/// stays put when only the task count changes) and the default capacity.
fn draw_agents(cfg: &GenConfig, grid: &Grid) -> Result<(Vec<AgentSpec>, i64)> {
    let mut rng = stream(cfg.seed, 2);
    let lift = lift(cfg);
    let start_point = |rng: &mut ChaCha8Rng| {
        let mut p = street_point(rng, grid, (16, 28));
        p[2] += lift;
        p
    };
    let mut agents: Vec<AgentSpec> = Vec::with_capacity(cfg.agents);
    let range = match cfg.topology {
        Topology::Range(r) => Some(r),
        _ => None,
    };
    for i in 0..cfg.agents {
        let speed = SPEEDS[rng.gen_range(0..SPEEDS.len())];
        let radius = RADII[rng.gen_range(0..RADII.len())];
        // A street point at 8-14 m (plus the lift above tall vehicles), at
        // least 5 m from the other starts (a bounded number of tries; the
        // streets have room for thousands) and, with a range topology,
        // within range of an earlier start.
        let d2 = |p: &[f64; 3], q: &[f64; 3]| (0..3).map(|k| (p[k] - q[k]).powi(2)).sum::<f64>();
        let apart = |p: &[f64; 3]| agents.iter().all(|a| d2(p, &a.start) >= 25.0);
        let linked = |p: &[f64; 3]| {
            range.is_none_or(|r| i == 0 || agents.iter().any(|a| d2(p, &a.start) <= r * r))
        };
        let mut p = start_point(&mut rng);
        let tries = if range.is_some() {
            RANGE_TRIES
        } else {
            START_TRIES
        };
        let mut found = false;
        for _ in 0..tries {
            if apart(&p) && linked(&p) {
                found = true;
                break;
            }
            p = start_point(&mut rng);
        }
        if let (false, Some(r)) = (found, range) {
            return Err(Error::Config {
                flag: "--topology",
                value: format!("range:{r}"),
                message: format!(
                    "no street start for agent {i} within {r} m of the others (and 5 m from them) in {tries} draws: \
                     the agents' graph would be split and CBBA could not agree; use a longer range"
                ),
            });
        }
        agents.push(AgentSpec {
            name: format!("uav-{i:02}"),
            start: p,
            max_speed: Some(speed),
            capacity: None,
            radius: Some(radius),
        });
    }
    let mut rng = stream(cfg.seed, 5);
    let cap_base = cfg.tasks.div_ceil(cfg.agents).max(1) as i64;
    let lo = if cap_base >= 2 { -1 } else { 0 };
    let mut caps: Vec<i64> = (0..cfg.agents)
        .map(|_| cap_base + rng.gen_range(lo..=1))
        .collect();
    // Top up the smallest capacities until the team can hold every task
    // with 20 % to spare, so a few full or slow bundles strand no task.
    let room = (cfg.tasks as i64 * 6 + 4) / 5;
    while caps.iter().sum::<i64>() < room {
        let (i, _) = caps
            .iter()
            .enumerate()
            .min_by_key(|(i, c)| (**c, *i))
            .expect("at least one agent");
        caps[i] += 1;
    }
    for (a, c) in agents.iter_mut().zip(caps) {
        a.capacity = Some(c);
    }
    Ok((agents, cap_base))
}

/// Street traffic: boxes driving one pass of a street in their lane, inside
/// the world for their whole lifetime (stream 3). Each vehicle draws the
/// same numbers whatever the count, so more vehicles keep the first ones.
fn draw_traffic(cfg: &GenConfig, grid: &Grid, horizon: f64) -> Vec<MovingObstacle> {
    let mut rng = stream(cfg.seed, 3);
    let streets = grid.streets();
    let margin = TRAFFIC_MARGIN;
    let (len_box, width) = cfg
        .vehicle_size
        .map_or((VEHICLE_LENGTH, VEHICLE_WIDTH), |[l, w, _]| (l, w));
    let mut moving_obstacles = Vec::with_capacity(cfg.moving_obstacles);
    for k in 0..cfg.moving_obstacles {
        let s = streets[rng.gen_range(0..streets.len())];
        let dir = if rng.gen_bool(0.5) { 1.0 } else { -1.0 };
        let height = rng.gen_range(3..=TRAFFIC_MAX_HEIGHT as i32) as f64;
        let height = cfg.vehicle_size.map_or(height, |[_, _, h]| h);
        let speed = (rng.gen_range(12..=24) as f64) / 2.0;
        let l = grid.length(s);
        let run = l - 2.0 * margin - len_box;
        // Slower than drawn where the lifetime asks for more time on the
        // street than one pass at that speed takes (to the mm/s, so the
        // box never overruns the street).
        let slow = |life: f64| speed.min((run / life * 1000.0).floor() / 1000.0);
        let (speed, start, end) = match cfg.vehicle_lifetime {
            VehicleLifetime::Pass => {
                let start = rng.gen_range(0..=(horizon / 2.0) as i32) as f64;
                let end = (start + run / speed).min(horizon);
                (speed, start, (end * 10.0).floor() / 10.0)
            }
            VehicleLifetime::Full => (slow(horizon), 0.0, horizon),
            VehicleLifetime::Seconds(lo, hi) => {
                let life = r1(rng.gen_range(lo..=hi)).clamp(0.1, horizon);
                let start = rng.gen_range(0..=(horizon - life).floor() as i32) as f64;
                (slow(life), start, r1(start + life).min(horizon))
            }
        };
        // Box corner (lowest along-coordinate) when it appears.
        let a0 = if dir > 0.0 {
            margin
        } else {
            l - margin - len_box
        };
        let off = lane(grid, s, dir);
        let lo_s = grid.point(s, a0, off - width / 2.0, 0.0);
        let hi_s = grid.point(s, a0 + len_box, off + width / 2.0, height);
        let (lo_s, hi_s) = (
            [lo_s[0].min(hi_s[0]), lo_s[1].min(hi_s[1]), 0.0],
            [lo_s[0].max(hi_s[0]), lo_s[1].max(hi_s[1]), height],
        );
        let u = along_unit(s, dir);
        let v = [u[0] * speed, u[1] * speed, 0.0];
        moving_obstacles.push(MovingObstacle {
            name: format!("traffic-{}", k + 1),
            min: [0, 1, 2].map(|i| mm(lo_s[i] - v[i] * start)),
            max: [0, 1, 2].map(|i| mm(hi_s[i] - v[i] * start)),
            velocity: v,
            start,
            end: Some(end),
        });
    }
    moving_obstacles
}

/// Rooftop, street and vehicle-rendezvous tasks with their kinds (stream 4).
fn draw_tasks(
    cfg: &GenConfig,
    grid: &Grid,
    blocks: &[BlockUse],
    horizon: f64,
) -> (Vec<Task>, Vec<TaskKind>) {
    let mut rng = stream(cfg.seed, 4);
    let streets = grid.streets();
    // Any feasible path costs less than this (time <= horizon, plus the
    // distance and smoothness terms), so every reachable task is worth a bid.
    let reward_base = (2.0 * horizon / 10.0).ceil() * 10.0;
    let roofs: Vec<(usize, f64)> = blocks
        .iter()
        .enumerate()
        .filter_map(|(i, b)| match b {
            BlockUse::Building(h) => Some((i, *h)),
            _ => None,
        })
        .collect();
    let m = cfg.tasks;
    let n_vehicle = (m as f64 * 0.25).round() as usize;
    let n_roof = if roofs.is_empty() {
        0
    } else {
        ((m as f64 * 0.4).round() as usize).min(m - n_vehicle)
    };
    let n_street = m - n_vehicle - n_roof;
    let mut tasks = Vec::with_capacity(m);
    let mut kinds = Vec::with_capacity(m);
    let reward = |rng: &mut ChaCha8Rng| reward_base + 10.0 * rng.gen_range(0..=5) as f64;
    // A static task gets an arrival window 30 % of the time.
    let window = |rng: &mut ChaCha8Rng| -> Option<[f64; 2]> {
        if rng.gen_bool(0.3) {
            let a = rng.gen_range(0..=(horizon / 2.0) as i32) as f64;
            let w = rng.gen_range((0.3 * horizon) as i32..=(0.5 * horizon) as i32) as f64;
            Some([a, (a + w).min(horizon)])
        } else {
            None
        }
    };
    for k in 0..n_roof {
        let (b, h) = roofs[rng.gen_range(0..roofs.len())];
        let f = grid.block(b);
        let inset = 4.0;
        let x = r1(rng.gen_range(f[0] + inset..f[2] - inset));
        let y = r1(rng.gen_range(f[1] + inset..f[3] - inset));
        let z = h + (rng.gen_range(4..=10) as f64) / 2.0;
        tasks.push(Task {
            name: format!("roof-{}", k + 1),
            position: [x, y, z],
            velocity: [0.0; 3],
            window: window(&mut rng),
            reward: reward(&mut rng),
            // A short delivery on the roof; no traffic up there.
            duration: 2.0,
        });
        kinds.push(TaskKind::Rooftop);
    }
    for k in 0..n_street {
        tasks.push(Task {
            name: format!("street-{}", k + 1),
            position: street_point(&mut rng, grid, (4, 24)),
            velocity: [0.0; 3],
            window: window(&mut rng),
            reward: reward(&mut rng),
            duration: 0.0,
        });
        kinds.push(TaskKind::Street);
    }
    for k in 0..n_vehicle {
        let s = streets[rng.gen_range(0..streets.len())];
        let dir = if rng.gen_bool(0.5) { 1.0 } else { -1.0 };
        let l = grid.length(s);
        // On short streets (tiny cities) slow enough for a 10 s window.
        let speed = ((rng.gen_range(8..=18) as f64) / 2.0)
            .min(((l - 4.0) / 10.0 * 1000.0).floor() / 1000.0);
        // Above the vehicle's roof, above any inflated traffic box.
        let z = (rng.gen_range(14..=18) as f64) / 2.0 + lift(cfg);
        let t_a = rng.gen_range(0..=(0.4 * horizon) as i32) as f64;
        let t_b = ((t_a + (l - 4.0) / speed).min(horizon) * 10.0).floor() / 10.0;
        let a0 = if dir > 0.0 { 2.0 } else { l - 2.0 };
        let p_a = grid.point(s, a0, lane(grid, s, dir), z);
        let u = along_unit(s, dir);
        let v = [u[0] * speed, u[1] * speed, 0.0];
        tasks.push(Task {
            name: format!("vehicle-{}", k + 1),
            position: [0, 1, 2].map(|i| mm(p_a[i] - v[i] * t_a)),
            velocity: v,
            window: Some([t_a, t_b]),
            reward: reward(&mut rng),
            duration: 0.0,
        });
        kinds.push(TaskKind::Vehicle);
    }
    (tasks, kinds)
}
