//! The loop's written order, on a toy computation: one particle, a contact and an end at given steps.

use std::cell::RefCell;

use super::*;
use crate::engine::{ParticleSpec, WorldParams};

type Log = RefCell<Vec<String>>;

/// A computation of one free particle that notes what the loop does to it: it touches at step
/// `contact_at`, ends at `end_at`, and runs out of steps at 100.
struct Toy<'a> {
    world: World,
    contact: Option<u64>,
    contact_at: u64,
    end_at: u64,
    log: &'a Log,
}

impl Toy<'_> {
    fn note(&self, what: &str) {
        self.log
            .borrow_mut()
            .push(format!("{} {what}", self.world.steps()));
    }
}

impl Computation for Toy<'_> {
    type State = Option<u64>;
    type Error = LoopError;
    fn world(&self) -> &World {
        &self.world
    }
    fn state(&self) -> &Option<u64> {
        &self.contact
    }
    fn cadence(&self) -> Cadence {
        Cadence {
            health: Trigger::Every(2),
            progress: Trigger::EveryFromContact(2),
        }
    }
    fn check_health(&self) -> Result<(), Divergence> {
        self.note("health");
        Ok(())
    }
    fn out_of_steps(&self) -> Option<LoopError> {
        (self.world.steps() >= 100).then(|| LoopError::Checkpoint("out of steps".into()))
    }
    fn step(&mut self) {
        self.world.step();
    }
    fn after_step(&mut self) {
        if self.contact.is_none() && self.world.steps() == self.contact_at {
            self.contact = Some(self.contact_at);
            self.note("contact");
        }
    }
    fn contact_step(&self) -> Option<u64> {
        self.contact
    }
    fn ended(&self) -> bool {
        self.world.steps() >= self.end_at
    }
    fn tick(&self) -> Tick {
        self.note("progress");
        Tick::default()
    }
}

fn toy(log: &Log, contact_at: u64, end_at: u64) -> Toy<'_> {
    let one = [ParticleSpec::at_rest(nalgebra::Vector3::zeros(), 1e-3)];
    Toy {
        world: World::new(&WorldParams::default(), &one, &[]).unwrap(),
        contact: None,
        contact_at,
        end_at,
        log,
    }
}

/// Notes its slot when it runs; says stop at step `stop_at`.
struct Note(Slot, Trigger, Option<u64>);

impl<'a> Operation<Toy<'a>> for Note {
    fn slot(&self) -> Slot {
        self.0
    }
    fn trigger(&self) -> Trigger {
        self.1
    }
    fn run(&mut self, c: &mut Toy<'a>) -> Result<Flow, LoopError> {
        c.note(&format!("{:?}", self.0).to_lowercase());
        if self.0 == Slot::Step {
            c.world.step();
        }
        Ok(if self.2 == Some(c.world.steps()) {
            Flow::Stop
        } else {
            Flow::Go
        })
    }
}

/// Saves at the given steps, noting what it saved.
struct SaveAt<'a>(Vec<u64>, &'a Log);

impl Checkpoints<Checkpoint<Option<u64>>> for SaveAt<'_> {
    fn due(&mut self, steps: u64) -> bool {
        self.0.contains(&steps)
    }
    fn save(&mut self, cp: &Checkpoint<Option<u64>>) -> Result<(), SinkError> {
        let what = format!("{} checkpoint {:?}", cp.steps(), cp.state);
        self.1.borrow_mut().push(what);
        Ok(())
    }
}

#[test]
fn the_loop_runs_its_slots_in_the_written_order_on_their_triggers() {
    let log = Log::default();
    let mut c = toy(&log, 3, 6);
    let mut sample = Note(Slot::Sample, Trigger::Every(3), None);
    let mut frame = Note(Slot::Frame, Trigger::EveryFromContact(3), None);
    let mut stop = Note(Slot::Stop, Trigger::Every(4), None);
    let mut save = SaveAt(vec![0, 4], &log);
    let mut progress = |_: &Tick| {};
    // Given out of slot order: the loop orders them.
    let drivers = Drivers::default()
        .with(&mut frame)
        .with(&mut stop)
        .saving(&mut save)
        .reporting(&mut progress);
    assert_eq!(
        run(&mut c, vec![&mut sample], drivers).unwrap(),
        Ending::Ended
    );
    let expected = [
        "0 checkpoint None",
        "0 stop",
        "0 health",
        "0 sample",
        "2 health",
        "3 contact",
        "3 progress",
        "3 sample",
        "3 frame",
        "4 checkpoint Some(3)",
        "4 stop",
        "4 health",
        "5 progress",
    ];
    assert_eq!(*log.borrow(), expected);
    assert_eq!(c.world.steps(), 6);
}

#[test]
fn a_stop_ends_the_run_at_once_a_step_operation_steps_instead_and_the_limit_is_an_error() {
    let log = Log::default();
    let mut c = toy(&log, 1000, 1000);
    let mut stepper = Note(Slot::Step, Trigger::Every(5), None);
    let mut stop = Note(Slot::Stop, Trigger::Every(7), Some(7));
    let drivers = Drivers::default().with(&mut stepper).with(&mut stop);
    assert_eq!(run(&mut c, Vec::new(), drivers).unwrap(), Ending::Stopped);
    // Stopped before the step limit and the health check of step 7; the step operation stepped
    // steps 0 and 5 (and the world once each), the computation the others.
    let steps: Vec<String> = log
        .borrow()
        .iter()
        .filter(|l| !l.contains("health"))
        .cloned()
        .collect();
    assert_eq!(steps, ["0 stop", "0 step", "5 step", "7 stop"]);
    assert_eq!(c.world.steps(), 7);
    // With nothing to stop it, it runs into its step limit.
    let mut c = toy(&log, 1000, 1000);
    let e = run(&mut c, Vec::new(), Drivers::default()).unwrap_err();
    assert!(e.to_string().contains("saving a checkpoint"), "{e}");
    assert_eq!(c.world.steps(), 100);
}

#[test]
fn a_stop_from_the_step_operation_comes_after_the_contact_check_of_its_step() {
    let log = Log::default();
    let mut c = toy(&log, 5, 1000);
    let mut stepper = Note(Slot::Step, Trigger::Every(4), Some(5));
    let drivers = Drivers::default().with(&mut stepper);
    assert_eq!(run(&mut c, Vec::new(), drivers).unwrap(), Ending::Stopped);
    let log = log.borrow();
    assert_eq!(log[log.len() - 2..], ["4 step", "5 contact"]);
    assert_eq!(c.contact_step(), Some(5));
    // It stopped before the progress report of the contact's step.
    assert_eq!(c.world.steps(), 5);
}

#[test]
fn triggers_fire_on_their_steps() {
    let none = |_| false;
    assert!(Trigger::Every(50).fires(100, None, none));
    assert!(!Trigger::Every(50).fires(120, None, none));
    assert!(!Trigger::EveryFromContact(10).fires(20, None, none));
    assert!(Trigger::EveryFromContact(10).fires(27, Some(7), none));
    assert!(Trigger::EveryFromContact(10).fires(7, Some(7), none));
    assert!(!Trigger::EveryFromContact(10).fires(20, Some(7), none));
    assert!(!Trigger::Never.fires(0, Some(0), |_| true));
    assert!(Trigger::WhenDue.fires(3, None, |s| s == 3));
    assert_eq!(Trigger::every(0), Trigger::Never);
    assert_eq!(Trigger::every_from_contact(0), Trigger::Never);
}
