//! Sharded runs (issue 10): `driveby run --shard I/N` then `driveby merge` against an
//! unsharded `driveby run` of the same study, the reference. Every table of the merged
//! dataset must equal the reference's, row for row and bit for bit, with the same key–value
//! metadata (and the same file bytes); `manifest.json` too, timings aside. Refusals (a mix
//! of studies, a missing shard, a corrupt chunk) exit non-zero and write nothing.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

use arrow_array::{Array, Float64Array, RecordBatch};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;

use driveby::study::from_toml_str;
use driveby::study::run::shard::chunk_plan;
use driveby::study::run::{
    ChunkKey, ChunkStore, NoProgress, RunOptions, backend_info, run_chunks, run_resumable,
};
use driveby::wavelet::{CpuCwt, Peak};

use crate::common::driveby;

/// A small study on the paper's model: two speeds, 150 realisations and 70 null pairs, so
/// 3 + 2 chunks of 64 per speed; `extra` goes into `[wavelet]`.
fn study_text(extra: &str) -> String {
    format!(
        r#"
name = "tiny"
seed = 11
realisations = 150
null_pairs = 70
speeds_kmh = [100, 120]

[damage]
levels = [0.0, 0.1]
elements = [22, 23]

[noise]
levels = [0.0, 0.02]
reference = "std"

[wavelet]
scales = [10, 20, 30, 40, 50]
backend = "cpu"
{extra}

[scan]
locations = 3
levels = 2

[outputs]
realisations = true
signals = false
scalograms = []
plots = false
"#
    )
}

/// A factorial variability study (configurations none, payload, …), a chunk of null pairs
/// and one of realisations each.
fn variability_text() -> String {
    study_text("")
        .replace("speeds_kmh = [100, 120]\n", "")
        .replace("realisations = 150", "realisations = 2")
        .replace("null_pairs = 70", "null_pairs = 20")
        + "\n[variability]\nbaseline_passes = 2\nfactorial = true\n\
           speed_kmh = 120\npayload_kg = { uniform = [0, 3000] }\n"
}

fn run(args: &[&str], dir: &Path) -> std::process::Output {
    driveby().args(args).current_dir(dir).output().unwrap()
}

fn ok(o: &std::process::Output) -> String {
    let stderr = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(o.status.success(), "{stderr}");
    stderr
}

fn batches(path: &Path) -> (Vec<(String, String)>, Vec<RecordBatch>) {
    let b = ParquetRecordBatchReaderBuilder::try_new(File::open(path).unwrap()).unwrap();
    let mut meta: Vec<(String, String)> = b
        .schema()
        .metadata()
        .iter()
        .map(|(k, v)| (k.clone(), v.clone()))
        .collect();
    meta.sort();
    (meta, b.build().unwrap().map(Result::unwrap).collect())
}

/// Every Parquet table of `got` equals `want`'s: metadata, schema, and each column bit for
/// bit (floats by their bits, so NaN equals NaN and −0 does not equal 0); the same files;
/// the same manifest but for its timings.
fn assert_same_dataset(want: &Path, got: &Path) {
    assert_same_dataset_but(want, got, &[]);
}

