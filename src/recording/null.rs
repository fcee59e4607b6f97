//! The null distribution of the damage indicator, built from the baseline passes themselves,
//! so that the false-alarm rate is calibrated on the user's own fleet.
//!
//! With K baseline maps W₁ … W_K (window-restricted CWTs on the common grid) and their mean
//! W̄, a tested pass t scores DI_t = max |W̄ − W_t|. If t is healthy and exchangeable with the
//! baseline passes (pass-to-pass residuals eᵢ = yᵢ − μ independent and identically
//! distributed, covariance Σ), W̄ − W_t has covariance (1 + 1/K)·Σ. The null indicators are
//! the same statistic on passes that are healthy by construction:
//!
//! - **Leave-one-out** (always): pass i against the mean of the other K − 1,
//!   W(b̄₋ᵢ) − Wᵢ = K/(K − 1)·(W̄ − Wᵢ), covariance (1 + 1/(K − 1))·Σ;
//! - **Leave-two-out pairs** (opt-in, [`NullRule::WithPairs`], for a large fleet): pass i
//!   against the mean of the K − 2 passes other than i and j, W(b̄₋ᵢⱼ) − Wᵢ =
//!   K/(K − 2)·(W̄ − ((K − 1)/K)·Wᵢ − Wⱼ/K), covariance (1 + 1/(K − 2))·Σ.
//!
//! Each is **scaled to the tested pass's baseline size**, by √((1 + 1/K)/(1 + 1/(K − 1))) and
//! √((1 + 1/K)/(1 + 1/(K − 2))): then each null indicator has exactly the tested pass's null
//! distribution when the residuals are Gaussian (and very nearly otherwise; the factors are
//! 0.987 and 0.974 at K = 20). Without it a smaller baseline makes the null slightly larger
//! and the test slightly conservative.
//!
//! **Size rules.** The leave-one-out indicators are the independent information, one per
//! pass, so the rate α needs K ≥ [`min_baseline_passes`]`(α)`, the smallest n whose
//! conformal rank ⌈(1 − α)(n + 1)⌉ is at most n ([`crate::detect::stats::min_null_samples`];
//! at least 2): 19 at α = 0.05, 99 at 0.01. The realised false-alarm rate is then the
//! conformal (K + 1 − k)/(K + 1) ≤ α.
//!
//! **Why pairs are opt-in, and only from [`PAIRS_MIN_BASELINE`] passes.** The pairs reuse the
//! same K passes — pass i's own residual dominates every pair (i, j) — so they add almost no
//! information while the conformal rank treats the K(K − 1) values as that many draws: the
//! finite-sample margin is lost and the realised rate exceeds α. Measured at α = 0.05 over
//! 1500 synthetic fleets × 20 healthy tested passes each
//! (`cargo test --release --test tests far_experiment -- --ignored --nocapture`; 95 % intervals
//! ±0.0025): leave-one-out 0.0484, 0.0338, 0.0505, 0.0487, 0.0487, 0.0507 at K = 20, 30, 40,
//! 60, 100, 200 (the conformal values 0.0476, 0.0323, 0.0488, 0.0492, 0.0495, 0.0498); with
//! pairs 0.0645, 0.0557, 0.0527, 0.0511, 0.0520 at K = 30, 40, 60, 100, 200. From 100 passes
//! the excess is within the measurement's resolution; what pairs buy there is p-values finer
//! than 1/(K + 1). The pairs are every ordered (i, j) while K(K − 1) ≤ [`PAIRS_MAX`], beyond
//! that (i, i + d mod K) for d = 1 … ⌈PAIRS_MAX/K⌉.

use crate::detect::indicator::peak_of_combination;
use crate::detect::stats::min_null_samples;

/// The fewest baseline passes with which leave-two-out pairs may join the null distribution
/// (the module docs: below it they measurably raise the false-alarm rate).
pub const PAIRS_MIN_BASELINE: usize = 100;

/// The most leave-two-out pairs (bounds the cost at K · ⌈PAIRS_MAX/K⌉ peak searches).
pub const PAIRS_MAX: usize = 10_000;

/// Which null indicators to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum NullRule {
    /// Leave-one-out only: calibrated (the module docs).
    #[default]
    LeaveOneOut,
    /// Leave-one-out and leave-two-out pairs; needs [`PAIRS_MIN_BASELINE`] passes.
    WithPairs,
}

