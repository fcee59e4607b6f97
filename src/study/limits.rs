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
//!   × `baseline_passes` × steps per pass, plus K_baseline + K_test per point of a
//!   `[passes]` sweep (the memory of its tallies too: as many again per point);
//! - **elements**: bridge elements (the banded model grows with them; `modes` is dense).
//!
//! The commands that run one thing check the same limits before any work ([`Limits`],
//! raised by `--max-time-steps`, `--max-memory-gb`, `--max-elements`): `simulate` its pass
//! (steps, 160 bytes per step), `cwt` its transform (80 bytes per scale and sample), `modes`
//! its dense eigenproblem (six n × n matrices of the beam's n = 2·(elements + 1) DOFs).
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
    pass_steps(&study.model, speed_mps)
}

/// The time steps of one pass of `m` at `speed_mps` (module docs).
pub fn pass_steps(m: &crate::model::ModelParams, speed_mps: f64) -> f64 {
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
    let templates = study
        .scan
        .map_or(0.0, |b| (b.locations * b.levels.count()) as f64);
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
    // The pass-count sweep: each point's tallies as the study's own (its realisation rows
    // are not written, which the 16 bytes per indicator below over-count).
    let points = study
        .passes
        .as_ref()
        .map_or(Vec::new(), |p| p.points(study.baseline_passes));
    let indicators =
        (1.0 + points.len() as f64) * (scenarios * realisations + nulls * study.null_pairs as f64);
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
    let sweep_slots: usize = points.iter().map(|p| p.baseline + p.tested).sum();
    let noise_samples = study.speeds_mps.len() as f64
        * (realisations + study.null_pairs as f64)
        * (study.baseline_passes + sweep_slots) as f64
        * longest;
    Estimate {
        time_steps,
        memory_bytes,
        elements: study.model.bridge.elements as f64,
        noise_samples,
        record_bytes,
    }
}

/// The limits of one command-line run (`simulate`, `cwt`, `modes`): a study's defaults,
/// raised by `--max-time-steps`, `--max-memory-gb` and `--max-elements`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    pub max_time_steps: f64,
    pub max_memory_gb: f64,
    pub max_elements: f64,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            max_time_steps: DEFAULT_MAX_TIME_STEPS,
            max_memory_gb: DEFAULT_MAX_MEMORY_GB,
            max_elements: DEFAULT_MAX_ELEMENTS,
        }
    }
}

/// Bytes per time step of a recorded pass: the 10 channels of the record and the time
/// histories `simulate` writes from them (as many again), 8 bytes each.
const PASS_BYTES_PER_STEP: f64 = 8.0 * 20.0;
/// Bytes per (scale, sample) of `cwt`: the coefficient and the four columns written beside
/// it, 8 bytes each, and the Arrow copy made to write them.
const CWT_BYTES_PER_CELL: f64 = 8.0 * 5.0 * 2.0;
/// Dense n × n matrices `modes` holds at once (mass, stiffness, the mass factor, two
/// triangular solves, the symmetric problem).
const MODES_DENSE_MATRICES: f64 = 6.0;

fn elements_problem(model: &crate::model::ModelParams, l: &Limits) -> Option<String> {
    let e = model.bridge.elements as f64;
    (e > l.max_elements).then(|| {
        format!(
            "{e:.0} bridge elements exceed the limit of {:.0} (raise it with --max-elements)",
            l.max_elements
        )
    })
}

fn memory_problem(what: &str, bytes: f64, l: &Limits) -> Option<String> {
    (bytes > l.max_memory_gb * 1e9).then(|| {
        format!(
            "{what} needs about {} GB of memory (the limit is {} GB; raise it with \
             --max-memory-gb)",
            if bytes / 1e9 < 1e3 {
                format!("{:.3}", bytes / 1e9)
            } else {
                format!("{:.2e}", bytes / 1e9)
            },
            l.max_memory_gb
        )
    })
}

/// The problems of simulating one pass of `model` at its speed under `l` (before any work):
/// its time steps, the memory of its record, its elements.
pub fn check_pass(model: &crate::model::ModelParams, l: &Limits) -> Vec<String> {
    let steps = pass_steps(model, model.simulation.speed_mps);
    let what = format!(
        "the pass ({steps:.2e} time steps at {:?} km/h, dt {:?} s)",
        crate::model::mps_to_kmh(model.simulation.speed_mps),
        model.simulation.dt_s
    );
    let mut out: Vec<String> = elements_problem(model, l).into_iter().collect();
    if steps > l.max_time_steps {
        out.push(format!(
            "{what} exceeds the limit of {:.1e} time steps of the solver (raise it with \
             --max-time-steps)",
            l.max_time_steps
        ));
    }
    out.extend(memory_problem(&what, steps * PASS_BYTES_PER_STEP, l));
    out
}

/// The problems of a transform of `samples` samples at `scales` scales under `l`.
pub fn check_cwt(samples: f64, scales: f64, l: &Limits) -> Vec<String> {
    memory_problem(
        &format!("the transform ({scales:.0} scales × {samples:.0} samples)"),
        samples * scales * CWT_BYTES_PER_CELL,
        l,
    )
    .into_iter()
    .collect()
}

/// The problems of the dense eigenproblem of `modes` on `model`'s beam under `l`
/// (`coupled`: the track adds DOFs, so the beam's are a lower bound).
pub fn check_modes(model: &crate::model::ModelParams, coupled: bool, l: &Limits) -> Vec<String> {
    let dofs = 2.0 * (model.bridge.elements as f64 + 1.0);
    let mut out: Vec<String> = elements_problem(model, l).into_iter().collect();
    out.extend(memory_problem(
        &format!(
            "the dense eigenproblem ({}{dofs:.0} DOFs)",
            if coupled { "at least " } else { "" }
        ),
        MODES_DENSE_MATRICES * 8.0 * dofs * dofs,
        l,
    ));
    out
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
