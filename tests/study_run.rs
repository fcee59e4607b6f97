//! `driveby run` and the Monte Carlo engine, end to end, on tiny studies written inline.
//!
//! Oracles: the binomial distribution of false alarms (pmf summed in the test), the damage
//! position of the paper (elements 22–23 of 74 × 0.2725 m), the direct path as the reference
//! of the common-random-numbers path, and equality across thread counts and chunk sizes.

use std::path::Path;

use arrow_array::{Array, Float64Array, Int64Array, RecordBatch};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;

use driveby::backend::{BackendChoice, select_backend};
use driveby::output::journal::{self, Journal};
use driveby::study::results::{RealisationRow, ScenarioRow, StudyResults};
use driveby::study::run::{NoStore, RunError, RunOptions, backend_info, run_study};
use driveby::study::{Study, from_toml_str};
use driveby::wavelet::CpuCwt;

use crate::common::{Batching, Interrupted, cpu_run, driveby};

/// The tiny studies' scan bank (4 locations × 2 levels: 8 template passes, not 300), in
/// plain and variability studies alike.
const SCAN: &str = "\n[scan]\nlocations = 4\nlevels = 2\n";

/// A tiny study on the paper's model: one speed, elements 22–23, coarse scales.
fn toml(levels: &str, noise: &str, realisations: usize, null_pairs: usize, extra: &str) -> String {
    format!(
        r#"
name = "tiny"
seed = 11
realisations = {realisations}
null_pairs = {null_pairs}
speeds_kmh = [120]

[damage]
levels = {levels}
elements = [22, 23]

[noise]
levels = {noise}
reference = "std"

[wavelet]
scales = [10, 20, 30, 40, 50]
backend = "cpu"
{extra}
{SCAN}
[outputs]
realisations = true
signals = false
scalograms = []
plots = false
"#
    )
}

fn study(src: &str) -> Study {
    from_toml_str(src, Path::new("inline.toml")).unwrap_or_else(|e| panic!("{e}\n{src}"))
}

fn run_in_pool(s: &Study, threads: usize, chunk: usize) -> StudyResults {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(|| run_study(s, s.backend, &RunOptions { chunk }))
        .unwrap()
}

/// Bitwise equality of every float (NaN == NaN), so the comparison is exact.
fn row_bits(r: &ScenarioRow) -> Vec<u64> {
    [
        r.speed_mps,
        r.damage_x_m,
        r.damage_level,
        r.noise_level,
        r.threshold,
        r.pod,
        r.pod_ci_low,
        r.pod_ci_high,
        r.di_mean,
        r.di_std,
        r.di_p05,
        r.di_p50,
        r.di_p95,
        r.di_min,
        r.di_max,
        r.di_noise_free,
        r.noise_free_x_m,
        r.noise_free_scale,
        r.loc_hit_rate,
        r.loc_error_mean_m,
    ]
    .iter()
    .map(|v| v.to_bits())
    .chain([
        r.scenario as u64,
        r.detections as u64,
        r.realisations as u64,
    ])
    .chain(bound_bits(r))
    .collect()
}

/// The bound and scan columns of a row (issue 12), bit for bit.
fn bound_bits(r: &ScenarioRow) -> Vec<u64> {
    let Some(b) = &r.bounds else {
        return Vec::new();
    };
    let mut v = vec![
        b.deflection,
        b.pod_matched_filter,
        b.pod_neyman_pearson.unwrap_or(f64::NAN),
        b.auc,
    ];
    if let Some(s) = &b.scan {
        v.extend([
            s.threshold,
            s.pod,
            s.pod_ci_low,
            s.pod_ci_high,
            s.di_mean,
            s.di_std,
            s.di_p50,
            s.di_noise_free,
            s.auc,
            s.loc_hit_rate,
            s.loc_error_mean_m,
            s.size_mean,
            s.size_p50,
            s.detections as f64,
        ]);
    }
    v.iter().map(|x| x.to_bits()).collect()
}

