//! `manifest.json`: what ran, on what, from which study, and how long each phase took.
//! Written last, so a folder with a manifest holds a complete dataset (every other file is
//! also written atomically: an interrupted run leaves no partial file that looks complete).

use std::io::Write;
use std::path::{Path, PathBuf};

use super::OutputError;
use super::table::write_atomically;
use crate::study::Study;
use crate::study::results::StudyResults;

/// The manifest as JSON. `files` are the dataset's files (names relative to the folder);
/// `threads` is the size of the worker pool that ran the study.
pub fn manifest_json(
    study: &Study,
    results: &StudyResults,
    files: &[PathBuf],
    threads: usize,
) -> serde_json::Value {
    let t = &results.timings;
    let names: Vec<String> = files
        .iter()
        .filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
        .collect();
    serde_json::json!({
        "engine": "driveby",
        "engine_version": crate::VERSION,
        "study": {
            "name": study.name,
            "path": study.source_path.display().to_string(),
            "sha256": study.sha256(),
            "text": study.source_text,
        },
        "seed": study.seed,
        "backend": {
            "name": results.backend.name,
            "description": results.backend.description,
            "selection_reason": results.backend.reason,
            "precision": results.backend.precision,
        },
        "method": results.method,
        "noise_reference": study.noise_reference.name(),
        "noise_reference_window": study.noise_window.name(),
        "dead_load_sag": study.dead_load_sag,
        "discretisation": study.discretisation.name(),
        "threads": threads,
        "scenarios": results.scenarios.len(),
        "realisations": study.realisations,
        "null_pairs": study.null_pairs,
        "baseline_passes": study
            .variability
            .as_ref()
            .map_or(study.baseline_passes, |v| v.baseline_passes),
        "passes_simulated": results.passes_simulated,
        "resumed_chunks": results.resumed_chunks,
        "timings_s": {
            "simulation": t.simulation_s,
            "noise": t.noise_s,
            "cwt": t.cwt_s,
            "statistics": t.statistics_s,
            "output": t.output_s,
            "total": t.simulation_s + t.noise_s + t.cwt_s + t.statistics_s + t.output_s,
            // Inside cwt and statistics, not added to the total; null without a measure.
            "gpu_kernels": t.device_kernels_s,
        },
        "files": names,
        "warnings": results.warnings,
    })
}

/// Writes `manifest.json` into `dir`, atomically.
///
/// # Errors
/// An I/O failure, naming the file.
pub fn write_manifest(
    dir: &Path,
    study: &Study,
    results: &StudyResults,
    files: &[PathBuf],
    threads: usize,
) -> Result<PathBuf, OutputError> {
    let path = dir.join("manifest.json");
    write_json(&path, &manifest_json(study, results, files, threads))?;
    Ok(path)
}

/// Writes `value` as pretty-printed JSON (and a final newline) to `path`, atomically.
///
/// # Errors
/// An I/O failure, naming the file.
pub fn write_json(path: &Path, value: &serde_json::Value) -> Result<(), OutputError> {
    let text = serde_json::to_string_pretty(value).map_err(|e| OutputError::Format {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    write_atomically(path, |f| {
        f.write_all(text.as_bytes())
            .and_then(|()| f.write_all(b"\n"))
            .map_err(|source| OutputError::Io {
                path: path.to_path_buf(),
                source,
            })
    })
}
