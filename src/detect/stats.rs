//! Detection statistics (DESIGN.md §4): the null threshold, POD with its Clopper–Pearson
//! interval, the minimum detectable damage d90 and d90/95, and per-scenario summaries.
//!
//! **Threshold.** With null damage indicators X₁ … Xₙ (healthy vs healthy) and false-alarm
//! rate α, τ = X₍ₖ₎, the k-th smallest, with the conformal rank
//!
//! ```text
//! k = ⌈(1 − α)(n + 1)⌉          (τ = +∞ when k > n)
//! ```
//!
//! and a pass is *detected* when DI > τ. For a new null DI exchangeable with the n null
//! draws, P(DI > X₍ₖ₎) = (n + 1 − k)/(n + 1) ≤ α (continuous DIs; ties only lower it) —
//! Vovk, Gammerman & Shafer 2005, *Algorithmic Learning in a Random World*, §2.1; Lei et al.
//! 2018, JASA 113, 1094, Lemma 1. The usual interpolated quantile (numpy's default) gives a
//! realised rate slightly *above* α for small n; this one never does.
//!
//! **POD** = k/n with the exact (Clopper & Pearson 1934, Biometrika 26, 404) interval
//! at confidence 1 − γ: lower = B⁻¹(γ/2; k, n − k + 1), upper = B⁻¹(1 − γ/2; k + 1, n − k),
//! B⁻¹ the Beta quantile; lower = 0 when k = 0, upper = 1 when k = n.
//!
//! **d90** (the a90 of MIL-HDBK-1823A, 2009, §5): on an ascending grid of damage levels
//! d₀ < d₁ < …, with POD values p₀, p₁, …, let i be the first index with pᵢ ≥ 0.9. Then
//! d90 = d₀ if i = 0, else the linear interpolation d_{i−1} + (0.9 − p_{i−1})(dᵢ − d_{i−1}) /
//! (pᵢ − p_{i−1}) between the two grid points bracketing that first crossing; none when no
//! pᵢ ≥ 0.9. d90/95 applies the same rule to the 95 % lower bounds (a90/95). A study's
//! summary reads it on the *damaged* levels only ([`crossing_on_damage_grid`]): the healthy
//! control is never a bracket, a first damaged level that already reaches 0.9 gives
//! `below_grid` (no value, the level as the bound) and a grid that never reaches it
//! `above_grid`.
//!
//! **Summaries** use numpy's default quantile (Hyndman & Fan 1996 type 7, linear
//! interpolation): h = (n − 1)p, Q = x₍⌊h⌋₎ + (h − ⌊h⌋)(x₍⌊h⌋+1₎ − x₍⌊h⌋₎), 0-based order
//! statistics. All sums run serially in index order.

/// The POD level that defines the minimum detectable damage (MIL-HDBK-1823A, 2009: a90).
pub const POD_TARGET: f64 = 0.9;

/// The confidence of the POD interval (MIL-HDBK-1823A, 2009: the "95" of a90/95).
pub const POD_CONFIDENCE: f64 = 0.95;

/// The conformal rank k = ⌈p(n + 1)⌉ (1-based), computed so that a product p(n + 1) that is
/// an integer up to rounding (e.g. 0.95 · 20) is not pushed up by one.
fn conformal_rank(p: f64, n: usize) -> usize {
    let x = p * (n + 1) as f64;
    let nearest = x.round();
    // Within a few ulps of an integer: p·(n+1) is that integer in exact arithmetic.
    if (x - nearest).abs() <= 8.0 * f64::EPSILON * x.max(1.0) {
        nearest as usize
    } else {
        x.ceil() as usize
    }
}

/// The empirical p-quantile used for the detection threshold: the order statistic of
/// conformal rank k = ⌈p(n + 1)⌉ (1-based) of `values` (in any order), or +∞ when k > n
/// (too few values to guarantee the rate; see [`min_null_samples`]); −∞ when k = 0 (p = 0).
///
/// With p = 1 − α and `values` the null DIs, a new null DI exceeds the result with
/// probability (n + 1 − k)/(n + 1) ≤ α (module docs). Units: those of `values`.
///
/// ```
/// use driveby::detect::stats::empirical_quantile;
/// // n = 19, p = 0.95: k = ⌈0.95 · 20⌉ = 19 → the largest value.
/// let v: Vec<f64> = (1..=19).map(f64::from).collect();
/// assert_eq!(empirical_quantile(&v, 0.95), 19.0);
/// ```
///
/// # Panics
/// If `p` is outside [0, 1] or a value is NaN.
pub fn empirical_quantile(values: &[f64], p: f64) -> f64 {
    assert!(
        (0.0..=1.0).contains(&p),
        "empirical_quantile: p must be in [0, 1], got {p}"
    );
    assert!(
        values.iter().all(|v| !v.is_nan()),
        "empirical_quantile: NaN among the values"
    );
    let n = values.len();
    let k = conformal_rank(p, n);
    if k == 0 {
        return f64::NEG_INFINITY;
    }
    if k > n {
        return f64::INFINITY;
    }
    let mut copy = values.to_vec();
    let (_, kth, _) = copy.select_nth_unstable_by(k - 1, f64::total_cmp);
    *kth
}

