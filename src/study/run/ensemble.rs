//! The ensemble engine of variability studies: no two passes alike (`study::variability`).
//!
//! Per configuration (the section as written, or the factorial's none / each factor alone /
//! all) and realisation r:
//!
//! 1. **The site.** The rail profile P_r of the realisation's site (`noise::irregularity`,
//!    stream (seed, track_profile, r, 0), its spectrum drawn from (…, r, 2)) and, with a track
//!    evolution, E_r (stream (seed, track_evolution, r, 0)). Null pair j has its own site
//!    (slots 1 and 3).
//! 2. **The passes.** K healthy baseline passes over P_r, pass k with its own draws of every
//!    varying factor (stream (seed, pass_speed | pass_vehicle | pass_temperature, r, k), one
//!    sub-slot per vehicle factor); one tested pass per damage case over P_r + E_r, whose draws
//!    (slot K) are **shared by every damage level** (common random numbers: POD vs damage is
//!    not jagged); null pair j: K fresh healthy passes (slots K+1 …) and one healthy tested
//!    pass (slot 2K+1) over P'_j (+ E'_j). Factors a configuration holds are at their nominal
//!    value (`noise::factors::Distribution::nominal`). Passes that share every matrix (same
//!    damage and factors, different profiles: a profile-only configuration) are stepped
//!    together four at a time (`solver::simulate_passes_over`), and passes that are the same
//!    in everything but their noise (a realisation's baseline passes when only the site
//!    varies; every pass when nothing does) are simulated once; distinct passes run in
//!    parallel with rayon.
//! 3. **Signals.** The front bogie's acceleration, or the mean of every bogie's
//!    (`signal = "every_bogie"`), each sensor with its own measurement noise y + ε·a·n (a its
//!    noise amplitude under the study's reference, n from (seed, baseline_noise, r, k + b·2³²)
//!    for baseline pass k and sensor b, (seed, damaged_noise, r, b·2³²) for the tested pass,
//!    the null's purposes likewise). In the **position** domain each sensor's record is
//!    resampled onto the front bogie's position grid x_j = x₀ + j·v₀·dt (v₀ the nominal
//!    speed; the band-limited windowed-sinc interpolation of recorded passes,
//!    `recording::resample`), noise included, so passes at different speeds and
//!    sensors at different offsets are compared at the same place; in the **time** domain
//!    (every pass at the same speed) the samples are used as they are.
//! 4. **Indicators.** The baseline is the mean of the K noisy passes, DI = max over scales
//!    and window of |W(baseline − tested)| for every damage case and noise level, the noisy
//!    difference formed in f64 and transformed by the backend's fused reduction (the direct
//!    path; the transforms cost far less than the passes here), one call for all the
//!    differences of a chunk, beside the chunk's deflections and scan statistics on the host
//!    where the backend offloads (`monte_carlo`, "Beside the device"). The location estimate is the
//!    grid position of the argmax. Null pairs give DI_null(ε) and τ(ε) as in
//!    `monte_carlo.rs`; the statistics are those of `tabulate.rs`.
//!
//! 5. **The scan** (issue 12; `bank.rs` for the plain engine). Its template bank is
//!    simulated once per study at the **nominal** configuration (every factor at its
//!    nominal value, level rail, front bogie, on the analysis axis: in the position domain
//!    sample j of a nominal pass is at x_j, so no resampling), with the zones × levels of
//!    `[scan]` ([`super::bank::templates`]); u_k = y_nominal,healthy − y_k. Each realisation's
//!    statistic is the one-sided GLR S = max_k ⟨Δ, u_k⟩/‖u_k‖ of its noisy difference Δ (the
//!    signal the CWT rule transforms, over the reach: the grid points the window's CWT
//!    coefficients read, `passes::reach`, as in the plain engine; each template pass stops
//!    at the reach's end), by linearity
//!    c(Δ(ε)) = c(b̄ − t) + ε·c(m̄ − n_t), two correlations per tested pass; its threshold is
//!    the (1 − α) conformal quantile over the configuration's own null pairs (fresh fleets
//!    against healthy tested passes: it pays for the variability as the CWT rule does);
//!    same realisations as the CWT rule (paired).
//! 6. **The bound** (the derivation is `detect::bound`'s, "A detector that knows every
//!    pass's draws"). Conditional on realisation r's draws the clairvoyant detector tests
//!    the healthy against the damaged tested pass with the same draws (the grid's healthy
//!    control case, always simulated, shares the tested draws), s_r = t_healthy − t_damaged
//!    on the axis, in the noise of Δ: σ_Δᵢ² = ε²(Σ_k var_kᵢ/K² + var_tᵢ), var the per-sample
//!    variance of each pass's sensor-averaged noise with its own amplitudes (the healthy
//!    tested pass's under H0), over the reach (as the scan). d_r = ‖s_r/σ_Δ‖; one common
//!    likelihood-ratio threshold over the realisations gives `pod_matched_filter` =
//!    mean_r Q(Q⁻¹(α_r) − d_r)
//!    ([`pod_known_draws`]); `deflection` = √(mean_r d_r²). With absolute noise the variances
//!    are the same under both hypotheses and that is the Neyman–Pearson bound
//!    (`pod_neyman_pearson`); with a signal-dependent σ it is the clairvoyant matched filter's
//!    POD and `pod_neyman_pearson` is None (the unequal-variance bound with a common λ is not
//!    derived here). The noise of Δ is white on the axis in the time domain and where
//!    every sensor sample of the grid is a record sample (the position domain at the
//!    nominal speed, front bogie); a resampled pass's noise is correlated between grid
//!    points, and then d_r² = s_rᵀ Σ_Δ⁻¹ s_r with Σ_Δ's banded covariance (`axis_noise`).
//! 7. **Chunks.** A null chunk holds the CWT peaks of its pairs (one per noise level) and
//!    then, with a bank, their scan peaks; a realisation chunk the CWT peaks, then one unit
//!    deflection d_r·ε per case and realisation (NaN where Σ_Δ cannot be factored), then
//!    the scan peaks in the CWT's order, and the first one the bank's template norms
//!    (`bank.rs`, "The summary": a merge simulates no template) — so the journal, sharding
//!    and merging keep all of them with no change of format. The ROC curves and the POD models are those of
//!    `tabulate.rs` and `handbook.rs` on the configuration's null and test statistics.
//!
//! A configuration in which nothing varies, read by the front bogie in the time domain, is
//! the plain engine's study with K baseline passes, and runs there: a variability study with
//! every factor fixed gives exactly the plain study's results.
//!
//! Realisations run in chunks ([`super::chunks`]); only a chunk's passes are in memory, and
//! of each pass only its analysis signals.

use std::collections::BTreeMap;
use std::ops::Range;
use std::sync::Arc;

use rayon::prelude::*;

use super::axis_noise::{AxisNoise, ResampledSensor, unit_deflections};
use super::bank::{ALTERNATIVE, BankSummary, LazyBank, SpeedBank, as_peak};
use super::chunks::{ChunkKey, chunk_ranges};
use super::handbook;
use super::monte_carlo::ScanNull;
use super::stopwatch::Phase;
use super::tabulate::{Cell, NoiseFree, quantile_of, scan_stats, scenario_rocs, scenario_row};
use super::{Engine, RunError};
use crate::detect::bound::pod_known_draws;
use crate::detect::indicator::damage_centre_m;
use crate::detect::indicator::{is_hit, locate};
use crate::detect::scan::TemplateBank;
use crate::detect::stats::{is_detected, threshold};
use crate::model::profile::RailProfile;
use crate::model::{Damage, ModelParams, mps_to_kmh};
use crate::noise::factors::Distribution;
use crate::noise::irregularity::realise;
use crate::noise::stream::{Purpose, fill_unit_noise, slot_stream};
use crate::noise::{NoiseAmplitude, NoiseReference, NoiseWindow};
use crate::recording::resample::sinc_interpolate;
use crate::solver::{PassRecord, simulate_passes_over};
use crate::study::results::{
    PassDraw, PassFactors, PodModelRow, RealisationRow, RocRow, ScenarioBounds, ScenarioRow,
};
use crate::study::variability::{Configuration, Domain, ProfileSpec, Sensors, Variability};
use crate::study::{ScanBank, Study};
use crate::wavelet::{CwtPlan, Peak};

