//! Helpers shared by the integration tests.
#![allow(dead_code)]

use std::path::PathBuf;
use std::process::Command;

use driveby::output::journal::Journal;
use driveby::study::Study;
use driveby::study::results::StudyResults;
use driveby::study::run::{
    ChunkKey, ChunkStore, NoProgress, RunError, RunOptions, backend_info, run_resumable,
};
use driveby::wavelet::{CpuCwt, Peak};
use realfft::RealFftPlanner;

/// The built `driveby` binary.
pub fn driveby() -> Command {
    Command::new(env!("CARGO_BIN_EXE_driveby"))
}

/// A file under `tests/data/`.
pub fn data(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(rel)
}

/// max |a − b| over the samples in `range`, with the index where it occurs.
pub fn max_abs_diff(a: &[f64], b: &[f64], range: std::ops::Range<usize>) -> (usize, f64) {
    range
        .map(|i| (i, (a[i] - b[i]).abs()))
        .fold((0, 0.0), |m, x| if x.1 > m.1 { x } else { m })
}

/// max |a|.
pub fn max_abs(a: &[f64]) -> f64 {
    a.iter().fold(0.0_f64, |m, x| m.max(x.abs()))
}

/// `x` low-passed at `cutoff_hz` by zeroing every FFT bin above it (sampling period `dt`).
pub fn low_pass(x: &[f64], dt: f64, cutoff_hz: f64) -> Vec<f64> {
    let n = x.len();
    let mut planner = RealFftPlanner::<f64>::new();
    let forward = planner.plan_fft_forward(n);
    let inverse = planner.plan_fft_inverse(n);
    let mut input = x.to_vec();
    let mut spectrum = forward.make_output_vec();
    forward.process(&mut input, &mut spectrum).unwrap();
    for (k, c) in spectrum.iter_mut().enumerate() {
        if k as f64 / (n as f64 * dt) > cutoff_hz {
            *c = realfft::num_complex::Complex::new(0.0, 0.0);
        }
    }
    spectrum[0].im = 0.0;
    let mut out = inverse.make_output_vec();
    inverse.process(&mut spectrum, &mut out).unwrap();
    out.iter().map(|v| v / n as f64).collect()
}

/// A journal that refuses every save after the first `left`: the run stops there, as if
/// it had been killed after `left` chunks.
pub struct Interrupted {
    pub inner: Journal,
    pub left: std::sync::atomic::AtomicUsize,
}

impl ChunkStore for Interrupted {
    fn load(&self, key: &ChunkKey) -> Option<Vec<Peak>> {
        self.inner.load(key)
    }
    fn save(&self, key: &ChunkKey, peaks: &[Peak]) -> Result<(), String> {
        use std::sync::atomic::Ordering;
        if self
            .left
            .fetch_update(Ordering::SeqCst, Ordering::SeqCst, |n| n.checked_sub(1))
            .is_err()
        {
            return Err("interrupted (test)".into());
        }
        self.inner.save(key, peaks)
    }
    fn flush(&self) -> Result<(), String> {
        self.inner.flush()
    }
}

/// Runs `s` on the CPU with chunks of `chunk` realisations, keeping them in `store`.
pub fn cpu_run(s: &Study, chunk: usize, store: &dyn ChunkStore) -> Result<StudyResults, RunError> {
    let backend = CpuCwt::new();
    let info = backend_info(&backend, "test");
    run_resumable(s, &backend, info, &RunOptions { chunk }, &NoProgress, store)
}

/// Flips one bit of one peak's value where the chunk file `path` stores it (a chunk is
/// Parquet, its values stored as they are: `output::journal`), so that the file still reads
/// and only the peaks' checksum can tell.
pub fn flip_a_stored_peak(path: &std::path::Path) {
    let mut bytes = std::fs::read(path).unwrap();
    let (_, peaks) = driveby::output::journal::read_chunk(&bytes).unwrap();
    let stored = |v: f64| {
        let b = v.to_bits().to_le_bytes();
        let at: Vec<usize> = (0..bytes.len() - 8)
            .filter(|&i| bytes[i..i + 8] == b)
            .collect();
        (at.len() == 1).then(|| at[0])
    };
    let at = peaks
        .iter()
        .filter(|p| p.value != 0.0)
        .find_map(|p| stored(p.value))
        .expect("a peak value stored once in the file");
    bytes[at + 3] ^= 0x10;
    std::fs::write(path, &bytes).unwrap();
}

