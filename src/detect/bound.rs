//! The Neyman–Pearson bound: how well *any* detector that sees the difference signal can do
//! (issue 12, item 1).
//!
//! # The model
//!
//! A detection test compares the mean b̄ of K noisy healthy baseline passes with one noisy
//! tested pass t. Every rule we run — the CWT rule max |W(b̄) − W(t)|, the scan of
//! [`super::scan`] — is a function of the difference Δ = b̄ − t alone. With white Gaussian
//! measurement noise (DESIGN.md §4, `noise::measurement`) the samples Δᵢ are independent and
//!
//! ```text
//! H0 (tested pass healthy):  Δᵢ ~ N(0,  σ0ᵢ²),   σ0ᵢ² = σ_hᵢ²/K + σ_hᵢ²
//! H1 (tested pass damaged):  Δᵢ ~ N(sᵢ, σ1ᵢ²),   σ1ᵢ² = σ_hᵢ²/K + σ_dᵢ²,   s = y_h − y_d
//! ```
//!
//! with σ_h, σ_d the per-sample noise standard deviations of a healthy and of the damaged
//! pass ([`difference_sigma`]): ε·r(y) for the `std`/`rms`/`peak` references (one number
//! per signal), ε·|y(t)| for `pointwise`, a constant for an absolute noise level.
//!
//! By the Neyman–Pearson lemma (Neyman & Pearson 1933, Phil. Trans. R. Soc. A 231, 289) the
//! most powerful test of H0 against H1 at false-alarm rate α thresholds the log-likelihood
//! ratio L(Δ) = ln p1(Δ)/p0(Δ); its power is an upper bound on the POD of every rule that is
//! a function of Δ and has false-alarm rate ≤ α (including randomised thresholds: the NP
//! power β(α) is concave in α, so a threshold drawn from null samples, whose average
//! false-alarm rate is ᾱ, has average power ≤ β(ᾱ) by Jensen's inequality).
//!
//! **Equal variances (σ0ᵢ = σ1ᵢ = σᵢ: absolute noise, or ε = 0 in the damage's effect on
//! the noise scale).** L is linear in Δ — the matched filter Σ sᵢΔᵢ/σᵢ² — and Gaussian under
//! both hypotheses (Kay 1998, *Fundamentals of Statistical Signal Processing II*, §4.3,
//! Eq. 4.3–4.4; Van Trees 1968, *Detection, Estimation and Modulation Theory I*, §2.2):
//!
//! ```text
//! d² = Σ sᵢ²/σᵢ²                         (deflection, [`deflection`])
//! POD_opt = Q(Q⁻¹(α) − d)                ([`pod_matched_filter`]),   Q(x) = ½ erfc(x/√2)
//! ```
//!
//! **Unequal variances (the `std`, `rms`, `peak` and `pointwise` references).** There the
//! noise scale is a statistic of the *tested* signal, so σ1 ≠ σ0 and the closed form is **not**
//! a bound: a detector can also read the change of noise power, and max |W(Δ)| does grow with
//! it. The NP test is then quadratic and its power is computed exactly by
//! [`neyman_pearson`]: per sample, under hypothesis j (Δᵢ = μᵢ + σᵢ zᵢ, z standard normal),
//!
//! ```text
//! ℓᵢ = Δᵢ² aᵢ + Δᵢ sᵢ/σ1ᵢ² − sᵢ²/(2σ1ᵢ²) − ln(σ1ᵢ/σ0ᵢ),   aᵢ = (σ1ᵢ² − σ0ᵢ²)/(2σ0ᵢ²σ1ᵢ²)
//!    = Aᵢ zᵢ² + Bᵢ zᵢ + Cᵢ,   Aᵢ = aᵢσᵢ²,  Bᵢ = σᵢ(2aᵢμᵢ + sᵢ/σ1ᵢ²),  Cᵢ = ℓᵢ(μᵢ)
//! ```
//!
//! so L = Σ ℓᵢ is a generalised chi-square variable with characteristic function
//!
//! ```text
//! φ(t) = exp(it ΣCᵢ) Π (1 − 2itAᵢ)^(−1/2) exp(−t²Bᵢ² / (2(1 − 2itAᵢ)))
//! ```
//!
//! (the Gaussian integral E exp(it(Az² + Bz)), principal branch since Re(1 − 2itA) = 1 > 0;
//! Imhof 1961, Biometrika 48, 419), inverted by Gil-Pelaez (1951, Biometrika 38, 481):
//!
//! ```text
//! P(L > η) = ½ + (1/π) ∫₀^∞ Im[e^(−itη) φ(t)] / t dt
//! ```
//!
//! The threshold η solves P0(L > η) = α and POD_opt = P1(L > η). η is found by Newton's
//! method from the Gaussian guess mean + sd·Q⁻¹(α), the density
//! f(η) = (1/π) ∫₀^∞ Re[e^(−itη) φ(t)] dt coming from the same quadrature pass as P(L > η)
//! (three or four passes to |P − α| ≤ 10⁻¹⁴, where bracketing with Illinois regula falsi
//! took a dozen); when Newton does not settle within a few steps, or a step leaves ± one sd,
//! the bracketing search decides. When a Chernoff bound puts the miss probability P1(L ≤ η)
//! below 10⁻¹⁷, POD_opt is 1.0 to f64 precision and no quadrature is run: those are the
//! costly ones, η many sd below the damaged mean needs panels of width ∝ 1/|mean − η|. The integral runs in u = t·sd(L) over panels of width ≤ ½ and
//! ≤ 2/|mean − η|·sd (so each panel holds at most a third of an oscillation), 20-point
//! Gauss–Legendre each, until |φ| < 10⁻¹⁶; samples that share the same Aᵢ (every sample, for
//! a per-signal reference) are summed into one term, so a `std`/`rms`/`peak` bound costs
//! O(1) per evaluation of φ after an O(N log N) set-up, a `pointwise` one O(N). When all
//! samples share one A and there are fewer than 40 of them, φ decays only like |t|^(−N/2)
//! and L is instead one scaled noncentral χ²_N, summed as a Poisson mixture of central χ²
//! distribution functions (exact to the incomplete gamma's accuracy).
//!
//! What this means for the engine: with a per-signal reference the information in the noise
//! power does not fade with ε (σ1/σ0 does not depend on ε), so as ε grows the exact bound
//! tends to the POD of a pure variance test, not to α. For N = 2000 samples, K = 1 and
//! r_d/r_h = 1.01 that floor is 0.0928 at α = 0.05 (test
//! `pure_variance_change_matches_chi_square`). That is a property of the noise model (the
//! sensor noise "knows" the damaged signal's σ), not of drive-by monitoring; the invariant
//! POD_MC ≤ POD_opt must use [`neyman_pearson`], while the figure that describes the
//! physics is [`pod_matched_filter`] with absolute noise.
//!
//! **Singular cases.** A sample with σ0ᵢ = 0 or σ1ᵢ = 0 that is not identically zero under
//! both hypotheses separates them perfectly: POD_opt = 1 ([`NpMethod::Singular`]); for
//! `pointwise` noise that happens wherever y_h(t) = 0 exactly, and nearly wherever it is
//! small, so that bound is ≈ 1 and uninformative.
//!
//! **Which samples.** Pass every sample the rule can see: a CWT coefficient over the
//! analysis window depends on the signal up to the wavelet's support beyond the window, so
//! the window alone does not give a valid bound for the CWT rule; the window widened by the
//! largest wavelet's support (the *reach* the engine uses, `study::run::passes::reach`)
//! does, and is the tightest bound on the rule's own data (the whole record bounds a
//! detector that reads more).
//!
//! # A detector that knows every pass's draws (variability studies)
//!
//! In a variability study (`study::variability`) each realisation r has its own draws ω_r
//! (speeds, vehicles, temperatures, rail profiles of its K baseline passes and its tested
//! pass). The clairvoyant detector knows ω_r and the damage and faces only the sensor noise:
//! conditional on ω_r it tests two simple hypotheses — the tested pass healthy or damaged,
//! with the same draws — whose difference signals differ by the known
//! s_r = y_test,healthy − y_test,damaged, in white Gaussian noise of the known per-sample σ of
//! Δ (the K baseline passes' and the tested pass's own noise amplitudes). With equal variances
//! its likelihood ratio is Λ_r = exp(d_r z − d_r²/2), z the whitened matched-filter statistic
//! (N(0, 1) under H0, N(d_r, 1) under H1), d_r = ‖s_r/σ‖ its deflection.
//!
//! Over realisations (ω drawn from the study's distributions, uniformly over the R realised
//! ones) the most powerful test at mean false-alarm rate α is, by the Neyman–Pearson lemma
//! applied to the joint density of (ω, Δ) — ω has the same law under both hypotheses, so
//! the likelihood ratio is Λ_r itself — Λ_r > λ with **one common λ**. Its false-alarm rate in
//! realisation r is α_r = P0(d_r z − d_r²/2 > ln λ), i.e.
//!
//! ```text
//! Q⁻¹(α_r) = (ln λ + d_r²/2)/d_r,     mean_r α_r = α  (λ by bisection on ln λ),
//! POD_opt = mean_r Q(Q⁻¹(α_r) − d_r)                  ([`pod_known_draws`])
//! ```
//!
//! Spending false alarms where d_r is large is what the common λ does; it is the maximum of
//! mean_r Q(Q⁻¹(α_r) − d_r) over every allocation with mean α_r = α (the Lagrange condition
//! of that maximum is exactly the common λ, and each term is concave in α_r), so it is at
//! least the equal allocation mean_r Q(Q⁻¹(α) − d_r), and with one d for every realisation
//! both are Q(Q⁻¹(α) − d). A realisation with d_r = 0 has Λ_r ≡ 1: it is rejected when λ < 1,
//! never when λ > 1, and at λ = 1 with the probability that makes the mean α (a randomised
//! test); one with d_r = ∞ (noise level 0) is detected with no false alarm. Any detector that
//! sees less (the CWT rule, the scan: no draws, no damage) has a POD at most POD_opt at its
//! own false-alarm rate. With a signal-dependent noise scale (`std`, `rms`, `peak`,
//! `pointwise`) the variances differ between the hypotheses and this closed form is the
//! clairvoyant matched filter's POD, not a bound (as for [`pod_matched_filter`]).
use super::stats::d90;

