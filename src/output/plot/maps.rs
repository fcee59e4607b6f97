//! Difference maps (the paper's Figures 5, 6 and 8): one figure per map of
//! `scalograms.parquet`, `difference_map_{kmh}kmh_el{label}_damage{d}pct_noise{e}pct`; and
//! [`draw_difference_map`], the same drawing for `driveby detect`'s maps.

use std::path::Path;

use plotters::prelude::*;

use super::data::FigureData;
use super::names::{after_place, file_pct, is_pct, place};
use super::style::{self, AXIS, LEGEND, MAP_FIGURE, TICK, Ticks, axis_range, s};
use super::{Canvas, CellLayers, Figure, FigureKind, PixelCell};
use crate::output::OutputError;
use crate::study::results::DifferenceMap;
use crate::wavelet::pseudo_frequency_hz;

/// The difference maps of `scalograms`.
pub const KIND: FigureKind = FigureKind {
    tables: &["scalograms", "detectability"],
    figures,
    is_stem,
};

fn figures<'b>(data: &'b FigureData<'_>) -> Vec<Figure<'b>> {
    data.maps
        .iter()
        .zip(&data.map_kmh)
        .map(|(m, &kmh)| Figure {
            stem: format!(
                "difference_map{}_damage{}pct_noise{}pct",
                place(kmh, &m.damage_elements),
                file_pct(m.damage_level),
                file_pct(m.noise_level)
            ),
            size: MAP_FIGURE,
            draw: Box::new(move |root, layers| draw(root, layers, &study_view(m, kmh))),
        })
        .collect()
}

fn is_stem(stem: &str) -> bool {
    let Some(tail) = stem.strip_prefix("difference_map").and_then(after_place) else {
        return false;
    };
    tail.strip_prefix("_damage")
        .and_then(|t| t.split_once("_noise"))
        .is_some_and(|(d, e)| is_pct(d) && is_pct(e))
}

/// What a difference-map plot shows: S × W `values` (row-major) over positions `x_m` (W)
/// and `scales` (S, samples), the pseudo-frequency axis at sampling period `dt_s`, the peak
/// (value, scale index, column) marked with a cross, and an optional vertical line.
pub struct MapView<'a> {
    pub title: String,
    pub x_desc: &'a str,
    pub x_m: &'a [f64],
    pub scales: &'a [f64],
    pub dt_s: f64,
    pub values: &'a [f64],
    pub peak: (f64, usize, usize),
    pub marker: Option<(f64, String)>,
}

fn study_view(map: &DifferenceMap, kmh: f64) -> MapView<'_> {
    let noise = if map.noise_level > 0.0 {
        format!(
            "{} % noise (realisation {})",
            style::pct(map.noise_level),
            map.realisation.unwrap_or(0)
        )
    } else {
        "0 % noise".to_string()
    };
    MapView {
        title: format!(
            "W(healthy) − W(damaged): {} % damage, {noise}, {} km/h",
            style::pct(map.damage_level),
            style::number(kmh, 4)
        ),
        x_desc: "front bogie position on the bridge, m",
        x_m: &map.bogie_x_m,
        scales: &map.scales,
        dt_s: map.dt_s,
        values: &map.values,
        peak: (map.peak_value, map.peak_scale_index, map.peak_column),
        marker: map.damage_x_m.is_finite().then(|| {
            (
                map.damage_x_m,
                format!("damage centre, x = {:.2} m", map.damage_x_m),
            )
        }),
    }
}

/// Draws a [`MapView`] into a PNG at `path` at [`super::DEFAULT_DPI`] (`driveby detect`'s
/// maps).
///
/// # Errors
/// A drawing or I/O failure, naming the file.
pub fn draw_difference_map(path: &Path, map: &MapView) -> Result<(), OutputError> {
    let fig = Figure {
        stem: String::new(),
        size: MAP_FIGURE,
        draw: Box::new(|root, layers| draw(root, layers, map)),
    };
    super::write_figure(path, &fig, super::FigureFormat::Png, super::DEFAULT_DPI)
}

/// Cell edges of points `c` (midpoints, extended by half a step at the ends).
pub(super) fn edges(c: &[f64]) -> Vec<f64> {
    let n = c.len();
    match n {
        0 => return vec![0.0, 1.0],
        1 => return vec![c[0] - 0.5, c[0] + 0.5],
        _ => {}
    }
    let mut e = Vec::with_capacity(n + 1);
    e.push(c[0] - 0.5 * (c[1] - c[0]));
    for k in 0..n - 1 {
        e.push(0.5 * (c[k] + c[k + 1]));
    }
    e.push(c[n - 1] + 0.5 * (c[n - 1] - c[n - 2]));
    e
}

