//! `driveby cwt`: the Mexican-hat CWT of one column of a signal file, written in long form
//! (`scale`, `pseudo_freq_hz`, `sample`, `time_s`, `coefficient`) to Parquet with key–value
//! metadata (`driveby.discretisation`, `driveby.pywt_precision`, `driveby.precision`,
//! `driveby.backend`, …: the keys of `output::meta`).
//!
//! Every argument is checked before anything is computed (the syntax of `--scales`,
//! `--band-hz` and the `--precision` range by their clap value parsers in `cli.rs`); a bad
//! one is an [`InputError`] naming it (exit code 1) and no file is written. Δ comes from `--dt`, else from the file's
//! `time_s` column; `time_s` of the output is `t₀ + n·Δ` with t₀ the file's first time (0
//! without a `time_s` column).
//!
//! No output is written over the input (`--out` naming the `--input` file, after links, is
//! refused) and none holds a non-finite number: a transform that overflows is an error
//! naming its first scale and sample.
//!
//! Precision: `--precision-bits` 32 or 64; by default what the chosen backend computes in
//! (`CwtBackend::precision`: GPU 32, CPU 64). `--backend gpu --precision-bits 64` is an error; `--backend auto
//! --precision-bits 64` runs the CPU.

use std::process::ExitCode;

use anyhow::Context;
use driveby::backend::BackendChoice;
use driveby::output::{Column, Table, meta};
use driveby::signal_file::{Signal, read_signal};
use driveby::wavelet::{CwtPlan, Discretisation, Precision, ScaleSpec, pseudo_frequency_hz};

use super::InputError;
use crate::cli::{BackendArg, CwtArgs, DiscretisationArg};

fn input(msg: impl Into<String>) -> anyhow::Error {
    InputError(msg.into()).into()
}

/// The scale specification and the name of the argument it came from.
fn scale_spec(args: &CwtArgs) -> Result<(ScaleSpec, &'static str), anyhow::Error> {
    if let Some(spec) = &args.scales {
        return Ok((spec.clone(), "--scales"));
    }
    if let Some(list) = &args.scales_list {
        return Ok((ScaleSpec::List(list.clone()), "--scales-list"));
    }
    if let Some((low_hz, high_hz)) = args.band_hz {
        // clap's `requires` makes --scale-count present with --band-hz.
        let count = args
            .scale_count
            .ok_or_else(|| input("--band-hz needs --scale-count K"))?;
        return Ok((
            ScaleSpec::BandHz {
                low_hz,
                high_hz,
                count,
            },
            "--band-hz",
        ));
    }
    Err(input(
        "no scales: give one of --scales A:B[:STEP], --scales-list a,b,c or --band-hz LO:HI \
         with --scale-count K",
    ))
}

