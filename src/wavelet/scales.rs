//! Scale specifications and pseudo-frequencies (paper Eq. 6: F = F_c / (s·Δ)).

use super::{CENTRE_FREQUENCY, CwtError};

/// The pseudo-frequency of `scale` (samples) at sampling period `dt_s`, Hz.
pub fn pseudo_frequency_hz(scale: f64, dt_s: f64) -> f64 {
    CENTRE_FREQUENCY / (scale * dt_s)
}

/// How a user names the scales of a transform.
#[derive(Debug, Clone, PartialEq)]
pub enum ScaleSpec {
    /// `start, start + step, …` up to and including `end` (within 1e-9·step).
    Range { start: f64, end: f64, step: f64 },
    /// Exactly these scales.
    List(Vec<f64>),
    /// `count` scales log-spaced from `start` to `end`, both included.
    LogSpaced { start: f64, end: f64, count: usize },
    /// `count` scales whose pseudo-frequencies are log-spaced from `high_hz` down to `low_hz`
    /// (ascending scales), both included.
    BandHz {
        low_hz: f64,
        high_hz: f64,
        count: usize,
    },
}

/// The smallest scale a transform takes is above this, in samples: the pseudo-frequency
/// F = F_c/(s·Δ) of a scale s ≤ 2·F_c = 0.5 reaches the Nyquist frequency 1/(2Δ), the rule
/// a band at Nyquist breaks too.
pub const NYQUIST_SCALE: f64 = 2.0 * CENTRE_FREQUENCY;

impl ScaleSpec {
    /// How many scales the form lists, without listing them (a resource check before
    /// [`ScaleSpec::resolve`]): 0 for a form `resolve` refuses anyway.
    pub fn count(&self) -> f64 {
        match *self {
            Self::Range { start, end, step } => {
                let n = ((end - start) / step * (1.0 + 1e-9)).floor() + 1.0;
                if n.is_finite() && n >= 1.0 { n } else { 0.0 }
            }
            Self::List(ref v) => v.len() as f64,
            Self::LogSpaced { count, .. } | Self::BandHz { count, .. } => count as f64,
        }
    }

    /// The scales, in samples, ascending as given.
    ///
    /// # Errors
    /// Non-positive or non-finite bounds, `end < start`, a zero count, a band outside
    /// (0, Nyquist) for this `dt_s`, or `dt_s ≤ 0`; a scale at or below
    /// [`NYQUIST_SCALE`] (its pseudo-frequency reaches Nyquist) or one given twice (within
    /// 1e-12 relative, the rule of a study's grid axes), whatever the form.
    pub fn resolve(&self, dt_s: f64) -> Result<Vec<f64>, CwtError> {
        let scales = self.expand(dt_s)?;
        let bad = |m: String| Err(CwtError::InvalidScaleSpec(m));
        if let Some(&s) = scales.iter().find(|&&s| s <= NYQUIST_SCALE) {
            // Hz to the millihertz, as the study summary prints them.
            let hz = |f: f64| (f * 1e3).round() / 1e3;
            let freq = if dt_s.is_finite() && dt_s > 0.0 {
                format!(
                    " (pseudo-frequency {} Hz) reaches the Nyquist frequency {} Hz",
                    hz(pseudo_frequency_hz(s, dt_s)),
                    hz(0.5 / dt_s)
                )
            } else {
                " reaches the Nyquist frequency".to_string()
            };
            return bad(format!(
                "scale {s}{freq}: scales must exceed {NYQUIST_SCALE} samples"
            ));
        }
        let mut sorted = scales.clone();
        sorted.sort_by(f64::total_cmp);
        if let Some(w) = sorted
            .windows(2)
            .find(|w| (w[1] - w[0]).abs() <= 1e-12 * w[1].abs().max(1.0))
        {
            return bad(format!(
                "scale {} is repeated (scales must be distinct)",
                w[0]
            ));
        }
        Ok(scales)
    }

