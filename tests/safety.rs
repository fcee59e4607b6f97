//! Data safety (issue 15): a results folder belongs to one run at a time, nothing unverified
//! is ever used, a folder holds only what its manifest vouches for, and no command writes a
//! non-finite number or over its own input. Each test reproduced its defect before the fix;
//! the defects that are a command line's are tested through the built binary, the race with
//! two real processes on one folder.

use std::collections::BTreeSet;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Output, Stdio};
use std::time::{Duration, Instant};

use driveby::output::journal::{self, Journal};
use driveby::study::from_toml_str;
use driveby::study::run::{RunOptions, backend_info};
use driveby::wavelet::CpuCwt;

use crate::common::{Interrupted, cpu_run, driveby};

/// The journal folder and its lock file inside a results folder.
const JOURNAL: &str = ".driveby-journal";
const LOCK: &str = "LOCK";

/// A small study on the paper's model (CPU, coarse scales); `outputs` is the body of its
/// `[outputs]` section.
fn study_text(seed: u64, realisations: usize, null_pairs: usize, outputs: &str) -> String {
    format!(
        r#"name = "safety"
seed = {seed}
realisations = {realisations}
null_pairs = {null_pairs}
speeds_kmh = [100, 120]

[damage]
levels = [0.0, 0.1, 0.2]
elements = [22, 23]

[noise]
levels = [0.0, 0.01, 0.02]
reference = "std"

[wavelet]
scales = {{ start = 10, end = 50, step = 5 }}
backend = "cpu"

[outputs]
{outputs}
"#
    )
}

/// Every output a study can ask for.
const ALL_OUTPUTS: &str =
    "realisations = true\nsignals = true\nscalograms = [0.1, 0.2]\nplots = true";
/// The two tables only.
const FEW_OUTPUTS: &str = "realisations = false\nsignals = false\nscalograms = []\nplots = false";

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn run_args(study: &Path, out: &Path) -> Vec<String> {
    vec![
        "run".into(),
        study.display().to_string(),
        "--out".into(),
        out.display().to_string(),
    ]
}

fn run(study: &Path, out: &Path, extra: &[&str]) -> Output {
    driveby()
        .args(run_args(study, out))
        .args(extra)
        .output()
        .unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The names in `dir` (hidden ones too).
fn names(dir: &Path) -> BTreeSet<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect()
}

/// `manifest.json` and every file it lists, or nothing when there is no manifest.
fn vouched(dir: &Path) -> BTreeSet<String> {
    let Ok(bytes) = std::fs::read(dir.join("manifest.json")) else {
        return BTreeSet::new();
    };
    let m: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
    let mut set: BTreeSet<String> = m["files"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f.as_str().unwrap().to_string())
        .collect();
    set.insert("manifest.json".into());
    set
}

fn manifest(dir: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(dir.join("manifest.json")).unwrap()).unwrap()
}

/// Waits up to `limit` for `ready`; whether it came.
fn wait_for(limit: Duration, mut ready: impl FnMut() -> bool) -> bool {
    let t = Instant::now();
    while t.elapsed() < limit {
        if ready() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    ready()
}

/// Kills and reaps `child` if it still runs.
fn stop(child: &mut Child) {
    let _ = child.kill();
    let _ = child.wait();
}

/// The chunk files of the journal in `out`, sorted.
fn chunk_files(out: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(out.join(JOURNAL))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "bin"))
        .collect();
    v.sort();
    v
}

/// Leaves in `out` the journal of `study` stopped after `chunks` chunks, as `driveby run`
/// (CPU backend, its chunk size) would have.
fn interrupted_journal(study: &Path, out: &Path, chunks: usize) {
    let src = std::fs::read_to_string(study).unwrap();
    let s = from_toml_str(&src, study).unwrap();
    let chunk = RunOptions::default().chunk;
    let info = backend_info(&CpuCwt::new(), "test");
    let (j, _) = Journal::open(out, &journal::fingerprint(&s, &info, chunk)).unwrap();
    let stopped = Interrupted {
        inner: j,
        left: chunks.into(),
    };
    assert!(cpu_run(&s, chunk, &stopped).is_err());
}

/// detectability.parquet and summary.parquet of `out`, as bytes.
fn tables(out: &Path) -> Vec<Vec<u8>> {
    ["detectability.parquet", "summary.parquet"]
        .iter()
        .map(|f| std::fs::read(out.join(f)).unwrap())
        .collect()
}

