//! The CPU CWT backends against independent references: the direct O(N·taps) sum and the
//! step-by-step PyWavelets algorithm written plainly here, golden vectors from PyWavelets
//! (tests/data/golden/README.md), and analytic properties of the Mexican hat.

use std::f64::consts::PI;

use driveby::wavelet::cpu::ForceMethod;
use driveby::wavelet::{CpuCwt, CwtBackend, CwtPlan, DirectCwt, Discretisation, Peak, Precision};

/// ψ(t) = C (1 − t²) e^(−t²/2), C = 2/(√3 π^¼), written out here (CWT_CONVENTIONS.md).
fn psi(t: f64) -> f64 {
    2.0 / (3f64.sqrt() * PI.powf(0.25)) * (1.0 - t * t) * (-t * t / 2.0).exp()
}

/// ‖a − b‖_F / ‖b‖_F.
fn rel_frobenius(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let num: f64 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
    let den: f64 = b.iter().map(|y| y * y).sum();
    (num / den).sqrt()
}

fn assert_close(what: &str, actual: &[f64], expected: &[f64], tol: f64) {
    let r = rel_frobenius(actual, expected);
    if r.is_nan() || r > tol {
        let (i, d) = actual
            .iter()
            .zip(expected)
            .map(|(x, y)| (x - y).abs())
            .enumerate()
            .fold((0, 0.0), |m, (i, d)| if d > m.1 { (i, d) } else { m });
        panic!(
            "{what}: relative Frobenius error {r:e} > tolerance {tol:e}; worst index {i}: \
             actual {}, expected {} (|diff| {d:e})",
            actual[i], expected[i]
        );
    }
}

/// The golden-vector signal (tests/data/golden/make_pywt_golden.py).
fn golden_signal(n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| {
            let t = i as f64;
            (2.0 * PI * t / 37.0).sin()
                + 0.5 * (2.0 * PI * t / 11.0).cos()
                + if (40..52).contains(&i) { 1.0 } else { 0.0 }
        })
        .collect()
}

/// The `sampled` CWT by its definition: W(a, n) = a^(−1/2) Σ_{|k| ≤ ⌈8a⌉} x[n + k] ψ(k/a).
fn sampled_by_definition(x: &[f64], a: f64) -> Vec<f64> {
    let k_max = (8.0 * a).ceil() as i64;
    (0..x.len() as i64)
        .map(|n| {
            let mut s = 0.0;
            for k in -k_max..=k_max {
                let i = n + k;
                if i >= 0 && (i as usize) < x.len() {
                    s += x[i as usize] * psi(k as f64 / a);
                }
            }
            s / a.sqrt()
        })
        .collect()
}

/// PyWavelets' `cwt(x, [a], 'mexh', precision=p)`, steps 1–7 of CWT_CONVENTIONS.md, with its
/// own linspace / cumsum / floor / convolve / diff / crop.
fn pywt_step_by_step(x: &[f64], a: f64, p: u32) -> Vec<f64> {
    // 1. grid (numpy linspace: i·step + start, last point set to stop)
    let m = 1usize << p;
    let lin_step = 16.0 / (m - 1) as f64;
    let grid: Vec<f64> = (0..m)
        .map(|i| {
            if i == m - 1 {
                8.0
            } else {
                i as f64 * lin_step - 8.0
            }
        })
        .collect();
    let d = grid[1] - grid[0];
    // 2. integrated wavelet, rectangle rule
    let mut int_psi = Vec::with_capacity(m);
    let mut acc = 0.0;
    for &g in &grid {
        acc += psi(g);
        int_psi.push(acc * d);
    }
    // 3. tap indices: arange(16a + 1) / (a·D), floored; drop j ≥ M
    let count = (a * (grid[m - 1] - grid[0]) + 1.0).ceil() as usize;
    let j: Vec<usize> = (0..count)
        .map(|k| (k as f64 / (a * d)).floor() as usize)
        .filter(|&j| j < m)
        .collect();
    // 4. filter, reversed
    let f: Vec<f64> = j.iter().rev().map(|&j| int_psi[j]).collect();
    let l = f.len();
    // 5. full linear convolution
    let n = x.len();
    let mut conv = vec![0.0; n + l - 1];
    for (i, &xi) in x.iter().enumerate() {
        for (k, &fk) in f.iter().enumerate() {
            conv[i + k] += xi * fk;
        }
    }
    // 6. −√a · diff
    let coef: Vec<f64> = conv.windows(2).map(|w| -a.sqrt() * (w[1] - w[0])).collect();
    // 7. centre crop
    let dd = (coef.len() - n) as f64 / 2.0;
    let lo = dd.floor() as usize;
    let hi = coef.len() - dd.ceil() as usize;
    coef[lo..hi].to_vec()
}