/// Q(x) = P(Z > x) for Z ~ N(0, 1), the Gaussian tail: ½ erfc(x/√2), with erfc from the
/// `libm` crate (a port of fdlibm's `s_erf.c`, Sun Microsystems 1993: error < 1 ulp; statrs'
/// erfc was measured 1e−10 relative off scipy at x = 0.5), accurate in relative terms deep
/// into the upper tail: Q(37) ≈ 5.7e−300.
///
/// ```
/// use driveby::detect::bound::q_function;
/// assert!((q_function(1.0) - 0.15865525393145707).abs() < 1e-16);
/// ```
pub fn q_function(x: f64) -> f64 {
    0.5 * libm::erfc(x / std::f64::consts::SQRT_2)
}

/// Q⁻¹(p), the x with Q(x) = p: √2·erfc⁻¹(2p) (statrs' erfc⁻¹, Boost's rational
/// approximations) polished by one Newton step on Q(x) = p, x ← x + (Q(x) − p)/φ(x), so
/// that it inverts [`q_function`] to the last bits; +∞ at p = 0 and −∞ at p = 1.
/// Q⁻¹(0.05) = 1.6448536269514726 ≈ Φ⁻¹(0.95) = 1.6448536269514722 (0.05 and 0.95 are not
/// exact complements in f64).
///
/// # Panics
/// If p is outside [0, 1] or NaN.
pub fn inverse_q_function(p: f64) -> f64 {
    assert!(
        (0.0..=1.0).contains(&p),
        "inverse_q_function: p must be in [0, 1], got {p}"
    );
    let x = std::f64::consts::SQRT_2 * statrs::function::erf::erfc_inv(2.0 * p);
    if !x.is_finite() {
        return x;
    }
    let density = (-0.5 * x * x).exp() / (2.0 * std::f64::consts::PI).sqrt();
    if density > 0.0 {
        x + (q_function(x) - p) / density
    } else {
        x
    }
}

/// The standard deviation of one sample of the difference Δ = b̄ − t between the mean of
/// `baseline_passes` = K baseline passes, each with noise σ `baseline_sigma`, and one
/// tested pass with noise σ `test_sigma`: √(σ_b²/K + σ_t²). Units of the signal (m/s²).
///
/// Under H0 both σ are the healthy pass's; under H1 `test_sigma` is the damaged pass's.
///
/// # Panics
/// If `baseline_passes` is 0.
pub fn difference_sigma(baseline_sigma: f64, test_sigma: f64, baseline_passes: usize) -> f64 {
    assert!(
        baseline_passes > 0,
        "difference_sigma: at least one baseline pass"
    );
    (baseline_sigma * baseline_sigma / baseline_passes as f64 + test_sigma * test_sigma).sqrt()
}

/// The deflection d = √(Σ sᵢ²/σᵢ²) of a known difference signal `signal` (s, signal units)
/// in white Gaussian noise of per-sample standard deviation `sigma` (same units); with
/// `sigma.len() == 1` that one σ serves every sample. A sample with σᵢ = 0 contributes 0 when
/// sᵢ = 0 and makes d = ∞ otherwise. Summed serially in index order.
///
/// # Panics
/// If `sigma` has neither 1 nor `signal.len()` values, or a σ is negative or NaN.
pub fn deflection(signal: &[f64], sigma: &[f64]) -> f64 {
    assert!(
        sigma.len() == 1 || sigma.len() == signal.len(),
        "deflection: {} sigmas for {} samples",
        sigma.len(),
        signal.len()
    );
    assert!(
        sigma.iter().all(|s| *s >= 0.0),
        "deflection: sigma must be ≥ 0 (and not NaN)"
    );
    let sigma_at = |i: usize| if sigma.len() == 1 { sigma[0] } else { sigma[i] };
    let mut sum = 0.0;
    for (i, &s) in signal.iter().enumerate() {
        if s != 0.0 {
            let ratio = s / sigma_at(i);
            sum += ratio * ratio;
        }
    }
    sum.sqrt()
}

/// The POD of the matched filter at false-alarm rate α with deflection d: Q(Q⁻¹(α) − d)
/// (module docs) — the Neyman–Pearson optimum when the noise variance is the same under both
/// hypotheses. α at d = 0; 1 at d = ∞.
///
/// ```
/// use driveby::detect::bound::pod_matched_filter;
/// // d = Q⁻¹(0.05) − Q⁻¹(0.9) = 1.6449 + 1.2816 gives POD 0.9 at α = 0.05.
/// let pod = pod_matched_filter(0.05, 1.6448536269514729 + 1.2815515655446004);
/// assert!((pod - 0.9).abs() < 1e-14);
/// ```
///
/// # Panics
/// If α is outside (0, 1) or d is negative or NaN.
pub fn pod_matched_filter(false_alarm_rate: f64, deflection: f64) -> f64 {
    assert!(
        false_alarm_rate > 0.0 && false_alarm_rate < 1.0,
        "pod_matched_filter: false-alarm rate must be in (0, 1), got {false_alarm_rate}"
    );
    assert!(
        deflection >= 0.0,
        "pod_matched_filter: deflection must be ≥ 0, got {deflection}"
    );
    q_function(inverse_q_function(false_alarm_rate) - deflection)
}

/// The POD of the detector that knows every realisation's draws (module docs, "A detector
/// that knows every pass's draws"): the likelihood ratio exp(d_r z − d_r²/2) of each
/// realisation's deflection d_r (`deflections`, one per realisation, each ≥ 0, +∞ allowed)
/// thresholded at one common λ chosen so that the mean false-alarm rate over the
/// realisations is `false_alarm_rate`; POD = mean_r Q(Q⁻¹(α_r) − d_r). ln λ is found by
/// bisection to the last bit; realisations with d_r = 0 are randomised at λ = 1 when the
/// mean needs it. 1 when even rejecting every realisation with d_r < ∞ keeps the mean
/// false-alarm rate below α.
///
/// ```
/// use driveby::detect::bound::{pod_known_draws, pod_matched_filter};
/// // One deflection for every realisation: the matched filter's Q(Q⁻¹(α) − d).
/// let pod = pod_known_draws(0.05, &[2.0; 5]);
/// assert!((pod - pod_matched_filter(0.05, 2.0)).abs() < 1e-12);
/// ```
///
/// # Panics
/// If α is outside (0, 1), `deflections` is empty, or a deflection is negative or NaN.
pub fn pod_known_draws(false_alarm_rate: f64, deflections: &[f64]) -> f64 {
    let alpha = false_alarm_rate;
    assert!(
        alpha > 0.0 && alpha < 1.0,
        "pod_known_draws: false-alarm rate must be in (0, 1), got {alpha}"
    );
    assert!(!deflections.is_empty(), "pod_known_draws: no realisations");
    assert!(
        deflections.iter().all(|d| *d >= 0.0),
        "pod_known_draws: deflections must be ≥ 0 (and not NaN)"
    );
    let n = deflections.len() as f64;
    let finite: Vec<f64> = deflections
        .iter()
        .copied()
        .filter(|d| *d > 0.0 && d.is_finite())
        .collect();
    let zeros = deflections.iter().filter(|d| **d == 0.0).count() as f64;
    let certain = deflections.iter().filter(|d| d.is_infinite()).count() as f64;
    // Σ α_r and Σ POD_r over the finite positive deflections at t = ln λ.
    let false_alarms = |t: f64| {
        finite
            .iter()
            .map(|&d| q_function(t / d + d / 2.0))
            .sum::<f64>()
    };
    let detections = |t: f64| {
        finite
            .iter()
            .map(|&d| q_function(t / d - d / 2.0))
            .sum::<f64>()
    };
    let target = n * alpha;
    if target >= finite.len() as f64 + zeros {
        // Rejecting everything that is not certain still leaves false alarms to spend.
        return 1.0;
    }
    let at_zero = false_alarms(0.0);
    // The share g of the d = 0 realisations rejected, and t.
    let (t, g) = if zeros > 0.0 && at_zero <= target && target <= at_zero + zeros {
        (0.0, (target - at_zero) / zeros)
    } else if target < at_zero {
        // λ > 1: no d = 0 realisation is rejected; Σ α_r(t) = target on t > 0.
        (bisect(&false_alarms, target, 0.0), 0.0)
    } else {
        // λ < 1: every d = 0 realisation is rejected; Σ α_r(t) = target − zeros on t < 0.
        (bisect(&false_alarms, target - zeros, 0.0), 1.0)
    };
    (detections(t) + zeros * g + certain) / n
}

