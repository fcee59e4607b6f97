//! The figures of the pass-count sweep (`[passes]`; `study::run::pass_sweep`), per (speed,
//! location) group, drawn from `pass_sweep.parquet` and `pass_sweep_summary.parquet`:
//!
//! - `passes_needed_*`: for each damaged level, the smallest swept K_test (the `tested`
//!   sweep, at the study's baseline passes) whose POD ≥ 0.9, one line per noise level > 0;
//!   a level no swept K_test reaches is a cross above the largest K_test (“not reached”,
//!   each noise level a little higher than the one before so that they do not hide each
//!   other), counted in the legend;
//! - `d90_vs_passes_*`: d90 against the swept count, one colour per noise level > 0, the
//!   `tested` sweep solid and the `baseline` sweep dashed; a count whose d90 is above the
//!   grid has no point.

use plotters::prelude::*;

use super::chart::{Axis, legend, line_chart, line_with_markers};
use super::data::{Cols, FigureData, Group, sorted};
use super::names::{group_stem, is_group_stem};
use super::style::{self, LINE_FIGURE, s};
use super::{Canvas, Figure, FigureKind};
use crate::detect::stats::POD_TARGET;
use crate::output::table::Table;

pub const PASSES_NEEDED: FigureKind = FigureKind {
    tables: &["detectability", "summary", "pass_sweep"],
    figures: passes_needed_figures,
    is_stem: |stem| is_group_stem(stem, "passes_needed"),
};

pub const D90_VS_PASSES: FigureKind = FigureKind {
    tables: &["detectability", "summary", "pass_sweep_summary"],
    figures: d90_figures,
    is_stem: |stem| is_group_stem(stem, "d90_vs_passes"),
};

/// One row of `pass_sweep.parquet`, as the figure reads it.
struct SweepPoint {
    scenario: usize,
    sweep: String,
    passes: usize,
    pod: f64,
}

fn sweep_points(t: &Table) -> Result<Vec<SweepPoint>, String> {
    let v = Cols {
        name: "pass_sweep",
        t,
    };
    let (scenario, sweep) = (v.usizes("scenario")?, v.strs("sweep")?);
    let (passes, pod) = (v.usizes("passes")?, v.f64s("pod")?);
    Ok((0..t.rows())
        .map(|i| SweepPoint {
            scenario: scenario[i],
            sweep: sweep[i].clone(),
            passes: passes[i],
            pod: pod[i],
        })
        .collect())
}

/// Per damaged level of the rows of one noise level (`(scenario, level)`), the smallest
/// swept K_test whose POD ≥ 0.9 (`None`: not reached), ascending in level.
fn passes_needed(points: &[SweepPoint], rows: &[(usize, f64)]) -> Vec<(f64, Option<usize>)> {
    let mut out: Vec<(f64, Option<usize>)> = rows
        .iter()
        .filter(|(_, level)| *level > 0.0)
        .map(|&(scenario, level)| {
            let needed = points
                .iter()
                .filter(|p| p.scenario == scenario && p.sweep == "tested" && p.pod >= POD_TARGET)
                .map(|p| p.passes)
                .min();
            (level, needed)
        })
        .collect();
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    out
}

/// The group's largest damage level (1 when it has no damaged level): the damage axis.
fn top_level(g: &Group) -> f64 {
    g.levels()
        .last()
        .copied()
        .filter(|v| *v > 0.0)
        .unwrap_or(1.0)
}

fn passes_needed_figures<'b>(data: &'b FigureData<'_>) -> Vec<Figure<'b>> {
    let Some(table) = data.tables.get("pass_sweep").filter(|t| t.rows() > 0) else {
        return Vec::new();
    };
    data.groups()
        .into_iter()
        .map(|g| Figure {
            stem: group_stem("passes_needed", None, g.kmh, g.elements),
            size: LINE_FIGURE,
            draw: Box::new(move |root, _| draw_passes_needed(root, table, &g)),
        })
        .collect()
}

fn draw_passes_needed(root: &Canvas, table: &Table, g: &Group) -> Result<(), String> {
    let points = sweep_points(table)?;
    let tested = sorted(
        points
            .iter()
            .filter(|p| p.sweep == "tested")
            .map(|p| p.passes as f64),
    );
    let k_max = tested.last().copied().unwrap_or(1.0);
    let top = top_level(g);
    let swept: Vec<String> = tested.iter().map(|k| style::number(*k, 3)).collect();
    let title = format!(
        "tested passes needed for POD {} (K_test in {{{}}}; {})",
        style::number(POD_TARGET, 2),
        swept.join(", "),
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
            hi: 1.2 * k_max,
            desc: "tested passes averaged, K_test",
            labels: 10,
        },
    )?;
    for (k, &eps) in g.noise().iter().filter(|&&e| e > 0.0).enumerate() {
        let not_reached_y = (1.06 + 0.03 * k as f64) * k_max;
        let rows: Vec<(usize, f64)> = g
            .rows
            .iter()
            .filter(|r| r.noise_level.to_bits() == eps.to_bits())
            .map(|r| (r.scenario, r.damage_level))
            .collect();
        let needed = passes_needed(&points, &rows);
        let reached: Vec<(f64, f64)> = needed
            .iter()
            .filter_map(|&(l, n)| n.map(|n| (100.0 * l, n as f64)))
            .collect();
        let missing: Vec<(f64, f64)> = needed
            .iter()
            .filter(|(_, n)| n.is_none())
            .map(|&(l, _)| (100.0 * l, not_reached_y))
            .collect();
        line_with_markers(
            &mut chart,
            k,
            &reached,
            format!(
                "noise {} %{}",
                style::pct(eps),
                match missing.len() {
                    0 => String::new(),
                    1 => ", 1 level not reached (×)".to_string(),
                    n => format!(", {n} levels not reached (×)"),
                }
            ),
        )?;
        let c = style::series_colour(k);
        chart
            .draw_series(missing.iter().map(|&p| Cross::new(p, 6, c.stroke_width(2))))
            .map_err(s)?;
    }
    legend(&mut chart, SeriesLabelPosition::UpperRight)
}