/// Sub-slots of the vehicle factors in their stream's slot (`slot | index << 40`).
const VEHICLE_FACTOR_SHIFT: u32 = 40;
/// Sub-slots of the sensors in a noise stream's slot (`slot | bogie << 32`).
const SENSOR_SHIFT: u32 = 32;

/// A damage case of the grid: the healthy control (no damage) or one (location, level > 0).
struct Case {
    location_index: usize,
    damage_index: usize,
    level: f64,
    damage: Damage,
    /// Damage centre, m (`None` for the control).
    x_c: Option<f64>,
}

/// One configuration's fixed setup.
struct Setup<'a> {
    configuration: usize,
    /// Passes this configuration simulated (not those of resumed chunks).
    simulated: std::sync::atomic::AtomicUsize,
    config: &'a Configuration,
    v: &'a Variability,
    /// The study's model with every held factor at its nominal value.
    nominal: ModelParams,
    nominal_speed: f64,
    /// The analysis axis: front bogie position (position domain) or time samples.
    len: usize,
    window: Range<usize>,
    /// The grid points the window's CWT coefficients read (`passes::reach`): what the
    /// bound and the scan read of every signal.
    reach: Range<usize>,
    x_axis: Vec<f64>,
    time_axis: Vec<f64>,
    plan: CwtPlan,
    cases: Vec<Case>,
    /// The rail line every profile must cover, m.
    site: (f64, f64),
    /// The nominal healthy pass's front-bogie signal on the analysis axis (the scan's
    /// templates are differences from it).
    nominal_healthy: Vec<f64>,
    /// The scan's template bank (module docs, "The scan"), simulated when a chunk not in
    /// the store first needs it; `None` with `[scan] enabled = false`. Its `clean` is empty:
    /// every realisation has its own clean difference.
    bank: Option<&'a LazyBank>,
}

/// What a pass is and where its randomness comes from.
#[derive(Clone)]
struct PassJob {
    /// Index into the setup's cases; `None`: a healthy baseline or null pass.
    case: Option<usize>,
    factors: PassFactors,
    profile: Arc<RailProfile>,
    /// The noise stream of its sensors: (purpose, realisation, slot).
    noise: (Purpose, u64, u64),
}

/// A pass reduced to what the statistics read: the clean signal and its unit-level noise on
/// the analysis axis (the mean over the sensors).
struct PassSignal {
    clean: Vec<f64>,
    noise: Vec<f64>,
    /// How `noise` came onto the axis: white (every sensor's samples are record samples:
    /// the time domain, or the position domain at the nominal speed read by the front
    /// bogie) or resampled, for its covariance (`axis_noise`).
    noise_cov: AxisNoise,
}

/// The most noisy differences one backend call of the ensemble holds (`ensemble_chunk`),
/// bytes: 64 MiB (a chunk of 64 realisations of 3 cases × (5 + 1) levels over 2 000 points
/// takes 18 MB and goes in one call; the paper's 31 cases × (6 + 1) levels over 3 000
/// points, 333 MB, in six).
const ENSEMBLE_CALL_BYTES: usize = 64 << 20;

/// Realisations per backend call of the ensemble with `per_r` differences of `len` samples
/// each: as many as [`ENSEMBLE_CALL_BYTES`] holds, at least one.
fn realisations_per_call(per_r: usize, len: usize) -> usize {
    (ENSEMBLE_CALL_BYTES / (8 * per_r * len).max(1)).max(1)
}