/// The area under the ROC of the detector that knows every realisation's draws
/// ([`pod_known_draws`]): P(ℓ₁ > ℓ₀) for the log-likelihood ratio ℓ of a damaged pass in one
/// realisation and of a healthy pass in an independent one (each uniform over the
/// realisations). ℓ = d z − d²/2 is N(d²/2, d²) under H1 and N(−d²/2, d²) under H0, so a pair
/// (d₁, d₀) contributes Φ(√(d₁² + d₀²)/2) (½ when both are 0, 1 when either is ∞); Φ(d/√2)
/// for one d. O(R²).
///
/// # Panics
/// If `deflections` is empty or a deflection is negative or NaN.
pub fn auc_known_draws(deflections: &[f64]) -> f64 {
    assert!(!deflections.is_empty(), "auc_known_draws: no realisations");
    assert!(
        deflections.iter().all(|d| *d >= 0.0),
        "auc_known_draws: deflections must be ≥ 0 (and not NaN)"
    );
    let mut sum = 0.0;
    for &d1 in deflections {
        for &d0 in deflections {
            sum += q_function(-d1.hypot(d0) / 2.0);
        }
    }
    sum / (deflections.len() * deflections.len()) as f64
}

/// The t with `f(t) = target` for a continuous decreasing `f`, starting the bracket at
/// `from` and doubling outwards; bisected to 10⁻¹⁵ of max(1, |t|) (or until the bracket
/// stops shrinking).
fn bisect(f: &dyn Fn(f64) -> f64, target: f64, from: f64) -> f64 {
    let (mut lo, mut hi) = (from, from);
    let mut step = 1.0;
    while f(hi) > target && step < 1e300 {
        hi = from + step;
        step *= 2.0;
    }
    step = 1.0;
    while f(lo) < target && step < 1e300 {
        lo = from - step;
        step *= 2.0;
    }
    loop {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi || hi - lo <= 1e-15 * mid.abs().max(1.0) {
            return mid;
        }
        if f(mid) > target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
}

/// d90 of the matched-filter bound over an ascending damage grid: [`d90`] (the first
/// crossing of POD 0.9, linearly interpolated between grid points) applied to
/// [`pod_matched_filter`]`(α, dₖ)` at each level's deflection dₖ. Units of `levels`.
///
/// # Panics
/// As [`d90`] and [`pod_matched_filter`].
pub fn d90_matched_filter(
    levels: &[f64],
    deflections: &[f64],
    false_alarm_rate: f64,
) -> Option<f64> {
    let pods: Vec<f64> = deflections
        .iter()
        .map(|&d| pod_matched_filter(false_alarm_rate, d))
        .collect();
    d90(levels, &pods)
}

/// Why [`neyman_pearson`] could not give a bound.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BoundError {
    /// A sample's mean difference or a standard deviation is not finite, or a σ is negative.
    #[error(
        "sample {index}: mean difference {mean}, σ0 {sigma_null}, σ1 {sigma_damaged} \
         (finite means and finite σ ≥ 0 are needed)"
    )]
    InvalidSample {
        /// Index of the sample.
        index: usize,
        /// Its mean difference sᵢ.
        mean: f64,
        /// Its standard deviation under H0.
        sigma_null: f64,
        /// Its standard deviation under H1.
        sigma_damaged: f64,
    },
    /// The Gil-Pelaez integral did not reach |φ| < 10⁻¹⁶ within the panel budget (a few
    /// samples with a very large variance ratio make L far from Gaussian).
    #[error(
        "the characteristic function had not decayed (|φ| = {envelope:e}) after {panels} \
         panels, at u = {u}"
    )]
    QuadratureNotConverged {
        /// Panels integrated.
        panels: usize,
        /// Where the integration stopped, in units of 1/sd(L).
        u: f64,
        /// |φ| there.
        envelope: f64,
    },
    /// The threshold η with P0(L > η) = α was not found.
    #[error("no log-likelihood threshold with false-alarm rate {false_alarm_rate} found: {why}")]
    ThresholdNotFound {
        /// The requested α.
        false_alarm_rate: f64,
        /// Where the search failed.
        why: String,
    },
}

/// How [`neyman_pearson`] computed its bound.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NpMethod {
    /// σ0ᵢ = σ1ᵢ for every sample: the closed form Q(Q⁻¹(α) − d), exact.
    EqualVariance,
    /// Unequal variances: the generalised chi-square distribution of L by Gil-Pelaez
    /// inversion, exact up to the quadrature.
    GeneralisedChiSquare,
    /// A sample with σ = 0 under one hypothesis and a nonzero value or σ under the other:
    /// the hypotheses are mutually singular, POD_opt = 1.
    Singular,
}

/// The Neyman–Pearson bound of one scenario.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NeymanPearson {
    /// POD of the most powerful test at the requested false-alarm rate, in [α, 1].
    pub pod: f64,
    /// The mean-only deflection √(Σ sᵢ²/σ0ᵢ²) (σ of the null hypothesis).
    pub deflection: f64,
    /// The log-likelihood-ratio threshold η of the NP test (NaN when singular).
    pub log_lr_threshold: f64,
    /// |POD(h) − POD(h/2)|, the change of the final POD when the quadrature panels are
    /// halved (0 for the closed forms).
    pub quadrature_error: f64,
    /// How the bound was computed.
    pub method: NpMethod,
}

/// The Neyman–Pearson bound on the POD of any detector that is a function of the difference
/// signal Δ, at false-alarm rate α, for H0: Δ ~ N(0, diag σ0²) against H1: Δ ~ N(s, diag σ1²)
/// (module docs). `mean` = s, `sigma_null` = σ0, `sigma_damaged` = σ1, per sample, signal
/// units; a σ slice of length 1 serves every sample.
///
/// Exact: the closed form when σ0 = σ1 sample by sample, the generalised chi-square
/// otherwise (agreeing with scipy's `chi2` and `ncx2` to 1e−11 in the tests).
///
/// ```
/// use driveby::detect::bound::{neyman_pearson, pod_matched_filter, NpMethod};
/// let s = [0.5, -1.0, 2.0];
/// let equal = neyman_pearson(0.05, &s, &[1.0], &[1.0]).unwrap();
/// assert_eq!(equal.method, NpMethod::EqualVariance);
/// assert_eq!(equal.pod, pod_matched_filter(0.05, 5.25f64.sqrt()));
/// // A noisier damaged pass: the variance change is information too.
/// let unequal = neyman_pearson(0.05, &s, &[1.0], &[1.2]).unwrap();
/// assert_eq!(unequal.method, NpMethod::GeneralisedChiSquare);
/// assert!(unequal.pod > 0.05);
/// ```
///
/// # Errors
/// [`BoundError::InvalidSample`] for a non-finite value or negative σ; the quadrature and
/// threshold errors when the generalised chi-square cannot be inverted.
///
/// # Panics
/// If α is outside (0, 1) or a σ slice has neither 1 nor `mean.len()` values.
pub fn neyman_pearson(
    false_alarm_rate: f64,
    mean: &[f64],
    sigma_null: &[f64],
    sigma_damaged: &[f64],
) -> Result<NeymanPearson, BoundError> {
    assert!(
        false_alarm_rate > 0.0 && false_alarm_rate < 1.0,
        "neyman_pearson: false-alarm rate must be in (0, 1), got {false_alarm_rate}"
    );
    for (name, sigma) in [("sigma_null", sigma_null), ("sigma_damaged", sigma_damaged)] {
        assert!(
            sigma.len() == 1 || sigma.len() == mean.len(),
            "neyman_pearson: {} values of {name} for {} samples",
            sigma.len(),
            mean.len()
        );
    }
    let at = |v: &[f64], i: usize| if v.len() == 1 { v[0] } else { v[i] };
    let mut samples = Vec::with_capacity(mean.len());
    let mut singular = false;
    let mut equal = true;
    for (i, &s) in mean.iter().enumerate() {
        let (s0, s1) = (at(sigma_null, i), at(sigma_damaged, i));
        if !(s.is_finite() && s0.is_finite() && s1.is_finite() && s0 >= 0.0 && s1 >= 0.0) {
            return Err(BoundError::InvalidSample {
                index: i,
                mean: s,
                sigma_null: s0,
                sigma_damaged: s1,
            });
        }
        if s0 == 0.0 || s1 == 0.0 {
            // Identically zero under both hypotheses: carries nothing. Otherwise one
            // hypothesis puts a point mass where the other has none.
            if !(s0 == 0.0 && s1 == 0.0 && s == 0.0) {
                singular = true;
            }
            continue;
        }
        equal &= s0 == s1;
        samples.push((s, s0, s1));
    }
    let d = deflection_null(&samples);
    if singular {
        return Ok(NeymanPearson {
            pod: 1.0,
            deflection: d,
            log_lr_threshold: f64::NAN,
            quadrature_error: 0.0,
            method: NpMethod::Singular,
        });
    }
    if equal {
        // L = Σ sΔ/σ² − d²/2 ~ N(∓d²/2, d²): η = d·Q⁻¹(α) − d²/2.
        return Ok(NeymanPearson {
            pod: pod_matched_filter(false_alarm_rate, d),
            deflection: d,
            log_lr_threshold: d * inverse_q_function(false_alarm_rate) - 0.5 * d * d,
            quadrature_error: 0.0,
            method: NpMethod::EqualVariance,
        });
    }
    let null = QuadraticForm::new(&samples, Hypothesis::Null);
    let damaged = QuadraticForm::new(&samples, Hypothesis::Damaged);
    let nodes = GaussLegendre::new(GL_POINTS);
    let eta = null.upper_quantile(false_alarm_rate, &nodes)?;
    let (pod, quadrature_error) = if damaged.lower_tail_bound(eta) <= CERTAIN_MISS {
        (1.0, 0.0)
    } else {
        let pod = damaged.survival(eta, &nodes, 1.0)?;
        let finer = damaged.survival(eta, &nodes, 0.5)?;
        (pod, (pod - finer).abs())
    };
    Ok(NeymanPearson {
        pod: pod.clamp(0.0, 1.0),
        deflection: d,
        log_lr_threshold: eta,
        quadrature_error,
        method: NpMethod::GeneralisedChiSquare,
    })
}

