//! The run journal: finished Monte Carlo chunks kept in the results folder, so that a
//! `driveby run` interrupted (Ctrl-C, a killed job, a crash) resumes where it stopped instead
//! of starting over. This module owns the chunk file format and its verification; the
//! sharded runs of issue 10 write the same files and `merge` checks them with
//! [`read_chunk`] / [`verify_chunk`].
//!
//! # Layout
//!
//! `DIR/.driveby-journal/` holds `FINGERPRINT` (the full text of what the chunks belong to,
//! for people; the chunks carry its hash) and one file per finished chunk, named
//! [`ChunkKey::file_name`] (`mc-s0-r000064-n64.parquet`, `c2-null-s0-r000000-n64.parquet`), each
//! written atomically (temporary file, then rename). The folder and `FINGERPRINT` appear
//! with the first saved chunk, so a run stopped before any chunk finished leaves no journal;
//! a journal holding no chunk is removed when opened. After the dataset and its manifest are
//! written the journal is removed, so a finished run leaves none. Only the run holding the
//! folder's lock (`output::folder`) opens it.
//!
//! # Writing in the background
//!
//! [`Journal::save`] hands a finished chunk to the journal's writer thread and returns: the
//! chunk is encoded and written (atomically, as above) while the engine computes the next
//! one, instead of one core encoding and writing while the other waits for it (on bowe2015
//! 32 chunks of ≈ 0.8 ms each). Until it is on disk the chunk is *in flight*: `contains`
//! counts it, `load` waits for it. [`ChunkStore::flush`] waits for every chunk in flight and
//! returns the first failed write (the engine calls it at the end of a run, so a run whose
//! chunk could not be saved fails, and one that failed for another reason still leaves every
//! chunk it finished); a save after a failed write returns that failure at once; `remove`,
//! `is_empty` and dropping the journal wait as well. An interrupted process loses at most
//! the chunks in flight, which were not yet done: they are recomputed.
//!
//! # The fingerprint
//!
//! The study text's SHA-256, the engine version, the backend name and precision, and the
//! chunk size: everything a chunk's result depends on ([`fingerprint`]). Its SHA-256 in hex
//! is the **run id** ([`run_id`]) written into every chunk.
//!
//! # A chunk file (version 3): Parquet
//!
//! A chunk is a Parquet file (`mc-s0-r000064-n64.parquet`) with one row per peak, so that a
//! user can read a long study's progress with any Parquet client, e.g. DuckDB:
//! `SELECT configuration, speed_index, "null", count(DISTINCT start) AS chunks FROM
//! read_parquet('shards/*/chunks/*.parquet') GROUP BY ALL`. Columns:
//!
//! | column | type | what |
//! |---|---|---|
//! | `configuration` | int64 | the variability configuration (0 without variability) |
//! | `speed_index` | int64 | the speed (0-based into the study's speeds) |
//! | `null` | bool | null pairs (true) or realisations (false) |
//! | `start`, `len` | int64 | the chunk's realisations (or null pairs): `start..start + len` |
//! | `peak` | uint32 | the peak's place in the chunk, 0, 1, … (the engine's order) |
//! | `value` | double | the peak: max \|W\| of the signal's transform (or another statistic the engine stores in the chunk's order: the scan's S, a unit deflection, and in the first realisation chunk of a study with `[scan]` its bank's template norms; `study::run::bank`, "The summary") |
//! | `scale_index` | uint32 | the scale of the maximum (0-based into the study's scales) |
//! | `sample` | uint32 | the sample of the maximum |
//!
//! The first five are the chunk's key, the same in every row (a chunk of the pass-count
//! sweep, `study::run::pass_sweep`, also has its point in the header's `passes` line and in
//! its file name, `mc-s0-r000064-n64-b4t2.parquet`). The file's key-value metadata
//! `driveby.chunk` holds the header, one `name value` per line, in this order:
//!
//! ```text
//! format driveby-chunk 3
//! configuration 0             the key (ChunkKey), in full
//! speed_index 1
//! null false
//! start 64
//! len 64
//! passes 4 2                  only at a point of the pass-count sweep: K_baseline K_test
//! run <64 hex digits>         run_id(fingerprint) of the run that computed it
//! peaks 192                   number of peaks (rows)
//! payload_sha256 <64 hex>     SHA-256 of the peaks, 16 bytes each: value (f64 bits, u64),
//!                             scale index (u32), sample (u32), all little-endian
//! ```
//!
//! [`read_chunk`] checks a file on its own: a readable Parquet file of exactly this schema,
//! every header line, rows as many as the header's peaks, every row of the header's key and
//! in order, the peaks' checksum, and finally that the file is byte for byte the one
//! [`encode_chunk`] writes for what it holds (so a flipped byte anywhere, even in a part of
//! the file no reader looks at, is caught). It returns the header and the peaks;
//! [`verify_chunk`] also checks that it is the chunk wanted (its key) of the run wanted (its
//! run id). The encoding is deterministic, so two processes computing one chunk (a
//! scheduler's retry) write identical files, each by an atomic rename. A chunk that fails any
//! check is never used: [`Journal::open`] removes it and reports it ([`Journal::rejected`]),
//! and the run recomputes it. A chunk of another run (another fingerprint) is removed
//! silently, as a journal of an edited study always was, and so is a chunk file of the
//! earlier binary format (`.bin`).

use std::collections::HashSet;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock, mpsc};

