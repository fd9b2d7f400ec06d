//! Impact frames as an MCAP file (zstd chunks), every channel self-describing: the display channels
//! are Foxglove's own protobuf schemas (the `foxglove` crate's messages and descriptors), which
//! Foxglove/Lichtblick draw and Rerun's MCAP importer reads; the raw frames are the protobuf message
//! `agglo.Frame` ([`FrameMessage`]) with its descriptor in the file, so any protobuf-aware MCAP reader
//! (Python's `mcap-protobuf-support`, Rerun's `protobuf` layer) decodes them without agglo's code; the
//! samples are JSON with a JSON schema. `log_time` is the time since first contact in nanoseconds.
//!
//! | topic | schema (encoding) | what |
//! |---|---|---|
//! | `/agglo/particles` | `foxglove.PointCloud` (protobuf) | centres, `float32` x, y, z and radius |
//! | `/agglo/tensile_bridges` | `foxglove.SceneUpdate` (protobuf) | bridges pulling, as line lists grouped in [`FORCE_CLASSES`] classes of force (thicker and redder for stronger) |
//! | `/agglo/plane` | `foxglove.SceneUpdate` (protobuf) | the plane, a thin cube (first frame; it lives forever) |
//! | `/agglo/stress` | `agglo.Sample` (jsonschema) | the time-series sample (σ_xx, σ_yy, σ_t, kinetic energy, bridge counts, ...) |
//! | `/agglo/frame` | `agglo.Frame` (protobuf) | the raw frame: every column and pair record of [`RawFrame`] (the compressive contacts too) |
//!
//! Recordings written before the raw frames were protobuf hold them as the packed binary layout
//! [`AGF1_LAYOUT`] (message encoding `agglo.frame.v1`); [`read_raw_frames`] reads both.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use foxglove::Encode;
use foxglove::messages as fg;
use prost::Message;

mod frame;

pub use super::RawFrame;
use super::{Frame, PairForce, PlaneContact, RecordingSummary};
pub use frame::{
    AGF1_LAYOUT, FRAME_FIELDS, FRAME_SCHEMA, FieldType, FrameMessage, decode_agf1_frame,
    decode_frame, encode_frame, frame_descriptor_set,
};

/// Tensile bridges are drawn in this many classes of force (fractions of the frame's largest).
pub const FORCE_CLASSES: usize = 4;

const SAMPLE_SCHEMA: &str = r#"{"title":"agglo.Sample","type":"object","properties":{
"t_s":{"type":"number"},"d_p":{"type":"number"},"sigma_xx_pa":{"type":"number"},"sigma_yy_pa":{"type":"number"},
"sigma_zz_pa":{"type":"number"},"sigma_t_pa":{"type":"number"},"v_a_m3":{"type":"number"},
"n_bridges":{"type":"integer"},"n_tensile_bridges":{"type":"integer"},"n_contacts":{"type":"integer"},
"kinetic_energy_j":{"type":"number"},"plane_force_n":{"type":"number"},"com_z_m":{"type":"number"},
"com_vz_m_s":{"type":"number"}}}"#;

/// The raw frames (`/agglo/frame`) of an MCAP recording, in order: `agglo.Frame` messages, or the
/// packed frames of older recordings ([`AGF1_LAYOUT`]).
pub fn read_raw_frames(path: &Path) -> std::io::Result<Vec<RawFrame>> {
    let bytes = std::fs::read(path)?;
    let mut out = Vec::new();
    for msg in mcap::MessageStream::new(&bytes).map_err(io_err)? {
        let msg = msg.map_err(io_err)?;
        if msg.channel.topic == "/agglo/frame" {
            let frame = match msg.channel.message_encoding.as_str() {
                "protobuf" => decode_frame(&msg.data),
                "agglo.frame.v1" => decode_agf1_frame(&msg.data),
                other => {
                    return Err(std::io::Error::other(format!(
                        "{}: raw frames of an unknown encoding {other:?}; this agglo reads \
                         `protobuf` ({FRAME_SCHEMA}) and `agglo.frame.v1`",
                        path.display()
                    )));
                }
            };
            out.push(frame.ok_or_else(|| {
                std::io::Error::other(format!("{}: a malformed raw frame", path.display()))
            })?);
        }
    }
    Ok(out)
}

/// Writes frames to an MCAP file.
pub struct McapRecorder {
    writer: mcap::Writer<BufWriter<File>>,
    path: std::path::PathBuf,
    channels: BTreeMap<&'static str, u16>,
    messages: BTreeMap<String, u64>,
    frames: u64,
}

fn io_err(e: mcap::McapError) -> std::io::Error {
    std::io::Error::other(e)
}

/// A channel's schema and message encoding.
struct Channel {
    schema_name: String,
    schema_encoding: &'static str,
    schema: Vec<u8>,
    message_encoding: &'static str,
}

