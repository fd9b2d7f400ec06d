//! Errors found when a world is set up. The step itself cannot fail.

use thiserror::Error;

use crate::physics::ParamError;
use crate::physics::stability::ModeLimit;

/// Why a world cannot be built from the given parameters and particles.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum EngineError {
    /// A physical or numerical parameter is out of range.
    #[error(transparent)]
    Param(#[from] ParamError),
    /// The time step is above the stability limit of a single contact.
    #[error(
        "time_step_s = {dt_s:e} exceeds the stability limit {:.4e} s of the {} contact mode \
         (k = {:e} N/m, γ = {:e} N s/m, m* = {:.4e} kg); choose time_step_s ≤ {:.4e} s \
         (dense packings want about a tenth of the limit; the paper uses 2e-8 s)",
        limit.limit_s, limit.mode, limit.stiffness_n_per_m, limit.damping_n_s_per_m,
        limit.effective_mass_kg, limit.limit_s
    )]
    TimeStepTooLarge {
        /// The requested time step \[s\].
        dt_s: f64,
        /// The limiting mode.
        limit: ModeLimit,
    },
    /// A particle cannot be simulated.
    #[error("particle {index}: {what}")]
    BadParticle {
        /// Position of the particle in the input.
        index: usize,
        /// What is wrong and what to do.
        what: String,
    },
    /// A plane cannot be used.
    #[error("plane {index}: {what}")]
    BadPlane {
        /// Position of the plane in the input.
        index: usize,
        /// What is wrong.
        what: String,
    },
    /// A saved world state does not fit together (damaged, or from another build).
    #[error("the saved world state is inconsistent: {what}")]
    BadState {
        /// What does not fit.
        what: String,
    },
    /// There is nothing to simulate.
    #[error("no particles: a world needs at least one free particle")]
    NoParticles,
}

/// A numerical failure found by `World::check_health`: where and when, and what probably caused it.
#[derive(Debug, Error, Clone, PartialEq)]
#[error(
    "numerical failure at step {step} (t = {time_s:.4e} s): particle {} {what}. Likely cause: {hint}",
    particle.map_or("?".to_string(), |k| k.to_string())
)]
pub struct Divergence {
    /// The step at which it was found.
    pub step: u64,
    /// Simulated time \[s\].
    pub time_s: f64,
    /// The particle at fault, by index.
    pub particle: Option<usize>,
    /// What is wrong.
    pub what: String,
    /// The likely cause and what to change.
    pub hint: String,
}
