//! `cbba-report mcap DIR`: the mission as an MCAP file that Foxglove and
//! Lichtblick open directly (docs/mcap.md has the topic table).
//!
//! Messages are JSON in Foxglove's well-known schemas (`foxglove.SceneUpdate`,
//! `foxglove.FrameTransform`) plus one of ours (`cbba.TaskStates`), each
//! schema written as JSON Schema with the fields those viewers read. Log
//! time is mission time after [`MCAP_EPOCH_NS`]. Every `SceneUpdate` holds
//! the whole state of its topic (it first deletes all), because on a seek
//! the viewers show only the latest message of each topic.

mod messages;
mod schemas;

pub use schemas::{frame_transform_schema, scene_update_schema, task_states_schema};

use crate::model::{gather, load_scenario};
use crate::page::write_file;
use crate::{Replay, Result, ViewerError};
use cbba_results::Trajectory;
use mcap::records::{MessageHeader, Metadata};
use mcap::{McapError, WriteOptions, Writer};
use messages::{
    agent_entities, frame_transform, obstacle_entities, path_entities, task_entities, task_states,
    world_entities,
};
use scenario::Scenario;
use serde_json::Value;
use std::collections::BTreeMap;
use std::io::Cursor;
use std::path::{Path, PathBuf};

/// The file's default name in a run folder.
pub const MCAP_FILE: &str = "mission.mcap";

/// Log time of mission time 0: 2000-01-01T00:00:00Z in ns since the Unix
/// epoch. A fixed date, not the run's wall clock, so that exports of one
/// run are identical and the viewer's clock reads mission time.
pub const MCAP_EPOCH_NS: u64 = 946_684_800_000_000_000;

/// The fixed frame every position is given in (the scenario's axes, z up).
pub const WORLD_FRAME: &str = "world";

/// Published coordinates are rounded to this (m): far below the 1 mm of the
/// planner's rendezvous check, and short numbers keep the JSON small.
pub const POSITION_ROUNDING: f64 = 1e-4;

/// `foxglove.SceneUpdate`: buildings, no-fly zones and the world's box, once.
pub const TOPIC_WORLD: &str = "/world";
/// `foxglove.SceneUpdate`: every agent's committed path, once.
pub const TOPIC_PATHS: &str = "/paths";
/// `foxglove.SceneUpdate`: the agents' bodies, once, locked to their frames.
pub const TOPIC_AGENTS: &str = "/agents";
/// `foxglove.SceneUpdate`: the tasks that do not move, at every service.
pub const TOPIC_TASKS: &str = "/tasks";
/// `foxglove.SceneUpdate`: the moving tasks, at every tick.
pub const TOPIC_MOVING_TASKS: &str = "/tasks/moving";
/// `foxglove.SceneUpdate`: the moving obstacles present, at every tick.
pub const TOPIC_OBSTACLES: &str = "/obstacles";
/// `cbba.TaskStates`: every task's winner and service, at every service.
pub const TOPIC_TASK_STATES: &str = "/tasks/state";

/// What the export samples, set on the command line.
#[derive(Debug, Clone, PartialEq)]
pub struct McapSettings {
    /// Ticks per second of mission time for the agents' poses, the moving
    /// tasks and the moving obstacles. Default 10: smooth in the viewers,
    /// and a city-sized mission stays a few tens of MB.
    pub rate_hz: f64,
}

impl Default for McapSettings {
    fn default() -> Self {
        McapSettings { rate_hz: 10.0 }
    }
}

impl McapSettings {
    /// The rate must be a positive number of at most 1000 ticks per second.
    pub fn validate(&self) -> Result<()> {
        let r = self.rate_hz;
        if r.is_finite() && r > 0.0 && r <= 1000.0 {
            Ok(())
        } else {
            Err(ViewerError::Usage(format!(
                "--rate {r}: give a rate in (0, 1000] ticks per second"
            )))
        }
    }
}

