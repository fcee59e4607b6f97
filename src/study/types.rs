//! The validated, fully resolved study: what everything downstream of `study::validate`
//! takes. No `Option` defaults left; SI units; scales resolved to samples.

use std::path::PathBuf;

use crate::backend::BackendChoice;
use crate::model::ModelParams;
use crate::noise::{NoiseReference, NoiseWindow};
use crate::wavelet::{Discretisation, ScaleSpec};

/// One damage location of the grid: a named set of beam elements (1-based).
#[derive(Debug, Clone, PartialEq)]
pub struct DamageLocation {
    /// 1-based element numbers (one zone).
    pub elements: Vec<usize>,
}

/// Which outputs beyond `detectability.parquet`, `summary.parquet`, `manifest.json`.
#[derive(Debug, Clone, PartialEq)]
pub struct Outputs {
    /// `realisations.parquet`: DI, argmax and hit per realisation.
    pub realisations: bool,
    /// `signals.parquet`: the clean signals with time and bogie position.
    pub signals: bool,
    /// `scalograms.parquet` and difference-map plots for these damage levels (noise-free,
    /// and one noisy example): indices into [`Study::damage_levels`], ascending.
    pub scalograms: Vec<usize>,
    /// The noise levels of the noisy example maps (realisation 0 of each scalogram's damage
    /// level): indices into [`Study::noise_levels`], ascending; `None` for the default (1 %
    /// when the grid has it, else its smallest non-zero level: `study::run::maps`).
    pub noisy_maps: Option<Vec<usize>>,
    /// PNG plots.
    pub plots: bool,
}

impl Default for Outputs {
    /// The switches' defaults; which damage levels get scalograms depends on the grid
    /// (`study::validate`: those of 10 % and 20 % that are damage levels).
    fn default() -> Self {
        Self {
            realisations: false,
            signals: true,
            scalograms: Vec::new(),
            noisy_maps: None,
            plots: true,
        }
    }
}

/// The scan detector's template bank (`[scan]`; `detect::scan`, `study::run::bank`): the
/// clean difference signals y_h − y_d of `locations` damage zones spread evenly along the
/// span (each as many elements as the grid's first location), at the depth losses of
/// [`BankLevels`], one simulated pass each per zone, level and speed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanBank {
    pub locations: usize,
    pub levels: BankLevels,
}

/// The damage levels of a [`ScanBank`]'s templates (`[scan] templates`).
///
/// The scan fits each template's amplitude θ (`detect::scan`), and a zone's clean
/// difference is very nearly linear in the zone's *flexibility* increase
/// φ(α) = (1 − α)⁻³ − 1 (EI·(1 − α)³ is the damaged stiffness; by the unit-load theorem the
/// quasi-static deflection of a simply supported span is exactly linear in each element's
/// flexibility 1/EI). On the paper's bridge ‖u(α)‖/φ(α) stays within 0.4 % (zone 22–23)
/// and 5 % (elements 40–41, near midspan) of its value at α → 0 over α ∈ [0, 0.3]; what
/// does change is the shape of the free vibration (the cosine of elements 40–41's 0.1 % and
/// 30 % templates is 0.94, of zone 22–23's 0.98). So one template per zone, at a small reference level, stands
/// for every level of that zone, θ̂·φ(α_ref) estimating φ(α) ([`BankLevels::size`]). On
/// bowe2015 the 30 × 1 linear bank and the 30 × 10 grid give the same d90, detections and
/// localisation within the Monte Carlo error (REPRODUCTION.md §6) from a tenth of the
/// template passes; the grid stays for studies where the shape matters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BankLevels {
    /// `templates = "linear"` (the default): one template per zone at
    /// [`BankLevels::LINEAR_REFERENCE`], its fitted amplitude covering every level.
    Linear,
    /// `templates = "grid"`: `count` levels `max_level·k/count`, k = 1 … `count`.
    Grid {
        count: usize,
        /// Depth loss of the grid's largest level.
        max_level: f64,
    },
}

