//! MCAP logs for Foxglove: a run's poses, transforms, images, balls and
//! telemetry in Foxglove's well-known schemas (JSON encoding), written as it
//! runs in chunks, so that a killed run leaves a file readable up to its last
//! chunk.
//!
//! Topics (Foxglove's units: metres, quaternions x y z w; frames: `vehicle`
//! = Σ_H, `marker` = Σ_M, `left_camera` and `right_camera` the optical frames):
//!
//! | topic | schema | per frame |
//! |---|---|---|
//! | `/tf` | `foxglove.FrameTransform` | 3: Σ_H → Σ_M (the estimate), Σ_H → each camera |
//! | `/marker/pose` | `foxglove.PoseInFrame` | 1: Σ_M in Σ_H |
//! | `/camera/left/image`, `/camera/right/image` | `foxglove.CompressedImage` | 1 each, JPEG |
//! | `/marker/balls` | `foxglove.SceneUpdate` | 1: a sphere per ball, in `marker` |
//! | `/seadock/telemetry` | `seadock.Telemetry` | 1: fitness, detection, search, latency, source counters |

use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};

use base64::Engine;
use image::RgbImage;
use image::codecs::jpeg::JpegEncoder;
use mcap::records::MessageHeader;
use seadock_core::camera::StereoRig;
use seadock_core::estimator::Estimate;
use seadock_core::geometry::Transform;
use seadock_core::marker::MarkerModel;
use seadock_core::sequence::{SequenceFrame, SourceCounters};
use serde_json::{Value, json};

use crate::latency::FrameLatency;
use crate::overlay::hue_rgb;

/// What went wrong writing an MCAP log.
#[derive(Debug, thiserror::Error)]
#[error("{}: {message}", path.display())]
pub struct McapError {
    /// The log file.
    pub path: PathBuf,
    /// What failed.
    pub message: String,
}

/// The chunk size: about ten 640×480 JPEG pairs, so that a killed run loses
/// at most a third of a second at 30 fps.
const CHUNK_BYTES: u64 = 512 * 1024;

/// JPEG quality of the logged images.
const JPEG_QUALITY: u8 = 85;

const TIME: &str = r#"{"type":"object","properties":{"sec":{"type":"integer","minimum":0},"nsec":{"type":"integer","minimum":0,"maximum":999999999}}}"#;
const VEC3: &str = r#"{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}}}"#;
const QUAT: &str = r#"{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"w":{"type":"number"}}}"#;
const COLOR: &str = r#"{"type":"object","properties":{"r":{"type":"number"},"g":{"type":"number"},"b":{"type":"number"},"a":{"type":"number"}}}"#;

