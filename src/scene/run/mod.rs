//! The one loop of the long computations (pack, extract, impact): it steps a [`Computation`] and runs
//! its chores, each an [`Operation`] known only by its [`Trigger`] and its [`Slot`] (after HOOMD-blue's
//! `System::run`, where an analyzer runs `if (analyzer->shouldExecute(step))`).
//!
//! Between two steps the loop runs, in this order, which [`run`] writes once and which decides the
//! bits and what a resumed run repeats:
//!
//! 1. [`Slot::Checkpoint`]: the driver's checkpoint writer, when it is due;
//! 2. [`Slot::Stop`]: an operation that may end the run here (`agglo bench`'s clock);
//! 3. the step limit ([`Computation::out_of_steps`]);
//! 4. [`Slot::Health`]: the numerical-failure check ([`Computation::check_health`]);
//! 5. [`Slot::Sample`] and 6. [`Slot::Frame`]: what the computation and the driver read of the world;
//! 7. the step ([`Computation::step`], or the operation in [`Slot::Step`] that steps instead);
//! 8. the contact, and the end ([`Computation::after_step`], [`Computation::ended`]);
//! 9. [`Slot::Progress`]: the report to people.
//!
//! A computation's state between two steps is its world and one serialisable struct
//! ([`Computation::State`]); together they are its [`Checkpoint`], and resuming is reading them back.
//! The loop does no I/O: the driver hands it its writers as operations ([`Drivers`]).

use serde::{Deserialize, Serialize};

use super::{Checkpoints, Progress, SinkError, Tick};
use crate::engine::{Divergence, EngineError, World, WorldState};
use crate::physics::ParamError;

/// When an operation runs, as a predicate on the step count.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Trigger {
    /// Never.
    Never,
    /// When the step count is a multiple of `n` (from step 0; every loop turn of a computation that
    /// steps in blocks of `n`).
    Every(u64),
    /// From the first contact on, every `n` steps after it (the contact's step included); never
    /// before it.
    EveryFromContact(u64),
    /// When the operation's own [`Operation::due`] says so (a checkpoint every M minutes).
    WhenDue,
}

impl Trigger {
    /// `Every(n)`, or `Never` for `n = 0`.
    pub fn every(n: u64) -> Trigger {
        if n == 0 {
            Trigger::Never
        } else {
            Trigger::Every(n)
        }
    }

    /// `EveryFromContact(n)`, or `Never` for `n = 0`.
    pub fn every_from_contact(n: u64) -> Trigger {
        if n == 0 {
            Trigger::Never
        } else {
            Trigger::EveryFromContact(n)
        }
    }

    /// Whether an operation with this trigger runs after `steps` steps, the first contact having
    /// happened at step `contact_step` (if it has); `due` answers for [`Trigger::WhenDue`].
    pub fn fires(
        self,
        steps: u64,
        contact_step: Option<u64>,
        due: impl FnOnce(u64) -> bool,
    ) -> bool {
        match self {
            Trigger::Never => false,
            Trigger::Every(n) => steps.is_multiple_of(n),
            Trigger::EveryFromContact(n) => {
                contact_step.is_some_and(|s0| (steps - s0).is_multiple_of(n))
            }
            Trigger::WhenDue => due(steps),
        }
    }
}

/// Where an operation runs between two steps; the loop runs the slots in this order (see the module
/// doc), and the operations of one slot in the order they were given.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Slot {
    /// Saving the state.
    Checkpoint,
    /// Deciding whether to end the run before its own end.
    Stop,
    /// Checking the world for numerical failure.
    Health,
    /// Reading the world into the computation's results.
    Sample,
    /// Handing the world to a sink (the recordings).
    Frame,
    /// Stepping instead of [`Computation::step`] (at most one operation, which must step exactly
    /// as it does: `agglo bench` steps with [`World::step_observed`] to read its clock).
    Step,
    /// Reporting progress.
    Progress,
}

