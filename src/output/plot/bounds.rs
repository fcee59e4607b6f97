//! The figures of the detection limits (issue 12), per (configuration, speed, location)
//! group, drawn from their own tables:
//!
//! - `roc_*` (`roc.parquet`): the ROC at one damage level (where the paper's rule's POD at
//!   the group's highest noise level is nearest ½, `roc_level`) for every noise level > 0 —
//!   the paper's rule (solid), the scan (dashed) and the
//!   matched-filter bound (dotted), one colour per noise level, the area under each curve in
//!   the legend, the chance line and the study's false-alarm rate;
//! - `pod_model_*` (`pod_model_curves.parquet`): per noise level > 0, the Monte Carlo POD of
//!   the paper's rule (markers, `detectability.parquet`), the chosen MIL-HDBK-1823A hit/miss
//!   fit (solid) and its 95 % lower bound (dashed), a90/95 in the legend.

use plotters::prelude::*;

use super::chart::{Axis, legend, line_chart};
use super::data::{Cols, FigureData, Group};
use super::names::{group_stem, is_group_stem};
use super::style::{self, LINE_FIGURE, axis_range, s};
use super::{Canvas, Figure, FigureKind};
use crate::detect::stats::POD_TARGET;
use crate::output::table::Table;

pub const ROC: FigureKind = FigureKind {
    tables: &["detectability", "summary", "roc"],
    figures: roc_figures,
    is_stem: |stem| is_group_stem(stem, "roc"),
};

pub const POD_MODEL: FigureKind = FigureKind {
    tables: &["detectability", "summary", "pod_model_curves"],
    figures: pod_model_figures,
    is_stem: |stem| is_group_stem(stem, "pod_model"),
};

/// One point of a ROC curve (`roc.parquet`).
struct RocPoint {
    scenario: usize,
    detector: String,
    false_alarm_rate: f64,
    pod: f64,
    auc: f64,
}

fn roc_points(t: &Table) -> Result<Vec<RocPoint>, String> {
    let v = Cols { name: "roc", t };
    let (scenario, detector) = (v.usizes("scenario")?, v.strs("detector")?);
    let (far, pod, auc) = (v.f64s("false_alarm_rate")?, v.f64s("pod")?, v.f64s("auc")?);
    Ok((0..t.rows())
        .map(|i| RocPoint {
            scenario: scenario[i],
            detector: detector[i].clone(),
            false_alarm_rate: far[i],
            pod: pod[i],
            auc: auc[i],
        })
        .collect())
}

/// The damaged level the ROC figure shows ([`roc_level`] of the group's rows).
fn chosen_level(g: &Group) -> Option<f64> {
    roc_level(
        g.rows
            .iter()
            .map(|r| (r.damage_level, r.noise_level, r.pod)),
    )
}

/// Of (damage level, noise level, POD of the paper's rule) rows, the damaged level where
/// the rule is least sure at the highest noise level: its POD there nearest ½ (the lower
/// level on a tie), so that the hardest noise level's curve lies mid-way between chance
/// and certainty and the others show how far above it they are. (At a level where every
/// noise level detects nearly always, every curve is the unit step and the figure says
/// nothing: the middle of bowe2015's grid, 16 %, was such a level.) The middle damaged
/// level when no row has noise or a POD.
fn roc_level(rows: impl Iterator<Item = (f64, f64, f64)>) -> Option<f64> {
    let rows: Vec<(f64, f64, f64)> = rows.filter(|r| r.0 > 0.0).collect();
    let top = rows
        .iter()
        .map(|r| r.1)
        .filter(|&e| e > 0.0)
        .max_by(f64::total_cmp);
    let nearest = top.and_then(|top| {
        rows.iter()
            .filter(|r| r.1 == top && r.2.is_finite())
            .min_by(|a, b| {
                let d = |r: &&(f64, f64, f64)| (r.2 - 0.5).abs();
                d(a).total_cmp(&d(b)).then(a.0.total_cmp(&b.0))
            })
            .map(|r| r.0)
    });
    nearest.or_else(|| {
        let damaged = super::data::sorted(rows.iter().map(|r| r.0));
        damaged.get(damaged.len() / 2).copied()
    })
}

fn roc_figures<'b>(data: &'b FigureData<'_>) -> Vec<Figure<'b>> {
    let Some(table) = data.tables.get("roc").filter(|t| t.rows() > 0) else {
        return Vec::new();
    };
    data.groups()
        .into_iter()
        .filter_map(|g| {
            let level = chosen_level(&g)?;
            Some(Figure {
                stem: group_stem("roc", g.configuration_name(data), g.kmh, g.elements),
                size: LINE_FIGURE,
                draw: Box::new(move |root, _| draw_roc(root, data, table, &g, level)),
            })
        })
        .collect()
}

