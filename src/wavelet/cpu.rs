//! [`CpuCwt`]: the CPU backend. rayon over the signals of a batch (the only level of
//! parallelism; the caller's rayon pool decides the thread count), f32 or f64 per
//! [`CwtPlan::precision`], each scale evaluated either by FFT or by the direct sum,
//! whichever the cost model below says is cheaper.
//!
//! **FFT path (linear, not circular).** With `h[m] = taps[centre − m]` the plan's FIR is the
//! convolution `W[n] = Σ_i x[i] h[n − i]`, h supported on `m ∈ [centre − T + 1, centre]`.
//! The circular convolution of length P of the zero-padded signal with h (placed at
//! `m mod P`) equals it for every n ∈ [0, N) as soon as no lag `n − i ∈ [−(N−1), N−1]`
//! aliases onto the support, i.e.
//!
//!   `P ≥ N + max(centre, T − 1 − centre)`,
//!
//! about N + T/2 rather than N + T − 1 because the filter is centred. Each scale takes the
//! even `2^a·3^b·5^c` at least that of least modelled cost ([`fft_len_for`]); scales with
//! the same P share one forward transform of the signal. Kernel spectra (scaled by 1/P) are computed once per plan in
//! f64 and rounded to the plan's precision; FFT plans come from `realfft` once per size.
//!
//! **Direct path.** `W[n] = Σ_j taps[j] · xpad[n + j − centre]` over a zero-padded copy of
//! the signal, vectorised along n (AVX2 when the CPU has it, detected at run time).
//!
//! **FFT pairs.** The kernels are real, so two scales s, t of the same length P share one
//! complex inverse transform: `IFFT(X · (H_s + i H_t)) = (x ⊛ h_s) + i (x ⊛ h_t)`, the
//! real part one scale, the imaginary part the other (no real-FFT post-processing).
//!
//! **Reach.** The coefficients of a window read only the samples of its reach
//! ([`CwtPlan::reach`]: the window widened by the largest filter's extent either side,
//! clipped to the signal), so every call transforms only that stretch of each signal,
//! zero-padded as the whole signal would be, with an engine prepared for its length: the
//! same sums, exact up to the rounding of a shorter FFT (tested against the whole-signal
//! transform to 1e-12). Measured on bowe2015 (a window of 484 samples of 1 872, reach 1 160):
//! FFT lengths ≈ 0.69× and the study's Monte Carlo phase 0.75× (BENCHMARKS.md).
//!
//! **Cost model** (per scale, in units of one multiply-add of the direct sum): direct
//! `T · N`; FFT, half a pair, `½ (FFT_COST · P log₂ P + MUL_COST · P)`. The constants are
//! fitted to the crossover measured on the development machine (`benches/results/cwt.md`);
//! with them only filters of a few tens of taps (scales below about 2.5) run direct.
//!
//! Preparation (filters → spectra, FFT plans) happens once per plan and is cached inside
//! the backend (a few plans, most recent first); [`CpuCwt::prepare`] does it ahead of time.
//! Results do not depend on the number of threads: every signal is computed by the same
//! sequential code.

use std::ops::Range;
use std::sync::{Arc, Mutex};

use rayon::prelude::*;
use rustfft::num_complex::Complex;
use rustfft::{Fft, FftNum, FftPlanner};

use super::combine::{Combinations, ReduceScratch, reduce_maps};
use super::peak::{empty_peak, fold_row};
use super::{CwtBackend, CwtError, CwtPlan, Discretisation, Fir, Peak, Precision};

/// Cost of one point of a complex FFT's `P log₂ P` (radix-2 lengths; see [`fft_cost`] for
/// the others), in units of one multiply-add of the direct sum (AVX2). Fitted to the crossover measured on the 2-core development machine
/// (`benches/results/cwt.md`): at N = 4096 (P = 4320) the direct sum of one scale costs as
/// much as its half of an FFT pair at about 40 taps in f32 (33 in f64).
const FFT_COST: f64 = 4.8;
/// Cost per FFT bin of the spectrum product and the widening copy out, same units.
const MUL_COST: f64 = 4.0;
/// Output size (bytes) above which transforms write with non-temporal stores: larger than
/// the last-level cache of common CPUs (8–32 MiB), so the output would not stay cached.
const STREAMING_BYTES: usize = 4 << 20;
/// Plans kept prepared at once.
const CACHE_PLANS: usize = 8;

/// The CPU backend (rayon over signals; FFT or direct per scale).
#[derive(Default)]
pub struct CpuCwt {
    cache: Mutex<Vec<Arc<Prepared>>>,
}

impl std::fmt::Debug for CpuCwt {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CpuCwt").finish_non_exhaustive()
    }
}

/// What identifies a plan's prepared state (the filters follow from these).
#[derive(Debug, Clone, PartialEq)]
struct PlanKey {
    scales: Vec<f64>,
    len: usize,
    discretisation: Discretisation,
    precision: Precision,
}

impl PlanKey {
    fn of(plan: &CwtPlan) -> Self {
        Self {
            scales: plan.scales().to_vec(),
            len: plan.len(),
            discretisation: plan.discretisation(),
            precision: plan.precision(),
        }
    }
    fn matches(&self, plan: &CwtPlan) -> bool {
        self.len == plan.len()
            && self.discretisation == plan.discretisation()
            && self.precision == plan.precision()
            && self.scales == plan.scales()
    }
}

struct Prepared {
    key: PlanKey,
    engine: EngineKind,
}

enum EngineKind {
    F32(Engine<f32>),
    F64(Engine<f64>),
}

/// How one scale is evaluated, as chosen by the cost model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// The direct sum.
    Direct,
    /// FFT of this length (even, 2^a·3^b·5^c).
    Fft(usize),
}

impl CpuCwt {
    /// A CPU backend that runs on the current rayon pool (wrap calls in
    /// `ThreadPool::install` to choose the threads).
    pub fn new() -> Self {
        Self::default()
    }

    /// Builds (or finds) the prepared state of `plan`: kernel spectra, FFT plans, the
    /// per-scale choice of method. Transforms prepare on first use; call this to do it
    /// ahead of time.
    pub fn prepare(&self, plan: &CwtPlan) {
        self.prepared(plan);
    }

