//! The study dataset: [`crate::study::results::StudyResults`] as Parquet tables, each with
//! the same key–value metadata (study text and hash, seed, engine version, backend, noise
//! reference), written atomically into one folder that pyarrow, Polars and DuckDB open as is.
//!
//! Files:
//! - `detectability.parquet`: a row per scenario ([`detectability_table`]);
//! - `summary.parquet`: a row per (noise level, speed, location): `d90`, `d90_95` with their
//!   `*_status` (`interpolated`, `below_grid`, `above_grid`) and bracketing levels; NULL
//!   where censored ([`summary_table`]);
//! - `realisations.parquet` (optional): DI, argmax, hit, detection per realisation, with
//!   its scenario's keys;
//! - `signals.parquet` (optional): the clean front-bogie signals, long form;
//! - `scalograms.parquet`: the chosen difference maps, long form;
//! - `roc.parquet`, `pod_model.parquet`, and the bound and scan columns of the tables
//!   above: [`super::bounds`] (issue 12).
//!
//! Every table starts with a `study` column (the study's name), so a glob over several
//! results folders needs no file names; damaged elements come as a list (`damage_elements`)
//! and a flat label (`damage_label`, `22-23`). "Not applicable" is NULL, never NaN or −1
//! (a healthy row has no localisation; a noise-free map no realisation). Grid values are
//! written as the study wrote them: fractions rounded to 1e-12 (`0.9 %` is `0.009`, not
//! `0.009000000000000001`), km/h and positions to 1e-9 (no `1.78e-15 m`). Each field's
//! unit is in its metadata ([`super::units`]).

use rayon::prelude::*;
use std::path::{Path, PathBuf};

use super::table::{Column, Table};
use super::{OutputError, meta};
use crate::detect::GridCrossing;
use crate::model::mps_to_kmh;
use crate::study::Study;
use crate::study::results::{PassFactors, StudyResults, SummaryRow};
use crate::wavelet::pseudo_frequency_hz;

/// The longest study text every file of the dataset carries itself, bytes **(choice)**:
/// 64 KiB, 17 times the paper's study written out with its comments (3.7 kB). A longer one is
/// kept once, in `manifest.json`, and the tables' `driveby.study` names it there
/// ([`study_text_or_reference`]).
pub const STUDY_TEXT_INLINE_MAX: usize = 64 << 10;

/// `driveby.study` of the dataset's tables: the study's text, or when it is longer than
/// [`STUDY_TEXT_INLINE_MAX`] where to find it (`see manifest.json: study.text (N bytes,
/// SHA-256 …)`; not TOML, so nothing mistakes it for a study).
pub fn study_text_or_reference(study: &Study) -> String {
    if study.source_text.len() <= STUDY_TEXT_INLINE_MAX {
        study.source_text.clone()
    } else {
        format!(
            "see manifest.json: study.text ({} bytes, SHA-256 {})",
            study.source_text.len(),
            study.sha256()
        )
    }
}

