//! Issue 12, item 3: invariants that test the Monte Carlo engine against the optimal-detector
//! bounds, on random scenarios (random speed, damage zone and levels, noise reference and
//! level, baseline passes, seeded):
//!
//! - **lower**: with the CWT rule's own threshold τ, POD_MC ≥ P(|R* + G*| > τ), R* the clean
//!   difference map at its argmax (s*, t*) and G* the noise coefficient there, Gaussian with
//!   variance ε²(a_h²/K + a_d²)·Σⱼ ψ_{s*}[j]² over the taps that fall inside the record — a
//!   pathwise bound, since DI = max |R + G| ≥ |R* + G*|;
//! - **upper**: POD_MC ≤ POD_opt at the realised false-alarm rate (the healthy control's,
//!   at its Clopper–Pearson upper limit), POD_opt the matched filter Q(Q⁻¹(α) − d) for
//!   absolute noise and the exact Neyman–Pearson power for `std` noise, whose scale
//!   depends on the damaged signal; POD_scan ≤ POD_opt likewise.
//!
//! Each comparison allows the binomial interval at 99.9 % (Clopper–Pearson), so a true
//! violation is reported and chance is not. The oracles are computed here from the clean
//! signals the run returns (d from s = y_h − y_d over the samples the window's coefficients
//! read, `common::reach_of`, and σ directly; the coefficient variance from the wavelet
//! filters), not from the engine's bound columns, which are checked against them.

use std::path::Path;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use driveby::detect::bound::{neyman_pearson, pod_known_draws, pod_matched_filter, q_function};
use driveby::detect::stats::clopper_pearson;
use driveby::noise::{NoiseAmplitude, NoiseReference};
use driveby::study::results::{ScenarioRow, StudyResults};
use driveby::study::run::{RunOptions, run_study};
use driveby::study::{Study, from_toml_str};
use driveby::wavelet::{CwtPlan, Precision};

const CONFIDENCE: f64 = 0.999;

struct Draw {
    speed_kmh: f64,
    first: usize,
    levels: [f64; 2],
    reference: &'static str,
    noise: [f64; 2],
    k: usize,
}

fn draw(rng: &mut ChaCha8Rng, reference: &'static str) -> Draw {
    let mut levels = [rng.random_range(0.01..0.06), rng.random_range(0.06..0.15)];
    levels.sort_by(f64::total_cmp);
    // Noise levels where the CWT rule's POD is neither 0 nor 1 for these levels (std:
    // fractions of the signal's σ; absolute: m/s²).
    let noise = match reference {
        "absolute" => [rng.random_range(0.004..0.01), rng.random_range(0.01..0.03)],
        _ => [rng.random_range(0.03..0.08), rng.random_range(0.08..0.2)],
    };
    Draw {
        speed_kmh: rng.random_range(90.0..150.0_f64).round(),
        first: rng.random_range(8..60),
        levels,
        reference,
        noise,
        k: rng.random_range(1..=3),
    }
}

/// `bank`: the `[scan]` lines after `locations` (a grid, or the linear bank).
fn study_of(d: &Draw, seed: u64, bank: &str) -> Study {
    let src = format!(
        r#"
name = "bounds"
seed = {seed}
realisations = 300
null_pairs = 300
baseline_passes = {k}
speeds_kmh = [{v}]

[damage]
levels = [0.0, {l0}, {l1}]
elements = [{e0}, {e1}]

[noise]
levels = [{n0}, {n1}]
reference = "{reference}"

[wavelet]
scales = {{ start = 10, end = 50, step = 5 }}
backend = "cpu"

[scan]
locations = 6
{bank}

[outputs]
signals = true
scalograms = []
plots = false
"#,
        k = d.k,
        v = d.speed_kmh,
        l0 = d.levels[0],
        l1 = d.levels[1],
        e0 = d.first,
        e1 = d.first + 1,
        n0 = d.noise[0],
        n1 = d.noise[1],
        reference = d.reference,
    );
    from_toml_str(&src, Path::new("bounds.toml")).unwrap_or_else(|e| panic!("{e}\n{src}"))
}

/// The clean signal of the healthy pass and of the pass with damage `level`.
fn signals(results: &StudyResults, level: f64) -> &[f64] {
    &results
        .signals
        .iter()
        .find(|s| s.damage_level == level)
        .expect("a clean signal per level")
        .acc_mps2
}

/// The Clopper–Pearson interval of a row's POD at [`CONFIDENCE`].
fn interval(detections: usize, trials: usize) -> (f64, f64) {
    clopper_pearson(detections as u64, trials as u64, CONFIDENCE)
}

