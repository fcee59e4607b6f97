//! The files of `driveby detect` (README "Recorded passes"): `detect.parquet` (a row per
//! tested pass), `null.parquet` (a row per null indicator), per tested pass a difference map
//! `maps/pass_NNNN.parquet` and its plot `maps/pass_NNNN.png`, and `manifest.json`. Every
//! Parquet file carries the same key–value metadata; every file is written atomically
//! (`manifest.json` with [`super::manifest::write_json`], last).

use std::path::Path;

use super::OutputError;
use super::plot::{MapView, draw_difference_map};
use super::table::{Column, Table};
use crate::model::mps_to_kmh;
use crate::recording::{GridPass, NullIndicator, PositionGrid, TestScore};
use crate::wavelet::CENTRE_FREQUENCY;

/// The file stem of tested pass `index`'s map and plot, under `maps/`.
pub fn map_stem(index: usize) -> String {
    format!("pass_{:04}", index + 1)
}

/// The pseudo-frequency of scale `scale` (grid samples) on a grid of step `step_m` at speed
/// `speed_mps`: F = F_c·v/(s·Δx), Hz — the paper's F = F_c/(s·Δt) with Δt = Δx/v.
pub fn pseudo_frequency_at_speed_hz(scale: f64, step_m: f64, speed_mps: f64) -> f64 {
    CENTRE_FREQUENCY * speed_mps / (scale * step_m)
}

/// One tested pass as `detect.parquet` shows it.
pub struct TestedRow<'a> {
    pub pass: &'a GridPass,
    pub score: &'a TestScore,
    /// `maps/pass_NNNN.parquet`, when written.
    pub map_file: Option<String>,
}

