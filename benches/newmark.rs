//! Newmark pass benchmarks (STYLE.md §H): one paper pass on one core, and an ensemble of 32
//! passes (32 damage levels) on all cores with rayon against the same 32 run sequentially —
//! the baseline in the same run.
//!
//! `cargo bench --bench newmark -- newmark_ci` runs the short CI group only.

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

criterion_group!(benches, newmark_ci, newmark);
criterion_main!(benches);