    /// The method the cost model picks for each scale of `plan`.
    pub fn methods(&self, plan: &CwtPlan) -> Vec<Method> {
        match &self.prepared(plan).engine {
            EngineKind::F32(e) => e.methods(),
            EngineKind::F64(e) => e.methods(),
        }
    }

    fn prepared(&self, plan: &CwtPlan) -> Arc<Prepared> {
        let mut cache = self.cache.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(i) = cache.iter().position(|p| p.key.matches(plan)) {
            let p = cache.remove(i);
            cache.insert(0, p.clone());
            return p;
        }
        let engine = match plan.precision() {
            Precision::F32 => EngineKind::F32(Engine::new(plan, None)),
            Precision::F64 => EngineKind::F64(Engine::new(plan, None)),
        };
        let p = Arc::new(Prepared {
            key: PlanKey::of(plan),
            engine,
        });
        cache.insert(0, p.clone());
        cache.truncate(CACHE_PLANS);
        p
    }

    /// The prepared engine for the reach of `window` ([`CwtPlan::reach`]) and where it
    /// reads each signal of a batch of `plan`'s (module docs, "Reach").
    fn over_reach(&self, plan: &CwtPlan, window: &Range<usize>) -> (Arc<Prepared>, Layout) {
        let reach = plan.reach(window);
        let layout = Layout {
            stride: plan.len(),
            offset: reach.start,
        };
        let prepared = if reach.len() == plan.len() {
            self.prepared(plan)
        } else {
            self.prepared(&plan.with_len(reach.len()))
        };
        (prepared, layout)
    }

    /// The transform kernel into f64 or f32 output (arguments checked by the caller).
    fn transform_into<O: Out>(
        &self,
        plan: &CwtPlan,
        signals: &[f64],
        window: Range<usize>,
        out: &mut [O],
    ) -> Result<(), CwtError> {
        let (prepared, layout) = self.over_reach(plan, &window);
        match &prepared.engine {
            EngineKind::F32(e) => e.transform(signals, layout, window, out),
            EngineKind::F64(e) => e.transform(signals, layout, window, out),
        }
        Ok(())
    }

    /// Transforms with every scale forced to `method` (tests compare the FFT and direct
    /// paths with it); uncached.
    ///
    /// # Errors
    /// As [`CwtBackend::transform`].
    pub fn transform_with(
        &self,
        plan: &CwtPlan,
        force: ForceMethod,
        signals: &[f64],
        window: Range<usize>,
        out: &mut [f64],
    ) -> Result<(), CwtError> {
        plan.check_transform(signals, &window, out.len())?;
        let whole = Layout::whole(plan);
        match plan.precision() {
            Precision::F32 => {
                Engine::<f32>::new(plan, Some(force)).transform(signals, whole, window, out)
            }
            Precision::F64 => {
                Engine::<f64>::new(plan, Some(force)).transform(signals, whole, window, out)
            }
        }
        Ok(())
    }
}

/// A forced choice of method for [`CpuCwt::transform_with`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ForceMethod {
    Direct,
    Fft,
}

impl CwtBackend for CpuCwt {
    fn name(&self) -> &'static str {
        "cpu"
    }

    fn description(&self) -> String {
        format!(
            "cpu (rayon, {} threads; FFT/direct per scale)",
            rayon::current_num_threads()
        )
    }

    fn precision(&self) -> Precision {
        Precision::F64
    }

    fn transform_unchecked(
        &self,
        plan: &CwtPlan,
        signals: &[f64],
        window: Range<usize>,
        out: &mut [f64],
    ) -> Result<(), CwtError> {
        self.transform_into(plan, signals, window, out)
    }

    fn transform_f32_unchecked(
        &self,
        plan: &CwtPlan,
        signals: &[f64],
        window: Range<usize>,
        out: &mut [f32],
    ) -> Result<(), CwtError> {
        self.transform_into(plan, signals, window, out)
    }

    fn peaks_unchecked(
        &self,
        plan: &CwtPlan,
        signals: &[f64],
        window: Range<usize>,
        reference: Option<&[f64]>,
        weights: &[f64],
        out: &mut [Peak],
    ) -> Result<(), CwtError> {
        let (prepared, layout) = self.over_reach(plan, &window);
        match &prepared.engine {
            EngineKind::F32(e) => e.peaks(signals, layout, window, reference, weights, out),
            EngineKind::F64(e) => e.peaks(signals, layout, window, reference, weights, out),
        }
        Ok(())
    }

    /// Per realisation (rayon over realisations): its M maps transformed into a per-thread
    /// tile (M × S × W f64, 320 KB for CRN at 41 × 484: L2-resident), then every row of the
    /// table reduced against it block by block ([`reduce_maps`]); equal to the plain
    /// definition bit for bit.
    fn combination_peaks_unchecked(
        &self,
        plan: &CwtPlan,
        signals: &[f64],
        window: Range<usize>,
        table: &Combinations,
        out: &mut [Peak],
    ) -> Result<(), CwtError> {
        let (prepared, layout) = self.over_reach(plan, &window);
        match &prepared.engine {
            EngineKind::F32(e) => e.combination_peaks(signals, layout, window, table, out),
            EngineKind::F64(e) => e.combination_peaks(signals, layout, window, table, out),
        }
        Ok(())
    }
}

