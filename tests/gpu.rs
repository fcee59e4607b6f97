//! The GPU backend against the f64 oracle (`DirectCwt`, the plain O(N·taps) sum of the
//! plan's filters) and the fused peaks against a whole map reduced here on the CPU.
//!
//! One suite per property, stamped out per backend configuration (cubecl's `testgen!`):
//! the GPU with 64- and 32-thread workgroups (320- and 160-sample tiles), the GPU with a tiny
//! dispatch cap (every batch split over signals and scales), and the CPU backend in f32.
//! Every GPU instance poisons its device output with NaN and every host output starts as NaN,
//! so a kernel that never ran fails. With no GPU adapter the GPU instances print why and
//! return, unless `DRIVEBY_REQUIRE_GPU=1` (set by `.ci/run` and benches/gpu_device_check.sh),
//! where they fail.
//!
//! Fallback: a child process of this test binary runs with the Vulkan drivers hidden
//! (`VK_ICD_FILENAMES` / `VK_DRIVER_FILES` → /nonexistent): `auto` must pick the CPU and say
//! so, `gpu` must fail with [`CwtError::NoAdapter`] naming what was tried.

use std::ops::Range;
use std::sync::OnceLock;

use driveby::backend::{BackendChoice, select_backend};
use driveby::gpu::{AdapterPolicy, DeviceTransform, GpuContext, GpuCwt, GpuCwtOptions};
use driveby::wavelet::{CwtBackend, CwtError, CwtPlan, DirectCwt, Discretisation, Peak, Precision};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// f32 vs f64 (CWT_CONVENTIONS.md, "Tolerances"): 1e-5 relative, Frobenius.
const F32_TOLERANCE: f64 = 1e-5;

fn require_gpu() -> bool {
    std::env::var("DRIVEBY_REQUIRE_GPU").as_deref() == Ok("1")
}

/// A GPU backend with `options` (and NaN-poisoned outputs), or None with the reason printed;
/// a panic instead when `DRIVEBY_REQUIRE_GPU=1`.
fn make_gpu(options: GpuCwtOptions) -> Option<GpuCwt> {
    let options = GpuCwtOptions {
        poison_outputs: true,
        ..options
    };
    match GpuContext::new(AdapterPolicy::Any) {
        Ok(ctx) => Some(GpuCwt::with_options(ctx, options).expect("GPU pipelines")),
        Err(e) if require_gpu() => panic!("DRIVEBY_REQUIRE_GPU=1 but no GPU adapter: {e}"),
        Err(e) => {
            eprintln!("skipping GPU test (no adapter): {e}");
            None
        }
    }
}

macro_rules! shared_gpu {
    ($name:ident, $options:expr) => {
        fn $name() -> Option<&'static dyn CwtBackend> {
            static GPU: OnceLock<Option<GpuCwt>> = OnceLock::new();
            GPU.get_or_init(|| make_gpu($options))
                .as_ref()
                .map(|g| g as &dyn CwtBackend)
        }
    };
}

shared_gpu!(gpu64, GpuCwtOptions::default());
shared_gpu!(
    gpu32,
    GpuCwtOptions {
        workgroup_size: 32,
        ..GpuCwtOptions::default()
    }
);
// Three rows of 2600 samples × 4 bytes per dispatch: the transforms below split over
// signals, and the longest also over scales; peaks split over signals.
const SPLIT_CAP_BYTES: u64 = 3 * 2600 * 4;
shared_gpu!(
    gpu_split,
    GpuCwtOptions {
        max_dispatch_bytes: SPLIT_CAP_BYTES,
        ..GpuCwtOptions::default()
    }
);

fn cpu() -> Option<&'static dyn CwtBackend> {
    static CPU: OnceLock<driveby::wavelet::cpu::CpuCwt> = OnceLock::new();
    Some(CPU.get_or_init(driveby::wavelet::cpu::CpuCwt::new))
}

