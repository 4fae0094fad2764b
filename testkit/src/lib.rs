//! Scenario files for the workspace's tests, written as TOML text.
//!
//! A test names the few things its case needs (the world box, agents,
//! tasks, obstacles) with a [`ScenarioToml`] and gets back the text a user
//! would write: tables in file order, one `key = value` a line, a blank line
//! between tables. Tests that edit the text (a `replace`, an appended
//! table) keep working on it as on a hand-written file.
//!
//! ```
//! let toml = testkit::ScenarioToml::new("demo", 60.0)
//!     .world([0.0; 3], [100.0, 100.0, 30.0])
//!     .agent("a", [5.0, 5.0, 5.0])
//!     .task("t", [50.0, 50.0, 5.0], 10.0)
//!     .velocity([1.0, 0.0, 0.0])
//!     .section("[planner]\nbids = \"straight-line\"\n")
//!     .to_string();
//! assert!(toml.contains("\n[[agents]]\nname = \"a\"\nstart = [5.0, 5.0, 5.0]\n"));
//! assert!(toml.contains("position = [50.0, 50.0, 5.0]\nvelocity = [1.0, 0.0, 0.0]\n"));
//! ```

use std::fmt;

/// A 3-vector in metres (or m/s), as in the scenario format.
pub type Vec3 = [f64; 3];

/// A scenario file under construction. Each method adds or changes one
/// table; the text ([`fmt::Display`]) lists them in the file order of
/// docs/DESIGN.md §3: `[mission]`, `[world]`, obstacles, moving obstacles,
/// `[agent_defaults]`, agents, tasks, then the [`ScenarioToml::section`]s
/// in call order.
#[derive(Debug, Clone)]
pub struct ScenarioToml {
    /// `[mission]` with its name, horizon and (when given) seed; `None` in
    /// [`ScenarioToml::tables`], whose text goes into another file.
    mission: Option<String>,
    /// `[world]` with its box; absent until [`ScenarioToml::world`].
    world: Option<String>,
    /// `[[world.obstacles]]` tables, all of kind `building`.
    obstacles: Vec<String>,
    /// `[[world.moving_obstacles]]`, kept apart until rendered so that
    /// [`ScenarioToml::velocity`] can still set the last one's velocity.
    moving_obstacles: Vec<MovingObstacle>,
    /// `[agent_defaults]`; `None` in [`ScenarioToml::tables`].
    agent_defaults: Option<String>,
    /// `[[agents]]` tables.
    agents: Vec<String>,
    /// `[[tasks]]`, kept apart for [`ScenarioToml::velocity`] and
    /// [`ScenarioToml::window`].
    tasks: Vec<Task>,
    /// Whole tables as written by the test (`[planner]`, `[comms]`, `[netem]`).
    sections: Vec<String>,
    /// What [`ScenarioToml::velocity`] applies to.
    last: Last,
}

/// The table a modifier applies to: the moving obstacle or task added last.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Last {
    Nothing,
    MovingObstacle,
    Task,
}

#[derive(Debug, Clone)]
struct MovingObstacle {
    name: String,
    min: Vec3,
    max: Vec3,
    /// Written even when zero: the format requires it.
    velocity: Vec3,
}

#[derive(Debug, Clone)]
struct Task {
    name: String,
    position: Vec3,
    /// Absent: a static task (the format's default).
    velocity: Option<Vec3>,
    /// Absent: the whole horizon (the format's default).
    window: Option<[f64; 2]>,
    reward: f64,
}

impl ScenarioToml {
    /// A mission `name` with `horizon` seconds and the agent defaults most
    /// tests share (10 m/s, capacity 2, radius 0.5); no world, agents or tasks.
    pub fn new(name: &str, horizon: f64) -> ScenarioToml {
        let mission = format!("[mission]\nname = \"{name}\"\nhorizon = {}\n", num(horizon));
        ScenarioToml {
            mission: Some(mission),
            ..ScenarioToml::tables()
        }
        .agent_defaults(10.0, 2, 0.5)
    }

