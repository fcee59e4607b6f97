//! Phases 3–5: noise, the null distribution and its thresholds, and the indicators of every
//! realisation, chunk by chunk ([`super::chunks`]).
//!
//! 3. **Noise** (`noise::measurement`). y + ε·a·n with a the [`NoiseAmplitude`] of the clean
//!    signal under the study's `noise_reference` and n unit Gaussian noise from a
//!    counter-based stream keyed by (seed, purpose, realisation, slot) — never by damage,
//!    noise level, location or speed, so realisation r uses the same noise everywhere in the
//!    grid (common random numbers; a slower speed's longer record extends the same stream, so
//!    the speeds' estimates are paired, not independent): [`Purpose::BaselineNoise`] slots 0..K for the K baseline passes (the baseline
//!    is their mean, [`mean_unit_noise`](crate::noise::mean_unit_noise)),
//!    [`Purpose::DamagedNoise`] slot 0 for the tested pass, [`Purpose::NullBaselineNoise`]
//!    slots 0..K and [`Purpose::NullHealthyNoise`] slot 0 for the null pairs (realisation =
//!    null pair index). Each unit noise is drawn only over the reach of the window (the
//!    samples any statistic reads; [`crate::noise::fill_unit_noise_over`]): the same values
//!    there as the whole signal's stream, 0 outside.
//! 4. **Null and threshold** ([`Engine::thresholds`]). DI_null = max |W(baseline) −
//!    W(healthy')| of a fresh noisy baseline and an independent noisy healthy pass,
//!    `null_pairs` times. By linearity DI_null(ε) = ε·r_h·max |W(m)|, m = n̄_null − n_null,
//!    so one set of null maxima (the backend's fused `peaks`) serves every ε. τ(ε) = the
//!    (1 − α) conformal quantile of the null DIs ([`threshold`]); with ε = 0 every null DI is
//!    0 and τ = 0.
//! 5. **Indicators** ([`Engine::indicators`]). Common random numbers (the default):
//!    W(baseline − damaged) = R_d + ε·[r_h·W(n̄_b) − r_d·W(n_d)]; per realisation the two unit
//!    noise signals are transformed once (window maps A, B), and for every damage case and
//!    noise level DI = max |R_d + ε r_h A − ε r_d B| with its argmax (t*, s*): one call of
//!    the backend's fused combination reduction per chunk ([`crate::wavelet::combine`]; the
//!    table of R_d and weights built once per speed, [`Engine::crn_table`]), so the maps
//!    never leave the backend. The direct path ([`Method::Direct`](crate::study::Method),
//!    and always for `pointwise` noise) forms every noisy baseline and damaged signal in f64
//!    and transforms their difference; both give the same DIs to rounding.
//!
//! Within a chunk rayon maps realisations in parallel and results are collected in index
//! order, so nothing depends on the thread count, the chunk size or the backend's batching.
//!
//! **Batches.** A chunk (64 realisations) is the unit of the journal and of sharding, but a
//! GPU wants far more realisations per call ([`CwtBackend::preferred_batch`](crate::wavelet::CwtBackend::preferred_batch):
//! 3 072, three submissions of 1 024 in flight). So the chunks of a speed are taken in groups of ⌈preferred / chunk⌉, fewer where
//! the group's unit noise would pass 256 MiB ([`Engine::chunks_per_call`]); of each group, the chunks this run
//! computes and the store lacks are computed together — their noise drawn, one call of the
//! backend's fused reduction for all of them, the scan's statistics — and then each is
//! saved and tallied as a chunk of its own ([`Engine::batched`]). Every backend's peaks
//! are batch-independent, so a chunk's peaks are the same bits computed alone or in a
//! batch, resumed or not (tested). The CPU asks for 1: one chunk per call, as before.
//!
//! **Beside the device.** Where the backend's calls run on another device while the host
//! waits ([`CwtBackend::offloads`](crate::wavelet::CwtBackend::offloads): the GPU), the
//! host works while the device does: the scan's statistics of a batch (CPU work on the same
//! noise) run at the same time as the backend's call for it (`rayon::join`), and so does
//! the drawing of the next batch's unit noise ([`Engine::batched`]; two batches' noise are
//! then held at once); on the CPU backend one after the other. Neither reads the other's results, so the peaks are the same bits; time the
//! two spent at once counts once, to the backend call's phase (`Engine::beside`).

use std::ops::Range;

use rayon::prelude::*;

