//! Hit/miss POD regression (MIL-HDBK-1823A): see [`super`] for the handbook references.
//!
//! Outcomes yᵢ ∈ {0, 1} (detected ⇔ DI > τ) at damage sizes aᵢ, x = g(a) with g = identity
//! or ln ([`SizeScale`]), and
//!
//! ```text
//! POD(a) = F(β₀ + β₁ g(a)),    F = logistic 1/(1 + e^(−η))  or  Φ(η)   ([`Link`])
//! ```
//!
//! fitted by maximum likelihood, ℓ(β) = Σ yᵢ ln F(ηᵢ) + (1 − yᵢ) ln(1 − F(ηᵢ)), with Newton's
//! method on the observed information and step halving (ℓ is concave for both links: both
//! F and 1 − F are log-concave), x standardised internally. The MLE exists iff the outcomes
//! are not separated (Albert & Anderson 1984, Biometrika 71, 1): in one dimension, iff some
//! miss lies above the smallest hit *and* some hit above the smallest miss
//! ([`PodModelError::Separated`]). Reported: β, their covariance = the inverse *expected*
//! information (Σ wᵢ x̃ᵢx̃ᵢᵀ)⁻¹, wᵢ = F′(ηᵢ)²/(F(1 − F)) — what R's `glm` and statsmodels'
//! `GLM` report; for the logit it equals the observed information — the deviance −2ℓ̂ (binary
//! data: the saturated model has ℓ = 0), and
//!
//! ```text
//! a50 = g⁻¹(−β₀/β₁),    a90 = g⁻¹((F⁻¹(0.9) − β₀)/β₁)      (β₁ > 0)
//! F⁻¹(0.9) = ln 9 (logit), Φ⁻¹(0.9) = 1.2815515655446004 (probit)
//! ```
//!
//! **a90/95** is the size at which the one-sided 95 % lower confidence bound of the POD curve
//! reaches 0.9, the bound taken pointwise from the likelihood-ratio confidence region
//!
//! ```text
//! R = {β : 2[ℓ(β̂) − ℓ(β)] ≤ c},   c = χ²₁(1 − 2·0.05) = z₀.₉₅² = 2.7055434540954...
//! POD_95(a) = min over β ∈ R of F(β₀ + β₁ g(a))
//! ```
//!
//! (one degree of freedom: for each a the bound is the profile-likelihood interval of the
//! scalar η(a), one-sided at 95 %). Since POD_95(a) ≥ 0.9 ⇔ β₀ + β₁g(a) ≥ F⁻¹(0.9) for all
//! β ∈ R, the crossing is the largest a90 in R: a90/95 = g⁻¹(x*), x* > x̂90 the root of
//! 2[ℓ̂ − ℓₚ(x)] = c with the profile ℓₚ(x) = max{ℓ(β) : β₀ + β₁x = F⁻¹(0.9)} (a
//! one-parameter fit with offset). As x → ∞ the profile tends to the intercept-only fit, so
//! a90/95 exists iff the likelihood-ratio statistic of the slope exceeds c
//! ([`PodModelError::ConfidenceUnbounded`] otherwise). [`HitMissFit::pod_lower_bound`]
//! draws POD_95(a) itself (it crosses 0.9 at a90/95: tested).
//!
//! [`fit_hit_miss_best`] fits all four {logit, probit} × {a, ln a} models to the same data
//! and picks the smallest deviance (all have two parameters, so deviance, AIC and BIC order
//! them alike).
use super::{
    Link, PodModelError, SizeScale, bound_root, count_distinct, invert_spd, newton_maximise,
    sandwich, z_confidence,
};
use crate::detect::stats::POD_TARGET;
use rayon::prelude::*;