fn transform_all(backend: &dyn CwtBackend, plan: &CwtPlan, signals: &[f64]) -> Vec<f64> {
    let b = signals.len() / plan.len();
    let mut out = vec![f64::NAN; b * plan.scales().len() * plan.len()];
    backend
        .transform(plan, signals, 0..plan.len(), &mut out)
        .unwrap();
    out
}

#[test]
fn direct_sampled_matches_definition() {
    let x = golden_signal(300);
    let scales = [1.0, 2.5, 10.0, 33.3];
    let plan = CwtPlan::try_new(&scales, x.len(), Discretisation::Sampled, Precision::F64).unwrap();
    let got = transform_all(&DirectCwt, &plan, &x);
    for (s, &a) in scales.iter().enumerate() {
        let want = sampled_by_definition(&x, a);
        assert_close(
            &format!("scale {a}"),
            &got[s * 300..(s + 1) * 300],
            &want,
            1e-12,
        );
    }
}

#[test]
fn direct_pywt_matches_step_by_step() {
    let x = golden_signal(200);
    for p in [10, 12] {
        let scales = [1.0, 3.7, 10.0, 25.5, 50.0];
        let plan = CwtPlan::try_new(
            &scales,
            x.len(),
            Discretisation::Pywt { precision: p },
            Precision::F64,
        )
        .unwrap();
        let got = transform_all(&DirectCwt, &plan, &x);
        for (s, &a) in scales.iter().enumerate() {
            let want = pywt_step_by_step(&x, a, p);
            assert_close(
                &format!("p {p}, scale {a}"),
                &got[s * 200..(s + 1) * 200],
                &want,
                1e-12,
            );
        }
    }
}

