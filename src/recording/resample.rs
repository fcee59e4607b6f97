//! One recorded pass → the common position grid, after checking that the recording can be.
//!
//! # Rules (each failure names the pass, and for a sample its column and file row)
//!
//! 1. At least [`MIN_SAMPLES`] samples; time strictly increasing; position never decreasing
//!    (a held GNSS fix may repeat; a pass must run towards increasing position).
//! 2. The pass covers the grid: its positions reach from x0 − margin to x1 + margin.
//! 3. **Sampling fast enough for the scales.** The Mexican hat's spectrum
//!    |ψ̂(ω)| ∝ ω² e^{−ω²/2} peaks at ω = √2 and falls to 1 % of the peak at ω = 3.9085 per
//!    unit of scale, so scale a (grid samples) responds up to [`BAND_EDGE_CYCLES`]/a cycles
//!    per grid sample, k = 0.6221/(a·Δx) cycles/m for the smallest scale. A recording at
//!    f_s Hz moving at up to v m/s resolves k only if f_s ≥ 2·k·v.
//! 4. **Gaps.** No step between samples over the bridge and its margins longer than the limit:
//!    `max_gap_s`, by default 1/(2·k·v), the longest step that still samples that band.
//!    Shorter gaps are filled by the linear interpolation of step (b) below.
//!
//! # Method
//!
//! (a) **Position.** A least-squares quadratic x(t) (constant acceleration) through the
//!     positions of the samples over the grid's extent, so that GNSS jitter and held fixes
//!     become neither jitter nor steps in the resampled signal; its speed must stay positive
//!     there. Its RMS residual is reported. (x = v·t from a given speed is fitted exactly.)
//! (b) **Uniform time base.** The samples over the grid's extent and a guard either side are
//!     linearly interpolated onto t₀ + k·Δt, Δt their median step (an identity, to rounding,
//!     for a uniformly sampled recording).
//! (c) **Anti-alias low-pass**, only when the recording is denser than the grid (the grid's
//!     Nyquist frequency in time, f_N = v_min/(2Δx), below f_s/2): a linear-phase FIR applied
//!     centred (zero phase), the Blackman-windowed sinc with cut-off 0.8·f_N, pass band to
//!     [`AA_PASS_FRACTION`]·f_N, stop band from f_N at −74 dB, M = ⌈5.5·f_s/(0.4·f_N)⌉ (even)
//!     taps + 1, unit DC gain (at the ends of the series, the taps that fall on it,
//!     renormalised).
//! (d) **Interpolation** of the filtered series at the time the fitted x(t) puts the sensor
//!     at each grid position: band-limited, a Blackman-windowed sinc over 16 samples (Smith
//!     & Gossett 1984). It errs by at most 3·10⁻⁴ of a tone's amplitude from 4 samples per
//!     period up (7·10⁻⁴ at 3; a Catmull–Rom cubic errs by 9·10⁻² at 4 and 2·10⁻³ at 12), so
//!     even a recording at the slowest rate rule 3 allows keeps the band.
//!
//! The smallest scale must itself lie in the pass band: a ≥ [`min_scale`] grid samples.

use super::RecordingError;
use super::grid::PositionGrid;
use super::pass::PassRecording;

/// Fewest samples a pass may have.
pub const MIN_SAMPLES: usize = 4;

/// Where the Mexican hat's spectrum falls to 1 % of its peak, in cycles per unit of scale:
/// ω = 3.908542 solves ω² e^{−ω²/2} = 0.01 · 2e^{−1}; 3.908542/(2π) = 0.622064.
pub const BAND_EDGE_CYCLES: f64 = 0.622_064;

/// The anti-alias filter's pass band, as a fraction of the grid's Nyquist frequency (the
/// cut-off is midway between it and the Nyquist frequency, where the stop band begins).
pub const AA_PASS_FRACTION: f64 = 0.6;

/// Blackman window: transition width Δω = 11π/M for a filter of order M (Oppenheim &
/// Schafer 2010, *Discrete-Time Signal Processing*, 3rd ed., Table 7.2; peak approximation
/// error −74 dB), i.e. M = 5.5·f_s/Δf.
const BLACKMAN_TRANSITION: f64 = 5.5;

/// Samples either side of the interpolation point used by [`sinc_interpolate`].
const INTERP_HALF_WIDTH: usize = 8;

/// Extra uniform samples kept beyond the filter's half-length (the interpolator's reach).
const GUARD_EXTRA: usize = INTERP_HALF_WIDTH + 1;

/// Positions within this fraction of a grid step of the grid's ends count as covering them.
const COVER_SLACK: f64 = 1e-6;

