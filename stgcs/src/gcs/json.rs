//! `stgcs-problem/1` export and import (field names as in the spec).

use serde_json::{Map, Value};

use super::{GcsProblem, GcsResult};

/// The `format` tag of the export.
pub const FORMAT: &str = "stgcs-problem/1";

/// The problem's fields, `"format"` and `"result"`, as one JSON object.
pub fn export_json(p: &GcsProblem, r: &GcsResult) -> Value {
    let mut obj = match serde_json::to_value(p) {
        Ok(Value::Object(o)) => o,
        _ => Map::new(), // unreachable: plain structs of numbers
    };
    obj.insert("format".into(), Value::String(FORMAT.into()));
    obj.insert(
        "result".into(),
        serde_json::to_value(r).unwrap_or(Value::Null),
    );
    Value::Object(obj)
}

fn object(v: &Value) -> Result<&Map<String, Value>, String> {
    let obj = v
        .as_object()
        .ok_or_else(|| format!("{FORMAT}: expected a JSON object"))?;
    match obj.get("format") {
        Some(Value::String(s)) if s == FORMAT => Ok(obj),
        other => Err(format!(
            "format: expected \"{FORMAT}\", got {}",
            other.map_or("nothing".to_string(), |o| o.to_string())
        )),
    }
}

/// Reads an exported problem (the `"result"` member, if any, is ignored)
/// and validates it; the error names the field.
pub fn import_json(v: &Value) -> Result<GcsProblem, String> {
    let mut obj = object(v)?.clone();
    obj.remove("format");
    obj.remove("result");
    let p: GcsProblem =
        serde_json::from_value(Value::Object(obj)).map_err(|e| format!("{FORMAT}: {e}"))?;
    p.validate()?;
    Ok(p)
}

/// Reads the `"result"` member of an export, if present.
pub fn import_result(v: &Value) -> Result<Option<GcsResult>, String> {
    match object(v)?.get("result") {
        None | Some(Value::Null) => Ok(None),
        Some(r) => serde_json::from_value(r.clone())
            .map(Some)
            .map_err(|e| format!("result: {e}")),
    }
}

macro_rules! inf_as_null {
    ($name:ident, $inf:expr) => {
        /// JSON has no infinities: ±inf is written as null and read back.
        pub(crate) mod $name {
            use serde::{Deserialize, Deserializer, Serializer};
            pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
                if v.is_finite() {
                    s.serialize_f64(*v)
                } else {
                    s.serialize_none()
                }
            }
            pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
                Ok(Option::<f64>::deserialize(d)?.unwrap_or($inf))
            }
        }
    };
}
inf_as_null!(inf_as_null_pos, f64::INFINITY);
inf_as_null!(inf_as_null_neg, f64::NEG_INFINITY);
