//! The unit of Monte Carlo work and where finished ones are kept: a chunk is the null peaks
//! (`null`) or the indicator peaks of realisations `start..start + len` of one speed, named by
//! a [`ChunkKey`]. A [`ChunkStore`] keeps the exact peaks each chunk produced, so a run that
//! resumes from it gives the same bits as an uninterrupted one (`output::journal` is the store
//! of `driveby run`; the key is also the unit of sharding, `shard` and DESIGN.md §6).

use std::ops::Range;

use super::stopwatch::Phase;
use super::{Engine, RunError};
use crate::study::PassPoint;
use crate::wavelet::Peak;

/// The most unit noise a batch of chunks holds ([`Engine::chunks_per_call`]; beside a GPU
/// the next batch's is drawn during the current one's call, so two are held at once),
/// bytes: 256 MiB (1024 realisations of bowe2015's 1 872 samples take 31 MB, the GPU's
/// 3 072 of them 92 MB; a record of 100 000 samples is batched 2 chunks at a time).
pub(super) const BATCH_NOISE_BYTES: usize = 256 << 20;

/// [`Engine::chunks_per_call`] for a backend asking for `preferred` realisations, chunks
/// of `chunk` and records of `samples`.
fn batch_chunks(preferred: usize, chunk: usize, samples: usize) -> usize {
    let chunk = chunk.max(1);
    let per_chunk = (chunk * 2 * samples * 8).max(1);
    preferred
        .div_ceil(chunk)
        .min(BATCH_NOISE_BYTES / per_chunk)
        .max(1)
}

/// A chunk of a batch ([`Engine::batched`]): its key, and its peaks where the batch
/// computed them.
pub(super) type Batched = (ChunkKey, Option<Vec<Peak>>);

/// The unit noise of a batch's realisations, one pair of signals each
/// (`monte_carlo::noise_pairs`).
pub(super) type Pairs = Vec<(Vec<f64>, Vec<f64>)>;

/// The noise of the next batch, drawn while the device computed this one
/// ([`Engine::batched`]), with the chunks it is for.
pub(super) type Drawn = Option<(Vec<Range<usize>>, Pairs)>;

/// The peak a chunk this run does not compute stands for ([`ChunkStore::wanted`]).
const PLACEHOLDER: Peak = Peak {
    value: 0.0,
    scale_index: 0,
    sample: 0,
};

/// One chunk of Monte Carlo work, named so that a [`ChunkStore`] can keep its result: the
/// null peaks (`null`) or the indicator peaks of realisations `start..start + len` of one
/// speed. Within one run (one study, backend and chunk size) a key names one result.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ChunkKey {
    /// The variability configuration (0 without variability).
    pub configuration: usize,
    pub speed_index: usize,
    pub null: bool,
    pub start: usize,
    pub len: usize,
    /// A point of the pass-count sweep (`pass_sweep`); `None`: the study's own chunks.
    pub passes: Option<PassPoint>,
}

impl ChunkKey {
    /// The key of the chunk of `realisations` (null pairs when `null`) of speed `speed_index`.
    pub fn new(speed_index: usize, null: bool, realisations: &Range<usize>) -> Self {
        Self {
            configuration: 0,
            speed_index,
            null,
            start: realisations.start,
            len: realisations.len(),
            passes: None,
        }
    }

    /// The same chunk at point `passes` of the pass-count sweep (`None`: the study's own).
    pub fn at_passes(self, passes: Option<PassPoint>) -> Self {
        Self { passes, ..self }
    }

    /// The same chunk in variability configuration `configuration`.
    pub fn in_configuration(self, configuration: usize) -> Self {
        Self {
            configuration,
            ..self
        }
    }

    /// A file name for the chunk, e.g. `mc-s0-r000064-n64.parquet` (`c2-mc-s0-…` in
    /// configuration 2 of a variability study, `mc-s0-r000064-n64-b4t2.parquet` at the
    /// sweep's point K_baseline = 4, K_test = 2).
    pub fn file_name(&self) -> String {
        let config = if self.configuration > 0 {
            format!("c{}-", self.configuration)
        } else {
            String::new()
        };
        let passes = self
            .passes
            .map_or(String::new(), |p| format!("-b{}t{}", p.baseline, p.tested));
        format!(
            "{config}{}-s{}-r{:06}-n{}{passes}.parquet",
            if self.null { "null" } else { "mc" },
            self.speed_index,
            self.start,
            self.len
        )
    }
}