/// The numeric type of an engine: f32 or f64.
trait Real: FftNum + Into<f64> + Default {
    fn round_from(v: f64) -> Self;
    /// A widening row copy in AVX2 when the CPU has it: with non-temporal stores
    /// (`streaming`, for outputs larger than the caches) or ordinary ones. (Measured at
    /// N = 4096 × 41, batch 1: the explicit shuffle beats the compiler's vectorisation of
    /// the strided `c.re` / `c.im` copy by about 3 %; writing both rows of a pair in one pass
    /// was 3 % slower than two passes.)
    fn write_row_simd(dst: &mut [f64], row: Row<'_, Self>, streaming: bool) {
        #[cfg(target_arch = "x86_64")]
        {
            if std::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2 (checked just above).
                unsafe {
                    if streaming {
                        Self::row_avx2::<true>(dst, row)
                    } else {
                        Self::row_avx2::<false>(dst, row)
                    }
                };
                return;
            }
        }
        let _ = streaming;
        write_row_plain(dst, row);
    }
    /// The AVX2 kernel of [`Self::write_row_simd`] (`NT`: non-temporal stores).
    ///
    /// # Safety
    /// The CPU must support AVX2.
    #[cfg(target_arch = "x86_64")]
    unsafe fn row_avx2<const NT: bool>(dst: &mut [f64], row: Row<'_, Self>);
    /// A row into f32 output ([`Out`] for f32), AVX2 when the CPU has it.
    fn write_row_f32(dst: &mut [f32], row: Row<'_, Self>) {
        #[cfg(target_arch = "x86_64")]
        {
            if std::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2 (checked just above).
                unsafe { write_row_f32_avx2(dst, row) };
                return;
            }
        }
        write_row_f32_plain(dst, row);
    }
    /// `out = a · b` (complex, elementwise), the same roundings as `multiply_plain`.
    fn multiply_simd(out: &mut [Complex<Self>], a: &[Complex<Self>], b: &[Complex<Self>]) {
        multiply_auto(out, a, b);
    }
}
impl Real for f32 {
    fn round_from(v: f64) -> Self {
        v as f32
    }
    fn write_row_f32(dst: &mut [f32], row: Row<'_, Self>) {
        match row {
            Row::Plain(v) => dst.copy_from_slice(&v[..dst.len()]),
            #[cfg(target_arch = "x86_64")]
            Row::Re(v) | Row::Im(v) if std::is_x86_feature_detected!("avx2") => {
                let im = matches!(row, Row::Im(_));
                // SAFETY: the CPU supports AVX2 (checked just above).
                unsafe { stream::f32_part(dst, v, im) }
            }
            other => write_row_f32_plain(dst, other),
        }
    }
    fn multiply_simd(out: &mut [Complex<Self>], a: &[Complex<Self>], b: &[Complex<Self>]) {
        #[cfg(target_arch = "x86_64")]
        {
            if std::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2 (checked just above).
                unsafe { stream::multiply_f32(out, a, b) };
                return;
            }
        }
        multiply_plain(out, a, b);
    }
    #[cfg(target_arch = "x86_64")]
    unsafe fn row_avx2<const NT: bool>(dst: &mut [f64], row: Row<'_, Self>) {
        // SAFETY: the caller checked AVX2.
        unsafe { stream::f32_row::<NT>(dst, row) }
    }
}
impl Real for f64 {
    fn round_from(v: f64) -> Self {
        v
    }
    #[cfg(target_arch = "x86_64")]
    unsafe fn row_avx2<const NT: bool>(dst: &mut [f64], row: Row<'_, Self>) {
        // SAFETY: the caller checked AVX2.
        unsafe { stream::f64_row::<NT>(dst, row) }
    }
}

