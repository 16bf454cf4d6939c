//! An MCAP log of a run that opens in Foxglove: the car in a 3D scene with the reference
//! circle, and every trace and telemetry field for the Plot panel.
//!
//! Messages are JSON (`message_encoding` `json`) with `jsonschema` schemas. Each control step
//! ([`McapRecorder::write_step`]) writes, all with log time = publish time = t in nanoseconds:
//!
//! | topic | schema | content |
//! |---|---|---|
//! | `/tf` | `foxglove.FrameTransform` | `world → car` every step; `world → center` (the task centre, identity rotation) at the first step, whenever the centre moves and at least every [`RecorderOptions::keepalive_period`] |
//! | `/car/pose` | `foxglove.PoseInFrame` | the car's pose in `world` (z = 0, yaw ψ about +z) |
//! | `/scene` | `foxglove.SceneUpdate` | entities `reference_circle` (a line loop of [`RecorderOptions::circle_points`] points at radius R, and a label) and `center` (a sphere), both in frame `center`, and `car` (a box of [`RecorderOptions::car_size`] in frame `car`); on a path task, `reference_path` (its polyline, [`RecorderOptions::path`], in frame `world`) instead of the circle and the centre; at the first step, whenever R changes and at least every keep-alive period |
//! | `/telemetry` | `drift.Telemetry` | the controller telemetry passed in, as JSON; its schema is derived from the first message |
//! | `/trace` | `drift.TraceRow` | the [`TraceRow`] |
//!
//! The reference circle lives in the `center` frame and is `frame_locked`, so a moving centre
//! moves it through one small transform per step instead of a new 128-point scene; the scene is
//! re-sent only when the radius changes and once per keep-alive period (so that a seek shows it
//! within a second).
//!
//! The file is written as `<path>.partial` and renamed to `path` by [`McapRecorder::finish`];
//! a recorder dropped without a successful `finish` (an error, a panic) deletes the partial
//! file, so no half-written log is left behind (unless [`RecorderOptions::delete_unfinished`]
//! is off, as on the car, where [`McapRecorder::flush`] bounds what a crash loses, and
//! [`recover`] turns such a partial file into a complete one). Chunks are zstd-compressed (about 10× smaller
//! than raw JSON) and at most [`RecorderOptions::chunk_size`] bytes before compression.
//!
//! NaN values are written as JSON `null` (serde_json's mapping).
//!
//! ```no_run
//! use drift_io::record::McapRecorder;
//! use drift_io::trace::TraceRow;
//! # fn main() -> drift_io::Result<()> {
//! let mut log = McapRecorder::create(std::path::Path::new("run.mcap"))?;
//! log.write_step(&TraceRow { radius_ref: 10.0, ..TraceRow::default() }, &serde_json::json!({"p": 1.0}))?;
//! let counts = log.finish()?;
//! assert_eq!(counts["/trace"], 1);
//! # Ok(())
//! # }
//! ```

mod foxglove;
mod read;
mod recover;

pub use self::read::read_trace;
pub use self::recover::{Recovered, recover};

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mcap::records::{MessageHeader, Metadata};
use mcap::{WriteOptions, Writer};
use serde::{Deserialize, Serialize};

use self::foxglove::{
    Color, FrameTransform, Line, LineType, Point3, Pose, PoseInFrame, Quaternion, SceneEntity,
    SceneUpdate, Solid, Text, Time, Vector3,
};
use crate::trace::TraceRow;
use crate::{Error, Result};

/// Topic of the car pose.
pub const TOPIC_POSE: &str = "/car/pose";
/// Topic of the frame transforms.
pub const TOPIC_TF: &str = "/tf";
/// The colour of the task's reference (circle, its label, path) in the 3D scene.
const REFERENCE_COLOR: Color = Color {
    r: 0.1,
    g: 0.45,
    b: 0.9,
    a: 1.0,
};

/// Topic of the 3D scene (reference circle, centre, car body).
pub const TOPIC_SCENE: &str = "/scene";
/// Topic of the controller telemetry.
pub const TOPIC_TELEMETRY: &str = "/telemetry";
/// Topic of the trace rows.
pub const TOPIC_TRACE: &str = "/trace";
/// Topic of discrete events (the car's safety transitions).
pub const TOPIC_EVENTS: &str = "/events";

/// The fixed frame.
pub const FRAME_WORLD: &str = "world";
/// The car's body frame (x forward, z up).
pub const FRAME_CAR: &str = "car";
/// The task centre's frame (axes parallel to `world`).
pub const FRAME_CENTER: &str = "center";

/// The smallest change of the centre \[m\] or the radius \[m\] that is re-sent.
const CHANGE_TOLERANCE: f64 = 1e-9;

