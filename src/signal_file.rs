//! Reading one signal — a named numeric column — from a `.parquet` or `.csv` file, with the
//! sampling period inferred from a `time_s` column when there is one ([`read_signal`], `driveby
//! cwt --input`), and several named columns of numbers or labels at once ([`read_columns`],
//! the recordings of `driveby detect`). The data files driveby reads; everything it writes is
//! [`crate::output`].
//!
//! Rules, each failure naming the file, the column and (where there is one) the row:
//! the column must exist (else the available columns are listed); every sample must be a
//! finite number (no text, no null, no NaN or ±∞); the signal must not be empty; `time_s`,
//! when present and the signal has two or more samples, must increase uniformly: every step
//! within 1e-6 (relative) of the first, which is the inferred Δ and must be positive.
//! Rows are counted from 1 over the data (the CSV header is line 1, data row r is line r + 1).

use std::fs::File;
use std::path::{Path, PathBuf};

use arrow_array::{
    Array, Float32Array, Float64Array, Int32Array, Int64Array, LargeStringArray, RecordBatch,
    StringArray, UInt32Array, UInt64Array,
};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;

/// The name of the time column used to infer the sampling period.
pub const TIME_COLUMN: &str = "time_s";

/// Relative tolerance on the uniformity of `time_s` steps.
pub const UNIFORM_STEP_RTOL: f64 = 1e-6;

/// A signal read from a file.
#[derive(Debug, Clone, PartialEq)]
pub struct Signal {
    pub values: Vec<f64>,
    /// Δ from `time_s` (None when the file has no such column or one sample only).
    pub dt_s: Option<f64>,
    /// The first `time_s` value (0 without a `time_s` column).
    pub t0_s: f64,
}

/// A failure to read a signal file.
#[derive(Debug, thiserror::Error)]
pub enum SignalFileError {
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
    #[error("{path}: no column `{column}` (available: {available})")]
    MissingColumn {
        path: PathBuf,
        column: String,
        available: String,
    },
    #[error("{path}: column `{column}`, row {row}: {problem}")]
    BadValue {
        path: PathBuf,
        column: String,
        row: usize,
        problem: String,
    },
    #[error("{path}: column `{column}` has no samples (the signal is empty)")]
    Empty { path: PathBuf, column: String },
    #[error(
        "{path}: column `time_s`, row {row}: step {step} s differs from the first step {dt} s \
         by more than {rtol} (relative); the samples must be uniform"
    )]
    NonUniformTime {
        path: PathBuf,
        row: usize,
        step: f64,
        dt: f64,
        rtol: f64,
    },
    #[error("{path}: column `time_s`: the first step {dt} s must be positive")]
    NonIncreasingTime { path: PathBuf, dt: f64 },
}

/// Reads column `column` of `path` (`.parquet` or `.csv`) and, when present, infers Δ from
/// its `time_s` column.
///
/// # Errors
/// See the module docs; every error names the file.
pub fn read_signal(path: &Path, column: &str) -> Result<Signal, SignalFileError> {
    let mut requests = vec![ColumnRequest::number(column)];
    if column != TIME_COLUMN {
        requests.push(ColumnRequest::number(TIME_COLUMN).optional());
    }
    let mut read = read_columns(path, &requests)?.into_iter();
    let values = read.next().flatten().map(ColumnValues::into_numbers);
    let values = values.expect("a required column is always read");
    let time = match read.next() {
        Some(time) => time.map(ColumnValues::into_numbers),
        None => Some(values.clone()),
    };
    if values.is_empty() {
        return Err(SignalFileError::Empty {
            path: path.to_path_buf(),
            column: column.to_string(),
        });
    }
    let t0_s = time
        .as_ref()
        .and_then(|t| t.first().copied())
        .unwrap_or(0.0);
    let dt_s = match time {
        Some(t) if t.len() >= 2 => Some(uniform_step(path, &t)?),
        _ => None,
    };
    Ok(Signal { values, dt_s, t0_s })
}

