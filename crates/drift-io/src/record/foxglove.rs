//! The Foxglove message types the recorder writes, as JSON, and JSON Schemas describing them.
//!
//! Foxglove's panels recognise a channel by its schema *name* (`foxglove.PoseInFrame`, …), so
//! the names here are Foxglove's. The schema *content* is written here from the message
//! definitions in Foxglove's documentation; it describes exactly the fields these types emit
//! (every one of Foxglove's required fields; optional ones such as `message_id` are left out).
//! Arrays of primitives this crate never emits (arrows, cylinders, triangles, models) are
//! described as arrays of objects only. The tests check every message against its schema.

use serde::Serialize;
use serde_json::{Value, json};

/// A timestamp, `{sec, nsec}`.
#[derive(Debug, Clone, Copy, Serialize, PartialEq, Eq)]
pub(crate) struct Time {
    pub sec: u32,
    pub nsec: u32,
}

impl Time {
    /// From nanoseconds since the start of the run (saturating past 2^32 s).
    pub fn from_nanos(ns: u64) -> Self {
        Self {
            sec: u32::try_from(ns / 1_000_000_000).unwrap_or(u32::MAX),
            nsec: u32::try_from(ns % 1_000_000_000).unwrap_or(0),
        }
    }
}

/// A duration, `{sec, nsec}`.
#[derive(Debug, Clone, Copy, Serialize)]
pub(crate) struct Duration {
    pub sec: i32,
    pub nsec: u32,
}

/// A 3-vector \[m\].
#[derive(Debug, Clone, Copy, Serialize)]
pub(crate) struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// A unit quaternion.
#[derive(Debug, Clone, Copy, Serialize)]
pub(crate) struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Quaternion {
    /// The rotation by `yaw` \[rad\] about +z.
    pub fn from_yaw(yaw: f64) -> Self {
        let (s, c) = (0.5 * yaw).sin_cos();
        Self {
            x: 0.0,
            y: 0.0,
            z: s,
            w: c,
        }
    }

    pub const IDENTITY: Self = Self {
        x: 0.0,
        y: 0.0,
        z: 0.0,
        w: 1.0,
    };
}

/// A position and orientation.
#[derive(Debug, Clone, Copy, Serialize)]
pub(crate) struct Pose {
    pub position: Vector3,
    pub orientation: Quaternion,
}

impl Pose {
    /// At (x, y, z) \[m\] with `yaw` \[rad\] about +z.
    pub fn planar(x: f64, y: f64, z: f64, yaw: f64) -> Self {
        Self {
            position: Vector3 { x, y, z },
            orientation: Quaternion::from_yaw(yaw),
        }
    }
}

/// An RGBA colour, components in \[0, 1\].
#[derive(Debug, Clone, Copy, Serialize)]
pub(crate) struct Color {
    pub r: f64,
    pub g: f64,
    pub b: f64,
    pub a: f64,
}

/// `foxglove.PoseInFrame`.
#[derive(Debug, Serialize)]
pub(crate) struct PoseInFrame<'a> {
    pub timestamp: Time,
    pub frame_id: &'a str,
    pub pose: Pose,
}

/// `foxglove.FrameTransform`: the child frame's pose in the parent frame.
#[derive(Debug, Serialize)]
pub(crate) struct FrameTransform<'a> {
    pub timestamp: Time,
    pub parent_frame_id: &'a str,
    pub child_frame_id: &'a str,
    pub translation: Vector3,
    pub rotation: Quaternion,
}

/// `foxglove.CubePrimitive` and `foxglove.SpherePrimitive` (the same fields).
#[derive(Debug, Serialize)]
pub(crate) struct Solid {
    pub pose: Pose,
    pub size: Vector3,
    pub color: Color,
}

/// `foxglove.Point3` \[m\].
#[derive(Debug, Clone, Copy, Serialize)]
pub(crate) struct Point3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// `foxglove.LineType`.
#[derive(Debug, Clone, Copy)]
pub(crate) enum LineType {
    LineStrip,
    LineLoop,
}