use super::bank::{BankSummary, Scan, SpeedBank};
use super::chunks::{Batched, ChunkKey, Drawn, Pairs, chunk_ranges};
use super::passes::{Case, SpeedSetup};
use super::stopwatch::Phase;
use super::tabulate::Cell;
use super::{Engine, RunError};
use crate::detect::stats::threshold;
use crate::noise::NoiseAmplitude;
use crate::noise::stream::{Purpose, fill_unit_noise_over, mean_unit_noise_over};
use crate::solver::PassRecord;
use crate::study::PassPoint;
use crate::wavelet::{Combinations, Peak};

/// A placeholder peak for output buffers.
const PEAK0: Peak = Peak {
    value: 0.0,
    scale_index: 0,
    sample: 0,
};

/// The purposes of a null pair's two unit noises: (n̄_null, n_null).
const NULL_NOISE: (Purpose, Purpose) = (Purpose::NullBaselineNoise, Purpose::NullHealthyNoise);
/// The purposes of a realisation's two unit noises: n̄_b (the baseline mean) and n_d (the
/// tested pass, or the mean of the tested passes).
const TEST_NOISE: (Purpose, Purpose) = (Purpose::BaselineNoise, Purpose::DamagedNoise);

/// Why a common-random-numbers weight exists: validation sends pointwise noise, which has
/// none, to the direct path.
const CRN_NEEDS_PER_SIGNAL: &str = "common random numbers need a per-signal noise amplitude";

/// The noisy baseline minus the noisy damaged signal of `case`, sample by sample, at noise
/// level `eps`: (y_h + ε·a_h·n̄_b) − (y_d + ε·a_d·n_d), formed literally in f64.
pub(super) fn noisy_difference<'a>(
    setup: &'a SpeedSetup,
    passes: &'a [PassRecord],
    case: &'a Case,
    eps: f64,
    (nb, nd): (&'a [f64], &'a [f64]),
) -> impl Iterator<Item = f64> + 'a {
    let y_h = &passes[setup.healthy].front_bogie_acc_mps2;
    let y_d = &passes[case.pass].front_bogie_acc_mps2;
    (0..setup.n).map(move |i| {
        setup.amp_h.noisy_sample(y_h, eps, nb, i) - case.amplitude.noisy_sample(y_d, eps, nd, i)
    })
}

/// The null distribution of one speed: τ(ε) and the null DIs per noise level, and the
/// scan's when there is a bank.
pub(super) struct NullOutcome {
    pub tau: Vec<f64>,
    pub null_di: Vec<Vec<f64>>,
    pub scan: Option<ScanNull>,
}

/// The scan's null statistics S_null(ε) per noise level and its thresholds.
#[derive(Clone)]
pub(super) struct ScanNull {
    pub tau: Vec<f64>,
    pub null: Vec<Vec<f64>>,
}

