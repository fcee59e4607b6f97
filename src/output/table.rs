//! A small columnar table and its writers: Parquet (snappy, with key–value metadata) and
//! CSV, and the Parquet reader `driveby export` converts them back with. Nullable columns
//! ([`Column::OptF64`], [`Column::OptI64`]) hold "not applicable" as a real NULL (an empty
//! CSV cell), never NaN or −1; every field carries its unit in its metadata
//! ([`super::units`]). Files are written to a temporary file in the destination folder and renamed into
//! place, so an interrupted run never leaves a partial file that looks complete.

use std::io::Write;
use std::path::Path;
use std::sync::Arc;

use arrow_array::builder::{Int64Builder, ListBuilder};
use arrow_array::cast::AsArray;
use arrow_array::types::{Float64Type, Int64Type};
use arrow_array::{
    Array, ArrayRef, BooleanArray, Float64Array, Int64Array, RecordBatch, StringArray,
};
use arrow_schema::{DataType, Field, Schema};
use parquet::arrow::ArrowWriter;
use parquet::basic::Compression;
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;

use super::OutputError;

/// One column's values.
#[derive(Debug, Clone, PartialEq)]
pub enum Column {
    F64(Vec<f64>),
    I64(Vec<i64>),
    Bool(Vec<bool>),
    Str(Vec<String>),
    /// A list of integers per row (Parquet `list<int64>`; CSV: `22;23`).
    ListI64(Vec<Vec<i64>>),
    /// Nullable floats: `None` is NULL ("not applicable"), not NaN.
    OptF64(Vec<Option<f64>>),
    /// Nullable integers: `None` is NULL, not a −1 sentinel.
    OptI64(Vec<Option<i64>>),
}

impl Column {
    pub fn len(&self) -> usize {
        match self {
            Self::F64(v) => v.len(),
            Self::I64(v) => v.len(),
            Self::Bool(v) => v.len(),
            Self::Str(v) => v.len(),
            Self::ListI64(v) => v.len(),
            Self::OptF64(v) => v.len(),
            Self::OptI64(v) => v.len(),
        }
    }