/// `driveby run STUDY --out OUT`.
fn run_cli(study: &Path, out: &Path) -> std::process::Output {
    driveby()
        .args([
            "run",
            study.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap()
}

fn rel(a: f64, b: f64) -> f64 {
    if a == b {
        0.0
    } else {
        (a - b).abs() / a.abs().max(b.abs())
    }
}

#[test]
fn same_study_and_seed_give_identical_rows_at_1_and_4_threads() {
    let s = study(&toml("[0.0, 0.05, 0.2]", "[0.0, 0.01, 0.02]", 70, 90, ""));
    let a = run_in_pool(&s, 1, 64);
    let b = run_in_pool(&s, 4, 9);
    assert_eq!(a.scenarios.len(), 9);
    for (i, (x, y)) in a.scenarios.iter().zip(&b.scenarios).enumerate() {
        assert_eq!(row_bits(x), row_bits(y), "row {i}: {x:?} vs {y:?}");
    }
    assert_eq!(a.realisations, b.realisations);
    assert_eq!(a.summary.len(), b.summary.len());
    for (x, y) in a.summary.iter().zip(&b.summary) {
        // Bit for bit: Option<f64> equality would let -0.0 == 0.0 pass.
        let bits = |c: &driveby::detect::GridCrossing| {
            (
                c.status,
                c.value.map(f64::to_bits),
                c.lower_level.map(f64::to_bits),
                c.upper_level.map(f64::to_bits),
            )
        };
        assert_eq!(
            (bits(&x.d90), bits(&x.d90_95)),
            (bits(&y.d90), bits(&y.d90_95))
        );
    }
}

#[test]
fn common_random_numbers_and_direct_path_give_the_same_statistics() {
    let levels = "[0.0, 0.05, 0.1]";
    let noise = "[0.0, 0.01, 0.03]";
    let crn = run_in_pool(
        &study(&toml(levels, noise, 40, 60, "method = \"crn\"")),
        2,
        16,
    );
    let dir = run_in_pool(
        &study(&toml(levels, noise, 40, 60, "method = \"direct\"")),
        2,
        16,
    );
    assert_eq!(
        (crn.method.as_str(), dir.method.as_str()),
        ("crn", "direct")
    );
    let tol = 1e-9;
    for (a, b) in crn.scenarios.iter().zip(&dir.scenarios) {
        let r = rel(a.threshold, b.threshold);
        assert!(
            r <= tol,
            "scenario {}: threshold {} vs {} (rel {r:e}, tol {tol:e})",
            a.scenario,
            a.threshold,
            b.threshold
        );
    }
    let by_key = |v: &[RealisationRow]| -> Vec<(usize, usize, f64, bool)> {
        v.iter()
            .map(|r| (r.scenario, r.realisation, r.di, r.detected))
            .collect()
    };
    let (x, y) = (by_key(&crn.realisations), by_key(&dir.realisations));
    assert_eq!(x.len(), 9 * 40);
    for (p, q) in x.iter().zip(&y) {
        assert_eq!((p.0, p.1), (q.0, q.1));
        let r = rel(p.2, q.2);
        assert!(
            r <= tol,
            "scenario {} realisation {}: DI {} vs {} (rel {r:e}, tol {tol:e})",
            p.0,
            p.1,
            p.2,
            q.2
        );
        if p.3 != q.3 {
            let tau = crn.scenarios[p.0].threshold;
            assert!(
                rel(p.2, tau) <= tol,
                "scenario {} realisation {}: decisions differ with DI {} \
                far from τ {tau}",
                p.0,
                p.1,
                p.2
            );
        }
    }
    for (a, b) in crn.scenarios.iter().zip(&dir.scenarios) {
        let near = crn
            .realisations
            .iter()
            .filter(|r| r.scenario == a.scenario && rel(r.di, a.threshold) <= tol)
            .count();
        assert!(
            a.detections.abs_diff(b.detections) <= near,
            "scenario {}: {} vs {} detections",
            a.scenario,
            a.detections,
            b.detections
        );
    }
}

/// P(X = k) for X ~ Binomial(n, p), by the log-gamma-free recurrence.
fn binomial_pmf(n: usize, p: f64) -> Vec<f64> {
    let mut pmf = vec![0.0; n + 1];
    pmf[0] = (1.0 - p).powi(n as i32);
    for k in 1..=n {
        pmf[k] = pmf[k - 1] * (n - k + 1) as f64 / k as f64 * p / (1.0 - p);
    }
    pmf
}

#[test]
fn realised_false_alarm_rate_of_healthy_pairs_lies_in_its_binomial_interval() {
    let (n, alpha) = (1000, 0.05);
    let s = study(&toml("[0.0]", "[0.0, 0.01, 0.03]", n, 4000, ""));
    let r = run_in_pool(&s, 2, 64);
    // ε = 0: every DI is 0, τ = 0, nothing is detected.
    let quiet = &r.scenarios[0];
    assert_eq!(
        (quiet.threshold, quiet.di_max, quiet.detections),
        (0.0, 0.0, 0)
    );
    // The central 95 % interval of Binomial(n, α) counts, from the pmf.
    let pmf = binomial_pmf(n, alpha);
    let (mut lo, mut acc) = (0, 0.0);
    while acc + pmf[lo] < 0.025 {
        acc += pmf[lo];
        lo += 1;
    }
    let (mut hi, mut acc) = (n, 0.0);
    while acc + pmf[hi] < 0.025 {
        acc += pmf[hi];
        hi -= 1;
    }
    for row in &r.scenarios[1..] {
        assert!(row.threshold > 0.0);
        assert!(
            (lo..=hi).contains(&row.detections),
            "noise {}: {} false alarms in {n} healthy pairs, binomial 95 % interval {lo}..={hi} \
             (α = {alpha})",
            row.noise_level,
            row.detections
        );
    }
    // The threshold scales with ε under CRN (one set of null maxima serves every level).
    let ratio = r.scenarios[2].threshold / r.scenarios[1].threshold;
    assert!((ratio - 3.0).abs() < 1e-12, "τ(3 %)/τ(1 %) = {ratio}");
}

#[test]
fn pod_is_non_decreasing_in_damage_level_under_common_random_numbers() {
    let levels = "[0.0, 0.01, 0.02, 0.04, 0.07, 0.1, 0.15]";
    let noise = "[0.005, 0.01, 0.02]";
    let s = study(&toml(levels, noise, 150, 150, ""));
    let r = run_in_pool(&s, 2, 64);
    for e in 0..3 {
        let pods: Vec<(f64, f64)> = r
            .scenarios
            .iter()
            .filter(|x| x.noise_index == e)
            .map(|x| (x.damage_level, x.pod))
            .collect();
        for w in pods.windows(2) {
            assert!(
                w[1].1 >= w[0].1,
                "noise index {e}: POD {} at {} < {} at {}",
                w[1].1,
                w[1].0,
                w[0].1,
                w[0].0
            );
        }
    }
}

#[test]
fn noise_free_10_and_20_percent_damage_is_located_within_1m_of_elements_22_23() {
    // Paper model and scales 10..50; the maximum of the noise-free difference map.
    let src = toml("[0.1, 0.2]", "[0.0]", 1, 20, "").replace(
        "scales = [10, 20, 30, 40, 50]",
        "scales = { start = 10, end = 50, step = 1 }",
    );
    let r = run_in_pool(&study(&src), 2, 64);
    // Elements 22–23 (1-based) of 0.2725 m: 21 × 0.2725 to 23 × 0.2725 m.
    let (x0, x1) = (21.0 * 0.2725, 23.0 * 0.2725);
    for row in &r.scenarios {
        let d = if row.noise_free_x_m < x0 {
            x0 - row.noise_free_x_m
        } else {
            (row.noise_free_x_m - x1).max(0.0)
        };
        assert!(
            d <= 1.0,
            "damage {}: max at x = {} m, {d} m from [{x0}, {x1}] (tol 1 m)",
            row.damage_level,
            row.noise_free_x_m
        );
        assert_eq!(row.loc_hit_rate, 1.0, "damage {}", row.damage_level);
    }
    assert!(r.scenarios[1].di_noise_free > r.scenarios[0].di_noise_free);
}

/// The linear bank (one 1 % template per zone, its amplitude fitted; `BankLevels`) sizes
/// and locates noise-free damage of 2 to 30 % depth loss: every zone of the span is in the
/// bank (73 of two elements), the winner is the damaged zone 22–23, and the size estimate
/// is within 2 % of the true level (the curvature of the difference in the flexibility
/// φ(α) = (1 − α)⁻³ − 1 at this zone, ≤ 0.4 % in norm and a cosine of 0.98 at 30 %, costs
/// about 1 % at the largest level), where reading the template's amplitude linearly in the
/// level (level · θ̂, the grid's old estimate) would be 20 % high at 10 % and twice the level
/// at 30 %.
#[test]
fn the_linear_bank_locates_and_sizes_noise_free_damage() {
    let levels = [0.02, 0.1, 0.3];
    let src = toml("[0.0, 0.02, 0.1, 0.3]", "[0.0]", 4, 20, "")
        .replace(SCAN, "\n[scan]\nlocations = 73\ntemplates = \"linear\"\n");
    let r = run_in_pool(&study(&src), 2, 64);
    for &level in &levels {
        let row = r
            .scenarios
            .iter()
            .find(|row| row.damage_level == level)
            .unwrap();
        let s = row.bounds.as_ref().unwrap().scan.as_ref().unwrap();
        assert_eq!(s.detections, row.realisations, "{level}");
        assert_eq!(s.loc_hit_rate, 1.0, "{level}");
        assert!(s.loc_error_mean_m < 1e-9, "{level}: {}", s.loc_error_mean_m);
        assert!(
            (s.size_p50 - level).abs() <= 0.02 * level,
            "{level}: size {}",
            s.size_p50
        );
    }
}

#[test]
fn cpu_and_gpu_backends_give_the_same_detections() {
    let src = toml("[0.0, 0.05, 0.1]", "[0.0, 0.01, 0.02]", 60, 100, "");
    let cpu_study = study(&src);
    let gpu_study = study(&src.replace("backend = \"cpu\"", "backend = \"gpu\""));
    let gpu = match select_backend(BackendChoice::Gpu) {
        Ok(_) => run_in_pool(&gpu_study, 2, 64),
        Err(e) => {
            if std::env::var("DRIVEBY_REQUIRE_GPU").as_deref() == Ok("1") {
                panic!("DRIVEBY_REQUIRE_GPU=1 but no GPU backend: {e}");
            }
            eprintln!("skipping cpu_and_gpu_backends_give_the_same_detections: {e}");
            return;
        }
    };
    let cpu = run_in_pool(&cpu_study, 2, 64);
    assert_eq!(gpu.backend.name, "gpu");
    // The in-kernel time (timestamp queries; lavapipe has them): measured on the GPU, inside
    // the phases that dispatch kernels; the CPU backend measures none.
    assert_eq!(cpu.timings.device_kernels_s, None);
    if let Some(k) = gpu.timings.device_kernels_s {
        let t = &gpu.timings;
        eprintln!(
            "gpu kernels {k:.4} s of cwt + statistics {:.4} s",
            t.cwt_s + t.statistics_s
        );
        assert!(
            k > 0.0 && k <= t.cwt_s + t.statistics_s,
            "in-kernel {k} s against cwt {} + statistics {} s",
            t.cwt_s,
            t.statistics_s
        );
    }
    let tol = 1e-5;
    // f32 maps on the GPU (the fused combination kernel): the DIs agree to f32 rounding.
    let di_tol = 1e-5;
    let mut near_threshold = 0;
    assert_eq!(cpu.realisations.len(), gpu.realisations.len());
    for (a, b) in cpu.realisations.iter().zip(&gpu.realisations) {
        let r = rel(a.di, b.di);
        assert!(
            r <= di_tol,
            "scenario {} realisation {}: cpu DI {} vs gpu DI {} (rel {r:e}, \
            tol {di_tol:e})",
            a.scenario,
            a.realisation,
            a.di,
            b.di
        );
        let tau = cpu.scenarios[a.scenario].threshold;
        if a.detected != b.detected {
            near_threshold += 1;
            assert!(
                rel(a.di, tau) <= tol,
                "scenario {} realisation {}: cpu DI {} ({}) vs gpu DI {} ({}), τ {tau}, tol {tol:e}",
                a.scenario,
                a.realisation,
                a.di,
                a.detected,
                b.di,
                b.detected
            );
        }
    }
    eprintln!(
        "cpu vs gpu: {near_threshold} of {} detections differ, each with |DI − τ| ≤ {tol:e}·τ",
        cpu.realisations.len()
    );
}

fn column_f64(b: &RecordBatch, name: &str) -> Vec<f64> {
    let c = b
        .column_by_name(name)
        .unwrap_or_else(|| panic!("no column {name}"));
    c.as_any()
        .downcast_ref::<Float64Array>()
        .unwrap()
        .values()
        .to_vec()
}

#[test]
fn run_writes_every_output_and_the_tables_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let src = toml("[0.0, 0.1, 0.2]", "[0.0, 0.01]", 30, 40, "")
        .replace("signals = false", "signals = true")
        .replace("scalograms = []", "scalograms = [0.1]")
        .replace("plots = false", "plots = true");
    let path = dir.path().join("tiny.toml");
    std::fs::write(&path, &src).unwrap();
    let out = dir.path().join("out");
    // A manifest from an earlier run into the same folder is replaced, not trusted.
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("manifest.json"), "{\"stale\": true}").unwrap();
    let o = driveby()
        .args([
            "run",
            path.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ])
        .args(["--threads", "2"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        o.stderr.is_empty(),
        "--quiet printed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    for f in [
        "detectability.parquet",
        "summary.parquet",
        "realisations.parquet",
        "signals.parquet",
        "scalograms.parquet",
        "manifest.json",
        "max_difference_vs_damage.png",
        "pod_vs_damage_120kmh_el22-23.png",
        "detectability_map_120kmh_el22-23.png",
        "difference_map_120kmh_el22-23_damage10pct_noise0pct.png",
        "difference_map_120kmh_el22-23_damage10pct_noise1pct.png",
    ] {
        let p = out.join(f);
        let len = std::fs::metadata(&p).map(|m| m.len()).unwrap_or(0);
        assert!(len > 0, "{} missing or empty", p.display());
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(&p).unwrap().permissions().mode() & 0o777;
            assert_eq!(mode, 0o644, "{}: mode {mode:o}", p.display());
        }
    }
    let leftovers: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| {
            e.file_name()
                .to_string_lossy()
                .starts_with(".driveby-partial")
        })
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");

    // The same study through the library gives the same rows as the file holds.
    let s = from_toml_str(&src, &path).unwrap();
    let r = run_in_pool(&s, 2, 64);
    let bytes = std::fs::read(out.join("detectability.parquet")).unwrap();
    let reader = ParquetRecordBatchReaderBuilder::try_new(bytes::Bytes::from(bytes)).unwrap();
    let kv = reader
        .metadata()
        .file_metadata()
        .key_value_metadata()
        .unwrap()
        .clone();
    let meta = |k: &str| kv.iter().find(|e| e.key == k).and_then(|e| e.value.clone());
    assert_eq!(meta("driveby.seed").as_deref(), Some("11"));
    assert_eq!(meta("driveby.study").as_deref(), Some(src.as_str()));
    assert_eq!(meta("driveby.version").as_deref(), Some(driveby::VERSION));
    assert_eq!(meta("driveby.backend").as_deref(), Some("cpu"));
    assert_eq!(meta("driveby.noise_reference").as_deref(), Some("std"));
    let b = reader.build().unwrap().next().unwrap().unwrap();
    assert_eq!(b.num_rows(), r.scenarios.len());
    let pod = column_f64(&b, "pod");
    let thr = column_f64(&b, "threshold");
    for (i, row) in r.scenarios.iter().enumerate() {
        assert_eq!((pod[i], thr[i]), (row.pod, row.threshold), "row {i}");
    }
    // The speed comes back as the study file wrote it, not 120.00000000000001.
    assert!(column_f64(&b, "speed_kmh").iter().all(|&v| v == 120.0));
    let elements = b.column_by_name("damage_elements").unwrap();
    let list = elements
        .as_any()
        .downcast_ref::<arrow_array::ListArray>()
        .unwrap();
    let first = list.value(0);
    let first = first.as_any().downcast_ref::<Int64Array>().unwrap();
    assert_eq!(first.values(), &[22, 23]);
    // Issue 13: every field of every table states its unit; a healthy row's localisation
    // is NULL (not NaN); every table names the study.
    for f in std::fs::read_dir(&out).unwrap() {
        let p = f.unwrap().path();
        if p.extension().and_then(|e| e.to_str()) != Some("parquet") {
            continue;
        }
        let r = ParquetRecordBatchReaderBuilder::try_new(std::fs::File::open(&p).unwrap()).unwrap();
        for field in r.schema().fields() {
            let unit = field.metadata().get("unit");
            assert!(
                unit.is_some_and(|u| !u.is_empty()),
                "{}: {} has no unit",
                p.display(),
                field.name()
            );
        }
        assert_eq!(r.schema().field(0).name(), "study", "{}", p.display());
    }
    let hit = b.column_by_name("loc_hit_rate").unwrap();
    for (i, row) in r.scenarios.iter().enumerate() {
        assert_eq!(hit.is_null(i), row.damage_level == 0.0, "row {i}");
    }
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap();
    assert!(
        manifest.get("stale").is_none(),
        "the stale manifest survived"
    );
    assert_eq!(manifest["scenarios"], 6);
    assert_eq!(manifest["seed"], 11);
    assert!(manifest["timings_s"]["simulation"].as_f64().unwrap() >= 0.0);
}

