//! The Monte Carlo engine: a validated [`Study`] → [`StudyResults`] (DESIGN.md §4), one file
//! per phase:
//!
//! | phase | file | what |
//! |---|---|---|
//! | 1–2 | `passes.rs` | the clean passes (one per speed × location × level > 0, plus one healthy per speed), each speed's window, plan, noise amplitudes and clean difference maps R_d = W(y_h − y_d) |
//! | 3–5 | `monte_carlo.rs` | unit noise from counter-based streams, the null pairs and the thresholds τ(ε), the indicators DI of every realisation (common random numbers or direct) |
//! | 6 | `tabulate.rs` | the per-(case, noise level) tallies, a row per scenario and per realisation, d90 and d90/95 |
//! | 4–6 | `pass_sweep.rs` | how many passes (`[passes]`): phases 4 and 5 again at each (K_baseline, K_test) of the sweep, and their POD and d90 |
//! | — | `maps.rs` | the difference maps of `scalograms.parquet` (noise-free and one noisy example) |
//! | — | `chunks.rs` | the unit of Monte Carlo work ([`ChunkKey`]) and where finished ones are kept ([`ChunkStore`]) |
//! | — | `shard.rs` | sharded runs: the study's chunk plan, its assignment to N shards, `--shard` |
//! | — | `stopwatch.rs` | wall-clock time per phase ([`Timings`]), kept out of the numerics |
//!
//! This file holds the public entry points ([`run_study`], [`run`], [`run_resumable`], and
//! [`run_chunks`] for a shard of a sharded run), the run's settings and errors, and the order
//! of the phases.
//!
//! Realisations run in fixed chunks of [`RunOptions::chunk`] (64): noise and maps of one
//! chunk at a time, so memory stays bounded as realisations grow; only per-realisation DIs
//! (and argmax when `realisations.parquet` is asked for) are kept. Within a chunk rayon maps
//! realisations in parallel and results are collected and reduced serially in index order,
//! so nothing depends on the thread count, the chunk size or the backend's batching.
//!
//! **Resuming.** Each chunk's result is the list of peaks it produced (null peaks in phase 4,
//! indicator peaks in phase 5), named by a [`ChunkKey`]. [`run_resumable`] takes a
//! [`ChunkStore`]: a chunk found there is not recomputed, and each newly computed chunk is
//! saved before the next begins, so a run stopped after k chunks redoes only the rest and
//! gives the same bits (`output::journal` keeps the chunks in the results folder).

mod axis_noise;
mod bank;
mod bounds;
mod chunks;
mod ensemble;
mod finite;
mod handbook;
mod maps;
mod monte_carlo;
mod pass_sweep;
mod passes;
pub mod shard;
mod stopwatch;
mod tabulate;

pub use chunks::{ChunkKey, ChunkStore, NoStore};

use std::time::Instant;

use super::Study;
use super::results::{BackendInfo, StudyResults, Timings};
use crate::backend::{BackendChoice, select_backend};
use crate::solver::SolverError;
use crate::wavelet::{CwtBackend, CwtError};
use stopwatch::{Phase, Stopwatch};
use tabulate::SpeedOutcome;

/// Engine settings that change nothing in the results.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RunOptions {
    /// Realisations per chunk (memory ∝ chunk, not realisations).
    pub chunk: usize,
}

impl Default for RunOptions {
    fn default() -> Self {
        Self { chunk: 64 }
    }
}

/// Progress reporting (a bar on a terminal, log lines otherwise; see `app::run`).
pub trait Progress: Sync {
    /// A phase starts with `total` units of work.
    fn begin(&self, phase: &str, total: u64);
    /// `n` more units done.
    fn advance(&self, n: u64);
    /// The phase ended after `seconds`; `note` summarises it.
    fn end(&self, phase: &str, seconds: f64, note: &str);
}

/// Reports nothing.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoProgress;

