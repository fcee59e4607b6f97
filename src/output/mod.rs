//! Everything that becomes a file: columnar tables (Parquet / CSV, always written atomically),
//! PNG plots, the run manifest and the resume journal. With [`crate::signal_file`] (which
//! reads the data files driveby takes in) the only module that touches arrow and parquet;
//! the only one that touches plotters.
pub mod bounds;
pub mod detection;
pub mod export;
pub mod folder;
pub mod journal;
pub mod manifest;
pub mod mat;
pub mod meta;
pub mod pass_sweep;
pub mod plot;
pub mod results;
pub mod shard;
pub mod table;
pub mod units;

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
    /// Another run holds the folder's lock (`folder::RunLock`).
    #[error(
        "{dir}: another driveby run (pid {pid}) is writing into this folder; wait for it to \
         finish or give another --out (lock file {lock})",
        dir = dir.display(),
        lock = dir.join(folder::LOCK_FILE).display()
    )]
    Busy { dir: PathBuf, pid: String },
    #[error("{path}: unsupported file extension (use .parquet or .csv)")]
    Extension { path: PathBuf },
}