/// The detection threshold τ at false-alarm rate `false_alarm_rate` = α ∈ (0, 1):
/// [`empirical_quantile`]`(null, 1 − α)`. Detected ⇔ DI > τ ([`is_detected`]).
///
/// # Panics
/// If α is outside (0, 1) or a null DI is NaN.
pub fn threshold(null: &[f64], false_alarm_rate: f64) -> f64 {
    assert!(
        false_alarm_rate > 0.0 && false_alarm_rate < 1.0,
        "threshold: false-alarm rate must be in (0, 1), got {false_alarm_rate}"
    );
    empirical_quantile(null, 1.0 - false_alarm_rate)
}

/// The detection rule: `di > threshold` (strict, as in the module docs).
pub fn is_detected(di: f64, threshold: f64) -> bool {
    di > threshold
}

/// The smallest number of null draws n for which [`threshold`] at rate α is finite
/// (k = ⌈(1 − α)(n + 1)⌉ ≤ n, i.e. n ≥ (1 − α)/α): 19 for α = 0.05, 99 for α = 0.01.
///
/// # Panics
/// If α is outside (0, 1).
pub fn min_null_samples(false_alarm_rate: f64) -> usize {
    assert!(
        false_alarm_rate > 0.0 && false_alarm_rate < 1.0,
        "min_null_samples: false-alarm rate must be in (0, 1), got {false_alarm_rate}"
    );
    let p = 1.0 - false_alarm_rate;
    // Start from the closed form, then settle the rounding with the rank itself.
    let mut n = ((p / false_alarm_rate).floor() as usize).saturating_sub(2);
    while conformal_rank(p, n) > n {
        n += 1;
    }
    n
}

/// The conformal p-value of `value` among null draws X₁ … Xₙ (sorted ascending):
/// p = (1 + #{i : Xᵢ ≥ value}) / (n + 1), the rank of `value` among the null draws and
/// itself, counted from the top. For a `value` exchangeable with the draws, P(p ≤ α) ≤ α
/// (Vovk, Gammerman & Shafer 2005, §2.1), and p ≤ α ⇔ `value` > [`threshold`]`(null, α)`
/// for a value tied with no draw: the two say the same thing, one as a decision and one as a
/// number. 1/(n + 1) is the smallest p-value n draws can give.
///
/// ```
/// use driveby::detect::stats::conformal_p_value;
/// let null = [1.0, 2.0, 3.0, 4.0];
/// assert_eq!(conformal_p_value(&null, 3.5), 0.4); // (1 + 1) / 5
/// assert_eq!(conformal_p_value(&null, 9.0), 0.2); // 1 / 5, the smallest
/// ```
///
/// # Panics
/// In debug builds, if `null_ascending` is not sorted ascending.
pub fn conformal_p_value(null_ascending: &[f64], value: f64) -> f64 {
    debug_assert!(
        null_ascending.windows(2).all(|w| w[0] <= w[1]),
        "conformal_p_value: the null draws must be sorted ascending"
    );
    let n = null_ascending.len();
    let at_least = n - null_ascending.partition_point(|&x| x < value);
    (1 + at_least) as f64 / (n + 1) as f64
}