impl Engine<'_> {
    /// Every configuration of a variability study: the rows of each, tagged with its index.
    pub(super) fn run_ensemble(&mut self, v: &Variability) -> Result<EnsembleOutcome, RunError> {
        let configs = v.configurations();
        let mut out = EnsembleOutcome::default();
        let per_config = self.study.scenarios().len();
        // The scan's bank, simulated at the nominal configuration once for every ensemble
        // configuration (a plain configuration's engine builds its own), and only if a chunk
        // that reads it is not in the store.
        let bank = LazyBank::default();
        for (ci, config) in configs.iter().enumerate() {
            if self.chunks_only
                && !self.wants_any(ci, 0, true, None)
                && !self.wants_any(ci, 0, false, None)
            {
                // A shard that owns none of this configuration's chunks.
                continue;
            }
            let mut c = if !config.varying.any()
                && v.sensors == Sensors::FrontBogie
                && v.domain == Domain::Time
            {
                self.plain_configuration(ci, config, v)?
            } else {
                self.ensemble_configuration(ci, config, v, &bank)?
            };
            for r in &mut c.rows {
                r.configuration = ci;
                r.scenario += ci * per_config;
            }
            for r in &mut c.realisations {
                r.scenario += ci * per_config;
            }
            for r in &mut c.roc {
                r.scenario += ci * per_config;
            }
            for m in &mut c.pod_models {
                m.configuration = ci;
            }
            out.rows.extend(c.rows);
            out.realisations.extend(c.realisations);
            out.passes.extend(c.draws);
            out.roc.extend(c.roc);
            out.pod_models.extend(c.pod_models);
        }
        out.configurations = configs.into_iter().map(|c| c.name).collect();
        self.simulated += bank.simulated();
        Ok(out)
    }

    /// A configuration where nothing varies: the plain engine on the study with K baseline
    /// passes and the nominal vehicle and bridge (module docs).
    fn plain_configuration(
        &mut self,
        ci: usize,
        config: &Configuration,
        v: &Variability,
    ) -> Result<ConfigurationRows, RunError> {
        let factors = nominal_factors(v);
        let mut study = self.study.clone();
        study.variability = None;
        study.baseline_passes = v.baseline_passes;
        study.speeds_mps = vec![factors.speed_mps];
        study.model = apply_factors(&self.study.model, v, &factors);
        let _ = config;
        let store = Namespaced {
            inner: self.store,
            configuration: ci,
        };
        let results = super::run_plain(
            &study,
            self.backend,
            Default::default(),
            &super::RunOptions { chunk: self.chunk },
            self.progress,
            &store,
            if self.chunks_only {
                super::Scope::ChunksOnly
            } else {
                super::Scope::Whole(None)
            },
        )?;
        self.resumed += results.resumed_chunks;
        self.simulated += results.passes_simulated;
        self.clock.absorb(&results.timings);
        Ok(ConfigurationRows {
            rows: results.scenarios,
            realisations: results.realisations,
            draws: Vec::new(),
            roc: results.roc,
            pod_models: results.pod_models,
        })
    }

    /// A configuration with variation: the ensemble of the module docs.
    fn ensemble_configuration(
        &mut self,
        ci: usize,
        config: &Configuration,
        v: &Variability,
        bank: &LazyBank,
    ) -> Result<ConfigurationRows, RunError> {
        let mut setup = self.ensemble_setup(ci, config, v)?;
        let study = self.study;
        setup.bank = study.scan.as_ref().map(|_| bank);
        if setup.bank.is_some() && self.any_pending(&self.own_keys(ci, 0)) {
            // Simulated once per study, by the first configuration with a chunk to compute.
            self.ensemble_bank(&setup)?;
        }
        let scanning = usize::from(setup.bank.is_some());
        let templates = study
            .scan
            .as_ref()
            .map_or(Vec::new(), |b| super::bank::templates(study, b));
        let n_eps = study.noise_levels.len();
        let d_count = setup.cases.len();
        // Null pairs and τ(ε), the CWT rule's and the scan's.
        let mut null_di: Vec<Vec<f64>> = vec![Vec::with_capacity(study.null_pairs); n_eps];
        let mut null_scan: Vec<Vec<f64>> = vec![Vec::new(); n_eps * scanning];
        for js in chunk_ranges(study.null_pairs, self.chunk) {
            let key = ChunkKey::new(0, true, &js).in_configuration(ci);
            let cwt = js.len() * n_eps;
            let peaks = self.stored_or(&key, cwt * (1 + scanning), |e| {
                e.ensemble_chunk(&setup, js.clone(), true)
            })?;
            let (peaks, scan) = peaks.split_at(cwt);
            for (blocks, out) in [(peaks, &mut null_di), (scan, &mut null_scan)] {
                for per_j in blocks.chunks(n_eps) {
                    for (e, p) in per_j.iter().enumerate() {
                        out[e].push(p.value);
                    }
                }
            }
            self.progress.advance(js.len() as u64);
        }
        let tau_of = |d: &[Vec<f64>]| -> Vec<f64> {
            d.iter()
                .map(|d| threshold(d, study.false_alarm_rate))
                .collect()
        };
        let tau = tau_of(&null_di);
        let scan_null = setup.bank.map(|_| ScanNull {
            tau: tau_of(&null_scan),
            null: null_scan,
        });
        // Indicators: per realisation (cases + noise-free) × levels.
        let per_r = d_count * (n_eps + 1);
        let mut cells: Vec<Cell> = setup
            .cases
            .iter()
            .flat_map(|c| {
                (0..n_eps).map(move |_| Cell::located(c.x_c, study.localisation_tolerance_m))
            })
            .collect();
        let mut noise_free: Vec<Peak> = Vec::with_capacity(d_count);
        let mut noise_free_scan: Vec<f64> = Vec::with_capacity(d_count * scanning);
        let mut unit_deflections: Vec<Vec<f64>> = vec![Vec::new(); d_count];
        let mut bank_summary = None;
        for rs in chunk_ranges(study.realisations, self.chunk) {
            let key = ChunkKey::new(0, false, &rs).in_configuration(ci);
            let (cwt, defl) = (rs.len() * per_r, rs.len() * d_count);
            // The first chunk carries the bank's summary (`bank.rs`, "The summary").
            let summary = if rs.start == 0 {
                templates.len() * scanning
            } else {
                0
            };
            let peaks = self.stored_or(&key, cwt + defl + cwt * scanning + summary, |e| {
                let mut p = e.ensemble_chunk(&setup, rs.clone(), false)?;
                if let Some(b) = e.ensemble_bank(&setup)?.filter(|_| summary > 0) {
                    p.extend(b.summary().peaks());
                }
                Ok(p)
            })?;
            let (peaks, stored) = peaks.split_at(peaks.len() - summary);
            if summary > 0 {
                bank_summary = Some(BankSummary::from_peaks(&templates, 0, stored));
            }
            self.clock.time(Phase::Statistics, || {
                let (peaks, rest) = peaks.split_at(cwt);
                let (defl, scan) = rest.split_at(defl);
                for (i, per) in peaks.chunks(per_r).enumerate() {
                    for d in 0..d_count {
                        let base = d * (n_eps + 1);
                        if rs.start + i == 0 {
                            noise_free.push(per[base + n_eps]);
                        }
                        for e in 0..n_eps {
                            cells[d * n_eps + e].add(
                                per[base + e],
                                &setup.x_axis,
                                study.outputs.realisations,
                            );
                        }
                    }
                }
                for per in defl.chunks(d_count) {
                    for (d, p) in per.iter().enumerate() {
                        unit_deflections[d].push(p.value);
                    }
                }
                for (i, per) in scan.chunks(per_r).enumerate() {
                    for d in 0..d_count {
                        let base = d * (n_eps + 1);
                        if rs.start + i == 0 {
                            noise_free_scan.push(per[base + n_eps].value);
                        }
                        for e in 0..n_eps {
                            cells[d * n_eps + e].add_scan(per[base + e]);
                        }
                    }
                }
            });
            self.progress.advance(rs.len() as u64);
        }
        if self.chunks_only {
            self.simulated += setup.simulated.load(std::sync::atomic::Ordering::Relaxed) + 1;
            return Ok(ConfigurationRows::default());
        }
        let (draws, tested) = if study.outputs.realisations {
            self.ensemble_draws(&setup)
        } else {
            (Vec::new(), Vec::new())
        };
        let levels: Vec<f64> = setup.cases.iter().map(|c| c.level).collect();
        let clean: Vec<f64> = noise_free.iter().map(|p| p.value).collect();
        super::finite::check_numbers(
            study,
            &format!("in configuration {ci}"),
            &tau,
            &levels,
            &clean,
            &cells,
        )?;
        let null = Null {
            tau: &tau,
            di: &null_di,
            scan: scan_null.as_ref(),
        };
        let per_case = PerCase {
            bank: bank_summary.as_ref(),
            noise_free: &noise_free,
            noise_free_scan: &noise_free_scan,
            unit_deflections: &unit_deflections,
        };
        let mut out = self.clock.time(Phase::Statistics, || {
            ensemble_rows(&setup, study, &null, &cells, &per_case, &tested)
        });
        out.draws = draws;
        self.simulated += setup.simulated.load(std::sync::atomic::Ordering::Relaxed);
        Ok(out)
    }

    /// The configuration's scan bank, simulated if no chunk has needed it yet; `None`
    /// without the scan.
    ///
    /// # Errors
    /// As [`Self::nominal_bank`].
    fn ensemble_bank<'b>(&self, setup: &Setup<'b>) -> Result<Option<&'b SpeedBank>, RunError> {
        match (setup.bank, &self.study.scan) {
            (Some(lazy), Some(spec)) => lazy
                .get_or_build(|| self.nominal_bank(spec, setup))
                .map(Some),
            _ => Ok(None),
        }
    }

    /// The scan's template bank of a variability study (module docs, "The scan"): every
    /// template of `[scan]` simulated once at the nominal configuration, its difference from
    /// the nominal healthy pass on the analysis axis.
    ///
    /// # Errors
    /// A failed pass, a pass too short for the axis, or a template the damage leaves
    /// unchanged.
    fn nominal_bank(&self, scan: &ScanBank, setup: &Setup<'_>) -> Result<SpeedBank, RunError> {
        // Its passes are the nominal configuration's, whichever configuration asks first.
        let templates = super::bank::templates(self.study, scan);
        // Only the reach is read: each template pass stops at its end.
        let reach = setup.reach.clone();
        let head = reach.end;
        let sims =
            self.template_passes(scan, std::slice::from_ref(&setup.nominal), &templates, head)?;
        let speed_kmh = mps_to_kmh(setup.nominal_speed);
        let mut data = Vec::with_capacity(sims.len() * reach.len());
        for (p, tpl) in sims.iter().zip(&templates) {
            let y = &p.front_bogie_acc_mps2;
            if y.len() < reach.end || setup.nominal_healthy.len() < reach.end {
                return Err(RunError::LengthMismatch {
                    speed_kmh,
                    level: tpl.level,
                    expected: reach.end,
                    got: y.len().min(setup.nominal_healthy.len()),
                });
            }
            // Position domain: sample j of a nominal pass is at x₀ + j·v₀·dt, the grid's x_j.
            data.extend(reach.clone().map(|i| setup.nominal_healthy[i] - y[i]));
        }
        let bank =
            TemplateBank::try_new(&data, reach.len(), &[1.0]).map_err(|e| RunError::Scan {
                speed_kmh,
                message: e.to_string(),
            })?;
        Ok(SpeedBank {
            bank,
            templates,
            clean: Vec::new(),
        })
    }

    /// The configuration's nominal model, axis, window, plan and cases.
    fn ensemble_setup<'a>(
        &self,
        ci: usize,
        config: &'a Configuration,
        v: &'a Variability,
    ) -> Result<Setup<'a>, RunError> {
        let study = self.study;
        let factors = nominal_factors(v);
        let nominal = apply_factors(&study.model, v, &factors);
        let span = nominal.span_m();
        let element_m = nominal.element_length_m();
        // The nominal healthy pass fixes the time axis (and, at v₀, the position grid).
        let mut m0 = nominal.clone();
        m0.simulation.speed_mps = factors.speed_mps;
        let reference = crate::solver::simulate_pass(&m0, &Damage::none()).map_err(|source| {
            RunError::Simulation {
                speed_kmh: mps_to_kmh(factors.speed_mps),
                level: 0.0,
                elements: Vec::new(),
                source,
            }
        })?;
        let dt = nominal.simulation.dt_s;
        let (x_axis, time_axis, window) = match v.domain {
            Domain::Time => {
                let w = reference.front_bogie_on_bridge(span);
                (
                    reference.front_bogie_x_m.clone(),
                    reference.time_s.clone(),
                    w,
                )
            }
            Domain::Position => {
                // Far enough past the bridge that every coefficient of the window sees all the
                // samples its largest wavelet reaches (8·a_max, plus two).
                let a_max = study.scales.iter().copied().fold(0.0, f64::max);
                let dx = factors.speed_mps * dt;
                let x0 = reference.front_bogie_x_m[0];
                let x_end = span + ((8.0 * a_max).ceil() + 2.0) * dx;
                let len = ((x_end - x0) / dx).ceil() as usize + 1;
                let x: Vec<f64> = (0..len).map(|j| x0 + j as f64 * dx).collect();
                let t: Vec<f64> = (0..len).map(|j| j as f64 * dt).collect();
                let first = x.iter().position(|&x| x >= 0.0).unwrap_or(len);
                let last = x.iter().rposition(|&x| x <= span).map_or(first, |i| i + 1);
                (x, t, first..last.max(first))
            }
        };
        if window.is_empty() {
            return Err(RunError::EmptyWindow {
                speed_kmh: mps_to_kmh(factors.speed_mps),
                span_m: span,
            });
        }
        let plan = CwtPlan::try_new(
            &study.scales,
            x_axis.len(),
            study.discretisation,
            self.backend.precision(),
        )?;
        let mut cases = vec![Case {
            location_index: 0,
            damage_index: 0,
            level: 0.0,
            damage: Damage::none(),
            x_c: None,
        }];
        for (li, loc) in study.damage_locations.iter().enumerate() {
            for (di, &level) in study.damage_levels.iter().enumerate() {
                if level == 0.0 {
                    continue;
                }
                cases.push(Case {
                    location_index: li,
                    damage_index: di,
                    level,
                    damage: Damage {
                        dead_load_sag: study.dead_load_sag,
                        ..Damage::single(level, &loc.elements)
                    },
                    x_c: Some(damage_centre_m(&loc.elements, element_m)),
                });
            }
        }
        let site = (
            -nominal.track.margin_before_m - 1.0,
            span + nominal.track.margin_after_m + 1.0,
        );
        Ok(Setup {
            configuration: ci,
            simulated: Default::default(),
            config,
            v,
            nominal,
            nominal_speed: factors.speed_mps,
            len: x_axis.len(),
            reach: super::passes::reach(&plan, &window),
            window,
            x_axis,
            time_axis,
            plan,
            cases,
            site,
            nominal_healthy: reference.front_bogie_acc_mps2,
            bank: None,
        })
    }

    /// The peaks of realisations (or null pairs) `rs`, in three blocks (module docs,
    /// "Chunks"): the CWT's — per realisation, for every case and noise level, then the
    /// noise-free peak of each case (`[d·(E+1) + e]`, e = E the noise-free); per null pair,
    /// one per noise level —; for realisations, the unit deflection of each case
    /// (`Peak { value: d_r·ε }`, NaN where Σ_Δ cannot be factored); with a bank, the scan's
    /// peaks in the CWT's order (`Peak { value: S, scale_index: k̂ }`).
    fn ensemble_chunk(
        &self,
        setup: &Setup<'_>,
        rs: Range<usize>,
        null: bool,
    ) -> Result<Vec<Peak>, RunError> {
        let study = self.study;
        let k = setup.v.baseline_passes;
        let bank = self.ensemble_bank(setup)?;
        // The jobs of every realisation of the chunk: K baseline passes, then the tested ones.
        let jobs: Vec<Vec<PassJob>> = rs
            .clone()
            .map(|r| realisation_jobs(setup, study.seed, r as u64, null))
            .collect();
        let signals = self.clock.time(Phase::Simulation, || {
            simulate_jobs(study, self.progress, setup, &jobs)
        })?;
        // Noisy differences for every case and level (the null: the healthy tested pass).
        let n_eps = study.noise_levels.len();
        let per_r = if null {
            n_eps
        } else {
            setup.cases.len() * (n_eps + 1)
        };
        // Every realisation's baseline means and noisy differences, then one backend call
        // for them, beside the host's own statistics ("Beside the device" of `monte_carlo`;
        // the same peaks as one call per realisation): the whole chunk at once, or as many
        // realisations as keep the differences within ENSEMBLE_CALL_BYTES.
        let len = setup.len;
        let per_call = realisations_per_call(per_r, len);
        let mut all = Vec::with_capacity(signals.len() * per_r);
        let (mut deflections, mut scans) = (Vec::new(), Vec::new());
        for signals in signals.chunks(per_call) {
            let (means, diffs) = self.clock.time(Phase::Noise, || {
                let mut diffs = Vec::with_capacity(signals.len() * per_r * len);
                let means: Vec<(Vec<f64>, Vec<f64>)> = signals
                    .iter()
                    .map(|sig| {
                        let (base, tested) = sig.split_at(k);
                        let (bbar, mbar) = baseline_mean(base, len);
                        for t in tested {
                            for &eps in &study.noise_levels {
                                diffs.extend((0..len).map(|i| {
                                    (bbar[i] + eps * mbar[i]) - (t.clean[i] + eps * t.noise[i])
                                }));
                            }
                            if !null {
                                diffs.extend((0..len).map(|i| bbar[i] - t.clean[i]));
                            }
                        }
                        (bbar, mbar)
                    })
                    .collect();
                (means, diffs)
            });
            let peak0 = Peak {
                value: 0.0,
                scale_index: 0,
                sample: 0,
            };
            let mut part = vec![peak0; signals.len() * per_r];
            let (cwt, (d, sc)) = self.beside(
                || {
                    self.clock.time(Phase::Cwt, || {
                        self.backend.peaks(
                            &setup.plan,
                            &diffs,
                            setup.window.clone(),
                            None,
                            &[1.0],
                            &mut part,
                        )
                    })
                },
                Phase::Statistics,
                || {
                    let mut deflections = Vec::new();
                    let mut scans = Vec::new();
                    for (sig, (bbar, mbar)) in signals.iter().zip(&means) {
                        let (base, tested) = sig.split_at(k);
                        if !null {
                            let base: Vec<(&[f64], &AxisNoise)> = base
                                .iter()
                                .map(|b| (b.clean.as_slice(), &b.noise_cov))
                                .collect();
                            let cases: Vec<&[f64]> =
                                tested.iter().map(|t| t.clean.as_slice()).collect();
                            let d = self.clock.time(Phase::Statistics, || {
                                unit_deflections(
                                    &setup.x_axis,
                                    setup.reach.clone(),
                                    &base,
                                    (&tested[0].clean, &tested[0].noise_cov),
                                    &cases,
                                )
                            });
                            deflections.extend(d.into_iter().map(|d| Peak {
                                value: d,
                                scale_index: 0,
                                sample: 0,
                            }));
                        }
                        if let Some(b) = bank {
                            scans.extend(self.clock.time(Phase::Statistics, || {
                                let over = setup.reach.clone();
                                scan_peaks(b, over, bbar, mbar, tested, &study.noise_levels, !null)
                            }));
                        }
                    }
                    (deflections, scans)
                },
            );
            cwt?;
            all.extend(part);
            deflections.extend(d);
            scans.extend(sc);
        }
        all.extend(deflections);
        all.extend(scans);
        Ok(all)
    }

    /// The drawn factors of every pass of every realisation and null pair, for
    /// `passes.parquet`, and the tested pass's factors of each realisation.
    fn ensemble_draws(&self, setup: &Setup<'_>) -> (Vec<PassDraw>, Vec<PassFactors>) {
        let k = setup.v.baseline_passes;
        let mut draws = Vec::new();
        let mut tested = Vec::with_capacity(self.study.realisations);
        for (null, count) in [
            (false, self.study.realisations),
            (true, self.study.null_pairs),
        ] {
            for r in 0..count {
                let jobs = realisation_jobs(setup, self.study.seed, r as u64, null);
                for (i, job) in jobs.iter().enumerate().take(k + 1) {
                    draws.push(PassDraw {
                        configuration: setup.configuration,
                        realisation: r,
                        null,
                        role: if i < k { "baseline" } else { "tested" },
                        index: if i < k { i } else { 0 },
                        factors: job.factors,
                    });
                    if !null && i == k {
                        tested.push(job.factors);
                    }
                }
            }
        }
        (draws, tested)
    }
}

