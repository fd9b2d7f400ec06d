//! The two halves of the lubrication operator merged between steps (a numerical choice, off by
//! default).
//!
//! The step is `V(Δt/2) · kick–drift–forces–kick · V(Δt/2)` (Strang splitting, see the module doc of
//! `engine::world`). Two steps in a row apply `V(Δt/2)` twice with nothing between them, from the same
//! viscous loads and coefficients; merged, they are one `V(Δt)`, and the step costs one pass of `V`
//! instead of two. `V(Δt)` is the same linearly implicit operator over the whole step: for one
//! particle against a wall it gives `v/(1 + 2s)` where the two halves give `v/(1 + s)²`, both within
//! `O(s²)` of the exact `exp(−2s)` (`s = c Δt/(2m)`), so the scheme keeps its order and stability.
//!
//! The operator's own step is then Δt instead of Δt/2, which costs accuracy where the bridges are
//! stiff (`s` near 1): docs/MODEL.md gives what it moved, and why the halves stay the default.
//!
//! The state between two merged steps lacks the last step's second half. What the loop looks at
//! (samples, frames) it sees through [`World::settled`], which applies that half, shows the world and
//! takes the half back, so that the trajectory does not depend on when, or whether, it was looked at;
//! [`World::settle`] applies it for good (at the end of a run). The lubrication forces it shows are
//! those the merged operator applies over the next step (its impulse over Δt): with a steady pull `F`
//! on a bridge they are `F` exactly, where the record of the half alone, `c/(1 + s) u`, would be
//! `F (1 + 2s)/(1 + s)`. A checkpoint saves the state as it is, with the pending half, and a resumed
//! run goes on bit for bit.

use serde::{Deserialize, Serialize};

use super::World;

/// Whether the halves are merged, and whether the last step's second half is pending.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub(super) struct Halves {
    /// Merge the second half of each step with the first half of the next.
    pub(super) merged: bool,
    /// The last step's second half is still to be applied.
    pub(super) pending: bool,
}

impl World {
    /// Merges the lubrication operator's second half of each step with the first half of the next
    /// (see the module doc). Does nothing to a world without implicit lubrication.
    pub fn merge_lubrication_halves(&mut self) {
        self.halves.merged = self.implicit_lubrication;
    }

    /// True while the last step's second lubrication half is pending (see the module doc).
    pub fn lubrication_half_pending(&self) -> bool {
        self.halves.pending
    }

    /// Applies the pending lubrication half for good, if there is one: the velocities are then as
    /// the unmerged scheme leaves them at the end of a step, the pair records and plane slots hold the
    /// lubrication forces of the merged operator from the velocities before it (see the module doc),
    /// and the next step starts with a half.
    pub fn settle(&mut self) {
        if self.halves.pending {
            self.halves.pending = false;
            // The lubrication forces: those the merged operator applies over the step ahead, from
            // these velocities (without applying them).
            let vel_m_s = self.particles.vel_m_s.clone();
            self.lubrication_operator(self.dt_s, true);
            self.particles.vel_m_s = vel_m_s;
            let planes: Vec<Vec<f64>> = self
                .plane_state
                .iter()
                .map(|st| st.lubrication_force_n.clone())
                .collect();
            let booked = self.ledger.is_some();
            self.lubrication(0.5 * self.dt_s, booked, false);
            // The half wrote its own plane forces over the merged operator's.
            for (st, f) in self.plane_state.iter_mut().zip(planes) {
                st.lubrication_force_n = f;
            }
        }
    }

    /// Calls `look` with the world settled ([`World::settle`]), then takes the half back: the
    /// velocities and the ledger's totals are restored bit for bit; what else it wrote, no step reads
    /// (the lubrication forces of the pair records) or reads before writing it again (the plane slots'
    /// lubrication forces, the operator's scratch). Without a pending half, `look` sees the world as
    /// it is.
    pub fn settled<R>(&mut self, look: impl FnOnce(&World) -> R) -> R {
        if !self.halves.pending {
            return look(self);
        }
        let vel_m_s = self.particles.vel_m_s.clone();
        let totals = self.dissipation();
        self.settle();
        let seen = look(self);
        self.particles.vel_m_s = vel_m_s;
        if let (Some(ledger), Some(totals)) = (self.ledger.as_mut(), totals) {
            ledger.totals = totals;
        }
        self.halves.pending = true;
        seen
    }
}