    /// Whether the column may hold NULLs (its Parquet field is nullable).
    pub fn is_nullable(&self) -> bool {
        matches!(self, Self::OptF64(_) | Self::OptI64(_))
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn data_type(&self) -> DataType {
        match self {
            Self::F64(_) | Self::OptF64(_) => DataType::Float64,
            Self::I64(_) | Self::OptI64(_) => DataType::Int64,
            Self::Bool(_) => DataType::Boolean,
            Self::Str(_) => DataType::Utf8,
            Self::ListI64(_) => DataType::List(Arc::new(Field::new("item", DataType::Int64, true))),
        }
    }

    fn to_array(&self) -> ArrayRef {
        match self {
            Self::F64(v) => Arc::new(Float64Array::from(v.clone())),
            Self::I64(v) => Arc::new(Int64Array::from(v.clone())),
            Self::Bool(v) => Arc::new(BooleanArray::from(v.clone())),
            Self::Str(v) => Arc::new(StringArray::from(v.clone())),
            Self::ListI64(v) => {
                let mut b = ListBuilder::new(Int64Builder::new());
                for row in v {
                    b.values().append_slice(row);
                    b.append(true);
                }
                Arc::new(b.finish())
            }
            Self::OptF64(v) => Arc::new(Float64Array::from(v.clone())),
            Self::OptI64(v) => Arc::new(Int64Array::from(v.clone())),
        }
    }

    /// The column of an Arrow array (the types [`Column`] writes), or `None` for another
    /// type. A nullable array without NULLs reads as the plain variant.
    fn from_array(a: &dyn Array) -> Option<Self> {
        let nulls = a.null_count() > 0;
        Some(match a.data_type() {
            DataType::Float64 => {
                let v = a.as_primitive::<Float64Type>();
                if nulls {
                    Self::OptF64(v.iter().collect())
                } else {
                    Self::F64(v.values().to_vec())
                }
            }
            DataType::Int64 => {
                let v = a.as_primitive::<Int64Type>();
                if nulls {
                    Self::OptI64(v.iter().collect())
                } else {
                    Self::I64(v.values().to_vec())
                }
            }
            DataType::Boolean if !nulls => {
                Self::Bool(a.as_boolean().iter().map(|b| b.unwrap_or(false)).collect())
            }
            DataType::Utf8 if !nulls => Self::Str(
                a.as_string::<i32>()
                    .iter()
                    .map(|s| s.unwrap_or("").to_string())
                    .collect(),
            ),
            DataType::List(f) if !nulls && f.data_type() == &DataType::Int64 => {
                let l = a.as_list::<i32>();
                Self::ListI64(
                    (0..l.len())
                        .map(|i| l.value(i).as_primitive::<Int64Type>().values().to_vec())
                        .collect(),
                )
            }
            _ => return None,
        })
    }

    /// Appends `other` (same variant) to this column.
    fn extend(&mut self, other: Self) -> bool {
        match (self, other) {
            (Self::F64(a), Self::F64(b)) => a.extend(b),
            (Self::I64(a), Self::I64(b)) => a.extend(b),
            (Self::Bool(a), Self::Bool(b)) => a.extend(b),
            (Self::Str(a), Self::Str(b)) => a.extend(b),
            (Self::ListI64(a), Self::ListI64(b)) => a.extend(b),
            (Self::OptF64(a), Self::OptF64(b)) => a.extend(b),
            (Self::OptI64(a), Self::OptI64(b)) => a.extend(b),
            (Self::OptF64(a), Self::F64(b)) => a.extend(b.into_iter().map(Some)),
            (Self::OptI64(a), Self::I64(b)) => a.extend(b.into_iter().map(Some)),
            (a @ Self::F64(_), b @ Self::OptF64(_)) => {
                let Self::F64(v) = std::mem::replace(a, Self::OptF64(vec![])) else {
                    unreachable!()
                };
                *a = Self::OptF64(v.into_iter().map(Some).collect());
                return a.extend(b);
            }
            (a @ Self::I64(_), b @ Self::OptI64(_)) => {
                let Self::I64(v) = std::mem::replace(a, Self::OptI64(vec![])) else {
                    unreachable!()
                };
                *a = Self::OptI64(v.into_iter().map(Some).collect());
                return a.extend(b);
            }
            _ => return false,
        }
        true
    }

    fn csv_cell(&self, row: usize) -> String {
        match self {
            Self::F64(v) => format!("{:e}", v[row]),
            Self::I64(v) => v[row].to_string(),
            Self::Bool(v) => v[row].to_string(),
            Self::Str(v) => v[row].clone(),
            Self::ListI64(v) => v[row]
                .iter()
                .map(|x| x.to_string())
                .collect::<Vec<_>>()
                .join(";"),
            Self::OptF64(v) => v[row].map_or_else(String::new, |x| format!("{x:e}")),
            Self::OptI64(v) => v[row].map_or_else(String::new, |x| x.to_string()),
        }
    }
}

/// Named columns of equal length, plus key–value metadata for Parquet.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Table {
    pub columns: Vec<(String, Column)>,
    pub metadata: Vec<(String, String)>,
}

impl Table {
    pub fn new() -> Self {
        Self::default()
    }

    /// Appends a column (builder style).
    pub fn with(mut self, name: &str, column: Column) -> Self {
        self.columns.push((name.to_string(), column));
        self
    }

    /// Appends the columns of `other` (builder style; its metadata is dropped).
    pub fn append(mut self, other: Table) -> Self {
        self.columns.extend(other.columns);
        self
    }

    /// Appends a key–value metadata entry (builder style).
    pub fn meta(mut self, key: &str, value: impl Into<String>) -> Self {
        self.metadata.push((key.to_string(), value.into()));
        self
    }

