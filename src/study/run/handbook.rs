//! POD as inspectors compute it (issue 12, item 4): the MIL-HDBK-1823A models of
//! `detect::pod_model` fitted to the engine's own realisations, one group per
//! (configuration, noise level ε > 0, speed, location) and detector (`cwt`, `scan`).
//!
//! - **Hit/miss**: every realisation of every damaged scenario of the group is one
//!   observation (size = its damage level, hit = detected, DI > τ); all four
//!   {logit, probit} × {level, ln level} models are fitted and written, `chosen` marking the
//!   smallest deviance ([`fit_hit_miss_best`]).
//! - **Signal response (â vs a)**: ln DI on ln level (the handbook's usual log–log model),
//!   with DI at or below the noise floor censored below, the floor being the median of the
//!   null DIs at that noise level (a DI there is indistinguishable from a healthy pass's);
//!   nothing saturates in the engine, so nothing is censored above. The decision threshold
//!   is τ(ε).
//!
//! ε = 0 is left out (every damaged pass is detected, the outcomes separate and no MLE
//! exists). A fit that fails is still a row, its parameters NaN and `note` saying why.

use rayon::prelude::*;

use crate::detect::pod_model::{
    Censoring, HitMissFit, SizeScale, fit_hit_miss_best, fit_signal_response,
};
use crate::detect::stats::is_detected;
use crate::study::results::{PodModelRow, ScenarioRow};

/// One scenario's realisations as the fits read them.
pub(super) struct Sample<'a> {
    /// Index of its row.
    pub row: usize,
    pub di: &'a [f64],
    pub tau: f64,
    /// Median null DI at its noise level (the censoring floor).
    pub null_median: f64,
    /// The scan's statistics, threshold and null median.
    pub scan: Option<(&'a [f64], f64, f64)>,
}

/// The POD models of every group of `rows` (module docs); `samples` index into `rows`.
pub(super) fn pod_models(rows: &[ScenarioRow], samples: &[Sample]) -> Vec<PodModelRow> {
    let mut keys: Vec<(usize, usize, usize, usize)> = rows
        .iter()
        .filter(|r| r.noise_level > 0.0)
        .map(|r| {
            (
                r.configuration,
                r.noise_index,
                r.speed_index,
                r.location_index,
            )
        })
        .collect();
    keys.sort_unstable();
    keys.dedup();
    keys.par_iter()
        .with_max_len(1)
        .map(|&key| group_models(rows, samples, key))
        .collect::<Vec<_>>()
        .concat()
}

/// The models of one (configuration, noise level, speed, location) group.
fn group_models(
    rows: &[ScenarioRow],
    samples: &[Sample],
    key: (usize, usize, usize, usize),
) -> Vec<PodModelRow> {
    let mut out = Vec::new();
    {
        let group: Vec<&Sample> = samples
            .iter()
            .filter(|s| {
                let r = &rows[s.row];
                r.damage_level > 0.0
                    && (
                        r.configuration,
                        r.noise_index,
                        r.speed_index,
                        r.location_index,
                    ) == key
            })
            .collect();
        let Some(first) = group.first().map(|s| &rows[s.row]) else {
            return out;
        };
        let template = PodModelRow {
            configuration: first.configuration,
            noise_index: first.noise_index,
            noise_level: first.noise_level,
            speed_index: first.speed_index,
            speed_mps: first.speed_mps,
            location_index: first.location_index,
            damage_elements: first.damage_elements.clone(),
            detector: "cwt",
            model: "hit_miss",
            link: "",
            size_scale: "",
            response_scale: "",
            chosen: false,
            observations: 0,
            hits: 0,
            intercept: f64::NAN,
            slope: f64::NAN,
            sigma: f64::NAN,
            covariance: [[f64::NAN; 3]; 3],
            log_likelihood: f64::NAN,
            deviance: f64::NAN,
            a50: f64::NAN,
            a90: f64::NAN,
            a90_95: f64::NAN,
            decision: f64::NAN,
            floor: f64::NAN,
            censored: None,
            curve: Vec::new(),
            note: String::new(),
        };
        let cwt: Vec<(f64, &[f64], f64, f64)> = group
            .iter()
            .map(|s| (rows[s.row].damage_level, s.di, s.tau, s.null_median))
            .collect();
        fit_detector(&mut out, &template, "cwt", &cwt);
        if group.iter().all(|s| s.scan.is_some()) {
            let scan: Vec<(f64, &[f64], f64, f64)> = group
                .iter()
                .filter_map(|s| s.scan.map(|(v, t, m)| (rows[s.row].damage_level, v, t, m)))
                .collect();
            fit_detector(&mut out, &template, "scan", &scan);
        }
    }
    out
}