/// √(Σ s²/σ0²) over the (s, σ0, σ1) samples.
fn deflection_null(samples: &[(f64, f64, f64)]) -> f64 {
    samples
        .iter()
        .map(|&(s, s0, _)| (s / s0) * (s / s0))
        .sum::<f64>()
        .sqrt()
}

/// Gauss–Legendre points per panel: exact for polynomials of degree 39; on a panel holding
/// at most a third of an oscillation of a smooth integrand the error is far below 1e−15.
const GL_POINTS: usize = 20;

/// The envelope |φ| below which the rest of the Gil-Pelaez integral is dropped: the
/// integrand is bounded by |φ|/u and decays at least as fast as |φ| (1e−16 ≈ f64 epsilon
/// relative to the result ½).
const ENVELOPE_TOLERANCE: f64 = 1e-16;

/// A miss probability P1(L ≤ η) at or below this makes POD_opt = 1 − P1 round to 1.0 in f64
/// (the doubles below 1 are 1.1e−16 apart), so a Chernoff bound this small settles it.
const CERTAIN_MISS: f64 = 1e-17;

/// Newton steps of the threshold search before bracketing takes over (quadratic convergence
/// from the Gaussian guess needs three or four).
const NEWTON_STEPS: usize = 8;

/// Panel budget of one Gil-Pelaez integral before [`BoundError::QuadratureNotConverged`].
const MAX_PANELS: usize = 200_000;

/// Below this many degrees of freedom of a single quadratic term the characteristic function
/// decays only like |t|^(−n/2) and the Poisson mixture is used instead (with n ≥ 40 the
/// envelope is below 1e−16 within (1 + w²)^(n/4) ≥ 1e16, i.e. w ≤ 6: a few panels).
const POISSON_MAX_DOF: f64 = 40.0;

/// The largest Poisson mean λ/2 of that mixture (≈ 20·√(λ/2) gamma evaluations); beyond it
/// the distribution is close to normal and Gil-Pelaez converges fast.
const POISSON_MAX_MEAN: f64 = 1e4;

#[derive(Clone, Copy)]
enum Hypothesis {
    Null,
    Damaged,
}

/// L = Σ (Aᵢzᵢ² + Bᵢzᵢ + Cᵢ) with the samples of equal A merged: terms (A, count, ΣB²) and
/// the constant ΣC, plus L's mean and standard deviation.
struct QuadraticForm {
    terms: Vec<(f64, f64, f64)>,
    constant: f64,
    mean: f64,
    sd: f64,
}