/// How the cells of a column are read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ColumnKind {
    /// Finite numbers (any integer or float type in Parquet; a parsable number in CSV).
    Number,
    /// Labels: the text of each cell (a Parquet string or integer column; any CSV cell).
    Label,
}

/// One column to read: its name, how to read it, and whether it must exist.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ColumnRequest<'a> {
    pub name: &'a str,
    pub kind: ColumnKind,
    pub required: bool,
}

impl<'a> ColumnRequest<'a> {
    /// A required column of numbers.
    pub fn number(name: &'a str) -> Self {
        Self {
            name,
            kind: ColumnKind::Number,
            required: true,
        }
    }
    /// A required column of labels.
    pub fn label(name: &'a str) -> Self {
        Self {
            name,
            kind: ColumnKind::Label,
            required: true,
        }
    }
    /// The same column, read only when the file has it.
    pub fn optional(self) -> Self {
        Self {
            required: false,
            ..self
        }
    }
}

/// The cells of one column, in row order.
#[derive(Debug, Clone, PartialEq)]
pub enum ColumnValues {
    Numbers(Vec<f64>),
    Labels(Vec<String>),
}

impl ColumnValues {
    /// The numbers of a [`ColumnKind::Number`] column.
    ///
    /// # Panics
    /// On a column of labels (the caller asked for numbers).
    pub fn into_numbers(self) -> Vec<f64> {
        match self {
            Self::Numbers(v) => v,
            Self::Labels(_) => panic!("into_numbers: the column was read as labels"),
        }
    }
    /// The labels of a [`ColumnKind::Label`] column.
    ///
    /// # Panics
    /// On a column of numbers.
    pub fn into_labels(self) -> Vec<String> {
        match self {
            Self::Labels(v) => v,
            Self::Numbers(_) => panic!("into_labels: the column was read as numbers"),
        }
    }
    fn new(kind: ColumnKind) -> Self {
        match kind {
            ColumnKind::Number => Self::Numbers(Vec::new()),
            ColumnKind::Label => Self::Labels(Vec::new()),
        }
    }
    fn len(&self) -> usize {
        match self {
            Self::Numbers(v) => v.len(),
            Self::Labels(v) => v.len(),
        }
    }
}

/// The column names of `path` (`.parquet` or `.csv`), in file order.
///
/// # Errors
/// An unreadable file or an unknown extension, naming the file.
pub fn column_names(path: &Path) -> Result<Vec<String>, SignalFileError> {
    match extension(path)? {
        Format::Csv => {
            let mut reader = csv_reader(path)?;
            let headers = reader.headers().map_err(|e| csv_format(path, e))?;
            Ok(headers.iter().map(String::from).collect())
        }
        Format::Parquet => {
            let builder = parquet_builder(path)?;
            Ok(builder
                .schema()
                .fields()
                .iter()
                .map(|f| f.name().clone())
                .collect())
        }
    }
}

/// Reads the requested columns of `path` (`.parquet` or `.csv`), in request order: `None`
/// for an optional column the file lacks. Every number must be finite; no cell may be null.
///
/// # Errors
/// A missing required column (listing the available ones), a cell that is not a number, not
/// finite or null (naming the column and the row, rows counted from 1 over the data), an
/// unreadable file; every error names the file.
pub fn read_columns(
    path: &Path,
    requests: &[ColumnRequest<'_>],
) -> Result<Vec<Option<ColumnValues>>, SignalFileError> {
    match extension(path)? {
        Format::Csv => read_csv(path, requests),
        Format::Parquet => read_parquet(path, requests),
    }
}

enum Format {
    Csv,
    Parquet,
}

fn extension(path: &Path) -> Result<Format, SignalFileError> {
    match path.extension().and_then(|e| e.to_str()) {
        Some("parquet") => Ok(Format::Parquet),
        Some("csv") => Ok(Format::Csv),
        _ => Err(SignalFileError::Extension {
            path: path.to_path_buf(),
        }),
    }
}

fn uniform_step(path: &Path, t: &[f64]) -> Result<f64, SignalFileError> {
    let dt = t[1] - t[0];
    if dt.is_nan() || dt <= 0.0 {
        return Err(SignalFileError::NonIncreasingTime {
            path: path.to_path_buf(),
            dt,
        });
    }
    for (i, w) in t.windows(2).enumerate() {
        let step = w[1] - w[0];
        if (step - dt).abs() > UNIFORM_STEP_RTOL * dt {
            return Err(SignalFileError::NonUniformTime {
                path: path.to_path_buf(),
                row: i + 2,
                step,
                dt,
                rtol: UNIFORM_STEP_RTOL,
            });
        }
    }
    Ok(dt)
}

fn bad_value(path: &Path, column: &str, row: usize, problem: String) -> SignalFileError {
    SignalFileError::BadValue {
        path: path.to_path_buf(),
        column: column.to_string(),
        row,
        problem,
    }
}

fn check_finite(path: &Path, column: &str, row: usize, v: f64) -> Result<f64, SignalFileError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(bad_value(
            path,
            column,
            row,
            format!("sample {v} is not a finite number"),
        ))
    }
}