impl Channel {
    /// The channel of a Foxglove message: its protobuf schema and descriptor.
    fn foxglove<T: Encode>() -> Channel {
        let s = T::get_schema().expect("every Foxglove message has its schema");
        debug_assert_eq!(s.encoding, "protobuf");
        Channel {
            schema_name: s.name,
            schema_encoding: "protobuf",
            schema: s.data.into_owned(),
            message_encoding: "protobuf",
        }
    }
}

/// `(x, y, z)` as a Foxglove point.
fn point([x, y, z]: [f32; 3]) -> fg::Point3 {
    let f = f64::from;
    fg::Point3 {
        x: f(x),
        y: f(y),
        z: f(z),
    }
}

/// A colour from RGBA in [0, 1].
fn colour([r, g, b, a]: [f32; 4]) -> fg::Color {
    let f = f64::from;
    fg::Color {
        r: f(r),
        g: f(g),
        b: f(b),
        a: f(a),
    }
}

/// The pose at the origin, unrotated.
fn identity_pose() -> fg::Pose {
    fg::Pose {
        position: Some(fg::Vector3::default()),
        orientation: Some(fg::Quaternion {
            w: 1.0,
            ..Default::default()
        }),
    }
}

impl McapRecorder {
    /// Creates `path` and its channels.
    pub fn create(path: &Path) -> std::io::Result<McapRecorder> {
        let file = BufWriter::new(File::create(path)?);
        let options = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            // Level 1: twice as fast as the default for about 10 % more bytes on these frames.
            .compression_level(1)
            .profile("")
            .library(concat!("agglo ", env!("CARGO_PKG_VERSION")));
        let mut writer = options.create(file).map_err(io_err)?;
        let mut channels = BTreeMap::new();
        let channels_of = [
            ("/agglo/particles", Channel::foxglove::<fg::PointCloud>()),
            (
                "/agglo/tensile_bridges",
                Channel::foxglove::<fg::SceneUpdate>(),
            ),
            ("/agglo/plane", Channel::foxglove::<fg::SceneUpdate>()),
            (
                "/agglo/stress",
                Channel {
                    schema_name: "agglo.Sample".to_owned(),
                    schema_encoding: "jsonschema",
                    schema: SAMPLE_SCHEMA.as_bytes().to_vec(),
                    message_encoding: "json",
                },
            ),
            (
                "/agglo/frame",
                Channel {
                    schema_name: FRAME_SCHEMA.to_owned(),
                    schema_encoding: "protobuf",
                    schema: frame_descriptor_set(),
                    message_encoding: "protobuf",
                },
            ),
        ];
        for (topic, c) in channels_of {
            let schema_id = writer
                .add_schema(&c.schema_name, c.schema_encoding, &c.schema)
                .map_err(io_err)?;
            let id = writer
                .add_channel(schema_id, topic, c.message_encoding, &BTreeMap::new())
                .map_err(io_err)?;
            channels.insert(topic, id);
        }
        Ok(McapRecorder {
            writer,
            path: path.to_owned(),
            channels,
            messages: BTreeMap::new(),
            frames: 0,
        })
    }

    fn write_message(
        &mut self,
        topic: &'static str,
        log_time: u64,
        message: &impl Message,
    ) -> std::io::Result<()> {
        self.write_bytes(topic, log_time, &message.encode_to_vec())
    }

    fn write_bytes(
        &mut self,
        topic: &'static str,
        log_time: u64,
        data: &[u8],
    ) -> std::io::Result<()> {
        let header = mcap::records::MessageHeader {
            channel_id: self.channels[topic],
            sequence: self.frames as u32,
            log_time,
            publish_time: log_time,
        };
        self.writer
            .write_to_known_channel(&header, data)
            .map_err(io_err)?;
        *self.messages.entry(topic.to_owned()).or_default() += 1;
        Ok(())
    }

