//! The Mexican-hat continuous wavelet transform (CWT): definitions, the one CPU/GPU seam,
//! and the CPU backend. `shared/CWT_CONVENTIONS.md` (copied into this module's docs where it
//! matters) fixes every definition; no wgpu here (that is `src/gpu/`, and choosing between
//! the two backends is `crate::backend`, above both).
//!
//! Concepts, each in one place:
//! - [`scales`]: scale specifications (range, list, log-spaced, band in Hz) and the
//!   pseudo-frequency F = F_c / (s·Δ), F_c = 0.25.
//! - [`Discretisation`]: `sampled` (the wavelet sampled at the signal's samples) or `pywt`
//!   (PyWavelets / MATLAB-classic, with `precision`).
//! - [`CwtPlan`]: scales × signal length × discretisation × precision, with the filter bank
//!   ([`Fir`] per scale) built once in f64. Every backend evaluates the same FIR form
//!   `W[s][n] = Σ_j taps_s[j] · x[n + j − centre_s]` (x = 0 outside the signal).
//! - [`CwtBackend`]: the seam. Host slices in, host slices out; batched over signals;
//!   a sample window; fused peak reductions ([`Peak`]). Its public methods check every
//!   argument ([`CwtPlan::check_transform`], [`CwtPlan::check_peaks`]) and then call the
//!   backend's `*_unchecked` kernel, so a backend implements kernels only.
//! - [`combine`]: **the fused combination reduction** ([`CwtBackend::combination_peaks`]):
//!   batches of realisations × M unit-noise signals against a resident table of reference
//!   maps and weights ([`Combinations`]), one peak per realisation × row, no map read back;
//!   the whole Monte Carlo reduction of a study in one call.
pub mod combine;
pub mod cpu;
pub mod direct;
pub mod mexican_hat;
pub mod peak;
pub mod scales;

use std::ops::Range;

pub use combine::Combinations;
pub use cpu::CpuCwt;
pub use direct::DirectCwt;
pub use scales::{ScaleSpec, pseudo_frequency_hz};

/// The Mexican-hat centre frequency used for pseudo-frequencies (MATLAB `centfrq('mexh')`,
/// PyWavelets `scale2frequency`): 0.25. The true spectral peak is √2/(2π) ≈ 0.2251.
pub const CENTRE_FREQUENCY: f64 = 0.25;

/// The precisions P of the `pywt` discretisation (2^P points of the integrated wavelet)
/// accepted everywhere (study files, `driveby cwt --precision`, [`CwtPlan::try_new`]): below
/// 2^4 points the integrated wavelet has too few samples to resample at any useful scale,
/// above 2^20 it costs 8 MiB per plan for no visible change (PyWavelets' own default is 10).
pub const PYWT_PRECISION: std::ops::RangeInclusive<u32> = 4..=20;

/// How the continuous wavelet is turned into a discrete filter (CWT_CONVENTIONS.md).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Discretisation {
    /// ψ sampled at the signal's own samples, centred, support |k| ≤ ⌈8a⌉.
    Sampled,
    /// PyWavelets' `pywt.cwt(x, scales, 'mexh')` with the integrated wavelet on 2^precision
    /// points (precision 10 = MATLAB classic `cwt`).
    Pywt { precision: u32 },
}

impl Discretisation {
    /// The name written to output metadata: `sampled` or `pywt`.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Sampled => "sampled",
            Self::Pywt { .. } => "pywt",
        }
    }
}

/// Arithmetic precision of a transform. GPUs run `F32` only.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Precision {
    F32,
    F64,
}

impl Precision {
    /// The name written to output metadata and logs: `f32` or `f64`.
    pub fn name(&self) -> &'static str {
        match self {
            Self::F32 => "f32",
            Self::F64 => "f64",
        }
    }

    /// Bits of the floating-point type: 32 or 64.
    pub fn bits(&self) -> u32 {
        match self {
            Self::F32 => 32,
            Self::F64 => 64,
        }
    }
}

/// One scale's filter in correlation form: `W[n] = Σ_j taps[j] · x[n + j − centre]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Fir {
    /// Filter taps (f64; backends in f32 round them once).
    pub taps: Vec<f64>,
    /// Index of the tap aligned with output sample n.
    pub centre: usize,
}