/// A fitted hit/miss POD model (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct HitMissFit {
    /// The link F.
    pub link: Link,
    /// The size scale g.
    pub scale: SizeScale,
    /// β₀ (η = β₀ + β₁ g(a)).
    pub intercept: f64,
    /// β₁, per unit of g(a).
    pub slope: f64,
    /// Covariance of (β₀, β₁): the inverse expected information at the MLE.
    pub covariance: [[f64; 2]; 2],
    /// ℓ(β̂).
    pub log_likelihood: f64,
    /// −2ℓ(β̂).
    pub deviance: f64,
    /// Newton iterations used.
    pub iterations: usize,
    /// Observations.
    pub observations: usize,
    /// Hits among them.
    pub hits: usize,
    /// POD = 0.5, units of a (None when β₁ ≤ 0).
    pub a50: Option<f64>,
    /// POD = 0.9, units of a (None when β₁ ≤ 0).
    pub a90: Option<f64>,
    /// Where the 95 % lower bound reaches 0.9, units of a (module docs).
    pub a90_95: Option<f64>,
    /// Why a critical size is missing ([`PodModelError::NotIncreasing`],
    /// [`PodModelError::ConfidenceUnbounded`], or a failed profile fit); None when all exist.
    pub limitation: Option<PodModelError>,
    /// The data on the standardised scale, for the profile likelihood.
    data: BinaryData,
    /// (γ₀, γ₁) on the standardised scale.
    gamma: [f64; 2],
}

/// Outcomes with the sizes standardised: z = (g(a) − centre)/spread, identical outcomes
/// (the same z and hit) merged into one with their count as its weight — the likelihood
/// is the same sum, and a Monte Carlo study's thousands of realisations per damage level
/// cost one term each (`study::run::handbook`).
#[derive(Debug, Clone, PartialEq)]
struct BinaryData {
    z: Vec<f64>,
    hit: Vec<bool>,
    weight: Vec<f64>,
    centre: f64,
    spread: f64,
    link: Link,
}

impl BinaryData {
    /// (ℓ, ∇ℓ, ∇²ℓ) of the two-parameter model η = γ₀ + γ₁z at (γ₀, γ₁).
    fn full(&self, g0: f64, g1: f64) -> (f64, [f64; 2], [[f64; 2]; 2]) {
        let (mut l, mut grad, mut hess) = (0.0, [0.0; 2], [[0.0; 2]; 2]);
        for ((&z, &y), &w) in self.z.iter().zip(&self.hit).zip(&self.weight) {
            let (li, d1, d2) = self.link.terms(g0 + g1 * z, y);
            let (li, d1, d2) = (w * li, w * d1, w * d2);
            l += li;
            grad[0] += d1;
            grad[1] += d1 * z;
            hess[0][0] += d2;
            hess[0][1] += d2 * z;
            hess[1][1] += d2 * z * z;
        }
        hess[1][0] = hess[0][1];
        (l, grad, hess)
    }

    /// max over b of ℓ(η = offset + b(zᵢ − z0)), by 1-D Newton from `start` with step
    /// halving; returns (ℓₚ, b̂).
    fn profile(&self, z0: f64, offset: f64, start: f64) -> Result<(f64, f64), PodModelError> {
        let eval = |b: f64| {
            let (mut l, mut g, mut h) = (0.0, 0.0, 0.0);
            for ((&z, &y), &w) in self.z.iter().zip(&self.hit).zip(&self.weight) {
                let d = z - z0;
                let (li, d1, d2) = self.link.terms(offset + b * d, y);
                let (li, d1, d2) = (w * li, w * d1, w * d2);
                l += li;
                g += d1 * d;
                h += d2 * d * d;
            }
            (l, g, h)
        };
        let m = newton_maximise("hit/miss profile likelihood", [start], |b| {
            let (l, g, h) = eval(b[0]);
            Some((l, [g], [[h]]))
        })?;
        Ok((m.value, m.x[0]))
    }
}

impl HitMissFit {
    /// POD(a) = F(β₀ + β₁ g(a)) (0 for a ≤ 0 on the log scale).
    pub fn pod(&self, a: f64) -> f64 {
        let x = self.scale.apply(a);
        if x.is_nan() {
            return 0.0;
        }
        self.link.cdf(self.intercept + self.slope * x)
    }

