//! Driveby CPU CWT throughput for `benches/compare_cwt.py`: one line of JSON per run.
//!
//! `cargo run --release --example cwt_throughput -- N SCALES BATCH THREADS BITS REPS [OUT]`
//! with SCALES `int` (41 integer scales 10..50) or a count of log-spaced scales 10..50,
//! BITS 32 or 64 (the arithmetic), OUT 64 (default: `transform`, f64 coefficients) or 32
//! (`transform_f32`, f32 coefficients). Prints the best of REPS timed runs (after one untimed warm-up that also
//! builds the plan's cached spectra), `sampled` discretisation.

use std::time::Instant;

use driveby::wavelet::{CpuCwt, CwtBackend, CwtPlan, Discretisation, Precision, ScaleSpec};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let arg = |i: usize, d: &str| args.get(i).cloned().unwrap_or_else(|| d.to_string());
    let n: usize = arg(0, "4096").parse().expect("N");
    let scales_arg = arg(1, "int");
    let batch: usize = arg(2, "100").parse().expect("BATCH");
    let threads: usize = arg(3, "1").parse().expect("THREADS");
    let bits: u32 = arg(4, "32").parse().expect("BITS");
    let reps: usize = arg(5, "3").parse().expect("REPS");
    let out_bits: u32 = arg(6, "64").parse().expect("OUT");
    let spec = if scales_arg == "int" {
        ScaleSpec::Range {
            start: 10.0,
            end: 50.0,
            step: 1.0,
        }
    } else {
        ScaleSpec::LogSpaced {
            start: 10.0,
            end: 50.0,
            count: scales_arg.parse().expect("SCALES"),
        }
    };
    let scales = spec.resolve(1.0).expect("scales");
    let precision = if bits == 32 {
        Precision::F32
    } else {
        Precision::F64
    };
    let plan = CwtPlan::try_new(&scales, n, Discretisation::Sampled, precision).expect("plan");
    let mut state: u64 = 1;
    let x: Vec<f64> = (0..n * batch)
        .map(|_| {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        })
        .collect();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool");
    let cpu = CpuCwt::new();
    let len = batch * scales.len() * n;
    let (mut wide, mut narrow) = if out_bits == 32 {
        (Vec::new(), vec![0.0f32; len])
    } else {
        (vec![0.0f64; len], Vec::new())
    };
    let mut once = || {
        if out_bits == 32 {
            cpu.transform_f32(&plan, &x, 0..n, &mut narrow)
        } else {
            cpu.transform(&plan, &x, 0..n, &mut wide)
        }
        .expect("transform")
    };
    let best = pool.install(|| {
        once();
        (0..reps)
            .map(|_| {
                let t = Instant::now();
                once();
                t.elapsed().as_secs_f64()
            })
            .fold(f64::INFINITY, f64::min)
    });
    let coefs = (batch * scales.len() * n) as f64;
    println!(
        "{{\"n\": {n}, \"scales\": {}, \"batch\": {batch}, \"threads\": {threads}, \"bits\": {bits}, \"out_bits\": {out_bits}, \"seconds\": {best}, \"coef_per_s\": {}}}",
        scales.len(),
        coefs / best
    );
}
