//! `driveby run STUDY [--out DIR] [--backend auto|gpu|cpu] [--threads N] [--quiet]`.
//!
//! Loads and validates the study (nothing is written when it is invalid), builds a rayon pool
//! of `--threads` workers and runs everything inside it, selects the CWT backend (printing
//! the reason) while the clean passes are simulated (`study::run::simulate_ahead`: a GPU's
//! device opens and its pipelines compile meanwhile; a backend that fails stops them),
//! runs the Monte Carlo engine with a progress bar on a terminal (otherwise, as in a Slurm
//! log, a line per phase and a `done/total` line with the ETA every
//! [`LINE_INTERVAL_S`] seconds — `DRIVEBY_PROGRESS_INTERVAL_S` overrides it; nothing with
//! `--quiet`), then writes the dataset, the plots and the manifest into DIR (default
//! `results/<study name>`).
//!
//! DIR is held by this run alone from the moment the study is valid (`output::folder`):
//! its lock is taken, the temporaries of an interrupted run are removed, the journal's
//! sound chunks of this very run are resumed (one line names any chunk that failed
//! verification; it is recomputed), and once the dataset is written every older driveby
//! output the new manifest does not list is removed.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Mutex;
use std::time::Instant;

use anyhow::Context;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use driveby::output::folder::{self, RunLock};
use driveby::output::journal::{self, Journal};
use driveby::study::run::{Progress, RunOptions};

use super::InputError;
use crate::cli::RunArgs;

/// How progress is shown.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Mode {
    Bar,
    Lines,
    Quiet,
}

/// Seconds between two progress lines when stderr is not a terminal.
const LINE_INTERVAL_S: f64 = 5.0;

pub(super) struct Reporter {
    pub(super) mode: Mode,
    pub(super) bar: Mutex<Option<ProgressBar>>,
    lines: Mutex<Option<LineProgress>>,
    interval_s: f64,
}

impl Reporter {
    /// A reporter in `mode`, its line interval from `DRIVEBY_PROGRESS_INTERVAL_S` or
    /// [`LINE_INTERVAL_S`].
    pub(super) fn new(mode: Mode) -> Self {
        Self {
            mode,
            bar: Mutex::new(None),
            lines: Mutex::new(None),
            interval_s: std::env::var("DRIVEBY_PROGRESS_INTERVAL_S")
                .ok()
                .and_then(|v| v.parse::<f64>().ok())
                .filter(|v| v.is_finite() && *v >= 0.0)
                .unwrap_or(LINE_INTERVAL_S),
        }
    }
}

/// Progress of one phase as log lines: `phase: done/total (p %), elapsed, eta`.
struct LineProgress {
    phase: String,
    total: u64,
    done: u64,
    start: Instant,
    last: Instant,
}

impl LineProgress {
    fn new(phase: &str, total: u64, now: Instant) -> Self {
        Self {
            phase: phase.to_string(),
            total,
            done: 0,
            start: now,
            last: now,
        }
    }

    /// Counts `n` more units; the line to print when `interval_s` has passed since the last.
    fn advance(&mut self, n: u64, now: Instant, interval_s: f64) -> Option<String> {
        self.done += n;
        if now.duration_since(self.last).as_secs_f64() < interval_s || self.done >= self.total {
            return None;
        }
        self.last = now;
        Some(self.line(now.duration_since(self.start).as_secs_f64()))
    }

    fn line(&self, elapsed_s: f64) -> String {
        let frac = self.done as f64 / self.total.max(1) as f64;
        let eta = if self.done > 0 {
            format!("{:.0} s", elapsed_s * (1.0 - frac) / frac)
        } else {
            "unknown".to_string()
        };
        format!(
            "{}: {}/{} ({:.1} %), {:.0} s elapsed, eta {eta}",
            self.phase,
            self.done,
            self.total,
            100.0 * frac,
            elapsed_s
        )
    }
}

impl Progress for Reporter {
    fn begin(&self, phase: &str, total: u64) {
        if self.mode == Mode::Lines {
            *self.lines.lock().unwrap_or_else(|e| e.into_inner()) =
                Some(LineProgress::new(phase, total, Instant::now()));
        }
        if self.mode != Mode::Bar {
            return;
        }
        let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
        if let Ok(style) = ProgressStyle::with_template(
            "{prefix:>12} [{bar:40}] {pos}/{len} {elapsed} (eta {eta})",
        ) {
            bar.set_style(style.progress_chars("=> "));
        }
        bar.set_prefix(phase.to_string());
        *self.bar.lock().unwrap_or_else(|e| e.into_inner()) = Some(bar);
    }

    fn advance(&self, n: u64) {
        if self.mode == Mode::Lines {
            let mut lines = self.lines.lock().unwrap_or_else(|e| e.into_inner());
            if let Some(line) = lines
                .as_mut()
                .and_then(|l| l.advance(n, Instant::now(), self.interval_s))
            {
                eprintln!("{line}");
            }
            return;
        }
        if let Some(b) = self.bar.lock().unwrap_or_else(|e| e.into_inner()).as_ref() {
            b.inc(n);
        }
    }

    fn end(&self, phase: &str, seconds: f64, note: &str) {
        if let Some(b) = self.bar.lock().unwrap_or_else(|e| e.into_inner()).take() {
            b.finish_and_clear();
        }
        if self.mode != Mode::Quiet {
            eprintln!("{phase}: {note} in {seconds:.2} s");
        }
    }
}

