//! Counter-based random streams and the standard normal generator (STYLE.md §F, §I.1).
//!
//! Every random number of a study comes from a ChaCha8 stream addressed by
//!
//! - **key** = (study seed, [`Purpose`], slot): 32 key bytes, little-endian,
//!   `seed ‖ purpose ‖ slot ‖ 0`;
//! - **stream** (the ChaCha nonce) = the realisation index;
//! - **word position** = the draw counter inside that stream.
//!
//! Realisation k's draws therefore depend only on (seed, purpose, slot, k): not on the thread
//! count, the batch size, the run order or which other realisations ran. Different keys are
//! different ChaCha permutations, so different (purpose, slot) pairs never share a draw; the
//! 2⁶⁴ streams of one key never overlap (each has its own 2⁶⁴-block counter).
//!
//! Standard normals are drawn by our own Box–Muller transform ([`standard_normals`]), so the
//! values are pinned by this file and `rand_chacha`, not by a `rand_distr` version:
//!
//! ```text
//! u₁ = (⌊w₁ / 2¹¹⌋ + 1) · 2⁻⁵³ ∈ (0, 1],   u₂ = ⌊w₂ / 2¹¹⌋ · 2⁻⁵³ ∈ [0, 1)
//! n₀ = √(−2 ln u₁) · cos(2π u₂),           n₁ = √(−2 ln u₁) · sin(2π u₂)
//! ```
//!
//! (Box & Muller 1958, Ann. Math. Statist. 29, 610), with w₁, w₂ two consecutive 64-bit
//! words. Normal j of a fill uses words 2⌊j/2⌋ and 2⌊j/2⌋ + 1 from the rng's position at the
//! start of the fill: a fill of `len` values consumes 2⌈len/2⌉ words (the sine of the last
//! pair is dropped when `len` is odd). A golden test (`tests/data/golden/noise_first_draws.json`)
//! fixes the first words and normals of every purpose for seed 1, realisation 0.
//!
//! The logarithm, sine and cosine are our own ([`super::normal`], since version 0.5.1; the
//! platform's libm before), so the normals are the same bits on every platform; the words
//! are drawn in blocks (`RngCore::fill_bytes`, the same words in the same order as
//! `next_u64`) and transformed a block of pairs at a time.
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{RngCore, SeedableRng};

use super::normal;

/// What a stream of random numbers is for. Part of the stream key.
///
/// **Append-only, explicit discriminants**: renumbering or reusing a value would silently
/// change the draws of every earlier study. Add new purposes at the end with the next number
/// (5: ids 5–8 were reserved for robustness draws that no study ever made, and were removed
/// in issue 8, so they are free).
#[repr(u64)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Purpose {
    /// Noise on the healthy baseline pass(es) of a detection test (slot = baseline pass index).
    BaselineNoise = 1,
    /// Noise on the damaged pass of a detection test.
    DamagedNoise = 2,
    /// Noise on the first ("baseline") healthy pass of a null (healthy-vs-healthy) pair.
    NullBaselineNoise = 3,
    /// Noise on the second healthy pass of a null pair.
    NullHealthyNoise = 4,
    /// The site's rail profile of a realisation (robustness studies; slot 0), shared by its
    /// baseline and tested passes.
    TrackProfile = 5,
    /// The track's evolution between a realisation's baseline and tested passes (slot 0).
    TrackEvolution = 6,
    /// A pass's speed (slot = the pass's slot in its realisation).
    PassSpeed = 7,
    /// A pass's vehicle: payload and suspension factors (slot = the pass's slot).
    PassVehicle = 8,
    /// A pass's temperature, hence the bridge's modulus (slot = the pass's slot).
    PassTemperature = 9,
}

impl Purpose {
    /// Every purpose, in discriminant order.
    pub const ALL: [Purpose; 9] = [
        Purpose::BaselineNoise,
        Purpose::DamagedNoise,
        Purpose::NullBaselineNoise,
        Purpose::NullHealthyNoise,
        Purpose::TrackProfile,
        Purpose::TrackEvolution,
        Purpose::PassSpeed,
        Purpose::PassVehicle,
        Purpose::PassTemperature,
    ];