/// What an operation tells the loop.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Flow {
    /// Go on.
    Go,
    /// End the run now: [`run`] returns [`Ending::Stopped`] (from the [`Slot::Step`] operation, once
    /// [`Computation::after_step`] has seen its step).
    Stop,
}

/// How a run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[must_use]
pub enum Ending {
    /// The computation said it was done ([`Computation::ended`]).
    Ended,
    /// An operation stopped it before that ([`Flow::Stop`]); a computation whose result means
    /// nothing unfinished (a packing, a relaxation) turns this into its error.
    Stopped,
}

/// Why a long computation failed, in any of them.
#[derive(Debug, thiserror::Error)]
pub enum LoopError {
    /// A parameter is out of range.
    #[error(transparent)]
    Param(#[from] ParamError),
    /// The engine refused the set-up.
    #[error(transparent)]
    Engine(#[from] EngineError),
    /// Saving a checkpoint failed.
    #[error("saving a checkpoint")]
    Checkpoint(#[source] SinkError),
    /// The simulation went numerically wrong.
    #[error(transparent)]
    Diverged(#[from] Divergence),
}

/// Kinetic energy above this multiple of the energy available (for an impact: the arrival kinetic
/// energy, the drop's potential energy and every bridge's capillary energy) is a blow-up, for every
/// computation whose energy only drains (extract, impact).
pub const ENERGY_BLOW_UP_FACTOR: f64 = 10.0;

/// `From` each of [`LoopError`]'s sources for a scene error enum whose `Loop` variant holds it, so
/// that `?` lifts a parameter, engine or divergence error into it.
macro_rules! from_loop_errors {
    ($e:ty) => {
        impl From<crate::scene::run::LoopError> for $e {
            fn from(e: crate::scene::run::LoopError) -> Self {
                Self::Loop(e)
            }
        }
        impl From<crate::physics::ParamError> for $e {
            fn from(e: crate::physics::ParamError) -> Self {
                Self::Loop(e.into())
            }
        }
        impl From<crate::engine::EngineError> for $e {
            fn from(e: crate::engine::EngineError) -> Self {
                Self::Loop(e.into())
            }
        }
        impl From<crate::engine::Divergence> for $e {
            fn from(e: crate::engine::Divergence) -> Self {
                Self::Loop(e.into())
            }
        }
    };
}

/// A computation's checkpoint: its world and its own state between two steps.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Checkpoint<S> {
    /// The world.
    pub world: WorldState,
    /// The computation's own state.
    pub state: S,
}

impl<S> Checkpoint<S> {
    /// Steps done when it was saved.
    pub fn steps(&self) -> u64 {
        self.world.steps()
    }
}

/// A long computation as the loop drives it: a world, its own state, and how it steps and ends.
pub trait Computation {
    /// What it carries between steps besides its world (half of its [`Checkpoint`]).
    type State: Clone;
    /// Why it fails.
    type Error: From<LoopError>;
    /// Its world.
    fn world(&self) -> &World;
    /// Its own state.
    fn state(&self) -> &Self::State;
    /// How often its health is checked and its progress reported.
    fn cadence(&self) -> Cadence;
    /// The numerical-failure check (a NaN, a particle out of the domain, an energy blow-up).
    fn check_health(&self) -> Result<(), Divergence>;
    /// The error to stop with when the step budget is spent, `None` while it is not.
    fn out_of_steps(&self) -> Option<Self::Error>;
    /// One step, or one block of steps for a computation that checks itself every block.
    fn step(&mut self);
    /// What follows the step: the first contact's detection.
    fn after_step(&mut self) {}
    /// The step of the first contact, once it happened (for [`Trigger::EveryFromContact`]).
    fn contact_step(&self) -> Option<u64> {
        None
    }
    /// Whether it is done.
    fn ended(&self) -> bool;
    /// What to tell people now.
    fn tick(&self) -> Tick;
    /// Its checkpoint now.
    fn checkpoint(&self) -> Checkpoint<Self::State> {
        Checkpoint {
            world: self.world().checkpoint(),
            state: self.state().clone(),
        }
    }
}

/// The cadences of a computation's own chores.
#[derive(Clone, Copy, Debug)]
pub struct Cadence {
    /// The health check's.
    pub health: Trigger,
    /// The progress report's.
    pub progress: Trigger,
}

impl Cadence {
    /// Health and progress after every block of `n` steps (a computation that steps in blocks of `n`
    /// and checks itself after each: pack, extract); never for `n = 0`.
    pub fn every_block(n: u64) -> Cadence {
        let every = Trigger::every(n);
        Cadence {
            health: every,
            progress: every,
        }
    }
}

/// A chore of the loop: where it runs, when, and what it does to the computation.
pub trait Operation<C: Computation> {
    /// Where it runs between two steps.
    fn slot(&self) -> Slot;
    /// When it runs.
    fn trigger(&self) -> Trigger;
    /// For [`Trigger::WhenDue`]: whether it should run after `steps` steps.
    fn due(&mut self, _steps: u64) -> bool {
        false
    }
    /// Runs it.
    fn run(&mut self, c: &mut C) -> Result<Flow, C::Error>;
}

/// What a stage driver (or a test, or `agglo bench`) gives the loop: its checkpoint writer, its
/// progress callback and further operations (the impact's frame sink, the bench's clock), which run
/// before the computation's own in their slots.
pub struct Drivers<'a, C: Computation> {
    /// Where checkpoints go (none: never saved).
    pub checkpoints: Option<&'a mut dyn Checkpoints<Checkpoint<C::State>>>,
    /// Where progress goes (none: nowhere).
    pub progress: Option<Progress<'a>>,
    /// Further operations.
    pub operations: Vec<&'a mut dyn Operation<C>>,
}

impl<C: Computation> Default for Drivers<'_, C> {
    fn default() -> Self {
        Drivers {
            checkpoints: None,
            progress: None,
            operations: Vec::new(),
        }
    }
}

impl<'a, C: Computation> Drivers<'a, C> {
    /// With `checkpoints` as the checkpoint writer.
    pub fn saving(mut self, checkpoints: &'a mut dyn Checkpoints<Checkpoint<C::State>>) -> Self {
        self.checkpoints = Some(checkpoints);
        self
    }