/// Foxglove's JSON schemas (the subset of fields seadock writes; a reader
/// takes absent arrays as empty).
fn schema(name: &str) -> String {
    let pose =
        format!(r#"{{"type":"object","properties":{{"position":{VEC3},"orientation":{QUAT}}}}}"#);
    match name {
        "foxglove.FrameTransform" => format!(
            r#"{{"title":"foxglove.FrameTransform","type":"object","properties":{{"timestamp":{TIME},"parent_frame_id":{{"type":"string"}},"child_frame_id":{{"type":"string"}},"translation":{VEC3},"rotation":{QUAT}}}}}"#
        ),
        "foxglove.PoseInFrame" => format!(
            r#"{{"title":"foxglove.PoseInFrame","type":"object","properties":{{"timestamp":{TIME},"frame_id":{{"type":"string"}},"pose":{pose}}}}}"#
        ),
        "foxglove.CompressedImage" => format!(
            r#"{{"title":"foxglove.CompressedImage","type":"object","properties":{{"timestamp":{TIME},"frame_id":{{"type":"string"}},"data":{{"type":"string","contentEncoding":"base64"}},"format":{{"type":"string"}}}}}}"#
        ),
        "foxglove.SceneUpdate" => format!(
            r#"{{"title":"foxglove.SceneUpdate","type":"object","properties":{{"deletions":{{"type":"array"}},"entities":{{"type":"array","items":{{"type":"object","properties":{{"timestamp":{TIME},"frame_id":{{"type":"string"}},"id":{{"type":"string"}},"lifetime":{TIME},"frame_locked":{{"type":"boolean"}},"spheres":{{"type":"array","items":{{"type":"object","properties":{{"pose":{pose},"size":{VEC3},"color":{COLOR}}}}}}}}}}}}}}}}}"#
        ),
        _ => r#"{"title":"seadock.Telemetry","type":"object"}"#.to_string(),
    }
}

/// The topics, in channel order: topic, schema.
pub const TOPICS: [(&str, &str); 6] = [
    ("/tf", "foxglove.FrameTransform"),
    ("/marker/pose", "foxglove.PoseInFrame"),
    ("/camera/left/image", "foxglove.CompressedImage"),
    ("/camera/right/image", "foxglove.CompressedImage"),
    ("/marker/balls", "foxglove.SceneUpdate"),
    ("/seadock/telemetry", "seadock.Telemetry"),
];

/// A run's MCAP log, written frame by frame.
pub struct McapLog {
    path: PathBuf,
    writer: mcap::Writer<File>,
    channels: [u16; 6],
    sequence: u32,
    rig: StereoRig,
    marker: MarkerModel,
}

fn stamp(ns: u64) -> Value {
    json!({"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000})
}

/// A transform as Foxglove's translation (metres) and rotation.
fn parts<A, B>(t: &Transform<A, B>) -> (Value, Value) {
    let p = t.translation_mm() / 1000.0;
    let [w, x, y, z] = t.quaternion_wxyz();
    (
        json!({"x": p.x, "y": p.y, "z": p.z}),
        json!({"x": x, "y": y, "z": z, "w": w}),
    )
}

impl McapLog {
    /// Creates `path` for a run of `marker` seen by `rig`.
    pub fn create(path: &Path, rig: &StereoRig, marker: &MarkerModel) -> Result<Self, McapError> {
        let err = |e: &dyn std::fmt::Display| McapError {
            path: path.to_path_buf(),
            message: e.to_string(),
        };
        let file = File::create(path).map_err(|e| err(&e))?;
        let mut writer = mcap::WriteOptions::new()
            .compression(None)
            .chunk_size(Some(CHUNK_BYTES))
            .profile("")
            .library(concat!("seadock ", env!("CARGO_PKG_VERSION")))
            .create(file)
            .map_err(|e| err(&e))?;
        let mut channels = [0; 6];
        for (i, (topic, name)) in TOPICS.iter().enumerate() {
            let schema = writer
                .add_schema(name, "jsonschema", schema(name).as_bytes())
                .map_err(|e| err(&e))?;
            channels[i] = writer
                .add_channel(schema, topic, "json", &BTreeMap::new())
                .map_err(|e| err(&e))?;
        }
        Ok(McapLog {
            path: path.to_path_buf(),
            writer,
            channels,
            sequence: 0,
            rig: rig.clone(),
            marker: marker.clone(),
        })
    }

    fn error(&self, e: impl std::fmt::Display) -> McapError {
        McapError {
            path: self.path.clone(),
            message: e.to_string(),
        }
    }

    fn put(&mut self, channel: usize, ns: u64, message: &Value) -> Result<(), McapError> {
        let header = MessageHeader {
            channel_id: self.channels[channel],
            sequence: self.sequence,
            log_time: ns,
            publish_time: ns,
        };
        self.sequence += 1;
        let data = serde_json::to_vec(message).expect("JSON values serialise");
        self.writer
            .write_to_known_channel(&header, &data)
            .map_err(|e| self.error(e))
    }

    fn jpeg(&self, image: &RgbImage) -> Result<String, McapError> {
        let mut buf = Vec::new();
        JpegEncoder::new_with_quality(&mut buf, JPEG_QUALITY)
            .encode_image(image)
            .map_err(|e| self.error(e))?;
        Ok(base64::engine::general_purpose::STANDARD.encode(buf))
    }

    /// Logs one frame: its images, the estimate and the telemetry.
    pub fn frame(
        &mut self,
        frame: &SequenceFrame,
        estimate: &Estimate,
        latency: Option<&FrameLatency>,
        counters: SourceCounters,
    ) -> Result<(), McapError> {
        let ns = (frame.t_s.max(0.0) * 1e9).round() as u64;
        let ts = stamp(ns);
        let (translation, rotation) = parts(&estimate.pose);
        let tf = |parent: &str, child: &str, (t, r): (Value, Value)| {
            json!({"timestamp": ts, "parent_frame_id": parent, "child_frame_id": child,
                   "translation": t, "rotation": r})
        };
        let marker_tf = tf("vehicle", "marker", (translation.clone(), rotation.clone()));
        let left = tf(
            "vehicle",
            "left_camera",
            parts(&self.rig.left_from_vehicle().inverse()),
        );
        let right = tf(
            "vehicle",
            "right_camera",
            parts(&self.rig.right_from_vehicle().inverse()),
        );
        for m in [marker_tf, left, right] {
            self.put(0, ns, &m)?;
        }
        let pose = json!({"timestamp": ts, "frame_id": "vehicle",
                          "pose": {"position": translation, "orientation": rotation}});
        self.put(1, ns, &pose)?;
        for (channel, image, frame_id) in [
            (2, &frame.left, "left_camera"),
            (3, &frame.right, "right_camera"),
        ] {
            let data = self.jpeg(image)?;
            let m = json!({"timestamp": ts, "frame_id": frame_id, "data": data, "format": "jpeg"});
            self.put(channel, ns, &m)?;
        }
        let alpha = if estimate.detected { 0.9 } else { 0.3 };
        let spheres: Vec<Value> = self
            .marker
            .balls()
            .iter()
            .map(|b| {
                let c = b.center.to_array().map(|v| v / 1000.0);
                let d = b.diameter_mm / 1000.0;
                let [r, g, bl] = hue_rgb(b.hue.hue_deg);
                json!({"pose": {"position": {"x": c[0], "y": c[1], "z": c[2]},
                                "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
                       "size": {"x": d, "y": d, "z": d},
                       "color": {"r": r, "g": g, "b": bl, "a": alpha}})
            })
            .collect();
        let scene = json!({"deletions": [], "entities": [{
            "timestamp": ts, "frame_id": "marker", "id": "balls",
            "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": true, "metadata": [],
            "arrows": [], "cubes": [], "spheres": spheres, "cylinders": [], "lines": [],
            "triangles": [], "texts": [], "models": []}]});
        self.put(4, ns, &scene)?;
        let telemetry = json!({
            "frame": frame.index, "t_s": frame.t_s, "detected": estimate.detected,
            "fitness": estimate.fitness, "generations": estimate.generations,
            "evaluations": estimate.evaluations,
            "elapsed_ms": estimate.elapsed.as_secs_f64() * 1000.0,
            "capture_to_decoded_ms": latency.and_then(|l| l.capture_to_decoded_ms),
            "decoded_to_pose_ms": latency.map(|l| l.decoded_to_pose_ms),
            "pose_to_command_ms": latency.and_then(|l| l.pose_to_command_ms),
            "total_ms": latency.map(|l| l.total_ms),
            "unpaired_left": counters.unpaired_left, "unpaired_right": counters.unpaired_right,
            "dropped": counters.dropped,
        });
        self.put(5, ns, &telemetry)
    }

    /// Ends the log: the last chunk, the summary and the index.
    pub fn finish(mut self) -> Result<(), McapError> {
        self.writer.finish().map(|_| ()).map_err(|e| self.error(e))
    }
}
