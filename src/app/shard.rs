//! Sharded runs (issue 10): `driveby run STUDY --shard I/N|auto [--shard-count N]` and
//! `driveby merge SHARD_DIR... --out DIR`.
//!
//! A shard holds its folder's lock, writes `SHARD` (`output::shard`), and runs
//! `study::run::run_chunks` with a store that wants only its chunks
//! (`study::run::shard::assign`), kept in its own journal `DIR/chunks/` (Parquet chunk files,
//! `output::journal`), so a rerun resumes; it simulates only the clean passes its chunks read
//! and writes no statistics. `merge` reads every
//! shard's `SHARD` and chunks, refuses a mix of runs, a corrupt or foreign chunk, a chunk
//! twice with different peaks, and missing or unexpected chunks (listing them) — all before
//! anything is written — then runs the engine on those chunks alone (it computes none) and
//! writes the dataset of an unsharded run. `driveby status DIR...` lists each shard's done
//! and missing chunks; `driveby validate STUDY --shards N` prints the assignment
//! ([`assignment_text`]).

use std::collections::HashSet;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;

use driveby::output::folder::{self, RunLock};
use driveby::output::journal::{self, Journal};
use driveby::output::shard::{
    CHUNKS_DIR, ShardStore, collect_chunks, read_shard_folder, write_shard_file,
};
use driveby::study::Study;
use driveby::study::run::shard::{
    MAX_OVERHEAD, PASS_COST, ShardSpec, assign, chunk_plan, shard_costs, shard_pass_cost,
    shard_passes, unsharded_pass_cost, unsharded_passes,
};
use driveby::study::run::{ChunkKey, RunOptions};

use super::InputError;
use super::run::{Mode, Reporter};
use crate::cli::{MergeArgs, RunArgs, StatusArgs};

fn mode(quiet: bool) -> Mode {
    if quiet {
        Mode::Quiet
    } else if std::io::stderr().is_terminal() {
        Mode::Bar
    } else {
        Mode::Lines
    }
}

fn pool(threads: Option<usize>) -> anyhow::Result<rayon::ThreadPool> {
    if threads == Some(0) {
        return Err(InputError("--threads: must be at least 1, got 0".into()).into());
    }
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()
        .context("building the worker pool")
}

/// `--shard I/N` or `--shard auto`, with the note of which variables `auto` used.
fn shard_spec(args: &RunArgs) -> anyhow::Result<(ShardSpec, Option<String>)> {
    let text = args.shard.as_deref().unwrap_or_default();
    let r = if text == "auto" {
        ShardSpec::from_env(|k| std::env::var(k).ok(), args.shard_count).map(|(s, n)| (s, Some(n)))
    } else {
        if args.shard_count.is_some() {
            return Err(InputError("--shard-count: only with --shard auto".into()).into());
        }
        ShardSpec::parse(text).map(|s| (s, None))
    };
    r.map_err(|m| InputError(m).into())
}

/// A short list of chunk names: the first 20 and how many more.
fn list(keys: &[ChunkKey]) -> String {
    let mut names: Vec<String> = keys.iter().map(ChunkKey::file_name).collect();
    names.sort();
    let more = names.len().saturating_sub(20);
    names.truncate(20);
    let mut s = names.join(", ");
    if more > 0 {
        s.push_str(&format!(" and {more} more"));
    }
    s
}