/// What a variability study produced, before the summaries.
#[derive(Default)]
pub(super) struct EnsembleOutcome {
    pub configurations: Vec<String>,
    pub rows: Vec<ScenarioRow>,
    pub realisations: Vec<RealisationRow>,
    pub passes: Vec<PassDraw>,
    pub roc: Vec<RocRow>,
    pub pod_models: Vec<PodModelRow>,
}

/// A [`ChunkStore`](super::ChunkStore) seen from one configuration: its keys carry the
/// configuration, so the configurations of one study never share a chunk.
struct Namespaced<'a> {
    inner: &'a dyn super::ChunkStore,
    configuration: usize,
}

impl super::ChunkStore for Namespaced<'_> {
    fn load(&self, key: &ChunkKey) -> Option<Vec<Peak>> {
        self.inner.load(&key.in_configuration(self.configuration))
    }
    fn save(&self, key: &ChunkKey, peaks: &[Peak]) -> Result<(), String> {
        self.inner
            .save(&key.in_configuration(self.configuration), peaks)
    }
    fn wanted(&self, key: &ChunkKey) -> bool {
        self.inner.wanted(&key.in_configuration(self.configuration))
    }
    fn contains(&self, key: &ChunkKey) -> bool {
        self.inner
            .contains(&key.in_configuration(self.configuration))
    }
    fn flush(&self) -> Result<(), String> {
        self.inner.flush()
    }
}

