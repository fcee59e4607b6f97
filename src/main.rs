//! The `driveby` binary: parse the command line, call the library, report.
//!
//! Exit codes: 0 success, 1 invalid input (study, model or signal file, arguments),
//! 2 runtime failure.

mod app;
mod cli;

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    // Usage errors are invalid input: exit 1 (clap's own `exit()` would use 2); `--help` and
    // `--version` print to stdout and exit 0.
    let cli = match cli::Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let _ = e.print();
            return ExitCode::from(u8::from(e.use_stderr()));
        }
    };
    match app::run(cli) {
        Ok(code) => code,
        Err(err) => {
            eprintln!("error: {}", app::error_message(&err));
            app::exit_code_for(&err)
        }
    }
}