fn missing(path: &Path, column: &str, available: Vec<&str>) -> SignalFileError {
    SignalFileError::MissingColumn {
        path: path.to_path_buf(),
        column: column.to_string(),
        available: available.join(", "),
    }
}

fn csv_format(path: &Path, e: csv::Error) -> SignalFileError {
    SignalFileError::Format {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

fn csv_reader(path: &Path) -> Result<csv::Reader<File>, SignalFileError> {
    let file = File::open(path).map_err(|source| SignalFileError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(file))
}

type Read = Vec<Option<ColumnValues>>;

fn read_csv(path: &Path, requests: &[ColumnRequest<'_>]) -> Result<Read, SignalFileError> {
    let mut reader = csv_reader(path)?;
    let headers = reader.headers().map_err(|e| csv_format(path, e))?.clone();
    let mut wanted = Vec::with_capacity(requests.len());
    for r in requests {
        match headers.iter().position(|h| h == r.name) {
            Some(i) => wanted.push(Some(i)),
            None if r.required => return Err(missing(path, r.name, headers.iter().collect())),
            None => wanted.push(None),
        }
    }
    let mut out: Read = requests
        .iter()
        .zip(&wanted)
        .map(|(r, w)| w.map(|_| ColumnValues::new(r.kind)))
        .collect();
    for (r, record) in reader.records().enumerate() {
        let row = r + 1;
        let record = record.map_err(|e| csv_format(path, e))?;
        for ((request, &index), values) in requests.iter().zip(&wanted).zip(out.iter_mut()) {
            let (Some(i), Some(values)) = (index, values.as_mut()) else {
                continue;
            };
            let text = record.get(i).unwrap_or("");
            match values {
                ColumnValues::Numbers(v) => {
                    let x: f64 = text.parse().map_err(|_| {
                        bad_value(
                            path,
                            request.name,
                            row,
                            format!("`{text}` is not a number (line {})", row + 1),
                        )
                    })?;
                    v.push(check_finite(path, request.name, row, x)?);
                }
                ColumnValues::Labels(v) => v.push(text.to_string()),
            }
        }
    }
    Ok(out)
}

fn parquet_builder(path: &Path) -> Result<ParquetRecordBatchReaderBuilder<File>, SignalFileError> {
    let file = File::open(path).map_err(|source| SignalFileError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    ParquetRecordBatchReaderBuilder::try_new(file).map_err(|e| SignalFileError::Format {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}

fn read_parquet(path: &Path, requests: &[ColumnRequest<'_>]) -> Result<Read, SignalFileError> {
    let format = |message: String| SignalFileError::Format {
        path: path.to_path_buf(),
        message,
    };
    let builder = parquet_builder(path)?;
    let schema = builder.schema().clone();
    let mut out: Read = Vec::with_capacity(requests.len());
    for r in requests {
        if schema.index_of(r.name).is_ok() {
            out.push(Some(ColumnValues::new(r.kind)));
        } else if r.required {
            let available = schema.fields().iter().map(|f| f.name().as_str()).collect();
            return Err(missing(path, r.name, available));
        } else {
            out.push(None);
        }
    }
    let reader = builder.build().map_err(|e| format(e.to_string()))?;
    for batch in reader {
        let batch = batch.map_err(|e| format(e.to_string()))?;
        for (request, values) in requests.iter().zip(out.iter_mut()) {
            if let Some(values) = values.as_mut() {
                append_column(path, &batch, request.name, values)?;
            }
        }
    }
    Ok(out)
}

/// Appends the column `name` of `batch` to `out` (rows continue from `out`'s length).
fn append_column(
    path: &Path,
    batch: &RecordBatch,
    name: &str,
    out: &mut ColumnValues,
) -> Result<(), SignalFileError> {
    let array = batch
        .column_by_name(name)
        .expect("the schema was checked to hold the column");
    let first_row = out.len() + 1;
    let any = array.as_any();
    let not_null = |i: usize| {
        if array.is_null(i) {
            Err(bad_value(
                path,
                name,
                first_row + i,
                "the sample is null".into(),
            ))
        } else {
            Ok(i)
        }
    };
    let get: Option<Box<dyn Fn(usize) -> f64>> = if let Some(a) = any.downcast_ref::<Float64Array>()
    {
        Some(Box::new(move |i| a.value(i)))
    } else if let Some(a) = any.downcast_ref::<Float32Array>() {
        Some(Box::new(move |i| f64::from(a.value(i))))
    } else if let Some(a) = any.downcast_ref::<Int64Array>() {
        Some(Box::new(move |i| a.value(i) as f64))
    } else if let Some(a) = any.downcast_ref::<Int32Array>() {
        Some(Box::new(move |i| f64::from(a.value(i))))
    } else if let Some(a) = any.downcast_ref::<UInt64Array>() {
        Some(Box::new(move |i| a.value(i) as f64))
    } else if let Some(a) = any.downcast_ref::<UInt32Array>() {
        Some(Box::new(move |i| f64::from(a.value(i))))
    } else {
        None
    };
    match out {
        ColumnValues::Numbers(v) => {
            let Some(get) = get else {
                return Err(bad_value(
                    path,
                    name,
                    first_row,
                    format!("the column has type {}, not a number", array.data_type()),
                ));
            };
            for i in 0..array.len() {
                v.push(check_finite(path, name, first_row + i, get(not_null(i)?))?);
            }
        }
        ColumnValues::Labels(v) => {
            let text: Box<dyn Fn(usize) -> String> =
                if let Some(a) = any.downcast_ref::<StringArray>() {
                    Box::new(move |i| a.value(i).to_string())
                } else if let Some(a) = any.downcast_ref::<LargeStringArray>() {
                    Box::new(move |i| a.value(i).to_string())
                } else if let (Some(get), false) = (get, array.data_type().is_floating()) {
                    Box::new(move |i| format!("{}", get(i)))
                } else {
                    return Err(bad_value(
                        path,
                        name,
                        first_row,
                        format!(
                            "the column has type {}, not text or an integer",
                            array.data_type()
                        ),
                    ));
                };
            for i in 0..array.len() {
                v.push(text(not_null(i)?));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::{Column, Table};

    fn temp(name: &str, text: &str) -> (tempfile::TempDir, PathBuf) {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        (dir, p)
    }

    #[test]
    fn csv_with_uniform_time_infers_dt() {
        let (_d, p) = temp("s.csv", "time_s,acc\n0,1.5\n0.001,-2\n0.002,3e-1\n");
        let s = read_signal(&p, "acc").unwrap();
        assert_eq!(s.values, vec![1.5, -2.0, 0.3]);
        assert!((s.dt_s.unwrap() - 1e-3).abs() < 1e-15);
    }

    #[test]
    fn csv_errors_name_column_and_row() {
        let (_d, p) = temp("s.csv", "time_s,acc\n0,1\n0.001,x\n");
        let e = read_signal(&p, "acc").unwrap_err().to_string();
        assert!(
            e.contains("column `acc`, row 2") && e.contains("`x`"),
            "{e}"
        );
        let (_d, p) = temp("s.csv", "time_s,acc\n0,1\n0.001,NaN\n");
        let e = read_signal(&p, "acc").unwrap_err().to_string();
        assert!(e.contains("row 2") && e.contains("not a finite"), "{e}");
        let e = read_signal(&p, "nope").unwrap_err().to_string();
        assert!(
            e.contains("no column `nope`") && e.contains("time_s, acc"),
            "{e}"
        );
        let (_d, p) = temp("s.csv", "time_s,acc\n0,1\n0.001,2\n0.0025,3\n");
        let e = read_signal(&p, "acc").unwrap_err().to_string();
        assert!(e.contains("row 3") && e.contains("uniform"), "{e}");
        let (_d, p) = temp("s.csv", "time_s,acc\n");
        let e = read_signal(&p, "acc").unwrap_err().to_string();
        assert!(e.contains("empty"), "{e}");
    }

    #[test]
    fn parquet_round_trip_and_null_free_numeric_types() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s.parquet");
        Table::new()
            .with("time_s", Column::F64(vec![0.0, 0.5, 1.0]))
            .with("v", Column::F64(vec![1.0, 2.0, 4.0]))
            .with("k", Column::I64(vec![7, 8, 9]))
            .with(
                "name",
                Column::Str(vec!["a".into(), "b".into(), "c".into()]),
            )
            .write(&p)
            .unwrap();
        let s = read_signal(&p, "v").unwrap();
        assert_eq!((s.values, s.dt_s), (vec![1.0, 2.0, 4.0], Some(0.5)));
        assert_eq!(read_signal(&p, "k").unwrap().values, vec![7.0, 8.0, 9.0]);
        let e = read_signal(&p, "name").unwrap_err().to_string();
        assert!(
            e.contains("column `name`") && e.contains("not a number"),
            "{e}"
        );
        let e = read_signal(&p, "zz").unwrap_err().to_string();
        assert!(e.contains("available: time_s, v, k, name"), "{e}");
    }

    #[test]
    fn read_columns_reads_numbers_and_labels_in_request_order() {
        let (_d, p) = temp("r.csv", "pass,time_s,acc\n3,0,1.5\nb,0.01,2\n");
        let got = read_columns(
            &p,
            &[
                ColumnRequest::number("acc"),
                ColumnRequest::label("pass"),
                ColumnRequest::number("x_m").optional(),
            ],
        )
        .unwrap();
        assert_eq!(
            got,
            vec![
                Some(ColumnValues::Numbers(vec![1.5, 2.0])),
                Some(ColumnValues::Labels(vec!["3".into(), "b".into()])),
                None
            ]
        );
        assert_eq!(column_names(&p).unwrap(), ["pass", "time_s", "acc"]);
        let e = read_columns(&p, &[ColumnRequest::number("x_m")]).unwrap_err();
        assert!(e.to_string().contains("no column `x_m`"), "{e}");

        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("r.parquet");
        Table::new()
            .with("pass", Column::I64(vec![7, 7, 8]))
            .with(
                "name",
                Column::Str(vec!["a".into(), "b".into(), "c".into()]),
            )
            .with("v", Column::F64(vec![1.0, f64::NAN, 3.0]))
            .write(&p)
            .unwrap();
        let got = read_columns(
            &p,
            &[ColumnRequest::label("pass"), ColumnRequest::label("name")],
        )
        .unwrap();
        assert_eq!(
            got[0],
            Some(ColumnValues::Labels(vec![
                "7".into(),
                "7".into(),
                "8".into()
            ]))
        );
        assert_eq!(
            got[1],
            Some(ColumnValues::Labels(vec![
                "a".into(),
                "b".into(),
                "c".into()
            ]))
        );
        let e = read_columns(&p, &[ColumnRequest::number("v")]).unwrap_err();
        assert!(
            e.to_string().contains("column `v`, row 2") && e.to_string().contains("not a finite"),
            "{e}"
        );
        let e = read_columns(&p, &[ColumnRequest::label("v")]).unwrap_err();
        assert!(e.to_string().contains("not text or an integer"), "{e}");
    }
}