    /// With `progress` told of the progress.
    pub fn reporting(mut self, progress: Progress<'a>) -> Self {
        self.progress = Some(progress);
        self
    }

    /// With `operation` too.
    pub fn with(mut self, operation: &'a mut dyn Operation<C>) -> Self {
        self.operations.push(operation);
        self
    }
}

/// Saves the checkpoint through the driver's writer when it is due.
struct Save<'a, S>(&'a mut dyn Checkpoints<Checkpoint<S>>);

impl<C: Computation> Operation<C> for Save<'_, C::State> {
    fn slot(&self) -> Slot {
        Slot::Checkpoint
    }
    fn trigger(&self) -> Trigger {
        Trigger::WhenDue
    }
    fn due(&mut self, steps: u64) -> bool {
        self.0.due(steps)
    }
    fn run(&mut self, c: &mut C) -> Result<Flow, C::Error> {
        self.0
            .save(&c.checkpoint())
            .map_err(LoopError::Checkpoint)?;
        Ok(Flow::Go)
    }
}

/// The health check, on the computation's cadence.
struct Health(Trigger);

impl<C: Computation> Operation<C> for Health {
    fn slot(&self) -> Slot {
        Slot::Health
    }
    fn trigger(&self) -> Trigger {
        self.0
    }
    fn run(&mut self, c: &mut C) -> Result<Flow, C::Error> {
        c.check_health().map_err(LoopError::Diverged)?;
        Ok(Flow::Go)
    }
}