impl Serialize for LineType {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Self::LineStrip => s.serialize_u8(0),
            Self::LineLoop => s.serialize_u8(1),
        }
    }
}

/// `foxglove.LinePrimitive`.
#[derive(Debug, Serialize)]
pub(crate) struct Line {
    #[serde(rename = "type")]
    pub kind: LineType,
    pub pose: Pose,
    pub thickness: f64,
    pub scale_invariant: bool,
    pub points: Vec<Point3>,
    pub color: Color,
    pub colors: [Color; 0],
    pub indices: [u32; 0],
}

/// `foxglove.TextPrimitive`.
#[derive(Debug, Serialize)]
pub(crate) struct Text {
    pub pose: Pose,
    pub billboard: bool,
    pub font_size: f64,
    pub scale_invariant: bool,
    pub color: Color,
    pub text: String,
}

/// `foxglove.SceneEntity`.
#[derive(Debug, Serialize)]
pub(crate) struct SceneEntity<'a> {
    pub timestamp: Time,
    pub frame_id: &'a str,
    pub id: &'a str,
    pub lifetime: Duration,
    pub frame_locked: bool,
    pub metadata: [(); 0],
    pub arrows: [(); 0],
    pub cubes: Vec<Solid>,
    pub spheres: Vec<Solid>,
    pub cylinders: [(); 0],
    pub lines: Vec<Line>,
    pub triangles: [(); 0],
    pub texts: Vec<Text>,
    pub models: [(); 0],
}

impl<'a> SceneEntity<'a> {
    /// An entity with no primitives that lives until replaced.
    pub fn new(timestamp: Time, frame_id: &'a str, id: &'a str, frame_locked: bool) -> Self {
        Self {
            timestamp,
            frame_id,
            id,
            lifetime: Duration { sec: 0, nsec: 0 },
            frame_locked,
            metadata: [],
            arrows: [],
            cubes: Vec::new(),
            spheres: Vec::new(),
            cylinders: [],
            lines: Vec::new(),
            triangles: [],
            texts: Vec::new(),
            models: [],
        }
    }
}

/// `foxglove.SceneUpdate`.
#[derive(Debug, Serialize)]
pub(crate) struct SceneUpdate<'a> {
    pub deletions: [(); 0],
    pub entities: Vec<SceneEntity<'a>>,
}

// ---- JSON Schemas -------------------------------------------------------------------------

fn time(description: &str) -> Value {
    json!({
        "type": "object",
        "title": "time",
        "description": description,
        "properties": {
            "sec": {"type": "integer", "minimum": 0},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}
        },
        "required": ["sec", "nsec"]
    })
}

fn duration(description: &str) -> Value {
    json!({
        "type": "object",
        "title": "duration",
        "description": description,
        "properties": {
            "sec": {"type": "integer"},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}
        },
        "required": ["sec", "nsec"]
    })
}

fn xyz(title: &str, description: &str) -> Value {
    json!({
        "title": title,
        "description": description,
        "type": "object",
        "properties": {
            "x": {"type": "number", "description": "x [m]"},
            "y": {"type": "number", "description": "y [m]"},
            "z": {"type": "number", "description": "z [m]"}
        },
        "required": ["x", "y", "z"]
    })
}

fn quaternion(description: &str) -> Value {
    json!({
        "title": "foxglove.Quaternion",
        "description": description,
        "type": "object",
        "properties": {
            "x": {"type": "number"},
            "y": {"type": "number"},
            "z": {"type": "number"},
            "w": {"type": "number"}
        },
        "required": ["x", "y", "z", "w"]
    })
}

fn pose(description: &str) -> Value {
    json!({
        "title": "foxglove.Pose",
        "description": description,
        "type": "object",
        "properties": {
            "position": xyz("foxglove.Vector3", "Position"),
            "orientation": quaternion("Orientation")
        },
        "required": ["position", "orientation"]
    })
}

