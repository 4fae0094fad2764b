//! Every rejection the scenario loader promises, and the accepted examples.

use scenario::{Scenario, ScenarioError, Topology};
use testkit::ScenarioToml;

/// Two agents, two tasks (one moving), a building and a moving box; every
/// case below breaks one thing of it.
fn base() -> ScenarioToml {
    ScenarioToml::new("t", 60.0)
        .seed(3)
        .world([0.0; 3], [100.0, 100.0, 50.0])
        .building("b1", [40.0, 40.0, 0.0], [60.0, 60.0, 30.0])
        .moving_obstacle("m1", [10.0, 80.0, 10.0], [14.0, 84.0, 14.0])
        .velocity([1.0, 0.0, 0.0])
        .agent("a", [5.0, 5.0, 5.0])
        .agent("b", [95.0, 5.0, 5.0])
        .task("T1", [20.0, 20.0, 10.0], 100.0)
        .task("T2", [80.0, 20.0, 10.0], 100.0)
        .velocity([0.0, 1.0, 0.0])
        .window([0.0, 40.0])
}

fn load(text: &str) -> Result<Scenario, ScenarioError> {
    Scenario::from_toml(text, "case.toml")
}

/// The base with the first `from` (which must exist) replaced by `to`.
fn with(from: &str, to: &str) -> String {
    base().replaced(from, to)
}

/// Asserts a rejection whose one-line message contains every needle.
fn rejects(text: &str, needles: &[&str]) {
    let err = load(text).expect_err("should be rejected");
    let msg = err.to_string();
    assert!(!msg.contains('\n'), "message is not one line: {msg}");
    assert!(
        msg.starts_with("case.toml"),
        "message does not name the file: {msg}"
    );
    for n in needles {
        assert!(msg.contains(n), "message {msg:?} lacks {n:?}");
    }
}

#[test]
fn base_is_valid_and_resolved() {
    let s = load(&base().to_string()).unwrap();
    assert_eq!(s.agents.len(), 2);
    assert_eq!(s.agents[1].id, 1);
    assert_eq!(s.agents[1].capacity, 2);
    assert_eq!(s.tasks[0].window(), [0.0, 60.0]);
    assert_eq!(s.world.moving_obstacles[0].end_time(), 60.0);
    assert_eq!(s.comms.topology, Topology::Full);
    assert_eq!(s.planner.order, 3);
    assert!(s.planner.bid_warping);
    assert!(s.netem.is_none());
}

#[test]
fn paper_configs_load_unchanged() {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../configs/");
    let e1 = Scenario::load(format!("{root}paper-exp1.toml")).unwrap();
    assert_eq!((e1.agents.len(), e1.tasks.len()), (1, 3));
    assert_eq!(e1.world.moving_obstacles.len(), 7);
    assert_eq!(e1.agents[0].capacity, 3);
    let e2 = Scenario::load(format!("{root}paper-exp2.toml")).unwrap();
    assert_eq!((e2.agents.len(), e2.tasks.len()), (3, 6));
    assert_eq!(e2.world.obstacles.len(), 5);
    assert_eq!(e2.tasks[4].window(), [0.0, 44.0]);
    assert!(e2.tasks[4].is_moving());
    assert_eq!(e2.comms.base_port, 7457);
    // Shared copies must be identical to the configs (they are the contract).
    for f in ["paper-exp1.toml", "paper-exp2.toml"] {
        let shared = format!("{}/../../shared/scenarios/{f}", env!("CARGO_MANIFEST_DIR"));
        if let Ok(a) = std::fs::read_to_string(&shared) {
            let b = std::fs::read_to_string(format!("{root}{f}")).unwrap();
            assert_eq!(a, b, "configs/{f} differs from shared/scenarios/{f}");
        }
    }
}

#[test]
fn syntax_error_names_line() {
    rejects(
        &with("horizon = 60.0", "horizon = = 60.0"),
        &["case.toml:4:"],
    );
}

#[test]
fn unknown_field() {
    rejects(
        &with("seed = 3", "seed = 3\nspeed = 4"),
        &["unknown field `speed`", ":6:1:"],
    );
    rejects(
        &with("reward = 100.0", "reward = 100.0\nrewrd = 1"),
        &["unknown field `rewrd`"],
    );
}

#[test]
fn missing_required_field() {
    rejects(&with("horizon = 60.0\n", ""), &["missing field `horizon`"]);
    rejects(&with("radius = 0.5\n", ""), &["missing field `radius`"]);
}