impl QuadraticForm {
    /// The form of L under `hypothesis` (module docs: A = aσ², B = σ(2aμ + s/σ1²), C = ℓ(μ)).
    fn new(samples: &[(f64, f64, f64)], hypothesis: Hypothesis) -> Self {
        let mut per_sample: Vec<(f64, f64)> = Vec::with_capacity(samples.len());
        let mut constant = 0.0;
        for &(s, s0, s1) in samples {
            let (v0, v1) = (s0 * s0, s1 * s1);
            let a = (v1 - v0) / (2.0 * v0 * v1);
            let b = s / v1;
            let c = -s * s / (2.0 * v1) - (s1 / s0).ln();
            let (mu, sigma) = match hypothesis {
                Hypothesis::Null => (0.0, s0),
                Hypothesis::Damaged => (s, s1),
            };
            let big_a = a * sigma * sigma;
            let big_b = sigma * (2.0 * a * mu + b);
            constant += a * mu * mu + b * mu + c;
            per_sample.push((big_a, big_b * big_b));
        }
        // Merge equal A (one term for a per-signal noise reference); sorting first makes the
        // summation order independent of the input order of equal terms.
        per_sample.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.total_cmp(&y.1)));
        let mut terms: Vec<(f64, f64, f64)> = Vec::new();
        for (a, b2) in per_sample {
            match terms.last_mut() {
                Some(last) if last.0 == a => {
                    last.1 += 1.0;
                    last.2 += b2;
                }
                _ => terms.push((a, 1.0, b2)),
            }
        }
        // E[Az² + Bz] = A, Var = 2A² + B².
        let mean = constant + terms.iter().map(|&(a, n, _)| a * n).sum::<f64>();
        let var: f64 = terms.iter().map(|&(a, n, b2)| 2.0 * a * a * n + b2).sum();
        Self {
            terms,
            constant,
            mean,
            sd: var.sqrt(),
        }
    }

    /// ln φ(t) as (real part, imaginary part) (module docs), with
    /// −(n/2)·Log(1 − iw) = −(n/4)·ln(1 + w²) + i(n/2)·atan w and
    /// −t²B²/(2(1 − iw)) = −t²B²(1 + iw)/(2(1 + w²)), w = 2tA.
    fn log_cf(&self, t: f64) -> (f64, f64) {
        let (mut re, mut im) = (0.0, t * self.constant);
        for &(a, n, b2) in &self.terms {
            let w = 2.0 * t * a;
            let one_w2 = 1.0 + w * w;
            let q = t * t * b2 / (2.0 * one_w2);
            re += -0.25 * n * (w * w).ln_1p() - q;
            im += 0.5 * n * w.atan() - q * w;
        }
        (re, im)
    }

    /// P(L > η): the Poisson mixture when L is one scaled noncentral χ² with few degrees of
    /// freedom (its characteristic function then decays too slowly for the quadrature),
    /// Gil-Pelaez otherwise (module docs). `panel_scale` scales the quadrature panels.
    fn survival(
        &self,
        eta: f64,
        nodes: &GaussLegendre,
        panel_scale: f64,
    ) -> Result<f64, BoundError> {
        if self.sd == 0.0 {
            return Ok(if self.mean > eta { 1.0 } else { 0.0 });
        }
        if self.is_poisson() {
            Ok(self.survival_poisson(eta))
        } else {
            self.survival_gil_pelaez(eta, nodes, panel_scale)
        }
    }

    /// P(L > η) when every sample has the same A: L = A·Q + C − ΣB²/(4A) with
    /// Q ~ χ′²_n(λ = ΣB²/(4A²)), whose distribution function is the Poisson mixture
    /// Σⱼ e^(−λ/2)(λ/2)ʲ/j! · P(n/2 + j, x/2) (Johnson, Kotz & Balakrishnan 1995, *Continuous
    /// Univariate Distributions* 2, Eq. 29.2), P the regularised lower incomplete gamma
    /// (statrs' `gamma_lr`, 1e−14–1e−11 relative against scipy). Terms from the Poisson mode
    /// outwards until their weight falls below 1e−20 of the mode's; the sum is divided by the
    /// sum of the weights kept, which cancels the rounding of the mode's weight.
    fn survival_poisson(&self, eta: f64) -> f64 {
        use statrs::function::gamma::{gamma_lr, ln_gamma};
        let (a, n, b2) = self.terms[0];
        let lambda_half = b2 / (8.0 * a * a);
        let x = (eta - (self.constant - b2 / (4.0 * a))) / a;
        let cdf = if x <= 0.0 {
            0.0
        } else if lambda_half == 0.0 {
            gamma_lr(0.5 * n, 0.5 * x)
        } else {
            let mode = lambda_half.floor();
            let log_weight = |j: f64| -lambda_half + j * lambda_half.ln() - ln_gamma(j + 1.0);
            let w_mode = log_weight(mode);
            let (mut sum, mut weights) = (0.0, 0.0);
            let mut add = |j: f64| -> bool {
                let w = (log_weight(j) - w_mode).exp();
                sum += w * gamma_lr(0.5 * n + j, 0.5 * x);
                weights += w;
                w > 1e-20
            };
            let mut j = mode;
            while add(j) {
                j += 1.0;
            }
            let mut j = mode - 1.0;
            while j >= 0.0 && add(j) {
                j -= 1.0;
            }
            sum / weights
        };
        if a > 0.0 { 1.0 - cdf } else { cdf }
    }

    /// A Chernoff bound on P(L ≤ η): inf over s > 0 of e^(sη)·E e^(−sL), with
    /// ln E e^(−sL) = −sΣC + Σ [−(n/2)·ln(1 + 2sA) + s²B²/(2(1 + 2sA))] where every
    /// 1 + 2sA > 0 (the moment generating function of the form, φ at t = is), minimised by
    /// golden-section search (the logarithm is convex in s) on (0, hi], hi the smaller of
    /// 0.999 × the largest admissible s and 10 × the Gaussian optimum (mean − η)/var. Any s
    /// gives a valid bound; 1 when η ≥ mean.
    fn lower_tail_bound(&self, eta: f64) -> f64 {
        if self.sd == 0.0 || eta >= self.mean {
            return 1.0;
        }
        let admissible = self
            .terms
            .iter()
            .filter(|t| t.0 < 0.0)
            .map(|t| -0.5 / t.0)
            .fold(f64::INFINITY, f64::min);
        let hi = (0.999 * admissible).min(10.0 * (self.mean - eta) / (self.sd * self.sd));
        let log_bound = |s: f64| {
            s * (eta - self.constant)
                + self
                    .terms
                    .iter()
                    .map(|&(a, n, b2)| {
                        let w = 1.0 + 2.0 * s * a;
                        -0.5 * n * w.ln() + s * s * b2 / (2.0 * w)
                    })
                    .sum::<f64>()
        };
        let r = 0.5 * (5f64.sqrt() - 1.0);
        let (mut a, mut b) = (0.0, hi);
        let (mut c, mut d) = (b - r * (b - a), a + r * (b - a));
        let (mut fc, mut fd) = (log_bound(c), log_bound(d));
        for _ in 0..80 {
            if fc < fd {
                b = d;
                d = c;
                fd = fc;
                c = b - r * (b - a);
                fc = log_bound(c);
            } else {
                a = c;
                c = d;
                fc = fd;
                d = a + r * (b - a);
                fd = log_bound(d);
            }
        }
        fc.min(fd).min(0.0).exp()
    }

    /// Whether [`Self::survival`] takes the Poisson mixture (one term, few degrees of freedom).
    fn is_poisson(&self) -> bool {
        matches!(self.terms.as_slice(),
            &[(a, n, b2)] if a != 0.0 && n < POISSON_MAX_DOF && b2 / (8.0 * a * a) <= POISSON_MAX_MEAN)
    }

    /// P(L > η) by Gil-Pelaez, panels of width `panel_scale` × the default (module docs).
    fn survival_gil_pelaez(
        &self,
        eta: f64,
        nodes: &GaussLegendre,
        panel_scale: f64,
    ) -> Result<f64, BoundError> {
        let integrand = |u: f64| {
            let t = u / self.sd;
            let (re, im) = self.log_cf(t);
            re.exp() * (im - t * eta).sin() / u
        };
        self.gil_pelaez(eta, panel_scale, |lo, hi| {
            nodes.integrate(&integrand, lo, hi)
        })
        .map(|total| 0.5 + total / std::f64::consts::PI)
    }

    /// (P(L > η), the density of L at η) from one Gil-Pelaez pass (module docs): both
    /// integrands share φ, the density's is e^(Re ln φ)·cos(Im ln φ − tη) in u = t·sd.
    fn survival_and_density(
        &self,
        eta: f64,
        nodes: &GaussLegendre,
    ) -> Result<(f64, f64), BoundError> {
        let integrand = |u: f64| {
            let t = u / self.sd;
            let (re, im) = self.log_cf(t);
            let (sin, cos) = (im - t * eta).sin_cos();
            let e = re.exp();
            (e * sin / u, e * cos)
        };
        let mut density = 0.0;
        let survival = self.gil_pelaez(eta, 1.0, |lo, hi| {
            let (s, d) = nodes.integrate_pair(&integrand, lo, hi);
            density += d;
            s
        })?;
        let pi = std::f64::consts::PI;
        Ok((0.5 + survival / pi, density / (pi * self.sd)))
    }

    /// The sum of `panel(lo, hi)` over the panels of the Gil-Pelaez integral at η (width
    /// `panel_scale` × the default), until the envelope |φ| falls below the tolerance.
    fn gil_pelaez(
        &self,
        eta: f64,
        panel_scale: f64,
        mut panel: impl FnMut(f64, f64) -> f64,
    ) -> Result<f64, BoundError> {
        let omega = (self.mean - eta) / self.sd;
        let h = panel_scale * 0.5f64.min(2.0 / omega.abs());
        let mut total = 0.0;
        let mut lo = 0.0;
        for count in 1..=MAX_PANELS {
            let hi = lo + h;
            total += panel(lo, hi);
            lo = hi;
            let envelope = self.log_cf(hi / self.sd).0.exp();
            if envelope < ENVELOPE_TOLERANCE {
                return Ok(total);
            }
            if count == MAX_PANELS {
                return Err(BoundError::QuadratureNotConverged {
                    panels: count,
                    u: hi,
                    envelope,
                });
            }
        }
        unreachable!("the loop returns on its last panel")
    }

    /// The η with P(L > η) = `p`: [`Self::newton_quantile`] where it settles, else a bracket
    /// from the Gaussian approximation widened by doubling, then [`super::root::illinois`] to
    /// |P − p| ≤ 1e−14 or a bracket of 1e−15·(|η| + sd).
    fn upper_quantile(&self, p: f64, nodes: &GaussLegendre) -> Result<f64, BoundError> {
        if let Some(eta) = self.newton_quantile(p, nodes)? {
            return Ok(eta);
        }
        self.bracketed_quantile(p, nodes)
    }

    /// Newton's method on P(L > η) − p from the Gaussian guess (module docs): `Some(η)` once
    /// |P − p| ≤ 1e−14 or a step is below 1e−15·(|η| + sd); `None` (bracketing decides) on
    /// the Poisson path, for a step longer than sd or a density that is not positive, or
    /// after [`NEWTON_STEPS`] steps.
    fn newton_quantile(&self, p: f64, nodes: &GaussLegendre) -> Result<Option<f64>, BoundError> {
        if self.sd == 0.0 || self.is_poisson() {
            return Ok(None);
        }
        let mut eta = self.mean + self.sd * inverse_q_function(p);
        for _ in 0..NEWTON_STEPS {
            let (survival, density) = self.survival_and_density(eta, nodes)?;
            let f = survival - p;
            if f.abs() <= 1e-14 {
                return Ok(Some(eta));
            }
            // d(P(L > η))/dη = −density.
            let step = f / density;
            if !(density > 0.0 && step.abs() <= self.sd) {
                return Ok(None);
            }
            eta += step;
            if step.abs() <= 1e-15 * (eta.abs() + self.sd) {
                return Ok(Some(eta));
            }
        }
        Ok(None)
    }

    /// [`Self::upper_quantile`] by bracketing and Illinois regula falsi.
    fn bracketed_quantile(&self, p: f64, nodes: &GaussLegendre) -> Result<f64, BoundError> {
        let fail = |why: String| BoundError::ThresholdNotFound {
            false_alarm_rate: p,
            why,
        };
        let f = |eta: f64| self.survival(eta, nodes, 1.0).map(|s| s - p);
        let guess = self.mean + self.sd * inverse_q_function(p);
        let (mut lo, mut hi) = (guess - self.sd, guess + self.sd);
        let (mut f_lo, mut f_hi) = (f(lo)?, f(hi)?);
        let mut step = self.sd;
        let mut tries = 0;
        while !(f_lo >= 0.0 && f_hi <= 0.0) {
            tries += 1;
            if tries > 60 {
                return Err(fail(format!(
                    "no bracket: P − α = {f_lo:e} at {lo}, {f_hi:e} at {hi}"
                )));
            }
            step *= 2.0;
            if f_lo < 0.0 {
                lo -= step;
                f_lo = f(lo)?;
            }
            if f_hi > 0.0 {
                hi += step;
                f_hi = f(hi)?;
            }
        }
        let x_tol = 1e-15 * (lo.abs().max(hi.abs()) + self.sd);
        super::root::illinois(f, (lo, hi), (f_lo, f_hi), x_tol, 1e-14)?
            .ok_or_else(|| fail("200 iterations did not narrow the bracket".to_string()))
    }
}

/// Gauss–Legendre nodes and weights on [−1, 1]: the roots of Pₙ by Newton's method from
/// Tricomi's initial guess cos(π(i − ¼)/(n + ½)), weights 2/((1 − x²)Pₙ'(x)²) (Abramowitz &
/// Stegun 1964, 25.4.29; the `gauleg` routine of Press et al., *Numerical Recipes*, 3rd ed.,
/// §4.6).
struct GaussLegendre {
    nodes: Vec<f64>,
    weights: Vec<f64>,
}

impl GaussLegendre {
    fn new(n: usize) -> Self {
        let mut nodes = vec![0.0; n];
        let mut weights = vec![0.0; n];
        for i in 0..n.div_ceil(2) {
            let mut x = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
            let mut dp = 0.0;
            for _ in 0..100 {
                // P_n(x) and P_n'(x) by the three-term recurrence.
                let (mut p0, mut p1) = (1.0, x);
                for k in 2..=n {
                    let p2 = ((2 * k - 1) as f64 * x * p1 - (k - 1) as f64 * p0) / k as f64;
                    p0 = p1;
                    p1 = p2;
                }
                dp = n as f64 * (x * p1 - p0) / (x * x - 1.0);
                let dx = p1 / dp;
                x -= dx;
                if dx.abs() <= 1e-16 {
                    break;
                }
            }
            let w = 2.0 / ((1.0 - x * x) * dp * dp);
            nodes[i] = -x;
            nodes[n - 1 - i] = x;
            weights[i] = w;
            weights[n - 1 - i] = w;
        }
        Self { nodes, weights }
    }

    /// ∫ₐᵇ f.
    fn integrate(&self, f: &impl Fn(f64) -> f64, a: f64, b: f64) -> f64 {
        self.integrate_pair(&|x| (f(x), 0.0), a, b).0
    }

