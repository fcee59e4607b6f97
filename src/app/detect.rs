//! `driveby detect`: recorded passes scored against a healthy baseline fleet, with the
//! false-alarm rate calibrated on that fleet (README "Recorded passes").
//!
//! Order of work, so that a bad input writes nothing: the arguments; then every file is read,
//! split into passes and every pass checked and resampled onto the grid (rayon over files:
//! the one level of parallelism); then the fleet's rules (one unit, no pass in both sets, no
//! pass twice, enough baseline passes for the rate). Every problem found is reported at once,
//! one per line, exit code 1. Only then is a backend selected, the passes scored and the
//! output folder written: `detect.parquet`, `null.parquet`, the maps and plots, and
//! `manifest.json` last. The folder is held by one command at a time (`output::folder`),
//! older driveby outputs the new manifest does not list are removed, and an input that is
//! one of the outputs (inside `--out`, after links) is refused.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use rayon::prelude::*;
use sha2::{Digest, Sha256};

use driveby::backend::select_backend;
use driveby::output::detection::{self, TestedRow};
use driveby::output::folder;
use driveby::output::manifest::write_json;
use driveby::output::meta;
use driveby::recording::grid::DEFAULT_STEP_M;
use driveby::recording::pass::{PASS_COLUMN, RecordingColumns, accel_column, resolve_units};
use driveby::recording::resample::min_scale;
use driveby::recording::score::{check_baseline_size, difference_map};
use driveby::recording::{
    AccelUnits, GridPass, NullRule, PositionGrid, RecordingError, ResampleSettings, Track,
    estimate_fleet, resample_pass, score, split_passes,
};
use driveby::signal_file::{ColumnRequest, column_names, read_columns};
use driveby::wavelet::{CwtBackend, CwtPlan, Discretisation, Precision, ScaleSpec};

use super::InputError;
use crate::cli::{DetectArgs, MapsArg, NullArg, UnitsArg};

fn input(msg: impl Into<String>) -> anyhow::Error {
    InputError(msg.into()).into()
}

/// The paper's scales, 10 to 50 samples in steps of 1 (Bowe et al. 2015, §3).
const DEFAULT_SCALES: ScaleSpec = ScaleSpec::Range {
    start: 10.0,
    end: 50.0,
    step: 1.0,
};

/// The default margin, in units of the largest scale: the Mexican hat is below 9 % of its
/// peak beyond 3 scales (|ψ(3)/ψ(0)| = 8e^{−4.5} = 0.089).
const MARGIN_SCALES: f64 = 3.0;

/// Tested passes whose maps are transformed at once (bounds the memory of the maps).
const MAP_BATCH: usize = 64;

/// The arguments, checked and resolved.
struct Settings {
    grid: PositionGrid,
    scales: Vec<f64>,
    resample: ResampleSettings,
    track: TrackArg,
    units: Option<AccelUnits>,
    null: NullRule,
    false_alarm_rate: f64,
}

#[derive(Clone)]
enum TrackArg {
    Column(String),
    Speed(f64),
}

/// Which set a file belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Role {
    Baseline,
    Test,
}

impl Role {
    fn name(self) -> &'static str {
        match self {
            Self::Baseline => "baseline",
            Self::Test => "test",
        }
    }
}

/// One input file, read and resampled.
struct InputFile {
    path: PathBuf,
    role: Role,
    sha256: String,
    bytes: u64,
    accel_column: String,
    units: AccelUnits,
    /// Passes found in the file (those that failed their checks included).
    passes_read: usize,
    passes: Vec<GridPass>,
}