/// The peak of |coefficient| over a window, and where it lies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Peak {
    /// max |value| over the scales and the window.
    pub value: f64,
    /// Index into the plan's scales of the argmax.
    pub scale_index: usize,
    /// Sample index (into the whole signal, not the window) of the argmax.
    pub sample: usize,
}

/// A failure of a transform.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CwtError {
    #[error("scale {index} must be a positive finite number, got {value}")]
    InvalidScale { index: usize, value: f64 },
    #[error("no scales given")]
    NoScales,
    #[error("signal is empty")]
    EmptySignal,
    #[error("signal {signal}, sample {sample}: value is not finite ({value})")]
    NonFinite {
        signal: usize,
        sample: usize,
        value: f64,
    },
    #[error("{what}: expected length {expected}, got {got}")]
    LengthMismatch {
        what: &'static str,
        expected: usize,
        got: usize,
    },
    #[error("window {start}..{end} is empty or outside the signal of {len} samples")]
    InvalidWindow {
        start: usize,
        end: usize,
        len: usize,
    },
    #[error("invalid scale specification: {0}")]
    InvalidScaleSpec(String),
    #[error(
        "precision {0} must be in {lo}..={hi}",
        lo = PYWT_PRECISION.start(),
        hi = PYWT_PRECISION.end()
    )]
    InvalidPrecision(u32),
    #[error(
        "scale {scale} is too small for the pywt discretisation at precision {precision} \
         (fewer than two filter taps; PyWavelets rejects it too)"
    )]
    ScaleTooSmall { scale: f64, precision: u32 },
    #[error("not supported by the {backend} backend: {what}")]
    Unsupported { backend: &'static str, what: String },
    #[error("no GPU adapter: {0}")]
    NoAdapter(String),
    #[error("GPU failure: {0}")]
    Gpu(String),
}

/// The transform to run: scales, signal length, discretisation and precision, plus the
/// filter bank built once from them.
#[derive(Debug, Clone, PartialEq)]
pub struct CwtPlan {
    scales: Vec<f64>,
    len: usize,
    discretisation: Discretisation,
    precision: Precision,
    filters: Vec<Fir>,
}

impl CwtPlan {
    /// Scales in samples (any positive reals), signals of `len` samples.
    ///
    /// # Errors
    /// A non-positive or non-finite scale, no scale, `len == 0`, a precision outside
    /// [`PYWT_PRECISION`],
    /// a `pywt` scale too small to have two filter taps.
    pub fn try_new(
        scales: &[f64],
        len: usize,
        discretisation: Discretisation,
        precision: Precision,
    ) -> Result<Self, CwtError> {
        if scales.is_empty() {
            return Err(CwtError::NoScales);
        }
        if let Some((index, &value)) = scales
            .iter()
            .enumerate()
            .find(|(_, s)| !(s.is_finite() && **s > 0.0))
        {
            return Err(CwtError::InvalidScale { index, value });
        }
        if len == 0 {
            return Err(CwtError::EmptySignal);
        }
        if let Discretisation::Pywt { precision } = discretisation
            && !PYWT_PRECISION.contains(&precision)
        {
            return Err(CwtError::InvalidPrecision(precision));
        }
        let filters = match discretisation {
            Discretisation::Sampled => scales
                .iter()
                .map(|&a| mexican_hat::sampled_filter(a))
                .collect(),
            Discretisation::Pywt { precision } => {
                let (integral, step) = mexican_hat::pywt_integrated_wavelet(precision);
                scales
                    .iter()
                    .map(|&a| mexican_hat::pywt_filter_from(a, precision, &integral, step))
                    .collect::<Result<Vec<_>, _>>()?
            }
        };
        Ok(Self {
            scales: scales.to_vec(),
            len,
            discretisation,
            precision,
            filters,
        })
    }

    pub fn scales(&self) -> &[f64] {
        &self.scales
    }
    /// Signal length N, samples.
    pub fn len(&self) -> usize {
        self.len
    }
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    pub fn discretisation(&self) -> Discretisation {
        self.discretisation
    }
    pub fn precision(&self) -> Precision {
        self.precision
    }
    /// One filter per scale, in the order of [`Self::scales`].
    pub fn filters(&self) -> &[Fir] {
        &self.filters
    }

