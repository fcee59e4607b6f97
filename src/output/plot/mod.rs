//! The figures of a study, drawn from its tables by one registry ([`FIGURES`]) that both
//! `driveby run` (PNG, [`DEFAULT_DPI`]) and `driveby plot DIR --format png|svg|pdf --dpi N`
//! go through:
//!
//! - `difference_map_*` ([`maps`]): the paper's Figures 5, 6 and 8 — front bogie position
//!   on the bridge × scale (right axis: pseudo-frequency F = F_c/(s·Δ), paper Eq. 6),
//!   colour = W(baseline) − W(damaged) on a diverging scale symmetric about 0, a vertical
//!   line at the damage centre and a cross at the maximum |difference|;
//! - `max_difference_vs_damage` ([`damage`]): maximum difference vs damage level,
//!   noise-free (Figure 7);
//! - `pod_vs_damage_*` ([`pod`]): POD vs damage level per noise level with the 95 %
//!   Clopper–Pearson band and d90 (or its bound) in the legend;
//! - `detectability_map_*` ([`pod`]): damage × noise, colour = POD, with the POD = 0.9
//!   contour;
//! - `d90_by_configuration_*` ([`d90`], variability studies): d90 per configuration at each
//!   noise level;
//! - `roc_*` and `pod_model_*` ([`bounds`], the detection limits): the ROC of the paper's
//!   rule, the scan and the matched-filter bound; the MIL-HDBK-1823A hit/miss fit with its
//!   95 % lower bound over the Monte Carlo POD;
//! - `passes_needed_*` and `d90_vs_passes_*` ([`passes`], the pass-count sweep): the tested
//!   passes needed for POD 0.9 against damage per noise level, and d90 against the passes
//!   averaged.
//!
//! **Adding a figure.** Write a module with a [`FigureKind`] — the tables it reads, the
//! function that lays out its figures from a [`FigureData`] (each a file stem, a size and a
//! drawing closure), and the test of its file stems — and list it in [`FIGURES`]. `run`,
//! `plot`, the formats, the atomic writes and stale-file removal then come with it. A figure
//! that reads a table of its own (`roc.parquet`) takes it from [`FigureData::tables`] (add
//! its stem to the kind's `tables`, and `run` keeps it in memory for the figures). Draw
//! with [`chart`] (a titled line chart, series with markers, the legend), [`style`] (sizes,
//! palette, decimal ticks, the axis guard) and [`names`] (file names that carry values) to
//! look like the other figures.
//!
//! Figures are drawn as SVG and rendered from it ([`render`]); text uses the font shipped
//! in `assets/`. A figure is written to a temporary file beside its destination and renamed
//! into place.

pub mod bounds;
pub mod chart;
pub mod d90;
pub mod damage;
pub mod data;
pub mod maps;
pub mod names;
pub mod passes;
pub mod pod;
pub mod render;
pub mod style;

use std::io::Write;
use std::path::{Path, PathBuf};

use rayon::prelude::*;

pub use data::{FigureData, Tables};
pub use maps::{MapView, draw_difference_map};
pub use render::{Canvas, CellLayers, DEFAULT_DPI, DPI_RANGE, FigureFormat, PixelCell};

use super::OutputError;

/// How a [`Figure`] draws itself on a [`Canvas`].
pub type Draw<'a> = Box<dyn Fn(&Canvas, &mut CellLayers) -> Result<(), String> + Send + Sync + 'a>;

/// One figure to draw: its file stem (the name without the extension), its size in CSS
/// pixels (96 per inch) and how to draw it.
pub struct Figure<'a> {
    pub stem: String,
    pub size: (u32, u32),
    pub draw: Draw<'a>,
}

