//! The scan detector: a generalised likelihood ratio (GLR) over a bank of damage templates
//! (issue 12, item 2) — a realisable detector that does not know the damage.
//!
//! # The model
//!
//! The difference signal is Δ = θ·u_k + n with n white Gaussian, per-sample σᵢ (the null
//! σ_Δ of [`super::bound`]), u_k one of T templates — the clean difference signals y_h − y_d
//! of a grid of damage locations × levels — and θ an unknown amplitude. Whitening
//! (x̃ᵢ = Δᵢ/σᵢ, ũ_kᵢ = u_kᵢ/σᵢ) gives unit noise, and for one template the log-likelihood
//! ratio against θ = 0, maximised over θ, is (Kay 1998, *Fundamentals of Statistical Signal
//! Processing II*, §7.3, the GLRT for a known signal shape with unknown amplitude in WGN;
//! Van Trees 1968, §2.5):
//!
//! ```text
//! max_θ ln p(x̃ | θũ_k)/p(x̃ | 0) = c_k²/2,    c_k = ⟨x̃, ũ_k⟩ / ‖ũ_k‖,    θ̂_k = c_k / ‖ũ_k‖
//! ```
//!
//! c_k is the whitened, normalised correlation; under H0 each c_k ~ N(0, 1). Maximising also
//! over the template index gives the scan statistic
//!
//! ```text
//! two-sided (θ ∈ ℝ):   S = max_k |c_k|      = √(2 ln Λ_GLR)
//! one-sided (θ ≥ 0):   S = max_k c_k        (= √(2 ln Λ_GLR) whenever S > 0)
//! ```
//!
//! and the argmax k̂ estimates the damage (its location and level in the bank), θ̂_k̂ its
//! amplitude relative to template k̂ (a size estimate wherever the difference signal is
//! proportional to a known function of the level: the study engine reads it through the
//! zone's flexibility increase, `study::BankLevels::size`). Damage lowers the stiffness, so the physical sign is
//! θ > 0 and [`Alternative::Positive`] is the more powerful choice; the two-sided form is
//! there for comparison. With one template, the one-sided scan *is* the matched filter
//! (POD = Q(Q⁻¹(α) − d), [`super::bound::pod_matched_filter`]); with many, the maximum costs
//! a higher threshold, and POD_scan ≤ POD_opt (tested).
//!
//! S is positively homogeneous of degree one in Δ, and c is linear in Δ: with common random
//! numbers, c(s + ε r_h n̄ − ε r_d n_d) = c(s) + ε r_h c(n̄) − ε r_d c(n_d), so one
//! correlation of each unit-noise signal per realisation serves every scenario and noise
//! level ([`TemplateBank::peak_of_combination`]), exactly as the CWT maps do in
//! [`super::indicator::peak_of_combination`].
//!
//! # Cost
//!
//! The bank stores the rows v_k = ũ_k / (‖ũ_k‖ σ) (T × N, f64, row-major), so
//! c = V·Δ is one matrix–vector product: T·N multiply–adds per signal (300 templates ×
//! 700 samples = 2.1·10⁵, ~0.1 ms on one core; 10⁴ realisations × 2 unit-noise signals ≈ 2 s
//! on one core), plus O(T) per scenario and noise level for the combination. Each row's dot
//! product is summed in four interleaved lanes, lanes added ((l₀ + l₁) + (l₂ + l₃)), then the
//! tail in index order: the result does not depend on the caller's batching.

/// Which amplitudes the scan allows (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Alternative {
    /// θ ≥ 0: S = max_k c_k (damage in the direction of the templates).
    Positive,
    /// θ ∈ ℝ: S = max_k |c_k|.
    TwoSided,
}

/// The scan statistic of one difference signal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanPeak {
    /// S (module docs), dimensionless (units of the whitened noise σ).
    pub value: f64,
    /// k̂, the index of the winning template (row of the bank); ties go to the first.
    pub template: usize,
    /// θ̂ = c_k̂ / ‖ũ_k̂‖, the maximum-likelihood amplitude of template k̂ (1 = the template
    /// itself; negative only in the two-sided scan).
    pub amplitude: f64,
}

