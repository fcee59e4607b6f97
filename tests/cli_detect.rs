//! `driveby detect` through the built binary, on recordings made from `driveby simulate`
//! passes: the detection and false-alarm rates against what the study engine predicts and
//! what the conformal null guarantees, a fleet at scattered speeds with GNSS-like positions,
//! the files written, and the bad-recording contract (every problem named with the file, the
//! column, the row and the rule; exit code 1; nothing written).

use std::path::{Path, PathBuf};
use std::process::Output;

use arrow_array::{Array, BooleanArray, Float64Array, Int64Array, RecordBatch, StringArray};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{RngCore, SeedableRng};
use sha2::{Digest, Sha256};

use driveby::noise::stream::standard_normals;
use driveby::output::{Column, Table};

use crate::common::{data, driveby};

/// Span of the paper's bridge, m (74 elements × 0.2725 m).
const SPAN_M: f64 = 20.165;
/// Centre of the paper's damage, elements 22–23: (21 + 23)/2 × 0.2725 m.
const DAMAGE_X_M: f64 = 5.995;

fn run(args: &[&str]) -> Output {
    driveby().args(args).output().expect("spawn driveby")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn batches(path: &Path) -> Vec<RecordBatch> {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    ParquetRecordBatchReaderBuilder::try_new(file)
        .expect("parquet reader")
        .build()
        .expect("build reader")
        .map(|b| b.expect("batch"))
        .collect()
}

/// Column `name` of a Parquet file, read as arrays of type `A`, each value through `get`.
fn column<A: Array + 'static, T>(path: &Path, name: &str, get: impl Fn(&A, usize) -> T) -> Vec<T> {
    let mut out = Vec::new();
    for b in batches(path) {
        let a = b
            .column_by_name(name)
            .unwrap_or_else(|| panic!("{}: no column {name}", path.display()));
        let a = a
            .as_any()
            .downcast_ref::<A>()
            .unwrap_or_else(|| panic!("column {name} has type {}", a.data_type()));
        out.extend((0..a.len()).map(|i| get(a, i)));
    }
    out
}

fn f64s(path: &Path, name: &str) -> Vec<f64> {
    column(path, name, |a: &Float64Array, i| a.value(i))
}

fn i64s(path: &Path, name: &str) -> Vec<i64> {
    column(path, name, |a: &Int64Array, i| a.value(i))
}

fn strs(path: &Path, name: &str) -> Vec<String> {
    column(path, name, |a: &StringArray, i| a.value(i).to_string())
}

fn bools(path: &Path, name: &str) -> Vec<bool> {
    column(path, name, |a: &BooleanArray, i| a.value(i))
}

/// A clean simulated pass: time, front bogie position and acceleration.
struct Clean {
    t: Vec<f64>,
    x: Vec<f64>,
    a: Vec<f64>,
}

impl Clean {
    /// Population standard deviation of the acceleration (the study's `std` reference).
    fn std(&self) -> f64 {
        let n = self.a.len() as f64;
        let m = self.a.iter().sum::<f64>() / n;
        (self.a.iter().map(|v| (v - m).powi(2)).sum::<f64>() / n).sqrt()
    }
}

