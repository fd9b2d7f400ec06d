//! Measurements on a world's state: pure functions of a borrowed `World`, no I/O. Stage drivers call
//! them on a trigger and hand the results to sinks.

pub mod budget;
pub mod stress;
pub mod timeseries;
pub mod variants;
pub mod volumes;

pub use stress::{StressParams, StressSample, TensileSet, VolumeDefinition, convex_hull_volume_m3};
pub use timeseries::Sample;