/// The element type of a transform's output: f64 ([`CwtBackend::transform`]) or f32
/// ([`CwtBackend::transform_f32`]).
trait Out: Copy + Send + Sync {
    fn write<T: Real>(dst: &mut [Self], row: Row<'_, T>, streaming: bool);
}
impl Out for f64 {
    fn write<T: Real>(dst: &mut [f64], row: Row<'_, T>, streaming: bool) {
        T::write_row_simd(dst, row, streaming)
    }
}
impl Out for f32 {
    fn write<T: Real>(dst: &mut [f32], row: Row<'_, T>, _streaming: bool) {
        T::write_row_f32(dst, row)
    }
}

/// A row into f32 output: a copy for an f32 engine, a narrowing for an f64 one.
fn write_row_f32_plain<T: Real>(dst: &mut [f32], row: Row<'_, T>) {
    let f = |v: T| -> f32 { Into::<f64>::into(v) as f32 };
    match row {
        Row::Plain(v) => dst.iter_mut().zip(v).for_each(|(d, &v)| *d = f(v)),
        Row::Re(v) => dst.iter_mut().zip(v).for_each(|(d, c)| *d = f(c.re)),
        Row::Im(v) => dst.iter_mut().zip(v).for_each(|(d, c)| *d = f(c.im)),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn write_row_f32_avx2<T: Real>(dst: &mut [f32], row: Row<'_, T>) {
    write_row_f32_plain(dst, row);
}

/// The explicit AVX2 kernels: widening row copies (with non-temporal stores, so that the
/// output of a large batch goes straight to memory instead of being read into the cache
/// first, or ordinary ones), the f32 real/imaginary row split and the complex f32 product.
#[cfg(target_arch = "x86_64")]
mod stream {
    use std::arch::x86_64::*;

    use super::{Row, write_row_plain};
    use rustfft::num_complex::Complex;

    fn pick<T>(im: bool, v: &[Complex<T>]) -> Row<'_, T> {
        if im { Row::Im(v) } else { Row::Re(v) }
    }

    /// Elements before `dst` reaches 32-byte alignment (done with plain stores).
    fn head(dst: &[f64]) -> usize {
        let misalign = (dst.as_ptr() as usize) % 32;
        if misalign == 0 {
            0
        } else {
            ((32 - misalign) / 8).min(dst.len())
        }
    }

    /// An aligned 4-double store: non-temporal (`NT`, straight to memory) or ordinary.
    #[inline(always)]
    unsafe fn put<const NT: bool>(p: *mut f64, v: __m256d) {
        // SAFETY: the caller passes a 32-byte aligned pointer to 4 writable doubles.
        unsafe {
            if NT {
                _mm256_stream_pd(p, v)
            } else {
                _mm256_store_pd(p, v)
            }
        }
    }

    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn f32_row<const NT: bool>(dst: &mut [f64], row: Row<'_, f32>) {
        let n = dst.len();
        let h = head(dst);
        let (dh, dt) = dst.split_at_mut(h);
        let body = (n - h) / 4 * 4;
        match row {
            Row::Plain(v) => {
                write_row_plain(dh, Row::Plain(&v[..h]));
                for i in (0..body).step_by(4) {
                    // SAFETY: i + 4 ≤ body ≤ len of both; dt[i] is 32-byte aligned.
                    unsafe {
                        let x = _mm_loadu_ps(v.as_ptr().add(h + i));
                        put::<NT>(dt.as_mut_ptr().add(i), _mm256_cvtps_pd(x));
                    }
                }
                write_row_plain(&mut dt[body..], Row::Plain(&v[h + body..n]));
            }
            Row::Re(v) | Row::Im(v) => {
                let im = matches!(row, Row::Im(_));
                write_row_plain(dh, pick(im, &v[..h]));
                // SAFETY: plain AVX2 constant.
                let idx = _mm256_setr_epi32(0, 2, 4, 6, 1, 3, 5, 7);
                for i in (0..body).step_by(4) {
                    // SAFETY: complex i..i+4 (8 floats) lie within v; dt[i] is aligned.
                    unsafe {
                        let x = _mm256_loadu_ps(v.as_ptr().add(h + i) as *const f32);
                        let p = _mm256_permutevar8x32_ps(x, idx);
                        let part = if im {
                            _mm256_extractf128_ps(p, 1)
                        } else {
                            _mm256_castps256_ps128(p)
                        };
                        put::<NT>(dt.as_mut_ptr().add(i), _mm256_cvtps_pd(part));
                    }
                }
                write_row_plain(&mut dt[body..], pick(im, &v[h + body..n]));
            }
        }
        if NT {
            _mm_sfence();
        }
    }

    /// The real (`im = false`) or imaginary parts of a complex f32 row into `dst`, 8 values
    /// per step.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn f32_part(dst: &mut [f32], v: &[Complex<f32>], im: bool) {
        let n = dst.len();
        let body = n / 8 * 8;
        // SAFETY: plain AVX2 constant.
        let idx = _mm256_setr_epi32(0, 2, 4, 6, 1, 3, 5, 7);
        for i in (0..body).step_by(8) {
            // SAFETY: complex i..i+8 (16 floats) lie within v, i + 8 ≤ n = dst.len().
            unsafe {
                let p = v.as_ptr().add(i) as *const f32;
                let a = _mm256_permutevar8x32_ps(_mm256_loadu_ps(p), idx);
                let b = _mm256_permutevar8x32_ps(_mm256_loadu_ps(p.add(8)), idx);
                // a = re0..3 | im0..3, b = re4..7 | im4..7.
                let part = if im {
                    _mm256_permute2f128_ps(a, b, 0x31)
                } else {
                    _mm256_permute2f128_ps(a, b, 0x20)
                };
                _mm256_storeu_ps(dst.as_mut_ptr().add(i), part);
            }
        }
        for (d, c) in dst[body..].iter_mut().zip(&v[body..n]) {
            *d = if im { c.im } else { c.re };
        }
    }

    /// Complex f32 product, 4 values per step: `re = ar·br − ai·bi` and
    /// `im = ai·br + ar·bi` (addsub of two products), the roundings of the plain loop.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn multiply_f32(
        out: &mut [Complex<f32>],
        a: &[Complex<f32>],
        b: &[Complex<f32>],
    ) {
        let n = out.len().min(a.len()).min(b.len());
        let body = n / 4 * 4;
        for i in (0..body).step_by(4) {
            // SAFETY: complex i..i+4 (8 floats) lie within out, a and b.
            unsafe {
                let x = _mm256_loadu_ps(a.as_ptr().add(i) as *const f32);
                let y = _mm256_loadu_ps(b.as_ptr().add(i) as *const f32);
                let yr = _mm256_moveldup_ps(y);
                let yi = _mm256_movehdup_ps(y);
                let xs = _mm256_permute_ps(x, 0b10_11_00_01);
                let p = _mm256_addsub_ps(_mm256_mul_ps(x, yr), _mm256_mul_ps(xs, yi));
                _mm256_storeu_ps(out.as_mut_ptr().add(i) as *mut f32, p);
            }
        }
        super::multiply_plain(&mut out[body..n], &a[body..n], &b[body..n]);
    }

    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn f64_row<const NT: bool>(dst: &mut [f64], row: Row<'_, f64>) {
        let n = dst.len();
        let h = head(dst);
        let (dh, dt) = dst.split_at_mut(h);
        let body = (n - h) / 4 * 4;
        match row {
            Row::Plain(v) => {
                write_row_plain(dh, Row::Plain(&v[..h]));
                for i in (0..body).step_by(4) {
                    // SAFETY: i + 4 ≤ body; dt[i] is 32-byte aligned.
                    unsafe {
                        let x = _mm256_loadu_pd(v.as_ptr().add(h + i));
                        put::<NT>(dt.as_mut_ptr().add(i), x);
                    }
                }
                write_row_plain(&mut dt[body..], Row::Plain(&v[h + body..n]));
            }
            Row::Re(v) | Row::Im(v) => {
                let im = matches!(row, Row::Im(_));
                write_row_plain(dh, pick(im, &v[..h]));
                for i in (0..body).step_by(4) {
                    // SAFETY: complex i..i+4 (8 doubles) lie within v; dt[i] is aligned.
                    unsafe {
                        let a = _mm256_loadu_pd(v.as_ptr().add(h + i) as *const f64);
                        let b = _mm256_loadu_pd(v.as_ptr().add(h + i + 2) as *const f64);
                        let m = if im {
                            _mm256_unpackhi_pd(a, b)
                        } else {
                            _mm256_unpacklo_pd(a, b)
                        };
                        let m = _mm256_permute4x64_pd(m, 0b11_01_10_00);
                        put::<NT>(dt.as_mut_ptr().add(i), m);
                    }
                }
                write_row_plain(&mut dt[body..], pick(im, &v[h + body..n]));
            }
        }
        if NT {
            _mm_sfence();
        }
    }
}

enum Kernel<T> {
    Direct {
        taps: Vec<T>,
        centre: usize,
    },
    /// The first scale of an FFT pair: `spectrum = (H_s + i·H_t)/P` over all P bins, one
    /// complex inverse transform giving scale s in the real part and scale `second` (if
    /// any) in the imaginary part.
    FftPair {
        group: usize,
        spectrum: Vec<Complex<T>>,
        second: Option<usize>,
    },
    /// The second scale of a pair: already computed with its first.
    FftSecond,
}

