//! `cbba-report mcap DIR`: the mission as an MCAP file that Foxglove and
//! Lichtblick open directly (docs/mcap.md has the topic table).
//!
//! Messages are JSON in Foxglove's well-known schemas (`foxglove.SceneUpdate`,
//! `foxglove.FrameTransform`) plus one of ours (`cbba.TaskStates`), each
//! schema written as JSON Schema with the fields those viewers read. Log
//! time is mission time after [`MCAP_EPOCH_NS`]. Every `SceneUpdate` holds
//! the whole state of its topic (it first deletes all), because on a seek
//! the viewers show only the latest message of each topic.

use crate::model::{gather, load_scenario, round};
use crate::page::write_file;
use crate::track::Track;
use crate::{Replay, ReplayAgent, Result, ViewerError};
use mcap::records::{MessageHeader, Metadata};
use mcap::{McapError, WriteOptions, Writer};
use scenario::{ObstacleKind, Scenario};
use serde_json::{json, Value};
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

/// The diameter of a task's marker (m): tasks are points.
const TASK_MARKER_M: f64 = 2.0;
/// Points drawn per Bezier curve of a committed path.
const PATH_POINTS_PER_CURVE: usize = 12;
/// A task's marker is this opaque until its winner arrives, then solid.
const PENDING_ALPHA: f64 = 0.35;
/// The colour of a task nobody won.
const NO_WINNER: &str = "#000000";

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
    let tracks: Vec<Track> = replay
        .agents
        .iter()
        .map(|a| Track::new(a.spec.start, a.run.as_ref()))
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
            frame_transform(t, &agent_frame(&a.spec.name), track.at(t))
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

// ---- messages ----