impl BankLevels {
    /// The linear bank's reference depth loss, 1 %: small enough that the template is the
    /// tangent in φ (its cosine with the 0.1 % template ≥ 0.99998 on the paper's bridge),
    /// large enough that y_h − y_d (0.2–0.3 % of y) keeps 12 significant digits.
    pub const LINEAR_REFERENCE: f64 = 0.01;

    /// The depth losses simulated per zone, ascending.
    pub fn simulated(&self) -> Vec<f64> {
        match *self {
            Self::Linear => vec![Self::LINEAR_REFERENCE],
            Self::Grid { count, max_level } => (1..=count)
                .map(|k| max_level * (k as f64 / count as f64))
                .collect(),
        }
    }

    /// The number of levels simulated per zone.
    pub fn count(&self) -> usize {
        match *self {
            Self::Linear => 1,
            Self::Grid { count, .. } => count,
        }
    }

    /// The size estimate of a template of depth loss `level` fitted with amplitude `theta`
    /// (θ̂ = S/‖u‖): the depth loss whose flexibility increase is θ̂·φ(level),
    /// α̂ = 1 − (1 + θ̂·φ(level))^(−1/3) — `level` itself at θ̂ = 1. Below zero (a statistic
    /// with no evidence of damage) it continues linearly, α̂ = θ̂·φ(level)/3 (the same value
    /// and slope at 0), so that every realisation has a finite estimate.
    /// (Written with `ln_1p` and `exp_m1`, exact to round-off for small levels and θ̂.)
    pub fn size(level: f64, theta: f64) -> f64 {
        let phi = (-3.0 * (-level).ln_1p()).exp_m1() * theta;
        if phi >= 0.0 {
            -(-phi.ln_1p() / 3.0).exp_m1()
        } else {
            phi / 3.0
        }
    }
}

/// How many passes (`[passes]`, issue 12; `study::run::pass_sweep`): the numbers of tested
/// passes K_test swept at the study's `baseline_passes`, and of baseline passes K_baseline
/// swept at K_test = 1, each list ascending, without repeats, in 1 ..= [`PassSweep::MAX`].
/// Plain studies only. Either list may be empty.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PassSweep {
    pub tested: Vec<usize>,
    pub baseline: Vec<usize>,
}

/// One point (K_baseline, K_test) of a [`PassSweep`]: the baseline is the mean of
/// `baseline` noisy healthy passes, the tested signal the mean of `tested` noisy passes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct PassPoint {
    pub baseline: usize,
    pub tested: usize,
}

/// The two sweeps of a [`PassSweep`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sweep {
    /// K_test swept at the study's baseline passes.
    Tested,
    /// K_baseline swept at K_test = 1.
    Baseline,
}

impl Sweep {
    /// Both, in the order of the tables.
    pub const ALL: [Sweep; 2] = [Self::Tested, Self::Baseline];

    /// `tested` or `baseline` (the `sweep` column).
    pub fn name(self) -> &'static str {
        match self {
            Self::Tested => "tested",
            Self::Baseline => "baseline",
        }
    }
}

impl PassSweep {
    /// The largest number of passes a sweep may average.
    pub const MAX: usize = 64;

    /// The swept counts of `sweep`.
    pub fn counts(&self, sweep: Sweep) -> &[usize] {
        match sweep {
            Sweep::Tested => &self.tested,
            Sweep::Baseline => &self.baseline,
        }
    }

    /// The point of count `k` of `sweep` in a study of `baseline_passes`.
    pub fn point(sweep: Sweep, k: usize, baseline_passes: usize) -> PassPoint {
        match sweep {
            Sweep::Tested => PassPoint {
                baseline: baseline_passes,
                tested: k,
            },
            Sweep::Baseline => PassPoint {
                baseline: k,
                tested: 1,
            },
        }
    }

    /// Every distinct point of both sweeps, ascending (a point in both, K_baseline =
    /// `baseline_passes` and K_test = 1, once): what the engine computes.
    pub fn points(&self, baseline_passes: usize) -> Vec<PassPoint> {
        let mut v: Vec<PassPoint> = Sweep::ALL
            .iter()
            .flat_map(|&s| {
                self.counts(s)
                    .iter()
                    .map(move |&k| Self::point(s, k, baseline_passes))
            })
            .collect();
        v.sort_unstable();
        v.dedup();
        v
    }
}

