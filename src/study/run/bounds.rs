//! The optimal-detector bounds of each scenario (issue 12, item 1), in the statistics
//! phase: from the clean passes alone, no Monte Carlo.
//!
//! For a case with clean signals y_h (healthy) and y_d (damaged), noise amplitudes a_h, a_d
//! (`noise::measurement`: ε·r for `std`/`rms`/`peak`, ε·|y| for `pointwise`, ε for
//! `absolute`) and K baseline passes, the difference Δ = b̄ − t has per-sample σ
//!
//! ```text
//! H0:  σ0ᵢ = ε·√(a_hᵢ²/K + a_hᵢ²)        H1:  σ1ᵢ = ε·√(a_hᵢ²/K + a_dᵢ²),    mean s = y_h − y_d
//! ```
//!
//! over the **reach** (`passes::reach`): the samples the CWT coefficients of the analysis
//! window read, the window widened by the largest wavelet's support (±⌈8a_max⌉ samples) and
//! clipped to the record. The CWT rule's decision is a function of those samples alone, so
//! this is the bound on the rule's own data (the window alone would not bound it; the whole
//! record bounds a detector that reads more: on bowe2015 its d is 1.0003× the reach's). The
//! columns: `deflection` d = √(Σ s²/σ0²) and `pod_matched_filter` = Q(Q⁻¹(α) − d)
//! ([`crate::detect::bound`]), the Neyman–Pearson bound exactly when σ0 = σ1 (absolute
//! noise); `pod_neyman_pearson`, the exact bound with σ1 ≠ σ0 ([`neyman_pearson`]), which
//! the CWT rule's POD must never exceed. At ε = 0 the hypotheses are noise-free: d = ∞ and
//! both bounds 1 when s ≠ 0, d = 0 and both bounds α when s = 0.

use super::passes::{Case, SpeedSetup};
use crate::detect::bound::{deflection, difference_sigma, neyman_pearson, pod_matched_filter};
use crate::solver::PassRecord;

/// d, the matched-filter POD and the exact Neyman–Pearson POD (None when it failed) of
/// `case` at noise level `eps` and false-alarm rate `alpha` with `k` baseline passes.
pub(super) fn scenario_bounds(
    setup: &SpeedSetup,
    passes: &[PassRecord],
    case: &Case,
    eps: f64,
    alpha: f64,
    k: usize,
) -> (f64, f64, Option<f64>) {
    let s = difference_signal(setup, passes, case);
    let Some((sigma0, sigma1)) = sigmas(setup, case, eps, (k, 1)) else {
        let (d, pod) = noise_free(&s, alpha);
        return (d, pod, Some(pod));
    };
    let d = deflection(&s, &sigma0);
    let pod_mf = pod_matched_filter(alpha, d);
    let np = neyman_pearson(alpha, &s, &sigma0, &sigma1)
        .ok()
        .map(|b| b.pod);
    (d, pod_mf, np)
}

/// d and the matched-filter POD of `case` when the baseline is the mean of `k_b` passes and
/// the tested signal the mean of `k_t` (the pass-count sweep, `pass_sweep`): σ0ᵢ² =
/// ε²·a_hᵢ²·(1/K_b + 1/K_t).
pub(super) fn matched_filter_at(
    setup: &SpeedSetup,
    passes: &[PassRecord],
    case: &Case,
    eps: f64,
    alpha: f64,
    (k_b, k_t): (usize, usize),
) -> (f64, f64) {
    let s = difference_signal(setup, passes, case);
    match sigmas(setup, case, eps, (k_b, k_t)) {
        None => noise_free(&s, alpha),
        Some((sigma0, _)) => {
            let d = deflection(&s, &sigma0);
            (d, pod_matched_filter(alpha, d))
        }
    }
}

/// s = y_h − y_d over the reach (`SpeedSetup::reach`).
fn difference_signal(setup: &SpeedSetup, passes: &[PassRecord], case: &Case) -> Vec<f64> {
    let y_h = &passes[setup.healthy].front_bogie_acc_mps2[setup.reach.clone()];
    let y_d = &passes[case.pass].front_bogie_acc_mps2[setup.reach.clone()];
    y_h.iter().zip(y_d).map(|(a, b)| a - b).collect()
}

/// At ε = 0: d = ∞ and POD 1 when the damage changes the signal, d = 0 and POD α when not.
fn noise_free(s: &[f64], alpha: f64) -> (f64, f64) {
    if s.iter().any(|&v| v != 0.0) {
        (f64::INFINITY, 1.0)
    } else {
        (0.0, alpha)
    }
}

/// (σ0, σ1) of the difference of a mean of `k_b` baseline passes and a mean of `k_t` tested
/// passes: one value when the noise amplitude is per signal, one per sample otherwise;
/// `None` at ε = 0.
fn sigmas(
    setup: &SpeedSetup,
    case: &Case,
    eps: f64,
    (k_b, k_t): (usize, usize),
) -> Option<(Vec<f64>, Vec<f64>)> {
    if eps == 0.0 {
        return None;
    }
    // The mean of K_t tested passes has σ/√K_t (exactly σ when K_t = 1).
    let t = |a: f64| if k_t == 1 { a } else { a / (k_t as f64).sqrt() };
    let per_signal = (
        setup.amp_h.linear_weight(eps),
        case.amplitude.linear_weight(eps),
    );
    Some(match per_signal {
        (Some(h), Some(d)) => (
            vec![difference_sigma(h, t(h), k_b)],
            vec![difference_sigma(h, t(d), k_b)],
        ),
        _ => setup
            .reach
            .clone()
            .map(|i| {
                let (h, d) = (eps * setup.amp_h.at(i), eps * case.amplitude.at(i));
                (
                    difference_sigma(h, t(h), k_b),
                    difference_sigma(h, t(d), k_b),
                )
            })
            .unzip(),
    })
}
