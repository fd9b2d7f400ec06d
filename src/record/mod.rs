//! Recordings of an impact: full frames handed by the impact loop to sinks (the step
//! does no I/O; `scene::impact` calls a sink every `impact.frame_every_steps` from first contact on).
//!
//! [`Frame`] is the borrowed world turned into plain columns (positions, radii, velocities as `f32`, which
//! is plenty for viewing: 1e-7 relative on a centimetre), every liquid bridge and every compressive
//! contact as a pair record with its total normal force, the plane contacts, and the sample's scalars.
//! Writers turn frames into files: `mcap` (feature `mcap`) and `rrd` (Rerun, feature `rerun`).
//! Both implement [`FrameSink`]; [`sinks`] opens those this build has. Building a frame is pure and
//! tested here.

#[cfg(feature = "mcap")]
pub mod mcap;
#[cfg(feature = "rerun")]
pub mod rrd;

use std::collections::BTreeMap;
use std::io;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::engine::World;
use crate::measure::Sample;

/// A writer of recording frames: the MCAP and the Rerun recorders.
pub trait FrameSink {
    /// Writes one frame.
    fn frame(&mut self, f: &Frame) -> io::Result<()>;
    /// Writes what the file still lacks, closes it and says what it holds.
    fn finish(self: Box<Self>) -> io::Result<RecordingSummary>;
}

/// A recording format.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// MCAP, typed channels (feature `mcap`).
    Mcap,
    /// Rerun's `.rrd` (feature `rerun`).
    Rrd,
}

impl Format {
    /// The recording's file name in an impact artefact.
    pub const fn file_name(self) -> &'static str {
        match self {
            Format::Mcap => "impact.mcap",
            Format::Rrd => "impact.rrd",
        }
    }
}

/// The sinks of the formats this build has (features `mcap`, `rerun`), each writing its file in `dir`;
/// the Rerun recording named `name` (the case's label) with the id `id` (the impact's key), its
/// particles coloured by `colour_by`, velocities scaled by `v0_m_s`.
#[allow(clippy::vec_init_then_push)] // which pushes there are depends on the features
pub fn sinks(
    dir: &Path,
    name: &str,
    id: &str,
    colour_by: crate::scene::impact::ParticleColour,
    v0_m_s: f64,
) -> io::Result<Vec<(Format, Box<dyn FrameSink>)>> {
    let _ = (dir, name, id, colour_by, v0_m_s);
    #[allow(unused_mut)] // without the features, nothing is pushed
    let mut out: Vec<(Format, Box<dyn FrameSink>)> = Vec::new();
    #[cfg(feature = "mcap")]
    out.push((
        Format::Mcap,
        Box::new(mcap::McapRecorder::create(
            &dir.join(Format::Mcap.file_name()),
        )?),
    ));
    #[cfg(feature = "rerun")]
    out.push((
        Format::Rrd,
        Box::new(rrd::RrdRecorder::create(
            &dir.join(Format::Rrd.file_name()),
            &rrd::RecordingIdentity {
                name: name.to_owned(),
                id: id.to_owned(),
            },
            colour_by,
            v0_m_s,
        )?),
    ));
    Ok(out)
}

/// What a finished recording holds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RecordingSummary {
    /// Frames written.
    pub frames: u64,
    /// Messages per topic (MCAP) or rows per entity (Rerun).
    pub messages: BTreeMap<String, u64>,
    /// File size \[bytes\].
    pub bytes: u64,
}

/// A pair in a frame: particles `i < j` and the total normal force of the pair (contact, damping,
/// cohesion, lubrication) \[N\], positive in tension.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PairForce {
    /// First particle (index in the frame's columns).
    pub i: u32,
    /// Second particle.
    pub j: u32,
    /// Total normal force, positive when the pair pulls its particles together \[N\].
    pub tension_n: f32,
}

/// A particle touching the plane and the force the plane exerts on it \[N\].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlaneContact {
    /// Particle index.
    pub particle: u32,
    /// Force on the particle \[N\].
    pub force_n: [f32; 3],
}

/// The patch of the plane that every drawing of a frame shows ([`Frame::plane_patch_m`]) for particles
/// at `pos_m` with radii `radius_m`.
pub fn plane_patch_m(pos_m: &[[f32; 3]], radius_m: &[f32]) -> ([f32; 2], f32) {
    let n = pos_m.len().max(1) as f32;
    let cx = pos_m.iter().map(|p| p[0]).sum::<f32>() / n;
    let cy = pos_m.iter().map(|p| p[1]).sum::<f32>() / n;
    let reach = pos_m
        .iter()
        .zip(radius_m)
        .map(|(p, r)| (p[0] - cx).hypot(p[1] - cy) + r)
        .fold(0.0, f32::max);
    ([cx, cy], 1.5 * reach)
}

/// A frame as the MCAP recording's raw frames store it (the protobuf message `agglo.Frame`): every particle (as `f32`
/// columns, plenty for viewing: 1e-7 relative on a centimetre), bridge and contact.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RawFrame {
    /// Steps since the start of the impact run.
    pub step: u64,
    /// Time since first contact \[s\].
    pub t_s: f64,
    /// `D_p`.
    pub d_p: f64,
    /// Particle centres \[m\].
    pub pos_m: Vec<[f32; 3]>,
    /// Particle radii \[m\].
    pub radius_m: Vec<f32>,
    /// Particle velocities \[m/s\].
    pub vel_m_s: Vec<[f32; 3]>,
    /// Every liquid bridge with its total normal force (tensile when positive).
    pub bridges: Vec<PairForce>,
    /// Every pair in contact whose total normal force pushes.
    pub compressive_contacts: Vec<PairForce>,
    /// Particles touching the plane, with the plane's force on each.
    pub plane_contacts: Vec<PlaneContact>,
}