    /// The name used in outputs and logs (snake case).
    pub fn name(&self) -> &'static str {
        match self {
            Self::BaselineNoise => "baseline_noise",
            Self::DamagedNoise => "damaged_noise",
            Self::NullBaselineNoise => "null_baseline_noise",
            Self::NullHealthyNoise => "null_healthy_noise",
            Self::TrackProfile => "track_profile",
            Self::TrackEvolution => "track_evolution",
            Self::PassSpeed => "pass_speed",
            Self::PassVehicle => "pass_vehicle",
            Self::PassTemperature => "pass_temperature",
        }
    }

    /// The discriminant that goes into the stream key.
    pub fn id(&self) -> u64 {
        *self as u64
    }
}

/// The stream of realisation `realisation` for `purpose` in a study seeded `study_seed`
/// (slot 0; see [`slot_stream`]), positioned at word 0.
///
/// ```
/// use driveby::noise::stream::{stream, Purpose};
/// use rand_chacha::rand_core::RngCore;
/// let mut a = stream(1, Purpose::DamagedNoise, 7);
/// let mut b = stream(1, Purpose::DamagedNoise, 7);
/// assert_eq!(a.next_u64(), b.next_u64()); // same address → same draws
/// ```
pub fn stream(study_seed: u64, purpose: Purpose, realisation: u64) -> ChaCha8Rng {
    slot_stream(study_seed, purpose, realisation, 0)
}

/// The stream of realisation `realisation`, `slot` `slot`, for `purpose`: key bytes
/// `seed ‖ purpose ‖ slot ‖ 0` (each u64 little-endian), ChaCha stream = `realisation`.
///
/// `slot` separates several signals drawn for one realisation (e.g. the K baseline passes of
/// a detection test: slot = pass index 0..K) with no overlap, because each slot is a
/// different key. Slot 0 is exactly [`stream`].
pub fn slot_stream(study_seed: u64, purpose: Purpose, realisation: u64, slot: u64) -> ChaCha8Rng {
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&study_seed.to_le_bytes());
    key[8..16].copy_from_slice(&purpose.id().to_le_bytes());
    key[16..24].copy_from_slice(&slot.to_le_bytes());
    let mut rng = ChaCha8Rng::from_seed(key);
    rng.set_stream(realisation);
    rng
}

/// Fills `out` with independent standard normal draws N(0, 1) from `rng` by the Box–Muller
/// transform described in the module docs (2⌈len/2⌉ words consumed).
///
/// Dimensionless. The values depend on the rng position at entry, so two fills of 3 do
/// not equal one fill of 6 (the odd tail drops a sine); draw a signal in one call.
pub fn standard_normals(rng: &mut ChaCha8Rng, out: &mut [f64]) {
    let whole = out.len() / 2 * 2;
    let (pairs, last) = out.split_at_mut(whole);
    whole_pairs(rng, pairs);
    if let [last] = last {
        *last = normal::pair(rng.next_u64(), rng.next_u64()).0;
    }
}

/// Words drawn per block by [`whole_pairs`] (4 KiB on the stack).
const WORDS: usize = 512;

/// Fills `out` (even length) with whole Box–Muller pairs: the next `out.len()` 64-bit words
/// of `rng`, drawn a block at a time and transformed by [`normal::pairs`].
fn whole_pairs(rng: &mut ChaCha8Rng, out: &mut [f64]) {
    debug_assert!(out.len().is_multiple_of(2));
    let mut words = [0u64; WORDS];
    for chunk in out.chunks_mut(WORDS) {
        let w = &mut words[..chunk.len()];
        // The byte stream of the u32 words `next_u64` would read, two at a time, low first.
        rng.fill_bytes(bytemuck::cast_slice_mut(w));
        for v in w.iter_mut() {
            *v = u64::from_le(*v);
        }
        normal::pairs(w, chunk);
    }
}

