//! PNG plots of a study (plotters, bitmap backend, DejaVu Sans shipped in `assets/`):
//!
//! - difference maps (the paper's Figures 5, 6 and 8): front bogie position on the bridge ×
//!   scale (right axis: pseudo-frequency F = F_c/(s·Δ), paper Eq. 6), colour = coefficient
//!   difference W(baseline) − W(damaged) on a diverging scale symmetric about 0; a vertical
//!   line at the damage centre and a cross at the maximum |difference|;
//! - maximum difference vs damage level, noise-free (Figure 7);
//! - POD vs damage level per noise level with the 95 % Clopper–Pearson band;
//! - a damage × noise detectability map (colour = POD);
//! - the ROC and the MIL-HDBK-1823A POD fits of issue 12 (`plot/bounds.rs`);
//! - with several variability configurations: those three per configuration (its name in the
//!   title and the file name), and d90 per configuration at each noise level.
//!
//! Each PNG is drawn into a temporary file beside its destination and renamed into place.

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontStyle;

mod bounds;

use super::OutputError;
use crate::detect::stats::CrossingStatus;
use crate::model::mps_to_kmh;
use crate::study::Study;
use crate::study::results::{DifferenceMap, ScenarioRow, StudyResults, SummaryRow};
use crate::wavelet::pseudo_frequency_hz;

/// DejaVu Sans 2.37 (Debian `fonts-dejavu-core`; licence in `assets/DejaVuSans-LICENSE.txt`).
static FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");
const FAMILY: &str = "sans-serif";
static FONT_ONCE: Once = Once::new();

fn register_font() {
    FONT_ONCE.call_once(|| {
        // The bytes are a valid TrueType font checked into the repository; failure to parse
        // them is a build defect, caught by the plot tests.
        let _ = plotters::style::register_font(FAMILY, FontStyle::Normal, FONT);
    });
}

type Root<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

/// Draws into a temporary PNG beside `path`, then renames it into place.
fn write_png<F>(path: &Path, size: (u32, u32), draw: F) -> Result<(), OutputError>
where
    F: FnOnce(&Root) -> Result<(), String>,
{
    register_font();
    let io = |source| OutputError::Io {
        path: path.to_path_buf(),
        source,
    };
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let tmp = tempfile::Builder::new()
        .prefix(".driveby-partial-")
        .suffix(".png")
        .tempfile_in(dir)
        .map_err(io)?;
    let tmp_path = tmp.path().to_path_buf();
    let fmt = |message: String| OutputError::Format {
        path: path.to_path_buf(),
        message,
    };
    {
        let root = BitMapBackend::new(&tmp_path, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| fmt(e.to_string()))?;
        draw(&root).map_err(fmt)?;
        root.present().map_err(|e| fmt(e.to_string()))?;
    }
    super::table::publish_permissions(tmp.as_file()).map_err(io)?;
    tmp.persist(path).map_err(|e| io(e.error))?;
    Ok(())
}

fn s<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

/// Diverging blue–white–red colour of `v` in [−1, 1].
fn diverging(v: f64) -> RGBColor {
    let v = v.clamp(-1.0, 1.0);
    let (r, g, b) = if v >= 0.0 {
        (1.0, 1.0 - v, 1.0 - v)
    } else {
        (1.0 + v, 1.0 + v, 1.0)
    };
    RGBColor((r * 255.0) as u8, (g * 255.0) as u8, (b * 255.0) as u8)
}

/// Sequential colour of `v` in [0, 1] (white → dark blue).
fn sequential(v: f64) -> RGBColor {
    let v = v.clamp(0.0, 1.0);
    let lerp = |a: f64, b: f64| (a + (b - a) * v) as u8;
    RGBColor(lerp(255.0, 8.0), lerp(255.0, 48.0), lerp(229.0, 107.0))
}

/// Cell edges of points `c` (midpoints, extended by half a step at the ends).
fn edges(c: &[f64]) -> Vec<f64> {
    let n = c.len();
    if n == 1 {
        return vec![c[0] - 0.5, c[0] + 0.5];
    }
    let mut e = Vec::with_capacity(n + 1);
    e.push(c[0] - 0.5 * (c[1] - c[0]));
    for k in 0..n - 1 {
        e.push(0.5 * (c[k] + c[k + 1]));
    }
    e.push(c[n - 1] + 0.5 * (c[n - 1] - c[n - 2]));
    e
}