/// [`assert_same_dataset`], the manifest's `ignored` entries aside too.
fn assert_same_dataset_but(want: &Path, got: &Path, ignored: &[&str]) {
    let names = |d: &Path| {
        let mut v: Vec<String> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| !n.starts_with('.'))
            .collect();
        v.sort();
        v
    };
    assert_eq!(names(want), names(got), "{}", got.display());
    for name in names(want).iter().filter(|n| n.ends_with(".parquet")) {
        let (mw, bw) = batches(&want.join(name));
        let (mg, bg) = batches(&got.join(name));
        assert_eq!(mw, mg, "{name}: metadata");
        let rows = |b: &[RecordBatch]| b.iter().map(RecordBatch::num_rows).sum::<usize>();
        assert_eq!(rows(&bw), rows(&bg), "{name}: rows");
        assert!(rows(&bw) > 0, "{name}: empty");
        for (w, g) in bw.iter().zip(&bg) {
            assert_eq!(w.schema(), g.schema(), "{name}: schema");
            for (c, field) in w.schema().fields().iter().enumerate() {
                let (a, b) = (w.column(c), g.column(c));
                match a.as_any().downcast_ref::<Float64Array>() {
                    Some(fa) => {
                        let fb = b.as_any().downcast_ref::<Float64Array>().unwrap();
                        let bits = |x: &Float64Array| {
                            (0..x.len())
                                .map(|i| x.is_valid(i).then(|| x.value(i).to_bits()))
                                .collect::<Vec<_>>()
                        };
                        assert_eq!(bits(fa), bits(fb), "{name}: column {}", field.name());
                    }
                    None => assert_eq!(a.to_data(), b.to_data(), "{name}: {}", field.name()),
                }
            }
        }
        assert_eq!(
            std::fs::read(want.join(name)).unwrap(),
            std::fs::read(got.join(name)).unwrap(),
            "{name}: file bytes"
        );
    }
    let manifest = |d: &Path| {
        let mut m: serde_json::Value =
            serde_json::from_slice(&std::fs::read(d.join("manifest.json")).unwrap()).unwrap();
        let o = m.as_object_mut().unwrap();
        o.remove("timings_s");
        // The effort of this process (a merge of a variability study simulates no pass).
        o.remove("passes_simulated");
        for k in ignored {
            o.remove(*k);
        }
        m
    };
    assert_eq!(manifest(want), manifest(got), "manifest.json");
}

/// Runs `study.toml` in `dir` unsharded into `full`, then in each of `counts` shards and
/// merges them into `merged-N`; every merged dataset must be the unsharded one.
fn sharded_equals_unsharded(dir: &Path, counts: &[usize]) {
    ok(&run(&["run", "study.toml", "--out", "full"], dir));
    for &n in counts {
        let mut shards = Vec::new();
        for i in 1..=n {
            let out = format!("s{n}/{i}");
            // Shards on machines of other core counts (the backend's description names its
            // threads) merge all the same: the run fingerprint holds the backend class only.
            let threads = (1 + i % 2).to_string();
            let stderr = ok(&run(
                &[
                    "run",
                    "study.toml",
                    "--shard",
                    &format!("{i}/{n}"),
                    "--out",
                    &out,
                    "--threads",
                    &threads,
                ],
                dir,
            ));
            assert!(stderr.contains(&format!("shard {i}/{n}:")), "{stderr}");
            // A shard writes no statistics.
            assert!(!dir.join(&out).join("detectability.parquet").exists());
            shards.push(out);
        }
        let merged = format!("merged-{n}");
        let mut args = vec!["merge"];
        args.extend(shards.iter().map(String::as_str));
        args.extend(["--out", &merged]);
        ok(&run(&args, dir));
        assert_same_dataset(&dir.join("full"), &dir.join(&merged));
    }
}

fn setup(text: &str) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("study.toml"), text).unwrap();
    dir
}

#[test]
fn crn_shards_merge_bit_for_bit_into_the_unsharded_dataset() {
    let dir = setup(&study_text(""));
    sharded_equals_unsharded(dir.path(), &[1, 2, 3, 7]);
}

#[test]
fn direct_shards_merge_bit_for_bit_into_the_unsharded_dataset() {
    let dir = setup(&study_text("method = \"direct\""));
    sharded_equals_unsharded(dir.path(), &[1, 2, 3, 7]);
}

/// [`study_text`] with a pass-count sweep (`[passes]`): 3 more points a speed, (1, 1),
/// (1, 2) and (2, 1), each with its own null and indicator chunks (`…-b1t2`).
fn pass_sweep_text(extra: &str) -> String {
    format!(
        "{}\n[passes]\ntested = [1, 2]\nbaseline = [1, 2]\n",
        study_text(extra)
    )
}

#[test]
fn pass_sweep_shards_merge_bit_for_bit_into_the_unsharded_dataset() {
    let dir = setup(&pass_sweep_text(""));
    sharded_equals_unsharded(dir.path(), &[2, 5]);
    // The sweep's tables are among those compared, and a shard held the sweep's chunks.
    let full = dir.path().join("full");
    assert!(full.join("pass_sweep.parquet").is_file());
    assert!(full.join("pass_sweep_summary.parquet").is_file());
    let plan = chunk_plan(
        &from_toml_str(&pass_sweep_text(""), Path::new("study.toml")).unwrap(),
        64,
    );
    // 2 speeds × (1 + 3 points) × (2 null + 3 indicator chunks).
    assert_eq!(plan.chunks.len(), 2 * 4 * 5);
    let names: Vec<String> = (1..=2)
        .flat_map(|i| chunk_files(&dir.path().join(format!("s2/{i}"))))
        .collect();
    for c in &plan.chunks {
        assert!(names.contains(&c.key.file_name()), "{}", c.key.file_name());
    }
    assert!(
        names.iter().any(|n| n.ends_with("-b1t2.parquet")),
        "{names:?}"
    );
}