    /// The samples that the coefficients of `window` read, `W[s][n] = Σ_j taps_s[j] ·
    /// x[n + j − centre_s]` for n in the window and every scale: from `window.start − max_s
    /// centre_s` to `window.end − 1 + max_s (len_s − 1 − centre_s)`, clipped to the signal.
    /// No coefficient of the window depends on a sample outside it: transforming only the
    /// reach (zero-padded as the whole signal is) gives the window's coefficients exactly
    /// (up to the rounding of a different FFT length).
    pub fn reach(&self, window: &Range<usize>) -> Range<usize> {
        let (before, after) = self.filters.iter().fold((0, 0), |(b, a), f| {
            (b.max(f.centre), a.max(f.taps.len() - 1 - f.centre))
        });
        window.start.saturating_sub(before)..(window.end + after).min(self.len)
    }

    /// The same scales and filters for signals of `len` samples (`len > 0`).
    pub(crate) fn with_len(&self, len: usize) -> Self {
        assert!(len > 0, "a plan needs signals of at least one sample");
        Self {
            len,
            ..self.clone()
        }
    }

    /// Checks a batch of signals (B × N, row-major) and a window; returns B.
    ///
    /// # Errors
    /// A length that is not a multiple of N, an empty batch, a non-finite sample, a window
    /// that is empty or reaches past N.
    pub fn check_batch(&self, signals: &[f64], window: &Range<usize>) -> Result<usize, CwtError> {
        if signals.is_empty() {
            return Err(CwtError::EmptySignal);
        }
        if !signals.len().is_multiple_of(self.len) {
            return Err(CwtError::LengthMismatch {
                what: "signal batch (a multiple of the plan's length)",
                expected: self.len * (signals.len() / self.len + 1),
                got: signals.len(),
            });
        }
        if window.start >= window.end || window.end > self.len {
            return Err(CwtError::InvalidWindow {
                start: window.start,
                end: window.end,
                len: self.len,
            });
        }
        if let Some(i) = signals.iter().position(|v| !v.is_finite()) {
            return Err(CwtError::NonFinite {
                signal: i / self.len,
                sample: i % self.len,
                value: signals[i],
            });
        }
        Ok(signals.len() / self.len)
    }

    /// Checks the arguments of [`CwtBackend::transform`]: the batch and window as
    /// [`Self::check_batch`], and an output of `out_len` = B × S × W values; returns B.
    ///
    /// # Errors
    /// As [`Self::check_batch`], plus [`CwtError::LengthMismatch`] for the output.
    pub fn check_transform(
        &self,
        signals: &[f64],
        window: &Range<usize>,
        out_len: usize,
    ) -> Result<usize, CwtError> {
        let b = self.check_batch(signals, window)?;
        let expected = b * self.scales.len() * window.len();
        if out_len != expected {
            return Err(CwtError::LengthMismatch {
                what: "transform output (signals × scales × window)",
                expected,
                got: out_len,
            });
        }
        Ok(b)
    }

    /// Checks the arguments of [`CwtBackend::peaks`]; returns the batch size B.
    ///
    /// # Errors
    /// As [`Self::check_batch`], plus no weight, a non-finite weight, a reference that is
    /// not S × W or holds a non-finite value, an output of `out_len` ≠ B × K.
    pub fn check_peaks(
        &self,
        signals: &[f64],
        window: &Range<usize>,
        reference: Option<&[f64]>,
        weights: &[f64],
        out_len: usize,
    ) -> Result<usize, CwtError> {
        let b = self.check_batch(signals, window)?;
        if weights.is_empty() {
            return Err(CwtError::LengthMismatch {
                what: "peak weights (at least one)",
                expected: 1,
                got: 0,
            });
        }
        if let Some(k) = weights.iter().position(|w| !w.is_finite()) {
            return Err(CwtError::NonFinite {
                signal: 0,
                sample: k,
                value: weights[k],
            });
        }
        let map_len = self.scales.len() * window.len();
        if let Some(r) = reference {
            if r.len() != map_len {
                return Err(CwtError::LengthMismatch {
                    what: "reference map (scales × window)",
                    expected: map_len,
                    got: r.len(),
                });
            }
            if let Some(i) = r.iter().position(|v| !v.is_finite()) {
                return Err(CwtError::NonFinite {
                    signal: 0,
                    sample: i,
                    value: r[i],
                });
            }
        }
        if out_len != b * weights.len() {
            return Err(CwtError::LengthMismatch {
                what: "peaks output (signals × weights)",
                expected: b * weights.len(),
                got: out_len,
            });
        }
        Ok(b)
    }

