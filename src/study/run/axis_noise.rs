//! The noise of a variability study's passes on the analysis axis, and the deflection of
//! the detector that knows every pass's draws (`ensemble.rs`, "The bound"; the derivation is
//! `detect::bound`'s).
//!
//! A pass's unit-level noise on the axis is the mean over its sensors of each sensor's
//! record noise a ⊙ n (n white, unit variance; a the amplitude of `noise::measurement`)
//! brought onto the axis. Two cases:
//!
//! - **White** ([`AxisNoise::White`]): every grid point is a record sample (the time domain;
//!   the position domain at the nominal speed, read by the front bogie). The noise is
//!   independent between grid points with variance var_j, and Δ = b̄ − t has
//!   σ_Δj² = Σ_k var_kj/K² + var_tj, so d = ‖s/σ_Δ‖ ([`crate::detect::bound::deflection`]).
//! - **Resampled** ([`AxisNoise::Resampled`]): the position domain off the nominal speed, or
//!   a trailing bogie, reads the record between its samples by the band-limited
//!   interpolation of `recording::resample` (16 taps), so grid point j's noise is
//!   Σ_i w_ji a_i n_i and neighbouring points share taps. Its covariance is banded,
//!   Σ_p = (1/S²) Σ_sensors W D Wᵀ (D = diag(a²), S sensors), Σ_Δ = Σ_k Σ_k/K² + Σ_t, and
//!   the clairvoyant detector's deflection is d² = sᵀ Σ_Δ⁻¹ s, by a banded Cholesky
//!   factorisation of Σ_Δ (once per realisation; one solve per damage case). Σ_Δ is
//!   positive definite but ill-conditioned where every pass is read faster than its
//!   record's Nyquist rate allows (the interpolator's stop band: condition numbers up to
//!   ~10⁸ in these studies, well within f64); a factorisation that fails gives NaN (the
//!   bound's columns NULL), never a wrong number.
//!
//! The white case keeps its closed form, so studies whose noise is white give the same bits
//! as before the resampled case existed.

use crate::detect::bound::deflection;
use crate::linalg::banded::BandedSym;
use crate::noise::NoiseAmplitude;
use crate::recording::resample::sinc_weights;

/// How one pass's unit-level noise reaches the axis (module docs).
pub(super) enum AxisNoise {
    /// Independent between grid points: the variance of each.
    White(Vec<f64>),
    /// Interpolated between record samples: one entry per sensor (the pass's noise is their
    /// mean).
    Resampled(Vec<ResampledSensor>),
}

/// One sensor's record noise, read at fractional record samples: grid point x_j reads
/// sample (x_j + offset − x₀)/step, as `ensemble.rs` puts the clean signal there.
pub(super) struct ResampledSensor {
    /// The noise amplitude a of the sensor's record.
    pub amplitude: NoiseAmplitude,
    /// Samples in the record.
    pub len: usize,
    /// The front bogie's position at the first sample, m.
    pub x0_m: f64,
    /// The sensor's offset behind the front bogie, m.
    pub offset_m: f64,
    /// The distance travelled per sample, v·Δt, m.
    pub step_m: f64,
}

impl ResampledSensor {
    /// The fractional record sample grid point `x` reads.
    pub fn sample_at(&self, x: f64) -> f64 {
        (x + self.offset_m - self.x0_m) / self.step_m
    }
}

