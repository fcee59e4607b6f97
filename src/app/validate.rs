//! `driveby validate`.

use std::process::ExitCode;

pub fn run(_args: crate::cli::ValidateArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("`driveby validate` is being built")
}