/// `driveby run STUDY --shard …`.
pub fn run_shard(args: RunArgs) -> anyhow::Result<ExitCode> {
    let mut study = driveby::study::load(&args.study)?;
    if let Some(b) = args.backend {
        study.backend = b.into();
    }
    let (spec, note) = shard_spec(&args)?;
    let mode = mode(args.quiet);
    let out = args.out.clone().unwrap_or_else(|| {
        PathBuf::from("results")
            .join(format!("{}-shards", study.name))
            .join(format!("{}-of-{}", spec.index + 1, spec.count))
    });
    let study_file = std::fs::canonicalize(&args.study)
        .with_context(|| format!("resolving {}", args.study.display()))?;
    let pool = pool(args.threads)?;
    let lock = RunLock::acquire(&out)?;
    folder::remove_partials(&out)?;
    pool.install(|| -> anyhow::Result<ExitCode> {
        let selection =
            driveby::backend::select_backend(study.backend).context("selecting the CWT backend")?;
        let info = driveby::study::run::backend_info(&*selection.backend, &selection.reason);
        let options = RunOptions::default();
        let plan = chunk_plan(&study, options.chunk);
        let owner = assign(&plan, spec.count);
        let owned: HashSet<ChunkKey> = plan
            .chunks
            .iter()
            .zip(&owner)
            .filter(|&(_, &s)| s == spec.index)
            .map(|(c, _)| c.key)
            .collect();
        let cost = shard_costs(&plan, &owner, spec.count)[spec.index];
        let total: u64 = plan.chunks.iter().map(|c| c.cost).sum();
        if mode != Mode::Quiet {
            if let Some(n) = &note {
                eprintln!("shard {spec} from {n}");
            }
            eprintln!("backend: {}", selection.reason);
            eprintln!(
                "shard {spec}: {} of {} chunks, cost {cost} of {total} ({:.1} %), {} of the \
                 study's {} clean passes, into {}",
                owned.len(),
                plan.chunks.len(),
                100.0 * cost as f64 / total.max(1) as f64,
                shard_passes(&plan, &owner, spec.index),
                unsharded_passes(&plan),
                out.display()
            );
        }
        let fingerprint = journal::fingerprint(&study, &info, options.chunk);
        write_shard_file(&out, spec, &args.study, &study_file, &fingerprint)?;
        let (journal, found) = Journal::open_dir(&out.join(CHUNKS_DIR), &fingerprint)?;
        if mode != Mode::Quiet {
            for r in journal.rejected() {
                eprintln!("warning: chunk failed verification and is recomputed: {r}");
            }
            if found > 0 {
                eprintln!("resuming: {found} finished chunks of this shard");
            }
        }
        let store = ShardStore::new(journal, owned.clone());
        let reporter = Reporter::new(mode);
        let t = Instant::now();
        let r = driveby::study::run::run_chunks(
            &study,
            &*selection.backend,
            &options,
            &reporter,
            &store,
        )
        .with_context(|| format!("running shard {spec} of {}", args.study.display()))?;
        let never = store.never_asked();
        if !never.is_empty() {
            anyhow::bail!(
                "internal: the chunk plan names chunks the engine never computed: {}",
                list(&never)
            );
        }
        drop(lock);
        if mode != Mode::Quiet {
            eprintln!(
                "shard {spec}: {} chunks in {} ({} resumed), {} passes simulated, in {:.2} s; \
                 merge the shard folders with `driveby merge DIR... --out DIR`",
                owned.len(),
                out.join(CHUNKS_DIR).display(),
                r.resumed_chunks,
                r.passes_simulated,
                t.elapsed().as_secs_f64()
            );
        }
        Ok(ExitCode::SUCCESS)
    })
}

/// Loads the study a shard names and checks it is still the one its chunks belong to.
fn shard_study(
    dir: &Path,
    study_path: &Path,
    study_file: &Path,
    fp: &str,
) -> anyhow::Result<Study> {
    let mut study = driveby::study::load(study_file)
        .with_context(|| format!("loading the study of {}", dir.display()))?;
    let want = fp
        .lines()
        .find_map(|l| l.strip_prefix("study_sha256 "))
        .unwrap_or_default();
    if study.sha256() != want {
        return Err(InputError(format!(
            "{}: the study file {} changed since the shards ran (SHA-256 {}, the shards' {want})",
            dir.display(),
            study_file.display(),
            study.sha256()
        ))
        .into());
    }
    study.source_path = study_path.to_path_buf();
    Ok(study)
}

