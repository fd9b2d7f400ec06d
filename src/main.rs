//! The `agglo` command line. Errors are handled here, once: each command returns `anyhow::Result`, and
//! `main` prints the error chain and exits with 2 for bad input, 1 for a failed check, 0 otherwise.
//! The arguments and their dispatch are the library's (`agglo::runner::cli`).

use std::process::ExitCode;

use clap::Parser;

use agglo::runner::cli::{self, Cli};

fn main() -> ExitCode {
    match cli::run(Cli::parse()) {
        Ok(code) => code,
        Err(err) => {
            let Some(code) = cli::exit_code(&err) else {
                return ExitCode::SUCCESS;
            };
            eprintln!("error: {err}");
            for cause in err.chain().skip(1) {
                eprintln!("  caused by: {cause}");
            }
            code
        }
    }
}
