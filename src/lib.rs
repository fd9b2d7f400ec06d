//! # agglo
//!
//! A discrete-element (DEM) engine and reproducible pipeline for the impact strength of wet (viscohesive)
//! granular agglomerates, after T.-T. Vo, Phys. Rev. E 103, 042902 (2021).
//!
//! - [`physics`]: contact laws, one small struct per law, no I/O.
//! - [`engine`]: particle columns, neighbour list, planes, the deterministic parallel time step; no I/O.
//! - [`validate`]: verification cases against closed-form answers (`agglo validate`); pure functions.
//! - [`measure`]: measurements on a state (the stress of eq. 1–2); pure functions.
//! - [`io`]: reading and writing files (the agglomerate CSV).
//! - [`store`]: the content-addressed artefact store that stages talk through.
//!
//! See `ARCHITECTURE.md` for how the pieces fit.

pub mod analysis;
pub mod bench;
pub mod cluster;
pub mod engine;
pub mod export;
pub mod io;
pub mod measure;
pub mod physics;
pub mod pipeline;
pub mod record;
pub mod runner;
pub mod scene;
pub mod stage;
pub mod stages;
pub mod store;
#[cfg(feature = "tables")]
pub mod tables;
pub mod validate;
