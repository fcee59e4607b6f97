//! The scan detector in the engine (issue 12, item 2): each speed's template bank, and the
//! scan statistic of every null pair and realisation, computed beside the CWT rule's from
//! the same unit noise (common random numbers: the comparison is paired).
//!
//! **The bank** ([`Engine::template_banks`]). For each speed, one clean pass per template:
//! damage zones of as many elements as the grid's first location, their first elements
//! spread evenly from element 1 to the last that fits ([`bank_zones`]), × the bank's levels
//! ([`BankLevels`]: one reference level per zone in the default linear bank, whose fitted
//! amplitude covers every level; `levels` of them in a grid); the template is the clean
//! difference u = y_h − y_t over the reach (`passes::reach`: every sample a CWT coefficient
//! of the window reads, so the scan sees the data the CWT rule sees), in a [`TemplateBank`]
//! with unit σ. A template pass is simulated only up to the reach's end
//! ([`simulate_pass_head`]: bit for bit the whole pass's samples; on bowe2015 1 160 of
//! 1 872, the bank in 0.65× the time), and every noise signal of the statistic is read over
//! the reach too. For the `std`, `rms`, `peak` and
//! `absolute` references the null noise of the difference is white with one σ per signal,
//! and whitening by a constant changes neither the argmax nor any decision (the threshold
//! scales with it), so the statistic is the GLR of `detect::scan`, in m/s² (S = max_k
//! ⟨Δ, u_k⟩/‖u_k‖). For `pointwise` noise it is the same statistic, no longer the GLR (the
//! noise is not white; whitening by |y_h| would divide by its zeros).
//!
//! **The statistic** ([`Engine::scan_null`], [`Engine::scan_indicators`]). Δ = b̄ − t is
//! s + ε(a_h ⊙ n̄_b − a_d ⊙ n_d) (a the noise amplitude of `noise::measurement`, s the
//! clean difference of the case), and the correlation c is linear, so per realisation
//! c(a_h ⊙ n̄_b) and c(n_d) (per-signal references; c(a_d ⊙ n_d) per case for `pointwise`)
//! are computed once and every (case, ε) is the one-sided scan
//! S = max_k [c_k(s) + ε c_k(a_h ⊙ n̄_b) − ε r_d c_k(n_d)] of
//! [`TemplateBank::peak_of_combination`]. A null pair's S(ε) = ε·max_k c_k(a_h ⊙ (n̄ − n))
//! (one maximum serves every ε > 0). The location estimate is the winning template's zone
//! centre, the size estimate the depth loss whose flexibility increase is θ̂ times the
//! template's (θ̂ = S/‖u_k̂‖, the fitted amplitude; [`BankLevels::size`]).
//!
//! A variability study's bank is simulated once at the nominal configuration by the
//! ensemble engine ([`Engine::template_passes`]; `ensemble.rs`, "The scan").
//!
//! Each chunk's scan peaks are stored after its CWT peaks in the same chunk
//! (`Peak { value: S, scale_index: k̂, sample: 0 }`), so the run journal, sharding and
//! merging keep them with no change of format, and the statistics phase reads them back
//! like the CWT's.
//!
//! **The summary** ([`BankSummary`]). Once every chunk is done the statistics read no more
//! of a bank than its templates (zone centre and level, from the study), their norms ‖u_k‖
//! (the size estimate) and, in the plain engine, each case's noise-free statistic. The
//! speed's first indicator chunk of the study's own pass counts (realisations 0 …; in a
//! variability study each configuration's first realisation chunk) stores them after its
//! peaks: T peaks `Peak { value: ‖u_k‖, scale_index: k, sample: 0 }`, then (plain engine)
//! one `Peak { value: S_c, scale_index: c, sample: 1 }` per case. The bank itself is a
//! [`LazyBank`], simulated when the first chunk not in the store needs it: a merge, or a
//! run resumed after its Monte Carlo, finds every chunk and simulates no template pass (the
//! bank was 82 % of a bowe2015 merge's CPU before).

