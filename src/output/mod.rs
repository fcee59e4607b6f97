//! Everything that becomes a file: columnar tables (Parquet / CSV, always written atomically),
//! PNG plots and the run manifest. The only module that touches arrow, parquet and plotters.
pub mod journal;
pub mod manifest;
pub mod plot;
pub mod results;
pub mod signal_file;
pub mod table;

pub use table::{Column, Table};

use std::path::PathBuf;

/// A failure to write (or read) a file.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Format { path: PathBuf, message: String },
    #[error("{path}: unsupported file extension (use .parquet or .csv)")]
    Extension { path: PathBuf },
}
