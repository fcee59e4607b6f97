//! Measurement noise: y_noisy = y + ε·r(y)·n, n ~ N(0, 1) i.i.d. (DESIGN.md §4).
//!
//! ε is the noise level (1 % → 0.01) and r(y) the noise reference of the clean recorded
//! signal y = (y₀ … y_{N−1}):
//!
//! ```text
//! std:        r = σ(y) = √( (1/N) Σ (yᵢ − ȳ)² )     (population standard deviation)
//! rms:        r = √( (1/N) Σ yᵢ² )
//! peak:       r = max |yᵢ|
//! pointwise:  yᵢ + ε·|yᵢ|·nᵢ                         (no single r; [`noise_scale`] returns 1)
//! ```
//!
//! For `std`, `rms` and `peak` the noise is ε·r times a unit-noise signal, so by linearity
//! CWT(y_noisy) = CWT(y) + ε·r·CWT(n) (common random numbers, [`NoiseReference::is_per_signal`]).
//! Sums run serially in index order (deterministic).

/// What "ε % noise" is relative to. Detectability depends strongly on it, so every output
/// names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum NoiseReference {
    /// ε·σ(y)·n with σ the standard deviation of the clean recorded signal **(choice)**.
    #[default]
    Std,
    /// ε·rms(y)·n.
    Rms,
    /// ε·max|y|·n.
    Peak,
    /// ε·|y(t)|·n(t), pointwise multiplicative (needs the direct path: no single scale).
    Pointwise,
}

impl NoiseReference {
    /// Every reference, in declaration order.
    pub const ALL: [NoiseReference; 4] = [Self::Std, Self::Rms, Self::Peak, Self::Pointwise];

    /// The name used in study files and outputs.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Std => "std",
            Self::Rms => "rms",
            Self::Peak => "peak",
            Self::Pointwise => "pointwise",
        }
    }

    /// The reference named `name` (as written by [`Self::name`]), if any.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|r| r.name() == name)
    }

    /// True when the noise is one scale r times a unit-noise signal (`std`, `rms`, `peak`), so
    /// the common-random-numbers path applies; false for `pointwise`.
    pub fn is_per_signal(&self) -> bool {
        !matches!(self, Self::Pointwise)
    }
}

/// The noise reference r(y) of a clean signal `clean` (its units, e.g. m/s²): population σ
/// for `std`, the RMS for `rms`, max |y| for `peak`, and 1 for `pointwise` (whose rule is
/// applied per sample by [`add_noise`]).
///
/// # Panics
/// If `clean` is empty (a programmer error: recorded signals have samples).
pub fn noise_scale(reference: NoiseReference, clean: &[f64]) -> f64 {
    assert!(!clean.is_empty(), "noise_scale: the clean signal is empty");
    let n = clean.len() as f64;
    match reference {
        NoiseReference::Std => {
            // Two passes: the one-pass Σy² − N ȳ² formula cancels badly for offset signals.
            let mean = clean.iter().sum::<f64>() / n;
            (clean.iter().map(|y| (y - mean) * (y - mean)).sum::<f64>() / n).sqrt()
        }
        NoiseReference::Rms => (clean.iter().map(|y| y * y).sum::<f64>() / n).sqrt(),
        NoiseReference::Peak => clean.iter().fold(0.0, |m: f64, y| m.max(y.abs())),
        NoiseReference::Pointwise => 1.0,
    }
}