use arrow_array::{
    Array, ArrayRef, BooleanArray, Float64Array, Int64Array, RecordBatch, UInt32Array,
};
use arrow_schema::{DataType, Field, Schema};
use parquet::arrow::ArrowWriter;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::basic::Compression;
use parquet::file::metadata::KeyValue;
use parquet::file::properties::{EnabledStatistics, WriterProperties};
use parquet::schema::types::ColumnPath;
use sha2::{Digest, Sha256};

use super::OutputError;
use super::table::write_atomically;
use crate::study::Study;
use crate::study::results::BackendInfo;
use crate::study::run::{ChunkKey, ChunkStore};
use crate::wavelet::Peak;

/// The first 4 bytes of a chunk file (a Parquet file's).
pub const MAGIC: &[u8; 4] = b"PAR1";
/// The extension of a chunk file.
pub const CHUNK_EXT: &str = "parquet";
/// The extension of chunk files of the earlier binary format, removed when found.
const OLD_CHUNK_EXT: &str = "bin";
/// The key-value metadata entry holding the header.
pub const HEADER_KEY: &str = "driveby.chunk";
/// The header's first line: the format and its version.
const FORMAT_LINE: &str = "format driveby-chunk 3";
const FINGERPRINT: &str = "FINGERPRINT";
/// Name of the journal folder inside the results folder.
pub const JOURNAL_DIR: &str = ".driveby-journal";
/// Bytes per peak in the payload.
const PEAK_BYTES: usize = 16;

/// What a chunk's result depends on (module docs).
pub fn fingerprint(study: &Study, backend: &BackendInfo, chunk: usize) -> String {
    format!(
        "study_sha256 {}\nengine driveby {}\nbackend {} {}\nchunk {chunk}\n",
        study.sha256(),
        crate::VERSION,
        backend.name,
        backend.precision
    )
}

/// The run id of `fingerprint`: its SHA-256 in lower-case hex, as chunk headers carry it.
pub fn run_id(fingerprint: &str) -> String {
    hex(&Sha256::digest(fingerprint.as_bytes()))
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// The header of a chunk file (module docs).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChunkHeader {
    /// Which chunk it is.
    pub key: ChunkKey,
    /// [`run_id`] of the run that computed it.
    pub run: String,
    /// The number of peaks in the payload.
    pub peaks: usize,
    /// SHA-256 of the payload, hex.
    pub payload_sha256: String,
}

/// Why a chunk file is not used.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ChunkFault {
    #[error(
        "not a driveby chunk (not a Parquet file: no {} magic)",
        String::from_utf8_lossy(MAGIC)
    )]
    Magic,
    #[error("not a readable Parquet file: {0}")]
    Parquet(String),
    #[error("bad header: {0}")]
    Header(String),
    #[error("{got} peaks, the header announces {expected}")]
    Length { expected: usize, got: usize },
    #[error("bad rows: {0}")]
    Rows(String),
    #[error("payload checksum mismatch (SHA-256 {got}, the header says {expected})")]
    Checksum { expected: String, got: String },
    #[error("it holds chunk {found}, not {wanted}")]
    Key { found: String, wanted: String },
    #[error("it belongs to another run (run id {found})")]
    Run { found: String },
    #[error(
        "its bytes are not the encoding of what it holds (damaged outside its data, or written \
         by another build)"
    )]
    Encoding,
}

/// The 16 bytes per peak that `payload_sha256` is taken over (module docs).
fn payload(peaks: &[Peak]) -> Vec<u8> {
    let mut payload = Vec::with_capacity(PEAK_BYTES * peaks.len());
    for p in peaks {
        payload.extend_from_slice(&p.value.to_bits().to_le_bytes());
        payload.extend_from_slice(&(p.scale_index as u32).to_le_bytes());
        payload.extend_from_slice(&(p.sample as u32).to_le_bytes());
    }
    payload
}

/// The schema of a chunk file (module docs).
fn chunk_schema() -> Schema {
    let int = |n: &str| Field::new(n, DataType::Int64, false);
    let u32 = |n: &str| Field::new(n, DataType::UInt32, false);
    Schema::new(vec![
        int("configuration"),
        int("speed_index"),
        Field::new("null", DataType::Boolean, false),
        int("start"),
        int("len"),
        u32("peak"),
        Field::new("value", DataType::Float64, false),
        u32("scale_index"),
        u32("sample"),
    ])
}