impl Progress for NoProgress {
    fn begin(&self, _: &str, _: u64) {}
    fn advance(&self, _: u64) {}
    fn end(&self, _: &str, _: f64, _: &str) {}
}

/// A failure while running a study.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(
        "simulating the pass at {speed_kmh:.2} km/h with damage {level} in elements {elements:?}: {source}"
    )]
    Simulation {
        speed_kmh: f64,
        level: f64,
        elements: Vec<usize>,
        #[source]
        source: SolverError,
    },
    #[error(
        "the pass at {speed_kmh:.2} km/h with damage {level} has {got} samples, the healthy pass {expected}"
    )]
    LengthMismatch {
        speed_kmh: f64,
        level: f64,
        expected: usize,
        got: usize,
    },
    #[error("at {speed_kmh:.2} km/h the front bogie is never on the bridge (span {span_m} m)")]
    EmptyWindow { speed_kmh: f64, span_m: f64 },
    #[error("wavelet transform: {0}")]
    Cwt(#[from] CwtError),
    #[error("saving a finished chunk to the journal: {0}")]
    Journal(String),
    #[error(
        "the pass at {speed_kmh:.2} km/h ends before its sensors reach x = {x_m:.3} m; the \
         analysis grid needs every sensor to {needed_m:.3} m (raise simulation.free_vibration_s)"
    )]
    Coverage {
        speed_kmh: f64,
        x_m: f64,
        needed_m: f64,
    },
    #[error("the scan's template bank at {speed_kmh:.2} km/h: {message}")]
    Scan { speed_kmh: f64, message: String },
    /// The clean passes simulated ahead were stopped by their caller ([`simulate_ahead`]).
    #[error("the simulation of the clean passes was stopped before it finished")]
    Stopped,
    /// A threshold or indicator overflowed (`finite`).
    #[error(
        "{what} is not finite ({value}): it overflows f64 (is a noise level or a signal far \
         too large?)"
    )]
    NonFinite { what: String, value: f64 },
}

/// What [`StudyResults::backend`] records for `backend`, chosen for `reason`.
pub fn backend_info(backend: &dyn CwtBackend, reason: &str) -> BackendInfo {
    BackendInfo {
        name: backend.name().to_string(),
        description: backend.description(),
        reason: reason.to_string(),
        precision: backend.precision().name().to_string(),
    }
}

/// Selects the backend of `choice` and runs the study on it, reporting nothing.
///
/// # Errors
/// No backend for the choice (e.g. `gpu` without an adapter), or as [`run`].
pub fn run_study(
    study: &Study,
    choice: BackendChoice,
    options: &RunOptions,
) -> Result<StudyResults, RunError> {
    let selection = select_backend(choice)?;
    let info = backend_info(&*selection.backend, &selection.reason);
    run(study, &*selection.backend, info, options, &NoProgress)
}

/// Runs the study on `backend`: the phases of the module docs.
///
/// # Errors
/// A failed pass, an inconsistent pass length, a pass whose bogie never reaches the bridge,
/// a transform failure, a threshold or indicator that is not finite.
pub fn run(
    study: &Study,
    backend: &dyn CwtBackend,
    backend_info: BackendInfo,
    options: &RunOptions,
    progress: &dyn Progress,
) -> Result<StudyResults, RunError> {
    run_resumable(study, backend, backend_info, options, progress, &NoStore)
}

/// [`run`], taking finished Monte Carlo chunks from `store` and saving each new one there,
/// so that a run interrupted after k chunks redoes only the rest. The store must belong to
/// this study, backend and chunk size (`output::journal` checks a fingerprint of them).
/// [`StudyResults::resumed_chunks`] says how many chunks came from the store.
///
/// # Errors
/// As [`run`], plus a chunk that could not be saved.
pub fn run_resumable(
    study: &Study,
    backend: &dyn CwtBackend,
    backend_info: BackendInfo,
    options: &RunOptions,
    progress: &dyn Progress,
    store: &dyn ChunkStore,
) -> Result<StudyResults, RunError> {
    run_resumable_ahead(study, backend, backend_info, options, progress, store, None)
}