struct FftGroup<T> {
    size: usize,
    forward: Arc<dyn Fft<T>>,
    inverse: Arc<dyn Fft<T>>,
}

/// A plan prepared in one precision.
/// Where an engine reads each signal of a batch: the signals are `stride` samples apart,
/// and the engine (prepared for the reach of the window, module docs) reads its `len`
/// samples from `offset` on.
#[derive(Debug, Clone, Copy)]
struct Layout {
    stride: usize,
    offset: usize,
}

impl Layout {
    /// Every sample of `plan`'s signals.
    fn whole(plan: &CwtPlan) -> Self {
        Self {
            stride: plan.len(),
            offset: 0,
        }
    }

    /// The samples of one signal `x` that an engine of `len` reads.
    fn read(self, x: &[f64], len: usize) -> &[f64] {
        &x[self.offset..self.offset + len]
    }

    /// `window` in the engine's samples.
    fn local(self, window: &Range<usize>) -> Range<usize> {
        window.start - self.offset..window.end - self.offset
    }
}

struct Engine<T> {
    len: usize,
    kernels: Vec<Kernel<T>>,
    groups: Vec<FftGroup<T>>,
    /// Zero padding either side of the signal in the direct path's buffer.
    pad: usize,
    fft_scratch_len: usize,
    /// Scratch kept between calls (one per worker that used it), so that a call does not
    /// allocate (and page-fault in) fresh buffers.
    pool: Mutex<Vec<Scratch<T>>>,
}

/// A pooled [`Scratch`], returned to its engine's pool on drop.
struct ScratchGuard<'a, T> {
    engine: &'a Engine<T>,
    scratch: Option<Scratch<T>>,
}

impl<T> std::ops::Deref for ScratchGuard<'_, T> {
    type Target = Scratch<T>;
    fn deref(&self) -> &Scratch<T> {
        self.scratch.as_ref().expect("present until drop")
    }
}

impl<T> std::ops::DerefMut for ScratchGuard<'_, T> {
    fn deref_mut(&mut self) -> &mut Scratch<T> {
        self.scratch.as_mut().expect("present until drop")
    }
}

impl<T> Drop for ScratchGuard<'_, T> {
    fn drop(&mut self) {
        if let Some(sc) = self.scratch.take() {
            self.engine
                .pool
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .push(sc);
        }
    }
}

/// Per-thread working memory.
struct Scratch<T> {
    xpad: Vec<T>,
    spectra: Vec<Vec<Complex<T>>>,
    work: Vec<Complex<T>>,
    fft_scratch: Vec<Complex<T>>,
    row: Vec<T>,
    /// Rows of second scales computed before their turn (scale order is kept).
    stash: Vec<Vec<T>>,
}

/// The smallest even `2^a·3^b·5^c` ≥ `n`.
pub fn fast_fft_len(n: usize) -> usize {
    let n = n.max(2);
    let mut best = usize::MAX;
    let mut p5 = 1usize;
    while p5 < best {
        let mut p35 = p5;
        while p35 < best {
            let mut v = p35 * 2;
            while v < n {
                v *= 2;
            }
            best = best.min(v);
            p35 *= 3;
        }
        p5 *= 5;
    }
    best
}

/// The least FFT length for which circular convolution of a length-`n` signal with `fir`
/// is linear on samples 0..n (module docs).
fn min_fft_len(n: usize, fir: &Fir) -> usize {
    n + fir.centre.max(fir.taps.len() - 1 - fir.centre)
}

/// Exponents (a, b, c) of p = 2^a 3^b 5^c, or None when p has another prime factor.
fn smooth_exponents(p: usize) -> Option<(u32, u32, u32)> {
    let mut r = p;
    let mut e = [0u32; 3];
    for (k, f) in [2usize, 3, 5].into_iter().enumerate() {
        while r > 1 && r.is_multiple_of(f) {
            r /= f;
            e[k] += 1;
        }
    }
    (r == 1).then_some((e[0], e[1], e[2]))
}

/// Cost of a complex FFT of length p plus its product and copy (cost-model units, module
/// docs). rustfft's AVX kernels run radix-3 and radix-5 passes slower than radix-2 ones:
/// measured per `P log₂ P` on the development machine, 4096 → 0.107 ns, 4608 = 2⁹·3² →
/// 0.117, 4320 = 2⁵·3³·5 → 0.124, 4374 = 2·3⁷ → 0.135, 4500 = 2²·3²·5³ → 0.142,
/// 16875 = 3³·5⁴ → 0.170; the weight 1 + 0.05·b + 0.1·c follows these within about 10 %.
fn fft_cost(p: usize) -> f64 {
    let (_, b, c) = smooth_exponents(p).unwrap_or((0, 0, 0));
    let weight = 1.0 + 0.05 * b as f64 + 0.1 * c as f64;
    let p = p as f64;
    FFT_COST * weight * p * p.log2() + MUL_COST * p
}

/// The even 5-smooth length ≥ `n` (and ≤ 2·[`fast_fft_len`]) of least `fft_cost`; ties go
/// to the shorter.
pub fn fft_len_for(n: usize) -> usize {
    let first = fast_fft_len(n);
    (first..=2 * first)
        .step_by(2)
        .filter(|&p| smooth_exponents(p).is_some())
        .fold(first, |best, p| {
            if fft_cost(p) < fft_cost(best) {
                p
            } else {
                best
            }
        })
}

