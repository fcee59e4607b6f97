//! The figures of issue 12, one per (speed, location) group of a plain study (names
//! `{base}.png`, or `{base}_speed{s}_loc{l}.png` with several groups):
//!
//! - `roc`: the ROC of one chosen damage level (the first of `[outputs] scalograms`, else
//!   the middle damaged level) at every noise level > 0 — the paper's rule (solid), the scan
//!   (dashed) and the matched-filter bound (dotted), one colour per noise level, the
//!   chance line and the study's α;
//! - `pod_model`: per noise level > 0, the Monte Carlo POD of the paper's rule (markers), the
//!   chosen MIL-HDBK-1823A hit/miss fit (solid) and its 95 % lower bound (dashed), a90/95 in
//!   the legend.

use std::path::{Path, PathBuf};

use plotters::prelude::*;

use super::{FAMILY, Group, file_stem_for, groups, s, series_colour, sorted_levels, write_png};
use crate::output::OutputError;
use crate::study::Study;
use crate::study::results::{PodModelRow, RocRow, StudyResults};

/// The bases of the names of this file's figures.
pub(super) const BASES: [&str; 2] = ["roc", "pod_model"];

/// The damage level the ROC figure shows for `g`.
fn chosen_level(study: &Study, g: &Group) -> Option<f64> {
    let damaged: Vec<f64> = sorted_levels(&g.rows)
        .into_iter()
        .filter(|&l| l > 0.0)
        .collect();
    study
        .outputs
        .scalograms
        .first()
        .map(|&i| study.damage_levels[i])
        .filter(|l| damaged.contains(l))
        .or_else(|| damaged.get(damaged.len() / 2).copied())
}

/// Writes the figures of every group; returns the paths written.
///
/// # Errors
/// A drawing or I/O failure, naming the file.
pub(super) fn write(
    dir: &Path,
    study: &Study,
    results: &StudyResults,
) -> Result<Vec<PathBuf>, OutputError> {
    let mut written = Vec::new();
    let configs = &results.configurations;
    let gs = groups(&results.scenarios, configs);
    let many = gs.len() > 1;
    for g in &gs {
        if !results.roc.is_empty()
            && let Some(level) = chosen_level(study, g)
        {
            let p = dir.join(file_stem_for("roc", g, many, configs));
            roc_png(&p, g, level, &results.roc, study.false_alarm_rate)?;
            written.push(p);
        }
        let fits: Vec<&PodModelRow> = results
            .pod_models
            .iter()
            .filter(|m| {
                m.configuration == g.configuration
                    && m.speed_index == g.speed_index
                    && m.location_index == g.location_index
                    && m.detector == "cwt"
                    && m.chosen
            })
            .collect();
        if !fits.is_empty() {
            let p = dir.join(file_stem_for("pod_model", g, many, configs));
            pod_model_png(&p, g, &fits)?;
            written.push(p);
        }
    }
    Ok(written)
}

fn dash_style(detector: &str) -> (u32, u32) {
    match detector {
        "cwt" => (1000, 0),
        "scan" => (10, 6),
        _ => (3, 4),
    }
}

