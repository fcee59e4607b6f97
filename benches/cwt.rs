//! CWT throughput, in coefficients per second (criterion `Throughput::Elements` = B × S × N).
//!
//! Shapes: N = 2048, 4096, 16384 samples × (41 integer scales 10..50 | 256 log-spaced scales
//! 10..50), batch B = 100 signals, `sampled` discretisation, f32 (the precision the GPU runs
//! and the one compared with fCWT). The batch is transformed in chunks into one reused output
//! buffer of at most 64 MiB (a 100 × 256 × 16384 f64 map would be 3.4 GB), so every
//! coefficient is still computed and written.
//!
//! Groups: `cwt_cpu_1thread` (a 1-thread rayon pool), `cwt_cpu_all_threads`, `cwt_gpu`
//! (through the backend selection with `BackendChoice::Gpu`; skipped with the reason
//! printed when there is no adapter), and `cwt_ci`, a seconds-long smoke version for CI.
//!
//! `cwt_peaks_cpu` and `cwt_peaks_gpu` time the study's own workload: the fused reduction
//! (`CwtBackend::peaks`) of B = 100 noise realisations against a clean difference map
//! (reference S × N, one weight), N = 4096 × 41 integer scales; throughput counts the
//! B × S × N coefficients computed, none of which is read back.
//! `cwt_combination_cpu` and `cwt_combination_gpu` time the fused combination reduction
//! (`CwtBackend::combination_peaks`) at bowe2015's shape: B = 256 realisations × M = 2
//! unit-noise signals of N = 2272 samples, window W = 484, 41 scales, a resident stack of
//! 30 reference maps and K = 155 rows (31 cases × 5 noise levels); throughput counts the
//! B × M × S × W noise coefficients formed (each then reduced against every row), none read
//! back. Where the backend measures its device time (the GPU with timestamp queries), the
//! group then prints one line with the time inside the kernels per call, the coefficients
//! per second there and the FIR's FP32 rate (2 operations per tap): divide by the card's
//! FP32 peak for the achieved fraction (issue 11; `benches/gpu_device_check.sh` runs it).
//! `cwt_combination_gpu_direct` and `cwt_combination_gpu_fft` are the same with the device's
//! transform forced (the direct kernel, the FFT of `shaders/cwt_fft.wgsl`).
//! `cwt_combination_gpu_one_in_flight` and `cwt_combination_gpu_in_flight` time one call of
//! 3 072 realisations (three submissions) waited for one by one and three in flight, on
//! hardware adapters only.
//! `benches/compare_cwt.py` times fCWT and PyWavelets beside these numbers.

use std::hint::black_box;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use driveby::wavelet::{
    CpuCwt, CwtBackend, CwtError, CwtPlan, Discretisation, Peak, Precision, ScaleSpec,
};

const BATCH: usize = 100;
const LENGTHS: [usize; 3] = [2048, 4096, 16384];
const CHUNK_BYTES: usize = 64 << 20;

fn scale_sets() -> Vec<(&'static str, Vec<f64>)> {
    let integer = ScaleSpec::Range {
        start: 10.0,
        end: 50.0,
        step: 1.0,
    }
    .resolve(1.0)
    .expect("valid range");
    let log = ScaleSpec::LogSpaced {
        start: 10.0,
        end: 50.0,
        count: 256,
    }
    .resolve(1.0)
    .expect("valid log range");
    vec![("41int", integer), ("256log", log)]
}

/// Seeded white-ish noise (a fixed LCG; the values do not matter for timing).
fn signals(n: usize, b: usize) -> Vec<f64> {
    let mut s: u64 = 0x2545_F491_4F6C_DD1D;
    (0..n * b)
        .map(|_| {
            s = s
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        })
        .collect()
}

/// Transforms the batch in chunks into `out` (reused); returns nothing, the work is the point.
fn run_batch(backend: &dyn CwtBackend, plan: &CwtPlan, x: &[f64], out: &mut [f64]) {
    let n = plan.len();
    let per_signal = plan.scales().len() * n;
    let chunk = out.len() / per_signal;
    for part in x.chunks(chunk * n) {
        let b = part.len() / n;
        backend
            .transform(plan, part, 0..n, &mut out[..b * per_signal])
            .expect("benchmark transform");
    }
    black_box(&out[0]);
}

