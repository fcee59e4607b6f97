//! Command handlers: one file per subcommand. Each turns parsed arguments into library calls
//! and prints the result; no numerics here.

mod cwt;
mod detect;
mod devices;
mod export;
mod launch;
mod modes;
mod plot;
mod run;
mod shard;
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
        Command::Merge(a) => shard::merge(a),
        Command::Status(a) => shard::status(a),
        Command::Slurm(a) => launch::slurm(a),
        Command::K8s(a) => launch::k8s(a),
        Command::Validate(a) => validate::run(a),
        Command::Simulate(a) => simulate::run(a),
        Command::Modes(a) => modes::run(a),
        Command::Cwt(a) => cwt::run(a),
        Command::Detect(a) => detect::run(a),
        Command::Devices => devices::run(),
        Command::Export(a) => export::run(a),
        Command::Plot(a) => plot::run(a),
    }
}

/// Whether `a` and `b` are one file (after symbolic links; hard links too on Unix); false
/// when either does not exist. Outputs are refused when they are one of the inputs.
pub fn same_file(a: &std::path::Path, b: &std::path::Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        match (std::fs::metadata(a), std::fs::metadata(b)) {
            (Ok(x), Ok(y)) => x.dev() == y.dev() && x.ino() == y.ino(),
            _ => false,
        }
    }
    #[cfg(not(unix))]
    {
        match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
            (Ok(x), Ok(y)) => x == y,
            _ => false,
        }
    }
}

/// The message of `err` and of each of its sources, joined by `: `, each said once: a
/// source whose text the message so far already ends with (an error that prints its source
/// itself, `"{path}: {source}"`, and also returns it from `source()`) is not repeated.
pub fn error_message(err: &anyhow::Error) -> String {
    let mut out = String::new();
    for e in err.chain() {
        let text = e.to_string();
        if out.ends_with(&text) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&text);
    }
    out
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

#[cfg(test)]
mod tests {
    use super::*;

    /// An error that prints its source and also returns it (`"{path}: {source}"`).
    #[derive(Debug, thiserror::Error)]
    #[error("out/x: {source}")]
    struct Embeds {
        #[source]
        source: std::io::Error,
    }

    #[test]
    fn r15_each_source_of_an_error_chain_is_printed_once() {
        let io = || std::io::Error::new(std::io::ErrorKind::NotFound, "no such file");
        let err = anyhow::Error::new(Embeds { source: io() }).context("running s.toml");
        assert_eq!(error_message(&err), "running s.toml: out/x: no such file");
        // A source that the message does not print is still said.
        let err = anyhow::Error::new(io()).context("reading s.toml");
        assert_eq!(error_message(&err), "reading s.toml: no such file");
        // anyhow's own `{:#}` says it twice: the reason for error_message.
        let err = anyhow::Error::new(Embeds { source: io() });
        assert_eq!(format!("{err:#}"), "out/x: no such file: no such file");
    }
}
