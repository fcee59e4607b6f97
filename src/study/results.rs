//! What a study run produces, in memory: one row per scenario, one per (noise level, speed,
//! location) summary, optional per-realisation rows, the clean signals, the chosen
//! difference maps, and how long each phase took. [`crate::output`] turns these into files;
//! nothing here does I/O.

use std::ops::Range;

use crate::detect::GridCrossing;

/// One scenario of the grid (speed × location × damage level × noise level) and its
/// detectability statistics (DESIGN.md §4).
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioRow {
    /// Index into the study's scenario grid (configuration-major in a variability study).
    pub scenario: usize,
    /// Index into [`StudyResults::configurations`] (0 without variability).
    pub configuration: usize,
    pub speed_index: usize,
    pub speed_mps: f64,
    pub location_index: usize,
    /// The damaged elements (1-based) of this location.
    pub damage_elements: Vec<usize>,
    /// Centre of the damaged zone from the left support, m.
    pub damage_x_m: f64,
    /// Depth loss α (0 = healthy control: its POD is the realised false-alarm rate).
    pub damage_level: f64,
    pub noise_index: usize,
    /// ε (0.01 = 1 %).
    pub noise_level: f64,
    /// Monte Carlo realisations (trials of the POD).
    pub realisations: usize,
    /// Detection threshold τ(ε): the (1 − α) empirical quantile of the null DIs.
    pub threshold: f64,
    /// Realisations with DI > τ.
    pub detections: usize,
    pub pod: f64,
    /// 95 % Clopper–Pearson interval of the POD.
    pub pod_ci_low: f64,
    pub pod_ci_high: f64,
    pub di_mean: f64,
    pub di_std: f64,
    pub di_p05: f64,
    pub di_p50: f64,
    pub di_p95: f64,
    pub di_min: f64,
    pub di_max: f64,
    /// DI of the clean (ε = 0) healthy vs damaged pair.
    pub di_noise_free: f64,
    /// Front bogie position at the noise-free argmax, m (NaN for level 0).
    pub noise_free_x_m: f64,
    /// Scale (samples) of the noise-free argmax (NaN for level 0).
    pub noise_free_scale: f64,
    /// Fraction of realisations with |x̂ − damage_x_m| ≤ tolerance (NaN for level 0).
    pub loc_hit_rate: f64,
    /// Mean |x̂ − damage_x_m| over all realisations, m (NaN for level 0).
    pub loc_error_mean_m: f64,
    /// The optimal-detector bounds and the scan (issue 12); `None` in a variability study,
    /// where the difference signal is not one known signal.
    pub bounds: Option<ScenarioBounds>,
}

/// How well any detector could do on one scenario, and how the scan did (issue 12;
/// `detect::bound`, `detect::scan`, `study::run::bounds`).
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioBounds {
    /// d = √(Σ sᵢ²/σ0ᵢ²) of the clean difference s = y_h − y_d over the samples the
    /// window's CWT coefficients read (the reach, `study::run::passes::reach`),
    /// σ0 the null σ of the difference (K baseline passes and one tested pass); +∞ at noise
    /// level 0 when the damage changes the signal.
    pub deflection: f64,
    /// Q(Q⁻¹(α) − d) at the study's α: the Neyman–Pearson bound when the noise variance does
    /// not depend on the damage (absolute noise), the matched filter's POD otherwise.
    pub pod_matched_filter: f64,
    /// The exact Neyman–Pearson bound with the damaged pass's own noise scale (equal to
    /// `pod_matched_filter` for absolute noise); `None` when it could not be computed.
    pub pod_neyman_pearson: Option<f64>,
    /// Area under the CWT rule's empirical ROC against the null DIs.
    pub auc: f64,
    /// The scan; `None` with `[scan] enabled = false`.
    pub scan: Option<ScanStats>,
}