/// The key–value metadata every file of the dataset carries.
pub fn metadata(study: &Study, results: &StudyResults) -> Vec<(String, String)> {
    let b = &results.backend;
    [
        (meta::VERSION, crate::VERSION.to_string()),
        (meta::STUDY_NAME, study.name.clone()),
        (meta::STUDY, study_text_or_reference(study)),
        (meta::STUDY_SHA256, study.sha256()),
        (meta::SEED, study.seed.to_string()),
        (meta::BACKEND, b.name.clone()),
        (meta::BACKEND_DESCRIPTION, b.description.clone()),
        (meta::PRECISION, b.precision.clone()),
        (meta::METHOD, results.method.clone()),
        (meta::NOISE_REFERENCE, study.noise_reference.name().into()),
        (
            meta::NOISE_REFERENCE_WINDOW,
            noise_window_name(study).into(),
        ),
        (meta::DEAD_LOAD_SAG, study.dead_load_sag.to_string()),
        (meta::DISCRETISATION, study.discretisation.name().into()),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect()
}

fn with_meta(mut t: Table, meta: &[(String, String)]) -> Table {
    t.metadata = meta.to_vec();
    t
}

fn elements(v: &[usize]) -> Vec<i64> {
    v.iter().map(|&e| e as i64).collect()
}

/// The flat label of a set of elements: runs of consecutive numbers as `a-b`, joined by
/// `+` (`[22, 23]` → `22-23`, `[22, 23, 50]` → `22-23+50`).
pub fn damage_label(elements: &[usize]) -> String {
    let mut v = elements.to_vec();
    v.sort_unstable();
    v.dedup();
    let mut runs: Vec<String> = Vec::new();
    let mut i = 0;
    while i < v.len() {
        let mut j = i;
        while j + 1 < v.len() && v[j + 1] == v[j] + 1 {
            j += 1;
        }
        runs.push(if i == j {
            v[i].to_string()
        } else {
            format!("{}-{}", v[i], v[j])
        });
        i = j + 1;
    }
    runs.join("+")
}

/// A fraction as the study wrote it: rounded to 1e-12 (levels given in per cent are divided
/// by 100, which leaves `0.009000000000000001` for `0.9`).
pub(super) fn fraction(v: f64) -> f64 {
    round_to(v, 1e12)
}

/// A speed in km/h or a position in m rounded to 1e-9 (a km/h → m/s → km/h round trip, or
/// a position that is 0 up to rounding, `1.78e-15`).
pub(super) fn nano(v: f64) -> f64 {
    round_to(v, 1e9)
}

fn round_to(v: f64, per_unit: f64) -> f64 {
    if v.is_finite() && (v * per_unit).abs() < 9e15 {
        // +0.0 turns a rounded −0 into 0.
        (v * per_unit).round() / per_unit + 0.0
    } else {
        v
    }
}

/// NaN (what the engine computes for "not applicable") as NULL.
pub(super) fn opt(v: f64) -> Option<f64> {
    (!v.is_nan()).then_some(v)
}

pub(super) fn study_column(study: &Study, n: usize) -> Column {
    Column::Str(vec![study.name.clone(); n])
}

/// `detectability.parquet`: one row per scenario.
pub fn detectability_table(study: &Study, results: &StudyResults) -> Table {
    let rows = &results.scenarios;
    let f = |g: fn(&crate::study::results::ScenarioRow) -> f64| {
        Column::F64(rows.iter().map(g).collect())
    };
    let i = |g: fn(&crate::study::results::ScenarioRow) -> usize| {
        Column::I64(rows.iter().map(|r| g(r) as i64).collect())
    };
    let o = |g: fn(&crate::study::results::ScenarioRow) -> f64| {
        Column::OptF64(rows.iter().map(|r| opt(g(r))).collect())
    };
    let n = rows.len();
    let t = Table::new()
        .with("study", study_column(study, n))
        .with("scenario", i(|r| r.scenario))
        .with(
            "variability",
            Column::Str(
                rows.iter()
                    .map(|r| results.configurations[r.configuration].clone())
                    .collect(),
            ),
        )
        .with("speed_index", i(|r| r.speed_index))
        .with("speed_mps", f(|r| r.speed_mps))
        .with("speed_kmh", f(|r| nano(mps_to_kmh(r.speed_mps))))
        .with("location_index", i(|r| r.location_index))
        .with(
            "damage_elements",
            Column::ListI64(rows.iter().map(|r| elements(&r.damage_elements)).collect()),
        )
        .with(
            "damage_label",
            Column::Str(
                rows.iter()
                    .map(|r| damage_label(&r.damage_elements))
                    .collect(),
            ),
        )
        .with("damage_x_m", f(|r| nano(r.damage_x_m)))
        .with("damage_level", f(|r| fraction(r.damage_level)))
        .with("noise_index", i(|r| r.noise_index))
        .with("noise_level", f(|r| fraction(r.noise_level)))
        .with(
            "noise_reference",
            Column::Str(vec![study.noise_reference.name().to_string(); n]),
        )
        .with(
            "noise_reference_window",
            Column::Str(vec![noise_window_name(study).to_string(); n]),
        )
        .with("realisations", i(|r| r.realisations))
        .with("null_pairs", Column::I64(vec![study.null_pairs as i64; n]))
        .with(
            "baseline_passes",
            Column::I64(vec![study.baseline_passes as i64; n]),
        )
        .with(
            "false_alarm_rate",
            Column::F64(vec![study.false_alarm_rate; n]),
        )
        .with("threshold", f(|r| r.threshold))
        .with("detections", i(|r| r.detections))
        .with("pod", f(|r| r.pod))
        .with("pod_ci_low", f(|r| r.pod_ci_low))
        .with("pod_ci_high", f(|r| r.pod_ci_high))
        .with("di_mean", f(|r| r.di_mean))
        .with("di_std", o(|r| r.di_std))
        .with("di_p05", f(|r| r.di_p05))
        .with("di_p50", f(|r| r.di_p50))
        .with("di_p95", f(|r| r.di_p95))
        .with("di_min", f(|r| r.di_min))
        .with("di_max", f(|r| r.di_max))
        .with("di_noise_free", f(|r| r.di_noise_free))
        .with("noise_free_x_m", o(|r| r.noise_free_x_m))
        .with("noise_free_scale", o(|r| r.noise_free_scale))
        .with(
            "localisation_tolerance_m",
            Column::F64(vec![study.localisation_tolerance_m; n]),
        )
        .with("loc_hit_rate", o(|r| r.loc_hit_rate))
        .with("loc_error_mean_m", o(|r| r.loc_error_mean_m))
        .with("method", Column::Str(vec![results.method.clone(); n]))
        .with(
            "backend",
            Column::Str(vec![results.backend.name.clone(); n]),
        );
    let t = super::bounds::scenario_columns(t, results);
    with_meta(t, &metadata(study, results))
}

/// The samples the noise reference's statistic is taken over: `record` or `bridge`, `none`
/// for the references that take none (`absolute`, `pointwise`).
fn noise_window_name(study: &Study) -> &'static str {
    if study.noise_reference.uses_window() {
        study.noise_window.name()
    } else {
        "none"
    }
}

