//! The `driveby` binary: parse the command line, call the library, report.
//!
//! Exit codes: 0 success, 1 invalid input (study, model or signal file, arguments),
//! 2 runtime failure.

mod app;
mod cli;

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let cli = cli::Cli::parse();
    match app::run(cli) {
        Ok(code) => code,
        Err(err) => {
            eprintln!("error: {err:#}");
            app::exit_code_for(&err)
        }
    }
}