/// What one configuration contributes to the results: its scenarios, realisations, drawn
/// passes, ROC curves and POD models.
#[derive(Default)]
struct ConfigurationRows {
    rows: Vec<ScenarioRow>,
    realisations: Vec<RealisationRow>,
    draws: Vec<PassDraw>,
    roc: Vec<RocRow>,
    pod_models: Vec<PodModelRow>,
}

/// Every factor at its nominal value.
fn nominal_factors(v: &Variability) -> PassFactors {
    PassFactors {
        speed_mps: v.speed_mps.nominal(),
        payload_kg: v.payload_kg.nominal(),
        primary_stiffness_factor: v.primary_stiffness_factor.nominal(),
        secondary_stiffness_factor: v.secondary_stiffness_factor.nominal(),
        primary_damping_factor: v.primary_damping_factor.nominal(),
        secondary_damping_factor: v.secondary_damping_factor.nominal(),
        temperature_c: v
            .temperature_c
            .as_ref()
            .map_or(f64::NAN, Distribution::nominal),
        profile_rms_m: 0.0,
    }
}

/// The model of a pass with `factors`: the payload on the body, the suspension factors, the
/// bridge's modulus at the temperature, the speed.
fn apply_factors(base: &ModelParams, v: &Variability, f: &PassFactors) -> ModelParams {
    let mut m = base.clone();
    let veh = &mut m.vehicle;
    veh.body_mass_kg += f.payload_kg;
    veh.primary_stiffness_npm *= f.primary_stiffness_factor;
    veh.secondary_stiffness_npm *= f.secondary_stiffness_factor;
    veh.primary_damping_nspm *= f.primary_damping_factor;
    veh.secondary_damping_nspm *= f.secondary_damping_factor;
    if f.temperature_c.is_finite() {
        m.bridge.youngs_modulus_pa *= v.thermal.modulus_factor(f.temperature_c);
    }
    m.simulation.speed_mps = f.speed_mps;
    m
}

/// The factors of the pass in `slot` of realisation `r`: drawn where the configuration lets
/// them vary, nominal otherwise.
fn draw_factors(setup: &Setup<'_>, seed: u64, r: u64, slot: u64) -> PassFactors {
    let v = setup.v;
    let vary = setup.config.varying;
    let mut f = nominal_factors(v);
    if vary.speed {
        f.speed_mps = v
            .speed_mps
            .draw(&mut slot_stream(seed, Purpose::PassSpeed, r, slot));
    }
    if vary.vehicle {
        let sub = |i: u64| slot | (i << VEHICLE_FACTOR_SHIFT);
        let draw = |d: &Distribution, i: u64| {
            d.draw(&mut slot_stream(seed, Purpose::PassVehicle, r, sub(i)))
        };
        f.payload_kg = draw(&v.payload_kg, 0);
        f.primary_stiffness_factor = draw(&v.primary_stiffness_factor, 1);
        f.secondary_stiffness_factor = draw(&v.secondary_stiffness_factor, 2);
        f.primary_damping_factor = draw(&v.primary_damping_factor, 3);
        f.secondary_damping_factor = draw(&v.secondary_damping_factor, 4);
    }
    if vary.temperature
        && let Some(t) = &v.temperature_c
    {
        f.temperature_c = t.draw(&mut slot_stream(seed, Purpose::PassTemperature, r, slot));
    }
    f
}

/// One realisation of `spec` for realisation `r` (null pairs: `null`), or the level rail.
fn site_profile(
    spec: Option<&ProfileSpec>,
    purpose: Purpose,
    setup: &Setup<'_>,
    seed: u64,
    r: u64,
    null: bool,
) -> RailProfile {
    let Some(spec) = spec else {
        return RailProfile::level();
    };
    let (phase_slot, choice_slot) = if null { (1, 3) } else { (0, 2) };
    let which = if spec.spectra.len() == 1 {
        0
    } else {
        let u = crate::noise::factors::uniform(&mut slot_stream(seed, purpose, r, choice_slot));
        ((u * spec.spectra.len() as f64) as usize).min(spec.spectra.len() - 1)
    };
    realise(
        &spec.spectra[which].1,
        &spec.band,
        setup.site.0,
        setup.site.1,
        spec.scale,
        &mut slot_stream(seed, purpose, r, phase_slot),
    )
}

/// The RMS of a profile along the rail line, m (sampled every 5 cm).
fn profile_rms(p: &RailProfile, site: (f64, f64)) -> f64 {
    if p.is_level() {
        return 0.0;
    }
    let n = ((site.1 - site.0) / 0.05) as usize + 1;
    let s: f64 = (0..n)
        .map(|i| p.at(site.0 + i as f64 * 0.05)[0].powi(2))
        .sum();
    (s / n as f64).sqrt()
}