use rayon::prelude::*;

use super::passes::SpeedSetup;
use super::stopwatch::Phase;
use super::tabulate::Cell;
use super::{Engine, RunError};
use crate::detect::indicator::damage_centre_m;
use crate::detect::scan::{Alternative, TemplateBank};
use crate::detect::stats::is_detected;
use crate::model::{Damage, ModelParams, mps_to_kmh};
use crate::noise::NoiseAmplitude;
use crate::solver::{PassRecord, simulate_pass_head};
use crate::study::results::RealisationScan;
use crate::study::{BankLevels, ScanBank, Study};
use crate::wavelet::Peak;

/// The scan's alternative: damage lowers the stiffness, θ ≥ 0 (`detect::scan`).
pub(super) const ALTERNATIVE: Alternative = Alternative::Positive;

/// One template of a bank: its damage zone and level.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Template {
    /// 1-based elements of the zone.
    pub elements: Vec<usize>,
    /// Centre of the zone from the left support, m.
    pub x_m: f64,
    /// Depth loss.
    pub level: f64,
}

/// A speed's bank and the noise-free correlations of its damage cases.
pub(super) struct SpeedBank {
    pub bank: TemplateBank,
    /// Location-major, level-minor.
    pub templates: Vec<Template>,
    /// c(s) of each case of the speed (T values; zeros for the healthy control); empty in a
    /// variability study, where every realisation has its own clean difference.
    pub clean: Vec<Vec<f64>>,
}

impl SpeedBank {
    /// What the statistics read of the bank (module docs, "The summary").
    pub fn summary(&self) -> BankSummary {
        BankSummary {
            templates: self.templates.clone(),
            norms: (0..self.bank.templates())
                .map(|k| self.bank.template_norm(k))
                .collect(),
            noise_free: self
                .clean
                .iter()
                .map(|c| {
                    self.bank
                        .peak_of_combination(Some(c), &[], ALTERNATIVE)
                        .value
                })
                .collect(),
        }
    }
}

/// What the statistics phase reads of a bank once its chunks are done (module docs, "The
/// summary"): the templates, their norms and each case's noise-free statistic. Stored
/// after the peaks of the speed's first indicator chunk, so a merge or a resumed run that
/// finds every chunk done simulates no template pass.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct BankSummary {
    /// Location-major, level-minor.
    pub templates: Vec<Template>,
    /// ‖u_k‖ of each template.
    pub norms: Vec<f64>,
    /// S = max_k c_k(s) of each case's noise-free difference (the plain engine; empty in a
    /// variability study, whose realisations carry their own).
    pub noise_free: Vec<f64>,
}

impl BankSummary {
    /// The peaks it is stored as: one per template norm (`Peak { value: ‖u_k‖,
    /// scale_index: k }`), then one per case (`Peak { value: S, scale_index: c, sample: 1 }`).
    pub fn peaks(&self) -> Vec<Peak> {
        let norms = self.norms.iter().enumerate().map(|(k, &value)| Peak {
            value,
            scale_index: k,
            sample: 0,
        });
        let cases = self.noise_free.iter().enumerate().map(|(c, &value)| Peak {
            value,
            scale_index: c,
            sample: 1,
        });
        norms.chain(cases).collect()
    }

    /// The summary [`Self::peaks`] stored for `templates` and `cases` damage cases.
    pub fn from_peaks(templates: &[Template], cases: usize, peaks: &[Peak]) -> Self {
        let t = templates.len();
        debug_assert_eq!(peaks.len(), t + cases);
        Self {
            templates: templates.to_vec(),
            norms: peaks[..t].iter().map(|p| p.value).collect(),
            noise_free: peaks[t..].iter().map(|p| p.value).collect(),
        }
    }

    /// The number of peaks it is stored as, for `cases` damage cases.
    pub fn stored_len(templates: usize, cases: usize) -> usize {
        templates + cases
    }

    /// S of case `case`'s noise-free difference, max_k c_k(s).
    pub fn noise_free(&self, case: usize) -> f64 {
        self.noise_free[case]
    }

