//! The generator's promises, on many seeds and sizes: every file loads
//! through the scenario validation and round-trips, the city keeps its
//! geometric promises, output is deterministic, and the planner's
//! reachability check keeps reachable tasks and drops the others with a note.

use scenario::{ObstacleKind, Scenario, StaticObstacle, Task, Topology};
use scengen::{
    draw, finish, generate, BlockUse, GenConfig, TaskKind, VehicleLifetime, BLOCK, RADII,
};

fn cfg(agents: usize, tasks: usize, seed: u64, blocks: usize, moving: usize) -> GenConfig {
    GenConfig {
        agents,
        tasks,
        seed,
        blocks,
        moving_obstacles: moving,
        check: false,
        ..GenConfig::default()
    }
}

const SIZES: [(usize, usize, usize, usize); 9] = [
    (1, 1, 1, 0),
    (2, 3, 2, 1),
    (3, 7, 9, 2),
    (5, 12, 16, 3),
    (4, 10, 31, 6),
    (10, 30, 30, 4),
    (20, 60, 36, 4),
    (7, 40, 5, 10),
    (30, 20, 64, 12),
];

/// Whether boxes (lo, hi) and o overlap with positive volume after
/// inflating o by r.
fn overlaps(lo: &[f64; 3], hi: &[f64; 3], o: &StaticObstacle, r: f64) -> bool {
    (0..3).all(|k| lo[k] < o.max[k] + r && hi[k] > o.min[k] - r)
}

fn inside_world(sc: &Scenario, p: &[f64; 3]) -> bool {
    (0..3).all(|k| p[k] >= sc.world.min[k] - 1e-9 && p[k] <= sc.world.max[k] + 1e-9)
}