/// The p-quantile of the Beta(a, b) distribution: the x ∈ [0, 1] with I_x(a, b) = p, by
/// bisection on statrs' regularised incomplete beta I_x (continued fraction), to a relative
/// width of 4ε in x. Slower than a Newton iteration but never fails to bracket.
///
/// Why not statrs' own inverse, `statrs::function::beta::inv_beta_reg` (AS 64 + Newton)?
/// Measured against the scipy values of `clopper_pearson_matches_scipy` it is less accurate
/// in the tails (k = 1, n = 1000: relative error 8.5e-12 on the upper bound against 2.8e-13
/// here; k = 9990, n = 10⁴: 7.5e-14 against 5.5e-15 on the lower), and it differs from this
/// bisection in the last bits of nearly every interval of a study (1976 of the 1998 bounds at
/// n = 1000, by up to 1.9e-11 relative), so switching would change every `pod_ci_low` /
/// `pod_ci_high` (and `d90_95`) already published, for a less accurate value (issue 8).
fn beta_quantile(a: f64, b: f64, p: f64) -> f64 {
    use statrs::function::beta::beta_reg;
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for _ in 0..2000 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi || hi - lo <= 4.0 * f64::EPSILON * hi {
            break;
        }
        if beta_reg(a, b, mid) < p {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The Clopper–Pearson ("exact") interval of a binomial proportion: `successes` out of
/// `trials` at two-sided `confidence` (0.95 for 95 %); returns (low, high) ⊂ [0, 1].
///
/// low = 0 when successes = 0, high = 1 when successes = trials, and (0, 1) when trials = 0
/// (no information). Otherwise with γ = 1 − confidence, low = B⁻¹(γ/2; k, n − k + 1) and
/// high = B⁻¹(1 − γ/2; k + 1, n − k) (module docs); the Beta quantile is a bisection on
/// the regularised incomplete beta, accurate to ~1e-12 relative against scipy for n ≤ 10⁴.
///
/// # Panics
/// If successes > trials or confidence is outside (0, 1).
pub fn clopper_pearson(successes: u64, trials: u64, confidence: f64) -> (f64, f64) {
    assert!(
        successes <= trials,
        "clopper_pearson: {successes} successes out of {trials} trials"
    );
    assert!(
        confidence > 0.0 && confidence < 1.0,
        "clopper_pearson: confidence must be in (0, 1), got {confidence}"
    );
    if trials == 0 {
        return (0.0, 1.0);
    }
    let (k, n) = (successes as f64, trials as f64);
    let gamma = 1.0 - confidence;
    let low = if successes == 0 {
        0.0
    } else {
        beta_quantile(k, n - k + 1.0, gamma / 2.0)
    };
    let high = if successes == trials {
        1.0
    } else {
        beta_quantile(k + 1.0, n - k, 1.0 - gamma / 2.0)
    };
    (low, high)
}

/// Probability of detection of one scenario with its 95 % Clopper–Pearson interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pod {
    /// Number of realisations detected (DI > τ).
    pub detections: u64,
    /// Number of realisations.
    pub trials: u64,
    /// detections / trials (NaN when trials = 0).
    pub pod: f64,
    /// Lower bound of the 95 % Clopper–Pearson interval.
    pub ci_low: f64,
    /// Upper bound of the 95 % Clopper–Pearson interval.
    pub ci_high: f64,
}

impl Pod {
    /// The POD of `detections` out of `trials` at [`POD_CONFIDENCE`].
    ///
    /// # Panics
    /// If detections > trials.
    pub fn from_counts(detections: u64, trials: u64) -> Self {
        let (ci_low, ci_high) = clopper_pearson(detections, trials, POD_CONFIDENCE);
        let pod = if trials == 0 {
            f64::NAN
        } else {
            detections as f64 / trials as f64
        };
        Self {
            detections,
            trials,
            pod,
            ci_low,
            ci_high,
        }
    }

    /// The POD of one scenario's damage indicators at threshold τ: detections are the DIs
    /// with DI > τ ([`is_detected`]), trials all of them; 95 % interval.
    pub fn of_indicators(di: &[f64], threshold: f64) -> Self {
        let detections = di.iter().filter(|&&d| is_detected(d, threshold)).count() as u64;
        Self::from_counts(detections, di.len() as u64)
    }
}

/// The first level at which `values` reaches `target`, linearly interpolated between the two
/// grid points that bracket the first crossing (the d90 rule of the module docs with a
/// general target); `levels[0]` when `values[0] ≥ target`; `None` when never reached or empty.
///
/// # Panics
/// If the lengths differ, `levels` is not strictly ascending, or a value is NaN.
pub fn first_crossing(levels: &[f64], values: &[f64], target: f64) -> Option<f64> {
    assert_eq!(
        levels.len(),
        values.len(),
        "first_crossing: levels vs values length"
    );
    assert!(
        levels.windows(2).all(|w| w[0] < w[1]),
        "first_crossing: levels must be strictly ascending, got {levels:?}"
    );
    assert!(
        values.iter().all(|v| !v.is_nan()),
        "first_crossing: NaN among the values"
    );
    let i = values.iter().position(|&v| v >= target)?;
    if i == 0 {
        return Some(levels[0]);
    }
    let (d0, d1) = (levels[i - 1], levels[i]);
    let (p0, p1) = (values[i - 1], values[i]);
    // p0 < target ≤ p1, so p1 − p0 > 0.
    Some(d0 + (target - p0) * (d1 - d0) / (p1 - p0))
}

/// The minimum detectable damage d90: the first damage level (units of `levels`, e.g. the
/// stiffness-loss fraction) at which `pod` reaches 0.9, by the rule of the module docs.
///
/// # Panics
/// As [`first_crossing`].
pub fn d90(levels: &[f64], pod: &[f64]) -> Option<f64> {
    first_crossing(levels, pod, POD_TARGET)
}

/// d90/95: [`d90`]'s rule applied to the 95 % lower confidence bounds of the POD.
///
/// # Panics
/// As [`first_crossing`].
pub fn d90_95(levels: &[f64], pod_ci_low: &[f64]) -> Option<f64> {
    first_crossing(levels, pod_ci_low, POD_TARGET)
}

/// How a [`GridCrossing`] relates to the damage grid it was read from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CrossingStatus {
    /// Two damaged grid levels bracket the first crossing; the value is interpolated between
    /// them.
    Interpolated,
    /// The smallest damaged level already reaches the target: the crossing is at or below
    /// it, and the grid says no more (left-censored).
    BelowGrid,
    /// No level of the grid reaches the target: the crossing is above the largest level
    /// (right-censored).
    AboveGrid,
}