/// The passes of realisation `r` (or null pair `r`): K baseline passes, then the tested ones
/// (every case; the null: one healthy).
fn realisation_jobs(setup: &Setup<'_>, seed: u64, r: u64, null: bool) -> Vec<PassJob> {
    let v = setup.v;
    let k = v.baseline_passes as u64;
    let vary = setup.config.varying;
    let site = site_profile(
        v.track_profile.as_ref().filter(|_| vary.track_profile),
        Purpose::TrackProfile,
        setup,
        seed,
        r,
        null,
    );
    let evolution = site_profile(
        v.track_evolution.as_ref().filter(|_| vary.track_evolution),
        Purpose::TrackEvolution,
        setup,
        seed,
        r,
        null,
    );
    let site_rms = profile_rms(&site, setup.site);
    let site = Arc::new(site);
    let tested_profile = if evolution.is_level() {
        site.clone()
    } else {
        Arc::new((*site).clone().plus(evolution))
    };
    let tested_rms = profile_rms(&tested_profile, setup.site);
    let (base_noise, tested_noise) = if null {
        (Purpose::NullBaselineNoise, Purpose::NullHealthyNoise)
    } else {
        (Purpose::BaselineNoise, Purpose::DamagedNoise)
    };
    let slot0 = if null { k + 1 } else { 0 };
    let mut jobs = Vec::new();
    for i in 0..k {
        let mut factors = draw_factors(setup, seed, r, slot0 + i);
        factors.profile_rms_m = site_rms;
        jobs.push(PassJob {
            case: None,
            factors,
            profile: site.clone(),
            noise: (base_noise, r, i),
        });
    }
    let mut tested = draw_factors(setup, seed, r, if null { 2 * k + 1 } else { k });
    tested.profile_rms_m = tested_rms;
    let cases: Vec<usize> = if null {
        vec![0]
    } else {
        (0..setup.cases.len()).collect()
    };
    for c in cases {
        jobs.push(PassJob {
            case: Some(c),
            factors: tested,
            profile: tested_profile.clone(),
            noise: (tested_noise, r, 0),
        });
    }
    jobs
}

/// Jobs that share their matrices: the damage case and the bits of the vehicle and bridge
/// factors.
type GroupKey = (Option<usize>, [u64; 7]);

/// Simulates every job of the chunk — those sharing their matrices (case and factors) four
/// at a time, the groups in parallel — and reduces each to its analysis signal.
fn simulate_jobs(
    study: &Study,
    progress: &dyn super::Progress,
    setup: &Setup<'_>,
    jobs: &[Vec<PassJob>],
) -> Result<Vec<Vec<PassSignal>>, RunError> {
    // Groups of (realisation, job) sharing (case, factors), in first-appearance order.
    let mut groups: BTreeMap<GroupKey, Vec<(usize, usize)>> = BTreeMap::new();
    for (ri, js) in jobs.iter().enumerate() {
        for (ji, j) in js.iter().enumerate() {
            let f = &j.factors;
            let bits = [
                f.speed_mps,
                f.payload_kg,
                f.primary_stiffness_factor,
                f.secondary_stiffness_factor,
                f.primary_damping_factor,
                f.secondary_damping_factor,
                f.temperature_c,
            ]
            .map(f64::to_bits);
            groups.entry((j.case, bits)).or_default().push((ri, ji));
        }
    }
    let groups: Vec<Vec<(usize, usize)>> = groups.into_values().collect();
    let done: Vec<Vec<((usize, usize), PassSignal)>> = groups
        .par_iter()
        .map(|members| {
            let first = &jobs[members[0].0][members[0].1];
            let model = apply_factors(&setup.nominal, setup.v, &first.factors);
            let damage = first
                .case
                .map_or_else(Damage::none, |c| setup.cases[c].damage.clone());
            // Members over the same profile (a realisation's baseline passes when only the
            // site varies, every pass when nothing does) are one pass: simulated once.
            let mut unique: Vec<&Arc<RailProfile>> = Vec::new();
            let which: Vec<usize> = members
                .iter()
                .map(|&(ri, ji)| {
                    let p = &jobs[ri][ji].profile;
                    let same =
                        |u: &&Arc<RailProfile>| Arc::ptr_eq(u, p) || (u.is_level() && p.is_level());
                    unique.iter().position(same).unwrap_or_else(|| {
                        unique.push(p);
                        unique.len() - 1
                    })
                })
                .collect();
            let profiles: Vec<RailProfile> = unique.iter().map(|p| (***p).clone()).collect();
            setup
                .simulated
                .fetch_add(profiles.len(), std::sync::atomic::Ordering::Relaxed);
            let records = simulate_passes_over(&model, &damage, &profiles).map_err(|source| {
                RunError::Simulation {
                    speed_kmh: mps_to_kmh(model.simulation.speed_mps),
                    level: first.case.map_or(0.0, |c| setup.cases[c].level),
                    elements: damage
                        .zones
                        .first()
                        .map(|z| z.elements.clone())
                        .unwrap_or_default(),
                    source,
                }
            })?;
            let _ = progress;
            members
                .iter()
                .zip(which)
                .map(|(&(ri, ji), u)| {
                    let sig = pass_signal(study, setup, &jobs[ri][ji], &records[u])?;
                    Ok(((ri, ji), sig))
                })
                .collect::<Result<Vec<_>, RunError>>()
        })
        .collect::<Result<_, _>>()?;
    let mut out: Vec<Vec<Option<PassSignal>>> = jobs
        .iter()
        .map(|js| js.iter().map(|_| None).collect())
        .collect();
    for ((ri, ji), sig) in done.into_iter().flatten() {
        out[ri][ji] = Some(sig);
    }
    Ok(out
        .into_iter()
        .map(|js| {
            js.into_iter()
                .map(|s| s.expect("every job simulated"))
                .collect()
        })
        .collect())
}

/// A pass's clean signal and unit-level noise on the analysis axis: each sensor's record with
/// its noise amplitude and unit noise, resampled (position domain), averaged over sensors.
fn pass_signal(
    study: &Study,
    setup: &Setup<'_>,
    job: &PassJob,
    rec: &PassRecord,
) -> Result<PassSignal, RunError> {
    let sensors: Vec<usize> = match setup.v.sensors {
        Sensors::FrontBogie => vec![0],
        Sensors::EveryBogie => (0..rec.bogies()).collect(),
    };
    let len = setup.len;
    let mut clean = vec![0.0; len];
    let mut noise = vec![0.0; len];
    let mut var = Some(vec![0.0; len]);
    let mut resampled = Vec::new();
    let span = setup.nominal.span_m();
    let window = rec.front_bogie_on_bridge(span);
    let over = match study.noise_window {
        NoiseWindow::Record => 0..rec.len(),
        NoiseWindow::Bridge => window,
    };
    let (purpose, r, slot) = job.noise;
    let mut unit = vec![0.0; rec.len()];
    for &b in &sensors {
        let y = rec.bogie_acc_mps2(b);
        let amplitude = NoiseAmplitude::of(study.noise_reference, y, over.clone());
        fill_unit_noise(
            study.seed,
            purpose,
            r,
            slot | ((b as u64) << SENSOR_SHIFT),
            &mut unit,
        );
        // The sensor's noise at level 1: a·n (a per signal or per sample).
        let scaled: Vec<f64> = (0..rec.len()).map(|i| amplitude.at(i) * unit[i]).collect();
        match setup.v.domain {
            Domain::Time => {
                if rec.len() != len {
                    return Err(RunError::LengthMismatch {
                        speed_kmh: mps_to_kmh(job.factors.speed_mps),
                        level: job.case.map_or(0.0, |c| setup.cases[c].level),
                        expected: len,
                        got: rec.len(),
                    });
                }
                for i in 0..len {
                    clean[i] += y[i];
                    noise[i] += scaled[i];
                }
                if let Some(var) = &mut var {
                    for (i, v) in var.iter_mut().enumerate() {
                        *v += amplitude.at(i).powi(2);
                    }
                }
            }
            Domain::Position => {
                let offset = rec.bogie_offsets_m[b];
                let x0 = rec.front_bogie_x_m[0];
                let (v, dt) = (job.factors.speed_mps, rec.dt_s);
                resampled.push(ResampledSensor {
                    amplitude: amplitude.clone(),
                    len: rec.len(),
                    x0_m: x0,
                    offset_m: offset,
                    step_m: v * dt,
                });
                for (j, &x) in setup.x_axis.iter().enumerate() {
                    // The sample time at which this sensor is at x.
                    let s = (x + offset - x0) / (v * dt);
                    let (yc, nc) = (
                        interpolate(y, s).ok_or_else(|| coverage(job, setup, x))?,
                        interpolate(&scaled, s).ok_or_else(|| coverage(job, setup, x))?,
                    );
                    clean[j] += yc;
                    noise[j] += nc;
                    // White only where the grid point is a record sample (to rounding).
                    let i = s.round();
                    var = var.filter(|_| (s - i).abs() < 1e-9);
                    if let Some(var) = &mut var {
                        var[j] += amplitude.at(i as usize).powi(2);
                    }
                }
            }
        }
    }
    let nb = sensors.len() as f64;
    for i in 0..len {
        clean[i] /= nb;
        noise[i] /= nb;
    }
    if let Some(var) = &mut var {
        for v in var.iter_mut() {
            *v /= nb * nb;
        }
    }
    Ok(PassSignal {
        clean,
        noise,
        noise_cov: match var {
            Some(v) => AxisNoise::White(v),
            None => AxisNoise::Resampled(resampled),
        },
    })
}