fn check_study(study: &Study, reference: NoiseReference, failures: &mut Vec<String>) -> usize {
    let results = run_study(study, study.backend, &RunOptions::default()).unwrap();
    let y_h = signals(&results, 0.0);
    let n = y_h.len();
    let x = &results.signals[0].bogie_x_m;
    let plan = CwtPlan::try_new(&study.scales, n, study.discretisation, Precision::F64).unwrap();
    let k = study.baseline_passes as f64;
    let alpha = study.false_alarm_rate;
    let control = |eps: f64| -> &ScenarioRow {
        results
            .scenarios
            .iter()
            .find(|r| r.damage_level == 0.0 && r.noise_level == eps)
            .unwrap()
    };
    // The bounds are over the samples the window's coefficients read.
    let reach = crate::common::reach_of(&plan, results.signals[0].window.clone());
    let mut checked = 0;
    for r in results.scenarios.iter().filter(|r| r.damage_level > 0.0) {
        let eps = r.noise_level;
        let y_d = signals(&results, r.damage_level);
        let s: Vec<f64> = y_h[reach.clone()]
            .iter()
            .zip(&y_d[reach.clone()])
            .map(|(a, b)| a - b)
            .collect();
        let amp = |y: &[f64]| match NoiseAmplitude::of(reference, y, 0..n) {
            NoiseAmplitude::PerSignal(a) => a,
            NoiseAmplitude::Pointwise(_) => unreachable!("per-signal references only"),
        };
        let (a_h, a_d) = (eps * amp(y_h), eps * amp(y_d));
        let sigma0 = (a_h * a_h / k + a_h * a_h).sqrt();
        let sigma1 = (a_h * a_h / k + a_d * a_d).sqrt();
        let d = s.iter().map(|v| v * v).sum::<f64>().sqrt() / sigma0;
        let b = r.bounds.as_ref().expect("plain studies carry bounds");
        let at = format!(
            "{} km/h, elements {:?}, damage {}, noise {} ({reference:?}, K = {k})",
            r.speed_mps * 3.6,
            r.damage_elements,
            r.damage_level,
            eps
        );
        if ((b.deflection - d) / d).abs() > 1e-9 {
            failures.push(format!("{at}: deflection {} vs {d}", b.deflection));
        }
        if (b.pod_matched_filter - pod_matched_filter(alpha, d)).abs() > 1e-12 {
            failures.push(format!("{at}: pod_matched_filter {}", b.pod_matched_filter));
        }
        // The realised false-alarm rate, at its upper limit, and the bound there.
        let c = control(eps);
        let far_hi = interval(c.detections, c.realisations).1.min(1.0 - 1e-12);
        let opt = match reference {
            NoiseReference::Absolute => pod_matched_filter(far_hi, d),
            _ => {
                neyman_pearson(far_hi, &s, &[sigma0], &[sigma1])
                    .unwrap()
                    .pod
            }
        };
        let (lo, hi) = interval(r.detections, r.realisations);
        if lo > opt {
            failures.push(format!(
                "{at}: POD_MC {} (CI low {lo}) > POD_opt {opt} at FAR {far_hi}",
                r.pod
            ));
        }
        let scan = b.scan.as_ref().expect("the study has a scan");
        let (scan_lo, _) = interval(scan.detections, r.realisations);
        if scan_lo > opt {
            failures.push(format!(
                "{at}: POD_scan {} (CI low {scan_lo}) > POD_opt {opt}",
                scan.pod
            ));
        }
        // The single-coefficient lower bound at the clean argmax.
        let si = study
            .scales
            .iter()
            .position(|&a| a == r.noise_free_scale)
            .expect("the argmax scale is a study scale");
        let t = x
            .iter()
            .position(|&v| v == r.noise_free_x_m)
            .expect("the argmax sample");
        let fir = &plan.filters()[si];
        let taps2: f64 = fir
            .taps
            .iter()
            .enumerate()
            .filter(|&(j, _)| {
                let i = t as i64 + j as i64 - fir.centre as i64;
                i >= 0 && (i as usize) < n
            })
            .map(|(_, w)| w * w)
            .sum();
        let g = (sigma1 * sigma1 * taps2).sqrt();
        let rstar = r.di_noise_free;
        let lower = q_function((r.threshold - rstar) / g) + q_function((r.threshold + rstar) / g);
        if hi < lower {
            failures.push(format!(
                "{at}: POD_MC {} (CI high {hi}) < single-coefficient bound {lower}",
                r.pod
            ));
        }
        eprintln!(
            "{at}: single-coefficient {lower:.3} ≤ POD_MC {:.3}, POD_scan {:.3} ≤ POD_opt {opt:.3}",
            r.pod, scan.pod
        );
        checked += 1;
    }
    checked
}

