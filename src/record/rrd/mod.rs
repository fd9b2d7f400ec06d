//! Impact frames as a Rerun recording (.rrd, feature `rerun`; rerun 0.36.3's chunks and encoder,
//! written offline to a file, beside the MCAP recording of the same frames).
//!
//! Entities: `world/particles` (Points3D, radii, coloured by `impact.colour_particles_by`: by default
//! the speed on the frame's own range), `world/bridges/tensile` (LineStrips3D, one strip per pulling
//! bridge, radius ∝ force with the frame's strongest at 0.3 r̄ as in each panel of the paper's Fig.
//! 2c,d, colour yellow → red by force, and each bridge's force in newtons as the extra component
//! `tension_n`, shown on selection), `world/contacts/compressive` (LineStrips3D, grey, toggled
//! apart), `world/plane` (static Boxes3D), and the time series under `stress/` (σ_xx, σ_yy, σ_t),
//! `energy/kinetic_j` and `bridges/count`, `bridges/tensile`; with `impact.budget`, the energy budget
//! under `budget/`: each stored energy (`budget/stored/<name>_j`), each mechanism's work
//! (`budget/dissipated/<name>_j`) and their sum `budget/total_j`, flat when the budget closes.
//! Particles coloured by fragment take the frame's fragment labels (the heaviest grey). Timelines: `t`
//! (seconds since first contact), `D_p×1e4` (the travelled distance `D_p = v0 t/<d>` times 10⁴, a
//! sequence because Rerun timelines are integers; 1e-4 resolves every frame) and `frame`; no
//! wall-clock one.
//!
//! Each recording is named by its case's label and identified by its impact's key
//! ([`RecordingIdentity`]), so that `rerun data/runs/<name>/*.rrd` opens the sweep as a gallery of
//! recordings told apart by name; and each embeds the network blueprint `viz/agglo_network.rbl` (made
//! by viz/blueprint.py) as the default blueprint of the application `agglo`: the viewer lays the
//! recording out with it, unless a blueprint is given on its command line.
//!
//! The file is the same bytes for the same frames and identity (`file`).

mod file;

use std::collections::BTreeMap;
use std::io;
use std::path::Path;

use rerun::{TimeCell, TimePoint};

use super::{Frame, RecordingSummary};
use crate::scene::impact::ParticleColour;

/// The recording's application id; the blueprints in `viz/` are blueprints for it.
pub const APPLICATION_ID: &str = "agglo";
/// Name of the D_p timeline; its integer value is `D_p × D_P_SCALE`.
pub const D_P_TIMELINE: &str = "D_p×1e4";
/// Scale of the D_p timeline.
pub const D_P_SCALE: f64 = 1e4;

/// The blueprint every recording embeds: `viz/agglo_network.rbl`, as committed (viz/blueprint.py
/// makes it).
pub const BLUEPRINT: &[u8] = include_bytes!("../../../viz/agglo_network.rbl");

/// What names a recording in the viewer: its name (the case's label) and its id (the impact's key,
/// the same for every run of that impact).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RecordingIdentity {
    /// The recording's name.
    pub name: String,
    /// The recording's id.
    pub id: String,
}

/// Writes frames to a .rrd file: what each frame draws, and how (`file::RrdFile` makes the file the
/// same bytes for the same frames).
pub struct RrdRecorder {
    file: file::RrdFile,
    colour_by: ParticleColour,
    /// The scale of the vertical velocity's colour: v0 [m/s].
    v0_m_s: f32,
    rows: BTreeMap<String, u64>,
    frames: u64,
}

fn rgb(c: colorous::Color) -> rerun::Color {
    rerun::Color::from_rgb(c.r, c.g, c.b)
}

/// A sequential scale for the particles, `x` in [0, 1]: violet through blue to green (d3's "cool",
/// to three quarters), apart from the bridges' yellow → red.
fn cool(x: f32) -> rerun::Color {
    rgb(colorous::COOL.eval_continuous(f64::from(0.75 * x.clamp(0.0, 1.0))))
}