/// `driveby merge SHARD_DIR... --out DIR`.
pub fn merge(args: MergeArgs) -> anyhow::Result<ExitCode> {
    let mode = mode(args.quiet);
    let folders = args
        .shards
        .iter()
        .map(|d| read_shard_folder(d))
        .collect::<Result<Vec<_>, _>>()
        .map_err(InputError)?;
    for f in &folders {
        if super::same_file(&f.dir, &args.out) {
            return Err(InputError(format!(
                "--out {}: is one of the shard folders",
                args.out.display()
            ))
            .into());
        }
    }
    let t = Instant::now();
    let chunks = collect_chunks(&folders).map_err(InputError)?;
    let first = &folders[0];
    let mut study = shard_study(
        &first.dir,
        &first.study_path,
        &first.study_file,
        &first.fingerprint,
    )?;
    if let Some(b) = args.backend {
        study.backend = b.into();
    }
    let options = RunOptions::default();
    let plan = chunk_plan(&study, options.chunk);
    let held = chunks.keys();
    let wanted: HashSet<ChunkKey> = plan.chunks.iter().map(|c| c.key).collect();
    let missing: Vec<ChunkKey> = plan
        .chunks
        .iter()
        .map(|c| c.key)
        .filter(|k| !held.contains(k))
        .collect();
    if !missing.is_empty() {
        return Err(InputError(format!(
            "merge: {} of {} chunks are in none of the {} shard folders: {} (run the shards \
             that own them; `driveby validate STUDY --shards N` prints the assignment)",
            missing.len(),
            plan.chunks.len(),
            folders.len(),
            list(&missing)
        ))
        .into());
    }
    let extra: Vec<ChunkKey> = held
        .iter()
        .filter(|k| !wanted.contains(k))
        .copied()
        .collect();
    if !extra.is_empty() {
        return Err(InputError(format!(
            "merge: the shard folders hold {} chunks this study does not have: {}",
            extra.len(),
            list(&extra)
        ))
        .into());
    }
    let read_s = t.elapsed().as_secs_f64();
    let pool = pool(args.threads)?;
    let threads = pool.current_num_threads();
    pool.install(|| -> anyhow::Result<ExitCode> {
        let selection =
            driveby::backend::select_backend(study.backend).context("selecting the CWT backend")?;
        let info = driveby::study::run::backend_info(&*selection.backend, &selection.reason);
        let fingerprint = journal::fingerprint(&study, &info, options.chunk);
        if fingerprint != first.fingerprint {
            return Err(InputError(format!(
                "merge: this machine's run would be\n{fingerprint}but the shards ran as\n{}\
                 (the backend class and precision must match; see --backend)",
                first.fingerprint
            ))
            .into());
        }
        if mode != Mode::Quiet {
            eprintln!("backend: {}", selection.reason);
            eprintln!(
                "merge: {} chunks from {} shard folders verified in {read_s:.2} s ({} repeated, \
                 identical)",
                chunks.len(),
                folders.len(),
                chunks.repeated
            );
        }
        let reporter = Reporter::new(mode);
        let mut results = driveby::study::run::run_resumable(
            &study,
            &*selection.backend,
            info,
            &options,
            &reporter,
            &chunks,
        )
        .context("merging")?;
        let missed = chunks.missed();
        if !missed.is_empty() {
            anyhow::bail!(
                "internal: the engine asked for chunks outside the plan: {}",
                list(&missed)
            );
        }
        // Every Monte Carlo chunk came from the shards; none was resumed from an
        // interrupted run of this folder (the count an unsharded run records).
        results.resumed_chunks = 0;
        for w in &results.warnings {
            if mode != Mode::Quiet {
                eprintln!("warning: {w}");
            }
        }
        let lock = RunLock::acquire(&args.out)?;
        folder::remove_partials(&args.out)?;
        let files =
            driveby::output::results::write_dataset(&args.out, &study, &mut results, threads)?;
        drop(lock);
        if mode != Mode::Quiet {
            eprintln!(
                "output: {} files in {} ({:.2} s in all)",
                files.len(),
                args.out.display(),
                t.elapsed().as_secs_f64()
            );
        }
        Ok(ExitCode::SUCCESS)
    })
}