impl CrossingStatus {
    /// The word written to `summary.parquet` (`d90_status`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Interpolated => "interpolated",
            Self::BelowGrid => "below_grid",
            Self::AboveGrid => "above_grid",
        }
    }
}

/// The first crossing of a POD target on a damage grid, honest about censoring: a value
/// only when two damaged grid levels bracket it, and the bracketing (or bounding) levels
/// always.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridCrossing {
    pub status: CrossingStatus,
    /// The interpolated crossing ([`CrossingStatus::Interpolated`] only).
    pub value: Option<f64>,
    /// The largest damaged level known to be below the crossing: the lower bracket, or the
    /// largest level of an [`CrossingStatus::AboveGrid`] grid; `None` below the grid.
    pub lower_level: Option<f64>,
    /// The smallest damaged level known to reach the target: the upper bracket, or the
    /// smallest level of a [`CrossingStatus::BelowGrid`] grid; `None` above the grid.
    pub upper_level: Option<f64>,
}

/// The first damaged level at which `values` reaches `target`, on the damaged levels of a
/// grid only: levels ≤ 0 (the healthy control, whose POD is the false-alarm rate) are left
/// out, so nothing is ever interpolated between the control and the first damaged level.
/// Interpolated linearly between the two damaged levels that bracket the first crossing
/// (the rule of [`first_crossing`]); [`CrossingStatus::BelowGrid`] when the smallest
/// damaged level already reaches it, [`CrossingStatus::AboveGrid`] when none does (or the
/// grid has no damaged level).
///
/// # Panics
/// As [`first_crossing`].
pub fn crossing_on_damage_grid(levels: &[f64], values: &[f64], target: f64) -> GridCrossing {
    let damaged = levels.iter().position(|&d| d > 0.0).unwrap_or(levels.len());
    let (levels, values) = (&levels[damaged..], &values[damaged..]);
    let Some(value) = first_crossing(levels, values, target) else {
        return GridCrossing {
            status: CrossingStatus::AboveGrid,
            value: None,
            lower_level: levels.last().copied(),
            upper_level: None,
        };
    };
    // The first crossing i: values[i − 1] < target ≤ values[i] when i ≥ 1.
    match values.iter().position(|&p| p >= target) {
        Some(i) if i > 0 => GridCrossing {
            status: CrossingStatus::Interpolated,
            value: Some(value),
            lower_level: Some(levels[i - 1]),
            upper_level: Some(levels[i]),
        },
        _ => GridCrossing {
            status: CrossingStatus::BelowGrid,
            value: None,
            lower_level: None,
            upper_level: Some(levels[0]),
        },
    }
}

/// Sample statistics of one scenario's damage indicators (units of the values).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    /// Arithmetic mean.
    pub mean: f64,
    /// Sample standard deviation, divisor n − 1 (NaN when n < 2).
    pub std: f64,
    /// 5 % quantile (type 7, linear interpolation).
    pub p05: f64,
    /// Median (type 7).
    pub p50: f64,
    /// 95 % quantile (type 7).
    pub p95: f64,
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
}

