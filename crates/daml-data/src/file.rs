//! The demo file: one demonstration per MCAP file.
//!
//! # Why one demo per file
//!
//! Generation runs demos in parallel and resumes at demo granularity (a crash loses at most
//! the demos in flight), the sampler decodes exactly the demos it needs, the manifest hashes
//! each demo separately, and Foxglove opens one demo as one recording.
//!
//! # Layout
//!
//! | topic            | schema (encoding)                        | one message per step |
//! |------------------|------------------------------------------|----------------------|
//! | `/camera/rgb`    | `foxglove.RawImage` (protobuf), `rgb8`   | always               |
//! | `/camera/depth`  | `foxglove.RawImage` (protobuf), `32FC1`  | when the scene has depth |
//! | `/robot/state`   | `daml.Vector` (JSON: `{"values": [..]}`)  | robot demos          |
//! | `/robot/action`  | `daml.Vector` (JSON: `{"values": [..]}`)  | robot demos          |
//! | `/robot/gripper` | `daml.GripperCommand` (JSON: `{"close": c}`) | robot demos of scenes with a gripper action |
//!
//! Step `i` is logged at `i * 100 ms` (the paper's 10 Hz) with sequence number `i`. An MCAP
//! metadata record named [`METADATA_NAME`] holds everything else as a string map (see
//! [`DemoHeader`]): scene, task and object ids, domain, robot, demonstrator, demo kind,
//! background, seed, generator version, the shapes, and the final and contact gripper poses
//! (JSON arrays), and a SHA-256 `checksum` of the other entries. Chunks are zstd-compressed
//! with CRCs; the reader checks both.
//!
//! # Quantisation
//!
//! RGB values `v` in `[0, 1]` are stored as `round(255 v)` (clamped to `0..=255`) and read back
//! as `q / 255`: the round trip error is at most `0.5 / 255` per value. Depth is stored as
//! 32-bit floats and states, actions, gripper commands and poses as JSON numbers (shortest
//! round-trip form), all without loss.

use std::collections::BTreeMap;
use std::io::{Cursor, Write};
use std::path::{Path, PathBuf};

use daml_core::{DemoMeta, Frames, HumanDemo, RobotDemo, Sequence};
use foxglove::schemas::{RawImage, Timestamp};
use foxglove::{Decode, Encode};
use mcap::records::{MessageHeader, Metadata, Record};
use serde::{Deserialize, Serialize};

use crate::hash::sha256_hex;
use crate::{DataError, Demo, Domain, Result};

/// Format tag written into every demo file; the reader rejects other formats.
pub const FORMAT: &str = "daml-demo/1";
/// Name of the MCAP metadata record that describes the demo.
pub const METADATA_NAME: &str = "daml.demo";
/// Recording rate of every demo (the paper's 10 Hz).
pub const RATE_HZ: u64 = 10;
/// Time between two steps in nanoseconds.
pub const STEP_NS: u64 = 1_000_000_000 / RATE_HZ;

/// Topic names of the demo file.
pub mod topics {
    /// RGB camera, `foxglove.RawImage` `rgb8`.
    pub const RGB: &str = "/camera/rgb";
    /// Depth camera, `foxglove.RawImage` `32FC1`.
    pub const DEPTH: &str = "/camera/depth";
    /// Robot state vector.
    pub const STATE: &str = "/robot/state";
    /// Action vector.
    pub const ACTION: &str = "/robot/action";
    /// Gripper command (1 = close, 0 = open).
    pub const GRIPPER: &str = "/robot/gripper";
}

const VECTOR_SCHEMA: &str = r#"{"title":"daml.Vector","type":"object","properties":{"values":{"type":"array","items":{"type":"number"}}},"required":["values"]}"#;
const GRIPPER_SCHEMA: &str = r#"{"title":"daml.GripperCommand","type":"object","properties":{"close":{"type":"number","description":"1 = close, 0 = open"}},"required":["close"]}"#;

/// Everything about a demo file except the per-step data: written as the metadata record.
#[derive(Debug, Clone, PartialEq)]
pub struct DemoHeader {
    /// Provenance (scene, task, domain, robot, demonstrator, kind, background, seed, objects,
    /// generator).
    pub meta: DemoMeta,
    /// True for a robot demo (with states and actions), false for a human video.
    pub robot_demo: bool,
    /// Index of the demo among the task's demos of its domain.
    pub demo_index: u32,
    /// Number of time steps.
    pub frames: usize,
    /// Image height in pixels.
    pub height: usize,
    /// Image width in pixels.
    pub width: usize,
    /// True when the file has a depth channel.
    pub depth: bool,
    /// State dimension (0 for human demos).
    pub state_dim: usize,
    /// Action dimension (0 for human demos).
    pub action_dim: usize,
    /// True when the file has a gripper-command channel.
    pub gripper: bool,
    /// Final gripper pose (empty for human demos).
    pub final_pose: Vec<f32>,
    /// Gripper pose at first contact, where defined.
    pub contact_pose: Option<Vec<f32>>,
}

