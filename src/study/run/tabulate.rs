//! Phase 6: the statistics, tabulated. Each (case, noise level) of a speed is a [`Cell`]
//! that tallies its realisations' DIs, argmax and localisation as they arrive (in realisation
//! order); [`scenario_rows`] turns the cells into one [`ScenarioRow`] per grid scenario (and
//! [`RealisationRow`]s when asked for) and [`summarise`] the rows into d90 and d90/95.
//!
//! Detected ⇔ DI > τ(ε). POD = detections / realisations with a 95 % Clopper–Pearson
//! interval ([`Pod::of_indicators`]); DI mean, std, quantiles ([`summarize`]); the location
//! estimate x̂ = front bogie position at t*, a hit when |x̂ − x_c| ≤ tolerance (x_c the damage
//! centre), hit rate and mean |x̂ − x_c| over all realisations ([`Localisation`]; NaN for the
//! level-0 control, which has no damage to locate; its POD is the realised false-alarm rate).
//! Per (noise level, speed, location): d90 and d90/95 over the damaged levels
//! ([`crossing_on_damage_grid`]: interpolated between two damaged levels, or censored below
//! or above the grid; never bracketed by the healthy control).

use rayon::prelude::*;

use super::bank::BankSummary;
use super::bounds::scenario_bounds;
use super::handbook;
use super::monte_carlo::ScanNull;
use super::passes::{Case, SpeedSetup};
use crate::detect::GridCrossing;
use crate::detect::bound::{auc_known_draws, pod_known_draws, pod_matched_filter, q_function};
use crate::detect::indicator::{Localisation, damage_centre_m, is_hit, locate};
use crate::detect::roc::{Roc, roc};
use crate::detect::stats::{
    POD_TARGET, Pod, crossing_on_damage_grid, is_detected, quantile_linear_sorted, summarize,
};
use crate::solver::PassRecord;
use crate::study::Study;
use crate::study::grid::Scenario;
use crate::study::results::{
    PodModelRow, RealisationRow, RocRow, ScanStats, ScenarioBounds, ScenarioRow, SummaryRow,
};
use crate::wavelet::Peak;

/// The tally of one (case, noise level) of one speed, in realisation order.
#[derive(Clone)]
pub(super) struct Cell {
    /// DI per realisation.
    pub di: Vec<f64>,
    /// The scan statistic S and its winning template per realisation (empty without a
    /// scan).
    pub scan: Vec<f64>,
    pub scan_template: Vec<u32>,
    /// (scale index, sample) per realisation, kept only for `realisations.parquet`.
    pub argmax: Vec<(u32, u32)>,
    /// `None` for the healthy control (nothing to locate).
    pub localisation: Option<Localisation>,
}

impl Cell {
    /// An empty tally for `case`.
    pub fn new(case: &Case, study: &Study) -> Self {
        Self {
            di: Vec::new(),
            scan: Vec::new(),
            scan_template: Vec::new(),
            argmax: Vec::new(),
            localisation: case
                .damage
                .map(|_| Localisation::new(case.x_c, study.localisation_tolerance_m)),
        }
    }

    /// An empty tally for a case with its damage centre `x_c` (`None`: the healthy control).
    pub fn located(x_c: Option<f64>, tolerance_m: f64) -> Self {
        Self {
            di: Vec::new(),
            scan: Vec::new(),
            scan_template: Vec::new(),
            argmax: Vec::new(),
            localisation: x_c.map(|x| Localisation::new(x, tolerance_m)),
        }
    }

    /// Adds one realisation's peak; `bogie_x_m` is the front bogie track of the pass.
    pub fn add(&mut self, p: Peak, bogie_x_m: &[f64], keep_argmax: bool) {
        self.di.push(p.value);
        if keep_argmax {
            self.argmax.push((p.scale_index as u32, p.sample as u32));
        }
        if let Some(l) = &mut self.localisation {
            l.add(locate(bogie_x_m, p.sample));
        }
    }
}

impl Cell {
    /// Adds one realisation's scan peak (`bank`: value S, template k̂).
    pub fn add_scan(&mut self, p: Peak) {
        self.scan.push(p.value);
        self.scan_template.push(p.scale_index as u32);
    }
}

