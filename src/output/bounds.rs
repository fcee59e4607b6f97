//! The columns and tables of issue 12 (how good drive-by detection can be): the bounds and
//! the scan beside each scenario of `detectability.parquet`, their d90 in
//! `summary.parquet`, the scan beside each realisation, and two tables of their own:
//!
//! - `roc.parquet`: a row per (scenario, detector, false-alarm rate) — the empirical ROC of
//!   the CWT rule and of the scan, sampled at false-alarm rates 0, 0.01, …, 1 and the
//!   study's α (the best threshold rule at each rate, and its threshold), and the matched
//!   filter's analytical curve; `auc` the curve's area (empirical: Mann–Whitney over every
//!   null × test pair, not the sampled polygon; matched filter: Φ(d/√2));
//! - `pod_model.parquet`: a row per fitted MIL-HDBK-1823A model (`study::run::handbook`);
//! - `pod_model_curves.parquet`: the chosen hit/miss fit of the CWT rule per (configuration,
//!   noise level, speed, location) as a curve, a row per damage level (61 from 0 to the
//!   group's largest): the fitted POD and its 95 % lower bound (NULL where the bound does not
//!   exist) — what the `pod_model_*` figures draw, and a user can draw without refitting.
//!
//! A variability study has them too (`study::run::ensemble`: the bound of the detector that
//! knows every pass's draws, NULL where the noise of Δ is not white on the analysis axis;
//! `deflection` the rms of the realisations' d_r), and `realisations.parquet` adds each
//! realisation's `deflection` d_r there. A study without bounds writes neither the columns nor
//! `roc.parquet`.

use super::results::{
    GroupKey, fraction, group_key_columns, group_key_of, nano, opt, scenario_keys, study_column,
};
use super::table::{Column, Table};
use crate::detect::GridCrossing;
use crate::study::Study;
use crate::study::results::{RealisationRow, ScanStats, ScenarioBounds, StudyResults, SummaryRow};

/// Whether the run computed the bounds (every scenario has them).
pub fn has_bounds(results: &StudyResults) -> bool {
    !results.scenarios.is_empty() && results.scenarios.iter().all(|r| r.bounds.is_some())
}

/// Whether the run computed the scan.
pub fn has_scan(results: &StudyResults) -> bool {
    has_bounds(results)
        && results
            .scenarios
            .iter()
            .all(|r| r.bounds.as_ref().is_some_and(|b| b.scan.is_some()))
}

/// `detectability.parquet`'s bound and scan columns, after `t`'s.
pub fn scenario_columns(t: Table, results: &StudyResults) -> Table {
    if !has_bounds(results) {
        return t;
    }
    let rows: Vec<&ScenarioBounds> = results
        .scenarios
        .iter()
        .map(|r| r.bounds.as_ref().expect("has_bounds"))
        .collect();
    let o = |g: &dyn Fn(&ScenarioBounds) -> f64| {
        Column::OptF64(rows.iter().map(|b| opt(g(b))).collect())
    };
    let t = t
        // d = ∞ (noise level 0, a damage that changes the signal) is NULL: no command
        // writes a non-finite number.
        .with(
            "deflection",
            Column::OptF64(
                rows.iter()
                    .map(|b| Some(b.deflection).filter(|d| d.is_finite()))
                    .collect(),
            ),
        )
        .with("pod_matched_filter", o(&|b| b.pod_matched_filter))
        .with(
            "pod_neyman_pearson",
            Column::OptF64(rows.iter().map(|b| b.pod_neyman_pearson).collect()),
        )
        .with("auc", o(&|b| b.auc));
    if !has_scan(results) {
        return t;
    }
    let scan = |g: fn(&ScanStats) -> f64| {
        Column::OptF64(
            rows.iter()
                .map(|b| opt(g(b.scan.as_ref().expect("has_scan"))))
                .collect(),
        )
    };
    t.with("threshold_scan", scan(|s| s.threshold))
        .with(
            "detections_scan",
            Column::I64(
                rows.iter()
                    .map(|b| b.scan.as_ref().expect("has_scan").detections as i64)
                    .collect(),
            ),
        )
        .with("pod_scan", scan(|s| s.pod))
        .with("pod_scan_ci_low", scan(|s| s.pod_ci_low))
        .with("pod_scan_ci_high", scan(|s| s.pod_ci_high))
        .with("di_scan_mean", scan(|s| s.di_mean))
        .with("di_scan_std", scan(|s| s.di_std))
        .with("di_scan_p50", scan(|s| s.di_p50))
        .with("di_scan_noise_free", scan(|s| s.di_noise_free))
        .with("auc_scan", scan(|s| s.auc))
        .with("scan_loc_hit_rate", scan(|s| s.loc_hit_rate))
        .with("scan_loc_error_mean_m", scan(|s| s.loc_error_mean_m))
        .with("scan_size_mean", scan(|s| s.size_mean))
        .with("scan_size_p50", scan(|s| s.size_p50))
}