impl DemoHeader {
    /// The domain named in the metadata.
    pub fn domain(&self) -> Result<Domain> {
        self.meta.domain.parse()
    }

    /// The metadata record's string map.
    pub fn to_map(&self) -> BTreeMap<String, String> {
        let m = &self.meta;
        let json = |v: &[f32]| serde_json::to_string(v).unwrap_or_default();
        let objects = m
            .objects
            .iter()
            .map(|o| o.to_string())
            .collect::<Vec<_>>()
            .join(",");
        let pairs: Vec<(&str, String)> = vec![
            ("format", FORMAT.into()),
            (
                "demo_type",
                if self.robot_demo { "robot" } else { "human" }.into(),
            ),
            ("scene", m.scene.clone()),
            ("task_id", m.task_id.clone()),
            ("objects", objects),
            ("domain", m.domain.clone()),
            ("robot", m.robot.clone()),
            ("demonstrator", m.demonstrator.clone()),
            ("kind", m.kind.clone()),
            ("background", m.background.to_string()),
            ("seed", m.seed.to_string()),
            ("generator", m.generator.clone()),
            ("demo_index", self.demo_index.to_string()),
            ("frames", self.frames.to_string()),
            ("height", self.height.to_string()),
            ("width", self.width.to_string()),
            ("depth", self.depth.to_string()),
            ("state_dim", self.state_dim.to_string()),
            ("action_dim", self.action_dim.to_string()),
            ("gripper", self.gripper.to_string()),
            ("final_pose", json(&self.final_pose)),
            (
                "contact_pose",
                self.contact_pose
                    .as_deref()
                    .map(json)
                    .unwrap_or_else(|| "none".into()),
            ),
            ("rate_hz", RATE_HZ.to_string()),
            (
                "rgb_quantisation",
                "rgb8 = round(255 v), v = q / 255".into(),
            ),
        ];
        let mut map = pairs.into_iter().map(|(k, v)| (k.to_string(), v)).collect();
        seal_metadata(&mut map);
        map
    }

    /// Parses the metadata record's string map; `path` names the file in errors.
    pub fn from_map(map: &BTreeMap<String, String>, path: &Path) -> Result<Self> {
        let get = |key: &str| {
            map.get(key)
                .map(String::as_str)
                .ok_or_else(|| DataError::corrupt(path, format!("metadata record lacks '{key}'")))
        };
        fn parse<T: std::str::FromStr>(path: &Path, key: &str, v: &str) -> Result<T> {
            v.parse().map_err(|_| {
                DataError::corrupt(path, format!("metadata '{key}' = '{v}' is not valid"))
            })
        }
        let num = |key: &str| -> Result<usize> { parse(path, key, get(key)?) };
        let flag = |key: &str| -> Result<bool> { parse(path, key, get(key)?) };
        let pose = |key: &str, v: &str| -> Result<Vec<f32>> {
            serde_json::from_str(v)
                .map_err(|e| DataError::corrupt(path, format!("metadata '{key}': {e}")))
        };
        let stored_sum = get("checksum")?;
        let sum = metadata_checksum(map);
        if stored_sum != sum {
            return Err(DataError::corrupt(
                path,
                format!("metadata record checksum {stored_sum} does not match its content ({sum})"),
            ));
        }
        let format = get("format")?;
        if format != FORMAT {
            return Err(DataError::corrupt(
                path,
                format!("format '{format}', this reader understands '{FORMAT}'"),
            ));
        }
        let robot_demo = match get("demo_type")? {
            "robot" => true,
            "human" => false,
            other => {
                return Err(DataError::corrupt(
                    path,
                    format!("metadata 'demo_type' = '{other}' (robot or human)"),
                ))
            }
        };
        let objects_text = get("objects")?;
        let objects = if objects_text.is_empty() {
            Vec::new()
        } else {
            objects_text
                .split(',')
                .map(|o| parse(path, "objects", o))
                .collect::<Result<Vec<u32>>>()?
        };
        let meta = DemoMeta {
            scene: get("scene")?.into(),
            task_id: get("task_id")?.into(),
            domain: get("domain")?.into(),
            demonstrator: get("demonstrator")?.into(),
            kind: get("kind")?.into(),
            background: parse(path, "background", get("background")?)?,
            seed: parse(path, "seed", get("seed")?)?,
            robot: get("robot")?.into(),
            objects,
            generator: get("generator")?.into(),
        };
        let contact = get("contact_pose")?;
        let header = DemoHeader {
            meta,
            robot_demo,
            demo_index: parse(path, "demo_index", get("demo_index")?)?,
            frames: num("frames")?,
            height: num("height")?,
            width: num("width")?,
            depth: flag("depth")?,
            state_dim: num("state_dim")?,
            action_dim: num("action_dim")?,
            gripper: flag("gripper")?,
            final_pose: pose("final_pose", get("final_pose")?)?,
            contact_pose: if contact == "none" {
                None
            } else {
                Some(pose("contact_pose", contact)?)
            },
        };
        let rate: u64 = parse(path, "rate_hz", get("rate_hz")?)?;
        if rate != RATE_HZ {
            return Err(DataError::corrupt(
                path,
                format!("rate {rate} Hz, expected {RATE_HZ} Hz"),
            ));
        }
        if header.frames == 0 || header.height == 0 || header.width == 0 {
            return Err(DataError::corrupt(
                path,
                "metadata declares an empty demo or image",
            ));
        }
        // Guard allocations against absurd headers (a corrupted file must not exhaust memory).
        let pixels = header
            .frames
            .checked_mul(header.height)
            .and_then(|v| v.checked_mul(header.width));
        if pixels.is_none_or(|p| p > 1 << 34) {
            return Err(DataError::corrupt(
                path,
                "metadata declares an implausibly large demo",
            ));
        }
        Ok(header)
    }
}

