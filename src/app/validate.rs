//! `driveby validate STUDY`: reads and validates a study file; prints a one-paragraph
//! summary and exits 0, or returns every problem (as [`driveby::study::StudyErrors`], which
//! `main` prints one per line and maps to exit code 1).

use std::process::ExitCode;

use driveby::study;

pub fn run(args: crate::cli::ValidateArgs) -> anyhow::Result<ExitCode> {
    let study = study::load(&args.study)?;
    println!("{}", study.summary());
    Ok(ExitCode::SUCCESS)
}