    /// Writes one frame to every channel.
    pub fn frame(&mut self, f: &Frame) -> std::io::Result<()> {
        let ns = f.t_ns();
        let stamp = fg::Timestamp::new((ns / 1_000_000_000) as u32, (ns % 1_000_000_000) as u32);
        let mut bytes = Vec::with_capacity(16 * f.raw.pos_m.len());
        for (x, r) in f.raw.pos_m.iter().zip(&f.raw.radius_m) {
            for v in [x[0], x[1], x[2], *r] {
                bytes.extend_from_slice(&v.to_le_bytes());
            }
        }
        let fields = ["x", "y", "z", "radius"]
            .iter()
            .enumerate()
            .map(|(k, name)| fg::PackedElementField {
                name: (*name).to_owned(),
                offset: 4 * k as u32,
                r#type: fg::packed_element_field::NumericType::Float32 as i32,
            })
            .collect();
        let cloud = fg::PointCloud {
            timestamp: Some(stamp),
            frame_id: "world".to_owned(),
            pose: Some(identity_pose()),
            point_stride: 16,
            fields,
            data: bytes.into(),
        };
        self.write_message("/agglo/particles", ns, &cloud)?;

        let mean_r = f.mean_radius_m();
        let entity = |id: &str, lines: Vec<fg::LinePrimitive>, cubes: Vec<fg::CubePrimitive>| {
            fg::SceneUpdate {
                deletions: Vec::new(),
                entities: vec![fg::SceneEntity {
                    timestamp: Some(stamp),
                    frame_id: "world".to_owned(),
                    id: id.to_owned(),
                    // Zero: until the next update of the entity (the plane's only one: for ever).
                    lifetime: Some(fg::Duration::default()),
                    lines,
                    cubes,
                    ..Default::default()
                }],
            }
        };
        let tensile: Vec<&PairForce> = f.raw.bridges.iter().filter(|b| b.tension_n > 0.0).collect();
        let f_max = tensile.iter().map(|b| b.tension_n).fold(0.0, f32::max);
        let mut lines = Vec::new();
        for c in 0..FORCE_CLASSES {
            let n = FORCE_CLASSES as f32;
            let (lo, hi) = (c as f32, (c + 1) as f32);
            let points: Vec<fg::Point3> = tensile
                .iter()
                .filter(|b| {
                    let x = b.tension_n / f_max * n;
                    x > lo && (x <= hi || c + 1 == FORCE_CLASSES)
                })
                .flat_map(|b| [b.i, b.j])
                .map(|q| point(f.raw.pos_m[q as usize]))
                .collect();
            if points.is_empty() {
                continue;
            }
            let s = hi / n;
            lines.push(fg::LinePrimitive {
                r#type: fg::line_primitive::Type::LineList as i32,
                pose: Some(identity_pose()),
                thickness: f64::from(0.6 * mean_r * s),
                scale_invariant: false,
                points,
                color: Some(colour([1.0, 1.0 - s, 0.2 * (1.0 - s), 1.0])),
                colors: Vec::new(),
                indices: Vec::new(),
            });
        }
        self.write_message(
            "/agglo/tensile_bridges",
            ns,
            &entity("tensile", lines, Vec::new()),
        )?;
        if self.frames == 0 {
            let ([cx, cy], half) = f.plane_patch_m();
            let side = f64::from(2.0 * half);
            let plate = fg::CubePrimitive {
                pose: Some(fg::Pose {
                    position: Some(fg::Vector3 {
                        x: f64::from(cx),
                        y: f64::from(cy),
                        z: f64::from(-0.05 * mean_r),
                    }),
                    ..identity_pose()
                }),
                size: Some(fg::Vector3 {
                    x: side,
                    y: side,
                    z: f64::from(0.1 * mean_r),
                }),
                color: Some(colour([0.5, 0.5, 0.5, 0.5])),
            };
            self.write_message(
                "/agglo/plane",
                ns,
                &entity("plane", Vec::new(), vec![plate]),
            )?;
        }
        let sample =
            serde_json::to_vec(&serde_json::to_value(f.sample).map_err(std::io::Error::other)?)
                .map_err(std::io::Error::other)?;
        self.write_bytes("/agglo/stress", ns, &sample)?;
        self.write_bytes("/agglo/frame", ns, &encode_frame(f))?;
        self.frames += 1;
        Ok(())
    }

    /// Writes the summary and index and closes the file.
    pub fn finish(mut self) -> std::io::Result<RecordingSummary> {
        self.writer.finish().map_err(io_err)?;
        drop(self.writer);
        Ok(RecordingSummary {
            frames: self.frames,
            messages: self.messages,
            bytes: std::fs::metadata(&self.path)?.len(),
        })
    }
}

impl super::FrameSink for McapRecorder {
    fn frame(&mut self, f: &Frame) -> std::io::Result<()> {
        McapRecorder::frame(self, f)
    }

