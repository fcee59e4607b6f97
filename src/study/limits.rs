//! Resource limits: a study that would run for hours or exhaust memory is refused by
//! `validate` and `run` alike, before any work, with the estimate and the limit. The
//! estimates are deliberately simple (and say `about`):
//!
//! - **time steps**: per clean pass, (approach + train + span + train) / v + free vibration,
//!   over dt; summed over the clean passes of the grid and the scan's template passes
//!   (and, for a variability study, over its (1 + `baseline_passes`) passes per
//!   realisation and null pair);
//! - **memory**: 8 bytes per damage indicator (twice: the tallies and the realisation
//!   rows, 120 bytes each when `[outputs] realisations` is on), the clean passes' records
//!   (10 channels per step) and one difference map per pass (scales × steps), 8 bytes each;
//! - **noise samples**: the baseline of each realisation and null pair is the mean of
//!   `baseline_passes` unit noises of a pass's length: speeds × (realisations + null pairs)
//!   × `baseline_passes` × steps per pass;
//! - **elements**: bridge elements (the banded model grows with them; `modes` is dense).
//!
//! A `[limits]` section raises them explicitly:
//!
//! ```toml
//! [limits]
//! max_time_steps = 1e11   # default 1e9 (a few hours of Newmark stepping on 2 cores)
//! max_memory_gb = 64      # default 16
//! max_elements = 200000   # default 100000
//! max_noise_samples = 1e13 # default 1e11
//! ```

use serde::Deserialize;
use toml::Spanned;

use super::Study;
use super::diag::Diagnostics;
use super::fields::Written;
use super::spec::RawStudy;

/// Default cap on the Newmark time steps of a study (order of hours on 2 cores).
pub const DEFAULT_MAX_TIME_STEPS: f64 = 1e9;
/// Default cap on the estimated memory, GB (10⁹ bytes).
pub const DEFAULT_MAX_MEMORY_GB: f64 = 16.0;
/// Default cap on the bridge elements.
pub const DEFAULT_MAX_ELEMENTS: f64 = 1e5;
/// Default cap on the unit-noise samples drawn for baselines.
pub const DEFAULT_MAX_NOISE_SAMPLES: f64 = 1e11;

/// `[limits]`: explicit raises of the resource limits.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawLimits {
    pub max_time_steps: Option<Spanned<f64>>,
    pub max_memory_gb: Option<Spanned<f64>>,
    pub max_elements: Option<Spanned<f64>>,
    pub max_noise_samples: Option<Spanned<f64>>,
}

/// The estimates of one study (floats: the products overflow integers for absurd inputs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    pub time_steps: f64,
    pub memory_bytes: f64,
    pub elements: f64,
    pub noise_samples: f64,
    /// The share of `memory_bytes` taken by the pass records and maps (the rest is
    /// indicators).
    pub record_bytes: f64,
}

/// The time steps of one clean pass at `speed_mps`.
fn steps_per_pass(study: &Study, speed_mps: f64) -> f64 {
    let m = &study.model;
    let v = &m.vehicle;
    let cars = m.train.cars.max(1) as f64;
    let train = (cars - 1.0) * v.car_length_m() + v.bogie_spacing_m + v.axle_spacing_m;
    let s = &m.simulation;
    let distance = s.approach_m + 2.0 * train + m.span_m();
    (distance / speed_mps + s.free_vibration_s) / s.dt_s
}

/// What running `study` costs, roughly (module docs).
pub fn estimate(study: &Study) -> Estimate {
    let damaged = study.damage_levels.iter().filter(|&&a| a > 0.0).count() as f64;
    let per_speed = 1.0 + study.damage_locations.len() as f64 * damaged;
    // The scan's template bank: one more pass per template and speed (kept only as the
    // bank's rows, one record each).
    let templates = study.scan.map_or(0.0, |b| (b.locations * b.levels) as f64);
    let mut time_steps = 0.0;
    let mut record_steps = 0.0;
    for &v in &study.speeds_mps {
        let n = steps_per_pass(study, v);
        time_steps += (per_speed + templates) * n;
        record_steps += (per_speed + templates) * n;
    }
    let scenarios = study.speeds_mps.len() as f64
        * study.damage_locations.len() as f64
        * study.damage_levels.len() as f64
        * study.noise_levels.len() as f64;
    let realisations = study.realisations as f64;
    let nulls = study.speeds_mps.len() as f64 * study.noise_levels.len() as f64;
    let indicators = scenarios * realisations + nulls * study.null_pairs as f64;
    if study.variability.is_some() {
        // Each realisation and null pair simulates its own baseline and tested passes.
        let slowest = study
            .speeds_mps
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        let passes = (scenarios / study.noise_levels.len().max(1) as f64 * realisations
            + study.null_pairs as f64 * study.speeds_mps.len() as f64)
            * (1.0 + study.baseline_passes as f64);
        time_steps += passes * steps_per_pass(study, slowest);
    }
    let row_bytes = if study.outputs.realisations {
        120.0
    } else {
        0.0
    };
    let record_bytes = record_steps * 8.0 * (10.0 + study.scales.len() as f64);
    let memory_bytes = indicators * (16.0 + row_bytes) + record_bytes;
    let longest = study
        .speeds_mps
        .iter()
        .map(|&v| steps_per_pass(study, v))
        .fold(0.0, f64::max);
    let noise_samples = study.speeds_mps.len() as f64
        * (realisations + study.null_pairs as f64)
        * study.baseline_passes as f64
        * longest;
    Estimate {
        time_steps,
        memory_bytes,
        elements: study.model.bridge.elements as f64,
        noise_samples,
        record_bytes,
    }
}

