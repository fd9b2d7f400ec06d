//! Every case's parameters checked before any stage runs, by the rules the stages themselves apply.

use super::*;

impl StageParams {
    /// Checks every stage's parameters by the rules the stages themselves apply (the engine's included:
    /// contact law, liquid, time-step limits), on two-particle worlds of the smallest spheres, so that a
    /// bad value is refused before any stage runs.
    pub fn check(&self, source: &Source) -> Result<(), String> {
        use crate::engine::{ParticleSpec, Plane, World, WorldParams};
        use nalgebra::Vector3;
        // The engine names its parameters without their table: give them the pipeline file's path.
        let qualified = |stage: &str, e: &crate::physics::ParamError| -> String {
            let table_of =
                |v: serde_json::Value| v.as_object().is_some_and(|o| o.contains_key(e.name));
            let table = if e.name.contains('.') {
                None
            } else if table_of(json(&self.pack.contact)) {
                Some("pack.contact".to_owned())
            } else if table_of(json(&self.wet)) {
                Some("wet".to_owned())
            } else if e.name == "density_kg_m3" || e.name == "d_min_m" {
                Some("pack".to_owned())
            } else if e.name == "time_step_s" {
                Some(stage.to_owned())
            } else {
                None
            };
            let text = e.to_string();
            match table {
                Some(t) => text.replacen(
                    &format!("invalid {} =", e.name),
                    &format!("invalid {t}.{} =", e.name),
                    1,
                ),
                None => text,
            }
        };
        let text = |e: crate::physics::ParamError| qualified("", &e);
        let engine = |stage: &'static str| {
            move |e: crate::engine::EngineError| match &e {
                crate::engine::EngineError::Param(p) => format!("{stage}: {}", qualified(stage, p)),
                _ => format!("{stage}: {e}"),
            }
        };
        let pair = |d: f64| {
            [
                ParticleSpec::at_rest(Vector3::zeros(), d),
                ParticleSpec::at_rest(Vector3::new(2.0 * d, 0.0, 0.0), d),
            ]
        };
        let floor = [Plane::floor(-10.0 * self.pack.d_min_m)];
        let d_min = self.pack.d_min_m;
        if matches!(source, Source::Pack) {
            self.pack.validate().map_err(text)?;
            // The compaction starts from shrunken spheres: the lightest masses of the stage.
            let shrink =
                (self.pack.initial_packing_fraction / self.pack.guess_packing_fraction).cbrt();
            World::new(&self.pack.world_params(), &pair(d_min * shrink), &floor)
                .map_err(engine("pack"))?;
        } else {
            crate::physics::params::require_positive(
                "pack.density_kg_m3",
                self.pack.density_kg_m3,
                "the paper uses 2600",
            )
            .map_err(text)?;
            self.pack.contact.validate().map_err(text)?;
        }
        let bridge = self
            .wet
            .bridge_params(self.pack.expected_mean_diameter_m(), d_min)
            .map_err(text)?;
        let wet = WorldParams {
            bridges: Some(bridge),
            ..self.pack.world_params()
        };
        if matches!(source, Source::Pack) {
            self.extract.validate().map_err(text)?;
            if self.extract.n_particles > self.pack.n_particles {
                return Err(format!(
                    "invalid extract.n_particles = {}: the agglomerate is cut from the cuboid of \
                     pack.n_particles = {}; raise pack.n_particles to at least {} (five times the \
                     agglomerate keeps it clear of the walls) or lower extract.n_particles",
                    self.extract.n_particles,
                    self.pack.n_particles,
                    5 * self.extract.n_particles
                ));
            }
            let relax = WorldParams {
                time_step_s: self.extract.time_step_s,
                background_damping_per_s: 0.0,
                ..wet.clone()
            };
            World::new(&relax, &pair(d_min), &[]).map_err(engine("extract"))?;
        }
        self.impact.validate().map_err(text)?;
        let impact = WorldParams {
            time_step_s: self.impact.time_step_s,
            background_damping_per_s: 0.0,
            ..wet
        };
        World::new(&impact, &pair(d_min), &floor).map_err(engine("impact"))?;
        Ok(())
    }
}