/// The mean of the baseline passes' clean signals and of their unit-level noises.
fn baseline_mean(base: &[PassSignal], len: usize) -> (Vec<f64>, Vec<f64>) {
    let k = base.len() as f64;
    let mut bbar = vec![0.0; len];
    let mut mbar = vec![0.0; len];
    for b in base {
        for i in 0..len {
            bbar[i] += b.clean[i];
            mbar[i] += b.noise[i];
        }
    }
    for i in 0..len {
        bbar[i] /= k;
        mbar[i] /= k;
    }
    (bbar, mbar)
}

/// The scan peaks of one realisation (`damaged`: every case, each noise level and then its
/// noise-free difference) or null pair (the healthy tested pass, each noise level): the
/// one-sided S of Δ(ε) = (b̄ − t) + ε·(m̄ − n_t) by linearity, two correlations per tested
/// pass ([`TemplateBank::peak_of_combination`]), over the grid points `over` (the reach).
fn scan_peaks(
    b: &SpeedBank,
    over: Range<usize>,
    bbar: &[f64],
    mbar: &[f64],
    tested: &[PassSignal],
    levels: &[f64],
    damaged: bool,
) -> Vec<Peak> {
    let t = b.bank.templates();
    let (mut cs, mut cn) = (vec![0.0; t], vec![0.0; t]);
    let mut v = vec![0.0; over.len()];
    let mut out = Vec::new();
    for p in tested {
        for (vi, i) in v.iter_mut().zip(over.clone()) {
            *vi = bbar[i] - p.clean[i];
        }
        b.bank.correlate(&v, &mut cs);
        for (vi, i) in v.iter_mut().zip(over.clone()) {
            *vi = mbar[i] - p.noise[i];
        }
        b.bank.correlate(&v, &mut cn);
        for &eps in levels {
            let terms: &[(f64, &[f64])] = if eps == 0.0 { &[] } else { &[(eps, &cn)] };
            out.push(as_peak(b.bank.peak_of_combination(
                Some(&cs),
                terms,
                ALTERNATIVE,
            )));
        }
        if damaged {
            out.push(as_peak(b.bank.peak_of_combination(
                Some(&cs),
                &[],
                ALTERNATIVE,
            )));
        }
    }
    out
}

/// A pass whose record does not reach position `x` of the analysis grid.
fn coverage(job: &PassJob, setup: &Setup<'_>, x: f64) -> RunError {
    RunError::Coverage {
        speed_kmh: mps_to_kmh(job.factors.speed_mps),
        x_m: x,
        needed_m: setup.x_axis.last().copied().unwrap_or(x),
    }
}

/// `y` at fractional sample `s` by the band-limited interpolation of recorded passes
/// (`recording::resample`: a Blackman-windowed sinc over 16 samples, error ≤ 3·10⁻⁴ of a
/// tone's amplitude from 4 samples per period; these records have 40 per period of the
/// band's highest frequency); `None` when `s` is outside `[0, len − 1]`.
fn interpolate(y: &[f64], s: f64) -> Option<f64> {
    (s >= 0.0 && s <= (y.len() - 1) as f64).then(|| sinc_interpolate(y, s))
}

/// The null statistics of a configuration: τ(ε) and the null DIs per noise level, and the
/// scan's.
struct Null<'a> {
    tau: &'a [f64],
    di: &'a [Vec<f64>],
    scan: Option<&'a ScanNull>,
}

/// What each case of a configuration carries besides its cells: realisation 0's noise-free
/// CWT peak and scan statistic, and every realisation's unit deflection.
struct PerCase<'a> {
    /// The scan's bank, as the statistics read it.
    bank: Option<&'a BankSummary>,
    noise_free: &'a [Peak],
    noise_free_scan: &'a [f64],
    unit_deflections: &'a [Vec<f64>],
}

/// d_r(ε) of every realisation from its unit deflection (d/ε; at ε = 0, ∞ where the damage
/// changes the signal and 0 where it does not); `None` when any realisation's d_r is NaN
/// (its Σ_Δ could not be factored; module docs, "The bound").
fn deflections_at(unit: &[f64], eps: f64) -> Option<Vec<f64>> {
    if unit.is_empty() || unit.iter().any(|d| d.is_nan()) {
        return None;
    }
    Some(
        unit.iter()
            .map(|&d| match (eps == 0.0, d > 0.0) {
                (false, _) => d / eps,
                (true, true) => f64::INFINITY,
                (true, false) => 0.0,
            })
            .collect(),
    )
}

