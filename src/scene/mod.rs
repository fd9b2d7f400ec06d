//! Scene builders and stage computations as pure functions: from parameters and states to states and
//! measurements, no I/O (the stage drivers in `stages` load and commit artefacts). Long loops report
//! progress through a callback.

pub mod extract;
pub mod impact;
pub mod pack;
pub mod wet;

/// How far a long computation has got.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Tick {
    /// Steps done.
    pub steps: u64,
    /// Fraction done, when the end is known in advance (an impact); `None` for runs that go on until
    /// a criterion is met (packing, relaxation).
    pub fraction: Option<f64>,
    /// What the criterion stands at, for people (`P 9.1e4 Pa → 1e5 Pa`).
    pub detail: String,
}

/// Receives a [`Tick`] now and then from a long computation.
pub type Progress<'a> = &'a mut dyn FnMut(&Tick);