/// A time as Foxglove has it: `{sec, nsec}` of [`log_time`].
fn stamp(t: f64) -> Value {
    let ns = log_time(t);
    json!({ "sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000 })
}

fn vector(p: [f64; 3]) -> Value {
    let r = |x: f64| round(x, POSITION_ROUNDING);
    json!({ "x": r(p[0]), "y": r(p[1]), "z": r(p[2]) })
}

/// A pose at `p` without rotation (markers are boxes and spheres in the
/// world's axes).
fn pose(p: [f64; 3]) -> Value {
    json!({ "position": vector(p), "orientation": { "x": 0, "y": 0, "z": 0, "w": 1 } })
}

/// `#rrggbb` and an opacity as a `foxglove.Color`.
fn colour(hex: &str, alpha: f64) -> Value {
    let v = u32::from_str_radix(hex.trim_start_matches('#'), 16).unwrap_or(0);
    let c = |shift: u32| f64::from((v >> shift) & 0xff) / 255.0;
    json!({ "r": c(16), "g": c(8), "b": c(0), "a": alpha })
}

/// The one primitive each of our entities has.
enum Shape {
    /// An axis-aligned box: centre, size.
    Cube([f64; 3], [f64; 3]),
    /// A sphere: centre, diameter.
    Sphere([f64; 3], f64),
    /// Foxglove's `LineType` (0 strip, 2 list), points, px wide.
    Line(u8, Vec<[f64; 3]>, f64),
}

/// A `foxglove.SceneEntity` with every field the schema requires.
fn entity(
    t: f64,
    frame: &str,
    id: &str,
    metadata: &[(&str, String)],
    shape: Shape,
    rgba: Value,
) -> Value {
    let metadata: Vec<Value> = metadata
        .iter()
        .map(|(k, v)| json!({ "key": k, "value": v }))
        .collect();
    let mut e = json!({
        "timestamp": stamp(t), "frame_id": frame, "id": id,
        "lifetime": { "sec": 0, "nsec": 0 },
        // Bodies follow their agent's frame; the rest stays in the world.
        "frame_locked": frame != WORLD_FRAME,
        "metadata": metadata,
        "arrows": [], "cubes": [], "spheres": [], "cylinders": [],
        "lines": [], "triangles": [], "texts": [], "models": [],
    });
    let (field, primitive) = match shape {
        Shape::Cube(c, size) => (
            "cubes",
            json!({ "pose": pose(c), "size": vector(size), "color": rgba }),
        ),
        Shape::Sphere(c, d) => (
            "spheres",
            json!({ "pose": pose(c), "size": vector([d; 3]), "color": rgba }),
        ),
        Shape::Line(kind, points, px) => (
            "lines",
            json!({
                "type": kind, "pose": pose([0.0; 3]), "thickness": px,
                "scale_invariant": true,
                "points": points.into_iter().map(vector).collect::<Vec<_>>(),
                "color": rgba, "colors": [], "indices": [],
            }),
        ),
    };
    e[field] = json!([primitive]);
    e
}

/// A `foxglove.SceneUpdate` that replaces everything on its topic.
fn scene_update(t: f64, entities: Vec<Value>) -> Value {
    json!({
        "deletions": [{ "timestamp": stamp(t), "type": 1, "id": "" }],
        "entities": entities,
    })
}

fn centre_size(lo: [f64; 3], hi: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    let c = std::array::from_fn(|k| 0.5 * (lo[k] + hi[k]));
    let s = std::array::from_fn(|k| hi[k] - lo[k]);
    (c, s)
}

/// The world's box as 12 edges, buildings grey, no-fly zones translucent red.
fn world_entities(replay: &Replay) -> Value {
    let w = &replay.world;
    let corner = |i: usize| -> [f64; 3] {
        std::array::from_fn(|k| if i >> k & 1 == 0 { w.min[k] } else { w.max[k] })
    };
    // Corners differing in one coordinate bit are joined.
    let edges: Vec<[f64; 3]> = (0..8)
        .flat_map(|i| (0..3).map(move |k| (i, i | 1 << k)))
        .filter(|(i, j)| i != j)
        .flat_map(|(i, j)| [corner(i), corner(j)])
        .collect();
    let mut entities = vec![entity(
        0.0,
        WORLD_FRAME,
        "bounds",
        &[],
        Shape::Line(2, edges, 1.0),
        colour("#808080", 1.0),
    )];
    for o in &w.obstacles {
        let (c, s) = centre_size(o.min, o.max);
        let (kind, rgba) = match o.kind {
            ObstacleKind::Building => ("building", colour("#9a9a9a", 0.9)),
            ObstacleKind::NoFly => ("no-fly", colour("#d62728", 0.25)),
        };
        let meta = [("kind", kind.to_string())];
        entities.push(entity(
            0.0,
            WORLD_FRAME,
            &o.name,
            &meta,
            Shape::Cube(c, s),
            rgba,
        ));
    }
    scene_update(0.0, entities)
}

/// Each agent's committed trajectory as a line in its colour.
fn path_entities(replay: &Replay, tracks: &[Track]) -> Value {
    let entities = replay
        .agents
        .iter()
        .zip(tracks)
        .filter_map(|(a, track)| {
            let run = a.run.as_ref()?;
            let points = track.points(PATH_POINTS_PER_CURVE);
            if points.is_empty() {
                return None;
            }
            let meta = [
                ("path", run.path.join(" ")),
                ("arrivals", format!("{:?}", run.arrivals)),
            ];
            let line = Shape::Line(0, points, 2.0);
            Some(entity(
                0.0,
                WORLD_FRAME,
                &a.spec.name,
                &meta,
                line,
                colour(&a.colour, 1.0),
            ))
        })
        .collect();
    scene_update(0.0, entities)
}

/// Each agent's body: a sphere of its radius in its colour, at the origin
/// of its frame (moved by its pose topic).
fn agent_entities(replay: &Replay) -> Value {
    let entities = replay
        .agents
        .iter()
        .map(|a| {
            let meta = agent_metadata(a);
            let body = Shape::Sphere([0.0; 3], 2.0 * a.spec.radius);
            let frame = agent_frame(&a.spec.name);
            entity(
                0.0,
                &frame,
                &a.spec.name,
                &meta,
                body,
                colour(&a.colour, 1.0),
            )
        })
        .collect();
    scene_update(0.0, entities)
}

fn agent_metadata(a: &ReplayAgent) -> Vec<(&'static str, String)> {
    let mut meta = vec![("id", a.spec.id.to_string())];
    match &a.run {
        Some(r) => {
            meta.push(("status", format!("{:?}", r.status)));
            meta.push(("bundle", r.bundle.join(" ")));
            meta.push(("path", r.path.join(" ")));
            meta.push(("finish_time_s", r.finish_time.to_string()));
        }
        None => meta.push(("status", "no result file".into())),
    }
    if let Some(k) = a.killed_at_s {
        meta.push(("killed_at_s", k.to_string()));
    }
    meta
}

/// Agent `frame`'s `foxglove.FrameTransform` at `p`, time `t`.
fn frame_transform(t: f64, frame: &str, p: [f64; 3]) -> Value {
    json!({
        "timestamp": stamp(t), "parent_frame_id": WORLD_FRAME, "child_frame_id": frame,
        "translation": vector(p), "rotation": { "x": 0, "y": 0, "z": 0, "w": 1 },
    })
}

/// The tasks that move (`moving`) or do not, where they are at `t`, in
/// their winner's colour, solid once served.
fn task_entities(replay: &Replay, t: f64, moving: bool) -> Value {
    let entities = replay
        .tasks
        .iter()
        .filter(|task| task.spec.is_moving() == moving)
        .map(|task| {
            let hex = task
                .winner
                .and_then(|w| replay.agents.get(w))
                .map_or(NO_WINNER, |a| a.colour.as_str());
            let served = task.served_at.is_some_and(|s| s <= t);
            let alpha = if served { 1.0 } else { PENDING_ALPHA };
            let meta = [
                (
                    "winner",
                    winner_name(replay, task.winner).unwrap_or("none").into(),
                ),
                ("bid", task.bid.map_or("none".into(), |b| b.to_string())),
                (
                    "served_at",
                    task.served_at.map_or("never".into(), |s| s.to_string()),
                ),
                ("reward", task.spec.reward.to_string()),
            ];
            let marker = Shape::Sphere(task.spec.position_at(t), TASK_MARKER_M);
            entity(
                t,
                WORLD_FRAME,
                &task.spec.name,
                &meta,
                marker,
                colour(hex, alpha),
            )
        })
        .collect();
    scene_update(t, entities)
}

fn winner_name(replay: &Replay, winner: Option<usize>) -> Option<&str> {
    Some(replay.agents.get(winner?)?.spec.name.as_str())
}

/// The moving obstacles that exist at `t`, where they are then.
fn obstacle_entities(replay: &Replay, t: f64) -> Value {
    let entities = replay
        .world
        .moving_obstacles
        .iter()
        .filter_map(|o| {
            let (lo, hi) = o.box_at(t)?;
            let (c, s) = centre_size(lo, hi);
            let rgba = colour("#ff7f0e", 0.8);
            Some(entity(
                t,
                WORLD_FRAME,
                &o.name,
                &[],
                Shape::Cube(c, s),
                rgba,
            ))
        })
        .collect();
    scene_update(t, entities)
}

/// `cbba.TaskStates`: every task's winner, bid and service at `t`.
fn task_states(replay: &Replay, t: f64) -> Value {
    let tasks: Vec<Value> = replay
        .tasks
        .iter()
        .map(|task| {
            json!({
                "name": task.spec.name,
                "winner": task.winner,
                "winner_name": winner_name(replay, task.winner),
                "bid": task.bid,
                "served_at": task.served_at,
                "served": task.served_at.is_some_and(|s| s <= t),
                "conflict": task.conflict,
            })
        })
        .collect();
    json!({ "timestamp": stamp(t), "tasks": tasks })
}

// ---- schemas: the JSON Schema of every message above ----

fn object(title: &str, properties: Value) -> Value {
    let required: Vec<&String> = properties
        .as_object()
        .into_iter()
        .flatten()
        .map(|(k, _)| k)
        .collect();
    json!({ "title": title, "type": "object", "properties": properties, "required": required })
}

fn typed(t: &str) -> Value {
    json!({ "type": t })
}

fn array(items: Value) -> Value {
    json!({ "type": "array", "items": items })
}

fn time_schema(title: &str) -> Value {
    let nsec = json!({ "type": "integer", "minimum": 0, "maximum": 999_999_999 });
    let mut s = object(title, json!({ "sec": typed("integer"), "nsec": nsec }));
    if title == "time" {
        s["properties"]["sec"]["minimum"] = json!(0);
    }
    s
}

fn xyz(title: &str) -> Value {
    let n = typed("number");
    object(title, json!({ "x": n, "y": n, "z": n }))
}

fn quaternion_schema() -> Value {
    let n = typed("number");
    object(
        "foxglove.Quaternion",
        json!({ "x": n, "y": n, "z": n, "w": n }),
    )
}

fn pose_schema() -> Value {
    object(
        "foxglove.Pose",
        json!({ "position": xyz("foxglove.Vector3"), "orientation": quaternion_schema() }),
    )
}

fn colour_schema() -> Value {
    let n = typed("number");
    object("foxglove.Color", json!({ "r": n, "g": n, "b": n, "a": n }))
}

fn enumeration(title: &str, values: &[(&str, u8)]) -> Value {
    let one_of: Vec<Value> = values
        .iter()
        .map(|(name, v)| json!({ "title": name, "const": v }))
        .collect();
    json!({ "title": title, "oneOf": one_of })
}

/// A box or a sphere: pose, size, colour.
fn solid_schema(title: &str) -> Value {
    object(
        title,
        json!({ "pose": pose_schema(), "size": xyz("foxglove.Vector3"), "color": colour_schema() }),
    )
}

fn line_schema() -> Value {
    let kinds = [("LINE_STRIP", 0), ("LINE_LOOP", 1), ("LINE_LIST", 2)];
    object(
        "foxglove.LinePrimitive",
        json!({
            "type": enumeration("foxglove.LineType", &kinds),
            "pose": pose_schema(),
            "thickness": typed("number"),
            "scale_invariant": typed("boolean"),
            "points": array(xyz("foxglove.Point3")),
            "color": colour_schema(),
            "colors": array(colour_schema()),
            "indices": array(json!({ "type": "integer", "minimum": 0 })),
        }),
    )
}

/// `foxglove.SceneUpdate`, with the primitives we publish spelled out and
/// the ones we leave empty (arrows, cylinders, triangles, texts, models)
/// as arrays.
pub fn scene_update_schema() -> Value {
    let key_value = object(
        "foxglove.KeyValuePair",
        json!({ "key": typed("string"), "value": typed("string") }),
    );
    let entity = object(
        "foxglove.SceneEntity",
        json!({
            "timestamp": time_schema("time"),
            "frame_id": typed("string"),
            "id": typed("string"),
            "lifetime": time_schema("duration"),
            "frame_locked": typed("boolean"),
            "metadata": array(key_value),
            "arrows": typed("array"),
            "cubes": array(solid_schema("foxglove.CubePrimitive")),
            "spheres": array(solid_schema("foxglove.SpherePrimitive")),
            "cylinders": typed("array"),
            "lines": array(line_schema()),
            "triangles": typed("array"),
            "texts": typed("array"),
            "models": typed("array"),
        }),
    );
    let kinds = [("MATCHING_ID", 0), ("ALL", 1)];
    let deletion = object(
        "foxglove.SceneEntityDeletion",
        json!({
            "timestamp": time_schema("time"),
            "type": enumeration("foxglove.SceneEntityDeletionType", &kinds),
            "id": typed("string"),
        }),
    );
    object(
        "foxglove.SceneUpdate",
        json!({ "deletions": array(deletion), "entities": array(entity) }),
    )
}

/// `foxglove.FrameTransform`.
pub fn frame_transform_schema() -> Value {
    object(
        "foxglove.FrameTransform",
        json!({
            "timestamp": time_schema("time"),
            "parent_frame_id": typed("string"),
            "child_frame_id": typed("string"),
            "translation": xyz("foxglove.Vector3"),
            "rotation": quaternion_schema(),
        }),
    )
}

/// `cbba.TaskStates`: ours (Foxglove's Raw Messages, Table and Plot panels
/// read any JSON).
pub fn task_states_schema() -> Value {
    let or_null = |t: &str| json!({ "type": [t, "null"] });
    let task = object(
        "cbba.TaskState",
        json!({
            "name": typed("string"),
            "winner": or_null("integer"),
            "winner_name": or_null("string"),
            "bid": or_null("number"),
            "served_at": or_null("number"),
            "served": typed("boolean"),
            "conflict": typed("boolean"),
        }),
    );
    object(
        "cbba.TaskStates",
        json!({ "timestamp": time_schema("time"), "tasks": array(task) }),
    )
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

    #[test]
    fn schemas_require_what_the_messages_hold() {
        // Every message field is declared and required, and nothing more.
        let e = entity(
            0.0,
            WORLD_FRAME,
            "x",
            &[("k", "v".into())],
            Shape::Cube([0.0; 3], [1.0; 3]),
            colour("#ff0000", 1.0),
        );
        let schema = scene_update_schema();
        let entity_schema = &schema["properties"]["entities"]["items"];
        let mut want: Vec<&String> = e.as_object().unwrap().keys().collect();
        let mut got: Vec<&str> = entity_schema["required"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_str().unwrap())
            .collect();
        want.sort();
        got.sort();
        assert_eq!(want, got);
        assert_eq!(e["cubes"][0]["color"]["r"], json!(1.0));
        let tf = frame_transform(0.0, "agents/a", [1.0, 2.0, 3.0]);
        assert_eq!(
            tf.as_object().unwrap().len(),
            frame_transform_schema()["required"]
                .as_array()
                .unwrap()
                .len()
        );
    }
}