#[test]
fn bad_study_files_give_their_message_and_write_nothing() {
    let good = toml("[0.0, 0.1]", "[0.0, 0.01]", 10, 10, "");
    let cases: [(&str, String, &str); 7] = [
        (
            "unknown field",
            good.replace("seed = 11", "seed = 11\nbogus = 3"),
            "bogus",
        ),
        (
            "wrong type",
            good.replace("realisations = 10", "realisations = \"ten\""),
            "realisations",
        ),
        (
            "damage >= 1",
            good.replace("levels = [0.0, 0.1]", "levels = [0.0, 1.0]"),
            "damage",
        ),
        (
            "negative noise",
            good.replace("levels = [0.0, 0.01]", "levels = [-0.01]"),
            "noise",
        ),
        (
            "empty grid",
            good.replace("levels = [0.0, 0.1]", "levels = []"),
            "damage",
        ),
        (
            "element out of range",
            good.replace("[22, 23]", "[22, 75]"),
            "elements",
        ),
        (
            "zero realisations",
            good.replace("realisations = 10", "realisations = 0"),
            "realisations",
        ),
    ];
    for (what, src, needle) in cases {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bad.toml");
        std::fs::write(&path, &src).unwrap();
        let out = dir.path().join("out");
        let o = run_cli(&path, &out);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{what}: exit code, stderr: {err}");
        assert!(
            err.contains("bad.toml") && err.contains(needle),
            "{what}: stderr {err}"
        );
        assert!(!out.exists(), "{what}: {} was created", out.display());
    }
}