/// `driveby simulate` at `speed_kmh` with time step `dt`, healthy or with damage `level` in
/// elements 22–23, in parallel for every case; the passes in order.
fn simulate(dir: &Path, cases: &[(f64, f64, Option<f64>)]) -> Vec<Clean> {
    std::thread::scope(|s| {
        let handles: Vec<_> = cases
            .iter()
            .enumerate()
            .map(|(i, &(speed, dt, damage))| {
                s.spawn(move || {
                    let out = dir.join(format!("clean_{i}.parquet"));
                    let (v, d) = (speed.to_string(), dt.to_string());
                    let mut args = vec!["simulate", "--speed-kmh", &v, "--dt", &d];
                    let level = damage.map(|l| l.to_string());
                    if let Some(l) = &level {
                        args.extend(["--damage-level", l, "--damage-elements", "22,23"]);
                    }
                    let o = run(&[args.as_slice(), &["--out", out.to_str().unwrap()]].concat());
                    assert!(o.status.success(), "simulate: {}", stderr(&o));
                    Clean {
                        t: f64s(&out, "time_s"),
                        x: f64s(&out, "front_bogie_x_m"),
                        a: f64s(&out, "front_bogie_acc_mps2"),
                    }
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    })
}

/// Standard normals from a seeded ChaCha8 stream.
fn normals(rng: &mut ChaCha8Rng, n: usize) -> Vec<f64> {
    let mut v = vec![0.0; n];
    standard_normals(rng, &mut v);
    v
}

/// A uniform draw in [0, 1).
fn uniform(rng: &mut ChaCha8Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64
}

/// One recorded pass: time, position, acceleration.
struct Recording {
    t: Vec<f64>,
    x: Vec<f64>,
    a: Vec<f64>,
}

/// Writes passes to one file with a `pass` column (labels `prefix0`, `prefix1`, …), the
/// acceleration in column `accel` divided by `per_unit`.
fn write_passes(path: &Path, prefix: &str, passes: &[Recording], accel: &str, per_unit: f64) {
    let mut label = Vec::new();
    let (mut t, mut x, mut a) = (Vec::new(), Vec::new(), Vec::new());
    for (i, p) in passes.iter().enumerate() {
        label.extend(std::iter::repeat_n(format!("{prefix}{i}"), p.t.len()));
        t.extend_from_slice(&p.t);
        x.extend_from_slice(&p.x);
        a.extend(p.a.iter().map(|v| v / per_unit));
    }
    Table::new()
        .with("pass", Column::Str(label))
        .with("time_s", Column::F64(t))
        .with("x_m", Column::F64(x))
        .with(accel, Column::F64(a))
        .write(path)
        .unwrap();
}

/// The binomial pmf of `m` trials at success probability `q`.
fn binomial_pmf(m: usize, q: f64) -> Vec<f64> {
    use statrs::function::factorial::ln_binomial;
    (0..=m)
        .map(|c| {
            if q <= 0.0 {
                f64::from(u8::from(c == 0))
            } else if q >= 1.0 {
                f64::from(u8::from(c == m))
            } else {
                (ln_binomial(m as u64, c as u64)
                    + c as f64 * q.ln()
                    + (m - c) as f64 * (1.0 - q).ln())
                .exp()
            }
        })
        .collect()
}

/// The distribution of the number of detections among `m` tested passes of one fleet whose
/// threshold is the k-th smallest of K draws from the null law with (sorted) sample
/// `null_sorted`: P(τ ≤ z_(j)) = P(Bin(K, j/n) ≥ k) = I_{j/n}(k, K − k + 1), and given τ the
/// count is Bin(m, q(τ)).
fn count_pmf(
    k: usize,
    big_k: usize,
    null_sorted: &[f64],
    q: impl Fn(f64) -> f64,
    m: usize,
) -> Vec<f64> {
    use statrs::function::beta::beta_reg;
    let n = null_sorted.len();
    let g = |p: f64| beta_reg(k as f64, (big_k - k + 1) as f64, p.clamp(0.0, 1.0));
    let mut pmf = vec![0.0; m + 1];
    for j in 1..=n {
        let w = g(j as f64 / n as f64) - g((j - 1) as f64 / n as f64);
        if w > 1e-15 {
            for (p, b) in pmf.iter_mut().zip(binomial_pmf(m, q(null_sorted[j - 1]))) {
                *p += w * b;
            }
        }
    }
    pmf
}

fn convolve(a: &[f64], b: &[f64]) -> Vec<f64> {
    let mut c = vec![0.0; a.len() + b.len() - 1];
    for (i, x) in a.iter().enumerate() {
        for (j, y) in b.iter().enumerate() {
            c[i + j] += x * y;
        }
    }
    c
}

/// The central interval of a count pmf holding all but `tail` on each side.
fn central(pmf: &[f64], tail: f64) -> (usize, usize) {
    let mut acc = 0.0;
    let mut lo = 0;
    for (c, p) in pmf.iter().enumerate() {
        if acc + p > tail {
            lo = c;
            break;
        }
        acc += p;
    }
    let mut acc = 0.0;
    let mut hi = pmf.len() - 1;
    for (c, p) in pmf.iter().enumerate().rev() {
        if acc + p > tail {
            hi = c;
            break;
        }
        acc += p;
    }
    (lo, hi)
}

/// The conformal rank k = ⌈(1 − α)(K + 1)⌉ of the threshold among K null draws.
fn rank(alpha: f64, big_k: usize) -> usize {
    let x = (1.0 - alpha) * (big_k as f64 + 1.0);
    (x - 1e-9).ceil() as usize
}

/// The count pmf of false alarms among `m` healthy passes of one fleet under the exact
/// conformal law: the threshold's null CDF F(τ) ~ Beta(k, K + 1 − k) (a uniform null).
fn false_alarm_pmf(k: usize, big_k: usize, m: usize) -> Vec<f64> {
    let grid: Vec<f64> = (1..=20_000).map(|j| j as f64 / 20_000.0).collect();
    count_pmf(k, big_k, &grid, |u| 1.0 - u, m)
}

/// The paper's scenario at 120 km/h with 10 % noise (the study's `std` reference) and 5 %
/// damage in elements 22–23, K = 39 baseline passes, recorded at 1 kHz (the solver's Δt is
/// 0.25 ms, the study's 1.25 ms) with a random clock phase: R fleets, each its own baseline
/// and its own healthy and damaged tested passes. The study engine, run on the same scenario,
/// gives the indicators' laws under no damage and under damage; from them and the conformal
/// rank follows the distribution of the number of detections (the threshold of each fleet is
/// the k-th of its K null indicators), and the pooled counts of detect must lie in its central
/// 99 % — and the false alarms in the exact conformal law's, at the requested rate.
#[test]
fn detect_flags_recorded_passes_at_the_rate_the_study_engine_predicts() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (level, noise, big_k, fleets, m) = (0.05, 0.10, 39usize, 6usize, 60usize);
    let (dt_solver, dt_study, fs) = (0.000_25, 0.001_25, 1000.0);
    let clean = simulate(
        d,
        &[
            (120.0, dt_solver, None),
            (120.0, dt_solver, Some(level)),
            (120.0, dt_study, None),
            (120.0, dt_study, Some(level)),
        ],
    );
    // The same white-noise density in the band as the study's: σ² Δt equal, σ_rec =
    // ε · std(clean at the study's Δt) · √(f_s · Δt_study).
    let sigma = |study_pass: &Clean| noise * study_pass.std() * (fs * dt_study).sqrt();
    let (sigma_h, sigma_d) = (sigma(&clean[2]), sigma(&clean[3]));

    // The study engine's indicators for the scenario.
    let study = d.join("study.toml");
    std::fs::write(
        &study,
        format!(
            "name = \"predict\"\nseed = 11\nrealisations = 3000\nnull_pairs = 100\n\
             baseline_passes = {big_k}\nspeeds_kmh = [120]\n\
             [damage]\nlevels = [0.0, {level}]\nelements = [22, 23]\n\
             [noise]\nlevels = [{noise}]\nreference = \"std\"\n\
             [wavelet]\nbackend = \"cpu\"\n[scan]\nenabled = false\n\
             [outputs]\nrealisations = true\nsignals = false\nplots = false\nscalograms = []\n"
        ),
    )
    .unwrap();
    let results = d.join("study");
    let o = run(&[
        "run",
        study.to_str().unwrap(),
        "--out",
        results.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "study: {}", stderr(&o));
    let scenario_level = f64s(&results.join("detectability.parquet"), "damage_level");
    let real = results.join("realisations.parquet");
    let (sc, di) = (i64s(&real, "scenario"), f64s(&real, "di"));
    let of_level = |l: f64| -> Vec<f64> {
        let mut v: Vec<f64> = sc
            .iter()
            .zip(&di)
            .filter(|(s, _)| scenario_level[**s as usize] == l)
            .map(|(_, d)| *d)
            .collect();
        v.sort_by(f64::total_cmp);
        v
    };
    let (null_di, damaged_di) = (of_level(0.0), of_level(level));

    // The recordings and detect, fleet by fleet.
    let record = |c: &Clean, sigma: f64, rng: &mut ChaCha8Rng| -> Recording {
        let phase = (rng.next_u64() % 4) as usize;
        let idx: Vec<usize> = (phase..c.t.len()).step_by(4).collect();
        let z = normals(rng, idx.len());
        Recording {
            t: idx.iter().map(|&i| c.t[i]).collect(),
            x: idx.iter().map(|&i| c.x[i]).collect(),
            a: idx
                .iter()
                .zip(&z)
                .map(|(&i, z)| c.a[i] + sigma * z)
                .collect(),
        }
    };
    let mut rng = ChaCha8Rng::seed_from_u64(14);
    let (mut alarms, mut detections, mut located) = (0usize, 0usize, Vec::new());
    let mut thresholds = Vec::new();
    for f in 0..fleets {
        let base: Vec<Recording> = (0..big_k)
            .map(|_| record(&clean[0], sigma_h, &mut rng))
            .collect();
        let healthy: Vec<Recording> = (0..m)
            .map(|_| record(&clean[0], sigma_h, &mut rng))
            .collect();
        let damaged: Vec<Recording> = (0..m)
            .map(|_| record(&clean[1], sigma_d, &mut rng))
            .collect();
        let (b, h, dm) = (
            d.join(format!("base_{f}.parquet")),
            d.join(format!("healthy_{f}.parquet")),
            d.join(format!("damaged_{f}.csv")),
        );
        write_passes(&b, "b", &base, "acc_mps2", 1.0);
        write_passes(&h, "h", &healthy, "acc_mps2", 1.0);
        write_passes(&dm, "d", &damaged, "acc_mps2", 1.0);
        let out = d.join(format!("detect_{f}"));
        let o = run(&[
            "detect",
            "--baseline",
            b.to_str().unwrap(),
            "--test",
            h.to_str().unwrap(),
            dm.to_str().unwrap(),
            "--position-column",
            "x_m",
            "--bridge-start-m",
            "0",
            "--bridge-end-m",
            &SPAN_M.to_string(),
            "--margin-m",
            "11.4",
            "--backend",
            "cpu",
            "--maps",
            "none",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "detect: {}", stderr(&o));
        let table = out.join("detect.parquet");
        let (pass, detected) = (strs(&table, "pass"), bools(&table, "detected"));
        let (p_value, x_hat) = (f64s(&table, "p_value"), f64s(&table, "x_hat_m"));
        assert_eq!(pass.len(), 2 * m);
        for i in 0..pass.len() {
            assert_eq!(
                detected[i],
                p_value[i] <= 0.05,
                "{}: p = {}",
                pass[i],
                p_value[i]
            );
            if pass[i].contains("#h") {
                alarms += usize::from(detected[i]);
            } else if detected[i] {
                detections += 1;
                located.push((x_hat[i] - DAMAGE_X_M).abs());
            }
        }
        assert_eq!(f64s(&out.join("null.parquet"), "di").len(), big_k);
        thresholds.push(f64s(&table, "threshold")[0]);
    }

    // Given each fleet's threshold τ, the counts are binomial with the study engine's
    // exceedance probabilities P(DI > τ): a check of detect's indicators against the study's,
    // free of the thresholds' own randomness.
    let exceed = |sample: &[f64], tau: f64| {
        sample.iter().filter(|&&d| d > tau).count() as f64 / sample.len() as f64
    };
    for (what, sample, observed) in [
        ("damaged", &damaged_di, detections),
        ("healthy", &null_di, alarms),
    ] {
        let pmf = thresholds
            .iter()
            .map(|&tau| binomial_pmf(m, exceed(sample, tau)))
            .reduce(|a, b| convolve(&a, &b))
            .unwrap();
        let (lo, hi) = central(&pmf, 0.005);
        let mean: f64 = thresholds
            .iter()
            .map(|&t| m as f64 * exceed(sample, t))
            .sum();
        eprintln!(
            "{what}, given the fleets' thresholds: {observed}, predicted {mean:.1} (99 %: {lo}..={hi})"
        );
        assert!(
            (lo..=hi).contains(&observed),
            "{what}: {observed} detections given the thresholds {thresholds:?}, outside the \
             study engine's 99 % range {lo}..={hi} (mean {mean:.1})"
        );
    }

    let k = rank(0.05, big_k);
    let per_fleet = count_pmf(
        k,
        big_k,
        &null_di,
        |tau| damaged_di.iter().filter(|&&d| d > tau).count() as f64 / damaged_di.len() as f64,
        m,
    );
    let pooled = (1..fleets).fold(per_fleet.clone(), |acc, _| convolve(&acc, &per_fleet));
    let (lo, hi) = central(&pooled, 0.005);
    let trials = fleets * m;
    let predicted: f64 = pooled
        .iter()
        .enumerate()
        .map(|(c, p)| c as f64 * p)
        .sum::<f64>();
    eprintln!(
        "damaged: {detections}/{trials} detected; the study engine predicts {:.1} (99 %: {lo}..={hi})",
        predicted
    );
    assert!(
        (lo..=hi).contains(&detections),
        "{detections} of {trials} damaged passes detected, outside the predicted 99 % range \
         {lo}..={hi} (mean {predicted:.1})"
    );
    let far = false_alarm_pmf(k, big_k, m);
    let pooled = (1..fleets).fold(far.clone(), |acc, _| convolve(&acc, &far));
    let (lo, hi) = central(&pooled, 0.005);
    let exact = (big_k + 1 - k) as f64 / (big_k + 1) as f64;
    eprintln!(
        "healthy: {alarms}/{trials} false alarms; conformal rate {exact:.4} ≤ 0.05 (99 %: {lo}..={hi})"
    );
    assert!(
        (lo..=hi).contains(&alarms),
        "{alarms} false alarms among {trials} healthy passes, outside {lo}..={hi}"
    );
    // Localisation: the study's noise-free estimate is the grid sample at 6.29 m (0.3 m from
    // the damage centre); most detections lie within a metre of it.
    located.sort_by(f64::total_cmp);
    let median = located[located.len() / 2];
    eprintln!("median |x̂ − x_damage| of the detections: {median:.3} m");
    assert!(median < 1.0, "median localisation error {median} m");
}

/// The clean pass `c` as a recorder at `fs` Hz with clock phase `phase` s sees it: the
/// solver's signal interpolated (Catmull–Rom) at the recorder's times.
fn resample_clean(c: &Clean, fs: f64, phase: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let dt = c.t[1] - c.t[0];
    let n = ((c.t[c.t.len() - 1] - c.t[0] - phase) * fs).floor() as usize;
    let at = |v: &[f64], t: f64| {
        let u = (t - c.t[0]) / dt;
        let k = (u.floor() as usize).min(v.len() - 2);
        let mu = u - k as f64;
        let p = |i: isize| v[(k as isize + i).clamp(0, v.len() as isize - 1) as usize];
        let (p0, p1, p2, p3) = (p(-1), p(0), p(1), p(2));
        0.5 * (2.0 * p1
            + mu * ((p2 - p0)
                + mu * ((2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3) + mu * (3.0 * (p1 - p2) + p3 - p0))))
    };
    let t: Vec<f64> = (0..n).map(|i| c.t[0] + phase + i as f64 / fs).collect();
    let x = t.iter().map(|&ti| at(&c.x, ti)).collect();
    let a = t.iter().map(|&ti| at(&c.a, ti)).collect();
    (t, x, a)
}

/// A fleet at scattered speeds (uniform over 118–122 km/h), recorded at 1.2 kHz from a
/// solver at 4 kHz, with 1 % noise, accelerations in g, and positions like a GNSS receiver's:
/// fixes at 10 Hz with a 5 cm bias per pass and 10 cm jitter per fix, linearly interpolated.
/// The baseline is one CSV file per pass; the tested passes (healthy, and with 30 % damage)
/// one Parquet file with a `pass` column. No study prediction exists for scattered speeds
/// (the study engine does not run its `[variability]` section yet), so: the false alarms must
/// lie in the exact conformal law's 99 % range at the requested rate, the damaged passes must
/// be detected with a 95 % lower confidence bound above 0.8 (measured: 40 of 40), and three
/// in four located within a metre of the damage (measured: 33 of 40; the other 7 peak at
/// 17.4 m, at a lower scale, where the damaged bridge's changed dynamics differ most from a
/// fleet at other speeds); and the files written (maps of the detected passes, manifest
/// hashes) are checked.
#[test]
fn detect_on_a_fleet_at_scattered_speeds_with_gnss_positions() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (big_k, m, level) = (40usize, 40usize, 0.3);
    let healthy_speeds: Vec<f64> = (0..12)
        .map(|i| 118.0 + 4.0 * (i as f64 + 0.5) / 12.0)
        .collect();
    let damaged_speeds: Vec<f64> = (0..6)
        .map(|i| 118.0 + 4.0 * (i as f64 + 0.5) / 6.0)
        .collect();
    let cases: Vec<(f64, f64, Option<f64>)> = healthy_speeds
        .iter()
        .map(|&v| (v, 0.000_25, None))
        .chain(damaged_speeds.iter().map(|&v| (v, 0.000_25, Some(level))))
        .collect();
    let clean = simulate(d, &cases);
    let (pool_h, pool_d) = clean.split_at(healthy_speeds.len());
    let fs = 1200.0;
    let mut rng = ChaCha8Rng::seed_from_u64(2015);
    let mut record = |pool: &[Clean]| -> Recording {
        let c = &pool[(rng.next_u64() % pool.len() as u64) as usize];
        let (t, x, a) = resample_clean(c, fs, uniform(&mut rng) / fs);
        let z = normals(&mut rng, t.len());
        let sigma = 0.01 * c.std();
        // GNSS: fixes every 0.1 s, bias + jitter, linearly interpolated between fixes.
        let fixes = (t[t.len() - 1] / 0.1).ceil() as usize + 2;
        let bias = 0.05 * normals(&mut rng, 1)[0];
        let jitter = normals(&mut rng, fixes);
        let fix_x: Vec<f64> = (0..fixes)
            .map(|j| {
                let tj = j as f64 * 0.1;
                c.x[0] + (c.x[1] - c.x[0]) / (c.t[1] - c.t[0]) * tj + bias + 0.1 * jitter[j]
            })
            .collect();
        let gnss = t
            .iter()
            .map(|&ti| {
                let j = (ti / 0.1).floor() as usize;
                let w = ti / 0.1 - j as f64;
                (1.0 - w) * fix_x[j] + w * fix_x[j + 1]
            })
            .collect();
        let _ = x;
        Recording {
            t,
            x: gnss,
            a: a.iter().zip(&z).map(|(a, z)| a + sigma * z).collect(),
        }
    };
    let mut baseline_files = Vec::new();
    for i in 0..big_k {
        let p = d.join(format!("base_{i:02}.csv"));
        let r = record(pool_h);
        Table::new()
            .with("time_s", Column::F64(r.t.clone()))
            .with("x_m", Column::F64(r.x.clone()))
            .with(
                "acc_g",
                Column::F64(r.a.iter().map(|a| a / 9.80665).collect()),
            )
            .write(&p)
            .unwrap();
        baseline_files.push(p);
    }
    let mut tested: Vec<Recording> = (0..m).map(|_| record(pool_h)).collect();
    tested.extend((0..m).map(|_| record(pool_d)));
    let tests = d.join("tested.parquet");
    write_passes(&tests, "", &tested, "acc_g", 9.80665);

    let out = d.join("detect");
    let mut args: Vec<String> = vec!["detect".into(), "--baseline".into()];
    args.extend(baseline_files.iter().map(|p| p.display().to_string()));
    args.extend(
        [
            "--test",
            tests.to_str().unwrap(),
            "--position-column",
            "x_m",
            "--bridge-start-m",
            "0",
            "--bridge-end-m",
            &SPAN_M.to_string(),
            "--backend",
            "cpu",
            "--maps",
            "detected",
            "--out",
            out.to_str().unwrap(),
        ]
        .map(String::from),
    );
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    let o = run(&refs);
    assert!(o.status.success(), "detect: {}", stderr(&o));

    let table = out.join("detect.parquet");
    let detected = bools(&table, "detected");
    let x_hat = f64s(&table, "x_hat_m");
    let label = strs(&table, "pass_label");
    assert_eq!(label, (0..2 * m).map(|i| i.to_string()).collect::<Vec<_>>());
    let alarms = detected[..m].iter().filter(|&&d| d).count();
    let k = rank(0.05, big_k);
    let far = false_alarm_pmf(k, big_k, m);
    let (lo, hi) = central(&far, 0.005);
    eprintln!("scattered speeds: {alarms}/{m} false alarms (99 %: {lo}..={hi})");
    assert!(
        (lo..=hi).contains(&alarms),
        "{alarms} false alarms, outside {lo}..={hi}"
    );
    let hits = detected[m..].iter().filter(|&&d| d).count();
    let (pod_low, _) = driveby::detect::stats::clopper_pearson(hits as u64, m as u64, 0.95);
    let errors: Vec<f64> = (m..2 * m)
        .filter(|&i| detected[i])
        .map(|i| (x_hat[i] - DAMAGE_X_M).abs())
        .collect();
    let near = errors.iter().filter(|&&e| e <= 1.0).count();
    eprintln!(
        "scattered speeds: {hits}/{m} damaged detected (95 % lower bound {pod_low:.3}), {near} \
         located within 1 m"
    );
    assert!(pod_low > 0.8, "{hits}/{m} damaged passes detected");
    assert!(
        4 * near >= 3 * errors.len(),
        "localisation errors {errors:?}"
    );

    // The files: speeds and sampling as recorded, maps for the detected passes only.
    let speed = f64s(&table, "speed_kmh");
    // The speeds as fitted through the GNSS positions (10 cm jitter over a 0.6 s crossing is
    // about 0.8 km/h): within 1.5 km/h of the simulated range.
    assert!(
        speed.iter().all(|v| (116.5..=123.5).contains(v)),
        "{speed:?}"
    );
    let rate = f64s(&table, "sampling_rate_hz");
    assert!(rate.iter().all(|r| (r - fs).abs() < 1e-6 * fs), "{rate:?}");
    let map_file = strs(&table, "map_file");
    let di = f64s(&table, "di");
    for i in 0..2 * m {
        assert_eq!(map_file[i].is_empty(), !detected[i], "row {i}");
        if detected[i] {
            let map = out.join(&map_file[i]);
            let diff = f64s(&map, "coefficient_diff");
            assert_eq!(diff.len(), 41 * 484);
            let max = diff.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            assert!(
                (max - di[i]).abs() <= 1e-9 * di[i],
                "row {i}: {max} vs {}",
                di[i]
            );
            let png = map.with_extension("png");
            assert!(
                std::fs::metadata(&png).unwrap().len() > 10_000,
                "{}",
                png.display()
            );
        }
    }
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    let inputs = manifest["inputs"].as_array().unwrap();
    assert_eq!(inputs.len(), big_k + 1);
    let first = &inputs[0];
    let want: String = Sha256::digest(std::fs::read(&baseline_files[0]).unwrap())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    assert_eq!(first["sha256"], want.as_str());
    assert_eq!(first["units"], "g");
    assert_eq!(manifest["null"]["size"], big_k);
    assert_eq!(manifest["baseline_passes"], big_k);
    assert_eq!(inputs[big_k]["passes"].as_array().unwrap().len(), 2 * m);
}

/// The small fixtures' arguments (tests/data/recordings/make_fixtures.py): flag and value.
const FIXTURE_ARGS: [(&str, &str); 6] = [
    ("--bridge-start-m", "0"),
    ("--bridge-end-m", "4"),
    ("--margin-m", "1"),
    ("--grid-step-m", "0.1"),
    ("--scales", "4:8"),
    ("--false-alarm-rate", "0.25"),
];

/// [`FIXTURE_ARGS`] with the flags of `extra` (flag, value, flag, value, …) replaced.
fn fixture_args(extra: &[&str]) -> Vec<String> {
    let mut args: Vec<(String, String)> = FIXTURE_ARGS
        .iter()
        .map(|(f, v)| (f.to_string(), v.to_string()))
        .collect();
    for pair in extra.chunks(2) {
        match args.iter_mut().find(|(f, _)| f == pair[0]) {
            Some(slot) => slot.1 = pair[1].to_string(),
            None => args.push((pair[0].to_string(), pair[1].to_string())),
        }
    }
    args.into_iter().flat_map(|(f, v)| [f, v]).collect()
}

fn fixture(name: &str) -> String {
    data(name).display().to_string()
}

/// Runs detect on the three good baseline fixtures and `test`, with `extra` arguments, into a
/// fresh folder; returns the output and the folder (which must not exist on failure).
fn detect_fixture(test: &[String], extra: &[&str]) -> (Output, tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let mut args: Vec<String> = vec!["detect".into(), "--baseline".into()];
    args.extend((1..=3).map(|k| fixture(&format!("recordings/base_{k}.csv"))));
    args.push("--test".into());
    args.extend(test.iter().cloned());
    args.extend(["--position-column", "x_m"].map(String::from));
    args.extend(fixture_args(extra));
    args.extend(["--out".to_string(), out.display().to_string()]);
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    (run(&refs), dir, out)
}

/// Every bad recording is refused with exit code 1, a message naming the file (and column,
/// row and rule where a sample is at fault), and no output folder.
#[test]
fn bad_recordings_are_refused_naming_file_column_row_and_rule() {
    let bad = |f: &str| vec![fixture(&format!("bad_recordings/{f}"))];
    let cases: Vec<(Vec<String>, Vec<&str>, Vec<&str>)> = vec![
        (
            bad("nan.csv"),
            vec![],
            vec![
                "bad_recordings/nan.csv: column `acc_mps2`, row 37: sample NaN is not a finite number",
            ],
        ),
        (
            bad("text.csv"),
            vec![],
            vec!["bad_recordings/text.csv: column `acc_mps2`, row 12: `abc` is not a number"],
        ),
        (
            bad("time_backwards.csv"),
            vec![],
            vec![
                "time_backwards.csv: column `time_s`, row 50: time must increase from one sample \
                 to the next (row 49: 0.48 s), got 0.47 s",
            ],
        ),
        (
            bad("position_backwards.csv"),
            vec![],
            vec![
                "position_backwards.csv: column `x_m`, row 40: the position must never decrease \
                 (row 39: 0.8 m)",
                "got 0.6 m",
            ],
        ),
        (
            bad("gap.csv"),
            vec![],
            vec![
                "gap.csv: column `time_s`, row 42: the step from row 41 (0.4 s) is a gap longer \
                 than the limit, 0.032151 s",
                "got 0.1 s",
            ],
        ),
        (
            bad("gap.csv"),
            vec!["--max-gap-s", "0.05"],
            vec!["longer than the limit, 0.05 s (--max-gap-s)"],
        ),
        (
            bad("short.csv"),
            vec![],
            vec![
                "short.csv: does not cover the bridge and its margins: the grid needs positions \
                 from -1 m to 5 m (bridge 0 m to 4 m, margin 1 m), the pass runs from -3 m to 4.5 m",
            ],
        ),
        (
            bad("low_rate.csv"),
            vec![],
            vec!["low_rate.csv: sampled at 20 Hz", "needs at least 31.103"],
        ),
        (
            bad("in_g.csv"),
            vec![],
            vec![
                "mixed units:",
                "base_1.csv (column `acc_mps2`) is in m/s²",
                "in_g.csv (column `acc_g`) is in g",
            ],
        ),
        (
            bad("in_g.csv"),
            vec!["--units", "mps2"],
            vec!["column `acc_g` is in g by its name, but --units mps2 was given"],
        ),
        (
            bad("no_position.csv"),
            vec![],
            vec!["no_position.csv: no column `x_m` (available: time_s, acc_mps2)"],
        ),
        (
            bad("two_passes.csv"),
            vec![],
            vec!["two_passes.csv#2: does not cover the bridge"],
        ),
        (
            vec![fixture("recordings/base_1.csv")],
            vec![],
            vec![
                "base_1.csv (test) is the same recording as",
                "base_1.csv (baseline)",
            ],
        ),
        (
            vec![fixture("recordings/base_4.csv")],
            vec!["--false-alarm-rate", "0.05"],
            vec![
                "3 baseline passes are too few for a false-alarm rate of 0.05",
                "record at least 19 healthy passes, or raise --false-alarm-rate to at least 0.25",
            ],
        ),
        (
            vec![fixture("recordings/base_4.csv")],
            vec!["--null", "loo+pairs"],
            vec!["--null loo+pairs needs at least 100 baseline passes, got 3"],
        ),
        (
            vec![fixture("recordings/base_4.csv")],
            vec!["--false-alarm-rate", "1.5", "--scales", "1:8"],
            vec![
                "--false-alarm-rate: must be in (0, 1), got 1.5",
                "--scales: the smallest scale must be at least 2.074 grid samples",
            ],
        ),
        (
            vec![fixture("recordings/base_4.csv")],
            vec!["--bridge-end-m", "-2"],
            vec!["--bridge-end-m: must be after --bridge-start-m (0 m), got -2"],
        ),
        (
            vec![
                fixture("recordings/base_4.csv"),
                fixture("recordings/make_fixtures.py"),
            ],
            vec![],
            vec!["--test:", "make_fixtures.py: use .csv or .parquet files"],
        ),
    ];
    for (test, extra, wants) in &cases {
        let (o, _dir, out) = detect_fixture(test, extra);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{test:?} {extra:?}: {e}");
        for want in wants {
            assert!(
                e.contains(want),
                "{test:?} {extra:?}: expected `{want}` in\n{e}"
            );
        }
        assert!(
            !out.exists(),
            "{test:?} {extra:?}: {} was written",
            out.display()
        );
    }
    // Every problem at once: three bad files, three lines.
    let (o, _dir, _) = detect_fixture(
        &["nan.csv", "gap.csv", "short.csv"].map(|f| fixture(&format!("bad_recordings/{f}"))),
        &[],
    );
    let e = stderr(&o);
    assert!(
        e.contains("nan.csv")
            && e.contains("gap.csv")
            && e.contains("short.csv")
            && e.contains("(3 problems; nothing was written)"),
        "{e}"
    );
}

/// Positions from a constant speed (x = v·t) give exactly what the same positions from a
/// column give, with the bridge moved into that frame: the fixtures run from x = −3 m at
/// t = 0 at 10 m/s, so the bridge 0–4 m is 3–7 m in x = v·t.
#[test]
fn a_speed_instead_of_positions_is_the_same_pass() {
    let dir = tempfile::tempdir().unwrap();
    let mut outs = Vec::new();
    for (track, start, end) in [
        (["--position-column", "x_m"], "0", "4"),
        (["--speed-kmh", "36"], "3", "7"),
    ] {
        let out = dir.path().join(track[0].trim_start_matches('-'));
        let mut args: Vec<String> = vec!["detect".into(), "--baseline".into()];
        args.extend((1..=3).map(|k| fixture(&format!("recordings/base_{k}.csv"))));
        args.extend(["--test".into(), fixture("recordings/base_4.csv")]);
        args.extend(track.map(String::from));
        args.extend(fixture_args(&[
            "--bridge-start-m",
            start,
            "--bridge-end-m",
            end,
        ]));
        args.extend(["--backend", "cpu", "--out"].map(String::from));
        args.push(out.display().to_string());
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = run(&refs);
        assert!(o.status.success(), "{}", stderr(&o));
        outs.push(out);
    }
    let di: Vec<Vec<f64>> = outs
        .iter()
        .map(|o| f64s(&o.join("detect.parquet"), "di"))
        .collect();
    let null: Vec<Vec<f64>> = outs
        .iter()
        .map(|o| f64s(&o.join("null.parquet"), "di"))
        .collect();
    for (a, b) in di[0]
        .iter()
        .chain(&null[0])
        .zip(di[1].iter().chain(&null[1]))
    {
        assert!((a - b).abs() <= 1e-9 * a.abs(), "{a} vs {b}");
    }
    let x: Vec<Vec<f64>> = outs
        .iter()
        .map(|o| f64s(&o.join("detect.parquet"), "x_hat_m"))
        .collect();
    assert!((x[0][0] + 3.0 - x[1][0]).abs() < 1e-9, "{x:?}");
    let png = outs[0].join("maps/pass_0001.png");
    assert!(png.exists(), "{}", png.display());
}

/// `--calibrate-study` writes a study of the baseline fleet that `driveby validate` accepts,
/// with the fleet's K and its scatter as the noise level (the manifest's estimate, to the
/// 4 decimals written).
#[test]
fn the_fleet_becomes_a_study_file() {
    let keep = tempfile::tempdir().unwrap();
    let study = keep.path().join("fleet.toml");
    let (o, _dir, out) = detect_fixture(
        &[fixture("recordings/base_4.csv")],
        &["--calibrate-study", study.to_str().unwrap()],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&study).unwrap();
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap();
    let eps = manifest["fleet"]["noise_level"].as_f64().unwrap();
    assert!(text.contains("baseline_passes = 3\n"), "{text}");
    assert!(
        text.contains(&format!("levels = [{}]", (eps * 1e4).round() / 1e4)),
        "ε̂ = {eps}\n{text}"
    );
    let v = run(&["validate", study.to_str().unwrap()]);
    assert!(v.status.success(), "{}", stderr(&v));

    let (o, _dir, _) = detect_fixture(
        &[fixture("recordings/base_4.csv")],
        &["--calibrate-study", "fleet.txt"],
    );
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("--calibrate-study: must end in .toml"));
}