/// How the recorder draws and chunks.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RecorderOptions {
    /// Target size of an MCAP chunk before it is closed \[bytes\]. Default 256 KiB.
    pub chunk_size: u64,
    /// Size of the car's box: length, width, height \[m\]. Default 4.5 × 1.8 × 1.4 (a full-size
    /// car); set it from the vehicle for the RC car.
    pub car_size: [f64; 3],
    /// Points of the reference circle's line loop \[-\]. Default 128.
    pub circle_points: usize,
    /// Longest interval between two sends of the centre transform and the scene \[s\].
    /// Default 1.
    pub keepalive_period: f64,
    /// Whether a recorder dropped without a successful `finish` deletes its partial file.
    /// Default true (a simulation writes all or nothing); the car keeps it (a crash's log is
    /// the one worth reading).
    pub delete_unfinished: bool,
    /// A path task's polyline, world frame \[m\], drawn as the entity `reference_path`;
    /// empty (the default) for none. A path's rows have no circle, whose entities are then
    /// left out.
    pub path: Vec<[f64; 2]>,
    /// Whether `path` closes on itself (drawn as a loop). Default false.
    pub path_closed: bool,
}

impl Default for RecorderOptions {
    fn default() -> Self {
        Self {
            chunk_size: 256 * 1024,
            car_size: [4.5, 1.8, 1.4],
            circle_points: 128,
            keepalive_period: 1.0,
            delete_unfinished: true,
            path: Vec::new(),
            path_closed: false,
        }
    }
}

impl RecorderOptions {
    /// The defaults with the car drawn to `params`' size: a box around the wheelbase with
    /// overhangs of 30 % of it, 40 % of its length wide, 30 % tall.
    #[must_use]
    pub fn for_vehicle(params: &drift_model::VehicleParams) -> Self {
        let length = 1.6 * params.wheelbase();
        Self {
            car_size: [length, 0.4 * length, 0.3 * length],
            ..Self::default()
        }
    }
}

/// The topics in the order of [`McapRecorder::counts`]'s internal array.
const TOPICS: [&str; 6] = [
    TOPIC_TF,
    TOPIC_POSE,
    TOPIC_SCENE,
    TOPIC_TELEMETRY,
    TOPIC_TRACE,
    TOPIC_EVENTS,
];
const TF: usize = 0;
const POSE: usize = 1;
const SCENE: usize = 2;
const TELEMETRY: usize = 3;
const TRACE: usize = 4;
const EVENTS: usize = 5;

/// What was last sent of something re-sent on change: the value and the time \[ns\].
#[derive(Debug, Clone, Copy)]
struct Sent<T> {
    value: T,
    at: u64,
}

/// Writes a Foxglove-ready MCAP log, one [`write_step`](Self::write_step) per control step.
pub struct McapRecorder {
    writer: Option<Writer<BufWriter<File>>>,
    path: PathBuf,
    partial: PathBuf,
    options: RecorderOptions,
    /// Channel ids by topic index; `None` until added (telemetry, events) or when not written.
    channels: [Option<u16>; 6],
    /// Whether the telemetry channel has been decided (added, or skipped for `null`).
    telemetry_decided: bool,
    counts: [u64; 6],
    center_sent: Option<Sent<(f64, f64)>>,
    scene_sent: Option<Sent<f64>>,
    /// Reused serialisation buffer.
    buf: Vec<u8>,
}

impl McapRecorder {
    /// Starts a log at `path` with the default [`RecorderOptions`].
    ///
    /// # Errors
    /// [`Error::Io`] if `<path>.partial` cannot be created, [`Error::Mcap`] if the header
    /// cannot be written.
    pub fn create(path: &Path) -> Result<Self> {
        Self::with_options(path, RecorderOptions::default())
    }

