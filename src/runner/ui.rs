//! What `agglo run` and the stage commands print while they work: one line per stage and case, and on a
//! terminal an indicatif bar (an ETA when the stage's end is known in advance, a spinner with the
//! criterion's value when it runs until a criterion is met). When standard error is not a terminal,
//! plain progress lines every `PLAIN_EVERY` instead. The lines go through `tracing` (`runner::log`):
//! timestamped off a terminal, hidden by `-q`.

use std::io::IsTerminal;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use super::{Observer, StageObserver};
use crate::drivers::Outcome;
use crate::pipeline::Case;
use crate::scene::Tick;
use crate::stage::Stage;

/// Interval of the plain progress lines.
const PLAIN_EVERY: Duration = Duration::from_secs(30);

/// The output of one command.
pub struct Ui {
    tty: bool,
}

impl Default for Ui {
    fn default() -> Self {
        Self::new()
    }
}

impl Ui {
    /// Bars if standard error is a terminal and the stage lines are logged (not with `-q`).
    pub fn new() -> Ui {
        Ui {
            tty: std::io::stderr().is_terminal() && tracing::enabled!(tracing::Level::INFO),
        }
    }

    /// Starts reporting `stage` of a case (`case_of`: "case 2/9").
    pub fn stage_progress(&self, case_of: &str, stage: Stage, key: &str) -> StageProgress {
        let prefix = format!("  {stage:<8} {}", &key[..12]);
        let bar = if self.tty {
            let bar = ProgressBar::with_draw_target(Some(1000), ProgressDrawTarget::stderr());
            bar.set_style(spinner_style());
            bar.set_prefix(format!("{case_of} {stage}"));
            bar.enable_steady_tick(Duration::from_millis(200));
            Some(bar)
        } else {
            None
        };
        StageProgress {
            bar,
            prefix,
            started: Instant::now(),
            last_line: Instant::now(),
            bounded: false,
        }
    }
}

impl Observer for Ui {
    fn case(&self, case: &Case, cases: usize) {
        tracing::info!("case {} of {cases}: {}", case.index, case.label);
    }

    fn stage(&self, case_of: &str, stage: Stage, key: &str) -> Box<dyn StageObserver> {
        Box::new(self.stage_progress(case_of, stage, key))
    }
}

impl StageObserver for StageProgress {
    fn tick(&mut self, t: &Tick) {
        StageProgress::tick(self, t);
    }

    fn finish(self: Box<Self>, o: &Outcome) {
        StageProgress::finish(*self, o);
    }

    fn abandon(self: Box<Self>) {
        StageProgress::abandon(*self);
    }
}

fn spinner_style() -> ProgressStyle {
    ProgressStyle::with_template("{spinner} {prefix} [{elapsed_precise}] {msg}")
        .expect("a valid template")
}

fn bar_style() -> ProgressStyle {
    ProgressStyle::with_template(
        "{prefix} [{elapsed_precise}] {wide_bar} {percent}% ETA {eta} {msg}",
    )
    .expect("a valid template")
}

/// Progress of one stage of one case.
pub struct StageProgress {
    bar: Option<ProgressBar>,
    prefix: String,
    started: Instant,
    last_line: Instant,
    bounded: bool,
}

impl StageProgress {
    /// A tick from the computation.
    pub fn tick(&mut self, t: &Tick) {
        if let Some(bar) = &self.bar {
            if let Some(f) = t.fraction {
                if !self.bounded {
                    bar.set_style(bar_style());
                    self.bounded = true;
                }
                bar.set_position((f.clamp(0.0, 1.0) * 1000.0) as u64);
            }
            bar.set_message(format!("{} steps, {}", t.steps, t.detail));
        } else if self.last_line.elapsed() >= PLAIN_EVERY {
            self.last_line = Instant::now();
            let elapsed = self.started.elapsed().as_secs_f64();
            let eta = match t.fraction {
                Some(f) if f > 0.0 => format!(
                    ", {:.0} % done, ETA {:.0} s",
                    100.0 * f,
                    elapsed * (1.0 - f) / f
                ),
                _ => String::new(),
            };
            tracing::info!(
                "{} … {} steps in {elapsed:.0} s, {}{eta}",
                self.prefix,
                t.steps,
                t.detail
            );
        }
    }

    /// The stage is done (computed now or found in the store).
    pub fn finish(self, o: &Outcome) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
        if o.built {
            tracing::info!(
                "{}  computed in {:.1} s",
                self.prefix,
                o.artefact.manifest.elapsed_s
            );
        } else {
            tracing::info!("{}  in the store", self.prefix);
        }
    }

    /// The stage failed.
    pub fn abandon(self) {
        if let Some(bar) = &self.bar {
            bar.abandon();
        }
        tracing::info!("{}  failed", self.prefix);
    }
}
