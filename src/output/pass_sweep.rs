//! The tables of the pass-count sweep (`[passes]`, issue 12 item 6; `study::run::pass_sweep`
//! explains the points):
//!
//! - `pass_sweep.parquet`: a row per (sweep, count, scenario): the scenario's keys (as
//!   `detectability.parquet`'s), `sweep` (`tested` or `baseline`), `passes` (the swept
//!   count), `baseline_passes` and `tested_passes` (the point), and the CWT rule's
//!   `realisations`, `threshold`, `detections`, `pod` with its interval, and the matched
//!   filter's `deflection` (NULL where infinite) and `pod_matched_filter` at the point;
//! - `pass_sweep_summary.parquet`: a row per (sweep, count, noise level, speed, location):
//!   its `threshold`, and `d90`, `d90_95` and `d90_matched_filter` with their status and
//!   bracketing levels (as in `summary.parquet`).
//!
//! Neither is written without `[passes]`.

use super::bounds::crossing_columns;
use super::results::{group_key_columns, group_key_of, nano, scenario_keys, study_column};
use super::table::{Column, Table};
use crate::study::Study;
use crate::study::results::{PassSweepRow, StudyResults};

/// The point columns shared by both tables.
fn point_columns(
    t: Table,
    rows: &[(crate::study::Sweep, usize, crate::study::PassPoint)],
) -> Table {
    t.with(
        "sweep",
        Column::Str(rows.iter().map(|r| r.0.name().to_string()).collect()),
    )
    .with(
        "passes",
        Column::I64(rows.iter().map(|r| r.1 as i64).collect()),
    )
    .with(
        "baseline_passes",
        Column::I64(rows.iter().map(|r| r.2.baseline as i64).collect()),
    )
    .with(
        "tested_passes",
        Column::I64(rows.iter().map(|r| r.2.tested as i64).collect()),
    )
}

/// `pass_sweep.parquet` (module docs).
pub fn pass_sweep_table(study: &Study, results: &StudyResults) -> Table {
    let rows = &results.pass_sweep;
    let scenarios: Vec<usize> = rows.iter().map(|r| r.scenario).collect();
    let f = |g: fn(&PassSweepRow) -> f64| Column::F64(rows.iter().map(g).collect());
    let points: Vec<_> = rows.iter().map(|r| (r.sweep, r.passes, r.point)).collect();
    point_columns(
        scenario_keys(Table::new(), study, results, &scenarios),
        &points,
    )
    .with(
        "realisations",
        Column::I64(rows.iter().map(|r| r.realisations as i64).collect()),
    )
    .with("threshold", f(|r| r.threshold))
    .with(
        "detections",
        Column::I64(rows.iter().map(|r| r.detections as i64).collect()),
    )
    .with("pod", f(|r| r.pod))
    .with("pod_ci_low", f(|r| r.pod_ci_low))
    .with("pod_ci_high", f(|r| r.pod_ci_high))
    .with(
        "deflection",
        Column::OptF64(
            rows.iter()
                .map(|r| Some(r.deflection).filter(|d| d.is_finite()))
                .collect(),
        ),
    )
    .with("pod_matched_filter", f(|r| r.pod_matched_filter))
}

/// `pass_sweep_summary.parquet` (module docs).
pub fn pass_sweep_summary_table(study: &Study, results: &StudyResults) -> Table {
    let rows = &results.pass_sweep_summary;
    let n = rows.len();
    let points: Vec<_> = rows.iter().map(|r| (r.sweep, r.passes, r.point)).collect();
    let t = Table::new().with("study", study_column(study, n));
    let t = group_key_columns(t, rows, |r| group_key_of!(r)).with(
        "damage_x_m",
        Column::F64(rows.iter().map(|r| nano(r.damage_x_m)).collect()),
    );
    let t = point_columns(t, &points).with(
        "threshold",
        Column::F64(rows.iter().map(|r| r.threshold).collect()),
    );
    let t = crossing_columns(t, "d90", &rows.iter().map(|r| &r.d90).collect::<Vec<_>>());
    let t = crossing_columns(
        t,
        "d90_95",
        &rows.iter().map(|r| &r.d90_95).collect::<Vec<_>>(),
    );
    crossing_columns(
        t,
        "d90_matched_filter",
        &rows
            .iter()
            .map(|r| &r.d90_matched_filter)
            .collect::<Vec<_>>(),
    )
}