/// The scan detector on one scenario, from the same realisations as the CWT rule.
#[derive(Debug, Clone, PartialEq)]
pub struct ScanStats {
    /// τ_scan(ε): the (1 − α) conformal quantile of the scan's null statistics, m/s².
    pub threshold: f64,
    pub detections: usize,
    pub pod: f64,
    pub pod_ci_low: f64,
    pub pod_ci_high: f64,
    /// The scan statistic S over the realisations, m/s².
    pub di_mean: f64,
    pub di_std: f64,
    pub di_p50: f64,
    /// S of the noise-free difference.
    pub di_noise_free: f64,
    /// Area under the scan's empirical ROC.
    pub auc: f64,
    /// Fraction of realisations whose winning template lies within the tolerance of the
    /// damage (NaN for level 0).
    pub loc_hit_rate: f64,
    /// Mean |x̂ − damage_x_m| of the winning template's zone centre, m (NaN for level 0).
    pub loc_error_mean_m: f64,
    /// Mean and median of the size estimate over the realisations: the depth loss whose
    /// flexibility increase is θ̂ times the winning template's (`BankLevels::size`).
    pub size_mean: f64,
    pub size_p50: f64,
}

/// Minimum detectable damage for one noise level, speed and location.
#[derive(Debug, Clone, PartialEq)]
pub struct SummaryRow {
    /// Index into [`StudyResults::configurations`].
    pub configuration: usize,
    pub noise_index: usize,
    pub noise_level: f64,
    pub speed_index: usize,
    pub speed_mps: f64,
    pub location_index: usize,
    pub damage_elements: Vec<usize>,
    pub damage_x_m: f64,
    /// τ(ε) at this speed.
    pub threshold: f64,
    /// Smallest damage level with POD ≥ 0.9, on the damaged levels of the grid: interpolated
    /// between two of them, or censored below / above the grid
    /// ([`crate::detect::crossing_on_damage_grid`]).
    pub d90: GridCrossing,
    /// The same with the lower 95 % Clopper–Pearson bound in place of the POD (a90/95).
    pub d90_95: GridCrossing,
    /// d90 of the matched-filter bound, of the exact Neyman–Pearson bound and of the scan
    /// (None in a variability study; the scan's also without a scan).
    pub d90_matched_filter: Option<GridCrossing>,
    pub d90_neyman_pearson: Option<GridCrossing>,
    pub d90_scan: Option<GridCrossing>,
}

/// One scenario at one count of the pass-count sweep (`[passes]`, `study::run::pass_sweep`):
/// the POD of the CWT rule when the tested signal is the mean of `point.tested` noisy passes
/// and the baseline the mean of `point.baseline`, against that point's own threshold.
#[derive(Debug, Clone, PartialEq)]
pub struct PassSweepRow {
    /// The scenario of the grid (its keys are in [`StudyResults::scenarios`]).
    pub scenario: usize,
    pub sweep: crate::study::Sweep,
    /// The swept count: K_test (`Tested`) or K_baseline (`Baseline`).
    pub passes: usize,
    pub point: crate::study::PassPoint,
    pub realisations: usize,
    /// τ(ε; K_baseline, K_test) of this point's null pairs.
    pub threshold: f64,
    pub detections: usize,
    pub pod: f64,
    pub pod_ci_low: f64,
    pub pod_ci_high: f64,
    /// The matched filter's deflection d and POD Q(Q⁻¹(α) − d) at this point (`run::bounds`).
    pub deflection: f64,
    pub pod_matched_filter: f64,
}

/// d90 of one (noise level, speed, location) at one count of the pass-count sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct PassSweepSummaryRow {
    pub noise_index: usize,
    pub noise_level: f64,
    pub speed_index: usize,
    pub speed_mps: f64,
    pub location_index: usize,
    pub damage_elements: Vec<usize>,
    pub damage_x_m: f64,
    pub sweep: crate::study::Sweep,
    pub passes: usize,
    pub point: crate::study::PassPoint,
    pub threshold: f64,
    /// As [`SummaryRow::d90`], [`SummaryRow::d90_95`] and [`SummaryRow::d90_matched_filter`].
    pub d90: GridCrossing,
    pub d90_95: GridCrossing,
    pub d90_matched_filter: GridCrossing,
}

/// One Monte Carlo realisation of one scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct RealisationRow {
    pub scenario: usize,
    pub realisation: usize,
    pub di: f64,
    pub scale_index: usize,
    /// Scale of the argmax, samples.
    pub scale: f64,
    /// Sample of the argmax (index into the whole pass).
    pub sample: usize,
    pub time_s: f64,
    /// Front bogie position at the argmax, m.
    pub x_hat_m: f64,
    pub hit: bool,
    pub detected: bool,
    /// The tested pass's drawn factors (variability studies).
    pub tested: Option<PassFactors>,
    /// The scan on the same realisation (None without a scan).
    pub scan: Option<RealisationScan>,
    /// The deflection d_r of this realisation's own draws (variability studies, where the
    /// noise of Δ is white on the analysis axis; `study::run::ensemble`, "The bound"); +∞ at
    /// noise level 0 when the damage changes the signal.
    pub deflection: Option<f64>,
}

