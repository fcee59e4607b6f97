//! The fused combination reduction (`CwtBackend::combination_peaks`, `wavelet::combine`)
//! against a plainly written oracle: every map transformed by the f64 direct sum
//! (`DirectCwt`), then every element of every combination visited here in (scale, sample)
//! order. One suite stamped out per backend: the CPU in f64 and f32 and, when an adapter
//! exists (lavapipe in CI), the GPU, each also against its own transform-then-reduce
//! (`combine::transform_then_reduce`, maps read back), which must agree to rounding.
//!
//! Batches of 1, 3 and 65 realisations (65 does not divide any workgroup size, 64 does),
//! M = 1, 2 and 3 signals per realisation, windows that start at sample 0, end at the last
//! sample, hold a handful of samples or sit deep inside a long signal, rows with and without a reference, zero weights
//! (all-zero maps: the first element wins) and exact ties in the reference.

use std::ops::Range;
use std::sync::Arc;

use driveby::wavelet::combine::transform_then_reduce;
use driveby::wavelet::{
    Combinations, CpuCwt, CwtBackend, CwtPlan, DirectCwt, Discretisation, Peak, Precision,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A backend and the precision its plans use.
type Make = fn() -> Option<(&'static dyn CwtBackend, Precision)>;

fn cpu64() -> Option<(&'static dyn CwtBackend, Precision)> {
    static CPU: std::sync::OnceLock<CpuCwt> = std::sync::OnceLock::new();
    Some((CPU.get_or_init(CpuCwt::new), Precision::F64))
}

fn cpu32() -> Option<(&'static dyn CwtBackend, Precision)> {
    cpu64().map(|(b, _)| (b, Precision::F32))
}

#[cfg(feature = "gpu")]
fn gpu() -> Option<(&'static dyn CwtBackend, Precision)> {
    static GPU: std::sync::OnceLock<Option<driveby::gpu::GpuCwt>> = std::sync::OnceLock::new();
    gpu_with(&GPU, driveby::gpu::DeviceTransform::Auto)
}

#[cfg(feature = "gpu")]
static GPU_FFT: std::sync::OnceLock<Option<driveby::gpu::GpuCwt>> = std::sync::OnceLock::new();

/// The GPU with its maps always formed by the FFT transform (`shaders/cwt_fft.wgsl`).
#[cfg(feature = "gpu")]
fn gpu_fft() -> Option<(&'static dyn CwtBackend, Precision)> {
    gpu_with(&GPU_FFT, driveby::gpu::DeviceTransform::Fft)
}

/// The GPU with its maps always formed by the direct kernel.
#[cfg(feature = "gpu")]
fn gpu_direct() -> Option<(&'static dyn CwtBackend, Precision)> {
    static GPU: std::sync::OnceLock<Option<driveby::gpu::GpuCwt>> = std::sync::OnceLock::new();
    gpu_with(&GPU, driveby::gpu::DeviceTransform::Direct)
}

#[cfg(feature = "gpu")]
fn gpu_with(
    cell: &'static std::sync::OnceLock<Option<driveby::gpu::GpuCwt>>,
    transform: driveby::gpu::DeviceTransform,
) -> Option<(&'static dyn CwtBackend, Precision)> {
    use driveby::gpu::{AdapterPolicy, GpuContext, GpuCwt, GpuCwtOptions};
    cell.get_or_init(|| {
        let options = GpuCwtOptions {
            poison_outputs: true,
            transform,
            ..GpuCwtOptions::default()
        };
        match GpuContext::new(AdapterPolicy::Any) {
            Ok(ctx) => Some(GpuCwt::with_options(ctx, options).expect("GPU pipelines")),
            Err(e) if std::env::var("DRIVEBY_REQUIRE_GPU").as_deref() == Ok("1") => {
                panic!("DRIVEBY_REQUIRE_GPU=1 but no GPU adapter: {e}")
            }
            Err(e) => {
                eprintln!("skipping GPU test (no adapter): {e}");
                None
            }
        }
    })
    .as_ref()
    .map(|g| (g as &dyn CwtBackend, Precision::F32))
}

fn uniform(n: usize, seed: u64, scale: f64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| scale * rng.random_range(-1.0..1.0))
        .collect()
}

/// The oracle: `(value, flat index)` of max |R + Σ w_m·maps_m| over `l` elements, first in
/// row-major order, summed left to right in f64.
fn plain_peak(reference: Option<&[f64]>, weights: &[f64], maps: &[f64], l: usize) -> (f64, usize) {
    let mut best = (f64::NEG_INFINITY, 0);
    for i in 0..l {
        let mut v = reference.map_or(0.0, |r| r[i]);
        for (m, w) in weights.iter().enumerate() {
            v += w * maps[m * l + i];
        }
        if v.abs() > best.0 {
            best = (v.abs(), i);
        }
    }
    best
}

/// One test batch: B realisations × M signals of N samples, a window, references, rows.
struct Case {
    b: usize,
    m: usize,
    n: usize,
    window: Range<usize>,
    seed: u64,
}

const SCALES: &[f64] = &[2.0, 7.5, 12.0, 12.0, 31.0];

fn cases() -> Vec<Case> {
    let c = |b, m, n, window, seed| Case {
        b,
        m,
        n,
        window,
        seed,
    };
    vec![
        c(3, 2, 600, 0..600, 1),    // the whole signal, both edges
        c(65, 2, 300, 290..300, 2), // 65 realisations, a 10-sample window at the end
        c(1, 1, 257, 0..7, 3),      // one realisation, 7 samples at the start
        c(4, 3, 500, 123..456, 4),  // M = 3 (a fleet baseline)
        // A short window deep inside a long signal: its reach (CwtPlan::reach) is cut at
        // both ends, so the CPU transforms 556 of 2000 samples; the oracle, all 2000.
        c(5, 2, 2000, 900..960, 5),
    ]
}

/// The table of `case`: 3 references (the third with an exact tie of its maximum), rows
/// with each reference and none, weights of both signs, a zero row.
fn table(case: &Case, l: usize) -> Combinations {
    let mut refs = uniform(3 * l, case.seed + 100, 0.3);
    // Reference 2: its maximum 5.0 twice, at elements l/3 and 2l/3 (the first must win).
    refs[2 * l + l / 3] = 5.0;
    refs[2 * l + 2 * l / 3] = -5.0;
    let mut rows = vec![(None, vec![0.0; case.m]), (Some(2), vec![0.0; case.m])];
    let mut rng = ChaCha8Rng::seed_from_u64(case.seed + 200);
    for k in 0..7 {
        let reference = [None, Some(0), Some(1), Some(2)][k % 4];
        let w = (0..case.m).map(|_| rng.random_range(-3.0..3.0)).collect();
        rows.push((reference, w));
    }
    Combinations::try_new(case.m, l, refs.into(), &rows).expect("table")
}

fn check(make: Make, tolerance: f64) {
    let Some((backend, precision)) = make() else {
        return;
    };
    for case in cases() {
        let (w, s) = (case.window.len(), SCALES.len());
        let l = s * w;
        let plan =
            CwtPlan::try_new(SCALES, case.n, Discretisation::Sampled, precision).expect("plan");
        let x = uniform(case.b * case.m * case.n, case.seed, 1.0);
        let t = table(&case, l);
        let k = t.rows();
        let unwritten = Peak {
            value: f64::NAN,
            scale_index: usize::MAX,
            sample: usize::MAX,
        };
        let mut got = vec![unwritten; case.b * k];
        backend
            .combination_peaks(&plan, &x, case.window.clone(), &t, &mut got)
            .expect("fused");
        // The backend's own maps, read back and reduced plainly.
        let mut own = vec![unwritten; case.b * k];
        transform_then_reduce(backend, &plan, &x, case.window.clone(), &t, &mut own)
            .expect("transform then reduce");
        // The f64 oracle maps.
        let plan64 =
            CwtPlan::try_new(SCALES, case.n, Discretisation::Sampled, Precision::F64).unwrap();
        let mut maps = vec![0.0; case.b * case.m * l];
        DirectCwt::new()
            .transform(&plan64, &x, case.window.clone(), &mut maps)
            .expect("oracle");
        for bi in 0..case.b {
            let maps = &maps[bi * case.m * l..(bi + 1) * case.m * l];
            for ki in 0..k {
                let what = format!(
                    "{} {precision:?}: B {} M {} window {:?}, realisation {bi}, row {ki}",
                    backend.description(),
                    case.b,
                    case.m,
                    case.window
                );
                let (g, o) = (got[bi * k + ki], own[bi * k + ki]);
                let reference = t.reference_of(ki).map(|r| t.reference(r));
                let weights = t.weights(ki);
                let (max, at) = plain_peak(reference, weights, maps, l);
                let value_at = |p: &Peak| {
                    assert!(
                        p.scale_index < s && case.window.contains(&p.sample),
                        "{what}: {p:?} outside the map"
                    );
                    let flat = p.scale_index * w + p.sample - case.window.start;
                    let mut v = reference.map_or(0.0, |r| r[flat]);
                    for (m, wm) in weights.iter().enumerate() {
                        v += wm * maps[m * l + flat];
                    }
                    v.abs()
                };
                let tol = tolerance * max.max(f64::MIN_POSITIVE);
                assert!(
                    (g.value - max).abs() <= tol,
                    "{what}: fused peak {} vs oracle {max} (tol {tol:e})",
                    g.value
                );
                // Fused and the backend's own maps reduced plainly: the same arithmetic on
                // the same maps, so the same peak, but a device may round differently.
                assert!(
                    (g.value - o.value).abs() <= 1e-6 * max.max(f64::MIN_POSITIVE),
                    "{what}: fused {g:?} vs transform-then-reduce {o:?}"
                );
                // The argmax holds the maximum to tolerance; a distinct maximum (the runner-up
                // more than the tolerance below) is found exactly.
                let there = value_at(&g);
                assert!(
                    max - there <= 2.0 * tol,
                    "{what}: argmax {g:?} holds {there}, the maximum {max} is at flat {at}"
                );
                if max == 0.0 || (ki == 1) {
                    // All-zero maps: (0, window start). Reference 2 alone: its tie at l/3.
                    let want = if max == 0.0 { 0 } else { l / 3 };
                    assert_eq!(
                        (g.scale_index, g.sample),
                        (want / w, case.window.start + want % w),
                        "{what}: tie rule (first in (scale, sample) order)"
                    );
                }
                if precision == Precision::F64 {
                    // The CPU: the fused kernel is the plain definition bit for bit.
                    assert_eq!(g, o, "{what}: fused vs transform-then-reduce, bit for bit");
                }
            }
        }
    }
}

#[test]
fn cpu_f64_fused_combinations_equal_the_oracle() {
    check(cpu64, 1e-12);
}

#[test]
fn cpu_f32_fused_combinations_equal_the_oracle() {
    check(cpu32, 1e-5);
}

#[cfg(feature = "gpu")]
#[test]
fn gpu_fused_combinations_equal_the_oracle() {
    check(gpu, 1e-5);
}

/// Both device transforms, each forced: the direct kernel (`combine_partial`) and the FFT
/// (`fft_maps` + `combine_stored`), against the same f64 oracle.
#[cfg(feature = "gpu")]
#[test]
fn gpu_fused_combinations_equal_the_oracle_with_either_transform() {
    check(gpu_direct, 1e-5);
    check(gpu_fft, 1e-5);
    if let Some(Some(g)) = GPU_FFT.get() {
        // Every case's batch went through the FFT (one dispatch chunk each).
        assert_eq!(g.fft_batches(), cases().len());
    }
}

#[test]
fn a_table_that_does_not_fit_is_refused_before_any_work() {
    let (backend, _) = cpu64().unwrap();
    let plan = CwtPlan::try_new(&[4.0], 64, Discretisation::Sampled, Precision::F64).unwrap();
    let t = Combinations::try_new(
        2,
        64,
        Arc::from(vec![0.0; 64]),
        &[(Some(0), vec![1.0, 1.0])],
    )
    .unwrap();
    let x = vec![0.5; 3 * 64]; // 3 signals: not a whole number of pairs
    let mut out = vec![
        Peak {
            value: 0.0,
            scale_index: 0,
            sample: 0
        };
        1
    ];
    assert!(
        backend
            .combination_peaks(&plan, &x, 0..64, &t, &mut out)
            .is_err()
    );
    let x = vec![0.5; 2 * 64];
    assert!(
        backend
            .combination_peaks(&plan, &x, 0..32, &t, &mut out)
            .is_err()
    ); // map 32 ≠ 64
    assert!(
        backend
            .combination_peaks(&plan, &x, 0..64, &t, &mut [])
            .is_err()
    );
    backend
        .combination_peaks(&plan, &x, 0..64, &t, &mut out)
        .expect("fits");
}
