//! Phases 1 and 2: the clean passes and what each speed's Monte Carlo reads from them.
//!
//! 1. **Clean passes** ([`pass_specs`], [`Engine::simulate`]). For each speed: one healthy
//!    pass and one damaged pass per (location, damage level > 0) of the grid, simulated in
//!    parallel (rayon over passes — the one level of parallelism of this phase). Each
//!    [`PassSpec`] carries its grid indices, so nothing downstream matches passes to
//!    scenarios by comparing damage levels.
//! 2. **Per speed** ([`Engine::prepare_speed`]): the analysis window (the samples with the
//!    front bogie on the bridge, 0 ≤ x ≤ span, [`PassRecord::front_bogie_on_bridge`]), the
//!    CWT plan, the noise amplitude of every clean signal, and the clean difference maps
//!    R_d = W(y_h − y_d) over the window (S × W), the signals' difference formed in f64
//!    before the transform (CWT_CONVENTIONS: subtracting two nearly equal f32 maps loses
//!    digits). The noise-free DI is max |R_d|.

use std::ops::Range;

use rayon::prelude::*;

use super::stopwatch::{Phase, Stopwatch};
use super::{Engine, Progress, RunError};
use crate::detect::indicator::{damage_centre_m, peak_of_combination};
use crate::model::{Damage, ModelParams, mps_to_kmh};
use crate::noise::{NoiseAmplitude, NoiseWindow};
use crate::solver::{PassRecord, simulate_pass};
use crate::study::Study;
use crate::study::results::CleanSignal;
use crate::wavelet::{CwtPlan, Peak};

/// One clean pass to simulate, with its place in the grid.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct PassSpec {
    pub speed_index: usize,
    /// Index into the study's damage locations and levels; `None`: the healthy pass.
    pub damage: Option<GridDamage>,
}

/// Where a damaged pass or case sits in the grid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct GridDamage {
    /// Index into [`Study::damage_locations`].
    pub location_index: usize,
    /// Index into [`Study::damage_levels`] (a level > 0).
    pub damage_index: usize,
}

impl PassSpec {
    /// The depth loss of this pass (0 for the healthy one).
    pub fn level(&self, study: &Study) -> f64 {
        self.damage
            .map_or(0.0, |d| study.damage_levels[d.damage_index])
    }
}

/// The clean passes: per speed the healthy one, then (location, level > 0) in grid order.
pub(super) fn pass_specs(study: &Study) -> Vec<PassSpec> {
    let mut specs = Vec::new();
    for speed_index in 0..study.speeds_mps.len() {
        specs.push(PassSpec {
            speed_index,
            damage: None,
        });
        for location_index in 0..study.damage_locations.len() {
            for (damage_index, _) in study
                .damage_levels
                .iter()
                .enumerate()
                .filter(|&(_, &l)| l > 0.0)
            {
                specs.push(PassSpec {
                    speed_index,
                    damage: Some(GridDamage {
                        location_index,
                        damage_index,
                    }),
                });
            }
        }
    }
    specs
}

/// The solver's warnings of every pass, one line each, naming the pass.
pub(super) fn pass_warnings(
    study: &Study,
    specs: &[PassSpec],
    passes: &[PassRecord],
) -> Vec<String> {
    let mut out = Vec::new();
    for (spec, p) in specs.iter().zip(passes) {
        for w in &p.warnings {
            out.push(format!(
                "pass at {:.2} km/h, damage {} at location {:?}: {w}",
                mps_to_kmh(study.speeds_mps[spec.speed_index]),
                spec.level(study),
                spec.damage.map(|d| d.location_index)
            ));
        }
    }
    out
}

/// The clean signals of every pass, for `signals.parquet`.
pub(super) fn clean_signals(
    study: &Study,
    specs: &[PassSpec],
    passes: &[PassRecord],
    setups: &[SpeedSetup],
) -> Vec<CleanSignal> {
    specs
        .iter()
        .zip(passes)
        .enumerate()
        .map(|(i, (spec, p))| CleanSignal {
            pass: i,
            speed_index: spec.speed_index,
            speed_mps: study.speeds_mps[spec.speed_index],
            location_index: spec.damage.map(|d| d.location_index),
            damage_level: spec.level(study),
            time_s: p.time_s.clone(),
            bogie_x_m: p.front_bogie_x_m.clone(),
            acc_mps2: p.front_bogie_acc_mps2.clone(),
            window: setups[spec.speed_index].window.clone(),
        })
        .collect()
}