/// The pose topic of agent `name`: `foxglove.FrameTransform` from
/// [`WORLD_FRAME`] to [`agent_frame`], at every tick.
pub fn pose_topic(name: &str) -> String {
    format!("/agents/{name}/pose")
}

/// The frame of agent `name`, which its body on [`TOPIC_AGENTS`] follows.
pub fn agent_frame(name: &str) -> String {
    format!("agents/{name}")
}

/// The log time (ns) of mission time `t` (s).
pub fn log_time(t: f64) -> u64 {
    MCAP_EPOCH_NS + (t.max(0.0) * 1e9).round() as u64
}

/// The ticks: `k / rate` for k = 0 ..= ⌈duration × rate⌉.
pub fn tick_times(duration: f64, rate_hz: f64) -> Vec<f64> {
    let last = (duration * rate_hz - 1e-9).ceil().max(0.0) as usize;
    (0..=last).map(|k| k as f64 / rate_hz).collect()
}

/// `cbba-report mcap DIR [--config F] [--out FILE] [--rate HZ]`: loads the
/// scenario (`config`, or [`default_config`](crate::default_config)) and
/// writes the file.
pub fn mcap_dir(
    dir: &Path,
    config: Option<&Path>,
    out: Option<&Path>,
    settings: &McapSettings,
) -> Result<PathBuf> {
    write_mcap(&load_scenario(dir, config)?, dir, out, settings)
}

/// Exports run folder `dir` of `scenario` to `out` (default
/// `dir/mission.mcap`) via a temporary file and a rename; returns the path.
pub fn write_mcap(
    scenario: &Scenario,
    dir: &Path,
    out: Option<&Path>,
    settings: &McapSettings,
) -> Result<PathBuf> {
    settings.validate()?;
    let replay = gather(scenario, dir, None)?;
    let path = out.map_or_else(|| dir.join(MCAP_FILE), Path::to_path_buf);
    let bytes = export(&replay, settings).map_err(|source| ViewerError::Mcap {
        path: path.clone(),
        source,
    })?;
    write_file(&path, &bytes)?;
    Ok(path)
}

/// The whole file in memory (a mission is a few tens of MB at most).
fn export(replay: &Replay, settings: &McapSettings) -> Result<Vec<u8>, McapError> {
    let ticks = tick_times(replay.duration, settings.rate_hz);
    let services = service_times(replay);
    let tracks: Vec<Trajectory> = replay
        .agents
        .iter()
        .enumerate()
        .map(|(i, a)| match &a.run {
            Some(r) => Trajectory::from_result(r, a.spec.start),
            None => Trajectory {
                agent: i,
                start: a.spec.start,
                curves: Vec::new(),
            },
        })
        .collect();
    let mut x = Export::new()?;
    let scene = scene_update_schema();
    let once = [0.0];
    x.topic(TOPIC_WORLD, &scene, &once, |_| world_entities(replay))?;
    x.topic(TOPIC_PATHS, &scene, &once, |_| {
        path_entities(replay, &tracks)
    })?;
    x.topic(TOPIC_AGENTS, &scene, &once, |_| agent_entities(replay))?;
    let transform = frame_transform_schema();
    for (a, track) in replay.agents.iter().zip(&tracks) {
        x.topic(&pose_topic(&a.spec.name), &transform, &ticks, |t| {
            frame_transform(t, &agent_frame(&a.spec.name), track.position_at(t))
        })?;
    }
    x.topic(TOPIC_TASKS, &scene, &services, |t| {
        task_entities(replay, t, false)
    })?;
    if replay.tasks.iter().any(|t| t.spec.is_moving()) {
        x.topic(TOPIC_MOVING_TASKS, &scene, &ticks, |t| {
            task_entities(replay, t, true)
        })?;
    }
    if !replay.world.moving_obstacles.is_empty() {
        x.topic(TOPIC_OBSTACLES, &scene, &ticks, |t| {
            obstacle_entities(replay, t)
        })?;
    }
    x.topic(TOPIC_TASK_STATES, &task_states_schema(), &services, |t| {
        task_states(replay, t)
    })?;
    x.finish(mission_metadata(replay, settings))
}