/// `b` seeded uniform signals in [−1, 1) of `len` samples.
fn signals(b: usize, len: usize, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..b * len).map(|_| rng.random_range(-1.0..1.0)).collect()
}

fn plan(scales: &[f64], len: usize, d: Discretisation, p: Precision) -> CwtPlan {
    CwtPlan::try_new(scales, len, d, p).expect("plan")
}

const PYWT: Discretisation = Discretisation::Pywt { precision: 10 };

/// The scale sets: 1 to 200 samples, integers and not.
const SCALES: &[f64] = &[1.0, 2.5, 10.0, 33.3, 97.0, 200.0];

/// (signals B, length N, window): windows that fill tiles exactly (320, 160) and that do not,
/// batches that are and are not multiples of the workgroup sizes.
fn batch_cases() -> Vec<(usize, usize, Range<usize>)> {
    vec![
        (1, 1, 0..1),
        (3, 37, 0..37),
        (8, 320, 0..320),
        (5, 1000, 13..987),
        (2, 2600, 0..2600),
    ]
}

/// Relative Frobenius error per (signal, scale) row of `got` against `want`.
/// Returns the worst row's error.
fn check_rows(got: &[f64], want: &[f64], w: usize, scales: &[f64], tol: f64, what: &str) -> f64 {
    let mut worst: f64 = 0.0;
    for (r, (g, e)) in got.chunks_exact(w).zip(want.chunks_exact(w)).enumerate() {
        let (b, s) = (r / scales.len(), r % scales.len());
        if let Some(i) = g.iter().position(|v| !v.is_finite()) {
            panic!(
                "{what}: signal {b}, scale {}, window sample {i}: {} (a kernel did not write it)",
                scales[s], g[i]
            );
        }
        let num: f64 = g.iter().zip(e).map(|(a, b)| (a - b).powi(2)).sum();
        let den: f64 = e.iter().map(|v| v * v).sum();
        let rel = if den > 0.0 {
            (num / den).sqrt()
        } else {
            num.sqrt()
        };
        worst = worst.max(rel);
        assert!(
            rel <= tol,
            "{what}: signal {b}, scale {}: relative Frobenius error {rel:e} > {tol:e} \
             (first samples got {:?}, expected {:?})",
            scales[s],
            &g[..g.len().min(3)],
            &e[..e.len().min(3)]
        );
    }
    worst
}

fn check_transform_vs_oracle(backend: &dyn CwtBackend, d: Discretisation) {
    let mut worst: f64 = 0.0;
    for (case, (b, len, window)) in batch_cases().into_iter().enumerate() {
        let x = signals(b, len, 100 + case as u64);
        let w = window.len();
        let oracle_plan = plan(SCALES, len, d, Precision::F64);
        let mut want = vec![f64::NAN; b * SCALES.len() * w];
        DirectCwt::new()
            .transform(&oracle_plan, &x, window.clone(), &mut want)
            .expect("oracle");
        let p = plan(SCALES, len, d, Precision::F32);
        let mut got = vec![f64::NAN; want.len()];
        backend
            .transform(&p, &x, window.clone(), &mut got)
            .expect("transform");
        worst = worst.max(check_rows(
            &got,
            &want,
            w,
            SCALES,
            F32_TOLERANCE,
            &format!(
                "{} {d:?} B={b} N={len} window {window:?}",
                backend.description()
            ),
        ));
    }
    eprintln!(
        "{} {d:?}: worst per-row relative Frobenius error vs f64 {worst:.2e}",
        backend.description()
    );
}

/// The peak of |reference + w·W| over the f64 map `map` (S × W), first in row-major order.
fn reduce(map: &[f64], reference: Option<&[f64]>, weight: f64) -> (f64, usize) {
    let mut best = (-1.0, 0);
    for (i, &v) in map.iter().enumerate() {
        let v = (reference.map_or(0.0, |r| r[i]) + weight * v).abs();
        if v > best.0 {
            best = (v, i);
        }
    }
    best
}

