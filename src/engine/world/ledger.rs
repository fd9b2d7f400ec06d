//! The energy ledger: the work each dissipative mechanism has done since the ledger was opened, and the
//! bridges broken and formed, so that an impact can close its energy budget,
//!
//! ```text
//! E(0) = K_t + K_r + E_el + E_cap + E_g
//!      + W_n + W_t + W_slide + W_rescale + W_lub + W_rupture + W_formation + W_ζ
//! ```
//!
//! with the stored energies of `energy` and, per step of `Δt`, summed over every pair and plane slot
//! (each evaluated as the step's force law evaluated it, at the same velocities):
//! - normal dashpot: `W_n += γ_n ḣ² Δt` while in contact (`ḣ` the gap rate at the predicted velocity);
//! - tangential dashpot: `W_t += γ_t |v_t|² Δt`;
//! - Coulomb sliding: `−f_t · Δu` in a step that slides (`Δu` the step's tangential increment, the
//!   capped force opposing it), and, when a contact opens, what its tangential spring held (the spring
//!   is reset); a contact that sticks slides nothing, its spring storing exactly what it takes;
//! - the tangential spring's rescaling onto the cap while sliding (`δ_t = −(f_t + γ_t v_t)/k_t`, the
//!   rule of LAMMPS `gran/hooke/history`) changes its energy without work of the particles: booked as
//!   `W_rescale`, negative when it fills the spring (see `physics::TangentialSpringCoulomb::work_j`);
//! - lubrication: with the implicit scheme, the kinetic energy each particle loses in the two operators
//!   `V(Δt/2)` of the step, or in the one `V(Δt)` between steps with the halves merged (`halves`: the
//!   pending half is booked when it runs); they change no position, so this is exactly their work; with
//!   the explicit one, `c ḣ² Δt`;
//! - bridge rupture: the capillary energy is counted from contact (`E_cap = Σ U(h) − U(0)`, the work
//!   done stretching each bridge, see `energy`), so a bridge that breaks loses `U(δ_max) − U(0) =
//!   κRλ(1 − e^{−δ_max/λ})`;
//! - bridge formation: a bridge formed at gap `h < 0` starts with `U(h) − U(0) = κR h` (tiny, negative);
//! - background damping: `m ζ |v*|² Δt + I ζ |ω*|² Δt`.
//!
//! The step's own energy error is what is left: the dashpots' power is taken at the velocities their
//! forces were evaluated at, an error of `O((ω Δt)²)` per contact (0.4 % of a single collision's loss at
//! the paper's heavily damped contacts, `ω Δt = 0.05`); a wet impact closes to within 1e-3 of its
//! initial energy (`tests/energy.rs`). Sums run in a fixed order
//! (pairs in list order, then planes, then particles), so the ledger has the same bits on any number of
//! threads. The ledger costs nothing when closed (the default: −0.1 % instructions against the step
//! before the ledger existed). Open, the step costs 16 % more instructions (callgrind, the reduced
//! study's first agglomerate, 4,000 particles, 1 thread, 999 steps with the set-up subtracted:
//! 12.0e9 against 10.3e9): 6.5 % for summing the works in their fixed order, 3 % for the tracked
//! contact law, 4 % for the kinetic energy around the lubrication operators and its copies.

use serde::{Deserialize, Serialize};

/// The work done by each dissipative mechanism \[J\] (positive: energy taken out of the particles'
/// mechanical energy) and the particle–particle bridges broken and formed, since the ledger opened.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Dissipation {
    /// Normal contact dashpots, pairs and planes \[J\].
    pub normal_damping_j: f64,
    /// Tangential contact dashpots \[J\].
    pub tangential_damping_j: f64,
    /// Coulomb sliding, and the tangential springs of contacts that opened \[J\].
    pub sliding_j: f64,
    /// The tangential springs' rescaling onto the Coulomb cap \[J\] (negative when it fills them).
    pub spring_rescale_j: f64,
    /// Viscous lubrication of the liquid bridges \[J\].
    pub lubrication_j: f64,
    /// The capillary energy of the bridges that broke \[J\].
    pub bridge_rupture_j: f64,
    /// The capillary energy the bridges formed since started with \[J\] (≤ 0, tiny).
    pub bridge_formation_j: f64,
    /// Background damping `ζ` \[J\] (0 in the impacts).
    pub background_damping_j: f64,
    /// Particle–particle bridges broken.
    pub bridges_broken: u64,
    /// Particle–particle bridges formed.
    pub bridges_formed: u64,
}

impl Dissipation {
    /// The sum of every mechanism's work \[J\].
    pub fn total_j(&self) -> f64 {
        self.normal_damping_j
            + self.tangential_damping_j
            + self.sliding_j
            + self.spring_rescale_j
            + self.lubrication_j
            + self.bridge_rupture_j
            + self.bridge_formation_j
            + self.background_damping_j
    }

    /// Each mechanism's work with its name (the field's), in the order of the fields.
    pub fn named_j(&self) -> [(&'static str, f64); 8] {
        [
            ("normal_damping_j", self.normal_damping_j),
            ("tangential_damping_j", self.tangential_damping_j),
            ("sliding_j", self.sliding_j),
            ("spring_rescale_j", self.spring_rescale_j),
            ("lubrication_j", self.lubrication_j),
            ("bridge_rupture_j", self.bridge_rupture_j),
            ("bridge_formation_j", self.bridge_formation_j),
            ("background_damping_j", self.background_damping_j),
        ]
    }

    fn add(&mut self, w: &StepWork) {
        self.normal_damping_j += w.normal_damping_j;
        self.tangential_damping_j += w.tangential_damping_j;
        self.sliding_j += w.sliding_j;
        self.spring_rescale_j += w.rescale_j;
        self.lubrication_j += w.lubrication_j;
        self.bridge_rupture_j += w.rupture_j;
        self.bridge_formation_j += w.formation_j;
        self.bridges_broken += u64::from(w.broken);
        self.bridges_formed += u64::from(w.formed);
    }
}

/// What one pair or plane slot did in one step (taken and zeroed at the end of the step).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(super) struct StepWork {
    pub normal_damping_j: f64,
    pub tangential_damping_j: f64,
    pub sliding_j: f64,
    pub rescale_j: f64,
    /// Explicit lubrication only.
    pub lubrication_j: f64,
    pub rupture_j: f64,
    pub formation_j: f64,
    /// Particle–particle bridges (plane bridges count in the energies only).
    pub broken: u32,
    pub formed: u32,
}

/// An open ledger: the totals and the step's scratch.
#[derive(Clone, Debug, Default)]
pub(super) struct Ledger {
    pub totals: Dissipation,
    /// One per listed pair (resized when the list is rebuilt).
    pub pair_work: Vec<StepWork>,
    /// Per plane, one per particle.
    pub plane_work: Vec<Vec<StepWork>>,
    /// Velocities before an operator `V`, to measure its work.
    pub vel_before: Vec<nalgebra::Vector3<f64>>,
}

impl Ledger {
    /// Adds the step's pair and plane work to the totals (pairs in list order, then planes in order,
    /// particles in index order) and zeroes it.
    pub fn close_step(&mut self) {
        for w in self
            .pair_work
            .iter_mut()
            .chain(self.plane_work.iter_mut().flatten())
        {
            if *w != StepWork::default() {
                self.totals.add(&std::mem::take(w));
            }
        }
    }
}