fn out_buffer(plan: &CwtPlan, batch: usize) -> Vec<f64> {
    let per_signal = plan.scales().len() * plan.len();
    let chunk = (CHUNK_BYTES / (per_signal * 8)).clamp(1, batch);
    vec![0.0; chunk * per_signal]
}

fn bench_backend(c: &mut Criterion, group_name: &str, backend: &dyn CwtBackend, one_thread: bool) {
    let mut group = c.benchmark_group(group_name);
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(5));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(if one_thread { 1 } else { 0 })
        .build()
        .expect("rayon pool");
    for (label, scales) in scale_sets() {
        for n in LENGTHS {
            let plan = CwtPlan::try_new(&scales, n, Discretisation::Sampled, Precision::F32)
                .expect("valid plan");
            let x = signals(n, BATCH);
            let mut out = out_buffer(&plan, BATCH);
            group.throughput(Throughput::Elements((BATCH * scales.len() * n) as u64));
            group.bench_function(BenchmarkId::new(label, n), |b| {
                pool.install(|| b.iter(|| run_batch(backend, &plan, &x, &mut out)))
            });
        }
    }
    group.finish();
}

fn cpu_one_thread(c: &mut Criterion) {
    bench_backend(c, "cwt_cpu_1thread", &CpuCwt::new(), true);
}

fn cpu_all_threads(c: &mut Criterion) {
    bench_backend(c, "cwt_cpu_all_threads", &CpuCwt::new(), false);
}

/// The GPU backend as `--backend gpu` selects it (software adapters included).
fn gpu_backend() -> Result<Box<dyn CwtBackend>, CwtError> {
    driveby::backend::select_backend(driveby::backend::BackendChoice::Gpu).map(|s| s.backend)
}

fn gpu(c: &mut Criterion) {
    match gpu_backend() {
        Ok(backend) => bench_backend(c, "cwt_gpu", backend.as_ref(), false),
        Err(e) => eprintln!("cwt_gpu: skipped ({e})"),
    }
}

/// A seconds-long version for CI: N = 4096 × 41 integer scales, batch 8, one thread.
fn ci(c: &mut Criterion) {
    let mut group = c.benchmark_group("cwt_ci");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(1));
    group.warm_up_time(Duration::from_millis(300));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("rayon pool");
    let (_, scales) = scale_sets().remove(0);
    let n = 4096;
    let batch = 8;
    let cpu = CpuCwt::new();
    for precision in [Precision::F32, Precision::F64] {
        let plan =
            CwtPlan::try_new(&scales, n, Discretisation::Sampled, precision).expect("valid plan");
        let x = signals(n, batch);
        let mut out = out_buffer(&plan, batch);
        group.throughput(Throughput::Elements((batch * scales.len() * n) as u64));
        group.bench_function(BenchmarkId::new(format!("cpu_{precision:?}"), n), |b| {
            pool.install(|| b.iter(|| run_batch(&cpu, &plan, &x, &mut out)))
        });
    }
    group.finish();
}

fn bench_peaks(c: &mut Criterion, group_name: &str, backend: &dyn CwtBackend) {
    let mut group = c.benchmark_group(group_name);
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(5));
    let (label, scales) = scale_sets().remove(0);
    let n = 4096;
    let plan =
        CwtPlan::try_new(&scales, n, Discretisation::Sampled, Precision::F32).expect("valid plan");
    let x = signals(n, BATCH);
    let reference: Vec<f64> = signals(n, scales.len()).iter().map(|v| 0.01 * v).collect();
    let mut peaks = vec![
        Peak {
            value: 0.0,
            scale_index: 0,
            sample: 0,
        };
        BATCH
    ];
    group.throughput(Throughput::Elements((BATCH * scales.len() * n) as u64));
    group.bench_function(BenchmarkId::new(label, n), |b| {
        b.iter(|| {
            backend
                .peaks(&plan, &x, 0..n, Some(&reference), &[0.02], &mut peaks)
                .expect("benchmark peaks");
            black_box(peaks[0].value)
        })
    });
    group.finish();
}