/// The smallest scale, in grid samples, whose band (to 1 % of the spectral peak) lies in the
/// anti-alias filter's pass band: [`BAND_EDGE_CYCLES`] / (0.5 · [`AA_PASS_FRACTION`]) = 2.07.
pub fn min_scale() -> f64 {
    BAND_EDGE_CYCLES / (0.5 * AA_PASS_FRACTION)
}

/// What the rules need from the analysis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResampleSettings {
    /// The smallest wavelet scale, grid samples.
    pub smallest_scale: f64,
    /// The gap limit, s (`None`: the default of rule 4).
    pub max_gap_s: Option<f64>,
}

/// What resampling found out about a pass.
#[derive(Debug, Clone, PartialEq)]
pub struct PassDiagnostics {
    /// Recorded samples over the grid's extent.
    pub samples: usize,
    /// 1 / median step, Hz.
    pub sampling_rate_hz: f64,
    /// Bridge length / fitted crossing time, m/s.
    pub speed_mps: f64,
    /// The fitted speed's extremes over the grid's extent, m/s.
    pub speed_min_mps: f64,
    pub speed_max_mps: f64,
    /// RMS residual of the position fit, m.
    pub position_fit_rms_m: f64,
    /// Longest step between samples over the grid's extent, s.
    pub max_step_s: f64,
    /// The gap limit applied, s.
    pub max_gap_s: f64,
    /// The anti-alias cut-off, Hz (`None`: not filtered, the recording is not denser than the
    /// grid).
    pub anti_alias_cutoff_hz: Option<f64>,
    /// Anti-alias filter taps (0 when not filtered).
    pub anti_alias_taps: usize,
    /// The fitted time at which the sensor is at the bridge start, s.
    pub bridge_entry_s: f64,
}

/// A pass on the grid.
#[derive(Debug, Clone, PartialEq)]
pub struct GridPass {
    /// The pass's name ([`PassRecording::id`]).
    pub id: String,
    /// Its file and `pass` label ([`PassRecording::file`], [`PassRecording::label`]).
    pub file: String,
    pub label: Option<String>,
    /// Acceleration at each grid position, m/s² (length [`PositionGrid::len`]).
    pub signal: Vec<f64>,
    pub diagnostics: PassDiagnostics,
}