/// The resume and batch tests' study: 40 realisations, 24 null pairs, `method`.
fn resume_study(method: &str) -> Study {
    study(&toml(
        "[0.0, 0.1]",
        "[0.0, 0.02]",
        40,
        24,
        &format!("method = \"{method}\""),
    ))
}

#[test]
fn an_interrupted_run_resumes_from_its_journal_with_identical_results() {
    for method in ["crn", "direct"] {
        let s = resume_study(method);
        let chunk = 8; // 3 null chunks + 5 Monte Carlo chunks
        let whole = cpu_run(&s, chunk, &NoStore).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let info = backend_info(&CpuCwt::new(), "test");
        let fp = journal::fingerprint(&s, &info, chunk);
        let (j, found) = Journal::open(dir.path(), &fp).unwrap();
        assert_eq!(found, 0);
        let stopped = Interrupted {
            inner: j,
            left: 5.into(),
        };
        let err = cpu_run(&s, chunk, &stopped).unwrap_err();
        assert!(matches!(err, RunError::Journal(_)), "{method}: {err}");
        // The five chunks that finished are there, and only they are reused.
        let (j, found) = Journal::open(dir.path(), &fp).unwrap();
        assert_eq!(found, 5, "{method}");
        let resumed = cpu_run(&s, chunk, &j).unwrap();
        assert_eq!(resumed.resumed_chunks, 5, "{method}");
        assert_eq!(whole.resumed_chunks, 0);
        for (i, (x, y)) in whole.scenarios.iter().zip(&resumed.scenarios).enumerate() {
            assert_eq!(row_bits(x), row_bits(y), "{method} row {i}");
        }
        assert_eq!(whole.realisations, resumed.realisations, "{method}");
        // Another chunk size is another fingerprint: the journal is not reused.
        let (_, found) = Journal::open(dir.path(), &journal::fingerprint(&s, &info, 16)).unwrap();
        assert_eq!(found, 0, "{method}");
    }
}

