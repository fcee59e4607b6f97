//! `max_difference_vs_damage` (the paper's Figure 7): the noise-free maximum difference
//! (`di_noise_free`) against the damage level, one line per (configuration, speed, location).

use plotters::prelude::*;

use super::chart::{Axis, legend, line_chart, line_with_markers};
use super::data::FigureData;
use super::style::LINE_FIGURE;
use super::{Canvas, Figure, FigureKind};

pub const KIND: FigureKind = FigureKind {
    tables: &["detectability"],
    figures,
    is_stem: |stem| stem == STEM,
};

const STEM: &str = "max_difference_vs_damage";

fn figures<'b>(data: &'b FigureData<'_>) -> Vec<Figure<'b>> {
    if data.scenarios.is_empty() {
        return Vec::new();
    }
    vec![Figure {
        stem: STEM.into(),
        size: LINE_FIGURE,
        draw: Box::new(move |root, _| draw(root, data)),
    }]
}

fn draw(root: &Canvas, data: &FigureData) -> Result<(), String> {
    let groups = data.groups();
    let series: Vec<(String, Vec<(f64, f64)>)> = groups
        .iter()
        .map(|g| {
            let pts = g
                .levels()
                .into_iter()
                .filter_map(|l| {
                    g.rows
                        .iter()
                        .find(|r| r.damage_level.to_bits() == l.to_bits())
                        .map(|r| (100.0 * l, r.di_noise_free))
                })
                .filter(|(x, y)| x.is_finite() && y.is_finite())
                .collect();
            (g.label.clone(), pts)
        })
        .collect();
    let all = || series.iter().flat_map(|(_, p)| p.iter());
    let ymax = all().fold(0.0f64, |m, p| m.max(p.1));
    let xmax = all().fold(0.0f64, |m, p| m.max(p.0));
    let title = "Maximum |W(healthy) − W(damaged)|, noise-free";
    let mut chart = line_chart(
        root,
        title,
        &Axis {
            lo: 0.0,
            hi: if xmax > 0.0 { xmax } else { 1.0 },
            desc: "damage (loss of section depth), %",
            labels: 10,
        },
        &Axis {
            lo: 0.0,
            hi: if ymax > 0.0 { ymax * 1.08 } else { 1.0 },
            desc: "max coefficient difference",
            labels: 8,
        },
    )?;
    for (k, (label, pts)) in series.into_iter().enumerate() {
        line_with_markers(&mut chart, k, &pts, label)?;
    }
    legend(&mut chart, SeriesLabelPosition::UpperLeft)
}