/// Where finished chunks are kept so that an interrupted run resumes instead of starting
/// over (`output::journal::Journal` keeps them in the results folder). A chunk's result is
/// the exact list of peaks it produced, so a resumed run gives the same bits as an
/// uninterrupted one.
pub trait ChunkStore: Sync {
    /// The peaks saved for `key`, if any (a damaged or foreign entry counts as none).
    fn load(&self, key: &ChunkKey) -> Option<Vec<Peak>>;
    /// Keeps the peaks of a finished chunk.
    ///
    /// # Errors
    /// A message naming what could not be written.
    fn save(&self, key: &ChunkKey, peaks: &[Peak]) -> Result<(), String>;
    /// Whether [`Self::load`] would find `key`, answered cheaply where the store can (a
    /// chunk found here may still fail its checks when loaded, and is then recomputed). The
    /// engine asks before it simulates what only missing chunks need (the scan's bank).
    fn contains(&self, key: &ChunkKey) -> bool {
        self.load(key).is_some()
    }
    /// Whether this run computes `key` at all (true by default). A shard of a sharded run
    /// (`shard`) computes only its own chunks: for any other the engine uses placeholder
    /// peaks and saves nothing, so its statistics mean nothing and are not written.
    fn wanted(&self, _key: &ChunkKey) -> bool {
        true
    }
    /// Waits until every chunk saved so far is kept (a store may write in the background,
    /// as the journal does); the first chunk that could not be kept is the error. No
    /// default: a store that wraps another passes it on.
    ///
    /// # Errors
    /// A message naming what could not be written.
    fn flush(&self) -> Result<(), String>;
}

/// Keeps nothing: every chunk is computed.
pub struct NoStore;

impl ChunkStore for NoStore {
    fn load(&self, _: &ChunkKey) -> Option<Vec<Peak>> {
        None
    }
    fn save(&self, _: &ChunkKey, _: &[Peak]) -> Result<(), String> {
        Ok(())
    }
    fn flush(&self) -> Result<(), String> {
        Ok(())
    }
}

/// The consecutive chunks `0..chunk`, `chunk..2·chunk`, … of `0..total` (the last one
/// shorter); `chunk` ≥ 1.
pub(super) fn chunk_ranges(total: usize, chunk: usize) -> impl Iterator<Item = Range<usize>> {
    (0..total)
        .step_by(chunk)
        .map(move |start| start..(start + chunk).min(total))
}