/// One frame of an impact: what the raw frames store, and the time-series sample taken with it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Frame {
    /// The particles, bridges and contacts (what the MCAP recording's raw frames hold).
    pub raw: RawFrame,
    /// The time-series sample taken at this frame.
    pub sample: Sample,
    /// Each particle's fragment, 0 the heaviest (`measure::budget::fragments`), when the particles
    /// are coloured by fragment (`impact.colour_particles_by = "fragment"`).
    pub fragment: Option<Vec<u32>>,
    /// The energy budget at this frame, when the impact books it (`impact.budget`).
    pub budget: Option<crate::measure::budget::BudgetRow>,
}

impl Frame {
    /// The frame's time since first contact in whole nanoseconds (rounded), the time stamp of both
    /// writers.
    pub fn t_ns(&self) -> u64 {
        (self.raw.t_s.max(0.0) * 1e9).round() as u64
    }

    /// The mean particle radius \[m\] (0 for no particles).
    pub fn mean_radius_m(&self) -> f32 {
        self.raw.radius_m.iter().sum::<f32>() / self.raw.radius_m.len().max(1) as f32
    }

    /// The square patch of the plane z = 0 that both writers draw: centred under the particles'
    /// centroid, reaching 1.5 times as far as the farthest particle (plus its radius) horizontally.
    /// Returns the centre `(x, y)` and the half side \[m\].
    pub fn plane_patch_m(&self) -> ([f32; 2], f32) {
        plane_patch_m(&self.raw.pos_m, &self.raw.radius_m)
    }

    /// The frame of `world` at `sample`, its particles in their given order (whatever their order in
    /// memory; see `World::given_index`).
    pub fn of(world: &World, step: u64, sample: &Sample) -> Frame {
        let p = &world.particles;
        let f32x3 = |v: &nalgebra::Vector3<f64>| [v.x as f32, v.y as f32, v.z as f32];
        let mut bridges = Vec::new();
        let mut compressive_contacts = Vec::new();
        for pair in world.pairs() {
            let tension_n = -(world.pair_force_on_i_n(pair).dot(&pair.normal)) as f32;
            let (i, j) = world.given_pair(pair.i, pair.j);
            let record = PairForce { i, j, tension_n };
            if pair.has_bridge() {
                bridges.push(record);
            }
            if pair.in_contact && tension_n < 0.0 {
                compressive_contacts.push(record);
            }
        }
        // In pair order of the given indices (already so when the memory keeps the given order).
        bridges.sort_by_key(|r| (r.i, r.j));
        compressive_contacts.sort_by_key(|r| (r.i, r.j));
        let order: Vec<usize> = world.in_given_order().collect();
        let plane_contacts = (0..world.planes().len())
            .flat_map(|plane| order.iter().enumerate().map(move |(g, &k)| (plane, g, k)))
            .filter_map(|(plane, g, k)| {
                let f = world.plane_force_on_particle_n(plane, k);
                (f != nalgebra::Vector3::zeros()).then(|| PlaneContact {
                    particle: g as u32,
                    force_n: f32x3(&f),
                })
            })
            .collect();
        Frame {
            raw: RawFrame {
                step,
                t_s: sample.t_s,
                d_p: sample.d_p,
                pos_m: order.iter().map(|&k| f32x3(&p.pos_m[k])).collect(),
                radius_m: order.iter().map(|&k| p.radius_m[k] as f32).collect(),
                vel_m_s: order.iter().map(|&k| f32x3(&p.vel_m_s[k])).collect(),
                bridges,
                compressive_contacts,
                plane_contacts,
            },
            sample: *sample,
            fragment: None,
            budget: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::{ParticleSpec, Plane, WorldParams};
    use crate::physics::BridgeParams;
    use nalgebra::Vector3;

    #[test]
    fn a_stretched_bridge_is_tensile_and_a_resting_sphere_pushes_the_plane() {
        // Two 1 mm spheres with a gap of 10 µm and a bridge; the lower one rests in the plane.
        let d = 1e-3;
        let specs = [
            ParticleSpec::at_rest(Vector3::new(0.0, 0.0, 0.5 * d - 1e-7), d),
            ParticleSpec::at_rest(Vector3::new(0.0, 0.0, 1.5 * d + 1e-5), d),
        ];
        let params = WorldParams {
            bridges: Some(BridgeParams::default()),
            gravity_m_s2: [0.0, 0.0, -9.81],
            time_step_s: 1e-8,
            ..WorldParams::default()
        };
        let mut w = World::new(&params, &specs, &[Plane::floor(0.0)]).unwrap();
        w.wet();
        w.step();
        let f = Frame::of(&w, 1, &Sample::default());
        assert_eq!(f.raw.pos_m.len(), 2);
        // Both spheres on the z axis: the patch is centred there and reaches 1.5 radii.
        let ([cx, cy], half) = f.plane_patch_m();
        assert!(cx.abs() < 1e-12 && cy.abs() < 1e-12, "{cx} {cy}");
        assert_eq!(half, 1.5 * 0.5e-3);
        assert_eq!(f.raw.bridges.len(), 1);
        assert!(f.raw.bridges[0].tension_n > 0.0, "{:?}", f.raw.bridges);
        assert!(f.raw.compressive_contacts.is_empty());
        assert_eq!(f.raw.plane_contacts.len(), 1);
        assert_eq!(f.raw.plane_contacts[0].particle, 0);
        assert!(f.raw.plane_contacts[0].force_n[2] > 0.0);
    }
}
