//! `driveby export`: every Parquet table of a folder as CSV or as a MATLAB Level 5 MAT file
//! ([`super::mat`]), each written atomically. CSV: NULL is an empty cell, integer lists are
//! `22;23`; the units of every table's columns go to one `units.csv` (`table,column,unit`),
//! since a CSV has no field metadata. MAT: one file per table with the structs `data`,
//! `units` and `metadata`.

use std::path::{Path, PathBuf};

use super::OutputError;
use super::table::{Column, Table, write_atomically};

/// The flat format of an export.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExportFormat {
    Csv,
    Mat,
}

/// Converts every `*.parquet` in `dir` (sorted by name) into `out` (created if missing).
/// Returns the files written; empty when `dir` holds no Parquet file.
///
/// # Errors
/// An unreadable folder or table, or a failed write (naming the file).
pub fn export_dir(
    dir: &Path,
    out: &Path,
    format: ExportFormat,
) -> Result<Vec<PathBuf>, OutputError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| OutputError::Io { path, source }
    };
    let mut tables: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(io(dir))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().and_then(|e| e.to_str()) == Some("parquet"))
        .collect();
    tables.sort();
    if tables.is_empty() {
        return Ok(vec![]);
    }
    std::fs::create_dir_all(out).map_err(io(out))?;
    let mut written = Vec::new();
    let (mut t_col, mut c_col, mut u_col) = (vec![], vec![], vec![]);
    for p in &tables {
        let table = Table::read_parquet(p)?;
        let stem = p.file_stem().and_then(|s| s.to_str()).unwrap_or("table");
        for (name, _) in &table.columns {
            t_col.push(stem.to_string());
            c_col.push(name.clone());
            u_col.push(super::units::unit_of(name).unwrap_or("").to_string());
        }
        let dest = out.join(format!(
            "{stem}.{}",
            match format {
                ExportFormat::Csv => "csv",
                ExportFormat::Mat => "mat",
            }
        ));
        match format {
            ExportFormat::Csv => table.write(&dest)?,
            ExportFormat::Mat => write_atomically(&dest, |f| {
                super::mat::write_mat_to(&table, std::io::BufWriter::new(f)).map_err(io(&dest))
            })?,
        }
        written.push(dest);
    }
    if format == ExportFormat::Csv {
        let units = Table::new()
            .with("table", Column::Str(t_col))
            .with("column", Column::Str(c_col))
            .with("unit", Column::Str(u_col));
        let dest = out.join("units.csv");
        units.write(&dest)?;
        written.push(dest);
    }
    Ok(written)
}