/// The bytes of chunk `key` of run `run` (a [`run_id`]) holding `peaks` (module docs): the
/// same bytes for the same arguments, always.
///
/// # Panics
/// If the Parquet writer fails on an in-memory buffer, or a peak's scale index or sample
/// does not fit 32 bits (neither can happen: the transforms are far smaller).
pub fn encode_chunk(key: &ChunkKey, run: &str, peaks: &[Peak]) -> Vec<u8> {
    let header = format!(
        "{FORMAT_LINE}\nconfiguration {}\nspeed_index {}\nnull {}\nstart {}\nlen {}\n{}run {run}\n\
         peaks {}\npayload_sha256 {}\n",
        key.configuration,
        key.speed_index,
        key.null,
        key.start,
        key.len,
        key.passes.map_or(String::new(), |p| format!(
            "passes {} {}\n",
            p.baseline, p.tested
        )),
        peaks.len(),
        hex(&Sha256::digest(payload(peaks)))
    );
    let n = peaks.len();
    let constant = |v: usize| Arc::new(Int64Array::from(vec![v as i64; n])) as ArrayRef;
    let narrow = |v: usize| u32::try_from(v).expect("a scale index or sample fits 32 bits");
    let columns: Vec<ArrayRef> = vec![
        constant(key.configuration),
        constant(key.speed_index),
        Arc::new(BooleanArray::from(vec![key.null; n])),
        constant(key.start),
        constant(key.len),
        Arc::new(UInt32Array::from_iter_values((0..n).map(narrow))),
        Arc::new(Float64Array::from_iter_values(
            peaks.iter().map(|p| p.value),
        )),
        Arc::new(UInt32Array::from_iter_values(
            peaks.iter().map(|p| narrow(p.scale_index)),
        )),
        Arc::new(UInt32Array::from_iter_values(
            peaks.iter().map(|p| narrow(p.sample)),
        )),
    ];
    let batch =
        RecordBatch::try_new(Arc::new(chunk_schema()), columns).expect("columns of one length");
    // Uncompressed, no statistics: the values appear once, as they are (plain encoding); the
    // constant key columns dictionary-encoded (a few bytes a chunk).
    let props = WriterProperties::builder()
        .set_compression(Compression::UNCOMPRESSED)
        .set_statistics_enabled(EnabledStatistics::None)
        .set_column_dictionary_enabled(ColumnPath::from("peak"), false)
        .set_column_dictionary_enabled(ColumnPath::from("value"), false)
        .set_column_dictionary_enabled(ColumnPath::from("scale_index"), false)
        .set_column_dictionary_enabled(ColumnPath::from("sample"), false)
        .set_key_value_metadata(Some(vec![KeyValue::new(HEADER_KEY.to_string(), header)]))
        .build();
    let mut w = ArrowWriter::try_new(Vec::new(), batch.schema(), Some(props))
        .expect("a Parquet writer on memory");
    w.write(&batch).expect("writing Parquet to memory");
    w.into_inner().expect("closing a Parquet writer on memory")
}

/// Parses `text`, the header's lines in their fixed order.
fn parse_header(text: &str) -> Result<ChunkHeader, ChunkFault> {
    let bad = |m: String| ChunkFault::Header(m);
    let mut lines = text.split_terminator('\n');
    if lines.next() != Some(FORMAT_LINE) {
        return Err(bad(format!("the first line is not `{FORMAT_LINE}`")));
    }
    let mut field = |name: &str| -> Result<&str, ChunkFault> {
        let line = lines
            .next()
            .ok_or_else(|| bad(format!("no `{name}` line")))?;
        if name.is_empty() {
            // The next line whole (an optional line comes next).
            return Ok(line);
        }
        line.strip_prefix(name)
            .and_then(|v| v.strip_prefix(' '))
            .ok_or_else(|| bad(format!("expected `{name} …`, got `{line}`")))
    };
    let number = |name: &str, v: &str| -> Result<usize, ChunkFault> {
        // `parse` accepts a leading `+`; the writer never writes one.
        if v.is_empty() || !v.bytes().all(|b| b.is_ascii_digit()) {
            return Err(bad(format!("{name}: not a number: `{v}`")));
        }
        v.parse()
            .map_err(|_| bad(format!("{name}: out of range: `{v}`")))
    };
    let sha = |name: &str, v: &str| -> Result<String, ChunkFault> {
        if v.len() == 64 && v.bytes().all(|b| matches!(b, b'0'..=b'9' | b'a'..=b'f')) {
            Ok(v.to_string())
        } else {
            Err(bad(format!("{name}: not a SHA-256 in hex: `{v}`")))
        }
    };
    let configuration = number("configuration", field("configuration")?)?;
    let speed_index = number("speed_index", field("speed_index")?)?;
    let null = match field("null")? {
        "true" => true,
        "false" => false,
        v => return Err(bad(format!("null: not true or false: `{v}`"))),
    };
    let start = number("start", field("start")?)?;
    let len = number("len", field("len")?)?;
    // A point of the pass-count sweep, only on its own chunks.
    let mut next = field("").map_err(|_| bad("no `run` line".into()))?;
    let passes = match next.strip_prefix("passes ") {
        None => None,
        Some(v) => {
            let (b, t) = v
                .split_once(' ')
                .ok_or_else(|| bad(format!("passes: expected `passes B T`, got `{v}`")))?;
            let point = crate::study::PassPoint {
                baseline: number("passes", b)?,
                tested: number("passes", t)?,
            };
            next = field("").map_err(|_| bad("no `run` line".into()))?;
            Some(point)
        }
    };
    let run = sha(
        "run",
        next.strip_prefix("run ")
            .ok_or_else(|| bad(format!("expected `run …`, got `{next}`")))?,
    )?;
    let peaks = number("peaks", field("peaks")?)?;
    let payload_sha256 = sha("payload_sha256", field("payload_sha256")?)?;
    if let Some(extra) = lines.next() {
        return Err(bad(format!("unexpected line `{extra}`")));
    }
    if !text.ends_with('\n') {
        return Err(bad("the last line is not terminated".into()));
    }
    Ok(ChunkHeader {
        key: ChunkKey {
            configuration,
            speed_index,
            null,
            start,
            len,
            passes,
        },
        run,
        peaks,
        payload_sha256,
    })
}

/// Reads a chunk file on its own: the checks of the module docs, in that order. Returns the
/// header and the peaks; says nothing about whose chunk it is (see [`verify_chunk`]).
///
/// # Errors
/// The first check that fails, as a [`ChunkFault`].
pub fn read_chunk(bytes: &[u8]) -> Result<(ChunkHeader, Vec<Peak>), ChunkFault> {
    if !bytes.starts_with(MAGIC) {
        return Err(ChunkFault::Magic);
    }
    // The Parquet decoders may panic on damaged input: a panic is a fault of the file.
    quiet_panics(|| decode_chunk(bytes)).unwrap_or_else(|| {
        Err(ChunkFault::Parquet(
            "the decoder failed on its bytes".to_string(),
        ))
    })
}

