//! The numerical-failure check: non-finite values, particles out of the domain, energy blow-ups, with
//! the likely cause.

use nalgebra::Vector3;

use super::{World, finite};
use crate::engine::error::Divergence;
use crate::physics::bridge::LubricationScheme;

impl World {
    /// Checks for numerical failure: every particle's position, velocity and angular velocity finite,
    /// every centre inside the box `domain` = (lower corner, upper corner) \[m\], the kinetic energy at most
    /// `max_kinetic_j`. The error names the step, the first particle at fault and the likely cause.
    pub fn check_health(
        &self,
        domain: (Vector3<f64>, Vector3<f64>),
        max_kinetic_j: f64,
    ) -> Result<(), Divergence> {
        let p = &self.particles;
        let fail = |particle: Option<usize>, what: String| Divergence {
            step: self.steps,
            time_s: self.time_s,
            particle,
            what,
            hint: self.likely_cause(),
        };
        for k in 0..p.len() {
            if !(finite(&p.pos_m[k]) && finite(&p.vel_m_s[k]) && finite(&p.omega_rad_s[k])) {
                return Err(fail(
                    Some(k),
                    format!(
                        "has a non-finite position, velocity or angular velocity (x = {:?} m, v = {:?} m/s)",
                        p.pos_m[k].as_slice(),
                        p.vel_m_s[k].as_slice()
                    ),
                ));
            }
            let x = p.pos_m[k];
            if (0..3).any(|a| x[a] < domain.0[a] || x[a] > domain.1[a]) {
                return Err(fail(
                    Some(k),
                    format!(
                        "left the domain {:?} to {:?} m: it is at {:?} m with v = {:?} m/s",
                        domain.0.as_slice(),
                        domain.1.as_slice(),
                        x.as_slice(),
                        p.vel_m_s[k].as_slice()
                    ),
                ));
            }
        }
        let kinetic = p.kinetic_energy_j();
        if kinetic > max_kinetic_j {
            let fastest = (0..p.len())
                .max_by(|&a, &b| p.vel_m_s[a].norm().total_cmp(&p.vel_m_s[b].norm()))
                .expect("a world has particles");
            return Err(fail(
                Some(fastest),
                format!(
                    "is the fastest ({:.3e} m/s) of an energy blow-up: kinetic energy {kinetic:.3e} J \
                     above the {max_kinetic_j:.3e} J the scene can hold",
                    p.vel_m_s[fastest].norm()
                ),
            ));
        }
        Ok(())
    }

    /// The likely cause of a numerical failure, for people.
    fn likely_cause(&self) -> String {
        let limit = &self.stability;
        let ratio = self.dt_s / limit.limit_s;
        let explicit_viscosity = self
            .law
            .bridge
            .filter(|b| b.scheme == LubricationScheme::Explicit)
            .map(|b| b.lubrication.viscosity_pa_s)
            .filter(|&eta| eta > 0.0);
        if let Some(eta) = explicit_viscosity {
            format!(
                "the lubrication is integrated explicitly (wet.lubrication_scheme, or for the impact \
                 alone impact.lubrication_scheme, = \"explicit\") with η = {eta:e} Pa s, whose dashpot grows without bound as bridges thin: use the implicit \
                 scheme (the default) or a smaller time_step_s than {:e} s",
                self.dt_s
            )
        } else if ratio > 0.3 {
            format!(
                "time_step_s = {:e} s is {:.0} % of the stability limit {:.3e} s of the {} mode, too large \
                 for a dense packing: lower time_step_s to {:.1e} s",
                self.dt_s,
                100.0 * ratio,
                limit.limit_s,
                limit.mode,
                0.1 * limit.limit_s
            )
        } else {
            format!(
                "time_step_s = {:e} s is {:.0} % of the contact stability limit; look for particles \
                 placed overlapping, or velocities or a viscosity far outside the paper's range; a \
                 smaller time_step_s tells whether the step is at fault",
                self.dt_s,
                100.0 * ratio
            )
        }
    }
}