/// The clean passes of a plain study, simulated before its backend exists
/// ([`simulate_ahead`]), for [`run_resumable_ahead`].
#[derive(Debug)]
pub struct Ahead {
    passes: Vec<crate::solver::PassRecord>,
    seconds: f64,
}

/// Phase 1 of a plain study ahead of its run: its clean passes, which need no backend, so
/// that a caller can open the backend meanwhile (`driveby run` opens the GPU and builds its
/// pipelines while these are simulated: start-up then costs no wall time). `None` for a
/// variability study, whose passes are simulated chunk by chunk. `stop` is asked before
/// each pass (`driveby run`: whether the backend failed to open, so that its error comes
/// without waiting for the passes).
///
/// # Errors
/// A pass that fails, as [`run`]; [`RunError::Stopped`] once `stop()` is true.
pub fn simulate_ahead(
    study: &Study,
    progress: &dyn Progress,
    stop: &(dyn Fn() -> bool + Sync),
) -> Result<Option<Ahead>, RunError> {
    if study.variability.is_some() {
        return Ok(None);
    }
    let clock = Stopwatch::default();
    let specs = passes::pass_specs(study);
    let passes = passes::simulate_specs(study, progress, &clock, &specs, stop)?;
    Ok(Some(Ahead {
        passes,
        seconds: clock.seconds(Phase::Simulation),
    }))
}

/// [`run_resumable`] taking the clean passes from `ahead` ([`simulate_ahead`] of this
/// study) instead of simulating them; the same results.
///
/// # Errors
/// As [`run_resumable`].
pub fn run_resumable_ahead(
    study: &Study,
    backend: &dyn CwtBackend,
    backend_info: BackendInfo,
    options: &RunOptions,
    progress: &dyn Progress,
    store: &dyn ChunkStore,
    ahead: Option<Ahead>,
) -> Result<StudyResults, RunError> {
    completed(backend, store, || {
        run_with(
            study,
            backend,
            backend_info,
            options,
            progress,
            store,
            Scope::Whole(ahead),
        )
    })
}

/// What [`run_with`] computes: the whole run (with the clean passes simulated ahead, if
/// given), or only the chunks the store wants ([`run_chunks`]).
#[derive(Debug)]
enum Scope {
    Whole(Option<Ahead>),
    ChunksOnly,
}

/// `run()`'s results once every chunk it saved is kept (`store` may write in the
/// background, as the journal does: flushed also when the run failed, and a chunk that
/// could not be kept fails the run), with [`Timings::device_kernels_s`] set: the backend's
/// device time during the run ([`CwtBackend::device_time`]; `None` where the backend
/// measures none).
fn completed(
    backend: &dyn CwtBackend,
    store: &dyn ChunkStore,
    run: impl FnOnce() -> Result<StudyResults, RunError>,
) -> Result<StudyResults, RunError> {
    let before = backend.device_time();
    let results = run();
    let kept = store.flush().map_err(RunError::Journal);
    let mut results = results?;
    kept?;
    results.timings.device_kernels_s = before
        .zip(backend.device_time())
        .map(|(a, b)| b.saturating_sub(a).as_secs_f64());
    Ok(results)
}

/// What [`run_chunks`] did.
#[derive(Debug, Clone, Default)]
pub struct ChunkRun {
    /// Clean passes simulated (the ensemble's passes included).
    pub passes_simulated: usize,
    /// Chunks taken from the store.
    pub resumed_chunks: usize,
    pub timings: Timings,
}

