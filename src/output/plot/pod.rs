//! The POD figures of each (configuration, speed, location) group:
//!
//! - `pod_vs_damage_*`: POD against damage level, one line per noise level with its 95 %
//!   Clopper–Pearson band; d90 from `summary.parquet` in the legend as the table states it
//!   (a value, or a bound when the grid censors it) and, where interpolated, a diamond on
//!   the POD = 0.9 line; the axis zoomed to where POD rises;
//! - `detectability_map_*`: damage × noise cells coloured by POD, with the POD = 0.9 contour
//!   through each noise level's interpolated d90 (`summary.parquet`), and a triangle
//!   where d90 is below the grid (at or below the first damaged level).

use plotters::prelude::*;

use super::chart::{Axis, legend, line_chart, line_with_markers};
use super::data::{FigureData, Group};
use super::names::{group_stem, is_group_stem};
use super::style::{self, AXIS, LINE_FIGURE, MAP_FIGURE, TICK, axis_range, s};
use super::{Canvas, Figure, FigureKind};
use crate::detect::stats::{CrossingStatus, GridCrossing, POD_TARGET};

pub const CURVES: FigureKind = FigureKind {
    tables: &["detectability", "summary"],
    figures: curves,
    is_stem: |stem| is_group_stem(stem, "pod_vs_damage"),
};

pub const MAP: FigureKind = FigureKind {
    tables: &["detectability", "summary"],
    figures: maps,
    is_stem: |stem| is_group_stem(stem, "detectability_map"),
};

fn per_group<'b>(
    data: &'b FigureData<'_>,
    base: &str,
    size: (u32, u32),
    draw: fn(&Canvas, &FigureData, &Group) -> Result<(), String>,
) -> Vec<Figure<'b>> {
    data.groups()
        .into_iter()
        .map(|g| Figure {
            stem: group_stem(base, g.configuration_name(data), g.kmh, g.elements),
            size,
            draw: Box::new(move |root, _| draw(root, data, &g)),
        })
        .collect()
}

fn curves<'b>(data: &'b FigureData<'_>) -> Vec<Figure<'b>> {
    per_group(data, "pod_vs_damage", LINE_FIGURE, draw_curves)
}

fn maps<'b>(data: &'b FigureData<'_>) -> Vec<Figure<'b>> {
    per_group(data, "detectability_map", MAP_FIGURE, draw_map)
}

/// The d90 of a POD curve as the legend states it: the interpolated value, or the bound of a
/// censored one (`≤ 5 %` below the grid, `> 30 %` above it); never a number that is not one.
pub fn d90_text(c: &GridCrossing) -> String {
    let pct = |v: Option<f64>| v.map_or("?".to_string(), style::pct);
    match c.status {
        CrossingStatus::Interpolated => format!(
            "d90 = {} %",
            c.value
                .map_or("?".to_string(), |v| style::number(100.0 * v, 3))
        ),
        CrossingStatus::BelowGrid => format!("d90 ≤ {} % (below grid)", pct(c.upper_level)),
        CrossingStatus::AboveGrid => format!("d90 > {} % (above grid)", pct(c.lower_level)),
    }
}

/// The summary row's d90 of `g` at noise level `eps`.
fn d90_of<'d>(data: &'d FigureData, g: &Group, eps: f64) -> Option<&'d GridCrossing> {
    data.summary
        .iter()
        .find(|r| {
            r.configuration == g.configuration
                && r.speed_index == g.speed_index
                && r.location_index == g.location_index
                && r.noise_level.to_bits() == eps.to_bits()
        })
        .map(|r| &r.d90)
}