    /// The scan's row of realisation `r` of `cell` (its statistic and winning template as
    /// tallied) against the scan's threshold `threshold`.
    pub fn realisation(&self, cell: &Cell, r: usize, threshold: f64) -> RealisationScan {
        let k = cell.scan_template[r] as usize;
        let value = cell.scan[r];
        RealisationScan {
            di: value,
            detected: is_detected(value, threshold),
            x_hat_m: self.templates[k].x_m,
            size: self.size_estimate(k, value),
        }
    }

    /// The size estimate of a realisation won by template `k` with statistic `s`: the
    /// depth loss whose flexibility increase is θ̂ times template k's, θ̂ = s/‖u_k‖
    /// ([`BankLevels::size`]).
    pub fn size_estimate(&self, k: usize, s: f64) -> f64 {
        BankLevels::size(self.templates[k].level, s / self.norms[k])
    }
}

/// A bank simulated the first time a chunk that is not in the store needs it, and never
/// when every chunk that reads it is stored (a merge, or a run resumed after its Monte
/// Carlo): module docs, "The summary".
#[derive(Default)]
pub(super) struct LazyBank(std::sync::OnceLock<SpeedBank>);

impl LazyBank {
    /// The bank, built by `build` on first use.
    ///
    /// # Errors
    /// What `build` returns.
    pub fn get_or_build(
        &self,
        build: impl FnOnce() -> Result<SpeedBank, RunError>,
    ) -> Result<&SpeedBank, RunError> {
        if let Some(b) = self.0.get() {
            return Ok(b);
        }
        let b = build()?;
        Ok(self.0.get_or_init(|| b))
    }

    /// Template passes simulated for it (0 when it was never needed).
    pub fn simulated(&self) -> usize {
        self.0.get().map_or(0, |b| b.templates.len())
    }
}

/// The scan of one speed in the plain engine: the bank's specification, its templates
/// ([`templates`], formed once per run) and the bank, built when a chunk first needs it
/// ([`LazyBank`]).
#[derive(Clone, Copy)]
pub(super) struct Scan<'a> {
    pub spec: &'a ScanBank,
    pub templates: &'a [Template],
    pub bank: &'a LazyBank,
}

impl<'a> Scan<'a> {
    /// The speed's bank, simulated on first use.
    ///
    /// # Errors
    /// As [`Engine::speed_template_bank`].
    pub fn bank(
        self,
        e: &Engine<'_>,
        setup: &SpeedSetup,
        passes: &[PassRecord],
    ) -> Result<&'a SpeedBank, RunError> {
        self.bank
            .get_or_build(|| e.speed_template_bank(self.spec, setup, passes))
    }
}

/// The bank's damage zones: `bank.locations` zones of `width` elements (the grid's first
/// location's count), first elements spread evenly over 1 … E − width + 1 and rounded to
/// the nearest element, duplicates dropped (validation keeps `locations` ≤ the zones that
/// fit).
pub(super) fn bank_zones(study: &Study, bank: &ScanBank) -> Vec<Vec<usize>> {
    let width = study
        .damage_locations
        .first()
        .map_or(1, |l| l.elements.len().max(1));
    let last_start = study.model.bridge.elements.saturating_sub(width) + 1;
    let mut zones: Vec<Vec<usize>> = Vec::with_capacity(bank.locations);
    for k in 0..bank.locations {
        let start = if bank.locations == 1 {
            last_start.div_ceil(2)
        } else {
            1 + ((k * (last_start - 1)) as f64 / (bank.locations - 1) as f64).round() as usize
        };
        let zone: Vec<usize> = (start..start + width).collect();
        if zones.last() != Some(&zone) {
            zones.push(zone);
        }
    }
    zones
}