/// The progress report, on the computation's cadence.
struct Report<'a>(Trigger, Progress<'a>);

impl<C: Computation> Operation<C> for Report<'_> {
    fn slot(&self) -> Slot {
        Slot::Progress
    }
    fn trigger(&self) -> Trigger {
        self.0
    }
    fn run(&mut self, c: &mut C) -> Result<Flow, C::Error> {
        (self.1)(&c.tick());
        Ok(Flow::Go)
    }
}

/// Runs `c` until it ends, an operation stops it or it fails: the computation's own operations `own`
/// after the drivers' in each slot, the health check and the progress report on its
/// [`Computation::cadence`], in the order of the module doc. At most one operation may be in
/// [`Slot::Step`].
pub fn run<C: Computation>(
    c: &mut C,
    own: Vec<&mut dyn Operation<C>>,
    drivers: Drivers<'_, C>,
) -> Result<Ending, C::Error> {
    let cadence = c.cadence();
    let mut save = drivers.checkpoints.map(Save);
    let mut health = Health(cadence.health);
    let mut report = drivers.progress.map(|p| Report(cadence.progress, p));
    let mut ops: Vec<&mut dyn Operation<C>> = Vec::new();
    if let Some(s) = save.as_mut() {
        ops.push(s);
    }
    // Each reference coerced on its own, to the loop's shorter lifetime.
    ops.extend(
        drivers
            .operations
            .into_iter()
            .map(|op| -> &mut dyn Operation<C> { op }),
    );
    ops.push(&mut health);
    ops.extend(own.into_iter().map(|op| -> &mut dyn Operation<C> { op }));
    if let Some(r) = report.as_mut() {
        ops.push(r);
    }
    // In slot order; a stable sort keeps the drivers' before the computation's own in a slot.
    ops.sort_by_key(|op| op.slot());
    let health_at = ops.partition_point(|op| op.slot() < Slot::Health);
    let step_at = ops.partition_point(|op| op.slot() < Slot::Step);
    let progress_at = ops.partition_point(|op| op.slot() <= Slot::Step);
    debug_assert!(
        progress_at - step_at <= 1,
        "at most one operation steps instead of the computation"
    );
    loop {
        if run_slots(&mut ops[..health_at], c)? == Flow::Stop {
            return Ok(Ending::Stopped);
        }
        if let Some(e) = c.out_of_steps() {
            return Err(e);
        }
        if run_slots(&mut ops[health_at..step_at], c)? == Flow::Stop {
            return Ok(Ending::Stopped);
        }
        let mut flow = None;
        if let Some(op) = ops[step_at..progress_at].first_mut()
            && fires(&mut **op, c)
        {
            flow = Some(op.run(c)?);
        }
        let flow = flow.unwrap_or_else(|| {
            c.step();
            Flow::Go
        });
        c.after_step();
        if flow == Flow::Stop {
            return Ok(Ending::Stopped);
        }
        if c.ended() {
            return Ok(Ending::Ended);
        }
        if run_slots(&mut ops[progress_at..], c)? == Flow::Stop {
            return Ok(Ending::Stopped);
        }
    }
}

/// Runs those of `ops` that fire now, in order, until one says stop.
fn run_slots<C: Computation>(
    ops: &mut [&mut dyn Operation<C>],
    c: &mut C,
) -> Result<Flow, C::Error> {
    for op in ops.iter_mut() {
        if fires(&mut **op, c) && op.run(c)? == Flow::Stop {
            return Ok(Flow::Stop);
        }
    }
    Ok(Flow::Go)
}

/// Whether `op` runs now.
fn fires<C: Computation>(op: &mut dyn Operation<C>, c: &C) -> bool {
    let steps = c.world().steps();
    op.trigger().fires(steps, c.contact_step(), |s| op.due(s))
}

#[cfg(test)]
mod tests;