/// Thresholds τ(ε), the null DIs per noise level, the scan's null, and cells
/// `[case · E + e]` of one speed.
pub(super) struct SpeedOutcome {
    pub tau: Vec<f64>,
    pub null_di: Vec<Vec<f64>>,
    pub scan: Option<ScanNull>,
    /// The scan's bank, as the statistics read it.
    pub bank: Option<BankSummary>,
    pub cells: Vec<Cell>,
}

/// What the statistics phase adds beside the rows: the ROC curves and the POD models.
#[derive(Default)]
pub(super) struct Curves {
    pub roc: Vec<RocRow>,
    pub pod_models: Vec<PodModelRow>,
}

/// The noise-free healthy-vs-damaged peak of a scenario: its DI, and the bogie position and
/// scale of its argmax (NaN for the healthy control, which has no damage to locate).
pub(super) struct NoiseFree {
    pub di: f64,
    pub x_m: f64,
    pub scale: f64,
}

/// The row of scenario `sc` at `speed_mps` (configuration 0): its grid keys, the POD of
/// `cell`'s indicators against `tau` with its interval, their summary, the noise-free peak
/// and the localisation. Both engines (`scenario_rows`, `ensemble`) build their rows here.
pub(super) fn scenario_row(
    study: &Study,
    sc: &Scenario,
    speed_mps: f64,
    cell: &Cell,
    tau: f64,
    noise_free: NoiseFree,
) -> ScenarioRow {
    let p = Pod::of_indicators(&cell.di, tau);
    let sm = summarize(&cell.di);
    let elements = study.damage_locations[sc.location_index].elements.clone();
    ScenarioRow {
        scenario: sc.index,
        configuration: 0,
        speed_index: sc.speed_index,
        speed_mps,
        location_index: sc.location_index,
        damage_x_m: damage_centre_m(&elements, study.model.element_length_m()),
        damage_elements: elements,
        damage_level: sc.damage_level,
        noise_index: sc.noise_index,
        noise_level: sc.noise_level,
        realisations: cell.di.len(),
        threshold: tau,
        detections: p.detections as usize,
        pod: p.pod,
        pod_ci_low: p.ci_low,
        pod_ci_high: p.ci_high,
        di_mean: sm.mean,
        di_std: sm.std,
        di_p05: sm.p05,
        di_p50: sm.p50,
        di_p95: sm.p95,
        di_min: sm.min,
        di_max: sm.max,
        di_noise_free: noise_free.di,
        noise_free_x_m: noise_free.x_m,
        noise_free_scale: noise_free.scale,
        loc_hit_rate: cell.localisation.map_or(f64::NAN, |l| l.hit_rate()),
        loc_error_mean_m: cell.localisation.map_or(f64::NAN, |l| l.mean_error_m()),
        bounds: None,
    }
}