    /// The one-sided 95 % lower confidence bound of POD(a), min F(η(a)) over the
    /// likelihood-ratio region (module docs): the η < η̂(a) with 2[ℓ̂ − ℓₚ(η)] = c, where ℓₚ
    /// is the profile over the lines through (g(a), η). 0 when no such η exists (the region
    /// allows POD(a) → 0) or a ≤ 0 on the log scale.
    ///
    /// # Errors
    /// [`PodModelError::NotConverged`] when a profile fit fails.
    pub fn pod_lower_bound(&self, a: f64) -> Result<f64, PodModelError> {
        let x = self.scale.apply(a);
        if x.is_nan() {
            return Ok(0.0);
        }
        let z0 = (x - self.data.centre) / self.data.spread;
        let eta_hat = self.gamma[0] + self.gamma[1] * z0;
        let c = z_confidence().powi(2);
        let excess = |eta: f64| -> Result<f64, PodModelError> {
            let (lp, _) = self.data.profile(z0, eta, self.gamma[1])?;
            Ok(2.0 * (self.log_likelihood - lp) - c)
        };
        // se(η̂(a)) from the covariance on the standardised scale sets the first step.
        let se = self.eta_standard_error(z0).max(1e-3);
        let (mut hi, mut lo) = (eta_hat, eta_hat - se);
        let mut step = se;
        let mut f_lo = excess(lo)?;
        let mut tries = 0;
        while f_lo < 0.0 {
            tries += 1;
            if tries > 60 || lo < -1e3 {
                return Ok(0.0);
            }
            hi = lo;
            step *= 2.0;
            lo -= step;
            f_lo = excess(lo)?;
        }
        let f_hi = excess(hi)?;
        let eta = bound_root(excess, (lo, hi), (f_lo, f_hi), 1e-13)?;
        Ok(self.link.cdf(eta))
    }

    /// se of η̂ at standardised position z0 from the (γ) covariance.
    fn eta_standard_error(&self, z0: f64) -> f64 {
        let cov = information_inverse(&self.data, self.gamma);
        (cov[0][0] + 2.0 * z0 * cov[0][1] + z0 * z0 * cov[1][1]).sqrt()
    }
}