#[test]
fn direct_pywt_matches_pywavelets_golden() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/golden/pywt_mexh.json"
    );
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let n = doc["len"].as_u64().unwrap() as usize;
    let x = golden_signal(n);
    let cases = doc["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 7);
    for case in cases {
        let p = case["precision"].as_u64().unwrap() as u32;
        let a = case["scale"].as_f64().unwrap();
        let want: Vec<f64> = case["coefficients"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let plan = CwtPlan::try_new(
            &[a],
            n,
            Discretisation::Pywt { precision: p },
            Precision::F64,
        )
        .unwrap();
        let got = transform_all(&DirectCwt, &plan, &x);
        assert_close(&format!("golden p {p}, scale {a}"), &got, &want, 1e-12);
    }
}

/// A seeded pseudo-random signal in [−1, 1) (SplitMix64, written out here).
fn random_signal(n: usize, seed: u64) -> Vec<f64> {
    let mut state = seed;
    (0..n)
        .map(|_| {
            state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^= z >> 31;
            (z >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        })
        .collect()
}

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
}

#[test]
fn cpu_sampled_f64_matches_direct_sum() {
    // Lengths with and without a fast FFT size, scales from tiny (direct path) to long
    // filters (FFT path), a batch of three signals.
    for &n in &[97usize, 1000, 4096] {
        let signals: Vec<f64> = (0..3).flat_map(|b| random_signal(n, 11 + b)).collect();
        let scales = [0.7, 1.0, 3.0, 10.0, 17.25, 50.0, 120.0];
        let plan = CwtPlan::try_new(&scales, n, Discretisation::Sampled, Precision::F64).unwrap();
        let got = transform_all(&CpuCwt::new(), &plan, &signals);
        for b in 0..3 {
            for (s, &a) in scales.iter().enumerate() {
                let want = sampled_by_definition(&signals[b * n..(b + 1) * n], a);
                let off = (b * scales.len() + s) * n;
                assert_close(
                    &format!("N {n}, signal {b}, scale {a}"),
                    &got[off..off + n],
                    &want,
                    1e-10,
                );
            }
        }
    }
}

#[test]
fn cpu_fft_path_matches_direct_path() {
    for disc in [
        Discretisation::Sampled,
        Discretisation::Pywt { precision: 10 },
    ] {
        for &n in &[64usize, 777, 2048] {
            let signals: Vec<f64> = (0..2).flat_map(|b| random_signal(n, 5 + b)).collect();
            let scales = [1.0, 2.5, 10.0, 25.5, 50.0, 80.0, 200.0];
            let plan = CwtPlan::try_new(&scales, n, disc, Precision::F64).unwrap();
            let cpu = CpuCwt::new();
            let mut fft = vec![f64::NAN; 2 * scales.len() * n];
            let mut direct = fft.clone();
            cpu.transform_with(&plan, ForceMethod::Fft, &signals, 0..n, &mut fft)
                .unwrap();
            cpu.transform_with(&plan, ForceMethod::Direct, &signals, 0..n, &mut direct)
                .unwrap();
            assert_close(&format!("{disc:?}, N {n}"), &fft, &direct, 1e-10);
        }
    }
}

#[test]
fn cpu_pywt_f64_matches_step_by_step_and_golden() {
    let x = golden_signal(500);
    for p in [10, 12] {
        let scales = [1.0, 3.7, 10.0, 25.5, 50.0, 100.0];
        let plan = CwtPlan::try_new(
            &scales,
            500,
            Discretisation::Pywt { precision: p },
            Precision::F64,
        )
        .unwrap();
        let got = transform_all(&CpuCwt::new(), &plan, &x);
        for (s, &a) in scales.iter().enumerate() {
            let want = pywt_step_by_step(&x, a, p);
            assert_close(
                &format!("p {p}, scale {a}"),
                &got[s * 500..(s + 1) * 500],
                &want,
                1e-12,
            );
        }
    }
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/golden/pywt_mexh.json"
    );
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let n = doc["len"].as_u64().unwrap() as usize;
    let x = golden_signal(n);
    for case in doc["cases"].as_array().unwrap() {
        let p = case["precision"].as_u64().unwrap() as u32;
        let a = case["scale"].as_f64().unwrap();
        let want: Vec<f64> = case["coefficients"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let plan = CwtPlan::try_new(
            &[a],
            n,
            Discretisation::Pywt { precision: p },
            Precision::F64,
        )
        .unwrap();
        let got = transform_all(&CpuCwt::new(), &plan, &x);
        assert_close(&format!("golden p {p}, scale {a}"), &got, &want, 1e-12);
    }
}

#[test]
fn cpu_f32_matches_f64() {
    for disc in [
        Discretisation::Sampled,
        Discretisation::Pywt { precision: 12 },
    ] {
        let n = 3000;
        let signals: Vec<f64> = (0..3).flat_map(|b| random_signal(n, 40 + b)).collect();
        let scales: Vec<f64> = (0..24)
            .map(|i| 1.0 + 199.0 * (i as f64 / 23.0).powi(2))
            .collect();
        let p64 = CwtPlan::try_new(&scales, n, disc, Precision::F64).unwrap();
        let p32 = CwtPlan::try_new(&scales, n, disc, Precision::F32).unwrap();
        let cpu = CpuCwt::new();
        let want = transform_all(&cpu, &p64, &signals);
        let got = transform_all(&cpu, &p32, &signals);
        // per signal and scale, so that no row hides behind a larger one
        for (i, (g, w)) in got.chunks(n).zip(want.chunks(n)).enumerate() {
            assert_close(
                &format!(
                    "{disc:?}, row {i} (signal {}, scale {})",
                    i / 24,
                    scales[i % 24]
                ),
                g,
                w,
                1e-5,
            );
        }
    }
}

#[test]
fn cpu_window_is_the_slice_of_the_whole_transform() {
    let n = 1500;
    let signals: Vec<f64> = (0..2).flat_map(|b| random_signal(n, 70 + b)).collect();
    let scales = [1.5, 12.0, 40.0];
    let plan = CwtPlan::try_new(&scales, n, Discretisation::Sampled, Precision::F64).unwrap();
    let whole = transform_all(&DirectCwt, &plan, &signals);
    let window = 300..1111;
    let w = window.len();
    let mut got = vec![f64::NAN; 2 * 3 * w];
    CpuCwt::new()
        .transform(&plan, &signals, window.clone(), &mut got)
        .unwrap();
    for r in 0..6 {
        let want = &whole[r * n + window.start..r * n + window.end];
        assert_close(&format!("row {r}"), &got[r * w..(r + 1) * w], want, 1e-10);
    }
}

#[test]
fn cpu_reads_only_the_reach_of_the_window() {
    // A window deep inside the signal: scale 20's filter spans ±160 samples (⌈8a⌉), so the
    // coefficients of 1000..1100 read samples 840..1260 and no other.
    let n = 3000;
    let scales = [2.0, 9.0, 20.0];
    let window = 1000..1100;
    let plan = CwtPlan::try_new(&scales, n, Discretisation::Sampled, Precision::F64).unwrap();
    assert_eq!(plan.reach(&window), 840..1260);
    let x = random_signal(n, 5);
    let mut y = x.clone();
    for (i, v) in y.iter_mut().enumerate() {
        if !(840..1260).contains(&i) {
            *v = 1e6 * (i as f64).sin();
        }
    }
    let cpu = CpuCwt::new();
    let w = window.len();
    let transform = |sig: &[f64]| {
        let mut out = vec![f64::NAN; scales.len() * w];
        cpu.transform(&plan, sig, window.clone(), &mut out).unwrap();
        out
    };
    let peaks = |sig: &[f64]| {
        let mut out = vec![
            Peak {
                value: f64::NAN,
                scale_index: 0,
                sample: 0
            };
            2
        ];
        cpu.peaks(&plan, sig, window.clone(), None, &[1.0, -2.0], &mut out)
            .unwrap();
        out
    };
    // Samples outside the reach change nothing, bit for bit ...
    assert_eq!(transform(&x), transform(&y));
    assert_eq!(peaks(&x), peaks(&y));
    // ... and the window is the whole signal's transform by the direct sum, whose argmax
    // (in samples of the whole signal) the fused peak reports.
    let plan_direct =
        CwtPlan::try_new(&scales, n, Discretisation::Sampled, Precision::F64).unwrap();
    let mut want = vec![0.0; scales.len() * w];
    DirectCwt
        .transform(&plan_direct, &x, window.clone(), &mut want)
        .unwrap();
    assert_close("window over the reach", &transform(&x), &want, 1e-12);
    let (p, q) = (
        peaks(&x)[0],
        reduce_plainly(&want, None, 1.0, scales.len(), w, window.start),
    );
    assert_eq!((p.scale_index, p.sample), (q.scale_index, q.sample));
    assert!(
        (p.value - q.value).abs() <= 1e-12 * q.value,
        "{p:?} vs {q:?}"
    );
    assert!(window.contains(&p.sample));
}

/// The peak of |reference + w·W| over a whole map, reduced plainly: first maximum in
/// (scale, sample) order.
fn reduce_plainly(
    map: &[f64],
    reference: Option<&[f64]>,
    weight: f64,
    s: usize,
    w: usize,
    start: usize,
) -> Peak {
    let mut best = Peak {
        value: -1.0,
        scale_index: 0,
        sample: 0,
    };
    for si in 0..s {
        for i in 0..w {
            let v = (reference.map_or(0.0, |r| r[si * w + i]) + weight * map[si * w + i]).abs();
            if v > best.value {
                best = Peak {
                    value: v,
                    scale_index: si,
                    sample: start + i,
                };
            }
        }
    }
    best
}

#[test]
fn fused_peaks_match_whole_map_then_reduce() {
    let n = 2000;
    let b = 5;
    let signals: Vec<f64> = (0..b)
        .flat_map(|i| random_signal(n, 90 + i as u64))
        .collect();
    let scales: Vec<f64> = (10..=50).step_by(4).map(|s| s as f64).collect();
    let s = scales.len();
    let window = 250..1750;
    let w = window.len();
    let reference: Vec<f64> = random_signal(s * w, 3).iter().map(|v| 5.0 * v).collect();
    let weights = [1.0, -0.5, 3.0];
    for prec in [Precision::F64, Precision::F32] {
        let plan = CwtPlan::try_new(&scales, n, Discretisation::Sampled, prec).unwrap();
        let backends: [&dyn CwtBackend; 2] = [&CpuCwt::new(), &DirectCwt];
        for backend in backends {
            let mut maps = vec![0.0; b * s * w];
            backend
                .transform(&plan, &signals, window.clone(), &mut maps)
                .unwrap();
            for reference in [None, Some(&reference[..])] {
                let mut peaks = vec![
                    Peak {
                        value: f64::NAN,
                        scale_index: 9,
                        sample: 9
                    };
                    b * 3
                ];
                backend
                    .peaks(
                        &plan,
                        &signals,
                        window.clone(),
                        reference,
                        &weights,
                        &mut peaks,
                    )
                    .unwrap();
                for bi in 0..b {
                    for (k, &wk) in weights.iter().enumerate() {
                        let want = reduce_plainly(
                            &maps[bi * s * w..(bi + 1) * s * w],
                            reference,
                            wk,
                            s,
                            w,
                            window.start,
                        );
                        assert_eq!(
                            peaks[bi * 3 + k],
                            want,
                            "{} {prec:?}, signal {bi}, weight {wk}, reference {}",
                            backend.name(),
                            reference.is_some()
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn peaks_ties_go_to_the_first_scale_and_sample() {
    // A zero signal: every |coefficient| is 0, the first element (scale 0, window start) wins.
    let n = 400;
    let plan = CwtPlan::try_new(&[5.0, 20.0], n, Discretisation::Sampled, Precision::F32).unwrap();
    let mut peaks = vec![
        Peak {
            value: f64::NAN,
            scale_index: 9,
            sample: 9
        };
        1
    ];
    CpuCwt::new()
        .peaks(&plan, &vec![0.0; n], 17..300, None, &[1.0], &mut peaks)
        .unwrap();
    assert_eq!(
        peaks[0],
        Peak {
            value: 0.0,
            scale_index: 0,
            sample: 17
        }
    );
}

#[test]
fn cpu_results_do_not_depend_on_thread_count() {
    let n = 2500;
    let b = 9;
    let signals: Vec<f64> = (0..b)
        .flat_map(|i| random_signal(n, 200 + i as u64))
        .collect();
    let scales: Vec<f64> = (0..30).map(|i| 2.0 + 3.0 * i as f64).collect();
    for prec in [Precision::F32, Precision::F64] {
        let plan =
            CwtPlan::try_new(&scales, n, Discretisation::Pywt { precision: 10 }, prec).unwrap();
        let run = |threads: usize| {
            pool(threads).install(|| {
                let cpu = CpuCwt::new();
                let map = transform_all(&cpu, &plan, &signals);
                let mut peaks = vec![
                    Peak {
                        value: 0.0,
                        scale_index: 0,
                        sample: 0
                    };
                    b
                ];
                cpu.peaks(&plan, &signals, 100..2400, None, &[1.0], &mut peaks)
                    .unwrap();
                (map, peaks)
            })
        };
        let (m1, p1) = run(1);
        let (m4, p4) = run(4);
        assert!(
            m1.iter().zip(&m4).all(|(a, b)| a.to_bits() == b.to_bits()),
            "{prec:?}: maps differ between 1 and 4 threads"
        );
        assert_eq!(p1, p4, "{prec:?}: peaks differ between 1 and 4 threads");
    }
}

#[test]
fn cpu_large_batch_streaming_writes_equal_per_signal_results() {
    // Outputs above 16 MiB take the non-temporal store path; an odd window length and an
    // odd start exercise its unaligned head and tail. Each signal alone (a small output)
    // takes the plain path, itself checked against the direct sum above.
    let n = 4096;
    let b = 13;
    let window = 3..4000;
    let w = window.len();
    let signals: Vec<f64> = (0..b)
        .flat_map(|i| random_signal(n, 300 + i as u64))
        .collect();
    let scales: Vec<f64> = [1.0, 2.0]
        .into_iter()
        .chain((10..=50).map(f64::from))
        .collect();
    let s = scales.len();
    assert!(b * s * w * 8 > 16 << 20);
    for prec in [Precision::F32, Precision::F64] {
        let plan = CwtPlan::try_new(&scales, n, Discretisation::Sampled, prec).unwrap();
        let cpu = CpuCwt::new();
        let mut all = vec![f64::NAN; b * s * w];
        cpu.transform(&plan, &signals, window.clone(), &mut all)
            .unwrap();
        let mut one = vec![f64::NAN; s * w];
        for i in 0..b {
            cpu.transform(
                &plan,
                &signals[i * n..(i + 1) * n],
                window.clone(),
                &mut one,
            )
            .unwrap();
            let got = &all[i * s * w..(i + 1) * s * w];
            if let Some(k) = (0..s * w).find(|&k| got[k].to_bits() != one[k].to_bits()) {
                panic!(
                    "{prec:?}: signal {i}, index {k}: batch {} vs alone {}",
                    got[k], one[k]
                );
            }
        }
    }
}

/// A pure sinusoid x[n] = cos(ω n), ω = 2π f Δ. For the `sampled` transform (a^(−1/2)
/// normalisation) the sum over k approximates a ∫ x(n + a u) ψ(u) du, so
/// W(a, n) = √a · ψ̂(aω) · cos(ω n) with ψ̂(ω) ∝ ω² e^(−ω²/2):
/// - |W|/√a (the L1-normalised transform, ∝ ψ̂(aω)) peaks at aω = √2, i.e. at the scale
///   √2/(2π f Δ) of the issue;
/// - |W| itself (∝ a^(5/2) e^(−a²ω²/2)) peaks at aω = √(5/2).
///
/// Both are checked on a grid of scales 30..70 step 0.25 (f = 5 Hz, Δ = 1 ms: 45.016 and
/// 50.329), the amplitude taken as max |W(a, n)| over the middle of the signal.
#[test]
fn sampled_sinusoid_peaks_at_the_predicted_scale() {
    let (f, dt, n) = (5.0, 1e-3, 4000);
    let omega = 2.0 * PI * f * dt;
    let x: Vec<f64> = (0..n).map(|i| (omega * i as f64).cos()).collect();
    let scales: Vec<f64> = (0..=160).map(|i| 30.0 + 0.25 * i as f64).collect();
    let plan = CwtPlan::try_new(&scales, n, Discretisation::Sampled, Precision::F64).unwrap();
    let window = 1000..3000;
    let w = window.len();
    let mut out = vec![0.0; scales.len() * w];
    CpuCwt::new()
        .transform(&plan, &x, window, &mut out)
        .unwrap();
    let amp: Vec<f64> = out
        .chunks(w)
        .map(|r| r.iter().fold(0.0f64, |m, v| m.max(v.abs())))
        .collect();
    let argmax = |v: &[f64]| (0..v.len()).fold(0, |b, i| if v[i] > v[b] { i } else { b });
    let nearest = |target: f64| {
        (0..scales.len()).fold(0, |b, i| {
            if (scales[i] - target).abs() < (scales[b] - target).abs() {
                i
            } else {
                b
            }
        })
    };
    let l1: Vec<f64> = amp.iter().zip(&scales).map(|(a, s)| a / s.sqrt()).collect();
    let want_l1 = nearest(2f64.sqrt() / omega);
    assert_eq!(
        argmax(&l1),
        want_l1,
        "|W|/√a peaks at scale {} (expected {}, √2/(2πfΔ) = {})",
        scales[argmax(&l1)],
        scales[want_l1],
        2f64.sqrt() / omega
    );
    let want_l2 = nearest(2.5f64.sqrt() / omega);
    assert_eq!(
        argmax(&amp),
        want_l2,
        "|W| peaks at scale {} (expected {}, √(5/2)/(2πfΔ) = {})",
        scales[argmax(&amp)],
        scales[want_l2],
        2.5f64.sqrt() / omega
    );
    // and the amplitude itself: √a · ψ̂(aω) with ψ̂(ω) = C √(2π) ω² e^(−ω²/2)
    let c = 2.0 / (3f64.sqrt() * PI.powf(0.25));
    for (i, &a) in scales.iter().enumerate().step_by(20) {
        let aw = a * omega;
        let want = a.sqrt() * c * (2.0 * PI).sqrt() * aw * aw * (-aw * aw / 2.0).exp();
        assert!(
            (amp[i] - want).abs() < 2e-4 * want,
            "scale {a}: amplitude {} vs {want}",
            amp[i]
        );
    }
}

/// The `sampled` transform of a Gaussian pulse x[n] = exp(−(n − n₀)²/(2σ²)). With
/// ψ(t) = −C d²/dt² e^(−t²/2), two integrations by parts and the convolution of two
/// Gaussians give, for b = n − n₀ and s² = σ² + a²,
///
///   W(a, n) = a^(−1/2) ∫ x(n + u) ψ(u/a) du = C √(2π) σ a^(5/2) s^(−3) (1 − b²/s²) e^(−b²/(2s²)).
///
/// The sum over integer k equals the integral to far below 1e-10 here (Poisson summation:
/// the aliases of the integrand are of order e^(−2π² min(σ, a)²)), and the support cut at
/// ±8a costs O(e^(−32)).
#[test]
fn sampled_gaussian_pulse_matches_closed_form() {
    let (n, n0, sigma) = (1024usize, 512.0, 6.0);
    let x: Vec<f64> = (0..n)
        .map(|i| (-((i as f64 - n0).powi(2)) / (2.0 * sigma * sigma)).exp())
        .collect();
    let scales = [2.0, 3.5, 8.0, 15.0, 31.7, 60.0];
    let plan = CwtPlan::try_new(&scales, n, Discretisation::Sampled, Precision::F64).unwrap();
    let got = transform_all(&CpuCwt::new(), &plan, &x);
    let c = 2.0 / (3f64.sqrt() * PI.powf(0.25));
    for (si, &a) in scales.iter().enumerate() {
        let s2 = sigma * sigma + a * a;
        let want: Vec<f64> = (0..n)
            .map(|i| {
                let b = i as f64 - n0;
                c * (2.0 * PI).sqrt()
                    * sigma
                    * a.powf(2.5)
                    * s2.powf(-1.5)
                    * (1.0 - b * b / s2)
                    * (-b * b / (2.0 * s2)).exp()
            })
            .collect();
        assert_close(
            &format!("scale {a}"),
            &got[si * n..(si + 1) * n],
            &want,
            1e-10,
        );
    }
}

/// `pywt` at integer scales is centred half a sample before n (CWT_CONVENTIONS.md): with
/// L = 16a + 1 taps the FIR centre is 8a + 1, so an impulse at n₀ gives
/// W[n₀] = √a (I[j(8a+1)] − I[j(8a)]) and W[n₀ + 1] = √a (I[j(8a)] − I[j(8a−1)]), equal
/// by the symmetry of ψ on the grid. (The rest of the response is not an exact mirror and
/// its peak need not be at n₀: the zero-order hold errs by up to 9 % of the peak, p = 10.)
#[test]
fn pywt_impulse_at_integer_scales_is_centred_between_two_samples() {
    let (n, n0) = (2001usize, 1000usize);
    let mut x = vec![0.0; n];
    x[n0] = 1.0;
    for p in [10, 12] {
        let scales = [10.0, 20.0, 37.0, 50.0];
        let plan = CwtPlan::try_new(
            &scales,
            n,
            Discretisation::Pywt { precision: p },
            Precision::F64,
        )
        .unwrap();
        let got = transform_all(&CpuCwt::new(), &plan, &x);
        for (si, &a) in scales.iter().enumerate() {
            let row = &got[si * n..(si + 1) * n];
            let (u, v) = (row[n0], row[n0 + 1]);
            assert!(
                (u - v).abs() <= 1e-12 * u.abs(),
                "p {p}, scale {a}: W[n0] = {u}, W[n0+1] = {v}"
            );
        }
    }
}
