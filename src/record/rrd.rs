//! Impact frames as a Rerun recording (.rrd, feature `rerun`; rerun 0.36.3 SDK, written offline to a
//! file, beside the MCAP recording of the same frames).
//!
//! Entities: `world/particles` (Points3D, radii, coloured by speed), `world/bridges/tensile`
//! (LineStrips3D, one strip per pulling bridge, radius ∝ force, colour by force: the network of the
//! paper's Fig. 2c,d), `world/contacts/compressive` (LineStrips3D, grey, toggled apart), `world/plane`
//! (static Boxes3D), and the time series under `stress/` (σ_xx, σ_yy, σ_t), `energy/kinetic_j` and
//! `bridges/count`, `bridges/tensile`. Timelines: `t` (seconds since first contact), `D_p×1e4` (the
//! travelled distance `D_p = v0 t/<d>` times 10⁴, a sequence because Rerun timelines are integers;
//! 1e-4 resolves every frame) and `frame`. `viz/agglo.rbl` lays it out (viz/blueprint.py).

use std::collections::BTreeMap;
use std::io;
use std::path::{Path, PathBuf};

use super::{Frame, RecordingSummary};

/// The recording's application id; `viz/agglo.rbl` is a blueprint for it.
pub const APPLICATION_ID: &str = "agglo";
/// Name of the D_p timeline; its integer value is `D_p × D_P_SCALE`.
pub const D_P_TIMELINE: &str = "D_p×1e4";
/// Scale of the D_p timeline.
pub const D_P_SCALE: f64 = 1e4;

/// Writes frames to a .rrd file.
pub struct RrdRecorder {
    rec: rerun::RecordingStream,
    path: PathBuf,
    rows: BTreeMap<String, u64>,
    frames: u64,
}

fn io_err(e: impl std::error::Error + Send + Sync + 'static) -> io::Error {
    io::Error::other(e)
}

/// Force → colour: pale yellow (weak) to dark red (the frame's strongest).
fn force_colour(x: f32) -> rerun::Color {
    let x = x.clamp(0.0, 1.0);
    rerun::Color::from_rgb(
        255,
        (230.0 * (1.0 - x)) as u8,
        (120.0 * (1.0 - x) * (1.0 - x)) as u8,
    )
}

impl RrdRecorder {
    /// Creates `path`.
    pub fn create(path: &Path) -> io::Result<RrdRecorder> {
        let rec = rerun::RecordingStreamBuilder::new(APPLICATION_ID)
            .save(path)
            .map_err(io_err)?;
        let mut r = RrdRecorder {
            rec,
            path: path.to_path_buf(),
            rows: BTreeMap::new(),
            frames: 0,
        };
        r.log_static("world", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP())?;
        Ok(r)
    }

    fn log(&mut self, entity: &str, what: &impl rerun::AsComponents) -> io::Result<()> {
        self.rec.log(entity, what).map_err(io_err)?;
        *self.rows.entry(entity.to_owned()).or_default() += 1;
        Ok(())
    }

    fn log_static(&mut self, entity: &str, what: &impl rerun::AsComponents) -> io::Result<()> {
        self.rec.log_static(entity, what).map_err(io_err)?;
        *self.rows.entry(entity.to_owned()).or_default() += 1;
        Ok(())
    }

    /// Logs one frame.
    pub fn frame(&mut self, f: &Frame) -> io::Result<()> {
        self.rec
            .set_time("t", std::time::Duration::from_nanos(f.t_ns()));
        self.rec.set_time_sequence("frame", self.frames as i64);
        self.rec
            .set_time_sequence(D_P_TIMELINE, (f.d_p * D_P_SCALE).round() as i64);
        let mean_r = f.radius_m.iter().sum::<f32>() / f.radius_m.len().max(1) as f32;
        if self.frames == 0 {
            let side = 60.0 * mean_r;
            self.log_static(
                "world/plane",
                &rerun::Boxes3D::from_centers_and_half_sizes(
                    [[0.0, 0.0, -0.05 * mean_r]],
                    [[side / 2.0, side / 2.0, 0.05 * mean_r]],
                )
                .with_colors([rerun::Color::from_unmultiplied_rgba(128, 128, 128, 128)]),
            )?;
        }
        let v_max = f
            .vel_m_s
            .iter()
            .map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt())
            .fold(f32::MIN_POSITIVE, f32::max);
        let speed_colours = f.vel_m_s.iter().map(|v| {
            let s = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt() / v_max;
            rerun::Color::from_rgb((80.0 + 150.0 * s) as u8, 120, (230.0 - 150.0 * s) as u8)
        });
        self.log(
            "world/particles",
            &rerun::Points3D::new(f.pos_m.iter().copied())
                .with_radii(f.radius_m.iter().copied())
                .with_colors(speed_colours),
        )?;
        let tensile: Vec<_> = f.bridges.iter().filter(|b| b.tension_n > 0.0).collect();
        let f_max = tensile
            .iter()
            .map(|b| b.tension_n)
            .fold(f32::MIN_POSITIVE, f32::max);
        let strip = |i: u32, j: u32| vec![f.pos_m[i as usize], f.pos_m[j as usize]];
        self.log(
            "world/bridges/tensile",
            &rerun::LineStrips3D::new(tensile.iter().map(|b| strip(b.i, b.j)))
                .with_radii(tensile.iter().map(|b| 0.3 * mean_r * b.tension_n / f_max))
                .with_colors(tensile.iter().map(|b| force_colour(b.tension_n / f_max))),
        )?;
        self.log(
            "world/contacts/compressive",
            &rerun::LineStrips3D::new(f.compressive_contacts.iter().map(|c| strip(c.i, c.j)))
                .with_radii([0.05 * mean_r])
                .with_colors([rerun::Color::from_rgb(150, 150, 170)]),
        )?;
        let s = &f.sample;
        for (path, value) in [
            ("stress/sigma_xx_pa", s.sigma_xx_pa),
            ("stress/sigma_yy_pa", s.sigma_yy_pa),
            ("stress/sigma_t_pa", s.sigma_t_pa),
            ("energy/kinetic_j", s.kinetic_energy_j),
            ("bridges/count", s.n_bridges as f64),
            ("bridges/tensile", s.n_tensile_bridges as f64),
        ] {
            self.log(path, &rerun::Scalars::new([value]))?;
        }
        self.frames += 1;
        Ok(())
    }

    /// Flushes and closes the file; returns the frames, the rows logged per entity and the file size.
    pub fn finish(self) -> io::Result<RecordingSummary> {
        self.rec.flush_blocking().map_err(io_err)?;
        // Dropping the stream ends its file sink's thread, which closes the file.
        drop(self.rec);
        Ok(RecordingSummary {
            frames: self.frames,
            messages: self.rows,
            bytes: std::fs::metadata(&self.path)?.len(),
        })
    }
}