/// SHA-256 over the metadata entries other than `checksum` (`key=value\n`, sorted by key).
/// MCAP metadata records have no CRC of their own; this one makes a changed byte detectable.
pub fn metadata_checksum(map: &BTreeMap<String, String>) -> String {
    let mut text = String::new();
    for (k, v) in map.iter().filter(|(k, _)| k.as_str() != "checksum") {
        text.push_str(k);
        text.push('=');
        text.push_str(v);
        text.push('\n');
    }
    sha256_hex(text.as_bytes())
}

/// Sets the `checksum` entry of a metadata map to [`metadata_checksum`].
pub fn seal_metadata(map: &mut BTreeMap<String, String>) {
    let sum = metadata_checksum(map);
    map.insert("checksum".into(), sum);
}

/// A demo as stored: RGB quantised to bytes (`[T, 3, H, W]`), everything else as in the file.
///
/// This is also the in-memory cache format of the sampler: a quarter of the size of `f32`
/// frames, and converting only the sampled frames to `f32` is cheap.
#[derive(Debug, Clone, PartialEq)]
pub struct StoredDemo {
    /// The metadata.
    pub header: DemoHeader,
    /// RGB bytes `[T, 3, H, W]` (planar, as in [`Frames`]).
    pub rgb: Vec<u8>,
    /// Depth `[T, 1, H, W]`, when present.
    pub depth: Option<Vec<f32>>,
    /// States `[T, state_dim]` (empty for human demos).
    pub states: Vec<f32>,
    /// Actions `[T, action_dim]` (empty for human demos).
    pub actions: Vec<f32>,
    /// Gripper command per step (empty when absent).
    pub gripper: Vec<f32>,
}

/// Quantises a value in `[0, 1]` to a byte (see the module docs).
pub fn quantise(v: f32) -> u8 {
    (v * 255.0).round().clamp(0.0, 255.0) as u8
}

/// The value a stored byte stands for.
pub fn dequantise(q: u8) -> f32 {
    q as f32 / 255.0
}