/// The samples that the CWT coefficients of `window` read ([`CwtPlan::reach`]). No statistic
/// of the CWT rule depends on a sample outside it, so it is the data the bounds and the scan
/// are taken over (`bounds.rs`, `bank.rs`): the exact bound on the rule's own data, and
/// template passes that stop at its end.
pub(super) fn reach(plan: &CwtPlan, window: &Range<usize>) -> Range<usize> {
    plan.reach(window)
}

/// A damage case of one speed: the healthy control (case 0) or one (location, level > 0).
pub(super) struct Case {
    /// `None` for the healthy control.
    pub damage: Option<GridDamage>,
    /// Depth loss α (0 for the control).
    pub level: f64,
    /// Index into the passes.
    pub pass: usize,
    /// Noise amplitude of the clean signal y_d.
    pub amplitude: NoiseAmplitude,
    /// R_d = W(y_h − y_d) over the window, S × W (empty for the healthy control).
    pub map: Vec<f64>,
    /// Noise-free peak (sample index into the pass).
    pub peak: Peak,
    /// Damage centre, m (NaN for the control).
    pub x_c: f64,
}

/// Everything about one speed that the Monte Carlo loop reads.
pub(super) struct SpeedSetup {
    pub speed_index: usize,
    pub speed_mps: f64,
    /// Samples per pass.
    pub n: usize,
    pub window: Range<usize>,
    /// The samples the window's CWT coefficients see ([`reach`]): what the bounds and the
    /// scan read of every signal.
    pub reach: Range<usize>,
    pub plan: CwtPlan,
    /// Index of the healthy pass.
    pub healthy: usize,
    /// Noise amplitude of the healthy signal y_h.
    pub amp_h: NoiseAmplitude,
    /// Case 0 is the healthy control, then the damaged cases in pass order.
    pub cases: Vec<Case>,
    /// `case_of[location][damage_index]`: the case of a grid cell (0, the control, for a
    /// level-0 cell).
    pub case_of: Vec<Vec<usize>>,
}

impl Engine<'_> {
    /// Phase 1: every clean pass, in parallel over passes.
    pub(super) fn simulate(&self, specs: &[PassSpec]) -> Result<Vec<PassRecord>, RunError> {
        simulate_specs(self.study, self.progress, &self.clock, specs, &|| false)
    }
}

/// Phase 1 ([`Engine::simulate`]), which needs no backend: every clean pass of `specs`, in
/// parallel over passes, its time added to `clock`'s simulation phase. Once `stop()` says
/// so, the passes not yet begun are not simulated and the result is [`RunError::Stopped`].
pub(super) fn simulate_specs(
    study: &Study,
    progress: &dyn Progress,
    clock: &Stopwatch,
    specs: &[PassSpec],
    stop: &(dyn Fn() -> bool + Sync),
) -> Result<Vec<PassRecord>, RunError> {
    progress.begin("simulation", specs.len() as u64);
    let passes: Vec<PassRecord> = clock.time(Phase::Simulation, || {
        // One job per pass (not rayon's halves of the list): a core that runs out of passes
        // takes the next one, instead of idling while the other finishes its half (on
        // bowe2015 ≈ 2 passes, 30 ms of one core).
        specs
            .par_iter()
            .with_max_len(1)
            .map(|spec| {
                if stop() {
                    return Err(RunError::Stopped);
                }
                let mut model: ModelParams = study.model.clone();
                model.simulation.speed_mps = study.speeds_mps[spec.speed_index];
                let elements = spec
                    .damage
                    .map(|d| study.damage_locations[d.location_index].elements.clone())
                    .unwrap_or_default();
                let damage = match spec.damage {
                    Some(_) => Damage {
                        dead_load_sag: study.dead_load_sag,
                        ..Damage::single(spec.level(study), &elements)
                    },
                    None => Damage::none(),
                };
                let r = simulate_pass(&model, &damage).map_err(|source| RunError::Simulation {
                    speed_kmh: mps_to_kmh(model.simulation.speed_mps),
                    level: spec.level(study),
                    elements,
                    source,
                });
                progress.advance(1);
                r
            })
            .collect::<Result<_, _>>()
    })?;
    progress.end(
        "simulation",
        clock.seconds(Phase::Simulation),
        &format!("{} clean passes", passes.len()),
    );
    Ok(passes)
}

