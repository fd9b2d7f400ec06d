//! The dry contact law: normal spring–dashpot plus tangential spring with Coulomb cap, the same for
//! sphere–sphere and sphere–plane contacts (docs/MODEL.md: "The rigid plane: same normal, tangential and
//! friction laws").

use nalgebra::Vector3;

use super::bridge::LiquidBridge;
use super::kinematics::PairKinematics;
use super::normal_linear_dashpot::LinearSpringDashpot;
use super::tangential_spring_coulomb::TangentialSpringCoulomb;

/// The force a contact puts on body i (body j gets the opposite force).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactForce {
    /// Normal contact force \[N\] along the normal (positive: repulsive); 0 out of contact.
    pub normal_n: f64,
    /// Tangential force on i \[N\], in the tangent plane.
    pub tangential_n: Vector3<f64>,
}

/// The energy one step dissipated in a contact \[J\].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactWork {
    /// By the normal dashpot.
    pub normal_damping_j: f64,
    /// By the tangential dashpot.
    pub tangential_damping_j: f64,
    /// By Coulomb sliding, and the tangential spring's energy when the contact opens (its history is
    /// reset).
    pub sliding_j: f64,
    /// Taken out of the tangential spring by its rescaling onto the cap while sliding (negative when
    /// the rescaled spring holds more; see [`TangentialSpringCoulomb::work_j`]).
    pub rescale_j: f64,
}

/// Normal + tangential sub-laws of a dry contact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DryContact {
    /// Normal law.
    pub normal: LinearSpringDashpot,
    /// Tangential law.
    pub tangential: TangentialSpringCoulomb,
}

impl DryContact {
    /// Evaluates the contact for kinematics `kin`, updating the tangential history in place. Out of
    /// contact (`gap ≥ 0`) the force is zero and the history is reset (the contact has opened).
    /// `cap_extra_n` \[N\] is added to the normal contact force under the Coulomb cap: 0 for the cap of
    /// the contact force alone, `|f_c|` for [`crate::physics::FrictionCap::ContactAndCohesion`].
    #[inline(always)]
    pub fn evaluate(
        &self,
        kin: &PairKinematics,
        history: &mut Vector3<f64>,
        cap_extra_n: f64,
    ) -> ContactForce {
        if kin.gap_m >= 0.0 {
            *history = Vector3::zeros();
            return ContactForce::default();
        }
        let normal_n = self.normal.force_n(kin);
        let tangential_n = self
            .tangential
            .force_n(kin, history, capped_on(normal_n, cap_extra_n));
        ContactForce {
            normal_n,
            tangential_n,
        }
    }

    /// [`Self::evaluate`], and the energy the step of `dt_s` dissipated in the contact \[J\] (the tangential
    /// increment already holds the step's length): the normal
    /// dashpot's ([`LinearSpringDashpot::damping_work_j`]), the tangential dashpot's and sliding's
    /// ([`TangentialSpringCoulomb::work_j`]). The force is the same, bit for bit.
    #[inline]
    pub fn evaluate_tracked(
        &self,
        kin: &PairKinematics,
        history: &mut Vector3<f64>,
        cap_extra_n: f64,
        dt_s: f64,
    ) -> (ContactForce, ContactWork) {
        if kin.gap_m >= 0.0 {
            // The contact opened: the tangential spring lets go of what it held.
            let released = self.tangential.elastic_energy_j(history);
            *history = Vector3::zeros();
            let work = ContactWork {
                sliding_j: released,
                ..ContactWork::default()
            };
            return (ContactForce::default(), work);
        }
        let normal_n = self.normal.force_n(kin);
        let (tangential_n, turned, slid) = self.tangential.force_and_turned_history(
            kin,
            history,
            capped_on(normal_n, cap_extra_n),
        );
        let (tangential_damping_j, sliding_j, rescale_j) =
            self.tangential
                .work_j(kin, &tangential_n, &turned, history, slid);
        (
            ContactForce {
                normal_n,
                tangential_n,
            },
            ContactWork {
                normal_damping_j: self.normal.damping_work_j(kin, dt_s),
                tangential_damping_j,
                sliding_j,
                rescale_j,
            },
        )
    }

    /// Elastic energy stored in the contact \[J\] (normal and tangential springs).
    pub fn elastic_energy_j(&self, kin: &PairKinematics, history: &Vector3<f64>) -> f64 {
        if kin.gap_m >= 0.0 {
            return 0.0;
        }
        self.normal.elastic_energy_j(kin) + self.tangential.elastic_energy_j(history)
    }
}

/// The normal force the Coulomb cap is taken on: the contact force, plus `cap_extra_n` when it is not
/// zero (the branch keeps the contact-only cap's bits exactly, a `−0` force included).
#[inline(always)]
fn capped_on(normal_n: f64, cap_extra_n: f64) -> f64 {
    if cap_extra_n == 0.0 {
        normal_n
    } else {
        normal_n + cap_extra_n
    }
}

/// The complete law of a pair: the dry contact, plus the liquid bridge when the material is wet.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactLaw {
    /// Normal and tangential contact.
    pub dry: DryContact,
    /// Capillary cohesion and lubrication, `None` for dry particles.
    pub bridge: Option<LiquidBridge>,
}