#[test]
fn pod_lies_between_the_single_coefficient_bound_and_the_optimal_detector() {
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let mut failures = Vec::new();
    let mut checked = 0;
    for (i, reference) in ["absolute", "std", "absolute", "std"]
        .into_iter()
        .enumerate()
    {
        let d = draw(&mut rng, reference);
        // The grid bank and the linear bank, in turn.
        let bank = ["levels = 2", "templates = \"linear\""][i % 2];
        let study = study_of(&d, 100 + i as u64, bank);
        checked += check_study(&study, study.noise_reference, &mut failures);
    }
    assert_eq!(checked, 16);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// A variability study (the site's rail profile drawn per realisation, absolute noise, time
/// domain so Δ's noise is white; then the train's speed drawn per pass, in the position
/// domain, so every pass is resampled onto the grid and Δ's noise is correlated between grid
/// points, `study::run::axis_noise`): the CWT rule's and the scan's POD stay
/// below the bound of the detector that knows every pass's draws at the realised
/// false-alarm rate (the control's Clopper–Pearson upper limit), up to the binomial
/// interval; the bound is recomputed here from the realisations' own d_r
/// (`realisations.parquet`'s `deflection`) with `pod_known_draws`, whose λ allocation its unit
/// tests check against brute force (and the resampled d_r against a dense covariance, the
/// unit tests of `axis_noise`).
#[test]
fn variability_pod_stays_below_the_known_draws_bound() {
    let src = r#"
name = "varbounds"
seed = 31
realisations = 150
null_pairs = 150

[damage]
levels = [0.0, 0.05, 0.12]
elements = [30, 31]

[noise]
levels = [0.006, 0.02]
reference = "absolute"

[wavelet]
scales = { start = 10, end = 50, step = 10 }
backend = "cpu"

[scan]
locations = 6
levels = 2

[variability]
baseline_passes = 2
speed_kmh = 120

[variability.track_profile]
spectrum = "fra:5"
wavelength_band_m = [1, 100]

[outputs]
realisations = true
signals = false
scalograms = []
plots = false
"#;
    let resampled = src
        .replace(
            "realisations = 150\nnull_pairs = 150",
            "realisations = 100\nnull_pairs = 100",
        )
        .replace(
            "speed_kmh = 120\n",
            "speed_kmh = { mean = 120, std = 3 }\n[analysis]\ndomain = \"position\"\n",
        )
        .replace(
            "[variability.track_profile]\nspectrum = \"fra:5\"\nwavelength_band_m = [1, 100]\n",
            "",
        );
    assert!(resampled.contains("domain") && !resampled.contains("fra:5"));
    check_known_draws_bound(src);
    check_known_draws_bound(&resampled);
}

/// The checks of [`variability_pod_stays_below_the_known_draws_bound`] on the study `src`.
fn check_known_draws_bound(src: &str) {
    let study = from_toml_str(src, Path::new("varbounds.toml")).unwrap();
    let results = run_study(&study, study.backend, &RunOptions::default()).unwrap();
    let alpha = study.false_alarm_rate;
    let mut failures = Vec::new();
    let mut checked = 0;
    for r in results.scenarios.iter().filter(|r| r.damage_level > 0.0) {
        let d: Vec<f64> = results
            .realisations
            .iter()
            .filter(|x| x.scenario == r.scenario)
            .map(|x| x.deflection.expect("every realisation has d_r"))
            .collect();
        assert_eq!(d.len(), r.realisations);
        let b = r.bounds.as_ref().expect("variability studies carry bounds");
        let at = format!("damage {}, noise {}", r.damage_level, r.noise_level);
        let rms = (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt();
        if ((b.deflection - rms) / rms).abs() > 1e-12 {
            failures.push(format!(
                "{at}: deflection {} vs rms d_r {rms}",
                b.deflection
            ));
        }
        let pod = pod_known_draws(alpha, &d);
        if (b.pod_matched_filter - pod).abs() > 1e-12 || b.pod_neyman_pearson != Some(pod) {
            failures.push(format!("{at}: bound {:?} vs {pod}", b));
        }
        let control = results
            .scenarios
            .iter()
            .find(|c| c.damage_level == 0.0 && c.noise_level == r.noise_level)
            .unwrap();
        let far_hi = interval(control.detections, control.realisations)
            .1
            .min(1.0 - 1e-12);
        let opt = pod_known_draws(far_hi, &d);
        let (lo, _) = interval(r.detections, r.realisations);
        let scan = b.scan.as_ref().expect("the study scans");
        let (scan_lo, _) = interval(scan.detections, r.realisations);
        if lo > opt || scan_lo > opt {
            failures.push(format!(
                "{at}: POD_MC {} (CI low {lo}), POD_scan {} (CI low {scan_lo}) > POD_opt {opt}",
                r.pod, scan.pod
            ));
        }
        eprintln!(
            "{at}: POD_MC {:.3}, POD_scan {:.3} ≤ POD_opt {opt:.3} (d_r {:.2} … {:.2})",
            r.pod,
            scan.pod,
            d.iter().copied().fold(f64::INFINITY, f64::min),
            d.iter().copied().fold(0.0, f64::max)
        );
        checked += 1;
    }
    assert_eq!(checked, 4);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    // The ROC of every detector, the clairvoyant's included, is in roc.parquet's rows.
    for det in ["cwt", "scan", "matched_filter"] {
        assert!(results.roc.iter().any(|x| x.detector == det), "{det}");
    }
}
