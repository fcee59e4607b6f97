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

use super::passes::{Case, SpeedSetup};
use crate::detect::indicator::{Localisation, damage_centre_m, is_hit, locate};
use crate::detect::stats::{POD_TARGET, Pod, crossing_on_damage_grid, is_detected, summarize};
use crate::solver::PassRecord;
use crate::study::Study;
use crate::study::grid::Scenario;
use crate::study::results::{RealisationRow, ScenarioRow, SummaryRow};
use crate::wavelet::Peak;

/// The tally of one (case, noise level) of one speed, in realisation order.
#[derive(Clone)]
pub(super) struct Cell {
    /// DI per realisation.
    pub di: Vec<f64>,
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

/// Thresholds τ(ε) and cells `[case · E + e]` of one speed.
pub(super) struct SpeedOutcome {
    pub tau: Vec<f64>,
    pub cells: Vec<Cell>,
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
    }
}

/// A row per scenario (and per realisation when asked for).
pub(super) fn scenario_rows(
    study: &Study,
    scenarios: &[Scenario],
    setups: &[SpeedSetup],
    passes: &[PassRecord],
    outcomes: &[SpeedOutcome],
) -> (Vec<ScenarioRow>, Vec<RealisationRow>) {
    let n_eps = study.noise_levels.len();
    let tol = study.localisation_tolerance_m;
    let mut rows = Vec::with_capacity(scenarios.len());
    let mut realisations = Vec::new();
    for sc in scenarios {
        let setup = &setups[sc.speed_index];
        let c = setup.case_of[sc.location_index][sc.damage_index];
        let case = &setup.cases[c];
        let cell = &outcomes[sc.speed_index].cells[c * n_eps + sc.noise_index];
        let tau = outcomes[sc.speed_index].tau[sc.noise_index];
        let located = cell.localisation.is_some();
        let x = &passes[setup.healthy].front_bogie_x_m;
        let if_located = |v: f64| if located { v } else { f64::NAN };
        rows.push(scenario_row(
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
        ));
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
                });
            }
        }
    }
    (rows, realisations)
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
                });
            }
        }
    }
    out
}