    /// Starts a log at `path`.
    ///
    /// # Errors
    /// [`Error::Io`] if `<path>.partial` cannot be created, [`Error::Mcap`] if the header
    /// cannot be written.
    pub fn with_options(path: &Path, options: RecorderOptions) -> Result<Self> {
        let partial = partial_path(path);
        let file = File::create(&partial).map_err(|source| Error::Io {
            path: partial.clone(),
            source,
        })?;
        let mut recorder = Self {
            writer: None,
            path: path.to_path_buf(),
            partial,
            options,
            channels: [None; 6],
            telemetry_decided: false,
            counts: [0; 6],
            center_sent: None,
            scene_sent: None,
            buf: Vec::with_capacity(8 * 1024),
        };
        // From here on, an early return drops `recorder`, which deletes the partial file.
        let writer = WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(recorder.options.chunk_size))
            .profile("")
            .create(BufWriter::with_capacity(1 << 20, file))
            .map_err(|e| recorder.mcap_error(e))?;
        recorder.writer = Some(writer);
        let fixed: [(usize, &str, serde_json::Value); 4] = [
            (
                TF,
                "foxglove.FrameTransform",
                foxglove::frame_transform_schema(),
            ),
            (
                POSE,
                "foxglove.PoseInFrame",
                foxglove::pose_in_frame_schema(),
            ),
            (
                SCENE,
                "foxglove.SceneUpdate",
                foxglove::scene_update_schema(),
            ),
            (
                TRACE,
                "drift.TraceRow",
                trace_schema(&serde_json::to_value(TraceRow::default()).unwrap_or_default()),
            ),
        ];
        for (index, name, schema) in fixed {
            let id = recorder.add_channel(TOPICS[index], name, &schema)?;
            recorder.channels[index] = Some(id);
        }
        Ok(recorder)
    }

    /// The final path of the log (the file is at `<path>.partial` until [`finish`](Self::finish)).
    #[must_use]
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Messages written so far, by topic (every topic of a step listed, zero included;
    /// `/events` once an event was written).
    #[must_use]
    pub fn counts(&self) -> BTreeMap<String, u64> {
        TOPICS
            .iter()
            .zip(self.counts)
            .enumerate()
            .filter(|(index, _)| *index != EVENTS || self.channels[EVENTS].is_some())
            .map(|(_, (topic, n))| ((*topic).to_owned(), n))
            .collect()
    }

    /// Writes one control step: the transforms, the pose, the scene when due, `telemetry` on
    /// `/telemetry` and `row` on `/trace`, all stamped `row.t`.
    ///
    /// `telemetry` may be any [`Serialize`] value; the channel's schema is derived from the
    /// first one. A telemetry that serialises to `null` (such as `()`) writes no `/telemetry`
    /// message at all, for the whole log.
    ///
    /// # Errors
    /// [`Error::Io`] (kind `InvalidInput`) if `row.t` is negative or not finite; [`Error::Io`]
    /// if `telemetry` cannot be serialised; [`Error::Mcap`] if writing fails (the log is
    /// unusable after that and is deleted when the recorder is dropped).
    pub fn write_step<T: Serialize>(&mut self, row: &TraceRow, telemetry: &T) -> Result<()> {
        let ns = self.nanos(row.t)?;
        let stamp = Time::from_nanos(ns);
        let period = seconds_to_nanos(self.options.keepalive_period);

        self.write_json(
            TF,
            ns,
            &FrameTransform {
                timestamp: stamp,
                parent_frame_id: FRAME_WORLD,
                child_frame_id: FRAME_CAR,
                translation: Vector3 {
                    x: row.x,
                    y: row.y,
                    z: 0.0,
                },
                rotation: Quaternion::from_yaw(row.yaw),
            },
        )?;
        let center = (row.center_x, row.center_y);
        if due(self.center_sent, ns, period, |c| {
            (c.0 - center.0).abs() > CHANGE_TOLERANCE || (c.1 - center.1).abs() > CHANGE_TOLERANCE
        }) {
            self.write_json(
                TF,
                ns,
                &FrameTransform {
                    timestamp: stamp,
                    parent_frame_id: FRAME_WORLD,
                    child_frame_id: FRAME_CENTER,
                    translation: Vector3 {
                        x: center.0,
                        y: center.1,
                        z: 0.0,
                    },
                    rotation: Quaternion::IDENTITY,
                },
            )?;
            self.center_sent = Some(Sent {
                value: center,
                at: ns,
            });
        }
        self.write_json(
            POSE,
            ns,
            &PoseInFrame {
                timestamp: stamp,
                frame_id: FRAME_WORLD,
                pose: Pose::planar(row.x, row.y, 0.0, row.yaw),
            },
        )?;
        let radius = row.radius_ref;
        if due(self.scene_sent, ns, period, |r| {
            (r - radius).abs() > CHANGE_TOLERANCE || r.is_nan() != radius.is_nan()
        }) {
            let scene = self.scene(stamp, radius);
            self.write_json(SCENE, ns, &scene)?;
            self.scene_sent = Some(Sent {
                value: radius,
                at: ns,
            });
        }

        if !self.telemetry_decided {
            self.telemetry_decided = true;
            let value = serde_json::to_value(telemetry).map_err(|e| self.json_error(e))?;
            if !value.is_null() {
                let id = self.add_channel(
                    TOPIC_TELEMETRY,
                    "drift.Telemetry",
                    &telemetry_schema(&value),
                )?;
                self.channels[TELEMETRY] = Some(id);
            }
        }
        if self.channels[TELEMETRY].is_some() {
            self.write_json(TELEMETRY, ns, telemetry)?;
        }
        self.write_json(TRACE, ns, row)
    }

    /// Writes `event` on `/events` at `t` \[s\]; the channel's schema is derived from the first
    /// event (every event should serialise to the same shape).
    ///
    /// # Errors
    /// As [`write_step`](Self::write_step).
    pub fn write_event<T: Serialize>(&mut self, t: f64, event: &T) -> Result<()> {
        let ns = self.nanos(t)?;
        if self.channels[EVENTS].is_none() {
            let value = serde_json::to_value(event).map_err(|e| self.json_error(e))?;
            let id = self.add_channel(TOPIC_EVENTS, "drift.Event", &foxglove::schema_of(&value))?;
            self.channels[EVENTS] = Some(id);
        }
        self.write_json(EVENTS, ns, event)
    }

    /// Closes the open chunk and hands every byte to the OS: a process killed after this
    /// leaves a log readable up to here (reliability.md §3.2 L1).
    ///
    /// # Errors
    /// [`Error::Mcap`] if writing fails.
    pub fn flush(&mut self) -> Result<()> {
        let result = self.writer_mut()?.flush();
        result.map_err(|e| self.mcap_error(e))
    }

    /// Writes an MCAP metadata record (for example the scenario's name and settings).
    ///
    /// # Errors
    /// [`Error::Mcap`] if writing fails.
    pub fn write_metadata(&mut self, name: &str, entries: BTreeMap<String, String>) -> Result<()> {
        let record = Metadata {
            name: name.to_owned(),
            metadata: entries,
        };
        let result = self.writer_mut()?.write_metadata(&record);
        result.map_err(|e| self.mcap_error(e))
    }

    /// Finishes the log (summary, indexes, footer), flushes it and renames `<path>.partial`
    /// to `path`. Returns the message counts per topic.
    ///
    /// # Errors
    /// [`Error::Mcap`] or [`Error::Io`] naming the file; the partial file is deleted.
    pub fn finish(mut self) -> Result<BTreeMap<String, u64>> {
        let mut writer = self.writer.take().ok_or_else(|| self.finished_error())?;
        if let Err(e) = writer.finish() {
            return Err(self.mcap_error(e));
        }
        let file = writer.into_inner().into_inner().map_err(|e| Error::Io {
            path: self.partial.clone(),
            source: e.into_error(),
        })?;
        drop(file);
        std::fs::rename(&self.partial, &self.path).map_err(|source| Error::Io {
            path: self.path.clone(),
            source,
        })?;
        // Renamed: there is no partial file left for `drop` to delete.
        self.partial = PathBuf::new();
        Ok(self.counts())
    }

    fn scene(&self, stamp: Time, radius: f64) -> SceneUpdate<'static> {
        let n = self.options.circle_points.max(3);
        let mut circle = SceneEntity::new(stamp, FRAME_CENTER, "reference_circle", true);
        let r = if radius.is_finite() { radius } else { 0.0 };
        let step = std::f64::consts::TAU / f64::from(u32::try_from(n).unwrap_or(u32::MAX));
        let points = (0..n)
            .map(|i| {
                let a = step * f64::from(u32::try_from(i).unwrap_or(0));
                Point3 {
                    x: r * a.cos(),
                    y: r * a.sin(),
                    z: 0.0,
                }
            })
            .collect();
        circle.lines.push(Line {
            kind: LineType::LineLoop,
            pose: Pose::planar(0.0, 0.0, 0.0, 0.0),
            thickness: 3.0,
            scale_invariant: true,
            points,
            color: REFERENCE_COLOR,
            colors: [],
            indices: [],
        });
        circle.texts.push(Text {
            pose: Pose::planar(0.0, r, 0.5, 0.0),
            billboard: true,
            font_size: 14.0,
            scale_invariant: true,
            color: REFERENCE_COLOR,
            text: format!("R_ref = {radius:.2} m"),
        });
        let mut center = SceneEntity::new(stamp, FRAME_CENTER, "center", true);
        center.spheres.push(Solid {
            pose: Pose::planar(0.0, 0.0, 0.0, 0.0),
            size: Vector3 {
                x: 0.4,
                y: 0.4,
                z: 0.4,
            },
            color: Color {
                r: 0.9,
                g: 0.2,
                b: 0.2,
                a: 1.0,
            },
        });
        let [length, width, height] = self.options.car_size;
        let mut car = SceneEntity::new(stamp, FRAME_CAR, "car", true);
        car.cubes.push(Solid {
            pose: Pose::planar(0.0, 0.0, 0.5 * height, 0.0),
            size: Vector3 {
                x: length,
                y: width,
                z: height,
            },
            color: Color {
                r: 0.95,
                g: 0.6,
                b: 0.1,
                a: 0.85,
            },
        });
        let mut entities = Vec::with_capacity(3);
        if radius.is_finite() {
            entities.extend([circle, center]);
        }
        if !self.options.path.is_empty() {
            let mut path = SceneEntity::new(stamp, FRAME_WORLD, "reference_path", true);
            path.lines.push(Line {
                kind: if self.options.path_closed {
                    LineType::LineLoop
                } else {
                    LineType::LineStrip
                },
                pose: Pose::planar(0.0, 0.0, 0.0, 0.0),
                thickness: 3.0,
                scale_invariant: true,
                points: self
                    .options
                    .path
                    .iter()
                    .map(|p| Point3 {
                        x: p[0],
                        y: p[1],
                        z: 0.0,
                    })
                    .collect(),
                color: REFERENCE_COLOR,
                colors: [],
                indices: [],
            });
            entities.push(path);
        }
        entities.push(car);
        SceneUpdate {
            deletions: [],
            entities,
        }
    }

    fn add_channel(&mut self, topic: &str, name: &str, schema: &serde_json::Value) -> Result<u16> {
        let data = serde_json::to_vec(schema).map_err(|e| self.json_error(e))?;
        let writer = self.writer_mut()?;
        let result = writer
            .add_schema(name, "jsonschema", &data)
            .and_then(|sid| writer.add_channel(sid, topic, "json", &BTreeMap::new()));
        result.map_err(|e| self.mcap_error(e))
    }

    fn write_json<T: Serialize + ?Sized>(&mut self, index: usize, ns: u64, msg: &T) -> Result<()> {
        let Some(channel_id) = self.channels[index] else {
            return Ok(());
        };
        self.buf.clear();
        if let Err(e) = serde_json::to_writer(&mut self.buf, msg) {
            return Err(self.json_error(e));
        }
        let header = MessageHeader {
            channel_id,
            // MCAP sequence numbers are u32 and may wrap.
            sequence: (self.counts[index] & u64::from(u32::MAX)) as u32,
            log_time: ns,
            publish_time: ns,
        };
        let Some(writer) = self.writer.as_mut() else {
            return Err(self.finished_error());
        };
        if let Err(e) = writer.write_to_known_channel(&header, &self.buf) {
            return Err(self.mcap_error(e));
        }
        self.counts[index] += 1;
        Ok(())
    }

    fn writer_mut(&mut self) -> Result<&mut Writer<BufWriter<File>>> {
        self.writer
            .as_mut()
            .ok_or_else(|| unreachable_error(&self.partial))
    }

    fn nanos(&self, t: f64) -> Result<u64> {
        if !(t.is_finite() && t >= 0.0) {
            return Err(Error::Io {
                path: self.partial.clone(),
                source: std::io::Error::new(
                    std::io::ErrorKind::InvalidInput,
                    format!("time {t} s is not a valid log time (finite, ≥ 0)"),
                ),
            });
        }
        Ok(seconds_to_nanos(t))
    }

    fn mcap_error(&self, source: mcap::McapError) -> Error {
        Error::Mcap {
            path: self.partial.clone(),
            source,
        }
    }

    fn json_error(&self, e: serde_json::Error) -> Error {
        Error::Io {
            path: self.partial.clone(),
            source: e.into(),
        }
    }

    fn finished_error(&self) -> Error {
        unreachable_error(&self.partial)
    }
}

