//! The `driveby` binary: parse the command line, call the library, report.
//!
//! Exit codes: 0 success, 1 invalid input (study, model or signal file, arguments),
//! 2 runtime failure.

mod app;
mod cli;

use std::process::ExitCode;

use clap::Parser;

/// Mesa's Vulkan drivers print `error: XDG_RUNTIME_DIR is invalid or not set in the
/// environment.` when probed for a GPU without that variable (batch jobs, containers): a
/// harmless message that reads as a failure in a cluster log. Without a usable one, a private
/// owner-only folder under the temporary directory stands in, for this process only (removed
/// when the returned guard drops, at the end of `main`).
fn private_runtime_dir() -> Option<tempfile::TempDir> {
    let usable = std::env::var_os("XDG_RUNTIME_DIR")
        .map(std::path::PathBuf::from)
        .is_some_and(|d| d.is_absolute() && d.is_dir());
    if usable {
        return None;
    }
    let dir = tempfile::Builder::new()
        .prefix("driveby-runtime-")
        .tempdir()
        .ok()?;
    // SAFETY: called first thing in `main`, before any other thread exists, so nothing reads
    // the environment concurrently.
    unsafe { std::env::set_var("XDG_RUNTIME_DIR", dir.path()) };
    Some(dir)
}

fn main() -> ExitCode {
    let _runtime_dir = private_runtime_dir();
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