/// A row per scenario with its bounds and scan (and per realisation when asked for), and
/// the ROC curves and POD models of the plain engine.
pub(super) fn scenario_rows(
    study: &Study,
    scenarios: &[Scenario],
    setups: &[SpeedSetup],
    passes: &[PassRecord],
    outcomes: &[SpeedOutcome],
) -> (Vec<ScenarioRow>, Vec<RealisationRow>, Curves) {
    let n_eps = study.noise_levels.len();
    let tol = study.localisation_tolerance_m;
    // The bounds of every scenario, in parallel (each a pure function of the clean passes).
    let all_bounds: Vec<(f64, f64, Option<f64>)> = scenarios
        .par_iter()
        .map(|sc| {
            let setup = &setups[sc.speed_index];
            let case = &setup.cases[setup.case_of[sc.location_index][sc.damage_index]];
            scenario_bounds(
                setup,
                passes,
                case,
                sc.noise_level,
                study.false_alarm_rate,
                study.baseline_passes,
            )
        })
        .collect();
    // Every scenario's row, ROC curves, POD-model sample and realisation rows, in parallel
    // and gathered in scenario order (each a pure function of its cell).
    let per_scenario: Vec<_> = scenarios
        .par_iter()
        .zip(&all_bounds)
        .enumerate()
        .map(|(index, (sc, &(deflection, pod_mf, pod_np)))| {
            let mut roc_out = Vec::new();
            let mut realisations = Vec::new();
            let setup = &setups[sc.speed_index];
            let c = setup.case_of[sc.location_index][sc.damage_index];
            let case = &setup.cases[c];
            let outcome = &outcomes[sc.speed_index];
            let cell = &outcome.cells[c * n_eps + sc.noise_index];
            let tau = outcome.tau[sc.noise_index];
            let located = cell.localisation.is_some();
            let x = &passes[setup.healthy].front_bogie_x_m;
            let if_located = |v: f64| if located { v } else { f64::NAN };
            let mut row = scenario_row(
                study,
                sc,
                sc.speed_mps,
                cell,
                tau,
                NoiseFree {
                    di: case.peak.value,
                    x_m: if located {
                        x[case.peak.sample]
                    } else {
                        f64::NAN
                    },
                    scale: if_located(study.scales[case.peak.scale_index]),
                },
            );
            let null = &outcome.null_di[sc.noise_index];
            let bank = outcome.bank.as_ref();
            let scan_null = outcome.scan.as_ref();
            let scan = bank.zip(scan_null).map(|(b, sn)| {
                let tau_s = sn.tau[sc.noise_index];
                scan_stats(
                    cell,
                    b,
                    tau_s,
                    &sn.null[sc.noise_index],
                    b.noise_free(c),
                    case.damage.map(|_| case.x_c),
                    tol,
                )
            });
            let auc = scenario_rocs(
                &mut roc_out,
                sc.index,
                cell,
                null,
                scan_null.map(|sn| sn.null[sc.noise_index].as_slice()),
                &[deflection],
                study.false_alarm_rate,
            );
            row.bounds = Some(ScenarioBounds {
                deflection,
                pod_matched_filter: pod_mf,
                pod_neyman_pearson: pod_np,
                auc,
                scan: scan.clone(),
            });
            let sample = handbook::Sample {
                row: index,
                di: &cell.di,
                tau,
                null_median: quantile_of(null, 0.5),
                scan: outcome.scan.as_ref().map(|sn| {
                    (
                        cell.scan.as_slice(),
                        sn.tau[sc.noise_index],
                        quantile_of(&sn.null[sc.noise_index], 0.5),
                    )
                }),
            };
            if study.outputs.realisations {
                let time = &passes[setup.healthy].time_s;
                for (r, (&di, &(si, smp))) in cell.di.iter().zip(&cell.argmax).enumerate() {
                    let x_hat = locate(x, smp as usize);
                    realisations.push(RealisationRow {
                        scenario: sc.index,
                        realisation: r,
                        di,
                        scale_index: si as usize,
                        scale: study.scales[si as usize],
                        sample: smp as usize,
                        time_s: time[smp as usize],
                        x_hat_m: x_hat,
                        hit: located && is_hit(x_hat, case.x_c, tol),
                        detected: is_detected(di, tau),
                        tested: None,
                        scan: bank
                            .zip(scan.as_ref())
                            .map(|(b, st)| b.realisation(cell, r, st.threshold)),
                        deflection: None,
                    });
                }
            }
            (row, roc_out, sample, realisations)
        })
        .collect();
    // Sized up front: the realisation rows can be most of the run's memory, and each
    // scenario's own are freed as they are moved over.
    let mut rows = Vec::with_capacity(scenarios.len());
    let mut realisations = Vec::with_capacity(per_scenario.iter().map(|p| p.3.len()).sum());
    let mut curves = Curves {
        roc: Vec::with_capacity(per_scenario.iter().map(|p| p.1.len()).sum()),
        ..Curves::default()
    };
    let mut samples = Vec::with_capacity(scenarios.len());
    for (row, roc_out, sample, r) in per_scenario {
        rows.push(row);
        curves.roc.extend(roc_out);
        samples.push(sample);
        realisations.extend(r);
    }
    curves.pod_models = handbook::pod_models(&rows, &samples);
    (rows, realisations, curves)
}

/// The empirical quantile p of `v` (NaN when empty), linear between order statistics.
pub(super) fn quantile_of(v: &[f64], p: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    quantile_linear_sorted(&s, p)
}

/// The false-alarm rates at which `roc.parquet` samples each curve: 0, 0.01, …, 1 and the
/// study's α.
fn roc_grid(alpha: f64) -> Vec<f64> {
    let mut g: Vec<f64> = (0..=100).map(|k| k as f64 / 100.0).collect();
    if !g.iter().any(|&f| (f - alpha).abs() < 1e-12) {
        g.push(alpha);
        g.sort_by(f64::total_cmp);
    }
    g
}