impl std::fmt::Debug for McapRecorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("McapRecorder")
            .field("path", &self.path)
            .field("open", &self.writer.is_some())
            .field("counts", &self.counts())
            .finish_non_exhaustive()
    }
}

impl Drop for McapRecorder {
    fn drop(&mut self) {
        if self.partial.as_os_str().is_empty() {
            return;
        }
        // Not finished: close the writer (its own drop tries to finish) and delete the file,
        // unless the options keep it.
        drop(self.writer.take());
        if self.options.delete_unfinished {
            let _ = std::fs::remove_file(&self.partial);
        }
    }
}

/// `path` with `.partial` appended to its file name.
fn partial_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".partial");
    path.with_file_name(name)
}

/// Seconds to nanoseconds, rounded, saturating (negative and NaN give 0).
fn seconds_to_nanos(t: f64) -> u64 {
    // `as` saturates for floats: NaN and negatives become 0, huge values u64::MAX.
    (t * 1e9).round() as u64
}

/// Whether something last sent as `sent` is due again at `now`: never sent, changed, or
/// older than `period`.
fn due<T: Copy>(sent: Option<Sent<T>>, now: u64, period: u64, changed: impl Fn(T) -> bool) -> bool {
    match sent {
        None => true,
        Some(s) => changed(s.value) || now.saturating_sub(s.at) >= period,
    }
}