fn check_peaks_vs_map(backend: &dyn CwtBackend, d: Discretisation) {
    let scales = [3.0, 10.0, 26.5, 50.0];
    let weights = [1.0, -0.5, 4.0, 0.0];
    for (case, (b, len, window)) in [(4, 900, 100..800), (3, 1000, 0..1000), (9, 641, 7..641)]
        .into_iter()
        .enumerate()
    {
        let x = signals(b, len, 200 + case as u64);
        let w = window.len();
        let map_len = scales.len() * w;
        let mut rng = ChaCha8Rng::seed_from_u64(300 + case as u64);
        let reference: Vec<f64> = (0..map_len).map(|_| rng.random_range(-0.2..0.2)).collect();
        let mut maps = vec![0.0; b * map_len];
        DirectCwt::new()
            .transform(
                &plan(&scales, len, d, Precision::F64),
                &x,
                window.clone(),
                &mut maps,
            )
            .expect("oracle");
        let p = plan(&scales, len, d, Precision::F32);
        for reference in [None, Some(reference.as_slice())] {
            let unwritten = Peak {
                value: f64::NAN,
                scale_index: usize::MAX,
                sample: usize::MAX,
            };
            let mut got = vec![unwritten; b * weights.len()];
            backend
                .peaks(&p, &x, window.clone(), reference, &weights, &mut got)
                .expect("peaks");
            for bi in 0..b {
                let map = &maps[bi * map_len..(bi + 1) * map_len];
                for (k, &wk) in weights.iter().enumerate() {
                    let g = got[bi * weights.len() + k];
                    let (max, at) = reduce(map, reference, wk);
                    let what = format!(
                        "{} {d:?} case {case} signal {bi} weight {wk} reference {}",
                        backend.description(),
                        reference.is_some()
                    );
                    assert!(
                        g.scale_index < scales.len() && window.contains(&g.sample),
                        "{what}: {g:?}"
                    );
                    // Reference-only maps (weight 0) are exact in f32 up to the rounding of
                    // the reference itself.
                    let tol = F32_TOLERANCE * max.max(f64::MIN_POSITIVE);
                    assert!(
                        (g.value - max).abs() <= tol,
                        "{what}: peak {} vs {max} (tol {tol:e})",
                        g.value
                    );
                    // The argmax: the f64 map at the reported place must be within the f32
                    // tolerance of the maximum. Distinct maxima then match exactly; near-ties
                    // (closer than the f32 error) are accepted either way, explicitly.
                    let flat = g.scale_index * w + (g.sample - window.start);
                    let there = (reference.map_or(0.0, |r| r[flat]) + wk * map[flat]).abs();
                    assert!(
                        max - there <= 2.0 * tol,
                        "{what}: argmax (scale {}, sample {}) holds {there}, the maximum {max} \
                         is at (scale {}, sample {})",
                        g.scale_index,
                        g.sample,
                        at / w,
                        window.start + at % w
                    );
                    if max == 0.0 {
                        assert_eq!(
                            (g.scale_index, g.sample),
                            (0, window.start),
                            "{what}: tie rule"
                        );
                    }
                }
            }
        }
    }
}

/// Ties go to the first element in (scale, sample) order: an all-zero map peaks at
/// (0, window start); two equal scales peak in the first.
fn check_peak_ties(backend: &dyn CwtBackend) {
    let len = 400;
    let x = signals(2, len, 7);
    let window = 50..350;
    let p = plan(&[12.0, 12.0], len, Discretisation::Sampled, Precision::F32);
    let mut got = vec![
        Peak {
            value: f64::NAN,
            scale_index: usize::MAX,
            sample: usize::MAX,
        };
        4
    ];
    backend
        .peaks(&p, &x, window.clone(), None, &[0.0, 1.0], &mut got)
        .expect("peaks");
    for b in 0..2 {
        let zero = got[2 * b];
        assert_eq!(
            (zero.value, zero.scale_index, zero.sample),
            (0.0, 0, window.start),
            "signal {b}: weight 0 gives an all-zero map, whose first element wins"
        );
        assert_eq!(
            got[2 * b + 1].scale_index,
            0,
            "signal {b}: equal scales, first wins"
        );
    }
}