/// The templates of a bank, location-major.
pub(super) fn templates(study: &Study, bank: &ScanBank) -> Vec<Template> {
    let element_m = study.model.element_length_m();
    let levels = bank.levels.simulated();
    bank_zones(study, bank)
        .into_iter()
        .flat_map(|zone| {
            let x_m = damage_centre_m(&zone, element_m);
            levels.iter().map(move |&level| Template {
                elements: zone.clone(),
                x_m,
                level,
            })
        })
        .collect()
}

impl Engine<'_> {
    /// One speed's bank: its template passes simulated (in parallel over passes, the
    /// simulation phase) and correlated with the cases' clean differences.
    ///
    /// # Errors
    /// A failed pass, a pass of another length than the healthy one, or a template the
    /// damage leaves unchanged (zero norm).
    pub(super) fn speed_template_bank(
        &self,
        spec: &ScanBank,
        setup: &SpeedSetup,
        passes: &[PassRecord],
    ) -> Result<SpeedBank, RunError> {
        let study = self.study;
        let templates = templates(study, spec);
        let mut model = study.model.clone();
        model.simulation.speed_mps = setup.speed_mps;
        // Only the reach is read: each template pass stops at its end.
        let head = setup.reach.end;
        let sims = self.template_passes(spec, std::slice::from_ref(&model), &templates, head)?;
        self.clock.time(Phase::Statistics, || {
            speed_bank(setup, passes, &sims, &templates)
        })
    }

    /// The template passes of `templates` on each model of `models` (model-major), in
    /// parallel over passes (the simulation phase), each stopped after `head` samples (the
    /// reach's end; [`simulate_pass_head`], bit for bit the whole pass's first samples).
    ///
    /// # Errors
    /// A failed pass.
    pub(super) fn template_passes(
        &self,
        bank: &ScanBank,
        models: &[ModelParams],
        templates: &[Template],
        head: usize,
    ) -> Result<Vec<PassRecord>, RunError> {
        let study = self.study;
        let jobs: Vec<(usize, usize)> = (0..models.len())
            .flat_map(|m| (0..templates.len()).map(move |t| (m, t)))
            .collect();
        self.progress.begin("template bank", jobs.len() as u64);
        let before = self.clock.seconds(Phase::Simulation);
        let sims: Vec<PassRecord> = self.clock.time(Phase::Simulation, || {
            jobs.par_iter()
                .with_max_len(1)
                .map(|&(m, t)| {
                    let tpl = &templates[t];
                    let model = &models[m];
                    let damage = Damage {
                        dead_load_sag: study.dead_load_sag,
                        ..Damage::single(tpl.level, &tpl.elements)
                    };
                    let r = simulate_pass_head(model, &damage, head).map_err(|source| {
                        RunError::Simulation {
                            speed_kmh: mps_to_kmh(model.simulation.speed_mps),
                            level: tpl.level,
                            elements: tpl.elements.clone(),
                            source,
                        }
                    });
                    self.progress.advance(1);
                    r
                })
                .collect::<Result<_, _>>()
        })?;
        // The bank's own seconds (the simulation phase also holds the clean passes').
        self.progress.end(
            "template bank",
            self.clock.seconds(Phase::Simulation) - before,
            &format!(
                "{} templates per speed ({} locations × {})",
                templates.len(),
                bank_zones(study, bank).len(),
                match bank.levels {
                    BankLevels::Linear => "1 level, linear".to_string(),
                    BankLevels::Grid { count, .. } => format!("{count} levels"),
                }
            ),
        );
        Ok(sims)
    }

    /// The unit scan maximum of each null pair, `Peak { value: max_k c_k(a_h ⊙ (n̄ − n)),
    /// scale_index: k̂ }` (S(ε) = ε·value), in pair order.
    pub(super) fn scan_null(
        &self,
        sb: &SpeedBank,
        setup: &SpeedSetup,
        pairs: &[(Vec<f64>, Vec<f64>)],
    ) -> Vec<Peak> {
        self.clock.time(Phase::Statistics, || {
            pairs
                .par_iter()
                .map_init(
                    || (vec![0.0; setup.reach.len()], vec![0.0; sb.bank.templates()]),
                    |(v, c), (nb, nh)| {
                        for (vi, i) in v.iter_mut().zip(setup.reach.clone()) {
                            *vi = setup.amp_h.at(i) * (nb[i] - nh[i]);
                        }
                        sb.bank.correlate(v, c);
                        as_peak(sb.bank.peak_of_combination(Some(c), &[], ALTERNATIVE))
                    },
                )
                .collect()
        })
    }

    /// The scan peaks of each realisation of `noises` ((n̄_b, n_d) unit noises), for every
    /// case and noise level: `[i · C·E + c · E + e]`, like the CWT's.
    pub(super) fn scan_indicators(
        &self,
        sb: &SpeedBank,
        setup: &SpeedSetup,
        noises: &[(Vec<f64>, Vec<f64>)],
    ) -> Vec<Peak> {
        let levels = &self.study.noise_levels;
        let t = sb.bank.templates();
        // Per-signal amplitudes: one correlation of n_d serves every case (weight ε r_d).
        let per_signal: Option<Vec<f64>> = setup
            .cases
            .iter()
            .map(|c| c.amplitude.linear_weight(1.0))
            .collect();
        self.clock.time(Phase::Statistics, || {
            let per_r: Vec<Vec<Peak>> = noises
                .par_iter()
                .map(|(nb, nd)| {
                    let reach = setup.reach.clone();
                    let mut v = vec![0.0; reach.len()];
                    for (vi, i) in v.iter_mut().zip(reach.clone()) {
                        *vi = setup.amp_h.at(i) * nb[i];
                    }
                    let mut ch = vec![0.0; t];
                    sb.bank.correlate(&v, &mut ch);
                    let mut cd = vec![0.0; t];
                    if per_signal.is_some() {
                        sb.bank.correlate(&nd[reach.clone()], &mut cd);
                    }
                    let mut out = Vec::with_capacity(setup.cases.len() * levels.len());
                    for (ci, case) in setup.cases.iter().enumerate() {
                        let weight = match &per_signal {
                            Some(r) => r[ci],
                            None => {
                                amplified(&case.amplitude, nd, reach.clone(), &mut v);
                                sb.bank.correlate(&v, &mut cd);
                                1.0
                            }
                        };
                        for &eps in levels {
                            let terms: &[(f64, &[f64])] = if eps == 0.0 {
                                &[]
                            } else {
                                &[(eps, &ch), (-(eps * weight), &cd)]
                            };
                            out.push(as_peak(sb.bank.peak_of_combination(
                                Some(&sb.clean[ci]),
                                terms,
                                ALTERNATIVE,
                            )));
                        }
                    }
                    out
                })
                .collect();
            per_r.concat()
        })
    }
}