pub fn run(args: DetectArgs) -> anyhow::Result<ExitCode> {
    let started = Instant::now();
    let settings = settings(&args)?;
    let (files, mut problems) = read_all(&args, &settings);
    let all_baseline_read =
        files.iter().filter(|f| f.role == Role::Baseline).count() == args.baseline.len();
    problems.extend(fleet_problems(&files, all_baseline_read, &settings));
    if let Some(study) = &args.calibrate_study {
        if study.extension().and_then(|e| e.to_str()) != Some("toml") {
            problems.push(format!(
                "--calibrate-study: must end in .toml, got {}",
                study.display()
            ));
        }
        let inputs = args.baseline.iter().chain(&args.test);
        if let Some(i) = inputs.into_iter().find(|i| super::same_file(i, study)) {
            problems.push(format!(
                "--calibrate-study: {} is one of the recordings; it would be overwritten",
                i.display()
            ));
        }
    }
    if !problems.is_empty() {
        let count = problems.len();
        let mut text = problems.join("\n");
        if count > 1 {
            text.push_str(&format!("\n({count} problems; nothing was written)"));
        }
        return Err(input(text));
    }
    let read_s = started.elapsed().as_secs_f64();

    let flat = |role: Role| -> Vec<&GridPass> {
        files
            .iter()
            .filter(|f| f.role == role)
            .flat_map(|f| &f.passes)
            .collect()
    };
    let baseline = flat(Role::Baseline);
    let tested = flat(Role::Test);
    let grid = &settings.grid;

    let selection = select_backend(args.backend.into()).context("--backend")?;
    eprintln!("backend: {}", selection.reason);
    let backend = selection.backend;
    // What the backend computes in: the GPU f32, the CPU f64.
    let precision = backend.precision();
    let plan = CwtPlan::try_new(
        &settings.scales,
        grid.len,
        Discretisation::Sampled,
        precision,
    )
    .map_err(|e| input(format!("--scales: {e}")))?;

    let t = Instant::now();
    let concat = |passes: &[&GridPass]| -> Vec<f64> {
        passes
            .iter()
            .flat_map(|p| p.signal.iter().copied())
            .collect()
    };
    let scores = score(
        &plan,
        grid,
        &concat(&baseline),
        &concat(&tested),
        &*backend,
        settings.false_alarm_rate,
        settings.null,
    )
    .context("scoring the tested passes")?;
    let score_s = t.elapsed().as_secs_f64();

    // Outputs.
    let t = Instant::now();
    let out = &args.out;
    let maps_dir = out.join("maps");
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    // One command at a time per folder; an interrupted one's temporaries go (output::folder).
    let _lock = folder::RunLock::acquire(out)?;
    folder::remove_partials(out)?;
    // An older manifest would vouch for a mixture if this run were interrupted.
    folder::remove_file(&out.join("manifest.json"))?;
    let meta = metadata(&settings, &*backend);
    let wanted: Vec<bool> = scores
        .tests
        .iter()
        .map(|s| match args.maps {
            MapsArg::All => true,
            MapsArg::Detected => s.detected,
            MapsArg::None => false,
        })
        .collect();
    let mut written: Vec<String> = Vec::new();
    if wanted.iter().any(|&w| w) {
        std::fs::create_dir_all(&maps_dir)
            .with_context(|| format!("creating {}", maps_dir.display()))?;
    }
    let chosen: Vec<usize> = (0..tested.len()).filter(|&i| wanted[i]).collect();
    for batch in chosen.chunks(MAP_BATCH) {
        let maps = batch
            .iter()
            .map(|&i| {
                difference_map(
                    &plan,
                    grid.window.clone(),
                    &scores.mean_map,
                    &*backend,
                    &tested[i].signal,
                )
            })
            .collect::<Result<Vec<_>, _>>()
            .context("transforming a tested pass for its map")?;
        batch
            .par_iter()
            .zip(&maps)
            .try_for_each(|(&i, map)| -> anyhow::Result<()> {
                let stem = detection::map_stem(i);
                let pass = tested[i];
                let speed = pass.diagnostics.speed_mps;
                detection::map_table(map, &settings.scales, grid, speed, &meta)
                    .write(&maps_dir.join(format!("{stem}.parquet")))?;
                detection::map_png(
                    &maps_dir.join(format!("{stem}.png")),
                    map,
                    &settings.scales,
                    grid,
                    pass,
                    &scores.tests[i],
                )?;
                Ok(())
            })?;
        for &i in batch {
            let stem = detection::map_stem(i);
            written.push(format!("maps/{stem}.parquet"));
            written.push(format!("maps/{stem}.png"));
        }
    }
    let rows: Vec<TestedRow> = tested
        .iter()
        .zip(&scores.tests)
        .zip(&wanted)
        .enumerate()
        .map(|(i, ((pass, score), &w))| TestedRow {
            pass,
            score,
            map_file: w.then(|| format!("maps/{}.parquet", detection::map_stem(i))),
        })
        .collect();
    let baseline_owned: Vec<GridPass> = baseline.iter().map(|p| (*p).clone()).collect();
    detection::detect_table(
        &rows,
        &settings.scales,
        grid,
        scores.threshold,
        settings.false_alarm_rate,
        scores.null.len(),
        &meta,
    )
    .write(&out.join("detect.parquet"))?;
    detection::null_table(&scores.null, &baseline_owned, &meta).write(&out.join("null.parquet"))?;
    let mut files_written = vec!["detect.parquet".to_string(), "null.parquet".to_string()];
    files_written.extend(written);
    let output_s = t.elapsed().as_secs_f64();

    let detections = scores.tests.iter().filter(|s| s.detected).count();
    let baseline_flat = concat(&baseline);
    let speeds: Vec<f64> = baseline.iter().map(|p| p.diagnostics.speed_mps).collect();
    let fleet = estimate_fleet(&baseline_flat, 0..grid.len, &speeds);
    if let Some(path) = &args.calibrate_study {
        let source: Vec<String> = args
            .baseline
            .iter()
            .map(|p| p.display().to_string())
            .collect();
        let text = driveby::study::fleet::fleet_study(&fleet, &source.join(", "));
        driveby::output::table::write_atomically(path, |f| {
            use std::io::Write;
            f.write_all(text.as_bytes())
                .map_err(|source| driveby::output::OutputError::Io {
                    path: path.clone(),
                    source,
                })
        })
        .with_context(|| format!("writing the fleet study {}", path.display()))?;
    }
    let manifest = serde_json::json!({
        "engine": "driveby",
        "engine_version": driveby::VERSION,
        "command": "detect",
        "inputs": files.iter().map(|f| serde_json::json!({
            "path": f.path.display().to_string(),
            "role": f.role.name(),
            "sha256": f.sha256,
            "bytes": f.bytes,
            "acceleration_column": f.accel_column,
            "units": f.units.name(),
            "passes": f.passes.iter().map(|p| p.id.clone()).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
        "settings": settings_json(&args, &settings),
        "backend": {
            "name": backend.name(),
            "description": backend.description(),
            "selection_reason": selection.reason,
            "precision": precision.name(),
        },
        "baseline_passes": baseline.len(),
        "tested_passes": tested.len(),
        "null": {
            "rule": settings.null.name(),
            "size": scores.null.len(),
            "leave_one_out": baseline.len(),
            "leave_two_out": scores.null.len() - baseline.len(),
            "min_baseline_passes": driveby::recording::min_baseline_passes(settings.false_alarm_rate),
            "threshold": scores.threshold,
        },
        "detections": detections,
        "fleet": {
            "scatter_rms_mps2": fleet.scatter_rms_mps2,
            "mean_signal_std_mps2": fleet.mean_signal_std_mps2,
            "noise_level": fleet.noise_level,
            "speed_mean_mps": fleet.speed_mean_mps,
            "speed_std_mps": fleet.speed_std_mps,
            "speed_min_mps": fleet.speed_min_mps,
            "speed_max_mps": fleet.speed_max_mps,
        },
        "timings_s": {
            "read_and_resample": read_s,
            "score": score_s,
            "output": output_s,
        },
        "files": files_written,
        "fleet_study": args.calibrate_study.as_ref().map(|p| p.display().to_string()),
    });
    // Older driveby outputs this run did not write (a bigger fleet's maps) go first.
    let keep: Vec<PathBuf> = files_written.iter().map(|f| out.join(f)).collect();
    folder::remove_stale(out, &keep)?;
    write_json(&out.join("manifest.json"), &manifest)?;
    eprintln!(
        "{} tested passes against {} baseline passes: {detections} detected at a false-alarm \
         rate of {} (threshold {:.4e} from {} null indicators); wrote {}",
        tested.len(),
        baseline.len(),
        settings.false_alarm_rate,
        scores.threshold,
        scores.null.len(),
        out.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// Checks and resolves the arguments (every problem at once).
fn settings(args: &DetectArgs) -> anyhow::Result<Settings> {
    let mut problems = Vec::new();
    let alpha = args.false_alarm_rate;
    if !(alpha > 0.0 && alpha < 1.0) {
        problems.push(format!(
            "--false-alarm-rate: must be in (0, 1), got {alpha}"
        ));
    }
    let track = match (&args.position_column, args.speed_kmh) {
        (Some(c), _) => TrackArg::Column(c.clone()),
        (None, Some(v)) => {
            if !(v.is_finite() && v > 0.0) {
                problems.push(format!("--speed-kmh: must be a finite number > 0, got {v}"));
            }
            // 1 km/h = 1/3.6 m/s (exact by definition).
            TrackArg::Speed(driveby::model::kmh_to_mps(v))
        }
        (None, None) => unreachable!("clap requires --position-column or --speed-kmh"),
    };
    if let Some(g) = args.max_gap_s
        && !(g.is_finite() && g > 0.0)
    {
        problems.push(format!("--max-gap-s: must be a finite number > 0, got {g}"));
    }
    let spec = args.scales.clone().unwrap_or(DEFAULT_SCALES);
    let scales = match spec.resolve(1.0) {
        Ok(s) => s,
        Err(e) => return Err(input(format!("--scales: {e}"))),
    };
    let smallest = scales.iter().copied().fold(f64::INFINITY, f64::min);
    let largest = scales.iter().copied().fold(0.0, f64::max);
    if smallest < min_scale() {
        problems.push(format!(
            "--scales: the smallest scale must be at least {:.3} grid samples (its band, to 1 % \
             of the Mexican hat's spectral peak, must lie in the anti-alias filter's pass band), \
             got {smallest}",
            min_scale()
        ));
    }
    let step = args.grid_step_m.unwrap_or(DEFAULT_STEP_M);
    let margin = args.margin_m.unwrap_or(MARGIN_SCALES * largest * step);
    let grid = PositionGrid::try_new(args.bridge_start_m, args.bridge_end_m, margin, step)
        .map_err(|e| problems.push(e))
        .ok();
    if let Some(g) = &grid
        && let Err(e) = CwtPlan::try_new(&scales, g.len, Discretisation::Sampled, Precision::F64)
    {
        problems.push(format!("--scales: {e}"));
    }
    if args.out.is_file() {
        problems.push(format!(
            "--out: {} is a file; give a folder",
            args.out.display()
        ));
    }
    for (flag, files) in [("--baseline", &args.baseline), ("--test", &args.test)] {
        for f in files {
            if let Some(output) = written_over(f, &args.out) {
                problems.push(format!(
                    "{flag}: {}: is {output}, which this command writes; move it out of --out",
                    f.display()
                ));
            }
            match f.extension().and_then(|e| e.to_str()) {
                Some("csv" | "parquet") => {}
                _ => problems.push(format!(
                    "{flag}: {}: use .csv or .parquet files",
                    f.display()
                )),
            }
        }
    }
    match (grid, problems.is_empty()) {
        (Some(grid), true) => Ok(Settings {
            grid,
            resample: ResampleSettings {
                smallest_scale: smallest,
                max_gap_s: args.max_gap_s,
            },
            scales,
            track,
            units: args.units.map(|u| match u {
                UnitsArg::Mps2 => AccelUnits::Mps2,
                UnitsArg::G => AccelUnits::G,
            }),
            null: match args.null {
                NullArg::Loo => NullRule::LeaveOneOut,
                NullArg::LooPairs => NullRule::WithPairs,
            },
            false_alarm_rate: alpha,
        }),
        _ => Err(input(problems.join("\n"))),
    }
}

/// Reads every file (in parallel) and resamples every pass; returns the files read and every
/// problem found, in input order.
fn read_all(args: &DetectArgs, settings: &Settings) -> (Vec<InputFile>, Vec<String>) {
    let jobs: Vec<(&PathBuf, Role)> = args
        .baseline
        .iter()
        .map(|p| (p, Role::Baseline))
        .chain(args.test.iter().map(|p| (p, Role::Test)))
        .collect();
    let results: Vec<Result<(InputFile, Vec<String>), String>> = jobs
        .par_iter()
        .map(|&(path, role)| read_file(path, role, args, settings))
        .collect();
    let mut files = Vec::new();
    let mut problems = Vec::new();
    for r in results {
        match r {
            Ok((file, pass_problems)) => {
                problems.extend(pass_problems);
                files.push(file);
            }
            Err(e) => problems.push(e),
        }
    }
    (files, problems)
}

/// One file: its columns, its passes, each resampled (the passes that fail are reported).
fn read_file(
    path: &Path,
    role: Role,
    args: &DetectArgs,
    settings: &Settings,
) -> Result<(InputFile, Vec<String>), String> {
    let shown = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| format!("{shown}: {e}"))?;
    let sha256 = Sha256::digest(&bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    let names = column_names(path).map_err(|e| e.to_string())?;
    let position = match &settings.track {
        TrackArg::Column(c) => Some(c.as_str()),
        TrackArg::Speed(_) => None,
    };
    let mut exclude = vec![args.time_column.as_str(), PASS_COLUMN];
    exclude.extend(position);
    let accel = accel_column(&names, args.column.as_deref(), &exclude)
        .map_err(|e| format!("{shown}: {e}"))?;
    let units = resolve_units(&accel, settings.units).map_err(|e| format!("{shown}: {e}"))?;
    let mut requests = vec![
        ColumnRequest::number(&args.time_column),
        ColumnRequest::number(&accel),
        ColumnRequest::label(PASS_COLUMN).optional(),
    ];
    if let Some(c) = position {
        requests.push(ColumnRequest::number(c));
    }
    let mut read = read_columns(path, &requests)
        .map_err(|e| e.to_string())?
        .into_iter();
    let mut next = || read.next().flatten();
    let time_s = next().map(|v| v.into_numbers()).unwrap_or_default();
    let accel_values = next().map(|v| v.into_numbers()).unwrap_or_default();
    let pass_labels = next().map(|v| v.into_labels());
    let track = match &settings.track {
        TrackArg::Column(c) => Track::Column {
            name: c.clone(),
            values: next().map(|v| v.into_numbers()).unwrap_or_default(),
        },
        TrackArg::Speed(v) => Track::Speed { speed_mps: *v },
    };
    let recording = RecordingColumns {
        file: shown.clone(),
        time_column: args.time_column.clone(),
        time_s,
        accel_column: accel.clone(),
        accel: accel_values,
        units,
        track,
        pass_labels,
    };
    let mut passes = Vec::new();
    let mut problems = Vec::new();
    let split = split_passes(recording);
    let passes_read = split.len();
    for pass in split {
        match resample_pass(&pass, &settings.grid, &settings.resample) {
            Ok(p) => passes.push(p),
            Err(e) => problems.push(e.to_string()),
        }
    }
    if passes.is_empty() && problems.is_empty() {
        problems.push(format!("{shown}: holds no samples"));
    }
    Ok((
        InputFile {
            path: path.to_path_buf(),
            role,
            sha256,
            bytes: bytes.len() as u64,
            accel_column: accel,
            units,
            passes_read,
            passes,
        },
        problems,
    ))
}

/// The rules over all passes: one unit, no pass twice (in one set or both), enough baseline
/// passes for the rate and the null rule.
fn fleet_problems(
    files: &[InputFile],
    all_baseline_read: bool,
    settings: &Settings,
) -> Vec<String> {
    let mut problems = Vec::new();
    let mut by_unit: Vec<(AccelUnits, &InputFile)> = Vec::new();
    for f in files {
        if !by_unit.iter().any(|(u, _)| *u == f.units) {
            by_unit.push((f.units, f));
        }
    }
    if by_unit.len() > 1 {
        let listed: Vec<String> = by_unit
            .iter()
            .map(|(u, f)| {
                format!(
                    "{} (column `{}`) is in {}",
                    f.path.display(),
                    f.accel_column,
                    u.symbol()
                )
            })
            .collect();
        problems.push(
            RecordingError::Fleet(format!(
                "mixed units: {}; every pass must be recorded the same way (same sensor, same \
                 units), so convert the files to one unit first",
                listed.join(", ")
            ))
            .to_string(),
        );
    }
    // The same recording twice: the same file content and pass label.
    let mut seen: HashMap<(&str, Option<&str>), (&str, Role)> = HashMap::new();
    for f in files {
        for p in &f.passes {
            let key = (f.sha256.as_str(), p.label.as_deref());
            match seen.get(&key) {
                Some(&(first, role)) => problems.push(
                    RecordingError::Fleet(format!(
                        "{} ({}) is the same recording as {first} ({}): a pass may be used once, \
                         and never both as baseline and as test",
                        p.id,
                        f.role.name(),
                        role.name()
                    ))
                    .to_string(),
                ),
                None => {
                    seen.insert(key, (p.id.as_str(), f.role));
                }
            }
        }
    }
    // Passes read, resampled or not, count for the size rule; it is checked only when every
    // baseline file could be read (else the count would mislead).
    if all_baseline_read {
        let baseline = files
            .iter()
            .filter(|f| f.role == Role::Baseline)
            .map(|f| f.passes_read)
            .sum::<usize>();
        if let Err(e) = check_baseline_size(baseline, settings.false_alarm_rate) {
            problems.push(e.to_string());
        }
        if let Err(e) = driveby::recording::null::check_rule(baseline, settings.null) {
            problems.push(e);
        }
    }
    problems
}

/// The Parquet key–value metadata of every file written.
fn metadata(settings: &Settings, backend: &dyn CwtBackend) -> Vec<(String, String)> {
    let g = &settings.grid;
    let scales: Vec<String> = settings.scales.iter().map(|s| format!("{s:?}")).collect();
    [
        (meta::VERSION, driveby::VERSION.to_string()),
        (meta::MODE, "detect".to_string()),
        (meta::BACKEND, backend.name().to_string()),
        (meta::BACKEND_DESCRIPTION, backend.description()),
        (meta::PRECISION, backend.precision().name().to_string()),
        (
            meta::DISCRETISATION,
            Discretisation::Sampled.name().to_string(),
        ),
        (meta::SCALES, scales.join(",")),
        (meta::GRID_STEP_M, format!("{:?}", g.step_m)),
        (meta::BRIDGE_START_M, format!("{:?}", g.bridge_start_m)),
        (meta::BRIDGE_END_M, format!("{:?}", g.bridge_end_m)),
        (meta::MARGIN_M, format!("{:?}", g.margin_m)),
        (
            meta::FALSE_ALARM_RATE,
            format!("{:?}", settings.false_alarm_rate),
        ),
        (meta::NULL, settings.null.name().to_string()),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect()
}

/// The resolved settings as the manifest records them.
fn settings_json(args: &DetectArgs, s: &Settings) -> serde_json::Value {
    let g = &s.grid;
    serde_json::json!({
        "column": args.column,
        "units": s.units.map(|u| u.name()),
        "time_column": args.time_column,
        "position_column": args.position_column,
        "speed_kmh": args.speed_kmh,
        "bridge_start_m": g.bridge_start_m,
        "bridge_end_m": g.bridge_end_m,
        "margin_m": g.margin_m,
        "grid_step_m": g.step_m,
        "grid_samples": g.len,
        "grid_start_m": g.start_m(),
        "window": [g.window.start, g.window.end],
        "window_samples": g.window.len(),
        "scales": s.scales,
        "discretisation": "sampled",
        "false_alarm_rate": s.false_alarm_rate,
        "max_gap_s": s.resample.max_gap_s,
        "null": s.null.name(),
        "maps": format!("{:?}", args.maps).to_lowercase(),
        "resampling": "positions: least-squares quadratic x(t) over the grid's extent; a uniform \
            time base at the median step (linear interpolation across shorter gaps); when the \
            recording is denser than the grid, a zero-phase Blackman-windowed-sinc low-pass \
            (cut-off 0.8 x the grid's Nyquist frequency at the pass's lowest speed, stop band from \
            that Nyquist frequency, -74 dB); band-limited interpolation (Blackman-windowed sinc, \
            16 samples) at the times the fit puts the sensor at each grid position",
    })
}

/// The output of `driveby detect` into `out` that `input` is, if it is one: a driveby output
/// name inside `out` (after links), or the same file as one of the fixed outputs.
fn written_over(input: &Path, out: &Path) -> Option<String> {
    if let (Ok(i), Ok(o)) = (input.canonicalize(), out.canonicalize())
        && let Ok(rel) = i.strip_prefix(&o)
    {
        let rel = rel.to_string_lossy().replace('\\', "/");
        if folder::is_driveby_output(&rel) {
            return Some(o.join(rel).display().to_string());
        }
    }
    ["detect.parquet", "null.parquet", "manifest.json"]
        .iter()
        .map(|n| out.join(n))
        .find(|p| super::same_file(input, p))
        .map(|p| p.display().to_string())
}