/// The assignment of `study`'s chunks to `n` shards, a block per shard: its chunks, their
/// cost and its share.
pub fn assignment_text(study: &Study, n: usize) -> String {
    let plan = chunk_plan(study, RunOptions::default().chunk);
    let owner = assign(&plan, n);
    let costs = shard_costs(&plan, &owner, n);
    let total: u64 = costs.iter().sum();
    let alone = unsharded_passes(&plan);
    let passes: usize = (0..n).map(|i| shard_passes(&plan, &owner, i)).sum();
    let alone_cost = unsharded_pass_cost(&plan);
    let extra = (0..n)
        .map(|i| shard_pass_cost(&plan, &owner, i))
        .sum::<u64>()
        - alone_cost;
    let mut s = format!(
        "{} chunks of {} realisations in {n} shards (cost: realisations × (1 + signals each \
         forms) + {} × cars per pass simulated; {total} in all, {alone_cost} more for the \
         clean passes); clean passes: {passes} in all shards, {alone} unsharded ({} simulated \
         by more than one shard, {:.1} % of the study's cost; at most {:.0} %):\n",
        plan.chunks.len(),
        RunOptions::default().chunk,
        PASS_COST,
        passes - alone,
        100.0 * extra as f64 / (total + alone_cost).max(1) as f64,
        100.0 * MAX_OVERHEAD
    );
    for (i, cost) in costs.iter().enumerate() {
        let names: Vec<String> = plan
            .chunks
            .iter()
            .zip(&owner)
            .filter(|&(_, &o)| o == i)
            .map(|(c, _)| c.key.file_name())
            .collect();
        s.push_str(&format!(
            "shard {}/{n}: {} chunks, cost {cost} ({:.1} %), {} clean passes{}\n",
            i + 1,
            names.len(),
            100.0 * *cost as f64 / total.max(1) as f64,
            shard_passes(&plan, &owner, i),
            if names.is_empty() {
                String::new()
            } else {
                format!(": {}", names.join(" "))
            }
        ));
    }
    s.push_str(&format!(
        "merge: simulates the study's {alone} clean passes once more (the dataset's noise-free \
         rows, bounds, signals and maps are computed from them), {:.1} % of the study's cost\n",
        100.0 * alone_cost as f64 / (total + alone_cost).max(1) as f64
    ));
    let idle = costs.iter().filter(|&&c| c == 0).count();
    if idle > 0 {
        s.push_str(&format!(
            "{idle} of the {n} shards have no chunk: the study has too few chunks, or \
             splitting its chunks further would simulate clean passes on more shards than the \
             {:.0} % cap allows (they finish at once)\n",
            100.0 * MAX_OVERHEAD
        ));
    }
    s
}

/// `driveby status DIR...`: per shard folder, its chunks done (sound files in `chunks/`) and
/// missing. Exit 0 when every shard is complete, 3 otherwise.
pub fn status(args: StatusArgs) -> anyhow::Result<ExitCode> {
    let mut complete = true;
    for dir in &args.shards {
        let f = read_shard_folder(dir).map_err(InputError)?;
        let study = shard_study(&f.dir, &f.study_path, &f.study_file, &f.fingerprint)?;
        let spec = ShardSpec::parse(&f.shard)
            .map_err(|m| InputError(format!("{}: shard `{}`: {m}", dir.display(), f.shard)))?;
        let plan = chunk_plan(&study, RunOptions::default().chunk);
        let owner = assign(&plan, spec.count);
        let run = journal::run_id(&f.fingerprint);
        let (mut done, mut missing) = (0, Vec::new());
        for (c, _) in plan
            .chunks
            .iter()
            .zip(&owner)
            .filter(|&(_, &o)| o == spec.index)
        {
            let path = f.chunks_dir().join(c.key.file_name());
            let sound = std::fs::read(&path)
                .ok()
                .is_some_and(|b| journal::verify_chunk(&b, Some(&c.key), &run).is_ok());
            if sound {
                done += 1;
            } else {
                missing.push(c.key);
            }
        }
        complete &= missing.is_empty();
        println!(
            "{} (shard {spec}): {done} of {} chunks done{}",
            dir.display(),
            done + missing.len(),
            if missing.is_empty() {
                String::new()
            } else {
                format!(", missing: {}", list(&missing))
            }
        );
    }
    Ok(if complete {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(3)
    })
}