/// A difference map (Figures 5, 6, 8).
///
/// # Errors
/// A drawing or I/O failure, naming the file.
pub fn difference_map_png(path: &Path, map: &DifferenceMap) -> Result<(), OutputError> {
    let noise = if map.noise_level > 0.0 {
        format!(
            "{:.2} % noise, realisation {}",
            100.0 * map.noise_level,
            map.realisation.unwrap_or(0)
        )
    } else {
        "0 % noise".to_string()
    };
    let title = format!(
        "W(healthy) − W(damaged), front bogie: {:.0} % damage, {noise}, {:.0} km/h",
        100.0 * map.damage_level,
        mps_to_kmh(map.speed_mps)
    );
    draw_difference_map(
        path,
        &MapView {
            title,
            x_desc: "front bogie position on the bridge, m",
            x_m: &map.bogie_x_m,
            scales: &map.scales,
            dt_s: map.dt_s,
            values: &map.values,
            peak: (map.peak_value, map.peak_scale_index, map.peak_column),
            marker: Some((
                map.damage_x_m,
                format!("damage centre x = {:.2} m", map.damage_x_m),
            )),
        },
    )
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

/// Draws a [`MapView`] (the study's maps and `driveby detect`'s).
///
/// # Errors
/// A drawing or I/O failure, naming the file.
pub fn draw_difference_map(path: &Path, map: &MapView) -> Result<(), OutputError> {
    write_png(path, (1000, 600), |root| {
        let (main, bar) = root.split_horizontally(880);
        let w = map.x_m.len();
        let xe = edges(map.x_m);
        let ye = edges(map.scales);
        let vmax = map.values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let scale = if vmax > 0.0 { vmax } else { 1.0 };
        let (y0, y1) = (ye[0], ye[ye.len() - 1]);
        let dt = map.dt_s;
        let mut chart = ChartBuilder::on(&main)
            .caption(&map.title, (FAMILY, 18))
            .margin(10)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .right_y_label_area_size(60)
            .build_cartesian_2d(xe[0]..xe[w], y0..y1)
            .map_err(s)?
            .set_secondary_coord(xe[0]..xe[w], y0..y1);
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(map.x_desc)
            .y_desc("scale s, samples")
            .label_style((FAMILY, 14))
            .draw()
            .map_err(s)?;
        chart
            .configure_secondary_axes()
            .y_desc("pseudo-frequency F = 0.25/(s·Δ), Hz")
            .y_label_formatter(&|v| format!("{:.1}", pseudo_frequency_hz(*v, dt)))
            .label_style((FAMILY, 14))
            .draw()
            .map_err(s)?;
        let cells = (0..map.scales.len()).flat_map(|si| {
            let xe = &xe;
            let ye = &ye;
            (0..w).map(move |j| {
                let v = map.values[si * w + j] / scale;
                Rectangle::new(
                    [(xe[j], ye[si]), (xe[j + 1], ye[si + 1])],
                    diverging(v).filled(),
                )
            })
        });
        chart.draw_series(cells).map_err(s)?;
        if let Some((x, label)) = &map.marker {
            chart
                .draw_series(LineSeries::new([(*x, y0), (*x, y1)], BLACK.stroke_width(2)))
                .map_err(s)?
                .label(label)
                .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK.stroke_width(2)));
        }
        let (peak_value, peak_scale, peak_column) = map.peak;
        let (px, py) = (map.x_m[peak_column], map.scales[peak_scale]);
        chart
            .draw_series([Cross::new((px, py), 8, GREEN.stroke_width(3))])
            .map_err(s)?
            .label(format!(
                "max |Δ| = {:.3e} at x = {:.2} m, s = {:.1} ({:.2} Hz)",
                peak_value,
                px,
                py,
                pseudo_frequency_hz(py, dt)
            ))
            .legend(|(x, y)| Cross::new((x + 10, y), 6, GREEN.stroke_width(3)));
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .background_style(WHITE.mix(0.7))
            .border_style(BLACK)
            .label_font((FAMILY, 14))
            .draw()
            .map_err(s)?;
        colour_bar(&bar, -scale, scale, "Δ coef.", zero_or_sci, |v| {
            diverging(v / scale)
        })
    })
}

fn colour_bar(
    area: &Root,
    lo: f64,
    hi: f64,
    desc: &str,
    label: fn(&f64) -> String,
    colour: impl Fn(f64) -> RGBColor,
) -> Result<(), String> {
    let mut chart = ChartBuilder::on(area)
        .caption(desc, (FAMILY, 14))
        .margin_top(12)
        .margin_bottom(55)
        .margin_right(5)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..1.0, lo..hi)
        .map_err(s)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_label_formatter(&label)
        .label_style((FAMILY, 12))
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

/// `0` for a value within rounding of zero (the colour bar's midpoint), else `1.2e-3`.
fn zero_or_sci(v: &f64) -> String {
    if v.abs() < 1e-12 {
        "0".to_string()
    } else {
        format!("{v:.1e}")
    }
}