#[test]
fn variability_shards_merge_bit_for_bit_into_the_unsharded_dataset() {
    let dir = setup(&variability_text());
    sharded_equals_unsharded(dir.path(), &[3]);
}

fn shard_all(dir: &Path, study: &str, n: usize, prefix: &str) -> Vec<String> {
    (1..=n)
        .map(|i| {
            let out = format!("{prefix}{i}");
            ok(&run(
                &["run", study, "--shard", &format!("{i}/{n}"), "--out", &out],
                dir,
            ));
            out
        })
        .collect()
}

/// `merge` refuses and writes nothing: exit 1, the rule in the message, no `--out`.
fn refused(dir: &Path, shards: &[&str], expect: &[&str]) {
    let mut args = vec!["merge"];
    args.extend(shards);
    args.extend(["--out", "refused"]);
    let o = run(&args, dir);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    for e in expect {
        assert!(stderr.contains(e), "no `{e}` in:\n{stderr}");
    }
    assert!(!dir.join("refused").exists(), "merge wrote {stderr}");
}

/// [`study_text`] with three speeds: the assignment keeps a speed's chunks on one shard
/// (their template bank is most of the study's cost), so three shards each hold a speed.
fn three_speeds() -> String {
    study_text("").replace("speeds_kmh = [100, 120]", "speeds_kmh = [100, 110, 120]")
}

#[test]
fn merge_refuses_missing_mixed_and_corrupt_chunks_and_writes_nothing() {
    let dir = setup(&three_speeds());
    let d = dir.path();
    let s = shard_all(d, "study.toml", 3, "a");
    // A missing shard: its chunks are listed by name.
    let owned: Vec<String> = std::fs::read_dir(d.join("a3/chunks"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".parquet"))
        .collect();
    assert!(!owned.is_empty());
    let mut expect = vec!["chunks are in none of the 2 shard folders"];
    expect.extend(owned.iter().map(String::as_str));
    refused(d, &[&s[0], &s[1]], &expect);
    // A mix of studies: another seed is another study hash.
    std::fs::write(
        d.join("other.toml"),
        three_speeds().replace("seed = 11", "seed = 12"),
    )
    .unwrap();
    let o = shard_all(d, "other.toml", 3, "b");
    refused(
        d,
        &[&s[0], &s[1], &o[2]],
        &["belong to different runs", "study hash"],
    );
    // A corrupt chunk: named with the checksum rule.
    let victim = d.join("a2/chunks").join(
        std::fs::read_dir(d.join("a2/chunks"))
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .find(|n| n.ends_with(".parquet"))
            .unwrap(),
    );
    crate::common::flip_a_stored_peak(&victim);
    refused(
        d,
        &[&s[0], &s[1], &s[2]],
        &[victim.file_name().unwrap().to_str().unwrap(), "checksum"],
    );
    // Rerunning the damaged shard recomputes that chunk; the same shard twice (a scheduler
    // retry) is identical where repeated, and the merge then goes through.
    let stderr = ok(&run(
        &["run", "study.toml", "--shard", "2/3", "--out", "a2"],
        d,
    ));
    assert!(stderr.contains("resuming"), "{stderr}");
    copy_dir(&d.join("a2"), &d.join("a2-retry"));
    ok(&run(
        &["merge", &s[0], &s[1], &s[2], "a2-retry", "--out", "merged"],
        d,
    ));
    ok(&run(&["run", "study.toml", "--out", "full"], d));
    assert_same_dataset(&d.join("full"), &d.join("merged"));
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let target: PathBuf = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), target).unwrap();
        }
    }
}

fn chunk_files(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir.join("chunks"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".parquet"))
        .collect();
    v.sort();
    v
}