/// The look of each time series: its name and colour (the panels' titles name the colours, and the
/// plots have no legend to cover them).
const SERIES: [(&str, &str, [u8; 3]); 6] = [
    ("stress/sigma_t_pa", "σ_t", [230, 85, 13]),
    ("stress/sigma_xx_pa", "σ_xx", [66, 146, 198]),
    ("stress/sigma_yy_pa", "σ_yy", [116, 196, 118]),
    ("energy/kinetic_j", "kinetic energy", [240, 240, 240]),
    ("bridges/count", "all bridges", [170, 170, 170]),
    ("bridges/tensile", "bridges that pull", [253, 141, 60]),
];

/// The look of the energy budget's `k`-th of `n` stored energies (blues) or works (oranges), and of
/// their sum (white).
fn budget_colour(kind: &str, k: usize, n: usize) -> rerun::Color {
    let x = 0.35 + 0.55 * k as f64 / n.max(2).saturating_sub(1) as f64;
    match kind {
        "stored" => rgb(colorous::BLUES.eval_continuous(x)),
        "dissipated" => rgb(colorous::ORANGES.eval_continuous(x)),
        _ => rerun::Color::from_rgb(240, 240, 240),
    }
}

/// Fragment `k` (0 the heaviest) → colour: the heaviest light grey, so that what breaks off stands out
/// in Tableau's ten colours, in order of mass (then again from the first).
fn fragment_colour(k: u32) -> rerun::Color {
    if k == 0 {
        return rerun::Color::from_rgb(200, 200, 200);
    }
    let c = colorous::TABLEAU10[(k as usize - 1) % colorous::TABLEAU10.len()];
    rerun::Color::from_rgb(c.r, c.g, c.b)
}

/// Force → colour, `x` the force over the frame's strongest: pale yellow (weak) to dark red.
fn force_colour(x: f32) -> rerun::Color {
    rgb(colorous::YELLOW_ORANGE_RED.eval_continuous(f64::from(0.15 + 0.85 * x.clamp(0.0, 1.0))))
}

/// `values` mapped onto [0, 1] by the range of their own: the smallest 0, the largest 1 (all 0 when
/// they are equal).
fn on_own_range(values: &[f32]) -> impl Iterator<Item = f32> + '_ {
    let (lo, hi) = values
        .iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    let span = hi - lo;
    values
        .iter()
        .map(move |&v| if span > 0.0 { (v - lo) / span } else { 0.0 })
}

impl RrdRecorder {
    /// Creates `path` for the recording `identity`, with the default blueprint; particles coloured by
    /// `colour_by`, vertical velocities on the scale `v0_m_s`.
    pub fn create(
        path: &Path,
        identity: &RecordingIdentity,
        colour_by: ParticleColour,
        v0_m_s: f64,
    ) -> io::Result<RrdRecorder> {
        let mut r = RrdRecorder {
            file: file::RrdFile::create(path, identity)?,
            colour_by,
            v0_m_s: v0_m_s as f32,
            rows: BTreeMap::new(),
            frames: 0,
        };
        r.log_static("world", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP())?;
        Ok(r)
    }

    fn log(
        &mut self,
        time: &TimePoint,
        entity: &str,
        what: &dyn rerun::AsComponents,
    ) -> io::Result<()> {
        self.file.send(entity.into(), time.clone(), what)?;
        *self.rows.entry(entity.to_owned()).or_default() += 1;
        Ok(())
    }

    fn log_static(&mut self, entity: &str, what: &dyn rerun::AsComponents) -> io::Result<()> {
        self.log(&TimePoint::default(), entity, what)
    }

