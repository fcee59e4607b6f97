//! `driveby plot DIR [--format png|svg|pdf] [--dpi N] [--out OUT]`: every figure of a results
//! folder drawn again from its tables ([`driveby::output::plot`]), the figures `run` writes,
//! as PNG at any resolution or as vector SVG / PDF. Holds the output folder's lock while it
//! writes (a run writing into it at the same time is refused). Prints one line per file.

use std::process::ExitCode;

use driveby::output::folder::RunLock;
use driveby::output::plot::{FigureFormat, plot_folder};

use super::InputError;

pub fn run(args: crate::cli::PlotArgs) -> anyhow::Result<ExitCode> {
    if !args.dir.is_dir() {
        return Err(InputError(format!("{}: not a folder", args.dir.display())).into());
    }
    if !args.dir.join("detectability.parquet").is_file() {
        return Err(InputError(format!(
            "{}: no detectability.parquet (not a results folder of driveby run)",
            args.dir.display()
        ))
        .into());
    }
    let format = match args.format {
        crate::cli::PlotFormat::Png => FigureFormat::Png,
        crate::cli::PlotFormat::Svg => FigureFormat::Svg,
        crate::cli::PlotFormat::Pdf => FigureFormat::Pdf,
    };
    let out = args.out.unwrap_or_else(|| args.dir.clone());
    std::fs::create_dir_all(&out)
        .map_err(|e| InputError(format!("{}: cannot create the folder: {e}", out.display())))?;
    let _lock = RunLock::acquire(&out)?;
    let written = plot_folder(&args.dir, &out, format, args.dpi)?;
    for p in &written {
        eprintln!("wrote {}", p.display());
    }
    Ok(ExitCode::SUCCESS)
}