/// Batches (`study::run::monte_carlo`): a backend that asks for 32 realisations per call
/// (as the GPU asks for 1024) is handed up to four chunks of 8 at once — with common random
/// numbers 3 calls instead of 8 (the 3 null chunks in one, the 5 indicator chunks in a
/// group of four and one alone) — and gives the same rows, bounds and scan bit for bit;
/// a run resumed from a journal holding some chunks computes the rest in batches, the same.
#[test]
fn batched_chunks_give_the_same_results_as_one_chunk_per_call() {
    for method in ["crn", "direct"] {
        let s = resume_study(method);
        let options = RunOptions { chunk: 8 };
        let run = |b: &Batching, store: &dyn driveby::study::run::ChunkStore| {
            driveby::study::run::run_resumable(
                &s,
                b,
                backend_info(b, "test"),
                &options,
                &driveby::study::run::NoProgress,
                store,
            )
        };
        let (one, four) = (Batching::new(1), Batching::new(32));
        let r1 = run(&one, &NoStore).unwrap();
        let r4 = run(&four, &NoStore).unwrap();
        if method == "crn" {
            assert_eq!((one.calls(), four.calls()), (8, 3));
        } else {
            // Per realisation and noise level on the direct path; the null chunks batched.
            assert!(
                four.calls() < one.calls(),
                "{} {}",
                four.calls(),
                one.calls()
            );
        }
        assert_eq!(rows_bits(&r1), rows_bits(&r4), "{method}");
        for (x, y) in r1.scenarios.iter().zip(&r4.scenarios) {
            assert_eq!(bound_bits(x), bound_bits(y), "{method}");
        }
        assert_eq!(r1.realisations, r4.realisations, "{method}");
        // Interrupted after 3 chunks, resumed with batches.
        let dir = tempfile::tempdir().unwrap();
        let fp = journal::fingerprint(&s, &backend_info(&four, "test"), 8);
        let (j, _) = Journal::open(dir.path(), &fp).unwrap();
        let stopped = Interrupted {
            inner: j,
            left: 3.into(),
        };
        assert!(run(&Batching::new(1), &stopped).is_err());
        let (j, found) = Journal::open(dir.path(), &fp).unwrap();
        assert_eq!(found, 3, "{method}");
        let resumed = run(&Batching::new(32), &j).unwrap();
        assert_eq!(resumed.resumed_chunks, 3, "{method}");
        assert_eq!(rows_bits(&r1), rows_bits(&resumed), "{method}");
    }
}

