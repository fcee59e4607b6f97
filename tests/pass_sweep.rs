//! Issue 12, item 6 (how many passes, `[passes]`): the sweep against independent references,
//! on a small study with absolute noise (the noise amplitude is ε itself, so the algebra is
//! exact):
//!
//! - the sweep's point (K_baseline = the study's, K_test = 1) is the study's own: its rows
//!   equal `detectability`'s and its d90 `summary`'s, bit for bit (the slots are nested);
//! - the null difference of point (K_b, K_t) is white Gaussian noise of variance
//!   ε²(1/K_b + 1/K_t), so the null DIs are the (1, 1) point's scaled by
//!   c = √((1/K_b + 1/K_t)/2) in distribution, and so is τ: τ(K_b, K_t)/τ(1, 1) = c up to
//!   the sampling error of two (1 − α) sample quantiles. That error is derived here: a
//!   sample quantile of N draws has standard deviation √(α(1 − α)/N)/f(τ), f the null
//!   density at τ, estimated from the same null sample as 0.02/(τ₀.₀₄ − τ₀.₀₆) (the ROC
//!   thresholds at false-alarm rates 0.04 and 0.06); relative to τ and for a ratio of two
//!   (independent is the worst case: nested points share slots and correlate positively)
//!   σ_rel = √2·√(α(1 − α)/N)·(τ₀.₀₄ − τ₀.₀₆)/(0.02·τ), and the test allows 6 σ_rel;
//! - POD(K_b, K_t) never exceeds the matched filter Q(Q⁻¹(α_r) − d) with
//!   d² = Σ s²/(ε²(1/K_b + 1/K_t)), s = y_h − y_d computed here from the clean signals over
//!   the samples the window's CWT coefficients read (`common::reach_of`), at
//!   the realised false-alarm rate α_r of the point (its healthy control's POD, at the
//!   Clopper–Pearson upper limit), the POD at its lower limit (99.9 %); the engine's
//!   `deflection` column is checked against this d;
//! - the sweep's rows are the same bits at any thread count and chunk size;
//! - more passes never hurt much: POD at K_test = 4 ≥ POD at K_test = 1 minus the binomial
//!   intervals.

use std::path::Path;

use driveby::detect::bound::{inverse_q_function, q_function};
use driveby::detect::stats::clopper_pearson;
use driveby::study::results::{PassSweepRow, StudyResults};
use driveby::study::run::{RunOptions, run_study};
use driveby::study::{Study, Sweep, from_toml_str};
use driveby::wavelet::{CwtPlan, Precision};

const CONFIDENCE: f64 = 0.999;

fn study(realisations: usize, null_pairs: usize) -> Study {
    let src = format!(
        r#"
name = "passes"
seed = 7
realisations = {realisations}
null_pairs = {null_pairs}
baseline_passes = 2
speeds_kmh = [120]

[damage]
levels = [0.0, 0.04, 0.12]
elements = [30, 31]

[noise]
levels = [0.004, 0.012]
reference = "absolute"

[wavelet]
scales = {{ start = 10, end = 50, step = 10 }}
backend = "cpu"

[scan]
enabled = false

[passes]
tested = [1, 2, 4]
baseline = [1, 2, 4]

[outputs]
signals = true
scalograms = []
plots = false
"#
    );
    from_toml_str(&src, Path::new("passes.toml")).unwrap_or_else(|e| panic!("{e}\n{src}"))
}

fn run_in_pool(s: &Study, threads: usize, chunk: usize) -> StudyResults {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(|| run_study(s, s.backend, &RunOptions { chunk }))
        .unwrap()
}

fn rows(r: &StudyResults, sweep: Sweep, k: usize) -> Vec<&PassSweepRow> {
    r.pass_sweep
        .iter()
        .filter(|p| p.sweep == sweep && p.passes == k)
        .collect()
}