impl<T: Real> Engine<T> {
    fn new(plan: &CwtPlan, force: Option<ForceMethod>) -> Self {
        let n = plan.len();
        let filters = plan.filters();
        let sizes: Vec<usize> = filters
            .iter()
            .map(|f| fft_len_for(min_fft_len(n, f)))
            .collect();
        // A scale's share of an FFT pair is half a complex transform of its size.
        let use_fft: Vec<bool> = filters
            .iter()
            .zip(&sizes)
            .map(|(f, &p)| match force {
                Some(ForceMethod::Direct) => false,
                Some(ForceMethod::Fft) => true,
                None => 0.5 * fft_cost(p) < (f.taps.len() * n) as f64,
            })
            .collect();
        let mut planner = FftPlanner::<T>::new();
        let mut planner64 = FftPlanner::<f64>::new();
        let mut groups: Vec<FftGroup<T>> = Vec::new();
        let mut group_of = vec![usize::MAX; filters.len()];
        for s in (0..filters.len()).filter(|&s| use_fft[s]) {
            let p = sizes[s];
            group_of[s] = match groups.iter().position(|g| g.size == p) {
                Some(g) => g,
                None => {
                    groups.push(FftGroup {
                        size: p,
                        forward: planner.plan_fft_forward(p),
                        inverse: planner.plan_fft_inverse(p),
                    });
                    groups.len() - 1
                }
            };
        }
        // Pair the FFT scales of each group in scale order.
        let mut partner: Vec<Option<usize>> = vec![None; filters.len()];
        let mut is_second = vec![false; filters.len()];
        let mut open: Vec<Option<usize>> = vec![None; groups.len()];
        for s in (0..filters.len()).filter(|&s| use_fft[s]) {
            let g = group_of[s];
            match open[g].take() {
                Some(first) => {
                    partner[first] = Some(s);
                    is_second[s] = true;
                }
                None => open[g] = Some(s),
            }
        }
        let mut pad = 0;
        let kernels = (0..filters.len())
            .map(|s| {
                let fir = &filters[s];
                if !use_fft[s] {
                    pad = pad.max(fir.centre.max(fir.taps.len() - 1 - fir.centre));
                    Kernel::Direct {
                        taps: fir.taps.iter().map(|&t| T::round_from(t)).collect(),
                        centre: fir.centre,
                    }
                } else if is_second[s] {
                    Kernel::FftSecond
                } else {
                    let g = group_of[s];
                    let second = partner[s];
                    let spectrum = pair_spectrum(
                        fir,
                        second.map(|t| &filters[t]),
                        groups[g].size,
                        &mut planner64,
                    )
                    .into_iter()
                    .map(|c| Complex::new(T::round_from(c.re), T::round_from(c.im)))
                    .collect();
                    Kernel::FftPair {
                        group: g,
                        spectrum,
                        second,
                    }
                }
            })
            .collect();
        let fft_scratch_len = groups
            .iter()
            .map(|g| {
                g.forward
                    .get_inplace_scratch_len()
                    .max(g.inverse.get_inplace_scratch_len())
            })
            .max()
            .unwrap_or(0);
        Self {
            len: n,
            kernels,
            groups,
            pad,
            fft_scratch_len,
            pool: Mutex::new(Vec::new()),
        }
    }

    fn methods(&self) -> Vec<Method> {
        let mut out: Vec<Method> = vec![Method::Direct; self.kernels.len()];
        for (s, k) in self.kernels.iter().enumerate() {
            if let Kernel::FftPair { group, second, .. } = k {
                out[s] = Method::Fft(self.groups[*group].size);
                if let Some(t) = second {
                    out[*t] = out[s];
                }
            }
        }
        out
    }

    /// A scratch from the pool (or a new one) with its row sized for `window_len`; it goes
    /// back to the pool when the guard drops. Every buffer is overwritten before it is read,
    /// so reuse cannot change results.
    fn take_scratch(&self, window_len: usize) -> ScratchGuard<'_, T> {
        let pooled = self.pool.lock().unwrap_or_else(|p| p.into_inner()).pop();
        let mut sc = pooled.unwrap_or_else(|| self.scratch(window_len));
        sc.row.resize(window_len, T::zero());
        ScratchGuard {
            engine: self,
            scratch: Some(sc),
        }
    }

    fn scratch(&self, window_len: usize) -> Scratch<T> {
        let max_p = self.groups.iter().map(|g| g.size).max().unwrap_or(0);
        Scratch {
            xpad: if self
                .kernels
                .iter()
                .any(|k| matches!(k, Kernel::Direct { .. }))
            {
                vec![T::zero(); self.len + 2 * self.pad]
            } else {
                Vec::new()
            },
            spectra: self
                .groups
                .iter()
                .map(|g| vec![Complex::default(); g.size])
                .collect(),
            work: vec![Complex::default(); max_p],
            fft_scratch: vec![Complex::default(); self.fft_scratch_len],
            row: vec![T::zero(); window_len],
            stash: vec![Vec::new(); self.kernels.len()],
        }
    }

    /// Computes every scale of one signal over `window`, calling `emit(s, row)` once per
    /// scale: in scale order when `ordered`, else as soon as a row is ready (the second
    /// scale of an FFT pair right after its first).
    fn signal(
        &self,
        x: &[f64],
        window: &Range<usize>,
        sc: &mut Scratch<T>,
        ordered: bool,
        mut emit: impl FnMut(usize, Row<'_, T>),
    ) {
        if !sc.xpad.is_empty() {
            for (d, &v) in sc.xpad[self.pad..self.pad + self.len].iter_mut().zip(x) {
                *d = T::round_from(v);
            }
        }
        for (g, group) in self.groups.iter().enumerate() {
            let buf = &mut sc.spectra[g];
            for (d, &v) in buf.iter_mut().zip(x) {
                *d = Complex::new(T::round_from(v), T::zero());
            }
            buf[self.len..].fill(Complex::default());
            group.forward.process_with_scratch(buf, &mut sc.fft_scratch);
        }
        for (s, kernel) in self.kernels.iter().enumerate() {
            match kernel {
                Kernel::Direct { taps, centre } => {
                    let start = self.pad + window.start - centre;
                    direct_row(taps, &sc.xpad[start..], &mut sc.row);
                    emit(s, Row::Plain(&sc.row));
                }
                Kernel::FftPair {
                    group,
                    spectrum,
                    second,
                } => {
                    let g = &self.groups[*group];
                    let work = &mut sc.work[..g.size];
                    T::multiply_simd(work, &sc.spectra[*group], spectrum);
                    g.inverse.process_with_scratch(work, &mut sc.fft_scratch);
                    let out = &work[window.clone()];
                    emit(s, Row::Re(out));
                    if let Some(t) = *second {
                        if ordered {
                            let stash = &mut sc.stash[t];
                            stash.clear();
                            stash.extend(out.iter().map(|c| c.im));
                        } else {
                            emit(t, Row::Im(out));
                        }
                    }
                }
                Kernel::FftSecond => {
                    if ordered {
                        emit(s, Row::Plain(&sc.stash[s]));
                    }
                }
            }
        }
    }

    fn transform<O: Out>(
        &self,
        signals: &[f64],
        layout: Layout,
        window: Range<usize>,
        out: &mut [O],
    ) {
        let w = window.len();
        let per_signal = self.kernels.len() * w;
        // Outputs beyond the last-level cache go to memory with non-temporal stores.
        let streaming = std::mem::size_of_val(out) > STREAMING_BYTES;
        let local = layout.local(&window);
        signals
            .par_chunks_exact(layout.stride)
            .zip(out.par_chunks_exact_mut(per_signal))
            .for_each_init(
                || self.take_scratch(w),
                |sc, (x, o)| {
                    self.signal(layout.read(x, self.len), &local, sc, false, |s, row| {
                        O::write(&mut o[s * w..(s + 1) * w], row, streaming)
                    })
                },
            );
    }

    fn peaks(
        &self,
        signals: &[f64],
        layout: Layout,
        window: Range<usize>,
        reference: Option<&[f64]>,
        weights: &[f64],
        out: &mut [Peak],
    ) {
        let w = window.len();
        let local = layout.local(&window);
        signals
            .par_chunks_exact(layout.stride)
            .zip(out.par_chunks_exact_mut(weights.len()))
            .for_each_init(
                || (self.take_scratch(w), vec![0.0; w]),
                |(sc, buf), (x, peaks)| {
                    peaks.fill(empty_peak());
                    self.signal(layout.read(x, self.len), &local, sc, true, |s, row| {
                        let r = reference.map(|r| &r[s * w..(s + 1) * w]);
                        match row {
                            Row::Plain(v) => fold_row(peaks, weights, r, v, s, window.start),
                            other => {
                                T::write_row_simd(buf, other, false);
                                fold_row(peaks, weights, r, buf, s, window.start);
                            }
                        }
                    })
                },
            );
    }
}