    /// Logs one frame.
    pub fn frame(&mut self, f: &Frame) -> io::Result<()> {
        let time = TimePoint::from([
            (
                "t",
                TimeCell::from_duration_nanos(i64::try_from(f.t_ns()).unwrap_or(i64::MAX)),
            ),
            ("frame", TimeCell::from_sequence(self.frames as i64)),
            (
                D_P_TIMELINE,
                TimeCell::from_sequence((f.raw.d_p * D_P_SCALE).round() as i64),
            ),
        ]);
        let time = &time;
        let mean_r = f.mean_radius_m();
        if self.frames == 0 {
            let ([cx, cy], half) = f.plane_patch_m();
            self.log_static(
                "world/plane",
                &rerun::Boxes3D::from_centers_and_half_sizes(
                    [[cx, cy, -0.05 * mean_r]],
                    [[half, half, 0.05 * mean_r]],
                )
                .with_colors([rerun::Color::from_unmultiplied_rgba(128, 128, 128, 128)]),
            )?;
        }
        let colours = self.particle_colours(f);
        self.log(
            time,
            "world/particles",
            &rerun::Points3D::new(f.raw.pos_m.iter().copied())
                .with_radii(f.raw.radius_m.iter().copied())
                .with_colors(colours),
        )?;
        let tensile: Vec<_> = f.raw.bridges.iter().filter(|b| b.tension_n > 0.0).collect();
        let f_max = tensile
            .iter()
            .map(|b| b.tension_n)
            .fold(f32::MIN_POSITIVE, f32::max);
        let strip = |i: u32, j: u32| vec![f.raw.pos_m[i as usize], f.raw.pos_m[j as usize]];
        let strips = rerun::LineStrips3D::new(tensile.iter().map(|b| strip(b.i, b.j)))
            .with_radii(tensile.iter().map(|b| 0.3 * mean_r * b.tension_n / f_max))
            .with_colors(tensile.iter().map(|b| force_colour(b.tension_n / f_max)));
        let forces = rerun::AnyValues::default().with_component::<rerun::components::Scalar>(
            "tension_n",
            tensile.iter().map(|b| f64::from(b.tension_n)),
        );
        self.log(
            time,
            "world/bridges/tensile",
            &[&strips as &dyn rerun::AsComponents, &forces],
        )?;
        self.log(
            time,
            "world/contacts/compressive",
            &rerun::LineStrips3D::new(f.raw.compressive_contacts.iter().map(|c| strip(c.i, c.j)))
                .with_radii([0.05 * mean_r])
                .with_colors([rerun::Color::from_rgb(150, 150, 170)]),
        )?;
        if self.frames == 0 {
            for (path, name, [r, g, b]) in SERIES {
                self.log_static(
                    path,
                    &rerun::SeriesLines::new()
                        .with_names([name])
                        .with_colors([rerun::Color::from_rgb(r, g, b)]),
                )?;
            }
            if let Some(b) = &f.budget {
                let stored: Vec<_> = b.stored.named_j().into_iter().collect();
                let works: Vec<_> = b.dissipation.named_j().into_iter().collect();
                for (kind, names) in [("stored", &stored), ("dissipated", &works)] {
                    for (k, (name, _)) in names.iter().enumerate() {
                        self.log_static(
                            &format!("budget/{kind}/{name}"),
                            &rerun::SeriesLines::new()
                                .with_names([format!("{kind}: {}", name.trim_end_matches("_j"))])
                                .with_colors([budget_colour(kind, k, names.len())]),
                        )?;
                    }
                }
                self.log_static(
                    "budget/total_j",
                    &rerun::SeriesLines::new()
                        .with_names(["stored + dissipated"])
                        .with_colors([budget_colour("total", 0, 1)]),
                )?;
            }
        }
        let s = &f.sample;
        for (path, value) in [
            ("stress/sigma_xx_pa", s.sigma_xx_pa),
            ("stress/sigma_yy_pa", s.sigma_yy_pa),
            ("stress/sigma_t_pa", s.sigma_t_pa),
            ("energy/kinetic_j", s.kinetic_energy_j),
            ("bridges/count", s.n_bridges as f64),
            ("bridges/tensile", s.n_tensile_bridges as f64),
        ] {
            self.log(time, path, &rerun::Scalars::new([value]))?;
        }
        if let Some(b) = &f.budget {
            // The energy budget: what is stored, what each mechanism took, and their sum (flat when
            // the budget closes).
            let stored = b.stored.named_j().map(|(n, v)| ("stored", n, v));
            let works = b.dissipation.named_j().map(|(n, v)| ("dissipated", n, v));
            for (kind, name, value) in stored.into_iter().chain(works) {
                self.log(
                    time,
                    &format!("budget/{kind}/{name}"),
                    &rerun::Scalars::new([value]),
                )?;
            }
            let total = b.stored.total_j() + b.dissipation.total_j();
            self.log(time, "budget/total_j", &rerun::Scalars::new([total]))?;
        }
        self.frames += 1;
        Ok(())
    }

