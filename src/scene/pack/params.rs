//! The pack stage's parameters, checked once ([`PackParams::validate`]) before any work starts.

use serde::{Deserialize, Serialize};

use crate::engine::WorldParams;
use crate::physics::ContactParams;
use crate::physics::params::{ParamError, require_positive};

/// How diameters are distributed on `[d_min, d_max]`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SizeDistribution {
    /// Uniform by volume fraction: number density ∝ d⁻³ (docs/MODEL.md default).
    #[default]
    UniformVolumeFraction,
    /// Uniform by number.
    UniformNumber,
}

/// Parameters of the pack stage.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PackParams {
    /// Particles in the cuboid. It must be large enough for the probe of the extract stage.
    pub n_particles: usize,
    /// Smallest diameter \[m\]. Paper: 600 µm.
    pub d_min_m: f64,
    /// `d_max/d_min`. Paper: 2.
    pub d_max_over_d_min: f64,
    /// Size distribution. docs/MODEL.md: uniform by volume fraction.
    pub size_distribution: SizeDistribution,
    /// Solid density [kg/m³]. Paper: 2600.
    pub density_kg_m3: f64,
    /// Contact law (Table I of the paper).
    pub contact: ContactParams,
    /// Friction coefficient during compaction; `None` keeps the contact friction (docs/MODEL.md default).
    pub friction_during_compaction: Option<f64>,
    /// Confining pressure of the compaction \[Pa\]. The paper gives none. At 100 kPa the overlaps are
    /// ~1e-4 d (a packing in the rigid limit) and the elastic energy of a contact (~2e-9 J) is a fortieth of
    /// the energy of one bridge at the weakest cohesion of the study (σ_c = 4 kPa), so releasing the walls
    /// does not disturb the wetted agglomerate; a lower pressure sits so close to jamming that the
    /// frictional packing jams and un-jams under the servo.
    pub confining_pressure_pa: f64,
    /// Packing fraction of the random placement before growth (random sequential addition reaches about
    /// 0.38 at most).
    pub initial_packing_fraction: f64,
    /// Packing fraction the box is sized for at full particle size (only sets how far particles grow; the
    /// final packing fraction is whatever the packing jams at).
    pub guess_packing_fraction: f64,
    /// Relative radius growth per step through the loose gas, and the cap of the servo's rate either way
    /// once jammed. Small steps keep the growth from kicking the contacts.
    pub growth_per_step: f64,
    /// Time step \[s\]. The compaction is dry and quasi-static; 5e-8 s is a third of the single-contact
    /// limit for 0.6 mm spheres and 2.5 × the paper's Δt of the wet stages.
    pub time_step_s: f64,
    /// Background damping `ζ` [1/s] during compaction (drag `−m ζ v`), draining the kinetic energy of the
    /// growth; it vanishes with the velocities, so the static packing is in equilibrium without it.
    pub background_damping_per_s: f64,
    /// Relative pressure tolerance of the equilibrium.
    pub pressure_tolerance: f64,
    /// Kinetic-energy tolerance of the equilibrium, in units of the elastic energy stored in the contacts.
    /// A frictional packing this close to jamming creeps on; at 1e-2 what is left (~1e-7 J for 2,000
    /// particles) is below the energy of one liquid bridge of the wet stages.
    pub kinetic_tolerance: f64,
    /// Steps between equilibrium checks.
    pub check_every_steps: u64,
    /// Give up (with an error) after this many steps.
    pub max_steps: u64,
    /// Seed of the diameters and placement.
    pub seed: u64,
}

impl Default for PackParams {
    fn default() -> Self {
        Self {
            n_particles: 4000,
            d_min_m: 600e-6,
            d_max_over_d_min: 2.0,
            size_distribution: SizeDistribution::UniformVolumeFraction,
            density_kg_m3: 2600.0,
            contact: ContactParams::default(),
            friction_during_compaction: None,
            confining_pressure_pa: 1e5,
            initial_packing_fraction: 0.35,
            guess_packing_fraction: 0.58,
            growth_per_step: 1e-5,
            time_step_s: 5e-8,
            background_damping_per_s: 5e4,
            pressure_tolerance: 0.05,
            kinetic_tolerance: 1e-2,
            check_every_steps: 2000,
            max_steps: 5_000_000,
            seed: 1,
        }
    }
}

