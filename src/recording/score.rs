//! Scoring tested passes against a baseline fleet, all on one [`PositionGrid`].
//!
//! 1. The baseline maps Wᵢ = W(yᵢ) over the window (the backend's `transform`) and their mean
//!    W̄ = W(ȳ) of the baseline mean ȳ (the CWT is linear; the mean is taken over the maps,
//!    in pass order).
//! 2. The null indicators of [`super::null`], and the threshold τ: the conformal (1 − α)
//!    quantile of them ([`threshold`]).
//! 3. Each tested pass: DI = max |W̄ − W_t| over the scales and the window (paper Eq. 7; the
//!    backend's fused `peaks` with reference W̄ and weight −1, so the maps are never read
//!    back), its p-value (1 + #{null ≥ DI})/(n + 1), detected ⇔ DI > τ (⇔ p ≤ α), and at
//!    the argmax its scale and the location estimate x̂, the grid position (the sensor's
//!    position, as the study engine's front-bogie position).

use std::ops::Range;

use super::RecordingError;
use super::grid::PositionGrid;
use super::null::{NullIndicator, NullRule, check_rule, min_baseline_passes, null_indicators};
use crate::detect::stats::{conformal_p_value, is_detected, threshold};
use crate::wavelet::{CwtBackend, CwtError, CwtPlan, Peak};

/// Tested passes per call of the backend's `peaks` (bounds the memory of a batch).
const TEST_BATCH: usize = 256;

/// One tested pass's result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TestScore {
    /// max |W̄ − W_t| over the scales and the window (units of the CWT coefficients).
    pub di: f64,
    /// (1 + #{null ≥ DI}) / (n + 1).
    pub p_value: f64,
    /// DI > τ.
    pub detected: bool,
    /// The argmax's scale, as an index into the plan's scales.
    pub scale_index: usize,
    /// The argmax's grid sample (into the whole grid).
    pub sample: usize,
    /// The location estimate: the grid position of the argmax, m.
    pub x_hat_m: f64,
}

/// Everything [`score`] finds.
#[derive(Debug, Clone, PartialEq)]
pub struct Scores {
    /// W̄ over the window, scales × window (row-major).
    pub mean_map: Vec<f64>,
    /// The null indicators ([`super::null::null_indicators`] order).
    pub null: Vec<NullIndicator>,
    /// τ, the conformal (1 − α) quantile of the null indicators.
    pub threshold: f64,
    /// One per tested pass, in order.
    pub tests: Vec<TestScore>,
}

/// A failure to score.
#[derive(Debug, thiserror::Error)]
pub enum ScoreError {
    /// Too few baseline passes for the rate (a [`RecordingError::Fleet`]).
    #[error(transparent)]
    Fleet(#[from] RecordingError),
    #[error("wavelet transform: {0}")]
    Cwt(#[from] CwtError),
}

/// The error for `k` baseline passes at false-alarm rate α, if they are too few.
///
/// # Panics
/// If α is outside (0, 1).
pub fn check_baseline_size(k: usize, false_alarm_rate: f64) -> Result<(), RecordingError> {
    let needed = min_baseline_passes(false_alarm_rate);
    if k >= needed {
        return Ok(());
    }
    let lowest = if k >= 2 {
        format!(
            ", or raise --false-alarm-rate to at least {:.4} = 1/({k} + 1)",
            1.0 / (k as f64 + 1.0)
        )
    } else {
        String::new()
    };
    Err(RecordingError::Fleet(format!(
        "{k} baseline pass{} too few for a false-alarm rate of {false_alarm_rate}: the null \
         distribution is the baseline's own leave-one-out indicators, one per pass, and its \
         conformal (1 − α) quantile is finite only from {needed} of them; record at least \
         {needed} healthy passes{lowest}",
        if k == 1 { " is" } else { "es are" }
    )))
}

/// Scores tested passes against baseline passes (the module docs).
///
/// `baseline` (K × N) and `tests` (M × N) are passes on `grid` (N = `grid.len`, row-major,
/// m/s²); `plan` is the transform (its length must be N); indicators are taken over
/// `grid.window`.
///
/// # Errors
/// Too few baseline passes for α ([`check_baseline_size`]) or for the rule
/// ([`super::null::check_rule`]); a transform failure.
///
/// # Panics
/// If α is outside (0, 1) or the plan's length is not the grid's.
pub fn score(
    plan: &CwtPlan,
    grid: &PositionGrid,
    baseline: &[f64],
    tests: &[f64],
    backend: &dyn CwtBackend,
    false_alarm_rate: f64,
    rule: NullRule,
) -> Result<Scores, ScoreError> {
    let n = grid.len;
    assert_eq!(plan.len(), n, "score: the plan's length is not the grid's");
    let k = baseline.len() / n;
    check_baseline_size(k, false_alarm_rate)?;
    check_rule(k, rule).map_err(RecordingError::Fleet)?;
    let window = grid.window.clone();
    let (s, w) = (plan.scales().len(), window.len());
    let len = s * w;

    let mut maps = vec![0.0; k * len];
    backend.transform(plan, baseline, window.clone(), &mut maps)?;
    let mut mean_map = vec![0.0; len];
    for map in maps.chunks_exact(len) {
        for (m, v) in mean_map.iter_mut().zip(map) {
            *m += v;
        }
    }
    for m in &mut mean_map {
        *m /= k as f64;
    }
    let null = null_indicators(&mean_map, &maps, s, w, rule);
    drop(maps);
    let values: Vec<f64> = null.iter().map(|x| x.di).collect();
    let tau = threshold(&values, false_alarm_rate);
    let mut sorted = values;
    sorted.sort_by(f64::total_cmp);

    let mut tested = Vec::with_capacity(tests.len() / n);
    for batch in tests.chunks(TEST_BATCH * n) {
        let mut peaks = vec![
            Peak {
                value: 0.0,
                scale_index: 0,
                sample: 0
            };
            batch.len() / n
        ];
        backend.peaks(
            plan,
            batch,
            window.clone(),
            Some(&mean_map),
            &[-1.0],
            &mut peaks,
        )?;
        tested.extend(peaks.iter().map(|p| TestScore {
            di: p.value,
            p_value: conformal_p_value(&sorted, p.value),
            detected: is_detected(p.value, tau),
            scale_index: p.scale_index,
            sample: p.sample,
            x_hat_m: grid.x_m(p.sample),
        }));
    }
    Ok(Scores {
        mean_map,
        null,
        threshold: tau,
        tests: tested,
    })
}

/// The difference map W̄ − W(signal) of one pass over `window`, scales × window.
///
/// # Errors
/// A transform failure.
pub fn difference_map(
    plan: &CwtPlan,
    window: Range<usize>,
    mean_map: &[f64],
    backend: &dyn CwtBackend,
    signal: &[f64],
) -> Result<Vec<f64>, CwtError> {
    let mut map = vec![0.0; mean_map.len()];
    backend.transform(plan, signal, window, &mut map)?;
    for (d, m) in map.iter_mut().zip(mean_map) {
        *d = m - *d;
    }
    Ok(map)
}