/// Computes the Monte Carlo chunks `store` wants ([`ChunkStore::wanted`]) and saves them
/// there, and nothing else: one shard of a sharded run (`shard`). Only the clean passes
/// those chunks read are simulated — a speed's null chunks read its healthy pass alone, its
/// indicator chunks every pass of the speed; a variability configuration none of whose chunks
/// is wanted is skipped whole — and no statistics, maps or signals are formed. Each chunk is
/// the one [`run_resumable`] computes, bit for bit (its peaks depend on its key, the speed's
/// passes and the backend only).
///
/// # Errors
/// As [`run_resumable`].
pub fn run_chunks(
    study: &Study,
    backend: &dyn CwtBackend,
    options: &RunOptions,
    progress: &dyn Progress,
    store: &dyn ChunkStore,
) -> Result<ChunkRun, RunError> {
    let info = backend_info(backend, "");
    let r = completed(backend, store, || {
        run_with(
            study,
            backend,
            info,
            options,
            progress,
            store,
            Scope::ChunksOnly,
        )
    })?;
    Ok(ChunkRun {
        passes_simulated: r.passes_simulated,
        resumed_chunks: r.resumed_chunks,
        timings: r.timings,
    })
}

/// [`run_resumable`], or with [`Scope::ChunksOnly`] [`run_chunks`] (whose results hold no
/// rows).
fn run_with(
    study: &Study,
    backend: &dyn CwtBackend,
    backend_info: BackendInfo,
    options: &RunOptions,
    progress: &dyn Progress,
    store: &dyn ChunkStore,
    scope: Scope,
) -> Result<StudyResults, RunError> {
    let Some(v) = &study.variability else {
        return run_plain(
            study,
            backend,
            backend_info,
            options,
            progress,
            store,
            scope,
        );
    };
    let chunks_only = matches!(scope, Scope::ChunksOnly);
    // The ensemble forms every noisy difference itself: the direct path.
    let mut e = Engine::new(
        study,
        backend,
        (progress, store),
        options,
        true,
        chunks_only,
    );
    let configs = v.configurations().len() as u64;
    progress.begin(
        "ensemble",
        configs * (study.realisations + study.null_pairs) as u64,
    );
    let started = Instant::now();
    let out = e.run_ensemble(v)?;
    progress.end(
        "ensemble",
        started.elapsed().as_secs_f64(),
        &format!(
            "{} configurations × ({} realisations + {} null pairs)",
            configs, study.realisations, study.null_pairs
        ),
    );
    let summary = e.clock.time(Phase::Statistics, || {
        let mut summary = Vec::new();
        if chunks_only {
            return summary;
        }
        for ci in 0..out.configurations.len() {
            let rows: Vec<_> = out
                .rows
                .iter()
                .filter(|r| r.configuration == ci)
                .cloned()
                .collect();
            let mut s = tabulate::summarise(study, &rows);
            for r in &mut s {
                r.configuration = ci;
            }
            summary.extend(s);
        }
        summary
    });
    Ok(StudyResults {
        configurations: out.configurations,
        passes: out.passes,
        backend: backend_info,
        method: "direct".to_string(),
        scenarios: out.rows,
        summary,
        realisations: out.realisations,
        signals: Vec::new(),
        maps: Vec::new(),
        passes_simulated: e.simulated,
        resumed_chunks: e.resumed,
        timings: e.clock.timings(),
        warnings: Vec::new(),
        roc: out.roc,
        pod_models: out.pod_models,
        pass_sweep: Vec::new(),
        pass_sweep_summary: Vec::new(),
    })
}

