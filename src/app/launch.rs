//! Launchers of sharded runs, generated (issue 10): `driveby slurm STUDY --shards N` writes
//! `DIR/slurm/shards.sbatch` (an array job, task i is shard i+1 of N, `--shard auto`),
//! `DIR/slurm/merge.sbatch` and `DIR/slurm/submit.sh`, which submits the array and the
//! merge with `--dependency=afterok` on it. `driveby k8s STUDY --shards N --image IMG`
//! prints an Indexed Job (`JOB_COMPLETION_INDEX`, `--shard-count N`) and a merge Job, both
//! on one persistent volume claim mounted at `/data`.
//!
//! Paths in the Slurm scripts are absolute (the driveby binary that generated them, the study
//! file, DIR), so they run from any folder of a cluster that shares its file system.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;

use crate::cli::{K8sArgs, SlurmArgs};

/// `s` quoted for a POSIX shell.
fn sh(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

fn abs(p: &Path) -> anyhow::Result<PathBuf> {
    std::path::absolute(p).with_context(|| format!("resolving {}", p.display()))
}

fn write_script(path: &Path, text: &str) -> anyhow::Result<()> {
    let mut f =
        std::fs::File::create(path).with_context(|| format!("writing {}", path.display()))?;
    f.write_all(text.as_bytes())
        .with_context(|| format!("writing {}", path.display()))?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o755))
            .with_context(|| format!("making {} executable", path.display()))?;
    }
    Ok(())
}

/// `driveby slurm …`.
pub fn slurm(args: SlurmArgs) -> anyhow::Result<ExitCode> {
    let study = driveby::study::load(&args.study)?;
    let n = args.shards;
    let out = abs(&args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("results").join(&study.name)))?;
    let dir = out.join("slurm");
    std::fs::create_dir_all(out.join("shards").join("logs"))
        .and_then(|()| std::fs::create_dir_all(&dir))
        .with_context(|| format!("creating {}", dir.display()))?;
    let exe = std::env::current_exe().context("finding the driveby binary")?;
    let (exe, study_file) = (
        sh(&exe.display().to_string()),
        sh(&abs(&args.study)?.display().to_string()),
    );
    let shards_dir = out.join("shards").display().to_string();
    let head = |name: &str, log: &str| {
        let mut h = format!(
            "#!/bin/bash\n#SBATCH --job-name={name}\n#SBATCH --output={}\n",
            out.join(log).display()
        );
        if let Some(p) = &args.partition {
            h.push_str(&format!("#SBATCH --partition={p}\n"));
        }
        if let Some(t) = &args.time {
            h.push_str(&format!("#SBATCH --time={t}\n"));
        }
        h
    };
    let name = format!("driveby-{}", study.name);
    let mut array = head(&name, "shards/logs/shard-%a.log");
    array.push_str(&format!("#SBATCH --array=0-{}\n", n - 1));
    if let Some(c) = args.cpus_per_task {
        array.push_str(&format!("#SBATCH --cpus-per-task={c}\n"));
    }
    if let Some(m) = &args.mem {
        array.push_str(&format!("#SBATCH --mem={m}\n"));
    }
    array.push_str(&format!(
        "# Shard $((SLURM_ARRAY_TASK_ID + 1)) of {n} of {study_file}; rerunning a task resumes \
         its shard; so does a\n# task resubmitted alone (sbatch --array=I): the shard is the task id, of {n}.\n\
         set -euo pipefail\nexec {exe} run {study_file} --shard auto --shard-count {n} \
         ${{SLURM_CPUS_PER_TASK:+--threads \"$SLURM_CPUS_PER_TASK\"}} \
         --out {}/\"$((SLURM_ARRAY_TASK_ID + 1))-of-{n}\"\n",
        sh(&shards_dir)
    ));
    let mut merge = head(&format!("{name}-merge"), "merge.log");
    let shard_dirs: Vec<String> = (1..=n)
        .map(|i| sh(&format!("{shards_dir}/{i}-of-{n}")))
        .collect();
    merge.push_str(&format!(
        "# Verifies every chunk of the {n} shards and writes the dataset.\nset -euo pipefail\n\
         exec {exe} merge {} --out {}\n",
        shard_dirs.join(" "),
        sh(&out.join("merged").display().to_string())
    ));
    let submit = format!(
        "#!/bin/sh\n# Submits the {n} shards of {study_file} and, once all succeed, the merge.\n\
         set -eu\njob=$(sbatch --parsable {})\njob=${{job%%;*}}\n\
         merge=$(sbatch --parsable --dependency=afterok:\"$job\" {})\nmerge=${{merge%%;*}}\n\
         echo \"array job $job ({n} shards), merge job $merge (runs once all succeed)\"\n",
        sh(&dir.join("shards.sbatch").display().to_string()),
        sh(&dir.join("merge.sbatch").display().to_string())
    );
    for (file, text) in [
        ("shards.sbatch", &array),
        ("merge.sbatch", &merge),
        ("submit.sh", &submit),
    ] {
        write_script(&dir.join(file), text)?;
    }
    println!(
        "wrote {0}/shards.sbatch ({n} array tasks), {0}/merge.sbatch and {0}/submit.sh; \
         submit with: sh {0}/submit.sh (the dataset goes to {1}/merged)",
        dir.display(),
        out.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// A Kubernetes object name from `s`: lower-case letters, digits and `-`, at most 50.
fn k8s_name(s: &str) -> String {
    let mut n: String = s
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() {
                c.to_ascii_lowercase()
            } else {
                '-'
            }
        })
        .collect();
    n.truncate(50);
    n.trim_matches('-').to_string()
}

