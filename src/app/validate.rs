//! `driveby validate STUDY`: reads and validates a study file; prints a one-paragraph
//! summary and exits 0, or returns every problem (as [`driveby::study::StudyErrors`], which
//! `main` prints one per line and maps to exit code 1). With `--shards N` it also prints the
//! assignment of the study's chunks to N shards (`study::run::shard`).

use std::process::ExitCode;

use driveby::study;

pub fn run(args: crate::cli::ValidateArgs) -> anyhow::Result<ExitCode> {
    let study = study::load(&args.study)?;
    for w in &study.warnings {
        eprintln!("{w}");
    }
    println!("{}", study.summary());
    if let Some(n) = args.shards {
        print!("{}", super::shard::assignment_text(&study, n as usize));
    }
    Ok(ExitCode::SUCCESS)
}