/// The scan detector on one realisation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RealisationScan {
    /// S, m/s².
    pub di: f64,
    pub detected: bool,
    /// The winning template's zone centre, m.
    pub x_hat_m: f64,
    /// The depth loss whose flexibility increase is θ̂ times the winning template's
    /// (`BankLevels::size`).
    pub size: f64,
}

/// One operating point of an ROC curve of one scenario (`roc.parquet`).
#[derive(Debug, Clone, PartialEq)]
pub struct RocRow {
    pub scenario: usize,
    /// `cwt`, `scan` or `matched_filter`.
    pub detector: &'static str,
    pub false_alarm_rate: f64,
    pub pod: f64,
    /// The threshold of the point (m/s²); NaN for the matched filter's analytical curve.
    pub threshold: f64,
    /// The curve's area.
    pub auc: f64,
}

/// One MIL-HDBK-1823A POD model fitted to one (configuration, noise level, speed, location)
/// group (`pod_model.parquet`).
#[derive(Debug, Clone, PartialEq)]
pub struct PodModelRow {
    pub configuration: usize,
    pub noise_index: usize,
    pub noise_level: f64,
    pub speed_index: usize,
    pub speed_mps: f64,
    pub location_index: usize,
    pub damage_elements: Vec<usize>,
    /// `cwt` or `scan`.
    pub detector: &'static str,
    /// `hit_miss` or `signal_response`.
    pub model: &'static str,
    /// `logit` / `probit` (hit/miss), `normal` (signal response).
    pub link: &'static str,
    /// `linear` or `log`: the size scale.
    pub size_scale: &'static str,
    /// `linear` or `log` (signal response); empty for hit/miss.
    pub response_scale: &'static str,
    /// The hit/miss fit with the smallest deviance of its group and detector.
    pub chosen: bool,
    pub observations: usize,
    pub hits: usize,
    /// β₀, β₁, σ (signal response only; NaN otherwise).
    pub intercept: f64,
    pub slope: f64,
    pub sigma: f64,
    /// Covariance of (β₀, β₁[, σ]), row-major 3 × 3 (σ entries NaN for hit/miss).
    pub covariance: [[f64; 3]; 3],
    pub log_likelihood: f64,
    /// −2ℓ (hit/miss; NaN for signal response).
    pub deviance: f64,
    pub a50: f64,
    pub a90: f64,
    pub a90_95: f64,
    /// The decision threshold of a signal-response model and its censoring floor, m/s².
    pub decision: f64,
    pub floor: f64,
    /// Responses at or below the floor and at or above saturation (signal response).
    pub censored: Option<(usize, usize)>,
    /// The fitted POD curve and its 95 % lower bound at 61 levels from 0 to the group's
    /// largest damage level, (level, POD, lower bound; NaN where it does not exist), for the
    /// plots: the chosen hit/miss fit only (empty otherwise).
    pub curve: Vec<(f64, f64, f64)>,
    /// Why the fit or a critical size is missing ("" when none is).
    pub note: String,
}

/// The factors one pass was simulated with (drawn or nominal).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PassFactors {
    pub speed_mps: f64,
    pub payload_kg: f64,
    pub primary_stiffness_factor: f64,
    pub secondary_stiffness_factor: f64,
    pub primary_damping_factor: f64,
    pub secondary_damping_factor: f64,
    /// °C (NaN when the study has no temperature factor).
    pub temperature_c: f64,
    /// RMS of the rail profile the pass rode over, along the whole rail line, m (0 for a
    /// level rail).
    pub profile_rms_m: f64,
}

/// One simulated pass of a variability study, for `passes.parquet`.
#[derive(Debug, Clone, PartialEq)]
pub struct PassDraw {
    pub configuration: usize,
    /// The realisation, or the null pair for a null pass.
    pub realisation: usize,
    pub null: bool,
    /// `baseline` (k) or `tested`.
    pub role: &'static str,
    /// The baseline pass index k (0 for a tested pass).
    pub index: usize,
    pub factors: PassFactors,
}