/// How the Monte Carlo indicators are computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Method {
    /// Common random numbers through the CWT's linearity: transform unit noise once per
    /// realisation and reuse it for every noise and damage level (DESIGN.md §4).
    #[default]
    CommonRandomNumbers,
    /// Form every noisy signal and transform it (the reference path; needed for
    /// `pointwise` noise).
    Direct,
}

impl Method {
    /// Every method, in the order messages list them.
    pub const ALL: [Method; 2] = [Self::CommonRandomNumbers, Self::Direct];

    /// The name used in study files and outputs: `crn` or `direct`.
    pub fn name(&self) -> &'static str {
        match self {
            Self::CommonRandomNumbers => "crn",
            Self::Direct => "direct",
        }
    }
}

/// A validated study.
#[derive(Debug, Clone, PartialEq)]
pub struct Study {
    /// The study's name (file stem unless given).
    pub name: String,
    /// Where it was read from (for messages and the manifest).
    pub source_path: PathBuf,
    /// The study file's full text (recorded in outputs).
    pub source_text: String,
    /// The model, with the study's overrides applied (speed and dt inside are the defaults
    /// for the grid below).
    pub model: ModelParams,
    /// Vehicle speeds of the grid, m/s.
    pub speeds_mps: Vec<f64>,
    /// Damage levels α of the grid (depth loss, [0, 1)); 0 is allowed and is a healthy
    /// control.
    pub damage_levels: Vec<f64>,
    /// Damage locations of the grid.
    pub damage_locations: Vec<DamageLocation>,
    /// Noise levels ε of the grid (0.01 = 1 %).
    pub noise_levels: Vec<f64>,
    pub noise_reference: NoiseReference,
    /// What a relative reference's statistic is taken over.
    pub noise_window: NoiseWindow,
    /// Every damaged pass rides over its damage's extra dead-load sag (`[damage]
    /// dead_load_sag`; the damage arose after the track was levelled).
    pub dead_load_sag: bool,
    /// Monte Carlo realisations per scenario.
    pub realisations: usize,
    /// Healthy-vs-healthy pairs for the null distribution.
    pub null_pairs: usize,
    /// False-alarm rate α of the detection threshold.
    pub false_alarm_rate: f64,
    /// Noisy healthy passes averaged into the baseline (K).
    pub baseline_passes: usize,
    /// Localisation hit tolerance, m.
    pub localisation_tolerance_m: f64,
    /// The scales as given, and resolved (samples, at the model's dt).
    pub scale_spec: ScaleSpec,
    pub scales: Vec<f64>,
    pub discretisation: Discretisation,
    pub backend: BackendChoice,
    pub method: Method,
    /// The study seed of every random stream.
    pub seed: u64,
    pub outputs: Outputs,
    /// The scan detector's template bank; `None`: no scan (`[scan] enabled = false`, or a
    /// variability study, where the difference signal is not one known signal).
    pub scan: Option<ScanBank>,
    /// The pass-count sweep (`[passes]`); `None`: none.
    pub passes: Option<PassSweep>,
    /// Pass-to-pass variability (`[variability]`); `None`: every pass of a scenario is the
    /// same clean pass and only the measurement noise is random.
    pub variability: Option<super::variability::Variability>,
    /// What validation found and let pass (`file:line:col: warning: field: …`), printed by
    /// `validate` and `run`.
    pub warnings: Vec<String>,
}

impl Study {
    /// Lower-case hex SHA-256 of the study text ([`Self::source_text`]): what names this
    /// study in every output's metadata, the manifest and the resume journal's fingerprint.
    pub fn sha256(&self) -> String {
        use sha2::{Digest, Sha256};
        let digest = Sha256::digest(self.source_text.as_bytes());
        digest.iter().map(|b| format!("{b:02x}")).collect()
    }
}