/// The plain engine (no variability): the phases of the module docs; with
/// [`Scope::ChunksOnly`], only the chunks the store wants and the passes they read
/// ([`run_chunks`]).
fn run_plain(
    study: &Study,
    backend: &dyn CwtBackend,
    backend_info: BackendInfo,
    options: &RunOptions,
    progress: &dyn Progress,
    store: &dyn ChunkStore,
    scope: Scope,
) -> Result<StudyResults, RunError> {
    let (chunks_only, ahead) = match scope {
        Scope::Whole(ahead) => (false, ahead),
        Scope::ChunksOnly => (true, None),
    };
    // Common random numbers need one noise amplitude per signal.
    let direct = study.method == super::Method::Direct || !study.noise_reference.is_per_signal();
    let mut e = Engine::new(
        study,
        backend,
        (progress, store),
        options,
        direct,
        chunks_only,
    );
    let mut specs = passes::pass_specs(study);
    if chunks_only {
        return e.plain_chunks(&mut specs, backend_info);
    }
    let passes = match ahead {
        Some(a) if a.passes.len() == specs.len() => {
            e.clock.add(Phase::Simulation, a.seconds);
            a.passes
        }
        _ => e.simulate(&specs)?,
    };
    let warnings = passes::pass_warnings(study, &specs, &passes);
    let setups = e.clock.time(Phase::Cwt, || {
        (0..study.speeds_mps.len())
            .map(|si| e.prepare_speed(si, &specs, &passes))
            .collect::<Result<Vec<_>, _>>()
    })?;

    // Each speed's bank, simulated only if a chunk that reads it is not in the store.
    let banks: Vec<bank::LazyBank> = study
        .scan
        .iter()
        .flat_map(|_| setups.iter().map(|_| bank::LazyBank::default()))
        .collect();
    let templates = study
        .scan
        .as_ref()
        .map_or(Vec::new(), |b| bank::templates(study, b));
    let scan_of = |si: usize| {
        study.scan.as_ref().map(|spec| bank::Scan {
            spec,
            templates: &templates,
            bank: &banks[si],
        })
    };

    // A bank a chunk still to compute reads is simulated now, before the Monte Carlo
    // reports its progress (else when that chunk first needs it).
    for (si, setup) in setups.iter().enumerate() {
        if let Some(scan) = scan_of(si)
            && e.any_pending(&e.own_keys(0, si))
        {
            scan.bank(&e, setup, &passes)?;
        }
    }
    let started = Instant::now();
    let points = pass_sweep::points(study);
    let total = ((1 + points.len())
        * study.speeds_mps.len()
        * (study.null_pairs + study.realisations)) as u64;
    progress.begin("monte carlo", total);
    let mut outcomes = Vec::with_capacity(setups.len());
    let mut sweeps = Vec::with_capacity(setups.len());
    for (si, setup) in setups.iter().enumerate() {
        // The order of `shard::chunk_plan`: null chunks, the sweep's, indicator chunks, the
        // sweep's.
        let null = e.thresholds(setup, &passes, scan_of(si), None)?;
        let sweep_tau = e.sweep_thresholds(setup, &passes, &points)?;
        let (cells, bank) = e.indicators(setup, &passes, scan_of(si), None)?;
        sweeps.push(e.sweep_indicators(setup, &passes, &points, sweep_tau)?);
        let outcome = SpeedOutcome {
            tau: null.tau,
            null_di: null.null_di,
            scan: null.scan,
            bank,
            cells,
        };
        finite::check(study, setup, &outcome)?;
        outcomes.push(outcome);
    }
    let scenarios = study.scenarios();
    progress.end(
        "monte carlo",
        started.elapsed().as_secs_f64(),
        &format!(
            "{} realisations and {} null pairs per speed, {} scenarios",
            study.realisations,
            study.null_pairs,
            scenarios.len()
        ),
    );

    let (rows, realisations, summary, curves) = e.clock.time(Phase::Statistics, || {
        let (rows, realisations, curves) =
            tabulate::scenario_rows(study, &scenarios, &setups, &passes, &outcomes);
        let summary = tabulate::summarise(study, &rows);
        (rows, realisations, summary, curves)
    });
    let (pass_sweep, pass_sweep_summary) = e.clock.time(Phase::Statistics, || {
        pass_sweep::tabulate(study, &scenarios, &setups, &passes, &sweeps)
    });
    let maps = e
        .clock
        .time(Phase::Cwt, || e.difference_maps(&setups, &passes))?;
    let signals = if study.outputs.signals {
        passes::clean_signals(study, &specs, &passes, &setups)
    } else {
        Vec::new()
    };
    Ok(StudyResults {
        configurations: vec!["none".to_string()],
        passes: Vec::new(),
        backend: backend_info,
        method: if e.direct { "direct" } else { "crn" }.to_string(),
        scenarios: rows,
        summary,
        realisations,
        signals,
        maps,
        passes_simulated: passes.len() + banks.iter().map(bank::LazyBank::simulated).sum::<usize>(),
        resumed_chunks: e.resumed,
        timings: e.clock.timings(),
        warnings,
        roc: curves.roc,
        pod_models: curves.pod_models,
        pass_sweep,
        pass_sweep_summary,
    })
}

