//! The messages of every topic, as JSON values (docs/mcap.md has the table).

use super::{agent_frame, log_time, POSITION_ROUNDING, WORLD_FRAME};
use crate::model::round;
use crate::{Replay, ReplayAgent};
use cbba_results::Trajectory;
use scenario::ObstacleKind;
use serde_json::{json, Value};

/// The diameter of a task's marker (m): tasks are points.
const TASK_MARKER_M: f64 = 2.0;
/// Points drawn per Bezier curve of a committed path.
const PATH_POINTS_PER_CURVE: usize = 12;
/// A task's marker is this opaque until its winner arrives, then solid.
const PENDING_ALPHA: f64 = 0.35;
/// The colour of a task nobody won.
const NO_WINNER: &str = "#000000";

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
    // Three decimals tell 255 levels apart and keep per-tick messages short.
    let c = |shift: u32| round(f64::from((v >> shift) & 0xff) / 255.0, 1e-3);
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
pub(super) fn world_entities(replay: &Replay) -> Value {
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
pub(super) fn path_entities(replay: &Replay, tracks: &[Trajectory]) -> Value {
    let entities = replay
        .agents
        .iter()
        .zip(tracks)
        .filter_map(|(a, track)| {
            let run = a.run.as_ref()?;
            let points: Vec<[f64; 3]> = track
                .polyline(PATH_POINTS_PER_CURVE)
                .into_iter()
                .map(|p| [p[0], p[1], p[2]])
                .collect();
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
pub(super) fn agent_entities(replay: &Replay) -> Value {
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
pub(super) fn frame_transform(t: f64, frame: &str, p: [f64; 3]) -> Value {
    json!({
        "timestamp": stamp(t), "parent_frame_id": WORLD_FRAME, "child_frame_id": frame,
        "translation": vector(p), "rotation": { "x": 0, "y": 0, "z": 0, "w": 1 },
    })
}

/// The tasks that move (`moving`) or do not, where they are at `t`, in
/// their winner's colour, solid once served.
pub(super) fn task_entities(replay: &Replay, t: f64, moving: bool) -> Value {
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
pub(super) fn obstacle_entities(replay: &Replay, t: f64) -> Value {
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
pub(super) fn task_states(replay: &Replay, t: f64) -> Value {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::foxglove::{frame_transform_schema, scene_update_schema};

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
