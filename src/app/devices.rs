//! `driveby devices`.

use std::process::ExitCode;

pub fn run() -> anyhow::Result<ExitCode> {
    anyhow::bail!("`driveby devices` is being built")
}