/// `detect.parquet`: a row per tested pass (README table).
pub fn detect_table(
    rows: &[TestedRow<'_>],
    scales: &[f64],
    grid: &PositionGrid,
    threshold: f64,
    false_alarm_rate: f64,
    null_size: usize,
    metadata: &[(String, String)],
) -> Table {
    let f = |g: &dyn Fn(&TestedRow) -> f64| Column::F64(rows.iter().map(g).collect());
    let scale = |r: &TestedRow| scales[r.score.scale_index];
    let n = rows.len();
    let mut t = Table::new()
        .with("index", Column::I64((0..n as i64).collect()))
        .with(
            "pass",
            Column::Str(rows.iter().map(|r| r.pass.id.clone()).collect()),
        )
        .with(
            "file",
            Column::Str(rows.iter().map(|r| r.pass.file.clone()).collect()),
        )
        .with(
            "pass_label",
            Column::Str(
                rows.iter()
                    .map(|r| r.pass.label.clone().unwrap_or_default())
                    .collect(),
            ),
        )
        .with("di", f(&|r| r.score.di))
        .with("p_value", f(&|r| r.score.p_value))
        .with("threshold", Column::F64(vec![threshold; n]))
        .with(
            "detected",
            Column::Bool(rows.iter().map(|r| r.score.detected).collect()),
        )
        .with("false_alarm_rate", Column::F64(vec![false_alarm_rate; n]))
        .with("null_size", Column::I64(vec![null_size as i64; n]))
        .with("x_hat_m", f(&|r| r.score.x_hat_m))
        .with("scale", f(&|r| scale(r)))
        .with("scale_m", f(&|r| scale(r) * grid.step_m))
        .with(
            "pseudo_freq_hz",
            f(&|r| {
                pseudo_frequency_at_speed_hz(scale(r), grid.step_m, r.pass.diagnostics.speed_mps)
            }),
        )
        .with("speed_mps", f(&|r| r.pass.diagnostics.speed_mps))
        .with(
            "speed_kmh",
            f(&|r| mps_to_kmh(r.pass.diagnostics.speed_mps)),
        )
        .with(
            "sampling_rate_hz",
            f(&|r| r.pass.diagnostics.sampling_rate_hz),
        )
        .with(
            "samples",
            Column::I64(
                rows.iter()
                    .map(|r| r.pass.diagnostics.samples as i64)
                    .collect(),
            ),
        )
        .with(
            "position_fit_rms_m",
            f(&|r| r.pass.diagnostics.position_fit_rms_m),
        )
        .with(
            "anti_alias_cutoff_hz",
            f(&|r| r.pass.diagnostics.anti_alias_cutoff_hz.unwrap_or(f64::NAN)),
        )
        .with(
            "map_file",
            Column::Str(
                rows.iter()
                    .map(|r| r.map_file.clone().unwrap_or_default())
                    .collect(),
            ),
        );
    t.metadata = metadata.to_vec();
    t
}

/// `null.parquet`: a row per null indicator: `kind` (`loo` / `l2o`), `pass` (the baseline
/// pass scored), `other` (the second pass left out, empty for `loo`), `di`.
pub fn null_table(
    null: &[NullIndicator],
    baseline: &[GridPass],
    metadata: &[(String, String)],
) -> Table {
    let mut t = Table::new()
        .with(
            "kind",
            Column::Str(null.iter().map(|x| x.kind.name().to_string()).collect()),
        )
        .with(
            "pass",
            Column::Str(null.iter().map(|x| baseline[x.pass].id.clone()).collect()),
        )
        .with(
            "other",
            Column::Str(
                null.iter()
                    .map(|x| x.other.map(|j| baseline[j].id.clone()).unwrap_or_default())
                    .collect(),
            ),
        )
        .with("di", Column::F64(null.iter().map(|x| x.di).collect()));
    t.metadata = metadata.to_vec();
    t
}

/// One tested pass's difference map W(baseline mean) − W(pass), scales × window, long form:
/// `scale`, `scale_m`, `pseudo_freq_hz` (at the pass's speed), `sample` (grid index), `x_m`,
/// `coefficient_diff`.
pub fn map_table(
    map: &[f64],
    scales: &[f64],
    grid: &PositionGrid,
    speed_mps: f64,
    metadata: &[(String, String)],
) -> Table {
    let w = grid.window.len();
    let len = scales.len() * w;
    let mut scale = Vec::with_capacity(len);
    let mut freq = Vec::with_capacity(len);
    let mut sample = Vec::with_capacity(len);
    let mut x = Vec::with_capacity(len);
    for &a in scales {
        let f = pseudo_frequency_at_speed_hz(a, grid.step_m, speed_mps);
        for j in grid.window.clone() {
            scale.push(a);
            freq.push(f);
            sample.push(j as i64);
            x.push(grid.x_m(j));
        }
    }
    let scale_m = scale.iter().map(|a| a * grid.step_m).collect();
    let mut t = Table::new()
        .with("scale", Column::F64(scale))
        .with("scale_m", Column::F64(scale_m))
        .with("pseudo_freq_hz", Column::F64(freq))
        .with("sample", Column::I64(sample))
        .with("x_m", Column::F64(x))
        .with("coefficient_diff", Column::F64(map.to_vec()));
    t.metadata = metadata.to_vec();
    t
}

/// The plot of one tested pass's difference map (position on the bridge × scale; the right
/// axis is the pseudo-frequency at the pass's speed), the peak marked.
///
/// # Errors
/// A drawing or I/O failure, naming the file.
pub fn map_png(
    path: &Path,
    map: &[f64],
    scales: &[f64],
    grid: &PositionGrid,
    pass: &GridPass,
    score: &TestScore,
) -> Result<(), OutputError> {
    let x: Vec<f64> = grid.window.clone().map(|j| grid.x_m(j)).collect();
    let speed = pass.diagnostics.speed_mps;
    let title = format!(
        "W(baseline) − W(pass): {}, {:.0} km/h, DI {:.3e}, p = {:.3}{}",
        pass.id,
        mps_to_kmh(speed),
        score.di,
        score.p_value,
        if score.detected { ", detected" } else { "" }
    );
    draw_difference_map(
        path,
        &MapView {
            title,
            x_desc: "sensor position on the bridge, m",
            x_m: &x,
            scales,
            // The pseudo-frequency at the pass's speed: Δt = Δx / v.
            dt_s: grid.step_m / speed,
            values: map,
            peak: (
                score.di,
                score.scale_index,
                score.sample - grid.window.start,
            ),
            marker: None,
        },
    )
}
