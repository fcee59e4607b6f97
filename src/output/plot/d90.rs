//! `d90_by_configuration_{kmh}kmh_el{label}` (variability studies with several
//! configurations): the minimum detectable damage d90 of every configuration, one series per
//! noise level — a filled circle where interpolated, an open square at the first damaged
//! level where d90 is below the grid, a triangle at the top of the axis where the grid
//! never reaches POD 0.9 (a line marks its largest level).

use plotters::prelude::*;

use super::data::FigureData;
use super::names::{group_stem, is_group_stem};
use super::style::{self, AXIS, TICK, Ticks, axis_range, s};
use super::{Canvas, Figure, FigureKind};
use crate::detect::stats::CrossingStatus;
use crate::study::results::SummaryRow;

pub const KIND: FigureKind = FigureKind {
    tables: &["summary", "detectability"],
    figures,
    is_stem: |stem| is_group_stem(stem, "d90_by_configuration"),
};

fn figures<'b>(data: &'b FigureData<'_>) -> Vec<Figure<'b>> {
    if data.configurations.len() < 2 {
        return Vec::new();
    }
    let max_level = data
        .scenarios
        .iter()
        .map(|r| r.damage_level)
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max);
    let mut places: Vec<(usize, usize)> = data
        .summary
        .iter()
        .map(|r| (r.speed_index, r.location_index))
        .collect();
    places.sort_unstable();
    places.dedup();
    places
        .into_iter()
        .filter_map(|(si, li)| {
            let rows: Vec<(&SummaryRow, f64)> = data
                .summary
                .iter()
                .zip(&data.summary_kmh)
                .filter(|(r, _)| r.speed_index == si && r.location_index == li)
                .map(|(r, &k)| (r, k))
                .collect();
            let &(first, kmh) = rows.first()?;
            Some(Figure {
                stem: group_stem("d90_by_configuration", None, kmh, &first.damage_elements),
                size: (760, 540),
                draw: Box::new(move |root, _| draw(root, data, &rows, kmh, max_level)),
            })
        })
        .collect()
}

fn draw(
    root: &Canvas,
    data: &FigureData,
    rows: &[(&SummaryRow, f64)],
    kmh: f64,
    max_level: f64,
) -> Result<(), String> {
    let configurations = &data.configurations;
    let n = configurations.len();
    let (_, top) = axis_range(0.0, 100.0 * max_level * 1.1);
    let yt = Ticks::new(0.0, top, 8);
    let title = format!(
        "d90 per variability configuration, {} km/h, elements {}",
        style::number(kmh, 4),
        crate::output::results::damage_label(&rows[0].0.damage_elements)
    );
    let (body, note) = root.split_vertically(root.dim_in_pixel().1 - 34);
    let (title, px) = super::maps::fitted_title(&body, &title, body.dim_in_pixel().0);
    // Each configuration's name within its slot of the x axis (long names in a factorial
    // study, e.g. `track_profile` beside `track_evolution`, would run into each other).
    let slot = body.dim_in_pixel().0.saturating_sub(65 + 2 * 15) / n.max(1) as u32;
    let tick_px = (10..=TICK - 2)
        .rev()
        .find(|&px| {
            let font = TextStyle::from((style::FAMILY, px).into_font());
            configurations.iter().all(|c| {
                body.estimate_text_size(c, &font)
                    .is_ok_and(|(w, _)| w + 10 <= slot)
            })
        })
        .unwrap_or(10);
    let mut chart = ChartBuilder::on(&body)
        .caption(title, (style::FAMILY, px))
        .margin(15)
        .x_label_area_size(60)
        .y_label_area_size(65)
        .build_cartesian_2d(-0.5..(n as f64 - 0.5), 0.0..top)
        .map_err(s)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .light_line_style(TRANSPARENT)
        .bold_line_style(BLACK.mix(0.12))
        .x_labels(n)
        .y_labels(8)
        .x_label_formatter(&|x| {
            let k = x.round();
            if (x - k).abs() < 1e-6 && k >= 0.0 {
                configurations.get(k as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        })
        .y_label_formatter(&|v| yt.label(*v))
        .x_desc("variability configuration")
        .y_desc(yt.title("d90 (loss of section depth), %"))
        .axis_desc_style((style::FAMILY, AXIS))
        .x_label_style((style::FAMILY, tick_px))
        .y_label_style((style::FAMILY, TICK - 2))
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
    let noise = super::data::sorted(rows.iter().map(|(r, _)| r.noise_level));
    let width = 0.5 / noise.len().max(1) as f64;
    for (k, &eps) in noise.iter().enumerate() {
        let c = style::series_colour(k);
        let dx = (k as f64 - (noise.len() as f64 - 1.0) / 2.0) * width;
        let (mut inside, mut below, mut above) = (Vec::new(), Vec::new(), Vec::new());
        for (r, _) in rows
            .iter()
            .filter(|(r, _)| r.noise_level.to_bits() == eps.to_bits())
        {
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
            .label(format!("noise {} %", style::pct(eps)))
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
    super::chart::legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
    let text = "● interpolated   □ below the grid (d90 ≤ first damaged level)   ▵ not reached (line: largest level)";
    let (text, px) = super::maps::fitted_title(&note, text, note.dim_in_pixel().0);
    note.draw(&Text::new(
        text,
        (14, 4),
        (style::FAMILY, px.min(16)).into_font(),
    ))
    .map_err(s)
}
