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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detect::indicator::peak_of_combination;
    use crate::detect::stats::clopper_pearson;
    use crate::noise::stream::{Purpose, unit_noise};
    use crate::wavelet::{CpuCwt, Discretisation, Precision};

    /// A small grid and plan: bridge 0–8 m at 0.1 m, margin 2 m, scales 4–12.
    fn setup() -> (PositionGrid, CwtPlan) {
        let grid = PositionGrid::try_new(0.0, 8.0, 2.0, 0.1).unwrap();
        let scales: Vec<f64> = (4..=12).map(f64::from).collect();
        let plan =
            CwtPlan::try_new(&scales, grid.len, Discretisation::Sampled, Precision::F64).unwrap();
        (grid, plan)
    }

    /// Pass `index` of a synthetic fleet: a common shape, a random amplitude and white noise;
    /// `bump` adds a local feature at 5 m (the "damage").
    fn pass(grid: &PositionGrid, seed: u64, index: u64, bump: f64) -> Vec<f64> {
        let noise = unit_noise(seed, Purpose::BaselineNoise, index, 0, grid.len + 1);
        let gain = 1.0 + 0.05 * noise[grid.len];
        (0..grid.len)
            .map(|j| {
                let x = grid.x_m(j);
                let shape = (0.7 * x).sin() + 0.3 * (1.9 * x).cos();
                let feature = bump * (-(x - 5.0).powi(2) / 0.1).exp();
                gain * shape + feature + 0.2 * noise[j]
            })
            .collect()
    }

    #[test]
    fn matches_a_direct_computation_and_localises_a_feature() {
        let (grid, plan) = setup();
        let k = 20;
        let baseline: Vec<f64> = (0..k).flat_map(|i| pass(&grid, 1, i, 0.0)).collect();
        let tests: Vec<f64> = [0.0, 3.0]
            .iter()
            .enumerate()
            .flat_map(|(i, &b)| pass(&grid, 2, i as u64, b))
            .collect();
        let cpu = CpuCwt::new();
        let r = score(
            &plan,
            &grid,
            &baseline,
            &tests,
            &cpu,
            0.05,
            NullRule::LeaveOneOut,
        )
        .unwrap();
        assert_eq!(r.null.len(), k as usize);
        // DI against an explicit difference map.
        for (t, sc) in r.tests.iter().enumerate() {
            let sig = &tests[t * grid.len..(t + 1) * grid.len];
            let map = difference_map(&plan, grid.window.clone(), &r.mean_map, &cpu, sig).unwrap();
            let max = map.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            assert!(
                (sc.di - max).abs() <= 1e-12 * max,
                "test {t}: {} vs {max}",
                sc.di
            );
            assert_eq!(sc.detected, sc.p_value <= 0.05, "test {t}: {sc:?}");
        }
        let damaged = r.tests[1];
        assert!(
            damaged.detected && damaged.p_value == 1.0 / 21.0,
            "{damaged:?}"
        );
        assert!(
            (damaged.x_hat_m - 5.0).abs() <= 0.2,
            "x̂ = {}",
            damaged.x_hat_m
        );
        assert!(r.threshold.is_finite() && r.threshold > 0.0);
    }

    #[test]
    fn too_few_baseline_passes_say_how_many_are_needed() {
        let (grid, plan) = setup();
        let baseline: Vec<f64> = (0..5).flat_map(|i| pass(&grid, 1, i, 0.0)).collect();
        let e = score(
            &plan,
            &grid,
            &baseline,
            &baseline[..grid.len],
            &CpuCwt::new(),
            0.05,
            NullRule::LeaveOneOut,
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.starts_with("5 baseline passes are too few for a false-alarm rate of 0.05")
                && e.contains("at least 19 healthy passes")
                && e.contains("at least 0.1667"),
            "{e}"
        );
        let e = check_baseline_size(1, 0.5).unwrap_err().to_string();
        assert!(
            e.starts_with("1 baseline pass is too few") && e.contains("from 2 of them"),
            "{e}"
        );
    }

    /// The realised false-alarm rate over many independent fleets: healthy tested passes
    /// exchangeable with the baseline are flagged at (about) α, never clearly more. Pooled over
    /// fleets the count is binomial with the mean rate; its 99.9 % interval must hold α's
    /// exact leave-one-out value (K + 1 − k)/(K + 1) when only leave-one-out indicators are used,
    /// and α itself as an upper bound with pairs.
    /// The measurement behind the null rule (`super::null` module docs): the realised rate
    /// over FLEETS (default 1500) fleets of K passes, leave-one-out and with pairs.
    #[test]
    #[ignore]
    fn far_experiment_behind_the_null_rule() {
        let (grid, plan) = setup();
        let cpu = CpuCwt::new();
        let fleets: u64 = std::env::var("FLEETS")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(1500);
        let (m, alpha) = (20u64, 0.05);
        for k in [20u64, 30, 40, 60, 100, 200] {
            for rule in [NullRule::LeaveOneOut, NullRule::WithPairs] {
                // Below PAIRS_MIN_BASELINE, pairs are measured through the null function
                // directly (score refuses them).
                if rule == NullRule::WithPairs && k == 20 {
                    continue;
                }
                let mut alarms = 0u64;
                for f in 0..fleets {
                    let seed = 100_000 + f;
                    let baseline: Vec<f64> =
                        (0..k).flat_map(|i| pass(&grid, seed, i, 0.0)).collect();
                    let tests: Vec<f64> =
                        (k..k + m).flat_map(|i| pass(&grid, seed, i, 0.0)).collect();
                    alarms += alarms_unchecked(&plan, &grid, &baseline, &tests, &cpu, alpha, rule);
                }
                let trials = fleets * m;
                let (lo, hi) = clopper_pearson(alarms, trials, 0.95);
                let kk = ((1.0 - alpha) * (k as f64 + 1.0)).ceil();
                let exact = (k as f64 + 1.0 - kk) / (k as f64 + 1.0);
                eprintln!(
                    "K = {k}, {}: {:.4} ∈ [{lo:.4}, {hi:.4}]; conformal {exact:.4}",
                    rule.name(),
                    alarms as f64 / trials as f64
                );
            }
        }
    }

    /// False alarms among `tests`, with pairs allowed at any K (for the experiment only).
    fn alarms_unchecked(
        plan: &CwtPlan,
        grid: &PositionGrid,
        baseline: &[f64],
        tests: &[f64],
        cpu: &CpuCwt,
        alpha: f64,
        rule: NullRule,
    ) -> u64 {
        let w = grid.window.clone();
        let (s, n) = (plan.scales().len(), grid.len);
        let k = baseline.len() / n;
        let mut maps = vec![0.0; k * s * w.len()];
        cpu.transform(plan, baseline, w.clone(), &mut maps).unwrap();
        let mut mean = vec![0.0; s * w.len()];
        for map in maps.chunks_exact(mean.len()) {
            mean.iter_mut()
                .zip(map)
                .for_each(|(m, v)| *m += v / k as f64);
        }
        let mut null: Vec<f64> = null_indicators(&mean, &maps, s, w.len(), NullRule::LeaveOneOut)
            .iter()
            .map(|x| x.di)
            .collect();
        if rule == NullRule::WithPairs {
            // Every ordered pair, as WithPairs does up to PAIRS_MAX.
            let kf = k as f64;
            let scale = kf / (kf - 2.0) * ((kf + 1.0) * (kf - 2.0) / (kf * (kf - 1.0))).sqrt();
            let len = mean.len();
            for i in 0..k {
                for j in (0..k).filter(|&j| j != i) {
                    let terms = [
                        (-(kf - 1.0) / kf, &maps[i * len..(i + 1) * len]),
                        (-1.0 / kf, &maps[j * len..(j + 1) * len]),
                    ];
                    null.push(scale * peak_of_combination(Some(&mean), &terms, s, w.len()).value);
                }
            }
        }
        let tau = threshold(&null, alpha);
        let mut peaks = vec![
            Peak {
                value: 0.0,
                scale_index: 0,
                sample: 0
            };
            tests.len() / n
        ];
        cpu.peaks(plan, tests, w, Some(&mean), &[-1.0], &mut peaks)
            .unwrap();
        peaks.iter().filter(|p| is_detected(p.value, tau)).count() as u64
    }

    #[test]
    fn realised_false_alarm_rate_over_many_fleets() {
        let (grid, plan) = setup();
        let cpu = CpuCwt::new();
        let (fleets, m) = (300u64, 20u64);
        for (k, rule) in [
            (25u64, NullRule::LeaveOneOut),
            (40, NullRule::LeaveOneOut),
            (100, NullRule::WithPairs),
        ] {
            let alpha = 0.05;
            let mut alarms = 0u64;
            for f in 0..fleets {
                let seed = 100 + f;
                let baseline: Vec<f64> = (0..k).flat_map(|i| pass(&grid, seed, i, 0.0)).collect();
                let tests: Vec<f64> = (k..k + m).flat_map(|i| pass(&grid, seed, i, 0.0)).collect();
                let r = score(&plan, &grid, &baseline, &tests, &cpu, alpha, rule).unwrap();
                alarms += r.tests.iter().filter(|t| t.detected).count() as u64;
            }
            let trials = fleets * m;
            let (lo, hi) = clopper_pearson(alarms, trials, 0.999);
            let rate = alarms as f64 / trials as f64;
            let kk = ((1.0 - alpha) * (k as f64 + 1.0)).ceil();
            let exact = (k as f64 + 1.0 - kk) / (k as f64 + 1.0);
            eprintln!(
                "K = {k}, {rule:?}: {alarms}/{trials} = {rate:.4} ∈ [{lo:.4}, {hi:.4}]; LOO exact {exact:.4}"
            );
            assert!(
                lo <= alpha,
                "K = {k}, {rule:?}: rate {rate} [{lo}, {hi}] above α = {alpha}"
            );
            if rule == NullRule::LeaveOneOut {
                assert!(
                    lo <= exact && exact <= hi,
                    "K = {k}: {rate} [{lo}, {hi}] vs {exact}"
                );
            }
        }
    }
}