    /// (∫ₐᵇ f₀, ∫ₐᵇ f₁) for f = (f₀, f₁), at the same nodes.
    fn integrate_pair(&self, f: &impl Fn(f64) -> (f64, f64), a: f64, b: f64) -> (f64, f64) {
        let (half, mid) = (0.5 * (b - a), 0.5 * (a + b));
        let (mut s0, mut s1) = (0.0, 0.0);
        for (x, w) in self.nodes.iter().zip(&self.weights) {
            let (v0, v1) = f(mid + half * x);
            s0 += w * v0;
            s1 += w * v1;
        }
        (s0 * half, s1 * half)
    }
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;
    use crate::noise::stream::{Purpose, slot_stream, standard_normals};

    /// |got − want| ≤ tol (absolute), with the numbers in the message; shared with the scan's
    /// tests.
    pub(in crate::detect) fn close(what: &str, got: f64, want: f64, tol: f64) {
        assert!(
            (got - want).abs() <= tol,
            "{what}: got {got:e}, expected {want:e}, difference {:e}, tolerance {tol:e}",
            (got - want).abs()
        );
    }

    /// The allocation bound against plainly written oracles: one deflection for every
    /// realisation is the matched filter; two deflections are the best split of the false
    /// alarms α₁ + α₂ = 2α found by a brute-force grid over α₁; it is never below the equal
    /// allocation; d = 0 and d = ∞ realisations as the module docs say.
    #[test]
    fn known_draws_bound_is_the_best_allocation_of_the_false_alarms() {
        for &(alpha, d) in &[(0.05, 0.3), (0.05, 2.0), (0.01, 4.0), (0.2, 1.0)] {
            let want = q_function(inverse_q_function(alpha) - d);
            let got = pod_known_draws(alpha, &[d; 7]);
            assert!(
                (got - want).abs() < 1e-12,
                "α {alpha} d {d}: {got} vs {want}"
            );
        }
        for &(alpha, d1, d2) in &[(0.05, 0.5, 3.0), (0.05, 1.0, 1.5), (0.1, 0.2, 5.0)] {
            let pod = |a1: f64, a2: f64| {
                (q_function(inverse_q_function(a1) - d1) + q_function(inverse_q_function(a2) - d2))
                    / 2.0
            };
            let steps = 200_000;
            let mut best = 0.0_f64;
            for i in 1..steps {
                let a1 = 2.0 * alpha * i as f64 / steps as f64;
                let a2 = 2.0 * alpha - a1;
                if a1 < 1.0 && a2 < 1.0 {
                    best = best.max(pod(a1, a2));
                }
            }
            let got = pod_known_draws(alpha, &[d1, d2]);
            assert!(
                got >= best - 1e-12 && got - best < 1e-7,
                "α {alpha} d {d1}, {d2}: {got} vs grid {best}"
            );
            assert!(
                got >= pod(alpha, alpha) - 1e-15,
                "not below the equal allocation"
            );
        }
        // d = 0 everywhere: the test is a coin, POD = α.
        assert!((pod_known_draws(0.05, &[0.0, 0.0]) - 0.05).abs() < 1e-15);
        // One certain realisation: its false alarms go to the other (α₂ = 2α), POD (1 + 2α)/2.
        let p = pod_known_draws(0.05, &[f64::INFINITY, 0.0]);
        assert!((p - (1.0 + 0.1) / 2.0).abs() < 1e-15, "{p}");
        assert_eq!(pod_known_draws(0.05, &[f64::INFINITY; 3]), 1.0);
        // A zero beside a positive deflection: both sides of λ = 1 come out of one formula,
        // the oracle the brute-force split over (α₁ for d = 0, POD α₁) and α₂.
        let (alpha, d) = (0.05, 2.5);
        let mut best = 0.0_f64;
        for i in 1..200_000 {
            let a1 = 2.0 * alpha * i as f64 / 200_000.0;
            best = best.max((a1 + q_function(inverse_q_function(2.0 * alpha - a1) - d)) / 2.0);
        }
        let got = pod_known_draws(alpha, &[0.0, d]);
        assert!(got >= best - 1e-12 && got - best < 1e-7, "{got} vs {best}");
    }

    /// The AUC of the known-draws detector against the trapezoid area under its ROC on a fine
    /// false-alarm grid, and Φ(d/√2) for one deflection.
    #[test]
    fn known_draws_auc_is_the_area_under_its_roc() {
        let d = 1.3;
        let want = q_function(-d / std::f64::consts::SQRT_2);
        assert!((auc_known_draws(&[d; 3]) - want).abs() < 1e-15);
        let ds = [0.4, 1.1, 2.7];
        let n = 4000;
        let mut area = 0.0;
        let mut prev = (0.0, 0.0);
        for i in 1..=n {
            let f = i as f64 / n as f64;
            let p = if i == n { 1.0 } else { pod_known_draws(f, &ds) };
            area += (f - prev.0) * (p + prev.1) / 2.0;
            prev = (f, p);
        }
        let got = auc_known_draws(&ds);
        assert!((got - area).abs() < 1e-4, "{got} vs trapezoid {area}");
    }

    /// Published Φ⁻¹(0.95) = 1.6448536269514722 (Abramowitz & Stegun 1964, Table 26.5, to
    /// 10 digits); the full-precision references are the exact Q⁻¹ of each f64 p by mpmath
    /// 1.3 at 50 digits (root of ln Q(x) = ln p), rounded to f64. scipy 1.17.1 `norm.isf`
    /// is 1–2 ulp off some of them (1.6448536269514729 at 0.05, 1.959963984540054 at 0.025).
    /// Tolerance: 2 ulp.
    #[test]
    fn q_function_and_inverse_match_published_values() {
        let ulps2 = |x: f64| 2.0 * f64::EPSILON * x.abs();
        for (p, want) in [
            (0.95, -1.6448536269514722),
            (0.05, 1.6448536269514726),
            (0.025, 1.9599639845400543),
            (0.1, 1.2815515655446004),
            (1e-10, 6.361340902404057),
            (1e-300, 37.0470962993612),
        ] {
            close(
                &format!("Q⁻¹({p})"),
                inverse_q_function(p),
                want,
                ulps2(want),
            );
        }
        assert_eq!(inverse_q_function(0.5), 0.0);
        assert_eq!(inverse_q_function(0.0), f64::INFINITY);
        assert_eq!(inverse_q_function(1.0), f64::NEG_INFINITY);
        for (x, want) in [
            (0.0, 0.5),
            (1.0, 0.15865525393145707),
            (2.0, 0.022750131948179195),
            (-3.0, 0.9986501019683699),
        ] {
            close(&format!("Q({x})"), q_function(x), want, 2e-16);
        }
        // Relative accuracy in the far tail, up to the conditioning of the argument:
        // rounding x/√2 moves Q by a relative x²·ε.
        for (x, want) in [
            (5.0, 2.866515718791933e-07),
            (10.0, 7.61985302416047e-24),
            (37.0, 5.7255712225239266e-300),
        ] {
            let tol = 4.0 * f64::EPSILON * (1.0 + x * x);
            close(&format!("Q({x}) relative"), q_function(x) / want, 1.0, tol);
        }
    }

    #[test]
    fn q_inverse_round_trips() {
        for i in -400..=400 {
            let x = i as f64 * 0.02;
            let back = inverse_q_function(q_function(x));
            // Rounding Q(x) to f64 moves x by ε·Q(x)/φ(x) (dQ/dx = −φ): large where Q ≈ 1.
            let density = (-0.5 * x * x).exp() / (2.0 * std::f64::consts::PI).sqrt();
            let tol = 4.0 * f64::EPSILON * (q_function(x) / density + x.abs());
            close(&format!("Q⁻¹(Q({x}))"), back, x, tol);
        }
    }

    #[test]
    fn difference_sigma_and_deflection_by_hand() {
        // K = 4, σ_b = 2, σ_t = 1: √(4/4 + 1) = √2.
        close("σ_Δ", difference_sigma(2.0, 1.0, 4), 2f64.sqrt(), 1e-15);
        // s = (3, 4), σ = 1 → d = 5; per-sample σ = (1, 2) → √(9 + 4) = √13.
        close("uniform", deflection(&[3.0, 4.0], &[1.0]), 5.0, 1e-15);
        close(
            "weighted",
            deflection(&[3.0, 4.0], &[1.0, 2.0]),
            13f64.sqrt(),
            1e-15,
        );
        // A zero σ with a zero signal contributes nothing; with a nonzero one d = ∞.
        assert_eq!(deflection(&[0.0, 4.0], &[0.0, 2.0]), 2.0);
        assert_eq!(deflection(&[1.0, 4.0], &[0.0, 2.0]), f64::INFINITY);
    }