/// Everything a generated scenario promises beyond loading.
fn check_promises(c: &GenConfig, g: &scengen::Generated) {
    let sc = &g.scenario;
    let f = &g.city.file;
    let r_max = RADII.iter().cloned().fold(0.0, f64::max);
    assert_eq!(sc.agents.len(), c.agents);
    assert_eq!(sc.tasks.len(), c.tasks, "no-check runs drop nothing");
    assert_eq!(sc.world.moving_obstacles.len(), c.moving_obstacles);
    assert_eq!(sc.comms.base_port, c.base_port);
    assert_eq!(sc.comms.topology, c.topology);
    assert_eq!(sc.mission.seed, c.seed);
    assert_eq!(g.city.blocks.len(), c.blocks);
    assert_eq!(g.city.kinds.len(), c.tasks);
    // Whatever the topology, every agent hears every other one, maybe
    // through others: CBBA cannot agree across a split.
    let mut heard = vec![false; sc.agents.len()];
    let mut todo = vec![0];
    heard[0] = true;
    while let Some(a) = todo.pop() {
        for b in sc.neighbours(a) {
            if !std::mem::replace(&mut heard[b], true) {
                todo.push(b);
            }
        }
    }
    assert!(
        heard.iter().all(|&h| h),
        "{:?}: the agents' graph is split",
        c.topology
    );

    // Round trip: the loaded file is the model that was written.
    assert_eq!(sc.world.obstacles, f.world.obstacles);
    for (m, o) in sc
        .world
        .moving_obstacles
        .iter()
        .zip(&f.world.moving_obstacles)
    {
        assert_eq!(m, o, "moving obstacles carry an explicit end");
    }
    for (a, s) in sc.agents.iter().zip(&f.agents) {
        assert_eq!(a.name, s.name);
        assert_eq!(a.start, s.start);
        assert_eq!(Some(a.max_speed), s.max_speed);
        assert_eq!(Some(a.capacity as i64), s.capacity);
        assert_eq!(Some(a.radius), s.radius);
    }
    for (t, s) in sc.tasks.iter().zip(&f.tasks) {
        let mut s = s.clone();
        s.window = Some(s.window.unwrap_or([0.0, sc.mission.horizon]));
        assert_eq!(*t, s);
    }

    // Capacity to spare: the team can hold every task, with 20 % room.
    let cap: usize = sc.agents.iter().map(|a| a.capacity).sum();
    assert!(
        5 * cap >= 6 * c.tasks,
        "capacity {cap} for {} tasks",
        c.tasks
    );

    // Blocks: no-fly blocks are full-height columns, buildings end below
    // the top, parks hold nothing.
    let buildings = sc
        .world
        .obstacles
        .iter()
        .filter(|o| o.kind == ObstacleKind::Building)
        .count();
    let n_b = g
        .city
        .blocks
        .iter()
        .filter(|b| matches!(b, BlockUse::Building(_)))
        .count();
    assert_eq!(buildings, n_b);
    assert!(c.city_size.is_some() || g.city.block == BLOCK);
    for o in &sc.world.obstacles {
        assert!((o.max[0] - o.min[0] - g.city.block).abs() < 1e-9);
        match o.kind {
            ObstacleKind::NoFly => assert_eq!(o.max[2], sc.world.max[2]),
            ObstacleKind::Building => assert!(o.max[2] + 2.0 * r_max < sc.world.max[2]),
        }
    }

    // Street traffic: inside the world and clear of every static box
    // (inflated by the largest radius) over its whole lifetime, and below
    // every agent start.
    for m in &sc.world.moving_obstacles {
        let end = m.end.expect("resolved");
        assert!(m.start >= 0.0 && end <= sc.mission.horizon && m.start <= end);
        let (a0, a1) = m.box_at(m.start).unwrap();
        let (b0, b1) = m.box_at(end).unwrap();
        let lo = [0, 1, 2].map(|k| a0[k].min(b0[k]));
        let hi = [0, 1, 2].map(|k| a1[k].max(b1[k]));
        assert!(inside_world(sc, &lo) && inside_world(sc, &hi), "{}", m.name);
        for o in &sc.world.obstacles {
            assert!(!overlaps(&lo, &hi, o, 0.0), "{} sweeps {}", m.name, o.name);
        }
        for a in &sc.agents {
            assert!(hi[2] + a.radius < a.start[2], "{} under {}", m.name, a.name);
        }
    }

    // Tasks.
    for (t, kind) in sc.tasks.iter().zip(&g.city.kinds) {
        let [w0, w1] = t.window();
        assert!(0.0 <= w0 && w0 <= w1 && w1 <= sc.mission.horizon);
        let (p0, p1) = (t.position_at(w0), t.position_at(w1));
        assert!(inside_world(sc, &p0) && inside_world(sc, &p1), "{}", t.name);
        match kind {
            TaskKind::Rooftop => {
                assert!(!t.is_moving());
                let roof = sc.world.obstacles.iter().any(|o| {
                    o.kind == ObstacleKind::Building
                        && (0..2).all(|k| o.min[k] < t.position[k] && t.position[k] < o.max[k])
                        && t.position[2] > o.max[2] + r_max
                });
                assert!(roof, "{} is not above a roof", t.name);
            }
            TaskKind::Street => assert!(!t.is_moving()),
            TaskKind::Vehicle => {
                assert!(t.is_moving() && w1 - w0 >= 10.0, "{}", t.name);
                // Above the traffic.
                assert!(t.position[2] > scengen::TRAFFIC_MAX_HEIGHT + r_max);
                for m in &sc.world.moving_obstacles {
                    assert!(
                        t.position[2] > m.max[2] + r_max,
                        "{} under {}",
                        t.name,
                        m.name
                    );
                }
            }
        }
        // Clear of every static box inflated by the largest radius over
        // the whole window (a straight segment).
        let lo = [0, 1, 2].map(|k| p0[k].min(p1[k]));
        let hi = [0, 1, 2].map(|k| p0[k].max(p1[k]));
        for o in &sc.world.obstacles {
            assert!(!overlaps(&lo, &hi, o, r_max), "{} meets {}", t.name, o.name);
        }
    }
}