/// Why a [`TemplateBank`] could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScanError {
    /// No templates or no samples.
    #[error("empty template bank ({templates} templates × {samples} samples)")]
    Empty {
        /// Templates given.
        templates: usize,
        /// Samples per template.
        samples: usize,
    },
    /// The template slice is not `templates × samples` long.
    #[error("template data: expected {expected} values ({templates} × {samples}), got {got}")]
    Length {
        /// `templates × samples`.
        expected: usize,
        /// Values given.
        got: usize,
        /// Templates.
        templates: usize,
        /// Samples per template.
        samples: usize,
    },
    /// A σ is not finite and > 0, or there are neither 1 nor `samples` of them.
    #[error("noise sigma {index}: {value} (need finite σ > 0, one or one per sample)")]
    Sigma {
        /// Index of the σ (or the count given, when the count is wrong).
        index: usize,
        /// Its value (NaN when the count is wrong).
        value: f64,
    },
    /// A template is zero (no damage signal) or not finite, so it cannot be normalised.
    #[error("template {index} has whitened norm {norm} (need finite and > 0)")]
    Degenerate {
        /// Index of the template.
        index: usize,
        /// Its whitened norm ‖u/σ‖.
        norm: f64,
    },
}

/// A bank of whitened, normalised damage templates, ready to correlate (module docs).
#[derive(Debug, Clone)]
pub struct TemplateBank {
    /// v_k = ũ_k / (‖ũ_k‖ σ), T × N row-major.
    rows: Vec<f64>,
    /// ‖ũ_k‖: the deflection of template k itself (the S a noise-free Δ = u_k gives).
    norms: Vec<f64>,
    samples: usize,
}

impl TemplateBank {
    /// A bank of `templates.len() / samples` templates u_k (row-major, `samples` values each,
    /// signal units) whitened by the noise σ (`sigma`: one value, or one per sample, signal
    /// units).
    ///
    /// ```
    /// use driveby::detect::scan::{Alternative, TemplateBank};
    /// // Two templates of 3 samples; σ = 0.5.
    /// let bank = TemplateBank::try_new(&[1.0, 2.0, 2.0, 0.0, 0.0, 1.0], 3, &[0.5]).unwrap();
    /// let peak = bank.scan(&[0.5, 1.0, 1.0], Alternative::Positive);
    /// // x = u₀/2: c₀ = ⟨x, u₀⟩/(σ‖u₀‖) = 4.5/1.5 = 3, θ̂ = 3/‖u₀/σ‖ = 3/6 = 0.5.
    /// assert_eq!(peak.template, 0);
    /// assert!((peak.value - 3.0).abs() < 1e-14 && (peak.amplitude - 0.5).abs() < 1e-14);
    /// ```
    ///
    /// # Errors
    /// [`ScanError`]: an empty bank, a wrong length, a σ that is not finite and positive, or a
    /// zero / non-finite template.
    pub fn try_new(templates: &[f64], samples: usize, sigma: &[f64]) -> Result<Self, ScanError> {
        let count = templates.len().checked_div(samples).unwrap_or(0);
        if count == 0 || samples == 0 {
            return Err(ScanError::Empty {
                templates: count,
                samples,
            });
        }
        if templates.len() != count * samples {
            return Err(ScanError::Length {
                expected: count * samples,
                got: templates.len(),
                templates: count,
                samples,
            });
        }
        if !(sigma.len() == 1 || sigma.len() == samples) {
            return Err(ScanError::Sigma {
                index: sigma.len(),
                value: f64::NAN,
            });
        }
        if let Some((index, &value)) = sigma
            .iter()
            .enumerate()
            .find(|(_, s)| !(s.is_finite() && **s > 0.0))
        {
            return Err(ScanError::Sigma { index, value });
        }
        let sigma_at = |i: usize| if sigma.len() == 1 { sigma[0] } else { sigma[i] };
        let mut rows = vec![0.0; count * samples];
        let mut norms = Vec::with_capacity(count);
        for (k, (u, v)) in templates
            .chunks_exact(samples)
            .zip(rows.chunks_exact_mut(samples))
            .enumerate()
        {
            let norm = u
                .iter()
                .enumerate()
                .map(|(i, x)| (x / sigma_at(i)) * (x / sigma_at(i)))
                .sum::<f64>()
                .sqrt();
            if !(norm.is_finite() && norm > 0.0) {
                return Err(ScanError::Degenerate { index: k, norm });
            }
            for (i, (vi, ui)) in v.iter_mut().zip(u).enumerate() {
                let s = sigma_at(i);
                *vi = ui / (s * s) / norm;
            }
            norms.push(norm);
        }
        Ok(Self {
            rows,
            norms,
            samples,
        })
    }