/// Distinct colours for series, safe for colour-blind readers: the Okabe–Ito palette (Okabe &
/// Ito 2008, *Color Universal Design*), black last, then plotters' palette.
fn series_colour(k: usize) -> RGBColor {
    const OKABE_ITO: [RGBColor; 8] = [
        RGBColor(0, 114, 178),
        RGBColor(230, 159, 0),
        RGBColor(0, 158, 115),
        RGBColor(213, 94, 0),
        RGBColor(204, 121, 167),
        RGBColor(86, 180, 233),
        RGBColor(240, 228, 66),
        RGBColor(0, 0, 0),
    ];
    OKABE_ITO.get(k).copied().unwrap_or_else(|| {
        let c = Palette99::pick(k).to_rgba();
        RGBColor(c.0, c.1, c.2)
    })
}

/// The d90 of a POD curve as the legend states it: the interpolated value, or the bound of a
/// censored one (`≤ 5 %` below the grid, `> 30 %` above it); never a number that is not one.
fn d90_text(c: &crate::detect::GridCrossing) -> String {
    use crate::detect::CrossingStatus::*;
    let pct = |v: Option<f64>| v.map_or("?".to_string(), |v| format!("{}", 100.0 * v));
    match c.status {
        Interpolated => format!("d90 = {:.2} %", 100.0 * c.value.unwrap_or(f64::NAN)),
        BelowGrid => format!("d90 ≤ {} % (below grid)", pct(c.upper_level)),
        AboveGrid => format!("d90 > {} % (above grid)", pct(c.lower_level)),
    }
}

/// One (configuration, speed, location) group of scenario rows.
struct Group<'a> {
    configuration: usize,
    speed_index: usize,
    location_index: usize,
    label: String,
    rows: Vec<&'a ScenarioRow>,
}

/// The rows grouped by (configuration, speed, location), in first-appearance order;
/// `configurations` names them (a label carries the name when there are several).
fn groups<'a>(rows: &'a [ScenarioRow], configurations: &[String]) -> Vec<Group<'a>> {
    let mut out: Vec<Group> = Vec::new();
    for r in rows {
        match out.iter_mut().find(|g| {
            g.configuration == r.configuration
                && g.speed_index == r.speed_index
                && g.location_index == r.location_index
        }) {
            Some(g) => g.rows.push(r),
            None => out.push(Group {
                configuration: r.configuration,
                speed_index: r.speed_index,
                location_index: r.location_index,
                label: format!(
                    "{}{:.0} km/h, elements {}",
                    match configurations {
                        [_, _, ..] => format!("{}: ", configurations[r.configuration]),
                        _ => String::new(),
                    },
                    mps_to_kmh(r.speed_mps),
                    elements_label(&r.damage_elements, ",")
                ),
                rows: vec![r],
            }),
        }
    }
    out
}

/// Damage elements joined by `sep` (`22,23`).
fn elements_label(elements: &[usize], sep: &str) -> String {
    elements
        .iter()
        .map(|e| e.to_string())
        .collect::<Vec<_>>()
        .join(sep)
}

fn sorted_levels(rows: &[&ScenarioRow]) -> Vec<f64> {
    let mut v: Vec<f64> = rows.iter().map(|r| r.damage_level).collect();
    v.sort_by(f64::total_cmp);
    v.dedup();
    v
}

fn sorted_noise(rows: &[&ScenarioRow]) -> Vec<f64> {
    let mut v: Vec<f64> = rows.iter().map(|r| r.noise_level).collect();
    v.sort_by(f64::total_cmp);
    v.dedup();
    v
}