/// Beside the device (`study::run::monte_carlo`): with a backend that runs beside the host
/// (`CwtBackend::offloads`, the GPU) the scan's statistics, and in a variability study the
/// chunk's deflections and scan, are computed while the backend's call runs — the same
/// bits as one after the other; and the ensemble hands the backend one call per chunk.
#[test]
fn host_work_beside_an_offloading_backend_gives_the_same_results() {
    let s = resume_study("crn");
    let run = |s: &driveby::study::Study, b: &Batching, chunk: usize| {
        driveby::study::run::run_resumable(
            s,
            b,
            backend_info(b, "test"),
            &RunOptions { chunk },
            &driveby::study::run::NoProgress,
            &NoStore,
        )
        .unwrap()
    };
    // 16 per call: groups of two chunks of 8, so the noise of each next group is drawn
    // while the current one's call runs (3 null chunks: 2 + 1; 5 indicator chunks: 2 + 2 + 1).
    for batch in [32, 16] {
        let (after, beside) = (Batching::new(batch), Batching::offloading(batch));
        let (a, b) = (run(&s, &after, 8), run(&s, &beside, 8));
        assert_eq!(rows_bits(&a), rows_bits(&b), "{batch}");
        for (x, y) in a.scenarios.iter().zip(&b.scenarios) {
            assert_eq!(bound_bits(x), bound_bits(y), "{batch}");
        }
        assert_eq!(a.realisations, b.realisations, "{batch}");
        assert_eq!(after.calls(), beside.calls(), "{batch}");
    }
    // A variability study (with the scan's bank and the deflections): 6 realisations and 20
    // null pairs in chunks of 4, one backend call per chunk (2 + 5).
    let src = format!(
        "{}\n[variability]\nbaseline_passes = 2\nspeed_kmh = {{ mean = 120, std = 2 }}\n",
        toml("[0.0, 0.1]", "[0.0, 0.02]", 6, 20, "").replace("speeds_kmh = [120]\n", "")
    );
    let v = study(&src);
    let (after, beside) = (Batching::new(1), Batching::offloading(1));
    let (a, b) = (run(&v, &after, 4), run(&v, &beside, 4));
    assert_eq!(rows_bits(&a), rows_bits(&b));
    assert_eq!(
        format!("{:?}", a.realisations),
        format!("{:?}", b.realisations)
    );
    assert_eq!((after.calls(), beside.calls()), (7, 7));
}

/// The clean passes simulated ahead of the run (`simulate_ahead`, while `driveby run` opens
/// the backend) give the run's results bit for bit; a variability study has none ahead.
#[test]
fn clean_passes_simulated_ahead_give_the_same_results() {
    use driveby::study::run::{NoProgress, run_resumable_ahead, simulate_ahead};
    let s = resume_study("crn");
    let cpu = CpuCwt::new();
    let options = RunOptions { chunk: 16 };
    let run = |ahead| {
        run_resumable_ahead(
            &s,
            &cpu,
            backend_info(&cpu, "test"),
            &options,
            &NoProgress,
            &NoStore,
            ahead,
        )
        .unwrap()
    };
    let ahead = simulate_ahead(&s, &NoProgress, &|| false).unwrap();
    assert!(ahead.is_some());
    // Stopped (`driveby run`: the backend failed to open): no pass is simulated.
    assert!(matches!(
        simulate_ahead(&s, &NoProgress, &|| true),
        Err(RunError::Stopped)
    ));
    let (a, b) = (run(None), run(ahead));
    assert_eq!(rows_bits(&a), rows_bits(&b));
    for (x, y) in a.scenarios.iter().zip(&b.scenarios) {
        assert_eq!(bound_bits(x), bound_bits(y));
    }
    assert_eq!(a.realisations, b.realisations);
    assert_eq!(a.passes_simulated, b.passes_simulated);
    assert!(b.timings.simulation_s > 0.0, "the passes' time is counted");
    let v = study(&format!(
        "{}\n[variability]\nbaseline_passes = 2\n",
        toml("[0.0, 0.1]", "[0.0, 0.02]", 4, 20, "")
    ));
    assert!(
        simulate_ahead(&v, &NoProgress, &|| false)
            .unwrap()
            .is_none()
    );
}

#[test]
fn driveby_run_resumes_an_interrupted_run_and_leaves_no_journal() {
    let dir = tempfile::tempdir().unwrap();
    let src = toml("[0.0, 0.1]", "[0.0, 0.02]", 200, 40, "");
    let path = dir.path().join("tiny.toml");
    std::fs::write(&path, &src).unwrap();
    let s = from_toml_str(&src, &path).unwrap();
    let out = dir.path().join("out");
    // The CLI's chunk size and backend (the study asks for the CPU).
    let chunk = RunOptions::default().chunk;
    let info = backend_info(&CpuCwt::new(), "test");
    let (j, _) = Journal::open(&out, &journal::fingerprint(&s, &info, chunk)).unwrap();
    let stopped = Interrupted {
        inner: j,
        left: 2.into(),
    };
    assert!(cpu_run(&s, chunk, &stopped).is_err());
    let o = run_cli(&path, &out);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(
        stderr.contains("resuming: 2 finished chunks"),
        "no resume line:\n{stderr}"
    );
    assert!(
        !out.join(journal::JOURNAL_DIR).exists(),
        "journal left behind"
    );
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["resumed_chunks"], 2);
    // The same rows as an uninterrupted run.
    let whole = cpu_run(&s, chunk, &NoStore).unwrap();
    let bytes = std::fs::read(out.join("detectability.parquet")).unwrap();
    let reader = ParquetRecordBatchReaderBuilder::try_new(bytes::Bytes::from(bytes)).unwrap();
    let b = reader.build().unwrap().next().unwrap().unwrap();
    let (pod, di) = (column_f64(&b, "pod"), column_f64(&b, "di_mean"));
    for (i, row) in whole.scenarios.iter().enumerate() {
        assert_eq!(
            (pod[i].to_bits(), di[i].to_bits()),
            (row.pod.to_bits(), row.di_mean.to_bits()),
            "row {i}"
        );
    }
}

