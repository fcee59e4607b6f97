//! Pass-to-pass factors (speed, payload, suspension, temperature, a profile's class): their
//! distributions and the draws of one pass.
//!
//! A factor is a fixed value or a distribution:
//!
//! - `Fixed(v)`;
//! - `Normal { mean, std }`, **truncated** to `mean ± 4·std` and to the factor's physical range
//!   `[lo, hi]` (e.g. a speed > 0), by rejection: draws outside are redrawn from the same stream
//!   (a truncated normal; the truncation is stated so that the support is bounded and every
//!   pass can be checked before the run);
//! - `Uniform { lo, hi }`;
//! - `Values(v)`: one of the listed values, each with the same probability.
//!
//! Draws come from the counter-based stream of (seed, purpose, realisation, slot)
//! (`noise::stream`): a uniform is the top 53 bits of one 64-bit word, a normal one Box–Muller
//! pair of words (its first value), a choice `⌊u·len⌋`. Each factor of a pass has its own
//! purpose and slot, so adding or fixing one factor never shifts another's draws (common
//! random numbers across the configurations of a factorial study).

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::RngCore;

use super::stream::standard_normals;

/// How many standard deviations a normal factor extends either side of its mean.
pub const NORMAL_TRUNCATION_SIGMAS: f64 = 4.0;

/// A fixed value or a distribution of one factor (module docs).
#[derive(Debug, Clone, PartialEq)]
pub enum Distribution {
    Fixed(f64),
    /// Normal, truncated to `[max(mean − 4·std, lo), min(mean + 4·std, hi)]`.
    Normal {
        mean: f64,
        std: f64,
        lo: f64,
        hi: f64,
    },
    Uniform {
        lo: f64,
        hi: f64,
    },
    Values(Vec<f64>),
}

/// 2⁻⁵³: the top 53 bits of a word as a multiple of the f64 spacing on [0, 1).
const TWO_POW_M53: f64 = 1.0 / (1u64 << 53) as f64;

impl Distribution {
    /// Whether every draw is the same value.
    pub fn is_fixed(&self) -> bool {
        match self {
            Self::Fixed(_) => true,
            Self::Normal { std, .. } => *std == 0.0,
            Self::Uniform { lo, hi } => lo == hi,
            Self::Values(v) => v.windows(2).all(|w| w[0] == w[1]),
        }
    }

    /// The value a configuration that holds this factor still uses: the fixed value, the
    /// mean of a normal, the midpoint of a uniform, the mean of the listed values.
    pub fn nominal(&self) -> f64 {
        match self {
            Self::Fixed(v) => *v,
            Self::Normal { mean, .. } => *mean,
            Self::Uniform { lo, hi } => 0.5 * (lo + hi),
            Self::Values(v) => v.iter().sum::<f64>() / v.len() as f64,
        }
    }

    /// The smallest and largest value a draw can take.
    pub fn support(&self) -> (f64, f64) {
        match self {
            Self::Fixed(v) => (*v, *v),
            Self::Normal { mean, std, lo, hi } => (
                (mean - NORMAL_TRUNCATION_SIGMAS * std).max(*lo),
                (mean + NORMAL_TRUNCATION_SIGMAS * std).min(*hi),
            ),
            Self::Uniform { lo, hi } => (*lo, *hi),
            Self::Values(v) => v
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                    (a.min(*x), b.max(*x))
                }),
        }
    }

    /// One draw from `rng` (module docs).
    ///
    /// # Panics
    /// If a normal's truncated support is empty (the study's validation rules it out) or a
    /// `Values` list is empty.
    pub fn draw(&self, rng: &mut ChaCha8Rng) -> f64 {
        match self {
            Self::Fixed(v) => *v,
            Self::Normal { mean, std, .. } => {
                let (lo, hi) = self.support();
                assert!(lo <= hi, "empty support of a truncated normal");
                if *std == 0.0 {
                    return *mean;
                }
                let mut z = [0.0; 1];
                loop {
                    standard_normals(rng, &mut z);
                    let x = mean + std * z[0];
                    if (lo..=hi).contains(&x) {
                        return x;
                    }
                }
            }
            Self::Uniform { lo, hi } => lo + (hi - lo) * uniform(rng),
            Self::Values(v) => {
                assert!(!v.is_empty(), "a choice among no values");
                let i = ((uniform(rng) * v.len() as f64) as usize).min(v.len() - 1);
                v[i]
            }
        }
    }
}

/// A uniform draw on [0, 1) from one word.
pub fn uniform(rng: &mut ChaCha8Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 * TWO_POW_M53
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::noise::stream::{Purpose, slot_stream};

    fn draws(d: &Distribution, n: u64) -> Vec<f64> {
        (0..n)
            .map(|r| d.draw(&mut slot_stream(1, Purpose::PassSpeed, r, 0)))
            .collect()
    }

    fn mean_var(x: &[f64]) -> (f64, f64) {
        let n = x.len() as f64;
        let m = x.iter().sum::<f64>() / n;
        (m, x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / n)
    }

    #[test]
    fn distributions_have_their_moments_and_support() {
        let n = 20_000;
        // Uniform [2, 6]: mean 4, variance 16/12.
        let (m, v) = mean_var(&draws(&Distribution::Uniform { lo: 2.0, hi: 6.0 }, n));
        assert!(
            (m - 4.0).abs() < 0.03 && (v - 16.0 / 12.0).abs() < 0.03,
            "{m} {v}"
        );
        // A normal far from its physical bound: mean and variance of the normal itself (the
        // ±4σ truncation removes 6e-5 of the mass).
        let normal = Distribution::Normal {
            mean: 120.0,
            std: 5.0,
            lo: 0.0,
            hi: f64::INFINITY,
        };
        let x = draws(&normal, n);
        let (m, v) = mean_var(&x);
        assert!(
            (m - 120.0).abs() < 0.12 && (v / 25.0 - 1.0).abs() < 0.04,
            "{m} {v}"
        );
        assert!(x.iter().all(|&s| (100.0..=140.0).contains(&s)));
        assert_eq!(normal.support(), (100.0, 140.0));
        // A normal cut by its physical bound: every draw inside it.
        let cut = Distribution::Normal {
            mean: 0.0,
            std: 1.0,
            lo: 0.0,
            hi: f64::INFINITY,
        };
        let x = draws(&cut, 2000);
        assert!(x.iter().all(|&s| (0.0..=4.0).contains(&s)));
        // Half-normal mean √(2/π).
        let (m, _) = mean_var(&x);
        assert!(
            (m - (2.0 / std::f64::consts::PI).sqrt()).abs() < 0.04,
            "{m}"
        );
        // Values: each about a third of the time.
        let x = draws(&Distribution::Values(vec![4.0, 5.0, 6.0]), 9000);
        for c in [4.0, 5.0, 6.0] {
            let k = x.iter().filter(|&&v| v == c).count();
            assert!((2800..3200).contains(&k), "{c}: {k}");
        }
        assert_eq!(Distribution::Values(vec![4.0, 5.0, 6.0]).nominal(), 5.0);
        assert!(Distribution::Fixed(3.0).is_fixed() && !normal.is_fixed());
        // The same address gives the same draw.
        let a = normal.draw(&mut slot_stream(9, Purpose::PassSpeed, 3, 2));
        let b = normal.draw(&mut slot_stream(9, Purpose::PassSpeed, 3, 2));
        assert_eq!(a, b);
    }
}