/// The largest `d_min` taken as a grain size \[m\]; larger values are a unit mistake (micrometres or
/// millimetres written as metres).
pub const MAX_PLAUSIBLE_DIAMETER_M: f64 = 0.1;

impl PackParams {
    /// Checks the values that the engine does not check itself.
    pub fn validate(&self) -> Result<(), ParamError> {
        if self.n_particles < 10 {
            return Err(ParamError::new(
                "pack.n_particles",
                self.n_particles,
                "must be at least 10",
                "the paper's cuboid holds tens of thousands",
            ));
        }
        require_positive("pack.d_min_m", self.d_min_m, "the paper uses 600e-6 m")?;
        if self.d_min_m > MAX_PLAUSIBLE_DIAMETER_M {
            return Err(ParamError::new(
                "pack.d_min_m",
                self.d_min_m,
                format!(
                    "a diameter above {MAX_PLAUSIBLE_DIAMETER_M} m is not a grain: lengths are in metres (SI)"
                ),
                format!(
                    "for {} µm write {}e-6, for {} mm {}e-3 (the paper uses 600e-6)",
                    self.d_min_m, self.d_min_m, self.d_min_m, self.d_min_m
                ),
            ));
        }
        if !(self.d_max_over_d_min.is_finite() && self.d_max_over_d_min >= 1.0) {
            return Err(ParamError::new(
                "pack.d_max_over_d_min",
                self.d_max_over_d_min,
                "d_max must not be smaller than d_min",
                "the paper uses 2",
            ));
        }
        require_positive(
            "pack.confining_pressure_pa",
            self.confining_pressure_pa,
            "1e3 Pa keeps the packing nearly unstressed",
        )?;
        let phi0 = self.initial_packing_fraction;
        if !(phi0 > 0.0 && phi0 <= 0.38) {
            return Err(ParamError::new(
                "pack.initial_packing_fraction",
                phi0,
                "must be in (0, 0.38]: random placement cannot go denser",
                "use 0.3",
            ));
        }
        let guess = self.guess_packing_fraction;
        if !(guess > phi0 && guess < 0.74) {
            return Err(ParamError::new(
                "pack.guess_packing_fraction",
                guess,
                "must lie between pack.initial_packing_fraction and 0.74",
                "use 0.58",
            ));
        }
        require_positive("pack.growth_per_step", self.growth_per_step, "use 1e-5")?;
        require_positive(
            "pack.pressure_tolerance",
            self.pressure_tolerance,
            "use 0.05",
        )?;
        require_positive("pack.kinetic_tolerance", self.kinetic_tolerance, "use 1e-2")?;
        if self.check_every_steps == 0 {
            return Err(ParamError::new(
                "pack.check_every_steps",
                self.check_every_steps,
                "steps must be > 0",
                "use 500",
            ));
        }
        if self.max_steps == 0 {
            return Err(ParamError::new(
                "pack.max_steps",
                self.max_steps,
                "steps must be > 0",
                "leave it out for the default budget",
            ));
        }
        Ok(())
    }

    /// The number mean of the size distribution (closed form), for checks before a sample exists.
    pub fn expected_mean_diameter_m(&self) -> f64 {
        let (d0, d1) = (self.d_min_m, self.d_min_m * self.d_max_over_d_min);
        match self.size_distribution {
            SizeDistribution::UniformNumber => 0.5 * (d0 + d1),
            // n ∝ d⁻³: <d> = ∫d⁻² / ∫d⁻³ = 2 d0 d1 / (d0 + d1).
            SizeDistribution::UniformVolumeFraction => 2.0 * d0 * d1 / (d0 + d1),
        }
    }

    /// The engine parameters of the compaction.
    pub fn world_params(&self) -> WorldParams {
        let mut contact = self.contact;
        if let Some(mu) = self.friction_during_compaction {
            contact.friction_coefficient = mu;
        }
        WorldParams {
            contact,
            density_kg_m3: self.density_kg_m3,
            time_step_s: self.time_step_s,
            gravity_m_s2: [0.0; 3],
            background_damping_per_s: self.background_damping_per_s,
            ..WorldParams::default()
        }
    }
}