/// One run's state: what it runs on, where it reports, and what it counted.
struct Engine<'a> {
    study: &'a Study,
    backend: &'a dyn CwtBackend,
    progress: &'a dyn Progress,
    store: &'a dyn ChunkStore,
    /// Chunks taken from the store.
    resumed: usize,
    /// Passes simulated by the variability engine's configurations.
    simulated: usize,
    /// Realisations (or null pairs) per chunk.
    chunk: usize,
    /// The direct path instead of common random numbers.
    direct: bool,
    /// Only the wanted chunks and what they read ([`run_chunks`]).
    chunks_only: bool,
    clock: Stopwatch,
}

impl<'a> Engine<'a> {
    /// An engine that has done nothing yet, with the run's chunk size; `direct`: the direct
    /// path instead of common random numbers.
    fn new(
        study: &'a Study,
        backend: &'a dyn CwtBackend,
        (progress, store): (&'a dyn Progress, &'a dyn ChunkStore),
        options: &RunOptions,
        direct: bool,
        chunks_only: bool,
    ) -> Self {
        Self {
            study,
            backend,
            progress,
            store,
            resumed: 0,
            simulated: 0,
            chunk: options.chunk.max(1),
            direct,
            chunks_only,
            clock: Stopwatch::default(),
        }
    }

    /// `call` (work with a backend call in it) and `host` (host work timed in `phase`), at
    /// once where the backend runs beside the host ([`CwtBackend::offloads`]: the host
    /// waits for a device there), else one after the other (on the CPU both would share the
    /// same cores). The same results either way. Time both spent at once counts once, to
    /// `call`'s phase: it is taken off `phase`, so the phases still add up to the wall time.
    fn beside<A: Send, B: Send>(
        &self,
        call: impl FnOnce() -> A + Send,
        phase: Phase,
        host: impl FnOnce() -> B + Send,
    ) -> (A, B) {
        if !self.backend.offloads() {
            return (call(), host());
        }
        let start = Instant::now();
        let ((a, ta), (b, tb)) = rayon::join(
            || {
                let t = Instant::now();
                (call(), t.elapsed())
            },
            || {
                let t = Instant::now();
                (host(), t.elapsed())
            },
        );
        let overlap = (ta + tb).saturating_sub(start.elapsed());
        self.clock
            .add(phase, -overlap.as_secs_f64().min(tb.as_secs_f64()));
        (a, b)
    }

    /// Whether the store wants any null chunk (`null`) or any indicator chunk of speed
    /// `speed_index` of configuration `configuration` at `point` of the pass-count sweep
    /// (`None`: the study's own) ([`ChunkStore::wanted`]).
    fn wants_any(
        &self,
        configuration: usize,
        speed_index: usize,
        null: bool,
        point: Option<crate::study::PassPoint>,
    ) -> bool {
        let total = if null {
            self.study.null_pairs
        } else {
            self.study.realisations
        };
        chunks::chunk_ranges(total, self.chunk).any(|rs| {
            self.store.wanted(
                &ChunkKey::new(speed_index, null, &rs)
                    .in_configuration(configuration)
                    .at_passes(point),
            )
        })
    }

