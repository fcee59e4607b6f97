//! How many passes (issue 12, item 6; the study file's `[passes]`, plain studies only): the
//! CWT rule's POD and d90 as functions of the number of passes averaged, from the same
//! realisations as the rest of the study.
//!
//! **What a point is.** A point (K_b, K_t) of the sweep averages K_b noisy healthy passes
//! into the baseline and K_t noisy passes of the same clean tested pass, each with its own
//! noise, into the tested signal: the unit noises are slots 0..K_b of
//! [`Purpose::BaselineNoise`](crate::noise::stream::Purpose) and slots 0..K_t of
//! `DamagedNoise` of each realisation, and for the null pairs slots 0..K_b of
//! `NullBaselineNoise` and 0..K_t of `NullHealthyNoise`. The slots are nested: K_t = 1 is
//! the study's own tested pass, K_t = 2 adds slot 1, and so on, so every point shares its
//! first slots with the study's own realisations (common random numbers across the sweep as
//! across the grid). Each point has its own null distribution and threshold τ(ε; K_b, K_t).
//! The `tested` sweep is K_t over `[passes] tested` at the study's `baseline_passes`; the
//! `baseline` sweep K_b over `[passes] baseline` at K_t = 1. A point in both (K_b =
//! `baseline_passes`, K_t = 1) is computed once ([`crate::study::PassSweep::points`]); it is
//! the study's own point computed again under its own chunk keys, and equals the main
//! table's rows bit for bit (a test checks this).
//!
//! **How.** The CWT is linear and only the two unit-noise means change, so a point runs the
//! study's phases 4 and 5 (`monte_carlo`) with those means in place of the study's: common
//! random numbers or the direct path as the study, no scan (the scan's template bank is not
//! swept). Its chunks carry the point in their [`ChunkKey`](super::ChunkKey) (`…-b4t2`), so
//! the journal resumes them and shards compute and merge them like any other; per speed the
//! engine asks for the study's null chunks, then every point's, then the study's indicator
//! chunks, then every point's (the order of `shard::chunk_plan`).
//!
//! **What is tabulated** ([`tabulate`]): a [`PassSweepRow`] per (sweep, count, scenario)
//! with the POD against the point's threshold and its 95 % Clopper–Pearson interval, and the
//! matched filter's deflection and POD at the point (`bounds::matched_filter_at`; the
//! difference then has per-sample variance ε²a²(1/K_b + 1/K_t)); a [`PassSweepSummaryRow`]
//! per (sweep, count, noise level, speed, location) with d90, d90/95 and the matched
//! filter's d90 ([`crossing_on_damage_grid`]).

use super::bounds::matched_filter_at;
use super::passes::SpeedSetup;
use super::tabulate::Cell;
use super::{Engine, RunError};
use crate::detect::stats::{POD_TARGET, Pod, crossing_on_damage_grid};
use crate::solver::PassRecord;
use crate::study::grid::Scenario;
use crate::study::results::{PassSweepRow, PassSweepSummaryRow};
use crate::study::{PassPoint, PassSweep, Study, Sweep};

/// One point's thresholds τ(ε) and cells `[case · E + e]` at one speed.
pub(super) struct PointOutcome {
    pub point: PassPoint,
    pub tau: Vec<f64>,
    pub cells: Vec<Cell>,
}

/// The distinct points the study sweeps (empty without `[passes]`).
pub(super) fn points(study: &Study) -> Vec<PassPoint> {
    study
        .passes
        .as_ref()
        .map_or(Vec::new(), |p| p.points(study.baseline_passes))
}

impl Engine<'_> {
    /// Phase 4 at every point of `points`: τ(ε) per point.
    pub(super) fn sweep_thresholds(
        &mut self,
        setup: &SpeedSetup,
        passes: &[PassRecord],
        points: &[PassPoint],
    ) -> Result<Vec<Vec<f64>>, RunError> {
        let mut out = Vec::with_capacity(points.len());
        for &p in points {
            out.push(self.thresholds(setup, passes, None, Some(p))?.tau);
        }
        Ok(out)
    }

    /// Phase 5 at every point of `points`, with their thresholds `tau` (from
    /// [`Self::sweep_thresholds`]).
    pub(super) fn sweep_indicators(
        &mut self,
        setup: &SpeedSetup,
        passes: &[PassRecord],
        points: &[PassPoint],
        tau: Vec<Vec<f64>>,
    ) -> Result<Vec<PointOutcome>, RunError> {
        let mut out = Vec::with_capacity(points.len());
        for (&point, tau) in points.iter().zip(tau) {
            let (cells, _) = self.indicators(setup, passes, None, Some(point))?;
            out.push(PointOutcome { point, tau, cells });
        }
        Ok(out)
    }
}