/// The hit/miss and signal-response rows of one detector: `data` holds per scenario
/// (level, statistics, threshold, null median).
fn fit_detector(
    out: &mut Vec<PodModelRow>,
    template: &PodModelRow,
    detector: &'static str,
    data: &[(f64, &[f64], f64, f64)],
) {
    let mut sizes = Vec::new();
    let mut hits = Vec::new();
    let mut responses = Vec::new();
    for &(level, values, tau, _) in data {
        for &v in values {
            sizes.push(level);
            hits.push(is_detected(v, tau));
            responses.push(v);
        }
    }
    let base = PodModelRow {
        detector,
        observations: sizes.len(),
        hits: hits.iter().filter(|&&h| h).count(),
        ..template.clone()
    };
    // The hit/miss models and the signal-response model, side by side.
    let (hit_miss, signal_response) = rayon::join(
        || hit_miss_rows(&base, &sizes, &hits),
        || signal_response_row(&base, data, &sizes, &responses),
    );
    out.extend(hit_miss);
    out.push(signal_response);
}

/// The four hit/miss rows of one detector (or one row saying why none could be fitted),
/// the chosen model's with its curve.
fn hit_miss_rows(base: &PodModelRow, sizes: &[f64], hits: &[bool]) -> Vec<PodModelRow> {
    let mut rows = Vec::with_capacity(4);
    match fit_hit_miss_best(sizes, hits) {
        Ok(choice) => {
            for (link, scale, fit) in &choice.fits {
                let mut row = PodModelRow {
                    link: link.name(),
                    size_scale: scale.name(),
                    ..base.clone()
                };
                match fit {
                    Ok(f) => {
                        fill_hit_miss(&mut row, f);
                        row.chosen = f.link == choice.best.link && f.scale == choice.best.scale;
                        if row.chosen {
                            row.curve = curve(f, sizes);
                        }
                    }
                    Err(e) => row.note = e.to_string(),
                }
                rows.push(row);
            }
        }
        Err(e) => rows.push(PodModelRow {
            link: "",
            note: e.to_string(),
            ..base.clone()
        }),
    }
    rows
}

/// The signal-response (â vs a) row of one detector.
fn signal_response_row(
    base: &PodModelRow,
    data: &[(f64, &[f64], f64, f64)],
    sizes: &[f64],
    responses: &[f64],
) -> PodModelRow {
    // â vs a: one threshold and floor per noise level (the group shares them).
    let (tau, floor) = data.first().map_or((f64::NAN, f64::NAN), |d| (d.2, d.3));
    let mut row = PodModelRow {
        model: "signal_response",
        link: "normal",
        size_scale: SizeScale::Log.name(),
        response_scale: SizeScale::Log.name(),
        decision: tau,
        floor,
        ..base.clone()
    };
    let censoring = Censoring {
        floor: Some(floor),
        saturation: None,
    };
    match fit_signal_response(
        sizes,
        responses,
        SizeScale::Log,
        SizeScale::Log,
        censoring,
        tau,
    ) {
        Ok(f) => {
            row.intercept = f.intercept;
            row.slope = f.slope;
            row.sigma = f.sigma;
            row.covariance = f.covariance;
            row.log_likelihood = f.log_likelihood;
            row.censored = Some((f.censored_below, f.censored_above));
            row.a50 = f.a50.unwrap_or(f64::NAN);
            row.a90 = f.a90.unwrap_or(f64::NAN);
            row.a90_95 = f.a90_95.unwrap_or(f64::NAN);
            if let Some(l) = f.limitation {
                row.note = l.to_string();
            }
        }
        Err(e) => row.note = e.to_string(),
    }
    row
}

/// The fitted POD and its 95 % lower bound at 61 levels from 0 to the largest size (in
/// parallel: each bound is a root search over profile fits, ≈ 0.3 ms, most of a group's
/// time).
fn curve(f: &HitMissFit, sizes: &[f64]) -> Vec<(f64, f64, f64)> {
    let top = sizes.iter().copied().fold(0.0, f64::max);
    (0..=60)
        .into_par_iter()
        .map(|i| {
            let a = top * i as f64 / 60.0;
            let low = f.pod_lower_bound(a).unwrap_or(f64::NAN);
            (a, f.pod(a), low)
        })
        .collect()
}

fn fill_hit_miss(row: &mut PodModelRow, f: &HitMissFit) {
    row.intercept = f.intercept;
    row.slope = f.slope;
    for i in 0..2 {
        for j in 0..2 {
            row.covariance[i][j] = f.covariance[i][j];
        }
    }
    row.log_likelihood = f.log_likelihood;
    row.deviance = f.deviance;
    row.a50 = f.a50.unwrap_or(f64::NAN);
    row.a90 = f.a90.unwrap_or(f64::NAN);
    row.a90_95 = f.a90_95.unwrap_or(f64::NAN);
    if let Some(l) = &f.limitation {
        row.note = l.to_string();
    }
}