/// `validate --shards N` prints the chunks each shard then writes; `status` says done (exit
/// 0) until a chunk goes, then names it (exit 3).
#[test]
fn validate_prints_the_assignment_the_shards_follow_and_status_lists_missing_chunks() {
    let dir = setup(&study_text(""));
    let d = dir.path();
    let s = shard_all(d, "study.toml", 2, "c");
    let o = run(&["validate", "study.toml", "--shards", "2"], d);
    let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(o.status.success(), "{stdout}");
    for (i, shard) in s.iter().enumerate() {
        let line = stdout
            .lines()
            .find(|l| l.starts_with(&format!("shard {}/2:", i + 1)))
            .unwrap_or_else(|| panic!("{stdout}"));
        let mut printed: Vec<String> = line
            .rsplit_once(": ")
            .unwrap()
            .1
            .split(' ')
            .map(str::to_string)
            .collect();
        printed.sort();
        assert_eq!(printed, chunk_files(&d.join(shard)), "{line}");
    }
    let o = run(&["status", &s[0], &s[1]], d);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let gone = chunk_files(&d.join(&s[1])).remove(0);
    std::fs::remove_file(d.join(&s[1]).join("chunks").join(&gone)).unwrap();
    let o = run(&["status", &s[0], &s[1]], d);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(3), "{stdout}");
    assert!(stdout.contains(&format!("missing: {gone}")), "{stdout}");
}

/// The generated Slurm scripts, run by bash as Slurm would run them (the `#SBATCH` lines
/// are comments to bash): four array tasks with Slurm's variables, then the merge job; the
/// dataset is the unsharded one. `submit.sh` chains the merge on the array.
#[test]
fn the_generated_slurm_array_and_merge_jobs_give_the_unsharded_dataset() {
    let dir = setup(&study_text(""));
    let d = dir.path();
    ok(&run(
        &[
            "slurm",
            "study.toml",
            "--shards",
            "4",
            "--out",
            "res",
            "--cpus-per-task",
            "1",
        ],
        d,
    ));
    let slurm = d.join("res/slurm");
    let array = std::fs::read_to_string(slurm.join("shards.sbatch")).unwrap();
    assert!(array.contains("#SBATCH --array=0-3\n"), "{array}");
    let submit = std::fs::read_to_string(slurm.join("submit.sh")).unwrap();
    assert!(submit.contains("--dependency=afterok:"), "{submit}");
    for i in 0..4 {
        let o = std::process::Command::new("bash")
            .arg(slurm.join("shards.sbatch"))
            .env("SLURM_ARRAY_TASK_ID", i.to_string())
            .env("SLURM_ARRAY_TASK_COUNT", "4")
            .env("SLURM_CPUS_PER_TASK", "1")
            .output()
            .unwrap();
        let stderr = ok(&o);
        assert!(stderr.contains("SLURM_ARRAY_TASK_ID="), "{stderr}");
    }
    ok(&std::process::Command::new("bash")
        .arg(slurm.join("merge.sbatch"))
        .output()
        .unwrap());
    // The reference names the study as the scripts do (manifest.json records the path).
    let study = d.join("study.toml");
    ok(&run(&["run", study.to_str().unwrap(), "--out", "full"], d));
    assert_same_dataset(&d.join("full"), &d.join("res/merged"));
}

/// The Kubernetes manifest: an Indexed Job of 3 completions and a merge Job; their commands,
/// run with `/data` the test's folder and `JOB_COMPLETION_INDEX` 0–2, give the dataset.
#[test]
fn the_generated_kubernetes_jobs_give_the_unsharded_dataset() {
    let dir = setup(&study_text(""));
    let d = dir.path();
    let o = run(
        &[
            "k8s",
            "study.toml",
            "--shards",
            "3",
            "--image",
            "example/driveby:1",
        ],
        d,
    );
    ok(&o);
    let yaml = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        yaml.contains("completionMode: Indexed\n  completions: 3\n"),
        "{yaml}"
    );
    let commands: Vec<String> = yaml
        .lines()
        .filter_map(|l| l.trim().strip_prefix("command: "))
        .map(|c| {
            let v: Vec<String> = serde_json::from_str(c).unwrap();
            v[2].replace("/data", d.to_str().unwrap())
        })
        .collect();
    assert_eq!(commands.len(), 2, "{yaml}");
    let bin = PathBuf::from(env!("CARGO_BIN_EXE_driveby"));
    let path = format!(
        "{}:{}",
        bin.parent().unwrap().display(),
        std::env::var("PATH").unwrap_or_default()
    );
    for (i, cmd) in
        [0, 1, 2, 3]
            .iter()
            .zip([&commands[0], &commands[0], &commands[0], &commands[1]])
    {
        let o = std::process::Command::new("sh")
            .args(["-c", cmd])
            .env("PATH", &path)
            .env("JOB_COMPLETION_INDEX", i.to_string())
            .current_dir(d)
            .output()
            .unwrap();
        ok(&o);
    }
    let study = d.join("study.toml");
    ok(&run(&["run", study.to_str().unwrap(), "--out", "full"], d));
    assert_same_dataset(&d.join("full"), &d.join("results/tiny/merged"));
}