/// `summary.parquet`: one row per (noise level, speed, location).
pub fn summary_table(study: &Study, results: &StudyResults) -> Table {
    let rows = &results.summary;
    let n = rows.len();
    let crossing = |t: Table, name: &str, g: fn(&SummaryRow) -> &GridCrossing| {
        t.with(
            name,
            Column::OptF64(rows.iter().map(|r| g(r).value).collect()),
        )
        .with(
            &format!("{name}_status"),
            Column::Str(
                rows.iter()
                    .map(|r| g(r).status.name().to_string())
                    .collect(),
            ),
        )
        .with(
            &format!("{name}_lower_level"),
            Column::OptF64(
                rows.iter()
                    .map(|r| g(r).lower_level.map(fraction))
                    .collect(),
            ),
        )
        .with(
            &format!("{name}_upper_level"),
            Column::OptF64(
                rows.iter()
                    .map(|r| g(r).upper_level.map(fraction))
                    .collect(),
            ),
        )
    };
    let t = Table::new()
        .with("study", study_column(study, n))
        .with(
            "variability",
            Column::Str(
                rows.iter()
                    .map(|r| results.configurations[r.configuration].clone())
                    .collect(),
            ),
        )
        .with(
            "noise_index",
            Column::I64(rows.iter().map(|r| r.noise_index as i64).collect()),
        )
        .with(
            "noise_level",
            Column::F64(rows.iter().map(|r| fraction(r.noise_level)).collect()),
        )
        .with(
            "noise_reference",
            Column::Str(vec![study.noise_reference.name().to_string(); n]),
        )
        .with(
            "noise_reference_window",
            Column::Str(vec![noise_window_name(study).to_string(); n]),
        )
        .with(
            "speed_index",
            Column::I64(rows.iter().map(|r| r.speed_index as i64).collect()),
        )
        .with(
            "speed_kmh",
            Column::F64(rows.iter().map(|r| nano(mps_to_kmh(r.speed_mps))).collect()),
        )
        .with(
            "location_index",
            Column::I64(rows.iter().map(|r| r.location_index as i64).collect()),
        )
        .with(
            "damage_elements",
            Column::ListI64(rows.iter().map(|r| elements(&r.damage_elements)).collect()),
        )
        .with(
            "damage_label",
            Column::Str(
                rows.iter()
                    .map(|r| damage_label(&r.damage_elements))
                    .collect(),
            ),
        )
        .with(
            "damage_x_m",
            Column::F64(rows.iter().map(|r| nano(r.damage_x_m)).collect()),
        )
        .with(
            "false_alarm_rate",
            Column::F64(vec![study.false_alarm_rate; n]),
        )
        .with(
            "threshold",
            Column::F64(rows.iter().map(|r| r.threshold).collect()),
        );
    let t = crossing(t, "d90", |r| &r.d90);
    let t = crossing(t, "d90_95", |r| &r.d90_95).with(
        "backend",
        Column::Str(vec![results.backend.name.clone(); n]),
    );
    let t = super::bounds::summary_columns(t, rows);
    with_meta(t, &metadata(study, results))
}