    /// Number of templates T.
    pub fn templates(&self) -> usize {
        self.norms.len()
    }

    /// Samples per template N.
    pub fn samples(&self) -> usize {
        self.samples
    }

    /// ‖ũ_k‖ = ‖u_k/σ‖, the deflection of template k (the S of a noise-free Δ = u_k).
    ///
    /// # Panics
    /// If `k` ≥ [`Self::templates`].
    pub fn template_norm(&self, k: usize) -> f64 {
        self.norms[k]
    }

    /// The whitened normalised correlations c_k = ⟨Δ/σ, ũ_k⟩/‖ũ_k‖ of the difference signal
    /// `difference` (N values, signal units) with every template, into `out` (T values,
    /// dimensionless). Allocation-free; T·N multiply–adds.
    ///
    /// # Panics
    /// If `difference` is not N long or `out` not T long.
    pub fn correlate(&self, difference: &[f64], out: &mut [f64]) {
        assert_eq!(
            difference.len(),
            self.samples,
            "TemplateBank::correlate: signal length vs samples"
        );
        assert_eq!(
            out.len(),
            self.templates(),
            "TemplateBank::correlate: output length vs templates"
        );
        for (o, row) in out.iter_mut().zip(self.rows.chunks_exact(self.samples)) {
            *o = dot(row, difference);
        }
    }

    /// The scan statistic of one difference signal (module docs); allocates the T
    /// correlations (use [`Self::correlate`] + [`Self::peak_of_combination`] in a loop).
    ///
    /// # Panics
    /// If `difference` is not N long.
    pub fn scan(&self, difference: &[f64], alternative: Alternative) -> ScanPeak {
        let mut c = vec![0.0; self.templates()];
        self.correlate(difference, &mut c);
        self.peak_of_combination(Some(&c), &[], alternative)
    }

    /// The scan statistic of the correlation vector `reference + Σ cᵢ·termᵢ` (each T long,
    /// from [`Self::correlate`]; `reference` None = zeros), the common-random-numbers form
    /// of the module docs. Summed per template in the order ((reference + c₁t₁) + c₂t₂) + …;
    /// ties go to the first template; NaN correlations never win.
    ///
    /// # Panics
    /// If a vector is not T long.
    pub fn peak_of_combination(
        &self,
        reference: Option<&[f64]>,
        terms: &[(f64, &[f64])],
        alternative: Alternative,
    ) -> ScanPeak {
        let t = self.templates();
        if let Some(r) = reference {
            assert_eq!(
                r.len(),
                t,
                "peak_of_combination: reference length vs templates"
            );
        }
        for (i, (_, v)) in terms.iter().enumerate() {
            assert_eq!(
                v.len(),
                t,
                "peak_of_combination: term {i} length vs templates"
            );
        }
        let mut best = ScanPeak {
            value: f64::NEG_INFINITY,
            template: 0,
            amplitude: f64::NAN,
        };
        let mut best_c = f64::NAN;
        for k in 0..t {
            let mut c = reference.map_or(0.0, |r| r[k]);
            for (coefficient, v) in terms {
                c += coefficient * v[k];
            }
            let value = match alternative {
                Alternative::Positive => c,
                Alternative::TwoSided => c.abs(),
            };
            if value > best.value {
                best.value = value;
                best.template = k;
                best_c = c;
            }
        }
        best.amplitude = best_c / self.norms[best.template];
        best
    }
}

