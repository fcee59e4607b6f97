//! Standard normal draws: the unit noise every Monte Carlo realisation starts from.
//!
//! `noise/unit_noise_reach` draws what one bowe2015 realisation draws: two unit-noise
//! signals (baseline and damaged) of N = 2272 samples over the reach of the window (samples
//! 560..1720, the 1 160 that a CWT coefficient of the window or the scan reads;
//! `noise::fill_unit_noise_over`). `noise/standard_normals` fills 10⁵ normals from one
//! stream. Throughput counts normals drawn.
//!
//! ```sh
//! cargo bench --bench noise
//! ```

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use driveby::noise::stream::{Purpose, fill_unit_noise_over, slot_stream, standard_normals};

fn noise(c: &mut Criterion) {
    let mut g = c.benchmark_group("noise");
    let (n, reach) = (2272usize, 560usize..1720);
    g.throughput(Throughput::Elements(2 * reach.len() as u64));
    let mut out = vec![0.0; n];
    let mut realisation = 0u64;
    g.bench_function("unit_noise_reach", |b| {
        b.iter(|| {
            realisation += 1;
            for purpose in [Purpose::BaselineNoise, Purpose::DamagedNoise] {
                fill_unit_noise_over(2015, purpose, realisation, 0, &mut out, reach.clone());
                black_box(&out);
            }
        })
    });
    let mut z = vec![0.0; 100_000];
    g.throughput(Throughput::Elements(z.len() as u64));
    g.bench_function("standard_normals", |b| {
        b.iter(|| {
            standard_normals(&mut slot_stream(1, Purpose::DamagedNoise, 0, 0), &mut z);
            black_box(&z);
        })
    });
    g.finish();
}

criterion_group!(benches, noise);
criterion_main!(benches);