thread_local! {
    /// Set while this thread decodes a chunk: its panics are faults of the file, not bugs.
    static DECODING: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// `f()`, or `None` when it panics; the panic is not printed (the panic hook, wrapped once,
/// stays silent on this thread while `f` runs, and prints every other panic as before).
fn quiet_panics<T>(f: impl FnOnce() -> T) -> Option<T> {
    static HOOK: std::sync::Once = std::sync::Once::new();
    HOOK.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !DECODING.with(std::cell::Cell::get) {
                previous(info);
            }
        }));
    });
    let was = DECODING.with(|d| d.replace(true));
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).ok();
    DECODING.with(|d| d.set(was));
    r
}

/// [`read_chunk`] past its magic.
fn decode_chunk(bytes: &[u8]) -> Result<(ChunkHeader, Vec<Peak>), ChunkFault> {
    let parquet = |e: parquet::errors::ParquetError| ChunkFault::Parquet(e.to_string());
    let builder = ParquetRecordBatchReaderBuilder::try_new(bytes::Bytes::copy_from_slice(bytes))
        .map_err(parquet)?;
    let text = builder
        .metadata()
        .file_metadata()
        .key_value_metadata()
        .and_then(|kv| kv.iter().find(|e| e.key == HEADER_KEY))
        .and_then(|e| e.value.clone())
        .ok_or_else(|| ChunkFault::Header(format!("no `{HEADER_KEY}` metadata")))?;
    let header = parse_header(&text)?;
    let schema = chunk_schema();
    if builder.schema().fields() != schema.fields() {
        return Err(ChunkFault::Rows(format!(
            "the columns are not those of a chunk: {:?}",
            builder
                .schema()
                .fields()
                .iter()
                .map(|f| format!("{} {}", f.name(), f.data_type()))
                .collect::<Vec<_>>()
        )));
    }
    let batches = builder
        .build()
        .map_err(parquet)?
        .collect::<Result<Vec<RecordBatch>, _>>()
        .map_err(|e| ChunkFault::Parquet(e.to_string()))?;
    let rows: usize = batches.iter().map(RecordBatch::num_rows).sum();
    if rows != header.peaks {
        return Err(ChunkFault::Length {
            expected: header.peaks,
            got: rows,
        });
    }
    let k = &header.key;
    let mut peaks = Vec::with_capacity(rows);
    for b in &batches {
        let col = |i: usize| b.column(i);
        let int = |i: usize| {
            col(i)
                .as_any()
                .downcast_ref::<Int64Array>()
                .expect("schema")
        };
        let u32s = |i: usize| {
            col(i)
                .as_any()
                .downcast_ref::<UInt32Array>()
                .expect("schema")
        };
        let flag = col(2)
            .as_any()
            .downcast_ref::<BooleanArray>()
            .expect("schema");
        let value = col(6)
            .as_any()
            .downcast_ref::<Float64Array>()
            .expect("schema");
        let key_of_row = |r: usize| {
            [k.configuration, k.speed_index, k.start, k.len]
                .iter()
                .zip([0, 1, 3, 4])
                .all(|(&v, c)| int(c).value(r) == v as i64)
                && flag.value(r) == k.null
        };
        for r in 0..b.num_rows() {
            if b.columns().iter().any(|c| c.is_null(r)) {
                return Err(ChunkFault::Rows(format!(
                    "row {} holds a null",
                    peaks.len()
                )));
            }
            if !key_of_row(r) {
                return Err(ChunkFault::Rows(format!(
                    "row {} is not of chunk {}",
                    peaks.len(),
                    k.file_name()
                )));
            }
            if u32s(5).value(r) as usize != peaks.len() {
                return Err(ChunkFault::Rows(format!(
                    "row {} says peak {}",
                    peaks.len(),
                    u32s(5).value(r)
                )));
            }
            peaks.push(Peak {
                value: value.value(r),
                scale_index: u32s(7).value(r) as usize,
                sample: u32s(8).value(r) as usize,
            });
        }
    }
    let got = hex(&Sha256::digest(payload(&peaks)));
    if got != header.payload_sha256 {
        return Err(ChunkFault::Checksum {
            expected: header.payload_sha256,
            got,
        });
    }
    if encode_chunk(&header.key, &header.run, &peaks) != bytes {
        return Err(ChunkFault::Encoding);
    }
    Ok((header, peaks))
}

/// The peaks of `bytes` when it is a sound chunk ([`read_chunk`]) of run `run` (a
/// [`run_id`]) and, when `key` is given, that chunk.
///
/// # Errors
/// The first check that fails, as a [`ChunkFault`].
pub fn verify_chunk(
    bytes: &[u8],
    key: Option<&ChunkKey>,
    run: &str,
) -> Result<Vec<Peak>, ChunkFault> {
    let (header, peaks) = read_chunk(bytes)?;
    if let Some(k) = key
        && header.key != *k
    {
        return Err(ChunkFault::Key {
            found: header.key.file_name(),
            wanted: k.file_name(),
        });
    }
    if header.run != run {
        return Err(ChunkFault::Run { found: header.run });
    }
    Ok(peaks)
}

/// Whether `name` is a chunk file's name (its extension; temporaries start with a dot).
pub fn is_chunk_file(name: &str) -> bool {
    !name.starts_with('.') && Path::new(name).extension().is_some_and(|e| e == CHUNK_EXT)
}

