//! Command handlers: one file per subcommand. Each turns parsed arguments into library calls
//! and prints the result; no numerics here.

mod cwt;
mod detect;
mod devices;
mod export;
mod modes;
mod run;
mod simulate;
mod validate;

use std::process::ExitCode;

use crate::cli::{Cli, Command};

impl From<crate::cli::BackendArg> for driveby::backend::BackendChoice {
    fn from(arg: crate::cli::BackendArg) -> Self {
        use crate::cli::BackendArg;
        match arg {
            BackendArg::Auto => Self::Auto,
            BackendArg::Gpu => Self::Gpu,
            BackendArg::Cpu => Self::Cpu,
        }
    }
}

/// An error caused by the user's input (exit code 1) rather than a runtime failure (2).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct InputError(pub String);

/// Dispatches a parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        Command::Run(a) => run::run(a),
        Command::Validate(a) => validate::run(a),
        Command::Simulate(a) => simulate::run(a),
        Command::Modes(a) => modes::run(a),
        Command::Cwt(a) => cwt::run(a),
        Command::Detect(a) => detect::run(a),
        Command::Devices => devices::run(),
        Command::Export(a) => export::run(a),
    }
}

/// 1 for invalid input (a study/model file problem or an [`InputError`]), 2 otherwise.
pub fn exit_code_for(err: &anyhow::Error) -> ExitCode {
    let input = err
        .chain()
        .any(|e| e.is::<InputError>() || e.is::<driveby::study::StudyErrors>());
    if input {
        ExitCode::from(1)
    } else {
        ExitCode::from(2)
    }
}