/// Fits the hit/miss model POD(a) = F(β₀ + β₁ g(a)) to outcomes `hits` at sizes `sizes`
/// (units of a, e.g. the stiffness-loss fraction) by maximum likelihood (module docs), with
/// a50, a90 and a90/95.
///
/// ```
/// use driveby::detect::pod_model::{fit_hit_miss, Link, SizeScale};
/// let sizes = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8];
/// let hits = [false, false, true, false, true, false, true, true];
/// let fit = fit_hit_miss(&sizes, &hits, Link::Logit, SizeScale::Linear).unwrap();
/// assert!(fit.slope > 0.0);
/// assert!((fit.pod(fit.a50.unwrap()) - 0.5).abs() < 1e-12);
/// ```
///
/// # Errors
/// [`PodModelError`]: an invalid size, all outcomes alike, separated outcomes, fewer than
/// two distinct sizes, or no convergence. A fit that succeeds may still lack a critical size
/// ([`HitMissFit::limitation`]).
///
/// # Panics
/// If `sizes` and `hits` differ in length.
pub fn fit_hit_miss(
    sizes: &[f64],
    hits: &[bool],
    link: Link,
    scale: SizeScale,
) -> Result<HitMissFit, PodModelError> {
    assert_eq!(
        sizes.len(),
        hits.len(),
        "fit_hit_miss: sizes vs outcomes length"
    );
    let mut x = Vec::with_capacity(sizes.len());
    for (index, &a) in sizes.iter().enumerate() {
        let v = scale.apply(a);
        if !v.is_finite() {
            return Err(PodModelError::InvalidSize { index, value: a });
        }
        x.push(v);
    }
    let n = x.len();
    let n_hits = hits.iter().filter(|&&h| h).count();
    if n_hits == 0 || n_hits == n {
        return Err(PodModelError::AllSameOutcome {
            hits: n_hits,
            observations: n,
        });
    }
    let distinct = count_distinct(&x);
    if distinct < 2 {
        return Err(PodModelError::TooFewObservations {
            distinct,
            usable: n,
            needed: 2,
        });
    }
    check_separation(&x, hits)?;

    // Standardise: z = (x − mean)/sd (population sd), for the conditioning of H.
    let centre = x.iter().sum::<f64>() / n as f64;
    let spread = (x.iter().map(|v| (v - centre) * (v - centre)).sum::<f64>() / n as f64).sqrt();
    // Merge identical outcomes, in order of first appearance.
    let mut merged: Vec<(u64, bool, f64)> = Vec::new();
    let mut index: std::collections::HashMap<(u64, bool), usize> = std::collections::HashMap::new();
    for (&v, &h) in x.iter().zip(hits) {
        let z = (v - centre) / spread;
        match index.entry((z.to_bits(), h)) {
            std::collections::hash_map::Entry::Occupied(e) => merged[*e.get()].2 += 1.0,
            std::collections::hash_map::Entry::Vacant(e) => {
                e.insert(merged.len());
                merged.push((z.to_bits(), h, 1.0));
            }
        }
    }
    let data = BinaryData {
        z: merged.iter().map(|m| f64::from_bits(m.0)).collect(),
        hit: merged.iter().map(|m| m.1).collect(),
        weight: merged.iter().map(|m| m.2).collect(),
        centre,
        spread,
        link,
    };
    let mean_hit = n_hits as f64 / n as f64;
    let start = [link.quantile(mean_hit), 0.0];
    let m = newton_maximise("hit/miss regression", start, |g| {
        Some(data.full(g[0], g[1]))
    })?;
    let (gamma, log_likelihood, iterations) = (m.x, m.value, m.iterations);

    // Back to β on g(a): η = γ₀ + γ₁(x − m)/s ⇒ β₁ = γ₁/s, β₀ = γ₀ − γ₁m/s; Cov_β = T Cov_γ Tᵀ.
    let slope = gamma[1] / spread;
    let intercept = gamma[0] - gamma[1] * centre / spread;
    let cg = information_inverse(&data, gamma);
    let t = [[1.0, -centre / spread], [0.0, 1.0 / spread]];
    let covariance = sandwich(&t, &cg);

    let mut fit = HitMissFit {
        link,
        scale,
        intercept,
        slope,
        covariance,
        log_likelihood,
        deviance: -2.0 * log_likelihood,
        iterations,
        observations: n,
        hits: n_hits,
        a50: None,
        a90: None,
        a90_95: None,
        limitation: None,
        data,
        gamma,
    };
    if slope <= 0.0 {
        fit.limitation = Some(PodModelError::NotIncreasing { slope });
        return Ok(fit);
    }
    let q = link.quantile(POD_TARGET);
    fit.a50 = Some(scale.invert(-intercept / slope));
    fit.a90 = Some(scale.invert((q - intercept) / slope));
    match a90_95_hit_miss(&fit, q, mean_hit) {
        Ok(x) => fit.a90_95 = Some(scale.invert(x)),
        Err(e) => fit.limitation = Some(e),
    }
    Ok(fit)
}

/// The four hit/miss fits of one data set and the one with the smallest deviance.
#[derive(Debug, Clone, PartialEq)]
pub struct HitMissChoice {
    /// The fit with the smallest deviance among those that succeeded.
    pub best: HitMissFit,
    /// Every (link, scale) tried, in the order logit/linear, logit/log, probit/linear,
    /// probit/log, with its fit or why it failed.
    pub fits: Vec<(Link, SizeScale, Result<HitMissFit, PodModelError>)>,
}

/// [`fit_hit_miss`] with each link and scale, and the best by deviance (module docs; the
/// first on an exact tie). With a size ≤ 0 the log-scale fits fail and the comparison is
/// among the linear ones.
///
/// # Errors
/// The first fit's error when none succeeds.
///
/// # Panics
/// If `sizes` and `hits` differ in length.
pub fn fit_hit_miss_best(sizes: &[f64], hits: &[bool]) -> Result<HitMissChoice, PodModelError> {
    // The four fits in parallel (independent), listed in this order.
    let models: Vec<(Link, SizeScale)> = Link::ALL
        .into_iter()
        .flat_map(|link| SizeScale::ALL.into_iter().map(move |scale| (link, scale)))
        .collect();
    let fits: Vec<_> = models
        .into_par_iter()
        .map(|(link, scale)| (link, scale, fit_hit_miss(sizes, hits, link, scale)))
        .collect();
    let best = fits
        .iter()
        .filter_map(|(_, _, f)| f.as_ref().ok())
        .fold(None::<&HitMissFit>, |best, f| match best {
            Some(b) if b.deviance <= f.deviance => Some(b),
            _ => Some(f),
        })
        .cloned();
    match best {
        Some(best) => Ok(HitMissChoice { best, fits }),
        None => Err(fits
            .into_iter()
            .find_map(|(_, _, f)| f.err())
            .expect("four fits, none succeeded, so one has an error")),
    }
}