/// The error for use after `finish` (which consumes the recorder, so only reachable through
/// a bug).
fn unreachable_error(path: &Path) -> Error {
    Error::Io {
        path: path.to_path_buf(),
        source: std::io::Error::other("the MCAP writer is already closed"),
    }
}

/// The `/trace` schema: every [`TraceRow`] field as a number, with its unit.
fn trace_schema(row: &serde_json::Value) -> serde_json::Value {
    let mut schema = foxglove::schema_of(row);
    describe(
        &mut schema,
        TraceRow::COLUMNS.iter().map(|c| (c.name, c.description)),
    );
    title(
        &mut schema,
        "drift.TraceRow",
        "One control step of the drift controller (`drift run` or `drift-onboard`)",
    );
    schema
}

/// The `/telemetry` schema: the first message's shape, titled, with the fields of the
/// controller's [`Telemetry`](drift_control::Telemetry) described (with their units) wherever
/// one appears in it: the whole message in simulation, its `controller` on the car.
fn telemetry_schema(value: &serde_json::Value) -> serde_json::Value {
    fn visit(schema: &mut serde_json::Value) {
        let Some(props) = schema
            .get_mut("properties")
            .and_then(serde_json::Value::as_object_mut)
        else {
            return;
        };
        let fields = &drift_control::Telemetry::FIELDS;
        let is_telemetry =
            props.len() == fields.len() && fields.iter().all(|(name, _)| props.contains_key(*name));
        for p in props.values_mut() {
            visit(p);
        }
        if is_telemetry {
            describe(schema, fields.iter().copied());
        }
    }
    let mut schema = foxglove::schema_of(value);
    visit(&mut schema);
    title(
        &mut schema,
        "drift.Telemetry",
        "The controller's signals of one control step",
    );
    schema
}

/// Gives `schema`'s properties named in `fields` their descriptions.
fn describe<'a>(schema: &mut serde_json::Value, fields: impl Iterator<Item = (&'a str, &'a str)>) {
    if let Some(props) = schema
        .get_mut("properties")
        .and_then(serde_json::Value::as_object_mut)
    {
        for (name, description) in fields {
            if let Some(p) = props
                .get_mut(name)
                .and_then(serde_json::Value::as_object_mut)
            {
                p.insert("description".to_owned(), description.into());
            }
        }
    }
}