/// Figure 7: noise-free maximum difference vs damage level, one line per (configuration,
/// speed, location).
///
/// # Errors
/// A drawing or I/O failure.
pub fn max_difference_png(
    path: &Path,
    rows: &[ScenarioRow],
    configurations: &[String],
) -> Result<(), OutputError> {
    let gs = groups(rows, configurations);
    write_png(path, (900, 600), |root| {
        let mut ymax = 0.0f64;
        let mut xmax = 0.0f64;
        let series: Vec<(String, Vec<(f64, f64)>)> = gs
            .iter()
            .map(|g| {
                let pts: Vec<(f64, f64)> = sorted_levels(&g.rows)
                    .into_iter()
                    .filter_map(|l| {
                        g.rows
                            .iter()
                            .find(|r| r.damage_level == l)
                            .map(|r| (100.0 * l, r.di_noise_free))
                    })
                    .collect();
                for &(x, y) in &pts {
                    ymax = ymax.max(y);
                    xmax = xmax.max(x);
                }
                (g.label.clone(), pts)
            })
            .collect();
        let ymax = if ymax > 0.0 { ymax * 1.05 } else { 1.0 };
        let xmax = if xmax > 0.0 { xmax } else { 1.0 };
        let mut chart = ChartBuilder::on(root)
            .caption(
                "Maximum |W(healthy) − W(damaged)|, noise-free (cf. paper Fig. 7)",
                (FAMILY, 18),
            )
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(80)
            .build_cartesian_2d(0.0..xmax, 0.0..ymax)
            .map_err(s)?;
        chart
            .configure_mesh()
            .x_desc("damage (loss of section depth), %")
            .y_desc("max coefficient difference")
            .y_label_formatter(&|v| format!("{v:.1e}"))
            .label_style((FAMILY, 14))
            .draw()
            .map_err(s)?;
        for (k, (label, pts)) in series.into_iter().enumerate() {
            let c = series_colour(k);
            chart
                .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))
                .map_err(s)?
                .label(label)
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], c.stroke_width(2)));
            chart
                .draw_series(pts.into_iter().map(|p| Circle::new(p, 3, c.filled())))
                .map_err(s)?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FAMILY, 14))
            .draw()
            .map_err(s)
    })
}

/// POD vs damage level, one line per noise level with its 95 % Clopper–Pearson band, for one
/// (speed, location) group.
fn pod_curves_png(
    path: &Path,
    g: &Group,
    alpha: f64,
    summary: &[crate::study::results::SummaryRow],
) -> Result<(), OutputError> {
    write_png(path, (900, 600), |root| {
        let levels = sorted_levels(&g.rows);
        let top = levels.last().copied().unwrap_or(1.0).max(1e-9);
        // Zoomed to where POD rises: twice the largest level at which a curve first reaches
        // 0.99 (the whole grid when one never does).
        let risen = sorted_noise(&g.rows)
            .into_iter()
            .map(|eps| {
                levels
                    .iter()
                    .copied()
                    .find(|&l| {
                        g.rows
                            .iter()
                            .any(|r| r.noise_level == eps && r.damage_level == l && r.pod >= 0.99)
                    })
                    .unwrap_or(top)
            })
            .fold(0.0, f64::max);
        let xmax = 100.0 * (2.0 * risen).clamp(levels.get(1).copied().unwrap_or(top), top);
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!(
                    "Probability of detection ({}, false-alarm rate {alpha})",
                    g.label
                ),
                (FAMILY, 18),
            )
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..xmax, 0.0..1.02)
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
                [(0.0, 0.9), (xmax, 0.9)],
                BLACK.mix(0.5).stroke_width(1),
            ))
            .map_err(s)?;
        for (k, eps) in sorted_noise(&g.rows).into_iter().enumerate() {
            let c = series_colour(k);
            let mut rs: Vec<&&ScenarioRow> =
                g.rows.iter().filter(|r| r.noise_level == eps).collect();
            rs.sort_by(|a, b| a.damage_level.total_cmp(&b.damage_level));
            let mut band: Vec<(f64, f64)> = rs
                .iter()
                .map(|r| (100.0 * r.damage_level, r.pod_ci_high))
                .collect();
            band.extend(
                rs.iter()
                    .rev()
                    .map(|r| (100.0 * r.damage_level, r.pod_ci_low)),
            );
            chart
                .draw_series([Polygon::new(band, c.mix(0.2).filled())])
                .map_err(s)?;
            let d90 = summary
                .iter()
                .find(|r| {
                    r.configuration == g.configuration
                        && r.speed_index == g.speed_index
                        && r.location_index == g.location_index
                        && r.noise_level == eps
                })
                .map(|r| format!(", {}", d90_text(&r.d90)))
                .unwrap_or_default();
            chart
                .draw_series(LineSeries::new(
                    rs.iter().map(|r| (100.0 * r.damage_level, r.pod)),
                    c.stroke_width(2),
                ))
                .map_err(s)?
                .label(format!("noise {:.2} %{d90}", 100.0 * eps))
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], c.stroke_width(2)));
            // A marker per grid point, its shape by series, so the curves part in grey too.
            let pts = rs.iter().map(|r| (100.0 * r.damage_level, r.pod));
            match k % 3 {
                0 => chart
                    .draw_series(pts.map(|p| Circle::new(p, 5, c.filled())))
                    .map(|_| ()),
                1 => chart
                    .draw_series(pts.map(|p| TriangleMarker::new(p, 6, c.filled())))
                    .map(|_| ()),
                _ => chart
                    .draw_series(pts.map(|p| Cross::new(p, 5, c.stroke_width(2))))
                    .map(|_| ()),
            }
            .map_err(s)?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FAMILY, 14))
            .draw()
            .map_err(s)
    })
}

