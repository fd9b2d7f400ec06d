//! What the commands tell as they work goes through `tracing` to standard error: the stage lines, the
//! plain progress lines, warnings. `-v`/`-q` (or `RUST_LOG`, which wins) choose how much. On a terminal
//! a line is the message alone; elsewhere (a Slurm log, a pipe, a file) each line starts with the UTC
//! time to the second, so that a log says when each stage ran. Warnings start `warning:`. Errors are
//! not logged: `main` prints a command's error once, with its chain, whatever the verbosity.

use std::fmt;
use std::io::IsTerminal;

use tracing::{Event, Level, Subscriber};
use tracing_subscriber::EnvFilter;
use tracing_subscriber::fmt::format::Writer;
use tracing_subscriber::fmt::{FmtContext, FormatEvent, FormatFields};
use tracing_subscriber::registry::LookupSpan;

/// The filter of a verbosity (`-v` counts up, `-q` down; 0 is the default): agglo's own lines at
/// `info` and other crates' warnings; `-v` agglo's `debug`, `-vv` everything's `trace`; `-q` agglo's
/// warnings only, `-qq` nothing.
pub fn filter(verbosity: i8) -> &'static str {
    match verbosity {
        i8::MIN..=-2 => "off",
        -1 => "error,agglo=warn",
        0 => "warn,agglo=info",
        1 => "warn,agglo=debug",
        _ => "trace",
    }
}

/// A line: the time (off a terminal), `warning: ` for warnings, the target for debug and trace
/// events, the message and its fields.
struct Line {
    timestamps: bool,
}

impl<S, N> FormatEvent<S, N> for Line
where
    S: Subscriber + for<'a> LookupSpan<'a>,
    N: for<'a> FormatFields<'a> + 'static,
{
    fn format_event(
        &self,
        ctx: &FmtContext<'_, S, N>,
        mut writer: Writer<'_>,
        event: &Event<'_>,
    ) -> fmt::Result {
        if self.timestamps {
            let now = humantime::format_rfc3339_seconds(std::time::SystemTime::now());
            write!(writer, "{now} ")?;
        }
        let meta = event.metadata();
        match *meta.level() {
            Level::ERROR => write!(writer, "error: ")?,
            Level::WARN => write!(writer, "warning: ")?,
            Level::INFO => {}
            _ => write!(writer, "{}: ", meta.target())?,
        }
        ctx.field_format().format_fields(writer.by_ref(), event)?;
        writeln!(writer)
    }
}

/// Sets up the logging of the process at `verbosity` (see [`filter`]); `RUST_LOG`, when set, is the
/// filter instead. Called once, by `main`; a second call changes nothing.
pub fn init(verbosity: i8) {
    let filter = std::env::var("RUST_LOG")
        .ok()
        .and_then(|f| EnvFilter::try_new(f).ok())
        .unwrap_or_else(|| EnvFilter::new(filter(verbosity)));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .event_format(Line {
            timestamps: !std::io::stderr().is_terminal(),
        })
        .try_init();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_verbosity_is_a_valid_filter_and_quiet_hides_the_stage_lines() {
        for v in -3..=3 {
            assert!(EnvFilter::try_new(filter(v)).is_ok(), "{v}");
        }
        assert!(filter(-1).contains("agglo=warn"));
        assert!(filter(0).contains("agglo=info"));
    }
}