impl StoredDemo {
    /// Quantises a demo for storage, after validating it.
    pub fn from_demo(demo: &Demo, demo_index: u32) -> Result<Self> {
        demo.validate(&format!(
            "{} {} #{demo_index}",
            demo.meta().task_id,
            demo.meta().domain
        ))?;
        let f = demo.frames();
        let rgb = f.data.iter().map(|&v| quantise(v)).collect();
        let depth = demo.depth().map(|d| d.data.clone());
        let mut header = DemoHeader {
            meta: demo.meta().clone(),
            robot_demo: false,
            demo_index,
            frames: f.t,
            height: f.height,
            width: f.width,
            depth: depth.is_some(),
            state_dim: 0,
            action_dim: 0,
            gripper: false,
            final_pose: Vec::new(),
            contact_pose: None,
        };
        let (mut states, mut actions, mut gripper) = (Vec::new(), Vec::new(), Vec::new());
        if let Demo::Robot(r) = demo {
            header.robot_demo = true;
            header.state_dim = r.states.dim;
            header.action_dim = r.actions.dim;
            header.gripper = !r.gripper.is_empty();
            header.final_pose = r.final_pose.clone();
            header.contact_pose = r.contact_pose.clone();
            states = r.states.data.clone();
            actions = r.actions.data.clone();
            gripper = r.gripper.clone();
        }
        Ok(StoredDemo {
            header,
            rgb,
            depth,
            states,
            actions,
            gripper,
        })
    }

    /// Number of time steps.
    pub fn len(&self) -> usize {
        self.header.frames
    }

    /// True when the demo has no step.
    pub fn is_empty(&self) -> bool {
        self.header.frames == 0
    }

    /// Bytes this demo occupies in memory (approximately).
    pub fn memory_bytes(&self) -> usize {
        self.rgb.len()
            + 4 * (self.depth.as_ref().map_or(0, Vec::len)
                + self.states.len()
                + self.actions.len()
                + self.gripper.len())
    }

    /// The whole demo with `f32` frames.
    pub fn to_demo(&self) -> Demo {
        let all: Vec<usize> = (0..self.header.frames).collect();
        self.select(&all)
    }

    /// The steps at `indices` (each `< len()`), converted to `f32` frames.
    pub fn select(&self, indices: &[usize]) -> Demo {
        let h = &self.header;
        let frame = 3 * h.height * h.width;
        let mut rgb = Vec::with_capacity(indices.len() * frame);
        for &i in indices {
            rgb.extend(
                self.rgb[i * frame..(i + 1) * frame]
                    .iter()
                    .map(|&q| dequantise(q)),
            );
        }
        let frames = Frames {
            t: indices.len(),
            channels: 3,
            height: h.height,
            width: h.width,
            data: rgb,
        };
        let depth = self.depth.as_ref().map(|d| {
            let n = h.height * h.width;
            let data = indices
                .iter()
                .flat_map(|&i| d[i * n..(i + 1) * n].iter().copied())
                .collect();
            Frames {
                t: indices.len(),
                channels: 1,
                height: h.height,
                width: h.width,
                data,
            }
        });
        let rows = |data: &[f32], dim: usize| Sequence {
            t: indices.len(),
            dim,
            data: indices
                .iter()
                .flat_map(|&i| data[i * dim..(i + 1) * dim].iter().copied())
                .collect(),
        };
        if h.robot_demo {
            Demo::Robot(RobotDemo {
                frames,
                depth,
                states: rows(&self.states, h.state_dim),
                actions: rows(&self.actions, h.action_dim),
                gripper: if h.gripper {
                    indices.iter().map(|&i| self.gripper[i]).collect()
                } else {
                    Vec::new()
                },
                final_pose: h.final_pose.clone(),
                contact_pose: h.contact_pose.clone(),
                meta: h.meta.clone(),
            })
        } else {
            Demo::Human(HumanDemo {
                frames,
                depth,
                meta: h.meta.clone(),
            })
        }
    }