#[test]
fn every_size_and_seed_loads_and_keeps_its_promises() {
    let mut files = 0;
    for (agents, tasks, blocks, moving) in SIZES {
        for seed in 0..12 {
            let c = cfg(agents, tasks, seed, blocks, moving);
            let g = generate(&c, "test").unwrap_or_else(|e| panic!("{c:?}: {e}"));
            check_promises(&c, &g);
            files += 1;
        }
    }
    assert_eq!(files, SIZES.len() * 12);
}

#[test]
fn topologies_and_names_are_written_as_given() {
    for t in [
        Topology::Full,
        Topology::Ring,
        Topology::Line,
        Topology::Star,
        Topology::Range(150.0),
    ] {
        let c = GenConfig {
            topology: t.clone(),
            name: Some("my-city.1".into()),
            base_port: 9100,
            ..cfg(6, 10, 3, 9, 2)
        };
        let g = generate(&c, "test").unwrap();
        assert_eq!(g.scenario.comms.topology, t);
        assert_eq!(g.scenario.mission.name, "my-city.1");
        check_promises(&c, &g);
    }
}

#[test]
fn a_range_topology_keeps_the_team_connected() {
    // 36 blocks span 380 m; at 60 m a start drawn anywhere would mostly be
    // out of everyone's range (seed 205, range 150 m, split before).
    for seed in [0, 1, 2, 205] {
        for range in [60.0, 150.0] {
            let c = GenConfig {
                topology: Topology::Range(range),
                ..cfg(8, 10, seed, 36, 2)
            };
            check_promises(&c, &generate(&c, "test").unwrap());
        }
    }
}

#[test]
fn agents_differ_in_speed_capacity_and_radius() {
    let g = generate(&cfg(10, 30, 1, 30, 4), "test").unwrap();
    let distinct = |f: &dyn Fn(&scenario::Agent) -> f64| {
        let mut v: Vec<f64> = g.scenario.agents.iter().map(f).collect();
        v.sort_by(f64::total_cmp);
        v.dedup();
        v.len()
    };
    assert!(distinct(&|a| a.max_speed) >= 2);
    assert!(distinct(&|a| a.radius) >= 2);
    assert!(distinct(&|a| a.capacity as f64) >= 2);
    let kinds = &g.city.kinds;
    for k in [TaskKind::Rooftop, TaskKind::Street, TaskKind::Vehicle] {
        assert!(kinds.contains(&k), "no {k:?} task");
    }
    assert!(g.city.blocks.contains(&BlockUse::Park));
    assert!(g.city.blocks.contains(&BlockUse::NoFly));
}

#[test]
fn same_arguments_same_bytes_other_seeds_other_cities() {
    let c = cfg(8, 20, 42, 25, 5);
    let a = generate(&c, "cmd").unwrap().text;
    let b = generate(&c, "cmd").unwrap().text;
    assert_eq!(a, b);
    let other = generate(&cfg(8, 20, 43, 25, 5), "cmd").unwrap().text;
    assert_ne!(a, other);
}

#[test]
fn more_tasks_keep_the_same_blocks_and_team() {
    let team = |c: &scengen::City| {
        let a = c.file.agents.iter();
        a.map(|a| (a.start, a.max_speed, a.radius))
            .collect::<Vec<_>>()
    };
    let a = draw(&cfg(5, 10, 7, 16, 3)).unwrap();
    // 10 -> 40 tasks changes the capacities and the horizon, not the team.
    let b = draw(&cfg(5, 40, 7, 16, 3)).unwrap();
    assert_eq!(a.file.world.obstacles, b.file.world.obstacles);
    assert_eq!(team(&a), team(&b));
    assert_ne!(a.file.mission.horizon, b.file.mission.horizon);
    // More agents: the same blocks, the first agents unchanged.
    let c = draw(&cfg(8, 10, 7, 16, 3)).unwrap();
    assert_eq!(a.file.world.obstacles, c.file.world.obstacles);
    assert_eq!(team(&a)[..], team(&c)[..5]);
}

