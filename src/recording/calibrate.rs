//! What a baseline fleet says about itself, for a study of the same fleet ("what damage would
//! this fleet detect on this bridge?"): the pass-to-pass scatter as a noise level, and the
//! spread of speeds.
//!
//! With K resampled baseline passes yᵢ on the grid and their mean ȳ, the residuals rᵢ = yᵢ − ȳ
//! of i.i.d. passes have E|rᵢ(x)|² = (1 − 1/K)·σ²(x), so
//!
//! ```text
//! σ̂² = K/(K − 1) · mean over passes and grid samples of rᵢ(x)²,   ε̂ = σ̂ / std(ȳ)
//! ```
//!
//! σ̂ is the scatter in m/s² per grid sample, ε̂ the noise level in the study's `std`
//! reference (noise = ε·std(clean signal)·N(0, 1) per sample), with ȳ standing in for the
//! clean signal and the grid's extent (bridge and margins) for the pass. Speeds: mean, sample
//! standard deviation (n − 1), extremes.
//!
//! **What ε̂ lumps together.** Everything that differs from pass to pass is in σ̂: sensor
//! noise, but also the speed's effect on the response, temperature, load. A study given both
//! ε̂ and the speed spread counts the speed effect twice (conservatively), and σ̂ is the
//! scatter after the anti-alias filter, so white noise above its cut-off is not in it. Both
//! points are for the variability study that will take this estimate (`[variability]
//! speed_kmh = { mean, std }`, `baseline_passes`, `[analysis] domain = "position"`, `[noise]
//! levels`; the engine does not run that section yet): there, simulate the fleet's speeds and
//! fit the remaining noise level.

use std::ops::Range;

/// The estimate of [`estimate_fleet`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FleetEstimate {
    /// K.
    pub passes: usize,
    /// σ̂, m/s² (NaN for fewer than 2 passes).
    pub scatter_rms_mps2: f64,
    /// std(ȳ) over the samples used, m/s².
    pub mean_signal_std_mps2: f64,
    /// ε̂ = σ̂ / std(ȳ), dimensionless.
    pub noise_level: f64,
    /// m/s.
    pub speed_mean_mps: f64,
    /// Sample standard deviation (n − 1), m/s (NaN for one pass).
    pub speed_std_mps: f64,
    pub speed_min_mps: f64,
    pub speed_max_mps: f64,
}

/// The estimate of the module docs from K baseline passes (`baseline`, K × N on the grid,
/// m/s²) over the grid samples `samples`, and their speeds (m/s, K of them).
///
/// # Panics
/// If `baseline` is not K × N with K = `speeds_mps.len()` ≥ 1 passes of N ≥ `samples.end`
/// samples, or `samples` is empty.
pub fn estimate_fleet(
    baseline: &[f64],
    samples: Range<usize>,
    speeds_mps: &[f64],
) -> FleetEstimate {
    let k = speeds_mps.len();
    assert!(
        k >= 1 && baseline.len().is_multiple_of(k),
        "estimate_fleet: not K passes"
    );
    let n = baseline.len() / k;
    assert!(
        !samples.is_empty() && samples.end <= n,
        "estimate_fleet: samples {samples:?} of {n}"
    );
    let passes: Vec<&[f64]> = baseline
        .chunks_exact(n)
        .map(|p| &p[samples.clone()])
        .collect();
    let w = samples.len();
    let mean: Vec<f64> = (0..w)
        .map(|j| passes.iter().map(|p| p[j]).sum::<f64>() / k as f64)
        .collect();
    let sum_sq: f64 = passes
        .iter()
        .map(|p| {
            p.iter()
                .zip(&mean)
                .map(|(y, m)| (y - m).powi(2))
                .sum::<f64>()
        })
        .sum();
    let scatter = if k >= 2 {
        (sum_sq / (k * w) as f64 * k as f64 / (k as f64 - 1.0)).sqrt()
    } else {
        f64::NAN
    };
    let std = std_dev(&mean, w as f64);
    let v_mean = speeds_mps.iter().sum::<f64>() / k as f64;
    let v_std = if k >= 2 {
        std_dev(speeds_mps, (k - 1) as f64)
    } else {
        f64::NAN
    };
    FleetEstimate {
        passes: k,
        scatter_rms_mps2: scatter,
        mean_signal_std_mps2: std,
        noise_level: scatter / std,
        speed_mean_mps: v_mean,
        speed_std_mps: v_std,
        speed_min_mps: speeds_mps.iter().copied().fold(f64::INFINITY, f64::min),
        speed_max_mps: speeds_mps.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    }
}

/// √(Σ (xᵢ − x̄)² / divisor), two passes (no cancellation for offset data).
fn std_dev(x: &[f64], divisor: f64) -> f64 {
    let m = x.iter().sum::<f64>() / x.len() as f64;
    (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / divisor).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::noise::stream::{Purpose, unit_noise};

    #[test]
    fn recovers_a_known_noise_level_and_speed_spread() {
        // 60 passes of 2000 samples: a sine of std 1/√2 plus white noise of σ = 0.05.
        let (k, n, sigma) = (60usize, 2000usize, 0.05);
        let baseline: Vec<f64> = (0..k)
            .flat_map(|i| {
                let z = unit_noise(5, Purpose::BaselineNoise, i as u64, 0, n);
                (0..n).map(move |j| (j as f64 * 0.01).sin() + sigma * z[j])
            })
            .collect();
        let speeds: Vec<f64> = (0..k).map(|i| 30.0 + (i % 5) as f64).collect();
        let e = estimate_fleet(&baseline, 0..n, &speeds);
        // σ̂ from 120 000 residuals: relative standard error ≈ 1/√(2·118 000) = 0.2 %.
        assert!((e.scatter_rms_mps2 / sigma - 1.0).abs() < 0.01, "{e:?}");
        let signal_std = 0.5f64.sqrt();
        assert!(
            (e.mean_signal_std_mps2 / signal_std - 1.0).abs() < 0.03,
            "{e:?}"
        );
        assert!((e.noise_level - sigma / signal_std).abs() < 0.003, "{e:?}");
        // Speeds 30..34 m/s evenly: mean 32, sample std √(2 · 60/59).
        assert!((e.speed_mean_mps - 32.0).abs() < 1e-12);
        assert!(
            (e.speed_std_mps - (2.0 * 60.0 / 59.0f64).sqrt()).abs() < 1e-12,
            "{e:?}"
        );
        assert_eq!((e.speed_min_mps, e.speed_max_mps), (30.0, 34.0));
        let one = estimate_fleet(&baseline[..n], 0..n, &speeds[..1]);
        assert!(one.scatter_rms_mps2.is_nan() && one.speed_std_mps.is_nan());
    }
}
