//! Checkpoints of long stages in the store: when they are written (the policy the command line sets),
//! where (`checkpoints/<stage>-<key>/`, see `store`), and how a stage resumes from them.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::io::checkpoint;
use crate::scene::{Checkpoints, SinkError};
use crate::store::{CHECKPOINT_TIME, CheckpointTime, KeyInputs, Store};

/// When long stages (pack, extract, impact) save a checkpoint: every `every_steps` steps, every
/// `every` of wall time, whichever comes first; neither: never.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CheckpointPolicy {
    /// Steps between checkpoints.
    pub every_steps: Option<u64>,
    /// Wall time between checkpoints.
    pub every: Option<Duration>,
}

impl Default for CheckpointPolicy {
    /// Every 10 minutes of wall time.
    fn default() -> Self {
        CheckpointPolicy {
            every_steps: None,
            every: Some(Duration::from_secs(600)),
        }
    }
}

/// The stop request of a run, shared between the run and whoever may ask it to stop (the command
/// line's signal handler: SIGTERM from a Slurm time limit or `scancel`, SIGINT from Ctrl-C). Cloning
/// shares it.
#[derive(Clone, Debug, Default)]
pub struct StopFlag(Arc<StopState>);

#[derive(Debug, Default)]
struct StopState {
    stop: AtomicBool,
    /// How many checkpointing loops are running now.
    active: AtomicUsize,
}

impl StopFlag {
    /// Asks the running long stage to write a checkpoint at its next step and stop with an error.
    /// Returns false when no checkpointing loop is running, so the caller should stop the process at
    /// once (nothing would be saved by waiting).
    pub fn request(&self) -> bool {
        self.0.stop.store(true, Ordering::SeqCst);
        self.0.active.load(Ordering::SeqCst) > 0
    }

    /// Whether a stop was asked for.
    pub fn requested(&self) -> bool {
        self.0.stop.load(Ordering::Relaxed)
    }
}

/// What every stage of a run shares beyond its parameters: when to checkpoint, and the stop request.
#[derive(Clone, Debug, Default)]
pub struct RunContext {
    /// When long stages save a checkpoint.
    pub checkpoints: CheckpointPolicy,
    /// Set when the run is asked to stop.
    pub stop: StopFlag,
}

/// What a checkpoint file holds: the computation's state and the length of the stage's frame log at
/// that moment (0 for stages without one).
#[derive(serde::Serialize, serde::Deserialize)]
pub struct Saved<S> {
    /// The computation's state.
    pub state: S,
    /// Bytes of the frame log that belong to the steps before the checkpoint.
    pub log_bytes: u64,
}

/// The checkpoint of one key of a stage.
pub struct Slot {
    /// The folder (created on first use).
    pub dir: PathBuf,
    /// The key it belongs to (`stage/key`), recorded in the file.
    owner: String,
}

/// File name of a stage's checkpoint in its slot.
pub const CHECKPOINT: &str = "state.ckpt";
/// File name of the impact's frame log in its slot.
pub const FRAME_LOG: &str = "frames.log";
/// Beside it, the layout fingerprint of its frames (`io::checkpoint::layout` of `record::Frame`).
pub const FRAME_LOG_LAYOUT: &str = "frames.layout";

impl Slot {
    /// The slot of `key` in `store`.
    pub fn of(store: &Store, key: &KeyInputs) -> Slot {
        let k = key.key();
        Slot {
            dir: store.checkpoint_dir(key.stage, &k),
            owner: format!("{}/{k}", key.stage),
        }
    }

    /// The saved checkpoint, if there is a usable one. A damaged or foreign one is removed with a
    /// warning naming the reason, and the stage starts afresh.
    pub fn load<S: DeserializeOwned>(&self) -> Option<Saved<S>> {
        let path = self.dir.join(CHECKPOINT);
        match checkpoint::read(&path, &self.owner) {
            Ok(saved) => saved,
            Err(reason) => {
                tracing::warn!(
                    "ignoring the checkpoint {} ({reason}); starting {} afresh",
                    path.display(),
                    self.owner
                );
                let _ = std::fs::remove_file(&path);
                None
            }
        }
    }

    /// The key it belongs to, as `stage/key`.
    pub fn owner(&self) -> &str {
        &self.owner
    }