    /// Frame `i` as interleaved RGB bytes (`[H, W, 3]`), as written to the file.
    pub fn rgb_interleaved(&self, i: usize) -> Vec<u8> {
        let (hh, ww) = (self.header.height, self.header.width);
        let plane = hh * ww;
        let f = &self.rgb[i * 3 * plane..(i + 1) * 3 * plane];
        let mut out = Vec::with_capacity(3 * plane);
        for p in 0..plane {
            out.extend_from_slice(&[f[p], f[plane + p], f[2 * plane + p]]);
        }
        out
    }
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct VectorMsg {
    values: Vec<f32>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct GripperMsg {
    close: f32,
}

/// A low-level writer of demo files: the metadata record, then messages per topic.
///
/// [`encode_demo`] is the normal entry point; this type is public so tests (here and in
/// other crates) can build deliberately malformed files.
pub struct DemoWriter {
    writer: mcap::Writer<Cursor<Vec<u8>>>,
    channels: BTreeMap<String, u16>,
    path: PathBuf,
}

impl DemoWriter {
    /// Starts a file in memory; `path` only names the file in errors.
    pub fn new(path: &Path) -> Result<Self> {
        let options = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_threads(0)
            .profile("")
            .library(format!("daml-data {}", env!("CARGO_PKG_VERSION")));
        let writer = options
            .create(Cursor::new(Vec::new()))
            .map_err(|source| DataError::Mcap {
                path: path.into(),
                cause: source,
            })?;
        Ok(DemoWriter {
            writer,
            channels: BTreeMap::new(),
            path: path.into(),
        })
    }

    fn err(&self) -> impl Fn(mcap::McapError) -> DataError + '_ {
        move |source| DataError::Mcap {
            path: self.path.clone(),
            cause: source,
        }
    }

    /// Writes the metadata record.
    pub fn metadata(&mut self, map: BTreeMap<String, String>) -> Result<()> {
        let m = Metadata {
            name: METADATA_NAME.into(),
            metadata: map,
        };
        self.writer
            .write_metadata(&m)
            .map_err(|source| DataError::Mcap {
                path: self.path.clone(),
                cause: source,
            })
    }

    fn channel(
        &mut self,
        topic: &str,
        schema_name: &str,
        schema_encoding: &str,
        schema: &[u8],
        encoding: &str,
    ) -> Result<u16> {
        if let Some(&id) = self.channels.get(topic) {
            return Ok(id);
        }
        let path = self.path.clone();
        let err = |source| DataError::Mcap {
            path: path.clone(),
            cause: source,
        };
        let schema_id = self
            .writer
            .add_schema(schema_name, schema_encoding, schema)
            .map_err(err)?;
        let id = self
            .writer
            .add_channel(schema_id, topic, encoding, &BTreeMap::new())
            .map_err(err)?;
        self.channels.insert(topic.to_string(), id);
        Ok(id)
    }

    fn message(&mut self, channel_id: u16, index: usize, data: &[u8]) -> Result<()> {
        let t = index as u64 * STEP_NS;
        let header = MessageHeader {
            channel_id,
            sequence: index as u32,
            log_time: t,
            publish_time: t,
        };
        let path = self.path.clone();
        self.writer
            .write_to_known_channel(&header, data)
            .map_err(|source| DataError::Mcap {
                path,
                cause: source,
            })
    }

    /// Writes a `foxglove.RawImage` message for step `index`.
    pub fn image(&mut self, topic: &str, index: usize, image: &RawImage) -> Result<()> {
        let schema = RawImage::get_schema()
            .ok_or_else(|| DataError::corrupt(&self.path, "foxglove.RawImage has no schema"))?;
        let id = self.channel(
            topic,
            &schema.name,
            &schema.encoding,
            &schema.data,
            &RawImage::get_message_encoding(),
        )?;
        let mut buf = Vec::with_capacity(image.encoded_len().unwrap_or(image.data.len() + 64));
        image
            .encode(&mut buf)
            .map_err(|e| DataError::corrupt(&self.path, format!("encoding {topic}: {e}")))?;
        self.message(id, index, &buf)
    }

    /// Writes a vector message (`{"values": [..]}`) for step `index`.
    pub fn vector(&mut self, topic: &str, index: usize, values: &[f32]) -> Result<()> {
        let id = self.channel(
            topic,
            "daml.Vector",
            "jsonschema",
            VECTOR_SCHEMA.as_bytes(),
            "json",
        )?;
        let data = serde_json::to_vec(&VectorMsg {
            values: values.to_vec(),
        })
        .map_err(|e| DataError::corrupt(&self.path, e))?;
        self.message(id, index, &data)
    }

    /// Writes a gripper-command message for step `index`.
    pub fn gripper(&mut self, index: usize, close: f32) -> Result<()> {
        let id = self.channel(
            topics::GRIPPER,
            "daml.GripperCommand",
            "jsonschema",
            GRIPPER_SCHEMA.as_bytes(),
            "json",
        )?;
        let data = serde_json::to_vec(&GripperMsg { close })
            .map_err(|e| DataError::corrupt(&self.path, e))?;
        self.message(id, index, &data)
    }

    /// Finishes the file and returns its bytes.
    pub fn finish(mut self) -> Result<Vec<u8>> {
        self.writer.finish().map_err(self.err())?;
        let path = self.path.clone();
        let mut cursor = self.writer.into_inner();
        cursor.flush().map_err(|e| DataError::io(path, e))?;
        Ok(cursor.into_inner())
    }
}

fn timestamp(index: usize) -> Timestamp {
    let ns = index as u64 * STEP_NS;
    Timestamp::new((ns / 1_000_000_000) as u32, (ns % 1_000_000_000) as u32)
}

/// An `rgb8` raw image.
pub fn rgb_image(index: usize, width: usize, height: usize, interleaved: Vec<u8>) -> RawImage {
    RawImage {
        timestamp: Some(timestamp(index)),
        frame_id: "camera".into(),
        width: width as u32,
        height: height as u32,
        encoding: "rgb8".into(),
        step: (3 * width) as u32,
        data: interleaved.into(),
    }
}

/// A `32FC1` raw image (little-endian floats).
pub fn depth_image(index: usize, width: usize, height: usize, values: &[f32]) -> RawImage {
    let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
    RawImage {
        timestamp: Some(timestamp(index)),
        frame_id: "camera".into(),
        width: width as u32,
        height: height as u32,
        encoding: "32FC1".into(),
        step: (4 * width) as u32,
        data: bytes.into(),
    }
}

/// Encodes a stored demo as MCAP bytes; `path` only names the file in errors.
pub fn encode_demo(demo: &StoredDemo, path: &Path) -> Result<Vec<u8>> {
    let h = &demo.header;
    let mut w = DemoWriter::new(path)?;
    w.metadata(h.to_map())?;
    let plane = h.height * h.width;
    for i in 0..h.frames {
        w.image(
            topics::RGB,
            i,
            &rgb_image(i, h.width, h.height, demo.rgb_interleaved(i)),
        )?;
        if let Some(d) = &demo.depth {
            w.image(
                topics::DEPTH,
                i,
                &depth_image(i, h.width, h.height, &d[i * plane..(i + 1) * plane]),
            )?;
        }
        if h.robot_demo {
            w.vector(
                topics::STATE,
                i,
                &demo.states[i * h.state_dim..(i + 1) * h.state_dim],
            )?;
            w.vector(
                topics::ACTION,
                i,
                &demo.actions[i * h.action_dim..(i + 1) * h.action_dim],
            )?;
            if h.gripper {
                w.gripper(i, demo.gripper[i])?;
            }
        }
    }
    w.finish()
}

/// Largest uncompressed chunk the reader accepts (the writer makes chunks of about 1 MiB, or
/// one message when a single frame is larger).
pub const MAX_CHUNK_BYTES: u64 = 256 << 20;

/// Per-topic collection of decoded steps.
struct TopicSteps<T> {
    topic: &'static str,
    steps: Vec<Option<T>>,
}

impl<T> TopicSteps<T> {
    fn new(topic: &'static str, frames: usize) -> Self {
        TopicSteps {
            topic,
            steps: (0..frames).map(|_| None).collect(),
        }
    }