/// A crossing's four columns (`name`, `_status`, `_lower_level`, `_upper_level`).
pub(super) fn crossing_columns(t: Table, name: &str, c: &[&GridCrossing]) -> Table {
    t.with(name, Column::OptF64(c.iter().map(|g| g.value).collect()))
        .with(
            &format!("{name}_status"),
            Column::Str(c.iter().map(|g| g.status.name().to_string()).collect()),
        )
        .with(
            &format!("{name}_lower_level"),
            Column::OptF64(c.iter().map(|g| g.lower_level.map(fraction)).collect()),
        )
        .with(
            &format!("{name}_upper_level"),
            Column::OptF64(c.iter().map(|g| g.upper_level.map(fraction)).collect()),
        )
}

/// `summary.parquet`'s d90 of the bounds and of the scan, where every row has them.
pub fn summary_columns(mut t: Table, rows: &[SummaryRow]) -> Table {
    type Pick = fn(&SummaryRow) -> Option<&GridCrossing>;
    let pick: [(&str, Pick); 3] = [
        ("d90_matched_filter", |r| r.d90_matched_filter.as_ref()),
        ("d90_neyman_pearson", |r| r.d90_neyman_pearson.as_ref()),
        ("d90_scan", |r| r.d90_scan.as_ref()),
    ];
    for (name, g) in pick {
        let c: Option<Vec<&GridCrossing>> = rows.iter().map(g).collect();
        if let Some(c) = c.filter(|c| !c.is_empty()) {
            t = crossing_columns(t, name, &c);
        }
    }
    t
}

/// `realisations.parquet`'s scan columns, when every realisation has them.
pub fn realisation_columns(t: Table, rows: &[RealisationRow]) -> Table {
    // d_r of a variability study (NULL where infinite: noise level 0).
    let t = if rows.iter().any(|r| r.deflection.is_some()) {
        t.with(
            "deflection",
            Column::OptF64(
                rows.iter()
                    .map(|r| r.deflection.filter(|d| d.is_finite()))
                    .collect(),
            ),
        )
    } else {
        t
    };
    if rows.is_empty() || rows.iter().any(|r| r.scan.is_none()) {
        return t;
    }
    let s = |r: &RealisationRow| r.scan.expect("checked");
    t.with(
        "di_scan",
        Column::F64(rows.iter().map(|r| s(r).di).collect()),
    )
    .with(
        "detected_scan",
        Column::Bool(rows.iter().map(|r| s(r).detected).collect()),
    )
    .with(
        "scan_x_hat_m",
        Column::F64(rows.iter().map(|r| nano(s(r).x_hat_m)).collect()),
    )
    .with(
        "scan_size",
        Column::F64(rows.iter().map(|r| s(r).size).collect()),
    )
}

/// `roc.parquet` (module docs).
pub fn roc_table(study: &Study, results: &StudyResults) -> Table {
    let rows = &results.roc;
    let scenarios: Vec<usize> = rows.iter().map(|r| r.scenario).collect();
    scenario_keys(Table::new(), study, results, &scenarios)
        .with(
            "detector",
            Column::Str(rows.iter().map(|r| r.detector.to_string()).collect()),
        )
        .with(
            "false_alarm_rate",
            Column::F64(rows.iter().map(|r| r.false_alarm_rate).collect()),
        )
        .with("pod", Column::F64(rows.iter().map(|r| r.pod).collect()))
        .with(
            "roc_threshold",
            Column::OptF64(
                rows.iter()
                    .map(|r| opt(r.threshold).filter(|t| t.is_finite()))
                    .collect(),
            ),
        )
        .with(
            "auc",
            Column::OptF64(rows.iter().map(|r| opt(r.auc)).collect()),
        )
}

