//! The run journal: finished Monte Carlo chunks kept in the results folder, so that a
//! `driveby run` interrupted (Ctrl-C, a killed job, a crash) resumes where it stopped instead
//! of starting over.
//!
//! Layout: `DIR/.driveby-journal/` holds `FINGERPRINT` (what the chunks belong to) and one
//! file per finished chunk ([`crate::study::run::ChunkKey::file_name`]), each written
//! atomically (temporary file, then rename), so a chunk file is either whole or absent.
//! A chunk file is the magic `DBYJRNL1`, the number of peaks (u64) and per peak its value
//! (f64 bits), scale index and sample (u32 each), little-endian.
//!
//! The fingerprint is the study text's SHA-256, the engine version, the backend name and
//! precision, and the chunk size: everything a chunk's result depends on. A journal with
//! another fingerprint (the study was edited, another backend, another version) is
//! discarded when opened. After the dataset and its manifest are written the journal is
//! removed, so a finished run leaves none.

use std::io::Write;
use std::path::{Path, PathBuf};

use super::OutputError;
use super::table::write_atomically;
use crate::study::Study;
use crate::study::results::BackendInfo;
use crate::study::run::{ChunkKey, ChunkStore};
use crate::wavelet::Peak;

const MAGIC: &[u8; 8] = b"DBYJRNL1";
const FINGERPRINT: &str = "FINGERPRINT";
/// Name of the journal folder inside the results folder.
pub const JOURNAL_DIR: &str = ".driveby-journal";

/// A journal folder opened for one run.
#[derive(Debug)]
pub struct Journal {
    dir: PathBuf,
}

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

impl Journal {
    /// Opens (creating if needed) the journal of `out_dir` for `fingerprint`; returns it
    /// with the number of chunks already there. A journal with another fingerprint is
    /// emptied first.
    ///
    /// # Errors
    /// The folder or the fingerprint file cannot be created, read or written.
    pub fn open(out_dir: &Path, fingerprint: &str) -> Result<(Self, usize), OutputError> {
        let dir = out_dir.join(JOURNAL_DIR);
        let io = |path: &Path| {
            let path = path.to_path_buf();
            move |source| OutputError::Io { path, source }
        };
        let stamp = dir.join(FINGERPRINT);
        let same = std::fs::read_to_string(&stamp).is_ok_and(|s| s == fingerprint);
        if !same && dir.exists() {
            std::fs::remove_dir_all(&dir).map_err(io(&dir))?;
        }
        std::fs::create_dir_all(&dir).map_err(io(&dir))?;
        if !same {
            write_atomically(&stamp, |f| {
                f.write_all(fingerprint.as_bytes()).map_err(io(&stamp))
            })?;
        }
        let found = std::fs::read_dir(&dir)
            .map_err(io(&dir))?
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().ends_with(".bin"))
            .count();
        Ok((Self { dir }, found))
    }

    /// Whether no chunk has been saved.
    pub fn is_empty(&self) -> bool {
        std::fs::read_dir(&self.dir).map_or(true, |d| {
            !d.filter_map(|e| e.ok())
                .any(|e| e.file_name().to_string_lossy().ends_with(".bin"))
        })
    }

    /// Removes the journal (after a finished run has written its dataset).
    ///
    /// # Errors
    /// The folder cannot be removed.
    pub fn remove(self) -> Result<(), OutputError> {
        std::fs::remove_dir_all(&self.dir).map_err(|source| OutputError::Io {
            path: self.dir.clone(),
            source,
        })
    }
}

fn encode(peaks: &[Peak]) -> Vec<u8> {
    let mut b = Vec::with_capacity(16 + 16 * peaks.len());
    b.extend_from_slice(MAGIC);
    b.extend_from_slice(&(peaks.len() as u64).to_le_bytes());
    for p in peaks {
        b.extend_from_slice(&p.value.to_bits().to_le_bytes());
        b.extend_from_slice(&(p.scale_index as u32).to_le_bytes());
        b.extend_from_slice(&(p.sample as u32).to_le_bytes());
    }
    b
}

fn decode(b: &[u8]) -> Option<Vec<Peak>> {
    let rest = b.strip_prefix(MAGIC)?;
    let (count, body) = rest.split_first_chunk::<8>()?;
    let count = usize::try_from(u64::from_le_bytes(*count)).ok()?;
    if body.len() != count.checked_mul(16)? {
        return None;
    }
    let word = |c: &[u8]| u32::from_le_bytes(c.try_into().expect("4 bytes")) as usize;
    Some(
        body.chunks_exact(16)
            .map(|c| Peak {
                value: f64::from_bits(u64::from_le_bytes(c[..8].try_into().expect("8 bytes"))),
                scale_index: word(&c[8..12]),
                sample: word(&c[12..16]),
            })
            .collect(),
    )
}

impl ChunkStore for Journal {
    fn load(&self, key: &ChunkKey) -> Option<Vec<Peak>> {
        decode(&std::fs::read(self.dir.join(key.file_name())).ok()?)
    }

    fn save(&self, key: &ChunkKey, peaks: &[Peak]) -> Result<(), String> {
        let path = self.dir.join(key.file_name());
        write_atomically(&path, |f| {
            f.write_all(&encode(peaks))
                .map_err(|source| OutputError::Io {
                    path: path.clone(),
                    source,
                })
        })
        .map_err(|e| e.to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key(start: usize) -> ChunkKey {
        ChunkKey {
            configuration: 0,
            speed_index: 1,
            null: false,
            start,
            len: 3,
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

    #[test]
    fn chunks_round_trip_bit_for_bit_and_damage_reads_as_missing() {
        let dir = tempfile::tempdir().unwrap();
        let (j, found) = Journal::open(dir.path(), "fp 1\n").unwrap();
        assert_eq!(found, 0);
        assert!(j.load(&key(0)).is_none());
        j.save(&key(0), &peaks()).unwrap();
        let back = j.load(&key(0)).unwrap();
        assert_eq!(back.len(), 3);
        for (a, b) in back.iter().zip(peaks()) {
            assert_eq!(a.value.to_bits(), b.value.to_bits());
            assert_eq!((a.scale_index, a.sample), (b.scale_index, b.sample));
        }
        // A truncated file is not a result.
        let path = dir.path().join(JOURNAL_DIR).join(key(0).file_name());
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() - 1]).unwrap();
        assert!(j.load(&key(0)).is_none());
        std::fs::write(&path, &bytes).unwrap();
        // Reopened with the same fingerprint: the chunk is still there.
        let (j, found) = Journal::open(dir.path(), "fp 1\n").unwrap();
        assert_eq!(found, 1);
        assert!(j.load(&key(0)).is_some());
        // Another fingerprint: emptied.
        let (j, found) = Journal::open(dir.path(), "fp 2\n").unwrap();
        assert_eq!(found, 0);
        assert!(j.load(&key(0)).is_none());
        j.remove().unwrap();
        assert!(!dir.path().join(JOURNAL_DIR).exists());
    }
}