/// The `study` column and the keys of scenario `scenarios[i]` for row i (scenario,
/// variability, speed, location, damage, noise level), so no analysis starts with a join.
pub(super) fn scenario_keys(
    t: Table,
    study: &Study,
    results: &StudyResults,
    scenarios: &[usize],
) -> Table {
    let by_index: std::collections::HashMap<usize, &crate::study::results::ScenarioRow> =
        results.scenarios.iter().map(|s| (s.scenario, s)).collect();
    let keys: Vec<_> = scenarios.iter().map(|s| by_index[s]).collect();
    t.with("study", study_column(study, scenarios.len()))
        .with(
            "scenario",
            Column::I64(scenarios.iter().map(|&s| s as i64).collect()),
        )
        .with(
            "variability",
            Column::Str(
                keys.iter()
                    .map(|s| results.configurations[s.configuration].clone())
                    .collect(),
            ),
        )
        .with(
            "speed_kmh",
            Column::F64(keys.iter().map(|s| nano(mps_to_kmh(s.speed_mps))).collect()),
        )
        .with(
            "location_index",
            Column::I64(keys.iter().map(|s| s.location_index as i64).collect()),
        )
        .with(
            "damage_label",
            Column::Str(
                keys.iter()
                    .map(|s| damage_label(&s.damage_elements))
                    .collect(),
            ),
        )
        .with(
            "damage_x_m",
            Column::F64(keys.iter().map(|s| nano(s.damage_x_m)).collect()),
        )
        .with(
            "damage_level",
            Column::F64(keys.iter().map(|s| fraction(s.damage_level)).collect()),
        )
        .with(
            "noise_level",
            Column::F64(keys.iter().map(|s| fraction(s.noise_level)).collect()),
        )
}

/// The keys of a row grouped by (noise level, speed, damage location), as
/// [`group_key_columns`] writes them.
pub(super) struct GroupKey<'a> {
    pub noise_index: usize,
    pub noise_level: f64,
    pub speed_index: usize,
    pub speed_mps: f64,
    pub location_index: usize,
    pub damage_elements: &'a [usize],
}

/// The [`GroupKey`] of a row type with the six fields of the same names (a POD-model row, a
/// pass-count-sweep summary row).
macro_rules! group_key_of {
    ($r:expr) => {
        $crate::output::results::GroupKey {
            noise_index: $r.noise_index,
            noise_level: $r.noise_level,
            speed_index: $r.speed_index,
            speed_mps: $r.speed_mps,
            location_index: $r.location_index,
            damage_elements: &$r.damage_elements,
        }
    };
}
pub(super) use group_key_of;

