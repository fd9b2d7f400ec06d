//! Impact frames as an MCAP file (zstd chunks), with typed channels that Foxglove/Lichtblick display and
//! any MCAP reader parses. The display and sample channels are JSON with a JSON schema (`jsonschema`
//! encoding); the raw frames are little-endian binary with their layout in the channel's metadata
//! (`layout`). `log_time` is the time since first contact in nanoseconds.
//!
//! | topic | schema | what |
//! |---|---|---|
//! | `/agglo/particles` | `foxglove.PointCloud` | centres, `float32` x, y, z and radius |
//! | `/agglo/tensile_bridges` | `foxglove.SceneUpdate` | bridges pulling, as line lists grouped in [`FORCE_CLASSES`] classes of force (thicker and redder for stronger) |
//! | `/agglo/plane` | `foxglove.SceneUpdate` | the plane, a thin cube (first frame; it lives forever) |
//! | `/agglo/stress` | `agglo.Sample` | the time-series sample (σ_xx, σ_yy, σ_t, kinetic energy, bridge counts, ...) |
//! | `/agglo/frame` | `agglo.FrameV1` | the raw frame, binary ([`FRAME_LAYOUT`]): every column and pair record of [`Frame`] (the compressive contacts too) |

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use base64::Engine;
use serde_json::{Value, json};

pub use super::RawFrame;
use super::{Frame, PairForce, PlaneContact, RecordingSummary};

/// Tensile bridges are drawn in this many classes of force (fractions of the frame's largest).
pub const FORCE_CLASSES: usize = 4;

const POINT_CLOUD_SCHEMA: &str = r#"{"title":"foxglove.PointCloud","type":"object","properties":{
"timestamp":{"type":"object","properties":{"sec":{"type":"integer"},"nsec":{"type":"integer"}}},
"frame_id":{"type":"string"},
"pose":{"type":"object","properties":{"position":{"type":"object"},"orientation":{"type":"object"}}},
"point_stride":{"type":"integer"},
"fields":{"type":"array","items":{"type":"object","properties":{"name":{"type":"string"},"offset":{"type":"integer"},"type":{"type":"integer"}}}},
"data":{"type":"string","contentEncoding":"base64"}}}"#;

const SCENE_UPDATE_SCHEMA: &str = r#"{"title":"foxglove.SceneUpdate","type":"object","properties":{
"deletions":{"type":"array"},
"entities":{"type":"array","items":{"type":"object","properties":{
"timestamp":{"type":"object"},"frame_id":{"type":"string"},"id":{"type":"string"},"lifetime":{"type":"object"},
"frame_locked":{"type":"boolean"},"metadata":{"type":"array"},"arrows":{"type":"array"},"cubes":{"type":"array"},
"spheres":{"type":"array"},"cylinders":{"type":"array"},"lines":{"type":"array","items":{"type":"object","properties":{
"type":{"type":"integer"},"pose":{"type":"object"},"thickness":{"type":"number"},"scale_invariant":{"type":"boolean"},
"points":{"type":"array"},"color":{"type":"object"},"colors":{"type":"array"},"indices":{"type":"array"}}}},
"triangles":{"type":"array"},"texts":{"type":"array"},"models":{"type":"array"}}}}}}"#;

const SAMPLE_SCHEMA: &str = r#"{"title":"agglo.Sample","type":"object","properties":{
"t_s":{"type":"number"},"d_p":{"type":"number"},"sigma_xx_pa":{"type":"number"},"sigma_yy_pa":{"type":"number"},
"sigma_zz_pa":{"type":"number"},"sigma_t_pa":{"type":"number"},"v_a_m3":{"type":"number"},
"n_bridges":{"type":"integer"},"n_tensile_bridges":{"type":"integer"},"n_contacts":{"type":"integer"},
"kinetic_energy_j":{"type":"number"},"plane_force_n":{"type":"number"},"com_z_m":{"type":"number"},
"com_vz_m_s":{"type":"number"}}}"#;

