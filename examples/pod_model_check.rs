//! The Rust half of the MIL-HDBK-1823A cross-check (`tests/check_pod_model.py` is the other):
//! makes a deterministic synthetic data set, fits every `detect::pod_model` model to it, and
//! writes data and fits as JSON for statsmodels / scipy to refit independently.
//!
//! ```text
//! cargo run --release --example pod_model_check -- pod_model_check.json
//! python3 tests/check_pod_model.py pod_model_check.json
//! ```
//!
//! **The data set** (what the engine's `realisations.parquet` will feed later): damage levels
//! a = 0.02, 0.04, …, 0.24 (12 levels) × 25 realisations = 300 rows; a damage indicator
//! DI = exp(1.0 + 1.5·ln a + 0.5·z) with z standard normal from the crate's counter-based
//! stream (seed 1823, `Purpose::DamagedNoise`, realisation 0, slot 0, drawn in row order:
//! level-major); detection DI > τ with τ = 0.08 (hit/miss); for â vs a the DIs at or below
//! the noise floor 0.02 are censored below and those at or above 0.5 censored above, the
//! decision threshold is τ. The true curves: a50 = exp((ln τ − 1)/1.5) = 0.0953, a90 =
//! exp((ln τ − 1 + 1.2816·0.5)/1.5) = 0.1461 (log–log, probit).
use driveby::detect::pod_model::{
    Censoring, HitMissFit, PodModelError, SignalResponseFit, SizeScale, fit_hit_miss_best,
    fit_signal_response,
};
use driveby::noise::stream::{Purpose, slot_stream, standard_normals};
use serde_json::{Value, json};

/// Synthetic-data constants (module docs).
const SEED: u64 = 1823;
const LEVELS: usize = 12;
const REALISATIONS: usize = 25;
const LEVEL_STEP: f64 = 0.02;
const LN_DI_INTERCEPT: f64 = 1.0;
const LN_DI_SLOPE: f64 = 1.5;
const LN_DI_SIGMA: f64 = 0.5;
const THRESHOLD: f64 = 0.08;
const NOISE_FLOOR: f64 = 0.02;
const SATURATION: f64 = 0.5;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args()
        .nth(1)
        .ok_or("usage: pod_model_check OUT.json")?;
    let n = LEVELS * REALISATIONS;
    let mut z = vec![0.0; n];
    standard_normals(&mut slot_stream(SEED, Purpose::DamagedNoise, 0, 0), &mut z);
    let sizes: Vec<f64> = (0..n)
        .map(|i| LEVEL_STEP * (1 + i / REALISATIONS) as f64)
        .collect();
    let di: Vec<f64> = sizes
        .iter()
        .zip(&z)
        .map(|(a, z)| (LN_DI_INTERCEPT + LN_DI_SLOPE * a.ln() + LN_DI_SIGMA * z).exp())
        .collect();
    let hits: Vec<bool> = di.iter().map(|&d| d > THRESHOLD).collect();

    let choice = fit_hit_miss_best(&sizes, &hits)?;
    let fits: Vec<Value> = choice
        .fits
        .iter()
        .map(|(link, scale, fit)| match fit {
            Ok(f) => hit_miss_json(f),
            Err(e) => json!({ "link": link.name(), "scale": scale.name(), "error": e.to_string() }),
        })
        .collect();
    let censoring = Censoring {
        floor: Some(NOISE_FLOOR),
        saturation: Some(SATURATION),
    };
    let signal = fit_signal_response(
        &sizes,
        &di,
        SizeScale::Log,
        SizeScale::Log,
        censoring,
        THRESHOLD,
    )?;
    let out = json!({
        "provenance": format!(
            "examples/pod_model_check.rs (driveby {}): DI = exp({LN_DI_INTERCEPT} + \
             {LN_DI_SLOPE} ln a + {LN_DI_SIGMA} z), z from seed {SEED}; hit = DI > {THRESHOLD}",
            driveby::VERSION
        ),
        "sizes": sizes,
        "di": di,
        "hits": hits,
        "threshold": THRESHOLD,
        "hit_miss": {
            "fits": fits,
            "best": { "link": choice.best.link.name(), "scale": choice.best.scale.name() },
        },
        "signal_response": signal_json(&signal, censoring),
    });
    std::fs::write(&path, serde_json::to_string_pretty(&out)?)?;
    println!(
        "wrote {path}: best hit/miss {}/{} a90 = {:.6}, a90/95 = {:.6}; â vs a a90 = {:.6}, a90/95 = {:.6}",
        choice.best.link.name(),
        choice.best.scale.name(),
        choice.best.a90.unwrap_or(f64::NAN),
        choice.best.a90_95.unwrap_or(f64::NAN),
        signal.a90.unwrap_or(f64::NAN),
        signal.a90_95.unwrap_or(f64::NAN),
    );
    Ok(())
}

fn limitation(l: &Option<PodModelError>) -> Value {
    l.as_ref()
        .map_or(Value::Null, |e| Value::String(e.to_string()))
}

fn hit_miss_json(f: &HitMissFit) -> Value {
    json!({
        "link": f.link.name(),
        "scale": f.scale.name(),
        "intercept": f.intercept,
        "slope": f.slope,
        "covariance": f.covariance,
        "log_likelihood": f.log_likelihood,
        "deviance": f.deviance,
        "iterations": f.iterations,
        "a50": f.a50,
        "a90": f.a90,
        "a90_95": f.a90_95,
        "limitation": limitation(&f.limitation),
    })
}

fn signal_json(f: &SignalResponseFit, c: Censoring) -> Value {
    json!({
        "size_scale": f.size_scale.name(),
        "response_scale": f.response_scale.name(),
        "floor": c.floor,
        "saturation": c.saturation,
        "decision": f.decision,
        "intercept": f.intercept,
        "slope": f.slope,
        "sigma": f.sigma,
        "covariance": f.covariance,
        "log_likelihood": f.log_likelihood,
        "censored_below": f.censored_below,
        "censored_above": f.censored_above,
        "mu": f.mu,
        "sigma_pod": f.sigma_pod,
        "pod_covariance": f.pod_covariance,
        "a50": f.a50,
        "a90": f.a90,
        "a90_95": f.a90_95,
        "limitation": limitation(&f.limitation),
    })
}