fn bench_combination(c: &mut Criterion, group_name: &str, backend: &dyn CwtBackend) {
    bench_combination_batch(c, group_name, backend, 256);
}

/// [`bench_combination`] with `b` realisations per call.
fn bench_combination_batch(
    c: &mut Criterion,
    group_name: &str,
    backend: &dyn CwtBackend,
    b: usize,
) {
    use driveby::wavelet::Combinations;
    let mut group = c.benchmark_group(group_name);
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(5));
    let (label, scales) = scale_sets().remove(0);
    let (n, m) = (2272, 2);
    let window = 900..1384;
    let l = scales.len() * window.len();
    let plan = CwtPlan::try_new(&scales, n, Discretisation::Sampled, backend.precision())
        .expect("valid plan");
    let x = signals(n, b * m);
    // Clean difference maps growing with the damage case, as in a study.
    let noise = signals(l, 1);
    let stack: Vec<f64> = (1..=30)
        .flat_map(|c| noise.iter().map(move |v| 0.002 * c as f64 * v))
        .collect();
    let rows: Vec<_> = (0..31)
        .flat_map(|c: usize| {
            [0.005, 0.01, 0.02, 0.03, 0.05]
                .map(|eps| (c.checked_sub(1), vec![eps * 0.3, -eps * 0.3]))
        })
        .collect();
    let table = Combinations::try_new(m, l, stack.into(), &rows).expect("table");
    let mut peaks = vec![
        Peak {
            value: 0.0,
            scale_index: 0,
            sample: 0,
        };
        b * table.rows()
    ];
    group.throughput(Throughput::Elements((b * m * l) as u64));
    // Whether criterion's filter selected this benchmark (it calls the routine only then).
    let mut ran = false;
    group.bench_function(BenchmarkId::new(label, n), |bench| {
        ran = true;
        bench.iter(|| {
            backend
                .combination_peaks(&plan, &x, window.clone(), &table, &mut peaks)
                .expect("benchmark combination");
            black_box(peaks[0].value)
        })
    });
    group.finish();
    // The device's own time (timestamp queries), where the backend measures it: the rate
    // inside the kernels, and the FIR's multiply–adds as FP32 operations (2 per tap), for
    // the achieved fraction of the card's peak. Only for a benchmark the filter selected:
    // on lavapipe (which has timestamp queries) ten unasked calls took minutes.
    if !ran {
        return;
    }
    if let Some(before) = backend.device_time() {
        let calls = 10;
        for _ in 0..calls {
            backend
                .combination_peaks(&plan, &x, window.clone(), &table, &mut peaks)
                .expect("benchmark combination");
        }
        let kernel = (backend.device_time().expect("still measured") - before).as_secs_f64()
            / f64::from(calls);
        let taps: usize = plan.filters().iter().map(|f| f.taps.len()).sum();
        let coefficients = (b * m * l) as f64;
        let fir_flops = 2.0 * (b * m * window.len() * taps) as f64;
        // The reduction: R + Σ_m w_m·W_m per row and coefficient, 2 FLOP per signal.
        let reduce_flops = 2.0 * (m * table.rows()) as f64 * (b * l) as f64;
        // Device memory a call must touch at least: every map coefficient written and read
        // once (the FFT transform stores them; the direct one keeps them in registers, so
        // for it this overstates), each realisation's read of the reference stack (mostly
        // from L2), the signals' upload.
        let bytes = 8.0 * coefficients
            + 4.0 * (b * table.references().len()) as f64
            + 4.0 * (b * m * n) as f64;
        println!(
            "{group_name}/{label}: in-kernel {:.3} ms per call ({b} realisations × {m} maps × \
             {} scales × {} samples, {} rows): {:.1} M coefficients/s, FIR {:.1} GFLOP/s \
             (FP32, 2 per tap), FIR + reduction {:.1} GFLOP/s, {:.1} GB/s of maps, \
             references and signals (L2 hits included) inside the kernels",
            kernel * 1e3,
            scales.len(),
            window.len(),
            table.rows(),
            coefficients / kernel / 1e6,
            fir_flops / kernel / 1e9,
            (fir_flops + reduce_flops) / kernel / 1e9,
            bytes / kernel / 1e9
        );
    }
}

