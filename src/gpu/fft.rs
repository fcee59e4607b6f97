//! The CWT by FFT on the device (`shaders/cwt_fft.wgsl`): the host's half — the FFT size
//! of a plan, the cost model that picks it over the direct kernel, and the f64 spectra
//! (the filters', the twiddles and each realisation's signals) rounded once to f32.
//!
//! **Why the sizes are what they are.** For a window of the reach (`CwtPlan::reach`) of
//! length R and filters of at most L taps, every index a window coefficient reads lies in
//! −(L − 1) … R + L − 2, so a circular convolution of size P ≥ R + L − 1 equals the linear
//! one on the window ([`size_for`]). One complex FFT serves two real signals of a
//! realisation (z = a + i·b; the filters are real).
//!
//! **The cost model** ([`prefers_fft`]): the direct kernel does M·W·Σ_s L_s multiply–adds
//! per realisation (M signals, W window samples, L_s taps of scale s); the FFT does
//! ⌈M/2⌉·S inverse FFTs of (P/2)·log₂P butterflies, about five multiply–adds each, and
//! writes and reads its maps. Its stages run from workgroup memory with a barrier each,
//! where the direct kernel's inner loop is register-blocked (25 multiply–adds per ten
//! workgroup-memory loads), so the FFT is taken only when it needs fewer than a
//! [`FFT_PENALTY`]-th of the direct kernel's operations. On lavapipe, at the shape of
//! `benches/cwt.rs`'s combination group (P = 4096, 3.7 times fewer operations), the FFT
//! takes 0.89× the direct kernel's in-kernel time (BENCHMARKS.md, "The FFT transform on the
//! device"), so the penalty is set just below: 3. On hardware it is unmeasured
//! (`benches/gpu_device_check.sh` runs both).

use std::sync::Arc;

use bytemuck::{Pod, Zeroable};
use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};

use super::shaders::FFT_LOG2_SIZES;
use crate::wavelet::Fir;

/// The uniform `FftParams` of `shaders/cwt_fft.wgsl`, field for field.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Pod, Zeroable)]
pub struct FftParams {
    pub size: u32,
    pub window_start: u32,
    pub window_len: u32,
    pub scale_count: u32,
    pub signals: u32,
    pub realisations: u32,
    pub unused0: u32,
    pub unused1: u32,
}

/// `(name in the WGSL, binding)` of every resource of `cwt_fft.wgsl` (group 0); checked
/// against the shader by naga.
pub const FFT_BINDINGS: &[(&str, u32)] = &[
    ("fft", binding::PARAMS),
    ("spectra", binding::SPECTRA),
    ("wavelets", binding::WAVELETS),
    ("twiddles", binding::TWIDDLES),
    ("maps", binding::MAPS),
];

/// Binding numbers of `cwt_fft.wgsl`.
pub mod binding {
    pub const PARAMS: u32 = 0;
    pub const SPECTRA: u32 = 1;
    pub const WAVELETS: u32 = 2;
    pub const TWIDDLES: u32 = 3;
    pub const MAPS: u32 = 4;
}

/// Threads per FFT workgroup (the WGSL's `FFT_THREADS` override, clamped by the host).
pub const FFT_THREADS: u32 = 256;

/// How many times fewer operations than the direct kernel the FFT must need to be taken
/// (module docs).
pub const FFT_PENALTY: f64 = 3.0;

/// Which transform forms the fused reduction's maps on the device.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DeviceTransform {
    /// The cost model's choice ([`prefers_fft`]), the direct kernel where the FFT does not
    /// fit the adapter's workgroup memory.
    #[default]
    Auto,
    /// Always the direct kernel (`combine_partial`).
    Direct,
    /// The FFT wherever it fits the adapter (else the direct kernel).
    Fft,
}

/// log₂ P of the FFT for a reach of `len` samples and `filters` ([`FFT_LOG2_SIZES`]), or
/// `None` when P = 2^⌈log₂(len + L − 1)⌉ is outside them or its workgroup array
/// (8·P bytes) exceeds `workgroup_bytes`.
pub fn size_for(len: usize, filters: &[Fir], workgroup_bytes: u32) -> Option<u32> {
    let longest = filters.iter().map(|f| f.taps.len()).max()?;
    let p = (len + longest - 1).next_power_of_two();
    let log2 = p.trailing_zeros();
    (FFT_LOG2_SIZES.contains(&log2) && 8 * p as u64 <= u64::from(workgroup_bytes)).then_some(log2)
}