#[test]
fn nan_and_inf_anywhere() {
    rejects(
        &with("horizon = 60.0", "horizon = nan"),
        &["mission.horizon", "finite", "NaN"],
    );
    rejects(
        &with("start = [5.0, 5.0, 5.0]", "start = [5.0, inf, 5.0]"),
        &["agents \"a\".start", "inf"],
    );
    rejects(
        &with("reward = 100.0", "reward = nan"),
        &["tasks \"T1\".reward"],
    );
    rejects(
        &with("velocity = [1.0, 0.0, 0.0]", "velocity = [1.0, -inf, 0.0]"),
        &["\"m1\".velocity"],
    );
    rejects(
        &with("max = [100.0, 100.0, 50.0]", "max = [100.0, nan, 50.0]"),
        &["world.max"],
    );
}

#[test]
fn bad_speeds() {
    rejects(
        &with("max_speed = 10.0", "max_speed = -1.0"),
        &["agent_defaults.max_speed", "-1"],
    );
    rejects(
        &with("max_speed = 10.0", "max_speed = 0.0"),
        &["agent_defaults.max_speed", "> 0"],
    );
    rejects(
        &with(
            "start = [95.0, 5.0, 5.0]",
            "start = [95.0, 5.0, 5.0]\nmax_speed = 0.0",
        ),
        &["agents \"b\".max_speed"],
    );
}

#[test]
fn negative_capacity() {
    rejects(
        &with("capacity = 2", "capacity = -1"),
        &["agent_defaults.capacity", "-1"],
    );
    rejects(
        &with(
            "start = [5.0, 5.0, 5.0]",
            "start = [5.0, 5.0, 5.0]\ncapacity = -3",
        ),
        &["agents \"a\".capacity", "-3"],
    );
}

#[test]
fn zero_bezier_order() {
    let t = format!("{}\n[planner]\norder = 0\n", base());
    rejects(&t, &["planner.order", "0"]);
}

#[test]
fn inverted_world_box() {
    rejects(
        &with("max = [100.0, 100.0, 50.0]", "max = [100.0, -100.0, 50.0]"),
        &["world", "inverted", "axis y"],
    );
    rejects(
        &with("max = [60.0, 60.0, 30.0]", "max = [30.0, 60.0, 30.0]"),
        &["world.obstacles \"b1\"", "axis x"],
    );
}

#[test]
fn start_outside_world_or_inside_obstacle() {
    rejects(
        &with("start = [5.0, 5.0, 5.0]", "start = [-5.0, 5.0, 5.0]"),
        &["agents \"a\".start", "outside the world"],
    );
    // Inside the building inflated by the radius (the building face is at 40).
    rejects(
        &with("start = [5.0, 5.0, 5.0]", "start = [39.7, 50.0, 5.0]"),
        &["agents \"a\".start", "\"b1\""],
    );
    // Inside the moving obstacle at t = 0.
    rejects(
        &with("start = [5.0, 5.0, 5.0]", "start = [12.0, 82.0, 12.0]"),
        &["agents \"a\".start", "moving obstacle \"m1\""],
    );
    // Just outside the inflated building is fine.
    load(&with(
        "start = [5.0, 5.0, 5.0]",
        "start = [39.4, 50.0, 5.0]",
    ))
    .unwrap();
}

#[test]
fn static_task_inside_obstacle() {
    rejects(
        &with(
            "position = [20.0, 20.0, 10.0]",
            "position = [50.0, 50.0, 10.0]",
        ),
        &["tasks \"T1\".position", "\"b1\""],
    );
    // On the roof (above the inflated top) is fine.
    load(&with(
        "position = [20.0, 20.0, 10.0]",
        "position = [50.0, 50.0, 31.0]",
    ))
    .unwrap();
}

#[test]
fn task_window_outside_horizon() {
    rejects(
        &with("window = [0.0, 40.0]", "window = [0.0, 70.0]"),
        &["tasks \"T2\".window", "horizon"],
    );
    rejects(
        &with("window = [0.0, 40.0]", "window = [-1.0, 40.0]"),
        &["tasks \"T2\".window"],
    );
    rejects(
        &with("window = [0.0, 40.0]", "window = [30.0, 20.0]"),
        &["tasks \"T2\".window", "inverted"],
    );
}