/// `noise_index`, `noise_level`, `speed_index`, `speed_kmh`, `location_index` and
/// `damage_label` of each row's [`GroupKey`], in that order, after `t`'s columns.
pub(super) fn group_key_columns<R>(
    t: Table,
    rows: &[R],
    key: impl for<'r> Fn(&'r R) -> GroupKey<'r>,
) -> Table {
    let keys: Vec<GroupKey<'_>> = rows.iter().map(key).collect();
    let i = |g: fn(&GroupKey<'_>) -> usize| Column::I64(keys.iter().map(|k| g(k) as i64).collect());
    t.with("noise_index", i(|k| k.noise_index))
        .with(
            "noise_level",
            Column::F64(keys.iter().map(|k| fraction(k.noise_level)).collect()),
        )
        .with("speed_index", i(|k| k.speed_index))
        .with(
            "speed_kmh",
            Column::F64(keys.iter().map(|k| nano(mps_to_kmh(k.speed_mps))).collect()),
        )
        .with("location_index", i(|k| k.location_index))
        .with(
            "damage_label",
            Column::Str(
                keys.iter()
                    .map(|k| damage_label(k.damage_elements))
                    .collect(),
            ),
        )
}

/// `realisations.parquet`: one row per (scenario, realisation).
pub fn realisations_table(study: &Study, results: &StudyResults) -> Table {
    let rows = &results.realisations;
    // The scenario's keys beside each realisation, so no analysis starts with a join.
    let scenarios: Vec<usize> = rows.iter().map(|r| r.scenario).collect();
    let t = scenario_keys(Table::new(), study, results, &scenarios)
        .with(
            "realisation",
            Column::I64(rows.iter().map(|r| r.realisation as i64).collect()),
        )
        .with("di", Column::F64(rows.iter().map(|r| r.di).collect()))
        .with(
            "scale_index",
            Column::I64(rows.iter().map(|r| r.scale_index as i64).collect()),
        )
        .with("scale", Column::F64(rows.iter().map(|r| r.scale).collect()))
        .with(
            "pseudo_freq_hz",
            Column::F64(
                rows.iter()
                    .map(|r| pseudo_frequency_hz(r.scale, study.model.simulation.dt_s))
                    .collect(),
            ),
        )
        .with(
            "sample",
            Column::I64(rows.iter().map(|r| r.sample as i64).collect()),
        )
        .with(
            "time_s",
            Column::F64(rows.iter().map(|r| r.time_s).collect()),
        )
        .with(
            "x_hat_m",
            Column::F64(rows.iter().map(|r| nano(r.x_hat_m)).collect()),
        )
        .with("hit", Column::Bool(rows.iter().map(|r| r.hit).collect()))
        .with(
            "detected",
            Column::Bool(rows.iter().map(|r| r.detected).collect()),
        );
    let t = super::bounds::realisation_columns(t, rows);
    // A variability study: the tested pass's drawn factors beside each realisation.
    let t = if rows.iter().any(|r| r.tested.is_some()) {
        let f = |g: fn(&PassFactors) -> f64| {
            Column::OptF64(
                rows.iter()
                    .map(|r| r.tested.as_ref().and_then(|p| opt(g(p))))
                    .collect(),
            )
        };
        factor_columns(t, &f, "tested_")
    } else {
        t
    };
    with_meta(t, &metadata(study, results))
}

/// The columns of a pass's factors, each named `prefix` + the factor's name.
fn factor_columns(t: Table, f: &dyn Fn(fn(&PassFactors) -> f64) -> Column, prefix: &str) -> Table {
    t.with(
        &format!("{prefix}speed_kmh"),
        f(|p| mps_to_kmh(p.speed_mps)),
    )
    .with(&format!("{prefix}payload_kg"), f(|p| p.payload_kg))
    .with(
        &format!("{prefix}primary_stiffness_factor"),
        f(|p| p.primary_stiffness_factor),
    )
    .with(
        &format!("{prefix}secondary_stiffness_factor"),
        f(|p| p.secondary_stiffness_factor),
    )
    .with(
        &format!("{prefix}primary_damping_factor"),
        f(|p| p.primary_damping_factor),
    )
    .with(
        &format!("{prefix}secondary_damping_factor"),
        f(|p| p.secondary_damping_factor),
    )
    .with(&format!("{prefix}temperature_c"), f(|p| p.temperature_c))
    .with(&format!("{prefix}profile_rms_m"), f(|p| p.profile_rms_m))
}

/// `passes.parquet` (variability studies with `realisations.parquet`): every simulated pass
/// with its drawn factors.
pub fn passes_table(study: &Study, results: &StudyResults) -> Table {
    let rows = &results.passes;
    let t = Table::new()
        .with(
            "variability",
            Column::Str(
                rows.iter()
                    .map(|r| results.configurations[r.configuration].clone())
                    .collect(),
            ),
        )
        .with(
            "realisation",
            Column::I64(rows.iter().map(|r| r.realisation as i64).collect()),
        )
        .with("null", Column::Bool(rows.iter().map(|r| r.null).collect()))
        .with(
            "role",
            Column::Str(rows.iter().map(|r| r.role.to_string()).collect()),
        )
        .with(
            "index",
            Column::I64(rows.iter().map(|r| r.index as i64).collect()),
        );
    let f = |g: fn(&PassFactors) -> f64| {
        Column::OptF64(rows.iter().map(|r| opt(g(&r.factors))).collect())
    };
    let t = Table::new()
        .with("study", study_column(study, rows.len()))
        .append(t);
    with_meta(factor_columns(t, &f, ""), &metadata(study, results))
}

/// `signals.parquet`: the clean passes, long form (one row per pass and sample).
pub fn signals_table(study: &Study, results: &StudyResults) -> Table {
    let (mut pass, mut speed, mut loc, mut level) = (vec![], vec![], vec![], vec![]);
    let (mut sample, mut time, mut x, mut acc, mut on) = (vec![], vec![], vec![], vec![], vec![]);
    for s in &results.signals {
        for k in 0..s.time_s.len() {
            pass.push(s.pass as i64);
            speed.push(nano(mps_to_kmh(s.speed_mps)));
            loc.push(s.location_index.map(|l| l as i64));
            level.push(fraction(s.damage_level));
            sample.push(k as i64);
            time.push(s.time_s[k]);
            x.push(nano(s.bogie_x_m[k]));
            acc.push(s.acc_mps2[k]);
            on.push(s.window.contains(&k));
        }
    }
    let t = Table::new()
        .with("study", study_column(study, pass.len()))
        .with("pass", Column::I64(pass))
        .with("speed_kmh", Column::F64(speed))
        .with("location_index", Column::OptI64(loc))
        .with("damage_level", Column::F64(level))
        .with("sample", Column::I64(sample))
        .with("time_s", Column::F64(time))
        .with("front_bogie_x_m", Column::F64(x))
        .with("front_bogie_acc_mps2", Column::F64(acc))
        .with("in_window", Column::Bool(on));
    with_meta(t, &metadata(study, results))
}

/// `scalograms.parquet`: the chosen difference maps, long form.
pub fn scalograms_table(study: &Study, results: &StudyResults) -> Table {
    let mut c: [Vec<f64>; 8] = Default::default();
    let (mut loc, mut real, mut scale_index, mut sample) = (vec![], vec![], vec![], vec![]);
    let mut label = vec![];
    for m in &results.maps {
        let w = m.window.len();
        for (si, &s) in m.scales.iter().enumerate() {
            for j in 0..w {
                c[0].push(nano(mps_to_kmh(m.speed_mps)));
                c[1].push(fraction(m.damage_level));
                c[2].push(fraction(m.noise_level));
                c[3].push(s);
                c[4].push(pseudo_frequency_hz(s, m.dt_s));
                c[5].push(m.time_s[j]);
                c[6].push(nano(m.bogie_x_m[j]));
                c[7].push(m.values[si * w + j]);
                loc.push(m.location_index as i64);
                real.push(m.realisation.map(|r| r as i64));
                label.push(damage_label(&m.damage_elements));
                scale_index.push(si as i64);
                sample.push((m.window.start + j) as i64);
            }
        }
    }
    let [speed, level, noise, scale, freq, time, x, diff] = c;
    let t = Table::new()
        .with("study", study_column(study, loc.len()))
        .with("speed_kmh", Column::F64(speed))
        .with("location_index", Column::I64(loc))
        .with("damage_label", Column::Str(label))
        .with("damage_level", Column::F64(level))
        .with("noise_level", Column::F64(noise))
        .with("realisation", Column::OptI64(real))
        .with("scale_index", Column::I64(scale_index))
        .with("scale", Column::F64(scale))
        .with("pseudo_freq_hz", Column::F64(freq))
        .with("sample", Column::I64(sample))
        .with("time_s", Column::F64(time))
        .with("bogie_x_m", Column::F64(x))
        .with("coefficient_diff", Column::F64(diff));
    with_meta(t, &metadata(study, results))
}

/// Every table of the dataset, each built by its own job, the jobs in parallel (the larger
/// tables' string columns dominate), in the order they are written and listed (file stems).
/// They are all in memory at once: where it matters (`realisations`, one row per
/// realisation and scenario) that one table is most of their sum anyway.
fn build_tables(study: &Study, results: &StudyResults) -> Vec<(&'static str, Table)> {
    type Job<'a> = (&'static str, Box<dyn Fn() -> Table + Send + Sync + 'a>);
    let meta = metadata(study, results);
    let meta = &meta;
    let mut jobs: Vec<Job> = vec![
        (
            "detectability",
            Box::new(|| detectability_table(study, results)),
        ),
        ("summary", Box::new(|| summary_table(study, results))),
    ];
    if study.outputs.realisations {
        jobs.push((
            "realisations",
            Box::new(|| realisations_table(study, results)),
        ));
        if !results.passes.is_empty() {
            jobs.push(("passes", Box::new(|| passes_table(study, results))));
        }
    }
    if study.outputs.signals {
        jobs.push(("signals", Box::new(|| signals_table(study, results))));
    }
    if !results.maps.is_empty() {
        jobs.push(("scalograms", Box::new(|| scalograms_table(study, results))));
    }
    if !results.roc.is_empty() {
        jobs.push((
            "roc",
            Box::new(|| with_meta(super::bounds::roc_table(study, results), meta)),
        ));
    }
    if !results.pod_models.is_empty() {
        jobs.push((
            "pod_model",
            Box::new(|| with_meta(super::bounds::pod_model_table(study, results), meta)),
        ));
    }
    if results.pod_models.iter().any(|m| !m.curve.is_empty()) {
        jobs.push((
            "pod_model_curves",
            Box::new(|| with_meta(super::bounds::pod_model_curves_table(study, results), meta)),
        ));
    }
    if !results.pass_sweep.is_empty() {
        jobs.push((
            "pass_sweep",
            Box::new(|| with_meta(super::pass_sweep::pass_sweep_table(study, results), meta)),
        ));
        jobs.push((
            "pass_sweep_summary",
            Box::new(|| {
                with_meta(
                    super::pass_sweep::pass_sweep_summary_table(study, results),
                    meta,
                )
            }),
        ));
    }
    jobs.par_iter()
        .with_max_len(1)
        .map(|(stem, build)| (*stem, build()))
        .collect()
}

/// Writes `tables` into `dir` as `{stem}.parquet`, each atomically, in parallel; returns
/// the paths in the order of `tables`.
///
/// # Errors
/// The first failed write in that order (naming the file; gathered in order first, as
/// rayon's collect into a Result returns any one of the errors).
fn write_tables(dir: &Path, tables: &[(&str, &Table)]) -> Result<Vec<PathBuf>, OutputError> {
    tables
        .par_iter()
        .with_max_len(1)
        .map(|(stem, t)| {
            let p = dir.join(format!("{stem}.parquet"));
            t.write(&p).map(|()| p)
        })
        .collect::<Vec<_>>()
        .into_iter()
        .collect()
}

/// Writes the whole dataset into `dir`: the tables, the plots (when the study asks for
/// them), removes every older driveby output this run did not write
/// ([`super::folder::remove_stale`]), then writes `manifest.json` last, so a folder with a
/// manifest is complete and holds nothing it does not list. Fills
/// `results.timings.output_s` (tables and plots). Returns every path written.
///
/// # Errors
/// A folder that cannot be created, or a failed write (naming the file).
pub fn write_dataset(
    dir: &Path,
    study: &Study,
    results: &mut StudyResults,
    threads: usize,
) -> Result<Vec<PathBuf>, OutputError> {
    let t = std::time::Instant::now();
    // A manifest left by an earlier run into the same folder would vouch for a mixture of
    // old and new files if this run were interrupted; it goes first and is rewritten last.
    let stale = dir.join("manifest.json");
    match std::fs::remove_file(&stale) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(source) => {
            return Err(OutputError::Io {
                path: stale,
                source,
            });
        }
    }
    std::fs::create_dir_all(dir).map_err(|source| OutputError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    // The figures' tables move into `kept`, the others stay; `order` lists them all.
    let mut kept = super::plot::Tables::new();
    let keep = if study.outputs.plots {
        super::plot::figure_tables()
    } else {
        Vec::new()
    };
    let others: Vec<(&str, Option<Table>)> = build_tables(study, results)
        .into_iter()
        .map(|(stem, t)| {
            if keep.contains(&stem) {
                kept.insert(stem, t);
                (stem, None)
            } else {
                (stem, Some(t))
            }
        })
        .collect();
    let order: Vec<(&str, &Table)> = others
        .iter()
        .map(|(stem, t)| (*stem, t.as_ref().or_else(|| kept.get(stem)).expect("kept")))
        .collect();
    let mut files = if study.outputs.plots {
        // The figures are drawn from the tables as written (`output::plot`), as `driveby
        // plot` draws them from the files, while the tables are written (one pool: on
        // bowe2015 the largest table, the scalograms, takes a third of the figures' time).
        let (written, figures) = rayon::join(
            || write_tables(dir, &order),
            || {
                let data =
                    super::plot::FigureData::new(&kept).map_err(|message| OutputError::Format {
                        path: dir.to_path_buf(),
                        message,
                    })?;
                super::plot::write_figures(
                    dir,
                    &data,
                    super::plot::FigureFormat::Png,
                    super::plot::DEFAULT_DPI,
                )
            },
        );
        let mut files = written?;
        files.extend(figures?);
        files
    } else {
        write_tables(dir, &order)?
    };
    // What an earlier run wrote and this one did not (a smaller study's missing tables,
    // plots of damage levels it no longer has) goes before the manifest vouches for the
    // folder; files driveby did not write stay (output::folder).
    super::folder::remove_stale(dir, &files)?;
    results.timings.output_s = t.elapsed().as_secs_f64();
    let manifest = super::manifest::write_manifest(dir, study, results, &files, threads)?;
    files.push(manifest);
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn r13_damage_labels_are_runs_of_consecutive_elements() {
        assert_eq!(damage_label(&[22, 23]), "22-23");
        assert_eq!(damage_label(&[23, 22, 50, 51, 60]), "22-23+50-51+60");
        assert_eq!(damage_label(&[7]), "7");
    }

    #[test]
    fn r13_grid_values_are_written_as_the_study_wrote_them() {
        // 0.9 % given in per cent: 0.9 / 100 is 0.009000000000000001 in f64.
        assert_ne!(0.9 / 100.0, 0.009);
        assert_eq!(fraction(0.9 / 100.0), 0.009);
        assert_eq!(nano(mps_to_kmh(crate::model::kmh_to_mps(120.0))), 120.0);
        assert_eq!(nano(1.78e-15).to_bits(), 0.0f64.to_bits());
        assert_eq!(nano(-1.78e-15).to_bits(), 0.0f64.to_bits());
        assert!(fraction(f64::NAN).is_nan());
    }
}