impl Engine<'_> {
    /// Phase 4: the null DIs of `null_pairs` healthy pairs and τ(ε) per noise level, and
    /// with a template bank the scan's (`bank`), from the same pairs; at `point` of the
    /// pass-count sweep (`pass_sweep`; `None`: the study's own K baseline passes and one
    /// tested pass).
    pub(super) fn thresholds(
        &mut self,
        setup: &SpeedSetup,
        passes: &[PassRecord],
        scan: Option<Scan<'_>>,
        point: Option<PassPoint>,
    ) -> Result<NullOutcome, RunError> {
        let study = self.study;
        let levels = &study.noise_levels;
        let mut null_di: Vec<Vec<f64>> = vec![Vec::with_capacity(study.null_pairs); levels.len()];
        let mut null_scan: Vec<Vec<f64>> =
            vec![Vec::new(); if scan.is_some() { levels.len() } else { 0 }];
        let ranges: Vec<Range<usize>> = chunk_ranges(study.null_pairs, self.chunk).collect();
        let groups: Vec<&[Range<usize>]> = ranges.chunks(self.chunks_per_call(setup.n)).collect();
        let mut drawn = None;
        for g in 0..groups.len() {
            let batch = self.speed_batch(
                setup,
                (&groups, g),
                true,
                point,
                &mut drawn,
                |e, todo, pairs| {
                    let bank = scan.map(|s| s.bank(e, setup, passes)).transpose()?;
                    e.null_chunks(setup, passes, bank, todo, &pairs)
                },
            )?;
            for (rs, (key, pre)) in groups[g].iter().zip(batch) {
                // Direct: the peaks of every noise level, level-major; CRN: one per pair; then
                // with a bank one unit scan maximum per pair.
                let cwt = rs.len() * if self.direct { levels.len() } else { 1 };
                let expected = cwt + if scan.is_some() { rs.len() } else { 0 };
                let peaks = self.stored_or(&key, expected, |e| match pre {
                    Some(p) => Ok(p),
                    None => {
                        let bank = scan.map(|s| s.bank(e, setup, passes)).transpose()?;
                        let one = std::slice::from_ref(rs);
                        let pairs = e.noise_pairs(setup, one, NULL_NOISE, point);
                        Ok(e.null_chunks(setup, passes, bank, one, &pairs)?.remove(0))
                    }
                })?;
                let (peaks, scan) = peaks.split_at(cwt);
                if self.direct {
                    for (e, per_level) in peaks.chunks(rs.len()).enumerate() {
                        null_di[e].extend(per_level.iter().map(|p| p.value));
                    }
                } else {
                    // DI_null(ε) = ε·r_h·max|W(m)|.
                    for (e, &eps) in levels.iter().enumerate() {
                        let w = setup.amp_h.linear_weight(eps).expect(CRN_NEEDS_PER_SIGNAL);
                        null_di[e].extend(peaks.iter().map(|p| w * p.value));
                    }
                }
                // S_null(ε) = ε·max_k c_k(a_h ⊙ m).
                for (e, &eps) in null_scan.iter_mut().zip(levels) {
                    e.extend(scan.iter().map(|p| eps * p.value));
                }
                self.progress.advance(rs.len() as u64);
            }
        }
        Ok(self.clock.time(Phase::Statistics, || {
            let tau_of = |d: &Vec<Vec<f64>>| -> Vec<f64> {
                d.iter()
                    .map(|d| threshold(d, study.false_alarm_rate))
                    .collect()
            };
            NullOutcome {
                tau: tau_of(&null_di),
                scan: scan.map(|_| ScanNull {
                    tau: tau_of(&null_scan),
                    null: null_scan.clone(),
                }),
                null_di,
            }
        }))
    }

    /// The null peaks of each chunk of pairs `ranges`, formed in one backend call
    /// ("Batches"): per chunk, direct, every noise level's (level-major); CRN, those of
    /// m = n̄_null − n_null, one per pair; then the scan's, one per pair.
    fn null_chunks(
        &self,
        setup: &SpeedSetup,
        passes: &[PassRecord],
        bank: Option<&SpeedBank>,
        ranges: &[Range<usize>],
        pairs: &Pairs,
    ) -> Result<Vec<Vec<Peak>>, RunError> {
        // The scan's statistics on the host beside the backend's call ("Beside the device").
        let (cwt, scan) = self.beside(
            || self.null_cwt_peaks(setup, passes, pairs),
            Phase::Statistics,
            || bank.map(|b| self.scan_null(b, setup, pairs)),
        );
        let cwt = cwt?;
        // Direct: cwt is level-major over all pairs; each chunk takes its pairs per level.
        let (total, levels) = (pairs.len(), cwt.len() / pairs.len().max(1));
        let mut at = 0;
        Ok(ranges
            .iter()
            .map(|rs| {
                let mut p: Vec<Peak> = (0..levels)
                    .flat_map(|e| {
                        cwt[e * total + at..e * total + at + rs.len()]
                            .iter()
                            .copied()
                    })
                    .collect();
                if let Some(s) = &scan {
                    p.extend_from_slice(&s[at..at + rs.len()]);
                }
                at += rs.len();
                p
            })
            .collect())
    }

    /// The CWT part of [`Self::null_chunk`].
    fn null_cwt_peaks(
        &self,
        setup: &SpeedSetup,
        passes: &[PassRecord],
        pairs: &[(Vec<f64>, Vec<f64>)],
    ) -> Result<Vec<Peak>, RunError> {
        let (study, n) = (self.study, setup.n);
        self.clock.time(Phase::Cwt, || {
            let mut out = vec![PEAK0; pairs.len()];
            if !self.direct {
                let sig: Vec<f64> = pairs
                    .iter()
                    .flat_map(|(nb, nh)| nb.iter().zip(nh).map(|(a, b)| a - b))
                    .collect();
                self.peak_per_signal(setup, &sig, &mut out)?;
                return Ok(out);
            }
            let (y_h, amp) = (&passes[setup.healthy].front_bogie_acc_mps2, &setup.amp_h);
            let mut all = Vec::with_capacity(pairs.len() * study.noise_levels.len());
            for &eps in &study.noise_levels {
                // (y_h + ε a n̄_null) − (y_h + ε a n_null), formed literally in f64.
                let sig: Vec<f64> = pairs
                    .iter()
                    .flat_map(|(nb, nh)| {
                        (0..n).map(move |i| {
                            amp.noisy_sample(y_h, eps, nb, i) - amp.noisy_sample(y_h, eps, nh, i)
                        })
                    })
                    .collect();
                self.peak_per_signal(setup, &sig, &mut out)?;
                all.extend_from_slice(&out);
            }
            Ok(all)
        })
    }

    /// Phase 5: the DIs of every realisation, case and noise level of one speed, chunk by
    /// chunk, tallied into one [`Cell`] per (case, noise level), `[case · E + e]`; at `point`
    /// of the pass-count sweep as [`Self::thresholds`]. With the scan, also the bank's
    /// summary, which the first chunk stores after its peaks (`bank.rs`, "The summary").
    pub(super) fn indicators(
        &mut self,
        setup: &SpeedSetup,
        passes: &[PassRecord],
        scan: Option<Scan<'_>>,
        point: Option<PassPoint>,
    ) -> Result<(Vec<Cell>, Option<BankSummary>), RunError> {
        let study = self.study;
        let n_eps = study.noise_levels.len();
        let x = &passes[setup.healthy].front_bogie_x_m;
        let mut cells: Vec<Cell> = setup
            .cases
            .iter()
            .flat_map(|case| (0..n_eps).map(move |_| Cell::new(case, study)))
            .collect();
        let per_realisation = setup.cases.len() * n_eps;
        let crn = if self.direct {
            None
        } else {
            Some(self.crn_table(setup)?)
        };
        let mut bank_summary = None;
        let ranges: Vec<Range<usize>> = chunk_ranges(study.realisations, self.chunk).collect();
        let groups: Vec<&[Range<usize>]> = ranges.chunks(self.chunks_per_call(setup.n)).collect();
        let mut drawn = None;
        for g in 0..groups.len() {
            let batch = self.speed_batch(
                setup,
                (&groups, g),
                false,
                point,
                &mut drawn,
                |e, todo, pairs| {
                    let bank = scan.map(|s| s.bank(e, setup, passes)).transpose()?;
                    e.indicator_chunks(setup, passes, (crn.as_ref(), bank), todo, &pairs)
                },
            )?;
            for (rs, (key, pre)) in groups[g].iter().zip(batch) {
                // peaks[i · C·E + c · E + e] for realisation rs.start + i; then the scan's, in
                // the same order.
                let cwt = rs.len() * per_realisation;
                // The study's own first chunk carries the bank's summary.
                let summary = scan
                    .filter(|_| rs.start == 0 && point.is_none())
                    .map_or(0, |s| {
                        BankSummary::stored_len(s.templates.len(), setup.cases.len())
                    });
                let expected = cwt + if scan.is_some() { cwt } else { 0 } + summary;
                let peaks = self.stored_or(&key, expected, |e| {
                    let bank = scan.map(|s| s.bank(e, setup, passes)).transpose()?;
                    let mut p = match pre {
                        Some(p) => p,
                        None => {
                            let one = std::slice::from_ref(rs);
                            let pairs = e.noise_pairs(setup, one, TEST_NOISE, point);
                            e.indicator_chunks(setup, passes, (crn.as_ref(), bank), one, &pairs)?
                                .remove(0)
                        }
                    };
                    if summary > 0
                        && let Some(b) = bank
                    {
                        p.extend(b.summary().peaks());
                    }
                    Ok(p)
                })?;
                let (peaks, stored) = peaks.split_at(expected - summary);
                if summary > 0
                    && let Some(s) = scan
                {
                    bank_summary = Some(BankSummary::from_peaks(
                        s.templates,
                        setup.cases.len(),
                        stored,
                    ));
                }
                let (peaks, scan) = peaks.split_at(cwt);
                self.clock.time(Phase::Statistics, || {
                    for per_r in peaks.chunks(per_realisation) {
                        for (cell, &p) in cells.iter_mut().zip(per_r) {
                            cell.add(p, x, study.outputs.realisations);
                        }
                    }
                    for per_r in scan.chunks(per_realisation) {
                        for (cell, &p) in cells.iter_mut().zip(per_r) {
                            cell.add_scan(p);
                        }
                    }
                });
                self.progress.advance(rs.len() as u64);
            }
        }
        Ok((cells, bank_summary))
    }

    /// The indicator peaks of each chunk of realisations `ranges`, formed in one backend
    /// call ("Batches"): per chunk `[i · C·E + c · E + e]` for its realisation i, case c,
    /// noise level e; then the scan's in the same order.
    fn indicator_chunks(
        &self,
        setup: &SpeedSetup,
        passes: &[PassRecord],
        (crn, bank): (Option<&Combinations>, Option<&SpeedBank>),
        ranges: &[Range<usize>],
        noises: &Pairs,
    ) -> Result<Vec<Vec<Peak>>, RunError> {
        let (per_r, scan) = self.beside(
            || match crn {
                None => self.direct_peaks(setup, passes, noises),
                Some(table) => self.crn_peaks(setup, table, noises),
            },
            Phase::Statistics,
            || bank.map(|b| self.scan_indicators(b, setup, noises)),
        );
        let per_r = per_r?;
        let per_realisation = setup.cases.len() * self.study.noise_levels.len();
        let mut at = 0;
        Ok(ranges
            .iter()
            .map(|rs| {
                let mut p = per_r[at..at + rs.len()].concat();
                if let Some(s) = &scan {
                    p.extend_from_slice(
                        &s[at * per_realisation..(at + rs.len()) * per_realisation],
                    );
                }
                at += rs.len();
                p
            })
            .collect())
    }

    /// The table of the common-random-numbers reduction of one speed ([`crate::wavelet::
    /// combine`]): the clean difference maps R_d as references, and one row (R_d; ε r_h,
    /// −ε r_d) per damage case and noise level ε ≠ 0, case-major (ε = 0 is the noise-free
    /// peak itself). Built once per speed and kept resident by the backend.
    pub(super) fn crn_table(&self, setup: &SpeedSetup) -> Result<Combinations, RunError> {
        let study = self.study;
        let sw = study.scales.len() * setup.window.len();
        let mut references = Vec::with_capacity(setup.cases.len().saturating_sub(1) * sw);
        let mut rows = Vec::new();
        for case in &setup.cases {
            let reference = (!case.map.is_empty()).then(|| {
                references.extend_from_slice(&case.map);
                references.len() / sw - 1
            });
            let w = |a: &NoiseAmplitude, eps| a.linear_weight(eps).expect(CRN_NEEDS_PER_SIGNAL);
            for &eps in study.noise_levels.iter().filter(|&&e| e != 0.0) {
                rows.push((
                    reference,
                    vec![w(&setup.amp_h, eps), -w(&case.amplitude, eps)],
                ));
            }
        }
        if rows.is_empty() {
            // Only ε = 0: nothing to reduce, but a table needs a row.
            rows.push((None, vec![0.0, 0.0]));
        }
        Ok(Combinations::try_new(2, sw, references.into(), &rows)?)
    }

    /// Common random numbers: DI = max |R_d + ε r_h W(n̄_b) − ε r_d W(n_d)| for every case and
    /// noise level, by the backend's fused combination reduction (`table` from
    /// [`Self::crn_table`]): the noise maps never leave it.
    fn crn_peaks(
        &self,
        setup: &SpeedSetup,
        table: &Combinations,
        noises: &[(Vec<f64>, Vec<f64>)],
    ) -> Result<Vec<Vec<Peak>>, RunError> {
        let study = self.study;
        let mut sig = Vec::with_capacity(2 * noises.len() * setup.n);
        for (nb, nd) in noises {
            sig.extend_from_slice(nb);
            sig.extend_from_slice(nd);
        }
        let k = table.rows();
        let mut peaks = vec![PEAK0; noises.len() * k];
        self.clock.time(Phase::Statistics, || {
            self.backend.combination_peaks(
                &setup.plan,
                &sig,
                setup.window.clone(),
                table,
                &mut peaks,
            )
        })?;
        Ok(peaks
            .chunks_exact(k)
            .map(|per_r| {
                let mut rows = per_r.iter();
                let mut v = Vec::with_capacity(setup.cases.len() * study.noise_levels.len());
                for case in &setup.cases {
                    for &eps in &study.noise_levels {
                        v.push(if eps == 0.0 {
                            case.peak
                        } else {
                            *rows.next().expect("a row per case and noise level ε ≠ 0")
                        });
                    }
                }
                v
            })
            .collect())
    }

    /// The direct path: form baseline − damaged for every case and noise level in f64 and
    /// take the peak of its transform (the backend's fused reduction).
    fn direct_peaks(
        &self,
        setup: &SpeedSetup,
        passes: &[PassRecord],
        noises: &[(Vec<f64>, Vec<f64>)],
    ) -> Result<Vec<Vec<Peak>>, RunError> {
        let study = self.study;
        let signals = setup.cases.len() * study.noise_levels.len();
        let mut all = Vec::with_capacity(noises.len());
        for (nb, nd) in noises {
            let sig = self.clock.time(Phase::Noise, || {
                let mut sig = Vec::with_capacity(signals * setup.n);
                for case in &setup.cases {
                    for &eps in &study.noise_levels {
                        sig.extend(noisy_difference(setup, passes, case, eps, (nb, nd)));
                    }
                }
                sig
            });
            let mut out = vec![PEAK0; signals];
            self.clock
                .time(Phase::Cwt, || self.peak_per_signal(setup, &sig, &mut out))?;
            all.push(out);
        }
        Ok(all)
    }

    /// [`Self::batched`] for chunk group `g` of `groups` of one speed: the null pairs'
    /// (`null`) or the realisations', at `point` of the pass-count sweep. Their chunk keys
    /// and noise purposes follow from `null`; the next group's noise may be drawn beside
    /// this group's call.
    fn speed_batch(
        &self,
        setup: &SpeedSetup,
        (groups, g): (&[&[Range<usize>]], usize),
        null: bool,
        point: Option<PassPoint>,
        drawn: &mut Drawn,
        compute: impl FnOnce(&Self, &[Range<usize>], Pairs) -> Result<Vec<Vec<Peak>>, RunError> + Send,
    ) -> Result<Vec<Batched>, RunError> {
        let key_of =
            |rs: &Range<usize>| ChunkKey::new(setup.speed_index, null, rs).at_passes(point);
        let purposes = if null { NULL_NOISE } else { TEST_NOISE };
        let noise = |rs: &[Range<usize>]| self.noise_pairs(setup, rs, purposes, point);
        let next = groups.get(g + 1).copied();
        self.batched((groups[g], next), key_of, noise, drawn, compute)
    }

    /// (mean of K_b unit noises of `baseline`, mean of K_t unit noises of `other`) for each
    /// realisation of the chunks `ranges` (one batch, "Batches"), slots 0..K of each purpose:
    /// K_b = the study's baseline passes and K_t = 1 (slot 0 itself), or those of `point` of
    /// the pass-count sweep (nested: its first slots are the study's own). Drawn only over
    /// the setup's reach (`fill_unit_noise_over`: the same values there, 0 outside), the
    /// samples the window's coefficients, the bounds and the scan read: on bowe2015 1 160 of
    /// 1 872, 0.62× the Box–Muller work. In parallel over all the batch's realisations, in
    /// index order.
    fn noise_pairs(
        &self,
        setup: &SpeedSetup,
        ranges: &[Range<usize>],
        (baseline, other): (Purpose, Purpose),
        point: Option<PassPoint>,
    ) -> Vec<(Vec<f64>, Vec<f64>)> {
        let (kb, kt) = point.map_or((self.study.baseline_passes, 1), |p| (p.baseline, p.tested));
        let (seed, n, reach) = (self.study.seed, setup.n, setup.reach.clone());
        let realisations: Vec<usize> = ranges.iter().flat_map(Range::clone).collect();
        self.clock.time(Phase::Noise, || {
            realisations
                .into_par_iter()
                .map(|r| {
                    let r = r as u64;
                    (
                        mean_unit_noise_over(seed, baseline, r, kb as u64, n, reach.clone()),
                        if kt == 1 {
                            let mut v = vec![0.0; n];
                            fill_unit_noise_over(seed, other, r, 0, &mut v, reach.clone());
                            v
                        } else {
                            mean_unit_noise_over(seed, other, r, kt as u64, n, reach.clone())
                        },
                    )
                })
                .collect()
        })
    }

    /// The peak of |W(signal)| over the window for each signal of `sig` (the fused
    /// reduction with one weight and no reference).
    fn peak_per_signal(
        &self,
        setup: &SpeedSetup,
        sig: &[f64],
        out: &mut [Peak],
    ) -> Result<(), RunError> {
        self.backend
            .peaks(&setup.plan, sig, setup.window.clone(), None, &[1.0], out)?;
        Ok(())
    }
}
