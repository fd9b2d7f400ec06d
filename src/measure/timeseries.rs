//! The impact's time series: one [`Sample`] per `impact.sample_every_steps` (taken by
//! `scene::impact::take_sample`), written to `timeseries.csv`, read by the tables and the recordings.

use serde::{Deserialize, Serialize};

/// One row of the impact time series.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// Time since the first plane contact \[s\] (negative before).
    pub t_s: f64,
    /// `D_p = v0 t/<d>`.
    pub d_p: f64,
    /// Tensile `σ_xx` \[Pa\] (positive in tension).
    pub sigma_xx_pa: f64,
    /// Tensile `σ_yy` \[Pa\].
    pub sigma_yy_pa: f64,
    /// Tensile `σ_zz` \[Pa\].
    pub sigma_zz_pa: f64,
    /// `σ_t = (σ_xx + σ_yy)/2` \[Pa\].
    pub sigma_t_pa: f64,
    /// Convex-hull volume `V_a` \[m³\].
    pub v_a_m3: f64,
    /// Liquid bridges.
    pub n_bridges: usize,
    /// Tensile bridges.
    pub n_tensile_bridges: usize,
    /// Particle–particle contacts.
    pub n_contacts: usize,
    /// Kinetic energy \[J\].
    pub kinetic_energy_j: f64,
    /// Normal force on the plane \[N\] (positive: pushed).
    pub plane_force_n: f64,
    /// Centre-of-mass height \[m\].
    pub com_z_m: f64,
    /// Centre-of-mass vertical velocity [m/s].
    pub com_vz_m_s: f64,
}