    /// The scales of the form, before the rules every form shares.
    fn expand(&self, dt_s: f64) -> Result<Vec<f64>, CwtError> {
        let bad = |m: String| Err(CwtError::InvalidScaleSpec(m));
        let positive = |v: f64| v.is_finite() && v > 0.0;
        match *self {
            Self::Range { start, end, step } => {
                if !(positive(start) && positive(end) && positive(step)) {
                    return bad(format!(
                        "range {start}:{end}:{step} needs positive start, end and step"
                    ));
                }
                if end < start {
                    return bad(format!("range end {end} is below its start {start}"));
                }
                let n = ((end - start) / step + 1e-9).floor() as usize + 1;
                if n > 100_000 {
                    return bad(format!(
                        "range {start}:{end}:{step} has {n} scales (max 100000)"
                    ));
                }
                Ok((0..n).map(|i| start + i as f64 * step).collect())
            }
            Self::List(ref v) => {
                if v.is_empty() {
                    return bad("the scale list is empty".into());
                }
                if let Some(s) = v.iter().find(|s| !positive(**s)) {
                    return bad(format!("scale {s} must be positive"));
                }
                Ok(v.clone())
            }
            Self::LogSpaced { start, end, count } => {
                if !(positive(start) && positive(end)) || end < start || count == 0 {
                    return bad(format!(
                        "log-spaced {start}..{end} × {count} needs 0 < start ≤ end and count ≥ 1"
                    ));
                }
                Ok(log_spaced(start, end, count))
            }
            Self::BandHz {
                low_hz,
                high_hz,
                count,
            } => {
                if !positive(dt_s) {
                    return bad(format!("dt must be positive, got {dt_s}"));
                }
                let nyquist = 0.5 / dt_s;
                if !(positive(low_hz) && high_hz.is_finite()) || high_hz < low_hz || count == 0 {
                    return bad(format!(
                        "band {low_hz}:{high_hz} Hz × {count} needs 0 < low ≤ high and count ≥ 1"
                    ));
                }
                if high_hz >= nyquist {
                    return bad(format!(
                        "band {low_hz}:{high_hz} Hz reaches the Nyquist frequency {nyquist} Hz"
                    ));
                }
                let s_lo = CENTRE_FREQUENCY / (high_hz * dt_s);
                let s_hi = CENTRE_FREQUENCY / (low_hz * dt_s);
                Ok(log_spaced(s_lo, s_hi, count))
            }
        }
    }
}

fn log_spaced(start: f64, end: f64, count: usize) -> Vec<f64> {
    if count == 1 {
        return vec![start];
    }
    let (l0, l1) = (start.ln(), end.ln());
    (0..count)
        .map(|i| {
            if i == count - 1 {
                end
            } else {
                (l0 + (l1 - l0) * i as f64 / (count - 1) as f64).exp()
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integer_range_10_to_50_has_41_scales() {
        let s = ScaleSpec::Range {
            start: 10.0,
            end: 50.0,
            step: 1.0,
        }
        .resolve(1e-3)
        .unwrap();
        assert_eq!(s.len(), 41);
        assert_eq!((s[0], s[40]), (10.0, 50.0));
    }

    #[test]
    fn band_maps_through_pseudo_frequency() {
        // 20..4 Hz at 1.25 ms is scales 10..50 (CWT_CONVENTIONS.md).
        let s = ScaleSpec::BandHz {
            low_hz: 4.0,
            high_hz: 20.0,
            count: 5,
        }
        .resolve(1.25e-3)
        .unwrap();
        assert!(
            (s[0] - 10.0).abs() < 1e-9 && (s[4] - 50.0).abs() < 1e-9,
            "{s:?}"
        );
        assert!((pseudo_frequency_hz(10.0, 1.25e-3) - 20.0).abs() < 1e-12);
    }

    #[test]
    fn r15_scales_at_or_below_nyquist_and_repeated_scales_are_rejected_in_every_form() {
        let dt = 1e-3;
        let nyquist = |spec: ScaleSpec| {
            let r = spec.resolve(dt);
            assert!(
                matches!(&r, Err(CwtError::InvalidScaleSpec(m)) if m.contains("Nyquist")),
                "{r:?}"
            );
        };
        nyquist(ScaleSpec::List(vec![0.4, 10.0]));
        nyquist(ScaleSpec::List(vec![10.0, 0.5]));
        nyquist(ScaleSpec::Range {
            start: 0.25,
            end: 2.0,
            step: 0.25,
        });
        nyquist(ScaleSpec::LogSpaced {
            start: 0.1,
            end: 10.0,
            count: 5,
        });
        // Just above the limit is a scale.
        assert!(ScaleSpec::List(vec![0.5 + 1e-9]).resolve(dt).is_ok());
        let repeated = |spec: ScaleSpec, s: &str| {
            let r = spec.resolve(dt);
            assert!(
                matches!(&r, Err(CwtError::InvalidScaleSpec(m)) if m.starts_with(&format!("scale {s}")) && m.contains("is repeated")),
                "{r:?}"
            );
        };
        repeated(ScaleSpec::List(vec![10.0, 20.0, 10.0]), "10");
        repeated(
            ScaleSpec::LogSpaced {
                start: 8.0,
                end: 8.0,
                count: 3,
            },
            // exp(ln 8) = 7.999999999999998
            "",
        );
        repeated(
            ScaleSpec::BandHz {
                low_hz: 20.0,
                high_hz: 20.0,
                count: 2,
            },
            "12.5",
        );
        // One log-spaced scale from a point is not a repeat.
        assert!(
            ScaleSpec::LogSpaced {
                start: 8.0,
                end: 8.0,
                count: 1
            }
            .resolve(dt)
            .is_ok()
        );
    }

    #[test]
    fn band_above_nyquist_is_rejected() {
        let r = ScaleSpec::BandHz {
            low_hz: 1.0,
            high_hz: 500.0,
            count: 3,
        }
        .resolve(1e-3);
        assert!(matches!(r, Err(CwtError::InvalidScaleSpec(m)) if m.contains("Nyquist")));
    }
}