    /// The first non-finite number of the f64 columns, in column order: (column, row,
    /// value). The commands whose outputs must be finite (`cwt`, `simulate`) check it
    /// before writing.
    pub fn first_non_finite(&self) -> Option<(&str, usize, f64)> {
        self.columns.iter().find_map(|(name, c)| match c {
            Column::F64(v) => v
                .iter()
                .position(|x| !x.is_finite())
                .map(|row| (name.as_str(), row, v[row])),
            _ => None,
        })
    }

    /// Number of rows (0 for a table without columns).
    pub fn rows(&self) -> usize {
        self.columns.first().map_or(0, |(_, c)| c.len())
    }

    /// The Arrow schema (field order = column order; nullable for the `Opt` columns and list
    /// items), each field with its unit ([`super::units::unit_of`]) in its metadata.
    pub fn schema(&self) -> Schema {
        let fields: Vec<Field> = self
            .columns
            .iter()
            .map(|(n, c)| {
                let f = Field::new(n, c.data_type(), c.is_nullable());
                match super::units::unit_of(n) {
                    Some(u) => f.with_metadata(std::collections::HashMap::from([(
                        super::units::UNIT_KEY.to_string(),
                        u.to_string(),
                    )])),
                    None => f,
                }
            })
            .collect();
        Schema::new(fields)
    }

    /// The column called `name`.
    pub fn column(&self, name: &str) -> Option<&Column> {
        self.columns.iter().find(|(n, _)| n == name).map(|(_, c)| c)
    }

