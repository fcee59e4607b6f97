//! `driveby cwt`.

use std::process::ExitCode;

pub fn run(_args: crate::cli::CwtArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("`driveby cwt` is being built")
}