/// The chunk files (finished, not temporaries) in `dir`, or none when it does not exist.
fn chunks_in(dir: &Path) -> usize {
    std::fs::read_dir(dir).map_or(0, |d| {
        d.filter_map(Result::ok)
            .filter(|e| {
                let n = e.file_name().to_string_lossy().into_owned();
                !n.starts_with('.') && n.ends_with(".parquet")
            })
            .count()
    })
}

/// Starts `driveby ARGS` in `dir` and kills it with SIGKILL (no destructor, no handler runs)
/// as soon as `chunks` holds at least 2 chunk files. Returns how many it held then, or `None`
/// when the run ended first.
fn kill_after_two_chunks(dir: &Path, args: &[&str], chunks: &Path) -> Option<usize> {
    let mut child = driveby()
        .args(args)
        .arg("--quiet")
        .current_dir(dir)
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t = Instant::now();
    let mut held = None;
    while t.elapsed() < Duration::from_secs(120) {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        let n = chunks_in(chunks);
        if n >= 2 {
            child.kill().unwrap(); // SIGKILL on Unix
            held = Some(n);
            break;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    let _ = child.kill();
    let _ = child.wait();
    held
}

/// Item 5: a shard, and a plain run, killed with SIGKILL after some of their chunks exist
/// and run again, lose nothing: the rerun resumes from every chunk the killed one finished,
/// and the results are those of an uninterrupted run, bit for bit.
#[test]
fn a_shard_or_a_run_killed_with_sigkill_resumes_and_gives_the_same_bits() {
    // 10 + 2 chunks a speed, each slow enough (41 scales, every noisy signal transformed)
    // to be caught between two.
    let text = study_text("method = \"direct\"")
        .replace("realisations = 150", "realisations = 640")
        .replace(
            "scales = [10, 20, 30, 40, 50]",
            "scales = { start = 10, end = 50, step = 1 }",
        );
    let dir = setup(&text);
    let d = dir.path();
    ok(&run(&["run", "study.toml", "--out", "full"], d));
    // The shard: killed, counted, run again.
    let owned = {
        let o = run(&["validate", "study.toml", "--shards", "2"], d);
        let out = String::from_utf8_lossy(&o.stdout).into_owned();
        let line = out
            .lines()
            .find(|l| l.starts_with("shard 1/2:"))
            .unwrap()
            .to_string();
        line.rsplit_once(": ").unwrap().1.split(' ').count()
    };
    let shard = ["run", "study.toml", "--shard", "1/2", "--out", "k1"];
    let held = kill_after_two_chunks(d, &shard, &d.join("k1/chunks"))
        .expect("the shard finished before it could be killed");
    assert!(chunks_in(&d.join("k1/chunks")) >= held);
    let stderr = ok(&run(&shard, d));
    if held < owned {
        assert!(stderr.contains("resuming: "), "{stderr}");
        let resumed: usize = stderr
            .split("resuming: ")
            .nth(1)
            .and_then(|r| r.split(' ').next())
            .and_then(|n| n.parse().ok())
            .unwrap_or_else(|| panic!("{stderr}"));
        assert!(
            resumed >= held,
            "resumed {resumed} of the {held} chunks there: {stderr}"
        );
    }
    assert_eq!(chunks_in(&d.join("k1/chunks")), owned);
    ok(&run(
        &["run", "study.toml", "--shard", "2/2", "--out", "k2"],
        d,
    ));
    ok(&run(&["merge", "k1", "k2", "--out", "merged"], d));
    assert_same_dataset(&d.join("full"), &d.join("merged"));
    // The plain run: its journal resumes it the same way.
    let plain = ["run", "study.toml", "--out", "killed"];
    let held = kill_after_two_chunks(d, &plain, &d.join("killed/.driveby-journal"))
        .expect("the run finished before it could be killed");
    let stderr = ok(&run(&plain, d));
    assert!(
        stderr.contains("resuming: "),
        "killed with {held} chunks, the rerun did not resume: {stderr}"
    );
    assert!(!d.join("killed/.driveby-journal").exists());
    // It resumed the chunks the killed run finished: the manifest says how many.
    let m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("killed/manifest.json")).unwrap()).unwrap();
    assert!(m["resumed_chunks"].as_u64().unwrap() >= held as u64, "{m}");
    assert_same_dataset_but(&d.join("full"), &d.join("killed"), &["resumed_chunks"]);
}

