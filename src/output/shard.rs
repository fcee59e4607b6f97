//! Shard folders of a sharded run (issue 10) and the checks `driveby merge` makes on them.
//!
//! # Layout
//!
//! ```text
//! DIR/SHARD            what the shard is, `name value` lines:
//!   format driveby-shard 1
//!   shard 2/7                 1-based, of N
//!   study_path studies/x.toml the study file as given (recorded in the merged manifest)
//!   study_file /abs/x.toml    where `merge` loads it from (its SHA-256 must still match)
//!   study_sha256 …            the run fingerprint (`journal::fingerprint`), verbatim:
//!   engine driveby 0.1.0        study hash, engine version, backend name and precision,
//!   backend cpu f64             chunk size
//!   chunk 64
//! DIR/chunks/          the shard's own journal (`journal::Journal::open_dir`): one verified
//!                      chunk file per finished chunk, so a rerun of the shard resumes
//! ```
//!
//! [`collect_chunks`] reads every chunk of every shard folder and refuses, naming the
//! folder, file and rule: shards whose fingerprints differ (field by field), a chunk file that
//! fails verification (`journal::read_chunk`: Parquet, header, rows, checksum, encoding), a chunk of
//! another run, a file named for another key, and a chunk found twice with different peaks.
//! [`MergedChunks`] is then the [`ChunkStore`] of the merge run: it hands out those chunks
//! and refuses to compute any other.

use std::collections::{BTreeMap, HashSet};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use super::OutputError;
use super::journal::{Journal, read_chunk, run_id};
use super::table::write_atomically;
use crate::study::run::shard::ShardSpec;
use crate::study::run::{ChunkKey, ChunkStore};
use crate::wavelet::Peak;

/// The file naming a shard folder.
pub const SHARD_FILE: &str = "SHARD";
/// The shard's chunk folder inside its folder.
pub const CHUNKS_DIR: &str = "chunks";
const FORMAT_LINE: &str = "format driveby-shard 1";

/// What a shard folder's `SHARD` says (module docs).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ShardFolder {
    pub dir: PathBuf,
    /// `I/N`, 1-based, as written.
    pub shard: String,
    pub study_path: PathBuf,
    pub study_file: PathBuf,
    /// The run fingerprint, verbatim.
    pub fingerprint: String,
}

impl ShardFolder {
    /// Its chunk folder.
    pub fn chunks_dir(&self) -> PathBuf {
        self.dir.join(CHUNKS_DIR)
    }
}

/// Writes `DIR/SHARD` (atomically).
///
/// # Errors
/// A path with a line break in it, or an I/O failure naming the file.
pub fn write_shard_file(
    dir: &Path,
    spec: ShardSpec,
    study_path: &Path,
    study_file: &Path,
    fingerprint: &str,
) -> Result<(), OutputError> {
    let path = dir.join(SHARD_FILE);
    let (a, b) = (study_path.display(), study_file.display());
    let text =
        format!("{FORMAT_LINE}\nshard {spec}\nstudy_path {a}\nstudy_file {b}\n{fingerprint}");
    if text.lines().count() != 4 + fingerprint.lines().count() {
        return Err(OutputError::Io {
            path,
            source: std::io::Error::other("the study path holds a line break"),
        });
    }
    write_atomically(&path, |f| {
        f.write_all(text.as_bytes())
            .map_err(|source| OutputError::Io {
                path: path.clone(),
                source,
            })
    })
}