/// ⟨a, b⟩ in four interleaved lanes, added ((l₀ + l₁) + (l₂ + l₃)), then the tail in order.
#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len();
    let b = &b[..n];
    let mut lanes = [0.0f64; 4];
    let (aq, bq) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ar, br) = (aq.remainder(), bq.remainder());
    for (x, y) in aq.zip(bq) {
        lanes[0] += x[0] * y[0];
        lanes[1] += x[1] * y[1];
        lanes[2] += x[2] * y[2];
        lanes[3] += x[3] * y[3];
    }
    let mut sum = (lanes[0] + lanes[1]) + (lanes[2] + lanes[3]);
    for (x, y) in ar.iter().zip(br) {
        sum += x * y;
    }
    sum
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detect::bound::tests::close;
    use crate::detect::bound::{deflection, pod_matched_filter, q_function};
    use crate::detect::stats::{clopper_pearson, is_detected, threshold};
    use crate::noise::stream::{Purpose, slot_stream, standard_normals};

    /// A Gaussian bump of width `w` samples at `centre`, height `h`: a stand-in for a
    /// damage's difference signal.
    fn bump(n: usize, centre: f64, w: f64, h: f64) -> Vec<f64> {
        (0..n)
            .map(|i| h * (-((i as f64 - centre) / w).powi(2)).exp())
            .collect()
    }

    /// Locations × levels: 6 centres × 3 heights over 120 samples.
    fn bank_templates(n: usize) -> (Vec<f64>, usize) {
        let mut t = Vec::new();
        let mut count = 0;
        for c in [20.0, 35.0, 50.0, 65.0, 80.0, 95.0] {
            for h in [0.5, 1.0, 2.0] {
                // Shape changes a little with the level (wider for larger damage), as the
                // real difference signals do.
                t.extend(bump(n, c, 6.0 + h, h));
                count += 1;
            }
        }
        (t, count)
    }

    /// The bank's correlations against a plainly written oracle: whiten, dot, divide by the
    /// whitened norm, one template at a time, with per-sample σ.
    #[test]
    fn correlations_match_plain_oracle() {
        let n = 123; // not a multiple of 4: exercises the tail
        let (t, count) = bank_templates(n);
        let sigma: Vec<f64> = (0..n).map(|i| 0.5 + 0.01 * i as f64).collect();
        let bank = TemplateBank::try_new(&t, n, &sigma).unwrap();
        let x: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
        let mut c = vec![0.0; count];
        bank.correlate(&x, &mut c);
        for k in 0..count {
            let u = &t[k * n..(k + 1) * n];
            let (mut num, mut norm2) = (0.0, 0.0);
            for i in 0..n {
                num += (x[i] / sigma[i]) * (u[i] / sigma[i]);
                norm2 += (u[i] / sigma[i]) * (u[i] / sigma[i]);
            }
            close(&format!("c_{k}"), c[k], num / norm2.sqrt(), 1e-13);
            close(
                &format!("‖ũ_{k}‖"),
                bank.template_norm(k),
                norm2.sqrt(),
                1e-13,
            );
        }
    }

    /// For one template, S² = 2 max_θ [ℓ(θ) − ℓ(0)] with ℓ the plainly written Gaussian
    /// log-likelihood, maximised by golden-section search (two-sided: θ ∈ [−10, 10];
    /// one-sided: θ ∈ [0, 10]), and θ̂ is the maximiser.
    #[test]
    fn statistic_is_the_generalised_likelihood_ratio() {
        let n = 64;
        let u = bump(n, 30.0, 5.0, 1.0);
        let sigma = 0.7;
        let bank = TemplateBank::try_new(&u, n, &[sigma]).unwrap();
        for (shift, sign) in [(0.8, 1.0), (0.3, -1.0)] {
            let x: Vec<f64> = (0..n)
                .map(|i| sign * shift * u[i] + 0.2 * (i as f64 * 1.3).cos())
                .collect();
            let llr = |theta: f64| -> f64 {
                (0..n)
                    .map(|i| {
                        let (r1, r0) = ((x[i] - theta * u[i]) / sigma, x[i] / sigma);
                        -0.5 * r1 * r1 + 0.5 * r0 * r0
                    })
                    .sum()
            };
            let golden = |mut a: f64, mut b: f64| -> f64 {
                let g = (5f64.sqrt() - 1.0) / 2.0;
                for _ in 0..200 {
                    let (c, d) = (b - g * (b - a), a + g * (b - a));
                    if llr(c) > llr(d) {
                        b = d;
                    } else {
                        a = c;
                    }
                }
                0.5 * (a + b)
            };
            let theta = golden(-10.0, 10.0);
            let two = bank.scan(&x, Alternative::TwoSided);
            close(
                "S² two-sided",
                two.value * two.value,
                2.0 * llr(theta),
                1e-9,
            );
            close("θ̂ two-sided", two.amplitude, theta, 1e-7);
            let theta_plus = golden(0.0, 10.0);
            let one = bank.scan(&x, Alternative::Positive);
            let glr = 2.0 * llr(theta_plus);
            if one.value > 0.0 {
                close("S² one-sided", one.value * one.value, glr, 1e-9);
            } else {
                // θ̂ clamps at 0: the GLR is 0 and S ≤ 0.
                close("GLR at θ = 0", glr, 0.0, 1e-9);
            }
        }
    }

    #[test]
    fn noise_free_template_is_found_with_unit_amplitude() {
        let n = 120;
        let (t, count) = bank_templates(n);
        let bank = TemplateBank::try_new(&t, n, &[0.1]).unwrap();
        for k in 0..count {
            let x = &t[k * n..(k + 1) * n];
            let p = bank.scan(x, Alternative::Positive);
            assert_eq!(p.template, k, "template {k}");
            close("θ̂", p.amplitude, 1.0, 1e-12);
            close("S = ‖ũ_k‖", p.value, bank.template_norm(k), 1e-12);
            // Anti-damage (−u_k): the two-sided scan finds it with θ̂ = −1.
            let neg: Vec<f64> = x.iter().map(|v| -v).collect();
            let p = bank.scan(&neg, Alternative::TwoSided);
            assert_eq!(p.template, k);
            close("θ̂ = −1", p.amplitude, -1.0, 1e-12);
        }
    }

    #[test]
    fn combination_equals_scan_of_the_combined_signal() {
        let n = 120;
        let (t, count) = bank_templates(n);
        let bank = TemplateBank::try_new(&t, n, &[0.3]).unwrap();
        let s = bump(n, 52.0, 7.0, 0.8);
        let mut a = vec![0.0; n];
        let mut b = vec![0.0; n];
        standard_normals(&mut slot_stream(3, Purpose::BaselineNoise, 0, 0), &mut a);
        standard_normals(&mut slot_stream(3, Purpose::DamagedNoise, 0, 0), &mut b);
        let (ca, cb) = (0.21, -0.19);
        let x: Vec<f64> = (0..n).map(|i| s[i] + ca * a[i] + cb * b[i]).collect();
        let (mut rs, mut ra, mut rb) = (vec![0.0; count], vec![0.0; count], vec![0.0; count]);
        bank.correlate(&s, &mut rs);
        bank.correlate(&a, &mut ra);
        bank.correlate(&b, &mut rb);
        for alt in [Alternative::Positive, Alternative::TwoSided] {
            let direct = bank.scan(&x, alt);
            let combined = bank.peak_of_combination(Some(&rs), &[(ca, &ra), (cb, &rb)], alt);
            assert_eq!(direct.template, combined.template);
            close("S", combined.value, direct.value, 1e-12);
            close("θ̂", combined.amplitude, direct.amplitude, 1e-12);
        }
    }

    /// One template, one-sided: the scan is the matched filter, so its Monte Carlo POD at its
    /// own null threshold must match Q(Q⁻¹(α) − d). A bank of 18 templates containing the
    /// true one must not beat that bound (the invariant POD_scan ≤ POD_opt of issue 12),
    /// and must beat α. 4000 null draws set τ; 4000 damaged draws give the POD.
    #[test]
    fn scan_pod_is_bounded_by_the_matched_filter() {
        let n = 120;
        let (t, _) = bank_templates(n);
        let sigma = 1.0;
        let truth = t[7 * n..8 * n].to_vec(); // centre 35, level 1.0
        let scale = 2.2 / deflection(&truth, &[sigma]); // d = 2.2
        let s: Vec<f64> = truth.iter().map(|v| v * scale).collect();
        let d = deflection(&s, &[sigma]);
        let alpha = 0.05;
        let single = TemplateBank::try_new(&truth, n, &[sigma]).unwrap();
        let bank = TemplateBank::try_new(&t, n, &[sigma]).unwrap();
        let draws = 4000;
        let stats = |bank: &TemplateBank, mean: &[f64], purpose: Purpose| -> Vec<f64> {
            let mut rng = slot_stream(9, purpose, 0, 0);
            let mut z = vec![0.0; n];
            (0..draws)
                .map(|_| {
                    standard_normals(&mut rng, &mut z);
                    let x: Vec<f64> = (0..n).map(|i| mean[i] + sigma * z[i]).collect();
                    bank.scan(&x, Alternative::Positive).value
                })
                .collect()
        };
        let zero = vec![0.0; n];
        let pod_of = |bank: &TemplateBank| -> (u64, f64) {
            let tau = threshold(&stats(bank, &zero, Purpose::NullHealthyNoise), alpha);
            let hits = stats(bank, &s, Purpose::DamagedNoise)
                .iter()
                .filter(|&&v| is_detected(v, tau))
                .count() as u64;
            (hits, tau)
        };
        let bound = pod_matched_filter(alpha, d);
        // Single template: the threshold is Q⁻¹(α) and the POD the bound itself.
        let (hits, tau) = pod_of(&single);
        let (lo, hi) = clopper_pearson(hits, draws as u64, 0.999);
        assert!(
            lo <= bound && bound <= hi,
            "single: {hits}/{draws}, bound {bound}"
        );
        close("single-template τ", tau, 1.6448536269514726, 0.12);
        // The bank: never above the bound (up to its interval), above α.
        let (hits, tau) = pod_of(&bank);
        let (lo, _) = clopper_pearson(hits, draws as u64, 0.999);
        assert!(lo <= bound, "bank: {hits}/{draws} beats the bound {bound}");
        assert!(lo > alpha, "bank: {hits}/{draws} no better than chance");
        // The bank's threshold is above the single-template one (the cost of the maximum)
        // and below the Bonferroni bound Q⁻¹(α/18).
        assert!(
            tau > 1.6448536269514726 && q_function(tau) > alpha / 18.0,
            "τ = {tau}"
        );
    }

    #[test]
    fn bank_errors() {
        assert!(matches!(
            TemplateBank::try_new(&[], 3, &[1.0]),
            Err(ScanError::Empty { .. })
        ));
        assert!(matches!(
            TemplateBank::try_new(&[1.0; 7], 3, &[1.0]),
            Err(ScanError::Length {
                expected: 6,
                got: 7,
                ..
            })
        ));
        assert!(matches!(
            TemplateBank::try_new(&[1.0; 6], 3, &[1.0, 0.0, 1.0]),
            Err(ScanError::Sigma { index: 1, .. })
        ));
        let err = TemplateBank::try_new(&[1.0, 1.0, 1.0, 0.0, 0.0, 0.0], 3, &[1.0]).unwrap_err();
        assert_eq!(
            err,
            ScanError::Degenerate {
                index: 1,
                norm: 0.0
            }
        );
        assert!(err.to_string().contains("template 1"), "{err}");
    }
}
