//! Scene builders and stage computations as pure functions: from parameters and states to states and
//! measurements, no I/O (the stage drivers in `stages` load and commit artefacts). Long loops report
//! progress through a callback.

pub mod extract;
pub mod impact;
pub mod pack;
pub mod wet;

/// Progress of a long computation: steps done and the most it may take.
pub type Progress<'a> = &'a mut dyn FnMut(u64, u64);