impl NullRule {
    /// `loo` or `loo+pairs`, as on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::LeaveOneOut => "loo",
            Self::WithPairs => "loo+pairs",
        }
    }
}

/// How a null indicator was formed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NullKind {
    LeaveOneOut,
    LeaveTwoOut,
}

impl NullKind {
    /// `loo` or `l2o`.
    pub fn name(self) -> &'static str {
        match self {
            Self::LeaveOneOut => "loo",
            Self::LeaveTwoOut => "l2o",
        }
    }
}

/// One null indicator: baseline pass `pass` against the mean of the baseline without it (and
/// without `other` for a pair), scaled to the tested passes' baseline size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NullIndicator {
    pub kind: NullKind,
    /// Index of the baseline pass scored.
    pub pass: usize,
    /// The second pass left out (pairs only).
    pub other: Option<usize>,
    /// The scaled indicator (units of the CWT coefficients).
    pub di: f64,
}

/// The fewest baseline passes for false-alarm rate α: the leave-one-out null must give a
/// finite conformal threshold, and a leave-one-out mean needs another pass.
///
/// # Panics
/// If α is outside (0, 1).
pub fn min_baseline_passes(false_alarm_rate: f64) -> usize {
    min_null_samples(false_alarm_rate).max(2)
}

/// The offsets d of the pairs (i, i + d mod K) used for K baseline passes under `rule`
/// (empty: no pairs).
///
/// # Panics
/// `WithPairs` with fewer than [`PAIRS_MIN_BASELINE`] passes ([`check_rule`] says so first).
pub fn pair_offsets(k: usize, rule: NullRule) -> std::ops::Range<usize> {
    match rule {
        NullRule::LeaveOneOut => 1..1,
        NullRule::WithPairs => {
            assert!(k >= PAIRS_MIN_BASELINE, "pair_offsets: {k} baseline passes");
            1..(k - 1).min(PAIRS_MAX.div_ceil(k)) + 1
        }
    }
}

/// Whether `rule` may be used with K baseline passes.
///
/// # Errors
/// Pairs with fewer than [`PAIRS_MIN_BASELINE`] passes, with the reason.
pub fn check_rule(k: usize, rule: NullRule) -> Result<(), String> {
    if rule == NullRule::WithPairs && k < PAIRS_MIN_BASELINE {
        return Err(format!(
            "--null loo+pairs needs at least {PAIRS_MIN_BASELINE} baseline passes, got {k}: with \
             fewer, leave-two-out pairs (which reuse the same passes) raise the realised \
             false-alarm rate above the one asked for (measured at α = 0.05: 0.0645 with 30 \
             passes, 0.0557 with 40); use --null loo"
        ));
    }
    Ok(())
}