    /// Checks the arguments of [`CwtBackend::combination_peaks`]; returns the number of
    /// realisations B.
    ///
    /// # Errors
    /// As [`Self::check_batch`], plus signals that are not B × M, a table whose maps are not
    /// S × W, an output of `out_len` ≠ B × K.
    pub fn check_combinations(
        &self,
        signals: &[f64],
        window: &Range<usize>,
        table: &Combinations,
        out_len: usize,
    ) -> Result<usize, CwtError> {
        let count = self.check_batch(signals, window)?;
        let m = table.signals();
        if !count.is_multiple_of(m) {
            return Err(CwtError::LengthMismatch {
                what: "signals (realisations × signals per realisation)",
                expected: (count / m + 1) * m,
                got: count,
            });
        }
        let map_len = self.scales.len() * window.len();
        if table.map_len() != map_len {
            return Err(CwtError::LengthMismatch {
                what: "combination maps (scales × window)",
                expected: map_len,
                got: table.map_len(),
            });
        }
        let b = count / m;
        if out_len != b * table.rows() {
            return Err(CwtError::LengthMismatch {
                what: "combination peaks output (realisations × rows)",
                expected: b * table.rows(),
                got: out_len,
            });
        }
        Ok(b)
    }
}

/// The CPU/GPU seam. Host slices in, host slices out; device buffers never leave `gpu/`.
///
/// Batches are row-major: `signals` is B × N (N = `plan.len()`); transforms are written
/// B × S × W (S scales, W = window length); peaks B × K.
///
/// **Checked entry points, unchecked kernels.** Callers use [`Self::transform`],
/// [`Self::transform_f32`] and [`Self::peaks`]: provided methods that check every argument
/// (the precision against [`Self::supports`], then [`CwtPlan::check_transform`] /
/// [`CwtPlan::check_peaks`]) and only then call the backend's kernel. A backend implements
/// the `*_unchecked` kernels and never repeats the checks, so no backend can forget one.
pub trait CwtBackend: Send + Sync {
    /// `cpu` or `gpu`.
    fn name(&self) -> &'static str;

    /// What runs the transform, for logs and metadata (e.g. `cpu (rayon, 2 threads)` or
    /// `gpu: NVIDIA H100 (Vulkan, DiscreteGpu)`).
    fn description(&self) -> String;

    /// The precision this backend computes in: what a caller with no preference of its own
    /// builds its [`CwtPlan`] with (the GPU f32, the CPU backends f64).
    fn precision(&self) -> Precision;

    /// The device time this backend has spent inside its kernels so far, where it measures
    /// it (the GPU backend, with timestamp queries around every compute pass); `None`
    /// otherwise (the default). A study reports the difference over its run.
    fn device_time(&self) -> Option<std::time::Duration> {
        None
    }

    /// Realisations this backend would like per call of its fused reductions: a GPU keeps
    /// its device busy only with large batches, so the study engine hands it several of its
    /// chunks' realisations at once where they are all to be computed
    /// (`study::run::monte_carlo`, "Batches"). Results never depend on it (every backend's
    /// peaks are batch-independent). The default: 1, no preference.
    fn preferred_batch(&self) -> usize {
        1
    }

    /// Whether this backend's calls run on another device while the calling thread waits
    /// for it (a GPU): the study engine then does the host's own work of a batch (the
    /// scan's statistics) at the same time (`study::run::monte_carlo`, "Beside the
    /// device"). The default: false (the CPU backend's calls take the host's cores).
    fn offloads(&self) -> bool {
        false
    }

    /// Whether plans of `precision` run here (the default: every precision).
    fn supports(&self, precision: Precision) -> bool {
        let _ = precision;
        true
    }

    /// Transforms each signal and writes the coefficients of the samples in `window`.
    ///
    /// # Errors
    /// Bad lengths or window, non-finite input, an unsupported precision, a device failure.
    fn transform(
        &self,
        plan: &CwtPlan,
        signals: &[f64],
        window: Range<usize>,
        out: &mut [f64],
    ) -> Result<(), CwtError> {
        check_supported(self, plan)?;
        plan.check_transform(signals, &window, out.len())?;
        self.transform_unchecked(plan, signals, window, out)
    }