/// The deflection at noise level 1 of each tested pass of `tested` against the healthy
/// tested pass `healthy` with the same draws, with the K baseline passes `base` (module
/// docs): d_c = ‖s_c‖ in the metric of Σ_Δ⁻¹, s_c = y_healthy − y_c (`clean` of each, on
/// the axis `x_axis`), over the grid points `over` (the reach, `ensemble.rs`: Σ_Δ's
/// sub-block there is the covariance of those points). NaN for every case where Σ_Δ cannot
/// be factored.
pub(super) fn unit_deflections(
    x_axis: &[f64],
    over: std::ops::Range<usize>,
    base: &[(&[f64], &AxisNoise)],
    healthy: (&[f64], &AxisNoise),
    tested: &[&[f64]],
) -> Vec<f64> {
    let k2 = (base.len() * base.len()) as f64;
    let x_axis = &x_axis[over.clone()];
    let difference = |t: &[f64]| -> Vec<f64> {
        healthy.0[over.clone()]
            .iter()
            .zip(&t[over.clone()])
            .map(|(h, t)| h - t)
            .collect()
    };
    // A white noise's variances over `over`; a resampled one is read at the grid points.
    let restrict = |n: &AxisNoise| match n {
        AxisNoise::White(var) => Some(AxisNoise::White(var[over.clone()].to_vec())),
        AxisNoise::Resampled(_) => None,
    };
    let restricted: Vec<Option<AxisNoise>> = base
        .iter()
        .map(|(_, n)| restrict(n))
        .chain(std::iter::once(restrict(healthy.1)))
        .collect();
    let passes = base
        .iter()
        .map(|(_, n)| *n)
        .chain(std::iter::once(healthy.1));
    // Each pass's noise and the divisor of its covariance in Σ_Δ.
    let noises: Vec<(&AxisNoise, f64)> = passes
        .zip(&restricted)
        .enumerate()
        .map(|(p, (n, r))| {
            (
                r.as_ref().unwrap_or(n),
                if p < base.len() { k2 } else { 1.0 },
            )
        })
        .collect();
    if let Some(var) = white_variance(&noises) {
        let sigma: Vec<f64> = var.iter().map(|v| v.sqrt()).collect();
        return tested
            .iter()
            .map(|t| deflection(&difference(t), &sigma))
            .collect();
    }
    let Some(sigma) = covariance(x_axis, &noises) else {
        return vec![f64::NAN; tested.len()];
    };
    tested
        .iter()
        .map(|t| {
            let s = difference(t);
            let mut x = s.clone();
            sigma.solve_in_place(&mut x);
            let d2: f64 = s.iter().zip(&x).map(|(a, b)| a * b).sum();
            d2.max(0.0).sqrt()
        })
        .collect()
}

/// Σ_p var_p/c_p when every pass's noise is white (the closed form's order of operations:
/// the healthy tested pass's variance, then each baseline pass's in turn), else `None`.
fn white_variance(noises: &[(&AxisNoise, f64)]) -> Option<Vec<f64>> {
    let (last, rest) = noises.split_last()?;
    let AxisNoise::White(var_h) = last.0 else {
        return None;
    };
    let mut var = var_h.clone();
    for (n, c) in rest {
        let AxisNoise::White(vb) = n else {
            return None;
        };
        for (v, x) in var.iter_mut().zip(vb) {
            *v += x / c;
        }
    }
    Some(var)
}

/// The taps of one resampled sensor at every grid point: (first record sample, weights).
type Taps = Vec<(usize, Vec<f64>)>;

/// Σ_Δ = Σ_p Σ_p/c_p on the axis, factored (Cholesky), or `None` when it is not positive
/// definite (module docs).
fn covariance(x_axis: &[f64], noises: &[(&AxisNoise, f64)]) -> Option<BandedSym> {
    let n = x_axis.len();
    let taps: Vec<Vec<Taps>> = noises
        .iter()
        .map(|(noise, _)| match noise {
            AxisNoise::White(_) => Vec::new(),
            AxisNoise::Resampled(sensors) => sensors
                .iter()
                .map(|s| {
                    x_axis
                        .iter()
                        .map(|&x| sinc_weights(s.len, s.sample_at(x)))
                        .collect()
                })
                .collect(),
        })
        .collect();
    // The band: the farthest pair of grid points whose taps share a record sample.
    let mut kd = 0;
    for sensor in taps.iter().flatten() {
        for (j, (first, w)) in sensor.iter().enumerate() {
            let end = first + w.len();
            let reach = sensor[j..].iter().take_while(|(f, _)| *f < end).count();
            kd = kd.max(reach.saturating_sub(1));
        }
    }
    let mut sigma = BandedSym::zeros(n, kd);
    for ((noise, c), taps) in noises.iter().zip(&taps) {
        match noise {
            AxisNoise::White(var) => {
                for (j, v) in var.iter().enumerate() {
                    sigma.add(j, j, v / c);
                }
            }
            AxisNoise::Resampled(sensors) => {
                let scale = 1.0 / (c * (sensors.len() * sensors.len()) as f64);
                for (s, sensor) in sensors.iter().zip(taps) {
                    add_sensor(&mut sigma, scale, &s.amplitude, sensor);
                }
            }
        }
    }
    sigma.factor_in_place().ok()?;
    Some(sigma)
}