/// A CSV signal file with a `time_s` column (Δ = 1 ms) and column `x`.
fn signal_csv(path: &Path, amplitude: f64) {
    let mut text = String::from("time_s,x\n");
    for i in 0..600 {
        let t = i as f64 * 1e-3;
        text.push_str(&format!("{t:e},{:e}\n", amplitude * (0.3 * i as f64).sin()));
    }
    std::fs::write(path, text).unwrap();
}

fn cwt(input: &Path, out: &Path, scales: &[&str]) -> Output {
    driveby()
        .args(["cwt", "--input"])
        .arg(input)
        .args(["--column", "x", "--backend", "cpu"])
        .args(scales)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

#[test]
fn r15_each_error_source_is_printed_once() {
    let dir = tempfile::tempdir().unwrap();
    let s = write(dir.path(), "s.toml", &study_text(1, 16, 32, FEW_OUTPUTS));
    let file = write(dir.path(), "a_file", "");
    let o = run(&s, &file.join("sub"), &["--quiet"]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.matches("os error").count(), 1, "{err}");
    // An engine error with a source (the solver's).
    let short = write(
        dir.path(),
        "short.toml",
        &format!(
            "{}\n[track]\nmargin_after_m = 2\n",
            study_text(1, 16, 32, FEW_OUTPUTS)
        ),
    );
    let o = run(&short, &dir.path().join("out"), &["--quiet"]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.matches("margin_after_m = 2 m").count(), 1, "{err}");
}

#[test]
fn r15_a_study_file_over_the_size_cap_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    // A valid study with a 2 MiB comment.
    let mut text = study_text(1, 16, 32, FEW_OUTPUTS);
    text.push_str(&format!("# {}\n", "x".repeat(2 << 20)));
    let big = write(dir.path(), "big.toml", &text);
    let o = driveby().arg("validate").arg(&big).output().unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("big.toml") && err.contains("1 MiB"), "{err}");
    // An endless file is read no further than the cap.
    if Path::new("/dev/zero").exists() {
        let mut child = driveby()
            .args(["validate", "/dev/zero"])
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let done = wait_for(Duration::from_secs(20), || {
            child.try_wait().unwrap().is_some()
        });
        if !done {
            stop(&mut child);
        }
        assert!(done, "validate /dev/zero did not stop");
        let o = child.wait_with_output().unwrap();
        assert_eq!(o.status.code(), Some(1));
        assert!(stderr(&o).contains("1 MiB"), "{}", stderr(&o));
    }
}

#[test]
fn r15_a_large_study_text_is_kept_once_in_the_manifest() {
    let dir = tempfile::tempdir().unwrap();
    let mut text = study_text(1, 16, 32, FEW_OUTPUTS);
    text.push_str(&format!("# {}\n", "x".repeat(100_000)));
    let s = write(dir.path(), "s.toml", &text);
    let out = dir.path().join("out");
    let o = run(&s, &out, &["--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let m = manifest(&out);
    assert_eq!(m["study"]["text"].as_str(), Some(text.as_str()));
    let sha = m["study"]["sha256"].as_str().unwrap().to_string();
    for f in ["detectability.parquet", "summary.parquet"] {
        let len = std::fs::metadata(out.join(f)).unwrap().len();
        assert!(len < 50_000, "{f} holds {len} bytes: the study text again?");
        let bytes = std::fs::read(out.join(f)).unwrap();
        let text = String::from_utf8_lossy(&bytes);
        assert!(text.contains(&sha), "{f} does not name the study's hash");
    }
}

#[test]
fn r15_cwt_refuses_repeated_scales_and_scales_at_nyquist_like_a_study() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("x.csv");
    signal_csv(&input, 1.0);
    let out = dir.path().join("w.parquet");
    for (scales, needle) in [
        (&["--scales-list", "10,20,10"][..], "scale 10 is repeated"),
        (&["--scales-list", "0.4,10"][..], "Nyquist"),
        (&["--scales", "0.25:2:0.25"][..], "Nyquist"),
        (
            &["--band-hz", "100:500", "--scale-count", "4"][..],
            "Nyquist",
        ),
    ] {
        let o = cwt(&input, &out, scales);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{scales:?}: {err}");
        assert!(err.contains(needle), "{scales:?}: {err}");
        assert!(!out.exists());
    }
}