#[test]
fn the_sweep_follows_the_algebra_of_averaged_passes() {
    let s = study(300, 1000);
    let r = run_in_pool(&s, 2, 64);
    let n_scen = r.scenarios.len();
    assert_eq!(r.pass_sweep.len(), 6 * n_scen);

    // The study's own point: the main rows, bit for bit.
    let own = rows(&r, Sweep::Tested, 1);
    let own_b = rows(&r, Sweep::Baseline, 2);
    for ((p, q), m) in own.iter().zip(&own_b).zip(&r.scenarios) {
        assert_eq!(p.scenario, m.scenario);
        assert_eq!((p.point.baseline, p.point.tested), (2, 1));
        for x in [p, q] {
            assert_eq!(x.threshold.to_bits(), m.threshold.to_bits());
            assert_eq!(x.detections, m.detections);
            assert_eq!(x.pod.to_bits(), m.pod.to_bits());
        }
    }
    for m in &r.summary {
        let p = r
            .pass_sweep_summary
            .iter()
            .find(|p| {
                p.sweep == Sweep::Tested
                    && p.passes == 1
                    && p.noise_index == m.noise_index
                    && p.location_index == m.location_index
            })
            .unwrap();
        assert_eq!(p.d90, m.d90);
        assert_eq!(p.d90_95, m.d90_95);
    }

    // Thresholds: τ(K_b, K_t)/τ(1, 1) = √((1/K_b + 1/K_t)/2) within 6 σ_rel (module docs).
    let alpha = s.false_alarm_rate;
    let n = s.null_pairs as f64;
    let base = |e: usize| {
        rows(&r, Sweep::Baseline, 1)
            .into_iter()
            .find(|p| r.scenarios[p.scenario].noise_index == e)
            .unwrap()
            .threshold
    };
    for (e, _) in s.noise_levels.iter().enumerate() {
        let control = r
            .scenarios
            .iter()
            .find(|m| m.noise_index == e && m.damage_level == 0.0)
            .unwrap();
        let roc = |f: f64| {
            r.roc
                .iter()
                .find(|p| {
                    p.scenario == control.scenario
                        && p.detector == "cwt"
                        && (p.false_alarm_rate - f).abs() < 1e-12
                })
                .unwrap()
                .threshold
        };
        let spread = roc(0.04) - roc(0.06);
        assert!(spread > 0.0, "{spread}");
        let sigma_rel =
            2f64.sqrt() * (alpha * (1.0 - alpha) / n).sqrt() * spread / (0.02 * control.threshold);
        assert!(
            sigma_rel < 0.02,
            "the null sample is too small: {sigma_rel}"
        );
        for sweep in Sweep::ALL {
            for &k in s.passes.as_ref().unwrap().counts(sweep) {
                let p = rows(&r, sweep, k)
                    .into_iter()
                    .find(|p| r.scenarios[p.scenario].noise_index == e)
                    .unwrap();
                let (kb, kt) = (p.point.baseline as f64, p.point.tested as f64);
                let expected = ((1.0 / kb + 1.0 / kt) / 2.0).sqrt();
                let ratio = p.threshold / base(e);
                assert!(
                    (ratio / expected - 1.0).abs() <= 6.0 * sigma_rel,
                    "noise {e}, {sweep:?} {k}: τ ratio {ratio}, expected {expected} ± {}",
                    6.0 * sigma_rel * expected
                );
            }
        }
    }

    // POD ≤ the matched filter at the realised false-alarm rate, d over the samples the
    // window's coefficients read.
    let healthy_signal = r.signals.iter().find(|c| c.damage_level == 0.0).unwrap();
    let plan = CwtPlan::try_new(
        &s.scales,
        healthy_signal.acc_mps2.len(),
        s.discretisation,
        Precision::F64,
    )
    .unwrap();
    let reach = crate::common::reach_of(&plan, healthy_signal.window.clone());
    let healthy = &healthy_signal.acc_mps2[reach.clone()];
    let mut checked = 0;
    for p in &r.pass_sweep {
        let sc = &r.scenarios[p.scenario];
        if sc.damage_level == 0.0 {
            continue;
        }
        let eps = sc.noise_level;
        let y_d = &r
            .signals
            .iter()
            .find(|c| c.damage_level == sc.damage_level)
            .unwrap()
            .acc_mps2[reach.clone()];
        let (kb, kt) = (p.point.baseline as f64, p.point.tested as f64);
        let s2: f64 = healthy.iter().zip(y_d).map(|(a, b)| (a - b).powi(2)).sum();
        let d = (s2 / (eps * eps * (1.0 / kb + 1.0 / kt))).sqrt();
        assert!(
            (p.deflection / d - 1.0).abs() < 1e-9,
            "deflection {} vs {d}",
            p.deflection
        );
        let control = r
            .pass_sweep
            .iter()
            .find(|q| {
                q.sweep == p.sweep
                    && q.passes == p.passes
                    && r.scenarios[q.scenario].noise_index == sc.noise_index
                    && r.scenarios[q.scenario].damage_level == 0.0
            })
            .unwrap();
        let (_, far_high) = clopper_pearson(
            control.detections as u64,
            control.realisations as u64,
            CONFIDENCE,
        );
        let (pod_low, _) = clopper_pearson(p.detections as u64, p.realisations as u64, CONFIDENCE);
        let bound = q_function(inverse_q_function(far_high.clamp(1e-12, 1.0 - 1e-12)) - d);
        assert!(
            pod_low <= bound,
            "{:?} {}: POD {} (lower {pod_low}) above the matched filter {bound} (d = {d})",
            p.sweep,
            p.passes,
            p.pod
        );
        checked += 1;
    }
    assert_eq!(checked, 6 * 2 * 2);

    // Averaging tested passes helps: POD(K_t = 4) ≥ POD(K_t = 1) up to the intervals.
    for (a, b) in rows(&r, Sweep::Tested, 1)
        .iter()
        .zip(rows(&r, Sweep::Tested, 4))
    {
        if r.scenarios[a.scenario].damage_level > 0.0 {
            let (_, hi4) = clopper_pearson(b.detections as u64, b.realisations as u64, CONFIDENCE);
            let (lo1, _) = clopper_pearson(a.detections as u64, a.realisations as u64, CONFIDENCE);
            assert!(hi4 >= lo1, "K_t = 4: {} < K_t = 1: {}", b.pod, a.pod);
        }
    }
}

/// The same bits at any thread count and chunk size.
#[test]
fn the_sweep_is_the_same_at_any_thread_count_and_chunk() {
    let s = study(90, 90);
    let a = run_in_pool(&s, 1, 64);
    let b = run_in_pool(&s, 2, 7);
    assert!(!a.pass_sweep.is_empty());
    assert_eq!(a.pass_sweep, b.pass_sweep);
    assert_eq!(a.pass_sweep_summary, b.pass_sweep_summary);
    let bits = |r: &StudyResults| -> Vec<u64> {
        r.pass_sweep
            .iter()
            .flat_map(|p| {
                [
                    p.threshold.to_bits(),
                    p.pod.to_bits(),
                    p.deflection.to_bits(),
                ]
            })
            .collect()
    };
    assert_eq!(bits(&a), bits(&b));
}