/// Checks `pass` against the rules of the module docs and resamples it onto `grid`.
///
/// # Errors
/// The first rule the pass breaks, as a [`RecordingError`] naming the pass (and the column
/// and row of a sample at fault).
pub fn resample_pass(
    pass: &PassRecording,
    grid: &PositionGrid,
    settings: &ResampleSettings,
) -> Result<GridPass, RecordingError> {
    let whole = |rule: String| RecordingError::Pass {
        pass: pass.id.clone(),
        rule,
    };
    let n = pass.time_s.len();
    if n < MIN_SAMPLES {
        return Err(whole(format!(
            "has {n} samples; a pass needs at least {MIN_SAMPLES}"
        )));
    }
    check_order(pass)?;

    // Rule 2: coverage, and the cut [lo, hi] of samples spanning the grid.
    let (p, t) = (&pass.position_m, &pass.time_s);
    let slack = COVER_SLACK * grid.step_m;
    let (start, end) = (grid.start_m(), grid.end_m());
    if p[0] > start + slack || p[n - 1] < end - slack {
        return Err(whole(format!(
            "does not cover the bridge and its margins: the grid needs positions from {} m to {} \
             m (bridge {} m to {} m, margin {} m), the pass runs from {} m to {} m",
            num(start),
            num(end),
            grid.bridge_start_m,
            grid.bridge_end_m,
            grid.margin_m,
            num(p[0]),
            num(p[n - 1])
        )));
    }
    let lo = p.iter().rposition(|&x| x <= start + slack).unwrap_or(0);
    let hi = p.iter().position(|&x| x >= end - slack).unwrap_or(n - 1);
    if hi < lo + 2 {
        return Err(whole(format!(
            "has only {} samples from {} m to {} m, too few to fit its position (sampled far \
             too slowly for this grid)",
            hi + 1 - lo,
            num(start),
            num(end)
        )));
    }
    let mut steps: Vec<f64> = t[lo..=hi].windows(2).map(|w| w[1] - w[0]).collect();
    let max_step_s = steps.iter().fold(0.0f64, |m, &s| m.max(s));
    steps.sort_by(f64::total_cmp);
    let dt = steps[steps.len() / 2];
    let fs = 1.0 / dt;

    // (a) The position fit and its speed.
    let fit = Quadratic::fit(&t[lo..=hi], &p[lo..=hi]);
    let (v_start, v_end) = (fit.speed(t[lo]), fit.speed(t[hi]));
    let (v_min, v_max) = (v_start.min(v_end), v_start.max(v_end));
    if v_min.is_nan() || v_min <= 0.0 {
        return Err(whole(format!(
            "the position fitted from {} m to {} m (least-squares quadratic in time) stops or \
             runs backwards: speed {} m/s; the sensor must move towards increasing position \
             across the bridge",
            num(start),
            num(end),
            num(v_min)
        )));
    }

    // Rule 3: the sampling rate resolves the smallest scale's band at the top speed.
    let band_cycles_per_m = BAND_EDGE_CYCLES / (settings.smallest_scale * grid.step_m);
    let needed_hz = 2.0 * band_cycles_per_m * v_max;
    if fs < needed_hz {
        return Err(whole(format!(
            "sampled at {} Hz while moving at up to {} m/s ({} m between samples): the smallest \
             scale, {} grid samples ({} m), has content up to {} cycles/m (where the Mexican \
             hat's spectrum falls to 1 % of its peak), which needs at least {} Hz at this speed",
            num(fs),
            num(v_max),
            num(v_max * dt),
            settings.smallest_scale,
            num(settings.smallest_scale * grid.step_m),
            num(band_cycles_per_m),
            num(needed_hz)
        )));
    }

    // Rule 4: gaps over the grid's extent.
    let limit = settings.max_gap_s.unwrap_or(1.0 / needed_hz);
    if let Some(i) = (lo + 1..=hi).find(|&i| t[i] - t[i - 1] > limit * (1.0 + 1e-9)) {
        let why = match settings.max_gap_s {
            Some(_) => "--max-gap-s".to_string(),
            None => format!(
                "the longest step that still samples the smallest scale's band at {} m/s; \
                 --max-gap-s sets it",
                num(v_max)
            ),
        };
        return Err(RecordingError::Sample {
            pass: pass.id.clone(),
            column: pass.time_column.clone(),
            row: pass.rows[i],
            rule: format!(
                "the step from row {} ({} s) is a gap longer than the limit, {} s ({why})",
                pass.rows[i - 1],
                num(t[i - 1]),
                num(limit)
            ),
            got: format!("{} s", num(t[i] - t[i - 1])),
        });
    }

    // (b) + (c): the uniform, anti-alias-filtered series around the cut.
    let nyquist_grid_hz = v_min / (2.0 * grid.step_m);
    let taps = if nyquist_grid_hz < 0.5 * fs {
        let cutoff = 0.5 * (AA_PASS_FRACTION + 1.0) * nyquist_grid_hz;
        let transition = (1.0 - AA_PASS_FRACTION) * nyquist_grid_hz;
        Some((cutoff, blackman_lowpass(cutoff / fs, transition / fs)))
    } else {
        None
    };
    let half = taps.as_ref().map_or(0, |(_, h)| h.len() / 2) + GUARD_EXTRA;
    let t_first = (t[lo] - half as f64 * dt).max(t[0]);
    let t_last = (t[hi] + half as f64 * dt).min(t[n - 1]);
    let uniform = regularise(t, &pass.accel_mps2, t_first, dt, t_last);
    let series = match &taps {
        Some((_, h)) => filter_zero_phase(&uniform, h),
        None => uniform,
    };

    // (d) Band-limited interpolation at the time of each grid position.
    let signal = (0..grid.len)
        .map(|j| sinc_interpolate(&series, (fit.time_at(grid.x_m(j)) - t_first) / dt))
        .collect();
    let entry = fit.time_at(grid.bridge_start_m);
    let exit = fit.time_at(grid.bridge_end_m);
    Ok(GridPass {
        id: pass.id.clone(),
        file: pass.file.clone(),
        label: pass.label.clone(),
        signal,
        diagnostics: PassDiagnostics {
            samples: hi + 1 - lo,
            sampling_rate_hz: fs,
            speed_mps: (grid.bridge_end_m - grid.bridge_start_m) / (exit - entry),
            speed_min_mps: v_min,
            speed_max_mps: v_max,
            position_fit_rms_m: fit.rms_m,
            max_step_s,
            max_gap_s: limit,
            anti_alias_cutoff_hz: taps.as_ref().map(|(c, _)| *c),
            anti_alias_taps: taps.as_ref().map_or(0, |(_, h)| h.len()),
            bridge_entry_s: entry,
        },
    })
}

/// `v` to 6 decimals, trailing zeros dropped (`50`, `98.534886`, `0.8` for
/// 0.7999999999999998): the numbers of the messages.
pub(crate) fn num(v: f64) -> String {
    let s = format!("{v:.6}");
    let s = if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.')
    } else {
        &s
    };
    if s == "-0" { "0".into() } else { s.into() }
}

