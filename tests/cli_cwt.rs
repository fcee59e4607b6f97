//! `driveby cwt` end to end: CSV and Parquet inputs round-trip through the binary and match
//! the direct-sum oracle; every bad input is exit code 1 with a message naming the
//! argument, and no output file.

use std::fs::File;
use std::path::Path;

use arrow_array::{Float64Array, Int64Array};
use driveby::output::{Column, Table};
use driveby::wavelet::{CwtBackend, CwtPlan, DirectCwt, Discretisation, Precision};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;

use crate::common::driveby;

struct Output {
    scale: Vec<f64>,
    freq: Vec<f64>,
    sample: Vec<i64>,
    time: Vec<f64>,
    coefficient: Vec<f64>,
    meta: Vec<(String, String)>,
}

fn read_output(path: &Path) -> Output {
    let b = ParquetRecordBatchReaderBuilder::try_new(File::open(path).unwrap()).unwrap();
    let meta = b
        .metadata()
        .file_metadata()
        .key_value_metadata()
        .unwrap()
        .iter()
        .map(|kv| (kv.key.clone(), kv.value.clone().unwrap_or_default()))
        .collect();
    let mut o = Output {
        scale: vec![],
        freq: vec![],
        sample: vec![],
        time: vec![],
        coefficient: vec![],
        meta,
    };
    for batch in b.build().unwrap() {
        let batch = batch.unwrap();
        let f = |name: &str| {
            batch
                .column_by_name(name)
                .unwrap()
                .as_any()
                .downcast_ref::<Float64Array>()
                .unwrap()
                .values()
                .to_vec()
        };
        o.scale.extend(f("scale"));
        o.freq.extend(f("pseudo_freq_hz"));
        o.time.extend(f("time_s"));
        o.coefficient.extend(f("coefficient"));
        let s = batch.column_by_name("sample").unwrap();
        o.sample.extend(
            s.as_any()
                .downcast_ref::<Int64Array>()
                .unwrap()
                .values()
                .iter(),
        );
    }
    o
}

fn meta<'a>(o: &'a Output, key: &str) -> &'a str {
    &o.meta
        .iter()
        .find(|(k, _)| k == key)
        .unwrap_or_else(|| panic!("no metadata {key}"))
        .1
}

fn signal(n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| (i as f64 * 0.07).sin() + 0.3 * (i as f64 * 0.31).cos())
        .collect()
}

fn rel_err(a: &[f64], b: &[f64]) -> f64 {
    let num: f64 = a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum();
    let den: f64 = b.iter().map(|y| y * y).sum();
    (num / den).sqrt()
}

fn write_csv(path: &Path, dt: f64, x: &[f64]) {
    let mut text = String::from("time_s,acc\n");
    for (i, v) in x.iter().enumerate() {
        text.push_str(&format!("{},{v:e}\n", 0.5 + i as f64 * dt));
    }
    std::fs::write(path, text).unwrap();
}