/// A journal folder opened for one run.
#[derive(Debug)]
pub struct Journal {
    dir: PathBuf,
    fingerprint: String,
    run: String,
    /// Set once the folder and `FINGERPRINT` exist (the first save creates them).
    created: OnceLock<()>,
    /// Chunks that failed a check: `file: fault`.
    rejected: Mutex<Vec<String>>,
    /// The writer thread, started by the first save (module docs, "Writing in the
    /// background").
    writer: Mutex<Option<Writer>>,
    /// What the writer has not finished, and its first failure.
    in_flight: Arc<Mutex<InFlight>>,
}

/// The writer thread of a [`Journal`] and the queue it takes its work from.
#[derive(Debug)]
struct Writer {
    jobs: mpsc::Sender<Job>,
    thread: std::thread::JoinHandle<()>,
}

/// Work for the writer: a chunk to encode and write, or a flush to answer once everything
/// queued before it is done.
enum Job {
    Save {
        path: PathBuf,
        key: ChunkKey,
        peaks: Vec<Peak>,
    },
    Flush(mpsc::Sender<()>),
}

/// The chunks queued and not yet written (by file name), and the first failed write.
#[derive(Debug, Default)]
struct InFlight {
    names: HashSet<String>,
    failure: Option<String>,
}

impl Writer {
    fn start(run: String, in_flight: Arc<Mutex<InFlight>>) -> Result<Self, String> {
        let (jobs, queue) = mpsc::channel::<Job>();
        let thread = std::thread::Builder::new()
            .name("driveby-journal".into())
            .spawn(move || {
                for job in queue {
                    match job {
                        Job::Save { path, key, peaks } => {
                            let written = write_atomically(&path, |f| {
                                f.write_all(&encode_chunk(&key, &run, &peaks))
                                    .map_err(|source| OutputError::Io {
                                        path: path.clone(),
                                        source,
                                    })
                            });
                            let mut s = in_flight.lock().unwrap_or_else(|e| e.into_inner());
                            if let Err(e) = written {
                                s.failure.get_or_insert_with(|| e.to_string());
                            }
                            s.names.remove(&key.file_name());
                        }
                        Job::Flush(done) => {
                            let _ = done.send(());
                        }
                    }
                }
            })
            .map_err(|e| format!("starting the journal's writer thread: {e}"))?;
        Ok(Self { jobs, thread })
    }
}

impl Journal {
    /// Opens the journal of `out_dir` for `fingerprint`; returns it with the number of sound
    /// chunks of this run already there. Chunks of another run are removed; chunks that fail
    /// a check are removed and listed in [`Journal::rejected`]; leftover temporary files are
    /// removed; a journal left with no chunk is removed. Creates nothing.
    ///
    /// # Errors
    /// The folder cannot be read, or a file in it cannot be read or removed.
    pub fn open(out_dir: &Path, fingerprint: &str) -> Result<(Self, usize), OutputError> {
        Self::open_dir(&out_dir.join(JOURNAL_DIR), fingerprint)
    }

    /// [`Journal::open`] on the chunk folder `dir` itself (a shard folder's `chunks/`).
    ///
    /// # Errors
    /// As [`Journal::open`].
    pub fn open_dir(dir: &Path, fingerprint: &str) -> Result<(Self, usize), OutputError> {
        let dir = dir.to_path_buf();
        let journal = Self {
            dir: dir.clone(),
            fingerprint: fingerprint.to_string(),
            run: run_id(fingerprint),
            created: OnceLock::new(),
            rejected: Mutex::new(Vec::new()),
            writer: Mutex::new(None),
            in_flight: Arc::default(),
        };
        let io = |path: &Path| {
            let path = path.to_path_buf();
            move |source| OutputError::Io { path, source }
        };
        let entries = match std::fs::read_dir(&dir) {
            Ok(e) => e,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok((journal, 0)),
            Err(source) => return Err(OutputError::Io { path: dir, source }),
        };
        let mut found = 0;
        for entry in entries {
            let entry = entry.map_err(io(&dir))?;
            let name = entry.file_name().to_string_lossy().into_owned();
            let path = entry.path();
            if name.starts_with(super::folder::PARTIAL_PREFIX) {
                super::folder::remove_file(&path)?;
                continue;
            }
            if path.extension().is_some_and(|e| e == OLD_CHUNK_EXT) {
                // A chunk of the earlier binary format: another engine's, not a fault.
                super::folder::remove_file(&path)?;
                continue;
            }
            if !is_chunk_file(&name) {
                continue;
            }
            let bytes = std::fs::read(&path).map_err(io(&path))?;
            let fault = match read_chunk(&bytes) {
                Err(f) => Some(f),
                Ok((h, _)) if h.run != journal.run => {
                    // Another run's chunk (the study or backend changed): not a fault.
                    super::folder::remove_file(&path)?;
                    continue;
                }
                Ok((h, _)) if h.key.file_name() != name => Some(ChunkFault::Key {
                    found: h.key.file_name(),
                    wanted: name.clone(),
                }),
                Ok(_) => None,
            };
            match fault {
                Some(f) => {
                    super::folder::remove_file(&path)?;
                    journal.reject(&name, &f);
                }
                None => found += 1,
            }
        }
        if found == 0 {
            // Nothing to resume: no journal (a stale FINGERPRINT included).
            std::fs::remove_dir_all(&dir).map_err(io(&dir))?;
        } else {
            let _ = journal.created.set(());
            journal.write_fingerprint()?;
        }
        Ok((journal, found))
    }