    /// A hand-computable matched-filter case: s = (1, 2, 2) in noise σ = 1.5 → d = 3/1.5 = 2,
    /// POD = Q(Q⁻¹(0.05) − 2) = Φ(2 − Q⁻¹(0.05)) = Φ(0.35514637304852...)
    /// (scipy 1.17.1 `norm.cdf`: 0.638760031312335).
    #[test]
    fn matched_filter_hand_case() {
        let d = deflection(&[1.0, 2.0, 2.0], &[1.5]);
        close("d", d, 2.0, 1e-15);
        close("POD", pod_matched_filter(0.05, d), 0.638760031312335, 1e-14);
        close("d = 0 → α", pod_matched_filter(0.05, 0.0), 0.05, 1e-16);
        assert_eq!(pod_matched_filter(0.05, f64::INFINITY), 1.0);
        // The d90 over a grid: d grows 0, 1, 2, 3, 4 with the level; POD(3) = 0.9157...
        // ≥ 0.9 first, so the crossing interpolates between levels 2 and 3.
        let levels = [0.0, 0.1, 0.2, 0.3, 0.4];
        let d = [0.0, 1.0, 2.0, 3.0, 4.0];
        let (p2, p3) = (pod_matched_filter(0.05, 2.0), pod_matched_filter(0.05, 3.0));
        let want = 0.2 + (0.9 - p2) / (p3 - p2) * 0.1;
        close(
            "d90",
            d90_matched_filter(&levels, &d, 0.05).unwrap(),
            want,
            1e-15,
        );
    }

    #[test]
    fn gauss_legendre_is_exact_for_degree_39() {
        let gl = GaussLegendre::new(GL_POINTS);
        close("Σw", gl.weights.iter().sum(), 2.0, 1e-14);
        for k in 0..40 {
            let got = gl.integrate(&|x: f64| x.powi(k), 0.0, 1.0);
            close(&format!("∫x^{k}"), got, 1.0 / (k + 1) as f64, 1e-14);
        }
    }

    /// The Gil-Pelaez machinery with A = 0 (equal variances forced down the general path)
    /// against the closed form, at several deflections and rates.
    #[test]
    fn generalised_chi_square_reduces_to_matched_filter() {
        let nodes = GaussLegendre::new(GL_POINTS);
        for (s, sigma) in [(vec![0.3, -0.2, 0.5, 0.1], 0.25), (vec![1.0; 30], 2.0)] {
            let samples: Vec<_> = s.iter().map(|&v| (v, sigma, sigma)).collect();
            let d = deflection(&s, &[sigma]);
            let null = QuadraticForm::new(&samples, Hypothesis::Null);
            let damaged = QuadraticForm::new(&samples, Hypothesis::Damaged);
            for alpha in [0.05, 0.01, 0.2] {
                let eta = null.upper_quantile(alpha, &nodes).unwrap();
                close(
                    &format!("η, d = {d}, α = {alpha}"),
                    eta,
                    d * inverse_q_function(alpha) - 0.5 * d * d,
                    1e-10 * (1.0 + d * d),
                );
                let pod = damaged.survival(eta, &nodes, 1.0).unwrap();
                close(
                    &format!("POD, d = {d}, α = {alpha}"),
                    pod,
                    pod_matched_filter(alpha, d),
                    1e-11,
                );
            }
        }
    }

    /// s = 0, σ1 = ρσ0 for all N samples: the NP test is the energy detector ‖Δ‖² ≷ t, so
    /// POD = χ²_N.sf(χ²_N.isf(α)/ρ²) for ρ > 1 and χ²_N.cdf(χ²_N.ppf(α)/ρ²) for ρ < 1.
    /// Reference values: scipy 1.17.1 `stats.chi2`. The third case is the engine example of
    /// the module docs: N = 2000, K = 1, r_d/r_h = 1.01 → ρ² = (1 + 1.01²)/2.
    #[test]
    fn pure_variance_change_matches_chi_square() {
        let cases = [
            (200usize, 1.0, 1.1, 0.6183313687842945),
            (200, 1.0, 0.9, 0.6612596856412364),
            (
                2000,
                1.0,
                ((1.0 + 1.01f64 * 1.01) / 2.0).sqrt(),
                0.09279989180674734,
            ),
            (20, 3.0, 4.5, 0.8325085242618702),
        ];
        for (n, s0, s1, want) in cases {
            let np = neyman_pearson(0.05, &vec![0.0; n], &[s0], &[s1]).unwrap();
            assert_eq!(np.method, NpMethod::GeneralisedChiSquare);
            close(&format!("N = {n}, ρ = {}", s1 / s0), np.pod, want, 1e-11);
            assert!(
                np.quadrature_error < 1e-12,
                "quadrature error {:e}",
                np.quadrature_error
            );
        }
        // The engine example via difference_sigma: σ_h = 1, σ_d = 1.01, K = 1.
        let s0 = difference_sigma(1.0, 1.0, 1);
        let s1 = difference_sigma(1.0, 1.01, 1);
        let np = neyman_pearson(0.05, &vec![0.0; 2000], &[s0], &[s1]).unwrap();
        close("engine example", np.pod, 0.09279989180674734, 1e-9);
    }

    /// Few samples: the Poisson-mixture path, against scipy 1.17.1 `ncx2` as in
    /// `mean_and_variance_change_matches_noncentral_chi_square`: the doc example (s = (0.5,
    /// −1, 2), σ1/σ0 = 1.2), one with σ1 < σ0, and N = 20 with ‖s‖² = 2.25, σ1/σ0 = 1.1,
    /// where the Gil-Pelaez path (forced) must agree with the mixture too.
    #[test]
    fn few_samples_use_the_poisson_mixture() {
        let cases: [(&[f64], f64, f64, f64); 2] = [
            (&[0.5, -1.0, 2.0], 1.0, 1.2, 0.7146210982840292),
            (&[1.5, 0.0, 0.0, 0.0, 0.0], 1.0, 0.7, 0.561403948729412),
        ];
        for (s, s0, s1, want) in cases {
            let np = neyman_pearson(0.05, s, &[s0], &[s1]).unwrap();
            close(
                &format!("N = {}, ρ = {}", s.len(), s1 / s0),
                np.pod,
                want,
                1e-11,
            );
        }
        let s = [2.25f64.sqrt() / 20f64.sqrt(); 20];
        let samples: Vec<_> = s.iter().map(|&v| (v, 1.0, 1.1)).collect();
        let null = QuadraticForm::new(&samples, Hypothesis::Null);
        let damaged = QuadraticForm::new(&samples, Hypothesis::Damaged);
        let nodes = GaussLegendre::new(GL_POINTS);
        let eta = null.upper_quantile(0.05, &nodes).unwrap();
        let poisson = damaged.survival_poisson(eta);
        let quadrature = damaged.survival_gil_pelaez(eta, &nodes, 1.0).unwrap();
        close(
            "N = 20: Poisson vs scipy",
            poisson,
            0.490355922158279,
            1e-11,
        );
        close("N = 20: Gil-Pelaez vs Poisson", quadrature, poisson, 1e-11);
    }

    /// The threshold search's fast path: Newton from the Gaussian guess settles (no
    /// bracketing) on a per-signal form and on a two-term form, at a root of P0(L > η) = α
    /// to 1e−14; the density it steps with equals the central difference of the survival
    /// function (an independent route to f), and bracketing finds the same η.
    #[test]
    fn newton_threshold_settles_on_the_bracketed_root() {
        let nodes = GaussLegendre::new(GL_POINTS);
        let one: Vec<_> = (0..2000)
            .map(|i| (0.05 * (i as f64 * 0.01).sin(), 1.0, 1.01))
            .collect();
        let two: Vec<_> = (0..500)
            .map(|i| {
                (
                    0.1 * (i as f64 * 0.03).cos(),
                    1.0,
                    if i % 2 == 0 { 1.2 } else { 0.9 },
                )
            })
            .collect();
        for (name, samples) in [("one term", &one), ("two terms", &two)] {
            let null = QuadraticForm::new(samples, Hypothesis::Null);
            assert!(!null.is_poisson(), "{name}");
            for alpha in [0.05, 0.001] {
                let eta = null
                    .newton_quantile(alpha, &nodes)
                    .unwrap()
                    .unwrap_or_else(|| panic!("{name}: Newton fell back at α = {alpha}"));
                let p = null.survival(eta, &nodes, 1.0).unwrap();
                close(
                    &format!("{name}: P0(L > η) at α = {alpha}"),
                    p,
                    alpha,
                    1e-14,
                );
                let bracketed = null.bracketed_quantile(alpha, &nodes).unwrap();
                close(&format!("{name}: η"), eta, bracketed, 1e-9 * null.sd);
                let h = 1e-4 * null.sd;
                let (s_m, s_p) = (
                    null.survival(eta - h, &nodes, 1.0).unwrap(),
                    null.survival(eta + h, &nodes, 1.0).unwrap(),
                );
                let (_, density) = null.survival_and_density(eta, &nodes).unwrap();
                close(
                    &format!("{name}: density"),
                    density,
                    (s_m - s_p) / (2.0 * h),
                    1e-6 * density,
                );
            }
        }
    }

    /// The Chernoff bound on P(L ≤ η) is a bound (never below the quadrature's lower tail,
    /// and within a few orders of magnitude of it in the far tail), and where it settles
    /// POD = 1 the quadrature agrees to 1e−15.
    #[test]
    fn chernoff_lower_tail_bounds_the_quadrature() {
        let nodes = GaussLegendre::new(GL_POINTS);
        let samples: Vec<_> = (0..300)
            .map(|i| {
                (
                    0.2 * (i as f64 * 0.05).sin(),
                    1.0,
                    if i % 3 == 0 { 1.1 } else { 0.95 },
                )
            })
            .collect();
        let damaged = QuadraticForm::new(&samples, Hypothesis::Damaged);
        for k in [0.5, 2.0, 4.0, 6.0, 8.0] {
            let eta = damaged.mean - k * damaged.sd;
            let tail = 1.0 - damaged.survival(eta, &nodes, 1.0).unwrap();
            let bound = damaged.lower_tail_bound(eta);
            assert!(
                bound >= tail - 1e-15 && bound <= 1.0,
                "{k} sd: bound {bound:e} below the tail {tail:e}"
            );
            if tail > 1e-12 {
                assert!(
                    bound < 1e3 * tail.max(1e-300),
                    "{k} sd: bound {bound:e}, tail {tail:e}"
                );
            }
        }
        let eta = damaged.mean - 12.0 * damaged.sd;
        assert!(damaged.lower_tail_bound(eta) <= CERTAIN_MISS);
        close(
            "POD at 12 sd",
            damaged.survival(eta, &nodes, 1.0).unwrap(),
            1.0,
            1e-15,
        );
        assert_eq!(damaged.lower_tail_bound(damaged.mean + damaged.sd), 1.0);
    }