    /// [`Self::transform`] into f32 output: half the memory and bandwidth of f64, for maps
    /// that need no more than single precision.
    ///
    /// # Errors
    /// As [`Self::transform`].
    fn transform_f32(
        &self,
        plan: &CwtPlan,
        signals: &[f64],
        window: Range<usize>,
        out: &mut [f32],
    ) -> Result<(), CwtError> {
        check_supported(self, plan)?;
        plan.check_transform(signals, &window, out.len())?;
        self.transform_f32_unchecked(plan, signals, window, out)
    }

    /// Fused reduction: for each signal b and weight k, the peak over the scales and
    /// `window` of `|reference + weights[k] · W(signal_b)|` (reference S × W, zero if `None`).
    /// Ties go to the first element in (scale, sample) row-major order. Whole maps are never
    /// read back.
    ///
    /// # Errors
    /// As [`Self::transform`], plus a reference of the wrong length or no weight.
    fn peaks(
        &self,
        plan: &CwtPlan,
        signals: &[f64],
        window: Range<usize>,
        reference: Option<&[f64]>,
        weights: &[f64],
        out: &mut [Peak],
    ) -> Result<(), CwtError> {
        check_supported(self, plan)?;
        plan.check_peaks(signals, &window, reference, weights, out.len())?;
        self.peaks_unchecked(plan, signals, window, reference, weights, out)
    }

    /// The fused combination reduction ([`combine`]): `signals` holds B realisations × M
    /// unit-noise signals × N samples; for each realisation b and row k of `table`, `out[b ·
    /// K + k]` is the peak over the scales and `window` of |R_ref(k) + Σ_m w_{k,m} ·
    /// W(x_{b,m})|, summed in that order in f64, ties to the first element in (scale, sample)
    /// order. No map is read back; the table's references stay resident between calls.
    ///
    /// # Errors
    /// As [`Self::transform`], plus a table that does not fit the plan and window, an output
    /// that is not B × K.
    fn combination_peaks(
        &self,
        plan: &CwtPlan,
        signals: &[f64],
        window: Range<usize>,
        table: &Combinations,
        out: &mut [Peak],
    ) -> Result<(), CwtError> {
        check_supported(self, plan)?;
        plan.check_combinations(signals, &window, table, out.len())?;
        self.combination_peaks_unchecked(plan, signals, window, table, out)
    }

    /// The kernel of [`Self::combination_peaks`], called only after its checks passed. The
    /// default is the plain definition, [`combine::transform_then_reduce`] (maps through
    /// [`Self::transform`], then every element); backends override it with a fused kernel.
    ///
    /// # Errors
    /// A device failure.
    ///
    /// # Panics
    /// May panic on arguments that [`Self::combination_peaks`] would have rejected.
    fn combination_peaks_unchecked(
        &self,
        plan: &CwtPlan,
        signals: &[f64],
        window: Range<usize>,
        table: &Combinations,
        out: &mut [Peak],
    ) -> Result<(), CwtError> {
        combine::transform_then_reduce(self, plan, signals, window, table, out)
    }

    /// The kernel of [`Self::transform`], called only after its checks passed (call
    /// [`Self::transform`] instead).
    ///
    /// # Errors
    /// A device failure.
    ///
    /// # Panics
    /// May panic on arguments that [`Self::transform`] would have rejected.
    fn transform_unchecked(
        &self,
        plan: &CwtPlan,
        signals: &[f64],
        window: Range<usize>,
        out: &mut [f64],
    ) -> Result<(), CwtError>;

    /// The kernel of [`Self::transform_f32`], called only after its checks passed. The
    /// default transforms into f64 and narrows; the CPU backend writes f32 directly (a copy
    /// for a `Precision::F32` plan), the GPU its f32 coefficients as read back.
    ///
    /// # Errors
    /// As [`Self::transform_unchecked`].
    ///
    /// # Panics
    /// As [`Self::transform_unchecked`].
    fn transform_f32_unchecked(
        &self,
        plan: &CwtPlan,
        signals: &[f64],
        window: Range<usize>,
        out: &mut [f32],
    ) -> Result<(), CwtError> {
        let mut wide = vec![0.0; out.len()];
        self.transform_unchecked(plan, signals, window, &mut wide)?;
        for (o, w) in out.iter_mut().zip(&wide) {
            *o = *w as f32;
        }
        Ok(())
    }