/// The binary layout of an `/agglo/frame` message (little-endian), also in the channel's metadata.
pub const FRAME_LAYOUT: &str = "magic b'AGF1'; u64 step; f64 t_s; f64 d_p; u32 n_particles, n_bridges, \
n_compressive, n_plane; f32 pos_m[n_particles][3]; f32 radius_m[n_particles]; \
f32 vel_m_s[n_particles][3]; (u32 i, u32 j, f32 tension_n)[n_bridges]; \
(u32 i, u32 j, f32 tension_n)[n_compressive]; (u32 particle, f32 force_n[3])[n_plane]";

/// `frame` in the binary layout of [`FRAME_LAYOUT`].
pub fn encode_frame(f: &Frame) -> Vec<u8> {
    let n = f.raw.pos_m.len();
    let pairs = f.raw.bridges.len() + f.raw.compressive_contacts.len();
    let mut b = Vec::with_capacity(44 + 28 * n + 12 * pairs + 16 * f.raw.plane_contacts.len());
    b.extend_from_slice(b"AGF1");
    b.extend_from_slice(&f.raw.step.to_le_bytes());
    b.extend_from_slice(&f.raw.t_s.to_le_bytes());
    b.extend_from_slice(&f.raw.d_p.to_le_bytes());
    for count in [
        n,
        f.raw.bridges.len(),
        f.raw.compressive_contacts.len(),
        f.raw.plane_contacts.len(),
    ] {
        b.extend_from_slice(&(count as u32).to_le_bytes());
    }
    let mut put = |v: f32| b.extend_from_slice(&v.to_le_bytes());
    f.raw.pos_m.iter().flatten().for_each(|&v| put(v));
    f.raw.radius_m.iter().for_each(|&v| put(v));
    f.raw.vel_m_s.iter().flatten().for_each(|&v| put(v));
    for p in f.raw.bridges.iter().chain(&f.raw.compressive_contacts) {
        b.extend_from_slice(&p.i.to_le_bytes());
        b.extend_from_slice(&p.j.to_le_bytes());
        b.extend_from_slice(&p.tension_n.to_le_bytes());
    }
    for c in &f.raw.plane_contacts {
        b.extend_from_slice(&c.particle.to_le_bytes());
        for v in c.force_n {
            b.extend_from_slice(&v.to_le_bytes());
        }
    }
    b
}

/// Decodes a frame of [`FRAME_LAYOUT`]; `None` if the bytes are not one.
pub fn decode_frame(b: &[u8]) -> Option<RawFrame> {
    let u32_at = |at: usize| Some(u32::from_le_bytes(b.get(at..at + 4)?.try_into().ok()?));
    let f32_at = |at: usize| Some(f32::from_le_bytes(b.get(at..at + 4)?.try_into().ok()?));
    let f64_at = |at: usize| Some(f64::from_le_bytes(b.get(at..at + 8)?.try_into().ok()?));
    if b.get(..4)? != b"AGF1" {
        return None;
    }
    let n = u32_at(28)? as usize;
    let (nb, nc, np) = (
        u32_at(32)? as usize,
        u32_at(36)? as usize,
        u32_at(40)? as usize,
    );
    if b.len() != 44 + 28 * n + 12 * (nb + nc) + 16 * np {
        return None;
    }
    let vec3 = |at: usize| Some([f32_at(at)?, f32_at(at + 4)?, f32_at(at + 8)?]);
    let pos_m = (0..n)
        .map(|k| vec3(44 + 12 * k))
        .collect::<Option<Vec<_>>>()?;
    let radius_m = (0..n)
        .map(|k| f32_at(44 + 12 * n + 4 * k))
        .collect::<Option<Vec<_>>>()?;
    let vel_m_s = (0..n)
        .map(|k| vec3(44 + 16 * n + 12 * k))
        .collect::<Option<Vec<_>>>()?;
    let pairs = |from: usize, count: usize| {
        (0..count)
            .map(|k| {
                let at = from + 12 * k;
                Some(PairForce {
                    i: u32_at(at)?,
                    j: u32_at(at + 4)?,
                    tension_n: f32_at(at + 8)?,
                })
            })
            .collect::<Option<Vec<_>>>()
    };
    let at = 44 + 28 * n;
    let bridges = pairs(at, nb)?;
    let compressive_contacts = pairs(at + 12 * nb, nc)?;
    let at = at + 12 * (nb + nc);
    let plane_contacts = (0..np)
        .map(|k| {
            Some(PlaneContact {
                particle: u32_at(at + 16 * k)?,
                force_n: vec3(at + 16 * k + 4)?,
            })
        })
        .collect::<Option<Vec<_>>>()?;
    Some(RawFrame {
        step: u64::from_le_bytes(b.get(4..12)?.try_into().ok()?),
        t_s: f64_at(12)?,
        d_p: f64_at(20)?,
        pos_m,
        radius_m,
        vel_m_s,
        bridges,
        compressive_contacts,
        plane_contacts,
    })
}