/// A chunk's peaks as (value bits, scale index, sample).
type PeakBits = Vec<(u64, usize, usize)>;

/// Keeps every chunk it is given; wants the chunks of `want` only (all when `None`).
struct Recording {
    want: Option<std::collections::HashSet<ChunkKey>>,
    saved: std::sync::Mutex<std::collections::HashMap<ChunkKey, PeakBits>>,
}

impl ChunkStore for Recording {
    fn load(&self, _: &ChunkKey) -> Option<Vec<Peak>> {
        None
    }
    fn save(&self, key: &ChunkKey, peaks: &[Peak]) -> Result<(), String> {
        let bits = peaks
            .iter()
            .map(|p| (p.value.to_bits(), p.scale_index, p.sample))
            .collect();
        assert!(
            self.saved.lock().unwrap().insert(*key, bits).is_none(),
            "{} computed twice",
            key.file_name()
        );
        Ok(())
    }
    fn wanted(&self, key: &ChunkKey) -> bool {
        self.want.as_ref().is_none_or(|w| w.contains(key))
    }
    fn flush(&self) -> Result<(), String> {
        Ok(())
    }
}

/// `run_chunks` with any subset of the chunks wanted — here chunk i of the plan by shard
/// i mod 3, which splits every speed's (configuration's) chunks across the shards, however
/// `assign` would deal them — computes exactly those chunks, with the peaks of an unsharded
/// run, bit for bit, and simulates only the clean passes they read.
#[test]
fn any_subset_of_chunks_computed_alone_has_the_unsharded_peaks() {
    let cases = [
        ("crn", study_text(""), 4 + 12),
        ("direct", study_text("method = \"direct\""), 4 + 12),
        ("passes", pass_sweep_text(""), 4 + 12),
        (
            "passes, direct",
            pass_sweep_text("method = \"direct\""),
            4 + 12,
        ),
        ("variability", variability_text(), 0),
    ];
    for (name, text, shard_passes) in cases {
        let study = from_toml_str(&text, Path::new("study.toml")).unwrap();
        let chunk = 16;
        let cpu = CpuCwt::new();
        let options = RunOptions { chunk };
        let all = Recording {
            want: None,
            saved: Default::default(),
        };
        let full = run_resumable(
            &study,
            &cpu,
            backend_info(&cpu, "test"),
            &options,
            &NoProgress,
            &all,
        )
        .unwrap();
        let plan = chunk_plan(&study, chunk);
        let full = (full, all.saved.into_inner().unwrap());
        assert_eq!(
            full.1.len(),
            plan.chunks.len(),
            "{name}: the plan is the engine's"
        );
        let mut got = std::collections::HashMap::new();
        for shard in 0..3 {
            let mine: std::collections::HashSet<ChunkKey> = plan
                .chunks
                .iter()
                .enumerate()
                .filter(|(i, _)| i % 3 == shard)
                .map(|(_, c)| c.key)
                .collect();
            let store = Recording {
                want: Some(mine.clone()),
                saved: Default::default(),
            };
            let r = run_chunks(&study, &cpu, &options, &NoProgress, &store).unwrap();
            let saved = store.saved.into_inner().unwrap();
            let keys: std::collections::HashSet<ChunkKey> = saved.keys().copied().collect();
            assert_eq!(keys, mine, "{name}: shard {shard} computed other chunks");
            if shard_passes > 0 {
                // Both speeds' indicator chunks are among every shard's (10 a speed): each
                // simulates all 2 passes of each speed, the unsharded run's 4, and the scan's
                // 3 × 2 templates of each speed.
                assert_eq!(r.passes_simulated, shard_passes, "{name}");
                assert_eq!(full.0.passes_simulated, 4 + 12, "{name}");
            }
            got.extend(saved);
        }
        for (k, peaks) in &full.1 {
            assert!(got[k] == *peaks, "{name}: chunk {} differs", k.file_name());
        }
    }
}