/// Records a problem for each limit `study` exceeds, located at the field that drives it.
pub(crate) fn check(study: &Study, raw: &RawStudy, written: &Written, d: &mut Diagnostics<'_>) {
    let limits = raw.limits.as_ref().map(|l| l.get_ref());
    let limit = |f: Option<&Spanned<f64>>, default: f64| f.map_or(default, |s| *s.get_ref());
    let max_steps = limit(
        limits.and_then(|l| l.max_time_steps.as_ref()),
        DEFAULT_MAX_TIME_STEPS,
    );
    let max_gb = limit(
        limits.and_then(|l| l.max_memory_gb.as_ref()),
        DEFAULT_MAX_MEMORY_GB,
    );
    let max_elements = limit(
        limits.and_then(|l| l.max_elements.as_ref()),
        DEFAULT_MAX_ELEMENTS,
    );
    let max_noise = limit(
        limits.and_then(|l| l.max_noise_samples.as_ref()),
        DEFAULT_MAX_NOISE_SAMPLES,
    );
    let e = estimate(study);
    let big = |x: f64| {
        if x < 1e3 {
            format!("{x:.3}")
        } else {
            format!("{x:.2e}")
        }
    };
    // The first written of `fields` locates the problem (else the file as a whole).
    let mut report = |fields: &[(&str, Option<std::ops::Range<usize>>)], rule: String| match fields
        .iter()
        .find(|(_, s)| s.is_some())
    {
        Some((f, Some(span))) => {
            let got = d.written(span.clone());
            d.at(span.clone(), f, &rule, got);
        }
        _ => d.whole(fields.first().map_or("", |f| f.0), &rule, "the defaults"),
    };
    let span = |s: &Option<Spanned<i64>>| s.as_ref().map(|s| s.span());
    let speeds = raw
        .speeds_kmh
        .as_ref()
        .or(raw.speeds_mps.as_ref())
        .map(|s| s.span());
    if e.elements > max_elements {
        report(
            &[("bridge.elements", written.span("bridge", "elements"))],
            format!(
                "{:.0} bridge elements exceed the limit of {max_elements:.0} (raise it with \
                 [limits] max_elements)",
                e.elements
            ),
        );
    }
    if e.time_steps > max_steps {
        report(
            &[
                ("simulation.dt_s", written.span("simulation", "dt_s")),
                ("speeds_kmh", speeds.clone()),
                ("baseline_passes", span(&raw.baseline_passes)),
            ],
            format!(
                "the study needs about {:.2e} time steps of the solver (the limit is \
                 {max_steps:.1e}; raise it with [limits] max_time_steps)",
                e.time_steps
            ),
        );
    }
    if e.memory_bytes > max_gb * 1e9 {
        let levels = raw
            .damage
            .as_ref()
            .and_then(|d| d.get_ref().levels.as_ref().map(|l| l.span()));
        let by_records = [
            ("simulation.dt_s", written.span("simulation", "dt_s")),
            ("speeds_kmh", speeds.clone()),
        ];
        let by_indicators = [
            ("realisations", span(&raw.realisations)),
            ("null_pairs", span(&raw.null_pairs)),
            ("damage.levels", levels),
        ];
        let fields: Vec<_> = if e.record_bytes > e.memory_bytes / 2.0 {
            by_records.into_iter().chain(by_indicators).collect()
        } else {
            by_indicators.into_iter().chain(by_records).collect()
        };
        report(
            &fields,
            format!(
                "the study needs about {} GB of memory (the limit is {max_gb} GB; raise it \
                 with [limits] max_memory_gb)",
                big(e.memory_bytes / 1e9)
            ),
        );
    }
    if e.noise_samples > max_noise {
        report(
            &[
                ("baseline_passes", span(&raw.baseline_passes)),
                ("realisations", span(&raw.realisations)),
            ],
            format!(
                "the baselines need about {:.2e} unit-noise samples (the limit is \
                 {max_noise:.1e}; raise it with [limits] max_noise_samples)",
                e.noise_samples
            ),
        );
    }
}