impl<T: Real> Engine<T> {
    /// The kernel of [`CwtBackend::combination_peaks`] (arguments checked by the caller).
    fn combination_peaks(
        &self,
        signals: &[f64],
        layout: Layout,
        window: Range<usize>,
        table: &Combinations,
        out: &mut [Peak],
    ) {
        let w = window.len();
        let (m, l) = (table.signals(), table.map_len());
        let local = layout.local(&window);
        signals
            .par_chunks_exact(m * layout.stride)
            .zip(out.par_chunks_exact_mut(table.rows()))
            .for_each_init(
                || {
                    (
                        self.take_scratch(w),
                        vec![0.0f64; m * l],
                        ReduceScratch::default(),
                    )
                },
                |(sc, maps, reduce), (x, peaks)| {
                    for (j, xj) in x.chunks_exact(layout.stride).enumerate() {
                        let map = &mut maps[j * l..(j + 1) * l];
                        self.signal(layout.read(xj, self.len), &local, sc, false, |s, row| {
                            T::write_row_simd(&mut map[s * w..(s + 1) * w], row, false)
                        });
                    }
                    reduce_maps(table, maps, w, window.start, reduce, peaks);
                },
            );
    }
}

/// `(H_a + i·H_b)/p` over all p bins, with `H` the spectrum of a FIR as a circular
/// convolution kernel of length p (`h[m] = taps[centre − m]` placed at `m mod p`).
fn pair_spectrum(
    a: &Fir,
    b: Option<&Fir>,
    p: usize,
    planner: &mut FftPlanner<f64>,
) -> Vec<Complex<f64>> {
    let mut h = vec![Complex::new(0.0, 0.0); p];
    let scale = 1.0 / p as f64;
    let mut place = |fir: &Fir, imag: bool| {
        for (j, &t) in fir.taps.iter().enumerate() {
            let m = (fir.centre as isize - j as isize).rem_euclid(p as isize) as usize;
            if imag {
                h[m].im += t * scale;
            } else {
                h[m].re += t * scale;
            }
        }
    };
    place(a, false);
    if let Some(b) = b {
        place(b, true);
    }
    planner.plan_fft_forward(p).process(&mut h);
    h
}

/// One scale's coefficients over the window, as the engine has them.
enum Row<'a, T> {
    Plain(&'a [T]),
    /// The real parts (first scale of an FFT pair).
    Re(&'a [Complex<T>]),
    /// The imaginary parts (second scale of an FFT pair).
    Im(&'a [Complex<T>]),
}

/// Widens a row to f64 into `dst`.
#[inline(always)]
fn write_row_plain<T: Real>(dst: &mut [f64], row: Row<'_, T>) {
    match row {
        Row::Plain(v) => dst.iter_mut().zip(v).for_each(|(d, &v)| *d = v.into()),
        Row::Re(v) => dst.iter_mut().zip(v).for_each(|(d, c)| *d = c.re.into()),
        Row::Im(v) => dst.iter_mut().zip(v).for_each(|(d, c)| *d = c.im.into()),
    }
}

/// `row[n] = Σ_j taps[j] · x[n + j]` for n in 0..row.len() (x long enough).
fn direct_row<T: Real>(taps: &[T], x: &[T], row: &mut [T]) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2 (checked just above).
            unsafe { direct_row_avx2(taps, x, row) };
            return;
        }
    }
    direct_row_plain(taps, x, row);
}

#[inline(always)]
fn direct_row_plain<T: Real>(taps: &[T], x: &[T], row: &mut [T]) {
    let w = row.len();
    row.fill(T::zero());
    for (j, &t) in taps.iter().enumerate() {
        let xs = &x[j..j + w];
        for (o, &v) in row.iter_mut().zip(xs) {
            *o = *o + t * v;
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn direct_row_avx2<T: Real>(taps: &[T], x: &[T], row: &mut [T]) {
    direct_row_plain(taps, x, row);
}

/// `out = a · b` elementwise (complex) for any `T`: AVX2 by the compiler's vectorisation
/// (the default of [`Real::multiply_simd`]).
fn multiply_auto<T: Real>(out: &mut [Complex<T>], a: &[Complex<T>], b: &[Complex<T>]) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2 (checked just above).
            unsafe { multiply_avx2(out, a, b) };
            return;
        }
    }
    multiply_plain(out, a, b);
}

