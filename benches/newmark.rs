//! Newmark pass benchmarks (STYLE.md §H): one paper pass on one core, and an ensemble of 32
//! passes (32 damage levels) on all cores with rayon against the same 32 run sequentially —
//! the baseline in the same run.
//!
//! `cargo bench --bench newmark -- newmark_ci` runs the short CI group only;
//! `-- variability` the pass costs of robustness studies (issue 9).

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use driveby::model::{Damage, ModelParams};
use driveby::solver::simulate_pass;
use rayon::prelude::*;

/// 32 damage levels α ∈ [0, 0.31] in the paper's elements 22 and 23.
fn damage_levels() -> Vec<Damage> {
    (0..32)
        .map(|k| Damage::single(0.01 * k as f64, &[22, 23]))
        .collect()
}

fn one_pass(model: &ModelParams, damage: &Damage) -> usize {
    simulate_pass(model, damage).expect("paper pass runs").len()
}

/// Nanoseconds this thread has run on a CPU (`/proc/thread-self/schedstat`, first field).
fn thread_cpu_ns() -> u64 {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").expect("schedstat (Linux)");
    s.split_whitespace()
        .next()
        .and_then(|v| v.parse().ok())
        .expect("schedstat field 1")
}

fn newmark_ci(c: &mut Criterion) {
    let model = ModelParams::default();
    let healthy = Damage::none();
    let mut g = c.benchmark_group("newmark_ci");
    g.measurement_time(Duration::from_secs(1)).sample_size(10);
    g.bench_function("paper_pass_1core", |b| {
        b.iter(|| one_pass(black_box(&model), black_box(&healthy)))
    });
    g.finish();
}

fn newmark(c: &mut Criterion) {
    let model = ModelParams::default();
    let levels = damage_levels();
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("1-thread pool");
    let mut g = c.benchmark_group("newmark");
    g.sample_size(10);
    g.bench_function("paper_pass_1core", |b| {
        b.iter(|| one.install(|| one_pass(black_box(&model), &Damage::none())))
    });
    // On-CPU time of the measuring thread (the pool's one worker), from
    // /proc/thread-self/schedstat (field 1: ns on CPU; Linux sched docs), so that the other
    // builders' load on the shared machine does not count (it still slows caches).
    g.bench_function("paper_pass_1core_cpu", |b| {
        b.iter_custom(|iters| {
            one.install(|| {
                let t0 = thread_cpu_ns();
                for _ in 0..iters {
                    black_box(one_pass(black_box(&model), &Damage::none()));
                }
                Duration::from_nanos(thread_cpu_ns() - t0)
            })
        })
    });
    g.bench_function("ensemble32_sequential", |b| {
        b.iter(|| levels.iter().map(|d| one_pass(&model, d)).sum::<usize>())
    });
    g.bench_function("ensemble32_rayon_all_cores", |b| {
        b.iter(|| {
            levels
                .par_iter()
                .map(|d| one_pass(&model, d))
                .sum::<usize>()
        })
    });
    g.finish();
}

/// On-CPU time of `iters` calls of `f` on `pool`'s one worker (see `paper_pass_1core_cpu`).
fn on_cpu(pool: &rayon::ThreadPool, iters: u64, f: impl Fn() -> usize + Sync) -> Duration {
    pool.install(|| {
        let t0 = thread_cpu_ns();
        for _ in 0..iters {
            black_box(f());
        }
        Duration::from_nanos(thread_cpu_ns() - t0)
    })
}

/// The variability ensemble's pass costs (issue 9), on-CPU time of one thread: the paper
/// pass and a 3-car train's; four passes over four rail profiles stepped together against the
/// same four one at a time; eight passes at distinct speeds on a 1-thread and a 2-thread pool.
fn variability(c: &mut Criterion) {
    use driveby::model::profile::RailProfile;
    use driveby::noise::irregularity::{TrackSpectrum, WavelengthBand, realise};
    use driveby::noise::stream::{Purpose, slot_stream};
    use driveby::solver::{simulate_pass_over, simulate_passes_over};

    let paper = ModelParams::default();
    let mut train = paper.clone();
    train.train.cars = 3;
    let (before, after) = train.required_margins_m(train.simulation.speed_mps);
    train.track.margin_before_m = train.track.margin_before_m.max(before.ceil());
    train.track.margin_after_m = train.track.margin_after_m.max(after.ceil());
    let profiles: Vec<RailProfile> = (0..4)
        .map(|r| {
            realise(
                &TrackSpectrum::Fra(5),
                &WavelengthBand::default(),
                -paper.track.margin_before_m - 1.0,
                paper.span_m() + paper.track.margin_after_m + 1.0,
                1.0,
                &mut slot_stream(1, Purpose::TrackProfile, r, 0),
            )
        })
        .collect();
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("1-thread pool");
    let two = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .expect("2-thread pool");
    let none = Damage::none();
    let mut g = c.benchmark_group("variability");
    g.sample_size(10);
    g.bench_function("paper_pass_1core_cpu", |b| {
        b.iter_custom(|n| on_cpu(&one, n, || one_pass(&paper, &none)))
    });
    g.bench_function("train3_pass_1core_cpu", |b| {
        b.iter_custom(|n| on_cpu(&one, n, || one_pass(&train, &none)))
    });
    g.bench_function("profiles4_separate_1core_cpu", |b| {
        b.iter_custom(|n| {
            on_cpu(&one, n, || {
                profiles
                    .iter()
                    .map(|p| simulate_pass_over(&paper, &none, p).expect("pass").len())
                    .sum()
            })
        })
    });
    g.bench_function("profiles4_together_1core_cpu", |b| {
        b.iter_custom(|n| {
            on_cpu(&one, n, || {
                simulate_passes_over(&paper, &none, &profiles)
                    .expect("passes")
                    .len()
            })
        })
    });
    let speeds: Vec<ModelParams> = (0..8)
        .map(|k| {
            let mut m = paper.clone();
            m.simulation.speed_mps = (115.0 + 1.5 * k as f64) / 3.6;
            m
        })
        .collect();
    let ensemble = |m: &[ModelParams]| m.par_iter().map(|m| one_pass(m, &none)).sum::<usize>();
    g.bench_function("speeds8_1thread", |b| {
        b.iter(|| one.install(|| ensemble(&speeds)))
    });
    g.bench_function("speeds8_2threads", |b| {
        b.iter(|| two.install(|| ensemble(&speeds)))
    });
    g.finish();
}

criterion_group!(benches, newmark_ci, newmark, variability);
criterion_main!(benches);