/// Reads `DIR/SHARD`.
///
/// # Errors
/// No such file (not a shard folder), or one not in the format, naming the file and line.
pub fn read_shard_folder(dir: &Path) -> Result<ShardFolder, String> {
    let path = dir.join(SHARD_FILE);
    let text = std::fs::read_to_string(&path).map_err(|e| {
        format!(
            "{}: {e} (not a shard folder: `driveby run STUDY --shard I/N --out DIR` writes one)",
            path.display()
        )
    })?;
    let mut lines = text.lines();
    let bad = |m: &str| format!("{}: {m}", path.display());
    if lines.next() != Some(FORMAT_LINE) {
        return Err(bad(&format!("the first line is not `{FORMAT_LINE}`")));
    }
    let mut field = |name: &str| -> Result<String, String> {
        lines
            .next()
            .and_then(|l| l.strip_prefix(name))
            .and_then(|v| v.strip_prefix(' '))
            .map(str::to_string)
            .ok_or_else(|| bad(&format!("no `{name} …` line")))
    };
    let shard = field("shard")?;
    let study_path = PathBuf::from(field("study_path")?);
    let study_file = PathBuf::from(field("study_file")?);
    let fingerprint: String = lines.map(|l| format!("{l}\n")).collect();
    if fingerprint.is_empty() {
        return Err(bad("no run fingerprint"));
    }
    Ok(ShardFolder {
        dir: dir.to_path_buf(),
        shard,
        study_path,
        study_file,
        fingerprint,
    })
}

/// What a fingerprint's field is, for messages.
fn field_meaning(name: &str) -> &str {
    match name {
        "study_sha256" => "study hash",
        "engine" => "engine version",
        "backend" => "backend class and precision",
        "chunk" => "chunk size",
        _ => "field",
    }
}

/// Every chunk of a set of shard folders, verified (module docs), and the merge run's store.
#[derive(Debug, Default)]
pub struct MergedChunks {
    chunks: BTreeMap<ChunkKeyOrd, (Vec<Peak>, PathBuf)>,
    /// Chunks found more than once (identical).
    pub repeated: usize,
    /// Keys the engine asked for that no shard holds.
    missed: Mutex<Vec<ChunkKey>>,
}

/// [`ChunkKey`] ordered for listing.
type ChunkKeyOrd = (
    usize,
    usize,
    Option<crate::study::PassPoint>,
    bool,
    usize,
    usize,
);

fn ord(k: &ChunkKey) -> ChunkKeyOrd {
    (
        k.configuration,
        k.speed_index,
        k.passes,
        !k.null,
        k.start,
        k.len,
    )
}

impl MergedChunks {
    /// The keys held.
    pub fn keys(&self) -> HashSet<ChunkKey> {
        self.chunks
            .keys()
            .map(
                |&(configuration, speed_index, passes, not_null, start, len)| ChunkKey {
                    configuration,
                    speed_index,
                    null: !not_null,
                    start,
                    len,
                    passes,
                },
            )
            .collect()
    }

    /// How many chunks are held.
    pub fn len(&self) -> usize {
        self.chunks.len()
    }

    /// Whether none is.
    pub fn is_empty(&self) -> bool {
        self.chunks.is_empty()
    }

    /// The keys the run asked for that were not there.
    pub fn missed(&self) -> Vec<ChunkKey> {
        self.missed
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }
}

impl ChunkStore for MergedChunks {
    fn load(&self, key: &ChunkKey) -> Option<Vec<Peak>> {
        let found = self.chunks.get(&ord(key)).map(|(p, _)| p.clone());
        if found.is_none() {
            self.missed
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .push(*key);
        }
        found
    }

    fn save(&self, key: &ChunkKey, _: &[Peak]) -> Result<(), String> {
        Err(format!(
            "merge computes no chunk, and no shard holds {}",
            key.file_name()
        ))
    }

    fn flush(&self) -> Result<(), String> {
        Ok(())
    }

    fn contains(&self, key: &ChunkKey) -> bool {
        self.chunks.contains_key(&ord(key))
    }
}