fn color(description: &str) -> Value {
    json!({
        "title": "foxglove.Color",
        "description": description,
        "type": "object",
        "properties": {
            "r": {"type": "number", "description": "Red, 0 to 1"},
            "g": {"type": "number", "description": "Green, 0 to 1"},
            "b": {"type": "number", "description": "Blue, 0 to 1"},
            "a": {"type": "number", "description": "Alpha, 0 to 1"}
        },
        "required": ["r", "g", "b", "a"]
    })
}

fn string(description: &str) -> Value {
    json!({"type": "string", "description": description})
}

fn array_of(items: Value, description: &str) -> Value {
    json!({"type": "array", "items": items, "description": description})
}

fn solid(title: &str, description: &str) -> Value {
    json!({
        "title": title,
        "description": description,
        "type": "object",
        "properties": {
            "pose": pose("Centre and orientation"),
            "size": xyz("foxglove.Vector3", "Size along each axis [m]"),
            "color": color("Colour")
        },
        "required": ["pose", "size", "color"]
    })
}

fn unused(title: &str) -> Value {
    json!({
        "type": "array",
        "items": {"title": title, "type": "object"},
        "description": "Not emitted by drift (always empty)"
    })
}

/// The schema of `foxglove.PoseInFrame`.
pub(crate) fn pose_in_frame_schema() -> Value {
    json!({
        "title": "foxglove.PoseInFrame",
        "description": "A timestamped pose in a named frame",
        "type": "object",
        "properties": {
            "timestamp": time("Timestamp of the pose"),
            "frame_id": string("Frame of reference of the pose"),
            "pose": pose("Pose in the frame")
        },
        "required": ["timestamp", "frame_id", "pose"]
    })
}

/// The schema of `foxglove.FrameTransform`.
pub(crate) fn frame_transform_schema() -> Value {
    json!({
        "title": "foxglove.FrameTransform",
        "description": "The pose of a child frame in its parent frame (translation, then rotation)",
        "type": "object",
        "properties": {
            "timestamp": time("Timestamp of the transform"),
            "parent_frame_id": string("Parent frame"),
            "child_frame_id": string("Child frame"),
            "translation": xyz("foxglove.Vector3", "Child origin in the parent frame [m]"),
            "rotation": quaternion("Child orientation in the parent frame")
        },
        "required": ["timestamp", "parent_frame_id", "child_frame_id", "translation", "rotation"]
    })
}