/// Sets `schema`'s title and description.
fn title(schema: &mut serde_json::Value, title: &str, description: &str) {
    if let Some(obj) = schema.as_object_mut() {
        obj.insert("title".to_owned(), title.into());
        obj.insert("description".to_owned(), description.into());
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::{Value, json};

    /// `n` rows at 100 Hz on a 10 m circle whose centre jumps by 1 m at 0.5 s and whose radius
    /// changes to 12 m at 1.25 s.
    fn rows(n: u32) -> Vec<TraceRow> {
        (0..n)
            .map(|i| {
                let t = f64::from(i) * 0.01;
                let cx = if t < 0.5 { 0.0 } else { 1.0 };
                let r = if t < 1.25 { 10.0 } else { 12.0 };
                TraceRow {
                    t,
                    x: cx + r * (0.3 * t).cos(),
                    y: r * (0.3 * t).sin(),
                    yaw: 0.3 * t + 1.5,
                    radius_ref: r,
                    center_x: cx,
                    kappa_est: if i < 5 { f64::NAN } else { 0.1 },
                    ..TraceRow::default()
                }
            })
            .collect()
    }

    #[derive(Serialize)]
    struct Telemetry {
        step: u32,
        beta_error: f64,
        mode: &'static str,
        pid: [f64; 3],
    }

    /// Reads a log back with the mcap crate: messages per topic, and the schemas by topic.
    fn read_back(path: &Path) -> (BTreeMap<String, u64>, BTreeMap<String, Value>, Vec<u64>) {
        let bytes = std::fs::read(path).unwrap();
        let mut counts = BTreeMap::new();
        let mut schemas = BTreeMap::new();
        let mut tf_times = Vec::new();
        for msg in mcap::MessageStream::new(&bytes).unwrap() {
            let msg = msg.unwrap();
            let topic = msg.channel.topic.clone();
            assert_eq!(msg.channel.message_encoding, "json");
            let schema = msg.channel.schema.as_ref().unwrap();
            assert_eq!(schema.encoding, "jsonschema");
            let schema: Value = serde_json::from_slice(&schema.data).unwrap();
            let value: Value = serde_json::from_slice(&msg.data).unwrap();
            foxglove::tests::check(&schema, &value, &topic).unwrap();
            assert_eq!(msg.log_time, msg.publish_time);
            if topic == TOPIC_TF {
                tf_times.push(msg.log_time);
            }
            *counts.entry(topic.clone()).or_insert(0) += 1;
            schemas.insert(topic, schema);
        }
        (counts, schemas, tf_times)
    }

    /// The controller's telemetry is described like the trace: a title, and every field's
    /// description with its unit, in simulation (the whole message) and on the car (its
    /// `controller`).
    #[test]
    fn the_telemetry_schema_describes_every_field_of_the_controllers_telemetry() {
        #[derive(Serialize)]
        struct Car {
            loop_time: f64,
            controller: drift_control::Telemetry,
        }
        let dir = tempfile::tempdir().unwrap();
        let sim = dir.path().join("sim.mcap");
        let car = dir.path().join("car.mcap");
        let telemetry = drift_control::Telemetry::default();
        let mut rec = McapRecorder::create(&sim).unwrap();
        rec.write_step(&rows(1)[0], &telemetry).unwrap();
        rec.finish().unwrap();
        let mut rec = McapRecorder::create(&car).unwrap();
        let car_telemetry = Car {
            loop_time: 0.0,
            controller: telemetry,
        };
        rec.write_step(&rows(1)[0], &car_telemetry).unwrap();
        rec.finish().unwrap();

        let (_, sim_schemas, _) = read_back(&sim);
        let (_, car_schemas, _) = read_back(&car);
        for (schema, at) in [
            (&sim_schemas[TOPIC_TELEMETRY], ""),
            (&car_schemas[TOPIC_TELEMETRY], "controller"),
        ] {
            assert_eq!(schema["title"], "drift.Telemetry");
            assert!(schema["description"].is_string());
            let described = if at.is_empty() {
                schema
            } else {
                &schema["properties"][at]
            };
            let props = described["properties"].as_object().unwrap();
            assert_eq!(props.len(), drift_control::Telemetry::FIELDS.len());
            for (name, p) in props {
                let description = p["description"].as_str().unwrap_or_default();
                assert!(description.contains('['), "{at}.{name}: {description}");
            }
        }
        // Not a controller telemetry: no descriptions made up.
        assert!(car_schemas[TOPIC_TELEMETRY]["properties"]["loop_time"]["description"].is_null());
    }

    /// A process killed after a flush (modelled by forgetting the recorder: no destructor, no
    /// finish) leaves every message before the flush readable, the events included.
    #[test]
    fn a_killed_writer_keeps_everything_before_its_last_flush() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("car.mcap");
        let options = RecorderOptions {
            delete_unfinished: false,
            ..RecorderOptions::default()
        };
        let mut rec = McapRecorder::with_options(&path, options).unwrap();
        let rows = rows(250);
        for row in &rows[..200] {
            rec.write_step(row, &()).unwrap();
        }
        rec.write_event(1.99, &serde_json::json!({"to": "stopped"}))
            .unwrap();
        rec.flush().unwrap();
        for row in &rows[200..] {
            rec.write_step(row, &()).unwrap();
        }
        std::mem::forget(rec);

        let bytes = std::fs::read(dir.path().join("car.mcap.partial")).unwrap();
        let mut traces = 0;
        let mut events = 0;
        for msg in mcap::MessageStream::new(&bytes).unwrap() {
            let Ok(msg) = msg else { break };
            match msg.channel.topic.as_str() {
                TOPIC_TRACE => traces += 1,
                TOPIC_EVENTS => events += 1,
                _ => {}
            }
        }
        assert!(traces >= 200, "{traces} trace rows readable");
        assert_eq!(events, 1);
    }

    #[test]
    fn an_unfinished_log_is_kept_when_asked() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("car.mcap");
        let options = RecorderOptions {
            delete_unfinished: false,
            ..RecorderOptions::default()
        };
        let mut rec = McapRecorder::with_options(&path, options).unwrap();
        rec.write_step(&rows(1)[0], &()).unwrap();
        drop(rec);
        assert!(dir.path().join("car.mcap.partial").exists());
    }

    #[test]
    fn log_reads_back_with_the_counts_written() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.mcap");
        let options = RecorderOptions {
            chunk_size: 16 * 1024,
            ..RecorderOptions::default()
        };
        let mut rec = McapRecorder::with_options(&path, options).unwrap();
        assert!(dir.path().join("run.mcap.partial").exists());
        let rows = rows(250); // 2.5 s
        for (i, row) in rows.iter().enumerate() {
            let tel = Telemetry {
                step: u32::try_from(i).unwrap(),
                beta_error: if i == 0 { f64::NAN } else { 0.01 },
                mode: "drift",
                pid: [1.0, 2.0, 3.0],
            };
            rec.write_step(row, &tel).unwrap();
        }
        let written = rec.counts();
        let counts = rec.finish().unwrap();
        assert_eq!(counts, written);
        assert!(path.exists());
        assert!(!dir.path().join("run.mcap.partial").exists());

        // Centre tf at 0, at the jump (0.5 s), then keep-alive at 1.5 s and 2.5 s is past the
        // end (2.49 s): 3. Scene at 0, 1 s, the radius change at 1.25 s, and 2.25 s: 4.
        assert_eq!(counts[TOPIC_TF], 250 + 3);
        assert_eq!(counts[TOPIC_POSE], 250);
        assert_eq!(counts[TOPIC_SCENE], 4);
        assert_eq!(counts[TOPIC_TELEMETRY], 250);
        assert_eq!(counts[TOPIC_TRACE], 250);

        let (read, schemas, tf_times) = read_back(&path);
        assert_eq!(read, counts);
        assert!(tf_times.windows(2).all(|w| w[0] <= w[1]));
        assert_eq!(schemas[TOPIC_POSE]["title"], "foxglove.PoseInFrame");
        let tel = &schemas[TOPIC_TELEMETRY]["properties"];
        assert_eq!(tel["step"]["type"], "integer");
        assert_eq!(tel["beta_error"]["type"], "number");
        assert_eq!(tel["pid"]["items"]["type"], "number");

        // The summary agrees, and chunks are bounded.
        let bytes = std::fs::read(&path).unwrap();
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        let stats = summary.stats.unwrap();
        assert_eq!(stats.message_count, counts.values().sum::<u64>());
        assert_eq!(stats.message_end_time, 2_490_000_000);
        assert!(stats.chunk_count > 1);
        for ci in &summary.chunk_indexes {
            assert!(
                ci.uncompressed_size <= 16 * 1024 + 8 * 1024,
                "{}",
                ci.uncompressed_size
            );
        }
    }

    #[test]
    fn a_path_task_draws_its_polyline_and_no_circle() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("path.mcap");
        let options = RecorderOptions {
            path: vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]],
            ..RecorderOptions::default()
        };
        let mut rec = McapRecorder::with_options(&path, options).unwrap();
        let row = TraceRow {
            center_x: f64::NAN,
            center_y: f64::NAN,
            radius_ref: f64::NAN,
            lateral_error: 0.2,
            ..TraceRow::default()
        };
        rec.write_step(&row, &()).unwrap();
        rec.finish().unwrap();
        let (counts, _, _) = read_back(&path);
        assert_eq!(counts[TOPIC_SCENE], 1);
        let bytes = std::fs::read(&path).unwrap();
        for msg in mcap::MessageStream::new(&bytes).unwrap() {
            let msg = msg.unwrap();
            if msg.channel.topic != TOPIC_SCENE {
                continue;
            }
            let v: Value = serde_json::from_slice(&msg.data).unwrap();
            let entities = v["entities"].as_array().unwrap();
            let ids: Vec<&str> = entities.iter().map(|e| e["id"].as_str().unwrap()).collect();
            assert_eq!(ids, ["reference_path", "car"]);
            let line = &entities[0]["lines"][0];
            assert_eq!(line["type"], 0, "an open path is a line strip");
            assert_eq!(line["points"].as_array().unwrap().len(), 3);
            assert_eq!(entities[0]["frame_id"], "world");
        }
    }

    #[test]
    fn messages_carry_the_pose_and_the_trace() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("pose.mcap");
        let mut rec = McapRecorder::create(&path).unwrap();
        let row = TraceRow {
            t: 1.5,
            x: 3.0,
            y: -4.0,
            yaw: std::f64::consts::PI,
            radius_ref: 10.0,
            kappa_est: f64::NAN,
            ..TraceRow::default()
        };
        rec.write_step(&row, &()).unwrap();
        let counts = rec.finish().unwrap();
        assert_eq!(counts[TOPIC_TELEMETRY], 0, "unit telemetry writes nothing");

        let bytes = std::fs::read(&path).unwrap();
        let mut seen = 0;
        for msg in mcap::MessageStream::new(&bytes).unwrap() {
            let msg = msg.unwrap();
            assert_eq!(msg.log_time, 1_500_000_000);
            let v: Value = serde_json::from_slice(&msg.data).unwrap();
            match msg.channel.topic.as_str() {
                TOPIC_POSE => {
                    assert_eq!(v["frame_id"], "world");
                    assert_eq!(v["timestamp"], json!({"sec": 1, "nsec": 500_000_000}));
                    assert_eq!(
                        v["pose"]["position"],
                        json!({"x": 3.0, "y": -4.0, "z": 0.0})
                    );
                    assert!((v["pose"]["orientation"]["z"].as_f64().unwrap() - 1.0).abs() < 1e-15);
                    seen += 1;
                }
                TOPIC_TRACE => {
                    assert_eq!(v["x"], 3.0);
                    assert!(v["kappa_est"].is_null(), "NaN is written as null");
                    seen += 1;
                }
                TOPIC_SCENE => {
                    let entities = v["entities"].as_array().unwrap();
                    let ids: Vec<&str> =
                        entities.iter().map(|e| e["id"].as_str().unwrap()).collect();
                    assert_eq!(ids, ["reference_circle", "center", "car"]);
                    let pts = entities[0]["lines"][0]["points"].as_array().unwrap();
                    assert_eq!(pts.len(), 128);
                    for p in pts {
                        let r = p["x"].as_f64().unwrap().hypot(p["y"].as_f64().unwrap());
                        assert!((r - 10.0).abs() < 1e-12);
                    }
                    assert_eq!(entities[2]["frame_id"], "car");
                    assert_eq!(entities[2]["cubes"][0]["size"]["x"], 4.5);
                    seen += 1;
                }
                TOPIC_TF => {
                    let child = v["child_frame_id"].as_str().unwrap();
                    assert_eq!(v["parent_frame_id"], "world");
                    assert!(child == "car" || child == "center");
                    seen += 1;
                }
                other => panic!("unexpected topic {other}"),
            }
        }
        assert_eq!(seen, 5);
    }

    #[test]
    fn metadata_is_written() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("meta.mcap");
        let mut rec = McapRecorder::create(&path).unwrap();
        let entries = BTreeMap::from([("scenario".to_owned(), "fixed_circle".to_owned())]);
        rec.write_metadata("scenario", entries).unwrap();
        rec.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        assert_eq!(summary.stats.unwrap().metadata_count, 1);
        assert_eq!(summary.metadata_indexes[0].name, "scenario");
    }

    #[test]
    fn errors_leave_no_file_behind() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bad.mcap");
        let mut rec = McapRecorder::create(&path).unwrap();
        rec.write_step(&rows(1)[0], &()).unwrap();
        let bad = TraceRow {
            t: f64::NAN,
            ..TraceRow::default()
        };
        let err = rec.write_step(&bad, &()).unwrap_err();
        assert!(err.to_string().contains("bad.mcap.partial"), "{err}");
        drop(rec);
        assert!(!path.exists());
        assert!(!dir.path().join("bad.mcap.partial").exists());

        // A recorder dropped without finish (a panic, an early return) deletes its file too.
        let rec = McapRecorder::create(&path).unwrap();
        drop(rec);
        assert!(std::fs::read_dir(dir.path()).unwrap().next().is_none());

        // An unwritable path names the file.
        let err = McapRecorder::create(&dir.path().join("missing").join("x.mcap")).unwrap_err();
        assert!(err.to_string().contains("x.mcap.partial"), "{err}");
    }

    #[test]
    fn writing_is_deterministic() {
        let dir = tempfile::tempdir().unwrap();
        let write = |name: &str| {
            let path = dir.path().join(name);
            let mut rec = McapRecorder::create(&path).unwrap();
            for row in &rows(120) {
                rec.write_step(row, &json!({"a": row.t})).unwrap();
            }
            rec.finish().unwrap();
            std::fs::read(&path).unwrap()
        };
        assert_eq!(write("a.mcap"), write("b.mcap"));
    }

    #[test]
    fn partial_path_appends_to_the_file_name() {
        assert_eq!(
            partial_path(Path::new("out/run.mcap")),
            Path::new("out/run.mcap.partial")
        );
    }
}