#[test]
fn bad_settings_are_rejected_naming_the_flag() {
    let size = |v: [f64; 3], blocks: usize| GenConfig {
        vehicle_size: Some(v),
        ..cfg(2, 5, 0, blocks, 1)
    };
    let city = |w: f64| GenConfig {
        city_size: Some(w),
        ..cfg(2, 5, 0, 36, 1)
    };
    let cases: [(GenConfig, &str); 16] = [
        (cfg(0, 5, 0, 9, 0), "--agents 0"),
        (cfg(2, 0, 0, 9, 0), "--tasks 0"),
        (cfg(2, 5, 0, 0, 0), "--blocks 0"),
        (cfg(2, 5, 0, 401, 0), "--blocks 401"),
        (cfg(2, 5, 0, 9, 201), "--moving-obstacles 201"),
        (
            GenConfig {
                base_port: 65530,
                ..cfg(10, 5, 0, 9, 0)
            },
            "--base-port 65530",
        ),
        (
            GenConfig {
                name: Some("a b".into()),
                ..cfg(2, 5, 0, 9, 0)
            },
            "--name",
        ),
        // Starts are 5 m apart, so a 4 m range cannot link them.
        (
            GenConfig {
                topology: Topology::Range(4.0),
                ..cfg(3, 5, 0, 9, 0)
            },
            "--topology range:4",
        ),
        (city(100.0), "--city-size 100: must be in 190..=1520 m"),
        (city(f64::NAN), "--city-size NaN"),
        // 12 m wide needs a 24 m street: the default 20 m is too narrow.
        (
            size([15.0, 12.0, 10.0], 36),
            "--vehicle-size 15x12x10: a vehicle 12 m wide does not fit its lane",
        ),
        (
            size([10.0, 3.0, 25.0], 36),
            "--vehicle-size 10x3x25: a vehicle 25 m tall",
        ),
        (
            size([79.0, 3.0, 3.0], 1),
            "--vehicle-size 79x3x3: a vehicle 79 m long",
        ),
        (size([0.0, 3.0, 3.0], 9), "--vehicle-size 0x3x3"),
        (
            GenConfig {
                vehicle_lifetime: VehicleLifetime::Seconds(30.0, 10.0),
                ..cfg(2, 5, 0, 9, 1)
            },
            "--vehicle-lifetime 30..10",
        ),
        (
            GenConfig {
                horizon: Some(5.0),
                ..cfg(2, 5, 0, 9, 1)
            },
            "--horizon 5: must be in 10..=3600 s",
        ),
    ];
    for (c, needle) in cases {
        let e = generate(&c, "t").expect_err(needle).to_string();
        assert!(e.starts_with(needle), "{e:?} lacks {needle:?}");
        assert!(!e.contains('\n'));
    }
}

#[test]
fn the_planner_reaches_every_kept_task_and_threads_do_not_matter() {
    for seed in [1, 2, 3] {
        let c = GenConfig {
            check: true,
            ..cfg(4, 10, seed, 9, 3)
        };
        let g = generate(&c, "t").unwrap();
        let r = g.reach.as_ref().expect("checked");
        assert_eq!(r.tasks.len(), 10);
        assert!(r.solves() >= 10, "at least one solve per task");
        for t in &r.tasks {
            if t.reached_by.is_some() {
                assert!(t.cost.is_finite() && t.cost > 0.0, "{t:?}");
            }
        }
        assert_eq!(g.scenario.tasks.len(), 10 - r.dropped().len());
        // Every solved leg passed the independent verifier.
        assert!(r.tasks.iter().all(|t| t.rejected == 0), "{:?}", r.tasks);
        assert_eq!(g.notes.len(), r.dropped().len());
        let two = generate(&GenConfig { threads: 2, ..c }, "t").unwrap();
        let verdicts = |r: &scengen::Reachability| {
            let v = r.tasks.iter();
            v.map(|t| {
                (
                    t.task.clone(),
                    t.reached_by,
                    t.solves,
                    t.cost.to_bits(),
                    t.rejected,
                )
            })
            .collect::<Vec<_>>()
        };
        assert_eq!(verdicts(two.reach.as_ref().unwrap()), verdicts(r));
        assert_eq!(two.text, g.text);
    }
}