fn roc_png(
    path: &Path,
    g: &Group,
    level: f64,
    roc: &[RocRow],
    alpha: f64,
) -> Result<(), OutputError> {
    write_png(path, (900, 700), |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!("ROC at damage {:.1} % ({})", 100.0 * level, g.label),
                (FAMILY, 18),
            )
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..1.0, 0.0..1.02)
            .map_err(s)?;
        chart
            .configure_mesh()
            .x_desc("false-alarm rate")
            .y_desc("POD")
            .label_style((FAMILY, 14))
            .draw()
            .map_err(s)?;
        chart
            .draw_series(LineSeries::new(
                [(0.0, 0.0), (1.0, 1.0)],
                BLACK.mix(0.3).stroke_width(1),
            ))
            .map_err(s)?;
        chart
            .draw_series(LineSeries::new(
                [(alpha, 0.0), (alpha, 1.02)],
                BLACK.mix(0.5).stroke_width(1),
            ))
            .map_err(s)?;
        let rows: Vec<_> = g
            .rows
            .iter()
            .filter(|r| r.damage_level == level && r.noise_level > 0.0)
            .collect();
        for (k, r) in rows.iter().enumerate() {
            let c = series_colour(k);
            for detector in ["cwt", "scan", "matched_filter"] {
                let pts: Vec<(f64, f64)> = roc
                    .iter()
                    .filter(|p| p.scenario == r.scenario && p.detector == detector)
                    .map(|p| (p.false_alarm_rate, p.pod))
                    .collect();
                if pts.is_empty() {
                    continue;
                }
                let auc = roc
                    .iter()
                    .find(|p| p.scenario == r.scenario && p.detector == detector)
                    .map_or(f64::NAN, |p| p.auc);
                let (on, off) = dash_style(detector);
                let style = c.stroke_width(2);
                let series = if off == 0 {
                    chart.draw_series(LineSeries::new(pts, style))
                } else {
                    chart.draw_series(DashedLineSeries::new(pts, on, off, style))
                }
                .map_err(s)?;
                let name = match detector {
                    "cwt" => "paper's rule",
                    "scan" => "scan",
                    _ => "matched filter (bound)",
                };
                series
                    .label(format!(
                        "noise {:.2} %, {name}, AUC {auc:.3}",
                        100.0 * r.noise_level
                    ))
                    .legend(move |(x, y)| {
                        PathElement::new([(x, y), (x + 20, y)], c.stroke_width(2))
                    });
            }
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FAMILY, 12))
            .draw()
            .map_err(s)
    })
}

fn pod_model_png(path: &Path, g: &Group, fits: &[&PodModelRow]) -> Result<(), OutputError> {
    write_png(path, (900, 600), |root| {
        let top = 100.0 * sorted_levels(&g.rows).last().copied().unwrap_or(1.0);
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!("POD, MIL-HDBK-1823A hit/miss fits ({})", g.label),
                (FAMILY, 18),
            )
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..top.max(1e-9), 0.0..1.02)
            .map_err(s)?;
        chart
            .configure_mesh()
            .x_desc("damage (loss of section depth), %")
            .y_desc("POD")
            .label_style((FAMILY, 14))
            .draw()
            .map_err(s)?;
        chart
            .draw_series(LineSeries::new(
                [(0.0, 0.9), (top, 0.9)],
                BLACK.mix(0.5).stroke_width(1),
            ))
            .map_err(s)?;
        for (k, f) in fits.iter().enumerate() {
            let c = series_colour(k);
            let pts = g
                .rows
                .iter()
                .filter(|r| r.noise_index == f.noise_index && r.damage_level > 0.0)
                .map(|r| (100.0 * r.damage_level, r.pod));
            chart
                .draw_series(pts.map(|p| Circle::new(p, 4, c.filled())))
                .map_err(s)?;
            let a9095 = if f.a90_95.is_finite() {
                format!("a90/95 = {:.2} %", 100.0 * f.a90_95)
            } else {
                "no a90/95".to_string()
            };
            chart
                .draw_series(LineSeries::new(
                    f.curve.iter().map(|&(a, p, _)| (100.0 * a, p)),
                    c.stroke_width(2),
                ))
                .map_err(s)?
                .label(format!(
                    "noise {:.2} %: {} on {} level, {a9095}",
                    100.0 * f.noise_level,
                    f.link,
                    f.size_scale
                ))
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], c.stroke_width(2)));
            chart
                .draw_series(DashedLineSeries::new(
                    f.curve
                        .iter()
                        .filter(|(_, _, l)| l.is_finite())
                        .map(|&(a, _, l)| (100.0 * a, l)),
                    8,
                    5,
                    c.stroke_width(1),
                ))
                .map_err(s)?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FAMILY, 13))
            .draw()
            .map_err(s)
    })
}