    /// [`run_chunks`] on the plain engine: per speed, the passes its wanted chunks read
    /// (`specs` is cut down to them), then those chunks; results without rows.
    fn plain_chunks(
        &mut self,
        specs: &mut Vec<passes::PassSpec>,
        backend_info: BackendInfo,
    ) -> Result<StudyResults, RunError> {
        let study = self.study;
        let speeds = study.speeds_mps.len();
        // The study's own chunks, then each point of the pass-count sweep.
        let points: Vec<Option<crate::study::PassPoint>> = std::iter::once(None)
            .chain(pass_sweep::points(study).into_iter().map(Some))
            .collect();
        let wanted = |e: &Self, s: usize, null: bool| -> Vec<bool> {
            points.iter().map(|&p| e.wants_any(0, s, null, p)).collect()
        };
        let null_points: Vec<Vec<bool>> = (0..speeds).map(|s| wanted(self, s, true)).collect();
        let cell_points: Vec<Vec<bool>> = (0..speeds).map(|s| wanted(self, s, false)).collect();
        let nulls: Vec<bool> = null_points.iter().map(|v| v.contains(&true)).collect();
        let cells: Vec<bool> = cell_points.iter().map(|v| v.contains(&true)).collect();
        // Null chunks read the healthy pass only; indicator chunks every pass of the speed.
        specs.retain(|s| cells[s.speed_index] || (nulls[s.speed_index] && s.damage.is_none()));
        let passes = self.simulate(specs)?;
        let total = (points.len() * speeds * (study.null_pairs + study.realisations)) as u64;
        self.progress.begin("monte carlo", total);
        let started = Instant::now();
        let mut templates = 0;
        let per_bank = study
            .scan
            .as_ref()
            .map_or(Vec::new(), |b| bank::templates(study, b));
        for si in (0..speeds).filter(|&s| nulls[s] || cells[s]) {
            let setup = self
                .clock
                .time(Phase::Cwt, || self.prepare_speed(si, specs, &passes))?;
            // The scan's template bank of this speed, when the study scans: simulated by
            // every shard with a chunk of the speed still to compute.
            let lazy = bank::LazyBank::default();
            let scan = study.scan.as_ref().map(|spec| bank::Scan {
                spec,
                templates: &per_bank,
                bank: &lazy,
            });
            if let Some(scan) = scan
                && self.any_pending(&self.own_keys(0, si))
            {
                scan.bank(self, &setup, &passes)?;
            }
            // The order of `shard::chunk_plan`; a point's bank is the study's only.
            for (&p, _) in points.iter().zip(&null_points[si]).filter(|(_, w)| **w) {
                self.thresholds(&setup, &passes, scan.filter(|_| p.is_none()), p)?;
            }
            for (&p, _) in points.iter().zip(&cell_points[si]).filter(|(_, w)| **w) {
                self.indicators(&setup, &passes, scan.filter(|_| p.is_none()), p)?;
            }
            templates += lazy.simulated();
        }
        self.progress.end(
            "monte carlo",
            started.elapsed().as_secs_f64(),
            "the chunks of this shard",
        );
        Ok(StudyResults {
            configurations: Vec::new(),
            passes: Vec::new(),
            backend: backend_info,
            method: if self.direct { "direct" } else { "crn" }.to_string(),
            scenarios: Vec::new(),
            summary: Vec::new(),
            realisations: Vec::new(),
            signals: Vec::new(),
            maps: Vec::new(),
            passes_simulated: passes.len() + templates,
            resumed_chunks: self.resumed,
            timings: self.clock.timings(),
            warnings: Vec::new(),
            roc: Vec::new(),
            pod_models: Vec::new(),
            pass_sweep: Vec::new(),
            pass_sweep_summary: Vec::new(),
        })
    }
}