/// `driveby k8s …`.
pub fn k8s(args: K8sArgs) -> anyhow::Result<ExitCode> {
    let study = driveby::study::load(&args.study)?;
    let n = args.shards;
    let name = k8s_name(&format!("driveby-{}", study.name));
    let file = args
        .study
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_default();
    let json = |s: &str| serde_json::Value::String(s.to_string()).to_string();
    let shard_cmd = format!(
        "driveby run /data/{file} --shard auto --shard-count {n} --out \
         /data/results/{0}/shards/$((JOB_COMPLETION_INDEX + 1))-of-{n}",
        study.name
    );
    let dirs: Vec<String> = (1..=n)
        .map(|i| format!("/data/results/{}/shards/{i}-of-{n}", study.name))
        .collect();
    let merge_cmd = format!(
        "driveby merge {} --out /data/results/{}/merged",
        dirs.join(" "),
        study.name
    );
    let job = |job_name: &str, indexed: bool, cmd: &str| {
        let indexed = if indexed {
            format!("  completionMode: Indexed\n  completions: {n}\n  parallelism: {n}\n")
        } else {
            String::new()
        };
        let lines = [
            "apiVersion: batch/v1".to_string(),
            "kind: Job".into(),
            "metadata:".into(),
            format!("  name: {job_name}"),
            "spec:".into(),
            format!("{indexed}  backoffLimit: {}", 3 * n),
            "  template:".into(),
            "    spec:".into(),
            "      restartPolicy: Never".into(),
            "      containers:".into(),
            "        - name: driveby".into(),
            format!("          image: {}", json(&args.image)),
            format!("          command: [\"sh\", \"-c\", {}]", json(cmd)),
            "          volumeMounts:".into(),
            "            - name: data".into(),
            "              mountPath: /data".into(),
            "      volumes:".into(),
            "        - name: data".into(),
            "          persistentVolumeClaim:".into(),
            format!("            claimName: {}", json(&args.pvc)),
        ];
        lines.join("\n") + "\n"
    };
    println!(
        "# {n} shards of {file} as a Kubernetes Indexed Job, then the merge (apply it once the\n\
         # first completes: kubectl wait --for=condition=complete job/{name} --timeout=-1s).\n\
         # The study is /data/{file} on the claim {}; results go to /data/results/{}.\n{}---\n{}",
        args.pvc,
        study.name,
        job(&name, true, &shard_cmd),
        job(&format!("{name}-merge"), false, &merge_cmd)
    );
    Ok(ExitCode::SUCCESS)
}
