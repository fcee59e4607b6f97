//! `driveby plot DIR`: the figures of a results folder redrawn from its tables — the very
//! bytes `run` wrote (one drawing path), as SVG and PDF (their signatures, ISO/IEC 15948
//! §5.2 and ISO 32000 §7.5.2), at any resolution (the PNG's pixel size and `pHYs`) — and
//! figures of absurd tables (noise 1e306, NaN and infinite statistics, one damage level)
//! drawn without hanging or panicking.

use std::path::{Path, PathBuf};
use std::process::Output;
use std::time::{Duration, Instant};

use driveby::output::{Column, Table};

use crate::common::driveby;

/// A tiny study with plots: one speed, elements 22–23, noise 0, 1 % and 2 %, the noisy
/// example map at 2 % only.
const STUDY: &str = r#"
name = "plotted"
seed = 5
realisations = 20
null_pairs = 40
speeds_kmh = [120]

[damage]
levels = [0, 0.02, 0.05, 0.1]
elements = [22, 23]

[noise]
levels = [0, 0.01, 0.02]

[wavelet]
scales = [10, 20, 30, 40, 50]
backend = "cpu"

[outputs]
realisations = false
signals = false
scalograms = [0.1]
noisy_maps = [0.02]
"#;

fn run_ok(args: &[&str]) -> Output {
    let o = driveby().args(args).output().unwrap();
    assert!(
        o.status.success(),
        "driveby {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// `driveby run dir/plotted.toml --out dir/out`; returns the results folder.
fn run_study(dir: &Path) -> PathBuf {
    let out = dir.join("out");
    run_ok(&[
        "run",
        dir.join("plotted.toml").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    out
}

/// The study written into `dir` and run; returns the results folder.
fn results(dir: &Path) -> PathBuf {
    std::fs::write(dir.join("plotted.toml"), STUDY).unwrap();
    run_study(dir)
}

/// `driveby plot DIR --out TO` with `extra` arguments.
fn plot(dir: &Path, to: &Path, extra: &[&str]) {
    let mut args = vec!["plot", dir.to_str().unwrap(), "--out", to.to_str().unwrap()];
    args.extend_from_slice(extra);
    run_ok(&args);
}

/// The files of `dir` with extension `ext`, by name.
fn files(dir: &Path, ext: &str) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(&format!(".{ext}")))
        .collect();
    v.sort();
    v
}

fn stems(names: &[String]) -> Vec<String> {
    names
        .iter()
        .map(|n| n.rsplit_once('.').unwrap().0.to_string())
        .collect()
}

/// Width and height of a PNG (its IHDR, the first chunk).
fn png_size(bytes: &[u8]) -> (u32, u32) {
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    let be = |i: usize| u32::from_be_bytes(bytes[i..i + 4].try_into().unwrap());
    (be(16), be(20))
}

#[test]
fn plot_redraws_the_run_figures_bit_for_bit_and_as_vectors() {
    let dir = tempfile::tempdir().unwrap();
    let out = results(dir.path());
    let pngs = files(&out, "png");
    assert_eq!(
        pngs,
        [
            "detectability_map_120kmh_el22-23.png",
            "difference_map_120kmh_el22-23_damage10pct_noise0pct.png",
            // `noisy_maps = [0.02]`: the noisy example at 2 %, none at 1 %.
            "difference_map_120kmh_el22-23_damage10pct_noise2pct.png",
            "max_difference_vs_damage.png",
            "pod_vs_damage_120kmh_el22-23.png",
            // The detection limits' ROC (issue 12; the study's hit/miss fits are all alike,
            // so no `pod_model_*` curve).
            "roc_120kmh_el22-23.png",
        ]
    );
    // PNG at the default 150 dpi: a 720 × 500 CSS-pixel line figure is 1125 × 781 pixels.
    let pod = std::fs::read(out.join("pod_vs_damage_120kmh_el22-23.png")).unwrap();
    assert_eq!(png_size(&pod), (1125, 781));

    // Redrawn from the Parquet tables: the same files, byte for byte.
    let again = dir.path().join("again");
    run_ok(&[
        "plot",
        out.to_str().unwrap(),
        "--out",
        again.to_str().unwrap(),
    ]);
    assert_eq!(files(&again, "png"), pngs);
    for n in &pngs {
        assert!(
            std::fs::read(out.join(n)).unwrap() == std::fs::read(again.join(n)).unwrap(),
            "{n} differs when redrawn"
        );
    }
    // At 300 dpi: twice the pixels of 150 dpi, resolution recorded (11 811 px/m).
    let hi = dir.path().join("hi");
    plot(&out, &hi, &["--dpi", "300"]);
    let pod = std::fs::read(hi.join("pod_vs_damage_120kmh_el22-23.png")).unwrap();
    assert_eq!(png_size(&pod), (2250, 1563));
    let phys = pod.windows(4).position(|w| w == b"pHYs").unwrap();
    let ppm = u32::from_be_bytes(pod[phys + 4..phys + 8].try_into().unwrap());
    assert_eq!(ppm, 11811);

    for (format, signature) in [("svg", &b"<svg"[..]), ("pdf", &b"%PDF-"[..])] {
        let v = dir.path().join(format);
        plot(&out, &v, &["--format", format]);
        let names = files(&v, format);
        assert_eq!(stems(&names), stems(&pngs), "{format}");
        for n in &names {
            let b = std::fs::read(v.join(n)).unwrap();
            assert!(b.starts_with(signature), "{n}");
        }
    }
    // Into the results folder itself: the run's figures redrawn in place, other formats
    // beside them; a new run removes those as stale (they are driveby's figures).
    plot(&out, &out, &["--format", "pdf"]);
    assert_eq!(stems(&files(&out, "pdf")), stems(&pngs));
    run_study(dir.path());
    assert!(files(&out, "pdf").is_empty());
    assert_eq!(files(&out, "png"), pngs);
}

#[test]
fn plot_refuses_what_is_not_a_results_folder_and_a_bad_dpi() {
    let dir = tempfile::tempdir().unwrap();
    let o = driveby()
        .args(["plot", dir.path().to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("no detectability.parquet"), "{err}");
    let o = driveby()
        .args(["plot", dir.path().to_str().unwrap(), "--dpi", "5"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("24..=2400"));
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}

/// Replaces every value of the float column `name` of `t` by `f(row, value)`.
fn set(t: &mut Table, name: &str, f: impl Fn(usize, f64) -> f64) {
    let c = t
        .columns
        .iter_mut()
        .find(|(n, _)| n == name)
        .map(|(_, c)| c)
        .unwrap_or_else(|| panic!("no column {name}"));
    match c {
        Column::F64(v) => v.iter_mut().enumerate().for_each(|(i, x)| *x = f(i, *x)),
        Column::OptF64(v) => v
            .iter_mut()
            .enumerate()
            .for_each(|(i, x)| *x = Some(f(i, x.unwrap_or(0.0)))),
        other => panic!("{name} is {other:?}"),
    }
}

#[test]
fn figures_of_absurd_tables_are_drawn_without_hanging_or_panicking() {
    let dir = tempfile::tempdir().unwrap();
    let out = results(dir.path());
    let rewrite = |name: &str, edit: &dyn Fn(&mut Table)| {
        let p = out.join(name);
        let mut t = Table::read_parquet(&p).unwrap();
        edit(&mut t);
        t.write(&p).unwrap();
    };
    // Noise levels of 1e306, infinite and NaN statistics, a damage grid collapsed to one
    // level, a map of NaN and ±∞ over one position.
    rewrite("detectability.parquet", &|t| {
        set(t, "noise_level", |i, v| {
            if v > 0.0 {
                1e306 * (1 + i % 3) as f64
            } else {
                v
            }
        });
        set(t, "di_noise_free", |i, _| {
            [f64::INFINITY, f64::NAN, 1e300][i % 3]
        });
        set(t, "pod", |i, v| if i % 4 == 0 { f64::NAN } else { v });
        set(t, "damage_level", |_, _| 0.05);
    });
    rewrite("summary.parquet", &|t| {
        set(t, "noise_level", |i, v| {
            if v > 0.0 {
                1e306 * (1 + i % 3) as f64
            } else {
                v
            }
        });
    });
    rewrite("scalograms.parquet", &|t| {
        set(t, "noise_level", |_, v| if v > 0.0 { 1e306 } else { v });
        set(t, "coefficient_diff", |i, _| {
            [f64::NAN, f64::INFINITY, -f64::INFINITY][i % 3]
        });
        set(t, "bogie_x_m", |_, _| 3.0);
    });
    let start = Instant::now();
    let mut child = driveby()
        .args(["plot", out.to_str().unwrap(), "--out"])
        .arg(dir.path().join("absurd"))
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if start.elapsed() > Duration::from_secs(60) {
            child.kill().unwrap();
            panic!("driveby plot hung on absurd tables");
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let mut err = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut err).unwrap();
    assert!(status.success(), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    let drawn = files(&dir.path().join("absurd"), "png");
    // Four figures of the paper's kinds, a noisy map and the ROC.
    assert_eq!(drawn.len(), 6, "{drawn:?}");
    // The noise level is in the file name as an ASCII number.
    assert!(
        drawn.iter().any(|n| n.contains("noise1e308pct")),
        "{drawn:?}"
    );
}