/// The schema of `foxglove.SceneUpdate`.
pub(crate) fn scene_update_schema() -> Value {
    let line = json!({
        "title": "foxglove.LinePrimitive",
        "description": "Points connected by lines",
        "type": "object",
        "properties": {
            "type": {
                "title": "foxglove.LineType",
                "description": "How the points are connected",
                "oneOf": [
                    {"title": "LINE_STRIP", "const": 0, "description": "0-1, 1-2, …"},
                    {"title": "LINE_LOOP", "const": 1, "description": "0-1, 1-2, …, (n-1)-0"},
                    {"title": "LINE_LIST", "const": 2, "description": "0-1, 2-3, …"}
                ]
            },
            "pose": pose("Origin of the points in the entity's frame"),
            "thickness": {"type": "number", "description": "Line thickness"},
            "scale_invariant": {"type": "boolean", "description": "Thickness in pixels (true) or metres (false)"},
            "points": array_of(xyz("foxglove.Point3", "A point [m]"), "Points along the line"),
            "color": color("Colour of the whole line"),
            "colors": array_of(color("Per-point colour"), "Per-point colours (empty: use color)"),
            "indices": array_of(json!({"type": "integer", "minimum": 0}), "Indices into points (empty: all in order)")
        },
        "required": ["type", "pose", "thickness", "scale_invariant", "points", "color", "colors", "indices"]
    });
    let text = json!({
        "title": "foxglove.TextPrimitive",
        "description": "A text label",
        "type": "object",
        "properties": {
            "pose": pose("Centre of the text"),
            "billboard": {"type": "boolean", "description": "Always face the camera"},
            "font_size": {"type": "number", "description": "Font size"},
            "scale_invariant": {"type": "boolean", "description": "Font size in pixels (true) or metres (false)"},
            "color": color("Colour of the text"),
            "text": string("Text")
        },
        "required": ["pose", "billboard", "font_size", "scale_invariant", "color", "text"]
    });
    let entity = json!({
        "title": "foxglove.SceneEntity",
        "description": "A visual element of a 3D scene, made of primitives in one frame",
        "type": "object",
        "properties": {
            "timestamp": time("Timestamp of the entity"),
            "frame_id": string("Frame of reference"),
            "id": string("Identifier; an entity replaces the earlier one with the same id"),
            "lifetime": duration("Lifetime after timestamp; zero: until replaced or deleted"),
            "frame_locked": {"type": "boolean", "description": "Follow frame_id as it moves (true) or stay in the fixed frame (false)"},
            "metadata": {
                "type": "array",
                "items": {
                    "title": "foxglove.KeyValuePair",
                    "type": "object",
                    "properties": {"key": {"type": "string"}, "value": {"type": "string"}},
                    "required": ["key", "value"]
                },
                "description": "Metadata"
            },
            "arrows": unused("foxglove.ArrowPrimitive"),
            "cubes": array_of(solid("foxglove.CubePrimitive", "A cube or box"), "Cubes"),
            "spheres": array_of(solid("foxglove.SpherePrimitive", "A sphere or ellipsoid"), "Spheres"),
            "cylinders": unused("foxglove.CylinderPrimitive"),
            "lines": array_of(line, "Lines"),
            "triangles": unused("foxglove.TriangleListPrimitive"),
            "texts": array_of(text, "Texts"),
            "models": unused("foxglove.ModelPrimitive")
        },
        "required": [
            "timestamp", "frame_id", "id", "lifetime", "frame_locked", "metadata", "arrows",
            "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models"
        ]
    });
    let deletion = json!({
        "title": "foxglove.SceneEntityDeletion",
        "description": "Removes earlier entities",
        "type": "object",
        "properties": {
            "timestamp": time("Only entities older than this are deleted"),
            "type": {
                "title": "foxglove.SceneEntityDeletionType",
                "oneOf": [
                    {"title": "MATCHING_ID", "const": 0, "description": "The entity with this id"},
                    {"title": "ALL", "const": 1, "description": "All entities on the topic"}
                ]
            },
            "id": string("Identifier to match (MATCHING_ID)")
        },
        "required": ["timestamp", "type", "id"]
    });
    json!({
        "title": "foxglove.SceneUpdate",
        "description": "Entities to add or replace, and deletions, in a 3D scene",
        "type": "object",
        "properties": {
            "deletions": array_of(deletion, "Entities to delete"),
            "entities": array_of(entity, "Entities to add or replace")
        },
        "required": ["deletions", "entities"]
    })
}