    /// Only the tables added to it, without `[mission]` and
    /// `[agent_defaults]`: for tests that put them into a file of their own.
    pub fn tables() -> ScenarioToml {
        ScenarioToml {
            mission: None,
            world: None,
            obstacles: Vec::new(),
            moving_obstacles: Vec::new(),
            agent_defaults: None,
            agents: Vec::new(),
            tasks: Vec::new(),
            sections: Vec::new(),
            last: Last::Nothing,
        }
    }

    /// `mission.seed` (absent: the format's default, 0).
    pub fn seed(mut self, seed: u64) -> ScenarioToml {
        let mission = self
            .mission
            .as_mut()
            .expect("seed() needs ScenarioToml::new");
        mission.push_str(&format!("seed = {seed}\n"));
        self
    }

    /// The flyable box.
    pub fn world(mut self, min: Vec3, max: Vec3) -> ScenarioToml {
        self.world = Some(format!(
            "[world]\nmin = {}\nmax = {}\n",
            vec3(min),
            vec3(max)
        ));
        self
    }

    /// A static obstacle of kind `building`.
    pub fn building(mut self, name: &str, min: Vec3, max: Vec3) -> ScenarioToml {
        self.obstacles.push(format!(
            "[[world.obstacles]]\nname = \"{name}\"\nkind = \"building\"\nmin = {}\nmax = {}\n",
            vec3(min),
            vec3(max)
        ));
        self
    }

    /// A box present for the whole mission, standing still until
    /// [`ScenarioToml::velocity`] follows.
    pub fn moving_obstacle(mut self, name: &str, min: Vec3, max: Vec3) -> ScenarioToml {
        self.moving_obstacles.push(MovingObstacle {
            name: name.to_owned(),
            min,
            max,
            velocity: [0.0; 3],
        });
        self.last = Last::MovingObstacle;
        self
    }

    /// Replaces the default `[agent_defaults]`.
    pub fn agent_defaults(mut self, max_speed: f64, capacity: i64, radius: f64) -> ScenarioToml {
        self.agent_defaults = Some(format!(
            "[agent_defaults]\nmax_speed = {}\ncapacity = {capacity}\nradius = {}\n",
            num(max_speed),
            num(radius)
        ));
        self
    }

    /// An agent with the defaults, starting at `start`.
    pub fn agent(mut self, name: &str, start: Vec3) -> ScenarioToml {
        self.agents.push(format!(
            "[[agents]]\nname = \"{name}\"\nstart = {}\n",
            vec3(start)
        ));
        self
    }

    /// A static task open over the whole horizon, until
    /// [`ScenarioToml::velocity`] or [`ScenarioToml::window`] follows.
    pub fn task(mut self, name: &str, position: Vec3, reward: f64) -> ScenarioToml {
        self.tasks.push(Task {
            name: name.to_owned(),
            position,
            velocity: None,
            window: None,
            reward,
        });
        self.last = Last::Task;
        self
    }

    /// The velocity (m/s) of the moving obstacle or task added last.
    pub fn velocity(mut self, v: Vec3) -> ScenarioToml {
        match self.last {
            Last::MovingObstacle => self.moving_obstacles.last_mut().expect("added").velocity = v,
            Last::Task => self.tasks.last_mut().expect("added").velocity = Some(v),
            Last::Nothing => panic!("velocity() follows moving_obstacle() or task()"),
        }
        self
    }

    /// The arrival window [earliest, latest] (s) of the task added last.
    pub fn window(mut self, w: [f64; 2]) -> ScenarioToml {
        assert_eq!(self.last, Last::Task, "window() follows task()");
        self.tasks.last_mut().expect("added").window = Some(w);
        self
    }