/// Whether the FFT of size 2^`log2` needs fewer than a [`FFT_PENALTY`]-th of the direct
/// kernel's multiply–adds for `signals` signals per realisation over a window of
/// `window` samples (module docs).
pub fn prefers_fft(log2: u32, filters: &[Fir], signals: usize, window: usize) -> bool {
    let p = (1u64 << log2) as f64;
    let taps: usize = filters.iter().map(|f| f.taps.len()).sum();
    let direct = (signals * window * taps) as f64;
    let pairs = signals.div_ceil(2) as f64;
    let scales = filters.len() as f64;
    // Five multiply–adds a butterfly, and each map sample written once and read once.
    let fft = pairs * scales * 5.0 * (p / 2.0) * f64::from(log2)
        + 2.0 * (signals * window) as f64 * scales;
    fft * FFT_PENALTY < direct
}

/// A plan's FFT on the host: its size, forward FFT and the f32 tables the kernel reads.
pub struct FftTables {
    pub log2: u32,
    pub forward: Arc<dyn Fft<f64>>,
    /// G_s = FFT_P(g_s)/P per scale, `g_s[(centre − j) mod P] = taps[j]`, as f32 pairs
    /// (S × P × 2).
    pub wavelets: Vec<f32>,
    /// e^(+2πik/P), k = 0 … P/2 − 1, as f32 pairs.
    pub twiddles: Vec<f32>,
}

impl FftTables {
    /// The tables of `filters` at P = 2^`log2`, in f64, rounded once.
    pub fn new(log2: u32, filters: &[Fir]) -> Self {
        let p = 1usize << log2;
        let forward = FftPlanner::<f64>::new().plan_fft_forward(p);
        let mut wavelets = Vec::with_capacity(2 * p * filters.len());
        let mut g = vec![Complex::new(0.0, 0.0); p];
        for fir in filters {
            g.fill(Complex::new(0.0, 0.0));
            for (j, &t) in fir.taps.iter().enumerate() {
                let at = (fir.centre as isize - j as isize).rem_euclid(p as isize) as usize;
                g[at].re += t;
            }
            forward.process(&mut g);
            let scale = 1.0 / p as f64;
            wavelets.extend(
                g.iter()
                    .flat_map(|c| [(c.re * scale) as f32, (c.im * scale) as f32]),
            );
        }
        let twiddles = (0..p / 2)
            .flat_map(|k| {
                let a = std::f64::consts::TAU * k as f64 / p as f64;
                [a.cos() as f32, a.sin() as f32]
            })
            .collect();
        Self {
            log2,
            forward,
            wavelets,
            twiddles,
        }
    }

    /// P.
    pub fn size(&self) -> usize {
        1 << self.log2
    }

    /// The spectra Z = FFT_P(a + i·b) of every pair of `signals` (B × M × `len`, each
    /// realisation's M signals in order, paired (0, 1), (2, 3), …; an odd last one alone),
    /// as f32 pairs, (realisation, pair)-major: B × ⌈M/2⌉ × P × 2. In parallel over
    /// realisations (rayon), each computed alone: the same bits at any thread count.
    pub fn spectra(&self, signals: &[f64], m: usize, len: usize) -> Vec<f32> {
        use rayon::prelude::*;
        let p = self.size();
        let pairs = m.div_ceil(2);
        let b = signals.len() / (m * len);
        let mut out = vec![0.0f32; 2 * p * pairs * b];
        let scratch_len = self.forward.get_inplace_scratch_len();
        out.par_chunks_mut(2 * p * pairs)
            .zip(signals.par_chunks(m * len))
            .for_each_init(
                || {
                    (
                        vec![Complex::new(0.0, 0.0); p],
                        vec![Complex::new(0.0, 0.0); scratch_len],
                    )
                },
                |(z, scratch), (out, realisation)| {
                    self.spectra_of(realisation, m, len, z, scratch, out)
                },
            );
        out
    }