/// Reads and verifies every chunk of `folders` (module docs).
///
/// # Errors
/// The first rule broken, naming the folder or file.
pub fn collect_chunks(folders: &[ShardFolder]) -> Result<MergedChunks, String> {
    let first = folders.first().ok_or("merge: no shard folder given")?;
    for f in &folders[1..] {
        let (a, b) = (first.fingerprint.lines(), f.fingerprint.lines());
        for (x, y) in a.zip(b) {
            if x != y {
                let name = x.split(' ').next().unwrap_or("");
                return Err(format!(
                    "{} and {} belong to different runs: {} differs ({}: `{x}`, {}: `{y}`); \
                     only shards of one study, engine version, backend and chunk size merge",
                    first.dir.display(),
                    f.dir.display(),
                    field_meaning(name),
                    first.dir.display(),
                    f.dir.display()
                ));
            }
        }
        if f.fingerprint != first.fingerprint {
            return Err(format!(
                "{} and {} belong to different runs (their fingerprints differ)",
                first.dir.display(),
                f.dir.display()
            ));
        }
    }
    let run = run_id(&first.fingerprint);
    let mut out = MergedChunks::default();
    for f in folders {
        let dir = f.chunks_dir();
        let entries = match std::fs::read_dir(&dir) {
            Ok(e) => e,
            // A shard with no finished chunk has no chunk folder.
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => continue,
            Err(e) => return Err(format!("{}: {e}", dir.display())),
        };
        let mut names: Vec<(String, PathBuf)> = entries
            .map(|e| e.map(|e| (e.file_name().to_string_lossy().into_owned(), e.path())))
            .collect::<Result<_, _>>()
            .map_err(|e| format!("{}: {e}", dir.display()))?;
        names.sort();
        for (name, path) in names {
            if !super::journal::is_chunk_file(&name) {
                continue;
            }
            let bytes = std::fs::read(&path).map_err(|e| format!("{}: {e}", path.display()))?;
            let (h, peaks) = read_chunk(&bytes).map_err(|fault| {
                format!(
                    "{}: {fault}; rerun that shard (it recomputes the chunk) before merging",
                    path.display()
                )
            })?;
            if h.run != run {
                return Err(format!(
                    "{}: the chunk belongs to another run (run id {}, this shard's {run})",
                    path.display(),
                    h.run
                ));
            }
            if h.key.file_name() != name {
                return Err(format!(
                    "{}: the file holds chunk {}, not the one its name says",
                    path.display(),
                    h.key.file_name()
                ));
            }
            match out.chunks.get(&ord(&h.key)) {
                Some((other, other_path)) => {
                    let same = other.len() == peaks.len()
                        && other.iter().zip(&peaks).all(|(a, b)| {
                            a.value.to_bits() == b.value.to_bits()
                                && a.scale_index == b.scale_index
                                && a.sample == b.sample
                        });
                    if !same {
                        return Err(format!(
                            "chunk {} is in {} and in {} with different peaks",
                            name,
                            other_path.display(),
                            path.display()
                        ));
                    }
                    out.repeated += 1;
                }
                None => {
                    out.chunks.insert(ord(&h.key), (peaks, path));
                }
            }
        }
    }
    Ok(out)
}

/// The store of one shard's run: its own journal for its own chunks; every other chunk is
/// not wanted ([`ChunkStore::wanted`]). Records which of its chunks the engine asked for.
#[derive(Debug)]
pub struct ShardStore {
    pub journal: Journal,
    owned: HashSet<ChunkKey>,
    asked: Mutex<HashSet<ChunkKey>>,
}

impl ShardStore {
    /// The store of the chunks `owned`, kept in `journal`.
    pub fn new(journal: Journal, owned: HashSet<ChunkKey>) -> Self {
        Self {
            journal,
            owned,
            asked: Mutex::new(HashSet::new()),
        }
    }

    /// The owned chunks the engine never asked for (none unless the plan is wrong).
    pub fn never_asked(&self) -> Vec<ChunkKey> {
        let asked = self.asked.lock().unwrap_or_else(|e| e.into_inner());
        self.owned
            .iter()
            .filter(|k| !asked.contains(k))
            .copied()
            .collect()
    }
}

impl ChunkStore for ShardStore {
    fn load(&self, key: &ChunkKey) -> Option<Vec<Peak>> {
        self.journal.load(key)
    }
    fn save(&self, key: &ChunkKey, peaks: &[Peak]) -> Result<(), String> {
        self.journal.save(key, peaks)
    }
    fn contains(&self, key: &ChunkKey) -> bool {
        self.journal.contains(key)
    }
    fn flush(&self) -> Result<(), String> {
        self.journal.flush()
    }
    fn wanted(&self, key: &ChunkKey) -> bool {
        self.asked
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .insert(*key);
        self.owned.contains(key)
    }
}
