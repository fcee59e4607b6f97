//! `driveby modes`.

use std::process::ExitCode;

pub fn run(_args: crate::cli::ModesArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("`driveby modes` is being built")
}