    /// [`Self::spectra`] of one realisation into `out` (⌈M/2⌉ × P × 2).
    fn spectra_of(
        &self,
        realisation: &[f64],
        m: usize,
        len: usize,
        z: &mut [Complex<f64>],
        scratch: &mut [Complex<f64>],
        out: &mut [f32],
    ) {
        let p = self.size();
        for q in 0..m.div_ceil(2) {
            z.fill(Complex::new(0.0, 0.0));
            let a = &realisation[2 * q * len..(2 * q + 1) * len];
            for (zi, &ai) in z.iter_mut().zip(a) {
                zi.re = ai;
            }
            if 2 * q + 1 < m {
                let bq = &realisation[(2 * q + 1) * len..(2 * q + 2) * len];
                for (zi, &bi) in z.iter_mut().zip(bq) {
                    zi.im = bi;
                }
            }
            self.forward.process_with_scratch(z, scratch);
            let at = 2 * p * q;
            for (o, c) in out[at..at + 2 * p].chunks_exact_mut(2).zip(z.iter()) {
                o[0] = c.re as f32;
                o[1] = c.im as f32;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fir(taps: Vec<f64>, centre: usize) -> Fir {
        Fir { taps, centre }
    }

    /// The circular convolution the kernel computes, written out: IFFT(Z·G) equals the
    /// direct correlation `Σ_j taps[j]·x[n + j − c]` on every sample whose reads stay
    /// within the signal's zero padding (here every sample, P ≥ R + L − 1).
    #[test]
    fn spectra_times_filter_spectra_invert_to_the_direct_correlation() {
        let len = 37;
        let f = fir((0..9).map(|j| (j as f64 * 0.7).sin() + 0.1).collect(), 3);
        let log2 = size_for(len, std::slice::from_ref(&f), u32::MAX).unwrap();
        assert_eq!(1usize << log2, (len + 9 - 1).next_power_of_two());
        let t = FftTables::new(log2, std::slice::from_ref(&f));
        let a: Vec<f64> = (0..len).map(|i| (i as f64 * 0.3).cos()).collect();
        let b: Vec<f64> = (0..len).map(|i| ((i * i) as f64 * 0.01).sin()).collect();
        let signals: Vec<f64> = a.iter().chain(&b).copied().collect();
        let z = t.spectra(&signals, 2, len);
        let p = t.size();
        let mut prod: Vec<Complex<f64>> = (0..p)
            .map(|k| {
                let zk = Complex::new(f64::from(z[2 * k]), f64::from(z[2 * k + 1]));
                let gk = Complex::new(
                    f64::from(t.wavelets[2 * k]),
                    f64::from(t.wavelets[2 * k + 1]),
                );
                zk * gk
            })
            .collect();
        FftPlanner::<f64>::new()
            .plan_fft_inverse(p)
            .process(&mut prod);
        let direct = |x: &[f64], n: usize| -> f64 {
            (0..f.taps.len())
                .filter_map(|j| {
                    let i = n as isize + j as isize - f.centre as isize;
                    (0..len as isize)
                        .contains(&i)
                        .then(|| f.taps[j] * x[i as usize])
                })
                .sum()
        };
        for (n, w) in prod.iter().take(len).enumerate() {
            // f32 spectra: agreement to f32 rounding of the sums' magnitude.
            assert!((w.re - direct(&a, n)).abs() < 1e-5, "{n}");
            assert!((w.im - direct(&b, n)).abs() < 1e-5, "{n}");
        }
    }

    #[test]
    fn the_size_fits_the_workgroup_memory_or_there_is_none() {
        let f = fir(vec![1.0; 801], 400);
        // bowe2015's reach (1 160 samples) and its largest scale's 801 taps: 2 048.
        assert_eq!(size_for(1160, std::slice::from_ref(&f), 32768), Some(11));
        assert_eq!(size_for(1160, std::slice::from_ref(&f), 16384), Some(11));
        assert_eq!(size_for(1160, std::slice::from_ref(&f), 16383), None);
        assert_eq!(size_for(100_000, std::slice::from_ref(&f), u32::MAX), None);
        assert_eq!(size_for(10, &[], u32::MAX), None);
    }

    /// bowe2015's shape (41 scales of 161 … 801 taps, a 360-sample window, two signals):
    /// the FFT; a short filter bank: the direct kernel.
    #[test]
    fn the_cost_model_takes_the_fft_for_long_filters_only() {
        let long: Vec<Fir> = (10..=50)
            .map(|s| fir(vec![1.0; 16 * s + 1], 8 * s))
            .collect();
        assert!(prefers_fft(11, &long, 2, 360));
        // The benchmark's shape (a 484-sample window, P = 4 096): 3.7 times fewer
        // operations, above the penalty.
        assert!(prefers_fft(12, &long, 2, 484));
        let short: Vec<Fir> = (1..=4).map(|s| fir(vec![1.0; 8 * s + 1], 4 * s)).collect();
        assert!(!prefers_fft(11, &short, 2, 360));
    }
}