/// Rule 1: time strictly increasing, position never decreasing.
fn check_order(pass: &PassRecording) -> Result<(), RecordingError> {
    let sample = |column: &str, i: usize, rule: String, got: String| RecordingError::Sample {
        pass: pass.id.clone(),
        column: column.to_string(),
        row: pass.rows[i],
        rule,
        got,
    };
    let t = &pass.time_s;
    if let Some(i) =
        (1..t.len()).find(|&i| t[i].partial_cmp(&t[i - 1]) != Some(std::cmp::Ordering::Greater))
    {
        return Err(sample(
            &pass.time_column,
            i,
            format!(
                "time must increase from one sample to the next (row {}: {} s)",
                pass.rows[i - 1],
                num(t[i - 1])
            ),
            format!("{} s", num(t[i])),
        ));
    }
    let p = &pass.position_m;
    if let Some(i) = (1..p.len()).find(|&i| p[i] < p[i - 1]) {
        let column = pass.position_column.as_deref().unwrap_or(&pass.time_column);
        return Err(sample(
            column,
            i,
            format!(
                "the position must never decrease (row {}: {} m); a pass runs towards increasing \
                 position",
                pass.rows[i - 1],
                num(p[i - 1])
            ),
            format!("{} m", num(p[i])),
        ));
    }
    Ok(())
}

/// x(t) = a + b·s + c·s², s = (t − centre)/half, fitted by least squares.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Quadratic {
    centre: f64,
    half: f64,
    a: f64,
    b: f64,
    c: f64,
    rms_m: f64,
}

impl Quadratic {
    /// The least-squares fit through (t, x); at least 3 points with distinct times.
    fn fit(t: &[f64], x: &[f64]) -> Self {
        let (t0, t1) = (t[0], t[t.len() - 1]);
        let centre = 0.5 * (t0 + t1);
        let half = 0.5 * (t1 - t0);
        // Normal equations in s ∈ [−1, 1] (well conditioned), centred x.
        let x_mean = x.iter().sum::<f64>() / x.len() as f64;
        let mut m = [[0.0f64; 3]; 3];
        let mut r = [0.0f64; 3];
        for (&ti, &xi) in t.iter().zip(x) {
            let s = (ti - centre) / half;
            let basis = [1.0, s, s * s];
            for (row, &bi) in basis.iter().enumerate() {
                for (col, &bj) in basis.iter().enumerate() {
                    m[row][col] += bi * bj;
                }
                r[row] += bi * (xi - x_mean);
            }
        }
        let [a, b, c] = solve3(m, r);
        let mut q = Self {
            centre,
            half,
            a: a + x_mean,
            b,
            c,
            rms_m: 0.0,
        };
        let ss: f64 = t
            .iter()
            .zip(x)
            .map(|(&ti, &xi)| (q.position(ti) - xi).powi(2))
            .sum();
        q.rms_m = (ss / x.len() as f64).sqrt();
        q
    }

    fn position(&self, t: f64) -> f64 {
        let s = (t - self.centre) / self.half;
        self.a + s * (self.b + s * self.c)
    }

    /// dx/dt, m/s.
    fn speed(&self, t: f64) -> f64 {
        let s = (t - self.centre) / self.half;
        (self.b + 2.0 * self.c * s) / self.half
    }

    /// The time at which the fit reaches `x` (the root on the increasing branch; positions
    /// slightly beyond the fitted range extrapolate along it).
    fn time_at(&self, x: f64) -> f64 {
        let d = x - self.a;
        // c·s² + b·s − d = 0, the root that tends to d/b as c → 0 (no cancellation).
        let disc = (self.b * self.b + 4.0 * self.c * d).max(0.0);
        let s = 2.0 * d / (self.b + disc.sqrt());
        self.centre + self.half * s
    }
}

/// Solves the 3 × 3 system `m · v = r` by Gaussian elimination with partial pivoting.
#[allow(clippy::needless_range_loop)] // the textbook index form of the elimination
fn solve3(mut m: [[f64; 3]; 3], mut r: [f64; 3]) -> [f64; 3] {
    for k in 0..3 {
        let p = (k..3)
            .max_by(|&i, &j| m[i][k].abs().total_cmp(&m[j][k].abs()))
            .unwrap_or(k);
        m.swap(k, p);
        r.swap(k, p);
        for i in k + 1..3 {
            let f = m[i][k] / m[k][k];
            for j in k..3 {
                m[i][j] -= f * m[k][j];
            }
            r[i] -= f * r[k];
        }
    }
    let mut v = [0.0; 3];
    for k in (0..3).rev() {
        let s: f64 = (k + 1..3).map(|j| m[k][j] * v[j]).sum();
        v[k] = (r[k] - s) / m[k][k];
    }
    v
}