    /// The kernel of [`Self::peaks`], called only after its checks passed (call
    /// [`Self::peaks`] instead).
    ///
    /// # Errors
    /// A device failure.
    ///
    /// # Panics
    /// May panic on arguments that [`Self::peaks`] would have rejected.
    fn peaks_unchecked(
        &self,
        plan: &CwtPlan,
        signals: &[f64],
        window: Range<usize>,
        reference: Option<&[f64]>,
        weights: &[f64],
        out: &mut [Peak],
    ) -> Result<(), CwtError>;
}

/// [`CwtError::Unsupported`] unless `backend` runs plans of `plan`'s precision.
fn check_supported<B: CwtBackend + ?Sized>(backend: &B, plan: &CwtPlan) -> Result<(), CwtError> {
    if backend.supports(plan.precision()) {
        return Ok(());
    }
    Err(CwtError::Unsupported {
        backend: backend.name(),
        what: format!(
            "{} precision (the {} backend computes in {})",
            plan.precision().name(),
            backend.name(),
            backend.precision().name()
        ),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A backend whose kernels must never run: it implements only what a backend implements
    /// (the `*_unchecked` kernels), so the checks below are the seam's alone.
    struct KernelsOnly;

    impl CwtBackend for KernelsOnly {
        fn name(&self) -> &'static str {
            "kernels-only"
        }
        fn description(&self) -> String {
            "test".into()
        }
        fn precision(&self) -> Precision {
            Precision::F32
        }
        fn supports(&self, precision: Precision) -> bool {
            precision == Precision::F32
        }
        fn transform_unchecked(
            &self,
            _: &CwtPlan,
            _: &[f64],
            _: Range<usize>,
            _: &mut [f64],
        ) -> Result<(), CwtError> {
            panic!("transform kernel called with arguments the seam should have rejected")
        }
        fn peaks_unchecked(
            &self,
            _: &CwtPlan,
            _: &[f64],
            _: Range<usize>,
            _: Option<&[f64]>,
            _: &[f64],
            _: &mut [Peak],
        ) -> Result<(), CwtError> {
            panic!("peaks kernel called with arguments the seam should have rejected")
        }
    }

    #[test]
    fn r8_every_public_method_checks_before_the_kernel_runs() {
        let b: &dyn CwtBackend = &KernelsOnly;
        let p = CwtPlan::try_new(&[4.0, 5.0], 16, Discretisation::Sampled, Precision::F32)
            .expect("plan");
        let x = [0.5; 16];
        let peak = Peak {
            value: 0.0,
            scale_index: 0,
            sample: 0,
        };
        // Output one short, a window past the signal, a NaN sample.
        let mut out = vec![0.0; 2 * 16 - 1];
        let mut out32 = vec![0.0f32; 2 * 16 - 1];
        assert!(matches!(
            b.transform(&p, &x, 0..16, &mut out),
            Err(CwtError::LengthMismatch { got: 31, .. })
        ));
        assert!(matches!(
            b.transform_f32(&p, &x, 0..16, &mut out32),
            Err(CwtError::LengthMismatch { got: 31, .. })
        ));
        let mut out = vec![0.0; 2 * 17];
        assert!(matches!(
            b.transform(&p, &x, 0..17, &mut out),
            Err(CwtError::InvalidWindow { .. })
        ));
        let mut nan = x;
        nan[3] = f64::NAN;
        let mut peaks = [peak];
        assert!(matches!(
            b.peaks(&p, &nan, 0..16, None, &[1.0], &mut peaks),
            Err(CwtError::NonFinite { sample: 3, .. })
        ));
        assert!(matches!(
            b.peaks(&p, &x, 0..16, Some(&[0.0; 3]), &[1.0], &mut peaks),
            Err(CwtError::LengthMismatch { got: 3, .. })
        ));
        assert!(matches!(
            b.peaks(&p, &x, 0..16, None, &[], &mut []),
            Err(CwtError::LengthMismatch { got: 0, .. })
        ));
        // An unsupported precision, named with the backend's own.
        let p64 =
            CwtPlan::try_new(&[4.0], 16, Discretisation::Sampled, Precision::F64).expect("plan");
        let mut out = vec![0.0; 16];
        let err = b.transform(&p64, &x, 0..16, &mut out).unwrap_err();
        assert_eq!(
            err.to_string(),
            "not supported by the kernels-only backend: f64 precision (the kernels-only \
             backend computes in f32)"
        );
    }
}