/// One row of `pass_sweep_summary.parquet`, as the figure reads it.
struct SweepD90 {
    speed_index: usize,
    location_index: usize,
    noise_level: f64,
    sweep: String,
    passes: usize,
    d90: f64,
}

fn sweep_d90s(t: &Table) -> Result<Vec<SweepD90>, String> {
    let v = Cols {
        name: "pass_sweep_summary",
        t,
    };
    let (si, li, noise) = (
        v.usizes("speed_index")?,
        v.usizes("location_index")?,
        v.f64s("noise_level")?,
    );
    let (sweep, passes, d90) = (v.strs("sweep")?, v.usizes("passes")?, v.f64s("d90")?);
    Ok((0..t.rows())
        .map(|i| SweepD90 {
            speed_index: si[i],
            location_index: li[i],
            noise_level: noise[i],
            sweep: sweep[i].clone(),
            passes: passes[i],
            d90: d90[i],
        })
        .collect())
}

fn d90_figures<'b>(data: &'b FigureData<'_>) -> Vec<Figure<'b>> {
    let Some(table) = data
        .tables
        .get("pass_sweep_summary")
        .filter(|t| t.rows() > 0)
    else {
        return Vec::new();
    };
    data.groups()
        .into_iter()
        .map(|g| Figure {
            stem: group_stem("d90_vs_passes", None, g.kmh, g.elements),
            size: LINE_FIGURE,
            draw: Box::new(move |root, _| draw_d90(root, table, &g)),
        })
        .collect()
}

fn draw_d90(root: &Canvas, table: &Table, g: &Group) -> Result<(), String> {
    let rows: Vec<SweepD90> = sweep_d90s(table)?
        .into_iter()
        .filter(|r| r.speed_index == g.speed_index && r.location_index == g.location_index)
        .collect();
    let k_max = rows.iter().map(|r| r.passes).max().unwrap_or(1) as f64;
    let top = top_level(g);
    let title = format!(
        "d90 against passes averaged: tested (solid), baseline (dashed) ({})",
        g.label
    );
    let mut chart = line_chart(
        root,
        &title,
        &Axis {
            lo: 0.0,
            hi: 1.05 * k_max,
            desc: "passes averaged (K_test or K_baseline)",
            labels: 10,
        },
        &Axis {
            lo: 0.0,
            hi: 100.0 * top,
            desc: "d90 (loss of section depth), %",
            labels: 10,
        },
    )?;
    for (k, &eps) in g.noise().iter().filter(|&&e| e > 0.0).enumerate() {
        let series = |sweep: &str| -> Vec<(f64, f64)> {
            let mut v: Vec<(f64, f64)> = rows
                .iter()
                .filter(|r| r.noise_level.to_bits() == eps.to_bits() && r.sweep == sweep)
                .map(|r| (r.passes as f64, 100.0 * r.d90))
                .filter(|(_, y)| y.is_finite())
                .collect();
            v.sort_by(|a, b| a.0.total_cmp(&b.0));
            v
        };
        line_with_markers(
            &mut chart,
            k,
            &series("tested"),
            format!("noise {} %", style::pct(eps)),
        )?;
        let c = style::series_colour(k);
        let baseline = series("baseline");
        chart
            .draw_series(
                baseline
                    .iter()
                    .map(|&p| Circle::new(p, 4, c.stroke_width(2))),
            )
            .map_err(s)?;
        chart
            .draw_series(DashedLineSeries::new(baseline, 8, 5, c.stroke_width(2)))
            .map_err(s)?;
    }
    legend(&mut chart, SeriesLabelPosition::UpperRight)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stems_carry_their_group() {
        assert!((PASSES_NEEDED.is_stem)("passes_needed_120kmh_el22-23"));
        assert!((D90_VS_PASSES.is_stem)("d90_vs_passes_120kmh_el22-23"));
        assert!(!(PASSES_NEEDED.is_stem)("d90_vs_passes_120kmh_el22-23"));
    }

    /// The smallest swept K_test with POD ≥ 0.9 per damaged level; none when no count
    /// reaches it; the baseline sweep and the control ignored.
    #[test]
    fn passes_needed_is_the_smallest_count_reaching_the_target() {
        let p = |scenario, sweep: &str, passes, pod| SweepPoint {
            scenario,
            sweep: sweep.into(),
            passes,
            pod,
        };
        let points = [
            p(1, "tested", 1, 0.5),
            p(1, "tested", 2, 0.95),
            p(1, "tested", 4, 0.99),
            p(1, "baseline", 1, 0.99),
            p(2, "tested", 1, 0.2),
            p(2, "tested", 2, 0.3),
            p(2, "baseline", 4, 0.95),
            p(3, "tested", 1, 0.9),
        ];
        let needed = passes_needed(&points, &[(2, 0.2), (0, 0.0), (1, 0.1), (3, 0.3)]);
        assert_eq!(needed, [(0.1, Some(2)), (0.2, None), (0.3, Some(1))]);
    }
}