pub fn run(args: CwtArgs) -> anyhow::Result<ExitCode> {
    // Arguments first, then the file, then the plan: nothing is computed or written
    // before everything checks out.
    let (spec, spec_arg) = scale_spec(&args)?;
    if let Some(dt) = args.dt
        && !(dt.is_finite() && dt > 0.0)
    {
        return Err(input(format!(
            "--dt {dt}: the sampling period must be positive"
        )));
    }
    let requested_bits = match (args.backend, args.precision_bits) {
        (_, Some(b)) if b != 32 && b != 64 => {
            return Err(input(format!("--precision-bits {b}: use 32 or 64")));
        }
        (BackendArg::Gpu, Some(64)) => {
            return Err(input(
                "--precision-bits 64 with --backend gpu: the GPU computes in 32 bits",
            ));
        }
        (_, b) => b,
    };
    let discretisation = match args.discretisation {
        DiscretisationArg::Sampled => Discretisation::Sampled,
        // The precision's range is checked by its clap value parser (cli.rs).
        DiscretisationArg::Pywt => Discretisation::Pywt {
            precision: args.precision,
        },
    };
    match args.out.extension().and_then(|e| e.to_str()) {
        Some("parquet") | Some("csv") => {}
        _ => {
            return Err(input(format!(
                "--out {}: use a .parquet (or .csv) file",
                args.out.display()
            )));
        }
    }
    if super::same_file(&args.input, &args.out) {
        return Err(input(format!(
            "--out {}: is the input file (--input {}); give another path",
            args.out.display(),
            args.input.display()
        )));
    }

    let Signal {
        values,
        dt_s: file_dt,
        t0_s,
    } = read_signal(&args.input, &args.column).map_err(|e| input(format!("--input: {e}")))?;
    let dt = match (args.dt, file_dt) {
        (Some(dt), _) => dt,
        (None, Some(dt)) => dt,
        (None, None) => {
            return Err(input(format!(
                "--dt: {} has no `time_s` column to infer the sampling period from; give --dt",
                args.input.display()
            )));
        }
    };
    // Refused before the scales are even listed when the transform would exhaust memory.
    let problems =
        driveby::study::limits::check_cwt(values.len() as f64, spec.count(), &args.limits.limits());
    if !problems.is_empty() {
        return Err(input(format!("{spec_arg}: {}", problems.join("\n"))));
    }
    let scales = spec
        .resolve(dt)
        .map_err(|e| input(format!("{spec_arg}: {e}")))?;
    let n = values.len();
    // Validate the scales for this discretisation before any device is opened.
    CwtPlan::try_new(&scales, n, discretisation, Precision::F64)
        .map_err(|e| input(format!("{spec_arg}: {e}")))?;

    // auto + 64 bits is the CPU; otherwise the selection decides, and the precision
    // defaults to what the chosen backend computes in (GPU 32, CPU 64).
    let choice = match (args.backend, requested_bits) {
        (BackendArg::Auto, Some(64)) => BackendChoice::Cpu,
        (arg, _) => arg.into(),
    };
    let selection = driveby::backend::select_backend(choice).context("--backend")?;
    if args.backend == BackendArg::Auto && requested_bits == Some(64) {
        eprintln!("backend: cpu (64-bit precision requested; the GPU computes in 32 bits)");
    } else {
        eprintln!("backend: {}", selection.reason);
    }
    let bits = requested_bits.unwrap_or(selection.backend.precision().bits());
    let precision = if bits == 32 {
        Precision::F32
    } else {
        Precision::F64
    };
    let plan = CwtPlan::try_new(&scales, n, discretisation, precision)
        .map_err(|e| input(format!("{spec_arg}: {e}")))?;
    let backend = selection.backend;

    let s = scales.len();
    let mut coef = vec![0.0; s * n];
    backend
        .transform(&plan, &values, 0..n, &mut coef)
        .context("the transform failed")?;
    // Finite input can still overflow (|x| near f64::MAX); nothing non-finite is written.
    if let Some(k) = coef.iter().position(|c| !c.is_finite()) {
        let (row, sample) = (k / n, k % n);
        let largest = values.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        return Err(input(format!(
            "--input {}: column {}: the coefficient at scale {} (scale row {row}), sample \
             {sample} is {}: the transform overflows (the largest |value| is {largest:e}); \
             scale the signal down; nothing was written",
            args.input.display(),
            args.column,
            scales[row],
            coef[k]
        )));
    }

    let mut scale_col = Vec::with_capacity(s * n);
    let mut freq_col = Vec::with_capacity(s * n);
    let mut sample_col = Vec::with_capacity(s * n);
    let mut time_col = Vec::with_capacity(s * n);
    for &a in &scales {
        let f = pseudo_frequency_hz(a, dt);
        for i in 0..n {
            scale_col.push(a);
            freq_col.push(f);
            sample_col.push(i as i64);
            time_col.push(t0_s + i as f64 * dt);
        }
    }
    let pywt_precision = match discretisation {
        Discretisation::Sampled => "none".to_string(),
        Discretisation::Pywt { precision } => precision.to_string(),
    };
    let table = Table::new()
        .with("scale", Column::F64(scale_col))
        .with("pseudo_freq_hz", Column::F64(freq_col))
        .with("sample", Column::I64(sample_col))
        .with("time_s", Column::F64(time_col))
        .with("coefficient", Column::F64(coef))
        .meta(meta::VERSION, driveby::VERSION)
        .meta(meta::DISCRETISATION, discretisation.name())
        .meta(meta::PYWT_PRECISION, pywt_precision)
        .meta(meta::PRECISION, precision.name())
        .meta(meta::BACKEND, backend.name())
        .meta(meta::BACKEND_DESCRIPTION, backend.description())
        .meta(meta::DT_S, format!("{dt:?}"))
        .meta(meta::INPUT, args.input.display().to_string())
        .meta(meta::COLUMN, args.column.clone());
    table.write(&args.out)?;
    eprintln!(
        "wrote {} ({} scales × {} samples)",
        args.out.display(),
        s,
        n
    );
    Ok(ExitCode::SUCCESS)
}
