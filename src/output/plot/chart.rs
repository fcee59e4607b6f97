//! The pieces every line figure shares: a titled chart with decimal, guarded axes and a light
//! major grid ([`line_chart`]), series drawn as a line with markers ([`line_with_markers`]),
//! and the legend box ([`legend`]). A new figure builds on these to look like the others.

use plotters::coord::CoordTranslate;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use super::Canvas;
use super::style::{self, AXIS, LEGEND, TICK, Ticks, axis_range, s};

/// The chart every line figure draws on.
pub type LineChart<'c, 'b> =
    ChartContext<'c, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// An axis of a [`line_chart`]: the data range (guarded by [`axis_range`]), its title and at
/// most how many tick labels.
pub struct Axis<'a> {
    pub lo: f64,
    pub hi: f64,
    pub desc: &'a str,
    pub labels: usize,
}

/// A chart on `root` titled `title` (fitted to the width) with decimal tick labels on both
/// axes (a power of ten in the axis title where needed) and a light major grid.
///
/// # Errors
/// A drawing failure.
pub fn line_chart<'c, 'b: 'c>(
    root: &'c Canvas<'b>,
    title: &str,
    x: &Axis,
    y: &Axis,
) -> Result<LineChart<'c, 'b>, String> {
    let (x0, x1) = axis_range(x.lo, x.hi);
    let (y0, y1) = axis_range(y.lo, y.hi);
    let (xt, yt) = (Ticks::new(x0, x1, x.labels), Ticks::new(y0, y1, y.labels));
    let (title, px) = super::maps::fitted_title(root, title, root.dim_in_pixel().0);
    let mut chart = ChartBuilder::on(root)
        .caption(title, (style::FAMILY, px))
        .margin(15)
        .x_label_area_size(55)
        .y_label_area_size(75)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(s)?;
    chart
        .configure_mesh()
        .light_line_style(TRANSPARENT)
        .bold_line_style(BLACK.mix(0.12))
        .x_labels(x.labels)
        .y_labels(y.labels)
        .x_desc(xt.title(x.desc))
        .y_desc(yt.title(y.desc))
        .x_label_formatter(&|v| xt.label(*v))
        .y_label_formatter(&|v| yt.label(*v))
        .axis_desc_style((style::FAMILY, AXIS))
        .label_style((style::FAMILY, TICK))
        .draw()
        .map_err(s)?;
    Ok(chart)
}

/// The legend of `chart`'s labelled series, boxed, at `position`.
///
/// # Errors
/// A drawing failure.
pub fn legend<'c, 'b: 'c, CT: CoordTranslate>(
    chart: &mut ChartContext<'c, SVGBackend<'b>, CT>,
    position: SeriesLabelPosition,
) -> Result<(), String> {
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((style::FAMILY, LEGEND))
        .draw()
        .map_err(s)
}

/// Draws `pts` as series `k`: a line in its colour with its marker (circle, triangle,
/// square, then again) at each point, named `label` in the legend.
///
/// # Errors
/// A drawing failure.
pub fn line_with_markers<'c, 'b: 'c>(
    chart: &mut LineChart<'c, 'b>,
    k: usize,
    pts: &[(f64, f64)],
    label: String,
) -> Result<(), String> {
    let c = style::series_colour(k);
    let path = move |x: i32, y: i32| {
        EmptyElement::at((x, y)) + PathElement::new([(0, 0), (24, 0)], c.stroke_width(2))
    };
    match k % 3 {
        0 => chart
            .draw_series(pts.iter().map(|&p| Circle::new(p, 5, c.filled())))
            .map(|_| ()),
        1 => chart
            .draw_series(pts.iter().map(|&p| TriangleMarker::new(p, 6, c.filled())))
            .map(|_| ()),
        _ => chart
            .draw_series(
                pts.iter()
                    .map(|&p| EmptyElement::at(p) + Rectangle::new([(-4, -4), (4, 4)], c.filled())),
            )
            .map(|_| ()),
    }
    .map_err(s)?;
    let line = chart
        .draw_series(LineSeries::new(pts.to_vec(), c.stroke_width(2)))
        .map_err(s)?
        .label(label);
    match k % 3 {
        0 => line.legend(move |(x, y)| path(x, y) + Circle::new((12, 0), 5, c.filled())),
        1 => line.legend(move |(x, y)| path(x, y) + TriangleMarker::new((12, 0), 6, c.filled())),
        _ => line.legend(move |(x, y)| path(x, y) + Rectangle::new([(8, -4), (16, 4)], c.filled())),
    };
    Ok(())
}