/// The raw frames (`/agglo/frame`) of an MCAP recording, in order.
pub fn read_raw_frames(path: &Path) -> std::io::Result<Vec<RawFrame>> {
    let bytes = std::fs::read(path)?;
    let mut out = Vec::new();
    for msg in mcap::MessageStream::new(&bytes).map_err(io_err)? {
        let msg = msg.map_err(io_err)?;
        if msg.channel.topic == "/agglo/frame" {
            out.push(decode_frame(&msg.data).ok_or_else(|| {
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
        let topics: [(&'static str, &str, &str); 4] = [
            (
                "/agglo/particles",
                "foxglove.PointCloud",
                POINT_CLOUD_SCHEMA,
            ),
            (
                "/agglo/tensile_bridges",
                "foxglove.SceneUpdate",
                SCENE_UPDATE_SCHEMA,
            ),
            ("/agglo/plane", "foxglove.SceneUpdate", SCENE_UPDATE_SCHEMA),
            ("/agglo/stress", "agglo.Sample", SAMPLE_SCHEMA),
        ];
        for (topic, name, schema) in topics {
            let schema_id = writer
                .add_schema(name, "jsonschema", schema.as_bytes())
                .map_err(io_err)?;
            let id = writer
                .add_channel(schema_id, topic, "json", &BTreeMap::new())
                .map_err(io_err)?;
            channels.insert(topic, id);
        }
        // The raw frames: no schema language describes a packed binary record, so the layout travels
        // in the channel's metadata.
        let raw_schema = writer
            .add_schema("agglo.FrameV1", "", &[])
            .map_err(io_err)?;
        let metadata = BTreeMap::from([("layout".to_owned(), FRAME_LAYOUT.to_owned())]);
        let id = writer
            .add_channel(raw_schema, "/agglo/frame", "agglo.frame.v1", &metadata)
            .map_err(io_err)?;
        channels.insert("/agglo/frame", id);
        Ok(McapRecorder {
            writer,
            path: path.to_owned(),
            channels,
            messages: BTreeMap::new(),
            frames: 0,
        })
    }

    fn write(
        &mut self,
        topic: &'static str,
        log_time: u64,
        message: &Value,
    ) -> std::io::Result<()> {
        let data = serde_json::to_vec(message).map_err(std::io::Error::other)?;
        self.write_bytes(topic, log_time, &data)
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
        let stamp = json!({ "sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000 });
        let pose = json!({
            "position": { "x": 0.0, "y": 0.0, "z": 0.0 },
            "orientation": { "x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0 }
        });
        let mut bytes = Vec::with_capacity(16 * f.raw.pos_m.len());
        for (x, r) in f.raw.pos_m.iter().zip(&f.raw.radius_m) {
            for v in [x[0], x[1], x[2], *r] {
                bytes.extend_from_slice(&v.to_le_bytes());
            }
        }
        let float32 = 7; // foxglove NumericType FLOAT32
        let fields: Vec<Value> = ["x", "y", "z", "radius"]
            .iter()
            .enumerate()
            .map(|(k, n)| json!({ "name": n, "offset": 4 * k, "type": float32 }))
            .collect();
        let cloud = json!({
            "timestamp": stamp, "frame_id": "world", "pose": pose, "point_stride": 16,
            "fields": fields,
            "data": base64::engine::general_purpose::STANDARD.encode(&bytes),
        });
        self.write("/agglo/particles", ns, &cloud)?;

        let mean_r = f.mean_radius_m();
        // The line lists are written as text directly: building a JSON value per point would cost more
        // than the rest of the frame.
        let color = |rgba: [f32; 4]| {
            format!(
                r#"{{"r":{},"g":{},"b":{},"a":{}}}"#,
                rgba[0], rgba[1], rgba[2], rgba[3]
            )
        };
        let pose_text =
            r#"{"position":{"x":0,"y":0,"z":0},"orientation":{"x":0,"y":0,"z":0,"w":1}}"#;
        let line_list = |out: &mut String, pairs: &[&PairForce], thickness: f32, rgba: [f32; 4]| {
            use std::fmt::Write;
            let _ = write!(
                out,
                r#"{{"type":2,"pose":{pose_text},"thickness":{thickness},"scale_invariant":false,"color":{},"colors":[],"indices":[],"points":["#,
                color(rgba)
            );
            for (k, p) in pairs.iter().enumerate() {
                for (m, q) in [p.i, p.j].into_iter().enumerate() {
                    let x = f.raw.pos_m[q as usize];
                    let sep = if k + m == 0 { "" } else { "," };
                    let _ = write!(out, r#"{sep}{{"x":{},"y":{},"z":{}}}"#, x[0], x[1], x[2]);
                }
            }
            out.push_str("]}");
        };
        let entity = |id: &str, lines: &str, cubes: &str| {
            format!(
                r#"{{"deletions":[],"entities":[{{"timestamp":{stamp},"frame_id":"world","id":"{id}","lifetime":{{"sec":0,"nsec":0}},"frame_locked":false,"metadata":[],"arrows":[],"cubes":[{cubes}],"spheres":[],"cylinders":[],"lines":[{lines}],"triangles":[],"texts":[],"models":[]}}]}}"#
            )
        };
        let tensile: Vec<&PairForce> = f.raw.bridges.iter().filter(|b| b.tension_n > 0.0).collect();
        let f_max = tensile.iter().map(|b| b.tension_n).fold(0.0, f32::max);
        let mut lines = String::new();
        for c in 0..FORCE_CLASSES {
            let n = FORCE_CLASSES as f32;
            let (lo, hi) = (c as f32, (c + 1) as f32);
            let class: Vec<&PairForce> = tensile
                .iter()
                .copied()
                .filter(|b| {
                    let x = b.tension_n / f_max * n;
                    x > lo && (x <= hi || c + 1 == FORCE_CLASSES)
                })
                .collect();
            if class.is_empty() {
                continue;
            }
            if !lines.is_empty() {
                lines.push(',');
            }
            let s = hi / n;
            line_list(
                &mut lines,
                &class,
                0.6 * mean_r * s,
                [1.0, 1.0 - s, 0.2 * (1.0 - s), 1.0],
            );
        }
        self.write_bytes(
            "/agglo/tensile_bridges",
            ns,
            entity("tensile", &lines, "").as_bytes(),
        )?;
        if self.frames == 0 {
            let ([cx, cy], half) = f.plane_patch_m();
            let side = 2.0 * half;
            let plate = format!(
                r#"{{"pose":{{"position":{{"x":{cx},"y":{cy},"z":{}}},"orientation":{{"x":0,"y":0,"z":0,"w":1}}}},"size":{{"x":{side},"y":{side},"z":{}}},"color":{}}}"#,
                -0.05 * mean_r,
                0.1 * mean_r,
                color([0.5, 0.5, 0.5, 0.5])
            );
            self.write_bytes("/agglo/plane", ns, entity("plane", "", &plate).as_bytes())?;
        }
        let sample = serde_json::to_value(f.sample).map_err(std::io::Error::other)?;
        self.write("/agglo/stress", ns, &sample)?;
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

    #[test]
    fn a_raw_frame_decodes_to_what_was_encoded() {
        let f = Frame {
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
        };
        let b = encode_frame(&f);
        let d = decode_frame(&b).unwrap();
        assert_eq!((d.step, d.t_s, d.d_p), (f.raw.step, f.raw.t_s, f.raw.d_p));
        assert_eq!(d.pos_m, f.raw.pos_m);
        assert_eq!(d.radius_m, f.raw.radius_m);
        assert_eq!(d.vel_m_s, f.raw.vel_m_s);
        assert_eq!(d.bridges, f.raw.bridges);
        assert_eq!(d.compressive_contacts, f.raw.compressive_contacts);
        assert_eq!(d.plane_contacts, f.raw.plane_contacts);
        assert_eq!(decode_frame(&b[..b.len() - 1]), None, "a truncated frame");
    }
}