#[test]
fn unreachable_tasks_are_dropped_with_a_note_in_the_header() {
    let c = GenConfig {
        check: true,
        ..cfg(3, 6, 5, 9, 2)
    };
    let mut city = draw(&c).unwrap();
    // A 10 m cell sealed by full-height no-fly walls in the middle of a park.
    let park = city
        .blocks
        .iter()
        .position(|b| *b == BlockUse::Park)
        .expect("9 blocks have a park");
    let (r, col) = (park / city.cols, park % city.cols);
    let (x0, y0) = (
        scengen::STREET + col as f64 * (BLOCK + scengen::STREET) + 15.0,
        scengen::STREET + r as f64 * (BLOCK + scengen::STREET) + 15.0,
    );
    let top = city.file.world.max[2];
    let wall = |name: &str, min: [f64; 3], max: [f64; 3]| StaticObstacle {
        name: name.into(),
        kind: ObstacleKind::NoFly,
        min,
        max,
    };
    city.file.world.obstacles.extend([
        wall("wall-s", [x0 - 2.0, y0 - 2.0, 0.0], [x0 + 12.0, y0, top]),
        wall(
            "wall-n",
            [x0 - 2.0, y0 + 10.0, 0.0],
            [x0 + 12.0, y0 + 12.0, top],
        ),
        wall("wall-w", [x0 - 2.0, y0, 0.0], [x0, y0 + 10.0, top]),
        wall("wall-e", [x0 + 10.0, y0, 0.0], [x0 + 12.0, y0 + 10.0, top]),
    ]);
    let sealed = Task {
        name: "sealed".into(),
        position: [x0 + 5.0, y0 + 5.0, 10.0],
        velocity: [0.0; 3],
        window: None,
        reward: 100.0,
        duration: 0.0,
    };
    // Too far for any agent to make within half a second.
    let too_soon = Task {
        name: "too-soon".into(),
        position: [
            city.file.world.max[0] - 1.0,
            city.file.world.max[1] - 1.0,
            60.0,
        ],
        window: Some([0.0, 0.5]),
        ..sealed.clone()
    };
    city.file.tasks.push(sealed);
    city.file.tasks.push(too_soon);
    city.kinds.extend([TaskKind::Street, TaskKind::Street]);
    let g = finish(&c, "t", city).unwrap();
    let r = g.reach.as_ref().unwrap();
    let dropped: Vec<&str> = r.dropped().iter().map(|t| t.task.as_str()).collect();
    assert!(
        dropped.contains(&"sealed") && dropped.contains(&"too-soon"),
        "{dropped:?}"
    );
    // The sealed cell was tried by the planner for every agent.
    let sealed = r.tasks.iter().find(|t| t.task == "sealed").unwrap();
    assert_eq!(sealed.solves, 3);
    for name in ["sealed", "too-soon"] {
        assert!(g.scenario.task_index(name).is_none());
        assert!(g.notes.iter().any(|n| n.contains(name)));
        let line = format!("# Note: dropped task \"{name}\"");
        assert!(g.text.contains(&line), "header lacks {line:?}");
    }
    assert_eq!(g.scenario.tasks.len(), 6 + 2 - dropped.len());
    assert!(g
        .text
        .contains(&format!("{} of 8 tasks reached", 8 - dropped.len())));
}

