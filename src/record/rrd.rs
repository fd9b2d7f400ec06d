//! Impact frames as a Rerun recording (.rrd, feature `rerun`; rerun 0.36.3 SDK, written offline to a
//! file). WORK IN PROGRESS on branch `wip-rerun`: not yet wired into the impact stage or tested.
//!
//! Entities: `world/particles` (Points3D, radii, coloured by speed), `world/bridges/tensile`
//! (LineStrips3D, one strip per pulling bridge, radius ∝ force, colour by force: the network of the
//! paper's Fig. 2c,d), `world/contacts/compressive` (LineStrips3D, grey, toggled apart), `world/plane`
//! (static Boxes3D), and the time series under `stress/` (σ_xx, σ_yy, σ_t), `energy/kinetic_j` and
//! `bridges/count`. Timelines: `t` (seconds since first contact) and `frame`.

use std::path::Path;

use super::Frame;
use crate::scene::impact::SinkError;

/// Writes frames to a .rrd file.
pub struct RrdRecorder {
    rec: rerun::RecordingStream,
    frames: u64,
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
    pub fn create(path: &Path) -> Result<RrdRecorder, SinkError> {
        let rec = rerun::RecordingStreamBuilder::new("agglo").save(path)?;
        rec.log_static("world", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP())?;
        Ok(RrdRecorder { rec, frames: 0 })
    }

    /// Logs one frame.
    pub fn frame(&mut self, f: &Frame) -> Result<(), SinkError> {
        self.rec.set_duration_secs("t", f.t_s);
        self.rec.set_time_sequence("frame", self.frames as i64);
        let mean_r = f.radius_m.iter().sum::<f32>() / f.radius_m.len().max(1) as f32;
        if self.frames == 0 {
            let side = 60.0 * mean_r;
            self.rec.log_static(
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
        self.rec.log(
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
        self.rec.log(
            "world/bridges/tensile",
            &rerun::LineStrips3D::new(tensile.iter().map(|b| strip(b.i, b.j)))
                .with_radii(tensile.iter().map(|b| 0.3 * mean_r * b.tension_n / f_max))
                .with_colors(tensile.iter().map(|b| force_colour(b.tension_n / f_max))),
        )?;
        self.rec.log(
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
            self.rec.log(path, &rerun::Scalars::new([value]))?;
        }
        self.frames += 1;
        Ok(())
    }

    /// Flushes and closes the file; returns the frames written.
    pub fn finish(self) -> Result<u64, SinkError> {
        self.rec.flush_blocking()?;
        Ok(self.frames)
    }
}