/// The samples (t, y) linearly interpolated at t_first + k·dt for every such time ≤ t_last
/// (the times must increase and bracket [t_first, t_last]).
fn regularise(t: &[f64], y: &[f64], t_first: f64, dt: f64, t_last: f64) -> Vec<f64> {
    let count = ((t_last - t_first) / dt + 1e-9).floor() as usize + 1;
    let mut out = Vec::with_capacity(count);
    let mut i = 0;
    for k in 0..count {
        let u = t_first + k as f64 * dt;
        while i + 2 < t.len() && t[i + 1] <= u {
            i += 1;
        }
        let w = ((u - t[i]) / (t[i + 1] - t[i])).clamp(0.0, 1.0);
        out.push(y[i] + w * (y[i + 1] - y[i]));
    }
    out
}

/// A Blackman-windowed-sinc low-pass of odd length M + 1 (M even) with cut-off `cutoff` and
/// transition width `transition`, both in cycles per sample; unit DC gain.
fn blackman_lowpass(cutoff: f64, transition: f64) -> Vec<f64> {
    let order = (BLACKMAN_TRANSITION / transition).ceil() as usize;
    let order = order + order % 2;
    let mid = (order / 2) as f64;
    let two_pi = 2.0 * std::f64::consts::PI;
    let mut h: Vec<f64> = (0..=order)
        .map(|k| {
            let u = k as f64 - mid;
            let sinc = if u == 0.0 {
                2.0 * cutoff
            } else {
                (two_pi * cutoff * u).sin() / (std::f64::consts::PI * u)
            };
            let phase = two_pi * k as f64 / order as f64;
            let window = 0.42 - 0.5 * phase.cos() + 0.08 * (2.0 * phase).cos();
            sinc * window
        })
        .collect();
    let sum: f64 = h.iter().sum();
    for v in &mut h {
        *v /= sum;
    }
    h
}

/// `x` filtered by the odd-length linear-phase FIR `h`, centred (zero phase); at the ends,
/// the taps that fall on the series, renormalised to unit sum.
fn filter_zero_phase(x: &[f64], h: &[f64]) -> Vec<f64> {
    let half = h.len() / 2;
    let n = x.len();
    (0..n)
        .map(|i| {
            let k0 = half.saturating_sub(i);
            let k1 = (n - 1 + half - i).min(h.len() - 1);
            let mut acc = 0.0;
            for (k, &hk) in h.iter().enumerate().take(k1 + 1).skip(k0) {
                acc += hk * x[i + k - half];
            }
            if k0 == 0 && k1 == h.len() - 1 {
                acc
            } else {
                acc / h[k0..=k1].iter().sum::<f64>()
            }
        })
        .collect()
}

/// Band-limited interpolation of `y` at fractional index `u` (Smith & Gossett 1984, "A
/// flexible sampling-rate conversion method", ICASSP): Σ y[i]·sinc(u − i)·w(u − i) over the
/// [`INTERP_HALF_WIDTH`] samples either side, w the Blackman window over that span (indices
/// clamped at the ends of the series). Also how the study engine puts simulated passes on
/// its position grid (`study::run::ensemble`), so recorded and simulated signals are
/// resampled alike.
pub(crate) fn sinc_interpolate(y: &[f64], u: f64) -> f64 {
    let last = y.len() as isize - 1;
    let mut acc = 0.0;
    for (i, w) in sinc_kernel(u) {
        acc += w * y[i.clamp(0, last) as usize];
    }
    acc
}

/// The taps of [`sinc_interpolate`] at `u`: (sample index before clamping, weight
/// sinc(u − i)·w(u − i)) for the [`INTERP_HALF_WIDTH`] samples either side.
fn sinc_kernel(u: f64) -> impl Iterator<Item = (isize, f64)> {
    let k = u.floor() as isize;
    let half = INTERP_HALF_WIDTH as isize;
    let span = 2.0 * INTERP_HALF_WIDTH as f64;
    let pi = std::f64::consts::PI;
    (k - half + 1..=k + half).map(move |i| {
        let d = u - i as f64;
        let sinc = if d == 0.0 {
            1.0
        } else {
            (pi * d).sin() / (pi * d)
        };
        let phase = 2.0 * pi * (d + INTERP_HALF_WIDTH as f64) / span;
        let window = 0.42 - 0.5 * phase.cos() + 0.08 * (2.0 * phase).cos();
        (i, sinc * window)
    })
}