/// One Box–Muller pair from two 64-bit words (module docs; [`normal::pair`]).
#[cfg(test)]
fn box_muller(w1: u64, w2: u64) -> (f64, f64) {
    normal::pair(w1, w2)
}

/// `len` unit-variance normal draws for (seed, purpose, realisation, slot): the start of
/// [`slot_stream`]`(study_seed, purpose, realisation, slot)` through [`standard_normals`].
///
/// `slot` separates several signals of one realisation (e.g. K baseline passes) without
/// overlap; use 0 when a realisation draws one signal for this purpose.
pub fn unit_noise(
    study_seed: u64,
    purpose: Purpose,
    realisation: u64,
    slot: u64,
    len: usize,
) -> Vec<f64> {
    let mut out = vec![0.0; len];
    fill_unit_noise(study_seed, purpose, realisation, slot, &mut out);
    out
}

/// [`unit_noise`] into a caller's buffer (no allocation): `out.len()` draws.
pub fn fill_unit_noise(
    study_seed: u64,
    purpose: Purpose,
    realisation: u64,
    slot: u64,
    out: &mut [f64],
) {
    let mut rng = slot_stream(study_seed, purpose, realisation, slot);
    standard_normals(&mut rng, out);
}

/// [`fill_unit_noise`] drawn only over `range` of `out`: each `out[i]`, i in `range`, is
/// bit for bit what the whole fill puts there, and every other entry is set to 0. The
/// stream is moved straight to the first pair the range needs (normal j uses 64-bit words
/// 2⌊j/2⌋ and 2⌊j/2⌋ + 1, i.e. 32-bit word 4⌊j/2⌋: module docs), so the pairs before it
/// cost nothing and those after it are not drawn: for a signal of which only the reach of a
/// window is ever read (`CwtPlan::reach`), the rest of the Box–Muller work is skipped.
///
/// # Panics
/// If `range` does not lie in `out`.
pub fn fill_unit_noise_over(
    study_seed: u64,
    purpose: Purpose,
    realisation: u64,
    slot: u64,
    out: &mut [f64],
    range: std::ops::Range<usize>,
) {
    assert!(
        range.start <= range.end && range.end <= out.len(),
        "fill_unit_noise_over: {range:?} outside {} samples",
        out.len()
    );
    out[..range.start].fill(0.0);
    out[range.end..].fill(0.0);
    if range.is_empty() {
        return;
    }
    let mut rng = slot_stream(study_seed, purpose, realisation, slot);
    rng.set_word_pos(4 * (range.start / 2) as u128);
    let mut j = range.start;
    if j % 2 == 1 {
        // The range starts on a pair's sine.
        out[j] = normal::pair(rng.next_u64(), rng.next_u64()).1;
        j += 1;
    }
    // Whole pairs, both values used.
    let whole = (range.end - j) / 2 * 2;
    whole_pairs(&mut rng, &mut out[j..j + whole]);
    if (range.end - j) % 2 == 1 {
        // The range ends on a pair's cosine.
        out[range.end - 1] = normal::pair(rng.next_u64(), rng.next_u64()).0;
    }
}

/// The mean of the unit noises of slots `0..k` of (seed, purpose, realisation), each `len`
/// long: the unit noise of a baseline averaged over k noisy passes (the slots summed in
/// order, then divided by k).
///
/// # Panics
/// If `k` is 0.
pub fn mean_unit_noise(
    study_seed: u64,
    purpose: Purpose,
    realisation: u64,
    k: u64,
    len: usize,
) -> Vec<f64> {
    mean_unit_noise_over(study_seed, purpose, realisation, k, len, 0..len)
}