fn combination_cpu(c: &mut Criterion) {
    bench_combination(c, "cwt_combination_cpu", &CpuCwt::new());
}

fn combination_gpu(c: &mut Criterion) {
    match gpu_backend() {
        Ok(backend) => bench_combination(c, "cwt_combination_gpu", backend.as_ref()),
        Err(e) => eprintln!("cwt_combination_gpu: skipped ({e})"),
    }
}

/// The fused combination reduction with each device transform forced
/// (`cwt_combination_gpu_direct`, `cwt_combination_gpu_fft`; `gpu::DeviceTransform`): the
/// two measurements behind the cost model of `src/gpu/fft.rs`.
#[cfg(feature = "gpu")]
fn combination_gpu_transforms(c: &mut Criterion) {
    use driveby::gpu::{AdapterPolicy, DeviceTransform, GpuContext, GpuCwt, GpuCwtOptions};
    for (name, transform) in [
        ("cwt_combination_gpu_direct", DeviceTransform::Direct),
        ("cwt_combination_gpu_fft", DeviceTransform::Fft),
    ] {
        let options = GpuCwtOptions {
            transform,
            ..GpuCwtOptions::default()
        };
        match GpuContext::new(AdapterPolicy::Any).and_then(|ctx| GpuCwt::with_options(ctx, options))
        {
            Ok(backend) => bench_combination(c, name, &backend),
            Err(e) => eprintln!("{name}: skipped ({e})"),
        }
    }
}

#[cfg(not(feature = "gpu"))]
fn combination_gpu_transforms(_: &mut Criterion) {}

/// A call of [`driveby::gpu::PREFERRED_BATCH`] realisations (three submissions) with one
/// submission in flight at a time and with [`driveby::gpu::IN_FLIGHT`]
/// (`cwt_combination_gpu_one_in_flight`, `cwt_combination_gpu_in_flight`;
/// `gpu::GpuCwtOptions::in_flight`): what overlapping the
/// host's work on one submission with the device's on the others gains. Hardware adapters
/// only (on lavapipe one call takes minutes, and its kernels share the host's cores).
#[cfg(feature = "gpu")]
fn combination_gpu_in_flight(c: &mut Criterion) {
    use driveby::gpu::{AdapterPolicy, GpuContext, GpuCwt, GpuCwtOptions, IN_FLIGHT};
    for (name, in_flight) in [
        ("cwt_combination_gpu_one_in_flight", 1),
        ("cwt_combination_gpu_in_flight", IN_FLIGHT),
    ] {
        let options = GpuCwtOptions {
            in_flight,
            ..GpuCwtOptions::default()
        };
        match GpuContext::new(AdapterPolicy::HardwareOnly)
            .and_then(|ctx| GpuCwt::with_options(ctx, options))
        {
            Ok(backend) => {
                bench_combination_batch(c, name, &backend, driveby::gpu::PREFERRED_BATCH)
            }
            Err(e) => eprintln!("{name}: skipped ({e})"),
        }
    }
}

#[cfg(not(feature = "gpu"))]
fn combination_gpu_in_flight(_: &mut Criterion) {}

fn peaks_cpu(c: &mut Criterion) {
    bench_peaks(c, "cwt_peaks_cpu", &CpuCwt::new());
}

fn peaks_gpu(c: &mut Criterion) {
    match gpu_backend() {
        Ok(backend) => bench_peaks(c, "cwt_peaks_gpu", backend.as_ref()),
        Err(e) => eprintln!("cwt_peaks_gpu: skipped ({e})"),
    }
}

criterion_group!(
    benches,
    ci,
    cpu_one_thread,
    cpu_all_threads,
    gpu,
    peaks_cpu,
    peaks_gpu,
    combination_cpu,
    combination_gpu,
    combination_gpu_transforms,
    combination_gpu_in_flight
);
criterion_main!(benches);