pub fn run(args: RunArgs) -> anyhow::Result<ExitCode> {
    if args.shard.is_some() {
        return super::shard::run_shard(args);
    }
    // Validation first: nothing is created or written for an invalid study.
    let mut study = driveby::study::load(&args.study)?;
    // What validation let pass, said before any work (also with --quiet: it is about the
    // results).
    for w in &study.warnings {
        eprintln!("{w}");
    }
    if let Some(b) = args.backend {
        study.backend = b.into();
    }
    if args.threads == Some(0) {
        return Err(InputError("--threads: must be at least 1, got 0".into()).into());
    }
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("results").join(&study.name));
    // The folder is this run's from here on (output::folder): a second run into it is
    // refused, and what an interrupted run left there can be cleaned up safely.
    let out_existed = out.exists();
    let lock = RunLock::acquire(&out)?;
    let partials = folder::remove_partials(&out)?;
    let mode = if args.quiet {
        Mode::Quiet
    } else if std::io::stderr().is_terminal() {
        Mode::Bar
    } else {
        Mode::Lines
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads.unwrap_or(0))
        .build()
        .context("building the worker pool")?;
    let threads = pool.current_num_threads();
    let result = pool.install(|| -> anyhow::Result<ExitCode> {
        let reporter = Reporter::new(mode);
        // The backend opens (a GPU's device and pipelines) while the clean passes, which
        // need none, are simulated: its start-up costs no wall time of its own.
        // A backend that fails to open stops the simulation at its next pass: its error
        // comes first and at once.
        let failed = std::sync::atomic::AtomicBool::new(false);
        let (selection, ahead) = rayon::join(
            || {
                let s = driveby::backend::select_backend(study.backend);
                failed.store(s.is_err(), std::sync::atomic::Ordering::Relaxed);
                s
            },
            || {
                let stop = || failed.load(std::sync::atomic::Ordering::Relaxed);
                driveby::study::run::simulate_ahead(&study, &reporter, &stop)
            },
        );
        let selection = selection.context("selecting the CWT backend")?;
        if mode != Mode::Quiet {
            eprintln!("backend: {}", selection.reason);
        }
        let ahead = ahead.with_context(|| format!("running {}", args.study.display()))?;
        let info = driveby::study::run::backend_info(&*selection.backend, &selection.reason);
        let options = RunOptions::default();
        // Finished chunks of an interrupted earlier run of this study are taken from the
        // journal in the results folder (output::journal); a finished run removes it.
        let fingerprint = journal::fingerprint(&study, &info, options.chunk);
        let (journal, found) = Journal::open(&out, &fingerprint)?;
        let rejected = journal.rejected();
        if mode != Mode::Quiet {
            if partials > 0 {
                eprintln!("removed {partials} temporary files of an interrupted run");
            }
            if !rejected.is_empty() {
                eprintln!(
                    "warning: {} journal chunks failed verification and are recomputed ({})",
                    rejected.len(),
                    rejected.join("; ")
                );
            }
        }
        if found > 0 && mode != Mode::Quiet {
            eprintln!(
                "resuming: {found} finished chunks of an interrupted run in {}",
                out.join(journal::JOURNAL_DIR).display()
            );
        }
        let run = driveby::study::run::run_resumable_ahead(
            &study,
            &*selection.backend,
            info,
            &options,
            &reporter,
            &journal,
            ahead,
        );
        let mut results = match run {
            Ok(r) => r,
            Err(e) => {
                // Keep what finished for the next run; an empty journal is not kept.
                if journal.is_empty() {
                    let _ = journal.remove();
                    drop(lock);
                    if !out_existed {
                        let _ = std::fs::remove_dir(&out);
                    }
                }
                return Err(e).with_context(|| format!("running {}", args.study.display()));
            }
        };
        let late = journal.rejected();
        if late.len() > rejected.len() && mode != Mode::Quiet {
            eprintln!(
                "warning: journal chunks failed verification and were recomputed ({})",
                late[rejected.len()..].join("; ")
            );
        }
        for w in &results.warnings {
            if mode != Mode::Quiet {
                eprintln!("warning: {w}");
            }
        }
        if let Some(k) = results.timings.device_kernels_s
            && mode != Mode::Quiet
        {
            eprintln!("gpu kernels: {k:.3} s inside the compute passes (timestamp queries)");
        }
        let t = Instant::now();
        let files = driveby::output::results::write_dataset(&out, &study, &mut results, threads)?;
        journal.remove()?;
        drop(lock);
        if mode != Mode::Quiet {
            eprintln!(
                "output: {} files in {} in {:.2} s",
                files.len(),
                out.display(),
                t.elapsed().as_secs_f64()
            );
        }
        // The process ends here: the memory of the results and of the backend's plans and
        // caches (10–15 ms of one core to free allocation by allocation on bowe2015) goes
        // back to the system with it.
        std::mem::forget(results);
        std::mem::forget(selection);
        Ok(ExitCode::SUCCESS)
    });
    // A folder this run created and left empty (a failure before the first chunk) goes.
    if result.is_err() && !out_existed {
        let _ = std::fs::remove_dir(&out);
    }
    result
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn r13_progress_lines_come_every_interval_with_done_total_and_eta() {
        let t0 = Instant::now();
        let mut p = LineProgress::new("monte carlo", 400, t0);
        assert_eq!(p.advance(50, t0 + Duration::from_secs(2), 5.0), None);
        // 100 of 400 after 10 s: 30 s to go.
        let line = p.advance(50, t0 + Duration::from_secs(10), 5.0).unwrap();
        assert_eq!(
            line,
            "monte carlo: 100/400 (25.0 %), 10 s elapsed, eta 30 s"
        );
        assert_eq!(p.advance(10, t0 + Duration::from_secs(12), 5.0), None);
        // The last unit prints nothing: the phase's end line follows.
        assert_eq!(p.advance(290, t0 + Duration::from_secs(60), 5.0), None);
    }
}