/// The heavy-traffic shape of issue 26: big vehicles for the whole horizon
/// on a 570 m city of 36 blocks.
fn heavy(seed: u64, moving: usize) -> GenConfig {
    GenConfig {
        vehicle_size: Some([15.0, 12.0, 10.0]),
        vehicle_lifetime: VehicleLifetime::Full,
        city_size: Some(570.0),
        ..cfg(12, 36, seed, 36, moving)
    }
}

#[test]
fn city_size_scales_blocks_and_streets_to_the_width_asked_for() {
    for seed in 0..4 {
        let c = GenConfig {
            city_size: Some(570.0),
            ..cfg(12, 36, seed, 36, 4)
        };
        let g = generate(&c, "test").unwrap();
        check_promises(&c, &g);
        let w = &g.scenario.world;
        assert_eq!((w.max[0], w.max[1]), (570.0, 570.0));
        assert_eq!((g.city.block, g.city.street), (60.0, 30.0));
        assert!(g.text.contains("36 blocks of 60 m, streets 30 m wide"));
        // The same blocks' uses as the default city of this seed, scaled.
        let d = generate(&cfg(12, 36, seed, 36, 4), "test").unwrap();
        assert_eq!(g.city.blocks, d.city.blocks);
    }
    // A width that is no whole number of mm per street: the nearest mm.
    let c = GenConfig {
        city_size: Some(301.0),
        ..cfg(3, 6, 1, 9, 1)
    };
    let g = generate(&c, "test").unwrap();
    check_promises(&c, &g);
    assert!((g.scenario.world.max[0] - 301.0).abs() < 0.01);
}

#[test]
fn vehicle_size_gives_every_vehicle_that_box_and_lifts_what_flies_above() {
    for seed in 0..4 {
        let c = heavy(seed, 10);
        let g = generate(&c, "test").unwrap();
        check_promises(&c, &g);
        for m in &g.scenario.world.moving_obstacles {
            let d: Vec<f64> = (0..3).map(|k| m.max[k] - m.min[k]).collect();
            let (along, across) = if m.velocity[0] != 0.0 {
                (d[0], d[1])
            } else {
                (d[1], d[0])
            };
            assert!((along - 15.0).abs() < 1e-6, "{}: {d:?}", m.name);
            assert!((across - 12.0).abs() < 1e-6, "{}: {d:?}", m.name);
            assert_eq!((m.min[2], m.max[2]), (0.0, 10.0));
        }
        // Starts at 8-14 m over 5 m traffic become 13-19 m over 10 m traffic.
        for a in &g.scenario.agents {
            assert!((13.0..=19.0).contains(&a.start[2]), "{}", a.name);
        }
        assert!(g
            .text
            .contains("moving obstacles): 10 (15 x 12 x 10 m, present for the whole horizon)."));
    }
}

#[test]
fn a_horizon_given_is_the_mission_horizon_and_the_vehicles_span_it() {
    for (seed, h) in [(0, 150.0), (1, 75.5), (2, 900.0)] {
        let c = GenConfig {
            horizon: Some(h),
            ..heavy(seed, 4)
        };
        let g = generate(&c, "test").unwrap();
        check_promises(&c, &g);
        assert_eq!(g.scenario.mission.horizon, h);
        for m in &g.scenario.world.moving_obstacles {
            assert_eq!((m.start, m.end), (0.0, Some(h)), "{}", m.name);
        }
    }
}

#[test]
fn a_full_lifetime_keeps_every_vehicle_on_its_street_for_the_whole_horizon() {
    for seed in 0..4 {
        let c = GenConfig {
            vehicle_lifetime: VehicleLifetime::Full,
            ..cfg(10, 30, seed, 36, 30)
        };
        let g = generate(&c, "test").unwrap();
        check_promises(&c, &g);
        let h = g.scenario.mission.horizon;
        for m in &g.scenario.world.moving_obstacles {
            assert_eq!((m.start, m.end), (0.0, Some(h)), "{}", m.name);
            assert!(
                m.velocity.iter().any(|v| *v != 0.0),
                "{} stands still",
                m.name
            );
        }
    }
}

