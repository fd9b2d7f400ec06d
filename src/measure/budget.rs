//! The damage, the fragments and the energy budget of an impact (`impact.budget = true`): pure
//! functions of a borrowed world whose energy ledger is open (`engine::World::open_ledger`).
//!
//! - **Fragments** are the clusters of particles connected by liquid bridges or contacts (union–find
//!   over the pairs that hold a bridge or overlap); a lone particle is a fragment of one.
//! - **Damage** is the fraction of the particle–particle bridges present at first contact that broke
//!   since (`bridges_broken / bridges at first contact`); bridges formed since are counted apart.
//! - **The budget**: the stored energies ([`StoredEnergy`]) and every mechanism's work
//!   ([`Dissipation`]), whose sum stays the initial energy but for the step's own error
//!   ([`BudgetRow::imbalance_j`]).

use serde::{Deserialize, Serialize};

use crate::engine::{Dissipation, StoredEnergy, World};

/// One fragment: its particles and mass.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Fragment {
    /// Particles in it.
    pub particles: usize,
    /// Its mass \[kg\].
    pub mass_kg: f64,
}

/// The fragments of a world: each particle's fragment (numbered from 0 by decreasing mass, ties by
/// the lowest particle index), and the fragments in that order.
#[derive(Clone, Debug, PartialEq)]
pub struct Fragments {
    /// Each particle's fragment.
    pub label: Vec<u32>,
    /// The fragments, heaviest first.
    pub fragments: Vec<Fragment>,
}

impl Fragments {
    /// The heaviest fragment's share of the mass (1 for an intact agglomerate).
    pub fn largest_mass_fraction(&self) -> f64 {
        let total: f64 = self.fragments.iter().map(|f| f.mass_kg).sum();
        self.fragments.first().map_or(0.0, |f| f.mass_kg / total)
    }
}

fn root(parent: &mut [u32], mut k: u32) -> u32 {
    while parent[k as usize] != k {
        let up = parent[parent[k as usize] as usize];
        parent[k as usize] = up;
        k = up;
    }
    k
}

/// The fragments of `w`: particles joined by a bridge or a contact, numbered and labelled by the
/// particles' given index (the same fragments whatever their order in memory).
pub fn fragments(w: &World) -> Fragments {
    let mass: Vec<f64> = w.in_given_order().map(|k| w.particles.mass_kg[k]).collect();
    let joined = w.pairs().iter().filter(|q| q.has_bridge() || q.in_contact);
    fragments_of(&mass, joined.map(|q| w.given_pair(q.i, q.j)))
}

/// The fragments of the particles of masses `mass_kg` joined by the pairs `joined` (any order: the
/// result does not depend on it). Any weights of the particles will do for `mass_kg` (their volumes,
/// for one material).
pub fn fragments_of(mass_kg: &[f64], joined: impl Iterator<Item = (u32, u32)>) -> Fragments {
    let n = mass_kg.len();
    let mut parent: Vec<u32> = (0..n as u32).collect();
    for (i, j) in joined {
        let (a, b) = (root(&mut parent, i), root(&mut parent, j));
        if a != b {
            // The lower index is the root: the result does not depend on the pairs' order.
            let (lo, hi) = (a.min(b), a.max(b));
            parent[hi as usize] = lo;
        }
    }
    let roots: Vec<u32> = (0..n as u32).map(|k| root(&mut parent, k)).collect();
    // Per root (its lowest particle): particles and mass.
    let mut by_root: std::collections::BTreeMap<u32, Fragment> = std::collections::BTreeMap::new();
    for (k, &r) in roots.iter().enumerate() {
        let f = by_root.entry(r).or_insert(Fragment {
            particles: 0,
            mass_kg: 0.0,
        });
        f.particles += 1;
        f.mass_kg += mass_kg[k];
    }
    let mut order: Vec<(u32, Fragment)> = by_root.into_iter().collect();
    order.sort_by(|a, b| b.1.mass_kg.total_cmp(&a.1.mass_kg).then(a.0.cmp(&b.0)));
    let mut number = vec![0u32; n];
    for (rank, (r, _)) in order.iter().enumerate() {
        number[*r as usize] = rank as u32;
    }
    Fragments {
        label: roots.iter().map(|&r| number[r as usize]).collect(),
        fragments: order.into_iter().map(|(_, f)| f).collect(),
    }
}

/// The budget at one sample.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BudgetRow {
    /// The stored energies.
    pub stored: StoredEnergy,
    /// The works since the ledger opened.
    pub dissipation: Dissipation,
    /// Fragments.
    pub fragments: usize,
    /// The heaviest fragment's share of the mass.
    pub largest_fragment_mass_fraction: f64,
}

impl BudgetRow {
    /// `E + W − E(0)` \[J\], with `e0_j` the total energy when the ledger opened.
    pub fn imbalance_j(&self, e0_j: f64) -> f64 {
        self.stored.total_j() + self.dissipation.total_j() - e0_j
    }
}

/// The budget of `w` now; `None` if its ledger is closed.
pub fn row(w: &World) -> Option<BudgetRow> {
    let dissipation = w.dissipation()?;
    let f = fragments(w);
    Some(BudgetRow {
        stored: w.stored_energy(),
        dissipation,
        fragments: f.fragments.len(),
        largest_fragment_mass_fraction: f.largest_mass_fraction(),
    })
}