/// The tiny study with its `[outputs]` asking for the clean signals.
fn with_signals(src: &str) -> String {
    src.replace("signals = false", "signals = true")
}

/// σ of the healthy clean front-bogie signal over `range` of its samples (the population
/// standard deviation, as `noise.reference = "std"` defines it).
fn healthy_sigma(r: &StudyResults, range: std::ops::Range<usize>) -> f64 {
    let h = r
        .signals
        .iter()
        .find(|s| s.damage_level == 0.0)
        .expect("healthy signal");
    let y = &h.acc_mps2[range];
    let mean = y.iter().sum::<f64>() / y.len() as f64;
    (y.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / y.len() as f64).sqrt()
}

/// The threshold of a null pair scales with the healthy signal's noise amplitude r_h only
/// (DI_null = ε·r_h·max|W(m)|): absolute noise of ε·σ_h m/s² rms gives the std reference's
/// thresholds at level ε, and the bridge window scales them by σ_window/σ_record.
#[test]
fn absolute_and_windowed_noise_scale_the_threshold_as_their_amplitude() {
    let eps = [0.01, 0.03];
    let std_src = with_signals(&toml("[0.0, 0.1]", "[0.01, 0.03]", 40, 60, ""));
    let std_run = run_in_pool(&study(&std_src), 2, 64);
    let sigma = healthy_sigma(&std_run, 0..std_run.signals[0].acc_mps2.len());
    let abs_levels = format!("[{}, {}]", eps[0] * sigma, eps[1] * sigma);
    let abs_src = toml("[0.0, 0.1]", &abs_levels, 40, 60, "")
        .replace("reference = \"std\"", "reference = \"absolute\"");
    let abs_run = run_in_pool(&study(&abs_src), 2, 64);
    let win_src = with_signals(&std_src.replace(
        "reference = \"std\"",
        "reference = \"std\"\nreference_window = \"bridge\"",
    ));
    let win_run = run_in_pool(&study(&win_src), 2, 64);
    let window = win_run.signals[0].window.clone();
    let ratio = healthy_sigma(&win_run, window) / sigma;
    assert!(
        (ratio - 1.0).abs() > 0.05,
        "window σ ratio {ratio}: the test needs the bridge window to differ from the record"
    );
    for ((s, a), w) in std_run
        .scenarios
        .iter()
        .zip(&abs_run.scenarios)
        .zip(&win_run.scenarios)
    {
        let rel = (a.threshold - s.threshold).abs() / s.threshold;
        assert!(
            rel < 1e-12,
            "noise {}: absolute threshold {} vs std {} (rel {rel:e})",
            s.noise_level,
            a.threshold,
            s.threshold
        );
        let rel = (w.threshold / s.threshold - ratio).abs() / ratio;
        assert!(
            rel < 1e-12,
            "noise {}: bridge-window threshold ratio {} vs σ ratio {ratio}",
            s.noise_level,
            w.threshold / s.threshold
        );
    }
}

/// `[damage] dead_load_sag`: every damaged pass also rides over its damage's extra
/// dead-load sag, which adds a geometric signal of the size of the dynamic one (noise-free
/// DI ≈ 3× at 10 %; `tests/physics.rs` checks the profile itself).
#[test]
fn dead_load_sag_in_a_study_raises_the_noise_free_indicator() {
    let plain = run_in_pool(&study(&toml("[0.0, 0.1]", "[0.0]", 20, 20, "")), 2, 64);
    let sag_src = toml("[0.0, 0.1]", "[0.0]", 20, 20, "").replace(
        "elements = [22, 23]",
        "elements = [22, 23]\ndead_load_sag = true",
    );
    let sag = run_in_pool(&study(&sag_src), 2, 64);
    let di = |r: &StudyResults| {
        r.scenarios
            .iter()
            .find(|s| s.damage_level == 0.1)
            .unwrap()
            .di_noise_free
    };
    let ratio = di(&sag) / di(&plain);
    assert!(
        (2.0..5.0).contains(&ratio),
        "noise-free DI with the dead-load sag / without: {ratio}"
    );
    // The healthy control is untouched: the sag belongs to the damage.
    assert_eq!(
        plain.scenarios[0].di_noise_free,
        sag.scenarios[0].di_noise_free
    );
}

// ---------------------------------------------------------------------------------------------
// Variability studies (the ensemble engine).
// ---------------------------------------------------------------------------------------------

/// Every float of a row, bit for bit.
fn rows_bits(r: &StudyResults) -> Vec<Vec<u64>> {
    r.scenarios.iter().map(row_bits).collect()
}