/// The rows of the sweep (module docs): sweep-major, then count, then scenario order; and
/// the summary, sweep-major, then count, noise level, speed, location. `outcomes[speed]`
/// holds every point of [`points`].
pub(super) fn tabulate(
    study: &Study,
    scenarios: &[Scenario],
    setups: &[SpeedSetup],
    passes: &[PassRecord],
    outcomes: &[Vec<PointOutcome>],
) -> (Vec<PassSweepRow>, Vec<PassSweepSummaryRow>) {
    let Some(sweep) = &study.passes else {
        return (Vec::new(), Vec::new());
    };
    let n_eps = study.noise_levels.len();
    let alpha = study.false_alarm_rate;
    let mut rows = Vec::new();
    let mut summary = Vec::new();
    for s in Sweep::ALL {
        for &k in sweep.counts(s) {
            let point = PassSweep::point(s, k, study.baseline_passes);
            let outcome = |si: usize| {
                outcomes[si]
                    .iter()
                    .find(|o| o.point == point)
                    .expect("every swept point was computed")
            };
            let first = rows.len();
            for sc in scenarios {
                let setup = &setups[sc.speed_index];
                let c = setup.case_of[sc.location_index][sc.damage_index];
                let o = outcome(sc.speed_index);
                let cell = &o.cells[c * n_eps + sc.noise_index];
                let tau = o.tau[sc.noise_index];
                let p = Pod::of_indicators(&cell.di, tau);
                let (deflection, pod_mf) = matched_filter_at(
                    setup,
                    passes,
                    &setup.cases[c],
                    sc.noise_level,
                    alpha,
                    (point.baseline, point.tested),
                );
                rows.push(PassSweepRow {
                    scenario: sc.index,
                    sweep: s,
                    passes: k,
                    point,
                    realisations: cell.di.len(),
                    threshold: tau,
                    detections: p.detections as usize,
                    pod: p.pod,
                    pod_ci_low: p.ci_low,
                    pod_ci_high: p.ci_high,
                    deflection,
                    pod_matched_filter: pod_mf,
                });
            }
            let these = &rows[first..];
            for (e, &eps) in study.noise_levels.iter().enumerate() {
                for (si, &speed_mps) in study.speeds_mps.iter().enumerate() {
                    for (li, loc) in study.damage_locations.iter().enumerate() {
                        let mut group: Vec<(&Scenario, &PassSweepRow)> = scenarios
                            .iter()
                            .zip(these)
                            .filter(|(sc, _)| {
                                sc.noise_index == e
                                    && sc.speed_index == si
                                    && sc.location_index == li
                            })
                            .collect();
                        group.sort_by(|a, b| a.0.damage_level.total_cmp(&b.0.damage_level));
                        let levels: Vec<f64> =
                            group.iter().map(|(sc, _)| sc.damage_level).collect();
                        let crossing = |g: fn(&PassSweepRow) -> f64| {
                            let v: Vec<f64> = group.iter().map(|(_, r)| g(r)).collect();
                            crossing_on_damage_grid(&levels, &v, POD_TARGET)
                        };
                        summary.push(PassSweepSummaryRow {
                            noise_index: e,
                            noise_level: eps,
                            speed_index: si,
                            speed_mps,
                            location_index: li,
                            damage_elements: loc.elements.clone(),
                            damage_x_m: crate::detect::indicator::damage_centre_m(
                                &loc.elements,
                                study.model.element_length_m(),
                            ),
                            sweep: s,
                            passes: k,
                            point,
                            threshold: outcome(si).tau[e],
                            d90: crossing(|r| r.pod),
                            d90_95: crossing(|r| r.pod_ci_low),
                            d90_matched_filter: crossing(|r| r.pod_matched_filter),
                        });
                    }
                }
            }
        }
    }
    (rows, summary)
}