/// The group keys of a POD model's row.
fn model_key(r: &crate::study::results::PodModelRow) -> GroupKey<'_> {
    group_key_of!(r)
}

/// `pod_model.parquet`: one row per fitted model (`study::run::handbook`).
pub fn pod_model_table(study: &Study, results: &StudyResults) -> Table {
    let rows = &results.pod_models;
    let n = rows.len();
    let f = |g: fn(&crate::study::results::PodModelRow) -> f64| {
        Column::OptF64(rows.iter().map(|r| opt(g(r))).collect())
    };
    let s = |g: fn(&crate::study::results::PodModelRow) -> &str| {
        Column::Str(rows.iter().map(|r| g(r).to_string()).collect())
    };
    let i = |g: fn(&crate::study::results::PodModelRow) -> usize| {
        Column::I64(rows.iter().map(|r| g(r) as i64).collect())
    };
    let t = Table::new().with("study", study_column(study, n)).with(
        "variability",
        Column::Str(
            rows.iter()
                .map(|r| results.configurations[r.configuration].clone())
                .collect(),
        ),
    );
    let mut t = group_key_columns(t, rows, model_key)
        .with("detector", s(|r| r.detector))
        .with("model", s(|r| r.model))
        .with("link", s(|r| r.link))
        .with("size_scale", s(|r| r.size_scale))
        .with("response_scale", s(|r| r.response_scale))
        .with(
            "chosen",
            Column::Bool(rows.iter().map(|r| r.chosen).collect()),
        )
        .with("observations", i(|r| r.observations))
        .with("hits", i(|r| r.hits))
        .with("intercept", f(|r| r.intercept))
        .with("slope", f(|r| r.slope))
        .with("sigma", f(|r| r.sigma));
    for a in 0..3 {
        for b in a..3 {
            t = t.with(
                &format!("cov_{a}{b}"),
                Column::OptF64(rows.iter().map(|r| opt(r.covariance[a][b])).collect()),
            );
        }
    }
    t.with("log_likelihood", f(|r| r.log_likelihood))
        .with("deviance", f(|r| r.deviance))
        .with("a50", f(|r| r.a50))
        .with("a90", f(|r| r.a90))
        .with("a90_95", f(|r| r.a90_95))
        .with("decision", f(|r| r.decision))
        .with("floor", f(|r| r.floor))
        .with(
            "censored_below",
            Column::OptI64(
                rows.iter()
                    .map(|r| r.censored.map(|c| c.0 as i64))
                    .collect(),
            ),
        )
        .with(
            "censored_above",
            Column::OptI64(
                rows.iter()
                    .map(|r| r.censored.map(|c| c.1 as i64))
                    .collect(),
            ),
        )
        .with("note", s(|r| r.note.as_str()))
}

/// `pod_model_curves.parquet` (module docs): one row per point of each fitted curve.
pub fn pod_model_curves_table(study: &Study, results: &StudyResults) -> Table {
    let fits: Vec<_> = results
        .pod_models
        .iter()
        .filter(|m| !m.curve.is_empty())
        .collect();
    let rows: Vec<(&crate::study::results::PodModelRow, (f64, f64, f64))> = fits
        .iter()
        .flat_map(|m| m.curve.iter().map(move |&p| (*m, p)))
        .collect();
    let n = rows.len();
    let s = |g: fn(&crate::study::results::PodModelRow) -> &str| {
        Column::Str(rows.iter().map(|(r, _)| g(r).to_string()).collect())
    };
    let t = Table::new().with("study", study_column(study, n)).with(
        "variability",
        Column::Str(
            rows.iter()
                .map(|(r, _)| results.configurations[r.configuration].clone())
                .collect(),
        ),
    );
    group_key_columns(t, &rows, |(r, _)| model_key(r))
        .with("detector", s(|r| r.detector))
        .with("link", s(|r| r.link))
        .with("size_scale", s(|r| r.size_scale))
        .with(
            "a90_95",
            Column::OptF64(rows.iter().map(|(r, _)| opt(r.a90_95)).collect()),
        )
        .with(
            "damage_level",
            Column::F64(rows.iter().map(|(_, p)| p.0).collect()),
        )
        .with("pod", Column::F64(rows.iter().map(|(_, p)| p.1).collect()))
        .with(
            "pod_lower95",
            Column::OptF64(rows.iter().map(|(_, p)| opt(p.2)).collect()),
        )
}
