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
//! over the **whole record** (a CWT coefficient of the analysis window sees the signal up to
//! the wavelet's support beyond it, so only the whole record bounds the CWT rule). The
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
    let y_h = &passes[setup.healthy].front_bogie_acc_mps2;
    let y_d = &passes[case.pass].front_bogie_acc_mps2;
    let s: Vec<f64> = y_h.iter().zip(y_d).map(|(a, b)| a - b).collect();
    if eps == 0.0 {
        let changed = s.iter().any(|&v| v != 0.0);
        let (d, pod) = if changed {
            (f64::INFINITY, 1.0)
        } else {
            (0.0, alpha)
        };
        return (d, pod, Some(pod));
    }
    let per_signal = (
        setup.amp_h.linear_weight(eps),
        case.amplitude.linear_weight(eps),
    );
    let (sigma0, sigma1): (Vec<f64>, Vec<f64>) = match per_signal {
        (Some(h), Some(d)) => (
            vec![difference_sigma(h, h, k)],
            vec![difference_sigma(h, d, k)],
        ),
        _ => (0..setup.n)
            .map(|i| {
                let (h, d) = (eps * setup.amp_h.at(i), eps * case.amplitude.at(i));
                (difference_sigma(h, h, k), difference_sigma(h, d, k))
            })
            .unzip(),
    };
    let d = deflection(&s, &sigma0);
    let pod_mf = pod_matched_filter(alpha, d);
    let np = neyman_pearson(alpha, &s, &sigma0, &sigma1)
        .ok()
        .map(|b| b.pod);
    (d, pod_mf, np)
}