/// How an impact ended, at the end of the run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FinalState {
    /// The heaviest fragment holds less than [`BROKEN_BELOW`] of the mass.
    Broken,
    /// Intact, moving up and off the plane.
    Bounced,
    /// Intact, and on the plane or not moving up.
    Stuck,
}

/// An agglomerate is broken when its heaviest fragment holds less than this share of the mass.
pub const BROKEN_BELOW: f64 = 0.5;

impl FinalState {
    /// The state of an agglomerate whose heaviest fragment holds `largest` of the mass, whose centre of
    /// mass moves at `com_vz_m_s` (up is positive) and that pushes the plane with `plane_force_n`.
    pub fn of(largest: f64, com_vz_m_s: f64, plane_force_n: f64) -> FinalState {
        if largest < BROKEN_BELOW {
            FinalState::Broken
        } else if com_vz_m_s > 0.0 && plane_force_n == 0.0 {
            FinalState::Bounced
        } else {
            FinalState::Stuck
        }
    }

    /// Its name in the tables.
    pub fn name(self) -> &'static str {
        match self {
            FinalState::Broken => "broken",
            FinalState::Bounced => "bounced",
            FinalState::Stuck => "stuck",
        }
    }
}

/// The end of an impact's budget (`impact.budget`; the time series are in its `budget.csv`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BudgetSummary {
    /// The total energy when the ledger opened (the placement) \[J\].
    pub initial_energy_j: f64,
    /// The stored energies at the end.
    pub stored: StoredEnergy,
    /// Every mechanism's work, and the bridges broken and formed, over the run.
    pub dissipation: Dissipation,
    /// `E + W − E(0)` at the end \[J\].
    pub imbalance_j: f64,
    /// Bridges at first contact.
    pub bridges_at_contact: usize,
    /// Broken since first contact.
    pub bridges_broken: u64,
    /// Formed since first contact.
    pub bridges_formed: u64,
    /// Broken since first contact over the bridges at first contact.
    pub damage_ratio: f64,
    /// Fragments at the end.
    pub fragments: usize,
    /// The heaviest fragment's share of the mass at the end.
    pub largest_fragment_mass_fraction: f64,
    /// The centre of mass's vertical velocity at the end over its speed at first contact (positive:
    /// moving up).
    pub restitution: f64,
    /// `broken`, `bounced` or `stuck` ([`FinalState`]).
    pub final_state: FinalState,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::{ParticleSpec, WorldParams};
    use nalgebra::Vector3;

    /// Three spheres in a row touching, and one apart: two fragments, the three the heaviest.
    #[test]
    fn touching_particles_are_one_fragment_and_a_lone_one_another() {
        let d = 1e-3;
        let specs = [
            ParticleSpec::at_rest(Vector3::new(5.0 * d, 0.0, 0.0), d),
            ParticleSpec::at_rest(Vector3::new(0.0, 0.0, 0.0), d),
            ParticleSpec::at_rest(Vector3::new(0.999 * d, 0.0, 0.0), d),
            ParticleSpec::at_rest(Vector3::new(1.998 * d, 0.0, 0.0), d),
        ];
        let params = WorldParams {
            gravity_m_s2: [0.0; 3],
            ..WorldParams::default()
        };
        let mut w = World::new(&params, &specs, &[]).unwrap();
        w.step();
        let f = fragments(&w);
        assert_eq!(f.label, vec![1, 0, 0, 0]);
        assert_eq!(
            f.fragments.iter().map(|f| f.particles).collect::<Vec<_>>(),
            vec![3, 1]
        );
        assert!((f.largest_mass_fraction() - 0.75).abs() < 1e-12);
        assert_eq!(row(&w), None, "the ledger is closed");
    }

    #[test]
    fn fragments_are_numbered_by_mass_whatever_the_order_of_the_pairs() {
        // Particles 0-1 (mass 1 + 1), 2-3-4 (0.5 each: 1.5) and 5 alone (3): the lone heavy one first.
        let mass = [1.0, 1.0, 0.5, 0.5, 0.5, 3.0];
        let pairs = [(0, 1), (3, 4), (2, 3)];
        let f = fragments_of(&mass, pairs.iter().copied());
        assert_eq!(f.label, vec![1, 1, 2, 2, 2, 0]);
        assert_eq!(
            f.fragments,
            vec![
                Fragment {
                    particles: 1,
                    mass_kg: 3.0
                },
                Fragment {
                    particles: 2,
                    mass_kg: 2.0
                },
                Fragment {
                    particles: 3,
                    mass_kg: 1.5
                },
            ]
        );
        let reversed = fragments_of(&mass, pairs.iter().rev().map(|&(i, j)| (j, i)));
        assert_eq!(reversed, f);
        // Equal masses: the fragment with the lower particle first.
        let tie = fragments_of(&[1.0; 4], [(2, 3), (0, 1)].into_iter());
        assert_eq!(tie.label, vec![0, 0, 1, 1]);
    }

    #[test]
    fn the_final_state_is_read_from_the_fragments_and_the_motion() {
        assert_eq!(FinalState::of(0.4, 1.0, 0.0), FinalState::Broken);
        assert_eq!(FinalState::of(0.9, 0.1, 0.0), FinalState::Bounced);
        assert_eq!(FinalState::of(0.9, 0.1, 1e-3), FinalState::Stuck);
        assert_eq!(FinalState::of(1.0, -0.2, 0.0), FinalState::Stuck);
    }
}
