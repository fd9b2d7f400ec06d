//! Contact laws: the physics of one pair, with no knowledge of the engine, of I/O or of threads.
//!
//! A contact law is composed, not multiplied: the per-pair kinematics record
//! ([`kinematics::PairKinematics`]) is computed once per pair per step and handed to each sub-law,
//! each a small struct in a file of its own whose doc gives the formula, its parameters with units and
//! its source:
//!
//! - [`normal_linear_dashpot::LinearSpringDashpot`]: the normal contact force,
//! - [`tangential_spring_coulomb::TangentialSpringCoulomb`]: tangential spring with history, Coulomb cap,
//! - [`contact::DryContact`]: the composition used for sphere–sphere and sphere–plane contacts,
//! - [`capillary_richefeu2006::CapillaryRichefeu2006`]: capillary cohesion of a liquid bridge (eq. A2–A4),
//! - [`lubrication_lefebvre_jop2013::LubricationLefebvreJop2013`]: its lubrication dashpot (eq. A5),
//! - [`bridge::LiquidBridge`]: the two, with the rules of a bridge's life; [`contact::ContactLaw`] is
//!   the dry contact plus the optional bridge.
//!
//! Users give physical parameters ([`params::ContactParams`]); [`params::ContactParams::validate`] checks
//! them once and builds the laws, so nothing is re-derived per pair per step. The time-step limit of the
//! integration scheme for a linear contact is in [`stability`].
//!
//! To add a law: one file with one struct, a field in the composed law, and a field in the parameter
//! struct.

pub mod bridge;
pub mod capillary_richefeu2006;
pub mod contact;
pub mod kinematics;
pub mod lubrication_lefebvre_jop2013;
pub mod normal_linear_dashpot;
pub mod params;
pub mod stability;
pub mod tangential_spring_coulomb;

pub use bridge::{BridgeFormation, BridgeState, FrictionCap, LiquidBridge, LubricationScheme};
pub use capillary_richefeu2006::{BridgeConstants, CapillaryRichefeu2006};
pub use contact::{ContactForce, ContactLaw, ContactWork, DryContact};
pub use kinematics::{BodyMotion, PairKinematics};
pub use lubrication_lefebvre_jop2013::LubricationLefebvreJop2013;
pub use normal_linear_dashpot::LinearSpringDashpot;
pub use params::{BridgeParams, ContactParams, ParamError};
pub use tangential_spring_coulomb::TangentialSpringCoulomb;