impl Engine<'_> {
    /// The study's own null and indicator chunks of speed `speed_index` in configuration
    /// `configuration` (not the pass-count sweep's): the chunks that read the scan's bank.
    pub(super) fn own_keys(&self, configuration: usize, speed_index: usize) -> Vec<ChunkKey> {
        let study = self.study;
        [(true, study.null_pairs), (false, study.realisations)]
            .into_iter()
            .flat_map(|(null, total)| {
                chunk_ranges(total, self.chunk).map(move |rs| {
                    ChunkKey::new(speed_index, null, &rs).in_configuration(configuration)
                })
            })
            .collect()
    }

    /// Whether any of `keys` is a chunk this run computes and the store does not hold.
    pub(super) fn any_pending(&self, keys: &[ChunkKey]) -> bool {
        keys.iter()
            .any(|k| self.store.wanted(k) && !self.store.contains(k))
    }

    /// How many chunks the engine hands the backend in one call: enough for the
    /// backend's [`preferred_batch`](crate::wavelet::CwtBackend::preferred_batch)
    /// realisations (`monte_carlo`, "Batches"), but no more than keep the batch's unit
    /// noise (two f64 signals of `samples` per realisation) within [`BATCH_NOISE_BYTES`];
    /// 1 on the CPU.
    pub(super) fn chunks_per_call(&self, samples: usize) -> usize {
        batch_chunks(self.backend.preferred_batch(), self.chunk, samples)
    }

    /// The chunks of `group` that one batch computes: those this run computes and the
    /// store lacks, when there are two or more of them (else none: [`Self::stored_or`] loads
    /// or computes each alone).
    fn batch_todo(
        &self,
        group: &[Range<usize>],
        key_of: &impl Fn(&Range<usize>) -> ChunkKey,
    ) -> Vec<usize> {
        if group.len() < 2 {
            // A group of one (the CPU's): nothing to batch, and no store lookup here beside
            // the one stored_or makes.
            return Vec::new();
        }
        let todo: Vec<usize> = (0..group.len())
            .filter(|&i| {
                let key = key_of(&group[i]);
                self.store.wanted(&key) && !self.store.contains(&key)
            })
            .collect();
        if todo.len() < 2 { Vec::new() } else { todo }
    }

    /// The key of each chunk of `group` (`key_of`) and the peaks of those that this run
    /// computes and the store lacks, computed by one call of `compute` on their noise
    /// (`noise`, or what `drawn` holds for them) when there are two or more of them; `None`
    /// for the others (which [`Self::stored_or`] then loads, or computes alone).
    ///
    /// Where the backend offloads ([`crate::wavelet::CwtBackend::offloads`]), the noise of
    /// the batch of `next` (the following group) is drawn while `compute` runs and left in
    /// `drawn` for that group's call (`monte_carlo`, "Beside the device"): the same noise,
    /// drawn earlier.
    pub(super) fn batched(
        &self,
        (group, next): (&[Range<usize>], Option<&[Range<usize>]>),
        key_of: impl Fn(&Range<usize>) -> ChunkKey,
        noise: impl Fn(&[Range<usize>]) -> Pairs + Sync,
        drawn: &mut Drawn,
        compute: impl FnOnce(&Self, &[Range<usize>], Pairs) -> Result<Vec<Vec<Peak>>, RunError> + Send,
    ) -> Result<Vec<Batched>, RunError> {
        let mut out: Vec<Batched> = group.iter().map(|rs| (key_of(rs), None)).collect();
        let todo = self.batch_todo(group, &key_of);
        if todo.is_empty() {
            return Ok(out);
        }
        let ranges: Vec<Range<usize>> = todo.iter().map(|&i| group[i].clone()).collect();
        let pairs = match drawn.take() {
            Some((r, p)) if r == ranges => p,
            _ => noise(&ranges),
        };
        let ahead: Vec<Range<usize>> = match next {
            Some(g) if self.backend.offloads() => self
                .batch_todo(g, &key_of)
                .iter()
                .map(|&i| g[i].clone())
                .collect(),
            _ => Vec::new(),
        };
        let (peaks, ahead) = self.beside(
            || compute(self, &ranges, pairs),
            Phase::Noise,
            || (!ahead.is_empty()).then(|| (ahead.clone(), noise(&ahead))),
        );
        *drawn = ahead;
        for (i, p) in todo.into_iter().zip(peaks?) {
            out[i].1 = Some(p);
        }
        Ok(out)
    }

    /// The peaks of chunk `key` from the store when it holds `expected` of them, else
    /// computed by `compute` and saved before they are used.
    pub(super) fn stored_or(
        &mut self,
        key: &ChunkKey,
        expected: usize,
        compute: impl FnOnce(&Self) -> Result<Vec<Peak>, RunError>,
    ) -> Result<Vec<Peak>, RunError> {
        if !self.store.wanted(key) {
            return Ok(vec![PLACEHOLDER; expected]);
        }
        if let Some(p) = self.store.load(key).filter(|p| p.len() == expected) {
            self.resumed += 1;
            return Ok(p);
        }
        let p = compute(self)?;
        self.store.save(key, &p).map_err(RunError::Journal)?;
        Ok(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_batch_is_the_preferred_realisations_within_its_noise_cap() {
        // The GPU on bowe2015 (1 872 samples): 48 chunks of 64; the CPU: one.
        assert_eq!(batch_chunks(3072, 64, 1872), 48);
        assert_eq!(batch_chunks(1024, 64, 1872), 16);
        assert_eq!(batch_chunks(1, 64, 1872), 1);
        // 100 000 samples: 102.4 MB of noise per chunk, two fit in 256 MiB.
        assert_eq!(batch_chunks(1024, 64, 100_000), 2);
        // A chunk over the cap alone still goes, alone.
        assert_eq!(batch_chunks(1024, 64, 10_000_000), 1);
        assert_eq!(batch_chunks(1000, 64, 1872), 16);
    }

    #[test]
    fn chunks_cover_the_range_in_order() {
        let c: Vec<_> = chunk_ranges(130, 64).collect();
        assert_eq!(c, [0..64, 64..128, 128..130]);
        assert_eq!(chunk_ranges(0, 64).count(), 0);
        let k = ChunkKey::new(2, false, &(64..128));
        assert_eq!(k.file_name(), "mc-s2-r000064-n64.parquet");
        assert_eq!(
            k.in_configuration(3).file_name(),
            "c3-mc-s2-r000064-n64.parquet"
        );
        let p = PassPoint {
            baseline: 4,
            tested: 16,
        };
        assert_eq!(
            k.at_passes(Some(p)).file_name(),
            "mc-s2-r000064-n64-b4t16.parquet"
        );
    }
}
