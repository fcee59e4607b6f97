//! `driveby run`.

use std::process::ExitCode;

pub fn run(_args: crate::cli::RunArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("`driveby run` is being built")
}