/// A schema for `value` and every message shaped like it: objects list their keys as
/// properties, numbers are `number` (`integer` when the first value is one), and `null` (how
/// `serde_json` writes NaN) is taken for a number. Keys are not `required`, so that a later
/// message may leave one out.
pub(crate) fn schema_of(value: &Value) -> Value {
    match value {
        Value::Null => json!({"type": "number", "description": "null: NaN or no value"}),
        Value::Bool(_) => json!({"type": "boolean"}),
        Value::Number(n) if n.is_f64() => json!({"type": "number"}),
        Value::Number(_) => json!({"type": "integer"}),
        Value::String(_) => json!({"type": "string"}),
        Value::Array(items) => match items.first() {
            Some(first) => json!({"type": "array", "items": schema_of(first)}),
            None => json!({"type": "array"}),
        },
        Value::Object(map) => {
            let properties: serde_json::Map<String, Value> =
                map.iter().map(|(k, v)| (k.clone(), schema_of(v))).collect();
            json!({"type": "object", "properties": properties})
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A small JSON Schema checker for what these schemas use: `type` (one name), `required`,
    /// `properties`, `items`, `oneOf` of `const`s, `minimum`, `maximum`. `null` passes a
    /// `number` check (serde_json writes NaN as null). Returns the first violation.
    pub(crate) fn check(schema: &Value, value: &Value, at: &str) -> Result<(), String> {
        if let Some(options) = schema.get("oneOf").and_then(Value::as_array)
            && !options.iter().any(|o| o.get("const") == Some(value))
        {
            return Err(format!("{at}: {value} is none of {options:?}"));
        }
        if let Some(ty) = schema.get("type").and_then(Value::as_str) {
            let ok = match ty {
                "object" => value.is_object(),
                "array" => value.is_array(),
                "string" => value.is_string(),
                "boolean" => value.is_boolean(),
                "integer" => value.is_u64() || value.is_i64(),
                "number" => value.is_number() || value.is_null(),
                other => return Err(format!("{at}: unknown type {other}")),
            };
            if !ok {
                return Err(format!("{at}: {value} is not {ty}"));
            }
        }
        if let Some(v) = value.as_f64()
            && (schema
                .get("minimum")
                .and_then(Value::as_f64)
                .is_some_and(|m| v < m)
                || schema
                    .get("maximum")
                    .and_then(Value::as_f64)
                    .is_some_and(|m| v > m))
        {
            return Err(format!("{at}: {v} out of range"));
        }
        if let Some(obj) = value.as_object() {
            for key in schema
                .get("required")
                .and_then(Value::as_array)
                .into_iter()
                .flatten()
            {
                let key = key.as_str().unwrap_or_default();
                if !obj.contains_key(key) {
                    return Err(format!("{at}: missing required {key}"));
                }
            }
            if let Some(props) = schema.get("properties").and_then(Value::as_object) {
                for (k, v) in obj {
                    match props.get(k) {
                        Some(s) => check(s, v, &format!("{at}.{k}"))?,
                        None => return Err(format!("{at}: {k} is not in the schema")),
                    }
                }
            }
        }
        if let (Some(items), Some(arr)) = (schema.get("items"), value.as_array()) {
            for (i, v) in arr.iter().enumerate() {
                check(items, v, &format!("{at}[{i}]"))?;
            }
        }
        Ok(())
    }

    #[test]
    fn quaternion_from_yaw_rotates_about_z() {
        let q = Quaternion::from_yaw(std::f64::consts::FRAC_PI_2);
        assert!((q.z - 0.5f64.sqrt()).abs() < 1e-15 && (q.w - 0.5f64.sqrt()).abs() < 1e-15);
        assert!((q.x.hypot(q.y).hypot(q.z).hypot(q.w) - 1.0).abs() < 1e-15);
    }

    #[test]
    fn time_splits_seconds_and_nanoseconds() {
        assert_eq!(
            Time::from_nanos(12_345_000_000_001),
            Time {
                sec: 12_345,
                nsec: 1
            }
        );
    }

    #[test]
    fn derived_schema_accepts_its_value_and_rejects_other_shapes() {
        let v = json!({"a": 1.5, "b": {"c": 2, "d": [true]}, "e": null, "f": "x"});
        let s = schema_of(&v);
        check(&s, &v, "$").unwrap();
        check(&s, &json!({"a": 2.5, "e": 3.0}), "$").unwrap();
        assert!(check(&s, &json!({"a": "no"}), "$").is_err());
        assert!(check(&s, &json!({"b": {"c": 1.5}}), "$").is_err());
    }

    #[test]
    fn checker_catches_missing_required_fields() {
        let s = pose_in_frame_schema();
        let bad = json!({"timestamp": {"sec": 0, "nsec": 0}, "frame_id": "world"});
        assert!(check(&s, &bad, "$").unwrap_err().contains("pose"));
    }
}