#[test]
fn csv_round_trip_matches_direct_sum() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("s.csv");
    let out = dir.path().join("w.parquet");
    let x = signal(300);
    let dt = 1e-3;
    write_csv(&input, dt, &x);
    let r = driveby()
        .args(["cwt", "--input", input.to_str().unwrap(), "--column", "acc"])
        .args([
            "--scales",
            "10:14:2",
            "--backend",
            "cpu",
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert!(r.status.success(), "{stderr}");
    assert!(stderr.contains("backend: cpu"), "{stderr}");
    let o = read_output(&out);
    assert_eq!(o.scale.len(), 3 * 300);
    let plan = CwtPlan::try_new(
        &[10.0, 12.0, 14.0],
        300,
        Discretisation::Sampled,
        Precision::F64,
    )
    .unwrap();
    let mut want = vec![0.0; 900];
    DirectCwt.transform(&plan, &x, 0..300, &mut want).unwrap();
    let e = rel_err(&o.coefficient, &want);
    assert!(e < 1e-10, "coefficients: relative error {e:e} > 1e-10");
    for (r, (&s, &f)) in o.scale.iter().zip(&o.freq).enumerate() {
        let a = [10.0, 12.0, 14.0][r / 300];
        assert_eq!(s, a, "row {r}");
        assert!(
            (f - 0.25 / (a * dt)).abs() < 1e-9,
            "row {r}: pseudo-frequency {f}"
        );
        assert_eq!(o.sample[r], (r % 300) as i64, "row {r}");
        assert!(
            (o.time[r] - (0.5 + (r % 300) as f64 * dt)).abs() < 1e-9,
            "row {r}: time {}",
            o.time[r]
        );
    }
    // Keys spelled as in a study's dataset (`driveby.<name>`), issue 8.
    assert_eq!(meta(&o, "driveby.version"), driveby::VERSION);
    assert_eq!(meta(&o, "driveby.discretisation"), "sampled");
    assert_eq!(meta(&o, "driveby.pywt_precision"), "none");
    assert_eq!(meta(&o, "driveby.precision"), "f64");
    assert_eq!(meta(&o, "driveby.backend"), "cpu");
    assert!(
        meta(&o, "driveby.backend_description").starts_with("cpu"),
        "{}",
        meta(&o, "driveby.backend_description")
    );
    assert!(
        o.meta
            .iter()
            .all(|(k, _)| k.starts_with("driveby.") || k == "ARROW:schema"),
        "{:?}",
        o.meta
    );
}

#[test]
fn parquet_round_trip_pywt_f32_with_dt_argument() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("s.parquet");
    let out = dir.path().join("w.parquet");
    let x = signal(500);
    Table::new()
        .with("v", Column::F64(x.clone()))
        .write(&input)
        .unwrap();
    let r = driveby()
        .args([
            "cwt",
            "--input",
            input.to_str().unwrap(),
            "--column",
            "v",
            "--dt",
            "0.00125",
        ])
        .args([
            "--scales-list",
            "10,25.5,50",
            // No --precision: the default is PyWavelets' current 12.
            "--discretisation",
            "pywt",
        ])
        .args([
            "--backend",
            "cpu",
            "--precision-bits",
            "32",
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let o = read_output(&out);
    let plan = CwtPlan::try_new(
        &[10.0, 25.5, 50.0],
        500,
        Discretisation::Pywt { precision: 12 },
        Precision::F64,
    )
    .unwrap();
    let mut want = vec![0.0; 1500];
    DirectCwt.transform(&plan, &x, 0..500, &mut want).unwrap();
    let e = rel_err(&o.coefficient, &want);
    assert!(e < 1e-5, "f32 coefficients: relative error {e:e} > 1e-5");
    assert!((o.freq[0] - 20.0).abs() < 1e-9 && (o.freq[1499] - 4.0).abs() < 1e-9);
    assert!((o.time[499] - 499.0 * 0.00125).abs() < 1e-12);
    assert_eq!(meta(&o, "driveby.discretisation"), "pywt");
    assert_eq!(meta(&o, "driveby.pywt_precision"), "12");
    assert_eq!(meta(&o, "driveby.precision"), "f32");
}

/// Runs `driveby cwt` expecting exit code 1, a message containing every `needles`, and no
/// output file.
fn expect_input_error(file: &str, contents: &str, extra: &[&str], needles: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join(file);
    std::fs::write(&input, contents).unwrap();
    let out = dir.path().join("w.parquet");
    let mut cmd = driveby();
    cmd.args([
        "cwt",
        "--input",
        input.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    cmd.args(extra);
    let r = cmd.output().unwrap();
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert_eq!(
        r.status.code(),
        Some(1),
        "{extra:?}: exit code; stderr: {stderr}"
    );
    for n in needles {
        assert!(
            stderr.contains(n),
            "{extra:?}: stderr lacks `{n}`: {stderr}"
        );
    }
    assert!(!out.exists(), "{extra:?}: an output file was written");
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(leftovers.len(), 1, "{extra:?}: files left: {leftovers:?}");
}

const GOOD: &str = "time_s,acc\n0,1\n0.001,2\n0.002,-1\n0.003,0.5\n0.004,0\n";

#[test]
fn bad_inputs_are_exit_1_naming_the_argument_and_write_nothing() {
    let scales = ["--scales", "1:2"];
    let with = |a: &[&'static str]| -> Vec<&'static str> { a.to_vec() };
    expect_input_error(
        "s.csv",
        GOOD,
        &[&["--column", "nope"][..], &scales].concat(),
        &["--input", "no column `nope`", "available: time_s, acc"],
    );
    expect_input_error(
        "s.csv",
        "time_s,acc\n0,1\n0.001,abc\n",
        &[&["--column", "acc"][..], &scales].concat(),
        &["column `acc`, row 2", "`abc` is not a number"],
    );
    expect_input_error(
        "s.csv",
        "time_s,acc\n0,1\n0.001,NaN\n",
        &[&["--column", "acc"][..], &scales].concat(),
        &["column `acc`, row 2", "not a finite number"],
    );
    expect_input_error(
        "s.csv",
        "time_s,acc\n",
        &[&["--column", "acc"][..], &scales].concat(),
        &["--input", "empty"],
    );
    expect_input_error(
        "s.csv",
        GOOD,
        &with(&["--column", "acc", "--scales-list", "5,-1"]),
        &["--scales-list", "-1", "positive"],
    );
    expect_input_error(
        "s.csv",
        GOOD,
        &with(&["--column", "acc", "--scales", "0:3"]),
        &["--scales", "positive"],
    );
    expect_input_error(
        "s.csv",
        GOOD,
        &with(&["--column", "acc", "--scales", "1:3", "--dt", "0"]),
        &["--dt 0", "positive"],
    );
    expect_input_error(
        "s.csv",
        GOOD,
        &with(&["--column", "acc", "--scales", "1:3", "--dt=-0.001"]),
        &["--dt -0.001", "positive"],
    );
    expect_input_error(
        "s.csv",
        GOOD,
        &with(&[
            "--column",
            "acc",
            "--band-hz",
            "1:600",
            "--scale-count",
            "3",
        ]),
        &["--band-hz", "Nyquist"],
    );
    expect_input_error(
        "s.csv",
        GOOD,
        &with(&[
            "--column",
            "acc",
            "--band-hz",
            "0:100",
            "--scale-count",
            "3",
        ]),
        &["--band-hz", "0 < low"],
    );
    expect_input_error(
        "s.csv",
        GOOD,
        &with(&[
            "--column",
            "acc",
            "--scales",
            "1:3",
            "--backend",
            "gpu",
            "--precision-bits",
            "64",
        ]),
        &["--precision-bits 64", "32 bits"],
    );
    expect_input_error(
        "s.csv",
        GOOD,
        &with(&["--column", "acc"]),
        &["no scales", "--scales"],
    );
    expect_input_error(
        "s.csv",
        "acc\n1\n2\n",
        &with(&["--column", "acc", "--scales", "1:3"]),
        &["--dt", "no `time_s` column"],
    );
    expect_input_error(
        "s.csv",
        "time_s,acc\n0,1\n0.001,2\n0.003,3\n",
        &with(&["--column", "acc", "--scales", "1:3"]),
        &["row 3", "uniform"],
    );
    expect_input_error(
        "s.csv",
        GOOD,
        &with(&[
            "--column",
            "acc",
            "--scales",
            "0.01:0.02:0.01",
            "--discretisation",
            "pywt",
        ]),
        // Below 0.5 samples the Nyquist rule refuses a scale first (issue 15, defect 9); a
        // scale ≥ 0.5 has at least two pywt taps at every allowed precision.
        &["--scales", "Nyquist"],
    );
}

/// Issue 13: `--scale-count 100000000` is refused before the scales are listed, with the
/// estimate and the limit; `--max-memory-gb` raises the limit explicitly (then the transform
/// runs: here on a five-sample signal, 1e4 scales).
#[test]
fn r13_a_transform_too_large_for_memory_is_refused_before_any_work() {
    let t = std::time::Instant::now();
    expect_input_error(
        "s.csv",
        GOOD,
        &[
            "--column",
            "acc",
            "--band-hz",
            "4:20",
            "--scale-count",
            "100000000",
        ],
        &[
            "--band-hz: the transform (100000000 scales × 5 samples) needs about 40.000 GB",
            "the limit is 16 GB; raise it with --max-memory-gb",
        ],
    );
    assert!(t.elapsed().as_secs_f64() < 10.0, "took {:?}", t.elapsed());
    // Lowered explicitly, a small transform is refused too: the flag is the limit.
    expect_input_error(
        "s.csv",
        GOOD,
        &[
            "--column",
            "acc",
            "--scales",
            "10:14:2",
            "--max-memory-gb",
            "1e-9",
        ],
        &[
            "--scales: the transform (3 scales × 5 samples) needs about",
            "the limit is 0.000000001 GB",
        ],
    );
}
