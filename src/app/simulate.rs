//! `driveby simulate`.

use std::process::ExitCode;

pub fn run(_args: crate::cli::SimulateArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("`driveby simulate` is being built")
}
