//! The raw frame's protobuf message, `agglo.Frame` ([`FrameMessage`]): its fields, its descriptor, and
//! its encoding and decoding; and the packed layout of older recordings ([`AGF1_LAYOUT`]).

use prost::Message;

use super::{Frame, PairForce, PlaneContact, RawFrame};

/// The protobuf message of an `/agglo/frame` record, `agglo.Frame` (proto3). Particles are columns
/// (`pos_m` and `vel_m_s` hold x, y, z of each particle in turn), pairs are parallel columns in the
/// order of the frame's pair records (`i < j`). Its descriptor, [`frame_descriptor_set`], travels in
/// the file; [`FRAME_FIELDS`] is the one list of its fields.
#[derive(Clone, PartialEq, prost::Message)]
pub struct FrameMessage {
    /// Steps since the start of the impact run.
    #[prost(uint64, tag = "1")]
    pub step: u64,
    /// Time since first contact \[s\].
    #[prost(double, tag = "2")]
    pub t_s: f64,
    /// `D_p = v0 t/<d>`.
    #[prost(double, tag = "3")]
    pub d_p: f64,
    /// Particle centres, x, y, z per particle \[m\].
    #[prost(float, repeated, tag = "4")]
    pub pos_m: Vec<f32>,
    /// Particle radii \[m\].
    #[prost(float, repeated, tag = "5")]
    pub radius_m: Vec<f32>,
    /// Particle velocities, x, y, z per particle \[m/s\].
    #[prost(float, repeated, tag = "6")]
    pub vel_m_s: Vec<f32>,
    /// First particle of each liquid bridge.
    #[prost(uint32, repeated, tag = "7")]
    pub bridge_i: Vec<u32>,
    /// Second particle of each liquid bridge.
    #[prost(uint32, repeated, tag = "8")]
    pub bridge_j: Vec<u32>,
    /// Total normal force of each bridged pair, positive pulling \[N\].
    #[prost(float, repeated, tag = "9")]
    pub bridge_tension_n: Vec<f32>,
    /// First particle of each compressive contact.
    #[prost(uint32, repeated, tag = "10")]
    pub compressive_i: Vec<u32>,
    /// Second particle of each compressive contact.
    #[prost(uint32, repeated, tag = "11")]
    pub compressive_j: Vec<u32>,
    /// Total normal force of each compressive contact (negative) \[N\].
    #[prost(float, repeated, tag = "12")]
    pub compressive_tension_n: Vec<f32>,
    /// Particles touching the plane.
    #[prost(uint32, repeated, tag = "13")]
    pub plane_particle: Vec<u32>,
    /// The plane's force on each, x, y, z per contact \[N\].
    #[prost(float, repeated, tag = "14")]
    pub plane_force_n: Vec<f32>,
}

/// The fields of `agglo.Frame`: name, tag, protobuf type and whether repeated, in tag order; the
/// descriptor is made from this list and a test checks it against [`FrameMessage`]'s encoding.
pub const FRAME_FIELDS: [(&str, i32, FieldType, bool); 14] = [
    ("step", 1, FieldType::Uint64, false),
    ("t_s", 2, FieldType::Double, false),
    ("d_p", 3, FieldType::Double, false),
    ("pos_m", 4, FieldType::Float, true),
    ("radius_m", 5, FieldType::Float, true),
    ("vel_m_s", 6, FieldType::Float, true),
    ("bridge_i", 7, FieldType::Uint32, true),
    ("bridge_j", 8, FieldType::Uint32, true),
    ("bridge_tension_n", 9, FieldType::Float, true),
    ("compressive_i", 10, FieldType::Uint32, true),
    ("compressive_j", 11, FieldType::Uint32, true),
    ("compressive_tension_n", 12, FieldType::Float, true),
    ("plane_particle", 13, FieldType::Uint32, true),
    ("plane_force_n", 14, FieldType::Float, true),
];

/// The protobuf scalar types of `agglo.Frame`'s fields.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FieldType {
    /// `double`.
    Double,
    /// `float`.
    Float,
    /// `uint64`.
    Uint64,
    /// `uint32`.
    Uint32,
}

/// The raw frames' schema name.
pub const FRAME_SCHEMA: &str = "agglo.Frame";