    /// Forgets the checkpoint (it did not fit the computation), and the time spent reaching it.
    pub fn discard(&self) {
        let _ = std::fs::remove_file(self.dir.join(CHECKPOINT));
        let _ = std::fs::remove_file(self.dir.join(CHECKPOINT_TIME));
    }

    /// A checkpoint writer into this slot with the run's policy and stop request; `resumed_at` is the
    /// step of the checkpoint resumed from (no checkpoint is written there again). `sync_log` is called
    /// before each save and returns the frame log's length.
    ///
    /// It keeps the time spent in the slot ([`CHECKPOINT_TIME`]): resumed, the earlier runs' time up to
    /// that checkpoint becomes this run's `before_s` (written now, so that the store counts it even if
    /// this run writes no checkpoint); afresh, whatever an earlier computation left is removed.
    pub fn writer<'a>(
        &'a self,
        run: &RunContext,
        resumed_at: Option<u64>,
        sync_log: Box<dyn FnMut() -> std::io::Result<u64> + 'a>,
    ) -> FileCheckpoints<'a> {
        run.stop.0.active.fetch_add(1, Ordering::SeqCst);
        let before_s = if resumed_at.is_some() {
            let before_s = CheckpointTime::read(&self.dir).to_checkpoint_s;
            let now = CheckpointTime {
                before_s,
                to_checkpoint_s: before_s,
            };
            if let Err(e) = now.write(&self.dir) {
                tracing::warn!(
                    "{}: the time spent so far is not recorded ({e})",
                    self.owner
                );
            }
            before_s
        } else {
            let _ = std::fs::remove_file(self.dir.join(CHECKPOINT_TIME));
            0.0
        };
        FileCheckpoints {
            before_s,
            started: Instant::now(),
            slot: self,
            policy: run.checkpoints,
            stop: run.stop.clone(),
            last_step: resumed_at,
            last_time: Instant::now(),
            sync_log,
            written: 0,
        }
    }
}

/// Writes checkpoints into a [`Slot`] when the [`CheckpointPolicy`] says so.
pub struct FileCheckpoints<'a> {
    slot: &'a Slot,
    policy: CheckpointPolicy,
    stop: StopFlag,
    last_step: Option<u64>,
    last_time: Instant,
    sync_log: Box<dyn FnMut() -> std::io::Result<u64> + 'a>,
    /// Seconds the earlier runs spent up to the checkpoint this one resumed from.
    before_s: f64,
    /// When this run's writer was made.
    started: Instant,
    /// Checkpoints written.
    pub written: u64,
}

impl Drop for FileCheckpoints<'_> {
    fn drop(&mut self) {
        self.stop.0.active.fetch_sub(1, Ordering::SeqCst);
    }
}

impl<S: Serialize + DeserializeOwned> Checkpoints<S> for FileCheckpoints<'_> {
    fn due(&mut self, steps: u64) -> bool {
        if self.stop.requested() {
            return true;
        }
        if self.last_step == Some(steps) {
            return false;
        }
        let by_steps = self
            .policy
            .every_steps
            .is_some_and(|n| n > 0 && steps > 0 && steps.is_multiple_of(n));
        let by_time = self
            .policy
            .every
            .is_some_and(|t| self.last_time.elapsed() >= t);
        by_steps || by_time
    }

    fn save(&mut self, state: &S) -> Result<(), SinkError> {
        let log_bytes = (self.sync_log)()?;
        std::fs::create_dir_all(&self.slot.dir)?;
        let steps_path: &Path = &self.slot.dir.join(CHECKPOINT);
        checkpoint::write::<Saved<S>>(steps_path, &self.slot.owner, &Saved { state, log_bytes })
            .map_err(|e| -> SinkError {
                // An I/O error goes on as itself, so that the store can tell a full or read-only disk.
                match e.downcast::<std::io::Error>() {
                    Ok(io) => Box::new(io),
                    Err(e) => e.into(),
                }
            })?;
        let time = CheckpointTime {
            before_s: self.before_s,
            to_checkpoint_s: self.before_s + self.started.elapsed().as_secs_f64(),
        };
        time.write(&self.slot.dir)?;
        self.last_time = Instant::now();
        self.written += 1;
        if self.stop.requested() {
            return Err(format!(
                "stopped on request (SIGTERM or SIGINT) after writing the checkpoint {}; run again \
                 to resume from it",
                steps_path.display()
            )
            .into());
        }
        Ok(())
    }
}