/// The ROC curves of one scenario into `out`: the CWT rule's (its null `null_di` against the
/// cell's DI), the scan's where there is a bank (`scan_null` against the cell's scan
/// statistics) and the matched filter's from the deflection(s) `d` ([`matched_filter_roc`]).
/// Returns the CWT rule's area under the curve.
pub(super) fn scenario_rocs(
    out: &mut Vec<RocRow>,
    scenario: usize,
    cell: &Cell,
    null_di: &[f64],
    scan_null: Option<&[f64]>,
    d: &[f64],
    alpha: f64,
) -> f64 {
    let cwt = roc(null_di, &cell.di);
    roc_rows(out, scenario, "cwt", &cwt, alpha);
    if let Some(sn) = scan_null {
        roc_rows(out, scenario, "scan", &roc(sn, &cell.scan), alpha);
    }
    if !d.is_empty() {
        matched_filter_roc(out, scenario, d, alpha);
    }
    cwt.auc
}

/// The rows of an empirical ROC at [`roc_grid`]: at each rate f the best threshold rule
/// with false-alarm rate ≤ f ([`Roc::pod_at`]) and its threshold.
pub(super) fn roc_rows(
    out: &mut Vec<RocRow>,
    scenario: usize,
    detector: &'static str,
    r: &Roc,
    alpha: f64,
) {
    if r.points.is_empty() {
        return;
    }
    // The grid and the points both ascend in rate: one cursor walks the points once.
    let mut k = 0;
    for f in roc_grid(alpha) {
        while k + 1 < r.points.len() && r.points[k + 1].false_alarm_rate <= f {
            k += 1;
        }
        let p = &r.points[k];
        assert!(p.false_alarm_rate <= f, "the first point has rate 0");
        out.push(RocRow {
            scenario,
            detector,
            false_alarm_rate: f,
            pod: p.pod,
            threshold: p.threshold,
            auc: r.auc,
        });
    }
}

/// The matched filter's analytical ROC at [`roc_grid`]: Q(Q⁻¹(f) − d), AUC Φ(d/√2), for one
/// deflection; for one deflection per realisation (a variability study) the detector that
/// knows every realisation's draws, [`pod_known_draws`] at each f and AUC
/// [`auc_known_draws`].
pub(super) fn matched_filter_roc(out: &mut Vec<RocRow>, scenario: usize, d: &[f64], alpha: f64) {
    let auc = match d {
        [d] => q_function(-d / std::f64::consts::SQRT_2),
        _ => auc_known_draws(d),
    };
    for f in roc_grid(alpha) {
        let pod = if f <= 0.0 {
            d.iter().filter(|d| d.is_infinite()).count() as f64 / d.len() as f64
        } else if f >= 1.0 {
            1.0
        } else if let [d] = d {
            pod_matched_filter(f, *d)
        } else {
            pod_known_draws(f, d)
        };
        out.push(RocRow {
            scenario,
            detector: "matched_filter",
            false_alarm_rate: f,
            pod,
            threshold: f64::NAN,
            auc,
        });
    }
}

/// The scan's statistics of one scenario (`x_c`: the damage centre, None for the control).
pub(super) fn scan_stats(
    cell: &Cell,
    b: &BankSummary,
    tau: f64,
    null: &[f64],
    noise_free: f64,
    x_c: Option<f64>,
    tol: f64,
) -> ScanStats {
    let p = Pod::of_indicators(&cell.scan, tau);
    let sm = summarize(&cell.scan);
    let mut loc = x_c.map(|x| Localisation::new(x, tol));
    let mut sizes = Vec::with_capacity(cell.scan.len());
    for (&v, &k) in cell.scan.iter().zip(&cell.scan_template) {
        if let Some(l) = &mut loc {
            l.add(b.templates[k as usize].x_m);
        }
        sizes.push(b.size_estimate(k as usize, v));
    }
    let sz = summarize(&sizes);
    ScanStats {
        threshold: tau,
        detections: p.detections as usize,
        pod: p.pod,
        pod_ci_low: p.ci_low,
        pod_ci_high: p.ci_high,
        di_mean: sm.mean,
        di_std: sm.std,
        di_p50: sm.p50,
        di_noise_free: noise_free,
        auc: roc(null, &cell.scan).auc,
        loc_hit_rate: loc.map_or(f64::NAN, |l| l.hit_rate()),
        loc_error_mean_m: loc.map_or(f64::NAN, |l| l.mean_error_m()),
        size_mean: sz.mean,
        size_p50: sz.p50,
    }
}