    fn reject(&self, name: &str, fault: &ChunkFault) {
        self.rejected
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(format!("{name}: {fault}"));
    }

    /// The chunks found unsound so far (`file: reason`), to be recomputed; each appears once.
    pub fn rejected(&self) -> Vec<String> {
        self.rejected
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }

    /// `FINGERPRINT`, written (atomically) unless it already says this run's fingerprint.
    fn write_fingerprint(&self) -> Result<(), OutputError> {
        let stamp = self.dir.join(FINGERPRINT);
        if std::fs::read_to_string(&stamp).is_ok_and(|s| s == self.fingerprint) {
            return Ok(());
        }
        write_atomically(&stamp, |f| {
            f.write_all(self.fingerprint.as_bytes())
                .map_err(|source| OutputError::Io {
                    path: stamp.clone(),
                    source,
                })
        })
    }

    /// The folder and `FINGERPRINT`, made once, before the first chunk is saved.
    fn create(&self) -> Result<(), OutputError> {
        if self.created.get().is_some() {
            return Ok(());
        }
        std::fs::create_dir_all(&self.dir).map_err(|source| OutputError::Io {
            path: self.dir.clone(),
            source,
        })?;
        self.write_fingerprint()?;
        let _ = self.created.set(());
        Ok(())
    }

    /// Whether no chunk has been saved (once the chunks in flight are written).
    pub fn is_empty(&self) -> bool {
        let _ = self.wait();
        std::fs::read_dir(&self.dir).map_or(true, |d| {
            !d.filter_map(|e| e.ok())
                .any(|e| is_chunk_file(&e.file_name().to_string_lossy()))
        })
    }

    /// Removes the journal (after a finished run has written its dataset).
    ///
    /// # Errors
    /// The folder cannot be removed.
    pub fn remove(self) -> Result<(), OutputError> {
        self.stop();
        match std::fs::remove_dir_all(&self.dir) {
            Ok(()) => Ok(()),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
            Err(source) => Err(OutputError::Io {
                path: self.dir.clone(),
                source,
            }),
        }
    }
}

impl Journal {
    /// Waits until every chunk queued so far is written; the first failed write, if any.
    fn wait(&self) -> Result<(), String> {
        let writer = self.writer.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(w) = writer.as_ref() {
            let (done, answer) = mpsc::channel();
            if w.jobs.send(Job::Flush(done)).is_err() || answer.recv().is_err() {
                return Err("the journal's writer thread stopped".into());
            }
        }
        drop(writer);
        self.failure()
    }

    /// The first failed write, if any.
    fn failure(&self) -> Result<(), String> {
        let s = self.in_flight.lock().unwrap_or_else(|e| e.into_inner());
        s.failure.clone().map_or(Ok(()), Err)
    }

    /// Ends the writer thread once it has written everything queued.
    fn stop(&self) {
        let writer = self.writer.lock().unwrap_or_else(|e| e.into_inner()).take();
        if let Some(Writer { jobs, thread }) = writer {
            drop(jobs);
            let _ = thread.join();
        }
    }

    fn in_flight(&self, name: &str) -> bool {
        let s = self.in_flight.lock().unwrap_or_else(|e| e.into_inner());
        s.names.contains(name)
    }
}

impl Drop for Journal {
    fn drop(&mut self) {
        self.stop();
    }
}

impl ChunkStore for Journal {
    fn load(&self, key: &ChunkKey) -> Option<Vec<Peak>> {
        let name = key.file_name();
        if self.in_flight(&name) {
            let _ = self.wait();
        }
        let bytes = std::fs::read(self.dir.join(&name)).ok()?;
        match verify_chunk(&bytes, Some(key), &self.run) {
            Ok(p) => Some(p),
            Err(f) => {
                // Damaged after `open` checked it: recomputed (and overwritten) as well.
                self.reject(&name, &f);
                None
            }
        }
    }

    fn contains(&self, key: &ChunkKey) -> bool {
        // `open` checked every file there; one damaged since fails at `load`.
        let name = key.file_name();
        self.in_flight(&name) || self.dir.join(name).is_file()
    }

    /// Queues the chunk for the writer thread (module docs, "Writing in the background").
    fn save(&self, key: &ChunkKey, peaks: &[Peak]) -> Result<(), String> {
        self.failure()?;
        self.create().map_err(|e| e.to_string())?;
        let name = key.file_name();
        let mut writer = self.writer.lock().unwrap_or_else(|e| e.into_inner());
        if writer.is_none() {
            *writer = Some(Writer::start(self.run.clone(), self.in_flight.clone())?);
        }
        let w = writer.as_ref().expect("started above");
        self.in_flight
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .names
            .insert(name.clone());
        let job = Job::Save {
            path: self.dir.join(&name),
            key: *key,
            peaks: peaks.to_vec(),
        };
        if w.jobs.send(job).is_err() {
            return Err("the journal's writer thread stopped".into());
        }
        Ok(())
    }