/// Damage × noise detectability map (colour = POD) for one (speed, location) group.
fn detectability_map_png(path: &Path, g: &Group) -> Result<(), OutputError> {
    write_png(path, (1000, 600), |root| {
        let (main, bar) = root.split_horizontally(880);
        let levels = sorted_levels(&g.rows);
        let noise = sorted_noise(&g.rows);
        let nx = levels.len();
        let ny = noise.len();
        let mut chart = ChartBuilder::on(&main)
            .caption(format!("POD, damage × noise ({})", g.label), (FAMILY, 18))
            .margin(10)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d(
                (0..nx.saturating_sub(1)).into_segmented(),
                (0..ny.saturating_sub(1)).into_segmented(),
            )
            .map_err(s)?;
        let lv = levels.clone();
        let nv = noise.clone();
        let label = |v: &[f64], x: &SegmentValue<usize>| match x {
            SegmentValue::CenterOf(k) => v.get(*k).map_or(String::new(), |l| {
                let p = 100.0 * l;
                if (p - p.round()).abs() < 1e-9 {
                    format!("{p:.0}")
                } else {
                    format!("{p:.2}")
                }
            }),
            _ => String::new(),
        };
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("damage (loss of section depth), %")
            .y_desc("noise level, %")
            .x_labels(nx.min(16))
            .y_labels(ny)
            .x_label_formatter(&move |x| label(&lv, x))
            .y_label_formatter(&move |y| label(&nv, y))
            .label_style((FAMILY, 14))
            .draw()
            .map_err(s)?;
        let cells = g.rows.iter().filter_map(|r| {
            let i = levels.iter().position(|&l| l == r.damage_level)?;
            let j = noise.iter().position(|&e| e == r.noise_level)?;
            Some(Rectangle::new(
                [
                    (SegmentValue::Exact(i), SegmentValue::Exact(j)),
                    (SegmentValue::Exact(i + 1), SegmentValue::Exact(j + 1)),
                ],
                sequential(r.pod).filled(),
            ))
        });
        chart.draw_series(cells).map_err(s)?;
        colour_bar(&bar, 0.0, 1.0, "POD", |v| format!("{v:.1}"), sequential)
    })
}

/// The configuration names of a factorial variability study (`study::variability`).
const FACTORIAL_NAMES: [&str; 7] = [
    "none",
    "speed",
    "vehicle",
    "temperature",
    "track_profile",
    "track_evolution",
    "all",
];

/// Whether `name` is the name of a plot [`write_plots`] writes (the formats below).
pub fn is_plot_name(name: &str) -> bool {
    let Some(stem) = name.strip_suffix(".png") else {
        return false;
    };
    // `{base}`, `{base}_speed{s}_loc{l}`, or either after a factorial's configuration name
    // (several configurations only come from a factorial, whose names are fixed).
    let group = |stem: &str, base: &str| {
        let places = |rest: &str| rest.is_empty() || speed_loc(rest).is_some_and(str::is_empty);
        stem.strip_prefix(base).is_some_and(|rest| {
            places(rest)
                || FACTORIAL_NAMES.iter().any(|n| {
                    rest.strip_prefix('_')
                        .and_then(|r| r.strip_prefix(n))
                        .is_some_and(places)
                })
        })
    };
    if stem == "max_difference_vs_damage"
        || group(stem, "pod_vs_damage")
        || group(stem, "detectability_map")
        || stem == "d90_by_configuration"
        || bounds::BASES.iter().any(|b| group(stem, b))
        || stem
            .strip_prefix("d90_by_configuration")
            .and_then(speed_loc)
            .is_some_and(str::is_empty)
    {
        return true;
    }
    // difference_map_speed{s}_loc{l}_damage{d}pct_noise{e}pct
    let Some(tail) = stem.strip_prefix("difference_map").and_then(speed_loc) else {
        return false;
    };
    let Some((damage, noise)) = tail
        .strip_prefix("_damage")
        .and_then(|t| t.split_once("pct_noise"))
    else {
        return false;
    };
    let decimal = |v: &str| {
        let mut parts = v.splitn(2, '.');
        let digits = |p: Option<&str>| {
            p.is_some_and(|p| !p.is_empty() && p.bytes().all(|b| b.is_ascii_digit()))
        };
        digits(parts.next()) && digits(parts.next())
    };
    decimal(damage) && noise.strip_suffix("pct").is_some_and(decimal)
}