    fn put(&mut self, path: &Path, index: u32, value: T) -> Result<()> {
        let slot = self.steps.get_mut(index as usize).ok_or_else(|| {
            DataError::corrupt(
                path,
                format!(
                    "{} message with sequence {index} beyond the declared frames",
                    self.topic
                ),
            )
        })?;
        if slot.is_some() {
            return Err(DataError::corrupt(
                path,
                format!("{} has two messages for step {index}", self.topic),
            ));
        }
        *slot = Some(value);
        Ok(())
    }

    fn finish(self, path: &Path) -> Result<Vec<T>> {
        let present = self.steps.iter().filter(|s| s.is_some()).count();
        if present == 0 {
            return Err(DataError::MissingChannel {
                path: path.into(),
                topic: self.topic.into(),
            });
        }
        if present != self.steps.len() {
            return Err(DataError::corrupt(
                path,
                format!(
                    "{} has {present} messages, the metadata declares {} frames",
                    self.topic,
                    self.steps.len()
                ),
            ));
        }
        Ok(self.steps.into_iter().flatten().collect())
    }
}

fn check_image(
    path: &Path,
    topic: &str,
    index: usize,
    img: &RawImage,
    h: &DemoHeader,
    encoding: &str,
    bpp: usize,
) -> Result<()> {
    let size_err = |expected: String, found: String| DataError::ImageSize {
        path: path.into(),
        topic: topic.into(),
        index,
        expected,
        found,
    };
    if img.encoding != encoding {
        return Err(size_err(
            format!("encoding {encoding}"),
            format!("encoding {}", img.encoding),
        ));
    }
    if img.width as usize != h.width || img.height as usize != h.height {
        return Err(size_err(
            format!("{}x{} pixels", h.width, h.height),
            format!("{}x{}", img.width, img.height),
        ));
    }
    let step = img.step as usize;
    if step < h.width * bpp {
        return Err(size_err(
            format!("row step >= {}", h.width * bpp),
            format!("step {step}"),
        ));
    }
    let needed = step * (h.height - 1) + h.width * bpp;
    if img.data.len() < needed {
        return Err(size_err(
            format!("at least {needed} data bytes"),
            format!("{} bytes", img.data.len()),
        ));
    }
    Ok(())
}

/// Decodes MCAP bytes into a stored demo, checking every channel against the metadata;
/// `path` names the file in errors.
pub fn decode_demo(bytes: &[u8], path: &Path) -> Result<StoredDemo> {
    let mcap_err = |source| DataError::Mcap {
        path: path.into(),
        cause: source,
    };
    // Drive the sans-io reader ourselves: the library's convenience readers set no record
    // length limit and decompress chunk records before their CRC is checked, so a corrupted
    // length would make them allocate (and abort on) absurd sizes. Here every record and
    // chunk is bounded by MAX_CHUNK_BYTES and chunk CRCs are checked before any record of the
    // chunk is parsed.
    let options = mcap::sans_io::LinearReaderOptions::default()
        .with_record_length_limit(MAX_CHUNK_BYTES as usize)
        .with_validate_chunk_crcs(true)
        .with_prevalidate_chunk_crcs(true);
    let mut reader = mcap::sans_io::LinearReader::new_with_options(options);
    let mut rest = bytes;
    let mut header = None;
    let mut channels: BTreeMap<u16, String> = BTreeMap::new();
    let mut messages: Vec<(u16, u32, Vec<u8>)> = Vec::new();
    while let Some(event) = reader.next_event() {
        match event.map_err(mcap_err)? {
            mcap::sans_io::LinearReadEvent::ReadRequest(need) => {
                let n = need.min(rest.len());
                reader.insert(n).copy_from_slice(&rest[..n]);
                reader.notify_read(n);
                rest = &rest[n..];
            }
            mcap::sans_io::LinearReadEvent::Record { data, opcode } => {
                match mcap::parse_record(opcode, data).map_err(mcap_err)? {
                    Record::Metadata(m) if m.name == METADATA_NAME => {
                        if header.is_some() {
                            return Err(DataError::corrupt(
                                path,
                                format!("two '{METADATA_NAME}' metadata records"),
                            ));
                        }
                        header = Some(DemoHeader::from_map(&m.metadata, path)?);
                    }
                    Record::Channel(c) => {
                        if let Some(old) = channels.insert(c.id, c.topic.clone()) {
                            if old != c.topic {
                                return Err(DataError::corrupt(
                                    path,
                                    format!("channel {} is both {old} and {}", c.id, c.topic),
                                ));
                            }
                        }
                    }
                    Record::Message { header: mh, data } => {
                        messages.push((mh.channel_id, mh.sequence, data.into_owned()))
                    }
                    _ => {}
                }
            }
        }
    }
    let h = header
        .ok_or_else(|| DataError::corrupt(path, format!("no '{METADATA_NAME}' metadata record")))?;
    let n = h.frames;
    let mut rgb = TopicSteps::<Vec<u8>>::new(topics::RGB, n);
    let mut depth = TopicSteps::<Vec<f32>>::new(topics::DEPTH, n);
    let mut states = TopicSteps::<Vec<f32>>::new(topics::STATE, n);
    let mut actions = TopicSteps::<Vec<f32>>::new(topics::ACTION, n);
    let mut gripper = TopicSteps::<f32>::new(topics::GRIPPER, n);
    let json_err =
        |topic: &str, e: serde_json::Error| DataError::corrupt(path, format!("{topic}: {e}"));
    for (channel_id, index, data) in messages {
        let topic = channels
            .get(&channel_id)
            .ok_or_else(|| {
                DataError::corrupt(
                    path,
                    format!("message {index} on undeclared channel {channel_id}"),
                )
            })?
            .as_str();
        match topic {
            topics::RGB | topics::DEPTH => {
                let img = RawImage::decode(&data[..]).map_err(|e| {
                    DataError::corrupt(path, format!("{topic} message {index}: {e}"))
                })?;
                let (plane, (hh, ww)) = (h.height * h.width, (h.height, h.width));
                let step = img.step as usize;
                if topic == topics::RGB {
                    check_image(path, topic, index as usize, &img, &h, "rgb8", 3)?;
                    let mut planar = vec![0u8; 3 * plane];
                    for y in 0..hh {
                        let row = &img.data[y * step..y * step + 3 * ww];
                        for x in 0..ww {
                            for c in 0..3 {
                                planar[c * plane + y * ww + x] = row[3 * x + c];
                            }
                        }
                    }
                    rgb.put(path, index, planar)?;
                } else {
                    check_image(path, topic, index as usize, &img, &h, "32FC1", 4)?;
                    let mut values = Vec::with_capacity(plane);
                    for y in 0..hh {
                        let row = &img.data[y * step..y * step + 4 * ww];
                        values.extend(
                            row.chunks_exact(4)
                                .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])),
                        );
                    }
                    depth.put(path, index, values)?;
                }
            }
            topics::STATE | topics::ACTION => {
                let v: VectorMsg = serde_json::from_slice(&data).map_err(|e| json_err(topic, e))?;
                let (dim, target) = if topic == topics::STATE {
                    (h.state_dim, &mut states)
                } else {
                    (h.action_dim, &mut actions)
                };
                if v.values.len() != dim {
                    return Err(DataError::corrupt(
                        path,
                        format!(
                            "{topic} message {index} has {} values, expected {dim}",
                            v.values.len()
                        ),
                    ));
                }
                target.put(path, index, v.values)?;
            }
            topics::GRIPPER => {
                let g: GripperMsg =
                    serde_json::from_slice(&data).map_err(|e| json_err(topic, e))?;
                gripper.put(path, index, g.close)?;
            }
            _ => {} // Other topics (annotations added by a person, say) are ignored.
        }
    }
    let rgb: Vec<u8> = rgb.finish(path)?.concat();
    let depth = if h.depth {
        Some(depth.finish(path)?.concat())
    } else {
        None
    };
    let (states, actions, gripper) = if h.robot_demo {
        let g = if h.gripper {
            gripper.finish(path)?
        } else {
            Vec::new()
        };
        (
            states.finish(path)?.concat(),
            actions.finish(path)?.concat(),
            g,
        )
    } else {
        (Vec::new(), Vec::new(), Vec::new())
    };
    let all_finite = depth
        .iter()
        .flatten()
        .chain(&states)
        .chain(&actions)
        .chain(&gripper)
        .all(|v| v.is_finite());
    if !all_finite {
        return Err(DataError::corrupt(
            path,
            "non-finite value in depth, states, actions or gripper",
        ));
    }
    Ok(StoredDemo {
        header: h,
        rgb,
        depth,
        states,
        actions,
        gripper,
    })
}