/// The legend's name of a detector's line style key.
fn detector_name(detector: &str) -> &'static str {
    match detector {
        "cwt" => "paper's rule",
        "scan" => "scan",
        _ => "matched filter (bound)",
    }
}

/// A detector's name in a noise level's list of AUCs.
fn detector_short_name(detector: &str) -> &'static str {
    match detector {
        "cwt" => "rule",
        "scan" => "scan",
        _ => "bound",
    }
}

/// A detector's line style in the legend's 24-pixel key, as the curves draw it: solid,
/// dashed 10 / 6 (drawn as 10 / 4 / 10), dotted 3 / 4; four segments (x from, x to), the
/// unused ones of zero length (butt caps: nothing drawn).
fn line_key(detector: &str) -> [(i32, i32); 4] {
    match detector {
        "cwt" => [(0, 24), (24, 24), (24, 24), (24, 24)],
        "scan" => [(0, 10), (14, 24), (24, 24), (24, 24)],
        _ => [(0, 3), (7, 10), (14, 17), (21, 24)],
    }
}

fn draw_roc(
    root: &Canvas,
    data: &FigureData,
    table: &Table,
    g: &Group,
    level: f64,
) -> Result<(), String> {
    let points = roc_points(table)?;
    let title = format!("ROC at damage {} % ({})", style::pct(level), g.label);
    let mut chart = line_chart(
        root,
        &title,
        &Axis {
            lo: 0.0,
            hi: 1.0,
            desc: "false-alarm rate",
            labels: 11,
        },
        &Axis {
            lo: 0.0,
            hi: 1.02,
            desc: "POD",
            labels: 11,
        },
    )?;
    let grey = BLACK.mix(0.35).stroke_width(1);
    chart
        .draw_series(LineSeries::new([(0.0, 0.0), (1.0, 1.0)], grey))
        .map_err(s)?;
    let alpha = data.false_alarm_rate;
    if alpha.is_finite() {
        chart
            .draw_series(DashedLineSeries::new(
                [(alpha, 0.0), (alpha, 1.02)],
                6,
                4,
                grey,
            ))
            .map_err(s)?;
    }
    let rows: Vec<_> = g
        .rows
        .iter()
        .filter(|r| r.damage_level.to_bits() == level.to_bits() && r.noise_level > 0.0)
        .collect();
    // The legend: one key per line style (black), then one entry per noise level with the
    // AUC of each detector (15 entries before, which hid the curves they described).
    let key = BLACK.stroke_width(2);
    for detector in ["cwt", "scan", "matched_filter"] {
        let has = rows.iter().any(|r| {
            points
                .iter()
                .any(|p| p.scenario == r.scenario && p.detector == detector)
        });
        if !has {
            continue;
        }
        let dashes = line_key(detector);
        chart
            .draw_series(LineSeries::new(Vec::<(f64, f64)>::new(), key))
            .map_err(s)?
            .label(detector_name(detector))
            .legend(move |(x, y)| {
                let seg = |k: usize| PathElement::new([(dashes[k].0, 0), (dashes[k].1, 0)], key);
                EmptyElement::at((x, y)) + seg(0) + seg(1) + seg(2) + seg(3)
            });
    }
    for (k, r) in rows.iter().enumerate() {
        let c = style::series_colour(k);
        let mut aucs = Vec::new();
        for detector in ["cwt", "scan", "matched_filter"] {
            let pts: Vec<(f64, f64)> = points
                .iter()
                .filter(|p| p.scenario == r.scenario && p.detector == detector)
                .map(|p| (p.false_alarm_rate, p.pod))
                .filter(|(x, y)| x.is_finite() && y.is_finite())
                .collect();
            if pts.is_empty() {
                continue;
            }
            let auc = points
                .iter()
                .find(|p| p.scenario == r.scenario && p.detector == detector)
                .map_or(f64::NAN, |p| p.auc);
            aucs.push(format!(
                "{} {}",
                detector_short_name(detector),
                style::number(auc, 3)
            ));
            let style = c.stroke_width(2);
            match detector {
                "cwt" => chart.draw_series(LineSeries::new(pts, style)),
                "scan" => chart.draw_series(DashedLineSeries::new(pts, 10, 6, style)),
                _ => chart.draw_series(DashedLineSeries::new(pts, 3, 4, style)),
            }
            .map_err(s)?;
        }
        if !aucs.is_empty() {
            chart
                .draw_series(LineSeries::new(Vec::<(f64, f64)>::new(), c.stroke_width(2)))
                .map_err(s)?
                .label(format!(
                    "noise {} %: AUC {}",
                    style::pct(r.noise_level),
                    aucs.join(", ")
                ))
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 24, y)], c.stroke_width(2)));
        }
    }
    legend(&mut chart, SeriesLabelPosition::LowerRight)
}