/// A shard whose chunks are a speed's null chunks only simulates that speed's healthy pass
/// (and the scan's template bank of that speed, 3 × 2 templates, which the null pairs' scan
/// statistic correlates against).
#[test]
fn null_chunks_alone_read_the_healthy_pass_alone() {
    let study = from_toml_str(&study_text(""), Path::new("study.toml")).unwrap();
    let cpu = CpuCwt::new();
    let plan = chunk_plan(&study, 64);
    let store = Recording {
        want: Some(
            plan.chunks
                .iter()
                .filter(|c| c.key.null && c.key.speed_index == 1)
                .map(|c| c.key)
                .collect(),
        ),
        saved: Default::default(),
    };
    let r = run_chunks(&study, &cpu, &RunOptions::default(), &NoProgress, &store).unwrap();
    assert_eq!(r.passes_simulated, 1 + 6);
    assert_eq!(store.saved.into_inner().unwrap().len(), 2);
}

/// Serves the chunks `saved` holds (a merge's or a resumed run's store).
struct Replay(std::collections::HashMap<ChunkKey, PeakBits>);

impl ChunkStore for Replay {
    fn load(&self, key: &ChunkKey) -> Option<Vec<Peak>> {
        self.0.get(key).map(|bits| {
            bits.iter()
                .map(|&(v, scale_index, sample)| Peak {
                    value: f64::from_bits(v),
                    scale_index,
                    sample,
                })
                .collect()
        })
    }
    fn save(&self, key: &ChunkKey, _: &[Peak]) -> Result<(), String> {
        panic!("{} computed though it is stored", key.file_name())
    }
    fn flush(&self) -> Result<(), String> {
        Ok(())
    }
}

/// A run that finds every chunk in its store — a merge, or a run resumed after its Monte
/// Carlo — simulates no template pass of the scan (the statistics read the bank's summary
/// from the first indicator chunk) and gives the same results bit for bit: the rows, the
/// realisations, the ROC curves and the POD models.
#[test]
fn a_run_whose_chunks_are_all_stored_simulates_no_template_pass() {
    // (name, text, the clean passes a replay simulates: the healthy and the damaged pass of
    // each plain speed — the variability study's fixed configuration has one speed, and
    // its ensemble configurations' passes are all their chunks' own).
    let cases = [
        ("crn", study_text(""), 2 * 2),
        ("direct", study_text("method = \"direct\""), 2 * 2),
        ("variability", variability_text(), 2),
    ];
    for (name, text, clean) in cases {
        let study = from_toml_str(&text, Path::new("study.toml")).unwrap();
        let cpu = CpuCwt::new();
        let options = RunOptions { chunk: 16 };
        let all = Recording {
            want: None,
            saved: Default::default(),
        };
        let info = || backend_info(&cpu, "test");
        let full = run_resumable(&study, &cpu, info(), &options, &NoProgress, &all).unwrap();
        let replay = Replay(all.saved.into_inner().unwrap());
        let again = run_resumable(&study, &cpu, info(), &options, &NoProgress, &replay).unwrap();
        assert_eq!(again.resumed_chunks, replay.0.len(), "{name}");
        assert_eq!(again.passes_simulated, clean, "{name}");
        // The first run simulated the banks: 3 × 2 templates a speed (the variability
        // study: its nominal bank and the fixed configuration's own).
        assert!(full.passes_simulated >= clean + 2 * 6, "{name}");
        let text = |r: &driveby::study::results::StudyResults| {
            format!(
                "{:?}\n{:?}\n{:?}\n{:?}\n{:?}",
                r.scenarios, r.summary, r.realisations, r.roc, r.pod_models
            )
        };
        assert!(text(&full) == text(&again), "{name}: results differ");
        assert!(
            full.scenarios
                .iter()
                .all(|r| r.bounds.as_ref().is_some_and(|b| b.scan.is_some())),
            "{name}: every row has the scan"
        );
    }
}