/// The rows of a configuration: one per grid scenario (speed × location × level × noise),
/// the noise-free columns those of realisation 0's clean passes; with the bound, the scan,
/// the ROC curves and the POD models (module docs).
fn ensemble_rows(
    setup: &Setup<'_>,
    study: &Study,
    null: &Null<'_>,
    cells: &[Cell],
    per_case: &PerCase<'_>,
    tested: &[PassFactors],
) -> ConfigurationRows {
    let n_eps = study.noise_levels.len();
    let tol = study.localisation_tolerance_m;
    let alpha = study.false_alarm_rate;
    let case_of = |li: usize, di: usize| {
        setup
            .cases
            .iter()
            .position(|c| c.x_c.is_some() && c.location_index == li && c.damage_index == di)
            .unwrap_or(0)
    };
    let mut out = ConfigurationRows::default();
    let mut samples = Vec::new();
    for sc in study.scenarios() {
        let c = if sc.damage_level == 0.0 {
            0
        } else {
            case_of(sc.location_index, sc.damage_index)
        };
        let e = sc.noise_index;
        let case = &setup.cases[c];
        let cell = &cells[c * n_eps + e];
        let t = null.tau[e];
        let located = case.x_c.is_some();
        let nf = per_case.noise_free.get(c).copied();
        let if_located = |v: f64| if located { v } else { f64::NAN };
        let mut row = scenario_row(
            study,
            &sc,
            setup.nominal_speed,
            cell,
            t,
            NoiseFree {
                di: nf.map_or(f64::NAN, |p| p.value),
                x_m: nf.map_or(f64::NAN, |p| if_located(setup.x_axis[p.sample])),
                scale: nf.map_or(f64::NAN, |p| if_located(study.scales[p.scale_index])),
            },
        );
        row.configuration = setup.configuration;
        // The bound of the detector that knows every pass's draws.
        let d_r = deflections_at(&per_case.unit_deflections[c], sc.noise_level);
        let (deflection, pod_mf) = d_r.as_ref().map_or((f64::NAN, f64::NAN), |d| {
            let rms = (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt();
            (rms, pod_known_draws(alpha, d))
        });
        // Equal variances under both hypotheses only for absolute noise.
        let pod_np = d_r
            .as_ref()
            .filter(|_| study.noise_reference == NoiseReference::Absolute)
            .map(|_| pod_mf);
        let scan = per_case.bank.zip(null.scan).map(|(b, sn)| {
            scan_stats(
                cell,
                b,
                sn.tau[e],
                &sn.null[e],
                per_case.noise_free_scan[c],
                case.x_c,
                tol,
            )
        });
        let auc = scenario_rocs(
            &mut out.roc,
            sc.index,
            cell,
            &null.di[e],
            null.scan.map(|sn| sn.null[e].as_slice()),
            d_r.as_deref().unwrap_or_default(),
            alpha,
        );
        row.bounds = Some(ScenarioBounds {
            deflection,
            pod_matched_filter: pod_mf,
            pod_neyman_pearson: pod_np,
            auc,
            scan: scan.clone(),
        });
        samples.push(handbook::Sample {
            row: out.rows.len(),
            di: &cell.di,
            tau: t,
            null_median: quantile_of(&null.di[e], 0.5),
            scan: null.scan.map(|sn| {
                (
                    cell.scan.as_slice(),
                    sn.tau[e],
                    quantile_of(&sn.null[e], 0.5),
                )
            }),
        });
        out.rows.push(row);
        if study.outputs.realisations {
            for (r, (&di, &(si, smp))) in cell.di.iter().zip(&cell.argmax).enumerate() {
                let x_hat = locate(&setup.x_axis, smp as usize);
                out.realisations.push(RealisationRow {
                    scenario: sc.index,
                    realisation: r,
                    di,
                    scale_index: si as usize,
                    scale: study.scales[si as usize],
                    sample: smp as usize,
                    time_s: setup.time_axis[smp as usize],
                    x_hat_m: x_hat,
                    hit: case.x_c.is_some_and(|xc| is_hit(x_hat, xc, tol)),
                    detected: is_detected(di, t),
                    tested: tested.get(r).copied(),
                    scan: per_case
                        .bank
                        .zip(scan.as_ref())
                        .map(|(b, st)| b.realisation(cell, r, st.threshold)),
                    deflection: d_r.as_ref().map(|d| d[r]),
                });
            }
        }
    }
    out.pod_models = handbook::pod_models(&out.rows, &samples);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::simulate_pass;
    use crate::study::run::{NoProgress, NoStore};
    use crate::study::validate::from_toml_str;
    use crate::wavelet::CpuCwt;
    use std::path::Path;

    /// One realisation's scan statistics and deflections recomputed literally: Δ formed as
    /// the mean of the noisy baseline passes minus the noisy tested pass, the templates
    /// simulated here (nominal healthy minus nominal damaged pass), S = max_k ⟨Δ, u_k⟩/‖u_k‖
    /// by plain sums; d = ‖s‖/√(1/K + 1) for absolute noise (unit σ on every pass) with s
    /// the healthy minus the damaged tested pass.
    #[test]
    fn an_ensemble_call_holds_at_most_64_mib_of_differences() {
        // 3 cases × (5 + 1) levels over 2 000 points: 288 kB a realisation, 233 per call
        // (a chunk of 64 in one); 31 cases × 7 over 3 000: 5.2 MB, 12 per call.
        assert_eq!(realisations_per_call(18, 2000), 233);
        assert_eq!(realisations_per_call(217, 3000), 12);
        assert_eq!(realisations_per_call(1, 100_000_000), 1);
    }

    #[test]
    fn a_realisations_scan_and_deflection_are_those_of_its_signals() {
        let src = "name = \"t\"\nseed = 5\nrealisations = 2\nnull_pairs = 20\n\
            [damage]\nlevels = [0.0, 0.1]\nelements = [22, 23]\n\
            [noise]\nlevels = [0.0, 0.02]\nreference = \"absolute\"\n\
            [wavelet]\nscales = [10, 30, 50]\nbackend = \"cpu\"\n\
            [scan]\nlocations = 3\nlevels = 2\n\
            [variability]\nbaseline_passes = 2\nspeed_kmh = 120\n\
            payload_kg = { uniform = [0, 3000] }\n";
        let study = from_toml_str(src, Path::new("t.toml")).unwrap();
        let v = study.variability.as_ref().unwrap();
        let configs = v.configurations();
        let cpu = CpuCwt::new();
        let options = super::super::RunOptions { chunk: 64 };
        let e = Engine::new(&study, &cpu, (&NoProgress, &NoStore), &options, true, false);
        let mut setup = e.ensemble_setup(0, &configs[0], v).unwrap();
        let scan = study.scan.as_ref().unwrap();
        let bank = LazyBank::default();
        setup.bank = Some(&bank);
        let peaks = e.ensemble_chunk(&setup, 1..2, false).unwrap();
        let levels = [0.0, 0.02];
        let cases = setup.cases.len();
        assert_eq!(cases, 2);
        let per_r = cases * (levels.len() + 1);
        assert_eq!(peaks.len(), per_r + cases + per_r);
        // The realisation's passes, and the templates, simulated here.
        let jobs = vec![realisation_jobs(&setup, study.seed, 1, false)];
        let sig = simulate_jobs(&study, &NoProgress, &setup, &jobs)
            .unwrap()
            .remove(0);
        let k = 2;
        // The bound and the scan read the grid points the window's coefficients read: every
        // sample any tap of any scale touches from a window point.
        let mut read = vec![false; setup.len];
        for f in setup.plan.filters() {
            for w in setup.window.clone() {
                for j in 0..f.taps.len() {
                    let i = w as i64 + j as i64 - f.centre as i64;
                    if (0..setup.len as i64).contains(&i) {
                        read[i as usize] = true;
                    }
                }
            }
        }
        let reach =
            read.iter().position(|&r| r).unwrap()..read.iter().rposition(|&r| r).unwrap() + 1;
        assert_eq!(reach, setup.reach);
        let healthy = simulate_pass(&setup.nominal, &Damage::none()).unwrap();
        let u: Vec<Vec<f64>> = super::super::bank::templates(&study, scan)
            .iter()
            .map(|t| {
                let p =
                    simulate_pass(&setup.nominal, &Damage::single(t.level, &t.elements)).unwrap();
                reach
                    .clone()
                    .map(|i| healthy.front_bogie_acc_mps2[i] - p.front_bogie_acc_mps2[i])
                    .collect()
            })
            .collect();
        for c in 0..cases {
            let t = &sig[k + c];
            for (ei, &eps) in levels.iter().enumerate() {
                let delta: Vec<f64> = reach
                    .clone()
                    .map(|i| {
                        let b: f64 = (0..k)
                            .map(|j| sig[j].clean[i] + eps * sig[j].noise[i])
                            .sum::<f64>()
                            / k as f64;
                        b - (t.clean[i] + eps * t.noise[i])
                    })
                    .collect();
                let want = u
                    .iter()
                    .map(|u| {
                        let dot: f64 = delta.iter().zip(u).map(|(a, b)| a * b).sum();
                        dot / u.iter().map(|x| x * x).sum::<f64>().sqrt()
                    })
                    .fold(f64::NEG_INFINITY, f64::max);
                let got = peaks[per_r + cases + c * (levels.len() + 1) + ei].value;
                assert!(
                    (got - want).abs() <= 1e-9 * want.abs().max(1e-6),
                    "case {c} ε {eps}: S {got} vs {want}"
                );
            }
            let s2: f64 = reach
                .clone()
                .map(|i| (sig[k].clean[i] - t.clean[i]).powi(2))
                .sum();
            let want = s2.sqrt() / (1.0 / k as f64 + 1.0).sqrt();
            let got = peaks[per_r + c].value;
            assert!(
                (got - want).abs() <= 1e-12 * want.max(1e-300),
                "case {c}: d {got} vs {want}"
            );
            assert_eq!(c == 0, got == 0.0, "the control's d is 0, the damage's not");
        }
    }
}
