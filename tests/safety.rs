//! Data safety (issue 15): a results folder belongs to one run at a time, nothing unverified
//! is ever used, a folder holds only what its manifest vouches for, and no command writes a
//! non-finite number or over its own input. Each test reproduced its defect before the fix;
//! the defects that are a command line's are tested through the built binary, the race with
//! two real processes on one folder.

use std::collections::BTreeSet;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, Output, Stdio};
use std::time::{Duration, Instant};

use driveby::output::journal::{self, Journal};
use driveby::study::from_toml_str;
use driveby::study::run::{RunOptions, backend_info};
use driveby::wavelet::CpuCwt;

use crate::common::{Interrupted, cpu_run, driveby};

/// The journal folder inside a results folder.
const JOURNAL: &str = ".driveby-journal";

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

[scan]
locations = 3
levels = 2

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
        .filter(|p| p.extension().is_some_and(|e| e == "parquet"))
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
    // Refused when the study is validated (since the physics branch sizes the margins).
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert_eq!(err.matches("margin_after_m").count(), 1, "{err}");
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

#[test]
fn r15_a_second_run_into_a_held_folder_is_refused_with_the_holders_pid() {
    let dir = tempfile::tempdir().unwrap();
    let s = write(dir.path(), "s.toml", &study_text(1, 16, 32, FEW_OUTPUTS));
    let out = dir.path().join("out");
    // This test process holds the folder as a running `driveby run` does: an advisory lock
    // on DIR/.driveby-lock holding its pid.
    std::fs::create_dir_all(&out).unwrap();
    let held = std::fs::File::create(out.join(".driveby-lock")).unwrap();
    held.try_lock().unwrap();
    writeln!(&held, "{}", std::process::id()).unwrap();
    let before = names(&out);
    let o = run(&s, &out, &["--quiet"]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    let pid = std::process::id().to_string();
    assert!(
        err.contains(&format!("pid {pid}")) && err.contains("another driveby run"),
        "{err}"
    );
    assert_eq!(names(&out), before, "the refused run wrote into the folder");
    drop(held);
    std::fs::remove_file(out.join(".driveby-lock")).unwrap();
    // Released: the next run goes ahead and leaves no lock behind.
    let o = run(&s, &out, &["--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!out.join(".driveby-lock").exists());
    assert_eq!(names(&out), vouched(&out));
}

#[test]
fn r15_two_real_runs_into_one_folder_one_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let s = write(dir.path(), "s.toml", &study_text(1, 64, 64, FEW_OUTPUTS));
    let out = dir.path().join("out");
    let mut a = driveby()
        .args(run_args(&s, &out))
        .arg("--quiet")
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pid = a.id().to_string();
    let lock = out.join(".driveby-lock");
    let held = wait_for(Duration::from_secs(20), || {
        std::fs::read_to_string(&lock).is_ok_and(|p| p.trim() == pid)
    });
    // The study takes seconds; B starts while A is still in its Monte Carlo phase.
    let a_running = a.try_wait().unwrap().is_none();
    let b = run(&s, &out, &["--quiet"]);
    if !(held && a_running) {
        stop(&mut a);
    }
    assert!(held, "run A never wrote its pid into {}", lock.display());
    assert!(
        a_running,
        "run A finished before run B started: the test proves nothing"
    );
    assert_eq!(b.status.code(), Some(2), "{}", stderr(&b));
    assert!(stderr(&b).contains(&format!("pid {pid}")), "{}", stderr(&b));
    let a_out = a.wait_with_output().unwrap();
    assert!(a_out.status.success(), "{}", stderr(&a_out));
    assert_eq!(names(&out), vouched(&out));
}

#[test]
fn r15_chunks_of_another_run_are_not_used_even_under_its_fingerprint() {
    let dir = tempfile::tempdir().unwrap();
    let a = write(dir.path(), "a.toml", &study_text(2017, 16, 32, FEW_OUTPUTS));
    let b = write(dir.path(), "b.toml", &study_text(2016, 16, 32, FEW_OUTPUTS));
    let out = dir.path().join("out");
    // Run A's chunks under run B's FINGERPRINT: what the race of two runs left behind.
    interrupted_journal(&a, &out, 3);
    let src = std::fs::read_to_string(&b).unwrap();
    let sb = from_toml_str(&src, &b).unwrap();
    let info = backend_info(&CpuCwt::new(), "test");
    let fp = journal::fingerprint(&sb, &info, RunOptions::default().chunk);
    std::fs::write(out.join(JOURNAL).join("FINGERPRINT"), fp).unwrap();
    assert_eq!(chunk_files(&out).len(), 3);
    let o = run(&b, &out, &[]);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(!err.contains("resuming"), "{err}");
    assert_eq!(manifest(&out)["resumed_chunks"], 0);
    let clean = dir.path().join("clean");
    assert!(run(&b, &clean, &["--quiet"]).status.success());
    assert!(
        tables(&out) == tables(&clean),
        "B's tables differ from a clean run of B"
    );
}

#[test]
fn r15_a_chunk_with_a_flipped_byte_is_recomputed_and_said() {
    let dir = tempfile::tempdir().unwrap();
    let s = write(dir.path(), "s.toml", &study_text(7, 16, 32, FEW_OUTPUTS));
    let out = dir.path().join("out");
    interrupted_journal(&s, &out, 3);
    let chunks = chunk_files(&out);
    assert_eq!(chunks.len(), 3);
    // One bit of one peak's value, where the file stores it.
    let victim = &chunks[1];
    crate::common::flip_a_stored_peak(victim);
    let o = run(&s, &out, &[]);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    let name = victim.file_name().unwrap().to_string_lossy().into_owned();
    let said: Vec<&str> = err
        .lines()
        .filter(|l| l.contains("failed verification"))
        .collect();
    assert_eq!(said.len(), 1, "{err}");
    assert!(
        said[0].contains(&name) && said[0].contains("checksum"),
        "{err}"
    );
    assert!(err.contains("resuming: 2 finished chunks"), "{err}");
    assert_eq!(manifest(&out)["resumed_chunks"], 2);
    let clean = dir.path().join("clean");
    assert!(run(&s, &clean, &["--quiet"]).status.success());
    assert!(
        tables(&out) == tables(&clean),
        "the tables differ from a clean run"
    );
}

#[test]
fn r15_a_smaller_rerun_leaves_only_what_its_manifest_lists_and_foreign_files() {
    let dir = tempfile::tempdir().unwrap();
    let big = write(dir.path(), "big.toml", &study_text(3, 16, 32, ALL_OUTPUTS));
    let out = dir.path().join("out");
    let o = run(&big, &out, &["--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let first = names(&out);
    assert!(
        first.len() > 8 && first.contains("scalograms.parquet"),
        "{first:?}"
    );
    let foreign = ["notes.txt", "my_plot.png", "summary.csv"];
    for f in foreign {
        std::fs::write(out.join(f), f).unwrap();
    }
    let small_text = study_text(3, 16, 32, FEW_OUTPUTS).replace("[0.0, 0.1, 0.2]", "[0.0, 0.1]");
    let small = write(dir.path(), "small.toml", &small_text);
    let o = run(&small, &out, &["--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let mut expected = vouched(&out);
    // detectability, summary, roc and pod_model (issue 12), and the manifest.
    assert_eq!(expected.len(), 5, "{expected:?}");
    expected.extend(foreign.iter().map(|f| f.to_string()));
    assert_eq!(names(&out), expected);
    for f in foreign {
        assert_eq!(std::fs::read_to_string(out.join(f)).unwrap(), f);
    }
}

#[test]
fn r15_a_run_killed_in_its_output_phase_leaves_nothing_after_the_rerun() {
    let dir = tempfile::tempdir().unwrap();
    let s = write(dir.path(), "s.toml", &study_text(5, 16, 32, ALL_OUTPUTS));
    let out = dir.path().join("out");
    let partial = |d: &Path| {
        std::fs::read_dir(d).is_ok_and(|r| {
            r.filter_map(|e| e.ok()).any(|e| {
                e.file_name()
                    .to_string_lossy()
                    .starts_with(".driveby-partial-")
            })
        })
    };
    // Killed (SIGKILL: no destructor runs) while a temporary output file exists; a few tries
    // in case one finishes between two looks.
    let mut caught = false;
    for _ in 0..5 {
        let mut child = driveby()
            .args(run_args(&s, &out))
            .arg("--quiet")
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        caught = wait_for(Duration::from_secs(60), || {
            partial(&out) || child.try_wait().unwrap().is_some()
        }) && partial(&out);
        stop(&mut child);
        if caught && partial(&out) {
            break;
        }
        caught = false;
    }
    assert!(caught, "never saw the output phase's temporary files");
    assert!(
        !out.join("manifest.json").exists(),
        "a manifest vouches for a partial folder"
    );
    let o = run(&s, &out, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!partial(&out), "{:?}", names(&out));
    assert_eq!(names(&out), vouched(&out));
}

#[test]
fn r15_a_run_killed_before_its_first_chunk_leaves_no_journal() {
    let dir = tempfile::tempdir().unwrap();
    let s = write(dir.path(), "s.toml", &study_text(5, 64, 64, FEW_OUTPUTS));
    let out = dir.path().join("out");
    let mut child = driveby()
        .args(run_args(&s, &out))
        .arg("--quiet")
        .spawn()
        .unwrap();
    // As soon as the folder exists: the run is past validation, before any chunk.
    assert!(wait_for(Duration::from_secs(20), || out.exists()));
    stop(&mut child);
    let journal = out.join(JOURNAL);
    if journal.exists() {
        assert!(
            !chunk_files(&out).is_empty(),
            "a journal without a chunk: {:?}",
            names(&journal)
        );
    }
    // And the next run is not troubled by whatever is left.
    let o = run(&s, &out, &["--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(names(&out), vouched(&out));
}

#[test]
fn r15_cwt_refuses_an_overflowing_transform_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("x.csv");
    signal_csv(&input, 1e308);
    let out = dir.path().join("w.parquet");
    let o = cwt(&input, &out, &["--scales", "10:20:5"]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("x.csv") && err.contains("scale 10") && err.contains("sample"),
        "{err}"
    );
    assert!(!out.exists());
    assert!(names(dir.path()).iter().all(|n| !n.starts_with(".driveby")));
    // The same signal at an ordinary size is fine.
    signal_csv(&input, 1.0);
    let o = cwt(&input, &out, &["--scales", "10:20:5"]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn r15_an_output_that_is_the_input_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("x.csv");
    signal_csv(&input, 1.0);
    let original = std::fs::read(&input).unwrap();
    let mut outs = vec![input.clone(), dir.path().join(".").join("x.csv")];
    #[cfg(unix)]
    {
        let link = dir.path().join("link.csv");
        std::os::unix::fs::symlink(&input, &link).unwrap();
        let hard = dir.path().join("hard.csv");
        std::fs::hard_link(&input, &hard).unwrap();
        outs.extend([link, hard]);
    }
    for out in &outs {
        let o = cwt(&input, out, &["--scales", "10:20:5"]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{}: {err}", out.display());
        assert!(err.contains("is the input file"), "{err}");
        assert_eq!(
            std::fs::read(&input).unwrap(),
            original,
            "{}",
            out.display()
        );
    }
}
