//! `driveby export DIR --format csv|mat [--out OUT]`: every `*.parquet` in DIR as a flat
//! file for users without a Parquet client ([`driveby::output::export`]). Prints one line
//! per file written.

use std::process::ExitCode;

use driveby::output::export::{ExportFormat, export_dir};

use super::InputError;

pub fn run(args: crate::cli::ExportArgs) -> anyhow::Result<ExitCode> {
    if !args.dir.is_dir() {
        return Err(InputError(format!("{}: not a folder", args.dir.display())).into());
    }
    let format = match args.format {
        crate::cli::ExportFormat::Csv => ExportFormat::Csv,
        crate::cli::ExportFormat::Mat => ExportFormat::Mat,
    };
    let out = args.out.unwrap_or_else(|| args.dir.clone());
    let written = export_dir(&args.dir, &out, format)?;
    if written.is_empty() {
        return Err(InputError(format!("{}: no .parquet files", args.dir.display())).into());
    }
    for p in &written {
        eprintln!("wrote {}", p.display());
    }
    Ok(ExitCode::SUCCESS)
}