/// [`mean_unit_noise`] drawn only over `range` ([`fill_unit_noise_over`]): the same values
/// there, bit for bit, and 0 elsewhere.
///
/// # Panics
/// If `k` is 0 or `range` does not lie in `0..len`.
pub fn mean_unit_noise_over(
    study_seed: u64,
    purpose: Purpose,
    realisation: u64,
    k: u64,
    len: usize,
    range: std::ops::Range<usize>,
) -> Vec<f64> {
    assert!(k > 0, "mean_unit_noise: no slot to average");
    let mut acc = vec![0.0; len];
    let mut slot_noise = vec![0.0; len];
    for slot in 0..k {
        fill_unit_noise_over(
            study_seed,
            purpose,
            realisation,
            slot,
            &mut slot_noise,
            range.clone(),
        );
        for (a, v) in acc[range.clone()]
            .iter_mut()
            .zip(&slot_noise[range.clone()])
        {
            *a += v;
        }
    }
    for a in &mut acc[range] {
        *a /= k as f64;
    }
    acc
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Drawn over a range, every sample of the range has the bits of the whole fill (the
    /// sequential definition) and the rest is 0: ranges starting and ending on odd and even
    /// samples, of odd and even lengths, empty, whole, and across ChaCha's 64-word blocks.
    #[test]
    fn noise_over_a_range_is_the_whole_fill_there_and_zero_elsewhere() {
        for len in [1usize, 2, 7, 40, 333] {
            let mut whole = vec![0.0; len];
            fill_unit_noise(11, Purpose::DamagedNoise, 4, 2, &mut whole);
            let mean_whole = mean_unit_noise(11, Purpose::BaselineNoise, 4, 3, len);
            let mut cuts = vec![0..len, 0..0, len..len, 0..1, len - 1..len];
            if len > 20 {
                cuts.extend([1..len, 3..18, 16..17, 15..33, 31..len - 1, 32..len]);
            }
            for range in cuts {
                let check = |what: &str, over: &[f64], whole: &[f64]| {
                    for (i, (o, w)) in over.iter().zip(whole).enumerate() {
                        let want = if range.contains(&i) { *w } else { 0.0 };
                        assert_eq!(
                            o.to_bits(),
                            want.to_bits(),
                            "{what}: len {len}, {range:?}, {i}"
                        );
                    }
                };
                let mut out = vec![f64::NAN; len];
                fill_unit_noise_over(11, Purpose::DamagedNoise, 4, 2, &mut out, range.clone());
                check("fill", &out, &whole);
                let m = mean_unit_noise_over(11, Purpose::BaselineNoise, 4, 3, len, range.clone());
                check("mean", &m, &mean_whole);
            }
        }
    }

    #[test]
    fn mean_unit_noise_is_the_average_of_the_slots() {
        let a = unit_noise(5, Purpose::BaselineNoise, 3, 0, 7);
        let b = unit_noise(5, Purpose::BaselineNoise, 3, 1, 7);
        let m = mean_unit_noise(5, Purpose::BaselineNoise, 3, 2, 7);
        for i in 0..7 {
            let want = (a[i] + b[i]) / 2.0;
            assert!((m[i] - want).abs() <= 1e-15, "{i}: {} vs {want}", m[i]);
        }
        assert_eq!(mean_unit_noise(5, Purpose::BaselineNoise, 3, 1, 7), a);
    }

    /// Standard normal CDF Φ(x) = ½ erfc(−x/√2) (statrs' erfc, an independent implementation).
    fn normal_cdf(x: f64) -> f64 {
        0.5 * statrs::function::erf::erfc(-x / std::f64::consts::SQRT_2)
    }

    #[test]
    fn purposes_are_append_only_numbered() {
        // The frozen numbering: changing any of these changes every earlier study.
        let expected = [1u64, 2, 3, 4, 5, 6, 7, 8, 9];
        assert_eq!(Purpose::ALL.len(), expected.len());
        for (i, (p, e)) in Purpose::ALL.iter().zip(expected).enumerate() {
            assert_eq!(
                p.id(),
                e,
                "purpose {i} ({}) has id {}, expected {e}",
                p.name(),
                p.id()
            );
        }
    }

    #[test]
    fn slot_zero_is_the_plain_stream_and_addresses_differ() {
        let mut a = stream(9, Purpose::BaselineNoise, 3);
        let mut b = slot_stream(9, Purpose::BaselineNoise, 3, 0);
        for i in 0..100 {
            assert_eq!(a.next_u64(), b.next_u64(), "word {i}");
        }
        // Changing any one coordinate changes the first words.
        let first = |s: u64, p: Purpose, r: u64, slot: u64| {
            let mut g = slot_stream(s, p, r, slot);
            [g.next_u64(), g.next_u64()]
        };
        let base = first(9, Purpose::BaselineNoise, 3, 0);
        assert_ne!(base, first(10, Purpose::BaselineNoise, 3, 0));
        assert_ne!(base, first(9, Purpose::DamagedNoise, 3, 0));
        assert_ne!(base, first(9, Purpose::BaselineNoise, 4, 0));
        assert_ne!(base, first(9, Purpose::BaselineNoise, 3, 1));
    }

    #[test]
    fn realisation_draws_do_not_depend_on_order() {
        // Drawing realisation 5 after 0..5, or alone, gives the same numbers.
        let alone = unit_noise(3, Purpose::DamagedNoise, 5, 0, 17);
        let mut after = Vec::new();
        for r in 0..=5 {
            after = unit_noise(3, Purpose::DamagedNoise, r, 0, 17);
        }
        assert_eq!(alone, after);
        // A longer fill starts with the shorter one when the shorter length is even.
        let long = unit_noise(3, Purpose::DamagedNoise, 5, 0, 40);
        assert_eq!(&long[..16], &alone[..16]);
    }

    /// A fill, whose words are drawn in blocks, is the pair of every two `next_u64` words
    /// in turn, bit for bit: lengths across the block of words, odd and even, from a stream
    /// positioned on an odd 32-bit word; the stream ends where the words do.
    #[test]
    fn block_fills_are_pairs_of_next_u64_words() {
        for len in [0usize, 1, 2, 3, 17, 511, 512, 513, 1024, 1025, 2000] {
            for start in [0u128, 3, 64] {
                let mut a = stream(21, Purpose::NullBaselineNoise, 9);
                a.set_word_pos(start);
                let mut b = a.clone();
                let mut got = vec![0.0; len];
                standard_normals(&mut a, &mut got);
                let mut want = Vec::with_capacity(len + 1);
                while want.len() < len {
                    let (n0, n1) = normal::pair(b.next_u64(), b.next_u64());
                    want.extend([n0, n1]);
                }
                want.truncate(len);
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&got), bits(&want), "len {len}, start {start}");
                assert_eq!(
                    a.get_word_pos(),
                    b.get_word_pos(),
                    "len {len}, start {start}"
                );
            }
        }
    }

    #[test]
    fn odd_fill_drops_the_last_sine() {
        let mut rng = stream(1, Purpose::BaselineNoise, 0);
        let mut three = [0.0; 3];
        standard_normals(&mut rng, &mut three);
        assert_eq!(rng.get_word_pos(), 2 * 2 * 2, "4 words of 2 × u32 consumed");
        let four = unit_noise(1, Purpose::BaselineNoise, 0, 0, 4);
        assert_eq!(&three[..], &four[..3]);
    }

    #[test]
    fn box_muller_extremes_are_finite() {
        // w1 = u64::MAX → u1 = 1 → r = 0; w1 = 0 → u1 = 2⁻⁵³ → r = √(2·53 ln 2) ≈ 8.57.
        assert_eq!(box_muller(u64::MAX, 0), (0.0, 0.0));
        let (n0, n1) = box_muller(0, 0);
        let r_max = (2.0 * 53.0 * std::f64::consts::LN_2).sqrt();
        assert!(
            (n0 - r_max).abs() < 1e-12 && n1 == 0.0,
            "got ({n0}, {n1}), expected ({r_max}, 0)"
        );
    }

    /// Moments of 10⁶ draws against N(0, 1): each within 5 standard errors.
    /// Standard errors for n i.i.d. normals: mean 1/√n, variance √(2/n), excess kurtosis √(24/n)
    /// (Kendall & Stuart, The Advanced Theory of Statistics, vol. 1, §10.5).
    #[test]
    fn moments_match_the_standard_normal() {
        let n = 1_000_000usize;
        let x = unit_noise(2026, Purpose::DamagedNoise, 0, 0, n);
        let nf = n as f64;
        let mean = x.iter().sum::<f64>() / nf;
        let m2 = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / nf;
        let m4 = x.iter().map(|v| (v - mean).powi(4)).sum::<f64>() / nf;
        let skew = x.iter().map(|v| (v - mean).powi(3)).sum::<f64>() / nf / m2.powf(1.5);
        let excess = m4 / (m2 * m2) - 3.0;
        let checks = [
            ("mean", mean, 0.0, 1.0 / nf.sqrt()),
            ("variance", m2, 1.0, (2.0 / nf).sqrt()),
            ("skewness", skew, 0.0, (6.0 / nf).sqrt()),
            ("excess kurtosis", excess, 0.0, (24.0 / nf).sqrt()),
        ];
        for (name, got, want, se) in checks {
            assert!(
                (got - want).abs() < 5.0 * se,
                "{name}: got {got}, expected {want}, tolerance 5·SE = {}",
                5.0 * se
            );
        }
    }

    /// Kolmogorov–Smirnov statistic of 10⁶ draws below its 1 % critical value
    /// 1.6276/√n (asymptotic Kolmogorov distribution, K⁻¹(0.99) = 1.62762; Smirnov 1948,
    /// Ann. Math. Statist. 19, 279, Table 1).
    #[test]
    fn kolmogorov_smirnov_below_one_percent_critical_value() {
        let n = 1_000_000usize;
        let mut x = unit_noise(77, Purpose::NullHealthyNoise, 12, 0, n);
        x.sort_by(f64::total_cmp);
        let nf = n as f64;
        let d = x
            .iter()
            .enumerate()
            .map(|(i, &v)| {
                let f = normal_cdf(v);
                (f - i as f64 / nf).max((i + 1) as f64 / nf - f)
            })
            .fold(0.0, f64::max);
        let critical = 1.62762 / nf.sqrt();
        assert!(d < critical, "KS D = {d}, 1 % critical value {critical}");
    }

    /// Different purposes, realisations and slots are uncorrelated: |ρ| < 5/√n for every pair
    /// (ρ of independent samples has standard error 1/√n).
    #[test]
    fn different_streams_are_uncorrelated() {
        let n = 200_000usize;
        let signals = [
            unit_noise(1, Purpose::BaselineNoise, 0, 0, n),
            unit_noise(1, Purpose::BaselineNoise, 0, 1, n),
            unit_noise(1, Purpose::BaselineNoise, 1, 0, n),
            unit_noise(1, Purpose::DamagedNoise, 0, 0, n),
            unit_noise(2, Purpose::BaselineNoise, 0, 0, n),
        ];
        let corr = |a: &[f64], b: &[f64]| {
            let m = a.len() as f64;
            let (ma, mb) = (a.iter().sum::<f64>() / m, b.iter().sum::<f64>() / m);
            let cov: f64 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
            let va: f64 = a.iter().map(|x| (x - ma).powi(2)).sum();
            let vb: f64 = b.iter().map(|y| (y - mb).powi(2)).sum();
            cov / (va * vb).sqrt()
        };
        let tol = 5.0 / (n as f64).sqrt();
        for i in 0..signals.len() {
            for j in i + 1..signals.len() {
                let r = corr(&signals[i], &signals[j]);
                assert!(r.abs() < tol, "streams {i}, {j}: ρ = {r}, tolerance {tol}");
            }
        }
        // Lag-1 autocorrelation within a stream, which also checks the cos/sin pairing.
        let a = &signals[0];
        let r1 = corr(&a[..n - 1], &a[1..]);
        assert!(
            r1.abs() < tol,
            "lag-1 autocorrelation {r1}, tolerance {tol}"
        );
    }
}