/// a90/95 on the g scale: the root x* > x̂90 of 2[ℓ̂ − ℓₚ(x)] = c (module docs).
fn a90_95_hit_miss(fit: &HitMissFit, q: f64, mean_hit: f64) -> Result<f64, PodModelError> {
    let data = &fit.data;
    let c = z_confidence().powi(2);
    // ℓ of the intercept-only model (F(β₀) = ȳ whatever the link): the profile's limit.
    let n = data.weight.iter().sum::<f64>();
    let l0 = n * (mean_hit * mean_hit.ln() + (1.0 - mean_hit) * (1.0 - mean_hit).ln());
    let statistic = 2.0 * (fit.log_likelihood - l0);
    if statistic <= c {
        return Err(PodModelError::ConfidenceUnbounded {
            statistic,
            critical: c,
        });
    }
    let g = fit.gamma;
    let z90 = (q - g[0]) / g[1];
    let excess = |z: f64| -> Result<f64, PodModelError> {
        let (lp, _) = data.profile(z, q, g[1])?;
        Ok(2.0 * (fit.log_likelihood - lp) - c)
    };
    // Delta-method se of ẑ90 = (q − γ₀)/γ₁ sets the first step.
    let cov = information_inverse(data, g);
    let grad = [-1.0 / g[1], -z90 / g[1]];
    let var = grad[0] * grad[0] * cov[0][0]
        + 2.0 * grad[0] * grad[1] * cov[0][1]
        + grad[1] * grad[1] * cov[1][1];
    let mut step = var.sqrt().max(1e-3);
    let (mut lo, mut hi) = (z90, z90 + step);
    let mut f_hi = excess(hi)?;
    let mut tries = 0;
    while f_hi < 0.0 {
        tries += 1;
        if tries > 80 {
            return Err(PodModelError::ConfidenceUnbounded {
                statistic,
                critical: c,
            });
        }
        lo = hi;
        step *= 2.0;
        hi += step;
        f_hi = excess(hi)?;
    }
    let f_lo = excess(lo)?;
    let z = bound_root(excess, (lo, hi), (f_lo, f_hi), 1e-13)?;
    Ok(data.centre + data.spread * z)
}

/// (Σ wᵢ z̃ᵢz̃ᵢᵀ)⁻¹ at γ: the inverse expected information on the standardised scale.
fn information_inverse(data: &BinaryData, g: [f64; 2]) -> [[f64; 2]; 2] {
    let mut info = [[0.0; 2]; 2];
    for (&z, &count) in data.z.iter().zip(&data.weight) {
        let w = count * data.link.fisher_weight(g[0] + g[1] * z);
        info[0][0] += w;
        info[0][1] += w * z;
        info[1][1] += w * z * z;
    }
    info[1][0] = info[0][1];
    invert_spd(&info).unwrap_or([[f64::NAN; 2]; 2])
}

/// Checks that hits and misses overlap in size (module docs).
fn check_separation(x: &[f64], hits: &[bool]) -> Result<(), PodModelError> {
    let (mut hit_min, mut hit_max) = (f64::INFINITY, f64::NEG_INFINITY);
    let (mut miss_min, mut miss_max) = (f64::INFINITY, f64::NEG_INFINITY);
    for (&v, &h) in x.iter().zip(hits) {
        if h {
            hit_min = hit_min.min(v);
            hit_max = hit_max.max(v);
        } else {
            miss_min = miss_min.min(v);
            miss_max = miss_max.max(v);
        }
    }
    if miss_max <= hit_min {
        return Err(PodModelError::Separated {
            largest_miss: miss_max,
            smallest_hit: hit_min,
        });
    }
    if hit_max <= miss_min {
        return Err(PodModelError::Separated {
            largest_miss: hit_max,
            smallest_hit: miss_min,
        });
    }
    Ok(())
}

