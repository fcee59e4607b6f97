//! The scoring of `driveby detect` (`driveby::recording::score`) on synthetic fleets on a
//! small grid: the indicator against an explicit difference map, the baseline-size rule, and
//! the realised false-alarm rate over many independent fleets (the measurement behind the
//! null rule of `driveby::recording::null`).

use driveby::detect::indicator::peak_of_combination;
use driveby::detect::stats::{clopper_pearson, is_detected, threshold};
use driveby::noise::stream::{Purpose, unit_noise};
use driveby::recording::null::{PAIRS_MIN_BASELINE, null_indicators};
use driveby::recording::score::{check_baseline_size, difference_map, score};
use driveby::recording::{NullRule, PositionGrid};
use driveby::wavelet::{CpuCwt, CwtBackend, CwtPlan, Discretisation, Peak, Precision};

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

/// The measurement behind the null rule (`driveby::recording::null` module docs): the realised rate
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
                let baseline: Vec<f64> = (0..k).flat_map(|i| pass(&grid, seed, i, 0.0)).collect();
                let tests: Vec<f64> = (k..k + m).flat_map(|i| pass(&grid, seed, i, 0.0)).collect();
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
    // From PAIRS_MIN_BASELINE passes the library's rule; below it (where score refuses
    // pairs) every ordered pair, as the rule takes them up to PAIRS_MAX.
    let library = if k >= PAIRS_MIN_BASELINE {
        rule
    } else {
        NullRule::LeaveOneOut
    };
    let mut null: Vec<f64> = null_indicators(&mean, &maps, s, w.len(), library)
        .iter()
        .map(|x| x.di)
        .collect();
    if rule == NullRule::WithPairs && k < PAIRS_MIN_BASELINE {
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

/// The realised false-alarm rate over many independent fleets: healthy tested passes
/// exchangeable with the baseline are flagged at (about) α, never clearly more. Pooled over
/// fleets the count is binomial with the mean rate; its 99.9 % interval must hold α's
/// exact leave-one-out value (K + 1 − k)/(K + 1) when only leave-one-out indicators are used,
/// and α itself as an upper bound with pairs.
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