    /// Appends a table written out by the test, e.g.
    /// `"[comms]\nquiet_ms = 400\n"` (ending with a newline).
    pub fn section(mut self, toml: &str) -> ScenarioToml {
        self.sections.push(toml.to_owned());
        self
    }

    /// The text with the first `from` replaced by `to`. Panics when the
    /// text has no `from`, so that a stale test cannot pass unchanged.
    pub fn replaced(&self, from: &str, to: &str) -> String {
        let text = self.to_string();
        assert!(text.contains(from), "test bug: {from:?} not in the fixture");
        text.replacen(from, to, 1)
    }
}

/// A blank line before every table, as a person writes the file.
impl fmt::Display for ScenarioToml {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let moving = self.moving_obstacles.iter().map(MovingObstacle::toml);
        let tables = self
            .mission
            .iter()
            .chain(&self.world)
            .chain(&self.obstacles)
            .cloned()
            .chain(moving)
            .chain(self.agent_defaults.iter().cloned())
            .chain(self.agents.iter().cloned())
            .chain(self.tasks.iter().map(Task::toml))
            .chain(self.sections.iter().cloned());
        for t in tables {
            write!(f, "\n{t}")?;
        }
        Ok(())
    }
}

impl MovingObstacle {
    fn toml(&self) -> String {
        format!(
            "[[world.moving_obstacles]]\nname = \"{}\"\nmin = {}\nmax = {}\nvelocity = {}\n",
            self.name,
            vec3(self.min),
            vec3(self.max),
            vec3(self.velocity)
        )
    }
}

impl Task {
    fn toml(&self) -> String {
        let mut t = format!(
            "[[tasks]]\nname = \"{}\"\nposition = {}\n",
            self.name,
            vec3(self.position)
        );
        if let Some(v) = self.velocity {
            t.push_str(&format!("velocity = {}\n", vec3(v)));
        }
        if let Some([a, b]) = self.window {
            t.push_str(&format!("window = [{}, {}]\n", num(a), num(b)));
        }
        t.push_str(&format!("reward = {}\n", num(self.reward)));
        t
    }
}

/// A TOML float: always with a point or an exponent (`60.0`, not `60`),
/// and TOML's spelling of NaN.
fn num(x: f64) -> String {
    if x.is_nan() {
        "nan".into()
    } else {
        format!("{x:?}")
    }
}

fn vec3(v: Vec3) -> String {
    format!("[{}, {}, {}]", num(v[0]), num(v[1]), num(v[2]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_come_in_file_order_with_a_blank_line_before_each() {
        let t = ScenarioToml::new("m", 60.0)
            .section("[comms]\nquiet_ms = 400\n")
            .task("t", [1.0, 2.0, 3.0], 5.0)
            .window([0.0, 9.5])
            .seed(1)
            .to_string();
        assert_eq!(
            t,
            "\n[mission]\nname = \"m\"\nhorizon = 60.0\nseed = 1\n\
             \n[agent_defaults]\nmax_speed = 10.0\ncapacity = 2\nradius = 0.5\n\
             \n[[tasks]]\nname = \"t\"\nposition = [1.0, 2.0, 3.0]\nwindow = [0.0, 9.5]\nreward = 5.0\n\
             \n[comms]\nquiet_ms = 400\n"
        );
    }

    #[test]
    fn special_values_are_spelled_as_toml_reads_them() {
        let t = ScenarioToml::tables().world([f64::NAN, f64::NEG_INFINITY, 0.5], [1e-7; 3]);
        assert_eq!(
            t.to_string(),
            "\n[world]\nmin = [nan, -inf, 0.5]\nmax = [1e-7, 1e-7, 1e-7]\n"
        );
    }

    #[test]
    #[should_panic(expected = "not in the fixture")]
    fn replacing_what_is_not_there_is_a_test_bug() {
        ScenarioToml::new("m", 60.0).replaced("horizon = 61.0", "");
    }
}