/// Reads and decodes a demo file.
pub fn read_demo_file(path: &Path) -> Result<StoredDemo> {
    let bytes = std::fs::read(path).map_err(|e| DataError::io(path, e))?;
    decode_demo(&bytes, path)
}

/// What was written: size and content hash.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FileInfo {
    /// File size in bytes.
    pub bytes: u64,
    /// SHA-256 of the content, lowercase hex.
    pub sha256: String,
}

/// Encodes a demo, decodes the bytes back as a self-check, and writes them atomically
/// (temporary file in the same directory, fsync, rename): an existing file at `path` is
/// replaced only by a complete, valid file.
pub fn write_demo_file(path: &Path, demo: &StoredDemo) -> Result<FileInfo> {
    let bytes = encode_demo(demo, path)?;
    let check = decode_demo(&bytes, path)?;
    let close = |a: &[f32], b: &[f32]| {
        a.len() == b.len()
            && a.iter()
                .zip(b)
                .all(|(x, y)| (x - y).abs() <= 1e-6 * x.abs().max(1.0))
    };
    let (a, b) = (&check.header, &demo.header);
    let same_header = a.meta == b.meta
        && (
            a.robot_demo,
            a.demo_index,
            a.frames,
            a.height,
            a.width,
            a.depth,
        ) == (
            b.robot_demo,
            b.demo_index,
            b.frames,
            b.height,
            b.width,
            b.depth,
        )
        && (a.state_dim, a.action_dim, a.gripper) == (b.state_dim, b.action_dim, b.gripper)
        && close(&a.final_pose, &b.final_pose)
        && a.contact_pose.is_some() == b.contact_pose.is_some()
        && close(
            a.contact_pose.as_deref().unwrap_or(&[]),
            b.contact_pose.as_deref().unwrap_or(&[]),
        );
    if !same_header || check.rgb != demo.rgb || check.states.len() != demo.states.len() {
        return Err(DataError::corrupt(
            path,
            "encoded file does not decode to the demo that was written",
        ));
    }
    crate::hash::write_atomic(path, &bytes)?;
    Ok(FileInfo {
        bytes: bytes.len() as u64,
        sha256: sha256_hex(&bytes),
    })
}