/// A kind of figure, as [`FIGURES`] lists it.
pub struct FigureKind {
    /// The tables (file stems) its figures are drawn from; `plot` reads these.
    pub tables: &'static [&'static str],
    /// Its figures for a dataset (none when the tables it needs are missing or empty).
    pub figures: for<'b, 'a> fn(&'b FigureData<'a>) -> Vec<Figure<'b>>,
    /// Whether a file stem is one of its figures' (stale-file removal, `output::folder`).
    pub is_stem: fn(&str) -> bool,
}

/// Every kind of figure, in the order they are written.
pub const FIGURES: &[FigureKind] = &[
    maps::KIND,
    damage::KIND,
    pod::CURVES,
    pod::MAP,
    d90::KIND,
    bounds::ROC,
    bounds::POD_MODEL,
    passes::PASSES_NEEDED,
    passes::D90_VS_PASSES,
];

/// The tables every figure of [`FIGURES`] reads, each once.
pub fn figure_tables() -> Vec<&'static str> {
    let mut v: Vec<&'static str> = Vec::new();
    for t in FIGURES.iter().flat_map(|k| k.tables.iter()) {
        if !v.contains(t) {
            v.push(t);
        }
    }
    v
}

/// Whether `name` is the name of a figure file (any kind, any format, or an earlier
/// version's name).
pub fn is_plot_name(name: &str) -> bool {
    names::is_figure_name(name, FIGURES)
}

/// Draws `fig` and writes it to `path` in `format` (atomically).
///
/// # Errors
/// A drawing or I/O failure, naming the file.
pub fn write_figure(
    path: &Path,
    fig: &Figure,
    format: FigureFormat,
    dpi: u32,
) -> Result<(), OutputError> {
    let bytes = render_figure(fig, format, dpi).map_err(|message| OutputError::Format {
        path: path.to_path_buf(),
        message,
    })?;
    write_bytes(path, &bytes)
}

fn render_figure(fig: &Figure, format: FigureFormat, dpi: u32) -> Result<Vec<u8>, String> {
    render::draw_svg(fig.size, |root, layers| (fig.draw)(root, layers))?.encode(format, dpi)
}

fn write_bytes(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    super::table::write_atomically(path, |f| {
        f.write_all(bytes).map_err(|source| OutputError::Io {
            path: path.to_path_buf(),
            source,
        })
    })
}

/// Writes every figure of `data` into `dir` as `{stem}.{format}`, each drawn and written
/// (atomically) by its own job, the jobs in parallel; returns the paths written, in
/// [`FIGURES`] order.
///
/// # Errors
/// The first failure in that order: a drawing or I/O failure, naming the file.
pub fn write_figures(
    dir: &Path,
    data: &FigureData,
    format: FigureFormat,
    dpi: u32,
) -> Result<Vec<PathBuf>, OutputError> {
    let figures: Vec<Figure> = FIGURES.iter().flat_map(|k| (k.figures)(data)).collect();
    figures
        .par_iter()
        .with_max_len(1)
        .map(|f| {
            let path = dir.join(format!("{}.{}", f.stem, format.extension()));
            write_figure(&path, f, format, dpi).map(|()| path)
        })
        // Gathered in order first, so that the error reported is the first in that order
        // (rayon's collect into a Result returns any one of them).
        .collect::<Vec<_>>()
        .into_iter()
        .collect()
}

/// The tables of [`figure_tables`] in `dir`, read back, and every figure drawn from them
/// into `out` (`driveby plot`). Returns the paths written.
///
/// # Errors
/// A table that cannot be read or lacks a column a figure needs, or a failed write.
pub fn plot_folder(
    dir: &Path,
    out: &Path,
    format: FigureFormat,
    dpi: u32,
) -> Result<Vec<PathBuf>, OutputError> {
    let tables = Tables::read(dir, &figure_tables())?;
    let data = FigureData::new(&tables).map_err(|message| OutputError::Format {
        path: dir.to_path_buf(),
        message,
    })?;
    std::fs::create_dir_all(out).map_err(|source| OutputError::Io {
        path: out.to_path_buf(),
        source,
    })?;
    write_figures(out, &data, format, dpi)
}