/// d90 and d90/95 per (noise level, speed, location), over the damage levels of the grid.
pub(super) fn summarise(study: &Study, rows: &[ScenarioRow]) -> Vec<SummaryRow> {
    let mut out = Vec::new();
    for (e, &eps) in study.noise_levels.iter().enumerate() {
        for (si, &speed_mps) in study.speeds_mps.iter().enumerate() {
            for (li, loc) in study.damage_locations.iter().enumerate() {
                let mut rs: Vec<&ScenarioRow> = rows
                    .iter()
                    .filter(|r| r.noise_index == e && r.speed_index == si && r.location_index == li)
                    .collect();
                rs.sort_by(|a, b| a.damage_level.total_cmp(&b.damage_level));
                let levels: Vec<f64> = rs.iter().map(|r| r.damage_level).collect();
                let pods: Vec<f64> = rs.iter().map(|r| r.pod).collect();
                let lows: Vec<f64> = rs.iter().map(|r| r.pod_ci_low).collect();
                // The bounds' and the scan's d90 where every row has them.
                let of = |g: fn(&ScenarioBounds) -> Option<f64>| -> Option<GridCrossing> {
                    let v: Option<Vec<f64>> =
                        rs.iter().map(|r| r.bounds.as_ref().and_then(g)).collect();
                    v.filter(|v| !v.is_empty())
                        .map(|v| crossing_on_damage_grid(&levels, &v, POD_TARGET))
                };
                out.push(SummaryRow {
                    configuration: rs.first().map_or(0, |r| r.configuration),
                    noise_index: e,
                    noise_level: eps,
                    speed_index: si,
                    speed_mps,
                    location_index: li,
                    damage_elements: loc.elements.clone(),
                    damage_x_m: rs.first().map_or(f64::NAN, |r| r.damage_x_m),
                    threshold: rs.first().map_or(f64::NAN, |r| r.threshold),
                    d90: crossing_on_damage_grid(&levels, &pods, POD_TARGET),
                    d90_95: crossing_on_damage_grid(&levels, &lows, POD_TARGET),
                    // NaN: a variability configuration whose noise is not white (no bound).
                    d90_matched_filter: of(|b| Some(b.pod_matched_filter).filter(|p| !p.is_nan())),
                    d90_neyman_pearson: of(|b| b.pod_neyman_pearson),
                    d90_scan: of(|b| b.scan.as_ref().map(|s| s.pod)),
                });
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `roc_rows` walks the points once; at every rate of the grid its row is the last
    /// point with false-alarm rate ≤ f, as `Roc::pod_at` finds it by a search from the start
    /// (samples of small integers, so that ties make runs of equal rates).
    #[test]
    fn roc_rows_match_a_search_from_the_start_at_every_rate() {
        let mut state = 12345u64;
        let mut draw = |n: usize| -> Vec<f64> {
            (0..n)
                .map(|_| {
                    state = state.wrapping_mul(6364136223846793005).wrapping_add(1);
                    ((state >> 33) % 7) as f64
                })
                .collect()
        };
        for (n_null, n_test, alpha) in [(50, 40, 0.05), (7, 300, 0.013), (1000, 3, 0.1)] {
            let r = roc(
                &draw(n_null),
                &draw(n_test).iter().map(|v| v + 1.0).collect::<Vec<_>>(),
            );
            let mut rows = Vec::new();
            roc_rows(&mut rows, 3, "cwt", &r, alpha);
            let grid = roc_grid(alpha);
            assert_eq!(rows.len(), grid.len());
            for (row, &f) in rows.iter().zip(&grid) {
                let oracle = r
                    .points
                    .iter()
                    .take_while(|p| p.false_alarm_rate <= f)
                    .last()
                    .unwrap();
                assert_eq!(row.false_alarm_rate, f);
                assert_eq!(row.pod.to_bits(), r.pod_at(f).to_bits(), "f = {f}");
                assert_eq!(
                    row.threshold.to_bits(),
                    oracle.threshold.to_bits(),
                    "f = {f}"
                );
                assert_eq!((row.scenario, row.detector, row.auc), (3, "cwt", r.auc));
            }
        }
    }
}