/// Adds `scale`·W D Wᵀ of one sensor (its taps W, D = diag(a²)) into `sigma`'s band.
fn add_sensor(sigma: &mut BandedSym, scale: f64, a: &NoiseAmplitude, taps: &Taps) {
    for (j, (fj, wj)) in taps.iter().enumerate() {
        let end = fj + wj.len();
        for (l, (fl, wl)) in taps.iter().enumerate().skip(j) {
            if *fl >= end {
                break;
            }
            // The record samples both read: fl … end − 1 (fl ≥ fj: the grid increases).
            let mut acc = 0.0;
            for r in *fl..end.min(fl + wl.len()) {
                acc += wj[r - fj] * wl[r - fl] * a.at(r).powi(2);
            }
            sigma.add(l, j, scale * acc);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::recording::resample::sinc_interpolate;
    use nalgebra::{DMatrix, DVector};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The axis noise matrix of one sensor, column i the interpolation of the unit record
    /// e_i at every grid point (literally, by `sinc_interpolate`), times a_i.
    fn noise_matrix(x_axis: &[f64], s: &ResampledSensor) -> DMatrix<f64> {
        let mut m = DMatrix::zeros(x_axis.len(), s.len);
        let mut e = vec![0.0; s.len];
        for i in 0..s.len {
            e[i] = 1.0;
            for (j, &x) in x_axis.iter().enumerate() {
                m[(j, i)] = sinc_interpolate(&e, s.sample_at(x)) * s.amplitude.at(i);
            }
            e[i] = 0.0;
        }
        m
    }

    /// A resampled pass of `sensors` sensors read at speed ratio `ratio` to the grid's.
    fn sensor(rng: &mut ChaCha8Rng, len: usize, ratio: f64, pointwise: bool) -> ResampledSensor {
        ResampledSensor {
            amplitude: if pointwise {
                NoiseAmplitude::Pointwise((0..len).map(|_| rng.random_range(0.2..1.5)).collect())
            } else {
                NoiseAmplitude::PerSignal(rng.random_range(0.2..1.5))
            },
            len,
            x0_m: -rng.random_range(0.0..0.3),
            offset_m: rng.random_range(0.0..0.5),
            step_m: 0.1 * ratio,
        }
    }

    /// d_c² = s_cᵀ Σ_Δ⁻¹ s_c against Σ_Δ formed densely from each sensor's interpolation
    /// matrix (Σ_p = (1/S²) Σ_sensors (W D^½)(W D^½)ᵀ, Σ_Δ = Σ_k Σ_k/K² + Σ_t) and solved by
    /// nalgebra's dense Cholesky: passes read slower and faster than the grid, one or two
    /// sensors, per-signal and pointwise amplitudes, and a white baseline pass among them;
    /// over the whole grid and over a stretch of it (the dense Σ_Δ's sub-block).
    #[test]
    fn resampled_deflections_match_a_dense_covariance() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let n = 60;
        // The grid: every 0.1 m from 0.4 m (inside every record).
        let x_axis: Vec<f64> = (0..n).map(|j| 0.4 + 0.1 * j as f64).collect();
        let len = 90;
        for trial in 0..6 {
            let pointwise = trial % 2 == 1;
            let sensors = 1 + trial % 3 / 2;
            let passes: Vec<AxisNoise> = [0.93, 1.07, 1.0, 1.04]
                .iter()
                .enumerate()
                .map(|(p, &ratio)| {
                    if p == 2 && trial >= 3 {
                        AxisNoise::White((0..n).map(|_| rng.random_range(0.5..2.0)).collect())
                    } else {
                        AxisNoise::Resampled(
                            (0..sensors)
                                .map(|_| sensor(&mut rng, len, ratio, pointwise))
                                .collect(),
                        )
                    }
                })
                .collect();
            let clean = |rng: &mut ChaCha8Rng| -> Vec<f64> {
                (0..n)
                    .map(|j| (0.3 * j as f64).sin() + rng.random_range(-0.1..0.1))
                    .collect()
            };
            let healthy = clean(&mut rng);
            let tested: Vec<Vec<f64>> = (0..3).map(|_| clean(&mut rng)).collect();
            let blank = vec![0.0; n];
            // Three baseline passes and the healthy tested pass (the last).
            let base: Vec<(&[f64], &AxisNoise)> =
                passes[..3].iter().map(|p| (blank.as_slice(), p)).collect();
            let cases: Vec<&[f64]> = tested.iter().map(|t| t.as_slice()).collect();
            let mut sigma = DMatrix::<f64>::zeros(n, n);
            for (p, noise) in passes.iter().enumerate() {
                let c = if p < 3 { 9.0 } else { 1.0 };
                match noise {
                    AxisNoise::White(v) => {
                        for j in 0..n {
                            sigma[(j, j)] += v[j] / c;
                        }
                    }
                    AxisNoise::Resampled(ss) => {
                        for s in ss {
                            let m = noise_matrix(&x_axis, s);
                            sigma += &m * m.transpose() / (c * (ss.len() * ss.len()) as f64);
                        }
                    }
                }
            }
            // The whole axis, and a stretch of it (the dense matrix's sub-block there).
            for over in [0..n, 7..52] {
                let got =
                    unit_deflections(&x_axis, over.clone(), &base, (&healthy, &passes[3]), &cases);
                let m = over.len();
                let sub = sigma.view((over.start, over.start), (m, m)).into_owned();
                let chol = sub.cholesky().expect("positive definite");
                for (t, g) in tested.iter().zip(&got) {
                    let s = DVector::from_iterator(m, over.clone().map(|j| healthy[j] - t[j]));
                    let want = s.dot(&chol.solve(&s)).sqrt();
                    assert!(
                        (g - want).abs() <= 1e-7 * want,
                        "trial {trial}, grid points {over:?}: d {g} vs dense {want}"
                    );
                }
            }
        }
    }

    /// White noise everywhere: the closed form ‖s/σ_Δ‖, σ_Δ² = var_t + Σ_k var_k/K², over
    /// the whole axis and over a stretch of it.
    #[test]
    fn white_deflections_are_the_closed_form() {
        let n = 5;
        let var = |c: f64| AxisNoise::White((0..n).map(|j| c + j as f64).collect());
        let (b1, b2, t) = (var(1.0), var(2.0), var(0.5));
        let healthy = vec![1.0, 2.0, 3.0, 4.0, 5.0];
        let tested = vec![0.0, 2.5, 3.0, 1.0, 5.0];
        let blank = vec![0.0; n];
        let base = [(blank.as_slice(), &b1), (blank.as_slice(), &b2)];
        for over in [0..n, 1..4] {
            let d = unit_deflections(&[0.0; 5], over.clone(), &base, (&healthy, &t), &[&tested])[0];
            let want: f64 = over
                .map(|j| {
                    let v = 0.5 + j as f64 + (1.0 + j as f64) / 4.0 + (2.0 + j as f64) / 4.0;
                    (healthy[j] - tested[j]).powi(2) / v
                })
                .sum::<f64>()
                .sqrt();
            assert!((d - want).abs() <= 1e-14 * want, "{d} vs {want}");
        }
    }
}