/// [`sinc_interpolate`] of a series of `len` samples at `u` as a linear map: the first
/// sample it reads and the weight of each consecutive sample from there (the taps clamped
/// onto the ends merged), so that it is Σ_k weights[k]·y[first + k]. How the study engine
/// finds the covariance of resampled noise (`study::run::ensemble`, "The bound").
pub(crate) fn sinc_weights(len: usize, u: f64) -> (usize, Vec<f64>) {
    let last = len as isize - 1;
    let taps: Vec<(usize, f64)> = sinc_kernel(u)
        .map(|(i, w)| (i.clamp(0, last) as usize, w))
        .collect();
    let first = taps.iter().map(|t| t.0).min().unwrap_or(0);
    let end = taps.iter().map(|t| t.0).max().unwrap_or(0) + 1;
    let mut weights = vec![0.0; end - first];
    for (i, w) in taps {
        weights[i - first] += w;
    }
    (first, weights)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::recording::grid::DEFAULT_STEP_M;
    use crate::recording::pass::AccelUnits;
    use std::f64::consts::PI;

    /// A pass sampled at `fs` Hz from `x_start` m at constant speed `v` m/s for `duration` s,
    /// with acceleration `f(x)` (a function of position).
    fn pass_of(
        fs: f64,
        v: f64,
        x_start: f64,
        duration: f64,
        f: impl Fn(f64) -> f64,
    ) -> PassRecording {
        let n = (duration * fs) as usize;
        let time_s: Vec<f64> = (0..n).map(|i| i as f64 / fs).collect();
        let position_m: Vec<f64> = time_s.iter().map(|t| x_start + v * t).collect();
        PassRecording {
            id: "p.csv".into(),
            file: "p.csv".into(),
            label: None,
            rows: (1..=n).collect(),
            accel_mps2: position_m.iter().map(|&x| f(x)).collect(),
            time_s,
            position_m,
            time_column: "time_s".into(),
            accel_column: "acc_mps2".into(),
            position_column: Some("x_m".into()),
            units: AccelUnits::Mps2,
        }
    }

    /// `sinc_weights` is `sinc_interpolate` as a linear map, inside the series and where
    /// its taps are clamped onto either end.
    #[test]
    fn sinc_weights_reproduce_the_interpolation() {
        let y: Vec<f64> = (0..40)
            .map(|i| (0.37 * i as f64).sin() + 0.01 * i as f64)
            .collect();
        for u in [0.0, 0.3, 2.5, 7.9, 17.25, 20.0, 33.6, 38.2, 39.0] {
            let (first, w) = sinc_weights(y.len(), u);
            assert!(first + w.len() <= y.len());
            let got: f64 = w.iter().enumerate().map(|(k, w)| w * y[first + k]).sum();
            let want = sinc_interpolate(&y, u);
            assert!((got - want).abs() < 1e-14, "u {u}: {got} vs {want}");
        }
    }

    const SETTINGS: ResampleSettings = ResampleSettings {
        smallest_scale: 10.0,
        max_gap_s: None,
    };

    fn grid() -> PositionGrid {
        PositionGrid::try_new(0.0, 20.165, 6.25, DEFAULT_STEP_M).unwrap()
    }

    /// max |got − want(x_j)| over the grid, and the sample.
    fn worst(g: &PositionGrid, got: &[f64], want: impl Fn(f64) -> f64) -> (usize, f64) {
        (0..g.len)
            .map(|j| (j, (got[j] - want(g.x_m(j))).abs()))
            .fold((0, 0.0), |m, x| if x.1 > m.1 { x } else { m })
    }

    #[test]
    fn an_in_band_tone_survives_resampling_at_several_rates_and_speeds() {
        // A spatial wave of 2 m (0.5 cycles/m, the middle of scales 10–50 on the paper's grid)
        // recorded at 200 Hz to 10 kHz, 25 to 40 m/s: denser and sparser than the grid.
        let g = grid();
        let wave = |x: f64| (2.0 * PI * 0.5 * x).sin();
        for fs in [200.0, 800.0, 1000.0, 3000.0, 10_000.0] {
            for v in [25.0, 33.3, 40.0] {
                let p = pass_of(fs, v, -12.0, 45.0 / v, wave);
                let r = resample_pass(&p, &g, &SETTINGS).unwrap();
                let (j, err) = worst(&g, &r.signal, wave);
                // The interpolator's 3e-4 plus the Blackman pass-band ripple (2e-4).
                assert!(
                    err < 5e-4,
                    "fs {fs} Hz, v {v} m/s: grid sample {j}: |Δ| = {err:e}"
                );
                let d = &r.diagnostics;
                assert_eq!(d.anti_alias_taps > 0, v / (2.0 * DEFAULT_STEP_M) < fs / 2.0);
                assert!((d.speed_mps - v).abs() < 1e-9 * v, "{}", d.speed_mps);
                assert!(d.position_fit_rms_m < 1e-9);
                assert!((d.sampling_rate_hz - fs).abs() < 1e-6 * fs);
            }
        }
    }

    #[test]
    fn the_anti_alias_filter_removes_what_the_grid_cannot_hold() {
        // Recorded at 5 kHz, 33.3 m/s: the grid's Nyquist is 400 Hz. A 700 Hz tone would alias
        // onto the grid at 100 Hz; the filter's stop band (−74 dB) removes it.
        let g = grid();
        let v = 100.0 / 3.0;
        let (fs, x0) = (5000.0, -12.0);
        let tone = move |x: f64| (2.0 * PI * 700.0 * (x - x0) / v).sin();
        let p = pass_of(fs, v, x0, 45.0 / v, tone);
        let r = resample_pass(&p, &g, &SETTINGS).unwrap();
        let inner = g.window.clone();
        let peak = r.signal[inner].iter().fold(0.0f64, |m, y| m.max(y.abs()));
        assert!(peak < 1e-3, "aliased residue {peak:e}");
        let d = r.diagnostics;
        assert!((d.anti_alias_cutoff_hz.unwrap() - 0.8 * 400.0).abs() < 1e-6);
        // M = ⌈5.5 · 5000 / 160⌉ = 172 (even) → 173 taps.
        assert_eq!(d.anti_alias_taps, 173);
    }

    #[test]
    fn quadratic_motion_gnss_jitter_and_short_gaps() {
        // Decelerating from 36 to 30 m/s; positions from 10 Hz fixes with ±5 cm errors,
        // linearly interpolated; three lost samples in the middle of the bridge.
        let g = grid();
        let wave = |x: f64| (2.0 * PI * 0.4 * x).cos();
        let fs = 1000.0;
        let (x_start, v0, acc) = (-12.0, 36.0, -4.0);
        let n = 1500;
        let mut time_s: Vec<f64> = (0..n).map(|i| i as f64 / fs).collect();
        let true_x: Vec<f64> = time_s
            .iter()
            .map(|t| x_start + v0 * t + 0.5 * acc * t * t)
            .collect();
        let fix_err = [
            0.05, -0.03, 0.02, -0.05, 0.04, 0.0, -0.02, 0.03, -0.04, 0.01, 0.05, -0.01, 0.02,
            -0.03, 0.04, 0.0,
        ];
        let position_m: Vec<f64> = time_s
            .iter()
            .zip(&true_x)
            .map(|(&t, &x)| {
                let k = (t * 10.0).floor() as usize;
                let w = t * 10.0 - k as f64;
                x + (1.0 - w) * fix_err[k] + w * fix_err[k + 1]
            })
            .collect();
        let mut accel: Vec<f64> = true_x.iter().map(|&x| wave(x)).collect();
        let mut rows: Vec<usize> = (1..=n).collect();
        let mut position_m = position_m;
        for v in [&mut time_s, &mut accel, &mut position_m] {
            v.drain(700..703);
        }
        rows.drain(700..703);
        let p = PassRecording {
            rows,
            time_s,
            accel_mps2: accel,
            position_m,
            ..pass_of(fs, 1.0, 0.0, 0.01, wave)
        };
        let r = resample_pass(&p, &g, &SETTINGS).unwrap();
        let d = &r.diagnostics;
        assert!((d.max_step_s - 0.004).abs() < 1e-9, "{}", d.max_step_s);
        assert!(d.position_fit_rms_m < 0.05, "{}", d.position_fit_rms_m);
        assert!(d.speed_max_mps > 32.0 && d.speed_min_mps < 33.0, "{d:?}");
        // The fit's position error (a few cm) shifts the wave by up to 2π·0.4·0.03 ≈ 0.08.
        let (j, err) = worst(&g, &r.signal, wave);
        assert!(err < 0.1, "grid sample {j}: |Δ| = {err}");
    }

    #[test]
    fn broken_rules_name_the_pass_column_and_row() {
        let g = grid();
        let flat = |_: f64| 0.0;
        let good = pass_of(1000.0, 33.0, -12.0, 1.4, flat);

        let mut p = good.clone();
        p.time_s[40] = p.time_s[39];
        let e = resample_pass(&p, &g, &SETTINGS).unwrap_err().to_string();
        assert!(
            e.starts_with("p.csv: column `time_s`, row 41: time must increase")
                && e.contains("row 40"),
            "{e}"
        );

        let mut p = good.clone();
        p.position_m[90] -= 0.5;
        let e = resample_pass(&p, &g, &SETTINGS).unwrap_err().to_string();
        assert!(
            e.starts_with("p.csv: column `x_m`, row 91: the position must never decrease"),
            "{e}"
        );

        let short = pass_of(1000.0, 33.0, -12.0, 1.0, flat);
        let e = resample_pass(&short, &g, &SETTINGS)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("does not cover the bridge")
                && e.contains("from -6.25 m to 26.416667 m")
                && e.contains("runs from -12 m to 20.967 m"),
            "{e}"
        );

        let slow = pass_of(50.0, 33.0, -12.0, 1.4, flat);
        let e = resample_pass(&slow, &g, &SETTINGS).unwrap_err().to_string();
        // k = 0.622064 / (10/24) = 1.493 cycles/m; 2 · 1.493 · 33 = 98.5 Hz.
        assert!(
            e.contains("sampled at 50 Hz") && e.contains("at least 98.534938 Hz"),
            "{e}"
        );

        let mut p = good.clone();
        for v in [&mut p.time_s, &mut p.accel_mps2, &mut p.position_m] {
            v.drain(500..520);
        }
        p.rows.drain(500..520);
        let e = resample_pass(&p, &g, &SETTINGS).unwrap_err().to_string();
        assert!(
            e.starts_with("p.csv: column `time_s`, row 521: the step from row 500")
                && e.contains("gap longer than the limit, 0.010149 s")
                && e.ends_with("got 0.021 s"),
            "{e}"
        );
        let loose = ResampleSettings {
            max_gap_s: Some(0.05),
            ..SETTINGS
        };
        assert!(resample_pass(&p, &g, &loose).is_ok());

        let mut p = good;
        p.time_s.truncate(3);
        let e = resample_pass(&p, &g, &SETTINGS).unwrap_err().to_string();
        assert_eq!(e, "p.csv: has 3 samples; a pass needs at least 4");
    }

    #[test]
    fn filter_and_interpolation_pieces_by_hand() {
        // The interpolator: exact at the samples, 3e-4 of a tone's amplitude from 4 samples per
        // period (the module docs' numbers).
        for spw in [4.0, 5.0, 8.0, 12.0, 20.0, 40.0] {
            let y: Vec<f64> = (0..200)
                .map(|i| (2.0 * PI * i as f64 / spw).sin())
                .collect();
            assert!((sinc_interpolate(&y, 77.0) - y[77]).abs() < 1e-12);
            let err = (0..500)
                .map(|j| {
                    let u = 50.0 + j as f64 * 0.1737;
                    (sinc_interpolate(&y, u) - (2.0 * PI * u / spw).sin()).abs()
                })
                .fold(0.0, f64::max);
            assert!(err < 3e-4, "{spw} samples per period: error {err:e}");
        }
        // Cut-off 0.2, transition 0.1 cycles/sample: M = ⌈5.5/0.1⌉ = 55 → 56, 57 taps; pass band
        // to 0.15, stop band from 0.25 (−74 dB Blackman; 2e-4 in amplitude).
        let h = blackman_lowpass(0.2, 0.1);
        assert_eq!(h.len(), 57);
        let mid = 28.0;
        let gain = |f: f64| -> f64 {
            h.iter()
                .enumerate()
                .map(|(k, hk)| hk * (2.0 * PI * f * (k as f64 - mid)).cos())
                .sum()
        };
        for f in [0.0, 0.05, 0.1, 0.15] {
            assert!(
                (gain(f) - 1.0).abs() < 2e-3,
                "pass band f = {f}: gain {}",
                gain(f)
            );
        }
        for f in [0.25, 0.3, 0.4, 0.5] {
            assert!(gain(f).abs() < 3e-4, "stop band f = {f}: gain {}", gain(f));
        }
        // Zero phase: a centred impulse comes back as the taps, centred; a constant stays.
        let mut x = vec![0.0; 101];
        x[50] = 1.0;
        let y = filter_zero_phase(&x, &h);
        assert!((y[50] - h[28]).abs() < 1e-15 && (y[40] - h[18]).abs() < 1e-15);
        let c = filter_zero_phase(&[2.0; 40], &h);
        assert!(c.iter().all(|v| (v - 2.0).abs() < 1e-12), "{c:?}");
        // The quadratic fit is exact on a quadratic and inverts it.
        let t: Vec<f64> = (0..50).map(|i| i as f64 * 0.02).collect();
        let x: Vec<f64> = t.iter().map(|t| -3.0 + 30.0 * t - 2.0 * t * t).collect();
        let q = Quadratic::fit(&t, &x);
        assert!(q.rms_m < 1e-12 && (q.speed(0.5) - 28.0).abs() < 1e-9);
        assert!((q.time_at(-3.0 + 30.0 * 0.7 - 2.0 * 0.49) - 0.7).abs() < 1e-12);
        // Regularising uniform samples is the identity; a missing sample is filled linearly.
        let tt = [0.0, 0.1, 0.2, 0.4, 0.5];
        let yy = [1.0, 2.0, 3.0, 7.0, 9.0];
        let u = regularise(&tt, &yy, 0.0, 0.1, 0.5);
        assert_eq!(u.len(), 6);
        assert!(
            (u[3] - 5.0).abs() < 1e-12 && (u[5] - 9.0).abs() < 1e-12,
            "{u:?}"
        );
    }
}
