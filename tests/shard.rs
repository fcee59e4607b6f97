//! Sharded runs (issue 10): `driveby run --shard I/N` then `driveby merge` against an
//! unsharded `driveby run` of the same study, the reference. Every table of the merged
//! dataset must equal the reference's, row for row and bit for bit, with the same key–value
//! metadata (and the same file bytes); `manifest.json` too, timings aside. Refusals (a mix
//! of studies, a missing shard, a corrupt chunk) exit non-zero and write nothing.

use std::fs::File;
use std::path::{Path, PathBuf};

use arrow_array::{Array, Float64Array, RecordBatch};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;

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
        .replace("[scan]\nlocations = 3\nlevels = 2\n", "")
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
            let stderr = ok(&run(
                &[
                    "run",
                    "study.toml",
                    "--shard",
                    &format!("{i}/{n}"),
                    "--out",
                    &out,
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

#[test]
fn merge_refuses_missing_mixed_and_corrupt_chunks_and_writes_nothing() {
    let dir = setup(&study_text(""));
    let d = dir.path();
    let s = shard_all(d, "study.toml", 3, "a");
    // A missing shard: its chunks are listed by name.
    let owned: Vec<String> = std::fs::read_dir(d.join("a3/chunks"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".bin"))
        .collect();
    assert!(!owned.is_empty());
    let mut expect = vec!["chunks are in none of the 2 shard folders"];
    expect.extend(owned.iter().map(String::as_str));
    refused(d, &[&s[0], &s[1]], &expect);
    // A mix of studies: another seed is another study hash.
    std::fs::write(
        d.join("other.toml"),
        study_text("").replace("seed = 11", "seed = 12"),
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
            .find(|n| n.ends_with(".bin"))
            .unwrap(),
    );
    let mut bytes = std::fs::read(&victim).unwrap();
    let last = bytes.len() - 1;
    bytes[last] ^= 1;
    std::fs::write(&victim, &bytes).unwrap();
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
        .filter(|n| n.ends_with(".bin"))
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