/// One fitted curve of `pod_model_curves.parquet`: its group keys, legend data and points.
struct Curve {
    variability: String,
    speed_index: usize,
    location_index: usize,
    noise_index: usize,
    /// `cwt` (the paper's rule) or `scan`.
    detector: String,
    noise_level: f64,
    label: String,
    points: Vec<(f64, f64, f64)>,
}

fn curves(t: &Table) -> Result<Vec<Curve>, String> {
    let v = Cols {
        name: "pod_model_curves",
        t,
    };
    let (var, si, li, ni, det) = (
        v.strs("variability")?,
        v.usizes("speed_index")?,
        v.usizes("location_index")?,
        v.usizes("noise_index")?,
        v.strs("detector")?,
    );
    let (noise, link, scale) = (
        v.f64s("noise_level")?,
        v.strs("link")?,
        v.strs("size_scale")?,
    );
    let (a9095, level, pod, lower) = (
        v.f64s("a90_95")?,
        v.f64s("damage_level")?,
        v.f64s("pod")?,
        v.f64s("pod_lower95")?,
    );
    let mut out: Vec<Curve> = Vec::new();
    for i in 0..t.rows() {
        // Every key, the detector's included: the paper's rule's and the scan's curves of
        // one noise level are two curves (one polyline would join the end of the first to
        // the start of the second).
        let key = (var[i].as_str(), si[i], li[i], ni[i], det[i].as_str());
        let same = out.last().is_some_and(|c| {
            (
                c.variability.as_str(),
                c.speed_index,
                c.location_index,
                c.noise_index,
                c.detector.as_str(),
            ) == key
        });
        if !same {
            let a = if a9095[i].is_finite() {
                format!("a90/95 = {} %", style::number(100.0 * a9095[i], 3))
            } else {
                "no a90/95".to_string()
            };
            out.push(Curve {
                variability: var[i].clone(),
                speed_index: key.1,
                location_index: key.2,
                noise_index: key.3,
                detector: det[i].clone(),
                noise_level: noise[i],
                label: format!("{} on {} level, {a}", link[i], scale[i]),
                points: Vec::new(),
            });
        }
        let c = out.last_mut().expect("pushed above");
        c.points.push((level[i], pod[i], lower[i]));
    }
    Ok(out)
}

fn pod_model_figures<'b>(data: &'b FigureData<'_>) -> Vec<Figure<'b>> {
    let Some(table) = data.tables.get("pod_model_curves").filter(|t| t.rows() > 0) else {
        return Vec::new();
    };
    data.groups()
        .into_iter()
        .map(|g| Figure {
            stem: group_stem("pod_model", g.configuration_name(data), g.kmh, g.elements),
            size: LINE_FIGURE,
            draw: Box::new(move |root, _| draw_pod_model(root, data, table, &g)),
        })
        .collect()
}