/// What follows `_speed{s}_loc{l}` at the start of `rest`.
fn speed_loc(rest: &str) -> Option<&str> {
    let number = |t: &str| -> Option<usize> {
        let n = t.bytes().take_while(u8::is_ascii_digit).count();
        (n > 0).then_some(n)
    };
    let t = rest.strip_prefix("_speed")?;
    let t = &t[number(t)?..];
    let t = t.strip_prefix("_loc")?;
    Some(&t[number(t)?..])
}

/// `base.png`, or with the group's indices (and configuration name) when there are several.
fn file_stem_for(base: &str, g: &Group, many: bool, configurations: &[String]) -> String {
    let config = match configurations {
        [_, _, ..] => {
            // A user's configuration name, safe in a file name.
            let name: String = configurations[g.configuration]
                .chars()
                .map(|c| {
                    if c.is_ascii_alphanumeric() || c == '-' {
                        c
                    } else {
                        '_'
                    }
                })
                .collect();
            format!("_{name}")
        }
        _ => String::new(),
    };
    if many {
        format!(
            "{base}{config}_speed{}_loc{}.png",
            g.speed_index, g.location_index
        )
    } else {
        format!("{base}{config}.png")
    }
}

/// The minimum detectable damage d90 of every variability configuration, one series per
/// noise level (markers; a d90 the grid does not reach drawn as an open triangle at the top
/// of the axis), for the (speed, location) of `rows` (summary rows).
fn d90_by_configuration_png(
    path: &Path,
    rows: &[&SummaryRow],
    configurations: &[String],
    max_level: f64,
) -> Result<(), OutputError> {
    write_png(path, (900, 640), |root| {
        let n = configurations.len();
        let top = 100.0 * max_level * 1.08;
        let first = rows[0];
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!(
                    "Minimum detectable damage d90 per variability configuration ({:.0} km/h, \
                     elements {})",
                    mps_to_kmh(first.speed_mps),
                    elements_label(&first.damage_elements, ",")
                ),
                (FAMILY, 17),
            )
            .margin(15)
            .margin_bottom(40)
            .x_label_area_size(55)
            .y_label_area_size(60)
            .build_cartesian_2d(-0.5..(n as f64 - 0.5), 0.0..top)
            .map_err(s)?;
        let names = configurations.to_vec();
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(n)
            .x_label_formatter(&move |x| {
                let k = x.round();
                if (x - k).abs() < 1e-6 && k >= 0.0 {
                    names.get(k as usize).cloned().unwrap_or_default()
                } else {
                    String::new()
                }
            })
            .x_desc("variability configuration")
            .y_desc("d90 (loss of section depth), %")
            .label_style((FAMILY, 14))
            .draw()
            .map_err(s)?;
        chart
            .draw_series(LineSeries::new(
                [
                    (-0.5, 100.0 * max_level),
                    (n as f64 - 0.5, 100.0 * max_level),
                ],
                BLACK.mix(0.4).stroke_width(1),
            ))
            .map_err(s)?;
        let mut noise: Vec<f64> = rows.iter().map(|r| r.noise_level).collect();
        noise.sort_by(f64::total_cmp);
        noise.dedup();
        let width = 0.5 / noise.len().max(1) as f64;
        for (k, &eps) in noise.iter().enumerate() {
            let c = series_colour(k);
            let dx = (k as f64 - (noise.len() as f64 - 1.0) / 2.0) * width;
            // Interpolated: a filled circle at d90; below the grid: an open square at the
            // first damaged level (d90 ≤ it); above: an open triangle at the axis top.
            let (mut inside, mut below, mut above) = (Vec::new(), Vec::new(), Vec::new());
            for r in rows.iter().filter(|r| r.noise_level == eps) {
                let x = r.configuration as f64 + dx;
                match (r.d90.status, r.d90.value, r.d90.upper_level) {
                    (CrossingStatus::Interpolated, Some(v), _) => inside.push((x, 100.0 * v)),
                    (CrossingStatus::BelowGrid, _, Some(u)) => below.push((x, 100.0 * u)),
                    _ => above.push((x, top * 0.97)),
                }
            }
            chart
                .draw_series(inside.iter().map(|&p| Circle::new(p, 6, c.filled())))
                .map_err(s)?
                .label(format!("noise {:.2} %", 100.0 * eps))
                .legend(move |(x, y)| Circle::new((x + 10, y), 5, c.filled()));
            chart
                .draw_series(below.iter().map(|&(x, y)| {
                    EmptyElement::at((x, y)) + Rectangle::new([(-6, -6), (6, 6)], c.stroke_width(2))
                }))
                .map_err(s)?;
            chart
                .draw_series(
                    above
                        .iter()
                        .map(|&p| TriangleMarker::new(p, 7, c.stroke_width(2))),
                )
                .map_err(s)?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FAMILY, 14))
            .draw()
            .map_err(s)?;
        root.draw(&Text::new(
            "● interpolated; □ below the grid (d90 ≤ the first damaged level); ▵ not reached on the grid (line: its largest level)",
            (70, 618),
            (FAMILY, 13).into_font(),
        ))
        .map_err(s)
    })
}