    /// One colour per particle, by `self.colour_by`.
    fn particle_colours(&self, f: &Frame) -> Vec<rerun::Color> {
        let v0 = self.v0_m_s.max(f32::MIN_POSITIVE);
        match self.colour_by {
            ParticleColour::Speed => {
                let speeds: Vec<f32> = (f.raw.vel_m_s.iter())
                    .map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt())
                    .collect();
                on_own_range(&speeds).map(|x| cool(1.0 - x)).collect()
            }
            ParticleColour::VerticalVelocity => f
                .raw
                .vel_m_s
                .iter()
                .map(|v| {
                    // RED_BLUE runs red (0) to blue (1): falling particles blue, rebounding red.
                    let x = 0.5 - 0.5 * (v[2] / v0).clamp(-1.0, 1.0);
                    rgb(colorous::RED_BLUE.eval_continuous(f64::from(x)))
                })
                .collect(),
            ParticleColour::Bridges => {
                let mut n = vec![0u32; f.raw.pos_m.len()];
                for b in &f.raw.bridges {
                    n[b.i as usize] += 1;
                    n[b.j as usize] += 1;
                }
                n.iter().map(|&k| cool(k as f32 / 12.0)).collect()
            }
            ParticleColour::Fragment => match &f.fragment {
                Some(label) => label.iter().map(|&k| fragment_colour(k)).collect(),
                None => vec![fragment_colour(0); f.raw.pos_m.len()],
            },
        }
    }

    /// Flushes and closes the file; returns the frames, the rows logged per entity and the file size.
    pub fn finish(self) -> io::Result<RecordingSummary> {
        Ok(RecordingSummary {
            frames: self.frames,
            messages: self.rows,
            bytes: self.file.finish()?,
        })
    }
}

impl super::FrameSink for RrdRecorder {
    fn frame(&mut self, f: &Frame) -> std::io::Result<()> {
        RrdRecorder::frame(self, f)
    }