    fn finish(self: Box<Self>) -> std::io::Result<RecordingSummary> {
        McapRecorder::finish(*self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::measure::Sample;

    fn two_particles() -> Frame {
        Frame {
            raw: RawFrame {
                step: 7,
                t_s: 1.5e-6,
                d_p: 0.25,
                pos_m: vec![[1e-3, 2e-3, 3e-3], [4e-3, 5e-3, 6e-3]],
                radius_m: vec![4e-4, 5e-4],
                vel_m_s: vec![[0.0, 0.0, -1.0]; 2],
                bridges: vec![PairForce {
                    i: 0,
                    j: 1,
                    tension_n: 2.5e-4,
                }],
                compressive_contacts: vec![PairForce {
                    i: 0,
                    j: 1,
                    tension_n: -1e-3,
                }],
                plane_contacts: vec![PlaneContact {
                    particle: 0,
                    force_n: [0.0, 0.0, 1e-3],
                }],
            },
            sample: Sample::default(),
            fragment: None,
            budget: None,
        }
    }

    #[test]
    fn a_raw_frame_decodes_to_what_was_encoded() {
        let f = two_particles();
        let b = encode_frame(&f);
        assert_eq!(decode_frame(&b).as_ref(), Some(&f.raw));
        assert_eq!(decode_frame(&b[..b.len() - 1]), None, "a truncated frame");
        // Columns of different lengths are not a frame.
        let mut m = FrameMessage::of(&f.raw);
        m.vel_m_s.pop();
        assert_eq!(decode_frame(&m.encode_to_vec()), None);
        let mut m = FrameMessage::of(&f.raw);
        m.bridge_j.push(1);
        assert_eq!(decode_frame(&m.encode_to_vec()), None);
    }

    /// The descriptor in the file says what prost writes: for each field of the list, a message with
    /// only that field set starts with that field's tag and the wire type of its protobuf type.
    #[test]
    fn the_descriptor_describes_the_encoded_message() {
        let set =
            prost_types::FileDescriptorSet::decode(frame_descriptor_set().as_slice()).unwrap();
        let message = &set.file[0].message_type[0];
        assert_eq!(
            format!("{}.{}", set.file[0].package(), message.name()),
            FRAME_SCHEMA
        );
        assert_eq!(message.field.len(), FRAME_FIELDS.len());
        for (field, &(name, number, ty, repeated)) in message.field.iter().zip(&FRAME_FIELDS) {
            assert_eq!((field.name(), field.number()), (name, number));
            let mut m = FrameMessage::default();
            match name {
                "step" => m.step = 3,
                "t_s" => m.t_s = 1.0,
                "d_p" => m.d_p = 1.0,
                "pos_m" => m.pos_m = vec![1.0],
                "radius_m" => m.radius_m = vec![1.0],
                "vel_m_s" => m.vel_m_s = vec![1.0],
                "bridge_i" => m.bridge_i = vec![1],
                "bridge_j" => m.bridge_j = vec![1],
                "bridge_tension_n" => m.bridge_tension_n = vec![1.0],
                "compressive_i" => m.compressive_i = vec![1],
                "compressive_j" => m.compressive_j = vec![1],
                "compressive_tension_n" => m.compressive_tension_n = vec![1.0],
                "plane_particle" => m.plane_particle = vec![1],
                "plane_force_n" => m.plane_force_n = vec![1.0],
                other => panic!("a field {other} the test does not set"),
            }
            // Wire types: 0 varint, 1 64-bit, 2 length-delimited (packed repeated), 5 32-bit.
            let wire = match (repeated, ty) {
                (true, _) => 2,
                (false, FieldType::Uint64 | FieldType::Uint32) => 0,
                (false, FieldType::Double) => 1,
                (false, FieldType::Float) => 5,
            };
            let b = m.encode_to_vec();
            assert_eq!(
                u32::from(b[0]),
                ((number as u32) << 3) | wire,
                "field {name}: {b:?}"
            );
        }
    }

    /// Recordings of older agglo hold raw frames of the AGF1 layout; they still decode.
    #[test]
    fn an_agf1_frame_of_an_older_recording_decodes() {
        let f = two_particles().raw;
        let mut b = b"AGF1".to_vec();
        b.extend_from_slice(&f.step.to_le_bytes());
        b.extend_from_slice(&f.t_s.to_le_bytes());
        b.extend_from_slice(&f.d_p.to_le_bytes());
        for count in [2u32, 1, 1, 1] {
            b.extend_from_slice(&count.to_le_bytes());
        }
        let floats: Vec<f32> = (f.pos_m.iter().flatten())
            .chain(&f.radius_m)
            .chain(f.vel_m_s.iter().flatten())
            .copied()
            .collect();
        floats
            .iter()
            .for_each(|v| b.extend_from_slice(&v.to_le_bytes()));
        for p in f.bridges.iter().chain(&f.compressive_contacts) {
            b.extend_from_slice(&p.i.to_le_bytes());
            b.extend_from_slice(&p.j.to_le_bytes());
            b.extend_from_slice(&p.tension_n.to_le_bytes());
        }
        b.extend_from_slice(&0u32.to_le_bytes());
        for v in f.plane_contacts[0].force_n {
            b.extend_from_slice(&v.to_le_bytes());
        }
        assert_eq!(decode_agf1_frame(&b).as_ref(), Some(&f));
        assert_eq!(
            decode_agf1_frame(&b[..b.len() - 1]),
            None,
            "a truncated frame"
        );
    }
}
