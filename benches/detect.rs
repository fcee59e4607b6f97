//! `driveby detect` without its files (issue 14's target: 1000 recorded passes of 10 s at
//! 1 kHz scored against a 100-pass baseline in ≤ 10 s on 2 cores).
//!
//! The fleet: 1100 synthetic recordings of 10 s at 1 kHz (10 001 samples each), speeds
//! spread over 100–140 km/h, the sensor crossing the paper's bridge (0–20.165 m) about 4 s
//! in; the acceleration is a few spatial waves plus noise (its values do not change the work).
//! The pipeline timed is the command's: every pass checked and resampled onto the grid
//! (Δx = 1/24 m, margins 6.25 m, anti-alias filter on: 1 kHz is denser than the grid at
//! these speeds) in parallel over passes, then `recording::score` (baseline maps, the
//! leave-one-out null, the fused peaks of the tested passes) on the CPU backend, 41 scales.
//! Building the recordings is outside the timing.
//!
//! Groups: `detect` — the whole pipeline on all cores and, the baseline of the same run, in a
//! 1-thread pool; and its two phases apart (resampling, scoring); `detect_gpu` — scoring on
//! the GPU backend (skipped, with the reason, when there is no adapter); `detect_ci` — a
//! seconds-long version (100 tested, 20 baseline passes) for CI's `cargo bench --no-run`.

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use driveby::backend::{BackendChoice, select_backend};
use driveby::recording::pass::AccelUnits;
use driveby::recording::{
    NullRule, PassRecording, PositionGrid, ResampleSettings, resample_pass, score,
};
use driveby::wavelet::{CpuCwt, CwtBackend, CwtPlan, Discretisation};
use rayon::prelude::*;

const FS_HZ: f64 = 1000.0;
const DURATION_S: f64 = 10.0;
const SPAN_M: f64 = 20.165;

/// A fixed LCG in [0, 1) (the values do not matter for timing).
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// `count` recordings, pass `i` at a speed in 100–140 km/h.
fn fleet(count: usize, seed: u64) -> Vec<PassRecording> {
    let mut rng = Lcg(seed);
    let n = (DURATION_S * FS_HZ) as usize + 1;
    (0..count)
        .map(|i| {
            let v = (100.0 + 40.0 * rng.next()) / 3.6;
            let time_s: Vec<f64> = (0..n).map(|k| k as f64 / FS_HZ).collect();
            let position_m: Vec<f64> = time_s.iter().map(|t| v * (t - 4.0)).collect();
            let accel_mps2 = position_m
                .iter()
                .map(|x| (0.7 * x).sin() + 0.3 * (2.3 * x).cos() + 0.1 * (rng.next() - 0.5))
                .collect();
            PassRecording {
                id: format!("pass{i}"),
                file: format!("pass{i}.parquet"),
                label: None,
                rows: (1..=n).collect(),
                time_s,
                accel_mps2,
                position_m,
                time_column: "time_s".into(),
                accel_column: "acc_mps2".into(),
                position_column: Some("x_m".into()),
                units: AccelUnits::Mps2,
            }
        })
        .collect()
}

struct Setup {
    grid: PositionGrid,
    plan: CwtPlan,
    settings: ResampleSettings,
    baseline: Vec<PassRecording>,
    tests: Vec<PassRecording>,
}

fn setup(baseline: usize, tests: usize) -> Setup {
    let step = 1.0 / 24.0;
    let grid = PositionGrid::try_new(0.0, SPAN_M, 3.0 * 50.0 * step, step).expect("grid");
    let scales: Vec<f64> = (10..=50).map(f64::from).collect();
    let plan = CwtPlan::try_new(
        &scales,
        grid.len,
        Discretisation::Sampled,
        driveby::wavelet::Precision::F64,
    )
    .expect("plan");
    Setup {
        grid,
        plan,
        settings: ResampleSettings {
            smallest_scale: 10.0,
            max_gap_s: None,
        },
        baseline: fleet(baseline, 1),
        tests: fleet(tests, 2),
    }
}

/// The passes on the grid, concatenated (parallel over passes).
fn resample_all(s: &Setup, passes: &[PassRecording]) -> Vec<f64> {
    let grids: Vec<Vec<f64>> = passes
        .par_iter()
        .map(|p| {
            resample_pass(p, &s.grid, &s.settings)
                .expect("a valid recording")
                .signal
        })
        .collect();
    grids.concat()
}

/// The whole pipeline; returns the number of detections (kept from the optimiser).
fn pipeline(s: &Setup, backend: &dyn CwtBackend) -> usize {
    let baseline = resample_all(s, &s.baseline);
    let tests = resample_all(s, &s.tests);
    let r = score(
        &s.plan,
        &s.grid,
        &baseline,
        &tests,
        backend,
        0.05,
        NullRule::LeaveOneOut,
    )
    .expect("scores");
    r.tests.iter().filter(|t| t.detected).count()
}

fn detect(c: &mut Criterion) {
    let s = setup(100, 1000);
    let cpu = CpuCwt::new();
    let mut group = c.benchmark_group("detect");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(20));
    group.bench_function("1000_vs_100_all_cores", |b| {
        b.iter(|| black_box(pipeline(&s, &cpu)))
    });
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("a 1-thread pool");
    group.bench_function("1000_vs_100_1thread", |b| {
        b.iter(|| one.install(|| black_box(pipeline(&s, &cpu))))
    });
    group.bench_function("resample_1100_all_cores", |b| {
        b.iter(|| black_box(resample_all(&s, &s.baseline).len() + resample_all(&s, &s.tests).len()))
    });
    let baseline = resample_all(&s, &s.baseline);
    let tests = resample_all(&s, &s.tests);
    group.bench_function("score_1000_vs_100_all_cores", |b| {
        b.iter(|| {
            let r = score(
                &s.plan,
                &s.grid,
                &baseline,
                &tests,
                &cpu,
                0.05,
                NullRule::LeaveOneOut,
            )
            .expect("scores");
            black_box(r.threshold)
        })
    });
    group.finish();
}

fn detect_gpu(c: &mut Criterion) {
    let selection = match select_backend(BackendChoice::Gpu) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("detect_gpu: skipped ({e})");
            return;
        }
    };
    let s = setup(100, 1000);
    let plan = CwtPlan::try_new(
        s.plan.scales(),
        s.grid.len,
        Discretisation::Sampled,
        selection.backend.precision(),
    )
    .expect("plan");
    let baseline = resample_all(&s, &s.baseline);
    let tests = resample_all(&s, &s.tests);
    let mut group = c.benchmark_group("detect_gpu");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(10));
    group.bench_function("score_1000_vs_100", |b| {
        b.iter(|| {
            let r = score(
                &plan,
                &s.grid,
                &baseline,
                &tests,
                selection.backend.as_ref(),
                0.05,
                NullRule::LeaveOneOut,
            )
            .expect("scores");
            black_box(r.threshold)
        })
    });
    group.finish();
}

fn detect_ci(c: &mut Criterion) {
    let s = setup(20, 100);
    let cpu = CpuCwt::new();
    let mut group = c.benchmark_group("detect_ci");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(1));
    group.bench_function("100_vs_20", |b| b.iter(|| black_box(pipeline(&s, &cpu))));
    group.finish();
}

criterion_group!(benches, detect_ci, detect, detect_gpu);
criterion_main!(benches);