/// Writes the noisy signal `out[i] = clean[i] + level · r · unit[i]` with r =
/// [`noise_scale`]`(reference, clean)`, or `clean[i] + level · |clean[i]| · unit[i]` for
/// `pointwise`.
///
/// `clean` and `out` in the signal's units (e.g. m/s²); `level` = ε, dimensionless
/// (0.01 for 1 %); `unit` = standard normal draws (e.g. [`super::stream::unit_noise`]).
///
/// # Panics
/// If `clean` is empty or `unit` / `out` differ in length from `clean`.
pub fn add_noise(
    clean: &[f64],
    level: f64,
    reference: NoiseReference,
    unit: &[f64],
    out: &mut [f64],
) {
    assert_eq!(
        unit.len(),
        clean.len(),
        "add_noise: unit noise length vs clean length"
    );
    assert_eq!(
        out.len(),
        clean.len(),
        "add_noise: output length vs clean length"
    );
    if reference.is_per_signal() {
        let amplitude = level * noise_scale(reference, clean);
        for ((o, y), n) in out.iter_mut().zip(clean).zip(unit) {
            *o = y + amplitude * n;
        }
    } else {
        assert!(!clean.is_empty(), "add_noise: the clean signal is empty");
        for ((o, y), n) in out.iter_mut().zip(clean).zip(unit) {
            *o = y + level * y.abs() * n;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(what: &str, got: f64, want: f64, tol: f64) {
        assert!(
            (got - want).abs() <= tol,
            "{what}: got {got}, expected {want}, difference {}, tolerance {tol}",
            (got - want).abs()
        );
    }

    #[test]
    fn names_round_trip() {
        for r in NoiseReference::ALL {
            assert_eq!(NoiseReference::from_name(r.name()), Some(r));
        }
        assert_eq!(NoiseReference::from_name("snr"), None);
        assert_eq!(NoiseReference::default(), NoiseReference::Std);
    }

    #[test]
    fn scales_match_hand_computed_values() {
        // y = (1, −2, 3, 4): mean 1.5; deviations −0.5, −3.5, 1.5, 2.5; squares sum
        // 0.25 + 12.25 + 2.25 + 6.25 = 21 → σ = √(21/4) = √5.25.
        // Σy² = 1 + 4 + 9 + 16 = 30 → rms = √7.5. max|y| = 4.
        let y = [1.0, -2.0, 3.0, 4.0];
        close(
            "std",
            noise_scale(NoiseReference::Std, &y),
            5.25f64.sqrt(),
            1e-15,
        );
        close(
            "rms",
            noise_scale(NoiseReference::Rms, &y),
            7.5f64.sqrt(),
            1e-15,
        );
        close("peak", noise_scale(NoiseReference::Peak, &y), 4.0, 0.0);
        close(
            "pointwise",
            noise_scale(NoiseReference::Pointwise, &y),
            1.0,
            0.0,
        );
        // A negative peak counts by its magnitude; a constant signal has σ = 0.
        close(
            "peak of negatives",
            noise_scale(NoiseReference::Peak, &[-5.0, 2.0]),
            5.0,
            0.0,
        );
        close(
            "std of constant",
            noise_scale(NoiseReference::Std, &[3.0; 7]),
            0.0,
            0.0,
        );
    }

    #[test]
    fn std_survives_a_large_offset() {
        // (1e9 + {−1, 1}) has σ = 1 exactly; the one-pass formula would return 0 or garbage.
        let y = [1e9 - 1.0, 1e9 + 1.0];
        close(
            "std with offset",
            noise_scale(NoiseReference::Std, &y),
            1.0,
            1e-12,
        );
    }

    #[test]
    fn add_noise_matches_hand_computed_values() {
        let y = [1.0, -2.0, 3.0, 4.0];
        let n = [0.5, -1.0, 2.0, 0.0];
        let eps = 0.1;
        let mut out = [0.0; 4];
        let cases = [
            (NoiseReference::Std, 5.25f64.sqrt()),
            (NoiseReference::Rms, 7.5f64.sqrt()),
            (NoiseReference::Peak, 4.0),
        ];
        for (reference, r) in cases {
            add_noise(&y, eps, reference, &n, &mut out);
            for i in 0..4 {
                let want = y[i] + eps * r * n[i];
                close(
                    &format!("{} sample {i}", reference.name()),
                    out[i],
                    want,
                    1e-15,
                );
            }
        }
        // Pointwise: 1 + 0.1·1·0.5 = 1.05; −2 + 0.1·2·(−1) = −2.2; 3 + 0.1·3·2 = 3.6; 4.
        add_noise(&y, eps, NoiseReference::Pointwise, &n, &mut out);
        for (i, want) in [1.05, -2.2, 3.6, 4.0].into_iter().enumerate() {
            close(&format!("pointwise sample {i}"), out[i], want, 1e-15);
        }
        // Zero noise level returns the clean signal exactly.
        for reference in NoiseReference::ALL {
            add_noise(&y, 0.0, reference, &n, &mut out);
            assert_eq!(out, y, "{} at ε = 0", reference.name());
        }
    }

    #[test]
    fn realised_noise_std_is_level_times_sigma() {
        // With 10⁵ unit draws the added noise has σ ≈ ε·σ(y) within 1 % (SE of a sample σ is
        // σ/√(2n) ≈ 0.22 %).
        let len = 100_000;
        let y: Vec<f64> = (0..len)
            .map(|i| (i as f64 * 0.01).sin() * 3.0 + 1.0)
            .collect();
        let unit = super::super::stream::unit_noise(
            5,
            super::super::stream::Purpose::DamagedNoise,
            0,
            0,
            len,
        );
        let mut out = vec![0.0; len];
        add_noise(&y, 0.02, NoiseReference::Std, &unit, &mut out);
        let diff: Vec<f64> = out.iter().zip(&y).map(|(a, b)| a - b).collect();
        let got = noise_scale(NoiseReference::Std, &diff);
        let want = 0.02 * noise_scale(NoiseReference::Std, &y);
        close("σ of added noise", got, want, 0.01 * want);
    }

    #[test]
    #[should_panic(expected = "unit noise length")]
    fn length_mismatch_panics() {
        let mut out = [0.0; 2];
        add_noise(&[1.0, 2.0], 0.1, NoiseReference::Std, &[0.0], &mut out);
    }
}