/// A title in the largest font up to [`style::TITLE`] that fits `width` pixels.
pub(super) fn fitted_title<'t>(area: &Canvas, text: &'t str, width: u32) -> (&'t str, u32) {
    let size = (12..=style::TITLE)
        .rev()
        .find(|&px| {
            area.estimate_text_size(text, &TextStyle::from((style::FAMILY, px).into_font()))
                .is_ok_and(|(w, _)| w + 20 <= width)
        })
        .unwrap_or(12);
    (text, size)
}

fn draw(root: &Canvas, layers: &mut CellLayers, map: &MapView) -> Result<(), String> {
    let (width, _) = root.dim_in_pixel();
    let (main, bar) = root.split_horizontally(width - 110);
    let w = map.x_m.len();
    let nscales = map.scales.len();
    let xe = edges(map.x_m);
    let ye = edges(map.scales);
    let cells_ok = w > 0 && nscales > 0 && map.values.len() == w * nscales;
    let vmax = map
        .values
        .iter()
        .filter(|v| v.is_finite())
        .fold(0.0f64, |m, v| m.max(v.abs()));
    let scale = if vmax > 0.0 { vmax } else { 1.0 };
    let (x0, x1) = axis_range(xe[0], xe[xe.len() - 1]);
    let (y0, y1) = axis_range(ye[0], ye[ye.len() - 1]);
    let dt = map.dt_s;
    let (title, px) = fitted_title(&main, &map.title, width);
    let (xt, yt) = (Ticks::new(x0, x1, 10), Ticks::new(y0, y1, 10));
    let mut chart = ChartBuilder::on(&main)
        .caption(title, (style::FAMILY, px))
        .margin(10)
        .x_label_area_size(55)
        .y_label_area_size(70)
        .right_y_label_area_size(75)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(s)?
        .set_secondary_coord(x0..x1, y0..y1);
    chart
        .configure_mesh()
        .disable_mesh()
        .x_labels(10)
        .y_labels(10)
        .x_desc(xt.title(map.x_desc))
        .y_desc(yt.title("scale s, samples"))
        .x_label_formatter(&|v| xt.label(*v))
        .y_label_formatter(&|v| yt.label(*v))
        .axis_desc_style((style::FAMILY, AXIS))
        .label_style((style::FAMILY, TICK))
        .draw()
        .map_err(s)?;
    chart
        .configure_secondary_axes()
        .y_labels(10)
        .y_desc("pseudo-frequency F = 0.25/(s·Δ), Hz")
        .y_label_formatter(&|v| style::number(pseudo_frequency_hz(*v, dt), 3))
        .axis_desc_style((style::FAMILY, AXIS))
        .label_style((style::FAMILY, TICK))
        .draw()
        .map_err(s)?;
    if cells_ok {
        // A run of equal colour in a row is one cell (the same picture, fewer shapes),
        // handed to the renderer as a cell layer in plotters' pixel coordinates.
        let mut cells = Vec::new();
        for si in 0..nscales {
            let row = &map.values[si * w..(si + 1) * w];
            let mut j = 0;
            while j < w {
                let c = style::diverging(row[j] / scale);
                let mut k = j + 1;
                while k < w && style::diverging(row[k] / scale) == c {
                    k += 1;
                }
                cells.push(PixelCell::between(
                    chart.backend_coord(&(xe[j], ye[si])),
                    chart.backend_coord(&(xe[k], ye[si + 1])),
                    c,
                ));
                j = k;
            }
        }
        layers.push(&main, cells)?;
    }
    if let Some((x, label)) = &map.marker {
        chart
            .draw_series(LineSeries::new([(*x, y0), (*x, y1)], BLACK.stroke_width(2)))
            .map_err(s)?
            .label(label)
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK.stroke_width(2)));
    }
    let (peak_value, peak_scale, peak_column) = map.peak;
    if let (Some(&px), Some(&py)) = (map.x_m.get(peak_column), map.scales.get(peak_scale)) {
        chart
            .draw_series([Cross::new((px, py), 8, GREEN.stroke_width(3))])
            .map_err(s)?
            .label(format!(
                "max |Δ| = {} at x = {:.2} m, s = {} ({} Hz)",
                style::number(peak_value, 3),
                px,
                style::number(py, 3),
                style::number(pseudo_frequency_hz(py, dt), 3)
            ))
            .legend(|(x, y)| Cross::new((x + 10, y), 6, GREEN.stroke_width(3)));
    }
    super::chart::legend(&mut chart, SeriesLabelPosition::LowerRight)?;
    colour_bar(&bar, -scale, scale, "ΔW", |v| style::diverging(v / scale))
}

