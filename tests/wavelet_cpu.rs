//! The CPU CWT backends against independent references: the direct O(N·taps) sum and the
//! step-by-step PyWavelets algorithm written plainly here, golden vectors from PyWavelets
//! (tests/data/golden/README.md), and analytic properties of the Mexican hat.

use std::f64::consts::PI;

use driveby::wavelet::{CwtBackend, CwtPlan, DirectCwt, Discretisation, Precision};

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
    assert_eq!(cases.len(), 6);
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