impl Engine<'_> {
    /// Phase 2 for speed `si`: window, plan, noise amplitudes and the clean difference maps.
    pub(super) fn prepare_speed(
        &self,
        si: usize,
        specs: &[PassSpec],
        passes: &[PassRecord],
    ) -> Result<SpeedSetup, RunError> {
        let study = self.study;
        let speed_mps = study.speeds_mps[si];
        let span_m = study.model.span_m();
        let element_m = study.model.element_length_m();
        let healthy = specs
            .iter()
            .position(|s| s.speed_index == si && s.damage.is_none())
            .expect("a healthy pass per speed");
        let h = &passes[healthy];
        let n = h.len();
        let window = h.front_bogie_on_bridge(span_m);
        if window.is_empty() {
            return Err(RunError::EmptyWindow {
                speed_kmh: mps_to_kmh(speed_mps),
                span_m,
            });
        }
        let plan = CwtPlan::try_new(
            &study.scales,
            n,
            study.discretisation,
            self.backend.precision(),
        )?;
        let sw = study.scales.len() * window.len();
        // A relative reference's statistic over the whole record or over the bridge window.
        let over = match study.noise_window {
            NoiseWindow::Record => 0..n,
            NoiseWindow::Bridge => window.clone(),
        };
        let amplitude = |y: &[f64]| NoiseAmplitude::of(study.noise_reference, y, over.clone());
        let amp_h = amplitude(&h.front_bogie_acc_mps2);
        let mut cases = vec![Case {
            damage: None,
            level: 0.0,
            pass: healthy,
            amplitude: amp_h.clone(),
            map: Vec::new(),
            peak: Peak {
                value: 0.0,
                scale_index: 0,
                sample: window.start,
            },
            x_c: f64::NAN,
        }];
        let mut case_of = vec![vec![0; study.damage_levels.len()]; study.damage_locations.len()];
        let mut diffs = Vec::new();
        for (pi, spec) in specs.iter().enumerate() {
            let Some(d) = spec.damage.filter(|_| spec.speed_index == si) else {
                continue;
            };
            if passes[pi].len() != n {
                return Err(RunError::LengthMismatch {
                    speed_kmh: mps_to_kmh(speed_mps),
                    level: spec.level(study),
                    expected: n,
                    got: passes[pi].len(),
                });
            }
            let y_d = &passes[pi].front_bogie_acc_mps2;
            // The difference of the signals, in f64, before the transform.
            diffs.extend(h.front_bogie_acc_mps2.iter().zip(y_d).map(|(a, b)| a - b));
            case_of[d.location_index][d.damage_index] = cases.len();
            cases.push(Case {
                damage: Some(d),
                level: spec.level(study),
                pass: pi,
                amplitude: amplitude(y_d),
                map: Vec::new(),
                peak: cases[0].peak,
                x_c: damage_centre_m(
                    &study.damage_locations[d.location_index].elements,
                    element_m,
                ),
            });
        }
        if !diffs.is_empty() {
            let mut maps = vec![0.0; (cases.len() - 1) * sw];
            self.backend
                .transform(&plan, &diffs, window.clone(), &mut maps)?;
            for (c, m) in cases[1..].iter_mut().zip(maps.chunks_exact(sw)) {
                c.map = m.to_vec();
                let mut p =
                    peak_of_combination(Some(&c.map), &[], study.scales.len(), window.len());
                p.sample += window.start;
                c.peak = p;
            }
        }
        Ok(SpeedSetup {
            speed_index: si,
            speed_mps,
            n,
            reach: reach(&plan, &window),
            window,
            plan,
            healthy,
            amp_h,
            cases,
            case_of,
        })
    }
}