/// `agglo.Frame`'s descriptor, a serialized `google.protobuf.FileDescriptorSet` of one file
/// (`agglo/frame.proto`, proto3, package `agglo`): what the MCAP schema record holds.
pub fn frame_descriptor_set() -> Vec<u8> {
    use prost_types::field_descriptor_proto::{Label, Type};
    let field = |&(name, number, ty, repeated): &(&str, i32, FieldType, bool)| {
        prost_types::FieldDescriptorProto {
            name: Some(name.to_owned()),
            json_name: Some(name.to_owned()),
            number: Some(number),
            label: Some(if repeated {
                Label::Repeated
            } else {
                Label::Optional
            } as i32),
            r#type: Some(match ty {
                FieldType::Double => Type::Double,
                FieldType::Float => Type::Float,
                FieldType::Uint64 => Type::Uint64,
                FieldType::Uint32 => Type::Uint32,
            } as i32),
            ..Default::default()
        }
    };
    let file = prost_types::FileDescriptorProto {
        name: Some("agglo/frame.proto".to_owned()),
        package: Some("agglo".to_owned()),
        syntax: Some("proto3".to_owned()),
        message_type: vec![prost_types::DescriptorProto {
            name: Some("Frame".to_owned()),
            field: FRAME_FIELDS.iter().map(field).collect(),
            ..Default::default()
        }],
        ..Default::default()
    };
    prost_types::FileDescriptorSet { file: vec![file] }.encode_to_vec()
}

impl FrameMessage {
    /// The message of `raw`.
    pub fn of(raw: &RawFrame) -> FrameMessage {
        let pairs = |p: &[PairForce]| {
            (
                p.iter().map(|b| b.i).collect(),
                p.iter().map(|b| b.j).collect(),
                p.iter().map(|b| b.tension_n).collect(),
            )
        };
        let (bridge_i, bridge_j, bridge_tension_n) = pairs(&raw.bridges);
        let (compressive_i, compressive_j, compressive_tension_n) =
            pairs(&raw.compressive_contacts);
        FrameMessage {
            step: raw.step,
            t_s: raw.t_s,
            d_p: raw.d_p,
            pos_m: raw.pos_m.iter().flatten().copied().collect(),
            radius_m: raw.radius_m.clone(),
            vel_m_s: raw.vel_m_s.iter().flatten().copied().collect(),
            bridge_i,
            bridge_j,
            bridge_tension_n,
            compressive_i,
            compressive_j,
            compressive_tension_n,
            plane_particle: raw.plane_contacts.iter().map(|c| c.particle).collect(),
            plane_force_n: raw.plane_contacts.iter().flat_map(|c| c.force_n).collect(),
        }
    }

    /// The frame this message holds; `None` if its columns disagree in length.
    pub fn to_raw(&self) -> Option<RawFrame> {
        let n = self.radius_m.len();
        let vec3 = |v: &[f32], count: usize| {
            (v.len() == 3 * count).then(|| v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect())
        };
        let pairs = |i: &[u32], j: &[u32], t: &[f32]| {
            (i.len() == j.len() && j.len() == t.len()).then(|| {
                (i.iter().zip(j).zip(t))
                    .map(|((&i, &j), &tension_n)| PairForce { i, j, tension_n })
                    .collect()
            })
        };
        let plane_force: Vec<[f32; 3]> = vec3(&self.plane_force_n, self.plane_particle.len())?;
        Some(RawFrame {
            step: self.step,
            t_s: self.t_s,
            d_p: self.d_p,
            pos_m: vec3(&self.pos_m, n)?,
            radius_m: self.radius_m.clone(),
            vel_m_s: vec3(&self.vel_m_s, n)?,
            bridges: pairs(&self.bridge_i, &self.bridge_j, &self.bridge_tension_n)?,
            compressive_contacts: pairs(
                &self.compressive_i,
                &self.compressive_j,
                &self.compressive_tension_n,
            )?,
            plane_contacts: (self.plane_particle.iter().zip(plane_force))
                .map(|(&particle, force_n)| PlaneContact { particle, force_n })
                .collect(),
        })
    }
}

/// `frame` as an `agglo.Frame` protobuf message.
pub fn encode_frame(f: &Frame) -> Vec<u8> {
    FrameMessage::of(&f.raw).encode_to_vec()
}

/// Decodes an `agglo.Frame` message; `None` if the bytes are not one.
pub fn decode_frame(b: &[u8]) -> Option<RawFrame> {
    FrameMessage::decode(b).ok()?.to_raw()
}

/// The packed binary layout of the raw frames of recordings written before they were protobuf
/// (little-endian; message encoding `agglo.frame.v1`, the layout in the channel's metadata).
pub const AGF1_LAYOUT: &str = "magic b'AGF1'; u64 step; f64 t_s; f64 d_p; u32 n_particles, n_bridges, \
n_compressive, n_plane; f32 pos_m[n_particles][3]; f32 radius_m[n_particles]; \
f32 vel_m_s[n_particles][3]; (u32 i, u32 j, f32 tension_n)[n_bridges]; \
(u32 i, u32 j, f32 tension_n)[n_compressive]; (u32 particle, f32 force_n[3])[n_plane]";

/// Decodes a raw frame of [`AGF1_LAYOUT`] (older recordings); `None` if the bytes are not one.
pub fn decode_agf1_frame(b: &[u8]) -> Option<RawFrame> {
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
