//! Scene builders and stage computations as pure functions: from parameters and states to states and
//! measurements, no I/O (the stage drivers in `drivers` load and commit artefacts). Long loops report
//! progress through a callback, and are driven by the one loop of [`run`].

// First: its macro `from_loop_errors` serves the computations' modules after it.
#[macro_use]
pub mod run;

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

/// What a sink or checkpoint writer returns when it fails (an I/O error, typically); the computation
/// stops with it.
pub type SinkError = Box<dyn std::error::Error + Send + Sync>;

/// Where a long computation saves its state now and then, so that a killed run can resume from it. The
/// computation stays pure: it asks [`Checkpoints::due`] between steps and hands its state to
/// [`Checkpoints::save`]; the stage driver decides when (every N steps, every M minutes) and writes.
pub trait Checkpoints<S> {
    /// True when the state after `steps` steps should be saved.
    fn due(&mut self, steps: u64) -> bool;
    /// Saves `state`; the computation continues from it exactly when resumed.
    fn save(&mut self, state: &S) -> Result<(), SinkError>;
}

/// Never saves.
pub struct NoCheckpoints;

impl<S> Checkpoints<S> for NoCheckpoints {
    fn due(&mut self, _steps: u64) -> bool {
        false
    }
    fn save(&mut self, _state: &S) -> Result<(), SinkError> {
        Ok(())
    }
}