    fn flush(&self) -> Result<(), String> {
        self.wait()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key(start: usize) -> ChunkKey {
        ChunkKey {
            configuration: 2,
            speed_index: 1,
            null: false,
            start,
            len: 3,
            passes: None,
        }
    }

    fn peaks() -> Vec<Peak> {
        vec![
            Peak {
                value: 0.1 + 0.2,
                scale_index: 40,
                sample: 1234,
            },
            Peak {
                value: -0.0,
                scale_index: 0,
                sample: 0,
            },
            Peak {
                value: f64::MIN_POSITIVE,
                scale_index: 7,
                sample: u32::MAX as usize,
            },
        ]
    }

    fn same(a: &[Peak], b: &[Peak]) {
        assert_eq!(a.len(), b.len());
        for (a, b) in a.iter().zip(b) {
            assert_eq!(a.value.to_bits(), b.value.to_bits());
            assert_eq!((a.scale_index, a.sample), (b.scale_index, b.sample));
        }
    }

    #[test]
    fn a_chunk_reads_back_bit_for_bit_with_its_header() {
        let run = run_id("fp 1\n");
        let bytes = encode_chunk(&key(6), &run, &peaks());
        let (h, back) = read_chunk(&bytes).unwrap();
        same(&back, &peaks());
        assert_eq!(h.key, key(6));
        assert_eq!(h.run, run);
        assert_eq!(h.peaks, 3);
        // The header is text a person (or `merge`) can read, in the Parquet metadata.
        let text = String::from_utf8_lossy(&bytes);
        assert!(
            text.contains("format driveby-chunk 3\nconfiguration 2\n"),
            "{text}"
        );
        assert_eq!(
            encode_chunk(&key(6), &run, &peaks()),
            bytes,
            "not deterministic"
        );
        assert!(verify_chunk(&bytes, Some(&key(6)), &run).is_ok());
        assert!(matches!(
            verify_chunk(&bytes, Some(&key(3)), &run),
            Err(ChunkFault::Key { .. })
        ));
        assert!(matches!(
            verify_chunk(&bytes, None, &run_id("fp 2\n")),
            Err(ChunkFault::Run { .. })
        ));
    }

    /// A chunk of the pass-count sweep carries its point in a `passes` line of the header;
    /// it reads back with it, and is not the study's own chunk of the same realisations.
    #[test]
    fn a_sweep_chunk_reads_back_with_its_point() {
        let run = run_id("fp 1\n");
        let point = crate::study::PassPoint {
            baseline: 4,
            tested: 16,
        };
        let k = key(6).at_passes(Some(point));
        let bytes = encode_chunk(&k, &run, &peaks());
        let text = String::from_utf8_lossy(&bytes);
        assert!(text.contains("\nlen 3\npasses 4 16\nrun "), "{text}");
        let (h, back) = read_chunk(&bytes).unwrap();
        same(&back, &peaks());
        assert_eq!(h.key, k);
        assert!(verify_chunk(&bytes, Some(&k), &run).is_ok());
        assert!(matches!(
            verify_chunk(&bytes, Some(&key(6)), &run),
            Err(ChunkFault::Key { .. })
        ));
        // A damaged `passes` line is a fault of the header, named.
        let sha = "0".repeat(64);
        let header = |passes: &str| {
            format!(
                "{FORMAT_LINE}\nconfiguration 0\nspeed_index 0\nnull true\nstart 0\nlen 3\n\
                 {passes}run {sha}\npeaks 3\npayload_sha256 {sha}\n"
            )
        };
        assert_eq!(
            parse_header(&header("passes 4 16\n")).unwrap().key.passes,
            Some(point)
        );
        assert_eq!(parse_header(&header("")).unwrap().key.passes, None);
        for bad in ["passes 4 x6\n", "passes 4\n", "passes\n"] {
            match parse_header(&header(bad)) {
                Err(ChunkFault::Header(m)) => {
                    assert!(m.contains("passes") || m.contains("run"), "{m}")
                }
                other => panic!("{bad:?}: {other:?}"),
            }
        }
    }

    #[test]
    fn every_flipped_byte_and_every_truncation_is_caught() {
        let run = run_id("fp 1\n");
        let bytes = encode_chunk(&key(6), &run, &peaks());
        for i in 0..bytes.len() {
            for bit in [0x01u8, 0x80] {
                let mut b = bytes.clone();
                b[i] ^= bit;
                assert!(
                    verify_chunk(&b, Some(&key(6)), &run).is_err(),
                    "byte {i} ^ {bit:#x} went unnoticed"
                );
            }
        }
        for n in 0..bytes.len() {
            assert!(read_chunk(&bytes[..n]).is_err(), "truncated to {n}");
        }
        let mut longer = bytes.clone();
        longer.push(0);
        assert!(read_chunk(&longer).is_err());
        // A peak changed where it is stored (the value's bytes, found in the file): the
        // checksum says so.
        let at = bytes
            .windows(8)
            .position(|w| w == (0.1f64 + 0.2).to_bits().to_le_bytes())
            .expect("the value is stored as it is");
        let mut b = bytes.clone();
        b[at] ^= 1;
        assert!(
            matches!(read_chunk(&b), Err(ChunkFault::Checksum { .. })),
            "{:?}",
            read_chunk(&b)
        );
    }

    #[test]
    fn the_journal_keeps_sound_chunks_of_its_run_only() {
        let dir = tempfile::tempdir().unwrap();
        let jdir = dir.path().join(JOURNAL_DIR);
        let (j, found) = Journal::open(dir.path(), "fp 1\n").unwrap();
        assert_eq!(found, 0);
        assert!(!jdir.exists(), "opening created the journal");
        assert!(j.load(&key(0)).is_none());
        j.save(&key(0), &peaks()).unwrap();
        j.save(&key(3), &peaks()).unwrap();
        assert_eq!(
            std::fs::read_to_string(jdir.join(FINGERPRINT)).unwrap(),
            "fp 1\n"
        );
        same(&j.load(&key(0)).unwrap(), &peaks());
        // A damaged chunk is rejected (and said) when opened; the sound one is kept.
        let path = jdir.join(key(0).file_name());
        let bytes = std::fs::read(&path).unwrap();
        let at = bytes
            .windows(8)
            .position(|w| w == (0.1f64 + 0.2).to_bits().to_le_bytes())
            .unwrap();
        let mut damaged = bytes.clone();
        damaged[at] ^= 1;
        std::fs::write(&path, &damaged).unwrap();
        std::fs::write(jdir.join(".driveby-partial-x"), b"").unwrap();
        let (j, found) = Journal::open(dir.path(), "fp 1\n").unwrap();
        assert_eq!(found, 1);
        let rejected = j.rejected();
        assert_eq!(rejected.len(), 1, "{rejected:?}");
        assert!(
            rejected[0].starts_with(&key(0).file_name()) && rejected[0].contains("checksum"),
            "{rejected:?}"
        );
        assert!(!path.exists() && !jdir.join(".driveby-partial-x").exists());
        assert!(j.load(&key(3)).is_some());
        // A chunk renamed to another key's name is not that chunk.
        std::fs::rename(jdir.join(key(3).file_name()), &path).unwrap();
        assert!(j.load(&key(0)).is_none());
        std::fs::rename(&path, jdir.join(key(3).file_name())).unwrap();
        // Another fingerprint: its chunks are not used, and an empty journal goes.
        let (j, found) = Journal::open(dir.path(), "fp 2\n").unwrap();
        assert_eq!(found, 0);
        assert!(j.rejected().is_empty());
        assert!(j.load(&key(3)).is_none());
        assert!(!jdir.exists());
        // A journal holding only a FINGERPRINT (a run stopped before its first chunk) does
        // not trouble the next one.
        std::fs::create_dir_all(&jdir).unwrap();
        std::fs::write(jdir.join(FINGERPRINT), "garbage").unwrap();
        let (j, found) = Journal::open(dir.path(), "fp 1\n").unwrap();
        assert_eq!(found, 0);
        assert!(!jdir.exists());
        j.save(&key(0), &peaks()).unwrap();
        j.remove().unwrap();
        assert!(!jdir.exists());
    }

    /// Two processes computing one chunk (a scheduler's retry beside the first try) both
    /// save it: each writes a temporary file and renames it into place, and both hold the
    /// same bytes, so a reader at any moment finds the one sound chunk, never a mix.
    /// A save returns once the chunk is queued: the store counts it at once, a load waits
    /// for it, and a write that fails is the error of the flush and of every later save.
    #[test]
    fn chunks_are_written_in_the_background_and_a_failed_write_is_reported() {
        let dir = tempfile::tempdir().unwrap();
        let (j, _) = Journal::open(dir.path(), "fp 1\n").unwrap();
        for start in [0, 3, 6] {
            j.save(&key(start), &peaks()).unwrap();
            assert!(j.contains(&key(start)), "in flight counts");
        }
        assert_eq!(j.load(&key(3)), Some(peaks()), "a load waits for its chunk");
        j.flush().unwrap();
        let jdir = dir.path().join(JOURNAL_DIR);
        for start in [0, 3, 6] {
            assert!(jdir.join(key(start).file_name()).is_file());
        }
        // The folder replaced by a file: the next write cannot create its temporary.
        std::fs::remove_dir_all(&jdir).unwrap();
        std::fs::write(&jdir, b"not a folder").unwrap();
        j.save(&key(9), &peaks()).unwrap();
        let e = j.flush().unwrap_err();
        assert!(e.contains(JOURNAL_DIR), "{e}");
        assert_eq!(j.save(&key(12), &peaks()).unwrap_err(), e);
        assert!(!j.contains(&key(12)));
    }

    /// Dropping a journal writes what it had queued.
    #[test]
    fn a_dropped_journal_has_written_its_chunks() {
        let dir = tempfile::tempdir().unwrap();
        {
            let (j, _) = Journal::open(dir.path(), "fp 1\n").unwrap();
            for start in (0..60).step_by(3) {
                j.save(&key(start), &peaks()).unwrap();
            }
        }
        let (j, found) = Journal::open(dir.path(), "fp 1\n").unwrap();
        assert_eq!(found, 20);
        assert_eq!(j.load(&key(57)), Some(peaks()));
    }

    #[test]
    fn two_writers_of_one_chunk_never_leave_a_damaged_file() {
        let dir = tempfile::tempdir().unwrap();
        let (a, _) = Journal::open(dir.path(), "fp 1\n").unwrap();
        let (b, _) = Journal::open(dir.path(), "fp 1\n").unwrap();
        a.save(&key(0), &peaks()).unwrap();
        a.flush().unwrap();
        let path = dir.path().join(JOURNAL_DIR).join(key(0).file_name());
        let want = std::fs::read(&path).unwrap();
        let run = run_id("fp 1\n");
        std::thread::scope(|s| {
            for j in [&a, &b] {
                s.spawn(move || {
                    for _ in 0..100 {
                        j.save(&key(0), &peaks()).unwrap();
                    }
                    j.flush().unwrap();
                });
            }
            for _ in 0..300 {
                let got = std::fs::read(&path).unwrap();
                assert_eq!(got, want);
                assert!(verify_chunk(&got, Some(&key(0)), &run).is_ok());
            }
        });
        let left: Vec<_> = std::fs::read_dir(dir.path().join(JOURNAL_DIR))
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(left.len(), 2, "temporaries left: {left:?}");
    }
}