#[cfg(test)]
// Index loops mirror the matrix formulas they check.
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::super::test_support::{close, nelder_mead};
    use super::*;
    use crate::noise::stream::{Purpose, slot_stream, standard_normals};

    /// Hit/miss data: `reps` outcomes at each of 12 sizes 0.02, 0.04, …, 0.24, a hit when a
    /// latent β₀ + β₁ ln a + N(0, 1) > 0 (a probit model in ln a with a50 = 0.08,
    /// β₁ = 2.5), normals from the crate's counter-based stream.
    fn hit_miss_data(reps: usize, seed: u64) -> (Vec<f64>, Vec<bool>) {
        let (a50, b1): (f64, f64) = (0.08, 2.5);
        let mut z = vec![0.0; 12 * reps];
        standard_normals(&mut slot_stream(seed, Purpose::DamagedNoise, 0, 0), &mut z);
        let mut sizes = Vec::new();
        let mut hits = Vec::new();
        for (i, zi) in z.iter().enumerate() {
            let a = 0.02 * (1 + i / reps) as f64;
            sizes.push(a);
            hits.push(b1 * (a.ln() - a50.ln()) + zi > 0.0);
        }
        (sizes, hits)
    }

    /// The plainly written log-likelihood of a hit/miss model at (β₀, β₁).
    fn plain_log_likelihood(link: Link, x: &[f64], y: &[bool], b: [f64; 2]) -> f64 {
        let mut l = 0.0;
        for (&xi, &yi) in x.iter().zip(y) {
            let eta = b[0] + b[1] * xi;
            let p = match link {
                Link::Logit => 1.0 / (1.0 + (-eta).exp()),
                Link::Probit => 0.5 * libm::erfc(-eta / std::f64::consts::SQRT_2),
            };
            l += if yi { p.ln() } else { (1.0 - p).ln() };
        }
        l
    }

    /// Every link and scale against the derivative-free oracle on the plainly written
    /// likelihood (coefficients to 1e−6), and the covariance against the plainly written
    /// expected information Σ F′²/(F(1 − F)) x̃x̃ᵀ, inverted by hand (1e−9).
    #[test]
    fn hit_miss_matches_derivative_free_oracle() {
        let (sizes, hits) = hit_miss_data(10, 1);
        for link in Link::ALL {
            for scale in SizeScale::ALL {
                let what = format!("{}/{}", link.name(), scale.name());
                let fit = fit_hit_miss(&sizes, &hits, link, scale).unwrap();
                let x: Vec<f64> = sizes.iter().map(|&a| scale.apply(a)).collect();
                let oracle = nelder_mead(
                    |b| -plain_log_likelihood(link, &x, &hits, b),
                    [0.0, 1.0],
                    0.5,
                );
                close(&format!("{what} β₀"), fit.intercept, oracle[0], 1e-6);
                close(&format!("{what} β₁"), fit.slope, oracle[1], 1e-6);
                let l = plain_log_likelihood(link, &x, &hits, [fit.intercept, fit.slope]);
                close(&format!("{what} ℓ"), fit.log_likelihood, l, 1e-12);
                close(&format!("{what} deviance"), fit.deviance, -2.0 * l, 1e-12);
                let mut info = [[0.0; 2]; 2];
                for &xi in &x {
                    let eta = fit.intercept + fit.slope * xi;
                    let w = match link {
                        Link::Logit => {
                            let p = 1.0 / (1.0 + (-eta).exp());
                            p * (1.0 - p)
                        }
                        Link::Probit => {
                            let p = 0.5 * libm::erfc(-eta / std::f64::consts::SQRT_2);
                            let d = (-0.5 * eta * eta).exp() / (2.0 * std::f64::consts::PI).sqrt();
                            d * d / (p * (1.0 - p))
                        }
                    };
                    info[0][0] += w;
                    info[0][1] += w * xi;
                    info[1][1] += w * xi * xi;
                }
                let det = info[0][0] * info[1][1] - info[0][1] * info[0][1];
                let want = [
                    [info[1][1] / det, -info[0][1] / det],
                    [-info[0][1] / det, info[0][0] / det],
                ];
                for r in 0..2 {
                    for c in 0..2 {
                        close(
                            &format!("{what} cov[{r}][{c}]"),
                            fit.covariance[r][c],
                            want[r][c],
                            1e-9,
                        );
                    }
                }
                // The critical sizes solve POD = 0.5 and 0.9 on the fitted curve.
                close(
                    &format!("{what} POD(a50)"),
                    fit.pod(fit.a50.unwrap()),
                    0.5,
                    1e-12,
                );
                close(
                    &format!("{what} POD(a90)"),
                    fit.pod(fit.a90.unwrap()),
                    0.9,
                    1e-12,
                );
                assert!(fit.a90_95.unwrap() > fit.a90.unwrap(), "{what}: {fit:?}");
            }
        }
    }

    /// a90/95 is the largest a90 = g⁻¹((F⁻¹(0.9) − β₀)/β₁) over the likelihood-ratio region
    /// {2[ℓ̂ − ℓ(β)] ≤ z₀.₉₅²}: an oracle that walks the region's boundary along 2000 rays
    /// from β̂ (the radius by bisection on the plainly written ℓ, concave so one crossing per
    /// ray), then refines the best ray by golden section. No profile likelihood involved.
    #[test]
    fn a90_95_is_the_largest_a90_in_the_likelihood_region() {
        let (sizes, hits) = hit_miss_data(8, 2);
        let c = 1.6448536269514722f64.powi(2);
        for (link, scale) in [
            (Link::Logit, SizeScale::Log),
            (Link::Probit, SizeScale::Linear),
        ] {
            let fit = fit_hit_miss(&sizes, &hits, link, scale).unwrap();
            let x: Vec<f64> = sizes.iter().map(|&a| scale.apply(a)).collect();
            let l_hat = plain_log_likelihood(link, &x, &hits, [fit.intercept, fit.slope]);
            let q = link.quantile(0.9);
            // Rays in the metric of the covariance, so that the region is nearly round.
            let (s0, s1) = (fit.covariance[0][0].sqrt(), fit.covariance[1][1].sqrt());
            let boundary_x90 = |angle: f64| -> f64 {
                let dir = [s0 * angle.cos(), s1 * angle.sin()];
                let inside = |r: f64| {
                    let b = [fit.intercept + r * dir[0], fit.slope + r * dir[1]];
                    2.0 * (l_hat - plain_log_likelihood(link, &x, &hits, b)) <= c
                };
                let (mut lo, mut hi) = (0.0, 1.0);
                while inside(hi) {
                    lo = hi;
                    hi *= 2.0;
                }
                for _ in 0..100 {
                    let mid = 0.5 * (lo + hi);
                    if inside(mid) { lo = mid } else { hi = mid }
                }
                let b = [fit.intercept + lo * dir[0], fit.slope + lo * dir[1]];
                (q - b[0]) / b[1]
            };
            let n = 2000;
            let best = (0..n)
                .map(|k| std::f64::consts::TAU * k as f64 / n as f64)
                .max_by(|a, b| boundary_x90(*a).total_cmp(&boundary_x90(*b)))
                .unwrap();
            let (mut lo, mut hi) = (best - 0.01, best + 0.01);
            let g = (5f64.sqrt() - 1.0) / 2.0;
            for _ in 0..100 {
                let (p, r) = (hi - g * (hi - lo), lo + g * (hi - lo));
                if boundary_x90(p) < boundary_x90(r) {
                    lo = p
                } else {
                    hi = r
                }
            }
            let oracle = scale.invert(boundary_x90(0.5 * (lo + hi)));
            close(
                &format!("{}/{} a90/95", link.name(), scale.name()),
                fit.a90_95.unwrap(),
                oracle,
                1e-7,
            );
        }
    }

    /// The lower-bound curve lies below the fitted curve, rises with size, and reaches 0.9
    /// exactly at a90/95 (the equivalence the module docs rely on).
    #[test]
    fn lower_bound_curve_crosses_0_9_at_a90_95() {
        let (sizes, hits) = hit_miss_data(10, 3);
        for link in Link::ALL {
            let fit = fit_hit_miss(&sizes, &hits, link, SizeScale::Log).unwrap();
            let a9095 = fit.a90_95.unwrap();
            close(
                "POD₉₅(a90/95)",
                fit.pod_lower_bound(a9095).unwrap(),
                0.9,
                1e-9,
            );
            let mut last = 0.0;
            for k in 1..40 {
                let a = 0.01 * k as f64;
                let lb = fit.pod_lower_bound(a).unwrap();
                assert!(
                    lb < fit.pod(a) && lb >= last,
                    "a = {a}: {lb} vs {} (last {last})",
                    fit.pod(a)
                );
                last = lb;
            }
        }
    }

    #[test]
    fn best_model_has_the_smallest_deviance() {
        let (sizes, hits) = hit_miss_data(10, 4);
        let choice = fit_hit_miss_best(&sizes, &hits).unwrap();
        assert_eq!(choice.fits.len(), 4);
        let order: Vec<_> = choice.fits.iter().map(|(l, s, _)| (*l, *s)).collect();
        assert_eq!(
            order,
            [
                (Link::Logit, SizeScale::Linear),
                (Link::Logit, SizeScale::Log),
                (Link::Probit, SizeScale::Linear),
                (Link::Probit, SizeScale::Log)
            ]
        );
        let min = choice
            .fits
            .iter()
            .map(|(_, _, f)| f.as_ref().unwrap().deviance)
            .fold(f64::INFINITY, f64::min);
        assert_eq!(choice.best.deviance, min);
        // A size of 0 (the undamaged control) rules out the log scale only.
        let mut s0 = sizes.clone();
        s0[0] = 0.0;
        let choice = fit_hit_miss_best(&s0, &hits).unwrap();
        assert_eq!(choice.best.scale, SizeScale::Linear);
        assert!(matches!(
            choice.fits[1].2,
            Err(PodModelError::InvalidSize { index: 0, .. })
        ));
    }

    #[test]
    fn hit_miss_errors_and_limitations() {
        let a = [0.1, 0.2, 0.3, 0.4];
        let e = |h: [bool; 4]| fit_hit_miss(&a, &h, Link::Logit, SizeScale::Linear).unwrap_err();
        assert!(matches!(
            e([true; 4]),
            PodModelError::AllSameOutcome { hits: 4, .. }
        ));
        // Complete and quasi-complete separation (a tie at the boundary).
        assert!(matches!(
            e([false, false, true, true]),
            PodModelError::Separated { .. }
        ));
        let quasi = fit_hit_miss(
            &[0.1, 0.2, 0.2, 0.3],
            &[false, false, true, true],
            Link::Probit,
            SizeScale::Linear,
        );
        assert!(
            matches!(
                quasi,
                Err(PodModelError::Separated {
                    largest_miss: 0.2,
                    smallest_hit: 0.2
                })
            ),
            "{quasi:?}"
        );
        // Reverse order: POD falling with size, also separated.
        assert!(matches!(
            e([true, true, false, false]),
            PodModelError::Separated { .. }
        ));
        let err =
            fit_hit_miss(&[0.0, 0.1], &[false, true], Link::Logit, SizeScale::Log).unwrap_err();
        assert_eq!(
            err,
            PodModelError::InvalidSize {
                index: 0,
                value: 0.0
            }
        );
        // Decreasing POD: a fit, but no critical sizes.
        let fit = fit_hit_miss(
            &a,
            &[true, false, true, false],
            Link::Logit,
            SizeScale::Linear,
        )
        .unwrap();
        assert!(fit.slope < 0.0 && fit.a50.is_none() && fit.a90_95.is_none());
        assert!(matches!(
            fit.limitation,
            Some(PodModelError::NotIncreasing { .. })
        ));
        // A weak trend: a50 and a90 exist, but the flat curve is inside the region.
        let fit = fit_hit_miss(
            &a,
            &[false, true, false, true],
            Link::Logit,
            SizeScale::Linear,
        )
        .unwrap();
        assert!(fit.a90.is_some() && fit.a90_95.is_none());
        assert!(
            matches!(
                fit.limitation,
                Some(PodModelError::ConfidenceUnbounded { .. })
            ),
            "{:?}",
            fit.limitation
        );
    }
}