fn draw_curves(root: &Canvas, data: &FigureData, g: &Group) -> Result<(), String> {
    let levels = g.levels();
    let top = levels
        .last()
        .copied()
        .filter(|v| v.is_finite())
        .unwrap_or(1.0);
    // Zoomed to where POD rises: twice the largest level at which a curve first reaches
    // 0.99 (the whole grid when one never does).
    let risen = g
        .noise()
        .into_iter()
        .map(|eps| {
            levels
                .iter()
                .copied()
                .find(|&l| {
                    g.rows.iter().any(|r| {
                        r.noise_level.to_bits() == eps.to_bits()
                            && r.damage_level.to_bits() == l.to_bits()
                            && r.pod >= 0.99
                    })
                })
                .unwrap_or(top)
        })
        .fold(0.0, f64::max);
    let first = levels.get(1).copied().unwrap_or(top);
    let xmax = 100.0 * (2.0 * risen).max(first).min(top);
    let alpha = style::number(data.false_alarm_rate, 3);
    let title = format!("POD, {}, false-alarm rate {alpha}", g.label);
    let mut chart = line_chart(
        root,
        &title,
        &Axis {
            lo: 0.0,
            hi: xmax,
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
    let (x0, x1) = axis_range(0.0, xmax);
    chart
        .draw_series(DashedLineSeries::new(
            [(x0, POD_TARGET), (x1, POD_TARGET)],
            6,
            4,
            BLACK.mix(0.6).stroke_width(1),
        ))
        .map_err(s)?;
    let clip = |x: f64| x.clamp(x0, x1);
    for (k, eps) in g.noise().into_iter().enumerate() {
        let c = style::series_colour(k);
        let mut rs: Vec<_> = g
            .rows
            .iter()
            .filter(|r| r.noise_level.to_bits() == eps.to_bits())
            .filter(|r| r.damage_level.is_finite())
            .collect();
        rs.sort_by(|a, b| a.damage_level.total_cmp(&b.damage_level));
        let mut band: Vec<(f64, f64)> = rs
            .iter()
            .map(|r| (clip(100.0 * r.damage_level), r.pod_ci_high))
            .collect();
        band.extend(
            rs.iter()
                .rev()
                .map(|r| (clip(100.0 * r.damage_level), r.pod_ci_low)),
        );
        chart
            .draw_series([Polygon::new(band, c.mix(0.18).filled())])
            .map_err(s)?;
        let d90 = d90_of(data, g, eps);
        let label = format!(
            "noise {} %{}",
            style::pct(eps),
            d90.map(|d| format!(", {}", d90_text(d)))
                .unwrap_or_default()
        );
        let pts: Vec<(f64, f64)> = rs
            .iter()
            .map(|r| (100.0 * r.damage_level, r.pod))
            .filter(|&(x, _)| x <= x1 * (1.0 + 1e-9))
            .collect();
        line_with_markers(&mut chart, k, &pts, label)?;
        if let Some(v) = d90.and_then(|d| d.value).filter(|v| 100.0 * v <= x1) {
            chart
                .draw_series([EmptyElement::at((100.0 * v, POD_TARGET))
                    + Polygon::new([(0, -8), (6, 0), (0, 8), (-6, 0)], c.filled())
                    + PathElement::new(
                        [(0, -8), (6, 0), (0, 8), (-6, 0), (0, -8)],
                        BLACK.stroke_width(1),
                    )])
                .map_err(s)?;
        }
    }
    legend(&mut chart, SeriesLabelPosition::LowerRight)
}

/// `v` in cell coordinates of ascending `grid` (cell i centred on i), linear between
/// neighbours; `None` outside it.
fn cell_coordinate(grid: &[f64], v: f64) -> Option<f64> {
    let k = grid.windows(2).position(|w| w[0] <= v && v <= w[1])?;
    let (a, b) = (grid[k], grid[k + 1]);
    Some(k as f64 + if b > a { (v - a) / (b - a) } else { 0.0 })
}

/// An axis of `n` cells centred on 0, 1, … (ticks at whole cells: labels only there).
fn cell_axis(n: usize) -> std::ops::Range<f64> {
    -0.5..(n.max(1) as f64 - 0.5)
}

fn draw_map(root: &Canvas, data: &FigureData, g: &Group) -> Result<(), String> {
    let (width, _) = root.dim_in_pixel();
    let (main, bar) = root.split_horizontally(width - 110);
    let levels = g.levels();
    let noise = g.noise();
    let (nx, ny) = (levels.len(), noise.len());
    let title = format!("POD, damage × noise, {}", g.label);
    let (title, px) = super::maps::fitted_title(&main, &title, width);
    let mut chart = ChartBuilder::on(&main)
        .caption(title, (style::FAMILY, px))
        .margin(10)
        .x_label_area_size(55)
        .y_label_area_size(80)
        .build_cartesian_2d(cell_axis(nx), cell_axis(ny))
        .map_err(s)?;
    let label = |v: &[f64], x: f64| {
        let k = x.round();
        if (x - k).abs() < 1e-6 && k >= 0.0 {
            v.get(k as usize).map_or(String::new(), |&l| style::pct(l))
        } else {
            String::new()
        }
    };
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("damage (loss of section depth), %")
        .y_desc("noise level, %")
        .x_labels(nx.clamp(1, 12))
        .y_labels(ny.clamp(1, 12))
        .x_label_formatter(&|x| label(&levels, *x))
        .y_label_formatter(&|y| label(&noise, *y))
        .axis_desc_style((style::FAMILY, AXIS))
        .label_style((style::FAMILY, TICK))
        .draw()
        .map_err(s)?;
    let index = |v: &[f64], x: f64| v.iter().position(|&l| l.to_bits() == x.to_bits());
    let cells = g.rows.iter().filter_map(|r| {
        let i = index(&levels, r.damage_level)? as f64;
        let j = index(&noise, r.noise_level)? as f64;
        Some(Rectangle::new(
            [(i - 0.5, j - 0.5), (i + 0.5, j + 0.5)],
            style::sequential(r.pod).filled(),
        ))
    });
    chart.draw_series(cells).map_err(s)?;
    // The POD = 0.9 contour: each noise level's interpolated d90, in cell coordinates,
    // joined between neighbouring noise levels that both have one.
    let contour = RGBColor(230, 159, 0);
    let mut runs: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
    let mut below = Vec::new();
    for (j, &eps) in noise.iter().enumerate() {
        let d = d90_of(data, g, eps);
        match d.map(|d| (d.status, d.value, d.upper_level)) {
            Some((CrossingStatus::Interpolated, Some(v), _)) => {
                if let Some(x) = cell_coordinate(&levels, v) {
                    if let Some(r) = runs.last_mut() {
                        r.push((x, j as f64));
                    }
                    continue;
                }
            }
            Some((CrossingStatus::BelowGrid, _, Some(u))) => {
                if let Some(x) = cell_coordinate(&levels, u) {
                    below.push((x, j as f64));
                }
            }
            _ => {}
        }
        runs.push(Vec::new());
    }
    let mut first = true;
    for run in runs.iter().filter(|r| !r.is_empty()) {
        chart
            .draw_series(run.iter().map(|&p| Circle::new(p, 5, contour.filled())))
            .map_err(s)?;
        let drawn = chart
            .draw_series(LineSeries::new(run.clone(), contour.stroke_width(4)))
            .map_err(s)?;
        if first {
            drawn.label("POD = 0.9 (d90)").legend(move |(x, y)| {
                PathElement::new([(x, y), (x + 24, y)], contour.stroke_width(4))
            });
            first = false;
        }
    }
    if !below.is_empty() {
        chart
            .draw_series(
                below
                    .iter()
                    .map(|&p| TriangleMarker::new(p, 8, contour.stroke_width(3))),
            )
            .map_err(s)?
            .label("d90 ≤ this level (below grid)")
            .legend(move |(x, y)| TriangleMarker::new((x + 12, y), 7, contour.stroke_width(3)));
    }
    if !first || !below.is_empty() {
        legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    }
    super::maps::colour_bar(&bar, 0.0, 1.0, "POD", style::sequential)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn r13_legends_state_a_censored_d90_as_a_bound() {
        use crate::detect::crossing_on_damage_grid;
        let l = [0.0, 0.01, 0.02];
        let c = crossing_on_damage_grid(&l, &[0.05, 0.97, 1.0], POD_TARGET);
        assert_eq!(d90_text(&c), "d90 ≤ 1 % (below grid)");
        let c = crossing_on_damage_grid(&l, &[0.05, 0.5, 0.8], POD_TARGET);
        assert_eq!(d90_text(&c), "d90 > 2 % (above grid)");
        // (0.9 − 0.5) / (1 − 0.5) of the way from 1 % to 2 %.
        let c = crossing_on_damage_grid(&l, &[0.05, 0.5, 1.0], POD_TARGET);
        assert_eq!(d90_text(&c), "d90 = 1.8 %");
    }

    #[test]
    fn contour_points_are_placed_between_cells_linearly() {
        let grid = [0.0, 0.01, 0.02, 0.05];
        assert_eq!(cell_coordinate(&grid, 0.015), Some(1.5));
        assert_eq!(cell_coordinate(&grid, 0.035), Some(2.5));
        assert_eq!(cell_coordinate(&grid, 0.06), None);
    }
}