/// a ⊙ n over the samples `over` into `out`.
fn amplified(a: &NoiseAmplitude, n: &[f64], over: std::ops::Range<usize>, out: &mut [f64]) {
    for (o, i) in out.iter_mut().zip(over) {
        *o = a.at(i) * n[i];
    }
}

/// A scan peak as the chunk stores it.
pub(super) fn as_peak(p: crate::detect::scan::ScanPeak) -> Peak {
    Peak {
        value: p.value,
        scale_index: p.template,
        sample: 0,
    }
}

/// The bank of one speed from its simulated template passes.
fn speed_bank(
    setup: &SpeedSetup,
    passes: &[PassRecord],
    sims: &[PassRecord],
    templates: &[Template],
) -> Result<SpeedBank, RunError> {
    let reach = setup.reach.clone();
    let y_h = &passes[setup.healthy].front_bogie_acc_mps2[reach.clone()];
    let mut data = Vec::with_capacity(sims.len() * reach.len());
    for (p, tpl) in sims.iter().zip(templates) {
        // A template pass runs to the reach's end (`Engine::speed_template_bank`).
        if p.len() != reach.end {
            return Err(RunError::LengthMismatch {
                speed_kmh: mps_to_kmh(setup.speed_mps),
                level: tpl.level,
                expected: reach.end,
                got: p.len(),
            });
        }
        let y_t = &p.front_bogie_acc_mps2[reach.clone()];
        data.extend(y_h.iter().zip(y_t).map(|(a, b)| a - b));
    }
    let bank = TemplateBank::try_new(&data, reach.len(), &[1.0]).map_err(|e| RunError::Scan {
        speed_kmh: mps_to_kmh(setup.speed_mps),
        message: e.to_string(),
    })?;
    let mut clean = Vec::with_capacity(setup.cases.len());
    let mut s = vec![0.0; reach.len()];
    for case in &setup.cases {
        let y_d = &passes[case.pass].front_bogie_acc_mps2[reach.clone()];
        for (i, si) in s.iter_mut().enumerate() {
            *si = y_h[i] - y_d[i];
        }
        let mut c = vec![0.0; bank.templates()];
        bank.correlate(&s, &mut c);
        clean.push(c);
    }
    Ok(SpeedBank {
        bank,
        templates: templates.to_vec(),
        clean,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::study::validate::from_toml_str;
    use std::path::Path;

    #[test]
    fn zones_spread_over_the_span_and_levels_up_to_the_largest() {
        let s = from_toml_str(
            "[damage]\nlevels = [0.0, 0.1, 0.2]\nelements = [22, 23]\n[scan]\nlocations = 4\n\
             levels = 3\n",
            Path::new("t.toml"),
        )
        .unwrap();
        let b = s.scan.unwrap();
        // 74 elements, zones of 2: starts 1 … 73, four of them at 1, 25, 49, 73.
        assert_eq!(
            bank_zones(&s, &b),
            vec![vec![1, 2], vec![25, 26], vec![49, 50], vec![73, 74]]
        );
        let l = b.levels.simulated();
        assert_eq!(l.len(), 3);
        assert!((l[0] - 0.2 / 3.0).abs() < 1e-15 && l[2] == 0.2, "{l:?}");
        let t = templates(&s, &b);
        assert_eq!(t.len(), 12);
        // Zone 25-26 is centred 24 elements + one element length from the left support.
        let e = s.model.element_length_m();
        assert!((t[3].x_m - 25.0 * e).abs() < 1e-12 && t[3].level == l[0]);
    }

    #[test]
    fn the_default_bank_is_one_reference_template_per_zone() {
        let s = from_toml_str("", Path::new("t.toml")).unwrap();
        let b = s.scan.unwrap();
        let t = templates(&s, &b);
        assert_eq!(t.len(), 30);
        assert!(t.iter().all(|t| t.level == BankLevels::LINEAR_REFERENCE));
        assert_eq!(t[0].elements, vec![1, 2]);
        assert_eq!(t[29].elements, vec![73, 74]);
    }

    #[test]
    fn the_size_estimate_is_the_level_of_the_fitted_flexibility_increase() {
        // φ(α) = (1 − α)⁻³ − 1, written out: the level whose φ is θ·φ(level).
        let phi = |a: f64| 1.0 / ((1.0 - a) * (1.0 - a) * (1.0 - a)) - 1.0;
        for level in [0.01, 0.1, 0.3] {
            assert!((BankLevels::size(level, 1.0) - level).abs() < 1e-15);
            for target in [0.005, 0.05, 0.2, 0.3, 0.6] {
                let theta = phi(target) / phi(level);
                let a = BankLevels::size(level, theta);
                assert!((a - target).abs() < 1e-13, "{level} {target}: {a}");
            }
        }
        // Below zero: linear, with the slope at zero (dα/dφ = 1/3), continuous.
        let p = phi(0.01);
        assert_eq!(BankLevels::size(0.01, 0.0), 0.0);
        assert!((BankLevels::size(0.01, -2.0) + 2.0 * p / 3.0).abs() < 1e-16);
        let h = 1e-7;
        let right = BankLevels::size(0.01, h) / h;
        assert!((right - p / 3.0).abs() < 1e-9 * p, "{right}");
        assert!(BankLevels::size(0.01, -1e6).is_finite());
    }
}