#[test]
fn moving_task_outside_world_all_window() {
    // Leaves the world at t = 2 but is inside before: accepted.
    load(&with(
        "velocity = [0.0, 1.0, 0.0]",
        "velocity = [0.0, -10.0, 0.0]",
    ))
    .unwrap();
    // Outside for the whole window: starts at y = 20, moves away, window starts late.
    rejects(
        &with("window = [0.0, 40.0]", "window = [10.0, 40.0]").replacen(
            "velocity = [0.0, 1.0, 0.0]",
            "velocity = [0.0, -10.0, 0.0]",
            1,
        ),
        &["tasks \"T2\".position", "whole window"],
    );
}

#[test]
fn duplicate_names() {
    rejects(
        &with("name = \"b\"", "name = \"a\""),
        &["agents[1].name", "duplicate", "\"a\""],
    );
    rejects(
        &with("name = \"T2\"", "name = \"T1\""),
        &["tasks[1].name", "duplicate"],
    );
    rejects(
        &with("name = \"m1\"", "name = \"b1\""),
        &["\"b1\"", "moving obstacle"],
    );
}

#[test]
fn unknown_topology() {
    rejects(
        &format!("{}\n[comms]\ntopology = \"mesh\"\n", base()),
        &["unknown topology \"mesh\""],
    );
    let s = load(&format!(
        "{}\n[comms]\ntopology = {{ range = 150.0 }}\n",
        base()
    ))
    .unwrap();
    assert_eq!(s.comms.topology, Topology::Range(150.0));
    rejects(
        &format!("{}\n[comms]\ntopology = {{ range = -1.0 }}\n", base()),
        &["comms.topology.range"],
    );
}

#[test]
fn unknown_kind_and_bids() {
    rejects(
        &with("kind = \"building\"", "kind = \"tower\""),
        &["unknown variant `tower`"],
    );
    rejects(
        &format!("{}\n[planner]\nbids = \"magic\"\n", base()),
        &["unknown variant `magic`"],
    );
}

#[test]
fn netem_table() {
    let ok = format!(
        "{}\n[netem]\ndelay_ms = 100\njitter_ms = 50\nloss = 0.3\n[[netem.partitions]]\nstart_ms = 0\nend_ms = 3000\ngroups = [[0], [1]]\n",
        base()
    );
    let s = load(&ok).unwrap();
    let n = s.netem.unwrap();
    assert_eq!(n.loss, 0.3);
    assert!(n.partitions[0].active(10) && !n.partitions[0].active(3000));
    assert!(!n.partitions[0].same_side(0, 1));
    rejects(
        &format!("{}\n[netem]\nloss = 1.5\n", base()),
        &["netem.loss", "1.5"],
    );
    rejects(
        &format!(
            "{}\n[[netem.partitions]]\nstart_ms = 0\ngroups = [[0], [7]]\n",
            base()
        ),
        &["netem.partitions[0].groups", "7"],
    );
}

#[test]
fn agent_id_out_of_range() {
    let s = load(&base().to_string()).unwrap();
    assert!(s.agent(1).is_ok());
    let msg = s.agent(2).unwrap_err().to_string();
    assert!(msg.contains("--id 2") && msg.contains("2 agents"), "{msg}");
}

#[test]
fn topology_neighbours() {
    let mut s = load(&base().to_string()).unwrap();
    s.agents.push(s.agents[0].clone());
    s.agents.push(s.agents[0].clone());
    s.agents.push(s.agents[0].clone()); // 5 agents
    s.comms.topology = Topology::Ring;
    assert_eq!(s.neighbours(0), vec![1, 4]);
    s.comms.topology = Topology::Line;
    assert_eq!(s.neighbours(0), vec![1]);
    assert_eq!(s.neighbours(2), vec![1, 3]);
    s.comms.topology = Topology::Star;
    assert_eq!(s.neighbours(0), vec![1, 2, 3, 4]);
    assert_eq!(s.neighbours(3), vec![0]);
}

#[test]
fn mission_hash_is_stable_and_sensitive() {
    let a = load(&base().to_string()).unwrap();
    let b = Scenario::from_toml(&base().to_string(), "elsewhere.toml").unwrap();
    assert_eq!(a.mission_hash(), b.mission_hash());
    let c = load(&with("seed = 3", "seed = 4")).unwrap();
    assert_ne!(a.mission_hash(), c.mission_hash());
}

#[test]
fn missing_file_is_an_error_not_a_panic() {
    let e = Scenario::load("/nonexistent/x.toml").unwrap_err();
    assert!(e
        .to_string()
        .starts_with("/nonexistent/x.toml: cannot read"));
}

#[test]
fn every_shipped_config_loads() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../configs");
    let mut n = 0;
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"));
            n += 1;
        }
    }
    assert!(
        n >= 5,
        "expected the paper configs and their variants, found {n}"
    );
}
