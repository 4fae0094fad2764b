//! TOML output through serde and `toml`, with the scenario crate's own
//! model types. Only `comms.topology` needs a shim: the model's derived
//! `Serialize` writes `"Full"` / `{ Range = r }`, while the file format
//! reads `"full"` / `{ range = r }`.

use scenario::{
    AgentDefaults, AgentSpec, Comms, Mission, PlannerSection, ScenarioFile, Task, Topology, World,
};
use serde::Serialize;

use crate::{Error, Result};

/// `ScenarioFile` in file order, borrowing everything but the topology.
#[derive(Serialize)]
struct FileOut<'a> {
    mission: &'a Mission,
    world: &'a World,
    agent_defaults: &'a AgentDefaults,
    agents: &'a [AgentSpec],
    tasks: &'a [Task],
    planner: &'a PlannerSection,
    comms: CommsOut<'a>,
}

#[derive(Serialize)]
struct CommsOut<'a> {
    topology: TopologyOut<'a>,
    heartbeat_ms: u64,
    quiet_ms: u64,
    base_port: u16,
}

struct TopologyOut<'a>(&'a Topology);

impl Serialize for TopologyOut<'_> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        #[derive(Serialize)]
        struct Range {
            range: f64,
        }
        match self.0 {
            Topology::Full => s.serialize_str("full"),
            Topology::Ring => s.serialize_str("ring"),
            Topology::Line => s.serialize_str("line"),
            Topology::Star => s.serialize_str("star"),
            Topology::Range(r) => Range { range: *r }.serialize(s),
        }
    }
}

/// The file's text: `header` lines as `# ` comments, then the TOML body.
/// Netem settings are not generated (a perfect network; add `[netem]` by hand).
pub fn to_toml(file: &ScenarioFile, header: &[String]) -> Result<String> {
    if file.netem.is_some() {
        return Err(Error::Emit(
            "netem settings are not emitted by the generator".into(),
        ));
    }
    let c: &Comms = &file.comms;
    let out = FileOut {
        mission: &file.mission,
        world: &file.world,
        agent_defaults: &file.agent_defaults,
        agents: &file.agents,
        tasks: &file.tasks,
        planner: &file.planner,
        comms: CommsOut {
            topology: TopologyOut(&c.topology),
            heartbeat_ms: c.heartbeat_ms,
            quiet_ms: c.quiet_ms,
            base_port: c.base_port,
        },
    };
    let body = toml::to_string(&out).map_err(|e| Error::Emit(e.to_string()))?;
    let mut text = String::new();
    for l in header.iter().flat_map(|h| h.split('\n')) {
        text.push('#');
        if !l.is_empty() {
            text.push(' ');
            text.push_str(l);
        }
        text.push('\n');
    }
    text.push('\n');
    text.push_str(&body);
    Ok(text)
}