    fn finish(self: Box<Self>) -> std::io::Result<RecordingSummary> {
        RrdRecorder::finish(*self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::measure::Sample;
    use crate::record::{PairForce, RawFrame};

    /// Three particles: at rest, falling at v0, rebounding at v0/2; a bridge between the first two.
    fn frame() -> Frame {
        Frame {
            raw: RawFrame {
                step: 0,
                t_s: 0.0,
                d_p: 0.0,
                pos_m: vec![[0.0; 3], [1e-3, 0.0, 0.0], [2e-3, 0.0, 0.0]],
                radius_m: vec![4e-4; 3],
                vel_m_s: vec![[0.0; 3], [0.0, 0.0, -2.0], [0.0, 0.0, 1.0]],
                bridges: vec![PairForce {
                    i: 0,
                    j: 1,
                    tension_n: 1e-4,
                }],
                compressive_contacts: Vec::new(),
                plane_contacts: Vec::new(),
            },
            sample: Sample::default(),
            fragment: None,
            budget: None,
        }
    }

    fn colours(by: ParticleColour) -> Vec<rerun::Color> {
        colours_of(by, &frame())
    }

    fn colours_of(by: ParticleColour, f: &Frame) -> Vec<rerun::Color> {
        let dir = tempfile::tempdir().unwrap();
        let identity = RecordingIdentity {
            name: "test".into(),
            id: "0".repeat(64),
        };
        let r = RrdRecorder::create(&dir.path().join("c.rrd"), &identity, by, 2.0).unwrap();
        let c = r.particle_colours(f);
        r.finish().unwrap();
        c
    }

    #[test]
    fn particles_coloured_by_fragment_take_the_frames_labels() {
        // The bridged pair is the heaviest fragment (0); the third particle left alone is fragment 1.
        let mut f = frame();
        f.fragment = Some(vec![0, 0, 1]);
        let c = colours_of(ParticleColour::Fragment, &f);
        let grey = rerun::Color::from_rgb(200, 200, 200);
        let first = colorous::TABLEAU10[0];
        assert_eq!(
            c,
            [
                grey,
                grey,
                rerun::Color::from_rgb(first.r, first.g, first.b)
            ]
        );
        // The eleventh fragment after the heaviest takes the first colour again.
        assert_eq!(fragment_colour(11), fragment_colour(1));
        // A frame without labels is one fragment.
        assert_eq!(colours_of(ParticleColour::Fragment, &frame()), [grey; 3]);
    }

    #[test]
    fn speeds_are_coloured_on_the_frame_s_range_and_vertical_velocities_on_v0() {
        let ends =
            |m: colorous::Gradient| [rgb(m.eval_continuous(0.0)), rgb(m.eval_continuous(1.0))];
        // Speeds 0, v0 and v0/2: the slowest at the scale's bright end, the fastest at its dark one.
        let speed = colours(ParticleColour::Speed);
        assert_eq!(
            speed[0],
            rgb(colorous::COOL.eval_continuous(0.75)),
            "at rest"
        );
        assert_eq!(
            speed[1],
            rgb(colorous::COOL.eval_continuous(0.0)),
            "the fastest"
        );
        assert_eq!(speed[2], cool(0.5), "half way");
        // The same frame ten times slower: the same colours (on a scale fixed by v0, the fastest
        // would be near the start).
        let mut slow = frame();
        for v in &mut slow.raw.vel_m_s {
            *v = v.map(|c| 0.1 * c);
        }
        assert_eq!(colours_of(ParticleColour::Speed, &slow), speed);
        // Every particle at the same speed: one colour.
        let mut same = frame();
        same.raw.vel_m_s = vec![[0.0, 0.0, -2.0]; 3];
        let c = colours_of(ParticleColour::Speed, &same);
        assert_eq!(c, [cool(1.0); 3]);
        let [red, blue] = ends(colorous::RED_BLUE);
        let vz = colours(ParticleColour::VerticalVelocity);
        assert_eq!(vz[1], blue, "falling at v0");
        assert_eq!(vz[2], rgb(colorous::RED_BLUE.eval_continuous(0.25)));
        assert_ne!(vz[2], red, "rebounding at v0/2 is not the end of the scale");
        let bridges = colours(ParticleColour::Bridges);
        assert_eq!(bridges[2], cool(0.0), "no bridge");
        assert_eq!(bridges[0], cool(1.0 / 12.0));
        assert_eq!(bridges[0], bridges[1]);
    }

    #[test]
    fn the_strongest_bridge_of_a_frame_is_the_reddest() {
        assert_eq!(
            force_colour(1.0),
            rgb(colorous::YELLOW_ORANGE_RED.eval_continuous(1.0))
        );
        assert_eq!(force_colour(2.0), force_colour(1.0));
        assert_ne!(force_colour(0.1), force_colour(1.0));
    }
}