    /// Reads a Parquet file driveby wrote (any of the column types of [`Column`]) with its
    /// key–value metadata.
    ///
    /// # Errors
    /// An unreadable file, or a column of a type [`Column`] cannot hold.
    pub fn read_parquet(path: &Path) -> Result<Self, OutputError> {
        let format = |message: String| OutputError::Format {
            path: path.to_path_buf(),
            message,
        };
        let file = std::fs::File::open(path).map_err(|source| OutputError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let b = parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder::try_new(file)
            .map_err(|e| format(e.to_string()))?;
        let metadata = b
            .metadata()
            .file_metadata()
            .key_value_metadata()
            .map(|kv| {
                kv.iter()
                    .map(|k| (k.key.clone(), k.value.clone().unwrap_or_default()))
                    .collect()
            })
            .unwrap_or_default();
        let schema = b.schema().clone();
        let mut columns: Vec<(String, Column)> = Vec::new();
        for batch in b.build().map_err(|e| format(e.to_string()))? {
            let batch = batch.map_err(|e| format(e.to_string()))?;
            for (i, f) in schema.fields().iter().enumerate() {
                let c = Column::from_array(batch.column(i).as_ref()).ok_or_else(|| {
                    format(format!(
                        "column {} has type {} (not one driveby writes)",
                        f.name(),
                        f.data_type()
                    ))
                })?;
                match columns.get_mut(i) {
                    Some((_, have)) => {
                        if !have.extend(c) {
                            return Err(format(format!("column {} changes type", f.name())));
                        }
                    }
                    None => columns.push((f.name().clone(), c)),
                }
            }
        }
        Ok(Self { columns, metadata })
    }

    /// The table as one Arrow record batch.
    ///
    /// # Panics
    /// If the columns differ in length (a programming error of the caller).
    pub fn to_record_batch(&self) -> RecordBatch {
        let arrays: Vec<ArrayRef> = self.columns.iter().map(|(_, c)| c.to_array()).collect();
        RecordBatch::try_new(Arc::new(self.schema()), arrays)
            .expect("table columns must have equal lengths")
    }

    /// Writes Parquet to any writer (used for round-trip tests through a `Vec<u8>`).
    ///
    /// # Errors
    /// A Parquet or I/O failure, as a message.
    pub fn write_parquet_to<W: Write + Send>(&self, w: W) -> Result<(), String> {
        let kv: Vec<KeyValue> = self
            .metadata
            .iter()
            .map(|(k, v)| KeyValue::new(k.clone(), v.clone()))
            .collect();
        let props = WriterProperties::builder()
            .set_compression(Compression::SNAPPY)
            .set_key_value_metadata(Some(kv))
            .build();
        let batch = self.to_record_batch();
        let mut writer =
            ArrowWriter::try_new(w, batch.schema(), Some(props)).map_err(|e| e.to_string())?;
        writer.write(&batch).map_err(|e| e.to_string())?;
        writer.close().map_err(|e| e.to_string())?;
        Ok(())
    }

    /// Writes CSV (header row, then one line per row) to any writer, with the `csv` crate's
    /// quoting (RFC 4180: a cell holding a comma, a quote or a newline is quoted). Floats are
    /// written as `{:e}` (shortest round-trip, e.g. `1.25e-3`), integer lists as `22;23`.
    ///
    /// # Errors
    /// An I/O failure.
    pub fn write_csv_to<W: Write>(&self, w: W) -> std::io::Result<()> {
        let mut out = csv::Writer::from_writer(w);
        out.write_record(self.columns.iter().map(|(n, _)| n.as_str()))?;
        for row in 0..self.rows() {
            out.write_record(self.columns.iter().map(|(_, c)| c.csv_cell(row)))?;
        }
        out.flush()
    }

    /// Writes the table to `path`, Parquet or CSV by extension, atomically.
    ///
    /// # Errors
    /// An unknown extension, or an I/O / Parquet failure (naming the path).
    pub fn write(&self, path: &Path) -> Result<(), OutputError> {
        match path.extension().and_then(|e| e.to_str()) {
            Some("parquet") => write_atomically(path, |f| {
                self.write_parquet_to(f)
                    .map_err(|message| OutputError::Format {
                        path: path.to_path_buf(),
                        message,
                    })
            }),
            Some("csv") => write_atomically(path, |f| {
                self.write_csv_to(std::io::BufWriter::new(f))
                    .map_err(|source| OutputError::Io {
                        path: path.to_path_buf(),
                        source,
                    })
            }),
            _ => Err(OutputError::Extension {
                path: path.to_path_buf(),
            }),
        }
    }
}

/// Writes a file through `fill` into a temporary file beside `path`, then renames it into
/// place. On any error the temporary file is removed and `path` is untouched.
///
/// # Errors
/// Whatever `fill` returns, or an I/O failure creating, syncing or renaming the file.
pub fn write_atomically<F>(path: &Path, fill: F) -> Result<(), OutputError>
where
    F: FnOnce(&mut std::fs::File) -> Result<(), OutputError>,
{
    let io = |source| OutputError::Io {
        path: path.to_path_buf(),
        source,
    };
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let mut tmp = tempfile::Builder::new()
        .prefix(".driveby-partial-")
        .tempfile_in(dir)
        .map_err(io)?;
    fill(tmp.as_file_mut())?;
    tmp.as_file_mut().sync_all().map_err(io)?;
    publish_permissions(tmp.as_file()).map_err(io)?;
    tmp.persist(path).map_err(|e| io(e.error))?;
    Ok(())
}

/// Temporary files are created owner-only (0600); a finished output file is readable by all
/// (0644, as `File::create` under the usual umask would make it).
pub(crate) fn publish_permissions(file: &std::fs::File) -> std::io::Result<()> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        file.set_permissions(std::fs::Permissions::from_mode(0o644))?;
    }
    #[cfg(not(unix))]
    let _ = file;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use arrow_array::Array;
    use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;

    fn sample() -> Table {
        Table::new()
            .with("time_s", Column::F64(vec![0.0, 0.5]))
            .with("n", Column::I64(vec![1, 2]))
            .with("elements", Column::ListI64(vec![vec![22, 23], vec![]]))
            .meta("driveby.version", "test")
    }

    #[test]
    fn parquet_round_trips_values_and_metadata() {
        let mut buf = Vec::new();
        sample().write_parquet_to(&mut buf).unwrap();
        let b = ParquetRecordBatchReaderBuilder::try_new(bytes::Bytes::from(buf)).unwrap();
        let kv = b
            .metadata()
            .file_metadata()
            .key_value_metadata()
            .unwrap()
            .clone();
        assert!(
            kv.iter()
                .any(|k| k.key == "driveby.version" && k.value.as_deref() == Some("test"))
        );
        let batch = b.build().unwrap().next().unwrap().unwrap();
        let t = batch
            .column(0)
            .as_any()
            .downcast_ref::<Float64Array>()
            .unwrap();
        assert_eq!(t.values(), &[0.0, 0.5]);
        assert_eq!(batch.column(2).len(), 2);
    }

    #[test]
    fn csv_has_header_and_rows() {
        let mut buf = Vec::new();
        sample().write_csv_to(&mut buf).unwrap();
        let s = String::from_utf8(buf).unwrap();
        assert_eq!(s.lines().next().unwrap(), "time_s,n,elements");
        assert_eq!(s.lines().nth(1).unwrap(), "0e0,1,22;23");
    }

    #[test]
    fn r8_csv_quotes_cells_that_need_it_and_reads_back() {
        let t = Table::new()
            .with(
                "name",
                Column::Str(vec!["a, b".into(), "say \"hi\"".into()]),
            )
            .with("ok", Column::Bool(vec![true, false]));
        let mut buf = Vec::new();
        t.write_csv_to(&mut buf).unwrap();
        let s = String::from_utf8(buf.clone()).unwrap();
        assert_eq!(s, "name,ok\n\"a, b\",true\n\"say \"\"hi\"\"\",false\n");
        let mut r = csv::Reader::from_reader(buf.as_slice());
        let rows: Vec<Vec<String>> = r
            .records()
            .map(|rec| rec.unwrap().iter().map(String::from).collect())
            .collect();
        assert_eq!(rows, [["a, b", "true"], ["say \"hi\"", "false"]]);
    }

    #[test]
    fn r13_nullable_columns_are_null_with_units_and_read_back() {
        let t = Table::new()
            .with("loc_hit_rate", Column::OptF64(vec![None, Some(0.5)]))
            .with("realisation", Column::OptI64(vec![Some(3), None]))
            .with("damage_x_m", Column::F64(vec![1.0, 2.0]));
        let mut buf = Vec::new();
        t.write_parquet_to(&mut buf).unwrap();
        let b = ParquetRecordBatchReaderBuilder::try_new(bytes::Bytes::from(buf)).unwrap();
        let schema = b.schema().clone();
        let unit = |i: usize| schema.field(i).metadata().get("unit").cloned();
        assert_eq!(unit(0).as_deref(), Some("1"));
        assert_eq!(unit(2).as_deref(), Some("m"));
        assert!(schema.field(0).is_nullable() && !schema.field(2).is_nullable());
        let batch = b.build().unwrap().next().unwrap().unwrap();
        assert!(batch.column(0).is_null(0) && batch.column(0).is_valid(1));
        assert!(batch.column(1).is_null(1));
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("t.parquet");
        t.write(&p).unwrap();
        let back = Table::read_parquet(&p).unwrap();
        assert_eq!(back.columns, t.columns);
        let mut csv = Vec::new();
        t.write_csv_to(&mut csv).unwrap();
        assert_eq!(
            String::from_utf8(csv).unwrap(),
            "loc_hit_rate,realisation,damage_x_m\n,3,1e0\n5e-1,,2e0\n"
        );
    }

    #[test]
    fn failed_write_leaves_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.parquet");
        let r = write_atomically(&p, |_| Err(OutputError::Extension { path: p.clone() }));
        assert!(r.is_err());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }
}