/// `transform_f32` gives exactly `transform`'s coefficients rounded to f32 (an f32 plan
/// computes in f32, so the f64 output is an exact widening), and checks its length.
fn check_f32_output(backend: &dyn CwtBackend) {
    let scales = [1.0, 10.0, 97.0];
    for (b, len, window) in batch_cases() {
        let p = plan(&scales, len, Discretisation::Sampled, Precision::F32);
        let x = signals(b, len, 5);
        let n = b * scales.len() * window.len();
        let mut wide = vec![f64::NAN; n];
        let mut narrow = vec![f32::NAN; n];
        backend
            .transform(&p, &x, window.clone(), &mut wide)
            .unwrap();
        backend
            .transform_f32(&p, &x, window.clone(), &mut narrow)
            .unwrap();
        for (i, (w, f)) in wide.iter().zip(&narrow).enumerate() {
            assert_eq!(
                (*w as f32).to_bits(),
                f.to_bits(),
                "(B, N) = ({b}, {len}), {i}"
            );
        }
        let mut short = vec![0.0f32; n + 1];
        assert!(backend.transform_f32(&p, &x, window, &mut short).is_err());
    }
}

macro_rules! cwt_suite {
    ($m:ident, $make:expr) => {
        mod $m {
            use super::*;

            #[test]
            fn transform_matches_f64_oracle_sampled() {
                let Some(b) = $make() else { return };
                check_transform_vs_oracle(b, Discretisation::Sampled);
            }

            #[test]
            fn transform_matches_f64_oracle_pywt() {
                let Some(b) = $make() else { return };
                check_transform_vs_oracle(b, PYWT);
            }

            #[test]
            fn fused_peaks_match_whole_map_reduction_sampled() {
                let Some(b) = $make() else { return };
                check_peaks_vs_map(b, Discretisation::Sampled);
            }

            #[test]
            fn fused_peaks_match_whole_map_reduction_pywt() {
                let Some(b) = $make() else { return };
                check_peaks_vs_map(b, PYWT);
            }

            #[test]
            fn peak_ties_go_to_the_first_in_row_major_order() {
                let Some(b) = $make() else { return };
                check_peak_ties(b);
            }

            #[test]
            fn f32_output_equals_the_f64_output_rounded() {
                let Some(b) = $make() else { return };
                check_f32_output(b);
            }
        }
    };
}

cwt_suite!(gpu_wg64, gpu64);
cwt_suite!(gpu_wg32, gpu32);
cwt_suite!(gpu_split_dispatches, gpu_split);
cwt_suite!(cpu_f32, cpu);

/// Two GPUs with the device transform `transform`: dispatches as large as the adapter
/// allows, and split at [`SPLIT_CAP_BYTES`].
fn one_and_split(transform: DeviceTransform) -> Option<(GpuCwt, GpuCwt)> {
    let options = GpuCwtOptions {
        transform,
        ..GpuCwtOptions::default()
    };
    let split = GpuCwtOptions {
        max_dispatch_bytes: SPLIT_CAP_BYTES,
        ..options
    };
    Some((make_gpu(options)?, make_gpu(split)?))
}

