//! The JSON Schema of every message: Foxglove's, with the fields the
//! viewers read and our messages hold, all required.

use serde_json::{json, Value};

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