/// A clean simulated pass (front bogie signal).
#[derive(Debug, Clone, PartialEq)]
pub struct CleanSignal {
    pub pass: usize,
    pub speed_index: usize,
    pub speed_mps: f64,
    /// `None` for the healthy pass.
    pub location_index: Option<usize>,
    pub damage_level: f64,
    pub time_s: Vec<f64>,
    pub bogie_x_m: Vec<f64>,
    pub acc_mps2: Vec<f64>,
    /// The analysis window (front bogie on the bridge).
    pub window: Range<usize>,
}

/// A difference map W(baseline) − W(damaged) over the analysis window (the paper's
/// Figures 5, 6 and 8).
#[derive(Debug, Clone, PartialEq)]
pub struct DifferenceMap {
    pub speed_index: usize,
    pub speed_mps: f64,
    pub location_index: usize,
    pub damage_elements: Vec<usize>,
    pub damage_x_m: f64,
    pub damage_level: f64,
    /// 0 for a noise-free map.
    pub noise_level: f64,
    /// The realisation of a noisy map.
    pub realisation: Option<usize>,
    /// Scales, samples.
    pub scales: Vec<f64>,
    /// Sampling period, s.
    pub dt_s: f64,
    /// Pass samples covered by the map's columns.
    pub window: Range<usize>,
    /// Time and front bogie position of each column.
    pub time_s: Vec<f64>,
    pub bogie_x_m: Vec<f64>,
    /// S × W, row-major (scale-major).
    pub values: Vec<f64>,
    /// max |value| and where (scale index, column index).
    pub peak_value: f64,
    pub peak_scale_index: usize,
    pub peak_column: usize,
}

/// Wall-clock seconds per phase.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Timings {
    /// The clean passes (Newmark).
    pub simulation_s: f64,
    /// Drawing unit noise and forming the signals to transform.
    pub noise_s: f64,
    /// Wavelet transforms (clean difference maps, noise maps, null maps).
    pub cwt_s: f64,
    /// Indicators, thresholds, POD, localisation, summaries.
    pub statistics_s: f64,
    /// Writing files (filled in by the caller that writes them).
    pub output_s: f64,
    /// The device's time inside the backend's kernels during the run (part of `cwt_s` and
    /// `statistics_s`, not a phase of its own), where the backend measures it: the GPU
    /// backend with timestamp queries ([`crate::wavelet::CwtBackend::device_time`]).
    pub device_kernels_s: Option<f64>,
}

/// Which backend ran and why.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BackendInfo {
    /// `cpu` or `gpu`.
    pub name: String,
    /// The backend's own description (adapter name, threads).
    pub description: String,
    /// The selection reason line.
    pub reason: String,
    /// `f64` or `f32`.
    pub precision: String,
}

/// Everything a run produced.
#[derive(Debug, Clone, PartialEq)]
pub struct StudyResults {
    /// The variability configurations, by name (`["none"]` without variability).
    pub configurations: Vec<String>,
    /// Every pass of a variability study with its draws (when realisations are written).
    pub passes: Vec<PassDraw>,
    pub backend: BackendInfo,
    /// `crn` or `direct`.
    pub method: String,
    pub scenarios: Vec<ScenarioRow>,
    pub summary: Vec<SummaryRow>,
    /// Empty unless the study asks for `realisations.parquet`.
    pub realisations: Vec<RealisationRow>,
    /// Empty unless the study asks for `signals.parquet`.
    pub signals: Vec<CleanSignal>,
    /// Noise-free maps of the chosen damage levels, and one noisy map each.
    pub maps: Vec<DifferenceMap>,
    /// Clean passes simulated.
    pub passes_simulated: usize,
    /// Monte Carlo chunks taken from a journal of an interrupted earlier run (0 for a fresh
    /// run; `study::run::run_resumable`).
    pub resumed_chunks: usize,
    pub timings: Timings,
    /// Solver warnings and other non-fatal findings, one line each.
    pub warnings: Vec<String>,
    /// The ROC curves (`roc.parquet`; empty in a variability study).
    pub roc: Vec<RocRow>,
    /// The handbook POD models (`pod_model.parquet`).
    pub pod_models: Vec<PodModelRow>,
    /// The pass-count sweep (`pass_sweep.parquet`, `pass_sweep_summary.parquet`; empty
    /// without `[passes]`).
    pub pass_sweep: Vec<PassSweepRow>,
    pub pass_sweep_summary: Vec<PassSweepSummaryRow>,
}