#[test]
fn split_dispatches_give_the_same_numbers_as_one() {
    // The direct kernel's splits (the FFT transform's: below).
    let Some((one, split)) = one_and_split(DeviceTransform::Direct) else {
        return;
    };
    // 5 rows of 2600 samples per signal > the cap of 3 rows: 2 scale chunks × 3 signals.
    let (b, len) = (3, 2600);
    let x = signals(b, len, 42);
    let scales = [4.0, 9.0, 17.0, 30.0, 60.0];
    let p = plan(&scales, len, Discretisation::Sampled, Precision::F32);
    let mut a = vec![f64::NAN; b * scales.len() * len];
    let mut c = a.clone();
    one.transform(&p, &x, 0..len, &mut a).expect("one dispatch");
    split.transform(&p, &x, 0..len, &mut c).expect("split");
    assert_eq!(one.submissions(), 1, "one dispatch without the cap");
    assert_eq!(
        split.submissions(),
        6,
        "3 signals × 2 scale chunks under the cap"
    );
    // The same kernel on the same inputs: identical, not merely close.
    for (i, (u, v)) in a.iter().zip(&c).enumerate() {
        assert!(u == v, "index {i}: one dispatch {u}, split {v}");
    }
    // Peaks: the partials (2 weights × 5 scales × 8 tiles × 8 bytes per signal) fit; the
    // signals (2600 × 4 bytes each) go 3 per dispatch, so 7 signals take 3 dispatches.
    let x = signals(7, len, 43);
    let weights = [1.0, -2.0];
    let empty = Peak {
        value: f64::NAN,
        scale_index: usize::MAX,
        sample: usize::MAX,
    };
    let mut pa = vec![empty; 7 * weights.len()];
    let mut pc = pa.clone();
    let before = split.submissions();
    one.peaks(&p, &x, 100..2500, None, &weights, &mut pa)
        .expect("one dispatch");
    split
        .peaks(&p, &x, 100..2500, None, &weights, &mut pc)
        .expect("split");
    assert_eq!(split.submissions() - before, 3, "7 signals, 3 per dispatch");
    assert_eq!(pa, pc, "split peaks equal one-dispatch peaks");
    // The three submissions were on the queue together: none was waited for before the
    // next was written (the plain transform above waits for each, one at a time).
    assert_eq!((one.max_in_flight(), split.max_in_flight()), (1, 3));
    // One at a time (the benchmark's baseline): the same peaks, never two on the queue.
    let Some(serial) = make_gpu(GpuCwtOptions {
        max_dispatch_bytes: SPLIT_CAP_BYTES,
        transform: DeviceTransform::Direct,
        in_flight: 1,
        ..GpuCwtOptions::default()
    }) else {
        return;
    };
    let mut ps = pa.clone();
    serial
        .peaks(&p, &x, 100..2500, None, &weights, &mut ps)
        .expect("serial");
    assert_eq!((serial.submissions(), serial.max_in_flight()), (3, 1));
    assert_eq!(ps, pc, "one at a time equals three in flight");
    // The FFT transform: one realisation's maps (5 scales × 2400 samples × 4 bytes) exceed
    // the cap, so each goes alone, and the peaks are still those of one dispatch.
    let Some((one, split)) = one_and_split(DeviceTransform::Fft) else {
        return;
    };
    let mut fa = vec![empty; 7 * weights.len()];
    let mut fc = fa.clone();
    one.peaks(&p, &x, 100..2500, None, &weights, &mut fa)
        .expect("one dispatch");
    split
        .peaks(&p, &x, 100..2500, None, &weights, &mut fc)
        .expect("split");
    assert_eq!((one.fft_batches(), one.submissions()), (1, 1));
    assert_eq!((split.fft_batches(), split.submissions()), (7, 7));
    assert_eq!(split.max_in_flight(), driveby::gpu::IN_FLIGHT);
    assert_eq!(fa, fc, "split FFT peaks equal one-dispatch FFT peaks");
    // And the FFT's peaks are the direct kernel's to f32 rounding, at the same argmax.
    for (f, d) in fa.iter().zip(&pa) {
        assert!(
            (f.value - d.value).abs() <= 1e-5 * d.value,
            "{f:?} vs {d:?}"
        );
        assert_eq!((f.scale_index, f.sample), (d.scale_index, d.sample));
    }
}