/// The samples that the CWT coefficients of `window` read (`plan`'s filters in correlation
/// form, W[n] = Σ_j taps[j]·x[n + j − centre], x = 0 outside the signal), found by marking
/// every sample any tap of any coefficient in the window touches: the reach over which the
/// engine takes its bounds and scan, written out plainly.
pub fn reach_of(
    plan: &driveby::wavelet::CwtPlan,
    window: std::ops::Range<usize>,
) -> std::ops::Range<usize> {
    let n = plan.len();
    let mut read = vec![false; n];
    for f in plan.filters() {
        for t in window.clone() {
            for j in 0..f.taps.len() {
                let i = t as i64 + j as i64 - f.centre as i64;
                if (0..n as i64).contains(&i) {
                    read[i as usize] = true;
                }
            }
        }
    }
    let lo = read
        .iter()
        .position(|&r| r)
        .expect("the window reads a sample");
    let hi = read.iter().rposition(|&r| r).unwrap() + 1;
    assert!(read[lo..hi].iter().all(|&r| r), "the reach is one interval");
    lo..hi
}

/// The CPU backend asking for `batch` realisations per call, as the GPU does
/// (`CwtBackend::preferred_batch`), and counting the calls of its fused reductions: the
/// engine then hands it several chunks at once (`study::run::monte_carlo`, "Batches").
/// [`Batching::offloading`] also says it runs beside the host (`CwtBackend::offloads`), as
/// the GPU does, so the engine does its host work at the same time ("Beside the device").
pub struct Batching {
    pub inner: CpuCwt,
    pub batch: usize,
    pub offloads: bool,
    pub calls: std::sync::atomic::AtomicUsize,
}

impl Batching {
    pub fn new(batch: usize) -> Self {
        Self {
            inner: CpuCwt::new(),
            batch,
            offloads: false,
            calls: std::sync::atomic::AtomicUsize::new(0),
        }
    }

    pub fn offloading(batch: usize) -> Self {
        Self {
            offloads: true,
            ..Self::new(batch)
        }
    }

    pub fn calls(&self) -> usize {
        self.calls.load(std::sync::atomic::Ordering::Relaxed)
    }
}

impl driveby::wavelet::CwtBackend for Batching {
    fn name(&self) -> &'static str {
        self.inner.name()
    }
    fn description(&self) -> String {
        self.inner.description()
    }
    fn precision(&self) -> driveby::wavelet::Precision {
        self.inner.precision()
    }
    fn preferred_batch(&self) -> usize {
        self.batch
    }
    fn offloads(&self) -> bool {
        self.offloads
    }
    fn transform_unchecked(
        &self,
        plan: &driveby::wavelet::CwtPlan,
        signals: &[f64],
        window: std::ops::Range<usize>,
        out: &mut [f64],
    ) -> Result<(), driveby::wavelet::CwtError> {
        self.inner.transform(plan, signals, window, out)
    }
    fn peaks_unchecked(
        &self,
        plan: &driveby::wavelet::CwtPlan,
        signals: &[f64],
        window: std::ops::Range<usize>,
        reference: Option<&[f64]>,
        weights: &[f64],
        out: &mut [driveby::wavelet::Peak],
    ) -> Result<(), driveby::wavelet::CwtError> {
        self.calls
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        self.inner
            .peaks(plan, signals, window, reference, weights, out)
    }
    fn combination_peaks_unchecked(
        &self,
        plan: &driveby::wavelet::CwtPlan,
        signals: &[f64],
        window: std::ops::Range<usize>,
        table: &driveby::wavelet::Combinations,
        out: &mut [driveby::wavelet::Peak],
    ) -> Result<(), driveby::wavelet::CwtError> {
        self.calls
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        self.inner
            .combination_peaks(plan, signals, window, table, out)
    }
}