fn draw_pod_model(
    root: &Canvas,
    data: &FigureData,
    table: &Table,
    g: &Group,
) -> Result<(), String> {
    let name = data
        .configurations
        .get(g.configuration)
        .map_or("", String::as_str);
    // The paper's rule's fits over its Monte Carlo points (the scan's are in
    // pod_model.parquet and pod_model_curves.parquet).
    let fits: Vec<Curve> = curves(table)?
        .into_iter()
        .filter(|c| {
            c.variability == name
                && c.speed_index == g.speed_index
                && c.location_index == g.location_index
                && c.detector == "cwt"
        })
        .collect();
    let top = g
        .levels()
        .last()
        .copied()
        .filter(|v| v.is_finite() && *v > 0.0)
        .unwrap_or(1.0);
    let title = format!(
        "POD of the paper's rule, MIL-HDBK-1823A hit/miss fits ({})",
        g.label
    );
    let mut chart = line_chart(
        root,
        &title,
        &Axis {
            lo: 0.0,
            hi: 100.0 * top,
            desc: "damage (loss of section depth), %",
            labels: 10,
        },
        &Axis {
            lo: 0.0,
            hi: 1.02,
            desc: "POD",
            labels: 11,
        },
    )?;
    let (x0, x1) = axis_range(0.0, 100.0 * top);
    chart
        .draw_series(DashedLineSeries::new(
            [(x0, POD_TARGET), (x1, POD_TARGET)],
            6,
            4,
            BLACK.mix(0.6).stroke_width(1),
        ))
        .map_err(s)?;
    for (k, f) in fits.iter().enumerate() {
        let c = style::series_colour(k);
        let mc: Vec<(f64, f64)> = g
            .rows
            .iter()
            .filter(|r| r.noise_index == f.noise_index && r.damage_level > 0.0)
            .map(|r| (100.0 * r.damage_level, r.pod))
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .collect();
        chart
            .draw_series(mc.iter().map(|&p| Circle::new(p, 5, c.filled())))
            .map_err(s)?;
        let fit: Vec<(f64, f64)> = f
            .points
            .iter()
            .map(|&(a, p, _)| (100.0 * a, p))
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .collect();
        chart
            .draw_series(LineSeries::new(fit, c.stroke_width(2)))
            .map_err(s)?
            .label(format!(
                "noise {} %: {}",
                style::pct(f.noise_level),
                f.label
            ))
            .legend(move |(x, y)| {
                EmptyElement::at((x, y))
                    + PathElement::new([(0, 0), (24, 0)], c.stroke_width(2))
                    + Circle::new((12, 0), 5, c.filled())
            });
        let lower: Vec<(f64, f64)> = f
            .points
            .iter()
            .map(|&(a, _, l)| (100.0 * a, l))
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .collect();
        chart
            .draw_series(DashedLineSeries::new(lower, 8, 5, c.stroke_width(1)))
            .map_err(s)?;
    }
    legend(&mut chart, SeriesLabelPosition::LowerRight)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::table::Column;

    #[test]
    fn the_roc_is_drawn_where_the_noisiest_level_is_least_sure() {
        // bowe2015's POD at 5 % noise (and a lower noise level saturated early).
        let pods5 = [0.042, 0.065, 0.171, 0.5, 0.875, 0.993, 1.0];
        let rows = |pods: &[f64]| -> Vec<(f64, f64, f64)> {
            pods.iter()
                .enumerate()
                .flat_map(|(k, &p)| {
                    let level = k as f64 / 100.0;
                    [
                        (level, 0.02, (p * 4.0).min(1.0)),
                        (level, 0.05, p),
                        (level, 0.0, 1.0),
                    ]
                })
                .collect()
        };
        assert_eq!(roc_level(rows(&pods5).into_iter()), Some(0.03));
        // A tie goes to the lower level; the healthy control is never chosen; NaN is skipped.
        let tie = [0.5, 0.6, 0.4, f64::NAN, 0.9];
        assert_eq!(roc_level(rows(&tie).into_iter()), Some(0.01));
        // No noise: the middle damaged level (of 1 … 6 %), as before.
        let quiet: Vec<(f64, f64, f64)> = (0..=6).map(|k| (k as f64 / 100.0, 0.0, 1.0)).collect();
        assert_eq!(roc_level(quiet.into_iter()), Some(0.04));
        assert_eq!(roc_level(std::iter::empty()), None);
    }

    #[test]
    fn the_stems_of_these_figures_carry_their_group() {
        assert!((ROC.is_stem)("roc_120kmh_el22-23"));
        assert!((POD_MODEL.is_stem)("pod_model_120kmh_el22-23"));
        assert!(!(ROC.is_stem)("pod_model_120kmh_el22-23"));
        assert!(!(POD_MODEL.is_stem)("pod_vs_damage_120kmh_el22-23"));
    }

    /// Consecutive rows of one (configuration, speed, location, noise, detector) make one
    /// curve, with its legend from the first row: the paper's rule's and the scan's curves
    /// of one noise level are two.
    #[test]
    fn curves_are_cut_where_their_keys_change() {
        let n = 5;
        let t = Table::new()
            .with("variability", Column::Str(vec!["none".into(); n]))
            .with("speed_index", Column::I64(vec![0; n]))
            .with("location_index", Column::I64(vec![0; n]))
            .with("noise_index", Column::I64(vec![1, 1, 1, 1, 1]))
            .with(
                "detector",
                Column::Str(
                    ["cwt", "cwt", "cwt", "scan", "scan"]
                        .map(String::from)
                        .to_vec(),
                ),
            )
            .with("noise_level", Column::F64(vec![0.01; n]))
            .with("link", Column::Str(vec!["logit".into(); n]))
            .with("size_scale", Column::Str(vec!["log".into(); n]))
            .with(
                "a90_95",
                Column::OptF64(vec![Some(0.1), Some(0.1), Some(0.1), None, None]),
            )
            .with("damage_level", Column::F64(vec![0.0, 0.1, 0.2, 0.0, 0.2]))
            .with("pod", Column::F64(vec![0.05, 0.5, 0.95, 0.05, 0.6]))
            .with(
                "pod_lower95",
                Column::OptF64(vec![None, Some(0.4), Some(0.9), None, Some(0.5)]),
            );
        let c = curves(&t).unwrap();
        assert_eq!(c.len(), 2);
        assert_eq!(c[0].points.len(), 3);
        assert_eq!(c[1].points.len(), 2);
        assert!(c[0].label.contains("a90/95 = 10 %"), "{}", c[0].label);
        assert!(c[1].label.contains("no a90/95"));
        assert!(c[0].points[0].2.is_nan());
    }
}