/// The pipeline cache (`gpu::pipeline_cache`): the first backend writes the cache file, a
/// second one starts from it, and one whose file was damaged starts empty and writes a whole
/// file again — the same peaks every time; `Off` keeps no file.
#[test]
fn the_pipeline_cache_is_written_reused_and_survives_a_damaged_file() {
    use driveby::gpu::CacheLocation;
    let dir = tempfile::tempdir().unwrap();
    let location = CacheLocation::Dir(dir.path().join("pipelines"));
    let open = |location: &CacheLocation| -> Option<GpuCwt> {
        let ctx = match GpuContext::new(AdapterPolicy::Any) {
            Ok(c) => c,
            Err(e) if require_gpu() => panic!("DRIVEBY_REQUIRE_GPU=1 but no GPU adapter: {e}"),
            Err(e) => {
                eprintln!("skipping the pipeline cache test: {e}");
                return None;
            }
        };
        let options = GpuCwtOptions {
            // The FFT pipeline too (made on first use, then saved).
            transform: DeviceTransform::Fft,
            ..GpuCwtOptions::default()
        };
        Some(GpuCwt::with_cache(ctx, options, location).expect("GPU pipelines"))
    };
    let Some(first) = open(&location) else {
        return;
    };
    let (b, len) = (3, 700);
    let x = signals(b, len, 5);
    let p = plan(
        &[6.0, 12.0, 24.0],
        len,
        Discretisation::Sampled,
        Precision::F32,
    );
    let weights = [1.0, -0.5];
    let peaks = |g: &GpuCwt| {
        let mut out = vec![
            Peak {
                value: f64::NAN,
                scale_index: 0,
                sample: 0
            };
            b * weights.len()
        ];
        g.peaks(&p, &x, 50..650, None, &weights, &mut out)
            .expect("peaks");
        out
    };
    let want = peaks(&first);
    let Some(file) = first.pipeline_cache().map(std::path::Path::to_path_buf) else {
        // wgpu offers the cache on Vulkan only; lavapipe has it.
        assert!(
            !first.context().adapter().backend.contains("Vulkan"),
            "a Vulkan adapter without a pipeline cache"
        );
        return;
    };
    let written = std::fs::read(&file).expect("the cache file is written");
    assert!(!written.is_empty());
    drop(first);
    let second = open(&location).unwrap();
    assert_eq!(second.pipeline_cache(), Some(file.as_path()));
    assert_eq!(peaks(&second), want, "pipelines from the cache");
    drop(second);
    // Not a cache at all: wgpu's header check rejects it, the pipelines are compiled, and
    // the file is replaced by a whole one.
    std::fs::write(&file, b"not a pipeline cache").unwrap();
    let third = open(&location).unwrap();
    assert_eq!(peaks(&third), want, "pipelines over a damaged file");
    let rewritten = std::fs::read(&file).unwrap();
    assert_ne!(rewritten, b"not a pipeline cache");
    assert!(!rewritten.is_empty());
    let leftovers: Vec<_> = std::fs::read_dir(file.parent().unwrap())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .filter(|n| n.to_string_lossy().contains(".tmp-"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    let off = open(&CacheLocation::Off).unwrap();
    assert_eq!(off.pipeline_cache(), None);
    assert_eq!(peaks(&off), want);
}

#[test]
fn gpu_refuses_f64_plans() {
    let Some(gpu) = gpu64() else { return };
    let p = plan(&[5.0], 64, Discretisation::Sampled, Precision::F64);
    let mut out = vec![0.0; 64];
    let err = gpu.transform(&p, &[0.5; 64], 0..64, &mut out).unwrap_err();
    assert!(
        matches!(err, CwtError::Unsupported { backend: "gpu", .. }),
        "{err:?}"
    );
}

#[test]
fn gpu_checks_lengths() {
    let Some(gpu) = gpu64() else { return };
    let p = plan(&[5.0, 6.0], 64, Discretisation::Sampled, Precision::F32);
    let mut out = vec![0.0; 2 * 64 - 1];
    let err = gpu.transform(&p, &[0.5; 64], 0..64, &mut out).unwrap_err();
    assert!(
        matches!(
            err,
            CwtError::LengthMismatch {
                expected: 128,
                got: 127,
                ..
            }
        ),
        "{err:?}"
    );
    let mut peaks = vec![
        Peak {
            value: 0.0,
            scale_index: 0,
            sample: 0
        };
        1
    ];
    let err = gpu
        .peaks(&p, &[0.5; 64], 0..64, Some(&[0.0; 3]), &[1.0], &mut peaks)
        .unwrap_err();
    assert!(
        matches!(
            err,
            CwtError::LengthMismatch {
                expected: 128,
                got: 3,
                ..
            }
        ),
        "{err:?}"
    );
}

/// Env var that turns [`no_driver_child`] on (it runs only inside the child process).
const CHILD: &str = "DRIVEBY_NO_DRIVER_CHILD";

#[test]
fn with_no_vulkan_driver_auto_picks_cpu_and_gpu_fails_clearly() {
    let exe = std::env::current_exe().expect("test binary");
    let out = std::process::Command::new(exe)
        .args([
            "--exact",
            "gpu::no_driver_child",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(CHILD, "1")
        .env("VK_ICD_FILENAMES", "/nonexistent")
        .env("VK_DRIVER_FILES", "/nonexistent")
        .env_remove("WGPU_BACKEND")
        .env_remove("DRIVEBY_REQUIRE_GPU")
        .output()
        .expect("spawn the test binary");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "child failed:\n{text}");
    assert!(
        text.contains("1 passed"),
        "the child test did not run:\n{text}"
    );
    assert!(
        text.contains("child checked"),
        "the child test did not check:\n{text}"
    );
}

/// Runs only as the child of the test above (no Vulkan driver visible).
#[test]
fn no_driver_child() {
    if std::env::var(CHILD).as_deref() != Ok("1") {
        return;
    }
    let auto = select_backend(BackendChoice::Auto).expect("auto never fails");
    assert_eq!(auto.backend.name(), "cpu", "auto: {}", auto.reason);
    assert!(
        auto.reason.contains("CPU") && auto.reason.contains("no GPU adapter"),
        "auto must say it chose the CPU and why: {}",
        auto.reason
    );
    match select_backend(BackendChoice::Gpu) {
        Err(CwtError::NoAdapter(m)) => {
            for needle in ["Vulkan", "mesa-vulkan-drivers"] {
                assert!(
                    m.contains(needle),
                    "the message should mention {needle}: {m}"
                );
            }
        }
        Err(e) => panic!("gpu without a driver: expected NoAdapter, got {e}"),
        Ok(s) => panic!("gpu without a driver must fail, got {}", s.reason),
    }
    println!("child checked: auto → {}", auto.reason);
}

#[test]
fn auto_takes_a_hardware_adapter_and_skips_software_ones() {
    let adapters = driveby::gpu::list_adapters();
    if adapters.is_empty() {
        assert!(
            !require_gpu(),
            "DRIVEBY_REQUIRE_GPU=1 but no adapter is listed"
        );
        eprintln!("skipping: no adapter");
        return;
    }
    let auto = select_backend(BackendChoice::Auto).expect("auto never fails");
    if adapters.iter().any(|a| !a.software) {
        assert_eq!(auto.backend.name(), "gpu", "{}", auto.reason);
        assert!(auto.reason.contains("hardware adapter"), "{}", auto.reason);
    } else {
        assert_eq!(auto.backend.name(), "cpu", "{}", auto.reason);
        for a in &adapters {
            assert!(
                auto.reason.contains(&a.name),
                "the reason names {}: {}",
                a.name,
                auto.reason
            );
        }
        assert!(
            auto.reason.contains("only software adapters"),
            "{}",
            auto.reason
        );
    }
    // `gpu` accepts any adapter, software included, and names it.
    let gpu = select_backend(BackendChoice::Gpu).expect("an adapter is listed");
    assert_eq!(gpu.backend.name(), "gpu");
    assert!(gpu.reason.contains(&adapters[0].name), "{}", gpu.reason);
    assert!(gpu.backend.description().contains(&adapters[0].name));
}