    /// s ≠ 0 with σ1 = ρσ0 on every sample: completing the square, L ≷ η ⇔ ‖Δ − c‖² ≷ t with
    /// c = −s/(2aσ1²), a noncentral χ² under each hypothesis. Reference: scipy 1.17.1
    /// `stats.ncx2` (λ0 = ‖c‖²/σ0², λ1 = ‖s − c‖²/σ1²; `isf`/`sf` for ρ > 1, `ppf`/`cdf` for
    /// ρ < 1), checked against a 10⁶-draw Monte Carlo of the log-likelihood ratio for the first
    /// case (0.5533 ± 0.0016).
    #[test]
    fn mean_and_variance_change_matches_noncentral_chi_square() {
        let step = |n: usize, k: usize, v: f64| {
            let mut s = vec![0.0; n];
            s[..k].fill(v);
            s
        };
        let cases = [
            // (s, σ0, σ1, POD); ‖s‖² = 2.25, 2.25, 16 and 9.
            (step(50, 25, 0.3), 1.0, 1.1, 0.552712611858201),
            (step(50, 25, 0.3), 1.0, 0.92, 0.5245145322090595),
            (step(1000, 16, 1.0), 2.0, 2.02, 0.6555641291035865),
            (step(50, 1, 3.0), 1.0, 1.05, 0.9081076431260808),
        ];
        for (s, s0, s1, want) in cases {
            let np = neyman_pearson(0.05, &s, &[s0], &[s1]).unwrap();
            close(
                &format!("N = {}, σ1/σ0 = {}", s.len(), s1 / s0),
                np.pod,
                want,
                1e-11,
            );
            // Never below the matched filter's own power under H1 (a valid test), and the
            // mean-only deflection is reported with σ0.
            assert!(np.pod >= mismatched_matched_filter(0.05, &s, s0, s1) - 1e-12);
            close("deflection", np.deflection, deflection(&s, &[s0]), 1e-14);
        }
    }

    /// The power of the linear filter w = s/σ0² with its null-calibrated threshold when the
    /// damaged pass has σ1: Q((Q⁻¹(α)·σ0‖w‖ − wᵀs)/(σ1‖w‖)). A valid test, so ≤ the NP power.
    fn mismatched_matched_filter(alpha: f64, s: &[f64], s0: f64, s1: f64) -> f64 {
        let norm: f64 = s.iter().map(|v| v * v).sum::<f64>().sqrt();
        q_function((inverse_q_function(alpha) * s0 - norm) / s1)
    }

    /// Per-sample σ0ᵢ, σ1ᵢ (the `pointwise` shape: many distinct A terms) against a plainly
    /// written Monte Carlo of the NP test: draw Δ under each hypothesis, evaluate
    /// L = ln p1/p0 sample by sample, threshold at the empirical (1 − α) quantile of the null
    /// draws. 200 000 draws each: POD to ±0.006 (4σ of the binomial and quantile errors).
    #[test]
    fn per_sample_variances_match_monte_carlo() {
        let n = 40;
        let y_h: Vec<f64> = (0..n).map(|i| 1.0 + 0.8 * (i as f64 * 0.4).sin()).collect();
        let y_d: Vec<f64> = y_h
            .iter()
            .enumerate()
            .map(|(i, y)| y - 0.06 * (-((i as f64 - 20.0) / 5.0).powi(2)).exp())
            .collect();
        let eps = 0.05;
        let s: Vec<f64> = y_h.iter().zip(&y_d).map(|(h, d)| h - d).collect();
        let s0: Vec<f64> = y_h
            .iter()
            .map(|h| difference_sigma(eps * h, eps * h, 1))
            .collect();
        let s1: Vec<f64> = y_h
            .iter()
            .zip(&y_d)
            .map(|(h, d)| difference_sigma(eps * h, eps * d, 1))
            .collect();
        let alpha = 0.05;
        let np = neyman_pearson(alpha, &s, &s0, &s1).unwrap();
        assert_eq!(np.method, NpMethod::GeneralisedChiSquare);

        let log_lr = |x: &[f64]| -> f64 {
            let mut l = 0.0;
            for i in 0..n {
                let (r0, r1) = (x[i] / s0[i], (x[i] - s[i]) / s1[i]);
                l += 0.5 * r0 * r0 - 0.5 * r1 * r1 - (s1[i] / s0[i]).ln();
            }
            l
        };
        let draws = 200_000;
        let mut z = vec![0.0; n];
        let mut x = vec![0.0; n];
        let mut rng = slot_stream(12, Purpose::NullHealthyNoise, 0, 0);
        let mut null: Vec<f64> = (0..draws)
            .map(|_| {
                standard_normals(&mut rng, &mut z);
                for i in 0..n {
                    x[i] = s0[i] * z[i];
                }
                log_lr(&x)
            })
            .collect();
        null.sort_by(f64::total_cmp);
        let eta = null[((1.0 - alpha) * draws as f64) as usize];
        let mut rng = slot_stream(12, Purpose::DamagedNoise, 0, 0);
        let hits = (0..draws)
            .filter(|_| {
                standard_normals(&mut rng, &mut z);
                for i in 0..n {
                    x[i] = s[i] + s1[i] * z[i];
                }
                log_lr(&x) > eta
            })
            .count();
        let mc = hits as f64 / draws as f64;
        close("NP POD vs Monte Carlo", np.pod, mc, 0.006);
        // And the mean-only matched filter is well below it here: the variance carries a lot.
        assert!(np.pod > pod_matched_filter(alpha, np.deflection));
    }

    /// Why the closed form is not a bound with unequal variances: with s = 0 and σ1 = 1.1σ0
    /// (a per-signal noise reference scaled by a 10 % larger damaged signal), the closed form
    /// says POD = α, yet the peak rule max |Δᵢ| at its own Monte Carlo null threshold detects
    /// far more often; the exact NP bound (0.618, chi-square above) still holds it.
    /// 20 000 draws per hypothesis, 99.9 % Clopper–Pearson intervals.
    #[test]
    fn peak_rule_beats_the_closed_form_but_not_the_exact_bound() {
        let (n, s0, s1, alpha) = (200, 1.0, 1.1, 0.05);
        let draws = 20_000;
        let mut z = vec![0.0; n];
        let mut peaks = |sigma: f64, purpose: Purpose| -> Vec<f64> {
            let mut rng = slot_stream(21, purpose, 0, 0);
            (0..draws)
                .map(|_| {
                    standard_normals(&mut rng, &mut z);
                    z.iter().fold(0.0f64, |m, v| m.max((sigma * v).abs()))
                })
                .collect()
        };
        let tau = crate::detect::stats::threshold(&peaks(s0, Purpose::NullHealthyNoise), alpha);
        let hits = peaks(s1, Purpose::DamagedNoise)
            .iter()
            .filter(|&&p| p > tau)
            .count() as u64;
        let (lo, hi) = crate::detect::stats::clopper_pearson(hits, draws as u64, 0.999);
        let closed = pod_matched_filter(alpha, deflection(&vec![0.0; n], &[s0]));
        let exact = neyman_pearson(alpha, &vec![0.0; n], &[s0], &[s1])
            .unwrap()
            .pod;
        assert!(
            lo > closed + 0.05,
            "peak rule {hits}/{draws} vs closed form {closed}"
        );
        assert!(
            hi < exact,
            "peak rule {hits}/{draws} vs exact bound {exact}"
        );
    }

    #[test]
    fn singular_and_invalid_samples() {
        // σ0 = 0 on a sample with σ1 > 0: perfectly separable.
        let np = neyman_pearson(0.05, &[0.1, 0.0], &[1.0, 0.0], &[1.0, 0.5]).unwrap();
        assert_eq!((np.method, np.pod), (NpMethod::Singular, 1.0));
        // Both zero and s = 0: the sample is dropped, the rest is the closed form.
        let np = neyman_pearson(0.05, &[2.0, 0.0], &[1.0, 0.0], &[1.0, 0.0]).unwrap();
        assert_eq!(np.method, NpMethod::EqualVariance);
        close("closed form", np.pod, pod_matched_filter(0.05, 2.0), 1e-15);
        let err = neyman_pearson(0.05, &[1.0, f64::NAN], &[1.0], &[1.0]).unwrap_err();
        assert!(
            matches!(err, BoundError::InvalidSample { index: 1, .. }),
            "{err}"
        );
        let err = neyman_pearson(0.05, &[1.0], &[-1.0], &[1.0]).unwrap_err();
        assert!(err.to_string().contains("σ0 -1"), "{err}");
    }
}