/// Writes every plot of the study into `dir`; returns the paths written.
///
/// # Errors
/// A drawing or I/O failure, naming the file.
pub fn write_plots(
    dir: &Path,
    study: &Study,
    results: &StudyResults,
) -> Result<Vec<PathBuf>, OutputError> {
    let mut written = Vec::new();
    for m in &results.maps {
        let name = format!(
            "difference_map_speed{}_loc{}_damage{:.1}pct_noise{:.2}pct.png",
            m.speed_index,
            m.location_index,
            100.0 * m.damage_level,
            100.0 * m.noise_level
        );
        let p = dir.join(name);
        difference_map_png(&p, m)?;
        written.push(p);
    }
    if results.scenarios.is_empty() {
        return Ok(written);
    }
    let configs = &results.configurations;
    let p = dir.join("max_difference_vs_damage.png");
    max_difference_png(&p, &results.scenarios, configs)?;
    written.push(p);
    let gs = groups(&results.scenarios, configs);
    let places = |g: &Group| (g.speed_index, g.location_index);
    let mut seen: Vec<(usize, usize)> = gs.iter().map(places).collect();
    seen.sort_unstable();
    seen.dedup();
    let many = seen.len() > 1;
    for g in &gs {
        let p = dir.join(file_stem_for("pod_vs_damage", g, many, configs));
        pod_curves_png(&p, g, study.false_alarm_rate, &results.summary)?;
        written.push(p);
        let p = dir.join(file_stem_for("detectability_map", g, many, configs));
        detectability_map_png(&p, g)?;
        written.push(p);
    }
    written.extend(bounds::write(dir, study, results)?);
    if configs.len() > 1 {
        let max_level = study.damage_levels.iter().copied().fold(0.0, f64::max);
        for &(si, li) in &seen {
            let rows: Vec<&SummaryRow> = results
                .summary
                .iter()
                .filter(|r| r.speed_index == si && r.location_index == li)
                .collect();
            if rows.is_empty() {
                continue;
            }
            let name = if many {
                format!("d90_by_configuration_speed{si}_loc{li}.png")
            } else {
                "d90_by_configuration.png".to_string()
            };
            let p = dir.join(name);
            d90_by_configuration_png(&p, &rows, configs, max_level)?;
            written.push(p);
        }
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn r13_legends_state_a_censored_d90_as_a_bound() {
        use crate::detect::crossing_on_damage_grid;
        use crate::detect::stats::POD_TARGET;
        let l = [0.0, 0.01, 0.02];
        let c = crossing_on_damage_grid(&l, &[0.05, 0.97, 1.0], POD_TARGET);
        assert_eq!(d90_text(&c), "d90 ≤ 1 % (below grid)");
        let c = crossing_on_damage_grid(&l, &[0.05, 0.5, 0.8], POD_TARGET);
        assert_eq!(d90_text(&c), "d90 > 2 % (above grid)");
        let c = crossing_on_damage_grid(&l, &[0.05, 0.5, 1.0], POD_TARGET);
        assert_eq!(d90_text(&c), "d90 = 1.80 %");
    }

    #[test]
    fn cell_edges_are_midpoints_extended_by_half_a_step() {
        assert_eq!(edges(&[10.0, 20.0, 40.0]), vec![5.0, 15.0, 30.0, 50.0]);
        assert_eq!(edges(&[3.0]), vec![2.5, 3.5]);
    }

    #[test]
    fn diverging_colours_are_white_at_zero_and_saturate() {
        assert_eq!(diverging(0.0), RGBColor(255, 255, 255));
        assert_eq!(diverging(1.0), RGBColor(255, 0, 0));
        assert_eq!(diverging(-2.0), RGBColor(0, 0, 255));
    }

    fn crossing(
        status: CrossingStatus,
        value: Option<f64>,
        lower_level: Option<f64>,
        upper_level: Option<f64>,
    ) -> crate::detect::stats::GridCrossing {
        crate::detect::stats::GridCrossing {
            status,
            value,
            lower_level,
            upper_level,
        }
    }

    #[test]
    fn d90_per_configuration_is_drawn_with_censored_values() {
        let dir = tempfile::tempdir().unwrap();
        let configs: Vec<String> = ["none", "speed", "all"].map(String::from).to_vec();
        let rows: Vec<SummaryRow> = (0..3)
            .flat_map(|c| {
                [0.0, 0.02]
                    .into_iter()
                    .enumerate()
                    .map(move |(n, eps)| SummaryRow {
                        configuration: c,
                        noise_index: n,
                        noise_level: eps,
                        speed_index: 0,
                        speed_mps: 120.0 / 3.6,
                        location_index: 0,
                        damage_elements: vec![22, 23],
                        damage_x_m: 5.995,
                        threshold: 1e-3,
                        // "none" is below the grid, "all" at 2 % never reaches POD 0.9 on it.
                        d90: match (c, n) {
                            (0, _) => crossing(CrossingStatus::BelowGrid, None, None, Some(0.05)),
                            (2, 1) => crossing(CrossingStatus::AboveGrid, None, Some(0.5), None),
                            _ => crossing(
                                CrossingStatus::Interpolated,
                                Some(0.05 * (c + n + 1) as f64),
                                Some(0.05),
                                Some(0.5),
                            ),
                        },
                        d90_95: crossing(CrossingStatus::AboveGrid, None, Some(0.5), None),
                        d90_matched_filter: None,
                        d90_neyman_pearson: None,
                        d90_scan: None,
                    })
            })
            .collect();
        let refs: Vec<&SummaryRow> = rows.iter().collect();
        let p = dir.path().join("d.png");
        d90_by_configuration_png(&p, &refs, &configs, 0.5).unwrap();
        if let Ok(keep) = std::env::var("DRIVEBY_KEEP_PLOT") {
            std::fs::copy(&p, keep).unwrap();
        }
        let bytes = std::fs::read(&p).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    }

    #[test]
    fn configurations_are_grouped_and_named_apart() {
        let row = |configuration: usize| ScenarioRow {
            scenario: configuration,
            configuration,
            speed_index: 0,
            speed_mps: 120.0 / 3.6,
            location_index: 0,
            damage_elements: vec![22, 23],
            damage_x_m: 5.995,
            damage_level: 0.1,
            noise_index: 0,
            noise_level: 0.0,
            realisations: 1,
            threshold: 0.0,
            detections: 1,
            pod: 1.0,
            pod_ci_low: 0.0,
            pod_ci_high: 1.0,
            di_mean: 0.0,
            di_std: 0.0,
            di_p05: 0.0,
            di_p50: 0.0,
            di_p95: 0.0,
            di_min: 0.0,
            di_max: 0.0,
            di_noise_free: 0.0,
            noise_free_x_m: 0.0,
            noise_free_scale: 0.0,
            loc_hit_rate: 0.0,
            loc_error_mean_m: 0.0,
            bounds: None,
        };
        let rows = [row(0), row(1)];
        let configs: Vec<String> = ["none", "speed"].map(String::from).to_vec();
        let gs = groups(&rows, &configs);
        assert_eq!(gs.len(), 2);
        assert_eq!(gs[1].label, "speed: 120 km/h, elements 22,23");
        assert_eq!(
            file_stem_for("pod_vs_damage", &gs[1], false, &configs),
            "pod_vs_damage_speed.png"
        );
        // One configuration: the names of a plain study.
        let gs = groups(&rows[..1], &configs[..1]);
        assert_eq!(gs[0].label, "120 km/h, elements 22,23");
        assert_eq!(
            file_stem_for("pod_vs_damage", &gs[0], false, &configs[..1]),
            "pod_vs_damage.png"
        );
    }

    #[test]
    fn a_difference_map_png_is_written_atomically_and_readable() {
        let dir = tempfile::tempdir().unwrap();
        let map = DifferenceMap {
            speed_index: 0,
            speed_mps: 120.0 / 3.6,
            location_index: 0,
            damage_elements: vec![22, 23],
            damage_x_m: 5.995,
            damage_level: 0.1,
            noise_level: 0.0,
            realisation: None,
            scales: vec![10.0, 20.0],
            dt_s: 1.25e-3,
            window: 5..8,
            time_s: vec![0.0, 0.1, 0.2],
            bogie_x_m: vec![5.0, 6.0, 7.0],
            values: vec![0.0, 1.0, -2.0, 0.5, 0.0, 0.0],
            peak_value: 2.0,
            peak_scale_index: 0,
            peak_column: 2,
        };
        let p = dir.path().join("m.png");
        difference_map_png(&p, &map).unwrap();
        let bytes = std::fs::read(&p).unwrap();
        // PNG signature (ISO/IEC 15948 §5.2).
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }
}