/// With every factor fixed, a variability study is the plain study with K baseline passes:
/// the same rows, bit for bit (the configuration runs on the plain engine).
#[test]
fn variability_with_every_factor_fixed_gives_the_plain_study() {
    let base = toml("[0.0, 0.05, 0.1]", "[0.0, 0.02]", 30, 30, "");
    let plain = run_in_pool(
        &study(&base.replace("seed = 11", "seed = 11\nbaseline_passes = 3")),
        2,
        64,
    );
    let fixed = format!(
        "{}\n[variability]\nname = \"fixed\"\nbaseline_passes = 3\nspeed_kmh = 120\n\
         payload_kg = 0\ntemperature_c = 20\n",
        base.replace("speeds_kmh = [120]\n", "")
    );
    let var = run_in_pool(&study(&fixed), 2, 64);
    assert_eq!(var.configurations, ["fixed"]);
    // Every column, the bounds and the scan included (issue 12), and the ROC curves.
    assert!(
        var.scenarios
            .iter()
            .all(|r| r.bounds.as_ref().is_some_and(|b| b.scan.is_some()))
    );
    assert_eq!(rows_bits(&var), rows_bits(&plain));
    assert_eq!(format!("{:?}", var.roc), format!("{:?}", plain.roc));
    assert_eq!(var.pod_models.len(), plain.pod_models.len());
}

/// The ensemble engine itself (forced by the position domain, every factor fixed, so the grid
/// is the time samples) against the plain engine's direct path: the same DIs to rounding.
#[test]
fn ensemble_engine_with_fixed_factors_matches_the_plain_engine() {
    let base = toml(
        "[0.0, 0.05, 0.1]",
        "[0.0, 0.01, 0.03]",
        30,
        30,
        "method = \"direct\"",
    );
    let plain = run_in_pool(
        &study(&base.replace("seed = 11", "seed = 11\nbaseline_passes = 2")),
        2,
        64,
    );
    let forced = format!(
        "{}\n[variability]\nbaseline_passes = 2\n[analysis]\ndomain = \"position\"\n",
        base
    );
    let ens = run_in_pool(&study(&forced), 2, 64);
    assert_eq!(ens.scenarios.len(), plain.scenarios.len());
    for (a, b) in ens.scenarios.iter().zip(&plain.scenarios) {
        for (what, x, y) in [
            ("threshold", a.threshold, b.threshold),
            ("di_mean", a.di_mean, b.di_mean),
            ("di_max", a.di_max, b.di_max),
            ("di_noise_free", a.di_noise_free, b.di_noise_free),
        ] {
            assert!(
                (x - y).abs() <= 1e-9 * y.abs().max(1e-12),
                "level {} noise {}: {what} {x} vs plain {y}",
                a.damage_level,
                a.noise_level
            );
        }
        assert_eq!(a.detections, b.detections, "level {}", a.damage_level);
        // The grid's x₀ + j·v·dt against the pass's own x(t): the same place to rounding.
        assert!(
            (a.noise_free_x_m - b.noise_free_x_m).abs() < 1e-9
                || (a.noise_free_x_m.is_nan() && b.noise_free_x_m.is_nan()),
            "noise-free x {} vs {}",
            a.noise_free_x_m,
            b.noise_free_x_m
        );
    }
}

/// A variability study with random factors gives the same bits on one thread with small
/// chunks as on two threads with large ones.
#[test]
fn variability_results_do_not_depend_on_threads_or_chunks() {
    let src = format!(
        "{}\n[variability]\nbaseline_passes = 2\nspeed_kmh = {{ mean = 120, std = 2 }}\n\
         payload_kg = {{ uniform = [0, 3000] }}\n[variability.track_profile]\nspectrum = \
         {{ values = [\"fra:5\", \"fra:6\"] }}\n",
        toml("[0.0, 0.1]", "[0.0, 0.02]", 6, 20, "").replace("speeds_kmh = [120]\n", "")
    );
    let s = study(&src);
    let a = run_in_pool(&s, 1, 4);
    let b = run_in_pool(&s, 2, 64);
    assert_eq!(rows_bits(&a), rows_bits(&b));
    // (Debug text: NaN == NaN, every float to the last digit.)
    assert_eq!(
        format!("{:?}", a.realisations),
        format!("{:?}", b.realisations)
    );
    // The speed, payload and profile really vary: the healthy control's noise-free DI and
    // the tested passes' factors differ between realisations.
    let speeds: Vec<f64> = a
        .realisations
        .iter()
        .filter_map(|r| r.tested.map(|f| f.speed_mps))
        .collect();
    assert!(speeds.windows(2).any(|w| w[0] != w[1]), "speeds {speeds:?}");
    assert!(a.scenarios[0].threshold > 0.0);
    // Every pass is distinct (its own speed and payload): R·(K + cases) + N·(K + 1) with
    // R = 6, N = 20, K = 2 and the healthy and 10 % cases, on any thread count and chunking,
    // and the scan's 4 × 2 templates at the nominal configuration.
    assert_eq!(a.passes_simulated, 6 * (2 + 2) + 20 * (2 + 1) + 8);
    assert_eq!(b.passes_simulated, a.passes_simulated);
}

#[test]
fn r13_auto_runs_log_no_xdg_error_and_print_progress_lines_off_a_terminal() {
    let dir = tempfile::tempdir().unwrap();
    let src = toml("[0.0, 0.1]", "[0.0, 0.01]", 70, 70, "").replace("\"cpu\"", "\"auto\"");
    let path = dir.path().join("auto.toml");
    std::fs::write(&path, &src).unwrap();
    let o = driveby()
        .args(["run", path.to_str().unwrap(), "--out"])
        .arg(dir.path().join("out"))
        .args(["--threads", "1"])
        .env_remove("XDG_RUNTIME_DIR")
        .env("DRIVEBY_PROGRESS_INTERVAL_S", "0")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(!err.contains("XDG_RUNTIME_DIR"), "{err}");
    // stderr is a pipe here: progress comes as lines with done/total and an ETA.
    assert!(
        err.lines()
            .any(|l| l.starts_with("monte carlo: 64/") && l.contains("eta")),
        "{err}"
    );
}