/// The null indicators of K baseline maps: leave-one-out for every pass, then the pairs of
/// [`pair_offsets`] in (offset, pass) order.
///
/// `mean` is W̄ and `maps` the K maps, each `scales × width` (row-major, the CWT's units).
///
/// # Panics
/// If K < 2, or a length is not `scales × width` (K of them for `maps`).
pub fn null_indicators(
    mean: &[f64],
    maps: &[f64],
    scales: usize,
    width: usize,
    rule: NullRule,
) -> Vec<NullIndicator> {
    let len = scales * width;
    assert!(
        len > 0 && maps.len().is_multiple_of(len),
        "null_indicators: maps are not K × {scales} × {width}"
    );
    let k = maps.len() / len;
    assert!(k >= 2, "null_indicators: {k} baseline maps (at least 2)");
    let kf = k as f64;
    let map = |i: usize| &maps[i * len..(i + 1) * len];
    // √((1 + 1/K)/(1 + 1/(K − 1))) · K/(K − 1) = √((K + 1)/(K − 1)).
    let loo_scale = ((kf + 1.0) / (kf - 1.0)).sqrt();
    let mut out: Vec<NullIndicator> = (0..k)
        .map(|i| NullIndicator {
            kind: NullKind::LeaveOneOut,
            pass: i,
            other: None,
            di: loo_scale * peak_of_combination(Some(mean), &[(-1.0, map(i))], scales, width).value,
        })
        .collect();
    let offsets = pair_offsets(k, rule);
    if offsets.is_empty() {
        return out;
    }
    // K/(K − 2) · √((1 + 1/K)/(1 + 1/(K − 2))).
    let pair_scale = kf / (kf - 2.0) * ((kf + 1.0) * (kf - 2.0) / (kf * (kf - 1.0))).sqrt();
    let (wi, wj) = (-(kf - 1.0) / kf, -1.0 / kf);
    for d in offsets {
        for i in 0..k {
            let j = (i + d) % k;
            let peak =
                peak_of_combination(Some(mean), &[(wi, map(i)), (wj, map(j))], scales, width);
            out.push(NullIndicator {
                kind: NullKind::LeaveTwoOut,
                pass: i,
                other: Some(j),
                di: pair_scale * peak.value,
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The oracle: form each left-out mean explicitly and take max |mean − Wᵢ|.
    fn direct(maps: &[Vec<f64>], leave_out: &[usize], scored: usize) -> f64 {
        let len = maps[0].len();
        let kept: Vec<&Vec<f64>> = (0..maps.len())
            .filter(|i| !leave_out.contains(i))
            .map(|i| &maps[i])
            .collect();
        (0..len)
            .map(|e| {
                let m = kept.iter().map(|w| w[e]).sum::<f64>() / kept.len() as f64;
                (m - maps[scored][e]).abs()
            })
            .fold(0.0, f64::max)
    }

    #[test]
    fn leave_one_and_two_out_match_explicit_means() {
        let (scales, width) = (3, 17);
        for (k, rule) in [
            (2usize, NullRule::LeaveOneOut),
            (3, NullRule::LeaveOneOut),
            (5, NullRule::LeaveOneOut),
            (100, NullRule::WithPairs),
        ] {
            let maps: Vec<Vec<f64>> = (0..k)
                .map(|i| {
                    (0..scales * width)
                        .map(|e| ((i * 7919 + e * 104_729) % 1000) as f64 / 1000.0 - 0.5)
                        .collect()
                })
                .collect();
            let flat: Vec<f64> = maps.concat();
            let mean: Vec<f64> = (0..scales * width)
                .map(|e| maps.iter().map(|w| w[e]).sum::<f64>() / k as f64)
                .collect();
            let null = null_indicators(&mean, &flat, scales, width, rule);
            let kf = k as f64;
            for n in &null {
                let (want, scale) = match n.other {
                    None => (
                        direct(&maps, &[n.pass], n.pass),
                        ((1.0 + 1.0 / kf) / (1.0 + 1.0 / (kf - 1.0))).sqrt(),
                    ),
                    Some(j) => (
                        direct(&maps, &[n.pass, j], n.pass),
                        ((1.0 + 1.0 / kf) / (1.0 + 1.0 / (kf - 2.0))).sqrt(),
                    ),
                };
                let want = want * scale;
                assert!(
                    (n.di - want).abs() <= 1e-12 * want.max(1.0),
                    "K = {k}, {n:?}: got {}, want {want}",
                    n.di
                );
            }
            let loo = null
                .iter()
                .filter(|n| n.kind == NullKind::LeaveOneOut)
                .count();
            assert_eq!(loo, k);
            let pairs = null.len() - loo;
            let want = if rule == NullRule::WithPairs {
                k * (k - 1)
            } else {
                0
            };
            assert_eq!(pairs, want, "K = {k}");
            let only = null_indicators(&mean, &flat, scales, width, NullRule::LeaveOneOut);
            assert_eq!(only.len(), k);
        }
    }

    #[test]
    fn size_rules() {
        assert_eq!(min_baseline_passes(0.05), 19);
        assert_eq!(min_baseline_passes(0.01), 99);
        assert_eq!(min_baseline_passes(0.6), 2);
        assert_eq!(pair_offsets(100, NullRule::WithPairs), 1..100);
        assert_eq!(pair_offsets(101, NullRule::WithPairs), 1..101);
        assert_eq!(pair_offsets(200, NullRule::WithPairs), 1..51);
        assert!(pair_offsets(200, NullRule::LeaveOneOut).is_empty());
        assert!(
            check_rule(99, NullRule::WithPairs)
                .unwrap_err()
                .contains("at least 100")
        );
        assert!(
            check_rule(100, NullRule::WithPairs).is_ok()
                && check_rule(2, NullRule::LeaveOneOut).is_ok()
        );
    }
}