/// A vertical colour bar from `lo` to `hi` (decimal labels; a power of ten in its title).
pub(super) fn colour_bar(
    area: &Canvas,
    lo: f64,
    hi: f64,
    desc: &str,
    colour: impl Fn(f64) -> RGBColor,
) -> Result<(), String> {
    let (lo, hi) = axis_range(lo, hi);
    let t = Ticks::new(lo, hi, 8);
    let area = area
        .titled(&t.title(desc), (style::FAMILY, LEGEND))
        .map_err(s)?;
    let mut chart = ChartBuilder::on(&area)
        .margin_top(14)
        .margin_bottom(44)
        .margin_right(5)
        .y_label_area_size(62)
        .build_cartesian_2d(0.0..1.0, lo..hi)
        .map_err(s)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_labels(8)
        .y_label_formatter(&|v| t.label(*v))
        .label_style((style::FAMILY, TICK))
        .draw()
        .map_err(s)?;
    let n = 100;
    let step = (hi - lo) / n as f64;
    chart
        .draw_series((0..n).map(|k| {
            let a = lo + k as f64 * step;
            Rectangle::new([(0.0, a), (1.0, a + step)], colour(a + 0.5 * step).filled())
        }))
        .map_err(s)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cell_edges_are_midpoints_extended_by_half_a_step() {
        assert_eq!(edges(&[10.0, 20.0, 40.0]), vec![5.0, 15.0, 30.0, 50.0]);
        assert_eq!(edges(&[3.0]), vec![2.5, 3.5]);
        assert_eq!(edges(&[]), vec![0.0, 1.0]);
    }

    /// A difference map as a cell layer is the figure its cells drawn as plotters
    /// rectangles make: the same SVG, the same pixels.
    #[test]
    fn a_map_drawn_as_a_cell_layer_is_the_map_drawn_as_rectangles() {
        let (w, ns) = (97, 9);
        let x_m: Vec<f64> = (0..w).map(|j| 0.21 * j as f64 - 1.3).collect();
        let scales: Vec<f64> = (0..ns).map(|s| 10.0 + 5.0 * s as f64).collect();
        let values: Vec<f64> = (0..w * ns)
            .map(|i| ((i % w) as f64 * 0.13).sin() * (1.0 + (i / w) as f64) - 0.4)
            .collect();
        let map = MapView {
            title: "a test map".into(),
            x_desc: "x, m",
            x_m: &x_m,
            scales: &scales,
            dt_s: 1e-3,
            values: &values,
            peak: (9.6, 8, 12),
            marker: Some((5.0, "damage".into())),
        };
        let layered = super::super::render::draw_svg(MAP_FIGURE, |r, l| draw(r, l, &map)).unwrap();
        let reference =
            super::super::render::draw_svg_as_rectangles(MAP_FIGURE, |r, l| draw(r, l, &map))
                .unwrap();
        assert!(
            reference.matches("<path ").count() > 50,
            "the cells are drawn"
        );
        assert_eq!(layered.svg(), reference);
        let png = layered
            .encode(super::super::FigureFormat::Png, 150)
            .unwrap();
        let plain =
            super::super::render::encode(&reference, super::super::FigureFormat::Png, 150).unwrap();
        assert_eq!(png, plain, "the same PNG bytes");
    }

    #[test]
    fn map_names_carry_speed_elements_damage_and_noise() {
        assert!(is_stem(
            "difference_map_120kmh_el22-23_damage10pct_noise0pct"
        ));
        assert!(is_stem(
            "difference_map_80.5kmh_el22-23+50-51_damage0.9pct_noise1pct"
        ));
        assert!(!is_stem("difference_map_120kmh_el22-23_damage10pct"));
        assert!(!is_stem(
            "difference_map_120kmh_el22-23_damagepct_noise0pct"
        ));
    }
}
