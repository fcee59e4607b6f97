//! The fused peak reduction shared by the CPU backends: argument checks and the running
//! max of |reference + w · W| with the tie rule of [`super::CwtBackend::peaks`] (the first
//! element in (scale, sample) row-major order wins, i.e. only a strictly larger value
//! replaces the current peak).

use std::ops::Range;

use super::{CwtError, CwtPlan, Peak};

/// Checks the arguments of [`super::CwtBackend::peaks`]; returns the batch size B.
///
/// # Errors
/// As [`CwtPlan::check_batch`], plus no weight, a non-finite weight, a reference that is
/// not S × W or holds a non-finite value, an `out` that is not B × K.
pub fn check_peaks_args(
    plan: &CwtPlan,
    signals: &[f64],
    window: &Range<usize>,
    reference: Option<&[f64]>,
    weights: &[f64],
    out: &[Peak],
) -> Result<usize, CwtError> {
    let b = plan.check_batch(signals, window)?;
    if weights.is_empty() {
        return Err(CwtError::LengthMismatch {
            what: "peak weights (at least one)",
            expected: 1,
            got: 0,
        });
    }
    if let Some(k) = weights.iter().position(|w| !w.is_finite()) {
        return Err(CwtError::NonFinite {
            signal: 0,
            sample: k,
            value: weights[k],
        });
    }
    let map_len = plan.scales().len() * window.len();
    if let Some(r) = reference {
        if r.len() != map_len {
            return Err(CwtError::LengthMismatch {
                what: "reference map (scales × window)",
                expected: map_len,
                got: r.len(),
            });
        }
        if let Some(i) = r.iter().position(|v| !v.is_finite()) {
            return Err(CwtError::NonFinite {
                signal: 0,
                sample: i,
                value: r[i],
            });
        }
    }
    if out.len() != b * weights.len() {
        return Err(CwtError::LengthMismatch {
            what: "peaks output (signals × weights)",
            expected: b * weights.len(),
            got: out.len(),
        });
    }
    Ok(b)
}

/// Checks the output length of [`super::CwtBackend::transform`] (B × S × W).
///
/// # Errors
/// [`CwtError::LengthMismatch`].
pub fn check_transform_out<O>(
    plan: &CwtPlan,
    batch: usize,
    window: &Range<usize>,
    out: &[O],
) -> Result<(), CwtError> {
    let expected = batch * plan.scales().len() * window.len();
    if out.len() != expected {
        return Err(CwtError::LengthMismatch {
            what: "transform output (signals × scales × window)",
            expected,
            got: out.len(),
        });
    }
    Ok(())
}

/// The empty peak every reduction starts from (value −∞ so that the first element wins).
pub fn empty_peak() -> Peak {
    Peak {
        value: f64::NEG_INFINITY,
        scale_index: 0,
        sample: 0,
    }
}

/// Folds one scale's row `row` (the coefficients of samples `window.start..`) into the
/// peaks `peaks[k]` of `|reference_row + weights[k] · row|`. Rows must be folded in scale
/// order for the tie rule to hold.
pub fn fold_row<T: Copy + Into<f64>>(
    peaks: &mut [Peak],
    weights: &[f64],
    reference_row: Option<&[f64]>,
    row: &[T],
    scale_index: usize,
    window_start: usize,
) {
    for (peak, &w) in peaks.iter_mut().zip(weights) {
        let mut best = peak.value;
        let mut at = usize::MAX;
        match reference_row {
            Some(r) => {
                for (i, (&c, &rv)) in row.iter().zip(r).enumerate() {
                    let v = (rv + w * c.into()).abs();
                    if v > best {
                        best = v;
                        at = i;
                    }
                }
            }
            None => {
                for (i, &c) in row.iter().enumerate() {
                    let v = (w * c.into()).abs();
                    if v > best {
                        best = v;
                        at = i;
                    }
                }
            }
        }
        if at != usize::MAX {
            *peak = Peak {
                value: best,
                scale_index,
                sample: window_start + at,
            };
        }
    }
}