#[inline(always)]
fn multiply_plain<T: Real>(out: &mut [Complex<T>], a: &[Complex<T>], b: &[Complex<T>]) {
    for ((o, &x), &y) in out.iter_mut().zip(a).zip(b) {
        *o = Complex::new(x.re * y.re - x.im * y.im, x.re * y.im + x.im * y.re);
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn multiply_avx2<T: Real>(out: &mut [Complex<T>], a: &[Complex<T>], b: &[Complex<T>]) {
    multiply_plain(out, a, b);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Seeded values in [−1, 1) with a spread of magnitudes (LCG; no `rand` needed).
    fn values(n: usize, seed: u64) -> Vec<f32> {
        let mut st = seed;
        (0..n)
            .map(|i| {
                st = st
                    .wrapping_mul(6_364_136_223_846_793_005)
                    .wrapping_add(1_442_695_040_888_963_407);
                let u = (st >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0;
                u * 10f32.powi((i % 7) as i32 - 3)
            })
            .collect()
    }

    #[test]
    fn f32_output_is_the_f64_output_rounded_to_f32() {
        // Both precisions, both discretisations, direct and FFT scales, a window, odd sizes.
        let scales = [1.0, 2.5, 10.0, 33.3, 97.0];
        let cpu = CpuCwt::new();
        for (n, b, window) in [
            (37usize, 3usize, 0..37),
            (1000, 2, 13..987),
            (4099, 1, 0..4099),
        ] {
            let x: Vec<f64> = values(n * b, 9).into_iter().map(f64::from).collect();
            for precision in [Precision::F32, Precision::F64] {
                for disc in [
                    Discretisation::Sampled,
                    Discretisation::Pywt { precision: 10 },
                ] {
                    let plan = CwtPlan::try_new(&scales, n, disc, precision).unwrap();
                    let len = b * scales.len() * window.len();
                    let mut wide = vec![f64::NAN; len];
                    let mut narrow = vec![f32::NAN; len];
                    cpu.transform(&plan, &x, window.clone(), &mut wide).unwrap();
                    cpu.transform_f32(&plan, &x, window.clone(), &mut narrow)
                        .unwrap();
                    for (i, (w, f)) in wide.iter().zip(&narrow).enumerate() {
                        assert_eq!(
                            (*w as f32).to_bits(),
                            f.to_bits(),
                            "n {n}, {precision:?}, {disc:?}, element {i}"
                        );
                    }
                    let mut short = vec![0.0f32; len - 1];
                    assert!(
                        cpu.transform_f32(&plan, &x, window.clone(), &mut short)
                            .is_err()
                    );
                }
            }
        }
    }

    #[test]
    fn simd_product_and_row_copies_equal_the_plain_loops_bit_for_bit() {
        // Lengths that do and do not fill whole 4-value steps, offsets that misalign.
        for (n, off) in [
            (0usize, 0usize),
            (3, 1),
            (4, 0),
            (37, 3),
            (4608, 0),
            (4097, 2),
        ] {
            let c = |seed| -> Vec<Complex<f32>> {
                values(2 * n, seed)
                    .chunks(2)
                    .map(|p| Complex::new(p[0], p[1]))
                    .collect()
            };
            let (a, b) = (c(1), c(2));
            let mut simd = vec![Complex::default(); n];
            let mut plain = vec![Complex::default(); n];
            f32::multiply_simd(&mut simd, &a, &b);
            multiply_plain(&mut plain, &a, &b);
            for (i, (x, y)) in simd.iter().zip(&plain).enumerate() {
                assert_eq!(
                    (x.re.to_bits(), x.im.to_bits()),
                    (y.re.to_bits(), y.im.to_bits()),
                    "n {n}, product {i}"
                );
            }
            let real = values(n, 3);
            for streaming in [false, true] {
                for k in 0..3 {
                    let row = || match k {
                        0 => Row::Plain(&real[..]),
                        1 => Row::Re(&a[..]),
                        _ => Row::Im(&a[..]),
                    };
                    let mut got = vec![f64::NAN; n + off];
                    let mut want = vec![f64::NAN; n];
                    f32::write_row_simd(&mut got[off..], row(), streaming);
                    write_row_plain(&mut want, row());
                    assert_eq!(&got[off..], &want[..], "n {n}, row kind {k}, {streaming}");
                }
            }
        }
    }

    fn is_fast(q: usize) -> bool {
        let mut r = q;
        for f in [2, 3, 5] {
            while r.is_multiple_of(f) {
                r /= f;
            }
        }
        r == 1 && q.is_multiple_of(2)
    }

    #[test]
    fn chosen_lengths_prefer_radix_2_and_3() {
        // 4496 (N = 4096 + 400, scale 50): 4608 = 2⁹·3² beats 4500 = 2²·3²·5³.
        assert_eq!(fft_len_for(4496), 4608);
        assert_eq!(fft_len_for(4096), 4096);
        for n in (100..20_000).step_by(37) {
            let p = fft_len_for(n);
            assert!(p >= n && is_fast(p), "n {n}: {p}");
        }
    }

    #[test]
    fn fast_lengths_are_smooth_even_and_minimal() {
        assert_eq!(fast_fft_len(4096), 4096);
        assert_eq!(fast_fft_len(4097), 4320);
        assert_eq!(fast_fft_len(4496), 4500);
        assert_eq!(fast_fft_len(7), 8);
        assert_eq!(fast_fft_len(1), 2);
        for n in 1..2000 {
            let p = fast_fft_len(n);
            assert!(p >= n && is_fast(p), "n {n}: {p}");
            assert!((n.max(2)..p).all(|q| !is_fast(q)), "n {n}: {p} not minimal");
        }
    }
}