#[test]
fn drawn_lifetimes_lie_in_the_range_asked_for() {
    for seed in 0..4 {
        let c = GenConfig {
            vehicle_lifetime: VehicleLifetime::Seconds(20.0, 45.5),
            ..cfg(6, 12, seed, 16, 20)
        };
        let g = generate(&c, "test").unwrap();
        check_promises(&c, &g);
        for m in &g.scenario.world.moving_obstacles {
            let life = m.end.unwrap() - m.start;
            assert!(
                (20.0 - 1e-9..=45.5 + 1e-9).contains(&life),
                "{}: {life}",
                m.name
            );
        }
        assert!(g.text.contains("(present for 20-45.5 s)."));
    }
}

#[test]
fn more_vehicles_keep_the_first_ones() {
    for (a, b) in [(1, 4), (4, 10), (10, 30), (30, 100)] {
        let x = draw(&heavy(26, a)).unwrap().file.world.moving_obstacles;
        let y = draw(&heavy(26, b)).unwrap().file.world.moving_obstacles;
        assert_eq!(x[..], y[..a]);
    }
    let x = draw(&cfg(10, 30, 3, 36, 4)).unwrap().file.world;
    let y = draw(&cfg(10, 30, 3, 36, 12)).unwrap().file.world;
    assert_eq!(x.moving_obstacles[..], y.moving_obstacles[..4]);
}

#[test]
fn default_options_draw_the_same_file_as_before_they_existed() {
    // Spelled out, the defaults are the defaults.
    let c = cfg(10, 30, 9, 30, 4);
    let spelled = GenConfig {
        vehicle_size: None,
        vehicle_lifetime: VehicleLifetime::Pass,
        city_size: None,
        horizon: None,
        ..c.clone()
    };
    assert_eq!(c, spelled);
    let g = generate(&c, "cmd").unwrap();
    assert!(g.text.contains("blocks of 40 m, streets 20 m wide"));
    assert!(g.text.contains("street vehicles (moving obstacles): 4.\n"));
}

#[test]
fn heavy_worlds_are_deterministic_and_reached_by_the_planner() {
    let c = GenConfig {
        check: true,
        vehicle_size: Some([12.0, 8.0, 8.0]),
        vehicle_lifetime: VehicleLifetime::Full,
        city_size: Some(300.0),
        ..cfg(3, 6, 2, 9, 3)
    };
    let g = generate(&c, "t").unwrap();
    let r = g.reach.as_ref().unwrap();
    assert!(r.tasks.iter().all(|t| t.rejected == 0), "{:?}", r.tasks);
    assert!(g.scenario.tasks.len() >= 4, "{:?}", g.notes);
    assert_eq!(generate(&c, "t").unwrap().text, g.text);
}

#[test]
fn vehicle_options_parse_and_reject_what_they_cannot_read() {
    use scengen::{parse_vehicle_lifetime as life, parse_vehicle_size as size};
    assert_eq!(size("15x12x10"), Ok([15.0, 12.0, 10.0]));
    assert_eq!(size("2.5x1x1.5"), Ok([2.5, 1.0, 1.5]));
    for s in ["15x12", "15x12x10x1", "ax1x1", "", "1x-1x1", "1x1xinf"] {
        assert!(size(s).is_err(), "{s}");
    }
    assert_eq!(life("pass"), Ok(VehicleLifetime::Pass));
    assert_eq!(life("full"), Ok(VehicleLifetime::Full));
    assert_eq!(life("30..90"), Ok(VehicleLifetime::Seconds(30.0, 90.0)));
    for s in ["always", "30", "90..30", "0..5", "a..b", "-1..2"] {
        assert!(life(s).is_err(), "{s}");
    }
}