/// Whether a long computation's error says that its checkpoint held a state the engine refused (so
/// that it starts afresh).
pub fn is_bad_state(e: &crate::scene::run::LoopError) -> bool {
    matches!(
        e,
        crate::scene::run::LoopError::Engine(crate::engine::EngineError::BadState { .. })
    )
}

/// Runs a resumable computation in the checkpoint slot of `key`: from its saved checkpoint if there is
/// a usable one, and afresh if that checkpoint does not fit (`foreign` says which errors mean so).
/// `run` gets the slot, the saved checkpoint (if any) and the progress callback, and makes its own
/// checkpoint writer with [`Slot::writer`] (the impact hands it its frame log).
pub fn run_in_slot<S, R, E>(
    store: &Store,
    key: &KeyInputs,
    progress: crate::scene::Progress,
    steps_of: impl Fn(&S) -> u64,
    foreign: impl Fn(&E) -> bool,
    mut run: impl FnMut(&Slot, Option<Saved<S>>, crate::scene::Progress) -> Result<R, E>,
) -> Result<R, E>
where
    S: DeserializeOwned,
    E: std::fmt::Display,
{
    let slot = Slot::of(store, key);
    let mut saved = slot.load::<S>();
    loop {
        let resumed = saved.is_some();
        if let Some(s) = &saved {
            tracing::info!(
                "{}: resuming from the checkpoint at step {}",
                slot.owner,
                steps_of(&s.state)
            );
        }
        match run(&slot, saved.take(), progress) {
            Err(e) if resumed && foreign(&e) => {
                tracing::warn!("{e}; starting {} afresh", slot.owner);
                slot.discard();
            }
            other => return other,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Checkpoints;

    #[test]
    fn the_slot_keeps_the_time_spent_across_resumed_runs() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path()).unwrap();
        let key = KeyInputs {
            stage: crate::stage::Stage::Pack,
            stage_version: 1,
            numerics_version: crate::store::NUMERICS_VERSION,
            params: serde_json::json!({ "x": 1 }),
            inputs: Default::default(),
        };
        let slot = Slot::of(&store, &key);
        let run = RunContext::default();
        let time = || CheckpointTime::read(&slot.dir);
        let pause = || std::thread::sleep(Duration::from_millis(30));
        // A first run: its time up to each checkpoint.
        let first = {
            let mut w = slot.writer(&run, None, Box::new(|| Ok(0)));
            pause();
            Checkpoints::<u64>::save(&mut w, &7).unwrap();
            time()
        };
        assert_eq!(first.before_s, 0.0);
        assert!(first.to_checkpoint_s >= 0.03, "{first:?}");
        // Resumed: that time is this run's `before_s` at once (counted even if it saves nothing), and
        // its own time is added at each checkpoint.
        {
            let mut w = slot.writer(&run, Some(7), Box::new(|| Ok(0)));
            assert_eq!(
                time(),
                CheckpointTime {
                    before_s: first.to_checkpoint_s,
                    to_checkpoint_s: first.to_checkpoint_s,
                }
            );
            pause();
            Checkpoints::<u64>::save(&mut w, &9).unwrap();
        }
        let second = time();
        assert_eq!(second.before_s, first.to_checkpoint_s);
        assert!(second.to_checkpoint_s >= first.to_checkpoint_s + 0.03);
        // Afresh (the checkpoint did not fit), or discarded: the earlier time goes.
        drop(slot.writer(&run, None, Box::new(|| Ok(0))));
        assert_eq!(time(), CheckpointTime::default());
        assert!(!slot.dir.join(CHECKPOINT_TIME).exists());
        {
            let mut w = slot.writer(&run, None, Box::new(|| Ok(0)));
            Checkpoints::<u64>::save(&mut w, &3).unwrap();
        }
        assert!(slot.dir.join(CHECKPOINT_TIME).exists());
        slot.discard();
        assert!(!slot.dir.join(CHECKPOINT_TIME).exists());
        assert!(!slot.dir.join(CHECKPOINT).exists());
    }
}