/// t = 0 and every time a winner arrives at its task.
fn service_times(replay: &Replay) -> Vec<f64> {
    let mut times: Vec<f64> = std::iter::once(0.0)
        .chain(replay.tasks.iter().filter_map(|t| t.served_at))
        .filter(|t| t.is_finite() && *t >= 0.0)
        .collect();
    times.sort_by(f64::total_cmp);
    times.dedup_by_key(|t| log_time(*t));
    times
}

/// Messages gathered per topic, written in log-time order at the end (the
/// viewers read a file faster when its messages are in time order).
struct Export {
    writer: Writer<Cursor<Vec<u8>>>,
    /// (log time, channel, JSON): sorted stably by time when written.
    messages: Vec<(u64, u16, Vec<u8>)>,
}

impl Export {
    fn new() -> Result<Export, McapError> {
        Ok(Export {
            writer: WriteOptions::new().create(Cursor::new(Vec::new()))?,
            messages: Vec::new(),
        })
    }

    /// A channel on `topic` with `schema` (its `title` names it), and the
    /// message `make(t)` at every time of `times`.
    fn topic(
        &mut self,
        topic: &str,
        schema: &Value,
        times: &[f64],
        mut make: impl FnMut(f64) -> Value,
    ) -> Result<(), McapError> {
        let name = schema["title"].as_str().unwrap_or_default();
        let text = schema.to_string();
        let schema_id = self
            .writer
            .add_schema(name, "jsonschema", text.as_bytes())?;
        let channel = self
            .writer
            .add_channel(schema_id, topic, "json", &BTreeMap::new())?;
        for &t in times {
            let data = make(t).to_string().into_bytes();
            self.messages.push((log_time(t), channel, data));
        }
        Ok(())
    }

    fn finish(mut self, metadata: Metadata) -> Result<Vec<u8>, McapError> {
        self.messages.sort_by_key(|m| m.0);
        let mut sequence: BTreeMap<u16, u32> = BTreeMap::new();
        for (time, channel_id, data) in &self.messages {
            let seq = sequence.entry(*channel_id).or_default();
            *seq += 1;
            let header = MessageHeader {
                channel_id: *channel_id,
                sequence: *seq,
                log_time: *time,
                publish_time: *time,
            };
            self.writer.write_to_known_channel(&header, data)?;
        }
        self.writer.write_metadata(&metadata)?;
        self.writer.finish()?;
        Ok(self.writer.into_inner().into_inner())
    }
}

/// The file's `cbba-mission` metadata record: what a reader needs to map
/// log times back to the mission.
fn mission_metadata(replay: &Replay, settings: &McapSettings) -> Metadata {
    let fields = [
        ("mission", replay.mission.clone()),
        ("horizon_s", replay.horizon.to_string()),
        ("duration_s", replay.duration.to_string()),
        ("rate_hz", settings.rate_hz.to_string()),
        ("epoch_ns", MCAP_EPOCH_NS.to_string()),
        ("frame", WORLD_FRAME.to_string()),
        ("agents", replay.agents.len().to_string()),
        ("tasks", replay.tasks.len().to_string()),
    ];
    Metadata {
        name: "cbba-mission".into(),
        metadata: fields.into_iter().map(|(k, v)| (k.into(), v)).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_cover_the_duration() {
        assert_eq!(tick_times(1.0, 10.0).len(), 11);
        assert_eq!(tick_times(1.05, 10.0).len(), 12);
        assert_eq!(*tick_times(1.05, 10.0).last().unwrap(), 1.1);
        assert_eq!(log_time(1.5), MCAP_EPOCH_NS + 1_500_000_000);
        assert!(McapSettings { rate_hz: 0.0 }.validate().is_err());
        assert!(McapSettings::default().validate().is_ok());
    }
}
