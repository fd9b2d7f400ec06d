//! # agglo
//!
//! A discrete-element (DEM) engine and reproducible pipeline for the impact strength of wet (viscohesive)
//! granular agglomerates, after T.-T. Vo, Phys. Rev. E 103, 042902 (2021).
//!
//! The physics, pure and without I/O:
//! - [`physics`]: contact laws, one small struct per law.
//! - [`engine`]: particle columns, neighbour list, planes, the deterministic parallel time step.
//! - [`measure`]: measurements on a state (the stress of eq. 1–2, the energy budget, fragments).
//! - [`validate`]: verification cases against closed-form answers (`agglo validate`).
//! - [`scene`]: the stages' computations (pack, wet, extract, impact) and the one loop that drives them.
//! - [`analysis`]: the dimensionless numbers and the fit of eq. 7 on a study's impacts.
//! - [`bench`](mod@bench): `agglo bench`'s timed run of the impact loop (it reads the clock).
//!
//! The pipeline and its artefacts:
//! - [`stage`]: the stages in one place (names, versions, inputs).
//! - [`pipeline`]: pipeline and sweep files, expanded into cases and stage keys.
//! - [`store`]: the content-addressed artefact store that stages talk through.
//! - [`drivers`]: the stage drivers, one per stage: load inputs, run the computation, commit files.
//! - [`runner`]: the runner over a pipeline's stages and the command line's commands.
//! - [`cluster`]: running a pipeline on a Slurm cluster over a shared store.
//!
//! Files:
//! - [`io`]: reading and writing files (the agglomerate CSV and LAMMPS data, states, checkpoints).
//! - [`record`]: the impact's recordings (MCAP, Rerun) from its frames.
//! - [`export`]: an impact in other tools' files (ParaView, OVITO, LAMMPS, LIGGGHTS).
//! - `tables` (feature `tables`): the scaling tables as Parquet (Polars), and the figures.
//!
//! See `ARCHITECTURE.md` for how the pieces fit.

pub mod analysis;
pub mod bench;
pub mod cluster;
pub mod drivers;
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
pub mod store;
#[cfg(feature = "tables")]
pub mod tables;
pub mod validate;