/// The type-7 (linear interpolation, numpy's default) p-quantile of values already sorted
/// ascending: h = (n − 1)p, x₍⌊h⌋₎ + (h − ⌊h⌋)(x₍⌊h⌋+1₎ − x₍⌊h⌋₎). NaN when empty.
///
/// # Panics
/// If `p` is outside [0, 1].
pub fn quantile_linear_sorted(sorted: &[f64], p: f64) -> f64 {
    assert!(
        (0.0..=1.0).contains(&p),
        "quantile_linear_sorted: p must be in [0, 1], got {p}"
    );
    let n = sorted.len();
    if n == 0 {
        return f64::NAN;
    }
    let h = (n - 1) as f64 * p;
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(n - 1);
    let frac = h - lo as f64;
    sorted[lo] + frac * (sorted[hi] - sorted[lo])
}

/// Mean, sample std (n − 1), type-7 5/50/95 % quantiles, min and max of `values`; all NaN
/// when empty. Serial, index-order sums (deterministic).
///
/// # Panics
/// If a value is NaN.
pub fn summarize(values: &[f64]) -> Summary {
    assert!(
        values.iter().all(|v| !v.is_nan()),
        "summarize: NaN among the values"
    );
    let n = values.len();
    if n == 0 {
        return Summary {
            mean: f64::NAN,
            std: f64::NAN,
            p05: f64::NAN,
            p50: f64::NAN,
            p95: f64::NAN,
            min: f64::NAN,
            max: f64::NAN,
        };
    }
    let mean = values.iter().sum::<f64>() / n as f64;
    let std = if n < 2 {
        f64::NAN
    } else {
        (values.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1) as f64).sqrt()
    };
    let mut sorted = values.to_vec();
    sorted.sort_unstable_by(f64::total_cmp);
    Summary {
        mean,
        std,
        p05: quantile_linear_sorted(&sorted, 0.05),
        p50: quantile_linear_sorted(&sorted, 0.50),
        p95: quantile_linear_sorted(&sorted, 0.95),
        min: sorted[0],
        max: sorted[n - 1],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::noise::stream::{Purpose, unit_noise};

    fn close(what: &str, got: f64, want: f64, rel: f64) {
        let tol = rel * want.abs().max(1e-300);
        assert!(
            (got - want).abs() <= tol,
            "{what}: got {got:e}, expected {want:e}, difference {:e}, tolerance {tol:e}",
            (got - want).abs()
        );
    }

    #[test]
    fn conformal_quantile_hand_worked() {
        // Values 10, 20, …, 100 shuffled; n = 10.
        let v = [70.0, 10.0, 40.0, 100.0, 20.0, 90.0, 30.0, 60.0, 80.0, 50.0];
        // p = 0.5: k = ⌈5.5⌉ = 6 → 60. p = 0.8: k = ⌈8.8⌉ = 9 → 90.
        // p = 10/11 (exactly k = 10 up to rounding) → 100. p = 0.95: k = ⌈10.45⌉ = 11 > 10 → ∞.
        // p = 0: k = 0 → −∞. p = 0.05: k = ⌈0.55⌉ = 1 → 10.
        let cases = [
            (0.5, 60.0),
            (0.8, 90.0),
            (10.0 / 11.0, 100.0),
            (0.95, f64::INFINITY),
            (0.0, f64::NEG_INFINITY),
            (0.05, 10.0),
        ];
        for (p, want) in cases {
            assert_eq!(empirical_quantile(&v, p), want, "p = {p}");
        }
        // n = 19, α = 0.05: k = 19 → the maximum; n = 1000: k = ⌈950.95⌉ = 951.
        let v19: Vec<f64> = (1..=19).rev().map(f64::from).collect();
        assert_eq!(threshold(&v19, 0.05), 19.0);
        let v1000: Vec<f64> = (1..=1000).map(f64::from).collect();
        assert_eq!(threshold(&v1000, 0.05), 951.0);
        // n = 99, α = 0.01 and 0.05: k = 99 and 95 exactly (products that are integers).
        let v99: Vec<f64> = (1..=99).map(f64::from).collect();
        assert_eq!(threshold(&v99, 0.01), 99.0);
        assert_eq!(threshold(&v99, 0.05), 95.0);
        assert_eq!(threshold(&[], 0.05), f64::INFINITY);
    }

    #[test]
    fn min_null_samples_matches_the_rank() {
        for (alpha, want) in [(0.05, 19), (0.01, 99), (0.1, 9), (0.5, 1), (0.2, 4)] {
            let n = min_null_samples(alpha);
            assert_eq!(n, want, "α = {alpha}");
            let v: Vec<f64> = (0..n).map(|i| i as f64).collect();
            assert!(threshold(&v, alpha).is_finite(), "α = {alpha}, n = {n}");
            let v: Vec<f64> = (0..n - 1).map(|i| i as f64).collect();
            assert!(
                threshold(&v, alpha).is_infinite(),
                "α = {alpha}, n = {}",
                n - 1
            );
        }
    }

    #[test]
    fn p_value_at_most_alpha_is_the_threshold_decision() {
        for (n, alpha) in [(19usize, 0.05), (25, 0.05), (99, 0.01), (40, 0.1), (7, 0.3)] {
            let mut null: Vec<f64> = (0..n).map(|i| ((i * 37) % n) as f64 + 0.5).collect();
            let tau = threshold(&null, alpha);
            null.sort_by(f64::total_cmp);
            for k in 0..=4 * n {
                let value = k as f64 / 4.0 + 0.125; // never tied with a draw
                let p = conformal_p_value(&null, value);
                assert_eq!(
                    p <= alpha,
                    is_detected(value, tau),
                    "n = {n}, α = {alpha}, value {value}: p = {p}, τ = {tau}"
                );
            }
        }
    }

    /// Monte Carlo: n null draws set τ, a fresh null draw is tested, R repetitions. The
    /// realised false-alarm count must lie in the central 99.9 % binomial interval of its exact
    /// rate (n + 1 − k)/(n + 1) (interval from our Clopper–Pearson, checked against scipy
    /// below), and that rate must be ≤ α.
    #[test]
    fn realised_false_alarm_rate_is_within_its_binomial_interval() {
        let reps = 20_000usize;
        for (n, alpha) in [(19usize, 0.05), (30, 0.05), (99, 0.05), (200, 0.1)] {
            let k = conformal_rank(1.0 - alpha, n);
            let exact = (n + 1 - k) as f64 / (n + 1) as f64;
            assert!(
                exact <= alpha + 1e-15,
                "n = {n}: exact rate {exact} > α = {alpha}"
            );
            let mut alarms = 0u64;
            for r in 0..reps {
                // A continuous null distribution: exp(N(0,1)) (lognormal), any would do.
                let draws = unit_noise(n as u64, Purpose::NullHealthyNoise, r as u64, 0, n + 1);
                let null: Vec<f64> = draws[..n].iter().map(|z| z.exp()).collect();
                let tau = threshold(&null, alpha);
                if is_detected(draws[n].exp(), tau) {
                    alarms += 1;
                }
            }
            // The count is inside the 99.9 % interval iff the CP interval of the count
            // covers the true rate (test inversion); use CP at 99.9 %.
            let (lo, hi) = clopper_pearson(alarms, reps as u64, 0.999);
            assert!(
                lo <= exact && exact <= hi,
                "n = {n}, α = {alpha}: {alarms}/{reps} alarms = {}, 99.9 % CI [{lo}, {hi}] misses {exact}",
                alarms as f64 / reps as f64
            );
        }
    }

    /// Reference values from scipy 1.17.1 (numpy 2.4.6), γ = 1 − confidence:
    /// `lo = scipy.stats.beta.ppf(γ/2, k, n-k+1)`, `hi = scipy.stats.beta.ppf(1-γ/2, k+1, n-k)`.
    #[test]
    fn clopper_pearson_matches_scipy() {
        #[rustfmt::skip]
        let cases: [(u64, u64, f64, f64, f64); 15] = [
            (1, 10, 0.95, 0.0025285785444617865, 0.4450161170281954),
            (5, 10, 0.95, 0.18708602844739855, 0.8129139715526015),
            (9, 10, 0.95, 0.5549838829718046, 0.9974714214555382),
            (3, 20, 0.95, 0.032070937185463715, 0.37892682654531396),
            (17, 20, 0.95, 0.621073173454686, 0.9679290628145363),
            (12, 37, 0.95, 0.18013864805205668, 0.4978532835133968),
            (1, 1000, 0.95, 2.5317487491294065e-05, 0.005558924279826672),
            (50, 1000, 0.95, 0.03733539760466178, 0.06539048791549364),
            (500, 1000, 0.95, 0.468549172971792, 0.531450827028208),
            (950, 1000, 0.95, 0.9346095120845064, 0.9626646023953382),
            (999, 1000, 0.95, 0.9944410757201734, 0.9999746825125088),
            (5000, 10000, 0.95, 0.4901513805899805, 0.5098486194100196),
            (9990, 10000, 0.95, 0.9981617358657894, 0.9995203602762289),
            (7, 50, 0.99, 0.04246878737883438, 0.30910696596481874),
            (43, 50, 0.999, 0.6402095301792041, 0.9716894565859135),
        ];
        for (k, n, confidence, lo, hi) in cases {
            let (l, h) = clopper_pearson(k, n, confidence);
            close(&format!("low k={k} n={n}"), l, lo, 1e-11);
            close(&format!("high k={k} n={n}"), h, hi, 1e-11);
        }
    }

    #[test]
    fn clopper_pearson_edges() {
        // k = 0: lower 0, upper = 1 − (γ/2)^(1/n) in closed form; k = n: upper 1, lower (γ/2)^(1/n).
        for n in [1u64, 5, 100, 1000] {
            let closed = 0.025f64.powf(1.0 / n as f64);
            let (l, h) = clopper_pearson(0, n, 0.95);
            assert_eq!(l, 0.0);
            close(&format!("upper, k=0 n={n}"), h, 1.0 - closed, 1e-10);
            let (l, h) = clopper_pearson(n, n, 0.95);
            assert_eq!(h, 1.0);
            close(&format!("lower, k=n={n}"), l, closed, 1e-10);
        }
        assert_eq!(clopper_pearson(0, 0, 0.95), (0.0, 1.0));
    }

    #[test]
    fn pod_counts_and_interval() {
        // DI > 1 is detected (strictly: the 1.0 is not).
        let d = [2.0, 1.0, 3.0, 1.5, 0.5, 9.0, 1.1, 4.0, 1.01, 7.0];
        let p = Pod::of_indicators(&d, 1.0);
        assert_eq!((p.detections, p.trials), (8, 10));
        assert_eq!(p.pod, 0.8);
        let (lo, hi) = clopper_pearson(8, 10, 0.95);
        assert_eq!((p.ci_low, p.ci_high), (lo, hi));
        assert!(lo < 0.8 && 0.8 < hi);
        let empty = Pod::of_indicators(&[], 1.0);
        assert!(empty.pod.is_nan());
        assert_eq!((empty.ci_low, empty.ci_high), (0.0, 1.0));
    }

    #[test]
    fn d90_on_hand_made_curves() {
        let levels = [0.0, 0.01, 0.02, 0.03, 0.04];
        // Crosses between 0.02 (0.6) and 0.03 (1.0): 0.02 + (0.9 − 0.6)/(1.0 − 0.6)·0.01 = 0.0275.
        let got = d90(&levels, &[0.05, 0.2, 0.6, 1.0, 1.0]).unwrap();
        close("interpolated d90", got, 0.0275, 1e-12);
        // Exactly 0.9 on a grid point: that point.
        close(
            "on grid",
            d90(&levels, &[0.0, 0.5, 0.9, 0.95, 1.0]).unwrap(),
            0.02,
            1e-15,
        );
        // Already ≥ 0.9 at the first level.
        assert_eq!(d90(&levels, &[0.93, 0.95, 1.0, 1.0, 1.0]), Some(0.0));
        // Never reached.
        assert_eq!(d90(&levels, &[0.0, 0.1, 0.5, 0.8, 0.89]), None);
        assert_eq!(d90(&[], &[]), None);
        // Non-monotone: the FIRST crossing counts (0.01 → 0.02), not the later one.
        let got = d90(&levels, &[0.5, 0.7, 0.95, 0.85, 1.0]).unwrap();
        close(
            "first crossing",
            got,
            0.01 + (0.9 - 0.7) / (0.95 - 0.7) * 0.01,
            1e-12,
        );
        // d90/95 on lower bounds: crosses between 0.03 (0.8) and 0.04 (0.92): 0.03 + 0.1/0.12·0.01.
        let got = d90_95(&levels, &[0.0, 0.1, 0.5, 0.8, 0.92]).unwrap();
        close("d90/95", got, 0.03 + 0.1 / 0.12 * 0.01, 1e-12);
    }

    #[test]
    fn r13_d90_on_a_damage_grid_is_censored_not_extrapolated_into_the_control() {
        let levels = [0.0, 0.05, 0.10, 0.15];
        // quick at 0 % noise: the control at the false-alarm rate, the first damaged level
        // already at 1. The old rule printed 0 + 0.85/0.95 · 0.05 = 0.0447 (a number the
        // grid does not support); now: below the grid, bounded by 0.05.
        let c = crossing_on_damage_grid(&levels, &[0.05, 1.0, 1.0, 1.0], POD_TARGET);
        assert_eq!(c.status, CrossingStatus::BelowGrid);
        assert_eq!(
            (c.value, c.lower_level, c.upper_level),
            (None, None, Some(0.05))
        );
        // Bracketed by two damaged levels: 0.05 + (0.9 − 0.5)/(0.95 − 0.5) · 0.05.
        let c = crossing_on_damage_grid(&levels, &[0.05, 0.5, 0.95, 1.0], POD_TARGET);
        assert_eq!(c.status, CrossingStatus::Interpolated);
        close(
            "bracketed d90",
            c.value.unwrap(),
            0.05 + 0.4 / 0.45 * 0.05,
            1e-15,
        );
        assert_eq!((c.lower_level, c.upper_level), (Some(0.05), Some(0.10)));
        assert_eq!(c.status.name(), "interpolated");
        // Never reached: above the grid, bounded below by its largest level.
        let c = crossing_on_damage_grid(&levels, &[0.05, 0.2, 0.5, 0.89], POD_TARGET);
        assert_eq!(c.status, CrossingStatus::AboveGrid);
        assert_eq!(
            (c.value, c.lower_level, c.upper_level),
            (None, Some(0.15), None)
        );
        // A grid without the control: its first level is the first damaged level.
        let c = crossing_on_damage_grid(&levels[1..], &[0.95, 1.0, 1.0], POD_TARGET);
        assert_eq!(c.status, CrossingStatus::BelowGrid);
        // Only the control: nothing damaged reaches it.
        let c = crossing_on_damage_grid(&[0.0], &[0.05], POD_TARGET);
        assert_eq!((c.status, c.lower_level), (CrossingStatus::AboveGrid, None));
    }

    #[test]
    #[should_panic(expected = "strictly ascending")]
    fn d90_rejects_unsorted_levels() {
        d90(&[0.1, 0.0], &[0.0, 1.0]);
    }

    /// Reference values from numpy 2.4.6: `np.mean`, `np.std(ddof=1)`,
    /// `np.quantile(v, [0.05, 0.5, 0.95])` (default method 'linear'), `min`, `max`.
    #[test]
    fn summarize_matches_numpy() {
        let v1 = [0.3, 1.7, -2.2, 5.0, 0.0, 3.3, 2.9];
        #[rustfmt::skip]
        let v2 = [
            0.00184, 0.00071, 0.00233, 0.00102, 0.00149, 0.00095, 0.00311, 0.00127, 0.00088,
            0.00164, 0.00201, 0.00119, 0.00075, 0.00143, 0.00257, 0.00091, 0.00176, 0.00108,
            0.00132, 0.00222, 0.00066, 0.00154, 0.00189,
        ];
        #[rustfmt::skip]
        let cases: [(&[f64], [f64; 7]); 2] = [
            (&v1, [1.5714285714285714, 2.4095049876923444, -1.54, 1.7, 4.489999999999998, -2.2, 5.0]),
            (&v2, [0.0015030434782608696, 0.0006424769877917009, 0.000714, 0.00143,
                   0.0025459999999999997, 0.00066, 0.00311]),
        ];
        for (values, want) in cases {
            let s = summarize(values);
            let got = [s.mean, s.std, s.p05, s.p50, s.p95, s.min, s.max];
            let names = ["mean", "std", "p05", "p50", "p95", "min", "max"];
            for i in 0..7 {
                close(names[i], got[i], want[i], 1e-13);
            }
        }
    }

    #[test]
    fn summarize_small_cases() {
        let one = summarize(&[2.5]);
        assert!(one.std.is_nan());
        assert_eq!(
            (one.mean, one.p05, one.p50, one.p95, one.min, one.max),
            (2.5, 2.5, 2.5, 2.5, 2.5, 2.5)
        );
        assert!(summarize(&[]).mean.is_nan());
        // 1, 2, 3, 4: h(0.05) = 0.15 → 1.15; median 2.5; h(0.95) = 2.85 → 3.85.
        let s = summarize(&[4.0, 1.0, 3.0, 2.0]);
        close("p05", s.p05, 1.15, 1e-15);
        close("p50", s.p50, 2.5, 1e-15);
        close("p95", s.p95, 3.85, 1e-15);
        close("std", s.std, (5.0f64 / 3.0).sqrt(), 1e-15);
    }
}
